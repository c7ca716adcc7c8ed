"""The ``rotorlab`` command.

``rotorlab run SCENARIO_OR_BUILTIN --out DIR [--seed N] [--batch N]`` writes into DIR:
``scenario.toml`` (resolved), ``log.nc``, ``metrics.json``, ``metrics.csv`` and the PNG plots.
``rotorlab list`` shows vehicle presets and built-in scenarios; ``rotorlab bench`` measures
the engine's speed. A user mistake gives one readable line and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from rotorlab.experiments.output import json_safe
from rotorlab.experiments.scenario import ScenarioError
from rotorlab.vehicles.model import VehicleError

USER_ERRORS = (ScenarioError, VehicleError, ValueError)
MAX_VALIDITY_S = 600.0
"""Longest ``rotorlab validity --duration-s`` [s]."""
MAX_WIND_SAMPLES = 100_000_000
"""Most samples ``rotorlab wind`` draws (--duration-s × --rate-hz)."""


def _fail(msg: str) -> None:
    click.echo(f"error: {msg}", err=True)
    sys.exit(2)


def _one_line(exc: BaseException | str) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


class _Group(click.Group):
    """Every command's user errors, file-system errors and memory exhaustion end in one line
    on stderr and exit code 2 (Ctrl-C: exit 130); only a bug shows a traceback."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except click.UsageError as exc:
            where = exc.ctx.command_path if exc.ctx is not None else "rotorlab"
            _fail(f"{_one_line(exc.format_message())} (see '{where} --help')")
        except USER_ERRORS as exc:
            _fail(_one_line(exc))
        except OSError as exc:
            where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
            _fail(f"{exc.strerror or _one_line(exc)}{where}")
        except EOFError as exc:  # click would print a bare "Aborted!"
            _fail(f"a file ended early ({_one_line(exc) or 'EOFError'}): it is truncated")
        except MemoryError:
            _fail(
                "out of memory: the request is too large for this machine (shorten the run, "
                "lower the log rate or the batch size)"
            )
        except KeyboardInterrupt:
            click.echo("interrupted (no result was replaced)", err=True)
            sys.exit(130)


def _notify(msg: str) -> None:
    click.echo(msg, err=True)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="rotorlab")
def main() -> None:
    """rotorlab — model, simulate, linearise and control N-rotor vehicles.

    Scenarios: a bare name (beuchat-step) or builtin:NAME is a built-in scenario; a path
    (./x, dir/x.toml, x.toml) is a file. The first run of a block combination compiles its
    closed loop (~10-30 s, said on stderr); later runs load it from the cache.
    """
    import warnings

    from rotorlab._jit import CacheWarning

    def show(message: Any, category: Any, *args: Any, **kwargs: Any) -> None:
        if issubclass(category, CacheWarning):
            click.echo(f"warning: {_one_line(message)}", err=True)
        else:
            default_show(message, category, *args, **kwargs)

    default_show = warnings.showwarning
    if not getattr(default_show, "_rotorlab", False):
        show._rotorlab = True  # type: ignore[attr-defined]
        warnings.showwarning = show


@main.command("list")
def list_cmd() -> None:
    """List vehicle presets and built-in scenarios."""
    import warnings

    from rotorlab.experiments.scenario import list_builtin, load_scenario
    from rotorlab.vehicles.model import list_presets, load_vehicle

    click.echo("vehicle presets:")
    for name in list_presets():
        with warnings.catch_warnings(record=True):  # a published inertia's stated warning
            warnings.simplefilter("always")
            v = load_vehicle(name)
        click.echo(f"  {name:16s} N={v.n_rotors}  m={v.mass_kg:g} kg  {v.description}")
    from rotorlab.blocks import REGISTRIES

    click.echo("blocks (family: kinds; yours register through the 'rotorlab.blocks' entry point):")
    for family, reg in REGISTRIES.items():
        click.echo(f"  {family:12s} {', '.join(reg.kinds())}")
    click.echo("built-in scenarios:")
    for name in list_builtin():
        s = load_scenario(name)
        text = " ".join((s.report.title or s.description).split())
        first = text if len(text) <= 100 else text[:99] + "…"
        cells = len(s.comparison_runs())
        runs = f", {cells} runs" if s.is_comparison else ""
        if s.campaign is not None and s.tuning is None:
            runs = f", campaign {cells} × {s.campaign.runs} runs"
        if s.tuning is not None:
            runs = f", tuning (rotorlab tune) {len(s.variants) or 1} × {s.tuning.trials} trials"
        click.echo(f"  {name:24s} {s.duration_s:g} s{runs}  {first}")


