r"""From a flight-data table to the smoothed signals and derivatives the estimators need.

Every channel is resampled onto one uniform grid (the log's median step) and passed through the
same zero-phase Savitzky-Golay filter (A. Savitzky and M. J. E. Golay, "Smoothing and
differentiation of data by simplified least squares procedures", Anal. Chem. 36(8), 1964): a
local polynomial of degree ``order`` fitted over ``window`` [s], evaluated at its centre, and
then differentiated by central differences (same response on both sides of an equation, up to
:math:`\sin(2\pi f\Delta t)/(2\pi f\Delta t)`, 0.3 % at 10 Hz and 500 Hz sampling). Angular
acceleration is the first derivative of the gyro; world velocity is the Savitzky-Golay slope of
the logged position (less noisy; the logged velocity estimate is a few per cent off, data README).
Because the same linear filter acts on the measured and on the
modelled side of each equation, its smoothing does not bias a linear fit; being symmetric, it
adds no delay. ``edge`` [s] is cut at both ends, where the filter is one-sided; gaps are bridged by linear
interpolation on the uniform grid. Samples before the first (after the last) at which every required
channel is finite are left out.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.signal import savgol_filter

from quadsim.model.rotation import rotate_rows_by_quat

REQUIRED = ("p_W", "q_WB", "w_B", "f_B", "omega")


@dataclass(frozen=True)
class Smoothing:
    """The Savitzky-Golay filter of the identification: ``window`` [s], polynomial ``order``."""

    window: float = 0.05
    order: int = 2

    def taps(self, dt: float) -> int:
        """Odd window length in samples for a step ``dt`` [s] (at least order + 2)."""
        n = max(int(round(self.window / dt)), self.order + 2)
        return n + 1 - n % 2

    def smooth(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Smoothed ``x`` (n, ...) along axis 0."""
        return savgol_filter(x, self.taps(dt), self.order, deriv=0, axis=0, mode="interp")

    def derivative(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Time derivative of ``x`` (n, ...) along axis 0 [unit/s]: the central difference of the
        smoothed signal, so that derivatives and smoothed signals share the filter's response (a
        Savitzky-Golay derivative filter has another gain than its smoothing filter, which would bias
        J = torque / angular acceleration by several per cent)."""
        return np.gradient(self.smooth(x, dt), dt, axis=0)

    def slope(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Time derivative of ``x`` by the Savitzky-Golay derivative filter (the local polynomial's
        slope): far less noise than :meth:`derivative`, but another gain; used for the velocity from
        positions, which enters the fits only at low frequency and is the initial state of a prediction."""
        return savgol_filter(x, self.taps(dt), self.order, deriv=1, delta=dt, axis=0, mode="interp")


@dataclass(frozen=True)
class Signals:
    """One flight on a uniform grid, smoothed, NED/FRD, SI; rows are samples.

    ``v_B`` is the body velocity from the differentiated position (the air-relative velocity in
    still air), ``dw_B`` the angular acceleration, ``domega`` the rotor accelerations.
    """

    name: str
    t: np.ndarray  # (n,) s
    p_W: np.ndarray  # (n, 3) m
    q_WB: np.ndarray  # (n, 4)
    v_W: np.ndarray  # (n, 3) m/s
    v_B: np.ndarray  # (n, 3) m/s
    w_B: np.ndarray  # (n, 3) rad/s
    dw_B: np.ndarray  # (n, 3) rad/s^2
    f_B: np.ndarray  # (n, 3) m/s^2
    omega: np.ndarray  # (n, N) rad/s
    domega: np.ndarray  # (n, N) rad/s^2
    motor_cmd: np.ndarray | None  # (n, N) 0..1
    vbat: np.ndarray | None  # (n,) V
    raw_omega: np.ndarray  # (n, N) rad/s, resampled but unsmoothed (the validation input)
    raw_w_B: np.ndarray  # (n, 3) rad/s, unsmoothed gyro
    raw_f_B: np.ndarray  # (n, 3) m/s^2, unsmoothed accelerometer

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def delayed_rotors(self, delay: float) -> Signals:
        """The same flight with the rotor channels read ``delay`` [s] later: omega(t - delay)
        (aligns rotor speeds with IMU channels that lag them by ``delay``, e.g. a gyro low-pass)."""
        if delay == 0.0:
            return self
        shift = lambda a: np.column_stack([np.interp(self.t - delay, self.t, a[:, k])  # noqa: E731
                                           for k in range(a.shape[1])])
        return replace(self, omega=shift(self.omega), domega=shift(self.domega), raw_omega=shift(self.raw_omega))

    def rows(self, t0: float, t1: float) -> np.ndarray:
        """Boolean mask of the samples with t0 <= t < t1."""
        return (self.t >= t0) & (self.t < t1)


