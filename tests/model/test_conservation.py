"""Physical invariants of quadsim's open-loop model (black-box, through the public API).

* Torque-free rotation (every rotor stopped: the rotors exist but produce neither force nor
  torque; gravity acts at the centre of mass and exerts no torque) conserves the rotational
  kinetic energy 0.5 w^T J w and the world angular momentum H_W = R J w, including for an
  asymmetric full inertia and for a tumble near the (unstable) intermediate axis.
* With the rotors stopped the centre of mass follows the free-fall parabola
  p(t) = p0 + v0 t + 0.5 g t^2 e3 (NED), whatever the body does.
* ``input.hover = true`` is an equilibrium (spec section 6): the state stays fixed to round-off.
* The attitude quaternion in the output has unit norm.

Reference formulas (R(q), the mixer) are restated here from model-spec sections 1.4 and 4.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadsim

G = 9.80665
EPS = np.finfo(float).eps

#: Relative drift of energy / |H_W| allowed for RK4 at dt = 1e-3 over 20 s: RK4 is not
#: symplectic; its drift is truncation error, ~(h w)^4 per unit of w T, i.e. ~1e-12 at w ~ 6 rad/s
#: (measured <= 6e-12), so 1e-10 keeps a 20x margin while a wrong gyroscopic sign or a J / J^-1
#: mix-up drifts by O(1) (see test_conservation_check_is_sharp).
RK4_INVARIANT_RTOL = 1e-10
#: Same for DOP853 at rtol 1e-12, atol 1e-14 (global error ~100 rtol over the run).
ADAPTIVE_INVARIANT_RTOL = 1e-9
#: Free fall without rotation: RK4 integrates a quadratic polynomial exactly, so only round-off
#: remains: ~1e4 steps x a few ulp of |p| <= 2e2 m -> ~1e-10 m.
FREEFALL_NOROT_TOL = 1e-9
#: Free fall while tumbling at 6 rad/s: quadsim integrates v_B in the rotating body frame, so the
#: parabola is reproduced only to RK4 truncation, ~|v| (h w)^4 w T^2 / 240: measured 1.1e-8 m at
#: dt = 1e-3 (|v| up to 50 m/s, T = 5 s), so the test uses dt = 5e-4 (16x less, ~7e-10 m).
FREEFALL_TUMBLE_TOL = 1e-8
FREEFALL_TUMBLE_DT = 5e-4
#: Hover: the allocation is exact to a few ulp, so the residual wrench is ~eps (m g) (l + kappa);
#: the attitude error then grows as a t^2/2 with a = residual torque / J_min, the position as g
#: times that integrated twice; the tolerances are 100 times these estimates (see _hover_tol;
#: measured deviations are ~1e-3 of the estimates, e.g. 6e-11 m over 10 s for the f450).
HOVER_SAFETY = 100.0
#: Unit quaternion norm after every step (the integrators renormalize): a few ulp.
QUAT_NORM_TOL = 1e-13


# ---------------------------------------------------------------------------------------------
# Helpers


def rot_from_quats(Q: np.ndarray) -> np.ndarray:
    """Spec 1.4 R(q) for rows of scalar-first quaternions, shape (n, 3, 3)."""
    q0, q1, q2, q3 = Q.T
    return np.stack([
        np.stack([q0**2 + q1**2 - q2**2 - q3**2, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)], -1),
        np.stack([2 * (q1 * q2 + q0 * q3), q0**2 - q1**2 + q2**2 - q3**2, 2 * (q2 * q3 - q0 * q1)], -1),
        np.stack([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0**2 - q1**2 - q2**2 + q3**2], -1),
    ], axis=1)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    Qm, Rm = np.linalg.qr(rng.normal(size=(3, 3)))
    Qm = Qm @ np.diag(np.sign(np.diag(Rm)))
    if np.linalg.det(Qm) < 0:
        Qm[:, 0] *= -1
    return Qm


def asymmetric_inertia(rng: np.random.Generator) -> np.ndarray:
    """Full, strongly asymmetric inertia (principal moments 1 : 2 : 2.6 times a scale)."""
    scale = rng.uniform(0.005, 0.02)
    d = scale * np.array([1.0, 2.0, 2.6]) * rng.uniform(0.97, 1.03, 3)
    R = random_rotation(rng)
    J = R @ np.diag(d) @ R.T
    return 0.5 * (J + J.T)


def columns(res) -> dict[str, np.ndarray]:
    return {
        "p": np.column_stack([res["x"], res["y"], res["z"]]),
        "v": np.column_stack([res["vx"], res["vy"], res["vz"]]),
        "q": np.column_stack([res["qw"], res["qx"], res["qy"], res["qz"]]),
        "w": np.column_stack([res["p"], res["q"], res["r"]]),
        "e": np.column_stack([res["roll"], res["pitch"], res["yaw"]]),
        "omega": np.column_stack([res[f"omega_{i + 1}"] for i in range(res.n_rotors)]),
    }


def run(data: dict, overrides: list[str] = ()):
    res = quadsim.simulate(quadsim.load_scenario(data, overrides=list(overrides)))
    assert res.status is quadsim.RunStatus.COMPLETED, res.reason
    return res


def torque_free(J: np.ndarray, w0, attitude, duration: float, dt: float = 1e-3,
                integrator: str = "rk4", attitude_model: str = "quaternion", **sim) -> dict:
    data = {
        "vehicle": {"mass": 1.2, "inertia": J.tolist(), "layout": "x", "arm_length": 0.2,
                    "thrust_coefficient": 1e-5, "torque_coefficient": 2e-7},
        "initial": {"position": [1.0, -2.0, -50.0], "velocity": [0.5, 0.2, -3.0],
                    "attitude": list(attitude), "angular_velocity": list(w0)},
        "input": {"rotor_speeds": [0.0, 0.0, 0.0, 0.0]},
        "simulation": {"duration": duration, "dt": dt, "integrator": integrator,
                       "attitude_model": attitude_model, **sim},
    }
    return data


def invariants(res, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(kinetic energy [J], world angular momentum H_W [kg m^2/s] rows) along the run."""
    c = columns(res)
    w = c["w"]
    E = 0.5 * np.einsum("ni,ij,nj->n", w, J, w)
    H = np.einsum("nij,jk,nk->ni", rot_from_quats(c["q"]), J, w)
    return E, H


