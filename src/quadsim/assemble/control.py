"""The closed loop of a scenario: nominal vehicle, controller and gains, reference, allocation, limits.

The controller allocates with the *nominal* mixer and believes ``controller.nominal_mass`` /
``nominal_inertia`` (default: the vehicle's), while the plant flies the scenario's vehicle with
``actuators.efficiency`` scaling each rotor's ``k_F`` and ``k_M`` (a weak rotor the controller does
not know about).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from quadsim.assemble.sensors import MOCAP_STREAM, mocap_setup, random_stream
from quadsim.control import CONTROLLER_TYPES, BuiltinController
from quadsim.control.allocation import allocation_matrices
from quadsim.control.layout import CtrlKind
from quadsim.control.tuning import authority, default_gains, design_lqr, pack
from quadsim.io.control_spec import PERIOD_TOL, ClosedLoopSpec, default_rotor_speed_max, deg
from quadsim.io.errors import ScenarioError
from quadsim.model.frames import T_W, Frame, world_vectors, yaw_angle
from quadsim.model.params import VehicleParams
from quadsim.model.rotor import RotorSet
from quadsim.sim.closedloop import ALLOC_CLIP, ALLOC_PRIORITIZED
from quadsim.sim.sensors import mocap_noise
from quadsim.sim.setup import ControlSetup
from quadsim.traj import Reference, harmonic, load_csv, min_snap, setpoint, steps


def nominal_vehicle(params: VehicleParams, spec: ClosedLoopSpec) -> VehicleParams:
    """What the controller believes: the vehicle with ``controller.nominal_mass`` / ``nominal_inertia``."""
    c = spec.controller
    if c.nominal_mass is None and c.nominal_inertia is None:
        return params
    return dataclasses.replace(params, mass=c.nominal_mass if c.nominal_mass is not None else params.mass,
                               J_B=np.diag(c.nominal_inertia) if c.nominal_inertia is not None else params.J_B)


def plant_vehicle(params: VehicleParams, spec: ClosedLoopSpec) -> VehicleParams:
    """What is simulated: the vehicle with ``actuators.efficiency`` scaling each rotor's k_F and k_M."""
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
    return float(yaw_angle(yaw, frame))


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

def control_setup(scenario, spec: ClosedLoopSpec, params: VehicleParams, n_steps: int,
                  folder: Path | None = None) -> ControlSetup:
    """Controller (default gains overridden by the spec), reference, allocation and limits of ``spec``.

    ``params`` is the scenario's vehicle (the nominal one is derived from it and the spec);
    ``n_steps`` the physics steps of the run (for the motion-capture samples fed to the controller).
    """
    sim = scenario.simulation
    frame = Frame(sim.frame)
    nominal = nominal_vehicle(params, spec)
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
    mocap, every = np.zeros((0, 6)), 1
    sn = scenario.sensors
    if sn is not None and sn.feed_controller:
        every = int(round(1.0 / (sn.mocap.rate_hz * sim.dt)))
        rng = random_stream(scenario, MOCAP_STREAM)  # the samples sensors_mocap.csv gets (same stream, same order)
        mocap = np.column_stack(mocap_noise(rng, mocap_setup(sn.mocap), n_steps // every + 1))
    return ControlSetup(
        nominal=nominal, controller=ctrl, reference=build_reference(spec.reference, frame, folder),
        omega_min=omega_min, omega_max=omega_max, omega_hover=w_h, P_alloc=P,
        alloc_scheme=ALLOC_CLIP if act.allocation == "clip" else ALLOC_PRIORITIZED,
        n_sub=int(round(1.0 / (rate * sim.dt))), limits=spec.limits.model_dump(), mocap=mocap, mocap_every=every)


def control_steps(rate_hz: float, dt: float) -> int:
    """Physics steps of ``dt`` [s] per control period of a controller at ``rate_hz``; ValueError if not whole."""
    ratio = 1.0 / (rate_hz * dt)
    if abs(ratio - round(ratio)) > PERIOD_TOL * ratio or round(ratio) < 1:
        raise ValueError(f"controller rate {rate_hz:g} Hz: the period must be a whole number of physics steps of {dt:g} s")
    return int(round(ratio))
