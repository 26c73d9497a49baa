"""The vehicle tables of a scenario as model objects: the rotor set (NED/FRD).

Used by validation (control authority, tilted rotors) and by :mod:`quadsim.assemble`, so it lives
with the schema.
"""

from __future__ import annotations

import numpy as np

from quadsim.model.frames import Frame, body_vectors
from quadsim.model.rotor import COAX_SPACING, RotorSet, default_axes, standard_layout


def build_rotors(vehicle, frame: str) -> RotorSet:
    """Rotor set in FRD from ``[vehicle]``: a standard layout or explicit ``[[vehicle.rotors]]``.

    Standard layouts are physical (front, right, ... numbered clockwise from above), so they do
    not depend on the frame; explicit positions are read in the scenario's body axes.
    """
    axes = None
    if vehicle.rotors is None:
        spacing = vehicle.coax_spacing if vehicle.coax_spacing is not None else COAX_SPACING
        p_B, spin = standard_layout(vehicle.layout, vehicle.arm_length, spacing)
        n = len(spin)
        k_F = np.full(n, vehicle.thrust_coefficient, dtype=float)
        k_M = np.full(n, vehicle.torque_coefficient, dtype=float)
    else:
        p_B = body_vectors(np.array([r.position for r in vehicle.rotors], dtype=float), Frame(frame))
        spin = np.array([r.spin for r in vehicle.rotors], dtype=float)
        k_F = np.array([vehicle.thrust_coefficient if r.thrust_coefficient is None else r.thrust_coefficient
                        for r in vehicle.rotors], dtype=float)
        k_M = np.array([vehicle.torque_coefficient if r.torque_coefficient is None else r.torque_coefficient
                        for r in vehicle.rotors], dtype=float)
        if any(r.axis is not None for r in vehicle.rotors):
            axes = default_axes(len(vehicle.rotors))
            for i, r in enumerate(vehicle.rotors):
                if r.axis is not None:
                    a = body_vectors(np.array(r.axis, dtype=float), Frame(frame))
                    axes[i] = a / np.linalg.norm(a)
    if vehicle.spin is not None:
        spin = np.array(vehicle.spin, dtype=float)
    if getattr(vehicle, "com_offset", None) is not None:  # positions relative to the centre of mass
        p_B = p_B - body_vectors(np.array(vehicle.com_offset, dtype=float), Frame(frame))
    return RotorSet(p_BRi_B=p_B, spin=spin, k_F=k_F, k_M=k_M, axis_B=axes)
