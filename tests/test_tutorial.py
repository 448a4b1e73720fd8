"""docs/tutorial.md, step by step: simulate the report's LSM9DS1, calibrate each sensor, orient
raw and calibrated against the simulator's truth, integrate the rig's walk and score it against
its camera. The figures the tutorial quotes are checked here."""

import numpy as np
import pytest

import strapdown as sd
from strapdown.cli import main


def _cli(capsys, *args) -> str:
    assert main([str(a) for a in args]) == 0, args
    return capsys.readouterr().out


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    d = tmp_path_factory.mktemp("tutorial")
    for args in (["--motion", "six_sides", "-o", d / "six.csv"],
                 ["--motion", "sphere", "--poses", "30", "-o", d / "sphere.csv"],
                 ["--motion", "report_walk", "-o", d / "walk.csv", "--truth",
                  d / "walk_truth.csv"],
                 ["--motion", "report_walk", "--rig", "-o", d / "rig.csv"]):
        assert main(["simulate", "--model", "LSM9DS1", *map(str, args)]) == 0
    return d


def _rms_error(orient_csv, truth_csv) -> float:
    truth = np.loadtxt(truth_csv, delimiter=",", skiprows=1)[:, 1:5]
    est = np.loadtxt(orient_csv, delimiter=",", skiprows=1, usecols=(1, 2, 3, 4))
    e = sd.orientation_errors(est, truth)["total"]
    return float(np.sqrt(np.nanmean(e ** 2)))


def test_tutorial_calibrate_then_orient_then_track(sessions, capsys):
    d = sessions
    capsys.readouterr()
    out = _cli(capsys, "info", d / "walk.csv")
    assert "2839 samples over 28.38 s, 100 Hz" in out and "(1.09" in out and "check:" not in out
    # the default multi-position fit refuses six poses, with the reason
    assert main(["calibrate", "accel", str(d / "six.csv"), "-o", str(d / "x.json")]) == 1
    assert "need at least 9" in capsys.readouterr().out
    _cli(capsys, "calibrate", "accel", d / "six.csv", "--method", "six-side", "-o",
         d / "acc.cal.json")
    _cli(capsys, "calibrate", "gyro", d / "sphere.csv", "-o", d / "gyr.cal.json")
    out = _cli(capsys, "calibrate", "mag", d / "sphere.csv", "--calibration", d / "acc.cal.json",
               "-o", d / "mag.cal.json")
    assert "verdict: valid in every attitude" in out
    cal = [a for f in ("acc", "gyr", "mag") for a in ("--calibration", d / f"{f}.cal.json")]

    _cli(capsys, "orient", d / "walk.csv", "-o", d / "raw.orient.csv")
    out = _cli(capsys, "orient", d / "walk.csv", *cal, "-o", d / "cal.orient.csv")
    bias = np.array(out.split("final gyro bias [")[1].split("]")[0].split(","), dtype=float)
    assert np.abs(bias).max() < 0.06  # °/s: the offsets of 4-10 °/s were calibrated away
    raw = _rms_error(d / "raw.orient.csv", d / "walk_truth.csv")
    good = _rms_error(d / "cal.orient.csv", d / "walk_truth.csv")
    assert raw > 45.0 and good < 1.5, (raw, good)

    _cli(capsys, "track", d / "rig_LSM9DS1.csv", "--mode", "strapdown", *cal, "-o",
         d / "walk.tum")
    out = _cli(capsys, "eval", d / "walk.tum", d / "rig_camera.tum", "--align", "se3")
    ate = float(out.split("ATE 3-D RMSE ")[1].split(" m")[0])
    assert 2.0 < ate < 8.0, ate  # metres off after 28 s: the drift the report names


def test_calibrate_all_from_one_tumble_session(sessions, capsys):
    from strapdown.calibration import Calibration

    d = sessions
    capsys.readouterr()
    out = _cli(capsys, "calibrate", "all", d / "sphere.csv", "-o", d / "imu.cal.json")
    assert "wrote" in out and out.rstrip().endswith("acc, gyr, mag")
    cal = Calibration.load(d / "imu.cal.json")
    assert set(cal.sensors) == {"acc", "gyr", "mag"}
    assert cal.sensors["acc"]["method"] == "multi-position"
    # the magnetometer was fitted on the corrected accelerometer (its joint fit's note)
    assert "joint" in cal.sensors["mag"]["method"]
    _cli(capsys, "orient", d / "walk.csv", "--calibration", d / "imu.cal.json", "-o",
         d / "all.orient.csv")
    assert _rms_error(d / "all.orient.csv", d / "walk_truth.csv") < 1.5
    # six faces cannot support the multi-position fit: refused, the others still written
    assert main(["calibrate", "all", str(d / "six.csv"), "-o", str(d / "six.cal.json")]) == 1
    text = capsys.readouterr().out
    assert "refused: accel" in text
    assert "acc" not in Calibration.load(d / "six.cal.json").sensors
