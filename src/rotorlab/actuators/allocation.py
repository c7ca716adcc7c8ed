"""Thrust allocation: hover (equilibrium) thrusts and the actuator → rotor-command kernel.

Hover thrusts solve S2 eq. (4.1), ``M_layout f = [m g, 0, 0, 0]``.

* N = 4: the unique solution ``M_layout⁻¹ [m g, 0, 0, 0]``.
* N ≥ 5: a continuum of solutions. Following S2 §4.3.1 point 2 we do **not** use the
  pseudo-inverse (it can put rotors at 0 N, where a negative adjustment cannot be
  delivered). We solve the linear programme "maximise s subject to M f = u_eq,
  f_i − f_min,i ≥ s, f_max,i − f_i ≥ s", then, among the maximisers, take the thrusts closest
  to the middle of each rotor's range (a tie-break that makes symmetric vehicles hover with
  symmetric thrusts).

Allocation of a demand u = [f_total, τx, τy, τz] (S2 Fig. 4.2 "thrust conversion")::

    f_cmd = f_eq + P (u − u_eq),     P = M_layout⁻¹ (N = 4) or M_layout⁺ (N ≥ 5)

i.e. the minimum-norm adjustment about the hover thrusts, then per-rotor clipping to the
thrust limits. The kernel returns how many rotors were clipped so the engine can log the
time spent saturated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog, minimize

from rotorlab._jit import helper
from rotorlab.vehicles.model import Vehicle

FloatArray = NDArray[np.float64]


class TrimError(ValueError):
    """No hover thrusts exist within the limits; the message says which constraint fails."""


@dataclass(frozen=True)
class HoverThrusts:
    """Equilibrium thrusts of S2 eq. (4.1)."""

    thrusts_N: FloatArray
    """f_i at hover [N], (N,)."""
    min_margin_N: float
    """Smallest distance of any f_i to its limits [N]."""
    residual_N: float
    """‖M_layout f − [m g, 0, 0, 0]‖∞ [N or N m] (round-off)."""


def hover_thrusts(vehicle: Vehicle) -> HoverThrusts:
    """Hover thrusts of ``vehicle`` (see module docstring); raises :class:`TrimError`."""
    M = vehicle.M_layout
    n = vehicle.n_rotors
    u_eq = np.array([vehicle.weight_N, 0.0, 0.0, 0.0])
    fmin = np.asarray(vehicle.thrust_min_N, dtype=float)
    fmax = np.asarray(vehicle.thrust_max_N, dtype=float)
    if fmax.sum() < vehicle.weight_N or fmin.sum() > vehicle.weight_N:
        raise TrimError(_explain_infeasible(vehicle))
    if n == 4:
        f = np.linalg.solve(M, u_eq)
    else:
        # variables [f (n), s]; maximise s
        c = np.zeros(n + 1)
        c[-1] = -1.0
        A_eq = np.hstack([M, np.zeros((4, 1))])
        A_ub = np.vstack(
            [
                np.hstack([-np.eye(n), np.ones((n, 1))]),  # s - f_i <= -fmin_i
                np.hstack([np.eye(n), np.ones((n, 1))]),  # f_i + s <= fmax_i
            ]
        )
        b_ub = np.concatenate([-fmin, fmax])
        lp = linprog(
            c,
            A_ub=A_ub,
            b_ub=b_ub,
            A_eq=A_eq,
            b_eq=u_eq,
            bounds=[(None, None)] * (n + 1),
            method="highs",
        )
        if lp.status != 0:
            raise TrimError(_explain_infeasible(vehicle))
        s_star = float(lp.x[-1])
        if s_star < 0.0:
            f = lp.x[:n]
            worst = int(np.argmin(np.minimum(f - fmin, fmax - f)))
            raise TrimError(
                f"hover infeasible: the best thrusts leave rotor {worst + 1} outside its limits "
                f"by {-s_star:.6g} N (its thrust {f[worst]:.6g} N, limits "
                f"[{fmin[worst]:.6g}, {fmax[worst]:.6g}] N)"
            )
        mid = 0.5 * (fmin + fmax)
        lo, hi = fmin + s_star, fmax - s_star
        qp = minimize(
            lambda f: 0.5 * float(np.sum((f - mid) ** 2)),
            np.clip(lp.x[:n], lo, hi),
            jac=lambda f: f - mid,
            constraints=[{"type": "eq", "fun": lambda f: M @ f - u_eq, "jac": lambda f: M}],
            bounds=list(zip(lo - 1e-12, hi + 1e-12)),
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 200},
        )
        f = qp.x if qp.success else lp.x[:n]
        # polish onto the equality constraint (least-squares correction)
        f = f + np.linalg.pinv(M) @ (u_eq - M @ f)
    margins = np.minimum(f - fmin, fmax - f)
    worst = int(np.argmin(margins))
    if margins[worst] < 0.0:
        raise TrimError(
            f"hover needs {f[worst]:.6g} N from rotor {worst + 1}, outside its limits "
            f"[{fmin[worst]:.6g}, {fmax[worst]:.6g}] N by {-margins[worst]:.6g} N"
        )
    return HoverThrusts(
        thrusts_N=f,
        min_margin_N=float(margins[worst]),
        residual_N=float(np.max(np.abs(M @ f - u_eq))),
    )


def _explain_infeasible(vehicle: Vehicle) -> str:
    fmax = np.asarray(vehicle.thrust_max_N, dtype=float)
    fmin = np.asarray(vehicle.thrust_min_N, dtype=float)
    if fmax.sum() < vehicle.weight_N:
        return (
            f"hover infeasible: total thrust available {fmax.sum():.6g} N is below the "
            f"weight m g = {vehicle.weight_N:.6g} N by {vehicle.weight_N - fmax.sum():.6g} N"
        )
    if fmin.sum() > vehicle.weight_N:
        return (
            f"hover infeasible: the minimum thrusts sum to {fmin.sum():.6g} N, above the "
            f"weight m g = {vehicle.weight_N:.6g} N"
        )
    return (
        "hover infeasible: no thrusts within the limits give zero torque with "
        f"sum f = m g = {vehicle.weight_N:.6g} N (the layout cannot balance its torques)"
    )


def allocation_matrix(vehicle: Vehicle) -> FloatArray:
    """P (N, 4): M_layout⁻¹ for N = 4, the pseudo-inverse M_layout⁺ for N ≥ 5."""
    M = vehicle.M_layout
    P = np.linalg.inv(M) if vehicle.n_rotors == 4 else np.linalg.pinv(M)
    return np.asarray(P, dtype=np.float64)


def pack_allocation(vehicle: Vehicle, effectiveness: FloatArray | None = None) -> FloatArray:
    """The allocation record kernels read: ``[N, f_eq (N), P (N×4 row-major), f_min, f_max]``.

    ``vehicle`` is the controller's model of the vehicle (its hover thrusts and limits). With
    ``effectiveness`` λ (N,) the record allocates on the faulty model M diag(λ) (re-allocation
    by a controller that knows the fault): hover thrusts by the same max-min-margin LP on that
    model (a rotor with λ = 0 is held at 0 N), P = (M diag λ)⁺.
    """
    n = vehicle.n_rotors
    if effectiveness is None:
        f_eq = hover_thrusts(vehicle).thrusts_N
        P = allocation_matrix(vehicle)
    else:
        lam = np.asarray(effectiveness, dtype=float)
        Meff = vehicle.M_layout * lam[None, :]
        fmax = np.where(lam > 0.0, np.asarray(vehicle.thrust_max_N, dtype=float), 0.0)
        fmin = np.where(lam > 0.0, np.asarray(vehicle.thrust_min_N, dtype=float), 0.0)
        f_eq = _max_margin_thrusts(Meff, fmin, fmax, vehicle.weight_N, live=lam > 0.0)
        P = np.linalg.pinv(Meff)
    return np.concatenate(
        [
            [float(n)],
            f_eq,
            P.ravel(),
            np.asarray(vehicle.thrust_min_N, dtype=float),
            np.asarray(vehicle.thrust_max_N, dtype=float),
        ]
    )


def _max_margin_thrusts(
    M: FloatArray, fmin: FloatArray, fmax: FloatArray, weight: float, *, live: NDArray[np.bool_]
) -> FloatArray:
    """Thrusts with M f = [m g, 0, 0, 0] maximising the smallest margin of the live rotors."""
    n = M.shape[1]
    u_eq = np.array([weight, 0.0, 0.0, 0.0])
    c = np.zeros(n + 1)
    c[-1] = -1.0
    rows, b = [], []
    for i in range(n):
        if live[i]:
            r1 = np.zeros(n + 1)
            r1[i], r1[-1] = -1.0, 1.0
            r2 = np.zeros(n + 1)
            r2[i], r2[-1] = 1.0, 1.0
            rows += [r1, r2]
            b += [-fmin[i], fmax[i]]
    bounds = [(float(fmin[i]), float(fmax[i])) if not live[i] else (None, None) for i in range(n)]
    lp = linprog(
        c,
        A_ub=np.array(rows),
        b_ub=np.array(b),
        A_eq=np.hstack([M, np.zeros((4, 1))]),
        b_eq=u_eq,
        bounds=[*bounds, (None, None)],
        method="highs",
    )
    if lp.status != 0 or lp.x[-1] < 0.0:
        raise TrimError(
            "re-allocation after the known fault: no hover thrusts within the limits "
            f"(best smallest margin {(lp.x[-1] if lp.status == 0 else float('nan')):.4g} N)"
        )
    return np.asarray(lp.x[:n], dtype=np.float64)


def allocation_size(n_rotors: int) -> int:
    """Length of the allocation record of an N-rotor vehicle."""
    return 1 + 7 * n_rotors


def pack_reallocation(vehicle: Vehicle, t_switch: float, effectiveness: FloatArray) -> FloatArray:
    """``[t_switch, record on M diag(λ)]``: what a fault-aware controller switches to."""
    return np.concatenate([[t_switch], pack_allocation(vehicle, effectiveness)])


def no_reallocation(vehicle: Vehicle) -> FloatArray:
    """``[∞, nominal record]`` for a controller that never re-allocates."""
    return np.concatenate([[np.inf], pack_allocation(vehicle)])


@helper
def allocation_base(t: float, pk: FloatArray, base: int) -> int:
    """Offset of the record in force at t: the nominal one at ``base`` or, from the switch
    time stored after it, the re-allocation record (layout of :func:`pack_reallocation`)."""
    n = int(pk[base])
    tail = base + 1 + 7 * n
    if t >= pk[tail]:
        return tail + 1
    return base


@helper
def allocate(
    u0: float, u1: float, u2: float, u3: float, pk: FloatArray, base: int, cmd: FloatArray
) -> int:
    """f_cmd = clip(f_eq + P (u − u_eq)); returns the number of clipped rotors.

    ``u = [f_total, τx, τy, τz]``; ``pk[base:]`` is the record of :func:`pack_allocation`;
    u_eq = [Σ f_eq, 0, 0, 0]. A NaN demand gives NaN commands (the engine stops the run).
    """
    n = int(pk[base])
    o_feq = base + 1
    o_p = o_feq + n
    o_min = o_p + 4 * n
    o_max = o_min + n
    ft_eq = 0.0
    for i in range(n):
        ft_eq += pk[o_feq + i]
    du0 = u0 - ft_eq
    nclip = 0
    for i in range(n):
        r = o_p + 4 * i
        fi = pk[o_feq + i] + pk[r] * du0 + pk[r + 1] * u1 + pk[r + 2] * u2 + pk[r + 3] * u3
        if fi < pk[o_min + i]:
            fi = pk[o_min + i]
            nclip += 1
        elif fi > pk[o_max + i]:
            fi = pk[o_max + i]
            nclip += 1
        cmd[i] = fi
    return nclip


def reallocation_for(faults: Any, vehicle: Vehicle) -> FloatArray | None:
    """The re-allocation record for the faults a controller is told of (or None).

    ``faults``: the scenario's ``[[faults]]`` specs; those with ``known_to_controller`` true
    give ``rotor`` (from 1), ``t_s`` and ``known_effectiveness()`` (the λ the controller
    allocates with). A fault kind without ``known_to_controller`` is never known.
    """
    known = [f for f in faults if getattr(f, "known_to_controller", False)]
    if not known:
        return None
    lam = np.ones(vehicle.n_rotors)
    for f in known:
        if f.rotor > vehicle.n_rotors:
            raise ValueError(
                f"faults: rotor {f.rotor} but the vehicle has {vehicle.n_rotors} rotors"
            )
        lam[f.rotor - 1] *= f.known_effectiveness()
    try:
        return pack_reallocation(vehicle, known[0].t_s, lam)
    except ValueError as exc:
        raise ValueError(f"faults: {exc}") from None
