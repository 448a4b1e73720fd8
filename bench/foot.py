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

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

CONFIGS = {
    "foot, adaptive detector (default)": dict(mode="foot"),
    "foot, causal (smooth=False)": dict(mode="foot", smooth=False),
    "foot + HDE (hde=True)": dict(mode="foot", hde=True),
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
    bar = "#" * int(30 * i / n)
    print(f"\r[{bar:<30}] {i}/{n} {what[:40]:<40}", end="", file=sys.stderr, flush=True)


def horizontal_error_at(tr, rec, times) -> list[float]:
    ref = np.asarray(rec.truth.pos, float)
    al = sd.evaluation.align(tr.pos, ref, "pyshoe")
    e = al.apply(tr.pos)
    out = []
    for t in times:
        k = min(int(np.searchsorted(rec.t, rec.t[0] + t)), len(rec) - 1)
        out.append(float(np.linalg.norm(e[k, :2] - ref[k, :2])))
    return out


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
    jobs = [(c, p) for c in CONFIGS for p in recs]
    for name, kw in CONFIGS.items():
        r: dict = dict(armse=[], sd_err=[], xio=[], gx5_pct=[], gx5_m=[])
        wall, n_samp = 0.0, 0
        with KernelTimer() as kt:
            for p, rec in recs.items():
                progress(jobs.index((name, p)) + 1, len(jobs), f"{name}: {p.name}")
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    t0 = time.perf_counter()
                    tr = sd.track(rec, **kw)
                    wall += time.perf_counter() - t0
                    n_samp += len(rec)
                    if p in shoe:
                        ev = sd.evaluate(tr, rec, align="pyshoe")
                        r["armse"].append(ev.armse_2d)
                        r["sd_err"].append(horizontal_error_at(tr, rec, (10.0, 30.0, math.inf)))
                    elif p in xio:
                        r["xio"].append(float(np.linalg.norm(tr.pos[-1] - tr.pos[0])))
                    else:
                        ev = sd.evaluate(tr, rec)
                        r["gx5_pct"].append(ev.drift_pct)
                        r["gx5_m"].append(ev.final_error)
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
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lab = [sd.evaluate(sd.track(recs[p], mode="foot",
                                    zero_velocity=recs[p].truth.extra["zv_shoe_opt"]),
                           recs[p], align="pyshoe").armse_2d for p in shoe]
    print(f"\nour default filter on the authors' per-trial SHOE labels (zero_velocity=): PyShoe "
          f"ARMSE {np.mean(lab):.4f} (their filter on the same labels: {anchor:.4f})")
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


NEIGHBOURS = {
    "default": {},
    "no missed-stance recovery (recover_gap=0)": dict(detector=nv.DetectorSettings(
        recover_gap=0.0)),
    "recover_gap 1.4": dict(detector=nv.DetectorSettings(recover_gap=1.4)),
    "recover_gap 1.8": dict(detector=nv.DetectorSettings(recover_gap=1.8)),
    "min_swing_s 0.15": dict(detector=nv.DetectorSettings(min_swing_s=0.15)),
    "min_swing_s 0.3": dict(detector=nv.DetectorSettings(min_swing_s=0.3)),
    "no impact noise (acc_impact_noise=0)": dict(acc_impact_noise=0.0),
    "acc_impact_noise 0.005": dict(acc_impact_noise=0.005),
    "acc_impact_noise 0.02": dict(acc_impact_noise=0.02),
    "detector ratio 9": dict(detector=nv.DetectorSettings(ratio=9.0)),
    "detector ratio 11": dict(detector=nv.DetectorSettings(ratio=11.0)),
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few trials of each dataset")
    ap.add_argument("--sensitivity", action="store_true",
                    help="the default beside its neighbouring settings, one change per row")
    args = ap.parse_args()
    return sensitivity() if args.sensitivity else run(args.quick)


if __name__ == "__main__":
    sys.exit(main())
