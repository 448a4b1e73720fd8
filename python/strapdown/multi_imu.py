"""Several IMUs on one rigid body fused into the readings of one virtual IMU (report §4.3,
"combined tracking": its three IMUs on one board were combined to average out noise).

:func:`fuse_imus` takes one :class:`~strapdown.Recording` per IMU and returns one Recording
in the reference IMU's frame, on its time base:

1. time: each IMU's clock offset to the reference is estimated by cross-correlating the
   rotation-rate magnitudes |ω| (independent of how the IMUs are mounted), sub-sample by a
   parabola through the correlation peak; then every IMU is resampled onto the reference's
   time stamps (linear interpolation; a faster IMU is first averaged over each reference
   interval through its running integral, so nothing aliases);
2. rest phases (every IMU still for ≥ ``min_rest_s``) give each IMU's gyro bias (interpolated
   between rest phases, so slow bias drift is followed) and its white noise σ per sensor;
3. mounting: the rotation of each IMU into the reference frame is the least-squares
   (Wahba/Kabsch, SVD) fit of its bias-corrected angular rates to the reference's over the
   moving samples, centred so a leftover constant bias does not bias the fit. The residual and
   the rotation's 1σ uncertainty (from the Fisher information of the fit) are reported; the fit
   is refused when the motion turns about fewer than two axes;
4. average: gyroscopes and accelerometers rotated into the reference frame, weighted by
   1/σ² (so the fused white noise is 1/√(Σ 1/σᵢ²)); magnetometers only when the caller says
   they are calibrated (``mag=True``), since uncalibrated hard/soft iron differs per sensor.

Accelerometers at different places on a rotating board read different specific forces: by
ω×(ω×r) + α×r for an offset r. With ``lever_arm_m`` (each IMU's position relative to the
reference IMU, reference frame, m) that term is removed before averaging, using the fused ω
and its derivative; without it the term is left in and its size per metre of offset is
reported (``meta["fusion"]["lever_term_per_m"]``, the 99th percentile of |α| + |ω|² in
m/s² per m of offset): on the simulated report walk ~6 m/s²/m, i.e. peaks of ~0.2 m/s² for
IMUs 3 cm apart, brief (turns, wobble) and mostly removed by an orientation filter's
accelerometer low-pass; give the lever arms when they are known.

Units: s, rad/s, m/s², µT. Rotations: quaternions [w, x, y, z], here IMU frame → reference
IMU frame.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import correlate
from scipy.spatial.transform import Rotation

from .recording import Recording

__all__ = ["FusionError", "FusionWarning", "fuse_imus"]


class FusionError(ValueError):
    """Recordings that cannot be fused (no overlap, no gyroscope, too little motion...)."""


class FusionWarning(UserWarning):
    """A fusion that went ahead with a repair or an assumption (named in the message)."""


#: Rest: every axis of the gyro within this RMS of its local mean, rad/s (≈ 1.7 °/s) ...
REST_GYR_RAD_S = 0.03
#: ... and of the accelerometer, m/s², over windows of ``REST_WINDOW_S`` s.
REST_ACC_MS2 = 0.1
REST_WINDOW_S = 0.5
#: Noisier sensors: the thresholds grow with the quietest stretch's RMS, up to this factor.
REST_MAX_FACTOR = 5.0


def _name(rec: Recording, i: int) -> str:
    return f"recording {i} ({rec.sensor or 'sensor'}{', ' + rec.source if rec.source else ''})"


def _check(recs: Sequence[Recording]) -> None:
    if isinstance(recs, Recording) or len(recs) < 1:
        raise FusionError("fuse_imus: give a list of Recordings (one per IMU)")
    for i, r in enumerate(recs):
        if not isinstance(r, Recording):
            raise FusionError(f"fuse_imus: item {i} is a {type(r).__name__}, expected a "
                              "Recording")
        if len(r) < 10:
            raise FusionError(f"fuse_imus: {_name(r, i)} has {len(r)} samples; need ≥ 10")
        if r.gyr is None or not np.isfinite(r.gyr).any():
            raise FusionError(f"fuse_imus: {_name(r, i)} has no gyroscope readings (gyr is "
                              "missing or all NaN); the mounting and the time offset are "
                              "found from the angular rates")
        if r.acc is None or not np.isfinite(r.acc).any():
            raise FusionError(f"fuse_imus: {_name(r, i)} has no accelerometer readings")
        dt = np.diff(r.t)
        if not np.all(np.isfinite(r.t)) or np.any(dt <= 0):
            k = int(np.argmax(~(dt > 0))) + 1 if np.any(~(dt > 0)) else 0
            raise FusionError(f"fuse_imus: {_name(r, i)}: time stamps must be finite and "
                              f"strictly increasing (sample {k}: t={float(r.t[k])!r} s)")


def _usable(rec: Recording) -> np.ndarray:
    ok = np.isfinite(rec.gyr).all(axis=1) & np.isfinite(rec.acc).all(axis=1)
    return ok if rec.valid is None else ok & np.asarray(rec.valid, bool)


def _resample(t_src: np.ndarray, x: np.ndarray, ok: np.ndarray, t_dst: np.ndarray
              ) -> np.ndarray:
    """``x`` (N,3) at ``t_src`` onto ``t_dst``: linear interpolation, or for a source more than
    1.5× faster, the mean over each destination interval (box filter through the running
    integral, which keeps the integral of the signal — the angle, the velocity). NaN where
    the nearest source sample is unusable."""
    src_dt = float(np.median(np.diff(t_src)))
    dst_dt = float(np.median(np.diff(t_dst)))
    xs = np.where(ok[:, None], x, 0.0)
    if dst_dt > 1.5 * src_dt:
        integ = np.concatenate([np.zeros((1, 3)), np.cumsum(
            0.5 * (xs[1:] + xs[:-1]) * np.diff(t_src)[:, None], axis=0)])
        edges = np.concatenate([[t_dst[0] - dst_dt / 2], 0.5 * (t_dst[1:] + t_dst[:-1]),
                                [t_dst[-1] + dst_dt / 2]])
        edges = np.clip(edges, t_src[0], t_src[-1])
        ie = np.column_stack([np.interp(edges, t_src, integ[:, j]) for j in range(3)])
        width = np.diff(edges)
        out = np.diff(ie, axis=0) / np.where(width > 0, width, np.nan)[:, None]
    else:
        out = np.column_stack([np.interp(t_dst, t_src, xs[:, j]) for j in range(3)])
    near = np.clip(np.searchsorted(t_src, t_dst), 1, len(t_src) - 1)
    bad = ~(ok[near] & ok[near - 1])
    out[bad] = np.nan
    return out


def _rest_mask(gyr: np.ndarray, acc: np.ndarray, rate: float, min_rest_s: float) -> np.ndarray:
    """Samples inside a rest phase of at least ``min_rest_s`` s (all axes quiet)."""
    w = max(3, int(round(REST_WINDOW_S * rate)))

    def local_rms(x):
        x = np.nan_to_num(x, nan=1e3)  # unusable samples are not rest
        m = uniform_filter1d(x, w, axis=0, mode="nearest")
        v = uniform_filter1d((x - m) ** 2, w, axis=0, mode="nearest")
        return np.sqrt(np.maximum(v, 0.0)).max(axis=1)

    rg, ra = local_rms(gyr), local_rms(acc)
    # A noisier sensor is still at rest at 3× its quietest stretch (up to REST_MAX_FACTOR ×
    # the fixed thresholds, so that a recording without rest does not call motion rest).
    thr_g = np.clip(3 * np.nanpercentile(rg, 2), REST_GYR_RAD_S,
                    REST_MAX_FACTOR * REST_GYR_RAD_S)
    thr_a = np.clip(3 * np.nanpercentile(ra, 2), REST_ACC_MS2, REST_MAX_FACTOR * REST_ACC_MS2)
    quiet = (rg < thr_g) & (ra < thr_a)
    # Keep only runs of ≥ min_rest_s.
    edges = np.flatnonzero(np.diff(np.concatenate([[0], quiet.astype(int), [0]])))
    out = np.zeros_like(quiet)
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        # The window reaches w/2 samples into the motion on each side: leave those out.
        a, b = a + w // 2, b - w // 2
        if b - a >= min_rest_s * rate:
            out[a:b] = True
    return out


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _bias_series(t: np.ndarray, gyr: np.ndarray, rest: np.ndarray) -> np.ndarray | None:
    """Gyro bias (N,3) rad/s: the mean of each rest phase, linear in time between them."""
    segs = _segments(rest)
    if not segs:
        return None
    tc = np.array([t[a:b].mean() for a, b in segs])
    bc = np.array([np.nanmean(gyr[a:b], axis=0) for a, b in segs])
    return np.column_stack([np.interp(t, tc, bc[:, j]) for j in range(3)])


def _rest_sigma(x: np.ndarray, rest: np.ndarray) -> float:
    """Per-sample white-noise σ (mean over axes of the variance, per rest phase mean removed)."""
    res = [x[a:b] - np.nanmean(x[a:b], axis=0) for a, b in _segments(rest)]
    r = np.concatenate(res)
    return float(np.sqrt(np.nanmean(r ** 2)))


def _time_offset(t_ref: np.ndarray, w_ref: np.ndarray, t_i: np.ndarray, w_i: np.ndarray,
                 dt: float, max_offset_s: float) -> tuple[float, float]:
    """Offset (s) to subtract from IMU i's stamps, and the correlation peak (0..1)."""
    lo, hi = max(t_ref[0], t_i[0]), min(t_ref[-1], t_i[-1])
    g = np.arange(lo, hi, dt)
    a = np.interp(g, t_ref, np.nan_to_num(np.linalg.norm(w_ref, axis=1)))
    b = np.interp(g, t_i, np.nan_to_num(np.linalg.norm(w_i, axis=1)))
    a, b = a - a.mean(), b - b.mean()
    den = np.sqrt((a @ a) * (b @ b))
    if den == 0:
        return 0.0, 0.0
    c = correlate(b, a, mode="full", method="fft") / den
    lags = np.arange(-len(a) + 1, len(a))
    keep = np.abs(lags) * dt <= max_offset_s
    c, lags = c[keep], lags[keep]
    k = int(np.argmax(c))
    frac = 0.0
    if 0 < k < len(c) - 1:
        den2 = c[k - 1] - 2 * c[k] + c[k + 1]
        frac = 0.5 * (c[k - 1] - c[k + 1]) / den2 if den2 < 0 else 0.0
    return float((lags[k] + frac) * dt), float(c[k])


