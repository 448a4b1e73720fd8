"""Barometer: pressure → height, floor height found from the data, floor changes.

Height uses the ISA barometric formula ``h = 44330.8 · (1 − (p/p0)^0.190263)`` m relative to a
reference pressure ``p0`` hPa (the first finite sample by default): differences of a few metres
are exact to <0.1 % whatever the weather, which only shifts ``p0`` slowly (≈ 8 m per hPa);
that slow drift is absorbed by the floor detector (``strapdown_core::pdr::floors``), which lets
the current floor's level follow the height while the height is still.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from . import _core
from ._rate import lowpass, step_spread

__all__ = ["BaroWarning", "FloorResult", "detect_floors", "floor_height_from_data",
           "pressure_onto", "pressure_to_height"]

#: Floor height used when the data show no floor change to measure it from, m (the IPIN
#: building's floors are 2.8–3 m apart; textbook 3.5–4 m is for office towers).
DEFAULT_FLOOR_HEIGHT_M = 3.0
#: Plausible floor heights, m; level spacings outside are not floors (e.g. a landing).
FLOOR_HEIGHT_RANGE_M = (2.4, 5.0)
#: Still stretches at least this long (s) measure the weather's drift.
DRIFT_MIN_STILL_S = 20.0


class BaroWarning(UserWarning):
    """A barometer input was repaired or is missing; the message says what was done."""


def pressure_to_height(p_hpa, p0_hpa: float | None = None) -> np.ndarray:
    """Height in m above the reference pressure ``p0_hpa`` (default: the first finite
    sample) for pressures ``p_hpa`` (hPa). Non-finite samples stay NaN.

    Raises:
        ValueError: a finite pressure outside 300–1200 hPa (not hPa, or not a barometer),
            naming the first such sample; no finite sample at all.
    """
    p = np.asarray(p_hpa, dtype=np.float64)
    fin = np.isfinite(p)
    bad = fin & ((p < 300.0) | (p > 1200.0))
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"pressure sample {i} is {p[i]!r}: expected hPa within 300–1200 "
                         "(is it in Pa or kPa?)")
    if not fin.any():
        raise ValueError("pressure has no finite sample")
    p0 = float(p[fin][0]) if p0_hpa is None else float(p0_hpa)
    return 44330.8 * (1.0 - (p / p0) ** 0.190263)


def pressure_onto(t, t_p, p_hpa) -> np.ndarray:
    """Pressure readings ``p_hpa`` at their own times ``t_p`` (s) interpolated onto ``t``
    (s), NaN outside their span (nothing is extrapolated).

    Raises:
        ValueError: the two clocks do not overlap (e.g. one in Unix seconds, the other since
            boot) or the pressure times are not increasing.
    """
    t = np.asarray(t, dtype=np.float64)
    t_p = np.asarray(t_p, dtype=np.float64)
    p = np.asarray(p_hpa, dtype=np.float64)
    if t_p.shape != p.shape or t_p.ndim != 1:
        raise ValueError(f"pressure times {t_p.shape} and values {p.shape} differ in shape")
    if np.any(np.diff(t_p) <= 0):
        i = int(np.argmax(np.diff(t_p) <= 0)) + 1
        raise ValueError(f"pressure time {i} ({t_p[i]!r} s) does not increase")
    lo, hi = max(t[0], t_p[0]), min(t[-1], t_p[-1])
    if hi <= lo:
        raise ValueError(f"pressure clock ({t_p[0]:.3f}–{t_p[-1]:.3f} s) does not overlap the "
                         f"IMU clock ({t[0]:.3f}–{t[-1]:.3f} s): the sensors are on different "
                         "clocks; map them onto one first")
    out = np.interp(t, t_p, p)
    out[(t < t_p[0]) | (t > t_p[-1])] = np.nan
    return out


def _fill(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    fin = np.isfinite(x)
    if fin.all():
        return x
    return np.interp(t, t[fin], x[fin])


@dataclass
class FloorResult:
    """``floor`` (N,) int relative to the start (0), ``height`` (N,) m smoothed barometric
    height relative to the start, ``rate`` (N,) m/s its derivative, ``floor_height`` m and
    where it came from (``"given"``, ``"data"`` or ``"default"``)."""

    floor: np.ndarray
    height: np.ndarray
    rate: np.ndarray
    floor_height: float
    floor_height_source: str
    notes: list[str] = field(default_factory=list)


def _still_segments(t: np.ndarray, rate: np.ndarray, *, still_rate: float,
                    min_s: float) -> list[tuple[int, int]]:
    still = np.abs(rate) < still_rate
    segs = []
    i, n = 0, len(t)
    while i < n:
        if not still[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and still[j + 1]:
            j += 1
        if t[j] - t[i] >= min_s:
            segs.append((i, j + 1))
        i = j + 1
    return segs


def floor_height_from_data(t, h, rate, *, still_rate: float = 0.05,
                           min_still_s: float = 5.0) -> float | None:
    """The floor height in m seen in a smoothed height ``h`` (m) with rate ``rate`` (m/s):
    the median spacing of neighbouring still levels (height held for ``min_still_s`` s) that
    lie within :data:`FLOOR_HEIGHT_RANGE_M`; a spacing of two floors counts as half. None when
    the walk never changes floor. The weather's drift (the median slope of the still
    stretches) is removed first."""
    t, h, rate = (np.asarray(a, dtype=np.float64) for a in (t, h, rate))
    segs = _still_segments(t, rate, still_rate=still_rate, min_s=min_still_s)
    # Within a still stretch the true height is constant: its slope is the weather's drift,
    # which would otherwise stretch or shrink the spacing of levels visited in turn.
    # Only long stretches say anything about it (short ones carry the ends of stairs), and
    # weather moves at most ~2 hPa/h (≈ 0.005 m/s).
    slopes = [np.polyfit(t[a:b], h[a:b], 1)[0] for a, b in segs
              if t[b - 1] - t[a] >= DRIFT_MIN_STILL_S]
    drift = float(np.clip(np.median(slopes), -0.005, 0.005)) if slopes else 0.0
    hc = h - drift * (t - t[0])
    levels = sorted(float(np.median(hc[a:b])) for a, b in segs)
    merged: list[list[float]] = []
    for v in levels:
        if merged and v - merged[-1][-1] < 1.0:
            merged[-1].append(v)
        else:
            merged.append([v])
    centres = [float(np.median(m)) for m in merged]
    lo, hi = FLOOR_HEIGHT_RANGE_M
    gaps = []
    for d in np.diff(centres):
        for k in (1, 2, 3):
            if lo <= d / k <= hi:
                gaps.append(d / k)
                break
    return float(np.median(gaps)) if gaps else None


def detect_floors(t, height, *, floor_height: float | None = None, smooth_hz: float = 0.2,
                  switch_frac: float = 0.6, drift_tau_s: float = 60.0,
                  still_rate: float = 0.05) -> FloorResult:
    """Floors relative to the start from barometric height ``height`` (m, e.g. from
    :func:`pressure_to_height`) at times ``t`` (s).

    The height is low-passed at ``smooth_hz`` (zero phase); the floor height is ``floor_height``
    when given, else :func:`floor_height_from_data`, else :data:`DEFAULT_FLOOR_HEIGHT_M`. A floor
    changes when the height is ``switch_frac`` floor heights from the current floor's level,
    which follows the height while it is still (``|dh/dt| < still_rate`` m/s, time constant
    ``drift_tau_s``) so weather drift is not taken for a floor change. Where the local
    sample rate strays more than :data:`strapdown._rate.RATE_TOL` from the median rate, the
    smoothing runs on a uniform grid and is read back at ``t`` (a note says so).
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    h = np.ascontiguousarray(height, dtype=np.float64)
    if t.shape != h.shape:
        raise ValueError(f"height has shape {h.shape}, expected {t.shape} to match t")
    notes = []
    fin = np.isfinite(h)
    if fin.sum() < 2:
        raise ValueError("height has fewer than two finite samples")
    if not fin.all():
        notes.append(f"{int((~fin).sum())} missing height samples interpolated")
    spread = step_spread(t)
    if not spread.regular:
        notes.append(f"{spread.describe()}: height smoothed on a uniform grid and read back")
    hs = lowpass(t, _fill(t, h), smooth_hz, spread)
    hs = hs - hs[0]
    rate = np.gradient(hs, t)
    if floor_height is not None:
        if not (np.isfinite(floor_height) and floor_height > 0):
            raise ValueError(f"floor_height must be positive m, got {floor_height!r}")
        fh, src = float(floor_height), "given"
    else:
        found = floor_height_from_data(t, hs, rate, still_rate=still_rate)
        fh, src = (found, "data") if found is not None else (DEFAULT_FLOOR_HEIGHT_M, "default")
    floor = np.asarray(_core.pdr_floors(t, hs, rate, fh, switch_frac, drift_tau_s, still_rate))
    return FloorResult(floor=floor.astype(np.int64), height=hs, rate=rate, floor_height=fh,
                       floor_height_source=src, notes=notes)


def warn(msg: str) -> None:
    warnings.warn(msg, BaroWarning, stacklevel=3)
