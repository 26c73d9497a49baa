"""Fixtures of the viz tests: real run folders, synthetic closed-loop ones, a headless browser.

Browser tests use the system Chromium (Debian package ``chromium``, path overridable with
``QUADSIM_CHROMIUM``) driven by Playwright for Python; no browser download. Screenshots go to
``out/test-artifacts/`` (gitignored; override with ``QUADSIM_TEST_ARTIFACTS``).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("QUADSIM_CHROMIUM", "/usr/bin/chromium")
# Software WebGL (SwiftShader) in headless Chromium on machines without a GPU.
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
                 "--no-sandbox"]


def pytest_configure(config):
    config.addinivalue_line("markers", "viz: visualisation tests (report, replay; some use a headless browser)")


def pytest_collection_modifyitems(items):
    for item in items:
        if "tests/viz/" in str(item.fspath).replace(os.sep, "/"):
            item.add_marker(pytest.mark.viz)


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Folder for screenshots and HTML files a person can look at after the run."""
    path = Path(os.environ.get("QUADSIM_TEST_ARTIFACTS", ROOT / "out" / "test-artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def _fly(name: str, out: Path) -> Path:
    from quadsim.io.results import write_results
    from quadsim.io.scenario import load_scenario
    from quadsim.run import simulate

    write_results(simulate(load_scenario(name)), out)
    return out


@pytest.fixture(scope="session")
def runs_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("runs")


@pytest.fixture(scope="session")
def medke6(runs_root) -> Path:
    """A real open-loop run folder, ENU/FLU, '+' layout, 1501 rows."""
    return _fly("medke-6", runs_root / "medke-6")


@pytest.fixture(scope="session")
def flip(runs_root) -> Path:
    """A real open-loop run folder, NED/FRD, a flip and a climb."""
    return _fly("flip", runs_root / "flip")


def quat_from_euler(roll, pitch, yaw) -> np.ndarray:
    """Hamilton (w, x, y, z), body to world, ZYX Euler (model-spec 1.4), shape (n, 4)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=1)


#: The synthetic circle: radius [m], angular rate [rad/s], altitude [m], duration [s], rows.
CIRCLE = {"radius": 2.0, "rate": 2 * math.pi / 4.0, "altitude": 1.5, "duration": 6.0, "rows": 12001}


def make_circle_run(template: Path, out: Path, lag: float = 0.15) -> Path:
    """A closed-loop-like run folder flying a horizontal circle, from a real run's summary.

    The summary (scenario, vehicle geometry, frame NED) is copied from ``template``; the
    trajectory is written anew: a circle of radius ``CIRCLE["radius"]`` at constant altitude,
    yaw along the tangent, banked into the turn, with reference columns leading by ``lag`` s
    and a ``metrics`` dict. Only ``trajectory.csv`` is written (the CSV reader path).
    """
    out.mkdir(parents=True, exist_ok=True)
    summary = json.loads((template / "summary.json").read_text())
    assert summary["frame"] == "NED"
    R, w, h, T, n = (CIRCLE[k] for k in ("radius", "rate", "altitude", "duration", "rows"))
    t = np.linspace(0.0, T, n)
    th = w * t
    x, y, z = R * np.cos(th), R * np.sin(th), np.full(n, -h)
    vx, vy, vz = -R * w * np.sin(th), R * w * np.cos(th), np.zeros(n)
    yaw = np.arctan2(vy, vx)
    roll = np.full(n, math.atan(R * w * w / 9.81))  # banked into the (clockwise-from-above) turn
    pitch = np.zeros(n)
    q = quat_from_euler(roll, pitch, yaw)
    rows = {"t": t, "x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz,
            "u": np.full(n, R * w), "v": np.zeros(n), "w": np.zeros(n),
            "roll": roll, "pitch": pitch, "yaw": yaw,
            "qw": q[:, 0], "qx": q[:, 1], "qy": q[:, 2], "qz": q[:, 3],
            "p": np.zeros(n), "q": np.full(n, w * math.sin(roll[0])), "r": np.full(n, w * math.cos(roll[0]))}
    for i in range(4):
        rows[f"omega_{i + 1}"] = 400.0 + 15.0 * np.sin(th + i * math.pi / 2)
    thr = w * (t + lag)
    rows.update({"x_ref": R * np.cos(thr), "y_ref": R * np.sin(thr), "z_ref": np.full(n, -h),
                 "yaw_ref": np.arctan2(np.cos(thr), -np.sin(thr))})
    cols = list(rows)
    np.savetxt(out / "trajectory.csv", np.column_stack([rows[c] for c in cols]), delimiter=",",
               header=",".join(cols), comments="", fmt="%.17g")
    summary.update({"final_time": T, "rows": n, "status": "completed",
                    "metrics": {"rms_position_error_m": float(R * 2 * math.sin(w * lag / 2)),
                                "max_position_error_m": float(R * 2 * math.sin(w * lag / 2)),
                                "settling_time_s": 0.0, "laps": T * w / (2 * math.pi)}})
    summary["scenario"] = dict(summary["scenario"], name="circle", description="synthetic circle, closed loop")
    summary["units"] = dict(summary.get("units", {}), x_ref="m", y_ref="m", z_ref="m", yaw_ref="rad")
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return out


@pytest.fixture(scope="session")
def circle(runs_root, flip) -> Path:
    """Synthetic circular closed-loop run (NED, 12001 rows, ref columns, metrics; CSV only)."""
    return make_circle_run(flip, runs_root / "circle")


@pytest.fixture(scope="session")
def figure8(runs_root) -> Path:
    """A real closed-loop run: the built-in figure-8 with the geometric controller (Crazyflie)."""
    return _fly("figure8-geometric", runs_root / "figure8-geometric")


@pytest.fixture(scope="session")
def controlled(runs_root, medke6) -> Path:
    """A real run folder (medke-6, ENU) with reference columns and metrics added (Parquet + CSV)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = runs_root / "medke-6-ctrl"
    shutil.copytree(medke6, out)
    table = pq.read_table(out / "trajectory.parquet")
    t = table.column("t").to_numpy()
    extra = {"x_ref": table.column("x").to_numpy() + 0.05 * np.sin(3 * t),
             "y_ref": table.column("y").to_numpy() - 0.02,
             "z_ref": table.column("z").to_numpy() + 0.01 * t,
             "yaw_ref": table.column("yaw").to_numpy() + 0.1,
             "thrust_cmd": np.full(t.shape, 6.4)}
    for name, values in extra.items():
        table = table.append_column(pa.field(name, pa.float64()), pa.array(values))
    pq.write_table(table, out / "trajectory.parquet")
    cols = table.column_names
    np.savetxt(out / "trajectory.csv", np.column_stack([table.column(c).to_numpy() for c in cols]),
               delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    summary = json.loads((out / "summary.json").read_text())
    summary["metrics"] = {"rms_position_error_m": 0.0412, "max_position_error_m": 0.0707,
                          "yaw_error_max_rad": {"value": 0.1, "unit": "rad"}}
    summary["units"].update({"x_ref": "m", "y_ref": "m", "z_ref": "m", "yaw_ref": "rad", "thrust_cmd": "N"})
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return out


# ------------------------------------------------------------------ browser
@pytest.fixture(scope="session")
def browser():
    """Headless system Chromium via Playwright (skipped, with the reason, if either is missing)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip extra 'viz')")
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM}: apt-get install -y chromium (or set QUADSIM_CHROMIUM)")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


LOCAL = ("file:", "data:", "blob:", "http://127.0.0.1:")


class PageLog:
    """Console errors, page errors, requests and blocked requests of one page."""

    def __init__(self, page) -> None:
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.blocked: list[str] = []
        page.on("console", lambda m: self.errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        page.on("request", lambda r: self.requests.append(r.url))
        page.route("**/*", self._route)

    def _route(self, route) -> None:
        # Offline: anything not local (file:, data:, blob:, the loopback server) is aborted.
        url = route.request.url
        if url.startswith(LOCAL):
            route.continue_()
        else:
            self.blocked.append(url)
            route.abort()

    def assert_clean(self) -> None:
        """No console error, no page error, nothing requested from the network."""
        assert self.errors == [], self.errors
        assert self.blocked == [], self.blocked
        assert all(u.startswith(LOCAL) for u in self.requests), self.requests


@pytest.fixture
def page(browser):
    """A fresh 1400 x 1000 offline page; yields (page, log)."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    log = PageLog(pg)
    try:
        yield pg, log
    finally:
        ctx.close()


def _image_stats(png: bytes) -> tuple[float, int]:
    import io

    from matplotlib import image

    img = image.imread(io.BytesIO(png), format="png")[..., :3]
    colours = np.unique((img.reshape(-1, 3) * 255).astype(np.uint8), axis=0)
    return float(img.mean(axis=2).std()), int(len(colours))


@pytest.fixture(scope="session")
def image_stats():
    """Function PNG bytes -> (std of grey levels, number of distinct colours)."""
    return _image_stats
