"""The compile-ahead helper of first runs (quadsim.sim.compile_ahead): same numbers, gone when the
run returns, never waited for when it fails, dies or hangs, never started for a warm run."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import quadsim
from quadsim.assemble import assemble
from quadsim.sim import compile_ahead as ca

QUADSIM = [sys.executable, "-m", "quadsim.cli"]
SRC = str(Path(quadsim.__file__).resolve().parents[1])

pytestmark = pytest.mark.skipif(not ca._usable(), reason="needs fork, two cores and the JIT")


def _children() -> set[int]:
    """Process ids of this process's children (Linux)."""
    pids: set[int] = set()
    for task in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{task}/children") as f:
                pids.update(int(p) for p in f.read().split())
        except FileNotFoundError:
            pytest.skip("the kernel has no /proc/PID/task/TID/children")
    return pids


class _Job:
    """A stand-in for a dispatcher: its ``compile`` runs ``action`` (in the helper)."""

    def __init__(self, action):
        self.action = action

    def compile(self, argtypes):
        self.action()


def _hang():
    time.sleep(120)


def _spin():
    end = time.monotonic() + 120
    while time.monotonic() < end:
        pass


def _run(plan: ca.Plan, monkeypatch, body=lambda: None) -> float:
    """Seconds spent in ``compile_ahead`` around ``body`` with ``plan`` as its plan."""
    monkeypatch.setattr(ca, "plan", lambda setup: plan)
    t0 = time.monotonic()
    with ca.compile_ahead(object()):
        body()
    return time.monotonic() - t0


def test_a_first_run_gives_the_same_files_with_and_without_the_helper(tmp_path):
    outs = []
    for switch in ("1", "0"):
        env = {**os.environ, "PYTHONPATH": SRC, "NUMBA_CACHE_DIR": str(tmp_path / f"cache{switch}"),
               ca.ENV_SWITCH: switch}
        out = tmp_path / f"out{switch}"
        proc = subprocess.run(QUADSIM + ["fly", "medke-6", "-o", str(out), "-q", "--no-figures"], env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr
        outs.append((out / "trajectory.csv").read_bytes())
    assert outs[0] == outs[1]


#: Plans made on an empty cache, then the runs compiled here (no helper): every job's argument types
#: must be the ones the run compiled, or the helper's work is lost (and the open loop waits for nothing).
PLAN_TYPES = """
import quadsim
from quadsim.assemble import assemble
from quadsim.sim import compile_ahead as ca
for name in ("medke-6", "figure8-geometric"):
    plan = ca.plan(assemble(quadsim.load_scenario(name)))
    assert plan.helper, name
    quadsim.simulate(name)
    for dispatcher, argtypes in plan.helper + list(plan.here):
        assert tuple(argtypes) in dispatcher.overloads, (name, dispatcher, argtypes, dispatcher.signatures)
    assert ca.plan(assemble(quadsim.load_scenario(name))).helper == []  # warm now
"""


def test_every_job_has_the_argument_types_the_run_compiles(tmp_path):
    env = {**os.environ, "PYTHONPATH": SRC, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), ca.ENV_SWITCH: "0"}
    proc = subprocess.run([sys.executable, "-c", PLAN_TYPES], env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr


def test_the_helper_is_killed_and_reaped_when_the_run_returns(monkeypatch):
    before = _children()
    seen = []
    elapsed = _run(ca.Plan([(_Job(_spin), ())]), monkeypatch, body=lambda: seen.append(_children() - before))
    assert len(seen[0]) == 1  # the helper ran beside the body
    assert _children() - before == set()  # and is gone, reaped, when the body is over
    assert elapsed < 10


@pytest.mark.parametrize("action", [lambda: 1 / 0, lambda: os._exit(3)], ids=["raises", "dies"])
def test_a_helper_that_fails_or_dies_is_not_waited_for(monkeypatch, action):
    before = _children()
    assert _run(ca.Plan([(_Job(action), ()), (_Job(_hang), ())], wait=2), monkeypatch) < 5
    assert _children() - before == set()


def test_a_helper_that_hangs_is_waited_for_no_longer_than_the_stall_limit(monkeypatch):
    elapsed = _run(ca.Plan([(_Job(_hang), ())], wait=1), monkeypatch)
    assert ca.STALL_S <= elapsed < ca.STALL_S + 5


def test_this_process_compiles_its_part_before_it_waits(monkeypatch):
    calls = []
    _run(ca.Plan([(_Job(lambda: None), ())], [(_Job(lambda: calls.append(os.getpid())), ())], wait=1), monkeypatch)
    assert calls == [os.getpid()]


def test_no_helper_for_a_warm_run_or_when_switched_off(monkeypatch):
    setup = assemble(quadsim.load_scenario("medke-6"))
    quadsim.simulate("medke-6")  # compiled (or loaded) here: the kernel is warm
    assert ca.plan(setup).helper == []
    monkeypatch.setenv(ca.ENV_SWITCH, "0")
    assert not ca._usable()
