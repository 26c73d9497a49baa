"""quadsim's equations of motion agree with an independent reference (tests/reference_model.py).

The reference integrates world velocity and the rotation matrix (Rdot = R [w]x) with a
per-rotor sum of r_i x F_i plus reaction torques; quadsim is used only through its public API
(load_scenario / simulate). Random vehicles: "+", "x" and explicit 4-8 rotor lists with
per-rotor coefficients, diagonal and full inertia; random large attitudes, rates and velocities;
constant and tabulated inputs near hover.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import quadsim
from reference_model import (
    angle_diff,
    authority_matrix,
    euler_to_R,
    result_R,
    result_cols,
    simulate_scenario_dict,
    vehicle_from_dict,
)

# Tolerances -----------------------------------------------------------------------------------
POS_TOL = 1e-6      # m: the brief's bar; both sides integrate far tighter (observed ~1e-9)
ATT_TOL = 1e-6      # rotation-matrix entries (dimensionless), same bar as positions
VEL_TOL = 1e-6      # m/s: velocity is integrated one level below position, same accuracy
RATE_TOL = 1e-6     # rad/s: body rates, same accuracy class
EULER_TOL = 1e-6    # rad: Euler angles where cos(theta) > EULER_COS_MIN (R error / cos theta)
EULER_COS_MIN = 1e-2  # below this roll and yaw are ill-conditioned functions of R
SPEED_TOL = 1e-9    # rad/s: commanded speeds are exact interpolation, only rounding differs
ACC_TOL = 1e-7      # m/s^2 and rad/s^2: mean acceleration over a 10 ms drop, DOP853 at 1e-12
TIME_TOL = 1e-12    # s: output grid must be the nominal grid up to rounding
HOVER_DRIFT_TOL = 1e-9  # m, rad: exact trim, only rounding of omega_h^2 can move the vehicle

DURATION = 3.0      # s: long enough for large attitude excursions, short for runtime
N_CASES = 18        # layouts x input kinds x 2 seeds


# Random scenario generation -------------------------------------------------------------------
def random_inertia(rng: np.random.Generator, full: bool) -> list:
    """Principal moments obeying the triangle inequality; rotated by a random rotation if full."""
    while True:
        d = rng.uniform(0.004, 0.03, size=3)
        d.sort()
        if d[0] + d[1] > d[2] * 1.02:
            break
    if not full:
        return list(rng.permutation(d))
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    J = Q @ np.diag(d) @ Q.T
    J = 0.5 * (J + J.T)
    assert np.all(np.linalg.eigvalsh(J) > 0)
    return J.tolist()


def random_vehicle(rng: np.random.Generator, layout: str, full_inertia: bool) -> dict:
    vd = {"mass": float(rng.uniform(0.3, 2.0)),
          "inertia": random_inertia(rng, full_inertia),
          "thrust_coefficient": float(rng.uniform(5e-6, 4e-5)),
          "gravity": float(rng.choice([9.80665, 9.81, 3.71]))}
    vd["torque_coefficient"] = float(vd["thrust_coefficient"] * rng.uniform(0.01, 0.03))
    if layout in ("+", "x"):
        vd["layout"] = layout
        vd["arm_length"] = float(rng.uniform(0.05, 0.35))
        if rng.random() < 0.5:  # mirrored vehicle: explicit spin override
            vd["spin"] = [1, -1, 1, -1] if layout == "+" else [-1, 1, -1, 1]
        return vd
    n = int(rng.integers(4, 9))
    while True:
        ang = 2 * np.pi * np.arange(n) / n + rng.uniform(-0.25, 0.25, size=n) * (2 * np.pi / n)
        rad = rng.uniform(0.08, 0.3, size=n)
        rotors = []
        for i in range(n):
            r = {"position": [float(rad[i] * np.cos(ang[i])), float(rad[i] * np.sin(ang[i])),
                              float(rng.uniform(-0.03, 0.03))],
                 "spin": int(1 if i % 2 else -1)}
            if rng.random() < 0.7:  # per-rotor coefficients, others fall back to the vehicle's
                r["thrust_coefficient"] = float(vd["thrust_coefficient"] * rng.uniform(0.85, 1.15))
                r["torque_coefficient"] = float(vd["torque_coefficient"] * rng.uniform(0.85, 1.15))
            rotors.append(r)
        trial = dict(vd, rotors=rotors)
        veh = vehicle_from_dict(trial)
        A = authority_matrix(veh)
        sv = np.linalg.svd(A / np.abs(A).max(axis=1, keepdims=True), compute_uv=False)
        om2 = hover_speeds_squared(trial)
        if sv[-1] > 1e-2 and np.all(om2 > 0):  # full (T, tau) authority and a positive hover
            return trial


def hover_speeds_squared(vd: dict) -> np.ndarray:
    """Minimum-norm omega^2 producing T = m g and zero torque (reference geometry)."""
    veh = vehicle_from_dict(vd)
    A = authority_matrix(veh)
    om2, *_ = np.linalg.lstsq(A, np.array([veh.mass * veh.gravity, 0.0, 0.0, 0.0]), rcond=None)
    return om2


def random_input(rng: np.random.Generator, vd: dict, kind: str) -> dict:
    om_h = np.sqrt(hover_speeds_squared(vd))
    kF = np.array([r.get("thrust_coefficient", vd["thrust_coefficient"])
                   for r in vd["rotors"]]) if "rotors" in vd else vd["thrust_coefficient"]
    if kind == "const":
        return {"rotor_speeds": (om_h * (1 + rng.uniform(-0.01, 0.01, om_h.size))).tolist()}
    n_rows = int(rng.integers(2, 5))
    t0 = float(rng.choice([0.0, 0.25]))          # > 0: the first row is held before t0
    # breakpoints on the 1 ms grid (rk4 steps across no kink); the last row may be held
    times = np.round(np.sort(rng.uniform(t0 + 0.1, DURATION - 0.2, n_rows - 1)), 3)
    times = np.concatenate([[t0], times])
    times = np.maximum.accumulate(times + 1e-3 * np.arange(n_rows))
    speeds = om_h[None, :] * (1 + rng.uniform(-0.01, 0.01, (n_rows, om_h.size)))
    if kind == "speed_table":
        return {"times": np.round(times, 3).tolist(), "rotor_speeds": speeds.tolist()}
    return {"times": np.round(times, 3).tolist(), "rotor_thrusts": (kF * speeds**2).tolist()}


def random_initial(rng: np.random.Generator) -> dict:
    return {"position": rng.uniform(-5, 5, 3).tolist(),
            "velocity": rng.normal(0, 2.0, 3).tolist(),
            "attitude": [float(rng.uniform(-np.pi, np.pi)), float(rng.uniform(-1.5, 1.5)),
                         float(rng.uniform(-np.pi, np.pi))],
            "angular_velocity": rng.normal(0, 1.0, 3).tolist()}


def make_case(idx: int) -> dict:
    layouts = ["+", "x", "rotors"]
    inputs = ["const", "speed_table", "thrust_table"]
    layout, in_kind = list(itertools.product(layouts, inputs))[idx % 9]
    rng = np.random.default_rng(np.random.SeedSequence([20240607, idx]))
    vd = random_vehicle(rng, layout, full_inertia=bool(idx % 2))
    return {"vehicle": vd, "initial": random_initial(rng), "input": random_input(rng, vd, in_kind)}


def with_sim(case: dict, **sim) -> dict:
    out = {k: v for k, v in case.items()}
    out["simulation"] = dict(sim)
    return out


# Comparison -------------------------------------------------------------------------------------
def assert_agrees(res, ref, label: str) -> None:
    assert res.status == quadsim.RunStatus.COMPLETED, label
    n_rot = ref.speeds.shape[1]
    err = {
        "position": (np.abs(result_cols(res, ["x", "y", "z"]) - ref.p).max(), POS_TOL),
        "attitude R": (np.abs(result_R(res) - ref.R).max(), ATT_TOL),
        "world velocity": (np.abs(result_cols(res, ["vx", "vy", "vz"]) - ref.v_W).max(), VEL_TOL),
        "body velocity": (np.abs(result_cols(res, ["u", "v", "w"]) - ref.v_B).max(), VEL_TOL),
        "body rates": (np.abs(result_cols(res, ["p", "q", "r"]) - ref.w).max(), RATE_TOL),
        "rotor speeds": (np.abs(result_cols(res, [f"omega_{i + 1}" for i in range(n_rot)])
                                - ref.speeds).max(), SPEED_TOL),
    }
    ok = np.cos(ref.euler[:, 1]) > EULER_COS_MIN
    eul = angle_diff(result_cols(res, ["roll", "pitch", "yaw"])[ok], ref.euler[ok])
    err["euler angles"] = (np.abs(eul).max() if eul.size else 0.0, EULER_TOL)
    bad = {k: f"{e:.3e} > {tol:.0e}" for k, (e, tol) in err.items() if not e <= tol}
    assert not bad, f"{label}: {bad}"


def test_random_cases_are_diverse():
    """GIVEN the generator THEN it covers large attitudes, big tumbles, 4-8 rotors, full J."""
    cases = [make_case(i) for i in range(N_CASES)]
    pitches = [abs(c["initial"]["attitude"][1]) for c in cases]
    assert max(pitches) > 0.8
    assert max(abs(c["initial"]["attitude"][0]) for c in cases) > 2.0
    assert any(isinstance(c["vehicle"]["inertia"][0], list) for c in cases)
    assert any(len(c["vehicle"].get("rotors", [])) > 4 for c in cases)


@pytest.mark.parametrize("idx", range(N_CASES))
def test_dop853_agrees_with_reference(idx):
    case = with_sim(make_case(idx), duration=DURATION, dt=0.01, integrator="DOP853",
                    rtol=1e-12, atol=1e-12)
    res = quadsim.simulate(quadsim.load_scenario(case))
    t_nom = np.arange(round(DURATION / 0.01) + 1) * 0.01
    assert res.t.shape == t_nom.shape and np.abs(res.t - t_nom).max() < TIME_TOL
    ref = simulate_scenario_dict(case, res.t)
    assert_agrees(res, ref, f"case {idx} DOP853")


@pytest.mark.parametrize("idx", range(N_CASES))
def test_rk4_agrees_with_reference(idx):
    case = with_sim(make_case(idx), duration=DURATION, dt=1e-3, integrator="rk4")
    res = quadsim.simulate(quadsim.load_scenario(case))
    t_nom = np.arange(round(DURATION / 1e-3) + 1) * 1e-3
    assert res.t.shape == t_nom.shape and np.abs(res.t - t_nom).max() < TIME_TOL
    ref = simulate_scenario_dict(case, res.t)
    assert_agrees(res, ref, f"case {idx} rk4")


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-7])
def test_quaternion_form_at_gimbal_lock_attitude(pitch):
    """Starting exactly at theta = +-90 deg is an ordinary attitude for the quaternion form."""
    case = make_case(4)
    case["initial"]["attitude"] = [0.7, float(pitch), -1.1]
    case = with_sim(case, duration=1.0, dt=1e-3, integrator="rk4", attitude_model="quaternion")
    res = quadsim.simulate(quadsim.load_scenario(case))
    ref = simulate_scenario_dict(case, res.t)
    assert np.abs(result_R(res)[0] - euler_to_R(0.7, pitch, -1.1)).max() < ATT_TOL
    assert_agrees(res, ref, f"gimbal-lock start pitch={pitch}")


def _mean_accelerations(rows, h):
    """Finite differences of (v_W, w) between the first two output rows."""
    return (rows[1] - rows[0]) / h


@pytest.mark.parametrize("seed", range(24))
def test_right_hand_side_on_random_states(seed):
    """Short drops (10 ms) from random states and arbitrary (far from hover) rotor speeds:
    the mean world acceleration and angular acceleration match the reference's."""
    rng = np.random.default_rng(np.random.SeedSequence([777, seed]))
    layout = ["+", "x", "rotors"][seed % 3]
    vd = random_vehicle(rng, layout, full_inertia=bool(seed % 2))
    om_h = np.sqrt(hover_speeds_squared(vd))
    ini = random_initial(rng)
    ini["angular_velocity"] = rng.normal(0, 5.0, 3).tolist()     # fast tumbling
    if seed % 4 == 0:
        ini["attitude"][1] = float(rng.choice([-1, 1]) * (np.pi / 2 - 1e-3))
    inp = {"rotor_speeds": (om_h * rng.uniform(0.0, 1.6, om_h.size)).tolist()}
    h = 0.01
    case = {"vehicle": vd, "initial": ini, "input": inp,
            "simulation": {"duration": h, "dt": h, "integrator": "DOP853", "rtol": 1e-12,
                           "atol": 1e-12}}
    res = quadsim.simulate(quadsim.load_scenario(case))
    ref = simulate_scenario_dict(case, res.t)
    lib = np.column_stack([result_cols(res, ["vx", "vy", "vz"]), result_cols(res, ["p", "q", "r"])])
    rf = np.column_stack([ref.v_W, ref.w])
    a_lib, a_ref = _mean_accelerations(lib, h), _mean_accelerations(rf, h)
    assert np.abs(a_lib - a_ref).max() < ACC_TOL, (a_lib, a_ref)
    assert_agrees(res, ref, f"short drop seed {seed}")


