"""Output folders of the commands under abuse: reuse, concurrent writers, kills, umask, names, bad targets.

Real subprocesses of the ``quadsim`` command line; signals are sent at random moments of the
write step (the delay is in every assertion message).
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import quadsim

QUADSIM = [sys.executable, "-m", "quadsim.cli"]
#: The quadsim under test, first on the path also for subprocesses started in another folder.
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(quadsim.__file__).resolve().parents[1]),
                                                    *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))])}
#: A long run with a long write step: 60 000 rows (25 MB of CSV) plus six figures.
LONG = ["medke-6", "--set", "simulation.duration=60"]
TIMEOUT_S = 300


def _fly(args, cwd=None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(QUADSIM + ["fly", *args], capture_output=True, text=True, timeout=TIMEOUT_S, cwd=cwd,
                          env=ENV, **kw)


def _snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones too) -> SHA-256 of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _litter(out: Path) -> list[str]:
    """What writers of ``out`` may leave: hidden entries beside it (locks, staging folders,
    temporary files) or inside it."""
    beside = [e for e in os.listdir(out.parent) if e.startswith(f".{out.name}.")]
    inside = [str(p.relative_to(out)) for p in out.rglob(".*")] if out.is_dir() else []
    return sorted(beside + inside)


def _consistent(out: Path) -> dict:
    """The folder holds one run: summary, Parquet and CSV agree (hash, rows, status)."""
    summary = json.loads((out / "summary.json").read_text())
    table = pq.read_table(out / "trajectory.parquet")
    meta = table.schema.metadata
    assert meta[b"quadsim.scenario_hash"].decode() == summary["scenario_hash"]
    assert meta[b"quadsim.status"].decode() == summary["status"]
    assert table.num_rows == summary["steps"] + 1
    with open(out / "trajectory.csv") as f:
        assert sum(1 for _ in f) == table.num_rows + 1
    return summary


def _one_error_line(proc: subprocess.CompletedProcess) -> str:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quadsim: error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def _writing(out: Path, before: dict[str, str]) -> bool:
    """The run into ``out`` has reached its write step (its staging folder, or, with an
    implementation without one, a changed or temporary file in ``out``)."""
    for e in os.listdir(out.parent):
        if e.startswith(f".{out.name}.stage-") and (out.parent / e / "trajectory.csv").exists():
            return True
    try:
        return any(n.startswith(".") for n in os.listdir(out)) or _snapshot(out).get("trajectory.csv") != \
            before.get("trajectory.csv")
    except (FileNotFoundError, OSError):
        return True


def test_a_reused_folder_keeps_no_file_of_the_previous_run(tmp_path):
    out = tmp_path / "run"
    first = _fly(["imu-rest", "-o", str(out), "--report", "-q"])
    assert first.returncode == 0, first.stderr
    assert {"report.html", "sensors_mocap.csv", "figures"} <= set(os.listdir(out))
    second = _fly(["medke-6", "-o", str(out), "--no-figures", "-q"])
    assert second.returncode == 0, second.stderr
    assert sorted(os.listdir(out)) == ["summary.json", "trajectory.csv", "trajectory.parquet"]
    assert _consistent(out)["scenario"]["name"] == "medke-6"
    assert _litter(out) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["SIGINT", "SIGTERM", "SIGKILL"])
def test_a_run_killed_while_writing_leaves_the_previous_result_byte_identical(tmp_path, sig):
    out = tmp_path / "run"
    assert _fly(["medke-6", "-o", str(out), "-q"]).returncode == 0
    rng = random.Random()
    stopped = 0  # attempts the signal really cut short
    for attempt in range(4):
        before = _snapshot(out)
        proc = subprocess.Popen(QUADSIM + ["fly", *LONG, "-o", str(out), "-q"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + TIMEOUT_S
        while proc.poll() is None and not _writing(out, before) and time.monotonic() < deadline:
            time.sleep(0.02)
        delay = rng.uniform(0.0, 0.6)  # the write step (25 MB of CSV, Parquet, six figures) takes about 1-3 s
        time.sleep(delay)
        where = f"{sig.name} {delay:.2f} s into the write step, attempt {attempt}"
        if proc.poll() is not None:  # finished first: that result is committed, whole
            _, err = proc.communicate()
            assert proc.returncode == 0, err
            _consistent(out)
            continue
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=TIMEOUT_S)
        if proc.returncode == 0:  # the signal came during the commit: deferred, the run is complete
            _consistent(out)
            continue
        if _snapshot(out) != before:  # the signal came after the commit (while exiting): the new run, whole
            assert _consistent(out)["scenario"]["simulation"]["duration"] == 60, where
            assert _litter(out) == [] or sig == signal.SIGKILL, where
            continue
        stopped += 1
        if sig == signal.SIGKILL:
            assert proc.returncode == -signal.SIGKILL
        else:
            assert proc.returncode == 130, (where, err)
            assert "interrupted" in err and "Traceback" not in err, err
            assert _litter(out) == [], where  # rolled back at once
    assert stopped >= 1, "every run finished before its signal: nothing was tested"
    again = _fly(["medke-6", "-o", str(out), "-q", "--no-figures"])
    assert again.returncode == 0, again.stderr
    assert _litter(out) == []  # the next run on the target removed what the killed ones left
    _consistent(out)


def test_a_second_writer_of_a_busy_folder_is_refused_and_changes_nothing(tmp_path):
    out = tmp_path / "run"
    long = subprocess.Popen(QUADSIM + ["fly", *LONG, "-o", str(out), "-q"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        while not any(e.startswith(".run.stage-") or e == "run" for e in os.listdir(tmp_path)):
            assert long.poll() is None and time.monotonic() < deadline, long.stderr.read() if long.stderr else ""
            time.sleep(0.02)
        second = _fly(["free-fall", "-o", str(out), "-q"])
        assert long.poll() is None, "the first run ended before the second tried: no overlap was tested"
        line = _one_error_line(second)
        assert second.returncode == 2 and "being written by another quadsim process" in line
        _, err = long.communicate(timeout=TIMEOUT_S)
    finally:
        if long.poll() is None:
            long.kill()
            long.wait()
    assert long.returncode == 0, err
    assert _consistent(out)["scenario"]["simulation"]["duration"] == 60
    assert _litter(out) == []


def test_two_writers_started_together_never_mix_their_files(tmp_path):
    out = tmp_path / "run"
    for _ in range(2):
        procs = [subprocess.Popen(QUADSIM + ["fly", "medke-6", "--set", f"simulation.duration={d}", "-o", str(out),
                                             "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for d in (20, 21)]
        results = [(p.wait(timeout=TIMEOUT_S), p.stderr.read()) for p in procs]
        codes = sorted(rc for rc, _ in results)
        assert codes in ([0, 0], [0, 2]), results
        for rc, err in results:
            if rc == 2:
                assert "being written by another quadsim process" in err and len(err.strip().splitlines()) == 1
        summary = _consistent(out)
        assert summary["scenario"]["simulation"]["duration"] in (20, 21)
        assert _litter(out) == []


def test_a_write_error_half_way_exits_2_and_keeps_the_previous_result(tmp_path):
    import resource

    out = tmp_path / "run"
    assert _fly(["medke-6", "-o", str(out), "-q"]).returncode == 0
    before = _snapshot(out)

    def small_files():  # files over 1 MB fail with EFBIG, as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, 1_000_000))

    proc = subprocess.run(QUADSIM + ["fly", *LONG, "-o", str(out), "-q"], capture_output=True, text=True,
                          timeout=TIMEOUT_S, preexec_fn=small_files)
    line = _one_error_line(proc)
    assert proc.returncode == 2 and "-o" in line and "left as it was" in line
    assert _snapshot(out) == before
    assert _litter(out) == []


def test_files_follow_the_umask(tmp_path):
    out = tmp_path / "run"
    proc = _fly(["imu-rest", "-o", str(out), "--report", "-q"], preexec_fn=lambda: os.umask(0o022))
    assert proc.returncode == 0, proc.stderr
    modes = {str(p.relative_to(out)): stat.S_IMODE(p.stat().st_mode) for p in [out, *out.rglob("*")]}
    assert {k for k, m in modes.items() if (m != 0o755 if Path(out, k).is_dir() else m != 0o644)} == set(), modes


@pytest.mark.parametrize("name", ["../x", "ABS", "x" * 79 + "\\u0007"], ids=["parent", "absolute", "long"])
def test_a_scenario_name_never_leads_the_output_outside_out(tmp_path, name):
    work = tmp_path / "work"
    work.mkdir()
    name = str(tmp_path / "abs") if name == "ABS" else name
    (work / "s.toml").write_text(f'name = "{name}"\n[vehicle]\npreset = "os4"\n[input]\nhover = true\n'
                                 '[simulation]\nduration = 0.5\n')
    proc = _fly(["s.toml", "-q"] + (["--report"] if len(name) > 60 else []), cwd=work)  # the longest name
    # allowed (80 characters) with a control character: file name capped at 64, titles shortened
    assert proc.returncode == 0, proc.stderr
    assert sorted(os.listdir(tmp_path)) == ["work"]
    assert sorted(os.listdir(work)) == ["out", "s.toml"]
    (folder,) = (work / "out").iterdir()
    assert len(folder.name) <= 64 and not folder.name.startswith(".")
    assert (folder / "summary.json").is_file() and (folder / "figures" / "position.png").is_file()


def test_a_huge_scenario_name_is_refused_in_one_line(tmp_path):
    """A 20 000-character name once hung the figure step: it is refused before anything runs."""
    (tmp_path / "s.toml").write_text(f'name = "{"x" * 20000}"\n[vehicle]\npreset = "os4"\n[input]\nhover = true\n')
    proc = _fly(["s.toml", "-q"], cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and "name" in proc.stderr and "80 characters" in proc.stderr
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]


SWEEP = ('base = "medke-6"\nn_runs = 2\n[[vary]]\nkey = "vehicle.mass"\ndistribution = "uniform"\n'
         'low = 0.5\nhigh = 0.7\n')


@pytest.fixture
def bad_targets(tmp_path):
    """A run folder, a plain file and a read-only view of the folder, and the arguments using them."""
    run = tmp_path / "run"
    assert _fly(["free-fall", "-o", str(run), "-q", "--no-figures"]).returncode == 0
    (tmp_path / "file").write_text("not a folder")
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path


#: Every command that writes, with an output that cannot be written: (arguments, option named).
BAD = [
    (["fly", "free-fall", "-o", "{d}/file"], "-o"),
    (["fly", "free-fall", "-o", "{d}/file/sub"], "-o"),
    (["fly", "free-fall", "-o", "/proc/quadsim-no/run"], "-o"),
    (["compare", "compare-figure8", "-o", "{d}/file"], "-o"),
    (["compare", "compare-figure8", "-o", "{d}/file/sub"], "-o"),
    (["report", "{d}/run", "-o", "{d}/file/r.html"], "-o"),
    (["report", "{d}/run", "-o", "{d}/run"], "-o"),
    (["view", "{d}/run", "--export", "{d}/file/x.html"], "--export"),
    (["view", "{d}/run", "--export", "{d}"], "--export"),
    (["view", "{d}/run", "--export", "/proc/quadsim-no/x.html"], "--export"),
    (["linearize", "--vehicle", "f450", "-o", "{d}/file/lin.txt"], "-o"),
    (["linearize", "--vehicle", "f450", "-o", "{d}"], "-o"),
    (["linearize", "--vehicle", "f450", "--plots", "{d}/file"], "--plots"),
    (["trim", "--vehicle", "f450", "-o", "{d}/file/trim.txt"], "-o"),
    (["equations", "-o", "{d}/file/eq.txt"], "-o"),
    (["sweep", "{d}/sweep.toml", "-o", "{d}/file"], "-o"),
    (["sweep", "{d}/sweep.toml", "-o", "{d}/file/sub"], "-o"),
]


@pytest.mark.parametrize("args, key", BAD, ids=[" ".join(a[:1] + a[-2:]).replace("{d}/", "") for a, _ in BAD])
def test_an_output_that_cannot_be_written_is_one_line_exit_2_and_nothing_written(bad_targets, args, key):
    d = bad_targets
    before = _snapshot(d)
    proc = subprocess.run(QUADSIM + [a.replace("{d}", str(d)) for a in args], capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    line = _one_error_line(proc)
    assert proc.returncode == 2 and line.startswith(f"quadsim: error: {key}: "), line
    assert _snapshot(d) == before
    assert sorted(e for e in os.listdir(d) if e.startswith(".")) == []


def test_a_folder_holding_other_files_is_refused_not_replaced(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    proc = _fly(["free-fall", "-o", str(tmp_path), "-q"])
    assert proc.returncode == 2 and "holds files this command does not write (notes.txt)" in _one_error_line(proc)
    assert sorted(os.listdir(tmp_path)) == ["notes.txt"]


def test_report_into_a_run_folder_is_atomic_and_refused_while_the_folder_is_written(tmp_path):
    out = tmp_path / "run"
    assert _fly(["medke-6", "-o", str(out), "-q", "--no-figures"]).returncode == 0
    proc = subprocess.run(QUADSIM + ["report", str(out)], capture_output=True, text=True, timeout=TIMEOUT_S,
                          preexec_fn=lambda: os.umask(0o022))
    assert proc.returncode == 0, proc.stderr
    assert stat.S_IMODE((out / "report.html").stat().st_mode) == 0o644
    assert _litter(out) == []
    code = ("import sys, time; from quadsim.io.outdir import output_lock\n"
            "with output_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = _snapshot(out)
        busy = subprocess.run(QUADSIM + ["report", str(out)], capture_output=True, text=True, timeout=TIMEOUT_S)
        assert busy.returncode == 2 and "being written by another quadsim process" in _one_error_line(busy)
        assert _snapshot(out) == before
    finally:
        holder.kill()
        holder.wait()
