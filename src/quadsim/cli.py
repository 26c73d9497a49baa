"""The ``quadsim`` command line: thin shells over the library.

Exit codes: 0 success, 2 bad input (one line on stderr naming the key and the reason, nothing
written), 3 the run stopped early (diverged or singular; rows so far are kept), 4 a closed-loop run
violated a limit of its ``[limits]`` table (files written), 1 internal error.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_STOPPED, EXIT_LIMITS = 0, 1, 2, 3, 4


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse prints usage + message)
        self.exit(EXIT_INPUT, f"quadsim: error: {message} (see 'quadsim {self.prog.split()[-1]} --help')\n"
                  if " " in self.prog else f"quadsim: error: {message} (see 'quadsim --help')\n")


def _parser() -> argparse.ArgumentParser:
    from quadsim._version import __version__

    p = _Parser(prog="quadsim", description="Quadrotor modeling, simulation and analysis.")
    p.add_argument("--version", action="version", version=f"quadsim {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    fly = sub.add_parser("fly", help="simulate a scenario and write trajectory, summary and figures")
    fly.add_argument("scenario", help="a scenario TOML file or a built-in name (see 'quadsim examples')")
    fly.add_argument("-o", "--out", help="output folder (default: out/NAME)")
    fly.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario key, e.g. --set vehicle.mass=0.7 (repeatable)")
    fly.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    fly.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary on stdout")
    from quadsim.viz.commands import add_fly_arguments
    from quadsim.viz.commands import register as register_viz

    add_fly_arguments(fly)
    sub.add_parser("examples", help="list the built-in scenarios")
    register_viz(sub)
    from quadsim.analysis.commands import register as register_analysis

    register_analysis(sub)
    from quadsim.sweep.commands import register as register_sweep

    register_sweep(sub)
    from quadsim.cli_ident import register as register_ident  # identify, validate (issue 12)

    register_ident(sub)
    cmp_ = sub.add_parser("compare", help="fly one closed-loop scenario with each built-in controller: one figure, one table")
    cmp_.add_argument("scenario", help="a closed-loop scenario TOML file or built-in name (e.g. compare-figure8)")
    cmp_.add_argument("-o", "--out", help="output folder (default: out/compare-NAME)")
    cmp_.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                      help="override a scenario key (repeatable)")
    cmp_.add_argument("--controllers", default="pid,lqr,geometric", help="comma-separated (default: pid,lqr,geometric)")
    bench = sub.add_parser("bench", help="measure simulation speed against a C reference (and RotorPy if installed)")
    bench.add_argument("--quick", action="store_true", help="smaller cases (about a minute)")
    bench.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    return p


def _progress_bar(duration: float, quiet: bool):
    if quiet:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=duration, unit="s", unit_scale=False, desc="simulating", file=sys.stderr, delay=1.0,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} s sim [{elapsed}<{remaining}]")

    def update(t: float) -> None:
        step = min(t, duration) - bar.n
        if step > 0:
            bar.update(step)

    return update, bar.close


def _fly(args) -> int:
    from quadsim.io.errors import ScenarioError
    from quadsim.io.scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario, args.overrides)
    except ScenarioError as exc:
        print(f"quadsim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    from quadsim.io.results import write_results
    from quadsim.run import simulate

    out = Path(args.out) if args.out else Path("out") / (scenario.name or Path(args.scenario).stem)
    if out.exists() and not out.is_dir():
        print(f"quadsim: error: -o: {out} exists and is not a folder", file=sys.stderr)
        return EXIT_INPUT
    try:
        update, close = _progress_bar(scenario.simulation.duration, args.quiet)
        try:
            result = simulate(scenario, progress=update)
        finally:
            close()
    except ScenarioError as exc:
        print(f"quadsim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    try:
        write_results(result, out, figures=not args.no_figures, figure_format=args.figures)
        if args.report:
            from quadsim.viz.commands import after_fly

            after_fly(result, out)
    except OSError as exc:
        print(f"quadsim: error: -o: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_INPUT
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


def _examples() -> int:
    from quadsim.io.scenario import builtin_names, load_scenario

    for name in builtin_names():
        s = load_scenario(name)
        print(f"{name:18s} {s.description or ''}")
    return EXIT_OK


def _compare(args) -> int:
    from quadsim.io.errors import ScenarioError
    from quadsim.io.scenario import load_scenario

    kinds = tuple(k.strip() for k in args.controllers.split(",") if k.strip())
    bad = [k for k in kinds if k not in ("pid", "lqr", "geometric")]
    if bad or not kinds:
        print(f"quadsim: error: --controllers: unknown controller '{(bad or [''])[0]}' (pid, lqr, geometric)", file=sys.stderr)
        return EXIT_INPUT
    try:
        scenario = load_scenario(args.scenario, args.overrides)
        if not scenario.closed_loop:
            raise ScenarioError("controller", "missing: compare needs a closed-loop scenario ([controller], [reference])")
    except ScenarioError as exc:
        print(f"quadsim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    from quadsim.sim.fly_closed import compare_controllers

    out = Path(args.out) if args.out else Path("out") / f"compare-{scenario.name or Path(args.scenario).stem}"
    try:
        done = compare_controllers(args.scenario, out, kinds=kinds, overrides=args.overrides)
    except ScenarioError as exc:
        print(f"quadsim: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    print(done["markdown"].read_text(), end="")
    print(f"-> {done['figure']}, {done['markdown']}, {done['csv']}")
    return EXIT_OK


def _bench(args) -> int:
    import json

    from quadsim.benchmark import format_table, rows_as_json, run

    rows = run(quick=args.quick, progress=lambda what: print(f"[bench] {what}", file=sys.stderr, flush=True))
    print(format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows_as_json(rows), indent=2) + "\n")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``quadsim`` console script."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "fly":
            return _fly(args)
        if args.command == "examples":
            return _examples()
        if args.command == "bench":
            return _bench(args)
        if args.command == "compare":
            return _compare(args)
        if getattr(args, "handler", None) is not None:
            return args.handler(args)
        _parser().print_help()
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("quadsim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `quadsim examples | head`
        sys.stderr.close()
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - last resort: one line, no traceback
        if os.environ.get("QUADSIM_DEBUG"):
            raise
        print(f"quadsim: internal error: {type(exc).__name__}: {exc} (set QUADSIM_DEBUG=1 for a traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
