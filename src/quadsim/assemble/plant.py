"""From a validated :class:`~quadsim.io.scenario.Scenario` to the plant: vehicle, command, state, effects.

This is the edge where the scenario's frame (NED/FRD or ENU/FLU, spec 1.6) is converted: rotor
positions, the initial state. Everything below works in NED/FRD only.
"""

from __future__ import annotations

import math

import numpy as np

from quadsim.io.errors import ScenarioError
from quadsim.model.frames import Frame, body_vectors, euler_angles, world_vectors
from quadsim.model import effects as fxm
from quadsim.model.effects import Effects
from quadsim.model.inputs import InputKind, RotorCommand, throttle_to_command
from quadsim.model.params import VehicleParams
from quadsim.model.rotation import quat_from_euler, rot9_from_euler
from quadsim.assemble.sensors import TURBULENCE_STREAM, ground_z_ned, random_stream
from quadsim.io.vehicle import build_rotors
from quadsim.model.rotor import allocate
from quadsim.model.state import EULER, NX_EULER, NX_QUAT, P_W, Q_WB, V_B, W_B_EULER, W_B_QUAT, AttitudeModel


def inertia_matrix(inertia, frame: str) -> np.ndarray:
    """J_B (3, 3) in FRD; for ENU/FLU input the products J_xy, J_xz change sign (spec 1.6)."""
    J = np.diag(inertia) if not isinstance(inertia[0], list) else np.array(inertia, dtype=float)
    if Frame(frame) is Frame.ENU:
        J = np.diag([1.0, -1.0, -1.0]) @ J @ np.diag([1.0, -1.0, -1.0])
    return J.astype(float)


def build_params(scenario) -> VehicleParams:
    """Vehicle parameters (NED/FRD, SI) of a scenario."""
    v = scenario.vehicle
    frame = scenario.simulation.frame
    drag = np.array(v.linear_drag, dtype=float)
    if Frame(frame) is Frame.ENU:  # world-axis diagonal: ENU (E, N, U) -> NED (N, E, D)
        drag = drag[[1, 0, 2]]
    return VehicleParams(
        mass=v.mass, J_B=inertia_matrix(v.inertia, frame), rotors=build_rotors(v, frame),
        gravity=v.gravity, linear_drag=drag, angular_damping=np.array(v.angular_damping, dtype=float),
    )


def _source(f):
    """The Python function of a compiled function (``f`` itself with ``NUMBA_DISABLE_JIT=1``)."""
    return getattr(f, "py_func", f)


def initial_state(scenario, model: AttitudeModel) -> np.ndarray:
    """Initial state vector in NED/FRD for the chosen attitude form."""
    ini = scenario.initial
    frame = Frame(scenario.simulation.frame)
    if ini.attitude_deg is not None:
        att = np.radians(np.array(ini.attitude_deg, dtype=float))
    else:
        att = np.array(ini.attitude if ini.attitude is not None else [0.0, 0.0, 0.0], dtype=float)
    e = euler_angles(att, frame)
    p_W = world_vectors(np.array(ini.position, dtype=float), frame)
    v_W = world_vectors(np.array(ini.velocity, dtype=float), frame)
    w_B = body_vectors(np.array(ini.angular_velocity, dtype=float), frame)
    # One-off conversions: the compiled functions' own source run by the interpreter (``py_func``, the
    # same arithmetic), so assembling compiles nothing and a first run's compiling starts after it,
    # in parallel (quadsim.sim.compile_ahead); compiled for this one call they cost about 0.5 s.
    R = np.array(_source(rot9_from_euler)(float(e[0]), float(e[1]), float(e[2]))).reshape(3, 3)
    v_B = R.T @ v_W
    if model is AttitudeModel.QUATERNION:
        x = np.empty(NX_QUAT)
        q = np.empty(4)
        _source(quat_from_euler)(e, q)
        x[P_W], x[V_B], x[Q_WB], x[W_B_QUAT] = p_W, v_B, q, w_B
    else:
        x = np.empty(NX_EULER)
        x[P_W], x[V_B], x[EULER], x[W_B_EULER] = p_W, v_B, e, w_B
    return x


