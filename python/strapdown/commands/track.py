"""``strapdown track FILE...``: trajectory of a recording (TUM or CSV file, plot, and scores
when the file has ground truth); several files or folders are tracked one after the other
and summarised in one table."""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from pathlib import Path

from ._common import (
    add_load_options,
    check_output,
    check_plot,
    load_inertial,
    load_options,
    os_message,
    positive,
    progress,
    recording_files,
)
from ._handheld import (
    add_track_options,
    check_track_flags,
    report_rows,
    scale_used,
    settings_kw,
    track_kw,
)

#: A lever arm longer than this is not a point of the body the IMU is on (likely cm vs m).
LEVER_ARM_MAX_M = 2.0


def register(sub: argparse._SubParsersAction) -> None:
    from ..navigation import MODES, FootSettings

    p = sub.add_parser("track", help="trajectory of a recording or of every recording in a "
                       "folder (foot INS, hand-held dead reckoning or the report's strapdown "
                       "integration), scored against the file's own reference")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="recording (any format strapdown.load reads), or a folder: every file "
                   "in it a reader recognises (with --format: every file), by name. Several: "
                   "one summary table")
    p.add_argument("--mode", default="foot", choices=MODES, help="navigation mode "
                   "(default: foot)")
    p.add_argument("--detector", choices=("adaptive", "shoe"), default=None,
                   help="--mode foot: zero-velocity detector (default: adaptive)")
    p.add_argument("--mag", action=argparse.BooleanOptionalAction, default=None,
                   help="--mode foot: aid heading with the magnetometer (default: off); "
                   "--mode strapdown: 9-D orientation (default: on when the recording has a "
                   "magnetometer; --no-mag for 6-D)")
    p.add_argument("--no-hde", dest="hde", action="store_false", default=None,
                   help="--mode foot or handheld: switch off heuristic drift elimination "
                   "(building-aligned stride headings; on by default, and it turns itself off "
                   "on walks whose straight strides do not lie on a grid)")
    p.add_argument("--lever-arm", nargs=3, type=float, metavar=("X", "Y", "Z"),
                   help="--mode foot: track this point of the foot instead of the IMU, given in "
                   "m in the sensor frame from the IMU (e.g. the heel, where footprints are "
                   "measured)")
    p.add_argument("--fixes", metavar="TUM",
                   help="--mode foot, one FILE: external position fixes (T265, SLAM, surveyed "
                   "waypoints) as a TUM file on the recording's clock, fused as position "
                   "updates (their own frame: the first fix is the origin, the yaw is fitted)")
    p.add_argument("--fix-sigma", type=positive, metavar="M",
                   help=f"1-σ of the --fixes positions in m (default "
                   f"{FootSettings().fix_sigma_m:g})")
    add_track_options(p)
    p.add_argument("-o", "--output", help="trajectory to write: TUM (t x y z qx qy qz qw), or "
                   "CSV when the name ends in .csv (t, position, velocity, quaternion, flags, "
                   "floor). Several inputs: a folder (created if missing) receiving "
                   "<stem>.tum per recording")
    p.add_argument("--plot", nargs="?", const="", metavar="PNG",
                   help="write a top-view/height plot (default name <file>.track.png; several "
                   "inputs: no name, one <stem>.track.png per recording, into the -o folder "
                   "if given)")
    p.add_argument("--report", metavar="HTML", help="one FILE: also write a self-contained "
                   "HTML report: the recording, the settings, the results and scores, the "
                   "plot and every warning")
    add_load_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..report import run_with_report

    _check_flags(args)
    one = len(args.files) == 1 and not Path(args.files[0]).is_dir()
    check_track_flags(args, several=not one)
    if one:
        path = args.files[0]
        return run_with_report(args.report, f"strapdown track: {Path(path).name}",
                               lambda rep: _track(args, path, rep))
    return _batch(args)


