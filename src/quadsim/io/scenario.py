"""Scenario files (TOML): the :class:`Scenario` type and its loading (built-in names, presets, overrides).

A scenario is validated completely on load; every problem is reported as a
:class:`~quadsim.io.errors.ScenarioError` naming the key path and the reason. The contract of the
keys is documented in the README ("Scenario files"); unknown keys are errors, with the nearest
valid key suggested. The tables are defined in :mod:`quadsim.io.schema`,
:mod:`quadsim.io.control_spec` and :mod:`quadsim.io.physics_spec`, the checks across them in
:mod:`quadsim.io.checks`, ``--set`` overrides in :mod:`quadsim.io.overrides` and the wording of
errors in :mod:`quadsim.io.errors`.
"""

from __future__ import annotations

import copy
import hashlib
import json
import sys
import tomllib
from functools import partial
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, ValidationError, model_validator

from quadsim._inputs import InputFileError, read_input_bytes
from quadsim.io.checks import check_scenario
from quadsim.io.control_spec import ActuatorSpec, ClosedLoopSpec, ControllerSpec, LimitsSpec, ReferenceSpec
from quadsim.io.errors import ScenarioError, error_from_validation, given, one_line, suggest, value_reason
from quadsim.io.limits import MAX_NAME, MAX_SCENARIO_BYTES, MAX_TABLE_ROWS
from quadsim.io.overrides import apply_overrides
from quadsim.io.physics_spec import (AeroSpec, FaultSpec, GroundSpec, MassChangeSpec, MotorSpec, SensorSpec,
                                     WindSpec)
from quadsim.io.schema import (HINTS, LAYOUT_ROTORS, MISSING_HINTS, PRESETS, UNITS, InitialSpec, InputSpec,
                               SimulationSpec, StrictModel, Text, VehicleSpec)

__all__ = ["PRESETS", "Scenario", "builtin_folder", "builtin_names", "builtin_text", "load_scenario", "preset_dict",
           "read_scenario_data", "resolve_files", "scenario_from_data"]

#: Optional-physics tables that change the dynamics when present (see :attr:`Scenario.effects`).
EFFECT_TABLES = ("motors", "aero", "wind", "ground", "mass_change", "faults")


