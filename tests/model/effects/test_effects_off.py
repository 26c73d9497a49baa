"""Every effect off reproduces the foundation's results bit for bit (docs/physics.md)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import quadsim
from quadsim.assemble.plant import build_command, build_params, initial_state, time_grid
from quadsim.model.effects import Effects
from quadsim.model.state import AttitudeModel
from quadsim.sim.openloop import simulate_open_loop

# Trajectory hashes and final rows (float.hex) recorded from the code before the effects existed
# (git 60bfecb): sha256 of the trajectory array's bytes, for the runs named in RUNS / by name.
REFERENCE = json.loads((Path(__file__).parent / "reference_head.json").read_text())
RUNS = {"flip-euler": ("flip", ['simulation.attitude_model="euler"']),
        "medke-2-dop853": ("medke-2", ['simulation.integrator="DOP853"']),
        "free-fall-enu": ("free-fall", ['simulation.frame="ENU"'])}


def _run(key: str):
    name, overrides = RUNS.get(key, (key, []))
    return quadsim.simulate(quadsim.load_scenario(name, overrides))


#: Tolerance on the final row where this machine does not give the recorded bits, relative to
#: max(|value|, 1). The recording machine's bits depend on its CPU: the compiled kernels target the
#: host's instruction set, the C library picks its sin/cos/atan2 variant by CPU, and NumPy, SciPy
#: and OpenBLAS dispatch their SIMD kernels by CPU, so another processor may differ in the last
#: bits (seen: 1e-16 to 1e-14 on an AVX-512 AMD EPYC; 1.2e-10 on p000-hover, open-loop hover that
#: amplifies round-off for 5 s). A change of the model moves these runs by far more.
OTHER_CPU_RTOL = 1e-9


@pytest.mark.parametrize("key", sorted(REFERENCE))
def test_builtins_reproduce_the_recorded_foundation_bit_for_bit(key):
    """Bit for bit where the CPU gives the recorded final row (then the whole trajectory's hash too);
    else the final row within :data:`OTHER_CPU_RTOL`."""
    res = _run(key)
    ref = REFERENCE[key]
    d = np.ascontiguousarray(res.data)
    assert res.status.label == ref["status"]
    assert list(d.shape) == ref["shape"]
    if [float.hex(float(v)) for v in d[-1]] == ref["final"]:
        assert hashlib.sha256(d.tobytes()).hexdigest() == ref["sha256"]
        return
    final = np.array([float.fromhex(h) for h in ref["final"]])
    np.testing.assert_allclose(d[-1], final, rtol=0, atol=OTHER_CPU_RTOL * max(1.0, float(np.abs(final).max())))


OFF_TABLES = {
    "motors": {"throttle_map": "f450"},  # a throttle map alone changes nothing for speed commands
    "aero": {"quadratic_drag": [0.0, 0.0, 0.0], "rotor_drag": [0.0, 0.0, 0.0]},
    "wind": {"velocity": [0.0, 0.0, 0.0]},
    "mass_change": {"model": "default", "flow_rate": 0.0},
}


@pytest.mark.parametrize("name", ["medke-2", "flip", "step-pid", "rotor99-geometric"])
def test_effect_tables_explicitly_off_equal_no_tables(name):
    from quadsim.io.scenario import read_scenario_data

    base = quadsim.simulate(name)
    data = read_scenario_data(name)
    data.update(OFF_TABLES)
    off = quadsim.simulate(data)
    assert off.scenario != base.scenario
    np.testing.assert_array_equal(off.data, base.data)


@pytest.mark.parametrize("name", ["free-fall", "flip", "p000-hover"])
def test_effects_plant_with_everything_zero_equals_the_papers_plant(name):
    """The effects plant itself (not only the routing) reduces to the papers' plant exactly.

    For rotor-*speed* commands: with thrust commands the effects plant forms omega = sqrt(T/k_F)
    and squares it, which differs from T/k_F in the last bit (the routing keeps such scenarios on
    the papers' plant when every effect is off).
    """
    s = quadsim.load_scenario(name)
    model = AttitudeModel.QUATERNION
    p = build_params(s)
    cmd = build_command(s, p)
    x0 = initial_state(s, model)
    t = time_grid(s.simulation.duration, s.simulation.dt)
    _, X0, _ = simulate_open_loop(p, x0, model, cmd, t, "rk4")
    on = Effects.off()
    on = Effects(EP=on.EP, WIND_EV=on.WIND_EV, TURB=on.TURB, DROPS=on.DROPS, FAULTS=on.FAULTS, on=True)
    _, X1, _ = simulate_open_loop(p, x0, model, cmd, t, "rk4", effects=on)
    np.testing.assert_array_equal(X1, X0)
