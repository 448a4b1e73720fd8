"""BROAD orientation benchmark: strapdown's filters and peers, side by side in one run.

Protocol (the BROAD authors', Laidig et al. 2021): per trial, error quaternion
``e = q_est ⊗ q_opt*`` (both sensor → ENU), total / heading / inclination RMSE in degrees over the
``movement`` samples with a finite optical reference (:func:`strapdown.broad_scores`); then the
mean over trials of each trial's RMSE, for all trials and for the undisturbed / disturbed ones
(``trials.json`` in the data folder). No alignment: 9-D heading is absolute. 6-D methods are
scored on inclination only. Speed: samples per second of each method's batch call
(``time.perf_counter`` summed over the trials run).

    python bench/orientation_broad.py                  # every method, every trial
    python bench/orientation_broad.py --quick          # first 3 trials
    python bench/orientation_broad.py --methods 'vqf*,madgwick*' --trials 01,24 --csv out.csv
    python bench/orientation_broad.py --ipin           # + the held-out phone walks (below)

``--ipin``: robustness on recordings the filter was not tuned on — the IPIN 2023 phone walks
(``../shared/data/ipin2023_t3``) through the hand-held pipeline (6-D orientation, as
:func:`strapdown.pdr.track_handheld` runs it): 75th-percentile checkpoint error with mekf's
gyro scale-factor states, without them (``gyro_scale_init=0``) and with Madgwick, and the final
learnt scale per axis.

``--ref-delay-ms D`` (diagnostic, not the BROAD protocol, whose delay is 0): score against the
optical reference delayed by ``D`` ms, i.e. the reference orientation at ``t − D``
(normalised linear interpolation between adjacent valid reference samples; samples whose
neighbours are not both valid are left out). At 300–430 °/s a 2.6 ms offset between the IMU and
the reference clocks is 1.4° of error common to every method (``bench/README.md``, round 7).

``--gyro-shift S`` (diagnostic, not the protocol): every method, ours and the peers, gets the
gyroscope moved by ``S`` samples along the line through each sample and the one before,
``g'ₖ = gₖ + S·(gₖ − gₖ₋₁)`` (causal; −0.5 is the trapezoid's mid-interval rate, +0.5 one
half-sample extrapolated ahead). It asks the reference-delay question from the IMU's side.
"""

from __future__ import annotations

import argparse
import csv
import fnmatch
import json
import os
import sys
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import strapdown  # noqa: E402
from _peers import Method, peer_methods  # noqa: E402
from strapdown import Recording, broad_scores  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"
IPIN = DATA.parent / "ipin2023_t3"

# Our methods: every name in strapdown.orientation.METHODS, the brief's baselines first, each
# 9-D and 6-D (a copy of the recording without magnetometer). Settings are the defaults except
# Madgwick at β = 0.12, the gain of the BROAD authors' own Madgwick baseline.
ORDER = ["mekf", "madgwick", "mahony", "complementary", "hybrid", "seed-kf", "tilt"]
SETTINGS: dict[str, dict] = {"madgwick": {"beta": 0.12}}


def load_trial(path: Path) -> Recording:
    rec = strapdown.load(path)
    if rec.truth is None or rec.truth.quat_wxyz is None or rec.truth.movement is None:
        raise ValueError(f"{path}: no optical reference / movement mask; not a BROAD trial")
    return rec


def delayed_reference(rec: Recording, delay_s: float) -> Recording:
    """``rec`` with its reference orientation (and validity) resampled at ``t − delay_s``."""
    from strapdown.orientation_eval import interpolate_quat

    tr = rec.truth
    q = np.array(tr.quat_wxyz, dtype=float)
    if tr.quat_valid is not None:
        q[~np.asarray(tr.quat_valid, dtype=bool)] = np.nan
    qi = interpolate_quat(rec.t, q, rec.t - delay_s)
    inside = np.isfinite(qi).all(axis=1)
    return replace(rec, truth=replace(tr, quat_wxyz=qi, quat_valid=inside))


def shifted_gyro(rec: Recording, samples: float) -> Recording:
    """``rec`` with its gyroscope moved by ``samples`` along the line through each sample and
    the one before (the first sample unchanged); a diagnostic of timing, not a filter."""
    g = np.asarray(rec.gyr, dtype=float)
    prev = np.vstack([g[:1], g[:-1]])
    return replace(rec, gyr=np.ascontiguousarray(g + samples * (g - prev)))


