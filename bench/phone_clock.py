"""Do the phones' gyroscope and accelerometer streams share a clock? (round 16)

Per recording of ../shared/data/ipin2023_t3 and ../shared/data/ms_indoor, as the readers
deliver them (gyroscope and magnetometer interpolated onto the accelerometer's stamps), with
``strapdown.pdr.clock`` (sign: offset > 0 = the gyroscope's stamps are late):

- ``acc pivot``: gyroscope against the accelerometer, the relation ``df/dt = −ω × f`` with the
  linear acceleration of a phone turned about a fixed pivot (lever arm fitted), on the IPIN
  logs' initial waving (detected: 1 s RMS rate above 2 rad/s within the first 60 s); the
  offset ± its standard error from 4 segments, the energy fraction explained (at the best
  shift / at none) and the lever arm; also the offset with the low-pass at 1.5 / 5 Hz
  instead of 3 (a real clock offset does not depend on it) and on the walk after the waving;
- ``acc dir``: the plain direction relation (no linear acceleration; samples with
  ``| |f| − g | < 1`` m/s²), correlation;
- ``mag dir``: gyroscope against the (Android-calibrated) magnetometer, correlation;
- gyro 3×3 matrix fit on the waving against the magnetometer and against the accelerometer
  (pivot): eigenvalues of the symmetric factor, axis misalignment, fit before → after;
- Microsoft only: TYPE_GYROSCOPE against TYPE_GYROSCOPE_UNCALIBRATED minus its drift columns
  (lag, correlation, gain and phase of TYPE_GYROSCOPE over the uncalibrated stream by band).

``--sensitivity``: ``bench/handheld.py`` re-run with the gyroscope delayed by −80…+80 ms on
every walk (does the pipeline's accuracy, or the rest-to-rest tilt, depend on the clock?), and
once with the IPIN logs read with ``gyro_time_offset_s="auto"`` (the measured correction).

Run: ``python bench/phone_clock.py [--sensitivity]``.
"""

from __future__ import annotations

import runpy
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

import strapdown as sd
from strapdown.pdr.clock import fit_gyro_matrix, gyro_offset, stream_lag, waving_span

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SHIFTS_S = (-0.08, -0.04, 0.0, 0.04, 0.08)


