"""Every CLI command after a plain ``pip install``: the optional extras are made unimportable.

Each command runs in a real subprocess whose ``sys.meta_path`` refuses the modules of the extras
(``sweep``: dask / distributed, ``analysis``: control, ``logs``: pyulog, ``bench``: rotorpy), as
if they were not installed. A command must then either work without them, or stop with one
``quadsim: error:`` line that names the extra and its install command, exit 2, and no traceback
or "internal error".
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"

#: Extra -> the top-level modules it installs.
EXTRAS = {"sweep": ("dask", "distributed"), "analysis": ("control",), "logs": ("pyulog",), "bench": ("rotorpy",)}
BLOCKED = tuple(m for mods in EXTRAS.values() for m in mods)

#: Runs ``quadsim.cli.main(sys.argv[1:])`` with the extras' modules unimportable.
WRAPPER = f"""
import sys
BLOCKED = {BLOCKED!r}
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
for name in list(sys.modules):
    if name.split(".")[0] in BLOCKED:
        del sys.modules[name]
sys.meta_path.insert(0, Block())
from quadsim.cli import main
sys.exit(main(sys.argv[1:]))
"""

SWEEP = """base = "p000-hover"
n_runs = 2
seed = 1
[set]
"simulation.duration" = 0.01
[[vary]]
key = "vehicle.mass"
distribution = "normal"
mean = 1.2
std = 0.01
"""


def run_blocked(args: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}", "MPLBACKEND": "Agg"}
    env.pop("QUADSIM_DEBUG", None)
    return subprocess.run([sys.executable, "-c", WRAPPER, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_the_wrapper_really_blocks_the_extras(tmp_path):
    code = WRAPPER.replace("from quadsim.cli import main\nsys.exit(main(sys.argv[1:]))",
                           "import importlib\nfor m in BLOCKED:\n    try:\n        importlib.import_module(m)\n"
                           "        print('imported', m)\n    except ImportError:\n        pass\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "imported" not in proc.stdout, proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("extras")
    (root / "mc.toml").write_text(SWEEP)
    proc = run_blocked(["fly", "p000-hover", "-q", "--no-figures", "-o", "run", "--set", "simulation.duration=0.1"],
                       root)
    assert proc.returncode == 0, proc.stderr
    return root


#: Every command, with arguments that make it do its work (id -> argv).
COMMANDS = {
    "examples": ["examples"],
    "fly": ["fly", "p000-hover", "-q", "-o", "fly", "--set", "simulation.duration=0.1"],
    "report": ["report", "run"],
    "view --export": ["view", "run", "--export", "replay.html"],
    "equations": ["equations", "--vehicle", "f450"],
    "trim": ["trim", "p000-hover"],
    "linearize": ["linearize", "p000-hover", "--plots", "lin"],
    "compare": ["compare", "compare-figure8", "-o", "cmp", "--set", "simulation.duration=0.5"],
    "sweep": ["sweep", "mc.toml", "-o", "sw", "-q"],
    "sweep --resume": ["sweep", "--resume", "sw_missing"],
    "sweep --report": ["sweep", "--report", "sw_missing"],
}
#: The extra a command cannot work without.
NEEDS = {"sweep": "sweep"}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_command_without_the_extras_works_or_names_the_extra(name, work):
    proc = run_blocked(COMMANDS[name], work)
    text = proc.stdout + proc.stderr
    assert "Traceback" not in text and "internal error" not in text, text[-3000:]
    needed = NEEDS.get(name)
    if needed is None:
        assert proc.returncode in (0, 2), text[-3000:]
        if proc.returncode == 2:  # a bad-input line is fine, but not one about a missing module
            assert "No module named" not in text, text[-3000:]
        return
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2, text[-3000:]
    assert len(lines) == 1 and lines[0].startswith("quadsim: error: "), proc.stderr
    assert f"pip install 'quadsim[{needed}]'" in lines[0], lines[0]


LIBRARY = {
    "analysis": "import quadsim\nfrom quadsim.analysis.transfer import to_control\n"
                "params = quadsim.vehicle_params(quadsim.load_scenario('p000-hover'))\n"
                "to_control(quadsim.linearize(params, quadsim.hover(params)))",
    "logs": "from quadsim.flightlog import read_flight\n"
            "open('log.ulg', 'wb').write(b'ULog\\x01\\x12\\x35' + bytes(64))\n"
            "try:\n    read_flight('log.ulg')\nexcept Exception as exc:\n"
            "    raise SystemExit(f'{type(exc).__name__}: {exc}')",
}


@pytest.mark.parametrize("extra", list(LIBRARY))
def test_library_exports_name_the_extra(extra, tmp_path):
    code = WRAPPER.replace("from quadsim.cli import main\nsys.exit(main(sys.argv[1:]))", LIBRARY[extra])
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(("ImportError", "FlightLogError")), proc.stderr[-2000:]
    assert f"pip install 'quadsim[{extra}]'" in last, proc.stderr[-2000:]
