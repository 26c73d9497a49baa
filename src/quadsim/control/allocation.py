r"""Control allocation with motor saturation: wrench -> rotor speeds inside [omega_min, omega_max].

The one mixer :math:`M` (:func:`quadsim.model.rotor.mixer_matrix`, model-spec section 4) and
its (pseudo-)inverse :math:`P = M^{+}` are computed once outside the compiled loop
(:func:`allocation_matrices`). A requested wrench :math:`(T,\tau_x,\tau_y,\tau_z)` is turned
into squared rotor speeds :math:`P\,(T,\boldsymbol\tau)` when that is inside the limits, else with
these **priorities** (in the spirit of PX4's sequential
desaturation, ``ControlAllocationSequentialDesaturation``):

1. **roll/pitch torque first.** :math:`\mathbf u = P_{:,0}T + P_{:,1:3}(\tau_x,\tau_y)`. If
   its spread across rotors does not fit into :math:`[\omega_{\min}^2,\omega_{\max}^2]` at any
   collective level, the roll/pitch part is scaled down (direction kept) by the largest factor
   that fits.
2. **thrust second.** The collective is shifted along :math:`P_{:,0}` by the smallest amount
   that brings every rotor into range: thrust gives way to roll/pitch (a flip keeps its torque,
   climbing performance is lost first).
3. **yaw last.** :math:`P_{:,3}\tau_z` is added, scaled by the largest factor in [0, 1] that
   keeps every rotor in range; nothing else is changed for yaw.
4. Round-off is clipped, so the commands never leave :math:`[\omega_{\min},\omega_{\max}]`.

Within limits the result is exactly :math:`P\,(T,\boldsymbol\tau)` (spec section 4). The
reference behaviour of the spec (per-rotor clipping) is :func:`allocate_clip`.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import njit

from quadsim.inline import inlined
from quadsim.model.rotor import RotorSet

#: Relative slack under which a rotor counts as "at its limit" (saturation flag, metrics).
SAT_TOL = 1e-9


class AllocScheme(IntEnum):
    """Allocation schemes (integer codes for compiled code)."""

    PRIORITIZED = 0  # roll/pitch, thrust, yaw (allocate_prioritized)
    CLIP = 1  # per-rotor clipping, the spec's reference behaviour (allocate_clip)


_CLIP = int(AllocScheme.CLIP)


class AllocationInputs(NamedTuple):
    """Allocation as the compiled closed loop reads it (stacked over vehicles in a batch)."""

    scheme: int  # AllocScheme code
    P: np.ndarray  # (N, 4) inverse / pseudo-inverse of the *nominal* mixer
    w2_min: np.ndarray  # (N,) squared rotor speed limits [(rad/s)^2]
    w2_max: np.ndarray  # (N,)


def allocation_inputs(scheme: int, P: np.ndarray, omega_min: np.ndarray, omega_max: np.ndarray) -> AllocationInputs:
    """The :class:`AllocationInputs` of a scheme, the nominal ``P`` and the speed limits [rad/s]."""
    return AllocationInputs(int(scheme), np.ascontiguousarray(P), np.ascontiguousarray(omega_min ** 2),
                            np.ascontiguousarray(omega_max ** 2))


def allocation_matrices(rotors: RotorSet) -> tuple[np.ndarray, np.ndarray]:
    """Mixer ``M`` (4, N) and its inverse / Moore-Penrose pseudo-inverse ``P`` (N, 4), C-contiguous."""
    M = np.ascontiguousarray(rotors.mixer, dtype=np.float64)
    P = np.linalg.inv(M) if M.shape[0] == M.shape[1] else np.linalg.pinv(M)
    return M, np.ascontiguousarray(P)


@njit(cache=True, error_model="numpy")
def allocate_clip(wrench: np.ndarray, P: np.ndarray, w2_min: np.ndarray, w2_max: np.ndarray,
                  omega_sq: np.ndarray) -> int:
    """Spec reference behaviour: ``P wrench`` clipped per rotor; returns 1 if anything was clipped."""
    sat = 0
    for i in range(P.shape[0]):
        s = 0.0
        for k in range(4):
            s += P[i, k] * wrench[k]
        if s < w2_min[i]:
            s, sat = w2_min[i], 1
        elif s > w2_max[i]:
            s, sat = w2_max[i], 1
        omega_sq[i] = s
    return sat


@njit(cache=True, error_model="numpy")
def allocate_prioritized(wrench: np.ndarray, P: np.ndarray, w2_min: np.ndarray, w2_max: np.ndarray,
                         omega_sq: np.ndarray) -> int:
    r"""Squared rotor speeds for ``wrench`` with the priorities of the module docstring.

    Parameters
    ----------
    wrench : ndarray, shape (4,)
        Requested (T [N], tau_x, tau_y, tau_z [N m]), body FRD.
    P : ndarray, shape (N, 4)
        Inverse or pseudo-inverse of the mixer.
    w2_min, w2_max : ndarray, shape (N,)
        Squared rotor speed limits [(rad/s)^2].
    omega_sq : ndarray, shape (N,)
        Output: squared rotor speeds [(rad/s)^2], inside the limits.

    Returns
    -------
    int
        0 if the wrench was allocated exactly, 1 if any priority step changed it (saturated).
    """
    n = P.shape[0]
    feasible = True  # 0. a feasible wrench is allocated exactly, P wrench
    for i in range(n):
        x = P[i, 0] * wrench[0] + P[i, 1] * wrench[1] + P[i, 2] * wrench[2] + P[i, 3] * wrench[3]
        omega_sq[i] = x
        if x < w2_min[i] or x > w2_max[i]:
            feasible = False
    if feasible:
        return 0
    sat = 1  # the request is infeasible: it will be changed
    # d_i = P[i, 0] (collective share) and r_i (roll/pitch part) are read and recomputed where
    # used (_roll_pitch: the same operations each time), not stored: temporary arrays cost a heap
    # allocation per update
    dmin = 1.0
    for i in range(n):
        dmin = min(dmin, P[i, 0])
    if dmin <= 0.0:  # a rotor without positive thrust share: no collective direction, clip
        return allocate_clip(wrench, P, w2_min, w2_max, omega_sq)
    # 1. roll/pitch scale s: for every pair (i, j) a common collective shift must exist:
    #    (lo_i - T d_i - s r_i)/d_i <= (hi_j - T d_j - s r_j)/d_j
    s = 1.0
    for i in range(n):
        for j in range(n):
            den = _roll_pitch(P, j, wrench) / P[j, 0] - _roll_pitch(P, i, wrench) / P[i, 0]
            if den > 0.0:
                lim = (w2_max[j] / P[j, 0] - w2_min[i] / P[i, 0]) / den
                if lim < s:
                    s = max(lim, 0.0)
    if s < 1.0 - SAT_TOL:
        sat = 1
    # 2. collective: shift k (in N of thrust) so that lo <= T d + s r + k d <= hi, nearest to 0
    k_lo = -1e300
    k_hi = 1e300
    for i in range(n):
        x = wrench[0] * P[i, 0] + s * _roll_pitch(P, i, wrench)
        omega_sq[i] = x
        k_lo = max(k_lo, (w2_min[i] - x) / P[i, 0])
        k_hi = min(k_hi, (w2_max[i] - x) / P[i, 0])
    k = 0.0
    if k_lo > 0.0:
        k = k_lo
    elif k_hi < 0.0:
        k = k_hi
    if k != 0.0:
        if abs(k) > SAT_TOL * (abs(wrench[0]) + 1e-300):
            sat = 1
        for i in range(n):
            omega_sq[i] += k * P[i, 0]
    # 3. yaw: largest factor in [0, 1] that keeps every rotor in range
    f = 1.0
    for i in range(n):
        y = P[i, 3] * wrench[3]
        if y > 0.0:
            room = w2_max[i] - omega_sq[i]
            if room < f * y:
                f = max(room, 0.0) / y
        elif y < 0.0:
            room = omega_sq[i] - w2_min[i]
            if room < -f * y:
                f = max(room, 0.0) / -y
    if f < 1.0 - SAT_TOL:
        sat = 1
    for i in range(n):
        x = omega_sq[i] + f * P[i, 3] * wrench[3]
        omega_sq[i] = min(max(x, w2_min[i]), w2_max[i])  # 4. round-off
    return sat


@njit(cache=True, inline="always", error_model="numpy")
def _roll_pitch(P: np.ndarray, i: int, wrench: np.ndarray) -> float:
    """Rotor ``i``'s share of the roll and pitch torques of ``wrench`` [(rad/s)^2]."""
    return P[i, 1] * wrench[1] + P[i, 2] * wrench[2]