@main.command("run")
@click.argument("scenario")
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False),
    help=(
        "Output folder. Written whole beside it, then renamed into place: a previous rotorlab "
        "result there is replaced, an interrupted run leaves it untouched, and a non-empty "
        "folder that is not a rotorlab result is refused."
    ),
)
@click.option("--seed", type=int, default=None, help="Override the scenario seed.")
@click.option("--batch", type=int, default=None, help="Run N perturbed copies (batch.perturb).")
@click.option(
    "--engine",
    type=click.Choice(["compiled", "python"]),
    default="compiled",
    show_default=True,
    help="Compiled engine or the Python loop driver.",
)
@click.option("--no-plots", is_flag=True, help="Skip the PNG plots.")
@click.option("--runs", type=int, default=None, help="Campaigns: runs per cell (campaign.runs).")
@click.option(
    "--resume",
    is_flag=True,
    help="Campaigns: continue the campaign already in --out (finished chunks are kept).",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDR",
    help="Campaigns: run the chunks on a dask.distributed scheduler (tcp://HOST:PORT).",
)
@click.option("--quiet", is_flag=True, help="No progress bar or compile notes (for scripts).")
def run_cmd(
    scenario: str,
    out_dir: str,
    seed: int | None,
    batch: int | None,
    engine: str,
    no_plots: bool,
    runs: int | None,
    resume: bool,
    scheduler: str | None,
    quiet: bool,
) -> None:
    """Run SCENARIO (a built-in name, builtin:NAME, or a TOML file) and write its folder.

    A scenario with a [campaign] table is a campaign: every case × variant flown
    campaign.runs times with dispersions, stored chunk by chunk (--resume continues a killed
    one), summarised with confidence intervals in report.md.
    """
    from rotorlab.api import run_scenario
    from rotorlab.experiments.scenario import load_scenario

    scn = load_scenario(scenario)
    try:
        o = run_scenario(
            scn,
            out_dir,
            seed=seed,
            batch=batch,
            engine=engine,  # type: ignore[arg-type]
            plots=not no_plots,
            runs=runs,
            resume=resume,
            scheduler=scheduler,
            progress=not quiet,  # a bar on a terminal, a line every 10 s on a pipe
            notify=None if quiet else _notify,
        )
    except KeyboardInterrupt:
        if scn.campaign is None:
            raise
        again = [scenario, "--out", str(out_dir), "--resume"]
        again += [f"--seed {seed}"] if seed is not None else []
        again += [f"--runs {runs}"] if runs is not None else []
        again += [f"--scheduler {scheduler}"] if scheduler else []
        click.echo(
            f"interrupted: the chunks stored so far are kept in {out_dir}; continue with: "
            f"rotorlab run {' '.join(again)}",
            err=True,
        )
        sys.exit(130)
    for line in o.lines:
        click.echo(line)
    if not o.ok:
        sys.exit(1)


