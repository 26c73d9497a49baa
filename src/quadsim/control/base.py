"""The controller interface: a pure step with explicit state, and the compiled built-in dispatch.

A controller is anything with

* ``rate_hz`` - its update rate [Hz] (commands are held between updates: zero-order hold);
* ``init()`` - the initial controller state (any value; built-ins use a float64 vector);
* ``step(t, x, ref, c) -> (wrench, c_next)`` - ``t`` [s], ``x`` the measured 13-state
  quaternion-form state (NED/FRD, :mod:`quadsim.model.state`), ``ref`` a :class:`FlatRef`,
  ``c`` the state returned by the previous step; ``wrench`` = (T [N], tau_x, tau_y, tau_z [N m])
  in body axes, allocated to the rotors by :mod:`quadsim.control.allocation`.

The step must not keep hidden state (style guide R7): everything it needs next time is in
``c_next``. Built-in controllers (:class:`BuiltinController`) also run compiled inside
:func:`quadsim.sim.closedloop.fly_closed_kernel` through :func:`controller_step` (inputs :class:`ControllerInputs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numba import njit
from numba.extending import overload

from quadsim.control.geometric import geometric_step
from quadsim.control.layout import CS_SAT, CS_SIZE, CtrlKind
from quadsim.control.lqr import lqr_step
from quadsim.control.pid import pid_step
from quadsim.inline import inlined
from quadsim.traj.flat import (NREF, REF_ACC, REF_JERK, REF_POS, REF_SNAP, REF_VEL, REF_YAW, REF_YAWACC,
                               REF_YAWRATE)


@dataclass(frozen=True)
class FlatRef:
    """The reference at one instant (NED, SI): what a controller's ``step`` receives as ``ref``."""

    pos: np.ndarray  # m
    vel: np.ndarray  # m/s
    acc: np.ndarray  # m/s^2
    jerk: np.ndarray  # m/s^3
    snap: np.ndarray  # m/s^4
    yaw: float  # rad
    yaw_rate: float  # rad/s
    yaw_acc: float  # rad/s^2
    vector: np.ndarray = field(repr=False)  # the packed NREF-vector (layout quadsim.traj.flat.REF_*)

    @classmethod
    def from_vector(cls, r: np.ndarray) -> FlatRef:
        """View of a packed reference vector (shape (NREF,))."""
        r = np.array(r, dtype=np.float64).reshape(NREF)
        r.setflags(write=False)
        return cls(pos=r[REF_POS], vel=r[REF_VEL], acc=r[REF_ACC], jerk=r[REF_JERK], snap=r[REF_SNAP],
                   yaw=float(r[REF_YAW]), yaw_rate=float(r[REF_YAWRATE]), yaw_acc=float(r[REF_YAWACC]), vector=r)


class Controller(Protocol):
    """What the closed loop needs from a controller (see the module docstring)."""

    rate_hz: float

    def init(self) -> Any: ...

    def step(self, t: float, x: np.ndarray, ref: FlatRef, c: Any) -> tuple[np.ndarray, Any]: ...


_PID = int(CtrlKind.PID)
_LQR = int(CtrlKind.LQR)


@njit(cache=True, error_model="numpy")
def controller_step(kind: int, t: float, x: np.ndarray, ref: np.ndarray, gains: np.ndarray, cs: np.ndarray,
                    wrench: np.ndarray) -> None:
    """Compiled dispatch on :class:`~quadsim.control.layout.CtrlKind`; ``cs`` is updated in place."""
    if kind == _PID:
        pid_step(t, x, ref, gains, cs, wrench)
    elif kind == _LQR:
        lqr_step(t, x, ref, gains, cs, wrench)
    else:
        geometric_step(t, x, ref, gains, cs, wrench)


class ControllerInputs(NamedTuple):
    """A built-in controller as the compiled closed loop reads it (stacked over vehicles in a batch).

    The kind is in the type as well (:class:`PIDInputs`, :class:`LQRInputs`,
    :class:`GeometricInputs`, made by :func:`controller_arrays`), so a compiled loop compiles only
    its controller (:func:`builtin_step`); this generic form dispatches on ``kind`` at run time.
    """

    kind: int  # CtrlKind code
    gains: np.ndarray  # packed gain vector (layout quadsim.control.layout)
    state: np.ndarray  # (CS_SIZE,) controller state: initial on entry, final on return


class PIDInputs(NamedTuple):
    """:class:`ControllerInputs` of the PID controller."""

    kind: int
    gains: np.ndarray
    state: np.ndarray


class LQRInputs(NamedTuple):
    """:class:`ControllerInputs` of the LQR controller."""

    kind: int
    gains: np.ndarray
    state: np.ndarray


class GeometricInputs(NamedTuple):
    """:class:`ControllerInputs` of the geometric controller."""

    kind: int
    gains: np.ndarray
    state: np.ndarray


