"""``strapdown eval EST REF``: score a trajectory file against a reference; with
``--orientation``, an orientation estimate (a ``strapdown orient`` CSV or a TUM file) against a
reference orientation (BROAD protocol errors)."""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path
from typing import Any

from ._common import check_plot, positive


def time_offset(text: str) -> float | str:
    """argparse type of ``--time-offset``: a finite number of seconds or ``estimate``."""
    if text.strip().lower() == "estimate":
        return "estimate"
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a number of seconds or 'estimate', got "
                                         f"{text!r}")
    return v


def register(sub: argparse._SubParsersAction) -> None:
    from ..evaluation import ALIGNMENTS, OFFSET_METHODS
    from ..io import formats

    p = sub.add_parser("eval", help="score an estimated trajectory against a reference")
    p.add_argument("estimate", help="estimated trajectory: a TUM file, or the CSV of "
                   "'strapdown track -o NAME.csv'")
    p.add_argument("reference", help="reference: a TUM file, a 'strapdown track' CSV, or any "
                   "recording with ground truth (positions or checkpoints)")
    p.add_argument("--align", default="se3", choices=ALIGNMENTS,
                   help="alignment of the estimate to the reference (default: se3)")
    p.add_argument("--format", choices=sorted(formats()), metavar="NAME",
                   help="read REFERENCE as this format instead of detecting it from the "
                        "content: " + ", ".join(sorted(formats())))
    p.add_argument("--time-offset", type=time_offset, metavar="S|estimate",
                   help="seconds added to the reference's times to put them on the "
                        "estimate's clock (a reference reading 9.63 s when the estimate reads "
                        "10.00 s needs 0.37), or 'estimate' to find it by correlating the "
                        "speed / rotation-rate profiles (default: one shared clock)")
    p.add_argument("--max-time-offset", type=positive, default=5.0, metavar="S",
                   help="with --time-offset estimate: search within ±S seconds (default 5)")
    p.add_argument("--time-offset-method", choices=OFFSET_METHODS, default="auto",
                   help="with --time-offset estimate: the profile to correlate (default auto: "
                        "the one with the highest peak correlation)")
    p.add_argument("--rpe-m", type=positive, default=1.0, help="RPE distance in m (default 1)")
    p.add_argument("--rpe-s", type=positive, default=1.0, help="RPE time in s (default 1)")
    p.add_argument("--orientation", nargs="?", const="absolute", choices=("absolute", "yaw"),
                   help="score orientations instead of positions: ESTIMATE a 'strapdown orient' "
                        "CSV or a TUM file, REFERENCE any file with reference orientations "
                        "(BROAD .mat, TUM); 'absolute' (default) compares sensor→ENU as is, "
                        "'yaw' first removes one heading offset (a camera's world frame, a 6-D "
                        "estimate)")
    p.add_argument("--plot", metavar="PNG", help="top view / height / error over time")
    p.add_argument("--report", metavar="HTML", help="also write a self-contained HTML report: "
                   "the files, the settings, the metrics, the plot and every warning")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..report import run_with_report

    return run_with_report(args.report, f"strapdown eval: {Path(args.estimate).name} against "
                           f"{Path(args.reference).name}",
                           lambda rep: _eval(args, rep))


def _is_track_csv(path: str) -> bool:
    """Whether ``path`` is the CSV of ``strapdown track -o NAME.csv`` (by its first line)."""
    from ..evaluation import _CSV_MARK
    from ..io._common import read_head

    p = Path(path)
    return p.is_file() and read_head(p, len(_CSV_MARK)) == _CSV_MARK


