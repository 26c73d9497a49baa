"""Result files: write a :class:`~quadsim.sim.result.SimResult` into a run folder, and read it back.

Files: trajectory.csv, trajectory.parquet, sensors.csv / sensors_mocap.csv, summary.json (the
figures/ folder is the visualisation layer's). Columns of a run folder: ``t, x, y, z, vx, vy, vz,
u, v, w, roll, pitch, yaw, qw, qx, qy, qz, p, q, r, omega_1 .. omega_N`` in the run's frame
(``summary["frame"]``), SI units; a closed-loop run adds ``x_ref, y_ref, z_ref, yaw_ref`` and
``summary["metrics"]``.

:func:`write_results` writes a folder as one transaction (:func:`quadsim.io.outdir.staged_output`):
a reused folder never keeps files of an earlier run, and a failed or interrupted write leaves the
earlier result as it was. The single-file writers write through a temporary name and a rename
(:func:`quadsim.io.outdir.staged_file`).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from quadsim.integrate.status import RunStatus
from quadsim.io.outdir import staged_file, staged_output, write_file
from quadsim.sim.fly import REF_UNITS
from quadsim.sim.result import COLUMN_DOC, STATE_COLUMNS, SensorTable, SimResult
from quadsim.sim.sensors import IMU_UNITS, MOCAP_UNITS

#: Columns every run folder has before its rotor speeds.
REQUIRED_COLUMNS = tuple(c for c, _ in STATE_COLUMNS if c not in ("u", "v", "w"))
#: Sensor table name -> file name, and the units of their columns.
SENSOR_FILES = {"imu": "sensors.csv", "mocap": "sensors_mocap.csv"}
SENSOR_UNITS = {"imu": IMU_UNITS, "mocap": MOCAP_UNITS}


def _atomic_write(path: Path, write) -> None:
    # no lock: these write inside a folder the caller owns (a staging folder of write_results)
    with staged_file(path, lock=False) as tmp:
        write(tmp)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename, holding the
    file's lock (:func:`quadsim.io.outdir.write_file`)."""
    write_file(path, text)


def _arrow_table(result: SimResult):
    """The trajectory as a pyarrow Table (float64 columns; units, docs and provenance in metadata)."""
    import pyarrow as pa

    fields = [pa.field(c, pa.float64(), metadata={"unit": result.units[c],
                                                  "doc": COLUMN_DOC.get(c, "rotor speed" if c.startswith("omega_") else c)})
              for c in result.columns]
    meta = {"quadsim.frame": result.frame, "quadsim.status": result.status.label,
            "quadsim.scenario_hash": result.scenario_hash, "quadsim.version": result.version}
    # from_buffers: zero copy, and unlike pa.array() it does not import pandas (0.15 s of start-up)
    n = result.data.shape[0]
    arrays = [pa.Array.from_buffers(pa.float64(), n, [None, pa.py_buffer(np.ascontiguousarray(result.data[:, i]))])
              for i in range(len(result.columns))]
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))


#: Rows of trajectory.csv formatted per call: a long run's file is written in slices (progress
#: between them); the text is the same as one call's.
CSV_CHUNK_ROWS = 100_000


def write_csv(result: SimResult, path: Path, table=None, progress: Callable[[int], None] | None = None) -> None:
    """Trajectory as CSV: a header row of column names, then shortest round-trip float64 values.

    ``progress(rows)``, if given, is called with the number of rows written so far.
    """
    import pyarrow.csv as pcsv

    table = _arrow_table(result) if table is None else table
    options = pcsv.WriteOptions(include_header=False, quoting_style="none")

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            f.write((",".join(result.columns) + "\n").encode())
            for start in range(0, table.num_rows, CSV_CHUNK_ROWS):
                part = table.slice(start, CSV_CHUNK_ROWS)
                pcsv.write_csv(part, f, options)
                if progress is not None:
                    progress(start + part.num_rows)

    _atomic_write(path, write)


def write_parquet(result: SimResult, path: Path, table=None) -> None:
    """Trajectory as Parquet (float64 columns; units and frame in the schema metadata)."""
    import pyarrow.parquet as pq

    table = _arrow_table(result) if table is None else table
    _atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def write_summary(result: SimResult, path: Path) -> None:
    """summary.json (see :meth:`SimResult.summary`)."""
    text = json.dumps(result.summary(), indent=2, allow_nan=True)
    _atomic_write(path, lambda tmp: tmp.write_text(text + "\n"))