def assert_invariants(res, J: np.ndarray, rtol: float) -> None:
    E, H = invariants(res, J)
    dE = np.abs(E - E[0]).max() / E[0]
    dH = np.linalg.norm(H - H[0], axis=1).max() / np.linalg.norm(H[0])
    assert dE < rtol, f"kinetic energy drift {dE:.3g} (relative)"
    assert dH < rtol, f"world angular momentum drift {dH:.3g} (relative)"


# ---------------------------------------------------------------------------------------------
# Torque-free rotation


@pytest.mark.parametrize("seed", range(3))
def test_torque_free_generic_tumble_conserves_energy_and_momentum(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    J = asymmetric_inertia(rng)
    w0 = rng.normal(size=3)
    w0 *= 5.0 / np.linalg.norm(w0)
    att = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)]
    res = run(torque_free(J, w0, att, duration=20.0))
    assert_invariants(res, J, RK4_INVARIANT_RTOL)
    # nontrivial: the body rates really change (an asymmetric body precesses and nutates)
    w = columns(res)["w"]
    assert np.ptp(w, axis=0).max() > 1.0


def test_torque_free_intermediate_axis_tumble() -> None:
    """Spin near the intermediate principal axis: the body flips over (Dzhanibekov effect)
    repeatedly, yet E and H_W stay constant."""
    rng = np.random.default_rng(7)
    J = asymmetric_inertia(rng)
    lam, V = np.linalg.eigh(J)  # ascending: V[:, 1] is the intermediate axis
    w0 = 6.0 * V[:, 1] + 0.02 * V[:, 0] + 0.02 * V[:, 2]
    res = run(torque_free(J, w0, [0.3, -0.4, 2.0], duration=20.0))
    assert_invariants(res, J, RK4_INVARIANT_RTOL)
    proj = columns(res)["w"] @ V[:, 1]
    flips = np.count_nonzero(np.diff(np.sign(proj)) != 0)
    assert flips >= 2, f"expected the intermediate-axis spin to flip, saw {flips} sign changes"