def without_mag(rec: Recording) -> Recording:
    return replace(rec, mag=None)


def our_methods() -> list[Method]:
    from strapdown.orientation import METHODS

    names = [n for n in ORDER if n in METHODS] + sorted(set(METHODS) - set(ORDER))
    rows = []
    for name in names:
        settings = SETTINGS.get(name, {})
        for dof in (9, 6):
            def run(rec: Recording, name=name, dof=dof, settings=settings) -> np.ndarray:
                r = rec if dof == 9 else without_mag(rec)
                return strapdown.estimate_orientation(r, method=name, **settings).quat_wxyz

            label = name + ("" if not settings else " " + ", ".join(
                f"{'β' if k == 'beta' else k}={v:g}" for k, v in settings.items()))
            note = f"estimate_orientation(method={name!r}" + "".join(
                f", {k}={v!r}" for k, v in settings.items()) + ")"
            rows.append(Method(f"{name}-{dof}d", label, "ours", dof, run, note))
            if name == "mekf":
                def run_off(rec: Recording, dof=dof) -> np.ndarray:
                    r = rec if dof == 9 else without_mag(rec)
                    return strapdown.estimate_orientation(r, method="mekf",
                                                          offline=True).quat_wxyz

                rows.append(Method(f"mekf-offline-{dof}d", "mekf offline", "ours", dof, run_off,
                                   "estimate_orientation(method='mekf', offline=True)"))
    return rows


def claimed_sigma_table(paths: list[Path]) -> str:
    """mekf's own claimed 1σ against its error per trial (causal, 9-D and 6-D): RMS error / RMS
    claimed σ over the scored samples (1 honest, < 1 conservative, > 1 overconfident);
    inclination σ = √(σ_east² + σ_north²), heading σ = σ_up (9-D only)."""
    lines = ["mekf's claimed 1σ against its error (RMS error / RMS claimed σ over the scored "
             "samples; 1 honest, < 1 conservative):",
             f"{'trial':36s} {'9-D incl':>9s} {'9-D head':>9s} {'6-D incl':>9s}"]
    ratios: list[list[float]] = []
    for p in paths:
        rec = load_trial(p)
        tr = rec.truth
        ok0 = np.asarray(tr.movement, bool)
        if tr.quat_valid is not None:
            ok0 &= np.asarray(tr.quat_valid, bool)
        row = []
        for r, parts in ((rec, ("inclination", "heading")), (without_mag(rec), ("inclination",))):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ori = strapdown.estimate_orientation(r, method="mekf")
            err = strapdown.orientation_errors(ori.quat_wxyz, tr.quat_wxyz)
            sig = np.degrees(ori.sigma)
            for part in parts:
                s = np.hypot(sig[:, 0], sig[:, 1]) if part == "inclination" else sig[:, 2]
                ok = ok0 & np.isfinite(err[part]) & np.isfinite(s) & (s > 0)
                row.append(float(np.sqrt(np.mean(err[part][ok] ** 2))
                                 / np.sqrt(np.mean(s[ok] ** 2))))
        ratios.append(row)
        lines.append(f"{p.stem[:36]:36s} " + " ".join(f"{x:9.2f}" for x in row))
    med = np.median(np.array(ratios), axis=0)
    lines.append(f"{'median':36s} " + " ".join(f"{x:9.2f}" for x in med))
    return "\n".join(lines)


