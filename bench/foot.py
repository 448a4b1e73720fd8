"""Foot-mounted navigation benchmark: one fixed configuration on every trial of three datasets,
our figures beside the published anchors, in one table.

Protocols (../shared/data/README.md):

- PyShoe VICON (28 trials, 200 Hz): the authors' 2-D ARMSE (``strapdown.evaluation
  .pyshoe_armse``: their ``align_plots`` + ``compute_error('2d')`` rule); the anchor is their
  stored per-trial-tuned SHOE error ``trial_error[0]``. The VICON positions are stored in a
  left-handed (x, y, up) frame; the PyShoe reader mirrors y (see ``strapdown.io.pyshoe``).
- x-io NGIMU loops (400 Hz): final 3-D displacement from the start; anchors are x-io's
  published 0.082 m (short walk, ~25 m) and 0.421 m (long walk, ~60 m).
- foot_gx5 (5 walks, 40–130 m, 200 Hz): error at the last ground-control point after the
  rotation about the start that best fits all points, as % of the walked (checkpoint) distance;
  the anchor: fixed SHOE with PyShoe's filter reaches a median final error of about 2.1 m.
- The report's unaided strapdown integration (eq 3.1–3.5, orientation from the default
  fusion filter): horizontal error after 10 s, 30 s and at the end on the PyShoe trials
  (after the PyShoe alignment), and the final error on the other datasets.
- Our filter on the authors' own per-trial SHOE labels (``zero_velocity=``): separates the
  filter's share of the gap to the anchor from the detector's.
- Speed: samples per second of the INS kernel (``_core.foot_ins``: propagation + updates)
  and of the whole ``sd.track`` call (detector, initialisation, INS), single thread.

    python bench/foot.py            # everything (a few seconds)
    python bench/foot.py --quick    # 5 PyShoe trials, the short x-io walk, 2 gx5 walks
    python bench/foot.py --sensitivity   # the default beside its neighbouring settings
    python bench/foot.py --strides       # why strides come out short: candidate causes
    python bench/foot.py --gcp-strides   # foot_gx5: each GCP stride against the IMU's own
    python bench/foot.py --lever         # foot_gx5: the footprint-to-IMU lever arm, per walk
                                         # and left out, and what it does to the scores
    python bench/foot.py --fixes         # external position fixes: gx5 every k-th GCP as a
                                         # fix, scored on the others; PyShoe VICON at 1/0.2 Hz

foot_gx5's checkpoints are footprints on the floor, not the IMU: a point fixed on the foot
~0.12 m from the sensor. The row "foot, default, gx5 at the footprint" scores each walk at
that point (``lever_arm_m``), with the lever fitted on the *other four* walks' checkpoints
(``strapdown.evaluation.lever_arm_from_checkpoints``, leave-one-walk-out); PyShoe and x-io
are scored at the IMU as before (VICON tracks the sensor; a loop closes on any point).

``--strides`` (PyShoe VICON, 28 trials): the stride-length ratio (estimate / VICON, strides
between stance midpoints, ``strapdown.evaluation.stride_lengths``) per recording session, and,
for each candidate cause applied to the input (a time offset or a low-pass between the
accelerometer and the gyroscope, a clock error, axis scale errors, the integration order, the
stance trimming), the ratio beside the ARMSE and an internal consistency check that needs no
reference: each swing is integrated open-loop from the filter's state at the end of a stance
to the middle of the next one, where the foot is still; the median speed left there
(``|v_end|``) grows when the sensor model is wrong. A cause that is real should lengthen the
strides *and* lower that residual.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import strapdown as sd
from strapdown import _core
from strapdown import navigation as nv
from strapdown.evaluation import stride_lengths

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

GX5_POINT = "foot, default, gx5 at the footprint"

CONFIGS = {
    "foot, adaptive detector (default)": dict(mode="foot"),
    GX5_POINT: dict(mode="foot"),
    "foot, no HDE (hde=False)": dict(mode="foot", hde=False),
    "foot, round-8 HDE (2°, ungated)": dict(mode="foot", hde_sigma=math.radians(2.0),
                                            hde_min_cluster=0.0, hde_min_strides=0,
                                            hde_turn_gain=0.0),
    "foot, causal (smooth=False)": dict(mode="foot", smooth=False),
    "foot, no gyro clip model": dict(mode="foot", gyr_clip_sigma=None),
    "foot, no extra-stance removal": dict(mode="foot", detector=nv.DetectorSettings(
        extra_gap=0.0)),
    "foot, plain ZUPT (pivot height 0)": dict(mode="foot", zupt_pivot_height=0.0),
    "foot, SHOE fixed γ=3e5": dict(mode="foot", detector=nv.DetectorSettings(
        method="shoe", gamma_lo=3e5)),
    "strapdown eq 3.1-3.5": dict(mode="strapdown"),
}


class KernelTimer:
    """Wraps ``_core.foot_ins`` to add up its time and samples."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.samples = 0
        self._orig = _core.foot_ins

    def __enter__(self):
        def timed(dt, *a, **k):
            t0 = time.perf_counter()
            out = self._orig(dt, *a, **k)
            self.seconds += time.perf_counter() - t0
            self.samples += len(dt)
            return out

        nv._core.foot_ins = timed
        return self

    def __exit__(self, *exc):
        nv._core.foot_ins = self._orig


def fmt(x: float) -> str:
    return f"{x:.3f}" if abs(x) < 10 else f"{x:.0f}"


