"""Batched fixed-step integration: N vehicles at once, structure-of-arrays, parallel over cores.

Layout: states ``X[k, i]`` (state component k of vehicle i), parameters ``P[k, i]`` (the packed
vector of :mod:`quadsim.model.params`, one column per vehicle), body wrenches ``W[k, i]``.
Vehicles are processed in blocks of :data:`BLOCK` float64 vehicles (the same bytes in float32:
twice the vehicles) that stay in cache for the whole run, each with its own contiguous copy of its
columns of ``P`` and ``W`` (read in place, the 30 rows of the big arrays cost a float32 batch
more than half its speed at 100,000 vehicles, measured); the
inner loops run over the vehicles of a block with unit stride and call the scalar dynamics core
(:func:`quadsim.model.dynamics.quaternion_rhs`, the one implementation), so the compiler can
vectorise them across vehicles (AVX2 / AVX-512). Blocks are spread over the cores with
``numba.prange``.

Each vehicle's arithmetic is that of the single-vehicle kernel (:func:`quadsim.integrate.fixed.integrate_fixed`),
so a batch of N equals N single runs (tested): both take their stages from
:func:`quadsim.integrate.rk.rk_step`.

The kernels are generic over the float type of ``X``, ``W`` and ``P`` (float64, or float32 for
``simulation.precision = "float32"``): see :mod:`quadsim.model.precision`.
"""

from __future__ import annotations

import math

import llvmlite.binding as llvm
import numpy as np
from numba import njit, prange

from quadsim.integrate.rk import rk_stepper
from quadsim.integrate.status import RunStatus
from quadsim.model.dynamics import EULER_COS_PITCH_MIN, euler_rhs, quaternion_rhs
from quadsim.model.state import (I_EULER, I_PITCH, I_Q, I_V, I_W_EULER, I_W_QUAT, NX_EULER, NX_QUAT,
                                 QUAT_CODE)

# The vehicle loops below read and write many arrays; LLVM's default budget of runtime alias
# checks (8 pointer comparisons) makes it refuse to vectorise them ("too many memory checks
# needed"). Raising the budget lets it emit the checks and vectorise across vehicles; the checks
# run once per loop, not per vehicle. This sets a process-wide LLVM option before anything here
# is compiled; it only changes which loops the vectoriser accepts, never results.
for _opt in ("-runtime-memory-check-threshold=100000", "-vectorize-memory-check-threshold=100000",
             "-memory-check-merge-threshold=100000"):
    llvm.set_option("quadsim", _opt)
#: Compiler flags of the batch kernels: division by zero gives inf/nan (caught by the status
#: check) instead of a branch that raises, which would keep the loops scalar.
_FLAGS = dict(cache=True, error_model="numpy")

_COMPLETED = int(RunStatus.COMPLETED)
_DIVERGED = int(RunStatus.DIVERGED)
_SINGULAR = int(RunStatus.SINGULAR)
BLOCK = 64  # float64 vehicles per block: 64 x (13 states x 6 arrays + 30 rows of P, W) x 8 B = 54 KiB, inside L2


@njit(cache=True, inline="always")
def block_size(like: np.ndarray) -> int:
    """Vehicles per block for states of the float type of ``like``: :data:`BLOCK` float64 vehicles,
    the same bytes in float32 (128 vehicles)."""
    return BLOCK * 8 // like.itemsize


@njit(**_FLAGS)
def _deriv_block(ctx, stage: int, t: float, xs: np.ndarray, out: np.ndarray) -> None:
    """Right-hand side of a block for :func:`~quadsim.integrate.rk.rk_stepper`, ``ctx = (model, W, P, i0)``:
    ``out[:, j] = f(xs[:, j])`` for vehicle ``i0 + j`` under its constant wrench ``W[:, i0 + j]``."""
    model, W, P, i0 = ctx
    nb = xs.shape[1]
    if model == QUAT_CODE:
        for j in range(nb):
            i = i0 + j
            d = quaternion_rhs(xs[I_V, j], xs[I_V + 1, j], xs[I_V + 2, j], xs[I_Q, j], xs[I_Q + 1, j],
                               xs[I_Q + 2, j], xs[I_Q + 3, j], xs[I_W_QUAT, j], xs[I_W_QUAT + 1, j],
                               xs[I_W_QUAT + 2, j], W[0, i], W[1, i], W[2, i], W[3, i], P, i)
            for k in range(NX_QUAT):
                out[k, j] = d[k]
    else:
        for j in range(nb):
            i = i0 + j
            d = euler_rhs(xs[I_V, j], xs[I_V + 1, j], xs[I_V + 2, j], xs[I_EULER, j], xs[I_EULER + 1, j],
                          xs[I_EULER + 2, j], xs[I_W_EULER, j], xs[I_W_EULER + 1, j], xs[I_W_EULER + 2, j],
                          W[0, i], W[1, i], W[2, i], W[3, i], P, i)
            for k in range(NX_EULER):
                out[k, j] = d[k]


