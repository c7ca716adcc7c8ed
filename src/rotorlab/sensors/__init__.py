"""Sensors and the sensing block: motion capture and gyro at their own rates, noise from the
vehicle's seeded stream, and S2's per-axis Kalman filter.

Sensing kernel (runs at every physics step the engine marks as a sensing step)::

    sense(k, y_true, cmd, es, ep, rng, y_ctrl) -> None

(``cmd``: the rotor thrust commands in force, for the model-based filter).

* motion capture every ``r_mocap`` steps: position and Euler angles plus white noise
  (S2 defaults: position [5, 5, 10] mm, angles [0.1, 0.1, 0.2]°);
* gyro every ``r_gyro`` steps: body rates plus white noise (S2 default 1°/s);
* at each motion-capture sample the steady-state point-mass Kalman filter
  (:func:`rotorlab.estimation.point_mass_kf`) predicts and updates each position axis
  ([p, ṗ]) and each Euler angle ([angle, angle rate]; yaw innovation wrapped);
* or, with ``estimator = "hover-kf"``, a full linear Kalman filter on the 12-state hover model
  (S2 eq. 4.8, actuator inputs from the commanded thrusts, ZOH at the motion-capture period;
  measured: position, Euler angles, and the gyro as ψ̇ ≈ ω; steady-state gain from the DARE).
  Its model is the hover linearisation at yaw 0: it is valid near zero yaw only (stated);
* optional delays of whole sensor samples (delay lines of up to ``DMAX − 1`` samples; the
  filters use the delayed samples as they are, no delay compensation);
* ``y_ctrl`` — what the controller reads: the truth (``use_estimate = 0``) or
  ``[p̂, v̂, angles from the filter, latest (delayed) gyro sample]``, then the plant's own
  entries after the 12 (the truth), then — with ``rotor_speeds = true`` — each rotor's speed
  Ω_i [rad/s] at the gyro samples plus white noise (the loop hands the sensing the
  actuator's speeds after the plant's entries of ``y_true``, :attr:`Block.reads_speeds`).

Parameter vector ``ep``: ``[enabled, use_estimate, r_mocap, r_gyro, σ_p (3), σ_angle (3),
σ_gyro (3), K_pos (3×2), K_angle (3×2), gyro bias (3), T_mocap, estimator kind, mocap delay, gyro
delay, A_d (12×12), B_d (12×4), K (12×9), M_layout (4×N), u_eq (4), the plant's entries of y,
rotor speeds measured (0/1), σ_speed]``. State ``es``:
``[per-axis filters (12), gyro (3), initialised, hover-KF state (12), ring indices (2), delay
lines]``. With ``enabled = 0`` the block copies the truth and draws nothing.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from rotorlab._jit import cold, helper, kernel, scratch
from rotorlab.analysis.linearize import hover_model
from rotorlab.analysis.lqr import zoh
from rotorlab.blocks import Block, BlockSpec, BuildContext, Dispersible, sensing
from rotorlab.conventions import MEASUREMENT
from rotorlab.environment.random import normal
from rotorlab.estimation import HOVER_KF_H, hover_kf_noise, point_mass_kf, steady_state_kf
from rotorlab.math.rotations import wrap_pi
from rotorlab.vehicles.model import StrictModel

Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
NonNegVec3 = tuple[NonNeg, NonNeg, NonNeg]
Bias = Annotated[float, Field(ge=-100, le=100, allow_inf_nan=False)]
RATE_TOL = 1e-9

FloatArray = NDArray[np.float64]

# the parameter record ep (the module docstring's layout), by name
EP_ENABLED, EP_USE_ESTIMATE, EP_R_MOCAP, EP_R_GYRO = 0, 1, 2, 3
EP_SIGMA_P, EP_SIGMA_ANGLE, EP_SIGMA_GYRO = 4, 7, 10  # 3 each
EP_K_POS, EP_K_ANGLE = 13, 19  # 3 × (K_p, K_v) each
EP_GYRO_BIAS, EP_T, EP_ESTIMATOR, EP_DELAY_MOCAP, EP_DELAY_GYRO = 25, 28, 29, 30, 31
EP_SIZE_BASE = 32
EP_AD, EP_BD, EP_KF, EP_M = 32, 176, 224, 332
# the state es, by name: the per-axis filters, the latest gyro sample, the initialised flag,
# the hover-KF state, the two ring indices, then the delay lines (ES_RING)
ES_POS, ES_ANGLE, ES_GYRO, ES_INIT, ES_KF = 0, 6, 12, 15, 16  # (p, ṗ) / (q, q̇) pairs by axis
ES_I_MOCAP, ES_I_GYRO = 28, 29
# the measurement entries it reads and writes
Y_P, Y_V = MEASUREMENT.index("p_W_x"), MEASUREMENT.index("v_W_x")  # 3 each from there
Y_ANGLE, Y_W = MEASUREMENT.index("roll"), MEASUREMENT.index("w_B_x")
Y_YAW = MEASUREMENT.index("yaw")
MIN_NOISE_STD = 1e-6
"""Floor of a sensor's noise standard deviation inside the filter design (SI units)."""
DMAX = 32
"""Longest supported sensor delay, in samples of that sensor."""
ES_RING = 30
ES_SIZE = ES_RING + 9 * DMAX
MAX_ROTORS = 64
"""The most rotors whose speeds are measured (the loop's own bound on N)."""
N_NOISE = 9 + MAX_ROTORS  # a sensing tick's draws at most: gyro, mocap, rotor speeds


