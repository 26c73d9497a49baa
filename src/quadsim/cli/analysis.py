"""``quadsim equations | trim | linearize``: the analysis layer on the command line.

Units on the command line are SI except where the flag says otherwise (``--yaw-deg``,
``--heading-deg``). ``--at``: ``hover``, ``forward:SPEED`` [m/s], ``climb:RATE`` [m/s, up],
``turn:RATE`` [rad/s, clockwise from above in NED; counter-clockwise in ENU, where yaw is
measured from east toward north]; yaw, heading and turn rate are read in the scenario's frame
(:func:`quadsim.analysis.summary.condition_in_frame`).
"""

from __future__ import annotations

import argparse
import math
import sys

from quadsim.cli import EXIT_OK, InputError, fail


def _add_source(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="a scenario TOML file or a built-in name")
    p.add_argument("--vehicle", metavar="PRESET", help="use a vehicle preset instead of a scenario "
                   "(crazyflie2, crazyflie21, f450, os4, hexacopter, octocopter, or a preset file NAME.toml)")
    p.add_argument("--frame", choices=("NED", "ENU"), help="axes with --vehicle (default NED; a scenario "
                   "uses its simulation.frame)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set vehicle.linear_drag=[0.2,0.2,0.3] (repeatable)")


def _add_condition(p: argparse.ArgumentParser) -> None:
    p.add_argument("--at", default="hover", metavar="COND",
                   help="hover | forward:SPEED (m/s) | climb:RATE (m/s, up) | turn:RATE (rad/s)")
    p.add_argument("--speed", type=float, default=0.0, help="horizontal speed of a turn [m/s]")
    p.add_argument("--heading-deg", type=float, default=0.0, help="direction of travel [deg]")
    p.add_argument("--yaw-deg", type=float, default=None, help="yaw [deg] (default: the heading when moving, else 0)")
    p.add_argument("--omega-max", type=float, default=None,
                   help="largest rotor speed [rad/s]; refuse trims beyond (default: the scenario's "
                        "actuators.rotor_speed_max, else the vehicle's default limit)")
    p.add_argument("--omega-min", type=float, default=0.0, help="smallest rotor speed [rad/s]")


def register(subparsers) -> None:
    """Add ``equations``, ``trim`` and ``linearize``."""
    eq = subparsers.add_parser("equations", help="print the derived equations of motion",
                               description="Print the equations of motion derived symbolically (model-spec 2-5).")
    _add_source(eq)
    eq.add_argument("--form", choices=("euler", "quaternion"), default="euler")
    eq.add_argument("--format", choices=("latex", "markdown", "text"), default="text")
    eq.add_argument("--numbers", action="store_true", help="substitute the vehicle's values")
    eq.add_argument("-o", "--out", help="write to this file instead of stdout")
    eq.set_defaults(handler=_guard(equations_command))

    tr = subparsers.add_parser("trim", help="solve for a steady operating point",
                               description="Trim: hover, forward flight, climb or coordinated turn.")
    _add_source(tr)
    _add_condition(tr)
    tr.add_argument("--format", choices=("text", "json"), default="text")
    tr.add_argument("-o", "--out", help="write to this file instead of stdout")
    tr.set_defaults(handler=_guard(trim_command))

    li = subparsers.add_parser("linearize", help="linear model at a trim (A, B, C, D)",
                               description="Linearize the nonlinear model at a trim (model-spec 7).")
    _add_source(li)
    _add_condition(li)
    li.add_argument("--inputs", choices=("virtual", "rotor"), default="virtual")
    li.add_argument("--form", choices=("euler", "quaternion"), default="euler",
                    help="Euler states or the quaternion error state")
    li.add_argument("--motor-lag", type=float, default=None, metavar="TAU", help="motor time constant [s]")
    li.add_argument("--outputs", default=None, help="comma-separated state names measured (default: all)")
    li.add_argument("--format", choices=("text", "json", "latex", "markdown"), default="text")
    li.add_argument("--validate", action="store_true", help="measure the validity limits against the nonlinear model")
    li.add_argument("--plots", metavar="DIR", help="write Bode and step-response PNGs to DIR")
    li.add_argument("-o", "--out", help="write to this file instead of stdout")
    li.set_defaults(handler=_guard(linearize_command))


# ----------------------------------------------------------------------------------------------
# Shared steps