@main.command("animate")
@click.argument("folder", type=click.Path(exists=True, file_okay=False))
@click.option(
    "--out",
    "out_file",
    default=None,
    type=click.Path(dir_okay=False),
    help="The video: .mp4 (needs rotorlab[video]) or .gif  [default: FOLDER/flight.mp4, or "
    "flight.gif without imageio-ffmpeg]",
)
@click.option("--speed", type=float, default=1.0, show_default=True, help="Video s per flight s.")
@click.option("--fps", type=float, default=25.0, show_default=True, help="Frames per second.")
@click.option("--case", default=None, help="A comparison's case (default: its first).")
@click.option("--variant", default=None, help="One variant only (default: all, overlaid).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def animate_cmd(
    folder: str,
    out_file: str | None,
    speed: float,
    fps: float,
    case: str | None,
    variant: str | None,
    quiet: bool,
) -> None:
    """Draw a video of what flew in FOLDER (a run's, a world's or a comparison's output of
    rotorlab run): each vehicle with its arms in rotor colours, attitude, trail and reference,
    the time; headless."""
    from rotorlab.viz.animate import AnimateError, animate

    if out_file is None:
        try:
            import imageio_ffmpeg  # noqa: F401

            out_file = str(Path(folder) / "flight.mp4")
        except ImportError:
            out_file = str(Path(folder) / "flight.gif")
    try:
        path = animate(
            folder, out_file, speed=speed, fps=fps, case=case, variant=variant, progress=not quiet
        )
    except (AnimateError, *USER_ERRORS) as exc:
        _fail(str(exc))
        return
    click.echo(f"wrote {path}")


@main.command("tune")
@click.argument("scenario")
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False),
    help="Study folder (created; rerun the same command to continue a killed study).",
)
@click.option(
    "--storage",
    default=None,
    metavar="URL",
    help="Optuna storage URL (default: sqlite:///OUT/study.db).",
)
@click.option("--trials", type=int, default=None, help="Trials per variant (tuning.trials).")
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDR",
    help="Fly each generation's batches on a dask.distributed scheduler.",
)
@click.option("--no-plots", is_flag=True, help="Skip the PNG plots.")
@click.option("--quiet", is_flag=True, help="No progress bar or compile notes (for scripts).")
def tune_cmd(
    scenario: str,
    out_dir: str,
    storage: str | None,
    trials: int | None,
    scheduler: str | None,
    no_plots: bool,
    quiet: bool,
) -> None:
    """Tune the gains of SCENARIO's [tuning] table: one Optuna study per variant, same budget
    and objective, each generation flown as one batch; then the best gains on held-out runs.

    Kill it and run the same command again: finished trials are kept, the study continues.
    """
    from rotorlab.api import campaign_plots
    from rotorlab.experiments.scenario import load_scenario
    from rotorlab.experiments.tuning import run_tuning

    scn = load_scenario(scenario)
    try:
        o = run_tuning(
            scn,
            Path(out_dir),
            storage=storage,
            trials=trials,
            scheduler=scheduler,
            progress=not quiet,
            notify=None if quiet else _notify,
            plots=None if no_plots else campaign_plots(),
        )
    except KeyboardInterrupt:
        again = (
            " ".join(a for a in sys.argv[1:] if a)
            if sys.argv[1:2] == ["tune"]
            else (f"tune {scenario} --out {out_dir}")
        )
        click.echo(
            f"interrupted: the finished trials are kept in {out_dir}; continue with: "
            f"rotorlab {again}",
            err=True,
        )
        sys.exit(130)
    kept = f", {o.kept} kept from before" if o.kept else ""
    click.echo(f"{scn.name}: {o.flown} trials flown{kept} in {o.seconds:.1f} s")
    for v, e in o.report.get("variants", {}).items():
        test = e.get("test", [])
        t = "; ".join(
            f"{x['case']} {x['mean']:.4g} [{x['mean_ci_low']:.4g}, {x['mean_ci_high']:.4g}]"
            for x in test
        )
        click.echo(f"  {v}: best J (train) {e['best_value']:.4g}; test mean {t}")
    click.echo(f"  wrote {out_dir}/: " + " ".join(f.name for f in o.files) + " test/")


def _vehicle(name: str) -> Any:
    from rotorlab.vehicles.model import load_vehicle

    return load_vehicle(name)


