"""phyphox (RWTH Aachen) exports: the "CSV" export of an experiment, a zip, or one CSV of it.

An experiment's export holds one CSV per *export set* (named after the set) and, in a zip, the
files ``meta/device.csv`` (``"property","value"`` rows: phyphox version, device model, …) and
``meta/time.csv`` (``"event","experiment time","system time","system time text"``: when the
experiment was started / paused, as experiment seconds and Unix seconds). Every header is
quoted; the separator is ``,`` ``\\t`` or ``;`` and the decimal mark ``.`` or ``,`` (the five
"CSV (…)" choices of the export dialog); values are written in scientific notation with 10
significant digits, and a column shorter than the longest one of its set is padded with
``NaN`` (older versions: empty fields)::

    Raw Data.csv   "Acceleration with g" (built-in experiment)
      "Time (s)","Acceleration x (m/s^2)",…,"Acceleration z (m/s^2)","Absolute acceleration (m/s^2)"
    Raw Data.csv   "Linear Acceleration" ("Acceleration (without g)", gravity removed)
      "Time (s)","Linear Acceleration x (m/s^2)",…
    Raw Data.csv   "Gyroscope"      "Time (s)","Gyroscope x (rad/s)",…,"Absolute (rad/s)"
    Raw Data.csv   "Magnetometer"   "Time (s)","Magnetic Field x (µT)",…,"Absolute field (µT)"
    Raw Data.csv   "Pressure"       "Time (s)","Pressure (hPa)"
    Accelerometer.csv, Linear Accelerometer.csv, Gyroscope.csv, Magnetometer.csv, Barometer.csv
                            a "simple experiment" (+ → new simple experiment) with several
                            sensors: one set per sensor, "Time (s)","X (m/s^2)","Y (m/s^2)",…

The built-in experiments record one sensor each, so strapdown needs a simple (or custom)
experiment with at least the accelerometer and the gyroscope. Columns are recognised by their
unit (``m/s^2``, ``rad/s`` or ``deg/s``, ``µT``, ``hPa``/``mbar``/``Pa``) and axis (a name
ending in x/y/z); an acceleration is *linear* (gravity removed) when its column or set name
says "linear", gravity when it says "gravity". Each time column (``Time (s)``, ``t (s)``)
starts a group: the columns after it, up to the next time column, are sampled at its times —
so a custom experiment's single CSV holding several sensors, each with its own time column,
reads too.

Units and axes: phyphox writes SI (m/s², rad/s, µT, hPa) in the Android sensor frame (x right,
y up along the screen, z out of the screen) on both platforms: on iOS it converts CoreMotion's
accelerations with ``kG = −9.81`` (ExperimentSensorInput.swift), so a phone lying flat reads
+9.81 m/s² on z, strapdown's specific-force convention, and nothing is changed here.

Time: ``t`` is the file's ``Time (s)`` as written: s since the experiment's start (paused
stretches are not counted, see ``meta/time.csv``). ``meta["time"]`` says so and, from
``meta/time.csv``, gives the Unix time of the first START (``start_unix_s``: Unix s = that +
experiment s, until the first pause).

Sources checked (``search`` tool): phyphox-experiments ``accelerometer.phyphox``,
``linear_accelerometer.phyphox``, ``gyroscope.phyphox``, ``magnetometer.phyphox``,
``pressure.phyphox`` (their ``<export>`` set "Raw Data" and column names above);
phyphox-ios ``SimpleExperimentSerializer.swift`` (the simple experiment's set and column
names), ``ExperimentExport.swift`` (zip layout, ``meta/device.csv``, ``meta/time.csv``),
``ExperimentExportSet.swift`` (quoted headers, 10-digit scientific values, NaN padding, the
separators and decimal marks) and ``ExperimentSensorInput.swift`` (``kG = −9.81``: iOS values in
Android's sign, pressure in hPa). Not confirmed: the Android app's simple-experiment set names
(taken to match iOS's); phyphox iOS versions of 2016 multiplied by +9.81 (iOS's sign, which no
check on the data can tell apart from a phone upside down); whether all sensors of one
experiment share one time origin on iOS (each sensor's time there counts from its first
reading; offsets of a few ms between sensors are possible); CoreMotion's magnetic field taken to
need no sign change; the property names of ``meta/device.csv`` (``deviceBrand`` and
``deviceModel`` make ``Recording.sensor`` when present, else any property naming a model).
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..recording import Recording
from ._clean import (
    clean_time_series,
    column_floats,
    ends_line,
    shorten,
    split_fields,
)
from ._common import ReadError, decode_text, read_bytes, repair, split_unit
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

FORMAT = "phyphox"
DESCRIPTION = ("phyphox CSV export (zip of per-set CSVs with meta/, or one CSV): "
               "\"Time (s)\",\"X (m/s^2)\"… in SI, Android axes")

_TIME_NAMES = ("time", "t")
_AXIS_RE = re.compile(r"^(?:(?P<rest>.*?)[\s_-]+)?(?P<axis>[xyz])$", re.IGNORECASE)
_ACC_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "ms^-2": 1.0}
_GYR_UNITS = {"rad/s": 1.0, "deg/s": np.pi / 180.0, "°/s": np.pi / 180.0}
_MAG_UNITS = {"ut": 1.0, "mt": 1000.0, "nt": 1e-3}
_PRES_UNITS = {"hpa": 1.0, "mbar": 1.0, "pa": 0.01, "kpa": 10.0}
#: What each kind needs from the file, for messages.
_WANT = {"acc": "acceleration with g x/y/z (m/s^2)", "gyr": "gyroscope x/y/z (rad/s)"}


# ---------------------------------------------------------------- recognising the files


def _unquote(field: str) -> str:
    s = field.strip().strip('"').strip()
    # phyphox prefixes names starting with = + - @ with ' (spreadsheet formula injection)
    return s[1:] if s.startswith("'") else s


def _separator(header: str) -> str:
    for sep in ("\t", ";"):
        if f'"{sep}"' in header or (sep in header and "," not in header):
            return sep
    return ","


def _is_time_header(field: str) -> bool:
    name, unit = split_unit(_unquote(field))
    return name.strip().lower() in _TIME_NAMES and (unit or "").strip() == "s"


def _looks_like_phyphox_header(line: str) -> bool:
    line = line.lstrip("\ufeff")
    if not line.startswith('"'):
        return False
    first = line.split(_separator(line), 1)[0]
    return _is_time_header(first)


def _first_line(zf: zipfile.ZipFile, name: str) -> str:
    with zf.open(name) as f:
        return f.read(512).decode("utf-8", errors="replace").split("\n", 1)[0]


def _data_members(zf: zipfile.ZipFile) -> list[str]:
    """The data CSVs: not ``meta/``, not macOS's ``__MACOSX/._*`` resource forks."""
    out = []
    for n in zf.namelist():
        parts = n.replace("\\", "/").split("/")
        if (parts[-1].lower().endswith(".csv") and not parts[-1].startswith("._")
                and parts[-2:-1] != ["meta"] and "__MACOSX" not in parts):
            out.append(n)
    return out


