r"""References from tables of time (CSV files): a quintic spline per axis (:attr:`RefKind.POLY`).

The table rows ``t, x, y, z[, yaw]`` (s, m NED, rad) become a spline of degree
``min(5, rows - 1)`` per axis, so position, velocity, acceleration, jerk and (degree 5) snap are
continuous:

* a *sparse* table (every row at least :data:`KNOT_SPACING` after the one before) is
  interpolated (not-a-knot, :func:`scipy.interpolate.make_interp_spline`): the rows are
  waypoints and the spline passes through each of them;
* a *dense* table (some rows closer than :data:`KNOT_SPACING`, e.g. a 200 Hz log) is
  *approximated*: a least-squares quintic spline (:func:`scipy.interpolate.make_lsq_spline`)
  whose knots are rows picked at least :data:`KNOT_SPACING` apart. Rounding or measurement
  noise of amplitude e in rows h apart would become an acceleration of order e / h^2 or more in
  an interpolating spline (0.1 mm rounding at 200 Hz on a 1 m/s figure-8: errors up to 14 m/s^2,
  with jerk and snap far beyond what a vehicle can follow); with knots H apart the spline cannot
  bend faster than H, so the noise is averaged away while motion slower than H is kept (the same
  table: position within 0.02 mm, acceleration within 2e-3 m/s^2 away from the table's ends).

Before the first row and after the last the spline's end holds, at rest.
"""

from __future__ import annotations

import io
import math
import warnings
from pathlib import Path

import numpy as np

from quadsim._inputs import InputFileError, read_input_bytes
from quadsim.traj.flat import POLY_NCOEF, POLY_NDIM
from quadsim.traj.polynomial import pack_poly
from quadsim.traj.reference import Reference
from quadsim.traj.steps import setpoint

#: Spline degree for tables with enough rows (5 keeps snap continuous).
SPLINE_DEGREE = 5
#: Shortest time between spline knots [s]: rows closer than this are approximated, not interpolated.
KNOT_SPACING = 0.2


def _knots(t: np.ndarray) -> np.ndarray:
    """Rows' times at least :data:`KNOT_SPACING` apart, from the first row to the last [s]."""
    picked = [t[0]]
    for ti in t[1:-1]:
        if ti - picked[-1] >= KNOT_SPACING and t[-1] - ti >= KNOT_SPACING:
            picked.append(ti)
    picked.append(t[-1])
    return np.asarray(picked)


def _axis_splines(t: np.ndarray, columns, k: int):
    """One spline per column: interpolating (sparse rows) or least squares on :func:`_knots` (dense)."""
    from scipy.interpolate import make_interp_spline, make_lsq_spline

    if np.min(np.diff(t)) >= KNOT_SPACING:
        return t, [make_interp_spline(t, y, k=k) for y in columns]
    breaks = _knots(t)
    knots = np.concatenate([np.full(k, t[0]), breaks, np.full(k, t[-1])])
    try:
        return breaks, [make_lsq_spline(t, y, knots, k=k) for y in columns]
    except (ValueError, np.linalg.LinAlgError):
        raise ValueError(f"the rows are too uneven for a spline with knots {KNOT_SPACING:g} s apart "
                         "(give evenly spaced rows, or rows at least that far apart)") from None


def spline_table(t, positions, yaw=None, label: str = "table") -> Reference:
    """Spline of rows at times ``t`` [s] (positions (n, 3) [m], yaw (n,) [rad]); see the module text."""
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    P = np.asarray(positions, dtype=np.float64).reshape(len(t), 3)
    psi = np.zeros(len(t)) if yaw is None else np.unwrap(np.asarray(yaw, dtype=np.float64).reshape(len(t)))
    if len(t) == 0:
        raise ValueError("the table has no rows")
    if np.any(np.diff(t) <= 0):
        raise ValueError("table times must increase strictly")
    if len(t) == 1:
        return setpoint(P[0], float(psi[0]))
    k = min(SPLINE_DEGREE, len(t) - 1)
    breaks, splines = _axis_splines(t, (P[:, 0], P[:, 1], P[:, 2], psi), k)
    coefs = np.zeros((len(breaks) - 1, POLY_NDIM, POLY_NCOEF))
    for d, s in enumerate(splines):
        for m in range(k + 1):  # Taylor coefficients at each left break: s^(m)(t_i) / m!
            coefs[:, d, m] = s(breaks[:-1], nu=m) / math.factorial(m)
    return pack_poly(breaks, coefs, label=label)


def _check_row_widths(path: Path, text: str) -> None:
    """ValueError naming the first row whose field count differs from the header's (a truncated or
    malformed file; NumPy's own message is several lines long)."""
    lines = [line.split("#")[0] for line in text.splitlines()]  # NumPy's comments
    width = len(lines[0].split(","))
    for i, line in enumerate(lines[1:], start=2):
        if line.strip() and len(line.split(",")) != width:
            raise ValueError(f"{path}: line {i} has {len(line.split(','))} field(s), the header {width} "
                             f"(a truncated or malformed row: {line.strip()[:40]!r})")


def load_csv(path: str | Path) -> Reference:
    """Reference from a CSV file with a header naming ``t, x, y, z`` and optionally ``yaw``.

    Units: s, m (NED), rad. Other columns are ignored. Raises ``ValueError`` naming the problem.
    """
    path = Path(path)
    try:
        text = read_input_bytes(path).decode("utf-8")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except InputFileError as exc:
        raise ValueError(f"{path}: cannot read: {exc}; a reference table is a CSV file") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a UTF-8 text file (offset {exc.start}); a reference table is a CSV file") from None
    if not text.strip():
        raise ValueError(f"{path}: the file is empty (expected a header naming t, x, y, z, then rows)")
    _check_row_widths(path, text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # genfromtxt warns on a header without rows: reported below
        data = np.genfromtxt(io.StringIO(text), delimiter=",", names=True, dtype=np.float64)
    names = data.dtype.names or ()
    missing = [c for c in ("t", "x", "y", "z") if c not in names]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)} (header has {', '.join(names)})")
    data = np.atleast_1d(data)
    if data.size == 0:
        raise ValueError(f"{path}: the table has a header but no rows")
    cols = {c: np.asarray(data[c], dtype=np.float64) for c in names}
    for c in ("t", "x", "y", "z") + (("yaw",) if "yaw" in names else ()):
        if not np.all(np.isfinite(cols[c])):
            raise ValueError(f"{path}: column {c} has empty or non-numeric entries")
    return spline_table(cols["t"], np.column_stack([cols["x"], cols["y"], cols["z"]]),
                        cols.get("yaw"), label=f"table {path.name}")
