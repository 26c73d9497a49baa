"""What each figure shows, once, for every renderer (matplotlib, Plotly, the replay's plots).

A :class:`Panel` is a titled figure of one or more rows sharing the time axis; a row has a
y label (quantity, axis name in the run's frame, unit) and one or more series. The static
figures (:mod:`quadsim.viz.plots`), the HTML report (:mod:`quadsim.viz.report`) and the
replay's plots (:mod:`quadsim.viz.replay`) all draw :func:`panels`, so their labels agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadsim.sim.result import REF_POSITION, REF_YAW, SimResult
from quadsim.model.frames import wrap_angle

#: World axis names of each frame (model-spec 1.2, 1.6).
WORLD_AXES = {"NED": ("north", "east", "down"), "ENU": ("east", "north", "up")}
#: Body axis names of each frame.
BODY_AXES = {"NED": ("forward", "right", "down"), "ENU": ("forward", "left", "up")}
_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Series:
    """One line: ``values`` [unit of its row] against the run's time."""

    label: str
    values: np.ndarray
    dashed: bool = False


@dataclass(frozen=True)
class Row:
    """One subplot: a y label with unit and its series."""

    ylabel: str
    series: tuple[Series, ...]


@dataclass(frozen=True)
class Panel:
    """One figure: file stem, title and rows sharing the time axis [s]."""

    stem: str
    title: str
    rows: tuple[Row, ...]


#: An axis whose data spread is below ``ROUNDOFF_REL`` of its magnitude, or below ``ROUNDOFF_ABS``
#: (in its unit), shows round-off, not motion: it is drawn as a constant with a note.
ROUNDOFF_REL, ROUNDOFF_ABS = 1e-9, 1e-12


@dataclass(frozen=True)
class Flat:
    """An axis whose values are constant to round-off: ``level`` and the ``spread`` (max - min)."""

    level: float
    spread: float

    def window(self) -> tuple[float, float]:
        """Axis limits around the level: +-5 % of it, or +-1 around zero (never a 1e-15 wide axis)."""
        half = 0.05 * abs(self.level) if self.level != 0.0 else 1.0
        return self.level - half, self.level + half

    def note(self, unit: str = "") -> str:
        """``"constant -10 m (spread 1.8e-15 m, round-off)"``, or ``"constant -10 m"`` for no spread at all."""
        u = f" {unit}" if unit else ""
        if self.spread == 0.0:
            return f"constant {self.level:.6g}{u}"
        return f"constant {self.level:.6g}{u} (spread {self.spread:.2g}{u}, round-off)"


def flat(*values: np.ndarray) -> Flat | None:
    """:class:`Flat` if the finite values of all ``values`` together are constant to round-off, else None.

    The level is the midpoint, with a level that is itself round-off (``|level| <= ROUNDOFF_ABS``)
    shown as 0.
    """
    finite = [v[np.isfinite(v)] for v in (np.asarray(x, dtype=float).ravel() for x in values)]
    finite = [v for v in finite if v.size]
    if not finite:
        return None
    lo = min(float(v.min()) for v in finite)
    hi = max(float(v.max()) for v in finite)
    spread = hi - lo
    if spread > max(ROUNDOFF_ABS, ROUNDOFF_REL * max(abs(lo), abs(hi))):
        return None
    level = 0.5 * (lo + hi)
    return Flat(level=0.0 if abs(level) <= ROUNDOFF_ABS else level, spread=spread)


def unit_of(label: str) -> str:
    """The unit in a label's brackets: ``"x (north) [m]"`` -> ``"m"`` (empty if none)."""
    return label[label.rfind("[") + 1:-1] if label.endswith("]") and "[" in label else ""


def world_label(frame: str, i: int, prefix: str = "", unit: str = "m") -> str:
    """Label of the ``i``-th world axis, e.g. ``"x (north) [m]"`` or ``"vy (north) [m/s]"``."""
    return f"{prefix}{'xyz'[i]} ({WORLD_AXES[frame][i]}) [{unit}]"


