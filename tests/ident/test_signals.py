"""``quadsim.ident.signals``: flights whose required channels are not finite everywhere.

PX4 marks position samples invalid (the ULog reader makes them NaN) for the first seconds of a
flight such as ``sample_px4_events.ulg``; identification once failed on them with SciPy's bare
``array must not contain infs or NaNs`` (no flight, no channel).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from quadsim.ident.signals import flight_signals


@pytest.fixture(scope="module")
def flight(shared_flights):
    return shared_flights["jana02"]


def test_leading_and_trailing_invalid_samples_are_cut(flight):
    p = np.array(flight.p_W, dtype=float)
    t = np.asarray(flight.t)
    bad = (t < t[0] + 1.0) | (t > t[-1] - 0.5)
    p[bad] = np.nan
    sig = flight_signals(replace(flight, p_W=p))
    good = t[~bad]
    assert sig.t[0] >= good[0] and sig.t[-1] <= good[-1]
    for name in ("p_W", "q_WB", "v_W", "v_B", "w_B", "dw_B", "f_B", "omega", "domega"):
        assert np.all(np.isfinite(getattr(sig, name))), name
    # away from the cut the signals are those of the whole flight
    whole = flight_signals(flight)
    mid = slice(len(sig.t) // 4, 3 * len(sig.t) // 4)
    for k in range(3):
        ref = np.interp(sig.t[mid], whole.t, whole.p_W[:, k])
        assert np.abs(sig.p_W[mid, k] - ref).max() < 1e-4  # m: the same log on a shifted grid


def test_a_channel_never_finite_is_named(flight):
    p = np.full_like(np.asarray(flight.p_W, dtype=float), np.nan)
    with pytest.raises(ValueError, match=r"flight jana02: no sample where p_W, q_WB, w_B, f_B, omega are all finite"):
        flight_signals(replace(flight, p_W=p))

