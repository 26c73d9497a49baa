r"""Regressors of the identification, built from the model's own functions.

The plant (:mod:`quadsim.model.dynamics`, model-spec sections 2-5 and docs/physics.md) is linear
in every parameter identified here once the measured rotor speeds, rates and velocities are
given. Each column below is the plant's own force or moment per unit parameter:

* rotor forces and moments: :func:`quadsim.model.rotor.effectiveness_matrix` times the squared
  speeds, with unit coefficients (thrust column: :math:`k_F=1`; torque column: :math:`k_M=1`);
* centre-of-mass offset :math:`\mathbf c`: the rotor moments with positions :math:`\mathbf r_i-\mathbf c`
  are linear in :math:`\mathbf c`; the column of :math:`c_j` is
  :math:`E_\tau(\mathbf r-\mathbf e_j)\omega^2-E_\tau(\mathbf r)\omega^2` (same function);
* rotor drag (``[aero] rotor_drag``): :math:`-(\sum_i\omega_i)\,v_{a,k}` per body axis (the plant's law,
  docs/physics.md section 3, Förster 2015);
* rotor inertia (``[motors] rotor_inertia``): :math:`(\Omega_r q,\,-\Omega_r p,\,\dot\Omega_r)`,
  :math:`\Omega_r=\sum_is_i\omega_i` (model-spec 5.4, the plant's gyroscopic and acceleration torque);
* flapping moment: :func:`quadsim.model.rotor_aero.rotor_aero_series` with :math:`c_\beta=1`;
* rigid body: :math:`J\dot{\boldsymbol\omega}+\boldsymbol\omega\times J\boldsymbol\omega` for a diagonal
  :math:`J` (model-spec section 2) is linear in :math:`(J_x,J_y,J_z)`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadsim.model.rotor import effectiveness_matrix
from quadsim.model.rotor_aero import rotor_aero_series


@dataclass(frozen=True)
class Geometry:
    """Rotor geometry of the vehicle (FRD, from the rotor geometry's origin), from a preset."""

    p_B: np.ndarray  # (N, 3) m
    spin: np.ndarray  # (N,)
    axis_B: np.ndarray  # (N, 3)

    @property
    def n(self) -> int:
        return len(self.spin)

    def effectiveness(self, k_F: float, k_M: float, offset: np.ndarray | None = None) -> np.ndarray:
        """(6, N) effectiveness with equal coefficients and rotor positions relative to ``offset``."""
        p = self.p_B if offset is None else self.p_B - np.asarray(offset, dtype=float)
        n = self.n
        return effectiveness_matrix(p, self.spin, np.full(n, k_F), np.full(n, k_M), self.axis_B)


def rotor_wrench_per_coefficient(geo: Geometry, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotor force/moment (n, 6) per unit k_F (k_M = 0) and per unit k_M (k_F = 0)."""
    w2 = omega ** 2
    return w2 @ geo.effectiveness(1.0, 0.0).T, w2 @ geo.effectiveness(0.0, 1.0).T


def com_offset_columns(geo: Geometry, omega: np.ndarray, k_F: float, k_M: float) -> np.ndarray:
    """Moment (n, 3, 3) per unit centre-of-mass offset along x, y, z: [..., axis, offset component]."""
    w2 = omega ** 2
    base = w2 @ geo.effectiveness(k_F, k_M).T
    out = np.empty((len(omega), 3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1.0
        out[:, :, j] = (w2 @ geo.effectiveness(k_F, k_M, e).T - base)[:, 3:6]
    return out


def rotor_drag_columns(omega: np.ndarray, v_a: np.ndarray) -> np.ndarray:
    """Force (n, 3) per unit rotor-drag coefficient K_k on each body axis: -(sum omega) v_a,k."""
    return -np.sum(omega, axis=1)[:, None] * v_a


def rotor_inertia_column(geo: Geometry, omega: np.ndarray, domega: np.ndarray, w_B: np.ndarray) -> np.ndarray:
    """Moment (n, 3) per unit rotor inertia J_r: (Omega_r q, -Omega_r p, dOmega_r/dt)."""
    om_r = omega @ geo.spin
    dom_r = domega @ geo.spin
    return np.column_stack([om_r * w_B[:, 1], -om_r * w_B[:, 0], dom_r])


def flapping_column(geo: Geometry, omega: np.ndarray, v_a: np.ndarray, w_B: np.ndarray,
                    offset: np.ndarray | None = None) -> np.ndarray:
    """Moment (n, 3) per unit flapping coefficient c_beta (rotor_aero with c_beta = 1)."""
    p = geo.p_B if offset is None else geo.p_B - np.asarray(offset, dtype=float)
    return rotor_aero_series(np.ascontiguousarray(v_a), np.ascontiguousarray(w_B), np.ascontiguousarray(omega),
                             geo.spin, np.ascontiguousarray(p), geo.axis_B, 0.0, 1.0, 0.0)[:, 3:6]


def inertia_columns(w_B: np.ndarray, dw_B: np.ndarray) -> np.ndarray:
    r"""(n, 3, 3): :math:`J\dot\omega+\omega\times J\omega` per unit J_x, J_y, J_z (diagonal J): [..., axis, J_k]."""
    p, q, r = w_B[:, 0], w_B[:, 1], w_B[:, 2]
    dp, dq, dr = dw_B[:, 0], dw_B[:, 1], dw_B[:, 2]
    out = np.zeros((len(p), 3, 3))
    # omega x J omega = (q r (Jz - Jy), r p (Jx - Jz), p q (Jy - Jx))
    out[:, 0, 0], out[:, 1, 0], out[:, 2, 0] = dp, r * p, -p * q
    out[:, 0, 1], out[:, 1, 1], out[:, 2, 1] = -q * r, dq, p * q
    out[:, 0, 2], out[:, 1, 2], out[:, 2, 2] = q * r, -r * p, dr
    return out
