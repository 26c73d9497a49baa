"""``read_flight``: one entry point for every supported log, chosen by content, then extension."""

from __future__ import annotations

import inspect
from pathlib import Path

from quadsim.flightlog.crazyflie import MAGIC as CRAZYFLIE_MAGIC
from quadsim.flightlog.crazyflie import read_crazyflie_sd
from quadsim.flightlog.csvlog import read_csv
from quadsim.flightlog.data import FlightData
from quadsim.flightlog.errors import FlightLogError
from quadsim.flightlog.ulog import MAGIC as ULOG_MAGIC
from quadsim.flightlog.ulog import read_ulog

FORMATS = "Crazyflie micro-SD log, PX4 ULog (.ulg) or quadsim CSV layout (.csv)"


def log_format(path: str | Path) -> str:
    """``"crazyflie-sd"``, ``"px4-ulog"`` or ``"csv"`` for the log at ``path`` (or FlightLogError)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError as e:
        raise FlightLogError(path, "", f"cannot read: {e.strerror or e}") from None
    if head.startswith(ULOG_MAGIC):
        return "px4-ulog"
    if head[:1] == bytes([CRAZYFLIE_MAGIC]) and len(head) >= 3 and head[1:3] in (b"\x01\x00", b"\x02\x00"):
        return "crazyflie-sd"
    if path.suffix.lower() == ".csv" or head[:1] in (b"#", b"t"):
        return "csv"
    if path.suffix.lower() == ".ulg":
        return "px4-ulog"
    raise FlightLogError(path, "", f"unknown log format (expected a {FORMATS})")


def read_flight(path: str | Path, *, require: tuple[str, ...] = (), **options) -> FlightData:
    """Read any supported flight log into a :class:`FlightData`.

    ``require`` names channels that must be present (else :class:`FlightLogError`); ``options``
    go to the format's reader (``recover=True`` for a damaged Crazyflie log).
    """
    kind = log_format(path)
    reader = {"crazyflie-sd": read_crazyflie_sd, "px4-ulog": read_ulog, "csv": read_csv}[kind]
    accepted = set(inspect.signature(reader).parameters) - {"path", "require"}
    unknown = sorted(set(options) - accepted)
    if unknown:
        raise FlightLogError(path, "", f"option not accepted for a {kind} log: {', '.join(unknown)} "
                             f"(accepted: {', '.join(sorted(accepted)) or 'none'})")
    return reader(path, require=require, **options)
