"""Hostile inputs, by class (issue: a new user's trial and ~210 malformed inputs). Each test
covers a class with several instances: a refusal is one line naming the key and the reason,
never a traceback, and nothing the user made is lost."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import tomli_w
from click.testing import CliRunner

from helpers import one_line_error
from rotorlab.cli import main
from rotorlab.experiments.campaign import plan_campaign
from rotorlab.experiments.dispersion import DottedKeyError, set_dotted_any
from rotorlab.experiments.scenario import ScenarioError, load_scenario


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def write(path, data):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(data))
    return path


# ------------------------------------------------------------------ 1. dotted keys
@pytest.mark.parametrize(
    ("key", "needles"),
    [
        ("faults.0.t_s", ["faults.0.t_s", "faults has 0 entries", "no entry 0"]),
        ("reference.3.period_s", ["reference.3.period_s", "1 entry", "no entry 3"]),
        ("reference.first.period_s", ["reference is a list", "'first' is not an index"]),
        ("vehicle.mass_kg.0", ["vehicle.mass_kg.0", "is a number", "no entry '0'"]),
        ("controller.gains.kp_xy_1_s2.x", ["controller.gains.kp_xy_1_s2 is a number"]),
        ("duration_s..x", ["not a dotted key"]),
    ],
)
def test_dotted_keys_that_address_nothing_are_refused_naming_the_key(key, needles):
    scn = load_scenario("beuchat-step")
    with pytest.raises(ScenarioError) as err:
        scn.with_changes(**{key: 1.0})
    msg = str(err.value)
    assert "\n" not in msg
    for n in needles:
        assert n in msg, (n, msg)


def test_one_rotors_entry_is_set_and_the_others_keep_their_values():
    scn = load_scenario("beuchat-step")  # crazyflie: motor_tau_s 0.005 on every rotor
    v = scn.with_changes(**{"vehicle.motor_tau_s.2": 0.03}).vehicle.resolve()
    assert v.motor_tau_s == (0.005, 0.005, 0.03, 0.005)
    v = scn.with_changes(**{"vehicle.thrust_max_N.0": 0.2}).vehicle.resolve()
    assert v.thrust_max_N[0] == 0.2 and v.thrust_max_N[1:] == (0.1597,) * 3
    with pytest.raises(ScenarioError, match=r"rotor_x_m has 4 entries .* no entry 4"):
        scn.with_changes(**{"vehicle.rotor_x_m.4": 0.1})


def test_a_path_into_an_unset_optional_table_creates_it_or_names_the_missing_field():
    scn = load_scenario("malkow-tuned")
    lpid = scn.run_of(scn.cases[0], scn.variants[0])
    assert lpid.controller.pid.x is None
    x = lpid.with_changes(**{"controller.pid.x.kp": 2.0}).controller.pid.x
    assert (x.kp, x.ki, x.kd) == (2.0, 0.0, 0.0)  # the table's other fields have defaults
    with pytest.raises(ScenarioError, match=r"controller\.pid\.x\.kp: Field required"):
        lpid.with_changes(**{"controller.pid.x.ki": 1.0})


def test_set_dotted_any_refuses_instead_of_raising_python_errors():
    for data, key in [({"a": 1.0}, "a.b"), ({"a": [1, 2]}, "a.2"), ({"a": [1]}, "a.-1"),
                      ({"a": "text"}, "a.0"), ({"a": True}, "a.x")]:  # fmt: skip
        with pytest.raises(DottedKeyError, match=key.replace(".", r"\.")):
            set_dotted_any(data, key, 0.0)
    data = {"a": None, "l": [{"x": 1}]}
    set_dotted_any(data, "a.b", 2.0)
    set_dotted_any(data, "l.0.x", 3)
    assert data == {"a": {"b": 2.0}, "l": [{"x": 3}]}


def _campaign(tmp_path, dispersions, **top):
    data = {"extends": "beuchat-step", "duration_s": 1.0, **top,
            "campaign": {"runs": 3, "dispersions": dispersions}}  # fmt: skip
    return load_scenario(write(tmp_path / "c.toml", data))


def test_dispersions_of_one_rotor_and_of_missing_entries(tmp_path):
    plan = plan_campaign(_campaign(tmp_path, {
        "vehicle.motor_tau_s.2": {"dist": "uniform", "low": 0.01, "high": 0.05}}))  # fmt: skip
    taus = [plan.run_scenario(0, r).vehicle.resolve().motor_tau_s for r in (1, 2)]
    for tau in taus:  # only rotor 3 drawn, one value, inside the range
        assert tau[:2] == (0.005, 0.005) and tau[3] == 0.005 and 0.01 <= tau[2] <= 0.05
    assert taus[0][2] != taus[1][2]
    for key in ("faults.0.t_s", "faults.1.rotor"):
        with pytest.raises(ScenarioError) as err:
            plan_campaign(_campaign(tmp_path, {key: {"dist": "uniform", "low": 1, "high": 2}}))
        assert f"campaign.dispersions.{key}: faults has 0 entries" in str(err.value)


@pytest.mark.parametrize(
    ("key", "needle"),
    [
        ("plant.model", "is text ('rigid-body'); only numeric keys can be tuned"),
        ("name", "is text"),
        ("controller.gains.kp_xy_1_s2.x", "controller.gains.kp_xy_1_s2 is a number"),
        ("faults.0.t_s", "faults has 0 entries"),
    ],
)
def test_tuning_keys_that_cannot_be_tuned_are_one_line(tmp_path, key, needle):
    data = {
        "extends": "beuchat-step",
        "duration_s": 1.0,
        "tuning": {"trials": 2, "batch": 2, "parameters": {key: {"low": 1, "high": 3}}},
    }
    res = invoke("tune", write(tmp_path / "t.toml", data), "--out", tmp_path / "o")
    one_line_error(res, f"tuning.parameters.{key}", needle)
    assert not (tmp_path / "o").exists()


def test_variant_set_with_a_bad_index_names_the_run(tmp_path):
    data = {
        "extends": "beuchat-step",
        "duration_s": 1.0,
        "variants": [{"name": "a", "set": {"reference.2.period_s": 3.0}}],
    }
    res = invoke("run", write(tmp_path / "v.toml", data), "--out", tmp_path / "o")
    one_line_error(res, "run a", "reference.2.period_s", "no entry 2")


@pytest.mark.parametrize(
    ("controller", "needles"),
    [
        ({"kind": "indi", "rotor_speeds": "measured"},
         ['rotor_speeds = "measured"', "[sensors] rotor_speeds"]),
        ({"kind": "indi", "rate_gain_1_s": [100.0, 100.0, 10.0]},
         ["rate_gain_1_s: read only with outer = 'cascaded"]),
        ({"kind": "indi", "outer": "cascaded-pid", "k_x": [1.0, 1.0, 1.0]},
         ["k_x: outer = 'cascaded-pid' flies the cascaded"]),
    ],
)  # fmt: skip
def test_indis_keys_out_of_place_are_one_line_from_the_cli(tmp_path, controller, needles):
    """INDI's measured rotor speeds without a sensor, its PID outer loop's rate gain without
    that loop, SE(3)'s gains under the PID's outer loop: exit 2, one line naming the key."""
    data = {"extends": "beuchat-step", "duration_s": 0.5, "controller": controller}
    res = invoke("run", write(tmp_path / "i.toml", data), "--out", tmp_path / "o")
    one_line_error(res, *needles)
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ 2. tuning storage
def _tuning_file(tmp_path):
    data = {
        "extends": "beuchat-step",
        "duration_s": 0.5,
        "tuning": {
            "trials": 2,
            "batch": 2,
            "test_runs": 1,
            "parameters": {"controller.gains.kp_xy_1_s2": {"low": 1, "high": 3}},
        },
    }
    return write(tmp_path / "t.toml", data)


@pytest.mark.parametrize(
    ("url", "needle"),
    [
        ("notaurl", "cannot open it"),
        ("sqlite:////nonexistent-folder/x/study.db", "unable to open database file"),
        ("postgresql://u@localhost/db", "database driver is not installed"),
        ("nosuchdialect://host/db", "cannot open it"),
    ],
)
def test_a_bad_storage_is_refused_before_anything_is_written(tmp_path, url, needle):
    pytest.importorskip("optuna")
    path = _tuning_file(tmp_path)
    res = invoke("tune", path, "--out", tmp_path / "new" / "o", "--storage", url)
    one_line_error(res, "--storage", url, needle)
    assert not (tmp_path / "new").exists()  # nothing made, so no URL saved


def test_a_bad_storage_never_replaces_a_good_one_and_tuning_without_variants_flies(tmp_path):
    pytest.importorskip("optuna")
    path = _tuning_file(tmp_path)
    out = tmp_path / "o"
    res = invoke("tune", path, "--out", out)
    assert res.exit_code == 0, res.output
    meta = (out / "tuning.json").read_text()
    assert "tuned: best J" in res.output  # a scenario without variants tunes as "tuned"
    res = invoke("tune", path, "--out", out, "--storage", "notaurl")
    one_line_error(res, "--storage", "notaurl")
    assert (out / "tuning.json").read_text() == meta
    res = invoke("tune", path, "--out", out)  # the folder still works
    assert res.exit_code == 0, res.output


# ------------------------------------------------------------------ 3. a full disk
def _enospc_on(monkeypatch, pattern):
    """Every write of a file whose name contains ``pattern`` fails as on a full disk: in
    rotorlab's own writer and in matplotlib's and Zarr's."""
    import builtins
    import errno

    import matplotlib.figure
    import xarray as xr

    from rotorlab import _io

    def full(name):
        if pattern in str(name):
            raise OSError(errno.ENOSPC, "No space left on device", str(name))

    real_open = builtins.open

    def fake_open(file, mode="r", *a, **k):
        if "w" in mode or "a" in mode:
            full(file)
        return real_open(file, mode, *a, **k)

    monkeypatch.setattr(_io, "open", fake_open, raising=False)
    real_savefig = matplotlib.figure.Figure.savefig

    def savefig(self, fname, *a, **k):
        full(fname)
        return real_savefig(self, fname, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    real_to_zarr = xr.Dataset.to_zarr

    def to_zarr(self, store=None, *a, **k):
        if k.get("region") is not None:
            full(f"{store}/region")
        return real_to_zarr(self, store, *a, **k)

    monkeypatch.setattr(xr.Dataset, "to_zarr", to_zarr)


def _short(tmp_path, **top):
    return write(tmp_path / "s.toml", {"extends": "beuchat-step", "duration_s": 1.0, **top})


@pytest.mark.parametrize("victim", ["log.nc", "metrics.json", "metrics.csv", "position.png",
                                    "scenario.toml"])  # fmt: skip
def test_a_full_disk_in_any_writer_of_a_run_is_one_line_and_keeps_the_old_result(
    tmp_path, monkeypatch, victim
):
    path, out = _short(tmp_path), tmp_path / "out"
    assert invoke("run", path, "--out", out).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    _enospc_on(monkeypatch, victim)
    res = invoke("run", path, "--out", out)
    one_line_error(res, f"--out: could not write the result {out}", "no space left on device",
                   "earlier result is untouched")  # fmt: skip
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]  # no .partial-*


