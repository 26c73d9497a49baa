r"""Compiled kernels of the steppable simulator: one control period of N vehicles per call.

:func:`step_plain` / :func:`step_plain_batch` advance the papers' plant, :func:`step_effects` /
:func:`step_effects_batch` the plant with the optional effects (motors, drag, wind, faults, ground);
the ``_batch`` forms run in parallel (``numba.prange``), the plain forms one after the other, and
both call the same per-block or per-vehicle function, so a batch of N equals N single vehicles to
the bit.

**The papers' plant** runs structure-of-arrays, as the open-loop batch
(:mod:`quadsim.integrate.batch`): the vehicles are taken in blocks of
:data:`~quadsim.integrate.batch.BLOCK`, each block's states gathered into a (component, vehicle)
array, and each physics step is that module's block Runge-Kutta step (the one
:func:`~quadsim.integrate.rk.rk_stepper` step over the scalar core
:func:`~quadsim.model.dynamics.quaternion_rhs` / :func:`~quadsim.model.dynamics.euler_rhs`),
vectorised across the vehicles of the block, under each vehicle's held body wrench
(:func:`~quadsim.model.dynamics.body_wrench` of its rotor speeds). Each vehicle keeps its own step
length :math:`h = (k+1)\,dt - k\,dt` (:func:`_stage_state_columns`, :func:`_rk4_update_columns`:
the elementwise stage sums with one step length per column; a block whose vehicles share the
step takes the scalar one), and after the step the state is
finished per vehicle by :func:`quadsim.integrate.fixed.finish_step` (renormalise, check), so
every vehicle gets, to the bit, the numbers of :func:`quadsim.sim.closedloop.held_step` (one
vehicle, 1-D state): the same operations on the same values. **The plant with the optional
effects** runs one vehicle at a time through :func:`~quadsim.sim.closedloop.effects_held_step`.
The simulator never restates the equations of motion.

**Actions** (:class:`ActionMode`, one row of 4 or N numbers per vehicle, NED/FRD, SI):

====================  =========================================  ===============================
mode                  action row                                  rotor speeds from
====================  =========================================  ===============================
``ROTOR_SPEED``       :math:`\omega_1..\omega_N` [rad/s]          clipped to the limits
``ROTOR_THRUST``      :math:`T_1..T_N` [N]                        :math:`\omega_i^2=T_i/k_{F,i}`, clipped
``CTBR``              :math:`T` [N], :math:`p,q,r` [rad/s] (FRD)  rate loop + allocation
``CT_ATTITUDE``       :math:`T` [N], roll, pitch, yaw [rad] (ZYX)  attitude loop + allocation
``VELOCITY``          :math:`v_N, v_E, v_D` [m/s], yaw [rad]      geometric controller + allocation
``POSITION``          :math:`x, y, z` [m] (NED), yaw [rad]        geometric controller + allocation
====================  =========================================  ===============================

The rotor modes hold the command for the whole control period (zero-order hold). The other
modes run their inner loop every ``inner_every`` physics steps inside the period, from the
geometric controller's gains (:mod:`quadsim.control.geometric`, Lee, Leok & McClamroch 2010):

* **rate loop** (CTBR): :math:`\boldsymbol\alpha = -k_\omega(\boldsymbol\omega - \boldsymbol\omega_{cmd})`,
  :math:`\boldsymbol\tau = J\boldsymbol\alpha + \boldsymbol\omega\times J\boldsymbol\omega`
  (:func:`quadsim.control._math.body_torque`): the geometric law with :math:`\mathbf e_R = 0`;
* **attitude loop** (CT_ATTITUDE): :math:`\mathbf e_R = 2\,\mathrm{sgn}(q_{e,0})\mathbf q_{e,1:3}`,
  :math:`\mathbf q_e=\mathbf q_c^{-1}\otimes\mathbf q`, :math:`\boldsymbol\alpha = -k_R\mathbf e_R - k_\omega\boldsymbol\omega`
  (the geometric law's quaternion attitude error with :math:`\boldsymbol\omega_c = 0`);
* **velocity / position**: :func:`quadsim.control.geometric.geometric_step` itself, on a
  reference whose position is the current position (velocity mode, so :math:`\mathbf e_x = 0`)
  or the set point (position mode), velocity the set point (velocity mode) or zero.

The wrench goes through the allocation with saturation (:func:`quadsim.control.allocation.allocate_scheme`).
The thrust is clamped to the controller's [T_min, T_max].
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from quadsim.control._math import body_torque, clamp, quat_conj_mul
from quadsim.control.allocation import AllocationInputs, allocate_scheme
from quadsim.control.geometric import GE_KR, GE_KW, geometric_step
from quadsim.control.layout import CS_SAT, G_J, G_TMAX, G_TMIN
from quadsim.integrate.batch import BLOCK, _rk_step_block
from quadsim.integrate.fixed import finish_step
from quadsim.integrate.rk import rk4_update, stage_state
from quadsim.integrate.status import RunStatus
from quadsim.model.dynamics import EffectsWork, body_wrench
from quadsim.model.inputs import InputKind
from quadsim.model.plant import Command, EffectsPlant, Plant, Rotors
from quadsim.model.rotation import quat_from_euler
from quadsim.model.state import NX_QUAT
from quadsim.sim.closedloop import effects_held_step, measured_state
from quadsim.traj.flat import NREF, REF_POS, REF_VEL, REF_YAW

_COMPLETED = int(RunStatus.COMPLETED)
_SPEED_ROWS = int(InputKind.ROTOR_SPEED)


class ActionMode(IntEnum):
    """What an action row means (module docstring)."""

    ROTOR_SPEED = 0
    ROTOR_THRUST = 1
    CTBR = 2
    CT_ATTITUDE = 3
    VELOCITY = 4
    POSITION = 5


_THRUST, _CTBR, _ATT, _VEL, _POS = 1, 2, 3, 4, 5


class StepPlants(NamedTuple):
    """The simulated vehicles, stacked (row i: vehicle i)."""

    model: int  # AttitudeModel code
    PV: np.ndarray  # (N, PV_SIZE) packed parameters
    MIX: np.ndarray  # (N, 4, n_rot) mixers
    k_F: np.ndarray  # (N, n_rot) thrust coefficients [N/(rad/s)^2]
    spin: np.ndarray  # (N, n_rot) spin directions (effects plant)
    E: np.ndarray  # (N, 6, n_rot) full effectiveness (effects plant)
    p_B: np.ndarray  # (N, n_rot, 3) rotor positions [m], FRD (effects plant)
    axis_B: np.ndarray  # (N, n_rot, 3) unit thrust axes, FRD (effects plant: rotor aerodynamics)


class StepControl(NamedTuple):
    """The inner loops' inputs, shared by all vehicles (what the controller believes: nominal)."""

    gains: np.ndarray  # geometric gain vector (quadsim.control.geometric GE_*)
    alloc: object  # quadsim.control.allocation.AllocationInputs (nominal mixer inverse, limits)


