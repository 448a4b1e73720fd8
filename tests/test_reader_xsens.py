"""The Xsens / Movella reader (``strapdown.io.xsens``) on synthetic exports written here.

The motion is known in closed form: a constant body rate ``w`` about a fixed axis from a tilted
start, ``R(t) = R0 · Rot(w t)`` (sensor → ENU), so the gyroscope reads ``w``, the accelerometer
``R(t)ᵀ g`` and the magnetometer ``R(t)ᵀ B``; every expected value comes from scipy's
``Rotation``, not from strapdown.
"""

from __future__ import annotations

import gzip
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.io import ReadError, RepairWarning, write_csv, xsens

G = 9.80665
FS = 100.0
W = np.array([0.3, -0.4, 1.2])  # rad/s, body frame
R0 = Rotation.from_euler("ZYX", [40.0, 15.0, -20.0], degrees=True)  # yaw, pitch, roll
B_ENU = np.array([0.0, 0.42, -0.9]) / np.linalg.norm([0.0, 0.42, -0.9])  # a.u.: |B| = 1


def motion(n: int, fs: float = FS, frame: str = "ENU") -> dict[str, np.ndarray]:
    t = np.arange(n) / fs
    rot = R0 * Rotation.from_rotvec(np.outer(t, W))
    to_frame = {"ENU": Rotation.identity(),
                "NWU": Rotation.from_euler("z", -90, degrees=True),  # ENU → NWU: x_nwu = north
                "NED": Rotation.from_matrix([[0, 1, 0], [1, 0, 0], [0, 0, -1]])}[frame]
    q = (to_frame * rot).as_quat()[:, [3, 0, 1, 2]]
    return {"t": t, "rot": rot, "gyr": np.tile(W, (n, 1)),
            "acc": rot.inv().apply([0.0, 0.0, G]), "mag": rot.inv().apply(B_ENU),
            "quat": q, "euler": (to_frame * rot).as_euler("ZYX", degrees=True)[:, ::-1]}


def mt_manager(path: Path, n: int = 300, *, sep: str = "\t", stf0: int = 123_456,
               pc0: int = 500, drop: tuple[int, ...] = (), gyr_deg: bool = False,
               gyr_name_unit: str | None = None, comments: list[str] | None = None,
               stf: bool = True, pressure: float | None = None, frame: str = "ENU",
               decimal_comma: bool = False, orientation: str = "quat",
               noise_seed: int | None = None) -> dict:
    """An MT Manager ASCII export of :func:`motion` (SampleTimeFine in 10 kHz ticks);
    ``noise_seed``: readings with white noise and a gyro bias (the returned truth is not)."""
    m = motion(n, frame=frame)
    acc, gyr, mag = m["acc"], m["gyr"], m["mag"]
    if noise_seed is not None:
        rng = np.random.default_rng(noise_seed)
        gyr = gyr + [0.004, -0.003, 0.002] + rng.normal(0, 0.005, gyr.shape)
        acc = acc + rng.normal(0, 0.05, acc.shape)
        mag = mag + rng.normal(0, 0.01, mag.shape)
    step = int(round(10_000 / FS))
    gyr_col = [f"Gyr_{a}" + (f" ({gyr_name_unit})" if gyr_name_unit else "") for a in "XYZ"]
    cols = ["PacketCounter", "SampleTimeFine", "Acc_X", "Acc_Y", "Acc_Z", *gyr_col,
            "Mag_X", "Mag_Y", "Mag_Z"]
    mat_names = [f"Mat[{r}][{c}]" for c in (1, 2, 3) for r in (1, 2, 3)]  # as MTw exports
    cols += {"quat": ["Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3"],
             "euler": ["Roll", "Pitch", "Yaw"], "mat": mat_names}[orientation]
    if pressure is not None:
        cols.append("Pressure")
    cols.append("StatusWord")
    head = comments if comments is not None else [
        "// Start Time: Unknown", f"// Update Rate: {FS:.1f}Hz", "// Filter Profile: human (46.1)",
        "// Option Flags: AHS Disabled ICC Disabled ", "// Firmware Version: 4.0.2"]
    lines = head + [sep.join(cols)]
    gyr = np.degrees(gyr) if gyr_deg else gyr
    for i in range(n):
        if i in drop:
            continue
        if orientation == "mat":  # R_GS, column by column
            ori = Rotation.from_quat(m["quat"][i, [1, 2, 3, 0]]).as_matrix().T.ravel()
        else:
            ori = m["quat"][i] if orientation == "quat" else m["euler"][i]
        vals = [*acc[i], *gyr[i], *mag[i], *ori]
        if pressure is not None:
            vals.append(pressure)
        nums = [f"{v:.9f}" for v in vals]
        if decimal_comma:
            nums = [v.replace(".", ",") for v in nums]
        lines.append(sep.join([f"{(pc0 + i) % 65536:05d}",
                               str((stf0 + step * i) % 2**32) if stf else "", *nums, "3"]))
    path.write_text("\n".join(lines) + "\n")
    return m


