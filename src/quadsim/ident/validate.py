r"""Open-loop validation on real flights: predict from a measured state with the measured rotor speeds.

For many windows of each flight (one every ``stride`` seconds), quadsim's plant is started from
the measured state (position, velocity from the differentiated position, attitude, body rates) and
flown open loop with the measured rotor speeds as the ``[input] rotor_speeds`` table, through the
public API only (:func:`quadsim.load_scenario` with a scenario dict, :func:`quadsim.simulate`).
Position and attitude errors at the horizons (default 0.1, 0.2, 0.5 s) are compared with two
baselines from the same initial state:

* constant velocity: :math:`\mathbf p_0+\mathbf v_0h`;
* IMU dead reckoning: attitude from the integrated gyro, position from the twice-integrated
  accelerometer :math:`\ddot{\mathbf p}=R\mathbf f_B+g\mathbf e_3` (strapdown, first-order hold).

The optional per-flight trim (``trim_seconds``) re-estimates the centre-of-mass offset from the
flight's own first seconds (roll and pitch moment equations of :mod:`quadsim.ident.identify` with
every other parameter fixed); windows then start after that calibration span, and predictions
are reported with and without it on the same windows.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.ident.signals import Signals, Smoothing, flight_signals
from quadsim.model.rotation import eulers_from_quats, quat_multiply, normalize_quat

HORIZONS = (0.1, 0.2, 0.5)
METHODS = ("model", "model_trimmed", "constant_velocity", "dead_reckoning")


@dataclass(frozen=True)
class ValidationResult:
    """Errors per window and horizon, and their summary.

    ``errors[method]`` is an array (n_windows, n_horizons, 2): position error [m] and attitude error
    [rad] (angle of the relative rotation); ``windows`` lists (flight, t0 [s]).
    """

    horizons: tuple[float, ...]
    windows: tuple[tuple[str, float], ...]
    errors: dict[str, np.ndarray] = field(repr=False)
    vehicle: str = ""
    trim: dict[str, list[float]] = field(default_factory=dict)
    traces: dict[str, Any] = field(default_factory=dict, repr=False)

    def summary(self) -> dict[str, Any]:
        """Median and 90th percentile per method and horizon (position [m], attitude [deg])."""
        out: dict[str, Any] = {}
        for m, e in self.errors.items():
            out[m] = {f"{h:g}s": {"position_median_m": float(np.median(e[:, k, 0])),
                                  "position_p90_m": float(np.percentile(e[:, k, 0], 90)),
                                  "attitude_median_deg": float(np.degrees(np.median(e[:, k, 1]))),
                                  "attitude_p90_deg": float(np.degrees(np.percentile(e[:, k, 1], 90)))}
                      for k, h in enumerate(self.horizons)}
        return out

    def per_flight(self) -> dict[str, Any]:
        """Position-error median per flight, method and horizon [m]."""
        names = np.array([w[0] for w in self.windows])
        return {f: {m: {f"{h:g}s": float(np.median(e[names == f, k, 0])) for k, h in enumerate(self.horizons)}
                    for m, e in self.errors.items()} for f in dict.fromkeys(names)}

    def table(self) -> str:
        """Markdown table: position median / p90 [cm] and attitude median [deg] per horizon."""
        s = self.summary()
        head = "| method | " + " | ".join(f"{h:g} s: median / p90 [cm], att. [deg]" for h in self.horizons) + " |"
        lines = [head, "|---|" + "---|" * len(self.horizons)]
        for m in s:
            cells = [f"{100 * v['position_median_m']:.2f} / {100 * v['position_p90_m']:.2f}, "
                     f"{v['attitude_median_deg']:.2f}" for v in s[m].values()]
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "horizons_s": list(self.horizons), "windows": len(self.windows),
                "flights": sorted({w[0] for w in self.windows}), "summary": self.summary(),
                "per_flight_position_median_m": self.per_flight(), "trim_com_offset_m": self.trim}

    def save(self, out_dir: str | Path, figures: bool = True) -> dict[str, Path]:
        """Write ``validation.json``, ``validation.md`` and (optionally) figures into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"json": out / "validation.json", "table": out / "validation.md"}
        paths["json"].write_text(json.dumps(self.as_dict(), indent=2) + "\n")
        paths["table"].write_text(f"# Open-loop prediction, {self.vehicle}\n\n{len(self.windows)} windows on "
                                  f"{', '.join(sorted({w[0] for w in self.windows}))}\n\n{self.table()}\n")
        if figures:
            from quadsim.ident.report import validation_figures

            paths.update(validation_figures(self, out))
        return paths


