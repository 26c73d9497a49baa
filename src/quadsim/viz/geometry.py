"""What the views draw besides the trajectory: the vehicle's rotor geometry, in the run's body axes.

The viz layer reads results only (style guide R17): a :class:`~quadsim.sim.result.SimResult`,
simulated or read back from a run folder (:func:`quadsim.io.results.read_results`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quadsim.io.results import RunFileError



@dataclass(frozen=True)
class Geometry:
    """Rotor geometry of a vehicle, in the run's body axes (FRD for NED runs, FLU for ENU).

    Attributes
    ----------
    positions : ndarray, shape (N, 3)
        Rotor hub positions relative to the centre of mass [m], body axes of the run's frame.
    spin : ndarray, shape (N,)
        +1 counter-clockwise seen from above, -1 clockwise (model-spec 1.5).
    up : ndarray, shape (3,)
        The body axis along which the rotors push ("up" for a level vehicle): ``(0, 0, -1)``
        in FRD, ``(0, 0, 1)`` in FLU.
    arm_length : float
        Largest hub distance from the centre of mass [m].
    """

    positions: np.ndarray
    spin: np.ndarray
    up: np.ndarray
    arm_length: float


def vehicle_geometry(scenario: dict[str, Any], frame: str) -> Geometry:
    """Rotor positions and spins of ``scenario["vehicle"]`` in the body axes of ``frame``.

    A standard layout (``"+"``, ``"x"``, ``"hexx"``, ...) is physical, defined in FRD (model-spec 1.5,
    :func:`quadsim.model.rotor.standard_layout`); explicit
    ``[[vehicle.rotors]]`` positions are in the scenario's own body axes. ``vehicle.spin``
    overrides the spins. The same rules as :func:`quadsim.io.vehicle.build_rotors`, which the
    tests check.

    Parameters
    ----------
    scenario : dict
        The resolved scenario of ``summary.json``.
    frame : {"NED", "ENU"}
        The run's frame.

    Returns
    -------
    Geometry

    Raises
    ------
    RunFileError
        The vehicle has neither a layout with an arm length nor rotor tables.
    """
    from quadsim.model.frames import Frame, body_vectors
    from quadsim.model.rotor import COAX_SPACING, LAYOUT_NAMES, standard_layout

    v = scenario.get("vehicle") or {}
    fr = Frame(frame)
    if v.get("rotors"):
        pos = np.array([r["position"] for r in v["rotors"]], dtype=float).reshape(-1, 3)
        spin = np.array([r.get("spin", 1) for r in v["rotors"]], dtype=float)
    elif v.get("layout") in LAYOUT_NAMES and v.get("arm_length"):
        p_B, spin = standard_layout(v["layout"], float(v["arm_length"]), float(v.get("coax_spacing") or COAX_SPACING))
        pos = body_vectors(p_B, fr)
        spin = spin.astype(float)
    else:
        raise RunFileError("scenario.vehicle", "has no layout with arm_length and no rotors: cannot draw it")
    if v.get("spin") is not None and len(v["spin"]) == len(pos):
        spin = np.array(v["spin"], dtype=float)
    up = np.array([0.0, 0.0, -1.0]) if fr is Frame.NED else np.array([0.0, 0.0, 1.0])
    arm = float(np.max(np.linalg.norm(pos, axis=1))) if len(pos) else 0.0
    return Geometry(positions=pos, spin=spin, up=up, arm_length=arm if arm > 0 else 0.1)