def dot_csv(path: Path, n: int = 240, *, fs: float = 60.0, preamble: bool = True,
            stf0: int = 2_974_023_062, euler: bool = False, mag: bool = True,
            drop: tuple[int, ...] = ()) -> dict:
    """A Movella DOT CSV export (gyro in deg/s, SampleTimeFine in µs, ", " separated)."""
    m = motion(n, fs)
    cols = ["PacketCounter", "SampleTimeFine"]
    cols += ["Euler_X", "Euler_Y", "Euler_Z"] if euler else ["Quat_W", "Quat_X", "Quat_Y",
                                                              "Quat_Z"]
    cols += ["FreeAcc_X", "FreeAcc_Y", "FreeAcc_Z", "Acc_X", "Acc_Y", "Acc_Z",
             "Gyr_X", "Gyr_Y", "Gyr_Z"] + (["Mag_X", "Mag_Y", "Mag_Z"] if mag else [])
    lines = []
    if preamble:
        lines = ["sep=,", "DeviceTag:,left_foot", "FirmwareVersion:,2.0.0",
                 "AppVersion:,2021.0", "SyncStatus:,Synced", f"OutputRate:,{fs:g}Hz",
                 "FilterProfile:,General", "Measurement Mode:,Custom Mode 1",
                 "StartTime: ,2021-08-20_20:21:13_829 GMT+8",
                 "© Xsens Technologies B. V. 2005-2021", ""]
    lines.append(",".join(cols))
    for i in range(n):
        if i in drop:
            continue
        ori = m["euler"][i] if euler else m["quat"][i]
        vals = [*ori, 0.0, 0.0, 0.0, *m["acc"][i], *np.degrees(m["gyr"][i])]
        if mag:
            vals += list(m["mag"][i])
        lines.append(", ".join([str(i), str((stf0 + round(i * 1e6 / fs)) % 2**32),
                                *(f"{v:.9f}" for v in vals)]))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return m


def load(path: Path, **kw) -> tuple[sd.Recording, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = sd.load(path, **kw)
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]
    return rec, [str(w.message) for w in caught if issubclass(w.category, RepairWarning)]


def angle_deg(q_wxyz: np.ndarray, rot: Rotation) -> np.ndarray:
    return np.degrees((Rotation.from_quat(q_wxyz[:, [1, 2, 3, 0]]) * rot.inv()).magnitude())


# ------------------------------------------------------------------ MT Manager


