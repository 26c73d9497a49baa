"""Sweep throughput: runs per second against the worker count, processes against threads.

    .venv/bin/python scripts/bench_sweep.py [--runs 4000] [--duration 2.0] [--base p000-hover]
                                            [--workers 1,2] [--runs-per-task N] [--exact] [--json FILE]

The same sweep (mass ~ U(0.55, 0.75) kg, roll ~ N(0, 0.1) rad, a 2 s flight of the base) runs
in a fresh output folder for each configuration: in-process without Dask (``run_task`` over
all runs in this process: the floor of the per-run cost), a local cluster of 1, 2, ... worker
processes, and a threads-only local cluster (``LocalCluster(processes=False)``, one process,
N threads). ``runs/s`` counts from the first task submitted to the last part written (the
sweep itself); ``wall`` adds cluster start, the summary and the figures. A closed-loop base
(``--base figure8-geometric``) measures the closed-loop sweep: on the logged batch, or with
``--exact`` every run through ``quadsim.simulate``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

def _sweep_file(folder: Path, base: str, runs: int, duration: float, exact: bool = False) -> Path:
    from quadsim.benchmark import sweep_text

    path = folder / "bench.toml"
    path.write_text(sweep_text(base, runs, duration, exact))
    return path


def _in_process(sweep) -> dict:
    from quadsim.sweep import SweepTask, run_task

    start = time.perf_counter()
    result = run_task(SweepTask(task_id=0, sweep=sweep, run_ids=tuple(range(sweep.n_total)), numba_threads=1))
    wall = time.perf_counter() - start
    return {"config": "in-process, no Dask (1 core)", "workers": 1, "runs": len(result.rows),
            "sweep_s": wall, "wall_s": wall}


def _on_cluster(sweep, folder: Path, scheduler: str, workers: int, runs_per_task: int | None) -> dict:
    from quadsim.sweep import run_sweep

    out = folder / f"out-{scheduler}-{workers}"
    shutil.rmtree(out, ignore_errors=True)
    marks = {}

    def on_start(info):
        marks["start"] = time.perf_counter()
        marks["tasks"] = info["n_tasks"]

    def on_progress(n, failed):
        marks["end"] = time.perf_counter()

    start = time.perf_counter()
    outcome = run_sweep(sweep, out, scheduler=scheduler, workers=workers, runs_per_task=runs_per_task,
                        on_start=on_start, on_progress=on_progress)
    wall = time.perf_counter() - start
    kind = "processes" if scheduler == "processes" else "threads-only (processes=False)"
    return {"config": f"LocalCluster {kind}, {workers} {'workers' if kind == 'processes' else 'threads'}",
            "workers": workers, "runs": outcome.n_computed, "tasks": marks.get("tasks"),
            "sweep_s": marks["end"] - marks["start"], "wall_s": wall}


def format_table(rows: list[dict]) -> str:
    ref = next((r for r in rows if r["config"].startswith("LocalCluster processes, 1 ")), rows[0])
    ref_rate = ref["runs"] / ref["sweep_s"]
    lines = [f"{'configuration':56s} {'runs':>6s} {'tasks':>5s} {'sweep s':>8s} {'runs/s':>8s} {'vs 1 proc':>9s} "
             f"{'wall s':>7s}"]
    for r in rows:
        rate = r["runs"] / r["sweep_s"]
        lines.append(f"{r['config']:56s} {r['runs']:6d} {str(r.get('tasks') or '-'):>5s} {r['sweep_s']:8.2f} "
                     f"{rate:8.0f} {rate / ref_rate:8.2f}x {r['wall_s']:7.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=4000)
    p.add_argument("--duration", type=float, default=2.0, help="flight duration [s]")
    p.add_argument("--base", default="p000-hover", help="base scenario (path or built-in name)")
    p.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    p.add_argument("--runs-per-task", type=int, default=None)
    p.add_argument("--exact", action="store_true", help="exact = true: every run through quadsim.simulate")
    p.add_argument("--json", metavar="FILE")
    args = p.parse_args(argv)
    from quadsim.sweep import load_sweep

    counts = [int(w) for w in args.workers.split(",")]
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        folder = Path(tmp)
        sweep = load_sweep(_sweep_file(folder, args.base, args.runs, args.duration, args.exact))
        rows = [_in_process(sweep)]
        print(f"[bench] in-process: {rows[-1]['sweep_s']:.2f} s", file=sys.stderr)
        for w in counts:
            rows.append(_on_cluster(sweep, folder, "processes", w, args.runs_per_task))
            print(f"[bench] {rows[-1]['config']}: {rows[-1]['sweep_s']:.2f} s", file=sys.stderr)
        rows.append(_on_cluster(sweep, folder, "threads", max(counts), args.runs_per_task))
        print(f"[bench] {rows[-1]['config']}: {rows[-1]['sweep_s']:.2f} s", file=sys.stderr)
    print(f"{args.runs} runs of {args.base}, {args.duration:g} s flights{', exact' if args.exact else ''}, "
          f"on {os.cpu_count()} cores")
    print(format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
