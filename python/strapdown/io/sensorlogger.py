"""Sensor Logger (Kelvin Choi, iOS and Android) recordings: the "zipped CSV" export.

The zip holds one CSV per sensor (possibly inside one folder), each with a header naming its
columns, ``time`` first: Unix epoch **integer nanoseconds**, then ``seconds_elapsed`` (s since
the recording's start button; may be negative for readings buffered before it), then the
values::

    Accelerometer.csv             time,seconds_elapsed,z,y,x     without gravity (see below)
    TotalAcceleration.csv         time,seconds_elapsed,z,y,x     with gravity (Android)
    Gravity.csv                   time,seconds_elapsed,z,y,x     the OS's gravity estimate
    AccelerometerUncalibrated.csv time,seconds_elapsed,z,y,x     raw, with gravity
    Gyroscope.csv, GyroscopeUncalibrated.csv                     rad/s
    Magnetometer.csv, MagnetometerUncalibrated.csv               µT
    Barometer.csv                 time,seconds_elapsed,relativeAltitude,pressure   m, mbar
    Orientation.csv               time,seconds_elapsed,qz,qy,qx,qw,roll,pitch,yaw  the phone's
    Metadata.csv                  version, device name, recording time, platform (iOS/Android)

Columns are found by name, so their order does not matter. The recording's samples are the
accelerometer's (``base="gyr"``: the gyroscope's); the other sensors are interpolated onto them
and the samples trimmed to the span accelerometer and gyroscope cover
(:func:`strapdown.io._phone.merge_onto_base`).

Units and signs, per platform (``platform=`` overrides ``Metadata.csv``; without either, an
export with ``TotalAcceleration.csv`` is taken to be Android's, anything else is an error):

* ``Accelerometer.csv`` is acceleration **without gravity** on both platforms (Android's linear
  acceleration, iOS's CoreMotion ``userAcceleration``), in m/s²; ``Gravity.csv`` in m/s².
  Android writes its sensor convention (a phone flat on a table: gravity +z). iOS writes
  CoreMotion's, **the opposite sign on all three axes** (flat: gravity −z), unless the app's
  "Standardise Units & Frames" setting was on (then Android's convention and m/s²).
* ``AccelerometerUncalibrated.csv``: m/s² on Android; on iOS in g (standard gravity) and
  CoreMotion's sign (flat: z = −1 g) unless standardised.
* Gyroscope (rad/s) and magnetometer (µT) readings agree across platforms; the barometer's
  ``pressure`` is in mbar = hPa.

strapdown's specific force (+g on the up axis at rest) is, in m/s²: Android
``TotalAcceleration`` or ``AccelerometerUncalibrated`` as written, or ``Accelerometer +
Gravity`` (gravity added back, a RepairWarning); iOS ``−(Accelerometer + Gravity)``
(RepairWarning) or ``−AccelerometerUncalibrated · g₀``. ``acc_source=`` picks one of
``"total"``, ``"sum"`` (linear + gravity), ``"uncalibrated"``; ``"auto"`` takes the first
present in that order. An export with only ``Accelerometer.csv`` (gravity removed) cannot feed
an orientation filter and is refused, saying which sensor to enable. The acceleration unit of
the gravity-bearing files is checked on the data: a median magnitude near 1 is g, near 9.8 is
m/s² (a RepairWarning when that contradicts the documented unit; the gravity-free
``Accelerometer.csv`` is taken in the unit its ``Gravity.csv`` turned out to have). Axes: the
device frame both platforms share (x right, y up along the screen, z out of the screen).

Time: ``t`` is s since ``meta["t0_ns"]``, the ``time`` (Unix ns) of the base sensor's first
reading; the subtraction is done on the int64 nanoseconds, so ``t`` keeps the file's ns.
Unix ns of a sample: ``t0_ns + round(t·1e9)``; the file's ``seconds_elapsed`` is ``t +
meta["time"]["seconds_elapsed_at_t0"]`` (to its float precision).

The phone's own orientation (``Orientation.csv``) is **the phone's estimate, not ground
truth**: kept in ``truth.extra`` as ``"phone_quat_file_wxyz"`` (the file's ``qw, qx, qy, qz``
slerped onto the samples, as stored), ``"phone_t"`` / ``"phone_quat_file_raw_wxyz"`` /
``"phone_roll_pitch_yaw_rad"`` (on its own stamps) and, when the data settle its convention,
``"phone_quat_wxyz"`` sensor → ENU with ``"phone_quat_valid"``. The convention is checked, not
assumed: whichever of ``q`` or its conjugate turns the measured specific force onto +z is the
sensor → reference rotation (else nothing is converted); the reference frame's heading axes
come from the magnetometer turned into it (north along +y: ENU; along +x: the
"x-north-z-vertical" frame, NWU), else, on iOS, from the maintainer's word that the iPhone uses
CoreMotion's ``XTrueNorthZVertical`` (x true north, z up: NWU); Android without a magnetometer:
not converted. ``truth.extra["phone_orientation_check"]`` holds the figures.

Sources checked (``search`` tool): the app's documentation repository
tszheichoi/awesome-sensor-logger — ``UNITS.md`` (time in ns since epoch, seconds_elapsed,
m/s² with g = 9.80665, Accelerometer without gravity and TotalAcceleration with it on Android,
"On iOS, only Accelerometer.csv is logged", uncalibrated acceleration in g on iOS, rad/s, µT,
mbar), ``COORDINATES.md`` and ``CROSSPLATFORM.md`` (the sign difference on all three axes,
gravity −z on iOS and +z on Android when flat, gyroscope consistent, "x-north-z-vertical"
orientation frame, "Standardise Units & Frames"), ``README.md`` (the zip export, Metadata.csv's
fields, the JSON export's ``time, seconds_elapsed, z, y, x`` order), issue #2 (an iPhone flat
reads z = −9.8 m/s²) and issue #67 (the maintainer: ``Orientation.csv`` on the iPhone comes from
CMMotionManager with ``CMAttitudeReferenceFrameXTrueNorthZVertical``); the
``time,seconds_elapsed,qz,qy,qx,qw,roll,pitch,yaw`` and ``time,seconds_elapsed,z,y,x`` headers
as quoted by several public converters. Not confirmed: ``Metadata.csv``'s exact column names
(read loosely: a column containing "platform", one containing "standardis"); whether iOS
exports carry a TotalAcceleration.csv (the docs say not; if there is one it is taken to have
iOS's sign like the others); the magnetometer's sign on iOS (taken as Android's); Android's
orientation frame (left to the magnetometer check).
"""

