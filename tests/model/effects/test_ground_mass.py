"""Ground contact, ground effect and changing mass (docs/physics.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import quadsim
from quadsim.model.effects import ground_effect_factor
from tests.model.effects.conftest import G, scenario

DEFLECTION = 1e-9  # m: the settled spring deflection vs m g / k
CONTACT_SPEED = 1e-6  # relative: impact extrapolated from the last airborne 1 ms row of a free fall


def test_resting_vehicle_settles_at_the_static_deflection():
    s = scenario(initial={"position": [0, 0, 0.0]}, ground={}, input={"rotor_speeds": [0.0] * 4})
    res = quadsim.simulate(s)
    assert abs(res["z"][-1] - G / 100.0 ** 2) < DEFLECTION
    assert res.events == ()


def test_takeoff_and_landing_are_events():
    res = quadsim.simulate("ground-takeoff-landing")
    kinds = [e["type"] for e in res.events]
    assert kinds == ["takeoff", "landing"]
    land = res.events[1]
    assert 0.5 < land["impact_speed"] < 2.0 and land["tilt_deg"] == 0.0
    # it never falls through: the deepest point is the contact's dynamic deflection (millimetres)
    assert res["z"].max() < 0.01
    assert abs(res["z"][-1] - G / 100.0 ** 2) < DEFLECTION


def test_crash_records_the_impact_speed_of_the_free_fall():
    h = 5.0
    s = scenario(initial={"position": [0, 0, -h]}, ground={"crash_speed": 3.0}, input={"rotor_speeds": [0.0] * 4},
                 simulation={"duration": 1.5})
    res = quadsim.simulate(s)
    crash = [e for e in res.events if e["type"] == "crash"]
    assert len(crash) == 1
    np.testing.assert_allclose(crash[0]["impact_speed"], math.sqrt(2 * G * h), rtol=CONTACT_SPEED)
    np.testing.assert_allclose(crash[0]["time"], math.sqrt(2 * h / G), rtol=CONTACT_SPEED)
    assert res["z"].max() < 0.1  # stopped by the contact: no tunnelling


def test_events_are_written_to_summary_json(tmp_path):
    res = quadsim.simulate("ground-takeoff-landing")
    quadsim.write_results(res, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [e["type"] for e in summary["events"]] == ["takeoff", "landing"]
    assert "events" not in quadsim.simulate("p000-hover").summary()


def test_friction_decelerates_a_sliding_vehicle_at_mu_g():
    mu = 0.4
    s = scenario(initial={"position": [0, 0, 0.0], "velocity": [2.0, 0, 0]}, ground={"friction": mu},
                 input={"rotor_speeds": [0.0] * 4}, simulation={"duration": 0.3})
    res = quadsim.simulate(s)
    k = (res.t > 0.05) & (res.t < 0.25)  # sliding, contact settled
    a = np.polyfit(res.t[k], res["vx"][k], 1)[0]
    np.testing.assert_allclose(a, -mu * G, rtol=1e-3)


def test_ground_effect_raises_thrust_by_cheeseman_bennett():
    R, h = 0.12, 0.2
    s = scenario(initial={"position": [0, 0, -h]}, ground={"ground_effect": True, "rotor_radius": R},
                 simulation={"duration": 0.001, "dt": 0.0001})
    res = quadsim.simulate(s)
    factor = 1.0 / (1.0 - (R / (4 * h)) ** 2)
    a_up = -(res["vz"][1] / res.t[1])
    np.testing.assert_allclose(a_up, G * (factor - 1.0), rtol=1e-3)
    assert ground_effect_factor(0.0, R) == pytest.approx(4.0 / 3.0)  # clamped at R/2


def test_bad_ground_tables_fail_with_one_line_errors():
    with pytest.raises(quadsim.ScenarioError, match=r"^initial.position: starts below the ground plane"):
        quadsim.load_scenario(scenario(ground={"level": -11.0}))
    with pytest.raises(quadsim.ScenarioError, match=r"^ground.natural_frequency: .* too stiff"):
        quadsim.load_scenario(scenario(ground={"natural_frequency": 5000.0}))
    with pytest.raises(quadsim.ScenarioError, match=r"^ground.rotor_radius: missing"):
        quadsim.load_scenario(scenario(ground={"ground_effect": True}))


def test_payload_drop_gives_the_predicted_upward_acceleration():
    res = quadsim.simulate("payload-drop")
    m, dm = 1.4, 0.4
    k = res.t > 1.05
    a = 2.0 * np.polyfit(res.t[k], res["z"][k], 2)[0]
    np.testing.assert_allclose(-a, G * dm / (m - dm), rtol=1e-9)
    assert [e["type"] for e in res.events] == ["payload_drop"]


def _coast(model: str):
    """A vehicle coasting horizontally at u0 with rotors at zero thrust while shedding mass."""
    d = scenario(initial={"position": [0, 0, -100.0], "velocity": [3.0, 0, 0]}, input={"rotor_speeds": [0.0] * 4},
                 mass_change={"model": model, "flow_rate": 0.2, "flow_start": 0.0, "flow_stop": 3.0})
    return quadsim.simulate(d)


def test_paper000_conserves_m_v_as_p000_eqs_7_8():
    res = _coast("paper000")
    m = 1.4 - 0.2 * res.t
    np.testing.assert_allclose(res["vx"], 3.0 * 1.4 / m, rtol=1e-9)


def test_default_mass_model_keeps_the_velocity_of_a_coasting_body():
    res = _coast("default")
    np.testing.assert_allclose(res["vx"], 3.0, rtol=1e-12)


def test_ejection_velocity_adds_thrust_m_dot_u_rel():
    d = scenario(input={"rotor_speeds": [0.0] * 4}, initial={"position": [0, 0, -100.0]},
                 mass_change={"flow_rate": 0.1, "ejection_velocity": [-20.0, 0.0, 0.0]},
                 simulation={"duration": 0.01, "dt": 0.001})
    res = quadsim.simulate(d)
    # m_dot u_rel = (-0.1)(-20) = +2 N forward on 1.4 kg at t = 0
    np.testing.assert_allclose(res["vx"][1] / res.t[1], 2.0 / 1.4, rtol=1e-3)


def test_payload_drop_is_rejected_by_the_geometric_controller():
    res = quadsim.simulate("payload-drop-geometric")
    assert res.completed and not res.violations


def test_mass_that_runs_out_is_a_scenario_error():
    with pytest.raises(quadsim.ScenarioError, match=r"^mass_change: sheds 2 kg"):
        quadsim.load_scenario(scenario(mass_change={"flow_rate": 1.0}))
