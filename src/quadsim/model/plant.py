"""The plant as the compiled kernels read it: named tuples of arrays, built from the typed objects.

Numba compiles a ``NamedTuple`` into a struct, so a kernel takes one ``Plant`` instead of a row
of positional arrays. The constructors below are the one place where the frozen Python objects
(:class:`~quadsim.model.params.VehicleParams`, :class:`~quadsim.model.inputs.RotorCommand`)
become kernel inputs; the packed layouts themselves are named in :mod:`quadsim.model.params`
(``PV_*``), :mod:`quadsim.model.state` and :mod:`quadsim.model.effects` (``EP_*``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from quadsim.model.effects import Effects, EffectsArrays, effects_row
from quadsim.model.inputs import RotorCommand
from quadsim.model.params import VehicleParams
from quadsim.model.rotor import default_axes
from quadsim.model.state import AttitudeModel


class Plant(NamedTuple):
    """The papers' plant of one vehicle (spec sections 2-4)."""

    model: int  # AttitudeModel code of the state
    P: np.ndarray  # (PV_SIZE, 1) packed parameters as one column (quadsim.model.params)
    mixer: np.ndarray  # (4, N) squared rotor speeds -> (T, tau_B), spec section 4


class Rotors(NamedTuple):
    """Per-rotor arrays that the optional effects and thrust commands need."""

    k_F: np.ndarray  # (N,) thrust coefficients [N/(rad/s)^2]
    spin: np.ndarray  # (N,) +1 / -1 spin directions
    E: np.ndarray  # (6, N) full effectiveness (F_B, tau_B) per squared speed
    p_B: np.ndarray  # (N, 3) rotor positions p_BRi_B [m], FRD
    axis_B: np.ndarray  # (N, 3) unit thrust axes, FRD (-e3 for untilted rotors)


class Command(NamedTuple):
    """An open-loop rotor command table (:class:`~quadsim.model.inputs.RotorCommand`)."""

    times: np.ndarray  # (K,) row times [s]
    values: np.ndarray  # (K, N) rotor speeds [rad/s] or thrusts [N]
    kind: int  # InputKind code


class QuatPlant(NamedTuple):
    """:class:`Plant` in the quaternion form (the form is in the type: compiled code builds only it)."""

    model: int
    P: np.ndarray
    mixer: np.ndarray


class EulerPlant(NamedTuple):
    """:class:`Plant` in the Euler form."""

    model: int
    P: np.ndarray
    mixer: np.ndarray


_PLANTS = {AttitudeModel.QUATERNION: QuatPlant, AttitudeModel.EULER: EulerPlant}


def plant_arrays(model: int, P: np.ndarray, mixer: np.ndarray):
    """The form's :class:`Plant` class holding ``P`` and ``mixer`` (one vehicle, or stacked over a batch:
    ``P`` (N, PV_SIZE), ``mixer`` (N, 4, n_rot))."""
    return _PLANTS[AttitudeModel(model)](int(model), P, mixer)


def plant_inputs(params: VehicleParams, model: AttitudeModel):
    """The :class:`Plant` (:class:`QuatPlant` / :class:`EulerPlant`) of ``params`` flown in the form ``model``."""
    return plant_arrays(model, params.pvec.reshape((params.pvec.shape[0], 1)), np.ascontiguousarray(params.rotors.mixer))


def plant_row(plants, i: int):
    """Vehicle ``i`` of stacked plant inputs (:func:`plant_arrays`), its parameters as one column."""
    return type(plants)(plants.model, plants.P[i].reshape((plants.P.shape[1], 1)), plants.mixer[i])


@overload(plant_row)
def _plant_row(plants, i):
    cls = plants.instance_class

    def impl(plants, i):
        return cls(plants.model, plants.P[i].reshape((plants.P.shape[1], 1)), plants.mixer[i])
    return impl


def rotor_inputs(params: VehicleParams) -> Rotors:
    """The :class:`Rotors` of ``params``."""
    r = params.rotors
    axes = default_axes(r.n) if r.axis_B is None else r.axis_B
    return Rotors(r.k_F, r.spin, np.ascontiguousarray(r.effectiveness), np.ascontiguousarray(r.p_BRi_B),
                  np.ascontiguousarray(axes, dtype=np.float64))


def command_inputs(command: RotorCommand) -> Command:
    """The :class:`Command` of ``command``."""
    return Command(command.times, command.values, int(command.kind))


class EffectsPlant(NamedTuple):
    """The plant with the optional effects (:func:`quadsim.model.dynamics.effects_rhs`)."""

    plant: Plant
    rotors: Rotors
    fx: EffectsArrays  # quadsim.model.effects.Effects.arrays()


def effects_plant_inputs(params: VehicleParams, model: AttitudeModel, effects: Effects) -> EffectsPlant:
    """The :class:`EffectsPlant` of ``params`` with ``effects``, flown in the form ``model``."""
    return EffectsPlant(plant_inputs(params, model), rotor_inputs(params), effects.arrays())


def stack_rotors(rotors: Sequence[Rotors]) -> Rotors:
    """N vehicles' :class:`Rotors` stacked over a batch (row i: vehicle i; the same rotor count)."""
    return Rotors(*(np.stack([getattr(r, k) for r in rotors]) for k in Rotors._fields))


@njit(cache=True)
def rotors_row(rotors, i: int) -> Rotors:
    """Vehicle ``i`` of stacked :class:`Rotors` (:func:`stack_rotors`)."""
    return Rotors(rotors.k_F[i], rotors.spin[i], rotors.E[i], rotors.p_B[i], rotors.axis_B[i])


@njit(cache=True)
def effects_plant_row(plants, rotors, fx, fx_rows: np.ndarray, i: int) -> EffectsPlant:
    """Vehicle ``i`` of a stacked :class:`EffectsPlant`, given as its parts: ``plants`` from
    :func:`plant_arrays`, ``rotors`` from :func:`stack_rotors`, ``fx`` and its row counts
    ``fx_rows`` from :func:`quadsim.model.effects.stack_effects`; the same inputs as its single run."""
    return EffectsPlant(plant_row(plants, i), rotors_row(rotors, i), effects_row(fx, fx_rows, i))