def test_torque_free_conservation_adaptive() -> None:
    rng = np.random.default_rng(11)
    J = asymmetric_inertia(rng)
    lam, V = np.linalg.eigh(J)
    w0 = 4.0 * V[:, 1] + 0.05 * V[:, 0] - 0.03 * V[:, 2]
    res = run(torque_free(J, w0, [0.1, 0.2, 0.3], duration=10.0, dt=0.01, integrator="DOP853",
                          rtol=1e-12, atol=1e-14))
    assert_invariants(res, J, ADAPTIVE_INVARIANT_RTOL)


def test_torque_free_conservation_euler_attitude_model() -> None:
    """The 12-state Euler form on a mild precession that stays far from pitch +-90 deg."""
    J = np.diag([0.010, 0.012, 0.020])
    res = run(torque_free(J, [0.3, -0.2, 4.0], [0.1, -0.1, 0.5], duration=10.0,
                          attitude_model="euler"))
    assert np.abs(res["pitch"]).max() < 1.0
    assert_invariants(res, J, RK4_INVARIANT_RTOL)


def test_conservation_check_is_sharp() -> None:
    """Negative control: H_W evaluated with a plausible wrong inertia (products of inertia
    J_xy, J_xz with flipped sign, the FRD/FLU mix-up of spec 1.6) is far from constant, so the
    invariant checks above are sensitive to the inertia the model actually uses."""
    rng = np.random.default_rng(100)
    J = asymmetric_inertia(rng)
    w0 = rng.normal(size=3)
    w0 *= 5.0 / np.linalg.norm(w0)
    res = run(torque_free(J, w0, [0.2, 0.1, 0.0], duration=5.0))
    J_wrong = np.diag([1.0, -1.0, -1.0]) @ J @ np.diag([1.0, -1.0, -1.0])
    E, H = invariants(res, J_wrong)
    dH = np.linalg.norm(H - H[0], axis=1).max() / np.linalg.norm(H[0])
    assert dH > 1e-2, dH  # vs <= RK4_INVARIANT_RTOL with the right J


# ---------------------------------------------------------------------------------------------
# Free fall (linear momentum changes only by m g t)


def _parabola(p0, v0, g_vec, t):
    t = t[:, None]
    return np.asarray(p0) + np.asarray(v0) * t + 0.5 * np.asarray(g_vec) * t**2, np.asarray(v0) + np.asarray(g_vec) * t


@pytest.mark.parametrize("integrator", ["rk4", "DOP853"])
def test_free_fall_without_rotation_is_exact(integrator: str) -> None:
    rng = np.random.default_rng(3)
    J = asymmetric_inertia(rng)
    p0, v0 = [3.0, -1.0, -100.0], [2.0, -4.0, -6.0]
    data = torque_free(J, [0.0, 0.0, 0.0], [0.4, -0.7, 2.5], duration=5.0, integrator=integrator,
                       rtol=1e-12, atol=1e-12)
    data["initial"].update(position=p0, velocity=v0)
    res = run(data)
    c = columns(res)
    p_ref, v_ref = _parabola(p0, v0, [0, 0, G], res.t)
    #: DOP853 at rtol 1e-12 on |p| ~ 1e2 m: global error <~ 1e-9 m, so 1e-8.
    tol = FREEFALL_NOROT_TOL if integrator == "rk4" else 1e-8
    assert np.abs(c["p"] - p_ref).max() < tol
    assert np.abs(c["v"] - v_ref).max() < tol
    assert np.abs(c["w"]).max() == 0.0  # no torque at all with the rotors stopped
    assert np.abs(c["q"] - c["q"][0]).max() < QUAT_NORM_TOL  # renormalization: a few ulp at most