def write_results(result: SimResult, out_dir) -> list[Path]:
    """Write the result files of ``result`` as the folder ``out_dir``, in one transaction.

    The files are written into a staging folder that then replaces ``out_dir`` in one step
    (:func:`quadsim.io.outdir.staged_output`): files of an earlier run in ``out_dir`` are gone
    (write figures and reports after this, not before), and on an error or interrupt ``out_dir``
    is left as it was. Figures are the caller's (:func:`quadsim.viz.plots.write_figures`): writing
    a result never draws.

    Files: ``trajectory.csv``, ``trajectory.parquet``, ``sensors.csv`` (IMU) and
    ``sensors_mocap.csv`` when the run has sensors, and ``summary.json``. Returns their paths.

    Raises
    ------
    OutputError
        ``out_dir`` is a file, holds files a run folder does not have, is being written by another
        process, or cannot be created.
    """
    with staged_output(out_dir) as stage:
        names = [p.name for p in write_result_files(result, stage)]
    return [Path(out_dir) / n for n in names]


#: Shares of the writing time (measured on a 1e6-row run: CSV 4.3 s, Parquet 1.5 s, the rest < 0.1 s),
#: so that a writing progress bar advances about evenly.
WRITE_SHARES = {"csv": 0.72, "parquet": 0.26}


def write_result_files(result: SimResult, out_dir, progress: Callable[[float], None] | None = None) -> list[Path]:
    """The files of :func:`write_results` written into the existing folder ``out_dir`` as they are
    (no staging, no lock): for a folder the caller owns, e.g. the staging folder of
    :func:`quadsim.io.outdir.staged_output`. Returns their paths.

    ``progress(fraction)``, if given, is called as the files are written, with the fraction of the
    work done (0 to 1, shares of :data:`WRITE_SHARES`), ending with 1.
    """
    report = progress if progress is not None else (lambda fraction: None)
    out = Path(out_dir)
    paths = [out / "trajectory.csv", out / "trajectory.parquet"]
    table = _arrow_table(result)
    rows = max(1, table.num_rows)
    csv_share, parquet_share = WRITE_SHARES["csv"], WRITE_SHARES["parquet"]
    write_csv(result, paths[0], table, lambda done: report(csv_share * done / rows))
    write_parquet(result, paths[1], table)
    report(csv_share + parquet_share)
    for name, sensor in result.sensors.items():
        path = out / SENSOR_FILES.get(name, f"sensors_{name}.csv")
        write_sensor_csv(sensor, path)
        paths.append(path)
    write_summary(result, out / "summary.json")
    paths.append(out / "summary.json")
    report(1.0)
    return paths


def write_sensor_csv(table, path: Path) -> None:
    """A :class:`~quadsim.sim.result.SensorTable` as CSV: header of column names, round-trip floats."""
    def write(tmp: Path) -> None:
        with open(tmp, "w") as f:
            f.write(",".join(table.columns) + "\n")
            for row in table.data:
                f.write(",".join(repr(float(v)) for v in row) + "\n")

    _atomic_write(path, write)


class RunFileError(ValueError):
    """A run folder that cannot be read: ``str(exc)`` is ``"<what>: <reason>"``."""

    def __init__(self, what: str, reason: str) -> None:
        super().__init__(f"{what}: {reason}")
        self.what = what
        self.reason = reason