def _load(args, required: bool = True):
    """(scenario or None, params or None, frame name) from SCENARIO or --vehicle PRESET."""
    from quadsim.assemble.plant import build_params
    from quadsim.io.scenario import load_scenario

    if args.scenario and args.vehicle:
        raise InputError("--vehicle", "give either SCENARIO or --vehicle PRESET, not both")
    if args.scenario:
        if args.frame:
            raise InputError("--frame", "only with --vehicle (a scenario sets simulation.frame)")
        scenario = load_scenario(args.scenario, args.overrides)
    elif args.vehicle:
        data = {"vehicle": {"preset": args.vehicle}, "input": {"hover": True},
                "simulation": {"duration": 1.0, "frame": args.frame or "NED"}}
        scenario = load_scenario(data, args.overrides)
    elif required:
        raise InputError("scenario", "missing: give SCENARIO (a TOML file or built-in name) or --vehicle PRESET")
    else:
        return None, None, "NED"
    return scenario, build_params(scenario), scenario.simulation.frame


def _maneuver(text: str):
    """``--at`` as (Maneuver, its number): ``hover``, ``forward:SPEED``, ``climb:RATE``, ``turn:RATE``."""
    from quadsim.analysis.trim import Maneuver

    text = text.strip()
    kind, _, value = text.partition(":")
    try:
        maneuver = Maneuver(kind)
    except ValueError:
        raise InputError("--at", f"unknown condition '{kind}' (valid: hover, forward:SPEED, climb:RATE, "
                                 "turn:RATE)") from None
    if maneuver is Maneuver.HOVER:
        if value:
            raise InputError("--at", "hover takes no value")
        return maneuver, 0.0
    try:
        number = float(value)
    except ValueError:
        raise InputError("--at", f"{kind} needs a number, e.g. {kind}:2.0, got '{text}'") from None
    if not math.isfinite(number):
        raise InputError("--at", f"must be finite, got '{value}'")
    return maneuver, number


#: The option that carries each key a TrimError names.
_TRIM_KEYS = {"speed": "--at", "climb_rate": "--at", "turn_rate": "--at", "hover": "--at",
              "omega_max": "--omega-max", "omega_min": "--omega-min", "heading": "--heading-deg",
              "yaw": "--yaw-deg"}


def _check_unused_options(args, maneuver) -> None:
    """Refuse an option the condition has no use for, rather than ignore it."""
    from quadsim.analysis.trim import Maneuver

    if maneuver is Maneuver.TURN and args.yaw_deg is not None:
        raise InputError("--yaw-deg", "a coordinated turn solves for its yaw (zero sideslip): leave --yaw-deg out")
    if maneuver is not Maneuver.TURN and args.speed:
        raise InputError("--speed", "only for --at turn:RATE (forward:SPEED carries its own speed), "
                                    f"got {args.speed:g} m/s")
    if maneuver in (Maneuver.HOVER, Maneuver.CLIMB) and args.heading_deg:
        raise InputError("--heading-deg", f"only for forward flight and turns ({maneuver.value} has no horizontal "
                                          f"track; its nose is --yaw-deg), got {args.heading_deg:g} deg")


def _rotor_speed_max(scenario, params) -> float:
    """The trim's largest rotor speed without ``--omega-max`` [rad/s]: the scenario's
    ``actuators.rotor_speed_max``, else the closed loop's default for the vehicle (the preset's
    figure, else twice the hover speed: :func:`quadsim.io.control_spec.default_rotor_speed_max`)."""
    from quadsim.io.control_spec import default_rotor_speed_max

    act = scenario.actuators
    if act is not None and act.rotor_speed_max is not None:
        return float(act.rotor_speed_max)
    hover = math.sqrt(params.hover_thrust / float(sum(params.rotors.k_F)))
    return default_rotor_speed_max(scenario.vehicle.preset, hover)