def ep_size(n_rotors: int) -> int:
    """Length of the sensing parameter vector for an N-rotor vehicle."""
    return ep_tail(n_rotors) + EP_TAIL_SIZE


@helper
def ep_tail(n_rotors: int) -> int:
    """Where the record's tail starts: [the plant's entries of y, rotor speeds measured (0/1),
    σ of the rotor-speed noise [rad/s]] (after the full filter's matrices)."""
    return EP_M + 4 * n_rotors + 4


EP_TAIL_SIZE = 3


@kernel
def sense_off(
    k: int,
    y: FloatArray,
    cmd: FloatArray,
    es: FloatArray,
    ep: FloatArray,
    rng: NDArray[np.uint64],
    yc: FloatArray,
) -> None:
    """No sensors: the controller reads the truth — every entry of y, the plant's own after
    the 12 and the rotor speeds where they are measured (bound when sensing is off, see
    :func:`rotorlab.environment.wind.wind_no_turbulence` for why a separate kernel)."""
    for i in range(y.shape[0]):
        yc[i] = y[i]


@kernel
def sense(
    k: int,
    y: FloatArray,
    cmd: FloatArray,
    es: FloatArray,
    ep: FloatArray,
    rng: NDArray[np.uint64],
    yc: FloatArray,
) -> None:
    """One sensing step (see module docstring)."""
    if ep[EP_ENABLED] == 0.0:
        for i in range(12):
            yc[i] = y[i]
        return
    sense_update(k, y, cmd, es, ep, rng, yc)


