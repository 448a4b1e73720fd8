"""Allan deviation of gyroscope data and the noise figures read off it (IEEE Std 952)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _core
from ._common import CalibrationError, clean_triad

#: σ_min / B for flicker (bias instability) noise: √(2 ln 2 / π).
BI_FACTOR = float(np.sqrt(2 * np.log(2) / np.pi))


@dataclass
class AllanResult:
    """Overlapping Allan deviation ``adev`` (K,3) rad/s at ``taus`` (K,) s, with per axis the
    angle random walk ``arw`` rad/√s (= white-noise density rad/s/√Hz; σ at τ = 1 s on the
    −½ slope), the ``bias_instability`` rad/s (flat minimum / 0.664) at ``tau_min`` s and the
    rate random walk ``rrw`` rad/s/√s (σ at τ = 3 s on the +½ slope; NaN if the recording is
    too short to show it). Lines are read only where τ ≤ a tenth of the recording, and need
    two points on their slope; ``taus``/``adev`` keep that range."""

    taus: np.ndarray
    adev: np.ndarray
    arw: np.ndarray
    bias_instability: np.ndarray
    tau_min: np.ndarray
    rrw: np.ndarray
    rate: float

    @property
    def arw_deg_sqrt_h(self) -> np.ndarray:
        """Angle random walk in the datasheet unit °/√h."""
        return np.degrees(self.arw) * 60.0

    @property
    def bias_instability_deg_h(self) -> np.ndarray:
        return np.degrees(self.bias_instability) * 3600.0

    def noise_settings(self) -> dict:
        """The filters' noise settings from the figures (mean over axes): ``gyr_noise_density``
        rad/s/√Hz, ``gyr_noise_std`` rad/s per sample at this rate, ``gyr_bias_random_walk``
        rad/s/√s (the bias process noise; the bias instability bounds it when RRW is not
        visible: B / √τ_min)."""
        arw = float(np.mean(self.arw))
        rrw = float(np.nanmean(self.rrw)) if np.isfinite(self.rrw).any() else float(
            np.mean(self.bias_instability / np.sqrt(self.tau_min)))
        return {"gyr_noise_density": arw, "gyr_noise_std": arw * np.sqrt(self.rate),
                "gyr_bias_random_walk": rrw}

    def mekf_settings(self, base=None):
        """``MekfSettings`` (the default orientation filter's) with its gyroscope noise
        density (°/s/√Hz) and bias random walk (°/s/√s) set from these figures, the rest of
        ``base`` (default: the defaults) kept. Use: ``estimate_orientation(rec,
        settings=res.mekf_settings())``."""
        import dataclasses

        from ..orientation import MekfSettings

        s = self.noise_settings()
        return dataclasses.replace(
            base if base is not None else MekfSettings(),
            gyro_noise_dps_rthz=float(np.degrees(s["gyr_noise_density"])),
            bias_rw_dps_rts=float(np.degrees(s["gyr_bias_random_walk"])))

    def plot(self, path: str | Path, *, title: str = "Allan deviation") -> Path:
        """Log-log plot of the curves with the fitted −½ (ARW), flat (bias instability) and
        +½ (RRW) lines; returns the path written."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 5))
        for k, (axis, col) in enumerate(zip("xyz", ("C3", "C2", "C0"), strict=True)):
            ax.loglog(self.taus, np.degrees(self.adev[:, k]) * 3600, color=col,
                      label=f"{axis}: ARW {self.arw_deg_sqrt_h[k]:.3f}°/√h, "
                            f"BI {self.bias_instability_deg_h[k]:.2f}°/h")
            ax.loglog(self.taus, np.degrees(self.arw[k] / np.sqrt(self.taus)) * 3600, ":",
                      color=col, lw=1)
            ax.axhline(np.degrees(self.bias_instability[k] * BI_FACTOR) * 3600, color=col,
                       ls="--", lw=0.8)
            if np.isfinite(self.rrw[k]):
                ax.loglog(self.taus, np.degrees(self.rrw[k] * np.sqrt(self.taus / 3)) * 3600,
                          "-.", color=col, lw=1)
        ax.set_xlabel("τ (s)")
        ax.set_ylabel("Allan deviation (°/h)")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        out = Path(path)
        fig.savefig(out, dpi=110, bbox_inches="tight")
        plt.close(fig)
        return out


def allan_deviation(x, rate: float, *, taus=None, per_decade: int = 10) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
    """Overlapping Allan deviation of rate samples ``x`` (N,) or (N,3) at ``rate`` Hz, at
    ``taus`` s (rounded to whole samples) or log-spaced (``per_decade``) up to N/(2·rate)
    (computed in the Rust core). Returns ``(taus, adev)`` in the unit of ``x``. Raises
    :class:`CalibrationError` for other shapes, non-finite samples or ``rate``, and ``taus``
    that are not positive or longer than half the recording."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise CalibrationError(f"allan_deviation: x must be numbers ({e})") from None
    if a.ndim not in (1, 2) or len(a) == 0:
        raise CalibrationError(f"allan_deviation: x has shape {a.shape}, expected (N,) or "
                               "(N, K) with N > 0")
    if not (np.isfinite(rate) and rate > 0):
        raise CalibrationError(f"allan_deviation: rate must be a positive number of Hz, got "
                               f"{rate}")
    one = a.ndim == 1
    a = a.reshape(len(a), -1)
    if not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
        raise CalibrationError(f"allan_deviation: sample {bad} is not finite")
    n = len(a)
    if taus is None:
        mmax = (n - 1) // 2
        if mmax < 1:
            raise CalibrationError(f"allan_deviation: {n} samples are too few")
        m = np.unique(np.round(np.logspace(0, np.log10(mmax), per_decade
                                           * max(1, int(np.log10(mmax)) + 1))).astype(int))
    else:
        tau = np.atleast_1d(np.asarray(taus, float))
        if tau.size == 0 or not np.all(np.isfinite(tau) & (tau > 0)):
            raise CalibrationError(f"allan_deviation: taus must be positive numbers of s, got "
                                   f"{tau.tolist()}")
        # the overlapping estimator needs two clusters of m samples
        if tau.max() * rate > n // 2 + 0.5:
            raise CalibrationError(f"allan_deviation: τ = {tau.max():g} s is longer than half "
                                   f"the recording ({n // 2 / rate:g} s at {rate:g} Hz)")
        m = np.unique(np.maximum(1, np.round(tau * rate)).astype(int))
    ms = [int(v) for v in m]
    dev = np.column_stack([_core.allan_deviation(np.ascontiguousarray(a[:, k]), float(rate),
                                                 ms) for k in range(a.shape[1])])
    return m / rate, (dev[:, 0] if one else dev)


def _line_at(taus, dev, slope: float, tau_ref: float) -> float:
    """σ at ``tau_ref`` of the line of ``slope`` through the points whose local log-log slope
    is within ±0.25 of it (median of the individual intercepts); NaN if there are none."""
    lt, ld = np.log10(taus), np.log10(dev)
    local = np.gradient(ld, lt)
    sel = np.abs(local - slope) < 0.25
    if slope < 0:
        # the white-noise line holds at short τ: take that region only
        sel &= taus <= taus[np.argmin(dev)]
    else:
        sel &= taus >= taus[np.argmin(dev)]
    if sel.sum() < 2:
        return float("nan")
    return float(10 ** np.median(ld[sel] - slope * (lt[sel] - np.log10(tau_ref))))


def gyro_noise(gyr, rate: float, *, per_decade: int = 10) -> AllanResult:
    """Allan deviation of a static gyroscope recording ``gyr`` (N,3) rad/s at ``rate`` Hz and
    the noise figures read off it (see :class:`AllanResult`)."""
    w, keep = clean_triad(gyr, "gyr", min_samples=100, unit="rad/s")
    if not keep.all():
        raise CalibrationError("gyro_noise: the recording has unusable samples; the Allan "
                               "deviation needs an unbroken series")
    taus, dev = allan_deviation(w, rate, per_decade=per_decade)
    # long τ rest on few independent clusters: their curve is too noisy to read lines off
    ok = np.all(np.isfinite(dev) & (dev > 0), axis=1) & (taus <= len(w) / rate / 10)
    taus, dev = taus[ok], dev[ok]
    arw = np.array([_line_at(taus, dev[:, k], -0.5, 1.0) for k in range(3)])
    # with no −½ region visible, the shortest τ still bounds the white noise
    arw = np.where(np.isfinite(arw), arw, dev[0] * np.sqrt(taus[0]))
    i = np.argmin(dev, axis=0)
    bi = dev[i, range(3)] / BI_FACTOR
    rrw = np.array([_line_at(taus, dev[:, k], 0.5, 3.0) for k in range(3)])
    return AllanResult(taus, dev, arw, bi, taus[i], rrw, float(rate))
