"""Mixer built from geometry (spec section 4), allocation inverting it, rotation properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadsim.model.frames import T_B, T_W, Frame, euler_angles, quaternions
from quadsim.model.rotation import (
    euler_from_quat, quat_from_euler, rotation_matrix_from_euler, rotation_matrix_from_quat,
)
from quadsim.model.rotor import Layout, allocate, layout_positions, layout_spins, mixer_matrix

ROUND_OFF = 1e-12  # relative: a few ulps of the largest matrix entry

kF, kM, L = 3.13e-5, 7.5e-7, 0.23


def test_plus_mixer_and_inverse_match_spec_closed_form():
    M = mixer_matrix(layout_positions(Layout.PLUS, L), layout_spins(Layout.PLUS), np.full(4, kF), np.full(4, kM))
    expected = np.array([[kF, kF, kF, kF], [0, -L * kF, 0, L * kF], [L * kF, 0, -L * kF, 0], [-kM, kM, -kM, kM]])
    np.testing.assert_allclose(M, expected, rtol=0, atol=ROUND_OFF * kF)
    inv = np.array([
        [1 / (4 * kF), 0, 1 / (2 * L * kF), -1 / (4 * kM)],
        [1 / (4 * kF), -1 / (2 * L * kF), 0, 1 / (4 * kM)],
        [1 / (4 * kF), 0, -1 / (2 * L * kF), -1 / (4 * kM)],
        [1 / (4 * kF), 1 / (2 * L * kF), 0, 1 / (4 * kM)],
    ])
    np.testing.assert_allclose(np.linalg.inv(M), inv, rtol=1e-12, atol=1e-12 * np.abs(inv).max())


def test_x_mixer_matches_spec_closed_form():
    a = L / np.sqrt(2)
    M = mixer_matrix(layout_positions(Layout.X, L), layout_spins(Layout.X), np.full(4, kF), np.full(4, kM))
    expected = np.array([[kF] * 4, [-a * kF, -a * kF, a * kF, a * kF], [a * kF, -a * kF, -a * kF, a * kF],
                         [kM, -kM, kM, -kM]])
    np.testing.assert_allclose(M, expected, rtol=0, atol=ROUND_OFF * kF)
    inv = 0.25 * np.array([[1 / kF, -1 / (a * kF), 1 / (a * kF), 1 / kM], [1 / kF, -1 / (a * kF), -1 / (a * kF), -1 / kM],
                           [1 / kF, 1 / (a * kF), -1 / (a * kF), 1 / kM], [1 / kF, 1 / (a * kF), 1 / (a * kF), -1 / kM]])
    np.testing.assert_allclose(np.linalg.inv(M), inv, rtol=1e-12, atol=1e-12 * np.abs(inv).max())


def test_mixer_equals_sum_of_rotor_cross_products():
    """Column i is the wrench of rotor i alone: r_i x (-T e3) + s_i k_M w^2 e3 (spec section 4)."""
    rng = np.random.default_rng(3)
    p = rng.normal(size=(6, 3)) * 0.3
    spin = rng.choice([-1.0, 1.0], size=6)
    kf = rng.uniform(1e-6, 1e-5, 6)
    km = rng.uniform(1e-8, 1e-7, 6)
    M = mixer_matrix(p, spin, kf, km)
    for i in range(6):
        F = np.array([0.0, 0.0, -kf[i]])
        tau = np.cross(p[i], F) + spin[i] * km[i] * np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(M[:, i], np.r_[kf[i], tau], rtol=1e-13, atol=1e-20)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.sampled_from(list(Layout)), st.lists(st.floats(1.0, 1e5), min_size=4, max_size=4))
def test_allocation_inverts_mixer(layout, omega_sq):
    M = mixer_matrix(layout_positions(layout, L), layout_spins(layout), np.full(4, kF), np.full(4, kM))
    w2 = np.array(omega_sq)
    np.testing.assert_allclose(allocate(M @ w2, M), w2, rtol=1e-9, atol=1e-9 * w2.max())


def test_allocation_pseudo_inverse_for_hexacopter():
    ang = np.radians(np.arange(6) * 60.0)
    p = np.column_stack([0.3 * np.cos(ang), 0.3 * np.sin(ang), np.zeros(6)])
    M = mixer_matrix(p, np.array([1.0, -1, 1, -1, 1, -1]), np.full(6, kF), np.full(6, kM))
    wrench = np.array([20.0, 0.1, -0.2, 0.01])
    w2 = allocate(wrench, M)
    np.testing.assert_allclose(M @ w2, wrench, rtol=1e-12)


unit_quats = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1).map(
    lambda v: np.array(v) / np.linalg.norm(v))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(unit_quats)
def test_quaternion_rotation_is_orthonormal_and_round_trips(q):
    R = rotation_matrix_from_quat(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(R) - 1.0) < 1e-12
    e = np.empty(3)
    euler_from_quat(q, e)
    np.testing.assert_allclose(rotation_matrix_from_euler(*e), R, atol=1e-7)  # arcsin near +-90 deg loses digits
    q2 = np.empty(4)
    quat_from_euler(e, q2)
    assert min(np.linalg.norm(q2 - q), np.linalg.norm(q2 + q)) < 1e-6


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_matrix_is_rz_ry_rx(phi, theta, psi):
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(rotation_matrix_from_euler(phi, theta, psi), Rz @ Ry @ Rx, atol=1e-14)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_enu_adapter_euler_and_quaternion_agree_with_matrix_map(phi, theta, psi):
    """Spec 1.6: R' = T_W R T_B, and the Euler map phi' = phi, theta' = -theta, psi' = pi/2 - psi."""
    R = rotation_matrix_from_euler(phi, theta, psi)
    R_enu = T_W @ R @ T_B
    e_enu = euler_angles(np.array([phi, theta, psi]), Frame.ENU)
    np.testing.assert_allclose(rotation_matrix_from_euler(*e_enu), R_enu, atol=1e-13)
    q = np.empty(4)
    quat_from_euler(np.array([phi, theta, psi]), q)
    np.testing.assert_allclose(rotation_matrix_from_quat(quaternions(q[None, :], Frame.ENU)[0]), R_enu, atol=1e-13)


@pytest.mark.parametrize("layout", list(Layout))
def test_mirrored_vehicle_only_flips_yaw_row(layout):
    args = (layout_positions(layout, L), np.full(4, kF), np.full(4, kM))
    M = mixer_matrix(args[0], layout_spins(layout), *args[1:])
    Mm = mixer_matrix(args[0], -layout_spins(layout), *args[1:])
    np.testing.assert_array_equal(M[:3], Mm[:3])
    np.testing.assert_array_equal(M[3], -Mm[3])
