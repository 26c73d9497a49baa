"""Closed-loop metrics: step-response and tracking figures of merit, and pass/fail against limits.

All metrics are plain floats in SI units (tilt in degrees, overshoot in percent, as named),
computed from a :class:`~quadsim.sim.result.SimResult` with the reference columns
``x_ref, y_ref, z_ref, yaw_ref`` (the closed-loop contract), so they can be recomputed from
saved files.

Step responses (one entry per stepped axis ``x``, ``y``, ``z``, ``yaw`` and step ``k``, keys
``step{k}.{axis}.{metric}``), for a reference that jumps from ``y0`` to ``y1`` at ``t0`` and holds
until the next step or the end:

* ``rise_time`` [s]: first crossing of 10 % to first crossing of 90 % of the step;
* ``settling_time`` [s]: from ``t0`` until the response stays within 2 % of the step size
  (:data:`SETTLING_BAND`) of ``y1`` (nan if it never does within the window);
* ``overshoot`` [%]: largest excursion beyond ``y1`` in the step direction, percent of the step;
* ``steady_state_error`` [m or rad]: mean |y - y1| over the last :data:`STEADY_FRACTION` of the window.

Tracking (whole run): ``rms_position_error``, ``max_position_error``, ``final_position_error`` [m]
(Euclidean), ``max_tilt_deg`` (angle of the body z axis from vertical), ``saturation_time`` [s] and
``saturation_fraction`` (time with a rotor at a speed limit), ``control_effort`` [rad/s]: RMS over
time and rotors of the rotor-speed deviation from hover, ``min_altitude`` [m] (-z, NED).
"""

from __future__ import annotations

import math

import numpy as np

from quadsim.sim.result import REF_POSITION, REF_YAW

from quadsim.control.allocation import SAT_TOL
from quadsim.model.frames import wrap_angle as _wrap

#: Settling band, fraction of the step size.
SETTLING_BAND = 0.02
#: Fraction of a step window averaged for the steady-state error.
STEADY_FRACTION = 0.1
#: Steps smaller than this [m or rad] are not analysed (no step on that axis).
MIN_STEP = 1e-9
#: Reference columns of a closed-loop trajectory.
REF_COLUMNS = REF_POSITION + (REF_YAW,)


def step_response(t: np.ndarray, y: np.ndarray, y0: float, y1: float) -> dict[str, float]:
    """Rise time, settling time, overshoot and steady-state error of one step window (module docstring)."""
    step = y1 - y0
    s = (y - y0) / step  # normalized: 0 before, 1 at the target
    t0 = t[0]
    i10 = np.flatnonzero(s >= 0.1)
    i90 = np.flatnonzero(s >= 0.9)
    rise = float(t[i90[0]] - t[i10[0]]) if len(i10) and len(i90) else math.nan
    out = np.flatnonzero(np.abs(s - 1.0) > SETTLING_BAND)
    if len(out) == 0:
        settle = 0.0
    elif out[-1] == len(t) - 1:
        settle = math.nan
    else:
        settle = float(t[out[-1] + 1] - t0)
    overshoot = float(max(0.0, (s.max() - 1.0) * 100.0))
    n_tail = max(1, int(round(STEADY_FRACTION * len(t))))
    sse = float(np.mean(np.abs(y[-n_tail:] - y1)))
    return {"rise_time": rise, "settling_time": settle, "overshoot": overshoot, "steady_state_error": sse}


def step_metrics(result) -> dict[str, float]:
    """Step-response metrics of every stepped axis (keys ``step{k}.{axis}.{metric}``).

    A step is a jump of the reference between consecutive rows; the first window starts at
    t = 0 if the vehicle starts away from the first setpoint.
    """
    t = result.t
    out: dict[str, float] = {}
    axes = (("x", "x_ref"), ("y", "y_ref"), ("z", "z_ref"), ("yaw", "yaw_ref"))
    R = np.column_stack([result[c] for _, c in axes])
    jumps = np.flatnonzero(np.any(np.abs(np.diff(R, axis=0)) > MIN_STEP, axis=1)) + 1
    starts = [0] + [int(j) for j in jumps]
    ends = starts[1:] + [len(t)]
    k = 0
    for i0, i1 in zip(starts, ends):
        if i1 - i0 < 3:
            continue
        stepped = False
        for a, (name, ref) in enumerate(axes):
            y = result[name][i0:i1]
            y1 = float(R[i0, a])
            y0 = float(R[i0 - 1, a]) if i0 > 0 else float(y[0])
            if name == "yaw":
                y = y1 + _wrap(y - y1)
                y0 = y1 + float(_wrap(np.array(y0 - y1)))
            if abs(y1 - y0) <= MIN_STEP:
                continue
            stepped = True
            for m, v in step_response(t[i0:i1], y, y0, y1).items():
                out[f"step{k + 1}.{name}.{m}"] = v
        k += stepped
    return out


