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
truth. The track's claimed 1σ, ``pos_std`` (N, 3) m, comes from a per-step error propagation
(:mod:`strapdown.pdr.uncertainty`).
"""

from __future__ import annotations

from .length import frequency_weight, step_lengths
from .model import HandheldResult, PdrSettings, PdrWarning, Start
from .plot import plot_handheld
from .scoring import checkpoint_errors
from .steps import detect_steps
from .track import calibrate_step_length, handheld_trajectory, track_handheld

__all__ = ["HandheldResult", "PdrSettings", "PdrWarning", "Start", "calibrate_step_length",
           "checkpoint_errors", "detect_steps", "frequency_weight", "handheld_trajectory",
           "plot_handheld", "step_lengths", "track_handheld"]
