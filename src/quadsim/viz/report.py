"""``report.html``: one self-contained, offline HTML page per run (Plotly, inlined once).

The page shows the run's status, the metrics table of a closed-loop run, interactive time
histories of every panel of :func:`quadsim.viz.series.panels` (position, velocity, attitude,
rates, rotor speeds; commands, reference vs actual and tracking error when present), the 3D path
and the resolved scenario. ``plotly.min.js`` is inlined in the first figure; nothing is loaded
from the network (no script ``src``, no CDN, no MathJax).
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.viz.plots import COLORS
from quadsim.io.outdir import check_file, check_folder, output_lock, write_file
from quadsim.io.results import as_result
from quadsim.sim.result import SimResult
from quadsim.viz.series import WORLD_AXES, Panel, panels, title

#: File name of the report inside a run folder.
REPORT_NAME = "report.html"
_PLOTLY_CONFIG = {"displaylogo": False, "responsive": True, "toImageButtonOptions": {"format": "svg"}}
_MAX_POINTS = 20000  # rows per trace in the report; longer runs are strided (the files keep all)


def _stride(n: int) -> int:
    return max(1, int(np.ceil(n / _MAX_POINTS)))


def _panel_figure(run: SimResult, panel: Panel, idx: np.ndarray):
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    n = len(panel.rows)
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.04 if n > 2 else 0.08)
    t = run.t[idx]
    for r, row in enumerate(panel.rows, start=1):
        for k, s in enumerate(row.series):
            fig.add_trace(go.Scatter(x=t, y=s.values[idx], name=s.label, mode="lines",
                                     legendgroup=f"r{r}", showlegend=len(row.series) > 1,
                                     line={"color": COLORS[k % len(COLORS)], "width": 1.6,
                                           "dash": "dash" if s.dashed else "solid"}),
                          row=r, col=1)
        fig.update_yaxes(title_text=row.ylabel, row=r, col=1)
    fig.update_xaxes(title_text="t [s]", row=n, col=1)
    fig.update_layout(title=title(run, panel.title), height=170 + 190 * n if n > 1 else 380,
                      hovermode="x unified", template="plotly_white", margin={"l": 70, "r": 20, "t": 50, "b": 45})
    return fig


def _path_figure(run: SimResult, idx: np.ndarray):
    import plotly.graph_objects as go

    w = WORLD_AXES[run.frame]
    x, y, z = run["x"][idx], run["y"][idx], run["z"][idx]
    fig = go.Figure()
    fig.add_trace(go.Scatter3d(x=x, y=y, z=z, mode="lines", name="path",
                               line={"color": COLORS[0], "width": 5},
                               customdata=run.t[idx], hovertemplate="t = %{customdata:.3f} s<br>"
                               "x %{x:.4g} m<br>y %{y:.4g} m<br>z %{z:.4g} m<extra></extra>"))
    if run.has_reference:
        fig.add_trace(go.Scatter3d(x=run["x_ref"][idx], y=run["y_ref"][idx], z=run["z_ref"][idx], mode="lines",
                                   name="reference", line={"color": COLORS[1], "width": 3, "dash": "dash"}))
    fig.add_trace(go.Scatter3d(x=[x[0]], y=[y[0]], z=[z[0]], mode="markers", name="start",
                               marker={"color": COLORS[2], "size": 5}))
    fig.add_trace(go.Scatter3d(x=[x[-1]], y=[y[-1]], z=[z[-1]], mode="markers", name="end",
                               marker={"color": COLORS[3], "size": 5}))
    zaxis: dict[str, Any] = {"title": {"text": f"z ({w[2]}) [m]"}}
    if run.frame == "NED":
        zaxis["autorange"] = "reversed"  # down is down on the screen
    fig.update_layout(title=title(run, f"3D path, {run.frame}"), height=620, template="plotly_white",
                      scene={"xaxis": {"title": {"text": f"x ({w[0]}) [m]"}},
                             "yaxis": {"title": {"text": f"y ({w[1]}) [m]"}}, "zaxis": zaxis,
                             "aspectmode": "data"},
                      margin={"l": 10, "r": 10, "t": 50, "b": 10})
    return fig


def _fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return html.escape(json.dumps(v))
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, int):
        return str(v)
    return html.escape(str(v))


def _value_html(v: Any) -> str:
    """A scenario value as HTML: nested tables for objects, inline lists, matrices as grids."""
    if isinstance(v, dict):
        if not v:
            return "<em>{}</em>"
        rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{_value_html(x)}</td></tr>" for k, x in v.items())
        return f'<table class="kv">{rows}</table>'
    if isinstance(v, list):
        if v and all(isinstance(r, list) and all(not isinstance(c, (dict, list)) for c in r) for r in v):
            body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in v)
            return f'<table class="matrix">{body}</table>'
        if all(not isinstance(x, (dict, list)) for x in v):
            return "[" + ", ".join(_fmt(x) for x in v) + "]"
        return "".join(f'<div class="item">{_value_html(x)}</div>' for x in v)
    return _fmt(v)


def _metrics_html(metrics: dict[str, Any]) -> str:
    rows = []
    for k, v in metrics.items():
        if isinstance(v, dict):  # {"value": .., "unit": ..} is allowed too
            val, unit = v.get("value"), v.get("unit", "")
        else:
            val, unit = v, ""
        rows.append(f"<tr><th>{html.escape(str(k))}</th><td class='num'>{_fmt(val)}</td>"
                    f"<td>{html.escape(str(unit))}</td></tr>")
    return ('<table class="metrics" id="metrics"><thead><tr><th>metric</th><th>value</th><th>unit</th></tr>'
            f"</thead><tbody>{''.join(rows)}</tbody></table>")


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#222;background:#fafafa}
header{background:#1f2d3d;color:#fff;padding:14px 24px}
header h1{margin:0;font-size:1.4em} header p{margin:4px 0 0;opacity:.85}
main{max-width:1100px;margin:0 auto;padding:12px 24px 40px}
section{background:#fff;border:1px solid #e3e3e3;border-radius:6px;margin:14px 0;padding:10px 16px}
h2{font-size:1.1em;margin:6px 0 10px}
table{border-collapse:collapse;font-size:.9em}
table.facts th,table.metrics th,table.kv th{text-align:left;padding:2px 12px 2px 0;font-weight:600;vertical-align:top}
table.facts td,table.metrics td,table.kv td{padding:2px 12px 2px 0;vertical-align:top}
table.metrics{min-width:360px} table.metrics thead th{border-bottom:1px solid #ccc}
td.num{font-variant-numeric:tabular-nums;text-align:right}
table.matrix td{border:1px solid #ddd;padding:1px 6px;font-variant-numeric:tabular-nums}
table.kv table.kv{margin-left:4px;border-left:2px solid #eee;padding-left:6px}
.status-completed{color:#2a7a2a;font-weight:600} .status-other{color:#b00;font-weight:600}
nav a{margin-right:12px;color:#1f77b4;text-decoration:none}
.plot{margin:8px 0}
"""


