"""The flight-data table: one typed, unit-carrying record of a real flight, world NED / body FRD.

Every reader (:mod:`~quadsim.flightlog.crazyflie`, :mod:`~quadsim.flightlog.ulog`,
:mod:`~quadsim.flightlog.csvlog`) converts its log to this one layout, in SI units and quadsim's
library axes (world north-east-down, body forward-right-down, model-spec section 1.6), so the
identification and validation code never sees a log's own frames or units. A channel the log does
not hold is ``None``. The column names and units of :meth:`FlightData.to_pandas` and of the CSV
layout are listed in ``docs/flightlog.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

#: Per-sample channels: field name -> (columns of the table / CSV, unit). ``{i}`` is the rotor number.
CHANNELS: dict[str, tuple[tuple[str, ...], str]] = {
    "p_W": (("x", "y", "z"), "m"),
    "q_WB": (("qw", "qx", "qy", "qz"), "1"),
    "v_W": (("vx", "vy", "vz"), "m/s"),
    "w_B": (("p", "q", "r"), "rad/s"),
    "f_B": (("fx", "fy", "fz"), "m/s^2"),
    "omega": (("omega_{i}",), "rad/s"),
    "motor_cmd": (("cmd_{i}",), "1"),
    "vbat": (("vbat",), "V"),
}
#: Motion-capture channels, sampled at ``mocap_t``; in the table they are ``mocap_*`` columns.
MOCAP_CHANNELS: dict[str, tuple[tuple[str, ...], str]] = {
    "mocap_p_W": (("mocap_x", "mocap_y", "mocap_z"), "m"),
    "mocap_q_WB": (("mocap_qw", "mocap_qx", "mocap_qy", "mocap_qz"), "1"),
}
_ROTOR_CHANNELS = ("omega", "motor_cmd")


def channel_columns(name: str, n_rotors: int) -> tuple[str, ...]:
    """Table columns of channel ``name`` (rotor channels get one column per rotor, numbered from 1)."""
    cols, _ = CHANNELS.get(name) or MOCAP_CHANNELS[name]
    if name in _ROTOR_CHANNELS:
        return tuple(cols[0].format(i=i + 1) for i in range(n_rotors))
    return cols


def channel_unit(name: str) -> str:
    """SI unit of channel ``name`` ("1" for dimensionless)."""
    return (CHANNELS.get(name) or MOCAP_CHANNELS[name])[1]


def _frozen(a: np.ndarray | None, shape_tail: tuple[int, ...] | None, n: int | None, name: str):
    if a is None:
        return None
    a = np.ascontiguousarray(a, dtype=np.float64)
    want_ndim = 1 + (len(shape_tail) if shape_tail is not None else 0)
    if a.ndim != want_ndim or (n is not None and a.shape[0] != n) or (
        shape_tail and any(s is not None and a.shape[1 + k] != s for k, s in enumerate(shape_tail))
    ):
        raise ValueError(f"FlightData.{name}: shape {a.shape} does not fit (n={n}, tail={shape_tail})")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class FlightData:
    """One flight, SI units, world NED / body FRD; ``t`` [s] from the first sample, strictly increasing.

    The attitude quaternion ``q_WB`` is Hamilton, scalar first, rotating body FRD vectors into world
    NED. ``f_B`` is the accelerometer's specific force (about ``(0, 0, -9.81)`` in hover). Rotor
    channels use quadsim's rotor numbering (the reader's rotor map is in ``meta["rotor_map"]``).
    Motion-capture poses keep their own time stamps ``mocap_t`` (same clock as ``t``; a pose
    received before the first sample has a negative time).
    """

    name: str
    source: str
    t: np.ndarray
    p_W: np.ndarray | None = None
    q_WB: np.ndarray | None = None
    v_W: np.ndarray | None = None
    w_B: np.ndarray | None = None
    f_B: np.ndarray | None = None
    omega: np.ndarray | None = None
    motor_cmd: np.ndarray | None = None
    vbat: np.ndarray | None = None
    mocap_t: np.ndarray | None = None
    mocap_p_W: np.ndarray | None = None
    mocap_q_WB: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = _frozen(self.t, None, None, "t")
        if t.size and not np.all(np.diff(t) > 0.0):
            raise ValueError("FlightData.t: times must be strictly increasing")
        n = t.shape[0]
        object.__setattr__(self, "t", t)
        tails = {"p_W": (3,), "q_WB": (4,), "v_W": (3,), "w_B": (3,), "f_B": (3,),
                 "omega": (None,), "motor_cmd": (None,), "vbat": None}
        for name, tail in tails.items():
            object.__setattr__(self, name, _frozen(getattr(self, name), tail, n, name))
        mt = _frozen(self.mocap_t, None, None, "mocap_t")
        object.__setattr__(self, "mocap_t", mt)
        m = None if mt is None else mt.shape[0]
        object.__setattr__(self, "mocap_p_W", _frozen(self.mocap_p_W, (3,), m, "mocap_p_W"))
        object.__setattr__(self, "mocap_q_WB", _frozen(self.mocap_q_WB, (4,), m, "mocap_q_WB"))
        if (mt is None) != (self.mocap_p_W is None and self.mocap_q_WB is None):
            raise ValueError("FlightData.mocap_t: motion-capture poses need their times and vice versa")
        widths = {a.shape[1] for a in (self.omega, self.motor_cmd) if a is not None}
        if len(widths) > 1:
            raise ValueError("FlightData: omega and motor_cmd have different rotor counts")

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def n_rotors(self) -> int:
        """Number of rotors in the rotor channels (``meta["n_rotors"]`` or 0 where none is logged)."""
        for a in (self.omega, self.motor_cmd):
            if a is not None:
                return int(a.shape[1])
        return int(self.meta.get("n_rotors", 0))

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0]) if self.n else 0.0

    def channels(self) -> tuple[str, ...]:
        """Names of the channels present (fields of this class), per-sample ones first."""
        names = [c for c in CHANNELS if getattr(self, c) is not None]
        return tuple(names + [c for c in MOCAP_CHANNELS if getattr(self, c) is not None])

    def require(self, *names: str) -> FlightData:
        """This flight, or a :class:`FlightLogError` naming the channels of ``names`` it lacks."""
        from quadsim.flightlog.errors import FlightLogError

        unknown = [c for c in names if c not in CHANNELS and c not in MOCAP_CHANNELS]
        if unknown:
            raise ValueError(f"unknown channel(s) {unknown}; known: {list(CHANNELS) + list(MOCAP_CHANNELS)}")
        missing = [c for c in names if getattr(self, c) is None]
        if missing:
            raise FlightLogError(self.meta.get("path", self.name), ", ".join(missing),
                                 f"not in the log (it holds {', '.join(self.channels()) or 'no channel'})")
        return self

    def window(self, t0: float, t1: float) -> FlightData:
        """The samples with ``t0 <= t <= t1`` (times are kept, not shifted), mocap poses likewise."""
        keep = (self.t >= t0) & (self.t <= t1)
        if not keep.any():
            raise ValueError(f"window {t0}..{t1} s holds no sample of {self.name} "
                             f"(t = {self.t[0]:.3f}-{self.t[-1]:.3f} s)")
        changes: dict[str, Any] = {"t": self.t[keep]}
        for c in CHANNELS:
            a = getattr(self, c)
            changes[c] = None if a is None else a[keep]
        if self.mocap_t is not None:
            mk = (self.mocap_t >= t0) & (self.mocap_t <= t1)
            changes["mocap_t"] = self.mocap_t[mk] if mk.any() else None
            for c in MOCAP_CHANNELS:
                a = getattr(self, c)
                changes[c] = None if a is None or not mk.any() else a[mk]
        return replace(self, **changes)

    def columns(self) -> dict[str, tuple[np.ndarray, str]]:
        """The per-sample table as ``{column: (values, unit)}``, ``t`` first (what ``to_pandas`` holds)."""
        out: dict[str, tuple[np.ndarray, str]] = {"t": (self.t, "s")}
        for c in CHANNELS:
            a = getattr(self, c)
            if a is not None:
                a2 = a.reshape(self.n, -1)
                for k, col in enumerate(channel_columns(c, a2.shape[1])):
                    out[col] = (a2[:, k], channel_unit(c))
        return out

    def to_pandas(self):
        """The per-sample channels as a :class:`pandas.DataFrame`, one column per component.

        Units are in ``df.attrs["units"]``, the axes in ``df.attrs["frame"]`` ("NED": world NED,
        body FRD). Motion-capture poses, at their own times, are in :meth:`mocap_to_pandas`.
        """
        import pandas as pd

        cols = self.columns()
        df = pd.DataFrame({k: v for k, (v, _) in cols.items()})
        df.attrs.update(units={k: u for k, (_, u) in cols.items()}, frame="NED", name=self.name,
                        source=self.source)
        return df

    def mocap_to_pandas(self):
        """The motion-capture poses as a :class:`pandas.DataFrame` (``t`` then ``mocap_*`` columns)."""
        import pandas as pd

        if self.mocap_t is None:
            return pd.DataFrame({"t": np.empty(0)})
        data = {"t": self.mocap_t}
        units = {"t": "s"}
        for c in MOCAP_CHANNELS:
            a = getattr(self, c)
            if a is not None:
                for k, col in enumerate(channel_columns(c, 0)):
                    data[col], units[col] = a[:, k], channel_unit(c)
        df = pd.DataFrame(data)
        df.attrs.update(units=units, frame="NED")
        return df

    def __repr__(self) -> str:
        return (f"FlightData({self.name!r}, source={self.source!r}, n={self.n}, "
                f"duration={self.duration:.3f} s, channels={self.channels()})")

