r"""Linearization at a trim: exact Jacobians of the symbolic model (model-spec section 7).

:math:`\delta\dot{\mathbf x}=A\,\delta\mathbf x+B\,\delta\mathbf u`, :math:`\mathbf y=C\,\delta\mathbf x+D\,\delta\mathbf u`, with
:math:`A=\partial f/\partial\mathbf x`, :math:`B=\partial f/\partial\mathbf u` evaluated at the operating point
from the lambdified SymPy derivation (:func:`quadsim.analysis.symbolic.numeric_model`); the tests
check them against central differences of the compiled right-hand side.

States
    ``euler``: the 12-state Euler form ``x, y, z, u, v, w, roll, pitch, yaw, p, q, r`` (spec 2);
    ``quaternion``: the error-state form of the quaternion model, ``x, y, z, u, v, w,
    dtheta_x, dtheta_y, dtheta_z, p, q, r`` with :math:`\mathbf q=\hat{\mathbf q}\otimes\delta\mathbf q`,
    :math:`\delta\mathbf q\approx(1,\delta\boldsymbol\vartheta/2)` (body-axis attitude error).
Inputs
    ``virtual``: ``thrust, tau_x, tau_y, tau_z``, deviations from the trim wrench (P002's
    :math:`U_1..U_4`, :math:`\delta T=T-mg` at hover); ``rotor``: ``omega_1 .. omega_N`` [rad/s], with
    :math:`\delta(\omega_i^2)=2\omega_i^*\delta\omega_i`, :math:`B_\omega=B\,M\,\mathrm{diag}(2\omega^*)` (spec 7).
Motor lag (spec 5.3, 7)
    ``motor_lag=tau_m`` adds first-order actuator states. Rotor inputs: the rotor speeds
    ``omega_1 .. omega_N`` become states driven by the commands ``omega_cmd_1 .. omega_cmd_N``,
    :math:`\delta\dot\omega_i=(\delta\omega_{i,c}-\delta\omega_i)/\tau_m`. Virtual inputs: the produced wrench
    ``thrust_act, tau_x_act, tau_y_act, tau_z_act`` lags the commanded one the same way (for four
    rotors this is the same system, a change of state coordinates); every wrench channel gains
    :math:`1/(\tau_m s+1)`.
Frames
    The model is NED/FRD; ``frame=Frame.ENU`` applies the spec 1.6 adapter as a similarity
    transform, :math:`A'=SAS^{-1}`, :math:`B'=SBS_u^{-1}`, with :math:`S` = diag(:math:`T_W`, :math:`T_B`,
    diag(1, -1, -1), :math:`T_B`, I) (Euler angles :math:`\phi'=\phi`, :math:`\theta'=-\theta`,
    :math:`\psi'=\pi/2-\psi`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from quadsim.analysis.symbolic import numeric_error_state, numeric_model, param_values
from quadsim.analysis.trim import STATE_NAMES, STATE_UNITS, WRENCH_NAMES, WRENCH_UNITS, OperatingPoint
from quadsim.model.frames import T_B, T_W, Frame, euler_angles
from quadsim.model.params import VehicleParams
from quadsim.model.state import EULER, P_W, V_B, W_B_EULER

ERROR_STATE_NAMES = ("x", "y", "z", "u", "v", "w", "dtheta_x", "dtheta_y", "dtheta_z", "p", "q", "r")


class InputKind(str, Enum):
    """Inputs of the linear model."""

    VIRTUAL = "virtual"  # thrust and body torque deviations (P002's U1..U4)
    ROTOR = "rotor"  # rotor speed deviations


class StateForm(str, Enum):
    """State coordinates of the linear model."""

    EULER = "euler"  # 12-state Euler form (spec 2)
    QUATERNION = "quaternion"  # 12-state error-state form of the quaternion model (spec 3)


@dataclass(frozen=True, kw_only=True)
class LinearModel:
    r"""A linear model :math:`\delta\dot{\mathbf x}=A\delta\mathbf x+B\delta\mathbf u`, :math:`\mathbf y=C\delta\mathbf x+D\delta\mathbf u`.

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes (n, n), (n, m), (p, n), (p, m), SI units of the named states and inputs.
    state_names, input_names, output_names : tuple of str
        Names (trajectory-column names in :attr:`frame`).
    state_units, input_units, output_units : tuple of str
        Units.
    x0 : ndarray, shape (n,)
        Trim values of the states in :attr:`frame` (zero for the error-state attitude and for
        motor-lag states of virtual inputs, which are deviations).
    u0 : ndarray, shape (m,)
        Trim values of the inputs (wrench [N, N m] or rotor speeds [rad/s]).
    operating_point : OperatingPoint
        The trim (NED/FRD).
    frame : Frame
        Axes of states and inputs.
    form : StateForm
    inputs : InputKind
    motor_lag : float or None
        Motor time constant [s], if modelled.
    """

    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    D: np.ndarray = field(repr=False)
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_units: tuple[str, ...]
    output_units: tuple[str, ...]
    x0: np.ndarray = field(repr=False)
    u0: np.ndarray = field(repr=False)
    operating_point: OperatingPoint = field(repr=False)
    frame: Frame = Frame.NED
    form: StateForm = StateForm.EULER
    inputs: InputKind = InputKind.VIRTUAL
    motor_lag: float | None = None

    def state_index(self, name: str) -> int:
        """Index of state ``name`` (``KeyError`` naming the valid ones otherwise)."""
        return _index(self.state_names, name, "state")

    def input_index(self, name: str) -> int:
        """Index of input ``name``."""
        return _index(self.input_names, name, "input")

    def output_index(self, name: str) -> int:
        """Index of output ``name``."""
        return _index(self.output_names, name, "output")

    def with_outputs(self, outputs: tuple[str, ...] | list[str]) -> LinearModel:
        """The same model with outputs selected from the states by name (C a selection, D = 0)."""
        idx = [self.state_index(o) for o in outputs]
        C = np.zeros((len(idx), len(self.state_names)))
        C[np.arange(len(idx)), idx] = 1.0
        return _replace(self, C=C, D=np.zeros((len(idx), len(self.input_names))), output_names=tuple(outputs),
                        output_units=tuple(self.state_units[i] for i in idx))


def _index(names: tuple[str, ...], name: str, what: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"unknown {what} '{name}' (valid: {', '.join(names)})") from None


def _replace(lm: LinearModel, **changes) -> LinearModel:
    from dataclasses import replace

    out = replace(lm, **changes)
    for name in ("A", "B", "C", "D", "x0", "u0"):
        getattr(out, name).setflags(write=False)
    return out


def jacobians(params: VehicleParams, op: OperatingPoint,
              form: StateForm | str = StateForm.EULER) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact :math:`A=\partial f/\partial\mathbf x` and :math:`B_w=\partial f/\partial(T,\boldsymbol\tau)` at ``op`` (NED/FRD).

    From the symbolic model (spec 2 and 5.1), lambdified; ``form="quaternion"`` gives the
    error-state Jacobians (:func:`quadsim.analysis.symbolic.error_state_jacobians`).
    """
    pv = param_values(params)
    if StateForm(form) is StateForm.EULER:
        nm = numeric_model("euler")
        return nm.dfdx(op.x, op.wrench, pv), nm.dfdu(op.x, op.wrench, pv)
    A_fn, B_fn = numeric_error_state()
    return A_fn(op.x_quat, op.wrench, pv), B_fn(op.x_quat, op.wrench, pv)


