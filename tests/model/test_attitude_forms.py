"""The 12-state Euler form and the 13-state quaternion form (spec 2, 3) describe the same motion
away from theta = +-90 deg; the Euler form refuses the singularity; the quaternion form flies
through it. Also checks the reference's own rotation helpers against the spec's printed tables.
"""

from __future__ import annotations

import tomllib
from importlib import resources

import numpy as np
import pytest

import quadsim
from reference_model import (
    R_to_euler,
    angle_diff,
    euler_to_R,
    quat_to_R,
    result_R,
    result_cols,
    simulate_scenario_dict,
)
from test_reference_agreement import hover_speeds_squared, random_vehicle

# Tolerances -----------------------------------------------------------------------------------
HELPER_TOL = 1e-14    # exact formulas evaluated two ways: only rounding differs
POS_TOL = 1e-6        # m: brief's bar; both forms integrate to ~1e-10 on these flights
ATT_TOL = 1e-6        # rotation-matrix entries and Euler angles [rad]
VEL_TOL = 1e-6        # m/s
RATE_TOL = 1e-6       # rad/s
FLIP_RK4_POS_TOL = 1e-4  # m: flip table kinks (0.50353 s, ...) fall between rk4 steps, O(dt^2) there
FLIP_DOP_TOL = 1e-6      # m and R entries: DOP853 at rtol 1e-12 resolves the kinks
MODERATE_PITCH = np.radians(70.0)  # "away from the singularity": |theta| stays below this

ADAPTIVE = ["DOP853", "RK45", "LSODA"]


def _flip_data() -> dict:
    """The built-in flip scenario's data (for the reference run)."""
    text = resources.files("quadsim.io").joinpath("scenarios/flip.toml").read_text()
    return tomllib.loads(text)


# Reference helpers vs the spec's printed formulas -------------------------------------------
def _spec_R_euler(phi, th, psi):
    c, s = np.cos, np.sin
    return np.array([
        [c(th) * c(psi), s(phi) * s(th) * c(psi) - c(phi) * s(psi), c(phi) * s(th) * c(psi) + s(phi) * s(psi)],
        [c(th) * s(psi), s(phi) * s(th) * s(psi) + c(phi) * c(psi), c(phi) * s(th) * s(psi) - s(phi) * c(psi)],
        [-s(th), s(phi) * c(th), c(phi) * c(th)]])


def _spec_R_quat(q):
    q0, q1, q2, q3 = q
    return np.array([
        [q0**2 + q1**2 - q2**2 - q3**2, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), q0**2 - q1**2 + q2**2 - q3**2, 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0**2 - q1**2 - q2**2 + q3**2]])


def _spec_euler_to_quat(phi, th, psi):
    cf, sf = np.cos(phi / 2), np.sin(phi / 2)
    ct, st = np.cos(th / 2), np.sin(th / 2)
    cp, sp = np.cos(psi / 2), np.sin(psi / 2)
    return np.array([cf * ct * cp + sf * st * sp, sf * ct * cp - cf * st * sp,
                     cf * st * cp + sf * ct * sp, cf * ct * sp - sf * st * cp])


def test_reference_rotation_helpers_match_spec_tables():
    rng = np.random.default_rng(11)
    for _ in range(200):
        phi, psi = rng.uniform(-np.pi, np.pi, 2)
        th = rng.uniform(-np.pi / 2, np.pi / 2)
        R = euler_to_R(phi, th, psi)
        assert np.abs(R - _spec_R_euler(phi, th, psi)).max() < HELPER_TOL
        q = _spec_euler_to_quat(phi, th, psi)
        assert np.abs(quat_to_R(q) - R).max() < HELPER_TOL
        assert np.abs(quat_to_R(-q) - R).max() < HELPER_TOL
        assert np.abs(_spec_R_quat(q) - R).max() < HELPER_TOL
        assert np.abs(angle_diff(R_to_euler(R), [phi, th, psi])).max() < 1e-9


# Library: output columns consistent --------------------------------------------------------------
def moderate_case(seed: int) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence([31337, seed]))
    vd = random_vehicle(rng, ["+", "x", "rotors"][seed % 3], full_inertia=bool(seed % 2))
    om_h = np.sqrt(hover_speeds_squared(vd))
    ini = {"position": rng.uniform(-3, 3, 3).tolist(), "velocity": rng.normal(0, 1.0, 3).tolist(),
           "attitude": [float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.5, 0.5)),
                        float(rng.uniform(-np.pi, np.pi))],
           "angular_velocity": rng.normal(0, 0.3, 3).tolist()}
    inp = {"times": [0.0, 1.0, 2.0],
           "rotor_speeds": (om_h * (1 + rng.uniform(-0.004, 0.004, (3, om_h.size)))).tolist()}
    return {"vehicle": vd, "initial": ini, "input": inp}


