"""Damaged and unusual Crazyflie SD logs, built from the real bytes or with the test's own writer."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from sdlog_writer import from_events, header, log_bytes

from quadsim.flightlog import FlightLogError, FlightLogWarning, read_crazyflie_sd, read_flight
from quadsim.flightlog.crazyflie import parse_header, read_events


@pytest.fixture
def real(cf_log):
    path = cf_log("jana02")
    return path, path.read_bytes(), read_events(path)


def _quiet_read(path, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fd = read_crazyflie_sd(path, **kw)
    return fd, [str(w.message) for w in caught if issubclass(w.category, FlightLogWarning)]


def test_writer_reproduces_the_real_file_byte_for_byte(real):
    """Parser and an independent writer agree on every byte, header and CRC-32 included."""
    _, raw, sd = real
    assert log_bytes(sd.version, *from_events(sd)) == raw


def test_truncated_log_is_an_error_or_recovered(real, tmp_path):
    path, raw, _ = real
    full, _ = _quiet_read(path)
    cut = tmp_path / "cut"
    cut.write_bytes(raw[: len(raw) // 2 + 37])  # ends inside a record, no trailer
    with pytest.raises(FlightLogError, match=r"^cut: records: truncated: the file ends inside a record at byte \d+"):
        read_crazyflie_sd(cut)
    fd, msgs = _quiet_read(cut, recover=True)
    assert any("truncated" in m and "after the last complete record at log time" in m for m in msgs)
    assert 0.4 * full.n < fd.n < 0.6 * full.n
    np.testing.assert_array_equal(fd.omega, full.omega[: fd.n])
    np.testing.assert_array_equal(fd.t, full.t[: fd.n])
    # Cut right after the first records (a record boundary): no trailer.
    _, types, start = parse_header(raw, path)
    sizes = {eid: et.dtype.itemsize for eid, et in types.items()}
    end = start
    for _ in range(3):
        end += sizes[int.from_bytes(raw[end:end + 2], "little")]
    cut.write_bytes(raw[:end])
    with pytest.raises(FlightLogError, match="truncated: no CRC-32 trailer after the last record"):
        read_crazyflie_sd(cut)


def test_flipped_byte_fails_the_crc(real, tmp_path):
    path, raw, sd = real
    bad = bytearray(raw)
    _, _, start = parse_header(raw, path)
    # Flip a byte of the first record's first variable (after its id and time stamp): records still decode.
    bad[start + 2 + 8 + 1] ^= 0x10
    p = tmp_path / "flipped"
    p.write_bytes(bytes(bad))
    with pytest.raises(FlightLogError, match="CRC-32 mismatch"):
        read_flight(p)
    fd, msgs = _quiet_read(p, recover=True)
    assert any("CRC-32 mismatch" in m for m in msgs) and fd.meta["problems"]


def test_corrupted_event_id_names_the_byte(real, tmp_path):
    path, raw, sd = real
    _, _, start = parse_header(raw, path)
    bad = bytearray(raw)
    bad[start] = bad[start + 1] = 0x77  # the first record's event id
    p = tmp_path / "badid"
    p.write_bytes(bytes(bad))
    with pytest.raises(FlightLogError, match=rf"corrupted record at byte {start} of {len(raw)} \(unknown event id\)"):
        read_crazyflie_sd(p)


@pytest.mark.parametrize("n_bytes, reason", [(0, "not a Crazyflie SD log"), (3, "header"), (60, "header")])
def test_truncated_header(real, tmp_path, n_bytes, reason):
    _, raw, _ = real
    p = tmp_path / "head"
    p.write_bytes(raw[:n_bytes])
    with pytest.raises(FlightLogError, match=reason):
        read_crazyflie_sd(p)


def test_unsupported_version_and_bad_type_letter(tmp_path):
    p = tmp_path / "v3"
    p.write_bytes(log_bytes(2, [(1, "e", [("a", "f")])], [])[:1] + b"\x03\x00" + b"\x00\x00" + b"\0\0\0\0")
    with pytest.raises(FlightLogError, match="format version 3 is not supported"):
        read_crazyflie_sd(p)
    p.write_bytes(header(2, [(1, "e", [("a", "Z")])]) + b"\0\0\0\0")
    with pytest.raises(FlightLogError, match=r"e\.a\(Z\): variable must read name\(T\)"):
        read_crazyflie_sd(p)


def test_missing_channel_warns_and_require_fails(real, tmp_path):
    _, _, sd = real
    p = tmp_path / "no_m3"
    p.write_bytes(log_bytes(2, *from_events(sd, drop={"fixedFrequency": ["rpm.m3"]})))
    fd, msgs = _quiet_read(p)
    assert fd.omega is None and fd.f_B is not None
    assert any(m.startswith("no_m3: rpm.m3: not in the log while rpm.m1, rpm.m2, rpm.m4 are: omega left out")
               for m in msgs)
    with (
        pytest.raises(FlightLogError, match=r"^no_m3: omega: not in the log \(it holds p_W, q_WB"),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", FlightLogWarning)
        read_flight(p, require=("omega", "f_B"))
    # The whole group absent (a Crazyflie without the RPM deck): no warning, no channel.
    p2 = tmp_path / "no_rpm"
    p2.write_bytes(log_bytes(2, *from_events(sd, drop={"fixedFrequency": [f"rpm.m{i}" for i in range(1, 5)]})))
    fd2, msgs2 = _quiet_read(p2)
    assert fd2.omega is None and not any(": rpm." in m for m in msgs2)


def test_version_1_millisecond_time_stamps(real, tmp_path):
    _, _, sd = real
    full = read_events_to_fd(real)
    p = tmp_path / "v1"
    p.write_bytes(log_bytes(1, *from_events(sd, ts_scale=1e-3)))
    fd, _ = _quiet_read(p)
    assert fd.meta["format_version"] == 1
    assert np.all(np.diff(fd.t) > 0) and np.all(np.abs(fd.t * 1e3 - np.round(fd.t * 1e3)) < 1e-9)
    # Same samples as the version-2 file (those that still have distinct millisecond stamps).
    np.testing.assert_allclose(fd.t[-1], full.t[-1], atol=2e-3)
    assert fd.n > 0.8 * full.n


def read_events_to_fd(real):
    path, _, _ = real
    return _quiet_read(path)[0]


def _edit_span(field, t0, t1, value=None, drop=False):
    def edit(name, rec):
        if name != "fixedFrequency":
            return None
        t = (rec["timestamp"] - rec["timestamp"][0]) * 1e-6
        inside = (t >= t0) & (t <= t1)
        if drop:
            return ~inside
        rec[field][inside] = value
        return None
    return edit


def test_time_gap_is_named_with_its_span(real, tmp_path):
    _, _, sd = real
    p = tmp_path / "gap"
    p.write_bytes(log_bytes(2, *from_events(sd, edit=_edit_span(None, 3.0, 3.5, drop=True))))
    fd, msgs = _quiet_read(p)
    gaps = [g for g in fd.meta["gaps"]["fixedFrequency"] if g[1] - g[0] > 0.4]
    assert len(gaps) == 1 and abs(gaps[0][0] - 3.0) < 0.01 and abs(gaps[0][1] - 3.5) < 0.01
    assert any(m.startswith("gap: fixedFrequency.timestamp:") and "t = 2.99" in m for m in msgs)


def test_time_going_back_is_dropped_with_a_warning(real, tmp_path):
    _, _, sd = real
    def edit(name, rec):
        if name == "fixedFrequency":
            rec["timestamp"][1000:1010] = rec["timestamp"][500]
        return None
    p = tmp_path / "backwards"
    p.write_bytes(log_bytes(2, *from_events(sd, edit=edit)))
    fd, msgs = _quiet_read(p)
    full = read_events_to_fd(real)
    assert fd.n == full.n - 10 and np.all(np.diff(fd.t) > 0)
    assert any("fixedFrequency.timestamp: time does not increase at 10 sample(s), dropped" in m for m in msgs)


def test_dead_and_stuck_sensors(real, tmp_path):
    _, _, sd = real
    p = tmp_path / "stuck"
    p.write_bytes(log_bytes(2, *from_events(sd, edit=_edit_span("rpm.m2", 2.0, 5.0, value=0))))
    _, msgs = _quiet_read(p)
    assert any(m.startswith("stuck: rpm.m2: stuck (= 0) for 2 s or longer: t = 2.00") and "-5.00" in m for m in msgs)

    def zero_gyro(name, rec):
        if name == "fixedFrequency":
            for c in ("gyro.x", "gyro.y", "gyro.z"):
                rec[c] = 0.0
        return None
    p2 = tmp_path / "dead"
    p2.write_bytes(log_bytes(2, *from_events(sd, edit=zero_gyro)))
    _, msgs2 = _quiet_read(p2)
    for c in ("gyro.x", "gyro.y", "gyro.z"):
        assert any(m.startswith(f"dead: {c}: constant (= 0) over the whole log") for m in msgs2)


def test_nan_values_are_named_with_their_span(real, tmp_path):
    _, _, sd = real
    p = tmp_path / "nan"
    p.write_bytes(log_bytes(2, *from_events(sd, edit=_edit_span("acc.x", 1.0, 1.2, value=np.nan))))
    fd, msgs = _quiet_read(p)
    nan_t = fd.t[np.isnan(fd.f_B[:, 0])]
    assert nan_t.size > 90 and nan_t.min() >= 1.0 and nan_t.max() <= 1.2
    assert any(m.startswith(f"nan: acc.x: {nan_t.size} NaN/infinite value(s): t = 1.00") for m in msgs)


def test_synthetic_log_known_values(tmp_path):
    """A log written from scratch: each unit and axis conversion checked on a known value."""
    ff = [("stateEstimate.x", "f"), ("stateEstimate.y", "f"), ("stateEstimate.z", "f"),
          ("stateEstimate.qx", "f"), ("stateEstimate.qy", "f"), ("stateEstimate.qz", "f"), ("stateEstimate.qw", "f"),
          ("gyro.x", "f"), ("gyro.y", "f"), ("gyro.z", "f"), ("acc.x", "f"), ("acc.y", "f"), ("acc.z", "f")]
    ff += [(f"rpm.m{i}", "H") for i in range(1, 5)] + [(f"pwm.m{i}_pwm", "H") for i in range(1, 5)]
    ff += [("pm.vbatMV", "H")]
    pose = [("locSrv.x", "f"), ("locSrv.y", "f"), ("locSrv.z", "f")]
    types = [(0xFFFF, "fixedFrequency", ff), (8, "estPose", pose)]
    s = np.sqrt(0.5)
    rows = []
    for k in range(50):
        ts = 10_000_000 + 2000 * k
        # ENU (1, 2, 0.5), nose north (ENU yaw +90 deg), FLU rates (10, 20, 30) deg/s, +1 g up.
        rows.append((0xFFFF, ts, (1.0, 2.0, 0.5, 0.0, 0.0, s, s, 10.0 + k * 1e-3, 20.0, 30.0, 0.0, 0.0, 1.0 + k * 1e-4,
                                  6000 + k, 12000, 3000, 600, 65535, 0, 32768, 100, 3700 + k)))
        if k % 5 == 0:
            rows.append((8, ts + 500, (1.0, 2.0, 0.5 + k * 1e-3)))
    p = tmp_path / "synthetic"
    p.write_bytes(log_bytes(2, types, rows))
    fd, msgs = _quiet_read(p)
    assert fd.n == 50 and fd.mocap_t.size == 10 and fd.v_W is None
    np.testing.assert_allclose(fd.t[:3], [0.0, 0.002, 0.004])
    np.testing.assert_allclose(fd.mocap_t[:2], [0.0005, 0.0105])
    np.testing.assert_allclose(fd.p_W[0], [2.0, 1.0, -0.5], atol=1e-7)
    np.testing.assert_allclose(fd.q_WB[0], [1.0, 0.0, 0.0, 0.0], atol=1e-7)  # nose north = NED yaw 0
    np.testing.assert_allclose(fd.w_B[0], np.radians([10.0, -20.0, -30.0]), rtol=1e-6)
    np.testing.assert_allclose(fd.f_B[0], [0.0, 0.0, -9.81], rtol=1e-6)
    np.testing.assert_allclose(fd.omega[0], np.array([6000, 12000, 3000, 600]) * np.pi / 30)
    np.testing.assert_allclose(fd.motor_cmd[0], [1.0, 0.0, 32768 / 65535, 100 / 65535])
    np.testing.assert_allclose(fd.vbat[0], 3.7)
    np.testing.assert_allclose(fd.mocap_p_W[1], [2.0, 1.0, -0.505], atol=1e-7)
    assert not any("gap" in m for m in msgs)
