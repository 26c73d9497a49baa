"""``quadsim fly`` (simulate a scenario, write its files) and ``quadsim examples`` (list the built-ins)."""

from __future__ import annotations

import sys
from pathlib import Path

from quadsim.cli import EXIT_INTERRUPTED, EXIT_LIMITS, EXIT_OK, EXIT_STOPPED, fail
from quadsim.viz.plots import FIGURE_FORMATS


def register(subparsers) -> None:
    """Add ``fly`` and ``examples``."""
    fly = subparsers.add_parser("fly", help="simulate a scenario and write trajectory, summary and figures")
    fly.add_argument("scenario", help="a scenario TOML file or a built-in name (see 'quadsim examples')")
    fly.add_argument("-o", "--out", help="output folder, replaced as a whole when the run is written "
                                          "(default: out/NAME, NAME made a safe file name)")
    fly.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario key, e.g. --set vehicle.mass=0.7 (repeatable)")
    fly.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    fly.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary on stdout")
    fly.add_argument("--report", action="store_true", help="also write OUT/report.html")
    fly.add_argument("--figures", choices=FIGURE_FORMATS, default="png",
                     help="format of the static figures (default: png; pdf and svg are vector)")
    fly.set_defaults(handler=fly_command)
    subparsers.add_parser("examples", help="list the built-in scenarios").set_defaults(handler=examples_command)


#: What the bar says while Numba compiles the run's kernels (a first run on an empty cache).
COMPILING = "compiling the flight kernels (once; cached for later runs)"
SIMULATING = "simulating"


def _progress_bar(duration: float, quiet: bool):
    """``(update(t), compiling(active), close())`` of the run's bar on stderr (all no-ops with ``quiet``).

    The bar appears once the run has taken a second, or at once while Numba compiles, saying so.
    """
    if quiet:
        return None, None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=duration, unit="s", unit_scale=False, desc=SIMULATING, file=sys.stderr, delay=1.0,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} s sim [{elapsed}<{remaining}]")

    notice = [False]  # the compile notice is what the bar shows now

    def update(t: float) -> None:
        step = min(t, duration) - bar.n
        if step > 0:
            notice[0] = False
            bar.update(step)

    def compiling(active: bool) -> None:
        # shown at once, whatever the bar's delay, and once for a series of compilations (no
        # redraw per kernel); "simulating" comes back with the next update of the bar
        bar.set_description_str(COMPILING if active else SIMULATING, refresh=False)
        if active and not notice[0]:
            notice[0] = True
            bar.refresh()

    return update, compiling, bar.close


def _writing_bar(quiet: bool):
    """``(update(fraction), close())`` of the bar of the result files' writing (shown after 1 s)."""
    if quiet:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=1.0, desc="writing the result files", file=sys.stderr, delay=1.0,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]")

    def update(fraction: float) -> None:
        step = min(fraction, 1.0) - bar.n
        if step > 0:
            bar.update(step)

    return update, bar.close


def fly_command(args) -> int:
    """``quadsim fly SCENARIO [-o OUT] [--set K=V ...] [--no-figures] [-q] [--report] [--figures FMT]``."""
    from quadsim.io.errors import ScenarioError
    from quadsim.io.scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario, args.overrides)
    except ScenarioError as exc:
        return fail(exc)
    from quadsim.io.outdir import OutputError, default_folder, staged_output
    from quadsim.io.results import write_result_files
    from quadsim.run import simulate
    from quadsim.viz.plots import FigureWorkers, start_figure_workers, write_figures

    out = Path(args.out) if args.out else default_folder(scenario.name, Path(args.scenario).stem)
    try:
        # figure workers forked first (before the lock and any thread): they import matplotlib
        # while this process compiles and simulates; on an error they are killed at the end
        with start_figure_workers() if not args.no_figures else FigureWorkers(0) as workers:
            # the folder is a transaction: staged beside OUT, committed after the last file; the
            # lock is taken before the run, so a second writer of OUT is refused at once
            with staged_output(out) as stage:
                update, compiling, close = _progress_bar(scenario.simulation.duration, args.quiet)
                try:
                    result = simulate(scenario, progress=update, compiling=compiling)
                finally:
                    close()
                update, close = _writing_bar(args.quiet)
                try:
                    write_result_files(result, stage, progress=update)
                finally:
                    close()
                if not args.no_figures:
                    write_figures(result, stage / "figures", fmt=args.figures, workers=workers)
                workers.close()  # inside the transaction: after the commit nothing is left to interrupt
                if args.report:
                    from quadsim.viz.report import REPORT_NAME, report_html

                    (stage / REPORT_NAME).write_text(report_html(result), encoding="utf-8")
    except (ScenarioError, OutputError) as exc:
        return fail(exc)
    except OSError as exc:
        return fail(f"-o: cannot write {out}: {exc.strerror or exc} (nothing written; {out} left as it was)")
    except KeyboardInterrupt:
        print(f"quadsim: interrupted ({out} left as it was)", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not args.quiet:
        f = result.final_state()
        print(f"{result.status.label}: t = {f['t']:.6g} s, position ({f['x']:.6g}, {f['y']:.6g}, {f['z']:.6g}) m "
              f"[{result.frame}], {result.steps} steps in {result.wall_time_s:.3g} s -> {out}")
        for key in ("rms_position_error", "max_position_error", "max_tilt_deg"):
            if key in result.metrics:
                print(f"  {key} = {result.metrics[key]:.4g}")
    if not result.completed:
        print(f"quadsim: run {result.status.label}: {result.reason} (rows so far kept in {out})", file=sys.stderr)
        return EXIT_STOPPED
    if result.violations:
        for line in result.violations:
            print(f"quadsim: limit violated: {line}", file=sys.stderr)
        return EXIT_LIMITS
    return EXIT_OK


def examples_command(args) -> int:
    """``quadsim examples``: one line per built-in scenario, name and description."""
    from quadsim.io.scenario import builtin_names, load_scenario

    for name in builtin_names():
        s = load_scenario(name)
        print(f"{name:18s} {s.description or ''}")
    return EXIT_OK
