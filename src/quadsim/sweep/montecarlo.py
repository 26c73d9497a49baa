"""Runs of a sweep: prepare, simulate in groups, one small row per run.

Every run goes through :func:`run_group`: the batchable open-loop runs of a group (same horizon,
step, fixed-step integrator, attitude form, frame, rotor count; a constant rotor command) go
through :func:`quadsim.run.simulate_batch` in one call; the closed-loop runs that share a
structure (:func:`quadsim.sim.closed_batch.logged_key`) through the logged closed-loop batch
(:func:`quadsim.sim.closed_batch.fly_closed_logged`: one kernel call, then the single run's own
result and metric code per run, so their rows equal the single path's to the bit); every other
run (adaptive integrators, open-loop command tables, a run the batch refuses) through the
single-run path :func:`quadsim.simulate`, the code of ``quadsim fly``. A run never raises:
an invalid scenario is an ``invalid`` row, an exception an ``error`` row, a run that stops early
a ``diverged`` / ``singular`` row, each with its reason.

Rows (plain dicts) hold :data:`ID_COLUMNS`, one entry per varied key (named by its key path),
:data:`STATUS_COLUMNS`, :data:`FINAL_COLUMNS` and, for closed-loop runs, the metrics of
``SimResult.metrics``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadsim.io.errors import ScenarioError, one_line
from quadsim.sweep.spec import Sweep, load_run, run_overrides, run_values

ID_COLUMNS = ("run_id", "seed")
STATUS_COLUMNS = ("status", "reason")
#: Final state columns (the scenario's frame): time [s], position [m], ZYX Euler angles [rad].
FINAL_COLUMNS = ("final_t", "final_x", "final_y", "final_z", "final_roll", "final_pitch", "final_yaw")
_STATE_OF = {c: c[len("final_"):] for c in FINAL_COLUMNS}
#: Statuses of a row besides :class:`~quadsim.integrate.status.RunStatus` labels.
INVALID, ERROR = "invalid", "error"
#: :func:`batch_key` of a closed-loop run (grouped by structure once assembled: :func:`closed_groups`).
CLOSED = ("closed",)


@dataclass(frozen=True, kw_only=True)
class Run:
    """One prepared run: identity, varied values and the validated scenario (open or closed loop)."""

    run_id: int
    seed: int
    values: dict[str, Any] = field(repr=False)
    scenario: Any = field(repr=False)


@dataclass(frozen=True, kw_only=True)
class SweepTask:
    """A group of runs executed as one Dask task (top-level and picklable).

    ``numba_threads``: threads for the compiled batch kernel inside the task (1 when each
    worker process runs one task at a time on one core).
    """

    task_id: int
    sweep: Sweep = field(repr=False)
    run_ids: Sequence[int]  # sorted; a ``range`` when consecutive (small to plan and to send)
    numba_threads: int = 1


@dataclass(frozen=True, kw_only=True)
class TaskResult:
    """Rows of one task, in run-id order, and the wall time it took [s]."""

    task_id: int
    rows: list[dict[str, Any]] = field(repr=False)
    wall_s: float


def prepare(sweep: Sweep, run_id: int, points=None) -> Run | dict[str, Any]:
    """The :class:`Run` of ``run_id``, or its ``invalid`` row when its scenario does not validate."""
    seed, values = run_values(sweep, run_id, points)
    try:
        scenario = load_run(sweep, run_overrides(sweep, values, seed))
    except ScenarioError as exc:
        return _row(run_id, seed, values, INVALID, str(exc))
    except Exception as exc:  # noqa: BLE001 - a row, never a crash
        return _row(run_id, seed, values, ERROR, _exc_text(exc))
    return Run(run_id=run_id, seed=seed, values=values, scenario=scenario)


def run_one(sweep: Sweep, run_id: int) -> dict[str, Any]:
    """The row of one run of ``sweep`` (prepared and simulated alone)."""
    run = prepare(sweep, run_id)
    return run if isinstance(run, dict) else run_group([run])[0]


def run_task(task: SweepTask) -> TaskResult:
    """Execute one task: prepare its runs, simulate them with :func:`run_group`, return the rows.

    Deterministic and free of side effects, so Dask may run it twice (a lost worker).
    """
    start = time.perf_counter()
    if task.numba_threads:
        import numba

        numba.set_num_threads(max(1, min(task.numba_threads, numba.config.NUMBA_NUM_THREADS)))
    prepared = [prepare(task.sweep, i) for i in task.run_ids]
    runs = [p for p in prepared if isinstance(p, Run)]
    rows = {r["run_id"]: r for r in run_group(runs, exact=task.sweep.spec.exact)}
    out = [p if isinstance(p, dict) else rows[p.run_id] for p in prepared]
    return TaskResult(task_id=task.task_id, rows=out, wall_s=time.perf_counter() - start)


def run_group(runs: Sequence[Run], exact: bool = False) -> list[dict[str, Any]]:
    """Simulate a group of prepared runs; one row per run, in the order given.

    Batchable open-loop runs share one :func:`~quadsim.run.simulate_batch` call per batch
    key (:func:`batch_key`); closed-loop runs of one structure share a logged batch call
    (:func:`_run_closed_batch`, rows equal to the single path's to the bit); with ``exact`` every
    run takes the single-run path instead (the code of ``quadsim fly``: rows reproduce bit for
    bit; the open-loop batch agrees with it to about 1e-13).
    """
    rows: dict[int, dict[str, Any]] = {}
    batches: dict[tuple, list[Run]] = {}
    singles: list[Run] = []
    closed: list[Run] = []
    for run in runs:
        key = None if exact else batch_key(run)
        if key == CLOSED:
            closed.append(run)
        else:
            (batches.setdefault(key, []) if key is not None else singles).append(run)
    groups = [(_run_batch, members, members) for members in batches.values()]
    groups += [(_run_closed_batch, members, [run for run, _ in members]) for members in closed_groups(closed, singles)]
    for fly_group, members, group_runs in groups:
        try:
            rows.update(fly_group(members))
        except ImportError:  # a broken install is not a refusal: never hide it behind the slow path
            raise
        except Exception:  # noqa: BLE001 - the batch refused the group: fly them one by one
            singles.extend(group_runs)
    for run in singles:
        rows[run.run_id] = _run_single(run)
    return [rows[run.run_id] for run in runs]


def batch_key(run: Run) -> tuple | None:
    """Runs with equal keys can share one open-loop batch call; None: not batchable; :data:`CLOSED`:
    a closed loop (grouped after assembly by :func:`closed_groups`)."""
    from quadsim.integrate.tableau import FIXED_STEP

    if run.scenario.closed_loop:
        return CLOSED
    s = run.scenario
    sim, inp = s.simulation, s.input
    command = inp.rotor_speeds if inp.rotor_speeds is not None else inp.rotor_thrusts
    constant = inp.hover or (command is not None and not (command and isinstance(command[0], list)))
    if sim.integrator not in FIXED_STEP or not constant or s.effects:  # the batch: the papers' plant only
        return None
    return ("open", sim.duration, sim.dt, sim.integrator, sim.attitude_model, sim.frame, s.n_rotors)


def _run_batch(runs: list[Run]) -> dict[int, dict[str, Any]]:
    from quadsim.integrate.status import RunStatus, stop_reason
    from quadsim.model.dynamics import EULER_COS_PITCH_MIN
    from quadsim.run import simulate_batch

    with np.errstate(all="ignore"):
        batch = simulate_batch([r.scenario for r in runs])
    cols = [batch.columns.index(_STATE_OF[c]) for c in FINAL_COLUMNS]
    dt = runs[0].scenario.simulation.dt
    out = {}
    for j, run in enumerate(runs):
        status = RunStatus(int(batch.status[j]))
        reason = stop_reason(status, float(batch.stop_time[j]) + dt, EULER_COS_PITCH_MIN)
        final = {c: float(batch.final[j, k]) for c, k in zip(FINAL_COLUMNS, cols)}
        out[run.run_id] = _row(run.run_id, run.seed, run.values, status.label, reason, final)
    return out


def closed_groups(runs: Sequence[Run], singles: list[Run]) -> list[list[tuple[Run, Any]]]:
    """Closed-loop runs as groups of ``(run, setup)`` that fly one logged batch call: equal
    :func:`~quadsim.sim.closed_batch.logged_key`, at most
    :func:`~quadsim.sim.closed_batch.logged_group_size` runs (logs of a group <= 256 MB). A run whose
    assembly fails, or that asks for a precision the single path refuses, goes to ``singles`` (the
    single path gives its row)."""
    from quadsim.assemble import assemble
    from quadsim.run import float64_only
    from quadsim.sim.closed_batch import logged_group_size, logged_key

    by_key: dict[tuple, list[tuple[Run, Any]]] = {}
    for run in runs:
        try:
            float64_only(run.scenario, "the closed loop computes in float64")
            setup = assemble(run.scenario)
        except Exception:  # noqa: BLE001 - its row comes from the single path, with the reason
            singles.append(run)
            continue
        by_key.setdefault(logged_key(setup), []).append((run, setup))
    out = []
    for members in by_key.values():
        size = logged_group_size(members[0][1])
        out += [members[k:k + size] for k in range(0, len(members), size)]
    return out


def _run_closed_batch(members: list[tuple[Run, Any]]) -> dict[int, dict[str, Any]]:
    from quadsim.sim.closed_batch import fly_closed_logged

    rows = {}
    with np.errstate(all="ignore"):  # one result at a time: its row is kept, the result is not
        for (run, _), result in zip(members, fly_closed_logged([setup for _, setup in members])):
            rows[run.run_id] = _result_row(run, result)
    return rows


def _run_single(run: Run) -> dict[str, Any]:
    from quadsim.run import simulate

    try:
        with np.errstate(all="ignore"):
            result = simulate(run.scenario)
    except ScenarioError as exc:
        return _row(run.run_id, run.seed, run.values, INVALID, str(exc))
    except Exception as exc:  # noqa: BLE001 - a row, never a crash
        return _row(run.run_id, run.seed, run.values, ERROR, _exc_text(exc))
    return _result_row(run, result)


def _result_row(run: Run, result) -> dict[str, Any]:
    """The row of ``run`` from its :class:`~quadsim.sim.result.SimResult` (single path or logged batch)."""
    last = result.data[-1]
    final = {c: float(last[result.columns.index(_STATE_OF[c])]) for c in FINAL_COLUMNS}
    metrics = {str(k): _float(v) for k, v in result.metrics.items()}
    return _row(run.run_id, run.seed, run.values, result.status.label, result.reason, final, metrics)


def _row(run_id: int, seed: int, values: dict[str, Any], status: str, reason: str,
         final: dict[str, float] | None = None, metrics: dict[str, float] | None = None) -> dict[str, Any]:
    row: dict[str, Any] = {"run_id": int(run_id), "seed": int(seed)}
    row.update(values)
    row["status"] = status
    row["reason"] = one_line(reason)
    row.update(final or {c: None for c in FINAL_COLUMNS})
    row.update(metrics or {})
    return row


def _float(v: Any) -> float | None:
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _exc_text(exc: BaseException) -> str:
    return one_line(f"{type(exc).__name__}: {exc}")
