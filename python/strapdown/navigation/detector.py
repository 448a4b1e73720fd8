"""The zero-velocity detector: the SHOE statistic, the Rust detector's flags (on a uniform
grid where the rate varies), trimmed runs and the removal of mid-swing stances.

Its own module because it is usable on its own (:func:`detect_zero_velocity`) and the foot
INS only consumes its flags.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from .._rate import in_gap, nearest_index, on_grid, step_spread, uniform_grid
from ..recording import Recording
from .inputs import _clean_inputs, _median_dt
from .settings import G0, DetectorSettings


def _statistic(acc, gyr, dt_med, det: DetectorSettings, g: float) -> np.ndarray:
    return _core.shoe_statistic(np.ascontiguousarray(acc), np.ascontiguousarray(gyr), dt_med,
                                det.core_params(g))


def _zv_flags(t, acc, gyr, dt_med, det: DetectorSettings, g: float):
    """Trimmed detector flags (N,) bool and the SHOE statistic (N,). The detector's window
    and durations count samples at ``dt_med``; where the local rate strays more than
    :data:`strapdown._rate.RATE_TOL` from it, both are computed on a uniform grid and read
    back at the nearest grid point."""
    spread = step_spread(t)
    if not spread.regular:
        tg = uniform_grid(t, spread)
        gap = in_gap(t, tg, spread)
        acc, gyr = on_grid(t, tg, acc), on_grid(t, tg, gyr)
        acc[gap] = np.nan  # never still on data that is not there
        gyr[gap] = np.nan
        back = nearest_index(tg, t)
        zv, stat = _zv_flags(tg, acc, gyr, float(tg[1] - tg[0]), det, g)
        return zv[back], stat[back]
    stat = np.asarray(_statistic(acc, gyr, dt_med, det, g))
    zv = _core.zv_detect(stat, dt_med, det.core_params(g), det.method == "adaptive")
    return _trim_runs(np.asarray(zv, bool), det.trim_s, dt_med), stat


def detect_zero_velocity(rec: Recording, settings: DetectorSettings | None = None, *,
                         g: float = G0) -> tuple[np.ndarray, np.ndarray]:
    """Zero-velocity flags (N,) bool and the SHOE statistic (N,) for a recording.

    ``g`` m/s² is used unless ``settings.g`` is set. Unusable samples are never still. Where
    the local sample rate strays more than :data:`strapdown._rate.RATE_TOL` from the median,
    the detector runs on a uniform grid and is read back at the samples.
    """
    det = settings or DetectorSettings()
    if det.method not in ("adaptive", "shoe"):
        raise ValueError(f"detector method {det.method!r}: expected 'adaptive' or 'shoe'")
    t, dt, gyr, acc, _, _ = _clean_inputs(rec)
    zv, stat = _zv_flags(t, acc, gyr, _median_dt(dt), det, g)
    return _drop_extra_stances(zv, stat, t, det), stat


def _drop_extra_stances(zv: np.ndarray, stat: np.ndarray, t: np.ndarray,
                        det: DetectorSettings) -> np.ndarray:
    """``zv`` without foot-down events that split one swing in two.

    One foot touches the ground once per stride: where the swing from the end of the event
    before an event to the start of the event after it is shorter than ``extra_gap`` local
    swings (the median of the 8 neighbouring swings, accepted between 0.2 and 2 s), the event
    is less still than both neighbours (its lowest statistic above theirs), and the statistic
    on both sides of it peaks above 1/``ratio`` of the neighbouring swings' median peak (both
    sides are parts of a swing: a foot shuffled between two still parts of one stance moves far
    less), it is a dip of the statistic in mid-swing and its samples are dropped (a ZUPT there
    stops a foot moving at 1–3 m/s and cuts the stride short)."""
    if not det.extra_gap > 0 or det.method != "adaptive" or not zv.any():
        return zv
    edges = np.diff(np.r_[0, zv.astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    # Runs closer than min_swing_s are one event (as in the detector's recovery).
    groups: list[list[int]] = [[0]]
    for i in range(1, len(starts)):
        if t[starts[i]] - t[stops[i - 1] - 1] < det.min_swing_s:
            groups[-1].append(i)
        else:
            groups.append([i])
    if len(groups) < 4:
        return zv
    a = np.array([starts[g[0]] for g in groups])
    b = np.array([stops[g[-1]] for g in groups])
    low = np.array([np.min(stat[x:y]) for x, y in zip(a, b, strict=True)])
    swing = t[a[1:]] - t[b[:-1] - 1]  # swing[j]: after event j
    peak = np.array([np.max(stat[x:y]) for x, y in zip(b[:-1], a[1:], strict=True)])
    out = zv.copy()
    for i in range(1, len(groups) - 1):
        nb = np.r_[np.arange(max(0, i - 5), i - 1), np.arange(i + 1, min(len(swing), i + 5))]
        if len(nb) < 3:
            continue
        typical = float(np.median(swing[nb]))
        if not 0.2 <= typical <= 2.0:
            continue
        joined = t[a[i + 1]] - t[b[i - 1] - 1]
        # Both sides must be parts of a swing: a foot shuffled between two still parts of
        # one stance moves far less than in its strides.
        moving = min(peak[i - 1], peak[i]) >= float(np.median(peak[nb])) / det.ratio
        if (joined < det.extra_gap * typical and low[i] > max(low[i - 1], low[i + 1])
                and moving):
            out[a[i]:b[i]] = False
    return out


def _trim_runs(zv: np.ndarray, trim_s: float, dt: float) -> np.ndarray:
    """``zv`` with each True run shortened by ``trim_s`` s at both ends (runs that vanish are
    dropped)."""
    n = int(round(trim_s / dt)) if trim_s > 0 else 0
    if n == 0 or not zv.any():
        return zv
    edges = np.diff(np.r_[0, zv.astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1) + n, np.flatnonzero(edges == -1) - n
    out = np.zeros_like(zv)
    for a, b in zip(starts, stops, strict=True):
        if b > a:
            out[a:b] = True
    return out
