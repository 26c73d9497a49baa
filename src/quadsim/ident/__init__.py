"""Identification and validation of a vehicle model from real flight logs (issue 12).

``identify(flights, mass, preset=...)`` fits the plant's parameters with linear least squares
(:mod:`quadsim.ident.identify`); ``write_vehicle`` writes ``vehicle.toml`` (a preset file) and
``identified.json``; ``validate(flights, vehicle)`` predicts open loop from measured states with
quadsim's plant (:mod:`quadsim.ident.validate`).
"""

from quadsim.ident.identify import identify
from quadsim.ident.vehicle import Estimate, IdentifiedVehicle, write_vehicle

__all__ = ["Estimate", "IdentifiedVehicle", "identify", "write_vehicle"]
