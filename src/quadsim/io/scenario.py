"""Scenario files (TOML): schema, validation, presets, overrides, resolution.

A scenario is validated completely on load; every problem is reported as a
:class:`~quadsim.io.errors.ScenarioError` naming the key path and the reason. The contract of the
keys is documented in the README ("Scenario files"); unknown keys are errors, with the nearest
valid key suggested.
"""

from __future__ import annotations

import copy
import datetime
import difflib
import hashlib
import json
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, model_validator

from quadsim.io.control_spec import (ActuatorSpec, ClosedLoopSpec, ControllerSpec, LimitsSpec, ReferenceSpec,
                                     check_closed_loop)
from quadsim.io.errors import KeyedValueError, ScenarioError, one_line
from quadsim.io.physics_spec import (AeroSpec, FaultSpec, GroundSpec, MassChangeSpec, MotorSpec, SensorSpec,
                                     WindSpec)
from quadsim.model.params import STANDARD_GRAVITY

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
NonNegVec3 = Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=3, max_length=3)]
Spin = Literal[-1, 1]


def _nested(value: Any) -> str:
    """Union discriminator: a list that holds a list is a matrix / table, anything else a vector / row."""
    return "<table>" if isinstance(value, list) and any(isinstance(e, list) for e in value) else "<row>"


# A principal-moment vector [Jxx, Jyy, Jzz] or a full 3x3 matrix; the branch is chosen by shape so
# that an error is reported against the form the user meant.
Inertia = Annotated[Union[Annotated[Vec3, Tag("<row>")],
                          Annotated[list[Vec3], Field(min_length=3, max_length=3), Tag("<table>")]],
                    Discriminator(_nested)]
# One command row (one value per rotor) or a table of rows (with ``times``).
Command = Annotated[Union[Annotated[list[float], Tag("<row>")], Annotated[list[list[float]], Tag("<table>")]],
                    Discriminator(_nested)]
_UNION_TAGS = ("<row>", "<table>")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class RotorSpec(_Strict):
    """One rotor of ``[[vehicle.rotors]]`` (positions in the scenario's body axes)."""

    position: Vec3  # m
    spin: Spin  # +1 counter-clockwise seen from above
    thrust_coefficient: Annotated[float, Field(ge=0)] | None = None  # N/(rad/s)^2
    torque_coefficient: Annotated[float, Field(ge=0)] | None = None  # N m/(rad/s)^2
    axis: Vec3 | None = None  # thrust direction in the scenario's body axes (default: up); normalized


class VehicleSpec(_Strict):
    """``[vehicle]``: rigid body and rotors."""

    preset: str | None = None
    description: str | None = None
    mass: Annotated[float, Field(gt=0)]  # kg
    inertia: Inertia  # kg m^2
    layout: Literal["+", "x", "hex+", "hexx", "octo+", "octox", "coax-x"] | None = None
    coax_spacing: Annotated[float, Field(gt=0)] | None = None  # m, layout = "coax-x": upper to lower rotor
    rotors: Annotated[list[RotorSpec], Field(min_length=1)] | None = None
    arm_length: Annotated[float, Field(gt=0)] | None = None  # m
    thrust_coefficient: Annotated[float, Field(ge=0)] | None = None  # N/(rad/s)^2
    torque_coefficient: Annotated[float, Field(ge=0)] | None = None  # N m/(rad/s)^2
    spin: list[Spin] | None = None
    gravity: Annotated[float, Field(gt=0)] = STANDARD_GRAVITY  # m/s^2
    linear_drag: NonNegVec3 = [0.0, 0.0, 0.0]  # N s/m, world axes (spec 5.1)
    angular_damping: NonNegVec3 = [0.0, 0.0, 0.0]  # N m s/rad, body axes (spec 5.1)
    com_offset: Vec3 | None = None  # m, body axes: centre of mass relative to the rotor geometry's origin


