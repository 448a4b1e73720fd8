"""Oxford Inertial Odometry Dataset (OxIOD; Chen, Zhao, Lu, Wang, Markham, Trigoni 2018/2020).

Each sequence folder (``handheld/data1``, ``pocket/data2``, ``multi users/user2`` …) has a
``raw/`` and a ``syn/`` sub-folder; ``syn/`` holds, per sequence N, the phone's readings and
the Vicon poses **synchronised row by row** (row i of one file is row i of the other)::

    syn/imuN.csv   no header, 16 comma-separated columns, 100 Hz
        Time, attitude_roll(radians), attitude_pitch(radians), attitude_yaw(radians),
        rotation_rate_x/y/z(radians/s), gravity_x/y/z(G), user_acc_x/y/z(G),
        magnetic_field_x/y/z(microteslas)
        1.4955e+11,0.080248,0.51053,-0.64971,-0.3585,…,0.06994,-0.48864,-0.86968,…,-41.557
    syn/viN.csv    no header, 9 columns: Time, Header, translation.x/y/z, rotation.x/y/z/w
        1.4955e+11,55308,-1.129,1.6538,1.2116,-0.23916,-0.062392,-0.0014843,0.96897

The readings are an iPhone's CoreMotion ``CMDeviceMotion`` in the device frame (x right,
y up along the screen, z out of the screen): rotation rate in rad/s, ``gravity`` and
``userAcceleration`` in g with CoreMotion's sign (a phone lying flat reads gravity
(0, 0, −1)), the magnetic field in µT. strapdown's specific force (+g up at rest) is therefore
``acc = −(gravity + user_acc) · g₀`` (g₀ = 9.80665 m/s²); rate and field are used as written
(CMDeviceMotion's rotation rate has its bias removed by CoreMotion, its field is the calibrated
one: ``meta["gyr_calibrated"]`` True).

Time: ``t = row / rate`` s (``rate=`` Hz, default the dataset's 100 Hz). The files' ``Time``
column is not a usable clock: the syn files print it with 5 significant digits (``1.4955e+11``
on every row of a recording), and the dataset's documentation calls the syn data
"synchronised … but without high precise timestep" (the raw/ files keep precise times but are
not synchronised). Its unit is not documented; its first/last value and number of distinct
values are kept in ``meta["file_time_column"]``.

Ground truth: ``viN.csv`` beside ``imuN.csv`` (same N; ``.gz`` too; ``truth=path`` names it,
``truth=False`` skips it) gives ``truth.pos`` (N, 3) m, row i at sample i, in the Vicon room
frame :data:`FRAME` (z up, heading arbitrary: ``Truth.heading_known`` False); ``Header``
(Vicon frame counter) and the poses as read are kept in ``truth.extra``. Checks on the positions
(``meta["truth_checks"]``: ``extent_m``, ``horizontal_extent_m``, ``z_range_m``) warn when
they span less than :data:`STATIC_EXTENT_M` or vary along z half as much as horizontally.
The Vicon ``rotation`` (x, y, z, w) is the orientation of the markers' object, whose
relation to the phone axes is not documented, so it becomes ``truth.quat_wxyz`` only when the
data establish it: of the quaternion as written and its
conjugate, the one that turns the mean specific force closest to +z is taken if that tilt is
below :data:`TILT_MAX_DEG` and the rotation best mapping its angular rate onto the gyroscope's
(Kabsch) is below :data:`BODY_MAX_DEG` (figures in ``meta["truth_checks"]``); otherwise it is
kept only as ``truth.extra["vicon_quat_file_wxyz"]`` with the reason in the notes. On a public
handheld file (handheld/data1/syn/imu2.csv / vi2.csv, first and last rows) the quaternion as
written puts the phone's measured up 58° and 46° off vertical, its conjugate 3.3° and 3.6°,
and with the conjugate the Earth's field turned into the Vicon frame keeps its direction
(vertical −38.6 / −39.4 µT, horizontal heading 97° / 112°) while the quaternion as written
moves it by 44°: the rotation as written maps the room into the phone, and the room frame is
z up (the field's downward vertical component is negative, inclination 67°, Oxford's is 66°).

The phone's own orientation (CoreMotion ``attitude``, **the phone's estimate, not truth**):
``truth.extra["phone_quat_zup_wxyz"]`` device → CoreMotion's reference frame (z vertical, x
not north: ``XArbitraryZVertical``, heading arbitrary), composed as
``R = Rz(yaw) · Rx(pitch) · Ry(roll)`` — the convention that reproduces the files' gravity
columns from the attitude (checked per file: ``meta["phone_attitude_check_deg"]``, a warning
above 2°); the angles as read are in ``"phone_attitude_rpy_rad"``. In that frame CoreMotion
sets the heading from the device's initial orientation and does not hold it to north: on the
public file above its heading relative to the Vicon frame changes by 175° between the first and
the last row (relative to the Earth's field by 145°).

Sources checked (``search`` tool): the column lists in the OxIOD loaders of the ``ahrs``
package (``ahrs/utils/io.py`` ``load_OxIOD``: imu columns [0] Time … [15]
magnetic_field_z(microteslas), vicon [0] Time, [1] Header, [2–4] translation, [5–8] rotation
x, y, z, w) and of the OxIOD write-up at armanasq.github.io (same columns; the raw/syn
remark; 100 Hz); published rows of ``syn/imu2.csv`` and ``syn/vi2.csv`` in
jpsml/6-DOF-Inertial-Odometry (values above), whose ``dataset.py`` pairs row i of the two files
and uses columns 4–6 and 10–12; TinyOdom-style loaders (pairing rows, ``ffill`` of missing
values, 100 Hz); the OxIOD paper (arXiv 1809.07491); Apple's CoreMotion documentation
(CMDeviceMotion: the accelerometer measures gravity + user acceleration; ``rotationRate``
"bias has been removed by Core Motion algorithms"; ``magneticField`` calibrated, "minus device
bias"; CMAttitudeReferenceFrame ``xArbitraryZVertical``: z vertical, x arbitrary, set from the
initial orientation). Not confirmed: the Time column's unit; the reference frame CoreMotion
was started with (``XArbitraryZVertical`` inferred: the field is not along its x, and its
heading drifts); that the files log CMDeviceMotion rather than raw sensors (the columns are
CMDeviceMotion's properties, one for one); the Nexus 5
files of "multi devices" (an Android phone; one public loader treats their gravity columns
differently): they are read with the same layout, and a gravity-column magnitude far from 1 g
is warned about.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path

import numpy as np

from ..recording import Recording, Truth
from ..rotations import quat_conj, quat_from_rotvec, quat_multiply, quat_rotate, quat_to_rotvec
from ._clean import RepairWarning, ends_line
from ._common import G0, ReadError, check_plausible, clean, decode_text, parse_table, read_bytes
from .euroc import _kabsch_angle_deg

__all__ = ["DESCRIPTION", "FORMAT", "FRAME", "RATE_HZ", "read", "sniff"]

FORMAT = "oxiod"
DESCRIPTION = ("OxIOD syn/imuN.csv (no header, 16 columns: CoreMotion attitude rad, rate "
               "rad/s, gravity + user acceleration g, field µT; 100 Hz) with syn/viN.csv "
               "(Vicon) beside it")
#: The dataset's sample rate, Hz.
RATE_HZ = 100.0
#: What ``truth.pos_frame`` says about the Vicon frame.
FRAME = "oxiod-vicon: the Vicon room frame, z up, heading arbitrary (not ENU)"
IMU_COLUMNS = ("Time", "attitude_roll", "attitude_pitch", "attitude_yaw", "rotation_rate_x",
               "rotation_rate_y", "rotation_rate_z", "gravity_x", "gravity_y", "gravity_z",
               "user_acc_x", "user_acc_y", "user_acc_z", "magnetic_field_x",
               "magnetic_field_y", "magnetic_field_z")
VI_COLUMNS = ("Time", "Header", "translation.x", "translation.y", "translation.z",
              "rotation.x", "rotation.y", "rotation.z", "rotation.w")
#: The Vicon orientation is taken as truth only below these angles (°).
TILT_MAX_DEG = 10.0
BODY_MAX_DEG = 10.0
#: Positions spanning less than this (m) are reported as not moving.
STATIC_EXTENT_M = 0.05
#: Quaternions off unit norm by more than this are normalised (with a warning).
NORM_TOL = 1e-3
_ATTITUDE_WARN_DEG = 2.0
_RATE_MIN = 0.3  # rad/s: Vicon rates used in the body-frame check
_RATE_COUNT = 30
_IMU_NAME = re.compile(r"^imu(\d+)\.csv(\.gz)?$", re.IGNORECASE)


def _plausible_row(fields: list[str]) -> bool:
    try:
        v = [float(f) for f in fields]
    except ValueError:
        return False
    if not all(math.isfinite(x) for x in v):
        return False
    roll, pitch, yaw = v[1:4]
    g = math.sqrt(v[7] ** 2 + v[8] ** 2 + v[9] ** 2)
    return (abs(roll) <= 3.15 and abs(pitch) <= 1.58 and abs(yaw) <= 3.15
            and 0.8 <= g <= 1.2 and max(abs(x) for x in v[4:7]) < 60.0)


def sniff(path: Path, head: bytes) -> bool:
    """True for headerless rows of exactly 16 comma-separated numbers with CoreMotion's
    attitude ranges and a gravity vector of about 1 g in columns 8–10: at least 3 such rows
    (and 70 % of the first 10) for a file named ``imuN.csv``, 10 for any other name."""
    text = head.removeprefix(b"\xef\xbb\xbf").decode("latin-1")
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(head) >= 4096 and lines and not text.endswith(("\n", "\r")):
        lines = lines[:-1]  # the head may cut the last line
    rows = lines[:10]
    if not rows or rows[0].count(",") != 15:
        return False
    good = sum(1 for r in rows if r.count(",") == 15 and _plausible_row(r.split(",")))
    need = 3 if _IMU_NAME.match(Path(path).name) else 10
    return good >= need and good >= 0.7 * len(rows)


def _note(notes: list[str], msg: str) -> None:
    notes.append(msg)
    warnings.warn(msg, RepairWarning, stacklevel=3)


def _table(path: Path, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    text, _ = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    data, notes, lno = parse_table(lines, path=path, first_line=1, names=list(names),
                                   allow_empty=True, text_ends_line=ends_line(text))
    return data, lno, notes


def _axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    rv = np.zeros((len(angle), 3))
    rv[:, axis] = angle
    return quat_from_rotvec(rv)


def attitude_quat(rpy: np.ndarray) -> np.ndarray:
    """CoreMotion attitude ``(roll, pitch, yaw)`` rad (N, 3) as quaternions device → the
    attitude's reference frame, ``Rz(yaw) · Rx(pitch) · Ry(roll)`` (NaN rows stay NaN)."""
    out = np.full((len(rpy), 4), np.nan)
    ok = np.isfinite(rpy).all(axis=1)
    if ok.any():
        r = rpy[ok]
        out[ok] = quat_multiply(quat_multiply(_axis_quat(2, r[:, 2]), _axis_quat(0, r[:, 1])),
                                _axis_quat(1, r[:, 0]))
    return out


