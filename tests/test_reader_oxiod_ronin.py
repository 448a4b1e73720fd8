"""OxIOD (syn/imuN.csv + viN.csv) and RoNIN (data.hdf5 + info.json) readers on synthetic files
written from a known motion: a rate about a known axis, gravity and a straight translation,
checked against scipy's Rotation (independent of strapdown's own rotation code)."""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.io import ReadError, RepairWarning

G0 = 9.80665
B_WORLD = np.array([0.0, 19.6, -44.7])  # µT, z up (the Earth's field points down)
AXIS = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])


def motion(n: int, rate: float, *, w: float = 0.6, axis=AXIS, wobble: bool = False,
           v=(0.8, 0.3, 0.0), r0=None):
    """Device → world rotations, body rates (rad/s), positions (m) and specific force
    (m/s², device frame) at ``n`` samples of ``rate`` Hz; the body rate is ``w`` about
    ``axis`` (``wobble``: plus a second axis varying in time), the translation straight at
    constant velocity ``v`` m/s (so the specific force is gravity only)."""
    t = np.arange(n) / rate
    rates = np.tile(w * np.asarray(axis, float), (n, 1))
    if wobble:
        rates[:, 0] += 0.8 * np.sin(2 * np.pi * 0.3 * t)
        rates[:, 1] += 0.6 * np.cos(2 * np.pi * 0.2 * t)
    r = [r0 or Rotation.from_euler("xyz", [0.4, -0.25, 1.0])]
    for k in range(n - 1):
        r.append(r[-1] * Rotation.from_rotvec(0.5 * (rates[k] + rates[k + 1]) / rate))
    rot = Rotation.concatenate(r)
    pos = np.array([1.0, -2.0, 1.2]) + t[:, None] * np.asarray(v)
    f = rot.inv().apply([0.0, 0.0, G0])
    return t, rot, rates, pos, f


# ------------------------------------------------------------------ OxIOD files

def oxiod_rows(rot: Rotation, rates: np.ndarray, *, cm_yaw: float = 0.7) -> list[list[float]]:
    """imuN.csv rows in CoreMotion's terms: attitude in a z-up frame turned ``cm_yaw`` rad
    from the Vicon frame (ZXY: yaw, pitch about x, roll about y), gravity (flat: z = −1 g),
    zero user acceleration, the field in µT."""
    cm = Rotation.from_euler("z", cm_yaw) * rot
    yaw, pitch, roll = cm.as_euler("ZXY").T
    grav = rot.inv().apply([0.0, 0.0, -1.0])
    mag = rot.inv().apply(B_WORLD)
    out = []
    for i in range(len(rates)):
        out.append([1.4955e11, roll[i], pitch[i], yaw[i], *rates[i], *grav[i], 0.0, 0.0, 0.0,
                    *mag[i]])
    return out


def _fmt(v: float) -> str:
    return "nan" if not np.isfinite(v) else f"{v:.6g}"


def oxiod_text(rows: list[list[float]]) -> str:
    return "".join(",".join(_fmt(v) for v in r) + "\n" for r in rows)


def vi_text(rot: Rotation, pos: np.ndarray, *, header0: int = 55308,
            conjugate: bool = True) -> str:
    """viN.csv rows: Time, Header, translation, rotation x, y, z, w — the rotation as the
    published files have it (the conjugate of device → room, see oxiod's docstring) unless
    ``conjugate`` is False."""
    q = (rot.inv() if conjugate else rot).as_quat()  # x, y, z, w
    return "".join(f"1.4955e+11,{header0 + i},{','.join(_fmt(v) for v in (*pos[i], *q[i]))}\n"
                   for i in range(len(pos)))


def oxiod_files(folder: Path, n: int = 400, *, seq: int = 1, vi: bool = True,
                conjugate: bool = True, **kw) -> tuple[Path, dict]:
    t, rot, rates, pos, f = motion(n, 100.0, **kw)
    syn = folder / "syn"
    syn.mkdir(parents=True, exist_ok=True)
    p = syn / f"imu{seq}.csv"
    p.write_text(oxiod_text(oxiod_rows(rot, rates)))
    if vi:
        (syn / f"vi{seq}.csv").write_text(vi_text(rot, pos, conjugate=conjugate))
    return p, {"t": t, "rot": rot, "rates": rates, "pos": pos, "f": f}