def linearize(params: VehicleParams, op: OperatingPoint, *, inputs: InputKind | str = InputKind.VIRTUAL,
              form: StateForm | str = StateForm.EULER, motor_lag: float | None = None,
              outputs: tuple[str, ...] | list[str] | None = None, frame: Frame | str = Frame.NED) -> LinearModel:
    r"""Linear model at a trim (spec section 7).

    Parameters
    ----------
    params : VehicleParams
        The vehicle (NED/FRD, SI).
    op : OperatingPoint
        From :func:`quadsim.analysis.trim.trim`.
    inputs : {"virtual", "rotor"}
        Wrench deviations (thrust [N], tau [N m]) or rotor speed deviations [rad/s].
    form : {"euler", "quaternion"}
        Euler states or the quaternion error state.
    motor_lag : float, optional
        Motor time constant tau_m [s] (spec 5.3): adds N (rotor) or 4 (virtual) actuator states.
    outputs : sequence of str, optional
        State names measured (default: every state; C = I, D = 0).
    frame : {"NED", "ENU"}
        Axes of the returned states and inputs (spec 1.6 adapter for ENU).

    Returns
    -------
    LinearModel
    """
    inputs, form, frame = InputKind(inputs), StateForm(form), Frame(frame)
    if motor_lag is not None and not motor_lag > 0:
        raise ValueError(f"motor_lag must be > 0 s, got {motor_lag}")
    A, Bw = jacobians(params, op, form)
    names = STATE_NAMES if form is StateForm.EULER else ERROR_STATE_NAMES
    units = STATE_UNITS
    x0 = op.x.copy() if form is StateForm.EULER else np.concatenate([op.x[P_W], op.x[V_B], np.zeros(3), op.x[W_B_EULER]])
    n_rot = params.rotors.n
    K = params.rotors.mixer @ np.diag(2.0 * op.omega)  # d(wrench)/d(omega), spec 7
    if inputs is InputKind.ROTOR:
        B = Bw @ K
        in_names = tuple(f"omega_{i + 1}" for i in range(n_rot))
        in_units = ("rad/s",) * n_rot
        u0 = op.omega.copy()
    else:
        B = Bw
        in_names, in_units, u0 = WRENCH_NAMES, WRENCH_UNITS, op.wrench.copy()
    if motor_lag is not None:
        k = B.shape[1]
        A = np.block([[A, B], [np.zeros((k, A.shape[0])), -np.eye(k) / motor_lag]])
        B = np.vstack([np.zeros((len(names), k)), np.eye(k) / motor_lag])
        if inputs is InputKind.ROTOR:
            names = names + in_names
            units = units + in_units
            x0 = np.concatenate([x0, u0])
            in_names = tuple(f"omega_cmd_{i + 1}" for i in range(n_rot))
        else:
            names = names + tuple(f"{n}_act" for n in WRENCH_NAMES)
            units = units + WRENCH_UNITS
            x0 = np.concatenate([x0, u0])
    if frame is Frame.ENU:
        A, B, x0, u0 = _to_enu(A, B, x0, u0, form, inputs, len(names))
    n = len(names)
    A, B = A + 0.0, B + 0.0  # no negative zeros in reports
    lm = LinearModel(A=A, B=B, C=np.eye(n), D=np.zeros((n, B.shape[1])), state_names=tuple(names),
                     input_names=tuple(in_names), output_names=tuple(names), state_units=tuple(units),
                     input_units=tuple(in_units), output_units=tuple(units), x0=x0, u0=u0, operating_point=op,
                     frame=frame, form=form, inputs=inputs, motor_lag=motor_lag)
    lm = _replace(lm)
    return lm.with_outputs(tuple(outputs)) if outputs is not None else lm