class StepState(NamedTuple):
    """What changes from step to step (row i: vehicle i); all written by the kernels."""

    X: np.ndarray  # (N, nx) plant states (NED/FRD, quadsim.model.state; motor speeds after them)
    STEP: np.ndarray  # (N,) physics steps since the vehicle's reset (time = STEP * dt)
    CS: np.ndarray  # (N, CS_SIZE) controller states
    W2: np.ndarray  # (N, n_rot) held squared rotor speed commands [(rad/s)^2]
    STATUS: np.ndarray  # (N,) RunStatus code; a vehicle that is not COMPLETED no longer moves


class Scratch(NamedTuple):
    """Per-vehicle work arrays, allocated once (row i: vehicle i)."""

    XN: np.ndarray  # (N, nx) next state
    K: np.ndarray  # (N, 4, nx) stage derivatives
    XS: np.ndarray  # (N, nx) stage state
    XM: np.ndarray  # (N, 13) measured quaternion-form state
    R: np.ndarray  # (N, NREF) reference of the set-point modes
    WR: np.ndarray  # (N, 4) commanded wrench
    Q: np.ndarray  # (N, 2, 4) quaternion scratch
    ALPHA: np.ndarray  # (N, 3) wanted angular acceleration of the rate and attitude loops [rad/s^2]
    CMD: np.ndarray  # (N, 1, n_rot) held speed table (effects plant)
    PVW: np.ndarray  # (N, PV_SIZE) effects work: parameters at t
    RW: np.ndarray  # (N, 3, n_rot) effects work: per-rotor scratch
    LX: np.ndarray  # (N, n_sub, nx) sub-step log (sensors): the state at the start of each physics step
    LW: np.ndarray  # (N, n_sub, n_rot) sub-step log: the squared rotor speeds held over it; (N, 0, .): off


