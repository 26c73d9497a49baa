"""Static figures of a flight (matplotlib, headless): the papers' two kinds and more.

P001 shows per-axis time histories and 3D paths; these are ``position`` and ``path3d``.
``velocity``, ``attitude``, ``rates`` and ``rotor_speeds`` complete the set; a closed-loop run
adds ``tracking`` (reference vs actual) and ``tracking_error``, a run with command columns adds
``commands``. Labels carry the quantity, the axis name in the run's frame and the unit (the
panels of :mod:`quadsim.viz.series`, shared with the HTML report). Formats: PNG (raster,
110 dpi), PDF and SVG (vector, text kept as text in SVG).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from quadsim.io.outdir import staged_file
from quadsim.io.results import as_result
from quadsim.sim.result import SimResult
from quadsim.viz.series import WORLD_AXES, Panel, flat, panels, title, unit_of

#: Formats :func:`write_figures` accepts.
FIGURE_FORMATS = ("png", "pdf", "svg")
_DPI = 110
#: One look for every figure (and every format).
STYLE = {
    "figure.facecolor": "white",
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.titlesize": "medium",
    "axes.labelsize": "small",
    "xtick.labelsize": "small",
    "ytick.labelsize": "small",
    "legend.fontsize": "small",
    "legend.frameon": False,
    "lines.linewidth": 1.4,
    "axes.prop_cycle": None,  # set in _style (needs cycler)
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
    "savefig.bbox": "tight",
}
#: Line colours (Tableau 10, colour-blind friendly order), shared with the report and replay.
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _style() -> dict:
    from cycler import cycler

    return {**STYLE, "axes.prop_cycle": cycler(color=COLORS)}


def _plain(text: str) -> str:
    """``text`` drawn as it is: a ``$`` in a scenario name must not start matplotlib mathtext."""
    return text.replace("$", r"\$")


def _panel_figure(plt, run: SimResult, panel: Panel):
    n = len(panel.rows)
    height = 2.0 + 1.6 * n if n > 1 else 3.6
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7.5, height), squeeze=False)
    # fixed margins [in]: constrained layout measured every text twice and cost half the render time
    fig.subplots_adjust(left=0.9 / 7.5, right=1 - 0.2 / 7.5, top=1 - 0.55 / height, bottom=0.55 / height,
                        hspace=0.15)
    for ax, row in zip(axes[:, 0], panel.rows):
        for k, s in enumerate(row.series):
            ax.plot(run.t, s.values, ls="--" if s.dashed else "-", color=COLORS[k % len(COLORS)],
                    label=s.label)
        ax.set_ylabel(row.ylabel)
        _round_off_axis(ax, "y", flat(*(s.values for s in row.series)), unit_of(row.ylabel))
        if len(row.series) > 1:
            ax.legend(ncols=min(len(row.series), 4), loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(_plain(title(run, panel.title)))
    return fig


def _path_figure(plt, run: SimResult):
    fr = run.frame
    w = WORLD_AXES[fr]
    fig = plt.figure(figsize=(6.5, 6.0))
    fig.subplots_adjust(left=0.02, right=0.92, top=0.93, bottom=0.04)
    ax = fig.add_subplot(projection="3d")
    x, y, z = run["x"], run["y"], run["z"]
    ax.plot(x, y, z, lw=1.8, color=COLORS[0], label="path")
    if run.has_reference:
        ax.plot(run["x_ref"], run["y_ref"], run["z_ref"], ls="--", lw=1.2, color=COLORS[1], label="reference")
    ax.scatter([x[0]], [y[0]], [z[0]], color=COLORS[2], label="start")
    ax.scatter([x[-1]], [y[-1]], [z[-1]], color=COLORS[3], label="end")
    ax.set_xlabel(f"x ({w[0]}) [m]")
    ax.set_ylabel(f"y ({w[1]}) [m]")
    ax.set_zlabel(f"z ({w[2]}) [m]")
    notes = []
    for c, axis in zip("xyz", "xyz"):
        level = flat(run[c], *((run[f"{c}_ref"],) if run.has_reference else ()))
        _round_off_axis(ax, axis, level, "m", note=False)
        if level is not None:
            notes.append(f"{c}: {level.note('m')}")
    if notes:
        fig.text(0.02, 0.01, "; ".join(notes), fontsize="small", color="0.35")
    if fr == "NED":
        ax.invert_zaxis()  # down is down on the page
    ax.legend()
    fig.suptitle(_plain(title(run, f"3D path, {fr}")))
    return fig


def _round_off_axis(ax, axis: str, level, unit: str, note: bool = True) -> None:
    """Draw an axis that is constant to round-off (``level``, a :class:`~quadsim.viz.series.Flat`)
    as constant: limits around the level, no offset, and (``note``) the note in the corner."""
    if level is None:
        return
    getattr(ax, f"set_{axis}lim")(*level.window())
    formatter = getattr(ax, f"{axis}axis").get_major_formatter()
    if hasattr(formatter, "set_useOffset"):
        formatter.set_useOffset(False)
    if note:
        ax.text(0.99, 0.92, level.note(unit), transform=ax.transAxes, ha="right", va="top", fontsize="small",
                color="0.35")


def figure_specs(result):
    """(file stem, builder) of every figure of a run, in display order.

    Parameters
    ----------
    result : SimResult or path of a run folder

    Returns
    -------
    list of (str, callable)
        Each builder takes the ``matplotlib.pyplot`` module and returns a Figure.
    """
    run = as_result(result)
    specs = [(p.stem, (lambda plt, p=p: _panel_figure(plt, run, p))) for p in panels(run)]
    specs.insert(1, ("path3d", lambda plt: _path_figure(plt, run)))
    return specs


def write_figures(result, folder, fmt: str = "png") -> list[Path]:
    """Write every figure of :func:`figure_specs` into ``folder`` as ``STEM.fmt``.

    Parameters
    ----------
    result : SimResult or path of a run folder
        The flight.
    folder : str or Path
        Output folder (created if needed).
    fmt : {"png", "pdf", "svg"}
        File format: PNG raster at 110 dpi, or vector PDF/SVG.

    Returns
    -------
    list of Path
        The files written, in display order.

    Raises
    ------
    ValueError
        ``fmt`` is not one of :data:`FIGURE_FORMATS`.
    """
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FIGURE_FORMATS)}, got {fmt!r}")
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    specs = figure_specs(result)
    jobs = _jobs(len(specs))
    if jobs > 1:  # render in forked workers: matplotlib is single-threaded, figures are independent
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        global _FORK_SPECS
        _FORK_SPECS = (specs, folder, fmt)
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("fork"),
                                   initializer=_worker_init, initargs=(os.getpid(),))
        try:
            paths = list(pool.map(_render_forked, range(len(specs))))
        except BaseException:  # Ctrl-C or a failed figure: drop the queued figures, do not render them
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        finally:
            _FORK_SPECS = None
        pool.shutdown(wait=True)
        return paths
    return [_render(plt, stem, build, folder, fmt) for stem, build in specs]


#: What forked workers render (set just before the fork; workers inherit it).
_FORK_SPECS = None


def _worker_init(parent: int) -> None:
    """A figure worker dies with its parent (Linux ``PR_SET_PDEATHSIG``): a killed run leaves no
    worker writing into its folder or holding its output lock."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the call
        os._exit(1)


