"""strapdown.pdr.clock: time offsets between a gyroscope and a direction sensor, the 3×3 gyro
matrix fit and the lag/gain between two rate streams, on simulated recordings with a known
injected shift (the simulator's exact motion is the independent reference)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from strapdown.pdr.clock import fit_gyro_matrix, gyro_offset, stream_lag
from strapdown.simulate import Motion, simulate

SHIFT_S = 0.040


def _pair(motion: Motion, delay_s: float, model: str = "ICM-20948"):
    """The same motion sampled twice: once as is, once with the motion ``delay_s`` late (the
    gyroscope of the second describes the motion at ``t − delay_s``)."""
    late = Motion(motion.duration, lambda tt: motion.evaluate(tt - delay_s), motion.static,
                  name="late")
    return (simulate(motion, model, 100.0, seed=3), simulate(late, model, 100.0, seed=3))


@pytest.fixture(scope="module")
def turning():
    return _pair(Motion.rotation_sequence("sphere", n=12, move=1.0), SHIFT_S)


LEVER_M = np.array([-0.03, 0.12, 0.01])


def _on_lever(motion: Motion, r: np.ndarray) -> Motion:
    """``motion`` turned about a fixed pivot with the sensor at ``r`` (sensor frame, m) from
    it: the specific force gains α × r + ω × (ω × r) (a phone waved about the wrist)."""
    def evaluate(tt):
        q, w, pos, acc = motion.evaluate(tt)
        h = 1e-4
        alpha = (motion.evaluate(tt + h)[1] - motion.evaluate(tt - h)[1]) / (2 * h)
        rot = Rotation.from_quat(np.roll(q, -1, axis=1))
        a_s = np.cross(alpha, r) + np.cross(w, np.cross(w, r))
        return q, w, pos + rot.apply(r), acc + rot.apply(a_s)

    return Motion(motion.duration, evaluate, motion.static, name="on a lever")


@pytest.fixture(scope="module")
def waving():
    return _pair(_on_lever(Motion.rotation_sequence("sphere", n=16, move=0.8), LEVER_M),
                 SHIFT_S)


@pytest.fixture(scope="module")
def walk():
    return _pair(Motion.report_walk(), SHIFT_S)


def _clean_mag(rec, seed: int = 0) -> np.ndarray:
    # Android's MAGN / TYPE_MAGNETIC_FIELD are hard/soft-iron calibrated: the true field + noise.
    return rec.truth.extra["mag_true"] + np.random.default_rng(seed).normal(0, 0.3,
                                                                            rec.mag.shape)


def test_accelerometer_reference_recovers_shift_on_turning_phone(turning):
    rec, late = turning
    got = gyro_offset(rec.t, rec.acc, rec.t, late.gyr, reference="acc")
    assert got.offset_s == pytest.approx(SHIFT_S, abs=0.004)
    assert got.uncertainty_s < 0.004 and got.fit > 0.95 and not got.at_bound
    assert got.fit > got.fit_at_zero
    none = gyro_offset(rec.t, rec.acc, rec.t, rec.gyr, reference="acc")
    assert abs(none.offset_s) < 0.004


def test_pivot_model_recovers_shift_and_lever_arm_of_waved_phone(waving):
    rec, late = waving
    got = gyro_offset(rec.t, rec.acc, rec.t, late.gyr, reference="acc", model="pivot")
    assert got.offset_s == pytest.approx(SHIFT_S, abs=0.004)
    assert np.allclose(got.lever_arm_m, LEVER_M, atol=0.01)
    assert got.fit > 0.9
    none = gyro_offset(rec.t, rec.acc, rec.t, rec.gyr, reference="acc", model="pivot")
    assert abs(none.offset_s) < 0.004
    # The lever arm's acceleration biases the plain direction relation (why "pivot" exists).
    plain = gyro_offset(rec.t, rec.acc, rec.t, late.gyr, reference="acc", model="direction")
    assert abs(plain.offset_s - SHIFT_S) > abs(got.offset_s - SHIFT_S)
    # The matrix is measured against the accelerometer's own axes: its bias and scale errors
    # (2-3 % here) leak in, so the method is checked on the error-free specific force + noise.
    acc = rec.truth.extra["acc_true"] + np.random.default_rng(2).normal(0, 0.02, rec.acc.shape)
    fit = fit_gyro_matrix(rec.t, acc, rec.t, rec.truth.extra["gyr_true"] * 1.02,
                          reference="acc")
    assert np.allclose(fit["matrix"], np.eye(3) / 1.02, atol=0.01)
    assert np.allclose(fit["lever_arm_m"], LEVER_M, atol=0.01)


def test_magnetometer_reference_recovers_shift_on_walk(walk):
    rec, late = walk
    mag = _clean_mag(rec)
    got = gyro_offset(rec.t, mag, rec.t, late.gyr, reference="mag")
    assert got.offset_s == pytest.approx(SHIFT_S, abs=0.004)
    assert np.all(np.abs(got.segments_s - SHIFT_S) < 0.012)
    none = gyro_offset(rec.t, mag, rec.t, rec.gyr, reference="mag")
    assert abs(none.offset_s) < 0.004
    # A shifted copy of the gyroscope's own stamps is the same as a late gyroscope.
    moved = gyro_offset(rec.t, mag, rec.t + SHIFT_S, rec.gyr, reference="mag")
    assert moved.offset_s == pytest.approx(SHIFT_S, abs=0.004)


def test_gyro_matrix_fit_recovers_scale_and_misalignment(turning):
    rec, _ = turning
    a = Rotation.from_rotvec(np.radians([1.5, -1.0, 0.5])).as_matrix() @ np.diag(
        [1.03, 0.98, 1.0])
    gyr = rec.truth.extra["gyr_true"] @ a.T  # the gyroscope reads A·ω
    fit = fit_gyro_matrix(rec.t, _clean_mag(rec), rec.t, gyr, reference="mag")
    assert np.allclose(fit["matrix"], np.linalg.inv(a), atol=0.01)
    assert fit["fit"] > fit["fit_identity"]
    ident = fit_gyro_matrix(rec.t, _clean_mag(rec), rec.t, rec.truth.extra["gyr_true"],
                            reference="mag")
    assert np.allclose(ident["matrix"], np.eye(3), atol=0.01)
    assert ident["misalignment_deg"] < 0.5


def test_stream_lag_finds_delay_and_low_pass():
    rng = np.random.default_rng(1)
    fs = 50.0
    t = np.arange(0, 60, 1 / fs)
    x = sosfiltfilt(butter(2, 8.0, fs=fs, output="sos"), rng.normal(0, 1, (len(t), 3)), axis=0)
    same = stream_lag(t, x, t, x)
    assert same.offset_s == pytest.approx(0.0, abs=1e-9) and same.corr == pytest.approx(1.0)
    assert np.allclose(same.gain[1:], 1.0)
    # A zero-phase 3 Hz low-pass of x, stamped 30 ms late.
    y = sosfiltfilt(butter(4, 3.0, fs=fs, output="sos"), x, axis=0)
    got = stream_lag(t, x, t + 0.030, y)
    assert got.offset_s == pytest.approx(0.030, abs=0.003)
    low = (got.freq_hz > 0.3) & (got.freq_hz < 1.5)
    high = (got.freq_hz > 5.0) & (got.freq_hz < 7.0)
    assert np.all(np.abs(got.gain[low] - 1) < 0.1) and np.all(got.gain[high] < 0.3)
    # The phase of a pure 30 ms delay: −360·f·0.03 degrees.
    assert np.allclose(got.phase_deg[low], -360 * got.freq_hz[low] * 0.030, atol=3.0)


def test_bad_input_is_refused_clearly():
    t = np.arange(100) / 100.0
    with pytest.raises(ValueError, match="reference"):
        gyro_offset(t, np.ones((99, 3)), t, np.zeros((100, 3)))
    with pytest.raises(ValueError, match="'acc' or 'mag'"):
        gyro_offset(t, np.ones((100, 3)), t, np.zeros((100, 3)), reference="gps")
    with pytest.raises(ValueError, match="increasing"):
        stream_lag(t[::-1], np.ones((100, 3)), t, np.ones((100, 3)))


# --------------------------------------------------------------------- the IPIN reader option

@pytest.fixture(scope="module")
def vigorous():
    """Waved like the IPIN logs' start (1 s RMS rate above 2 rad/s): a ±2000 dps gyroscope."""
    return _pair(_on_lever(Motion.rotation_sequence("sphere", n=24, move=0.5), LEVER_M),
                 SHIFT_S, model="BNO055")