class InitialSpec(_Strict):
    """``[initial]``: the starting state, in the scenario's frame."""

    position: Vec3 = [0.0, 0.0, 0.0]  # m, world
    velocity: Vec3 = [0.0, 0.0, 0.0]  # m/s, world
    attitude: Vec3 | None = None  # rad, ZYX (roll, pitch, yaw)
    attitude_deg: Vec3 | None = None  # deg
    angular_velocity: Vec3 = [0.0, 0.0, 0.0]  # rad/s, body


class InputSpec(_Strict):
    """``[input]``: open-loop rotor commands (exactly one of the three kinds)."""

    rotor_speeds: Command | None = None  # rad/s
    rotor_thrusts: Command | None = None  # N
    hover: bool | None = None  # constant hover command from the allocation (spec section 6)
    throttle: Command | None = None  # 1, normalised throttle in [0, 1] through motors.throttle_map
    times: list[float] | None = None  # s, rows of a table


class SimulationSpec(_Strict):
    """``[simulation]``: horizon, step, integrator, attitude form, frame."""

    duration: Annotated[float, Field(gt=0)]  # s
    dt: Annotated[float, Field(gt=0)] = 0.001  # s
    integrator: Literal["rk4", "euler", "RK45", "DOP853", "LSODA"] = "rk4"
    attitude_model: Literal["quaternion", "euler"] = "quaternion"
    frame: Literal["NED", "ENU"] = "NED"
    rtol: Annotated[float, Field(gt=0, lt=1)] = 1e-10  # adaptive integrators only
    atol: Annotated[float, Field(gt=0)] = 1e-12  # adaptive integrators only


class Scenario(_Strict):
    """A validated, resolved scenario (presets expanded). Build with :func:`load_scenario`."""

    name: str | None = None
    description: str | None = None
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
    faults: Annotated[list[FaultSpec], Field(min_length=1)] | None = None
    sensors: SensorSpec | None = None

    @model_validator(mode="after")
    def _check(self) -> Scenario:
        _check_scenario(self)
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
        return _LAYOUT_ROTORS.get(self.vehicle.layout, 4)

    @property
    def effects(self) -> tuple[str, ...]:
        """Names of the optional-physics tables that change the dynamics (empty: the papers' model).

        ``sensors`` only reads the trajectory, so it is not listed; tilted rotors and a centre-of-mass
        offset are geometry and are listed as ``"tilted rotors"`` (they need the effects plant for the
        lateral rotor force).
        """
        on = [k for k in _EFFECT_TABLES if getattr(self, k) is not None and _active(k, getattr(self, k))]
        if self.vehicle.rotors and any(r.axis is not None for r in self.vehicle.rotors):
            from quadsim.io.build import build_rotors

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


_KeyError = KeyedValueError  # validators raise it with the key path; _to_scenario_error unwraps it
_LAYOUT_ROTORS = {"+": 4, "x": 4, "hex+": 6, "hexx": 6, "octo+": 8, "octox": 8, "coax-x": 8}
_EFFECT_TABLES = ("motors", "aero", "wind", "ground", "mass_change", "faults")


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


