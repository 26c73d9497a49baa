"""Fly a closed-loop scenario: build plant, controller, reference and allocation; run; measure.

Entry points:

* :func:`simulate_closed_loop` - a closed-loop scenario (TOML path, built-in name, raw dict, or a
  validated :class:`~quadsim.io.scenario.Scenario` plus a :class:`~quadsim.io.control_spec.ClosedLoopSpec`)
  -> :class:`~quadsim.sim.result.SimResult` with the reference columns and ``metrics``. With
  ``controller=`` a user's Python controller flies the same scenario (slow path).
* :func:`closed_loop_violations` - the limits a result violates (empty list: pass).
* :func:`compare_controllers` - the three built-ins on one reference: one PNG and a metrics table.

Plant and controller are separate on purpose: the controller allocates with the *nominal*
mixer and believes ``controller.nominal_mass`` / ``nominal_inertia`` (default: the vehicle's),
while the plant flies the scenario's vehicle with ``actuators.efficiency`` scaling each rotor's
``k_F`` and ``k_M`` (a weak rotor the controller does not know about).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadsim._version import __version__
from quadsim.control import CONTROLLER_TYPES, BuiltinController
from quadsim.control.allocation import allocation_matrices
from quadsim.control.layout import CtrlKind
from quadsim.control.tuning import authority, default_gains, design_lqr, pack
from quadsim.integrate.status import RunStatus, diverged_reason, singular_reason
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.io.build import build_effects, build_params, initial_state, random_stream, time_grid
from quadsim.io.control_spec import ClosedLoopSpec, check_closed_loop, default_rotor_speed_max, deg
from quadsim.io.errors import ScenarioError
from quadsim.io.scenario import Scenario, load_scenario
from quadsim.model.dynamics import EULER_COS_PITCH_MIN
from quadsim.model.frames import T_W, Frame, world_vectors, wrap_angle
from quadsim.model.params import VehicleParams
from quadsim.model.rotor import RotorSet
from quadsim.model.state import AttitudeModel
from quadsim.model.effects import EP_W_MAX, EP_W_MIN, Effects
from quadsim.sim.closedloop import ALLOC_CLIP, ALLOC_PRIORITIZED, fly_closed_effects_kernel, fly_closed_kernel, fly_python
from quadsim.sim.columns import trajectory_table
from quadsim.sim.metrics import REF_COLUMNS, check_limits, evaluate
from quadsim.sim.result import SimResult, column_names, column_units
from quadsim.traj import Reference, RefKind, harmonic, load_csv, min_snap, setpoint, steps

from quadsim.io.control_spec import PERIOD_TOL  # noqa: E402  (one tolerance for load-time and run-time checks)


# ----------------------------------------------------------------------------------------------
# Loading


def load_closed_loop(source: str | Path | dict[str, Any], overrides: list[str] | tuple[str, ...] = ()
                     ) -> tuple[Scenario, ClosedLoopSpec]:
    """Load and validate a closed-loop scenario: (Scenario, its closed-loop spec).

    Raises
    ------
    ScenarioError
        Naming the offending key and the reason (also when the scenario is open loop).
    """
    scenario = load_scenario(source, overrides)
    if not scenario.closed_loop:
        raise ScenarioError("controller", "missing: this scenario is open loop (it has [input])")
    return scenario, scenario.closed_loop_spec()


# ----------------------------------------------------------------------------------------------
# Building


@dataclass(frozen=True, kw_only=True)
class ClosedLoopSetup:
    """Everything a closed-loop run needs, built once (NED/FRD, SI)."""

    plant: VehicleParams  # what is simulated (efficiency applied)
    nominal: VehicleParams  # what the controller believes
    controller: BuiltinController
    reference: Reference
    omega_min: np.ndarray = field(repr=False)  # rad/s, (N,)
    omega_max: np.ndarray = field(repr=False)  # rad/s, (N,)
    omega_hover: float  # rad/s, nominal
    P_alloc: np.ndarray = field(repr=False)  # (N, 4) inverse of the nominal mixer
    alloc_scheme: int
    model: AttitudeModel
    x0: np.ndarray = field(repr=False)
    t_grid: np.ndarray = field(repr=False)
    n_sub: int
    effects: Effects = field(default_factory=Effects.off, repr=False)  # optional physics of the plant
    mocap: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)), repr=False)  # feed_controller noise
    mocap_every: int = 1  # physics steps per mocap sample


def _nominal(params: VehicleParams, spec: ClosedLoopSpec) -> VehicleParams:
    c = spec.controller
    if c.nominal_mass is None and c.nominal_inertia is None:
        return params
    return dataclasses.replace(params, mass=c.nominal_mass if c.nominal_mass is not None else params.mass,
                               J_B=np.diag(c.nominal_inertia) if c.nominal_inertia is not None else params.J_B)


def _plant(params: VehicleParams, spec: ClosedLoopSpec) -> VehicleParams:
    eff = spec.actuators.efficiency
    if eff is None:
        return params
    r = params.rotors
    e = np.asarray(eff, dtype=float)
    return dataclasses.replace(params, rotors=RotorSet(p_BRi_B=r.p_BRi_B, spin=r.spin, k_F=r.k_F * e, k_M=r.k_M * e,
                                                       axis_B=r.axis_B))


def _gains(kind: CtrlKind, spec: ClosedLoopSpec, nominal: VehicleParams, auth, rate: float):
    c = spec.controller
    if kind is CtrlKind.LQR:
        s = c.lqr
        if s is None:
            return default_gains(kind, nominal, auth, rate)
        kw = {} if s.i_max is None else {"i_max": tuple(s.i_max)}
        return design_lqr(nominal, auth, rate, integral=s.integral, discrete=s.discrete, Q=s.q, R=s.r, **kw)
    g = default_gains(kind, nominal, auth, rate)
    s = c.pid if kind is CtrlKind.PID else c.geometric
    if s is None:
        return g
    given = {k: v for k, v in s.model_dump(exclude_none=True).items()}
    if "tilt_max_deg" in given:
        given["tilt_max"] = deg(given.pop("tilt_max_deg"))
    given = {k: tuple(v) if isinstance(v, list) else v for k, v in given.items()}
    return dataclasses.replace(g, **given)


def _yaw_ned(yaw: float, frame: Frame) -> float:
    return yaw if frame is Frame.NED else float(wrap_angle(0.5 * math.pi - yaw))


def build_reference(spec, frame: Frame, folder: Path | None = None) -> Reference:
    """NED reference of a ``[reference]`` table given in ``frame`` (CSV paths relative to ``folder``)."""
    r = spec
    pos = (lambda v: world_vectors(np.asarray(v, dtype=float), frame))
    yaw = _yaw_ned(deg(r.yaw_deg), frame)
    yaws = None if r.yaws_deg is None else [_yaw_ned(deg(y), frame) for y in r.yaws_deg]
    if r.type == "setpoint":
        return setpoint(pos(r.position), yaw)
    if r.type == "steps":
        return steps(r.times, pos(r.positions), yaws)
    if r.type == "waypoints":
        return min_snap(pos(r.positions), speed=r.speed, durations=r.durations, yaw=yaws, t_start=r.start_time)
    if r.type == "csv":
        p = Path(r.file)
        if not p.is_absolute() and folder is not None:
            p = folder / p
        try:
            ref = load_csv(p)
        except ValueError as exc:
            raise ScenarioError("reference.file", str(exc)) from None
        if frame is Frame.NED:
            return ref
        raise ScenarioError("reference.file", "CSV references are read in NED only (simulation.frame = \"NED\")")
    # circle / figure8: built in the scenario's axes, then mapped axis by axis (T_W permutes and flips)
    if r.type == "circle":
        A, n, ph = [r.radius, r.radius, 0.0], [1.0, 1.0, 0.0], [0.5 * math.pi, 0.0, 0.0]
    else:
        A, n, ph = [r.size[0], r.size[1], 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 0.0]
    M = np.eye(3) if frame is Frame.NED else T_W
    P = np.abs(M)
    ref = harmonic(M @ np.asarray(r.center, float), M @ np.asarray(A, float), P @ np.asarray(n, float),
                   P @ np.asarray(ph, float), r.speed, r.ramp_time, yaw, label=f"{r.type}, {r.speed:g} m/s")
    return ref


def build_closed_loop(scenario: Scenario, spec: ClosedLoopSpec, folder: Path | None = None) -> ClosedLoopSetup:
    """Plant, nominal vehicle, controller (default gains overridden by the spec), reference, limits."""
    sim = scenario.simulation
    frame = Frame(sim.frame)
    params = build_params(scenario)
    nominal = _nominal(params, spec)
    plant = _plant(params, spec)
    n = params.rotors.n
    w_h = math.sqrt(nominal.hover_thrust / float(np.sum(nominal.rotors.k_F)))
    act = spec.actuators
    w_max = act.rotor_speed_max if act.rotor_speed_max is not None else default_rotor_speed_max(
        scenario.vehicle.preset, w_h)
    omega_min, omega_max = np.full(n, act.rotor_speed_min), np.full(n, w_max)
    kind = CONTROLLER_TYPES[spec.controller.type]
    rate = spec.controller.rate_hz
    auth = authority(nominal, omega_min, omega_max)
    if not np.all(auth.torque_max > 0):
        raise ScenarioError("actuators.rotor_speed_max", f"{w_max:g} rad/s leaves no torque authority at hover "
                                                         f"(hover speed {w_h:.4g} rad/s)")
    gains = _gains(kind, spec, nominal, auth, rate)
    ctrl = BuiltinController(kind=kind, gains=gains, vector=pack(kind, gains, nominal, rate, auth), rate_hz=rate)
    _, P = allocation_matrices(nominal.rotors)
    model = AttitudeModel.QUATERNION if sim.attitude_model == "quaternion" else AttitudeModel.EULER
    effects = build_effects(scenario, plant)
    x0 = initial_state(scenario, model)
    if effects.motor_states:  # motors start at the given speeds, else at the nominal hover speed
        w0 = (effects.initial_speeds if effects.initial_speeds is not None
              else np.clip(np.full(n, w_h), effects.EP[EP_W_MIN], effects.EP[EP_W_MAX]))
        x0 = np.concatenate([x0, w0])
    mocap, every = np.zeros((0, 6)), 1
    sn = scenario.sensors
    if sn is not None and sn.feed_controller:
        every = int(round(1.0 / (sn.mocap.rate_hz * sim.dt)))
        n_mocap = (len(time_grid(sim.duration, sim.dt)) - 1) // every + 1
        mocap = np.column_stack(mocap_noise(scenario, n_mocap))
    return ClosedLoopSetup(
        plant=plant, nominal=nominal, controller=ctrl, reference=build_reference(spec.reference, frame, folder),
        omega_min=omega_min, omega_max=omega_max, omega_hover=w_h, P_alloc=P,
        alloc_scheme=ALLOC_CLIP if act.allocation == "clip" else ALLOC_PRIORITIZED, model=model,
        x0=x0, t_grid=time_grid(sim.duration, sim.dt),
        n_sub=int(round(1.0 / (rate * sim.dt))), effects=effects, mocap=mocap, mocap_every=every)


def mocap_noise(scenario: Scenario, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The motion-capture noise of ``n`` samples: position [m] (NED) and body rotation vectors [rad], (n, 3) each.

    Drawn from the scenario's stream 3 in this order, as :func:`quadsim.sim.sensors.sample_sensors`
    does, so the controller fed by the mocap sees exactly the samples written to sensors_mocap.csv.
    """
    mc = scenario.sensors.mocap
    rng = random_stream(scenario, 3)
    p = mc.position_noise * rng.standard_normal((n, 3))
    rv = math.radians(mc.attitude_noise_deg) * rng.standard_normal((n, 3))
    return p, rv


