"""Checking and preparing the inputs of every method: (N, 3) arrays, rate or time stamps, a
``Recording``'s ``valid`` mask, and the :class:`OrientationWarning` about non-finite samples and
undefined output rows.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from ..recording import Recording


class OrientationWarning(UserWarning):
    """Input samples were skipped or held, or some output rows are undefined (NaN)."""


def _vectors(a: Any, name: str, n: int | None) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected an array of shape (N, 3), got {np.shape(a)}")
    if n is not None and len(arr) != n:
        raise ValueError(f"{name} has {len(arr)} samples but gyr has {n}")
    return arr


def _all_finite(a: np.ndarray) -> bool:
    """Fast check: a sum of finite values is finite unless it overflows, and then the exact
    per-element test decides (the sum is far cheaper than ``isfinite`` on large arrays)."""
    with np.errstate(over="ignore", invalid="ignore"):
        if math.isfinite(float(np.add.reduce(a, axis=None))):
            return True
    return bool(np.isfinite(a).all())


def _nonfinite(a: np.ndarray | None) -> np.ndarray:
    if a is None:
        return np.zeros(0, dtype=bool)
    if _all_finite(a):
        return np.zeros(len(a), dtype=bool)
    return ~np.isfinite(a).all(axis=1)


def _warn_inputs(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None, method: str) -> None:
    notes = []
    for name, a, what in (("gyr", gyr, "the last finite rate was held"),
                          ("acc", acc, "the correction was skipped (gyro only)"),
                          ("mag", mag, "a 6-D correction was used")):
        if a is None or _all_finite(a):
            continue
        bad = _nonfinite(a)
        if bad.any():
            i = np.flatnonzero(bad)
            notes.append(f"{name}: {len(i)} non-finite sample(s) (first at {i[0]}): {what}")
    if notes and method != "tilt":
        # Always two frames below the public call (via _prepare or _mekf_result).
        warnings.warn(f"estimate_orientation({method!r}): " + "; ".join(notes),
                      OrientationWarning, stacklevel=4)


def _timing(n: int, rate: float | None, t: Any) -> tuple[dict[str, Any], np.ndarray]:
    if (rate is None) == (t is None):
        raise ValueError("give exactly one of rate (Hz) or t (s, one time stamp per sample)")
    if rate is not None:
        if not (isinstance(rate, (int, float, np.floating, np.integer)) and math.isfinite(rate)
                and rate > 0):
            raise ValueError(f"rate must be a finite number of Hz > 0, got {rate!r}")
        return {"rate": float(rate)}, np.arange(n) / float(rate)
    tt = np.ascontiguousarray(t, dtype=np.float64)
    if tt.shape != (n,):
        raise ValueError(f"t: expected shape ({n},) to match gyr, got {np.shape(t)}")
    return {"t": tt}, tt


def _run(f: Any, gyr, acc, mag, timing: dict[str, Any], method: str) -> np.ndarray:
    try:
        quat, n_nan = f.run(gyr, acc, mag, **timing)
    except ValueError as e:
        raise ValueError(f"estimate_orientation({method!r}): {e}") from None
    if n_nan:
        bad = np.flatnonzero(~np.isfinite(quat).all(axis=1))
        why = ("unusable accelerometer/magnetometer samples" if method == "tilt" else
               "samples before the first usable accelerometer/magnetometer sample")
        warnings.warn(f"estimate_orientation({method!r}): {n_nan} of {len(quat)} orientations "
                      f"are undefined (NaN rows, first at {bad[0]}): {why}",
                      OrientationWarning, stacklevel=3)
    return quat


def _prepare(gyr_or_rec: Recording | Any, acc: Any, mag: Any, rate: float | None, t: Any,
             method: str, warn: bool = True):
    """Checked C-contiguous float64 arrays, the timing and the time stamps of one input.
    ``warn=False`` leaves the non-finite-input warning to the caller (mekf reports it from the
    core's per-sample ``skipped`` flags, which saves a pass over the inputs)."""
    if isinstance(gyr_or_rec, Recording):
        rec = gyr_or_rec
        given = [k for k, v in (("acc", acc), ("mag", mag), ("rate", rate), ("t", t))
                 if v is not None]
        if given:
            raise ValueError(f"estimate_orientation: {given} must not be given with a Recording "
                             "(its own samples and time stamps are used)")
        gyr = _vectors(rec.gyr, "gyr", None)
        acc = _vectors(rec.acc, "acc", len(gyr))
        mag = None if rec.mag is None else _vectors(rec.mag, "mag", len(gyr))
        timing, tt = _timing(len(gyr), None, rec.t)
        if rec.valid is not None:
            invalid = ~np.asarray(rec.valid, dtype=bool)
            if invalid.shape != (len(gyr),):
                raise ValueError(f"{rec.source or 'Recording'}: valid has shape "
                                 f"{invalid.shape}, expected ({len(gyr)},)")
            if invalid.any():
                gyr, acc = gyr.copy(), acc.copy()
                gyr[invalid] = np.nan
                acc[invalid] = np.nan
                if mag is not None:
                    mag = mag.copy()
                    mag[invalid] = np.nan
    else:
        if acc is None:
            raise ValueError("estimate_orientation: acc (N, 3) is required with gyroscope arrays")
        gyr = _vectors(gyr_or_rec, "gyr", None)
        acc = _vectors(acc, "acc", len(gyr))
        mag = None if mag is None else _vectors(mag, "mag", len(gyr))
        timing, tt = _timing(len(gyr), rate, t)
    # A finite first sample already rules out "no finite sample" without a pass over the array.
    if (mag is not None and len(mag) and not math.isfinite(mag[0, 0] + mag[0, 1] + mag[0, 2])
            and not _all_finite(mag) and _nonfinite(mag).all()):
        warnings.warn(f"estimate_orientation({method!r}): no magnetometer sample is finite; "
                      "estimating 6-D (yaw starts at 0 and follows the gyroscope)",
                      OrientationWarning, stacklevel=3)
        mag = None
    if warn:
        _warn_inputs(gyr, acc, mag, method)
    return gyr, acc, mag, timing, tt
