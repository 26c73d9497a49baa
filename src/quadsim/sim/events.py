"""Events of a run, found from its trajectory and schedule: ground contacts, payload drops, rotor failures.

Ground contact (docs/physics.md, "Ground"): the vehicle is in contact while its centre of mass
is below the plane (penetration > 0). A touchdown is the first row in contact after being
airborne; its time and speeds are extrapolated from the last airborne row (its velocity and the
acceleration of the step before) to the crossing of the plane. It is a
``"crash"`` if the vertical impact speed exceeds ``ground.crash_speed``, else a ``"landing"``.
A ``"takeoff"`` is recorded when the vehicle rises :data:`CONTACT_HYSTERESIS` above the plane
(so the millimetre-scale settling of a resting vehicle is not a sequence of hops).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadsim.model.rotation import quats_from_eulers, rotate_rows_by_quat
from quadsim.model.state import EULER, P_W, Q_WB, V_B, AttitudeModel
from quadsim.sim.setup import EventSetup

#: Height [m] above the ground plane that counts as airborne again after a contact.
CONTACT_HYSTERESIS = 0.005


def _quats(X: np.ndarray, model: AttitudeModel) -> np.ndarray:
    if model is AttitudeModel.QUATERNION:
        return np.ascontiguousarray(X[:, Q_WB])
    return quats_from_eulers(np.ascontiguousarray(X[:, EULER]))


def ground_events(t: np.ndarray, z: np.ndarray, v_W: np.ndarray, tilt_deg: np.ndarray, z_ground: float,
                  crash_speed: float) -> list[dict[str, Any]]:
    """Touchdowns (landing / crash) and takeoffs from NED heights ``z`` [m] and world velocities ``v_W`` (n, 3).

    Returns dicts with ``type``, ``time`` [s] and, for touchdowns, ``impact_speed`` (vertical,
    m/s), ``horizontal_speed`` [m/s] and ``tilt_deg`` at the crossing.
    """
    d = z - z_ground  # penetration, > 0 below the plane
    contact = bool(d[0] >= -CONTACT_HYSTERESIS)
    out: list[dict[str, Any]] = []
    for k in range(1, len(t)):
        if not contact and d[k] > 0.0:
            # extrapolate the airborne motion of row k-1 (its velocity and the acceleration of the
            # step before) to the plane: inside step k the contact force already acts
            h = t[k] - t[k - 1]
            acc = (v_W[k - 1] - v_W[k - 2]) / (t[k - 1] - t[k - 2]) if k >= 2 else np.zeros(3)
            vz, az = v_W[k - 1, 2], acc[2]
            if abs(az) > 0.0 and vz * vz - 2.0 * az * d[k - 1] >= 0.0:
                tau = (-vz + np.sqrt(vz * vz - 2.0 * az * d[k - 1])) / az if az != 0 else -d[k - 1] / vz
            else:
                tau = -d[k - 1] / vz if vz > 0 else h
            tau = float(min(max(tau, 0.0), h))
            v = v_W[k - 1] + acc * tau
            tc = float(t[k - 1] + tau)
            speed = float(v[2])
            a = tau / h
            out.append({"type": "crash" if speed > crash_speed else "landing", "time": tc, "impact_speed": speed,
                        "horizontal_speed": float(np.hypot(v[0], v[1])),
                        "tilt_deg": float(tilt_deg[k - 1] + a * (tilt_deg[k] - tilt_deg[k - 1]))})
            contact = True
        elif contact and d[k] < -CONTACT_HYSTERESIS:
            out.append({"type": "takeoff", "time": float(t[k])})
            contact = False
    return out


def run_events(events: EventSetup, t: np.ndarray, X: np.ndarray, model: AttitudeModel) -> tuple[dict[str, Any], ...]:
    """Every event of a run (time order): ground contacts, then the scheduled drops and faults reached."""
    out: list[dict[str, Any]] = []
    t_end = float(t[-1]) if len(t) else 0.0
    if events.ground_z is not None and len(t):
        Q = _quats(X, model)
        v_W = rotate_rows_by_quat(Q, np.ascontiguousarray(X[:, V_B]))
        r33 = Q[:, 0] ** 2 - Q[:, 1] ** 2 - Q[:, 2] ** 2 + Q[:, 3] ** 2
        tilt = np.degrees(np.arccos(np.clip(r33, -1.0, 1.0)))
        out += ground_events(t, X[:, P_W][:, 2], v_W, tilt, events.ground_z, events.crash_speed)
    for time, mass in events.drops:
        if time <= t_end:
            out.append({"type": "payload_drop", "time": time, "mass": mass})
    for time, rotor, efficiency in events.faults:
        if time <= t_end:
            out.append({"type": "rotor_failure", "time": time, "rotor": rotor, "efficiency": efficiency})
    out.sort(key=lambda e: e["time"])
    return tuple(out)