@helper
def sense_update(
    k: int,
    y: FloatArray,
    cmd: FloatArray,
    es: FloatArray,
    ep: FloatArray,
    rng: NDArray[np.uint64],
    yc: FloatArray,
) -> None:
    """The enabled sensing step, inlined into the loop (only a loop with sensors on binds
    ``sense``): measured +6 % on the P6 batch against a call, for +3–5 s of that loop's first
    compile. The full KF's update, the big rarely chosen branch, stays a call
    (:func:`full_kf_update`)."""
    r_m = int(ep[EP_R_MOCAP])
    r_g = int(ep[EP_R_GYRO])
    d_m = int(ep[EP_DELAY_MOCAP])
    d_g = int(ep[EP_DELAY_GYRO])
    g_ring = ES_RING + 6 * DMAX
    fresh = es[ES_INIT] == 0.0
    if fresh:  # initialise filters and delay lines at the first (noise-free) state
        for a in range(3):
            es[ES_POS + 2 * a] = y[Y_P + a]
            es[ES_POS + 2 * a + 1] = y[Y_V + a]
            es[ES_ANGLE + 2 * a] = y[Y_ANGLE + a]
            es[ES_ANGLE + 2 * a + 1] = 0.0
            es[ES_GYRO + a] = y[Y_W + a]
            es[ES_KF + a] = y[Y_P + a]
            es[ES_KF + 3 + a] = y[Y_V + a]
            es[ES_KF + 6 + a] = y[Y_ANGLE + a]
            es[ES_KF + 9 + a] = 0.0
        for j in range(DMAX):
            for a in range(3):
                es[ES_RING + 6 * j + a] = y[Y_P + a]
                es[ES_RING + 6 * j + 3 + a] = y[Y_ANGLE + a]
                es[g_ring + 3 * j + a] = y[Y_W + a]
        es[ES_INIT] = 1.0
    gyro = k % r_g == 0
    meas = k % r_m == 0 and not fresh  # the first sample is the (noise-free) initial state
    n_g = 3 if gyro else 0
    n_m = 6 if meas else 0
    t = ep_tail(cmd.shape[0])
    n_s = cmd.shape[0] if gyro and ep[t + 1] != 0.0 else 0  # rotor speeds, at gyro samples
    # this tick's noise: gyro axes, position and angle per axis, then the rotor speeds
    w = scratch(N_NOISE, N_NOISE)
    for j in range(n_g + n_m + n_s):  # one inlined draw site (each costs compile time)
        w[j] = normal(rng)
    if gyro:
        # gyro sample into its delay line; the one d_g samples old is what the filter sees
        i = int(es[ES_I_GYRO])
        for a in range(3):
            es[g_ring + 3 * i + a] = (
                y[Y_W + a] + ep[EP_GYRO_BIAS + a] + ep[EP_SIGMA_GYRO + a] * w[a]
            )
        old = (i - d_g) % DMAX
        for a in range(3):
            es[ES_GYRO + a] = es[g_ring + 3 * old + a]
        es[ES_I_GYRO] = float((i + 1) % DMAX)
    if meas:
        i = int(es[ES_I_MOCAP])
        for a in range(3):
            es[ES_RING + 6 * i + a] = y[Y_P + a] + ep[EP_SIGMA_P + a] * w[n_g + 2 * a]
            es[ES_RING + 6 * i + 3 + a] = (
                y[Y_ANGLE + a] + ep[EP_SIGMA_ANGLE + a] * w[n_g + 2 * a + 1]
            )
        old = ES_RING + 6 * ((i - d_m) % DMAX)
        es[ES_I_MOCAP] = float((i + 1) % DMAX)
        T = ep[EP_T]
        if ep[EP_ESTIMATOR] == 0.0:
            for a in range(3):
                # S2's per-axis point-mass filter: position axis a, then Euler angle a
                p, v = es[ES_POS + 2 * a], es[ES_POS + 2 * a + 1]
                p = p + T * v
                innov = es[old + a] - p
                es[ES_POS + 2 * a] = p + ep[EP_K_POS + 2 * a] * innov
                es[ES_POS + 2 * a + 1] = v + ep[EP_K_POS + 1 + 2 * a] * innov
                q, qd = es[ES_ANGLE + 2 * a], es[ES_ANGLE + 2 * a + 1]
                q = q + T * qd
                innov = es[old + 3 + a] - q
                if a == 2:
                    innov = wrap_pi(innov)
                es[ES_ANGLE + 2 * a] = q + ep[EP_K_ANGLE + 2 * a] * innov
                es[ES_ANGLE + 2 * a + 1] = qd + ep[EP_K_ANGLE + 1 + 2 * a] * innov
        else:
            full_kf_update(cmd, es, ep, old)
    if ep[EP_USE_ESTIMATE] != 0.0:
        for a in range(3):
            yc[Y_P + a] = es[ES_POS + 2 * a]
            yc[Y_V + a] = es[ES_POS + 2 * a + 1]
            yc[Y_ANGLE + a] = es[ES_ANGLE + 2 * a]
            yc[Y_W + a] = es[ES_GYRO + a]
        yc[Y_YAW] = wrap_pi(yc[Y_YAW])
    else:
        for i in range(12):
            yc[i] = y[i]
    n_y = int(ep[t])
    for i in range(12, n_y):  # the plant's own entries pass through (no sensor model here)
        yc[i] = y[i]
    for i in range(n_s):  # the rotor speeds (after the plant's entries), with their noise
        yc[n_y + i] = y[n_y + i] + ep[t + 2] * w[n_g + n_m + i]


