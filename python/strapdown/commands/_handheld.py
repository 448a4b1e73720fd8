"""The hand-held mode's command-line pieces: ``strapdown calibrate step`` (a walker's
step-length scale from a walk of known length, written as a calibration file) and the start
and step-scale options of ``strapdown track --mode handheld``."""

from __future__ import annotations

import argparse
import dataclasses
import math
import warnings
from pathlib import Path
from typing import Any

from ..recording import Recording

#: A fitted step scale outside this range is more likely a miscounted walk or a wrong
#: distance than a walker: the default model's lengths come from the cadence and a preferred
#: speed that varies about 15 % (1σ) between healthy adults.
PLAUSIBLE_SCALE = (0.6, 1.6)
#: Fewer steps than this make the scale hang on the count's ±1 step and the start and stop.
MIN_STEPS = 20

#: ``track`` options only the hand-held mode uses: (flag, argparse dest).
TRACK_FLAGS = (("--step-scale", "step_scale"), ("--start", "start"),
               ("--start-floor", "start_floor"), ("--start-latlon", "start_latlon"),
               ("--start-heading", "start_heading"), ("--declination", "declination"))
#: Of those, the ones that describe one recording's start (refused with several inputs).
ONE_WALK_FLAGS = ("--start", "--start-floor", "--start-heading")


def add_track_options(p: argparse.ArgumentParser) -> None:
    """``track``'s hand-held options: the step scale and the known start."""
    p.add_argument("--step-scale", type=float, metavar="X",
                   help="--mode handheld: factor on every level step's length (from "
                   "'strapdown calibrate step'; overrides a step calibration given with "
                   "--calibration)")
    p.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"),
                   help="--mode handheld, one FILE: start position in m (east, north) in the "
                   "output frame (default: the file's first checkpoint, else 0 0)")
    p.add_argument("--start-floor", type=int, metavar="N",
                   help="--mode handheld, one FILE: floor number at the start (default: the "
                   "file's first checkpoint's, else 0)")
    p.add_argument("--start-latlon", nargs=2, type=float, metavar=("LAT", "LON"),
                   help="--mode handheld: latitude and longitude ° at the start, for the "
                   "declination (true north) and the World Magnetic Model's field strength")
    p.add_argument("--start-heading", type=float, metavar="DEG",
                   help="--mode handheld, one FILE: known walking direction at the start, ° "
                   "counter-clockwise from east (replaces the magnetometer's reference)")
    p.add_argument("--declination", type=float, metavar="DEG",
                   help="--mode handheld: magnetic declination ° (east positive) instead of "
                   "the World Magnetic Model's at --start-latlon")


def check_track_flags(args: argparse.Namespace, several: bool) -> None:
    """Refuse the hand-held options in another mode, a step calibration file in another mode,
    one walk's start with ``several`` inputs, and values out of range (ValueError)."""
    given = [flag for flag, dest in TRACK_FLAGS if getattr(args, dest) is not None]
    if args.mode != "handheld":
        if given:
            raise ValueError(f"{given[0]} is for --mode handheld (this run: --mode "
                             f"{args.mode})")
        for f in step_calibrations(args.calibration or []):
            raise ValueError(f"--calibration {f}: a step-length calibration ('strapdown "
                             f"calibrate step') is for --mode handheld (this run: --mode "
                             f"{args.mode}), which is the only mode that counts steps")
        return
    if several:
        for flag in ONE_WALK_FLAGS:
            if flag in given:
                raise ValueError(f"{flag} is one recording's start; with several inputs run "
                                 f"'strapdown track FILE --mode handheld {flag} ...' per file")
    if args.step_scale is not None and not (math.isfinite(args.step_scale)
                                            and args.step_scale > 0):
        raise ValueError(f"--step-scale {args.step_scale:g}: expected a finite factor > 0 "
                         f"(1 = the model's length)")
    for flag, vals in (("--start", args.start), ("--start-heading", args.start_heading),
                       ("--declination", args.declination)):
        if vals is not None and not all(map(math.isfinite, vals if isinstance(vals, list)
                                            else [vals])):
            raise ValueError(f"{flag}: expected finite numbers, got {vals}")
    if args.declination is not None and abs(args.declination) > 180:
        raise ValueError(f"--declination {args.declination:g}: expected degrees within ±180")
    if args.start_latlon is not None:
        lat, lon = args.start_latlon
        if not (abs(lat) <= 90 and abs(lon) <= 180):
            raise ValueError(f"--start-latlon {lat:g} {lon:g}: expected latitude within ±90° "
                             f"and longitude within ±180° (order: LAT LON)")


def refuse_step_calibration(files: list[str], command: str) -> None:
    """ValueError for a step-length calibration among ``files`` given to ``command``, which
    counts no steps (it would be carried along without effect)."""
    for f in step_calibrations(files):
        raise ValueError(f"--calibration {f}: a step-length calibration ('strapdown calibrate "
                         f"step') is for 'strapdown track --mode handheld'; '{command}' counts "
                         f"no steps")


def step_calibrations(files: list[str]) -> list[str]:
    """Those of the calibration ``files`` that hold a step-length calibration (a file that
    cannot be read is left to :func:`strapdown.load` to report)."""
    from ..calibration import Calibration

    out = []
    for f in files:
        try:
            if "step" in Calibration.load(f).sensors:
                out.append(f)
        except (OSError, ValueError):
            continue
    return out


