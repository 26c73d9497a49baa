r"""References from tables of time (CSV files): an interpolating quintic spline (:attr:`RefKind.POLY`).

The table rows ``t, x, y, z[, yaw]`` (s, m NED, rad) are interpolated by a not-a-knot spline of
degree ``min(5, rows - 1)`` per axis (:func:`scipy.interpolate.make_interp_spline`), so
position, velocity, acceleration, jerk and (degree 5) snap are continuous and exact at the rows.
The spline passes through every row: a dense, noisy table gives a wiggly reference; smooth or
thin it first. Before the first row and after the last the end row holds, at rest.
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


def spline_table(t, positions, yaw=None, label: str = "table") -> Reference:
    """Interpolating spline through rows at times ``t`` [s] (positions (n, 3) [m], yaw (n,) [rad])."""
    from scipy.interpolate import make_interp_spline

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
    n = len(t) - 1
    coefs = np.zeros((n, POLY_NDIM, POLY_NCOEF))
    for d, y in enumerate((P[:, 0], P[:, 1], P[:, 2], psi)):
        s = make_interp_spline(t, y, k=k)
        for m in range(k + 1):  # Taylor coefficients at each left break: s^(m)(t_i) / m!
            coefs[:, d, m] = s(t[:-1], nu=m) / math.factorial(m)
    return pack_poly(t, coefs, label=label)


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
