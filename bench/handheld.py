"""Hand-held navigation bench: strapdown's PDR beside a plain step-and-heading baseline and
plain double integration, on the shared IPIN 2023 track-3 and Microsoft indoor traces.

Protocols (../shared/data/README.md): only the first checkpoint (position, floor, lat/lon) is
given. IPIN: error at each later POSI time = horizontal distance + 15 m per floor wrong,
pooled 75th percentile over all walks. Microsoft: error at each later waypoint after the best
2-D rotation about the first waypoint, pooled 75th percentile.

Methods (one configuration for every walk):
- ``ours``: ``strapdown.pdr.track_handheld`` with default settings; ``ours-no-HDE`` the same
  without heuristic drift elimination (ablation); ``ours-mag-untrust`` with the magnetometer
  never trusted for heading (``mag_trust=False``, ablation); ``ours-raw-freq`` with every
  step's frequency taken at face value (``gait_cv=None``, ablation); ``ours-phone-ori`` the
  same pipeline on the phone's own orientation (Android rotation vector) instead of our filter
  (comparison);
- ``baseline``: peaks of the 3 Hz low-passed acceleration norm (≥ 0.3 s apart, above g + 0.5),
  Weinberg length K = 0.47, heading from Madgwick 9-D (gyro + magnetometer), walking direction
  = phone direction (y axis), floors by rounding the barometric height to the textbook
  3.75 m floor height;
- ``baseline-phone``: the same with the phone's own orientation (Android rotation vector);
- ``strapdown``: plain double integration (``strapdown.navigation.track(mode="strapdown")``,
  when that module is present); also its error 10 s and 30 s after the start;
- ``ours-mekf``: ours with the multiplicative EKF (6-D) as the PDR's attitude filter instead
  of Madgwick (the choice of default);
- ``calib-LOO`` (Microsoft only, an extra column, not the headline): ours with a per-user
  ``step_scale`` from ``calibrate_step_length`` on the *other* Microsoft traces (the
  polyline length through their waypoints as the known walk length; mean of their scales),
  scored on this one (leave-one-out).

After the table, a per-trace decomposition of the Microsoft errors (ours and baseline): as
is; with each leg's length taken from the waypoints (what remains is heading error); with
each leg's direction taken from the waypoints (what remains is step-length error); with the
one best scale for the trace (the most any per-user calibration could give). Then the
"heading only" error of several heading sources on our own steps and step lengths (only the
heading differs): ours, Madgwick 9-D (the baseline's), mekf 9-D, the phone's rotation vector,
and our 6-D attitude with a constant magnetometer reference and no drift elimination.

Last, the round-12 diagnostic "Rest-to-rest legs" (``strapdown.pdr.legs``): the distance
integrated between two rests with zero velocity at both ends against the waypoints' straight
distance (Microsoft; the truth only judges) and our step model's chord over the same steps,
per leg and pooled for each rest threshold at ×0.5 / ×2 and for several attitudes.

Run: ``python bench/handheld.py`` (prints a table; exit 1 if a method fails on a walk).
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

import strapdown as sd
from strapdown.pdr import calibrate_step_length, checkpoint_errors, track_handheld
from strapdown.pdr.legs import rest_legs
from strapdown.pdr.uncertainty import claim_parts
from strapdown.rotations import quat_rotate

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
G = 9.80665
CHI2_2_95 = -2.0 * np.log(0.05)  # 95 % quantile of χ² with 2 degrees of freedom
SHIFTS = (-0.6, -0.3, 0.0, 0.3, 0.6)
# Rest-to-rest leg integration (round 12): the attitude the acceleration is rotated with, and
# the rest detector's thresholds at their defaults and ×0.5 / ×2.
LEG_VARIANTS = [("ours", {}), ("ours", {"acc_sd": 0.2}), ("ours", {"acc_sd": 0.8}),
                ("ours", {"window_s": 0.2}), ("ours", {"window_s": 0.8}),
                ("ours", {"gyr_max": 1.5}), ("ours", {"gyr_max": 6.0}),
                ("ours", {"step_clear_s": 0.1}), ("ours", {"step_clear_s": 0.4}),
                ("gyro-levelled", {}), ("gyro-levelled", {"gyr_max": 0.5, "acc_sd": 0.3}),
                ("mekf offline", {}), ("mekf offline", {"acc_sd": 0.2}),
                ("mekf offline", {"acc_sd": 0.8}), ("phone", {})]


def _lp(x: np.ndarray, fs: float, fc: float) -> np.ndarray:
    return np.asarray(sd._core.pdr_lowpass(np.ascontiguousarray(x, dtype=np.float64), fs, fc))


def baseline(rec, quat=None) -> np.ndarray:
    """Positions (N, 2) of the plain step-and-heading baseline from the first checkpoint."""
    cp = rec.truth.checkpoints
    t = rec.t
    fs = rec.rate
    if quat is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            quat = sd.estimate_orientation(rec, method="madgwick").quat_wxyz
    an = _lp(np.linalg.norm(rec.acc, axis=1) - G, fs, 3.0)
    peaks = []
    for i in range(1, len(an) - 1):
        if an[i] > 0.5 and an[i] > an[i - 1] and an[i] >= an[i + 1]:
            if peaks and t[i] - t[peaks[-1]] < 0.3:
                if an[i] > an[peaks[-1]]:
                    peaks[-1] = i
                continue
            peaks.append(i)
    i0 = int(np.searchsorted(t, cp.t[0]))
    peaks = np.array([p for p in peaks if p > i0], dtype=np.int64)
    lengths = np.asarray(sd._core.pdr_weinberg(np.ascontiguousarray(an), peaks.astype(np.uint64),
                                               0.47, int(1.5 * fs), int(0.3 * fs)))
    ey = quat_rotate(quat, np.tile([0.0, 1.0, 0.0], (len(t), 1)))
    psi = np.arctan2(ey[:, 1], ey[:, 0])[peaks]
    xy0 = np.asarray(cp.pos[0], dtype=np.float64)[:2]
    xy = np.vstack([xy0, xy0 + np.cumsum(np.column_stack([lengths * np.cos(psi),
                                                          lengths * np.sin(psi)]), axis=0)])
    ts = np.concatenate([[t[max(i0, 0)]], t[peaks]])
    return np.column_stack([np.interp(t, ts, xy[:, 0]), np.interp(t, ts, xy[:, 1])])


def baseline_floors(rec) -> np.ndarray | None:
    """Floors of the baseline: the 0.2 Hz low-passed barometric height relative to the start,
    rounded to whole floors of the textbook 3.75 m."""
    if rec.pressure is None:
        return None
    p = rec.pressure.copy()
    fin = np.isfinite(p)
    p[~fin] = np.interp(rec.t[~fin], rec.t[fin], p[fin])
    h = _lp(sd.baro.pressure_to_height(p), rec.rate, 0.2)
    i0 = int(np.searchsorted(rec.t, rec.truth.checkpoints.t[0]))
    return np.round((h - h[i0]) / 3.75).astype(np.int64)


def errors(rec, xy: np.ndarray, floor_rel: np.ndarray | None, kind: str) -> np.ndarray:
    """The dataset's protocol (``strapdown.pdr.checkpoint_errors``): rotation about the first
    waypoint for Microsoft, 15 m per floor wrong for IPIN."""
    return checkpoint_errors(rec, xy, floor_rel, rotate=(kind == "ms"))


def strapdown_track(rec):
    try:
        from strapdown import navigation
    except ImportError:
        return None
    i0 = int(np.searchsorted(rec.t, rec.truth.checkpoints.t[0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = navigation.track(rec.slice(i0, len(rec)), mode="strapdown")
    xy = np.full((len(rec), 2), np.nan)
    xy[i0:] = tr.pos[:, :2] - tr.pos[0, :2] + np.asarray(rec.truth.checkpoints.pos[0])[:2]
    xy[:i0] = xy[i0]
    return xy


def _rot_errors(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Errors at ref[1:] after the best rotation of ``est`` about ref[0] (Microsoft)."""
    a, b = est[1:] - ref[0], ref[1:] - ref[0]
    za, zb = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]
    sm = np.sum(zb * np.conj(za))
    return np.abs(za * (np.exp(1j * np.angle(sm)) if abs(sm) > 0 else 1.0) - zb)


