"""report.html: one self-contained file, every plot, offline in a real browser."""

from __future__ import annotations

import re

import pytest

from quadsim.viz.report import REPORT_NAME, write_report

OPEN_LOOP_PLOTS = ["position", "path3d", "velocity", "attitude", "rates", "rotor_speeds"]
CLOSED_LOOP_PLOTS = OPEN_LOOP_PLOTS + ["commands", "tracking", "tracking_error"]


def _no_network_references(text: str) -> None:
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I), "a script is loaded from a file or URL"
    assert not re.search(r"<link[^>]*href\s*=\s*[\"']?(https?:)?//", text, re.I), "a stylesheet from the network"
    assert not re.search(r"<(img|iframe)[^>]*src\s*=\s*[\"']?(https?:)?//", text, re.I)
    assert "cdn.plot.ly/plotly" not in text and "mathjax" not in text.lower().split("plotlyconfig")[0]


def test_report_is_one_self_contained_file(medke6):
    path = write_report(medke6)
    assert path == medke6 / REPORT_NAME
    text = path.read_text()
    _no_network_references(text)
    assert text.count("plotly.js v") <= 2 and text.count("window.PlotlyConfig") == 1  # inlined once
    for stem in OPEN_LOOP_PLOTS:
        assert f'id="plot-{stem}"' in text
    assert 'id="metrics"' not in text  # open loop: no metrics table
    assert "x (east) [m]" in text and "rotor speed [rad\\u002fs]" in text  # JSON in the page escapes "/"
    assert "<th>arm_length</th><td>0.23</td>" in text  # the scenario, pretty


def test_closed_loop_report_has_metrics_and_tracking(controlled, tmp_path):
    path = write_report(controlled, tmp_path)
    text = path.read_text()
    _no_network_references(text)
    assert 'id="metrics"' in text and "rms_position_error_m" in text and "0.0412" in text
    assert "yaw_error_max_rad" in text and "<td>rad</td>" in text
    for stem in CLOSED_LOOP_PLOTS:
        assert f'id="plot-{stem}"' in text
    assert "x_ref" in text and "|e| [m]" in text


def _open_report(page, log, path, artifacts, name, expected):
    page.goto(path.as_uri())
    page.wait_for_function(f"document.querySelectorAll('.js-plotly-plot').length === {len(expected)}",
                           timeout=30000)
    page.wait_for_function(
        "[...document.querySelectorAll('.js-plotly-plot')].every(d => d.querySelector('.main-svg'))", timeout=30000)
    ids = page.eval_on_selector_all(".js-plotly-plot", "els => els.map(e => e.id)")
    assert ids == [f"plot-{s}" for s in expected]
    # each plot drew its traces (SVG lines, or a WebGL scene for the 3D path)
    drawn = page.eval_on_selector_all(
        ".js-plotly-plot", "els => els.map(e => e.querySelectorAll('.scatterlayer .trace, .gl-container canvas').length)")
    assert all(n > 0 for n in drawn), dict(zip(ids, drawn))
    page.screenshot(path=str(artifacts / f"{name}.png"), full_page=True)
    log.assert_clean()


def test_report_opens_offline_with_every_plot(page, medke6, artifacts):
    pg, log = page
    _open_report(pg, log, write_report(medke6), artifacts, "report-medke-6", OPEN_LOOP_PLOTS)


def test_closed_loop_report_opens_offline(page, controlled, artifacts, tmp_path):
    pg, log = page
    path = write_report(controlled, tmp_path)
    _open_report(pg, log, path, artifacts, "report-controlled", CLOSED_LOOP_PLOTS)
    rows = pg.eval_on_selector_all("#metrics tbody tr", "rs => rs.map(r => r.cells[0].textContent)")
    assert rows == ["rms_position_error_m", "max_position_error_m", "yaw_error_max_rad"]


def test_missing_folder_is_a_run_file_error(tmp_path):
    from quadsim.io.results import RunFileError

    with pytest.raises(RunFileError):
        write_report(tmp_path / "none")
