"""Trim (spec 6 and steady flight) and linearization (spec 7) against closed forms and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.analysis.linearize import central_difference_jacobians, frame_transform, linearize, InputKind
from quadsim.analysis.trim import (
    TrimError, climb, coordinated_turn, forward_flight, hover,
)
from quadsim.model.dynamics import rhs_quaternion
from quadsim.model.frames import T_B, T_W
from quadsim.model.rotation import quat_multiply

ROUND_OFF = 1e-12  # relative to the largest entry: the closed forms must hold to round-off
FD_TOL = 1e-7      # central differences, h = 1e-6 relative: truncation ~h^2 plus cancellation ~1e-16/h
TRIM_RESIDUAL = 1e-10


def Rz(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def spec7(params, psi0=0.0):
    """Spec section 7 closed-form A, B (typed from the spec: the reference)."""
    m, g = params.mass, params.gravity
    J = params.J_B
    A = np.zeros((12, 12))
    A[0:3, 3:6] = Rz(psi0)
    A[3:6, 6:9] = [[0, -g, 0], [g, 0, 0], [0, 0, 0]]
    A[6:9, 9:12] = np.eye(3)
    A[3:6, 3:6] = -Rz(psi0).T @ np.diag(params.linear_drag) @ Rz(psi0) / m
    A[9:12, 9:12] = -np.linalg.inv(J) @ np.diag(params.angular_damping)
    B = np.zeros((12, 4))
    B[5, 0] = -1 / m
    B[9:12, 1:4] = np.linalg.inv(J)
    return A, B


def assert_roundoff(got, want):
    scale = max(np.abs(want).max(), 1.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=ROUND_OFF * scale)


@pytest.mark.parametrize("psi0", [0.0, 0.7, -2.5])
@pytest.mark.parametrize("preset", ["os4", "crazyflie2", "f450"])  # "+", "x", "x"
def test_hover_trim_any_yaw_spec_6(make_vehicle, preset, psi0):
    p = make_vehicle(preset)
    op = hover(p, yaw=psi0)
    assert op.residual < TRIM_RESIDUAL
    np.testing.assert_allclose(op.wrench, [p.mass * p.gravity, 0, 0, 0], rtol=1e-14, atol=1e-14 * p.mass)
    omega_h = math.sqrt(p.mass * p.gravity / (4 * p.rotors.k_F[0]))
    np.testing.assert_allclose(op.omega, omega_h, rtol=1e-13)
    assert op.x[8] == pytest.approx(psi0)


@pytest.mark.parametrize("psi0, wrapped", [(math.radians(200), math.radians(-160)), (math.radians(-200), math.radians(160)),
                                            (7.0, 7.0 - 2 * math.pi), (math.pi, math.pi)])
def test_trimmed_yaw_is_reported_in_minus_pi_to_pi(make_vehicle, psi0, wrapped):
    """The yaw of an operating point lies in (-pi, pi] whichever turn it was asked for (200 deg was
    once reported as 3.49 rad: the wrap handled only angles below -pi)."""
    op = hover(make_vehicle("os4"), yaw=psi0)
    assert -math.pi < op.x[8] <= math.pi
    assert op.x[8] == pytest.approx(wrapped, abs=1e-12)


@pytest.mark.parametrize("psi0", [0.0, 0.9])
@pytest.mark.parametrize("preset", ["os4", "crazyflie2"])
@pytest.mark.parametrize("drag", [False, True])
def test_hover_linearization_is_spec_7_closed_form(make_vehicle, preset, psi0, drag):
    keys = dict(linear_drag=[0.25, 0.3, 0.4], angular_damping=[1e-3, 2e-3, 3e-3]) if drag else {}
    p = make_vehicle(preset, **keys)
    lm = linearize(p, hover(p, yaw=psi0))
    A, B = spec7(p, psi0)
    assert_roundoff(lm.A, A)
    assert_roundoff(lm.B, B)
    assert lm.state_names == ("x", "y", "z", "u", "v", "w", "roll", "pitch", "yaw", "p", "q", "r")
    assert lm.input_names == ("thrust", "tau_x", "tau_y", "tau_z")
    if not drag:
        assert np.count_nonzero(lm.B) == 4
        assert not np.any(np.linalg.matrix_power(lm.A, 4))  # A^4 = 0


@pytest.mark.parametrize("preset,layout", [("os4", "+"), ("crazyflie2", "x")])
def test_rotor_inputs_spec_7(make_vehicle, preset, layout):
    p = make_vehicle(preset)
    op = hover(p)
    lm = linearize(p, op, inputs="rotor")
    wh, kF, kM = op.omega[0], p.rotors.k_F[0], p.rotors.k_M[0]
    l = float(np.linalg.norm(p.rotors.p_BRi_B[0]))
    if layout == "+":
        W = np.array([[1, 1, 1, 1], [0, -l, 0, l], [l, 0, -l, 0], [-kM / kF, kM / kF, -kM / kF, kM / kF]])
    else:
        a = l / math.sqrt(2)
        W = np.array([[1, 1, 1, 1], [-a, -a, a, a], [a, -a, -a, a], [kM / kF, -kM / kF, kM / kF, -kM / kF]])
    W = 2 * kF * wh * W  # (dT, tau) per d omega (spec 7 formulas)
    _, B = spec7(p)
    assert_roundoff(lm.B, B @ W)
    assert lm.input_names == ("omega_1", "omega_2", "omega_3", "omega_4")
    np.testing.assert_allclose(lm.u0, wh)


@pytest.mark.parametrize("inputs", ["virtual", "rotor"])
def test_motor_lag_augments_spec_7(os4_drag, inputs):
    tau = 0.05
    p = os4_drag
    op = hover(p)
    lm = linearize(p, op, inputs=inputs, motor_lag=tau)
    A, B = spec7(p)
    K = p.rotors.mixer @ np.diag(2 * op.omega)
    Bu = B if inputs == "virtual" else B @ K
    assert lm.A.shape == (16, 16)
    assert_roundoff(lm.A[:12, :12], A)
    assert_roundoff(lm.A[:12, 12:], Bu)
    assert_roundoff(lm.A[12:, 12:], -np.eye(4) / tau)
    assert_roundoff(lm.B, np.vstack([np.zeros((12, 4)), np.eye(4) / tau]))
    if inputs == "rotor":
        assert lm.state_names[12:] == ("omega_1", "omega_2", "omega_3", "omega_4")
        assert lm.input_names == ("omega_cmd_1", "omega_cmd_2", "omega_cmd_3", "omega_cmd_4")
    else:
        assert lm.state_names[12:] == ("thrust_act", "tau_x_act", "tau_y_act", "tau_z_act")


def test_forward_flight_with_drag_trims_and_matches_finite_differences(os4_drag):
    p = os4_drag
    op = forward_flight(p, 6.0, heading=0.4, climb_rate=0.5)
    assert op.residual < TRIM_RESIDUAL
    assert op.x[7] < -0.1  # nose down against the drag
    v_W = np.array([6 * math.cos(0.4), 6 * math.sin(0.4), -0.5])
    from quadsim.model.rotation import rotation_matrix_from_euler
    np.testing.assert_allclose(rotation_matrix_from_euler(*op.x[6:9]) @ op.x[3:6], v_W, atol=1e-12)
    lm = linearize(p, op)
    A_fd, B_fd = central_difference_jacobians(p, op)
    np.testing.assert_allclose(lm.A, A_fd, rtol=0, atol=FD_TOL * max(1.0, np.abs(A_fd).max()))
    np.testing.assert_allclose(lm.B, B_fd, rtol=0, atol=FD_TOL * np.abs(B_fd).max())


def test_drag_free_forward_flight_has_zero_tilt(os4):
    op = forward_flight(os4, 10.0)
    assert op.residual < TRIM_RESIDUAL
    assert abs(op.x[6]) < 1e-14 and abs(op.x[7]) < 1e-14


@pytest.mark.parametrize("rate", [2.0, -1.5])
def test_climb_descent(os4_drag, rate):
    op = climb(os4_drag, rate)
    assert op.residual < TRIM_RESIDUAL
    assert op.wrench[0] == pytest.approx(os4_drag.mass * os4_drag.gravity + 0.4 * rate, rel=1e-13)


@pytest.mark.parametrize("speed", [0.0, 4.0])
def test_coordinated_turn(os4_drag, make_vehicle, speed):
    op = coordinated_turn(os4_drag, 0.5, speed=speed)
    assert op.residual < TRIM_RESIDUAL
    assert abs(op.x[4]) < 1e-9  # zero sideslip
    lm = linearize(os4_drag, op)
    A_fd, B_fd = central_difference_jacobians(os4_drag, op)
    np.testing.assert_allclose(lm.A, A_fd, rtol=0, atol=FD_TOL * max(1.0, np.abs(A_fd).max()))
    # drag-free: bank angle atan(V Omega / g), level nose
    p = make_vehicle("os4")
    op = coordinated_turn(p, 0.5, speed=4.0)
    assert op.x[6] == pytest.approx(math.atan(4.0 * 0.5 / p.gravity), rel=1e-12)
    assert abs(op.x[7]) < 1e-12


def test_infeasible_trims_are_refused_with_key_and_reason(os4_drag):
    with pytest.raises(TrimError) as exc:
        forward_flight(os4_drag, 30.0, omega_max=250.0)
    assert exc.value.key == "omega_max" and "250" in exc.value.reason and "omega_" in exc.value.reason
    with pytest.raises(TrimError) as exc:
        forward_flight(os4_drag, -1.0)
    assert exc.value.key == "speed"
    with pytest.raises(TrimError) as exc:
        climb(os4_drag, -40.0)  # faster descent than the drag alone allows: thrust would be negative
    assert exc.value.key == "climb_rate"


def test_error_state_quaternion_model_matches_finite_differences(os4_drag):
    """A, B of the error state vs central differences of the compiled quaternion rhs through
    q = q_hat x (1, dtheta/2) and dtheta = 2 vec(q_hat* x q)."""
    p = os4_drag
    for op in (hover(p, yaw=0.8), forward_flight(p, 5.0, heading=1.0), coordinated_turn(p, 0.6, speed=3.0)):
        lm = linearize(p, op, form="quaternion")
        qh = np.array(op.x_quat[6:10])
        qh_conj = qh * [1, -1, -1, -1]

        def f_err(dx, u):
            q = np.empty(4)
            dq = np.array([1.0, *(dx[6:9] / 2)])
            quat_multiply(qh, dq / np.linalg.norm(dq), q)
            x = np.concatenate([op.x_quat[0:6] + dx[0:6], q, op.x_quat[10:13] + dx[9:12]])
            xd = np.empty(13)
            rhs_quaternion(x, u, p.pvec, xd)
            # nominal attitude moves with the trim rate: d/dt (q_hat* x q) with q_hat_dot = q_hat x (0, w_hat)/2
            a, b = np.empty(4), np.empty(4)
            quat_multiply(qh_conj, xd[6:10], a)
            quat_multiply(np.array([0.0, *op.x_quat[10:13]]), np.concatenate([[1.0], dx[6:9] / 2]), b)
            dth = 2 * (a[1:4] - 0.5 * b[1:4])
            return np.concatenate([xd[0:6], dth, xd[10:13]])

        h = 1e-6
        A_fd = np.column_stack([(f_err(h * e, op.wrench) - f_err(-h * e, op.wrench)) / (2 * h) for e in np.eye(12)])
        np.testing.assert_allclose(lm.A, A_fd, rtol=0, atol=1e-7 * max(1, np.abs(A_fd).max()))


def test_error_state_equals_euler_form_at_hover(os4_drag):
    op = hover(os4_drag, yaw=1.1)
    le, lq = linearize(os4_drag, op), linearize(os4_drag, op, form="quaternion")
    assert_roundoff(lq.A, le.A)
    assert_roundoff(lq.B, le.B)
    assert lq.state_names[6:9] == ("dtheta_x", "dtheta_y", "dtheta_z")


def test_enu_linear_model_is_the_spec_1_6_similarity_transform(os4_drag):
    p = os4_drag
    op = forward_flight(p, 3.0, heading=0.3)
    ned = linearize(p, op)
    enu = linearize(p, op, frame="ENU")
    S, Su = frame_transform(12, InputKind.VIRTUAL, 4)
    assert_roundoff(enu.A, S @ ned.A @ S.T)
    assert_roundoff(enu.B, S @ ned.B @ np.linalg.inv(Su))
    # at hover in FLU/ENU: u' = u, pitch' = -pitch, so du'/dt = +g pitch'; dv'/dt = -g roll'
    h = linearize(p, hover(p), frame="ENU")
    g = p.gravity
    assert h.A[3, 7] == pytest.approx(g) and h.A[4, 6] == pytest.approx(-g)
    assert h.B[5, 0] == pytest.approx(1 / p.mass)  # thrust along +z_FLU
    assert enu.x0[8] == pytest.approx(math.pi / 2 - op.x[8])  # psi' = pi/2 - psi
    np.testing.assert_allclose(enu.x0[0:3], T_W @ op.x[0:3])
    np.testing.assert_allclose(enu.x0[3:6], T_B @ op.x[3:6])


def test_outputs_select_states(os4):
    lm = linearize(os4, hover(os4)).with_outputs(["x", "yaw"])
    assert lm.C.shape == (2, 12) and lm.C[0, 0] == 1 and lm.C[1, 8] == 1 and lm.output_names == ("x", "yaw")
    with pytest.raises(KeyError, match="unknown state 'bogus'"):
        lm.with_outputs(["bogus"])
