"""Fly a :class:`~quadsim.sim.setup.Setup` and make its :class:`~quadsim.sim.result.SimResult`.

The one place where a plant is flown, open or closed loop: :func:`fly` runs the integrator
(:mod:`quadsim.sim.openloop`) or the closed loop (:mod:`quadsim.sim.closedloop`) and
:func:`make_result` turns the states into the result table in the scenario's frame, with the
events, the sensor tables and (closed loop) the reference columns and metrics.

A closed loop that runs away ends ``diverged`` even with finite states and no ``[limits]``
(:func:`envelope_reason`): when the vehicle is farther from the reference than
:data:`ENVELOPE_ERROR_MIN` plus :data:`ENVELOPE_EXTENT_FACTOR` times the reference's extent (the
largest distance of the reference's positions from the vehicle's start), no controller is
following it any more. The trajectory is kept whole, so the runaway can be looked at.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from quadsim.integrate.status import RunStatus, stop_reason
from quadsim.model.dynamics import EULER_COS_PITCH_MIN
from quadsim.model.inputs import InputKind, rotor_speeds_at
from quadsim.model.state import P_W, state_size
from quadsim.sim.closedloop import run_setup_commands
from quadsim.sim.columns import tracking_table, trajectory_table
from quadsim.sim.compile_ahead import compile_ahead
from quadsim.sim.compiling import compile_notices
from quadsim.sim.events import run_events
from quadsim.sim.metrics import REF_COLUMNS, evaluate
from quadsim.sim.openloop import simulate_open_loop
from quadsim.sim.result import SimResult, column_names, column_units, run_result
from quadsim.sim.sensors import RowCommands, sample_sensors
from quadsim.sim.setup import Setup
from quadsim.traj import RefKind

#: Units of the reference columns of a closed-loop result.
REF_UNITS = {"x_ref": "m", "y_ref": "m", "z_ref": "m", "yaw_ref": "rad"}
#: Envelope of a closed loop: position error [m] always allowed, and per metre of reference extent.
ENVELOPE_ERROR_MIN, ENVELOPE_EXTENT_FACTOR = 10.0, 2.0


def envelope_reason(t: np.ndarray, p_W: np.ndarray, p_ref_W: np.ndarray) -> str:
    """Why the vehicle at ``p_W`` (k, 3) [m] left the envelope around ``p_ref_W`` (k, 3) [m], or "".

    The bound is ``ENVELOPE_ERROR_MIN + ENVELOPE_EXTENT_FACTOR * max_t |p_ref(t) - p(0)|`` on
    ``|p(t) - p_ref(t)|``; the first time ``t`` [s] beyond it is named.
    """
    if len(t) == 0:
        return ""
    bound = ENVELOPE_ERROR_MIN + ENVELOPE_EXTENT_FACTOR * float(np.max(np.linalg.norm(p_ref_W - p_W[0], axis=1)))
    err = np.linalg.norm(p_W - p_ref_W, axis=1)
    out = np.flatnonzero(err > bound)
    if len(out) == 0:
        return ""
    i = int(out[0])
    return (f"left the envelope at t = {t[i]:.6g} s: position error {err[i]:.4g} m to the reference "
            f"(bound {bound:.4g} m = {ENVELOPE_ERROR_MIN:g} m + {ENVELOPE_EXTENT_FACTOR:g} x the reference's extent)")


def fly(setup: Setup, progress: Callable[[float], None] | None = None, controller=None,
        compiling: Callable[[bool], None] | None = None) -> SimResult:
    """Fly ``setup`` and return its result (in the setup's frame).

    Parameters
    ----------
    setup : Setup
        From :func:`quadsim.assemble.assemble`.
    progress : callable, optional
        Called with the simulated time [s] as the run advances, open or closed loop (the compiled
        loops every :data:`~quadsim.sim.openloop.CHUNK_STEPS` steps, a Python controller's every
        :data:`~quadsim.sim.closedloop.PYTHON_CHUNK_ROWS`); a completed run's last call is the duration.
    controller : Controller, optional
        A Python controller flown instead of the setup's built-in one (closed loop only; see
        :func:`quadsim.assemble.with_user_controller` for the setup it needs).
    compiling : callable, optional
        Called with ``True`` when Numba starts compiling what the run needs (a first run on an empty
        cache) and ``False`` when it is done (:func:`quadsim.sim.compiling.compile_notices`); not
        called when every kernel comes from the cache.
    """
    # first runs: the notices, and a helper process compiling beside this one (sim.compile_ahead)
    with compile_notices(compiling), compile_ahead(setup if controller is None else None):
        return _fly(setup, progress, controller)


def _fly(setup: Setup, progress: Callable[[float], None] | None, controller) -> SimResult:
    start = time.perf_counter()
    if setup.control is None:
        status, X, reason = simulate_open_loop(setup.plant, setup.x0, setup.model, setup.command, setup.t_grid,
                                               setup.integrator, setup.rtol, setup.atol, progress, setup.effects)
        wall = time.perf_counter() - start
        t = setup.t_grid[: len(X)]
        nb = state_size(setup.model)
        if X.shape[1] > nb:  # motor dynamics: the rotor speeds are states
            omega = np.ascontiguousarray(X[:, nb:])
        else:
            omega = rotor_speeds_at(setup.command, setup.plant.rotors.k_F, t)
        cmd = RowCommands(setup.command.times, setup.command.values[None], int(setup.command.kind))
        return make_result(setup, status, reason, X, omega, wall, cmd)
    status, last, X, REF, OMEGA, SAT, WCMD = run_setup_commands(setup, setup.integrator, controller, progress)
    return closed_result(setup, status, last, X, REF, OMEGA, WCMD, time.perf_counter() - start)


def closed_result(setup: Setup, status: RunStatus, last: int, X: np.ndarray, REF: np.ndarray, OMEGA: np.ndarray,
                  WCMD: np.ndarray, wall: float) -> SimResult:
    """The result of a closed-loop run of ``setup`` from its log (NED, rows up to ``last`` valid).

    ``status`` is the kernel's :class:`~quadsim.integrate.status.RunStatus`, ``X`` (n + 1, nx) the
    states, ``REF`` (n + 1, 4) the reference, ``OMEGA`` (n + 1, N) the rotor speeds [rad/s] and
    ``WCMD`` (n + 1, N) the commanded speeds (:func:`quadsim.sim.closedloop.run_setup_commands`);
    ``wall`` the time it took [s]. Adds the reason (a stop, or the envelope of
    :func:`envelope_reason`), the events, sensors, reference columns and metrics
    (:func:`make_result`). A single run and the logged closed-loop batch
    (:func:`quadsim.sim.closed_batch.fly_closed_logged`) both end here.
    """
    k = last + 1
    t_stop = float(setup.t_grid[min(k, len(setup.t_grid) - 1)])
    reason = stop_reason(status, t_stop, EULER_COS_PITCH_MIN)
    if status is RunStatus.COMPLETED:
        reason = envelope_reason(setup.t_grid[:k], X[:k, P_W], REF[:k, :3])
        status = RunStatus.DIVERGED if reason else status
    held = RowCommands(np.zeros(1), np.ascontiguousarray(WCMD[:k, None, :]), int(InputKind.ROTOR_SPEED))
    return make_result(setup, status, reason, X[:k], OMEGA[:k], wall, held, REF[:k])


def make_result(setup: Setup, status: RunStatus, reason: str, X: np.ndarray, omega: np.ndarray, wall: float,
                commands: RowCommands, REF: np.ndarray | None = None) -> SimResult:
    """The result of a run of ``setup`` from its states ``X`` (k, nx) and rotor speeds ``omega`` (k, N), NED.

    ``commands`` are the rotor commands in force at the rows (for the IMU's specific force);
    ``REF`` (k, 4) is the closed loop's reference (x, y, z [m], yaw [rad], NED).
    """
    k = X.shape[0]
    t = setup.t_grid[:k]
    n = setup.plant.rotors.n
    columns, units = column_names(n), column_units(n)
    if REF is None:
        table = trajectory_table(t, X[:, : state_size(setup.model)], setup.model, omega, setup.frame)
    else:
        table = tracking_table(t, X, setup.model, omega, setup.frame, REF)
        columns = columns + REF_COLUMNS
        units.update(REF_UNITS)
    extra: dict[str, Any] = {}
    if setup.effects.on:
        extra["events"] = run_events(setup.events, t, X, setup.model)
    if setup.sensors is not None:
        extra["sensors"] = sample_sensors(setup, t, X, commands)
    result = run_result(setup, table, columns, units, status, reason, wall, **extra)
    c = setup.control
    if c is None:
        return result
    metrics, violations = evaluate(result, c.limits, c.omega_min, c.omega_max, c.omega_hover,
                                   steps=c.reference.kind is RefKind.STEPS)
    metrics["limits_violated"] = float(len(violations))
    return dataclasses.replace(result, metrics=metrics, violations=tuple(violations))
