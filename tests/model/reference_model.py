"""Independent NumPy/SciPy reference for the rigid-body model of model-spec sections 1-4.

Written from /work/shared/docs/model-spec.md only, without reading quadsim's model code, and in a
deliberately different formulation from the library's body-velocity / quaternion form:

* state ``y = (p_W, v_W, R, w_B)``: 18 numbers, world-frame velocity (spec section 2, "world-velocity
  variant") and the rotation matrix itself (row-major 9 entries) with ``Rdot = R [w]x`` (spec 3);
* the body wrench is summed rotor by rotor as ``sum r_i x F_i`` plus the reaction torques
  ``s_i Q_i e3`` (spec 4), never through a mixer matrix;
* piecewise-linear input tables are integrated segment by segment, restarting at every table
  breakpoint, so the kinks cost no accuracy.

Everything here is NED world / FRD body (spec 1.2); the z-up adapter of spec 1.6 is provided as
plain functions for the tests to convert scenarios and outputs themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

G_DEFAULT = 9.80665  # m/s^2, spec 1.1
E3 = np.array([0.0, 0.0, 1.0])

# z-up adapter, spec 1.6
T_W = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
T_B = np.diag([1.0, -1.0, -1.0])

# Presets used by the built-in scenarios, numbers typed from model-spec section 10.
PRESETS = {
    "os4": dict(mass=0.65, inertia=[7.5e-3, 7.5e-3, 1.3e-2], layout="+", arm_length=0.23,
                thrust_coefficient=3.13e-5, torque_coefficient=7.5e-7),
}


# --------------------------------------------------------------------------------------------
# Rotations (spec 1.3, 1.4)
# --------------------------------------------------------------------------------------------
def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_to_R(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body-to-world R = Rz(psi) Ry(theta) Rx(phi), as a product of active elementary rotations."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def R_to_euler(R: np.ndarray) -> np.ndarray:
    """ZYX angles (..., 3) from R (..., 3, 3): phi = atan2(R32, R33), theta = -asin R31, psi = atan2(R21, R11)."""
    R = np.asarray(R)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_R(q: np.ndarray) -> np.ndarray:
    """R (..., 3, 3) of Hamilton scalar-first quaternions (..., 4); normalizes first.

    Built from the rotation of the basis vectors v -> q v q*, not from the closed-form table, so
    it is a second derivation of spec 1.4's matrix.
    """
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w = q[..., 0:1]
    vec = q[..., 1:4]
    out = np.empty(q.shape[:-1] + (3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1.0
        e = np.broadcast_to(e, vec.shape)
        # Rodrigues form of q e q*: e + 2 w (vec x e) + 2 vec x (vec x e)
        t = np.cross(vec, e)
        out[..., :, j] = e + 2.0 * w * t + 2.0 * np.cross(vec, t)
    return out


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def wrap_angle(a):
    """Wrap to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def angle_diff(a, b):
    """Smallest signed difference a - b of angles."""
    return wrap_angle(np.asarray(a) - np.asarray(b))


# --------------------------------------------------------------------------------------------
# Vehicle and rotor geometry (spec 1.5, 4)
# --------------------------------------------------------------------------------------------
@dataclass
class Vehicle:
    mass: float
    J: np.ndarray           # (3, 3) body FRD inertia
    gravity: float
    positions: np.ndarray   # (N, 3) rotor positions, body FRD
    spins: np.ndarray       # (N,) +1 CCW seen from above, -1 CW
    kF: np.ndarray          # (N,) N/(rad/s)^2
    kM: np.ndarray          # (N,) N m/(rad/s)^2

    @property
    def n_rotors(self) -> int:
        return len(self.spins)


