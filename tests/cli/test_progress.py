"""Progress for the long steps of a run (issue 15): the "compiling, once" notice.

A first run on an empty Numba cache compiles its kernels for seconds before it simulates; the bar
says so (``compiling the flight kernels (once; cached for later runs)``), from Numba's own compile
events, and a run whose kernels all come from the cache says nothing of the kind.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from numba import njit

import quadsim
from quadsim.cli.fly import COMPILING
from quadsim.sim.compiling import compile_notices

SRC = Path(__file__).resolve().parents[2] / "src"


def _fly(tmp_path: Path, cache: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache),
           "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, "-m", "quadsim.cli", "fly", "medke-6", "--no-figures", "-o", "out", *args],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)


def test_first_run_on_an_empty_cache_says_it_compiles_and_a_warm_run_does_not(tmp_path):
    # GIVEN an empty compilation cache (one small scenario: this test pays one compilation)
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    # WHEN flown twice, then once more quietly
    cold = _fly(tmp_path, cache)
    warm = _fly(tmp_path, cache)
    quiet = _fly(tmp_path, cache, "-q")
    # THEN the first run shows the notice before the simulation, the warm runs do not
    assert cold.returncode == 0, cold.stderr[-2000:]
    assert COMPILING in cold.stderr
    assert cold.stderr.index(COMPILING) < cold.stderr.index("simulating: 100%")
    assert any(cache.rglob("*.nbi"))  # the kernels were cached where the run was told
    assert warm.returncode == 0, warm.stderr[-2000:]
    assert COMPILING not in warm.stderr
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout == ""


def test_compile_notices_count_a_kernel_and_its_callees_as_one_compilation():
    # GIVEN two fresh compiled functions, one calling the other (never compiled before: not cached)
    @njit
    def inner(x):
        return 2.0 * x

    @njit
    def outer(x):
        return inner(x) + 1.0

    calls: list[bool] = []
    # WHEN the outer one is compiled (typing compiles the inner one inside it), then called again
    with compile_notices(calls.append):
        assert outer(1.0) == 3.0
        first = list(calls)
        assert outer(2.0) == 5.0
    assert outer(3.0) == 7.0
    with compile_notices(calls.append):
        outer(1)  # a new signature: compiled again
    # THEN one start and one end per outermost compilation, nothing for a signature in memory
    assert first == [True, False]
    assert calls == [True, False, True, False]


def test_simulate_reports_no_compilation_when_the_kernels_are_loaded():
    # GIVEN a scenario flown once in this process (its kernels compiled or loaded)
    quadsim.simulate("step-pid", overrides=["simulation.duration=0.2"])
    calls: list[bool] = []
    # WHEN flown again with a compile callback THEN it is not called
    r = quadsim.simulate("step-pid", overrides=["simulation.duration=0.3"], compiling=calls.append)
    assert r.completed and calls == []
