"""The CSV flight-log layout: round trips of a real flight, units, frames and bad files."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from quadsim.flightlog import FlightLogError, FlightLogWarning, read_crazyflie_sd, read_csv, read_flight, write_csv


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*a, **kw)
    return out, [str(w.message) for w in caught if issubclass(w.category, FlightLogWarning)]


@pytest.mark.parametrize("frame", ["NED", "ENU"])
def test_round_trip_of_a_real_flight(cf_log, tmp_path, frame):
    fd, _ = _quiet(read_crazyflie_sd, cf_log("jana03"))
    path = write_csv(fd, tmp_path / "jana03.csv", frame=frame)
    assert path.read_text().splitlines()[1] == f"# frame: {frame}"
    back, _ = _quiet(read_flight, path)
    assert back.source == "csv" and back.name == "jana03" and back.channels() == fd.channels()
    np.testing.assert_array_equal(back.t, fd.t)
    np.testing.assert_array_equal(back.mocap_t, fd.mocap_t)
    for c in fd.channels():
        np.testing.assert_allclose(getattr(back, c), getattr(fd, c), rtol=0, atol=1e-15, err_msg=c)


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_units_and_enu_axes_are_converted(tmp_path):
    """ENU/FLU, ms, deg/s, g, rpm and mV in the file -> NED/FRD and SI in the table."""
    text = ("# frame: ENU\n# name: handmade\n"
            "t[ms],x[m],y[m],z[m],p[deg/s],q[deg/s],r[deg/s],fx[g],fy[g],fz[g],omega_1[rpm],omega_2[rpm],vbat[mV],"
            "qw,qx,qy,qz\n")
    for k in range(5):  # level, yawed 90 deg left in ENU (nose north)
        text += f"{10 * k},1.0,2.0,{0.5 + k * 0.01},90,0,-180,0.1,0,1,6000,3000,3700,0.7071067811865476,0,0,0.7071067811865476\n"
    fd, _ = _quiet(read_csv, _write(tmp_path, text))
    assert fd.name == "handmade" and fd.n == 5 and fd.n_rotors == 2
    np.testing.assert_allclose(fd.t, [0, 0.01, 0.02, 0.03, 0.04])
    np.testing.assert_allclose(fd.p_W[0], [2.0, 1.0, -0.5])  # north, east, down
    np.testing.assert_allclose(fd.w_B[0], [np.pi / 2, 0.0, np.pi])  # FLU -> FRD: y and z flip
    np.testing.assert_allclose(fd.f_B[0], [0.980665, 0.0, -9.80665])
    np.testing.assert_allclose(fd.omega[0], [200 * np.pi, 100 * np.pi])
    np.testing.assert_allclose(fd.vbat, 3.7)
    # ENU yaw +90 deg (nose north) is NED yaw 0: the identity attitude.
    np.testing.assert_allclose(np.abs(fd.q_WB[0]), [1, 0, 0, 0], atol=1e-12)
    df = fd.to_pandas()
    assert df.attrs["units"]["vbat"] == "V" and list(df.columns)[-1] == "vbat"


@pytest.mark.parametrize("text, match", [
    ("t[s],x[m]\n0,1\n", "frame: declare the axes in a comment line"),
    ("# frame: XYZ\nt[s]\n0\n", "frame: declare the axes"),
    ("# frame: NED\nx[m],y[m],z[m]\n0,0,0\n", "t: no time column"),
    ("# frame: NED\nt[s],x[ft],y[m],z[m]\n0,0,0,0\n1,0,0,0\n", r"x\[ft\]: unit \[ft\] not accepted for x: use one of \[m\], \[mm\]"),
    ("# frame: NED\nt[s],x[m],y[m]\n0,0,0\n1,0,0\n", "z: missing while x, y are given"),
    ("# frame: NED\nt[s],omega_1[rad/s],omega_3[rad/s]\n0,1,1\n1,1,1\n", "omega_2: missing"),
    ("# frame: NED\nt[s],p[rad/s],q[rad/s],r[rad/s]\n0,0,0,0\n1,0,abc,0\n", r"q\[rad/s\]: row 4 holds 'abc', not a number"),
    ("# frame: NED\nt[s],vbat[V]\n0,3.7\n", r"t: only 1 sample row"),
])
def test_bad_csv_files_give_one_line(tmp_path, text, match):
    with pytest.raises(FlightLogError, match=match) as e:
        _quiet(read_csv, _write(tmp_path, text))
    assert "\n" not in str(e.value) and str(e.value).startswith("log.csv: ")


def test_csv_warnings_unknown_column_nan_gap_and_order(tmp_path):
    rows = [f"{0.01 * k:.2f},3.7,{'' if 20 <= k < 25 else 1.0},7" for k in range(60) if not 30 <= k < 40]
    rows.insert(5, "0.01,3.7,1,7")  # time goes back
    text = "# frame: NED\nt[s],vbat[V],cmd_1,extra[m]\n" + "\n".join(rows) + "\n"
    fd, msgs = _quiet(read_csv, _write(tmp_path, text))
    assert fd.n == 50
    assert any(m == "log.csv: extra[m]: unknown column, ignored (the layout is in docs/flightlog.md)" for m in msgs)
    assert any(m == "log.csv: cmd_1: 5 NaN/infinite value(s): t = 0.200-0.240 s" for m in msgs)
    assert any(m.startswith("log.csv: t: 1 gap(s) longer than 50.0 ms") and "t = 0.290-0.400 s" in m for m in msgs)
    assert any(m.startswith("log.csv: t: time does not increase at 1 sample(s), dropped") for m in msgs)
    assert any(m.startswith("log.csv: vbat: constant (= 3.7) over the whole log") for m in msgs)


def test_motion_capture_on_sample_rows_and_on_rows_of_their_own(tmp_path):
    text = ("# frame: NED\nt[s],vbat[V],mocap_x[m],mocap_y[m],mocap_z[m]\n"
            "0.00,3.9,1,2,3\n0.005,,1.5,2,3\n0.01,3.8,,,\n0.02,3.7,2,2,3\n")
    fd, _ = _quiet(read_csv, _write(tmp_path, text))
    np.testing.assert_allclose(fd.t, [0.0, 0.01, 0.02])
    np.testing.assert_allclose(fd.mocap_t, [0.0, 0.005, 0.02])
    np.testing.assert_allclose(fd.mocap_p_W[:, 0], [1.0, 1.5, 2.0])
    assert fd.mocap_q_WB is None and fd.vbat.tolist() == [3.9, 3.8, 3.7]
