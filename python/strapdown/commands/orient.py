"""``strapdown orient FILE``: orientation of a recording, as CSV (and a plot)."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..orientation_eval import remove_heading_offset
from ._common import add_load_options, check_output, check_plot, load_inertial, load_options
from ._handheld import refuse_step_calibration


def register(sub: argparse._SubParsersAction) -> None:
    from ..orientation import METHODS

    p = sub.add_parser("orient", help="estimate orientation of a recording")
    p.add_argument("file", help="recording (any format strapdown.load reads)")
    p.add_argument("--method", default="mekf", choices=sorted(METHODS),
                   help="orientation method (default: mekf, the error-state Kalman filter)")
    p.add_argument("--offline", action="store_true",
                   help="mekf only: forward-backward smoother over the whole recording")
    p.add_argument("--gyro", choices=("calibrated", "raw"),
                   help="mekf: whether the gyroscope's offset was removed before (phones, "
                   "commercial IMUs, a strapdown calibration) or is raw (hobby boards); sets "
                   "the bias prior (default: what the file says, else calibrated)")
    p.add_argument("-o", "--output", help="CSV to write (default: <file>.orient.csv here)")
    p.add_argument("--plot", nargs="?", const="", metavar="PNG",
                   help="also write a plot of roll/pitch/yaw (with the rest and "
                   "magnetic-disturbance flags shaded; default name <file>.orient.png)")
    p.add_argument("--report", metavar="HTML", help="also write a self-contained HTML report: "
                   "the recording, the settings, the results, the plot and every warning")
    add_load_options(p)
    p.set_defaults(func=run)


class _MekfOut(NamedTuple):
    """The per-sample outputs only the ``"mekf"`` method gives (all set together)."""

    gyro_bias: np.ndarray
    sigma: np.ndarray
    rest: np.ndarray
    mag_disturbed: np.ndarray
    skipped: np.ndarray


def _mekf_out(ori: Any) -> _MekfOut | None:
    o = ori
    if (o.gyro_bias is None or o.sigma is None or o.rest is None or o.mag_disturbed is None
            or o.skipped is None):
        return None
    return _MekfOut(o.gyro_bias, o.sigma, o.rest, o.mag_disturbed, o.skipped)


def run(args: argparse.Namespace) -> int:
    from ..report import run_with_report

    return run_with_report(args.report, f"strapdown orient: {Path(args.file).name}",
                           lambda rep: _orient(args, rep))


def _orient(args: argparse.Namespace, rep) -> int:
    import strapdown as sd

    from ..plots import plot_orientation
    from ..report import figure_png, recording_rows, settings_rows

    if args.offline and args.method != "mekf":
        raise ValueError(f"--offline is only available with --method mekf, not {args.method}")
    if args.gyro and args.method != "mekf":
        # only the mekf has a gyro-bias prior for it to set: ignoring it would mislead
        raise ValueError(f"--gyro is only available with --method mekf, not {args.method}")
    out = Path(args.output) if args.output else Path(Path(args.file).name).with_suffix(
        ".orient.csv")
    check_output(out, "orientation CSV")
    if args.plot == "":  # --plot without a name, as for track
        args.plot = str(Path(Path(args.file).name).with_suffix(".orient.png"))
    if args.plot:
        check_plot(args.plot)
    refuse_step_calibration(args.calibration or [], "strapdown orient")
    rec = load_inertial(args.file, args.format, **load_options(args))
    if args.gyro:
        rec.meta["gyr_calibrated"] = args.gyro == "calibrated"
    print(rec)
    ori = sd.estimate_orientation(rec, method=args.method, offline=args.offline)
    mk = _mekf_out(ori)
    if rep is not None:
        rep.section("Recording").values(recording_rows(rec, args.file))
        rep.section("Settings").values([("method", args.method, ""),
                                        ("offline", args.offline, "")]
                                       + settings_rows(ori.settings))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sd.rotations.GimbalLockWarning)
        euler = np.degrees(ori.euler_rpy())
    header = "t (s),quat_w,quat_x,quat_y,quat_z,roll (deg),pitch (deg),yaw (deg)"
    cols = [rec.t, ori.quat_wxyz, euler]
    if mk is not None:
        header += (",bias_x (deg/s),bias_y (deg/s),bias_z (deg/s),sigma_east (deg),"
                   "sigma_north (deg),sigma_up (deg),rest,mag_disturbed,skipped")
        cols += [np.degrees(mk.gyro_bias), np.degrees(mk.sigma), mk.rest, mk.mag_disturbed,
                 mk.skipped]
    table = np.column_stack([np.asarray(c, dtype=float).reshape(len(rec), -1) for c in cols])
    np.savetxt(out, table, delimiter=",", header=header, comments="", fmt="%.9g")
    what = "quat_wxyz sensor→ENU, ZYX Euler angles"
    if mk is not None:
        what += ", gyro bias, 1σ attitude uncertainty, rest/disturbance/skip flags"
        print(f"rest {100 * mk.rest.mean():.1f}% of samples, magnetometer rejected "
              f"{100 * mk.mag_disturbed.mean():.1f}%; final gyro bias "
              f"{(np.round(np.degrees(mk.gyro_bias[-1]), 3) + 0.0).tolist()} °/s")  # no -0.0
    print(f"wrote {out}: {len(rec)} orientations ({what})")
    if rep is not None:
        rows = [("CSV written", str(out), ""), ("orientations", len(rec), "")]
        rows += [(f"final {k}", float(v), "°") for k, v in zip(("roll", "pitch", "yaw"),
                                                               euler[-1], strict=True)]
        if mk is not None:
            rows += [("rest", 100 * mk.rest.mean(), "% of samples"),
                     ("magnetometer rejected", 100 * mk.mag_disturbed.mean(), "% of samples"),
                     ("skipped samples", int(np.count_nonzero(mk.skipped)), "")]
            rows += [(f"final gyro bias {k}", float(v), "°/s") for k, v in
                     zip("xyz", np.degrees(mk.gyro_bias[-1]), strict=True)]
            rows += [(f"final 1σ attitude {k}", float(v), "°") for k, v in
                     zip(("east", "north", "up"), np.degrees(mk.sigma[-1]), strict=True)]
        rep.section("Results").values(rows)
    label = args.method + (" offline" if args.offline else "")
    errors = None
    tr = rec.truth
    if tr is not None and tr.quat_wxyz is not None:
        mask = tr.movement if tr.movement is not None else np.ones(len(rec), bool)
        q_est, why_yaw = ori.quat_wxyz, _why_align_heading(rec)
        yaw_note, yaw = "", 0.0
        if why_yaw:
            # Only heading changes can be scored: one offset removed over the scored samples.
            scored = np.asarray(mask, bool)
            if tr.quat_valid is not None:
                scored = scored & np.asarray(tr.quat_valid, bool)
            q_est, yaw = remove_heading_offset(ori.quat_wxyz, tr.quat_wxyz, scored)
            yaw_note = f"; heading offset {np.degrees(yaw):+.2f}° removed ({why_yaw})"
        s = sd.broad_scores(q_est, tr.quat_wxyz, mask, valid=tr.quat_valid)
        if s["n_scored"]:
            print(f"against the file's reference orientation ({s['n_scored']} samples "
                  f"scored{yaw_note}): total {s['total_rmse']:.2f}°, heading "
                  f"{s['heading_rmse']:.2f}°, inclination {s['inclination_rmse']:.2f}° RMSE")
        else:  # printing "nan°" would read as a result
            print("against the file's reference orientation: no sample to score (see the "
                  "warning)")
        if rep is not None and not s["n_scored"]:
            rep.section("Against the file's reference orientation").text(
                "No sample to score: the file's reference is missing, or outside its movement "
                "samples, wherever there is an estimate (see the warnings).")
        elif rep is not None:
            rep.section("Against the file's reference orientation").values(
                [("samples scored", s["n_scored"], ""), ("total RMSE", s["total_rmse"], "°"),
                 ("heading RMSE", s["heading_rmse"], "°"),
                 ("inclination RMSE", s["inclination_rmse"], "°")]).note(
                "BROAD protocol: error quaternion q_est ⊗ q_ref*, RMSE over the file's "
                "movement samples, reference gaps skipped, "
                + (f"one heading offset removed ({why_yaw})." if why_yaw else "no alignment."))
        err = sd.orientation_errors(q_est, tr.quat_wxyz)
        errors = ({f"{label} {k}": err[k] for k in ("total", "heading", "inclination")}
                  if mk is not None else {args.method: err["total"]})
        claim = _claimed_attitude(ori, err, mask, rec.mag is not None)
        if claim:
            print("its own claimed 1σ over the same samples: " + ", ".join(
                f"{k} {c:.2f}° (error/σ {e / c:.2f})" for k, (c, e) in claim.items()))
            if rep is not None:
                rep.section("The filter's claimed uncertainty").values(
                    [(f"{k}: RMS claimed 1σ", c, "°") for k, (c, _) in claim.items()]
                    + [(f"{k}: RMS error / RMS claimed σ", e / c, "") for k, (c, e)
                       in claim.items()]).note(
                    "1 is honest, below 1 conservative, above overconfident; inclination σ "
                    "is √(σ_east² + σ_north²), heading σ is σ_up (9-D only).")
    if args.plot or rep is not None:
        series = {label: euler}
        if tr is not None and tr.quat_wxyz is not None:
            ok = np.all(np.isfinite(tr.quat_wxyz), axis=1)
            ref = np.full_like(euler, np.nan)
            # With a heading offset removed from the score, the reference is drawn turned by it
            # (into the estimate's heading), so the yaw curves are comparable as the errors are.
            q_ref = tr.quat_wxyz[ok]
            if yaw:
                rz = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
                q_ref = sd.rotations.quat_multiply(np.broadcast_to(rz, q_ref.shape), q_ref)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", sd.rotations.GimbalLockWarning)
                ref[ok] = np.degrees(sd.rotations.quat_to_euler(q_ref))
            series["reference" + (" (heading offset removed)" if yaw else "")] = ref
        shade = {}
        if mk is not None:
            shade["rest"] = (mk.rest, "tab:green")
            if rec.mag is not None:
                shade["magnetic disturbance"] = (mk.mag_disturbed, "tab:red")
        kw: dict[str, Any] = dict(title=f"{Path(args.file).name}: {label}", errors_deg=errors,
                                  shade=shade)
        if args.plot:
            print(f"wrote {plot_orientation(rec.t, series, args.plot, **kw)}")
        if rep is not None:
            cap = "roll, pitch and yaw (ZYX, °) over time" + (
                "; shaded: the filter's flags" if shade else "") + (
                "; last panel: error (°) against the file's reference" if errors else "")
            rep.section("Plots").figure(figure_png(plot_orientation, rec.t, series, **kw), cap)
    return 0


def _why_align_heading(rec: Any) -> str:
    """Why the estimate's heading can only be compared up to one offset, or "" when it is
    absolute: the reference's frame has an arbitrary heading, or there is no magnetometer
    (6-D: the filter's heading is the gyroscope's, from an arbitrary start; the BROAD protocol
    scores 6-D on inclination only)."""
    if not rec.truth.heading_known:
        return "the reference's heading is arbitrary"
    if rec.mag is None:
        return "6-D: no magnetometer, heading unobservable"
    return ""


def _claimed_attitude(ori, err: dict, mask, has_mag: bool) -> dict[str, tuple[float, float]]:
    """RMS claimed 1σ and RMS error (°) of inclination (σ from east and north) and, in 9-D,
    heading (σ up) over the scored samples; empty when the method claims no uncertainty."""
    if ori.sigma is None:
        return {}
    sig = np.degrees(np.asarray(ori.sigma, float))
    parts = {"inclination": (np.hypot(sig[:, 0], sig[:, 1]), err["inclination"])}
    if has_mag:
        parts["heading"] = (sig[:, 2], err["heading"])
    out = {}
    for name, (s, e) in parts.items():
        ok = np.asarray(mask, bool) & np.isfinite(s) & np.isfinite(e) & (s > 0)
        if ok.any():
            out[name] = (float(np.sqrt(np.mean(s[ok] ** 2))), float(np.sqrt(np.mean(e[ok] ** 2))))
    return out
