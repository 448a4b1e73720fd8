"""``strapdown fuse``: the report's three-IMU board (simulated, known clock offsets and mountings)
fused into one virtual IMU on the command line, then oriented against the rig's camera."""

import re

import numpy as np
import pytest

import strapdown as sd
from strapdown.cli import main
from strapdown.io import read_tum

MODELS = ("LSM9DS1", "ICM-20948", "BNO055")


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    d = tmp_path_factory.mktemp("rig")
    assert main(["simulate", "--rig", "--motion", "report_walk", "-o", str(d / "rig.csv")]) == 0
    return d


def _inclination_rms(orient_csv, camera_tum) -> float:
    t, _, q = read_tum(camera_tum)
    a = np.loadtxt(orient_csv, delimiter=",", skiprows=1)
    k = np.clip(np.searchsorted(a[:, 0], t), 0, len(a) - 1)
    e = sd.orientation_errors(a[k, 1:5], q)["inclination"]
    return float(np.sqrt(np.nanmean(e ** 2)))


def test_fuse_recovers_the_rig_and_beats_its_worst_imu(rig, capsys):
    files = [str(rig / f"rig_{m}.csv") for m in MODELS]
    capsys.readouterr()
    assert main(["fuse", *files, "-o", str(rig / "fused.csv")]) == 0
    out = capsys.readouterr().out
    # simulate_rig's defaults: clock offsets 0, +12, −7 ms; mountings identity, 90° about z,
    # upside down (180°)
    offs = [float(x) for x in re.findall(r"clock offset ([+-][\d.]+) ms", out)]
    np.testing.assert_allclose(offs, [0.0, 12.0, -7.0], atol=1.0)
    angles = [float(x) for x in re.findall(r"mounting ([\d.]+)° from", out)]
    np.testing.assert_allclose(angles, [0.0, 90.0, 180.0], atol=1.0)
    fused = sd.load(rig / "fused.csv")
    assert fused.mag is None and len(fused) > 2800
    assert main(["orient", str(rig / "fused.csv"), "-o", str(rig / "f.orient.csv")]) == 0
    assert main(["orient", files[0], "-o", str(rig / "l.orient.csv")]) == 0
    cam = rig / "rig_camera.tum"
    fused_err = _inclination_rms(rig / "f.orient.csv", cam)
    alone_err = _inclination_rms(rig / "l.orient.csv", cam)
    # the report's point (Fig. 4.12(b)): averaging the IMUs beats its worst one, here the
    # uncalibrated LSM9DS1 (~4.7° against ~1.9°)
    assert fused_err < 3.0 and fused_err < 0.6 * alone_err, (fused_err, alone_err)


def test_fuse_bad_arguments_are_named(rig, capsys):
    a, b = str(rig / "rig_LSM9DS1.csv"), str(rig / "rig_BNO055.csv")
    out = str(rig / "x.csv")
    for args, msg in (([a], "at least 2 recordings"),
                      ([a, b, "--reference", "2"], "--reference 2: expected 0..1"),
                      ([a, b, "--time-offsets", "0"], "expected 2 finite numbers"),
                      ([a, b, "--time-offsets", "0,x"], "expected 2 numbers"),
                      ([a, b, "--calibration", "3=c.json"], "IMU 3 does not exist"),
                      ([a, b, "--calibration", "c.json"], "expected K=FILE.json")):
        assert main(["fuse", *args, "-o", out]) == 2, args
        assert msg in capsys.readouterr().err, args