def speed_table(paths: list[Path], repeats: int = 7) -> str:
    """Samples per second, best of ``repeats`` (interleaved), on the same arrays in this
    process: VQF's ``updateBatch`` 9-D against our causal 9-D batch (through the public Python
    call), and the many-recordings call on one thread against all cores."""
    import vqf

    from _peers import _arrays, _period

    recs = [load_trial(p) for p in paths]
    arrays = [_arrays(r, True) for r in recs]
    ref = np.random.default_rng(0).random(2_000_000)
    n = sum(len(r) for r in recs)
    cores = os.cpu_count() or 1
    runs = {
        "vqf": lambda: [vqf.VQF(_period(r)).updateBatch(g, a, m)
                        for r, (g, a, m) in zip(recs, arrays, strict=True)],
        "ours": lambda: [strapdown.estimate_orientation(r) for r in recs],
        "core": lambda: [strapdown._core.mekf_batch(strapdown.MekfSettings().to_core(), g, a, m,
                                                    t=r.t)
                         for r, (g, a, m) in zip(recs, arrays, strict=True)],
        "one": lambda: strapdown.estimate_orientation_many(recs, threads=1),
        "many": lambda: strapdown.estimate_orientation_many(recs, threads=cores),
        # The machine's own ceiling for the line above: the same GIL-free numpy work done once
        # per core, one after another against all at once (a VM's cores share caches and
        # hosts, so even this stays below cores× here).
        "ref_one": lambda: [np.sort(ref, kind="heapsort") for _ in range(cores)],
        "ref_many": lambda: _in_threads(lambda: np.sort(ref, kind="heapsort"), cores),
        # ... and for streaming work like a filter's (inputs read and outputs written once).
        "str_one": lambda: [_stream(ref) for _ in range(cores)],
        "str_many": lambda: _in_threads(lambda: _stream(ref), cores),
    }
    # Interleaved: every repeat times each call once, in turn, so that a load change on the
    # shared machine hits all of them alike; the best time of each counts.
    times = {k: float("inf") for k in runs}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(repeats):
            for k, f in runs.items():
                t0 = time.perf_counter()
                f()
                times[k] = min(times[k], time.perf_counter() - t0)
    v, ours, core, one, many = (n / times[k] for k in ("vqf", "ours", "core", "one", "many"))
    lines = [f"speed, {len(recs)} trials, {n} samples, best of {repeats}, samples/s:",
             f"  vqf.VQF.updateBatch 9-D                 {v:10.3g}",
             f"  mekf 9-D estimate_orientation           {ours:10.3g}  ({ours / v:.2f}x VQF)",
             f"  mekf 9-D _core.mekf_batch               {core:10.3g}  ({core / v:.2f}x VQF)",
             f"  estimate_orientation_many, 1 thread     {one:10.3g}",
             f"  estimate_orientation_many, {cores} cores     {many:10.3g}  "
             f"({many / one:.2f}x serial)",
             f"  machine ceiling (numpy heapsort, {cores} threads vs serial, same run)  "
             f"{times['ref_one'] / times['ref_many']:.2f}x",
             f"  machine ceiling (numpy streaming sin, {cores} threads vs serial, same run)  "
             f"{times['str_one'] / times['str_many']:.2f}x"]
    return "\n".join(lines)


def _stream(x: np.ndarray) -> None:
    for lo in range(0, len(x), 200_000):
        np.sin(np.sin(x[lo:lo + 200_000]))


def _in_threads(job, k: int) -> None:
    with ThreadPoolExecutor(k) as ex:
        list(ex.map(lambda _: job(), range(k)))


def trial_groups(data: Path, names: list[str]) -> dict[str, str]:
    """Trial name → ``"disturbed"`` / ``"undisturbed"`` (from trials.json, else from the name)."""
    info = {}
    meta = data / "trials.json"
    if meta.is_file():
        info = json.loads(meta.read_text())["trials"]
    out = {}
    for n in names:
        groups = info.get(n, {}).get("groups")
        if groups is None:
            groups = ["disturbed"] if "_disturbed_" in n else ["undisturbed"]
        out[n] = "disturbed" if "disturbed" in groups else "undisturbed"
    return out


def select(items: list, keys: list[str], patterns: str | None, what: str) -> list:
    if not patterns:
        return items
    pats = [p.strip() for p in patterns.split(",") if p.strip()]
    chosen = [it for it, k in zip(items, keys, strict=True)
              if any(fnmatch.fnmatch(k, p) or k.startswith(p) for p in pats)]
    if not chosen:
        raise SystemExit(f"no {what} matches {patterns!r}; choose from: {', '.join(keys)}")
    return chosen


