"""Data-quality checks shared by the readers; each problem is one FlightLogWarning line.

The checks run on each channel at its own sample times, before any resampling:
- time not increasing: the samples that do not advance past the latest time are dropped;
- gaps: a step longer than ``GAP_FACTOR`` times the channel's median step;
- NaN / infinite values: each run of them;
- dead channels: a column that never changes over the whole log; and a span of at least
  ``DEAD_MIN_S`` seconds and ``DEAD_MIN_SAMPLES`` samples over which the value repeats exactly (a
  live sensor's noise changes it every few samples). For vector channels (position, attitude,
  rates, specific force) a span counts only where all components are stuck together: a quantised
  component (motion capture sends millimetres) legitimately stays constant for a second in hover.
  On the shared Crazyflie logs the longest exact repeats are 0.8 s (battery voltage) and 0.24 s
  (all three motion-capture coordinates), hence the 2 s threshold.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadsim.flightlog.errors import span, warn

GAP_FACTOR = 5.0
DEAD_MIN_S = 2.0
DEAD_MIN_SAMPLES = 20
_SHOW = 3  # spans printed per warning


def run_bounds(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last indices (inclusive) of the runs where ``mask`` is true, as two arrays."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    d = np.diff(m.astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[i0, i1]`` (inclusive) where ``mask`` is true."""
    starts, ends = run_bounds(mask)
    return list(zip(starts.tolist(), ends.tolist()))


def _spans(t: np.ndarray, ranges: list[tuple[int, int]]) -> str:
    text = ", ".join(span(t[a], t[b]) for a, b in ranges[:_SHOW])
    return text + (f" and {len(ranges) - _SHOW} more" if len(ranges) > _SHOW else "")


def increasing(path: str | Path, channel: str, t: np.ndarray, *, report: bool = True) -> np.ndarray:
    """Mask of the samples to keep so that ``t`` strictly increases (warns about the others)."""
    t = np.asarray(t, dtype=np.float64)
    if t.size == 0:
        return np.ones(0, dtype=bool)
    prev_max = np.maximum.accumulate(np.concatenate(([-np.inf], t[:-1])))
    keep = t > prev_max
    if report:
        report_dropped(path, channel, t, keep)
    return keep


def report_dropped(path: str | Path, channel: str, t: np.ndarray, keep: np.ndarray) -> None:
    """Warn about the samples ``~keep`` that :func:`increasing` drops, at times ``t``."""
    if not keep.all():
        warn(path, channel, f"time does not increase at {int((~keep).sum())} sample(s), dropped: "
             f"{_spans(t, runs(~keep))}")


def gaps(path: str | Path, channel: str, t: np.ndarray, factor: float = GAP_FACTOR) -> list[tuple[float, float]]:
    """Warn about steps longer than ``factor`` times the median step; returns the gaps' (start, end)."""
    if t.size < 3:
        return []
    dt = np.diff(t)
    limit = factor * float(np.median(dt))
    idx = np.flatnonzero(dt > limit)
    if idx.size:
        out = [(float(t[i]), float(t[i + 1])) for i in idx]
        text = ", ".join(span(a, b) for a, b in out[:_SHOW])
        more = f" and {len(out) - _SHOW} more" if len(out) > _SHOW else ""
        warn(path, channel, f"{len(out)} gap(s) longer than {limit * 1e3:.1f} ms "
             f"({factor:g}x the median step): {text}{more}")
        return out
    return []


def values(path: str | Path, names: list[str], t: np.ndarray, x: np.ndarray, *, together: bool = False) -> None:
    """NaN and dead-channel checks of columns ``x`` (n, k) named ``names`` at times ``t``.

    ``together``: the columns are components of one vector (a stuck span needs all of them stuck).
    """
    x = np.asarray(x, dtype=np.float64).reshape(t.shape[0], -1)
    if t.size < 2:
        return
    same = x[1:] == x[:-1]
    for k, name in enumerate(names):
        col = x[:, k]
        bad = ~np.isfinite(col)
        if bad.any():
            warn(path, name, f"{int(bad.sum())} NaN/infinite value(s): {_spans(t, runs(bad))}")
        if same[:, k].all():
            warn(path, name, f"constant (= {col[0]:g}) over the whole log, {span(t[0], t[-1])}: dead sensor?")
        elif not together:
            _stuck(path, name, t, col, same[:, k])
    if together and not same.all(axis=0).any():
        _stuck(path, ", ".join(names), t, x[:, 0], same.all(axis=1))


def _stuck(path: str | Path, name: str, t: np.ndarray, col: np.ndarray, same: np.ndarray) -> None:
    a, b = run_bounds(same)  # samples a..b+1 are equal
    long = (b + 2 - a >= DEAD_MIN_SAMPLES) & (t[b + 1] - t[a] >= DEAD_MIN_S)
    long_runs = list(zip(a[long].tolist(), (b[long] + 1).tolist()))
    if long_runs:
        first = col[long_runs[0][0]]
        warn(path, name, f"stuck ({'first value ' if ',' in name else '= '}{first:g}) for "
             f"{DEAD_MIN_S:g} s or longer: {_spans(t, long_runs)}: dead sensor?")


def unit_quaternions(path: str | Path, channel: str, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``q`` (n, 4) scaled to unit norm; warns where a logged norm is off by more than 1e-3."""
    norm = np.linalg.norm(q, axis=1)
    off = np.isfinite(norm) & (np.abs(norm - 1.0) > 1e-3)
    if off.any():
        warn(path, channel, f"{int(off.sum())} quaternion(s) off unit norm by more than 1e-3 (normalised): "
             f"{_spans(t, runs(off))}")
    return q / norm[:, None]