def _ipin_log(path, rec, late, *, app_offset_s: float = 0.05) -> None:
    """A GetSensorData logfile: ACCE from ``rec``, GYRO from ``late`` (same stamps), the
    SensorTimestamp clock 1000 s ahead of the app clock."""
    lines = ["% GetSensorData synthetic log (strapdown tests)", "% Model: test"]
    for i, t in enumerate(rec.t):
        app = t + app_offset_s
        a, g = rec.acc[i], late.gyr[i]
        lines.append(f"ACCE;{app:.4f};{t + 1000:.4f};{a[0]:.5f};{a[1]:.5f};{a[2]:.5f};3")
        lines.append(f"GYRO;{app:.4f};{t + 1000:.4f};{g[0]:.5f};{g[1]:.5f};{g[2]:.5f};3")
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")


def test_ipin_reader_gyro_time_offset_option(tmp_path, vigorous):
    from strapdown.io import ipin

    rec, late = vigorous
    path = tmp_path / "waving.txt"
    _ipin_log(path, rec, late)
    plain = ipin.read(path)
    assert plain.meta["gyr_time_offset_s"] == 0.0
    auto = ipin.read(path, gyro_time_offset_s="auto")
    info = auto.meta["gyr_time_offset"]
    assert info["used"] and info["requested"] == "auto"
    assert auto.meta["gyr_time_offset_s"] == pytest.approx(SHIFT_S, abs=0.004)
    # The moved gyroscope is the true rate at the recording's samples; unmoved it is not.
    true = np.column_stack([np.interp(auto.t - 0.05, rec.t, rec.truth.extra["gyr_true"][:, i])
                            for i in range(3)])
    inner = slice(10, -10)
    err_auto = np.sqrt(np.mean((auto.gyr[inner] - true[inner]) ** 2))
    true_p = np.column_stack([np.interp(plain.t - 0.05, rec.t,
                                        rec.truth.extra["gyr_true"][:, i]) for i in range(3)])
    err_plain = np.sqrt(np.mean((plain.gyr[inner] - true_p[inner]) ** 2))
    assert err_auto < 0.25 * err_plain
    fixed = ipin.read(path, gyro_time_offset_s=SHIFT_S)
    assert fixed.meta["gyr_time_offset_s"] == SHIFT_S
    # Shifting the gyro stamps back by 40 ms means reading the file's gyro 40 ms later.
    k = (fixed.t > fixed.t[0] + 0.1) & (fixed.t < fixed.t[-1] - 0.1)
    want = np.interp(fixed.t[k] + SHIFT_S, plain.t, plain.gyr[:, 0])
    assert np.allclose(fixed.gyr[k, 0], want, atol=2e-3)
    for bad in ("late", float("nan"), 5.0, None):
        with pytest.raises(ValueError, match="gyro_time_offset_s"):
            ipin.read(path, gyro_time_offset_s=bad)


def test_ipin_reader_auto_offset_without_waving_is_zero(tmp_path, walk):
    from strapdown.io import ipin

    rec, late = walk
    path = tmp_path / "walk.txt"
    _ipin_log(path, rec, late)
    got = ipin.read(path, gyro_time_offset_s="auto")
    assert got.meta["gyr_time_offset_s"] == 0.0
    assert not got.meta["gyr_time_offset"]["used"]
    assert "waving" in got.meta["gyr_time_offset"]["reason"]
