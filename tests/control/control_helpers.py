"""Helpers of the closed-loop tests (tests/control): preset vehicles and a direct kernel runner."""

from __future__ import annotations

import numpy as np
from quadsim.control.allocation import allocation_inputs, allocation_matrices
from quadsim.control.base import controller_inputs
from quadsim.integrate.rk import kernel_stages
from quadsim.integrate.tableau import RK4
from quadsim.assemble.plant import build_params, time_grid
from quadsim.io.control_spec import PRESET_ROTOR_SPEED_MAX
from quadsim.io.scenario import load_scenario
from quadsim.model.plant import plant_inputs
from quadsim.model.state import AttitudeModel
from quadsim.sim.closedloop import ALLOC_PRIORITIZED, Timing, closed_loop_log, fly_closed_kernel, no_mocap
from quadsim.traj.reference import reference_inputs

OS4_OMEGA_MAX = 2.0 * (0.65 * 9.80665 / (4 * 3.13e-5)) ** 0.5  # twice the hover speed (documented default)
OMEGA_MAX = {**PRESET_ROTOR_SPEED_MAX, "os4": OS4_OMEGA_MAX}


def vehicle(preset: str, **changes):
    """VehicleParams of a preset (optionally with changed vehicle keys)."""
    sc = load_scenario({"vehicle": {"preset": preset, **changes}, "input": {"hover": True},
                        "simulation": {"duration": 1.0}})
    return build_params(sc)


def fly(params_plant, controller, ref, x0, duration, params_alloc=None, omega_max=None, dt=1e-3):
    """Run the compiled kernel; returns (status, t, X, REF, OMEGA, SAT)."""
    nominal = params_alloc if params_alloc is not None else params_plant
    _, P = allocation_matrices(nominal.rotors)
    n = nominal.rotors.n
    tg = time_grid(duration, dt)
    N = len(tg)
    log = closed_loop_log(np.asarray(x0, float), N, n, False)
    X, REF, OM, SAT = log.X, log.REF, log.OMEGA, log.SAT
    n_sub = int(round(1.0 / (controller.rate_hz * dt)))
    st, last = fly_closed_kernel(plant_inputs(params_plant, AttitudeModel.QUATERNION),
                                 Timing(kernel_stages(RK4), tg, n_sub), controller_inputs(controller),
                                 reference_inputs(ref), allocation_inputs(ALLOC_PRIORITIZED, P, np.zeros(n),
                                                                          np.full(n, omega_max)),
                                 no_mocap(), log)
    return st, tg[: last + 1], X[: last + 1], REF[: last + 1], OM[: last + 1], SAT[: last + 1]


