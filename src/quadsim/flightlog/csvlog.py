"""The CSV flight-log layout (for logs from any other autopilot) and its reader and writer.

Layout (written out in ``docs/flightlog.md``): ``#`` comment lines first, one of them
``# frame: NED`` (world north-east-down, body forward-right-down) or ``# frame: ENU`` (world
east-north-up, body forward-left-up); optionally ``# name: ...``. Then one header row of
``column[unit]`` names and one row per sample. Columns are the :class:`FlightData` table columns
(``t``, ``x y z``, ``qw qx qy qz``, ``vx vy vz``, ``p q r``, ``fx fy fz``, ``omega_1..N``,
``cmd_1..N``, ``vbat``, ``mocap_x mocap_y mocap_z mocap_qw .. mocap_qz``); any may be left out
except ``t``. A row with motion-capture values is a pose at its time; a row with other values (or
none) is a sample; a row may be both.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from quadsim.flightlog import checks
from quadsim.flightlog.data import CHANNELS, MOCAP_CHANNELS, FlightData, channel_columns, channel_unit
from quadsim.flightlog.errors import FlightLogError, warn
from quadsim.model.frames import Frame, body_vectors, quaternions, world_vectors
from quadsim.model.params import STANDARD_GRAVITY

#: Accepted units of each channel: unit -> factor to the SI unit (the first one listed).
UNITS: dict[str, dict[str, float]] = {
    "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "p_W": {"m": 1.0, "mm": 1e-3},
    "q_WB": {"1": 1.0, "": 1.0},
    "v_W": {"m/s": 1.0},
    "w_B": {"rad/s": 1.0, "deg/s": np.pi / 180.0},
    "f_B": {"m/s^2": 1.0, "g": STANDARD_GRAVITY},
    "omega": {"rad/s": 1.0, "rpm": 2.0 * np.pi / 60.0},
    "motor_cmd": {"1": 1.0, "": 1.0},
    "vbat": {"V": 1.0, "mV": 1e-3},
    "mocap_p_W": {"m": 1.0, "mm": 1e-3},
    "mocap_q_WB": {"1": 1.0, "": 1.0},
}
WORLD = ("p_W", "v_W", "mocap_p_W")
BODY = ("w_B", "f_B")
ATTITUDE = ("q_WB", "mocap_q_WB")
_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z_0-9]*)\s*(?:\[([^\]]*)\])?\s*$")
_ROTOR = re.compile(r"^(omega|cmd)_([0-9]+)$")


def _column_channel(name: str) -> str | None:
    if name == "t":
        return "t"
    m = _ROTOR.match(name)
    if m:
        return "omega" if m.group(1) == "omega" else "motor_cmd"
    for ch, (cols, _) in {**CHANNELS, **MOCAP_CHANNELS}.items():
        if name in cols:
            return ch
    return None


def _directives(path: Path) -> tuple[dict[str, str], int]:
    out, skip = {}, 0
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            skip += 1
            key, sep, value = line[1:].partition(":")
            if sep:
                out[key.strip().lower()] = value.strip()
    return out, skip


def _axes(ch: str, a: np.ndarray, frame: Frame) -> np.ndarray:
    """Channel ``ch`` between NED/FRD and ``frame`` (an involution: reading and writing share it)."""
    if ch in WORLD:
        return world_vectors(a, frame)
    if ch in BODY:
        return body_vectors(a, frame)
    if ch in ATTITUDE:
        return quaternions(np.array(a), frame)
    return a


def _read_columns(path: Path, skip: int) -> dict[str, dict[str, tuple[np.ndarray, str]]]:
    """``{channel: {column: (SI values, unit as written)}}`` of the table after ``skip`` lines."""
    import pandas as pd

    try:
        df = pd.read_csv(path, skiprows=skip, skipinitialspace=True, keep_default_na=False,
                         na_values=["", "nan", "NaN", "NAN"])
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise FlightLogError(path, "", f"not a readable CSV table: {str(e).splitlines()[0]}") from None
    columns: dict[str, dict[str, tuple[np.ndarray, str]]] = {}
    for head in df.columns:
        m = _HEADER.match(str(head))
        ch = _column_channel(m.group(1)) if m else None
        if ch is None:
            warn(path, str(head), "unknown column, ignored (the layout is in docs/flightlog.md)")
            continue
        name, unit = m.group(1), (m.group(2) or "").strip()
        if unit not in UNITS[ch]:
            raise FlightLogError(path, str(head), f"unit [{unit}] not accepted for {name}: use one of "
                                 f"{', '.join('[' + u + ']' for u in UNITS[ch] if u)}")
        col = df[head]
        if col.dtype.kind not in "fiu":  # some field is not a number
            bad = np.isnan(pd.to_numeric(col, errors="coerce").to_numpy(np.float64)) & col.notna().to_numpy()
            row = int(np.flatnonzero(bad)[0])
            raise FlightLogError(path, str(head), f"row {skip + 2 + row} holds "
                                 f"{str(col.iloc[row]).strip()!r}, not a number")
        columns.setdefault(ch, {})[name] = (col.to_numpy(np.float64) * UNITS[ch][unit], unit)
    return columns


def read_csv(path: str | Path, *, require: tuple[str, ...] = ()) -> FlightData:
    """Read a flight log in quadsim's CSV layout (module doc) into a :class:`FlightData`."""
    path = Path(path)
    try:
        directives, skip = _directives(path)
    except OSError as e:
        raise FlightLogError(path, "", f"cannot read: {e.strerror or e}") from None
    frame_text = directives.get("frame", "").upper()
    if frame_text not in ("NED", "ENU"):
        raise FlightLogError(path, "frame", "declare the axes in a comment line before the header: "
                             "'# frame: NED' (world NED, body FRD) or '# frame: ENU' (world ENU, body FLU)")
    frame = Frame(frame_text)
    columns = _read_columns(path, skip)
    if "t" not in columns:
        raise FlightLogError(path, "t", "no time column (header 't[s]')")
    t_all = columns.pop("t")["t"][0]
    if not np.isfinite(t_all).all():
        row = skip + 2 + int(np.flatnonzero(~np.isfinite(t_all))[0])
        raise FlightLogError(path, "t", f"empty or NaN time at row {row}")
    names = {ch: _expected(path, ch, cols) for ch, cols in columns.items()}
    arrays = {ch: np.column_stack([columns[ch][c][0] for c in names[ch]]) for ch in columns}

    def has(channels) -> np.ndarray:  # rows with a value in any of these channels
        rows = np.zeros(t_all.size, bool)
        for c in channels:
            rows |= np.isfinite(arrays[c]).any(axis=1)
        return rows

    mocap_names = [c for c in arrays if c in MOCAP_CHANNELS]
    sample_names = [c for c in arrays if c in CHANNELS]
    sample_rows = has(sample_names) | ~has(mocap_names)  # a row of mocap values only is just a pose
    t = t_all[sample_rows]
    keep = checks.increasing(path, "t", t)
    if keep.sum() < 2:
        raise FlightLogError(path, "t", f"only {int(keep.sum())} sample row(s)")
    t0 = t[keep][0]
    t = t[keep] - t0
    gaps = {"samples": checks.gaps(path, "t", t)}
    out: dict[str, np.ndarray | None] = {"mocap_t": None}
    for ch in sample_names:
        out[ch] = arrays[ch][sample_rows][keep]
        checks.values(path, list(names[ch]), t, out[ch], together=ch not in ("omega", "motor_cmd"))
    rows = has(mocap_names)
    if rows.any():
        tm = t_all[rows] - t0
        mk = checks.increasing(path, "t (motion capture rows)", tm)
        out["mocap_t"] = tm[mk]
        gaps["mocap"] = checks.gaps(path, "t (motion capture rows)", out["mocap_t"])
        for ch in mocap_names:
            out[ch] = arrays[ch][rows][mk]
            checks.values(path, list(names[ch]), out["mocap_t"], out[ch], together=True)
    for ch in ATTITUDE:
        if ch in out:
            out[ch] = checks.unit_quaternions(path, ch, t if ch in CHANNELS else out["mocap_t"], out[ch])
    out = {ch: (a if ch == "mocap_t" or a is None else _axes(ch, a, frame)) for ch, a in out.items()}
    if "vbat" in out:
        out["vbat"] = out["vbat"][:, 0]
    meta = {"path": str(path), "original_frame": "world NED, body FRD" if frame is Frame.NED
            else "world ENU, body FLU", "units": {c: u for cols in columns.values() for c, (_, u) in cols.items()},
            "gaps": gaps, "directives": directives, "rotor_map": "as in the file (quadsim numbering)"}
    fd = FlightData(name=directives.get("name") or path.stem, source="csv", t=t, meta=meta, **out)
    return fd.require(*require)


