"""Open-loop flight: rotor speeds or thrusts per rotor from a table (``kind = "open-loop"``).

For flying a vehicle without feedback and comparing with another simulator. The table gives
times t_k [s] and one row of N values per time, rotor speeds Ω [rad/s] or thrusts [N]:

* ``interpolation = "hold"`` (default): the row of the last t_k ≤ t (piecewise constant);
* ``interpolation = "linear"``: linear between rows;
* before the first time the first row, after the last time the last row.

A rotor-speed table becomes the thrust command b Ω² (the rotor-speed motor turns it back into
Ω = √(f/b), to round-off). Commands are evaluated at the inner rate and held in between
(zero-order hold), like every controller's: for a table that changes faster than the inner
rate set ``rates.inner_hz = rates.physics_hz`` — the default for this kind when ``[rates]``
does not give ``inner_hz`` — and a warning says when it is slower. The actuator block clips
to the rotors' limits as for any controller.

Table source: ``times_s`` and ``values`` inline, or ``file`` — a CSV (a header row, then
``t_s, v_1 … v_N`` per line) or an NPZ with arrays ``t_s`` (T,) and ``values`` (T, N).

Parameter record: ``[T, N, interpolation (0 hold, 1 linear), t (T), values (T × N)]``.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated, ClassVar, Literal, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import kernel
from rotorlab.blocks import Block, BlockSpec, BuildContext, controllers

FloatArray = NDArray[np.float64]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class HeldCommandWarning(UserWarning):
    """An open-loop table is sampled at an inner rate below the physics rate."""


class OpenLoopSpec(BlockSpec):
    """``[controller]`` of kind open-loop."""

    kind: str = "open-loop"
    inner_at_physics_rate: ClassVar[bool] = True  # the table applies at every physics step
    quantity: Literal["rotor_speed_rad_s", "thrust_N"] = "rotor_speed_rad_s"
    """What the table's values are: rotor speeds [rad/s] (turned into thrust b Ω²) or
    thrusts [N]."""
    interpolation: Literal["hold", "linear"] = "hold"
    """Between rows: hold the last row (zero-order hold) or interpolate linearly."""
    times_s: tuple[Finite, ...] | None = None
    """Increasing times [s] of the table rows (inline table)."""
    values: tuple[tuple[Finite, ...], ...] | None = None
    """One row of N values per time (rotor speeds [rad/s] or thrusts [N])."""
    file: str | None = None
    """A CSV or NPZ file with the table (instead of times_s / values)."""

    @model_validator(mode="after")
    def _one_source(self) -> Self:
        inline = self.times_s is not None or self.values is not None
        if inline == (self.file is not None):
            raise ValueError(
                "give the table inline (times_s and values) or as file, not both"
                if inline
                else "give the table: inline (times_s and values) or as file"
            )
        if inline and (self.times_s is None or self.values is None):
            raise ValueError("an inline table needs both times_s and values")
        return self

    def table(self) -> tuple[FloatArray, FloatArray]:
        """(t (T,), values (T, N)), validated."""
        if self.file is not None:
            t, v = _read_table(Path(self.file))
        else:
            assert self.times_s is not None and self.values is not None
            t = np.asarray(self.times_s, dtype=float)
            if len({len(r) for r in self.values}) > 1:
                raise ValueError("controller.values: every row needs the same number of values")
            v = np.asarray(self.values, dtype=float)
        if v.ndim != 2 or v.shape[0] != t.shape[0] or t.shape[0] == 0:
            raise ValueError(
                f"controller: the table needs one row per time; got {t.shape[0]} times and "
                f"values of shape {v.shape}"
            )
        if np.any(np.diff(t) <= 0):
            raise ValueError("controller.times_s: times must increase strictly")
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError("controller.values: must be finite and ≥ 0")
        return t, v


def _read_table(path: Path) -> tuple[FloatArray, FloatArray]:
    if not path.is_file():
        raise ValueError(f"controller.file: no such file {str(path)!r}")
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path) as data:
                return np.asarray(data["t_s"], dtype=float), np.asarray(data["values"], dtype=float)
        arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"controller.file: cannot read {str(path)!r} ({exc})") from None
    return arr[:, 0].copy(), arr[:, 1:].copy()


@kernel
def outer(t: float, y: FloatArray, r: FloatArray, cs: FloatArray, cp: FloatArray) -> int:
    """Nothing to do at the outer rate."""
    return 0


@kernel
def inner(t: float, y: FloatArray, cs: FloatArray, cp: FloatArray, cmd: FloatArray) -> int:
    """The table's row at ``t`` (held or interpolated) as thrust commands [N]."""
    n_t = int(cp[0])
    n = int(cp[1])
    linear = cp[2] != 0.0
    t0 = 3
    v0 = 3 + n_t
    k = 0
    for j in range(n_t):
        if cp[t0 + j] <= t:
            k = j
    if linear and k + 1 < n_t and t > cp[t0 + k]:
        a = (t - cp[t0 + k]) / (cp[t0 + k + 1] - cp[t0 + k])
        for i in range(n):
            lo = cp[v0 + k * n + i]
            hi = cp[v0 + (k + 1) * n + i]
            cmd[i] = lo + a * (hi - lo)
    else:
        for i in range(n):
            cmd[i] = cp[v0 + k * n + i]
    return 0


@controllers.register(
    "open-loop", spec=OpenLoopSpec, description="rotor speeds or thrusts from a table (no feedback)"
)
def build(spec: OpenLoopSpec, ctx: BuildContext) -> Block:
    vehicle, rates = ctx.vehicle, ctx.rates
    t, v = spec.table()
    n = vehicle.n_rotors
    if v.shape[1] != n:
        raise ValueError(
            f"controller.values: {v.shape[1]} values per row, the vehicle has {n} rotors"
        )
    if spec.quantity == "rotor_speed_rad_s":
        if vehicle.rotor_b_N_s2 is None:
            raise ValueError(
                "controller.quantity: rotor speeds need vehicle.rotor_b_N_s2 (f = b Ω²); "
                "give thrust_N instead"
            )
        thrust = vehicle.rotor_b_N_s2 * v * v
    else:
        thrust = v
    if rates.inner_hz < rates.physics_hz:
        warnings.warn(
            f"open-loop: commands are held at the inner rate ({rates.inner_hz:g} Hz) below the "
            f"physics rate ({rates.physics_hz:g} Hz); set rates.inner_hz = physics_hz to "
            "apply every table change at once",
            HeldCommandWarning,
            stacklevel=2,
        )
    cp = np.concatenate(
        [[len(t), n, 1.0 if spec.interpolation == "linear" else 0.0], t, thrust.ravel()]
    )
    return Block(
        kernels={"outer": outer, "inner": inner},
        params=cp,
        state0=np.zeros(1),
        resolved={
            "kind": spec.kind,
            "quantity": spec.quantity,
            "interpolation": spec.interpolation,
            "times_s": t.tolist(),
            "values": v.tolist(),
        },
    )
