"""mekf's gyro-bias prior follows the recording's calibration state (``meta["gyr_calibrated"]``),
and rest detection starts with the recording (docs/orientation_filter.md, "Calibrated and
uncalibrated gyroscopes")."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

import strapdown as sd
from strapdown.io.strapdown_csv import read as read_csv
from strapdown.io.strapdown_csv import write_csv
from strapdown.simulate import Motion, imu_model


def _rotations(model: str, hold: float = 3.0, n: int = 12, seed: int = 0) -> sd.Recording:
    m = imu_model(model)
    m = replace(m, acc=replace(m.acc, bias=np.zeros(3), scale=np.zeros(3)),
                mag=replace(m.mag, hard_iron=np.zeros(3), soft_iron=np.eye(3)))
    return sd.simulate(Motion.rotation_sequence("sphere", n, hold=hold, move=2.0, seed=seed),
                       m, 100.0, seed=seed)


def _true_bias_dps(rec: sd.Recording) -> np.ndarray:
    return np.degrees(rec.truth.extra["gyr_bias"][-1])


def test_simulated_offsets_mark_the_gyro_uncalibrated():
    assert _rotations("ICM-20948", n=2).meta["gyr_calibrated"] is False
    assert _rotations("ideal", n=2).meta["gyr_calibrated"] is True


def test_settings_resolve_the_prior_from_the_recording():
    rec = _rotations("ICM-20948", n=2)
    s = sd.MekfSettings()
    raw = s.for_recording(rec)
    assert raw.gyro_calibrated is False
    assert raw.to_core()["bias_init"] == pytest.approx(math.radians(s.raw_bias_init_dps))
    assert raw.to_core()["bias_clip"] == pytest.approx(math.radians(s.raw_bias_clip_dps))
    assert s.to_core()["bias_init"] == pytest.approx(math.radians(s.bias_init_dps))
    # An explicit choice is kept; a recording that says nothing leaves the default.
    assert sd.MekfSettings(gyro_calibrated=True).for_recording(rec).gyro_calibrated is True
    plain = replace(rec, meta={})
    assert s.for_recording(plain) is s
    assert sd.estimate_orientation(rec, method="mekf").settings.gyro_calibrated is False
    with pytest.raises(ValueError, match="gyro_calibrated"):
        sd.MekfSettings(gyro_calibrated="no")


def test_raw_offsets_are_learnt_and_beat_the_calibrated_prior():
    # ICM-20948 offsets of the report (0.18, -1.06, -0.70 °/s), 3 s holds between turns.
    rec = _rotations("ICM-20948")
    scored = np.zeros(len(rec), bool)
    scored[np.flatnonzero(rec.truth.movement)[0]:] = True
    auto = sd.estimate_orientation(rec, method="mekf")
    forced = sd.estimate_orientation(rec, method="mekf", gyro_calibrated=True)
    err = np.abs(np.degrees(auto.gyro_bias[-1]) - _true_bias_dps(rec))
    assert err.max() < 0.05, err
    e_auto = sd.broad_scores(auto.quat_wxyz, rec.truth.quat_wxyz, scored)["total_rmse"]
    e_cal = sd.broad_scores(forced.quat_wxyz, rec.truth.quat_wxyz, scored)["total_rmse"]
    assert e_auto < 0.5 < 2.0 < e_cal, (e_auto, e_cal)


def test_lsm9ds1_offsets_beyond_the_calibrated_clip_are_learnt_at_rest():
    # 4.4 / 4.8 / 9.8 °/s: beyond bias_clip_dps (2), inside raw_bias_clip_dps (30).
    rec = _rotations("LSM9DS1")
    for r in (rec, replace(rec, mag=None)):
        o = sd.estimate_orientation(r, method="mekf")
        err = np.abs(np.degrees(o.gyro_bias[-1]) - _true_bias_dps(rec))
        assert err.max() < 0.1, (r.mag is None, err)
        cal = sd.estimate_orientation(r, method="mekf", gyro_calibrated=True)
        assert np.abs(np.degrees(cal.gyro_bias)).max() <= 2.0 + 1e-9


def test_first_rest_is_flagged_after_rest_min_s():
    # Still from the start (a calibrated sensor): rest may begin once rest_min_s of quiet
    # samples have passed, not after the low-passes forgot a zero start (~3 s before).
    rec = sd.simulate(Motion.static_poses([[1.0, 0, 0, 0]], hold=5.0, move=1.0),
                      imu_model("ideal"), 100.0, seed=1)
    o = sd.estimate_orientation(rec, method="mekf")
    t = rec.t - rec.t[0]
    first = t[np.flatnonzero(o.rest)[0]]
    s = sd.MekfSettings()
    assert s.rest_min_s <= first <= s.rest_min_s + 2 * s.update_interval_s + 0.02, first


def test_many_recordings_with_mixed_states_equal_one_by_one():
    raw = _rotations("BNO055", n=4)
    cal = replace(raw, meta={**raw.meta, "gyr_calibrated": True})
    many = sd.estimate_orientation_many([raw, cal, raw])
    for rec, got in zip([raw, cal, raw], many, strict=True):
        one = sd.estimate_orientation(rec)
        assert np.array_equal(one.quat_wxyz, got.quat_wxyz)
        assert got.settings.gyro_calibrated is rec.meta["gyr_calibrated"]
    assert not np.array_equal(many[0].quat_wxyz, many[1].quat_wxyz)


def test_calibration_fusion_and_csv_carry_the_state(tmp_path):
    rec = _rotations("ICM-20948", n=2)
    path = write_csv(rec, tmp_path / "raw.csv")
    assert "# gyr_calibrated: false" in path.read_text()
    assert read_csv(path).meta["gyr_calibrated"] is False
    bad = tmp_path / "bad.csv"
    bad.write_text(path.read_text().replace("gyr_calibrated: false", "gyr_calibrated: maybe"))
    with pytest.warns(UserWarning, match="gyr_calibrated"):
        back = read_csv(bad)
    assert "gyr_calibrated" not in back.meta
    # Calibration.apply with a gyro part removes the offset.
    from strapdown.calibration import Calibration, calibrate_gyroscope

    still = sd.simulate(Motion.static_poses([[1.0, 0, 0, 0]], hold=4.0, move=1.0),
                        imu_model("ICM-20948"), 100.0, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gyr_cal = calibrate_gyroscope(still.gyr, still.t, acc=still.acc)
    fixed = Calibration.from_results(gyr=gyr_cal).apply(rec)
    assert fixed.meta["gyr_calibrated"] is True and rec.meta["gyr_calibrated"] is False
    err = np.degrees(np.abs(gyr_cal.bias - rec.truth.extra["gyr_bias"][0]))
    assert err.max() < 0.05  # the same sensor model, so the same offsets
    # fuse_imus removes each IMU's rest bias: the fused gyro is calibrated.
    rig = sd.simulate_rig(Motion.report_walk(), ["ICM-20948", "BNO055"], seed=4)
    assert all(r.meta["gyr_calibrated"] is False for r in rig)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert sd.fuse_imus(rig.imus).meta["gyr_calibrated"] is True
        assert "gyr_calibrated" not in sd.fuse_imus(
            [replace(r, meta={}) for r in rig.imus], remove_gyro_bias=False).meta
