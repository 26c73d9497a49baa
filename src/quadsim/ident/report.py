"""Figures and the text report of an identification and of a validation (PNG, quadsim's plot style)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadsim.viz.plots import COLORS, _plt, _render

AXES = ("x", "y", "z")


def fit_figures(iv, flights, out_dir: str | Path) -> dict[str, Path]:
    """Measured vs predicted specific force and angular acceleration (first flight, 4 s), and the
    residual distribution per axis over all flights."""
    from quadsim.ident.identify import predicted
    from quadsim.ident.signals import Smoothing, flight_signals

    out = Path(out_dir)
    sm = Smoothing(**{"window": iv.diagnostics["smoothing"]["window_s"], "order": iv.diagnostics["smoothing"]["order"]})
    preds = [predicted(iv, flight_signals(f, sm)) for f in flights]
    paths = {}

    def series(plt):
        p = preds[0]
        sel = p["t"] < p["t"][0] + 4.0
        fig, axs = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
        for k in range(3):
            for col, (q, unit) in enumerate((("f", "m/s^2"), ("dw", "rad/s^2"))):
                ax = axs[k, col]
                ax.plot(p["t"][sel], p[f"{q}_meas"][sel, k], color=COLORS[7], label="measured")
                ax.plot(p["t"][sel], p[f"{q}_pred"][sel, k], color=COLORS[0], label="identified model")
                ax.set_ylabel(f"{'specific force' if q == 'f' else 'ang. acc.'} {AXES[k]} [{unit}]")
        axs[0, 0].legend()
        axs[2, 0].set_xlabel("t [s]")
        axs[2, 1].set_xlabel("t [s]")
        fig.suptitle(f"{p['name']}: measured vs predicted (FRD body axes)")
        return fig

    def residuals(plt):
        fig, axs = plt.subplots(2, 3, figsize=(10, 5))
        for row, (q, unit) in enumerate((("f", "m/s^2"), ("dw", "rad/s^2"))):
            for k in range(3):
                r = np.concatenate([p[f"{q}_meas"][:, k] - p[f"{q}_pred"][:, k] for p in preds])
                ax = axs[row, k]
                ax.hist(r, bins=80, color=COLORS[0])
                ax.set_title(f"{AXES[k]}: rms {np.sqrt(np.mean(r ** 2)):.3g} {unit}")
                ax.set_xlabel(f"residual [{unit}]")
        fig.suptitle("residuals per axis, all flights (top: specific force, bottom: angular acceleration)")
        return fig

    paths["fit_series"] = _render(_plt(), "fit_series", series, out, "png")
    paths["fit_residuals"] = _render(_plt(), "fit_residuals", residuals, out, "png")
    return paths


def validation_figures(vr, out_dir: str | Path) -> dict[str, Path]:
    """Position error vs horizon (median and p90 per method) and measured vs predicted windows."""
    out = Path(out_dir)
    s = vr.summary()
    h = np.array(vr.horizons)

    def errors(plt):
        fig, ax = plt.subplots(figsize=(6, 4))
        for c, (m, v) in zip(COLORS, s.items()):
            med = [100 * v[f"{x:g}s"]["position_median_m"] for x in h]
            p90 = [100 * v[f"{x:g}s"]["position_p90_m"] for x in h]
            ax.plot(h, med, "o-", color=c, label=f"{m} median")
            ax.plot(h, p90, "s--", color=c, label=f"{m} p90")
        ax.set_yscale("log")
        ax.set_xlabel("horizon [s]")
        ax.set_ylabel("position error [cm]")
        ax.set_title(f"open-loop prediction, {len(vr.windows)} windows")
        ax.legend(ncol=2)
        return fig

    def traces(plt):
        names = list(vr.traces)[:3]
        fig, axs = plt.subplots(len(names), 3, figsize=(10, 2.6 * max(len(names), 1)), squeeze=False)
        for r, name in enumerate(names):
            for w, tr in enumerate(vr.traces[name]):
                t, m, p = np.array(tr["t"]), np.array(tr["measured"]), np.array(tr["predicted"])
                for k in range(3):
                    ax = axs[r, k]
                    ax.plot(t, 100 * (m[:, k] - m[0, k]), color=COLORS[7], label="measured" if w == 0 else None)
                    ax.plot(t, 100 * (p[:, k] - m[0, k]), "--", color=COLORS[w % 8],
                            label="predicted" if w == 0 else None)
                    ax.set_ylabel(f"{name}: {'NED'[k]} [cm]")
            axs[r, 0].legend()
        for k in range(3):
            axs[-1, k].set_xlabel("time from window start [s]")
        fig.suptitle("measured vs predicted position (open loop, measured rotor speeds)")
        return fig

    paths = {"validation_errors": _render(_plt(), "validation_errors", errors, out, "png")}
    if vr.traces:
        paths["validation_traces"] = _render(_plt(), "validation_traces", traces, out, "png")
    return paths


def identification_report(iv, validation: Any | None = None) -> str:
    """Markdown report: values with uncertainties, checks, per-flight thrust bias, validation table."""
    from quadsim.ident.vehicle import PARAMETERS

    d = iv.diagnostics
    lines = [f"# Identified vehicle (base preset {iv.preset}, mass {iv.mass:g} kg)", "",
             f"Training flights: {', '.join(iv.flights)}. Identification wall time {d['wall_time_s']:.2f} s.", "",
             "| parameter | value | 1 sigma | unit | scenario key | method |", "|---|---|---|---|---|---|"]
    for k, e in iv.values.items():
        lines.append(f"| {k} | {e.value:.5g} | {e.sigma:.2g} | {e.unit} | {PARAMETERS[k][1]} | {e.method} |")
    lines += ["", "Thrust bias per flight (model thrust / accelerometer - 1): " +
              ", ".join(f"{n} {100 * b:+.2f} %" for n, b in d["thrust_bias_per_flight"].items()), ""]
    lines += ["Physical checks: " + ("all passed" if d["physical_checks"]["all_ok"] else "SOME FAILED") +
              f" (inertia / preset: {', '.join(f'{x:.2f}' for x in d['physical_checks']['inertia_over_preset'])})", ""]
    if iv.thrust_stand:
        ts = iv.thrust_stand
        lines += [f"Thrust stand ({ts['rows']} rows, {ts['rotors_on_stand']} rotors): k_F = "
                  f"{ts['thrust_coefficient']['value']:.4g} +- {ts['thrust_coefficient']['sigma']:.2g}; flight / stand = "
                  f"{d['thrust_coefficient_flight_over_stand']:.3f}", ""]
    if validation is not None:
        lines += [f"## Validation on {', '.join(sorted({w[0] for w in validation.windows}))}", "", validation.table(), ""]
    lines += ["Figures: fit_series.png, fit_residuals.png" + (", validation_errors.png, validation_traces.png"
                                                              if validation is not None else ""), ""]
    return "\n".join(lines)
