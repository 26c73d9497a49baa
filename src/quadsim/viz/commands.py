"""CLI subcommands of the viz layer: ``quadsim report OUT`` and ``quadsim view OUT [OUT ...]``.

The lead's ``cli.py`` calls :func:`register` with its subparsers object, and
:func:`add_fly_arguments` / :func:`after_fly` for ``quadsim fly ... --report --figures FMT``.
Handlers return exit codes; bad input is one line on stderr,
``quadsim: error: <what>: <reason>``, exit 2, no traceback.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

from quadsim.viz.plots import FIGURE_FORMATS

EXIT_OK, EXIT_INPUT = 0, 2


def _error(what: str, reason: str) -> int:
    print(f"quadsim: error: {what}: {reason}", file=sys.stderr)
    return EXIT_INPUT


def register(subparsers) -> None:
    """Add the ``report`` and ``view`` subcommands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned. Each subparser gets
        ``set_defaults(handler=...)``: call ``args.handler(args)`` to run it (returns the exit code).
    """
    rep = subparsers.add_parser("report", help="write OUT/report.html: one self-contained page with every plot",
                                description="Write OUT/report.html for a run folder written by 'quadsim fly -o OUT': "
                                            "status, metrics, interactive plots, 3D path and scenario; "
                                            "opens offline.")
    rep.add_argument("out", metavar="OUT", help="a run folder (written by 'quadsim fly -o OUT')")
    rep.add_argument("-o", "--output", metavar="FILE.html", help="write here instead of OUT/report.html")
    rep.set_defaults(handler=report_command)

    view = subparsers.add_parser("view", help="replay runs in 3D in the browser (local server, or --export)",
                                 description="Replay one or more run folders in 3D: served on 127.0.0.1 "
                                             "until Ctrl-C, or written as one standalone HTML file with --export.")
    view.add_argument("outs", metavar="OUT", nargs="+", help="run folders (several are overlaid or side by side)")
    view.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1 (default: a free one)")
    view.add_argument("--no-browser", action="store_true", help="do not open a browser, only serve")
    view.add_argument("--export", metavar="FILE.html", help="write a standalone replay file and exit (no server)")
    view.set_defaults(handler=view_command)


def report_command(args) -> int:
    """``quadsim report OUT [-o FILE.html]``: write the report; 0, or 2 on bad input."""
    from quadsim.viz.report import report_html, write_report
    from quadsim.io.results import RunFileError, read_results

    try:
        run = read_results(args.out)
    except RunFileError as exc:
        return _error(exc.what, exc.reason)
    if getattr(args, "output", None):
        path = Path(args.output)
        if path.is_dir():
            return _error("-o", f"{path} is a folder; give a file name")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(report_html(run), encoding="utf-8")
    else:
        path = write_report(run)
    print(f"wrote {path}")
    return EXIT_OK


def view_command(args, stop: threading.Event | None = None) -> int:
    """``quadsim view OUT [OUT ...] [--port N] [--no-browser] [--export FILE.html]``.

    Serves until Ctrl-C (or until ``stop`` is set, for tests); with ``--export`` writes the
    standalone file and returns. 0 on success, 2 on bad input (unreadable run folder, port in
    use or out of range).
    """
    from quadsim.viz.replay import ReplayServer, export_replay
    from quadsim.io.results import RunFileError, read_results

    try:
        runs = [read_results(o) for o in args.outs]
        if args.export:
            target = Path(args.export)
            if target.is_dir():
                return _error("--export", f"{target} is a folder; give a file name")
            export_replay(runs, target)
            print(f"wrote {target}")
            return EXIT_OK
        if not 0 <= args.port <= 65535:
            return _error("--port", f"{args.port} is not in 0..65535")
        try:
            server = ReplayServer(runs, port=args.port)
        except OSError as exc:
            return _error("--port", f"{args.port}: {exc.strerror or exc}")
    except RunFileError as exc:
        return _error(exc.what, exc.reason)
    server.start()
    print(f"serving at {server.url.rstrip('/')} (Ctrl-C to stop)", flush=True)
    try:
        if not args.no_browser:
            import webbrowser

            webbrowser.open(server.url)
        waiter = stop or threading.Event()
        while not waiter.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return EXIT_OK


def add_fly_arguments(fly_parser) -> None:
    """Add ``--report`` and ``--figures {png,pdf,svg}`` to the ``fly`` subparser.

    Parameters
    ----------
    fly_parser : argparse.ArgumentParser
        The ``fly`` subcommand's parser.
    """
    fly_parser.add_argument("--report", action="store_true", help="also write OUT/report.html")
    fly_parser.add_argument("--figures", choices=FIGURE_FORMATS, default="png",
                            help="format of the static figures (default: png; pdf and svg are vector)")


def after_fly(result, out) -> Path:
    """Write ``OUT/report.html`` after ``quadsim fly --report`` wrote the run's files.

    Parameters
    ----------
    result : SimResult
        The flight just simulated (no need to read the files back).
    out : str or Path
        The run folder.

    Returns
    -------
    Path
        The report file.
    """
    from quadsim.viz.report import write_report

    return write_report(result, out)


def _main(argv: list[str] | None = None) -> int:
    """``python -m quadsim.viz.commands report|view ...`` (the same handlers, without cli.py)."""
    import argparse

    parser = argparse.ArgumentParser(prog="quadsim")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(_main())
