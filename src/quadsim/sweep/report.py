"""Summary and figures of a sweep, rebuilt from ``OUT/runs.parquet`` alone (no simulation).

``OUT/summary.json``: counts per status, completeness (missing and duplicated run ids) and, for
every final-state, metric and numeric varied column, statistics over the completed runs (count,
mean, std, min, max, 5/25/50/75/95 % quantiles). ``OUT/figures/``: ``histograms.png`` (final
state and metrics), ``scatter.png`` (each varied key against each of them) and
``success_rate.png`` (fraction of completed runs per bin of each varied key).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.sweep import dataset
from quadsim.sweep.montecarlo import FINAL_COLUMNS

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
#: Bins of the success-rate figure for a continuous varied key.
SUCCESS_BINS = 10
#: At most this many columns per figure axis (the first ones).
MAX_PANELS = 8
COMPLETED = "completed"
#: Units of the metrics (:mod:`quadsim.sim.metrics`), for the figure labels; step metrics by their last part.
METRIC_UNITS = {"rms_position_error": "m", "max_position_error": "m", "final_position_error": "m",
                "max_tilt_deg": "deg", "saturation_time": "s", "saturation_fraction": "fraction of the run",
                "control_effort": "rad/s", "min_altitude": "m", "limits_violated": "count", "rise_time": "s",
                "settling_time": "s", "overshoot": "%"}


def label(column: str) -> str:
    """``column [unit]`` for a figure axis: final state, metric or varied scenario key (``vehicle.mass [kg]``)."""
    from quadsim.io.schema import UNITS
    from quadsim.sim.result import STATE_COLUMNS

    if column.startswith("final_"):
        unit = dict(STATE_COLUMNS).get(column[len("final_"):])
    elif column in METRIC_UNITS or column.rsplit(".", 1)[-1] in METRIC_UNITS:
        unit = METRIC_UNITS.get(column, METRIC_UNITS.get(column.rsplit(".", 1)[-1]))
        if column.endswith("steady_state_error"):
            unit = None
    else:
        unit = UNITS.get(re.sub(r"\[\d+\]", "", column))
    return f"{column} [{unit}]" if unit else column


def write_report(out: str | Path, *, sweep=None, meta: dict[str, Any] | None = None, figures: bool = True,
                 repairs: list[str] | None = None, on_repair=None) -> dict[str, Any]:
    """Write ``summary.json`` (and the figures) of ``out``; returns the summary.

    Without ``meta`` (``quadsim sweep --report``) the folder is locked and its dataset checked
    and repaired first (:func:`dataset.verify`, whose messages go to ``on_repair``); with it
    (the end of a sweep) the caller holds the lock and has checked. ``summary["repairs"]``
    lists what was repaired.
    """
    out = Path(out)
    if meta is not None:
        return _write(out, meta, figures, list(repairs or []))
    with dataset.locked(out):
        meta = dataset.read_sweep_json(out)
        if meta is None:
            from quadsim.sweep.spec import SweepError

            raise SweepError("--report", f"{out} has no {dataset.SWEEP_JSON}: not a sweep folder")
        sweep = sweep if sweep is not None else dataset.recorded_sweep(out, meta)
        checked = dataset.verify(out, sweep, meta, on_repair)
        return _write(out, meta, figures, checked.repairs)


def _write(out: Path, meta: dict[str, Any], figures: bool, repairs: list[str]) -> dict[str, Any]:
    df = dataset.read_runs(out).to_pandas()
    summary = summarize(df, meta)
    summary["repairs"] = repairs
    dataset.write_json(out / dataset.SUMMARY_JSON, summary)
    if figures and len(df) and "status" in df:
        write_figures(df, meta, out / "figures")
    return summary


def value_columns(df, meta: dict[str, Any]) -> list[str]:
    """Outcome columns: the metrics, then the final state (without the time)."""
    metrics = [m for m in meta.get("metric_names", []) if m in df]
    return metrics + [c for c in FINAL_COLUMNS if c != "final_t" and c in df]


def numeric_parameters(df, meta: dict[str, Any]) -> list[str]:
    """Varied keys whose column is numeric."""
    import pandas as pd

    return [k for k in meta.get("varied_keys", []) if k in df and pd.api.types.is_numeric_dtype(df[k])
            and not pd.api.types.is_bool_dtype(df[k])]


def summarize(df, meta: dict[str, Any]) -> dict[str, Any]:
    """The content of ``summary.json`` for the rows ``df`` (a pandas DataFrame)."""
    n_total = int(meta["n_runs"])
    ids = df["run_id"].to_numpy() if "run_id" in df else np.array([], dtype=np.int64)
    unique = ids[dataset.first_occurrences(ids)]
    status = df["status"] if "status" in df else None
    counts = {str(k): int(v) for k, v in status.value_counts().sort_index().items()} if status is not None else {}
    out: dict[str, Any] = {
        "sweep_hash": meta["sweep_hash"],
        "n_runs": n_total,
        "n_rows": int(len(ids)),
        "complete": bool(len(unique) == n_total and len(ids) == n_total),
        "missing": int(n_total - len(unique)),
        "duplicated": int(len(ids) - len(unique)),
        "status_counts": counts,
        "success_rate": (counts.get(COMPLETED, 0) / len(ids)) if len(ids) else None,
        "varied_keys": meta.get("varied_keys", []),
        "fly_command": meta.get("fly_command"),
    }
    if status is not None and len(df):
        bad = df[status != COMPLETED]
        reasons = bad["reason"].str.replace(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", regex=True).value_counts()
        out["failure_reasons"] = {str(k): int(v) for k, v in reasons.head(10).items()}
        ok = df[status == COMPLETED]
        out["statistics"] = {c: _stats(ok[c].to_numpy(dtype=float)) for c in value_columns(df, meta)}
        out["parameters"] = {k: _stats(df[k].to_numpy(dtype=float)) for k in numeric_parameters(df, meta)}
    return out


def _stats(x: np.ndarray) -> dict[str, float | int | None]:
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return {"count": 0}
    q = np.quantile(x, QUANTILES)
    out: dict[str, Any] = {"count": int(len(x)), "mean": float(x.mean()), "std": float(x.std(ddof=1)) if len(x) > 1 else 0.0,
                           "min": float(x.min()), "max": float(x.max())}
    out.update({f"q{round(p * 100):02d}": float(v) for p, v in zip(QUANTILES, q)})
    return out


def write_figures(df, meta: dict[str, Any], folder: Path) -> list[Path]:
    """Histograms, parameter-vs-outcome scatter and success rate per bin (PNG, matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    ok = df[df["status"] == COMPLETED]
    values = value_columns(df, meta)[: 2 * MAX_PANELS]
    params = numeric_parameters(df, meta)[:MAX_PANELS]
    written = []

    ncol = min(4, max(1, len(values)))
    nrow = max(1, math.ceil(len(values) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.6 * nrow), squeeze=False)
    for ax, c in zip(axes.flat, values):
        x = ok[c].to_numpy(dtype=float)
        x = x[np.isfinite(x)]
        if len(x):
            ax.hist(x, bins=min(50, max(5, int(np.sqrt(len(x))))), color="#4477aa")
        ax.set_title(c, fontsize=9)
        ax.set_xlabel(label(c), fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(values):]:
        ax.axis("off")
    fig.suptitle(f"{len(ok)} completed of {len(df)} runs", fontsize=10)
    fig.tight_layout()
    written.append(_save(fig, folder / "histograms.png"))

    if params and values:
        shown = values[:MAX_PANELS]
        fig, axes = plt.subplots(len(shown), len(params), figsize=(2.8 * len(params), 2.2 * len(shown)),
                                 squeeze=False)
        sample = ok.sample(n=min(len(ok), 5000), random_state=0) if len(ok) else ok
        for i, c in enumerate(shown):
            for j, k in enumerate(params):
                ax = axes[i, j]
                ax.scatter(sample[k], sample[c], s=2, alpha=0.4, color="#4477aa", rasterized=True)
                ax.tick_params(labelsize=6)
                if i == len(shown) - 1:
                    ax.set_xlabel(label(k), fontsize=8)
                if j == 0:
                    ax.set_ylabel(label(c), fontsize=8)
        fig.tight_layout()
        written.append(_save(fig, folder / "scatter.png"))

    keys = [k for k in meta.get("varied_keys", []) if k in df][:MAX_PANELS]
    if keys:
        fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 2.6), squeeze=False)
        success = (df["status"] == COMPLETED).to_numpy()
        for ax, k in zip(axes.flat, keys):
            labels, rate, count = _success_by_bin(df[k], success)
            ax.bar(range(len(labels)), rate, color="#228833")
            ax.set_xticks(range(len(labels)), labels, rotation=60, fontsize=6)
            ax.set_ylim(0, 1.05)
            ax.set_title(k, fontsize=9)
            ax.set_xlabel(label(k), fontsize=8)
            ax.set_ylabel("success rate (fraction completed)", fontsize=8)
        fig.tight_layout()
        written.append(_save(fig, folder / "success_rate.png"))
    return written


def _success_by_bin(col, success: np.ndarray) -> tuple[list[str], list[float], list[int]]:
    import pandas as pd

    values = col.to_numpy()
    numeric = pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col)
    if numeric and len(np.unique(values)) > SUCCESS_BINS:
        x = values.astype(float)
        edges = np.linspace(np.nanmin(x), np.nanmax(x), SUCCESS_BINS + 1)
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, SUCCESS_BINS - 1)
        labels = [f"{edges[b]:.3g}" for b in range(SUCCESS_BINS)]
        groups = [idx == b for b in range(SUCCESS_BINS)]
    else:
        uniq = list(dict.fromkeys(sorted(map(str, values))))
        text = np.array([str(v) for v in values])
        labels = uniq
        groups = [text == u for u in uniq]
    rate = [float(success[g].mean()) if g.any() else 0.0 for g in groups]
    return labels, rate, [int(g.sum()) for g in groups]


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path