def _tilt_deg(quat: np.ndarray, vec: np.ndarray, sel: np.ndarray) -> float | None:
    """Angle (°) between +z and the mean of ``vec`` turned by ``quat`` over ``sel``."""
    if sel.sum() < 10:
        return None
    m = quat_rotate(quat[sel], vec[sel]).mean(axis=0)
    return math.degrees(math.atan2(float(np.hypot(m[0], m[1])), float(m[2])))


def _body_frame_deg(quat: np.ndarray, ok: np.ndarray, gyr: np.ndarray, gyr_ok: np.ndarray,
                    rate: float) -> float | None:
    """Rotation (°) best mapping the rate from consecutive quaternions onto the gyroscope's
    (None: too little rotation about two axes)."""
    pair = ok[:-1] & ok[1:] & gyr_ok[:-1] & gyr_ok[1:]
    if pair.sum() < _RATE_COUNT:
        return None
    q0, q1 = quat[:-1][pair], quat[1:][pair]
    w_q = quat_to_rotvec(quat_multiply(quat_conj(q0), q1)) * rate
    w_g = 0.5 * (gyr[:-1][pair] + gyr[1:][pair])
    fast = np.linalg.norm(w_q, axis=1) > _RATE_MIN
    if fast.sum() < _RATE_COUNT:
        return None
    return _kabsch_angle_deg(w_q[fast], w_g[fast])