def settings_kw(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`strapdown.pdr.PdrSettings` fields the hand-held options give."""
    return {} if args.step_scale is None else {"step_scale": args.step_scale}


def track_kw(args: argparse.Namespace, rec: Recording) -> dict[str, Any]:
    """``start=`` and ``declination_deg=`` for ``sd.track(rec, mode="handheld")``: the
    recording's default start (its first checkpoint, else the origin at the first sample)
    with the fields the options give; nothing when none is given (unchanged behaviour)."""
    from ..pdr.inputs import _start_from

    kw: dict[str, Any] = {}
    if args.declination is not None:
        kw["declination_deg"] = args.declination
    changes: dict[str, Any] = {}
    if args.start is not None:
        changes["pos"] = tuple(args.start)
    if args.start_floor is not None:
        changes["floor"] = args.start_floor
    if args.start_latlon is not None:
        changes["lat_lon_deg"] = tuple(args.start_latlon)
    if args.start_heading is not None:
        changes["heading_deg"] = args.start_heading
    if changes:
        kw["start"] = dataclasses.replace(_start_from(rec, None), **changes)
    return kw


def scale_used(args: argparse.Namespace, rec: Recording) -> float:
    """The step scale the tracker uses: ``--step-scale``, else the recording's step
    calibration (``--calibration``), else 1."""
    cal = rec.meta.get("step_calibration")
    if args.step_scale is not None:
        return float(args.step_scale)
    return float(cal["step_scale"]) if isinstance(cal, dict) else 1.0


def report_rows(args: argparse.Namespace, rec: Recording) -> list[tuple[str, object, str]]:
    """The report's rows for the hand-held options (and the step scale actually used)."""
    cal = rec.meta.get("step_calibration")
    rows: list[tuple[str, object, str]] = [("step scale used", scale_used(args, rec), "")]
    if isinstance(cal, dict):
        rows.append(("step calibration", f"{cal['step_scale']:.4g} from "
                     f"{cal.get('walk', '?')} ({cal.get('distance_m', float('nan')):g} m)"
                     + (" — overridden by --step-scale" if args.step_scale is not None
                        else ""), ""))
    for flag, dest in TRACK_FLAGS[1:]:
        v = getattr(args, dest)
        if v is not None:
            rows.append((flag, v, "" if flag == "--start-floor" else
                         "m" if flag == "--start" else "°"))
    return rows


# ---------------------------------------------------------------- strapdown calibrate step


def check_calibrate_flags(args: argparse.Namespace) -> None:
    """``--distance`` is for ``step`` only and ``step`` needs it; the fits' own options are
    refused with ``step`` (ValueError)."""
    if args.sensor != "step":
        if args.distance is not None:
            raise ValueError(f"--distance is for 'calibrate step' (this run: calibrate "
                             f"{args.sensor})")
        return
    if args.distance is None:
        raise ValueError("calibrate step: give --distance M, the walk's length in m")
    if not (math.isfinite(args.distance) and args.distance > 0):
        raise ValueError(f"--distance {args.distance:g}: expected the walk's length, a finite "
                         f"number of m > 0")
    for flag, given in (("--method", args.method is not None), ("--g", args.g is not None),
                        ("--latitude", args.latitude is not None),
                        ("--height", args.height is not None), ("--no-acc", args.no_acc),
                        ("--plot", args.plot is not None),
                        ("--report", args.report is not None)):
        if given:
            raise ValueError(f"{flag} is not for 'calibrate step' (a walk of known length: "
                             f"FILE --distance M [-o OUT.json])")


def calibrate_step(args: argparse.Namespace) -> int:
    """``strapdown calibrate step FILE --distance M``: fit, print and write the scale."""
    from ..calibration import Calibration, CalibrationWarning
    from ..pdr import PdrSettings
    from ..pdr.track import _calibration_walk
    from ._common import check_output, load_inertial, load_options

    check_calibrate_flags(args)
    name = Path(args.file).name
    out = Path(args.output) if args.output else Path(f"{name}.step.cal.json")
    check_output(out, "calibration JSON")
    rec = load_inertial(args.file, args.format, **load_options(args))
    print(rec)
    settings = PdrSettings()
    scale, r = _calibration_walk(rec, args.distance, settings)
    steps = len(r.steps_t)
    stairs = int(r.steps_stairs.sum())
    model_m = r.distance
    notes = []
    lo, hi = PLAUSIBLE_SCALE
    if not lo <= scale <= hi:
        notes.append(f"step scale {scale:.3f} is outside the plausible {lo:g}–{hi:g}: check "
                     f"--distance ({args.distance:g} m) and that every step of the walk was "
                     f"counted ({steps})")
    if steps < MIN_STEPS:
        notes.append(f"a short walk: {steps} steps (at least {MIN_STEPS} make the scale "
                     f"independent of a step more or less)")
    print(f"steps counted: {steps}" + (f" ({stairs} on stairs, each "
                                       f"{settings.stairs_step_m:g} m)" if stairs else ""))
    print(f"distance by the default model ({settings.step_model}): {model_m:.2f} m; "
          f"given: {args.distance:g} m")
    print(f"step scale: {scale:.4f}")
    for n in notes:
        warnings.warn(f"{name}: {n}", CalibrationWarning, stacklevel=2)
    cal = Calibration.from_step_scale(scale, sensor=rec.sensor, step_model=settings.step_model,
                                      walk=name, distance_m=args.distance, steps=steps,
                                      model_distance_m=model_m, notes=notes)
    cal.save(out)
    print(f"wrote {out} (use: strapdown track FILE --mode handheld --calibration {out})")
    return 0