def scratch(n: int, nx: int, n_rot: int, pv_size: int, log_steps: int = 0) -> Scratch:
    """Fresh :class:`Scratch` for ``n`` vehicles, logging ``log_steps`` physics steps per call (0: no log)."""
    return Scratch(np.empty((n, nx)), np.empty((n, 4, nx)), np.empty((n, nx)),
                   np.empty((n, NX_QUAT)), np.zeros((n, NREF)), np.empty((n, 4)), np.empty((n, 2, 4)),
                   np.empty((n, 3)), np.zeros((n, 1, n_rot)), np.empty((n, pv_size)), np.empty((n, 3, n_rot)),
                   np.zeros((n, log_steps, nx)), np.zeros((n, log_steps, n_rot)))


@njit(cache=True, error_model="numpy")
def log_substep(LX: np.ndarray, LW: np.ndarray, i: int, s: int, x: np.ndarray, w2: np.ndarray) -> None:
    """Sub-step ``s`` of vehicle ``i`` into the log (:class:`Scratch` ``LX``, ``LW``; the callers
    call it only when the log is on, ``LX.shape[1] > 0``, so a run without it makes no views)."""
    for c in range(x.shape[0]):
        LX[i, s, c] = x[c]
    for c in range(w2.shape[0]):
        LW[i, s, c] = w2[c]


@njit(cache=True, error_model="numpy")
def rotor_command(mode: int, a: np.ndarray, k_F: np.ndarray, alloc, w2: np.ndarray) -> None:
    """Squared rotor speeds of a rotor-speed [rad/s] or rotor-thrust [N] action, inside the limits."""
    for k in range(w2.shape[0]):
        if mode == _THRUST:
            v = a[k] / k_F[k]
        else:
            s = max(a[k], 0.0)
            v = s * s
        w2[k] = min(max(v, alloc.w2_min[k]), alloc.w2_max[k])


@njit(cache=True, error_model="numpy")
def inner_loop(mode: int, model: int, t: float, x: np.ndarray, a: np.ndarray, ctl, cs: np.ndarray,
               xm: np.ndarray, r: np.ndarray, wrench: np.ndarray, q: np.ndarray, alpha: np.ndarray,
               w2: np.ndarray) -> None:
    """One inner-loop update of a closed-loop action mode (module docstring) into ``w2``
    (``xm``, ``r``, ``wrench``, ``q``, ``alpha`` scratch rows of :class:`Scratch`)."""
    g = ctl.gains
    measured_state(model, x, xm)
    w = xm[10:13]
    if mode == _CTBR or mode == _ATT:
        if mode == _CTBR:
            for k in range(3):
                alpha[k] = -g[GE_KW.start + k] * (w[k] - a[1 + k])
        else:
            quat_from_euler(a[1:4], q[0])
            quat_conj_mul(q[0], xm[6:10], q[1])
            sgn = 1.0 if q[1, 0] >= 0.0 else -1.0
            for k in range(3):
                alpha[k] = -g[GE_KR.start + k] * 2.0 * sgn * q[1, 1 + k] - g[GE_KW.start + k] * w[k]
        wrench[0] = clamp(a[0], g[G_TMIN], g[G_TMAX])
        body_torque(g[G_J], alpha, w, wrench)
    else:
        for k in range(r.shape[0]):
            r[k] = 0.0
        for k in range(3):
            if mode == _VEL:
                r[REF_POS.start + k] = xm[k]
                r[REF_VEL.start + k] = a[k]
            else:
                r[REF_POS.start + k] = a[k]
        r[REF_YAW] = a[3]
        geometric_step(t, xm, r, g, cs, wrench)
    cs[CS_SAT] = float(allocate_scheme(ctl.alloc, wrench, w2))


