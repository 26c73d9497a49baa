"""The identified vehicle: values with 1-sigma uncertainties, fit diagnostics, and its files.

``vehicle.toml`` is a preset file (``[vehicle] preset = "OUT/vehicle.toml"``): the ``[vehicle]``
keys at the top level, plus ``[motors]`` and ``[aero]`` tables that the scenario inherits where it
does not set them itself, and ``frame = "NED"``, the body axes of its vectors (converted when a
scenario uses ENU/FLU). ``identified.json`` holds every value with its uncertainty and the fit
diagnostics.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Parameter name -> (unit, where it goes in a scenario).
PARAMETERS: dict[str, tuple[str, str]] = {
    "thrust_coefficient": ("N/(rad/s)^2", "vehicle.thrust_coefficient"),
    "torque_coefficient": ("N m/(rad/s)^2", "vehicle.torque_coefficient"),
    "inertia_x": ("kg m^2", "vehicle.inertia[0]"),
    "inertia_y": ("kg m^2", "vehicle.inertia[1]"),
    "inertia_z": ("kg m^2", "vehicle.inertia[2]"),
    "com_offset_x": ("m", "vehicle.com_offset[0] (FRD)"),
    "com_offset_y": ("m", "vehicle.com_offset[1] (FRD)"),
    "rotor_inertia": ("kg m^2", "motors.rotor_inertia"),
    "angular_damping_z": ("N m s/rad", "vehicle.angular_damping[2]"),
    "rotor_drag_x": ("kg/rad", "aero.rotor_drag[0]"),
    "rotor_drag_y": ("kg/rad", "aero.rotor_drag[1]"),
    "rotor_drag_z": ("kg/rad", "aero.rotor_drag[2]"),
    "flapping_moment": ("N m/((m/s)(rad/s))", "aero.flapping_moment"),
    "motor_time_constant": ("s", "(not written: the logged speeds are the plant input)"),
}


@dataclass(frozen=True)
class Estimate:
    """One identified value, its 1-sigma uncertainty and how it was obtained."""

    value: float
    sigma: float
    unit: str
    method: str

    def as_dict(self) -> dict[str, Any]:
        return {"value": self.value, "sigma": self.sigma, "unit": self.unit, "method": self.method}


@dataclass(frozen=True)
class IdentifiedVehicle:
    """Result of :func:`quadsim.ident.identify`.

    ``values`` maps parameter names (:data:`PARAMETERS`) to :class:`Estimate`; ``base`` holds the
    preset's ``[vehicle]`` keys that were not fitted (layout, arm length, spins, ...);
    ``diagnostics`` the fit statistics, per-flight thrust bias and physical checks.
    """

    mass: float
    preset: str
    base: dict[str, Any]
    values: dict[str, Estimate]
    flights: tuple[str, ...]
    diagnostics: dict[str, Any] = field(default_factory=dict)
    thrust_stand: dict[str, Any] | None = None

    def value(self, name: str, default: float = 0.0) -> float:
        e = self.values.get(name)
        return default if e is None else e.value

    def scenario_tables(self, flapping: bool = True) -> dict[str, Any]:
        """``{"vehicle": ..., "motors": ..., "aero": ...}`` scenario tables in NED/FRD."""
        v = {k: val for k, val in self.base.items() if k not in ("preset", "description", "com_offset")}
        v["description"] = f"identified from {', '.join(self.flights)} (quadsim identify), base preset {self.preset}"
        v["mass"] = self.mass
        v["inertia"] = [self.value("inertia_x"), self.value("inertia_y"), self.value("inertia_z")]
        v["thrust_coefficient"] = self.value("thrust_coefficient")
        v["torque_coefficient"] = self.value("torque_coefficient")
        v["com_offset"] = [self.value("com_offset_x"), self.value("com_offset_y"), 0.0]
        if self.value("angular_damping_z") > 0:
            v["angular_damping"] = [0.0, 0.0, self.value("angular_damping_z")]
        out: dict[str, Any] = {"vehicle": v}
        if self.value("rotor_inertia") > 0:
            out["motors"] = {"rotor_inertia": self.value("rotor_inertia")}
        aero: dict[str, Any] = {}
        drag = [max(self.value(f"rotor_drag_{a}"), 0.0) for a in "xyz"]
        if any(drag):
            aero["rotor_drag"] = drag
        if flapping and self.value("flapping_moment") > 0:
            aero["flapping_moment"] = self.value("flapping_moment")
        if aero:
            out["aero"] = aero
        return out

    def as_dict(self) -> dict[str, Any]:
        return {"mass": self.mass, "preset": self.preset, "flights": list(self.flights),
                "values": {k: e.as_dict() for k, e in self.values.items()}, "diagnostics": self.diagnostics,
                "thrust_stand": self.thrust_stand}


def _toml_value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, float)):
        return repr(int(x)) if isinstance(x, int) else f"{float(x):.6g}" if math.isfinite(x) else "0.0"
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_toml_value(e) for e in x) + "]"
    raise TypeError(f"cannot write {type(x).__name__} to TOML")


def _comment(name: str, iv: IdentifiedVehicle) -> str:
    e = iv.values.get(name)
    return f"  # +- {e.sigma:.2g} {e.unit} (1 sigma), {e.method}" if e is not None else ""


def vehicle_toml(iv: IdentifiedVehicle, flapping: bool = True) -> str:
    """Text of ``vehicle.toml`` (a preset file; see the module docstring)."""
    tables = iv.scenario_tables(flapping)
    lines = [f"# Identified by quadsim identify from {len(iv.flights)} flight(s): {', '.join(iv.flights)}",
             f"# Base preset: {iv.preset} (geometry, spins). Mass {iv.mass:g} kg given. Uncertainties are 1 sigma;",
             "# see identified.json for the fit diagnostics.",
             'frame = "NED"  # body axes of the vectors below (FRD)']
    comments = {"thrust_coefficient": "thrust_coefficient", "torque_coefficient": "torque_coefficient",
                "inertia": "inertia_x", "com_offset": "com_offset_x", "rotor_inertia": "rotor_inertia",
                "flapping_moment": "flapping_moment", "rotor_drag": "rotor_drag_x",
                "angular_damping": "angular_damping_z"}
    for k, val in tables["vehicle"].items():
        lines.append(f"{k} = {_toml_value(val)}{_comment(comments[k], iv) if k in comments else ''}")
    for name in ("motors", "aero"):
        if name in tables:
            lines.append(f"\n[{name}]")
            for k, val in tables[name].items():
                lines.append(f"{k} = {_toml_value(val)}{_comment(comments.get(k, ''), iv)}")
    return "\n".join(lines) + "\n"


def write_vehicle(iv: IdentifiedVehicle, out_dir: str | Path, flapping: bool = True) -> dict[str, Path]:
    """Write ``vehicle.toml`` and ``identified.json`` into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"vehicle": out / "vehicle.toml", "json": out / "identified.json"}
    paths["vehicle"].write_text(vehicle_toml(iv, flapping))
    paths["json"].write_text(json.dumps(iv.as_dict(), indent=2, default=float) + "\n")
    return paths
