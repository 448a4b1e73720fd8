"""``strapdown calibrate accel|gyro|mag FILE -o cal.json``: fit, print, judge, write, plot, and
with ``--report OUT.html`` one self-contained HTML report of the run. ``calibrate all FILE``:
the three from one session (a tumble through many attitudes with rests) into one file.
``calibrate step FILE --distance M``: a walker's step-length scale for hand-held navigation
from a walk of known length (:mod:`._handheld`)."""

from __future__ import annotations

import argparse
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ._common import add_load_options, check_output, check_plot, load_inertial, load_options
from ._handheld import calibrate_step, check_calibrate_flags


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="calibrate a sensor from a recording (JSON file)")
    p.add_argument("sensor", choices=["accel", "gyro", "mag", "all", "step"],
                   help="sensor to calibrate; 'all': accelerometer (multi-position), then "
                        "gyroscope (rests) and magnetometer (ellipsoid) on the corrected "
                        "accelerometer, from one session into one file; 'step': your step "
                        "length for 'track --mode handheld', from a walk of --distance M")
    p.add_argument("file", help="recording (any format strapdown.load reads)")
    p.add_argument("-o", "--output", help="calibration JSON to write (default: <file>.<sensor>"
                                          ".cal.json here)")
    p.add_argument("--method", help="accel: multi-position|six-side; mag: ellipsoid|min-max|"
                                    "report-2d")
    p.add_argument("--g", type=float, help="accel: reference gravity m/s² (default 9.80665)")
    p.add_argument("--latitude", type=float, help="accel: latitude ° for normal gravity")
    p.add_argument("--height", type=float, help="accel: height m (with --latitude; default 0)")
    p.add_argument("--no-acc", action="store_true", help="mag: ignore the accelerometer")
    p.add_argument("--distance", type=float, metavar="M",
                   help="step: the walk's length in m (measured along the path walked)")
    p.add_argument("--plot", metavar="PNG", help="plot to write (default: <output>.png)")
    p.add_argument("--report", metavar="HTML", help="also write a self-contained HTML report: "
                   "the recording, the settings, the fitted parameters with their "
                   "uncertainties, the quality figures and verdict, the plot and every warning")
    add_load_options(p)
    p.set_defaults(func=run)


def _fmt(v) -> str:
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):  # text, e.g. min-max's "hard iron only: no soft-iron…"
        return "; ".join(map(str, v)) if isinstance(v, list | tuple) else str(v)
    if a.ndim == 0:
        return f"{float(a):.6g}"
    return np.array2string(a, precision=5, suppress_small=True, separator=", ").replace(
        "\n", "\n" + " " * 20)


#: Units of the fits' settings (keyword arguments), for the report.
_SETTING_UNITS = {"g": "m/s²", "latitude_deg": "°", "height_m": "m", "min_rest_s": "s",
                  "field_range": "µT"}
#: Arguments of the fit functions that are data, not settings.
_DATA_ARGS = {"acc", "gyr", "mag", "t", "rate"}
#: Units as the calibration results spell them -> as the report shows them.
_UNIT_TEXT = {"m/s^2": "m/s²", "uT": "µT", "deg": "°", "1": ""}
#: Quality entries the report shows elsewhere (as parameters, their uncertainty, notes).
_SHOWN = {"notes", "allan", "bias_standard_error_rad_s", "hard_iron_std_uT",
          "field_strength_uT", "dip_deg"}
#: Units of the quality figures, by the suffix of their name.
_QUALITY_UNITS = (("_deg_sqrt_h", "°/√h"), ("_deg_h", "°/h"), ("_rad_s", "rad/s"),
                  ("_m_s2", "m/s²"), ("_uT", "µT"), ("_deg", "°"))


def run(args: argparse.Namespace) -> int:
    from ..report import run_with_report

    check_calibrate_flags(args)
    _refuse_other_fits_options(args)
    if args.sensor == "step":
        return calibrate_step(args)
    if args.sensor == "all":
        return _calibrate_all(args)
    return run_with_report(args.report,
                           f"strapdown calibrate {args.sensor}: {Path(args.file).name}",
                           lambda rep: _calibrate(args, rep))


#: The fits' own options and the sensors they are for ('all' runs every fit).
_FIT_OPTIONS = (("--method", "method", ("accel", "mag")), ("--g", "g", ("accel",)),
                ("--latitude", "latitude", ("accel",)), ("--height", "height", ("accel",)),
                ("--no-acc", "no_acc", ("mag",)))


