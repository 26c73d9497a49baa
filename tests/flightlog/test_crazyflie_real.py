"""The Crazyflie SD-log reader on the five real flights of shared/data: units, frames, physics."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import CF_FLIGHTS, FIGURE_EIGHT

from quadsim.flightlog import FlightLogWarning, read_crazyflie_sd, read_flight
from quadsim.model.rotation import rotate_rows_by_quat

G = 9.81
ALL = ("p_W", "q_WB", "v_W", "w_B", "f_B", "omega", "motor_cmd", "vbat", "mocap_p_W", "mocap_q_WB")


def _read(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fd = read_crazyflie_sd(path)
    return fd, [str(w.message) for w in caught if issubclass(w.category, FlightLogWarning)]


def _smooth(x: np.ndarray, k: int) -> np.ndarray:
    w = np.ones(k) / k
    return np.apply_along_axis(lambda c: np.convolve(c, w, mode="same"), 0, x)


def _uniform(t, x, tu):
    return np.column_stack([np.interp(tu, t, x[:, j]) for j in range(x.shape[1])])


@pytest.mark.parametrize("name", CF_FLIGHTS)
def test_reads_every_channel_at_500_hz(cf_log, name):
    fd, msgs = _read(cf_log(name))
    assert fd.channels() == ALL
    assert fd.source == "crazyflie-sd" and fd.n_rotors == 4 and fd.meta["format_version"] == 2
    assert fd.t[0] == 0.0 and np.all(np.diff(fd.t) > 0)
    assert fd.n > 3000 and fd.duration > 7.0
    assert abs(fd.meta["rate_hz"] - 500.0) < 15.0  # the stabilizer loop (a few per cent slow)
    assert fd.mocap_t.size > 400  # motion capture at about 90 Hz
    # The only complaints about these good logs are the card's short write gaps and mocap dropouts.
    assert msgs and all("gap(s) longer" in m for m in msgs), msgs
    assert set(fd.meta["gaps"]) == {"fixedFrequency", "estPose"}
    assert sum(len(g) for g in fd.meta["gaps"].values()) == sum(int(m.split(": ")[2].split()[0]) for m in msgs)
    for c in ALL:
        assert np.isfinite(getattr(fd, c)).all(), c


@pytest.mark.parametrize("name", CF_FLIGHTS)
def test_units_and_hover_values(cf_log, name):
    fd, _ = _read(cf_log(name))
    # Specific force, body FRD: about -g along z_B (the accelerometer reads +1 g up in hover).
    assert -10.3 < np.median(fd.f_B[:, 2]) < -9.4
    assert np.all(np.abs(np.median(fd.f_B[:, :2], axis=0)) < 0.3)
    # Rotor speeds in the thousands of rad/s (rpm converted), commands 0..1, a 1-cell LiPo.
    assert np.all((np.median(fd.omega, axis=0) > 1500) & (np.median(fd.omega, axis=0) < 3000))
    assert 0.0 <= fd.motor_cmd.min() and fd.motor_cmd.max() <= 1.0
    assert 0.5 < np.median(fd.motor_cmd) < 0.9
    assert 3.2 < fd.vbat.min() and fd.vbat.max() < 4.25
    # Height: NED z is minus the height (0.3-0.7 m in these flights).
    assert -0.8 < np.median(fd.p_W[:, 2]) < -0.2
    # Unit quaternions, estimate and motion capture.
    assert np.abs(np.linalg.norm(fd.q_WB, axis=1) - 1).max() < 1e-9
    assert np.abs(np.linalg.norm(fd.mocap_q_WB, axis=1) - 1).max() < 1e-9


@pytest.mark.parametrize("name", CF_FLIGHTS)
def test_thrust_from_rotor_speeds_matches_the_accelerometer(cf_log, name):
    """k_F sum(omega^2)/m against -f_z: within 10 % (the issue measures the preset 4.7 % low)."""
    fd, _ = _read(cf_log(name))
    k_F, mass = 1.90e-8, 0.0347  # crazyflie2 preset, logged vehicle's mass (shared/data/README.md)
    ratio = np.median(k_F * np.sum(fd.omega**2, axis=1) / mass / -fd.f_B[:, 2])
    assert 0.9 < ratio < 1.05


@pytest.mark.parametrize("name", CF_FLIGHTS)
def test_motion_capture_and_estimate_agree_to_centimetres(cf_log, name):
    fd, _ = _read(cf_log(name))
    inside = (fd.mocap_t >= 0) & (fd.mocap_t <= fd.t[-1])
    est = _uniform(fd.t, fd.p_W, fd.mocap_t[inside])
    err = np.linalg.norm(est - fd.mocap_p_W[inside], axis=1)
    assert np.median(err) < 0.005 and np.percentile(err, 95) < 0.02 and err.max() < 0.03


@pytest.mark.parametrize("name", CF_FLIGHTS)
def test_velocity_is_the_derivative_of_position(cf_log, name):
    fd, _ = _read(cf_log(name))
    tu = np.arange(0.0, fd.t[-1], 0.002)
    p = _smooth(_uniform(fd.t, fd.p_W, tu), 25)
    v_num = np.gradient(p, tu, axis=0)[100:-100]
    v_log = _uniform(fd.t, fd.v_W, tu)[100:-100]
    assert np.all(np.median(np.abs(v_num - v_log), axis=0) < 0.06)


@pytest.mark.parametrize("name", FIGURE_EIGHT)
def test_attitude_and_specific_force_give_the_mocap_acceleration(cf_log, name):
    """R_WB f_B + g e_z (NED) is the acceleration: checks quaternion and body axes together."""
    fd, _ = _read(cf_log(name))
    a_imu = rotate_rows_by_quat(np.ascontiguousarray(fd.q_WB), np.ascontiguousarray(fd.f_B)) + [0.0, 0.0, G]
    tu = np.arange(0.0, fd.t[-1], 0.002)
    p = _smooth(_uniform(fd.mocap_t, fd.mocap_p_W, tu), 50)
    a_mocap = _smooth(np.gradient(np.gradient(p, tu, axis=0), tu, axis=0), 50)[300:-300]
    a_imu = _smooth(_smooth(_uniform(fd.t, a_imu, tu), 50), 50)[300:-300]
    for k in (0, 1):  # figure-8: horizontal accelerations of 1-2 m/s^2
        assert np.corrcoef(a_mocap[:, k], a_imu[:, k])[0, 1] > 0.95
        assert np.sqrt(np.mean((a_mocap[:, k] - a_imu[:, k]) ** 2)) < 0.4


@pytest.mark.parametrize("name", CF_FLIGHTS)
def test_gyro_matches_the_attitude_derivative(cf_log, name):
    """w_B = 2 vec(q* (x) dq/dt): the gyro's FRD axes agree with the quaternion's."""
    fd, _ = _read(cf_log(name))
    q, dq = fd.q_WB, np.gradient(fd.q_WB, fd.t, axis=0)
    w, x, y, z = q.T
    dw, dx, dy, dz = dq.T
    w_q = 2 * np.column_stack([w * dx - x * dw - y * dz + z * dy, w * dy + x * dz - y * dw - z * dx,
                               w * dz - x * dy + y * dx - z * dw])
    w_q, w_g = _smooth(w_q, 10)[50:-50], _smooth(fd.w_B, 10)[50:-50]
    moving = [k for k in range(3) if w_g[:, k].std() > 0.2]
    assert moving
    for k in moving:
        assert np.corrcoef(w_q[:, k], w_g[:, k])[0, 1] > 0.95


@pytest.mark.parametrize("name", ("jana05", "jana06"))
def test_yaw_acceleration_follows_the_rotor_numbering(cf_log, name):
    """Yaw flights: r_dot rises with omega_1^2 - omega_2^2 + omega_3^2 - omega_4^2 (quadsim 'x' spins)."""
    fd, _ = _read(cf_log(name))
    u = fd.omega**2 @ np.array([1.0, -1.0, 1.0, -1.0])
    r = _smooth(fd.w_B[:, 2:3], 25)[:, 0]
    rdot = np.gradient(r, fd.t)[100:-100]
    assert np.corrcoef(rdot, _smooth(u[:, None], 25)[100:-100, 0])[0, 1] > 0.3


def test_dispatcher_window_and_table(cf_log):
    path = cf_log("jana02")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlightLogWarning)
        fd = read_flight(path)
    w = fd.window(2.0, 3.0)
    assert w.t[0] >= 2.0 and w.t[-1] <= 3.0 and abs(w.duration - 1.0) < 0.01
    assert np.all((w.mocap_t >= 2.0) & (w.mocap_t <= 3.0))
    np.testing.assert_array_equal(w.omega, fd.omega[(fd.t >= 2.0) & (fd.t <= 3.0)])
    df = fd.to_pandas()
    assert list(df.columns[:4]) == ["t", "x", "y", "z"] and df.shape == (fd.n, 26)
    assert df.attrs["units"]["omega_3"] == "rad/s" and df.attrs["units"]["fz"] == "m/s^2"
    assert df.attrs["frame"] == "NED"
    np.testing.assert_array_equal(df["cmd_4"].to_numpy(), fd.motor_cmd[:, 3])
    assert fd.mocap_to_pandas().shape == (fd.mocap_t.size, 8)