def vehicle_advance(plant_step):
    """The compiled advance of one vehicle by ``n_sub`` physics steps of ``plant_step``
    (``(ctx, stages, t, h, x, w2, x_out) -> status``); compiled into each kernel that calls it."""

    @njit(error_model="numpy")
    def advance(i: int, ctx, mode: int, model: int, stages: int, dt: float, n_sub: int, inner_every: int,
                k_F: np.ndarray, ctl, A: np.ndarray, st, sc) -> None:
        if st.STATUS[i] != _COMPLETED:
            return
        x, xn, w2 = st.X[i], sc.XN[i], st.W2[i]
        a = A[i]
        closed = mode >= _CTBR
        logging = sc.LX.shape[1] > 0
        if not closed:
            rotor_command(mode, a, k_F, ctl.alloc, w2)
        for s in range(n_sub):
            k = st.STEP[i]
            t = k * dt
            if closed and s % inner_every == 0:
                inner_loop(mode, model, t, x, a, ctl, st.CS[i], sc.XM[i], sc.R[i], sc.WR[i], sc.Q[i], sc.ALPHA[i], w2)
            if logging:
                log_substep(sc.LX, sc.LW, i, s, x, w2)
            h = (k + 1) * dt - t  # the step of the grid 0, dt, 2 dt, ... (quadsim.assemble.plant.time_grid)
            status = plant_step(ctx, stages, t, h, x, w2, xn)
            if status != _COMPLETED:
                st.STATUS[i] = status
                return
            for j in range(x.shape[0]):
                x[j] = xn[j]
            st.STEP[i] = k + 1

    return advance


advance_effects = vehicle_advance(effects_held_step)


# ---------------------------------------------------------------------------------------------
# The papers' plant, structure-of-arrays (module docstring)


@overload(stage_state, inline="always")
def _stage_state_columns(out, x, a, k):
    """:func:`quadsim.integrate.rk.stage_state` with one step factor per vehicle column:
    ``out[c, j] = x[c, j] + a[j] k[c, j]`` (``a`` (nb,); the scalar-factor forms are rk's own)."""
    if isinstance(a, types.Array) and out.ndim == 2:
        def impl(out, x, a, k):
            for c in range(out.shape[0]):
                for j in range(out.shape[1]):
                    out[c, j] = x[c, j] + a[j] * k[c, j]
        return impl
    return None


@overload(rk4_update, inline="always")
def _rk4_update_columns(out, x, h6, K):
    """:func:`quadsim.integrate.rk.rk4_update` with one ``h/6`` per vehicle column (``h6`` (nb,))."""
    if isinstance(h6, types.Array) and out.ndim == 2:
        def impl(out, x, h6, K):
            for c in range(out.shape[0]):
                for j in range(out.shape[1]):
                    out[c, j] = x[c, j] + h6[j] * (K[0, c, j] + 2.0 * K[1, c, j] + 2.0 * K[2, c, j] + K[3, c, j])
        return impl
    return None