def _check_flags(args: argparse.Namespace) -> None:
    """Refuse, before any work, a flag the chosen mode would not use: silently ignoring it
    would leave the user believing it was applied."""
    mode = args.mode
    if mode != "foot":
        for flag, given in (("--detector", args.detector is not None),
                            ("--lever-arm", args.lever_arm is not None),
                            ("--fixes", args.fixes is not None),
                            ("--fix-sigma", args.fix_sigma is not None)):
            if given:
                raise ValueError(f"{flag} is for --mode foot (this run: --mode {mode})")
    if mode == "strapdown" and args.hde is False:
        raise ValueError("--no-hde is for --mode foot and --mode handheld (--mode strapdown "
                         "has no drift elimination)")
    if mode == "handheld" and args.mag is not None:
        raise ValueError(f"{'--mag' if args.mag else '--no-mag'} is for --mode foot and "
                         f"--mode strapdown: --mode handheld uses the recording's magnetometer "
                         f"whenever it has one, trusted per walk (PdrSettings.mag_trust)")
    if args.fix_sigma is not None and args.fixes is None:
        raise ValueError("--fix-sigma is the 1-σ of --fixes; give --fixes FILE too")
    if args.fixes is not None and not Path(args.fixes).is_file():
        raise ValueError(f"--fixes {args.fixes}: no such file (expected a TUM file of "
                         f"position fixes)")
    if args.lever_arm is not None:
        norm = math.hypot(*args.lever_arm)
        if not norm <= LEVER_ARM_MAX_M:  # also catches nan
            raise ValueError(f"--lever-arm {' '.join(map(str, args.lever_arm))}: expected 3 "
                             f"finite numbers in m, at most {LEVER_ARM_MAX_M:g} m long (this "
                             f"one: {norm:.4g} m)")


def _mode_settings(args: argparse.Namespace) -> dict:
    """The keyword settings of ``sd.track`` that the flags give for ``args.mode``."""
    from ..navigation import DetectorSettings

    if args.mode == "foot":
        kw = dict(detector=DetectorSettings(method=args.detector or "adaptive"),
                  use_mag=bool(args.mag), hde=args.hde is not False,
                  lever_arm_m=None if args.lever_arm is None else tuple(args.lever_arm))
        if args.fixes is not None:
            kw["fixes"] = args.fixes
            if args.fix_sigma is not None:
                kw["fix_sigma_m"] = args.fix_sigma
        return kw
    if args.mode == "handheld":
        return ({} if args.hde is not False else dict(hde=False)) | settings_kw(args)
    return {} if args.mag is None else dict(use_mag=args.mag)


def _evaluate(rec, traj):
    """The evaluation against the file's own reference, or None when it has none."""
    import strapdown as sd

    tr = rec.truth
    if tr is None or (tr.pos is None and tr.checkpoints is None):
        return None
    why = _unscorable(rec, traj)
    if why:
        # The trajectory stands (it is written); only its score is missing, so a recording cut
        # out of a longer walk must not fail the command.
        from ..evaluation import EvaluationWarning

        warnings.warn(f"{rec.source}: not scored against the file's reference: {why}",
                      EvaluationWarning, stacklevel=2)
        return None
    # The PyShoe rule is that dataset's own protocol; any other dense reference gets the
    # default SE(3) alignment.
    kind = "pyshoe" if tr.pos is not None and rec.meta.get("format") == "pyshoe" else None
    return sd.evaluate(traj, rec, align=kind)


def _notes_not_warned(traj, caught) -> list[str]:
    """The tracker's notes without those it also raised as warnings (the hand-held tracker
    keeps each warning among its notes; printed twice they read as two problems)."""
    warned = {str(w.message) for w in caught}
    return [n for n in traj.meta.get("notes", []) if n not in warned]


def _warn_mag_unused(args: argparse.Namespace, rec) -> None:
    """--mag asked for on a recording without a magnetometer: the strapdown mode runs 6-D
    without a word otherwise (the foot INS warns by itself)."""
    if args.mag and args.mode == "strapdown" and rec.mag is None:
        from ..navigation import NavigationWarning

        warnings.warn(f"{rec.source}: --mag but the recording has no magnetometer; the "
                      f"orientation is 6-D (heading from the gyroscope alone)",
                      NavigationWarning, stacklevel=2)