def _run(case: dict, **sim):
    return quadsim.simulate(quadsim.load_scenario(dict(case, simulation=sim)))


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("integrator,dt", [("rk4", 1e-3), ("DOP853", 1e-2)])
def test_euler_and_quaternion_forms_agree(seed, integrator, dt):
    case = moderate_case(seed)
    sim = dict(duration=2.0, dt=dt, integrator=integrator, rtol=1e-12, atol=1e-12)
    if integrator == "rk4":
        sim.pop("rtol"), sim.pop("atol")
    rq = _run(case, attitude_model="quaternion", **sim)
    re = _run(case, attitude_model="euler", **sim)
    ref = simulate_scenario_dict(dict(case, simulation=sim), rq.t)
    # GIVEN a flight that stays away from the singularity (checked on the reference)
    assert np.abs(ref.euler[:, 1]).max() < MODERATE_PITCH
    assert np.abs(ref.euler[:, 1]).max() > np.radians(10.0)  # and is not trivially level
    # THEN both forms complete and coincide, and match the reference
    assert rq.status == quadsim.RunStatus.COMPLETED and re.status == quadsim.RunStatus.COMPLETED
    assert np.array_equal(rq.t, re.t)
    for res in (rq, re):
        assert np.abs(result_cols(res, ["x", "y", "z"]) - ref.p).max() < POS_TOL
        assert np.abs(result_R(res) - ref.R).max() < ATT_TOL
        assert np.abs(angle_diff(result_cols(res, ["roll", "pitch", "yaw"]), ref.euler)).max() < ATT_TOL
        assert np.abs(result_cols(res, ["u", "v", "w"]) - ref.v_B).max() < VEL_TOL
        assert np.abs(result_cols(res, ["p", "q", "r"]) - ref.w).max() < RATE_TOL
    # the Euler columns and the quaternion columns describe the same attitude in each run
    for res in (rq, re):
        R_e = np.array([euler_to_R(*row) for row in result_cols(res, ["roll", "pitch", "yaw"])])
        assert np.abs(R_e - result_R(res)).max() < ATT_TOL


# The flip ------------------------------------------------------------------------------------
def _pitch90_time(data: dict) -> float:
    """First time at which the reference's nose passes vertical (R31 reaches -1), pure pitch."""
    t = np.arange(0.0, 0.3, 1e-5)
    ref = simulate_scenario_dict(data, t)
    theta_unwrapped = np.arctan2(-ref.R[:, 2, 0], ref.R[:, 2, 2])  # continuous through 90 deg
    return float(t[np.argmax(theta_unwrapped > np.pi / 2)])


def _pure_flip_data() -> dict:
    """The flip with its speed table turned into a thrust table whose every row (hence every
    interpolated instant) has T2 = T4 = (T1 + T3) / 2: zero roll and yaw torque, p = r = 0
    exactly, so the nose passes exactly through theta = 90 deg (|cos theta| = 0)."""
    data = _flip_data()
    kF = 3.13e-5  # OS4 k_F, spec section 10
    T = kF * np.asarray(data["input"].pop("rotor_speeds")) ** 2
    T[:, 1] = T[:, 3] = 0.5 * (T[:, 0] + T[:, 2])
    data["input"]["rotor_thrusts"] = T.tolist()
    return data


def test_builtin_flip_is_a_near_pure_pitch_flip():
    data = _flip_data()
    ref = simulate_scenario_dict(data, np.arange(0.0, 1.5 + 1e-9, 5e-4))
    assert ref.R[:, 2, 2].min() < -0.99                       # upside down at some point
    assert np.abs(ref.w[:, [0, 2]]).max() < 1e-3              # p, r tiny: almost pure pitch
    assert np.abs(ref.w[:, 1]).max() > 10.0                   # q about 12.5 rad/s


def test_pure_flip_passes_exactly_through_90_deg():
    ref = simulate_scenario_dict(_pure_flip_data(), np.arange(0.0, 1.5 + 1e-9, 5e-4))
    assert np.abs(ref.w[:, [0, 2]]).max() < 1e-12             # p = r = 0: a rotation about y
    assert np.abs(ref.R[:, 1, :] - [0.0, 1.0, 0.0]).max() < 1e-12
    assert ref.R[:, 2, 2].min() < -0.99


