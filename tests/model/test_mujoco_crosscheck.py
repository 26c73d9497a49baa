"""Cross-check of quadsim's rigid-body + rotor model against MuJoCo (an independent simulator).

MuJoCo builds the same vehicle as one free rigid body: the same mass and inertia (diagonal, or a
full rotated tensor through ``fullinertia``), one site per rotor at the rotor position and one
``motor`` actuator per site whose gear is the body-fixed wrench of a unit thrust:
force ``-e3`` (FRD thrust along -z_B) and torque ``s_i kappa_i e3`` (reaction torque
s_i k_M w^2 = s_i (k_M/k_F) T_i about z_B, model-spec section 4). ``ctrl`` is the rotor thrust
T_i = k_F w_i^2. Gravity is ``(0, 0, +g)`` so MuJoCo's world frame *is* NED; contacts are off.

MuJoCo's free joint stores ``qpos = (p_W, q_WB)`` with q scalar-first Hamilton body-to-world,
``qvel = (v_W, w_B)``: linear velocity in world axes, angular velocity in body axes; so every
quadsim column has a direct MuJoCo counterpart. Both sides step RK4 at the same dt; for a
time-varying command MuJoCo's control callback (``mjcb_control``), which MuJoCo calls at each
RK4 stage with ``d.time`` set to the stage time, evaluates the same piecewise-linear table, so
both sample the input at the same stage times.

The two RK4s integrate different coordinates (quadsim: v_B and a normalized linear quaternion
update; MuJoCo: v_W and an exponential-map quaternion update), so they do not agree to round-off
but to the RK4 truncation error, which at dt = 5e-4 on these 1.5 s flights is <= ~1e-10
(each side was also compared with a DOP853 rtol=1e-13 reference while writing this file).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadsim

mujoco = pytest.importorskip("mujoco")

G = 9.80665
DT = 5e-4  # s, step of both RK4 integrators
DURATION = 1.5  # s, long enough for the tumbling vehicles to turn through > 1 rad

# Measured over 200 random cases while writing this file (rates up to ~8 rad/s, speeds ~10 m/s):
# max |dp| 5e-11 m, |dv_W| 1.2e-10 m/s, |dq| 5e-13, |dw| 6e-13 rad/s, |d euler| 2e-12 rad.
# The position/velocity difference is quadsim's RK4 truncation error in the rotating v_B
# coordinates (MuJoCo integrates v_W, which is smoother); it scales as dt^4.

#: Position agreement [m]: 200x the worst measured RK4-truncation difference; any modelling
#: difference (a sign, a lever arm, an inertia term, a frame) shows at >= 1e-5 m (negative controls).
POS_TOL = 1e-8
#: World-velocity agreement [m/s]: ~100x the worst measured difference.
VEL_TOL = 1e-8
#: Quaternion agreement (componentwise, up to the sign q ~ -q): ~200x the worst measured.
QUAT_TOL = 1e-10
#: Body-rate agreement [rad/s]: the rate equations do not involve v or q, so both RK4s almost
#: coincide (6e-13 measured); 1e-10 is ~200x that.
RATE_TOL = 1e-10
#: Euler-angle columns vs the spec 1.4 formula applied to MuJoCo's quaternion [rad], evaluated
#: only where |cos(pitch)| > 0.1 (conversion condition number <= 10): 10x QUAT_TOL.
EULER_TOL = 1e-9
#: A deliberately wrong model must miss by at least this much [m] for the check to be meaningful.
DETECT_MIN = 1e-5


# ---------------------------------------------------------------------------------------------
# Independent helpers (spec sections 1.3, 1.4), written here, not taken from quadsim


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Spec 1.4 ZYX Euler -> Hamilton scalar-first quaternion."""
    cf, sf = math.cos(roll / 2), math.sin(roll / 2)
    ct, st = math.cos(pitch / 2), math.sin(pitch / 2)
    cp, sp = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    ])