def _load_reference(path: str, format: str | None):
    """:func:`strapdown.load` of the reference; the CSV of ``strapdown track`` becomes the
    same kind of Recording a TUM file does (poses as the truth, no inertial readings)."""
    import numpy as np

    import strapdown as sd

    from ..evaluation import read_trajectory

    if format is not None or not _is_track_csv(path):
        return sd.load(path, format=format)
    t, pos, q = read_trajectory(path)
    n = len(t)
    nan3 = np.full((n, 3), np.nan)
    truth = sd.Truth(quat_wxyz=q, quat_valid=np.isfinite(q).all(axis=1), pos=pos,
                     pos_valid=np.isfinite(pos).all(axis=1), pos_frame="enu")
    return sd.Recording(t=t, gyr=nan3, acc=nan3.copy(), source=str(path), truth=truth,
                        valid=np.zeros(n, bool),
                        meta={"format": "strapdown track CSV", "kind": "trajectory"})


def _require_trajectory(path: str) -> None:
    """Raise ValueError if ``path`` is plainly a recording or an orientation estimate, not a
    trajectory (say what to run); a damaged TUM file falls through to the reader's own
    message."""
    import strapdown as sd

    from ..io import ReadError, tum
    from ..io._common import read_head

    p = Path(path)
    if not p.is_file() or _is_track_csv(path):
        return  # the reader names a missing file or a folder
    head = read_head(p)
    if head.startswith(b"t (s),quat_w"):
        raise ValueError(f"{p}: an orientation estimate ('strapdown orient' CSV: no "
                         f"positions); score it with 'strapdown eval {p.name} REFERENCE "
                         f"--orientation', or give a trajectory (TUM, or 'strapdown track -o "
                         f"NAME.csv')")
    if not head.strip() or tum.sniff(p, head):
        return
    try:
        other = sd.load(p)
    except ReadError:
        return
    if other.meta.get("kind") != "trajectory":
        raise ValueError(f"{p}: a {other.meta.get('format', '')} recording, not a trajectory; "
                         f"expected a TUM file ('timestamp tx ty tz qx qy qz qw' per line), "
                         f"e.g. from 'strapdown track {p.name} -o estimate.tum'")


def _estimate_format(path: str) -> str:
    """"CSV" for the CSV of ``strapdown track -o NAME.csv``, else "TUM" (what was read)."""
    from ..evaluation import _CSV_MARK
    from ..io._common import read_head

    return "CSV (strapdown track)" if read_head(Path(path), len(_CSV_MARK)) == _CSV_MARK \
        else "TUM"


def _offset_rows(off) -> list[tuple]:
    """Report rows of the time offset used (none when the clocks were taken as one)."""
    if off is None:
        return []
    rows = [("time offset used (added to the reference's times)", off.offset_s, "s")]
    if off.method != "given":
        rows += [("time offset method", off.method.replace("_", " "), ""),
                 ("time offset search window", off.max_offset_s, "± s"),
                 ("peak correlation", off.peak_correlation, ""),
                 ("next best correlation", off.next_peak_correlation, "")]
    return rows


def _eval_orientation(args: argparse.Namespace, rep) -> int:
    """``eval --orientation``: BROAD-protocol errors of an orientation estimate."""
    from ..orientation_eval import evaluate_orientation, read_orientation

    for flag, given in (("--plot", args.plot), ("--time-offset", args.time_offset),
                        ("--align", args.align != "se3")):
        if given:
            raise ValueError(f"{flag} belongs to position scoring; with --orientation give "
                             f"'--orientation yaw' to remove a heading offset")
    if _is_track_csv(args.estimate):  # its quaternions are sensor→ENU as well
        from ..evaluation import read_trajectory

        t, _, q = read_trajectory(args.estimate)
    else:
        t, q = read_orientation(args.estimate)
    ref = _load_reference(args.reference, args.format)
    ev = evaluate_orientation((t, q), ref, align="yaw" if args.orientation == "yaw" else "none")
    print(f"{args.estimate} against {args.reference}")
    print(ev.summary())
    if rep is not None:
        from ..report import recording_rows

        r = ev.rmse()
        rep.section("Estimate").values([("file", args.estimate, ""), ("samples", len(t), "")])
        rep.section("Reference").values(recording_rows(ref, args.reference))
        rep.section("Orientation errors").values(
            [("samples scored", ev.n, ""), ("heading offset removed", ev.yaw_offset_deg, "°"),
             ("total RMSE", r["total"], "°"), ("heading RMSE", r["heading"], "°"),
             ("inclination RMSE", r["inclination"], "°")])
    return 0


