"""Errors and warnings of the flight-log readers: one line naming the file, channel and time span."""

from __future__ import annotations

from pathlib import Path

from quadsim.io.errors import one_line


def span(t0: float, t1: float) -> str:
    """A time span [s] as the readers print it."""
    return f"t = {t0:.3f}-{t1:.3f} s"


class FlightLogError(ValueError):
    """A log that cannot be read as asked. ``str(error)`` is ``"<file>: <channel>: <reason>"``.

    ``FlightLogError(path, channel, reason)``; a single argument is taken as the whole message.
    """

    def __init__(self, path: str | Path, channel: str | None = None, reason: str | None = None) -> None:
        if channel is None and reason is None:
            self.path, self.channel, self.reason = "", "", str(path)
            super().__init__(one_line(str(path)))
            return
        self.path, self.channel, self.reason = str(path), channel or "", reason or ""
        parts = [one_line(p) for p in (Path(path).name, channel, reason) if p]
        super().__init__(": ".join(parts))


class FlightLogWarning(UserWarning):
    """A recoverable problem in a log (gap, dead channel, NaNs, dropped samples)."""


def warn(path: str | Path, channel: str, reason: str) -> None:
    """Issue one :class:`FlightLogWarning` line ``"<file>: <channel>: <reason>"``."""
    import warnings

    text = ": ".join(one_line(p) for p in (Path(path).name, channel, reason) if p)
    warnings.warn(text, FlightLogWarning, stacklevel=3)