def _missing(flight) -> list[str]:
    return [c for c in REQUIRED if getattr(flight, c, None) is None]


def check_channels(flight) -> None:
    """Raise ValueError naming the flight and the channels the identification needs but it lacks."""
    miss = _missing(flight)
    if miss:
        raise ValueError(f"flight {flight.name}: channels {', '.join(miss)} missing (identification needs "
                         f"{', '.join(REQUIRED)})")


def _finite_span(flight) -> slice:
    """The samples from the first to the last at which every :data:`REQUIRED` channel is finite.

    Readers mark invalid samples NaN (PX4 flags the position invalid for the first seconds of a
    flight): the smoothing filter's edge fits cannot take them, so the ends are cut; NaN samples
    inside stay NaN and the estimators drop the rows they touch. ValueError naming the flight if
    no such sample exists.
    """
    n = len(flight.t)
    ok = np.ones(n, dtype=bool)
    for c in REQUIRED:
        ok &= np.all(np.isfinite(np.asarray(getattr(flight, c), dtype=float).reshape(n, -1)), axis=1)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        raise ValueError(f"flight {flight.name}: no sample where {', '.join(REQUIRED)} are all finite")
    return slice(int(idx[0]), int(idx[-1]) + 1)


def _resample(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        return np.interp(grid, t, x)
    return np.column_stack([np.interp(grid, t, x[:, k]) for k in range(x.shape[1])])


def flight_signals(flight, smoothing: Smoothing = Smoothing(), edge: float = 0.1) -> Signals:
    """Resample, smooth and differentiate one flight (:class:`~quadsim.flightlog.FlightData` fields).

    Quaternion signs are made continuous before resampling; smoothed quaternions are renormalised.
    """
    check_channels(flight)
    span = _finite_span(flight)
    col = lambda a: None if a is None else np.asarray(a, dtype=float)[span]  # noqa: E731
    flight = replace(flight, **{c: col(getattr(flight, c)) for c in ("t", *REQUIRED, "v_W", "motor_cmd", "vbat")})
    t = np.asarray(flight.t, dtype=float)
    dt = float(np.median(np.diff(t)))
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt)) + 1)
    q = np.array(flight.q_WB, dtype=float)
    flip = np.concatenate([[1.0], np.nan_to_num(np.sign(np.sum(q[1:] * q[:-1], axis=1)))])
    q *= np.cumprod(np.where(flip == 0, 1.0, flip))[:, None]
    sm = smoothing
    p = _resample(t, flight.p_W, grid)
    qg = sm.smooth(_resample(t, q, grid), dt)
    qg /= np.linalg.norm(qg, axis=1, keepdims=True)
    v_W = sm.slope(p, dt)
    v_B = rotate_rows_by_quat(qg * np.array([1.0, -1.0, -1.0, -1.0]), v_W)  # R^T v_W: conjugate quaternion
    w_raw = _resample(t, flight.w_B, grid)
    f_raw = _resample(t, flight.f_B, grid)
    om_raw = _resample(t, flight.omega, grid)
    cmd = None if getattr(flight, "motor_cmd", None) is None else sm.smooth(_resample(t, flight.motor_cmd, grid), dt)
    vb = None if getattr(flight, "vbat", None) is None else sm.smooth(_resample(t, flight.vbat, grid), dt)
    n_edge = int(round(edge / dt))
    keep = slice(n_edge, len(grid) - n_edge)
    cut = lambda a: None if a is None else np.ascontiguousarray(a[keep])  # noqa: E731
    return Signals(name=flight.name, t=cut(grid), p_W=cut(sm.smooth(p, dt)), q_WB=cut(qg), v_W=cut(v_W),
                   v_B=cut(v_B), w_B=cut(sm.smooth(w_raw, dt)), dw_B=cut(sm.derivative(w_raw, dt)),
                   f_B=cut(sm.smooth(f_raw, dt)), omega=cut(sm.smooth(om_raw, dt)),
                   domega=cut(sm.derivative(om_raw, dt)), motor_cmd=cut(cmd), vbat=cut(vb),
                   raw_omega=cut(om_raw), raw_w_B=cut(w_raw), raw_f_B=cut(f_raw))