_rk_step_block = rk_stepper(_deriv_block)


@njit(**_FLAGS)
def block_step(stages: int, model: int, h: float, x: np.ndarray, W: np.ndarray, P: np.ndarray,
                i0: int, K: np.ndarray, xs: np.ndarray) -> None:
    """One step of a block (nx, nb) in place: :func:`~quadsim.integrate.rk.rk_stepper`'s step, then renormalize."""
    _rk_step_block(stages, (model, W, P, i0), 0.0, h, x, K, xs, x)
    if model == QUAT_CODE:
        normalize_quat_columns(x)


@njit(inline="always", error_model="numpy")
def normalize_quat_columns(x: np.ndarray) -> None:
    """Renormalize the quaternion of every vehicle column of ``x`` (nx, nb) in place (spec section 3):
    the arithmetic of :func:`quadsim.model.rotation.normalize_quat` per vehicle, vectorised across them."""
    for j in range(x.shape[1]):
        n = math.sqrt(x[I_Q, j] * x[I_Q, j] + x[I_Q + 1, j] * x[I_Q + 1, j] + x[I_Q + 2, j] * x[I_Q + 2, j]
                      + x[I_Q + 3, j] * x[I_Q + 3, j])
        for k in range(I_Q, I_Q + 4):
            x[k, j] /= n


@njit(inline="always", error_model="numpy")
def broken_columns(model: int, x: np.ndarray, alive: np.ndarray, sums: np.ndarray, broken: np.ndarray) -> bool:
    """Flag (``broken[j]``) every vehicle column of ``x`` (nx, nb) that
    :func:`quadsim.integrate.fixed.state_check` would not pass (a non-finite component; an Euler
    state at the pitch singularity); returns whether an ``alive`` vehicle is flagged
    (:func:`column_status` then gives its code).

    Vectorised across the block: a finite sum of a column's components (``sums``, scratch (nb,))
    means every component is finite, so only a block with a non-finite sum (or an Euler state past
    the bound) runs the per-component test, which decides."""
    nx, nb = x.shape
    for j in range(nb):
        sums[j] = x[0, j]
    for c in range(1, nx):
        for j in range(nb):
            sums[j] += x[c, j]
    flagged = False
    for j in range(nb):  # branch-free
        flagged |= alive[j] & ~(abs(sums[j]) < math.inf)
    if model != QUAT_CODE:
        for j in range(nb):
            flagged |= alive[j] & (math.cos(x[I_PITCH, j]) < EULER_COS_PITCH_MIN)
    if not flagged:
        return False
    any_alive = False
    for j in range(nb):
        broken[j] = column_status(model, x, j) != _COMPLETED
        any_alive |= alive[j] & broken[j]
    return any_alive


@njit(error_model="numpy")
def column_status(model: int, x: np.ndarray, j: int) -> int:
    """The :class:`~quadsim.integrate.status.RunStatus` code of vehicle column ``j`` of ``x``, as
    :func:`quadsim.integrate.fixed.state_check` gives it for that state (non-finite first)."""
    for c in range(x.shape[0]):
        if not math.isfinite(x[c, j]):
            return _DIVERGED
    if model != QUAT_CODE and math.cos(x[I_PITCH, j]) < EULER_COS_PITCH_MIN:
        return _SINGULAR
    return _COMPLETED


@njit(**_FLAGS)
def guarded_step(stages: int, model: int, h: float, x: np.ndarray, W: np.ndarray, P: np.ndarray, i0: int,
                 scratch, alive: np.ndarray, X: np.ndarray, status: np.ndarray, stop_step: np.ndarray,
                 step: int) -> int:
    """:func:`block_step` of the block ``x`` (vehicles ``i0 ..``), then the status check of every vehicle
    still ``alive`` (as :func:`quadsim.integrate.fixed.state_check`).

    A vehicle whose state became non-finite (DIVERGED) or reached the Euler singularity (SINGULAR)
    stops: ``alive`` False, its code in ``status``, ``step`` in ``stop_step`` and its last good state
    (the state before this step) in ``X[:, i0 + j]``, as a single run's last row. ``scratch`` is
    ``(K, xs, good)``. Returns how many vehicles stopped.

    The check is vectorised across the block: the state sums (each in the single run's order,
    component 0 first, so the same sums to the bit) go into a row of ``K`` (the stage derivatives
    are dead after the step), then one branch-free pass flags the block; only a flagged block runs
    the per-vehicle loop. A per-vehicle loop alone cost ~10 ns per vehicle-step (measured), a
    quarter of a float32 RK4 step.
    """
    K, xs, good = scratch
    nx, nb = x.shape
    for c in range(nx):
        for j in range(nb):
            good[c, j] = x[c, j]
    block_step(stages, model, h, x, W, P, i0, K, xs)
    sums = K[0, 0]
    for j in range(nb):
        sums[j] = x[0, j]  # = 0 + x[0, j]: the single run's sum starts from zero
    for c in range(1, nx):
        for j in range(nb):
            sums[j] += x[c, j]
    flagged = False
    for j in range(nb):  # branch-free: | of the per-vehicle tests
        flagged |= alive[j] & ~(abs(sums[j]) < math.inf)
    if model != QUAT_CODE:
        for j in range(nb):
            flagged |= alive[j] & (math.cos(x[I_PITCH, j]) < EULER_COS_PITCH_MIN)
    stopped = 0
    if not flagged:
        return stopped
    for j in range(nb):
        if alive[j]:
            code = _COMPLETED
            if not math.isfinite(sums[j]):
                code = _DIVERGED
            elif model != QUAT_CODE and math.cos(x[I_PITCH, j]) < EULER_COS_PITCH_MIN:
                code = _SINGULAR
            if code != _COMPLETED:
                alive[j] = False
                stopped += 1
                status[i0 + j] = code
                stop_step[i0 + j] = step
                for c in range(nx):
                    X[c, i0 + j] = good[c, j]
    return stopped


