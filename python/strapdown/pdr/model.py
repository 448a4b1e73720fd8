"""What hand-held navigation is given and returns: settings, the known start, the result, and
the warning class its repairs are reported with."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

G = 9.80665


class PdrWarning(UserWarning):
    """Hand-held navigation repaired an input or ran without a sensor; the message says what."""


def _finite(v: Any) -> bool:
    """A real number (bool and int included, as Python counts them), not NaN or ±inf."""
    return isinstance(v, (int, float)) and math.isfinite(v)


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
        for name, low in (("min_run", 0), ("hde_directions", 1), ("hde_half_window", 0)):
            # counts: a float (3.0) failed deep inside as "slice indices must be integers"
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"PdrSettings.{name} must be a whole number >= {low}, got "
                                 f"{v!r}")
        if not (_finite(self.hde_trust_sigmas) and self.hde_trust_sigmas >= 0):
            raise ValueError(f"PdrSettings.hde_trust_sigmas must be a number >= 0, got "
                             f"{self.hde_trust_sigmas!r}")
        if self.gait_cv is not None and not (_finite(self.gait_cv) and self.gait_cv > 0):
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
            if not (_finite(v) and v > 0):
                raise ValueError(f"PdrSettings.{name} must be a positive number, got {v!r}")


@dataclass
class Start:
    """The known start: ``pos`` (2,) or (3,) m in the output frame, ``floor`` (int, absolute,
    as the caller numbers floors), ``t`` s on the recording's clock (None: the first sample),
    ``lat_lon_deg`` for the declination, ``heading_deg`` optional known initial heading
    (counter-clockwise from east) that replaces the magnetometer reference, and
    ``heading_std_deg`` its 1σ uncertainty in ° (for ``pos_std``; 5° by default: a direction
    read off a floor plan or a corridor)."""

    pos: Any = (0.0, 0.0)
    floor: int = 0
    t: float | None = None
    lat_lon_deg: tuple[float, float] | None = None
    heading_deg: float | None = None
    heading_std_deg: float = 5.0

    def __post_init__(self) -> None:
        if not (_finite(self.heading_std_deg) and self.heading_std_deg >= 0):
            raise ValueError(f"Start.heading_std_deg must be a number of degrees >= 0, got "
                             f"{self.heading_std_deg!r}")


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
    elimination; ``pos_std`` (N, 3) m the claimed 1σ of ``pos`` (east, north: the per-step
    error propagation of :mod:`strapdown.pdr.uncertainty`, relative to the start and to the
    heading's frame; height: the barometer's, 0 without one), ``steps_snapped`` (K,) bool
    the steps drift elimination put on an axis, ``heading_prior`` what the heading's error
    started from (:class:`strapdown.pdr.uncertainty.HeadingPrior`)."""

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
    pos_std: np.ndarray | None = None
    steps_snapped: np.ndarray | None = None
    heading_prior: Any = None

    @property
    def distance(self) -> float:
        """Walked horizontal distance, m."""
        return float(self.steps_length.sum())


def _warn(notes: list[str], msg: str) -> None:
    notes.append(msg)
    warnings.warn(msg, PdrWarning, stacklevel=3)
