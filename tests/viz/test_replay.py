"""3D replay: payload, standalone export, local server, and the page in headless Chromium."""

from __future__ import annotations

import re
import urllib.error
import urllib.request

import numpy as np
import pytest

from quadsim.viz.replay import MAX_SAMPLES, ReplayServer, export_replay, replay_payload
from quadsim.io.results import read_results as load_run

# Positions are sent with 7 significant digits; the page interpolates linearly between samples.
POS_TOL = 1e-5  # m, for a run sent at full resolution
STRIDED_TOL = 2e-4  # m, for a strided run (chord vs arc of the 2 m circle over 2 rows)


def _expected_position(run, t):
    return np.array([np.interp(t, run.t, run[c]) for c in "xyz"])


def test_payload_carries_geometry_trajectory_and_panels(medke6, circle):
    p = replay_payload([medke6, circle])
    a, b = p["runs"]
    assert a["frame"] == "ENU" and b["frame"] == "NED" and a["n_rotors"] == 4
    assert len(a["t"]) == 1501 and len(a["pos"]) == 3 * 1501 and len(a["quat"]) == 4 * 1501
    assert a["geometry"]["spin"] == [1, -1, 1, -1] and a["geometry"]["up"] == [0, 0, 1]
    np.testing.assert_allclose(a["geometry"]["positions"][1], [0, -0.23, 0], atol=1e-15)  # rotor 2 right: -y in FLU
    assert a["ref"] is None and b["ref"] is not None
    assert len(b["t"]) <= MAX_SAMPLES + 1 and b["t"][0] == 0 and b["t"][-1] == 6.0  # strided, ends kept
    assert [x["stem"] for x in b["panels"]][-2:] == ["tracking", "tracking_error"]


def test_same_scenario_twice_gets_distinct_labels(medke6):
    p = replay_payload([medke6, medke6])
    assert len({r["label"] for r in p["runs"]}) == 2


def test_export_is_one_standalone_file(medke6, tmp_path):
    path = export_replay(medke6, tmp_path / "sub" / "replay.html")
    text = path.read_text()
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I)
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:)?//", text, re.I)
    assert text.count("data:text/javascript;base64,") == 3  # three.module, three.core, OrbitControls