@cold
def full_kf_update(cmd: FloatArray, es: FloatArray, ep: FloatArray, old: int) -> None:
    """The full linear KF on the hover model (S2 eq. 4.8, actuator inputs), ZOH at T: predict
    from the filter state ``es[16:28]`` and the commanded thrusts, update with the delayed
    measurement at ``es[old:old + 6]`` and the gyro (a call of its own: see ``_jit.cold``)."""
    n = cmd.shape[0]
    u = scratch(4, 4)
    for r in range(4):
        acc = -ep[EP_M + 4 * n + r]
        for i2 in range(n):
            acc += ep[EP_M + r * n + i2] * cmd[i2]
        u[r] = acc
    xp = scratch(12, 12)
    for r in range(12):
        acc = 0.0
        for c in range(12):
            acc += ep[EP_AD + 12 * r + c] * es[ES_KF + c]
        for c in range(4):
            acc += ep[EP_BD + 4 * r + c] * u[c]
        xp[r] = acc
    innov = scratch(9, 9)
    for a in range(3):
        innov[a] = es[old + a] - xp[a]
        innov[3 + a] = es[old + 3 + a] - xp[6 + a]
        innov[6 + a] = es[ES_GYRO + a] - xp[9 + a]
    innov[5] = wrap_pi(innov[5])
    for r in range(12):
        acc = xp[r]
        for c in range(9):
            acc += ep[EP_KF + 9 * r + c] * innov[c]
        es[ES_KF + r] = acc
    for a in range(3):
        es[ES_POS + 2 * a] = es[ES_KF + a]
        es[ES_POS + 2 * a + 1] = es[ES_KF + 3 + a]
        es[ES_ANGLE + 2 * a] = es[ES_KF + 6 + a]


