"""Closed-loop flight: the compiled single-vehicle kernels and the Python loop for user controllers.

One loop (:func:`closed_loop`) flies every closed-loop run: every ``n_sub`` physics steps it
evaluates the reference, runs the controller on the measured state (optionally a motion-capture
sample of it), allocates the wrench with saturation and holds the rotor speeds until the next
update. The physics step is a function chosen at dispatch, so a run compiles only the plant it
flies: :func:`fly_closed_rows` the papers' plant (:func:`held_step`), :func:`fly_closed_effects_rows`
the plant with the optional effects (:func:`effects_held_step`). Both are
:func:`quadsim.integrate.rk.rk_step` with the rotor speeds held (zero-order hold). Logged per
physics step (:class:`ClosedLoopLog`): state, reference (x, y, z, yaw), rotor speeds, saturation.

A call advances the rows of a :class:`LoopCarry` (``[start, stop)`` of the grid) and keeps in it
what the loop holds between calls (the held squared rotor speeds and the saturation flag; the
controller's state is its own array), so :func:`run_setup_commands` flies a run in chunks of
:data:`~quadsim.sim.openloop.CHUNK_STEPS` rows, reporting progress between them, with the same
numbers to the bit as one call over the whole grid (:func:`fly_closed_kernel`, the batch's entry).

Inputs are named tuples defined beside their layouts: :class:`~quadsim.model.plant.Plant`,
:class:`~quadsim.control.base.ControllerInputs`, :class:`~quadsim.traj.reference.ReferenceInputs`,
:class:`~quadsim.control.allocation.AllocationInputs`, and here :class:`Timing`,
:class:`MocapFeed`, :class:`ClosedLoopLog`, :class:`LoopCarry`. A batch kernel builds them per
vehicle from stacked arrays and calls the same kernel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from quadsim.control.allocation import AllocationInputs, AllocScheme, allocate_scheme, allocation_inputs
from quadsim.control.base import BuiltinController, FlatRef, builtin_step, controller_inputs
from quadsim.control.layout import CS_SAT
from quadsim.integrate.fixed import copy_row, effects_step, finish_step, rk_step_wrench
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.status import RunStatus
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.dynamics import EffectsWork, body_wrench
from quadsim.model.inputs import InputKind
from quadsim.model.params import PV_SIZE
from quadsim.model.plant import Command, effects_plant_inputs, plant_inputs
from quadsim.model.rotation import perturb_quat, quat_from_euler
from quadsim.model.state import EULER, I_P, I_Q, I_W_EULER, I_W_QUAT, NX_QUAT, Q_WB, QUAT_CODE, n_body
from quadsim.sim.openloop import CHUNK_STEPS, run_in_chunks
from quadsim.sim.setup import Setup
from quadsim.traj.flat import NREF, REF_POS, REF_YAW, reference_eval
from quadsim.traj.reference import reference_at, reference_inputs

_COMPLETED = int(RunStatus.COMPLETED)
_SPEED_ROWS = int(InputKind.ROTOR_SPEED)
#: Rows of the Python-controller loop between two progress reports (about 0.1 s: 16 us per row
#: measured with a built-in controller's Python step, against about 1 us in the compiled loop).
PYTHON_CHUNK_ROWS = 5_000
#: Allocation scheme codes (:class:`~quadsim.control.allocation.AllocScheme`).
ALLOC_PRIORITIZED, ALLOC_CLIP = int(AllocScheme.PRIORITIZED), int(AllocScheme.CLIP)


class Timing(NamedTuple):
    """The step grid of a closed loop."""

    stages: int  # quadsim.integrate.rk.kernel_stages of the tableau
    t_grid: np.ndarray  # (n + 1,) physics step times [s]
    n_sub: int  # physics steps per control update (control period = n_sub * dt)


class MocapFeed(NamedTuple):
    """Motion-capture samples the controller sees instead of the true position and attitude."""

    noise: np.ndarray  # (n_mocap, 6): position [m], body rotation vector [rad]; no rows: off
    every: int  # physics steps per sample


class ClosedLoopLog(NamedTuple):
    """Per-step outputs of a closed loop (rows 0 .. n); ``X[0]`` holds the initial state on entry."""

    X: np.ndarray  # (n + 1, nx) states
    REF: np.ndarray  # (n + 1, 4) reference x, y, z [m], yaw [rad] (NED)
    OMEGA: np.ndarray  # (n + 1, N) rotor speeds [rad/s] held from each row's time (motor states: actual)
    SAT: np.ndarray  # (n + 1,) 1 where the held command was changed by the allocation
    WCMD: np.ndarray  # (n + 1, N) commanded speeds with motor states, else no rows


class LoopCarry(NamedTuple):
    """The rows one call of the closed loop advances, and what the loop holds from call to call.

    A call advances rows ``start .. stop - 1`` (``X[start]`` valid on entry; it ends with ``X[stop]``)
    and, when ``stop`` is the last row ``n``, logs row ``n`` too. ``w2`` and ``sat`` are read on
    entry and left as the loop holds them, so the next chunk goes on where this one stopped.
    """

    start: int  # first row advanced
    stop: int  # last row reached (n: the end of the grid)
    w2: np.ndarray  # (N,) held squared rotor speeds [rad^2/s^2]; zeros before the first update
    sat: np.ndarray  # (1,) int64: 1 where the held command was changed by the allocation


def loop_carry(n_rotors: int, n: int) -> LoopCarry:
    """A fresh :class:`LoopCarry` over the whole grid of ``n`` steps (rows 0 .. n)."""
    return LoopCarry(0, n, np.zeros(n_rotors), np.zeros(1, dtype=np.int64))


def closed_loop_log(x0: np.ndarray, n_rows: int, n_rotors: int, motor_states: bool) -> ClosedLoopLog:
    """Fresh :class:`ClosedLoopLog` of ``n_rows`` rows starting at ``x0``."""
    X = np.empty((n_rows, len(x0)))
    X[0] = x0
    return ClosedLoopLog(X, np.empty((n_rows, 4)), np.empty((n_rows, n_rotors)), np.empty(n_rows),
                         np.empty((n_rows if motor_states else 0, n_rotors)))


def no_mocap() -> MocapFeed:
    """A :class:`MocapFeed` with no samples: the controller sees the true state."""
    return MocapFeed(np.zeros((0, 6)), 1)


@njit(cache=True, error_model="numpy")
def held_step(ctx, stages: int, t: float, h: float, x: np.ndarray, w2: np.ndarray, x_out: np.ndarray) -> int:
    """One step of the papers' plant with the squared rotor speeds ``w2`` held (zero-order hold).

    ``ctx = (plant, W, K, xs)``: a :class:`~quadsim.model.plant.Plant` and scratch (``W`` (4, 4) the
    wrench at each stage, the same here). Returns the RunStatus code of ``x_out``.
    """
    plant, W, K, xs = ctx
    body_wrench(w2, plant.mixer, W[0])
    for s in range(1, 4):
        copy_row(W, 0, s)
    rk_step_wrench(stages, (plant, W), t, h, x, K, xs, x_out)
    return finish_step(plant.model, x_out)


@njit(cache=True)
def effects_held_step(ctx, stages: int, t: float, h: float, x: np.ndarray, w2: np.ndarray, x_out: np.ndarray) -> int:
    """One step of the plant with the optional effects under held rotor speeds.

    ``ctx = (plant, command, work, K, xs)``: the held speeds are the one-row speed table ``command``
    (the motor command with motor dynamics on, else the rotor speeds themselves; zero-order hold,
    so the rotor acceleration torque is zero between updates).
    """
    command = ctx[1]
    for k in range(w2.shape[0]):
        command.values[0, k] = math.sqrt(w2[k])
    return effects_step(ctx, stages, t, h, x, x_out)


@njit(cache=True, error_model="numpy")
def measured_state(model: int, x: np.ndarray, xm: np.ndarray) -> None:
    """The 13-state quaternion form of a plant state of either form (what controllers see)."""
    for k in range(I_Q):  # p_W, v_B
        xm[k] = x[k]
    if model == QUAT_CODE:
        for k in range(I_Q, NX_QUAT):
            xm[k] = x[k]
    else:
        quat_from_euler(x[EULER], xm[Q_WB])
        for k in range(3):
            xm[I_W_QUAT + k] = x[I_W_EULER + k]


@njit(cache=True, error_model="numpy")
def apply_mocap(xm: np.ndarray, noise: np.ndarray, qtmp: np.ndarray) -> None:
    """Replace the measured position and attitude of ``xm`` (13-state) by a motion-capture sample:
    position + ``noise[0:3]`` [m], attitude turned by the body rotation vector ``noise[3:6]`` [rad]
    (:func:`~quadsim.model.rotation.perturb_quat`)."""
    for k in range(3):
        xm[I_P + k] += noise[k]
    ang = math.sqrt(noise[3] * noise[3] + noise[4] * noise[4] + noise[5] * noise[5])
    perturb_quat(xm[Q_WB], noise[3:6], ang, qtmp)
    for k in range(4):
        xm[I_Q + k] = qtmp[k]


def closed_loop(plant_step):
    """The compiled closed loop flying the plant step ``plant_step(ctx, stages, t, h, x, w2, x_out) -> status``.

    ``fly(ctx, model, timing, ctrl, ref, alloc, mocap, log, rows)`` flies one vehicle along the rows
    ``rows`` (:class:`LoopCarry`) of ``timing.t_grid``:
    ``ctx`` what ``plant_step`` reads, ``model`` the AttitudeModel code, ``ctrl``
    (:class:`~quadsim.control.base.ControllerInputs`; its state is updated in place), ``ref``
    (:class:`~quadsim.traj.reference.ReferenceInputs`), ``alloc``
    (:class:`~quadsim.control.allocation.AllocationInputs`, the nominal mixer's inverse), ``mocap``
    (:class:`MocapFeed`), ``log`` (:class:`ClosedLoopLog`; with ``WCMD`` rows the state carries the
    motor speeds after the rigid-body states, ``OMEGA`` logs them and ``WCMD`` the commands).
    Not cached on its own: each kernel below compiles it in with its plant (see
    :func:`~quadsim.integrate.rk.rk_stepper`).

    Returns
    -------
    (status, i_last) : tuple of int
        :class:`~quadsim.integrate.status.RunStatus` code and the last valid row (``rows.stop``
        when completed).
    """

    @njit(error_model="numpy")
    def fly(ctx, model: int, timing, ctrl, ref, alloc, mocap, log, rows) -> tuple[int, int]:
        X, REF, OMEGA, SAT, WCMD = log
        t_grid = timing.t_grid
        n = t_grid.shape[0] - 1
        n_rot = alloc.P.shape[0]
        r = np.empty(NREF)
        xm = np.empty(NX_QUAT)
        wrench_c = np.empty(4)
        w2 = rows.w2
        qtmp = np.empty(4)
        sat = rows.sat[0]
        cs = ctrl.state
        nb = n_body(model)
        motor_states = WCMD.shape[0] > 0
        n_mocap = mocap.noise.shape[0]
        end = rows.stop + 1 if rows.stop == n else rows.stop  # the last row is logged, not stepped
        for i in range(rows.start, end):
            t = t_grid[i]
            reference_at(ref, t, r)
            for k in range(3):
                REF[i, k] = r[REF_POS.start + k]
            REF[i, 3] = r[REF_YAW]
            if i % timing.n_sub == 0 and i < n:
                measured_state(model, X[i], xm)
                if n_mocap > 0:
                    apply_mocap(xm, mocap.noise[min(i // mocap.every, n_mocap - 1)], qtmp)
                cs[CS_SAT] = float(sat)
                builtin_step(ctrl, t, xm, r, wrench_c)
                sat = allocate_scheme(alloc, wrench_c, w2)
            for k in range(n_rot):
                OMEGA[i, k] = math.sqrt(w2[k])
            if motor_states:
                for k in range(n_rot):
                    WCMD[i, k] = OMEGA[i, k]
                    OMEGA[i, k] = X[i, nb + k]
            SAT[i] = sat
            if i == n:
                break
            status = plant_step(ctx, timing.stages, t, t_grid[i + 1] - t, X[i], w2, X[i + 1])
            if status != _COMPLETED:
                rows.sat[0] = sat
                return status, i
        rows.sat[0] = sat
        return _COMPLETED, rows.stop

    return fly


fly_held = closed_loop(held_step)
fly_effects = closed_loop(effects_held_step)


@njit(cache=True, error_model="numpy")
def fly_closed_rows(plant, timing, ctrl, ref, alloc, mocap, log, rows) -> tuple[int, int]:
    """Fly the rows ``rows`` (:class:`LoopCarry`) of one vehicle's closed loop: the papers' plant
    (a :class:`~quadsim.model.plant.Plant`).

    Arguments as in :func:`closed_loop`; compiles no optional effects.
    """
    nx = log.X.shape[1]
    ctx = (plant, np.empty((4, 4)), np.empty((4, nx)), np.empty(nx))
    return fly_held(ctx, plant.model, timing, ctrl, ref, alloc, mocap, log, rows)


@njit(cache=True, error_model="numpy")
def fly_closed_kernel(plant, timing, ctrl, ref, alloc, mocap, log) -> tuple[int, int]:
    """Fly one vehicle closed loop over the whole grid: :func:`fly_closed_rows` in one call (the
    batch kernel's entry). Arguments as in :func:`closed_loop`, without ``rows``."""
    rows = LoopCarry(0, timing.t_grid.shape[0] - 1, np.zeros(alloc.P.shape[0]), np.zeros(1, dtype=np.int64))
    return fly_closed_rows(plant, timing, ctrl, ref, alloc, mocap, log, rows)


@njit(cache=True, error_model="numpy")
def fly_closed_effects_rows(plant, timing, ctrl, ref, alloc, mocap, log, rows) -> tuple[int, int]:
    """Fly the rows ``rows`` of one vehicle's closed loop: the plant with the optional effects (a
    :class:`~quadsim.model.plant.EffectsPlant`, :func:`quadsim.model.dynamics.effects_rhs`).

    Arguments as in :func:`closed_loop`.
    """
    nx = log.X.shape[1]
    n_rot = alloc.P.shape[0]
    command = Command(np.zeros(1), np.zeros((1, n_rot)), _SPEED_ROWS)
    work = EffectsWork(np.empty(PV_SIZE), np.empty((3, n_rot)))
    ctx = (plant, command, work, np.empty((4, nx)), np.empty(nx))
    return fly_effects(ctx, plant.plant.model, timing, ctrl, ref, alloc, mocap, log, rows)


def fly_python(controller, plant, timing: Timing, x0: np.ndarray, reference, alloc: AllocationInputs,
               progress: Callable[[float], None] | None = None, chunk_rows: int = PYTHON_CHUNK_ROWS):
    """The slow path: a Python loop calling the compiled plant step (:func:`held_step`), for any
    :class:`~quadsim.control.base.Controller` (papers' plant only).

    ``plant`` a :class:`~quadsim.model.plant.Plant`, ``reference`` a
    :class:`~quadsim.traj.reference.Reference`; ``progress(t)`` is called every ``chunk_rows`` rows.
    Returns ``(status, i_last, X, REF, OMEGA, SAT, c_final)`` as :func:`fly_closed_kernel`'s log.
    """
    t_grid, n_sub = timing.t_grid, timing.n_sub
    n = len(t_grid) - 1
    n_rot = alloc.P.shape[0]
    X, REF, OMEGA, SAT, _ = closed_loop_log(x0, n + 1, n_rot, False)
    SAT[:] = 0.0
    nx = len(x0)
    ctx = (plant, np.empty((4, 4)), np.empty((4, nx)), np.empty(nx))
    xm = np.empty(NX_QUAT)
    w2 = np.zeros(n_rot)
    sat = 0
    c = controller.init()
    builtin = isinstance(controller, BuiltinController)
    kind, params = int(reference.kind), reference.params
    r = np.empty(NREF)

    def rows(start: int, stop: int) -> tuple[int, int]:  # as the compiled loop's rows (LoopCarry)
        nonlocal sat, c
        for i in range(start, stop + 1 if stop == n else stop):
            t = float(t_grid[i])
            reference_eval(kind, params, t, r)
            REF[i] = r[REF_POS][0], r[REF_POS][1], r[REF_POS][2], r[REF_YAW]
            if i % n_sub == 0 and i < n:
                measured_state(plant.model, X[i], xm)
                if builtin:
                    c = controller.with_saturation(c, bool(sat))
                wrench, c = controller.step(t, xm.copy(), FlatRef.from_vector(r), c)
                sat = allocate_scheme(alloc, np.ascontiguousarray(wrench, dtype=np.float64), w2)
            OMEGA[i] = np.sqrt(w2)
            SAT[i] = sat
            if i == n:
                break
            status = held_step(ctx, timing.stages, t, float(t_grid[i + 1] - t), X[i], w2, X[i + 1])
            if status != _COMPLETED:
                return status, i
        return _COMPLETED, stop

    status, valid, _ = run_in_chunks(rows, X, t_grid, progress, chunk_rows)
    return status, len(valid) - 1, X, REF, OMEGA, SAT, c


def run_setup(setup: Setup, integrator: str = "rk4", controller=None):
    """Run a closed-loop setup: compiled kernel, or the Python loop when ``controller`` is given.

    Returns ``(status, i_last, X, REF, OMEGA, SAT)`` (NED; rows up to ``i_last`` valid). With motor
    dynamics ``X`` has the rotor speeds after the rigid-body states and ``OMEGA`` holds them.
    """
    return run_setup_commands(setup, integrator, controller)[:6]


def run_setup_commands(setup: Setup, integrator: str = "rk4", controller=None,
                       progress: Callable[[float], None] | None = None, chunk_rows: int = 0):
    """:func:`run_setup` plus the commanded rotor speeds (n + 1, N) [rad/s] as a seventh item.

    The loop runs ``chunk_rows`` rows per call (0: :data:`~quadsim.sim.openloop.CHUNK_STEPS` for the
    compiled loop, :data:`PYTHON_CHUNK_ROWS` for a Python controller) and calls ``progress(t)`` with
    the simulated time [s] after each chunk, ending with the duration when the run completes; the
    numbers do not depend on the chunk size.
    """
    s, c = setup, setup.control
    timing = Timing(kernel_stages(FIXED_STEP[integrator]), s.t_grid, c.n_sub)
    alloc = allocation_inputs(c.alloc_scheme, c.P_alloc, c.omega_min, c.omega_max)
    if controller is not None:
        if s.effects.on or c.mocap.shape[0] > 0:
            raise ValueError("a Python controller flies the papers' plant only")
        status, last, X, REF, OMEGA, SAT, _ = fly_python(controller, plant_inputs(s.plant, s.model), timing, s.x0,
                                                          c.reference, alloc, progress,
                                                          chunk_rows or PYTHON_CHUNK_ROWS)
        return status, last, X, REF, OMEGA, SAT, OMEGA
    log = closed_loop_log(s.x0, len(s.t_grid), c.P_alloc.shape[0], s.effects.motor_states)
    args = (timing, controller_inputs(c.controller), reference_inputs(c.reference), alloc,
            MocapFeed(np.ascontiguousarray(c.mocap), c.mocap_every), log)
    if s.effects.on:
        plant, kernel = effects_plant_inputs(s.plant, s.model, s.effects), fly_closed_effects_rows
    else:
        plant, kernel = plant_inputs(s.plant, s.model), fly_closed_rows
    carry = loop_carry(c.P_alloc.shape[0], len(s.t_grid) - 1)
    status, valid, _ = run_in_chunks(lambda i, stop: kernel(plant, *args, carry._replace(start=i, stop=stop)),
                                     log.X, s.t_grid, progress, chunk_rows or CHUNK_STEPS)
    WCMD = log.WCMD if s.effects.motor_states else log.OMEGA
    return status, len(valid) - 1, log.X, log.REF, log.OMEGA, log.SAT, WCMD
