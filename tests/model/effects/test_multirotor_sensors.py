"""Any multirotor (layouts, tilted rotors, CoM offset, rotor failure) and sensors (docs/physics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadsim
from quadsim.model.rotor import (Layout, effectiveness_matrix, layout_positions, layout_spins, mixer_matrix,
                                 standard_layout, tilted_axis)
from tests.model.effects.conftest import G, scenario

HOVER_DRIFT = 1e-9  # m over 5 s: round-off of the (pseudo-)inverse allocation
NOISE_STD = 0.05  # relative: sample std of 1000 Gaussian draws (about 2.2 % std) with margin


@pytest.mark.parametrize("name, n, first_deg", [("hex+", 6, 0.0), ("hexx", 6, 30.0), ("octo+", 8, 0.0),
                                               ("octox", 8, 22.5)])
def test_multirotor_layouts_are_evenly_spaced_clockwise_with_alternating_spins(name, n, first_deg):
    p, spin = standard_layout(name, 0.3)
    ang = np.degrees(np.arctan2(p[:, 1], p[:, 0])) % 360
    np.testing.assert_allclose(ang, (first_deg + 360.0 / n * np.arange(n)) % 360, atol=1e-9)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), 0.3)
    assert spin.sum() == 0 and np.all(spin[1:] == -spin[:-1])
    assert spin[0] == (-1.0 if name.endswith("+") else 1.0)  # like the spec's "+" / "x" quadrotors


def test_coaxial_layout_stacks_pairs_with_opposite_spins():
    p, spin = standard_layout("coax-x", 0.25, 0.06)
    np.testing.assert_allclose(p[4:, :2], p[:4, :2])
    np.testing.assert_allclose(p[4:, 2] - p[:4, 2], 0.06)
    np.testing.assert_array_equal(spin[4:], -spin[:4])


@pytest.mark.parametrize("layout", list(Layout))
def test_general_effectiveness_gives_the_spec_mixer_bit_for_bit(layout):
    p, s = layout_positions(layout, 0.23), layout_spins(layout)
    kF, kM = np.full(4, 3.13e-5), np.full(4, 7.5e-7)
    old = np.vstack([kF, -p[:, 1] * kF, p[:, 0] * kF, s * kM])  # the spec-4 formula of the foundation
    np.testing.assert_array_equal(mixer_matrix(p, s, kF, kM), old)


def test_tilted_rotor_column_is_force_and_moment_of_its_axis():
    rng = np.random.default_rng(5)
    p = rng.normal(size=(6, 3)) * 0.3
    spin = np.array([1.0, -1, 1, -1, 1, -1])
    axes = np.array([tilted_axis(t, a) for t, a in zip(rng.uniform(0, 30, 6), rng.uniform(0, 360, 6))])
    kF, kM = rng.uniform(1e-6, 1e-5, 6), rng.uniform(1e-8, 1e-7, 6)
    E = effectiveness_matrix(p, spin, kF, kM, axes)
    for i in range(6):
        F = kF[i] * axes[i]
        tau = np.cross(p[i], F) - spin[i] * kM[i] * axes[i]
        np.testing.assert_allclose(E[:, i], np.r_[F, tau], rtol=1e-13, atol=1e-20)
    M = mixer_matrix(p, spin, kF, kM, axes)
    np.testing.assert_array_equal(M, np.vstack([-E[2], E[3:6]]))


@pytest.mark.parametrize("name", ["hexacopter-x-hover", "tilted-hex-hover"])
def test_multirotor_hover_is_stationary(name):
    res = quadsim.simulate(name)
    for c in ("x", "y", "u", "v", "w", "p", "q", "r"):
        assert np.abs(res[c]).max() < HOVER_DRIFT, c
    assert np.abs(res["z"] + 10.0).max() < HOVER_DRIFT


def test_hexacopter_hover_speed_is_the_pseudo_inverse_solution():
    res = quadsim.simulate("hexacopter-x-hover")
    w = np.column_stack([res[f"omega_{i + 1}"] for i in range(6)])[0]
    np.testing.assert_allclose(w, math.sqrt(2.0 * G / (6 * 1.105e-5)), rtol=1e-12)


def test_tilted_hex_is_an_effects_scenario_and_its_lateral_forces_cancel():
    s = quadsim.load_scenario("tilted-hex-hover")
    assert s.effects == ("tilted rotors",)
    from quadsim.assemble.plant import build_params

    E = build_params(s).rotors.effectiveness
    assert np.abs(E[0:2].sum(axis=1)).max() < 1e-15 * np.abs(E[0:2]).max()


def test_centre_of_mass_offset_needs_unequal_rotor_speeds_to_hover():
    s = scenario(vehicle={"com_offset": [0.02, 0.0, 0.0]}, simulation={"duration": 2.0})
    res = quadsim.simulate(s)
    w = [res[f"omega_{i + 1}"][0] for i in range(4)]
    assert w[0] > w[1]  # front rotors (1, 4) carry more: the CoM moved forward
    for c in ("x", "y", "p", "q", "r"):
        assert np.abs(res[c]).max() < HOVER_DRIFT, c


def test_rotor_failure_pitches_at_the_lost_moment():
    res = quadsim.simulate("rotor-failure")
    wh = math.sqrt(0.65 * G / (4 * 3.13e-5))
    dT = 0.5 * 3.13e-5 * wh ** 2
    k = (res.t > 0.5) & (res.t < 0.52)
    q_dot = np.polyfit(res.t[k], res["q"][k], 1)[0]
    np.testing.assert_allclose(q_dot, -0.23 * dT / 7.5e-3, rtol=2e-3)
    assert np.abs(res["q"][res.t < 0.5]).max() < 1e-12
    assert [e["type"] for e in res.events] == ["rotor_failure"]


def test_rotor_failure_index_is_checked():
    with pytest.raises(quadsim.ScenarioError, match=r"^faults\[0\].rotor: is 5, the vehicle has 4 rotors"):
        quadsim.load_scenario(scenario(faults=[{"rotor": 5, "time": 1.0}]))


def test_resting_imu_reads_minus_g_on_body_z_plus_bias():
    res = quadsim.simulate("imu-rest")
    imu = res.sensors["imu"]
    k = imu["t"] > 0.2  # after the contact settled
    n = int(k.sum())
    sd = 1.2e-3 * math.sqrt(500.0)  # white-noise std per sample
    walk = 1e-4 * math.sqrt(2.0)  # bias random-walk spread over the run
    tol = 4 * sd / math.sqrt(n) + 2 * walk
    np.testing.assert_allclose(imu["acc_x"][k].mean(), 0.05, atol=tol)
    np.testing.assert_allclose(imu["acc_y"][k].mean(), -0.03, atol=tol)
    np.testing.assert_allclose(imu["acc_z"][k].mean(), -G + 0.08, atol=tol)
    np.testing.assert_allclose(imu["gyro_x"].mean(), 0.002, atol=4 * 2.4e-4 * math.sqrt(500.0) / math.sqrt(n) + 1e-4)
    np.testing.assert_allclose(np.std(imu["acc_x"][k]), sd, rtol=NOISE_STD + 0.05)
    assert imu.data.shape[0] == 1001  # 500 Hz over 2 s


def test_noise_free_imu_at_an_offset_reads_the_centripetal_acceleration():
    r, wz = 0.1, 3.0
    s = scenario(vehicle={"preset": "os4"}, initial={"position": [0, 0, -10.0], "angular_velocity": [0, 0, wz]},
                 sensors={"imu": {"position": [r, 0.0, 0.0], "rate_hz": 100.0}}, simulation={"duration": 0.2})
    res = quadsim.simulate(s)
    imu = res.sensors["imu"]
    np.testing.assert_allclose(imu["acc_x"], -wz ** 2 * r, rtol=1e-9)
    np.testing.assert_allclose(imu["acc_z"], -G, rtol=1e-12)  # hover: the specific force is -T/m = -g
    np.testing.assert_allclose(imu["gyro_z"], wz, rtol=1e-12)


def test_sensors_are_seeded_and_written_to_their_own_csv(tmp_path):
    a = quadsim.simulate("imu-rest")
    b = quadsim.simulate("imu-rest")
    np.testing.assert_array_equal(a.sensors["imu"].data, b.sensors["imu"].data)
    c = quadsim.simulate(quadsim.load_scenario("imu-rest", ["seed=2"]))
    assert not np.array_equal(a.sensors["imu"].data, c.sensors["imu"].data)
    np.testing.assert_array_equal(a.data, c.data)  # the sensors do not change the flight
    quadsim.write_results(a, tmp_path)
    head = (tmp_path / "sensors.csv").read_text().splitlines()
    assert head[0] == "t,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z" and len(head) == 1002
    mocap = np.loadtxt(tmp_path / "sensors_mocap.csv", delimiter=",", skiprows=1)
    assert mocap.shape == (201, 11)
    np.testing.assert_allclose(np.std(mocap[:, 1]), 1e-3, rtol=0.15)


def test_controller_fed_by_mocap_sees_the_same_samples_and_still_tracks():
    res = quadsim.simulate("mocap-geometric")
    assert res.completed and not res.violations
    truth = quadsim.simulate(quadsim.load_scenario("mocap-geometric", ["sensors.feed_controller=false"]))
    assert not np.array_equal(res.data, truth.data)  # the noise reached the controller
    assert truth.metrics["final_position_error"] < res.metrics["rms_position_error"]