def position_checks(pos: np.ndarray, ok: np.ndarray, what: str, notes: list[str]
                    ) -> dict[str, object]:
    """``extent_m`` (largest range of one axis), ``horizontal_extent_m`` and ``z_range_m`` of
    reference positions (m) in a frame said to be z up; a warning, naming ``what``, when they
    barely move or vary along z as much as horizontally (a y-up frame, say)."""
    if not ok.any():
        return {}
    r = np.ptp(pos[ok], axis=0)
    out: dict[str, object] = {"extent_m": float(r.max()), "horizontal_extent_m": float(
        max(r[0], r[1])), "z_range_m": float(r[2])}
    if r.max() < STATIC_EXTENT_M:
        _note(notes, f"{what} span only {r.max():.3g} m: the walker did not move, or the "
                     f"tracking is broken")
    elif max(r[0], r[1]) > 1.0 and r[2] > 0.5 * max(r[0], r[1]):
        _note(notes, f"{what} range {r[2]:.3g} m along z and {max(r[0], r[1]):.3g} m "
                     f"horizontally: for a walk the frame may not be z up; values not changed")
    return out


def _vicon_path(path: Path) -> Path | None:
    m = _IMU_NAME.match(path.name)
    if not m:
        return None
    for name in (f"vi{m.group(1)}.csv", f"vi{m.group(1)}.csv.gz"):
        p = path.parent / name
        if p.is_file():
            return p
    return None