def report_html(run) -> str:
    """The report page of a run as one HTML string (self-contained, offline).

    Parameters
    ----------
    run : SimResult or path of a run folder

    Returns
    -------
    str
        A complete HTML document with ``plotly.min.js`` inlined once.
    """
    import plotly

    run = as_result(run)
    idx = np.arange(0, len(run.t), _stride(len(run.t)))
    if idx[-1] != len(run.t) - 1:
        idx = np.append(idx, len(run.t) - 1)
    figs: list[tuple[str, str, Any]] = [(p.stem, p.title, _panel_figure(run, p, idx)) for p in panels(run)]
    figs.insert(1, ("path3d", f"3D path, {run.frame}", _path_figure(run, idx)))
    parts = []
    for i, (stem, _, fig) in enumerate(figs):
        parts.append(f'<section id="sec-{stem}"><div class="plot">' +
                     fig.to_html(full_html=False, include_plotlyjs=(i == 0), include_mathjax=False,
                                 div_id=f"plot-{stem}", config=_PLOTLY_CONFIG) + "</div></section>")
    status_cls = "status-completed" if run.completed else "status-other"
    s = run.summary()
    facts = [("status", f'<span class="{status_cls}">{html.escape(run.status.label)}</span>'
              + (f" ({html.escape(run.reason)})" if run.reason else "")),
             ("frame", f"{run.frame} (world {', '.join(WORLD_AXES[run.frame])})"),
             ("final time", f"{float(run.t[-1]):.6g} s"), ("rows", str(len(run.t))),
             ("rotors", str(run.n_rotors)),
             ("integrator", _fmt(s.get("integrator", ""))), ("attitude model", _fmt(s.get("attitude_model", ""))),
             ("scenario hash", _fmt(s.get("scenario_hash", ""))), ("quadsim", _fmt(s.get("quadsim_version", "")))]
    facts_html = "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in facts)
    nav = "".join(f'<a href="#sec-{stem}">{html.escape(t)}</a>' for stem, t, _ in figs)
    metrics = (f'<section id="sec-metrics"><h2>Metrics</h2>{_metrics_html(run.metrics)}</section>'
               if run.metrics else "")
    desc = run.scenario.get("description") or ""
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        '<link rel="icon" href="data:,">'
        f"<title>{html.escape(run.name)}: quadsim report</title><style>{_CSS}</style></head><body>"
        f"<header><h1>{html.escape(run.name)}</h1><p>{html.escape(desc)}</p></header><main>"
        f'<section id="sec-summary"><h2>Run</h2><table class="facts">{facts_html}</table>'
        f"<nav>{nav}</nav></section>{metrics}{''.join(parts)}"
        f'<section id="sec-scenario"><h2>Scenario</h2><details open><summary>resolved scenario</summary>'
        f"{_value_html(run.scenario)}</details></section>"
        f'<footer style="font-size:.8em;color:#777">Generated by quadsim; plotly.js {plotly.__version__} inlined.'
        "</footer></main></body></html>\n")