def _load(p, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RepairWarning)
        return sd.load(p, **kw)


def _same_rotation(q_wxyz: np.ndarray, rot: Rotation) -> float:
    """Largest angle (°) between strapdown quaternions and scipy rotations."""
    mine = Rotation.from_quat(np.asarray(q_wxyz)[:, [1, 2, 3, 0]])
    return float(np.degrees((mine.inv() * rot).magnitude()).max())


def test_oxiod_units_signs_and_truth(tmp_path):
    p, m = oxiod_files(tmp_path, 400)
    rec = _load(p)
    assert rec.meta["format"] == "oxiod"
    np.testing.assert_allclose(rec.t, np.arange(400) / 100.0)
    np.testing.assert_allclose(rec.gyr, m["rates"], atol=1e-5)
    np.testing.assert_allclose(rec.acc, m["f"], atol=1e-4 * G0)
    np.testing.assert_allclose(rec.mag, m["rot"].inv().apply(B_WORLD), atol=1e-3)
    tr = rec.truth
    assert tr.pos_frame.startswith("oxiod-vicon") and tr.heading_known is False
    np.testing.assert_allclose(tr.pos, m["pos"], atol=1e-4)  # row i at sample i
    assert tr.pos_valid.all()
    # the file's conjugated rotation is recognised and turned back: phone → room
    assert rec.meta["truth_checks"]["vicon_quat"] == "conjugate"
    assert _same_rotation(tr.quat_wxyz, m["rot"]) < 0.01
    # CoreMotion's attitude: phone → a frame turned 0.7 rad about z from the room
    cm = Rotation.from_euler("z", 0.7) * m["rot"]
    assert _same_rotation(tr.extra["phone_quat_zup_wxyz"], cm) < 0.01
    assert rec.meta["phone_attitude_check_deg"] < 0.01
    assert "phone_quat_wxyz" not in tr.extra  # not ENU


def test_oxiod_flat_at_rest_reads_plus_g_up(tmp_path):
    p, _ = oxiod_files(tmp_path, 100, w=0.0, v=(0.0, 0.0, 0.0), r0=Rotation.identity(),
                       vi=False)
    rec = sd.load(p)
    np.testing.assert_allclose(rec.acc, np.tile([0.0, 0.0, G0], (100, 1)), atol=1e-5)
    assert rec.truth.pos is None and rec.truth.quat_wxyz is None
    assert any("no Vicon file beside it" in s for s in rec.meta["notes"])


def test_oxiod_quaternion_as_written_and_rate_option(tmp_path):
    p, m = oxiod_files(tmp_path, 300, conjugate=False)
    rec = _load(p, rate=50.0)
    assert rec.meta["truth_checks"]["vicon_quat"] == "as written"
    assert _same_rotation(rec.truth.quat_wxyz, m["rot"]) < 0.01
    assert rec.t[-1] == pytest.approx(299 / 50.0)


def test_oxiod_marker_frame_not_the_phone_is_kept_out_of_truth(tmp_path):
    # rotate the Vicon body 30° about the phone's x: gravity tilt and gyro check both see it
    p, m = oxiod_files(tmp_path, 1500, wobble=True)
    off = m["rot"] * Rotation.from_euler("x", 30, degrees=True)
    (p.parent / "vi1.csv").write_text(vi_text(off, m["pos"]))
    with pytest.warns(RepairWarning, match="kept in truth.extra"):
        rec = sd.load(p)
    assert rec.truth.quat_wxyz is None
    assert rec.truth.pos is not None and "vicon_quat_file_wxyz" in rec.truth.extra


def test_oxiod_wobble_passes_the_gyro_check(tmp_path):
    p, m = oxiod_files(tmp_path, 1500, wobble=True)
    rec = _load(p)
    assert rec.meta["truth_checks"]["body_frame_deg"] < 1.0
    assert _same_rotation(rec.truth.quat_wxyz, m["rot"]) < 0.01