def _check_scenario(s: Scenario) -> None:
    """Cross-field checks that types alone cannot express."""
    v = s.vehicle
    _check_inertia(v.inertia)
    if v.rotors is None and v.layout is None:
        raise _KeyError("vehicle.layout", 'missing: give layout = "+", "x", "hex+", "hexx", "octo+", "octox" or '
                                          '"coax-x", or [[vehicle.rotors]] tables')
    if v.rotors is not None and v.layout is not None:
        raise _KeyError("vehicle.layout", "give either layout or [[vehicle.rotors]], not both")
    if v.layout is not None and v.arm_length is None:
        raise _KeyError("vehicle.arm_length", f'missing: required with layout = "{v.layout}"')
    n = s.n_rotors
    for i, rotor in enumerate(v.rotors or []):
        for coef in ("thrust_coefficient", "torque_coefficient"):
            if getattr(rotor, coef) is None and getattr(v, coef) is None:
                raise _KeyError(f"vehicle.rotors[{i}].{coef}", f"missing: set it here or as vehicle.{coef}")
    if v.rotors is None:
        for coef in ("thrust_coefficient", "torque_coefficient"):
            if getattr(v, coef) is None:
                raise _KeyError(f"vehicle.{coef}", "missing")
    if v.spin is not None and len(v.spin) != n:
        raise _KeyError("vehicle.spin", f"has {len(v.spin)} entries, the vehicle has {n} rotors")
    if v.coax_spacing is not None and v.layout != "coax-x":
        raise _KeyError("vehicle.coax_spacing", 'only used with layout = "coax-x"')
    for i, rotor in enumerate(v.rotors or []):
        if rotor.axis is not None and not math.fsum(a * a for a in rotor.axis) > 0:
            raise _KeyError(f"vehicle.rotors[{i}].axis", "must be a nonzero vector")
    _check_authority(s)
    ini = s.initial
    if ini.attitude is not None and ini.attitude_deg is not None:
        raise _KeyError("initial.attitude_deg", "give either attitude (rad) or attitude_deg, not both")
    _check_mode(s, n)
    from quadsim.io.physics_check import check_physics  # local: it uses this module's helpers

    check_physics(s, n)
    sim = s.simulation
    if sim.dt > sim.duration:
        raise _KeyError("simulation.dt", f"must be <= simulation.duration ({sim.duration:g} s), got {sim.dt:g} s")
    if sim.duration / sim.dt > 5e7:
        raise _KeyError("simulation.dt", f"gives {sim.duration / sim.dt:.3g} steps, more than 5e7")


def _check_inertia(inertia: list) -> None:
    J = np.diag(inertia) if not isinstance(inertia[0], list) else np.array(inertia, dtype=float)
    if not np.allclose(J, J.T, rtol=1e-12, atol=0.0):
        i, j = np.unravel_index(np.argmax(np.abs(J - J.T)), J.shape)
        raise _KeyError("vehicle.inertia", f"must be symmetric, got [{i}][{j}] = {_num(J[i, j])} "
                                           f"but [{j}][{i}] = {_num(J[j, i])}")
    scale = float(np.abs(J).max())
    if scale == 0.0:
        raise _KeyError("vehicle.inertia", "must be positive definite, got all zeros")
    try:
        eig = np.linalg.eigvalsh(J / scale) * scale  # scaled: no overflow for huge or tiny entries
    except np.linalg.LinAlgError:
        raise _KeyError("vehicle.inertia", "eigenvalues could not be computed") from None
    if eig[0] <= 0:
        what = "moments" if not isinstance(inertia[0], list) else "eigenvalues"
        raise _KeyError("vehicle.inertia", f"must be positive definite ({what} must be > 0 kg m^2), got "
                                           f"{what} {', '.join(_num(e) for e in eig)}")
    a, b, c = eig
    if c > a + b + 1e-12 * c:
        raise _KeyError("vehicle.inertia",
                        f"principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 violate the triangle inequality "
                        f"({c:.4g} > {a:.4g} + {b:.4g}): no rigid body has them")


def _check_authority(s: Scenario) -> None:
    from quadsim.io.build import build_rotors  # local: build depends on this module's types

    v = s.vehicle
    key = "vehicle.rotors" if v.rotors is not None else "vehicle"
    rotors = build_rotors(v, s.simulation.frame)
    mixer = np.array(rotors.mixer, dtype=float)
    if not np.all(np.isfinite(mixer)):
        raise _KeyError(key, "rotor positions times coefficients overflow (values too large)")
    if not np.any(rotors.k_F > 0):
        raise _KeyError(key, "no thrust authority: every thrust coefficient is zero")
    n = rotors.n
    if n < 4:
        raise _KeyError(key, f"no thrust authority: {n} rotor{'s' if n != 1 else ''} cannot set thrust, roll, "
                             "pitch and yaw independently (at least 4 are needed)")
    # Rank of the row-normalized mixer: each of T, tau_x, tau_y, tau_z counts once it is reachable at all.
    peak = np.abs(mixer).max(axis=1, keepdims=True)
    rank = np.linalg.matrix_rank(mixer / np.where(peak > 0, peak, 1.0), tol=1e-9)
    if rank >= 4:
        return
    if not np.any(mixer[1:3]):
        why = "every rotor is on the vertical axis through the centre of mass: no roll or pitch torque"
    elif not np.any(rotors.k_M > 0):
        why = "every torque coefficient is zero: no yaw torque"
    elif np.all(rotors.spin == rotors.spin[0]):
        why = "every rotor spins the same way: yaw torque cannot be set apart from thrust"
    else:
        why = "the rotors cannot set thrust, roll, pitch and yaw independently"
    raise _KeyError(key, f"no thrust authority: {why} (mixer rank {rank} < 4)")


