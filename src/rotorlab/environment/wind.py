"""Wind as a plant input: constant wind, 1−cos discrete gusts, Dryden turbulence (S3 eq. 12–16).

The disturbance kernel :func:`wind_disturbance` writes ``d = [wind_W, F_ext_W, tau_ext_B]`` each
physics step: ``wind_W = constant + mean gust profile(t) + Dryden(t)`` (S3 eq. 12).

Gusts — S3 eq. (13) is garbled in print; the intended (and implemented) profile of one gust is
``v̄ = v1`` for t < t1, ``(v1 + v2)/2 − (v2 − v1)/2 · cos(π (t − t1)/(t2 − t1))`` for
t1 ≤ t ≤ t2, ``v2`` after. Several gusts follow each other: before the first gust the wind is
its ``v1``; from each gust's t1 on, that gust's profile holds until the next gust's t1.

Dryden turbulence — the forming filters of S3 eq. (14) (MIL-F-8785C):
``G_u = σ_u √(2L_u/(πV)) / (1 + (L_u/V)s)``,
``G_v,w = σ √(L/(πV)) (1 + √3 (L/V)s) / (1 + (L/V)s)²``.
Scale lengths and intensities at low altitude (S3 eq. 15–16):
``L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2``, ``σ_w = 0.1 W20``,
``σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4``.

* ``form = "standard"`` (default): MIL-F-8785C states these with h in **feet** (10 ft < h <
  1000 ft) and L in feet; rotorlab converts h [m] → ft, evaluates, and converts L back to m.
* ``form = "paper"``: S3's literal use of z in metres inside the same formulas (docs/sources.md).

Noise scaling (docs/sources.md trap): driving these filters with white noise of unit two-sided PSD
gives an output variance σ²/π, not σ². rotorlab discretises each filter exactly at the physics
step (Van Loan: Φ = e^{Ah}, Q_d = ∫ e^{Aτ} B Bᵀ e^{Aᵀτ} dτ) and scales its output so the
*stationary* standard deviation is exactly σ; the spectrum keeps the forming filter's shape.
V is the airspeed relative to the mean wind, held constant over a run (``airspeed_m_s``) and
kept ≥ 0.5 m/s (S3 calls it the mean wind speed but defines it as the relative airspeed).

Parameter vector ``dp`` layout (see :func:`pack_wind`): ``[0:3]`` constant wind, ``[3:6]``
F_ext_W, ``[6:9]`` tau_ext_B, ``[9]`` number of gusts, ``[10]`` turbulence on (1/0),
``[11:41]`` three 2-state filters (Φ 2×2, L 2×2, C 2 per axis), ``[41:]`` gusts (t1, t2,
v1 (3), v2 (3)). Block state ``ds`` (6): the filter states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal, Self

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import helper, kernel
from rotorlab.blocks import Block, BlockSpec, BuildContext, Dispersible, disturbances
from rotorlab.environment.random import normal
from rotorlab.vehicles.model import StrictModel

NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec3 = tuple[
    Annotated[float, Field(allow_inf_nan=False)],
    Annotated[float, Field(allow_inf_nan=False)],
    Annotated[float, Field(allow_inf_nan=False)],
]

FloatArray = NDArray[np.float64]

FT_PER_M = 1.0 / 0.3048
DP_GUSTS = 41
GUST_COLS = 8
N_WIND_STATES = 6
MIN_AIRSPEED_M_S = 0.5


@dataclass(frozen=True)
class DrydenParams:
    """Nominal Dryden parameters for one altitude (per axis u, v, w)."""

    sigma_m_s: tuple[float, float, float]
    scale_length_m: tuple[float, float, float]
    airspeed_m_s: float
    form: str


def dryden_parameters(
    w20_m_s: float, altitude_m: float, airspeed_m_s: float, *, form: str = "standard"
) -> DrydenParams:
    """σ and L of S3 eq. (15)–(16) in the chosen form (see module docstring)."""
    if form not in ("standard", "paper"):
        raise ValueError(f"form must be 'standard' or 'paper', got {form!r}")
    if not (w20_m_s >= 0.0 and math.isfinite(w20_m_s)):
        raise ValueError(f"w20_m_s: must be finite and ≥ 0, got {w20_m_s}")
    if not (altitude_m > 0.0 and math.isfinite(altitude_m)):
        raise ValueError(f"altitude_m: must be > 0, got {altitude_m}")
    if not (airspeed_m_s >= MIN_AIRSPEED_M_S and math.isfinite(airspeed_m_s)):
        raise ValueError(
            f"airspeed_m_s: must be ≥ {MIN_AIRSPEED_M_S} m/s (Dryden scales with L/V), "
            f"got {airspeed_m_s}"
        )
    h = altitude_m * FT_PER_M if form == "standard" else altitude_m
    denom = 0.177 + 0.000823 * h
    Lw = h
    Luv = h / denom**1.2
    if form == "standard":
        Lw, Luv = Lw / FT_PER_M, Luv / FT_PER_M
    sw = 0.1 * w20_m_s
    suv = sw / denom**0.4
    return DrydenParams((suv, suv, sw), (Luv, Luv, Lw), airspeed_m_s, form)


def forming_filter(axis: int, sigma: float, L: float, V: float) -> tuple[FloatArray, ...]:
    """Continuous (A, B, C) of S3 eq. (14) for axis 0 (u), 1 (v), 2 (w), unit-σ gain."""
    T = L / V
    if axis == 0:
        K = math.sqrt(2.0 * L / (math.pi * V))
        A = np.array([[-1.0 / T, 0.0], [0.0, -1.0]])
        B = np.array([[1.0 / T], [0.0]])
        C = np.array([[K, 0.0]])
    else:
        K = math.sqrt(L / (math.pi * V))
        A = np.array([[0.0, 1.0], [-1.0 / T**2, -2.0 / T]])
        B = np.array([[0.0], [1.0]])
        C = np.array([[K / T**2, K * math.sqrt(3.0) / T]])
    return A, B, sigma * C


def discretise_filter(
    A: FloatArray, B: FloatArray, C: FloatArray, sigma: float, h: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact discretisation (Van Loan) and output scaling to a stationary std of ``sigma``."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    E = sla.expm(M * h)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    Qd = 0.5 * (Qd + Qd.T)
    # the u filter's second state is unused (Φ = e^{-h}, no noise): keep Q_d PSD, skip it
    evals, evecs = np.linalg.eigh(Qd)
    Ld = evecs @ np.diag(np.sqrt(np.clip(evals, 0.0, None)))
    P = sla.solve_discrete_lyapunov(Phi, Qd)
    var = float((C @ P @ C.T)[0, 0])
    Cs = C * (sigma / math.sqrt(var)) if var > 0 and sigma > 0 else C * 0.0
    return Phi, Ld, Cs.ravel()


def pack_wind(
    *,
    constant_W: tuple[float, float, float] = (0.0, 0.0, 0.0),
    force_W: tuple[float, float, float] = (0.0, 0.0, 0.0),
    torque_B: tuple[float, float, float] = (0.0, 0.0, 0.0),
    gusts: list[tuple[float, float, tuple[float, ...], tuple[float, ...]]] | None = None,
    dryden: DrydenParams | None = None,
    h: float = 1e-3,
) -> FloatArray:
    """The kernel parameter vector (layout in the module docstring)."""
    gusts = gusts or []
    dp = np.zeros(DP_GUSTS + GUST_COLS * len(gusts))
    dp[0:3], dp[3:6], dp[6:9] = constant_W, force_W, torque_B
    dp[9] = len(gusts)
    if dryden is not None and max(dryden.sigma_m_s) > 0.0:
        dp[10] = 1.0
        for axis in range(3):
            A, B, C = forming_filter(
                axis, dryden.sigma_m_s[axis], dryden.scale_length_m[axis], dryden.airspeed_m_s
            )
            Phi, Ld, Cs = discretise_filter(A, B, C, dryden.sigma_m_s[axis], h)
            base = 11 + 10 * axis
            dp[base : base + 4] = Phi.ravel()
            dp[base + 4 : base + 8] = Ld.ravel()
            dp[base + 8 : base + 10] = Cs
    for k, (t1, t2, v1, v2) in enumerate(gusts):
        row = DP_GUSTS + GUST_COLS * k
        dp[row : row + GUST_COLS] = (t1, t2, *v1, *v2)
    return dp


@helper
def gust_mean(t: float, dp: FloatArray, axis: int) -> float:
    """Mean wind of the gust sequence at t (corrected S3 eq. 13), 0 without gusts."""
    n = int(dp[9])
    if n == 0:
        return 0.0
    k = 0
    for j in range(n):
        if t >= dp[DP_GUSTS + GUST_COLS * j]:
            k = j
    row = DP_GUSTS + GUST_COLS * k
    t1, t2 = dp[row], dp[row + 1]
    v1, v2 = dp[row + 2 + axis], dp[row + 5 + axis]
    if t < t1:
        return v1
    if t > t2:
        return v2
    return 0.5 * (v1 + v2) - 0.5 * (v2 - v1) * math.cos(math.pi * (t - t1) / (t2 - t1))


@kernel
def wind_no_turbulence(
    t: float,
    xf: FloatArray,
    ds: FloatArray,
    dp: FloatArray,
    rng: NDArray[np.uint64],
    d: FloatArray,
) -> None:
    """d = [constant + gusts, F_ext_W, tau_ext_B]: :func:`wind_disturbance` without Dryden.

    The runner binds this kernel when turbulence is off. Measured: the Dryden update (six
    normal draws with log/cos) in the loop — even untaken, even behind a separate function,
    which LLVM inlines anyway — halved the loop's speed. Same numbers when σ = 0.
    """
    for i in range(9):
        d[i] = dp[i]
    if dp[9] > 0.0:
        for axis in range(3):
            d[axis] += gust_mean(t, dp, axis)


@kernel
def wind_disturbance(
    t: float,
    xf: FloatArray,
    ds: FloatArray,
    dp: FloatArray,
    rng: NDArray[np.uint64],
    d: FloatArray,
) -> None:
    """d = [constant + gusts + Dryden, F_ext_W, tau_ext_B]; advances the Dryden filters."""
    wind_no_turbulence(t, xf, ds, dp, rng, d)
    if dp[10] != 0.0:
        dryden_step(ds, dp, rng, d)


@helper
def dryden_step(ds: FloatArray, dp: FloatArray, rng: NDArray[np.uint64], d: FloatArray) -> None:
    """Add the Dryden output to d[0:3] and advance the three forming filters one step.

    Inlined: this kernel is bound only where turbulence is on (``wind_no_turbulence`` where it
    is off), so the update runs at every step; behind a call it cost 14 % of a turbulent loop
    (measured, ``benchmarks/ab_loop.py realistic``), inlined it costs ~1 s more compile time."""
    for axis in range(3):
        b = 11 + 10 * axis
        s0 = 2 * axis
        x0, x1 = ds[s0], ds[s0 + 1]
        d[axis] += dp[b + 8] * x0 + dp[b + 9] * x1
        n0 = normal(rng)
        n1 = normal(rng)
        ds[s0] = dp[b] * x0 + dp[b + 1] * x1 + dp[b + 4] * n0 + dp[b + 5] * n1
        ds[s0 + 1] = dp[b + 2] * x0 + dp[b + 3] * x1 + dp[b + 6] * n0 + dp[b + 7] * n1


@kernel
def sample_wind(
    dp: FloatArray, ds: FloatArray, rng: NDArray[np.uint64], h: float, n: int
) -> FloatArray:
    """n samples of the wind vector at step h (for ``rotorlab wind`` and tests)."""
    out = np.empty((n, 3))
    d = np.zeros(9)
    xf = np.zeros(1)
    for k in range(n):
        wind_disturbance(k * h, xf, ds, dp, rng, d)
        out[k, 0] = d[0]
        out[k, 1] = d[1]
        out[k, 2] = d[2]
    return out


def stationary_start(dp: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Filter states drawn from the stationary distribution (no start-up transient)."""
    ds = np.zeros(N_WIND_STATES)
    if dp[10] == 0.0:
        return ds
    for axis in range(3):
        b = 11 + 10 * axis
        Phi = dp[b : b + 4].reshape(2, 2)
        Ld = dp[b + 4 : b + 8].reshape(2, 2)
        P = sla.solve_discrete_lyapunov(Phi, Ld @ Ld.T)
        w, V = np.linalg.eigh(0.5 * (P + P.T))
        ds[2 * axis : 2 * axis + 2] = V @ (np.sqrt(np.clip(w, 0, None)) * rng.standard_normal(2))
    return ds