def ms_uncalibrated(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """TYPE_GYROSCOPE_UNCALIBRATED of a Microsoft trace: t (s), rate minus drift (rad/s)."""
    rows = []
    for ln in path.read_text(encoding="utf-8").splitlines():
        p = ln.split("\t")
        if len(p) >= 8 and p[1] == "TYPE_GYROSCOPE_UNCALIBRATED":
            rows.append([float(x) for x in (p[0], *p[2:8])])
    a = np.asarray(rows)
    return a[:, 0] / 1000.0, a[:, 1:4] - a[:, 4:7]


def ms(x: float) -> str:
    return f"{x * 1e3:+6.1f}" if np.isfinite(x) else "   nan"


def off(o) -> str:
    flag = "!" if o.at_bound else " "
    return f"{ms(o.offset_s)}±{abs(o.uncertainty_s) * 1e3:4.1f}{flag}"


def band(sl, lo: float, hi: float) -> str:
    k = (sl.freq_hz >= lo) & (sl.freq_hz < hi)
    return f"{np.mean(sl.gain[k]):.2f}/{np.mean(sl.phase_deg[k]):+4.0f}°"


def main() -> int:
    files = sorted((DATA / "ipin2023_t3").glob("IPIN*.txt")) + sorted(
        (DATA / "ms_indoor").glob("*/*.txt"))
    if not files:
        print(f"no recordings under {DATA}")
        return 1
    print("Gyroscope time offset against the accelerometer and magnetometer (ms; > 0: gyro "
          "stamps late; ± standard error of 4 segments; ! = at the ±300 ms search bound)")
    head = (f"{'recording':<22}{'phone':<16}{'span s':>12}  {'acc pivot':>13} {'expl.':>10} "
            f"{'lever m':>19}  {'1.5 Hz':>6} {'5 Hz':>6} {'walk':>6}  {'acc dir':>13} "
            f"{'r':>5}  {'mag dir':>13} {'r':>5}")
    print(head)
    mats = []
    for f in files:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = sd.load(f)
        name = f.name.replace("IPIN2023_T3_Training", "")[:21]
        span = waving_span(rec.t, rec.gyr)
        use = span if span is not None else (float(rec.t[0]), float(rec.t[-1]))
        t, a, g, m = rec.t, rec.acc, rec.gyr, rec.mag
        piv = gyro_offset(t, a, t, g, reference="acc", span_s=use)
        alt = [gyro_offset(t, a, t, g, reference="acc", span_s=use, cutoff_hz=c).offset_s
               for c in (1.5, 5.0)]
        walk = (gyro_offset(t, a, t, g, reference="acc", span_s=(use[1] + 3, t[-1])).offset_s
                if span is not None else float("nan"))
        drc = gyro_offset(t, a, t, g, reference="acc", model="direction", span_s=use)
        mag = gyro_offset(t, m, t, g, reference="mag", span_s=use)
        lev = " ".join(f"{x:+.3f}" for x in piv.lever_arm_m)
        print(f"{name:<22}{rec.sensor[:15]:<16}{use[0] - t[0]:5.0f}–{use[1] - t[0]:<5.0f}  "
              f"{off(piv)} {piv.fit:.2f}/{piv.fit_at_zero:.2f} {lev:>19}  {ms(alt[0])} "
              f"{ms(alt[1])} {ms(walk)}  {off(drc)} {drc.fit:5.2f}  {off(mag)} {mag.fit:5.2f}")
        mats.append((name, rec, use, mag.offset_s, piv.offset_s))
    print("(Microsoft traces have no waving: their 'acc pivot' is fitted on the walk, where "
          "the body's own acceleration breaks the pivot model; not a measurement.)")

    print("\nGyroscope 3×3 matrix on the same span (M = I: no scale/axis error against that "
          "sensor; eigenvalues of the symmetric factor, misalignment °, fit before → after)")
    print(f"{'recording':<22}{'against magnetometer':>44}   {'against accelerometer (pivot)':>44}")
    for name, rec, use, mag_off, acc_off in mats:
        cells = []
        for ref, o in (("mag", mag_off), ("acc", acc_off)):
            if ref == "acc" and "ms_indoor" in rec.source:
                cells.append("— (no waving: walk)")
                continue
            fm = fit_gyro_matrix(rec.t, rec.mag if ref == "mag" else rec.acc, rec.t, rec.gyr,
                                 reference=ref, offset_s=o, span_s=use)
            sc = " ".join(f"{x:.3f}" for x in fm["scale"])
            cells.append(f"{sc} {fm['misalignment_deg']:4.1f}° {fm['fit_identity']:.3f}→"
                         f"{fm['fit']:.3f}")
        print(f"{name:<22}{cells[0]:>44}   {cells[1]:>44}")

    print("\nMicrosoft: TYPE_GYROSCOPE against TYPE_GYROSCOPE_UNCALIBRATED − drift (lag ms, > 0: "
          "TYPE_GYROSCOPE late; gain/phase of TYPE_GYROSCOPE over the uncalibrated by band)")
    print(f"{'trace':<22}{'lag':>7} {'corr':>6}  {'0.3–3 Hz':>11} {'3–8 Hz':>11} "
          f"{'8–13 Hz':>11} {'13–18 Hz':>11} {'18–25 Hz':>11}")
    for f in files:
        if "ms_indoor" not in str(f):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = sd.load(f)
        tu, gu = ms_uncalibrated(f)
        sl = stream_lag(tu, gu, rec.t, rec.gyr)
        bands = " ".join(f"{band(sl, lo, hi):>11}" for lo, hi in
                         ((0.3, 3), (3, 8), (8, 13), (13, 18), (18, 25.1)))
        print(f"{f.name[:21]:<22}{ms(sl.offset_s):>7} {sl.corr:6.3f}  {bands}")
    return 0


def sensitivity() -> int:
    """bench/handheld.py with the gyroscope delayed by each of SHIFTS_S (one process each)."""
    keys = ("IPIN (15 m", "Microsoft (rotation", "floors right", "ours      ",
            "gyro-levelled     ")
    print("bench/handheld.py with the gyroscope delayed by D on every walk (its reading at t "
          "is the file's at t − D); pooled p75 m, and the rest-to-rest rows (tilt ° is the "
          "column after removed/D_int)")
    runs = [(f"D = {d * 1e3:+.0f} ms", ["--run-shifted", str(d)]) for d in SHIFTS_S]
    runs.append(("IPIN read with gyro_time_offset_s='auto' (measured per log)", ["--run-auto"]))
    for label, args in runs:
        out = subprocess.run([sys.executable, __file__, *args], capture_output=True,
                             text=True, check=False).stdout
        print(f"== {label}")
        for ln in out.splitlines():
            if ln.startswith(keys) and "pooled" not in ln:
                print("   " + " ".join(ln.split()))
    return 0


def run_shifted(d: float | None) -> None:
    """bench/handheld.py in this process with ``sd.load`` delaying the gyroscope by ``d`` s,
    or (``d`` None) reading IPIN logs with ``gyro_time_offset_s="auto"``."""
    orig = sd.load

    def load(path, *a, **k):
        if d is None:
            if "ipin" in str(path):
                k["gyro_time_offset_s"] = "auto"
            return orig(path, *a, **k)
        rec = orig(path, *a, **k)
        rec.gyr = np.column_stack([np.interp(rec.t - d, rec.t, rec.gyr[:, i])
                                   for i in range(3)])
        return rec

    sd.load = load
    sys.argv = [str(Path(__file__).with_name("handheld.py"))]
    runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    if "--run-shifted" in sys.argv:
        run_shifted(float(sys.argv[sys.argv.index("--run-shifted") + 1]))
    elif "--run-auto" in sys.argv:
        run_shifted(None)
    elif "--sensitivity" in sys.argv:
        sys.exit(sensitivity())
    else:
        sys.exit(main())