def test_euler_form_reports_singular_on_the_flip_rk4():
    data = _flip_data()
    dt = data["simulation"]["dt"]
    res = quadsim.simulate(quadsim.load_scenario(
        "flip", overrides=['simulation.attitude_model="euler"', 'simulation.integrator="rk4"']))
    assert res.status == quadsim.RunStatus.SINGULAR
    # it stops at the last step before the nose passes vertical, not earlier
    t_star = _pitch90_time(data)
    assert t_star - dt <= res.t[-1] < t_star, (res.t[-1], t_star)
    assert np.abs(res["pitch"]).max() > np.radians(89.0)
    # and everything it did output is right
    ref = simulate_scenario_dict(data, res.t)
    assert np.abs(result_cols(res, ["x", "y", "z"]) - ref.p).max() < POS_TOL
    assert np.abs(result_R(res) - ref.R).max() < ATT_TOL
    assert np.all(np.isfinite(res.data))


@pytest.mark.parametrize("integrator", ["rk4", "euler", *ADAPTIVE])
def test_euler_form_reports_singular_on_exact_pitch_through_90(integrator):
    """Spec 2: the Euler integrator must refuse |cos theta| < 1e-6; here cos theta reaches 0."""
    data = _pure_flip_data()
    dt = data["simulation"]["dt"]
    data["simulation"] = dict(data["simulation"], attitude_model="euler", integrator=integrator)
    res = quadsim.simulate(quadsim.load_scenario(data))
    assert res.status == quadsim.RunStatus.SINGULAR, res.status
    t_star = _pitch90_time(data)
    # first-order "euler" integration lags the true pitch by O(dt): allow it one step more
    late = 2 * dt if integrator == "euler" else 0.0
    assert t_star - dt <= res.t[-1] < t_star + late, (res.t[-1], t_star)
    assert np.all(np.isfinite(res.data))
    # the quaternion form flies the same input to the end
    data["simulation"]["attitude_model"] = "quaternion"
    assert quadsim.simulate(quadsim.load_scenario(data)).status == quadsim.RunStatus.COMPLETED


@pytest.mark.parametrize("integrator", ADAPTIVE)
def test_euler_form_near_singular_flip_adaptive_is_right_or_refused(integrator):
    """The built-in flip misses vertical by ~0.04 deg (min |cos theta| ~ 7e-4 > 1e-6), so the
    Euler form may fly it with small adaptive steps; if it does, it must be right."""
    res = quadsim.simulate(quadsim.load_scenario(
        "flip", overrides=['simulation.attitude_model="euler"',
                           f'simulation.integrator="{integrator}"',
                           "simulation.rtol=1e-12", "simulation.atol=1e-12"]))
    assert res.status in (quadsim.RunStatus.COMPLETED, quadsim.RunStatus.SINGULAR)
    ref = simulate_scenario_dict(_flip_data(), res.t)
    assert np.abs(result_cols(res, ["x", "y", "z"]) - ref.p).max() < FLIP_DOP_TOL
    assert np.abs(result_R(res) - ref.R).max() < FLIP_DOP_TOL


def test_quaternion_form_flies_the_flip():
    res = quadsim.simulate(quadsim.load_scenario("flip"))   # quaternion form is the default
    assert res.status == quadsim.RunStatus.COMPLETED
    assert res.t[-1] == pytest.approx(1.5)
    R = result_R(res)
    assert R[:, 2, 2].min() < -0.99                         # upside down
    assert np.abs(res["pitch"]).max() > np.radians(89.5)   # the pitch column passes +-90 deg
    ref = simulate_scenario_dict(_flip_data(), res.t)
    assert np.abs(result_cols(res, ["x", "y", "z"]) - ref.p).max() < FLIP_RK4_POS_TOL
    assert np.abs(R - ref.R).max() < FLIP_RK4_POS_TOL


def test_quaternion_form_flip_tight_integrator_matches_reference():
    res = quadsim.simulate(quadsim.load_scenario(
        "flip", overrides=['simulation.integrator="DOP853"', "simulation.rtol=1e-12",
                           "simulation.atol=1e-12"]))
    assert res.status == quadsim.RunStatus.COMPLETED
    ref = simulate_scenario_dict(_flip_data(), res.t)
    assert np.abs(result_cols(res, ["x", "y", "z"]) - ref.p).max() < FLIP_DOP_TOL
    assert np.abs(result_R(res) - ref.R).max() < FLIP_DOP_TOL
    qn = np.linalg.norm(result_cols(res, ["qw", "qx", "qy", "qz"]), axis=1)
    assert np.abs(qn - 1).max() < 1e-9
