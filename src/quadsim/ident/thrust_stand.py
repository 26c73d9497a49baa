r"""Thrust-stand table fit: thrust coefficient and the command -> speed / thrust / voltage maps.

The table (e.g. the Crazyflie maker's, data README) has one row per reading: thrust as grams of
force ``weight[g]``, motor command ``pwm`` (0..65535), battery voltage ``vbat[V]``, the rotor speed
``rpm1..rpm4`` [rev/min] of every rotor on the stand (the Crazyflie table's rows have all four
turning: the whole vehicle is on the scale) and supply values. Fitted by linear least squares
(:func:`quadsim.ident.linear.fit_linear`, rows with the
motor turning):

* :math:`T = k_F\sum_i\omega_i^2 + T_0` over the turning rotors (:math:`T_0`: the scale's tare offset,
  the mean reading of the rows with every rotor stopped, else fitted), model-spec section 4;
* speed map :math:`\omega = a\,u + b` and thrust map :math:`T = a u^2 + b u + c` (the forms of
  Förster 2015, model-spec section 10, with :math:`u` the PWM command);
* voltage map :math:`\omega = a\,u\,V_{bat} + b` (a brushed motor's speed follows its mean voltage).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quadsim.ident.linear import fit_linear

GRAM_FORCE = 9.80665e-3  # N per gram of force
RPM = 2.0 * math.pi / 60.0  # rad/s per rev/min


def read_thrust_stand(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a thrust-stand CSV (header row with the names above); raises ValueError naming the file."""
    import csv

    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty thrust-stand table")
    head = [h.strip() for h in rows[0]]
    need = ["weight[g]", "pwm", "vbat[V]"]
    miss = [c for c in need if c not in head]
    rpm = [c for c in head if c.startswith("rpm")]
    if miss or not rpm:
        raise ValueError(f"{path}: thrust-stand columns {', '.join(miss or ['rpm1..'])} missing "
                         f"(header: {', '.join(head)})")
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
    except ValueError as exc:
        raise ValueError(f"{path}: not a number in the thrust-stand table ({exc})") from None
    col = {h: data[:, i] for i, h in enumerate(head)}
    speeds = np.column_stack([col[c] for c in rpm]) * RPM
    turning = np.any(speeds > 0, axis=0)  # rotors on the stand
    speeds = speeds[:, turning]
    return {"thrust": col["weight[g]"] * GRAM_FORCE, "pwm": col["pwm"], "vbat": col["vbat[V]"],
            "omega": speeds.mean(axis=1), "omega_sq_sum": np.sum(speeds ** 2, axis=1),
            "n_rotors": np.full(len(speeds), speeds.shape[1])}


def fit_thrust_stand(path: str | Path) -> dict:
    """Fit the table at ``path``; returns values with 1-sigma uncertainties and fit statistics."""
    d = read_thrust_stand(path)
    on = d["omega"] > 0
    T, w, u, vb = d["thrust"][on], d["omega"][on], d["pwm"][on], d["vbat"][on]
    if on.sum() < 5:
        raise ValueError(f"{path}: fewer than 5 rows with the rotor turning")
    # tare: the scale's reading with every rotor stopped (if the table has such rows), else fitted
    tare = float(np.mean(d["thrust"][~on])) if np.any(~on) else None
    if tare is not None:
        kf = fit_linear(d["omega_sq_sum"][on][:, None], T - tare, ("k_F",))
    else:
        kf = fit_linear(np.column_stack([d["omega_sq_sum"][on], np.ones_like(w)]), T, ("k_F", "tare"))
        tare = kf.value("tare")
    T = T - tare
    T = T / d["n_rotors"][on]  # per rotor, for the command maps
    spd = fit_linear(np.column_stack([u, np.ones_like(u)]), w, ("a", "b"))
    thr = fit_linear(np.column_stack([u ** 2, u, np.ones_like(u)]), T, ("a", "b", "c"))
    volt = fit_linear(np.column_stack([u * vb, np.ones_like(u)]), w, ("a", "b"))
    return {"file": str(path), "rows": int(on.sum()), "rotors_on_stand": int(d["n_rotors"][0]),
            "thrust_coefficient": {"value": kf.value("k_F"), "sigma": kf.std("k_F"), "unit": "N/(rad/s)^2",
                                   "tare_N": tare, "rms_N": kf.rms},
            "speed_map": {"omega_per_pwm": spd.value("a"), "omega_at_zero": spd.value("b"), "rms_rad_s": spd.rms},
            "thrust_map_per_rotor": {"a": thr.value("a"), "b": thr.value("b"), "c": thr.value("c"), "rms_N": thr.rms},
            "voltage_map": {"omega_per_pwm_volt": volt.value("a"), "omega_at_zero": volt.value("b"),
                            "rms_rad_s": volt.rms}}
