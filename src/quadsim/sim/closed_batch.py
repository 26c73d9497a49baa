"""Batched closed-loop flight: N vehicles, each its own plant, controller gains, reference and
initial state, parallel over cores (``numba.prange``).

The papers' plant without a motion-capture feed flies vectorised across vehicles
(:func:`quadsim.sim.closed_soa.fly_closed_soa`: structure of arrays, figures on the fly, nothing
logged). Otherwise every vehicle runs the compiled code of its single closed-loop run: :func:`fly_closed_batch`
calls :func:`quadsim.sim.closedloop.fly_closed_kernel` (the papers' plant),
:func:`fly_closed_effects_batch` :func:`quadsim.sim.closedloop.fly_closed_effects_rows` (the
optional effects: motors, drag, wind, turbulence, ground, mass change, faults), both with the
vehicle's own motion-capture feed, so a batch of N gives the same numbers as N single runs, to
the bit (tested). Tables whose size differs between vehicles (wind events, turbulence samples,
drops, faults, mocap samples) are stacked zero-padded and each vehicle is handed only its own
rows (:func:`quadsim.model.effects.effects_row`, :func:`mocap_row`). The
batch keeps the final state and the tracking figures of each vehicle (RMS and max position error,
max tilt) computed from its log, which lives only while that vehicle flies: memory per vehicle
is its inputs and outputs, not its trajectory.

:func:`fly_closed_logged` (the sweeps' closed-loop batch) keeps every vehicle's whole log instead,
in its rows of a stacked buffer (:func:`stacked_logs`, :func:`log_bytes` per vehicle), and makes
each vehicle's :class:`~quadsim.sim.result.SimResult` with the single run's own code
(:func:`quadsim.sim.fly.closed_result`), so every metric, event and status is the single run's.

A vehicle that completes its run but leaves the envelope of a single run (:func:`quadsim.sim.fly.envelope_reason`:
position error above ``ENVELOPE_ERROR_MIN + ENVELOPE_EXTENT_FACTOR`` x the reference's extent) ends
``DIVERGED`` here too, so a batch row has the status its single run has.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from quadsim.control.allocation import AllocationInputs
from quadsim.control.base import controller_arrays, controller_row
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.status import RunStatus
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.effects import EffectsArrays, stack_effects
from quadsim.model.plant import Rotors, effects_plant_row, plant_arrays, plant_row, rotor_inputs, stack_rotors
from quadsim.model.state import I_P, n_body
from quadsim.sim.closedloop import (ClosedLoopLog, LoopCarry, MocapFeed, Timing, fly_closed_effects_rows,
                                    fly_closed_kernel)
from quadsim.sim.closed_soa import col3, cos_tilt, figures_end, figures_row, figures_start, fly_closed_soa, no_logs
from quadsim.sim.columns import tracking_table, trajectory_table
from quadsim.sim.metrics import REF_COLUMNS
from quadsim.sim.fly import closed_result
from quadsim.sim.result import SimResult, column_names
from quadsim.sim.setup import Setup
from quadsim.traj.reference import reference_arrays, reference_row

_COMPLETED, _DIVERGED = int(RunStatus.COMPLETED), int(RunStatus.DIVERGED)

#: Largest stacked logs of one :func:`fly_closed_logged` call [bytes]: :func:`logged_group_size`.
LOG_BYTES_MAX = 256 * 2**20
#: Per-vehicle figures of :func:`fly_closed_batch`, in column order of ``FIG``.
BATCH_METRICS = ("rms_position_error", "max_position_error", "max_tilt_deg")


class BatchOutputs(NamedTuple):
    """What :func:`fly_closed_batch` keeps per vehicle (row i: vehicle i)."""

    XF: np.ndarray  # (N, nx) final states
    OMF: np.ndarray  # (N, n_rot) last rotor speeds [rad/s]
    status: np.ndarray  # (N,) RunStatus codes
    last: np.ndarray  # (N,) last valid rows
    FIG: np.ndarray  # (N, 4) BATCH_METRICS (RMS and max position error [m], max tilt [deg]), then the
    #                  single run's envelope bound on the position error [m]


class MocapBatch(NamedTuple):
    """The motion-capture feeds of N vehicles (:class:`~quadsim.sim.closedloop.MocapFeed` stacked)."""

    noise: np.ndarray  # (N, M_max, 6) samples, zero-padded after each vehicle's own rows
    rows: np.ndarray  # (N,) int64: samples of vehicle i (0: it sees the true state)
    every: np.ndarray  # (N,) int64: physics steps per sample


@njit(cache=True)
def mocap_row(mocap, i: int) -> MocapFeed:
    """Vehicle ``i``'s :class:`~quadsim.sim.closedloop.MocapFeed`: its own samples only."""
    return MocapFeed(mocap.noise[i, : mocap.rows[i]], mocap.every[i])


@njit(cache=True)
def allocation_row(allocs, i: int) -> AllocationInputs:
    """Vehicle ``i`` of stacked :class:`~quadsim.control.allocation.AllocationInputs`."""
    return AllocationInputs(allocs.scheme, allocs.P[i], allocs.w2_min[i], allocs.w2_max[i])


@njit(cache=True)
def vehicle_log(X0: np.ndarray, i: int, n: int, n_rot: int, motor_states: bool, logs, every: int) -> ClosedLoopLog:
    """Vehicle ``i``'s :class:`~quadsim.sim.closedloop.ClosedLoopLog` of ``n + 1`` rows starting at ``X0[i]``
    (as :func:`~quadsim.sim.closedloop.closed_loop_log`): its rows of the stacked ``logs`` (leading
    axis: the vehicles) when they keep every row (``every`` 1), else (empty ``logs``,
    :func:`~quadsim.sim.closed_soa.no_logs`, or a decimated log that :func:`keep_vehicle` fills) a
    fresh one that lives while vehicle ``i`` flies."""
    nx = X0.shape[1]
    if logs.X.shape[0] > 0 and every == 1:
        log = ClosedLoopLog(logs.X[i], logs.REF[i], logs.OMEGA[i], logs.SAT[i], logs.WCMD[i])
    else:
        log = ClosedLoopLog(np.empty((n + 1, nx)), np.empty((n + 1, 4)), np.empty((n + 1, n_rot)), np.empty(n + 1),
                            np.empty((n + 1 if motor_states else 0, n_rot)))
    for k in range(nx):
        log.X[0, k] = X0[i, k]
    return log


