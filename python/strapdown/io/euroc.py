"""ETH ASL dataset format (EuRoC MAV, TUM-VI and the many datasets written like them).

A sequence is a folder ``mav0/`` with one sub-folder per sensor, each holding a ``data.csv``
(one ``#`` header line naming every column with its unit in brackets, comma-separated rows,
timestamps in **integer nanoseconds**) and optionally a ``sensor.yaml``::

    mav0/imu0/data.csv
        #timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],
        a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]          (one line in the file)
        1403636579758555392,-0.0991347,0.1473058,0.0272271,8.1476917,-0.3759216,-2.4026292
    mav0/imu0/sensor.yaml          rate_hz, T_BS (sensor S → body B), noise densities
    mav0/state_groundtruth_estimate0/data.csv     EuRoC: the estimated full state, 200 Hz
        #timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [],
        q_RS_z [], v_RS_R_x [m s^-1], …, b_w_RS_S_x [rad s^-1], …, b_a_RS_S_x [m s^-2], …
    mav0/mocap0/data.csv           TUM-VI: motion capture, 120 Hz, at the start and the end
        #timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], …, q_RS_z []
    mav0/leica0/data.csv           EuRoC machine hall: laser tracker, prism position only
        #timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m]

The 6-DoF IMU (no magnetometer) reads ``w_RS_S`` (rad/s) and ``a_RS_S`` (specific force,
m/s²: +g along up at rest) in the sensor frame S. The ASL names read "of S relative to R,
expressed in R/S": ``p_RS_R`` is the position of S in the reference frame R, ``q_RS`` the
orientation of S in R — a Hamilton quaternion, **w first**, rotating S-frame vectors into R
(``v_R = q_RS ⊗ v_S ⊗ q_RS*``), which is strapdown's own convention with R in place of ENU. R is
gravity-aligned with z up (the EuRoC ground truth is a state estimate with gravity along −z of
R) and an arbitrary heading: it is **not ENU**, so score headings with ``align="yaw"`` and
positions with an alignment (``se3``/``4dof``). In EuRoC the ground-truth body frame is S, the
IMU itself (its biases are ``b_*_RS_S``); TUM-VI's mocap0 poses are taken to be of the IMU
too (the paper says they are aligned with the IMU; no source found states the body frame
outright). The reader checks both facts on the data (below), without changing anything.

Sources checked (``search`` tool): the EuRoC IMU header and first MH_01_easy row as quoted in
MRPT's ``mola_input_euroc_dataset`` loader; the full ground-truth header
``#timestamp, p_RS_R_x [m] … b_a_RS_S_z [m s^-2]`` with two MH_01 rows (quoted in a GTSAM
EuRoC example), whose ``q_RS`` maps R's +z to S ≈ (0.92, −0.01, −0.38) — the ADIS16448's
x-up mounting the IMU's own rest reading (8.15, −0.38, −2.40) m/s² shows; the TUM-VI header
``#timestamp [ns], p_RS_R_x [m], …, q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []`` (several
TUM-VI/ASL converters); the TUM-VI paper (Schubert et al., IROS 2018, arXiv 1804.06120):
IMU 200 Hz, mocap 120 Hz at the start and end of each sequence, aligned in time with the IMU;
``sensor.yaml`` keys (``T_BS``, ``rate_hz``, ``gyroscope_noise_density`` …) from the
``euroc`` crate's test data; evo's EuRoC ground-truth reader (w-first quaternion, ns).

Time: ``t`` is **relative**, s since ``meta["t0_ns"]``, the earliest IMU timestamp; the
subtraction is done on the int64 nanoseconds before the conversion to float64, so no precision
is lost (absolute epoch seconds as float64 would keep only ~0.2 µs). Absolute time in ns is
``t0_ns + round(t·1e9)``. The ground truth is put on the same origin.

Ground truth: :func:`read` on ``imu0/data.csv`` looks beside it for
``../state_groundtruth_estimate0/data.csv``, else ``../mocap0/data.csv``, else
``../leica0/data.csv`` (``.gz`` too), or takes ``truth=path``; ``truth=False`` skips it. The
layout is told by the header: position + quaternion (+ velocity and biases), or position only.
The truth keeps its own time base in ``truth.extra`` (``"t"`` s on the recording's origin,
``"pos"``, ``"quat_wxyz"``, and for EuRoC ``"vel"``, ``"gyr_bias"``, ``"acc_bias"``), and is put
on the IMU's samples for the evaluators (which score a Recording's truth at ``rec.t``):
positions interpolated linearly, quaternions by slerp, never extrapolated and never across a
truth gap longer than 5 of its periods (TUM-VI's long middle stretch without mocap):
``pos_valid`` / ``quat_valid`` are False there. ``truth.pos_frame`` names R. Leica positions are
those of the prism, a few cm from the IMU (lever arm in ``leica0/sensor.yaml``, not applied).

Checks (``meta["truth_checks"]``, a RepairWarning when off, values never changed):
``gravity_tilt_deg`` the angle between +z of R and the mean over the covered samples of the
specific force turned into R by the truth (≈ 0 when R is z-up and the truth's body is the IMU:
over a recording the mean acceleration is small next to g); ``body_frame_deg`` the rotation
that best maps the truth's angular rate (from consecutive quaternions) onto the gyroscope's
(least squares, Kabsch) — ≈ 0 when the truth's body frame is the IMU's, computed when the
motion turns about two axes or more.

:func:`read` on a ground-truth ``data.csv`` itself returns it as a trajectory (no inertial
readings: ``gyr``/``acc`` NaN, ``valid`` False, ``meta["kind"] = "trajectory"``), on the time
origin of ``../imu0/data.csv`` when that file is there, so ``strapdown eval est.tum
mav0/state_groundtruth_estimate0/data.csv`` scores an estimate made from ``imu0/data.csv``.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..recording import Recording, Truth
from ..rotations import quat_conj, quat_multiply, quat_rotate, quat_to_rotvec
from ._clean import (
    GAP_FACTOR,
    RepairWarning,
    column_floats,
    column_ns,
    ends_line,
    interpolate_onto,
    slerp_onto,
    split_fields,
)
from ._common import ReadError, check_plausible, clean, decode_text, read_bytes, read_head

__all__ = ["DESCRIPTION", "FORMAT", "FRAME", "TRUTH_FOLDERS", "read", "sniff"]

FORMAT = "euroc"
DESCRIPTION = ("EuRoC MAV / TUM-VI (ETH ASL) CSV: imu0/data.csv '#timestamp [ns],w_RS_S_x …' "
               "(ns, rad/s, m/s²) with its ground truth found beside it, or a ground-truth "
               "data.csv (p_RS_R, q_RS)")
#: What ``truth.pos_frame`` says about the reference frame R.
FRAME = "euroc-R: gravity-aligned, z up, heading arbitrary (not ENU)"
#: Ground-truth folders tried, in this order, beside ``imu0``.
TRUTH_FOLDERS = ("state_groundtruth_estimate0", "mocap0", "leica0")
#: Quaternions off unit norm by more than this are normalised (with a warning).
NORM_TOL = 1e-3
#: Above these angles (°) the truth checks warn.
GRAVITY_TILT_WARN_DEG = 5.0
BODY_FRAME_WARN_DEG = 5.0
#: The body-frame check uses truth rates above this (rad/s) and needs this many of them.
_RATE_MIN = 0.3
_RATE_COUNT = 50

_XYZ = ("x", "y", "z")
_IMU = tuple(f"w_rs_s_{a}" for a in _XYZ) + tuple(f"a_rs_s_{a}" for a in _XYZ)
_GROUPS = {  # name prefix -> (accepted units without spaces, the unit to name in messages)
    "w_rs_s_": ({"rads^-1", "rad/s"}, "rad s^-1"),
    "a_rs_s_": ({"ms^-2", "m/s^2", "m/s2"}, "m s^-2"),
    "p_rs_r_": ({"m"}, "m"),
    "q_rs_": ({""}, ""),
    "v_rs_r_": ({"ms^-1", "m/s"}, "m s^-1"),
    "b_w_rs_s_": ({"rads^-1", "rad/s"}, "rad s^-1"),
    "b_a_rs_s_": ({"ms^-2", "m/s^2", "m/s2"}, "m s^-2"),
}
_IMU_HEADER = ("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
               "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]")
_TRUTH_HEADER = ("#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m] (then optionally "
                 "q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], and v_RS_R_*, b_w_RS_S_*, "
                 "b_a_RS_S_*)")
_HEADER_FIELD = re.compile(r"^\s*#?\s*(?P<name>[^\[]*?)\s*(?:\[(?P<unit>[^\]]*)\])?\s*$")


def _squash(text: str) -> str:
    return "".join(text.split()).lower()


def sniff(path: Path, head: bytes) -> bool:
    """True for an ASL IMU file (first line ``#timestamp [ns],w_RS_S_x …``) or an ASL
    ground-truth file (``#timestamp[ [ns]], p_RS_R_x …``); spaces and case are ignored."""
    first = head.split(b"\n", 1)[0].decode("utf-8", errors="replace").lstrip("\ufeff")
    s = _squash(first)
    return s.startswith("#timestamp[ns],w_rs_s_x") or bool(
        re.match(r"^#timestamp(\[ns\])?,p_rs_r_x", s))


# ---------------------------------------------------------------- the CSV table


@dataclass
class _Table:
    """One ASL ``data.csv`` as read: int64 ns timestamps, float columns by lower-case name,
    each row's file line, and the repairs made while splitting."""

    path: Path
    ns: np.ndarray
    cols: dict[str, np.ndarray]
    lines: np.ndarray
    notes: list[str] = field(default_factory=list)


def _header(line: str, path: Path, lineno: int) -> tuple[list[str], list[str]]:
    """Lower-case column names of the ``#`` header line and the names as written (for
    messages); a unit the format does not use raises ReadError naming the column and the
    unit expected."""
    names, written = [], []
    for raw in line.split(","):
        m = _HEADER_FIELD.match(raw)
        name = (m["name"] if m else raw).strip().lower()
        unit = m["unit"] if m and m["unit"] is not None else None
        names.append(name)
        written.append((m["name"] if m else raw).strip().lstrip("#").strip())
        if unit is None:
            continue
        squashed = "".join(unit.split()).lower()
        if name == "timestamp":
            ok, want = squashed == "ns", "ns"
        else:
            group = next((g for g in _GROUPS if name.startswith(g)), None)
            if group is None:
                continue  # a column the reader does not use: its unit does not matter
            ok, want = squashed in _GROUPS[group][0], _GROUPS[group][1]
        if not ok:
            raise ReadError(f"unit [{unit}] where the ASL format has [{want}]", path=path,
                            line=lineno, column=raw.strip())
    return names, written


def _read_table(path: Path, need: tuple[str, ...], optional: tuple[tuple[str, ...], ...],
                expected: str) -> _Table:
    """Parse ``path``: the columns in ``need`` must be there (else ReadError quoting
    ``expected``); each group in ``optional`` is read when all its columns are there."""
    text, _ = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    h = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if h is None:
        raise ReadError(f"the file is empty; expected the header {expected}", path=path)
    if not lines[h].lstrip("\ufeff").lstrip().startswith("#"):
        raise ReadError(f"no '#' header line; expected {expected}", path=path, line=h + 1)
    names, written = _header(lines[h].lstrip("\ufeff"), path, h + 1)
    missing = [c for c in ("timestamp", *need) if c not in names]
    if missing:
        raise ReadError(f"missing column(s) {', '.join(missing)}; expected the header "
                        f"{expected}", path=path, line=h + 1)
    for g in optional:
        have = [c for c in g if c in names]
        if have and len(have) < len(g):
            raise ReadError(f"column(s) {', '.join(c for c in g if c not in names)} missing "
                            f"beside {', '.join(have)} (all {len(g)} or none); expected the "
                            f"header {expected}", path=path, line=h + 1)
    keep = [i for i in range(h + 1, len(lines))
            if lines[i].strip() and not lines[i].lstrip().startswith("#")]
    if not keep:
        raise ReadError("no data rows after the header", path=path)
    rows = [lines[i].strip() for i in keep]
    line_no = np.asarray(keep, dtype=np.int64) + 1
    nf = len(names)
    tokens, line_no, notes = split_fields(rows, ",", nf, source=str(path), line_numbers=line_no,
                                          last_line=int(line_no[-1]),
                                          text_ends_line=ends_line(text))
    if not tokens:
        raise ReadError("no complete data rows", path=path)
    ns = column_ns(tokens, nf, names.index("timestamp"), name="timestamp", source=str(path),
                   line_numbers=line_no, what="integer nanoseconds (ASL)")
    wanted = list(need) + [c for g in optional if all(x in names for x in g) for c in g]
    cols = {c: column_floats(tokens, nf, names.index(c), name=written[names.index(c)],
                           source=str(path), line_numbers=line_no)
            for c in wanted}
    return _Table(path=path, ns=ns, cols=cols, lines=line_no, notes=notes)


def _seconds(ns: np.ndarray, t0_ns: int) -> np.ndarray:
    # int64 difference first: exact, then one correctly rounded division
    return (ns - np.int64(t0_ns)).astype(np.float64) / 1e9


def _stack(cols: dict[str, np.ndarray], names: tuple[str, ...]) -> np.ndarray | None:
    return np.column_stack([cols[c] for c in names]) if names[0] in cols else None


# ---------------------------------------------------------------- sensor.yaml


def _sensor_yaml(path: Path, notes: list[str]) -> dict[str, object]:
    """The scalar keys of an ASL ``sensor.yaml`` (``rate_hz``, noise densities, ``comment``
    …) and ``T_BS`` as a 4×4 list; an unreadable file is noted and ignored."""
    out: dict[str, object] = {}
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        _note(notes, f"{path}: could not be read ({e}); ignored")
        return out
    for ln in text.splitlines():
        m = re.match(r"^([A-Za-z_][A-Za-z0-9_]*):\s*([^#\[]*?)\s*(#.*)?$", ln)
        if not m or not m[2]:
            continue
        value: object = m[2].strip().strip("'\"")
        try:
            value = float(str(value))
        except ValueError:
            pass
        out[m[1]] = value
    m = re.search(r"T_BS:.*?data:\s*\[([^\]]*)\]", text, flags=re.S)
    if m:
        try:
            vals = [float(v) for v in m[1].replace("\n", " ").split(",") if v.strip()]
            if len(vals) == 16:
                out["T_BS"] = np.asarray(vals).reshape(4, 4).tolist()
        except ValueError:
            _note(notes, f"{path}: T_BS data are not 16 numbers; ignored")
    return out


def _note(notes: list[str], msg: str) -> None:
    notes.append(msg)
    warnings.warn(msg, RepairWarning, stacklevel=3)


# ---------------------------------------------------------------- ground truth


_P = tuple(f"p_rs_r_{a}" for a in _XYZ)
_Q = tuple(f"q_rs_{a}" for a in ("w", *_XYZ))
_V = tuple(f"v_rs_r_{a}" for a in _XYZ)
_BW = tuple(f"b_w_rs_s_{a}" for a in _XYZ)
_BA = tuple(f"b_a_rs_s_{a}" for a in _XYZ)


@dataclass
class _TruthSeries:
    """A ground-truth file on its own (cleaned) time base, s on the recording's origin."""

    path: Path
    ns: np.ndarray
    t: np.ndarray
    pos: np.ndarray
    quat: np.ndarray | None
    extra: dict[str, np.ndarray]
    valid: np.ndarray
    notes: list[str]

    @property
    def kind(self) -> str:
        return self.path.parent.name if self.path.name.startswith("data.csv") else "file"

    @property
    def layout(self) -> str:
        if self.quat is None:
            return "position only"
        return "full state" if "vel" in self.extra else "pose"


def _read_truth(path: Path, t0_ns: int | None) -> tuple[_TruthSeries, int]:
    """Read a ground-truth ``data.csv``; ``t0_ns`` the time origin (None: its own first
    timestamp). Returns the series and the origin used."""
    tab = _read_table(path, _P, (_Q, _V, _BW, _BA), _TRUTH_HEADER)
    src = str(path)
    notes = list(tab.notes)
    pos = np.column_stack([tab.cols[c] for c in _P])
    quat = _stack(tab.cols, _Q)
    if quat is not None:
        norm = np.linalg.norm(quat, axis=1)
        zero = np.isfinite(norm) & (norm == 0)
        if zero.any():
            i = int(np.argmax(zero))
            raise ReadError("quaternion q_RS is zero: not an orientation", path=path,
                            line=int(tab.lines[i]), sample=i)
        off = np.isfinite(norm) & (np.abs(norm - 1.0) > NORM_TOL)
        if off.any():
            i = int(np.argmax(off))
            _note(notes, f"{src}: {int(off.sum())} quaternions q_RS are not unit (first at "
                         f"line {int(tab.lines[i])}, norm {norm[i]:.6g}); normalised")
            quat[off] /= norm[off, None]
    t0 = int(tab.ns.min()) if t0_ns is None else int(t0_ns)
    chans: dict[str, np.ndarray | None] = {"pos": pos, "quat": quat}
    for key, names in (("vel", _V), ("gyr_bias", _BW), ("acc_bias", _BA)):
        chans[key] = _stack(tab.cols, names)
    t, ch, valid, cnotes, kept = clean(_seconds(tab.ns, t0), chans, source=src,
                                       line_numbers=tab.lines)
    extra = {k: v for k in ("vel", "gyr_bias", "acc_bias") if (v := ch[k]) is not None}
    out_pos = ch["pos"]
    assert out_pos is not None
    return _TruthSeries(path=path, ns=tab.ns[kept], t=t, pos=out_pos, quat=ch["quat"],
                        extra=extra, valid=valid, notes=notes + cnotes), t0


def _find_truth(imu_path: Path) -> Path | None:
    mav = imu_path.parent.parent
    for folder in TRUTH_FOLDERS:
        for name in ("data.csv", "data.csv.gz"):
            p = mav / folder / name
            if p.is_file():
                return p
    return None


def _onto_samples(t: np.ndarray, tr: _TruthSeries
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The truth at the IMU times ``t``: positions (linear) and quaternions (slerp) with
    their validity; nothing outside the truth's span or across its gaps."""
    n = len(t)
    if len(tr.t) < 2:
        nan = np.full((n, 3), np.nan)
        return nan, np.zeros(n, bool), (None if tr.quat is None else np.full((n, 4), np.nan)), \
            (None if tr.quat is None else np.zeros(n, bool))
    period = float(np.median(np.diff(tr.t)))
    gap = GAP_FACTOR * period
    inside = (t >= tr.t[0]) & (t <= tr.t[-1])
    ok_src = tr.valid & np.isfinite(tr.pos).all(axis=1)
    pos, pos_ok = interpolate_onto(t, tr.t, tr.pos, ok_src, gap)
    pos_ok &= inside
    pos[~pos_ok] = np.nan
    if tr.quat is None:
        return pos, pos_ok, None, None
    quat, quat_ok = slerp_onto(t, tr.t, tr.quat, tr.valid, gap)
    quat_ok &= inside
    quat[~quat_ok] = np.nan
    return pos, pos_ok, quat, quat_ok


def _kabsch_angle_deg(a: np.ndarray, b: np.ndarray) -> float | None:
    """Angle (°) of the rotation R minimising Σ|b_i − R a_i|², or None when the vectors
    do not span two directions (a rotation about their one axis would be free)."""
    h = a.T @ b
    u, s, vt = np.linalg.svd(h)
    if s[0] <= 0 or s[1] < 0.1 * s[0]:
        return None
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return math.degrees(math.acos(float(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))


def _checks(t: np.ndarray, gyr: np.ndarray, acc: np.ndarray, ok_imu: np.ndarray,
            quat: np.ndarray, quat_ok: np.ndarray, tr: _TruthSeries, notes: list[str]
            ) -> dict[str, object]:
    """``gravity_tilt_deg`` and ``body_frame_deg`` (module docstring), warning when off."""
    out: dict[str, object] = {}
    sel = quat_ok & ok_imu
    out["samples"] = int(sel.sum())
    if sel.sum() >= 10:
        f_r = quat_rotate(quat[sel], acc[sel]).mean(axis=0)
        tilt = math.degrees(math.atan2(float(np.hypot(f_r[0], f_r[1])), float(f_r[2])))
        out["gravity_tilt_deg"] = tilt
        if tilt > GRAVITY_TILT_WARN_DEG:
            _note(notes, f"{tr.path}: the ground truth's q_RS turns the accelerometer's mean "
                         f"specific force {tilt:.1f}° away from +z of its frame (expected about "
                         f"0: q_RS maps the IMU frame into a gravity-aligned z-up frame); its "
                         f"frame may not be z-up or its body not the IMU; values not changed")
    assert tr.quat is not None
    q0, q1 = tr.quat[:-1], tr.quat[1:]
    dt = np.diff(tr.t)
    gap = GAP_FACTOR * float(np.median(dt)) if len(dt) else 0.0
    tm = 0.5 * (tr.t[:-1] + tr.t[1:])
    good = tr.valid[:-1] & tr.valid[1:] & (dt > 0) & (dt <= gap)
    good &= (tm >= t[0]) & (tm <= t[-1])
    if good.sum() >= _RATE_COUNT:
        w_truth = quat_to_rotvec(quat_multiply(quat_conj(q0[good]), q1[good]))
        w_truth /= dt[good][:, None]
        w_gyr = np.column_stack([np.interp(tm[good], t, gyr[:, k]) for k in range(3)])
        fast = np.linalg.norm(w_truth, axis=1) > _RATE_MIN
        fast &= np.isfinite(w_gyr).all(axis=1)
        if fast.sum() >= _RATE_COUNT:
            angle = _kabsch_angle_deg(w_truth[fast], w_gyr[fast])
            out["body_frame_deg"] = angle
            if angle is not None and angle > BODY_FRAME_WARN_DEG:
                _note(notes, f"{tr.path}: the ground truth's angular rate matches the "
                             f"gyroscope's only after a rotation of {angle:.1f}°: the truth's "
                             f"body frame is not the IMU frame S (a marker frame?); values not "
                             f"changed")
    out.setdefault("body_frame_deg", None)
    return out


# ---------------------------------------------------------------- read


def read(path: Path, *, truth: bool | str | os.PathLike[str] = True) -> Recording:
    """Read an ASL ``imu0/data.csv`` (or a ground-truth ``data.csv``) into a Recording.

    ``t`` (N,) s since ``meta["t0_ns"]`` (the earliest IMU timestamp, int ns), ``gyr`` rad/s,
    ``acc`` m/s² in the IMU frame S as the file has them (SI already; the IMU is 6-DoF, ``mag``
    None). ``truth``: True (default) looks for the ground truth beside the file (module
    docstring), a path names the file, False skips it. ``rec.truth``: ``pos`` (N, 3) m and
    ``quat_wxyz`` (N, 4) S → R at the IMU samples with ``pos_valid`` / ``quat_valid``,
    ``pos_frame`` :data:`FRAME`, the truth on its own time base in ``truth.extra``. ``meta``:
    ``t0_ns``, ``time``, ``sensor_yaml``, ``truth_source``, ``truth_layout``,
    ``truth_rate_hz``, ``truth_checks``, ``repairs``, ``notes``.

    Raises ReadError (file, line, column) for a missing column, a unit the format does not
    use, a non-integer timestamp or a non-numeric field; out-of-order and duplicated
    timestamps are repaired with a RepairWarning.
    """
    path = Path(path)
    head = read_head(path, 4096)
    first = _squash(head.split(b"\n", 1)[0].decode("utf-8", errors="replace").lstrip("\ufeff"))
    if re.match(r"^#timestamp(\[ns\])?,p_rs_r_x", first):
        if truth is not True:
            raise ValueError(f"euroc.read: {path} is a ground-truth file; truth= applies to "
                             f"an imu0/data.csv")
        return _read_trajectory(path)
    src = str(path)
    tab = _read_table(path, _IMU, (), _IMU_HEADER)
    notes = list(tab.notes)
    facts: list[str] = []
    yaml_path = path.parent / "sensor.yaml"
    info = _sensor_yaml(yaml_path, notes) if yaml_path.is_file() else {}
    rate = info.get("rate_hz")
    expect = float(rate) if isinstance(rate, float) and rate > 0 else None
    t0_ns = int(tab.ns.min())
    gyr = np.column_stack([tab.cols[c] for c in _IMU[:3]])
    acc = np.column_stack([tab.cols[c] for c in _IMU[3:]])
    t, ch, valid, cnotes, kept = clean(_seconds(tab.ns, t0_ns), {"gyr": gyr, "acc": acc},
                                       source=src, expect_rate=expect, line_numbers=tab.lines)
    notes += cnotes
    gyr_c, acc_c = ch["gyr"], ch["acc"]
    assert gyr_c is not None and acc_c is not None
    notes += check_plausible(acc_c, gyr_c, None, src)

    meta: dict[str, object] = {
        "format": FORMAT,
        "t0_ns": t0_ns,
        "t_last_ns": int(tab.ns[kept].max()),
        "time": "relative: t = (timestamp_ns - t0_ns) / 1e9 s, t0_ns the earliest IMU "
                "timestamp (the file's absolute ns, e.g. Unix epoch for EuRoC)",
        "file_units": {"t": "ns", "gyr": "rad/s", "acc": "m/s^2"},
        "frame": "IMU frame S (as in the file; sensor.yaml T_BS not applied)",
        "sensor_yaml": info,
        "repairs": notes,
        "notes": facts,
    }
    rec_truth = None
    if truth is not False:
        tpath = _find_truth(path) if truth is True else Path(truth)
        if tpath is None:
            facts.append(f"{src}: no ground truth beside it (looked for ../"
                         f"{'/data.csv, ../'.join(TRUTH_FOLDERS)}/data.csv)")
        else:
            if not tpath.is_file():
                raise ReadError("ground-truth file not found", path=tpath)
            rec_truth = _truth_on_samples(t, gyr_c, acc_c, valid, tpath, t0_ns, meta, notes)
    sensor = str(info.get("comment", "")) or f"ASL {path.parent.name}"
    return Recording(t=t, gyr=gyr_c, acc=acc_c, sensor=sensor, source=src, truth=rec_truth,
                     valid=valid, meta=meta)


def _truth_on_samples(t: np.ndarray, gyr: np.ndarray, acc: np.ndarray, valid: np.ndarray,
                      tpath: Path, t0_ns: int, meta: dict[str, object], notes: list[str]
                      ) -> Truth:
    tr, _ = _read_truth(tpath, t0_ns)
    notes += tr.notes
    pos, pos_ok, quat, quat_ok = _onto_samples(t, tr)
    extra: dict[str, object] = {"t": tr.t, "t_ns": tr.ns, "pos": tr.pos, "valid": tr.valid,
                                "source": str(tpath), "kind": tr.kind, "layout": tr.layout}
    if tr.quat is not None:
        extra["quat_wxyz"] = tr.quat
    extra.update(tr.extra)
    if tr.kind == "leica0":
        extra["body"] = "the Leica prism (lever arm to the IMU in leica0/sensor.yaml, not applied)"
    else:
        extra["body"] = "the IMU frame S"
    rate = float(1.0 / np.median(np.diff(tr.t))) if len(tr.t) > 1 else float("nan")
    meta.update({"truth_source": str(tpath), "truth_layout": tr.layout,
                 "truth_rate_hz": rate, "truth_frame": FRAME,
                 "truth_coverage": float(pos_ok.mean()) if len(pos_ok) else 0.0})
    if quat is not None and quat_ok is not None:
        meta["truth_checks"] = _checks(t, gyr, acc, valid, quat, quat_ok, tr, notes)
    if not pos_ok.any():
        _note(notes, f"{tpath}: the ground truth ({tr.t[0]:.3f}…{tr.t[-1]:.3f} s) does not "
                     f"overlap the IMU's {t[0]:.3f}…{t[-1]:.3f} s; every truth sample is "
                     f"marked invalid")
    return Truth(quat_wxyz=quat, quat_valid=quat_ok, pos=pos, pos_valid=pos_ok,
                 pos_frame=FRAME, extra=extra, heading_known=False)


def _imu_t0_ns(truth_path: Path, notes: list[str]) -> int | None:
    """The earliest timestamp of ``../imu0/data.csv`` beside a ground-truth file, if any."""
    mav = truth_path.parent.parent
    for name in ("data.csv", "data.csv.gz"):
        p = mav / "imu0" / name
        if p.is_file():
            try:
                return int(_read_table(p, _IMU, (), _IMU_HEADER).ns.min())
            except (ReadError, OSError) as e:
                notes.append(f"{p}: not usable as the time origin ({e}); the ground truth's "
                             f"own first timestamp is used")
    return None


def _read_trajectory(path: Path) -> Recording:
    """A ground-truth file alone, as a trajectory Recording (module docstring)."""
    facts: list[str] = []
    t0 = _imu_t0_ns(path, facts)
    tr, t0_ns = _read_truth(path, t0)
    n = len(tr.t)
    quat_ok = None if tr.quat is None else tr.valid & np.isfinite(tr.quat).all(axis=1)
    extra: dict[str, object] = {"kind": tr.kind, "layout": tr.layout, "t_ns": tr.ns}
    extra.update(tr.extra)
    truth = Truth(quat_wxyz=tr.quat, quat_valid=quat_ok, pos=tr.pos,
                  pos_valid=tr.valid & np.isfinite(tr.pos).all(axis=1), pos_frame=FRAME,
                  extra=extra, heading_known=False)
    origin = ("the earliest timestamp of ../imu0/data.csv" if t0 is not None else
              "the ground truth's earliest timestamp (no ../imu0/data.csv)")
    facts.append(f"ASL ground truth ({tr.layout}): no inertial readings; gyr/acc are NaN and "
                 f"valid is False everywhere; the poses are in truth")
    meta: dict[str, object] = {
        "format": FORMAT, "kind": "trajectory", "t0_ns": t0_ns,
        "time": f"relative: t = (timestamp_ns - t0_ns) / 1e9 s, t0_ns {origin}",
        "file_units": {"t": "ns", "pos": "m"}, "truth_frame": FRAME,
        "repairs": tr.notes, "notes": facts,
    }
    nan3 = np.full((n, 3), np.nan)
    return Recording(t=tr.t, gyr=nan3, acc=nan3.copy(), source=str(path), truth=truth,
                     valid=np.zeros(n, dtype=bool), meta=meta)