def euler_from_quats(Q: np.ndarray) -> np.ndarray:
    """Spec 1.4 quaternion -> (roll, pitch, yaw), rows."""
    q0, q1, q2, q3 = Q.T
    roll = np.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 ** 2 + q2 ** 2))
    pitch = np.arcsin(np.clip(2 * (q0 * q2 - q1 * q3), -1, 1))
    yaw = np.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2))
    return np.column_stack([roll, pitch, yaw])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A random proper rotation matrix (QR of a Gaussian matrix)."""
    Qm, Rm = np.linalg.qr(rng.normal(size=(3, 3)))
    Qm = Qm @ np.diag(np.sign(np.diag(Rm)))
    if np.linalg.det(Qm) < 0:
        Qm[:, 0] *= -1
    return Qm


def random_inertia(rng: np.random.Generator, full: bool) -> np.ndarray:
    """A physical inertia tensor [kg m^2] (strict triangle inequality), diagonal or rotated."""
    while True:
        d = rng.uniform(0.005, 0.03, size=3)
        s = np.sort(d)
        if s[2] < 0.95 * (s[0] + s[1]):
            break
    if not full:
        return np.diag(d)
    R = random_rotation(rng)
    J = R @ np.diag(d) @ R.T
    return 0.5 * (J + J.T)


# ---------------------------------------------------------------------------------------------
# Vehicle description shared by both simulators (all in the model's body axes)


def layout_rotors(layout: str, l: float) -> tuple[np.ndarray, np.ndarray]:
    """Spec 1.5 rotor positions (FRD) and spins, written out independently."""
    if layout == "+":
        pos = [(l, 0, 0), (0, l, 0), (-l, 0, 0), (0, -l, 0)]
        spin = [-1, 1, -1, 1]
    else:
        a = l / math.sqrt(2)
        pos = [(a, a, 0), (-a, a, 0), (-a, -a, 0), (a, -a, 0)]
        spin = [1, -1, 1, -1]
    return np.array(pos, dtype=float), np.array(spin, dtype=float)


def random_case(rng: np.random.Generator, kind: str, full_inertia: bool, table: bool = False):
    """A random vehicle, initial state and input; returns (scenario data, description dict)."""
    mass = rng.uniform(0.3, 2.0)
    J = random_inertia(rng, full_inertia)
    k_F_base = rng.uniform(5e-6, 4e-5)
    kappa_base = rng.uniform(0.005, 0.03)
    vehicle: dict = {"mass": mass, "inertia": J.tolist() if full_inertia else np.diag(J).tolist()}
    if kind in ("+", "x"):
        l = rng.uniform(0.1, 0.3)
        pos, spin = layout_rotors(kind, l)
        k_F = np.full(4, k_F_base)
        k_M = k_F * kappa_base
        vehicle.update(layout=kind, arm_length=l, thrust_coefficient=k_F_base,
                       torque_coefficient=k_F_base * kappa_base)
    else:  # explicit rotors: 6 at jittered positions, per-rotor coefficients, off-plane heights
        n = 6
        ang = np.arange(n) * 2 * math.pi / n + rng.uniform(-0.2, 0.2, n)
        rad = rng.uniform(0.15, 0.3, n)
        pos = np.column_stack([rad * np.cos(ang), rad * np.sin(ang), rng.uniform(-0.05, 0.05, n)])
        spin = np.array([1, -1] * (n // 2), dtype=float)
        k_F = k_F_base * rng.uniform(0.8, 1.2, n)
        k_M = k_F * kappa_base * rng.uniform(0.8, 1.2, n)
        vehicle["rotors"] = [
            {"position": pos[i].tolist(), "spin": int(spin[i]), "thrust_coefficient": float(k_F[i]),
             "torque_coefficient": float(k_M[i])} for i in range(n)]
    initial = {
        "position": rng.uniform(-2, 2, 3).tolist(),
        "velocity": rng.uniform(-2, 2, 3).tolist(),
        "attitude": [rng.uniform(-1, 1), rng.uniform(-0.8, 0.8), rng.uniform(-math.pi, math.pi)],
        "angular_velocity": rng.uniform(-3, 3, 3).tolist(),
    }
    mixer = np.vstack([k_F, -k_F * pos[:, 1], k_F * pos[:, 0], spin * k_M])  # spec section 4

    def speeds() -> list[float]:
        """Rotor speeds for a random wrench: thrust 0.8-1.2 m g, angular acceleration <= 3 rad/s^2."""
        while True:
            wrench = np.concatenate([[mass * G * rng.uniform(0.8, 1.2)], J @ rng.uniform(-3, 3, 3)])
            w_sq = np.linalg.lstsq(mixer, wrench, rcond=None)[0]
            if np.all(w_sq > 0):
                return np.sqrt(w_sq).tolist()

    if table:
        times = [0.0, 0.3, 0.5537, 1.0, 1.2]  # 0.5537 s lies strictly inside an RK4 step
        inp = {"times": times, "rotor_speeds": [speeds() for _ in times]}
    else:
        inp = {"rotor_speeds": speeds()}
    data = {"vehicle": vehicle, "initial": initial, "input": inp,
            "simulation": {"duration": DURATION, "dt": DT, "integrator": "rk4"}}
    desc = {"mass": mass, "J": J, "pos": pos, "spin": spin, "k_F": k_F, "k_M": k_M}
    return data, desc


def _f(x) -> str:
    """Shortest round-trip decimal of a float (exact in MJCF)."""
    return repr(float(x))


def mjcf(desc: dict, gravity_z: float, thrust_dir: float = -1.0, torque_sign: float = 1.0) -> str:
    """MJCF of one free body with one thrust actuator per rotor.

    ``thrust_dir`` is the z component of the body-axis thrust direction (-1 in FRD, +1 in FLU);
    ``torque_sign`` multiplies the reaction torque about the body z axis (+1 FRD, -1 FLU).
    """
    J = desc["J"]
    inertial = (f'fullinertia="{_f(J[0, 0])} {_f(J[1, 1])} {_f(J[2, 2])} {_f(J[0, 1])} {_f(J[0, 2])} {_f(J[1, 2])}"')
    sites, acts = [], []
    for i, (p, s, kf, km) in enumerate(zip(desc["pos"], desc["spin"], desc["k_F"], desc["k_M"])):
        sites.append(f'<site name="rotor{i}" pos="{_f(p[0])} {_f(p[1])} {_f(p[2])}"/>')
        tz = torque_sign * s * km / kf
        acts.append(f'<motor name="m{i}" site="rotor{i}" ctrllimited="false" '
                    f'gear="0 0 {_f(thrust_dir)} 0 0 {_f(tz)}"/>')
    return f"""
