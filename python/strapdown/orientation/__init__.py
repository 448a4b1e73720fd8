"""Orientation from gyroscope, accelerometer and (optionally) magnetometer: the report's methods
and the classic baselines.

Methods (``METHODS``; output is always the sensor → ENU quaternion ``[w, x, y, z]``):

- ``"tilt"``: seed eq 3.33 on each sample alone — roll and pitch from the accelerometer, yaw
  from the tilt-compensated magnetometer (counter-clockwise from east, so a sensor whose x axis
  points to magnetic north has yaw +90°; without magnetometer yaw is 0). The gyroscope is unused.
  The report's printed ``M_x, M_y`` belong to another rotation order; the ZYX-consistent form is
  used (see ``strapdown_core::tilt``).
- ``"seed-kf"``: the report's linear Kalman filter on (roll, pitch, yaw), eq 3.34, with the gyro
  integrated through the correct ZYX kinematics and ±180° wrapping of the innovations.
- ``"complementary"``: gyro integration, then a partial rotation towards the accelerometer's
  inclination and the magnetometer's heading with time constants in seconds.
- ``"hybrid"``: Kalman + complementary hybrid — a complementary filter on the accelerometer
  low-passed in the navigation frame, with Valenti et al.'s (2015) gain on that low-pass, a
  magnetic-disturbance gate and rest detection, and a 3-state Kalman filter estimating the
  gyroscope bias from the complementary corrections (Higgins 1975) through their exact
  small-angle sensitivity.
- ``"madgwick"``: Madgwick's gradient-descent filter (IMU and MARG), in ENU, step for step the
  published algorithm.
- ``"mahony"``: Mahony's explicit complementary filter with gyroscope-bias integral.
- ``"mekf"`` (the default): the multiplicative / error-state Kalman filter on the quaternion with
  gyroscope-bias states, low-passed navigation-frame accelerometer inclination with noise that
  grows under acceleration, heading-only magnetometer correction gated against a tracked field
  reference, rest detection; ``offline=True`` runs its forward–backward smoother. Results carry
  the bias, rest and magnetic-disturbance flags and the attitude uncertainty
  (``docs/orientation_filter.md``).

Bad samples never poison the state: a non-finite gyroscope sample is replaced by the last finite
one; a non-finite or zero accelerometer sample skips that sample's correction (prediction only);
a non-finite magnetometer sample makes that sample a 6-D correction. Samples where a
``Recording``'s ``valid`` is False are treated as non-finite. Filters start at the first sample
they can use (``init="acc_mag"`` needs a usable accelerometer, and magnetometer in a 9-D run);
rows before that are NaN, and ``"tilt"`` gives NaN for every unusable sample — both with an
:class:`OrientationWarning` saying how many.

Sample timing: the first sample initialises, each later sample ``k`` is predicted over
``t[k] − t[k−1]`` (or ``1/rate``) with its own gyroscope reading, then corrected.
"""

# The package is split by concern so that each file stays small: settings.py (the shared settings
# base and the simple methods' settings), hybrid_settings.py and mekf_settings.py (the two large
# ones), methods.py (the METHODS registry), inputs.py (input checks, OrientationWarning),
# result.py (OrientationResult), batch.py (estimate_orientation, estimate_orientation_many,
# tilt_angles) and stepping.py (the per-sample filters). Everything public is imported here.

from __future__ import annotations

from .batch import estimate_orientation, estimate_orientation_many, tilt_angles
from .hybrid_settings import HybridSettings
from .inputs import OrientationWarning
from .mekf_settings import MekfSettings
from .methods import METHODS, Method
from .result import OrientationResult
from .settings import (
    ComplementarySettings,
    MadgwickSettings,
    MahonySettings,
    SeedKFSettings,
    TiltSettings,
)
from .settings import Init as Init  # the type of every settings' init, kept importable here
from .stepping import Complementary, Hybrid, Madgwick, Mahony, Mekf, SeedKF, Tilt

__all__ = [
    "METHODS",
    "Complementary",
    "Mekf",
    "MekfSettings",
    "ComplementarySettings",
    "Hybrid",
    "HybridSettings",
    "Madgwick",
    "MadgwickSettings",
    "Mahony",
    "MahonySettings",
    "Method",
    "OrientationResult",
    "OrientationWarning",
    "SeedKF",
    "SeedKFSettings",
    "Tilt",
    "TiltSettings",
    "estimate_orientation",
    "estimate_orientation_many",
    "tilt_angles",
]