def _floats(text: str, option: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(
            f"{text!r} is not a comma-separated list of numbers", param_hint=option
        ) from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise click.BadParameter("needs finite numbers", param_hint=option)
    return vals


def _matrix(name: str, M: Any, rows: list[str], cols: list[str]) -> str:
    width = max(10, *(len(c) for c in cols)) + 1
    lines = [f"{name}:", " " * 12 + "".join(f"{c:>{width}s}" for c in cols)]
    for rname, row in zip(rows, M):
        lines.append(f"{rname:>12s}" + "".join(f"{v:{width}.4g}" for v in row))
    return "\n".join(lines)


@main.command("trim")
@click.option("--vehicle", "vehicle_name", required=True, help="Preset name or vehicle TOML.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def trim_cmd(vehicle_name: str, as_json: bool) -> None:
    """Hover trim: thrusts (S2 eq. 4.1), smallest margin, rotor speeds."""
    from rotorlab.analysis.trim import trim

    try:
        res = trim(_vehicle(vehicle_name))
    except USER_ERRORS as exc:
        _fail(str(exc))
        return
    if as_json:
        click.echo(json.dumps(json_safe(res.to_dict()), indent=2))
        return
    click.echo(f"hover trim of {res.vehicle} (smallest margin to a limit {res.min_margin_N:.6g} N)")
    click.echo(f"{'rotor':>6s} {'thrust [N]':>14s} {'speed [rad/s]':>14s}")
    for i, f in enumerate(res.thrusts_N):
        sp = "-" if res.rotor_speeds_rad_s is None else f"{res.rotor_speeds_rad_s[i]:.6g}"
        click.echo(f"{i + 1:6d} {f:14.6g} {sp:>14s}")


@main.command("linearize")
@click.option("--vehicle", "vehicle_name", required=True, help="Preset name or vehicle TOML.")
@click.option(
    "--inputs", type=click.Choice(["rotors", "actuators"]), default="rotors", show_default=True
)
@click.option("--yaw-deg", type=float, default=0.0, show_default=True, help="Hover yaw.")
@click.option(
    "--model",
    type=click.Choice(["full", "outer", "inner"]),
    default="full",
    show_default=True,
    help="Full 12-state (S2 4.8), outer (4.10) or inner (4.11).",
)
@click.option(
    "--plant",
    type=click.Choice(["euler", "rigid-body"]),
    default="euler",
    show_default=True,
    help="Plant linearised numerically for --model full.",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def linearize_cmd(
    vehicle_name: str, inputs: str, yaw_deg: float, model: str, plant: str, as_json: bool
) -> None:
    """Linear model about hover: A, B, eigenvalues, controllability."""
    from rotorlab.analysis import linearize as L
    from rotorlab.plants import get_plant

    try:
        if not math.isfinite(yaw_deg):
            raise ValueError("--yaw-deg: must be finite")
        v = _vehicle(vehicle_name)
        yaw = math.radians(yaw_deg)
        if model == "full":
            lin = L.linearize(v, plant=get_plant(plant), yaw_rad=yaw, inputs=inputs)  # type: ignore[arg-type]
        elif model == "outer":
            lin = L.outer_model(v, yaw_rad=yaw)
        else:
            lin = L.inner_model(v)
    except USER_ERRORS as exc:
        _fail(str(exc))
        return
    d = lin.to_dict()
    if as_json:
        click.echo(json.dumps(json_safe(d), indent=2))
        return
    click.echo(lin.name)
    click.echo(_matrix("A", lin.A, list(lin.states), list(lin.states)))
    click.echo(_matrix("B", lin.B, list(lin.states), list(lin.inputs)))
    ev = ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" for e in lin.eigenvalues)
    click.echo(f"eigenvalues: {ev}")
    click.echo(
        f"controllable: {lin.controllable} (rank {lin.controllability_rank} of {len(lin.states)})"
    )


@main.command("lqr")
@click.option("--vehicle", "vehicle_name", default=None, help="Preset name or vehicle TOML.")
@click.option(
    "--model",
    type=click.Choice(["full", "outer"]),
    default=None,
    help="full: 12 states on [f_total, tau]; outer: 9 states on [f_total, w_ref].",
)
@click.option("--q", "q_text", default=None, help="Diagonal of Q, in the model's state order.")
@click.option("--r", "r_text", default=None, help="Diagonal of R, in the model's input order.")
@click.option(
    "--rate-hz",
    type=float,
    default=None,
    help="Discrete design at this loop rate (ZOH, then DARE); omit for continuous.",
)
@click.option(
    "--preset",
    type=click.Choice(["template-full", "crazyflie-outer"]),
    default=None,
    help="A course design of docs/sources.md (fills vehicle, model, q, r, rate).",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def lqr_cmd(
    vehicle_name: str | None,
    model: str | None,
    q_text: str | None,
    r_text: str | None,
    rate_hz: float | None,
    preset: str | None,
    as_json: bool,
) -> None:
    """LQR gain, closed-loop eigenvalues and Riccati residual."""
    from rotorlab.analysis import linearize as L
    from rotorlab.analysis.lqr import PRESETS, lqr

    try:
        if preset is not None:
            p = PRESETS[preset]
            vehicle_name = vehicle_name or p["vehicle"]
            model = model or p["model"]
            q = _floats(q_text, "--q") if q_text else p["q"]
            r = _floats(r_text, "--r") if r_text else p["r"]
            rate_hz = rate_hz if rate_hz is not None else p["rate_hz"]
        else:
            if vehicle_name is None or model is None or q_text is None or r_text is None:
                raise ValueError("give --vehicle, --model, --q and --r (or --preset)")
            q, r = _floats(q_text, "--q"), _floats(r_text, "--r")
        assert vehicle_name is not None
        v = _vehicle(vehicle_name)
        lin = L.hover_model(v, inputs="actuators") if model == "full" else L.outer_model(v)
        res = lqr(lin, q, r, rate_hz=rate_hz)
        sep = None
        if model == "outer":
            from rotorlab.analysis.lqr import (
                continuous_eigenvalues,
                rate_loop_eigenvalues,
                time_scale_separation,
            )
            from rotorlab.control.cascaded_pid import CascadedPIDGains, resolve_gains

            gains = resolve_gains(CascadedPIDGains(), v, 500.0)
            sep = time_scale_separation(
                rate_loop_eigenvalues(v, gains), continuous_eigenvalues(res)
            )
    except (*USER_ERRORS, click.BadParameter) as exc:
        _fail(exc.format_message() if isinstance(exc, click.BadParameter) else str(exc))
        return
    if as_json:
        out = res.to_dict()
        if sep is not None:
            out["time_scale_separation"] = sep
        click.echo(json.dumps(json_safe(out), indent=2))
        return
    kind = "continuous" if rate_hz is None else f"discrete at {rate_hz:g} Hz (ZOH + DARE)"
    click.echo(f"LQR on {lin.name}, {kind}; Riccati residual {res.riccati_residual:.2e}")
    click.echo(_matrix("K", res.K, list(res.inputs), list(res.states)))
    ev = ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" for e in res.closed_loop_eigenvalues)
    click.echo(f"closed-loop eigenvalues: {ev}")
    if sep is not None:
        click.echo(
            "time-scale separation (S2 §4.3.2, inner rate PIDs of the default tuning rule at "
            f"500 Hz): slowest inner {sep['slowest_inner_rad_s']:.4g} rad/s, fastest outer "
            f"{sep['fastest_outer_rad_s']:.4g} rad/s, ratio {sep['ratio']:.3g} "
            f"({'ok' if sep['ratio'] >= 5 else 'below the 5-10x S2 asks for'})"
        )


@main.command("validity")
@click.option("--vehicle", "vehicle_name", required=True, help="Preset name.")
@click.option(
    "--kind",
    type=click.Choice(["position", "attitude"]),
    default="position",
    show_default=True,
    help="Offset the initial position [m] or attitude [deg].",
)
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False))
@click.option("--duration-s", type=float, default=5.0, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the table as JSON.")
def validity_cmd(
    vehicle_name: str, kind: str, out_dir: str, duration_s: float, as_json: bool
) -> None:
    """How far hover linearisation holds: nonlinear vs linear closed loop, growing offsets."""
    from dataclasses import asdict

    from rotorlab.experiments import validity
    from rotorlab.experiments.output import staged_output
    from rotorlab.viz.validity_plots import validity_figure

    if not (math.isfinite(duration_s) and 0 < duration_s <= MAX_VALIDITY_S):
        raise ValueError(f"--duration-s: must be in (0, {MAX_VALIDITY_S:g}] s, got {duration_s}")
    out = Path(out_dir)
    title = f"{vehicle_name}: nonlinear vs hover-linear closed loop ({kind} offsets, LQR)"
    with staged_output(out, what=f"rotorlab validity {vehicle_name}") as stage:
        rows, traces = validity.run(vehicle_name, kind=kind, duration_s=duration_s)  # type: ignore[arg-type]
        paths = validity.write_report(rows, traces, stage, title=title)
        paths.append(validity_figure(rows, traces, stage, title=title))
    if as_json:
        click.echo(json.dumps(json_safe([asdict(r) for r in rows]), indent=2))
        return
    click.echo((out / "validity.md").read_text())
    click.echo("wrote " + ", ".join(str(out / p.name) for p in paths))


@main.command("wind")
@click.option("--model", type=click.Choice(["dryden"]), default="dryden", show_default=True)
@click.option("--w20", "w20", type=float, required=True, help="Wind speed at 6 m (20 ft) [m/s].")
@click.option("--altitude-m", type=float, required=True, help="Altitude [m].")
@click.option("--airspeed-m-s", type=float, required=True, help="Airspeed V rel. to mean wind.")
@click.option("--duration-s", type=float, default=600.0, show_default=True)
@click.option("--rate-hz", type=float, default=100.0, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--form",
    type=click.Choice(["standard", "paper"]),
    default="standard",
    show_default=True,
    help="standard: MIL-F-8785C (h in ft); paper: S3 as printed.",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write a PNG of the samples and their spectra.",
)
def wind_cmd(
    model: str,
    w20: float,
    altitude_m: float,
    airspeed_m_s: float,
    duration_s: float,
    rate_hz: float,
    seed: int,
    form: str,
    as_json: bool,
    plot_path: str | None,
) -> None:
    """Sample a wind model; print the realised and the nominal statistics."""
    import numpy as np

    from rotorlab.environment import wind as W

    try:
        if not (duration_s > 0 and rate_hz > 0 and math.isfinite(duration_s * rate_hz)):
            raise ValueError("--duration-s and --rate-hz: must be > 0")
        if duration_s * rate_hz > MAX_WIND_SAMPLES:
            raise ValueError(
                f"--duration-s × --rate-hz = {duration_s * rate_hz:.3g} samples exceeds the "
                f"bound {MAX_WIND_SAMPLES:.0e}; shorten the run or lower the rate"
            )
        if seed < 0:
            raise ValueError(f"--seed: must be ≥ 0, got {seed}")
        p = W.dryden_parameters(w20, altitude_m, airspeed_m_s, form=form)
        h = 1.0 / rate_hz
        dp = W.pack_wind(dryden=p, h=h)
        ds = W.stationary_start(
            dp, np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0, 2)))
        )
        state = np.asarray(
            np.random.SeedSequence(seed, spawn_key=(0, 1)).generate_state(4, np.uint64),
            dtype=np.uint64,
        )
        n = round(duration_s * rate_hz)
        samples = W.sample_wind(dp, ds, state, h, n)
    except USER_ERRORS as exc:
        _fail(str(exc))
        return
    res = {
        "model": model,
        "form": form,
        "std_m_s": samples.std(axis=0).tolist(),
        "sigma_m_s": list(p.sigma_m_s),
        "scale_length_m": list(p.scale_length_m),
        "mean_m_s": samples.mean(axis=0).tolist(),
        "airspeed_m_s": airspeed_m_s,
        "duration_s": duration_s,
        "rate_hz": rate_hz,
        "seed": seed,
    }
    if plot_path:
        from rotorlab.viz.wind_plots import plot_samples

        plot_samples(samples, h, p, plot_path)
        res["plot"] = plot_path
    if as_json:
        click.echo(json.dumps(json_safe(res), indent=2))
        return
    click.echo(
        f"Dryden ({form} form), W20 = {w20:g} m/s, h = {altitude_m:g} m, "
        f"V = {airspeed_m_s:g} m/s, {duration_s:g} s at {rate_hz:g} Hz, seed {seed}"
    )
    click.echo(f"{'axis':>5s} {'sigma [m/s]':>12s} {'std [m/s]':>12s} {'L [m]':>10s}")
    for i, ax in enumerate("uvw"):
        click.echo(
            f"{ax:>5s} {p.sigma_m_s[i]:12.4g} {res['std_m_s'][i]:12.4g} {p.scale_length_m[i]:10.4g}"
        )


