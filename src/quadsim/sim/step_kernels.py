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
finished as :func:`quadsim.integrate.fixed.finish_step` finishes it (renormalise, check), across
the block (:func:`~quadsim.integrate.batch.normalize_quat_columns`,
:func:`~quadsim.integrate.batch.broken_columns`), so every vehicle gets, to the bit, the numbers
of :func:`quadsim.sim.closedloop.held_step` (one vehicle, 1-D state): the same operations on the
same values. **The plant with the optional effects** runs one vehicle at a time through
:func:`~quadsim.sim.closedloop.effects_held_step`. The simulator never restates the equations of
motion.

**Precision**: the papers' plant steps in float64, or in float32 with ``simulation.precision =
"float32"`` (the float32 batch's kernels, :mod:`quadsim.model.precision`: twice the vehicles per
SIMD register). The block's states, stage derivatives, parameters and held wrench are float32;
the state between calls (:class:`StepState` ``X``), the times and the inner loops stay float64, so
each step starts from the float32 state the last one ended with. The plant with effects is float64.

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

from quadsim.control._math import body_torque3, clamp, quat_conj_product
from quadsim.control.allocation import AllocationInputs, allocate_scheme, allocate_scheme_inline
from quadsim.control.geometric import GE_KR, GE_KW, geometric_step
from quadsim.control.layout import CS_SAT, G_J, G_TMAX, G_TMIN
from quadsim.inline import inlined
from quadsim.integrate.batch import (_rk_step_block, block_size, broken_columns, column_status,
                                     normalize_quat_columns)
from quadsim.integrate.rk import rk4_update, stage_state
from quadsim.integrate.status import RunStatus
from quadsim.model.dynamics import EffectsWork
from quadsim.model.inputs import InputKind
from quadsim.model.plant import Command, EffectsPlant, Plant, Rotors
from quadsim.model.precision import cast_like
from quadsim.model.rotation import quat_from_euler
from quadsim.model.state import NX_QUAT, QUAT_CODE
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


