"""Rotor induced drag and blade flapping (quadsim.model.rotor_aero, docs/physics.md 3a): analytic checks."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.assemble.plant import build_effects, build_params
from quadsim.io.errors import ScenarioError
from quadsim.model.effects import EP_FLAP, EP_FLAP_LAT, EP_IDRAG
from quadsim.model.rotor import default_axes, standard_layout
from quadsim.model.rotor_aero import rotor_aero_series, rotor_aero_wrench, rotor_aero_wrench_ep
from tests.model.effects.conftest import scenario

L = 0.046  # m, arm length (Crazyflie)
W = np.array([2000.0, 2100.0, 1900.0, 2050.0])  # rad/s, unequal on purpose
EXACT = 1e-12  # relative: a few floating-point operations


def _x_quad():
    p_B, spin = standard_layout("x", L)
    return p_B, spin, default_axes(4)


def wrench(v=(0.0, 0.0, 0.0), w_B=(0.0, 0.0, 0.0), omega=W, c=(1e-6, 5e-8, 0.0), geometry=None):
    p_B, spin, axes = geometry if geometry is not None else _x_quad()
    return np.array(rotor_aero_wrench(*v, *w_B, np.asarray(omega, float), spin, p_B, axes, *c))


def test_zero_at_hover_and_for_vertical_flow():
    np.testing.assert_array_equal(wrench(), np.zeros(6))
    # climb or descent along the rotor axes has no in-plane component
    np.testing.assert_allclose(wrench(v=(0.0, 0.0, -3.0)), np.zeros(6), atol=1e-18)


@pytest.mark.parametrize("v", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.7, -0.4, 0.2)])
def test_linear_in_velocity_and_rotor_speed(v):
    a = wrench(v=v)
    np.testing.assert_allclose(wrench(v=tuple(2.5 * x for x in v)), 2.5 * a, rtol=EXACT, atol=1e-20)
    np.testing.assert_allclose(wrench(v=v, omega=3.0 * W), 3.0 * a, rtol=EXACT, atol=1e-20)
    np.testing.assert_allclose(wrench(v=tuple(-x for x in v)), -a, rtol=EXACT, atol=1e-20)


def test_drag_force_is_minus_cd_sum_omega_v_in_plane():
    c_d = 1.9e-6
    u, v = 0.8, -0.5
    f = wrench(v=(u, v, 0.3), c=(c_d, 0.0, 0.0))
    np.testing.assert_allclose(f[:3], [-c_d * W.sum() * u, -c_d * W.sum() * v, 0.0], rtol=EXACT, atol=1e-20)


def test_flapping_moment_directions():
    c_b = 6e-8
    fwd = wrench(v=(1.0, 0.0, 0.0), c=(0.0, c_b, 0.0))
    side = wrench(v=(0.0, 1.0, 0.0), c=(0.0, c_b, 0.0))
    # forward flight pitches the nose up (+tau_y, FRD), flight to the right rolls left (-tau_x)
    np.testing.assert_allclose(fwd[3:], [0.0, c_b * W.sum(), 0.0], rtol=EXACT, atol=1e-20)
    np.testing.assert_allclose(side[3:], [-c_b * W.sum(), 0.0, 0.0], rtol=EXACT, atol=1e-20)
    np.testing.assert_array_equal(fwd[:3], np.zeros(3))  # a pure moment


def test_flapping_moment_independent_of_spin_lateral_moment_signed_by_spin():
    p_B, spin, axes = _x_quad()
    flipped = (p_B, -spin, axes)
    v = (0.6, 0.3, 0.0)
    c = (1e-6, 5e-8, 0.0)
    np.testing.assert_array_equal(wrench(v=v, c=c), wrench(v=v, c=c, geometry=flipped))
    lat = wrench(v=v, c=(0.0, 0.0, 4e-8))
    np.testing.assert_allclose(wrench(v=v, c=(0.0, 0.0, 4e-8), geometry=flipped), -lat, rtol=EXACT)
    # about the wind direction, weighted by s_i omega_i
    s = float(np.dot(spin, W))
    np.testing.assert_allclose(lat[3:], 4e-8 * s * np.array([0.6, 0.3, 0.0]), rtol=EXACT, atol=1e-22)
    # counter-rotating pairs at equal speeds cancel
    np.testing.assert_allclose(wrench(v=v, omega=np.full(4, 2000.0), c=(0.0, 0.0, 4e-8)), np.zeros(6), atol=1e-20)


def test_hub_drag_above_centre_of_mass_rolls_and_pitches():
    h, c_d = 0.01, 2e-6
    p_B, spin, axes = _x_quad()
    p_B = p_B.copy()
    p_B[:, 2] = -h  # rotor plane h above the centre of mass (FRD z down)
    f = wrench(v=(0.0, 1.0, 0.0), c=(c_d, 0.0, 0.0), geometry=(p_B, spin, axes))
    # tau_x = -z F_y = h * (-c_d sum(w) v_y): same sign as the flapping moment
    np.testing.assert_allclose(f[3], -h * c_d * W.sum(), rtol=EXACT)
    f = wrench(v=(1.0, 0.0, 0.0), c=(c_d, 0.0, 0.0), geometry=(p_B, spin, axes))
    np.testing.assert_allclose(f[4], h * c_d * W.sum(), rtol=EXACT)


def test_hub_drag_damps_yaw_rate():
    c_d, r = 2e-6, 3.0
    f = wrench(w_B=(0.0, 0.0, r), c=(c_d, 0.0, 0.0))
    np.testing.assert_allclose(f[5], -c_d * W.sum() * L * L * r, rtol=1e-12)
    # equal speeds: the tangential hub forces cancel
    f = wrench(w_B=(0.0, 0.0, r), omega=np.full(4, 2000.0), c=(c_d, 0.0, 0.0))
    np.testing.assert_allclose(f[:3], np.zeros(3), atol=1e-18)


def test_series_and_packed_forms_equal_the_scalar_function():
    p_B, spin, axes = _x_quad()
    rng = np.random.default_rng(3)
    v, wb, om = rng.normal(size=(5, 3)), rng.normal(size=(5, 3)), 2000 + 100 * rng.normal(size=(5, 4))
    c = (1.3e-6, 4e-8, 1e-8)
    out = rotor_aero_series(v, wb, om, spin, p_B, axes, *c)
    EP = np.zeros(64)
    EP[EP_IDRAG], EP[EP_FLAP], EP[EP_FLAP_LAT] = c
    for k in range(5):
        np.testing.assert_array_equal(out[k], wrench(tuple(v[k]), tuple(wb[k]), om[k], c))
        np.testing.assert_array_equal(out[k], rotor_aero_wrench_ep(*v[k], *wb[k], om[k], spin, p_B, axes, EP))


def test_scenario_keys_pack_and_default_off():
    s = quadsim.load_scenario(scenario())
    fx = build_effects(s, build_params(s))
    assert fx.EP[EP_IDRAG] == fx.EP[EP_FLAP] == fx.EP[EP_FLAP_LAT] == 0.0 and not s.effects
    s = quadsim.load_scenario(scenario(aero={"induced_drag": 2e-6, "flapping_moment": 6e-8, "flapping_lateral": -1e-8}))
    assert s.effects == ("aero",)
    fx = build_effects(s, build_params(s))
    assert (fx.EP[EP_IDRAG], fx.EP[EP_FLAP], fx.EP[EP_FLAP_LAT]) == (2e-6, 6e-8, -1e-8)
    # zero coefficients are off
    assert not quadsim.load_scenario(scenario(aero={"flapping_moment": 0.0})).effects


def test_negative_flapping_moment_is_one_clear_error():
    with pytest.raises(ScenarioError) as exc:
        quadsim.load_scenario(scenario(aero={"flapping_moment": -1e-8}))
    assert str(exc.value).startswith("aero.flapping_moment") and "must be >= 0" in str(exc.value)
    assert "\n" not in str(exc.value)


def _forward_flight(aero):
    """Level forward flight at 2 m/s, hover speeds, one 1 ms step: the pitch rate after it [rad/s]."""
    s = scenario(aero=aero, initial={"velocity": [2.0, 0.0, 0.0]}, simulation={"duration": 0.001, "dt": 0.001})
    return quadsim.simulate(s)


def plant_applies_rotor_aero() -> bool:
    """True once ``quadsim.model.dynamics.effects_rhs`` adds rotor_aero_wrench to f_e, tau_e."""
    with_flap = _forward_flight({"flapping_moment": 1e-6})["q"][-1]
    return abs(with_flap - _forward_flight({"rotor_drag": [0.0, 0.0, 1e-9]})["q"][-1]) > 1e-9


def test_plant_pitch_acceleration_from_flapping_in_forward_flight():
    c_b = 1e-6
    res = _forward_flight({"flapping_moment": c_b})
    s = quadsim.load_scenario(scenario())
    params = build_params(s)
    w_h = float(np.sqrt(params.hover_thrust / (4 * params.rotors.k_F[0])))
    q_dot = c_b * 4 * w_h * 2.0 / params.J_B[1, 1]  # +tau_y: nose up
    np.testing.assert_allclose(res["q"][-1], q_dot * 0.001, rtol=1e-3)
