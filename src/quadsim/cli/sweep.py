"""``quadsim sweep``: Monte Carlo and parameter studies on Dask.

Forms::

    quadsim sweep SWEEP.toml -o OUT [--scheduler ADDRESS] [--workers N] [--runs-per-task N] [-q]
    quadsim sweep SWEEP.toml -o OUT --resume      # complete an interrupted sweep
    quadsim sweep --resume OUT                    # the same, the sweep read from OUT/sweep.json
    quadsim sweep --report OUT                    # rebuild summary.json and figures from the dataset

Exit codes, with and without ``-q``: 0 the dataset is complete (every run exactly once; failed
runs are rows, not errors), 1 it is not (runs missing: resume with ``--resume``), 2 bad input or a
folder that cannot be used (one line on stderr; a busy folder, another sweep's folder, an
unreachable scheduler, a missing ``sweep`` extra), 130 interrupted (Ctrl-C: the parts written so
far are kept; resume with ``--resume``). Each part moved aside or duplicate dropped while the
dataset is checked is one ``quadsim: repaired:`` line on stderr.
"""

from __future__ import annotations

import sys
from pathlib import Path

from quadsim.cli import EXIT_INTERRUPTED, EXIT_OK, fail

EXIT_INCOMPLETE = 1  # the dataset misses or repeats runs


def register(subparsers) -> None:
    """Add ``sweep``."""
    p = subparsers.add_parser("sweep", help="Monte Carlo and parameter studies on Dask (Parquet rows per run)",
                              description="Run a sweep file (a base scenario and variations of its keys) on a "
                                          "local or remote Dask cluster; rows go to OUT/runs.parquet.")
    p.add_argument("sweep", metavar="SWEEP", nargs="?",
                   help="a sweep TOML file (with --resume or --report alone: the output folder)")
    p.add_argument("-o", "--out", metavar="OUT", help="output folder (default: out/NAME of the sweep file)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler (tcp://host:8786); 'threads' for a threads-only local "
                        "cluster; default: a local cluster of one process per core")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the cores)")
    p.add_argument("--runs-per-task", type=int, metavar="N", help="runs batched into one task (default: 50-500)")
    p.add_argument("--resume", action="store_true", help="complete the missing runs of an interrupted sweep in OUT")
    p.add_argument("--report", action="store_true", help="rebuild OUT/summary.json and figures from the dataset")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary line")
    p.set_defaults(handler=sweep_command)


def sweep_command(args) -> int:
    """Handler of ``quadsim sweep``; returns the exit code."""
    from quadsim.io.errors import ScenarioError
    from quadsim.io.outdir import OutputError, check_folder, default_folder
    from quadsim.sweep.spec import SweepError, load_sweep

    if args.workers is not None and args.workers < 1:
        return fail("--workers: must be >= 1")
    if args.runs_per_task is not None and args.runs_per_task < 1:
        return fail("--runs-per-task: must be >= 1")
    if args.report:
        out = Path(args.out or args.sweep or "")
        if not str(out) or not out.is_dir():
            return fail(f"--report: {out or 'OUT'}: not a folder (give the sweep's output folder)")
        from quadsim.sweep.report import write_report

        try:
            summary = write_report(out, on_repair=_repaired)
        except SweepError as exc:
            return fail(exc)
        except OSError as exc:
            return fail(f"--report: cannot write in {out}: {exc.strerror or exc}")
        if not args.quiet:
            print(f"report: {summary['n_rows']} of {summary['n_runs']} runs -> {out / 'summary.json'}, {out / 'figures'}")
        return _completeness(summary, out)
    if args.sweep is None:
        return fail("missing SWEEP (a sweep TOML file; see 'quadsim sweep --help')")
    sweep = None
    if args.resume and args.out is None:
        out = Path(args.sweep)
    else:
        try:
            sweep = load_sweep(args.sweep)
        except SweepError as exc:
            where = str(Path(args.sweep))
            return fail(exc if exc.key == where or exc.key.startswith(where) else f"{where}: {exc}")
        except ScenarioError as exc:
            return fail(exc)
        out = Path(args.out) if args.out else default_folder(sweep.spec.name, Path(args.sweep).stem)
    try:  # a file, a parent that is a file or cannot be created: one line, nothing written
        check_folder(out, "-o" if args.out or sweep is not None else "OUT")
    except OutputError as exc:
        return fail(exc)
    return _run(sweep, out, args)


