"""Heading: angle helpers, the phone-to-walking-direction offset, and the magnetometer's
reference (with the gyro's drift) for our 6-D frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import geomag
from ..rotations import quat_rotate
from .model import PdrSettings


def _circ_mean(a: np.ndarray, w: np.ndarray | None = None) -> float:
    z = np.exp(1j * a)
    return float(np.angle(np.sum(z if w is None else w * z)))


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _heading_offset(acc_h: np.ndarray, fwd: np.ndarray, walking: np.ndarray) -> float:
    """Angle (rad) from the phone's pointing direction to the walking axis: principal axis of
    the horizontal linear acceleration expressed in the phone-forward frame, the branch nearer
    the phone's direction (the person walks where the phone roughly points). 0 when the axis
    is not clear (eigenvalue ratio < 1.5)."""
    c, s = np.cos(fwd[walking]), np.sin(fwd[walking])
    ax, ay = acc_h[walking, 0], acc_h[walking, 1]
    f = c * ax + s * ay
    left = -s * ax + c * ay
    if len(f) < 50:
        return 0.0
    cov = np.cov(np.vstack([f, left]))
    ev = np.linalg.eigvalsh(cov)
    if ev[0] <= 0 or ev[1] / ev[0] < 1.5:
        return 0.0
    ang = 0.5 * math.atan2(2 * cov[0, 1], cov[0, 0] - cov[1, 1])
    return float(_wrap(ang))


@dataclass
class _MagFit:
    """The magnetometer's reference for our gyro frame (see :func:`_mag_reference`)."""

    ref: np.ndarray          # (N,) rad: rotation of our 6-D frame onto magnetic east/north
    drift: float             # rad/s gyro yaw drift included in ``ref``
    drift_sigma: float       # rad/s standard deviation of ``drift``
    scatter_deg: float       # robust SD of the magnetometer heading about the fitted line
    norm_ratio: float        # median field strength / the model's (NaN without a model)
    trusted: bool            # steady and plausible: its heading may overrule HDE's drift
    why: str = ""
    ref_sigma: float = float("nan")  # rad: standard error of the reference at ``t_mid``
    t_mid: float = float("nan")      # s: weighted mean time of the samples (the line's centre)


def _weighted_median(x: np.ndarray, w: np.ndarray) -> float:
    o = np.argsort(x)
    c = np.cumsum(w[o])
    return float(x[o][np.searchsorted(c, 0.5 * c[-1])])


