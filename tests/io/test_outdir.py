"""quadsim.io.outdir: output folders and files as locked transactions (in-process, real files)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import quadsim
from quadsim.io import outdir
from quadsim.io.outdir import (OutputError, check_file, check_folder, default_folder, output_lock, safe_name,
                               staged_file, staged_output, write_file)


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _litter(parent: Path) -> list[str]:
    """Hidden entries beside the targets: lock files, staging folders, temporary files."""
    return sorted(e for e in os.listdir(parent) if e.startswith("."))


@pytest.mark.parametrize("name, expected", [
    ("../x", "x"), ("/etc/passwd", "etc_passwd"), ("my run 1", "my_run_1"), ("a/../../b", "a_b"),
    ("..", "run"), ("", "run"), (None, "run"), ("\x00\n\t", "run"), ("-rf", "rf"), (".hidden", "hidden"),
    ("NUL", "NUL_"), ("con.txt", "con.txt_"), ("hover-f450", "hover-f450"), ("p000_hover.v2", "p000_hover.v2"),
    ("vuelo ñandú", "vuelo_ñandú"), ("x" * 5000, "x" * outdir.NAME_MAX),
])
def test_safe_name_is_one_harmless_file_name(name, expected):
    got = safe_name(name)
    assert got == expected
    assert "/" not in got and "\\" not in got and got not in (".", "..") and not got.startswith((".", "-"))
    assert got.isprintable() and 0 < len(got) <= outdir.NAME_MAX


def test_default_folder_stays_under_out():
    for name in ("../x", "/tmp/abs", "../../..", "a/b/c", "~root", "$(rm -rf)"):
        path = default_folder(name, "fallback")
        assert path.parent == Path("out") and path.name == safe_name(name, fallback="fallback")
    assert default_folder("", "f8") == Path("out/f8")
    assert default_folder("../", "f8", prefix="compare-") == Path("out/compare-f8")


def test_a_committed_folder_replaces_the_old_one_whole(tmp_path):
    target = tmp_path / "run"
    with staged_output(target) as stage:
        (stage / "summary.json").write_text("1")
        (stage / "report.html").write_text("old report")
        (stage / "figures").mkdir()
        (stage / "figures" / "tracking.png").write_bytes(b"png")
    with staged_output(target) as stage:
        assert stage.parent == tmp_path and not any(stage.iterdir())
        (stage / "summary.json").write_text("2")
    assert _tree(target) == {"summary.json": b"2"}
    assert _litter(tmp_path) == []


@pytest.mark.parametrize("error", [OSError("disk full"), KeyboardInterrupt(), RuntimeError("bug")])
def test_a_failed_or_interrupted_write_leaves_the_old_folder_and_nothing_else(tmp_path, error):
    target = tmp_path / "run"
    with staged_output(target) as stage:
        (stage / "summary.json").write_text("old")
    before = _tree(target)
    with pytest.raises(type(error)):
        with staged_output(target) as stage:
            (stage / "summary.json").write_text("new")
            (stage / "trajectory.csv").write_text("half")
            raise error
    assert _tree(target) == before
    assert _litter(tmp_path) == []


def test_missing_parents_are_created_and_removed_again_when_nothing_is_committed(tmp_path):
    target = tmp_path / "a" / "b" / "run"
    with pytest.raises(RuntimeError):
        with staged_output(target):
            raise RuntimeError
    assert list(tmp_path.iterdir()) == []
    with staged_output(target) as stage:
        (stage / "summary.json").write_text("{}")
    assert (target / "summary.json").is_file()


def test_a_second_writer_is_refused_at_once(tmp_path):
    target = tmp_path / "run"
    with staged_output(target) as stage:
        (stage / "summary.json").write_text("first")
        with pytest.raises(OutputError, match="being written by another quadsim process"):
            with staged_output(target):
                pass
        with pytest.raises(OutputError, match="being written"):
            write_file(target / "report.html", "x", lock=target)
    assert _tree(target) == {"summary.json": b"first"}
    assert _litter(tmp_path) == []  # the lock file goes with its holder


def test_the_lock_holds_across_processes(tmp_path):
    target = tmp_path / "run"
    code = ("import sys, time; from quadsim.io.outdir import output_lock\n"
            "with output_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(30)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(target)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(OutputError, match="being written"):
            with staged_output(target):
                pass
    finally:
        proc.kill()
        proc.wait()
    with staged_output(target) as stage:  # a killed holder releases it
        (stage / "summary.json").write_text("{}")
    assert _litter(tmp_path) == []


def test_what_killed_writers_left_is_repaired_by_the_next_one(tmp_path):
    target = tmp_path / "run"
    # a commit killed between its two renames: the previous result is set aside, not back
    old = tmp_path / ".run.old-0123abcd"
    old.mkdir()
    (old / "summary.json").write_text("previous")
    stage = tmp_path / ".run.stage-deadbeef"  # a staging folder of a killed run, 400 MB in real life
    stage.mkdir()
    (stage / "trajectory.csv").write_text("half a file")
    (tmp_path / ".run.0badc0de.tmp").write_text("temp")
    (tmp_path / ".run.lock").write_text("")  # a lock file of a killed holder (not locked any more)
    other = tmp_path / ".run2.stage-deadbeef"  # another target's: not ours to touch
    other.mkdir()
    with output_lock(target):
        pass
    assert _tree(target) == {"summary.json": b"previous"}
    assert _litter(tmp_path) == [".run2.stage-deadbeef"]


def test_a_folder_with_other_files_is_never_replaced(tmp_path):
    target = tmp_path / "project"
    target.mkdir()
    (target / "notes.txt").write_text("mine")
    (target / "summary.json").write_text("{}")
    with pytest.raises(OutputError, match=r"holds files this command does not write \(notes.txt\)"):
        with staged_output(target):
            pass
    (target / "notes.txt").unlink()
    (target / "figures").mkdir()
    (target / "figures" / "holiday.jpg").write_text("mine")
    with pytest.raises(OutputError, match="figures/holiday.jpg"):
        with staged_output(target):
            pass
    assert _tree(target) == {"summary.json": b"{}", "figures/holiday.jpg": b"mine"}
    cwd = os.getcwd()
    os.chdir(target)
    try:
        with pytest.raises(OutputError, match="current folder"):
            with staged_output("."):
                pass
    finally:
        os.chdir(cwd)


def test_a_folder_of_an_earlier_version_with_its_stray_temp_files_is_replaced(tmp_path):
    target = tmp_path / "run"
    (target / "figures").mkdir(parents=True)
    for name in ("summary.json", "trajectory.csv", "trajectory.parquet", "sensors_mocap.csv", "report.html",
                 ".trajectory.csv.k2j4_x9", "figures/position.png", "figures/.position.tmp.png", ".DS_Store"):
        (target / name).write_text(name)
    with staged_output(target) as stage:
        (stage / "summary.json").write_text("new")
    assert _tree(target) == {"summary.json": b"new"}


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_both_commit_paths_replace_the_folder(tmp_path, monkeypatch, exchange):
    if not exchange:
        monkeypatch.setattr(outdir, "_exchange", lambda a, b: False)
    target = tmp_path / "run"
    for text in ("1", "2"):
        with staged_output(target) as stage:
            (stage / "summary.json").write_text(text)
    assert _tree(target) == {"summary.json": b"2"}
    assert _litter(tmp_path) == []


def test_files_and_folders_follow_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        with staged_output(tmp_path / "run") as stage:
            (stage / "figures").mkdir()
        write_file(tmp_path / "run" / "report.html", "x", lock=tmp_path / "run")
        write_file(tmp_path / "a.html", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "run").stat().st_mode) == 0o750
    assert stat.S_IMODE((tmp_path / "run" / "figures").stat().st_mode) == 0o750
    assert stat.S_IMODE((tmp_path / "run" / "report.html").stat().st_mode) == 0o640
    assert stat.S_IMODE((tmp_path / "a.html").stat().st_mode) == 0o640


def test_a_file_is_replaced_atomically_or_not_at_all(tmp_path):
    path = tmp_path / "sub" / "page.html"
    assert write_file(path, "one") == path
    with pytest.raises(KeyboardInterrupt):
        with staged_file(path) as tmp:
            tmp.write_text("half")
            raise KeyboardInterrupt
    assert path.read_text() == "one"
    assert _litter(path.parent) == [] and _litter(tmp_path) == []


@pytest.mark.parametrize("make, target, message", [
    (lambda d: (d / "f").write_text(""), "f", "exists and is not a folder"),
    (lambda d: (d / "f").write_text(""), "f/sub/run", "is a file, not a folder"),
    (lambda d: None, "", "empty path"),
    (lambda d: None, "/", "not the root"),
])
def test_bad_folder_targets_are_one_clear_error_and_nothing_written(tmp_path, make, target, message):
    make(tmp_path)
    before = sorted(os.listdir(tmp_path))
    full = str(tmp_path / target) if target not in ("", "/") else target
    with pytest.raises(OutputError, match=message):
        check_folder(full)
    with pytest.raises(OutputError, match=message):
        with staged_output(full):
            pytest.fail("must not start")
    assert sorted(os.listdir(tmp_path)) == before


def test_bad_file_targets_are_one_clear_error(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match="is a folder; give a file name"):
        check_file(tmp_path)
    with pytest.raises(OutputError, match="is a file, not a folder"):
        write_file(tmp_path / "f" / "x.html", "x")
    assert sorted(os.listdir(tmp_path)) == ["f"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_parent_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    with pytest.raises(OutputError, match="permission denied"):
        check_folder(ro / "run")


def test_write_results_replaces_a_reused_folder(tmp_path):
    out = tmp_path / "run"
    quadsim.write_results(quadsim.simulate("imu-rest"), out)
    assert (out / "sensors_mocap.csv").is_file()
    paths = quadsim.write_results(quadsim.simulate("free-fall"), out)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectory.csv", "trajectory.parquet"]
    assert sorted(paths) == sorted(out.iterdir())
    assert quadsim.read_results(out).name == "free-fall"
    assert _litter(tmp_path) == []


def test_a_signal_during_the_commit_waits_for_it_and_the_handlers_come_back(tmp_path):
    import signal
    import time

    target = tmp_path / "run"
    before = signal.getsignal(signal.SIGINT)
    with outdir._signals_held():
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C in the middle of the renames: no KeyboardInterrupt here
        time.sleep(0.05)
        with staged_output(target) as stage:
            (stage / "summary.json").write_text("{}")
    assert signal.getsignal(signal.SIGINT) is before
    assert _tree(target) == {"summary.json": b"{}"}
    with pytest.raises(KeyboardInterrupt):  # and Ctrl-C works again afterwards
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