def _refuse_other_fits_options(args: argparse.Namespace) -> None:
    """ValueError for a fit's option given to another sensor's fit, and for --height without
    --latitude: each would be ignored without a word ('step' checks its own)."""
    if args.sensor == "step":
        return
    for flag, name, sensors in _FIT_OPTIONS:
        if (args.sensor != "all" and getattr(args, name) not in (None, False)
                and args.sensor not in sensors):
            raise ValueError(f"{flag} is for 'calibrate {' / '.join(sensors)}' (this run: "
                             f"calibrate {args.sensor})")
    if args.latitude is not None and not (-90.0 <= args.latitude <= 90.0):
        raise ValueError(f"--latitude {args.latitude:g}: expected a latitude within -90..90°")
    if args.height is not None and args.latitude is None:
        raise ValueError("--height needs --latitude (normal gravity at a latitude and height); "
                         "or give the local gravity with --g")


#: ``calibrate all``: the order of the fits (each later one reads the sensors the earlier ones
#: corrected) and each one's file suffix.
_ALL = (("accel", "acc"), ("gyro", "gyr"), ("mag", "mag"))


def _calibrate_all(args: argparse.Namespace) -> int:
    """``calibrate all``: each sensor's fit as ``calibrate SENSOR`` runs it, on the readings the
    previous fits corrected, written as one calibration file. A refused fit is reported and
    left out (exit status 1); the others are still written."""
    import tempfile

    from strapdown.calibration import Calibration

    if args.report:
        raise ValueError("--report: one report per sensor; run 'strapdown calibrate SENSOR FILE "
                         "--report OUT.html' for the one you want")
    if args.method or args.plot:
        raise ValueError(f"{'--method' if args.method else '--plot'} names one sensor's fit; "
                         f"with 'all' each sensor uses its default (plots: "
                         f"<output>.<sensor>.png)")
    name = Path(args.file).name
    out = Path(args.output) if args.output else Path(f"{name}.cal.json")
    check_output(out, "calibration JSON")
    has_mag = load_inertial(args.file, args.format, **load_options(args)).mag is not None
    done: list[Path] = []
    refused: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for sensor, key in _ALL:
            if key == "mag" and not has_mag:
                print("== mag: skipped, the recording has no magnetometer")
                continue
            print(f"== {sensor}")
            ns = argparse.Namespace(**vars(args))
            ns.sensor, ns.report, ns.part_of = sensor, None, out
            ns.output = str(Path(tmp) / f"{key}.cal.json")
            ns.plot = str(out.with_name(f"{out.name.removesuffix('.json')}.{key}.png"))
            ns.calibration = [*(args.calibration or []), *map(str, done)]
            if _calibrate(ns, None) == 0:
                done.append(Path(ns.output))
            else:
                refused.append(sensor)
        if not done:
            print("nothing calibrated: every fit was refused")
            return 1
        cal = Calibration.combine([Calibration.load(f) for f in done])
        cal.save(out)
    print(f"wrote {out}: {', '.join(cal.sensors)}"
          + (f" (refused: {', '.join(refused)})" if refused else ""))
    return 1 if refused else 0


def _settings_rows(fit, used: dict) -> list[tuple[str, object, str]]:
    """Every keyword setting of ``fit``: the value this run passed, else the default."""
    rows = []
    for p in inspect.signature(fit).parameters.values():
        if p.kind is p.KEYWORD_ONLY and p.name not in _DATA_ARGS:
            v = used.get(p.name, p.default)
            rows.append((p.name, "default (the value used: Fitted parameters)"
                         if v is None and p.name == "g" else v,
                         _SETTING_UNITS.get(p.name, "")))
    return rows


def _axis_rows(name: str, value, unit: str) -> list[tuple[str, object, str]]:
    """One row per axis for a 3-vector, one row for anything else (text and flags as they
    are)."""
    if isinstance(value, bool | np.bool_ | str):
        return [(name, value, unit)]
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        return [(name, "; ".join(map(str, value)) if isinstance(value, list | tuple)
                 else str(value), unit)]
    if a.shape == (3,):
        return [(f"{name} {ax}", float(x), unit) for ax, x in zip("xyz", a, strict=True)]
    return [(name, float(a) if a.ndim == 0 else value, unit)]