def test_mt_manager_constant_rate_against_scipy(tmp_path: Path):
    p = tmp_path / "MT_012005D6_009-001_00B421E6.txt"
    m = mt_manager(p)
    rec, warned = load(p)
    assert rec.meta["format"] == "xsens" and rec.meta["export"] == "mt-manager"
    assert rec.sensor.endswith("00B421E6")
    assert np.array_equal(rec.t, m["t"])  # integer ticks / 10 kHz: exact
    np.testing.assert_allclose(rec.gyr, m["gyr"], atol=1e-9)
    np.testing.assert_allclose(rec.acc, m["acc"], atol=1e-8)
    np.testing.assert_allclose(rec.mag, m["mag"], atol=1e-8)  # a.u., unchanged
    assert rec.meta["file_units"] == {"acc": "m/s^2", "gyr": "rad/s", "mag": "a.u."}
    assert rec.meta["sampling_rate_hz"] == FS
    assert any("arbitrary units" in w for w in warned) and len(warned) == 1
    assert rec.valid.all()
    ex = rec.truth.extra
    assert "not ground truth" in ex["device_quat_note"]
    assert "sensor → ENU" in ex["device_orientation_check"]["result"]
    assert ex["device_quat_valid"].all()
    assert angle_deg(ex["device_quat_wxyz"], m["rot"]).max() < 1e-5
    assert list(rec.meta["extra_columns"]) == ["StatusWord"]
    assert rec.meta["packet_counter"][0] == 500


@pytest.mark.parametrize("frame", ["NWU", "NED"])
def test_device_orientation_frame_is_found_and_converted(tmp_path: Path, frame: str):
    p = tmp_path / "mt.txt"
    m = mt_manager(p, frame=frame)
    ex = load(p)[0].truth.extra
    assert f"sensor → {frame}" in ex["device_orientation_check"]["result"]
    assert angle_deg(ex["device_quat_wxyz"], m["rot"]).max() < 1e-5
    np.testing.assert_allclose(ex["device_quat_file_wxyz"], m["quat"], atol=1e-8)


def test_euler_orientation_and_forced_frame(tmp_path: Path):
    p = tmp_path / "mt.txt"
    m = mt_manager(p, orientation="euler")
    ex = load(p)[0].truth.extra
    assert angle_deg(ex["device_quat_wxyz"], m["rot"]).max() < 1e-5
    np.testing.assert_allclose(ex["device_roll_pitch_yaw_deg"], m["euler"], atol=1e-7)
    # frame= overrides the check: told NWU, the ENU quaternions are turned by +90° of yaw
    ex = load(p, frame="NWU")[0].truth.extra
    assert "frame= given" in ex["device_orientation_check"]["result"]
    turn = Rotation.from_euler("z", 90, degrees=True) * m["rot"]
    assert angle_deg(ex["device_quat_wxyz"], turn).max() < 1e-5


def test_rotation_matrix_and_a_conjugated_quaternion(tmp_path: Path):
    p = tmp_path / "mt.txt"
    m = mt_manager(p, orientation="mat", frame="NWU")
    ex = load(p)[0].truth.extra
    assert ex["device_orientation_check"]["source"] == "Mat[r][c] columns"
    assert "q is sensor → NWU" in ex["device_orientation_check"]["result"]
    assert angle_deg(ex["device_quat_wxyz"], m["rot"]).max() < 1e-5
    # quaternions written the other way round (G → sensor): the data say so
    mt_manager(p)
    lines = p.read_text().splitlines()
    for k in range(6, len(lines)):
        f = lines[k].split("\t")
        f[12:15] = [str(-float(v)) for v in f[12:15]]
        lines[k] = "\t".join(f)
    p.write_text("\n".join(lines) + "\n")
    ex = load(p)[0].truth.extra
    assert "q conjugated" in ex["device_orientation_check"]["result"]
    assert angle_deg(ex["device_quat_wxyz"], m["rot"]).max() < 1e-5


