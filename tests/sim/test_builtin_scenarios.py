"""The built-in scenarios do what their descriptions promise (analytic expectations)."""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.model.rotation import rotation_matrix_from_quat

FALL_ROUND_OFF = 1e-10  # m, m/s: 2000 RK4 steps of additions, ~1e-16 relative each
HOVER_DRIFT = 1e-9  # m over 10 s: round-off of the allocation (omega^2 solved to ~1e-16 relative)


def test_p000_hover_is_stationary_to_round_off():
    res = quadsim.simulate("p000-hover")
    assert res.completed
    for c in ("x", "y"):
        assert np.abs(res[c]).max() < HOVER_DRIFT
    assert np.abs(res["z"] + 10.0).max() < HOVER_DRIFT
    for c in ("u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw"):
        assert np.abs(res[c]).max() < HOVER_DRIFT
    s = quadsim.load_scenario("p000-hover")
    wh = np.sqrt(s.vehicle.mass * s.vehicle.gravity / (4 * s.vehicle.thrust_coefficient))  # spec section 6
    np.testing.assert_allclose(res["omega_1"], wh, rtol=1e-14)


def test_free_fall_follows_the_parabola():
    res = quadsim.simulate("free-fall")
    g = quadsim.load_scenario("free-fall").vehicle.gravity
    np.testing.assert_allclose(res["z"], -50.0 + 0.5 * g * res.t**2, rtol=0, atol=FALL_ROUND_OFF)
    np.testing.assert_allclose(res["vz"], g * res.t, rtol=0, atol=FALL_ROUND_OFF)


def test_flip_goes_over_the_top_and_comes_back_level():
    res = quadsim.simulate("flip")
    assert res.completed
    R33 = np.array([rotation_matrix_from_quat(q)[2, 2] for q in res.data[:, 13:17]])
    assert R33.min() < -0.99  # upside down on the way
    assert R33[-1] > 0.99  # upright again after one turn
    assert np.abs(np.diff(res["roll"])).max() > 3.0  # over the top ZYX roll and yaw jump by 180 deg


def test_flip_in_euler_form_stops_at_the_singularity():
    s = quadsim.load_scenario("flip", ['simulation.attitude_model="euler"'])
    res = quadsim.simulate(s)
    assert res.status is quadsim.RunStatus.SINGULAR
    assert "singularity" in res.reason and 0.1 < res.t[-1] < 0.5
    assert np.all(np.isfinite(res.data))


@pytest.mark.parametrize("name", quadsim.builtin_names())
def test_every_builtin_completes(name):
    assert quadsim.simulate(name).completed
