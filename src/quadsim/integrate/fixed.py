"""Compiled fixed-step integration of the open-loop plant (explicit Runge-Kutta tableaux).

Every step is the one Runge-Kutta step (:func:`quadsim.integrate.rk.rk_stepper`) with a
right-hand side chosen here: the papers' plant under the body wrench of the command table sampled
at the stage times or held constant (:func:`integrate_fixed`),
or the plant with the optional effects (:func:`integrate_effects`, which alone compiles
:func:`~quadsim.model.dynamics.effects_rhs`). After each step :func:`finish_step` renormalizes
the quaternion (spec section 3), keeps motor states >= 0 and checks the state: a non-finite
state ends the run as DIVERGED, an Euler state with :math:`\\cos\\theta <`
:data:`~quadsim.model.dynamics.EULER_COS_PITCH_MIN` as SINGULAR.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim.integrate.rk import RK4_STAGES, rk_stepper
from quadsim.integrate.status import RunStatus
from quadsim.model.dynamics import EULER_COS_PITCH_MIN, body_wrench, effects_rhs, plant_rhs_wrench
from quadsim.model.inputs import rotor_speed_sq
from quadsim.model.rotation import normalize_quat
from quadsim.model.state import I_PITCH, I_Q, QUAT_CODE, n_body

_COMPLETED = int(RunStatus.COMPLETED)
_DIVERGED = int(RunStatus.DIVERGED)
_SINGULAR = int(RunStatus.SINGULAR)


@njit(cache=True, error_model="numpy")  # x/0 -> inf -> DIVERGED, no raise
def plant_rhs(t: float, x: np.ndarray, plant, k_F: np.ndarray, command, omega_sq: np.ndarray,
              wrench: np.ndarray, xdot: np.ndarray) -> None:
    """Open-loop plant: command table at ``t`` -> mixer -> equations of motion, into ``xdot``.

    ``plant`` a :class:`~quadsim.model.plant.Plant`, ``command`` a :class:`~quadsim.model.plant.Command`
    (``k_F`` turns thrust rows into speeds); ``omega_sq`` (N,) and ``wrench`` (4,) are scratch.
    """
    rotor_speed_sq(t, command.times, command.values, command.kind, k_F, omega_sq)
    body_wrench(omega_sq, plant.mixer, wrench)
    plant_rhs_wrench(plant, x, wrench, xdot)


@njit(cache=True, inline="always", error_model="numpy")
def state_check(model: int, x: np.ndarray) -> int:
    """Status of a state after a step: COMPLETED (fine), DIVERGED or SINGULAR."""
    for v in x:
        if not math.isfinite(v):
            return _DIVERGED
    if model != QUAT_CODE and math.cos(x[I_PITCH]) < EULER_COS_PITCH_MIN:  # near or past pitch +-90 deg
        return _SINGULAR
    return _COMPLETED


@njit(cache=True, inline="always", error_model="numpy")
def finish_step(model: int, x: np.ndarray) -> int:
    """After a step: renormalize the quaternion (spec section 3), keep motor states >= 0, check.

    Returns the :class:`~quadsim.integrate.status.RunStatus` code of ``x``.
    """
    if model == QUAT_CODE:
        normalize_quat(x[I_Q:I_Q + 4])
    for j in range(n_body(model), x.shape[0]):  # motor speeds (docs/physics.md 1), if any
        x[j] = max(x[j], 0.0)
    return state_check(model, x)


@njit(inline="always", error_model="numpy")
def wrench_rhs(ctx, stage: int, t: float, x: np.ndarray, out: np.ndarray) -> None:
    """Right-hand side for :func:`~quadsim.integrate.rk.rk_step`: ``ctx = (plant, W)``, wrench row ``W[stage]``."""
    plant, W = ctx
    plant_rhs_wrench(plant, x, W[stage], out)


@njit
def effects_deriv(ctx, stage: int, t: float, x: np.ndarray, out: np.ndarray) -> None:
    """Right-hand side for :func:`~quadsim.integrate.rk.rk_step`: ``ctx = (plant, command, work)`` of
    :func:`~quadsim.model.dynamics.effects_rhs`, the command sampled at the stage time ``t``."""
    plant, command, work = ctx
    effects_rhs(t, x, command, plant, work, out)


#: The step of the papers' plant under given wrench rows, and of the plant with effects.
rk_step_wrench = rk_stepper(wrench_rhs)
rk_step_effects = rk_stepper(effects_deriv)


@njit(cache=True, error_model="numpy")
def copy_row(A: np.ndarray, i: int, j: int) -> None:
    """``A[j] = A[i]`` (an explicit loop: a slice assignment compiles its shape-error message, seconds)."""
    for k in range(A.shape[1]):
        A[j, k] = A[i, k]


@njit(cache=True, error_model="numpy")
def sample_wrench(t: float, plant, k_F: np.ndarray, command, omega_sq: np.ndarray, wrench: np.ndarray) -> None:
    """Body wrench (4,) of the command table at ``t`` (spec section 4)."""
    rotor_speed_sq(t, command.times, command.values, command.kind, k_F, omega_sq)
    body_wrench(omega_sq, plant.mixer, wrench)


@njit(inline="always", error_model="numpy")
def sampled_step(ctx, stages: int, t: float, h: float, x: np.ndarray, x_out: np.ndarray) -> int:
    """One step of the papers' plant, the command sampled at the stage times t, t + h/2, t + h.

    ``ctx = (plant, k_F, command, omega_sq, W, K, xs)``. Returns the RunStatus code of ``x_out``.
    """
    plant, k_F, command, omega_sq, W, K, xs = ctx
    sample_wrench(t, plant, k_F, command, omega_sq, W[0])
    if stages == RK4_STAGES:
        sample_wrench(t + 0.5 * h, plant, k_F, command, omega_sq, W[1])
        copy_row(W, 1, 2)
        sample_wrench(t + h, plant, k_F, command, omega_sq, W[3])
    rk_step_wrench(stages, (plant, W), t, h, x, K, xs, x_out)
    return finish_step(plant.model, x_out)


@njit
def effects_step(ctx, stages: int, t: float, h: float, x: np.ndarray, x_out: np.ndarray) -> int:
    """One step of :func:`~quadsim.model.dynamics.effects_rhs`; ``ctx = (plant, command, work, K, xs)``."""
    plant, command, work, K, xs = ctx
    rk_step_effects(stages, (plant, command, work), t, h, x, K, xs, x_out)
    return finish_step(plant.plant.model, x_out)


def fixed_step_loop(step, inline: str = "never"):
    """The compiled loop that advances ``X[i_start]`` along ``t_grid`` to row ``i_stop`` with ``step``.

    ``step(ctx, stages, t, h, x, x_out) -> status`` is a compiled function; the loop
    ``advance(ctx, stages, t_grid, X, i_start, i_stop) -> (status, last valid row)`` compiles into
    each cached kernel that calls it (see :func:`~quadsim.integrate.rk.rk_stepper`). ``inline``
    ``"always"`` inlines it there (typed and optimised once, with the kernel: a first run compiles
    less), ``"never"`` keeps it a function of its own.
    """

    @njit(inline=inline, error_model="numpy")
    def advance(ctx, stages: int, t_grid: np.ndarray, X: np.ndarray, i_start: int, i_stop: int) -> tuple[int, int]:
        for i in range(i_start, i_stop):
            t = t_grid[i]
            status = step(ctx, stages, t, t_grid[i + 1] - t, X[i], X[i + 1])
            if status != _COMPLETED:
                return status, i
        return _COMPLETED, i_stop

    return advance


#: The sampled loop is inlined into its kernel (about 0.5 s less to compile, the same speed); the loop of
#: the plant with effects is not (inlined, it ran 14 % slower).
advance_sampled = fixed_step_loop(sampled_step, "always")
advance_effects = fixed_step_loop(effects_step)


def integrate_fixed(stages: int, plant, k_F: np.ndarray, command, t_grid: np.ndarray, X: np.ndarray,
                    i_start: int, i_stop: int) -> tuple[int, int]:
    """Advance ``X[i_start]`` along ``t_grid`` up to row ``i_stop``, writing rows into ``X``.

    A one-row (constant) command runs :func:`integrate_wrench` under its body wrench, any other
    :func:`integrate_sampled`; each run compiles only the one it uses.

    Parameters
    ----------
    stages : int
        :func:`~quadsim.integrate.rk.kernel_stages` of the tableau.
    plant : quadsim.model.plant.Plant
        The papers' plant.
    k_F : ndarray, shape (N,)
        Thrust coefficients (thrust commands -> speeds).
    command : quadsim.model.plant.Command
        The rotor command table.
    t_grid : ndarray, shape (n + 1,)
        Output and step times [s].
    X : ndarray, shape (n + 1, nx)
        States; row ``i_start`` is the starting state, rows up to ``i_stop`` are written.

    Returns
    -------
    (status, i_last) : tuple of int
        :class:`~quadsim.integrate.status.RunStatus` code and the last valid row.
    """
    if command.times.shape[0] == 1:
        wrench = np.empty(4)
        sample_wrench(0.0, plant, k_F, command, np.empty(command.values.shape[1]), wrench)
        return integrate_wrench(stages, plant, wrench, t_grid, X, i_start, i_stop)
    return integrate_sampled(stages, plant, k_F, command, t_grid, X, i_start, i_stop)


@njit(cache=True, error_model="numpy")  # x/0 -> inf -> DIVERGED, no raise
def integrate_sampled(stages: int, plant, k_F: np.ndarray, command, t_grid: np.ndarray, X: np.ndarray,
                      i_start: int, i_stop: int) -> tuple[int, int]:
    """:func:`integrate_fixed` with the command table sampled at every stage time."""
    nx = X.shape[1]
    ctx = (plant, k_F, command, np.empty(command.values.shape[1]), np.empty((4, 4)), np.empty((4, nx)), np.empty(nx))
    return advance_sampled(ctx, stages, t_grid, X, i_start, i_stop)


@njit(cache=True, error_model="numpy")  # x/0 -> inf -> DIVERGED, no raise
def integrate_wrench(stages: int, plant, wrench: np.ndarray, t_grid: np.ndarray, X: np.ndarray, i_start: int,
                     i_stop: int) -> tuple[int, int]:
    """:func:`integrate_fixed` under a constant body wrench (4,) [N, N m]."""
    nx = X.shape[1]
    W = np.empty((4, 4))  # the wrench at each stage
    for s in range(4):
        for k in range(4):
            W[s, k] = wrench[k]
    K = np.empty((4, nx))
    xs = np.empty(nx)
    for i in range(i_start, i_stop):  # the loop of fixed_step_loop, written out: a context tuple rebuilt
        t = t_grid[i]                 # per step costs this, the fastest loop, a tenth of its speed
        rk_step_wrench(stages, (plant, W), t, t_grid[i + 1] - t, X[i], K, xs, X[i + 1])
        status = finish_step(plant.model, X[i + 1])
        if status != _COMPLETED:
            return status, i
    return _COMPLETED, i_stop


@njit(cache=True)
def integrate_effects(stages: int, plant, command, work, t_grid: np.ndarray, X: np.ndarray, i_start: int,
                      i_stop: int) -> tuple[int, int]:
    """:func:`integrate_fixed` for the plant with effects: advance ``X[i_start]`` to row ``i_stop``.

    ``plant`` a :class:`~quadsim.model.plant.EffectsPlant`, ``work`` its
    :class:`~quadsim.model.dynamics.EffectsWork`; ``X`` has shape (n + 1, nx [+ N]).
    Returns (status, last valid row).
    """
    nx = X.shape[1]
    ctx = (plant, command, work, np.empty((4, nx)), np.empty(nx))
    return advance_effects(ctx, stages, t_grid, X, i_start, i_stop)