def decompose(rec, xy: np.ndarray) -> dict[str, np.ndarray]:
    """Microsoft waypoint errors of ``xy`` (N, 2) split by cause: ``as is``; ``heading only``
    (every leg between waypoints rescaled to the waypoints' length, so only its direction is
    wrong); ``length only`` (every leg turned onto the waypoints' direction, so only its
    length is wrong); ``best scale`` (the whole track scaled by the one factor in 0.5–2 that
    minimises the 75th percentile: the most a per-user calibration could give)."""
    cp = rec.truth.checkpoints
    idx = np.clip(np.searchsorted(rec.t, cp.t), 0, len(rec) - 1)
    ref = np.asarray(cp.pos, dtype=np.float64)[:, :2]
    est = np.asarray(xy, dtype=np.float64)[idx]
    dr, de = np.diff(ref, axis=0), np.diff(est, axis=0)
    lr, le = np.linalg.norm(dr, axis=1), np.linalg.norm(de, axis=1)
    le_safe = np.where(le > 0, le, 1.0)
    head = np.vstack([ref[0], ref[0] + np.cumsum(de * (lr / le_safe)[:, None], axis=0)])
    length = np.vstack([ref[0], ref[0] + np.cumsum(dr * (le / lr)[:, None], axis=0)])
    scaled = min((_rot_errors(ref[0] + (est - ref[0]) * k, ref)
                  for k in np.linspace(0.5, 2.0, 151)), key=lambda e: np.percentile(e, 75))
    return {"as is": _rot_errors(est, ref), "heading only": _rot_errors(head, ref),
            "length only": _rot_errors(length, ref), "best scale": scaled}


