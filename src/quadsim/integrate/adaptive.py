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
    """Integrate with ``scipy.integrate.solve_ivp`` and sample the solution at ``t_grid`` (:func:`solve_segments`).

    ``plant``, ``k_F`` and ``command`` as in :func:`~quadsim.integrate.fixed.integrate_fixed`.

    Returns
    -------
    (status, X, reason)
        The run status, the states at the first ``len(X)`` grid times, and a reason ('' if completed).
    """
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

    return solve_segments(fun, method, t_grid, x0, rtol, atol, command.times, is_quat, singular=events)


def segment_edges(t_grid: np.ndarray, row_times: np.ndarray) -> np.ndarray:
    """Start and end times [s] of the integration segments: ``t_grid[0]``, every command-table row
    time strictly inside the horizon, ``t_grid[-1]``.

    The command is piecewise linear in time with a kink (or, for close rows, a near-step) at each
    row; an adaptive step across a row is controlled by an error estimate that assumes a smooth
    right-hand side and can be accepted with an error far above the tolerance. Restarting at the
    rows integrates only smooth pieces (Hairer, Norsett & Wanner, *Solving ODEs I*, sec. II.6).
    """
    t0, t1 = float(t_grid[0]), float(t_grid[-1])
    rows = np.asarray(row_times, dtype=float)
    inside = rows[(rows > t0) & (rows < t1)]
    return np.concatenate(([t0], inside, [t1]))


def solve_segments(
    fun: Callable[[float, np.ndarray], np.ndarray], method: str, t_grid: np.ndarray, x0: np.ndarray,
    rtol: float, atol: float, row_times: np.ndarray, is_quat: bool, singular=(),
) -> tuple[RunStatus, np.ndarray, str]:
    """``solve_ivp`` from ``x0`` over ``t_grid`` restarted at every command-table row (:func:`segment_edges`).

    Each segment ``[t_k, t_k+1]`` starts from the state the previous one ended with and returns the
    grid times inside it; a horizon without interior rows is one ``solve_ivp`` call over the grid.
    ``singular`` is an optional one-element list with a terminal event function (the Euler form's
    pitch limit). Quaternion rows are renormalized at the end (``is_quat``).

    Returns
    -------
    (status, X, reason)
        The run status, the states at the first ``len(X)`` grid times, and a reason ('' if completed).
    """
    from scipy.integrate import solve_ivp  # imported here: SciPy is only needed for reference runs

    edges = segment_edges(t_grid, row_times)
    events = list(singular) or None
    pieces = []
    sol = None
    x = np.asarray(x0, dtype=float)
    with np.errstate(all="ignore"):
        for k in range(len(edges) - 1):
            a, b = edges[k], edges[k + 1]
            lo = 0 if k == 0 else int(np.searchsorted(t_grid, a, side="right"))  # t == a was the last segment's
            hi = int(np.searchsorted(t_grid, b, side="right"))
            t_eval = t_grid[lo:hi]
            ends_on_grid = len(t_eval) > 0 and t_eval[-1] == b
            if not ends_on_grid:  # the state at b starts the next segment
                t_eval = np.append(t_eval, b)
            sol = solve_ivp(fun, (a, b), x, method=method, t_eval=t_eval, rtol=rtol, atol=atol, events=events)
            Y = sol.y.T
            n_grid = min(len(Y), hi - lo)
            pieces.append(Y[:n_grid])
            if sol.status != 0 or len(Y) < len(t_eval):
                break
            x = Y[-1].copy()
            if not np.all(np.isfinite(x)):
                break
    X = np.ascontiguousarray(np.concatenate(pieces)) if pieces else np.empty((0, len(x0)))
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