def frame_transform(n_states: int, inputs: InputKind, n_inputs: int) -> tuple[np.ndarray, np.ndarray]:
    r"""State and input maps :math:`S`, :math:`S_u` from NED/FRD deviations to ENU/FLU ones (spec 1.6).

    Position :math:`T_W`, body velocity and rates :math:`T_B`, Euler angle (or body-axis error)
    deviations diag(1, -1, -1) (= :math:`T_B`), virtual inputs diag(1, :math:`T_B`) (thrust magnitude
    unchanged), rotor speeds and actuator states of rotor inputs unchanged.
    """
    S = np.eye(n_states)
    S[0:3, 0:3] = T_W
    S[3:6, 3:6] = T_B
    S[6:9, 6:9] = T_B
    S[9:12, 9:12] = T_B
    Su = np.eye(n_inputs)
    if inputs is InputKind.VIRTUAL:
        Su[1:4, 1:4] = T_B
        if n_states > 12:  # lagged wrench states
            S[12:16, 12:16] = Su
    return S, Su


def _to_enu(A, B, x0, u0, form, inputs, n):
    S, Su = frame_transform(n, inputs, B.shape[1])
    Si = np.linalg.inv(S)  # S is a signed permutation: exact
    A2 = S @ A @ Si
    B2 = S @ B @ np.linalg.inv(Su)
    x = S @ x0
    if form is StateForm.EULER:  # angles are affine: psi' = pi/2 - psi (spec 1.6)
        x[EULER] = euler_angles(x0[EULER], Frame.ENU)
    return A2, B2, x, Su @ u0


def central_difference_jacobians(params: VehicleParams, op: OperatingPoint,
                                 rel_step: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    r"""Central differences of the compiled :func:`quadsim.model.dynamics.rhs_euler` at ``op``.

    A reference for :func:`jacobians` (Euler form, NED/FRD); truncation error
    :math:`O(h^2)` with :math:`h=` ``rel_step`` times the scale of each variable.
    """
    from quadsim.model.dynamics import rhs_euler

    def f(x, u):
        out = np.empty(12)
        rhs_euler(np.ascontiguousarray(x), np.ascontiguousarray(u), params.pvec, out)
        return out

    x0 = np.array(op.x, dtype=float)
    u0 = np.array(op.wrench, dtype=float)
    A = np.empty((12, 12))
    B = np.empty((12, 4))
    xs = np.maximum(np.abs(x0), 1.0)
    us = np.full(4, max(abs(u0[0]), 1e-3))
    us[1:] = params.mass * params.gravity * float(np.max(np.linalg.norm(params.rotors.p_BRi_B, axis=1)))
    for j in range(12):
        h = rel_step * xs[j]
        e = np.zeros(12)
        e[j] = h
        A[:, j] = (f(x0 + e, u0) - f(x0 - e, u0)) / (2 * h)
    for j in range(4):
        h = rel_step * us[j]
        e = np.zeros(4)
        e[j] = h
        B[:, j] = (f(x0, u0 + e) - f(x0, u0 - e)) / (2 * h)
    return A, B


def state_in_frame(x: np.ndarray, frame: Frame | str) -> np.ndarray:
    """A 12-state Euler-form state (NED/FRD) in ``frame``'s axes (spec 1.6; angles affine)."""
    frame = Frame(frame)
    if frame is Frame.NED:
        return np.array(x, dtype=float)
    S, _ = frame_transform(12, InputKind.ROTOR, 1)
    out = S @ np.asarray(x, dtype=float)
    out[6:9] = euler_angles(np.asarray(x, dtype=float)[6:9], Frame.ENU)
    return out