def _azimuth_y(q: np.ndarray) -> np.ndarray:
    ey = quat_rotate(q, np.tile([0.0, 1.0, 0.0], (len(q), 1)))
    return np.unwrap(np.arctan2(ey[:, 1], ey[:, 0]))


def heading_sources(rec, r) -> dict[str, np.ndarray]:
    """Positions (N, 2) with our steps and step lengths (``r``, a ``HandheldResult``) but each
    step's heading from another source (the y axis's azimuth averaged over the step's
    interval, as our pipeline does, no drift elimination): the baseline's Madgwick 9-D, the
    mekf 9-D (gated magnetometer), the phone's rotation vector, and our 6-D attitude with a
    constant magnetometer reference and no HDE. Only the heading differs between them, so
    their "heading only" errors compare the heading sources alone."""
    t = rec.t
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        src = {"Madgwick 9-D": _azimuth_y(sd.estimate_orientation(rec, method="madgwick")
                                          .quat_wxyz),
               "mekf 9-D": _azimuth_y(sd.estimate_orientation(rec, method="mekf").quat_wxyz),
               "phone": _azimuth_y(rec.truth.extra["phone_quat_wxyz"]),
               "ours 6-D, no HDE": _azimuth_y(r.quat_wxyz)}
    i0 = int(np.searchsorted(t, r.start.t)) if r.start.t is not None else 0
    w = int(1.5 * rec.rate)
    out = {"ours": r.pos[:, :2]}
    for name, psi in src.items():
        h, prev = [], i0
        for p in r.steps_index:
            a = max(prev, p - w)
            h.append(np.angle(np.mean(np.exp(1j * psi[a:p + 1]))))
            prev = p
        h = np.asarray(h)
        xy0 = np.asarray(r.start.pos, dtype=np.float64)[:2]
        L = r.steps_length
        xy = np.vstack([xy0, xy0 + np.cumsum(np.column_stack([L * np.cos(h), L * np.sin(h)]),
                                             axis=0)])
        ts = np.concatenate([[t[i0]], t[r.steps_index]])
        out[name] = np.column_stack([np.interp(t, ts, xy[:, 0]), np.interp(t, ts, xy[:, 1])])
    return out


def _known_length(rec) -> tuple[object, float]:
    """The stretch from the first to the last waypoint and the polyline length through the
    waypoints (m): a walk of known length for ``calibrate_step_length``."""
    cp = rec.truth.checkpoints
    i0, i1 = np.clip(np.searchsorted(rec.t, [cp.t[0], cp.t[-1]]), 0, len(rec))
    ref = np.asarray(cp.pos, dtype=np.float64)[:, :2]
    return rec.slice(int(i0), int(i1) + 1), float(np.sum(np.linalg.norm(np.diff(ref, axis=0),
                                                                         axis=1)))


def loo_scales(recs: list) -> list[float]:
    """For each recording, the mean ``step_scale`` calibrated on all the others."""
    scales = []
    for r in recs:
        part, dist = _known_length(r)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scales.append(calibrate_step_length(part, dist).step_scale)
    return [float(np.mean(scales[:k] + scales[k + 1:])) for k in range(len(recs))]



