"""``quadsim.sim.columns``: the Euler-angle columns lie in the spec's ranges whatever the attitude form.

Spec 1.3: roll and yaw in (-pi, pi]. The quaternion form's angles come from atan2, which returns
-pi for a yaw of exactly 180 deg reached from below (q3 < 0): a yaw of -180 deg was once written as
-3.14159... by the quaternion form and as +3.14159... by the Euler form.
"""

from __future__ import annotations

import math

import pytest

import quadsim


def _first_row(attitude_deg, form, frame):
    z = -10.0 if frame == "NED" else 10.0
    res = quadsim.simulate(quadsim.load_scenario({
        "vehicle": {"preset": "os4"}, "initial": {"position": [0.0, 0.0, z], "attitude_deg": attitude_deg},
        "input": {"hover": True},
        "simulation": {"duration": 0.002, "dt": 0.001, "attitude_model": form, "frame": frame}}))
    return res["roll"][0], res["pitch"][0], res["yaw"][0]


@pytest.mark.parametrize("frame", ["NED", "ENU"])
@pytest.mark.parametrize("attitude_deg, column", [([0.0, 0.0, -180.0], 2), ([0.0, 0.0, 180.0], 2),
                                                  ([-180.0, 0.0, 0.0], 0), ([180.0, 0.0, 30.0], 0)])
def test_angles_at_180_deg_are_pi_in_both_forms(attitude_deg, column, frame):
    quat = _first_row(attitude_deg, "quaternion", frame)
    euler = _first_row(attitude_deg, "euler", frame)
    assert quat[column] == math.pi and euler[column] == math.pi
    for angles in (quat, euler):
        assert -math.pi < angles[0] <= math.pi and -math.pi < angles[2] <= math.pi


def test_motion_capture_euler_columns_use_the_same_range():
    """The motion-capture table's Euler columns come from the same conversion as the trajectory's:
    a noiseless sample of a yaw of -180 deg reads +pi, not -pi."""
    import numpy as np

    from quadsim.model.frames import Frame
    from quadsim.model.state import NX_QUAT, Q_WB, AttitudeModel
    from quadsim.sim.sensors import MOCAP_COLUMNS, mocap_readings

    q = np.array([[math.cos(-math.pi / 2), 0.0, 0.0, math.sin(-math.pi / 2)]])  # yaw -180 deg, q3 < 0
    X = np.zeros((1, NX_QUAT))
    X[0, Q_WB] = q[0]
    rows = mocap_readings(np.zeros(1), X, AttitudeModel.QUATERNION, np.zeros((1, 3)), np.zeros((1, 3)), Frame.NED)
    row = dict(zip(MOCAP_COLUMNS, rows[0]))
    assert row["yaw"] == math.pi and row["roll"] == 0.0
