"""The closed loop flown in chunks (issue 15, "progress for every long step").

A run is flown a chunk of rows at a time (:class:`quadsim.sim.closedloop.LoopCarry`), with
progress reported between chunks; whatever the chunk size, the numbers are those of one call over
the whole grid, to the bit: the held rotor speeds, the saturation flag and the controller's state
go on from one chunk to the next.
"""

from __future__ import annotations

import numpy as np
import pytest

import quadsim
from quadsim.assemble import assemble
from quadsim.integrate.status import RunStatus
from quadsim.io.scenario import load_scenario
from quadsim.sim.closedloop import (
    LoopCarry,
    MocapFeed,
    closed_loop_log,
    fly_closed_kernel,
    fly_closed_rows,
    run_setup_commands,
)
from quadsim.sim.openloop import CHUNK_STEPS

#: A chunk size that is no multiple of any control period or mocap period below, so chunks end
#: between two controller updates (the held command must carry over).
ODD_CHUNK = 7

#: PID, LQR, geometric; the plant with effects (motor dynamics and rotor inertia); a controller fed
#: by motion capture.
CASES = {
    "pid": ("step-pid", ["simulation.duration=1.5"]),
    "lqr": ("step-lqr", ["simulation.duration=1.5"]),
    "geometric": ("figure8-geometric", ["simulation.duration=1.5"]),
    "motors": ("motors-geometric", ["simulation.duration=1.5"]),
    "mocap": ("mocap-geometric", ["simulation.duration=1.5"]),
}


def _setup(case: str):
    name, overrides = CASES[case]
    return assemble(load_scenario(name, overrides))


def _same_rows(a: tuple, b: tuple) -> None:
    """Two run_setup_commands results equal to the bit over their valid rows."""
    assert a[:2] == b[:2]
    k = a[1] + 1
    for u, v in zip(a[2:], b[2:]):
        assert u.shape == v.shape
        assert u[:k].tobytes() == v[:k].tobytes()


@pytest.mark.parametrize("case", list(CASES))
def test_chunked_run_equals_one_call_to_the_bit(case):
    # GIVEN a closed-loop setup whose control (and mocap) period is no divisor of the chunk size
    setup = _setup(case)
    n = len(setup.t_grid) - 1
    assert setup.control.n_sub > 1 and ODD_CHUNK % setup.control.n_sub != 0
    if case == "mocap":
        assert setup.control.mocap.shape[0] > 0 and ODD_CHUNK % setup.control.mocap_every != 0
    if case == "motors":
        assert setup.effects.on and setup.effects.motor_states
    # WHEN flown in one call and in chunks of 7 rows
    whole = run_setup_commands(setup, setup.integrator, chunk_rows=n)
    seen: list[float] = []
    chunked = run_setup_commands(setup, setup.integrator, None, seen.append, chunk_rows=ODD_CHUNK)
    # THEN the same numbers to the bit, progress after every chunk, ending at the duration
    assert whole[0] is RunStatus.COMPLETED and whole[1] == n
    _same_rows(whole, chunked)
    assert np.isfinite(whole[2]).all() and whole[5].max() >= 0.0
    expected = [float(setup.t_grid[i]) for i in range(ODD_CHUNK, n, ODD_CHUNK)] + [setup.duration]
    assert seen == expected


@pytest.mark.parametrize("name", ["thrown-pid", "thrown-geometric"])
def test_saturated_run_carries_the_flag_across_chunks(name):
    # GIVEN a vehicle thrown into the air: the allocation saturates while it recovers, then not
    setup = assemble(load_scenario(name, ["simulation.duration=1.5"]))
    whole = run_setup_commands(setup, setup.integrator, chunk_rows=len(setup.t_grid))
    chunked = run_setup_commands(setup, setup.integrator, chunk_rows=ODD_CHUNK)
    sat = whole[5]
    # THEN the flag changes within the run (the controller reads it), and chunks give the same rows
    assert 0.0 < sat.mean() < 1.0 and np.count_nonzero(np.diff(sat)) >= 1
    _same_rows(whole, chunked)


def test_the_batch_entry_flies_the_whole_grid_as_the_chunks_do():
    # GIVEN the whole-grid kernel (the batch's entry) and the row kernel in chunks, on the same inputs
    from quadsim.control.allocation import allocation_inputs
    from quadsim.control.base import controller_inputs
    from quadsim.integrate.rk import kernel_stages
    from quadsim.integrate.tableau import FIXED_STEP
    from quadsim.model.plant import plant_inputs
    from quadsim.sim.closedloop import Timing, loop_carry
    from quadsim.traj.reference import reference_inputs

    setup = _setup("pid")
    c = setup.control
    n = len(setup.t_grid) - 1

    def inputs():
        return (plant_inputs(setup.plant, setup.model), Timing(kernel_stages(FIXED_STEP[setup.integrator]),
                                                               setup.t_grid, c.n_sub),
                controller_inputs(c.controller), reference_inputs(c.reference),
                allocation_inputs(c.alloc_scheme, c.P_alloc, c.omega_min, c.omega_max),
                MocapFeed(np.zeros((0, 6)), 1), closed_loop_log(setup.x0, n + 1, c.P_alloc.shape[0], False))

    a = inputs()
    assert fly_closed_kernel(*a) == (int(RunStatus.COMPLETED), n)
    b = inputs()
    carry = loop_carry(c.P_alloc.shape[0], n)
    for i in range(0, n, ODD_CHUNK):
        stop = min(i + ODD_CHUNK, n)
        assert fly_closed_rows(*b, LoopCarry(i, stop, carry.w2, carry.sat)) == (int(RunStatus.COMPLETED), stop)
    # THEN the logs and the controller's final state are the same to the bit
    for u, v in zip(a[-1], b[-1]):
        assert u.tobytes() == v.tobytes()
    assert a[2].state.tobytes() == b[2].state.tobytes()


def test_python_controller_reports_progress_and_matches_the_kernel():
    # GIVEN the scenario's own built-in controller flown by the Python loop (its step is the
    # compiled controller, so the two loops agree to the bit)
    setup = _setup("pid")
    kernel = run_setup_commands(setup, setup.integrator)
    seen: list[float] = []
    python = run_setup_commands(setup, setup.integrator, setup.control.controller, seen.append, chunk_rows=ODD_CHUNK)
    # THEN the same rows, and progress after every chunk up to the duration
    _same_rows(kernel[:6], python[:6])
    n = len(setup.t_grid) - 1
    assert seen == [float(setup.t_grid[i]) for i in range(ODD_CHUNK, n, ODD_CHUNK)] + [setup.duration]


def test_simulate_reports_closed_loop_progress_up_to_the_duration():
    # GIVEN a closed loop of more steps than one chunk
    duration = 2.5 * CHUNK_STEPS * 1e-3
    seen: list[float] = []
    r = quadsim.simulate("step-pid", progress=seen.append, overrides=[f"simulation.duration={duration}"])
    # THEN progress is reported between the chunks, increasing, the last call the duration
    assert r.completed and r.steps == round(duration / 1e-3)
    assert len(seen) == 3 and seen == sorted(seen) and seen[-1] == duration
    assert seen[0] == pytest.approx(CHUNK_STEPS * 1e-3)