def _truth(vpath: Path, n: int, rate: float, acc: np.ndarray, gyr: np.ndarray,
           valid: np.ndarray, extra: dict, notes: list[str], facts: list[str],
           meta: dict) -> Truth:
    data, lno, vnotes = _table(vpath, VI_COLUMNS)
    notes += vnotes
    src = str(vpath)
    if len(data) == 0:
        raise ReadError("no complete Vicon rows (expected 'Time,Header,translation.x,y,z,"
                        "rotation.x,y,z,w')", path=vpath)
    m = len(data)
    if m != n:
        rest = (f"the last {n - m} samples have no truth" if m < n else
                f"the last {m - n} Vicon rows have no sample (kept in truth.extra)")
        _note(notes, f"{src}: {m} Vicon rows for {n} IMU rows (the syn files pair them row by "
                     f"row); {rest}")
    k = min(m, n)
    header = data[:, 1]
    steps = np.diff(header[np.isfinite(header)])
    if len(steps) and (steps != 1).any():
        first = int(lno[1 + int(np.argmax(steps != 1))])
        facts.append(f"{src}: the Vicon Header counter does not step by 1 at "
                     f"{int((steps != 1).sum())} rows (first at line {first})")
    pos_all = data[:, 2:5]
    q_file = data[:, [8, 5, 6, 7]]  # the file's x, y, z, w in strapdown's order
    with np.errstate(invalid="ignore", over="ignore"):
        norm = np.linalg.norm(q_file, axis=1)
    q_ok = np.isfinite(norm) & (norm > 0.5)
    if (np.isfinite(norm) & ~q_ok).any():
        i = int(np.argmax(np.isfinite(norm) & ~q_ok))
        _note(notes, f"{src}: {int((np.isfinite(norm) & ~q_ok).sum())} Vicon rotations are far "
                     f"from unit norm (first at line {int(lno[i])}, norm {norm[i]:.3g}); marked "
                     f"invalid")
    lost = ~np.isfinite(norm)
    if lost.any():
        i = int(np.argmax(lost))
        _note(notes, f"{src}: {int(lost.sum())} Vicon rotations are missing or not finite "
                     f"(first at line {int(lno[i])}); marked invalid")
    off = q_ok & (np.abs(norm - 1.0) > NORM_TOL)
    if off.any():
        i = int(np.argmax(off))
        _note(notes, f"{src}: {int(off.sum())} Vicon rotations are not unit (first at line "
                     f"{int(lno[i])}, norm {norm[i]:.6g}); normalised")
    q_unit = np.full_like(q_file, np.nan)
    q_unit[q_ok] = q_file[q_ok] / norm[q_ok, None]
    bad_p = ~np.isfinite(pos_all).all(axis=1)
    if bad_p.any():
        i = int(np.argmax(bad_p))
        _note(notes, f"{src}: {int(bad_p.sum())} Vicon positions are missing or not finite "
                     f"(first at line {int(lno[i])}); marked invalid")
    pos = np.full((n, 3), np.nan)
    pos_ok = np.zeros(n, dtype=bool)
    pos[:k] = pos_all[:k]
    pos_ok[:k] = ~bad_p[:k]
    pos[~pos_ok] = np.nan
    checks = position_checks(pos, pos_ok, f"{src}: the Vicon positions", notes)
    extra.update({"vicon_source": src, "vicon_header": header, "vicon_pos": pos_all,
                  "vicon_quat_file_wxyz": q_unit,
                  "vicon_time_column": data[:, 0]})
    qk = np.full((n, 4), np.nan)
    qk[:k] = q_unit[:k]
    okk = np.zeros(n, dtype=bool)
    okk[:k] = q_ok[:k]
    sel = okk & valid
    best = None
    for how, cand in (("as written", qk), ("conjugate", quat_conj(np.nan_to_num(qk)))):
        cand = np.where(okk[:, None], cand, np.nan)
        tilt = _tilt_deg(np.nan_to_num(cand), acc, sel)
        checks[f"gravity_tilt_deg_{how.replace(' ', '_')}"] = tilt
        if tilt is not None and (best is None or tilt < best[1]):
            best = (how, tilt, cand)
    quat = quat_ok = None
    if best is None:
        facts.append(f"{src}: too few valid samples to relate the Vicon rotation to the phone; "
                     f"kept in truth.extra only")
    else:
        how, tilt, cand = best
        body = _body_frame_deg(np.nan_to_num(cand), okk, gyr, valid, rate)
        checks.update({"vicon_quat": how, "gravity_tilt_deg": tilt, "body_frame_deg": body})
        if tilt <= TILT_MAX_DEG and (body is None or body <= BODY_MAX_DEG):
            quat, quat_ok = cand, okk.copy()
            facts.append(f"{src}: the Vicon rotation ({how}) maps the phone's specific force "
                         f"{tilt:.1f}° from +z"
                         + (f" and its rate onto the gyroscope's within {body:.1f}°"
                            if body is not None else " (too little rotation for the "
                            "gyroscope check)")
                         + ": taken as truth.quat_wxyz, phone → Vicon frame")
        else:
            why = (f"turns the phone's specific force {tilt:.1f}° from +z" if tilt > TILT_MAX_DEG
                   else f"matches the gyroscope only after a {body:.1f}° rotation")
            _note(notes, f"{src}: the Vicon rotation ({how}) {why}: its body is not the phone "
                         f"frame, so it is kept in truth.extra['vicon_quat_file_wxyz'] only")
    meta["truth_checks"] = checks
    meta["truth_source"] = src
    return Truth(quat_wxyz=quat, quat_valid=quat_ok, pos=pos, pos_valid=pos_ok,
                 pos_frame=FRAME, extra=extra, heading_known=False)