def _jobs(n_figures: int) -> int:
    """Worker processes for ``n_figures`` figures: the cores there are, where fork exists."""
    import multiprocessing

    if os.environ.get("QUADSIM_FIGURE_JOBS"):
        return max(1, int(os.environ["QUADSIM_FIGURE_JOBS"]))
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return max(1, min(n_figures, os.cpu_count() or 1))


def _render_forked(index: int) -> Path:
    specs, folder, fmt = _FORK_SPECS
    stem, build = specs[index]
    return _render(_plt(), stem, build, folder, fmt)


def _render(plt, stem: str, build, folder: Path, fmt: str) -> Path:
    """Build one figure and write it atomically (a temporary name of its own, then a rename)."""
    path = folder / f"{stem}.{fmt}"
    with plt.rc_context(_style()):
        fig = build(plt)
        try:
            with staged_file(path, lock=False) as tmp:
                fig.savefig(tmp, dpi=_DPI, format=fmt, metadata=_metadata(fmt))
        finally:
            plt.close(fig)
    return path


def _metadata(fmt: str) -> dict:
    # Reproducible vector files: no creation date (matplotlib writes one unless told not to).
    if fmt == "pdf":
        return {"CreationDate": None, "Creator": "quadsim"}
    if fmt == "svg":
        return {"Date": None, "Creator": "quadsim"}
    return {"Software": "quadsim"}
