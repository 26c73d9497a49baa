"""Run a sweep into an output folder, nothing lost: fresh, resumed, or already complete.

``OUT/sweep.json`` records the sweep (spec, base scenario data, hash, schema); a folder whose
hash matches and whose dataset holds every run id is complete and nothing is recomputed; an
incomplete one is completed with ``resume=True`` (only the missing run ids run). Rows are
written as tasks finish, one atomic part file per task.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.sweep import dataset
from quadsim.sweep.montecarlo import (ERROR, FINAL_COLUMNS, ID_COLUMNS, STATUS_COLUMNS, Run, SweepTask, _row, prepare,
                                      run_group)
from quadsim.sweep.spec import Sweep, SweepError, fly_template, run_values

#: Runs per task when not given: enough tasks for 4 per worker thread, within these bounds.
MIN_RUNS_PER_TASK, MAX_RUNS_PER_TASK, TASKS_PER_THREAD = 50, 500, 4


@dataclass(frozen=True, kw_only=True)
class SweepOutcome:
    """What :func:`run_sweep` did."""

    out: Path
    n_total: int
    n_before: int  # runs already in the dataset at the start
    n_computed: int
    n_failed: int  # computed rows whose status is not "completed"
    already_complete: bool
    wall_s: float
    summary: dict[str, Any] = field(default_factory=dict, repr=False)
    repairs: list[str] = field(default_factory=list)  # what dataset.verify repaired at the start


def open_out(sweep: Sweep | None, out: Path, resume: bool) -> tuple[Sweep, dict[str, Any] | None]:
    """Check ``out`` against ``sweep``; returns the sweep to run and the existing ``sweep.json``.

    With ``sweep`` None (``--resume OUT`` alone) the sweep is rebuilt from ``OUT/sweep.json``.
    A ``sweep.json`` beside no rows at all (a start that failed before its first part) is stale:
    it is replaced (None is returned for it). Call it holding :func:`dataset.locked`.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError("-o", f"{out} exists and is not a folder")
    meta = dataset.read_sweep_json(out)
    if meta is None:
        if sweep is None or resume:
            raise SweepError("--resume", f"{out} has no {dataset.SWEEP_JSON}: there is no sweep there to resume")
        if out.exists() and not dataset.folder_is_empty(out):
            raise SweepError("-o", f"{out} is not empty and holds no {dataset.SWEEP_JSON}: choose a new folder")
        return sweep, None
    stale = not dataset.part_paths(out) and not (out / dataset.QUARANTINE_DIR).exists()
    if sweep is None:
        sweep = dataset.recorded_sweep(out, meta)
    elif meta["sweep_hash"] != sweep.hash() and not stale:
        raise SweepError("-o", f"{out} holds a different sweep (hash {meta['sweep_hash']}, this one {sweep.hash()}): "
                               "choose another folder or delete it")
    return sweep, None if stale else meta


def plan_tasks(sweep: Sweep, todo: np.ndarray, runs_per_task: int, numba_threads: int = 1) -> list[SweepTask]:
    """Consecutive chunks of the run ids ``todo`` (sorted), ``runs_per_task`` each (a ``range`` when consecutive)."""
    tasks = []
    for k, start in enumerate(range(0, len(todo), runs_per_task)):
        chunk = todo[start:start + runs_per_task]
        first, last = int(chunk[0]), int(chunk[-1])
        ids = range(first, last + 1) if last - first + 1 == len(chunk) else tuple(int(i) for i in chunk)
        tasks.append(SweepTask(task_id=k, sweep=sweep, run_ids=ids, numba_threads=numba_threads))
    return tasks


def auto_runs_per_task(n_todo: int, threads: int) -> int:
    """Runs per task: about :data:`TASKS_PER_THREAD` tasks per thread, 50 to 500 runs each."""
    per = math.ceil(n_todo / max(1, threads * TASKS_PER_THREAD))
    return int(min(MAX_RUNS_PER_TASK, max(MIN_RUNS_PER_TASK, per)))


def probe_metrics(sweep: Sweep, limit: int = 20) -> tuple[str, ...]:
    """Metric names of the sweep's runs: none open loop; closed loop, those of its first valid run."""
    if not sweep.closed_loop:
        return ()
    fixed = set(ID_COLUMNS) | set(STATUS_COLUMNS) | set(FINAL_COLUMNS) | set(sweep.varied_keys)
    for run_id in range(min(limit, sweep.n_total)):
        run = prepare(sweep, run_id)
        if isinstance(run, Run):
            row = run_group([run])[0]
            return tuple(k for k in row if k not in fixed)
    return ()


