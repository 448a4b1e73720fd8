"""Readers part B: IPIN logfiles, Microsoft indoor-location traces, strapdown CSV, TUM.

Values are checked against the raw text parsed independently here, physical properties
(gravity, Earth's field, air pressure) and the phones' own orientation output.
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from strapdown import Recording
from strapdown.io import load, tum
from strapdown.io import strapdown_csv as sdcsv
from strapdown.io.ipin import lat_lon_to_local_en
from strapdown.io.msindoor import floor_number
from strapdown.rotations import quat_conj, quat_multiply, quat_rotate, quat_to_rotvec

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
IPIN = sorted((DATA / "ipin2023_t3").glob("IPIN*.txt"))
MS = sorted((DATA / "ms_indoor").glob("F*/*.txt"))
need_ipin = pytest.mark.skipif(not IPIN, reason=f"IPIN 2023 logfiles not found in {DATA}")
need_ms = pytest.mark.skipif(not MS, reason=f"Microsoft indoor traces not found in {DATA}")


def _timed_load(path: Path) -> tuple[Recording, float]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the shared files are clean: no repair expected
        t0 = time.perf_counter()
        rec = load(path)
        return rec, time.perf_counter() - t0


def _loads_on_one_time_base(path: Path, fmt: str, rate_hz: tuple[float, float]) -> Recording:
    """Loads as ``fmt`` without a repair in under 1 s, with strictly increasing times at a
    rate (Hz) strictly between ``rate_hz``."""
    rec, seconds = _timed_load(path)
    assert rec.meta["format"] == fmt
    assert seconds < 1.0
    assert np.all(np.diff(rec.t) > 0)
    assert rate_hz[0] < rec.rate < rate_hz[1]
    return rec


def _quietest_window(rec: Recording, seconds: float = 1.0) -> slice:
    n = max(int(round(seconds * rec.rate)), 2)
    g = np.convolve(np.linalg.norm(rec.gyr, axis=1), np.ones(n) / n, mode="valid")
    i = int(np.argmin(g))
    return slice(i, i + n)


def _gyro_vs_phone_ratio(rec: Recording) -> float:
    """Median ratio of the gyroscope-integrated rotation over 1 s to the rotation of the
    phone's own orientation output over the same second (1 if units and timing agree)."""
    n = int(round(rec.rate))
    q = rec.truth.extra["phone_quat_wxyz"]
    ang = np.linalg.norm(quat_to_rotvec(quat_multiply(quat_conj(q[:-n]), q[n:])), axis=1)
    dt = np.diff(rec.t)
    cum = np.vstack([np.zeros((1, 3)), np.cumsum(rec.gyr[:-1] * dt[:, None], axis=0)])
    rot = np.linalg.norm(cum[n:] - cum[:-n], axis=1)
    m = (ang > 0.3) & (ang < 1.5)  # turns large enough to measure, small enough for the sum
    assert m.sum() > 50
    return float(np.median(rot[m] / ang[m]))


def _raw_lines(path: Path, prefix: str, sep: str = ";") -> list[list[str]]:
    text = path.read_bytes().decode("utf-8", errors="replace")
    return [ln.split(sep) for ln in text.splitlines() if ln.startswith(prefix)]


# ------------------------------------------------------------------------------ IPIN

@need_ipin
@pytest.mark.parametrize("path", IPIN, ids=lambda p: p.stem)
def test_ipin_loads_in_si_on_one_time_base(path):
    rec = _loads_on_one_time_base(path, "ipin", (45.0, 105.0))
    assert rec.valid.all()
    rest = _quietest_window(rec)
    assert np.linalg.norm(rec.gyr[rest], axis=1).mean() < 0.1  # the walks start standing
    assert abs(np.linalg.norm(rec.acc[rest], axis=1).mean() - 9.81) < 0.3
    assert 20.0 < np.median(np.linalg.norm(rec.mag, axis=1)) < 70.0
    assert 900.0 < np.median(rec.pressure) < 1100.0
    assert 0.85 < _gyro_vs_phone_ratio(rec) < 1.15  # rad/s, and gyro aligned in time


