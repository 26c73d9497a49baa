"""A writer of the Crazyflie micro-SD log format (shared/data/README.md), for building test logs.

Written from the format description, independently of the reader: header, event declarations,
records packed with :mod:`struct`, CRC-32 trailer.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

TS_FORMAT = {1: "<I", 2: "<Q"}


def header(version: int, types: list[tuple[int, str, list[tuple[str, str]]]]) -> bytes:
    """``types``: (event id, name, [(variable, struct letter), ...]) per event type."""
    out = bytearray(b"\xbc") + struct.pack("<HH", version, len(types))
    for eid, name, variables in types:
        out += struct.pack("<H", eid) + name.encode() + b"\0" + struct.pack("<H", len(variables))
        for var, letter in variables:
            out += f"{var}({letter})".encode() + b"\0"
    return bytes(out)


def records(version: int, types: list[tuple[int, str, list[tuple[str, str]]]],
            rows: list[tuple[int, int, tuple]]) -> bytes:
    """``rows``: (event id, time stamp in the version's unit, variable values) in file order."""
    fmts = {eid: "<H" + TS_FORMAT[version][1:] + "".join(c for _, c in variables)
            for eid, _, variables in types}
    return b"".join(struct.pack(fmts[eid], eid, ts, *vals) for eid, ts, vals in rows)


def log_bytes(version: int, types, rows) -> bytes:
    """A complete log: header, records, CRC-32 trailer."""
    body = header(version, types) + records(version, types, rows)
    return body + struct.pack("<I", zlib.crc32(body))


def from_events(sd, *, drop: dict[str, list[str]] | None = None, version: int | None = None,
                ts_scale: float = 1.0, edit=None):
    """``(types, rows)`` rebuilt from a decoded log ``sd`` (quadsim's reader output), in file order.

    ``drop``: event -> variables to leave out; ``ts_scale`` multiplies the time stamps (1e-3 turns
    microseconds into version-1 milliseconds); ``edit(name, records)`` may change a copy of an
    event's records in place and returns a mask of the records to keep (or None for all).
    """
    drop = drop or {}
    types, arrays, keeps = [], {}, {}
    for eid, et in sd.types.items():
        variables = [(v, c) for v, c in et.variables if v not in drop.get(et.name, [])]
        types.append((eid, et.name, variables))
        arr = sd.events[et.name].copy()
        keep = edit(et.name, arr) if edit else None
        arrays[eid], keeps[eid] = arr, (np.ones(arr.size, bool) if keep is None else keep)
    counters = {eid: 0 for eid in arrays}
    names = {eid: [v for v, _ in variables] for eid, _, variables in types}
    rows = []
    for eid in sd.record_ids.tolist():
        i = counters[eid]
        counters[eid] += 1
        if not keeps[eid][i]:
            continue
        r = arrays[eid][i]
        rows.append((eid, int(round(int(r["timestamp"]) * ts_scale)), tuple(r[v].item() for v in names[eid])))
    return types, rows