def _refine_offset(t: np.ndarray, w_ref: np.ndarray, w_i: np.ndarray, rot: np.ndarray,
                   use: np.ndarray) -> float:
    """Time step δ (s) to add to IMU i's offset so that w_ref(t) ≈ R·w_i(t + δ) in least
    squares (one Gauss–Newton step, centred rates as in the mounting fit)."""
    wi = w_i @ rot.T
    d = np.gradient(wi, t, axis=0)
    use = use & np.isfinite(d).all(axis=1)  # a NaN spreads to its neighbours' derivative
    d = d[use]
    r = w_ref[use] - wi[use]
    r = r - r.mean(axis=0)
    d = d - d.mean(axis=0)
    den = float(np.sum(d * d))
    return float(np.sum(d * r) / den) if den > 0 else 0.0


def _kabsch(w_ref: np.ndarray, w_i: np.ndarray) -> tuple[Rotation, dict[str, Any]]:
    """Rotation R with w_ref ≈ R·w_i + c (least squares over the rows), its residual RMS
    (rad/s), the RMS rate along the principal axes (rad/s) and the 1σ angle per axis (°)."""
    a = w_ref - w_ref.mean(axis=0)
    b = w_i - w_i.mean(axis=0)
    h = b.T @ a
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    m = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    res = a - b @ m.T
    n = len(a)
    sigma = float(np.sqrt(np.sum(res ** 2) / max(3 * n - 6, 1)))  # per axis
    cov = a.T @ a
    princ = np.sqrt(np.maximum(np.linalg.eigvalsh(cov / n), 0.0))[::-1]
    info = (np.trace(cov) * np.eye(3) - cov) / max(sigma, 1e-12) ** 2
    try:
        std = np.degrees(np.sqrt(np.maximum(np.diag(np.linalg.inv(info)), 0.0)))
    except np.linalg.LinAlgError:
        std = np.full(3, np.inf)
    return Rotation.from_matrix(m), {"residual_rad_s": sigma, "excitation_rad_s": princ,
                                     "std_deg": std, "samples": n}