def test_sample_time_fine_wraps_at_2_32_and_after_one_day(tmp_path: Path):
    for wrap in (2**32, 864_000_000):
        p = tmp_path / f"wrap{wrap}.txt"
        m = mt_manager(p, stf0=wrap - 100 * 137)  # wraps after 137 samples
        if wrap != 2**32:  # the MTi 10/100-series counter never exceeds one day of ticks
            text = p.read_text().splitlines()
            fixed = [ln if not ln[:1].isdigit() else ln.replace(
                ln.split("\t")[1], str(int(ln.split("\t")[1]) % wrap), 1) for ln in text]
            p.write_text("\n".join(fixed) + "\n")
        rec, _ = load(p)
        assert np.array_equal(rec.t, m["t"]), wrap
        assert rec.meta["sample_time_fine_wraps"] == 1


def test_missing_packet_is_reported_with_its_place(tmp_path: Path):
    p = tmp_path / "mt.txt"
    m = mt_manager(p, pc0=65_436, drop=(150, 151))  # the 16-bit counter wraps at sample 100
    rec, warned = load(p)
    gap = [w for w in warned if "PacketCounter skips" in w]
    assert len(gap) == 1 and "2 packet(s) in 1 gap(s)" in gap[0]
    assert "after packet 49 at line 156" in gap[0]  # the file's value, not the unwrapped one
    assert len(rec) == 298 and rec.t[150] - rec.t[149] == pytest.approx(3 / FS)
    np.testing.assert_allclose(rec.t, np.delete(m["t"], [150, 151]), atol=1e-12)
    assert rec.meta["repairs"] and any("PacketCounter" in r for r in rec.meta["repairs"])


def test_mtw_export_without_sample_time_fine_uses_the_counter(tmp_path: Path):
    p = tmp_path / "mtw.txt"
    m = mt_manager(p, stf=False, pc0=65_500, drop=(40,))
    rec, warned = load(p)
    assert "PacketCounter" in rec.meta["time_source"]
    np.testing.assert_allclose(rec.t, np.delete(m["t"], 40), atol=1e-12)
    assert any("skips 1 packet(s)" in w for w in warned)
    # without an update rate the times cannot be made: say so, or take rate=
    mt_manager(p, stf=False, comments=["// Start Time: Unknown"])
    with pytest.raises(ReadError, match="pass rate="):
        sd.load(p)
    rec, _ = load(p, rate=50.0)
    np.testing.assert_allclose(rec.t, np.arange(300) / 50.0)
    mt_manager(p, stf=False)
    rec, warned = load(p, rate=50.0)
    assert any("the file states 100 Hz" in w for w in warned)
    mt_manager(p)
    with pytest.raises(ValueError, match="SampleTimeFine"):
        sd.load(p, rate=50.0)


def test_gyro_in_deg_s_from_the_header(tmp_path: Path):
    p = tmp_path / "mt.txt"
    m = mt_manager(p, gyr_deg=True, gyr_name_unit="deg/s")
    rec, _ = load(p)
    np.testing.assert_allclose(rec.gyr, m["gyr"], atol=1e-9)
    assert rec.meta["file_units"]["gyr"] == "deg/s"
    # a comment naming the unit
    comments = ["// Start Time: Unknown", f"// Update Rate: {FS:.1f}Hz",
                "// Rate of turn unit: deg/s"]
    mt_manager(p, gyr_deg=True, comments=comments)
    np.testing.assert_allclose(load(p)[0].gyr, m["gyr"], atol=1e-9)
    # a file that says nothing: gyr_unit= (default rad/s for MT Manager)
    mt_manager(p, gyr_deg=True)
    np.testing.assert_allclose(load(p, gyr_unit="deg/s")[0].gyr, m["gyr"], atol=1e-9)
    np.testing.assert_allclose(load(p, units={"gyr": "deg/s"})[0].gyr, m["gyr"], atol=1e-9)
    with pytest.raises(ValueError, match="only gyr"):
        sd.load(p, units={"acc": "g"})
    assert np.abs(load(p)[0].gyr - np.degrees(m["gyr"])).max() < 1e-9
    # the header's own unit wins over a contradicting option, with a warning
    mt_manager(p, gyr_deg=True, gyr_name_unit="deg/s")
    rec, warned = load(p, gyr_unit="rad/s")
    np.testing.assert_allclose(rec.gyr, m["gyr"], atol=1e-9)
    assert any("used that, not the rad/s" in w for w in warned)


