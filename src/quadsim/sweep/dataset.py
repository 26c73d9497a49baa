"""The results of a sweep on disk: ``OUT/runs.parquet`` (a dataset folder), ``OUT/sweep.json``.

``runs.parquet/`` holds one part file per finished task, named by the task's first run id and
run count (``part-00000100-50.parquet``), written to a hidden temporary name and renamed, so a
part is either complete or absent (an interrupted write leaves only a ``.tmp`` file, ignored by
readers and removed on resume). Every part has the same schema (:func:`schema`), so
``pyarrow.dataset.dataset(OUT / "runs.parquet")`` reads them all.

The dataset is checked before it is resumed or reported (:func:`verify`): a part that cannot be
read (corrupt, or not Parquet), that was written by another sweep (its schema's ``sweep_hash``,
its columns, run ids outside the sweep, seeds that are not the runs' seeds) or that is not a part
file at all is moved to ``OUT/quarantine/``; rows of a run already in another part are dropped
(the part whose name sorts first keeps the run). Only one process works on a folder at a time
(:func:`locked`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from quadsim.io.outdir import lock_file
from quadsim.sweep.montecarlo import FINAL_COLUMNS, STATUS_COLUMNS
from quadsim.sweep.spec import SweepError, run_seed

RUNS_DIR = "runs.parquet"
SWEEP_JSON = "sweep.json"
SUMMARY_JSON = "summary.json"
#: Where parts that fail :func:`verify` are moved (inside OUT, never deleted).
QUARANTINE_DIR = "quarantine"
#: The lock file of a sweep folder (``flock``; holds the pid of the process working on it).
LOCK_FILE = ".sweep.lock"
#: Keys every ``sweep.json`` has.
SWEEP_JSON_KEYS = ("sweep_hash", "n_runs", "varied_keys", "metric_names", "sweep")
#: Estimated bytes of one row in memory: per number, and per string (status, reason).
NUMBER_BYTES, STRING_BYTES = 8, 32
#: Largest estimated dataset accepted (bytes of rows in memory; ``--report`` loads them all).
MAX_DATASET_BYTES = 2_000_000_000


def schema(sweep, metric_names: tuple[str, ...] = (), sweep_hash: str | None = None) -> pa.Schema:
    """Columns of ``runs.parquet``: ids, varied keys, status, final state, metrics.

    The schema's metadata holds ``sweep_hash`` (default: the sweep's own; a resumed sweep keeps
    the hash in its ``sweep.json``).
    """
    fields = [pa.field("run_id", pa.int64()), pa.field("seed", pa.int64())]
    for key, typ in varied_types(sweep).items():
        fields.append(pa.field(key, typ))
    fields += [pa.field(c, pa.string()) for c in STATUS_COLUMNS]
    fields += [pa.field(c, pa.float64()) for c in FINAL_COLUMNS]
    fields += [pa.field(m, pa.float64()) for m in metric_names if m not in {f.name for f in fields}]
    return pa.schema(fields, metadata={"sweep_hash": sweep_hash or sweep.hash()})


def varied_types(sweep) -> dict[str, pa.DataType]:
    """Arrow type of each varied key's column (floats for the continuous distributions)."""
    out: dict[str, pa.DataType] = {}
    for g in sweep.spec.grid:
        out[g.key] = _infer(g.points())
    for v in sweep.spec.vary:
        out[v.key] = _infer(v.values) if v.distribution == "choice" else pa.float64()
    return out


def _infer(values: list[Any]) -> pa.DataType:
    try:
        typ = pa.array(values).type
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.string()
    return pa.float64() if pa.types.is_integer(typ) and any(isinstance(v, float) for v in values) else typ


def part_name(run_ids: tuple[int, ...]) -> str:
    """File name of the part holding ``run_ids``."""
    return f"part-{run_ids[0]:08d}-{len(run_ids)}.parquet"


def write_part(out: Path, rows: list[dict[str, Any]], sch: pa.Schema) -> Path:
    """Write one part atomically (temporary name, then rename); returns its path."""
    folder = Path(out) / RUNS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    ids = tuple(int(r["run_id"]) for r in rows)
    path = folder / part_name(ids)
    return _write_atomic(pa.Table.from_pylist([_cast(r, sch) for r in rows], schema=sch), path)