<mujoco model="quadsim-crosscheck">
  <option timestep="{_f(DT)}" integrator="RK4" gravity="0 0 {_f(gravity_z)}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="vehicle">
      <freejoint/>
      <inertial pos="0 0 0" mass="{_f(desc['mass'])}" {inertial}/>
      {''.join(sites)}
    </body>
  </worldbody>
  <actuator>{''.join(acts)}</actuator>
</mujoco>"""


def run_mujoco(xml: str, data: dict, k_F: np.ndarray, n_steps: int) -> dict:
    """Step the MJCF model with RK4 from the scenario's initial state; rows at every step."""
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(model)
    ini = data["initial"]
    d.qpos[0:3] = ini["position"]
    d.qpos[3:7] = quat_from_euler(*ini["attitude"])
    d.qvel[0:3] = ini["velocity"]  # free joint: linear velocity in world axes
    d.qvel[3:6] = ini["angular_velocity"]  # free joint: angular velocity in body axes
    inp = data["input"]
    if "times" in inp:
        times = np.array(inp["times"])
        rows = np.array(inp["rotor_speeds"])

        def thrust(t: float) -> np.ndarray:
            w = np.array([np.interp(t, times, rows[:, i]) for i in range(rows.shape[1])])
            return k_F * w ** 2

        def control(m, dd) -> None:  # called at every RK4 stage, dd.time = stage time
            dd.ctrl[:] = thrust(dd.time)

        mujoco.set_mjcb_control(control)
    else:
        d.ctrl[:] = k_F * np.array(inp["rotor_speeds"]) ** 2
    try:
        out = {"p": [d.qpos[0:3].copy()], "q": [d.qpos[3:7].copy()],
               "v": [d.qvel[0:3].copy()], "w": [d.qvel[3:6].copy()]}
        for _ in range(n_steps):
            mujoco.mj_step(model, d)
            out["p"].append(d.qpos[0:3].copy())
            out["q"].append(d.qpos[3:7].copy())
            out["v"].append(d.qvel[0:3].copy())
            out["w"].append(d.qvel[3:6].copy())
    finally:
        mujoco.set_mjcb_control(None)
    return {k: np.array(v) for k, v in out.items()}


def quadsim_arrays(res) -> dict:
    return {
        "p": np.column_stack([res["x"], res["y"], res["z"]]),
        "q": np.column_stack([res["qw"], res["qx"], res["qy"], res["qz"]]),
        "v": np.column_stack([res["vx"], res["vy"], res["vz"]]),
        "w": np.column_stack([res["p"], res["q"], res["r"]]),
        "e": np.column_stack([res["roll"], res["pitch"], res["yaw"]]),
    }


def quat_distance(Qa: np.ndarray, Qb: np.ndarray) -> np.ndarray:
    """Componentwise max distance between attitude quaternions, up to the sign q ~ -q."""
    return np.minimum(np.abs(Qa - Qb).max(axis=1), np.abs(Qa + Qb).max(axis=1))


def wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def errors(qs: dict, mj: dict) -> dict:
    err = {
        "p": np.abs(qs["p"] - mj["p"]).max(),
        "v": np.abs(qs["v"] - mj["v"]).max(),
        "q": quat_distance(qs["q"], mj["q"]).max(),
        "w": np.abs(qs["w"] - mj["w"]).max(),
    }
    if "e" in qs:
        e_mj = euler_from_quats(mj["q"])
        ok = np.abs(np.cos(e_mj[:, 1])) > 0.1
        err["e"] = np.abs(wrap(qs["e"][ok] - e_mj[ok])).max() if ok.any() else 0.0
    return err


def assert_agree(err: dict) -> None:
    assert err["p"] < POS_TOL, err
    assert err["v"] < VEL_TOL, err
    assert err["q"] < QUAT_TOL, err
    assert err["w"] < RATE_TOL, err
    if "e" in err:
        assert err["e"] < EULER_TOL, err


def simulate(data: dict):
    res = quadsim.simulate(quadsim.load_scenario(data))
    assert res.status is quadsim.RunStatus.COMPLETED, res.reason
    assert len(res.t) == int(round(DURATION / DT)) + 1
    return res


def n_steps() -> int:
    return int(round(DURATION / DT))


def assert_moves(mj: dict) -> None:
    """The flight must be nontrivial: the body turns through a large angle."""
    turned = quat_distance(mj["q"][[0]].repeat(len(mj["q"]), 0), mj["q"]).max()
    assert turned > 0.3, "degenerate flight: the vehicle barely rotated"


# ---------------------------------------------------------------------------------------------
# Tests


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("layout", ["+", "x"])
def test_layout_diagonal_inertia_constant_input(layout: str, seed: int) -> None:
    rng = np.random.default_rng(1000 + seed + (0 if layout == "+" else 100))
    data, desc = random_case(rng, layout, full_inertia=False)
    mj = run_mujoco(mjcf(desc, +G), data, desc["k_F"], n_steps())
    assert_moves(mj)
    assert_agree(errors(quadsim_arrays(simulate(data)), mj))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("layout", ["+", "x"])
def test_layout_full_rotated_inertia(layout: str, seed: int) -> None:
    rng = np.random.default_rng(2000 + seed + (0 if layout == "+" else 100))
    data, desc = random_case(rng, layout, full_inertia=True)
    assert abs(desc["J"][0, 1]) > 1e-4 or abs(desc["J"][0, 2]) > 1e-4  # really non-diagonal
    mj = run_mujoco(mjcf(desc, +G), data, desc["k_F"], n_steps())
    assert_moves(mj)
    assert_agree(errors(quadsim_arrays(simulate(data)), mj))


@pytest.mark.parametrize("seed", range(3))
def test_explicit_rotor_set_full_inertia(seed: int) -> None:
    """Six jittered rotors, per-rotor k_F and k_M, rotors above/below the CoM plane."""
    rng = np.random.default_rng(3000 + seed)
    data, desc = random_case(rng, "explicit", full_inertia=True)
    mj = run_mujoco(mjcf(desc, +G), data, desc["k_F"], n_steps())
    assert_moves(mj)
    assert_agree(errors(quadsim_arrays(simulate(data)), mj))


@pytest.mark.parametrize("seed", range(2))
@pytest.mark.parametrize("kind", ["x", "explicit"])
def test_time_varying_rotor_speed_table(kind: str, seed: int) -> None:
    """Piecewise-linear rotor-speed table, sampled at every RK4 stage on both sides."""
    rng = np.random.default_rng(4000 + seed + (0 if kind == "x" else 100))
    data, desc = random_case(rng, kind, full_inertia=True, table=True)
    mj = run_mujoco(mjcf(desc, +G), data, desc["k_F"], n_steps())
    assert_moves(mj)
    assert_agree(errors(quadsim_arrays(simulate(data)), mj))


def test_rotor_thrust_input_matches() -> None:
    """``input.rotor_thrusts`` (N) drives the same flight as the equivalent rotor speeds."""
    rng = np.random.default_rng(5000)
    data, desc = random_case(rng, "x", full_inertia=True)
    thrusts = (desc["k_F"] * np.array(data["input"]["rotor_speeds"]) ** 2).tolist()
    mj = run_mujoco(mjcf(desc, +G), data, desc["k_F"], n_steps())
    data["input"] = {"rotor_thrusts": thrusts}
    assert_agree(errors(quadsim_arrays(simulate(data)), mj))