def _scheme(clip, prioritized):
    """:func:`allocate_scheme` over the given algorithms (compiled or inlined twins)."""
    def allocate_scheme(alloc, wrench: np.ndarray, omega_sq: np.ndarray) -> int:
        """Allocate ``wrench`` into ``omega_sq`` by the scheme of ``alloc`` (:class:`AllocationInputs`); returns the saturation flag."""
        if alloc.scheme == _CLIP:
            return clip(wrench, alloc.P, alloc.w2_min, alloc.w2_max, omega_sq)
        return prioritized(wrench, alloc.P, alloc.w2_min, alloc.w2_max, omega_sq)
    return allocate_scheme


allocate_scheme = njit(cache=True, error_model="numpy")(_scheme(allocate_clip, allocate_prioritized))
#: :func:`allocate_scheme` inlined with its algorithms into the calling kernel (:func:`quadsim.inline.inlined`)
allocate_scheme_inline = inlined(_scheme(inlined(allocate_clip), inlined(allocate_prioritized)))


def allocate(wrench, rotors: RotorSet, omega_min, omega_max) -> tuple[np.ndarray, bool]:
    """Python convenience: rotor speeds [rad/s] (N,) for ``wrench`` and whether it saturated."""
    _, P = allocation_matrices(rotors)
    n = rotors.n
    lo = np.broadcast_to(np.asarray(omega_min, dtype=np.float64), (n,)) ** 2
    hi = np.broadcast_to(np.asarray(omega_max, dtype=np.float64), (n,)) ** 2
    w2 = np.empty(n)
    sat = allocate_prioritized(np.asarray(wrench, dtype=np.float64), P, np.ascontiguousarray(lo),
                               np.ascontiguousarray(hi), w2)
    return np.sqrt(w2), bool(sat)
