"""The z-up adapter (spec 1.6): the same physical flight run with frame = "NED" and frame = "ENU"
gives outputs related exactly by T_W, T_B; and Medke's six rotor-imbalance cases (spec, last
section), which are written in P001's z-up axes, reproduce the spec's table.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import quadsim
from reference_model import (
    T_B,
    T_W,
    angle_diff,
    euler_to_R,
    result_R,
    result_cols,
    simulate_scenario_dict,
    wrap_angle,
)
from test_reference_agreement import make_case, random_initial, random_vehicle, random_input

# Tolerances -----------------------------------------------------------------------------------
ADAPTER_TOL = 1e-9     # NED vs ENU run of one flight: same integrator, only rounding of the
                       # converted inputs differs (observed ~1e-13)
HELPER_TOL = 1e-14     # exact matrix identities evaluated in floating point
REF_POS_TOL = 1e-6     # m: library (ENU) vs the NED reference mapped through the adapter
REF_ATT_TOL = 1e-6     # rotation-matrix entries, same
TABLE_POS_TOL = 1e-4   # m: the spec's table prints 4 decimals (+-5e-5) plus integration error
TABLE_DEG_TOL = 0.06   # deg: the spec prints angles to 0.1 deg (+-0.05) plus integration error
DIRECTION_DEG_TOL = 0.06  # deg: directions of travel printed to 0.1 deg
FLIP_TIME_TOL = 0.006  # s: flip times printed to 0.01 s (+-0.005) plus the 1 ms output grid
STRAIGHT_TOL = 1e-9    # |x + y| / chord for case 6 (spec: 3e-11; rk4 rounding slack)
R_ZERO_TOL = 1e-12     # rad/s: r in case 6 is zero by symmetry, only rounding may remain
LINE_DEG_TOL = 1e-6    # deg: case 6 travels at -45.000 deg at all times


# The adapter, applied by hand ------------------------------------------------------------------
def ned_to_enu_case(case: dict) -> dict:
    """Rewrite a NED/FRD scenario dict as the same physical flight in ENU/FLU (spec 1.6)."""
    out = copy.deepcopy(case)
    v = out["vehicle"]
    J = np.asarray(v["inertia"], dtype=float)
    if J.ndim == 2:
        v["inertia"] = (T_B @ J @ T_B).tolist()         # J_xy, J_xz change sign
    if "rotors" in v:
        for r in v["rotors"]:
            r["position"] = (T_B @ np.asarray(r["position"])).tolist()
    ini = out["initial"]
    phi, th, psi = ini["attitude"]
    ini["position"] = (T_W @ np.asarray(ini["position"])).tolist()
    ini["velocity"] = (T_W @ np.asarray(ini["velocity"])).tolist()
    ini["attitude"] = [phi, -th, float(wrap_angle(np.pi / 2 - psi))]
    ini["angular_velocity"] = (T_B @ np.asarray(ini["angular_velocity"])).tolist()
    out.setdefault("simulation", {})["frame"] = "ENU"
    return out


def map_rows(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    return X @ M.T


def test_adapter_euler_identity():
    """Spec 1.6: R' = T_W R T_B is the ZYX matrix of (phi, -theta, pi/2 - psi)."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        phi, psi = rng.uniform(-np.pi, np.pi, 2)
        th = rng.uniform(-np.pi / 2, np.pi / 2)
        lhs = T_W @ euler_to_R(phi, th, psi) @ T_B
        assert np.abs(lhs - euler_to_R(phi, -th, np.pi / 2 - psi)).max() < HELPER_TOL
    # both are proper rotations, so cross products (torques, omega x v) map unchanged
    assert abs(np.linalg.det(T_W) - 1) < HELPER_TOL and abs(np.linalg.det(T_B) - 1) < HELPER_TOL