@need_ipin
@pytest.mark.parametrize("path", IPIN, ids=lambda p: p.stem)
def test_ipin_checkpoints_match_posi_lines(path):
    rec, _ = _timed_load(path)
    posi = _raw_lines(path, "POSI;")
    cp = rec.truth.checkpoints
    assert len(cp) == len(posi) > 0
    assert cp.frame == "enu-local"
    np.testing.assert_array_equal(cp.t, [float(p[1]) for p in posi])
    np.testing.assert_array_equal(cp.floor, [int(p[5]) for p in posi])
    lat = np.array([float(p[3]) for p in posi])
    lon = np.array([float(p[4]) for p in posi])
    np.testing.assert_array_equal(cp.lat_lon_deg, np.column_stack([lat, lon]))
    assert cp.origin_lat_lon_deg == (lat[0], lon[0])
    assert np.all((cp.t > rec.t[0]) & (cp.t < rec.t[-1]))
    # distances from the first point: haversine on the Gaussian mean radius at that latitude
    phi = math.radians(lat[0])
    a, e2 = 6378137.0, 6.69437999014e-3
    r_gauss = a * math.sqrt(1 - e2) / (1 - e2 * math.sin(phi) ** 2)
    p1, p2 = np.radians(lat[0]), np.radians(lat)
    h = (np.sin((p2 - p1) / 2) ** 2
         + np.cos(p1) * np.cos(p2) * np.sin(np.radians(lon - lon[0]) / 2) ** 2)
    dist = 2 * r_gauss * np.arcsin(np.sqrt(h))
    np.testing.assert_allclose(np.linalg.norm(cp.pos, axis=1), dist, rtol=5e-3, atol=0.02)
    assert np.all(cp.pos[0] == 0)


@need_ipin
def test_ipin_floor_changes_and_phone_orientation():
    path = next(p for p in IPIN if "Trial51_repetition02" in p.name)
    rec, _ = _timed_load(path)
    assert len(set(rec.truth.checkpoints.floor.tolist())) > 1  # this walk changes floors
    # the phone's rotation vector, read as device -> ENU, puts specific force up and the
    # magnetic field north and down (Nuremberg, inclination ~65 deg)
    q = rec.truth.extra["phone_quat_wxyz"]
    assert rec.truth.extra["phone_quat_valid"].all()
    acc_enu = quat_rotate(q, rec.acc).mean(axis=0)
    np.testing.assert_allclose(acc_enu, [0, 0, 9.81], atol=0.4)
    mag_enu = quat_rotate(q, rec.mag).mean(axis=0)
    assert abs(mag_enu[0]) < 3 and mag_enu[1] > 10 and mag_enu[2] < -15
    # both clocks were examined and the smoother sensor clock was mapped onto the app clock
    clk = rec.meta["clock"]["per_sensor"]["ACCE"]
    assert clk["sensor_step_jitter_s"] < clk["app_step_jitter_s"]
    assert rec.meta["clock"]["used"].startswith("sensor clock")


@need_ipin
def test_ipin_values_are_the_files_accelerometer_readings():
    path = IPIN[0]
    rec, _ = _timed_load(path)
    acce = np.array([[float(x) for x in r[3:6]] for r in _raw_lines(path, "ACCE;")])
    k = rec.meta["trim"]["dropped_at_start"]
    np.testing.assert_array_equal(rec.acc, acce[k:k + len(rec)])


# ------------------------------------------------------------------------------ Microsoft

@need_ms
@pytest.mark.parametrize("path", MS, ids=lambda p: f"{p.parent.name}-{p.stem[-6:]}")
def test_msindoor_loads_in_si_on_one_time_base(path):
    rec = _loads_on_one_time_base(path, "msindoor", (45.0, 55.0))
    header = dict(kv.split(":", 1) for ln in _raw_lines(path, "#\t", "\t") for kv in ln[1:]
                  if ":" in kv)
    assert abs(rec.t[0] - int(header["startTime"]) / 1000.0) < 1.0  # Unix seconds
    assert rec.sensor == f"{header['Brand']} {header['Model']}"
    assert rec.valid.all()
    # walks without a pause: the time-average of specific force in ENU is gravity
    q = rec.truth.extra["phone_quat_wxyz"]
    np.testing.assert_allclose(quat_rotate(q, rec.acc).mean(axis=0), [0, 0, 9.81], atol=0.4)
    assert abs(np.linalg.norm(rec.acc[_quietest_window(rec)], axis=1).mean() - 9.81) < 0.5
    assert 20.0 < np.median(np.linalg.norm(rec.mag, axis=1)) < 70.0
    assert 0.85 < _gyro_vs_phone_ratio(rec) < 1.15
    accel = [r for r in _raw_lines(path, "1", "\t") if r[1] == "TYPE_ACCELEROMETER"]
    np.testing.assert_array_equal(rec.acc, [[float(x) for x in r[2:5]] for r in accel])
    np.testing.assert_array_equal(rec.t, [int(r[0]) / 1000.0 for r in accel])


@need_ms
@pytest.mark.parametrize("path", MS, ids=lambda p: f"{p.parent.name}-{p.stem[-6:]}")
def test_msindoor_waypoints(path):
    rec, _ = _timed_load(path)
    wp = [r for r in _raw_lines(path, "1", "\t") if r[1] == "TYPE_WAYPOINT"]
    cp = rec.truth.checkpoints
    assert len(cp) == len(wp) > 0 and cp.frame == "map"
    np.testing.assert_array_equal(cp.t, [int(r[0]) / 1000.0 for r in wp])
    np.testing.assert_array_equal(cp.pos, [[float(r[2]), float(r[3])] for r in wp])
    floor_name = path.parent.name  # F1 / F2, also the header's FloorName
    assert rec.meta["floor_name"] == floor_name
    assert np.all(cp.floor == int(floor_name[1:]) - 1)  # ground floor F1 = level 0
    header = dict(kv.split(":", 1) for ln in _raw_lines(path, "#\t", "\t") for kv in ln[1:]
                  if ":" in kv)
    t_start, t_end = int(header["startTime"]) / 1e3, int(header["endTime"]) / 1e3
    assert np.all((cp.t >= t_start) & (cp.t <= t_end))
    # the start point is logged ~0.12 s before the sensors start (noted in meta); the rest
    # lie inside the recording
    assert np.all(cp.t[1:] < rec.t[-1]) and np.all(cp.t[1:] > rec.t[0])
    assert rec.t[0] - cp.t[0] < 0.2
    if cp.t[0] < rec.t[0]:
        assert any("precede the first sensor sample" in n for n in rec.meta["notes"])


def test_floor_names():
    assert [floor_number(s) for s in ("F1", "F3", "1F", "B1", "B2", "G", "roof")] == [
        0, 2, 0, -1, -2, 0, None]


def test_local_tangent_plane_closed_form():
    # 0.001 deg of latitude / longitude at 45 deg from the WGS84 radii of curvature
    en = lat_lon_to_local_en([45.001, 45.0], [10.0, 10.001], 45.0, 10.0)
    a, e2 = 6378137.0, 6.69437999014e-3
    s2 = 0.5
    m = a * (1 - e2) / (1 - e2 * s2) ** 1.5
    n = a / math.sqrt(1 - e2 * s2)
    np.testing.assert_allclose(en, [[0, math.radians(1e-3) * m],
                                    [math.radians(1e-3) * n * math.sqrt(0.5), 0]], atol=1e-9)
    assert 111.1 < en[0, 1] < 111.2  # ~111.13 m per 0.001 deg of latitude at 45 deg


# ------------------------------------------------------------------------------ CSV

def _arrays(n=500, seed=3, with_mag=True):
    rng = np.random.default_rng(seed)
    t = 1.7e9 + np.cumsum(rng.uniform(0.009, 0.011, n))  # Unix-like seconds, jittered
    d = {"t": t, "gyr": rng.normal(0, 1, (n, 3)),
         "acc": rng.normal(0, 1, (n, 3)) + [0, 0, 9.81]}
    if with_mag:
        d["mag"] = rng.normal(0, 30, (n, 3))
        d["pressure"] = 1013.25 + rng.normal(0, 0.1, n)
    return d


def test_csv_round_trip_is_exact(tmp_path):
    d = _arrays()
    rec = Recording(**d, sensor="LSM9DS1")
    p = sdcsv.write_csv(rec, tmp_path / "walk.csv")
    text = p.read_text()
    assert text.startswith("# strapdown-csv 1\n# sensor: LSM9DS1\nt (s),gyr_x (rad/s)")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = load(p)
    assert back.meta["format"] == "strapdown-csv" and back.sensor == "LSM9DS1"
    for k in ("t", "gyr", "acc", "mag", "pressure"):
        np.testing.assert_array_equal(getattr(back, k), d[k])
    assert back.valid.all()


def test_csv_round_trip_keeps_invalid_samples(tmp_path):
    d = _arrays(50, with_mag=False)
    d["acc"][7, 1] = np.nan
    valid = np.ones(50, bool)
    valid[[7, 20]] = False  # 20: finite but flagged (e.g. a gap in an interpolated sensor)
    p = sdcsv.write_csv({**d, "valid": valid}, tmp_path / "v.csv")
    with pytest.warns(UserWarning, match="acc_y has 1 samples with NaN/Inf"):
        back = sdcsv.read(p)
    np.testing.assert_array_equal(back.valid, valid)
    np.testing.assert_array_equal(back.acc, d["acc"])  # NaN at the same place
    assert back.mag is None and back.pressure is None


