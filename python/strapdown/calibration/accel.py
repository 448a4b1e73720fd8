"""Accelerometer calibration: the report's six-side method (seed eq 3.24) and a multi-position
fit of scale, bias and axis misalignment from ≥ 9 static poses (Tedaldi et al. 2014)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from ._common import (
    ACC_REST_MAX,
    G0,
    GYR_REST_MAX,
    CalibrationError,
    CalibrationWarning,
    bridge,
    clean_triad,
    gravity_at,
    rate_of,
    static_intervals,
    with_companion,
)

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")


@dataclass
class AccelCalibration:
    """``corrected = matrix @ (raw − bias)`` (m/s²).

    ``method`` ``"six-side"`` (eq 3.24: ``matrix = diag(1/gain)``) or ``"multi-position"``
    (lower-triangular ``matrix``: scale and misalignment; its x axis is the sensed x axis and
    its y axis lies in the plane of the sensed x and y axes). ``g`` the reference gravity
    m/s², ``poses`` (K,3) the static pose means used, ``residual_rms`` RMS of ``|corrected| − g``
    over the poses m/s², ``coverage`` the smallest eigenvalue of the poses' direction scatter
    (1/3 for an even spread, 0 when they lie in a plane).
    """

    method: str
    bias: np.ndarray
    matrix: np.ndarray
    g: float
    poses: np.ndarray
    residual_rms: float
    coverage: float
    gain: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    def apply(self, acc) -> np.ndarray:
        """Corrected specific force (N,3) m/s² from raw readings (N,3) m/s²."""
        a = np.asarray(acc, dtype=np.float64)
        return (a - self.bias) @ self.matrix.T

    def parameters(self) -> dict:
        p: dict[str, tuple[np.ndarray | float, str]] = {
            "bias": (self.bias, "m/s^2"), "matrix": (self.matrix, "1")}
        if self.gain is not None:
            p["gain"] = (self.gain, "1")
        p["g"] = (self.g, "m/s^2")
        return p

    @property
    def quality(self) -> dict:
        return {"poses": len(self.poses), "residual_rms_m_s2": self.residual_rms,
                "coverage": self.coverage}


def _spread(dirs: np.ndarray) -> float:
    u = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    return float(np.linalg.eigvalsh(u.T @ u / len(u))[0])


def _poses(acc: np.ndarray, keep: np.ndarray, rate: float,
           gyr: np.ndarray | None) -> tuple[np.ndarray, list]:
    sub = acc.copy()
    sub[~keep] = np.nan
    idx = bridge(keep)
    iv = static_intervals(acc[idx], rate, other=None if gyr is None else gyr[idx],
                          x_max=ACC_REST_MAX, other_max=GYR_REST_MAX)
    means, used = [], []
    for a, b in iv:
        seg = sub[a:b]
        good = np.all(np.isfinite(seg), axis=1)
        if good.sum() >= 0.5 * (b - a):
            means.append(seg[good].mean(axis=0))
            used.append((a, b))
    return np.array(means).reshape(-1, 3), used


def calibrate_accelerometer(acc, t=None, *, method: str = "multi-position",
                            g: float | None = None, latitude_deg: float | None = None,
                            height_m: float = 0.0, rate: float | None = None,
                            gyr=None) -> AccelCalibration:
    """Calibrate an accelerometer from one recording holding several static poses.

    ``acc`` (N,3) m/s², ``t`` (N,) s (or ``rate`` Hz); ``gyr`` (N,3) rad/s helps the rest
    detection. Rest intervals (≥ 1 s) are found automatically and averaged into poses.
    ``method="six-side"``: the report's eq 3.24 from the six faces up (each axis up and down;
    poses are assigned to the face of their dominant axis); ``"multi-position"``: bias, scale
    and misalignment from ≥ 9 poses in any orientation with ``|corrected| = g`` (Tedaldi 2014).
    ``g`` m/s² is the reference (default: normal gravity at ``latitude_deg``/``height_m`` if
    given, else 9.80665; the report uses 9.75 for Oregon).

    Raises :class:`CalibrationError` for too few poses, missing faces, poses that do not
    span three dimensions, or a ``gyr`` whose shape differs from ``acc``'s; drops NaN and
    saturated samples (and samples whose ``gyr`` is not finite) with a
    :class:`CalibrationWarning`.
    """
    a, keep = clean_triad(acc, "acc", min_samples=10, unit="m/s^2")
    w = None
    if gyr is not None:
        w, keep = with_companion(gyr, a, keep, "gyr", "acc", "rest cannot be checked there")
    fs = rate_of(t, len(a), rate)
    if g is None:
        g = gravity_at(latitude_deg, height_m) if latitude_deg is not None else G0
    if not (np.isfinite(g) and 9.0 < g < 10.5):
        raise CalibrationError(f"g = {g} m/s^2 is not a plausible gravity (9.0–10.5)")
    poses, used = _poses(a, keep, fs, w)
    if method == "six-side":
        return _six_side(poses, g)
    if method != "multi-position":
        raise ValueError(f"calibrate_accelerometer: unknown method {method!r}; expected "
                         "'multi-position' or 'six-side'")
    if len(poses) < 9:
        raise CalibrationError(f"multi-position calibration: found {len(poses)} static "
                               "poses (rests of ≥ 1 s), need at least 9 in different "
                               "orientations")
    cov = _spread(poses)
    if cov < 0.02:
        raise CalibrationError(f"multi-position calibration: the {len(poses)} poses do not "
                               f"span three dimensions (direction spread {cov:.3f}, need "
                               "≥ 0.02): turn the sensor onto more faces")
    fit = _core.accel_multi_position(np.ascontiguousarray(poses), float(g))
    m = np.array(fit["matrix"])
    res = AccelCalibration("multi-position", np.array(fit["bias"]), m, float(g), poses,
                           float(fit["rms"]), cov)
    if np.abs(np.diag(m) - 1).max() > 0.3:
        raise CalibrationError(f"multi-position fit gives scale factors {np.diag(m)}: "
                               "off by > 30 %, check the units (m/s²) and the poses")
    if fit["rms"] > 0.05 * g:
        warnings.warn(f"multi-position fit residual {fit['rms']:.3f} m/s^2 is large: some "
                      "'static' poses may have moved", CalibrationWarning, stacklevel=2)
    return res


def _six_side(poses: np.ndarray, g: float) -> AccelCalibration:
    faces: dict[str, list[np.ndarray]] = {f: [] for f in FACES}
    notes = []
    for p in poses:
        k = int(np.argmax(np.abs(p)))
        if abs(p[k]) < np.cos(np.radians(20)) * np.linalg.norm(p):
            notes.append(f"pose {np.round(p, 2)} is > 20° from any face: not used")
            continue
        faces[("+" if p[k] > 0 else "-") + "xyz"[k]].append(p)
    missing = [f for f in FACES if not faces[f]]
    if missing:
        raise CalibrationError(f"six-side calibration needs rests on all six faces; missing: "
                               f"{', '.join(missing)} up (found {len(poses)} static "
                               f"pose{'' if len(poses) == 1 else 's'})")
    mean = {f: np.mean(v, axis=0) for f, v in faces.items()}
    plus = [float(mean["+" + ax][k]) for k, ax in enumerate("xyz")]
    minus = [float(mean["-" + ax][k]) for k, ax in enumerate("xyz")]
    bias, gain = (np.array(v) for v in _core.accel_six_side(plus, minus, float(g)))
    if np.any(gain <= 0.5) or np.any(gain > 1.5):
        raise CalibrationError(f"six-side gains {gain} are implausible (expected near 1)")
    used = np.array([p for v in faces.values() for p in v])
    res = AccelCalibration("six-side", bias, np.diag(1.0 / gain), float(g), used, 0.0,
                           _spread(used), gain=gain, notes=notes)
    res.residual_rms = float(np.sqrt(np.mean((np.linalg.norm(res.apply(used), axis=1) - g)
                                             ** 2)))
    return res
