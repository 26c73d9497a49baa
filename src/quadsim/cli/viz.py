"""``quadsim report OUT`` (one HTML page per run) and ``quadsim view OUT [OUT ...]`` (3D replay)."""

from __future__ import annotations

import threading
from pathlib import Path

from quadsim.cli import EXIT_OK, fail


def register(subparsers) -> None:
    """Add ``report`` and ``view``."""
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
    from quadsim.io.outdir import OutputError, check_file
    from quadsim.io.results import RunFileError, read_results
    from quadsim.viz.report import write_report, write_report_file

    try:
        if args.output:
            check_file(args.output, "-o")  # before reading the run: a bad target is refused at once
            path = write_report_file(read_results(args.out), args.output)
        else:  # into the run folder, holding its lock (not while a 'quadsim fly' replaces it)
            path = write_report(args.out)
    except RunFileError as exc:
        return fail(f"{exc.what}: {exc.reason}")
    except OutputError as exc:
        return fail(exc)
    except OSError as exc:
        return fail(f"{'-o' if args.output else 'OUT'}: cannot write: {exc.strerror or exc} (nothing written)")
    print(f"wrote {path}")
    return EXIT_OK


def view_command(args, stop: threading.Event | None = None) -> int:
    """``quadsim view OUT [OUT ...] [--port N] [--no-browser] [--export FILE.html]``.

    Serves until Ctrl-C (or until ``stop`` is set, for tests); with ``--export`` writes the
    standalone file and returns. 0 on success, 2 on bad input (unreadable run folder, port in
    use or out of range).
    """
    from quadsim.io.outdir import OutputError, check_file
    from quadsim.io.results import RunFileError, read_results
    from quadsim.viz.replay import ReplayServer, export_replay

    try:
        if args.export:
            check_file(args.export, "--export")  # before reading the runs
        runs = [read_results(o) for o in args.outs]
        if args.export:
            target = Path(args.export)
            try:
                export_replay(runs, target)
            except OSError as exc:
                return fail(f"--export: cannot write {target}: {exc.strerror or exc} (nothing written)")
            print(f"wrote {target}")
            return EXIT_OK
        if not 0 <= args.port <= 65535:
            return fail(f"--port: {args.port} is not in 0..65535")
        try:
            server = ReplayServer(runs, port=args.port)
        except OSError as exc:
            return fail(f"--port: {args.port}: {exc.strerror or exc}")
    except RunFileError as exc:
        return fail(f"{exc.what}: {exc.reason}")
    except OutputError as exc:
        return fail(exc)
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
