"""Aerodynamic drag and wind (docs/physics.md): terminal velocity, damped spin, drift, gusts, Dryden."""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadsim
from quadsim.model.effects import Effects, wind_at, EP_WIND
from quadsim.model.turbulence import dryden_component, dryden_psd, dryden_series, low_altitude_parameters
from tests.model.effects.conftest import G, scenario

TERMINAL = 1e-6  # relative: after 12 time constants the approach term is below 1e-6
DECAY = 1e-9  # relative: RK4 at dt/tau = 5e-4
PSD_BAND = 0.10  # relative: band-averaged Welch estimate (about 2 % std) plus aliasing at f < f_N / 10
VARIANCE = 0.05  # relative: sample variance of a 5000-correlation-time series


def test_drop_reaches_quadratic_drag_terminal_velocity():
    res = quadsim.simulate("drop-terminal-velocity")
    v_t = math.sqrt(1.4 * G / 0.05)
    np.testing.assert_allclose(res["vz"][-1], v_t, rtol=TERMINAL)
    # the whole fall: v(t) = v_t tanh(g t / v_t)
    np.testing.assert_allclose(res["vz"], v_t * np.tanh(G * res.t / v_t), rtol=1e-6, atol=1e-9)


def test_drop_reaches_linear_drag_terminal_velocity():
    C = 0.7  # N s/m
    s = scenario(vehicle={"linear_drag": [C, C, C]}, input={"rotor_speeds": [0.0] * 4},
                 initial={"position": [0, 0, -500.0]}, simulation={"duration": 30.0, "dt": 0.001})
    res = quadsim.simulate(s)
    tau = 1.4 / C
    np.testing.assert_allclose(res["vz"], 1.4 * G / C * (1.0 - np.exp(-res.t / tau)), rtol=1e-9, atol=1e-12)


def test_damped_spin_decays_at_the_predicted_rate():
    res = quadsim.simulate("damped-spin")
    np.testing.assert_allclose(res["r"], 5.0 * np.exp(-0.0065 * res.t / 0.013), rtol=DECAY)


def test_rotor_drag_is_proportional_to_the_sum_of_rotor_speeds():
    """Initial deceleration of a vehicle moving at u0 with rotor drag: K_x (sum omega) u0 / m."""
    K = 9.1785e-7 * 100  # scaled up so the effect is large on the F450
    s = scenario(aero={"rotor_drag": [K, K, 0.0]}, initial={"position": [0, 0, -10.0], "velocity": [2.0, 0, 0]},
                 simulation={"duration": 0.001, "dt": 0.0001})
    res = quadsim.simulate(s)
    w_sum = 4 * res["omega_1"][0]
    np.testing.assert_allclose((res["u"][1] - 2.0) / res.t[1], -K * w_sum * 2.0 / 1.4, rtol=1e-3)


def test_hover_with_drag_drifts_with_the_wind():
    res = quadsim.simulate("wind-drift-hover")
    tau = 1.4 / 0.35
    np.testing.assert_allclose(res["vx"], 5.0 * (1.0 - np.exp(-res.t / tau)), rtol=1e-9, atol=1e-12)
    assert abs(res["vx"][-1] - 5.0) < 5.0 * math.exp(-20.0 / tau) * 1.01


def test_wind_steps_and_one_minus_cosine_gusts():
    s = quadsim.load_scenario("wind-gust-geometric")
    from quadsim.assemble.plant import build_effects, build_params

    fx = build_effects(s, build_params(s))
    w = lambda t: np.array(wind_at(t, fx.EP, fx.WIND_EV, fx.TURB))  # noqa: E731
    np.testing.assert_allclose(w(1.0), [3.0, 0, 0])
    np.testing.assert_allclose(w(2.5), [6.0, 0, 0])
    for t in (5.0, 5.3, 5.75, 6.2, 6.5, 7.0):
        g = 2.0 * (1.0 - math.cos(2 * math.pi * (t - 5.0) / 1.5)) if 5.0 <= t <= 6.5 else 0.0
        np.testing.assert_allclose(w(t), [6.0, g, 0.0], atol=1e-12)


