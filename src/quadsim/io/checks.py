"""Checks of a scenario across its fields, which types alone cannot express.

:func:`check_scenario` runs as the validator of :class:`~quadsim.io.scenario.Scenario`: the rotor
geometry and its control authority, the inertia, open or closed loop, the rotor commands, the
optional physics (:mod:`quadsim.io.physics_check`), the time grid and the run's estimated memory
(:mod:`quadsim.io.limits`). Each problem is a
:class:`~quadsim.io.errors.KeyedValueError` naming the whole key path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadsim.io.control_spec import check_closed_loop
from quadsim.io.errors import KeyedValueError, ScenarioError, num
from quadsim.io.limits import check_run_size
from quadsim.io.physics_check import check_physics
from quadsim.io.schema import InputSpec

#: Most steps of one run (simulation.duration / simulation.dt).
MAX_STEPS = 5e7


def check_scenario(s: Any) -> None:
    """Cross-field checks of a :class:`~quadsim.io.scenario.Scenario` (the first problem is raised).

    ``s`` is typed loosely so that this module stays below the one that defines the type.
    """
    v = s.vehicle
    _check_inertia(v.inertia)
    if v.rotors is None and v.layout is None:
        raise KeyedValueError("vehicle.layout", 'missing: give layout = "+", "x", "hex+", "hexx", "octo+", "octox" '
                                                'or "coax-x", or [[vehicle.rotors]] tables')
    if v.rotors is not None and v.layout is not None:
        raise KeyedValueError("vehicle.layout", "give either layout or [[vehicle.rotors]], not both")
    if v.layout is not None and v.arm_length is None:
        raise KeyedValueError("vehicle.arm_length", f'missing: required with layout = "{v.layout}"')
    n = s.n_rotors
    for i, rotor in enumerate(v.rotors or []):
        for coef in ("thrust_coefficient", "torque_coefficient"):
            if getattr(rotor, coef) is None and getattr(v, coef) is None:
                raise KeyedValueError(f"vehicle.rotors[{i}].{coef}", f"missing: set it here or as vehicle.{coef}")
    if v.rotors is None:
        for coef in ("thrust_coefficient", "torque_coefficient"):
            if getattr(v, coef) is None:
                raise KeyedValueError(f"vehicle.{coef}", "missing")
    if v.spin is not None and len(v.spin) != n:
        raise KeyedValueError("vehicle.spin", f"has {len(v.spin)} entries, the vehicle has {n} rotors")
    if v.coax_spacing is not None and v.layout != "coax-x":
        raise KeyedValueError("vehicle.coax_spacing", 'only used with layout = "coax-x"')
    for i, rotor in enumerate(v.rotors or []):
        if rotor.axis is not None and not math.fsum(a * a for a in rotor.axis) > 0:
            raise KeyedValueError(f"vehicle.rotors[{i}].axis", "must be a nonzero vector")
    _check_authority(s)
    ini = s.initial
    if ini.attitude is not None and ini.attitude_deg is not None:
        raise KeyedValueError("initial.attitude_deg", "give either attitude (rad) or attitude_deg, not both")
    _check_euler_start(s)
    _check_mode(s, n)
    check_physics(s, n)
    sim = s.simulation
    if sim.dt > sim.duration:
        raise KeyedValueError("simulation.dt", f"must be <= simulation.duration ({sim.duration:g} s), "
                                               f"got {sim.dt:g} s")
    if sim.duration / sim.dt > MAX_STEPS:
        raise KeyedValueError("simulation.dt", f"gives {sim.duration / sim.dt:.3g} steps, more than 5e7")
    _check_precision(sim)
    check_run_size(s)


def _check_precision(sim: Any) -> None:
    """``simulation.precision = "float32"`` is a batch mode of the fixed-step integrators."""
    from quadsim.integrate.tableau import FIXED_STEP  # local: it loads the integrate package

    if sim.precision == "float32" and sim.integrator not in FIXED_STEP:
        raise KeyedValueError("simulation.precision", f'"float32" needs a fixed-step integrator '
                                                      f'({", ".join(FIXED_STEP)}), got integrator = "{sim.integrator}"')


def _check_euler_start(s: Any) -> None:
    """The Euler form (spec 2) must start where it is defined: cos(pitch) >= 1e-6, i.e. |pitch| < 90 deg.

    The integrators stop a run as ``singular`` once cos(pitch) falls below
    :data:`~quadsim.model.dynamics.EULER_COS_PITCH_MIN`; a start already there (pitch +-90 deg, or
    past it: ZYX pitch lies in [-90, 90] deg, spec 1.3) is bad input, not a run. The sign change of
    pitch in ENU (spec 1.6) leaves cos(pitch) as it is.
    """
    from quadsim.model.dynamics import EULER_COS_PITCH_MIN  # local: it loads the model package

    ini = s.initial
    if s.simulation.attitude_model != "euler" or (ini.attitude is None and ini.attitude_deg is None):
        return
    key = "initial.attitude" if ini.attitude is not None else "initial.attitude_deg"
    pitch = ini.attitude[1] if ini.attitude is not None else math.radians(ini.attitude_deg[1])
    if math.cos(pitch) < EULER_COS_PITCH_MIN:
        raise KeyedValueError(key, f"pitch {math.degrees(pitch):.6g} deg is at or past +-90 deg, where the Euler form "
                                   '(simulation.attitude_model = "euler") is singular; give |pitch| < 90 deg or use '
                                   'attitude_model = "quaternion"')


def _check_inertia(inertia: list) -> None:
    J = np.diag(inertia) if not isinstance(inertia[0], list) else np.array(inertia, dtype=float)
    if not np.allclose(J, J.T, rtol=1e-12, atol=0.0):
        i, j = np.unravel_index(np.argmax(np.abs(J - J.T)), J.shape)
        raise KeyedValueError("vehicle.inertia", f"must be symmetric, got [{i}][{j}] = {num(J[i, j])} "
                                                 f"but [{j}][{i}] = {num(J[j, i])}")
    scale = float(np.abs(J).max())
    if scale == 0.0:
        raise KeyedValueError("vehicle.inertia", "must be positive definite, got all zeros")
    try:
        eig = np.linalg.eigvalsh(J / scale) * scale  # scaled: no overflow for huge or tiny entries
    except np.linalg.LinAlgError:
        raise KeyedValueError("vehicle.inertia", "eigenvalues could not be computed") from None
    if eig[0] <= 0:
        what = "moments" if not isinstance(inertia[0], list) else "eigenvalues"
        raise KeyedValueError("vehicle.inertia", f"must be positive definite ({what} must be > 0 kg m^2), got "
                                                 f"{what} {', '.join(num(e) for e in eig)}")
    a, b, c = eig
    if c > a + b + 1e-12 * c:
        raise KeyedValueError("vehicle.inertia",
                              f"principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 violate the triangle inequality "
                              f"({c:.4g} > {a:.4g} + {b:.4g}): no rigid body has them")


def _check_authority(s: Any) -> None:
    from quadsim.io.vehicle import build_rotors  # local: it loads the model package

    v = s.vehicle
    key = "vehicle.rotors" if v.rotors is not None else "vehicle"
    rotors = build_rotors(v, s.simulation.frame)
    mixer = np.array(rotors.mixer, dtype=float)
    if not np.all(np.isfinite(mixer)):
        raise KeyedValueError(key, "rotor positions times coefficients overflow (values too large)")
    if not np.any(rotors.k_F > 0):
        raise KeyedValueError(key, "no thrust authority: every thrust coefficient is zero")
    n = rotors.n
    if n < 4:
        raise KeyedValueError(key, f"no thrust authority: {n} rotor{'s' if n != 1 else ''} cannot set thrust, "
                                   "roll, pitch and yaw independently (at least 4 are needed)")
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
    raise KeyedValueError(key, f"no thrust authority: {why} (mixer rank {rank} < 4)")


def _check_mode(s: Any, n: int) -> None:
    """Open loop ([input]) or closed loop ([controller] and [reference]), exactly one of them."""
    closed = [k for k in ("controller", "reference") if getattr(s, k) is not None]
    if s.input is not None and closed:
        raise KeyedValueError("input", f"not used with [{closed[0]}]: in a closed loop the controller commands "
                                       "the rotors")
    if s.input is None and not closed:
        raise KeyedValueError("input", "missing: give [input] rotor commands, or [controller] and [reference] "
                                       "for a closed loop")
    if len(closed) == 1:
        other = "reference" if closed[0] == "controller" else "controller"
        raise KeyedValueError(other, f"missing: a closed loop needs both [controller] and [reference] "
                                     f"(got [{closed[0]}])")
    if closed:
        try:
            check_closed_loop(s.simulation, n, s.closed_loop_spec())
        except ScenarioError as exc:
            raise KeyedValueError(exc.key, exc.reason) from None
        return
    for k in ("limits", "actuators"):
        if getattr(s, k) is not None:
            raise KeyedValueError(k, "only used in a closed loop (with [controller] and [reference])")
    _check_input(s.input, n)


def _check_input(inp: InputSpec, n: int) -> None:
    given = [k for k in ("rotor_speeds", "rotor_thrusts", "throttle", "hover") if getattr(inp, k) is not None]
    if len(given) != 1:
        raise KeyedValueError("input", "give exactly one of rotor_speeds, rotor_thrusts, throttle, hover = true"
                              + (f" (got {', '.join(given)})" if given else ""))
    kind = given[0]
    if kind == "hover":
        if not inp.hover:
            raise KeyedValueError("input.hover", "must be true when given")
        if inp.times is not None:
            raise KeyedValueError("input.times", "not used with hover = true")
        return
    rows = getattr(inp, kind)
    if rows and isinstance(rows[0], list):
        if inp.times is None:
            raise KeyedValueError("input.times", f"missing: required when input.{kind} is a table")
        if len(inp.times) != len(rows):
            raise KeyedValueError("input.times", f"has {len(inp.times)} entr{'y' if len(inp.times) == 1 else 'ies'}, "
                                                 f"input.{kind} has {len(rows)} row{'' if len(rows) == 1 else 's'}")
        for j, (a, b) in enumerate(zip(inp.times, inp.times[1:])):
            if b <= a:
                raise KeyedValueError(f"input.times[{j + 1}]", f"times must increase strictly, got {num(b)} s "
                                                                f"after {num(a)} s")
        for j, row in enumerate(rows):
            _check_row(f"input.{kind}[{j}]", row, n)
    else:
        if inp.times is not None:
            raise KeyedValueError("input.times", f"given but input.{kind} is not a table (a list of rows)")
        _check_row(f"input.{kind}", rows, n)


def _check_row(key: str, row: list[float], n: int) -> None:
    if len(row) != n:
        raise KeyedValueError(key, f"has {len(row)} entries, the vehicle has {n} rotors")
    unit = "rad/s" if "rotor_speeds" in key else ("" if "throttle" in key else "N")
    for i, x in enumerate(row):
        if x < 0:
            raise KeyedValueError(f"{key}[{i}]", f"must be >= 0{' ' + unit if unit else ''}, got {num(x)}")
        if "throttle" in key and x > 1:
            raise KeyedValueError(f"{key}[{i}]", f"must be <= 1 (normalised throttle), got {num(x)}")
