"""Bad input to the calibrations: a clear CalibrationError naming the argument and the
expected/got shape, or a repair with a CalibrationWarning — never a numpy crash, a silent NaN
or a silently weaker result."""

import json
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.calibration import (
    Calibration,
    CalibrationError,
    CalibrationWarning,
    allan_deviation,
    coverage_of,
    gyro_noise,
    static_intervals,
)
from strapdown.simulate import ImuModel, Motion, SensorModel

G = 9.80665
ACC_BIAS = np.array([0.4, -0.6, 0.3])
GYR_BIAS = np.array([0.01, -0.02, 0.015])


@pytest.fixture(scope="module")
def poses():
    """12 static poses of 2 s with 1 s turns between, 100 Hz, known biases."""
    q = np.roll(Rotation.random(12, random_state=3).as_quat(), 1, axis=-1)
    model = ImuModel(acc=SensorModel(noise_density=230e-6 * G, bias=ACC_BIAS),
                     gyr=SensorModel(noise_density=1e-4, bias=GYR_BIAS), mag=None)
    return sd.simulate(Motion.static_poses(q, hold=2.0, move=1.0), model, 100, seed=1)


def _quiet(f, *a, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        out = f(*a, **kw)
    return out, [str(x.message) for x in w if issubclass(x.category, CalibrationWarning)]


@pytest.mark.parametrize("cut", ["short", "long", "two columns", "1-D", "transposed"])
def test_accel_refuses_a_gyr_of_another_shape(poses, cut):
    g = {"short": poses.gyr[:-5], "long": np.vstack([poses.gyr, poses.gyr[:5]]),
         "two columns": poses.gyr[:, :2], "1-D": poses.gyr[:, 0],
         "transposed": poses.gyr.T}[cut]
    with pytest.raises(CalibrationError) as e:
        sd.calibrate_accelerometer(poses.acc, poses.t, gyr=g)
    msg = str(e.value)
    assert "gyr" in msg and str(np.shape(g)) in msg and f"({len(poses)}, 3)" in msg
    assert isinstance(e.value, ValueError)


def test_accel_drops_samples_with_non_finite_gyr_with_a_warning(poses):
    ref = sd.calibrate_accelerometer(poses.acc, poses.t, gyr=poses.gyr)
    g = poses.gyr.copy()
    g[[0, 700, 701, 702]] = np.nan
    got, msgs = _quiet(sd.calibrate_accelerometer, poses.acc, poses.t, gyr=g)
    assert any("gyr" in m and "4 samples" in m and "sample 0" in m for m in msgs), msgs
    # the same as dropping those rows from acc: the gyro still vetoes motion everywhere else
    a = poses.acc.copy()
    a[[0, 700, 701, 702]] = np.nan
    same, _ = _quiet(sd.calibrate_accelerometer, a, poses.t, gyr=poses.gyr)
    np.testing.assert_array_equal(got.bias, same.bias)
    assert len(got.poses) == len(ref.poses) == 12
    np.testing.assert_allclose(got.bias, ACC_BIAS, atol=0.01)


def test_accel_with_a_nan_first_sample_still_finds_every_pose(poses):
    # A NaN that reached the rest detector made every later sample look still (one pose).
    a = poses.acc.copy()
    a[0] = np.nan
    cal, msgs = _quiet(sd.calibrate_accelerometer, a, poses.t)
    assert len(cal.poses) == 12 and any("sample 0" in m for m in msgs)
    np.testing.assert_allclose(cal.bias, ACC_BIAS, atol=0.01)


def test_accel_refuses_non_numbers_and_too_few_finite_samples(poses):
    with pytest.raises(CalibrationError, match="acc: expected an \\(N, 3\\) array"):
        sd.calibrate_accelerometer([["a", "b", "c"]] * 20, rate=100.0)
    g = np.full_like(poses.gyr, np.nan)
    with pytest.raises(CalibrationError, match="finite acc and gyr"):
        _quiet(sd.calibrate_accelerometer, poses.acc, poses.t, gyr=g)


def test_static_intervals_reads_a_window_with_a_non_finite_sample_as_motion(poses):
    clean = static_intervals(poses.acc, 100.0)
    assert len(clean) == 12
    half = 25  # the 0.5 s window at 100 Hz
    # A NaN inside the fourth pose (9-11 s) splits it into two parts shorter than 1 s; the
    # kernel used to give 0 there and, through its prefix sums, at every later sample.
    x = poses.acc.copy()
    x[1000] = np.nan
    got = static_intervals(x, 100.0)
    assert got == clean[:3] + clean[4:]
    assert not any(a <= 1000 + half and b > 1000 - half for a, b in got)
    # the same through `other`, with an Inf on one axis
    g = poses.gyr.copy()
    g[1000, 2] = np.inf
    with_gyr = static_intervals(poses.acc, 100.0, other=poses.gyr)
    got = static_intervals(poses.acc, 100.0, other=g)
    assert got == with_gyr[:3] + with_gyr[4:]
    # a NaN first sample (the kernel's reference) costs the first pose half a window only
    x = poses.acc.copy()
    x[0] = np.nan
    got = static_intervals(x, 100.0)
    assert got[0] == (half + 1, clean[0][1]) and got[1:] == clean[1:]
    assert static_intervals(np.full((300, 3), np.nan), 100.0) == []


def test_static_intervals_checks_its_arguments(poses):
    with pytest.raises(CalibrationError, match="other has shape"):
        static_intervals(poses.acc, 100.0, other=poses.gyr[:-1])
    with pytest.raises(CalibrationError, match=r"x has shape \(\d+, 2\)"):
        static_intervals(poses.acc[:, :2], 100.0)
    with pytest.raises(CalibrationError, match="rate"):
        static_intervals(poses.acc, 0.0)


def test_gyro_warns_for_dropped_acc_rows_and_checks_its_arguments(poses):
    still = poses.slice(0, 180)  # the first rest, 1.8 s
    a = still.acc.copy()
    a[10:30] = np.nan
    cal, msgs = _quiet(sd.calibrate_gyroscope, still.gyr, still.t, acc=a)
    assert any(m.startswith("acc: dropped 20 samples") and "sample 10" in m for m in msgs)
    assert cal.n_samples == 160
    # eq 3.25 on the kept samples
    keep = np.ones(len(still), bool)
    keep[10:30] = False
    np.testing.assert_allclose(cal.bias, still.gyr[keep].mean(axis=0), rtol=1e-12)
    with pytest.raises(CalibrationError, match="finite gyr and acc"):
        _quiet(sd.calibrate_gyroscope, still.gyr, still.t, acc=np.full_like(a, np.nan))
    with pytest.raises(CalibrationError, match=r"acc has shape \(179, 3\), expected \(180, 3\)"):
        sd.calibrate_gyroscope(still.gyr, still.t, acc=still.acc[1:])
    for bad in (0.0, -1.0, float("nan"), "1"):
        with pytest.raises(CalibrationError, match="min_rest_s"):
            sd.calibrate_gyroscope(still.gyr, still.t, min_rest_s=bad)


def test_gyro_refuses_a_recording_shorter_than_min_rest_s(poses):
    still = poses.slice(0, 180)
    with pytest.raises(CalibrationError, match=r"span 0\.15 s \(15 samples at 100 Hz\), "
                       r"shorter than min_rest_s = 1 s"):
        sd.calibrate_gyroscope(still.gyr[:15], still.t[:15])
    # leading dropped rows do not count: 110 samples of which the first 20 are NaN span 0.9 s
    w = still.gyr[:110].copy()
    w[:20] = np.nan
    with pytest.raises(CalibrationError, match=r"span 0\.9 s .* min_rest_s = 1 s"):
        _quiet(sd.calibrate_gyroscope, w, still.t[:110])
    # exactly min_rest_s, or a shorter minimum asked for: eq 3.25 over every sample
    for n, m in ((100, 1.0), (15, 0.1)):
        cal = sd.calibrate_gyroscope(still.gyr[:n], still.t[:n], min_rest_s=m)
        assert cal.method == "static mean" and cal.n_samples == n
        np.testing.assert_allclose(cal.bias, still.gyr[:n].mean(axis=0), rtol=1e-12)


def test_gyro_a_nan_gap_after_a_turn_is_not_read_as_rest(poses):
    # 2 s rest, half a turn (~4 rad/s), then 20 s of NaN: a gap filled with copies of the
    # last turn sample read as the only rest, which the dropped rows then emptied
    w = np.vstack([poses.gyr[:250], np.full((2000, 3), np.nan)])
    cal, msgs = _quiet(sd.calibrate_gyroscope, w, rate=100.0)
    assert any("dropped 2000 of 2250" in m for m in msgs), msgs
    assert cal.method == "rest phases" and 150 <= cal.n_samples <= 200
    # the mean of the first rest, within 5 standard errors of the simulated bias
    np.testing.assert_allclose(cal.bias, w[:cal.n_samples].mean(axis=0), rtol=1e-12)
    assert np.all(np.abs(cal.bias - GYR_BIAS) < 5 * cal.bias_std), (cal.bias, cal.bias_std)


def test_gyro_bias_from_rest_phases_with_a_nan_first_sample(poses):
    w = poses.gyr.copy()
    w[0] = np.nan
    # without acc the gyro alone finds the rests; a NaN reaching it made all of them one rest
    cal, msgs = _quiet(sd.calibrate_gyroscope, w, poses.t)
    assert cal.method == "rest phases" and any("sample 0" in m for m in msgs)
    np.testing.assert_allclose(cal.bias, GYR_BIAS, atol=2e-4)


def test_allan_deviation_refuses_bad_shapes_rates_and_taus():
    x = np.random.default_rng(0).normal(0, 1e-3, (200, 3))
    for bad, what in ((np.zeros((0, 3)), "shape"), (np.zeros((10, 3, 2)), "shape"),
                      ([["a"]], "numbers")):
        with pytest.raises(CalibrationError, match=what):
            allan_deviation(bad, 100.0)
    for rate in (0.0, -5.0, float("nan")):
        with pytest.raises(CalibrationError, match="rate"):
            allan_deviation(x, rate)
        with pytest.raises(CalibrationError, match="rate"):
            gyro_noise(x, rate)
    for taus in ([np.nan], [-0.1], [0.0], []):
        with pytest.raises(CalibrationError, match="taus must be positive"):
            allan_deviation(x, 100.0, taus=taus)
    # half the recording is the longest τ with two clusters; beyond it the estimate is NaN
    tau, dev = allan_deviation(x, 100.0, taus=[1.0])
    assert tau[0] == 1.0 and np.isfinite(dev).all()
    with pytest.raises(CalibrationError, match="longer than half the recording"):
        allan_deviation(x, 100.0, taus=[1.1])


def test_mag_refuses_too_few_finite_samples_and_bad_field_range():
    r = Rotation.random(300, random_state=2)
    mag = r.inv().apply([0, 20, -40]) + [5, -3, 2]
    acc = r.inv().apply([0, 0, 9.81])
    acc[:295] = np.nan
    for method in ("ellipsoid", "min-max", "report-2d"):
        with pytest.raises(CalibrationError, match="5 samples of 300 have finite mag and acc"):
            _quiet(sd.calibrate_magnetometer, mag, acc, method=method)
    for fr in ((70, 20), (float("nan"), 70), (20,), (-5, 70)):
        with pytest.raises(ValueError, match="field_range"):
            sd.calibrate_magnetometer(mag, field_range=fr)
    cal = sd.calibrate_magnetometer(mag, field_range=None)
    np.testing.assert_allclose(cal.hard_iron, [5, -3, 2], atol=1e-6)
    d = mag.copy()
    d[7] = np.nan
    with pytest.raises(CalibrationError, match="direction 7"):
        coverage_of(d)


def _file(tmp_path, sensors):
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"format": "strapdown-calibration", "version": 1,
                             "sensors": sensors}))
    return p


