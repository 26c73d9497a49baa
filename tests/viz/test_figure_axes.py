"""Figures that tell the truth: round-off is drawn as constant, Bode and step plots name every curve,
sweep histograms carry units.

The flights are real (``p000-hover`` is stationary to round-off: its ``y`` stays within 1e-24 m
of 0, its vertical velocity within 2e-23 m/s); the figures are built with the project's own builders and inspected through
matplotlib's axes, not compared with stored images.
"""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.viz.plots import STYLE, figure_specs
from quadsim.viz.series import ROUNDOFF_ABS, flat


@pytest.fixture(scope="module")
def plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


@pytest.fixture(scope="module")
def hover():
    return quadsim.simulate("p000-hover")


def _figure(plt, run, stem):
    builders = dict(figure_specs(run))
    with plt.rc_context({k: v for k, v in STYLE.items() if v is not None}):
        fig = builders[stem](plt)
    fig.canvas.draw()
    return fig


def _texts(ax) -> list[str]:
    return [t.get_text() for t in ax.texts]


def test_flat_tells_round_off_from_motion():
    assert flat(np.array([-10.0, -10.0 + 2e-15])) is not None
    assert flat(np.array([0.0, 1e-13])).level == 0.0
    assert flat(np.array([3e-25, 9e-25])).level == 0.0  # a level that is itself round-off reads 0
    assert flat(np.array([0.0, 1e-6])) is None
    assert flat(np.array([100.0, 100.0 + 1e-6])) is None  # 1e-8 relative: real
    assert flat(np.array([np.nan, 5.0, 5.0])).level == 5.0
    assert flat(np.array([np.nan])) is None
    assert ROUNDOFF_ABS == 1e-12


def test_round_off_is_drawn_as_constant_with_a_note(plt, hover):
    for stem, row, column, level in (("position", 1, "y", "0 m"), ("velocity", 2, "vz", "0 m/s"),
                                      ("position", 2, "z", "-10 m")):
        values = hover[column]
        assert np.ptp(values) < 1e-12  # the data: constant to round-off
        fig = _figure(plt, hover, stem)
        ax = fig.axes[row]
        lo, hi = ax.get_ylim()
        assert hi - lo > 0.1, (column, lo, hi)  # not a 1e-24 wide axis
        assert lo < values[0] < hi
        assert any(f"constant {level}" in t and ("round-off" in t or not np.ptp(values)) for t in _texts(ax)), \
            _texts(ax)
        assert ax.yaxis.get_major_formatter().get_offset() == ""  # no "+1e-15"-style offset
        labels = [t.get_text() for t in ax.get_yticklabels()]
        assert not any("e-" in s for s in labels), labels
        plt.close(fig)


def test_real_motion_keeps_its_axis(plt):
    flip = quadsim.simulate("flip")
    fig = _figure(plt, flip, "position")
    ax_z = fig.axes[2]
    assert not any("round-off" in t for t in _texts(ax_z))
    lo, hi = ax_z.get_ylim()
    assert lo <= flip["z"].min() and hi >= flip["z"].max()
    plt.close(fig)


def test_the_3d_path_of_a_hover_has_no_round_off_axis(plt, hover):
    fig = _figure(plt, hover, "path3d")
    ax = fig.axes[0]
    for get in (ax.get_ylim, ax.get_zlim):
        lo, hi = get()
        assert abs(hi - lo) > 0.1, (lo, hi)
    assert any("y: constant 0 m (spread" in t.get_text() for t in fig.texts)
    plt.close(fig)


# ----------------------------------------------------------------------------------------------
# Bode and step plots


@pytest.fixture(scope="module")
def rotor_model():
    params = quadsim.vehicle_params(quadsim.load_scenario("p000-hover"))
    return quadsim.linearize(params, quadsim.hover(params), inputs="rotor")


def test_bode_plot_has_one_named_cell_per_input_output_pair(plt, rotor_model):
    from quadsim.analysis.plots import bode_figure

    lm = rotor_model
    outputs = ("x", "y", "z", "roll", "pitch", "yaw")
    tfs = [tf for o in outputs for i in lm.input_names
           if not (tf := quadsim.transfer_function(lm, o, i)).is_zero]
    fig = bode_figure(plt, tfs, inputs=lm.input_names, outputs=outputs)
    axes = np.array(fig.axes).reshape(2 * len(outputs), len(lm.input_names))
    assert [ax.get_title() for ax in axes[0]] == [f"from {i}" for i in lm.input_names]
    assert [ax.get_ylabel() for ax in axes[:, 0]] == [f"{o}: {part}" for o in outputs
                                                      for part in ("magnitude [dB]", "phase [deg]")]
    drawn = 0
    for r, o in enumerate(outputs):
        for c, i in enumerate(lm.input_names):
            lines = len(axes[2 * r, c].get_lines()) + len(axes[2 * r + 1, c].get_lines())
            coupled = any(tf.output == o and tf.input == i for tf in tfs)
            assert lines == (2 if coupled else 0), (o, i, lines)
            drawn += lines
    assert drawn == 2 * len(tfs)
    assert max(len(ax.get_lines()) for ax in fig.axes) == 1  # never a pile of unlabelled curves
    plt.close(fig)


def test_step_plot_names_every_pair_with_units(plt, rotor_model):
    from quadsim.analysis.plots import step_figure

    lm = rotor_model
    fig = step_figure(plt, lm)
    n_in = len(lm.input_names)
    assert len(fig.axes) % n_in == 0
    rows = len(fig.axes) // n_in
    axes = np.array(fig.axes).reshape(rows, n_in)
    assert [ax.get_title() for ax in axes[0]] == [f"step on {i} [rad/s]" for i in lm.input_names]
    units = dict(zip(lm.output_names, lm.output_units))
    for ax in axes[:, 0]:
        name, unit = ax.get_ylabel().split(" [")
        assert units[name] == unit[:-1]
    assert max(len(ax.get_lines()) for ax in fig.axes) == 1
    plt.close(fig)


# ----------------------------------------------------------------------------------------------
# Sweep histograms


def test_sweep_figures_label_units(monkeypatch, tmp_path):
    import pandas as pd

    from quadsim.sweep import report

    figures = {}
    monkeypatch.setattr(report, "_save", lambda fig, path: figures.setdefault(path.name, fig) and path)
    rng = np.random.default_rng(0)
    n = 40
    df = pd.DataFrame({"run_id": range(n), "status": ["completed"] * n, "vehicle.mass": rng.normal(1.2, 0.01, n),
                       "rms_position_error": rng.random(n), "final_x": rng.random(n), "final_yaw": rng.random(n)})
    meta = {"varied_keys": ["vehicle.mass"], "metric_names": ["rms_position_error"]}
    report.write_figures(df, meta, tmp_path)
    hist = figures["histograms.png"]
    xlabels = {ax.get_title(): ax.get_xlabel() for ax in hist.axes if ax.get_title()}
    assert xlabels == {"rms_position_error": "rms_position_error [m]", "final_x": "final_x [m]",
                       "final_yaw": "final_yaw [rad]"}
    assert all(ax.get_ylabel() == "runs" for ax in hist.axes if ax.get_title())
    scatter = figures["scatter.png"]
    assert "vehicle.mass [kg]" in {ax.get_xlabel() for ax in scatter.axes}
    success = figures["success_rate.png"]
    assert success.axes[0].get_xlabel() == "vehicle.mass [kg]"