_INPUTS = {CtrlKind.PID: PIDInputs, CtrlKind.LQR: LQRInputs, CtrlKind.GEOMETRIC: GeometricInputs}
_STEP = {PIDInputs: pid_step, LQRInputs: lqr_step, GeometricInputs: geometric_step}


def controller_arrays(kind: int, gains: np.ndarray, state: np.ndarray):
    """The kind's :class:`ControllerInputs` class holding ``gains`` and ``state`` (one vehicle or stacked)."""
    return _INPUTS[CtrlKind(kind)](int(kind), gains, state)


def builtin_step(ctrl, t: float, x: np.ndarray, ref: np.ndarray, wrench: np.ndarray) -> None:
    """One update of the built-in controller ``ctrl`` (``ctrl.state`` in place) into ``wrench``.

    Compiled, the controller is chosen by the type of ``ctrl`` (no other kind is compiled).
    """
    controller_step(ctrl.kind, t, x, ref, ctrl.gains, ctrl.state, wrench)


@overload(builtin_step, jit_options={"error_model": "numpy"}, inline="always")
def _builtin_step(ctrl, t, x, ref, wrench):
    step = _STEP.get(getattr(ctrl, "instance_class", None))
    if step is None:
        def generic(ctrl, t, x, ref, wrench):
            controller_step(ctrl.kind, t, x, ref, ctrl.gains, ctrl.state, wrench)
        return generic

    def impl(ctrl, t, x, ref, wrench):
        step(t, x, ref, ctrl.gains, ctrl.state, wrench)
    return impl


_STEP_INLINE = {cls: inlined(step) for cls, step in _STEP.items()}


def builtin_step_inline(ctrl, t: float, x: np.ndarray, ref: np.ndarray, wrench: np.ndarray) -> None:
    """:func:`builtin_step` with the controller inlined into the calling kernel (:func:`quadsim.inline.inlined`)."""
    controller_step(ctrl.kind, t, x, ref, ctrl.gains, ctrl.state, wrench)


@overload(builtin_step_inline, jit_options={"error_model": "numpy"}, inline="always")
def _builtin_step_inline(ctrl, t, x, ref, wrench):
    step = _STEP_INLINE[ctrl.instance_class]

    def impl(ctrl, t, x, ref, wrench):
        step(t, x, ref, ctrl.gains, ctrl.state, wrench)
    return impl


def controller_row(ctrls, i: int):
    """Vehicle ``i`` of stacked controller inputs, with its own copy of the state."""
    return type(ctrls)(ctrls.kind, ctrls.gains[i], ctrls.state[i].copy())


@overload(controller_row)
def _controller_row(ctrls, i):
    cls = ctrls.instance_class

    def impl(ctrls, i):
        return cls(ctrls.kind, ctrls.gains[i], ctrls.state[i].copy())
    return impl


def controller_with(ctrls, gains: np.ndarray, state: np.ndarray):
    """Controller inputs of the kind of ``ctrls`` holding ``gains`` and ``state`` (one vehicle's buffers)."""
    return type(ctrls)(ctrls.kind, gains, state)


@overload(controller_with)
def _controller_with(ctrls, gains, state):
    cls = ctrls.instance_class

    def impl(ctrls, gains, state):
        return cls(ctrls.kind, gains, state)
    return impl


@dataclass(frozen=True, kw_only=True)
class BuiltinController:
    """A built-in controller: kind, typed gains and their packed vector, and its rate.

    Build with :func:`quadsim.control.make_controller`. Its :meth:`step` is the same compiled
    function the fast closed loop calls, so the Python loop and the kernel agree to the bit.
    """

    kind: CtrlKind
    gains: Any = field(repr=False)  # PIDGains, LQRGains or GeometricGains
    vector: np.ndarray = field(repr=False)  # packed gain vector
    rate_hz: float = 500.0

    def __post_init__(self) -> None:
        v = np.array(self.vector, dtype=np.float64)
        v.setflags(write=False)
        object.__setattr__(self, "vector", v)

    def init(self) -> np.ndarray:
        """Initial controller state: zeros, shape (CS_SIZE,)."""
        return np.zeros(CS_SIZE)

    def step(self, t: float, x: np.ndarray, ref: FlatRef, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One update; returns (wrench (4,), next state). ``c`` is not modified."""
        c_next = np.array(c, dtype=np.float64, copy=True)
        wrench = np.empty(4)
        controller_step(int(self.kind), float(t), np.ascontiguousarray(x, dtype=np.float64), ref.vector,
                        self.vector, c_next, wrench)
        return wrench, c_next

    @staticmethod
    def with_saturation(c: np.ndarray, saturated: bool) -> np.ndarray:
        """State ``c`` told whether the previous command saturated (anti-windup input)."""
        c = np.array(c, dtype=np.float64, copy=True)
        c[CS_SAT] = 1.0 if saturated else 0.0
        return c


def controller_inputs(controller: BuiltinController) -> ControllerInputs:
    """The kernel input of ``controller``: kind, gain vector and a fresh initial state (:func:`controller_arrays`)."""
    return controller_arrays(int(controller.kind), controller.vector, controller.init())
