"""The one statement of rotorlab's conventions (mirrored in ``docs/conventions.md``).

Frames
------
* ``W`` (world, inertial; Beuchat's frame I): right-handed, **z up**, gravity along −z
  (Beuchat S2 §2.1).
* ``B`` (body): origin at the centre of gravity, **z along positive thrust**; x forward, y left
  for the presets (S2 §2.1, Fig. 2.1).
* Names carry frames: ``p_W`` position of B in W, ``v_W`` its velocity, ``R_WB`` the rotation
  that maps body coordinates to world coordinates (``v_W = R_WB @ v_B``; S2's ``(I)R(B)``,
  eq. 2.3), ``q_WB`` the same rotation as a quaternion, ``w_B`` the body angular velocity in
  body coordinates (S2 eq. 2.7), ``F_W`` / ``tau_B`` forces and torques.

Quaternions
-----------
Hamilton convention, **scalar first** ``q = [w, x, y, z]``; ``q_WB`` rotates body vectors into
the world frame; kinematics ``q̇ = ½ q ⊗ [0, w_B]``.

Euler angles
------------
Intrinsic z-y′-x″ (yaw α, pitch β, roll γ), ``R_WB = Rz(α) Ry(β) Rx(γ)`` (S2 eq. 2.3). Vectors of
Euler angles are ordered ``ψ = [γ, β, α] = [roll, pitch, yaw]`` as in S2. ``w_B = T(ψ) ψ̇``
(S2 eq. 2.11), ``det T = cos β``: the sequence is singular (gimbal lock) at β = ±90°.
A paper model that needs its own sequence states it in its module.

Rotors
------
Rotor *i* (numbered from 1 in documents, from 0 in arrays) sits at ``(x_i, y_i)`` in B; its
thrust ``f_i ≥ 0`` acts along +z_B; its drag torque about +z_B is ``c_i f_i`` where the
torque-to-thrust ratio ``c_i`` [m] carries the sign of the spin: c_i > 0 for a rotor spinning
clockwise seen from above (its reaction torque on the body is counter-clockwise, +z). The
actuator map is (S2 eq. 2.17)::

    [f_total, τx, τy, τz]ᵀ = M_layout f,   M_layout = [1 … 1; y_i …; −x_i …; c_i …]

Units
-----
SI inside (m, s, kg, N, N m, rad, rad/s); angles in radians inside. Degrees appear only at the
edges (scenario files, CLI, plot labels) in names with a ``_deg`` suffix.

State layouts (kernel arrays)
-----------------------------
* Rigid-body (quaternion) plant, 13 states: ``[p_W(3), v_W(3), q_WB(4), w_B(3)]``.
* Beuchat Euler-angle plant (S2 eq. 2.15), 12 states: ``[p_W(3), ṗ_W(3), ψ(3), ψ̇(3)]``.
* The engine appends the actuator states after the plant states (for the first-order thrust
  lag: the delivered thrust of each rotor, N states).
* Measurement vector ``y``: the 12 entries every plant outputs first and every controller
  may read, ``[p_W(3), v_W(3), ψ = (roll, pitch, yaw)(3), w_B(3)]`` (:data:`MEASUREMENT`);
  a plant or sensing block may add named entries after them (the layout is assembled at
  build time: :attr:`rotorlab.blocks.BuildContext.measurement`).
* Reference vector ``r`` (18): ``[p_W(3), v_W(3), a_W(3), yaw, yaw_rate, yaw_acc,
  jerk_W(3), snap_W(3)]`` (:data:`REFERENCE`).
* Disturbance vector ``d`` (9), a plant input (Drake's convention): ``[wind_W(3) m/s,
  F_ext_W(3) N, tau_ext_B(3) N m]``.
"""

from __future__ import annotations

from typing import Final

GRAVITY_M_S2: Final = 9.81
"""Standard gravity used by the presets [m/s²] (S2 and S3 use 9.81)."""

QUATERNION_ORDER: Final = "wxyz"
EULER_SEQUENCE: Final = "intrinsic z-y'-x'' (yaw, pitch, roll); vectors ordered [roll, pitch, yaw]"

RIGID_BODY_STATES: Final = (
    "p_W_x", "p_W_y", "p_W_z",
    "v_W_x", "v_W_y", "v_W_z",
    "q_WB_w", "q_WB_x", "q_WB_y", "q_WB_z",
    "w_B_x", "w_B_y", "w_B_z",
)  # fmt: skip
EULER_STATES: Final = (
    "p_W_x", "p_W_y", "p_W_z",
    "v_W_x", "v_W_y", "v_W_z",
    "roll", "pitch", "yaw",
    "roll_rate", "pitch_rate", "yaw_rate",
)  # fmt: skip
MEASUREMENT: Final = (
    "p_W_x", "p_W_y", "p_W_z",
    "v_W_x", "v_W_y", "v_W_z",
    "roll", "pitch", "yaw",
    "w_B_x", "w_B_y", "w_B_z",
)  # fmt: skip
REFERENCE: Final = (
    "p_W_x", "p_W_y", "p_W_z",
    "v_W_x", "v_W_y", "v_W_z",
    "a_W_x", "a_W_y", "a_W_z",
    "yaw", "yaw_rate", "yaw_acc",
    "jerk_W_x", "jerk_W_y", "jerk_W_z",
    "snap_W_x", "snap_W_y", "snap_W_z",
)  # fmt: skip
"""The reference vector (18, ``rotorlab.references.REF_SIZE``); controllers other than the
feedback-linearising one read the first 12 entries."""
DISTURBANCE: Final = (
    "wind_W_x", "wind_W_y", "wind_W_z",
    "F_ext_W_x", "F_ext_W_y", "F_ext_W_z",
    "tau_ext_B_x", "tau_ext_B_y", "tau_ext_B_z",
)  # fmt: skip

N_MEAS: Final = len(MEASUREMENT)
N_REF: Final = len(REFERENCE)
N_DIST: Final = len(DISTURBANCE)

ROTOR_INPUT_EXTRA: Final = 2
"""The actuator's input to the plant, ``f`` (2 N + 2): the N delivered thrusts [N] (after a
fault's effectiveness λ), the N rotor speeds Ω_i [rad/s] (as the rotor-speed motor spins
them; a thrust model gives √(f_i/b) for a vehicle with rotor aerodynamics, their only
reader, else 0), then H = J_r Σ sign(c_i) Ω_i [N m s] (the rotors' angular momentum about
−z_B, for the gyroscopic torque) and Ḣ [N m] (its rate, for the reaction of the rotors'
acceleration: from the rotor-speed motor where the vehicle asks for that reaction, else 0).
A plant reads N as ``(f.shape[0] − 2) // 2`` (:func:`rotor_input_size`)."""


def rotor_input_size(n_rotors: int) -> int:
    """Entries of the actuator's input ``f`` to the plant for N rotors (2 N + 2)."""
    return 2 * n_rotors + ROTOR_INPUT_EXTRA