def gait_checks(rec, r) -> dict[str, object]:
    """Diagnostics of a Microsoft trace's steps against its waypoints (the truth is used only
    here, to judge, never by the method): ``count`` our steps and an independent count, the
    cycles of the Hilbert phase of the 1–3 Hz band-passed vertical acceleration where its
    envelope exceeds a quarter of the walking level; ``stops`` how many waypoints the walker
    stands still at (the envelope falls below a quarter of the walking level within 1.5 s of
    the tap) and the median time from the tap to the envelope's minimum; ``spm_cv`` the spread
    (SD/mean) across legs of the true leg length per step, with the leg's straight length and
    with it corrected by the leg's curvature from our own step headings (|Σ unit steps| / n);
    ``shift`` the waypoints' positions on our track (for the time-shift check);
    ``head_sd`` the SD over legs of the leg chord's heading error after the scoring
    rotation (a changing phone-to-walking offset would show here)."""
    from scipy.signal import butter, hilbert, sosfiltfilt

    cp = rec.truth.checkpoints
    t, fs = rec.t, rec.rate
    v = quat_rotate(r.quat_wxyz, rec.acc)[:, 2] - G
    z = hilbert(sosfiltfilt(butter(4, [1.0, 3.0], btype="band", fs=fs, output="sos"), v))
    env = np.abs(z)
    level = float(np.median(env[r.steps_index])) if len(r.steps_index) else 0.0
    dph = np.diff(np.unwrap(np.angle(z)), prepend=0.0)
    dph[env <= 0.25 * level] = 0.0
    i0, i1 = np.searchsorted(t, [cp.t[0], cp.t[-1]])
    cycles = float(dph[i0 + 1:i1 + 1].sum() / (2 * np.pi))
    ts, H = r.steps_t, r.steps_heading
    n_ours = int(((ts > cp.t[0]) & (ts <= cp.t[-1])).sum())
    stops, lag = 0, []
    for tw in cp.t[1:]:
        m = (t > tw - 1.5) & (t < tw + 1.5)
        if m.any() and env[m].min() < 0.25 * level:
            stops += 1
            lag.append(float(t[m][np.argmin(env[m])] - tw))
    ref = np.asarray(cp.pos, dtype=np.float64)[:, :2]
    d = np.linalg.norm(np.diff(ref, axis=0), axis=1)
    straight, curved = [], []
    for k in range(len(cp) - 1):
        m = (ts > cp.t[k]) & (ts <= cp.t[k + 1])
        n = int(m.sum())
        if n:
            chord = abs(np.sum(np.exp(1j * H[m]))) / n
            straight.append(d[k] / n)
            curved.append(d[k] / (n * chord))
    idx = np.clip(np.searchsorted(t, cp.t), 0, len(t) - 1)
    est = r.pos[idx, :2]
    a, b = est[1:] - ref[0], ref[1:] - ref[0]
    za, zb = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]
    rot = np.exp(1j * np.angle(np.sum(zb * np.conj(za))))
    de, dr = np.diff(est, axis=0), np.diff(ref, axis=0)
    herr = np.degrees(np.angle((de[:, 0] + 1j * de[:, 1]) * rot
                               * np.conj(dr[:, 0] + 1j * dr[:, 1])))

    def cv(x):
        x = np.asarray(x)
        return float(x.std() / x.mean()) if len(x) > 1 else float("nan")

    return {"count": (n_ours, cycles), "stops": (stops, len(cp) - 1,
                                                 float(np.median(lag)) if lag else float("nan")),
            "spm_cv": (cv(straight), cv(curved)), "head_sd": float(np.std(herr)),
            "steps_m": (float(np.min(straight)), float(np.max(straight)))}


def shifted_errors(rec, r, shift_s: float) -> np.ndarray:
    """Microsoft errors of our track with every waypoint time but the first moved by
    ``shift_s`` s (later if positive): how much hand-tapped waypoint times could matter."""
    cp = rec.truth.checkpoints
    tt = np.asarray(cp.t, dtype=np.float64).copy()
    tt[1:] += shift_s
    est = np.column_stack([np.interp(tt, rec.t, r.pos[:, k]) for k in range(2)])
    return _rot_errors(est, np.asarray(cp.pos, dtype=np.float64)[:, :2])


