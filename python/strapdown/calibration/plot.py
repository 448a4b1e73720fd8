"""Calibration plots (PNG): magnetometer samples on the sphere with the coverage map,
accelerometer pose norms."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_magnetometer(raw, cal, path: str | Path, *, title: str = "") -> Path:
    """Raw and corrected samples (3-D scatter, µT) beside the equal-area coverage map of the
    corrected directions; returns the path written."""
    plt = _pyplot()
    raw = np.asarray(raw, float)
    raw = raw[np.all(np.isfinite(raw), axis=1)]
    cor = cal.apply(raw)
    fig = plt.figure(figsize=(14, 4.6))
    fig.subplots_adjust(wspace=0.35)
    for i, (pts, name) in enumerate(((raw, "raw"), (cor, "corrected"))):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        # rasterized: tens of thousands of markers would make an SVG/PDF of tens of MB
        ax.scatter(*pts.T, s=3, c=np.linalg.norm(pts, axis=1), cmap="viridis", rasterized=True)
        if name == "corrected":
            u, v = np.mgrid[0:2 * np.pi:30j, 0:np.pi:15j]
            f = cal.field_strength
            ax.plot_wireframe(f * np.cos(u) * np.sin(v), f * np.sin(u) * np.sin(v),
                              f * np.cos(v), color="0.7", lw=0.4)
        ax.set_title(f"{name} (µT)")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
    ax = fig.add_subplot(1, 3, 3)
    counts = cal.coverage_counts
    from matplotlib.colors import LogNorm

    # Log scale: a rest phase piles thousands of samples into one cell and would wash out
    # the cells that matter, those with a few samples or none (shown white).
    shown = np.where(counts > 0, counts, np.nan)
    im = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis",
                   norm=LogNorm(vmin=1, vmax=max(2, counts.max())), extent=(-180, 180, -1, 1))
    ax.set_xlabel("longitude (°)")
    ax.set_ylabel("z of unit field (equal-area)")
    ax.set_title(f"coverage {cal.coverage:.0%} of {counts.size} cells")
    fig.colorbar(im, ax=ax, label="samples (log; white: none)")
    verdict = "valid 3-D" if cal.valid_3d else ("level only" if cal.level_only else "NOT 3-D")
    fig.suptitle(f"{title} {cal.method}: {verdict}".strip())
    out = Path(path)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_accelerometer(cal, path: str | Path, *, title: str = "") -> Path:
    """Norm of each static pose before and after calibration against g; returns the path."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    k = np.arange(len(cal.poses))
    ax.plot(k, np.linalg.norm(cal.poses, axis=1), "o", label="raw")
    ax.plot(k, np.linalg.norm(cal.apply(cal.poses), axis=1), "s", label="calibrated")
    ax.axhline(cal.g, color="k", lw=0.8, label=f"g = {cal.g:.4f} m/s²")
    ax.set_xlabel("static pose")
    ax.set_ylabel("|a| (m/s²)")
    ax.set_title(f"{title} {cal.method}".strip())
    ax.legend()
    out = Path(path)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return out
