"""Navigation: ``track(rec, mode=...)`` turns a :class:`~strapdown.Recording` into a
:class:`~strapdown.trajectory.Trajectory` (positions m ENU from the start, velocity m/s,
orientation sensor → ENU).

Modes:

- ``"strapdown"`` — the report's method (seed eq 3.1–3.5, fig 3.5–3.6): orientation from a
  fusion filter (:func:`~strapdown.estimate_orientation`), gravity removed in the sensor frame
  (eq 3.1/3.23), the centripetal term ``ω × v`` removed with the fed-back velocity (eq 3.2/3.3),
  velocity and position by eq 3.4/3.5. Nothing bounds its error: with a foot's 0.1 m/s² of
  tilt-induced error, position is off by metres within seconds. Kept as the reference it is;
  every sample carries ``FLAG_UNAIDED``.
- ``"foot"`` — the zero-velocity-aided 15-state error-state Kalman filter for a
  foot-mounted IMU (``strapdown_core::nav::eskf``): ZUPT and ZARU at every sample the
  detector calls still, accelerometer and gyroscope biases estimated, optional magnetometer
  heading aid with disturbance rejection (``use_mag=True``, 9-DoF only) and heuristic drift
  elimination (HDE, on by default: on a walk whose straight strides run along four directions
  90° apart, each straight stride's heading near a building axis is a soft heading
  measurement; see :func:`rectilinear_strides`).
  Where the gyroscope sits at its measuring range (:func:`gyro_ranges`), the attitude is
  widened by ``gyr_clip_sigma`` per clipped sample, so the next stance levels it.
  Offline by default (``smooth=True``): each stance's position corrections are spread back
  over the swing before it (:func:`smooth_swings`); ``smooth=False`` returns the causal
  filter's path (also kept in ``meta["pos_causal"]``).

Initialisation (foot): the first zero-velocity run (up to ``init_rest_s``) gives the tilt (yaw
0, or magnetic heading with ``use_mag``), gravity's magnitude and, with ``gyr_bias="rest"``,
the gyroscope bias (seed eq 3.25; by default the bias starts at 0 and ZARU estimates it: a
foot's "rest" at the start is often not still enough to beat a factory calibration, e.g. on
PyShoe's trials the rest median costs 0.01 m of ARMSE). A recording that does not start at
rest is still tracked from its first samples, with a warning and ``FLAG_NO_REST`` on the
samples before the first zero-velocity update.

Bad input: samples with NaN/Inf or ``valid == False`` are held (last good sample) and flagged;
a time gap longer than ``max_gap_s`` is not integrated across (``FLAG_GAP`` until the next
zero-velocity update); both with a warning saying how many samples.
"""

from .. import _core  # noqa: F401  (bench/foot.py times the kernel through this name)
from .api import track
from .detector import (  # noqa: F401  (_drop_extra_stances: tests/test_nav.py)
    _drop_extra_stances,
    detect_zero_velocity,
)
from .fixes import fix_frame_positions
from .inputs import gyro_ranges
from .lever import point_on_body
from .live import FootTracker
from .settings import (  # noqa: F401  (G0: a module attribute before the split)
    G0,
    MODES,
    DetectorSettings,
    FootSettings,
    NavigationWarning,
    StrapdownSettings,
)
from .strides import rectilinear_strides, smooth_swings

__all__ = ["MODES", "DetectorSettings", "FootSettings", "FootTracker", "NavigationWarning",
           "StrapdownSettings", "detect_zero_velocity", "fix_frame_positions", "gyro_ranges",
           "point_on_body", "rectilinear_strides", "smooth_swings", "track"]