def _report_fit(rep, res, cal, verdict: str, out: Path, plot: Path | None, draw,
                notes: list[str]) -> None:
    """The report's sections for a fit: parameters (matrices as tables) with their
    uncertainties, quality figures and verdict, the fit's and the command's ``notes``, the
    plot."""
    s = rep.section("Fitted parameters")
    rows: list[tuple[str, object, str]] = [("method", res.method, "")]
    matrices = []
    for k, (v, unit) in res.parameters().items():
        unit = _UNIT_TEXT.get(unit, unit)
        a = np.asarray(v) if not isinstance(v, str) else None
        if a is not None and a.shape == (3, 3):
            matrices.append((k, a, unit))
        else:
            rows += _axis_rows(k, v, unit)
    if hasattr(res, "bias_std"):  # gyroscope: the mean's standard error
        rows += _axis_rows("bias standard error", res.bias_std, "rad/s")
    if getattr(res, "hard_iron_std", None) is not None:
        rows.append(("hard_iron 1σ (largest axis)", res.hard_iron_std, "µT"))
    s.values(rows)
    for k, a, unit in matrices:
        s.table(["row", "x", "y", "z"], [[ax, *map(float, r)] for ax, r in
                                         zip("xyz", a, strict=True)],
                caption=f"{k}" + (f" ({unit})" if unit else ""))
    if hasattr(res, "hard_iron_std") and res.hard_iron_std is None:
        s.note(f"{res.method}: no uncertainty of the hard iron (only the ellipsoid fit "
               "gives one, from its covariance).")
    if hasattr(res, "residual_rms") and hasattr(res, "poses"):
        s.note("The accelerometer fit gives no parameter covariance: its uncertainty shows in "
               "the residual RMS of |corrected| − g over the static poses (Quality).")
    q = rep.section("Quality")
    qrows: list[tuple[str, object, str]] = []
    for k, v in res.quality.items():
        if k in _SHOWN or v is None:
            continue
        unit = next((u for suf, u in _QUALITY_UNITS if k.endswith(suf)), "")
        qrows += _axis_rows(k, v, unit)
    allan = cal.sensors.get("gyr", {}).get("quality", {}).get("allan")
    if allan:
        qrows += _axis_rows("angle random walk", allan["arw_deg_sqrt_h"], "°/√h")
        qrows += _axis_rows("bias instability", allan["bias_instability_deg_h"], "°/h")
    qrows += [("verdict", verdict, ""), ("calibration JSON written", str(out), "")]
    q.values(qrows)
    for n in [*res.notes, *notes]:
        q.note(n)
    if plot is None and hasattr(res, "bias_std") and not notes:
        q.note("No Allan deviation plot: it needs the whole recording at rest (method "
               "'static mean') and more than 1000 samples.")
    if plot is not None:
        png = plot.read_bytes() if plot.suffix.lower() == ".png" else _png(draw)
        rep.section("Plot").figure(png, f"{plot.name}: {_PLOT_CAPTION[res.__class__.__name__]}")