def flu_case(rng: np.random.Generator):
    """The same physical vehicle written in ENU world / FLU body axes (spec 1.6)."""
    data, desc = random_case(rng, "explicit", full_inertia=True)
    T_B = np.diag([1.0, -1.0, -1.0])
    J_flu = T_B @ desc["J"] @ T_B
    pos_flu = desc["pos"] @ T_B
    data["vehicle"]["inertia"] = J_flu.tolist()
    for rotor, p in zip(data["vehicle"]["rotors"], pos_flu):
        rotor["position"] = p.tolist()  # spin stays: it is physical (seen from above)
    data["simulation"]["frame"] = "ENU"
    # initial state is now read as ENU position/velocity, ZYX Euler of R_ENU<-FLU, FLU rates
    desc_flu = {**desc, "J": J_flu, "pos": pos_flu}
    return data, desc_flu


def test_enu_frame_against_z_up_mujoco() -> None:
    """quadsim in frame="ENU" vs a MuJoCo model built natively z-up (gravity -g, thrust +z_FLU).

    The reaction torque about z_FLU is -s_i kappa T_i (a CCW rotor pushes the body clockwise
    seen from above). This checks the z-up adapter of spec 1.6 end to end.
    """
    rng = np.random.default_rng(6000)
    data, desc = flu_case(rng)
    mj = run_mujoco(mjcf(desc, -G, thrust_dir=+1.0, torque_sign=-1.0), data, desc["k_F"], n_steps())
    assert_moves(mj)
    assert_agree(errors(quadsim_arrays(simulate(data)), mj))


# ---------------------------------------------------------------------------------------------
# Negative controls: the comparison is sharp enough to see modelling errors


WRONG_MODELS = {
    "one spin flipped": lambda d: {**d, "spin": d["spin"] * np.array([-1, 1, 1, 1])},
    "reaction torques reversed": lambda d: {**d, "spin": -d["spin"]},
    "rotor positions mirrored left-right": lambda d: {**d, "pos": d["pos"] * np.array([1, -1, 1])},
    "rotors 5% further out": lambda d: {**d, "pos": d["pos"] * 1.05},
}


@pytest.mark.parametrize("wrong", sorted(WRONG_MODELS))
def test_crosscheck_detects_a_wrong_rotor_model(wrong: str) -> None:
    rng = np.random.default_rng(7000)
    data, desc = random_case(rng, "x", full_inertia=False)
    mj = run_mujoco(mjcf(WRONG_MODELS[wrong](desc), +G), data, desc["k_F"], n_steps())
    err = errors(quadsim_arrays(simulate(data)), mj)
    assert err["p"] > DETECT_MIN and err["q"] > DETECT_MIN, err


def test_crosscheck_detects_a_small_inertia_change() -> None:
    """A MuJoCo body whose J_xy differs by 1e-4 trace(J) (still physical) is seen at once."""
    rng = np.random.default_rng(7001)
    data, desc = random_case(rng, "+", full_inertia=True)
    J = desc["J"].copy()
    J[0, 1] = J[1, 0] = J[0, 1] + 1e-4 * np.trace(J)
    mj = run_mujoco(mjcf({**desc, "J": J}, +G), data, desc["k_F"], n_steps())
    err = errors(quadsim_arrays(simulate(data)), mj)
    assert err["q"] > DETECT_MIN, err


def test_crosscheck_detects_input_sampled_once_per_step() -> None:
    """Holding ctrl over a step (instead of per stage) is an O(dt) error that the test sees."""
    rng = np.random.default_rng(7002)
    data, desc = random_case(rng, "x", full_inertia=True, table=True)
    model = mujoco.MjModel.from_xml_string(mjcf(desc, +G))
    d = mujoco.MjData(model)
    ini = data["initial"]
    d.qpos[0:3], d.qpos[3:7] = ini["position"], quat_from_euler(*ini["attitude"])
    d.qvel[0:3], d.qvel[3:6] = ini["velocity"], ini["angular_velocity"]
    times, rows = np.array(data["input"]["times"]), np.array(data["input"]["rotor_speeds"])
    P = [d.qpos[0:3].copy()]
    for _ in range(n_steps()):
        w = np.array([np.interp(d.time, times, rows[:, i]) for i in range(rows.shape[1])])
        d.ctrl[:] = desc["k_F"] * w ** 2
        mujoco.mj_step(model, d)
        P.append(d.qpos[0:3].copy())
    qs = quadsim_arrays(simulate(data))
    assert np.abs(qs["p"] - np.array(P)).max() > 1e3 * POS_TOL
