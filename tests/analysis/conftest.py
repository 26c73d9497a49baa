"""Shared vehicles for the analysis tests (built from the presets through the scenario loader)."""

from __future__ import annotations

import pytest

from quadsim.assemble.plant import build_params
from quadsim.io.scenario import load_scenario


def vehicle(preset: str, frame: str = "NED", **vehicle_keys):
    """VehicleParams of a preset with extra ``[vehicle]`` keys (drag, damping, spins, ...)."""
    data = {"vehicle": {"preset": preset, **vehicle_keys}, "input": {"hover": True},
            "simulation": {"duration": 1.0, "frame": frame}}
    return build_params(load_scenario(data))


@pytest.fixture(scope="session")
def os4():
    return vehicle("os4")


@pytest.fixture(scope="session")
def os4_drag():
    return vehicle("os4", linear_drag=[0.25, 0.3, 0.4], angular_damping=[1e-3, 2e-3, 3e-3])


@pytest.fixture(scope="session")
def make_vehicle():
    """The :func:`vehicle` factory, as a fixture."""
    return vehicle
