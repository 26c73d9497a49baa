"""Reader of the Crazyflie micro-SD card deck's binary event log (versions 1 and 2).

Format (as described in ``shared/data/README.md``; little-endian throughout):

1. one byte ``0xBC``, ``uint16 version``, ``uint16 n_event_types``;
2. per event type: ``uint16 event_id``, a zero-terminated name, ``uint16 n_variables``, then that
   many zero-terminated ``name(T)`` strings, ``T`` a Python :mod:`struct` letter;
3. records up to the last 4 bytes: ``uint16 event_id``, the time stamp (version 2: ``uint64``
   microseconds; version 1: ``uint32`` milliseconds), then the event's variables packed in order;
4. the last 4 bytes: CRC-32 (zlib) of everything before them.

The records are located by one pass over the event ids and then decoded per event type with a
numpy structured dtype. The Crazyflie logs world ENU / body FLU, ``g``, deg/s, rpm, PWM counts and
mV; :func:`read_crazyflie_sd` converts to SI and NED/FRD with :mod:`quadsim.model.frames`.
Crazyflie motors M1..M4 (front-right, back-right, back-left, front-left) are quadsim's "x" rotors 1..4.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadsim.flightlog import checks
from quadsim.flightlog.data import FlightData
from quadsim.flightlog.errors import FlightLogError, warn
from quadsim.model.frames import Frame, body_vectors, quaternions, world_vectors

MAGIC = 0xBC
#: The Crazyflie firmware's unit of acceleration: 1 g = 9.81 m/s^2 (shared/data/README.md).
G_CRAZYFLIE = 9.81
PWM_FULL_SCALE = 65535.0
#: Python struct letters -> numpy little-endian types (standard sizes).
STRUCT_TYPES = {"b": "i1", "B": "u1", "?": "?", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
                "l": "<i4", "L": "<u4", "q": "<i8", "Q": "<u8", "e": "<f2", "f": "<f4", "d": "<f8"}
#: Time stamp type and its unit [s] per format version.
TIMESTAMP = {1: ("<u4", 1e-3), 2: ("<u8", 1e-6)}

#: Channel -> the log variables it is made of (first spelling found is used), and their scale to SI.
CHANNEL_VARIABLES: dict[str, tuple[tuple[tuple[str, ...], ...], float]] = {
    "p_W": ((("stateEstimate.x", "stateEstimate.y", "stateEstimate.z"),), 1.0),
    "q_WB": ((("stateEstimate.qw", "stateEstimate.qx", "stateEstimate.qy", "stateEstimate.qz"),), 1.0),
    "v_W": ((("stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz"),), 1.0),
    "w_B": ((("gyro.x", "gyro.y", "gyro.z"),), np.pi / 180.0),
    "f_B": ((("acc.x", "acc.y", "acc.z"),), G_CRAZYFLIE),
    "omega": ((("rpm.m1", "rpm.m2", "rpm.m3", "rpm.m4"),), 2.0 * np.pi / 60.0),
    "motor_cmd": ((("pwm.m1_pwm", "pwm.m2_pwm", "pwm.m3_pwm", "pwm.m4_pwm"),
                   ("motor.m1", "motor.m2", "motor.m3", "motor.m4")), 1.0 / PWM_FULL_SCALE),
    "vbat": ((("pm.vbatMV",),), 1e-3),
}
VBAT_VOLTS = ("pm.vbat",)  # the firmware's other spelling, already in V
MOCAP_VARIABLES = {
    "mocap_p_W": ("locSrv.x", "locSrv.y", "locSrv.z"),
    "mocap_q_WB": ("locSrv.qw", "locSrv.qx", "locSrv.qy", "locSrv.qz"),
}
ROTOR_MAP = {"1": "M1 (front-right)", "2": "M2 (back-right)", "3": "M3 (back-left)", "4": "M4 (front-left)"}


@dataclass(frozen=True)
class EventType:
    """One declared event: id, name, variables ``(name, struct letter)`` and its record dtype."""

    event_id: int
    name: str
    variables: tuple[tuple[str, str], ...]
    dtype: np.dtype


@dataclass(frozen=True)
class SdLog:
    """The decoded events of one log: ``events[name]`` is a structured array with ``timestamp``."""

    version: int
    types: dict[int, EventType]
    events: dict[str, np.ndarray]
    record_ids: np.ndarray  # event id of every record, in file order
    problems: tuple[str, ...]  # what ``recover=True`` read past


class _Cursor:
    def __init__(self, buf: bytes, path: Path) -> None:
        self.buf, self.pos, self.path = buf, 0, path

    def take(self, n: int, what: str) -> bytes:
        if self.pos + n > len(self.buf):
            raise FlightLogError(self.path, "header", f"file ends inside the header ({what} at byte {self.pos})")
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self, what: str) -> int:
        return int.from_bytes(self.take(2, what), "little")

    def cstr(self, what: str) -> str:
        end = self.buf.find(b"\0", self.pos)
        if end < 0:
            raise FlightLogError(self.path, "header", f"file ends inside the header ({what} at byte {self.pos})")
        raw = self.buf[self.pos:end]
        self.pos = end + 1
        try:
            return raw.decode("ascii")
        except UnicodeDecodeError:
            raise FlightLogError(self.path, "header", f"{what} at byte {self.pos} is not ASCII text") from None


def parse_header(buf: bytes, path: Path) -> tuple[int, dict[int, EventType], int]:
    """The format version, the event types by id, and the byte offset of the first record."""
    cur = _Cursor(buf, path)
    if not buf or buf[0] != MAGIC:
        raise FlightLogError(path, "header", f"not a Crazyflie SD log (first byte must be 0x{MAGIC:02X})")
    cur.pos = 1
    version = cur.u16("version")
    if version not in TIMESTAMP:
        raise FlightLogError(path, "header", f"format version {version} is not supported (1, 2)")
    ts_type, _ = TIMESTAMP[version]
    types: dict[int, EventType] = {}
    for _ in range(cur.u16("number of event types")):
        eid = cur.u16("event id")
        name = cur.cstr("event name")
        variables = []
        for _ in range(cur.u16(f"variable count of {name}")):
            spec = cur.cstr(f"variable of {name}")
            if len(spec) < 4 or spec[-3] != "(" or spec[-1] != ")" or spec[-2] not in STRUCT_TYPES:
                raise FlightLogError(path, f"{name}.{spec}", "variable must read name(T), T a struct "
                                     f"type letter of {''.join(STRUCT_TYPES)}")
            variables.append((spec[:-3], spec[-2]))
        if eid in types:
            raise FlightLogError(path, name, f"event id {eid} declared twice")
        names = ["event_id", "timestamp"] + [v for v, _ in variables]
        if len(set(names)) != len(names):
            raise FlightLogError(path, name, "a variable name is declared twice")
        dtype = np.dtype({"names": names, "formats": ["<u2", ts_type] + [STRUCT_TYPES[c] for _, c in variables]})
        types[eid] = EventType(eid, name, tuple(variables), dtype)
    return version, types, cur.pos


def _walk(buf: bytes, start: int, end: int, sizes: dict[int, int]) -> tuple[list[int], int, str]:
    """Record offsets from ``start``; stops at ``end`` ("end"), a partial record or an unknown id."""
    offsets = []
    pos = start
    while pos < end:
        if pos + 2 > end:
            return offsets, pos, "partial"
        size = sizes.get(buf[pos] | (buf[pos + 1] << 8))
        if size is None:
            return offsets, pos, "unknown"
        if pos + size > end:
            return offsets, pos, "partial"
        offsets.append(pos)
        pos += size
    return offsets, pos, "end"


def read_events(path: str | Path, *, recover: bool = False) -> SdLog:
    """Decode every record of the log at ``path`` into one structured array per event type.

    A CRC mismatch, a truncated file or an undecodable record raise :class:`FlightLogError`; with
    ``recover=True`` the complete records before the problem are kept and a warning is issued.
    """
    path = Path(path)
    try:
        buf = path.read_bytes()
    except OSError as e:
        raise FlightLogError(path, "", f"cannot read: {e.strerror or e}") from None
    version, types, start = parse_header(buf, path)
    if not types:
        raise FlightLogError(path, "header", "declares no event type")
    sizes = {eid: et.dtype.itemsize for eid, et in types.items()}
    ts_type, ts_unit = TIMESTAMP[version]
    n = len(buf)
    crc_ok = n >= start + 4 and zlib.crc32(buf[:-4]) == int.from_bytes(buf[-4:], "little")
    problems: list[str] = []
    if crc_ok:
        offsets, pos, how = _walk(buf, start, n - 4, sizes)
        if how != "end":
            raise FlightLogError(path, "records", f"CRC-32 matches but the record at byte {pos} does not "
                                 f"decode ({'unknown event id' if how == 'unknown' else 'partial record'})")
    else:
        offsets, pos, how = _walk(buf, start, n, sizes)
        last = _last_time(buf, offsets, ts_type, ts_unit)
        if pos == n - 4:
            stored, computed = int.from_bytes(buf[-4:], "little"), zlib.crc32(buf[:-4])
            problems.append(f"CRC-32 mismatch (stored 0x{stored:08x}, computed 0x{computed:08x}): the records "
                            "decode but some bytes are corrupted (or the file was cut at a record boundary)")
        elif how == "unknown":
            problems.append(f"corrupted record at byte {pos} of {n} (unknown event id), after {last}")
        elif how == "end":
            problems.append(f"truncated: no CRC-32 trailer after the last record, {last}")
        else:
            problems.append(f"truncated: the file ends inside a record at byte {pos} of {n} with no "
                            f"CRC-32 trailer, after {last}")
        if not recover:
            raise FlightLogError(path, "records", problems[-1] + " (recover=True reads the records before it)")
        warn(path, "records", problems[-1] + "; read the complete records before it")
    if not offsets:
        raise FlightLogError(path, "records", "the log holds no record")
    offs = np.asarray(offsets, dtype=np.int64)
    raw = np.frombuffer(buf, dtype=np.uint8)
    ids = raw[offs].astype(np.uint16) | (raw[offs + 1].astype(np.uint16) << 8)
    events = {}
    for eid, et in types.items():
        o = offs[ids == eid]
        rec = raw[o[:, None] + np.arange(et.dtype.itemsize)]
        events[et.name] = np.ascontiguousarray(rec).view(et.dtype).reshape(-1)
    return SdLog(version, types, events, ids, tuple(problems))


def _last_time(buf: bytes, offsets: list[int], ts_type: str, ts_unit: float) -> str:
    if not offsets:
        return "no complete record"
    o = offsets[-1] + 2
    ts = np.frombuffer(buf, dtype=ts_type, count=1, offset=o)[0]
    return f"the last complete record at log time {float(ts) * ts_unit:.3f} s"


def _group(path: Path, names: set[str], spellings: tuple[tuple[str, ...], ...], channel: str):
    """The spelling of ``channel``'s variables present in ``names``; warns about a partial one."""
    for sp in spellings:
        have = [v for v in sp if v in names]
        if len(have) == len(sp):
            return sp
        if have:
            missing = [v for v in sp if v not in names]
            warn(path, ", ".join(missing), f"not in the log while {', '.join(have)} are: {channel} left out")
    return None