def panels(run: SimResult) -> list[Panel]:
    """Every time-history panel of a run, in display order.

    Position, velocity, ZYX Euler angles [deg], body rates, rotor speeds; then commands (when
    command columns exist), reference vs actual and tracking error (closed-loop runs).

    Parameters
    ----------
    run : SimResult

    Returns
    -------
    list of Panel
    """
    fr = run.frame
    b = BODY_AXES[fr]
    one = lambda col, label, scale=1.0: Row(label, (Series(col, run[col] * scale),))  # noqa: E731
    out = [
        Panel("position", f"position, {fr}", tuple(one(c, world_label(fr, i)) for i, c in enumerate("xyz"))),
        Panel("velocity", f"velocity, {fr}",
              tuple(one(f"v{c}", world_label(fr, i, "v", "m/s")) for i, c in enumerate("xyz"))),
        Panel("attitude", f"ZYX Euler angles, {fr}",
              tuple(one(c, f"{c} [deg]", _DEG) for c in ("roll", "pitch", "yaw"))),
        Panel("rates", f"body rates, {'FRD' if fr == 'NED' else 'FLU'}",
              tuple(one(c, f"{c} ({a}) [rad/s]") for c, a in zip("pqr", b))),
        Panel("rotor_speeds", "rotor speeds",
              (Row("rotor speed [rad/s]",
                   tuple(Series(f"rotor {i + 1}", run[f"omega_{i + 1}"]) for i in range(run.n_rotors))),)),
    ]
    cmds = run.command_columns
    if cmds:
        out.append(Panel("commands", "commands",
                         tuple(one(c, f"{c} [{run.units.get(c, '-')}]") for c in cmds)))
    if run.has_reference:
        out.extend(_tracking(run))
    return out


def _tracking(run: SimResult) -> list[Panel]:
    fr = run.frame
    rows, err_rows = [], []
    for i, c in enumerate("xyz"):
        ref = run[f"{c}_ref"]
        rows.append(Row(world_label(fr, i), (Series(c, run[c]), Series(f"{c}_ref", ref, dashed=True))))
        err_rows.append(Row(world_label(fr, i, "e", "m"), (Series(f"{c} - {c}_ref", run[c] - ref),)))
    err = np.stack([run[c] - run[r] for c, r in zip("xyz", REF_POSITION)], axis=1)
    err_rows.append(Row("|e| [m]", (Series("|p - p_ref|", np.linalg.norm(err, axis=1)),)))
    if run.has(REF_YAW):
        rows.append(Row("yaw [deg]", (Series("yaw", run["yaw"] * _DEG),
                                      Series("yaw_ref", run[REF_YAW] * _DEG, dashed=True))))
        err_rows.append(Row("e yaw [deg]", (Series("yaw - yaw_ref (wrapped)",
                                                   wrap_angle(run["yaw"] - run[REF_YAW]) * _DEG),)))
    return [Panel("tracking", f"reference vs actual, {fr}", tuple(rows)),
            Panel("tracking_error", f"tracking error, {fr}", tuple(err_rows))]


#: Longest user text (scenario name, description) put in a figure title [characters].
LABEL_MAX = 80


def short_label(text: object, limit: int = LABEL_MAX) -> str:
    """User text for a figure title: on one line (control characters escaped), at most ``limit``
    characters (cut with an ellipsis); a very long name made text layout take minutes."""
    from quadsim.io.errors import one_line

    line = one_line(str(text)[:4 * limit])
    return line if len(line) <= limit else line[:limit - 1] + "\u2026"


def title(run: SimResult, what: str) -> str:
    """Figure title: scenario name (:func:`short_label`), what, and the status of a run that stopped early."""
    tail = "" if run.completed else f" ({run.status.label})"
    return f"{short_label(run.name)}: {what}{tail}"
