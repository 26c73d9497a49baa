"""Convergence order of the fixed-step integrators and agreement of the adaptive ones.

The flights are nontrivial on purpose: an asymmetric full inertia, an initial tumble of a few
rad/s, rotor speeds that give thrust and roll/pitch/yaw torques, and (for two of them) a
piecewise-linear rotor-speed table whose knots lie on every step grid used here (multiples of
the coarsest step, so the input is smooth inside each step and the order is not spoiled by a kink).
The reference is quadsim's own DOP853 at rtol 1e-13, whose error (~1e-11) is far below the
smallest fixed-step error measured (~1e-9).

If the input were sampled once per step instead of at the RK4 stage times, the table flights
would show order 1 for RK4; a wrong tableau entry shows order <= 3.
"""

from __future__ import annotations

import numpy as np
import pytest

import quadsim

REF_DT = 0.02  # s, coarsest step and the output grid on which errors are compared
RK4_DTS = [0.02, 0.01, 0.005, 0.0025]  # (h w) from ~0.1 down to ~0.01: asymptotic regime
EULER_DTS = [4e-3, 2e-3, 1e-3, 5e-4]

#: Fitted RK4 slope must be 4 within this: measured fits 3.99-4.13 (quaternion and Euler forms),
#: while a 3rd-order or ZOH-input defect would give <= 3 or ~1.
RK4_SLOPE_TOL = 0.2
#: Fitted explicit-Euler slope must be 1 within this: measured 1.00-1.05.
EULER_SLOPE_TOL = 0.1
#: The finest RK4 error must exceed the reference's own error by this factor, or the fit would
#: be measuring the reference: DOP853 at rtol 1e-13 is ~1e-11 off, finest RK4 error ~1e-9..1e-6.
REF_MARGIN = 30.0
#: Pairwise agreement of RK45 / DOP853 / LSODA at rtol 1e-11, atol 1e-13, on states of magnitude
#: <= ~50 (m, m/s, rad/s): each is within ~100 rtol x scale (LSODA is the loosest, measured
#: ~1e-9 at rtol 1e-10), so 1e-7 is a safe bound that still catches any O(dt) defect.
ADAPTIVE_AGREE_TOL = 1e-7
#: Tightening rtol from 1e-8 to 1e-11 must shrink each adaptive method's error by at least this.
ADAPTIVE_TIGHTEN_MIN = 30.0

J_FULL = [[0.012, 0.001, -0.0008], [0.001, 0.015, 0.0005], [-0.0008, 0.0005, 0.022]]


def flight(name: str) -> dict:
    quat = not name.startswith("euler-form")
    data = {
        "vehicle": {"mass": 1.1, "inertia": J_FULL, "layout": "x", "arm_length": 0.22,
                    "thrust_coefficient": 1.2e-5, "torque_coefficient": 2.4e-7},
        "initial": {"position": [0.5, -1.0, -20.0], "velocity": [2.0, -1.0, 0.5],
                    "attitude": [0.4, -0.3, 1.0],
                    "angular_velocity": [2.0, -3.0, 1.5] if quat else [0.5, -0.4, 1.5]},
        "input": {"rotor_speeds": [520.0, 470.0, 505.0, 455.0]},
        "simulation": {"duration": 2.0, "dt": REF_DT,
                       "attitude_model": "quaternion" if quat else "euler"},
    }
    if name.endswith("table"):
        rows = ([[520, 470, 505, 455], [430, 520, 480, 500], [500, 450, 530, 470], [480, 480, 490, 470]]
                if quat else
                [[520, 470, 505, 455], [460, 510, 480, 495], [505, 460, 515, 475], [485, 480, 490, 478]])
        data["input"] = {"times": [0.0, 0.4, 1.0, 1.6], "rotor_speeds": rows}  # knots on the grid
    return data


FLIGHTS = ["tumble", "tumble-table", "euler-form", "euler-form-table"]


def states(data: dict, **sim) -> np.ndarray:
    """Rows (p_W, v_W, w_B, q) of a run on its output grid."""
    d = {**data, "simulation": {**data["simulation"], **sim}}
    res = quadsim.simulate(quadsim.load_scenario(d))
    assert res.status is quadsim.RunStatus.COMPLETED, res.reason
    X = np.column_stack([res[c] for c in ("x", "y", "z", "vx", "vy", "vz", "p", "q", "r",
                                          "qw", "qx", "qy", "qz")])
    return X