def test_gusty_wind_is_rejected_by_the_geometric_controller():
    res = quadsim.simulate("wind-gust-geometric")
    assert res.completed and not res.violations
    assert res.metrics["final_position_error"] < 0.05


@pytest.mark.parametrize("component", ["u", "v", "w"])
def test_dryden_spectrum_matches_the_analytic_form(component):
    from scipy.signal import welch

    sigma, L, V, dt = 1.5, 30.0, 10.0, 0.01
    x = dryden_component(np.random.default_rng(11), 2 ** 19, dt, sigma, L, V, component)
    f, P = welch(x, fs=1.0 / dt, nperseg=4096)
    model = 2 * math.pi * dryden_psd(2 * math.pi * f, sigma, L, V, component)  # per Hz
    for lo, hi in ((0.02, 0.1), (0.1, 0.5), (0.5, 2.0), (2.0, 5.0)):  # Hz, below f_N / 10 = 5 Hz
        k = (f >= lo) & (f < hi)
        np.testing.assert_allclose(P[k].mean() / model[k].mean(), 1.0, rtol=PSD_BAND)
    np.testing.assert_allclose(x.var(), sigma ** 2, rtol=VARIANCE)


def test_dryden_is_reproducible_from_the_seed_and_changes_with_it():
    a = quadsim.simulate("dryden-hover")
    b = quadsim.simulate("dryden-hover")
    np.testing.assert_array_equal(a.data, b.data)
    c = quadsim.simulate(quadsim.load_scenario("dryden-hover", ["seed=8"]))
    assert not np.array_equal(a.data, c.data)
    assert a.completed and a.metrics["max_position_error"] < 0.5


def test_low_altitude_parameters_follow_mil_f_8785c():
    (su, sv, sw), (Lu, Lv, Lw) = low_altitude_parameters(100 * 0.3048, 15.0)
    base = 0.177 + 0.000823 * 100
    assert sw == pytest.approx(1.5) and su == pytest.approx(1.5 / base ** 0.4) and sv == su
    assert Lw == pytest.approx(100 * 0.3048) and Lu == pytest.approx(100 / base ** 1.2 * 0.3048)


def test_turbulence_series_rotates_u_with_the_mean_wind():
    rng = np.random.default_rng(0)
    T = dryden_series(rng, 1000, 0.01, (1.0, 0.0, 0.0), (10.0, 10.0, 10.0), 5.0, heading=math.pi / 2)
    assert np.abs(T[:, 0]).max() < 1e-12 and np.abs(T[:, 1]).max() > 0.1  # u along east


def test_constant_wind_is_in_the_scenario_frame():
    s = quadsim.load_scenario(scenario(wind={"velocity": [1.0, 2.0, 0.5]}, simulation={"frame": "ENU"},
                                       initial={"position": [0, 0, 10.0]}))
    from quadsim.assemble.plant import build_effects, build_params

    fx = build_effects(s, build_params(s))
    np.testing.assert_allclose(fx.EP[EP_WIND], [2.0, 1.0, -0.5])  # ENU -> NED


def test_bad_wind_tables_fail_with_one_line_errors():
    with pytest.raises(quadsim.ScenarioError, match=r"^wind.turbulence.airspeed: missing"):
        quadsim.load_scenario(scenario(wind={"turbulence": {"sigma": [1, 1, 1], "length_scale": [10, 10, 10]}}))
    with pytest.raises(quadsim.ScenarioError, match=r"^wind.turbulence.length_scale: missing"):
        quadsim.load_scenario(scenario(wind={"velocity": [1, 0, 0], "turbulence": {"sigma": [1, 1, 1]}}))
    with pytest.raises(quadsim.ScenarioError, match=r"^wind.gusts\[0\].duration: must be > 0"):
        quadsim.load_scenario(scenario(wind={"gusts": [{"start": 1.0, "duration": 0.0, "amplitude": [1, 0, 0]}]}))
    assert Effects.off().EP[EP_WIND].tolist() == [0.0, 0.0, 0.0]
