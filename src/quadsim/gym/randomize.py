"""Domain randomisation: the sweep files' ``[[vary]]`` distributions drawn per episode reset.

Each entry is a ``[[vary]]`` table of a sweep file (:class:`quadsim.sweep.spec.VarySpec`: ``key``,
``distribution`` = uniform | normal | truncnormal | loguniform | choice and its parameters),
drawn with the sweep's own sampler (:meth:`~quadsim.sweep.spec.VarySpec.draw`) from the vehicle's
episode generator, applied as an override of the base scenario and assembled; the simulated
vehicle (what :attr:`Setup.plant` holds: mass, inertia, rotors, drag, ``actuators.efficiency``)
is replaced for the episode. The controller of the closed-loop action modes keeps the base's
nominal vehicle (it does not know the draw). Keys that change something other than the plant
(effects, initial state) are refused: they would be silently ignored.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadsim.gym.simulators import scenario_setup
from quadsim.model.params import VehicleParams
from quadsim.sweep.spec import VarySpec, toml_literal

#: Scenario tables whose keys change the simulated vehicle.
PLANT_TABLES = ("vehicle", "actuators")


class Randomizer:
    """Draws a vehicle per reset from ``vary`` (a sequence of ``[[vary]]`` dicts) over ``base``."""

    def __init__(self, base: Any, vary: tuple[dict[str, Any], ...] | list[dict[str, Any]]) -> None:
        self.base = base
        self.vary = [v if isinstance(v, VarySpec) else VarySpec(**v) for v in vary]
        for v in self.vary:
            if v.key.split(".")[0] not in PLANT_TABLES:
                raise ValueError(f"randomize: key '{v.key}' is not a vehicle key (allowed tables: "
                                 f"{', '.join(PLANT_TABLES)})")
        scenario_setup(base, self.overrides(np.random.default_rng(0)))  # bad keys fail here, once

    def overrides(self, rng: np.random.Generator) -> list[str]:
        """One draw as ``key=value`` overrides."""
        return [f"{v.key}={toml_literal(v.draw(rng))}" for v in self.vary]

    def draw(self, rng: np.random.Generator) -> VehicleParams:
        """The simulated vehicle of one draw."""
        return scenario_setup(self.base, self.overrides(rng)).plant