from __future__ import annotations

import csv
import io
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..recording import Recording, Truth
from ..rotations import convert_orientation, quat_conj, quat_rotate
from ._clean import (
    clean_time_series,
    column_floats,
    column_ns,
    ends_line,
    shorten,
    split_fields,
)
from ._common import G0, ReadError, repair
from ._phone import (
    ZIP_ERRORS,
    ZIP_MAGIC,
    Stream,
    add_gravity,
    inertial_on_base,
    member_text,
    merge_onto_base,
    open_zip,
)

__all__ = ["DESCRIPTION", "FORMAT", "read", "sniff"]

FORMAT = "sensorlogger"
DESCRIPTION = ("Sensor Logger zipped-CSV export (Accelerometer.csv, Gyroscope.csv, … with "
               "'time' in Unix ns), iOS or Android")

#: File (lower-case stem) → what it holds.
_FILES = {"accelerometer": "lin", "totalacceleration": "total", "gravity": "grav",
          "accelerometeruncalibrated": "raw_acc", "gyroscope": "gyr",
          "gyroscopeuncalibrated": "gyr_raw", "magnetometer": "mag",
          "magnetometeruncalibrated": "mag_raw", "barometer": "baro", "orientation": "ori"}
_HEADER_START = "time,seconds_elapsed"
_ACC_SOURCES = ("total", "sum", "uncalibrated")


def _stem(member: str) -> str:
    base = member.replace("\\", "/").rsplit("/", 1)[-1]
    return base.rsplit(".", 1)[0].lower() if base.lower().endswith(".csv") else ""