def _solve_trim(args, scenario, params, frame):
    from quadsim.analysis.summary import condition_in_frame, condition_label
    from quadsim.analysis.trim import TrimError, trim

    if args.omega_max is not None and not args.omega_max > 0:
        raise InputError("--omega-max", f"must be > 0 rad/s, got {args.omega_max:g}")
    if not 0 <= args.omega_min < math.inf:
        raise InputError("--omega-min", f"must be a finite number >= 0 rad/s, got {args.omega_min:g}")
    if not 0 <= args.speed < math.inf:
        raise InputError("--speed", f"must be a finite number >= 0 m/s, got {args.speed:g}")
    maneuver, number = _maneuver(args.at)
    _check_unused_options(args, maneuver)
    cond = condition_in_frame(maneuver, number, frame, speed=args.speed, heading_deg=args.heading_deg,
                              yaw_deg=args.yaw_deg)
    try:
        # without --omega-max the vehicle's own limit: a trim its rotors cannot hold is refused
        omega_max = args.omega_max if args.omega_max is not None else _rotor_speed_max(scenario, params)
        return trim(params, cond, omega_max=omega_max, omega_min=args.omega_min)
    except TrimError as exc:
        # the reason names the condition in NED; the user gave it in ``frame``
        reason = exc.reason.replace(cond.label, condition_label(cond, frame))
        if exc.key == "omega_max" and args.omega_max is None:  # the vehicle's limit, not an option given
            raise InputError("--at", f"{reason}, the vehicle's rotor speed limit (actuators.rotor_speed_max or "
                                     "its default; --omega-max sets another)") from None
        raise InputError(_TRIM_KEYS.get(exc.key, exc.key), reason) from None


def _emit(text: str, out: str | None) -> None:
    if out:  # atomically, holding the file's lock (quadsim.io.outdir)
        from quadsim.io.outdir import write_file

        write_file(out, text, key="-o")
    else:
        sys.stdout.write(text)


def _check_out(args) -> None:
    """Refuse a bad ``-o`` (and ``--plots``) before the work, not after it."""
    from quadsim.io.outdir import check_file, check_folder

    if getattr(args, "out", None):
        check_file(args.out, "-o")
    if getattr(args, "plots", None):
        check_folder(args.plots, "--plots")


def _guard(fn):
    """``fn(args) -> int`` with bad input (option, scenario key, ``-o`` file) as one error line, exit 2."""
    def run(args) -> int:
        from quadsim.io.errors import ScenarioError
        from quadsim.io.outdir import OutputError

        try:
            _check_out(args)
            return fn(args)
        except (InputError, ScenarioError, OutputError) as exc:
            return fail(exc)
        except OSError as exc:
            return fail(f"-o: {exc.strerror or exc}")

    run.__name__, run.__doc__ = fn.__name__, fn.__doc__
    return run


# ----------------------------------------------------------------------------------------------
# Handlers

def equations_command(args) -> int:
    """``quadsim equations [SCENARIO | --vehicle PRESET] [--form F] [--format F] [--numbers] [-o FILE]``."""
    from quadsim.analysis.equations import format_equations

    _, params, _ = _load(args, required=False)
    if args.numbers and params is None:
        raise InputError("--numbers", "needs a vehicle: give SCENARIO or --vehicle PRESET")
    _emit(format_equations(args.form, args.format, params, numbers=args.numbers), args.out)
    return EXIT_OK


def trim_command(args) -> int:
    """``quadsim trim SCENARIO | --vehicle PRESET [--at COND ...] [--format text|json] [-o FILE]``."""
    from quadsim.analysis.summary import format_trim

    scenario, params, frame = _load(args)
    op = _solve_trim(args, scenario, params, frame)
    _emit(format_trim(op, frame, args.format), args.out)
    return EXIT_OK


def linearize_command(args) -> int:
    """``quadsim linearize SCENARIO | --vehicle PRESET [--at COND ...] [--inputs ...] [--form ...] ...``."""
    from quadsim.analysis.linearize import linearize
    from quadsim.analysis.summary import format_linear_model

    scenario, params, frame = _load(args)
    if args.motor_lag is not None and not args.motor_lag > 0:
        raise InputError("--motor-lag", f"must be > 0 s, got {args.motor_lag:g}")
    op = _solve_trim(args, scenario, params, frame)
    lm = linearize(params, op, inputs=args.inputs, form=args.form, motor_lag=args.motor_lag, frame=frame)
    if args.outputs:
        names = tuple(n.strip() for n in args.outputs.split(",") if n.strip())
        try:
            lm = lm.with_outputs(names)
        except KeyError as exc:
            raise InputError("--outputs", exc.args[0]) from None
    validity = None
    if args.validate:
        from quadsim.analysis.validate import validity_limits

        validity = validity_limits(params, op)
    if args.plots:
        from pathlib import Path

        from quadsim.analysis.plots import write_standard_plots

        write_standard_plots(lm, Path(args.plots))  # into DIR beside what is there (checked by _check_out)
    _emit(format_linear_model(lm, op, frame, args.form, args.inputs, args.motor_lag, validity, args.format),
          args.out)
    return EXIT_OK