@main.command("bench")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@click.option("--repeats", type=int, default=5, show_default=True, help="Timed repeats.")
@click.option("--batch-size", type=int, default=10_000, show_default=True)
@click.option("--quick", is_flag=True, help="Short runs (for smoke tests; numbers are noisier).")
@click.option("--scaling", is_flag=True, help="Also measure how throughput and memory grow.")
@click.option(
    "--env",
    "env_bench",
    is_flag=True,
    help="Measure the Gymnasium environments instead (needs rotorlab[rl]; docs/performance.md).",
)
@click.option(
    "--worlds",
    "worlds_bench",
    is_flag=True,
    help="Measure worlds of 2-64 vehicles with every interaction on instead (docs/worlds.md).",
)
@click.option(
    "--interactions-hz",
    type=float,
    default=None,
    help="With --worlds: evaluate the interactions at this rate [Hz] (default: every step).",
)
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False),
    default=None,
    help="With --scaling: write the scaling figure (PNG, log axes) here.",
)
def bench_cmd(
    as_json: bool,
    repeats: int,
    batch_size: int,
    quick: bool,
    scaling: bool,
    env_bench: bool,
    worlds_bench: bool,
    interactions_hz: float | None,
    plot_path: str | None,
) -> None:
    """Measure P1 (single vehicle), P2 (batch), P3 (compilation) and P6 (realistic batches)
    of docs/performance.md."""
    from rotorlab.bench import run_benchmarks

    if env_bench:
        _bench_env(as_json, repeats, quick)
        return
    if interactions_hz is not None and not worlds_bench:
        _fail("--interactions-hz: applies to --worlds")
        return
    if worlds_bench:
        _bench_worlds(as_json, repeats, quick, interactions_hz)
        return

    try:
        if plot_path is not None and not scaling:
            raise ScenarioError("--plot: needs --scaling")
        res = run_benchmarks(
            repeats=repeats, batch_size=batch_size, quick=quick, scaling=scaling, notify=_notify
        )
    except USER_ERRORS as exc:
        _fail(str(exc))
        return
    if plot_path is not None:
        from rotorlab.bench import scaling_figure

        scaling_figure(res["scaling"], plot_path)
    if as_json:
        click.echo(json.dumps(json_safe(res), indent=2))
        return
    for row in res.get("scaling", {}).get("batch_size", []):
        click.echo(
            f"scaling: batch {row['batch']:>7d}: {row['vehicle_steps_per_s']:14,.0f} "
            "vehicle-steps/s"
        )
    click.echo(f"{'what':38s} {'median':>14s} {'min':>14s} {'max':>14s}")
    for key, label in (
        ("single", "P1 single vehicle [steps/s]"),
        ("batch", f"P2 batch of {res['batch_size']} [vehicle-steps/s]"),
        ("realistic_batch", "P6 wind+sensors+fault [vehicle-steps/s]"),
        ("fl_batch", "P6 FL + DOB, S3 plant [vehicle-steps/s]"),
        ("se3_batch", "P7 SE(3) + min-snap [vehicle-steps/s]"),
        ("indi_batch", "P7 INDI + min-snap [vehicle-steps/s]"),
    ):
        st = res[f"{key}_stats"]
        click.echo(f"{label:38s} {st['median']:14,.0f} {st['min']:14,.0f} {st['max']:14,.0f}")
    for key, label in (
        ("se3", "P7 SE(3), one vehicle [steps/s]"),
        ("indi", "P7 INDI, one vehicle [steps/s]"),
    ):
        click.echo(f"{label:38s} {res[f'{key}_single_steps_per_s']:14,.0f}")
    click.echo(
        f"{'P7 rotor aerodynamics: on / off':38s} {res['aero_over_off']:14.3f}"
        f"  ({res['aero_batch_vehicle_steps_per_s']:,.0f} vs "
        f"{res['aero_off_batch_vehicle_steps_per_s']:,.0f} vehicle-steps/s)"
    )
    click.echo(f"{'P3 first compile (fresh process) [s]':38s} {res['compile_s']:14.2f}")
    click.echo(f"{'P3 cached load (fresh process) [s]':38s} {res['cached_compile_s']:14.2f}")
    if res.get("rotorpy_steps_per_s") is not None:
        click.echo(f"{'rotorpy Environment.run [steps/s]':38s} {res['rotorpy_steps_per_s']:14,.0f}")
        click.echo(f"{'ratio P1 / rotorpy':38s} {res['ratio_vs_rotorpy']:14,.0f}")
    else:
        click.echo("rotorpy not installed (pip install 'rotorlab[bench]'): no peer ratio")


