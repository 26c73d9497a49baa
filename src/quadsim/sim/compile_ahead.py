"""Compile ahead: on a first run, a forked second process compiles part of the run's kernels.

A run on an empty compilation cache spends most of its time compiling (Numba types, lowers and
optimises every compiled function it calls, one after the other, on one core). The functions a
kernel calls are compiled as the kernel is typed, in the order of its calls; each cached one is
saved to the cache when done and looked up there before it is compiled. So a second process that
compiles what this process will need last fills the cache while this process compiles the rest, and
this process then waits for it. The closed loop: the helper compiles the plant step (typed last in
the kernel, the longest of its callees: 2.8 s of a first ``figure8-geometric``), this process the
post-processing and the kernel's other callees (:func:`closed_loop_jobs`). Letting both compile the
callees from opposite ends instead made them meet at a place that moved whenever a callee's compile
time changed: once the controllers compiled faster, this process reached the plant step first and
compiled it as well (1.9 s twice). The open loop's kernel is one chain of calls, so there the helper
compiles the kernel while this process compiles the post-processing and then waits for it
(:func:`open_loop_plan`). On two free cores a first ``quadsim fly`` takes about the time of the
longer half. Measured on the shared 2-core development machine (other work kept about one core
busy, load average 2-8), this process's own CPU time of a first run (figures included) went from
5.5-6.4 s to 1.9-2.5 s (``medke-6``) and from 12.2-15.1 s to 7.6-9.1 s (``figure8-geometric``),
the CPU time of all processes together staying the same; the wall time there fell only by
0.5-2 s, as the second core was mostly taken.

The helper is harmless by construction: it is a fork of this process that only compiles (no
simulation, no file but the cache's own, which Numba writes to a temporary name and renames), writes
nothing to the terminal, dies with its parent (Linux ``PR_SET_PDEATHSIG``) and is killed when the
run is over, finished or not. Whatever it did not finish, this process compiles itself, as without
it. It starts only where it can help: Linux, two or more usable cores, the JIT on, not in a worker of
a process pool, the run's kernel neither compiled in this process nor in the cache (a warm run
forks nothing), and not switched off by ``QUADSIM_COMPILE_AHEAD=0``.

Jobs are ``(dispatcher, argument types)`` pairs with the exact types the kernel's typing asks for
(the types of the same objects the kernel is given, :func:`numba.typeof`); a job whose types do not
match is only wasted work. Jobs avoid functions that the kernel compiles for other argument types:
two processes adding different signatures of one function to the cache at the same moment could
both pick the same data file.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import time
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

from quadsim.model.frames import Frame
from quadsim.model.state import AttitudeModel
from quadsim.sim.setup import Setup

#: Environment switch: ``QUADSIM_COMPILE_AHEAD=0`` never forks the helper.
ENV_SWITCH = "QUADSIM_COMPILE_AHEAD"
#: Seconds without CPU time after which a helper waited for counts as stuck [s].
STALL_S = 2.0


def _usable() -> bool:
    """Fork exists, two cores are usable, the JIT is on and not switched off, and this is not a
    worker of a process pool (a sweep's workers use the cores already)."""
    if os.environ.get(ENV_SWITCH, "1") == "0" or not sys.platform.startswith("linux"):
        return False
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        return False
    from numba import config

    if config.DISABLE_JIT:
        return False
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except (AttributeError, OSError):
        return (os.cpu_count() or 1) >= 2


def _warm(kernel) -> bool:
    """``kernel`` (a Numba dispatcher) is compiled here or has an entry in the cache (then nothing to do)."""
    if kernel.overloads:
        return True
    try:
        return bool(kernel._cache._cache_file._load_index())  # a cache miss has no index (or an empty one)
    except Exception:  # noqa: BLE001 - any doubt: treat as compiled, fork nothing
        return True


def _arrays(*shapes) -> tuple:
    """Numba types of fresh float64 arrays of ``shapes`` (C order, writable)."""
    from numba import typeof

    return tuple(typeof(np.empty(s)) for s in shapes)


def post_processing_jobs(model: AttitudeModel) -> list:
    """The compiled functions of the result table (:func:`quadsim.sim.columns.trajectory_table`)."""
    from quadsim.model.rotation import eulers_from_quats, quats_from_eulers, rotate_rows_by_quat

    rows = _arrays((2, 3), (2, 4))
    jobs = [(rotate_rows_by_quat, (rows[1], rows[0]))]
    if model is AttitudeModel.QUATERNION:
        jobs.append((eulers_from_quats, (rows[1],)))
    else:
        jobs.append((quats_from_eulers, (rows[0],)))
    return jobs


def closed_loop_jobs(setup: Setup) -> list:
    """Callees of :func:`quadsim.sim.closedloop.fly_closed_rows` (the papers' plant), the last
    called first: plant step (the helper's job), allocation, controller, motion capture, measured
    state, reference (this process's; the kernel's own argument types)."""
    from numba import typeof, types

    from quadsim.control.allocation import allocate_scheme, allocation_inputs
    from quadsim.control.base import _STEP, controller_inputs
    from quadsim.model.plant import plant_inputs
    from quadsim.sim.closedloop import apply_mocap, held_step, measured_state
    from quadsim.traj.flat import kind_evaluator

    c = setup.control
    nx = len(setup.x0)
    f8, i8 = types.float64, types.int64
    x, w2, r, wrench, x13 = _arrays(nx, c.P_alloc.shape[0], 1, 4, 13)
    ctx = typeof((plant_inputs(setup.plant, setup.model), np.empty((4, 4)), np.empty((4, nx)), np.empty(nx)))
    alloc = typeof(allocation_inputs(c.alloc_scheme, c.P_alloc, c.omega_min, c.omega_max))
    ctrl = controller_inputs(c.controller)
    ref = c.reference
    jobs = [
        (held_step, (ctx, i8, f8, f8, x, w2, x)),
        (allocate_scheme, (alloc, wrench, w2)),
        (_STEP[type(ctrl)], (f8, x13, r, typeof(ctrl.gains), typeof(ctrl.state), wrench)),
        (apply_mocap, (x13, r, r)),
        (measured_state, (i8, x, x13)),
        (kind_evaluator(ref.kind), (typeof(ref.params), f8, r)),
    ]
    if setup.frame is not Frame.NED:  # the result's frame map compiles quat_multiply for arrays, the
        del jobs[3]  # motion capture for a tuple: not both at once (see the module docstring)
    return jobs


class Plan(NamedTuple):
    """Who compiles what: the helper's jobs in its order, this process's own jobs done on entry
    (before the kernel is typed), and how many of the helper's first jobs to wait for after them."""

    helper: list
    here: list | tuple = ()
    wait: int = 0


def open_loop_plan(setup: Setup) -> Plan:
    """The sampled open loop: the helper compiles the kernel
    (:func:`quadsim.integrate.fixed.integrate_sampled`: its callees are called in the order they are
    typed, so it is one job), this process the post-processing (result table, rotor speeds of the
    command table, the ENU quaternion map) and the quaternion renormalization (typed last in the
    kernel), then waits for the kernel."""
    from numba import typeof, types

    from quadsim.integrate.fixed import integrate_sampled
    from quadsim.model.inputs import rotor_speeds_sq_at
    from quadsim.model.plant import command_inputs, plant_inputs
    from quadsim.model.rotation import normalize_quat, quat_multiply

    i8 = types.int64
    p = setup.plant
    X, q = _arrays((2, len(setup.x0)), 4)
    kernel = (i8, typeof(plant_inputs(p, setup.model)), typeof(p.rotors.k_F), typeof(command_inputs(setup.command)),
              typeof(setup.t_grid), X, i8, i8)
    here = post_processing_jobs(setup.model)
    if setup.model is AttitudeModel.QUATERNION:
        here.append((normalize_quat, (q,)))
    # the result's rotor speeds (one compiled call over the table) and, in ENU, the quaternion frame
    # map: compiled after the kernel otherwise, while the helper has nothing left to do
    rows, n_rot = _arrays(2, (2, p.rotors.n))
    here.append((rotor_speeds_sq_at, (rows, typeof(setup.command.times), typeof(setup.command.values), i8,
                                      typeof(p.rotors.k_F), n_rot)))
    if setup.frame is not Frame.NED:
        here.append((quat_multiply, (q, q, q)))
    return Plan([(integrate_sampled, kernel)], here, 1)


def plan(setup: Setup) -> Plan:
    """The jobs for ``setup``; none where the run's kernel is warm or has no plan here."""
    none = Plan([])
    if setup.control is not None:
        from quadsim.sim.closedloop import fly_closed_effects_rows, fly_closed_rows

        if setup.effects.on:
            return none if _warm(fly_closed_effects_rows) else Plan(post_processing_jobs(setup.model))
        if _warm(fly_closed_rows):
            return none
        # the plant step is the longest callee, typed last: the helper compiles it while this process
        # compiles the rest (post-processing, controller, allocation, ...) and then waits for it
        jobs = closed_loop_jobs(setup)
        return Plan(jobs[:1], post_processing_jobs(setup.model) + jobs[1:], 1)
    from quadsim.integrate.fixed import integrate_effects, integrate_sampled, integrate_wrench

    if setup.integrator not in ("rk4", "euler"):
        return none
    if setup.effects.on:
        return none if _warm(integrate_effects) else Plan(post_processing_jobs(setup.model))
    if setup.command.times.shape[0] == 1:
        return none if _warm(integrate_wrench) else Plan(post_processing_jobs(setup.model))
    return none if _warm(integrate_sampled) else open_loop_plan(setup)


def _child(jobs: list, parent: int, done: int) -> None:
    """The helper's life: die with ``parent``, stay silent, compile ``jobs`` in order (a byte to the
    pipe ``done`` after each), exit."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C on the terminal ends it at once
        if os.getppid() != parent:
            return
        import ctypes

        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the parent died before the call
            return
        null = os.open(os.devnull, os.O_RDWR)
        for fd in (0, 1, 2):
            os.dup2(null, fd)
        sys.stdout = sys.stderr = open(os.devnull, "w")  # not the parent's stream objects (their locks)
        for dispatcher, argtypes in jobs:
            try:
                dispatcher.compile(argtypes)
            except Exception:  # noqa: BLE001 - a job that fails is skipped: the run compiles it itself
                pass
            os.write(done, b"1")
    except BaseException:  # noqa: BLE001 - whatever happens, the helper only exits
        pass


def _cpu_ticks(pid: int) -> int | None:
    """CPU time (user + system, clock ticks) used so far by process ``pid``, or None."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
        return int(fields[11]) + int(fields[12])
    except (OSError, IndexError, ValueError):
        return None


def _wait(pid: int, done: int, n: int) -> None:
    """Until the helper ``pid`` has finished its first ``n`` jobs (bytes on ``done``), has exited, or
    has used no CPU time for :data:`STALL_S` (then this process compiles the rest itself)."""
    got, ticks, since = 0, _cpu_ticks(pid), time.monotonic()
    while got < n:
        if select.select([done], [], [], 0.05)[0]:
            chunk = os.read(done, 64)
            if not chunk:  # it exited
                return
            got += len(chunk)
        elif time.monotonic() - since >= STALL_S:
            now = _cpu_ticks(pid)
            if now is None or now == ticks:
                return
            ticks, since = now, time.monotonic()


def _compile_here(jobs: list) -> None:
    for dispatcher, argtypes in jobs:
        try:
            dispatcher.compile(argtypes)
        except Exception:  # noqa: BLE001 - the run itself compiles (and reports) what this could not
            pass


@contextlib.contextmanager
def compile_ahead(setup: Setup | None) -> Iterator[None]:
    """Run the body (the flight of ``setup`` and its result) with the helper compiling beside it.

    ``None``: no helper (a Python controller flies its own loop). The helper is forked on entry
    (where :func:`plan` has jobs and the platform allows it), this process compiles its own part of
    the plan and waits for the helper's first jobs, then the body runs exactly as without the
    helper; on exit the helper is killed (if still running) and reaped.
    """
    pid, done = None, -1
    if setup is not None and _usable():
        try:
            todo = plan(setup)
        except Exception:  # noqa: BLE001 - no plan, no helper
            todo = Plan([])
        if todo.helper:
            from numba.core.compiler_lock import global_compiler_lock

            parent = os.getpid()
            done, to_parent = os.pipe()
            with global_compiler_lock:  # the fork holds it: no other thread is compiling at the fork
                try:
                    pid = os.fork()
                except OSError:
                    pid = None
                if pid == 0:
                    os.close(done)
                    _child(todo.helper, parent, to_parent)
                    os._exit(0)
            os.close(to_parent)
            if pid is None:
                os.close(done)
                done = -1
            else:
                _compile_here(todo.here)
                _wait(pid, done, todo.wait)
    try:
        yield
    finally:
        if pid:
            with contextlib.suppress(OSError):
                if os.waitpid(pid, os.WNOHANG) == (0, 0):  # still compiling: what it has not saved is not needed
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
        if done >= 0:
            os.close(done)
