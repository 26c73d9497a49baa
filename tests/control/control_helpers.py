"""Helpers of the closed-loop tests (tests/control): preset vehicles and a direct kernel runner."""

from __future__ import annotations

import numpy as np
from quadsim.control.allocation import allocation_matrices
from quadsim.integrate.tableau import RK4
from quadsim.assemble.plant import build_params, time_grid
from quadsim.io.control_spec import PRESET_ROTOR_SPEED_MAX
from quadsim.io.scenario import load_scenario
from quadsim.sim.closedloop import ALLOC_PRIORITIZED, fly_closed_kernel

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
    X, REF, OM, SAT = np.empty((N, len(x0))), np.empty((N, 4)), np.empty((N, n)), np.empty(N)
    n_sub = int(round(1.0 / (controller.rate_hz * dt)))
    st, last = fly_closed_kernel(0, RK4.a, RK4.b, RK4.c, tg, n_sub, np.asarray(x0, float), params_plant.pvec,
                                 np.ascontiguousarray(params_plant.rotors.mixer), int(controller.kind),
                                 controller.vector, int(ref.kind), ref.params, ALLOC_PRIORITIZED, P,
                                 np.zeros(n), np.full(n, omega_max ** 2), controller.init(), X, REF, OM, SAT)
    return st, tg[: last + 1], X[: last + 1], REF[: last + 1], OM[: last + 1], SAT[: last + 1]