def _columns(rec: np.ndarray, variables: tuple[str, ...]) -> np.ndarray:
    return np.column_stack([rec[v].astype(np.float64) for v in variables])


def read_crazyflie_sd(path: str | Path, *, recover: bool = False, require: tuple[str, ...] = ()) -> FlightData:
    """Read a Crazyflie micro-SD log into a :class:`FlightData` (SI units, world NED, body FRD).

    The time base is the event holding the most known channels (``fixedFrequency`` in the shared
    logs, 500 Hz); ``t`` starts at its first sample. ``estPose``-like events holding ``locSrv.*``
    give the motion-capture poses. ``require`` names channels that must be present.
    """
    path = Path(path)
    log = read_events(path, recover=recover)
    known = {v for sp, _ in CHANNEL_VARIABLES.values() for group in sp for v in group} | set(VBAT_VOLTS)
    score = {name: len(known & set(rec.dtype.names)) for name, rec in log.events.items()}
    base = max(score, key=lambda k: (score[k], k == "fixedFrequency", len(log.events[k])))
    if score[base] == 0:
        raise FlightLogError(path, "events", f"no event holds a known channel (events: {', '.join(log.events)})")
    rec = log.events[base]
    _, ts_unit = TIMESTAMP[log.version]
    ts0 = int(rec["timestamp"][0]) if rec.size else 0
    t = _times(rec, ts0, ts_unit)
    keep = checks.increasing(path, f"{base}.timestamp", t)
    rec, t = rec[keep], t[keep]
    if rec.size < 2:
        raise FlightLogError(path, base, f"only {rec.size} sample(s)")
    ts0 = int(rec["timestamp"][0])  # the first sample kept
    t = _times(rec, ts0, ts_unit)
    gaps = {base: checks.gaps(path, f"{base}.timestamp", t)}
    names = set(rec.dtype.names)
    out: dict[str, np.ndarray | None] = {}
    for channel, (spellings, scale) in CHANNEL_VARIABLES.items():
        sp = _group(path, names, spellings, channel)
        if sp is None and channel == "vbat" and VBAT_VOLTS[0] in names:
            sp, scale = VBAT_VOLTS, 1.0
        if sp is None:
            out[channel] = None
            continue
        x = _columns(rec, sp)
        checks.values(path, list(sp), t, x, together=channel not in ("omega", "motor_cmd"))
        out[channel] = x * scale
    if out["p_W"] is not None:
        out["p_W"] = world_vectors(out["p_W"], Frame.ENU)
    if out["v_W"] is not None:
        out["v_W"] = world_vectors(out["v_W"], Frame.ENU)
    for c in ("w_B", "f_B"):
        if out[c] is not None:
            out[c] = body_vectors(out[c], Frame.ENU)
    if out["q_WB"] is not None:
        out["q_WB"] = quaternions(checks.unit_quaternions(path, "stateEstimate.q", t, out["q_WB"]), Frame.ENU)
    if out["vbat"] is not None:
        out["vbat"] = out["vbat"][:, 0]
    mocap = _mocap(path, log, base, ts_unit, ts0, gaps)
    meta = {
        "path": str(path), "format_version": log.version, "time_base_event": base,
        "rate_hz": float(1.0 / np.median(np.diff(t))), "t0_log_s": ts0 * ts_unit,
        "events": {name: {"records": int(r.size), "variables": list(r.dtype.names[2:])}
                   for name, r in log.events.items()},
        "original_frame": "world ENU (z up), body FLU (x forward, y left, z up)",
        "original_units": "m, m/s, deg/s, g = 9.81 m/s^2, rpm, PWM 0..65535, mV",
        "rotor_map": ROTOR_MAP, "layout": "x", "n_rotors": 4, "problems": list(log.problems),
        "gaps": gaps,
    }
    fd = FlightData(name=path.name, source="crazyflie-sd", t=t, meta=meta, **out, **mocap)
    return fd.require(*require)