def claim_rows(rec, r, kind: str) -> dict[str, np.ndarray]:
    """Our claimed horizontal 1σ (``pos_std``, east and north combined) at each checkpoint
    after the first, beside the horizontal error there by the dataset's protocol (IPIN: no
    floor penalty, the claim is horizontal; Microsoft: after the rotation about the first
    waypoint), and the claim's length and heading parts alone and whole (``claim_parts``, at
    the last step before the checkpoint, before the running maximum)."""
    cp = rec.truth.checkpoints
    idx = np.clip(np.searchsorted(rec.t, cp.t), 0, len(rec) - 1)[1:]
    e = checkpoint_errors(rec, r.pos, None, rotate=(kind == "ms"), floor_penalty_m=0.0)
    sh = np.hypot(r.pos_std[idx, 0], r.pos_std[idx, 1])
    parts = claim_parts(r)
    k = np.searchsorted(r.steps_index, idx, side="right") - 1
    out = {"e": e, "sigma": sh}
    for name in ("length", "heading", "all"):
        out[name] = np.where(k >= 0, parts[name][np.maximum(k, 0)], 0.0)
    return out


def _claim_line(name: str, c: dict[str, np.ndarray]) -> str:
    e, s = c["e"], c["sigma"]
    ok = s > 0
    e, s = e[ok], s[ok]
    if not len(e):
        return f"{name[:44]:44s} {'-':>4s}"
    rms = lambda x: float(np.sqrt(np.mean(np.asarray(x) ** 2)))  # noqa: E731
    inside = float(np.mean(e ** 2 <= CHI2_2_95 * s ** 2 / 2))
    return (f"{name[:44]:44s} {len(e):4d} {rms(e):8.2f} {rms(s):8.2f} {rms(e) / rms(s):8.2f} "
            f"{100 * inside:6.0f} % {rms(c['length'][ok]):8.2f} {rms(c['heading'][ok]):8.2f} "
            f"{rms(c['all'][ok]):8.2f}")


def print_claims(claims: dict[str, list[tuple[str, dict]]]) -> None:
    """The claimed-σ table: per walk and pooled per dataset, RMS error over RMS claimed σ_h
    (1 honest, < 1 conservative, > 1 overconfident) and the share within the 95 % circle
    (1.73 σ_h, the circular Gaussian's)."""
    print()
    print("How far off, claimed (pos_std) against the error at the checkpoints (protocols "
          "above; IPIN horizontal only): RMS error / RMS claimed σ_h (1 honest, < 1 "
          "conservative, > 1 overconfident), share inside the claimed 95 % circle, and the "
          "RMS of the claim's length and heading parts alone and of the whole claim before "
          "its running maximum")
    print(f"{'walk':44s} {'n':>4s} {'RMS e m':>8s} {'RMS σ m':>8s} {'e/σ':>8s} "
          f"{'in 95%':>8s} {'σ length':>8s} {'σ head':>8s} {'σ no max':>8s}")
    for kind, rows in claims.items():
        for name, c in rows:
            print(_claim_line(name, c))
        if rows:
            pooled = {k: np.concatenate([c[k] for _, c in rows]) for k in rows[0][1]}
            print(_claim_line(f"pooled {kind}", pooled))


def leg_rows(rec, r, quat: np.ndarray, gyro_legs: bool = False, **kw) -> list[dict]:
    """Rest-to-rest legs of ``rec`` (``strapdown.pdr.legs.rest_legs`` on our steps ``r``, the
    acceleration rotated by ``quat``): the integrated distance, our step model's chord over
    the same steps (|Σ L·e^(iH)|, m), and, where both rests lie within 2 s of waypoints, the
    waypoints' straight distance (truth, only to judge; NaN otherwise)."""
    legs = rest_legs(rec.t, rec.acc, rec.gyr, quat, r.steps_index, gyro_legs=gyro_legs, **kw)
    cp = rec.truth.checkpoints if rec.truth is not None else None
    t = rec.t
    rows = []
    for leg in legs:
        m = (r.steps_index > leg.i0) & (r.steps_index < leg.i1)
        model = float(abs(np.sum(r.steps_length[m] * np.exp(1j * r.steps_heading[m]))))
        true, wp = float("nan"), ""
        if cp is not None and len(cp) > 1:
            ja, jb = (int(np.argmin(np.abs(cp.t - t[i]))) for i in (leg.i0, leg.i1))
            if jb > ja and abs(cp.t[ja] - t[leg.i0]) < 2 and abs(cp.t[jb] - t[leg.i1]) < 2:
                ref = np.asarray(cp.pos, dtype=np.float64)[:, :2]
                true, wp = float(np.linalg.norm(ref[jb] - ref[ja])), f"{ja}-{jb}"
        rows.append({"t0": t[leg.i0] - t[0], "t1": t[leg.i1] - t[0], "T": leg.duration_s,
                     "steps": leg.steps, "wp": wp, "true": true, "int": leg.distance_m,
                     "model": model, "drift": float(np.linalg.norm(leg.drift_m_s[:2])),
                     "drift_disp": leg.drift_disp_m, "tilt": leg.rest_tilt_deg,
                     "gyro_tilt": leg.gyro_tilt_deg})
    return rows


