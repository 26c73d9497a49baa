"""Identification and validation on the real Crazyflie 2.1 flights of ../shared/data (skipped where absent).

Holdout: identify on jana02 (figure-8), jana05 and jana06 (slow and fast yaw rotation) and check
on jana00 (fastest figure-8, 0.7 m) and jana03 (figure-8, another controller), which the fit never
saw. Goals of issue 12 that the plant can meet today are
asserted; the open-loop prediction numbers are reported by ``quadsim validate`` (docs/identification.md).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from quadsim.ident import identify
from quadsim.ident.identify import thrust_bias
from quadsim.ident.signals import flight_signals
from quadsim.ident.thrust_stand import fit_thrust_stand
from tests.ident.conftest import SHARED

TRAIN, HELD = ("jana02", "jana05", "jana06"), ("jana00", "jana03")
MASS = 0.0347  # kg (data README)


@pytest.fixture(scope="module")
def holdout_fit(shared_flights):
    start = time.perf_counter()
    iv = identify([shared_flights[n] for n in TRAIN], MASS, "crazyflie2")
    return iv, time.perf_counter() - start


def test_thrust_bias_within_one_percent_on_held_out_flights(holdout_fit, shared_flights):
    iv, _ = holdout_fit
    from quadsim.ident.identify import preset_geometry

    _, geo, _ = preset_geometry("crazyflie2")
    for name in HELD:
        sig = flight_signals(shared_flights[name])
        b = thrust_bias(sig, geo, MASS, iv.value("thrust_coefficient"), iv.value("rotor_drag_z"))
        assert abs(b) < 0.01, f"{name}: thrust bias {100 * b:+.2f} %"


def test_identified_values_are_physical(holdout_fit):
    iv, _ = holdout_fit
    checks = iv.diagnostics["physical_checks"]
    assert checks["inertia_below_m_rmax2"]["ok"] and checks["inertia_triangle"]["ok"]
    assert checks["com_offset_inside"]["ok"] and checks["positive"]["ok"]
    # decks add mass near the centre: roll/pitch inertia within 0.8-1.5x the bare Crazyflie 2.0's
    assert all(0.8 < r < 1.5 for r in checks["inertia_over_preset"][:2])
    # rotor drag of issue 12's accelerometer analysis (1.8-2.0e-6 kg/rad), flapping 4-6e-4 N m per m/s
    for a in "xy":
        assert 1.5e-6 < iv.value(f"rotor_drag_{a}") < 2.3e-6
    total = 4 * iv.value("flapping_moment") * 2050.0  # four rotors near hover speed
    assert 3e-4 < total < 7e-4


def test_thrust_coefficient_agrees_with_the_thrust_stand(holdout_fit):
    iv, _ = holdout_fit
    stand = fit_thrust_stand(SHARED / "thrust-stand-cf21-stock-prop.csv")
    assert stand["rotors_on_stand"] == 4
    assert 1.95e-8 < stand["thrust_coefficient"]["value"] < 2.15e-8
    assert iv.value("thrust_coefficient") == pytest.approx(stand["thrust_coefficient"]["value"], rel=0.07)


def test_identify_is_fast(holdout_fit, shared_flights):
    _, wall = holdout_fit
    assert wall < 30.0
    start = time.perf_counter()
    identify(list(shared_flights.values()), MASS, "crazyflie2")
    assert time.perf_counter() - start < 30.0  # issue 12: the five flights in under 30 s on 2 cores


@pytest.fixture(scope="module")
def held_out_validation(holdout_fit, shared_flights):
    from quadsim.ident.validate import validate

    return validate([shared_flights[n] for n in HELD], holdout_fit[0], stride=0.5)


def test_prediction_baselines_and_trim_on_held_out_flights(held_out_validation):
    s = held_out_validation.summary()
    # the IMU dead-reckoning floor of issue 12 (0.45 / 1.13 cm at 0.2 s), within a factor 2
    assert s["dead_reckoning"]["0.2s"]["position_median_m"] < 0.009
    assert s["dead_reckoning"]["0.2s"]["position_p90_m"] < 0.023
    # the trim estimates a small offset for each held-out flight, inside the rotor polygon
    for c in held_out_validation.trim.values():
        assert np.hypot(c[0], c[1]) < 0.004


def test_prediction_goals_on_held_out_flights(held_out_validation):
    s = held_out_validation.summary()["model_trimmed"]
    assert s["0.2s"]["position_median_m"] <= 0.015 and s["0.2s"]["position_p90_m"] <= 0.032  # issue 12 goals
    assert s["0.5s"]["position_median_m"] <= 0.40