@pytest.mark.parametrize("sep", ["\t", ";", ","])
def test_separators_read_alike(tmp_path: Path, sep: str):
    p = tmp_path / "mt.txt"
    m = mt_manager(p, sep=sep)
    rec, _ = load(p)
    assert rec.meta["export"] == "mt-manager"
    np.testing.assert_allclose(rec.acc, m["acc"], atol=1e-8)
    assert np.array_equal(rec.t, m["t"])


def test_gzip_compressed_export(tmp_path: Path):
    p = tmp_path / "mt.txt"
    m = mt_manager(p)
    gz = tmp_path / "mt.txt.gz"
    gz.write_bytes(gzip.compress(p.read_bytes()))
    rec, _ = load(gz)
    assert rec.meta["format"] == "xsens" and np.array_equal(rec.t, m["t"])


def test_decimal_comma_with_semicolons(tmp_path: Path):
    p = tmp_path / "mt.txt"
    m = mt_manager(p, sep=";", decimal_comma=True)
    rec, _ = load(p)
    assert rec.meta["decimal_comma"] is True
    np.testing.assert_allclose(rec.gyr, m["gyr"], atol=1e-8)


def test_comment_lines_kept_and_pressure_to_hpa(tmp_path: Path):
    p = tmp_path / "mt.txt"
    mt_manager(p, pressure=101_325.0)
    rec, _ = load(p)
    assert rec.meta["preamble"][1] == "// Update Rate: 100.0Hz"
    np.testing.assert_allclose(rec.pressure, 1013.25)
    assert rec.meta["file_units"]["pressure"] == "Pa"
    mt_manager(p, pressure=1013.25)  # the MTw manual's mBar
    rec, _ = load(p)
    np.testing.assert_allclose(rec.pressure, 1013.25)
    assert rec.meta["file_units"]["pressure"] == "hPa"


def test_magnetometer_in_ut_only_when_told(tmp_path: Path):
    p = tmp_path / "mt.txt"
    m = mt_manager(p)
    rec, warned = load(p, mag_field_ut=40.0)
    np.testing.assert_allclose(rec.mag, 40.0 * m["mag"], atol=1e-6)
    assert rec.meta["file_units"]["mag"] == "a.u." and rec.meta["mag_field_ut"] == 40.0
    assert not any("arbitrary units" in w for w in warned)
    with pytest.raises(ValueError, match="mag_field_ut"):
        sd.load(p, mag_field_ut=0.0)


def test_zero_accelerometer_rows_are_flagged(tmp_path: Path):
    p = tmp_path / "mt.txt"
    mt_manager(p)
    lines = p.read_text().splitlines()
    f = lines[6].split("\t")
    f[2:5] = ["0.000000", "0.000000", "0.000000"]
    lines[6] = "\t".join(f)
    p.write_text("\n".join(lines) + "\n")
    rec, warned = load(p)
    assert not rec.valid[0] and rec.valid[1:].all() and len(rec) == 300
    assert any("exactly 0, 0, 0" in w and "line 7" in w for w in warned)


