"""Trajectory plots written as PNG: top view with the reference, height over time, error over
time (matplotlib, non-interactive backend)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .plots import _pyplot, _save

__all__ = ["plot_trajectory"]


def plot_trajectory(t: np.ndarray, pos: Mapping[str, np.ndarray], path: str | Path, *,
                    ref: tuple[np.ndarray, np.ndarray] | None = None,
                    checkpoints: np.ndarray | None = None,
                    error: tuple[np.ndarray, np.ndarray] | None = None,
                    unreliable: np.ndarray | None = None, title: str = "") -> Path:
    """Write a figure: top view (x east, y north, m), height over time and, when ``error``
    ``(t, err_m)`` is given, the error over time.

    Args:
        t: (N,) s, the times of every array in ``pos``.
        pos: label → (N, 3) positions m (ENU, aligned to the reference if there is one).
        ref: ``(t_ref, pos_ref)`` dense reference (drawn black).
        checkpoints: (K, 2|3) reference points (drawn as crosses).
        error: ``(t_err, err_m)`` error over time.
        unreliable: (N,) bool, samples drawn red on the first trajectory's top view.
    """
    plt = _pyplot()
    n_rows = 3 if error is not None else 2
    fig = plt.figure(figsize=(9, 3.2 * n_rows + 2))
    gs = fig.add_gridspec(n_rows + 1, 1, height_ratios=[2.2] + [1] * n_rows)
    ax_top = fig.add_subplot(gs[0:2, 0])
    ax_z = fig.add_subplot(gs[2, 0])
    for label, p in pos.items():
        ax_top.plot(p[:, 0], p[:, 1], lw=1, label=label)
        ax_z.plot(t, p[:, 2], lw=1, label=label)
    if unreliable is not None and np.any(unreliable) and pos:
        p0 = next(iter(pos.values()))
        ax_top.plot(p0[unreliable, 0], p0[unreliable, 1], ".", ms=2, color="red",
                    label="flagged unreliable")
    if ref is not None:
        tr, pr = ref
        ax_top.plot(pr[:, 0], pr[:, 1], color="black", lw=1.2, label="reference")
        ax_z.plot(tr, pr[:, 2], color="black", lw=1.2, label="reference")
    if checkpoints is not None and len(checkpoints):
        ax_top.plot(checkpoints[:, 0], checkpoints[:, 1], "x", color="black", ms=5,
                    label="checkpoints")
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel("east (m)")
    ax_top.set_ylabel("north (m)")
    ax_top.legend(fontsize=8, loc="best")
    ax_top.grid(alpha=0.3)
    if title:
        ax_top.set_title(title)
    ax_z.set_xlabel("time (s)")
    ax_z.set_ylabel("height (m)")
    ax_z.grid(alpha=0.3)
    if error is not None:
        ax_e = fig.add_subplot(gs[3, 0])
        ax_e.plot(error[0], error[1], color="tab:red", lw=1)
        ax_e.set_xlabel("time (s)")
        ax_e.set_ylabel("position error (m)")
        ax_e.grid(alpha=0.3)
    return _save(fig, path)