@pytest.mark.parametrize("seed", range(2))
def test_free_fall_while_tumbling(seed: int) -> None:
    """The centre of mass ignores the tumble: parabola to RK4 truncation accuracy."""
    rng = np.random.default_rng(20 + seed)
    J = asymmetric_inertia(rng)
    w0 = rng.normal(size=3)
    w0 *= 6.0 / np.linalg.norm(w0)
    p0, v0 = rng.uniform(-5, 5, 3).tolist(), rng.uniform(-5, 5, 3).tolist()
    data = torque_free(J, w0, [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)], duration=5.0,
                       dt=FREEFALL_TUMBLE_DT)
    data["initial"].update(position=p0, velocity=v0)
    res = run(data)
    c = columns(res)
    p_ref, v_ref = _parabola(p0, v0, [0, 0, G], res.t)
    assert np.abs(c["p"] - p_ref).max() < FREEFALL_TUMBLE_TOL
    assert np.abs(c["v"] - v_ref).max() < FREEFALL_TUMBLE_TOL
    # body-axis velocity columns are the world velocity seen in the body: R^T v_W
    R = rot_from_quats(c["q"])
    v_B = np.column_stack([res["u"], res["v"], res["w"]])
    assert np.abs(np.einsum("nji,nj->ni", R, v_ref) - v_B).max() < FREEFALL_TUMBLE_TOL
    # linear momentum m v_W changes by exactly m g t
    m = data["vehicle"]["mass"]
    assert np.abs(m * (c["v"] - c["v"][0]) - m * G * res.t[:, None] * np.array([0, 0, 1])).max() < m * FREEFALL_TUMBLE_TOL


def test_free_fall_custom_gravity_and_enu_frame() -> None:
    """vehicle.gravity is used (here Mars, 3.721); in the ENU frame the parabola bends down -z."""
    J = np.diag([0.01, 0.012, 0.02])
    g = 3.721
    p0, v0 = [1.0, 2.0, 30.0], [1.0, -1.0, 4.0]
    data = torque_free(J, [0.0, 0.0, 0.0], [0.2, 0.3, -0.4], duration=4.0)
    data["vehicle"]["gravity"] = g
    data["simulation"]["frame"] = "ENU"
    data["initial"].update(position=p0, velocity=v0)
    res = run(data)
    c = columns(res)
    p_ref, v_ref = _parabola(p0, v0, [0, 0, -g], res.t)
    assert np.abs(c["p"] - p_ref).max() < FREEFALL_NOROT_TOL
    assert np.abs(c["v"] - v_ref).max() < FREEFALL_NOROT_TOL


# ---------------------------------------------------------------------------------------------
# Hover equilibrium


def _hover_tol(mass: float, g: float, lever: float, J_min: float, T: float) -> dict[str, float]:
    """Round-off bounds for a hover of duration T (see HOVER_SAFETY)."""
    a_rot = EPS * mass * g * lever / J_min  # residual angular acceleration [rad/s^2]
    ang = 0.5 * a_rot * T**2
    rate = a_rot * T
    vel = EPS * g * T + g * a_rot * T**3 / 6  # thrust residual + tilt-induced drift
    pos = 0.5 * EPS * g * T**2 + g * a_rot * T**4 / 24
    return {k: HOVER_SAFETY * v + 1e-15 for k, v in
            {"ang": ang, "rate": rate, "vel": vel, "pos": pos}.items()}