def sniff(path: Path, head: bytes) -> bool:
    """True for a zip holding ``meta/device.csv`` or a CSV whose quoted header starts with a
    ``"Time (s)"`` column, or for such a CSV itself."""
    if head.startswith(ZIP_MAGIC):
        try:
            zf = open_zip(path)
            if zf is None:
                return False
            names = zf.namelist()
            if any(n.replace("\\", "/").lower().endswith("meta/device.csv") for n in names):
                return bool(_data_members(zf))
            return any(_looks_like_phyphox_header(_first_line(zf, n))
                       for n in _data_members(zf)[:20])
        except (ReadError, *ZIP_ERRORS):
            return False
    first = head.split(b"\n", 1)[0].decode("utf-8", errors="replace")
    return _looks_like_phyphox_header(first)


def _norm_unit(unit: str) -> str:
    return (unit.strip().lower().replace("²", "^2").replace("µ", "u").replace("μ", "u")
            .replace(" ", ""))


@dataclass
class _Column:
    index: int
    header: str
    kind: str          # acc, lin, grav, gyr, mag, pressure
    axis: int | None   # 0, 1, 2 or None for a scalar
    unit: str
    scale: float


def _classify(index: int, header: str, set_name: str) -> _Column | None:
    """The quantity a value column holds, from its unit and name; None for anything else
    (norms, light, positions…)."""
    name, unit = split_unit(header)
    if unit is None:
        return None
    u = _norm_unit(unit)
    m = _AXIS_RE.match(name.strip())
    axis = "xyz".index(m["axis"].lower()) if m else None
    words = f"{(m['rest'] or '') if m else name} {set_name}".lower()
    if u in _ACC_UNITS and axis is not None:
        kind = "lin" if "linear" in words else "grav" if "gravity" in words else "acc"
        return _Column(index, header, kind, axis, unit, _ACC_UNITS[u])
    if u in _GYR_UNITS and axis is not None:
        return _Column(index, header, "gyr", axis, unit, float(_GYR_UNITS[u]))
    if u in _MAG_UNITS and axis is not None:
        return _Column(index, header, "mag", axis, unit, _MAG_UNITS[u])
    if u in _PRES_UNITS and "absolute" not in words:
        return _Column(index, header, "pressure", None, unit, _PRES_UNITS[u])
    return None


