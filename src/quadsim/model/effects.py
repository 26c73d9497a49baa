r"""Physics beyond the papers: the force laws of the optional effects and their packed form.

Each effect is a scenario switch, off by default (docs/physics.md lists them with their equations
and sources). The equations of motion themselves stay in :mod:`quadsim.model.dynamics`
(:func:`~quadsim.model.dynamics.effects_rhs` adds the forces and torques computed here as the
spec's :math:`\mathbf f_e`, :math:`\boldsymbol\tau_e`); this module holds the small pure laws:

* first-order motors with spin-up / spin-down time constants, speed and slew limits;
* wind (constant, steps, 1-cosine gusts, a sampled Dryden turbulence table);
* quadratic body drag and rotor drag on the air-relative velocity;
* a ground plane: spring-damper normal force with regularised Coulomb friction, ground effect;
* changing mass and inertia (payload drops, a constant flow), P000 ``paper000`` option;
* rotor faults (loss of a fraction of thrust and torque from a time on).

Packed form for the compiled kernels (layout named once, ``EP_*``): a parameter vector ``EP``
plus small tables (``WIND_EV``, ``TURB``, ``DROPS``, ``FAULTS``) bundled in :class:`Effects`; the
kernels read them as the named tuple :class:`EffectsArrays` (:meth:`Effects.arrays`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

# ---------------------------------------------------------------------------------------------
# Packed effect-parameter vector EP (one place)
EP_MOTOR = 0  # 1: rotor speeds are states with first-order dynamics
EP_TAU_UP = 1  # s, spin-up time constant
EP_TAU_DOWN = 2  # s, spin-down time constant
EP_W_MIN = 3  # rad/s, motor speed limits (commands are clipped into them)
EP_W_MAX = 4  # rad/s
EP_SLEW = 5  # rad/s^2, |d omega/dt| limit (inf: none)
EP_JR = 6  # kg m^2, rotor inertia J_r (0: no gyroscopic / acceleration torques)
EP_QDRAG = slice(7, 10)  # N s^2/m^2, quadratic body drag coefficients (body axes)
EP_RDRAG = slice(10, 13)  # kg/rad, rotor drag coefficients K (body axes), f = -K (sum omega) v_air
EP_WIND = slice(13, 16)  # m/s, constant wind, world NED
EP_TURB_DT = 16  # s, sample time of the turbulence table (0: none)
EP_GROUND = 17  # 1: ground plane on
EP_GROUND_Z = 18  # m, ground plane z (NED, down positive)
EP_GK = 19  # N/m, contact stiffness
EP_GC = 20  # N s/m, contact damping
EP_MU = 21  # 1, Coulomb friction coefficient
EP_VEPS = 22  # m/s, friction regularisation speed
EP_GE = 23  # 1: ground effect on
EP_RR = 24  # m, rotor radius (ground effect)
EP_MASS = 25  # 0: constant mass, 1: changing mass (default model), 2: paper000 (P000 eqs. 7-8)
EP_FLOW = 26  # kg/s, mass flow out (>= 0)
EP_FLOW_T0 = 27  # s, flow start
EP_FLOW_T1 = 28  # s, flow stop
EP_JFLOW = slice(29, 32)  # kg m^2/s, decrease rate of the principal moments during the flow
EP_UREL = slice(32, 35)  # m/s, ejection velocity of the flow relative to the body (body axes)
# rotor aerodynamics in translational flight (quadsim.model.rotor_aero), per rotor:
EP_IDRAG = 35  # kg/rad, induced drag at the hub, F_i = -c_D w_i v_h,i
EP_FLAP = 36  # N m/((m/s)(rad/s)), longitudinal flapping moment c_beta w_i (v_h,i x n_i)
EP_FLAP_LAT = 37  # N m/((m/s)(rad/s)), lateral flapping moment c_beta,lat s_i w_i v_h,i
EP_SIZE = 38

#: Ground effect is evaluated no closer than this many rotor radii above the ground (the
#: Cheeseman-Bennett factor 1/(1-(R/4h)^2) reaches 4/3 there and is singular at h = R/4).
GE_MIN_HEIGHT_RADII = 0.5

WIND_STEP, WIND_GUST = 0, 1  # WIND_EV row kinds
MASS_CONSTANT, MASS_CHANGING, MASS_PAPER000 = 0, 1, 2  # EP[EP_MASS] codes


@njit(cache=True)
def motor_rate(w: float, w_c: float, EP: np.ndarray) -> float:
    r"""First-order motor: :math:`\dot\omega=(\omega_c-\omega)/\tau`, spec 5.3, with limits.

    :math:`\omega_c` is clipped into :math:`[\omega_{\min},\omega_{\max}]`; :math:`\tau` is the spin-up
    constant when :math:`\omega_c>\omega`, else the spin-down one; :math:`|\dot\omega|` is limited to
    the slew rate.

    Parameters
    ----------
    w, w_c : float
        Rotor speed and commanded speed [rad/s].
    EP : ndarray, shape (EP_SIZE,)
        Packed effect parameters.

    Returns
    -------
    float
        :math:`\dot\omega` [rad/s^2].
    """
    wc = min(max(w_c, EP[EP_W_MIN]), EP[EP_W_MAX])
    tau = EP[EP_TAU_UP] if wc > w else EP[EP_TAU_DOWN]
    d = (wc - w) / tau
    s = EP[EP_SLEW]
    if d > s:
        d = s
    elif d < -s:
        d = -s
    return d


@njit(cache=True)
def wind_at(t: float, EP: np.ndarray, WIND_EV: np.ndarray, TURB: np.ndarray) -> tuple:
    r"""Wind velocity :math:`\mathbf w_W(t)` [m/s], world NED.

    Constant part, plus each step row (kind 0: :math:`\Delta\mathbf w` from ``t0`` on), plus each
    1-cosine gust row (kind 1: :math:`\tfrac12\mathbf A(1-\cos(2\pi(t-t_0)/d))` for
    :math:`t_0\le t\le t_0+d`, MIL-F-8785C section 3.7.5 discrete gust), plus the turbulence table
    (rows at multiples of ``EP[EP_TURB_DT]``, linearly interpolated, last row held).
    """
    wx, wy, wz = EP[EP_WIND.start], EP[EP_WIND.start + 1], EP[EP_WIND.start + 2]
    for k in range(WIND_EV.shape[0]):
        t0 = WIND_EV[k, 1]
        if t < t0:
            continue
        if WIND_EV[k, 0] == WIND_STEP:
            f = 1.0
        else:
            d = WIND_EV[k, 2]
            if t > t0 + d:
                continue
            f = 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - t0) / d))
        wx += f * WIND_EV[k, 3]
        wy += f * WIND_EV[k, 4]
        wz += f * WIND_EV[k, 5]
    dt = EP[EP_TURB_DT]
    if dt > 0.0 and TURB.shape[0] > 0:
        s = t / dt
        j = int(math.floor(s))
        if j >= TURB.shape[0] - 1:
            j, a = TURB.shape[0] - 1, 0.0
        elif j < 0:
            j, a = 0, 0.0
        else:
            a = s - j
        j1 = min(j + 1, TURB.shape[0] - 1)
        wx += TURB[j, 0] + a * (TURB[j1, 0] - TURB[j, 0])
        wy += TURB[j, 1] + a * (TURB[j1, 1] - TURB[j, 1])
        wz += TURB[j, 2] + a * (TURB[j1, 2] - TURB[j, 2])
    return wx, wy, wz


@njit(cache=True)
def mass_at(t: float, EP: np.ndarray, DROPS: np.ndarray) -> tuple:
    r"""Shed mass and inertia at ``t`` and their rates (P000 / spec 5.2).

    Payload drops (rows ``[time, dm, dJx, dJy, dJz]``) are steps; the flow sheds ``EP_FLOW`` kg/s
    and ``EP_JFLOW`` kg m^2/s between ``EP_FLOW_T0`` and ``EP_FLOW_T1``.

    Returns
    -------
    tuple
        (dm [kg], dJx, dJy, dJz [kg m^2] shed so far, m_dot [kg/s] (<= 0), Jx_dot, Jy_dot, Jz_dot).
    """
    dm, j0, j1, j2 = 0.0, 0.0, 0.0, 0.0
    for k in range(DROPS.shape[0]):
        if t >= DROPS[k, 0]:
            dm += DROPS[k, 1]
            j0 += DROPS[k, 2]
            j1 += DROPS[k, 3]
            j2 += DROPS[k, 4]
    t0, t1, rate = EP[EP_FLOW_T0], EP[EP_FLOW_T1], EP[EP_FLOW]
    m_dot, jd0, jd1, jd2 = 0.0, 0.0, 0.0, 0.0
    if rate > 0.0 or EP[EP_JFLOW.start] > 0.0 or EP[EP_JFLOW.start + 1] > 0.0 or EP[EP_JFLOW.start + 2] > 0.0:
        span = min(max(t - t0, 0.0), t1 - t0)
        dm += rate * span
        j0 += EP[EP_JFLOW.start] * span
        j1 += EP[EP_JFLOW.start + 1] * span
        j2 += EP[EP_JFLOW.start + 2] * span
        if t0 <= t < t1:
            m_dot = -rate
            jd0, jd1, jd2 = -EP[EP_JFLOW.start], -EP[EP_JFLOW.start + 1], -EP[EP_JFLOW.start + 2]
    return dm, j0, j1, j2, m_dot, jd0, jd1, jd2


@njit(cache=True)
def fault_factor(t: float, FAULTS: np.ndarray, rotor: int) -> float:
    """Efficiency of ``rotor`` (0-based) at ``t``: the latest fault row ``[time, rotor, efficiency]``
    with time <= t (rows sorted by time), else 1."""
    e = 1.0
    for k in range(FAULTS.shape[0]):
        if FAULTS[k, 0] <= t and int(FAULTS[k, 1]) == rotor:
            e = FAULTS[k, 2]
    return e


@njit(cache=True)
def ground_effect_factor(h: float, radius: float) -> float:
    r"""Cheeseman-Bennett ground effect :math:`T/T_\infty = 1/(1-(R/4h)^2)` for a rotor at height h.

    I. C. Cheeseman and W. E. Bennett, "The effect of the ground on a helicopter rotor in forward
    flight", ARC R&M 3021, 1955 (hover case). ``h`` is clamped to at least
    :data:`GE_MIN_HEIGHT_RADII` rotor radii.
    """
    hh = max(h, GE_MIN_HEIGHT_RADII * radius)
    a = radius / (4.0 * hh)
    return 1.0 / (1.0 - a * a)


@njit(cache=True)
def ground_force_W(z: float, vx: float, vy: float, vz: float, EP: np.ndarray) -> tuple:
    r"""Contact force of the ground plane on the vehicle, world NED [N] (point contact at the CoM).

    With penetration :math:`\delta = z - z_g > 0` (NED: below the plane):
    :math:`N=\max(0,\,k\delta + c\,\dot z)` upward, and regularised Coulomb friction
    :math:`\mathbf F_t=-\mu N\,\mathbf v_t/\max(|\mathbf v_t|, v_\epsilon)` on the horizontal velocity
    (a compliant penalty contact, e.g. Hunt & Crossley 1975 / Drake's point contact).
    """
    d = z - EP[EP_GROUND_Z]
    if d <= 0.0:
        return 0.0, 0.0, 0.0
    n = EP[EP_GK] * d + EP[EP_GC] * vz
    if n <= 0.0:
        return 0.0, 0.0, 0.0
    vh = math.sqrt(vx * vx + vy * vy)
    f = EP[EP_MU] * n / max(vh, EP[EP_VEPS])
    return -f * vx, -f * vy, -n


class EffectsArrays(NamedTuple):
    """The packed effects as the compiled kernels read them (:meth:`Effects.arrays`)."""

    EP: np.ndarray  # (EP_SIZE,) parameters, layout EP_* above
    WIND_EV: np.ndarray  # (K, 6) wind events [kind, t0, duration, ax, ay, az]
    TURB: np.ndarray  # (M, 3) sampled turbulence, world NED [m/s]
    DROPS: np.ndarray  # (K, 5) payload drops [time, dm, dJx, dJy, dJz]
    FAULTS: np.ndarray  # (K, 3) rotor faults [time, rotor (0-based), efficiency]


@dataclass(frozen=True, kw_only=True)
class Effects:
    """The optional effects of one run in packed form (NED/FRD, SI); :meth:`off` turns all off.

    ``motor_states`` adds one state per rotor (speed [rad/s]) after the rigid-body states;
    ``on`` tells the loops to use the effects plant (:func:`quadsim.model.dynamics.effects_rhs`).
    ``initial_speeds`` are the motor states at t = 0 (None: the command at t = 0).
    """

    EP: np.ndarray = field(repr=False)
    WIND_EV: np.ndarray = field(repr=False)  # (K, 6) [kind, t0, duration, ax, ay, az]
    TURB: np.ndarray = field(repr=False)  # (M, 3) sampled turbulence, world NED [m/s]
    DROPS: np.ndarray = field(repr=False)  # (K, 5) [time, dm, dJx, dJy, dJz]
    FAULTS: np.ndarray = field(repr=False)  # (K, 3) [time, rotor (0-based), efficiency]
    on: bool = False
    initial_speeds: np.ndarray | None = field(default=None, repr=False)
    labels: tuple[str, ...] = ()  # which effects are on (for docs, errors and summaries)

    @property
    def motor_states(self) -> bool:
        """True if the rotor speeds are states (first-order motor dynamics)."""
        return bool(self.EP[EP_MOTOR] > 0)

    def arrays(self) -> EffectsArrays:
        """The kernel input of these effects: :class:`EffectsArrays` (EP, WIND_EV, TURB, DROPS, FAULTS)."""
        return EffectsArrays(self.EP, self.WIND_EV, self.TURB, self.DROPS, self.FAULTS)

    @staticmethod
    def off() -> Effects:
        """Every effect off (the papers' model)."""
        EP = np.zeros(EP_SIZE)
        EP[EP_TAU_UP] = EP[EP_TAU_DOWN] = 1.0
        EP[EP_W_MAX] = EP[EP_SLEW] = np.inf
        EP[EP_FLOW_T1] = 0.0
        return Effects(EP=EP, WIND_EV=np.zeros((0, 6)), TURB=np.zeros((0, 3)), DROPS=np.zeros((0, 5)),
                       FAULTS=np.zeros((0, 3)), on=False)


# ---------------------------------------------------------------------------------------------
# Stacked over a batch of runs

#: The tables of :class:`EffectsArrays` whose row counts may differ from run to run, in the column
#: order of the row counts of :func:`stack_effects`.
EFFECT_TABLES = ("WIND_EV", "TURB", "DROPS", "FAULTS")


def stack_effects(fxs: Sequence[EffectsArrays]) -> tuple[EffectsArrays, np.ndarray]:
    """The effects of N runs stacked over a batch, and each run's table sizes.

    Returns an :class:`EffectsArrays` with ``EP`` (N, EP_SIZE) and each table of
    :data:`EFFECT_TABLES` (N, K_max, width), zero-padded after a run's own rows, and the row counts
    (N, 4) int64 in :data:`EFFECT_TABLES` order. :func:`effects_row` hands run ``i`` its own rows
    only, so the padding never enters its arithmetic.
    """
    EP = np.stack([f.EP for f in fxs])
    rows = np.array([[getattr(f, k).shape[0] for k in EFFECT_TABLES] for f in fxs], dtype=np.int64).reshape(-1, 4)
    tables = []
    for j, k in enumerate(EFFECT_TABLES):
        T = np.zeros((len(fxs), int(rows[:, j].max(initial=0)), getattr(fxs[0], k).shape[1]))
        for i, f in enumerate(fxs):
            T[i, : rows[i, j]] = getattr(f, k)
        tables.append(T)
    return EffectsArrays(EP, *tables), rows


@njit(cache=True)
def effects_row(fx, rows: np.ndarray, i: int) -> EffectsArrays:
    """Run ``i`` of stacked effects (:func:`stack_effects`): its parameters and its own table rows."""
    return EffectsArrays(fx.EP[i], fx.WIND_EV[i, : rows[i, 0]], fx.TURB[i, : rows[i, 1]], fx.DROPS[i, : rows[i, 2]],
                         fx.FAULTS[i, : rows[i, 3]])