def test_a_full_disk_in_a_comparison_and_a_campaign(tmp_path, monkeypatch):
    variants = [{"name": "a", "set": {}}, {"name": "b", "set": {"vehicle.mass_kg": 0.033}}]
    _enospc_on(monkeypatch, "runs/b/")
    path = _short(tmp_path, variants=variants)
    res = invoke("run", path, "--out", tmp_path / "cmp")
    one_line_error(res, f"could not write the result {tmp_path / 'cmp'}", "no space left")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    monkeypatch.undo()
    _enospc_on(monkeypatch, "region")
    path = _short(tmp_path, campaign={"runs": 2, "keep_worst": False})
    res = invoke("run", path, "--out", tmp_path / "camp")
    one_line_error(res, "could not store chunk run-0000000.csv", "no space left", "--resume")
    assert not list((tmp_path / "camp" / "chunks").iterdir())  # the chunk is not marked done
    monkeypatch.undo()
    res = invoke("run", path, "--out", tmp_path / "camp", "--resume")
    assert res.exit_code == 0, res.output


def test_write_whole_leaves_nothing_partial(tmp_path, monkeypatch):
    from rotorlab._io import WriteError, write_whole

    target = write_whole(tmp_path / "a.txt", "old")
    _enospc_on(monkeypatch, "a.txt")
    with pytest.raises(WriteError, match=r"a\.txt: cannot write it: no space left on device"):
        write_whole(target, "new")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_a_real_full_filesystem(tmp_path):
    """The same on a real 1.5 MB filesystem (where the machine lets the tests mount one):
    HDF5 never writes to it, so no traceback of h5py and no crash."""
    import subprocess

    mnt = tmp_path / "tiny"
    mnt.mkdir()
    ok = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1500k", "tmpfs", str(mnt)],
                        capture_output=True).returncode == 0  # fmt: skip
    if not ok:
        pytest.skip("this machine does not let the tests mount a tmpfs")
    try:
        path = _short(tmp_path, duration_s=10.0)  # ~0.5 MB of log: fits once, not twice
        assert invoke("run", path, "--out", mnt / "r").exit_code == 0
        before = {p.name: p.read_bytes() for p in (mnt / "r").iterdir()}
        res = invoke("run", path, "--out", mnt / "r")
        one_line_error(res, "no space left on device", "earlier result is untouched")
        assert {p.name: p.read_bytes() for p in (mnt / "r").iterdir()} == before
        assert [p.name for p in mnt.iterdir()] == ["r"]
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