def _write_atomic(table: pa.Table, path: Path) -> Path:
    """Write ``table`` to ``path`` through a hidden temporary file and a rename (with page checksums)."""
    import pyarrow.parquet as pq

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp, write_page_checksum=True)
    os.replace(tmp, path)
    return path


def _cast(row: dict[str, Any], sch: pa.Schema) -> dict[str, Any]:
    out = {}
    for f in sch:
        v = row.get(f.name)
        if v is not None and pa.types.is_string(f.type) and not isinstance(v, str):
            v = json.dumps(v)
        elif v is not None and pa.types.is_floating(f.type) and not isinstance(v, float):
            v = float(v)
        out[f.name] = v
    return out


def remove_temporaries(out: Path) -> int:
    """Delete leftover ``.tmp`` files of interrupted writes; returns how many."""
    folder = Path(out) / RUNS_DIR
    n = 0
    for p in folder.glob(".*.tmp") if folder.is_dir() else ():
        p.unlink(missing_ok=True)
        n += 1
    return n


def part_paths(out: Path) -> list[Path]:
    """Entries of ``OUT/runs.parquet`` that readers take as data (not hidden): the sweep's part names
    first, then any other, each group sorted by name (the order in which :func:`verify` keeps runs)."""
    folder = Path(out) / RUNS_DIR
    if not folder.is_dir():
        return []
    return sorted((p for p in folder.iterdir() if not p.name.startswith((".", "_"))),
                  key=lambda p: (_PART_NAME.fullmatch(p.name) is None, p.name))


#: Names the sweep gives its parts; they sort first, so a copy under another name is the duplicate.
_PART_NAME = re.compile(r"part-\d{8,}-\d+\.parquet")


def _parquet_format():
    import pyarrow.dataset as ds

    return ds.ParquetFileFormat(default_fragment_scan_options=ds.ParquetFragmentScanOptions(
        page_checksum_verification=True))


def read_runs(out: Path, columns: list[str] | None = None) -> pa.Table:
    """Every row of ``OUT/runs.parquet`` (empty table when there are none yet); :func:`verify` first."""
    import pyarrow.dataset as ds

    parts = [str(p) for p in part_paths(out) if p.is_file() and p.suffix == ".parquet"]
    if not parts:
        return pa.table({"run_id": pa.array([], pa.int64())})
    return ds.dataset(parts, format=_parquet_format()).to_table(columns=columns)


def done_run_ids(out: Path) -> np.ndarray:
    """Sorted unique run ids present in the dataset."""
    ids = np.sort(read_runs(out, columns=["run_id"]).column("run_id").to_numpy())
    return ids[np.r_[True, ids[1:] != ids[:-1]]] if len(ids) else ids


def first_occurrences(ids: np.ndarray) -> np.ndarray:
    """Mask of the first occurrence of each value of ``ids``.

    A stable sort, not ``np.unique``: this numpy's ``unique`` takes about 25 s for 10 million ids.
    """
    ids = np.asarray(ids)
    order = np.argsort(ids, kind="stable")
    ordered = ids[order]
    first = np.zeros(len(ids), dtype=bool)
    first[order[np.r_[True, ordered[1:] != ordered[:-1]]] if len(ids) else []] = True
    return first


# ----------------------------------------------------------------------------------------------
# Checking and repairing the dataset


@dataclass(frozen=True, kw_only=True)
class Verified:
    """What :func:`verify` found: the run ids present (sorted, each once) and what it repaired."""

    run_ids: np.ndarray
    repairs: list[str] = field(default_factory=list)