def _run(sweep, out: Path, args) -> int:
    from quadsim.sweep.runner import run_sweep
    from quadsim.sweep.spec import SweepError

    bar = None
    planning = None
    state = {"failed": 0}

    def on_plan(submitted: int, total: int) -> None:
        nonlocal planning
        if args.quiet:
            return
        if planning is None:
            from tqdm import tqdm

            planning = tqdm(total=total, unit="task", desc="planning", file=sys.stderr, delay=1.0,
                            dynamic_ncols=True)
        planning.update(submitted - planning.n)
        if submitted >= total:
            planning.close()

    def on_start(info) -> None:
        nonlocal bar
        if args.quiet:
            return
        print(f"sweep: {info['n_todo']} of {info['n_total']} runs to do ({info['n_before']} already in {out}), "
              f"{info['n_tasks']} tasks of up to {info['runs_per_task']} runs on {info['where']}", file=sys.stderr)
        from tqdm import tqdm

        bar = tqdm(total=info["n_todo"], unit="run", desc="sweep", file=sys.stderr, smoothing=0.1,
                   dynamic_ncols=True, postfix="failed 0")

    def on_progress(n: int, failed: int) -> None:
        state["failed"] += failed
        if bar is not None:
            bar.set_postfix_str(f"failed {state['failed']}", refresh=False)
            bar.update(n)
            if bar.n >= bar.total:
                bar.close()  # before the summary and figures are written

    try:
        outcome = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                            runs_per_task=args.runs_per_task, on_start=on_start, on_progress=on_progress,
                            on_repair=_repaired, on_plan=on_plan)
    except SweepError as exc:
        return fail(exc)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        return _interrupted(out)
    except OSError as exc:
        return fail(f"-o: cannot write {out}: {exc.strerror or exc}")
    finally:
        for b in (planning, bar):
            if b is not None:
                b.close()
    s = outcome.summary
    if args.quiet:
        return _completeness(s, out)
    counts = ", ".join(f"{v} {k}" for k, v in s.get("status_counts", {}).items())
    if outcome.already_complete:
        print(f"sweep: {out} is already complete ({outcome.n_total} runs: {counts}); nothing recomputed")
    else:
        rate = outcome.n_computed / outcome.wall_s if outcome.wall_s > 0 else float("nan")
        print(f"sweep: {outcome.n_computed} runs in {outcome.wall_s:.1f} s ({rate:.0f} runs/s); "
              f"{s['n_rows']} of {outcome.n_total} rows ({counts}) -> {out}")
    return _completeness(s, out)


def _completeness(summary: dict, out: Path) -> int:
    """:data:`EXIT_OK` for a complete dataset, else the line saying what is wrong and :data:`EXIT_INCOMPLETE`."""
    if summary.get("complete", False):
        return EXIT_OK
    print(f"quadsim: sweep incomplete: {summary.get('missing', '?')} runs missing, "
          f"{summary.get('duplicated', '?')} duplicated in {out}; complete it with 'quadsim sweep --resume {out}'",
          file=sys.stderr)
    return EXIT_INCOMPLETE


def _repaired(message: str) -> None:
    print(f"quadsim: repaired: {message}", file=sys.stderr)


def _interrupted(out: Path) -> int:
    from quadsim.sweep import dataset

    try:
        n = len(dataset.done_run_ids(out))
        meta = dataset.read_sweep_json(out) or {}
        total = meta.get("n_runs", "?")
    except Exception:  # noqa: BLE001 - the message matters more than the count
        n, total = "?", "?"
    print(f"quadsim: sweep interrupted: {n} of {total} runs are kept in {out / dataset.RUNS_DIR}; "
          f"complete them with 'quadsim sweep --resume {out}'", file=sys.stderr)
    return EXIT_INTERRUPTED