def _check_mode(s: Scenario, n: int) -> None:
    """Open loop ([input]) or closed loop ([controller] and [reference]), exactly one of them."""
    closed = [k for k in ("controller", "reference") if getattr(s, k) is not None]
    if s.input is not None and closed:
        raise _KeyError("input", f"not used with [{closed[0]}]: in a closed loop the controller commands the rotors")
    if s.input is None and not closed:
        raise _KeyError("input", "missing: give [input] rotor commands, or [controller] and [reference] for a closed loop")
    if len(closed) == 1:
        other = "reference" if closed[0] == "controller" else "controller"
        raise _KeyError(other, f"missing: a closed loop needs both [controller] and [reference] (got [{closed[0]}])")
    if closed:
        try:
            check_closed_loop(s.simulation, n, s.closed_loop_spec())
        except ScenarioError as exc:
            raise _KeyError(exc.key, exc.reason) from None
        return
    for k in ("limits", "actuators"):
        if getattr(s, k) is not None:
            raise _KeyError(k, "only used in a closed loop (with [controller] and [reference])")
    _check_input(s.input, n)


def _check_input(inp: InputSpec, n: int) -> None:
    given = [k for k in ("rotor_speeds", "rotor_thrusts", "throttle", "hover") if getattr(inp, k) is not None]
    if len(given) != 1:
        raise _KeyError("input", "give exactly one of rotor_speeds, rotor_thrusts, throttle, hover = true"
                        + (f" (got {', '.join(given)})" if given else ""))
    kind = given[0]
    if kind == "hover":
        if not inp.hover:
            raise _KeyError("input.hover", "must be true when given")
        if inp.times is not None:
            raise _KeyError("input.times", "not used with hover = true")
        return
    rows = getattr(inp, kind)
    if rows and isinstance(rows[0], list):
        if inp.times is None:
            raise _KeyError("input.times", f"missing: required when input.{kind} is a table")
        if len(inp.times) != len(rows):
            raise _KeyError("input.times", f"has {len(inp.times)} entr{'y' if len(inp.times) == 1 else 'ies'}, "
                                           f"input.{kind} has {len(rows)} row{'' if len(rows) == 1 else 's'}")
        for j, (a, b) in enumerate(zip(inp.times, inp.times[1:])):
            if b <= a:
                raise _KeyError(f"input.times[{j + 1}]", f"times must increase strictly, got {_num(b)} s "
                                                          f"after {_num(a)} s")
        for j, row in enumerate(rows):
            _check_row(f"input.{kind}[{j}]", row, n)
    else:
        if inp.times is not None:
            raise _KeyError("input.times", f"given but input.{kind} is not a table (a list of rows)")
        _check_row(f"input.{kind}", rows, n)


def _check_row(key: str, row: list[float], n: int) -> None:
    if len(row) != n:
        raise _KeyError(key, f"has {len(row)} entries, the vehicle has {n} rotors")
    unit = "rad/s" if "rotor_speeds" in key else ("" if "throttle" in key else "N")
    for i, x in enumerate(row):
        if x < 0:
            raise _KeyError(f"{key}[{i}]", f"must be >= 0{' ' + unit if unit else ''}, got {_num(x)}")
        if "throttle" in key and x > 1:
            raise _KeyError(f"{key}[{i}]", f"must be <= 1 (normalised throttle), got {_num(x)}")


