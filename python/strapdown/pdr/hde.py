"""Heuristic drift elimination: which steps are straight, how well they fit the building's
axes, the drift rate that puts them best on those axes, and the snapping (Rust
``strapdown_core::pdr::heading``)."""

from __future__ import annotations

import math

import numpy as np

from .. import _core
from .heading import _wrap
from .model import PdrSettings


def _straight(H: np.ndarray, half: int, tol: float) -> np.ndarray:
    u = np.unwrap(H)
    n = len(u)
    out = np.zeros(n, dtype=bool)
    for k in range(n):
        w = u[max(0, k - half):k + half + 1]
        out[k] = np.ptp(w) < tol
    return out


def _grid_weights(H: np.ndarray, ts: np.ndarray, s: PdrSettings) -> np.ndarray:
    """Weights of the steps for the building's directions: straight steps only, early ones
    counting more (the gyro's drift grows with time: 1/(1 + Δt/60 s))."""
    if len(H) <= 2 * s.hde_half_window + 1:
        return np.zeros(len(H))
    ok = _straight(H, s.hde_half_window, math.radians(s.straight_tol_deg))
    return ok / (1.0 + (ts - ts[0]) / 60.0)


def _grid_strength(H: np.ndarray, w: np.ndarray, s: PdrSettings) -> float:
    """How well the straight steps' headings fit ``hde_directions`` axes: the length of the
    weighted n-fold circular mean (1 = all on the grid, ~0 = no common axes)."""
    if np.count_nonzero(w) < 5:
        return 0.0
    return float(abs(np.sum(w * np.exp(1j * s.hde_directions * H))) / np.sum(w))


def _eliminate_drift(H: np.ndarray, t_steps: np.ndarray, drift_fitted: bool, drift_lim: float,
                     s: PdrSettings, notes: list[str]
                     ) -> tuple[np.ndarray, float, float, np.ndarray]:
    """Step headings ``H`` (rad, at times ``t_steps`` s) after drift elimination (package
    docstring, step 6), the building's dominant direction (rad; NaN when not used) and the
    drift rate (rad/s) removed; ``drift_lim`` rad/s bounds the drift search, ``drift_fitted``
    says the magnetometer already removed the drift (for ``hde="auto"``); last, which steps
    were snapped to an axis ((len(H),) bool, all False when HDE was not used). Why HDE was
    not used is appended to ``notes``."""
    hde_drift = 0.0
    on_axis = np.zeros(len(H), dtype=bool)
    dom = float("nan")
    gw = _grid_weights(H, t_steps, s) if len(H) else np.zeros(0)
    grid = _grid_strength(H, gw, s)
    use_hde = bool(s.hde) if s.hde != "auto" else not drift_fitted
    if s.hde == "auto" and not use_hde:
        notes.append("no drift elimination: the magnetometer already removed the gyro's drift "
                     "(hde='auto')")
    elif use_hde and np.count_nonzero(gw) < 5:
        notes.append("no drift elimination: fewer than 5 straight steps")
    elif use_hde:
        # The building's axes and a steady gyro drift together: the drift rate that puts the
        # straight steps best on a grid, searched over ±max_hde_drift_deg_s, or only within
        # the uncertainty of the drift a trusted magnetometer has measured (a grid the walk
        # does not follow exactly must not bend a heading the magnetometer confirms).
        ts_ = t_steps - t_steps[0]
        rates = np.linspace(-drift_lim, drift_lim, 201)
        z = np.exp(1j * s.hde_directions * (H[None, :] - rates[:, None] * ts_[None, :]))
        rate = float(rates[np.argmax(np.abs(z @ gw))])
        hde_drift = rate
        Hd = _wrap(H - rate * ts_)
        dom = float(_core.pdr_dominant_direction(np.ascontiguousarray(Hd),
                                                    np.ascontiguousarray(gw, dtype=np.float64),
                                                    s.hde_directions))
        Hc, snapped = _core.pdr_eliminate_drift(np.ascontiguousarray(Hd), dom, s.hde_directions,
                                                math.radians(s.snap_tol_deg),
                                                s.hde_half_window,
                                                math.radians(s.straight_tol_deg))
        straight = gw > 0
        frac = float(np.asarray(snapped)[straight].mean()) if straight.any() else 0.0
        if frac < s.min_on_grid:
            # Most straight stretches lie off the axes: not a rectilinear building.
            notes.append(f"drift elimination dropped: only {frac:.0%} of the straight steps "
                         f"lie on the building's axes (grid strength {grid:.2f})")
            dom = float("nan")
            hde_drift = 0.0
        else:
            H = np.asarray(Hc)
            on_axis = np.asarray(snapped, dtype=bool)
    return H, dom, hde_drift, on_axis
