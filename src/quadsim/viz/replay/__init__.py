"""3D replay of one or more flights in the browser (three.js, bundled and pinned).

The page (``static/index.html`` + ``static/app.js``) draws each vehicle from its real geometry
(arms and rotors at the scenario's positions, props spinning with their direction and speed),
its trail, the reference path of a closed-loop run, a ground grid with the axes of the run's
frame, and canvas plots below synchronised with the time scrubber. Several runs are overlaid
in one scene or shown side by side.

Two ways to open it, same page:

* :class:`ReplayServer` serves it on the loopback interface (``127.0.0.1``), with three.js from
  ``static/vendor/`` (written by ``scripts/vendor_js.sh`` from the npm package);
* :func:`export_replay` writes it as one standalone HTML file: the data and every script
  inlined (three.js as ``data:`` modules of an import map), nothing loaded from the network.
"""

from __future__ import annotations

import base64
import json
import math
import re
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from quadsim.io.outdir import check_file, write_file
from quadsim.io.results import as_result
from quadsim.sim.result import REF_POSITION, SimResult
from quadsim.viz.geometry import vehicle_geometry
from quadsim.viz.series import panels

STATIC = Path(__file__).parent / "static"
VENDOR = STATIC / "vendor"
#: Samples per run sent to the page; longer runs are strided (first and last rows kept).
MAX_SAMPLES = 6000
#: Host the server binds: loopback only.
HOST = "127.0.0.1"
_CORE_IMPORT = "'./three.core.js'"
_CORE_ALIAS = "quadsim-three-core"
_CONTENT_TYPES = {".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8",
                  ".html": "text/html; charset=utf-8", ".json": "application/json", ".txt": "text/plain"}


def _runs(runs) -> list[SimResult]:
    if isinstance(runs, (str, Path, SimResult)) or not isinstance(runs, Iterable):
        runs = [runs]
    out = [as_result(r) for r in runs]
    if not out:
        raise ValueError("no runs to replay")
    return out


def _numbers(a: np.ndarray) -> list:
    """Floats with 7 significant digits (small JSON); NaN and inf become null."""
    flat = np.asarray(a, dtype=float).ravel()
    return [float(f"{v:.7g}") if math.isfinite(v) else None for v in flat.tolist()]


def _indices(n: int, max_samples: int) -> np.ndarray:
    stride = max(1, int(math.ceil(n / max_samples)))
    idx = np.arange(0, n, stride)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _run_payload(run: SimResult, label: str, max_samples: int) -> dict[str, Any]:
    idx = _indices(len(run.t), max_samples)
    geom = vehicle_geometry(run.scenario, run.frame)
    nr = run.n_rotors
    omega = (np.stack([run[f"omega_{i + 1}"][idx] for i in range(nr)], axis=1) if nr
             else np.zeros((len(idx), 0)))
    ref = (np.stack([run[c][idx] for c in REF_POSITION], axis=1) if run.has_reference else None)
    return {
        "name": run.name, "label": label, "frame": run.frame, "status": run.status.label, "reason": run.reason,
        "t": _numbers(run.t[idx]),
        "pos": _numbers(np.stack([run["x"], run["y"], run["z"]], axis=1)[idx]),
        "quat": _numbers(np.stack([run["qw"], run["qx"], run["qy"], run["qz"]], axis=1)[idx]),
        "n_rotors": nr, "omega": _numbers(omega),
        "ref": _numbers(ref) if ref is not None else None,
        "geometry": {"positions": geom.positions.tolist(), "spin": geom.spin.tolist(), "up": geom.up.tolist(),
                     "arm_length": geom.arm_length},
        "panels": [{"stem": p.stem, "title": p.title,
                    "rows": [{"ylabel": r.ylabel,
                              "series": [{"label": s.label, "dashed": s.dashed, "values": _numbers(s.values[idx])}
                                         for s in r.series]} for r in p.rows]} for p in panels(run)],
        "metrics": run.metrics,
    }


