"""Microsoft Indoor Location Competition 2.0 traces (one walk per ``.txt``).

Tab-separated, Unix time in ms first, then the line type and its values; ``#`` header lines
hold ``key:value`` pairs (``startTime``, ``SiteID``, ``FloorName``, ``Brand``, ``Model``, one
line per sensor ``type:1 name:... vendor:...``, ``endTime``)::

    1574559529296	TYPE_ACCELEROMETER	-1.1243744	0.8720703	16.005356	2
    1574559529296	TYPE_GYROSCOPE	-1.0508118	-0.024795532	-0.06768799	3
    1574559529296	TYPE_MAGNETIC_FIELD	-6.2911987	30.014038	-25.370789	3
    1574559529296	TYPE_ROTATION_VECTOR	0.037040178	0.033324633	-0.12686256	3
    1574559529175	TYPE_WAYPOINT	75.19962	91.212906

Values are Android's (m/s², rad/s, µT; the rotation vector is device → ENU) and the last
field of a sensor line is its accuracy. In the shared traces all four sensors are stamped
with the same millisecond, ~50 Hz; the recording's samples are the accelerometer's and the
others are interpolated onto them (an identity when the stamps agree). Other line types
(uncalibrated sensors, Wi-Fi, beacons) are counted in ``meta["other_lines"]``, not read.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np

from ..recording import Checkpoints, Recording, Truth
from ._android import last_line, rotation_vector_quat, split_group
from ._clean import (
    GAP_FACTOR,
    RepairWarning,
    clean_time_series,
    column_floats,
    common_span,
    ends_line,
    interpolate_onto,
    shorten,
    slerp_onto,
)
from ._common import ReadError, decode_text, read_bytes

__all__ = ["DESCRIPTION", "FORMAT", "floor_number", "read", "sniff"]

FORMAT = "msindoor"
DESCRIPTION = "Microsoft Indoor Location Competition 2.0 trace (tab-separated, Unix ms)"

_SENSORS = {"TYPE_ACCELEROMETER": "acc", "TYPE_GYROSCOPE": "gyr",
            "TYPE_MAGNETIC_FIELD": "mag", "TYPE_ROTATION_VECTOR": "rv"}
_ANDROID_TYPE = {"1": "acc", "4": "gyr", "2": "mag", "11": "rv"}
_LINE_RE = re.compile(r"^\d{10,}\tTYPE_[A-Z_0-9]+\t")


def floor_number(name: str) -> int | None:
    """Floor level of a floor name, ground floor 0 (the competition's own mapping):
    ``F1``/``1F``/``L1`` → 0, ``F2`` → 1, ``B1``/``1B`` → −1, ``G``/``GF`` → 0; None if the
    name is not one of these forms."""
    s = name.strip().upper()
    if s in ("G", "GF", "GROUND"):
        return 0
    m = re.fullmatch(r"(?:[FL](\d+)|(\d+)F)", s)
    if m:
        return int(m.group(1) or m.group(2)) - 1
    m = re.fullmatch(r"(?:B(\d+)|(\d+)B)", s)
    if m:
        return -int(m.group(1) or m.group(2))
    return None


def sniff(path: Path, head: bytes) -> bool:
    """True for a ``#\\tstartTime:`` header or data lines ``<unix ms>\\tTYPE_...\\t``."""
    text = head.decode("utf-8", errors="replace").removeprefix("\ufeff")  # BOM allowed
    if text.startswith("#\tstartTime:") or text.startswith("# startTime:"):
        return True
    rows = [ln for ln in text.splitlines()[:50] if ln and not ln.startswith("#")][:-1]
    return len(rows) >= 3 and all(_LINE_RE.match(r) for r in rows)


def _header(lines: list[str]) -> tuple[dict[str, str], dict[str, dict[str, str]]]:
    info: dict[str, str] = {}
    sensors: dict[str, dict[str, str]] = {}
    for ln in lines:
        if not ln.startswith("#"):
            continue
        pairs = {}
        for part in ln[1:].split("\t"):
            if ":" in part:
                k, v = part.split(":", 1)
                pairs[k.strip()] = v.strip()
        if "type" in pairs:
            kind = _ANDROID_TYPE.get(pairs["type"])
            if kind:
                sensors[kind] = pairs
        else:
            info.update(pairs)
    return info, sensors


def read(path: Path) -> Recording:
    """Read a Microsoft indoor-location trace into a :class:`Recording`.

    ``t`` Unix time in s (float64), samples = the accelerometer's; gyr rad/s, acc m/s², mag µT
    (the calibrated ``TYPE_MAGNETIC_FIELD``). Ground truth: ``truth.checkpoints`` from the
    ``TYPE_WAYPOINT`` lines (``pos`` (K, 2) m in the floor map's frame, ``frame="map"``;
    ``floor`` from the header's ``FloorName`` or else the folder name, via
    :func:`floor_number`), and ``truth.extra["phone_quat_wxyz"]`` the phone's rotation vector
    as a quaternion device → ENU (``w = sqrt(1 − x² − y² − z²)``). ``meta`` keeps the header,
    the floor name, the map size from a ``floor_info.json`` beside the file, and repairs.
    """
    path = Path(path)
    name = str(path)
    text, _ = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    info, sensor_info = _header(lines)
    groups: dict[str, list[int]] = {}
    odd: list[int] = []  # neither a reading, a '#' line nor blank: damage (or a cut-off end)
    for i, ln in enumerate(lines):
        if ln and ln[0] != "#":
            parts = ln.split("\t", 2)
            if len(parts) > 1 and parts[1].startswith("TYPE_"):
                groups.setdefault(parts[1], []).append(i)
            elif ln.strip():
                odd.append(i)
    last = last_line(lines)
    ends = ends_line(text)
    if last and not text.endswith(("\n", "\r")) and (last - 1) not in odd:
        # a file cut off inside a line's type name leaves an unknown 'TYPE_ACC'
        tag = lines[last - 1].split("\t", 2)[1] if "\t" in lines[last - 1] else ""
        if tag in groups and tag not in _SENSORS and tag != "TYPE_WAYPOINT":
            groups[tag].remove(last - 1)
            if not groups[tag]:
                del groups[tag]
            odd.append(last - 1)
    for tag in ("TYPE_ACCELEROMETER", "TYPE_GYROSCOPE"):
        if len(groups.get(tag, ())) < 2:
            raise ReadError(f"no {tag} lines (found {len(groups.get(tag, ()))}); expected "
                            f"'<unix ms>\\t{tag}\\tx\\ty\\tz\\taccuracy'", path=name)
    notes: list[str] = []
    facts: list[str] = []
    if odd:
        msg = (f"{name}: {len(odd)} lines are not '<unix ms>\\tTYPE_…' readings or '#' header "
               f"lines, or are cut off at the end of the file (first at line {odd[0] + 1}: "
               f"{shorten(lines[odd[0]])}); ignored")
        notes.append(msg)
        warnings.warn(msg, RepairWarning, stacklevel=2)

    def table(tag: str, nf: int) -> tuple[list[str], np.ndarray]:
        tokens, lno, n = split_group(lines, groups[tag], "\t", nf, source=name, last=last,
                              text_ends_line=ends)
        notes.extend(n)
        return tokens, lno

    streams: dict[str, dict] = {}
    for tag, kind in _SENSORS.items():
        if tag not in groups:
            continue
        # the accuracy (6th field) is not read, but a line without it has lost a field:
        # reading the first 5 would shift a value into the wrong axis or keep a cut number
        tokens, lno = table(tag, 6)
        if len(tokens) < 12:
            continue

        def f(j: int, label: str, tokens=tokens, lno=lno, tag=tag) -> np.ndarray:
            return column_floats(tokens, 6, j, name=f"{tag} {label}", source=name,
                                 line_numbers=lno)

        t_ms = f(0, "timestamp")
        vals = np.column_stack([f(2, "x"), f(3, "y"), f(4, "z")])
        t, ch, ok, n = clean_time_series(t_ms / 1000.0, {kind: vals},
                                         source=f"{name} ({tag})", line_numbers=lno)
        notes.extend(n)
        streams[kind] = {"t": t, "v": ch[kind], "ok": ok,
                         "period": float(np.median(np.diff(t)))}

    for kind, tag in (("acc", "TYPE_ACCELEROMETER"), ("gyr", "TYPE_GYROSCOPE")):
        if kind not in streams:
            raise ReadError(f"fewer than 2 complete {tag} lines", path=name)
    tb = streams["acc"]["t"]
    start, stop, s_by, e_by = common_span({k: (s["t"][0], s["t"][-1])
                                           for k, s in streams.items()})
    keep = (tb >= start) & (tb <= stop)
    if keep.sum() < 2:
        raise ReadError("the sensors' time spans do not overlap", path=name)
    t = tb[keep]
    valid = streams["acc"]["ok"][keep].copy()

    def onto(kind: str, quat: bool = False) -> tuple[np.ndarray, np.ndarray]:
        s = streams[kind]
        fn = slerp_onto if quat else interpolate_onto
        return fn(t, s["t"], s["v"], s["ok"], GAP_FACTOR * s["period"])

    gyr, ok = onto("gyr")
    valid &= ok
    mag = None
    if "mag" in streams:
        mag, ok = onto("mag")
        valid &= ok
    extra: dict = {}
    if "rv" in streams:
        streams["rv"]["v"] = rotation_vector_quat(streams["rv"]["v"])
        extra["phone_quat_wxyz"], extra["phone_quat_valid"] = onto("rv", quat=True)
        extra["phone_quat_note"] = ("TYPE_ROTATION_VECTOR (x, y, z), w = sqrt(1 - x² - y² - "
                                    "z²): Hamilton, device → ENU")
    if (~valid).any():
        facts.append(f"{name}: {int((~valid).sum())} samples marked valid=False")

    floor_name = info.get("FloorName") or path.parent.name
    floor = floor_number(floor_name)
    if floor is None:
        facts.append(f"{name}: floor name {floor_name!r} not understood; checkpoint floors "
                     f"are unknown (None)")
    cp = None
    if "TYPE_WAYPOINT" in groups:
        tokens, lno = table("TYPE_WAYPOINT", 4)
        if tokens:
            def g(j: int, label: str) -> np.ndarray:
                return column_floats(tokens, 4, j, name=f"TYPE_WAYPOINT {label}",
                                     source=name, line_numbers=lno)

            tw = g(0, "timestamp") / 1000.0
            pos = np.column_stack([g(2, "x"), g(3, "y")])
            for label, v in (("timestamp", tw * 1000.0), ("x", pos[:, 0]), ("y", pos[:, 1])):
                bad = ~np.isfinite(v)
                if bad.any():  # a checkpoint has no validity flag: NaN would be silent
                    i = int(np.argmax(bad))
                    raise ReadError(f"waypoint {label} {float(v[i])!r} is not a finite number",
                                    path=name, line=int(lno[i]),
                                    column=f"TYPE_WAYPOINT {label}")
            cp = Checkpoints(t=tw, pos=pos, frame="map",
                             floor=None if floor is None else np.full(len(tw), floor))
            early = tw < t[0]
            if early.any():
                facts.append(
                    f"{name}: {int(early.sum())} waypoints precede the first sensor sample (by "
                    f"up to {float(t[0] - tw.min()):.3f} s; the trace's start point is logged "
                    f"before the sensors start)")
            if (tw > t[-1]).any():
                facts.append(f"{name}: {int((tw > t[-1]).sum())} waypoints follow the last "
                             f"sensor sample")
    map_info = {}
    fi = path.parent / "floor_info.json"
    if fi.is_file():
        try:
            mi = json.loads(fi.read_text(encoding="utf-8")).get("map_info", {})
            map_info = {"map_width_m": float(mi["width"]), "map_height_m": float(mi["height"])}
        except (ValueError, KeyError, TypeError) as e:
            msg = f"{fi}: not a floor_info.json with map_info width/height ({e}); ignored"
            notes.append(msg)
            warnings.warn(msg, RepairWarning, stacklevel=2)

    truth = Truth(checkpoints=cp, extra=extra) if (cp is not None or extra) else None
    sensor = " ".join(v for v in (info.get("Brand", ""), info.get("Model", "")) if v)
    meta = {
        "format": FORMAT, "header": info, "floor_name": floor_name, **map_info,
        "sensors": {k: " ".join(x for x in (v.get("name", ""), f"({v['vendor']})"
                                            if v.get("vendor") else "") if x)
                    for k, v in sensor_info.items()},
        "rates_hz": {k: 1.0 / s["period"] for k, s in streams.items() if s["period"] > 0},
        "repairs": notes, "notes": facts,
        "other_lines": {k: len(v) for k, v in groups.items()
                        if k not in _SENSORS and k != "TYPE_WAYPOINT"},
        "resampling": "samples = accelerometer readings; gyroscope and magnetometer linearly "
                      "interpolated onto them, rotation vector slerped; no extrapolation",
        "trim": {"start_s": float(start), "stop_s": float(stop), "start_limited_by": s_by,
                 "stop_limited_by": e_by, "dropped_at_start": int(np.argmax(keep)),
                 "dropped_at_end": int(len(keep) - 1 - np.flatnonzero(keep)[-1])},
        "file_units": {"t": "Unix ms", "acc": "m/s^2", "gyr": "rad/s", "mag": "uT"},
        # Android's calibrated gyroscope stream: the OS removes the offset.
        "gyr_calibrated": True,
    }
    return Recording(t=t, gyr=gyr, acc=streams["acc"]["v"][keep], mag=mag, sensor=sensor,
                     source=name, truth=truth, valid=valid, meta=meta)