def _eval(args: argparse.Namespace, rep) -> int:
    import numpy as np

    import strapdown as sd

    from ..evaluation import read_trajectory
    from ..io import RepairWarning
    from ..plots_nav import plot_trajectory
    from ..report import evaluation_section, figure_png, recording_rows

    if args.orientation:
        return _eval_orientation(args, rep)
    if args.plot:
        check_plot(args.plot)
    _require_trajectory(args.estimate)
    t, pos, quat = read_trajectory(args.estimate)
    bad = ~np.isfinite(pos).all(axis=1)
    if bad.all():
        raise ValueError(f"{args.estimate}: no pose with finite positions")
    if bad.any():  # the reader kept and flagged them; a fit through NaN fails
        warnings.warn(f"{args.estimate}: {int(bad.sum())} poses with NaN/Inf positions (first "
                      f"at sample {int(np.argmax(bad))}) left out of the scoring", RepairWarning,
                      stacklevel=2)
        t, pos, quat = t[~bad], pos[~bad], quat[~bad]
    if len(t) < 2:
        raise ValueError(f"{args.estimate}: {len(t)} pose(s) with finite positions; expected a "
                         f"trajectory of at least 2")
    ref = _load_reference(args.reference, args.format)
    tr = ref.truth
    if tr is None or (tr.pos is None and tr.checkpoints is None):
        raise ValueError(f"{args.reference}: no reference positions in this file (expected "
                         f"a trajectory, or a recording with ground-truth positions or "
                         f"checkpoints)")
    target = ref
    # the orientations only serve --time-offset estimate (rotation-rate profile)
    ev = sd.evaluate((t, pos, quat), target, align=args.align, rpe_delta_m=args.rpe_m,
                     rpe_delta_s=args.rpe_s, time_offset_s=args.time_offset,
                     max_offset_s=args.max_time_offset,
                     time_offset_method=args.time_offset_method)
    print(f"{args.estimate} against {args.reference} ({len(ev.t)} times associated)")
    print(ev.summary())
    if rep is not None:
        rep.section("Estimate").values(
            [("file", args.estimate, ""), ("format", _estimate_format(args.estimate), ""),
             ("poses", len(t), ""),
             ("duration", float(t[-1] - t[0]) if len(t) else 0.0, "s"),
             ("horizontal distance travelled",
              float(np.sum(np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1))), "m")])
        rep.section("Reference").values(recording_rows(ref, args.reference))
        rep.section("Settings").values(
            [("--align", args.align, ""), ("--rpe-m", args.rpe_m, "m"),
             ("--rpe-s", args.rpe_s, "s"), ("--format", args.format or "detected", ""),
             ("--time-offset", "none" if args.time_offset is None else args.time_offset,
              "" if args.time_offset in (None, "estimate") else "s"),
             *_offset_rows(ev.time_offset), ("times associated", len(ev.t), "")])
        evaluation_section(rep, ev, "Metrics")
    if args.plot or rep is not None:
        a = ev.alignment.apply(pos)
        kw: dict[str, Any]
        if len(ev.ref):
            kw = dict(ref=(ev.t, ev.ref), error=(ev.t, ev.error))
        else:
            # no dense positions: evaluate scored the checkpoints, so the reference has them
            assert tr.checkpoints is not None
            kw = dict(checkpoints=tr.checkpoints.pos,
                      error=(ev.checkpoint_t, ev.checkpoint_errors))
        if args.plot:
            plot_trajectory(t, {"estimate": a}, args.plot, **kw)
            print(f"wrote {args.plot}")
        if rep is not None:
            rep.section("Plots").figure(
                figure_png(plot_trajectory, t, {"estimate": a}, **kw),
                "top view (east, north m) of the aligned estimate with the reference, height "
                "and error over time")
    return 0
