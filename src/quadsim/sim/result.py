"""Typed simulation results: named columns with units, status, provenance."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadsim._version import __version__
from quadsim.integrate.status import RunStatus

#: Trajectory columns before the rotor speeds, with units (the results-file contract).
STATE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("t", "s"),
    ("x", "m"), ("y", "m"), ("z", "m"),
    ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
    ("u", "m/s"), ("v", "m/s"), ("w", "m/s"),
    ("roll", "rad"), ("pitch", "rad"), ("yaw", "rad"),
    ("qw", "1"), ("qx", "1"), ("qy", "1"), ("qz", "1"),
    ("p", "rad/s"), ("q", "rad/s"), ("r", "rad/s"),
)

#: Reference columns of a closed-loop result (all three positions make a "controlled" run), and its yaw.
REF_POSITION = ("x_ref", "y_ref", "z_ref")
REF_YAW = "yaw_ref"
_COMMAND = re.compile(r"^(cmd_.+|.+_cmd|omega_cmd_\d+|.+_cmd_\d+)$")
_ROTOR = re.compile(r"omega_\d+")

#: What each column means, for documentation and file metadata.
COLUMN_DOC = {
    "t": "time",
    "x": "world position, 1st axis (NED: north; ENU: east)",
    "y": "world position, 2nd axis (NED: east; ENU: north)",
    "z": "world position, 3rd axis (NED: down; ENU: up)",
    "vx": "world velocity, 1st axis", "vy": "world velocity, 2nd axis", "vz": "world velocity, 3rd axis",
    "u": "body velocity, forward", "v": "body velocity, 2nd body axis (FRD: right; FLU: left)",
    "w": "body velocity, 3rd body axis (FRD: down; FLU: up)",
    "roll": "ZYX Euler roll", "pitch": "ZYX Euler pitch", "yaw": "ZYX Euler yaw",
    "qw": "attitude quaternion, scalar (Hamilton, body to world)", "qx": "quaternion x",
    "qy": "quaternion y", "qz": "quaternion z",
    "p": "body rate about 1st body axis", "q": "body rate about 2nd body axis",
    "r": "body rate about 3rd body axis",
}


def column_names(n_rotors: int) -> tuple[str, ...]:
    """All trajectory columns: the state columns then ``omega_1 .. omega_N``."""
    return tuple(c for c, _ in STATE_COLUMNS) + tuple(f"omega_{i + 1}" for i in range(n_rotors))


def column_units(n_rotors: int) -> dict[str, str]:
    """Unit of every trajectory column."""
    units = dict(STATE_COLUMNS)
    units.update({f"omega_{i + 1}": "rad/s" for i in range(n_rotors)})
    return units


@dataclass(frozen=True, kw_only=True)
class SensorTable:
    """Sampled sensor output: ``data`` (n, len(columns)), SI units, in the scenario's frame."""

    columns: tuple[str, ...]
    units: dict[str, str] = field(repr=False)
    data: np.ndarray = field(repr=False)

    def __getitem__(self, name: str) -> np.ndarray:
        """One column by name, e.g. ``result.sensors["imu"]["acc_z"]``."""
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r}; columns are {', '.join(self.columns)}") from None


