"""``quadsim compare``: one closed-loop scenario flown by each built-in controller (one figure, one table)."""

from __future__ import annotations

import sys
from pathlib import Path

from quadsim.cli import EXIT_OK, fail
from quadsim.cli.fly import COMPILING

CONTROLLERS = ("pid", "lqr", "geometric")


def register(subparsers) -> None:
    """Add ``compare``."""
    p = subparsers.add_parser("compare", help="fly one closed-loop scenario with each built-in controller: one figure, one table")
    p.add_argument("scenario", help="a closed-loop scenario TOML file or built-in name (e.g. compare-figure8)")
    p.add_argument("-o", "--out", help="output folder, replaced as a whole (default: out/compare-NAME)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (repeatable)")
    p.add_argument("--controllers", default="pid,lqr,geometric", help="comma-separated (default: pid,lqr,geometric)")
    p.set_defaults(handler=compare_command)


def compare_command(args) -> int:
    """``quadsim compare SCENARIO [-o OUT] [--set K=V ...] [--controllers pid,lqr,geometric]``."""
    from quadsim.io.errors import ScenarioError
    from quadsim.io.scenario import load_scenario

    kinds = tuple(k.strip() for k in args.controllers.split(",") if k.strip())
    bad = [k for k in kinds if k not in CONTROLLERS]
    if bad or not kinds:
        return fail(f"--controllers: unknown controller '{(bad or [''])[0]}' ({', '.join(CONTROLLERS)})")
    try:
        scenario = load_scenario(args.scenario, args.overrides)
        if not scenario.closed_loop:
            raise ScenarioError("controller", "missing: compare needs a closed-loop scenario ([controller], [reference])")
    except ScenarioError as exc:
        return fail(exc)
    from quadsim.io.outdir import OutputError, default_folder
    from quadsim.viz.compare import compare_controllers

    out = Path(args.out) if args.out else default_folder(scenario.name, Path(args.scenario).stem,
                                                         prefix="compare-")
    def say(line: str) -> None:
        print(f"quadsim compare: {line}", file=sys.stderr, flush=True)

    notice = [False]

    def compiling(active: bool) -> None:  # once per command, as the fly bar's notice
        if active and not notice[0]:
            notice[0] = True
            say(COMPILING)

    try:
        done = compare_controllers(args.scenario, out, kinds=kinds, overrides=args.overrides, progress=say,
                                   compiling=compiling)
    except (ScenarioError, OutputError) as exc:
        return fail(exc)
    except OSError as exc:
        return fail(f"-o: cannot write {out}: {exc.strerror or exc} (nothing written; {out} left as it was)")
    print(done["markdown"].read_text(), end="")
    print(f"-> {done['figure']}, {done['markdown']}, {done['csv']}")
    return EXIT_OK