def progress(i: int, n: int, what: str) -> None:
    # Redrawn in place on a terminal; in a log (CI, a pipe) only every tenth step, one per line.
    if sys.stderr.isatty():
        bar = "#" * int(30 * i / n)
        print(f"\r[{bar:<30}] {i}/{n} {what[:40]:<40}", end="", file=sys.stderr, flush=True)
    elif i == n or i % max(1, n // 10) == 0:
        print(f"{i}/{n} {what}", file=sys.stderr, flush=True)


def horizontal_error_at(tr, rec, times) -> list[float]:
    ref = np.asarray(rec.truth.pos, float)
    al = sd.evaluation.align(tr.pos, ref, "pyshoe")
    e = al.apply(tr.pos)
    out = []
    for t in times:
        k = min(int(np.searchsorted(rec.t, rec.t[0] + t)), len(rec) - 1)
        out.append(float(np.linalg.norm(e[k, :2] - ref[k, :2])))
    return out


def gx5_levers(recs: dict, trs: dict | None = None) -> dict:
    """Leave-one-walk-out lever arms (sensor frame, m) for foot_gx5 walks: each walk's from the
    other walks' checkpoints, the default foot trajectories."""
    from strapdown.evaluation import lever_arm_from_checkpoints

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trs = trs or {p: sd.track(r, mode="foot") for p, r in recs.items()}
    return {p: lever_arm_from_checkpoints([(trs[o], recs[o]) for o in recs if o != p])
            .lever_arm_m for p in recs}


def run(quick: bool) -> int:
    shoe = sorted((DATA / "pyshoe_vicon").glob("*.mat"))
    xio = [DATA / "xio_gait" / "ngimu" / f"{n}.csv" for n in ("short_walk", "long_walk")]
    gx5 = sorted((DATA / "foot_gx5" / "raw").glob("*.csv"))
    if quick:
        shoe, xio, gx5 = shoe[:5], xio[:1], gx5[:2]
    missing = [p for p in (*shoe, *xio, *gx5) if not p.exists()]
    if not shoe or missing:
        print(f"datasets not found under {DATA}: {missing or 'pyshoe_vicon/*.mat'}",
              file=sys.stderr)
        return 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = {p: sd.load(p) for p in (*shoe, *xio, *gx5)}
    results: dict[str, dict] = {}
    timers: dict[str, tuple[KernelTimer, float, int]] = {}
    levers = gx5_levers({p: recs[p] for p in gx5}) if len(gx5) > 1 else {}
    jobs = [(c, p) for c in CONFIGS for p in recs]
    for name, kw in CONFIGS.items():
        r: dict = dict(armse=[], sd_err=[], xio=[], gx5_pct=[], gx5_m=[], gx5_cp=[],
                       sig_shoe=[], sig_gx5=[], sig_xio=[])
        wall, n_samp = 0.0, 0
        with KernelTimer() as kt:
            for p, rec in recs.items():
                progress(jobs.index((name, p)) + 1, len(jobs), f"{name}: {p.name}")
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    t0 = time.perf_counter()
                    lever = dict(lever_arm_m=tuple(levers[p])) if (
                        name == GX5_POINT and p in levers) else {}
                    tr = sd.track(rec, **kw, **lever)
                    wall += time.perf_counter() - t0
                    n_samp += len(rec)
                    if p in shoe:
                        ev = sd.evaluate(tr, rec, align="pyshoe")
                        r["armse"].append(ev.armse_2d)
                        r["sig_shoe"].append(ev.sigma)
                        r["sd_err"].append(horizontal_error_at(tr, rec, (10.0, 30.0, math.inf)))
                    elif p in xio:
                        r["xio"].append(float(np.linalg.norm(tr.pos[-1] - tr.pos[0])))
                        if tr.pos_std is not None:
                            r["sig_xio"].append(float(np.hypot(*tr.pos_std[-1, :2])))
                    else:
                        ev = sd.evaluate(tr, rec)
                        r["gx5_pct"].append(ev.drift_pct)
                        r["gx5_m"].append(ev.final_error)
                        r["gx5_cp"].append(float(np.sqrt(np.mean(ev.checkpoint_errors ** 2))))
                        r["sig_gx5"].append(ev.sigma)
        results[name] = r
        timers[name] = (kt, wall, n_samp)
    print(file=sys.stderr)
    anchor = float(np.mean([recs[p].truth.extra["trial_error"][0] for p in shoe]))
    xio_anchor = [0.082, 0.421][: len(xio)]
    print(f"Foot-mounted navigation, {time.strftime('%Y-%m-%d')}, one fixed configuration per "
          f"row for every trial ({len(shoe)} PyShoe, {len(xio)} x-io, {len(gx5)} foot_gx5)\n")
    hdr = (f"{'configuration':<36}{'PyShoe ARMSE':>13}{'x-io final (m)':>18}"
           f"{'gx5 final % each':>34}{'gx5 med %':>10}{'gx5 med m':>10}")
    print(hdr)
    print("-" * len(hdr))
    print(f"{'anchor: PyShoe tuned SHOE / x-io':<36}{anchor:>13.4f}"
          f"{' / '.join(f'{a:.3f}' for a in xio_anchor):>18}{'(≤ 1 % each)':>34}"
          f"{'≤ 0.5':>10}{'~2.1':>10}")
    for name, r in results.items():
        m = float(np.mean(r["armse"]))
        print(f"{name:<36}{f'{m:.4f}' if m < 1 else fmt(m):>13}"
              f"{' / '.join(fmt(x) for x in r['xio']):>18}"
              f"{' '.join(f'{x:.2f}' if x < 10 else f'{x:.0f}' for x in r['gx5_pct']):>34}"
              f"{np.median(r['gx5_pct']):>10.2f}{np.median(r['gx5_m']):>10.2f}")
    print("\nfoot_gx5 RMS error over all checkpoints (m), each walk:")
    for name in ("foot, adaptive detector (default)", GX5_POINT, "foot, no extra-stance removal",
                 "foot, plain ZUPT (pivot height 0)"):
        print(f"  {name:<36}" + " ".join(f"{x:.2f}" for x in results[name]["gx5_cp"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lab = [sd.evaluate(sd.track(recs[p], mode="foot",
                                    zero_velocity=recs[p].truth.extra["zv_shoe_opt"]),
                           recs[p], align="pyshoe").armse_2d for p in shoe]
    print(f"\nour default filter on the authors' per-trial SHOE labels (zero_velocity=): PyShoe "
          f"ARMSE {np.mean(lab):.4f} (their filter on the same labels: {anchor:.4f})")
    print_claimed_sigma(results["foot, adaptive detector (default)"])
    e = np.array(results["strapdown eq 3.1-3.5"]["sd_err"])
    print(f"\nstrapdown eq 3.1-3.5 on PyShoe, horizontal error (mean over trials): after 10 s "
          f"{e[:, 0].mean():.2f} m, after 30 s {e[:, 1].mean():.2f} m, at the end "
          f"{e[:, 2].mean():.2f} m")
    print("\nspeed (single thread, 2 shared cores: noisy):")
    for name in ("foot, adaptive detector (default)",):
        kt, wall, n = timers[name]
        print(f"  INS kernel {kt.samples / kt.seconds / 1e6:.2f} M samples/s "
              f"({kt.samples} samples in {kt.seconds * 1e3:.0f} ms); whole sd.track "
              f"{n / wall / 1e6:.2f} M samples/s")
    shoe_samples = sum(len(recs[p]) for p in shoe)
    kt, _, _ = timers["foot, adaptive detector (default)"]
    print(f"  the {len(shoe)} PyShoe trials ({shoe_samples} samples) through the INS kernel: "
          f"{shoe_samples / (kt.samples / kt.seconds) * 1e3:.0f} ms")
    per = results["foot, adaptive detector (default)"]["armse"]
    print("\nPyShoe per trial (ours / authors' tuned SHOE):")
    print("  " + " ".join(f"{a:.3f}/{recs[p].truth.extra['trial_error'][0]:.3f}"
                          for a, p in zip(per, shoe, strict=True)))
    return 0


def print_claimed_sigma(r: dict) -> None:
    """The default filter's claimed horizontal 1-σ (``Trajectory.pos_std``) against its error
    (``Evaluation.sigma``): is the INS honest about its errors?"""
    print("\nclaimed horizontal 1σ of the default filter against its error (RMS error / RMS "
          "claimed σ: 1 honest, < 1 conservative; % of errors inside the claimed 95 % circle):")
    shoe = [c for c in r["sig_shoe"] if c]
    if shoe:
        ratio = np.array([c["ratio"] for c in shoe])
        print(f"  PyShoe ({len(shoe)} trials, every VICON sample, PyShoe alignment): error/σ "
              f"median {np.median(ratio):.2f} ({ratio.min():.2f}–{ratio.max():.2f}), inside "
              f"{100 * np.mean([c['within_95'] for c in shoe]):.0f} %")
    gx5 = [c for c in r["sig_gx5"] if c]
    if gx5:
        print("  foot_gx5 (checkpoints, start + yaw): error/σ each walk "
              + " ".join(f"{c['ratio']:.2f}" for c in gx5) + ", inside "
              + " ".join(f"{100 * c['within_95']:.0f}" for c in gx5) + " %")
    if r["sig_xio"]:
        print("  x-io loops: final displacement / final claimed σ_h "
              + " / ".join(f"{e / s:.2f}" for e, s in zip(r["xio"], r["sig_xio"], strict=False)))


NEIGHBOURS = {
    "default": {},
    "no missed-stance recovery (recover_gap=0)": dict(detector=nv.DetectorSettings(
        recover_gap=0.0)),
    "recover_gap 1.4": dict(detector=nv.DetectorSettings(recover_gap=1.4)),
    "recover_gap 1.8": dict(detector=nv.DetectorSettings(recover_gap=1.8)),
    "min_swing_s 0.15": dict(detector=nv.DetectorSettings(min_swing_s=0.15)),
    "min_swing_s 0.3": dict(detector=nv.DetectorSettings(min_swing_s=0.3)),
    "no extra-stance removal (extra_gap=0)": dict(detector=nv.DetectorSettings(extra_gap=0.0)),
    "extra_gap 1.1": dict(detector=nv.DetectorSettings(extra_gap=1.1)),
    "extra_gap 1.4": dict(detector=nv.DetectorSettings(extra_gap=1.4)),
    "no impact noise (acc_impact_noise=0)": dict(acc_impact_noise=0.0),
    "acc_impact_noise 0.005": dict(acc_impact_noise=0.005),
    "acc_impact_noise 0.02": dict(acc_impact_noise=0.02),
    "detector ratio 9": dict(detector=nv.DetectorSettings(ratio=9.0)),
    "detector ratio 11": dict(detector=nv.DetectorSettings(ratio=11.0)),
    **{f"rests left out of the floor, rest_s {r} s": dict(detector=nv.DetectorSettings(rest_s=r))
       for r in (0.5, 1.0, 2.0, 4.0)},
    "no gyro clip model (gyr_clip_sigma=None)": dict(gyr_clip_sigma=None),
    "gyr_clip_sigma 2 rad/s": dict(gyr_clip_sigma=2.0),
    "gyr_clip_sigma 5 rad/s": dict(gyr_clip_sigma=5.0),
    "plain ZUPT (zupt_pivot_height=0)": dict(zupt_pivot_height=0.0),
    "zupt_pivot_height 0.03 m": dict(zupt_pivot_height=0.03),
    "zupt_pivot_height 0.08 m": dict(zupt_pivot_height=0.08),
    "no HDE (hde=False)": dict(hde=False),
    **{f"hde_window {w}°": dict(hde_window=math.radians(w)) for w in (4, 6, 8, 15)},
    **{f"hde_sigma {g}°": dict(hde_sigma=math.radians(g)) for g in (2, 4, 5, 7)},
    **{f"hde_turn_gain {k}": dict(hde_turn_gain=k) for k in (0, 1, 4)},
    **{f"no turn gain, hde_sigma 7°, window {w}°": dict(
        hde_turn_gain=0.0, hde_sigma=math.radians(7.0), hde_window=math.radians(w))
       for w in (4, 6, 8, 10)},
    "hde_straight=False": dict(hde_straight=False),
    "hde_min_stride 0.6 m": dict(hde_min_stride=0.6),
    "hde_min_cluster 0.9": dict(hde_min_cluster=0.9),
    **{f"round-8 HDE (2°, ungated), window {w}°": dict(
        hde_sigma=math.radians(2.0), hde_min_cluster=0.0, hde_min_strides=0,
        hde_turn_gain=0.0, hde_window=math.radians(w)) for w in (4, 6, 8, 10)},
}


def sensitivity() -> int:
    """The default configuration beside its neighbours, one setting changed per row."""
    shoe = sorted((DATA / "pyshoe_vicon").glob("*.mat"))
    xio = [DATA / "xio_gait" / "ngimu" / f"{n}.csv" for n in ("short_walk", "long_walk")]
    gx5 = sorted((DATA / "foot_gx5" / "raw").glob("*.csv"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = {p: sd.load(p) for p in (*shoe, *xio, *gx5)}
    print(f"Neighbours of the default foot configuration, {time.strftime('%Y-%m-%d')}\n")
    hdr = (f"{'setting changed':<44}{'PyShoe ARMSE':>13}{'x-io final (m)':>16}"
           f"{'gx5 final % each':>30}{'gx5 med %':>10}")
    print(hdr)
    print("-" * len(hdr))
    for i, (name, kw) in enumerate(NEIGHBOURS.items()):
        progress(i + 1, len(NEIGHBOURS), name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = [sd.evaluate(sd.track(recs[p], **kw), recs[p], align="pyshoe").armse_2d
                 for p in shoe]
            x = [float(np.linalg.norm(sd.track(recs[p], **kw).pos[-1])) for p in xio]
            g = [sd.evaluate(sd.track(recs[p], **kw), recs[p]).drift_pct for p in gx5]
        print("\r" + " " * 80 + "\r", end="", file=sys.stderr, flush=True)
        print(f"{name:<44}{np.mean(a):>13.4f}{' / '.join(f'{v:.3f}' for v in x):>16}"
              f"{' '.join(f'{v:.2f}' for v in g):>30}{np.median(g):>10.2f}", flush=True)
    return 0


def _runs(zv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = np.diff(np.r_[0, np.asarray(zv, bool).astype(np.int8), 0])
    return np.flatnonzero(e == 1), np.flatnonzero(e == -1)


def swing_residuals(rec, tr, acc_attitude: float = 0.5) -> np.ndarray:
    """Open-loop integration of each swing from the filter's attitude and zero velocity at the
    last sample of a stance to the middle of the next stance (the foot is still there).
    Returns (K, 3): speed left at the end (m/s), and its components along and across the
    integrated stride (m/s)."""
    from scipy.spatial.transform import Rotation

    t = np.asarray(rec.t, float)
    acc = np.asarray(rec.acc, float) - np.asarray(tr.meta["acc_bias"])
    gyr = np.asarray(rec.gyr, float) - np.asarray(tr.meta["gyr_bias"])
    g = tr.meta["g"]
    q = np.asarray(tr.quat_wxyz)
    a, b = _runs(tr.zupt)
    mid = (a + b - 1) // 2
    out = []
    for i in range(len(a) - 1):
        k0, k1 = b[i] - 1, mid[i + 1]
        if k1 - k0 < 20 or t[k1] - t[k0] > 2.5 or not np.isfinite(acc[k0:k1 + 1]).all():
            continue
        dt = np.diff(t[k0:k1 + 1])
        w = gyr[k0 + 1:k1 + 1]
        r = Rotation.from_quat(q[k0, [1, 2, 3, 0]])
        steps = Rotation.from_rotvec(w * dt[:, None])
        rots = []
        for s_ in steps:
            rots.append(r)
            r = r * s_
        rm = Rotation.concatenate(rots) * Rotation.from_rotvec(acc_attitude * w * dt[:, None])
        v = np.cumsum((rm.apply(acc[k0 + 1:k1 + 1]) - [0.0, 0.0, g]) * dt[:, None], axis=0)
        p = np.sum(v * dt[:, None], axis=0)
        h = np.linalg.norm(p[:2])
        if h < 0.3:
            continue
        u = p[:2] / h
        out.append((np.linalg.norm(v[-1]), v[-1, :2] @ u, v[-1, :2] @ np.array([-u[1], u[0]])))
    return np.array(out).reshape(-1, 3)


def _open_loop(rec, tr, k0: int, k1: int, acc_attitude: float = 0.5) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Displacement (3,) m and velocity (3,) m/s of an open-loop integration from the filter's
    attitude and zero velocity at sample k0 to k1 (raw data minus the filter's biases)."""
    from scipy.spatial.transform import Rotation

    t = np.asarray(rec.t, float)
    ba, bg = (np.asarray(tr.meta[k]).reshape(-1, 3)[k0 if np.ndim(tr.meta[k]) == 2 else 0]
              for k in ("acc_bias", "gyr_bias"))
    acc = np.asarray(rec.acc, float)[k0 + 1:k1 + 1] - ba
    w = np.asarray(rec.gyr, float)[k0 + 1:k1 + 1] - bg
    dt = np.diff(t[k0:k1 + 1])
    r = Rotation.from_quat(np.asarray(tr.quat_wxyz)[k0, [1, 2, 3, 0]])
    rots = []
    for s_ in Rotation.from_rotvec(w * dt[:, None]):
        rots.append(r)
        r = r * s_
    rm = Rotation.concatenate(rots) * Rotation.from_rotvec(acc_attitude * w * dt[:, None])
    v = np.cumsum((rm.apply(acc) - [0.0, 0.0, tr.meta["g"]]) * dt[:, None], axis=0)
    return np.sum(v * dt[:, None], axis=0), v[-1]


def gcp_strides(tol: float = 0.2, vmax: float = 0.3) -> int:
    """foot_gx5: each ground-control stride beside the IMU's own stride between the same two
    stances. Alignment-free: lengths, and turn angles (change of direction from the stride
    before). The IMU stride is integrated open-loop from the end of the stance at one GCP's
    time to the middle of the next (filter attitude and biases at the start, zero velocity),
    with the speed left there (|v_end|, small when the integration is consistent)."""
    walks = sorted((DATA / "foot_gx5" / "raw").glob("*.csv"))
    if not walks:
        print(f"foot_gx5 not found under {DATA}", file=sys.stderr)
        return 1
    print(f"foot_gx5 ground-control strides against the IMU's, {time.strftime('%Y-%m-%d')}; "
          f"rows: strides whose lengths differ by more than {tol} m\n")
    hdr = (f"{'walk':<6}{'stride':>7}{'t (s)':>8}{'GCP m':>7}{'open m':>8}{'filt m':>8}"
           f"{'|v_end|':>8}{'GCP turn':>9}{'our turn':>9}")
    print(hdr + "\n" + "-" * len(hdr))
    summary = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in walks:
            rec = sd.load(p)
            tr = sd.track(rec, mode="foot")
            cp = rec.truth.checkpoints
            k = np.asarray(cp.pos, float)[:, :2]
            a, b = _runs(tr.zupt)
            t = np.asarray(rec.t, float)
            # the stance ending nearest each GCP time (GCP times are stride ends, 0-0.25 s
            # after ours); none within 0.3 s: the detector missed that footfall, and its
            # strides are skipped
            j = np.array([int(np.argmin(np.abs(t[b - 1] - tc))) for tc in cp.t])
            seen = np.abs(t[b[j] - 1] - cp.t) <= 0.3
            name = p.stem.rsplit("_", 1)[-1]
            for i in np.flatnonzero(~seen):
                print(f"{name:<6}{'GCP ' + str(i):>7}{cp.t[i]:8.2f}  no stance detected within "
                      f"0.3 s: strides {i - 1}->{i}, {i}->{i + 1} skipped")
            d_g = np.diff(k, axis=0)
            mid = (a + b - 1) // 2
            d_f = np.diff(tr.pos[mid[j], :2], axis=0)
            rows = []
            for i in range(len(j) - 1):
                k0, k1 = b[j[i]] - 1, mid[j[i + 1]]
                pd, ve = _open_loop(rec, tr, k0, k1)
                rows.append((np.linalg.norm(d_g[i]), np.linalg.norm(pd[:2]),
                             np.linalg.norm(d_f[i]), np.linalg.norm(ve)))
            rows = np.array(rows)
            use = seen[:-1] & seen[1:]
            ang = lambda d: np.degrees(np.arctan2(d[:, 1], d[:, 0]))  # noqa: E731
            turn_g = (np.diff(ang(d_g)) + 180) % 360 - 180
            turn_f = (np.diff(ang(d_f)) + 180) % 360 - 180
            diff = np.abs(rows[:, 0] - rows[:, 1])
            # an open-loop stride that ends fast is not a measurement (e.g. a clipped gyro)
            good = use & (rows[:, 3] < vmax)
            for i in np.flatnonzero(good & (diff > tol)):
                tg = f"{turn_g[i - 1]:9.0f}" if i else f"{'':>9}"
                tf = f"{turn_f[i - 1]:9.0f}" if i else f"{'':>9}"
                print(f"{name:<6}{f'{i}->{i + 1}':>7}{cp.t[i]:8.2f}{rows[i, 0]:7.2f}"
                      f"{rows[i, 1]:8.2f}{rows[i, 2]:8.2f}{rows[i, 3]:8.2f}{tg}{tf}")
            ok = good & (diff <= tol)
            summary.append((name, len(rows), int(good.sum()), int((good & ~ok).sum()),
                            float(np.median(rows[good, 1] / rows[good, 0])),
                            float(np.median(diff[ok])) if ok.any() else math.nan,
                            float(np.median(rows[use, 3]))))
    print(f"\nper walk: strides; consistent ones (both stances detected, |v_end| < {vmax} m/s); "
          "of them beyond the tolerance; their median length ratio (open-loop / GCP); median "
          "|open - GCP| of the rest (m); median |v_end| (m/s)")
    for s_ in summary:
        print(f"  {s_[0]:<4}{s_[1]:4d}{s_[2]:4d}{s_[3]:4d}{s_[4]:8.3f}{s_[5]:8.3f}{s_[6]:8.3f}")
    return 0


LEVER_NEIGHBOURS = {
    "default": {},
    "plain ZUPT (zupt_pivot_height=0)": dict(zupt_pivot_height=0.0),
    "zupt_pivot_height 0.03 m": dict(zupt_pivot_height=0.03),
    "zupt_pivot_height 0.08 m": dict(zupt_pivot_height=0.08),
    "no HDE (hde=False)": dict(hde=False),
    "hde_sigma 2°": dict(hde_sigma=math.radians(2.0)),
    "hde_sigma 4°": dict(hde_sigma=math.radians(4.0)),
    "acc_impact_noise 0": dict(acc_impact_noise=0.0),
    "acc_impact_noise 0.02": dict(acc_impact_noise=0.02),
    "use_mag=True": dict(use_mag=True),
}


def lever() -> int:
    """foot_gx5: is each walk's stride-by-stride disagreement with its footprints the lever arm
    between the footprint point and the IMU? Fits per walk, pooled, and left out; residuals by
    the foot's heading change over the stride; scores at the point; neighbours."""
    from strapdown.evaluation import lever_arm_from_checkpoints as fit

    walks = sorted((DATA / "foot_gx5" / "raw").glob("*.csv"))
    if len(walks) < 2:
        print(f"foot_gx5 not found under {DATA}", file=sys.stderr)
        return 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = {p: sd.load(p) for p in walks}
        trs = {p: sd.track(r, mode="foot") for p, r in recs.items()}
    name = {p: p.stem.rsplit("_", 1)[-1] for p in walks}
    print(f"foot_gx5 lever arm, footprint point from the IMU (sensor frame, m), "
          f"{time.strftime('%Y-%m-%d')}\n")

    def foot_frame(p) -> np.ndarray:
        # rows: forward (mean direction of the long strides, from the IMU's own track), left,
        # up (the initial rest's specific force), in the sensor frame; no checkpoint used
        tr, rec = trs[p], recs[p]
        from strapdown.rotations import quat_rotate
        a, b = _runs(tr.zupt)
        ends = b - 1
        d = np.diff(tr.pos[ends], axis=0)
        d[:, 2] = 0.0
        ok = np.linalg.norm(d, axis=1) > 0.5
        fw = quat_rotate(tr.quat_wxyz[ends[:-1][ok]], d[ok] / np.linalg.norm(
            d[ok], axis=1)[:, None], inverse=True).mean(axis=0)
        up = np.nanmean(rec.acc[tr.meta["initial_rest"]], axis=0)
        up /= np.linalg.norm(up)
        fw -= up * (fw @ up)
        fw /= np.linalg.norm(fw)
        return np.array([fw, np.cross(up, fw), up])

    print(f"{'fitted on':<22}{'lever x y z (sensor)':>24}{'|r|':>7}{'fwd left up (foot)':>26}"
          f"{'held-out walk: turn-stride residual med':>42}")
    loo = {}
    for p in walks:
        r = fit([(trs[p], recs[p])]).lever_arm_m
        print(f"{'walk ' + name[p] + ' only':<22}{np.array2string(r, precision=3):>24}"
              f"{np.linalg.norm(r):7.3f}{np.array2string(foot_frame(p) @ r, precision=3):>26}")
    r_all = fit([(trs[p], recs[p]) for p in walks]).lever_arm_m
    print(f"{'all walks (in-sample)':<22}{np.array2string(r_all, precision=3):>24}"
          f"{np.linalg.norm(r_all):7.3f}")
    bins = np.radians([0, 10, 45, 120, 181])
    rows = []
    for p in walks:
        r = fit([(trs[o], recs[o]) for o in walks if o != p]).lever_arm_m
        loo[p] = r
        h = fit([(trs[p], recs[p])], lever_arm_m=r)
        t = np.abs(h.turn_rad) > np.radians(30)
        rows.append(h)
        held = (f"{np.median(h.residual_before[t]):.3f} -> {np.median(h.residual_after[t]):.3f}"
                f" m ({int(t.sum())} strides > 30°)")
        print(f"{'all but ' + name[p]:<22}{np.array2string(r, precision=3):>24}"
              f"{np.linalg.norm(r):7.3f}{np.array2string(foot_frame(p) @ r, precision=3):>26}"
              f"{held:>42}")
    turn = np.abs(np.concatenate([h.turn_rad for h in rows]))
    rb = np.concatenate([h.residual_before for h in rows])
    ra = np.concatenate([h.residual_after for h in rows])
    print("\nstride residual |IMU (or point) stride - footprint stride| by the foot's heading "
          "change, all walks, each with its left-out lever:")
    print(f"  {'turn':<10}{'strides':>8}{'median at IMU':>15}{'at point':>10}{'mean at IMU':>13}"
          f"{'at point':>10}")
    for lo, hi in zip(bins[:-1], bins[1:], strict=True):
        k = (turn >= lo) & (turn < hi)
        if k.any():
            print(f"  {f'{np.degrees(lo):.0f}-{np.degrees(hi):.0f}°':<10}{int(k.sum()):>8}"
                  f"{np.median(rb[k]):>15.3f}{np.median(ra[k]):>10.3f}{rb[k].mean():>13.3f}"
                  f"{ra[k].mean():>10.3f}")
    big = (rb > 0.4)
    if big.any():
        print(f"  strides over 0.4 m at the IMU: {int(big.sum())}, at the point "
              f"{np.round(ra[big], 2)} (the lever predicts at most "
              f"{2 * max(np.linalg.norm(r[:2]) for r in loo.values()):.2f} m)")

    def score(p, r):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tr = trs[p] if r is None else sd.track(recs[p], lever_arm_m=tuple(r))
            ev = sd.evaluate(tr, recs[p])
        return ev.drift_pct, float(np.sqrt(np.mean(ev.checkpoint_errors ** 2))), ev

    print("\nscores (final % of distance; RMS over all checkpoints, m), point = IMU + R(q) r:")
    print(f"  {'lever':<34}{'final % each':>32}{'median':>8}{'checkpoint RMS each':>32}")
    variants = {"none (the IMU)": lambda p: None,
                "left-out fit (default f_scale 0.05)": lambda p: loo[p],
                **{f"left-out fit x {k}": (lambda p, k=k: k * loo[p]) for k in
                   (0.5, 0.75, 1.25, 1.5)},
                **{f"left-out fit, f_scale {f}": (lambda p, f=f: fit(
                    [(trs[o], recs[o]) for o in walks if o != p], f_scale=f).lever_arm_m)
                   for f in (0.02, 0.2)},
                "all walks' fit (in-sample)": lambda p: r_all}
    for label, fn in variants.items():
        sc = [score(p, fn(p)) for p in walks]
        print(f"  {label:<34}{' '.join(f'{x[0]:.2f}' for x in sc):>32}"
              f"{np.median([x[0] for x in sc]):>8.2f}{' '.join(f'{x[1]:.3f}' for x in sc):>32}")
    print("\nfilter neighbours scored at the footprint (lever refitted, left out, for each):")
    print(f"  {'setting changed':<34}{'at IMU: final % each':>28}{'med':>6}"
          f"{'at footprint':>28}{'med':>6}")
    for label, kw in LEVER_NEIGHBOURS.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tk = {p: sd.track(recs[p], **kw) for p in walks}
            lv = gx5_levers(recs, tk)
            a = [sd.evaluate(tk[p], recs[p]).drift_pct for p in walks]
            b = [sd.evaluate(sd.track(recs[p], lever_arm_m=tuple(lv[p]), **kw),
                             recs[p]).drift_pct for p in walks]
        print(f"  {label:<34}{' '.join(f'{x:.2f}' for x in a):>28}{np.median(a):>6.2f}"
              f"{' '.join(f'{x:.2f}' for x in b):>28}{np.median(b):>6.2f}")
    p31 = next((p for p in walks if name[p] == "31"), None)
    if p31 is not None:
        import dataclasses

        cp = recs[p31].truth.checkpoints
        head = dataclasses.replace(cp, t=cp.t[:30], pos=cp.pos[:30])
        for label, r in (("IMU", None), ("point (left-out lever)", loo[p31])):
            tr = trs[p31] if r is None else sd.track(recs[p31], lever_arm_m=tuple(r))
            e = sd.evaluate(tr, dataclasses.replace(
                recs[p31], truth=dataclasses.replace(recs[p31].truth, checkpoints=head)))
            print(f"  walk 31 before its last U-turn (GCPs 0-29, yaw fitted on them), {label}: "
                  f"RMS {np.sqrt(np.mean(e.checkpoint_errors ** 2)):.3f} m, max "
                  f"{e.checkpoint_errors.max():.3f} m")
    return 0


def _shift(x, t, d):
    """x(t - d): the signal delayed by d s (linear interpolation)."""
    return np.column_stack([np.interp(t - d, t, x[:, i]) for i in range(x.shape[1])])


def _lowpass(x, t, tau):
    from scipy.signal import lfilter

    a = math.exp(-float(np.median(np.diff(t))) / tau)
    y, _ = lfilter([1 - a], [1, -a], x, axis=0, zi=a * x[:1])
    return y


STRIDE_CAUSES = {
    "as recorded (default filter)": (lambda r: r, {}),
    "acc delayed 5 ms (for a gyro lag)": (lambda r: replace_acc(r, _shift(r.acc, r.t, 0.005)), {}),
    "acc delayed 10 ms (for a gyro lag)": (lambda r: replace_acc(r, _shift(r.acc, r.t, 0.01)), {}),
    "acc advanced 5 ms (for an acc lag)": (lambda r: replace_acc(r, _shift(r.acc, r.t, -5e-3)), {}),
    "acc low-passed 10 ms (gyro low-pass)": (lambda r: replace_acc(r, _lowpass(r.acc, r.t, 0.01)),
                                          {}),
    "clock 1 % slow (t x 1.01)": (lambda r: dataclass_replace(r, t=r.t[0] + (r.t - r.t[0])
                                                              * 1.01), {}),
    "acc x, y scale 0.97": (lambda r: replace_acc(r, r.acc * [0.97, 0.97, 1.0]), {}),
    "acc z scale 1.03 (g from the rest)": (lambda r: replace_acc(r, r.acc * [1, 1, 1.03]), {}),
    "gyro scale 1.02": (lambda r: dataclass_replace(r, gyr=np.asarray(r.gyr) * 1.02), {}),
    "acc rotated at interval start": (lambda r: r, dict(acc_attitude=0.0)),
    "acc rotated at interval end": (lambda r: r, dict(acc_attitude=1.0)),
    "plain ZUPT (zupt_pivot_height=0)": (lambda r: r, dict(zupt_pivot_height=0.0)),
    "ZUPT pivot height 0.08 m": (lambda r: r, dict(zupt_pivot_height=0.08)),
    "stance not trimmed (trim_s=0)": (lambda r: r, dict(detector=nv.DetectorSettings(
        trim_s=0.0))),
    "stance trimmed 30 ms (*)": (lambda r: r, dict(detector=nv.DetectorSettings(trim_s=0.03))),
}


def dataclass_replace(rec, **kw):
    import dataclasses

    return dataclasses.replace(rec, **{k: np.asarray(v, float) for k, v in kw.items()})


def replace_acc(rec, acc):
    return dataclass_replace(rec, acc=acc)


def strides() -> int:
    """Stride-length ratio per session and the candidate causes of short strides (PyShoe)."""
    shoe = sorted((DATA / "pyshoe_vicon").glob("*.mat"))
    if not shoe:
        print(f"datasets not found under {DATA}", file=sys.stderr)
        return 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = {p: sd.load(p) for p in shoe}
    print(f"Stride length on PyShoe VICON ({len(shoe)} trials), {time.strftime('%Y-%m-%d')}\n")
    sessions: dict[str, list] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p, rec in recs.items():
            tr = sd.track(rec)
            e, r = stride_lengths(tr.pos, tr.zupt, rec.truth.pos)
            a, b = _runs(tr.zupt)
            swing = np.median((a[1:] - b[:-1]) * np.median(np.diff(rec.t))) if len(a) > 1 else 0
            peak = np.percentile(np.linalg.norm(rec.acc, axis=1), 99.5) / 9.81
            sessions.setdefault(p.name[:10], []).append((e, r, swing, peak))
    print(f"{'session':<12}{'trials':>7}{'strides':>8}{'ratio':>8}{'swing s':>9}"
          f"{'|f| p99.5 g':>12}")
    for day, rows in sessions.items():
        e = np.concatenate([x[0] for x in rows])
        r = np.concatenate([x[1] for x in rows])
        print(f"{day:<12}{len(rows):>7}{len(r):>8}{e.sum() / max(r.sum(), 1e-9):>8.4f}"
              f"{np.mean([x[2] for x in rows]):>9.2f}{np.mean([x[3] for x in rows]):>12.1f}")
    print()
    hdr = (f"{'candidate cause (applied to the input)':<40}{'ratio':>8}{'ARMSE':>8}"
           f"{'|v_end| med':>12}{'fwd':>8}{'lat':>8}")
    print(hdr + "\n" + "-" * len(hdr))
    for i, (name, (fn, kw)) in enumerate(STRIDE_CAUSES.items()):
        progress(i + 1, len(STRIDE_CAUSES), name)
        es, rs, ar, res = [], [], [], []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for rec in recs.values():
                rr = fn(rec)
                tr = sd.track(rr, **kw)
                e, r = stride_lengths(tr.pos, tr.zupt, rec.truth.pos)
                es.append(e)
                rs.append(r)
                ar.append(sd.evaluate(tr, rec, align="pyshoe").armse_2d)
                res.append(swing_residuals(rr, tr, kw.get("acc_attitude", 0.5)))
        print("\r" + " " * 80 + "\r", end="", file=sys.stderr, flush=True)
        v = np.vstack(res)
        print(f"{name:<40}{np.concatenate(es).sum() / np.concatenate(rs).sum():>8.4f}"
              f"{np.mean(ar):>8.4f}{np.median(v[:, 0]):>12.4f}{v[:, 1].mean():>+8.3f}"
              f"{v[:, 2].mean():>+8.3f}", flush=True)
    print("\n(*) the open-loop swing starts where the stance ends, so trimming changes what "
          "|v_end| measures: not comparable. fwd / lat: mean residual along / across the stride, "
          "m/s.")
    return 0


def _fix_frame_rms(tr, t_ref, p_ref) -> tuple[np.ndarray, float]:
    """Horizontal errors (K,) m at ``t_ref`` of the track mapped into the fixes' frame (no
    alignment fitted on the scored points) and ARMSE (PyShoe's per-sample 2-D form)."""
    pf = nv.fix_frame_positions(tr)
    est = np.column_stack([np.interp(t_ref, tr.t, pf[:, i]) for i in range(2)])
    d = est - np.asarray(p_ref, float)[:, :2]
    return np.hypot(d[:, 0], d[:, 1]), float(np.mean(np.sqrt(np.sum(d ** 2, axis=1) / 2)))


def _outliers(pos: np.ndarray, every: int, metres: float, seed: int = 0,
              baseline_m: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """``pos`` (M, 2|3) with every ``every``-th fix moved ``metres`` horizontally in a random
    direction (a UWB multipath jump, a mislabelled waypoint), starting ``every // 2`` fixes
    after those the frame's yaw is fitted on (up to the first ``baseline_m`` from the first
    fix: that fit is not gated, and an outlier there turns the whole frame). Returns the new
    positions and the moved indices."""
    out = np.array(pos, float)
    far = np.flatnonzero(np.hypot(*(out[:, :2] - out[0, :2]).T) >= baseline_m)
    first = (int(far[0]) if len(far) else len(out)) + every // 2
    j = np.arange(first, len(out), every)
    a = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, len(j))
    out[j, 0] += metres * np.cos(a)
    out[j, 1] += metres * np.sin(a)
    return out, j


def _gx5_fix_row(recs: dict, label: str, k: int, fix_kw: dict, per_walk: dict,
                 outliers: tuple[int, float] | None = None) -> None:
    """One row of the foot_gx5 fixes table: every ``k``-th GCP a fix (none when 0), scored on
    the others; ``fix_kw`` settings for the fixes, ``per_walk[path]`` settings per walk;
    ``outliers`` (every, m): every such fix displaced (:func:`_outliers`)."""
    import dataclasses

    pct, rms, rms_ff = [], [], []
    n_rej = n_forced = n_fix = n_out = n_out_rej = 0
    for path, rec in recs.items():
        cp = rec.truth.checkpoints
        n = len(cp)
        used = np.arange(0, n, k) if k else np.array([], int)
        held = np.setdiff1d(np.arange(n), used)
        fpos, moved = cp.pos[used], np.array([], int)
        if outliers:
            fpos, moved = _outliers(fpos, *outliers)
        kw = dict(fixes=dataclasses.replace(cp, t=cp.t[used], pos=fpos, index=None),
                  **fix_kw) if k else {}
        tr = sd.track(rec, mode="foot", **kw, **per_walk.get(path, {}))
        if k:
            info = tr.meta["fixes"]
            n_fix += len(info["rejected"])
            n_rej += int(info["rejected"].sum())
            n_forced += int(info["forced"].sum())
            n_out += len(moved)
            # info["fix"]: each kernel fix's index among the given fixes.
            n_out_rej += int(np.isin(info["fix"][info["rejected"]], moved).sum())
        sub = dataclasses.replace(cp, t=cp.t[held], pos=cp.pos[held], index=None)
        ev = sd.evaluate(tr, dataclasses.replace(
            rec, truth=dataclasses.replace(rec.truth, checkpoints=sub)))
        dist = float(np.sum(np.linalg.norm(np.diff(cp.pos[:, :2], axis=0), axis=1)))
        pct.append(100 * float(ev.checkpoint_errors[-1]) / dist)
        rms.append(float(np.sqrt(np.mean(ev.checkpoint_errors ** 2))))
        if k:
            e, _ = _fix_frame_rms(tr, cp.t[held], cp.pos[held])
            rms_ff.append(float(np.sqrt(np.mean(e ** 2))))
    ff = " ".join(f"{x:.2f}" for x in rms_ff) if rms_ff else "—"
    gate = (f"  rejected {n_rej}/{n_fix} ({n_out_rej}/{n_out} outliers), forced {n_forced}"
            if k else "")
    print(f"{label:<30}{' '.join(f'{x:.2f}' for x in pct):>32}{np.median(pct):>6.2f}"
          f"{' '.join(f'{x:.2f}' for x in rms):>32}{np.median(rms):>6.2f}{ff:>32}"
          f"{np.median(rms_ff) if rms_ff else math.nan:>6.2f}{gate}", flush=True)


def fixes_bench(seed: int = 0) -> int:
    """External position fixes: foot_gx5 with every k-th GCP as a fix, scored on the others;
    PyShoe with VICON subsampled to 1 Hz / 0.2 Hz plus 2 cm noise, scored on the full track."""
    gx5 = sorted((DATA / "foot_gx5" / "raw").glob("*.csv"))
    shoe = sorted((DATA / "pyshoe_vicon").glob("*.mat"))
    if not gx5 or not shoe:
        print(f"datasets not found under {DATA}", file=sys.stderr)
        return 2
    print(f"External position fixes fused into the foot INS, {time.strftime('%Y-%m-%d')} "
          "(default settings otherwise)\n")
    print("foot_gx5: every k-th GCP (0, k, 2k, ...) is a fix (fix_sigma_m 0.05); scored ONLY on "
          "the other GCPs. 'fitted': the dataset's rotation about the start fitted on the "
          "scored GCPs; 'fix frame': the track mapped into the fixes' frame, nothing fitted. "
          "final % = error at the last scored GCP / walked GCP distance.")
    hdr = (f"{'fixes':<30}{'final % each (fitted)':>32}{'med':>6}{'RMS m each (fitted)':>32}"
           f"{'med':>6}{'RMS m each (fix frame)':>32}{'med':>6}")
    print(hdr + "\n" + "-" * len(hdr))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = {p: sd.load(p) for p in gx5}
        for k, window in ((0, 0.0), (2, 0.0), (4, 0.0), (8, 0.0), (2, 0.3), (4, 0.3),
                          (8, 0.3)):
            nth = f"{k}{'nd' if k == 2 else 'th'}"
            label = (f"every {nth} GCP" + (f", stance ±{window} s" if window else "")
                     if k else "none")
            _gx5_fix_row(recs, label, k, dict(fix_stance_window_s=window), {})
        # The innovation gate (round 16): the same fixes without it, and with every 10th fix
        # (5th, 15th, ...) moved 3 m, gate off and on.
        for k in (2, 4):
            nth = f"{k}{'nd' if k == 2 else 'th'}"
            _gx5_fix_row(recs, f"every {nth} GCP, gate off", k, dict(fix_gate_prob=None), {})
            for prob in (None, 0.999):
                _gx5_fix_row(recs, f"every {nth}, 10th +3 m, gate {'on' if prob else 'off'}",
                             k, dict(fix_gate_prob=prob), {}, outliers=(10, 3.0))
        # The GCPs are footprints: track that point (each walk's lever from the other four
        # walks, as --lever), the fixes either as the IMU's position or as that point's.
        levers = gx5_levers(recs)
        print("\nthe same, the output at the footprint point (lever_arm_m: each walk's lever "
              "fitted on the other four walks, --lever); fixes taken as the IMU's position "
              "(fix_lever_arm_m=None) or as the footprint point's (the default, = lever_arm_m):")
        print(hdr + "\n" + "-" * len(hdr))
        for k in (0, 2, 4, 8):
            nth = f"{k}{'nd' if k == 2 else 'th'}"
            for how, fl in (("as IMU", None), ("at point", "lever_arm_m")):
                if not k and fl is None:
                    continue
                label = f"every {nth} GCP, {how}" if k else "none"
                _gx5_fix_row(recs, label, k, dict(fix_lever_arm_m=fl),
                             {p: dict(lever_arm_m=tuple(levers[p])) for p in recs})
    print(f"\nPyShoe VICON ({len(shoe)} trials): VICON positions subsampled as fixes with "
          "N(0, 2 cm) noise per axis (fix_sigma_m 0.02), scored against the full VICON track: "
          "ARMSE with the authors' alignment, and in the fixes' frame with nothing fitted.")
    hdr = f"{'fixes':<26}{'ARMSE (pyshoe align)':>22}{'ARMSE fix frame':>17}{'max 2-D err m':>15}"
    print(hdr + "\n" + "-" * len(hdr))
    rng = np.random.default_rng(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        srecs = {p: sd.load(p) for p in shoe}
        rows = [("none", 0.0, {}, False), ("1 Hz", 1.0, {}, False), ("0.2 Hz", 0.2, {}, False),
                ("1 Hz, gate off", 1.0, dict(fix_gate_prob=None), False),
                ("1 Hz, 10th +3 m, gate off", 1.0, dict(fix_gate_prob=None), True),
                ("1 Hz, 10th +3 m, gate on", 1.0, {}, True)]
        for label, hz, extra, bad in rows:
            a, b, mx = [], [], []
            n_rej = n_fix = n_out = n_forced = 0
            if extra or bad:
                # The 1 Hz row's noise again: the rows differ only by what they name.
                rng = np.random.default_rng(seed)
            for rec in srecs.values():
                ref = np.asarray(rec.truth.pos, float)
                kw = {}
                if hz:
                    step = max(1, int(round(rec.rate / hz)))
                    idx = np.arange(0, len(rec), step)
                    noisy = ref[idx] + rng.normal(0.0, 0.02, (len(idx), 3))
                    if bad:
                        noisy, moved = _outliers(noisy, 10, 3.0)
                        n_out += len(moved)
                    kw = dict(fixes=(rec.t[idx], noisy), fix_sigma_m=0.02, **extra)
                tr = sd.track(rec, mode="foot", **kw)
                if hz:
                    n_rej += int(tr.meta["fixes"]["rejected"].sum())
                    n_fix += len(tr.meta["fixes"]["rejected"])
                    n_forced += int(tr.meta["fixes"]["forced"].sum())
                a.append(sd.evaluate(tr, rec, align="pyshoe").armse_2d)
                if hz:
                    ok = np.isfinite(ref).all(axis=1)
                    e, ar = _fix_frame_rms(tr, rec.t[ok], ref[ok])
                    b.append(ar)
                    mx.append(float(e.max()))
            gate = (f"  rejected {n_rej}/{n_fix}" + (f" ({n_out} moved)" if bad else "")
                    + f", forced {n_forced}")
            print(f"{label:<26}{np.mean(a):>22.4f}"
                  f"{(f'{np.mean(b):.4f}' if b else '—'):>17}"
                  f"{(f'{np.median(mx):.3f}' if mx else '—'):>15}{gate if hz else ''}",
                  flush=True)
    print("\n(max 2-D err: median over trials of each trial's largest error.)")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few trials of each dataset")
    ap.add_argument("--sensitivity", action="store_true",
                    help="the default beside its neighbouring settings, one change per row")
    ap.add_argument("--strides", action="store_true",
                    help="stride-length ratio per session and candidate causes of short strides")
    ap.add_argument("--gcp-strides", action="store_true",
                    help="foot_gx5: ground-control strides against the IMU's own (lengths, turns)")
    ap.add_argument("--lever", action="store_true",
                    help="foot_gx5: the footprint-to-IMU lever arm, fitted per walk and left out")
    ap.add_argument("--fixes", action="store_true",
                    help="external position fixes: gx5 every k-th GCP, PyShoe VICON at 1/0.2 Hz")
    args = ap.parse_args()
    if args.fixes:
        return fixes_bench()
    if args.lever:
        return lever()
    if args.gcp_strides:
        return gcp_strides()
    if args.strides:
        return strides()
    return sensitivity() if args.sensitivity else run(args.quick)


if __name__ == "__main__":
    sys.exit(main())