@njit(parallel=True, **_FLAGS)
def integrate_batch(stages: int, model: int, X: np.ndarray, W: np.ndarray, P: np.ndarray, t_grid: np.ndarray,
                    log_every: int, LOG: np.ndarray, status: np.ndarray, stop_step: np.ndarray) -> None:
    """Advance N vehicles along ``t_grid`` [s] (fixed steps) under constant body wrenches.

    The step lengths are ``t_grid[k + 1] - t_grid[k]``, as in the single-vehicle loop, so each
    vehicle's numbers are those of a single run to the bit.

    Parameters
    ----------
    stages : int
        :func:`~quadsim.integrate.rk.kernel_stages` of the tableau (1 Euler, 4 RK4).
    model : int
        :class:`~quadsim.model.state.AttitudeModel` code.
    X : ndarray, shape (nx, N)
        Initial states, overwritten with the final states (a vehicle that stopped keeps its last
        good state).
    W : ndarray, shape (4, N)
        Body wrench (T, tau_x, tau_y, tau_z) of each vehicle [N, N m].
    P : ndarray, shape (PV_SIZE, N)
        Packed parameters, one column per vehicle.
    log_every : int
        Store the state every ``log_every`` steps into ``LOG`` (0: no log).
    LOG : ndarray, shape (n_log, nx, N)
        Decimated states, row 0 the initial state (unused if ``log_every`` is 0).
    status, stop_step : ndarray, shape (N,)
        Output: :class:`~quadsim.integrate.status.RunStatus` code per vehicle and the step at
        which it stopped (``n_steps`` if completed).
    """
    nx, n = X.shape
    n_steps = t_grid.shape[0] - 1
    block = block_size(X)
    n_blocks = (n + block - 1) // block
    for b in prange(n_blocks):
        i0 = b * block
        nb = min(block, n - i0)
        x = np.empty((nx, nb), X.dtype)
        last = np.empty((nx, nb), X.dtype)
        xs = np.empty((nx, nb), X.dtype)
        K = np.empty((4, nx, nb), X.dtype)
        alive = np.ones(nb, dtype=np.bool_)
        Pb = np.empty((P.shape[0], nb), P.dtype)  # the block's own columns: no cache-set conflicts
        Wb = np.empty((W.shape[0], nb), W.dtype)  # between the rows of P and W (N a multiple of 1024)
        for c in range(P.shape[0]):
            for j in range(nb):
                Pb[c, j] = P[c, i0 + j]
        for c in range(W.shape[0]):
            for j in range(nb):
                Wb[c, j] = W[c, i0 + j]
        Xb, status_b, stop_b = X[:, i0:i0 + nb], status[i0:i0 + nb], stop_step[i0:i0 + nb]
        for c in range(nx):
            for j in range(nb):
                x[c, j] = X[c, i0 + j]
        for j in range(nb):
            status[i0 + j] = _COMPLETED
            stop_step[i0 + j] = n_steps
        if log_every > 0:
            for c in range(nx):
                for j in range(nb):
                    LOG[0, c, i0 + j] = x[c, j]
        n_alive = nb
        for step in range(n_steps):
            if n_alive == 0:
                break
            n_alive -= guarded_step(stages, model, t_grid[step + 1] - t_grid[step], x, Wb, Pb, 0, (K, xs, last),
                                    alive, Xb, status_b, stop_b, step)
            if log_every > 0 and (step + 1) % log_every == 0:
                r = (step + 1) // log_every
                for c in range(nx):
                    for j in range(nb):
                        LOG[r, c, i0 + j] = x[c, j]
        for c in range(nx):
            for j in range(nb):
                if alive[j]:
                    X[c, i0 + j] = x[c, j]
