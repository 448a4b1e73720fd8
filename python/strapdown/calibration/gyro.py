"""Gyroscope calibration: the static mean (seed eq 3.25) and the bias from the rest phases of
any recording."""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np

from ._common import (
    ACC_REST_MAX,
    GYR_REST_MAX,
    CalibrationError,
    clean_triad,
    rate_of,
    static_intervals,
    with_companion,
)


@dataclass
class GyroCalibration:
    """``corrected = raw − bias`` (rad/s). ``method`` ``"static mean"`` (eq 3.25, the whole
    recording at rest) or ``"rest phases"``; ``n_samples`` the samples averaged, ``std`` (3,)
    their standard deviation rad/s, ``bias_std`` (3,) the bias's standard error rad/s."""

    method: str
    bias: np.ndarray
    n_samples: int
    std: np.ndarray
    bias_std: np.ndarray
    rest_fraction: float
    notes: list[str] = field(default_factory=list)

    def apply(self, gyr) -> np.ndarray:
        """Corrected angular rate (N,3) rad/s."""
        return np.asarray(gyr, dtype=np.float64) - self.bias

    def parameters(self) -> dict:
        return {"bias": (self.bias, "rad/s")}

    @property
    def quality(self) -> dict:
        return {"samples": self.n_samples, "rest_fraction": self.rest_fraction,
                "noise_std_rad_s": self.std.tolist(),
                "bias_standard_error_rad_s": self.bias_std.tolist()}


def calibrate_gyroscope(gyr, t=None, *, acc=None, rate: float | None = None,
                        min_rest_s: float = 1.0) -> GyroCalibration:
    """Gyroscope bias from a recording: ``gyr`` (N,3) rad/s, ``t`` (N,) s (or ``rate`` Hz),
    ``acc`` (N,3) m/s² optional (better rest detection).

    If the whole recording is at rest (≥ 95 % of it detected as such) this is the report's
    eq 3.25, the mean of every sample; otherwise the mean over the rest phases (≥
    ``min_rest_s`` each). Raises :class:`CalibrationError` when no rest is found, when the
    usable samples span less than ``min_rest_s``, for an ``acc`` whose shape differs from
    ``gyr``'s or a ``min_rest_s`` that is not positive; samples with non-finite ``gyr`` or
    ``acc`` are dropped with a :class:`CalibrationWarning`.
    """
    if not (isinstance(min_rest_s, numbers.Real) and np.isfinite(min_rest_s)
            and min_rest_s > 0):
        raise CalibrationError(f"min_rest_s must be a positive number of s, got {min_rest_s!r}")
    w, keep = clean_triad(gyr, "gyr", min_samples=10, unit="rad/s")
    fs = rate_of(t, len(w), rate)
    other = None
    if acc is not None:
        acc, keep = with_companion(acc, w, keep, "acc", "gyr", "rest cannot be checked there")
    _check_duration(keep, fs, min_rest_s)
    # Dropped rows reach the detector as NaN, so windows holding them are not rest; a copy of
    # a neighbour would be (a gap after a turn read as a rest at the turn's rate).
    masked = np.where(keep[:, None], w, np.nan)
    if acc is not None:
        other = np.where(keep[:, None], acc, np.nan)
    iv = static_intervals(masked, fs, other=other, min_duration_s=min_rest_s,
                          x_max=GYR_REST_MAX, other_max=ACC_REST_MAX)
    rest = np.zeros(len(w), bool)
    for a, b in iv:
        rest[a:b] = True
    frac = float(rest.sum() / len(w))
    # the detector loses half a window at each end: a fully static file reads ~ 99 %
    if frac >= 0.95 or _looks_static(w[keep]):
        sel, method = keep, "static mean"
    else:
        sel, method = rest & keep, "rest phases"
    if sel.sum() < 10:
        raise CalibrationError(f"gyroscope calibration: no rest of ≥ {min_rest_s} s found "
                               f"in {len(w)} samples; record the sensor lying still")
    x = w[sel]
    std = x.std(axis=0)
    return GyroCalibration(method, x.mean(axis=0), int(sel.sum()), std,
                           std / np.sqrt(len(x)), frac)


def _check_duration(keep: np.ndarray, fs: float, min_rest_s: float) -> None:
    # Too short to tell a rest from a slow motion: a "static mean" over it would be a guess.
    rows = np.flatnonzero(keep)
    span = (rows[-1] - rows[0] + 1) / fs
    if span < min_rest_s:
        raise CalibrationError(f"gyroscope calibration: the usable samples span {span:.3g} s "
                               f"({len(rows)} samples at {fs:g} Hz), shorter than min_rest_s "
                               f"= {min_rest_s:g} s; record the sensor lying still for longer "
                               "or lower min_rest_s")


def _looks_static(x: np.ndarray) -> bool:
    # A still sensor's spread is noise: well under a degree per second everywhere.
    return bool(np.all(x.std(axis=0) < np.radians(0.5)))