@njit(cache=True, error_model="numpy")
def plain_block(b: int, model: int, PV: np.ndarray, MIX: np.ndarray, k_F: np.ndarray, gains: np.ndarray,
                scheme: int, P_alloc: np.ndarray, w2_min: np.ndarray, w2_max: np.ndarray, mode: int, stages: int,
                dt: float, n_sub: int, inner_every: int, A: np.ndarray, X: np.ndarray, STEP: np.ndarray,
                CS: np.ndarray, W2: np.ndarray, STATUS: np.ndarray, XM: np.ndarray, R: np.ndarray, WR: np.ndarray,
                Q: np.ndarray, ALPHA: np.ndarray, LX: np.ndarray, LW: np.ndarray) -> None:
    """One control period of block ``b`` (vehicles ``b BLOCK`` ..) of the papers' plant (module docstring).

    Arguments: the fields of :class:`StepPlants` (``PV``, ``MIX``, ``k_F``), of :class:`StepControl`
    (``gains`` and the :class:`~quadsim.control.allocation.AllocationInputs` fields), the step
    settings of :func:`step_plain`, the actions ``A``, the fields of :class:`StepState` (updated)
    and the inner loops' scratch rows and the sub-step log of :class:`Scratch`.
    """
    n, nx = X.shape
    i0 = b * BLOCK
    nb = min(BLOCK, n - i0)
    npv = PV.shape[1]
    ctl = StepControl(gains, AllocationInputs(scheme, P_alloc, w2_min, w2_max))
    x = np.empty((nx, nb))  # (component, vehicle), as quadsim.integrate.batch
    xn = np.empty((nx, nb))
    xs = np.empty((nx, nb))
    K = np.empty((4, nx, nb))
    Pb = np.empty((npv, nb))
    Wb = np.zeros((4, nb))  # held body wrench (T, tau_B) per vehicle [N, N m]
    T = np.empty(nb)  # time of the step [s]
    H = np.empty(nb)  # step length [s]
    wrench = np.empty(4)
    alive = np.empty(nb, dtype=np.bool_)
    closed = mode >= _CTBR
    logging = LX.shape[1] > 0
    for j in range(nb):
        i = i0 + j
        alive[j] = STATUS[i] == _COMPLETED
        for c in range(nx):
            x[c, j] = X[i, c]
        for c in range(npv):
            Pb[c, j] = PV[i, c]
        if alive[j] and not closed:
            rotor_command(mode, A[i], k_F[i], ctl.alloc, W2[i])
            body_wrench(W2[i], MIX[i], wrench)
            for c in range(4):
                Wb[c, j] = wrench[c]
    for s in range(n_sub):
        for j in range(nb):
            i = i0 + j
            k = STEP[i]
            t = k * dt
            T[j] = t
            H[j] = (k + 1) * dt - t  # the step of the grid 0, dt, 2 dt, ... (quadsim.assemble.plant.time_grid)
            if closed and alive[j] and s % inner_every == 0:
                inner_loop(mode, model, t, x[:, j], A[i], ctl, CS[i], XM[i], R[i], WR[i], Q[i], ALPHA[i], W2[i])
                body_wrench(W2[i], MIX[i], wrench)
                for c in range(4):
                    Wb[c, j] = wrench[c]
            if logging and alive[j]:
                log_substep(LX, LW, i, s, x[:, j], W2[i])
        uniform = True  # one step length for the whole block (no resets in between): the scalar step
        for j in range(1, nb):
            uniform = uniform and H[j] == H[0]
        if uniform:
            _rk_step_block(stages, (model, Wb, Pb, 0), T[0], H[0], x, K, xs, xn)
        else:
            _rk_step_block(stages, (model, Wb, Pb, 0), T, H, x, K, xs, xn)
        for j in range(nb):
            if alive[j]:
                status = finish_step(model, xn[:, j])
                if status != _COMPLETED:
                    STATUS[i0 + j] = status
                    alive[j] = False
                else:
                    STEP[i0 + j] += 1
        for c in range(nx):
            for j in range(nb):
                if alive[j]:
                    x[c, j] = xn[c, j]
    for j in range(nb):
        for c in range(nx):
            X[i0 + j, c] = x[c, j]