def _unscorable(rec, traj) -> str:
    """Why the file's reference cannot score ``traj`` (no valid dense position, no checkpoint
    inside the trajectory's time range), or "" when it can."""
    import numpy as np

    tr = rec.truth
    why = []
    if tr.pos is not None:
        ok = np.isfinite(np.asarray(tr.pos, float)).all(axis=1)
        if tr.pos_valid is not None:
            ok &= np.asarray(tr.pos_valid, bool)
        if ok.any():
            return ""
        why.append(f"none of its {len(ok)} reference positions is valid (NaN or marked "
                   f"invalid)")
    cp = tr.checkpoints
    if cp is not None and len(cp):
        t = np.asarray(cp.t, float)
        if ((t >= traj.t[0]) & (t <= traj.t[-1])).any():
            return ""
        which = (f"its only checkpoint (t = {t[0]:.3f} s) does not lie" if len(t) == 1 else
                 f"none of its {len(t)} checkpoints (t = {np.nanmin(t):.3f}…"
                 f"{np.nanmax(t):.3f} s) lies")
        why.append(f"{which} within the recording's {traj.t[0]:.3f}…{traj.t[-1]:.3f} s (a "
                   f"part cut from a longer walk?)")
    return "; ".join(why) or "it holds no reference position or checkpoint"


def _write(traj, path: str | Path) -> str:
    """Write ``traj`` as CSV when the name ends in .csv, else TUM; the line to print."""
    if str(path).lower().endswith(".csv"):
        traj.write_csv(path)
        return (f"wrote {path}: {len(traj)} samples (CSV: t, position ENU, velocity, "
                f"quaternion sensor→ENU, flags{', floor' if traj.floor is not None else ''})")
    traj.write_tum(path)
    return f"wrote {path}: {len(traj)} poses (TUM, ENU, quaternion sensor→ENU)"


def _drawer(args, name: str, rec, traj, ev):
    """The plot of one recording's track, as ``draw(path) -> path``."""
    from ..plots_nav import plot_trajectory

    if args.mode == "handheld":
        from ..pdr import plot_handheld

        def draw_handheld(path):
            return plot_handheld(traj.meta["handheld"], path, rec, title=f"{name}: handheld "
                                 "(checkpoint errors: the competition's protocol)")
        return draw_handheld
    ref = cps = err = None
    pos = traj.pos
    if ev is not None and len(ev.ref):
        pos = ev.alignment.apply(traj.pos)
        ref = (ev.t, ev.ref)
        err = (ev.t, ev.error)
    elif ev is not None and ev.checkpoint_errors is not None:
        pos = ev.alignment.apply(traj.pos)
        cps = rec.truth.checkpoints.pos
        err = (ev.checkpoint_t, ev.checkpoint_errors)

    def draw(path):
        return plot_trajectory(traj.t, {traj.mode: pos}, path, ref=ref, checkpoints=cps,
                               error=err,
                               unreliable=~traj.reliable if traj.mode == "foot" else None,
                               title=f"{name}: {traj.mode}")
    return draw


