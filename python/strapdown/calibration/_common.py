"""Shared parts of the calibrations: the error type, input checks, rest detection, gravity."""

from __future__ import annotations

import warnings

import numpy as np

from .. import _core

__all__ = ["ACC_REST_MAX", "GYR_REST_MAX", "CalibrationError", "CalibrationWarning",
           "bridge", "clean_triad", "companion_triad", "gravity_at", "static_intervals"]

G0 = 9.80665


class CalibrationError(ValueError):
    """The data cannot support the calibration asked for; the message says why."""


class CalibrationWarning(UserWarning):
    """Input was repaired (NaN or saturated samples dropped) or a result is limited (e.g. a
    magnetometer calibration valid only for level motion)."""


def gravity_at(latitude_deg: float, height_m: float = 0.0) -> float:
    """Normal gravity m/s² at a geodetic latitude (WGS-84 Somigliana formula) and height above
    the ellipsoid (free-air gradient 3.086e-6 s⁻²).

    Raises ValueError for a latitude outside −90…90° or a height that is not finite (the sine
    would silently fold a typo such as 120° onto 60°)."""
    if not (np.isfinite(latitude_deg) and -90.0 <= latitude_deg <= 90.0):
        raise ValueError(f"gravity_at: latitude {latitude_deg!r}° is not within -90..90°")
    if not np.isfinite(height_m):
        raise ValueError(f"gravity_at: height {height_m!r} m is not a finite number")
    s2 = np.sin(np.radians(latitude_deg)) ** 2
    g = 9.7803253359 * (1 + 0.00193185265241 * s2) / np.sqrt(1 - 0.00669437999013 * s2)
    return float(g - 3.086e-6 * height_m)


def clean_triad(x, name: str, *, min_samples: int, unit: str) -> tuple[np.ndarray, np.ndarray]:
    """``x`` as an (N,3) float array without non-finite or saturated rows, and the kept mask.

    Rows with NaN/Inf are dropped with a :class:`CalibrationWarning` naming how many and the
    first; an axis whose extreme value repeats on ≥ 1 % of the samples is taken as clipped at
    the sensor's full scale and those rows are dropped with a warning. Fewer than
    ``min_samples`` usable rows raise :class:`CalibrationError`.
    """
    a = _floats(x, name, f"an (N, 3) array in {unit}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise CalibrationError(f"{name}: expected an (N, 3) array in {unit}, got shape "
                               f"{np.shape(x)}")
    keep = np.all(np.isfinite(a), axis=1)
    if not keep.all():
        bad = np.flatnonzero(~keep)
        warnings.warn(f"{name}: dropped {len(bad)} of {len(a)} samples that are not finite "
                      f"(first at sample {bad[0]})", CalibrationWarning, stacklevel=3)
    for k, axis in enumerate("xyz"):
        rows = np.flatnonzero(keep)
        if len(rows) < 100:
            break
        v = a[rows, k]
        for ext in (v.max(), v.min()):
            hits = v == ext
            others = a[rows[hits]][:, [j for j in range(3) if j != k]]
            # a noise-free rest is constant on every axis; a clipped one only on its own
            if _piles_up(v, ext, hits) and np.ptp(others, axis=0).max() > 0:
                keep[rows[hits]] = False
                warnings.warn(f"{name}: axis {axis} sits at {ext:g} {unit} on {hits.sum()} "
                              f"samples (first at sample {rows[hits][0]}): taken as saturated "
                              "and dropped", CalibrationWarning, stacklevel=3)
    if keep.sum() < min_samples:
        raise CalibrationError(f"{name}: {keep.sum()} usable samples of {len(a)}, need at "
                               f"least {min_samples}")
    return a, keep


def companion_triad(x, like: np.ndarray, name: str,
                    like_name: str) -> tuple[np.ndarray, np.ndarray]:
    """A second sensor's samples ``x`` (e.g. acc m/s² beside the calibrated gyr or mag) as a
    float array of the same shape as ``like`` (the calibrated sensor's, named ``like_name``),
    and its finite-row mask; a different shape raises :class:`CalibrationError`."""
    a = _floats(x, name, f"an array of shape {like.shape} like {like_name}")
    if a.shape != like.shape:
        raise CalibrationError(f"{name} has shape {a.shape}, expected {like.shape} like "
                               f"{like_name}")
    return a, np.all(np.isfinite(a), axis=1)


def with_companion(x, like: np.ndarray, keep: np.ndarray, name: str, like_name: str,
                   what: str) -> tuple[np.ndarray, np.ndarray]:
    """:func:`companion_triad`, then ``keep`` (the calibrated sensor's usable rows) narrowed to
    the rows where the companion is finite too, with a :class:`CalibrationWarning` naming how
    many were dropped (``what``: what is lost there, e.g. "rest cannot be checked there");
    fewer than 10 rows left raise :class:`CalibrationError`."""
    a, fin = companion_triad(x, like, name, like_name)
    if not fin[keep].all():
        bad = np.flatnonzero(~fin & keep)
        warnings.warn(f"{name}: dropped {len(bad)} samples that are not finite (first at "
                      f"sample {bad[0]}): {what}", CalibrationWarning, stacklevel=3)
    keep = keep & fin
    if keep.sum() < 10:
        raise CalibrationError(f"{like_name}: {keep.sum()} samples of {len(like)} have finite "
                               f"{like_name} and {name}, need at least 10")
    return a, keep