def read(path: Path, *, rate: float = RATE_HZ,
         truth: bool | str | os.PathLike[str] = True) -> Recording:
    """Read an OxIOD ``imuN.csv`` into a :class:`Recording` (module docstring).

    ``t`` (N,) s = row / ``rate`` (Hz, default 100); ``gyr`` rad/s, ``acc`` m/s² (specific
    force: ``−(gravity + user_acc) · g₀``), ``mag`` µT, in the phone's frame. ``truth``: True
    looks for ``viN.csv`` beside the file, a path names it, False skips it. ``rec.truth``:
    ``pos`` (N, 3) m in :data:`FRAME` (row i at sample i), ``quat_wxyz`` when the data relate
    the Vicon rotation to the phone, ``heading_known`` False, and the phone's own attitude in
    ``extra`` (without a Vicon file: only that, with a note). Missing or non-numeric values:
    empty fields are NaN (warning) and mark the sample invalid; text in a field raises
    ReadError naming the line and column; a last line cut off is dropped with a warning.
    """
    path = Path(path)
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f"oxiod.read: rate must be a positive number of Hz, got {rate!r}")
    src = str(path)
    data, lno, notes = _table(path, IMU_COLUMNS)
    if len(data) < 2:
        raise ReadError(f"{len(data)} complete rows; expected rows of the 16 OxIOD columns "
                        f"({', '.join(IMU_COLUMNS[:4])}, …)", path=path)
    facts: list[str] = []
    n = len(data)
    same = np.flatnonzero(np.all((data[1:] == data[:-1]) | (np.isnan(data[1:])
                                                             & np.isnan(data[:-1])), axis=1))
    if len(same):
        facts.append(f"{src}: {len(same)} rows repeat the row before in all 16 columns "
                     f"(first at line {int(lno[same[0] + 1])}: a phone at rest, or a sample "
                     f"written twice); kept, as the rows pair with the Vicon file's by "
                     f"position")
    gyr = np.ascontiguousarray(data[:, 4:7])
    with np.errstate(invalid="ignore", over="ignore"):
        acc = -(data[:, 7:10] + data[:, 10:13]) * G0
        gnorm = np.linalg.norm(data[:, 7:10], axis=1)
    mag = np.ascontiguousarray(data[:, 13:16])
    t = np.arange(n, dtype=np.float64) / float(rate)
    t2, ch, valid, cnotes, _ = clean(t, {"gyr": gyr, "acc": acc, "mag": mag}, source=src,
                                     line_numbers=lno)
    notes += cnotes
    gyr_c, acc_c, mag_c = ch["gyr"], ch["acc"], ch["mag"]
    assert gyr_c is not None and acc_c is not None and mag_c is not None
    gmed = float(np.median(gnorm[np.isfinite(gnorm)])) if np.isfinite(gnorm).any() else None
    if gmed is not None and not 0.9 <= gmed <= 1.1:
        _note(notes, f"{src}: the gravity columns' median magnitude is {gmed:.3g}, not 1 g: "
                     f"not CoreMotion's layout (an Android file of the multi-devices set?); "
                     f"values not changed")
    notes += check_plausible(acc_c, gyr_c, mag_c, src)

    rpy = data[:, 1:4]
    phone = attitude_quat(rpy)
    phone_ok = np.isfinite(phone).all(axis=1)
    sel = phone_ok & np.isfinite(data[:, 7:10]).all(axis=1)
    att_check = None
    if sel.any():
        with np.errstate(invalid="ignore", divide="ignore"):
            up = -data[sel, 7:10] / gnorm[sel, None]
        err = np.degrees(np.arccos(np.clip(quat_rotate(phone[sel], up)[:, 2], -1.0, 1.0)))
        att_check = float(np.median(err))
        if att_check > _ATTITUDE_WARN_DEG:
            _note(notes, f"{src}: the attitude columns, read as Rz(yaw)·Rx(pitch)·Ry(roll), "
                         f"put the gravity columns {att_check:.1f}° (median) off vertical: "
                         f"not CoreMotion's convention; kept as read")
    extra: dict[str, object] = {
        "phone_quat_zup_wxyz": phone, "phone_quat_zup_valid": phone_ok,
        "phone_attitude_rpy_rad": rpy,
        "phone_quat_note": "CoreMotion attitude, the phone's own estimate (not truth): "
                           "device → a z-up frame with arbitrary heading (not ENU), "
                           "Rz(yaw)·Rx(pitch)·Ry(roll)",
    }
    meta: dict[str, object] = {
        "format": FORMAT,
        "time": f"t = row / {float(rate):g} Hz (the file's Time column is not a usable clock)",
        "file_time_column": {"first": float(data[0, 0]), "last": float(data[-1, 0]),
                             "distinct": int(len(np.unique(data[:, 0])))},
        "file_units": {"t": "row index", "acc": "g", "gyr": "rad/s", "mag": "uT"},
        "sign": "CoreMotion: acc = -(gravity + user_acc) * 9.80665",
        # CMDeviceMotion.rotationRate: bias removed by CoreMotion
        "gyr_calibrated": True,
        "phone_attitude_check_deg": att_check,
        "repairs": notes, "notes": facts,
    }
    rec_truth: Truth
    vpath: Path | None = None
    if truth is not False:
        vpath = _vicon_path(path) if truth is True else Path(truth)
        if vpath is not None and not vpath.is_file():
            raise ReadError("Vicon ground-truth file not found", path=vpath)
    if vpath is None:
        if truth is not False:
            facts.append(f"{src}: no Vicon file beside it (looked for vi<N>.csv with the N of "
                         f"imu<N>.csv); loaded without ground truth")
        rec_truth = Truth(extra=extra)
    else:
        rec_truth = _truth(vpath, n, float(rate), acc_c, gyr_c, valid, extra, notes, facts,
                           meta)
    if (~valid).any():
        facts.append(f"{src}: {int((~valid).sum())} samples marked valid=False")
    return Recording(t=t2, gyr=gyr_c, acc=acc_c, mag=mag_c, sensor="OxIOD iPhone (CoreMotion)",
                     source=src, truth=rec_truth, valid=valid, meta=meta)
