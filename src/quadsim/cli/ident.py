"""``quadsim identify`` and ``quadsim validate``: argument parsing and handlers (quadsim.ident)."""

from __future__ import annotations

import math
import sys
import time
import warnings
from pathlib import Path

from quadsim.cli import EXIT_OK, fail as _error

#: What ``quadsim identify -o OUT`` and ``quadsim validate -o OUT`` write (an existing OUT may hold
#: nothing else: the folder is replaced as one transaction, quadsim.io.outdir).
IDENTIFY_FILES = ("vehicle.toml", "identified.json", "report.md", "validation.json", "validation.md", "*.png")
VALIDATE_FILES = ("validation.json", "validation.md", "validation_*.png")


def register(subparsers) -> None:
    """Add the ``identify`` and ``validate`` subcommands."""
    p = subparsers.add_parser("identify", help="fit a vehicle model to flight logs: OUT/vehicle.toml, values, report")
    p.add_argument("logs", nargs="+", metavar="LOG", help="flight logs (Crazyflie micro-SD, PX4 ULog, CSV)")
    p.add_argument("--mass", type=float, required=True, metavar="KG", help="take-off mass [kg] (known)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--preset", default="crazyflie2", help="base preset: geometry and spins (default: crazyflie2)")
    p.add_argument("--holdout", default="", metavar="NAME,...",
                   help="flights (names or files) left out of the fit and validated on instead")
    p.add_argument("--thrust-stand", metavar="CSV", help="thrust-stand table to fit and compare")
    p.add_argument("--no-flapping", action="store_true", help="do not fit the flapping moment")
    p.add_argument("--delay-scan", action="store_true",
                   help="search the delay of the IMU behind the rotor speeds (needs a fast yaw manoeuvre)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(handler=identify_command)
    v = subparsers.add_parser("validate", help="open-loop prediction of flight logs with a vehicle model")
    v.add_argument("logs", nargs="+", metavar="LOG", help="flight logs")
    v.add_argument("--vehicle", required=True, metavar="FILE", help="vehicle.toml (quadsim identify) or a preset name")
    v.add_argument("-o", "--out", metavar="OUT", help="output folder (default: out/validate)")
    v.add_argument("--trim", type=float, default=2.0, metavar="S",
                   help="per-flight trim from the first S seconds (0: none; default 2)")
    v.add_argument("--stride", type=float, default=0.25, metavar="S", help="window spacing [s] (default 0.25)")
    v.add_argument("--horizons", default="0.1,0.2,0.5", metavar="S,...", help="horizons [s] (default 0.1,0.2,0.5)")
    v.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    v.set_defaults(handler=validate_command)


def _read(paths: list[str]):
    """Flights of ``paths`` (the flight-log readers; warnings are one line each on stderr)."""
    from quadsim.flightlog import FlightLogWarning, read_flight

    flights = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FlightLogWarning)
        for p in paths:
            flights.append(read_flight(p))
    for w in caught:
        if issubclass(w.category, FlightLogWarning):
            print(f"quadsim: warning: {w.message}", file=sys.stderr)
    return flights


def _unloadable(iv) -> str | None:
    """Why quadsim refuses the identified vehicle (the tables ``vehicle.toml`` is written from) as a
    vehicle: its ScenarioError, or None."""
    from quadsim.assemble.plant import build_params
    from quadsim.io.errors import ScenarioError
    from quadsim.io.scenario import load_scenario

    try:
        build_params(load_scenario({**iv.scenario_tables(), "input": {"hover": True},
                                    "simulation": {"duration": 0.01}}))
    except ScenarioError as exc:
        return str(exc)
    return None


