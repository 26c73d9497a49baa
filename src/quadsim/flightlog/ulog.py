"""Reader of PX4 ULog files (through ``pyulog``, the optional extra ``quadsim[logs]``).

Topics (first instance of each): ``sensor_combined`` (gyro [rad/s], accelerometer [m/s^2], body
FRD), ``vehicle_attitude`` (quaternion FRD -> NED), ``vehicle_local_position`` (NED position and
velocity, only where PX4 flags them valid), ``esc_status`` (rotor speeds [rpm]), ``actuator_motors``
(normalised motor commands 0..1) or else ``actuator_outputs`` (PWM [us], normalised with the PWM
limits), ``battery_status`` (voltage [V]). PX4 already works in NED/FRD, so no axes change.

Resampling rule: the time base is ``sensor_combined``'s own sample times (the IMU, the fastest
topic; gyro and accelerometer are used as logged), cut to the span that every other topic used
covers, so nothing is extrapolated. Continuous signals (position, velocity, rotor speed, battery
voltage) are interpolated linearly; the attitude by normalised linear interpolation of sign-aligned
quaternions; motor commands are held from the latest sample (an actuator output stays applied until
the next one). Time-base samples inside a gap of a topic (a step longer than 5x its median) get NaN
for that topic's channels, and the gap is reported.

PX4 motor k (Motor1..) maps to quadsim rotors by the rotor geometry parameters
``CA_ROTOR{k-1}_PX/PY`` (nearest bearing of quadsim's "x" layout); without them a quadrotor uses
PX4's quadrotor-x order (Motor1 front-right, Motor2 back-left, Motor3 front-left, Motor4
back-right). Other rotor counts keep PX4's order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadsim.flightlog import checks
from quadsim.flightlog.data import FlightData
from quadsim.flightlog.errors import FlightLogError, span, warn
from quadsim.model.rotor import Layout, layout_positions

MAGIC = b"ULog\x01\x12\x35"
TOPICS = ("sensor_combined", "vehicle_attitude", "vehicle_local_position", "esc_status",
          "actuator_motors", "actuator_outputs", "battery_status")
INSTALL_HINT = "reading PX4 ULog needs the optional extra 'logs': pip install 'quadsim[logs]'"
#: PX4's quadrotor-x motor positions (Motor1..4: front-right, back-left, front-left, back-right).
PX4_QUAD_X_BEARINGS_DEG = (45.0, -135.0, -45.0, 135.0)
MAV_TYPE_ROTORS = {2: 4, 13: 6, 14: 8}  # MAVLink quadrotor, hexarotor, octorotor
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
MOTOR_FUNCTION_1 = 101  # PX4 output function "Motor1"
COMMAND_SOURCES = ("auto", "actuator_motors", "actuator_outputs")


def _pyulog():
    try:
        import pyulog
    except ImportError:
        return None
    return pyulog


def _topic(ulog, name: str):
    sets = [d for d in ulog.data_list if d.name == name]
    return min(sets, key=lambda d: d.multi_id) if sets else None


class _Topic:
    """One topic's samples: times [s] from ``t0_us``, made increasing, and its field arrays."""

    def __init__(self, d) -> None:
        self.name = d.name
        self.us = d.data["timestamp"].astype(np.int64)
        self.keep = checks.increasing("", "", self.us.astype(np.float64), report=False)
        self.data = {k: v[self.keep] for k, v in d.data.items()}
        self.t = self.us[self.keep] * 1e-6

    def rebase(self, path: Path, t0_us: int) -> None:
        """Count time from ``t0_us`` and report the samples dropped for going back in time."""
        checks.report_dropped(path, f"{self.name}.timestamp", (self.us - t0_us) * 1e-6, self.keep)
        self.t = (self.us[self.keep] - t0_us) * 1e-6

    def cols(self, fields: list[str]) -> np.ndarray:
        return np.column_stack([self.data[f].astype(np.float64) for f in fields])

    def has(self, fields: list[str]) -> bool:
        return all(f in self.data for f in fields)


def _interp(src_t: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, src_t, x[:, k]) for k in range(x.shape[1])])