@njit(cache=True)
def keep_vehicle(model: int, log, code: int, l: int, i: int, out, logs, every: int) -> None:
    """Row ``i`` of ``out`` (:class:`BatchOutputs`) from a flown vehicle's log, valid up to row ``l``:
    final state and rotor speeds, status, and the tracking figures :data:`BATCH_METRICS` with the
    envelope bound of :func:`quadsim.sim.fly.envelope_reason`; with a decimated stacked log
    (``every`` > 1), its rows 0, ``every``, ... up to ``l`` copied into vehicle ``i``'s rows of ``logs``."""
    XF, OMF, status, last, FIG = out
    X, REF, OMEGA = log.X, log.REF, log.OMEGA
    status[i] = code
    last[i] = l
    for k in range(X.shape[1]):
        XF[i, k] = X[l, k]
    for k in range(OMEGA.shape[1]):
        OMF[i, k] = OMEGA[l, k]
    F = figures_start(1)  # the figures of the vectorised batch, from the log's rows
    XT, RT = X.T, REF.T  # (nx, rows), (4, rows): the layout of cos_tilt and col3
    for r in range(l + 1):
        figures_row(F, 0, col3(XT, I_P, r), col3(RT, 0, r), col3(XT, I_P, 0), cos_tilt(model, XT, r))
    figures_end(F, 0, l + 1, FIG, i)
    if logs.X.shape[0] > 0 and every > 1:
        for rr in range(l // every + 1):
            src = rr * every
            for k in range(X.shape[1]):
                logs.X[i, rr, k] = X[src, k]
            for k in range(4):
                logs.REF[i, rr, k] = REF[src, k]
            for k in range(OMEGA.shape[1]):
                logs.OMEGA[i, rr, k] = OMEGA[src, k]
            logs.SAT[i, rr] = log.SAT[src]
            for k in range(log.WCMD.shape[1] if log.WCMD.shape[0] > 0 else 0):
                logs.WCMD[i, rr, k] = log.WCMD[src, k]


@njit(cache=True, parallel=True)
def fly_closed_batch(plants, X0, timing, ctrls, refs, allocs, mocap, out, logs, every) -> None:
    """Fly N vehicles closed loop (the papers' plant) with :func:`~quadsim.sim.closedloop.fly_closed_kernel`.

    ``plants`` (:class:`~quadsim.model.plant.Plant` with ``P`` (N, PV_SIZE) and ``mixer``
    (N, 4, n_rot)), ``ctrls``, ``refs``, ``allocs`` are the single-vehicle inputs with every array
    stacked over the vehicles (row i: vehicle i), ``mocap`` a :class:`MocapBatch`; ``X0`` (N, nx)
    initial states; ``timing`` shared. Fills ``out`` (:class:`BatchOutputs`) over each vehicle's
    valid rows, and the stacked ``logs`` (rows 0, ``every``, ...) unless they are empty (:func:`vehicle_log`,
    :func:`keep_vehicle`).
    """
    n_veh = X0.shape[0]
    n = timing.t_grid.shape[0] - 1
    n_rot = allocs.P.shape[1]
    for i in prange(n_veh):
        log = vehicle_log(X0, i, n, n_rot, False, logs, every)
        code, l = fly_closed_kernel(plant_row(plants, i), timing, controller_row(ctrls, i), reference_row(refs, i),
                                    allocation_row(allocs, i), mocap_row(mocap, i), log)
        keep_vehicle(plants.model, log, code, l, i, out, logs, every)


@njit(cache=True, parallel=True)
def fly_closed_effects_batch(plants, rotors, fx, fx_rows, X0, timing, ctrls, refs, allocs, mocap, out,
                             logs, every) -> None:
    """Fly N vehicles closed loop with the optional effects, each through
    :func:`~quadsim.sim.closedloop.fly_closed_effects_rows` over its whole grid (a single run's kernel).

    The stacked :class:`~quadsim.model.plant.EffectsPlant` comes as its parts: ``plants`` as in
    :func:`fly_closed_batch`, ``rotors`` from :func:`~quadsim.model.plant.stack_rotors`, ``fx`` and
    its row counts ``fx_rows`` from :func:`~quadsim.model.effects.stack_effects`; ``X0`` (N, nx) with
    the motor speeds after the rigid-body states when the motors are states (every vehicle or none);
    the other arguments as in :func:`fly_closed_batch`.
    """
    n_veh = X0.shape[0]
    n = timing.t_grid.shape[0] - 1
    n_rot = allocs.P.shape[1]
    model = plants.model
    motor_states = X0.shape[1] > n_body(model)
    for i in prange(n_veh):
        log = vehicle_log(X0, i, n, n_rot, motor_states, logs, every)
        rows = LoopCarry(0, n, np.zeros(n_rot), np.zeros(1, dtype=np.int64))
        plant = effects_plant_row(plants, rotors, fx, fx_rows, i)
        code, l = fly_closed_effects_rows(plant, timing, controller_row(ctrls, i), reference_row(refs, i),
                                          allocation_row(allocs, i), mocap_row(mocap, i), log, rows)
        keep_vehicle(model, log, code, l, i, out, logs, every)


@dataclass(frozen=True, kw_only=True)
class ClosedBatchResult:
    """Final states and tracking figures of N closed-loop vehicles (columns as a trajectory).

    ``status`` holds each single run's RunStatus code (a crash on the ground is an event, not a
    status); the event log and the sensor tables of a single run are not kept. With a log interval
    (``log_every`` > 0), ``log`` (n_log, N, len(log_columns)) holds every vehicle's trajectory rows at
    the times ``log_t`` (every ``log_every``-th grid time): the rows of its single run's
    ``trajectory.csv`` at those times, reference columns included; rows after a vehicle stopped
    (diverged, singular) are NaN.
    """

    columns: tuple[str, ...]
    final: np.ndarray = field(repr=False)
    status: np.ndarray = field(repr=False)
    stop_time: np.ndarray = field(repr=False)
    metrics: dict[str, np.ndarray] = field(repr=False)
    log_columns: tuple[str, ...] = ()
    log_t: np.ndarray | None = field(default=None, repr=False)
    log: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.final.shape[0]


def pack_setups(setups: Sequence[Setup]) -> dict[str, np.ndarray]:
    """Stack N closed-loop :class:`~quadsim.sim.setup.Setup` (same kinds, grid, rotor count and state
    size; effects on in all or none) into batch arrays: every value but ``kinds`` is stacked over the
    vehicles (row i: vehicle i); tables whose size differs from vehicle to vehicle (mocap samples,
    :data:`~quadsim.model.effects.EFFECT_TABLES`) are zero-padded, with each vehicle's row counts."""
    s0, c0 = setups[0], setups[0].control
    cs = [s.control for s in setups]
    mocap_rows = np.array([c.mocap.shape[0] for c in cs], dtype=np.int64)
    mocap = np.zeros((len(cs), int(mocap_rows.max(initial=0)), 6))
    for i, c in enumerate(cs):
        mocap[i, : mocap_rows[i]] = c.mocap
    arrays = {
        "X0": np.stack([s.x0 for s in setups]),
        "PV": np.stack([s.plant.pvec for s in setups]),
        "MIX": np.stack([np.ascontiguousarray(s.plant.rotors.mixer) for s in setups]),
        "GAINS": np.stack([c.controller.vector for c in cs]),
        "REFP": np.stack([c.reference.params for c in cs]),
        "PALLOC": np.stack([np.ascontiguousarray(c.P_alloc) for c in cs]),
        "W2MIN": np.stack([c.omega_min ** 2 for c in cs]),
        "W2MAX": np.stack([c.omega_max ** 2 for c in cs]),
        "CS0": np.stack([c.controller.init() for c in cs]),
        "MOCAP": mocap, "MOCAP_ROWS": mocap_rows,
        "MOCAP_EVERY": np.array([c.mocap_every for c in cs], dtype=np.int64),
        "kinds": (int(s0.model), int(c0.controller.kind), int(c0.reference.kind), c0.alloc_scheme, c0.n_sub,
                  bool(s0.effects.on)),
    }
    if s0.effects.on:
        rotors = stack_rotors([rotor_inputs(s.plant) for s in setups])
        fx, fx_rows = stack_effects([s.effects.arrays() for s in setups])
        arrays.update({f"rotors.{k}": v for k, v in zip(Rotors._fields, rotors)})
        arrays.update({f"fx.{k}": v for k, v in zip(EffectsArrays._fields, fx)})
        arrays["FX_ROWS"] = fx_rows
    return arrays


def run_packed(arrays: dict[str, np.ndarray], t_grid: np.ndarray, integrator: str = "rk4",
               vectorised: bool = True, logs: ClosedLoopLog | None = None, log_every: int = 1) -> BatchOutputs:
    """Fly packed arrays; returns :class:`BatchOutputs` with the kernels' statuses (the envelope of a
    single run is not applied here: :func:`envelope_status`).

    The papers' plant without mocap feeds flies :func:`~quadsim.sim.closed_soa.fly_closed_soa`
    (``vectorised``; False: one vehicle per thread, the bench's baseline, the same numbers); the
    effects plant :func:`fly_closed_effects_batch`, a mocap feed :func:`fly_closed_batch`. ``logs``
    (:func:`stacked_logs` of the same ``log_every``) are filled with every vehicle's rows 0,
    ``log_every``, 2 ``log_every``, ..., as its single run logs them; None: nothing is logged.
    """
    model, ctrl_kind, ref_kind, alloc, n_sub, effects_on = arrays["kinds"]
    n, nx = arrays["X0"].shape
    n_rot = arrays["PALLOC"].shape[1]
    out = BatchOutputs(np.empty((n, nx)), np.empty((n, n_rot)), np.empty(n, dtype=np.int64),
                       np.empty(n, dtype=np.int64), np.empty((n, len(BATCH_METRICS) + 1)))
    stages = kernel_stages(FIXED_STEP[integrator])
    logs = no_logs(n_rot) if logs is None else logs
    ctrls = controller_arrays(ctrl_kind, arrays["GAINS"], arrays["CS0"])
    refs = reference_arrays(ref_kind, arrays["REFP"])
    allocs = AllocationInputs(alloc, arrays["PALLOC"], arrays["W2MIN"], arrays["W2MAX"])
    if vectorised and not effects_on and not arrays["MOCAP_ROWS"].any():
        X = np.ascontiguousarray(arrays["X0"].T)
        shared_ref = bool(np.all(arrays["REFP"] == arrays["REFP"][0]))
        fly_closed_soa((stages, model, n_sub, shared_ref, int(log_every)),
                       (np.ascontiguousarray(arrays["PV"].T), np.ascontiguousarray(arrays["MIX"])), X, t_grid,
                       controller_arrays(ctrl_kind, arrays["GAINS"], arrays["CS0"].copy()), refs, allocs,
                       (np.empty((4, n)), out.OMF, out.status, out.last, out.FIG), logs)
        out.XF[:] = X.T
    else:
        plants = plant_arrays(model, arrays["PV"], arrays["MIX"])
        args = (arrays["X0"], Timing(stages, t_grid, n_sub), ctrls, refs, allocs,
                MocapBatch(arrays["MOCAP"], arrays["MOCAP_ROWS"], arrays["MOCAP_EVERY"]), out, logs, int(log_every))
        if effects_on:
            rotors = Rotors(*(arrays[f"rotors.{k}"] for k in Rotors._fields))
            fx = EffectsArrays(*(arrays[f"fx.{k}"] for k in EffectsArrays._fields))
            fly_closed_effects_batch(plants, rotors, fx, arrays["FX_ROWS"], *args)
        else:
            fly_closed_batch(plants, *args)
    return out


def envelope_status(out: BatchOutputs) -> np.ndarray:
    """The statuses of ``out`` with a completed vehicle whose largest position error is beyond its
    envelope bound set to DIVERGED (as :func:`quadsim.sim.fly.fly` does for a single run)."""
    status = out.status.copy()
    status[(status == _COMPLETED) & (out.FIG[:, 1] > out.FIG[:, 3])] = _DIVERGED
    return status


def run_packed_per_vehicle(arrays: dict[str, np.ndarray], t_grid: np.ndarray, integrator: str = "rk4") -> BatchOutputs:
    """:func:`run_packed` with one vehicle per thread: the baseline of the vectorised kernel in ``quadsim bench``."""
    return run_packed(arrays, t_grid, integrator, vectorised=False)


def batch_groups(setups: Sequence[Setup]) -> list[np.ndarray]:
    """Indices of the setups that fly in one kernel call: the papers' plant, and the effects plant
    with and without motor states (a different state size), in order of first appearance."""
    keys = [(bool(s.effects.on), bool(s.effects.motor_states)) for s in setups]
    return [np.array([i for i, k in enumerate(keys) if k == key]) for key in dict.fromkeys(keys)]


def fly_closed_setups(setups: Sequence[Setup], log_every: int = 0) -> ClosedBatchResult:
    """Fly N closed-loop setups as one batch (same grid, kinds and rotor count:
    :func:`quadsim.run.simulate_closed_batch` checks this and names the offending scenario).

    Vehicles with and without the optional effects, or with and without motor states, fly in
    separate kernel calls (:func:`batch_groups`), each vehicle through its single run's kernel;
    the rows of the result are in the order of ``setups``. ``log_every`` > 0 keeps every
    ``log_every``-th row of each vehicle (:class:`ClosedBatchResult`).
    """
    s0 = setups[0]
    n, n_rot = len(setups), s0.control.P_alloc.shape[0]
    columns = column_names(n_rot)
    final = np.empty((n, len(columns)))
    status = np.empty(n, dtype=np.int64)
    stop_time = np.empty(n)
    FIG = np.empty((n, len(BATCH_METRICS) + 1))
    log_t = s0.t_grid[::log_every] if log_every > 0 else None
    log = np.full((len(log_t), n, len(columns) + len(REF_COLUMNS)), np.nan) if log_every > 0 else None
    for idx in batch_groups(setups):
        group = [setups[i] for i in idx]
        logs = stacked_logs(group, log_every) if log_every > 0 else None
        out = run_packed(pack_setups(group), s0.t_grid, s0.integrator, logs=logs, log_every=max(1, log_every))
        XF, OMF, _, last, FIG[idx] = out
        status[idx] = envelope_status(out)
        stop_time[idx] = s0.t_grid[last]
        final[idx] = trajectory_table(stop_time[idx], XF, s0.model, OMF, s0.frame)
        if log is not None:
            for r, t in enumerate(log_t):
                rows = tracking_table(np.full(len(idx), t), logs.X[:, r], s0.model, logs.OMEGA[:, r], s0.frame,
                                      logs.REF[:, r])
                rows[r * log_every > last] = np.nan  # after the vehicle's last valid row
                log[r, idx] = rows
    return ClosedBatchResult(columns=columns, final=final, status=status, stop_time=stop_time,
                             metrics={k: FIG[:, j] for j, k in enumerate(BATCH_METRICS)},
                             log_columns=columns + REF_COLUMNS if log_every > 0 else (), log_t=log_t, log=log)


def closed_batch_key(setup: Setup) -> tuple:
    """What closed-loop setups flown in one batch must share: attitude form, controller type and rate,
    reference type and packed size, allocation scheme, rotor count, grid (``duration``, ``dt``: the
    grid is built from them), integrator and frame. Equal keys: one batch call."""
    c = setup.control
    return (int(setup.model), int(c.controller.kind), c.n_sub, int(c.reference.kind), c.reference.params.shape,
            c.alloc_scheme, c.P_alloc.shape, setup.duration, setup.dt, setup.t_grid.shape[0], setup.integrator,
            setup.frame)


def logged_key(setup: Setup) -> tuple:
    """:func:`closed_batch_key` plus what picks the kernel (effects on, motor states, a mocap feed):
    setups with equal keys fly in one kernel call of :func:`fly_closed_logged`."""
    return closed_batch_key(setup) + (bool(setup.effects.on), bool(setup.effects.motor_states),
                                      setup.control.mocap.shape[0] > 0)


def log_bytes(setup: Setup) -> int:
    """Bytes of one vehicle's log (:class:`~quadsim.sim.closedloop.ClosedLoopLog`) in :func:`stacked_logs`."""
    n_rot = setup.control.P_alloc.shape[0]
    cols = setup.x0.shape[0] + 4 + n_rot + 1 + (n_rot if setup.effects.motor_states else 0)
    return 8 * setup.t_grid.shape[0] * cols


def logged_group_size(setup: Setup) -> int:
    """Vehicles like ``setup`` whose logs fit in :data:`LOG_BYTES_MAX` (at least 1)."""
    return max(1, LOG_BYTES_MAX // log_bytes(setup))


def stacked_logs(setups: Sequence[Setup], every: int = 1) -> ClosedLoopLog:
    """Empty logs of N vehicles, one row block each (leading axis: the vehicles), as
    :func:`~quadsim.sim.closedloop.closed_loop_log` makes one: ``X`` (N, m, nx), ``REF`` (N, m, 4),
    ``OMEGA`` (N, m, n_rot), ``SAT`` (N, m), ``WCMD`` (N, m or 0, n_rot), with ``m = n // every + 1``
    rows (the grid's rows 0, ``every``, 2 ``every``, ...; ``every`` 1: all ``n + 1``)."""
    s0 = setups[0]
    n, rows, n_rot = len(setups), (s0.t_grid.shape[0] - 1) // every + 1, s0.control.P_alloc.shape[0]
    return ClosedLoopLog(np.empty((n, rows, s0.x0.shape[0])), np.empty((n, rows, 4)), np.empty((n, rows, n_rot)),
                         np.empty((n, rows)), np.empty((n, rows if s0.effects.motor_states else 0, n_rot)))


def fly_closed_logged(setups: Sequence[Setup]) -> Iterator[SimResult]:
    """Fly N closed-loop setups with equal :func:`logged_key` in one kernel call, keeping every
    vehicle's log, and yield each vehicle's :class:`~quadsim.sim.result.SimResult` in order.

    Each vehicle flies its single run's arithmetic (the vectorised or the per-vehicle kernel of
    :func:`run_packed`, both equal to the single run to the bit) into its rows of
    :func:`stacked_logs`; its result is then made by the single run's own code
    (:func:`quadsim.sim.fly.closed_result`: reason, envelope, events, sensors, metrics), so it equals
    ``quadsim.simulate`` of the same scenario but for ``wall_time_s`` (the batch's time, shared out
    equally). The logs take :func:`log_bytes` per vehicle: callers bound N with
    :func:`logged_group_size`.
    """
    s0 = setups[0]
    start = time.perf_counter()
    logs = stacked_logs(setups)
    out = run_packed(pack_setups(setups), s0.t_grid, s0.integrator, logs=logs)
    wall = (time.perf_counter() - start) / len(setups)
    for i, setup in enumerate(setups):
        WCMD = logs.WCMD[i] if setup.effects.motor_states else logs.OMEGA[i]
        yield closed_result(setup, RunStatus(int(out.status[i])), int(out.last[i]), logs.X[i], logs.REF[i],
                            logs.OMEGA[i], WCMD, wall)