class Scenario(StrictModel):
    """A validated, resolved scenario (presets expanded). Build with :func:`load_scenario`."""

    name: Annotated[str, Field(max_length=MAX_NAME)] | None = None
    description: Text | None = None
    vehicle: VehicleSpec
    initial: InitialSpec = InitialSpec()
    input: InputSpec | None = None  # open loop: rotor commands
    controller: ControllerSpec | None = None  # closed loop: controller and reference, instead of [input]
    reference: ReferenceSpec | None = None
    limits: LimitsSpec | None = None
    actuators: ActuatorSpec | None = None
    simulation: SimulationSpec
    seed: Annotated[int, Field(ge=0)] | None = None  # random streams (turbulence, sensors); default 0
    motors: MotorSpec | None = None  # optional physics (docs/physics.md): absent = off
    aero: AeroSpec | None = None
    wind: WindSpec | None = None
    ground: GroundSpec | None = None
    mass_change: MassChangeSpec | None = None
    faults: Annotated[list[FaultSpec], Field(min_length=1, max_length=MAX_TABLE_ROWS)] | None = None
    sensors: SensorSpec | None = None

    @model_validator(mode="after")
    def _check(self) -> Scenario:
        check_scenario(self)
        return self

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain data (what ``summary.json`` stores)."""
        return self.model_dump(mode="json", exclude_none=True)

    def hash(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`to_dict` (first 16 hex digits)."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def n_rotors(self) -> int:
        """Number of rotors of the vehicle."""
        if self.vehicle.rotors:
            return len(self.vehicle.rotors)
        return LAYOUT_ROTORS.get(self.vehicle.layout, 4)

    @property
    def effects(self) -> tuple[str, ...]:
        """Names of the optional-physics tables that change the dynamics (empty: the papers' model).

        ``sensors`` only reads the trajectory, so it is not listed; tilted rotors and a centre-of-mass
        offset are geometry and are listed as ``"tilted rotors"`` (they need the effects plant for the
        lateral rotor force).
        """
        on = [k for k in EFFECT_TABLES if getattr(self, k) is not None and _active(k, getattr(self, k))]
        if self.vehicle.rotors and any(r.axis is not None for r in self.vehicle.rotors):
            from quadsim.io.vehicle import build_rotors

            if build_rotors(self.vehicle, self.simulation.frame).tilted:
                on.append("tilted rotors")
        return tuple(on)

    @property
    def closed_loop(self) -> bool:
        """True if a controller flies the vehicle (``[controller]`` and ``[reference]``)."""
        return self.controller is not None

    def closed_loop_spec(self) -> ClosedLoopSpec:
        """The closed-loop tables as one :class:`~quadsim.io.control_spec.ClosedLoopSpec`."""
        return ClosedLoopSpec(controller=self.controller, reference=self.reference,
                              limits=self.limits or LimitsSpec(), actuators=self.actuators or ActuatorSpec())


def _active(key: str, table: Any) -> bool:
    """True if an optional-physics table changes the dynamics (a table with every effect zero is off)."""
    if key == "motors":
        return table.dynamics or table.rotor_inertia is not None
    if key == "aero":
        return (any(v is not None and any(x != 0 for x in v) for v in (table.quadratic_drag, table.rotor_drag))
                or any(bool(getattr(table, k)) for k in ("induced_drag", "flapping_moment", "flapping_lateral")))
    if key == "wind":
        tb = table.turbulence
        turb = tb is not None and (tb.sigma is None or any(x != 0 for x in tb.sigma))
        return any(x != 0 for x in table.velocity) or bool(table.steps) or bool(table.gusts) or turb
    if key == "mass_change":
        return bool(table.drops) or table.flow_rate > 0 or any(x > 0 for x in table.inertia_flow_rate)
    return True  # ground, faults


# ----------------------------------------------------------------------------------------------
# Presets and built-in scenarios


#: Tables a preset file may carry besides its ``[vehicle]`` keys (``quadsim identify`` writes them);
#: a scenario inherits them where it does not set them itself.
PRESET_TABLES = ("motors", "aero")


def _preset_file(name: str) -> dict[str, Any]:
    """Raw data of a built-in preset or of a preset file (a path ending in ``.toml``), read bounded."""
    if name in PRESETS:
        path = Path(str(resources.files("quadsim.io").joinpath("presets", f"{name}.toml")))
    elif not name.endswith(".toml"):
        raise ScenarioError("vehicle.preset", f"unknown preset '{name}'{suggest(name, PRESETS)} (valid: "
                                              f"{', '.join(PRESETS)}, or a preset file NAME.toml)")
    else:
        path = Path(name)
    try:
        text = read_input_bytes(path, MAX_SCENARIO_BYTES).decode("utf-8")
    except (OSError, InputFileError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ScenarioError("vehicle.preset", f"cannot read preset file '{name}': {reason}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("vehicle.preset",
                            f"preset file '{name}' is not valid TOML: {one_line(str(exc))}") from None


def preset_dict(name: str) -> dict[str, Any]:
    """The ``[vehicle]`` keys of a preset (``quadsim/io/presets/NAME.toml`` or a preset file), NED/FRD.

    A preset file's ``frame`` names the body axes of its vectors; FLU vectors (``com_offset``,
    rotor positions and axes) are converted to FRD here.
    """
    data = {k: v for k, v in _preset_file(name).items() if k not in PRESET_TABLES}
    frame = data.pop("frame", "NED")
    if frame not in ("NED", "ENU"):
        raise ScenarioError("vehicle.preset",
                            f"preset file '{name}': frame must be 'NED' or 'ENU', got {given(frame)}")
    return _flip_body_vectors(data) if frame == "ENU" else data


def _flip_body_vectors(vehicle: dict[str, Any]) -> dict[str, Any]:
    """``[vehicle]`` keys with their body vectors mapped FLU <-> FRD (spec 1.6, an involution)."""
    def flip(v):
        return [v[0], -v[1], -v[2]] if isinstance(v, list) and len(v) == 3 else v

    out = dict(vehicle)
    if "com_offset" in out:
        out["com_offset"] = flip(out["com_offset"])
    if isinstance(out.get("rotors"), list):
        out["rotors"] = [{**r, **{k: flip(r[k]) for k in ("position", "axis") if k in r}} if isinstance(r, dict) else r
                         for r in out["rotors"]]
    return out


def preset_tables(name: str) -> dict[str, Any]:
    """The ``[motors]`` / ``[aero]`` tables of a preset file (empty for the built-in presets)."""
    return {k: v for k, v in _preset_file(name).items() if k in PRESET_TABLES and isinstance(v, dict)}


def builtin_folder() -> Path:
    """The folder of the built-in scenarios (what their relative file names refer to)."""
    return Path(str(resources.files("quadsim.io").joinpath("scenarios")))


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    folder = resources.files("quadsim.io").joinpath("scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """TOML text of a built-in scenario."""
    return resources.files("quadsim.io").joinpath("scenarios", f"{name}.toml").read_text()


# ----------------------------------------------------------------------------------------------
# Loading


def read_scenario_data(source: str | Path) -> dict[str, Any]:
    """Parse a scenario from a TOML path or a built-in name into raw data (not yet validated)."""
    path = Path(source)
    if path.suffix == ".toml" or path.exists():
        try:
            raw = read_input_bytes(path, MAX_SCENARIO_BYTES)
        except OSError as exc:
            raise ScenarioError(str(source), f"cannot read: {exc.strerror or exc}") from None
        except InputFileError as exc:
            raise ScenarioError(str(source), f"cannot read: {exc}; a scenario is a TOML file") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError(str(source), f"not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset "
                                             f"{exc.start}); a scenario is a TOML file") from None
    elif str(source) in builtin_names():
        text = builtin_text(str(source))
    else:
        raise ScenarioError(str(source), f"no such file or built-in scenario{suggest(str(source), builtin_names())} "
                                         "(see 'quadsim examples')")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(source), f"invalid TOML: {one_line(str(exc))}") from None
    except RecursionError:
        raise ScenarioError(str(source), "invalid TOML: values nested too deeply") from None
    except ValueError:  # int() of a literal with more than sys.get_int_max_str_digits() digits
        digits = sys.get_int_max_str_digits()
        raise ScenarioError(str(source), f"invalid TOML: an integer literal has more than {digits} digits") from None


def load_scenario(source: str | Path | dict[str, Any], overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load, override and validate a scenario.

    Parameters
    ----------
    source : str, Path or dict
        A TOML file path, a built-in scenario name (``quadsim examples``) or raw scenario data.
    overrides : list of str
        ``"key.path=value"`` items (TOML values; ``initial.attitude[0]=0.1`` indexes a list; a
        list that only the vehicle preset supplies, such as ``vehicle.inertia[2]``, can be indexed too).

    Raises
    ------
    ScenarioError
        Naming the first offending key and the reason.
    """
    try:
        data = copy.deepcopy(source) if isinstance(source, dict) else read_scenario_data(source)
        data = apply_overrides(data, overrides, defaults=_preset_defaults)
        if not isinstance(source, dict):
            resolve_files(data, _source_folder(source))
        return scenario_from_data(data)
    except RecursionError:
        raise ScenarioError(str(source) if not isinstance(source, dict) else "scenario",
                            "values nested too deeply") from None