def _labels(runs: list[SimResult]) -> list[str]:
    labels = [r.name for r in runs]
    if len(set(labels)) < len(labels):  # same scenario twice: tell them apart by folder
        labels = [f"{r.name} [{r.folder.name if r.folder else i + 1}]" for i, r in enumerate(runs)]
    if len(set(labels)) < len(labels):
        labels = [f"{lab} #{i + 1}" for i, lab in enumerate(labels)]
    return labels


def replay_payload(runs, max_samples: int = MAX_SAMPLES) -> dict[str, Any]:
    """The data the replay page reads, as a JSON-ready dict.

    Parameters
    ----------
    runs : run folder path, SimResult, or a sequence of them
        The flights to replay together.
    max_samples : int, optional
        Most samples per run (longer runs are strided, first and last rows kept).

    Returns
    -------
    dict
        ``{"runs": [{"name", "label", "frame", "t", "pos" (n*3, run frame [m]), "quat" (n*4,
        w x y z, body to world), "omega" (n*N [rad/s]), "ref" (n*3 or None), "geometry",
        "panels", "metrics"}, ...]}``; arrays are flat, row-major.

    Raises
    ------
    RunFileError
        A run folder cannot be read or its vehicle cannot be drawn.
    """
    rs = _runs(runs)
    return {"format": 1, "runs": [_run_payload(r, lab, max_samples) for r, lab in zip(rs, _labels(rs))]}


def _json_for_script(obj: Any) -> str:
    # Inside <script>, "<" must not start "</script>" or "<!--": escape every "<" (valid JSON).
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")


