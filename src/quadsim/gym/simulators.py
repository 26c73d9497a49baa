"""The steppable simulators built from a scenario (name, TOML path or dict) in one call.

:class:`Simulator` and :class:`BatchSimulator` are :mod:`quadsim.sim.stepper`'s with a
``from_scenario`` constructor: the scenario is loaded and validated (:func:`quadsim.io.scenario.load_scenario`,
``key.path=value`` overrides) and assembled (:func:`quadsim.assemble.assemble`); the simulation
layer itself never reads scenario files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from quadsim.assemble import assemble
from quadsim.io.scenario import load_scenario
from quadsim.run import float64_only
from quadsim.sim import stepper
from quadsim.sim.setup import Setup


def scenario_setup(source: str | Path | dict[str, Any], overrides: tuple[str, ...] | list[str] = ()) -> Setup:
    """The :class:`~quadsim.sim.setup.Setup` of a scenario source with ``key.path=value`` overrides.

    ``simulation.precision = "float32"`` steps the papers' plant in float32 (:class:`BatchSimulator`);
    with optional physics it is refused (ScenarioError on the key)."""
    scenario = load_scenario(source, list(overrides))
    setup = assemble(scenario)
    if setup.effects.on:
        float64_only(scenario, "the simulators step the plant with optional physics in float64 (float32: the "
                               "papers' plant)")
    return setup


class Simulator(stepper.Simulator):
    """:class:`quadsim.sim.stepper.Simulator` with :meth:`from_scenario`."""

    @classmethod
    def from_scenario(cls, source: str | Path | dict[str, Any], overrides: tuple[str, ...] | list[str] = (),
                      **options: Any) -> Simulator:
        """One vehicle of a scenario; ``options`` as :class:`quadsim.sim.stepper.Simulator` (``action``, ...)."""
        return cls(scenario_setup(source, overrides), **options)


class BatchSimulator(stepper.BatchSimulator):
    """:class:`quadsim.sim.stepper.BatchSimulator` with :meth:`from_scenario`."""

    @classmethod
    def from_scenario(cls, source: str | Path | dict[str, Any], n: int = 1, overrides: tuple[str, ...] | list[str] = (),
                      **options: Any) -> BatchSimulator:
        """``n`` vehicles of a scenario; ``options`` as :class:`quadsim.sim.stepper.BatchSimulator`."""
        return cls(scenario_setup(source, overrides), n, **options)