def _expected(path: Path, ch: str, cols: dict) -> tuple[str, ...]:
    """The columns ``ch`` needs, in order; a missing component is an error naming it."""
    if ch in ("omega", "motor_cmd"):
        want = channel_columns(ch, len(cols))
    else:
        want = channel_columns(ch, 0)
    missing = [c for c in want if c not in cols]
    if missing:
        raise FlightLogError(path, ", ".join(missing), f"missing while {', '.join(cols)} are given "
                             f"(a channel needs all of {', '.join(want)})")
    return want


def write_csv(fd: FlightData, path: str | Path, *, frame: str | Frame = Frame.NED) -> Path:
    """Write ``fd`` in the CSV layout, world/body axes ``frame`` (NED or ENU), SI units."""
    frame = Frame(str(getattr(frame, "value", frame)).upper())
    path = Path(path)
    head, cols = ["t[s]"], [fd.t]
    unit = lambda ch: "" if channel_unit(ch) == "1" else f"[{channel_unit(ch)}]"
    for ch in CHANNELS:
        a = getattr(fd, ch)
        if a is not None:
            a = _axes(ch, a.reshape(fd.n, -1), frame)
            names = channel_columns(ch, a.shape[1])
            head += [c + unit(ch) for c in names]
            cols += [a[:, k] for k in range(a.shape[1])]
    n_main = len(cols)
    rows = np.column_stack(cols)
    if fd.mocap_t is not None:
        mcols = [fd.mocap_t]
        for ch in MOCAP_CHANNELS:
            a = getattr(fd, ch)
            if a is not None:
                a = _axes(ch, a, frame)
                head += [c + unit(ch) for c in channel_columns(ch, 0)]
                mcols += [a[:, k] for k in range(a.shape[1])]
        mrows = np.full((fd.mocap_t.size, len(head)), np.nan)
        mrows[:, 0] = fd.mocap_t
        mrows[:, n_main:] = np.column_stack(mcols[1:])
        rows = np.vstack([np.column_stack([rows, np.full((rows.shape[0], len(head) - n_main), np.nan)]), mrows])
        rows = rows[np.argsort(rows[:, 0], kind="stable")]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(f"# quadsim flight log, CSV layout (docs/flightlog.md)\n# frame: {frame.value}\n# name: {fd.name}\n")
        fh.write(",".join(head) + "\n")
        for r in rows:
            fh.write(",".join("" if not np.isfinite(v) else repr(float(v)) for v in r) + "\n")
    return path
