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
    # no "savefig.bbox": "tight": the figures have fixed margins, and the tight box cost a second
    # layout pass, 28 % of the render time (8 figures of a closed-loop run: 1.31 s against 0.95 s)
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


def write_figures(result, folder, fmt: str = "png", workers: FigureWorkers | None = None) -> list[Path]:
    """Write every figure of :func:`figure_specs` into ``folder`` as ``STEM.fmt``.

    Parameters
    ----------
    result : SimResult or path of a run folder
        The flight.
    folder : str or Path
        Output folder (created if needed).
    fmt : {"png", "pdf", "svg"}
        File format: PNG raster at 110 dpi, or vector PDF/SVG.
    workers : FigureWorkers, optional
        Worker processes started earlier (:func:`start_figure_workers`), which have imported
        matplotlib meanwhile; without them the figures are rendered in workers started here (or
        in this process where one worker is all there is).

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
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if workers is None:
        with start_figure_workers() as own:
            return write_figures(result, folder, fmt, own)
    if not workers.processes:
        plt = _plt()
        return [_render(plt, stem, build, folder, fmt) for stem, build in figure_specs(result)]
    return workers.render(as_result(result), folder, fmt)


def start_figure_workers(n_figures: int = 6) -> FigureWorkers:
    """Fork the figure worker processes now (:func:`_jobs` of them; none where one is all there
    is): they import matplotlib while the caller loads, compiles and simulates. Use as a context
    manager (the workers stop at its end) and pass it to :func:`write_figures`."""
    return FigureWorkers(_jobs(n_figures))


class FigureWorkers:
    """Forked processes that render figures (matplotlib is single-threaded, figures independent).

    One process is forked from the caller; it imports matplotlib (once, while the caller goes
    on) and then forks the other workers from itself, so they start with matplotlib imported.
    Every worker dies with its parent (``PR_SET_PDEATHSIG``; the first with the caller, the
    others with the first), ignores Ctrl-C (the caller stops them: an interrupted or failed
    :meth:`render` kills them and waits until none is left before it returns, so no worker writes
    into a folder after that, e.g. a staging folder being rolled back) and holds no lock taken by
    the caller after the fork. Where the death signal does not exist (not Linux) there is one
    worker.
    """

    def __init__(self, jobs: int) -> None:
        self.processes: list = []
        self._conns: list = []
        if jobs <= 1:
            return
        import multiprocessing

        if not sys.platform.startswith("linux"):
            jobs = 1
        ctx = multiprocessing.get_context("fork")
        pipes = [ctx.Pipe() for _ in range(jobs)]
        self._conns = [here for here, _ in pipes]
        ends = [there for _, there in pipes]
        try:
            proc = ctx.Process(target=_first_worker, args=(ends, os.getpid()), daemon=True)
            proc.start()
            self.processes.append(proc)
        except BaseException:
            self.close(kill=True)
            raise
        finally:
            for end in ends:
                end.close()

    def __enter__(self) -> FigureWorkers:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(kill=exc_type is not None)

    def render(self, run: SimResult, folder: Path, fmt: str) -> list[Path]:
        """Render every figure of ``run`` into ``folder``, one figure per idle worker at a time."""
        import pickle
        from multiprocessing.connection import wait

        n = len(figure_specs(run))
        job = pickle.dumps((run, folder, fmt), protocol=pickle.HIGHEST_PROTOCOL)
        paths: list = [None] * n
        try:
            for conn in self._conns:
                conn.send_bytes(job)
            queue = list(range(n))
            busy = {}
            for conn in self._conns:
                if queue:
                    busy[conn] = queue.pop(0)
                    conn.send(busy[conn])
            while busy:
                for conn in wait(list(busy)):
                    try:
                        ok, value = conn.recv()
                    except EOFError:
                        raise RuntimeError("a figure worker process died") from None
                    if not ok:
                        raise value
                    paths[busy.pop(conn)] = Path(value)
                    if queue:
                        busy[conn] = queue.pop(0)
                        conn.send(busy[conn])
            for conn in self._conns:
                conn.send(None)  # this job is done
        except (BrokenPipeError, ConnectionResetError):
            self.close(kill=True)
            raise RuntimeError("a figure worker process died") from None
        except BaseException:  # Ctrl-C or a failed figure: stop now, render nothing more
            self.close(kill=True)
            raise
        return paths

    def close(self, kill: bool = False) -> None:
        """Stop the workers (``kill``: at once, SIGKILL) and wait until every one has gone."""
        for conn in self._conns:
            if not kill:
                try:
                    conn.send_bytes(_EXIT)
                except OSError:
                    kill = True
        for proc in self.processes:
            if kill:
                proc.kill()  # the others get SIGKILL from their death signal
            proc.join()
        for conn in self._conns:  # end of file: the last process holding the other end has exited
            try:
                while True:
                    conn.recv_bytes()
            except (EOFError, OSError):
                pass
            conn.close()
        self.processes, self._conns = [], []


#: The message that ends a worker (a pickled job never equals it: a pickle starts with byte 0x80).
_EXIT = b"exit"


def _first_worker(ends: list, parent: int) -> None:
    """The first figure worker: import matplotlib, fork the other workers, serve ``ends[0]``."""
    import signal

    _die_with(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops it (FigureWorkers.render)
    plt = _plt()
    import mpl_toolkits.mplot3d  # noqa: F401  (path3d's projection; imported here, off the critical path)

    _warm_up(plt)
    me = os.getpid()
    children = []
    for k in range(1, len(ends)):
        pid = os.fork()
        if pid == 0:  # another worker, matplotlib already imported
            code = 1
            try:
                _die_with(me)
                for j, end in enumerate(ends):
                    if j != k:
                        end.close()
                _serve(ends[k], plt)
                code = 0
            finally:
                os._exit(code)
        children.append(pid)
    for end in ends[1:]:
        end.close()
    try:
        _serve(ends[0], plt)
    finally:
        for pid in children:
            os.waitpid(pid, 0)


def _warm_up(plt) -> None:
    """Draw and save a throwaway figure in the figures' style (fonts loaded, text and PNG paths run
    once) before the other workers are forked, so they inherit it: a worker's first figure took
    0.22 s against 0.09 s for the same figure drawn again (measured)."""
    import io

    with plt.rc_context(_style()):
        fig, ax = plt.subplots(figsize=(2.0, 1.5))
        ax.plot([0.0, 1.0], [0.0, 1.0], label="x")
        ax.set_xlabel("t [s]")
        ax.legend()
        fig.suptitle("quadsim")
        try:
            fig.savefig(io.BytesIO(), dpi=_DPI, format="png")
        finally:
            plt.close(fig)


def _serve(conn, plt) -> None:
    """Render the figures sent on ``conn``, one job (run, folder, format) at a time, until told to exit."""
    import pickle

    try:
        while True:
            try:
                job = conn.recv_bytes()
            except EOFError:
                return
            if job == _EXIT:
                return
            run, folder, fmt = pickle.loads(job)
            specs = figure_specs(run)
            while (index := conn.recv()) is not None:
                stem, build = specs[index]
                try:
                    conn.send((True, str(_render(plt, stem, build, folder, fmt))))
                except Exception as exc:  # noqa: BLE001 (sent to the parent, raised there)
                    try:
                        conn.send((False, exc))
                    except Exception:  # noqa: BLE001 (an exception that does not pickle)
                        conn.send((False, RuntimeError(f"figure {stem}: {exc!r}")))
    finally:
        conn.close()


def _die_with(parent: int) -> None:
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