def _ratio_stats(x: list[float]) -> str:
    """Median and robust spread (1.4826·MAD of the log, as a factor) of ratios."""
    x = np.asarray([v for v in x if np.isfinite(v) and v > 0])
    if not len(x):
        return f"{'-':>5s} {'-':>6s}"
    e = np.log(x)
    spread = np.exp(1.4826 * np.median(np.abs(e - np.median(e))))
    return f"{np.exp(np.median(e)):5.2f} ×{spread:5.2f}"


def print_legs(legs: dict[tuple, dict[str, list[dict]]], ms_names: list[str]) -> None:
    """The round-12 leg diagnostic: every Microsoft leg with the default detector and our
    attitude, then per variant the pooled ratios (Microsoft against the waypoints, IPIN
    against our step model)."""
    print()
    print("Rest-to-rest legs (round 12 diagnostic; truth only judges): distance integrated "
          "between two rests with zero velocity at both ends (D_int) against the waypoints' "
          "straight distance and our step model's chord over the same steps; the velocity "
          "the plain integral ended with (removed), the displacement that removal took, the "
          "attitude's tilt at the rests against their specific force (for the gyro-levelled "
          "attitude: the tilt the gyroscope alone gathered from one levelled rest to the "
          "next); the tilt column of the pooled table is the median over all legs, both sets")
    print(f"{'trace':10s} {'t s':>11s} {'T s':>5s} {'steps':>5s} {'wp':>4s} {'true m':>6s} "
          f"{'D_int':>6s} {'model':>6s} {'v_end':>6s} {'removed':>7s} {'tilt °':>6s}")
    for name in ms_names:
        for row in legs[LEG_VARIANTS[0][0], tuple(LEG_VARIANTS[0][1].items())].get(name, []):
            print(f"{name[:8]:10s} {row['t0']:5.1f}-{row['t1']:<5.1f} {row['T']:5.1f} "
                  f"{row['steps']:5d} {row['wp']:>4s} {row['true']:6.2f} {row['int']:6.2f} "
                  f"{row['model']:6.2f} {row['drift']:6.2f} {row['drift_disp']:7.2f} "
                  f"{row['tilt']:6.1f}")
    print("pooled per variant (median ratio ×robust spread factor; Microsoft legs matched to "
          "waypoints; IPIN legs against our model's chord)")
    print(f"{'attitude, detector':34s} {'MS legs':>7s} {'D_int/true':>12s} "
          f"{'model/true':>12s} {'removed/D_int':>13s} {'tilt °':>6s} {'IPIN legs':>9s} "
          f"{'D_int/model':>12s}")
    for (att, kw), per in legs.items():
        ms = [row for n in ms_names for row in per.get(n, []) if row["true"] > 0.5]
        ip = [row for n, rows in per.items() if n not in ms_names for row in rows]
        name = att + (" " + ", ".join(f"{k}={v:g}" for k, v in kw) if kw else "")
        rem = np.median([row["drift_disp"] / max(row["int"], 1e-3) for row in ms]) if ms \
            else float("nan")
        key = "gyro_tilt" if att == "gyro-levelled" else "tilt"
        allrows = [row for rows in per.values() for row in rows]
        tilt = np.median([row[key] for row in allrows]) if allrows else float("nan")
        print(f"{name:34s} {len(ms):7d} {_ratio_stats([x['int'] / x['true'] for x in ms]):>12s} "
              f"{_ratio_stats([x['model'] / x['true'] for x in ms]):>12s} {rem:13.1f} "
              f"{tilt:6.1f} {len(ip):9d} "
              f"{_ratio_stats([x['int'] / x['model'] for x in ip if x['model'] > 0]):>12s}")


