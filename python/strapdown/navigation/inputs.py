"""Preparing a recording's inertial samples for tracking: the time-stamp checks, the held
(unusable) samples, the median sample period and the gyroscope's measuring range.

Shared by every mode and the detector, so kept apart from each of them.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..recording import Recording
from .settings import NavigationWarning


def _clean_inputs(rec: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                           np.ndarray | None, np.ndarray]:
    """Time stamps, dt, gyr, acc, mag with unusable samples set to NaN, and the held mask."""
    t = np.asarray(rec.t, np.float64)
    if len(t) < 2:
        raise ValueError(f"{rec.source or 'recording'}: {len(t)} samples; tracking needs at "
                         "least 2")
    dt = np.empty_like(t)
    dt[0] = 0.0
    dt[1:] = np.diff(t)
    if not np.all(np.isfinite(t)) or np.any(dt[1:] <= 0):
        k = int(np.flatnonzero(~np.isfinite(t) | np.r_[False, dt[1:] <= 0])[0])
        after = f", after {float(t[k - 1])!r} s" if k else ""
        raise ValueError(f"{rec.source or 'recording'}: time stamps must be finite and strictly "
                         f"increasing; sample {k} (t = {float(t[k])!r} s{after}) is not")
    gyr = np.array(rec.gyr, np.float64)
    acc = np.array(rec.acc, np.float64)
    mag = None if rec.mag is None else np.array(rec.mag, np.float64)
    bad = ~(np.all(np.isfinite(gyr), axis=1) & np.all(np.isfinite(acc), axis=1))
    if rec.valid is not None:
        bad |= ~np.asarray(rec.valid, bool)
    gyr[bad] = np.nan
    acc[bad] = np.nan
    if bad.any():
        warnings.warn(f"{rec.source or 'recording'}: {int(bad.sum())} samples have non-finite "
                      "or invalid inertial readings; the last good sample is used over them "
                      "and they are flagged", NavigationWarning, stacklevel=3)
    return t, dt, gyr, acc, mag, bad


def _median_dt(dt: np.ndarray) -> float:
    return float(np.median(dt[1:]))


def _hold(x: np.ndarray) -> np.ndarray:
    """Rows with a NaN replaced by the last finite row before them (0 before the first), as
    the INS holds them."""
    x = np.array(x, float)
    ok = np.isfinite(x).all(axis=1)
    if ok.all():
        return x
    idx = np.where(ok, np.arange(len(x)), -1)
    np.maximum.accumulate(idx, out=idx)
    out = np.zeros_like(x)
    out[idx >= 0] = x[idx[idx >= 0]]
    return out


def gyro_ranges(gyr: np.ndarray, t: np.ndarray, *, min_rate: float = 3.0,
                min_occasions: int = 3, overshoot: float = 0.015) -> np.ndarray:
    """Measuring range (rad/s) of each gyroscope axis where the recording reaches it, else 0.

    A run of samples within 1 % of an axis's largest ``|ω|`` (≥ ``min_rate`` rad/s) is a
    clip when the parabola through the three samples either side of it peaks more than
    ``overshoot`` above that value: the signal was still rising steeply when it met the rail.
    A natural peak is rounded, and the parabola through its flanks meets its top. The axis is
    clipped when that happens on at least ``min_occasions`` occasions (more than 0.1 s
    apart): a rail is met stride after stride (PyShoe's MicroStrain clips at 520–560 °/s,
    foot_gx5's at 495–507 °/s, for up to 150 ms in running). ``gyr`` (N, 3) rad/s, ``t`` (N,)
    s.
    """
    gyr = np.asarray(gyr, float)
    t = np.asarray(t, float)
    out = np.zeros(3)
    for ax in range(3):
        x = np.abs(gyr[:, ax])
        fin = np.isfinite(x)
        if not fin.any():
            continue
        top = float(x[fin].max())
        if top < min_rate:
            continue
        near = fin & (x >= _CLIP_FRACTION * top)
        edges = np.diff(np.r_[0, near.astype(np.int8), 0])
        clip_t = []
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            idx = np.r_[a - 3:a, b:b + 3]
            if idx[0] < 0 or idx[-1] >= len(x) or not np.isfinite(x[idx]).all():
                continue
            c2, c1, c0 = np.polyfit(t[idx] - t[a], x[idx], 2)
            if c2 < 0 and c0 - c1 * c1 / (4 * c2) > (1 + overshoot) * top:
                clip_t.append(t[a])
        if 1 + int(np.sum(np.diff(clip_t) > 0.1)) >= min_occasions and clip_t:
            out[ax] = top
    return out


# As strapdown_core::nav::eskf::CLIP_FRACTION: readings within 1 % of the range are clipped.
_CLIP_FRACTION = 0.99
