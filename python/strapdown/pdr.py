"""Hand-held navigation: pedestrian dead reckoning with drift elimination and floors.

``track_handheld(rec, start=...)`` (also ``sd.track(rec, mode="handheld")`` once wired) runs:

1. gyroscope bias from the recording's still stretches (median rate while the phone rests);
2. our own 6-D orientation filter (:func:`strapdown.estimate_orientation`, gyroscope and
   accelerometer only, so the building's disturbed field cannot bend the attitude);
3. steps: peaks of the low-passed *vertical* linear acceleration (the phone's acceleration
   rotated to ENU, minus g), with a valley between peaks, at most one per ``min_interval``,
   none while the phone is waved — turning faster than ``max_rotation_rate`` while it tumbles
   about several axes or is shaken sideways (a fast one-axis swing while the phone bounces
   up and down is the hand moving with the gait) — and only in bouts of at least ``min_run``
   steps each within ``max_interval`` of the next: Rust ``strapdown_core::pdr::steps``;
4. step length (:func:`step_lengths`): proportional to each step's frequency (its deviation
   from the walk's median weighted by how much of it can be gait rather than peak-timing
   jitter, :func:`frequency_weight`) with the walker's own walk ratio, found from the walk's
   median cadence and a preferred walking speed (``"preferred-speed"``, default), or the
   fixed walk ratio (Sekiya & Nagasaki 1998), or Weinberg ``K·(a_max − a_min)^¼``;
   optionally calibrated by
   :func:`calibrate_step_length` on a walk of known length; steps taken while the barometric
   height changes are stairs steps with a short horizontal length (``stairs_step_m``);
5. heading: where the phone points (the azimuth of its y axis, which a roll of the phone in the
   hand does not change; the screen normal only when y is nearly vertical), plus the offset
   between the phone and the walking direction (principal axis of the horizontal acceleration
   while walking), referenced to true north by the circular mean over the walk of magnetometer
   heading minus gyro heading — each sample weighted by how close its field's strength and dip
   are to the World Magnetic Model's — plus the declination at the start
   (:mod:`strapdown.geomag`, or given); where the magnetometer is steady and plausible
   (``mag_trust``) the gyro's drift it measures is removed on any walk and bounds the drift
   that step 6 may add;
6. heuristic drift elimination: the building's dominant direction found from the walk's own
   straight stretches, each straight stretch snapped to the nearest of the four axes when
   within ``snap_tol_deg``, the correction interpolated between them (Rust
   ``strapdown_core::pdr::heading``);
7. floors from the barometer (:mod:`strapdown.baro`), with stairs told from a lift by whether
   steps are taken while the height changes.

Only the start (position, floor, time and lat/lon for the declination) is used from any ground
truth.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import re
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core, baro, geomag
from .orientation import estimate_orientation
from .recording import Recording
from .rotations import quat_rotate

__all__ = ["HandheldResult", "PdrSettings", "PdrWarning", "Start", "calibrate_step_length",
           "checkpoint_errors", "detect_steps", "frequency_weight", "handheld_trajectory",
           "plot_handheld", "step_lengths", "track_handheld"]

G = 9.80665


class PdrWarning(UserWarning):
    """Hand-held navigation repaired an input or ran without a sensor; the message says what."""


@dataclass
class PdrSettings:
    """One configuration for every walk (SI units; angles in degrees where named _deg).

    ``hde``: heuristic drift elimination on (True, default), off (False), or ``"auto"``: on
    only where the gyro's drift is not already removed by the magnetometer fit (no magnetometer,
    a known start heading, or a walk shorter than ``min_drift_fit_s``). ``min_on_grid``: HDE
    is dropped when fewer than this fraction of the straight steps lie on the building's axes
    (0.75: measured 0.87–1.0 on the rectilinear walks, 0.50–0.61 where the walk has diagonal
    legs or the building is not rectilinear).

    ``mag_trust``: judge the magnetometer per walk. It is trusted for heading when its heading
    stays within ``mag_trust_deg`` (robust SD) of the gyro's after a steady drift, and (with a
    World Magnetic Model at the start) its median strength is within ``mag_norm_tol`` of the
    model's (measured: Microsoft 3.0–7.4°, no model; IPIN 9.0–14.1° at 63–76 % of the
    model's strength). A trusted magnetometer's drift is used on walks of any length and
    bounds HDE's drift search to ``hde_trust_sigmas`` of its standard deviation. The drift's
    standard error counts samples as independent every ``mag_corr_s`` (a disturbance is a
    place), and is combined with a prior of ``drift_prior_deg_s`` on a calibrated gyro's
    residual bias. ``gait_cv``: the gait's own step-time variability (2–3 % in healthy
    adults, Hausdorff 2005) against which the measured spread of the step frequencies is
    judged (:func:`frequency_weight`); None takes every step's frequency at face value.

    ``pointing``: where the phone points, ``"y"`` (default) the azimuth of its y axis (falling
    back to the screen normal only when y is nearly vertical), ``"y-z"`` the horizontal part
    of y − z (changes with the phone's roll). ``freq_window``: steps in the running median of
    the step interval that gives each step's frequency.

    Step length defaults are literature values, not fitted to any test walk: a preferred
    indoor walking speed of 1.0 m/s while holding and reading a phone (dual-task walking is
    slower than the ~1.3 m/s of free walking), Weinberg's ``K`` of 0.47 for a hand-held phone's
    vertical acceleration in m/s², and a walk ratio of 0.0065 m per step/min (Sekiya &
    Nagasaki 1998: 0.0064–0.0067 for healthy adults at any speed). The waving gate's
    ``swing_axis_frac`` and ``swing_max_hv`` sit between the values measured while walking
    (≥ 0.8, ≤ 0.4) and while waving (≈ 0.5, ≈ 1.2); ``swing_axis_frac`` above 1 makes every
    rotation faster than ``max_rotation_rate`` waving (the rate-only gate).
    """

    orientation_method: str = "madgwick"
    orientation_settings: dict = field(default_factory=dict)
    lowpass_hz: float = 3.0
    step_threshold: float = 0.5
    valley_frac: float = 0.5
    min_interval: float = 0.3
    max_interval: float = 1.5
    max_rotation_rate: float = 2.5
    swing_axis_frac: float = 0.75
    swing_max_hv: float = 0.8
    min_run: int = 4
    step_model: str = "preferred-speed"
    weinberg_k: float = 0.47
    walk_ratio_m_per_spm: float = 0.0065
    preferred_speed: float = 1.0
    step_scale: float = 1.0
    stairs_rate: float = 0.12
    stairs_step_m: float = 0.3
    mag_while_walking: bool = True
    mag_drift_fit: bool = True
    min_drift_fit_s: float = 60.0
    use_heading_offset: bool = True
    min_offset_deg: float = 25.0
    hde: bool | str = True
    hde_directions: int = 4
    snap_tol_deg: float = 15.0
    straight_tol_deg: float = 20.0
    hde_half_window: int = 3
    min_on_grid: float = 0.75
    max_hde_drift_deg_s: float = 1.0
    mag_trust: bool = True
    mag_trust_deg: float = 9.0
    mag_norm_tol: float = 0.2
    mag_corr_s: float = 2.0
    drift_prior_deg_s: float = 0.2
    hde_trust_sigmas: float = 2.0
    floor_height: float | None = None
    pointing: str = "y"
    freq_window: int = 3
    gait_cv: float | None = 0.025

    def __post_init__(self) -> None:
        if self.pointing not in ("y", "y-z"):
            raise ValueError(f"PdrSettings.pointing must be 'y' or 'y-z', got {self.pointing!r}")
        if not (isinstance(self.freq_window, int) and self.freq_window >= 1):
            raise ValueError(f"PdrSettings.freq_window must be a positive number of steps, got "
                             f"{self.freq_window!r}")
        if not (isinstance(self.hde_trust_sigmas, (int, float))
                and math.isfinite(self.hde_trust_sigmas) and self.hde_trust_sigmas >= 0):
            raise ValueError(f"PdrSettings.hde_trust_sigmas must be a number >= 0, got "
                             f"{self.hde_trust_sigmas!r}")
        if self.gait_cv is not None and not (isinstance(self.gait_cv, (int, float))
                                             and math.isfinite(self.gait_cv)
                                             and self.gait_cv > 0):
            raise ValueError(f"PdrSettings.gait_cv must be a positive fraction or None, got "
                             f"{self.gait_cv!r}")
        if self.hde not in (True, False, "auto"):
            raise ValueError(f"PdrSettings.hde must be True, False or 'auto', got {self.hde!r}")
        if self.step_model not in ("weinberg", "walk-ratio", "preferred-speed"):
            raise ValueError(f"step_model must be 'preferred-speed', 'weinberg' or "
                             f"'walk-ratio', got "
                             f"{self.step_model!r}")
        for name in ("lowpass_hz", "step_threshold", "min_interval", "max_interval",
                     "max_rotation_rate", "weinberg_k", "walk_ratio_m_per_spm", "step_scale",
                     "preferred_speed", "swing_max_hv", "swing_axis_frac",
                     "stairs_step_m", "mag_trust_deg", "mag_norm_tol", "mag_corr_s",
                     "drift_prior_deg_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PdrSettings.{name} must be a positive number, got {v!r}")


@dataclass
class Start:
    """The known start: ``pos`` (2,) or (3,) m in the output frame, ``floor`` (int, absolute,
    as the caller numbers floors), ``t`` s on the recording's clock (None: the first sample),
    ``lat_lon_deg`` for the declination, ``heading_deg`` optional known initial heading
    (counter-clockwise from east) that replaces the magnetometer reference."""

    pos: Any = (0.0, 0.0)
    floor: int = 0
    t: float | None = None
    lat_lon_deg: tuple[float, float] | None = None
    heading_deg: float | None = None


@dataclass
class HandheldResult:
    """Hand-held track. ``t`` (N,) s, ``pos`` (N, 3) m (east, north, height above the start),
    ``floor`` (N,) int relative to the start floor (0 = the start's floor; add
    ``start.floor`` for the absolute number), ``heading`` (N,) rad walking direction
    counter-clockwise from east; ``steps_*`` per step: sample index, time s, horizontal length
    m, heading rad, stairs flag; ``declination_deg`` used, ``heading_offset_deg`` phone →
    walking direction, ``dominant_deg`` the building's axis, ``floor_height`` m,
    ``notes`` what was assumed or repaired, ``quat_wxyz`` (N, 4) our 6-D orientation
    (sensor → a level frame whose yaw is the gyroscope's, before the heading reference);
    ``mag_trusted`` whether the magnetometer's heading was trusted (steady and plausible),
    ``mag_drift_deg_s`` the gyro's yaw drift °/s (counter-clockwise positive) removed with
    the magnetometer, ``hde_drift_deg_s`` the further drift °/s removed by drift
    elimination."""

    t: np.ndarray
    pos: np.ndarray
    floor: np.ndarray
    heading: np.ndarray
    height: np.ndarray
    steps_index: np.ndarray
    steps_t: np.ndarray
    steps_length: np.ndarray
    steps_heading: np.ndarray
    steps_stairs: np.ndarray
    start: Start
    declination_deg: float
    heading_offset_deg: float
    dominant_deg: float
    floor_height: float | None
    floor_changes: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    quat_wxyz: np.ndarray | None = None
    mag_trusted: bool = False
    mag_drift_deg_s: float = 0.0
    hde_drift_deg_s: float = 0.0

    @property
    def distance(self) -> float:
        """Walked horizontal distance, m."""
        return float(self.steps_length.sum())


def _warn(notes: list[str], msg: str) -> None:
    notes.append(msg)
    warnings.warn(msg, PdrWarning, stacklevel=3)


def _fill_rows(t: np.ndarray, a: np.ndarray, name: str, notes: list[str]) -> np.ndarray:
    bad = ~np.isfinite(a).all(axis=1)
    if not bad.any():
        return a
    if bad.all():
        raise ValueError(f"{name} has no finite sample")
    _warn(notes, f"{name}: {int(bad.sum())} non-finite samples (first at sample "
                 f"{int(np.argmax(bad))}, t={t[int(np.argmax(bad))]:.3f} s) interpolated "
                 "over; no step is counted inside such a gap")
    out = a.copy()
    for k in range(a.shape[1]):
        out[bad, k] = np.interp(t[bad], t[~bad], a[~bad, k])
    return out


def _rest_bias(t: np.ndarray, gyr: np.ndarray, acc: np.ndarray, fs: float) -> np.ndarray:
    w = max(int(fs), 3)
    kern = np.ones(w) / w
    an = np.linalg.norm(acc, axis=1)
    m = np.convolve(an, kern, "same")
    var = np.convolve(an * an, kern, "same") - m * m
    gn = np.convolve(np.linalg.norm(gyr, axis=1), kern, "same")
    rest = (var < 0.1**2) & (gn < 0.1)
    if rest.sum() < 2 * fs:
        return np.zeros(3)
    return np.median(gyr[rest], axis=0)


def _circ_mean(a: np.ndarray, w: np.ndarray | None = None) -> float:
    z = np.exp(1j * a)
    return float(np.angle(np.sum(z if w is None else w * z)))


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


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


def _tumbling(gyr: np.ndarray, fs: float, axis_frac: float) -> np.ndarray:
    """True where the rotation over the surrounding 3 s is spread over several axes: the
    largest eigenvalue of the rate's second-moment matrix is below ``axis_frac`` of its trace.
    A hand swinging with the gait, a turn, or a phone rolling in the hand rotates about one
    axis (fraction ≥ 0.8 measured on the shared phone walks); waving it tumbles (≈ 0.5). Over
    less than a couple of strides a single wave can look like a swing."""
    m = _window_mean(gyr[:, :, None] * gyr[:, None, :], max(int(round(3.0 * fs)), 3))
    ev = np.linalg.eigvalsh(m)
    tr = ev.sum(axis=1)
    return ev[:, -1] < axis_frac * np.where(tr > 0, tr, np.inf)


def _window_mean(x: np.ndarray, w: int) -> np.ndarray:
    """Mean over a centred window of ``w`` samples (shorter at the ends), per column."""
    n = len(x)
    w = min(max(w, 1), n)
    lo = np.clip(np.arange(n) - w // 2, 0, n)
    hi = np.clip(np.arange(n) + w - w // 2, 0, n)
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    return (c[hi] - c[lo]) / (hi - lo).reshape((-1,) + (1,) * (x.ndim - 1))


def _shaken(lin_acc_enu: np.ndarray, fs: float, max_ratio: float) -> np.ndarray:
    """True where, over the surrounding 3 s, the horizontal linear acceleration's RMS is at
    least ``max_ratio`` times the vertical one: walking bounces the phone mainly up and down
    (ratio 0.3–0.4 measured while a hand swings the phone on the Microsoft traces), waving
    shakes it in every direction (≈ 1.2 in the IPIN logs' waving phase)."""
    w = max(int(round(3.0 * fs)), 3)
    h = _window_mean(lin_acc_enu[:, 0] ** 2 + lin_acc_enu[:, 1] ** 2, w)
    v = _window_mean(lin_acc_enu[:, 2] ** 2, w)
    return h >= max_ratio**2 * v


def detect_steps(t, vert_acc, rot_rate, settings: PdrSettings | None = None) -> np.ndarray:
    """Indices of steps in a low-passed vertical linear acceleration ``vert_acc`` (m/s²) at
    times ``t`` (s), given the low-passed rotation rate ``rot_rate`` (rad/s) (see the module
    docstring, step 3)."""
    s = settings or PdrSettings()
    t, a, r = (np.ascontiguousarray(x, dtype=np.float64) for x in (t, vert_acc, rot_rate))
    return np.asarray(_core.pdr_detect_steps(t, a, r, s.step_threshold, s.valley_frac,
                                             s.min_interval, s.max_interval,
                                             s.max_rotation_rate, s.min_run), dtype=np.int64)


def step_lengths(t_steps: np.ndarray, stairs: np.ndarray | None = None,
                 settings: PdrSettings | None = None) -> np.ndarray:
    """Horizontal step lengths (m) of steps at times ``t_steps`` (s) from their frequency.

    ``"walk-ratio"``: length = ``walk_ratio_m_per_spm`` × cadence (steps/min): within one
    walker the walk ratio stays constant over speeds (Sekiya & Nagasaki 1998).

    ``"preferred-speed"`` (default): the walk ratio is the walker's own. People of every size
    walk at about the same preferred speed (indoors, looking at a phone, about
    ``preferred_speed`` = 1.0 m/s), while their preferred cadence rises as their legs get
    shorter, so the walk's median level cadence f̄ gives this walker's ratio
    r = v/f̄², and each step is r·f: its length grows with its own frequency, as within one
    walker, from a length at f̄ that suits the walker. Frequencies are from the 3-step median
    interval; steps after a pause get the typical interval. ``stairs`` steps are left out of
    f̄ (their length is set by the caller).
    """
    s = settings or PdrSettings()
    ts = np.asarray(t_steps, dtype=np.float64)
    if len(ts) == 0:
        return np.zeros(0)
    dt = np.diff(ts, prepend=np.nan)
    ok = (dt > 0) & (dt <= s.max_interval)
    typical = float(np.median(dt[ok])) if ok.any() else 0.6
    dt = np.where(ok, dt, typical)
    h = s.freq_window // 2
    if len(dt) > 2 * h and h > 0:  # one missed or doubled peak must not make a giant or tiny step
        pad = np.pad(dt, h, mode="edge")
        dt = np.median(np.lib.stride_tricks.sliding_window_view(pad, 2 * h + 1), axis=1)
    f = 1.0 / dt
    level = ok if stairs is None else ok & ~np.asarray(stairs, dtype=bool)
    f_pref = float(np.median(f[level])) if level.sum() >= 3 else 1.0 / typical
    f = f_pref + frequency_weight(f[level] if level.sum() >= 3 else f, s) * (f - f_pref)
    if s.step_model == "walk-ratio":
        return s.walk_ratio_m_per_spm * 60.0 * f
    return s.preferred_speed / f_pref**2 * f


def frequency_weight(f: np.ndarray, settings: PdrSettings | None = None) -> float:
    """How much of a step's measured frequency deviation from the walk's median is the gait's
    (0–1): var_gait / (var_gait + var_noise), with the gait's own step-time variability
    ``gait_cv`` (healthy adults walking steadily: 2–3 %, Hausdorff 2005) and the measured
    spread of ``f`` (Hz, robust coefficient of variation) as gait plus peak-timing noise. A
    hand-held phone's peaks jitter (measured 5–8 % after the 3-step median, with the
    alternating intervals of timing noise), so a step's frequency says little about its
    length and the walk's median cadence carries the walker's length. ``gait_cv=None``
    keeps every deviation (weight 1)."""
    s = settings or PdrSettings()
    f = np.asarray(f, dtype=np.float64)
    f = f[np.isfinite(f)]
    if s.gait_cv is None or len(f) < 3:
        return 1.0
    med = float(np.median(f))
    cv = 1.4826 * float(np.median(np.abs(f - med))) / med if med > 0 else 0.0
    return float(min(1.0, s.gait_cv**2 / cv**2)) if cv > 0 else 1.0


def _record_date(rec: Recording) -> _dt.datetime | None:
    phone = rec.meta.get("phone", {}) if isinstance(rec.meta, dict) else {}
    text = phone.get("Date of creation") if isinstance(phone, dict) else None
    if text:
        m = re.search(r"(\w{3}) (\d{1,2}) [\d:]+ \S+ (\d{4})", text)
        if m:
            try:
                return _dt.datetime.strptime(f"{m[1]} {m[2]} {m[3]}", "%b %d %Y")
            except ValueError:
                pass
    if len(rec.t) and 1.0e9 < rec.t[0] < 4.0e9:  # Unix seconds (Microsoft traces)
        return _dt.datetime.fromtimestamp(float(rec.t[0]), _dt.UTC)
    return None


def _start_from(rec: Recording, start: Start | dict | None) -> Start:
    if isinstance(start, Start):
        return start
    if isinstance(start, dict):
        return Start(**start)
    if start is not None:
        raise TypeError(f"start must be a Start, a dict or None, got {type(start).__name__}")
    cp = rec.truth.checkpoints if rec.truth is not None else None
    if cp is None or len(cp) == 0:
        return Start()
    ll = None if cp.lat_lon_deg is None else tuple(map(float, cp.lat_lon_deg[0]))
    fl = 0 if cp.floor is None else int(cp.floor[0])
    return Start(pos=np.asarray(cp.pos[0], dtype=np.float64)[:2], floor=fl, t=float(cp.t[0]),
                 lat_lon_deg=ll)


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
        return _MagFit(np.full(n, c0), 0.0, sig_p, math.degrees(scatter), norm_ratio, trusted)
    lim = math.radians(1.0)
    drift = float(np.clip(k * slope, -lim, lim))
    # x is centred on the weighted mean time, so the offset c1 holds for the shrunk slope.
    return _MagFit(c0 + c1 + drift * x, drift, drift_sigma, math.degrees(scatter), norm_ratio,
                   trusted)


def calibrate_step_length(rec: Recording, distance_m: float,
                          settings: PdrSettings | None = None) -> PdrSettings:
    """Settings whose ``step_scale`` makes the walk ``rec`` come out ``distance_m`` m long
    (a per-user calibration from a walk of known length; every stair step counts as
    ``stairs_step_m``)."""
    s = settings or PdrSettings()
    if not (math.isfinite(distance_m) and distance_m > 0):
        raise ValueError(f"distance_m must be positive m, got {distance_m!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdrWarning)
        r = track_handheld(rec, start=Start(), settings=dataclasses.replace(s, step_scale=1.0))
    flat = float(r.steps_length[~r.steps_stairs].sum())
    stairs = float(r.steps_length[r.steps_stairs].sum())
    if flat <= 0:
        raise ValueError(f"{rec.source or 'recording'}: no walking steps found to calibrate on")
    return dataclasses.replace(s, step_scale=max(distance_m - stairs, 0.1) / flat)


def _check(rec: Recording) -> None:
    if not isinstance(rec, Recording):
        raise TypeError(f"track_handheld needs a Recording, got {type(rec).__name__}")
    src = rec.source or "recording"
    t = np.asarray(rec.t, dtype=np.float64)
    if len(t) < 10:
        raise ValueError(f"{src}: {len(t)} samples, need at least 10 for step detection")
    if not np.isfinite(t).all():
        i = int(np.argmax(~np.isfinite(t)))
        raise ValueError(f"{src}: time stamp {i} is {t[i]!r}, expected finite seconds")
    d = np.diff(t)
    if (d <= 0).any():
        i = int(np.argmax(d <= 0)) + 1
        raise ValueError(f"{src}: time stamp {i} ({t[i]!r} s) does not increase")


def track_handheld(rec: Recording, start: Start | dict | None = None, *,
                   settings: PdrSettings | None = None, declination_deg: float | None = None,
                   date: _dt.date | float | None = None, orientation: Any = None,
                   **settings_kw: Any) -> HandheldResult:
    """Hand-held pedestrian dead reckoning (module docstring), from ``start`` on.

    Args:
        rec: the recording (``acc``, ``gyr``; ``mag`` for an absolute heading; ``pressure``
            hPa for floors).
        start: a :class:`Start` (or dict of its fields); None takes the first of
            ``rec.truth.checkpoints`` (position, floor, time, lat/lon) if any, else the
            origin at the first sample.
        settings, settings_kw: :class:`PdrSettings` and individual overrides.
        declination_deg: magnetic declination (east positive); default from the World
            Magnetic Model at the start's lat/lon on ``date`` (default: the file's date).
        date: the walk's date for the declination.
        orientation: (N, 4) sensor → ENU quaternions to use instead of our filter (e.g. the
            phone's own, ``rec.truth.extra["phone_quat_wxyz"]``, for comparison).

    Returns:
        :class:`HandheldResult` on the recording's samples (positions before the start time
        are the start).
    """
    _check(rec)
    if settings is not None and not isinstance(settings, PdrSettings):
        raise TypeError(f"track_handheld: settings must be PdrSettings, got "
                        f"{type(settings).__name__}")
    names = {f.name for f in dataclasses.fields(PdrSettings)}
    unknown = sorted(set(settings_kw) - names)
    if unknown:
        raise TypeError(f"track_handheld: unknown settings {unknown}; valid: {sorted(names)}")
    s = dataclasses.replace(settings or PdrSettings(), **settings_kw)
    notes: list[str] = []
    st = _start_from(rec, start)
    src = rec.source or "recording"
    t = np.ascontiguousarray(rec.t, dtype=np.float64)
    fs = 1.0 / float(np.median(np.diff(t)))
    gyr = np.asarray(rec.gyr, dtype=np.float64)
    acc = np.asarray(rec.acc, dtype=np.float64)
    if rec.valid is not None and not np.all(rec.valid):
        gyr, acc = gyr.copy(), acc.copy()
        gyr[~rec.valid] = np.nan
        acc[~rec.valid] = np.nan
    gap = ~(np.isfinite(gyr).all(axis=1) & np.isfinite(acc).all(axis=1))
    gyr = _fill_rows(t, gyr, f"{src}: gyr", notes)
    acc = _fill_rows(t, acc, f"{src}: acc", notes)
    t0 = t[0] if st.t is None else float(st.t)
    if t[0] - 1.0 <= t0 < t[0]:
        notes.append(f"start time {t0:.3f} s is {t[0] - t0:.3f} s before the first sample; "
                     "starting at the first sample")
        t0 = t[0]
    if not (t[0] <= t0 <= t[-1]):
        raise ValueError(f"{src}: start time {t0!r} s is outside the recording "
                         f"({t[0]:.3f}–{t[-1]:.3f} s): is it on another clock?")
    i0 = int(np.searchsorted(t, t0))

    n = len(t)
    if orientation is None:
        bias = _rest_bias(t, gyr, acc, fs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            q = estimate_orientation(gyr - bias, acc, None, t=t, method=s.orientation_method,
                                     **s.orientation_settings).quat_wxyz
    else:
        q = np.asarray(orientation, dtype=np.float64)
        if q.shape != (n, 4):
            raise ValueError(f"{src}: orientation has shape {q.shape}, expected ({n}, 4)")
        bad = ~np.isfinite(q).all(axis=1)
        if bad.all():
            raise ValueError(f"{src}: orientation has no finite sample")
        if bad.any():
            _warn(notes, f"{src}: orientation: {int(bad.sum())} non-finite samples (first at "
                         f"sample {int(np.argmax(bad))}) interpolated over")
            q = _fill_rows(t, q, "orientation", [])
            q = q / np.linalg.norm(q, axis=1, keepdims=True)
    acc_n = quat_rotate(q, acc)
    vert = np.asarray(_core.pdr_lowpass(np.ascontiguousarray(acc_n[:, 2] - G), fs,
                                        s.lowpass_hz))
    rot = np.asarray(_core.pdr_lowpass(np.ascontiguousarray(np.linalg.norm(gyr, axis=1)), fs,
                                       2.0))
    # Only a tumbling or shaken phone is waved: a fast rotation about one axis while the phone
    # mostly bounces up and down is the hand swinging with the gait (or a turn), and its
    # steps count.
    lin = acc_n - np.array([0.0, 0.0, G])
    waved = _tumbling(gyr, fs, s.swing_axis_frac) | _shaken(lin, fs, s.swing_max_hv)
    rot = np.where(waved, rot, 0.0)
    vert_masked = vert.copy()
    vert_masked[gap] = np.nan
    steps = detect_steps(t, vert_masked, rot, s)
    steps = steps[steps > i0]

    # Where the phone points (``pointing``).
    ey = quat_rotate(q, np.tile([0.0, 1.0, 0.0], (n, 1)))
    ez = quat_rotate(q, np.tile([0.0, 0.0, 1.0], (n, 1)))
    if s.pointing == "y":
        # The y axis's azimuth does not change when the phone rolls about it or pitches, so
        # a hand rolling the phone with the gait makes no false turn; only when y is nearly
        # vertical (phone upright, |y_up| > 0.9) is the screen's normal −z blended in.
        fv = ey - ez * np.clip((np.abs(ey[:, 2:3]) - 0.9) / 0.1, 0.0, 1.0)
    else:
        fv = ey - ez
    fwd = np.unwrap(np.arctan2(fv[:, 1], fv[:, 0]))

    # Absolute reference: declination + magnetometer over the walk (or a given heading).
    lat_lon = st.lat_lon_deg
    expect = None
    when = date if date is not None else _record_date(rec)
    if declination_deg is None:
        if lat_lon is not None and when is not None:
            try:
                expect = geomag.magnetic_field(lat_lon[0], lat_lon[1], when)
                declination_deg = expect.declination_deg
            except ValueError as e:
                _warn(notes, f"{src}: declination unknown ({e}); using 0°")
                declination_deg = 0.0
        else:
            declination_deg = 0.0
            notes.append("declination 0°: no start latitude/longitude or date (give "
                         "declination_deg= for true north)")
    decl = math.radians(declination_deg)
    walking = np.zeros(n, dtype=bool)
    if len(steps) > 1:
        for a, b in zip(steps[:-1], steps[1:], strict=True):
            if t[b] - t[a] <= s.max_interval:
                walking[a:b] = True
    drift_fitted = mag_trusted = False
    mag_drift = hde_drift = 0.0
    # HDE's own drift search: free over ±max_hde_drift_deg_s unless a trusted magnetometer
    # has measured the drift (then only within its uncertainty).
    hde_drift_lim = math.radians(s.max_hde_drift_deg_s)
    if st.heading_deg is not None:
        ref = np.full(n, math.radians(st.heading_deg) - fwd[i0])
    elif rec.mag is not None:
        mag = np.asarray(rec.mag, dtype=np.float64)
        use = np.isfinite(mag).all(axis=1) & ~gap
        use[:i0] = False
        if s.mag_while_walking and walking[use].sum() > 5 * fs:
            # A spatial average: standing still at one disturbed spot must not outweigh the
            # rest of the building.
            use &= walking
        span = float(np.ptp(t[use])) if use.any() else 0.0
        drift_fitted = s.mag_drift_fit and span >= s.min_drift_fit_s
        mf = _mag_reference(t, q, np.nan_to_num(mag), use, expect, drift_fitted, s,
                            fit_if_trusted=s.mag_trust and s.mag_drift_fit)
        ref = mf.ref
        mag_trusted = bool(s.mag_trust and mf.trusted)
        if s.mag_trust:
            notes.append(f"magnetometer {'trusted' if mf.trusted else 'not trusted'} for "
                         f"heading: {mf.scatter_deg:.1f}° robust SD about the gyro's heading "
                         f"(limit {s.mag_trust_deg:g}°), strength "
                         + (f"{mf.norm_ratio:.0%} of the model's" if math.isfinite(
                             mf.norm_ratio) else "without a model"))
        drift_fitted = drift_fitted or (mag_trusted and s.mag_drift_fit)
        if drift_fitted:
            mag_drift = mf.drift
        if mf.drift and drift_fitted:
            notes.append(f"gyro yaw drift {-math.degrees(mf.drift):+.3f}°/s "
                         f"(±{math.degrees(mf.drift_sigma):.3f}) removed (magnetometer over "
                         "the walk)")
        if not np.isfinite(ref).all():
            _warn(notes, f"{src}: {mf.why}; heading is relative to the start (0 = east)")
            ref = np.full(n, -fwd[i0])
            drift_fitted = mag_trusted = False
            mag_drift = 0.0
        elif mag_trusted:
            hde_drift_lim = s.hde_trust_sigmas * mf.drift_sigma
        else:
            # Magnetic north lies at 90° − D counter-clockwise from east.
            ref -= decl
    else:
        _warn(notes, f"{src}: no magnetometer; heading is relative to the start (0 = east)")
        ref = np.full(n, -fwd[i0])
    psi = fwd + ref

    lin_h = acc_n[:, :2].copy()
    offset = 0.0
    if s.use_heading_offset:
        lin_h_lp = np.column_stack([np.asarray(_core.pdr_lowpass(
            np.ascontiguousarray(lin_h[:, k]), fs, s.lowpass_hz)) for k in range(2)])
        offset = _heading_offset(lin_h_lp, fwd, walking)
        # Gait sway biases the principal axis by up to ~15° (measured on the shared phone
        # walks); an offset that small is taken as the phone pointing where the person walks.
        if abs(offset) < math.radians(s.min_offset_deg):
            offset = 0.0
    psi = psi + offset

    # Floors and stairs.
    height = np.zeros(n)
    floor = np.zeros(n, dtype=np.int64)
    rate = np.zeros(n)
    fh = None
    changes: list[dict] = []
    if rec.pressure is None or not np.isfinite(rec.pressure).any():
        _warn(notes, f"{src}: no barometer; floor stays 0 and no step is taken for stairs")
    else:
        pr = np.asarray(rec.pressure, dtype=np.float64)
        h = baro.pressure_to_height(pr)
        fr = baro.detect_floors(t, h, floor_height=s.floor_height)
        notes += [f"{src}: {x}" for x in fr.notes]
        height, rate, fh = fr.height - fr.height[i0], fr.rate, fr.floor_height
        floor = fr.floor - fr.floor[i0]
        floor[:i0] = 0
        notes.append(f"floor height {fh:.2f} m ({fr.floor_height_source})")
        # Floor changes: stairs when steps are taken while the height changes, else a lift.
        moving = np.abs(rate) > s.stairs_rate
        idx = np.flatnonzero(np.diff(floor) != 0) + 1
        for i in idx:
            a = i
            while a > 0 and moving[a - 1]:
                a -= 1
            b = i
            while b < n - 1 and moving[b + 1]:
                b += 1
            k = int(((steps >= a) & (steps <= b)).sum())
            changes.append({"t": float(t[i]), "from": int(floor[i - 1]), "to": int(floor[i]),
                            "t_start": float(t[a]), "t_end": float(t[b]), "steps": k,
                            "by": "stairs" if k >= 3 else "lift"})

    # Step lengths and headings.
    ns = len(steps)
    stairs = np.abs(rate[steps]) > s.stairs_rate if ns else np.zeros(0, dtype=bool)
    if s.step_model == "weinberg":
        L = np.asarray(_core.pdr_weinberg(np.ascontiguousarray(vert), steps.astype(np.uint64),
                                          s.weinberg_k, int(1.5 * fs), int(0.3 * fs)))
    else:
        L = step_lengths(t[steps], stairs, s)
    L = L * s.step_scale
    L = np.where(stairs, s.stairs_step_m, L)
    H = np.zeros(ns)
    prev = i0
    for k, p in enumerate(steps):
        a = max(prev, p - int(s.max_interval * fs))
        H[k] = _circ_mean(psi[a:p + 1])
        prev = p
    dom = float("nan")
    gw = _grid_weights(H, t[steps], s) if ns else np.zeros(0)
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
        ts_ = t[steps] - t[steps[0]]
        rates = np.linspace(-hde_drift_lim, hde_drift_lim, 201)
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

    # Positions at the samples: linear between step times, the start before the first step.
    p0 = np.zeros(2)
    p0[:] = np.asarray(st.pos, dtype=np.float64)[:2]
    xy = np.vstack([p0, p0 + np.cumsum(np.column_stack([L * np.cos(H), L * np.sin(H)]),
                                       axis=0)])
    ts = np.concatenate([[t[i0]], t[steps]])
    pos = np.column_stack([np.interp(t, ts, xy[:, 0]), np.interp(t, ts, xy[:, 1]), height])
    heading = np.interp(t, ts[1:], np.unwrap(H)) if ns else np.full(n, psi[i0])
    return HandheldResult(
        t=t, pos=pos, floor=floor, heading=_wrap(heading), height=height, steps_index=steps,
        steps_t=t[steps], steps_length=L, steps_heading=H, steps_stairs=stairs, start=st,
        declination_deg=float(declination_deg), heading_offset_deg=math.degrees(offset),
        dominant_deg=math.degrees(dom) if math.isfinite(dom) else float("nan"),
        floor_height=fh, floor_changes=changes, notes=notes, quat_wxyz=q,
        mag_trusted=mag_trusted, mag_drift_deg_s=-math.degrees(mag_drift),
        hde_drift_deg_s=math.degrees(hde_drift))


def handheld_trajectory(rec: Recording, start: Start | dict | None = None, *,
                        settings: PdrSettings | None = None, **kw: Any):
    """:func:`track_handheld` as a :class:`~strapdown.trajectory.Trajectory` (``mode=
    "handheld"``, with ``floor``; velocity from the positions; ``meta["handheld"]`` the full
    :class:`HandheldResult`). This is what ``sd.track(rec, mode="handheld")`` returns."""
    from .trajectory import Trajectory

    r = track_handheld(rec, start, settings=settings, **kw)
    vel = np.gradient(r.pos, r.t, axis=0)
    return Trajectory(t=r.t, pos=r.pos, vel=vel, quat_wxyz=r.quat_wxyz, mode="handheld",
                      source=rec.source, meta={"handheld": r, "notes": r.notes},
                      floor=r.floor)


def checkpoint_errors(rec: Recording, pos, floor=None, *, rotate: bool | None = None,
                      floor_penalty_m: float = 15.0) -> np.ndarray:
    """Errors (K−1,) m at every checkpoint after the first (the given start), the
    competitions' way: horizontal distance at the checkpoint's time, plus ``floor_penalty_m``
    per floor wrong when the checkpoints carry floors (``floor`` (N,) relative to the start,
    None = never leaves the start floor). ``rotate`` (default: when the checkpoints are in a
    ``"map"`` frame whose relation to north is unknown) first applies the best 2-D rotation
    about the first checkpoint.

    Raises:
        ValueError: the recording has fewer than two checkpoints.
    """
    cp = rec.truth.checkpoints if rec.truth is not None else None
    if cp is None or len(cp) < 2:
        raise ValueError(f"{rec.source or 'recording'}: needs at least two checkpoints")
    pos = np.asarray(pos, dtype=np.float64)
    idx = np.clip(np.searchsorted(rec.t, cp.t), 0, len(rec.t) - 1)
    est = pos[idx, :2]
    ref = np.asarray(cp.pos, dtype=np.float64)[:, :2]
    if rotate is None:
        rotate = cp.frame == "map"
    if rotate:
        a, b = est[1:] - ref[0], ref[1:] - ref[0]
        za, zb = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]
        s = np.sum(zb * np.conj(za))
        za = za * (np.exp(1j * np.angle(s)) if abs(s) > 0 else 1.0)
        e = np.abs(za - zb)
    else:
        e = np.linalg.norm(est[1:] - ref[1:], axis=1)
    if cp.floor is not None and floor_penalty_m:
        fl = np.zeros(len(idx), np.int64) if floor is None else np.asarray(floor)[idx]
        e = e + floor_penalty_m * np.abs(fl + int(cp.floor[0]) - np.asarray(cp.floor))[1:]
    return e


def _plot_track(ax, r: HandheldResult, xy: np.ndarray, m: np.ndarray) -> None:
    ax.plot(xy[m, 0], xy[m, 1], "-", color="C0", lw=1, label="hand-held PDR")
    if len(r.steps_index):
        ax.plot(xy[r.steps_index, 0], xy[r.steps_index, 1], ".", color="C0", ms=3)
        st = r.steps_index[r.steps_stairs]
        ax.plot(xy[st, 0], xy[st, 1], ".", color="C3", ms=4, label="stairs steps")


def plot_handheld(result: HandheldResult, path, rec: Recording | None = None, *,
                  title: str = ""):
    """Top view (track, steps, checkpoints with their errors when ``rec`` has them) and
    height/floor over time, as one PNG at ``path``. Returns the path."""

    from .plots import _pyplot, _save

    plt = _pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.5),
                                 gridspec_kw={"width_ratios": [1.2, 1]})
    r = result
    t0 = r.t[0] if r.start.t is None else r.start.t
    m = r.t >= t0
    xy = r.pos[:, :2]
    cp = rec.truth.checkpoints if rec is not None and rec.truth is not None else None
    if cp is not None and len(cp) >= 2:
        ref = np.asarray(cp.pos, dtype=np.float64)[:, :2]
        idx = np.clip(np.searchsorted(r.t, cp.t), 0, len(r.t) - 1)
        est = xy[idx]
        if cp.frame == "map":  # the whole track shown after the scoring rotation
            a = est - ref[0]
            b = ref - ref[0]
            za, zb = a[1:, 0] + 1j * a[1:, 1], b[1:, 0] + 1j * b[1:, 1]
            rot = np.exp(1j * np.angle(np.sum(zb * np.conj(za))))
            z = (xy[:, 0] - ref[0, 0] + 1j * (xy[:, 1] - ref[0, 1])) * rot
            xy = np.column_stack([z.real, z.imag]) + ref[0]
            est = xy[idx]
            ax.set_title("top view (rotated about the first checkpoint)")
        else:
            ax.set_title("top view")
        err = checkpoint_errors(rec, r.pos, r.floor)
        _plot_track(ax, r, xy, m)
        ax.plot(ref[:, 0], ref[:, 1], "ks-", ms=5, lw=0.6, label="checkpoints")
        for k in range(1, len(ref)):
            ax.plot([ref[k, 0], est[k, 0]], [ref[k, 1], est[k, 1]], "r-", lw=0.8)
            ax.annotate(f"{err[k - 1]:.1f}", ref[k], fontsize=7, color="r")
        ax.set_xlabel(f"east m — 75th percentile {np.percentile(err, 75):.2f} m")
    else:
        _plot_track(ax, r, xy, m)
        ax.set_title("top view")
        ax.set_xlabel("east m")
    ax.set_ylabel("north m")
    ax.axis("equal")
    ax.legend(fontsize=8)
    tt = r.t - r.t[0]
    bx.plot(tt, r.height, color="C0", lw=0.8, label="barometric height m")
    if r.floor_height:
        bx.plot(tt, r.floor * r.floor_height, color="C1", lw=1.2,
                label=f"floor × {r.floor_height:.2f} m")
    if cp is not None and cp.floor is not None and r.floor_height:
        bx.plot(np.asarray(cp.t) - r.t[0],
                (np.asarray(cp.floor) - cp.floor[0]) * r.floor_height, "ks", ms=4,
                label="checkpoint floors")
    bx.set_xlabel("time s")
    bx.set_title("height and floor (relative to the start)")
    bx.legend(fontsize=8)
    return _save(fig, path, title)