def _assert_hover(res, mass: float, g: float, lever: float, J_min: float, p0, yaw0: float) -> None:
    c = columns(res)
    tol = _hover_tol(mass, g, lever, J_min, float(res.t[-1]))
    assert np.abs(c["p"] - np.asarray(p0)).max() < tol["pos"], np.abs(c["p"] - np.asarray(p0)).max()
    assert np.abs(c["v"]).max() < tol["vel"]
    assert np.abs(c["w"]).max() < tol["rate"]
    assert np.abs(c["e"][:, :2]).max() < tol["ang"]
    assert np.abs(c["e"][:, 2] - yaw0).max() < tol["ang"]
    assert np.abs(c["q"] - c["q"][0]).max() < tol["ang"]
    assert np.abs(c["omega"] - c["omega"][0]).max() == 0.0  # constant command


PRESET_PARAMS = {  # for the tolerance estimate and the trim check (values from the preset files)
    "os4": {"layout": "+"},
    "f450": {"layout": "x"},
    "crazyflie2": {"layout": "x"},
}


@pytest.mark.parametrize("attitude_model", ["quaternion", "euler"])
@pytest.mark.parametrize("preset", sorted(PRESET_PARAMS))
def test_hover_is_equilibrium_for_presets(preset: str, attitude_model: str) -> None:
    p0, yaw0 = [4.0, -3.0, -10.0], 0.7
    data = {"vehicle": {"preset": preset},
            "initial": {"position": p0, "attitude": [0.0, 0.0, yaw0]},
            "input": {"hover": True},
            "simulation": {"duration": 10.0, "dt": 1e-3, "attitude_model": attitude_model}}
    res = run(data)
    veh = res.scenario["vehicle"]
    m, g, kF = veh["mass"], veh.get("gravity", G), veh["thrust_coefficient"]
    J = np.diag(veh["inertia"]) if not isinstance(veh["inertia"][0], list) else np.array(veh["inertia"])
    lever = veh["arm_length"] + veh["torque_coefficient"] / kF
    # spec section 6: every rotor at sqrt(m g / (4 k_F)) for both layouts
    w_h = math.sqrt(m * g / (4 * kF))
    assert np.allclose(columns(res)["omega"], w_h, rtol=1e-14, atol=0)
    _assert_hover(res, m, g, lever, np.linalg.eigvalsh(J)[0], p0, yaw0)


@pytest.mark.parametrize("integrator", ["euler", "RK45", "DOP853", "LSODA"])
def test_hover_is_equilibrium_for_every_integrator(integrator: str) -> None:
    p0, yaw0 = [0.0, 0.0, -1.0], -2.0
    data = {"vehicle": {"preset": "f450"}, "initial": {"position": p0, "attitude": [0.0, 0.0, yaw0]},
            "input": {"hover": True},
            "simulation": {"duration": 5.0, "dt": 1e-2 if integrator != "euler" else 1e-3,
                           "integrator": integrator}}
    res = run(data)
    veh = res.scenario["vehicle"]
    _assert_hover(res, veh["mass"], G, veh["arm_length"] + veh["torque_coefficient"] / veh["thrust_coefficient"],
                  min(veh["inertia"]), p0, yaw0)


