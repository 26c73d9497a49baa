"""``equations`` prints the derived model; the LaTeX renders with KaTeX (throwOnError: true)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from quadsim.analysis.equations import equation_lines, equation_list, format_equations

ROOT = Path(__file__).resolve().parents[2]
KATEX = ROOT / "node_modules" / "katex"

_RENDER = r"""
const katex = require(process.argv[1]);
const eqs = JSON.parse(require('fs').readFileSync(0, 'utf8'));
const bad = [];
eqs.forEach((tex, i) => {
  try { katex.renderToString(tex, {throwOnError: true, displayMode: true}); }
  catch (e) { bad.push(i + ': ' + e.message); }
});
process.stdout.write(JSON.stringify({n: eqs.length, bad: bad}));
"""


def _katex_render(lines: list[str]) -> dict:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed (needed to run KaTeX)")
    if not (KATEX / "package.json").exists():
        pytest.skip("KaTeX is missing: run 'npm install' in the repository root (package.json devDependencies)")
    out = subprocess.run([node, "-e", _RENDER, str(KATEX)], input=json.dumps(lines), capture_output=True,
                         text=True, timeout=60, check=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize("form", ["euler", "quaternion"])
def test_latex_equations_render_with_katex(form, make_vehicle):
    lines = equation_lines(equation_list(form), "latex")
    lines += equation_lines(equation_list(form, make_vehicle("crazyflie2"), numbers=True), "latex")
    lines += equation_lines(equation_list(form, make_vehicle("os4", linear_drag=[0.1, 0.2, 0.3]), numbers=True), "latex")
    result = _katex_render(lines)
    assert result["n"] == len(lines) and result["bad"] == []


def test_equation_document_formats(make_vehicle):
    latex = format_equations("euler", "latex")
    assert r"\dot{\psi} = \frac{q \sin{\left(\phi \right)}}{\cos{\left(\theta \right)}}" in latex
    assert latex.count("\n") == 12 + 3 + 4  # states, drag force, mixer
    md = format_equations("euler", "markdown")
    assert md.startswith("# Equations of motion") and md.count("$$") == 2 * 19
    text = format_equations("quaternion", "text")
    assert "dq_0/dt = -p*q_1/2 - q*q_2/2 - q_3*r/2" in text
    num = format_equations("euler", "text", make_vehicle("os4"), numbers=True)
    assert "f_ex" not in num and "dw/dt = -1.53846*T" in num  # no drag: the drag terms drop out
    assert "T = 3.13e-5*(omega_1**2 + omega_2**2 + omega_3**2 + omega_4**2)" in num


def test_katex_renders_the_linearize_latex_output(capsys):
    from quadsim.cli import main

    assert main(["linearize", "--vehicle", "os4", "--format", "latex"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln and not ln.startswith("%")]
    assert len(lines) == 2
    assert _katex_render(lines)["bad"] == []