def block_parameters(PV: np.ndarray, prec: np.ndarray) -> np.ndarray:
    """The packed parameters ``PV`` (N, PV_SIZE) by block of :func:`plain_block`: (blocks, PV_SIZE,
    :func:`block_size`) in the float type of ``prec``, block ``b``'s vehicles in its columns (those
    past the last vehicle zero). Kept by the simulator, so that a step gathers no parameters."""
    size = block_size(prec)
    n, npv = PV.shape
    PB = np.zeros(((n + size - 1) // size, npv, size), dtype=prec.dtype)
    for b in range(PB.shape[0]):
        rows = PV[b * size:(b + 1) * size]
        PB[b, :, :rows.shape[0]] = rows.T
    return PB


@njit(cache=True, error_model="numpy")
def log_substep(LX: np.ndarray, LW: np.ndarray, i: int, s: int, x: np.ndarray, w2: np.ndarray) -> None:
    """Sub-step ``s`` of vehicle ``i`` into the log (:class:`Scratch` ``LX``, ``LW``; the callers
    call it only when the log is on, ``LX.shape[1] > 0``, so a run without it makes no views)."""
    for c in range(x.shape[0]):
        LX[i, s, c] = x[c]
    for c in range(w2.shape[0]):
        LW[i, s, c] = w2[c]


@njit(cache=True, inline="always", error_model="numpy")
def held_speed_sq(mode: int, a: float, k_F: float, w2_min: float, w2_max: float) -> float:
    """The squared rotor speed [(rad/s)^2] of one rotor's rotor-speed [rad/s] or rotor-thrust [N]
    action ``a`` (thrust coefficient ``k_F``), inside the limits ``[w2_min, w2_max]``."""
    if mode == _THRUST:
        v = a / k_F
    else:
        s = max(a, 0.0)
        v = s * s
    return min(max(v, w2_min), w2_max)


@njit(cache=True, error_model="numpy")
def rotor_command(mode: int, a: np.ndarray, k_F: np.ndarray, alloc, w2: np.ndarray) -> None:
    """Squared rotor speeds of a rotor-speed [rad/s] or rotor-thrust [N] action, inside the limits
    (:func:`held_speed_sq` per rotor)."""
    for k in range(w2.shape[0]):
        w2[k] = held_speed_sq(mode, a[k], k_F[k], alloc.w2_min[k], alloc.w2_max[k])


def _inner_loop(measured, euler_to_quat, allocate):
    """:func:`inner_loop` over the given state conversion, Euler-to-quaternion and allocation
    (compiled functions, or the inlined twins of the block loop)."""

    def inner_loop(mode: int, model: int, t: float, x: np.ndarray, a: np.ndarray, ctl, cs: np.ndarray,
                   xm: np.ndarray, r: np.ndarray, wrench: np.ndarray, q: np.ndarray, alpha: np.ndarray,
                   w2: np.ndarray) -> None:
        """One inner-loop update of a closed-loop action mode (module docstring) into ``w2``
        (``xm``, ``r``, ``wrench``, ``q``, ``alpha`` scratch rows of :class:`Scratch`)."""
        g = ctl.gains
        measured(model, x, xm)
        w0, w1, w2_ = xm[10], xm[11], xm[12]
        if mode == _CTBR or mode == _ATT:
            if mode == _CTBR:
                alpha[0] = -g[GE_KW.start] * (w0 - a[1])
                alpha[1] = -g[GE_KW.start + 1] * (w1 - a[2])
                alpha[2] = -g[GE_KW.start + 2] * (w2_ - a[3])
            else:
                euler_to_quat(a[1:4], q[0])
                q[1, 0], q[1, 1], q[1, 2], q[1, 3] = quat_conj_product(q[0, 0], q[0, 1], q[0, 2], q[0, 3],
                                                                       xm[6], xm[7], xm[8], xm[9])
                sgn = 1.0 if q[1, 0] >= 0.0 else -1.0
                alpha[0] = -g[GE_KR.start] * 2.0 * sgn * q[1, 1] - g[GE_KW.start] * w0
                alpha[1] = -g[GE_KR.start + 1] * 2.0 * sgn * q[1, 2] - g[GE_KW.start + 1] * w1
                alpha[2] = -g[GE_KR.start + 2] * 2.0 * sgn * q[1, 3] - g[GE_KW.start + 2] * w2_
            wrench[0] = clamp(a[0], g[G_TMIN], g[G_TMAX])
            wrench[1], wrench[2], wrench[3] = body_torque3(g, G_J.start, alpha[0], alpha[1], alpha[2], w0, w1, w2_)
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
        cs[CS_SAT] = float(allocate(ctl.alloc, wrench, w2))

    return inner_loop


#: One inner-loop update (per vehicle, the plant with effects).
inner_loop = njit(cache=True, error_model="numpy")(_inner_loop(measured_state, quat_from_euler, allocate_scheme))
#: The same, inlined with its state conversion and allocation into the block loop of the papers' plant
#: (:mod:`quadsim.inline`; the velocity and position modes' geometric controller stays a call).
_inner_loop_inline = inlined(_inner_loop(inlined(measured_state), inlined(quat_from_euler), allocate_scheme_inline))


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
            two = cast_like(2.0, x)
            for c in range(out.shape[0]):
                for j in range(out.shape[1]):
                    out[c, j] = x[c, j] + h6[j] * (K[0, c, j] + two * K[1, c, j] + two * K[2, c, j] + K[3, c, j])
        return impl
    return None


@njit(inline="always", error_model="numpy")
def _wrench_column(Wb: np.ndarray, j: int, MIX: np.ndarray, W2: np.ndarray, i: int) -> None:
    """``Wb[:, j]`` = vehicle ``i``'s body wrench :math:`M\\,\\omega^2` of its held squared rotor
    speeds ``W2[i]``: the sums of :func:`quadsim.model.dynamics.body_wrench` (the same order),
    read in place (no views)."""
    for c in range(4):
        s = 0.0
        for k in range(W2.shape[1]):
            s += MIX[i, c, k] * W2[i, k]
        Wb[c, j] = s


@njit(cache=True, error_model="numpy")
def plain_block(b: int, prec: np.ndarray, model: int, PB: np.ndarray, MIX: np.ndarray, k_F: np.ndarray,
                gains: np.ndarray, scheme: int, P_alloc: np.ndarray, w2_min: np.ndarray, w2_max: np.ndarray, mode: int,
                stages: int, dt: float, n_sub: int, inner_every: int, A: np.ndarray, X: np.ndarray, STEP: np.ndarray,
                CS: np.ndarray, W2: np.ndarray, STATUS: np.ndarray, LX: np.ndarray, LW: np.ndarray) -> None:
    """One control period of block ``b`` (vehicles ``b`` x :func:`block_size` ..) of the papers' plant
    (module docstring), its physics in the float type of ``prec`` (an empty array: float64, or
    float32 for ``simulation.precision = "float32"``).

    Arguments: the packed parameters by block (``PB``, :func:`block_parameters`), the fields of
    :class:`StepPlants` ``MIX`` and ``k_F``, of :class:`StepControl`
    (``gains`` and the :class:`~quadsim.control.allocation.AllocationInputs` fields), the step
    settings of :func:`step_plain`, the actions ``A``, the fields of :class:`StepState` (updated)
    and the sub-step log of :class:`Scratch`.

    The block works in its own buffers: its vehicles' states, parameters and wrenches as (component,
    vehicle) arrays, the controller's gains and allocation, and for the inner loops one vehicle's
    rows at a time (action, state, controller state, rotor command), run as an inlined twin
    (:mod:`quadsim.inline`); the rotor modes read the shared arrays element by element. A view of
    a shared stacked array, or a call taking one, would cost reference-count updates that the
    threads share (measured, float32 rotor speeds: 21 % of the step in reference counts while the
    block's parameters were a view of the shared array, 10 % with the block's own copy).
    """
    n, nx = X.shape
    size = block_size(prec)
    i0 = b * size
    nb = min(size, n - i0)
    n_rot = W2.shape[1]
    w2_lo, w2_hi = w2_min.copy(), w2_max.copy()
    ctl = StepControl(gains.copy(), AllocationInputs(scheme, P_alloc.copy(), w2_lo, w2_hi))
    x = np.empty((nx, nb), prec.dtype)  # (component, vehicle), as quadsim.integrate.batch
    xn = np.empty((nx, nb), prec.dtype)
    xs = np.empty((nx, nb), prec.dtype)
    K = np.empty((4, nx, nb), prec.dtype)
    Pb = PB[b].copy()  # (PV_SIZE, block): the block's columns in the physics' float type, its own copy
    Wb = np.zeros((4, nb), prec.dtype)  # held body wrench (T, tau_B) per vehicle [N, N m]
    T = np.empty(nb)  # time of the step [s]
    H = np.empty(nb)  # step length [s]
    alive = np.empty(nb, dtype=np.bool_)
    broken = np.empty(nb, dtype=np.bool_)
    sums = np.empty(nb, prec.dtype)
    # one vehicle's rows for the inner loops: action, rotor command, state, controller state, scratch
    a1, w2 = np.empty(A.shape[1]), np.empty(n_rot)
    x1, cs1, xm, r = np.empty(nx), np.empty(CS.shape[1]), np.empty(NX_QUAT), np.zeros(NREF)
    wr1, q1, alpha = np.empty(4), np.empty((2, 4)), np.empty(3)
    closed = mode >= _CTBR
    logging = LX.shape[1] > 0
    for j in range(nb):
        i = i0 + j
        alive[j] = STATUS[i] == _COMPLETED
        for c in range(nx):
            x[c, j] = X[i, c]
        if alive[j] and not closed:
            for k in range(n_rot):
                W2[i, k] = held_speed_sq(mode, A[i, k], k_F[i, k], w2_lo[k], w2_hi[k])
            _wrench_column(Wb, j, MIX, W2, i)
    k0 = STEP[i0]
    synced = True  # the block's vehicles are at the same step (no resets in between): one time, one step length
    for j in range(1, nb):
        synced &= STEP[i0 + j] == k0
    for s in range(n_sub):
        if synced:  # the living vehicles' step is k0 + s (a vehicle that stopped keeps its own)
            t_s = (k0 + s) * dt
            h_s = (k0 + s + 1) * dt - t_s  # the step of the grid 0, dt, 2 dt, ... (quadsim.assemble.plant.time_grid)
            for j in range(nb):
                T[j] = t_s
        else:
            for j in range(nb):  # apart from the per-vehicle work below, so that it vectorises
                k = STEP[i0 + j]
                T[j] = k * dt
                H[j] = (k + 1) * dt - T[j]
        update = closed and s % inner_every == 0
        if update or logging:
            for j in range(nb):
                i = i0 + j
                if update and alive[j]:
                    for k in range(a1.shape[0]):
                        a1[k] = A[i, k]
                    for c in range(nx):
                        x1[c] = x[c, j]
                    for c in range(cs1.shape[0]):
                        cs1[c] = CS[i, c]
                    _inner_loop_inline(mode, model, T[j], x1, a1, ctl, cs1, xm, r, wr1, q1, alpha, w2)
                    for c in range(cs1.shape[0]):
                        CS[i, c] = cs1[c]
                    for k in range(n_rot):
                        W2[i, k] = w2[k]
                    _wrench_column(Wb, j, MIX, W2, i)
                if logging and alive[j]:
                    log_substep(LX, LW, i, s, x[:, j], W2[i])
        if synced:
            _rk_step_block(stages, (model, Wb, Pb, 0), t_s, h_s, x, K, xs, xn)
        else:
            uniform = True  # one step length all the same (the columns' arithmetic is the scalar one's)
            for j in range(1, nb):
                uniform &= H[j] == H[0]
            if uniform:
                _rk_step_block(stages, (model, Wb, Pb, 0), T[0], H[0], x, K, xs, xn)
            else:
                _rk_step_block(stages, (model, Wb, Pb, 0), T, H, x, K, xs, xn)
        # finish the step (quadsim.integrate.fixed.finish_step: renormalise, check), vectorised
        if model == QUAT_CODE:
            normalize_quat_columns(xn)
        if broken_columns(model, xn, alive, sums, broken):
            for j in range(nb):
                if alive[j] and broken[j]:
                    STATUS[i0 + j] = column_status(model, xn, j)
                    alive[j] = False
        n_alive = 0
        for j in range(nb):
            STEP[i0 + j] += alive[j]
            n_alive += alive[j]
        if n_alive == nb:  # the common case: every vehicle took the step
            x, xn = xn, x
        else:
            for c in range(nx):
                for j in range(nb):
                    if alive[j]:
                        x[c, j] = xn[c, j]
    for j in range(nb):
        for c in range(nx):
            X[i0 + j, c] = x[c, j]


@njit(cache=True, error_model="numpy")
def step_plain(prec, model, PB, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub,
               inner_every, A, X, STEP, CS, W2, STATUS, LX, LW) -> None:
    """One control period of every vehicle, the papers' plant, one block after the other.

    Flat arguments (a compiled call unpacks arrays far faster than named tuples of them): ``prec``
    an empty array of the physics' float type, the AttitudeModel code ``model``, then as
    :func:`plain_block`; ``mode`` :class:`ActionMode` code,
    ``stages`` :func:`~quadsim.integrate.rk.kernel_stages`, ``dt`` the physics step [s], ``n_sub``
    physics steps per call, ``inner_every`` physics steps per inner-loop update, ``A`` (N, 4 or
    n_rot) actions.
    """
    for b in range((X.shape[0] + block_size(prec) - 1) // block_size(prec)):
        plain_block(b, prec, model, PB, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub,
                    inner_every, A, X, STEP, CS, W2, STATUS, LX, LW)


@njit(cache=True, parallel=True, error_model="numpy")
def step_plain_batch(prec, model, PB, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub,
                     inner_every, A, X, STEP, CS, W2, STATUS, LX, LW) -> None:
    """:func:`step_plain` with the blocks in parallel (``prange``)."""
    for b in prange((X.shape[0] + block_size(prec) - 1) // block_size(prec)):
        plain_block(b, prec, model, PB, MIX, k_F, gains, scheme, P_alloc, w2_min, w2_max, mode, stages, dt, n_sub,
                    inner_every, A, X, STEP, CS, W2, STATUS, LX, LW)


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