def test_oxiod_missing_values_truncation_and_errors(tmp_path):
    p, m = oxiod_files(tmp_path, 200)
    lines = p.read_text().splitlines()
    f = lines[10].split(",")
    f[5] = ""  # an empty field
    lines[10] = ",".join(f)
    f = lines[20].split(",")
    f[8] = "nan"
    lines[20] = ",".join(f)
    text = "\n".join(lines) + "\n"
    p.write_text(text[: len(text) - 40])  # cut inside the last line
    with pytest.warns(RepairWarning) as w:
        rec = sd.load(p)
    msgs = " ".join(str(x.message) for x in w)
    assert "empty fields read as NaN" in msgs and "last line 200" in msgs
    assert len(rec) == 199
    assert not rec.valid[10] and not rec.valid[20] and rec.valid.sum() == 197
    # the Vicon file has one row more: noted, truth on the 199 samples
    assert "200 Vicon rows for 199 IMU rows" in " ".join(rec.meta["repairs"])
    assert rec.truth.pos_valid.all()
    lines[30] = lines[30].replace(",", ",abc,", 1).replace(",abc,", ",x", 1)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReadError) as e:
        sd.load(p, format="oxiod")
    assert str(p) in str(e.value) and "line 31" in str(e.value)


def test_oxiod_shorter_vicon_file_and_damage(tmp_path):
    p, m = oxiod_files(tmp_path, 200)
    vi = p.parent / "vi1.csv"
    vlines = vi.read_text().splitlines()
    vi.write_text("\n".join(vlines[:150]) + "\n")
    with pytest.warns(RepairWarning, match="150 Vicon rows for 200 IMU rows"):
        rec = sd.load(p)
    assert rec.truth.pos_valid[:150].all() and not rec.truth.pos_valid[150:].any()
    assert np.isnan(rec.truth.pos[150:]).all()
    vlines[7] = vlines[7].replace("55315", "55315;")
    vi.write_text("\n".join(vlines) + "\n")
    with pytest.raises(ReadError) as e:
        sd.load(p)
    assert str(vi) in str(e.value) and "line 8" in str(e.value)


def test_oxiod_sniffer_is_specific(tmp_path):
    from strapdown.io import oxiod

    p, _ = oxiod_files(tmp_path, 30)
    head = p.read_bytes()
    assert oxiod.sniff(p, head)
    other = tmp_path / "renamed.csv"
    other.write_bytes(head)
    assert oxiod.sniff(other, head)  # 10 good rows: taken whatever the name
    assert not oxiod.sniff(p, head.replace(b",", b";"))
    # 16 numbers without a unit gravity vector in columns 8-10 are not OxIOD
    rows = np.random.default_rng(1).normal(0, 5, (20, 16))
    odd = "".join(",".join(f"{v:.4f}" for v in r) + "\n" for r in rows).encode()
    assert not oxiod.sniff(p, odd)
    vi = (p.parent / "vi1.csv")
    assert not oxiod.sniff(vi, vi.read_bytes())


def test_oxiod_mekf_inclination(tmp_path):
    p, m = oxiod_files(tmp_path, 2000, wobble=True)
    rec = _load(p)
    ori = sd.estimate_orientation(rec, method="mekf")
    est = Rotation.from_quat(ori.quat_wxyz[:, [1, 2, 3, 0]])
    # gravity's direction in the sensor frame: estimate vs the scipy motion
    z_est = est.inv().apply([0.0, 0.0, 1.0])
    z_true = m["rot"].inv().apply([0.0, 0.0, 1.0])
    err = np.degrees(np.arccos(np.clip(np.sum(z_est * z_true, axis=1), -1, 1)))
    assert np.sqrt(np.mean(err[200:] ** 2)) < 1.0


def test_oxiod_evaluate_straight_track(tmp_path):
    p, m = oxiod_files(tmp_path, 1000)
    rec = _load(p)
    t = rec.t
    # the straight walk seen in another frame: turned 40° about z and shifted
    est = Rotation.from_euler("z", 40, degrees=True).apply(m["pos"]) + [3.0, -1.0, 0.5]
    ev = sd.evaluate((t, est), rec, align="se3")
    assert ev.ate["rmse"] < 1e-3
    assert ev.distance == pytest.approx(np.linalg.norm([0.8, 0.3]) * t[-1], rel=1e-3)
    # 10 % too long a stride: after a start alignment, the end is off by 10 % of the walk
    est2 = m["pos"][0] + 1.1 * (m["pos"] - m["pos"][0])
    ev2 = sd.evaluate((t, est2), rec, align="none")
    assert ev2.final_error == pytest.approx(0.1 * ev.distance, rel=1e-3)


