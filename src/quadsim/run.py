"""The documented workflows: a scenario in, a typed result out.

:func:`simulate` loads (if needed) and validates a scenario once, assembles it
(:func:`quadsim.assemble.assemble`) and flies it (:func:`quadsim.sim.fly.fly`);
:func:`simulate_batch` and :func:`simulate_closed_batch` do the same for N scenarios through the
batch kernels.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadsim.assemble import assemble, with_user_controller
from quadsim.integrate.tableau import FIXED_STEP
from quadsim.io.errors import ScenarioError
from quadsim.io.scenario import Scenario, load_scenario
from quadsim.model.precision import DEFAULT_PRECISION
from quadsim.sim.batch import BatchResult, fly_batch, fly_one
from quadsim.sim.closed_batch import ClosedBatchResult, closed_batch_key, fly_closed_setups
from quadsim.sim.compiling import compile_notices
from quadsim.sim.fly import fly
from quadsim.sim.result import SimResult

__all__ = ["simulate", "simulate_batch", "simulate_closed_batch"]


def simulate(scenario: Scenario | str | Path | dict[str, Any], progress: Callable[[float], None] | None = None,
             controller=None, overrides: Sequence[str] = (), folder: Path | None = None,
             compiling: Callable[[bool], None] | None = None) -> SimResult:
    """Simulate a scenario: open loop (``[input]``) or closed loop (``[controller]``, ``[reference]``).

    Parameters
    ----------
    scenario : Scenario, str, Path or dict
        A validated :class:`Scenario`, a TOML path, a built-in name, or raw scenario data.
    progress : callable, optional
        Called with the simulated time [s] as the run advances, open or closed loop; a completed
        run's last call is the duration.
    controller : Controller, optional
        A Python controller (:class:`quadsim.control.Controller`) flown instead of the scenario's
        built-in one (closed-loop scenarios; the papers' plant; slower than the compiled loop).
    overrides : sequence of str
        ``key.path=value`` overrides (not with a Scenario, which is already resolved).
    folder : Path, optional
        Folder for relative CSV reference paths (default: the scenario file's folder).
    compiling : callable, optional
        Called with ``True`` when Numba starts compiling kernels this run needs and with ``False``
        when it is done ("compiling, once": a first run on an empty cache; the kernels are cached
        on disk for later runs); never called when everything comes from the cache. Reported from
        Numba's compile events (:func:`quadsim.sim.compiling.compile_notices`), so the times spent
        compiling and simulating can be told apart.

    Returns
    -------
    SimResult
        The trajectory in the scenario's frame, with status (``completed``, ``diverged`` or
        ``singular``) and provenance; closed-loop runs add the reference columns
        ``x_ref, y_ref, z_ref, yaw_ref`` and ``metrics`` (:func:`quadsim.sim.metrics.evaluate`,
        plus ``limits_violated``).

    Raises
    ------
    ScenarioError
        Bad input, naming the key and the reason.
    """
    if isinstance(scenario, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario source, not to a loaded Scenario")
    else:
        scenario = load_scenario(scenario, list(overrides))
    if precision_of(scenario) != DEFAULT_PRECISION:
        return _simulate_in(precision_of(scenario), scenario, folder, progress, controller, compiling)
    with compile_notices(compiling):
        setup = assemble(scenario, folder)
        if controller is not None:
            setup = with_user_controller(setup, controller)
    return fly(setup, progress, controller, compiling)


#: Why a single run refuses float32 where it does (the ScenarioError on ``simulation.precision``).
FLOAT32_SINGLE = ("a single run computes in float32 only as the open-loop batch of one vehicle (a constant "
                  "rotor command, no optional physics, no sensors); otherwise it is a mode of quadsim.simulate_batch")


def _simulate_in(precision: str, scenario: Scenario, folder: Path | None, progress, controller,
                 compiling) -> SimResult:
    """A single run in ``precision`` (float32): the open-loop batch of one vehicle
    (:func:`quadsim.sim.batch.fly_one`), where the batch flies it; refused elsewhere."""
    if scenario.closed_loop or controller is not None:
        float64_only(scenario, FLOAT32_SINGLE)
    with compile_notices(compiling):
        setup = assemble(scenario, folder)
        if setup.effects.on or setup.sensors is not None or setup.command.times.shape[0] != 1:
            float64_only(scenario, FLOAT32_SINGLE)
        result = fly_one(setup, precision)
    if progress is not None:
        progress(float(result.data[-1, 0]))
    return result


def precision_of(scenario: Scenario) -> str:
    """The scenario's ``simulation.precision`` (absent: ``"float64"``)."""
    return scenario.simulation.precision or DEFAULT_PRECISION


def float64_only(scenario: Scenario, why: str, key: str = "simulation.precision") -> None:
    """Raise ScenarioError naming ``key`` when the scenario asks for a precision other than float64
    on a path that computes in float64 only (``why`` says which)."""
    if precision_of(scenario) != DEFAULT_PRECISION:
        raise ScenarioError(key, f'"{precision_of(scenario)}" is not available here: {why}')


def _same(scenarios: Sequence[Scenario], keys: tuple[str, ...]) -> None:
    if not scenarios:
        raise ScenarioError("scenarios", "the batch is empty")

    def value(s: Scenario, k: str):  # an absent precision is float64
        return precision_of(s) if k == "precision" else getattr(s.simulation, k)

    first = scenarios[0].simulation
    for j, s in enumerate(scenarios):
        for k in keys:
            if value(s, k) != value(scenarios[0], k):
                raise ScenarioError(f"scenarios[{j}].simulation.{k}",
                                    f"differs from the first scenario's ({value(scenarios[0], k)!r})")
        if s.n_rotors != scenarios[0].n_rotors:
            raise ScenarioError(f"scenarios[{j}].vehicle", "a batch needs the same number of rotors in every vehicle")
    if first.integrator not in FIXED_STEP:
        raise ScenarioError("simulation.integrator", f"a batch runs fixed-step integrators only ({', '.join(FIXED_STEP)})")


def simulate_batch(scenarios: Sequence[Scenario], log_every: int = 0) -> BatchResult:
    """Simulate N open-loop scenarios as one batch (:func:`quadsim.sim.batch.fly_batch`).

    With ``simulation.precision = "float32"`` (the same in every scenario) the batch kernel computes
    in float32, for throughput over digits (accuracy against float64 in ``docs/batch.md``); the
    result's arrays are float64 and ``BatchResult.precision`` records it. Scenarios with optional
    physics are refused in float32.

    All scenarios must share the rotor count, ``duration``, ``dt``, the fixed-step ``integrator``,
    the ``attitude_model`` and the ``frame``; those without optional physics need a constant rotor
    command (``rotor_speeds`` or ``rotor_thrusts`` as one row, or ``hover = true``), those with
    effects may have any command table (they fly :func:`quadsim.sim.batch.fly_effects_batch`, each
    equal to its single run to the bit); everything else may differ. Events and sensor tables are
    not kept (fly a scenario with :func:`simulate` for them).

    Parameters
    ----------
    scenarios : sequence of Scenario
        The runs.
    log_every : int
        Keep every ``log_every``-th state (0: final states only).
    """
    _check_log_every(log_every)
    _same(scenarios, ("duration", "dt", "integrator", "attitude_model", "frame", "precision"))
    setups = []
    for j, s in enumerate(scenarios):
        if s.closed_loop:
            raise ScenarioError(f"scenarios[{j}]", "is closed loop; use quadsim.simulate_closed_batch")
        setup = assemble(s)
        if setup.effects.on:
            float64_only(s, f"the batch with optional physics ({', '.join(s.effects) or 'effects'}) computes in "
                            "float64", f"scenarios[{j}].simulation.precision")
        if setup.command.times.shape[0] != 1 and not setup.effects.on:  # the SoA kernel's constant wrench
            raise ScenarioError(f"scenarios[{j}].input", "a batch needs a constant rotor command (one row)")
        setups.append(setup)
    return fly_batch(setups, log_every, precision_of(scenarios[0]))


def simulate_closed_batch(scenarios: Sequence[Scenario], log_every: int = 0) -> ClosedBatchResult:
    """Simulate N closed-loop scenarios as one batch (:func:`quadsim.sim.closed_batch.fly_closed_setups`).

    They must share the grid (``duration``, ``dt``), ``integrator``, ``attitude_model``, ``frame``,
    the controller type and rate, the reference type (and its packed size), the allocation scheme
    and the rotor count; gains, vehicles, references and initial states may differ, and so may the
    optional physics: motors, drag, wind (steps, gusts, seeded turbulence), ground contact, mass
    change, rotor faults and a motion-capture feed to the controller, each vehicle with its own
    (vehicles with motor dynamics fly in one kernel call, the others in another; every vehicle
    gives its single run's final state to the bit).

    The batch keeps per vehicle the final state, the status, the stop time and the tracking
    figures (:data:`~quadsim.sim.closed_batch.BATCH_METRICS`); the event log (touchdowns, crashes,
    drops, faults) and the sensor tables of a single run are not kept (fly the scenario with
    :func:`simulate` for them). A crash is an event, not a status: its row has the status of its
    single run (``completed``, or ``diverged`` beyond the envelope).

    ``log_every`` > 0 also keeps every ``log_every``-th row of each vehicle's trajectory (``log_t``,
    ``log``, ``log_columns`` of the result: the rows its single run's trajectory has at those times,
    the reference columns included), at ``8 x log columns`` bytes per kept row and vehicle.
    """
    if not scenarios:
        raise ScenarioError("scenarios", "the batch is empty")
    _check_log_every(log_every)
    for j, s in enumerate(scenarios):
        if not s.closed_loop:
            raise ScenarioError(f"scenarios[{j}]", "is open loop; use quadsim.simulate_batch")
        float64_only(s, "the closed-loop batch computes in float64; float32 is a mode of quadsim.simulate_batch",
                     f"scenarios[{j}].simulation.precision")
    setups = [assemble(s) for s in scenarios]
    key = closed_batch_key(setups[0])
    for j, s in enumerate(setups):
        if closed_batch_key(s) != key:
            raise ScenarioError(f"scenarios[{j}]", "a closed-loop batch needs the same grid, integrator, frame, "
                                                  "controller type and rate, reference type and rotor count")
    return fly_closed_setups(setups, log_every)


def _check_log_every(log_every: int) -> None:
    if isinstance(log_every, bool) or not isinstance(log_every, (int, np.integer)) or log_every < 0:
        raise ScenarioError("log_every", f"must be a whole number >= 0 (0: no log), got {log_every!r}")
