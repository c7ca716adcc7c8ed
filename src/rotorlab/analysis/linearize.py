"""Linear models: numerical Jacobians of any plant, S2's analytic hover matrices, the cascaded
and decoupled models, S0's transfer functions.

* :func:`linearize` — central-difference Jacobians of a plant at any operating point
  (S2 eq. 4.3–4.6). The quaternion rigid body is perturbed in the tangent space: the state is
  ``[p_W, v_W, δθ, w_B]`` with ``q = q0 ⊗ Exp(δθ)`` (δθ̇ = J_r⁻¹(δθ) w_B), so its
  linearisation has 12 states like S2's model.
* :func:`hover_model` — S2 eq. (4.8) for per-rotor inputs and Appendix A's actuator form
  [f_total, τx, τy, τz] (the matrices around eq. A.26), at any hover yaw.
  *Erratum:* S2's printed (4.8) has a 12×13 A and puts 1/m in the 7th row of B; the
  correct matrices are 12×12 with 1/m in the p̈_z row (row 6), which is what both the
  analytic and the numerical forms give.
* :func:`outer_model`, :func:`inner_model`, :func:`decoupled_models` — S2 eq. (4.10), (4.11),
  (4.12).
* :func:`malkow_transfer_functions` — S0 eq. (17) (six double integrators).

Results are :class:`LinearModel` objects with named states and inputs; ``.to_statespace()``
gives a ``control.StateSpace``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from rotorlab.actuators.allocation import hover_thrusts
from rotorlab.actuators.motors import plant_input
from rotorlab.math.rotations import quat_multiply
from rotorlab.plants import EULER, RIGID_BODY, PlantModel
from rotorlab.vehicles.kernel import pack_vehicle
from rotorlab.vehicles.model import Vehicle

if TYPE_CHECKING:
    import control

FloatArray = NDArray[np.float64]

TANGENT_STATES = (
    "p_W_x",
    "p_W_y",
    "p_W_z",
    "v_W_x",
    "v_W_y",
    "v_W_z",
    "dtheta_x",
    "dtheta_y",
    "dtheta_z",
    "w_B_x",
    "w_B_y",
    "w_B_z",
)
ACTUATOR_INPUTS = ("f_total", "tau_x", "tau_y", "tau_z")
DEFAULT_DELTA = 1e-6
"""Central-difference step (relative to max(1, |value|)): truncation O(δ²) ≈ 1e-12 against
round-off ε/δ ≈ 2e-10 on O(1) derivatives."""


@dataclass(frozen=True)
class LinearModel:
    """ẋ = A x + B u about an operating point (deviations Δx, Δu, S2 eq. 4.4)."""

    A: FloatArray
    B: FloatArray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    name: str = ""
    x0: FloatArray | None = None
    u0: FloatArray | None = None
    notes: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, m = len(self.states), len(self.inputs)
        if self.A.shape != (n, n) or self.B.shape != (n, m):
            raise ValueError(
                f"A {self.A.shape} / B {self.B.shape} do not match {n} states, {m} inputs"
            )

    @property
    def eigenvalues(self) -> NDArray[np.complex128]:
        return np.asarray(np.linalg.eigvals(self.A), dtype=np.complex128)

    @property
    def controllability_rank(self) -> int:
        import control  # python-control imports matplotlib: only where it is used

        return int(np.linalg.matrix_rank(control.ctrb(self.A, self.B)))

    @property
    def controllable(self) -> bool:
        return self.controllability_rank == len(self.states)

    def to_statespace(self) -> control.StateSpace:
        """As ``control.StateSpace`` with the full state as output, signals named."""
        import control

        n = len(self.states)
        return control.ss(
            self.A,
            self.B,
            np.eye(n),
            np.zeros((n, len(self.inputs))),
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(self.states),
            name=(self.name.replace(".", "").replace(" ", "_") or None),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (keys of ``rotorlab linearize --json``)."""
        ev = self.eigenvalues
        return {
            "name": self.name,
            "states": list(self.states),
            "inputs": list(self.inputs),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
            "controllable": self.controllable,
        }


