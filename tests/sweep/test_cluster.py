"""Sweeps on real Dask clusters, nothing lost: a separately started scheduler and two workers, a
worker killed mid-sweep, Ctrl-C then resume, a finished sweep rerun, the threads-only cluster.
Each ends with exactly the rows of an undisturbed run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from quadsim.sweep import SweepError, load_sweep, run_sweep
from quadsim.cli import main as quadsim_main
from quadsim.sweep.dataset import RUNS_DIR, read_runs

from .conftest import N_DRAWS, START_TIMEOUT_S, stop_process, wait_for_a_part, write_sweep

pytestmark = pytest.mark.dask
N_TOTAL = 2 * N_DRAWS


def _rows(out):
    return read_runs(out).sort_by("run_id")


def _assert_same_rows(out, reference):
    rows = _rows(out)
    ids = rows.column("run_id").to_numpy()
    assert len(ids) == N_TOTAL and np.array_equal(ids, np.arange(N_TOTAL)), "every run exactly once"
    assert rows.schema.equals(reference.schema, check_metadata=True)
    assert rows.equals(reference), "exactly the rows of the undisturbed run"


def test_existing_cluster_runs_the_whole_sweep(reference):
    path, out, rows, outcome = reference
    assert outcome.n_computed == N_TOTAL and not outcome.already_complete
    ids = rows.column("run_id").to_numpy()
    assert np.array_equal(ids, np.arange(N_TOTAL))
    status = rows.column("status").to_pylist()
    assert set(status) == {"completed", "invalid"} and 0 < status.count("invalid") < N_TOTAL // 20
    assert rows.column_names[:5] == ["run_id", "seed", "vehicle.arm_length", "vehicle.mass", "initial.attitude[0]"]
    assert len(list((out / RUNS_DIR).glob("*.parquet"))) == N_TOTAL // 100  # one part per task
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["n_rows"] == N_TOTAL
    assert summary["status_counts"]["invalid"] == status.count("invalid")
    assert set(summary["statistics"]["final_y"]) >= {"mean", "std", "min", "max", "q05", "q50", "q95"}
    for name in ("histograms.png", "scatter.png", "success_rate.png"):
        assert (out / "figures" / name).stat().st_size > 1000


def test_rerunning_a_finished_sweep_recomputes_nothing(reference, dask_cluster, capsys):
    path, out, rows, _ = reference
    parts = {p: p.stat().st_mtime_ns for p in (out / RUNS_DIR).glob("*.parquet")}
    outcome = run_sweep(load_sweep(path), out, scheduler=dask_cluster)
    assert outcome.already_complete and outcome.n_computed == 0
    assert {p: p.stat().st_mtime_ns for p in (out / RUNS_DIR).glob("*.parquet")} == parts
    assert quadsim_main(["sweep", str(path), "-o", str(out)]) == 0  # the CLI says so too, without a cluster
    assert "already complete" in capsys.readouterr().out
    assert _rows(out).equals(rows)


def test_a_different_sweep_or_an_unfinished_one_is_refused(reference, tmp_path, capsys):
    path, out, _, _ = reference
    other = write_sweep(tmp_path / "other", n_draws=N_DRAWS, duration=0.5)
    with pytest.raises(SweepError, match="holds a different sweep"):
        run_sweep(load_sweep(other), out)
    assert quadsim_main(["sweep", str(other), "-o", str(out), "-q"]) == 2
    assert "holds a different sweep" in capsys.readouterr().err
    with pytest.raises(SweepError, match="no sweep.json"):
        run_sweep(None, tmp_path / "nothing", resume=True)


def _worker_pids(address):
    from distributed import Client

    with Client(address, timeout=START_TIMEOUT_S) as client:
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        return set(client.run(os.getpid).values())


def test_killed_worker_tasks_are_rerun_and_no_row_is_lost(reference, dask_cluster, tmp_path):
    path, _, ref_rows, _ = reference
    out = tmp_path / "out"
    pids = _worker_pids(dask_cluster)  # via client.run(os.getpid)
    assert len(pids) == 2
    killed = []

    def on_progress(n, failed):
        if not killed:  # 40 tasks on 2 one-thread workers: both are busy with a task now
            killed.append(min(pids))
            os.kill(killed[0], signal.SIGKILL)

    outcome = run_sweep(load_sweep(path), out, scheduler=dask_cluster, runs_per_task=100, on_progress=on_progress)
    assert killed and outcome.n_computed == N_TOTAL and outcome.n_failed == ref_failed(ref_rows)
    after = _worker_pids(dask_cluster)  # the nanny started a new worker process
    assert killed[0] not in after and len(after) == 2
    _assert_same_rows(out, ref_rows)


def ref_failed(rows):
    return sum(s != "completed" for s in rows.column("status").to_pylist())


def test_ctrl_c_keeps_the_parts_and_resume_completes_only_the_missing_runs(reference, dask_cluster, tmp_path):
    path, _, ref_rows, _ = reference
    out = tmp_path / "out"
    # the default execution: a LocalCluster started (and stopped) by the command itself
    cmd = [sys.executable, "-m", "quadsim.cli", "sweep", str(path), "-o", str(out), "--workers", "2",
           "--runs-per-task", "50"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for_a_part(proc, out)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=START_TIMEOUT_S)
    finally:
        stop_process(proc)
    assert proc.returncode == 130, err
    assert "sweep interrupted" in err and f"quadsim sweep --resume {out}" in err
    before = len(_rows(out))
    assert 0 < before < N_TOTAL and before % 50 == 0, "whole tasks only"
    with pytest.raises(SweepError, match="add --resume"):
        run_sweep(load_sweep(path), out, scheduler=dask_cluster)
    outcome = run_sweep(None, out, scheduler=dask_cluster, resume=True)  # `--resume OUT`: sweep from sweep.json
    assert outcome.n_before == before and outcome.n_computed == N_TOTAL - before
    assert not list((out / RUNS_DIR).glob(".*.tmp"))
    _assert_same_rows(out, ref_rows)


def test_threads_only_cluster_gives_the_same_rows(reference, tmp_path):
    path, _, ref_rows, _ = reference
    out = tmp_path / "out"
    assert quadsim_main(["sweep", str(path), "-o", str(out), "--scheduler", "threads", "--workers", "2", "-q"]) == 0
    _assert_same_rows(out, ref_rows)


def test_report_rebuilds_summary_and_figures_without_simulating(reference, tmp_path, capsys, monkeypatch):
    import shutil

    _, out, _, _ = reference
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "summary.json").unlink()
    shutil.rmtree(copy / "figures")
    import quadsim.sweep.montecarlo as mc

    monkeypatch.setattr(mc, "run_group", lambda *a, **k: pytest.fail("--report must not simulate"))
    assert quadsim_main(["sweep", "--report", str(copy)]) == 0
    assert json.loads((copy / "summary.json").read_text()) == json.loads((out / "summary.json").read_text())
    assert (copy / "figures" / "scatter.png").exists()


@pytest.mark.slow
def test_ten_thousand_run_sweep_on_the_local_cluster(tmp_path, capfd):
    path = write_sweep(tmp_path, n_draws=5000, duration=2.0)
    out = tmp_path / "out"
    start = time.perf_counter()
    assert quadsim_main(["sweep", str(path), "-o", str(out), "--workers", "2"]) == 0
    wall = time.perf_counter() - start
    assert len(_rows(out)) == 10_000
    err = capfd.readouterr().err
    assert "10000/10000" in err and "run/s" in err  # the progress bar
    print(f"10,000 runs (2 s flights) in {wall:.1f} s")

