"""Controller comparison: one closed-loop scenario flown by each built-in controller.

:func:`compare_controllers` flies the scenario once per controller type (the scenario's
``controller.type`` overridden, everything else as given) and writes one figure and one table
of the tracking metrics (``quadsim compare``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadsim.io.outdir import staged_output
from quadsim.io.scenario import load_scenario
from quadsim.run import simulate

if TYPE_CHECKING:
    from quadsim.sim.result import SimResult

#: What a comparison folder holds.
COMPARE_FOLDER = ("comparison.md", "comparison.csv", "comparison.png")
#: The metrics of the table, with their units.
METRICS = (("rms_position_error", "m"), ("max_position_error", "m"), ("final_position_error", "m"),
           ("max_tilt_deg", "deg"), ("saturation_time", "s"), ("control_effort", "rad/s"))


def compare_controllers(source: str | Path | dict[str, Any], out_dir: str | Path,
                        kinds: tuple[str, ...] = ("pid", "lqr", "geometric"),
                        overrides: list[str] | tuple[str, ...] = (), progress: Callable[[str], None] | None = None,
                        compiling: Callable[[bool], None] | None = None) -> dict[str, Any]:
    """Fly one closed-loop scenario with each controller in ``kinds``; write one figure and a table.

    Parameters
    ----------
    source : str, Path or dict
        A closed-loop scenario: TOML path, built-in name (e.g. ``compare-figure8``) or raw data.
    out_dir : str or Path
        The folder of the comparison, written as one transaction
        (:func:`quadsim.io.outdir.staged_output`): it replaces an earlier comparison there, and an
        error or interrupt leaves that as it was.
    kinds : tuple of str
        Controller types (``pid``, ``lqr``, ``geometric``), in the order of the table.
    overrides : list of str
        ``key.path=value`` overrides applied to every run.
    progress : callable, optional
        Called with a line before each stage (``flying pid (1/3)``, ..., ``drawing the figure``).
    compiling : callable, optional
        Passed to :func:`quadsim.simulate`: ``True`` / ``False`` around a first-run compilation.

    Returns
    -------
    dict
        ``{"results": {kind: SimResult}, "figure": Path, "markdown": Path, "csv": Path}``: the
        files ``comparison.png`` (path in the horizontal plane, position error over time, rotor
        speed spread), ``comparison.md`` and ``comparison.csv`` (one row per controller).

    Raises
    ------
    ScenarioError
        The scenario or an override is invalid (naming the key).
    OutputError
        ``out_dir`` is a file, holds other files, is being written, or cannot be created.
    """
    out = Path(out_dir)
    with staged_output(out, owns=COMPARE_FOLDER) as stage:
        say = progress if progress is not None else (lambda line: None)
        results = {}
        for i, k in enumerate(kinds):
            say(f"flying {k} ({i + 1}/{len(kinds)})")
            results[k] = simulate(load_scenario(source, list(overrides) + [f'controller.type="{k}"']),
                                  compiling=compiling)
        header = ["controller", "status"] + [f"{k} [{u}]" for k, u in METRICS]
        rows = [[k, r.status.label] + [f"{r.metrics[m]:.6g}" for m, _ in METRICS] for k, r in results.items()]
        md = "| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
        md += "".join("| " + " | ".join(row) + " |\n" for row in rows)
        (stage / "comparison.md").write_text(md)
        (stage / "comparison.csv").write_text(",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows))
        say("drawing the figure")
        _comparison_figure(results, stage / "comparison.png")
    return {"results": results, "figure": out / "comparison.png", "markdown": out / "comparison.md",
            "csv": out / "comparison.csv"}


def _comparison_figure(results: dict[str, SimResult], path: Path) -> None:
    from quadsim.viz.plots import _plt
    from quadsim.viz.series import short_label

    plt = _plt()
    first = next(iter(results.values()))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    ax = axes[0]
    ax.plot(first["y_ref"], first["x_ref"], "k--", lw=1.0, label="reference")
    for k, r in results.items():
        ax.plot(r["y"], r["x"], lw=1.2, label=k)
    ax.set_xlabel(f"y [m] ({first.frame})")
    ax.set_ylabel(f"x [m] ({first.frame})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax.set_title("path (top view)")
    for k, r in results.items():
        e = np.linalg.norm(np.column_stack([r[c] - r[f"{c}_ref"] for c in ("x", "y", "z")]), axis=1)
        axes[1].semilogy(r.t, np.maximum(e, 1e-9), lw=1.0, label=f"{k} (RMS {r.metrics['rms_position_error']:.3g} m)")
        W = np.column_stack([r[f"omega_{i + 1}"] for i in range(r.n_rotors)])
        axes[2].plot(r.t, W.max(axis=1), lw=1.0, label=f"{k} max")
        axes[2].plot(r.t, W.min(axis=1), lw=1.0, ls=":", label=f"{k} min")
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("|p - p_ref| [m]")
    axes[1].legend()
    axes[1].set_title("position error")
    axes[2].set_xlabel("t [s]")
    axes[2].set_ylabel("rotor speed [rad/s]")
    axes[2].legend(fontsize="x-small", ncol=3)
    axes[2].set_title("rotor speed range")
    fig.suptitle(short_label(first.scenario.get("description") or first.scenario.get("name")
                             or "controller comparison").replace("$", r"\$"))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