def _track(args: argparse.Namespace, file: str, rep) -> int:
    import dataclasses

    import strapdown as sd

    from ..report import evaluation_section, figure_png, recording_rows, settings_rows
    from ..trajectory import describe_flags

    if args.output:
        check_output(args.output, "CSV trajectory" if args.output.lower().endswith(".csv")
                     else "TUM trajectory")
    if args.plot is not None:
        check_plot(args.plot or Path(Path(file).name).with_suffix(".track.png"))
    rec = load_inertial(file, args.format, **load_options(args))
    _warn_mag_unused(args, rec)
    print(rec)
    kw = _mode_settings(args)
    with warnings.catch_warnings(record=True) as caught:
        traj = sd.track(rec, mode=args.mode, **kw,
                        **(track_kw(args, rec) if args.mode == "handheld" else {}))
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=1)
    if args.mode == "handheld":
        for note in _notes_not_warned(traj, caught):
            print(f"note: {note}")
        if args.start_latlon is not None or args.declination is not None:
            print(f"declination used: {traj.meta['handheld'].declination_deg:+.2f}° (east "
                  f"positive)")
    print(traj)
    d = traj.pos[-1] - traj.pos[0]
    print(f"final position relative to the start: east {d[0]:+.3f} m, north {d[1]:+.3f} m, "
          f"up {d[2]:+.3f} m")
    flags = describe_flags(traj.flags) if traj.flags is not None else {}
    if flags:
        print("flagged samples: " + ", ".join(f"{k}: {v}" for k, v in flags.items()))
    fixes = traj.meta.get("fixes")
    if fixes is not None:
        print(_fixes_line(fixes))
    if args.output:
        print(_write(traj, args.output))
    if rep is not None:
        rep.section("Recording").values(recording_rows(rec, file))
        opts = [("mode", args.mode, "")]
        if args.mode == "foot":
            opts += [("--detector", kw["detector"].method, ""), ("--mag", kw["use_mag"], ""),
                     ("--no-hde", not kw["hde"], ""), ("--lever-arm", args.lever_arm, "m")]
            if args.fixes is not None:
                opts += [("--fixes", args.fixes, ""),
                         ("--fix-sigma", kw.get("fix_sigma_m", traj.meta["settings"]
                                                .fix_sigma_m), "m")]
        elif args.mode == "handheld":
            opts.append(("--no-hde", args.hde is False, ""))
            opts += report_rows(args, rec)
            kw = kw | {"step_scale": scale_used(args, rec)}
        else:
            opts.append(("--mag", traj.meta["settings"].use_mag, ""))
        # The hand-held mode keeps no settings object: they are the defaults with the flags'.
        used = traj.meta.get("settings") or dataclasses.replace(sd.pdr.PdrSettings(), **kw)
        rep.section("Settings").values(opts).values(settings_rows(used),
                                                    caption=type(used).__name__)
        rows = [("positions", len(traj), ""), ("duration", float(traj.t[-1] - traj.t[0]), "s"),
                ("horizontal distance travelled", traj.distance(), "m")]
        rows += [(f"final position {k} (from the start)", float(v), "m")
                 for k, v in zip(("east", "north", "up"), d, strict=True)]
        if "hde" in traj.meta:
            rows.append(("heuristic drift elimination used", traj.meta["hde"].get("used"), ""))
        if fixes is not None:
            rows.append(("position fixes applied", int(fixes["used"])
                         - int(sum(fixes["rejected"])), ""))
        if args.output:
            rows.append(("trajectory written", args.output, ""))
        res = rep.section("Results").values(rows)
        if flags:
            res.table(["quality flag", "samples", "% of samples"],
                      [(k, v, 100.0 * v / len(traj)) for k, v in flags.items()],
                      caption="flagged samples")
        else:
            res.text("No sample is flagged: every position is reliable by the filter's checks.")
        for note in traj.meta.get("notes", []):
            res.note(note)
    ev = _evaluate(rec, traj)
    tr = rec.truth
    if ev is not None:
        print("against the file's reference:\n  " + ev.summary().replace("\n", "\n  "))
        if rep is not None:
            evaluation_section(rep, ev, "Against the file's reference")
            if (args.mode == "handheld" and tr is not None and tr.checkpoints is not None
                    and len(tr.checkpoints) > 1):
                _competition_section(rep, rec, traj)
    if args.plot is None and rep is None:
        return 0
    draw = _drawer(args, Path(file).name, rec, traj, ev)
    if args.plot is not None:
        png = Path(args.plot) if args.plot else Path(Path(file).name).with_suffix(
            ".track.png")
        print(f"wrote {draw(png)}")
    if rep is not None:
        cap = ("top view with the checkpoints and their errors; height and floor over time"
               if args.mode == "handheld" else "top view (east, north m; aligned to the "
               "reference where the file has one), height and error over time")
        rep.section("Plots").figure(figure_png(draw), cap)
    return 0


def _fixes_line(info: dict) -> str:
    rejected = int(sum(info["rejected"]))
    skipped = int(info["skipped_invalid"]) + int(info["skipped_outside"])
    line = f"position fixes: {int(info['used']) - rejected} applied"
    if rejected:
        line += f", {rejected} rejected by the innovation gate"
    if skipped:
        line += f", {skipped} skipped (NaN or outside the recording)"
    return line + " (the first usable fix only defines their frame's origin)"