@pytest.mark.parametrize("sensors, match", [
    ({"gyr": {"parameters": {"bias": {"value": [0, 0]}}}}, r"'bias': expected \(3,\).*\(2,\)"),
    ({"gyr": {"parameters": {"bias": {"value": 0.1}}}}, r"'bias': expected \(3,\).*shape \(\)"),
    ({"gyr": {"parameters": {"bias": {"value": "abc"}}}}, "got not numbers"),
    ({"gyr": {"parameters": {"bias": {"value": [0, None, 0]}}}}, "'bias' is not finite"),
    ({"gyr": {"parameters": {"bias": {"unit": "rad/s"}}}}, "must be an object with a \"value\""),
    ({"gyr": {"parameters": {"bias": [0, 0, 0]}}}, "must be an object with a \"value\""),
    ({"gyr": [1]}, "gyr must be an object with \"parameters\""),
    ({"acc": {"parameters": {"bias": {"value": [0, 0, 0]},
                             "matrix": {"value": [[1, 0], [0, 1]]}}}}, r"'matrix'.*\(2, 2\)"),
    ({"mag": {"parameters": {"hard_iron": {"value": [0, 0, 0]},
                             "soft_iron": {"value": np.zeros((3, 3)).tolist()}}}},
     "determinant 0"),
    ({"mag": {"quality": [1], "parameters": {"hard_iron": {"value": [0, 0, 0]},
                                             "soft_iron": {"value": np.eye(3).tolist()}}}},
     "\"quality\" must be an object"),
])
def test_calibration_file_with_bad_parameters_is_refused(tmp_path, sensors, match):
    p = _file(tmp_path, sensors)
    with pytest.raises(CalibrationError, match=match) as e:
        Calibration.load(p)
    assert str(p) in str(e.value)


def test_calibration_file_other_damage(tmp_path):
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"format": "strapdown-calibration", "sensors": [1, 2]}))
    with pytest.raises(CalibrationError, match="\"sensors\" must be an object"):
        Calibration.load(p)
    p.write_bytes(b"\xff\xfe\x00{}")
    with pytest.raises(CalibrationError, match="byte 0: not UTF-8"):
        Calibration.load(p)
    # a hand-written file without a method name still applies, and says so
    p = _file(tmp_path, {"gyr": {"parameters": {"bias": {"value": [0.1, 0, 0]}}}})
    cal = Calibration.load(p)
    rec = sd.Recording(t=np.arange(5) / 100.0, gyr=np.ones((5, 3)), acc=np.ones((5, 3)))
    out = cal.apply(rec)
    np.testing.assert_allclose(out.gyr, np.ones((5, 3)) - [0.1, 0, 0])
    assert out.meta["calibration"]["applied"] == ["gyr: unnamed method"]
    with pytest.raises(ValueError, match=r"gyr readings have shape \(5, 2\)"):
        cal.correct("gyr", np.ones((5, 2)))