# ------------------------------------------------------------------ RoNIN files

def ronin_arrays(n: int = 1000, rate: float = 200.0, **kw) -> dict:
    t, rot, rates, pos, f = motion(n, rate, **kw)
    q = rot.as_quat()[:, [3, 0, 1, 2]]  # device → world, w first as RoNIN stores it
    # game_rv: a world turned 1 rad about z; the Tango phone: another body, 0.3 m away
    game = (Rotation.from_euler("z", 1.0) * rot).as_quat()[:, [3, 0, 1, 2]]
    tango = (rot * Rotation.from_euler("y", 50, degrees=True)).as_quat()[:, [3, 0, 1, 2]]
    grav = rot.inv().apply([0.0, 0.0, G0])
    return {
        "synced/time": 12.5 + t, "synced/gyro": rates, "synced/gyro_uncalib": rates + 0.01,
        "synced/acce": f, "synced/linacce": f - grav, "synced/grav": grav,
        "synced/magnet": rot.inv().apply(B_WORLD), "synced/game_rv": game, "synced/rv": q,
        "pose/tango_pos": pos + [0.3, 0.0, 0.0], "pose/tango_ori": tango,
        "pose/ekf_ori": q, "_rot": rot, "_pos": pos + [0.3, 0.0, 0.0],
    }


def ronin_bytes(d: dict) -> bytes:
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        for k, v in d.items():
            if not k.startswith("_"):
                f[k] = v
        f.create_group("raw/imu")
    return buf.getvalue()


RONIN_INFO = {"device": "asus4", "start_frame": 100, "imu_acce_bias": [0.0, 0.0, 0.0],
              "imu_acce_scale": [1.0, 1.0, 1.0], "imu_init_gyro_bias": [0.01, 0.01, 0.01]}


def ronin_folder(folder: Path, d: dict | None = None, info: dict | None = RONIN_INFO) -> Path:
    seq = folder / "a000_1"
    seq.mkdir(parents=True, exist_ok=True)
    (seq / "data.hdf5").write_bytes(ronin_bytes(d if d is not None else ronin_arrays()))
    if info is not None:
        (seq / "info.json").write_text(json.dumps(info))
    return seq / "data.hdf5"


def test_ronin_units_truth_and_phone_estimates(tmp_path):
    d = ronin_arrays()
    p = ronin_folder(tmp_path, d)
    rec = _load(p)
    assert rec.meta["format"] == "ronin" and rec.sensor == "RoNIN asus4"
    np.testing.assert_allclose(rec.t, d["synced/time"])
    np.testing.assert_allclose(rec.acc, d["_rot"].inv().apply([0, 0, G0]), atol=1e-9)
    np.testing.assert_allclose(rec.gyr, d["synced/gyro"])
    tr = rec.truth
    assert tr.pos_frame.startswith("ronin-tango") and tr.heading_known is False
    np.testing.assert_allclose(tr.pos, d["_pos"])
    assert tr.quat_wxyz is None  # the Tango phone is another body
    assert tr.movement.sum() == 900 and not tr.movement[:100].any()
    assert _same_rotation(tr.extra["phone_quat_wxyz"], d["_rot"]) < 1e-6
    game = Rotation.from_euler("z", 1.0) * d["_rot"]
    assert _same_rotation(tr.extra["phone_game_quat_wxyz"], game) < 1e-6
    chk = rec.meta["phone_orientation_check"]
    assert chk["rv"]["tilt_deg"] < 0.01 and chk["rv"]["conjugate_tilt_deg"] > 5
    assert rec.meta["start_frame"] == 100 and rec.meta["info"]["device"] == "asus4"
    un = _load(p, gyro="uncalibrated")
    np.testing.assert_allclose(un.gyr, d["synced/gyro"] + 0.01)