def _times(rec: np.ndarray, ts0: int, ts_unit: float) -> np.ndarray:
    """Record times [s] from the time stamp ``ts0`` (integer difference first: no rounding)."""
    return (rec["timestamp"].astype(np.int64) - np.int64(ts0)).astype(np.float64) * ts_unit


def _mocap(path: Path, log: SdLog, base: str, ts_unit: float, ts0: int,
           gaps: dict[str, list]) -> dict[str, np.ndarray | None]:
    none = {"mocap_t": None, "mocap_p_W": None, "mocap_q_WB": None}
    for name, rec in log.events.items():
        if name == base or not set(MOCAP_VARIABLES["mocap_p_W"]) <= set(rec.dtype.names):
            continue
        tm = _times(rec, ts0, ts_unit)
        keep = checks.increasing(path, f"{name}.timestamp", tm)
        rec, tm = rec[keep], tm[keep]
        if rec.size == 0:
            return none
        gaps[name] = checks.gaps(path, f"{name}.timestamp", tm)
        p = _columns(rec, MOCAP_VARIABLES["mocap_p_W"])
        checks.values(path, list(MOCAP_VARIABLES["mocap_p_W"]), tm, p, together=True)
        out = {"mocap_t": tm, "mocap_p_W": world_vectors(p, Frame.ENU), "mocap_q_WB": None}
        if set(MOCAP_VARIABLES["mocap_q_WB"]) <= set(rec.dtype.names):
            q = _columns(rec, MOCAP_VARIABLES["mocap_q_WB"])
            checks.values(path, list(MOCAP_VARIABLES["mocap_q_WB"]), tm, q, together=True)
            out["mocap_q_WB"] = quaternions(checks.unit_quaternions(path, "locSrv.q", tm, q), Frame.ENU)
        return out
    return none