# ------------------------------------------------------------------------ numerical form
def jacobians(
    g: Any,
    z0: FloatArray,
    du0: FloatArray,
    *,
    delta: float = DEFAULT_DELTA,
    u_scale: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Central-difference Jacobians (∂g/∂z, ∂g/∂u) of ``g(z, u)`` at (z0, du0) (S2 eq. 4.6).

    Steps are ``delta · max(1, |value|)`` (``u_scale`` gives the input magnitudes).
    """
    z0 = np.asarray(z0, dtype=float)
    du0 = np.asarray(du0, dtype=float)
    us = np.abs(du0) if u_scale is None else np.abs(np.asarray(u_scale, dtype=float))
    n, m = z0.shape[0], du0.shape[0]
    A = np.empty((n, n))
    B = np.empty((n, m))
    for j in range(n):
        h = delta * max(1.0, abs(z0[j]))
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h
        zm[j] -= h
        A[:, j] = (g(zp, du0) - g(zm, du0)) / (2 * h)
    for j in range(m):
        h = delta * max(1.0, us[j])
        dp, dm = du0.copy(), du0.copy()
        dp[j] += h
        dm[j] -= h
        B[:, j] = (g(z0, dp) - g(z0, dm)) / (2 * h)
    return A, B


def _rotvec_quat(dtheta: FloatArray) -> FloatArray:
    angle = float(np.linalg.norm(dtheta))
    if angle < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = dtheta / angle
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def _right_jacobian_inv(phi: FloatArray) -> FloatArray:
    """J_r⁻¹(φ) of SO(3): φ̇ = J_r⁻¹(φ) w for R = R0 Exp(φ) and body rate w."""
    a = float(np.linalg.norm(phi))
    K = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    if a < 1e-6:
        return np.eye(3) + 0.5 * K + K @ K / 12.0
    c = 1.0 / a**2 - (1.0 + math.cos(a)) / (2.0 * a * math.sin(a))
    return np.eye(3) + 0.5 * K + c * (K @ K)


def linearize(
    vehicle: Vehicle,
    *,
    plant: PlantModel = EULER,
    x0: FloatArray | None = None,
    f0: FloatArray | None = None,
    yaw_rad: float = 0.0,
    inputs: Literal["rotors", "actuators"] = "rotors",
    delta: float = DEFAULT_DELTA,
) -> LinearModel:
    """Central-difference linearisation of ``plant`` at (x0, f0).

    Defaults to hover at ``yaw_rad`` with the hover thrusts of S2 eq. (4.1). ``inputs`` chooses
    per-rotor thrusts or the actuators [f_total, τ] (mapped through the allocation about the
    hover thrusts). The rigid body is linearised in the tangent space (module docstring).
    """
    vp = pack_vehicle(vehicle)
    n_rot = vehicle.n_rotors
    f_eq = hover_thrusts(vehicle).thrusts_N if f0 is None else np.asarray(f0, dtype=float)
    if x0 is None:
        x0 = plant.make_state([0, 0, 0], [0, 0, 0], [0, 0, yaw_rad], [0, 0, 0])
    x0 = np.asarray(x0, dtype=float)
    d = np.zeros(9)

    def f_full(x: FloatArray, f: FloatArray) -> FloatArray:
        out = np.zeros(plant.n_states)
        plant.deriv(0.0, x, plant_input(f, vp), d, vp, out)  # thrusts, Ω, H = Ḣ = 0
        return out

    if inputs == "rotors":
        to_thrust: FloatArray = np.eye(n_rot)
        input_names = tuple(f"f_{i}" for i in range(n_rot))
        u_eq = f_eq
    elif inputs == "actuators":
        to_thrust = np.asarray(
            np.linalg.pinv(vehicle.M_layout), dtype=np.float64
        )  # f = f_eq + P Δu
        input_names = ACTUATOR_INPUTS
        u_eq = vehicle.M_layout @ f_eq
    else:
        raise ValueError(f"inputs must be 'rotors' or 'actuators', got {inputs!r}")

    if plant is RIGID_BODY or plant.name == "rigid-body":
        q0 = x0[6:10] / np.linalg.norm(x0[6:10])

        def expand(z: FloatArray) -> FloatArray:
            x = np.empty(13)
            x[0:6] = z[0:6]
            x[6:10] = quat_multiply(q0, _rotvec_quat(z[6:9]))
            x[10:13] = z[9:12]
            return x

        def g(z: FloatArray, du: FloatArray) -> FloatArray:
            x = expand(z)
            xd = f_full(x, f_eq + to_thrust @ du)
            # q = q0 ⊗ exp(δθ) and q̇ = ½ q ⊗ [0, w]  ⇒  δθ̇ = J_r⁻¹(δθ) w (right Jacobian)
            return np.concatenate([xd[0:6], _right_jacobian_inv(z[6:9]) @ z[9:12], xd[10:13]])

        z0 = np.concatenate([x0[0:6], np.zeros(3), x0[10:13]])
        state_names: tuple[str, ...] = TANGENT_STATES
    else:

        def g(z: FloatArray, du: FloatArray) -> FloatArray:
            return f_full(z, f_eq + to_thrust @ du)

        z0 = x0.copy()
        state_names = plant.state_names

    A, B = jacobians(g, z0, np.zeros(len(input_names)), delta=delta, u_scale=u_eq)
    return LinearModel(
        A=A,
        B=B,
        states=state_names,
        inputs=input_names,
        name=f"{vehicle.name} {plant.name} linearised ({inputs})",
        x0=z0,
        u0=u_eq,
    )


# ------------------------------------------------------------------------- analytic forms
def hover_model(
    vehicle: Vehicle, *, yaw_rad: float = 0.0, inputs: Literal["rotors", "actuators"] = "rotors"
) -> LinearModel:
    """S2 eq. (4.8) (per-rotor inputs) or its actuator form (Appendix A), hover at yaw α.

    States [p, ṗ, ψ, ψ̇] (S2 order, ψ = [roll, pitch, yaw]). At α ≠ 0 the p̈ rows couple x and
    y: p̈_x = g(β cα + γ sα), p̈_y = g(β sα − γ cα) (S2 §4.3.3 "the coupling is a rotation").
    """
    g = vehicle.gravity_m_s2
    ca, sa = math.cos(yaw_rad), math.sin(yaw_rad)
    A = np.zeros((12, 12))
    A[0:3, 3:6] = np.eye(3)
    A[6:9, 9:12] = np.eye(3)
    A[3, 6], A[3, 7] = g * sa, g * ca
    A[4, 6], A[4, 7] = -g * ca, g * sa
    Ji = vehicle.J_inv
    if inputs == "rotors":
        M = vehicle.M_layout
        B = np.zeros((12, vehicle.n_rotors))
        B[5, :] = 1.0 / vehicle.mass_kg
        B[9:12, :] = Ji @ M[1:4, :]
        names = tuple(f"f_{i}" for i in range(vehicle.n_rotors))
        u0 = hover_thrusts(vehicle).thrusts_N
    elif inputs == "actuators":
        B = np.zeros((12, 4))
        B[5, 0] = 1.0 / vehicle.mass_kg
        B[9:12, 1:4] = Ji
        names = ACTUATOR_INPUTS
        u0 = np.array([vehicle.weight_N, 0.0, 0.0, 0.0])
    else:
        raise ValueError(f"inputs must be 'rotors' or 'actuators', got {inputs!r}")
    x0 = np.zeros(12)
    x0[8] = yaw_rad
    return LinearModel(
        A=A,
        B=B,
        states=EULER.state_names,
        inputs=names,
        name=f"{vehicle.name} hover (S2 eq. 4.8, {inputs})",
        x0=x0,
        u0=u0,
    )


OUTER_STATES = ("p_W_x", "p_W_y", "p_W_z", "v_W_x", "v_W_y", "v_W_z", "roll", "pitch", "yaw")
OUTER_INPUTS = ("f_total", "w_ref_x", "w_ref_y", "w_ref_z")


def outer_model(vehicle: Vehicle, *, yaw_rad: float = 0.0) -> LinearModel:
    """S2 eq. (4.10): 9 states [p, ṗ, ψ] on [f_total, ω_ref] (infinitely fast inner loop)."""
    full = hover_model(vehicle, yaw_rad=yaw_rad, inputs="actuators")
    A = full.A[0:9, 0:9].copy()
    B = np.zeros((9, 4))
    B[5, 0] = 1.0 / vehicle.mass_kg
    B[6:9, 1:4] = np.eye(3)
    return LinearModel(
        A=A,
        B=B,
        states=OUTER_STATES,
        inputs=OUTER_INPUTS,
        name=f"{vehicle.name} outer (S2 eq. 4.10)",
    )


def inner_model(vehicle: Vehicle) -> LinearModel:
    """S2 eq. (4.11): ω̇ = J⁻¹ τ (A = 0, B = J⁻¹)."""
    return LinearModel(
        A=np.zeros((3, 3)),
        B=vehicle.J_inv,
        states=("w_B_x", "w_B_y", "w_B_z"),
        inputs=("tau_x", "tau_y", "tau_z"),
        name=f"{vehicle.name} inner (S2 eq. 4.11)",
    )


def decoupled_models(vehicle: Vehicle) -> dict[str, LinearModel]:
    """S2 eq. (4.12): x on ω_y,ref, y on ω_x,ref, z on f_total, yaw on ω_z,ref."""
    g, m = vehicle.gravity_m_s2, vehicle.mass_kg
    chain = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, g], [0.0, 0.0, 0.0]])
    b3 = np.array([[0.0], [0.0], [1.0]])
    return {
        "x": LinearModel(chain, b3, ("p_W_x", "v_W_x", "pitch"), ("w_ref_y",), "x (S2 4.12)"),
        "y": LinearModel(
            chain * np.array([[1, 1, 1], [1, 1, -1], [1, 1, 1]]),
            b3,
            ("p_W_y", "v_W_y", "roll"),
            ("w_ref_x",),
            "y (S2 4.12)",
        ),
        "z": LinearModel(
            np.array([[0.0, 1.0], [0.0, 0.0]]),
            np.array([[0.0], [1.0 / m]]),
            ("p_W_z", "v_W_z"),
            ("f_total",),
            "z (S2 4.12)",
        ),
        "yaw": LinearModel(np.zeros((1, 1)), np.ones((1, 1)), ("yaw",), ("w_ref_z",), "yaw"),
    }


def malkow_transfer_functions(vehicle: Vehicle) -> dict[str, control.TransferFunction]:
    """S0 eq. (17): X/U_x = Y/U_y = 1/s², Z/ΔU_z = 1/(m s²), Φ/U_φ = 1/(I_x s²), …

    *Erratum noted:* S0's operating point (12) lists 11 entries for 12 states; the hover point
    used here is all zeros except the position, as S0's text describes.
    """
    import control

    m = vehicle.mass_kg
    J = vehicle.J
    s2 = [1.0, 0.0, 0.0]
    return {
        "x/u_x": control.tf([1.0], s2),
        "y/u_y": control.tf([1.0], s2),
        "z/du_z": control.tf([1.0 / m], s2),
        "roll/u_roll": control.tf([1.0 / J[0, 0]], s2),
        "pitch/u_pitch": control.tf([1.0 / J[1, 1]], s2),
        "yaw/u_yaw": control.tf([1.0 / J[2, 2]], s2),
    }
