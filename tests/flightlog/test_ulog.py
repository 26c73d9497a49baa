"""The PX4 ULog reader on pyulog's two sample logs (shared/data/px4-ulog)."""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest

pytest.importorskip("pyulog", reason="the optional extra 'logs' (pyulog) is not installed")

from quadsim.flightlog import FlightLogError, FlightLogWarning, read_flight, read_ulog  # noqa: E402


def _read(path, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fd = read_ulog(path, **kw)
    return fd, [str(w.message) for w in caught if issubclass(w.category, FlightLogWarning)]


@pytest.fixture
def sitl(ulog_file):
    return _read(ulog_file("sample_px4_events.ulg"))


def test_sitl_flight_channels_and_time_base(sitl):
    fd, _ = sitl
    assert fd.source == "px4-ulog" and fd.channels() == (
        "p_W", "q_WB", "v_W", "w_B", "f_B", "omega", "motor_cmd", "vbat")
    assert fd.t[0] == 0.0 and np.all(np.diff(fd.t) > 0)
    assert abs(fd.meta["rate_hz"] - 250.0) < 1.0  # sensor_combined, the time base
    assert 30.0 < fd.duration < 31.2 and fd.n_rotors == 4
    assert fd.meta["resampling"] == {"w_B": "as-is", "f_B": "as-is", "q_WB": "quat", "p_W": "linear",
                                     "v_W": "linear", "omega": "linear", "motor_cmd": "hold", "vbat": "linear"}


def test_sitl_rotor_map_from_the_geometry_parameters(sitl):
    """PX4 quad-x (Motor1 FR, 2 BL, 3 FL, 4 BR) onto quadsim 'x' (1 FR, 2 BR, 3 BL, 4 FL)."""
    fd, _ = sitl
    rm = fd.meta["rotor_map"]
    assert rm["how"] == "from CA_ROTORn_PX/PY"
    assert [rm[str(i)] for i in range(1, 5)] == ["PX4 Motor1", "PX4 Motor4", "PX4 Motor2", "PX4 Motor3"]
    # Spins from CA_ROTORn_KM agree with quadsim's 'x' default (rotor 1 CCW seen from above, alternating).
    assert [fd.meta["rotor_spin"][str(i)] for i in range(1, 5)] == ["CCW seen from above", "CW seen from above"] * 2


def test_sitl_hover_physics(sitl):
    fd, _ = sitl
    flying = fd.motor_cmd.min(axis=1) > 0.3
    hover = flying & (np.linalg.norm(np.nan_to_num(fd.v_W, nan=9.0), axis=1) < 0.1)
    assert hover.sum() > 200
    f = np.median(fd.f_B[hover], axis=0)
    assert abs(f[2] + 9.81) < 0.1 and np.all(np.abs(f[:2]) < 0.2)  # -g along z_B, FRD
    assert np.all((np.median(fd.omega[hover], axis=0) > 150) & (np.median(fd.omega[hover], axis=0) < 500))
    assert np.corrcoef(fd.omega[flying, 0], fd.motor_cmd[flying, 0])[0, 1] > 0.9  # the same rotor
    assert np.abs(np.linalg.norm(fd.q_WB, axis=1) - 1).max() < 1e-9
    assert np.nanmin(fd.p_W[:, 2]) < -2.0  # climbs above 2 m: NED z negative
    ok = np.isfinite(fd.p_W[:, 2])
    vz = np.gradient(fd.p_W[ok, 2], fd.t[ok])
    assert np.median(np.abs(vz - fd.v_W[ok, 2])) < 0.05
    assert 15.0 < np.nanmin(fd.vbat) and np.nanmax(fd.vbat) < 16.5  # SITL's 4-cell battery


def test_sitl_warnings_name_channel_and_span(sitl):
    fd, msgs = sitl
    # Position invalid until the estimator aligns: NaN there, with the span.
    bad = np.isnan(fd.p_W[:, 0])
    assert bad[0] and not bad[-1] and 9.0 < fd.t[bad].max() < 10.0
    assert any(m.startswith("sample_px4_events.ulg: vehicle_local_position.x/y/z: flagged invalid by PX4 at 98 "
                            "sample(s), set to NaN: t = ") for m in msgs)
    # Motors stopped on the ground before take-off: reported as a stuck channel with its span.
    assert any(m.startswith("sample_px4_events.ulg: esc_status.esc[0].esc_rpm: stuck (= 0) for 2 s or longer")
               for m in msgs)


def test_bench_log_without_valid_position(ulog_file):
    fd, msgs = _read(ulog_file("sample.ulg"))
    assert fd.p_W is None and fd.v_W is None and fd.omega is None
    assert fd.channels() == ("q_WB", "w_B", "f_B", "motor_cmd")
    assert any("vehicle_local_position.x/y/z: never flagged valid by PX4: p_W left out" in m for m in msgs)
    assert any(m.startswith("sample.ulg: logger: dropout of 62 ms at t = 41.2") for m in msgs)
    assert any("sensor_combined.timestamp: 6 gap(s)" in m for m in msgs)
    g = np.linalg.norm(fd.f_B, axis=1)
    assert abs(np.median(g) - 9.81) < 0.3  # on the bench: |specific force| = g
    # Never armed: outputs at the disarmed PWM (900 us, below PWM_MIN 1075) -> 0, and reported.
    assert fd.motor_cmd.max() == 0.0 and "PWM_MIN/PWM_MAX" in fd.meta["motor_cmd"]
    assert any("actuator_outputs.output[0]: constant (= 900) over the whole log" in m for m in msgs)
    with (
        pytest.raises(FlightLogError, match=r"^sample.ulg: p_W, omega: not in the log"),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", FlightLogWarning)
        read_flight(ulog_file("sample.ulg"), require=("p_W", "omega", "f_B"))


def test_truncated_ulog_reads_its_first_part(ulog_file, tmp_path):
    path = ulog_file("sample_px4_events.ulg")
    full, _ = _read(path)
    raw = path.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(raw[: len(raw) // 2])
    fd, _ = _read(cut)
    assert 0.3 * full.n < fd.n < 0.7 * full.n
    np.testing.assert_array_equal(fd.f_B, full.f_B[: fd.n])
    head = tmp_path / "head.ulg"
    head.write_bytes(raw[:3000])
    with pytest.raises(FlightLogError, match="sensor_combined: topic not in the log"):
        read_ulog(head)
    junk = tmp_path / "junk.ulg"
    junk.write_bytes(b"not a log at all")
    with pytest.raises(FlightLogError, match="not a ULog file"):
        read_ulog(junk)


def test_missing_pyulog_names_the_extra(ulog_file, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyulog", None)  # what an environment without the extra sees
    with pytest.raises(FlightLogError) as e:
        read_flight(ulog_file("sample.ulg"))
    assert str(e.value) == ("sample.ulg: reading PX4 ULog needs the optional extra 'logs': "
                            "pip install 'quadsim[logs]'")


def test_pwm_outputs_as_commands(ulog_file):
    """actuator_outputs (PWM, Motor functions from PWM_MAIN_FUNCn) agree with actuator_motors."""
    path = ulog_file("sample_px4_events.ulg")
    fd_m, _ = _read(path)
    fd_o, _ = _read(path, commands="actuator_outputs")
    assert fd_o.meta["motor_cmd"].startswith("actuator_outputs PWM") and "1000-2000 us" in fd_o.meta["motor_cmd"]
    flying = fd_m.motor_cmd.min(axis=1) > 0.3
    # SITL maps thrust 0..1 onto 1000..2000 us: the same command within a PWM step (1 us = 0.001).
    np.testing.assert_allclose(fd_o.motor_cmd[flying], fd_m.motor_cmd[flying], atol=2e-3)
    assert fd_o.motor_cmd.min() == 0.0  # disarmed 900 us, clipped
    with (
        pytest.raises(FlightLogError, match=r"^sample.ulg: actuator_motors: commands='actuator_motors'"),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", FlightLogWarning)
        read_ulog(ulog_file("sample.ulg"), commands="actuator_motors")
    with pytest.raises(FlightLogError, match="'pwm' is not one of auto, actuator_motors, actuator_outputs"):
        read_ulog(path, commands="pwm")