def _as_rotations(mounting: Any, k: int, ref: int) -> list[Rotation]:
    q = np.asarray(mounting, float)
    if q.shape != (k, 4) or not np.all(np.isfinite(q)) or np.any(np.linalg.norm(q, axis=1)
                                                                  < 1e-9):
        raise FusionError(f"fuse_imus: mounting must be 'estimate' or ({k}, 4) finite non-zero "
                          f"quaternions [w, x, y, z] IMU → reference frame, got shape {q.shape}")
    r = Rotation.from_quat(np.roll(q, -1, axis=1))
    return [r[ref].inv() * r[i] for i in range(k)]  # relative to the reference's own row


#: ``mag=True``: co-located magnetometers, calibrated and turned into one frame, see the
#: same field (a disturbance too); a median difference above this share of the field is
#: warned about as uncalibrated hard/soft iron.
MAG_DISAGREEMENT_MAX = 0.2


def _mag_disagreement(m_rot: np.ndarray) -> dict[int, float]:
    """Median |m_i − m_first| / median |m_first| of each magnetometer (K, N, 3, one frame)
    above :data:`MAG_DISAGREEMENT_MAX`, against the first one that has readings."""
    have = [i for i in range(len(m_rot)) if np.isfinite(m_rot[i]).all(axis=1).any()]
    if len(have) < 2:
        return {}
    first = m_rot[have[0]]
    scale = np.nanmedian(np.linalg.norm(first, axis=1))
    out = {}
    for i in have[1:]:
        d = np.linalg.norm(m_rot[i] - first, axis=1)
        d = d[np.isfinite(d)]
        if len(d) and scale > 0 and np.median(d) / scale > MAG_DISAGREEMENT_MAX:
            out[i] = float(np.median(d) / scale)
    return out


