"""RoNIN (Herath, Yan, Furukawa, ICRA 2020) sequences: ``<seq>/data.hdf5`` + ``info.json``.

The HDF5 file (as written by the authors' ``source/preprocessing/compile_dataset_h5.py``)::

    synced/time          (N,)    s (relative to the IMU's reference time), ~200 Hz
    synced/gyro          (N, 3)  rad/s, Android's calibrated gyroscope (bias removed by the OS)
    synced/gyro_uncalib  (N, 3)  rad/s, the raw gyroscope
    synced/acce          (N, 3)  m/s², the accelerometer with gravity (Android: +g up at rest)
    synced/linacce       (N, 3)  m/s², linear acceleration;  synced/grav  (N, 3)  gravity
    synced/magnet        (N, 3)  µT
    synced/game_rv       (N, 4)  w, x, y, z: Android's game rotation vector (no magnetometer)
    synced/rv            (N, 4)  w, x, y, z: Android's rotation vector, device → ENU
    pose/tango_pos       (N, 3)  m, the body-worn Tango phone's position (annotated sequences)
    pose/tango_ori       (N, 4)  w, x, y, z, the Tango phone's orientation
    pose/ekf_ori         (N, 4)  optional, the authors' EKF orientation of the IMU phone
    raw/…                        unsynchronised streams (not read)

``info.json`` beside it holds ``device``, ``start_frame`` (the first sample the authors' loaders
use), the accelerometer calibration ``imu_acce_bias`` / ``imu_acce_scale``, the initial gyro
bias, ``start_calibration`` (the IMU → Tango rotation at the start) and orientation errors;
it is kept in ``meta["info"]``. HDF5 root attributes, if any, are kept in ``meta["attrs"]``
(and ``start_frame`` / ``device`` taken from there when info.json lacks them).

Recording: ``t`` = ``synced/time`` s (a time stamp that is not finite or runs backwards is
repaired or rejected as everywhere: :func:`strapdown.io._clean.clean_time_series`), ``acc`` =
``synced/acce`` as the phone wrote it (the info.json calibration is not applied: it is in
``meta["info"]``), ``gyr`` = ``synced/gyro`` (``gyro="uncalibrated"``: ``gyro_uncalib``),
``mag`` = ``synced/magnet``. Android's device frame (x right, y up along the screen, z out of
it) is strapdown's sensor frame; nothing is rotated or re-signed.

Ground truth (``truth=False`` skips it): ``truth.pos`` = ``pose/tango_pos`` at the same
samples, in :data:`FRAME` — Tango's start-of-service frame, gravity-aligned with z up and an
arbitrary heading (``Truth.heading_known`` False, as EuRoC's). It is the position of the
**Tango phone on the body harness**, not of the IMU phone (the RoNIN protocol: one phone
records the IMU anywhere — hand, pocket, bag — while a Tango phone strapped to the body tracks
it), so expect decimetres between the two. ``truth.quat_wxyz`` is None: ``tango_ori`` is the
Tango phone's orientation and the IMU phone's follows only through the authors' calibration of
``game_rv`` (``init_tango_ori · start_calibration · game_rv[0]*`` in their loaders), i.e. from
the phone's own estimate; ``tango_ori`` and ``ekf_ori`` are kept in ``truth.extra``.
``truth.movement`` is True from ``start_frame`` on (the samples the authors' protocol scores).
Checks on the positions (``meta["truth_checks"]``, as OxIOD's: extent, horizontal extent, z
range) warn when they barely move or vary along z as much as horizontally. A sequence
without ``pose/`` (RoNIN's unannotated sequences) loads without ground truth, with a note.

The phone's own orientation (**its estimate, not truth**), in ``truth.extra``:
``"phone_quat_wxyz"`` from ``rv`` (device → ENU, magnetic north) and
``"phone_game_quat_wxyz"`` from ``game_rv`` (device → a z-up frame of arbitrary heading), each
with ``…_valid``; their convention is checked on the data (``meta["phone_orientation_check"]``:
the angle between +z and the mean specific force turned by the quaternion and by its
conjugate; a warning when the conjugate fits better, values not changed).

Sources checked (``search`` tool): Sachini/ronin — ``source/preprocessing/compile_dataset_h5.py``
(the HDF5 layout above, the synced columns ``game_rv_w, game_rv_x, …`` w first, info.json's
keys, time in s from ns / 1e9), ``source/data_glob_speed.py`` and ``source/data_utils.py``
(``synced/acce`` read as the uncalibrated accelerometer "includes gravity", calibrated with
``imu_acce_scale`` / ``imu_acce_bias``; ``gyro_uncalib − imu_init_gyro_bias``; ``tango_pos``
indexed like ``synced/time``; ``start_frame`` from info.json; ``tango_ori`` as ``quaternion(w,
x, y, z)``), README.md (the Tango app and the Android app). Not confirmed: which HDF5 root
attributes the published files carry; whether every sequence's ``synced/rv`` is magnetic
(Android's TYPE_ROTATION_VECTOR is).
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np

from ..recording import Recording, Truth
from ..rotations import quat_conj, quat_rotate
from ._clean import RepairWarning
from ._common import ReadError, _binary, check_plausible, clean, is_hdf5, mat_variables
from .oxiod import position_checks

__all__ = ["DESCRIPTION", "FORMAT", "FRAME", "read", "sniff"]

FORMAT = "ronin"
DESCRIPTION = ("RoNIN data.hdf5 (synced/time, synced/gyro, synced/acce, … ; pose/tango_pos) "
               "with info.json beside it")
#: What ``truth.pos_frame`` says about the Tango frame.
FRAME = "ronin-tango: Tango start-of-service frame, gravity-aligned, z up, heading arbitrary " \
        "(not ENU); the body-worn Tango phone's position"
NORM_TOL = 1e-3
_VEC = {"gyro": 3, "gyro_uncalib": 3, "acce": 3, "linacce": 3, "grav": 3, "magnet": 3,
        "game_rv": 4, "rv": 4}


def sniff(path: Path, head: bytes) -> bool:
    """True for HDF5 content with a top-level ``synced`` group holding ``time`` and ``acce``
    or ``gyro``."""
    if not is_hdf5(head) or "synced" not in mat_variables(path):
        return False
    import h5py

    with h5py.File(_binary(path), "r") as f:
        g = f.get("synced")
        return isinstance(g, h5py.Group) and "time" in g and ("acce" in g or "gyro" in g)


def _note(notes: list[str], msg: str) -> None:
    notes.append(msg)
    warnings.warn(msg, RepairWarning, stacklevel=3)


def _dataset(f, name: str, cols: int, n: int | None, path: Path, *, required: bool,
             notes: list[str]) -> np.ndarray | None:
    """``f[name]`` as float64 (N,) or (N, cols); a missing or misshapen required dataset
    raises ReadError, an optional one is left out with a warning."""
    import h5py

    obj = f.get(name)
    want = f"{n if n is not None else 'N'}×{cols}" if cols > 1 else "a vector"
    problem = None
    if obj is None:
        if required:
            raise ReadError(f"dataset {name!r} is missing (expected {want}); a RoNIN "
                            f"data.hdf5 has synced/time, synced/gyro, synced/acce, …", path=path)
        return None
    if not isinstance(obj, h5py.Dataset):
        problem = "is not a dataset"
    else:
        try:
            a = np.asarray(obj[()])
        except Exception as e:  # h5py raises OSError, KeyError, TypeError … on damage
            raise ReadError(f"dataset {name!r} cannot be read ({type(e).__name__}: {e})",
                            path=path) from e
        if a.dtype.kind not in "fiu":
            problem = f"has type {a.dtype}, expected numbers"
        elif cols == 1 and a.ndim == 2 and 1 in a.shape:
            a = a.reshape(-1)
        if problem is None and ((cols == 1 and a.ndim != 1) or (cols > 1 and (
                a.ndim != 2 or a.shape[1] != cols))):
            problem = f"has shape {a.shape}, expected {want}"
        if problem is None and n is not None and len(a) != n:
            problem = f"has {len(a)} rows, expected {n} like synced/time"
    if problem is not None:
        if required:
            raise ReadError(f"dataset {name!r} {problem}", path=path)
        _note(notes, f"{path}: dataset {name!r} {problem}; left out")
        return None
    return np.ascontiguousarray(a, dtype=np.float64)


def _info(path: Path, notes: list[str]) -> dict:
    p = path.parent / "info.json"
    if not p.is_file():
        return {}
    try:
        info = json.loads(p.read_text(encoding="utf-8"))
        if not isinstance(info, dict):
            raise ValueError("not a JSON object")
        return info
    except (OSError, ValueError, UnicodeDecodeError) as e:
        _note(notes, f"{p}: not a readable info.json ({type(e).__name__}: {e}); ignored")
        return {}


def _unit_quats(q: np.ndarray, name: str, path: Path, notes: list[str]
                ) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(invalid="ignore", over="ignore"):
        norm = np.linalg.norm(q, axis=1)
    ok = np.isfinite(norm) & (norm > 0.5)
    far = np.isfinite(norm) & ~ok
    if far.any():
        _note(notes, f"{path}: {name}: {int(far.sum())} quaternions far from unit norm (first at "
                     f"sample {int(np.argmax(far))}, norm {norm[np.argmax(far)]:.3g}); marked "
                     f"invalid")
    off = ok & (np.abs(norm - 1.0) > NORM_TOL)
    if off.any():
        _note(notes, f"{path}: {name}: {int(off.sum())} quaternions not unit (first at sample "
                     f"{int(np.argmax(off))}); normalised")
    out = np.full_like(q, np.nan)
    out[ok] = q[ok] / norm[ok, None]
    return out, ok


def _tilt(q: np.ndarray, ok: np.ndarray, acc: np.ndarray, valid: np.ndarray) -> float | None:
    sel = ok & valid
    if sel.sum() < 10:
        return None
    m = quat_rotate(q[sel], acc[sel]).mean(axis=0)
    return math.degrees(math.atan2(float(np.hypot(m[0], m[1])), float(m[2])))


def read(path: Path, *, truth: bool = True, gyro: str = "calibrated") -> Recording:
    """Read a RoNIN ``data.hdf5`` into a :class:`Recording` (module docstring).

    ``t`` (N,) s, ``gyr`` rad/s (``gyro``: ``"calibrated"`` = ``synced/gyro``,
    ``"uncalibrated"`` = ``synced/gyro_uncalib``), ``acc`` m/s² (with gravity, +g up at rest),
    ``mag`` µT or None. ``truth`` False skips the Tango positions. Raises ReadError naming the
    file and dataset for a missing or misshapen required dataset (``synced/time``,
    ``synced/acce``, the gyroscope) or damaged HDF5 content.
    """
    path = Path(path)
    if gyro not in ("calibrated", "uncalibrated"):
        raise ValueError(f"ronin.read: gyro must be 'calibrated' or 'uncalibrated', got "
                         f"{gyro!r}")
    import h5py

    src = str(path)
    notes: list[str] = []
    facts: list[str] = []
    gname = "synced/gyro" if gyro == "calibrated" else "synced/gyro_uncalib"
    try:
        with h5py.File(_binary(path), "r") as f:
            t_raw = _dataset(f, "synced/time", 1, None, path, required=True, notes=notes)
            assert t_raw is not None
            n = len(t_raw)
            if n < 2:
                raise ReadError(f"synced/time has {n} samples, expected 2 or more", path=path)
            d: dict[str, np.ndarray | None] = {}
            for k, cols in _VEC.items():
                name = f"synced/{k}"
                d[k] = _dataset(f, name, cols, n, path,
                                required=name in ("synced/acce", gname), notes=notes)
            pose: dict[str, np.ndarray | None] = {}
            if truth and "pose" in f:
                for k, cols in (("tango_pos", 3), ("tango_ori", 4), ("ekf_ori", 4)):
                    pose[k] = _dataset(f, f"pose/{k}", cols, n, path, required=False,
                                       notes=notes)
            attrs = {str(k): (v.decode("utf-8", "replace") if isinstance(v, bytes) else
                              v.tolist() if isinstance(v, np.ndarray) else v)
                     for k, v in f.attrs.items()}
    except ReadError:
        raise
    except Exception as e:  # h5py raises OSError, KeyError, ValueError … on damaged files
        raise ReadError(f"damaged HDF5 content ({type(e).__name__}: {e})", path=path) from e

    info = _info(path, notes)
    acc, gyr = d["acce"], d["gyro" if gyro == "calibrated" else "gyro_uncalib"]
    assert acc is not None and gyr is not None
    chans: dict[str, np.ndarray | None] = {"gyr": gyr, "acc": acc, "mag": d["magnet"]}
    t, ch, valid, cnotes, kept = clean(t_raw, chans, source=src)
    notes += cnotes
    acc_c, gyr_c, mag_c = ch["acc"], ch["gyr"], ch["mag"]
    assert acc_c is not None and gyr_c is not None
    notes += check_plausible(acc_c, gyr_c, mag_c, src)
    if (~valid).any():
        facts.append(f"{src}: {int((~valid).sum())} samples marked valid=False")

    start_frame = info.get("start_frame", attrs.get("start_frame"))
    if not isinstance(start_frame, (int, float)) or not math.isfinite(start_frame) \
            or start_frame < 0:
        start_frame = None
    device = info.get("device", attrs.get("device", ""))
    extra: dict[str, object] = {}
    checks: dict[str, object] = {}
    for key, label, out in (("rv", "synced/rv", "phone_quat_wxyz"),
                            ("game_rv", "synced/game_rv", "phone_game_quat_wxyz")):
        q = d[key]
        if q is None:
            continue
        qk, ok = _unit_quats(q[kept], label, path, notes)
        extra[out], extra[out.replace("_wxyz", "_valid")] = qk, ok
        z = np.nan_to_num(qk)
        as_is, conj = _tilt(z, ok, acc_c, valid), _tilt(quat_conj(z), ok, acc_c, valid)
        checks[key] = {"tilt_deg": as_is, "conjugate_tilt_deg": conj}
        if as_is is not None and conj is not None and conj + 2.0 < as_is:
            _note(notes, f"{src}: {label} turns the specific force {as_is:.1f}° from +z, its "
                         f"conjugate {conj:.1f}°: not device → world as Android writes it; "
                         f"values not changed")
    extra["phone_quat_note"] = ("the phone's own estimates, not truth: rv device → ENU "
                                "(magnetic north), game_rv device → z-up frame of arbitrary "
                                "heading")
    meta: dict[str, object] = {
        "format": FORMAT, "info": info, "attrs": attrs, "device": device,
        "start_frame": None if start_frame is None else int(start_frame),
        "time": "synced/time, s (relative to the IMU's reference time)",
        "file_units": {"t": "s", "acc": "m/s^2", "gyr": "rad/s", "mag": "uT"},
        "gyro": gname, "gyr_calibrated": gyro == "calibrated",
        "phone_orientation_check": checks, "repairs": notes, "notes": facts,
    }
    if d["linacce"] is not None and d["grav"] is not None:
        extra["linacce"], extra["grav"] = d["linacce"][kept], d["grav"][kept]
    pos_raw = pose.get("tango_pos")
    rec_truth: Truth
    if not truth:
        rec_truth = Truth(extra=extra)
    elif pos_raw is None:
        facts.append(f"{src}: no pose/tango_pos (an unannotated sequence?); loaded without "
                     f"ground truth")
        rec_truth = Truth(extra=extra)
    else:
        pos = pos_raw[kept]
        pos_ok = np.isfinite(pos).all(axis=1)
        if (~pos_ok).any():
            _note(notes, f"{src}: pose/tango_pos: {int((~pos_ok).sum())} positions not finite "
                         f"(first at sample {int(np.argmax(~pos_ok))}); marked invalid")
        pos = np.where(pos_ok[:, None], pos, np.nan)
        meta["truth_checks"] = position_checks(pos, pos_ok, f"{src}: the Tango positions",
                                               notes)
        for k in ("tango_ori", "ekf_ori"):
            q = pose.get(k)
            if q is not None:
                extra[f"{k}_wxyz"], extra[f"{k}_valid"] = _unit_quats(q[kept], f"pose/{k}",
                                                                      path, notes)
        extra["tango_note"] = ("tango_ori: the body-worn Tango phone's orientation (not the "
                               "IMU phone's); ekf_ori: the authors' EKF estimate")
        movement = None
        if start_frame is not None:
            movement = np.asarray(kept) >= int(start_frame)
        rec_truth = Truth(pos=pos, pos_valid=pos_ok, pos_frame=FRAME, movement=movement,
                          extra=extra, heading_known=False)
    return Recording(t=t, gyr=gyr_c, acc=acc_c, mag=mag_c,
                     sensor=f"RoNIN {device}".strip(), source=src, truth=rec_truth,
                     valid=valid, meta=meta)
