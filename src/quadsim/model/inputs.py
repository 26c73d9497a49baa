"""Open-loop rotor commands as piecewise-linear tables of time (scenario ``[input]``).

A table has K rows at strictly increasing times; between rows the command is interpolated
linearly, before the first row the first row holds and after the last row the last row holds.
A constant command is a one-row table. Rows are rotor speeds [rad/s] or rotor thrusts [N]; the
kernel evaluates the squared rotor speed at any time, so the integrators sample the input at
every stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numba import njit


class InputKind(IntEnum):
    """What the table rows hold."""

    ROTOR_SPEED = 0  # rad/s
    ROTOR_THRUST = 1  # N


_SPEED = int(InputKind.ROTOR_SPEED)


@dataclass(frozen=True, kw_only=True)
class RotorCommand:
    """A piecewise-linear rotor command table."""

    times: np.ndarray = field(metadata={"unit": "s", "shape": "(K,)"})
    values: np.ndarray = field(metadata={"unit": "rad/s or N", "shape": "(K, N)"})
    kind: InputKind

    def __post_init__(self) -> None:
        t = np.array(self.times, dtype=np.float64).reshape(-1)
        v = np.array(self.values, dtype=np.float64).reshape(len(t), -1)
        if len(t) > 1 and not np.all(np.diff(t) > 0):
            raise ValueError("times must increase strictly")
        if np.any(v < 0):
            raise ValueError("commands must be >= 0")
        for name, arr in (("times", t), ("values", v)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


@njit(cache=True)
def table_segment(t: float, times: np.ndarray) -> tuple:
    """Rows (i0, i1) around ``t`` and the interpolation weight ``a`` in [0, 1) of a time table.

    Before the first row and after the last the end row holds (i0 == i1, a = 0). At the first row's
    time itself the first segment applies (a = 0), so its slope (the rotor acceleration of a speed
    table) is seen from the table's start on.
    """
    n_rows = times.shape[0]
    if n_rows == 1 or t < times[0]:
        return 0, 0, 0.0
    if t >= times[n_rows - 1]:
        return n_rows - 1, n_rows - 1, 0.0
    lo, hi = 0, n_rows - 1  # binary search: times[lo] <= t < times[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo, hi, (t - times[lo]) / (times[hi] - times[lo])


@njit(cache=True)
def rotor_speed_sq(
    t: float, times: np.ndarray, values: np.ndarray, kind: int, k_F: np.ndarray, out: np.ndarray
) -> None:
    """Squared rotor speeds [(rad/s)^2] commanded at time ``t`` [s].

    Parameters
    ----------
    t : float
        Time [s].
    times : ndarray, shape (K,)
        Row times [s], strictly increasing.
    values : ndarray, shape (K, N)
        Rotor speeds [rad/s] (``kind`` 0) or rotor thrusts [N] (``kind`` 1).
    kind : int
        :class:`InputKind` code.
    k_F : ndarray, shape (N,)
        Thrust coefficients [N/(rad/s)^2], used to turn thrusts into speeds: w^2 = T / k_F.
    out : ndarray, shape (N,)
        Output: squared rotor speeds.
    """
    n = values.shape[1]
    i0, i1, a = table_segment(t, times)
    for i in range(n):
        c = values[i0, i] + a * (values[i1, i] - values[i0, i])
        if kind == _SPEED:
            out[i] = c * c
        else:
            out[i] = c / k_F[i]


@njit(cache=True)
def rotor_speed_and_rate(t: float, times: np.ndarray, values: np.ndarray, kind: int, k_F: np.ndarray,
                         w_out: np.ndarray, rate_out: np.ndarray) -> None:
    r"""Commanded rotor speeds [rad/s] at ``t`` and their time derivative [rad/s^2] (the table's slope).

    Speed rows: :math:`\dot\omega_c` is the slope of the current segment (0 outside the table and
    for a one-row table). Thrust rows: :math:`\omega_c=\sqrt{T_c/k_F}`,
    :math:`\dot\omega_c=\dot T_c/(2k_F\omega_c)` (0 where :math:`\omega_c = 0`). Used for the rotor
    acceleration torque (spec 5.4) when the rotor speeds are not states.
    """
    i0, i1, a = table_segment(t, times)
    dt = times[i1] - times[i0]
    for i in range(values.shape[1]):
        c = values[i0, i] + a * (values[i1, i] - values[i0, i])
        slope = (values[i1, i] - values[i0, i]) / dt if i1 != i0 else 0.0
        if kind == _SPEED:
            w_out[i] = c
            rate_out[i] = slope
        else:
            w = math.sqrt(c / k_F[i]) if k_F[i] > 0 else 0.0
            w_out[i] = w
            rate_out[i] = slope / (2.0 * k_F[i] * w) if w > 0 else 0.0


def rotor_speeds_at(command: RotorCommand, k_F: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rotor speeds [rad/s], shape (len(t), N), of ``command`` at the times ``t`` [s].

    A one-row (constant) command is sampled once and repeated; a table is sampled at every time
    by :func:`rotor_speeds_sq_at` (one compiled call, not one call per row).
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    if command.times.shape[0] == 1:
        row = np.empty(command.values.shape[1])
        rotor_speed_sq(0.0, command.times, command.values, int(command.kind), k_F, row)
        return np.repeat(np.sqrt(row)[None, :], len(t), axis=0)
    out = np.empty((len(t), command.values.shape[1]))
    rotor_speeds_sq_at(t, command.times, command.values, int(command.kind), k_F, out)
    return np.sqrt(out)


@njit(cache=True)
def rotor_speeds_sq_at(t: np.ndarray, times: np.ndarray, values: np.ndarray, kind: int, k_F: np.ndarray,
                       out: np.ndarray) -> None:
    """Row ``j`` of ``out`` (len(t), N): :func:`rotor_speed_sq` at ``t[j]`` [s]."""
    for j in range(t.shape[0]):
        rotor_speed_sq(t[j], times, values, kind, k_F, out[j])


#: Crazyflie 2.0 maps of model-spec section 10 (Foerster 2015), PWM u in [0, 65535].
CF_PWM_MAX = 65535.0
CF_SPEED_MAP = (0.04076521, 380.8359)  # omega = a u + b [rad/s]
CF_THRUST_MAP = (2.130295e-11, 1.032633e-6, 5.484560e-4)  # f = a u^2 + b u + c [N]
#: F450 throttle map of model-spec section 10 (RflySim / Quan 2017): omega = a sigma + b [rad/s].
F450_SPEED_MAP = (1148.0, -141.4)


def throttle_to_command(throttle_map: str, sigma: np.ndarray, speed_max: float | None = None
                        ) -> tuple[np.ndarray, InputKind]:
    r"""Rotor command rows from normalised throttle :math:`\sigma\in[0,1]` through a thrust curve.

    ``"linear"``: :math:`\omega=\sigma\,\omega_{\max}`; ``"f450"``: :math:`\omega=\max(0, 1148\sigma-141.4)`;
    ``"crazyflie2-speed"``: :math:`\omega=0.04076521\,u+380.8359`, :math:`u=65535\sigma`;
    ``"crazyflie2-thrust"``: :math:`f=2.130295\cdot10^{-11}u^2+1.032633\cdot10^{-6}u+5.484560\cdot10^{-4}` N
    (model-spec section 10). Returns (values, kind): speeds [rad/s] or thrusts [N]; the command table
    then interpolates linearly in that quantity between rows.
    """
    s = np.asarray(sigma, dtype=np.float64)
    if throttle_map == "linear":
        return s * float(speed_max), InputKind.ROTOR_SPEED
    if throttle_map == "f450":
        a, b = F450_SPEED_MAP
        return np.maximum(a * s + b, 0.0), InputKind.ROTOR_SPEED
    u = CF_PWM_MAX * s
    if throttle_map == "crazyflie2-speed":
        a, b = CF_SPEED_MAP
        return a * u + b, InputKind.ROTOR_SPEED
    if throttle_map == "crazyflie2-thrust":
        a, b, c = CF_THRUST_MAP
        return a * u * u + b * u + c, InputKind.ROTOR_THRUST
    raise ValueError(f"unknown throttle map {throttle_map!r}")