@dataclass(frozen=True, kw_only=True)
class SimResult:
    """One simulated flight.

    ``data`` has one row per output time (t = 0 included) and the columns :attr:`columns`, SI
    units (:attr:`units`), in the scenario's frame (:attr:`frame`). A run that did not complete
    keeps the rows computed before it stopped.
    """

    data: np.ndarray = field(repr=False)
    columns: tuple[str, ...]
    units: dict[str, str] = field(repr=False)
    status: RunStatus
    reason: str
    frame: str
    attitude_model: str
    integrator: str
    dt: float
    duration: float
    steps: int
    wall_time_s: float
    scenario: dict[str, Any] = field(repr=False)
    scenario_hash: str
    version: str
    metrics: dict[str, Any] = field(default_factory=dict)
    violations: tuple[str, ...] = ()  # closed loop: the scenario's [limits] that the run violates
    events: tuple[dict[str, Any], ...] = ()  # ground contacts, payload drops, rotor failures (time order)
    sensors: dict[str, SensorTable] = field(default_factory=dict, repr=False)  # "imu", "mocap" (if on)
    folder: Path | None = None  # the run folder it was read from (quadsim.io.results.read_results), if any

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.shape[1] != len(self.columns):
            raise ValueError("data must have one column per name")
        self.data.setflags(write=False)

    def __getitem__(self, name: str) -> np.ndarray:
        """One column by name, e.g. ``result["z"]``."""
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r}; columns are {', '.join(self.columns)}") from None

    @property
    def t(self) -> np.ndarray:
        """Output times [s], shape (n,)."""
        return self["t"]

    def has(self, *names: str) -> bool:
        """True if every one of ``names`` is a column."""
        return all(n in self.columns for n in names)

    @property
    def name(self) -> str:
        """The scenario's name (or the folder's it was read from, or ``"run"``)."""
        return str(self.scenario.get("name") or (self.folder.name if self.folder is not None else "run"))

    @property
    def has_reference(self) -> bool:
        """True for a closed-loop run (``x_ref, y_ref, z_ref`` columns)."""
        return self.has(*REF_POSITION)

    @property
    def command_columns(self) -> tuple[str, ...]:
        """Command columns (``cmd_*``, ``*_cmd``, ``omega_cmd_*``), in column order."""
        return tuple(c for c in self.columns if _COMMAND.match(c))

    @property
    def n_rotors(self) -> int:
        """Number of rotors (``omega_*`` columns)."""
        return sum(1 for c in self.columns if _ROTOR.fullmatch(c))

    @property
    def completed(self) -> bool:
        """True if the run reached its duration."""
        return self.status is RunStatus.COMPLETED

    def final_state(self) -> dict[str, float]:
        """The last row as ``{column: value}``."""
        return {c: float(v) for c, v in zip(self.columns, self.data[-1])}

    def to_pandas(self):
        """The trajectory as a :class:`pandas.DataFrame` (units in ``df.attrs["units"]``)."""
        import pandas as pd

        df = pd.DataFrame(np.array(self.data), columns=list(self.columns))
        df.attrs["units"] = dict(self.units)
        df.attrs["frame"] = self.frame
        return df

    def summary(self) -> dict[str, Any]:
        """What ``summary.json`` holds."""
        out: dict[str, Any] = {
            "status": self.status.label,
            "final_time": float(self.data[-1, 0]),
            "final_state": self.final_state(),
            "steps": self.steps,
            "rows": int(self.data.shape[0]),
            "wall_time_s": self.wall_time_s,
            "integrator": self.integrator,
            "attitude_model": self.attitude_model,
            "frame": self.frame,
            "quadsim_version": self.version,
            "scenario_hash": self.scenario_hash,
            "scenario": self.scenario,
            "units": self.units,
        }
        if self.events or "ground" in self.scenario:
            out["events"] = [dict(e) for e in self.events]
        if self.metrics:
            out["metrics"] = self.metrics
            out["violations"] = list(self.violations)
        if self.reason:
            out["reason"] = self.reason
        if self.status is not RunStatus.COMPLETED:
            out["stopped_at"] = float(self.data[-1, 0])
        return out


def run_result(setup, data: np.ndarray, columns: tuple[str, ...], units: dict[str, str], status: RunStatus,
               reason: str, wall: float, **extra: Any) -> SimResult:
    """The :class:`SimResult` of a run of ``setup`` (a :class:`quadsim.sim.setup.Setup`): its rows
    ``data`` with ``columns`` and ``units``, how it ended, the wall time [s], the setup's settings
    and provenance; ``extra`` fields (events, sensors) as given."""
    return SimResult(data=data, columns=columns, units=units, status=status, reason=reason, frame=setup.frame.value,
                     attitude_model=setup.model.name.lower(), integrator=setup.integrator, dt=setup.dt,
                     duration=setup.duration, steps=data.shape[0] - 1, wall_time_s=wall, scenario=setup.scenario,
                     scenario_hash=setup.scenario_hash, version=__version__, **extra)
