"""Bode and step-response figures of a linear model (matplotlib, Agg backend, written to files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.linalg

from quadsim.analysis.linearize import LinearModel
from quadsim.analysis.transfer import TransferFunction, transfer_function


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grid(plt, n_rows: int, n_cols: int, cell_w: float = 2.6, cell_h: float = 1.6):
    fig, axes = plt.subplots(n_rows, n_cols, sharex=True, squeeze=False,
                             figsize=(1.2 + cell_w * n_cols, 1.0 + cell_h * n_rows))
    return fig, axes


def bode_plot(tfs: list[TransferFunction], path: Path, omega: np.ndarray | None = None,
              inputs: tuple[str, ...] | None = None, outputs: tuple[str, ...] | None = None) -> Path:
    """Bode diagram of each transfer function over ``omega`` [rad/s] (:func:`bode_figure`); writes ``path``."""
    plt = _pyplot()
    return _save(plt, bode_figure(plt, tfs, omega, inputs, outputs), path)


def bode_figure(plt, tfs: list[TransferFunction], omega: np.ndarray | None = None,
                inputs: tuple[str, ...] | None = None, outputs: tuple[str, ...] | None = None):
    """The Bode figure of :func:`bode_plot` (``plt``: ``matplotlib.pyplot``).

    One column per input and, per output, a magnitude row [dB] above a phase row [deg]: every
    curve is one input-output pair named by its column title (``from tau_y``) and row label
    (``x: magnitude [dB]``), so no curve needs a legend. Pairs not in ``tfs`` read "no coupling".
    ``inputs`` / ``outputs`` order the columns and rows (default: as they first occur in ``tfs``).
    """
    w = np.logspace(-2, 3, 400) if omega is None else np.asarray(omega, dtype=float)
    used_in, used_out = {tf.input for tf in tfs}, {tf.output for tf in tfs}
    inputs = [i for i in (inputs or dict.fromkeys(tf.input for tf in tfs)) if i in used_in]
    outputs = [o for o in (outputs or dict.fromkeys(tf.output for tf in tfs)) if o in used_out]
    pair = {(tf.output, tf.input): tf for tf in tfs}
    fig, axes = _grid(plt, 2 * max(len(outputs), 1), max(len(inputs), 1))
    for c, name in enumerate(inputs):
        axes[0, c].set_title(f"from {name}", fontsize="medium")
        for r, out in enumerate(outputs):
            ax_m, ax_p = axes[2 * r, c], axes[2 * r + 1, c]
            tf = pair.get((out, name))
            if tf is None:
                for ax in (ax_m, ax_p):
                    ax.text(0.5, 0.5, "no coupling", ha="center", va="center", transform=ax.transAxes,
                            color="0.5", fontsize="small")
                    ax.set_xscale("log")
                    ax.set_yticks([])
            else:
                G = tf(1j * w)
                ax_m.semilogx(w, 20 * np.log10(np.abs(G)), color="C0")
                ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(G))), color="C1")
            if c == 0:
                ax_m.set_ylabel(f"{out}: magnitude [dB]", fontsize="small")
                ax_p.set_ylabel(f"{out}: phase [deg]", fontsize="small")
            for ax in (ax_m, ax_p):
                ax.grid(True, which="both", alpha=0.3)
                ax.tick_params(labelsize="x-small")
    for ax in axes[-1, :]:
        ax.set_xlabel("frequency [rad/s]", fontsize="small")
    return fig


def _save(plt, fig, path) -> Path:
    """Lay out, write (110 dpi) and close ``fig``; returns the path."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def step_response(lm: LinearModel, input: str, t: np.ndarray, amplitude: float = 1.0) -> np.ndarray:
    r"""Outputs, shape (len(t), p), for a step of ``amplitude`` on ``input`` from zero deviation.

    Exact for the LTI model: :math:`\exp\!\big(\begin{bmatrix}A&b\\0&0\end{bmatrix}t\big)`.
    """
    j = lm.input_index(input)
    n = lm.A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = lm.A
    M[:n, n] = lm.B[:, j] * amplitude
    z0 = np.zeros(n + 1)
    z0[n] = 1.0
    X = np.array([scipy.linalg.expm(M * tk) @ z0 for tk in t])[:, :n]
    return X @ lm.C.T + amplitude * lm.D[:, j][None, :]


def step_plot(lm: LinearModel, path: Path, t_final: float = 2.0, inputs: tuple[str, ...] | None = None) -> Path:
    """Responses to a unit step on each input (:func:`step_figure`); writes ``path``."""
    plt = _pyplot()
    return _save(plt, step_figure(plt, lm, t_final, inputs), path)


def step_figure(plt, lm: LinearModel, t_final: float = 2.0, inputs: tuple[str, ...] | None = None):
    """Responses to a unit step on each input: one column per input, one row per output that responds.

    Each cell is one input-output pair, titled by its column (``step on thrust [N]``) and labelled
    by its row (``z [m]``); an output no input moves is left out, a pair that does not respond
    reads "no response".
    """
    inputs = tuple(inputs or lm.input_names)
    t = np.linspace(0.0, t_final, 201)
    Y = {name: step_response(lm, name, t) for name in inputs}
    moved = [k for k in range(len(lm.output_names)) if any(np.any(Y[name][:, k]) for name in inputs)]
    fig, axes = _grid(plt, max(len(moved), 1), len(inputs))
    unit_in = dict(zip(lm.input_names, lm.input_units))
    for c, name in enumerate(inputs):
        axes[0, c].set_title(f"step on {name} [{unit_in.get(name, '-')}]", fontsize="medium")
        for r, k in enumerate(moved):
            ax = axes[r, c]
            y = Y[name][:, k]
            if np.any(y):
                ax.plot(t, y, color="C0")
            else:
                ax.text(0.5, 0.5, "no response", ha="center", va="center", transform=ax.transAxes, color="0.5",
                        fontsize="small")
                ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(f"{lm.output_names[k]} [{lm.output_units[k]}]", fontsize="small")
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize="x-small")
    for ax in axes[-1, :]:
        ax.set_xlabel("time [s]", fontsize="small")
    return fig


def write_standard_plots(lm: LinearModel, folder: Path) -> list[Path]:
    """``bode.png`` of the nonzero channels from each input to the position and attitude states,
    and ``step.png`` of every input; returns the paths."""
    wanted = [o for o in ("x", "y", "z", "roll", "pitch", "yaw") if o in lm.output_names]
    tfs = [tf for o in wanted for i in lm.input_names if not (tf := transfer_function(lm, o, i)).is_zero]
    folder = Path(folder)
    return [bode_plot(tfs, folder / "bode.png", inputs=lm.input_names, outputs=tuple(wanted)),
            step_plot(lm, folder / "step.png")]
