"""Reference integration with SciPy's adaptive solvers (``RK45``, ``DOP853``, ``LSODA``).

The right-hand side is the same compiled :func:`~quadsim.integrate.fixed.plant_rhs` as in the
fixed-step loops. For the quaternion form the stabilizing term
:math:`-k(\\lVert q\\rVert^2-1)q` of spec section 3 keeps the norm at one between the output
times (it vanishes on the unit sphere, so it does not change the solution).

A run has a budget of right-hand-side evaluations (:func:`evaluation_budget`): tolerances too tight
for the problem make the solvers take ever smaller steps, and a run that spends its budget stops
as ``diverged`` with a reason naming ``simulation.rtol`` / ``simulation.atol``, keeping the rows so far.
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
#: Right-hand-side evaluations allowed per output row, and at least (see :func:`evaluation_budget`).
EVALS_PER_ROW, EVALS_MIN = 200, 2_000_000


def evaluation_budget(n_rows: int) -> int:
    """Most right-hand-side evaluations of an adaptive run with ``n_rows`` output rows.

    At the default tolerances (1e-10, 1e-12) the built-in scenarios need 2 to 60 evaluations per
    1 ms row (DOP853 at rtol 1e-13 on a tumbling flight: about 90); 200 per row, and at least
    2e6 (about a minute), leaves room for any tolerance that finishes.
    """
    return max(EVALS_MIN, EVALS_PER_ROW * int(n_rows))


class EvaluationBudget:
    """A terminal ``solve_ivp`` event that fires once the right-hand side was called ``budget`` times.

    Call :meth:`count` in the right-hand side. The event value is ``+1`` until the budget is spent;
    then it becomes ``t_stop - t`` with ``t_stop`` inside the step that spent it, so the solver's
    root search finds ``t_stop`` and stops there with the rows before it.
    """

    terminal = True

    def __init__(self, budget: int) -> None:
        self.budget, self.calls, self.t_stop, self._t_last = budget, 0, None, None

    def count(self) -> None:
        """One right-hand-side evaluation."""
        self.calls += 1

    def __call__(self, t: float, x: np.ndarray) -> float:
        if self.t_stop is None:
            if self.calls < self.budget:
                self._t_last = t
                return 1.0
            self.t_stop = t if self._t_last is None else 0.5 * (self._t_last + t)
        return self.t_stop - t

    def reason(self, method: str) -> str:
        """Reason text of a run stopped by the budget."""
        return (f"{method} spent its budget of {self.budget:.3g} right-hand-side evaluations by t = "
                f"{self.t_stop:.6g} s: the tolerances are too tight for this flight (loosen simulation.rtol "
                "or simulation.atol, or use a fixed-step integrator)")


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
        budget.count()
        return xdot

    budget = EvaluationBudget(evaluation_budget(len(t_grid)))

    def singular(t: float, x: np.ndarray) -> float:
        return np.cos(x[I_PITCH]) - EULER_COS_PITCH_MIN  # crosses zero before pitch reaches +-90 deg

    singular.terminal = True

    return solve_segments(fun, method, t_grid, x0, rtol, atol, command.times, is_quat, budget=budget,
                          singular=None if is_quat else singular)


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
    rtol: float, atol: float, row_times: np.ndarray, is_quat: bool, budget: EvaluationBudget | None = None,
    singular: Callable[[float, np.ndarray], float] | None = None,
) -> tuple[RunStatus, np.ndarray, str]:
    """``solve_ivp`` from ``x0`` over ``t_grid`` restarted at every command-table row (:func:`segment_edges`).

    Each segment ``[t_k, t_k+1]`` starts from the state the previous one ended with and returns the
    grid times inside it; a horizon without interior rows is one ``solve_ivp`` call over the grid.
    ``budget`` (counted in ``fun``, shared by all segments) and ``singular`` (the Euler form's
    terminal pitch-limit event) are optional terminal events. Quaternion rows are renormalized at
    the end (``is_quat``).

    Returns
    -------
    (status, X, reason)
        The run status, the states at the first ``len(X)`` grid times, and a reason ('' if completed).
    """
    from scipy.integrate import solve_ivp  # imported here: SciPy is only needed for reference runs

    events = [e for e in (budget, singular) if e is not None] or None
    i_singular = len(events) - 1 if singular is not None else None
    edges = segment_edges(t_grid, row_times)
    pieces = []
    x = np.asarray(x0, dtype=float)
    with np.errstate(all="ignore"):
        for k in range(len(edges) - 1):
            a, b = edges[k], edges[k + 1]
            lo = 0 if k == 0 else int(np.searchsorted(t_grid, a, side="right"))  # t == a was the last segment's
            hi = int(np.searchsorted(t_grid, b, side="right")) if k < len(edges) - 2 else len(t_grid)
            t_eval = t_grid[lo:hi]
            if not (len(t_eval) and t_eval[-1] == b):  # the state at b starts the next segment
                t_eval = np.append(t_eval, b)
            sol = solve_ivp(fun, (a, b), x, method=method, t_eval=t_eval, rtol=rtol, atol=atol, events=events)
            Y = np.reshape(sol.y, (len(x0), -1)).T  # sol.y is [] if no row was reached
            pieces.append(Y[:hi - lo])
            if sol.status != 0 or len(Y) < len(t_eval):
                break
            x = Y[-1].copy()
            if not np.all(np.isfinite(x)):
                break
    X = np.ascontiguousarray(np.concatenate(pieces))
    finite = np.all(np.isfinite(X), axis=1)
    if not np.all(finite):
        bad = int(np.argmin(finite))
        return RunStatus.DIVERGED, X[:bad], diverged_reason(float(t_grid[bad]))
    if sol.status == 1 and i_singular is not None and len(sol.t_events[i_singular]):
        t_s = float(sol.t_events[i_singular][0])
        return RunStatus.SINGULAR, X, singular_reason(t_s, EULER_COS_PITCH_MIN)
    if sol.status == 1 and budget is not None and budget.t_stop is not None:
        return RunStatus.DIVERGED, X, budget.reason(method)
    if sol.status != 0:
        return RunStatus.DIVERGED, X, f"{method} failed: {sol.message}"
    if is_quat:
        X[:, Q_WB] /= np.linalg.norm(X[:, Q_WB], axis=1, keepdims=True)
    return RunStatus.COMPLETED, X, ""
