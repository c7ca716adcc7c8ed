"""LQR design: continuous (CARE) and discrete (ZOH discretisation at the loop rate, then DARE).

* continuous: K = R⁻¹ Bᵀ P with Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0;
* discrete: (A_d, B_d) = ZOH(A, B, 1/rate) (matrix exponential, exact), then
  K = (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d with the DARE (docs/sources.md: "discrete versions by
  zero-order-hold discretisation then discrete LQR at the loop rate").

Presets are the two course designs of docs/sources.md. The control law is u = u0 − K (x − x_ref).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from rotorlab.analysis.linearize import LinearModel

FloatArray = NDArray[np.float64]

PRESETS: dict[str, dict[str, Any]] = {
    "template-full": {
        "vehicle": "dfall-template",
        "model": "full",
        "q": [1, 1, 1, 0, 0, 0, 5, 5, 1, 0, 0, 0],
        "r": [5, 50, 50, 25],
        "rate_hz": None,
        "source": "docs/sources.md: template 12-state on [f_total, τ]",
    },
    "crazyflie-outer": {
        "vehicle": "crazyflie",
        "model": "outer",
        "q": [1, 1, 1, 0, 0, 0, 1, 1, 1],
        "r": [4, 1, 1, 0.5],
        "rate_hz": 200.0,
        "source": "docs/sources.md: Crazyflie outer 9-state [p, ṗ, ψ] on [f_total, ω_ref]",
    },
}


class LQRError(ValueError):
    """The weights or the model do not admit an LQR (message says why)."""


@dataclass(frozen=True)
class LQRResult:
    """An LQR design: gain, closed-loop eigenvalues, Riccati solution and residual."""

    K: FloatArray
    P: FloatArray
    closed_loop_eigenvalues: NDArray[np.complex128]
    riccati_residual: float
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    rate_hz: float | None
    Q: FloatArray
    R: FloatArray

    def to_dict(self) -> dict[str, Any]:
        return {
            "states": list(self.states),
            "inputs": list(self.inputs),
            "K": self.K.tolist(),
            "closed_loop_eigenvalues": [
                [float(e.real), float(e.imag)] for e in self.closed_loop_eigenvalues
            ],
            "rate_hz": self.rate_hz,
            "riccati_residual": self.riccati_residual,
        }


def _weights(model: LinearModel, q: Any, r: Any) -> tuple[FloatArray, FloatArray]:
    Q = np.asarray(q, dtype=float)
    R = np.asarray(r, dtype=float)
    Q = np.diag(Q) if Q.ndim == 1 else Q
    R = np.diag(R) if R.ndim == 1 else R
    n, m = len(model.states), len(model.inputs)
    if Q.shape != (n, n):
        raise LQRError(f"q: {Q.shape[0]} weights given, the model has {n} states {model.states}")
    if R.shape != (m, m):
        raise LQRError(f"r: {R.shape[0]} weights given, the model has {m} inputs {model.inputs}")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        raise LQRError("q, r: weights must be finite")
    if np.min(np.linalg.eigvalsh((Q + Q.T) / 2)) < -1e-12:
        raise LQRError("q: Q must be positive semi-definite")
    if np.min(np.linalg.eigvalsh((R + R.T) / 2)) <= 0:
        raise LQRError("r: R must be positive definite (every input weight > 0)")
    return Q, R


def zoh(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation via the block matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = sla.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def lqr(model: LinearModel, q: Any, r: Any, *, rate_hz: float | None = None) -> LQRResult:
    """Continuous LQR (``rate_hz=None``) or discrete LQR at ``rate_hz`` on the ZOH model."""
    Q, R = _weights(model, q, r)
    A, B = model.A, model.B
    try:
        if rate_hz is None:
            P = sla.solve_continuous_are(A, B, Q, R)
            K = np.linalg.solve(R, B.T @ P)
            res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
            ev = np.linalg.eigvals(A - B @ K)
        else:
            if rate_hz <= 0:
                raise LQRError(f"rate_hz: must be > 0, got {rate_hz}")
            Ad, Bd = zoh(A, B, 1.0 / rate_hz)
            P = sla.solve_discrete_are(Ad, Bd, Q, R)
            S = R + Bd.T @ P @ Bd
            K = np.linalg.solve(S, Bd.T @ P @ Ad)
            res = Ad.T @ P @ Ad - P - Ad.T @ P @ Bd @ np.linalg.solve(S, Bd.T @ P @ Ad) + Q
            ev = np.linalg.eigvals(Ad - Bd @ K)
    except (np.linalg.LinAlgError, ValueError) as exc:
        if isinstance(exc, LQRError):
            raise
        raise LQRError(
            f"no stabilising LQR solution ({exc}); check that every unstable mode is "
            "controllable and weighted (q)"
        ) from None
    scale = max(1.0, float(np.max(np.abs(P))))
    return LQRResult(
        K=K,
        P=P,
        closed_loop_eigenvalues=np.asarray(ev, dtype=np.complex128),
        riccati_residual=float(np.max(np.abs(res)) / scale),
        states=model.states,
        inputs=model.inputs,
        rate_hz=rate_hz,
        Q=Q,
        R=R,
    )


def time_scale_separation(inner_eigs: Any, outer_eigs: Any) -> dict[str, float]:
    """S2 §4.3.2: slowest inner eigenvalue vs fastest outer one (continuous, |Re|).

    Returns both magnitudes and their ratio; S2 asks for a ratio of 5–10 or more.
    """
    inner = np.abs(np.real(np.asarray(inner_eigs)))
    outer = np.abs(np.real(np.asarray(outer_eigs)))
    inner = inner[inner > 1e-12]
    outer = outer[outer > 1e-12]
    slow_inner = float(inner.min())
    fast_outer = float(outer.max())
    return {
        "slowest_inner_rad_s": slow_inner,
        "fastest_outer_rad_s": fast_outer,
        "ratio": slow_inner / fast_outer,
    }


def continuous_eigenvalues(result: LQRResult) -> NDArray[np.complex128]:
    """Closed-loop eigenvalues in the s-plane (z → ln(z)·rate for a discrete design)."""
    ev = result.closed_loop_eigenvalues
    if result.rate_hz is None:
        return ev
    return np.asarray(np.log(ev.astype(np.complex128)) * result.rate_hz, dtype=np.complex128)


def rate_loop_eigenvalues(vehicle: Any, gains: Any) -> NDArray[np.complex128]:
    """Closed-loop eigenvalues of the inner body-rate PIDs on S2 eq. (4.11), per axis.

    With τ = k_p e + k_i ∫e + k_d ė on J_ii ω̇ = τ (decoupled, J ≈ diagonal):
    (J_ii + k_d) s² + k_p s + k_i = 0 (motor lag and sampling neglected, as in S2 §4.3.2).
    """
    eigs: list[complex] = []
    for i, axis in enumerate((gains.roll_rate, gains.pitch_rate, gains.yaw_rate)):
        J = float(vehicle.J[i, i])
        roots = np.roots([J + axis.kd_N_m_s2_rad, axis.kp_N_m_s_rad, axis.ki_N_m_rad])
        eigs.extend(complex(r) for r in roots)
    return np.asarray(eigs, dtype=np.complex128)