def test_errors_name_the_place(tmp_path: Path):
    p = tmp_path / "mt.txt"
    mt_manager(p)
    lines = p.read_text().splitlines()
    f = lines[20].split("\t")
    f[3] = "abc"
    lines[20] = "\t".join(f)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReadError) as e:
        sd.load(p)
    assert str(p) in str(e.value) and "line 21" in str(e.value) and "Acc_Y" in str(e.value)
    # a DOT export holding only orientation and free acceleration cannot feed a filter
    q = tmp_path / "dot.csv"
    q.write_text("PacketCounter,SampleTimeFine,Quat_W,Quat_X,Quat_Y,Quat_Z,FreeAcc_X,FreeAcc_Y,"
                 "FreeAcc_Z,Status\n1,3343444552,0.41,-0.43,-0.56,-0.57,0.01,0.01,-0.04,0\n")
    with pytest.raises(ReadError, match="Acc_X/Y/Z.*Movella DOT in a measurement mode"):
        sd.load(q)
    for bad in ({"gyr_unit": "rpm"}, {"frame": "XYZ"}, {"export": "mtx"}, {"rate": -1}):
        with pytest.raises(ValueError):
            sd.load(p, **bad)


def test_other_formats_are_not_taken(tmp_path: Path):
    n = 50
    rng = np.random.default_rng(0)
    csv = write_csv({"t": np.arange(n) / 100.0, "gyr": rng.normal(size=(n, 3)),
                     "acc": rng.normal(size=(n, 3)) + [0, 0, 9.8]}, tmp_path / "sd.csv")
    assert not xsens.sniff(csv, csv.read_bytes())
    assert sd.load(csv).meta["format"] == "strapdown-csv"
    xio = tmp_path / "ngimu.csv"
    xio.write_text("Time (s),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),"
                   "Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)\n"
                   "0.0,0,0,0,0,0,1\n0.01,0,0,0,0,0,1\n")
    assert not xsens.sniff(xio, xio.read_bytes())
    c_code = tmp_path / "a.c"
    c_code.write_text("// a comment\nint Acc_X, Gyr_X;\n")
    assert not xsens.sniff(c_code, c_code.read_bytes())


# ------------------------------------------------------------------ Movella DOT


@pytest.mark.parametrize("preamble", [True, False])
def test_dot_csv_deg_s_and_microsecond_ticks(tmp_path: Path, preamble: bool):
    p = tmp_path / "left_foot_D4CA6EF17860_20210830.csv"
    m = dot_csv(p, preamble=preamble)
    rec, warned = load(p)
    assert rec.meta["format"] == "xsens" and rec.meta["export"] == "dot"
    assert rec.meta["sample_time_fine_hz"] == 1e6 and rec.meta["file_units"]["gyr"] == "deg/s"
    np.testing.assert_allclose(rec.t, m["t"], atol=1e-6)  # µs rounding of 1/60 s
    np.testing.assert_allclose(rec.gyr, m["gyr"], atol=1e-9)
    np.testing.assert_allclose(rec.acc, m["acc"], atol=1e-8)
    ex = rec.truth.extra
    assert angle_deg(ex["device_quat_wxyz"], m["rot"]).max() < 1e-5
    assert "FreeAcc_X" in rec.meta["extra_columns"]
    if preamble:
        assert rec.sensor == "Movella DOT left_foot" and rec.meta["sampling_rate_hz"] == 60.0
    assert [w for w in warned if "arbitrary units" not in w] == []


def test_dot_euler_variant_wrap_and_dropped_packet(tmp_path: Path):
    p = tmp_path / "dot.csv"
    m = dot_csv(p, euler=True, mag=False, stf0=2**32 - 1_000_000, drop=(100,))
    rec, warned = load(p)
    assert rec.meta["sample_time_fine_wraps"] == 1 and not rec.has_mag
    np.testing.assert_allclose(rec.t, np.delete(m["t"], 100), atol=1e-6)
    assert any("skips 1 packet(s)" in w and "after packet 99 " in w for w in warned)
    ex = rec.truth.extra
    assert "assumed the documented default ENU" in ex["device_orientation_check"]["result"]
    assert angle_deg(ex["device_quat_wxyz"], m["rot"][np.arange(240) != 100]).max() < 1e-5