def _measured(
    as_json: bool, measure: Callable[[], dict[str, Any]], missing: str | None = None
) -> dict[str, Any] | None:
    """A benchmark's result for its table, or None when it is done here: a user error (one
    line, exit 2; a missing optional package named after ``missing``) or ``--json`` (printed)."""
    try:
        res = measure()
    except ImportError as exc:
        if missing is None:
            raise
        _fail(f"{missing}: {exc}")
        return None
    except USER_ERRORS as exc:
        _fail(str(exc))
        return None
    if as_json:
        click.echo(json.dumps(json_safe(res), indent=2))
        return None
    return res


def _bench_worlds(as_json: bool, repeats: int, quick: bool, rate_hz: float | None) -> None:
    """``rotorlab bench --worlds``: worlds of M vehicles against independent vehicles."""
    from rotorlab.bench import WORLD_SIZES, measure_worlds

    sizes = (2, 16) if quick else WORLD_SIZES
    res = _measured(
        as_json,
        lambda: measure_worlds(
            sizes,
            repeats=1 if quick else repeats,
            vehicles=2000 if quick else 16_000,
            rate_hz=rate_hz,
        ),
    )
    if res is None:
        return
    click.echo(
        f"{'M':>4s} {'worlds':>7s} {'world veh-steps/s':>18s} {'independent':>14s} {'ratio':>7s}"
    )
    for r in res["worlds"]:
        click.echo(
            f"{r['vehicles_per_world']:>4d} {r['worlds']:>7d} "
            f"{r['world_vehicle_steps_per_s']:18,.0f} "
            f"{r['independent_vehicle_steps_per_s']:14,.0f} "
            f"{r['ratio']:7.0%}"
        )


