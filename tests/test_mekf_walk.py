"""The mekf gyro scale-factor states on a hand-held phone walk (6-D, no magnetometer).

While a phone is carried, the sensor mostly turns about the vertical: the rotation has no
horizontal part, so the inclination sees only differences of the axes' scale errors, and the
centripetal acceleration of each turn imitates them. The filter's observability gate must keep
the scales from being fitted to it. Truth: the simulated gyro has no scale error at all.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.simulate import (
    ImuModel,
    Motion,
    SensorModel,
    density_from_dps_sqrt_hz,
    density_from_ug_sqrt_hz,
    simulate,
)

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
IPIN51 = DATA / "ipin2023_t3" / "IPIN2023_T3_TrainingTrial51_repetition02.txt"


def phone_walk(duration: float = 120.0, speed: float = 1.3, leg: float = 13.0,
               turn_s: float = 2.0, pitch_deg: float = 30.0, bob: float = 0.012) -> Motion:
    """Rectangle loops at ``speed`` m/s (legs of ``leg`` m, every turn 90° to the left in
    ``turn_s`` s), the phone held with its screen tipped ``pitch_deg`` toward the walker,
    heading along the path; gait at 1.9 steps/s: vertical bob ``bob`` m (±1.7 m/s² for 12 mm),
    lateral sway of half that at the stride frequency, hand sway of ±3-4° about each axis."""
    kr = 50.0
    t = np.arange(0.0, duration + 1e-9, 1.0 / kr)
    leg_s = leg / speed
    period = leg_s + turn_s
    frac = np.clip((np.mod(t, period) - leg_s) / turn_s, 0.0, 1.0)
    yaw = np.pi / 2 * (np.floor(t / period) + frac * frac * (3 - 2 * frac))
    vel = speed * np.column_stack([np.cos(yaw), np.sin(yaw)])
    xy = np.vstack([[0.0, 0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) / kr, axis=0)])
    f = 1.9
    lat = 0.5 * bob * np.sin(np.pi * f * t)
    pos = np.column_stack([xy[:, 0] - lat * np.sin(yaw), xy[:, 1] + lat * np.cos(yaw),
                           bob * np.sin(2 * np.pi * f * t)])
    sway = np.radians([3.0, 3.0, 4.0])
    pitch = np.radians(pitch_deg) + sway[0] * np.sin(2 * np.pi * f * t + 0.5)
    roll = sway[1] * np.sin(np.pi * f * t + 1.0)
    head = yaw - np.pi / 2 + sway[2] * np.sin(np.pi * f * t)
    r = Rotation.from_euler("ZYX", np.column_stack([head, roll, pitch]))
    return Motion.trajectory(t, pos, r.as_quat(scalar_first=True), name="phone walk")


PHONE = ImuModel("phone", acc=SensorModel(noise_density=density_from_ug_sqrt_hz(150.0)),
                 gyr=SensorModel(noise_density=density_from_dps_sqrt_hz(0.01)), mag=None)


def test_phone_walk_does_not_teach_a_scale_error_6d():
    """120 s of walking with 36 left turns and no true scale error: every learnt scale stays
    within 0.25 % (half the prior 1σ of 0.5 %: the walk carries no scale information, so the
    estimate must stay well inside its prior; 0.25 % of the 3240° turned is 8° of heading).
    Without the gate the filter learnt y +1.25 %, z −1.25 % here — the pattern of the IPIN
    phone walk — since only s_y − s_z is seen in turns about the vertical with the phone
    tipped about x, and the centripetal acceleration of the turns imitates it (the same turns
    made in place learnt 0.07 %, the walk without gait motion still 1.2 %)."""
    rec = simulate(phone_walk(), PHONE, 100.0, seed=1)
    f = sd.orientation.Mekf()
    dt = np.diff(rec.t, prepend=rec.t[0] - 0.01)
    worst = np.zeros(3)
    for k in range(len(rec.t)):
        f.update(rec.gyr[k], rec.acc[k], None, dt[k])
        worst = np.maximum(worst, np.abs(f.gyro_scale))
    assert np.all(worst < 0.0025), worst


def test_turning_about_a_tilted_axis_still_teaches_the_scale_6d():
    """The gate must not switch scale learning off where the inclination does see it: the
    sensor spinning at 100 °/s about its own z axis tipped 45° from vertical (the axis is fixed
    in space, so the rotation's horizontal part is 71 °/s) with z 1 % too sensitive learns
    s_z = 1/1.01 − 1 ≈ −0.99 % to within 0.25 % in a minute (−0.85 %, as without the gate);
    the other axes do not move."""
    t = np.arange(0.0, 60.0 + 1e-9, 0.02)
    ang = np.radians(100.0) * np.clip(t - 3.0, 0.0, None)
    r = Rotation.from_euler("x", 45.0, degrees=True) * Rotation.from_rotvec(
        np.outer(ang, [0.0, 0.0, 1.0]))
    m = Motion.trajectory(t, np.zeros((len(t), 3)), r.as_quat(scalar_first=True))
    rec = simulate(m, PHONE, 100.0, seed=2)
    f = sd.orientation.Mekf()
    f.run(rec.gyr * np.array([1.0, 1.0, 1.01]), rec.acc, None, rate=100.0)
    assert abs(f.gyro_scale[2] - (1 / 1.01 - 1)) < 0.0025, f.gyro_scale
    assert np.all(np.abs(f.gyro_scale[:2]) < 1e-3), f.gyro_scale


@pytest.mark.skipif(not IPIN51.exists(), reason=f"IPIN 2023 data not found at {IPIN51}")
def test_ipin_phone_walk_scale_stays_small_and_pdr_is_not_hurt():
    """IPIN 2023 Trial51 (4 min walk after a calibration wave, 6-D as the hand-held pipeline
    runs it): the learnt scales stay within 0.5 % (they drifted to y +1.4 %, z −1.6 % before
    the gate) and the hand-held track with the scale states is no worse than without them
    (75th-percentile checkpoint error; 9.46 m against 3.09 m before the gate)."""
    from strapdown.pdr import checkpoint_errors, track_handheld
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = sd.load(IPIN51)
        f = sd.orientation.Mekf()
        f.run(rec.gyr, rec.acc, None, t=rec.t)
        assert np.all(np.abs(f.gyro_scale) < 0.005), f.gyro_scale
        p75 = {}
        for name, kw in (("default", {}), ("noscale", {"gyro_scale_init": 0.0})):
            r = track_handheld(rec, orientation_method="mekf", orientation_settings=kw)
            p75[name] = np.percentile(checkpoint_errors(rec, r.pos, r.floor, rotate=False), 75)
    assert p75["default"] <= p75["noscale"] + 0.02, p75
