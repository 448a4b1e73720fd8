"""Options for files that do not say everything themselves: units, rate and calibration files,
from ``strapdown.load`` and from the command line (``--units``, ``--rate``, ``--calibration``)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.cli import main
from strapdown.io import reader_options
from strapdown.simulate import ImuModel, Motion, SensorModel

G0 = 9.80665


def _bare_csv(path, n=300, rate=100.0):
    """A microcontroller-style CSV: short column names, no units; acc in g, gyr in °/s, time
    in ms. Returns the file and the readings as written."""
    rng = np.random.default_rng(3)
    t_ms = np.arange(n) * 1000.0 / rate
    acc_g = np.array([0.01, -0.02, 1.0]) + 0.001 * rng.standard_normal((n, 3))
    gyr_dps = np.array([0.5, -0.3, 0.2]) + 0.01 * rng.standard_normal((n, 3))
    with open(path, "w") as f:
        f.write("time,ax,ay,az,gx,gy,gz\n")
        for k in range(n):
            f.write(",".join(f"{v:.6f}" for v in (t_ms[k], *acc_g[k], *gyr_dps[k])) + "\n")
    return path, t_ms, acc_g, gyr_dps


def test_units_convert_a_bare_csv_to_si(tmp_path):
    path, t_ms, acc_g, gyr_dps = _bare_csv(tmp_path / "bare.csv")
    rec = sd.load(path, units={"time": "ms", "acc": "g", "gyr": "deg/s"})
    np.testing.assert_allclose(rec.t, (t_ms - t_ms[0]) / 1000.0, atol=1e-9)
    # (the file holds 6 decimals of g and °/s)
    np.testing.assert_allclose(rec.acc, acc_g * G0, atol=1e-5)
    np.testing.assert_allclose(rec.gyr, np.radians(gyr_dps), atol=1e-7)


def test_an_option_the_format_does_not_take_is_named(tmp_path):
    path, *_ = _bare_csv(tmp_path / "bare.csv")
    assert reader_options("strapdown_csv") == ("units",)
    assert reader_options("xio") == ("rate",)
    assert reader_options("pyshoe") == ()
    with pytest.raises(ValueError, match=r"strapdown_csv does not take option 'rate'; its "
                                         r"options: units"):
        sd.load(path, rate=100.0, units={"time": "ms", "acc": "g", "gyr": "deg/s"})
    with pytest.raises(ValueError, match="unknown format"):
        reader_options("no-such-format")


@pytest.fixture(scope="module")
def poses():
    """Static poses with a known accelerometer bias/scale and gyro bias (simulated truth)."""
    q = np.roll(Rotation.random(14, random_state=5).as_quat(), 1, axis=1)
    model = ImuModel(name="imu", acc=SensorModel(noise_density=0.002,
                                                 bias=np.array([0.3, -0.4, 0.5]),
                                                 scale=np.array([0.02, -0.01, 0.015])),
                     gyr=SensorModel(noise_density=2e-4, bias=np.array([0.01, -0.02, 0.015])))
    return sd.simulate(Motion.static_poses(q, hold=2.0, move=1.0), model, 50, seed=4)


def test_one_calibration_file_per_sensor_combine(tmp_path, poses):
    acc = sd.calibrate_accelerometer(poses.acc, poses.t)
    gyr = sd.calibrate_gyroscope(poses.gyr, poses.t, acc=poses.acc)
    fa = sd.Calibration.from_results(sensor="imu", acc=acc).save(tmp_path / "a.cal.json")
    fg = sd.Calibration.from_results(sensor="imu", gyr=gyr).save(tmp_path / "g.cal.json")
    csv = sd.write_csv(poses, tmp_path / "poses.csv")
    rec = sd.load(csv, calibration=[fa, fg])
    # each sensor corrected by its own file, exactly as applying that result directly
    np.testing.assert_allclose(rec.acc, acc.apply(poses.acc), atol=1e-9)
    np.testing.assert_allclose(rec.gyr, gyr.apply(poses.gyr), atol=1e-9)
    st = poses.truth.extra["static"]
    assert abs(np.linalg.norm(rec.acc[st], axis=1).mean() - G0) < 0.005
    assert rec.meta["gyr_calibrated"] is True
    with pytest.raises(sd.CalibrationError, match=r"a\.cal\.json and .*a\.cal\.json both "
                                                  r"correct acc"):
        sd.load(csv, calibration=[fa, fa])


def test_cli_units_rate_and_calibration(tmp_path, poses, capsys):
    path, *_ = _bare_csv(tmp_path / "bare.csv")
    out = tmp_path / "o.csv"
    assert main(["orient", str(path), "--units", "time=ms,acc=g", "--units", "gyr=deg/s",
                 "-o", str(out)]) == 0
    # the gyro's offset, written in °/s, is learnt in °/s: [0.5, -0.3, 0.2] (read as rad/s it
    # would be 57 times that)
    printed = capsys.readouterr().out.split("final gyro bias [")[1].split("]")[0]
    np.testing.assert_allclose(np.array(printed.split(","), dtype=float), [0.5, -0.3, 0.2],
                               atol=0.02)
    q = np.loadtxt(out, delimiter=",", skiprows=1, usecols=(1, 2, 3, 4))
    # at rest the estimate's up axis is the accelerometer's (0.01 g, −0.02 g, 1 g) to < 1°
    up = Rotation.from_quat(np.roll(q[-1], -1)).inv().apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(up, np.array([0.01, -0.02, 1.0]) / np.linalg.norm(
        [0.01, -0.02, 1.0]), atol=0.015)
    assert main(["orient", str(path), "--units", "time", "-o", str(out)]) == 2
    assert "'time' is not KIND=UNIT" in capsys.readouterr().err
    assert main(["orient", str(path), "--units", "time=ms,acc=g,gyr=deg/s", "--rate", "100",
                 "-o", str(out)]) == 2
    assert "does not take option 'rate'" in capsys.readouterr().err
    gyr = sd.calibrate_gyroscope(poses.gyr, poses.t, acc=poses.acc)
    fg = sd.Calibration.from_results(sensor="imu", gyr=gyr).save(tmp_path / "g.cal.json")
    csv = sd.write_csv(poses, tmp_path / "poses.csv")
    assert main(["orient", str(csv), "--calibration", str(fg), "-o", str(out)]) == 0
    assert main(["orient", str(csv), "--calibration", str(tmp_path / "missing.json"),
                 "-o", str(out)]) == 2
    assert "missing.json" in capsys.readouterr().err


def _with_units_csv(path, n=50):
    """A CSV whose header carries units (°/s, g, s): the readings as written."""
    t = np.arange(n) * 0.01
    gyr_dps = np.tile([1.0, -2.0, 3.0], (n, 1))
    acc_g = np.tile([0.0, 0.0, 1.0], (n, 1))
    with open(path, "w") as f:
        f.write("t (s),gx (deg/s),gy (deg/s),gz (deg/s),ax (g),ay (g),az (g)\n")
        for k in range(n):
            f.write(",".join(repr(float(v)) for v in (t[k], *gyr_dps[k], *acc_g[k])) + "\n")
    return path, t, gyr_dps, acc_g


def test_units_keys_take_the_header_spellings_and_a_misspelt_key_is_named(tmp_path):
    path, t_ms, acc_g, gyr_dps = _bare_csv(tmp_path / "bare.csv")
    # the header's own spellings work as keys: a kind alias (accel, gyro), a column (ax) and t
    rec = sd.load(path, units={"t": "ms", "accel": "g", "Gyro": "dps"})
    np.testing.assert_allclose(rec.gyr, np.radians(gyr_dps), atol=1e-7)
    np.testing.assert_allclose(rec.acc, acc_g * G0, atol=1e-5)
    rec = sd.load(path, units={"time": "ms", "ax": "mg", "acc": "g", "gyr": "deg/sec"})
    np.testing.assert_allclose(rec.acc[:, 0], acc_g[:, 0] * 1e-3 * G0, atol=1e-8)
    np.testing.assert_allclose(rec.acc[:, 1:], acc_g[:, 1:] * G0, atol=1e-5)
    # a key that is no channel used to be ignored, and the error then said the unit was missing
    with pytest.raises(ValueError, match=r"bare\.csv: units: 'acceleration' is not a channel"):
        sd.load(path, units={"time": "ms", "acceleration": "g", "gyr": "deg/s"})
    # a bad unit is named even for a channel the file does not have
    with pytest.raises(ValueError, match=r"unknown unit 'tesla' for mag; accepted units for "
                                         r"mag: .*gauss"):
        sd.load(path, units={"time": "ms", "acc": "g", "gyr": "deg/s", "mag": "tesla"})


def test_a_unit_in_the_header_wins_over_units_and_says_so(tmp_path):
    path, t, gyr_dps, acc_g = _with_units_csv(tmp_path / "u.csv")
    with pytest.warns(sd.RepairWarning, match=r"u\.csv: the header gives gyr_x, gyr_y, gyr_z "
                                              r"in deg/s; used that, not the rad/s of units="):
        rec = sd.load(path, units={"gyr": "rad/s"})
    np.testing.assert_allclose(rec.gyr, np.radians(gyr_dps), rtol=1e-12)
    np.testing.assert_allclose(rec.acc, acc_g * G0, rtol=1e-12)
    # the same unit in other words (dps = deg/s, ms vs s is not) is no conflict
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sd.load(path, units={"gyr": "dps", "acc": "G", "time": "sec"})


def test_cli_units_slips_get_the_fix(tmp_path, capsys):
    path, *_ = _bare_csv(tmp_path / "bare.csv")
    out = tmp_path / "o.csv"
    assert main(["orient", str(path), "--units", "time=ms,acc:g,gyr=dps", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "'acc:g' is not KIND=UNIT" in err and "write acc=g" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["orient", str(path), "--units", "time=ms,accel=g,gyro=dps", "-o", str(out)]) == 0
    # dps read as °/s: the learnt offset is the file's 0.5, -0.3, 0.2 °/s
    printed = capsys.readouterr().out.split("final gyro bias [")[1].split("]")[0]
    np.testing.assert_allclose(np.array(printed.split(","), dtype=float), [0.5, -0.3, 0.2],
                               atol=0.02)


def test_a_calibration_of_another_device_is_applied_with_a_warning(tmp_path, poses):
    gyr = sd.calibrate_gyroscope(poses.gyr, poses.t, acc=poses.acc)
    other = sd.Calibration.from_results(sensor="ICM-20948", gyr=gyr).save(tmp_path / "o.json")
    same = sd.Calibration.from_results(sensor="IMU", gyr=gyr).save(tmp_path / "s.json")
    csv = sd.write_csv(poses, tmp_path / "poses.csv")
    with pytest.warns(sd.calibration.CalibrationWarning,
                      match=r"o\.json: a calibration of sensor 'ICM-20948', applied to .*poses"
                            r"\.csv of sensor 'imu'"):
        rec = sd.load(csv, calibration=other)
    np.testing.assert_allclose(rec.gyr, gyr.apply(poses.gyr), atol=1e-9)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # names differing only in case are the same device
        sd.load(csv, calibration=same)


def test_cli_units_twice_for_one_channel_is_an_error(tmp_path, capsys):
    path, *_ = _bare_csv(tmp_path / "bare.csv")
    out = tmp_path / "o.csv"
    assert main(["orient", str(path), "--units", "acc=g,time=ms,gyr=dps", "--units", "acc=mg",
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--units: acc given twice (g and mg)" in err and "Traceback" not in err
    # the same unit twice (a folder's --units repeated) is no conflict
    assert main(["orient", str(path), "--units", "acc=g,time=ms,gyr=dps", "--units", "acc=g",
                 "-o", str(out)]) == 0


def test_calibrating_a_sensor_its_own_file_corrects_warns(tmp_path, poses, capsys):
    gyr = sd.calibrate_gyroscope(poses.gyr, poses.t, acc=poses.acc)
    acc = sd.calibrate_accelerometer(poses.acc, poses.t)
    fg = sd.Calibration.from_results(sensor="imu", gyr=gyr).save(tmp_path / "g.cal.json")
    fa = sd.Calibration.from_results(sensor="imu", acc=acc).save(tmp_path / "a.cal.json")
    csv = sd.write_csv(poses, tmp_path / "poses.csv")
    with pytest.warns(sd.calibration.CalibrationWarning,
                      match=r"--calibration .*g\.cal\.json already corrects gyr, the sensor "
                            r"being calibrated"):
        assert main(["calibrate", "gyro", str(csv), "--calibration", str(fa), "--calibration",
                     str(fg), "-o", str(tmp_path / "g2.json")]) == 0
    # what the warning says: the refit of corrected readings finds (almost) no offset
    again = sd.Calibration.load(tmp_path / "g2.json").sensors["gyr"]["parameters"]["bias"]
    assert np.abs(again["value"]).max() < 0.1 * np.abs(gyr.bias).max()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # another sensor's file is what the tutorial does
        assert main(["calibrate", "gyro", str(csv), "--calibration", str(fa),
                     "-o", str(tmp_path / "g3.json")]) == 0