def _bench_env(as_json: bool, repeats: int, quick: bool) -> None:
    """``rotorlab bench --env``: the Gymnasium environments' throughput."""

    def measure() -> dict[str, Any]:
        from rotorlab.bench import ENV_SIZES, measure_env

        sizes = (1, 64, 1024) if quick else ENV_SIZES
        return measure_env(sizes, seconds=0.5 if quick else 3.0, repeats=1 if quick else repeats)

    res = _measured(as_json, measure, missing="--env")
    if res is None:
        return
    click.echo(
        f"{'num_envs':>9s} {'env-steps/s':>14s} {'physics veh-steps/s':>20s} {'kB/env':>8s} "
        f"{'of engine':>10s} {'stopped':>8s}"
    )
    engine = res["engine_world_vehicle_steps_per_s"]
    for r in res["envs"]:
        click.echo(
            f"{r['num_envs']:>9d} {r['env_steps_per_s']:14,.0f} "
            f"{r['physics_vehicle_steps_per_s']:20,.0f} {r['bytes_per_env'] / 1024:8.1f} "
            f"{r['physics_vehicle_steps_per_s'] / engine:10.0%} {r['terminations']:8d}"
        )
    click.echo(
        f"engine, same world (4,096 vehicles, whole episodes): {engine:,.0f} vehicle-steps/s"
    )
    p2 = res["p2_vehicle_steps_per_s"]
    click.echo(f"P2 (beuchat-step, batch 10,000): {p2:,.0f} vehicle-steps/s")


if __name__ == "__main__":  # pragma: no cover
    main()