def run_sweep(sweep: Sweep | None, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
              resume: bool = False, runs_per_task: int | None = None,
              on_start: Callable[[dict[str, Any]], None] | None = None,
              on_progress: Callable[[int, int], None] | None = None,
              on_repair: Callable[[str], None] | None = None,
              on_plan: Callable[[int, int], None] | None = None) -> SweepOutcome:
    """Run (or resume, or confirm) a sweep into ``out``.

    The folder is locked for the whole call (a second sweep on it is refused); the dataset is
    checked and repaired first (:func:`dataset.verify`); ``sweep.json`` is written only once the
    sweep is validated, its size accepted (:func:`dataset.check_size`) and the cluster reached.

    Parameters
    ----------
    sweep : Sweep or None
        The loaded sweep; None to resume from ``OUT/sweep.json``.
    scheduler : str, optional
        See :func:`quadsim.sweep.dask_backend.dask_client` (None: a local cluster of processes).
    on_start : callable, optional
        Called once with ``{"n_total", "n_before", "n_todo", "n_tasks", "runs_per_task", "where"}``.
    on_progress : callable, optional
        Called after each written part with ``(runs, failed runs)`` of that part.
    on_repair : callable, optional
        Called with each message of :func:`dataset.verify` (a part moved aside, duplicates dropped).
    on_plan : callable, optional
        Called with ``(tasks submitted, tasks)`` while the tasks are handed to the cluster.

    Raises
    ------
    SweepError
        ``out`` holds another sweep, an unfinished one without ``resume``, is not a sweep folder,
        is in use by another process, or the cluster cannot be reached.
    KeyboardInterrupt
        Passed on after the parts written so far are safely on disk and the cluster is stopped.
    """
    start = time.perf_counter()
    out = Path(out)
    with dataset.locked(out):
        sweep, meta = open_out(sweep, out, resume)
        n_total = sweep.n_total
        dataset.remove_temporaries(out)
        done = np.array([], dtype=np.int64)
        repairs: list[str] = []
        if meta is not None:
            checked = dataset.verify(out, sweep, meta, on_repair)
            done, repairs = checked.run_ids, checked.repairs
        if meta is not None and len(done) == n_total:
            summary = _cached_summary(out, n_total) if not repairs else None
            summary = summary or _finish(out, sweep, meta, repairs)
            return SweepOutcome(out=out, n_total=n_total, n_before=n_total, n_computed=0, n_failed=0,
                                already_complete=True, wall_s=time.perf_counter() - start, summary=summary,
                                repairs=repairs)
        if meta is not None and not resume:
            raise SweepError("-o", f"{out} holds an unfinished run of this sweep ({len(done)} of {n_total} runs): "
                                   "add --resume to complete it")
        from quadsim.sweep import dask_backend

        dask_backend.require_distributed()
        new = meta is None
        if new:
            metric_names = probe_metrics(sweep)
            dataset.check_size(sweep, metric_names)
            meta = {"sweep_hash": sweep.hash(), "n_runs": n_total, "varied_keys": list(sweep.varied_keys),
                    "metric_names": list(metric_names), "fly_command": fly_template(sweep),
                    "sweep": sweep.to_json()}
        sch = dataset.schema(sweep, tuple(meta["metric_names"]), meta["sweep_hash"])
        missing = np.ones(n_total, dtype=bool)
        missing[done] = False
        todo = np.flatnonzero(missing)  # O(n): np.setdiff1d sorts, seconds for millions of runs
        computed = failed = 0
        with dask_backend.dask_client(scheduler, workers) as client:
            if new:  # validated, sized and connected: from here on the folder is this sweep's
                for stale in (dataset.SUMMARY_JSON,):
                    (out / stale).unlink(missing_ok=True)
                dataset.write_json(out / dataset.SWEEP_JSON, meta)
            threads = dask_backend.total_threads(client)
            per = runs_per_task or auto_runs_per_task(len(todo), threads)
            tasks = plan_tasks(sweep, todo, per)
            if on_start is not None:
                on_start({"n_total": n_total, "n_before": int(len(done)), "n_todo": int(len(todo)),
                          "n_tasks": len(tasks), "runs_per_task": per, "where": dask_backend.describe(client)})
            for task, result in dask_backend.execute(client, tasks, f"quadsim-sweep-{meta['sweep_hash']}",
                                                     on_submit=on_plan):
                rows = result.rows if not isinstance(result, BaseException) else _failed_rows(task, result)
                dataset.write_part(out, rows, sch)
                bad = sum(r["status"] != "completed" for r in rows)
                computed += len(rows)
                failed += bad
                if on_progress is not None:
                    on_progress(len(rows), bad)
        summary = _finish(out, sweep, meta, repairs)
    return SweepOutcome(out=out, n_total=n_total, n_before=int(len(done)), n_computed=computed, n_failed=failed,
                        already_complete=False, wall_s=time.perf_counter() - start, summary=summary,
                        repairs=repairs)


def _failed_rows(task: SweepTask, exc: BaseException) -> list[dict[str, Any]]:
    """Rows of a task that could not run at all (its workers kept dying, or it raised)."""
    from quadsim.sweep.montecarlo import _exc_text

    rows = []
    for i in task.run_ids:
        seed, values = run_values(task.sweep, i)
        rows.append(_row(i, seed, values, ERROR, f"task failed: {_exc_text(exc)}"))
    return rows


def _cached_summary(out: Path, n_total: int) -> dict[str, Any] | None:
    """``OUT/summary.json`` when it is readable and describes the complete dataset, else None."""
    try:
        summary = json.loads((out / dataset.SUMMARY_JSON).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    ok = isinstance(summary, dict) and summary.get("complete") is True and summary.get("n_rows") == n_total
    return summary if ok else None


def _finish(out: Path, sweep: Sweep, meta: dict[str, Any], repairs: list[str]) -> dict[str, Any]:
    """Check the dataset (every run exactly once), then write summary.json and the figures."""
    from quadsim.sweep.report import write_report

    return write_report(out, sweep=sweep, meta=meta, repairs=repairs)
