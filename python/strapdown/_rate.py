"""How far a recording's sample period strays from its median, and filtering that stays right
when it strays: the fixed-rate filters (PDR low-pass, barometer smoothing, foot detector
windows) count samples, so they are only right where the local rate is the median rate.

Measured on the shared recordings (gaps left out, see :data:`GAP_STEPS`):
the largest 1-s local rate error is 3.6 % (IPIN phone logs, dropped samples), 2.0 % (x-io
NGIMU, dropped samples), 0.8 % (Microsoft traces) and ≤ 0.1 % (PyShoe, foot_gx5, x-IMU);
:data:`RATE_TOL` sits well above all of them. Jitter about a steady rate (±30 % per step) stays
well inside it: the filters' errors come from the local mean rate, not single steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core

#: A step longer than this many 90th-percentile steps is a gap (missing data), not jitter or
#: a slower stretch of the clock.
GAP_STEPS = 3.0
#: Window, s, over which the local sample rate is compared with the median rate (about a
#: step of a walk, and longer than the periods the filters pass).
RATE_WINDOW_S = 1.0
#: Largest relative error of the local rate that the fixed-rate filters tolerate: their
#: cutoffs and windows are off by as much.
RATE_TOL = 0.10


@dataclass(frozen=True)
class StepSpread:
    """The sample steps of a time base ``t`` s: ``median_s``, ``mean_s`` (gaps left out),
    ``p1_s``/``p99_s`` percentiles, ``rate_error`` the largest relative deviation of the mean
    step over any :data:`RATE_WINDOW_S` window from the median step, ``n_gaps`` steps longer
    than ``gap_s`` (:data:`GAP_STEPS` 90th-percentile steps)."""

    median_s: float
    mean_s: float
    p1_s: float
    p99_s: float
    rate_error: float
    n_gaps: int
    gap_s: float

    @property
    def regular(self) -> bool:
        """True when a filter at the median rate is right everywhere (within RATE_TOL)."""
        return self.rate_error <= RATE_TOL

    def describe(self) -> str:
        return (f"sample steps {1e3 * self.median_s:.3g} ms median, {1e3 * self.mean_s:.3g} ms "
                f"mean, 1–99 % {1e3 * self.p1_s:.3g}–{1e3 * self.p99_s:.3g} ms; the local rate "
                f"strays {100 * self.rate_error:.0f} % from the median's (tolerance "
                f"{100 * RATE_TOL:.0f} %)")


def step_spread(t) -> StepSpread:
    """:class:`StepSpread` of increasing times ``t`` (N,) s, N ≥ 2."""
    dt = np.diff(np.asarray(t, dtype=np.float64))
    med = float(np.median(dt))
    gap_s = GAP_STEPS * float(np.percentile(dt, 90))
    gap = dt > gap_s
    d = dt[~gap]
    w = max(int(round(RATE_WINDOW_S / med)), 2)
    k = len(d) // w
    if k:
        local = d[: k * w].reshape(k, w).mean(axis=1)
    else:
        local = np.array([d.mean()])
    err = float(np.max(np.abs(local / med - 1.0)))
    return StepSpread(med, float(d.mean()), float(np.percentile(d, 1)),
                      float(np.percentile(d, 99)), err, int(gap.sum()), gap_s)


def uniform_grid(t, spread: StepSpread) -> np.ndarray:
    """A uniform time grid over ``t`` at the finer of the median and mean step (so the grid
    resolves the samples' rate wherever it is higher)."""
    t = np.asarray(t, dtype=np.float64)
    h = min(spread.median_s, spread.mean_s)
    n = int(np.floor((t[-1] - t[0]) / h + 1e-9)) + 1
    return t[0] + h * np.arange(n)


def lowpass(t, x, fc: float, spread: StepSpread | None = None) -> np.ndarray:
    """Zero-phase low-pass of ``x`` (N,) sampled at ``t`` (N,) s with cutoff ``fc`` Hz.

    Regular steps: the fixed-rate filter at the median rate (exactly as before). Irregular
    ones: ``x`` is interpolated onto a uniform grid, filtered there and read back at ``t``.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.ascontiguousarray(x, dtype=np.float64)
    spread = spread or step_spread(t)
    if spread.regular:
        return np.asarray(_core.pdr_lowpass(x, 1.0 / spread.median_s, fc))
    tg = uniform_grid(t, spread)
    xg = np.ascontiguousarray(np.interp(tg, t, x))
    yg = np.asarray(_core.pdr_lowpass(xg, 1.0 / (tg[1] - tg[0]), fc))
    return np.interp(t, tg, yg)


def nearest_index(ts: np.ndarray, x) -> np.ndarray:
    """Index into increasing ``ts`` (M ≥ 2) of the element nearest to each of ``x``."""
    x = np.asarray(x, dtype=np.float64)
    i = np.clip(np.searchsorted(ts, x), 1, len(ts) - 1)
    return i - ((x - ts[i - 1]) < (ts[i] - x))


def on_grid(t: np.ndarray, tg: np.ndarray, a):
    """``a`` (N,) or (N, K) sampled at ``t``, linearly interpolated at ``tg``; None stays
    None. Grid points inside a gap of ``t`` are not data: use :func:`in_gap` to flag them."""
    if a is None:
        return None
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        return np.interp(tg, t, a)
    return np.column_stack([np.interp(tg, t, a[:, k]) for k in range(a.shape[1])])


def in_gap(t: np.ndarray, tg: np.ndarray, spread: StepSpread) -> np.ndarray:
    """(len(tg),) True where a grid point is farther than half a gap step (``spread.gap_s``)
    from every sample of ``t``."""
    return np.abs(t[nearest_index(t, tg)] - tg) > 0.5 * spread.gap_s