def main() -> int:
    sets = [("ipin", sorted((DATA / "ipin2023_t3").glob("IPIN*.txt"))),
            ("ms", sorted((DATA / "ms_indoor").glob("F*/*.txt")))]
    if not any(f for _, f in sets):
        print(f"no data under {DATA}")
        return 2
    methods = ["ours", "ours-no-HDE", "ours-mag-untrust", "ours-raw-freq", "ours-phone-ori",
               "ours-mekf", "baseline", "baseline-phone", "strapdown", "calib-LOO"]
    pooled = {(k, m): [] for k, _ in sets for m in methods}
    drift = {10: [], 30: []}
    failed = 0
    floors_ok = []
    times = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ms_recs = [sd.load(f) for f in dict(sets)["ms"]]
    loo = dict(zip(dict(sets)["ms"], loo_scales(ms_recs) if len(ms_recs) > 1 else [],
                   strict=False))
    decomp = []
    claims: dict[str, list[tuple[str, dict]]] = {"IPIN": [], "Microsoft": []}
    heads: list[dict[str, np.ndarray]] = []
    checks: list[tuple[str, dict, dict]] = []
    legs: dict[tuple, dict[str, list[dict]]] = {(a, tuple(kw.items())): {}
                                                for a, kw in LEG_VARIANTS}
    print(f"{'walk':44s} {'dur s':>6s} " + " ".join(f"{m:>16s}" for m in methods)
          + "   (75th percentile, m)")
    for kind, files in sets:
        for f in files:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rec = sd.load(f)
            row = {}
            for m in methods:
                try:
                    if m == "ours":
                        t0 = time.perf_counter()
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            r = track_handheld(rec)
                        times.append((rec.duration, time.perf_counter() - t0))
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            att = {"ours": r.quat_wxyz, "gyro-levelled": r.quat_wxyz,
                                   "phone": rec.truth.extra["phone_quat_wxyz"],
                                   "mekf offline": sd.estimate_orientation(
                                       rec.gyr, rec.acc, None, t=rec.t, method="mekf",
                                       offline=True).quat_wxyz}
                            for a, kw in LEG_VARIANTS:
                                legs[a, tuple(kw.items())][f.name] = leg_rows(
                                    rec, r, att[a], gyro_legs=a == "gyro-levelled", **kw)
                        e = errors(rec, r.pos, r.floor, kind)
                        claims["Microsoft" if kind == "ms" else "IPIN"].append(
                            (f.name, claim_rows(rec, r, kind)))
                        if kind == "ms":
                            decomp.append((f.name, decompose(rec, r.pos[:, :2]),
                                           decompose(rec, baseline(rec))))
                            heads.append({k: decompose(rec, xy)["heading only"]
                                          for k, xy in heading_sources(rec, r).items()})
                            checks.append((f.name, gait_checks(rec, r),
                                           {d: shifted_errors(rec, r, d) for d in SHIFTS}))
                        cp = rec.truth.checkpoints
                        if cp.floor is not None and len(set(cp.floor.tolist())) > 1:
                            idx = np.clip(np.searchsorted(rec.t, cp.t), 0, len(rec) - 1)
                            floors_ok.append((f.name, int(np.sum(
                                r.floor[idx] + cp.floor[0] == cp.floor)), len(cp)))
                    elif m == "ours-no-HDE":
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            r = track_handheld(rec, hde=False)
                        e = errors(rec, r.pos, r.floor, kind)
                    elif m in ("ours-mag-untrust", "ours-raw-freq"):
                        kw = ({"mag_trust": False} if m == "ours-mag-untrust"
                              else {"gait_cv": None})
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            r = track_handheld(rec, **kw)
                        e = errors(rec, r.pos, r.floor, kind)
                    elif m == "ours-phone-ori":
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            r = track_handheld(rec,
                                               orientation=rec.truth.extra["phone_quat_wxyz"])
                        e = errors(rec, r.pos, r.floor, kind)
                    elif m == "ours-mekf":
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            r = track_handheld(rec, orientation_method="mekf")
                        e = errors(rec, r.pos, r.floor, kind)
                    elif m == "calib-LOO":
                        if f not in loo:
                            row[m] = "-"
                            continue
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            r = track_handheld(rec, step_scale=loo[f])
                        e = errors(rec, r.pos, r.floor, kind)
                    elif m == "baseline":
                        e = errors(rec, baseline(rec), baseline_floors(rec), kind)
                    elif m == "baseline-phone":
                        e = errors(rec, baseline(rec, rec.truth.extra["phone_quat_wxyz"]),
                                   baseline_floors(rec), kind)
                    else:
                        xy = strapdown_track(rec)
                        if xy is None:
                            row[m] = "n/a"
                            continue
                        e = errors(rec, xy, None, kind)
                        cp = rec.truth.checkpoints
                        i0 = int(np.searchsorted(rec.t, cp.t[0]))
                        for s_ in (10, 30):
                            j = int(np.searchsorted(rec.t, rec.t[i0] + s_))
                            if j < len(rec):
                                drift[s_].append(float(np.linalg.norm(xy[j] - xy[i0])))
                    pooled[(kind, m)].append(e)
                    row[m] = f"{np.percentile(e, 75):.2f}"
                except Exception as ex:  # a failing method is reported, not fatal
                    failed += 1
                    row[m] = "FAIL"
                    print(f"  {m} on {f.name}: {type(ex).__name__}: {ex}", file=sys.stderr)
            print(f"{f.name[:44]:44s} {rec.duration:6.0f} "
                  + " ".join(f"{row[m]:>16s}" for m in methods))
    print()
    print("pooled 75th percentile")
    for kind, _ in sets:
        cells = []
        for m in methods:
            es = pooled[(kind, m)]
            cells.append(f"{np.percentile(np.concatenate(es), 75):.2f}" if es else "n/a")
        name = {"ipin": "IPIN (15 m per floor wrong)",
                "ms": "Microsoft (rotation about 1st)"}[kind]
        print(f"{name:44s} {'':6s} " + " ".join(f"{c:>16s}" for c in cells))
    for name, ok, n in floors_ok:
        print(f"floors right on {name}: {ok}/{n}")
    print_claims(claims)
    if drift[10]:
        print(f"plain double integration: displacement from the start after 10 s "
              f"{np.median(drift[10]):.1f} m, after 30 s {np.median(drift[30]):.1f} m (median "
              "over walks; no truth between checkpoints, so not an error)")
    if decomp:
        parts = list(decomp[0][1])
        print()
        print("Microsoft errors by cause (75th percentile, m; ours / baseline): legs rescaled "
              "to the waypoints' length leave the heading error, legs turned onto their "
              "direction leave the length error")
        print(f"{'trace':30s} " + " ".join(f"{p:>14s}" for p in parts))
        for name, o, b in decomp:
            print(f"{name[:30]:30s} " + " ".join(
                f"{np.percentile(o[p], 75):6.2f}/{np.percentile(b[p], 75):<7.2f}" for p in parts))
        print(f"{'pooled':30s} " + " ".join(
            f"{np.percentile(np.concatenate([o[p] for _, o, _ in decomp]), 75):6.2f}/"
            f"{np.percentile(np.concatenate([b[p] for _, _, b in decomp]), 75):<7.2f}"
            for p in parts))
        print()
        print("Heading sources on our steps and step lengths (heading only, 75th percentile, m; "
              "per trace, then pooled)")
        for k in heads[0]:
            print(f"{k:30s} " + " ".join(f"{np.percentile(h[k], 75):6.2f}" for h in heads)
                  + f"   pooled {np.percentile(np.concatenate([h[k] for h in heads]), 75):.2f}")
        print("calib-LOO step scales: " + ", ".join(f"{k.name[:8]} {v:.2f}"
                                                     for k, v in loo.items()))
        print()
        print("Microsoft steps against the waypoints (diagnostic; the truth judges, the method "
              "never sees it): our steps / an independent count (Hilbert phase cycles of the "
              "vertical acceleration); waypoints where the walker stands still / all, median "
              "time from the tap to standing; true leg length per step min–max and its spread "
              "over legs, straight and corrected by the leg's curvature from our headings; SD "
              "over legs of the leg's heading error after the scoring rotation")
        print(f"{'trace':30s} {'steps':>12s} {'stops':>7s} {'tap→still s':>11s} "
              f"{'m/step':>10s} {'CV straight':>11s} {'CV curved':>9s} {'head SD °':>9s}")
        for name, c, _ in checks:
            n, cyc = c["count"]
            k, kk, lag = c["stops"]
            print(f"{name[:30]:30s} {n:5d}/{cyc:<6.1f} {k:3d}/{kk:<3d} {lag:+11.2f} "
                  f"{c['steps_m'][0]:4.2f}–{c['steps_m'][1]:<5.2f} {c['spm_cv'][0]:11.0%} "
                  f"{c['spm_cv'][1]:9.0%} {c['head_sd']:9.0f}")
        print("waypoint times moved by (s): " + "  ".join(
            f"{d:+.1f}: {np.percentile(np.concatenate([e[d] for _, _, e in checks]), 75):.2f}"
            for d in SHIFTS) + "  (pooled 75th percentile of ours)")
    print_legs(legs, [f.name for f in dict(sets)["ms"]])
    d = sum(a for a, _ in times)
    s = sum(b for _, b in times)
    print(f"ours: {s * 1000:.0f} ms for {d:.0f} s of walks = {s / d * 300 * 1000:.0f} ms per "
          "5-minute walk (2 shared cores, noisy)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