def write_report(run, out_dir=None) -> Path:
    """Write ``report.html`` for a run, atomically (a temporary file and a rename), holding the
    folder's output lock (:func:`quadsim.io.outdir.output_lock`), so it never lands in a folder
    that a ``quadsim fly`` is replacing.

    Parameters
    ----------
    run : SimResult or path of a run folder
        The flight. A folder path is read (``summary.json``, ``trajectory.*``).
    out_dir : str or Path, optional
        Where to write ``report.html``; default the run's own folder (required for a SimResult).

    Returns
    -------
    Path
        The report file.

    Raises
    ------
    RunFileError
        ``run`` is a folder that cannot be read.
    OutputError
        The folder is being written by another process, or cannot be written.
    ValueError
        No ``out_dir`` and the run has no folder.
    """
    if out_dir is None and not isinstance(run, SimResult):  # the run's own folder: read and write under its lock
        with output_lock(run, "report"):
            data = as_result(run)
            return write_file(Path(run) / REPORT_NAME, report_html(data), lock=False)
    data = as_result(run)
    folder = Path(out_dir) if out_dir is not None else data.folder
    if folder is None:
        raise ValueError("out_dir is required for a run that was not read from a folder")
    check_folder(folder, "report")
    folder.mkdir(parents=True, exist_ok=True)
    with output_lock(folder, "report"):
        return write_file(folder / REPORT_NAME, report_html(data), lock=False)


def write_report_file(run, path) -> Path:
    """Write the report of ``run`` to the file ``path`` atomically, holding its lock (its folder is
    created if needed; :func:`quadsim.io.outdir.write_file`).

    Parameters
    ----------
    run : SimResult or path of a run folder
        The flight.
    path : str or Path
        The HTML file to write.

    Returns
    -------
    Path
        ``path``.
    """
    check_file(path)
    return write_file(path, report_html(run))
