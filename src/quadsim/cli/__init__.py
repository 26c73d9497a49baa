"""The ``quadsim`` command line: argument parsing and dispatch, nothing else.

Each command group has its module (:mod:`~quadsim.cli.fly`, :mod:`~quadsim.cli.viz`,
:mod:`~quadsim.cli.analysis`, :mod:`~quadsim.cli.sweep`, :mod:`~quadsim.cli.compare`,
:mod:`~quadsim.cli.bench`, :mod:`~quadsim.cli.ident`) with a ``register(subparsers)`` that adds its subcommands; each parsed
namespace carries its handler in ``args.handler`` (``handler(args) -> exit code``). The work is
done by the library layers (``run``, ``io``, ``analysis``, ``viz``, ``sweep``, ``benchmark``);
nothing below ``cli`` imports it.

Exit codes: 0 success, 2 bad input (one line on stderr naming the key and the reason, nothing
written), 3 the run stopped early (diverged or singular; rows so far are kept), 4 a closed-loop run
violated a limit of its ``[limits]`` table (files written), 1 internal error, 130 interrupted
(Ctrl-C or SIGTERM; an output being written is left as it was, see :mod:`quadsim.io.outdir`).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_STOPPED, EXIT_LIMITS = 0, 1, 2, 3, 4
EXIT_INTERRUPTED = 130


class InputError(ValueError):
    """A bad command-line value: ``key`` (the option) and ``reason``; printed as one error line."""

    def __init__(self, key: str, reason: str) -> None:
        self.key, self.reason = key, reason
        super().__init__(f"{key}: {reason}")


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit 2."""

    def error(self, message: str) -> None:  # one line, exit 2 (argparse prints usage + message)
        self.exit(EXIT_INPUT, f"quadsim: error: {message} (see 'quadsim {self.prog.split()[-1]} --help')\n"
                  if " " in self.prog else f"quadsim: error: {message} (see 'quadsim --help')\n")


def fail(message: object) -> int:
    """Print ``quadsim: error: MESSAGE`` on stderr; returns :data:`EXIT_INPUT`."""
    print(f"quadsim: error: {message}", file=sys.stderr)
    return EXIT_INPUT


def build_parser() -> argparse.ArgumentParser:
    """The ``quadsim`` parser with every subcommand (in the order ``quadsim --help`` lists them)."""
    from quadsim._version import __version__
    from quadsim.cli import analysis, bench, compare, fly, ident, sweep, viz

    p = Parser(prog="quadsim", description="Quadrotor modeling, simulation and analysis.")
    p.add_argument("--version", action="version", version=f"quadsim {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for group in (fly, viz, analysis, sweep, compare, bench, ident):
        group.register(sub)
    return p


def interrupted(exc: BaseException) -> bool:
    """True if ``exc`` is, or was caused by, a KeyboardInterrupt (Ctrl-C or SIGTERM).

    Python wraps an exception raised while a class is created (``__set_name__``, as matplotlib's
    import does) in a RuntimeError; the interrupt is then its cause.
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _on_sigterm(signum, frame) -> None:
    raise KeyboardInterrupt


def _terminate_as_interrupt() -> None:
    """SIGTERM (``kill``, a CI timeout) unwinds like Ctrl-C: staged outputs are rolled back, exit 130."""
    try:
        if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
            signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (main() called from a thread): leave it
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``quadsim`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _terminate_as_interrupt()
    try:
        if getattr(args, "handler", None) is not None:
            return args.handler(args)
        parser.print_help()
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("quadsim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `quadsim examples | head`
        sys.stderr.close()
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - last resort: one line, no traceback
        if interrupted(exc):  # Ctrl-C / SIGTERM wrapped by library code (e.g. a class body being imported)
            print("quadsim: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        if os.environ.get("QUADSIM_DEBUG"):
            raise
        print(f"quadsim: internal error: {type(exc).__name__}: {exc} (set QUADSIM_DEBUG=1 for a traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL
