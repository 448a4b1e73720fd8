"""Every reader keeps the units the file had before conversion to SI under one key,
``meta["file_units"]``; the units it reports agree with what the datasets' documentation
(../shared/data/README.md) says the files hold."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from strapdown.io import READERS, write_tum

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared datasets not found at {DATA}")

# One small file per reader and the units the data README gives for it.
REAL = {
    "broad": ("broad/35_disturbed_attached_magnet_4cm.mat",
              {"gyr": "rad/s", "acc": "m/s^2", "mag": "uT"}),
    "pyshoe": ("pyshoe_vicon/2017-11-27-11-14-52.mat", {"acc": "m/s^2", "gyr": "rad/s"}),
    "lord": ("foot_gx5/raw/SensorConnectData_34.csv",
             {"acc": "g", "gyr": "rad/s", "mag": "gauss"}),
    "xio": ("xio_gait/x-imu/straightLine_CalInertialAndMag.csv",
            {"gyr": "deg/s", "acc": "g", "mag": "gauss"}),
    "ipin": ("ipin2023_t3/IPIN2023_T3_TrainingTrial21_repetition01.txt",
             {"acc": "m/s^2", "gyr": "rad/s", "mag": "uT", "pressure": "mbar"}),
    "msindoor": ("ms_indoor/F2/5dda04049191710006b5712e.txt",
                 {"acc": "m/s^2", "gyr": "rad/s", "mag": "uT", "t": "Unix ms"}),
}
SYNTHETIC = ("strapdown_csv", "tum", "euroc", "phyphox", "sensorlogger", "xsens", "oxiod",
             "ronin")  # written files (euroc: test_reader_euroc.py, xsens:
# test_reader_xsens.py, oxiod and ronin: test_reader_oxiod_ronin.py)

_SAME = {"g": "g", "G": "gauss", "gauss": "gauss", "uT": "uT", "µT": "uT"}


def _canon(unit: str) -> str:
    return _SAME.get(unit, unit.lower())


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the readers' repair notes are tested elsewhere
        return sd.load(path)


def test_every_reader_is_covered_here():
    names = {m.__name__.rsplit(".", 1)[-1] for m in READERS}
    assert names == set(REAL) | set(SYNTHETIC)


@needs_data
@pytest.mark.parametrize("fmt", sorted(REAL))
def test_real_file_units_are_under_file_units(fmt):
    rel, want = REAL[fmt]
    rec = _load(DATA / rel)
    assert rec.meta["format"] == fmt
    assert "units" not in rec.meta
    got = rec.meta["file_units"]
    for ch, unit in want.items():
        assert _canon(got[ch]) == _canon(unit), (ch, got)


def test_strapdown_csv_units_by_column(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("t (ms),gyr_x (deg/s),gyr_y (deg/s),gyr_z (rad/s),acc_x (g),acc_y (g),"
                 "acc_z (m/s^2)\n0,90,0,1,0,0,9.8\n10,0,0,1,1,0,9.8\n")
    rec = _load(p)
    assert "units" not in rec.meta
    u = rec.meta["file_units"]
    assert (u["t"], u["gyr_x"], u["gyr_z"], u["acc_x"], u["acc_z"]) == (
        "ms", "deg/s", "rad/s", "g", "m/s^2")
    # the conversion those units imply
    np.testing.assert_allclose(rec.t, [0.0, 0.01])
    assert rec.gyr[0, 0] == pytest.approx(np.pi / 2) and rec.acc[1, 0] == pytest.approx(9.80665)


def test_tum_units(tmp_path):
    t = np.arange(4) * 0.1
    p = write_tum(tmp_path / "x.tum", t, np.ones((4, 3)), np.tile([1.0, 0, 0, 0], (4, 1)))
    rec = _load(p)
    assert rec.meta["format"] == "tum" and rec.meta["file_units"] == {"t": "s", "pos": "m"}