def _hold(src_t: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    i = np.clip(np.searchsorted(src_t, t, side="right") - 1, 0, src_t.size - 1)
    return x[i]


def _interp_quat(src_t: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    q = q.copy()
    flip = np.cumsum(np.concatenate(([0], (np.sum(q[1:] * q[:-1], axis=1) < 0).astype(int)))) % 2 == 1
    q[flip] *= -1.0
    out = _interp(src_t, q, t)
    return out / np.linalg.norm(out, axis=1)[:, None]


def _param(ulog, name: str, default=None):
    return ulog.initial_parameters.get(name, default)


def _n_rotors(path: Path, ulog) -> int:
    n = _param(ulog, "CA_ROTOR_COUNT")
    if n:
        return int(n)
    n = MAV_TYPE_ROTORS.get(int(_param(ulog, "MAV_TYPE", -1)))
    if n:
        return n
    warn(path, "CA_ROTOR_COUNT", "no rotor count in the parameters (CA_ROTOR_COUNT, MAV_TYPE): 4 assumed")
    return 4


def rotor_order(path: Path, ulog, n: int) -> tuple[list[int], dict[str, str]]:
    """``order[i]`` = PX4 motor index (0-based) of quadsim rotor i, and the map as text for ``meta``."""
    px = [_param(ulog, f"CA_ROTOR{k}_PX") for k in range(n)]
    py = [_param(ulog, f"CA_ROTOR{k}_PY") for k in range(n)]
    if n != 4:
        order, how = list(range(n)), "PX4 order kept (quadsim layouts map only quadrotors here)"
    else:
        if all(v is not None for v in px + py):
            bearings = [math.atan2(y, x) for x, y in zip(px, py)]
            how = "from CA_ROTORn_PX/PY"
        else:
            bearings = [math.radians(b) for b in PX4_QUAD_X_BEARINGS_DEG]
            how = "PX4 quadrotor-x default (no CA_ROTORn_PX/PY parameters)"
        ref = layout_positions(Layout.X, 1.0)
        order = []
        for x, y, _ in ref:
            b = math.atan2(y, x)
            order.append(int(np.argmin([abs(math.remainder(b - bb, 2 * math.pi)) for bb in bearings])))
        if sorted(order) != list(range(4)):
            warn(path, "CA_ROTORn_PX/PY", "rotor geometry does not match quadsim's 'x' layout: PX4 order kept")
            order, how = list(range(4)), "PX4 order kept (geometry is not an 'x' layout)"
    text = {str(i + 1): f"PX4 Motor{k + 1}" for i, k in enumerate(order)}
    text["how"] = how
    return order, text


def _motor_columns(ulog, topic: _Topic, n: int) -> list[str] | None:
    """Field names of actuator_outputs carrying Motor1..n (by PWM_MAIN_FUNCi), else output[0..n-1]."""
    funcs = {}
    for i in range(1, 17):
        f = _param(ulog, f"PWM_MAIN_FUNC{i}")
        if f is not None and MOTOR_FUNCTION_1 <= int(f) < MOTOR_FUNCTION_1 + n:
            funcs[int(f) - MOTOR_FUNCTION_1] = f"output[{i - 1}]"
    cols = [funcs.get(k, f"output[{k}]") for k in range(n)]
    return cols if topic.has(cols) else None


def _pwm_limits(ulog, cols: list[str]) -> tuple[np.ndarray, np.ndarray, str]:
    lo, hi, how = [], [], "PWM_MAIN_MINn/MAXn"
    for c in cols:
        ch = int(c[7:-1]) + 1
        a = _param(ulog, f"PWM_MAIN_MIN{ch}", _param(ulog, "PWM_MIN"))
        b = _param(ulog, f"PWM_MAIN_MAX{ch}", _param(ulog, "PWM_MAX"))
        if a is None or b is None:
            a, b, how = 1000.0, 2000.0, "1000-2000 us (no PWM limits in the parameters)"
        lo.append(float(a))
        hi.append(float(b))
    if _param(ulog, "PWM_MAIN_MIN1") is None and _param(ulog, "PWM_MIN") is not None:
        how = "PWM_MIN/PWM_MAX"
    return np.array(lo), np.array(hi), how


def _flags(*names: str):
    """``tp -> mask`` of the samples where every PX4 validity flag ``names`` present is set."""
    def valid(tp: _Topic) -> np.ndarray:
        have = [tp.data[k].astype(bool) for k in names if k in tp.data]
        return np.all(have, axis=0) if have else np.ones(tp.t.size, bool)
    return valid


def _pwm_to_unit(lo: np.ndarray, hi: np.ndarray):
    """PWM [us] -> 0..1 between the limits ``lo``, ``hi`` (clipped: disarmed outputs sit below ``lo``)."""
    return lambda x: np.clip((x - lo) / (hi - lo), 0.0, 1.0)


@dataclass
class _Channel:
    """One channel as logged: its topic, values (n, k), resampling rule and what the checks need."""

    topic: _Topic
    x: np.ndarray
    how: str  # "as-is" (on the time base), "linear", "quat" or "hold"
    fields: list[str]
    together: bool  # components of one vector (for the stuck check)
    invalid: np.ndarray | None = None  # samples PX4 flags invalid (set to NaN)
    post: Callable[[np.ndarray], np.ndarray] | None = None  # conversion after the checks


def _channels(path: Path, ulog, topics: dict[str, _Topic], n: int, order: list[int],
              commands: str) -> tuple[dict[str, _Channel], str | None]:
    """The logged channels by name (quadsim rotor order), and how motor_cmd was made."""
    raw: dict[str, _Channel] = {}

    def take(channel: str, topic: str, fields: list[str], how: str, scale=1.0, valid=None, together=True):
        tp = topics.get(topic)
        if tp is None or not tp.has(fields):
            return
        x = tp.cols(fields) * scale
        bad = None
        if valid is not None:
            ok = valid(tp)
            if not ok.any():
                warn(path, f"{topic}.{'/'.join(fields)}", f"never flagged valid by PX4: {channel} left out")
                return
            if not ok.all():
                bad = ~ok
                x[bad] = np.nan
        raw[channel] = _Channel(tp, x, how, fields, together, bad)

    take("w_B", "sensor_combined", ["gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]"], "as-is")
    take("f_B", "sensor_combined", ["accelerometer_m_s2[0]", "accelerometer_m_s2[1]", "accelerometer_m_s2[2]"],
         "as-is")
    take("q_WB", "vehicle_attitude", ["q[0]", "q[1]", "q[2]", "q[3]"], "quat")
    take("p_W", "vehicle_local_position", ["x", "y", "z"], "linear", valid=_flags("xy_valid", "z_valid"))
    take("v_W", "vehicle_local_position", ["vx", "vy", "vz"], "linear", valid=_flags("v_xy_valid", "v_z_valid"))
    esc = topics.get("esc_status")
    if esc is not None:
        fields = []
        for k in range(n):  # Motor k+1: the ESC whose actuator_function says so, else ESC k
            func = [i for i in range(8) if f"esc[{i}].actuator_function" in esc.data
                    and int(esc.data[f"esc[{i}].actuator_function"][0]) == MOTOR_FUNCTION_1 + k]
            fields.append(f"esc[{func[0] if func else k}].esc_rpm")
        take("omega", "esc_status", [fields[k] for k in order], "linear", scale=RPM_TO_RAD_S, together=False)
    cmd_how = None
    motor_fields = [f"control[{order[i]}]" for i in range(n)]
    use_motors = commands == "actuator_motors" or (
        commands == "auto" and "actuator_motors" in topics and topics["actuator_motors"].has(motor_fields))
    if use_motors:
        take("motor_cmd", "actuator_motors", motor_fields, "hold", together=False)
        cmd_how = "actuator_motors.control (normalised thrust command 0..1)"
    elif "actuator_outputs" in topics:
        cols = _motor_columns(ulog, topics["actuator_outputs"], n)
        if cols is not None:
            pwm_lo, pwm_hi, how = _pwm_limits(ulog, cols)
            take("motor_cmd", "actuator_outputs", [cols[order[i]] for i in range(n)], "hold", together=False)
            raw["motor_cmd"].post = _pwm_to_unit(pwm_lo[order], pwm_hi[order])
            cmd_how = f"actuator_outputs PWM [us] -> (pwm - min)/(max - min), clipped to 0..1, limits {how}"
    if commands != "auto" and "motor_cmd" not in raw:
        raise FlightLogError(path, commands, f"commands={commands!r}: the topic or its motor fields are not in the log")
    take("vbat", "battery_status", ["voltage_v"], "linear", together=False)
    return raw, cmd_how


def _resample(path: Path, topics: dict[str, _Topic], raw: dict[str, _Channel]):
    """``(t, t0_us, channels, gaps)``: every channel on the IMU's times, by the module's rule."""
    imu = topics["sensor_combined"]
    lo, hi = imu.t[0], imu.t[-1]
    for ch in raw.values():
        lo, hi = max(lo, ch.topic.t[0]), min(hi, ch.topic.t[-1])
    keep = (imu.t >= lo) & (imu.t <= hi)
    if keep.sum() < 2:
        raise FlightLogError(path, "time", "the topics do not overlap in time")
    t0_us = int(imu.us[imu.keep][np.flatnonzero(keep)[0]])
    for tp in topics.values():
        tp.rebase(path, t0_us)
    t = imu.t[keep]
    gaps: dict[str, list] = {}
    out: dict[str, np.ndarray | None] = dict.fromkeys(("p_W", "q_WB", "v_W", "w_B", "f_B", "omega",
                                                       "motor_cmd", "vbat"))
    for channel, ch in raw.items():
        tp = ch.topic
        if tp.name not in gaps:
            gaps[tp.name] = checks.gaps(path, f"{tp.name}.timestamp", tp.t)
            cut = max(tp.t[0] - imu.t[0], 0.0) + max(imu.t[-1] - tp.t[-1], 0.0)
            if cut > max(1.0, 0.05 * (imu.t[-1] - imu.t[0])):
                warn(path, tp.name, f"covers only {span(tp.t[0], tp.t[-1])} of the IMU's "
                     f"{span(imu.t[0], imu.t[-1])}: the table is cut to that span")
        if ch.invalid is not None:
            bad = ch.invalid
            warn(path, f"{tp.name}.{'/'.join(ch.fields)}", f"flagged invalid by PX4 at {int(bad.sum())} "
                 f"sample(s), set to NaN: {span(tp.t[bad][0], tp.t[bad][-1])}")
        else:
            checks.values(path, [f"{tp.name}.{f}" for f in ch.fields], tp.t, ch.x, together=ch.together)
        x = ch.post(ch.x) if ch.post else ch.x
        if ch.how == "as-is":
            y = x[keep]
        elif ch.how == "quat":
            y = _interp_quat(tp.t, x, t)
        elif ch.how == "hold":
            y = _hold(tp.t, x, t)
        else:
            y = _interp(tp.t, x, t)
        for a, b in gaps[tp.name]:
            y[(t > a) & (t < b)] = np.nan
        out[channel] = y
    if out["vbat"] is not None:
        out["vbat"] = out["vbat"][:, 0]
    return t, t0_us, out, gaps


def read_ulog(path: str | Path, *, commands: str = "auto", require: tuple[str, ...] = ()) -> FlightData:
    """Read a PX4 ULog into a :class:`FlightData` (NED/FRD, SI); resampling rule in the module doc.

    ``commands``: where ``motor_cmd`` comes from: ``"actuator_motors"`` (normalised thrust
    commands), ``"actuator_outputs"`` (the PWM sent, normalised with the PWM limits) or ``"auto"``
    (the first, else the second).
    """
    path = Path(path)
    if commands not in COMMAND_SOURCES:
        raise FlightLogError(path, "commands", f"{commands!r} is not one of {', '.join(COMMAND_SOURCES)}")
    pyulog = _pyulog()
    if pyulog is None:
        raise FlightLogError(path, "", INSTALL_HINT)
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(MAGIC))
    except OSError as e:
        raise FlightLogError(path, "", f"cannot read: {e.strerror or e}") from None
    if head != MAGIC:
        raise FlightLogError(path, "header", "not a ULog file (no 'ULog' header)")
    try:
        ulog = pyulog.ULog(str(path), message_name_filter_list=list(TOPICS))
    except Exception as e:  # pyulog raises plain exceptions on malformed files
        raise FlightLogError(path, "", f"pyulog cannot parse the file: {type(e).__name__}: {e}") from None
    if getattr(ulog, "file_corruption", False):
        warn(path, "file", "pyulog reports corrupted data in the file (skipped by pyulog)")
    if _topic(ulog, "sensor_combined") is None:
        raise FlightLogError(path, "sensor_combined", "topic not in the log: it is the time base (IMU)")
    topics = {name: _Topic(d) for name in TOPICS if (d := _topic(ulog, name)) is not None}
    n = _n_rotors(path, ulog)
    order, rotor_map = rotor_order(path, ulog, n)
    raw, cmd_how = _channels(path, ulog, topics, n, order, commands)
    t, t0_us, out, gaps = _resample(path, topics, raw)
    for d in getattr(ulog, "dropouts", []):
        if d.duration > 0:
            ts = (d.timestamp - t0_us) * 1e-6
            warn(path, "logger", f"dropout of {d.duration} ms at {span(ts, ts + d.duration * 1e-3)}")
    spins = {}
    for i, k in enumerate(order):
        km = _param(ulog, f"CA_ROTOR{k}_KM")
        if km is not None:
            spins[str(i + 1)] = "CCW seen from above" if km > 0 else "CW seen from above"
    meta = {
        "path": str(path), "time_base": "sensor_combined", "t0_log_us": t0_us,
        "rate_hz": float(1.0 / np.median(np.diff(t))),
        "topics": {name: int(tp.t.size) for name, tp in topics.items()},
        "resampling": {c: raw[c].how for c in raw}, "original_frame": "world NED, body FRD (PX4)",
        "rotor_map": rotor_map, "rotor_spin": spins, "n_rotors": n, "motor_cmd": cmd_how,
        "gaps": gaps, "sys_name": ulog.msg_info_dict.get("sys_name"), "ver_hw": ulog.msg_info_dict.get("ver_hw"),
        "ver_sw": ulog.msg_info_dict.get("ver_sw"),
    }
    fd = FlightData(name=path.stem, source="px4-ulog", t=t, meta=meta, **out)
    return fd.require(*require)
