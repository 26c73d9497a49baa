"""The FlightData table itself and the read_flight dispatcher."""

from __future__ import annotations

import numpy as np
import pytest

from quadsim.flightlog import FlightData, FlightLogError, log_format, read_flight


def _fd(n=5, **kw):
    t = np.arange(n) * 0.1
    return FlightData(name="x", source="csv", t=t, **kw)


def test_channels_rotors_window_and_frozen_arrays():
    n = 11
    fd = _fd(n, omega=np.ones((n, 6)), f_B=np.zeros((n, 3)), mocap_t=np.array([-0.05, 0.33, 0.9]),
             mocap_p_W=np.zeros((3, 3)))
    assert fd.channels() == ("f_B", "omega", "mocap_p_W") and fd.n_rotors == 6 and fd.duration == pytest.approx(1.0)
    w = fd.window(0.25, 0.55)
    np.testing.assert_allclose(w.t, [0.3, 0.4, 0.5])
    assert w.mocap_t.tolist() == [0.33] and w.omega.shape == (3, 6)
    with pytest.raises(ValueError, match="read-only"):
        fd.omega[0, 0] = 2.0
    with pytest.raises(ValueError, match="holds no sample"):
        fd.window(5.0, 6.0)
    cols = list(fd.to_pandas().columns)
    assert cols == ["t", "fx", "fy", "fz"] + [f"omega_{i}" for i in range(1, 7)]


@pytest.mark.parametrize("kw, match", [
    ({"p_W": np.zeros((4, 3))}, r"FlightData.p_W: shape \(4, 3\)"),
    ({"q_WB": np.zeros((5, 3))}, "FlightData.q_WB"),
    ({"omega": np.zeros((5, 4)), "motor_cmd": np.zeros((5, 3))}, "different rotor counts"),
    ({"mocap_p_W": np.zeros((2, 3))}, "need their times"),
])
def test_inconsistent_tables_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        _fd(5, **kw)


def test_time_must_increase():
    with pytest.raises(ValueError, match="strictly increasing"):
        FlightData(name="x", source="csv", t=np.array([0.0, 0.1, 0.1]))


def test_require_names_what_is_missing():
    fd = _fd(5, vbat=np.ones(5), meta={"path": "/some/where/log.csv"})
    assert fd.require("vbat") is fd
    with pytest.raises(FlightLogError, match=r"^log.csv: omega, w_B: not in the log \(it holds vbat\)$"):
        fd.require("omega", "w_B", "vbat")
    with pytest.raises(ValueError, match="unknown channel"):
        fd.require("rotor_speed")


def test_dispatch_by_content(cf_log, ulog_file, tmp_path):
    assert log_format(cf_log("jana00")) == "crazyflie-sd"  # no extension: the 0xBC byte decides
    assert log_format(ulog_file("sample.ulg")) == "px4-ulog"
    renamed = tmp_path / "flight.bin"
    renamed.write_bytes(ulog_file("sample.ulg").read_bytes()[:4096])
    assert log_format(renamed) == "px4-ulog"
    csv = tmp_path / "flight.txt"
    csv.write_text("# frame: NED\nt[s],vbat[V]\n0,3.7\n0.1,3.6\n")
    assert log_format(csv) == "csv" and read_flight(csv).vbat.tolist() == [3.7, 3.6]
    junk = tmp_path / "flight.dat"
    junk.write_bytes(b"\x00\x01\x02garbage")
    with pytest.raises(FlightLogError, match=r"^flight.dat: unknown log format \(expected a Crazyflie"):
        read_flight(junk)
    with pytest.raises(FlightLogError, match=r"^missing: cannot read"):
        read_flight(tmp_path / "missing")
    with pytest.raises(FlightLogError, match="option not accepted for a csv log"):
        read_flight(csv, recover=True)


def test_error_and_warning_lines():
    e = FlightLogError("/data/flights/jana00", "rpm.m3", "not in the log\nat all")
    assert str(e) == "jana00: rpm.m3: not in the log\\nat all" and isinstance(e, ValueError)
    assert (e.path, e.channel) == ("/data/flights/jana00", "rpm.m3")
    assert str(FlightLogError("jana00 and jana02 overlap")) == "jana00 and jana02 overlap"