def build_command(scenario, params: VehicleParams) -> RotorCommand:
    """Rotor command table of ``[input]``; ``hover = true`` allocates T = m g, tau = 0 (spec 6)."""
    inp = scenario.input
    if inp.hover:
        omega_sq = allocate(np.array([params.hover_thrust, 0.0, 0.0, 0.0]), params.rotors.mixer)
        if np.any(omega_sq < 0):
            raise ScenarioError("input.hover", "this rotor geometry cannot hover with every rotor turning")
        return RotorCommand(times=[0.0], values=[np.sqrt(omega_sq)], kind=InputKind.ROTOR_SPEED)
    if inp.throttle is not None:
        m = scenario.motors
        sigma = np.array(inp.throttle if isinstance(inp.throttle[0], list) else [inp.throttle], dtype=float)
        values, kind = throttle_to_command(m.throttle_map, sigma, m.speed_max)
        times = inp.times if isinstance(inp.throttle[0], list) else [0.0]
        return RotorCommand(times=times, values=values, kind=kind)
    kind = InputKind.ROTOR_SPEED if inp.rotor_speeds is not None else InputKind.ROTOR_THRUST
    rows = inp.rotor_speeds if inp.rotor_speeds is not None else inp.rotor_thrusts
    if not isinstance(rows[0], list):
        return RotorCommand(times=[0.0], values=[rows], kind=kind)
    return RotorCommand(times=inp.times, values=rows, kind=kind)


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Output times 0, dt, 2 dt, ..., duration [s]; the last step is shortened if dt does not divide."""
    n = int(math.ceil(duration / dt - 1e-9))
    t = np.arange(n + 1, dtype=float) * dt
    t[-1] = duration
    return t


def build_effects(scenario, params: VehicleParams) -> Effects:
    """Packed optional physics (:class:`~quadsim.model.effects.Effects`) of a scenario, NED/FRD, SI."""
    from quadsim.model.turbulence import dryden_series, low_altitude_parameters

    off = Effects.off()
    labels = scenario.effects
    if not labels:
        return off
    frame = Frame(scenario.simulation.frame)
    sim = scenario.simulation
    EP = off.EP.copy()
    init = None
    m = scenario.motors
    if m is not None:
        if m.dynamics:
            EP[fxm.EP_MOTOR] = 1.0
            EP[fxm.EP_TAU_UP] = m.time_constant if m.time_constant is not None else m.time_constant_up
            EP[fxm.EP_TAU_DOWN] = m.time_constant if m.time_constant is not None else m.time_constant_down
            EP[fxm.EP_W_MIN] = m.speed_min
            EP[fxm.EP_W_MAX] = m.speed_max if m.speed_max is not None else np.inf
            EP[fxm.EP_SLEW] = m.slew_rate_max if m.slew_rate_max is not None else np.inf
            if m.initial_speeds is not None:
                init = np.array(m.initial_speeds, dtype=float)
        if m.rotor_inertia is not None:
            EP[fxm.EP_JR] = m.rotor_inertia
    a = scenario.aero
    if a is not None:
        if a.quadratic_drag is not None:
            EP[fxm.EP_QDRAG] = a.quadratic_drag  # diagonal: unchanged by FLU <-> FRD
        if a.rotor_drag is not None:
            EP[fxm.EP_RDRAG] = a.rotor_drag
        for key, slot in (("induced_drag", fxm.EP_IDRAG), ("flapping_moment", fxm.EP_FLAP),
                          ("flapping_lateral", fxm.EP_FLAP_LAT)):  # per-rotor scalars: frame-free
            EP[slot] = getattr(a, key) or 0.0
    WIND_EV, TURB = off.WIND_EV, off.TURB
    w = scenario.wind
    if w is not None:
        mean = world_vectors(np.array(w.velocity, dtype=float), frame)
        EP[fxm.EP_WIND] = mean
        rows = [[fxm.WIND_STEP, st.time, 0.0, *world_vectors(np.array(st.velocity, dtype=float), frame)]
                for st in w.steps or []]
        rows += [[fxm.WIND_GUST, gu.start, gu.duration, *world_vectors(np.array(gu.amplitude, dtype=float), frame)]
                 for gu in w.gusts or []]
        if rows:
            WIND_EV = np.array(rows, dtype=float)
        tb = w.turbulence
        if tb is not None:
            if tb.sigma is not None:
                sigma, length = tuple(tb.sigma), tuple(tb.length_scale)
            else:
                sigma, length = low_altitude_parameters(tb.altitude, tb.wind_speed_20ft)
            V = tb.airspeed if tb.airspeed is not None else float(np.linalg.norm(mean))
            n = int(math.ceil(sim.duration / tb.sample_time)) + 2
            heading = math.atan2(mean[1], mean[0]) if math.hypot(mean[0], mean[1]) > 0 else 0.0
            TURB = dryden_series(random_stream(scenario, TURBULENCE_STREAM), n, tb.sample_time, sigma, length, V, heading)
            EP[fxm.EP_TURB_DT] = tb.sample_time
    g = scenario.ground
    if g is not None:
        EP[fxm.EP_GROUND] = 1.0
        EP[fxm.EP_GROUND_Z] = ground_z_ned(scenario)
        EP[fxm.EP_GK] = params.mass * g.natural_frequency ** 2
        EP[fxm.EP_GC] = 2.0 * g.damping_ratio * params.mass * g.natural_frequency
        EP[fxm.EP_MU] = g.friction
        EP[fxm.EP_VEPS] = g.friction_speed
        if g.ground_effect:
            EP[fxm.EP_GE] = 1.0
            EP[fxm.EP_RR] = g.rotor_radius
    DROPS = off.DROPS
    mc = scenario.mass_change
    if mc is not None:
        EP[fxm.EP_MASS] = 2.0 if mc.model == "paper000" else 1.0
        if mc.drops:
            DROPS = np.array([[d.time, d.mass, *d.inertia] for d in mc.drops], dtype=float)
        EP[fxm.EP_FLOW] = mc.flow_rate
        EP[fxm.EP_FLOW_T0] = mc.flow_start
        EP[fxm.EP_FLOW_T1] = mc.flow_stop if mc.flow_stop is not None else max(sim.duration, mc.flow_start) + 1.0
        EP[fxm.EP_JFLOW] = mc.inertia_flow_rate
        if mc.ejection_velocity is not None:
            EP[fxm.EP_UREL] = body_vectors(np.array(mc.ejection_velocity, dtype=float), frame)
    FAULTS = off.FAULTS
    if scenario.faults:
        rows = sorted(([f.time, f.rotor - 1, f.efficiency] for f in scenario.faults), key=lambda r: r[0])
        FAULTS = np.array(rows, dtype=float)
    return Effects(EP=EP, WIND_EV=np.ascontiguousarray(WIND_EV), TURB=np.ascontiguousarray(TURB),
                   DROPS=np.ascontiguousarray(DROPS), FAULTS=np.ascontiguousarray(FAULTS), on=True,
                   initial_speeds=init, labels=labels)