def _source_folder(source: str | Path) -> Path:
    """Folder that relative file names in a scenario refer to (a built-in's: the package folder)."""
    path = Path(source)
    if path.suffix == ".toml" or path.exists():
        return path.resolve().parent
    return builtin_folder()


def resolve_files(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """Make ``reference.file`` absolute, relative to ``folder`` (the scenario file's); returns ``data``."""
    ref = data.get("reference")
    if isinstance(ref, dict) and isinstance(ref.get("file"), str) and not Path(ref["file"]).is_absolute():
        ref["file"] = str(folder / ref["file"])
    veh = data.get("vehicle")  # a preset file next to the scenario
    if isinstance(veh, dict) and isinstance(veh.get("preset"), str) and veh["preset"].endswith(".toml") \
            and not Path(veh["preset"]).is_absolute() and (folder / veh["preset"]).exists():
        veh["preset"] = str(folder / veh["preset"])
    return data


def scenario_from_data(data: dict[str, Any]) -> Scenario:
    """Validate raw scenario data (presets are expanded first)."""
    if not isinstance(data, dict):
        raise ScenarioError("scenario", f"expected a table of keys, got {given(data)}")
    data = _expand_preset(data)
    try:
        with np.errstate(all="ignore"):  # no RuntimeWarning lines on stderr: errors are reported as one line
            return Scenario.model_validate(data)
    except ValidationError as exc:
        raise error_from_validation(exc, Scenario, _REASON, missing_hints=MISSING_HINTS) from None


#: How the type and bound errors of a scenario read (with the units and accepted forms of its keys).
_REASON = partial(value_reason, units=UNITS, hints=HINTS)


def _preset_defaults(data: dict[str, Any]) -> dict[str, Any] | None:
    """``{"vehicle": <preset keys>}`` for the data's vehicle preset (for indexed overrides), else None."""
    vehicle = data.get("vehicle") if isinstance(data, dict) else None
    name = vehicle.get("preset") if isinstance(vehicle, dict) else None
    if not isinstance(name, str) or (name not in PRESETS and not name.endswith(".toml")):
        return None
    return {"vehicle": preset_dict(name)}


def _expand_preset(data: dict[str, Any]) -> dict[str, Any]:
    vehicle = data.get("vehicle")
    if not isinstance(vehicle, dict) or "preset" not in vehicle:
        return data
    name = vehicle["preset"]
    if not isinstance(name, str):
        raise ScenarioError("vehicle.preset", f"expected a preset name ({', '.join(PRESETS)}), got {given(name)}")
    base = preset_dict(name)
    if "rotors" in vehicle:
        base.pop("layout", None)
        base.pop("arm_length", None)
    sim = data.get("simulation")
    if isinstance(sim, dict) and sim.get("frame") == "ENU":  # preset vectors are FRD: to the scenario's FLU
        base = _flip_body_vectors(base)
    base.update(vehicle)
    out = {**data, "vehicle": base}
    for table, keys in preset_tables(name).items():  # a preset file's [motors] / [aero]: scenario keys win
        mine = data.get(table)
        out[table] = {**keys, **mine} if isinstance(mine, dict) else keys if mine is None else mine
    return out
