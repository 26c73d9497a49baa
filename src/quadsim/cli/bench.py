"""``quadsim bench``: simulation speed on this machine against a C reference (and RotorPy if installed)."""

from __future__ import annotations

import sys

from quadsim.cli import EXIT_OK


def register(subparsers) -> None:
    """Add ``bench``."""
    p = subparsers.add_parser("bench", help="measure simulation speed against a C reference (and RotorPy if installed)")
    p.add_argument("--quick", action="store_true", help="smaller cases (about a minute)")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    p.set_defaults(handler=bench_command)


def bench_command(args) -> int:
    """``quadsim bench [--quick] [--json FILE]``: the table on stdout, progress on stderr."""
    from quadsim.benchmark import format_table, run, write_json

    rows = run(quick=args.quick, progress=lambda what: print(f"[bench] {what}", file=sys.stderr, flush=True))
    print(format_table(rows))
    if args.json:
        write_json(rows, args.json)
    return EXIT_OK