def _data_url(js: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(js.encode("utf-8")).decode("ascii")


def _render(payload: dict[str, Any], importmap: dict[str, Any], app_tag: str) -> str:
    template = (STATIC / "index.html").read_text(encoding="utf-8")
    names = ", ".join(r["label"] for r in payload["runs"])
    parts = {"TITLE": f"quadsim replay: {names}".replace("&", "&amp;").replace("<", "&lt;"),
             "CSS": (STATIC / "style.css").read_text(encoding="utf-8"),
             "IMPORTMAP": json.dumps(importmap).replace("<", "\\u003c"),
             "DATA": _json_for_script(payload), "APP": app_tag}
    return re.sub(r"@@([A-Z]+)@@", lambda m: parts[m.group(1)], template)


def _vendored(name: str) -> str:
    path = VENDOR / name
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run scripts/vendor_js.sh after npm ci")
    return path.read_text(encoding="utf-8")


def replay_html(runs, standalone: bool = True, max_samples: int = MAX_SAMPLES) -> str:
    """The replay page as an HTML string.

    Parameters
    ----------
    runs : run folder path, SimResult, or a sequence of them
        The flights.
    standalone : bool, optional
        True: every script inlined (three.js as ``data:`` URLs in the import map), the file
        works alone and offline. False: scripts referenced under ``/static/`` (what
        :class:`ReplayServer` serves).
    max_samples : int, optional
        Most samples per run.

    Returns
    -------
    str
    """
    payload = replay_payload(runs, max_samples)
    if not standalone:
        importmap = {"imports": {"three": "/static/vendor/three.module.js",
                                 "three/addons/controls/OrbitControls.js": "/static/vendor/OrbitControls.js"}}
        return _render(payload, importmap, '<script type="module" src="/static/app.js"></script>')
    module = _vendored("three.module.js")
    if _CORE_IMPORT not in module:
        raise RuntimeError("unexpected three.module.js: it does not import ./three.core.js")
    importmap = {"imports": {
        "three": _data_url(module.replace(_CORE_IMPORT, f"'{_CORE_ALIAS}'")),
        _CORE_ALIAS: _data_url(_vendored("three.core.js")),
        "three/addons/controls/OrbitControls.js": _data_url(_vendored("OrbitControls.js")),
    }}
    app = (STATIC / "app.js").read_text(encoding="utf-8")
    if "</script" in app.lower():
        raise RuntimeError("app.js must not contain '</script'")
    return _render(payload, importmap, f'<script type="module">\n{app}\n</script>')


def export_replay(runs, path, max_samples: int = MAX_SAMPLES) -> Path:
    """Write the replay as one standalone HTML file (scripts and data inlined).

    Parameters
    ----------
    runs : run folder path, SimResult, or a sequence of them
        The flights.
    path : str or Path
        The HTML file to write, atomically and holding its lock (its folder is created if
        needed; :func:`quadsim.io.outdir.write_file`).
    max_samples : int, optional
        Most samples per run.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        ``path`` is a folder, its folder cannot be created, or another process is writing it.
    """
    check_file(path, "--export")  # before the work: a bad target is refused at once
    text = replay_html(runs, standalone=True, max_samples=max_samples)
    return write_file(path, text, key="--export")


class ReplayServer:
    """The replay page on a local web server (``http.server`` in a background thread).

    Binds :data:`HOST` (loopback only). ``GET /`` is the page, ``/static/...`` its scripts and
    three.js, ``/data.json`` the payload. Use as a context manager, or call :meth:`start` and
    :meth:`stop`.

    Parameters
    ----------
    runs : run folder path, SimResult, or a sequence of them
        The flights (read once, when the server is made).
    port : int, optional
        TCP port; 0 (default) lets the system choose a free one (see :attr:`port`).
    max_samples : int, optional
        Most samples per run.

    Raises
    ------
    OSError
        The port cannot be bound (in use, not permitted).
    RunFileError
        A run folder cannot be read.
    """

    def __init__(self, runs, port: int = 0, max_samples: int = MAX_SAMPLES) -> None:
        self._page = replay_html(runs, standalone=False, max_samples=max_samples).encode("utf-8")
        self._data = _json_for_script(replay_payload(runs, max_samples)).encode("utf-8")
        self._httpd = ThreadingHTTPServer((HOST, int(port)), self._handler())
        self._httpd.daemon_threads = True
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        """The bound TCP port."""
        return int(self._httpd.server_address[1])

    @property
    def url(self) -> str:
        """``http://127.0.0.1:PORT/``."""
        return f"http://{HOST}:{self.port}/"

    def start(self) -> "ReplayServer":
        """Serve in a daemon thread; returns self."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.1},
                                            name="quadsim-replay", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the socket (idempotent)."""
        if self._thread is not None:
            self._httpd.shutdown()
            self._thread.join(timeout=5)
            self._thread = None
        self._httpd.server_close()

    def __enter__(self) -> "ReplayServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _handler(self):
        page, data, static = self._page, self._data, STATIC.resolve()

        class Handler(BaseHTTPRequestHandler):
            server_version = "quadsim-replay"

            def log_message(self, format, *args):  # noqa: A002 - no prints below the CLI
                pass

            def _send(self, status: int, body: bytes, ctype: str, head: bool) -> None:
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                if not head:
                    self.wfile.write(body)

            def _route(self, head: bool) -> None:
                path = self.path.split("?", 1)[0].split("#", 1)[0]
                if path in ("/", "/index.html"):
                    return self._send(HTTPStatus.OK, page, _CONTENT_TYPES[".html"], head)
                if path == "/data.json":
                    return self._send(HTTPStatus.OK, data, _CONTENT_TYPES[".json"], head)
                if path.startswith("/static/"):
                    target = (static / path[len("/static/"):]).resolve()
                    if target.is_file() and target.is_relative_to(static):
                        ctype = _CONTENT_TYPES.get(target.suffix, "application/octet-stream")
                        return self._send(HTTPStatus.OK, target.read_bytes(), ctype, head)
                self._send(HTTPStatus.NOT_FOUND, b"not found\n", _CONTENT_TYPES[".txt"], head)

            def do_GET(self):  # noqa: N802 - http.server API
                self._route(head=False)

            def do_HEAD(self):  # noqa: N802
                self._route(head=True)

        return Handler


__all__ = ["ReplayServer", "export_replay", "replay_html", "replay_payload", "MAX_SAMPLES", "HOST"]