def _adapter_case(seed: int) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence([4242, seed]))
    layout = ["+", "x", "rotors"][seed % 3]
    vd = random_vehicle(rng, layout, full_inertia=bool(seed % 2 == 0))
    kind = ["const", "speed_table", "thrust_table"][(seed // 3) % 3]
    return {"vehicle": vd, "initial": random_initial(rng), "input": random_input(rng, vd, kind)}


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("integrator,dt", [("rk4", 1e-3), ("DOP853", 1e-2)])
def test_ned_and_enu_runs_map_onto_each_other(seed, integrator, dt):
    ned = _adapter_case(seed)
    ned["simulation"] = {"duration": 2.0, "dt": dt, "integrator": integrator}
    if integrator == "DOP853":
        ned["simulation"].update(rtol=1e-12, atol=1e-12)
    enu = ned_to_enu_case(ned)
    rn = quadsim.simulate(quadsim.load_scenario(ned))
    re = quadsim.simulate(quadsim.load_scenario(enu))
    assert rn.status == re.status == quadsim.RunStatus.COMPLETED
    assert rn.columns == re.columns and np.array_equal(rn.t, re.t)
    col = lambda r, names: result_cols(r, names)  # noqa: E731
    checks = {
        "position": (col(re, ["x", "y", "z"]), map_rows(T_W, col(rn, ["x", "y", "z"]))),
        "world velocity": (col(re, ["vx", "vy", "vz"]), map_rows(T_W, col(rn, ["vx", "vy", "vz"]))),
        "body velocity": (col(re, ["u", "v", "w"]), map_rows(T_B, col(rn, ["u", "v", "w"]))),
        "body rates": (col(re, ["p", "q", "r"]), map_rows(T_B, col(rn, ["p", "q", "r"]))),
        "R": (result_R(re), T_W @ result_R(rn) @ T_B),
    }
    n_rot = len(rn.columns) - rn.columns.index("omega_1")
    om = [f"omega_{i + 1}" for i in range(n_rot)]
    checks["rotor speeds"] = (col(re, om), col(rn, om))
    bad = {k: float(np.abs(a - b).max()) for k, (a, b) in checks.items()
           if not np.abs(a - b).max() < ADAPTER_TOL}
    assert not bad, bad
    # Euler angles: phi' = phi, theta' = -theta, psi' = pi/2 - psi, where well defined
    en, ee = col(rn, ["roll", "pitch", "yaw"]), col(re, ["roll", "pitch", "yaw"])
    ok = np.cos(en[:, 1]) > 1e-2
    assert np.abs(angle_diff(ee[ok, 0], en[ok, 0])).max() < 1e-7
    assert np.abs(ee[:, 1] + en[:, 1]).max() < 1e-7
    assert np.abs(angle_diff(ee[ok, 2], np.pi / 2 - en[ok, 2])).max() < 1e-7
    # and the ENU run is the reference's NED flight seen through the adapter
    ref = simulate_scenario_dict(ned, re.t)
    assert np.abs(col(re, ["x", "y", "z"]) - map_rows(T_W, ref.p)).max() < REF_POS_TOL
    assert np.abs(result_R(re) - T_W @ ref.R @ T_B).max() < REF_ATT_TOL


def test_standard_layouts_are_physical_in_enu():
    """'+' rotor 1 is the front rotor in either frame: speeding it up pitches the nose up,
    which is theta > 0 in NED/FRD and theta' < 0 (about y-left) in ENU/FLU."""
    base = make_case(0)  # a '+' vehicle
    om = np.array(base["input"]["rotor_speeds"])
    om_h = np.full(4, om.mean())
    om_h[0] *= 1.01
    om_h[2] /= 1.01
    case = {"vehicle": base["vehicle"], "input": {"rotor_speeds": om_h.tolist()},
            "initial": {"position": [0, 0, 0], "velocity": [0, 0, 0], "attitude": [0, 0, 0],
                        "angular_velocity": [0, 0, 0]},
            "simulation": {"duration": 0.3, "dt": 1e-3}}
    rn = quadsim.simulate(quadsim.load_scenario(case))
    re = quadsim.simulate(quadsim.load_scenario(ned_to_enu_case(case)))
    assert rn["pitch"][-1] > 1e-3 and re["pitch"][-1] < -1e-3
    assert rn["q"][-1] > 0 and re["q"][-1] < 0


# Medke (2016) rotor-imbalance cases -----------------------------------------------------------
OS4_MASS, G_MEDKE = 0.65, 9.81
# case -> P001 rotors with k_i = 0.99
MEDKE_REDUCED = {1: [], 2: [1], 3: [2], 4: [3], 5: [4], 6: [1, 2]}
# spec table: x, y, z [m] at 1.5 s (P001 axes)
MEDKE_FINAL = {1: (0.0, 0.0, 1.1036), 2: (-0.0137, -1.2465, 0.9199), 3: (1.2465, 0.0137, 0.9199),
               4: (0.0137, 1.2465, 0.9199), 5: (-1.2465, -0.0137, 0.9199),
               6: (1.2271, -1.2271, 0.7401)}
MEDKE_DIRECTION = {2: -90.6, 3: 0.6, 4: 89.4, 5: -179.4, 6: -45.0}   # deg, atan2(y, x)
MEDKE_YAW = {2: -2.1, 3: 2.3, 4: -2.1, 5: 2.3, 6: 11.7}              # deg at 1.5 s
MEDKE_TILT = {1: 0.0, 2: 34.7, 3: 34.7, 4: 34.7, 5: 34.7, 6: 49.0}   # deg at 1.5 s
MEDKE_FLIP_TIME = {2: 2.36, 3: 2.36, 4: 2.36, 5: 2.36, 6: 2.00}      # s, tilt reaches 90 deg
# spec rotors 1..4 are P001 rotors 2, 1, 4, 3
SPEC_FROM_P001 = [2, 1, 4, 3]


def medke_thrust_rows(case: int, times) -> list:
    """F_i = k_i m g / 4 (1 + 0.2 t) in spec rotor order, at the given times (spec set-up)."""
    k = {j: (0.99 if j in MEDKE_REDUCED[case] else 1.0) for j in range(1, 5)}
    return [[k[j] * OS4_MASS * G_MEDKE / 4 * (1 + 0.2 * t) for j in SPEC_FROM_P001] for t in times]


def medke_enu_dict(case: int, t_end: float) -> dict:
    """Medke case written from the spec text (not from the built-in file), P001 axes = ENU."""
    return {"vehicle": {"preset": "os4", "gravity": G_MEDKE, "spin": [1, -1, 1, -1]},
            "input": {"times": [0.0, t_end], "rotor_thrusts": medke_thrust_rows(case, [0.0, t_end])},
            "simulation": {"duration": t_end, "dt": 1e-3, "integrator": "rk4", "frame": "ENU"}}


@pytest.fixture(scope="module")
def medke_runs():
    return {k: quadsim.simulate(quadsim.load_scenario(f"medke-{k}")) for k in range(1, 7)}


def _at(res, t):
    i = int(np.argmin(np.abs(res.t - t)))
    assert abs(res.t[i] - t) < 1e-9
    return i


@pytest.mark.parametrize("case", range(1, 7))
def test_builtin_medke_scenario_encodes_the_spec_setup(case):
    scn = quadsim.load_scenario(f"medke-{case}")
    mine = quadsim.simulate(quadsim.load_scenario(medke_enu_dict(case, 1.5)))
    res = quadsim.simulate(scn)
    assert np.array_equal(res.t, mine.t)
    assert np.abs(res.data - mine.data).max() < ADAPTER_TOL


@pytest.mark.parametrize("case", range(1, 7))
def test_medke_final_positions_match_spec_table(case, medke_runs):
    res = medke_runs[case]
    assert res.status == quadsim.RunStatus.COMPLETED
    i = _at(res, 1.5)
    got = np.array([res["x"][i], res["y"][i], res["z"][i]])
    assert np.abs(got - MEDKE_FINAL[case]).max() < TABLE_POS_TOL, (got, MEDKE_FINAL[case])


@pytest.mark.parametrize("case", range(1, 7))
def test_medke_tilt_direction_and_yaw(case, medke_runs):
    res = medke_runs[case]
    i = _at(res, 1.5)
    R = result_R(res)
    tilt = np.degrees(np.arccos(np.clip(R[i, 2, 2], -1, 1)))
    assert abs(tilt - MEDKE_TILT[case]) < TABLE_DEG_TOL, tilt
    if case == 1:
        assert np.abs(result_cols(res, ["x", "y"])).max() < 1e-12          # only +z
        assert np.abs(result_cols(res, ["roll", "pitch", "yaw"])).max() < 1e-12
        return
    direction = np.degrees(np.arctan2(res["y"][i], res["x"][i]))
    assert abs(direction - MEDKE_DIRECTION[case]) < DIRECTION_DEG_TOL, direction
    yaw = np.degrees(res["yaw"][i])
    assert abs(yaw - MEDKE_YAW[case]) < TABLE_DEG_TOL, yaw


def test_medke_case6_straight_line_and_no_yaw_rate(medke_runs):
    res = medke_runs[6]
    x, y = res["x"], res["y"]
    chord = np.hypot(x, y)
    assert np.all(np.abs(x + y) <= STRAIGHT_TOL * chord + 1e-15)
    moving = chord > 1e-6
    line = np.degrees(np.arctan2(y[moving], x[moving]))
    assert np.abs(line + 45.0).max() < LINE_DEG_TOL
    assert np.abs(res["r"]).max() < R_ZERO_TOL
    assert np.abs(res["p"] - res["q"]).max() < R_ZERO_TOL                  # p = q
    assert res["yaw"][-1] > 0                                             # Euler psi grows (kinematic)


@pytest.mark.parametrize("case", [2, 3, 4, 5, 6])
def test_medke_flip_times(case):
    res = quadsim.simulate(quadsim.load_scenario(medke_enu_dict(case, 2.6)))
    R = result_R(res)
    tilt = np.degrees(np.arccos(np.clip(R[:, 2, 2], -1, 1)))
    assert tilt.max() > 90.0
    t_flip = res.t[np.argmax(tilt >= 90.0)]
    assert abs(t_flip - MEDKE_FLIP_TIME[case]) < FLIP_TIME_TOL, t_flip


@pytest.mark.parametrize("case", range(1, 7))
def test_medke_matches_ned_reference_through_adapter(case, medke_runs):
    """Spec: 'take P001's earth axes as (east, north, up), start with psi_NED = 90 deg'."""
    res = medke_runs[case]
    ned = {"vehicle": {"preset": "os4", "gravity": G_MEDKE, "spin": [1, -1, 1, -1]},
           "initial": {"attitude": [0.0, 0.0, np.pi / 2]},
           "input": {"times": [0.0, 1.5], "rotor_thrusts": medke_thrust_rows(case, [0.0, 1.5])}}
    ref = simulate_scenario_dict(ned, res.t)
    assert np.abs(result_cols(res, ["x", "y", "z"]) - map_rows(T_W, ref.p)).max() < REF_POS_TOL
    assert np.abs(result_R(res) - T_W @ ref.R @ T_B).max() < REF_ATT_TOL
    assert np.abs(result_cols(res, ["p", "q", "r"]) - map_rows(T_B, ref.w)).max() < REF_POS_TOL