def run_bench(data: Path, trial_paths: list[Path], methods: list[Method],
              ref_delay_s: float = 0.0, gyro_shift: float = 0.0) -> list[dict]:
    rows = []
    groups = trial_groups(data, [p.stem for p in trial_paths])
    for path in trial_paths:
        rec = load_trial(path)
        if ref_delay_s:
            rec = delayed_reference(rec, ref_delay_s)
        if gyro_shift:
            rec = shifted_gyro(rec, gyro_shift)
        tr = rec.truth
        print(f"{path.stem}: {len(rec)} samples, {rec.rate:.1f} Hz", file=sys.stderr, flush=True)
        for m in methods:
            error = ""
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                t0 = time.perf_counter()
                try:
                    quat = m.run(rec)
                    seconds = time.perf_counter() - t0
                    s = broad_scores(quat, tr.quat_wxyz, tr.movement, valid=tr.quat_valid)
                except Exception as exc:  # one failing method must not hide the others' rows
                    seconds = time.perf_counter() - t0
                    error = f"{type(exc).__name__}: {exc}"
                    print(f"  {m.key}: FAILED {error}", file=sys.stderr)
                    s = {"n_scored": 0, "total_rmse": float("nan"),
                         "heading_rmse": float("nan"), "inclination_rmse": float("nan")}
            for w in caught:
                print(f"  {m.key}: {w.category.__name__}: {w.message}", file=sys.stderr)
            if m.dof == 6:
                s["total_rmse"] = s["heading_rmse"] = float("nan")
            rows.append({"method": m.key, "label": m.label, "kind": m.kind, "dof": m.dof,
                         "trial": path.stem, "group": groups[path.stem],
                         "n_samples": len(rec), "n_scored": s["n_scored"],
                         "total_rmse": s["total_rmse"], "heading_rmse": s["heading_rmse"],
                         "inclination_rmse": s["inclination_rmse"], "seconds": seconds,
                         "error": error})
            # 6-D runs are scored on inclination only: their total is "—", not nan
            print(f"  {m.key:24s} total {fmt(s['total_rmse'], 6)}  incl "
                  f"{fmt(s['inclination_rmse'], 6)}  {seconds:6.2f} s", file=sys.stderr,
                  flush=True)
    return rows


def fmt(x: float, width: int = 6) -> str:
    return f"{x:{width}.2f}" if np.isfinite(x) else " " * (width - 1) + "—"


def table(rows: list[dict], methods: list[Method]) -> str:
    head = (f"{'method':34s} {'who':4s} {'D':>2s} | {'all: tot':>8s} {'head':>6s} {'incl':>6s} | "
            f"{'undist: tot':>11s} {'head':>6s} {'incl':>6s} | {'dist: tot':>9s} {'head':>6s} "
            f"{'incl':>6s} | {'worst (trial)':>14s} | {'samples/s':>10s}")
    lines = [head, "-" * len(head)]
    notes: list[str] = []
    for m in methods:
        mine = [r for r in rows if r["method"] == m.key]
        if not mine:
            continue

        def mean(key, group=None, mine=mine):
            v = [r[key] for r in mine if group is None or r["group"] == group]
            return float(np.mean(v)) if v else float("nan")

        failed = [r["trial"] for r in mine if r["error"]]
        if failed:
            notes.append(f"{m.key} failed on {len(failed)} trial(s) ({', '.join(failed)}); "
                         "its means are NaN (—), see stderr")
        worst_key = "total_rmse" if m.dof == 9 else "inclination_rmse"
        worst = max(mine, key=lambda r, k=worst_key: np.nan_to_num(r[k], nan=np.inf))
        speed = sum(r["n_samples"] for r in mine) / sum(r["seconds"] for r in mine)
        cells = []
        for g, widths in ((None, (8, 6, 6)), ("undisturbed", (11, 6, 6)),
                          ("disturbed", (9, 6, 6))):
            cells.append(" ".join(fmt(mean(k, g), w) for k, w in
                                  zip(("total_rmse", "heading_rmse", "inclination_rmse"), widths,
                                      strict=True)))
        tag = "ours" if m.kind == "ours" else "peer"
        worst_s = "—" if failed else f"{worst[worst_key]:.2f} ({worst['trial'][:2]})"
        speed_s = "—" if failed else f"{speed:.3g}"
        lines.append(f"{m.label[:34]:34s} {tag:4s} {m.dof:2d} | " + " | ".join(cells)
                     + f" | {worst_s:>14s} | {speed_s:>10s}")
    return "\n".join(lines + notes)