def distance(A: np.ndarray, B: np.ndarray) -> float:
    """Max abs difference over rows, the quaternion part compared up to its sign."""
    d_lin = np.abs(A[:, :9] - B[:, :9]).max()
    qa, qb = A[:, 9:], B[:, 9:]
    d_q = np.minimum(np.abs(qa - qb).max(axis=1), np.abs(qa + qb).max(axis=1)).max()
    return float(max(d_lin, d_q))


_REF_CACHE: dict[str, np.ndarray] = {}


def reference(name: str) -> np.ndarray:
    if name not in _REF_CACHE:
        _REF_CACHE[name] = states(flight(name), integrator="DOP853", rtol=1e-13, atol=1e-14)
    return _REF_CACHE[name]


def errors_vs_dt(name: str, integrator: str, dts: list[float]) -> np.ndarray:
    ref = reference(name)
    errs = []
    for dt in dts:
        X = states(flight(name), integrator=integrator, dt=dt)
        k = int(round(REF_DT / dt))
        assert len(X) == (len(ref) - 1) * k + 1
        errs.append(distance(X[::k], ref))
    return np.array(errs)


def fitted_order(dts: list[float], errs: np.ndarray) -> float:
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


@pytest.mark.parametrize("name", FLIGHTS)
def test_rk4_is_fourth_order(name: str) -> None:
    errs = errors_vs_dt(name, "rk4", RK4_DTS)
    slope = fitted_order(RK4_DTS, errs)
    assert abs(slope - 4.0) < RK4_SLOPE_TOL, f"RK4 order {slope:.3f}, errors {errs}"
    local = np.log2(errs[:-1] / errs[1:])  # every halving, not only the fit
    assert np.all(np.abs(local - 4.0) < 2 * RK4_SLOPE_TOL), f"successive orders {local}"
    ref_err = distance(reference(name), states(flight(name), integrator="DOP853", rtol=1e-12, atol=1e-13))
    assert errs[-1] > REF_MARGIN * ref_err, (errs[-1], ref_err)


@pytest.mark.parametrize("name", FLIGHTS)
def test_explicit_euler_is_first_order(name: str) -> None:
    errs = errors_vs_dt(name, "euler", EULER_DTS)
    slope = fitted_order(EULER_DTS, errs)
    assert abs(slope - 1.0) < EULER_SLOPE_TOL, f"Euler order {slope:.3f}, errors {errs}"
    assert np.all(np.diff(errs) < 0)


def test_flights_are_nontrivial() -> None:
    """The test flights tumble and thrust: large attitude changes, rates, and acceleration."""
    for name in FLIGHTS:
        X = reference(name)
        assert np.ptp(X[:, 6:9], axis=0).max() > 1.0, name  # body rates vary by > 1 rad/s
        assert np.ptp(X[:, 9:], axis=0).max() > 0.3, name  # attitude moves a lot
        assert np.abs(X[:, 3:6] - X[0, 3:6]).max() > 1.0, name  # velocity changes by > 1 m/s


@pytest.mark.parametrize("name", ["tumble", "tumble-table", "euler-form"])
def test_adaptive_integrators_agree(name: str) -> None:
    runs = {m: states(flight(name), integrator=m, rtol=1e-11, atol=1e-13) for m in ("RK45", "DOP853", "LSODA")}
    for a, b in (("RK45", "DOP853"), ("RK45", "LSODA"), ("DOP853", "LSODA")):
        d = distance(runs[a], runs[b])
        assert d < ADAPTIVE_AGREE_TOL, f"{a} vs {b}: {d:.3g}"
    # and the fixed-step RK4 at a small step converges to the same solution (its own error at
    # dt = 1e-3 is <= ~4e-8 on these flights, see test_rk4_is_fourth_order)
    X = states(flight(name), integrator="rk4", dt=1e-3)
    assert distance(X[:: int(round(REF_DT / 1e-3))], runs["DOP853"]) < 1e-6


@pytest.mark.parametrize("method", ["RK45", "DOP853", "LSODA"])
def test_adaptive_tolerance_is_honoured(method: str) -> None:
    ref = reference("tumble")
    loose = distance(states(flight("tumble"), integrator=method, rtol=1e-8, atol=1e-10), ref)
    tight = distance(states(flight("tumble"), integrator=method, rtol=1e-11, atol=1e-13), ref)
    assert tight * ADAPTIVE_TIGHTEN_MIN < loose, (loose, tight)
    assert loose < 1e-4  # even the loose run is accurate
