"""Dask execution of sweep tasks: a local cluster of processes, a threads-only one, or an existing cluster.

The driver submits one future per :class:`~quadsim.sweep.montecarlo.SweepTask` and consumes
them as they finish; results come back to the driver, which writes the part files, so workers
need no shared file system. A worker lost mid-task has its tasks rerun by the scheduler (tasks
are pure); the driver receives each task's result once.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

from quadsim.sweep.montecarlo import SweepTask, TaskResult, run_task

#: ``--scheduler`` values that start a local cluster instead of connecting to an address.
LOCAL_PROCESSES, LOCAL_THREADS = "processes", "threads"
#: Seconds to wait for a scheduler to answer, for workers to appear, and for shutdown.
CONNECT_TIMEOUT_S = 30.0
CLOSE_TIMEOUT_S = 10.0
#: Times a finished task's result is fetched again (by resubmitting it) after a transport error.
FETCH_RETRIES = 3


def local_cores() -> int:
    """CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """A ``distributed.Client`` for the sweep; a cluster it started is stopped on exit.

    Parameters
    ----------
    scheduler : str, optional
        None or ``"processes"``: a ``LocalCluster`` of ``workers`` processes (default: the
        cores) with one thread each, on 127.0.0.1; ``"threads"``: one in-process worker with
        ``workers`` threads (``LocalCluster(processes=False)``); anything else: the address of
        a running scheduler (``tcp://host:8786``).
    workers : int, optional
        Local worker processes (or threads); ignored for an address.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        from quadsim.sweep.spec import SweepError

        raise SweepError("sweep", "needs the optional extra 'sweep' (Dask): pip install 'quadsim[sweep]'") from None

    cluster = None
    if scheduler in (None, LOCAL_PROCESSES, LOCAL_THREADS):
        n = workers or local_cores()
        threads = scheduler == LOCAL_THREADS
        common = {"dashboard_address": "127.0.0.1:0", "silence_logs": logging.ERROR}  # loopback only
        if threads:  # in-process transport; the worker's HTTP server on loopback too
            cluster = LocalCluster(n_workers=1, threads_per_worker=n, processes=False,
                                   worker_dashboard_address="127.0.0.1:0", **common)
        else:
            with _sigint_ignored():  # inherited by the worker processes: Ctrl-C reaches the driver only
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       scheduler_port=0, **common)
        client = Client(cluster, timeout=CONNECT_TIMEOUT_S)
    else:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    try:
        yield client
    finally:
        try:
            client.close(timeout=CLOSE_TIMEOUT_S)
        finally:
            if cluster is not None:
                cluster.close(timeout=CLOSE_TIMEOUT_S)


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT while worker processes start, so that they inherit "ignored".

    A terminal's Ctrl-C goes to the whole process group; the driver alone then handles it
    (writes what it has, stops the cluster) and the workers do not die printing tracebacks.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def describe(client) -> str:
    """``"2 workers, 2 threads at tcp://127.0.0.1:40731"``."""
    info = client.scheduler_info()
    nthreads = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
    nw = len(info.get("workers", {}))
    return f"{nw} worker{'s' if nw != 1 else ''}, {nthreads} thread{'s' if nthreads != 1 else ''} at {info.get('address', '?')}"


def total_threads(client) -> int:
    """Threads over all workers (at least 1)."""
    return max(1, sum(client.nthreads().values()))


def execute(client, tasks: Sequence[SweepTask], key_prefix: str) -> Iterator[tuple[SweepTask, TaskResult | BaseException]]:
    """Submit every task and yield ``(task, result or exception)`` as each finishes.

    A task that raised, or whose workers kept dying (``KilledWorker``), yields its exception;
    the caller records its runs as failed rows. A result that could not be fetched although
    the task finished (a lost connection) is fetched again by resubmitting the task, up to
    :data:`FETCH_RETRIES` times. Closing the generator cancels what is left.
    """
    from distributed import as_completed

    by_key: dict[str, SweepTask] = {}
    tries: dict[str, int] = {}
    futures = []
    for t in tasks:
        fut = client.submit(run_task, t, key=f"{key_prefix}-{t.run_ids[0]}-{len(t.run_ids)}", pure=False)
        by_key[fut.key] = t
        futures.append(fut)
    pending = {f.key: f for f in futures}
    queue = as_completed(futures)
    try:
        for fut in queue:
            task = by_key[fut.key]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - reported as rows by the caller, or fetched again
                if fut.status != "error" and tries.get(fut.key, 0) < FETCH_RETRIES:
                    tries[fut.key] = tries.get(fut.key, 0) + 1
                    fut.release()
                    again = client.submit(run_task, task, key=fut.key, pure=False)
                    pending[fut.key] = again
                    queue.add(again)
                    continue
                result = exc
            pending.pop(fut.key, None)
            fut.release()
            yield task, result
    finally:
        if pending:
            client.cancel(list(pending.values()), force=True)
