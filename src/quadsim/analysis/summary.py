"""Trims and linear models as records and text: what ``quadsim trim`` and ``quadsim linearize`` print.

* :func:`condition_in_frame` - a trim condition whose heading, yaw and turn rate are given in a
  scenario's frame (NED or ENU) -> the :class:`~quadsim.analysis.trim.TrimCondition` (NED).
* :func:`condition_label` - the label of a trim condition in that frame.
* :func:`trim_record`, :func:`format_trim` - an operating point as a JSON record or text.
* :func:`linear_record`, :func:`format_linear_model` - a linear model (A, B, C, D, its trim,
  units, optional validity limits) as JSON, text tables, LaTeX or Markdown.

JSON is written with one top-level key per line and one matrix row per line. States and inputs
of a record are in the given frame (model-spec 1.6 for ENU).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from quadsim.analysis.linearize import state_in_frame
from quadsim.analysis.trim import STATE_NAMES, WRENCH_NAMES, Maneuver, OperatingPoint, TrimCondition
from quadsim.model.frames import Frame, body_vectors

if TYPE_CHECKING:
    from quadsim.analysis.linearize import LinearModel
    from quadsim.analysis.validate import ValidityReport


def condition_in_frame(maneuver: Maneuver, value: float, frame: str, *, speed: float = 0.0,
                       heading_deg: float = 0.0, yaw_deg: float | None = None) -> TrimCondition:
    """The trim condition of a manoeuvre whose angles are given in ``frame``.

    Parameters
    ----------
    maneuver : Maneuver
        Hover, forward flight, climb or coordinated turn.
    value : float
        Forward speed [m/s], climb rate [m/s, up] or turn rate [rad/s, clockwise from above in NED,
        counter-clockwise in ENU]; ignored for hover.
    frame : str
        ``"NED"`` or ``"ENU"``: the frame in which heading, yaw and turn rate are measured.
    speed : float
        Horizontal speed of a turn [m/s].
    heading_deg : float
        Direction of travel [deg] in ``frame``.
    yaw_deg : float, optional
        Yaw [deg] in ``frame`` (default: the heading when moving horizontally, else 0 in ``frame``).

    Returns
    -------
    TrimCondition
        In NED: ENU angles map by psi_NED = pi/2 - psi_ENU and yaw rates change sign (spec 1.6).
    """
    enu = frame == "ENU"
    heading = math.radians(heading_deg)
    yaw = None if yaw_deg is None else math.radians(yaw_deg)
    if yaw is None and maneuver in (Maneuver.HOVER, Maneuver.CLIMB):
        yaw = 0.0  # no heading to follow: yaw 0 in ``frame`` (nose east in ENU)
    if enu:  # spec 1.6: psi' = pi/2 - psi, so angles and yaw rates change sign about pi/2
        heading = math.pi / 2 - heading
        yaw = None if yaw is None else math.pi / 2 - yaw
    if maneuver is Maneuver.HOVER:
        return TrimCondition(maneuver=maneuver, yaw=yaw)
    if maneuver is Maneuver.FORWARD:
        return TrimCondition(maneuver=maneuver, speed=value, heading=heading, yaw=yaw)
    if maneuver is Maneuver.CLIMB:
        return TrimCondition(maneuver=maneuver, climb_rate=value, yaw=yaw)
    return TrimCondition(maneuver=maneuver, turn_rate=-value if enu else value, speed=speed,
                         heading=heading, yaw=yaw)


def condition_label(cond: TrimCondition, frame: str) -> str:
    """:attr:`TrimCondition.label` with the heading and turn rate read in ``frame`` (the inverse
    of :func:`condition_in_frame`'s map: ENU heading pi/2 - heading, ENU turn rate -rate)."""
    if frame != "ENU":
        return cond.label
    return replace(cond, heading=math.pi / 2 - cond.heading, turn_rate=-cond.turn_rate).label


def json_text(rec: dict[str, Any]) -> str:
    """JSON with one top-level key per line and one matrix row per line."""
    parts = []
    for k, v in rec.items():
        if isinstance(v, list) and v and isinstance(v[0], list):
            body = "[\n" + ",\n".join("    " + json.dumps(row) for row in v) + "\n  ]"
        else:
            body = json.dumps(v)
        parts.append(f"  {json.dumps(k)}: {body}")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def trim_record(op: OperatingPoint, frame: str) -> dict[str, Any]:
    """``{at, frame, states, inputs (wrench and rotor speeds), residual, nfev}``, in ``frame``."""
    x = state_in_frame(op.x, Frame(frame))
    w = op.wrench.copy()
    w[1:4] = body_vectors(w[1:4], Frame(frame))
    return {"at": condition_label(op.condition, frame), "frame": frame,
            "states": dict(zip(STATE_NAMES, map(float, x))),
            "inputs": dict(zip(WRENCH_NAMES, map(float, w))) | op.omega_dict(),
            "residual": op.residual, "nfev": op.nfev}


def format_trim(op: OperatingPoint, frame: str, fmt: str = "text") -> str:
    """An operating point as ``"text"`` (one value per line) or ``"json"`` (:func:`trim_record`)."""
    rec = trim_record(op, frame)
    if fmt == "json":
        return json_text(rec)
    lines = [f"trim: {rec['at']} [{frame}], residual {op.residual:.3g} ({op.nfev} evaluations)"]
    lines += [f"  {k:8s} {v: .10g}" for k, v in rec["states"].items()]
    lines += [f"  {k:8s} {v: .10g}" for k, v in rec["inputs"].items()]
    return "\n".join(lines) + "\n"


def linear_record(lm: LinearModel, op: OperatingPoint, frame: str, form: str, inputs: str,
                  motor_lag: float | None = None, validity: ValidityReport | None = None) -> dict[str, Any]:
    """The JSON contract of ``quadsim linearize --format json``.

    Keys ``states, inputs, outputs, A, B, C, D, trim, residual, at, frame, form, input_kind,
    motor_lag, units`` and, with ``validity``, ``validity`` (tolerance, horizon [s], limits).
    """
    rec = {"states": list(lm.state_names), "inputs": list(lm.input_names), "outputs": list(lm.output_names),
           "A": lm.A.tolist(), "B": lm.B.tolist(), "C": lm.C.tolist(), "D": lm.D.tolist(),
           "trim": {"states": dict(zip(lm.state_names, map(float, lm.x0))),
                    "inputs": dict(zip(lm.input_names, map(float, lm.u0)))},
           "residual": op.residual, "at": condition_label(op.condition, frame), "frame": frame, "form": form,
           "input_kind": inputs, "motor_lag": motor_lag,
           "units": {"states": list(lm.state_units), "inputs": list(lm.input_units)}}
    if validity is not None:
        rec["validity"] = {"tolerance": validity.tolerance, "horizon_s": validity.horizon,
                           "limits": validity.limits()}
    return rec


def _matrix_tex(M) -> str:
    rows = [" & ".join("0" if v == 0 else f"{v:.6g}".replace("e", r"\mathrm{e}") for v in row) for row in M]
    return r"\begin{bmatrix}" + r" \\ ".join(rows) + r"\end{bmatrix}"


def _table(M, rows, cols) -> str:
    w = max(11, *(len(c) + 2 for c in cols))
    head = " " * 12 + "".join(f"{c:>{w}}" for c in cols)
    body = [f"{r:>11} " + "".join(f"{v:>{w}.4g}" if v else f"{'0':>{w}}" for v in row) for r, row in zip(rows, M)]
    return "\n".join([head, *body])


def format_linear_model(lm: LinearModel, op: OperatingPoint, frame: str, form: str, inputs: str,
                        motor_lag: float | None = None, validity: ValidityReport | None = None,
                        fmt: str = "text") -> str:
    """A linear model as ``"text"`` (A, B tables, structure, eigenvalues, validity), ``"json"``
    (:func:`linear_record`), ``"latex"`` or ``"markdown"`` (A and B as bmatrix).

    ``form`` (``euler``/``quaternion``), ``inputs`` (``virtual``/``rotor``) and ``motor_lag`` [s]
    are the settings ``lm`` was made with; they label the output.
    """
    rec = linear_record(lm, op, frame, form, inputs, motor_lag, validity)
    if fmt == "json":
        return json_text(rec)
    if fmt in ("latex", "markdown"):
        body = [rf"A = {_matrix_tex(lm.A)}", rf"B = {_matrix_tex(lm.B)}"]
        names = (f"states: {', '.join(lm.state_names)}; inputs: {', '.join(lm.input_names)} "
                 f"({rec['at']}, {frame}, residual {op.residual:.3g})")
        if fmt == "latex":
            return f"% {names}\n" + "\n".join(body) + "\n"
        return f"Linear model: {names}\n\n" + "\n\n".join(f"$$\n{b}\n$$" for b in body) + "\n"
    from quadsim.analysis.transfer import modes, structure

    st = structure(lm)
    lines = [f"linear model at {rec['at']} [{frame}], {form} states, {inputs} inputs"
             + (f", motor lag {motor_lag:g} s" if motor_lag else "") + f"; trim residual {op.residual:.3g}",
             "", "A =", _table(lm.A, lm.state_names, lm.state_names), "", "B =",
             _table(lm.B, lm.state_names, lm.input_names), "",
             f"controllable: {st.controllable} (dim {st.controllable_dim}/{st.n}); "
             f"observable from {', '.join(lm.output_names)}: {st.observable} (dim {st.observable_dim}/{st.n})",
             "eigenvalues: " + ", ".join(f"{m.eigenvalue.real:.4g}{m.eigenvalue.imag:+.4g}j" for m in modes(lm))]
    if validity is not None:
        lines.append(f"validity (relative error <= {validity.tolerance:g} over {validity.horizon:g} s): "
                     + ", ".join(f"{k} {v:.4g}" for k, v in validity.limits().items()))
    return "\n".join(lines) + "\n"