def verify(out: Path, sweep, meta: dict[str, Any], on_repair: Callable[[str], None] | None = None) -> Verified:
    """Check every part of ``OUT/runs.parquet`` against the sweep; repair what is wrong.

    A part is moved to ``OUT/quarantine/`` (with a message) when it is not a ``.parquet`` file,
    cannot be read (checksums verified), has another schema or ``sweep_hash``, holds run ids
    outside ``0 .. n_runs - 1`` or rows whose seed is not their run's seed (the first, middle and
    last row are checked). A run found in several parts is kept once: in the part whose name
    sorts first (a part with some such runs is rewritten without them, the original quarantined).
    Call it holding :func:`locked`. ``on_repair`` receives each message as it happens.
    """
    import pyarrow.parquet as pq

    out = Path(out)
    n_total = int(meta["n_runs"])
    expected = schema(sweep, tuple(meta["metric_names"]), meta["sweep_hash"])
    seen = np.zeros(n_total, dtype=bool)
    repairs: list[str] = []

    def note(message: str) -> None:
        repairs.append(message)
        if on_repair is not None:
            on_repair(message)

    partial: list[tuple[Path, np.ndarray]] = []
    for path in part_paths(out):
        try:
            reason = None if path.is_file() and path.suffix == ".parquet" else "not a Parquet part file"
            if reason is None:
                table = pq.read_table(path, page_checksum_verification=True)
                reason = _foreign(table, expected, meta["sweep_hash"], n_total, sweep.spec.seed)
        except Exception as exc:  # noqa: BLE001 - any failure to read is corruption
            reason = f"unreadable ({short_error(exc)})"
        if reason is not None:
            note(f"{RUNS_DIR}/{path.name}: {reason}; moved to {_quarantine(out, path)}")
            continue
        ids = table.column("run_id").to_numpy()
        keep = first_occurrences(ids) & ~seen[ids]
        seen[ids] = True
        if not keep.any():
            note(f"{RUNS_DIR}/{path.name}: every run in it is already in another part (a duplicate); "
                 f"moved to {_quarantine(out, path)}")
        elif not keep.all():
            partial.append((path, keep))
    for path, keep in partial:  # after every part was read: the new names cannot clash with a kept part
        moved = out / _quarantine(out, path)
        table = pq.read_table(moved).filter(pa.array(keep))
        new = _write_table(out, table)
        note(f"{RUNS_DIR}/{path.name}: {int((~keep).sum())} of its {len(keep)} rows repeat runs already "
             f"present; the other {len(table)} rows kept in {RUNS_DIR}/{new.name}, the file moved to "
             f"{moved.relative_to(out)}")
    return Verified(run_ids=np.flatnonzero(seen), repairs=repairs)