def _mag_reference(t: np.ndarray, q: np.ndarray, mag: np.ndarray, use: np.ndarray,
                   expect: geomag.GeomagField | None, fit_drift: bool,
                   s: PdrSettings | None = None, fit_if_trusted: bool = False) -> _MagFit:
    """Rotation (rad, per sample) of our 6-D frame onto magnetic east/north, the gyro's yaw
    drift (rad/s) it includes, and whether the magnetometer can be trusted for heading.

    Each usable sample says where magnetic north lies in our frame; the samples are weighted
    by how close their field strength and dip are to the model's (or to the walk's median) and
    averaged over the walk. The reference is a straight line in time (a constant gyro yaw
    bias), fitted robustly: disturbances are local and average out along a walk, a bias grows
    steadily. The fitted slope has a standard error from the residual scatter, with samples
    counted as independent only every ``mag_corr_s`` (a disturbance is a place, passed in
    about a second or two); it is combined with the prior on a calibrated gyro's residual
    bias (``drift_prior_deg_s``), so a short or noisy walk yields almost no drift while a
    long clean one is followed. Without ``fit_drift`` (or ``fit_if_trusted`` and a trusted
    magnetometer) the reference is constant.

    The magnetometer is *trusted* when its heading stays within ``mag_trust_deg`` (robust SD)
    of the gyro's over the walk after the drift, and its strength is within
    ``mag_norm_tol`` of the model's when a model is known: a clean field (the Microsoft
    buildings: 3–8°) rather than a disturbed one (IPIN: 10–17°, 63–76 % of the model's
    strength).
    """
    s = s or PdrSettings()
    n = len(t)
    mn = quat_rotate(q, mag)
    alpha = np.arctan2(mn[:, 1], mn[:, 0])  # where magnetic north lies in our frame
    norm = np.linalg.norm(mag, axis=1)
    dip = np.degrees(np.arctan2(-mn[:, 2], np.hypot(mn[:, 0], mn[:, 1])))
    ok = use & np.isfinite(alpha)
    nan = float("nan")
    if not ok.any():
        return _MagFit(np.full(n, np.nan), 0.0, nan, nan, nan, False,
                       "no usable magnetometer sample")
    if expect is not None:
        w = np.exp(-0.5 * ((norm - expect.total) / 10.0) ** 2
                   - 0.5 * ((dip - expect.inclination_deg) / 15.0) ** 2)
        norm_ratio = float(np.median(norm[ok]) / expect.total)
    else:
        med = np.median(norm[ok])
        w = np.exp(-0.5 * ((norm - med) / 10.0) ** 2)
        norm_ratio = nan
    w = np.where(ok, w, 0.0)
    if w.sum() <= 0:
        w = ok.astype(float)
    d = np.pi / 2 - alpha
    c0 = _circ_mean(d, w)
    r = _wrap(d - c0)
    tm = float(np.sum(w * t) / np.sum(w))
    x = t - tm
    c1, slope = 0.0, 0.0
    for _ in range(5):
        res = r - c1 - slope * x
        ww = w / (1.0 + (res / math.radians(20.0)) ** 2)
        a = np.array([[ww.sum(), (ww * x).sum()], [(ww * x).sum(), (ww * x * x).sum()]])
        bvec = np.array([(ww * r).sum(), (ww * x * r).sum()])
        if abs(np.linalg.det(a)) < 1e-12:
            break
        c1, slope = np.linalg.solve(a, bvec)
    res = _wrap(r - c1 - slope * x)
    sel = w > 0
    scatter = 1.4826 * _weighted_median(np.abs(res[sel]), w[sel])
    n_ok, span_ok = int(np.count_nonzero(ok)), float(np.ptp(t[ok]))
    n_eff = 1.0
    if n_ok >= 3 and span_ok > 0:
        fs = (n_ok - 1) / span_ok
        n_eff = max(float(w.sum() ** 2 / np.sum(w * w)) / (fs * s.mag_corr_s), 1.0)
    var_x = float(np.sum(w * x * x) / w.sum())
    sig_m = scatter / math.sqrt(n_eff * var_x) if var_x > 0 else math.inf
    sig_p = math.radians(s.drift_prior_deg_s)
    # The prior (zero drift, sig_p) and the magnetometer's slope (sig_m) combined.
    k = sig_p**2 / (sig_p**2 + sig_m**2) if math.isfinite(sig_m) else 0.0
    drift_sigma = math.sqrt(k) * sig_m if math.isfinite(sig_m) else sig_p
    trusted = (math.degrees(scatter) < s.mag_trust_deg
               and (not math.isfinite(norm_ratio) or abs(norm_ratio - 1.0) < s.mag_norm_tol))
    if not (fit_drift or (fit_if_trusted and trusted)):
        return _MagFit(np.full(n, c0), 0.0, sig_p, math.degrees(scatter), norm_ratio, trusted,
                       ref_sigma=scatter / math.sqrt(n_eff), t_mid=tm)
    lim = math.radians(1.0)
    drift = float(np.clip(k * slope, -lim, lim))
    # x is centred on the weighted mean time, so the offset c1 holds for the shrunk slope.
    return _MagFit(c0 + c1 + drift * x, drift, drift_sigma, math.degrees(scatter), norm_ratio,
                   trusted, ref_sigma=scatter / math.sqrt(n_eff), t_mid=tm)


def _pointing(q: np.ndarray, pointing: str) -> np.ndarray:
    """Unwrapped azimuth (N,) rad, counter-clockwise from our frame's x, of where the phone
    points (``PdrSettings.pointing``) at orientations ``q`` (N, 4) sensor → level frame."""
    n = len(q)
    ey = quat_rotate(q, np.tile([0.0, 1.0, 0.0], (n, 1)))
    ez = quat_rotate(q, np.tile([0.0, 0.0, 1.0], (n, 1)))
    if pointing == "y":
        # The y axis's azimuth does not change when the phone rolls about it or pitches, so
        # a hand rolling the phone with the gait makes no false turn; only when y is nearly
        # vertical (phone upright, |y_up| > 0.9) is the screen's normal −z blended in.
        fv = ey - ez * np.clip((np.abs(ey[:, 2:3]) - 0.9) / 0.1, 0.0, 1.0)
    else:
        fv = ey - ez
    return np.unwrap(np.arctan2(fv[:, 1], fv[:, 0]))


def _step_headings(psi: np.ndarray, steps: np.ndarray, i0: int, window: int) -> np.ndarray:
    """Each step's heading (rad): the circular mean of the walking direction ``psi`` (N,) rad
    since the previous step (or the start sample ``i0``), over at most ``window`` samples."""
    H = np.zeros(len(steps))
    prev = i0
    for k, p in enumerate(steps):
        a = max(prev, p - window)
        H[k] = _circ_mean(psi[a:p + 1])
        prev = p
    return H