def dryden_psd(axis: int, p: DrydenParams, omega: FloatArray) -> FloatArray:
    """One-sided PSD [m²/s² per rad/s] of the Dryden axis, normalised to variance σ².

    The shape is |G(jω)|² of S3 eq. (14); the normalisation makes ∫₀^∞ PSD dω = σ².
    """
    L, V, sig = p.scale_length_m[axis], p.airspeed_m_s, p.sigma_m_s[axis]
    x = (L * omega / V) ** 2
    shape = 2.0 * L / V / (1 + x) if axis == 0 else L / V * (1 + 3 * x) / (1 + x) ** 2
    return np.asarray(sig**2 * shape / np.pi, dtype=np.float64)


# ----------------------------------------------------------------------- block
class GustSpec(StrictModel):
    """One ``[[disturbance.gusts]]``: 1−cos change of the mean wind from v1 to v2 (S3 eq. 13)."""

    t1_s: NonNeg
    """Start of the gust [s]: the mean wind is v1 until then."""
    t2_s: NonNeg
    """End of the gust [s]: the mean wind is v2 from then on (> t1_s)."""
    v1_m_s: Vec3
    """Mean wind before the gust, world frame [m/s]."""
    v2_m_s: Vec3
    """Mean wind after the gust, world frame [m/s]."""

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if not self.t2_s > self.t1_s:
            raise ValueError(f"t2_s = {self.t2_s:g} must be > t1_s = {self.t1_s:g}")
        return self