# ----------------------------------------------------------------------------------------------
# Loading

PRESETS = ("crazyflie2", "crazyflie21", "f450", "os4", "hexacopter", "octocopter")


#: Tables a preset file may carry besides its ``[vehicle]`` keys (``quadsim identify`` writes them);
#: a scenario inherits them where it does not set them itself.
PRESET_TABLES = ("motors", "aero")


def _preset_file(name: str) -> dict[str, Any]:
    """Raw data of a built-in preset or of a preset file (a path ending in ``.toml``)."""
    if name in PRESETS:
        return tomllib.loads(resources.files("quadsim.io").joinpath("presets", f"{name}.toml").read_text())
    if not name.endswith(".toml"):
        raise ScenarioError("vehicle.preset", f"unknown preset '{name}'{_suggest(name, PRESETS)} (valid: "
                                              f"{', '.join(PRESETS)}, or a preset file NAME.toml)")
    try:
        return tomllib.loads(Path(name).read_text())
    except OSError as exc:
        raise ScenarioError("vehicle.preset", f"cannot read preset file '{name}': {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError("vehicle.preset",
                            f"preset file '{name}' is not valid TOML: {_one_line(str(exc))}") from None


def preset_dict(name: str) -> dict[str, Any]:
    """The ``[vehicle]`` keys of a preset (``quadsim/io/presets/NAME.toml`` or a preset file), NED/FRD.

    A preset file's ``frame`` names the body axes of its vectors; FLU vectors (``com_offset``,
    rotor positions and axes) are converted to FRD here.
    """
    data = {k: v for k, v in _preset_file(name).items() if k not in PRESET_TABLES}
    frame = data.pop("frame", "NED")
    if frame not in ("NED", "ENU"):
        raise ScenarioError("vehicle.preset",
                            f"preset file '{name}': frame must be 'NED' or 'ENU', got {_given(frame)}")
    return _flip_body_vectors(data) if frame == "ENU" else data