def _floats(x, name: str, expected: str) -> np.ndarray:
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise CalibrationError(f"{name}: expected {expected} of numbers ({e})") from None


def bridge(keep: np.ndarray) -> np.ndarray:
    """Row indices that replace each dropped row (``keep`` False) by the last kept one before
    it, or by the first kept one for rows before any. For rest detection prefer setting
    dropped rows to NaN (:func:`static_intervals` reads windows holding them as motion): a
    long run of copies has no spread and reads as rest."""
    idx = np.maximum.accumulate(np.where(keep, np.arange(len(keep)), -1))
    first = int(np.argmax(keep)) if keep.any() else 0
    return np.where(idx < 0, first, idx)


def _piles_up(v: np.ndarray, ext: float, hits: np.ndarray) -> bool:
    """A clipped axis piles samples up at its extreme, more than on any value just inside it
    (noise spreads over many); an unclipped tail thins out towards the extreme, and a
    noise-free rest has no values just inside at all."""
    n = int(hits.sum())
    if n < max(3, 0.01 * len(v)):
        return False
    span = float(np.ptp(v))
    near = v[~hits & (np.abs(v - ext) < 0.02 * span)]
    if len(near) == 0:
        return False
    _, counts = np.unique(near, return_counts=True)
    return n >= 3 * counts.max()


def rate_of(t, n: int, rate: float | None) -> float:
    """Sample rate Hz from timestamps ``t`` (median period) or the given ``rate``."""
    if t is not None:
        t = np.asarray(t, dtype=np.float64)
        if t.shape != (n,):
            raise CalibrationError(f"t has shape {t.shape}, expected ({n},)")
        dt = np.diff(t[np.isfinite(t)])
        if len(dt) == 0 or not np.median(dt) > 0:
            raise CalibrationError("t: timestamps must increase")
        return float(1.0 / np.median(dt))
    if rate is None:
        warnings.warn("no timestamps t and no rate= given: rest detection assumes 100 Hz "
                      "(windows of 50 samples, rests of ≥ 100 samples)", CalibrationWarning,
                      stacklevel=3)
        return 100.0
    if not (np.isfinite(rate) and rate > 0):
        raise CalibrationError(f"rate must be a positive number of Hz, got {rate}")
    return float(rate)


#: Largest moving standard deviation (root-sum-square over axes) still taken as rest: well
#: above the white noise of hobby IMUs at 100 Hz, well below any hand motion.
ACC_REST_MAX = 0.2  # m/s²
GYR_REST_MAX = 0.03  # rad/s


def static_intervals(x: np.ndarray, rate: float, *, other: np.ndarray | None = None,
                     window_s: float = 0.5, min_duration_s: float = 1.0,
                     factor: float = 3.0, x_max: float = np.inf,
                     other_max: float = np.inf) -> list[tuple[int, int]]:
    """Rest intervals ``[start, stop)`` of a triad ``x`` (N,3), e.g. the accelerometer: the
    moving standard deviation over ``window_s`` stays below ``factor`` × its 10th percentile
    (the quiet level; a floor of 1e-6 of the signal keeps noise-free data workable), on
    ``other`` too when given (e.g. the gyroscope); the centred window already keeps half a
    window away from motion. Intervals must last ``min_duration_s``. ``x_max``/``other_max``
    cap the threshold so that a recording without any rest does not take its calmest motion
    for one. A window holding a non-finite sample (NaN/Inf on any axis of ``x`` or ``other``)
    is never rest: mark a dropped sample with NaN rather than a copy of its neighbour, which
    would read as still. Mismatched shapes or a non-positive rate raise
    :class:`CalibrationError`."""
    if not (np.isfinite(rate) and rate > 0):
        raise CalibrationError(f"static_intervals: rate must be a positive number of Hz, got "
                               f"{rate}")
    x = _floats(x, "x", "an (N, 3) array")
    if x.ndim != 2 or x.shape[1] != 3:
        raise CalibrationError(f"static_intervals: x has shape {x.shape}, expected (N, 3)")
    if other is not None:
        other = _floats(other, "other", f"an array of shape {x.shape} like x")
        if other.shape != x.shape:
            raise CalibrationError(f"static_intervals: other has shape {other.shape}, "
                                   f"expected {x.shape} like x")
    half = max(1, int(round(window_s * rate / 2)))
    ok = np.ones(len(x), bool)
    for arr, cap in ((x, x_max), (other, other_max)):
        if arr is None:
            continue
        # +inf where the window holds a non-finite sample
        s = _core.moving_std(np.ascontiguousarray(arr, dtype=np.float64), half)
        known = np.isfinite(s)
        if not known.any():
            ok[:] = False
            continue
        level = np.percentile(s[known], 10)
        rows = np.isfinite(arr).all(axis=1)
        floor = 1e-6 * max(1.0, float(np.median(np.linalg.norm(arr[rows], axis=1))))
        ok &= known & (s <= min(max(factor * level, floor), cap))
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if (b - a) >= min_duration_s * rate:
            out.append((int(a), int(b)))
    return out
