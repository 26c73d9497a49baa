"""Closed-loop flight: the compiled single-vehicle kernel and the Python loop for user controllers.

One physics step is :func:`plant_step_held` (:func:`quadsim.integrate.fixed.rk_step` with the rotor
speeds held: zero-order hold). Every ``n_sub`` physics steps the loop evaluates the reference, runs the controller on
the measured state, allocates the wrench with saturation and holds the rotor speeds until the
next update. Logged per physics step: state, reference (x, y, z, yaw), rotor speeds, saturation.

Batch-ready: :func:`fly_closed_kernel` takes flat float64 arrays only (plant ``pvec`` and
mixer, controller kind + gain vector, reference kind + parameter vector, allocation matrices,
limits, preallocated outputs), so a batched kernel can ``prange`` over vehicles and call it
with each vehicle's rows.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim.control.allocation import allocate_clip, allocate_prioritized
from quadsim.control.base import BuiltinController, FlatRef, controller_step
from quadsim.control.layout import CS_SAT
from quadsim.integrate.fixed import rk_step, rk_step_effects
from quadsim.model.dynamics import body_wrench
from quadsim.integrate.status import RunStatus
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.model.rotation import quat_from_euler, quat_multiply
from quadsim.model.state import AttitudeModel
from quadsim.sim.openloop import plant_rot
from quadsim.sim.setup import Setup
from quadsim.traj.flat import NREF, REF_YAW, reference_eval

_QUAT = int(AttitudeModel.QUATERNION)
_COMPLETED = int(RunStatus.COMPLETED)
#: Allocation schemes (integer codes): 0 prioritized (roll/pitch, thrust, yaw), 1 per-rotor clip.
ALLOC_PRIORITIZED, ALLOC_CLIP = 0, 1


@njit(cache=True, error_model="numpy")
def plant_step_held(stages: int, model: int, h: float, x: np.ndarray, omega_sq: np.ndarray, mixer: np.ndarray,
                    P: np.ndarray, K: np.ndarray, xs: np.ndarray, W: np.ndarray, x_out: np.ndarray) -> int:
    """One plant step of length ``h`` [s] with the rotor speeds held (zero-order hold).

    The body wrench of the held ``omega_sq`` (plant mixer) is the same at every stage, so this is
    :func:`quadsim.integrate.fixed.rk_step` with three equal wrench rows (``W`` (3, 4) scratch);
    ``stages`` 1 = Euler, 4 = RK4; ``P`` is the plant's packed parameter column (PV_SIZE, 1).
    Returns the RunStatus code of ``x_out``.
    """
    body_wrench(omega_sq, mixer, W[0])
    w = W[0]
    return rk_step(stages, model, h, x, w, w, w, P, K[0], K[1], K[2], K[3], xs, x_out)


@njit(cache=True, error_model="numpy")
def measured_state(model: int, x: np.ndarray, xm: np.ndarray) -> None:
    """The 13-state quaternion form of a plant state of either form (what controllers see)."""
    for k in range(6):
        xm[k] = x[k]
    if model == _QUAT:
        for k in range(6, 13):
            xm[k] = x[k]
    else:
        quat_from_euler(x[6:9], xm[6:10])
        for k in range(3):
            xm[10 + k] = x[9 + k]


@njit(cache=True, error_model="numpy")
def allocate(scheme: int, wrench: np.ndarray, P: np.ndarray, w2_min: np.ndarray, w2_max: np.ndarray,
             omega_sq: np.ndarray) -> int:
    """Allocation by scheme code; returns the saturation flag."""
    if scheme == 1:
        return allocate_clip(wrench, P, w2_min, w2_max, omega_sq)
    return allocate_prioritized(wrench, P, w2_min, w2_max, omega_sq)


@njit(cache=True, error_model="numpy")
def plant_step_effects(stages: int, model: int, t: float, h: float, x: np.ndarray, cmd_times: np.ndarray,
                       cmd_values: np.ndarray, rot: tuple, pvec: np.ndarray, fx: tuple, pv: np.ndarray, S: np.ndarray,
                       K: np.ndarray, xs: np.ndarray, x_out: np.ndarray) -> int:
    """One plant step with the optional effects (:func:`quadsim.integrate.fixed.rk_step_effects`).

    The controller's held rotor speeds are the one-row speed table ``cmd_values`` (1, N): the motor
    command with motor dynamics on, else the rotor speeds themselves (zero-order hold, so the rotor
    acceleration torque is zero between updates).
    """
    return rk_step_effects(stages, model, t, h, x, cmd_times, cmd_values, 0, rot, pvec, fx, pv, S, K, xs, x_out)


@njit(cache=True, error_model="numpy")
def apply_mocap(xm: np.ndarray, noise: np.ndarray, dq: np.ndarray, qtmp: np.ndarray) -> None:
    """Replace the measured position and attitude of ``xm`` (13-state) by a motion-capture sample:
    position + ``noise[0:3]`` [m], attitude rotated by the body rotation vector ``noise[3:6]`` [rad]."""
    for k in range(3):
        xm[k] += noise[k]
    ang = math.sqrt(noise[3] * noise[3] + noise[4] * noise[4] + noise[5] * noise[5])
    dq[0] = math.cos(0.5 * ang)
    f = math.sin(0.5 * ang) / ang if ang > 0.0 else 0.0
    for k in range(3):
        dq[1 + k] = f * noise[3 + k]
    quat_multiply(xm[6:10], dq, qtmp)
    for k in range(4):
        xm[6 + k] = qtmp[k]


@njit(cache=True, error_model="numpy")
def fly_closed_kernel(
    model: int, a: np.ndarray, b: np.ndarray, c: np.ndarray, t_grid: np.ndarray, n_sub: int, x0: np.ndarray,
    pvec: np.ndarray, mixer_plant: np.ndarray, ctrl_kind: int, gains: np.ndarray, ref_kind: int,
    ref_params: np.ndarray, alloc_scheme: int, P_alloc: np.ndarray, w2_min: np.ndarray, w2_max: np.ndarray,
    cs: np.ndarray, X: np.ndarray, REF: np.ndarray, OMEGA: np.ndarray, SAT: np.ndarray,
) -> tuple[int, int]:
    """Fly one vehicle closed loop along ``t_grid`` (the papers' plant: no optional effects).

    :func:`fly_closed_effects_kernel` with every effect off; see it for the parameters.
    """
    n_rot = P_alloc.shape[0]
    rot = (np.zeros(n_rot), np.zeros(n_rot), np.zeros((6, n_rot)), np.zeros((n_rot, 3)))
    fx = (np.zeros(1), np.zeros((0, 6)), np.zeros((0, 3)), np.zeros((0, 5)), np.zeros((0, 3)))
    return fly_closed_effects_kernel(model, a, b, c, t_grid, n_sub, x0, pvec, mixer_plant, ctrl_kind, gains, ref_kind,
                                     ref_params, alloc_scheme, P_alloc, w2_min, w2_max, cs, X, REF, OMEGA, SAT,
                                     False, rot, fx, False, OMEGA, np.zeros((0, 6)), 1)


@njit(cache=True, error_model="numpy")
def fly_closed_effects_kernel(
    model: int, a: np.ndarray, b: np.ndarray, c: np.ndarray, t_grid: np.ndarray, n_sub: int, x0: np.ndarray,
    pvec: np.ndarray, mixer_plant: np.ndarray, ctrl_kind: int, gains: np.ndarray, ref_kind: int,
    ref_params: np.ndarray, alloc_scheme: int, P_alloc: np.ndarray, w2_min: np.ndarray, w2_max: np.ndarray,
    cs: np.ndarray, X: np.ndarray, REF: np.ndarray, OMEGA: np.ndarray, SAT: np.ndarray,
    fx_on: bool, rot: tuple, fx: tuple, motor_states: bool, WCMD: np.ndarray, MOCAP: np.ndarray, mocap_every: int,
) -> tuple[int, int]:
    """Fly one vehicle closed loop along ``t_grid``.

    Parameters
    ----------
    model : int
        :class:`~quadsim.model.state.AttitudeModel` code of the plant state.
    a, b, c : ndarray
        Butcher tableau (fixed step).
    t_grid : ndarray, shape (n + 1,)
        Physics step times [s].
    n_sub : int
        Physics steps per control update (control period = n_sub * dt).
    x0 : ndarray, shape (nx,)
        Initial plant state.
    pvec, mixer_plant : ndarray
        Plant parameters and plant mixer (4, N) (may differ from what the controller assumes).
    ctrl_kind, gains : int, ndarray
        Built-in controller kind and its packed gain vector (nominal vehicle inside).
    ref_kind, ref_params : int, ndarray
        Reference kind and packed parameters.
    alloc_scheme : int
        :data:`ALLOC_PRIORITIZED` or :data:`ALLOC_CLIP`.
    P_alloc : ndarray, shape (N, 4)
        Inverse / pseudo-inverse of the *nominal* mixer.
    w2_min, w2_max : ndarray, shape (N,)
        Squared rotor speed limits [(rad/s)^2].
    cs : ndarray, shape (CS_SIZE,)
        Controller state (initial on entry, final on return).
    X : ndarray, shape (n + 1, nx)
        Output states.
    REF : ndarray, shape (n + 1, 4)
        Output reference x, y, z [m], yaw [rad] (NED).
    OMEGA : ndarray, shape (n + 1, N)
        Output rotor speeds [rad/s] held from each row's time.
    SAT : ndarray, shape (n + 1,)
        Output saturation flag (1 = the held command was changed by the allocation).
    fx_on : bool
        Use the plant with the optional effects (:func:`plant_step_effects`); otherwise
        :func:`plant_step_held` (the papers' plant, as before the effects existed).
    rot, fx : tuple
        Plant rotors and packed effects (:func:`quadsim.model.dynamics.effects_rhs`); unused if not ``fx_on``.
    motor_states : bool
        The state has one rotor speed per rotor after the rigid-body states; ``OMEGA`` then logs
        them (the actual speeds) and ``WCMD`` the commands.
    WCMD : ndarray, shape (n + 1, N)
        Output commanded rotor speeds [rad/s] (with ``motor_states``; may alias ``OMEGA`` otherwise).
    MOCAP : ndarray, shape (n_mocap, 6)
        Motion-capture noise per sample (position [m], attitude rotation vector [rad]); when it has
        rows the controller sees sample ``i // mocap_every`` instead of the true position and attitude.
    mocap_every : int
        Physics steps per motion-capture sample.

    Returns
    -------
    (status, i_last) : tuple of int
        :class:`~quadsim.integrate.status.RunStatus` code and the last valid row.
    """
    nx = x0.shape[0]
    s = b.shape[0]
    n = t_grid.shape[0] - 1
    n_rot = P_alloc.shape[0]
    K = np.empty((4, nx))  # rk_step takes four stage rows (Euler uses the first)
    xs = np.empty(nx)
    W = np.empty((3, 4))
    P = pvec.reshape((pvec.shape[0], 1))  # the packed parameters as one column, made once
    ref = np.empty(NREF)
    xm = np.empty(13)
    wrench_c = np.empty(4)
    w2 = np.zeros(n_rot)
    sat = 0
    cmd_times = np.zeros(1)
    cmd_values = np.zeros((1, n_rot))
    pv = np.empty(pvec.shape[0])
    S = np.empty((3, n_rot))
    dq = np.empty(4)
    qtmp = np.empty(4)
    nb = 13 if model == _QUAT else 12
    use_mocap = MOCAP.shape[0] > 0
    for k in range(nx):
        X[0, k] = x0[k]
    for i in range(n + 1):
        t = t_grid[i]
        reference_eval(ref_kind, ref_params, t, ref)
        REF[i, 0], REF[i, 1], REF[i, 2], REF[i, 3] = ref[0], ref[1], ref[2], ref[REF_YAW]
        if i % n_sub == 0 and i < n:
            measured_state(model, X[i], xm)
            if use_mocap:
                apply_mocap(xm, MOCAP[min(i // mocap_every, MOCAP.shape[0] - 1)], dq, qtmp)
            cs[CS_SAT] = float(sat)
            controller_step(ctrl_kind, t, xm, ref, gains, cs, wrench_c)
            sat = allocate(alloc_scheme, wrench_c, P_alloc, w2_min, w2_max, w2)
            for k in range(n_rot):
                cmd_values[0, k] = math.sqrt(w2[k])
        for k in range(n_rot):
            OMEGA[i, k] = math.sqrt(w2[k])
        if motor_states:
            for k in range(n_rot):
                WCMD[i, k] = OMEGA[i, k]
                OMEGA[i, k] = X[i, nb + k]
        SAT[i] = sat
        if i == n:
            break
        if fx_on:
            status = plant_step_effects(s, model, t, t_grid[i + 1] - t, X[i], cmd_times, cmd_values, rot, pvec, fx,
                                        pv, S, K, xs, X[i + 1])
        else:
            status = plant_step_held(s, model, t_grid[i + 1] - t, X[i], w2, mixer_plant, P, K, xs, W, X[i + 1])
        if status != _COMPLETED:
            return status, i
    return _COMPLETED, n


def fly_python(controller, model: AttitudeModel, tableau, t_grid: np.ndarray, n_sub: int, x0: np.ndarray,
               pvec: np.ndarray, mixer_plant: np.ndarray, reference, alloc_scheme: int, P_alloc: np.ndarray,
               w2_min: np.ndarray, w2_max: np.ndarray):
    """The slow path: a Python loop calling the compiled plant step, for any :class:`Controller`.

    Same arguments and outputs as :func:`fly_closed_kernel` (reference as a
    :class:`~quadsim.traj.reference.Reference`); returns
    ``(status, i_last, X, REF, OMEGA, SAT, c_final)``.
    """
    nx = len(x0)
    n = len(t_grid) - 1
    n_rot = P_alloc.shape[0]
    X = np.empty((n + 1, nx))
    REF = np.empty((n + 1, 4))
    OMEGA = np.empty((n + 1, n_rot))
    SAT = np.zeros(n + 1)
    X[0] = x0
    K = np.empty((4, nx))  # rk_step takes four stage rows (Euler uses the first)
    xs = np.empty(nx)
    W = np.empty((3, 4))
    P = pvec.reshape((pvec.shape[0], 1))  # the packed parameters as one column, made once
    xm = np.empty(13)
    w2 = np.zeros(n_rot)
    sat = 0
    c = controller.init()
    builtin = isinstance(controller, BuiltinController)
    kind, params = int(reference.kind), reference.params
    r = np.empty(NREF)
    for i in range(n + 1):
        t = float(t_grid[i])
        reference_eval(kind, params, t, r)
        REF[i] = r[0], r[1], r[2], r[REF_YAW]
        if i % n_sub == 0 and i < n:
            measured_state(int(model), X[i], xm)
            if builtin:
                c = controller.with_saturation(c, bool(sat))
            wrench, c = controller.step(t, xm.copy(), FlatRef.from_vector(r), c)
            sat = allocate(alloc_scheme, np.ascontiguousarray(wrench, dtype=np.float64), P_alloc, w2_min, w2_max, w2)
        OMEGA[i] = np.sqrt(w2)
        SAT[i] = sat
        if i == n:
            break
        status = plant_step_held(tableau.stages, int(model), float(t_grid[i + 1] - t), X[i], w2, mixer_plant, P,
                                 K, xs, W, X[i + 1])
        if status != _COMPLETED:
            return RunStatus(status), i, X, REF, OMEGA, SAT, c
    return RunStatus.COMPLETED, n, X, REF, OMEGA, SAT, c


def run_setup(setup: Setup, integrator: str = "rk4", controller=None):
    """Run a closed-loop setup: compiled kernel, or the Python loop when ``controller`` is given.

    Returns ``(status, i_last, X, REF, OMEGA, SAT)`` (NED; rows up to ``i_last`` valid). With motor
    dynamics ``X`` has the rotor speeds after the rigid-body states and ``OMEGA`` holds them.
    """
    return run_setup_commands(setup, integrator, controller)[:6]


def run_setup_commands(setup: Setup, integrator: str = "rk4", controller=None):
    """:func:`run_setup` plus the commanded rotor speeds (n + 1, N) [rad/s] as a seventh item."""
    tab = FIXED_STEP[integrator]
    s, c = setup, setup.control
    w2_min, w2_max = np.ascontiguousarray(c.omega_min ** 2), np.ascontiguousarray(c.omega_max ** 2)
    mixer_plant = np.ascontiguousarray(s.plant.rotors.mixer)
    special = s.effects.on or c.mocap.shape[0] > 0
    if controller is not None:
        if special:
            raise ValueError("a Python controller flies the papers' plant only")
        status, last, X, REF, OMEGA, SAT, _ = fly_python(controller, s.model, tab, s.t_grid, c.n_sub, s.x0,
                                                          s.plant.pvec, mixer_plant, c.reference, c.alloc_scheme,
                                                          c.P_alloc, w2_min, w2_max)
        return status, last, X, REF, OMEGA, SAT, OMEGA
    n = len(s.t_grid) - 1
    N = c.P_alloc.shape[0]
    X = np.empty((n + 1, len(s.x0)))
    REF = np.empty((n + 1, 4))
    OMEGA = np.empty((n + 1, N))
    SAT = np.empty(n + 1)
    ctrl = c.controller
    args = (int(s.model), tab.a, tab.b, tab.c, s.t_grid, c.n_sub, s.x0, s.plant.pvec, mixer_plant, int(ctrl.kind),
            ctrl.vector, int(c.reference.kind), c.reference.params, c.alloc_scheme, c.P_alloc, w2_min, w2_max,
            ctrl.init(), X, REF, OMEGA, SAT)
    if not special:
        code, last = fly_closed_kernel(*args)
        return RunStatus(code), last, X, REF, OMEGA, SAT, OMEGA
    WCMD = np.empty((n + 1, N)) if s.effects.motor_states else OMEGA
    code, last = fly_closed_effects_kernel(*args, s.effects.on, plant_rot(s.plant), s.effects.arrays(),
                                           s.effects.motor_states, WCMD, np.ascontiguousarray(c.mocap), c.mocap_every)
    return RunStatus(code), last, X, REF, OMEGA, SAT, WCMD