def _random_rotor_set(rng: np.random.Generator, n: int):
    """Jittered rotors with per-rotor coefficients whose hover allocation is feasible."""
    while True:
        ang = np.arange(n) * 2 * math.pi / n + math.pi / n + rng.uniform(-0.25, 0.25, n)
        rad = rng.uniform(0.12, 0.3, n)
        pos = np.column_stack([rad * np.cos(ang), rad * np.sin(ang), rng.uniform(-0.04, 0.04, n)])
        spin = np.array([1, -1] * (n // 2), dtype=float)
        k_F = 1e-5 * rng.uniform(0.7, 1.3, n)
        k_M = k_F * rng.uniform(0.01, 0.03, n)
        M = np.vstack([k_F, -k_F * pos[:, 1], k_F * pos[:, 0], spin * k_M])  # spec section 4
        mass = rng.uniform(0.5, 2.0)
        w_sq = np.linalg.lstsq(M, [mass * G, 0, 0, 0], rcond=None)[0]
        if np.all(w_sq > 0):
            return mass, pos, spin, k_F, k_M, M


@pytest.mark.parametrize("n_rotors", [4, 6])
def test_hover_is_equilibrium_for_random_rotor_set(n_rotors: int) -> None:
    rng = np.random.default_rng(40 + n_rotors)
    mass, pos, spin, k_F, k_M, M = _random_rotor_set(rng, n_rotors)
    J = asymmetric_inertia(rng)
    p0, yaw0 = [1.0, 2.0, -3.0], 1.234
    data = {"vehicle": {"mass": mass, "inertia": J.tolist(), "rotors": [
                {"position": pos[i].tolist(), "spin": int(spin[i]), "thrust_coefficient": float(k_F[i]),
                 "torque_coefficient": float(k_M[i])} for i in range(n_rotors)]},
            "initial": {"position": p0, "attitude": [0.0, 0.0, yaw0]},
            "input": {"hover": True},
            "simulation": {"duration": 10.0, "dt": 1e-3}}
    res = run(data)
    w = columns(res)["omega"][0]
    wrench = M @ w**2
    assert abs(wrench[0] - mass * G) < 1e-12 * mass * G  # T = m g
    assert np.abs(wrench[1:]).max() < 1e-12 * mass * G * 0.3  # tau = 0
    lever = n_rotors * (np.abs(pos[:, :2]).max() + (k_M / k_F).max())  # sum of per-rotor levers
    _assert_hover(res, mass, G, lever, np.linalg.eigvalsh(J)[0], p0, yaw0)


def test_hover_check_is_sharp() -> None:
    """Negative control: 1e-9 relative extra speed on one rotor breaks the equilibrium visibly."""
    base = run({"vehicle": {"preset": "os4"}, "input": {"hover": True},
                "simulation": {"duration": 0.01, "dt": 1e-3}})
    w = columns(base)["omega"][0] * np.array([1 + 1e-9, 1, 1, 1])
    res = run({"vehicle": {"preset": "os4"}, "input": {"rotor_speeds": w.tolist()},
               "simulation": {"duration": 10.0, "dt": 1e-3}})
    veh = res.scenario["vehicle"]
    with pytest.raises(AssertionError):
        _assert_hover(res, veh["mass"], G, veh["arm_length"] + veh["torque_coefficient"] / veh["thrust_coefficient"],
                      min(veh["inertia"]), [0, 0, 0], 0.0)


# ---------------------------------------------------------------------------------------------
# Quaternion norm


@pytest.mark.parametrize("integrator, attitude_model", [
    ("rk4", "quaternion"), ("euler", "quaternion"), ("DOP853", "quaternion"), ("LSODA", "quaternion"),
    ("rk4", "euler")])
def test_quaternion_norm_stays_one(integrator: str, attitude_model: str) -> None:
    rng = np.random.default_rng(5)
    J = asymmetric_inertia(rng)
    data = torque_free(J, [2.0, -3.0, 1.0] if attitude_model == "quaternion" else [0.2, -0.2, 3.0],
                       [0.3, 0.2, 0.1], duration=5.0, dt=1e-3 if integrator != "DOP853" else 1e-2,
                       integrator=integrator, attitude_model=attitude_model)
    # thrusting, with some torque, so every term of the model is active
    data["input"] = {"times": [0.0, 2.0, 5.0], "rotor_speeds": [[500, 520, 480, 510], [450, 400, 470, 430],
                                                                [520, 500, 510, 490]]}
    res = run(data)
    n = np.linalg.norm(columns(res)["q"], axis=1)
    assert np.abs(n - 1).max() < QUAT_NORM_TOL