def ipin_table(folder: Path = IPIN) -> str:
    """Hand-held PDR on the IPIN phone walks: mekf with and without scale states, Madgwick."""
    from strapdown.pdr import checkpoint_errors, track_handheld

    variants = (("mekf", dict(orientation_method="mekf")),
                ("mekf no scale", dict(orientation_method="mekf",
                                       orientation_settings={"gyro_scale_init": 0.0})),
                ("madgwick", dict(orientation_method="madgwick")))
    lines = [f"{'IPIN walk (p75 checkpoint error, m)':40s}"
             + "".join(f"{n:>15s}" for n, _ in variants) + "   mekf 6-D scale (x, y, z) %"]
    for f in sorted(folder.glob("IPIN*.txt")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = strapdown.load(f)
            errs = []
            for _, kw in variants:
                r = track_handheld(rec, **kw)
                e = checkpoint_errors(rec, r.pos, r.floor, rotate=False)
                errs.append(float(np.percentile(e, 75)))
            m = strapdown.orientation.Mekf()
            m.run(rec.gyr, rec.acc, None, t=rec.t)
        sc = " ".join(f"{100 * v:+.2f}" for v in m.gyro_scale)
        lines.append(f"{f.stem:40s}" + "".join(f"{e:15.2f}" for e in errs) + f"   {sc}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DATA, help=f"BROAD folder (default {DATA})")
    ap.add_argument("--trials", help="comma-separated trial names, prefixes (01,24) or globs")
    ap.add_argument("--methods", help="comma-separated method keys, prefixes or globs "
                                      "(e.g. 'vqf*,madgwick-9d')")
    ap.add_argument("--csv", type=Path, help="write the per-trial table here")
    ap.add_argument("--quick", action="store_true", help="first 3 trials only")
    ap.add_argument("--list", action="store_true", help="list method keys and trials, then exit")
    ap.add_argument("--ipin", action="store_true",
                    help=f"also the hand-held PDR on the IPIN phone walks in {IPIN}")
    ap.add_argument("--no-speed", action="store_true",
                    help="skip the speed comparison (VQF vs mekf, serial vs parallel)")
    ap.add_argument("--ref-delay-ms", type=float, default=0.0,
                    help="diagnostic: score against the reference delayed by this many ms "
                         "(BROAD protocol: 0)")
    ap.add_argument("--gyro-shift", type=float, default=0.0, metavar="S",
                    help="diagnostic: feed every method the gyroscope moved by S samples "
                         "(linear through the previous sample; protocol: 0)")
    args = ap.parse_args(argv)

    if not args.data.is_dir():
        print(f"error: BROAD data folder not found: {args.data} (use --data)", file=sys.stderr)
        return 2
    paths = sorted(args.data.glob("*.mat"))
    if not paths:
        print(f"error: no .mat trials in {args.data}", file=sys.stderr)
        return 2
    methods = peer_methods() + our_methods()
    if args.list:
        for m in methods:
            print(f"{m.key:24s} {m.kind:4s} {m.dof}-D  {m.label}  [{m.note}]")
        print("trials:", ", ".join(p.stem for p in paths))
        return 0
    paths = select(paths, [p.stem for p in paths], args.trials, "trial")
    if args.quick:
        paths = paths[:3]
    methods = select(methods, [m.key for m in methods], args.methods, "method")

    started = time.perf_counter()
    try:
        rows = run_bench(args.data, paths, methods, args.ref_delay_ms / 1000.0, args.gyro_shift)
    except ValueError as exc:  # a trial strapdown.load rejects: its message names file and field
        print(f"error: {exc}", file=sys.stderr)
        return 2
    n_dist = len({r["trial"] for r in rows if r["group"] == "disturbed"})
    print(f"\nBROAD, {len(paths)} trials ({len(paths) - n_dist} undisturbed, {n_dist} disturbed), "
          f"{args.data}; RMSE in degrees, mean over trials; 6-D rows scored on inclination only; "
          "worst = largest per-trial total RMSE (inclination for 6-D)"
          + (f"; DIAGNOSTIC: reference delayed by {args.ref_delay_ms:g} ms (not the protocol)"
             if args.ref_delay_ms else "")
          + (f"; DIAGNOSTIC: gyroscope moved by {args.gyro_shift:g} samples (not the protocol)"
             if args.gyro_shift else ""))
    print(table(rows, methods))
    print("\nrows:")
    for m in methods:
        print(f"  {m.key:24s} {m.note}")
    if any(m.key.startswith("mekf") for m in methods):
        print()
        print(claimed_sigma_table(paths))
    if not args.no_speed:
        print()
        print(speed_table(paths))
    if args.ipin:
        print()
        if IPIN.is_dir():
            print(ipin_table())
        else:
            print(f"IPIN walks not found at {IPIN}: skipped")
    wall = time.perf_counter() - started
    print(f"strapdown {strapdown.__version__}; bench wall time {wall:.0f} s")
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"per-trial table written to {args.csv}")
    return 1 if any(r["error"] for r in rows) else 0


if __name__ == "__main__":
    raise SystemExit(main())