class DrydenSpec(StrictModel):
    """``[disturbance.dryden]``: MIL-F-8785C low-altitude turbulence (S3 eq. 14–16)."""

    w20_m_s: NonNeg
    """Wind speed at 20 ft (6 m) [m/s]."""
    altitude_m: Annotated[float, Field(gt=0, le=1000, allow_inf_nan=False)]
    """Altitude h of the turbulence model [m] (sets the scale lengths and intensities)."""
    airspeed_m_s: Annotated[float, Field(ge=0.5, le=200, allow_inf_nan=False)] = 1.0
    """V of S3 eq. (14): airspeed relative to the mean wind, held over the run (≥ 0.5 m/s)."""
    form: Literal["standard", "paper"] = "standard"
    """standard: h in feet inside the formulas (MIL-F-8785C); paper: S3's metres as printed."""


class WindSpec(BlockSpec):
    """``[disturbance]`` of kind wind: constant wind, gusts, Dryden, external force/torque."""

    kind: str = "wind"
    wind_W_m_s: Vec3 = (0.0, 0.0, 0.0)
    """Constant wind, world frame [m/s], added to the gusts' profile and the turbulence (it
    acts through the plant's drag)."""
    force_W_N: Vec3 = (0.0, 0.0, 0.0)
    """Constant external force on the body, world frame [N]."""
    torque_B_N_m: Vec3 = (0.0, 0.0, 0.0)
    """Constant external torque, body frame [N m]."""
    gusts: tuple[GustSpec, ...] = ()
    """`[[disturbance.gusts]]`: 1−cos changes of the mean wind, one after the other (their
    profile is added to wind_W_m_s)."""
    dryden: DrydenSpec | None = None
    """`[disturbance.dryden]`: turbulence added to the mean wind (unset: none)."""

    @model_validator(mode="after")
    def _gusts_in_sequence(self) -> Self:
        for k in range(1, len(self.gusts)):
            if self.gusts[k].t1_s < self.gusts[k - 1].t2_s:
                raise ValueError(
                    f"gusts.{k}: starts at t1_s = {self.gusts[k].t1_s:g} s before gust {k - 1} "
                    f"ends (t2_s = {self.gusts[k - 1].t2_s:g} s); gusts follow each other"
                )
        return self


