"""The assembled inputs of a run: everything the simulation layer needs, built once, frozen.

The simulation layer (:mod:`quadsim.sim`) takes these and never sees a scenario file, a
:class:`~quadsim.io.scenario.Scenario` or the command line: :func:`quadsim.assemble.assemble` is
the one place where a validated scenario becomes a plant, NED/FRD and SI throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadsim.control.base import BuiltinController
from quadsim.model.effects import Effects
from quadsim.model.params import VehicleParams
from quadsim.model.state import AttitudeModel
from quadsim.traj import Reference


@dataclass(frozen=True, kw_only=True)
class ClosedLoopSetup:
    """Everything a closed-loop run needs, built once (NED/FRD, SI)."""

    plant: VehicleParams  # what is simulated (efficiency applied)
    nominal: VehicleParams  # what the controller believes
    controller: BuiltinController
    reference: Reference
    omega_min: np.ndarray = field(repr=False)  # rad/s, (N,)
    omega_max: np.ndarray = field(repr=False)  # rad/s, (N,)
    omega_hover: float  # rad/s, nominal
    P_alloc: np.ndarray = field(repr=False)  # (N, 4) inverse of the nominal mixer
    alloc_scheme: int
    model: AttitudeModel
    x0: np.ndarray = field(repr=False)
    t_grid: np.ndarray = field(repr=False)
    n_sub: int
    effects: Effects = field(default_factory=Effects.off, repr=False)  # optional physics of the plant
    mocap: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)), repr=False)  # feed_controller noise
    mocap_every: int = 1  # physics steps per mocap sample
