r"""Rotor aerodynamics in translational flight: induced (rotor) drag at the hubs and blade flapping.

A rotor moving through the air with an in-plane velocity tilts its disc away from the relative
wind (blade flapping) and produces a drag force against that velocity (induced drag and profile
drag of the advancing/retreating blades). To first order both are **linear in the in-plane air
velocity of the hub and in the rotor speed** (docs/physics.md section 3a; sources there):

Per rotor :math:`i` at :math:`\mathbf r_i` (FRD, from the centre of mass) with unit thrust axis
:math:`\mathbf n_i` (default :math:`-\mathbf e_3`), spin sign :math:`s_i` (+1 counter-clockwise seen
from above) and speed :math:`\omega_i\ge0`, with the air-relative body velocity
:math:`\mathbf v_a` and body rates :math:`\boldsymbol\omega_B`:

.. math::
    \mathbf v_i=\mathbf v_a+\boldsymbol\omega_B\times\mathbf r_i,\qquad
    \mathbf v_{h,i}=\mathbf v_i-(\mathbf v_i\cdot\mathbf n_i)\,\mathbf n_i

.. math::
    \mathbf F_i=-c_D\,\omega_i\,\mathbf v_{h,i},\qquad
    \boldsymbol\tau_i=\mathbf r_i\times\mathbf F_i
        + c_\beta\,\omega_i\,(\mathbf v_{h,i}\times\mathbf n_i)
        + c_{\beta,lat}\,s_i\,\omega_i\,\mathbf v_{h,i}

* :math:`c_D` [kg/rad = N/((m/s)(rad/s))]: induced drag of one rotor, applied at its hub (Martin &
  Salaun 2010; Mahony, Kumar & Corke 2012, lumped drag :math:`-\omega_i D\mathbf v`), so that a
  translating vehicle feels :math:`-c_D(\sum\omega_i)\mathbf v_h`, the form of Förster's rotor drag;
  at the hubs it also damps yaw and, with the rotor plane above the centre of mass, rolls/pitches.
* :math:`c_\beta` [N m/((m/s)(rad/s))]: longitudinal flapping moment. The disc tilts back, away from
  the in-plane wind (Mahony et al. 2012 section IV-B; Prouty, "Helicopter Performance, Stability
  and Control"): forward flight (+x) pitches the nose up (+tau_y), flight to the right (+y) rolls
  left (-tau_x). It is independent of the spin direction. It lumps the hub moment of a stiff
  (hingeless) rotor and the moment of the tilted thrust about the centre of mass.
* :math:`c_{\beta,lat}` [N m/((m/s)(rad/s))]: lateral flapping moment (from coning), about the wind
  direction; its sign follows the spin, so it cancels for counter-rotating pairs at equal speed.

The force and moment are zero at hover (no in-plane velocity) and linear in each coefficient, so
identification (:mod:`quadsim.ident`) builds its regressors by calling this same function with unit
coefficients. ``quadsim.model.dynamics`` adds the result to the spec's :math:`\mathbf f_e`,
:math:`\boldsymbol\tau_e`; scenario keys ``[aero] induced_drag``, ``flapping_moment``,
``flapping_lateral`` (packed as ``EP_IDRAG``, ``EP_FLAP``, ``EP_FLAP_LAT``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from quadsim.model.effects import EP_FLAP, EP_FLAP_LAT, EP_IDRAG


@njit(cache=True)
def rotor_aero_wrench(va0: float, va1: float, va2: float, p: float, q: float, r: float, omega: np.ndarray,
                      spin: np.ndarray, p_B: np.ndarray, axis_B: np.ndarray, c_drag: float, c_flap: float,
                      c_lat: float) -> tuple:
    r"""Body force and moment of rotor induced drag and blade flapping (module docstring equations).

    Parameters
    ----------
    va0, va1, va2 : float
        Air-relative body velocity :math:`\mathbf v_a = \mathbf v_B - R^T\mathbf w_W` [m/s], FRD.
    p, q, r : float
        Body rates :math:`\boldsymbol\omega_B` [rad/s], FRD.
    omega : ndarray, shape (N,)
        Rotor speeds [rad/s] (>= 0).
    spin : ndarray, shape (N,)
        Spin signs, +1 counter-clockwise seen from above.
    p_B : ndarray, shape (N, 3)
        Rotor hub positions from the centre of mass [m], FRD.
    axis_B : ndarray, shape (N, 3)
        Unit thrust axes, FRD (-e3 for untilted rotors).
    c_drag : float
        Induced-drag coefficient :math:`c_D` per rotor [kg/rad].
    c_flap : float
        Longitudinal flapping-moment coefficient :math:`c_\beta` per rotor [N m s^2/(m rad)].
    c_lat : float
        Lateral (spin-signed) flapping-moment coefficient :math:`c_{\beta,lat}` per rotor, same unit.

    Returns
    -------
    tuple
        (F_x, F_y, F_z [N], tau_x, tau_y, tau_z [N m]): body force and moment about the centre of
        mass, FRD, to add to the spec's :math:`\mathbf f_e`, :math:`\boldsymbol\tau_e`.
    """
    F0 = F1 = F2 = M0 = M1 = M2 = 0.0
    for i in range(omega.shape[0]):
        rx, ry, rz = p_B[i, 0], p_B[i, 1], p_B[i, 2]
        nx, ny, nz = axis_B[i, 0], axis_B[i, 1], axis_B[i, 2]
        # hub velocity v_i = v_a + w x r_i, and its in-plane part v_h = v_i - (v_i . n) n
        v0 = va0 + q * rz - r * ry
        v1 = va1 + r * rx - p * rz
        v2 = va2 + p * ry - q * rx
        vn = v0 * nx + v1 * ny + v2 * nz
        h0, h1, h2 = v0 - vn * nx, v1 - vn * ny, v2 - vn * nz
        w = omega[i]
        f0, f1, f2 = -c_drag * w * h0, -c_drag * w * h1, -c_drag * w * h2  # F_i = -c_D w_i v_h
        F0 += f0
        F1 += f1
        F2 += f2
        M0 += ry * f2 - rz * f1  # r_i x F_i
        M1 += rz * f0 - rx * f2
        M2 += rx * f1 - ry * f0
        cf = c_flap * w  # c_beta w_i (v_h x n_i)
        M0 += cf * (h1 * nz - h2 * ny)
        M1 += cf * (h2 * nx - h0 * nz)
        M2 += cf * (h0 * ny - h1 * nx)
        cl = c_lat * spin[i] * w  # c_beta,lat s_i w_i v_h
        M0 += cl * h0
        M1 += cl * h1
        M2 += cl * h2
    return F0, F1, F2, M0, M1, M2


@njit(cache=True)
def rotor_aero_wrench_ep(va0: float, va1: float, va2: float, p: float, q: float, r: float, omega: np.ndarray,
                         spin: np.ndarray, p_B: np.ndarray, axis_B: np.ndarray, EP: np.ndarray) -> tuple:
    """:func:`rotor_aero_wrench` with the coefficients from the packed effect parameters ``EP``."""
    return rotor_aero_wrench(va0, va1, va2, p, q, r, omega, spin, p_B, axis_B, EP[EP_IDRAG], EP[EP_FLAP],
                             EP[EP_FLAP_LAT])


@njit(cache=True)
def rotor_aero_series(v_a: np.ndarray, w_B: np.ndarray, omega: np.ndarray, spin: np.ndarray, p_B: np.ndarray,
                      axis_B: np.ndarray, c_drag: float, c_flap: float, c_lat: float) -> np.ndarray:
    """:func:`rotor_aero_wrench` at n samples: v_a (n, 3) [m/s], w_B (n, 3) [rad/s], omega (n, N) [rad/s]
    -> (n, 6) body force [N] and moment [N m], FRD."""
    n = v_a.shape[0]
    out = np.empty((n, 6))
    for k in range(n):
        d = rotor_aero_wrench(v_a[k, 0], v_a[k, 1], v_a[k, 2], w_B[k, 0], w_B[k, 1], w_B[k, 2], omega[k], spin,
                              p_B, axis_B, c_drag, c_flap, c_lat)
        for j in range(6):
            out[k, j] = d[j]
    return out