# ----------------------------------------------------------------------------------------------
# Running


def run_setup(setup: ClosedLoopSetup, integrator: str = "rk4", controller=None):
    """Run a built setup: compiled kernel, or the Python loop when ``controller`` is given.

    Returns ``(status, i_last, X, REF, OMEGA, SAT)`` (NED; rows up to ``i_last`` valid). With motor
    dynamics ``X`` has the rotor speeds after the rigid-body states and ``OMEGA`` holds them.
    """
    return run_setup_commands(setup, integrator, controller)[:6]


def run_setup_commands(setup: ClosedLoopSetup, integrator: str = "rk4", controller=None):
    """:func:`run_setup` plus the commanded rotor speeds (n + 1, N) [rad/s] as a seventh item."""
    tab = FIXED_STEP[integrator]
    s = setup
    w2_min, w2_max = np.ascontiguousarray(s.omega_min ** 2), np.ascontiguousarray(s.omega_max ** 2)
    mixer_plant = np.ascontiguousarray(s.plant.rotors.mixer)
    special = s.effects.on or s.mocap.shape[0] > 0
    if controller is not None:
        if special:
            raise ScenarioError("controller", "a Python controller flies the papers' plant only: remove the optional "
                                              "physics tables (" + ", ".join(s.effects.labels or ("sensors",)) + ")")
        status, last, X, REF, OMEGA, SAT, _ = fly_python(controller, s.model, tab, s.t_grid, s.n_sub, s.x0,
                                                          s.plant.pvec, mixer_plant, s.reference, s.alloc_scheme,
                                                          s.P_alloc, w2_min, w2_max)
        return status, last, X, REF, OMEGA, SAT, OMEGA
    n = len(s.t_grid) - 1
    N = s.P_alloc.shape[0]
    X = np.empty((n + 1, len(s.x0)))
    REF = np.empty((n + 1, 4))
    OMEGA = np.empty((n + 1, N))
    SAT = np.empty(n + 1)
    c = s.controller
    args = (int(s.model), tab.a, tab.b, tab.c, s.t_grid, s.n_sub, s.x0, s.plant.pvec, mixer_plant, int(c.kind),
            c.vector, int(s.reference.kind), s.reference.params, s.alloc_scheme, s.P_alloc, w2_min, w2_max, c.init(),
            X, REF, OMEGA, SAT)
    if not special:
        code, last = fly_closed_kernel(*args)
        return RunStatus(code), last, X, REF, OMEGA, SAT, OMEGA
    from quadsim.sim.openloop import plant_rot

    WCMD = np.empty((n + 1, N)) if s.effects.motor_states else OMEGA
    code, last = fly_closed_effects_kernel(*args, s.effects.on, plant_rot(s.plant), s.effects.arrays(),
                                           s.effects.motor_states, WCMD, np.ascontiguousarray(s.mocap), s.mocap_every)
    return RunStatus(code), last, X, REF, OMEGA, SAT, WCMD