@disturbances.register(
    "wind", spec=WindSpec, description="constant wind, 1−cos gusts (S3 eq. 13), Dryden (14–16)"
)
def build(spec: WindSpec, ctx: BuildContext) -> Block:
    dryden = None
    if spec.dryden is not None:
        dz = spec.dryden
        dryden = dryden_parameters(dz.w20_m_s, dz.altitude_m, dz.airspeed_m_s, form=dz.form)
    dp = pack_wind(
        constant_W=spec.wind_W_m_s,
        force_W=spec.force_W_N,
        torque_B=spec.torque_B_N_m,
        gusts=[(g.t1_s, g.t2_s, g.v1_m_s, g.v2_m_s) for g in spec.gusts],
        dryden=dryden,
        h=1.0 / ctx.rates.physics_hz,
    )
    turbulent = dp[10] != 0.0
    duration = ctx.duration_s
    late = [
        f"disturbance.gusts.{k}: starts at t1_s = {g.t1_s:g} s, at or after the run's end "
        f"(duration_s = {duration:g} s); it never acts"
        for k, g in enumerate(spec.gusts)
        if g.t1_s >= duration
    ]
    moving_air = (
        any(spec.wind_W_m_s)
        or any(any(g.v1_m_s) or any(g.v2_m_s) for g in spec.gusts)
        or (spec.dryden is not None and spec.dryden.w20_m_s > 0.0)
    )
    return Block(
        # the lean kernel where turbulence is off (a loop without it is ~2x faster)
        kernels={"dist": wind_disturbance if turbulent else wind_no_turbulence},
        params=dp,
        state0=np.zeros(N_WIND_STATES),
        init_state=lambda rng: stationary_start(dp, rng),
        dispersible=(
            Dispersible("disturbance.wind_W_m_s", "m/s", -50.0, 50.0, description="mean wind"),
            Dispersible(
                "disturbance.dryden.w20_m_s",
                "m/s",
                0.0,
                50.0,
                description="turbulence intensity: wind speed at 20 ft",
            ),
            Dispersible("disturbance.gusts.t1_s", "s", 0.0, 1e6, description="gust start"),
            Dispersible("disturbance.gusts.t2_s", "s", 0.0, 1e6, description="gust end"),
        ),
        moving_air=bool(moving_air),
        warnings=tuple(late),
    )
