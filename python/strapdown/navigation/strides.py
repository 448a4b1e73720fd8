"""Stride-level views of a foot track: how rectilinear its straight strides are (the gate
for heuristic drift elimination) and the offline smoothing of each swing.

Both work on a finished track (positions and stance flags), not inside the filter.
"""

from __future__ import annotations

import math

import numpy as np


def rectilinear_strides(pos: np.ndarray, zv: np.ndarray, min_stride: float = 0.4,
                        straight_tol: float = math.radians(20.0)) -> tuple[float, float, int]:
    """How well a walk's straight strides cluster on four directions 90° apart.

    ``pos`` (N, 3) m ENU, ``zv`` (N,) bool stances. A stride is the horizontal displacement
    between the ends of consecutive stances; it is straight when it and the stride before it
    are both at least ``min_stride`` m and differ in heading by at most ``straight_tol`` rad.
    Returns ``(cluster, axis, n)``: the length-weighted resultant length of ``4ψ`` over the
    straight strides (1 = all on one set of axes, about 0 = directions spread evenly), the
    axes' direction in rad from east in [−π/4, π/4) (NaN without straight strides) and the
    number of straight strides. Corridors give 0.85–0.99 on the datasets (foot_gx5, x-io's
    long loop); a walk that turns at arbitrary angles scores low.
    """
    zv = np.asarray(zv, bool)
    e = np.diff(np.r_[0, zv.astype(np.int8), 0])
    ends = np.flatnonzero(e == -1) - 1
    d = np.diff(np.asarray(pos, float)[ends, :2], axis=0)
    if len(d) < 2:
        return 0.0, math.nan, 0
    length = np.hypot(d[:, 0], d[:, 1])
    psi = np.arctan2(d[:, 1], d[:, 0])
    long = length >= min_stride
    turn = np.abs(np.angle(np.exp(1j * np.diff(psi))))
    straight = np.r_[False, (turn <= straight_tol) & long[1:] & long[:-1]]
    n = int(straight.sum())
    if n == 0:
        return 0.0, math.nan, 0
    w = length[straight]
    z = np.sum(w * np.exp(4j * psi[straight])) / w.sum()
    return float(abs(z)), float(np.angle(z) / 4), n


def smooth_swings(t: np.ndarray, pos: np.ndarray, vel: np.ndarray, zv: np.ndarray,
                  max_gap_s: float = 0.1) -> np.ndarray:
    """Positions (N, 3) m with each stance's update corrections spread back over its swing.

    Between updates the INS integrates ``p_k = p_{k-1} + (v_{k-1} + v_k)/2 · dt`` exactly, so
    ``pos`` minus that prediction is the correction the updates injected at each sample. The
    corrections made during a stance undo the error that built up over the swing before it;
    spreading their sum ``C`` back over that swing as ``C · (j / n)`` (sample ``j`` of ``n``: a
    velocity error growing from the swing's start integrates to a position error growing with
    it) and holding every stance sample at its final corrected position is a cheap fixed-
    interval smoother (PyShoe mean ARMSE 0.0603 → 0.0542 m; ``j²`` weights give the same).
    Samples after a gap longer than ``max_gap_s`` s carry no correction; a last swing without
    a stance after it is left as filtered. ``t`` (N,) s, ``vel`` (N, 3) m/s, ``zv`` (N,) bool.
    """
    pos = np.asarray(pos, float)
    vel = np.asarray(vel, float)
    dt = np.diff(np.asarray(t, float))
    jump = np.zeros_like(pos)
    jump[1:] = pos[1:] - pos[:-1] - 0.5 * (vel[1:] + vel[:-1]) * dt[:, None]
    jump[1:][dt > max_gap_s] = 0.0
    edges = np.diff(np.r_[0, np.asarray(zv, bool).astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out = pos.copy()
    for i in range(1, len(starts)):
        a, b, c = stops[i - 1], starts[i], stops[i]
        corr = np.cumsum(jump[b:c], axis=0)
        total = corr[-1]
        out[b:c] += total - corr
        n = b - a
        if n > 0:
            out[a:b] += (np.arange(1, n + 1) / (n + 1))[:, None] * total
    return out
