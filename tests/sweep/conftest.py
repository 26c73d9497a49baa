"""Fixtures of the sweep tests: sweep files, a real ``dask scheduler`` + two ``dask worker`` processes.

Everything listens on 127.0.0.1 only; every wait is bounded; the processes are killed at the end.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: A short open-loop flight (1 s at 2 ms): the runs are cheap, the sweep is about scheduling.
BASE_TOML = """\
name = "sweep-base"
[vehicle]
preset = "os4"
[initial]
position = [0.0, 0.0, -10.0]
attitude = [0.0, 0.0, 0.0]
[input]
hover = true
[simulation]
duration = 1.0
dt = 0.002
"""

#: The standard study: 2 grid points x N draws; mass ~ N(0.6, 0.3) makes some runs invalid (mass <= 0).
SWEEP_TOML = """\
base = "base.toml"
seed = 7
n_runs = {n_draws}
[set]
"simulation.duration" = {duration}
[[vary]]
key = "vehicle.mass"
distribution = "normal"
mean = 0.6
std = 0.3
[[vary]]
key = "initial.attitude[0]"
distribution = "uniform"
low = -0.3
high = 0.3
[[grid]]
key = "vehicle.arm_length"
values = [0.20, 0.23]
"""

#: A Crazyflie 2.0 mass [kg] drawn around the preset's, for the closed-loop studies.
CF2_MASS_VARY = """[[vary]]
key = "vehicle.mass"
distribution = "uniform"
low = 0.026
high = 0.031
"""

#: Runs of the standard study used by the cluster tests (draws per grid point x 2).
N_DRAWS = 2000
#: Bounded waits [s].
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 15.0
RUN_TIMEOUT_S = 120.0


def pytest_configure(config):
    config.addinivalue_line("markers", "dask: sweep tests on a real Dask cluster (127.0.0.1)")


def write_sweep(folder: Path, n_draws: int = N_DRAWS, duration: float = 1.0, text: str | None = None) -> Path:
    """``folder/base.toml`` and ``folder/sweep.toml``; returns the sweep path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE_TOML)
    path = folder / "sweep.toml"
    path.write_text(text if text is not None else SWEEP_TOML.format(n_draws=n_draws, duration=duration))
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_process(proc: subprocess.Popen) -> None:
    """SIGTERM its process group, then SIGKILL after :data:`STOP_TIMEOUT_S`."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=STOP_TIMEOUT_S)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=STOP_TIMEOUT_S)


def wait_for_a_part(proc: subprocess.Popen, out: Path) -> None:
    """Wait (at most :data:`RUN_TIMEOUT_S`) until the sweep ``proc`` has written a part into ``out``."""
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while not list((out / "runs.parquet").glob("*.parquet")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no part written in time"
        time.sleep(0.05)


@pytest.fixture(scope="session")
def dask_cluster(tmp_path_factory):
    """Address of a separately started ``dask scheduler`` with two one-thread ``dask worker`` processes."""
    dask_cli = Path(sys.executable).parent / "dask"
    if not dask_cli.exists():
        pytest.skip("the dask command line (dask[distributed]) is not installed")
    from distributed import Client

    logs = tmp_path_factory.mktemp("dask-logs")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []

    def start(args, name):
        log = open(logs / f"{name}.log", "w")
        procs.append(subprocess.Popen([str(dask_cli), *args], stdout=log, stderr=subprocess.STDOUT,
                                      start_new_session=True))

    try:
        loopback = ["--host", "127.0.0.1", "--dashboard-address", "127.0.0.1:0"]  # HTTP servers too
        start(["scheduler", *loopback, "--port", str(port)], "scheduler")
        for k in range(2):
            start(["worker", address, *loopback, "--nthreads", "1", "--nworkers", "1", "--death-timeout", "60"],
                  f"worker{k}")
        deadline = time.monotonic() + START_TIMEOUT_S
        client = None
        while client is None:
            try:
                client = Client(address, timeout=5)
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        client.close()
        yield address
    finally:
        for p in reversed(procs):
            stop_process(p)


@pytest.fixture(scope="session")
def reference(tmp_path_factory, dask_cluster):
    """The standard study run undisturbed on the cluster: (sweep file, OUT, rows sorted by run_id)."""
    from quadsim.sweep import load_sweep, run_sweep
    from quadsim.sweep.dataset import read_runs

    folder = tmp_path_factory.mktemp("reference")
    path = write_sweep(folder)
    out = folder / "out"
    outcome = run_sweep(load_sweep(path), out, scheduler=dask_cluster, runs_per_task=100)
    rows = read_runs(out).sort_by("run_id")
    return path, out, rows, outcome