def _foreign(table: pa.Table, expected: pa.Schema, sweep_hash: str, n_total: int, root_seed: int) -> str | None:
    """Why a readable part does not belong to this sweep, or None."""
    got = (table.schema.metadata or {}).get(b"sweep_hash", b"").decode(errors="replace")
    if got != sweep_hash:
        return f"written by another sweep (sweep_hash {got or 'missing'}, this sweep {sweep_hash})"
    if not table.schema.equals(expected, check_metadata=False):
        theirs = {f.name: f.type for f in table.schema}
        diff = [f.name for f in expected if theirs.get(f.name) != f.type] + \
            [n for n in theirs if n not in expected.names]
        return f"columns differ from this sweep's ({', '.join(diff[:4]) or 'their order'})"
    ids, seeds = table.column("run_id"), table.column("seed")
    if len(table) == 0 or ids.null_count or seeds.null_count:
        return "no rows, or rows without a run id or seed"
    lo, hi = int(np.min(ids.to_numpy())), int(np.max(ids.to_numpy()))
    if lo < 0 or hi >= n_total:
        return f"run ids {lo}..{hi} are outside this sweep (0..{n_total - 1})"
    for k in sorted({0, len(table) // 2, len(table) - 1}):
        if seeds[k].as_py() != run_seed(root_seed, ids[k].as_py()):
            return f"the seed of run {ids[k].as_py()} is not this sweep's"
    return None


def _write_table(out: Path, table: pa.Table) -> Path:
    """Write rows of a repaired part atomically under its part name (a free one)."""
    folder = Path(out) / RUNS_DIR
    ids = tuple(table.column("run_id").to_pylist())
    path = folder / part_name(ids)
    k = 0
    while path.exists():
        k += 1
        path = folder / part_name(ids).replace(".parquet", f".{k}.parquet")
    return _write_atomic(table, path)


def _quarantine(out: Path, path: Path) -> str:
    """Move ``path`` into ``OUT/quarantine/`` (a free name); returns where, relative to OUT."""
    folder = Path(out) / QUARANTINE_DIR
    folder.mkdir(exist_ok=True)
    dest, k = folder / path.name, 0
    while dest.exists() or dest.is_symlink():
        k += 1
        dest = folder / f"{path.name}.{k}"
    shutil.move(str(path), str(dest))
    return f"{QUARANTINE_DIR}/{dest.name}"


def short_error(exc: BaseException) -> str:
    """``"Type: message"`` of an exception on one line, at most about 100 characters."""
    text = " ".join(str(exc).split())
    text = text if len(text) <= 100 else text[:97] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def estimated_bytes(sweep, metric_names: tuple[str, ...] = ()) -> tuple[int, int]:
    """``(bytes per row, bytes of the whole dataset)`` in memory, estimated from its columns.

    A number is :data:`NUMBER_BYTES`, a status or reason string :data:`STRING_BYTES`, a varied
    column of strings or lists the longest of its values as JSON.
    """
    sch = schema(sweep, metric_names)
    row = 0
    for f in sch:
        if pa.types.is_string(f.type) and f.name in STATUS_COLUMNS:
            row += STRING_BYTES
        elif pa.types.is_string(f.type) or not pa.types.is_primitive(f.type):
            row += 4 + _longest_json(sweep, f.name)
        else:
            row += NUMBER_BYTES
    return row, row * sweep.n_total


def _longest_json(sweep, key: str) -> int:
    values = [v for g in sweep.spec.grid if g.key == key for v in g.points()]
    values += [v for d in sweep.spec.vary if d.key == key for v in (d.values or [])]
    return max((len(json.dumps(v, default=str)) for v in values), default=STRING_BYTES)


def check_size(sweep, metric_names: tuple[str, ...] = ()) -> None:
    """Refuse a sweep whose estimated dataset exceeds :data:`MAX_DATASET_BYTES`."""
    row, total = estimated_bytes(sweep, metric_names)
    if total > MAX_DATASET_BYTES:
        raise SweepError("n_runs", f"the dataset would be about {total / 1e9:.1f} GB ({sweep.n_total:,} runs x "
                                   f"{row} bytes), beyond the limit of {MAX_DATASET_BYTES / 1e9:.0f} GB: "
                                   "split the sweep into smaller ones")


# ----------------------------------------------------------------------------------------------
# sweep.json, the lock


def read_sweep_json(out: Path) -> dict[str, Any] | None:
    """``OUT/sweep.json`` or None when there is none.

    Raises
    ------
    SweepError
        The file is not readable JSON or lacks one of :data:`SWEEP_JSON_KEYS`.
    """
    path = Path(out) / SWEEP_JSON
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SweepError(str(path), f"unreadable ({short_error(exc)}); this folder cannot be checked: "
                                    "run the sweep into a new folder") from None
    missing = [k for k in SWEEP_JSON_KEYS if not isinstance(data, dict) or k not in data]
    if missing:
        raise SweepError(str(path), f"not a sweep record (no {', '.join(missing)}); "
                                    "run the sweep into a new folder")
    return data


def recorded_sweep(out: Path, meta: dict[str, Any]):
    """The :class:`~quadsim.sweep.spec.Sweep` recorded in ``OUT/sweep.json`` (``meta``)."""
    from quadsim.sweep.spec import sweep_from_json

    try:
        return sweep_from_json(meta["sweep"])
    except SweepError as exc:
        raise SweepError(str(Path(out) / SWEEP_JSON), f"the recorded sweep is not valid: {exc}") from None
    except (KeyError, TypeError, AttributeError) as exc:
        raise SweepError(str(Path(out) / SWEEP_JSON), f"not a sweep record ({short_error(exc)}); "
                                                      "run the sweep into a new folder") from None


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=True, default=str) + "\n")
    os.replace(tmp, path)


def folder_is_empty(out: Path) -> bool:
    """True when ``out`` holds nothing but its lock file."""
    return not any(p.name != LOCK_FILE for p in Path(out).iterdir())


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the exclusive lock of the sweep folder ``out`` (created if missing) while inside.

    A second process asking for it is refused at once with a :class:`SweepError` naming the
    pid that holds it. When the block ends without a ``sweep.json`` in the folder (a start that
    failed, a folder that is no sweep's) the lock file is removed, and so is a folder created here
    that is empty again.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError("-o", f"{out} exists and is not a folder")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_FILE
    fd = lock_file(path, 0o644)
    if fd is None:
        raise SweepError("-o", f"{out} is in use by another quadsim sweep{_holder(path)}: wait until it "
                               "ends, or choose another folder")
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        try:
            if not (out / SWEEP_JSON).exists():
                path.unlink(missing_ok=True)
                if created and not any(out.iterdir()):
                    out.rmdir()
        except OSError:
            pass
        finally:
            os.close(fd)


def _holder(path: Path) -> str:
    try:
        pid = path.read_text().strip()
    except OSError:
        return ""
    return f" (pid {pid})" if pid.isdigit() else ""
