"""Batched open-loop simulation: N vehicles, each with its own parameters, initial state and input.

The batch kernel (:func:`quadsim.integrate.batch.integrate_batch`) integrates every vehicle with
the same fixed step and horizon; parameters, initial states and rotor commands differ per
vehicle. A batch of N gives the same numbers as N single runs (tested).

Vehicles with the optional effects fly :func:`fly_effects_batch` instead: one vehicle per thread
(``prange``), each through the single run's effects integrator
(:func:`quadsim.integrate.fixed.integrate_effects`) with its own stacked inputs (effects tables and
command table padded, each vehicle handed only its own rows), so each equals its single run to the
bit; its trajectory lives only while it flies.

The SoA kernel also runs in float32 (``precision="float32"``, scenario key ``simulation.precision``):
the same compiled source specialised for float32 states, wrenches and parameters
(:mod:`quadsim.model.precision`), for throughput over digits; its results are returned as float64
arrays, and its accuracy against float64 is measured in ``docs/batch.md``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from quadsim.integrate.batch import integrate_batch
from quadsim.integrate.fixed import integrate_effects
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.status import RunStatus, stop_reason
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.dynamics import EULER_COS_PITCH_MIN, EffectsWork, body_wrench
from quadsim.model.effects import stack_effects
from quadsim.model.inputs import InputKind, rotor_speeds_at
from quadsim.model.params import PV_SIZE
from quadsim.model.precision import DEFAULT_PRECISION, PRECISIONS
from quadsim.model.plant import Command, effects_plant_row, plant_arrays, rotor_inputs, stack_rotors
from quadsim.model.state import AttitudeModel, state_size
from quadsim.sim.columns import trajectory_table
from quadsim.sim.result import SimResult, column_names, column_units, run_result
from quadsim.sim.setup import Setup


@dataclass(frozen=True, kw_only=True)
class BatchResult:
    """Final states (and optionally decimated trajectories) of N vehicles.

    ``final`` has one row per vehicle with the trajectory columns of
    :func:`quadsim.sim.result.column_names` at the vehicle's last good time; ``status`` holds
    :class:`~quadsim.integrate.status.RunStatus` codes; ``log`` (n_log, N, ncols) is present when
    a log interval was requested. Arrays are float64 whatever the ``precision`` (``"float64"`` or
    ``"float32"``) the kernel computed in.
    """

    columns: tuple[str, ...]
    final: np.ndarray = field(repr=False)
    status: np.ndarray = field(repr=False)
    stop_time: np.ndarray = field(repr=False)
    log_t: np.ndarray | None = field(default=None, repr=False)
    log: np.ndarray | None = field(default=None, repr=False)
    precision: str = DEFAULT_PRECISION

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.final.shape[0]

    def final_column(self, name: str) -> np.ndarray:
        """One final-state column over all vehicles, e.g. ``final_column("z")``."""
        return self.final[:, self.columns.index(name)]


def integrate_batch_arrays(model: AttitudeModel, integrator: str, X0: np.ndarray, W: np.ndarray,
                           P: np.ndarray, t_grid: np.ndarray, log_every: int = 0,
                           precision: str = DEFAULT_PRECISION):
    """Array-level batch run (NED/FRD): the kernel call with its buffers.

    The kernel computes in ``precision`` (``"float64"`` or ``"float32"``): ``X0``, ``W`` and ``P``
    are rounded to it, the step lengths come from the float64 ``t_grid`` (each rounded once).

    Parameters
    ----------
    X0 : ndarray, shape (nx, N)
        Initial states.
    W : ndarray, shape (4, N)
        Constant body wrench of each vehicle [N, N m].
    P : ndarray, shape (PV_SIZE, N)
        Packed parameters, one column per vehicle.
    t_grid : ndarray, shape (n_steps + 1,)
        Step times [s] (:func:`quadsim.assemble.plant.time_grid`).

    Returns
    -------
    (X, status, stop_step, LOG)
        Final states (nx, N), status codes, stop steps (N,), decimated log (n_log, nx, N) or None,
        the states in ``precision``.
    """
    dtype = PRECISIONS[precision]
    X = np.array(X0, dtype=dtype, order="C")  # a copy: the kernel overwrites it
    n = X.shape[1]
    n_steps = len(t_grid) - 1
    n_log = n_steps // log_every + 1 if log_every > 0 else 1
    LOG = np.empty((n_log, X.shape[0], n if log_every > 0 else 1), dtype=dtype)
    status = np.empty(n, dtype=np.int64)
    stop = np.empty(n, dtype=np.int64)
    integrate_batch(kernel_stages(FIXED_STEP[integrator]), int(model), X, np.ascontiguousarray(W, dtype=dtype),
                    np.ascontiguousarray(P, dtype=dtype), np.ascontiguousarray(t_grid, dtype=np.float64),
                    int(log_every), LOG, status, stop)
    return X, status, stop, (LOG if log_every > 0 else None)


def fly_batch(setups: Sequence[Setup], log_every: int = 0, precision: str = DEFAULT_PRECISION) -> BatchResult:
    """Fly N open-loop setups as one batch.

    The setups must share the grid, the fixed-step integrator, the attitude form, the frame and
    the rotor count (:func:`quadsim.run.simulate_batch` checks this and names the offending
    scenario). Those without optional physics need a constant rotor command and fly the SoA
    kernel (the papers' plant); those with effects (any command table) fly
    :func:`fly_effects_batch`, with and without motor states in separate calls. Rows are in the
    order of ``setups``.

    Parameters
    ----------
    setups : sequence of Setup
        The runs.
    log_every : int
        Keep every ``log_every``-th state (0: final states only).
    precision : str
        Float type of the SoA kernel, ``"float64"`` or ``"float32"`` (setups without effects only:
        raises ValueError for a float32 batch with effects).
    """
    first = setups[0]
    n, n_rot = len(setups), first.plant.rotors.n
    columns = column_names(n_rot)
    final = np.empty((n, len(columns)))
    status = np.empty(n, dtype=np.int64)
    stop_time = np.empty(n)
    t = first.t_grid
    log_t = t[::log_every] if log_every > 0 else None
    log = np.empty((len(log_t), n, len(columns))) if log_every > 0 else None
    keys = [(bool(s.effects.on), bool(s.effects.motor_states)) for s in setups]
    if precision != DEFAULT_PRECISION and any(on for on, _ in keys):
        raise ValueError(f"precision {precision!r}: the batch with optional physics computes in float64 only")
    for key in dict.fromkeys(keys):
        idx = np.array([i for i, k in enumerate(keys) if k == key])
        group = [setups[i] for i in idx]
        final[idx], status[idx], stop_time[idx], group_log = (_fly_effects(group, log_every) if key[0] else
                                                              _fly_plain(group, log_every, precision))
        if log is not None:
            log[:, idx] = group_log
    return BatchResult(columns=columns, final=final, status=status, stop_time=stop_time, log_t=log_t, log=log,
                       precision=precision)


def _fly_plain(setups: Sequence[Setup], log_every: int, precision: str):
    """The SoA kernel on setups without effects: (final, status, stop time, log (n_log, N, ncols) or None),
    float64 arrays whatever the kernel's ``precision``."""
    first = setups[0]
    model = first.model
    n = len(setups)
    nx = state_size(model)
    n_rot = first.plant.rotors.n
    X0 = np.empty((nx, n))
    P = np.empty((PV_SIZE, n))
    W = np.empty((4, n))
    omega = np.empty((n, n_rot))
    for j, s in enumerate(setups):
        params, cmd = s.plant, s.command
        with np.errstate(over="ignore", invalid="ignore"):  # an absurd command diverges in the kernel
            w_sq = cmd.values[0] ** 2 if cmd.kind == InputKind.ROTOR_SPEED else cmd.values[0] / params.rotors.k_F
            body_wrench(w_sq, params.rotors.mixer, W[:, j])  # the compiled mixer product, as a single run
        X0[:, j] = s.x0
        P[:, j] = params.pvec
        omega[j] = np.sqrt(w_sq)
    t = first.t_grid
    X, status, stop, LOG = integrate_batch_arrays(model, first.integrator, X0, W, P, t, log_every, precision)
    frame = first.frame
    stop_time = t[stop]
    final = trajectory_table(stop_time, np.ascontiguousarray(X.T, dtype=np.float64), model, omega, frame)
    log = None
    if LOG is not None:
        log_t = t[np.arange(LOG.shape[0]) * log_every]
        log = np.stack([trajectory_table(np.full(n, log_t[r]), np.ascontiguousarray(LOG[r].T, dtype=np.float64), model,
                                         omega, frame) for r in range(LOG.shape[0])])
    return final, status, stop_time, log


class CommandBatch(NamedTuple):
    """N rotor command tables (:class:`~quadsim.model.plant.Command`) stacked, zero-padded."""

    times: np.ndarray  # (N, K_max) row times [s]
    values: np.ndarray  # (N, K_max, n_rot) rotor speeds [rad/s] or thrusts [N]
    kind: np.ndarray  # (N,) int64 InputKind codes
    rows: np.ndarray  # (N,) int64 rows of vehicle i's table


@njit(cache=True)
def command_row(cmds, i: int) -> Command:
    """Vehicle ``i``'s :class:`~quadsim.model.plant.Command`: its own rows only."""
    k = cmds.rows[i]
    return Command(cmds.times[i, :k], cmds.values[i, :k], cmds.kind[i])


@njit(cache=True, parallel=True)
def fly_effects_batch(stages, plants, rotors, fx, fx_rows, cmds, X0, t_grid, log_every, XF, LOG, status, last) -> None:
    """Fly N vehicles open loop with the optional effects, each through
    :func:`~quadsim.integrate.fixed.integrate_effects` over the whole grid (its single run's kernel).

    ``plants``, ``rotors``, ``fx``, ``fx_rows`` the stacked effects plant (as
    :func:`quadsim.sim.closed_batch.fly_closed_effects_batch`), ``cmds`` a :class:`CommandBatch`,
    ``X0`` (N, nx) initial states (motor speeds after the rigid-body states when they are states).
    Fills ``XF`` (N, nx) with each vehicle's last valid state, ``status`` and ``last`` (its last
    valid row), and with ``log_every`` > 0 ``LOG`` (n_log, N, nx) with every ``log_every``-th row
    (NaN after the last valid row).
    """
    n_veh, nx = X0.shape
    n = t_grid.shape[0] - 1
    n_rot = cmds.values.shape[2]
    for i in prange(n_veh):
        X = np.empty((n + 1, nx))
        for k in range(nx):
            X[0, k] = X0[i, k]
        work = EffectsWork(np.empty(PV_SIZE), np.empty((3, n_rot)))
        code, l = integrate_effects(stages, effects_plant_row(plants, rotors, fx, fx_rows, i), command_row(cmds, i),
                                    work, t_grid, X, 0, n)
        status[i] = code
        last[i] = l
        for k in range(nx):
            XF[i, k] = X[l, k]
        if log_every > 0:
            for r in range(LOG.shape[0]):
                j = r * log_every
                for k in range(nx):
                    LOG[r, i, k] = X[j, k] if j <= l else np.nan


def _fly_effects(setups: Sequence[Setup], log_every: int):
    """:func:`fly_effects_batch` on setups with effects (one state size): as :func:`_fly_plain`."""
    first = setups[0]
    model, frame, t = first.model, first.frame, first.t_grid
    n, nb, n_rot = len(setups), state_size(first.model), first.plant.rotors.n
    X0 = np.stack([s.x0 for s in setups])
    rows = np.array([s.command.times.shape[0] for s in setups], dtype=np.int64)
    cmds = CommandBatch(np.zeros((n, rows.max())), np.zeros((n, rows.max(), n_rot)),
                        np.array([int(s.command.kind) for s in setups], dtype=np.int64), rows)
    for i, s in enumerate(setups):
        cmds.times[i, : rows[i]] = s.command.times
        cmds.values[i, : rows[i]] = s.command.values
    fx, fx_rows = stack_effects([s.effects.arrays() for s in setups])
    plants = plant_arrays(model, np.stack([s.plant.pvec for s in setups]),
                          np.stack([np.ascontiguousarray(s.plant.rotors.mixer) for s in setups]))
    n_log = (len(t) - 1) // log_every + 1 if log_every > 0 else 0
    XF, LOG = np.empty(X0.shape), np.empty((n_log, n, X0.shape[1]))
    status, last = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    rotors = stack_rotors([rotor_inputs(s.plant) for s in setups])
    fly_effects_batch(kernel_stages(FIXED_STEP[first.integrator]), plants, rotors, fx, fx_rows, cmds, X0, t,
                      int(log_every), XF, LOG, status, last)

    def table(times: np.ndarray, X: np.ndarray) -> np.ndarray:  # rotor speeds as a single run's result
        omega = (X[:, nb:] if X.shape[1] > nb else
                 np.concatenate([rotor_speeds_at(s.command, s.plant.rotors.k_F, times[i:i + 1])
                                 for i, s in enumerate(setups)]))
        return trajectory_table(times, X[:, :nb], model, np.ascontiguousarray(omega), frame)

    stop_time = t[last]
    log = np.stack([table(np.full(n, t[r * log_every]), LOG[r]) for r in range(n_log)]) if n_log else None
    return table(stop_time, XF), status, stop_time, log


def fly_one(setup: Setup, precision: str) -> SimResult:
    """One open-loop run as the batch of one vehicle in ``precision``, every row logged: the single
    run of a ``simulation.precision = "float32"`` scenario (:func:`quadsim.simulate`,
    ``quadsim fly``), so that a float32 sweep's rows (the float32 batch) are reproduced by
    ``quadsim fly BASE --set ...``. The setup must be one :func:`fly_batch` flies without optional
    physics (a constant rotor command, a fixed-step integrator; the caller checks). Rows end at the
    vehicle's last good row, with the status and reason of the sweep's row.
    """
    start = time.perf_counter()
    b = fly_batch([setup], log_every=1, precision=precision)
    wall = time.perf_counter() - start
    status = RunStatus(int(b.status[0]))
    last = int(np.searchsorted(setup.t_grid, b.stop_time[0]))
    return run_result(setup, np.ascontiguousarray(b.log[: last + 1, 0]), b.columns,
                      column_units(setup.plant.rotors.n), status,
                      stop_reason(status, float(b.stop_time[0]) + setup.dt, EULER_COS_PITCH_MIN), wall)
