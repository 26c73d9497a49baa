"""Reading run folders back as results, and vehicle geometry for the views."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from quadsim.io.results import RunFileError, read_results as load_run
from quadsim.model.frames import wrap_angle
from quadsim.viz.geometry import vehicle_geometry


def test_load_run_reads_the_folder_contract(medke6):
    run = load_run(medke6)
    assert run.name == "medke-6" and run.frame == "ENU" and run.completed
    assert run.n_rotors == 4 and len(run.t) == 1501 and run.t[-1] == 1.5
    assert not run.has_reference and run.metrics == {} and run.command_columns == ()
    assert run.units["omega_1"] == "rad/s"


def test_csv_only_folder_with_reference_columns(circle):
    run = load_run(circle)
    assert not (circle / "trajectory.parquet").exists()
    assert run.has_reference and run.has("yaw_ref") and run.metrics["laps"] == pytest.approx(1.5)
    assert len(run.t) == 12001


def test_controlled_run_exposes_commands(controlled):
    run = load_run(controlled)
    assert run.has_reference and run.command_columns == ("thrust_cmd",)


def test_from_result_matches_the_folder(medke6):
    from quadsim.io.scenario import load_scenario
    from quadsim.run import simulate

    mem = simulate(load_scenario("medke-6"))
    disk = load_run(medke6)
    assert mem.columns == disk.columns and mem.frame == disk.frame
    np.testing.assert_array_equal(mem.data, disk.data)


@pytest.mark.parametrize("scenario, overrides", [
    ("medke-6", []),                                   # ENU, '+' layout
    ("flip", []),                                      # NED, '+' layout
    ("p000-hover", ["vehicle.layout=\"x\""]),          # NED, 'x' layout
    ("medke-6", ["vehicle.spin=[-1, 1, -1, 1]"]),      # spin override
])
def test_geometry_is_the_models_geometry(scenario, overrides):
    """vehicle_geometry (run body axes) mapped to FRD equals io.vehicle.build_rotors."""
    from quadsim.io.vehicle import build_rotors
    from quadsim.model.frames import Frame, body_vectors
    from quadsim.io.scenario import load_scenario

    s = load_scenario(scenario, overrides)
    frame = s.simulation.frame
    geom = vehicle_geometry(s.to_dict(), frame)  # what summary.json stores
    rotors = build_rotors(s.vehicle, frame)
    np.testing.assert_allclose(body_vectors(geom.positions, Frame(frame)), rotors.p_BRi_B, atol=1e-15)
    np.testing.assert_array_equal(geom.spin, rotors.spin)
    assert geom.up @ np.array([0, 0, 1.0]) == (-1.0 if frame == "NED" else 1.0)


def test_explicit_rotor_positions_are_in_the_scenarios_body_axes():
    scen = {"vehicle": {"rotors": [{"position": [0.1, 0.2, 0.0], "spin": 1}, {"position": [-0.1, 0.2, 0.0], "spin": -1},
                                   {"position": [-0.1, -0.2, 0.0], "spin": 1}, {"position": [0.1, -0.2, 0.0], "spin": -1}]}}
    for frame in ("NED", "ENU"):
        g = vehicle_geometry(scen, frame)
        np.testing.assert_array_equal(g.positions[:, :2], [[0.1, 0.2], [-0.1, 0.2], [-0.1, -0.2], [0.1, -0.2]])
        assert g.arm_length == pytest.approx(np.hypot(0.1, 0.2))


def test_bad_folders_raise_one_line_errors(tmp_path, medke6):
    with pytest.raises(RunFileError, match="no such folder"):
        load_run(tmp_path / "nope")
    with pytest.raises(RunFileError, match="no summary.json"):
        load_run(tmp_path)
    bad = tmp_path / "bad"
    shutil.copytree(medke6, bad)
    (bad / "summary.json").write_text("{not json")
    with pytest.raises(RunFileError, match="cannot be read as JSON"):
        load_run(bad)
    shutil.copy(medke6 / "summary.json", bad / "summary.json")
    (bad / "trajectory.parquet").unlink()
    (bad / "trajectory.csv").write_text("t,x\n0,1\n")
    with pytest.raises(RunFileError, match="missing columns y, z"):
        load_run(bad)
    with pytest.raises(RunFileError, match="no layout"):
        vehicle_geometry({"vehicle": {}}, "NED")


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle(np.array([0.0, 3 * np.pi / 2, -np.pi, np.pi, 7.0])),
                               [0.0, -np.pi / 2, np.pi, np.pi, 7.0 - 2 * np.pi])


@pytest.mark.parametrize("name", ["payload-drop", "imu-rest", "figure8-geometric"])
def test_a_result_written_and_read_back_is_the_same_result(tmp_path, name):
    """write_results then read_results: the same columns, rows, metrics, events, sensors and summary."""
    import quadsim

    res = quadsim.simulate(name)
    quadsim.write_results(res, tmp_path)
    back = quadsim.read_results(tmp_path)
    assert back.columns == res.columns and back.units == res.units and back.status is res.status
    np.testing.assert_array_equal(back.data, res.data)
    assert back.metrics == res.metrics and back.events == res.events and back.violations == res.violations
    assert sorted(back.sensors) == sorted(res.sensors)
    for k, table in res.sensors.items():
        assert back.sensors[k].columns == table.columns
        np.testing.assert_array_equal(back.sensors[k].data, table.data)
    assert back.summary() == res.summary() and back.folder == tmp_path