def standard_layout(layout: str, arm: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotor positions (FRD) and default spins of the "+" and "x" layouts, spec 1.5 table."""
    if layout == "+":
        xy = [(arm, 0.0), (0.0, arm), (-arm, 0.0), (0.0, -arm)]
        spins = [-1, 1, -1, 1]
    elif layout == "x":
        a = arm / np.sqrt(2.0)
        xy = [(a, a), (-a, a), (-a, -a), (a, -a)]
        spins = [1, -1, 1, -1]
    else:
        raise ValueError(layout)
    pos = np.array([[x, y, 0.0] for x, y in xy])
    return pos, np.array(spins, dtype=float)


def vehicle_from_dict(vd: dict) -> Vehicle:
    """A Vehicle (NED/FRD) from a scenario's [vehicle] table written in NED/FRD."""
    vd = dict(vd)
    if "preset" in vd:
        base = dict(PRESETS[vd.pop("preset")])
        base.update(vd)
        vd = base
    J = np.asarray(vd["inertia"], dtype=float)
    J = np.diag(J) if J.ndim == 1 else J
    g = float(vd.get("gravity", G_DEFAULT))
    if "rotors" in vd:
        rot = vd["rotors"]
        pos = np.array([r["position"] for r in rot], dtype=float)
        spins = np.array([r["spin"] for r in rot], dtype=float)
        kF = np.array([r.get("thrust_coefficient", vd.get("thrust_coefficient")) for r in rot], float)
        kM = np.array([r.get("torque_coefficient", vd.get("torque_coefficient")) for r in rot], float)
    else:
        pos, spins = standard_layout(vd["layout"], float(vd["arm_length"]))
        n = len(spins)
        kF = np.full(n, float(vd["thrust_coefficient"]))
        kM = np.full(n, float(vd["torque_coefficient"]))
    if "spin" in vd:
        spins = np.array(vd["spin"], dtype=float)
    return Vehicle(float(vd["mass"]), J, g, pos, spins, kF, kM)


def body_wrench(veh: Vehicle, thrusts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total body force and torque (FRD) from per-rotor thrusts T_i [N].

    Each rotor pushes with F_i = -T_i e3 at r_i; its drag torque Q_i = (kM_i/kF_i) T_i reacts on
    the body along +e3 for a CCW rotor (spin vector -e3), i.e. s_i Q_i e3.
    """
    F = -thrusts[:, None] * E3[None, :]                       # (N, 3)
    Q = veh.kM / veh.kF * thrusts
    force = F.sum(axis=0)
    torque = np.cross(veh.positions, F).sum(axis=0) + (veh.spins * Q).sum() * E3
    return force, torque


def authority_matrix(veh: Vehicle) -> np.ndarray:
    """(4, N) map from omega_i^2 to (T, tau) computed with body_wrench on unit inputs (rank check)."""
    cols = []
    for i in range(veh.n_rotors):
        om2 = np.zeros(veh.n_rotors)
        om2[i] = 1.0
        f, t = body_wrench(veh, veh.kF * om2)
        cols.append([-f[2], *t])
    return np.array(cols).T


# --------------------------------------------------------------------------------------------
# Inputs (piecewise-linear tables)
# --------------------------------------------------------------------------------------------
class RotorInput:
    """Rotor commands: constant speeds, or a table of speeds or thrusts interpolated linearly."""

    def __init__(self, veh: Vehicle, idict: dict):
        self.kF = veh.kF
        if "times" in idict:
            self.times = np.asarray(idict["times"], dtype=float)
        else:
            self.times = None
        if "rotor_speeds" in idict:
            self.kind = "speed"
            self.rows = np.atleast_2d(np.asarray(idict["rotor_speeds"], dtype=float))
        elif "rotor_thrusts" in idict:
            self.kind = "thrust"
            self.rows = np.atleast_2d(np.asarray(idict["rotor_thrusts"], dtype=float))
        else:
            raise ValueError("reference input needs rotor_speeds or rotor_thrusts")
        if self.times is None:
            self.times = np.array([0.0])
            self.rows = self.rows[:1]

    def _interp(self, t: float) -> np.ndarray:
        tt = self.times
        if t <= tt[0]:
            return self.rows[0].copy()
        if t >= tt[-1]:
            return self.rows[-1].copy()
        k = int(np.searchsorted(tt, t, side="right")) - 1
        a = (t - tt[k]) / (tt[k + 1] - tt[k])
        return (1.0 - a) * self.rows[k] + a * self.rows[k + 1]

    def thrusts(self, t: float) -> np.ndarray:
        val = self._interp(t)
        return self.kF * val**2 if self.kind == "speed" else val

    def speeds(self, t: float) -> np.ndarray:
        val = self._interp(t)
        return val if self.kind == "speed" else np.sqrt(val / self.kF)

    @property
    def breakpoints(self) -> np.ndarray:
        return self.times


# --------------------------------------------------------------------------------------------
# Equations of motion: world velocity, rotation matrix
# --------------------------------------------------------------------------------------------
def rhs(t: float, y: np.ndarray, veh: Vehicle, inp: RotorInput, Jinv: np.ndarray) -> np.ndarray:
    v = y[3:6]
    R = y[6:15].reshape(3, 3)
    w = y[15:18]
    force_B, torque_B = body_wrench(veh, inp.thrusts(t))
    dv = veh.gravity * E3 + R @ force_B / veh.mass             # Newton in the inertial NED frame
    dR = R @ hat(w)                                            # Poisson, R^T Rdot = [w]x
    dw = Jinv @ (torque_B - np.cross(w, veh.J @ w))            # Euler's rigid-body equation
    return np.concatenate([v, dv, dR.ravel(), dw])


@dataclass
class RefResult:
    t: np.ndarray
    p: np.ndarray       # (n, 3) NED
    v_W: np.ndarray     # (n, 3)
    R: np.ndarray       # (n, 3, 3)
    w: np.ndarray       # (n, 3) FRD
    speeds: np.ndarray  # (n, N) commanded

    @property
    def v_B(self) -> np.ndarray:
        return np.einsum("nji,nj->ni", self.R, self.v_W)

    @property
    def euler(self) -> np.ndarray:
        return R_to_euler(self.R)


def simulate_reference(veh: Vehicle, inp: RotorInput, p0, v0_W, R0, w0, t_out,
                       rtol: float = 1e-12, atol: float = 1e-12) -> RefResult:
    """Integrate with DOP853, restarting at every input breakpoint; samples at t_out."""
    t_out = np.asarray(t_out, dtype=float)
    Jinv = np.linalg.inv(veh.J)
    y = np.concatenate([np.asarray(p0, float), np.asarray(v0_W, float),
                        np.asarray(R0, float).ravel(), np.asarray(w0, float)])
    t0, t1 = t_out[0], t_out[-1]
    cuts = [b for b in inp.breakpoints if t0 < b < t1]
    edges = [t0, *cuts, t1]
    Y = np.empty((len(t_out), 18))
    Y[0] = y
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (t_out > a) & (t_out <= b)
        te = t_out[sel]
        if te.size == 0 or te[-1] != b:
            te = np.append(te, b)
        sol = solve_ivp(rhs, (a, b), y, method="DOP853", t_eval=te, rtol=rtol, atol=atol,
                        args=(veh, inp, Jinv))
        if sol.status != 0:
            raise RuntimeError(sol.message)
        Y[np.flatnonzero(sel)] = sol.y.T[: sel.sum()]
        y = sol.y[:, -1]
    speeds = np.array([inp.speeds(t) for t in t_out])
    return RefResult(t_out, Y[:, 0:3], Y[:, 3:6], Y[:, 6:15].reshape(-1, 3, 3), Y[:, 15:18], speeds)


def simulate_scenario_dict(data: dict, t_out) -> RefResult:
    """Reference run of a NED/FRD scenario dict (same keys as quadsim's) at the times t_out."""
    veh = vehicle_from_dict(data["vehicle"])
    inp = RotorInput(veh, data["input"])
    ini = data.get("initial", {})
    p0 = ini.get("position", [0.0, 0.0, 0.0])
    v0 = ini.get("velocity", [0.0, 0.0, 0.0])
    att = ini.get("attitude", [0.0, 0.0, 0.0])
    w0 = ini.get("angular_velocity", [0.0, 0.0, 0.0])
    return simulate_reference(veh, inp, p0, v0, euler_to_R(*att), w0, t_out)


# --------------------------------------------------------------------------------------------
# Library output helpers
# --------------------------------------------------------------------------------------------
def result_R(res) -> np.ndarray:
    """(n, 3, 3) rotation matrices from a SimResult's quaternion columns."""
    q = np.column_stack([res["qw"], res["qx"], res["qy"], res["qz"]])
    return quat_to_R(q)


def result_cols(res, names) -> np.ndarray:
    return np.column_stack([np.asarray(res[c], dtype=float) for c in names])