@njit(cache=True, error_model="numpy")
def step_plain(model, PV, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub, inner_every,
               A, X, STEP, CS, W2, STATUS, XM, R, WR, Q, ALPHA, LX, LW) -> None:
    """One control period of every vehicle, the papers' plant, one block after the other.

    Flat arguments (a compiled call unpacks arrays far faster than named tuples of them): the
    AttitudeModel code ``model``, then as :func:`plain_block`; ``mode`` :class:`ActionMode` code,
    ``stages`` :func:`~quadsim.integrate.rk.kernel_stages`, ``dt`` the physics step [s], ``n_sub``
    physics steps per call, ``inner_every`` physics steps per inner-loop update, ``A`` (N, 4 or
    n_rot) actions.
    """
    for b in range((X.shape[0] + BLOCK - 1) // BLOCK):
        plain_block(b, model, PV, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub,
                    inner_every, A, X, STEP, CS, W2, STATUS, XM, R, WR, Q, ALPHA, LX, LW)


@njit(cache=True, parallel=True, error_model="numpy")
def step_plain_batch(model, PV, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub,
                     inner_every, A, X, STEP, CS, W2, STATUS, XM, R, WR, Q, ALPHA, LX, LW) -> None:
    """:func:`step_plain` with the blocks in parallel (``prange``)."""
    for b in prange((X.shape[0] + BLOCK - 1) // BLOCK):
        plain_block(b, model, PV, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub,
                    inner_every, A, X, STEP, CS, W2, STATUS, XM, R, WR, Q, ALPHA, LX, LW)


@njit(cache=True)
def _effects_vehicle(i, plants, fx, ctl, mode, stages, dt, n_sub, inner_every, A, st, sc) -> None:
    plant = EffectsPlant(Plant(plants.model, plants.PV[i].reshape((plants.PV.shape[1], 1)), plants.MIX[i]),
                         Rotors(plants.k_F[i], plants.spin[i], plants.E[i], plants.p_B[i], plants.axis_B[i]), fx)
    ctx = (plant, Command(np.zeros(1), sc.CMD[i], _SPEED_ROWS), EffectsWork(sc.PVW[i], sc.RW[i]), sc.K[i], sc.XS[i])
    advance_effects(i, ctx, mode, plants.model, stages, dt, n_sub, inner_every, plants.k_F[i], ctl, A, st, sc)


@njit(cache=True)
def step_effects(plants, fx, gains, alloc, mode: int, stages: int, dt: float, n_sub: int, inner_every: int, A, st, sc) -> None:
    """:func:`step_plain` for the plant with the optional effects ``fx``
    (:class:`~quadsim.model.effects.EffectsArrays`, shared by all vehicles)."""
    for i in range(st.X.shape[0]):
        _effects_vehicle(i, plants, fx, StepControl(gains, alloc), mode, stages, dt, n_sub, inner_every, A, st, sc)


@njit(cache=True, parallel=True)
def step_effects_batch(plants, fx, gains, alloc, mode: int, stages: int, dt: float, n_sub: int, inner_every: int, A, st,
                       sc) -> None:
    """:func:`step_effects` with the vehicles in parallel (``prange``)."""
    for i in prange(st.X.shape[0]):
        _effects_vehicle(i, plants, fx, StepControl(gains, alloc), mode, stages, dt, n_sub, inner_every, A, st, sc)


@njit(cache=True, error_model="numpy")
def reset_rows(rows: np.ndarray, x: np.ndarray, X: np.ndarray, STEP: np.ndarray, CS: np.ndarray, W2: np.ndarray,
               STATUS: np.ndarray) -> None:
    """Put the vehicles ``rows`` at time 0: state row ``x[i]`` (``x`` (N, nx)) or ``x[0]`` (``x``
    (1, nx)), controller state and held command cleared, status COMPLETED (:class:`StepState` fields)."""
    one = x.shape[0] == 1
    for i in rows:
        src = x[0] if one else x[i]
        for c in range(X.shape[1]):
            X[i, c] = src[c]
        STEP[i] = 0
        for c in range(CS.shape[1]):
            CS[i, c] = 0.0
        for c in range(W2.shape[1]):
            W2[i, c] = 0.0
        STATUS[i] = _COMPLETED