def tracking_metrics(result, omega_min: float | np.ndarray, omega_max: float | np.ndarray,
                     omega_hover: float | np.ndarray) -> dict[str, float]:
    """Whole-run tracking metrics (module docstring); speeds in rad/s."""
    t = result.t
    P = np.column_stack([result[c] for c in ("x", "y", "z")])
    Pr = np.column_stack([result[c] for c in ("x_ref", "y_ref", "z_ref")])
    e = np.linalg.norm(P - Pr, axis=1)
    n = result.n_rotors
    W = np.column_stack([result[f"omega_{i + 1}"] for i in range(n)])
    lo = np.broadcast_to(np.asarray(omega_min, float), (n,))
    hi = np.broadcast_to(np.asarray(omega_max, float), (n,))
    tol = SAT_TOL * hi + 1e-9
    at_limit = np.any((W <= lo + tol) | (W >= hi - tol), axis=1)
    dt = np.diff(t)
    sat_time = float(np.sum(dt * at_limit[:-1])) if len(t) > 1 else 0.0
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    qx, qy = result["qx"], result["qy"]
    cos_tilt = np.clip(1.0 - 2.0 * (qx * qx + qy * qy), -1.0, 1.0)  # R_33 = z_B . z_W (frame-independent)
    dev = W - np.broadcast_to(np.asarray(omega_hover, float), (n,))
    up = -1.0 if result.frame == "NED" else 1.0
    return {
        "rms_position_error": float(np.sqrt(np.mean(e * e))),
        "max_position_error": float(e.max()),
        "final_position_error": float(e[-1]),
        "max_tilt_deg": float(np.degrees(np.arccos(cos_tilt)).max()),
        "saturation_time": sat_time,
        "saturation_fraction": sat_time / duration if duration > 0 else 0.0,
        "control_effort": float(np.sqrt(np.mean(dev * dev))),
        "min_altitude": float((up * result["z"]).min()),
    }


#: limit key -> (metric key or prefix, comparison, unit) for :func:`check_limits`.
_LIMITS = {
    "max_position_error": ("max_position_error", "m"),
    "max_rms_position_error": ("rms_position_error", "m"),
    "max_final_position_error": ("final_position_error", "m"),
    "max_tilt_deg": ("max_tilt_deg", "deg"),
    "max_saturation_time": ("saturation_time", "s"),
    "max_settling_time": (".settling_time", "s"),
    "max_overshoot": (".overshoot", "%"),
    "max_steady_state_error": (".steady_state_error", ""),
}


def check_limits(metrics: dict[str, float], limits: dict[str, float | None]) -> list[str]:
    """Violations of ``limits`` (``[limits]`` keys) by ``metrics``: one line per violated limit.

    ``max_*`` limits fail when the metric exceeds them (a nan settling time fails);
    ``min_altitude`` fails when the lowest altitude is below it. Step limits apply to every
    stepped axis.
    """
    out = []
    for key, lim in limits.items():
        if lim is None:
            continue
        if key == "min_altitude":
            v = metrics.get("min_altitude")
            if v is not None and v < lim:
                out.append(f"min_altitude: lowest altitude {v:.4g} m < {lim:g} m")
            continue
        name, unit = _LIMITS[key]
        names = [k for k in metrics if k.endswith(name)] if name.startswith(".") else [name]
        for k in names:
            v = metrics.get(k)
            if v is None:
                continue
            if math.isnan(v) or v > lim:
                shown = "never settled" if math.isnan(v) else f"{v:.4g}{' ' + unit if unit else ''}"
                out.append(f"{key}: {k} = {shown} > {lim:g}{' ' + unit if unit else ''}")
    return out


def evaluate(result, limits: dict[str, float | None], omega_min, omega_max, omega_hover,
             steps: bool = False) -> tuple[dict[str, float], list[str]]:
    """All metrics of a closed-loop result and the list of violated limits.

    ``steps``: also compute the step-response metrics (for piecewise-constant references only:
    on a smooth reference every row would count as a step).

    Returns
    -------
    (metrics, violations)
        ``metrics`` name -> float (tracking metrics, plus step metrics when the reference has
        steps); ``violations`` one line per violated limit (empty: pass).
    """
    m = tracking_metrics(result, omega_min, omega_max, omega_hover)
    if steps:
        m.update(step_metrics(result))
    return m, check_limits(m, limits)


def closed_loop_violations(result) -> list[str]:
    """Limits of the result's scenario (``[limits]``) that its metrics violate; empty: pass."""
    return check_limits(result.metrics, result.scenario.get("limits", {}))
