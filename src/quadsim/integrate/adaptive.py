"""Reference integration with SciPy's adaptive solvers (``RK45``, ``DOP853``, ``LSODA``).

The right-hand side is the same compiled :func:`~quadsim.integrate.fixed.plant_rhs` as in the
fixed-step loops. For the quaternion form the stabilizing term
:math:`-k(\\lVert q\\rVert^2-1)q` of spec section 3 keeps the norm at one between the output
times (it vanishes on the unit sphere, so it does not change the solution).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quadsim.integrate.fixed import plant_rhs
from quadsim.integrate.status import RunStatus, diverged_reason, singular_reason
from quadsim.model.dynamics import EULER_COS_PITCH_MIN
from quadsim.model.plant import Command, Plant
from quadsim.model.state import I_PITCH, Q_WB, QUAT_CODE

ADAPTIVE_METHODS = ("RK45", "DOP853", "LSODA")
QUAT_STABILIZATION = 10.0  # 1/s, gain k of the norm-stabilizing term (spec section 3)


def integrate_adaptive(
    method: str, plant: Plant, k_F: np.ndarray, command: Command, t_grid: np.ndarray, x0: np.ndarray,
    rtol: float, atol: float, progress: Callable[[float], None] | None = None,
) -> tuple[RunStatus, np.ndarray, str]:
    """Integrate with ``scipy.integrate.solve_ivp`` and sample the solution at ``t_grid``.

    ``plant``, ``k_F`` and ``command`` as in :func:`~quadsim.integrate.fixed.integrate_fixed`.

    Returns
    -------
    (status, X, reason)
        The run status, the states at the first ``len(X)`` grid times, and a reason ('' if completed).
    """
    from scipy.integrate import solve_ivp  # imported here: SciPy is only needed for reference runs

    omega_sq = np.empty(command.values.shape[1])
    wrench = np.empty(4)
    is_quat = plant.model == QUAT_CODE

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        xdot = np.empty_like(x)
        plant_rhs(t, x, plant, k_F, command, omega_sq, wrench, xdot)
        if is_quat:
            q = x[Q_WB]
            xdot[Q_WB] -= QUAT_STABILIZATION * (q @ q - 1.0) * q
        if progress is not None:
            progress(t)
        return xdot

    events = []
    if not is_quat:
        def singular(t: float, x: np.ndarray) -> float:
            return np.cos(x[I_PITCH]) - EULER_COS_PITCH_MIN  # crosses zero before pitch reaches +-90 deg

        singular.terminal = True
        events.append(singular)

    with np.errstate(all="ignore"):
        sol = solve_ivp(fun, (t_grid[0], t_grid[-1]), x0, method=method, t_eval=t_grid, rtol=rtol,
                        atol=atol, events=events or None)
    X = np.ascontiguousarray(sol.y.T)
    finite = np.all(np.isfinite(X), axis=1)
    if not np.all(finite):
        bad = int(np.argmin(finite))
        return RunStatus.DIVERGED, X[:bad], diverged_reason(float(t_grid[bad]))
    if sol.status == 1 and events and len(sol.t_events[0]):
        t_s = float(sol.t_events[0][0])
        return RunStatus.SINGULAR, X, singular_reason(t_s, EULER_COS_PITCH_MIN)
    if sol.status != 0:
        return RunStatus.DIVERGED, X, f"{method} failed: {sol.message}"
    if is_quat:
        X[:, Q_WB] /= np.linalg.norm(X[:, Q_WB], axis=1, keepdims=True)
    return RunStatus.COMPLETED, X, ""