def test_csv_units_and_spellings_are_converted(tmp_path):
    p = tmp_path / "units.csv"
    p.write_text("# from a hobby logger\n"
                 "time [ms];GyroX (deg/s);gyro_y (dps);Gyro Z (deg/s);ax (g);ay (g);az (mg);"
                 "MagX (gauss);mag_y (mG);mag_z (nT);baro (Pa);temperature (C)\n"
                 "1000;90;-180;0;0;0;1000;0.5;200;30000;101325;21.5\n"
                 "1010;45;0;1;0.5;-1;980;0.4;100;-40000;101300;21.5\n")
    rec = sdcsv.read(p)
    np.testing.assert_allclose(rec.t, [1.0, 1.01])
    np.testing.assert_allclose(rec.gyr, np.radians([[90, -180, 0], [45, 0, 1]]))
    np.testing.assert_allclose(rec.acc, [[0, 0, 9.80665], [0.5 * 9.80665, -9.80665,
                                                            0.98 * 9.80665]])
    np.testing.assert_allclose(rec.mag, [[50.0, 20.0, 30.0], [40.0, 10.0, -40.0]])
    np.testing.assert_allclose(rec.pressure, [1013.25, 1013.0])
    assert rec.meta["ignored_columns"] == ["temperature (C)"]
    assert rec.meta["file_units"]["acc_z"] == "mg"


def test_csv_units_option_for_bare_headers(tmp_path):
    p = tmp_path / "bare.csv"
    p.write_text("t,gx,gy,gz,ax,ay,az\n0,1,2,3,0,0,1\n0.01,1,2,3,0,0,1\n")
    rec = sdcsv.read(p, units={"t": "s", "gyr": "deg/s", "acc": "g"})
    np.testing.assert_allclose(rec.gyr[0], np.radians([1, 2, 3]))
    np.testing.assert_allclose(rec.acc[0], [0, 0, 9.80665])


def test_csv_sniffing_is_from_content(tmp_path):
    d = _arrays(20)
    p = sdcsv.write_csv(d, tmp_path / "no_extension")
    assert load(p).meta["format"] == "strapdown-csv"
    np.testing.assert_array_equal(load(p).t, d["t"])


def test_csv_reads_100k_lines_fast(tmp_path):
    n = 100_000
    rng = np.random.default_rng(0)
    # a logger's resolution: values with 5 decimals (full 17-digit floats take ~1.5x longer)
    d = {"t": np.arange(n) / 100.0, "gyr": np.round(rng.normal(0, 1, (n, 3)), 5),
         "acc": np.round(rng.normal(0, 1, (n, 3)) + [0, 0, 9.81], 5),
         "mag": np.round(rng.normal(0, 30, (n, 3)), 5)}
    p = sdcsv.write_csv(d, tmp_path / "big.csv")
    t0 = time.perf_counter()
    rec = sdcsv.read(p)
    seconds = time.perf_counter() - t0
    assert len(rec) == n and np.array_equal(rec.mag, d["mag"])
    assert seconds < 0.8, f"reading {n} lines took {seconds:.2f} s"


# ------------------------------------------------------------------------------ TUM

def test_tum_round_trip_exact_and_xyzw_on_disk(tmp_path):
    rng = np.random.default_rng(5)
    n = 200
    t = 1.6e9 + np.arange(n) / 30.0
    pos = rng.normal(0, 5, (n, 3))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    p = tum.write_tum(tmp_path / "traj.txt", t, pos, q)
    lines = [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]
    assert len(lines) == n
    fields = lines[3].split(" ")
    assert [float(x) for x in fields] == [t[3], *pos[3], q[3, 1], q[3, 2], q[3, 3], q[3, 0]]
    t2, pos2, q2 = tum.read_tum(p)
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_array_equal(pos2, pos)
    np.testing.assert_array_equal(q2, q)


def test_tum_hand_written_file(tmp_path):
    p = tmp_path / "groundtruth.txt"
    p.write_text("# ground truth trajectory\n"
                 "# timestamp tx ty tz qx qy qz qw\n"
                 "1305031102.175304 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248\n"
                 "\n"
                 "1305031102.185304   1.3 0.6 1.65 0 0 0.7071067811865476 0.7071067811865476\n")
    t, pos, q = tum.read_tum(p)
    np.testing.assert_array_equal(t, [1305031102.175304, 1305031102.185304])
    np.testing.assert_array_equal(pos, [[1.3405, 0.6266, 1.6575], [1.3, 0.6, 1.65]])
    np.testing.assert_array_equal(q, [[-0.3248, 0.6574, 0.6126, -0.2949],
                                      [0.7071067811865476, 0, 0, 0.7071067811865476]])
    # the second pose is a 90 deg turn about z: body x points along world y
    np.testing.assert_allclose(quat_rotate(q[1], [1.0, 0, 0]), [0, 1, 0], atol=1e-12)
    rec = load(p)
    assert rec.meta["format"] == "tum" and rec.meta["kind"] == "trajectory"
    np.testing.assert_array_equal(rec.truth.pos, pos)
    assert not rec.valid.any() and np.isnan(rec.gyr).all()