def _csv_members(zf: zipfile.ZipFile) -> dict[str, list[str]]:
    """Folder → its CSV members; a zip may hold the recording at its root or in a folder."""
    out: dict[str, list[str]] = {}
    for n in zf.namelist():
        if _stem(n) and not n.replace("\\", "/").split("/")[-1].startswith("._"):
            out.setdefault(n.replace("\\", "/").rsplit("/", 1)[0] if "/" in n else "", []
                           ).append(n)
    return out


def sniff(path: Path, head: bytes) -> bool:
    """True for a zip holding a Sensor Logger sensor CSV (``Gyroscope.csv``,
    ``Accelerometer.csv``, … with a ``time,seconds_elapsed`` header) or for one such CSV."""
    if head.startswith(ZIP_MAGIC):
        try:
            zf = open_zip(path)
            if zf is None:
                return False
            for members in _csv_members(zf).values():
                for n in members:
                    if _stem(n) in _FILES:
                        try:
                            with zf.open(n) as f:
                                first = f.read(200).decode("utf-8", errors="replace")
                        except ZIP_ERRORS:
                            continue  # one damaged member must not hide the rest: read names it
                        if first.lstrip("\ufeff").lower().startswith(_HEADER_START):
                            return True
        except (ReadError, *ZIP_ERRORS):
            return False
        return False
    first = head.split(b"\n", 1)[0].decode("utf-8", errors="replace").lstrip("\ufeff")
    return first.strip().lower().startswith(_HEADER_START + ",")


# ---------------------------------------------------------------- one sensor file