@pytest.mark.parametrize("layout", ["+", "x"])
def test_hover_input_is_the_spec_trim(layout):
    """Spec 6: omega_h = sqrt(m g / (4 k_F)) for both layouts; the vehicle then stays put."""
    rng = np.random.default_rng(np.random.SeedSequence([606, len(layout), ord(layout)]))
    vd = random_vehicle(rng, layout, full_inertia=False)
    yaw = float(rng.uniform(-np.pi, np.pi))
    case = {"vehicle": vd, "input": {"hover": True},
            "initial": {"position": [1.0, -2.0, -3.0], "attitude": [0.0, 0.0, yaw]},
            "simulation": {"duration": 2.0, "dt": 1e-3, "integrator": "rk4"}}
    res = quadsim.simulate(quadsim.load_scenario(case))
    om_h = np.sqrt(vd["mass"] * vd["gravity"] / (4 * vd["thrust_coefficient"]))
    om = result_cols(res, [f"omega_{i}" for i in range(1, 5)])
    assert np.abs(om - om_h).max() < SPEED_TOL * max(1.0, om_h)
    assert np.abs(result_cols(res, ["x", "y", "z"]) - [1.0, -2.0, -3.0]).max() < HOVER_DRIFT_TOL
    assert np.abs(angle_diff(res["yaw"], yaw)).max() < HOVER_DRIFT_TOL