def identify_command(args) -> int:
    """Handler of ``quadsim identify``."""
    from quadsim.flightlog import FlightLogError
    from quadsim.io.errors import ScenarioError

    if not 0 < args.mass < math.inf:
        return _error(f"--mass: must be a finite number > 0 kg, got {args.mass:g}")
    try:
        flights = _read(args.logs)
    except (FlightLogError, OSError) as exc:
        return _error(str(exc))
    hold = [h for h in args.holdout.split(",") if h]
    names = {Path(p).name: f for p, f in zip(args.logs, flights)} | {f.name: f for f in flights}
    unknown = [h for h in hold if Path(h).name not in names]
    if unknown:
        return _error(f"--holdout: '{unknown[0]}' is not one of the flights ({', '.join(f.name for f in flights)})")
    held = [names[Path(h).name] for h in hold]
    train = [f for f in flights if all(f is not h for h in held)]
    if not train:
        return _error("--holdout: every flight is held out; none is left to fit")
    from quadsim.ident import identify, write_vehicle
    from quadsim.ident.report import fit_figures, identification_report

    start = time.perf_counter()
    try:
        from quadsim.ident.identify import DELAYS

        iv = identify(train, args.mass, args.preset, flapping=not args.no_flapping, thrust_stand=args.thrust_stand,
                      delays=DELAYS if args.delay_scan else ())
    except ScenarioError as exc:
        return _error(f"--preset: {exc}")
    except (ValueError, OSError) as exc:
        return _error(str(exc))
    wall = time.perf_counter() - start
    from quadsim.io.outdir import OutputError, staged_output

    out = Path(args.out)
    vr = None
    rejected = None
    try:
        with staged_output(out, owns=IDENTIFY_FILES) as stage:  # previous OUT kept on any failure
            write_vehicle(iv, stage)
            rejected = _unloadable(iv)
            if rejected is not None:  # the fit and its checks are kept, not a preset quadsim refuses
                (stage / "vehicle.toml").unlink()
                held = []
            if held:
                from quadsim.ident.validate import validate

                vr = validate(held, iv)
                vr.save(stage, figures=not args.no_figures)
            if not args.no_figures:
                fit_figures(iv, train, stage)
            (stage / "report.md").write_text(identification_report(iv, vr))
    except OutputError as exc:
        return _error(exc)
    except OSError as exc:
        return _error(f"-o: cannot write {out}: {exc.strerror or exc} (nothing written; {out} left as it was)")
    if rejected is not None:
        return _error(f"the identified vehicle is not physical: {rejected}; vehicle.toml not written (the fit and "
                      f"its checks are in {out / 'identified.json'} and {out / 'report.md'}); the logs do not "
                      "excite it enough to identify it")
    print(f"identified from {', '.join(iv.flights)} in {wall:.2f} s -> {out / 'vehicle.toml'}, "
          f"{out / 'identified.json'}, {out / 'report.md'}")
    for k, e in iv.values.items():
        print(f"  {k:20s} {e.value:12.5g} +- {e.sigma:.2g} {e.unit}")
    if not iv.diagnostics["physical_checks"]["all_ok"]:
        print("quadsim: warning: some identified values fail the physical checks (see identified.json)",
              file=sys.stderr)
    if vr is not None:
        print(vr.table())
    return EXIT_OK


def validate_command(args) -> int:
    """Handler of ``quadsim validate``."""
    from quadsim.flightlog import FlightLogError
    from quadsim.io.errors import ScenarioError

    try:
        horizons = tuple(float(h) for h in args.horizons.split(",") if h)
    except ValueError:
        return _error(f"--horizons: expected numbers separated by commas, got '{args.horizons}'")
    if not horizons or not all(0 < h < math.inf for h in horizons):
        return _error("--horizons: give at least one horizon, each a finite number > 0 s")
    if not 0 < args.stride < math.inf:
        return _error(f"--stride: must be a finite number > 0 s, got {args.stride:g}")
    if not 0 <= args.trim < math.inf:
        return _error(f"--trim: must be a finite number >= 0 s, got {args.trim:g}")
    vehicle = args.vehicle
    if vehicle.endswith(".toml") and not Path(vehicle).is_file():
        return _error(f"--vehicle: no such file '{vehicle}'")
    try:
        flights = _read(args.logs)
    except (FlightLogError, OSError) as exc:
        return _error(str(exc))
    from quadsim.ident.validate import validate

    try:
        vr = validate(flights, str(Path(vehicle).resolve()) if vehicle.endswith(".toml") else vehicle,
                      horizons=horizons, stride=args.stride, trim_seconds=args.trim or None)
    except ScenarioError as exc:
        return _error(f"--vehicle: {exc}")
    except ValueError as exc:
        return _error(str(exc))
    from quadsim.io.outdir import OutputError, staged_output

    out = Path(args.out) if args.out else Path("out") / "validate"
    try:
        with staged_output(out, owns=VALIDATE_FILES) as stage:  # previous OUT kept on any failure
            vr.save(stage, figures=not args.no_figures)
    except OutputError as exc:
        return _error(exc)
    except OSError as exc:
        return _error(f"-o: cannot write {out}: {exc.strerror or exc} (nothing written; {out} left as it was)")
    print(vr.table())
    print(f"-> {out / 'validation.json'}, {out / 'validation.md'}")
    return EXIT_OK