def _table(text: str, label: str, want: tuple[str, ...], notes: list[str],
           optional: tuple[str, ...] = ()
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None]:
    """``(ns (N,) int64, values (N, len(want) + len(optional)), file lines (N,),
    seconds_elapsed of the first row or None)`` of one sensor CSV; ``want`` are the value
    columns needed, by name, ``optional`` columns read when present (else NaN)."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise ReadError("the file is empty (expected a 'time,seconds_elapsed,…' header)",
                        path=label)
    names = [c.strip().strip('"').lower() for c in lines[0].lstrip("\ufeff").split(",")]
    missing = [c for c in ("time", *want) if c not in names]
    if missing:
        raise ReadError(f"no {', '.join(repr(m) for m in missing)} column; header "
                        f"{shorten(lines[0], 80)}, expected time, seconds_elapsed, "
                        f"{', '.join(want)}", path=label, line=1)
    rows, numbers = [], []
    for i, ln in enumerate(lines[1:], start=2):
        if ln.strip():
            rows.append(ln)
            numbers.append(i)
    nf = len(names)
    tokens, lno, n = split_fields(rows, ",", nf, source=label,
                                  line_numbers=np.asarray(numbers, dtype=np.int64),
                                  last_line=len(lines), text_ends_line=ends_line(text))
    notes.extend(n)
    tokens = [tok if tok.strip() else "NaN" for tok in tokens]
    ns = column_ns(tokens, nf, names.index("time"), name="time", source=label,
                   line_numbers=lno, what="integer nanoseconds since the Unix epoch")
    cols = [column_floats(tokens, nf, names.index(c), name=c, source=label, line_numbers=lno)
            if c in names else np.full(len(ns), np.nan) for c in (*want, *optional)]
    vals = np.column_stack(cols) if cols else np.zeros((len(ns), 0))
    elapsed = None
    if "seconds_elapsed" in names and len(ns):
        e = column_floats(tokens, nf, names.index("seconds_elapsed"), name="seconds_elapsed",
                          source=label, line_numbers=lno)
        elapsed = float(e[int(np.argmin(ns))])
    return ns, vals, lno, elapsed


def _metadata(text: str) -> dict[str, str]:
    rows = list(csv.reader(io.StringIO(text)))
    if len(rows) < 2:
        return {}
    return {k.strip().lower(): v.strip() for k, v in zip(rows[0], rows[1], strict=False)}


def _accel_unit(v: np.ndarray, documented: str, label: str, notes: list[str]) -> str:
    """g or m/s² for a file holding gravity, from its median magnitude."""
    norm = np.linalg.norm(v, axis=1)
    norm = norm[np.isfinite(norm)]
    if not len(norm):
        return documented
    med = float(np.median(norm))
    found = "g" if 0.5 < med < 2.0 else "m/s^2" if 5.0 < med < 20.0 else documented
    if found != documented:
        repair(notes, f"{label}: documented in {documented}, but its median magnitude is "
                      f"{med:.3g}: read as {found}")
    return found


# ---------------------------------------------------------------- reading


def read(path: Path, *, platform: str = "auto", standardised: bool | None = None,
         acc_source: str = "auto", base: str = "acc") -> Recording:
    """Read a Sensor Logger zip export into a :class:`Recording` (module docstring).

    ``platform``: ``"auto"`` (``Metadata.csv``), ``"ios"`` or ``"android"``; ``standardised``:
    whether "Standardise Units & Frames" was on (None: from ``Metadata.csv`` if it says, else
    off, the app's default); ``acc_source``: ``"auto"``, ``"total"``, ``"sum"`` or
    ``"uncalibrated"``; ``base``: ``"acc"`` or ``"gyr"``. ``meta["file_units"]`` gives the
    file's units, ``meta["time"]`` the time origin, ``meta["platform"]`` what was used.
    """
    platform = platform.lower()
    if platform not in ("auto", "ios", "android"):
        raise ValueError(f"sensorlogger.read: platform must be 'auto', 'ios' or 'android', "
                         f"not {platform!r}")
    if acc_source not in ("auto", *_ACC_SOURCES):
        raise ValueError(f"sensorlogger.read: acc_source must be 'auto' or one of "
                         f"{', '.join(_ACC_SOURCES)}, not {acc_source!r}")
    if base not in ("acc", "gyr"):
        raise ValueError(f"sensorlogger.read: base must be 'acc' or 'gyr', not {base!r}")
    path = Path(path)
    name = str(path)
    zf = open_zip(path)
    if zf is None:
        stem = path.name.split(".", 1)[0]
        raise ReadError(f"a single Sensor Logger file ({stem}) holds one sensor; load the "
                        f"recording's zip export (Accelerometer/Gravity/Gyroscope/… CSVs in "
                        f"one file) instead", path=name)
    folders = {d: m for d, m in _csv_members(zf).items()
               if any(_stem(n) in ("gyroscope", "gyroscopeuncalibrated") for n in m)}
    if len(folders) > 1:
        raise ReadError(f"the archive holds {len(folders)} recordings (folders "
                        f"{', '.join(sorted(folders))}); expected one per file", path=name)
    members = next(iter(folders.values()), next(iter(_csv_members(zf).values()), []))
    files = {_stem(n): n for n in members}
    notes: list[str] = []
    facts: list[str] = []
    meta_md = _metadata(member_text(zf, files["metadata"], path)) if "metadata" in files else {}

    plat, plat_how = _platform(platform, meta_md, files, name)
    std = standardised
    std_how = "option"
    if std is None:
        key = next((k for k in meta_md if "standardis" in k or "standardiz" in k), None)
        std = key is not None and meta_md[key].strip().lower() in ("true", "1", "yes", "on")
        std_how = f"Metadata.csv {key}" if key else "default (off)"
    ios_frame = plat == "ios" and not std
    sign = -1.0 if ios_frame else 1.0

    def load(stem: str, want: tuple[str, ...], optional: tuple[str, ...] = ()
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None, str]:
        label = f"{name}:{files[stem]}"
        ns, v, lno, el = _table(member_text(zf, files[stem], path), label, want, notes,
                                optional)
        return ns, v, lno, el, label

    def empty(stem: str) -> bool:
        """An optional sensor's CSV with no line at all (the app wrote the file but no
        header): dropped with a RepairWarning rather than refusing the whole export."""
        if member_text(zf, files[stem], path).strip():
            return False
        repair(notes, f"{name}:{files[stem]} is empty; that sensor is left out")
        return True

    xyz = ("x", "y", "z")
    raw: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, float | None, str]] = {}
    units: dict[str, str] = {}
    have = {_FILES[s] for s in files if s in _FILES}
    choice = _acc_choice(acc_source, have, name, plat)
    if choice == "total":
        ns, v, lno, el, label = load("totalacceleration", xyz)
        u = _accel_unit(v, "m/s^2", label, notes)
        raw["acc"] = (ns, sign * v * (G0 if u == "g" else 1.0), lno, el, label)
        units["acc"] = u
    elif choice == "uncalibrated":
        ns, v, lno, el, label = load("accelerometeruncalibrated", xyz)
        u = _accel_unit(v, "g" if ios_frame else "m/s^2", label, notes)
        raw["acc"] = (ns, sign * v * (G0 if u == "g" else 1.0), lno, el, label)
        units["acc"] = u
    else:
        gns, gv, glno, gel, glabel = load("gravity", xyz)
        u = _accel_unit(gv, "m/s^2", glabel, notes)
        k = sign * (G0 if u == "g" else 1.0)
        ns, v, lno, el, label = load("accelerometer", xyz)
        raw["lin"] = (ns, v * k, lno, el, label)
        raw["grav"] = (gns, gv * k, glno, gel, glabel)
        units["acc"] = u
    gstem = "gyroscope" if "gyroscope" in files else "gyroscopeuncalibrated"
    if gstem not in files:
        raise ReadError(f"no Gyroscope.csv (files: {', '.join(sorted(files)) or 'none'}); "
                        f"enable the Gyroscope sensor in Sensor Logger", path=name)
    raw["gyr"] = load(gstem, xyz)
    units["gyr"] = "rad/s"
    mstem = next((s for s in ("magnetometer", "magnetometeruncalibrated") if s in files), None)
    if mstem and not empty(mstem):
        raw["mag"] = load(mstem, xyz)
        units["mag"] = "uT"
    if "barometer" in files and not empty("barometer"):
        ns, v, lno, el, label = load("barometer", ("pressure",))
        med = float(np.nanmedian(v)) if np.isfinite(v).any() else float("nan")
        if 30.0 < med < 110.0:  # kPa, as the watch's barometer writes by default
            repair(notes, f"{label}: median pressure {med:.4g} looks like kPa, not the "
                          f"documented mbar; multiplied by 10")
            v = v * 10.0
            units["pressure"] = "kPa"
        else:
            units["pressure"] = "mbar"
        raw["pressure"] = (ns, v, lno, el, label)
    ori_euler = None
    if "orientation" in files and not empty("orientation"):
        ns, v, lno, el, label = load("orientation", ("qw", "qx", "qy", "qz"),
                                     ("roll", "pitch", "yaw"))
        v, ori_euler = v[:, :4], v[:, 4:]
        nq = np.linalg.norm(v, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.where(nq > 0.5, v / nq, np.nan)  # not a rotation: missing, flagged below
        raw["ori"] = (ns, v, lno, el, label)

    base_key = "acc" if base == "acc" and "acc" in raw else "lin" if base == "acc" else "gyr"
    t0_ns = int(raw[base_key][0].min()) if len(raw[base_key][0]) else 0
    elapsed0 = raw[base_key][3]
    streams: dict[str, Stream] = {}
    for kind, (ns, v, lno, _, label) in raw.items():
        t = (ns - t0_ns).astype(np.float64) / 1e9
        ch: dict[str, np.ndarray | None] = {kind: v}
        if kind == "ori" and ori_euler is not None:
            ch["euler"] = ori_euler
        tc, chc, ok, n = clean_time_series(t, ch, source=label, line_numbers=lno)
        notes.extend(n)
        vc = chc[kind]
        assert vc is not None
        if kind == "ori":
            ori_euler = chc.get("euler")
        if len(tc) < 2:
            if kind in ("acc", "lin", "grav", "gyr"):
                raise ReadError(f"fewer than 2 readings in {label}", path=name)
            repair(notes, f"{label}: {len(tc)} usable reading(s); that sensor is left out")
            continue
        streams[kind] = Stream(label, tc, vc, ok)
    if "lin" in streams:
        streams["acc"] = add_gravity(streams.pop("lin"), streams.pop("grav"), name, notes)
    t, onto, trim = merge_onto_base(streams, base=base, required=("acc", "gyr"), source=name,
                                    notes=notes, quat_kinds=("ori",))
    acc, gyr, mag, pressure, valid = inertial_on_base(onto, base, name, facts)
    truth = None
    if "ori" in onto:
        extra = _phone_extra(streams["ori"], onto["ori"], ori_euler, acc, mag, plat, std)
        truth = Truth(extra=extra)
    sources = {k: s.label for k, s in streams.items()}
    meta: dict[str, Any] = {
        "format": FORMAT, "metadata": meta_md, "platform": plat, "platform_from": plat_how,
        "standardised": std, "standardised_from": std_how, "base": base,
        "acc_source": {"total": "TotalAcceleration.csv",
                       "uncalibrated": "AccelerometerUncalibrated.csv",
                       "sum": "Accelerometer.csv + Gravity.csv"}[choice],
        "sign": ("iOS CoreMotion convention: accelerations negated" if ios_frame else
                 "Android convention, as written"),
        "file_units": {"t": "ns (Unix epoch)", **units},
        "t0_ns": t0_ns,
        "time": {"origin": f"s since t0_ns = {t0_ns} ns (Unix epoch), the first {base} "
                           f"reading; Unix ns = t0_ns + round(t*1e9)",
                 "t0_ns": t0_ns, "seconds_elapsed_at_t0": elapsed0},
        "gyr_calibrated": gstem == "gyroscope",
        "mag_calibrated": None if mstem is None else mstem == "magnetometer",
        "sources": sources,
        "rates_hz": {k: (1.0 / s.period if s.period > 0 else float("nan"))
                     for k, s in streams.items()},
        "axes": "device frame (x right, y up along the screen, z out of it), both platforms",
        "resampling": f"samples = {base} readings; other sensors linearly interpolated onto "
                      f"them (orientation: slerp); no extrapolation",
        "trim": trim, "repairs": notes, "notes": facts,
        "other_files": sorted(s for s in files if s not in _FILES and s != "metadata"),
    }
    sensor = meta_md.get("device name", "") or meta_md.get("devicename", "")
    return Recording(t=t, gyr=np.ascontiguousarray(gyr), acc=np.ascontiguousarray(acc),
                     mag=mag, pressure=pressure, sensor=sensor, source=name, truth=truth,
                     valid=valid, meta=meta)


def _platform(option: str, meta_md: dict[str, str], files: dict[str, str], name: str
              ) -> tuple[str, str]:
    if option != "auto":
        return option, "option"
    key = next((k for k in meta_md if "platform" in k), None)
    if key is not None:
        v = meta_md[key].lower()
        if "ios" in v or "iphone" in v:
            return "ios", f"Metadata.csv {key}"
        if "android" in v:
            return "android", f"Metadata.csv {key}"
    if "totalacceleration" in files:
        return "android", "TotalAcceleration.csv present (iOS exports have none)"
    raise ReadError("cannot tell an iOS from an Android recording (no Metadata.csv naming the "
                    "platform, no TotalAcceleration.csv), and their acceleration signs differ; "
                    "pass platform='ios' or 'android'", path=name)


def _acc_choice(option: str, have: set[str], name: str, plat: str) -> str:
    ok = {"total": "total" in have, "sum": {"lin", "grav"} <= have,
          "uncalibrated": "raw_acc" in have}
    if option != "auto":
        if not ok[option]:
            need = {"total": "TotalAcceleration.csv", "sum": "Accelerometer.csv and Gravity.csv",
                    "uncalibrated": "AccelerometerUncalibrated.csv"}[option]
            raise ReadError(f"acc_source={option!r} needs {need}", path=name)
        return option
    for c in _ACC_SOURCES:
        if ok[c]:
            return c
    if "lin" in have:
        enable = ("Total Acceleration or Gravity (or the uncalibrated accelerometer)"
                  if plat == "android" else "Gravity (or the uncalibrated accelerometer)")
        raise ReadError(f"only Accelerometer.csv, which is acceleration without gravity: it "
                        f"cannot feed an orientation filter. Record again with {enable} "
                        f"enabled in Sensor Logger, so the export holds "
                        f"{'TotalAcceleration.csv or ' if plat == 'android' else ''}"
                        f"Gravity.csv to add back", path=name)
    raise ReadError("no accelerometer file (expected TotalAcceleration.csv, Accelerometer.csv "
                    "with Gravity.csv, or AccelerometerUncalibrated.csv)", path=name)


def _phone_extra(s: Stream, on_t: tuple[np.ndarray, np.ndarray], euler: np.ndarray | None,
                 acc: np.ndarray, mag: np.ndarray | None, plat: str, std: bool
                 ) -> dict[str, Any]:
    """truth.extra for Orientation.csv, with the convention check (module docstring)."""
    q, ok = on_t
    extra: dict[str, Any] = {
        "phone_t": s.t, "phone_quat_file_raw_wxyz": s.v, "phone_quat_file_wxyz": q,
        "phone_roll_pitch_yaw_rad": euler,
        "phone_quat_note": "the phone's own orientation estimate (Sensor Logger "
                           "Orientation.csv, qw qx qy qz as stored), not ground truth",
    }
    check: dict[str, Any] = {}
    extra["phone_orientation_check"] = check
    fin = ok & np.isfinite(acc).all(axis=1)
    norm = np.linalg.norm(np.where(fin[:, None], acc, 0.0), axis=1)
    sel = fin & (np.abs(norm - G0) < 1.5)
    if sel.sum() < 10:
        check["result"] = "too few samples near 1 g to check the convention; not converted"
        return extra
    up = acc[sel] / norm[sel, None]
    cands = {"as stored": q, "conjugated": quat_conj(np.where(ok[:, None], q, 1.0))}
    err = {}
    for key, c in cands.items():
        z = quat_rotate(c[sel], up)[:, 2]
        err[key] = float(np.degrees(np.median(np.arccos(np.clip(z, -1.0, 1.0)))))
    check["gravity_to_z_median_deg"] = err
    best = min(err, key=lambda k: err[k])
    other = max(err, key=lambda k: err[k])
    if not (err[best] < 10.0 and err[other] > 20.0):
        check["result"] = "neither q nor its conjugate turns the specific force up; not converted"
        return extra
    c = cands[best]
    frame: str | None = None
    if mag is not None:
        selm = sel & np.isfinite(mag).all(axis=1)
        if selm.sum() >= 10:
            m = quat_rotate(c[selm], mag[selm])
            h = m[:, :2] / np.maximum(np.linalg.norm(m[:, :2], axis=1, keepdims=True), 1e-12)
            phi = math.degrees(math.atan2(float(h[:, 1].mean()), float(h[:, 0].mean())))
            check["magnetic_north_azimuth_from_x_deg"] = phi
            frame = "ENU" if abs(phi - 90.0) < 45.0 else "NWU" if abs(phi) < 45.0 else None
            check["frame_from"] = "magnetometer"
    elif plat == "ios" and not std:
        frame, check["frame_from"] = "NWU", "maintainer: XTrueNorthZVertical (x north, z up)"
    if frame is None:
        check["result"] = (f"the file's q is sensor → reference ({best}); reference heading axes "
                           f"not determined; not converted")
        return extra
    enu = c if frame == "ENU" else convert_orientation(np.where(ok[:, None], c, 1.0), frame,
                                                       "ENU")
    extra["phone_quat_wxyz"] = np.where(ok[:, None], enu, np.nan)
    extra["phone_quat_valid"] = ok.copy()
    check["result"] = f"q {best} is sensor → {frame}; converted to sensor → ENU"
    extra["phone_quat_note"] += f"; phone_quat_wxyz: {check['result']}"
    return extra
