r"""The closed-loop batch vectorised across vehicles: structure of arrays, figures on the fly.

:func:`fly_closed_soa` flies N vehicles of the papers' plant closed loop in blocks of
:data:`~quadsim.integrate.batch.BLOCK` vehicles (``numba.prange`` over the blocks). Within a block
the state is a (component, vehicle) array and every physics step is the open-loop batch's block
step (:func:`quadsim.integrate.batch.guarded_step`: the one Runge-Kutta step over the scalar
dynamics core, vectorised across the vehicles, each under its own held body wrench). Every
``n_sub`` steps each vehicle's controller runs (the same compiled controller, reference and
allocation as a single run: :func:`quadsim.control.base.builtin_step`,
:func:`quadsim.control.allocation.allocate_scheme`) and sets its body wrench
:math:`M\,\omega^2` (spec section 4).

By default nothing is logged per time step: the tracking figures of :data:`SOA_FIGURES` are
accumulated as the vehicles fly (RMS and largest position error, largest tilt, and the envelope
bound of :func:`quadsim.sim.fly.envelope_reason`), so memory per vehicle is its inputs and outputs.
Given stacked log buffers (a :class:`~quadsim.sim.closedloop.ClosedLoopLog` whose arrays have a
leading vehicle axis), each vehicle's rows 0, ``every``, 2 ``every``, ... are also written there, as
its single run logs them (every row: the sweeps' logged batch,
:func:`quadsim.sim.closed_batch.fly_closed_logged`; every ``every``-th: the decimated log of
:func:`quadsim.sim.closed_batch.fly_closed_setups`).

Each vehicle does the arithmetic of its single run (:func:`quadsim.sim.closedloop.fly_closed_kernel`)
in the same order, so final states, rotor speeds and statuses equal the single runs to the bit
(tested); the figures are sums in time order, as the one-vehicle-per-thread batch computes them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from quadsim.control.allocation import AllocationInputs, allocate_scheme_inline
from quadsim.control.base import builtin_step_inline, controller_with
from quadsim.control.layout import CS_SAT
from quadsim.inline import inlined
from quadsim.integrate.batch import BLOCK, guarded_step
from quadsim.integrate.status import RunStatus
from quadsim.model.dynamics import body_wrench
from quadsim.model.state import I_EULER, I_P, I_PITCH, I_Q, NX_QUAT, QUAT_CODE
from quadsim.sim.closedloop import ClosedLoopLog, measured_state
from quadsim.sim.fly import ENVELOPE_ERROR_MIN, ENVELOPE_EXTENT_FACTOR
from quadsim.traj.flat import NREF, REF_POS, REF_YAW
from quadsim.traj.reference import reference_at, reference_row

_COMPLETED = int(RunStatus.COMPLETED)
_body_wrench = inlined(body_wrench)
_measured_state = inlined(measured_state)

#: Columns of the figures ``FIG`` (N, 4): the batch metrics, then the envelope bound [m]
SOA_FIGURES = ("rms_position_error", "max_position_error", "max_tilt_deg", "envelope_bound")


@njit(cache=True, inline="always", error_model="numpy")
def cos_tilt(model: int, x: np.ndarray, j: int) -> float:
    """Cosine of the tilt of column ``j`` of the states ``x`` (nx, k) (its body z axis from the vertical: R33)."""
    if model == QUAT_CODE:  # R33 = q0^2 - q1^2 - q2^2 + q3^2
        return x[I_Q, j] ** 2 - x[I_Q + 1, j] ** 2 - x[I_Q + 2, j] ** 2 + x[I_Q + 3, j] ** 2
    return math.cos(x[I_EULER, j]) * math.cos(x[I_PITCH, j])


# The tracking figures of a batch vehicle, accumulated row by row in column j of F (4, k): the sum of
# the squared position errors, the largest squared error, the smallest R33 and the largest squared
# distance of the reference from the start. They become metres and degrees once, at the end: sqrt
# and acos are monotonic, so that is the maximum of the per-row values to the bit.

@njit(cache=True)
def figures_start(k: int) -> np.ndarray:
    """Empty accumulators of :func:`figures_row` for ``k`` vehicles."""
    F = np.zeros((4, k))
    F[2, :] = np.inf
    return F


@njit(cache=True, inline="always", error_model="numpy")
def col3(A: np.ndarray, i: int, j: int) -> tuple:
    """``(A[i, j], A[i + 1, j], A[i + 2, j])``: three entries as scalars (no array view, which would
    cost reference-count updates in the vehicle loops)."""
    return A[i, j], A[i + 1, j], A[i + 2, j]


@njit(cache=True, inline="always", error_model="numpy")
def figures_row(F: np.ndarray, j: int, p: tuple, p_ref: tuple, p0: tuple, r33: float) -> None:
    """Add one row to vehicle ``j``'s figures: position ``p``, reference position ``p_ref`` and start
    position ``p0`` [m] (3-tuples), tilt cosine ``r33`` (:func:`cos_tilt`)."""
    e2 = 0.0
    x2 = 0.0
    for k in range(3):
        d = p[k] - p_ref[k]
        e2 += d * d
        d = p_ref[k] - p0[k]
        x2 += d * d
    F[0, j] += e2
    F[1, j] = max(F[1, j], e2)
    F[2, j] = min(F[2, j], r33)
    F[3, j] = max(F[3, j], x2)


@njit(cache=True, error_model="numpy")
def figures_end(F: np.ndarray, j: int, rows: int, FIG: np.ndarray, v: int) -> None:
    """Row ``v`` of ``FIG`` (:data:`SOA_FIGURES`) from vehicle ``j``'s accumulators over ``rows`` rows:
    RMS and largest position error [m], largest tilt [deg], and the single run's envelope bound [m]
    (:func:`quadsim.sim.fly.envelope_reason`)."""
    FIG[v, 0] = math.sqrt(F[0, j] / rows)
    FIG[v, 1] = math.sqrt(F[1, j])
    FIG[v, 2] = math.degrees(math.acos(min(1.0, max(-1.0, F[2, j]))))
    FIG[v, 3] = ENVELOPE_ERROR_MIN + ENVELOPE_EXTENT_FACTOR * math.sqrt(F[3, j])


@njit(cache=True, error_model="numpy")
def _fly_block(b: int, kinds: tuple, plant: tuple, X: np.ndarray, t_grid: np.ndarray, ctrls, refs, allocs, out,
               logs) -> None:
    """Fly block ``b`` of the vehicles (the arguments of :func:`fly_closed_soa`)."""
    stages, model, n_sub, shared_ref, every = kinds
    P, MIX = plant
    W, OMF, status, last, FIG = out
    nx, n = X.shape
    n_steps = t_grid.shape[0] - 1
    n_rot = MIX.shape[2]
    i0 = b * BLOCK
    nb = min(BLOCK, n - i0)
    x = np.empty((nx, nb))
    good = np.empty((nx, nb))
    xs = np.empty((nx, nb))
    K = np.empty((4, nx, nb))
    xv = np.empty(nx)
    xm = np.empty(NX_QUAT)
    r = np.empty(NREF)
    wrench_c = np.empty(4)
    wrench = np.empty(4)
    W2 = np.zeros((nb, n_rot))
    n_g = ctrls.gains.shape[1]
    n_cs = ctrls.state.shape[1]
    g1 = np.empty(n_g)
    cs1 = np.empty(n_cs)
    ctrl = controller_with(ctrls, g1, cs1)
    P1 = np.empty((n_rot, 4))
    lo1 = np.empty(n_rot)
    hi1 = np.empty(n_rot)
    MIX1 = np.empty((4, n_rot))
    w2 = np.empty(n_rot)
    alloc = AllocationInputs(allocs.scheme, P1, lo1, hi1)
    sat = np.zeros(nb, dtype=np.int64)
    alive = np.ones(nb, dtype=np.bool_)
    logged = logs.X.shape[0] > 0
    F = figures_start(nb)
    for c in range(nx):
        for j in range(nb):
            x[c, j] = X[c, i0 + j]
    for j in range(nb):
        status[i0 + j] = _COMPLETED
        last[i0 + j] = n_steps
    n_alive = nb
    for i in range(n_steps + 1):
        t = t_grid[i]
        control = i % n_sub == 0 and i < n_steps
        if shared_ref:  # one reference for every vehicle: evaluated once per step (the same numbers)
            reference_at(reference_row(refs, 0), t, r)
        for j in range(nb):
            if not alive[j]:
                continue
            v = i0 + j
            if not shared_ref:
                reference_at(reference_row(refs, v), t, r)
            figures_row(F, j, col3(x, I_P, j), (r[REF_POS.start], r[REF_POS.start + 1], r[REF_POS.start + 2]),
                        col3(X, I_P, v), cos_tilt(model, x, j))
            if control:  # the single run's control update: measured state, controller, allocation
                for k in range(nx):
                    xv[k] = x[k, j]
                _measured_state(model, xv, xm)
                # vehicle v's rows are copied into the block's own buffers (views of them would each
                # cost reference-count updates, shared by the threads), the state copied back
                for k in range(n_g):
                    g1[k] = ctrls.gains[v, k]
                for k in range(n_cs):
                    cs1[k] = ctrls.state[v, k]
                cs1[CS_SAT] = float(sat[j])
                builtin_step_inline(ctrl, t, xm, r, wrench_c)
                for k in range(n_cs):
                    ctrls.state[v, k] = cs1[k]
                for i_r in range(n_rot):
                    lo1[i_r] = allocs.w2_min[v, i_r]
                    hi1[i_r] = allocs.w2_max[v, i_r]
                    for k in range(4):
                        P1[i_r, k] = allocs.P[v, i_r, k]
                        MIX1[k, i_r] = MIX[v, k, i_r]
                sat[j] = allocate_scheme_inline(alloc, wrench_c, w2)
                _body_wrench(w2, MIX1, wrench)
                for i_r in range(n_rot):
                    W2[j, i_r] = w2[i_r]
                for k in range(4):
                    W[k, v] = wrench[k]
            if logged and i % every == 0:
                log_row(logs, v, i // every, x, j, r, W2, sat[j])
        if i == n_steps or n_alive == 0:
            break
        # a vehicle that stops keeps its last good state in X[:, v] (not read again) and row i as its last
        n_alive -= guarded_step(stages, model, t_grid[i + 1] - t, x, W, P, i0, (K, xs, good), alive, X, status,
                                last, i)
    for j in range(nb):
        v = i0 + j
        if alive[j]:
            for c in range(nx):
                X[c, v] = x[c, j]
        for k in range(n_rot):
            OMF[v, k] = math.sqrt(W2[j, k])
        figures_end(F, j, last[v] + 1, FIG, v)


@njit(cache=True, inline="always", error_model="numpy")
def log_row(logs, v: int, i: int, x: np.ndarray, j: int, r: np.ndarray, W2: np.ndarray, sat: int) -> None:
    """Row ``i`` of vehicle ``v``'s log in the stacked ``logs`` as :func:`~quadsim.sim.closedloop.closed_loop`
    writes a row: the state (column ``j`` of the block ``x``), the reference ``r`` (x, y, z [m], yaw [rad]),
    the held rotor speeds ``sqrt(W2[j])`` [rad/s] and the saturation flag."""
    for c in range(x.shape[0]):
        logs.X[v, i, c] = x[c, j]
    for k in range(3):
        logs.REF[v, i, k] = r[REF_POS.start + k]
    logs.REF[v, i, 3] = r[REF_YAW]
    for k in range(W2.shape[1]):
        logs.OMEGA[v, i, k] = math.sqrt(W2[j, k])
    logs.SAT[v, i] = sat


def no_logs(n_rot: int) -> ClosedLoopLog:
    """Empty stacked logs: :func:`fly_closed_soa` (and the per-vehicle batch) keep no rows."""
    return ClosedLoopLog(np.empty((0, 0, 0)), np.empty((0, 0, 4)), np.empty((0, 0, n_rot)), np.empty((0, 0)),
                         np.empty((0, 0, n_rot)))


@njit(cache=True, parallel=True, error_model="numpy")
def fly_closed_soa(kinds: tuple, plant: tuple, X: np.ndarray, t_grid: np.ndarray, ctrls, refs, allocs, out,
                   logs) -> None:
    """Fly N vehicles of the papers' plant closed loop, vectorised across vehicles.

    Parameters
    ----------
    kinds : tuple
        ``(stages, model, n_sub, shared_ref, every)``: :func:`~quadsim.integrate.rk.kernel_stages`
        of the tableau, the attitude form's code, physics steps per control update, whether every
        row of ``refs`` is the same reference (a Monte Carlo over vehicles on one trajectory: it is
        evaluated once per step, not once per vehicle), and the log interval [steps] of ``logs``.
    plant : tuple
        ``(P, MIX)``: packed parameters (PV_SIZE, N), one column per vehicle, and the mixers
        (N, 4, n_rot).
    X : ndarray, shape (nx, N)
        Initial states, overwritten with the final states (a vehicle that stopped keeps its last
        good state, as a single run's last row).
    t_grid : ndarray, shape (n + 1,)
        Physics steps [s]; the controllers run every ``n_sub`` steps.
    ctrls, refs, allocs
        Stacked controller inputs (their ``state`` (N, n_cs) updated in place), reference inputs
        and allocation inputs (row i: vehicle i).
    out : tuple
        ``(W, OMF, status, last, FIG)``: scratch body wrenches (4, N); the last rotor speeds (N, n_rot)
        [rad/s]; RunStatus codes and last valid rows (N,); the figures (N, 4) of :data:`SOA_FIGURES`.
    logs : ClosedLoopLog
        Stacked logs (``X`` (N, m, nx), ``REF`` (N, m, 4), ``OMEGA`` (N, m, n_rot), ``SAT`` (N, m);
        ``WCMD`` unused), ``m = n // every + 1``: row ``r`` of vehicle ``v`` is its row ``r * every``,
        filled over its valid rows; or :func:`no_logs`.
    """
    # the tuples are taken apart here and made again in the loop: a tuple unpacked in this function
    # cannot enter the prange body whole (Numba's parfor lowering)
    stages, model, n_sub, shared_ref, every = kinds
    P, MIX = plant
    W, OMF, status, last, FIG = out
    n = X.shape[1]
    for k in range(4):
        for v in range(n):
            W[k, v] = 0.0
    for b in prange((n + BLOCK - 1) // BLOCK):
        _fly_block(b, (stages, model, n_sub, shared_ref, every), (P, MIX), X, t_grid, ctrls, refs, allocs,
                   (W, OMF, status, last, FIG), logs)
