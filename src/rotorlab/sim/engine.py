"""The closed-loop engine: one compiled loop for one vehicle, mapped over a batch.

Blocks are single-vehicle kernels. :func:`compile_engine` binds a chosen set of them into a
copy of :mod:`rotorlab.sim._loop_template` (as module globals, so numba calls them directly
and inlines what it can), caches the copy on disk and returns the module; a user's own kernel,
defined in an importable module, compiles into the loop like a built-in one:

==================  ===========================================================
block               kernel signature
==================  ===========================================================
plant               ``deriv(t, x, f, d, vp, xdot)``, ``project(x)``,
                    ``check(x, vp) -> int``, ``output(x, y)``
actuators (motors)  ``thrust(a, cmd, vp, f)``, ``deriv(a, cmd, vp, adot)``
integrator          ``"rk4"`` or ``"euler"`` (the template's ``rk4_step``/``euler_step``)
controller          ``outer(t, y, r, cs, cp) -> int`` (status, 0 = ok),
                    ``inner(t, y, cs, cp, cmd) -> int`` (number of clipped rotors)
reference           ``ref(t, rp, r)``
disturbance         ``dist(t, xf, ds, dp, rng, d)`` (built in: wind, gusts, Dryden)
faults              ``fault(t, cmd, fp, cmd_applied)`` (built in: scheduled rotor faults)
sensing             ``sense(k, y, cmd, es, ep, rng, y_ctrl)`` (built in: mocap + gyro + KF)
==================  ===========================================================

Timing (all rates are integer divisors of the physics rate; the Python layer refuses any
other choice): at physics step k (t = k h), in this order,

1. if k is an outer, inner, log or sensing tick: y = output(x) (the truth), fly-away check,
   then the sensing block turns y into what the controller reads (truth or estimate);
2. outer tick: r = ref(t), outer(...) (its outputs are held until the next outer tick);
3. inner tick: cmd = inner(...) (zero-order hold until the next inner tick); a NaN command
   stops the run; clipped rotors add one inner period to the saturation time; the fault
   block turns the demand into what the rotors are asked to deliver;
4. log tick: the state, measurement, command and delivered thrust at t are stored;
5. d = dist(t, ...) (held over the step), one integrator step, plant projection, NaN check,
   plant check (e.g. the Euler model's singularity).

Every vehicle's run depends only on its own rows of the inputs, so a result does not depend on
batch size, batch position or thread count.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from rotorlab.actuators import motors
from rotorlab.actuators.faults import apply_faults
from rotorlab.control import cascaded_pid
from rotorlab.environment.wind import wind_disturbance
from rotorlab.plants import RIGID_BODY, PlantModel
from rotorlab.references import reference
from rotorlab.sensors import sense

TEMPLATE = Path(__file__).with_name("_loop_template.py")
_BEGIN = "# --- BINDINGS (replaced by rotorlab.sim.engine.compile_engine) ---"
_END = "# --- END BINDINGS ---"
INTEGRATOR_CODES = {"rk4": 0, "euler": 1}
_LOCK = threading.Lock()
_LOADED: dict[str, ModuleType] = {}
_BY_BLOCKS: dict[EngineBlocks, ModuleType] = {}


class EngineError(ValueError):
    """A block cannot be bound into the compiled loop (the message says which and why)."""


@dataclass(frozen=True)
class EngineBlocks:
    """The kernels one compiled loop is made of."""

    plant_deriv: Any
    plant_project: Any
    plant_check: Any
    plant_output: Any
    act_thrust: Any
    act_deriv: Any
    ctrl_outer: Any
    ctrl_inner: Any
    ref_fn: Any
    dist_fn: Any
    fault_fn: Any
    sense_fn: Any
    integrator: str = "rk4"

    @classmethod
    def default(
        cls,
        plant: PlantModel = RIGID_BODY,
        *,
        integrator: str = "rk4",
        ctrl_outer: Any = cascaded_pid.outer,
        ctrl_inner: Any = cascaded_pid.inner,
        dist_fn: Any = wind_disturbance,
        ref_fn: Any = reference,
        fault_fn: Any = apply_faults,
        sense_fn: Any = sense,
        motor_model: str = "thrust",
    ) -> EngineBlocks:
        return cls(
            plant_deriv=plant.deriv,
            plant_project=plant.project,
            plant_check=plant.check,
            plant_output=plant.output,
            act_thrust={
                "rotor-speed": motors.speed_thrust,
                "thrust-command": motors.command_thrust,
            }.get(motor_model, motors.thrust),
            act_deriv={
                "rotor-speed": motors.speed_deriv,
                "thrust-command": motors.command_deriv,
            }.get(motor_model, motors.deriv),
            ctrl_outer=ctrl_outer,
            ctrl_inner=ctrl_inner,
            ref_fn=ref_fn,
            dist_fn=dist_fn,
            fault_fn=fault_fn,
            sense_fn=sense_fn,
            integrator=integrator,
        )


def _import_path(name: str, fn: Any) -> tuple[str, str]:
    py = getattr(fn, "py_func", fn)
    module = getattr(py, "__module__", None)
    qual = getattr(py, "__qualname__", "")
    if not module or module == "__main__" or "<" in qual or "." in qual:
        raise EngineError(
            f"{name}: kernel {qual or fn!r} must be a top-level function of an importable "
            "module (not __main__, a notebook cell or a closure) to compile into the loop; "
            "use engine='python' for such blocks"
        )
    mod = sys.modules.get(module)
    if mod is None or getattr(mod, qual, None) is not fn:
        raise EngineError(f"{name}: {module}.{qual} does not resolve to the kernel given")
    if not hasattr(fn, "py_func"):
        raise EngineError(f"{name}: {module}.{qual} is not a compiled kernel (use @kernel)")
    return module, qual


def _bindings(blocks: EngineBlocks) -> str:
    if blocks.integrator not in INTEGRATOR_CODES:
        raise EngineError(
            f"integrator: unknown {blocks.integrator!r}; choose one of "
            f"{', '.join(INTEGRATOR_CODES)}"
        )
    lines = []
    for name in (
        "act_deriv", "act_thrust", "ctrl_inner", "ctrl_outer", "dist_fn", "fault_fn",
        "plant_check", "plant_deriv", "plant_output", "plant_project", "ref_fn", "sense_fn",
    ):  # fmt: skip
        module, qual = _import_path(name, getattr(blocks, name))
        lines.append(f"from {module} import {qual} as {name}")
    lines.append("")
    lines.append(f"INTEGRATOR = {INTEGRATOR_CODES[blocks.integrator]}")
    return "\n".join(lines)


def _digest(source: str, blocks: EngineBlocks) -> str:
    """Hash of the loop source and of every file its kernels come from.

    numba's cache does not notice a change in a *callee's* file, so the generated loop's name
    changes whenever rotorlab's sources, a user's kernel module or numba changes.
    """
    import numba

    h = hashlib.sha256(source.encode())
    h.update(numba.__version__.encode())
    files = set(Path(__file__).parents[1].rglob("*.py"))
    for name in EngineBlocks.__dataclass_fields__:
        fn = getattr(blocks, name)
        mod = sys.modules.get(getattr(getattr(fn, "py_func", fn), "__module__", "") or "")
        f = getattr(mod, "__file__", None)
        if f:
            files.add(Path(f))
    for f in sorted(files):
        h.update(str(f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where generated loops live: ``$ROTORLAB_CACHE_DIR`` or ``~/.cache/rotorlab``."""
    base = os.environ.get("ROTORLAB_CACHE_DIR")
    root = Path(base) if base else Path.home() / ".cache" / "rotorlab"
    return root / "engines"


def compile_engine(blocks: EngineBlocks) -> ModuleType:
    """The loop module for ``blocks`` (generated once, then loaded from the disk cache).

    The module has ``run_vehicle``, ``run_batch``, ``step`` (one integrator step) and
    ``derivative``; numba compiles them on first call and caches the machine code next to
    the generated file.
    """
    with _LOCK:
        if blocks in _BY_BLOCKS:
            return _BY_BLOCKS[blocks]
    template = TEMPLATE.read_text()
    head, rest = template.split(_BEGIN, 1)
    _, tail = rest.split(_END, 1)
    source = head + _BEGIN + "\n" + _bindings(blocks) + "\n" + _END + tail
    digest = _digest(source, blocks)
    name = f"rotorlab_loop_{digest}"
    with _LOCK:
        if name in _LOADED:
            _BY_BLOCKS[blocks] = _LOADED[name]
            return _LOADED[name]
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.py"
        if not path.exists() or path.read_text() != source:
            fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
            with os.fdopen(fd, "w") as fh:
                fh.write(source)
            os.replace(tmp, path)
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        _LOADED[name] = module
        _BY_BLOCKS[blocks] = module
        return module