@dataclass
class _Raw:
    """One sensor as found in a table, before cleaning."""

    kind: str
    label: str
    t: np.ndarray
    v: np.ndarray
    lines: np.ndarray
    units: str


def _read_table(text: str, label: str, set_name: str, notes: list[str]) -> list[_Raw]:
    """The sensors of one phyphox CSV (``label`` names it in messages)."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines or not _looks_like_phyphox_header(lines[0]):
        raise ReadError('expected a phyphox header starting with "Time (s)"'
                        + (f", found {shorten(lines[0])}" if lines else " (empty file)"),
                        path=label, line=1)
    sep = _separator(lines[0])
    headers = [_unquote(h) for h in lines[0].lstrip("\ufeff").split(sep)]
    rows, numbers = [], []
    for i, ln in enumerate(lines[1:], start=2):
        if ln.strip():
            rows.append(ln)
            numbers.append(i)
    if sep != "," and any("," in r for r in rows[:5]):
        rows = [r.replace(",", ".") for r in rows]  # decimal comma
    tokens, lno, n = split_fields(rows, sep, len(headers), source=label,
                                  line_numbers=np.asarray(numbers, dtype=np.int64),
                                  last_line=len(lines), text_ends_line=ends_line(text))
    notes.extend(n)
    # older versions pad a shorter column with empty fields, newer ones with NaN
    tokens = [tok if tok.strip() else "NaN" for tok in tokens]
    nf = len(headers)
    groups: list[tuple[int, list[_Column]]] = []
    for j, h in enumerate(headers):
        if _is_time_header(h):
            groups.append((j, []))
            continue
        col = _classify(j, h, set_name)
        if col is not None and groups:
            groups[-1][1].append(col)
    found: list[_Raw] = []
    for tcol, cols in groups:
        by_kind: dict[str, dict[int | None, _Column]] = {}
        for c in cols:
            by_kind.setdefault(c.kind, {}).setdefault(c.axis, c)
        if not by_kind:
            continue
        t = column_floats(tokens, nf, tcol, name=headers[tcol], source=label, line_numbers=lno)
        last = np.flatnonzero(np.isfinite(t))
        end = int(last[-1]) + 1 if len(last) else 0
        for kind, axes in by_kind.items():
            if kind == "pressure":
                use = [next(iter(axes.values()))]
            elif set(axes) == {0, 1, 2}:
                use = [axes[0], axes[1], axes[2]]
            else:
                continue
            v = np.column_stack([column_floats(tokens, nf, c.index, name=c.header,
                                               source=label, line_numbers=lno) * c.scale
                                 for c in use])
            # rows after the group's last time are the padding of a shorter group (NaN); a
            # reading there has lost its time: kept, so the cleaning names it
            stop = len(t) if np.isfinite(v[end:]).any() else end
            found.append(_Raw(kind, label, t[:stop], v[:stop], lno[:stop], use[0].unit))
    return found


def _tables(path: Path, notes: list[str]) -> tuple[list[_Raw], dict[str, str], dict]:
    """All sensors in the export, its device properties and its time references."""
    zf = open_zip(path)
    if zf is None:
        text = decode_text(read_bytes(path), path)[0]
        return _read_table(text, str(path), path.stem, notes), {}, {}
    found: list[_Raw] = []
    device: dict[str, str] = {}
    times: dict = {}
    members = _data_members(zf)
    for name in members:
        text = member_text(zf, name, path)
        first = text.split("\n", 1)[0]
        if not _looks_like_phyphox_header(first):
            what = ("is empty" if not text.strip() else
                    f"is not a phyphox table (first line {shorten(first, 60)!r})")
            repair(notes, f"{path}:{name} {what}; left out")
            continue
        set_name = name.replace("\\", "/").split("/")[-1].rsplit(".", 1)[0]
        found.extend(_read_table(text, f"{path}:{name}", set_name, notes))
    for name in zf.namelist():
        low = name.replace("\\", "/").lower()
        if low.endswith("meta/device.csv"):
            device = _properties(member_text(zf, name, path))
        elif low.endswith("meta/time.csv"):
            times = _time_references(member_text(zf, name, path))
    if not found:
        raise ReadError(f"no phyphox data table in the archive (members: "
                        f"{', '.join(zf.namelist()[:10])}); expected CSVs with a quoted "
                        f"\"Time (s)\" header", path=path)
    return found, device, times


def _csv_cells(line: str) -> list[str]:
    return [_unquote(c) for c in line.split(_separator(line))]


def _properties(text: str) -> dict[str, str]:
    out = {}
    for ln in text.splitlines()[1:]:
        cells = _csv_cells(ln)
        if len(cells) >= 2 and cells[0]:
            out[cells[0]] = cells[1]
    return out


def _time_references(text: str) -> dict:
    """``meta/time.csv``: the events, and the Unix time of experiment time 0 at the first
    START (None if there is none)."""
    events: list[dict[str, Any]] = []
    for ln in text.splitlines()[1:]:
        cells = _csv_cells(ln)
        if len(cells) < 3:
            continue
        try:
            exp_s, sys_s = float(cells[1].replace(",", ".")), float(cells[2].replace(",", "."))
        except ValueError:
            continue
        events.append({"event": cells[0], "experiment_s": exp_s, "system_unix_s": sys_s,
                       "text": cells[3] if len(cells) > 3 else ""})
    starts = [e for e in events if e["event"].upper() == "START"]
    start = starts[0]["system_unix_s"] - starts[0]["experiment_s"] if starts else None
    return {"events": events, "start_unix_s": start,
            "pauses": sum(e["event"].upper() == "PAUSE" for e in events)}


# ---------------------------------------------------------------- reading


def read(path: Path, *, base: str = "acc") -> Recording:
    """Read a phyphox export (zip or one CSV) into a :class:`Recording`.

    ``base``: whose samples become the recording's, ``"acc"`` (default) or ``"gyr"``; the
    other sensors are interpolated onto them (:func:`merge_onto_base`). Units as written (SI;
    deg/s, mT, Pa, kPa are converted); ``meta["file_units"]`` lists them. An export with only
    linear acceleration (gravity removed) is refused unless a gravity table is there to add
    back (then with a RepairWarning); without a gyroscope it is refused too, saying what to
    record instead.
    """
    if base not in ("acc", "gyr"):
        raise ValueError(f"phyphox.read: base must be 'acc' or 'gyr', not {base!r}")
    path = Path(path)
    name = str(path)
    notes: list[str] = []  # repairs, each also a RepairWarning
    facts: list[str] = []  # observations that changed nothing
    found, device, times = _tables(path, notes)
    raw: dict[str, _Raw] = {}
    for r in found:
        if r.kind in raw:
            facts.append(f"{name}: {r.kind} also in {r.label}; used {raw[r.kind].label}")
            continue
        raw[r.kind] = r
    streams: dict[str, Stream] = {}
    for kind, r in raw.items():
        t, ch, ok, n = clean_time_series(r.t, {kind: r.v}, source=r.label,
                                         line_numbers=r.lines)
        notes.extend(n)
        v = ch[kind]
        assert v is not None
        if len(t) >= 2:
            streams[kind] = Stream(r.label, t, v, ok)
        else:
            repair(notes, f"{r.label}: {len(t)} usable {kind} reading(s); left out")
    have = ", ".join(f"{k} ({s.label})" for k, s in streams.items()) or "no sensor columns"
    acc_source = "acc"
    if "acc" not in streams:
        if "lin" in streams and "grav" in streams:
            streams["acc"] = add_gravity(streams.pop("lin"), streams.pop("grav"), name, notes)
            acc_source = "linear acceleration + gravity"
        elif "lin" in streams:
            raise ReadError(
                f"{streams['lin'].label} holds linear acceleration (phyphox's \"Acceleration "
                f"(without g)\": gravity removed), which cannot feed an orientation filter; "
                f"record with the accelerometer itself instead: the \"Acceleration with g\" "
                f"sensor (\"Acceleration x (m/s^2)\" columns) or \"Accelerometer\", not "
                f"\"Linear Accelerometer\", in a simple experiment", path=name)
        else:
            raise ReadError(f"no accelerometer: expected {_WANT['acc']} columns; found {have}",
                            path=name)
    if "gyr" not in streams:
        raise ReadError(f"no gyroscope (found {have}): phyphox's built-in experiments record "
                        f"one sensor each; create a simple experiment (+ → new simple "
                        f"experiment) with Accelerometer and Gyroscope (and Magnetometer) "
                        f"and export it as CSV", path=name)
    streams.pop("lin", None)
    streams.pop("grav", None)
    t, onto, trim = merge_onto_base(streams, base=base, required=("acc", "gyr"), source=name,
                                    notes=notes)
    acc, gyr, mag, pressure, valid = inertial_on_base(onto, base, name, facts)
    file_units = {"t": "s"}
    for kind in ("acc", "gyr", "mag", "pressure"):
        if kind in raw:
            file_units[kind] = raw[kind].units
    if acc_source != "acc":
        file_units["acc"] = raw["lin"].units
    time_meta = {"origin": "the phyphox experiment's start: the file's 'Time (s)' as written, "
                           "s (paused stretches not counted)",
                 "start_unix_s": times.get("start_unix_s"), "pauses": times.get("pauses", 0),
                 "events": times.get("events", [])}
    model = device.get("deviceModel") or next(
        (v for k, v in device.items() if "model" in k.lower()), "")
    sensor = " ".join(v for v in (device.get("deviceBrand", "") or
                                  device.get("deviceManufacturer", ""), model) if v)
    meta = {
        "format": FORMAT, "device": device, "time": time_meta, "base": base,
        "file_units": file_units, "acc_source": acc_source,
        "sources": {k: s.label for k, s in streams.items()},
        "rates_hz": {k: (1.0 / s.period if s.period > 0 else float("nan"))
                     for k, s in streams.items()},
        "axes": "Android sensor frame (x right, y up along the screen, z out of it), as "
                "phyphox writes on both platforms",
        "resampling": f"samples = {base} readings; other sensors linearly interpolated onto "
                      f"them; no extrapolation",
        "trim": trim, "repairs": notes, "notes": facts,
    }
    return Recording(t=t, gyr=np.ascontiguousarray(gyr), acc=np.ascontiguousarray(acc),
                     mag=mag, pressure=pressure, sensor=sensor, source=name, valid=valid,
                     meta=meta)