def fuse_imus(recordings: Sequence[Recording], *, reference: int = 0,
              time_offsets: str | Sequence[float] = "estimate", max_offset_s: float = 0.5,
              mounting: str | Any = "estimate", noise: dict | None = None,
              remove_gyro_bias: bool = True, lever_arm_m: Any = None, mag: bool = False,
              min_rest_s: float = 1.0, min_excitation_rad_s: float = 0.05,
              max_mounting_std_deg: float = 1.0) -> Recording:
    """Fuse several IMUs on one rigid body into one virtual IMU in the ``reference`` IMU's
    frame, on the reference's time stamps (where all IMUs overlap).

    Args:
        recordings: one :class:`~strapdown.Recording` per IMU (gyr rad/s, acc m/s², mag µT).
        reference: index of the IMU whose frame and time base the result uses.
        time_offsets: ``"estimate"`` (cross-correlation of |ω|), or one offset per IMU, s,
            subtracted from its stamps to put it on the reference's clock (0 for the
            reference).
        max_offset_s: largest clock offset searched, s.
        mounting: ``"estimate"`` (Wahba/Kabsch on the angular rates) or (K,4) quat_wxyz of
            each IMU → a common frame (the result is expressed in the reference's).
        noise: white-noise densities per IMU, ``{"gyr": [rad/s/√Hz ...], "acc":
            [m/s²/√Hz ...], "mag": [µT/√Hz ...]}`` (any key may be left out); missing ones
            are measured in the rest phases, or equal weights are used (with a warning).
        remove_gyro_bias: subtract each gyro's bias measured in the rest phases (linear in
            time between them) before fusing; the biases of different MEMS parts differ by
            up to ~10 °/s (the report's LSM9DS1) and would otherwise be averaged in.
        lever_arm_m: (K,3) position of each IMU relative to the reference IMU in the
            reference frame, m, to remove ω×(ω×r)+α×r from its accelerometer; None to leave
            it (its size is reported).
        mag: fuse magnetometers too (only if they are calibrated: hard/soft iron removed).
        min_rest_s: shortest still phase used for biases and noise, s.
        min_excitation_rad_s: the mounting fit needs an RMS rate of at least this along the
            second principal axis of the rotation, rad/s (turning about one axis only leaves
            the rotation about that axis unknown).
        max_mounting_std_deg: refuse a fitted mounting whose 1σ uncertainty exceeds this, °.

    Returns:
        A :class:`~strapdown.Recording` of the virtual IMU (``sensor`` "fused(...)"; truth
        the reference's, where it has one). ``meta["fusion"]`` holds per-IMU diagnostics
        (``imus``: name, time_offset_s, correlation, mounting_wxyz, mounting_residual_rad_s,
        mounting_std_deg, excitation_rad_s, gyr/acc(/mag) noise σ and density, weights, gyro
        bias at rest, rate_hz, resampling), the fused densities and notes.

    Raises:
        FusionError: a recording without gyroscope/accelerometer or with bad time stamps, no
            overlap in time, a sensor more than 4× slower than the reference, too little
            motion to fit a mounting, bad arguments.
    """
    recs = list(recordings) if not isinstance(recordings, Recording) else recordings
    _check(recs)
    k = len(recs)
    if not 0 <= reference < k:
        raise FusionError(f"fuse_imus: reference={reference} but {k} recordings were given")
    ref = recs[reference]
    notes: list[str] = []

    def warn(msg: str) -> None:
        notes.append(msg)
        warnings.warn(msg, FusionWarning, stacklevel=3)

    rates = np.array([r.rate for r in recs])
    for i, r in enumerate(recs):
        ratio = rates[i] / rates[reference]
        if ratio < 0.25:
            raise FusionError(
                f"fuse_imus: {_name(r, i)} runs at {rates[i]:.4g} Hz, the reference "
                f"{_name(ref, reference)} at {rates[reference]:.4g} Hz: it would be upsampled "
                f"more than 4× and cannot follow the motion at the fused rate; choose the "
                f"slowest IMU as reference or resample the others first")
        if ratio < 0.5:
            warn(f"fuse_imus: {_name(r, i)} runs at {rates[i]:.4g} Hz against the reference's "
                 f"{rates[reference]:.4g} Hz; it is upsampled (its band ends at "
                 f"{rates[i] / 2:.3g} Hz)")
        elif ratio > 1.5:  # a correct downsampling: noted, no warning
            notes.append(f"{_name(r, i)} at {rates[i]:.4g} Hz is averaged down to the "
                         f"reference's {rates[reference]:.4g} Hz")

    # Overlap on the raw clocks (within the offsets searched), before anything costly.
    for i, r in enumerate(recs):
        lo, hi = max(r.t[0], ref.t[0]), min(r.t[-1], ref.t[-1])
        if hi - lo < 1.0 - max_offset_s:
            raise FusionError(
                f"fuse_imus: {_name(r, i)} covers {r.t[0]:.6g}–{r.t[-1]:.6g} s and the "
                f"reference {_name(ref, reference)} {ref.t[0]:.6g}–{ref.t[-1]:.6g} s: no "
                f"overlap in time (need ≥ 1 s on a common clock); are the clocks the same?")

    ok = [_usable(r) for r in recs]
    rest_own = [_rest_mask(r.gyr, r.acc, rates[i], min_rest_s) for i, r in enumerate(recs)]
    bias_own = [_bias_series(r.t, r.gyr, rest_own[i]) for i, r in enumerate(recs)]
    gyr_c = [r.gyr - (b if (b is not None and remove_gyro_bias) else 0.0)
             for r, b in zip(recs, bias_own, strict=True)]

    # 1. clocks
    corr = np.ones(k)
    if isinstance(time_offsets, str):
        if time_offsets != "estimate":
            raise FusionError(f"fuse_imus: time_offsets must be 'estimate' or one number per "
                              f"IMU, got {time_offsets!r}")
        off = np.zeros(k)
        for i in range(k):
            if i != reference:
                off[i], corr[i] = _time_offset(ref.t, gyr_c[reference], recs[i].t, gyr_c[i],
                                               1.0 / rates[reference], max_offset_s)
                if corr[i] < 0.5:
                    warn(f"fuse_imus: {_name(recs[i], i)}: its rotation rate matches the "
                         f"reference's poorly (correlation {corr[i]:.2f} at the best offset "
                         f"{off[i] * 1e3:.1f} ms): too little motion, or not on the same body")
    else:
        off = np.asarray(time_offsets, float)
        if off.shape != (k,) or not np.all(np.isfinite(off)):
            raise FusionError(f"fuse_imus: time_offsets must be 'estimate' or {k} finite "
                              f"numbers (s), got {time_offsets!r}")
        off = off - off[reference]
    t_i = [r.t - off[i] for i, r in enumerate(recs)]
    lo = max(t[0] for t in t_i)
    hi = min(t[-1] for t in t_i)
    sel = np.flatnonzero((ref.t >= lo) & (ref.t <= hi))
    if len(sel) < 10 or hi - lo < 1.0:
        raise FusionError(f"fuse_imus: after the clock offsets "
                          f"({', '.join(f'{o * 1e3:.1f}' for o in off)} ms) the recordings "
                          f"share only {max(hi - lo, 0):.3g} s; need ≥ 1 s")
    i0, i1 = int(sel[0]), int(sel[-1]) + 1
    base = ref.slice(i0, i1)
    t = base.t
    rate = rates[reference]
    if i0 > 0 or i1 < len(ref):
        notes.append(f"the reference's samples {i0}..{i1 - 1} are where all IMUs overlap "
                     f"({t[0]:.6g}–{t[-1]:.6g} s)")

    use_mag = bool(mag)
    if use_mag:
        missing = [i for i, r in enumerate(recs) if r.mag is None]
        if len(missing) == k:
            raise FusionError("fuse_imus: mag=True but no recording has a magnetometer")
        if missing:
            warn(f"fuse_imus: recordings {missing} have no magnetometer; the others' are fused")
    gyr: list[np.ndarray] = [np.empty(0)] * k
    acc: list[np.ndarray] = [np.empty(0)] * k
    mags: list[np.ndarray | None] = [None] * k

    def resample(i: int) -> None:
        ti = recs[i].t - off[i]
        gyr[i] = _resample(ti, gyr_c[i], ok[i], t)
        acc[i] = _resample(ti, recs[i].acc, ok[i], t)
        r = recs[i]
        if use_mag and r.mag is not None:
            mags[i] = _resample(ti, r.mag, ok[i] & np.isfinite(r.mag).all(axis=1), t)

    for i in range(k):
        resample(i)

    # 2. rest (common) → noise
    rest = np.ones(len(t), bool)
    for i in range(k):
        rest &= _rest_mask(gyr[i], acc[i], rate, min_rest_s)
    have_rest = int(rest.sum()) >= min_rest_s * rate
    given = noise or {}
    bad_keys = set(given) - {"gyr", "acc", "mag"}
    if bad_keys:
        raise FusionError(f"fuse_imus: noise keys must be 'gyr', 'acc', 'mag'; got "
                          f"{sorted(bad_keys)}")
    sig: dict[str, np.ndarray] = {}
    for key, series in (("gyr", gyr), ("acc", acc), ("mag", mags)):
        if key == "mag" and not use_mag:
            continue
        if key in given:
            d = np.asarray(given[key], float)
            if d.shape != (k,) or not np.all(np.isfinite(d) & (d > 0)):
                raise FusionError(f"fuse_imus: noise[{key!r}] must be {k} positive densities, "
                                  f"got {given[key]!r}")
            sig[key] = d * np.sqrt(rate)
        elif have_rest:
            sig[key] = np.array([_rest_sigma(x, rest) if x is not None else np.nan
                                 for x in series])
        else:
            sig[key] = np.ones(k)
            warn(f"fuse_imus: no rest phase of ≥ {min_rest_s:g} s shared by all IMUs and no "
                 f"noise[{key!r}] given: the {key} readings are weighted equally")
    if remove_gyro_bias and any(b is None for b in bias_own):
        none = [i for i, b in enumerate(bias_own) if b is None]
        warn(f"fuse_imus: recordings {none} have no rest phase of ≥ {min_rest_s:g} s: their "
             "gyro bias is not removed")

    # 3. mounting
    moving = ~rest & np.isfinite(gyr[reference]).all(axis=1)
    fits: list[dict[str, Any]] = [{} for _ in range(k)]
    if isinstance(mounting, str):
        if mounting != "estimate":
            raise FusionError(f"fuse_imus: mounting must be 'estimate' or quaternions, got "
                              f"{mounting!r}")
        rots = []
        for i in range(k):
            if i == reference:
                rots.append(Rotation.identity())
                continue
            m = moving & np.isfinite(gyr[i]).all(axis=1)
            if m.sum() < 10:
                raise FusionError(f"fuse_imus: {_name(recs[i], i)}: fewer than 10 moving "
                                  f"samples shared with the reference; cannot fit its mounting")
            r, fit = _kabsch(gyr[reference][m], gyr[i][m])
            if isinstance(time_offsets, str):
                # |ω| found the offset to a sample or so; the rate vectors, now that the
                # mounting is known, refine it (Gauss–Newton on the rate residual).
                for _ in range(2):
                    off[i] += _refine_offset(t, gyr[reference], gyr[i], r.as_matrix(), m)
                    resample(i)
                    m = moving & np.isfinite(gyr[i]).all(axis=1)
                    r, fit = _kabsch(gyr[reference][m], gyr[i][m])
            fits[i] = fit
            ex = fit["excitation_rad_s"]
            if ex[1] < min_excitation_rad_s or fit["std_deg"].max() > max_mounting_std_deg:
                raise FusionError(
                    f"fuse_imus: {_name(recs[i], i)}: the motion does not excite enough axes to "
                    f"fit its mounting (RMS rate along the principal axes "
                    f"{ex[0]:.3g}/{ex[1]:.3g}/{ex[2]:.3g} rad/s, need ≥ "
                    f"{min_excitation_rad_s:g} on the second; 1σ of the fit "
                    f"{fit['std_deg'].max():.3g}° > {max_mounting_std_deg:g}°): rotate the body "
                    f"about two axes at least, or pass mounting=")
            rots.append(r)
    else:
        rots = _as_rotations(mounting, k, reference)
    mats = [r.as_matrix() for r in rots]

    g_rot = np.stack([gyr[i] @ mats[i].T for i in range(k)])
    a_rot = np.stack([acc[i] @ mats[i].T for i in range(k)])

    def average(x: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = 1.0 / s ** 2
        w = np.where(np.isfinite(w), w, 0.0)
        fin = np.isfinite(x).all(axis=2)
        ww = np.where(fin, w[:, None], 0.0)
        tot = ww.sum(axis=0)
        out = np.einsum("kn,knj->nj", ww, np.nan_to_num(x)) / np.where(tot > 0, tot, 1)[:, None]
        out[tot == 0] = np.nan
        return out, w / w.sum()

    g_f, w_g = average(g_rot, sig["gyr"])
    dt_grid = np.gradient(t)
    alpha = np.gradient(np.nan_to_num(g_f), axis=0) / dt_grid[:, None]
    alpha = uniform_filter1d(alpha, max(1, int(round(0.05 * rate))), axis=0)  # 50 ms
    lever_term = float(np.nanpercentile(np.linalg.norm(alpha, axis=1)
                                        + np.sum(g_f ** 2, axis=1), 99))
    if lever_arm_m is not None:
        arms = np.asarray(lever_arm_m, float)
        if arms.shape != (k, 3) or not np.all(np.isfinite(arms)):
            raise FusionError(f"fuse_imus: lever_arm_m must be ({k}, 3) m, got {arms.shape}")
        arms = arms - arms[reference]
        for i in range(k):
            a_rot[i] -= np.cross(alpha, arms[i]) + np.cross(g_f, np.cross(g_f, arms[i]))
    a_f, w_a = average(a_rot, sig["acc"])
    m_f = None
    w_m = None
    if use_mag:
        m_rot = np.stack([mags[i] @ mats[i].T if mags[i] is not None
                          else np.full((len(t), 3), np.nan) for i in range(k)])
        for i, share in _mag_disagreement(m_rot).items():
            warn(f"fuse_imus: {_name(recs[i], i)}: its magnetometer, turned into the "
                 f"reference's frame, differs from the first one's by {share:.0%} of the field "
                 f"(median): hard/soft iron not removed? Each sensor's own offset corrupts "
                 f"the fused field; calibrate each first (strapdown calibrate mag)")
        s = np.where(np.isfinite(sig["mag"]), sig["mag"], np.inf)
        m_f, w_m = average(m_rot, s)

    imus = []
    for i, r in enumerate(recs):
        bias_i = bias_own[i]
        info = {"name": r.sensor, "source": r.source, "rate_hz": float(rates[i]),
             "time_offset_s": float(off[i]), "correlation": float(corr[i]),
             "mounting_wxyz": np.roll(rots[i].as_quat(), 1),
             "resampling": ("box mean" if rates[i] > 1.5 * rate else "linear"),
             "gyr_sigma_rad_s": float(sig["gyr"][i]), "acc_sigma_ms2": float(sig["acc"][i]),
             "gyr_density": float(sig["gyr"][i] / np.sqrt(rate)),
             "acc_density": float(sig["acc"][i] / np.sqrt(rate)),
             "weight_gyr": float(w_g[i]), "weight_acc": float(w_a[i]),
             "gyr_bias_rest_rad_s": None if bias_i is None else np.nanmean(bias_i, axis=0)}
        if fits[i]:
            info.update(mounting_residual_rad_s=fits[i]["residual_rad_s"],
                        mounting_std_deg=fits[i]["std_deg"],
                        excitation_rad_s=fits[i]["excitation_rad_s"])
        if w_m is not None:  # set exactly when use_mag
            info.update(mag_sigma_uT=float(sig["mag"][i]), weight_mag=float(w_m[i]))
        imus.append(info)

    def fused_sigma(s: np.ndarray) -> float:
        s = s[np.isfinite(s)]
        return float(1.0 / np.sqrt(np.sum(1.0 / s ** 2)))

    fusion = {"reference": reference, "imus": imus, "rest_samples": int(rest.sum()),
              "gyr_density_fused": fused_sigma(sig["gyr"]) / np.sqrt(rate),
              "acc_density_fused": fused_sigma(sig["acc"]) / np.sqrt(rate),
              "lever_term_per_m": lever_term, "lever_arm_corrected": lever_arm_m is not None,
              "gyro_bias_removed": bool(remove_gyro_bias), "mag_fused": use_mag,
              "notes": notes}
    valid = np.isfinite(g_f).all(axis=1) & np.isfinite(a_f).all(axis=1)
    names = "+".join(r.sensor or "?" for r in recs)
    meta = dict(ref.meta)
    meta["fusion"] = fusion
    # The fused gyro is calibrated where every input either was or had its rest bias removed.
    removed = [remove_gyro_bias and b is not None for b in bias_own]
    states = [True if rm else r.meta.get("gyr_calibrated") for r, rm in zip(recs, removed,
                                                                             strict=True)]
    if False in states:
        meta["gyr_calibrated"] = False
    elif all(x is True for x in states):
        meta["gyr_calibrated"] = True
    else:
        meta.pop("gyr_calibrated", None)
    return Recording(t=t, gyr=g_f, acc=a_f, mag=m_f, sensor=f"fused({names})",
                     source=ref.source, truth=base.truth, valid=valid, meta=meta)