def _png(draw) -> bytes:
    """PNG bytes of ``draw(path)`` (the plot functions write to a path; the report needs PNG
    even when ``--plot`` names an SVG or PDF)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return Path(draw(Path(d) / "plot.png")).read_bytes()


_PLOT_CAPTION = {
    "AccelCalibration": "norm of each static pose before and after calibration against g",
    "GyroCalibration": "Allan deviation of each axis with the fitted noise lines",
    "MagCalibration": "raw and corrected samples (µT) and the coverage of the corrected "
                      "directions"}


def _calibrate(args: argparse.Namespace, rep) -> int:
    import strapdown as sd
    from strapdown.calibration import Calibration, gyro_noise
    from strapdown.calibration.plot import plot_accelerometer, plot_magnetometer

    from ..report import recording_rows

    name = Path(args.file).name
    out = Path(args.output) if args.output else Path(f"{name}.{args.sensor}.cal.json")
    plot: Path | None  # None: no plot is drawn
    plot = Path(args.plot) if args.plot else out.with_suffix(".png")
    check_output(out, "calibration JSON")
    check_plot(plot)
    rec = load_inertial(args.file, args.format, **load_options(args))
    if args.sensor == "mag" and rec.mag is None:
        raise ValueError(f"{args.file} has no magnetometer data")
    print(rec)
    if rep is not None:
        rep.section("Recording").values(recording_rows(rec, args.file))
    fits: dict[str, tuple[Callable[..., Any], tuple[Any, ...], dict[str, Any]]] = {
        "accel": (sd.calibrate_accelerometer, (rec.acc, rec.t),
                  dict(gyr=rec.gyr, method=args.method or "multi-position", g=args.g,
                       latitude_deg=args.latitude,
                       height_m=0.0 if args.height is None else args.height)),
        "gyro": (sd.calibrate_gyroscope, (rec.gyr, rec.t), dict(acc=rec.acc)),
        "mag": (sd.calibrate_magnetometer, (rec.mag, None if args.no_acc else rec.acc),
                dict(method=args.method or "ellipsoid"))}
    fit, data, kw = fits[args.sensor]
    if rep is not None:
        extra = [("accelerometer", "ignored (--no-acc)" if args.no_acc else "used", "")] if (
            args.sensor == "mag") else []
        rep.section("Settings").values([("sensor", args.sensor, "")] + extra
                                       + _settings_rows(fit, kw))
    draw = None
    extra_notes: list[str] = []
    try:
        res = fit(*data, **kw)
        if args.sensor == "accel":
            cal = Calibration.from_results(sensor=rec.sensor, acc=res)
            good = res.residual_rms < 0.01 * res.g
            verdict = "good" if good else "poor: large residual, some poses may have moved"

            def draw(path):
                return plot_accelerometer(res, path, title=name)
        elif args.sensor == "gyro":
            cal = Calibration.from_results(sensor=rec.sensor, gyr=res)
            verdict = f"{res.method}, {res.rest_fraction:.0%} of the recording at rest"
            noise = None
            if res.method == "static mean" and len(rec) > 1000:
                try:
                    noise = gyro_noise(rec.gyr, rec.rate)
                except sd.CalibrationError as e:
                    # The bias stands without the noise figures: say why they are missing.
                    extra_notes.append(f"no Allan deviation: {e}")
                    print(f"  note: {extra_notes[-1]}")
            if noise is not None:

                def draw(path):
                    return noise.plot(path, title=f"{name}: Allan deviation")
                cal.sensors["gyr"]["quality"]["allan"] = {
                    "arw_deg_sqrt_h": noise.arw_deg_sqrt_h.tolist(),
                    "bias_instability_deg_h": noise.bias_instability_deg_h.tolist(),
                    "noise_settings": noise.noise_settings()}
                print(f"Allan deviation: ARW {_fmt(noise.arw_deg_sqrt_h)} °/√h, bias "
                      f"instability {_fmt(noise.bias_instability_deg_h)} °/h")
            else:
                if args.plot and getattr(args, "part_of", None) is None:
                    # asked for by name: say why there is none rather than skip it silently
                    extra_notes.append(f"no plot written to {args.plot}: the Allan deviation "
                                       f"plot needs the whole recording at rest (method "
                                       f"'static mean') and more than 1000 samples; this fit "
                                       f"used {res.method}")
                    print(f"  note: {extra_notes[-1]}")
                plot = None
        else:
            cal = Calibration.from_results(sensor=rec.sensor, mag=res)
            verdict = ("valid in every attitude" if res.valid_3d else
                       "valid for LEVEL motion only" if res.level_only else
                       "NOT valid in 3-D (see notes)")

            def draw(path):
                return plot_magnetometer(rec.mag, res, path, title=name)
        if draw is not None:
            draw(plot)
    except sd.CalibrationError as e:
        print(f"strapdown calibrate {args.sensor}: refused: {e}")
        if rep is not None:
            rep.section("Refused").warning(f"the data cannot support this calibration: {e}")
        return 1
    print(f"method: {res.method}")
    for k, (v, unit) in res.parameters().items():
        print(f"  {k:<16}  {_fmt(v)} {unit}")
    q = res.quality
    shown = [f"{k} {v if isinstance(v, bool | str) else _fmt(v)}" for k, v in q.items()
             if k not in ("notes", "allan") and v is not None]
    print("quality: " + ", ".join(shown))
    for n in res.notes:
        print(f"  note: {n}")
    print(f"verdict: {verdict}")
    cal.save(out)
    part_of = getattr(args, "part_of", None)
    print(f"wrote {out}" if part_of is None else f"(goes into {part_of})")
    if plot is not None:
        print(f"wrote {plot}")
    if rep is not None:
        _report_fit(rep, res, cal, verdict, out, plot, draw, extra_notes)
    return 0