# ------------------------------------------------------------------ 4. damaged caches
def _cached_function(folder, name):
    """A module ``name`` from ``folder/kern.py`` (one numba function cached on disk)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, folder / "kern.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("damage", ["truncated nbc", "garbled nbc", "empty nbi", "garbled nbi"])
def test_a_damaged_cache_entry_is_discarded_and_compiled_again(tmp_path, damage):
    import warnings

    from rotorlab._jit import CacheWarning

    (tmp_path / "kern.py").write_text(
        "import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return 2.0 * x + 1.0\n"
    )
    assert _cached_function(tmp_path, "kern_a").f(1.0) == 3.0  # compiled and saved
    cache = tmp_path / "__pycache__"
    nbc, nbi = next(cache.glob("*.nbc")), next(cache.glob("*.nbi"))
    victim = nbc if "nbc" in damage else nbi
    raw = victim.read_bytes()
    victim.write_bytes({"truncated": raw[: len(raw) // 3], "empty": b"",
                        "garbled": bytes(b ^ 0x5A for b in raw)}[damage.split()[0]])  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert _cached_function(tmp_path, "kern_b").f(2.0) == 5.0
    msgs = [str(w.message) for w in caught if issubclass(w.category, CacheWarning)]
    if damage == "garbled nbi" and not msgs:
        return  # numba itself reads a garbled index as stale and recompiles (no error)
    assert len(msgs) == 1 and "damaged compiled-code cache entry" in msgs[0], msgs
    assert "compiling it again" in msgs[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the fresh entry loads cleanly
        assert _cached_function(tmp_path, "kern_c").f(3.0) == 7.0


def test_a_cache_that_cannot_be_written_runs_uncached_with_a_warning(tmp_path, monkeypatch):
    import errno
    import warnings

    from numba.core import caching

    from rotorlab._jit import _WARNED, CacheWarning

    (tmp_path / "kern.py").write_text(
        "import numba\n\n@numba.njit(cache=True)\ndef g(x):\n    return x - 1.0\n"
    )

    def full(self, key, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(caching.IndexDataCacheFile, "save", full)
    monkeypatch.setattr("rotorlab._jit._WARNED", set(_WARNED) - {"save"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert _cached_function(tmp_path, "kern_d").g(1.0) == 0.0
    msgs = [str(w.message) for w in caught if issubclass(w.category, CacheWarning)]
    assert msgs == ["rotorlab: cannot write the compiled-code cache (no space left on device); "
                    "running uncached (the next process compiles again)"]  # fmt: skip
    assert not list((tmp_path / "__pycache__").glob("*.nbc"))


@pytest.mark.slow
@pytest.mark.parametrize("case", ["damaged loop", "cache under a file"])
def test_a_damaged_or_unwritable_loop_cache_still_flies(tmp_path, case):
    """The real loop in a fresh process: a truncated .nbc of the compiled beuchat-step loop,
    or a cache folder that cannot be created; one warning line, the same numbers."""
    import os
    import shutil
    import subprocess
    import sys

    from rotorlab._jit import cache_root

    path = _short(tmp_path)
    cache = tmp_path / "cache"
    env = {**os.environ, "ROTORLAB_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-c", "from rotorlab.cli import main; main()", "run", str(path)]
    if case == "damaged loop":
        shutil.copytree(cache_root() / "engines", cache / "engines")  # the suite's loops
        first = subprocess.run([*cmd, "--out", str(tmp_path / "a")], env=env,
                               capture_output=True, text=True)  # fmt: skip
        assert first.returncode == 0, first.stderr
        for nbc in (cache / "engines" / "__pycache__").glob("*run_rows*.nbc"):
            nbc.write_bytes(nbc.read_bytes()[:100])
        needle = "damaged compiled-code cache entry"
    else:
        (tmp_path / "afile").write_text("")
        env["ROTORLAB_CACHE_DIR"] = str(tmp_path / "afile" / "cache")
        needle = "cannot write into the cache folder"
    res = subprocess.run([*cmd, "--out", str(tmp_path / "b")], env=env, capture_output=True,
                         text=True)  # fmt: skip
    assert res.returncode == 0, res.stderr
    warn = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and needle in warn[0], res.stderr
    assert "Traceback" not in res.stderr
    assert (tmp_path / "b" / "log.nc").is_file()


# ------------------------------------------------------------------ 5. colliding names
@pytest.mark.parametrize(
    ("cases", "variants", "needle"),
    [
        (["a--b"], ["c"], "cases.0.name: 'a--b' contains '--'"),
        (["a"], ["b--c"], "variants.0.name: 'b--c' contains '--'"),
        (["x"], ["pid", "PID"], "variants: names must differ in more than upper/lower case"),
        (["Fig8", "fig8"], ["v"], "cases: names must differ in more than upper/lower case"),
        (["a"], ["-b"], "variants.0.name"),
    ],
)
def test_case_and_variant_names_that_would_share_a_folder_are_refused(
    tmp_path, cases, variants, needle
):
    data = {
        "extends": "beuchat-step",
        "duration_s": 1.0,
        "cases": [{"name": n} for n in cases],
        "variants": [{"name": n} for n in variants],
    }
    res = invoke("run", write(tmp_path / "s.toml", data), "--out", tmp_path / "o")
    one_line_error(res, needle)


def test_pair_keys_are_one_to_one():
    """Names without '--' that do not start with '-': <case>--<variant> names one pair."""
    from hypothesis import given
    from hypothesis import strategies as st

    from rotorlab.experiments.scenario import ChangeSet, pair_key

    name = st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,6}", fullmatch=True).filter(
        lambda n: "--" not in n
    )

    @given(name, name, name, name)
    def check(c1, v1, c2, v2):
        k1 = pair_key(ChangeSet(name=c1), ChangeSet(name=v1))
        k2 = pair_key(ChangeSet(name=c2), ChangeSet(name=v2))
        assert (k1 == k2) == ((c1, v1) == (c2, v2))

    check()


# ------------------------------------------------------------------ 6. user blocks
def _with_block(tmp_path, family, kind, name="u.toml", **top):
    import tomllib

    from rotorlab.experiments.scenario import SCENARIO_DIR

    data = tomllib.loads((SCENARIO_DIR / "beuchat-step.toml").read_text())
    data.update(duration_s=1.0, **top)
    data[family] = {"kind": f"rotorlab_testblocks.hostile:{kind}"}
    return write(tmp_path / name, data)


@pytest.mark.parametrize(
    ("family", "kind", "needles"),
    [
        ("controller", "bad-none", ["controller 'rotorlab_testblocks.hostile:bad-none'",
                                    "returned NoneType, not a rotorlab.blocks.Block"]),
        ("controller", "bad-dict", ["returned dict, not a rotorlab.blocks.Block"]),
        ("controller", "bad-write", ["kernel outer", "write_past_state",
                                     "index 5 is out of bounds", "its state 2"]),
        ("controller", "bad-read", ["kernel outer", "read_past_params", "IndexError"]),
        ("disturbance", "bad-wide", ["disturbance 'rotorlab_testblocks.hostile:bad-wide'",
                                     "kernel dist", "index 3 is out of bounds", "its state 2"]),
    ],
)  # fmt: skip
def test_user_blocks_that_break_the_contract_are_refused_naming_the_block(
    tmp_path, family, kind, needles
):
    res = invoke("run", _with_block(tmp_path, family, kind), "--out", tmp_path / "o")
    one_line_error(res, *needles)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind", ["bad-half", "bad-99"])
def test_a_status_the_engine_does_not_know_stops_naming_the_block(tmp_path, kind):
    """Python driver (the compiled loop: the slow test below); the same template code."""
    import rotorlab as rl
    from rotorlab.status import Status

    scn = load_scenario(_with_block(tmp_path, "controller", kind))
    res = rl.simulate(scn, engine="python")
    assert res.statuses == (Status.CONTROLLER_BAD_STATUS,)
    assert "not a known integer code" in res.messages[0]
    assert f"controller 'rotorlab_testblocks.hostile:{kind}'" in res.messages[0]


@pytest.mark.slow
def test_a_status_the_engine_does_not_know_in_the_compiled_loop(tmp_path):
    for kind in ("bad-half", "bad-99"):
        res = invoke("run", _with_block(tmp_path, "controller", kind, name=f"{kind}.toml"),
                     "--out", tmp_path / kind)  # fmt: skip
        assert res.exit_code == 1, res.output  # stopped early, not "complete"
        assert "controller_bad_status" in res.output and kind in res.output
        assert "reached the final time" not in res.output


# ------------------------------------------------------------------ 7. extends that switches
def _vehicle_file(path, mass_kg=0.034):
    from rotorlab.vehicles import load_vehicle

    v = load_vehicle("crazyflie").model_dump(mode="json")
    v.update(name="mine", mass_kg=mass_kg)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write(path, {k: x for k, x in v.items() if x is not None})


def test_a_child_may_switch_vehicle_source_and_controller_kind(tmp_path):
    _vehicle_file(tmp_path / "veh" / "mine.toml")
    child = write(tmp_path / "child.toml", {
        "extends": "beuchat-step", "duration_s": 1.0, "vehicle": {"file": "veh/mine.toml"},
        "controller": {"kind": "lpid"}})  # fmt: skip
    scn = load_scenario(child)
    assert scn.vehicle.preset is None and scn.vehicle.resolve().mass_kg == 0.034
    assert scn.controller.kind == "lpid"  # the parent's cascaded-pid gains were dropped
    grandchild = write(tmp_path / "sub" / "g.toml", {
        "extends": "../child.toml", "vehicle": {"preset": "crazyflie"},
        "controller": {"kind": "lqr-outer", "lqr": {"preset": "crazyflie-outer"}}})  # fmt: skip
    scn = load_scenario(grandchild)
    assert scn.vehicle.file is None and scn.vehicle.resolve().mass_kg == 0.032
    assert scn.controller.kind == "lqr-outer"
    other = write(tmp_path / "d.toml", {"extends": "beuchat-gust", "disturbance": {"kind": "none"}})
    with pytest.raises(ScenarioError, match="unknown disturbance kind 'none'"):
        load_scenario(other)


def test_unset_removes_a_parents_key_and_refuses_one_it_does_not_have(tmp_path):
    base = load_scenario("beuchat-step")
    assert base.batch.perturb.mass_rel == 0.05
    child = write(
        tmp_path / "c.toml",
        {"extends": "beuchat-step", "unset": ["batch.perturb", "controller.gains.yaw_rate"]},
    )
    scn = load_scenario(child)
    assert scn.batch.perturb.mass_rel == 0.0 and scn.controller.gains.yaw_rate is None
    for unset, needle in ((["batch.nothing"], "'batch.nothing' is not a key"),
                          ("batch", "must be a list of dotted keys")):  # fmt: skip
        bad = write(tmp_path / "bad.toml", {"extends": "beuchat-step", "unset": unset})
        with pytest.raises(ScenarioError, match=needle):
            load_scenario(bad)
    plain = write(tmp_path / "p.toml", {"duration_s": 1.0, "vehicle": {"preset": "crazyflie"},
                                        "unset": ["batch"]})  # fmt: skip
    with pytest.raises(ScenarioError, match="only a file with extends can unset"):
        load_scenario(plain)


def test_a_child_campaign_reports_under_its_own_name(tmp_path):
    child = write(tmp_path / "my-campaign.toml", {"extends": "hexa-fault-campaign",
                                                  "campaign": {"runs": 4}})  # fmt: skip
    scn = load_scenario(child)
    parent = load_scenario("hexa-fault-campaign")
    assert scn.name == "my-campaign" and scn.description == "Extends hexa-fault-campaign."
    assert scn.report.title == "" and parent.report.title
    named = write(tmp_path / "n.toml", {"extends": "hexa-fault-campaign", "name": "mine",
                                        "description": "my words"})  # fmt: skip
    assert (load_scenario(named).name, load_scenario(named).description) == ("mine", "my words")


# ------------------------------------------------------------------ 8. relative paths
def test_relative_files_are_read_from_the_scenario_files_folder(tmp_path, monkeypatch):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "cmd.csv").write_text("t_s,f1,f2,f3,f4\n0,0.08,0.08,0.08,0.08\n")
    _vehicle_file(tmp_path / "data" / "mine.toml")
    scn_path = write(
        tmp_path / "cfg" / "open.toml",
        {
            "duration_s": 0.5,
            "vehicle": {"file": "../data/mine.toml"},
            "controller": {"kind": "open-loop", "file": "../data/cmd.csv"},
            "variants": [{"name": "v", "set": {"controller.file": "../data/cmd.csv"}}],
        },
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # not the scenario's folder
    scn = load_scenario(scn_path)
    assert scn.controller.file == str(tmp_path / "cfg" / ".." / "data" / "cmd.csv")
    assert scn.variants[0].set["controller.file"] == scn.controller.file
    assert scn.vehicle.resolve().mass_kg == 0.034
    from rotorlab.experiments.runner import build

    build(scn.run_of(None, scn.variants[0]))  # the open-loop table reads its file
    missing = write(tmp_path / "cfg" / "missing.toml", {
        "duration_s": 0.5, "vehicle": {"preset": "crazyflie"},
        "controller": {"kind": "open-loop", "file": "nope.csv"}})  # fmt: skip
    res = invoke("run", missing, "--out", tmp_path / "o")
    one_line_error(res, "controller.file: no such file", str(tmp_path / "cfg" / "nope.csv"))


# ------------------------------------------------------------------ 9. foreign entries
@pytest.mark.parametrize("foreign", ["NOTES.md", "nested result", "data folder"])
def test_replacing_a_result_never_deletes_what_rotorlab_did_not_write(tmp_path, foreign):
    path, out = _short(tmp_path), tmp_path / "out"
    assert invoke("run", path, "--out", out, "--no-plots").exit_code == 0
    if foreign == "NOTES.md":
        (out / "NOTES.md").write_text("my notes")
        needle = "NOTES.md"
    elif foreign == "nested result":
        assert invoke("run", path, "--out", out / "inner", "--no-plots").exit_code == 0
        needle = "inner/"
    else:
        (out / "mine").mkdir()
        (out / "mine" / "x.csv").write_text("1")
        needle = "mine/"
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    res = invoke("run", path, "--out", out, "--no-plots")
    one_line_error(res, "entries rotorlab did not write", needle, "move them out")
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before


def test_an_out_that_is_a_link_replaces_the_result_it_points_to(tmp_path):
    path, real = _short(tmp_path), tmp_path / "real"
    assert invoke("run", path, "--out", real, "--no-plots").exit_code == 0
    link = tmp_path / "link"
    link.symlink_to(real)
    res = invoke("run", path, "--out", link, "--no-plots", "--seed", "3")
    assert res.exit_code == 0, res.output
    assert link.is_symlink() and link.resolve() == real.resolve()
    assert "seed = 3" in (real / "scenario.toml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real", "s.toml"]


# ------------------------------------------------------------------ 10. feedback
def test_progress_on_a_pipe_prints_lines_also_while_nothing_finishes():
    import io
    import time

    from rotorlab.progress import Progress

    stream = io.StringIO()
    with Progress(10_000, unit="run", desc="batch", stream=stream, tty=False, every_s=0.05) as p:
        time.sleep(0.17)  # one long phase: no run finished yet
        p.update(4000)
        p.set_postfix_str("failed 2")
        time.sleep(0.12)
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 4, lines
    assert lines[0].startswith("batch: 0/10,000 runs (0 %), 0 s")
    assert any("4,000/10,000 runs (40 %)" in ln and "left (failed 2)" in ln for ln in lines)


def test_a_dask_campaign_without_workers_says_so_and_goes_on_when_one_comes(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    import threading
    import time

    from distributed import LocalCluster

    from rotorlab.experiments import campaign as camp

    monkeypatch.setattr(camp, "DASK_POLL_S", 0.3)
    monkeypatch.setattr(camp, "DASK_SAY_EVERY_S", 0.6)
    scn = load_scenario(_short(tmp_path, campaign={"runs": 2, "keep_worst": False}))
    heard: list[str] = []
    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        done: list = []
        thread = threading.Thread(
            target=lambda: done.append(
                camp.run_campaign(
                    scn, tmp_path / "c", scheduler=cluster.scheduler_address, notify=heard.append
                )
            )
        )
        thread.start()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(heard) < 2:
            time.sleep(0.05)
        assert len(heard) >= 2, heard  # said at once, and said again
        assert "no worker is connected to the Dask scheduler" in heard[0]
        assert "1 chunk left" in heard[0]
        cluster.scale(1)
        thread.join(timeout=120)
    assert done and done[0].flown_chunks == 1


def test_ctrl_c_in_a_campaign_prints_the_resume_command(tmp_path, monkeypatch):
    from rotorlab.experiments import campaign as camp

    path = _short(tmp_path, campaign={"runs": 2, "keep_worst": False})

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(camp, "run_chunk", interrupted)
    res = invoke("run", path, "--out", tmp_path / "c", "--runs", "2")
    assert res.exit_code == 130
    assert (f"continue with: rotorlab run {path} --out {tmp_path / 'c'} --resume --runs 2"
            in res.output), res.output  # fmt: skip


# ------------------------------------------------------------------ 11. smaller ones
@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("a = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
        ("a = " + "[" * 100 + "]" * 100 + "\n", "nested more than 32 deep"),
        ("x = 1\n" + "".join(f"[{'.'.join(['t'] * k)}]\n" for k in range(1, 40)),
         "nested more than 32 deep"),
    ],
)  # fmt: skip
def test_deeply_nested_toml_is_one_line(tmp_path, text, needle):
    path = tmp_path / "deep.toml"
    path.write_text(text)
    one_line_error(invoke("run", path, "--out", tmp_path / "o"), "deep.toml", needle)


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    from rotorlab.experiments.scenario import SCENARIO_DIR

    raw = (SCENARIO_DIR / "beuchat-step.toml").read_bytes()
    (tmp_path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + raw)
    assert load_scenario(tmp_path / "bom.toml") == load_scenario("beuchat-step")


@pytest.mark.parametrize(
    ("changes", "needles"),
    [
        ({"rotor_x_m": [0.1, -0.1, 0.1]}, ["rotor_x_m has 3 entries", "rotor_y_m 4"]),
        ({"rotor_c_m": [0.01] * 5}, ["rotor_c_m has 5 entries", "rotor_x_m 4"]),
        ({"thrust_min_N": [0.0, 0.0, 0.2, 0.0]}, ["rotor 3: thrust_min_N = 0.2 must be <"]),
    ],
)
def test_vehicle_messages_name_the_field_and_count_rotors_from_one(tmp_path, changes, needles):
    from rotorlab.vehicles import load_vehicle

    data = {k: v for k, v in load_vehicle("crazyflie").model_dump(mode="json").items()
            if v is not None}  # fmt: skip
    data.update(changes)
    path = write(tmp_path / "v.toml", data)
    scn = write(tmp_path / "s.toml", {"extends": "beuchat-step", "vehicle": {"file": "v.toml"}})
    line = one_line_error(invoke("run", scn, "--out", tmp_path / "o"), *needles)
    assert "thrust_min_N has" not in line
    assert path.exists()


def test_a_hover_that_takes_most_of_the_thrust_warns(tmp_path):
    from rotorlab.experiments.runner import HOVER_SHARE_WARN, build, setup_warnings

    base = load_scenario("beuchat-step").with_changes(duration_s=0.5)
    assert not any("hovering takes" in w for w in setup_warnings(build(base)))
    heavy = base.with_changes(**{"vehicle.mass_kg": 0.032 * 0.80 / 0.491})  # 80 % of f_max
    warned = [w for w in setup_warnings(build(heavy)) if "hovering takes" in w]
    assert len(warned) == 1 and "80 % of rotor" in warned[0]
    assert f"more than {100 * HOVER_SHARE_WARN:.0f} %" in warned[0]


def test_the_mass_bounds_are_the_same_in_vehicles_and_campaigns(tmp_path):
    from rotorlab.plants import VEHICLE_DISPERSIBLE
    from rotorlab.vehicles.model import MASS_MAX_KG, MASS_MIN_KG

    decl = next(d for d in VEHICLE_DISPERSIBLE if d.name == "vehicle.mass_kg")
    assert (decl.lower, decl.upper) == (MASS_MIN_KG, MASS_MAX_KG)
    for bad in (MASS_MIN_KG / 2, MASS_MAX_KG * 2):
        with pytest.raises(ScenarioError, match=r"vehicle\.mass_kg"):
            load_scenario("beuchat-step").with_changes(**{"vehicle.mass_kg": bad}).vehicle.resolve()


def test_a_long_legal_out_name_works(tmp_path):
    path = _short(tmp_path)
    out = tmp_path / ("r" * 250)
    for _ in range(2):  # a new folder, then a replacement (the .partial/.old siblings)
        res = invoke("run", path, "--out", out, "--no-plots")
        assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, "s.toml"])


def test_batch_metrics_say_they_are_medians_and_counts_are_integers(tmp_path):
    path, out = _short(tmp_path), tmp_path / "o"
    assert invoke("run", path, "--out", out, "--batch", "3", "--no-plots").exit_code == 0
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["statistic"].startswith("median over the 3 runs")
    assert meta["metrics"]["n_runs"] == 3 and isinstance(meta["metrics"]["n_runs"], int)
    assert isinstance(meta["metrics"]["n_complete"], int)
    assert invoke("run", path, "--out", out, "--no-plots").exit_code == 0
    assert "statistic" not in json.loads((out / "metrics.json").read_text())


def test_status_prints_as_the_readme_says():
    import rotorlab as rl
    from rotorlab.status import Status

    res = rl.simulate(load_scenario("beuchat-step").with_changes(duration_s=0.5))
    assert repr(res.status) == "<Status.COMPLETE: 0>" and str(res.status) == "complete"
    assert res.message == "complete: 1 run(s) reached the final time"
    assert f"{Status.TUMBLED}" == "tumbled" and int(Status.TUMBLED) == 6
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    assert ('# Status.COMPLETE (print shows "complete"), "complete: 1 run(s) reached the final '
            'time"') in readme  # fmt: skip


# ------------------------------------------------------------------ 12. docs
def _readme_block_files(tmp_path):
    """The README's 'Write your own block' controller and scenario, written as printed."""
    import re

    text = (Path(__file__).parents[1] / "README.md").read_text()
    section = text[text.index("### Write your own block") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    console = re.search(r"```console\n\$ cat my\.toml\n(.*?)\$ (PYTHONPATH=.*?)\n```",
                        section, re.S)  # fmt: skip
    (tmp_path / "mypkg").mkdir()
    (tmp_path / "mypkg" / "__init__.py").write_text("")
    (tmp_path / "mypkg" / "blocks.py").write_text(code)
    (tmp_path / "my.toml").write_text(console.group(1))
    return console.group(2)


def test_the_readme_controller_flies_as_printed(tmp_path, monkeypatch):
    import sys

    import rotorlab as rl

    _readme_block_files(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    try:
        scn = load_scenario("my.toml").with_changes(duration_s=3.0)
        assert scn.controller.kind == "mypkg.blocks:my-pd" and scn.controller.kp == 5.0
        res = rl.simulate(scn, engine="python")
        assert res.ok, res.message
        err = res.dataset["p_W"].values[0, -1] - res.dataset["p_ref_W"].values[0, -1]
        assert float(abs(err).max()) < 0.05  # holds the step's set-point at 3 s
    finally:
        sys.modules.pop("mypkg.blocks", None)
        sys.modules.pop("mypkg", None)


@pytest.mark.slow
def test_the_readme_controller_command_runs_compiled(tmp_path):
    import os
    import shlex
    import subprocess

    command = _readme_block_files(tmp_path)
    env_part, *argv = shlex.split(command)
    key, value = env_part.split("=", 1)
    env = {**os.environ, key: value}
    res = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "complete: 1 run(s) reached the final time" in res.stdout
    assert (tmp_path / "out" / "my-pd" / "log.nc").is_file()


def test_tuning_figures_label_parameters_short_and_unique(tmp_path):
    optuna = pytest.importorskip("optuna")
    import matplotlib.pyplot as plt

    from rotorlab.viz.campaign_plots import short_labels, short_study

    keys = ["controller.pid.nonlinear.position.fal_delta",
            "controller.pid.nonlinear.attitude.fal_delta",
            "controller.pid.attitude_bandwidth_rad_s"]  # fmt: skip
    assert short_labels(keys) == {keys[0]: "position.fal_delta",
                                  keys[1]: "attitude.fal_delta",
                                  keys[2]: "attitude_bandwidth_rad_s"}  # fmt: skip
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study()
    study.optimize(lambda t: sum(t.suggest_float(k, 0.1, 1.0) for k in keys), n_trials=6)
    with pytest.warns(optuna.exceptions.ExperimentalWarning):
        ax = optuna.visualization.matplotlib.plot_parallel_coordinate(short_study(study))
    texts = [t.get_text() for a in ax.figure.axes for t in a.get_xticklabels()]
    assert {"position.fal_delta", "attitude.fal_delta"} <= set(texts), texts
    assert not any(t.startswith("controller.") for t in texts)
    plt.close(ax.figure)


def test_campaign_figures_keep_variant_colours_and_say_what_is_missing(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba

    from rotorlab.viz import campaign_plots as cp

    class Cell:
        def __init__(self, i, variant):
            self.index, self.key, self.case_name, self.variant_name = i, variant, None, variant

    class Plan:
        cells = (Cell(0, "a"), Cell(1, "b"))
        spec = type("S", (), {"metrics": ("rmse_position_m",)})
        scenario = type("Sc", (), {"name": "test"})

    kept = []
    monkeypatch.setattr(cp.plt, "close", kept.append)
    colours = cp._colors(Plan)
    stats = {
        "cells": [
            {
                "key": k,
                "variant": k,
                "failure_rate": f,
                "failure_rate_ci_low": 0.0,
                "failure_rate_ci_high": f + 0.1,
                "saturated_rate": 0.5,
                "saturated_rate_ci": [0.4, 0.6],
            }
            for k, f in (("a", 0.1), ("b", 1.0))
        ]
    }
    cp.failures_figure(Plan, stats, tmp_path / "f.png")
    bars = [p for p in kept[-1].axes[0].patches if p.get_height() > 0]
    faces = {tuple(round(c, 3) for c in b.get_facecolor()[:3]) for b in bars}
    want = {tuple(round(c, 3) for c in to_rgba(colours[v])[:3]) for v in ("a", "b")}
    assert faces == want  # failed and saturated bars in their variant's colour, nothing else
    rows = [
        {"cell": "a", "status": "complete", "rmse_position_m": "0.1"},
        {"cell": "b", "status": "tumbled", "rmse_position_m": ""},
    ]
    cp.box_figure(Plan, rows, tmp_path / "b.png")
    assert "no completed run" in [t.get_text() for t in kept[-1].axes[0].texts]
    monkeypatch.undo()
    for fig in kept:
        plt.close(fig)


# ------------------------------------------------------------------ 13. a fair tuning
def test_a_variant_may_have_its_own_sampler_and_the_report_says_so(tmp_path):
    optuna = pytest.importorskip("optuna")
    from rotorlab.experiments.tuning_core import _sampler
    from rotorlab.experiments.tuning_report import _budget_text, _sampler_text

    scn = load_scenario("malkow-tuned")
    spec = scn.tuning
    assert isinstance(_sampler(spec, 3, "lpid-free"), optuna.samplers.CmaEsSampler)
    assert isinstance(_sampler(spec, 3, "lpid"), optuna.samplers.TPESampler)
    spaces = {v.name: len(spec.space(v.name)) for v in scn.variants}
    assert spaces["lpid-free"] >= max(n for v, n in spaces.items() if v.startswith("nlpid"))
    assert (
        _sampler_text(spec, list(spaces)) == "samplers `cmaes` for lpid-free, `tpe` for the others"
    )
    n = spec.trials
    report = {"variants": {"a": {"trials": n}, "b": {"trials": n}}}
    assert _budget_text(spec, report) == f"{n} trials each"
    report["variants"]["b"]["trials"] = 12
    assert _budget_text(spec, report) == f"a {n}, b 12 trials (tuning.trials = {n})"
    report["variants"]["a"]["trials"] = 12
    assert _budget_text(spec, report) == f"12 trials each (tuning.trials = {n})"
    data = {
        "extends": "beuchat-step",
        "duration_s": 0.5,
        "tuning": {
            "trials": 2,
            "variant_sampler": {"nope": "cmaes"},
            "parameters": {"controller.gains.kp_xy_1_s2": {"low": 1, "high": 3}},
        },
    }
    res = invoke("tune", write(tmp_path / "t.toml", data), "--out", tmp_path / "o")
    one_line_error(res, "tuning.variant_sampler.nope: not a variant")


def test_tuned_keys_are_checked_together(tmp_path):
    """``x.ki`` alone cannot create the unset table x (its kp is required); tuned with
    ``x.kp`` it can, in either order."""
    from rotorlab.experiments.scenario import TuneParameter
    from rotorlab.experiments.tuning_core import _check_space

    scn = load_scenario("malkow-tuned")
    lpid = next(v for v in scn.variants if v.name == "lpid")
    for keys, ok in ((["x.ki", "x.kp"], True), (["x.kp", "x.ki"], True), (["x.ki"], False)):
        params = {f"controller.pid.{k}": {"low": 1.0, "high": 2.0} for k in keys}
        space = {k: TuneParameter(**v) for k, v in params.items()}
        spec = scn.tuning.model_copy(update={"variant_parameters": {"lpid": space}})
        if ok:
            _check_space(scn, spec, lpid)
        else:
            with pytest.raises(ScenarioError, match=r"variant_parameters\.lpid\.controller\.pid"
                               r"\.x\.ki: controller\.pid\.x\.kp: Field required"):  # fmt: skip
                _check_space(scn, spec, lpid)


def test_bench_announces_each_phase(monkeypatch):
    """`rotorlab bench` takes minutes: each phase says so as it starts (stderr)."""
    from rotorlab import bench
    from rotorlab.experiments import runner

    monkeypatch.setattr(runner, "run_compiled", lambda *a, **k: None)
    monkeypatch.setattr(runner, "build", lambda scn, batch=1: type(
        "S", (), {"clock": type("C", (), {"n_steps": 10}), "batch": batch})())  # fmt: skip
    monkeypatch.setattr(bench, "reference_loop", lambda *a: 1.0)
    monkeypatch.setattr(bench, "_reference_rate", lambda *a: 1.0)
    monkeypatch.setattr(bench, "batch_rate", lambda *a: [1.0])
    monkeypatch.setattr(bench, "measure_compile", lambda: (1.0, 0.1))
    monkeypatch.setattr(bench, "measure_rotorpy", lambda *a: None)
    heard: list[str] = []
    bench.run_benchmarks(repeats=1, batch_size=2, quick=True, notify=heard.append)
    phases = [h.split(" (")[0].split(",")[0].split(" of ")[0] for h in heard]
    assert phases == [
        "bench: P1 single vehicle", "bench: P2 batch", "bench: P6 realistic batches",
        "bench: P7 SE(3) and rotor aerodynamics batches",
        "bench: P3 first compile and cached load", "bench: the RotorPy peer",
    ], phases  # fmt: skip


def test_a_moved_tuning_folder_continues_from_its_own_study(tmp_path):
    pytest.importorskip("optuna")
    path = _tuning_file(tmp_path)
    assert invoke("tune", path, "--out", tmp_path / "a").exit_code == 0
    (tmp_path / "a").rename(tmp_path / "b")
    res = invoke("tune", path, "--out", tmp_path / "b", "--trials", "3")
    assert res.exit_code == 0, res.output
    assert "1 trials flown, 2 kept from before" in res.output, res.output
    assert not (tmp_path / "a").exists()  # no new database at the old place


@pytest.mark.parametrize(
    ("key", "spec", "needle"),
    [
        ("vehicle.com_offset_m", {"dist": "choice", "values": ["a", "b"]},
         "choice value 'a' is not of the kind of vehicle.com_offset_m's value"),
        ("vehicle.mass_kg", {"dist": "choice", "values": [0.03, "heavy"]},
         "choice value 'heavy' is not of the kind"),
        ("vehicle.com_offset_m.0", {"dist": "uniform", "low": -0.01, "high": 0.01},
         "vehicle.com_offset_m is dispersed as a whole"),
    ],
)  # fmt: skip
def test_dispersions_of_the_wrong_kind_are_refused(tmp_path, key, spec, needle):
    with pytest.raises(ScenarioError, match=f"campaign.dispersions.{key}: .*{needle}"):
        plan_campaign(_campaign(tmp_path, {key: spec}))
    ok = _campaign(
        tmp_path, {"initial.p_W_m": {"dist": "choice", "values": [[0, 0, 1], [0.1, 0, 1]]}}
    )
    assert plan_campaign(ok).run_scenario(0, 1).initial.p_W_m in ((0, 0, 1), (0.1, 0, 1))


@pytest.mark.parametrize("overrides", [3, "x", [1, 2]])
def test_vehicle_overrides_that_are_not_a_table(overrides):
    with pytest.raises(ScenarioError, match="overrides: must be a table of vehicle fields"):
        load_scenario("beuchat-step").with_changes(**{"vehicle.overrides": overrides})


def test_out_names_that_cannot_be_made_are_refused_before_flying(tmp_path):
    path = _short(tmp_path)
    res = invoke("run", path, "--out", tmp_path / ("x" * 300))
    one_line_error(res, "is 300 bytes long; a file system takes at most 255")
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    res = invoke("run", path, "--out", tmp_path / "loop1")
    one_line_error(res, "is a symbolic link that cannot be followed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["loop1", "loop2", "s.toml"]


@pytest.mark.parametrize("url", ["sqlite://", "sqlite:///:memory:"])
def test_an_in_memory_storage_is_refused(tmp_path, url):
    pytest.importorskip("optuna")
    res = invoke("tune", _tuning_file(tmp_path), "--out", tmp_path / "o", "--storage", url)
    one_line_error(res, "is an in-memory database: it keeps nothing")
    assert not (tmp_path / "o").exists()


_PARTS = ["vehicle", "faults", "0", "2", "t_s", "reference", "period_s", "motor_tau_s",
          "mass_kg", "overrides", "controller", "gains", "x"]  # fmt: skip


def test_any_dotted_change_is_accepted_or_one_scenario_error():
    """The class, not the examples: random keys from the scenario's vocabulary with values of
    every kind either give a valid scenario or one ScenarioError line (a fuzz of 4,000 found
    two other outcomes, fixed)."""
    from hypothesis import example, given, settings
    from hypothesis import strategies as st

    scn = load_scenario("beuchat-step")
    keys = st.lists(st.sampled_from(_PARTS), min_size=1, max_size=3).map(".".join)
    values = st.one_of(
        st.floats(allow_nan=True),
        st.integers(),
        st.text(max_size=3),
        st.booleans(),
        st.none(),
        st.lists(st.integers(), max_size=3),
        st.dictionaries(st.sampled_from(["a", "kp"]), st.integers(), max_size=2),
    )

    @settings(max_examples=300, derandomize=True)  # its examples vary with hypothesis versions
    @given(keys, values)
    @example("vehicle.motor_tau_s", None)  # found by CI's draw (a TypeError), now one line
    @example("vehicle.motor_tau_s", [True, 0.1, 0.1, 0.1])
    def check(key, value):
        try:
            scn.with_changes(**{key: value}).vehicle.resolve()
        except ScenarioError as exc:
            assert "\n" not in str(exc) and str(exc)

    check()


@pytest.mark.parametrize("value", ["soon", "0", "-5", "inf"])
def test_a_bad_progress_interval_is_one_line(tmp_path, monkeypatch, value):
    monkeypatch.setenv("ROTORLAB_PROGRESS_EVERY_S", value)
    res = invoke("run", _short(tmp_path), "--out", tmp_path / "o")
    one_line_error(res, "ROTORLAB_PROGRESS_EVERY_S: must be a number of seconds > 0", repr(value))
    assert not (tmp_path / "o").exists()