def test_dot_delta_quantities_give_rate_and_specific_force(tmp_path: Path):
    """A "high fidelity" export (dq, dv over each 1/60 s output interval): gyr =
    rotvec(dq)/dt, acc = dv/dt, the DOT manual's formula."""
    n, fs = 120, 60.0
    m = motion(n, fs)
    dq = Rotation.from_rotvec(np.tile(W / fs, (n, 1))).as_quat()[:, [3, 0, 1, 2]]
    dq[::2] *= -1.0  # the same rotation with w < 0
    dv = m["acc"] / fs
    p = tmp_path / "dot.csv"
    rows = [", ".join([str(i), str(1000 + round(i * 1e6 / fs)), *(f"{v:.12f}" for v in dq[i]),
                       *(f"{v:.12f}" for v in dv[i]), "0"]) for i in range(n)]
    p.write_text("sep=,\nOutputRate:,60Hz\n\nPacketCounter,SampleTimeFine,dq_W,dq_X,dq_Y,"
                 "dq_Z,dv[1],dv[2],dv[3],Status\n" + "\n".join(rows) + "\n")
    rec, warned = load(p)
    assert warned == [] and "rotvec(dq) / dt" in rec.meta["from_increments"]
    np.testing.assert_allclose(rec.gyr, m["gyr"], atol=1e-9)
    np.testing.assert_allclose(rec.acc, m["acc"], atol=1e-8)
    assert list(rec.meta["extra_columns"]) == ["Status"]
    # with Acc and Gyr in the file the increments are not used, and kept as extra columns
    rows = [r + f", {m['acc'][i][0]:.6f}, {m['acc'][i][1]:.6f}, {m['acc'][i][2]:.6f}, 0, 0, 0"
            for i, r in enumerate(rows)]
    p.write_text("PacketCounter,SampleTimeFine,dq_W,dq_X,dq_Y,dq_Z,dv[1],dv[2],dv[3],Status,"
                 "Acc_X,Acc_Y,Acc_Z,Gyr_X,Gyr_Y,Gyr_Z\n" + "\n".join(rows) + "\n")
    rec, _ = load(p)
    assert "from_increments" not in rec.meta and np.abs(rec.gyr).max() == 0.0
    assert list(rec.meta["extra_columns"])[:2] == ["dq_W", "dq_X"]
    np.testing.assert_allclose(rec.meta["extra_columns"]["dv[1]"], dv[:, 0], atol=1e-12)


def test_a_dot_file_with_mt_manager_ticks_is_caught(tmp_path: Path):
    """The tick rate is checked against the stated rate: a DOT file forced as MT Manager
    (10 kHz) keeps the DOT's µs ticks, with a warning."""
    p = tmp_path / "dot.csv"
    m = dot_csv(p)
    rec, warned = load(p, export="mt-manager")
    np.testing.assert_allclose(rec.t, m["t"], atol=1e-6)
    assert any("1e+06 ticks/s" in w for w in warned)


# ------------------------------------------------------------------ end to end


def test_mekf_on_an_xsens_file_gives_the_inclination(tmp_path: Path):
    """The MEKF on a 20 s MT Manager file (a.u. magnetometer as Xsens writes it; gyro noise
    0.005 rad/s and a 0.005 rad/s bias, acc noise 0.05 m/s², mag noise 1 %) follows the
    closed-form motion: inclination error below 1° after 2 s, total below 3°."""
    p = tmp_path / "mt.txt"
    m = mt_manager(p, n=2000, noise_seed=7)
    rec, _ = load(p)
    ori = sd.estimate_orientation(rec, method="mekf")
    est = Rotation.from_quat(ori.quat_wxyz[:, [1, 2, 3, 0]])
    up_est = est.inv().apply([0, 0, 1])
    up_true = m["rot"].inv().apply([0, 0, 1])
    incl = np.degrees(np.arccos(np.clip(np.sum(up_est * up_true, axis=1), -1, 1)))
    total = np.degrees((est * m["rot"].inv()).magnitude())
    assert incl[200:].max() < 1.0, incl[200:].max()
    assert total[200:].max() < 3.0, total[200:].max()
