"""strapdown: raw 9-DoF IMU readings to calibrated sensors, orientation and indoor trajectories.

Conventions everywhere: SI units (s, rad/s, m/s², µT, hPa, m); quaternions Hamilton, scalar
first ``[w, x, y, z]``, sensor → navigation; navigation frame ENU; Euler ZYX.
"""

from . import baro, devices, geomag, orientation, pdr, rotations
from ._core import __version__
from .calibration import (
    Calibration,
    CalibrationError,
    MagCalibration,
    calibrate_accelerometer,
    calibrate_gyroscope,
    calibrate_magnetometer,
)
from .evaluation import Evaluation, evaluate
from .io import ReadError, RepairWarning, load, read_tum, write_csv, write_tum
from .metrics import broad_scores, orientation_errors
from .multi_imu import FusionError, FusionWarning, fuse_imus
from .navigation import DetectorSettings, FootSettings, FootTracker, StrapdownSettings, track
from .orientation import (
    ComplementarySettings,
    HybridSettings,
    MadgwickSettings,
    MahonySettings,
    MekfSettings,
    OrientationResult,
    SeedKFSettings,
    TiltSettings,
    estimate_orientation,
    estimate_orientation_many,
)
from .orientation_eval import OrientationEvaluation, evaluate_orientation
from .recording import Checkpoints, Recording, Truth
from .simulate import ImuModel, Motion, RigRecording, simulate, simulate_rig
from .trajectory import Trajectory

__all__ = ["Checkpoints", "ReadError", "Recording", "Truth", "__version__", "broad_scores",
           "load", "orientation_errors", "rotations", "RepairWarning", "read_tum", "write_csv",
           "write_tum",
           "ComplementarySettings", "HybridSettings", "MadgwickSettings", "MahonySettings",
           "OrientationResult", "SeedKFSettings", "TiltSettings", "estimate_orientation",
           "MekfSettings", "estimate_orientation_many",
           "orientation", "baro", "geomag", "pdr", "devices",
           "ImuModel", "Motion", "simulate",
           "FusionError", "FusionWarning", "RigRecording", "fuse_imus", "simulate_rig",
           "Calibration", "CalibrationError", "MagCalibration", "calibrate_accelerometer",
           "calibrate_gyroscope", "calibrate_magnetometer",
           "DetectorSettings", "Evaluation", "FootSettings", "StrapdownSettings", "Trajectory",
           "evaluate", "track", "FootTracker", "OrientationEvaluation", "evaluate_orientation"]