def _flip_body_vectors(vehicle: dict[str, Any]) -> dict[str, Any]:
    """``[vehicle]`` keys with their body vectors mapped FLU <-> FRD (spec 1.6, an involution)."""
    flip = lambda v: [v[0], -v[1], -v[2]] if isinstance(v, list) and len(v) == 3 else v  # noqa: E731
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


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    folder = resources.files("quadsim.io").joinpath("scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """TOML text of a built-in scenario."""
    return resources.files("quadsim.io").joinpath("scenarios", f"{name}.toml").read_text()


def read_scenario_data(source: str | Path) -> dict[str, Any]:
    """Parse a scenario from a TOML path or a built-in name into raw data (not yet validated)."""
    path = Path(source)
    if path.suffix == ".toml" or path.exists():
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ScenarioError(str(source), f"cannot read: {exc.strerror or exc}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ScenarioError(str(source), f"not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset "
                                             f"{exc.start}); a scenario is a TOML file") from None
    elif str(source) in builtin_names():
        text = builtin_text(str(source))
    else:
        raise ScenarioError(str(source), f"no such file or built-in scenario{_suggest(str(source), builtin_names())} "
                                         "(see 'quadsim examples')")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(source), f"invalid TOML: {_one_line(str(exc))}") from None
    except RecursionError:
        raise ScenarioError(str(source), "invalid TOML: values nested too deeply") from None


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
    from quadsim.io.overrides import apply_overrides

    try:
        data = copy.deepcopy(source) if isinstance(source, dict) else read_scenario_data(source)
        data = apply_overrides(data, overrides, defaults=_preset_defaults)
        if not isinstance(source, dict):
            _resolve_files(data, _source_folder(source))
        return scenario_from_data(data)
    except RecursionError:
        raise ScenarioError(str(source) if not isinstance(source, dict) else "scenario",
                            "values nested too deeply") from None


def _source_folder(source: str | Path) -> Path:
    """Folder that relative file names in a scenario refer to (a built-in's: the package folder)."""
    path = Path(source)
    if path.suffix == ".toml" or path.exists():
        return path.resolve().parent
    return Path(str(resources.files("quadsim.io").joinpath("scenarios")))


def _resolve_files(data: dict[str, Any], folder: Path) -> None:
    """Make ``reference.file`` absolute, relative to the scenario file's folder."""
    ref = data.get("reference")
    if isinstance(ref, dict) and isinstance(ref.get("file"), str) and not Path(ref["file"]).is_absolute():
        ref["file"] = str(folder / ref["file"])
    veh = data.get("vehicle")  # a preset file next to the scenario
    if isinstance(veh, dict) and isinstance(veh.get("preset"), str) and veh["preset"].endswith(".toml") \
            and not Path(veh["preset"]).is_absolute() and (folder / veh["preset"]).exists():
        veh["preset"] = str(folder / veh["preset"])


def scenario_from_data(data: dict[str, Any]) -> Scenario:
    """Validate raw scenario data (presets are expanded first)."""
    if not isinstance(data, dict):
        raise ScenarioError("scenario", f"expected a table of keys, got {_given(data)}")
    data = _expand_preset(data)
    try:
        with np.errstate(all="ignore"):  # no RuntimeWarning lines on stderr: errors are reported as one line
            return Scenario.model_validate(data)
    except ValidationError as exc:
        raise _to_scenario_error(exc) from None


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
        raise ScenarioError("vehicle.preset", f"expected a preset name ({', '.join(PRESETS)}), got {_given(name)}")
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


# ----------------------------------------------------------------------------------------------
# Error messages: one line, the key path and a reason that says what was expected and what was given

_UNITS = {
    "vehicle.mass": "kg", "vehicle.inertia": "kg m^2", "vehicle.arm_length": "m",
    "vehicle.thrust_coefficient": "N/(rad/s)^2", "vehicle.torque_coefficient": "N m/(rad/s)^2",
    "vehicle.rotors.thrust_coefficient": "N/(rad/s)^2", "vehicle.rotors.torque_coefficient": "N m/(rad/s)^2",
    "vehicle.rotors.position": "m", "vehicle.gravity": "m/s^2", "vehicle.linear_drag": "N s/m",
    "vehicle.angular_damping": "N m s/rad", "initial.position": "m", "initial.velocity": "m/s",
    "initial.attitude": "rad", "initial.attitude_deg": "deg", "initial.angular_velocity": "rad/s",
    "input.rotor_speeds": "rad/s", "input.rotor_thrusts": "N", "input.times": "s",
    "motors.time_constant": "s", "motors.time_constant_up": "s", "motors.time_constant_down": "s",
    "motors.speed_min": "rad/s", "motors.speed_max": "rad/s", "motors.slew_rate_max": "rad/s^2",
    "motors.rotor_inertia": "kg m^2", "aero.quadratic_drag": "N s^2/m^2", "aero.rotor_drag": "kg/rad",
    "aero.induced_drag": "kg/rad",
    "wind.velocity": "m/s", "ground.natural_frequency": "rad/s", "ground.friction_speed": "m/s",
    "ground.crash_speed": "m/s", "ground.rotor_radius": "m", "mass_change.flow_rate": "kg/s",
    "mass_change.drops.mass": "kg", "faults.time": "s", "sensors.imu.rate_hz": "Hz", "sensors.mocap.rate_hz": "Hz",
    "simulation.duration": "s", "simulation.dt": "s",
}

_EXPECTED = {  # pydantic error type -> what the key expects
    "float_type": "a number", "float_parsing": "a number", "int_type": "an integer", "int_parsing": "an integer",
    "bool_type": "true or false", "bool_parsing": "true or false", "string_type": "a string",
    "list_type": "a list", "dict_type": "a table", "model_type": "a table", "model_attributes_type": "a table",
}

_HINTS = {  # key (indices removed) -> the accepted forms, added to type errors
    "vehicle.inertia": "[Jxx, Jyy, Jzz] or a 3x3 matrix",
    "input.rotor_speeds": "one speed per rotor, or a table of rows with input.times",
    "input.rotor_thrusts": "one thrust per rotor, or a table of rows with input.times",
    "input.throttle": "one throttle in [0, 1] per rotor, or a table of rows with input.times",
    "vehicle.rotors": "[[vehicle.rotors]] tables",
}


def _to_scenario_error(exc: ValidationError) -> ScenarioError:
    errors = exc.errors(include_url=False)
    # An unknown key (usually a typo) explains the "missing" errors that come with it: report it first.
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    if err["type"] == "value_error" and isinstance(err.get("ctx", {}).get("error"), _KeyError):
        inner: _KeyError = err["ctx"]["error"]
        return ScenarioError(inner.key, inner.reason)
    loc = list(err["loc"])
    kind = err["type"]
    if kind == "extra_forbidden":
        loc = [p for p in loc[:-1] if not _is_union_tag(p)] + loc[-1:]
        key = key_path(loc)
        valid = _fields_at(loc[:-1])
        hint = _suggest(str(loc[-1]), valid)
        if not hint and valid:
            hint = f" (valid keys here: {', '.join(valid)})"
        return ScenarioError(key, f"unknown key{hint}")
    loc = [p for p in loc if not _is_union_tag(p)]
    key = key_path(loc)
    field = ".".join(p for p in loc if isinstance(p, str))
    unit = _UNITS.get(field)
    given = err.get("input")
    ctx = err.get("ctx") or {}
    if kind == "missing":
        if field.startswith("vehicle.") and field.count(".") == 1:
            return ScenarioError(key, "missing (required; set it or choose a vehicle.preset: "
                                      f"{', '.join(PRESETS)})")
        return ScenarioError(key, "missing (required)")
    if kind == "finite_number":
        return ScenarioError(key, f"must be a finite number, got {_show(given)}")
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op, bound = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
                     "less_than": ("<", "lt"), "less_than_equal": ("<=", "le")}[kind]
        limit = ctx.get(bound)
        return ScenarioError(key, f"must be {op} {_show(limit)}{' ' + unit if unit else ''}, got {_show(given)}")
    if kind in ("too_short", "too_long"):
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        n = ctx.get("actual_length", len(given) if isinstance(given, list) else "?")
        want = _length_wanted(field, kind, lo, hi, not isinstance(loc[-1], int))
        return ScenarioError(key, f"expected {want}, got {n} item{'s' if n != 1 else ''}: {_show(given)}")
    if kind == "literal_error":
        options = _literal_options(ctx.get("expected", ""))
        hint = _suggest(given, options) if isinstance(given, str) else ""
        return ScenarioError(key, f"expected {_or(options)}, got {_given(given)}{hint}")
    if kind in _EXPECTED:
        want = _EXPECTED[kind]
        hint = _HINTS.get(field) if kind == "list_type" and not any(isinstance(p, int) for p in loc) else None
        if hint:
            want = f"{want} ({hint})"
        return ScenarioError(key, f"expected {want}, got {_given(given)}")
    msg = err["msg"]
    return ScenarioError(key, f"{msg[0].lower()}{msg[1:]}, got {_given(given)}")


def _length_wanted(field: str, kind: str, lo: Any, hi: Any, outer: bool) -> str:
    item = "numbers" if field not in ("vehicle.rotors",) else "rotors"
    if 3 in (lo, hi) and field != "vehicle.rotors":  # every 3-length constraint is exact: vectors, 3x3 rows
        return "3 rows of 3 numbers (a 3x3 matrix)" if field == "vehicle.inertia" and outer else "a list of 3 numbers"
    if lo is not None and lo == hi:
        return f"a list of {lo} {item}"
    if kind == "too_short":
        return f"at least {lo} {item if lo != 1 else item[:-1]}"
    return f"at most {hi} {item}"


def _literal_options(expected: str) -> list[str]:
    """``"'rk4', 'euler' or 'RK45'"`` -> ``["rk4", "euler", "RK45"]`` (or the numbers as text)."""
    items = [p.strip() for p in expected.replace(" or ", ",").split(",") if p.strip()]
    return [p[1:-1] if len(p) >= 2 and p[0] == p[-1] == "'" else p for p in items]


def _or(options: list[str]) -> str:
    shown = [o if o.lstrip("+-").isdigit() else f"'{o}'" for o in options]
    if len(shown) <= 1:
        return "".join(shown)
    return f"{', '.join(shown[:-1])} or {shown[-1]}"


def _is_union_tag(part: Any) -> bool:
    return isinstance(part, str) and (part in _UNION_TAGS or part.startswith(("list[", "function-", "literal["))
                                      or part in ("float", "int", "str", "bool"))


def key_path(loc: list[Any], empty: str = "scenario") -> str:
    """``["vehicle", "rotors", 2, "spin"]`` -> ``vehicle.rotors[2].spin``; odd keys are quoted as in TOML.

    Also used for sweep files (:mod:`quadsim.sweep.spec`); ``empty`` names the root.
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            continue
        name = str(part)
        if not name or not all(c.isascii() and (c.isalnum() or c in "_-") for c in name):
            name = '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'
        out += f".{name}" if out else name
    return out or empty


def _fields_at(loc: list[Any]) -> list[str]:
    model: Any = Scenario
    for part in loc:
        if isinstance(part, int):
            continue
        model = _model_in(model.model_fields[part].annotation) if part in getattr(model, "model_fields", {}) else None
        if model is None:
            return []
    return list(model.model_fields)


def _model_in(annotation: Any) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _suggest(word: str, options: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    if not close:  # case slips ("ned", "Rk4") are not "close" to difflib
        close = [o for o in options if o.lower() == word.lower()][:1]
    return f" (did you mean '{close[0]}'?)" if close else ""


def _num(x: float) -> str:
    """A number as a user typed it: 0.65, -1, 3.13e-05, nan, inf."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.10g}"


def _show(value: Any, limit: int = 60) -> str:
    """A value in TOML notation, shortened to about ``limit`` characters, on one line."""
    text = _toml(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _toml(value: Any, depth: int = 0) -> str:
    if depth > 20:
        return "..."
    if isinstance(value, (bool, int, float)):
        return _num(value)
    if isinstance(value, str):
        return _one_line(repr(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v, depth + 1) for v in value[:20]) + (", ..." if len(value) > 20 else "") + "]"
    if isinstance(value, dict):
        items = list(value.items())
        body = ", ".join(f"{k} = {_toml(v, depth + 1)}" for k, v in items[:20])
        return "{" + body + (", ..." if len(items) > 20 else "") + "}"
    if value is None:
        return "nothing"
    return _one_line(str(value))


def _given(value: Any) -> str:
    """``the string 'abc'``, ``the boolean true``, ``the list [1, 2]``: what the user gave, with its type."""
    if isinstance(value, bool):
        kind = "the boolean"
    elif isinstance(value, (int, float)):
        kind = "the number"
    elif isinstance(value, str):
        kind = "the string"
    elif isinstance(value, (list, tuple)):
        kind = "the list"
    elif isinstance(value, dict):
        kind = "the table"
    elif isinstance(value, (datetime.datetime, datetime.date, datetime.time)):
        kind = "the date/time"
    else:
        kind = "the value"
    return f"{kind} {_show(value)}"


def _one_line(text: str) -> str:
    return one_line(" ".join(text.split(" ")))


def is_finite_tree(value: Any) -> bool:
    """True if every number in a nested structure is finite."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(is_finite_tree(v) for v in value.values())
    if isinstance(value, list):
        return all(is_finite_tree(v) for v in value)
    return True
