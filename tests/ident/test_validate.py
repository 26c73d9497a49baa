"""``quadsim.ident.validate``: the per-flight trim on a flight it cannot use."""

from __future__ import annotations

from dataclasses import replace

import pytest

from quadsim.ident.signals import flight_signals
from quadsim.ident.validate import trim_offset


def test_trim_without_usable_samples_is_one_clear_error(shared_flights):
    """The validation's per-flight trim on a start with the rotors stopped (PX4's SITL sample logs
    zero rpm for seconds) once failed with NumPy's 'cond is not defined on empty arrays'."""
    sig = flight_signals(shared_flights["jana02"])
    omega = sig.omega.copy()
    omega[sig.t < sig.t[0] + 2.0] = 0.0
    sig = replace(sig, omega=omega)
    tables = {"vehicle": {"thrust_coefficient": 2e-8, "inertia": [1.6e-5, 1.6e-5, 2.9e-5],
                          "torque_coefficient": 1.2e-10}}
    with pytest.raises(ValueError, match=r"flight jana02: no usable sample in its first 2 s for the trim"):
        trim_offset(sig, tables, "crazyflie2", 2.0)
