"""Open-loop simulation of the plant on a time grid, with any of the integrators."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quadsim.integrate.adaptive import ADAPTIVE_METHODS, integrate_adaptive
from quadsim.integrate.fixed import integrate_effects, integrate_fixed
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.status import RunStatus, stop_reason
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.dynamics import EULER_COS_PITCH_MIN
from quadsim.model.effects import Effects
from quadsim.model.inputs import RotorCommand, rotor_speed_and_rate
from quadsim.model.params import VehicleParams
from quadsim.model.plant import command_inputs, effects_plant_inputs, plant_inputs
from quadsim.model.state import AttitudeModel

INTEGRATORS = tuple(FIXED_STEP) + ADAPTIVE_METHODS
CHUNK_STEPS = 20_000  # fixed-step loops return to Python this often, for progress reports


def simulate_open_loop(
    params: VehicleParams, x0: np.ndarray, model: AttitudeModel, command: RotorCommand,
    t_grid: np.ndarray, integrator: str = "rk4", rtol: float = 1e-10, atol: float = 1e-12,
    progress: Callable[[float], None] | None = None, effects: Effects | None = None,
) -> tuple[RunStatus, np.ndarray, str]:
    """Integrate from ``x0`` (NED/FRD) along ``t_grid`` [s] under an open-loop rotor command.

    Parameters
    ----------
    params : VehicleParams
        The vehicle.
    x0 : ndarray, shape (nx,)
        Initial state in the layout of ``model`` (:mod:`quadsim.model.state`).
    model : AttitudeModel
        Quaternion (13 states) or Euler (12 states) form.
    command : RotorCommand
        Open-loop rotor speeds or thrusts as a table of time.
    t_grid : ndarray, shape (n + 1,)
        Output times [s]; for the fixed-step integrators also the step times.
    integrator : str
        ``"rk4"``, ``"euler"`` (fixed step) or ``"RK45"``, ``"DOP853"``, ``"LSODA"`` (adaptive).
    rtol, atol : float
        Tolerances of the adaptive integrators.
    progress : callable, optional
        Called with the simulated time [s] as the run advances.
    effects : Effects, optional
        Optional physics (:mod:`quadsim.model.effects`); with ``effects.on`` the plant is
        :func:`~quadsim.model.dynamics.effects_rhs`; with motor dynamics ``x0`` and ``X`` have one
        rotor speed per rotor after the rigid-body states (:func:`motor_initial_state` gives the
        usual initial value).

    Returns
    -------
    (status, X, reason)
        ``X`` has one row per grid time reached (shape (k, nx), k <= n + 1); ``reason`` is empty
        for a completed run.
    """
    if effects is not None and effects.on:
        return _simulate_effects(params, x0, model, command, t_grid, integrator, rtol, atol, progress, effects)
    plant, k_F, cmd = plant_inputs(params, model), params.rotors.k_F, command_inputs(command)
    if integrator in ADAPTIVE_METHODS:
        return integrate_adaptive(integrator, plant, k_F, cmd, t_grid, x0, rtol, atol, progress)
    stages = kernel_stages(FIXED_STEP[integrator])
    n = len(t_grid) - 1
    X = np.empty((n + 1, len(x0)))
    X[0] = x0
    return run_in_chunks(lambda i, stop: integrate_fixed(stages, plant, k_F, cmd, t_grid, X, i, stop),
                         X, t_grid, progress)


def run_in_chunks(run_chunk: Callable[[int, int], tuple[int, int]], X: np.ndarray, t_grid: np.ndarray,
                  progress: Callable[[float], None] | None,
                  chunk_steps: int = CHUNK_STEPS) -> tuple[RunStatus, np.ndarray, str]:
    """Drive a compiled fixed-step loop ``chunk_steps`` rows at a time (progress between chunks).

    ``run_chunk(i, stop)`` advances rows ``i`` -> ``stop`` of ``X`` and returns (status code, last
    valid row). Returns (status, the valid rows of ``X``, reason).
    """
    n = len(t_grid) - 1
    i = 0
    while i < n:
        stop = min(i + chunk_steps, n)
        code, last = run_chunk(i, stop)
        status = RunStatus(code)
        if status is not RunStatus.COMPLETED:
            t_bad = float(t_grid[last + 1])
            return status, X[: last + 1], stop_reason(status, t_bad, EULER_COS_PITCH_MIN)
        i = stop
        if progress is not None:
            progress(float(t_grid[i]))
    return RunStatus.COMPLETED, X, ""


def motor_initial_state(params: VehicleParams, command: RotorCommand, effects: Effects) -> np.ndarray:
    """Motor states at t = 0: ``effects.initial_speeds`` or the command at t = 0 (clipped to the limits)."""
    if effects.initial_speeds is not None:
        return np.array(effects.initial_speeds, dtype=float)
    from quadsim.model.effects import EP_W_MAX, EP_W_MIN

    n = params.rotors.n
    w, r = np.empty(n), np.empty(n)
    rotor_speed_and_rate(0.0, command.times, command.values, int(command.kind), params.rotors.k_F, w, r)
    return np.clip(w, effects.EP[EP_W_MIN], effects.EP[EP_W_MAX])


def _simulate_effects(params, x0, model, command, t_grid, integrator, rtol, atol, progress, effects):
    from quadsim.model.dynamics import effects_rhs, effects_work

    plant = effects_plant_inputs(params, model, effects)
    cmd = command_inputs(command)
    work = effects_work(params.rotors.n)
    if integrator in ADAPTIVE_METHODS:
        from quadsim.integrate.adaptive import QUAT_STABILIZATION, solve_segments
        from quadsim.model.state import Q_WB

        quat = model is AttitudeModel.QUATERNION

        def fun(t, x):
            xdot = np.empty_like(x)
            effects_rhs(t, x, cmd, plant, work, xdot)
            if quat:
                q = x[Q_WB]
                xdot[Q_WB] -= QUAT_STABILIZATION * (q @ q - 1.0) * q
            if progress is not None:
                progress(t)
            return xdot

        return solve_segments(fun, integrator, t_grid, x0, rtol, atol, cmd.times, quat)
    stages = kernel_stages(FIXED_STEP[integrator])
    n = len(t_grid) - 1
    X = np.empty((n + 1, len(x0)))
    X[0] = x0
    return run_in_chunks(lambda i, stop: integrate_effects(stages, plant, cmd, work, t_grid, X, i, stop),
                         X, t_grid, progress)
