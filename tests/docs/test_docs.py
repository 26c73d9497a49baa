"""Every Python snippet of the README and docs/*.md runs as written.

Each ```python block runs in a fresh interpreter, in a temporary folder, with a timeout. Two
marker comments on a block's first line change that, and are used sparingly:

* ``# not run: <why>``: an illustration that must not run (the reason is required);
* ``# continues the block above``: the block runs after the file's previous block, in the same
  interpreter (a worked example split by prose).

A block that reads ``shared/data/...`` (the project's shared data) runs with it linked into its
folder from ``../shared/data`` beside the checkout (or ``QUADSIM_SHARED_DATA``), and is skipped
where there is none.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NOT_RUN = re.compile(r"^#\s*not run:\s*\S")
CONTINUES = "# continues the block above"
TIMEOUT_S = 300
#: The project's shared data (as in tests/flightlog/conftest.py): ../shared/data beside the checkout.
SHARED_DATA = Path(os.environ.get("QUADSIM_SHARED_DATA", ROOT / ".." / "shared" / "data"))


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """(line number, code) of every ```python block of a Markdown file."""
    blocks, lines = [], path.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            start, body = i + 1, []
            i += 1
            while i < len(lines) and lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            blocks.append((start + 1, "\n".join(body) + "\n"))
        i += 1
    return blocks


def _cases() -> list:
    cases = []
    for path in DOCS:
        blocks = python_blocks(path)
        for k, (line, code) in enumerate(blocks):
            first = code.lstrip().splitlines()[0] if code.strip() else ""
            if NOT_RUN.match(first):
                continue
            program = code
            j = k
            while blocks[j][1].lstrip().startswith(CONTINUES):  # prepend the blocks it continues
                assert j > 0, f"{path.name}:{line}: '{CONTINUES}' on the first block"
                j -= 1
                program = blocks[j][1] + program
            cases.append(pytest.param(program, id=f"{path.relative_to(ROOT)}:{line}"))
    return cases


def test_there_are_snippets_and_markers_are_explained():
    assert len(_cases()) >= 5
    for path in DOCS:
        for line, code in python_blocks(path):
            first = code.lstrip().splitlines()[0] if code.strip() else ""
            if first.startswith("# not run"):
                assert NOT_RUN.match(first), f"{path.name}:{line}: '# not run:' needs a reason"


@pytest.mark.parametrize("code", _cases())
def test_doc_snippet_runs(code, tmp_path):
    if "shared/" in code:
        data = SHARED_DATA.resolve()
        if not data.is_dir():
            pytest.skip(f"the snippet reads shared/data, not found at {data} (set QUADSIM_SHARED_DATA)")
        (tmp_path / "shared").mkdir()
        (tmp_path / "shared" / "data").symlink_to(data)
    env = {**os.environ, "PYTHONPATH": f"{ROOT / 'src'}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    assert proc.returncode == 0, f"{code}\n--- stderr ---\n{proc.stderr[-3000:]}"


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": f"{ROOT / 'src'}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, "-m", "quadsim.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=TIMEOUT_S)


def test_the_documented_trim_output_is_the_real_one(tmp_path):
    text = (ROOT / "docs" / "analysis.md").read_text(encoding="utf-8")
    command = "quadsim trim --vehicle os4 --at forward:5 --set vehicle.linear_drag=[0.25,0.3,0.4]"
    block = text.split(f"$ {command}\n", 1)[1].split("\n$ ", 1)[0]
    proc = _cli(*command.split()[1:], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == block.strip()


def test_the_documented_summary_keys_are_the_real_ones(tmp_path):
    import json

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    row = next(line for line in readme.splitlines() if line.startswith("| `summary.json` |"))
    documented = set(re.findall(r"`([a-z_]+)`", row.split("|")[2]))
    proc = _cli("fly", "figure8-geometric", "-q", "--no-figures", "-o", "run", "--set", "simulation.duration=0.2",
                cwd=tmp_path)
    assert proc.returncode in (0, 4), proc.stderr
    real = set(json.loads((tmp_path / "run" / "summary.json").read_text()))
    assert real <= documented, f"undocumented keys: {sorted(real - documented)}"
    stopped = {"reason", "stopped_at"}  # only in a run that stopped early
    assert documented - real - {"completed", "diverged", "singular", "events"} == stopped


def test_the_documented_report_size_is_the_real_one(tmp_path):
    viz = (ROOT / "docs" / "viz.md").read_text(encoding="utf-8")
    claim = re.search(r"(\d+) MB for `p000-hover`", viz)
    assert claim, "docs/viz.md states the report size of p000-hover"
    assert _cli("fly", "p000-hover", "-q", "--no-figures", "--report", "-o", "run", cwd=tmp_path).returncode == 0
    size_mb = (tmp_path / "run" / "report.html").stat().st_size / 1e6
    assert abs(size_mb - int(claim.group(1))) < 1.0, size_mb
