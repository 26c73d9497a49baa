"""Shared helpers of the physics tests (docs/physics.md)."""

from __future__ import annotations

import copy

import pytest

G = 9.80665  # m/s^2, the presets' gravity (spec 1.1)


def scenario(**tables):
    """An F450 scenario dict at 10 m, hover command, 2 s at 1 ms, with the given top-level tables."""
    base = {"vehicle": {"preset": "f450"}, "initial": {"position": [0.0, 0.0, -10.0]}, "input": {"hover": True},
            "simulation": {"duration": 2.0, "dt": 0.001}}
    for k, v in tables.items():
        if k in ("vehicle", "initial", "simulation") and isinstance(v, dict):
            base[k] = {**base[k], **v}
        else:
            base[k] = v
    return copy.deepcopy(base)


@pytest.fixture
def f450():
    return scenario