#: The summary table's columns after the file name: (key, heading, format).
_COLUMNS = (("samples", "samples", "d"), ("duration", "duration s", ".1f"),
            ("distance", "distance m", ".2f"), ("displacement", "final displ. m", ".3f"),
            ("ate", "ATE RMSE m", ".3f"), ("drift", "final err %", ".2f"),
            ("armse", "PyShoe ARMSE m", ".4f"), ("checkpoints", "checkpt mean m", ".3f"),
            ("sigma", "error/claimed σ", ".2f"))
#: Columns summarised by their mean and median (the evaluation's headline figures, and the
#: track's own length and end point).
_SUMMARISED = ("duration", "distance", "displacement", "ate", "drift", "armse", "checkpoints")


def _output_folder(path: str) -> Path:
    """``-o`` for several inputs: a folder, created if missing."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"-o {p}: with several inputs -o is a folder receiving <stem>.tum "
                         f"per recording, and {p} is a file")
    if not p.exists() and p.suffix.lower() in (".tum", ".csv", ".txt"):
        raise ValueError(f"-o {p}: with several inputs -o is a folder receiving <stem>.tum "
                         f"per recording; give a folder name, not a file name")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"-o {p}: cannot create the folder: {e.strerror}") from None
    check_output(p / ".strapdown-write-probe", "trajectories")
    return p


def _row(path: Path, rec, traj, ev) -> dict:
    import numpy as np

    row = dict(file=str(path), samples=len(traj), duration=float(traj.t[-1] - traj.t[0]),
               distance=traj.distance(),
               displacement=float(np.linalg.norm(traj.pos[-1] - traj.pos[0])))
    if ev is not None:
        if len(ev.ref) > 1:
            row["ate"] = float(ev.ate["rmse"])
        row["drift"] = float(ev.drift_pct)
        if ev.armse_2d is not None:
            row["armse"] = float(ev.armse_2d)
        if ev.checkpoint_errors is not None and len(ev.checkpoint_errors):
            row["checkpoints"] = float(np.mean(ev.checkpoint_errors))
        if ev.sigma is not None:
            row["sigma"] = float(ev.sigma["ratio"])
    return row


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError):
        msg = os_message(exc)
    elif isinstance(exc, (ValueError, MemoryError)):
        msg = str(exc) or type(exc).__name__
    else:
        msg = f"internal error (a bug; please report it): {type(exc).__name__}: {exc}"
    return " ".join(msg.split())


def _batch(args: argparse.Namespace) -> int:
    """Track every recording the inputs name; one table at the end. Exit status 1 if any
    recording failed (the others are still tracked and reported), else 0."""
    import strapdown as sd

    if args.report:
        raise ValueError("--report writes one recording's report; with several inputs run "
                         "'strapdown track FILE --report OUT.html' per file")
    if args.plot:
        raise ValueError(f"--plot {args.plot}: with several inputs give --plot without a "
                         f"name: each recording's plot is written as <stem>.track.png (into "
                         f"the -o folder if given)")
    if args.fixes is not None:
        raise ValueError("--fixes holds one recording's position fixes; with several inputs "
                         "run 'strapdown track FILE --fixes FIXES.tum' per file")
    files, skipped = recording_files(args.files, args.format)
    for line in skipped:
        print(f"skipped {line}", file=sys.stderr)
    if not files:
        raise ValueError(f"{', '.join(args.files)}: no recording found (every file was "
                         f"skipped)")
    if args.output or args.plot is not None:
        # Before the folder is made: a refused run leaves nothing behind.
        seen: dict[str, Path] = {}
        for f in files:
            if f.stem in seen:
                raise ValueError(f"{seen[f.stem]} and {f} would both write {f.stem}.*; "
                                 f"rename one or track them separately")
            seen[f.stem] = f
    out = _output_folder(args.output) if args.output else None
    kw = _mode_settings(args)
    opts = load_options(args)
    rows: list[dict] = []
    messages: list[str] = []
    n = len(files)
    for i, path in enumerate(files):
        progress(i, n, path.name)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                rec = load_inertial(str(path), args.format, **opts)
                _warn_mag_unused(args, rec)
                traj = sd.track(rec, mode=args.mode, **kw,
                                **(track_kw(args, rec) if args.mode == "handheld" else {}))
                ev = _evaluate(rec, traj)
                row = _row(path, rec, traj, ev)
                messages += [note if str(path) in note else f"{path}: note: {note}"
                             for note in _notes_not_warned(traj, caught)]
                if out is not None:
                    traj.write_tum(out / f"{path.stem}.tum")
                if args.plot is not None:
                    png = (out or Path()) / f"{path.stem}.track.png"
                    _drawer(args, path.name, rec, traj, ev)(png)
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # one recording's failure must not end the run
                if (os.environ.get("STRAPDOWN_DEBUG")
                        and not isinstance(exc, (ValueError, OSError, MemoryError))):
                    raise
                row = dict(file=str(path), error=_one_line(exc))
        for w in caught:
            text = str(w.message)
            where = "" if str(path) in text or path.name in text else f"{path}: "
            messages.append(f"{where}{w.category.__name__}: {text}")
        row["warnings"] = len(caught)
        rows.append(row)
    progress(n, n, "done")
    _print_table(rows, args.mode)
    if out is not None:
        done = sum("error" not in r for r in rows)
        print(f"wrote {done} TUM trajectories (ENU, quaternion sensor→ENU) into {out}")
    for m in messages:
        print(f"strapdown: {m}", file=sys.stderr)
    return 1 if any("error" in r for r in rows) else 0


def _print_table(rows: list[dict], mode: str) -> None:
    import numpy as np

    cols = [c for c in _COLUMNS if any(c[0] in r for r in rows)]
    failed = sum("error" in r for r in rows)
    print(f"{len(rows)} recordings, --mode {mode}: {len(rows) - failed} tracked"
          + (f", {failed} failed" if failed else ""))
    body = []
    for r in rows:
        if "error" in r:
            body.append([r["file"], f"failed: {r['error']}"])
            continue
        body.append([r["file"]] + [format(r[k], f) if k in r else "-" for k, _, f in cols]
                    + [str(r["warnings"]) if r["warnings"] else ""])
    for stat, fn in (("mean", np.mean), ("median", np.median)):
        line = [stat]
        for k, _, f in cols:
            vals = [r[k] for r in rows if k in r and np.isfinite(r[k])]
            line.append(format(float(fn(vals)), f) if vals and k in _SUMMARISED else "")
        body.append(line + [""])
    head = ["file"] + [h for _, h, _ in cols] + ["warnings"]
    width = [max(len(head[0]), *(len(b[0]) for b in body))]
    width += [max(len(h), *(len(b[j + 1]) for b in body if len(b) == len(head)))
              for j, h in enumerate(head[1:])]
    print("  ".join(h.ljust(width[0]) if j == 0 else h.rjust(width[j])
                    for j, h in enumerate(head)).rstrip())
    for b in body:
        if len(b) != len(head):  # a failed recording: its error instead of figures
            print(f"{b[0].ljust(width[0])}  {b[1]}")
        else:
            print("  ".join(v.ljust(width[0]) if j == 0 else v.rjust(width[j])
                            for j, v in enumerate(b)).rstrip())


def _competition_section(rep, rec, traj) -> None:
    """The indoor-localisation competitions' figure, the one the hand-held plot annotates."""
    import numpy as np

    from ..pdr import checkpoint_errors

    err = checkpoint_errors(rec, traj.pos, traj.floor)
    cp = rec.truth.checkpoints
    floors = cp.floor if cp.floor is not None else [None] * len(cp)
    rep.section("Competition score").values(
        [("checkpoints scored", len(err), ""),
         ("75th percentile error", float(np.percentile(err, 75)), "m")]).table(
        ["checkpoint", "t (s)", "floor (file's)", "error (m)"],
        [(k + 1, float(cp.t[k]), floors[k], float(e)) for k, e in enumerate(err, start=1)],
        caption="error at each checkpoint after the given start").note(
        "Horizontal distance at the checkpoint's time plus 15 m per floor wrong, the first "
        "checkpoint given; with a map frame of unknown north, after the best rotation about "
        "the first checkpoint.")
