r"""Flat-output references evaluated inside compiled code: layout, kinds, the one evaluator.

A quadrotor is differentially flat in :math:`(\mathbf p, \psi)` (Mellinger & Kumar 2011): the
state and the nominal wrench follow from the reference position and its derivatives up to snap,
and the yaw angle up to its second derivative. Every reference kind fills the same
:data:`NREF`-vector (NED world axes, SI units):

=============  =========  ===========================================
slice          unit       meaning
=============  =========  ===========================================
``REF_POS``    m          position p_ref (NED)
``REF_VEL``    m/s        velocity
``REF_ACC``    m/s^2      acceleration
``REF_JERK``   m/s^3      jerk
``REF_SNAP``   m/s^4      snap
``REF_YAW``    rad        yaw angle psi_ref (ZYX)
``REF_YAWRATE`` rad/s     d psi_ref / dt
``REF_YAWACC`` rad/s^2    d^2 psi_ref / dt^2
=============  =========  ===========================================

A reference is an integer kind (:class:`RefKind`) plus a packed float64 parameter vector, so a
batch of vehicles can each fly its own reference with no Python objects in the loop. The
packers live in :mod:`quadsim.traj.steps`, :mod:`quadsim.traj.polynomial`,
:mod:`quadsim.traj.periodic` and :mod:`quadsim.traj.table`.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

REF_POS = slice(0, 3)
REF_VEL = slice(3, 6)
REF_ACC = slice(6, 9)
REF_JERK = slice(9, 12)
REF_SNAP = slice(12, 15)
REF_YAW = 15
REF_YAWRATE = 16
REF_YAWACC = 17
NREF = 18

#: Polynomial segments carry this many coefficients per axis (degree 7, Mellinger & Kumar 2011).
POLY_NCOEF = 8
#: Axes of a polynomial segment: x, y, z, yaw.
POLY_NDIM = 4


class RefKind(IntEnum):
    """Integer codes of the reference kinds (dispatch inside the compiled loop)."""

    STEPS = 0  # piecewise-constant setpoints (a setpoint is one row); derivatives zero
    POLY = 1  # piecewise polynomials in (x, y, z, yaw): min-snap waypoints, CSV tables
    HARMONIC = 2  # p = c + A sin(n theta(t) + phi) per axis: circle, figure-8


_STEPS = int(RefKind.STEPS)
_POLY = int(RefKind.POLY)

# HARMONIC parameter layout (see quadsim.traj.periodic)
H_RATE = 0  # base angular rate w [rad/s] of the phase theta after the ramp
H_RAMP = 1  # ramp time [s] of d theta/dt from 0 to w (smooth step, C3)
H_YAW = 2  # constant yaw [rad]
H_CENTER = slice(3, 6)  # m
H_AMP = slice(6, 9)  # m
H_HARM = slice(9, 12)  # harmonic number n per axis (float)
H_PHASE = slice(12, 15)  # rad
H_SIZE = 15


@njit(cache=True, error_model="numpy")
def _clear(out: np.ndarray) -> None:
    for k in range(NREF):
        out[k] = 0.0


@njit(cache=True, error_model="numpy")
def _eval_steps(rp: np.ndarray, t: float, out: np.ndarray) -> None:
    """Rows (t_k, x, y, z, yaw): the last row with t_k <= t holds (the first before t_0)."""
    n = int(rp[0])
    j = 0
    for k in range(n):
        if rp[1 + 5 * k] <= t:
            j = k
    base = 1 + 5 * j
    out[0] = rp[base + 1]
    out[1] = rp[base + 2]
    out[2] = rp[base + 3]
    out[REF_YAW] = rp[base + 4]


@njit(cache=True, error_model="numpy")
def _eval_poly(rp: np.ndarray, t: float, out: np.ndarray) -> None:
    """Piecewise polynomial: ``[n_seg, t_0..t_n, coefficients (n_seg, 4, 8) ascending in t - t_i]``.

    Before ``t_0`` and after ``t_n`` the end value holds with zero derivatives.
    """
    n = int(rp[0])
    t0 = rp[1]
    tn = rp[1 + n]
    inside = True
    if t <= t0:
        i, tau, inside = 0, 0.0, False
    elif t >= tn:
        i, tau, inside = n - 1, tn - rp[n], False
    else:
        lo, hi = 0, n  # binary search: breaks[lo] <= t < breaks[hi]
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if rp[1 + mid] <= t:
                lo = mid
            else:
                hi = mid
        i = lo
        tau = t - rp[1 + i]
    cbase = 2 + n + i * POLY_NDIM * POLY_NCOEF
    for d in range(POLY_NDIM):
        c0 = cbase + d * POLY_NCOEF
        nder = 5 if d < 3 else 3
        for r in range(nder):  # r-th derivative by Horner on the differentiated coefficients
            if r > 0 and not inside:
                val = 0.0
            else:
                val = 0.0
                for k in range(POLY_NCOEF - 1, r - 1, -1):
                    fac = 1.0
                    for m in range(r):
                        fac *= k - m
                    val = val * tau + fac * rp[c0 + k]
            if d < 3:
                out[3 * r + d] = val
            else:
                out[REF_YAW + r] = val


@njit(cache=True, error_model="numpy")
def _phase(rp: np.ndarray, t: float, th: np.ndarray) -> None:
    r"""Phase :math:`\theta(t)` and its first four derivatives.

    :math:`\dot\theta = w\,\sigma(t/T_r)` for :math:`t<T_r` with the C3 smooth step
    :math:`\sigma(s)=35s^4-84s^5+70s^6-20s^7`, then :math:`\dot\theta=w`; the vehicle starts at
    rest at :math:`\mathbf p(0)` and reaches the full rate without a jump in snap.
    """
    w = rp[H_RATE]
    tr = rp[H_RAMP]
    if t <= 0.0:
        for k in range(5):
            th[k] = 0.0
        return
    if tr > 0.0 and t < tr:
        s = t / tr
        s2, s3, s4 = s * s, s * s * s, s * s * s * s
        th[0] = w * tr * (7.0 * s4 * s - 14.0 * s3 * s3 + 10.0 * s3 * s4 - 2.5 * s4 * s4)
        th[1] = w * (35.0 * s4 - 84.0 * s4 * s + 70.0 * s3 * s3 - 20.0 * s3 * s4)
        th[2] = w / tr * (140.0 * s3 - 420.0 * s4 + 420.0 * s4 * s - 140.0 * s3 * s3)
        th[3] = w / (tr * tr) * (420.0 * s2 - 1680.0 * s3 + 2100.0 * s4 - 840.0 * s4 * s)
        th[4] = w / (tr * tr * tr) * (840.0 * s - 5040.0 * s2 + 8400.0 * s3 - 4200.0 * s4)
        return
    th[0] = w * (t - 0.5 * tr)
    th[1] = w
    th[2] = 0.0
    th[3] = 0.0
    th[4] = 0.0


@njit(cache=True, error_model="numpy")
def _eval_harmonic(rp: np.ndarray, t: float, out: np.ndarray) -> None:
    r"""Per axis :math:`p_j = c_j + A_j \sin(n_j\theta(t)+\varphi_j)`, derivatives by the chain rule.

    With :math:`f=e^{i\psi}`, :math:`\psi=n\theta+\varphi`: :math:`f'=i\psi'f`,
    :math:`f''=(i\psi''-\psi'^2)f`, :math:`f'''=(i\psi'''-3\psi'\psi''-i\psi'^3)f`,
    :math:`f''''=(i\psi''''-4\psi'\psi'''-3\psi''^2-6i\psi'^2\psi''+\psi'^4)f`; the
    position derivatives are the imaginary parts times :math:`A`.
    """
    th = np.empty(5)
    _phase(rp, t, th)
    for j in range(3):
        c = rp[H_CENTER.start + j]
        A = rp[H_AMP.start + j]
        n = rp[H_HARM.start + j]
        ph = rp[H_PHASE.start + j]
        a = n * th[0] + ph
        d1, d2, d3, d4 = n * th[1], n * th[2], n * th[3], n * th[4]
        f = complex(math.cos(a), math.sin(a))
        g1 = complex(0.0, d1)
        g2 = complex(-d1 * d1, d2)
        g3 = complex(-3.0 * d1 * d2, d3 - d1 * d1 * d1)
        g4 = complex(-4.0 * d1 * d3 - 3.0 * d2 * d2 + d1 ** 4, d4 - 6.0 * d1 * d1 * d2)
        out[j] = c + A * f.imag
        out[3 + j] = A * (g1 * f).imag
        out[6 + j] = A * (g2 * f).imag
        out[9 + j] = A * (g3 * f).imag
        out[12 + j] = A * (g4 * f).imag
    out[REF_YAW] = rp[H_YAW]


@njit(cache=True, error_model="numpy")
def reference_eval(kind: int, rp: np.ndarray, t: float, out: np.ndarray) -> None:
    """Fill ``out`` (shape (NREF,)) with the reference of ``kind`` at time ``t`` [s].

    Parameters
    ----------
    kind : int
        :class:`RefKind` code.
    rp : ndarray
        Packed parameter vector of that kind.
    t : float
        Time [s].
    out : ndarray, shape (NREF,)
        Output, layout ``REF_*`` (NED, SI).
    """
    _clear(out)
    if kind == _STEPS:
        _eval_steps(rp, t, out)
    elif kind == _POLY:
        _eval_poly(rp, t, out)
    else:
        _eval_harmonic(rp, t, out)


def kind_evaluator(kind: RefKind):
    """The compiled evaluator ``evaluate(params, t, out)`` of one reference kind: :func:`reference_eval`
    with the kind fixed (``out`` cleared first, the same operations)."""
    return _EVALUATORS[RefKind(kind)]


@njit(cache=True, error_model="numpy")
def _steps_at(rp: np.ndarray, t: float, out: np.ndarray) -> None:
    _clear(out)
    _eval_steps(rp, t, out)


@njit(cache=True, error_model="numpy")
def _poly_at(rp: np.ndarray, t: float, out: np.ndarray) -> None:
    _clear(out)
    _eval_poly(rp, t, out)


@njit(cache=True, error_model="numpy")
def _harmonic_at(rp: np.ndarray, t: float, out: np.ndarray) -> None:
    _clear(out)
    _eval_harmonic(rp, t, out)


_EVALUATORS = {RefKind.STEPS: _steps_at, RefKind.POLY: _poly_at, RefKind.HARMONIC: _harmonic_at}


def _sampler(evaluate):
    """Rows ``out[i]`` = ``evaluate(params, t[i])``, compiled (one compiled call for a whole table:
    one Python call per row cost ~1 us each, 2 ms of a 10 s flight's 11.7 ms ``simulate``)."""
    def sample_rows(params: np.ndarray, t: np.ndarray, out: np.ndarray) -> None:
        for i in range(t.shape[0]):
            evaluate(params, t[i], out[i])
    return njit(cache=True, error_model="numpy")(sample_rows)


_SAMPLERS = {kind: _sampler(f) for kind, f in _EVALUATORS.items()}


def kind_sampler(kind: RefKind):
    """The compiled ``sample_rows(params, t, out)`` of one reference kind: row ``i`` of ``out``
    (len(t), NREF) is :func:`kind_evaluator`'s value at ``t[i]``."""
    return _SAMPLERS[RefKind(kind)]
