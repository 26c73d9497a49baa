"""Sweep folders under abuse: a second sweep on a busy folder is refused, corrupt and foreign parts
are moved aside and their runs recomputed, duplicated runs are kept once, the exit status tells
completeness with and without -q, a failed start leaves nothing that blocks the next one, and
unreachable schedulers or a missing extra are one line, exit 2. Runs on the real Dask cluster of
conftest.py (a scheduler and two workers), the concurrency test with real `quadsim sweep`
processes."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from quadsim.cli import main as quadsim_main
from quadsim.sweep import SweepError, load_sweep, run_sweep
from quadsim.sweep.dataset import LOCK_FILE, QUARANTINE_DIR, RUNS_DIR, SWEEP_JSON, read_runs

from .conftest import RUN_TIMEOUT_S, START_TIMEOUT_S, stop_process, wait_for_a_part, write_sweep

pytestmark = pytest.mark.dask
#: The small study of these tests: 2 grid points x 100 draws, 4 parts of 50 runs.
N_DRAWS, PER_TASK = 100, 50
N_TOTAL = 2 * N_DRAWS


@pytest.fixture(scope="module")
def small(tmp_path_factory, dask_cluster):
    """A complete small sweep: (sweep file, OUT, rows sorted by run id)."""
    folder = tmp_path_factory.mktemp("small")
    path = write_sweep(folder, n_draws=N_DRAWS)
    out = folder / "out"
    run_sweep(load_sweep(path), out, scheduler=dask_cluster, runs_per_task=PER_TASK)
    return path, out, read_runs(out).sort_by("run_id")


def _copy(small, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(small[1], copy)
    return copy


def _part(out, first):
    return out / RUNS_DIR / f"part-{first:08d}-{PER_TASK}.parquet"


def _lines(text, word):
    return [line for line in text.splitlines() if word in line]


def _exactly_the_reference_rows(out, reference):
    rows = read_runs(out).sort_by("run_id")
    assert np.array_equal(rows.column("run_id").to_numpy(), np.arange(N_TOTAL)), "every run exactly once"
    assert rows.equals(reference)


def test_corrupt_parts_are_moved_aside_reported_and_recomputed(small, dask_cluster, tmp_path, capsys):
    path, _, reference = small
    out = _copy(small, tmp_path)
    _part(out, 50).write_bytes(b"not parquet at all " * 40)  # garbage in place of a part
    flipped = _part(out, 100)  # a few bytes flipped inside a data page: caught by the page checksums
    column = pq.ParquetFile(flipped).metadata.row_group(0).column(3)  # vehicle.mass: random floats
    data = bytearray(flipped.read_bytes())
    at = (column.dictionary_page_offset or column.data_page_offset) + column.total_compressed_size // 2
    data[at:at + 4] = bytes(b ^ 0xFF for b in data[at:at + 4])
    flipped.write_bytes(bytes(data))

    assert quadsim_main(["sweep", "--report", str(out)]) == 1  # incomplete, not an internal error
    err = capsys.readouterr().err
    assert "internal error" not in err
    repaired = _lines(err, "quadsim: repaired:")
    assert len(repaired) == 2 and all("unreadable" in line and QUARANTINE_DIR in line for line in repaired)
    assert "part-00000050-50.parquet" in repaired[0] and "part-00000100-50.parquet" in repaired[1]
    assert "100 runs missing" in err and f"quadsim sweep --resume {out}" in err
    assert sorted(p.name for p in (out / QUARANTINE_DIR).iterdir()) == [_part(out, 50).name, _part(out, 100).name]
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["complete"] and summary["missing"] == 100 and len(summary["repairs"]) == 2

    assert quadsim_main(["sweep", str(path), "-o", str(out), "-q"]) == 2  # without --resume: refused, clearly
    assert "add --resume" in capsys.readouterr().err
    assert quadsim_main(["sweep", "--resume", str(out), "--scheduler", dask_cluster, "-q"]) == 0
    assert "repaired" not in capsys.readouterr().err  # nothing left to repair
    _exactly_the_reference_rows(out, reference)
    assert json.loads((out / "summary.json").read_text())["complete"]


def test_foreign_forged_and_duplicated_parts_are_repaired_each_run_kept_once(small, dask_cluster, tmp_path, capsys):
    path, _, reference = small
    out = _copy(small, tmp_path)
    parts = out / RUNS_DIR
    other = write_sweep(tmp_path / "other", n_draws=25, text=path.read_text().replace("seed = 7", "seed = 8")
                        .replace(f"n_runs = {N_DRAWS}", "n_runs = 25"))
    run_sweep(load_sweep(other), tmp_path / "other-out", scheduler=dask_cluster, runs_per_task=PER_TASK)
    shutil.copy(tmp_path / "other-out" / RUNS_DIR / "part-00000000-50.parquet",
                parts / "part-00000160-50.parquet")  # another sweep's rows (same columns, another seed)
    p0, p1 = pq.read_table(_part(out, 0)), pq.read_table(_part(out, 50))
    ids = p0.column("run_id").to_numpy()
    forged = p0.set_column(0, "run_id", pa.array(ids + 1))  # right schema and hash, seeds of other runs
    pq.write_table(forged, parts / "part-00000001-50.parquet")
    overlap = pa.concat_tables([p0.slice(25), p1.slice(0, 25)])  # runs 25..74: half of it repeats part 0
    pq.write_table(overlap, parts / "part-00000025-50.parquet")
    shutil.copy(_part(out, 0), parts / "part-00000000-50 (copy).parquet")  # a copy under another name
    (parts / "notes.txt").write_text("not data")

    assert quadsim_main(["sweep", "--report", str(out), "-q"]) == 0  # repaired into the complete dataset
    err = capsys.readouterr().err
    repaired = _lines(err, "quadsim: repaired:")
    assert "internal error" not in err and len(repaired) == 6, err
    said = "\n".join(repaired)
    assert "part-00000160-50.parquet: written by another sweep" in said
    assert "part-00000001-50.parquet: the seed of run 1 is not this sweep's" in said
    assert "part-00000000-50 (copy).parquet: every run in it is already in another part" in said
    assert "part-00000025-50.parquet: 25 of its 50 rows repeat runs" in said  # keeps runs 50..74
    assert "part-00000050-50.parquet: 25 of its 50 rows repeat runs" in said  # keeps runs 75..99
    assert "notes.txt: not a Parquet part file" in said
    assert len(list((out / QUARANTINE_DIR).iterdir())) == 6
    _exactly_the_reference_rows(out, reference)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["duplicated"] == 0 and summary["n_rows"] == N_TOTAL
    # the repaired folder is a normal finished sweep: a rerun recomputes nothing and exits 0, -q or not
    assert quadsim_main(["sweep", str(path), "-o", str(out), "-q"]) == 0
    assert quadsim_main(["sweep", str(path), "-o", str(out)]) == 0
    assert "already complete" in capsys.readouterr().out


def test_exit_status_tells_completeness_with_and_without_q(small, tmp_path, capsys):
    out = _copy(small, tmp_path)
    for quiet in ([], ["-q"]):
        assert quadsim_main(["sweep", "--report", str(out), *quiet]) == 0
    _part(out, 150).unlink()  # a lost part: 50 runs missing
    for quiet in ([], ["-q"]):
        assert quadsim_main(["sweep", "--report", str(out), *quiet]) == 1
        assert "sweep incomplete: 50 runs missing" in capsys.readouterr().err
    assert quadsim_main(["sweep", str(small[0]), "-o", str(out), "-q"]) == 2  # unfinished, no --resume
    assert json.loads((out / "summary.json").read_text())["complete"] is False
    capsys.readouterr()
    for damage in ("{ not json", '{"n_runs": 200}'):  # a damaged record: refused in one line, exit 2
        (out / SWEEP_JSON).write_text(damage)
        for argv in (["--report", str(out)], ["--resume", str(out), "-q"]):
            assert quadsim_main(["sweep", *argv]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and f"{out / SWEEP_JSON}: " in err[0] and "internal error" not in err[0], err
    plain = tmp_path / "plain"  # not a sweep folder: refused, and no lock file left in it
    plain.mkdir()
    (plain / "notes.txt").write_text("mine")
    assert quadsim_main(["sweep", "--report", str(plain)]) == 2
    assert quadsim_main(["sweep", str(small[0]), "-o", str(plain), "-q"]) == 2
    assert [p.name for p in plain.iterdir()] == ["notes.txt"]


def test_a_second_sweep_on_a_busy_folder_is_refused(dask_cluster, tmp_path):
    path = write_sweep(tmp_path, n_draws=10_000, duration=2.0)  # 20,000 runs: busy for a while
    out = tmp_path / "out"
    base = [sys.executable, "-m", "quadsim.cli", "sweep"]
    first = subprocess.Popen([*base, str(path), "-o", str(out), "--scheduler", dask_cluster, "--runs-per-task", "50",
                              "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for_a_part(first, out)
        seconds = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for cmd in (
            [*base, "--resume", str(out), "--scheduler", dask_cluster, "-q"],
            [*base, str(path), "-o", str(out), "--resume", "--scheduler", dask_cluster],
            [*base, str(path), "-o", str(out), "--scheduler", dask_cluster, "-q"])]
        errs = [p.communicate(timeout=RUN_TIMEOUT_S)[1] for p in seconds]
        results = [(p.returncode, e) for p, e in zip(seconds, errs)]
        assert first.poll() is None, "the first sweep ended before the others tried: make it longer"
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=START_TIMEOUT_S)
    finally:
        stop_process(first)
    for code, stderr in results:
        lines = stderr.strip().splitlines()
        assert code == 2 and len(lines) == 1, stderr
        assert f"{out} is in use by another quadsim sweep (pid {first.pid})" in lines[0]
    assert first.returncode == 130, err
    ids = read_runs(out).column("run_id").to_numpy()
    assert 0 < len(ids) < 2 * 10_000 and len(np.unique(ids)) == len(ids), "no run written twice"
    assert quadsim_main(["sweep", "--report", str(out), "-q"]) == 1  # the lock is free again; still incomplete


def test_a_failed_start_leaves_nothing_that_blocks_the_next(small, dask_cluster, tmp_path, capsys, monkeypatch):
    from quadsim.sweep import dask_backend

    path = small[0]
    monkeypatch.setattr(dask_backend, "CONNECT_TIMEOUT_S", 2.0)  # a refused port: give up after 2 s, not 30
    out = tmp_path / "out"
    for address, reason in (("tcp://127.0.0.1:1", "Timed out"), ("tcp://host:notaport", "invalid literal"),
                            ("bogus://x:1", "unknown address scheme")):
        assert quadsim_main(["sweep", str(path), "-o", str(out), "--scheduler", address, "-q"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"--scheduler: cannot connect to '{address}'" in err[0] and reason in err[0]
        assert not out.exists(), "nothing written"
    stale = tmp_path / "stale"  # a sweep.json without any rows, as a start that died left it
    stale.mkdir()
    shutil.copy(small[1] / SWEEP_JSON, stale / SWEEP_JSON)
    assert quadsim_main(["sweep", str(path), "-o", str(stale), "--scheduler", dask_cluster, "-q"]) == 0
    _exactly_the_reference_rows(stale, small[2])


def test_a_missing_sweep_extra_is_named_with_the_install_command(small, tmp_path):
    out = tmp_path / "out"
    code = ("import sys; sys.modules['distributed'] = sys.modules['dask'] = None  # as if not installed\n"
            "from quadsim.cli import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-c", code, "sweep", str(small[0]), "-o", str(out)],
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "quadsim: error: quadsim sweep needs the optional extra 'sweep': pip install 'quadsim[sweep]'"]
    assert not out.exists()


def test_a_dataset_too_large_is_refused_before_anything_starts(tmp_path, dask_cluster):
    long = ", ".join(f'"{"x" * 200}{k}"' for k in range(3))
    text = f'base = "base.toml"\nn_runs = 10000000\n[[vary]]\nkey = "description"\ndistribution = "choice"\n' \
           f"values = [{long}]\n"
    out = tmp_path / "out"
    with pytest.raises(SweepError, match=r"the dataset would be about 3\.\d GB .* beyond the limit of 2 GB"):
        run_sweep(load_sweep(write_sweep(tmp_path, text=text)), out, scheduler=dask_cluster,
                  on_start=lambda info: pytest.fail("the sweep started"))
    assert not out.exists()


def test_planning_reports_its_progress(tmp_path, dask_cluster):
    path = write_sweep(tmp_path, n_draws=25)
    plans = []
    run_sweep(load_sweep(path), tmp_path / "out", scheduler=dask_cluster, runs_per_task=10,
              on_plan=lambda k, n: plans.append((k, n)))
    assert plans == [(5, 5)]  # every SUBMIT_REPORT_EVERY tasks and at the end
    from quadsim.sweep import fly_template

    meta = json.loads((tmp_path / "out" / SWEEP_JSON).read_text())
    assert meta["fly_command"] == fly_template(load_sweep(path))  # the shell-quoted line (test_rows.py)


def test_the_lock_is_released_and_the_folder_reused(small, dask_cluster, tmp_path):
    out = _copy(small, tmp_path)
    for _ in range(2):  # the lock is taken and released each time
        assert run_sweep(load_sweep(small[0]), out, scheduler=dask_cluster).already_complete
    assert (out / LOCK_FILE).is_file()
    with pytest.raises(SweepError, match="in use by another quadsim sweep"):
        from quadsim.sweep.dataset import locked

        with locked(out):
            run_sweep(load_sweep(small[0]), out, scheduler=dask_cluster)
