"""Calibration benchmark (issue 4): simulator scenarios with known truth, the report's methods
beside the fits, Allan deviation against allantools, and the field-norm spread on real data.

    python bench/calibration.py              # every table (~1 min)
    python bench/calibration.py --seeds 3    # fewer simulator seeds (quicker)
    python bench/calibration.py --no-real    # simulator tables only
    python bench/calibration.py --data /path/to/shared/data

Simulator tables are medians (and worst case) over ``--seeds`` seeds; each seed draws its own
error model (the issue's ranges) and its own noise. See bench/README.md for the protocol.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import allantools
import numpy as np
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.calibration import CalibrationWarning, allan_deviation
from strapdown.simulate import ImuModel, MagModel, Motion, SensorModel

G = 9.80665
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _wxyz(r: Rotation) -> np.ndarray:
    return np.roll(r.as_quat(), 1, axis=-1)


# ------------------------------------------------------------------------ accelerometer

def acc_model(rng: np.random.Generator) -> SensorModel:
    """Scale errors 2–3 % (random sign), misalignment ~0.6° (lower triangle), bias 40–80 mg,
    ICM-20948 noise (230 µg/√Hz)."""
    scale = rng.uniform(0.02, 0.03, 3) * rng.choice([-1, 1], 3)
    mis = np.zeros((3, 3))
    mis[np.tril_indices(3, -1)] = rng.choice([-1, 1], 3) * np.radians(rng.uniform(0.5, 0.7, 3))
    bias = rng.uniform(0.04, 0.08, 3) * rng.choice([-1, 1], 3) * G
    return SensorModel(noise_density=230e-6 * G, bias=bias, scale=scale, misalignment=mis)


SIX = np.array([[np.sqrt(.5), 0, -np.sqrt(.5), 0], [np.sqrt(.5), 0, np.sqrt(.5), 0],
                [np.sqrt(.5), np.sqrt(.5), 0, 0], [np.sqrt(.5), -np.sqrt(.5), 0, 0],
                [1, 0, 0, 0], [0, 1, 0, 0]], float)


def tilt_rms(apply, acc: SensorModel, n: int = 1000) -> float:
    """RMS angle ° between the corrected and the true gravity over random attitudes
    (noise-free readings: only the calibration's error)."""
    test = Rotation.random(n, random_state=12345)
    up = test.inv().apply([0, 0, 1.0])
    c = apply(G * up @ acc.matrix().T + acc.bias)
    cosang = np.sum(c * up, axis=1) / np.linalg.norm(c, axis=1)
    return float(np.sqrt(np.mean(np.degrees(np.arccos(np.clip(cosang, -1, 1))) ** 2)))


def accel_table(seeds: int) -> list[str]:
    rows = {"uncalibrated": [], "six-side (eq 3.24), 6 faces": [],
            "multi-position, 18 poses": [], "multi-position, 9 poses": []}
    for s in range(seeds):
        rng = np.random.default_rng(100 + s)
        acc = acc_model(rng)
        model = ImuModel(acc=acc, mag=None)
        rows["uncalibrated"].append(tilt_rms(lambda a: a, acc))
        six = sd.simulate(Motion.static_poses(SIX, hold=5.0, move=1.5), model, 100, seed=s)
        cal = sd.calibrate_accelerometer(six.acc, six.t, method="six-side")
        rows["six-side (eq 3.24), 6 faces"].append(tilt_rms(cal.apply, acc))
        for k in (18, 9):
            q = _wxyz(Rotation.random(k, random_state=200 + s))
            rec = sd.simulate(Motion.static_poses(q, hold=3.0, move=1.5), model, 100, seed=s)
            cal = sd.calibrate_accelerometer(rec.acc, rec.t)
            rows[f"multi-position, {k} poses"].append(tilt_rms(cal.apply, acc))
    out = ["### Accelerometer: tilt error after calibration (simulator)", "",
           f"Scale 2–3 %, misalignment 0.5–0.7°, bias 40–80 mg, 230 µg/√Hz noise, 100 Hz; "
           f"rests of 3 s (six-side: 5 s per face). RMS over 1000 random attitudes, {seeds} "
           "seeds. Target: multi-position 18 poses ≤ 0.05° RMS.", "",
           "| method | median tilt RMS (°) | worst seed (°) |", "|---|---:|---:|"]
    for k, v in rows.items():
        out.append(f"| {k} | {np.median(v):.4f} | {np.max(v):.4f} |")
    return out


# ------------------------------------------------------------------------- magnetometer

def mag_model(rng: np.random.Generator) -> ImuModel:
    """50 µT, 60° dip, 0.3 µT noise; hard iron ±40 µT; a general soft iron: scale ±6 %, cross
    terms ±4 % (not symmetric)."""
    soft = np.eye(3) + np.diag(rng.uniform(-0.06, 0.06, 3))
    off = ~np.eye(3, dtype=bool)
    soft[off] = rng.uniform(-0.04, 0.04, 6)
    mag = MagModel(noise_rms=0.3, hard_iron=rng.uniform(-40, 40, 3), soft_iron=soft)
    return ImuModel(acc=SensorModel(noise_density=230e-6 * G), mag=mag, field_uT=50.0,
                    dip_deg=60.0)


_A = np.radians(np.linspace(-45, 45, 7))
_E = np.array([[y, p, r] for r in _A for p in _A for y in np.radians(np.arange(0, 360, 15))])
TEST = Rotation.from_euler("ZYX", _E)
LEVEL = Rotation.from_euler("Z", np.radians(np.arange(0, 360, 5))[:, None])


def heading_errors(cal, model: ImuModel, test: Rotation = TEST) -> np.ndarray:
    """|heading error| ° of a compass tilt-compensated with the true attitude, noise-free."""
    b = test.inv().apply(model.field_enu())
    raw = b @ model.mag.soft_iron.T + model.mag.hard_iron
    nav = test.apply(cal.apply(raw))
    return np.degrees(np.abs(np.arctan2(nav[:, 0], nav[:, 1])))


MAG_METHODS = {
    "min/max (eq 3.26)": dict(method="min-max"),
    "report 2-D xy (eq 3.26–3.32)": dict(method="report-2d", plane="xy"),
    "ellipsoid (mag only)": dict(method="ellipsoid"),
    "ellipsoid + accelerometer": dict(method="ellipsoid", use_acc=True),
}
TARGETS = {"sphere": 0.15, "tilt_band": 0.35, "cap": 0.5}


def mag_table(seeds: int) -> list[str]:
    res: dict[tuple[str, str], list] = {}
    for s in range(seeds):
        model = mag_model(np.random.default_rng(300 + s))
        for kind in ("sphere", "tilt_band", "cap", "planar"):
            rec = sd.simulate(Motion.rotation_sequence(kind, 61, move=0.5, seed=400 + s),
                              model, 10, seed=s)
            mag, acc = rec.mag[:300], rec.acc[:300]
            for name, kw in MAG_METHODS.items():
                kw = dict(kw)
                a = acc if kw.pop("use_acc", False) else None
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", CalibrationWarning)
                    try:
                        cal = sd.calibrate_magnetometer(mag, a, **kw)
                    except sd.CalibrationError:
                        res.setdefault((kind, name), []).append(("refused", np.nan, np.nan))
                        continue
                label = ("3-D" if cal.valid_3d else "level-only" if cal.level_only
                         else "not 3-D")
                err = np.median(heading_errors(cal, model))
                lvl = np.median(heading_errors(cal, model, LEVEL))
                res.setdefault((kind, name), []).append((label, err, lvl))
    out = ["### Magnetometer: heading error after calibration (simulator)", "",
           "50 µT field, 60° dip, 0.3 µT noise, 300 samples (10 Hz along a 61-attitude tour), "
           "hard iron ±40 µT, general (non-symmetric) soft iron (scale ±6 %, cross terms ±4 %). "
           "Heading error of a compass tilt-compensated with the true attitude: median over "
           "attitudes with roll/pitch up to ±45° (7×7×24), then median (worst) over "
           f"{seeds} seeds; 'level' scores yaw-only attitudes. Verdict: what the result "
           "says of itself (3-D valid / level-only / not 3-D / refused), most common over seeds.",
           "", "| data | method | verdict | heading median (°) | worst seed (°) | level (°) "
           "| target |", "|---|---|---|---:|---:|---:|---:|"]
    for (kind, name), v in res.items():
        labels = [x[0] for x in v]
        verdict = max(set(labels), key=labels.count)
        e = np.array([x[1] for x in v], float)
        lv = np.array([x[2] for x in v], float)
        tgt = TARGETS.get(kind)
        tgt_s = f"≤ {tgt}" if tgt and "accelerometer" in name else ""
        if kind == "planar" and "ellipsoid" in name:
            tgt_s = "refuse / level-only"
        if np.all(np.isnan(e)):
            out.append(f"| {kind} | {name} | {verdict} | — | — | — | {tgt_s} |")
        else:
            out.append(f"| {kind} | {name} | {verdict} | {np.nanmedian(e):.3f} | "
                       f"{np.nanmax(e):.3f} | {np.nanmedian(lv):.3f} | {tgt_s} |")
    return out


# ------------------------------------------------------------------------------- Allan

def allan_table() -> list[str]:
    gyr = SensorModel(noise_density=np.radians(0.015), bias_random_walk=2e-5,
                      bias_instability=np.radians(5 / 3600), bias_tau=50.0)
    rec = sd.simulate(Motion.static_poses([[1.0, 0, 0, 0]], hold=3600.0),
                      ImuModel(gyr=gyr, mag=None), 100, seed=1)
    x = rec.gyr[:, 0]
    taus = np.logspace(-2, np.log10(1500), 40)
    t0 = time.perf_counter()
    t_ours, d_ours = allan_deviation(x, 100.0, taus=taus)
    t1 = time.perf_counter()
    t_peer, d_peer, _, _ = allantools.oadev(x, rate=100.0, data_type="freq", taus=t_ours)
    t2 = time.perf_counter()
    rel = np.abs(d_ours / d_peer - 1)
    noise = sd.calibration.gyro_noise(rec.gyr, 100.0)
    return ["### Gyroscope: overlapping Allan deviation against allantools", "",
            f"1 h static at 100 Hz (ICM-20948 white noise 0.015 °/s/√Hz = "
            f"{np.radians(0.015):.3e} rad/s/√Hz, rate random walk 2e-5 rad/s/√s, Gauss–Markov "
            "bias 5 °/h, τ 50 s), x axis, 40 log-spaced τ from 0.01 to 1500 s. Target: ≤ 1 %.",
            "", "| | strapdown (Rust) | allantools |", "|---|---:|---:|",
            f"| time (s) | {t1 - t0:.3f} | {t2 - t1:.3f} |",
            f"| max relative difference | {rel.max():.2e} | — |",
            f"| ARW read-off (rad/s/√Hz), true {np.radians(0.015):.3e} | "
            f"{noise.arw[0]:.3e} | — |",
            f"| RRW read-off (rad/s/√s), true 2e-5 | {noise.rrw[0]:.2e} | — |",
            f"| bias instability read-off (°/h) | {noise.bias_instability_deg_h[0]:.2f} | — |"]


# --------------------------------------------------------------------------- real data

def _real_files(data: Path) -> list[Path]:
    files = sorted((data / "broad").glob("*undisturbed*rotation*.mat"))[:4]
    files += sorted((data / "broad").glob("*magnet*.mat"))[:1]
    files += sorted((data / "foot_gx5" / "raw").glob("SensorConnectData_*.csv"))[:2]
    files += sorted((data / "xio_gait" / "x-imu").glob("*.csv"))
    return files


def real_table(data: Path) -> list[str]:
    out = ["### Real data: spread of the field norm, raw and calibrated", "",
           "Calibrated on the first half of each recording (3000 samples evenly spaced, "
           "accelerometer joint fit), scored on the second half: std of |B| as % of its "
           "mean. BROAD 'magnet' trials have a real disturbance; foot and x-IMU walks are "
           "mostly level.", "",
           "| recording | samples | raw |B| (µT) | raw spread | calibrated spread | method "
           "| verdict | coverage |", "|---|---:|---:|---:|---:|---|---|---:|"]
    for f in _real_files(data):
        try:
            rec = sd.load(f)
        except Exception as e:  # a reader failure is a row, not the end of the bench
            out.append(f"| {f.name} | — | read error: {type(e).__name__} | | | | | |")
            continue
        if rec.mag is None:
            continue
        ok = np.all(np.isfinite(rec.mag), axis=1) & np.all(np.isfinite(rec.acc), axis=1)
        m, a = rec.mag[ok], rec.acc[ok]
        half = len(m) // 2
        pick = np.linspace(0, half - 1, min(3000, half)).astype(int)
        raw_n = np.linalg.norm(m[half:], axis=1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CalibrationWarning)
            try:
                cal = sd.calibrate_magnetometer(m[pick], a[pick])
            except sd.CalibrationError as e:
                # the refusal is the answer; min/max (eq 3.26) shows what a naive fit gives,
                # so its own field-strength check is off here
                mm = sd.calibrate_magnetometer(m[pick], method="min-max", field_range=None)
                cn = np.linalg.norm(mm.apply(m[half:]), axis=1)
                reason = str(e).split(":")[1].strip()
                out.append(f"| {f.parent.name}/{f.name} | {len(m)} | {raw_n.mean():.1f} | "
                           f"{100 * raw_n.std() / raw_n.mean():.2f} % | "
                           f"({100 * cn.std() / cn.mean():.2f} % min/max) | "
                           f"ellipsoid refused: {reason} | refused | "
                           f"{mm.coverage:.2f} |")
                continue
        cn = np.linalg.norm(cal.apply(m[half:]), axis=1)
        if cal.level_only:
            # a level-only result scores the horizontal component only
            verdict = "level-only"
        else:
            verdict = "3-D" if cal.valid_3d else "not 3-D"
        out.append(f"| {f.parent.name}/{f.name} | {len(m)} | {raw_n.mean():.1f} | "
                   f"{100 * raw_n.std() / raw_n.mean():.2f} % | "
                   f"{100 * cn.std() / cn.mean():.2f} % | {cal.method} | {verdict} | "
                   f"{cal.coverage:.2f} |")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--no-real", action="store_true")
    p.add_argument("--data", type=Path, default=DATA)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    for table in (accel_table(args.seeds), mag_table(args.seeds), allan_table()):
        print("\n".join(table) + "\n", flush=True)
    if not args.no_real:
        if not args.data.exists():
            print(f"no data folder at {args.data}: real-data table skipped", file=sys.stderr)
        else:
            print("\n".join(real_table(args.data)) + "\n")
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