def pack_sensing(
    *,
    n_rotors: int,
    enabled: bool,
    use_estimate: bool,
    r_mocap: int,
    r_gyro: int,
    physics_hz: float,
    position_std_m: tuple[float, float, float],
    angle_std_rad: tuple[float, float, float],
    gyro_std_rad_s: tuple[float, float, float],
    accel_std_m_s2: float,
    gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    angular_accel_std_rad_s2: float,
    mocap_delay_samples: int = 0,
    gyro_delay_samples: int = 0,
    plant_entries: int = 12,
    rotor_speed_std_rad_s: float | None = None,
    full_model: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """The sensing parameter vector (gains from :func:`rotorlab.estimation.point_mass_kf`).

    ``full_model = (A_d, B_d, K, M_layout, u_eq)`` selects the full hover-model filter;
    ``rotor_speed_std_rad_s`` (not None) measures the rotor speeds at the gyro rate with that
    noise, ``plant_entries`` the plant's entries of y (the speeds follow them).
    """
    ep = np.zeros(ep_size(n_rotors))
    if not enabled:
        return ep
    t = ep_tail(n_rotors)
    ep[t] = plant_entries
    if rotor_speed_std_rad_s is not None:
        ep[t + 1], ep[t + 2] = 1.0, rotor_speed_std_rad_s
    for name, dly in (("mocap", mocap_delay_samples), ("gyro", gyro_delay_samples)):
        if not 0 <= dly < DMAX:
            raise ValueError(f"{name} delay: {dly} samples outside [0, {DMAX - 1}]")
    ep[EP_DELAY_MOCAP], ep[EP_DELAY_GYRO] = mocap_delay_samples, gyro_delay_samples
    if full_model is not None:
        Ad, Bd, K, M, u_eq = full_model
        ep[EP_ESTIMATOR] = 1.0
        ep[EP_AD : EP_AD + 144] = Ad.ravel()
        ep[EP_BD : EP_BD + 48] = Bd.ravel()
        ep[EP_KF : EP_KF + 108] = K.ravel()
        ep[EP_M : EP_M + 4 * n_rotors] = M.ravel()
        ep[EP_M + 4 * n_rotors : EP_M + 4 * n_rotors + 4] = u_eq
    T = r_mocap / physics_hz
    ep[EP_ENABLED], ep[EP_USE_ESTIMATE] = 1.0, float(use_estimate)
    ep[EP_R_MOCAP], ep[EP_R_GYRO] = r_mocap, r_gyro
    ep[EP_SIGMA_P : EP_SIGMA_P + 3] = position_std_m
    ep[EP_SIGMA_ANGLE : EP_SIGMA_ANGLE + 3] = angle_std_rad
    ep[EP_SIGMA_GYRO : EP_SIGMA_GYRO + 3] = gyro_std_rad_s
    ep[EP_GYRO_BIAS : EP_GYRO_BIAS + 3] = gyro_bias_rad_s
    for a in range(3):
        # a noise-free sensor still needs R > 0 for the Riccati equation; 1e-6 (µm, µrad) keeps
        # it well conditioned and gives near-unit (deadbeat) gains
        ep[EP_K_POS + 2 * a : EP_K_POS + 2 + 2 * a] = point_mass_kf(
            T, accel_std_m_s2, max(position_std_m[a], MIN_NOISE_STD)
        ).gain
        ep[EP_K_ANGLE + 2 * a : EP_K_ANGLE + 2 + 2 * a] = point_mass_kf(
            T, angular_accel_std_rad_s2, max(angle_std_rad[a], MIN_NOISE_STD)
        ).gain
    ep[EP_T] = T
    return ep


class KalmanSpec(StrictModel):
    """``[sensors.kalman]``: process noise of S2's per-axis point-mass filters."""

    accel_noise_m_s2: Pos = 5.0
    """White-acceleration standard deviation of the position filters [m/s²]."""
    angular_accel_noise_rad_s2: Pos = 50.0
    """White angular-acceleration standard deviation of the Euler-angle filters [rad/s²]."""


class SensorSpec(BlockSpec):
    """``[sensors]`` of kind ``mocap-gyro`` (the default): motion capture + gyro with S2's
    noise levels, and the estimator."""

    kind: str = "mocap-gyro"
    """The sensing kind (``rotorlab list``; or ``"package.module:kind"``)."""

    enabled: bool = False
    """Measure with noise (true) or give the controller the true state (false)."""
    mocap_hz: Pos = 200.0
    """Motion-capture rate [Hz] (position and attitude), divides physics_hz."""
    gyro_hz: Pos = 500.0
    """Gyro rate [Hz], divides physics_hz."""
    position_noise_m: NonNegVec3 = (0.005, 0.005, 0.010)
    """Std of the position noise per axis [m] (S2)."""
    angle_noise_deg: NonNegVec3 = (0.1, 0.1, 0.2)
    """Std of the roll, pitch, yaw noise [deg] (S2)."""
    gyro_noise_deg_s: NonNegVec3 = (1.0, 1.0, 1.0)
    """Std of the gyro noise per axis [deg/s] (S2)."""
    gyro_bias_deg_s: tuple[Bias, Bias, Bias] = (0.0, 0.0, 0.0)
    """Constant gyro bias per axis [deg/s], added to every gyro sample (S2 has none; the
    filters do not estimate it)."""
    use_estimate: bool = True
    """True: the controller reads the Kalman estimate (and the gyro); False: the truth."""
    estimator: Literal["per-axis", "hover-kf"] = "per-axis"
    """per-axis: S2's point-mass filters; hover-kf: full linear KF on the hover model."""
    mocap_delay_s: NonNeg = 0.0
    """Motion-capture delay [s], a whole number of mocap periods (< 32 of them)."""
    gyro_delay_s: NonNeg = 0.0
    """Gyro delay [s], a whole number of gyro periods (< 32 of them)."""
    kalman: KalmanSpec = Field(default_factory=KalmanSpec)
    """`[sensors.kalman]`: the filter's noise models."""
    rotor_speeds: bool = False
    """Measure each rotor's speed (an RPM sensor, or an ESC's telemetry): entries
    ``rotor_speed_0`` … ``rotor_speed_<N−1>`` [rad/s] after the others, at the gyro rate with
    ``rotor_speed_noise_rad_s`` (the truth at every sensing step when ``enabled = false``).
    What INDI's ``rotor_speeds = "measured"`` reads. Needs rotor speeds from the actuator (a
    ``rotor-speed`` motor, or a thrust model with ``vehicle.rotor_b_N_s2``: Ω = √(f/b))."""
    rotor_speed_noise_rad_s: NonNeg = 0.0
    """Std of the rotor-speed noise [rad/s] (white, per sample and rotor)."""

    def delay_samples(self, name: str) -> int:
        rate = self.mocap_hz if name == "mocap" else self.gyro_hz
        delay = self.mocap_delay_s if name == "mocap" else self.gyro_delay_s
        return round(delay * rate)

    @model_validator(mode="after")
    def _whole_delays(self) -> Self:
        for name, rate, delay in (
            ("mocap", self.mocap_hz, self.mocap_delay_s),
            ("gyro", self.gyro_hz, self.gyro_delay_s),
        ):
            samples = delay * rate
            if abs(samples - round(samples)) > 1e-6 or round(samples) > 31:
                raise ValueError(
                    f"{name}_delay_s = {delay:g} s must be a whole number (0…31) of "
                    f"{name} periods (1/{rate:g} s)"
                )
        return self

    def check_rates(self, physics_hz: float) -> None:
        """Each enabled sensor's rate must divide the physics rate."""
        if not self.enabled:
            return
        for name in ("mocap_hz", "gyro_hz"):
            rate = getattr(self, name)
            ratio = physics_hz / rate
            if ratio < 1.0 - RATE_TOL or abs(ratio - round(ratio)) > RATE_TOL * ratio:
                raise ValueError(
                    f"sensors.{name}: physics_hz / {name} = {physics_hz:g} / {rate:g} = "
                    f"{ratio:.6g} is not an integer ≥ 1"
                )


@sensing.register(
    "mocap-gyro",
    spec=SensorSpec,
    description="motion capture + gyro (S2 noise), per-axis or hover-model KF",
)
def build(spec: SensorSpec, ctx: BuildContext) -> Block:
    """The ``[sensors]`` table as a sensing block (the lean kernel when disabled).

    ``sense_ticks`` gives the two sensing rate ratios (physics steps per mocap and gyro
    sample; the inner ratio when disabled).
    """
    vehicle, rates = ctx.vehicle, ctx.rates
    r_inner = round(rates.physics_hz / rates.inner_hz)
    r_sa = r_sb = r_inner
    if spec.enabled:
        spec.check_rates(rates.physics_hz)
        r_sa = round(rates.physics_hz / spec.mocap_hz)
        r_sb = round(rates.physics_hz / spec.gyro_hz)
    full_model = None
    if spec.enabled and spec.estimator == "hover-kf":
        T = r_sa / rates.physics_hz
        lin = hover_model(vehicle, inputs="actuators")
        Ad, Bd = zoh(lin.A, lin.B, T)
        stds = [
            *spec.position_noise_m,
            *(math.radians(v) for v in spec.angle_noise_deg),
            *(math.radians(v) for v in spec.gyro_noise_deg_s),
        ]
        R = np.diag([max(v, MIN_NOISE_STD) ** 2 for v in stds])
        Q = hover_kf_noise(T, spec.kalman.accel_noise_m_s2, spec.kalman.angular_accel_noise_rad_s2)
        K_kf, _ = steady_state_kf(Ad, HOVER_KF_H, Q, R)
        full_model = (Ad, Bd, K_kf, vehicle.M_layout, np.array([vehicle.weight_N, 0, 0, 0.0]))
    try:
        ep = pack_sensing(
            n_rotors=vehicle.n_rotors,
            mocap_delay_samples=spec.delay_samples("mocap"),
            gyro_delay_samples=spec.delay_samples("gyro"),
            full_model=full_model,
            enabled=spec.enabled,
            use_estimate=spec.use_estimate,
            r_mocap=r_sa,
            r_gyro=r_sb,
            physics_hz=rates.physics_hz,
            position_std_m=spec.position_noise_m,
            angle_std_rad=tuple(math.radians(a) for a in spec.angle_noise_deg),  # type: ignore[arg-type]
            gyro_std_rad_s=tuple(math.radians(a) for a in spec.gyro_noise_deg_s),  # type: ignore[arg-type]
            accel_std_m_s2=spec.kalman.accel_noise_m_s2,
            gyro_bias_rad_s=tuple(math.radians(a) for a in spec.gyro_bias_deg_s),  # type: ignore[arg-type]
            angular_accel_std_rad_s2=spec.kalman.angular_accel_noise_rad_s2,
            plant_entries=len(ctx.measurement),
            rotor_speed_std_rad_s=spec.rotor_speed_noise_rad_s if spec.rotor_speeds else None,
        )
    except ValueError as exc:
        raise ValueError(f"sensors: {exc}") from None
    return Block(
        kernels={"sense": sense if spec.enabled else sense_off},
        params=ep,
        state0=np.zeros(ES_SIZE),
        sense_ticks=(r_sa, r_sb),
        measurement=rotor_speed_names(vehicle.n_rotors) if spec.rotor_speeds else (),
        reads_speeds=spec.rotor_speeds,
        dispersible=(
            Dispersible("sensors.position_noise_m", "m", 0.0, 1.0, description="mocap noise σ"),
            Dispersible("sensors.gyro_noise_deg_s", "deg/s", 0.0, 100.0, description="gyro σ"),
            Dispersible(
                "sensors.gyro_bias_deg_s",
                "deg/s",
                -100.0,
                100.0,
                description="gyro bias (constant, per axis)",
            ),
            Dispersible("sensors.angle_noise_deg", "deg", 0.0, 10.0, description="angle noise σ"),
            Dispersible(
                "sensors.rotor_speed_noise_rad_s",
                "rad/s",
                0.0,
                1e4,
                description="rotor-speed noise σ",
            ),
        ),
    )


def rotor_speed_names(n_rotors: int) -> tuple[str, ...]:
    """The measurement entries of measured rotor speeds, ``rotor_speed_<i>`` [rad/s]."""
    return tuple(f"rotor_speed_{i}" for i in range(n_rotors))


__all__ = [
    "DMAX",
    "ES_SIZE",
    "KalmanSpec",
    "SensorSpec",
    "ep_size",
    "pack_sensing",
    "rotor_speed_names",
    "sense",
    "sense_off",
]