def test_ronin_at_rest_reads_plus_g_up_and_no_pose(tmp_path):
    d = ronin_arrays(200, w=0.0, v=(0, 0, 0), r0=Rotation.identity())
    for k in ("pose/tango_pos", "pose/tango_ori", "pose/ekf_ori"):
        d.pop(k)
    p = ronin_folder(tmp_path, d, info=None)
    rec = _load(p)
    np.testing.assert_allclose(rec.acc, np.tile([0, 0, G0], (200, 1)), atol=1e-9)
    assert rec.truth.pos is None
    assert any("no pose/tango_pos" in s for s in rec.meta["notes"])


def test_ronin_nan_rows_time_repairs_and_errors(tmp_path):
    d = ronin_arrays(400)
    d["synced/acce"][5] = np.nan
    d["pose/tango_pos"][7] = np.nan
    d["synced/time"][20] = d["synced/time"][19]  # a repeated stamp
    p = ronin_folder(tmp_path, d)
    with pytest.warns(RepairWarning) as w:
        rec = sd.load(p)
    msgs = " ".join(str(x.message) for x in w)
    assert "NaN/Inf" in msgs and "repeat an earlier timestamp" in msgs
    assert len(rec) == 399 and not rec.valid[5]
    assert not rec.truth.pos_valid[7] and rec.truth.pos_valid.sum() == 398
    np.testing.assert_allclose(rec.truth.pos[20], d["pose/tango_pos"][21])  # follows time

    d2 = ronin_arrays(100)
    d2["synced/acce"] = d2["synced/acce"][:, :2]
    p2 = ronin_folder(tmp_path / "b", d2)
    with pytest.raises(ReadError, match=r"synced/acce.*shape \(100, 2\)") as e:
        sd.load(p2)
    assert str(p2) in str(e.value)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(ReadError) as e:
        sd.load(p, format="ronin")
    assert str(p) in str(e.value)


def test_ronin_sniffer_takes_only_ronin_hdf5(tmp_path):
    from strapdown.io import ronin

    p = ronin_folder(tmp_path)
    assert ronin.sniff(p, p.read_bytes()[:4096])
    q = tmp_path / "other.hdf5"
    with h5py.File(q, "w") as f:
        f["imu_acc"] = np.zeros((10, 3))
        f["synced_time"] = np.zeros(10)
    assert not ronin.sniff(q, q.read_bytes()[:4096])
    assert not ronin.sniff(p, b"not hdf5 at all")


def test_ronin_mekf_inclination_and_evaluate(tmp_path):
    d = ronin_arrays(3000, wobble=True)
    rec = _load(ronin_folder(tmp_path, d))
    ori = sd.estimate_orientation(rec, method="mekf")
    est = Rotation.from_quat(ori.quat_wxyz[:, [1, 2, 3, 0]])
    z_est = est.inv().apply([0.0, 0.0, 1.0])
    z_true = d["_rot"].inv().apply([0.0, 0.0, 1.0])
    err = np.degrees(np.arccos(np.clip(np.sum(z_est * z_true, axis=1), -1, 1)))
    assert np.sqrt(np.mean(err[400:] ** 2)) < 1.0
    est_pos = Rotation.from_euler("z", -25, degrees=True).apply(d["_pos"]) + [5.0, 2.0, 0.0]
    ev = sd.evaluate((rec.t, est_pos), rec, align="se3")
    assert ev.ate["rmse"] < 1e-6


def test_position_checks_warn_for_a_static_or_y_up_reference(tmp_path):
    p, m = oxiod_files(tmp_path / "still", 300, v=(0.0, 0.0, 0.0))
    with pytest.warns(RepairWarning, match="span only 0 m"):
        rec = sd.load(p)
    assert rec.meta["truth_checks"]["extent_m"] == 0.0
    d = ronin_arrays(1000, v=(0.9, 0.0, 0.0))
    d["pose/tango_pos"] = d["pose/tango_pos"][:, [0, 2, 1]] + np.outer(
        np.arange(1000) / 200.0, [0.0, 0.0, 0.7])  # y up: the walk also climbs along "z"
    with pytest.warns(RepairWarning, match="may not be z up"):
        rec = sd.load(ronin_folder(tmp_path / "yup", d))
    c = rec.meta["truth_checks"]
    assert c["z_range_m"] == pytest.approx(0.7 * 999 / 200, rel=1e-6)
    assert c["horizontal_extent_m"] == pytest.approx(0.9 * 999 / 200, rel=1e-6)