def simulate_closed_loop(source: str | Path | dict[str, Any] | Scenario, spec: ClosedLoopSpec | None = None,
                         controller=None, overrides: list[str] | tuple[str, ...] = (),
                         folder: Path | None = None) -> SimResult:
    """Simulate a closed-loop scenario.

    Parameters
    ----------
    source : str, Path, dict or Scenario
        A closed-loop scenario TOML path, a built-in name (``quadsim examples``), raw
        data with ``[controller]`` and ``[reference]`` tables, or a validated base Scenario (its
        ``[input]`` is ignored) together with ``spec``.
    spec : ClosedLoopSpec, optional
        Required with a Scenario; not allowed otherwise.
    controller : Controller, optional
        A Python controller (:class:`quadsim.control.Controller`) flown instead of the spec's
        built-in one, through the Python loop; the spec's rate, reference, actuators and limits apply.
    overrides : list of str
        ``key.path=value`` overrides (not with a Scenario).
    folder : Path, optional
        Folder for relative CSV paths (default: the scenario file's folder).

    Returns
    -------
    SimResult
        Columns ``t .. omega_N`` then ``x_ref, y_ref, z_ref, yaw_ref`` (the scenario's frame);
        ``metrics`` from :func:`quadsim.sim.metrics.evaluate` plus ``limits_violated`` (count).
    """
    if isinstance(source, Scenario):
        scenario = source
        if spec is None:
            if not scenario.closed_loop:
                raise ScenarioError("controller", "missing: this scenario is open loop (it has [input])")
            spec = scenario.closed_loop_spec()
        check_closed_loop(scenario.simulation, scenario.n_rotors, spec)
    else:
        if spec is not None:
            raise ValueError("spec is only for a Scenario source")
        scenario, spec = load_closed_loop(source, overrides)
    setup = build_closed_loop(scenario, spec, folder)
    if controller is not None and abs(controller.rate_hz - spec.controller.rate_hz) > 0:
        setup = dataclasses.replace(setup, n_sub=_n_sub(controller.rate_hz, scenario.simulation.dt))
    sim = scenario.simulation
    start = time.perf_counter()
    status, last, X, REF, OMEGA, SAT, WCMD = run_setup_commands(setup, sim.integrator, controller)
    wall = time.perf_counter() - start
    k = last + 1
    t = setup.t_grid[:k]
    frame = Frame(sim.frame)
    nb = 13 if setup.model is AttitudeModel.QUATERNION else 12
    table = trajectory_table(t, X[:k, :nb], setup.model, OMEGA[:k], frame)
    ref_cols = np.column_stack([world_vectors(REF[:k, :3], frame),
                                REF[:k, 3] if frame is Frame.NED else wrap_angle(0.5 * np.pi - REF[:k, 3])])
    n = setup.plant.rotors.n
    columns = column_names(n) + REF_COLUMNS
    units = column_units(n)
    units.update({"x_ref": "m", "y_ref": "m", "z_ref": "m", "yaw_ref": "rad"})
    reason = ""
    if status is RunStatus.DIVERGED:
        reason = diverged_reason(float(setup.t_grid[min(k, len(setup.t_grid) - 1)]))
    elif status is RunStatus.SINGULAR:
        reason = singular_reason(float(setup.t_grid[min(k, len(setup.t_grid) - 1)]), EULER_COS_PITCH_MIN)
    sdict = scenario.to_dict()
    sdict.pop("input", None)
    sdict.update(spec.to_dict())
    sdict.setdefault("actuators", {})["rotor_speed_max"] = float(setup.omega_max[0])
    if controller is not None:
        sdict["controller"] = {"type": f"python:{type(controller).__name__}", "rate_hz": float(controller.rate_hz)}
    blob = json.dumps(sdict, sort_keys=True, separators=(",", ":"))
    result = SimResult(
        data=np.column_stack([table, ref_cols]), columns=columns, units=units, status=status, reason=reason,
        frame=sim.frame, attitude_model=sim.attitude_model, integrator=sim.integrator, dt=sim.dt,
        duration=sim.duration, steps=k - 1, wall_time_s=wall, scenario=sdict,
        scenario_hash=hashlib.sha256(blob.encode()).hexdigest()[:16], version=__version__)
    metrics, violations = evaluate(result, spec.limits.model_dump(), setup.omega_min, setup.omega_max,
                                   setup.omega_hover, steps=setup.reference.kind is RefKind.STEPS)
    metrics["limits_violated"] = float(len(violations))
    extra: dict[str, Any] = {}
    if setup.effects.on:
        from quadsim.sim.events import run_events

        extra["events"] = run_events(scenario, t, X[:k], setup.model)
    if scenario.sensors is not None:
        from quadsim.sim.sensors import sample_sensors

        zero = np.zeros(1)
        extra["sensors"] = sample_sensors(scenario, setup.plant, setup.effects, setup.model, t, X[:k],
                                          lambda i: (zero, np.ascontiguousarray(WCMD[i:i + 1]), 0))
    return dataclasses.replace(result, metrics=metrics, violations=tuple(violations), **extra)


def _n_sub(rate_hz: float, dt: float) -> int:
    ratio = 1.0 / (rate_hz * dt)
    if abs(ratio - round(ratio)) > PERIOD_TOL * ratio or round(ratio) < 1:
        raise ValueError(f"controller rate {rate_hz:g} Hz: the period must be a whole number of physics steps of {dt:g} s")
    return int(round(ratio))


def closed_loop_violations(result: SimResult) -> list[str]:
    """Limits of the result's scenario (``[limits]``) that its metrics violate; empty: pass."""
    return check_limits(result.metrics, result.scenario.get("limits", {}))

