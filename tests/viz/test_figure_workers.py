"""Figure workers started before the run (issue 14, item 5): same files, no process left behind."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from quadsim.viz.plots import FigureWorkers, write_figures

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork; /proc is read")


def _children(pid: int) -> list[int]:
    """Live child processes of ``pid`` (``/proc/*/stat``: field 4 is the parent)."""
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(entry.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_early_workers_write_the_same_bytes_and_all_stop(flip, tmp_path):
    here = write_figures(flip, tmp_path / "own", workers=FigureWorkers(0))  # in this process
    with FigureWorkers(2) as workers:
        first = workers.processes[0].pid
        early = write_figures(flip, tmp_path / "early", workers=workers)
        others = _children(first)
        assert len(others) == 1  # the second worker, forked by the first after its import
    assert [p.name for p in early] == [p.name for p in here]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(here, early))
    assert not _alive(first) and not any(_alive(k) for k in others)


def test_a_failed_figure_raises_here_and_kills_every_worker(flip, tmp_path):
    blocker = tmp_path / "figures"
    blocker.write_text("a file where the figures' folder would be")
    workers = FigureWorkers(2)
    first = workers.processes[0].pid
    with pytest.raises(Exception) as info:
        workers.render(flip, blocker, "png")
    assert not isinstance(info.value, RuntimeError) or "died" not in str(info.value)  # the figure's own error
    assert workers.processes == [] and not _alive(first) and _children(first) == []
    assert os.listdir(tmp_path) == ["figures"]