def vehicle_tables(vehicle: Any, flapping: bool = True) -> dict[str, Any]:
    """Scenario tables (NED/FRD) of an :class:`~quadsim.ident.IdentifiedVehicle`, a preset file or a
    preset name."""
    if hasattr(vehicle, "scenario_tables"):
        return vehicle.scenario_tables(flapping)
    from quadsim.io.scenario import preset_dict, preset_tables

    tables = {"vehicle": preset_dict(str(vehicle)), **preset_tables(str(vehicle))}
    if not flapping and "aero" in tables:
        tables["aero"] = {k: v for k, v in tables["aero"].items() if k != "flapping_moment"}
    return tables


def _attitude_error(q_ref: np.ndarray, q: np.ndarray) -> float:
    d = abs(float(np.dot(q_ref, q)) / (np.linalg.norm(q_ref) * np.linalg.norm(q)))
    return 2.0 * math.acos(min(d, 1.0))


def dead_reckoning(sig: Signals, k0: int, steps: int, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """IMU strapdown from sample k0 over ``steps`` samples: positions (steps+1, 3), quaternions (steps+1, 4)."""
    dt = sig.dt
    q = sig.q_WB[k0].copy()
    p, v = sig.p_W[k0].copy(), sig.v_W[k0].copy()
    P, Q = np.empty((steps + 1, 3)), np.empty((steps + 1, 4))
    P[0], Q[0] = p, q
    dq, tmp = np.empty(4), np.empty(4)
    from quadsim.model.rotation import rotation_matrix_from_quat

    for j in range(steps):
        k = k0 + j
        a = rotation_matrix_from_quat(q) @ sig.raw_f_B[k] + np.array([0.0, 0.0, gravity])
        p = p + v * dt + 0.5 * a * dt * dt
        v = v + a * dt
        w = sig.raw_w_B[k]
        ang = float(np.linalg.norm(w)) * dt
        axis = w / np.linalg.norm(w) if ang > 0 else np.zeros(3)
        dq[0], dq[1:] = math.cos(0.5 * ang), math.sin(0.5 * ang) * axis
        quat_multiply(q, dq, tmp)
        q = tmp.copy()
        normalize_quat(q)
        P[j + 1], Q[j + 1] = p, q
    return P, Q


def window_scenario(tables: dict[str, Any], sig: Signals, k0: int, steps: int,
                    com_offset: list[float] | None = None) -> dict[str, Any]:
    """Scenario dict (NED) of one window: measured initial state, measured rotor speeds."""
    e = eulers_from_quats(np.ascontiguousarray(sig.q_WB[k0:k0 + 1]))[0]
    veh = dict(tables["vehicle"])
    if com_offset is not None:
        veh["com_offset"] = list(com_offset)
    t = sig.t[k0:k0 + steps + 1] - sig.t[k0]
    data = {"vehicle": veh,
            "initial": {"position": sig.p_W[k0].tolist(), "velocity": sig.v_W[k0].tolist(), "attitude": e.tolist(),
                        "angular_velocity": sig.w_B[k0].tolist()},
            "input": {"rotor_speeds": np.maximum(sig.omega[k0:k0 + steps + 1], 0.0).tolist(), "times": t.tolist()},
            "simulation": {"duration": float(t[-1]), "dt": sig.dt, "frame": "NED"}}
    for k in ("motors", "aero"):
        if k in tables:
            data[k] = dict(tables[k])
    return data


def trim_offset(sig: Signals, tables: dict[str, Any], preset: str, seconds: float) -> list[float]:
    """Centre-of-mass offset (x, y, 0) [m] from the flight's first ``seconds`` (roll/pitch moment LS)."""
    from quadsim.ident.identify import moment_system, preset_geometry, _stack
    from quadsim.ident.linear import fit_linear

    _, geo, _ = preset_geometry(preset)
    mask = sig.t < sig.t[0] + seconds
    sub = Signals(**{k: (v[mask] if isinstance(v, np.ndarray) and len(v) == len(sig.t) else v)
                     for k, v in sig.__dict__.items()})
    S, flight = _stack([sub], 0.3)
    if len(flight) == 0:
        raise ValueError(f"flight {sig.name}: no usable sample in its first {seconds:g} s for the trim (rotor speeds "
                         "below 30 % of their median or not finite): give --trim 0 or a longer --trim")
    v = tables["vehicle"]
    aero = tables.get("aero", {})
    A3, y3, names = moment_system(S, flight, 1, geo, float(v["thrust_coefficient"]), True)
    known = {"inertia_x": v["inertia"][0], "inertia_y": v["inertia"][1], "inertia_z": v["inertia"][2],
             "torque_coefficient": v["torque_coefficient"],
             "rotor_inertia": tables.get("motors", {}).get("rotor_inertia", 0.0),
             "flapping_moment": aero.get("flapping_moment", 0.0)}
    cols = [k for k, nm in enumerate(names) if nm in known]
    theta = np.array([known[names[k]] for k in cols], dtype=float)
    y = (y3[:, :2] - A3[:, :2, cols] @ theta)
    ci = [names.index("com_offset_x_0"), names.index("com_offset_y_0")]
    n = len(y)
    fit = fit_linear(A3[:, :2, ci].transpose(1, 0, 2).reshape(2 * n, 2), y.T.reshape(2 * n), ("cx", "cy"))
    return [float(fit.theta[0]), float(fit.theta[1]), 0.0]


def validate(flights: Sequence[Any], vehicle: Any, *, horizons: Sequence[float] = HORIZONS, stride: float = 0.25,
             trim_seconds: float | None = 2.0, flapping: bool = True, smoothing: Smoothing = Smoothing(),
             preset: str | None = None, keep_traces: int = 3) -> ValidationResult:
    """Open-loop prediction errors of ``vehicle`` on ``flights`` (module docstring).

    Parameters
    ----------
    vehicle : IdentifiedVehicle, str or Path
        The model: an identification result, a preset file (``vehicle.toml``) or a preset name.
    trim_seconds : float or None
        Calibration span for the per-flight trim; None: no trim (windows start at the beginning).
    preset : str, optional
        Geometry for the trim fit (default: the vehicle itself as a preset).
    keep_traces : int
        Number of windows per flight whose predicted and measured positions are kept for figures.
    """
    from quadsim.io.scenario import load_scenario
    from quadsim.run import simulate

    horizons = tuple(float(h) for h in horizons)
    tables = vehicle_tables(vehicle, flapping)
    gravity = float(tables["vehicle"].get("gravity", 9.80665))
    name = vehicle.preset + " (identified)" if hasattr(vehicle, "scenario_tables") else str(vehicle)
    geo_preset = preset or (vehicle.preset if hasattr(vehicle, "scenario_tables") else str(vehicle))
    H = max(horizons)
    errors = {m: [] for m in METHODS}
    windows, trims, traces = [], {}, {}
    for f in flights:
        sig = flight_signals(f, smoothing)
        dt = sig.dt
        steps = int(round(H / dt))
        hk = [int(round(h / dt)) for h in horizons]
        start = sig.t[0] + (trim_seconds or 0.0)
        trim = trim_offset(sig, tables, geo_preset, trim_seconds) if trim_seconds else None
        if trim is not None:
            trims[sig.name] = trim
        k0s = [k for k in range(0, len(sig.t) - steps - 1, max(int(round(stride / dt)), 1)) if sig.t[k] >= start]
        med = np.median(sig.omega)
        for n_w, k0 in enumerate(k0s):
            if np.any(sig.omega[k0:k0 + steps + 1] < 0.3 * med):
                continue
            meas_p, meas_q = sig.p_W[k0:k0 + steps + 1], sig.q_WB[k0:k0 + steps + 1]
            row = {}
            for m, com in (("model", None), ("model_trimmed", trim)):
                if m == "model_trimmed" and trim is None:
                    continue
                res = simulate(load_scenario(window_scenario(tables, sig, k0, steps, com)))
                P = np.column_stack([res["x"], res["y"], res["z"]])
                Q = np.column_stack([res["qw"], res["qx"], res["qy"], res["qz"]])
                row[m] = [(np.linalg.norm(P[j] - meas_p[j]), _attitude_error(meas_q[j], Q[j])) for j in hk]
                if m == "model" and n_w < keep_traces:
                    traces.setdefault(sig.name, []).append({"t": (sig.t[k0:k0 + steps + 1] - sig.t[k0]).tolist(),
                                                            "measured": meas_p.tolist(), "predicted": P.tolist()})
            P = sig.p_W[k0] + np.outer(sig.t[k0:k0 + steps + 1] - sig.t[k0], sig.v_W[k0])
            row["constant_velocity"] = [(np.linalg.norm(P[j] - meas_p[j]), _attitude_error(meas_q[j], meas_q[0]))
                                        for j in hk]
            P, Q = dead_reckoning(sig, k0, steps, gravity)
            row["dead_reckoning"] = [(np.linalg.norm(P[j] - meas_p[j]), _attitude_error(meas_q[j], Q[j])) for j in hk]
            for m, v in row.items():
                errors[m].append(v)
            windows.append((sig.name, float(sig.t[k0])))
    if not windows:
        raise ValueError("validate: no window fits the flights (too short for the horizon, or rotors stopped)")
    errs = {m: np.array(v, dtype=float) for m, v in errors.items() if v}
    return ValidationResult(horizons=horizons, windows=tuple(windows), errors=errs, vehicle=name, trim=trims,
                            traces=traces)
