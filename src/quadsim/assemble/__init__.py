"""Where a scenario becomes a plant: :func:`assemble` turns a validated Scenario into a :class:`Setup`.

This is the one place that reads a :class:`~quadsim.io.scenario.Scenario` to build what a run
needs, for open and closed loop alike, and the edge where the scenario's frame (NED/FRD or
ENU/FLU, spec 1.6) is converted; the simulation layer below works in NED/FRD only and never
sees a scenario:

* :mod:`quadsim.assemble.plant` - vehicle parameters, rotor command, initial state, time grid,
  optional physics;
* :mod:`quadsim.assemble.control` - nominal vehicle, controller and gains, reference,
  allocation, limits;
* :mod:`quadsim.assemble.sensors` - sensors, the event log's ground plane, drops and faults,
  the seeded random streams.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.assemble.control import control_setup, control_steps, plant_vehicle
from quadsim.assemble.plant import build_command, build_effects, build_params, initial_state, time_grid
from quadsim.assemble.sensors import event_setup, sensor_setup
from quadsim.io.errors import ScenarioError
from quadsim.model.effects import EP_W_MAX, EP_W_MIN
from quadsim.model.frames import Frame
from quadsim.model.precision import DEFAULT_PRECISION
from quadsim.model.state import AttitudeModel
from quadsim.sim.openloop import motor_initial_state
from quadsim.sim.setup import Setup

__all__ = ["Setup", "assemble", "provenance_hash", "with_user_controller"]


def provenance_hash(scenario: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a resolved scenario (first 16 hex digits): the result's ``scenario_hash``."""
    blob = json.dumps(scenario, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def assemble(scenario, folder: Path | None = None) -> Setup:
    """The :class:`Setup` of a validated scenario (NED/FRD, SI).

    Parameters
    ----------
    scenario : Scenario
        From :func:`quadsim.io.scenario.load_scenario` (validated once, there).
    folder : Path, optional
        Folder for relative CSV reference paths (default: as given in the scenario).

    Raises
    ------
    ScenarioError
        Input that only the assembled model can refuse (e.g. a vehicle that cannot hover with
        every rotor turning, actuator limits with no torque authority), naming the key.
    """
    sim = scenario.simulation
    model = AttitudeModel.QUATERNION if sim.attitude_model == "quaternion" else AttitudeModel.EULER
    params = build_params(scenario)
    x0 = initial_state(scenario, model)
    common = dict(name=scenario.name or "run", frame=Frame(sim.frame), model=model,
                  t_grid=time_grid(sim.duration, sim.dt), dt=sim.dt, duration=sim.duration,
                  integrator=sim.integrator, rtol=sim.rtol, atol=sim.atol,
                  precision=sim.precision or DEFAULT_PRECISION, sensors=sensor_setup(scenario),
                  events=event_setup(scenario))
    if not scenario.closed_loop:
        command = build_command(scenario, params)
        effects = build_effects(scenario, params)
        if effects.motor_states:  # motors start at the given speeds, else at the command at t = 0
            x0 = np.concatenate([x0, motor_initial_state(params, command, effects)])
        provenance = scenario.to_dict()
        return Setup(plant=params, effects=effects, x0=x0, command=command, scenario=provenance,
                     scenario_hash=provenance_hash(provenance), **common)
    spec = scenario.closed_loop_spec()
    plant = plant_vehicle(params, spec)
    control = control_setup(scenario, spec, params, len(common["t_grid"]) - 1, folder)
    effects = build_effects(scenario, plant)
    if effects.motor_states:  # motors start at the given speeds, else at the nominal hover speed
        w0 = (effects.initial_speeds if effects.initial_speeds is not None
              else np.clip(np.full(plant.rotors.n, control.omega_hover), effects.EP[EP_W_MIN], effects.EP[EP_W_MAX]))
        x0 = np.concatenate([x0, w0])
    provenance = scenario.to_dict()
    provenance.pop("input", None)
    provenance.update(spec.to_dict())
    provenance.setdefault("actuators", {})["rotor_speed_max"] = float(control.omega_max[0])
    return Setup(plant=plant, effects=effects, x0=x0, control=control, scenario=provenance,
                 scenario_hash=provenance_hash(provenance), **common)


def with_user_controller(setup: Setup, controller) -> Setup:
    """``setup`` flown by a Python controller (:class:`quadsim.control.Controller`) instead of its built-in one.

    The control period follows ``controller.rate_hz``; the provenance names the controller. The
    Python loop flies the papers' plant only.

    Raises
    ------
    ScenarioError
        The setup is open loop, or has optional physics or a controller fed by the sensors.
    ValueError
        The controller's period is not a whole number of physics steps.
    """
    c = setup.control
    if c is None:
        raise ScenarioError("controller", "missing: this scenario is open loop (it has [input])")
    if setup.effects.on or c.mocap.shape[0] > 0:
        raise ScenarioError("controller", "a Python controller flies the papers' plant only: remove the optional "
                                          "physics tables (" + ", ".join(setup.effects.labels or ("sensors",)) + ")")
    if abs(controller.rate_hz - c.controller.rate_hz) > 0:
        c = dataclasses.replace(c, n_sub=control_steps(controller.rate_hz, setup.dt))
    provenance = dict(setup.scenario)
    provenance["controller"] = {"type": f"python:{type(controller).__name__}", "rate_hz": float(controller.rate_hz)}
    return dataclasses.replace(setup, control=c, scenario=provenance, scenario_hash=provenance_hash(provenance))