def test_server_serves_page_static_and_nothing_else(medke6):
    with ReplayServer(medke6) as srv:
        assert srv.url.startswith("http://127.0.0.1:") and srv.port > 0
        page = urllib.request.urlopen(srv.url, timeout=5).read().decode()
        assert '"three":"/static/vendor/three.module.js"' in page.replace(" ", "")
        js = urllib.request.urlopen(srv.url + "static/vendor/three.module.js", timeout=5)
        assert js.headers["Content-Type"].startswith("text/javascript")
        for bad in ("static/../__init__.py", "static/%2e%2e/__init__.py", "nope"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(srv.url + bad, timeout=5)
            assert err.value.code == 404
    with pytest.raises(OSError):  # stopped: the port is closed
        urllib.request.urlopen(srv.url, timeout=2)


def _open(pg, url):
    pg.goto(url)
    pg.wait_for_function("window.quadsimReplay && window.quadsimReplay.ready", timeout=30000)
    pg.wait_for_function("window.quadsimReplay.state().frames > 2", timeout=30000)


def _scrub(pg, t):
    """Move the time scrubber as a user does (value + input event)."""
    pg.locator("#scrubber").fill(repr(float(t)))
    pg.wait_for_function(f"Math.abs(window.quadsimReplay.state().t - {t}) < 1e-9", timeout=5000)
    pg.wait_for_timeout(100)  # a frame or two


def _canvas_not_blank(pg, image_stats, index=0):
    png = pg.locator(".view canvas").nth(index).screenshot()
    std, colours = image_stats(png)
    assert std > 0.03 and colours > 100, (std, colours)


def test_replay_of_a_real_run_in_chromium(page, medke6, artifacts, image_stats):
    pg, log = page
    run = load_run(medke6)
    with ReplayServer(medke6) as srv:
        _open(pg, srv.url)
        _canvas_not_blank(pg, image_stats)
        for frac in (0.0, 0.37, 0.81, 1.0):
            t = frac * run.t[-1]
            _scrub(pg, t)
            st = pg.evaluate("window.quadsimReplay.state()")
            np.testing.assert_allclose(st["runs"][0]["position"], _expected_position(run, t), atol=POS_TOL)
        k = 1100  # attitude at a logged row, up to the quaternion's sign
        _scrub(pg, run.t[k])
        q = np.array(pg.evaluate("window.quadsimReplay.state()")["runs"][0]["quaternion"])
        q_log = np.array([run[c][k] for c in ("qw", "qx", "qy", "qz")])
        assert abs(q @ q_log) == pytest.approx(1.0, abs=1e-6)
        pg.screenshot(path=str(artifacts / "replay-medke-6.png"))
        log.assert_clean()


def test_play_advances_time_and_spins_the_rotors_their_way(page, flip, artifacts):
    pg, log = page
    with ReplayServer(flip) as srv:
        _open(pg, srv.url)
        _scrub(pg, 0.2)
        pg.select_option("#speed", "0.5")
        pg.click("#play")
        pg.wait_for_timeout(800)
        st = pg.evaluate("window.quadsimReplay.state()")
        assert st["playing"] and st["speed"] == 0.5 and st["t"] > 0.2 + 0.1
        spin = replay_payload(flip)["runs"][0]["geometry"]["spin"]
        phase = st["runs"][0]["propPhase"]
        assert all(p * s > 0 for p, s in zip(phase, spin)), (phase, spin)  # +1 turns counter-clockwise
        pg.click("#play")  # pause
        t_paused = pg.evaluate("window.quadsimReplay.state().t")
        pg.wait_for_timeout(300)
        assert pg.evaluate("window.quadsimReplay.state().t") == t_paused
        _scrub(pg, 1.05)
        pg.screenshot(path=str(artifacts / "replay-flip.png"))
        log.assert_clean()


def test_plots_are_synchronised_and_seek_on_click(page, medke6):
    pg, log = page
    with ReplayServer(medke6) as srv:
        _open(pg, srv.url)
        stems = pg.eval_on_selector_all(".plot", "els => els.map(e => e.dataset.stem)")
        assert stems == ["position", "velocity", "attitude", "rates", "rotor_speeds"]
        box = pg.locator('.plot[data-stem="position"] canvas').first.bounding_box()
        pg.mouse.click(box["x"] + 62 + 0.5 * (box["width"] - 62 - 12), box["y"] + 60)  # middle of the time axis
        t = pg.evaluate("window.quadsimReplay.state().t")
        assert t == pytest.approx(0.75, abs=0.01)
        assert float(pg.locator("#scrubber").input_value()) == pytest.approx(t)
        log.assert_clean()


def test_circle_closed_loop_flies_its_path(page, circle, artifacts, image_stats):
    """The synthetic circle: the vehicle is where the log says, with the reference path drawn."""
    pg, log = page
    run = load_run(circle)
    with ReplayServer(circle) as srv:
        _open(pg, srv.url)
        assert pg.locator(".plot[data-stem=tracking]").count() == 1
        assert "reference path" in pg.locator("#legend").inner_text()
        pg.select_option("#camera", "orbit")
        for t in (0.0, 1.234, 3.0, 5.5):
            _scrub(pg, t)
            st = pg.evaluate("window.quadsimReplay.state()")
            np.testing.assert_allclose(st["runs"][0]["position"], _expected_position(run, t), atol=STRIDED_TOL)
        _canvas_not_blank(pg, image_stats)
        pg.screenshot(path=str(artifacts / "replay-circle-orbit.png"))
        pg.select_option("#camera", "follow")
        _scrub(pg, 2.2)
        pg.screenshot(path=str(artifacts / "replay-circle-follow.png"))
        log.assert_clean()


def test_figure8_geometric_run_flies_its_path_in_chromium(page, figure8, artifacts, image_stats):
    """The issue's check: `view` on the real figure-8 run shows the vehicle on the path."""
    pg, log = page
    run = load_run(figure8)
    assert run.has_reference
    with ReplayServer(figure8) as srv:
        _open(pg, srv.url)
        assert "reference path" in pg.locator("#legend").inner_text()
        pg.select_option("#camera", "orbit")
        for t in (0.0, 4.321, 10.0, 17.5):
            _scrub(pg, t)
            st = pg.evaluate("window.quadsimReplay.state()")
            np.testing.assert_allclose(st["runs"][0]["position"], _expected_position(run, t), atol=STRIDED_TOL)
        _canvas_not_blank(pg, image_stats)
        pg.screenshot(path=str(artifacts / "replay-figure8-geometric.png"))
        log.assert_clean()


def test_several_runs_overlaid_and_side_by_side(page, flip, circle, medke6, artifacts, image_stats):
    pg, log = page
    with ReplayServer([circle, flip, medke6]) as srv:
        _open(pg, srv.url)
        st = pg.evaluate("window.quadsimReplay.state()")
        assert st["views"] == 1 and [r["name"] for r in st["runs"]] == ["circle", "flip", "medke-6"]
        assert st["t1"] == 6.0  # the longest run
        _scrub(pg, 1.2)
        pg.screenshot(path=str(artifacts / "replay-overlay.png"))
        pg.select_option("#layout", "split")
        pg.wait_for_function("window.quadsimReplay.state().views === 3")
        _scrub(pg, 1.2)
        for i in range(3):
            _canvas_not_blank(pg, image_stats, i)
        runs = {r["name"]: r for r in pg.evaluate("window.quadsimReplay.state()")["runs"]}
        np.testing.assert_allclose(runs["flip"]["position"], _expected_position(load_run(flip), 1.2), atol=POS_TOL)
        pg.screenshot(path=str(artifacts / "replay-side-by-side.png"))
        log.assert_clean()


def test_exported_file_replays_offline(page, circle, tmp_path, artifacts, image_stats):
    pg, log = page
    path = export_replay(circle, tmp_path / "circle.html")
    _open(pg, path.as_uri())
    _scrub(pg, 3.0)
    _canvas_not_blank(pg, image_stats)
    np.testing.assert_allclose(pg.evaluate("window.quadsimReplay.state()")["runs"][0]["position"],
                               _expected_position(load_run(circle), 3.0), atol=STRIDED_TOL)
    pg.screenshot(path=str(artifacts / "replay-export-circle.png"))
    log.assert_clean()
    assert not any(u.startswith("http") for u in log.requests)