def read_results(folder) -> SimResult:
    """The :class:`~quadsim.sim.result.SimResult` written into ``folder`` by :func:`write_results`.

    Reads ``summary.json`` and ``trajectory.parquet`` (or ``trajectory.csv``), and the sensor
    tables when present.

    Raises
    ------
    RunFileError
        The folder, its summary or its trajectory is missing or malformed (the message names
        the file and the reason).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFileError(str(folder), "not a folder" if folder.exists() else "no such folder")
    spath = folder / "summary.json"
    if not spath.is_file():
        raise RunFileError(str(folder), "no summary.json (not a quadsim run folder?)")
    try:
        summary = json.loads(spath.read_text())
    except (OSError, ValueError) as exc:
        raise RunFileError(str(spath), f"cannot be read as JSON ({exc})") from None
    if not isinstance(summary, dict):
        raise RunFileError(str(spath), "is not a JSON object")
    columns, data = _read_trajectory(folder)
    missing = [c for c in REQUIRED_COLUMNS if c not in columns]
    if missing:
        raise RunFileError(str(folder / "trajectory"), f"missing columns {', '.join(missing)}")
    if data.shape[0] == 0:
        raise RunFileError(str(folder / "trajectory"), "has no rows")
    scenario = summary.get("scenario") or {}
    if not isinstance(scenario, dict):
        raise RunFileError(str(spath), "scenario must be an object")
    sim = scenario.get("simulation") or {}
    frame = summary.get("frame") or sim.get("frame")
    if frame not in ("NED", "ENU"):
        raise RunFileError(str(spath), f"frame must be NED or ENU, got {frame!r}")
    metrics = summary.get("metrics") or {}
    if not isinstance(metrics, dict):
        raise RunFileError(str(spath), "metrics must be an object (name -> value)")
    label = str(summary.get("status", "completed"))
    status = next((s for s in RunStatus if s.label == label), None)
    if status is None:
        raise RunFileError(str(spath), f"unknown status {label!r} (one of {', '.join(s.label for s in RunStatus)})")
    units = dict(summary.get("units") or {})
    units.update({c: u for c, u in REF_UNITS.items() if c in columns and c not in units})
    try:
        return SimResult(
            data=data, columns=tuple(columns), units=units, status=status, reason=str(summary.get("reason", "")),
            frame=frame, attitude_model=str(summary.get("attitude_model", sim.get("attitude_model", ""))),
            integrator=str(summary.get("integrator", sim.get("integrator", ""))), dt=float(sim.get("dt", math.nan)),
            duration=float(sim.get("duration", math.nan)), steps=int(summary.get("steps", data.shape[0] - 1)),
            wall_time_s=float(summary.get("wall_time_s", math.nan)), scenario=scenario,
            scenario_hash=str(summary.get("scenario_hash", "")), version=str(summary.get("quadsim_version", "")),
            metrics=metrics, violations=tuple(summary.get("violations") or ()),
            events=tuple(summary.get("events") or ()), sensors=_read_sensors(folder), folder=folder)
    except (TypeError, ValueError) as exc:
        raise RunFileError(str(spath), f"malformed ({exc})") from None


def as_result(obj) -> SimResult:
    """A :class:`~quadsim.sim.result.SimResult` from itself or from a run folder path."""
    if isinstance(obj, SimResult):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        return read_results(obj)
    raise TypeError(f"expected a SimResult or a run folder, got {type(obj).__name__}")


def _read_sensors(folder: Path) -> dict[str, SensorTable]:
    out = {}
    for name, file in SENSOR_FILES.items():
        path = folder / file
        if path.is_file():
            header, data = _read_csv(path)
            units = SENSOR_UNITS[name]
            out[name] = SensorTable(columns=tuple(header), units={c: units.get(c, "") for c in header}, data=data)
    return out


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    try:
        with path.open() as fh:
            header = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise RunFileError(str(path), f"cannot be read ({exc})") from None
    if data.size and data.shape[1] != len(header):
        raise RunFileError(str(path), f"header has {len(header)} names, rows have {data.shape[1]} values")
    return header, data.reshape(-1, len(header))


def _read_trajectory(folder: Path) -> tuple[list[str], np.ndarray]:
    pq_path, csv_path = folder / "trajectory.parquet", folder / "trajectory.csv"
    if pq_path.is_file():
        try:
            cols, data = read_trajectory(pq_path)
            return list(cols), np.asarray(data, dtype=float).reshape(-1, len(cols))
        except Exception as exc:  # noqa: BLE001 - any reader failure is a bad file
            if not csv_path.is_file():
                raise RunFileError(str(pq_path), f"cannot be read ({type(exc).__name__}: {exc})") from None
    if not csv_path.is_file():
        raise RunFileError(str(folder), "no trajectory.parquet or trajectory.csv")
    return _read_csv(csv_path)


def read_trajectory(path) -> tuple[list[str], np.ndarray]:
    """Read a trajectory Parquet file back: (column names, data (n, ncols))."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    return table.column_names, np.column_stack([table.column(c).to_numpy() for c in table.column_names])
