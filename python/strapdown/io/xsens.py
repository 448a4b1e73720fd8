"""Xsens / Movella exports: MT Manager's "Export ASCII" text files and Movella DOT CSV files.

**MT Manager** (MTi, MTw Awinda): ``//`` comment lines (``// Start Time: …``,
``// Update Rate: 100.0Hz``, ``// Filter Profile: …``, ``// Firmware Version: …``, sometimes
``// Device ID: …``), then one header row, tab separated by default (``;`` and ``,`` are read
too, and a decimal comma with them), e.g. ``PacketCounter SampleTimeFine Acc_X Acc_Y Acc_Z
Gyr_X … Mag_X … Quat_q0 … Quat_q3 Roll Pitch Yaw Pressure UTC_Year … StatusWord``. Empty
fields are normal (UTC columns without a fix, a SampleTimeFine column left empty by MTw
exports). Units, from the MTw Awinda user manual's table of exported quantities: ``Acc_*``
m/s², ``Gyr_*`` rad/s, ``Mag_*`` arbitrary units (the field strength at Xsens' calibration is
1), ``Roll/Pitch/Yaw`` deg, ``Quat_*`` unit quaternion (``q0`` the scalar part),
``Mat[r][c]`` the rotation matrix; ``Pressure`` is mBar there but Pa in the MT SDK
(``XsPressure::m_pressure``), so its unit is told from the values (≈ 1000 → hPa, ≈ 100000 →
Pa). ``PacketCounter`` 16-bit (wraps at 65535); ``SampleTimeFine`` 10 kHz ticks, 32-bit
(MTi 1/600-series wrap at 2³², MTi 10/100-series after one day, 864000000 ticks).

**Movella DOT** (the app's / SDK's CSV): optional preamble lines (``sep=,``,
``DeviceTag:,…``, ``FirmwareVersion:,…``, ``OutputRate:,60Hz``, ``FilterProfile:,…``,
``Measurement Mode:,…``, ``StartTime:,…``, a copyright line), a blank line, then the header,
e.g. ``PacketCounter,SampleTimeFine,Quat_W,Quat_X,Quat_Y,Quat_Z,Acc_X,…,Gyr_X,…,Mag_X,…``
(variants with ``Euler_X..Z``, ``FreeAcc_X..Z``, ``dq_*``/``dv[*]``, ``Status``, a leading
``Label``); rows ``", "`` separated. Units (DOT user manual, "Sensor data outputs"):
``Acc_*`` m/s², ``Gyr_*`` **deg/s**, ``Mag_*`` a.u. (1 a.u. ≈ 40 µT, the field at Xsens'
calibration lab), Euler deg (roll, pitch, yaw, ZYX), ``SampleTimeFine`` **1 MHz** ticks (µs),
32-bit, restarting at 0 when the sensor reboots; ``PacketCounter`` 32-bit.

Conversions: acc m/s² (specific force, +g up at rest, as strapdown); gyr to rad/s; pressure to
hPa; a unit written into a column name (``Gyr_X (deg/s)``, ``Gyr_X [deg/s]``) or a comment
line naming the rate-of-turn unit wins over the default (``gyr_unit=`` for files that say
nothing). Time: ``t`` from SampleTimeFine as integers (unwrapped, then ``(ticks − ticks₀) /
tick rate``: exact), checked against the stated update rate; without SampleTimeFine values,
from the PacketCounter (unwrapped) and the update rate (``rate=`` if the file states none).
PacketCounter gaps are reported (RepairWarning: how many packets are missing and where), not
filled. Rows whose accelerometer reads exactly 0, 0, 0 (the DOT app writes such a first row)
are kept with ``valid`` False and a warning. An export without ``Acc_*``/``Gyr_*`` but with
the strapdown-integrated increments (DOT ``dq_W..Z``, ``dv[1..3]``; MT Manager
``OriInc_*``, ``VelInc_*``) gives ``acc = dv / dt`` and ``gyr = rotvec(dq) / dt`` over one
output interval ``dt`` (the DOT manual's formula; ``meta["from_increments"]``); one with only
orientation and free acceleration (the DOT's sensor-fusion modes) is refused: gravity-free
acceleration cannot feed a filter. Other columns (``FreeAcc_*``, ``Status``, ``UTC_*``,
``Temperature``, a DOT ``Label``) are kept in ``meta["extra_columns"]``.

Magnetometer: Xsens' a.u. are **not µT**. By default they are kept as they are,
``meta["file_units"]["mag"] = "a.u."``, with a RepairWarning: the orientation filters use
only the field's direction and its norm relative to a tracked reference, so they work
unchanged, but µT-based checks do not apply (``calibrate_magnetometer``'s ``field_range``,
the plausibility check, the hand-held tracker's strength gate against the World Magnetic
Model). ``mag_field_ut=`` the field strength in µT that one a.u. stands for (≈ 40 for the
DOT, per its manual) converts to µT.

The device's own orientation is **its estimate, not ground truth**, kept as the phone readers
keep a phone's: ``truth.extra["device_quat_file_wxyz"]`` (from ``Quat_*``, else ``Mat``, else
the Euler angles, as stored), ``"device_quat_wxyz"`` sensor → ENU with ``"device_quat_valid"``
when its frame is settled, ``"device_quat_note"``, ``"device_orientation_check"``. Xsens
documents ``q_GS`` as rotating sensor vectors into the reference frame G (MTi/MTx manual
4.3.1); G is ENU by default on MTi (4th generation on) and DOT, NWU or NED selectable on MTi
(NWU was the default up to the 3rd generation, and the MTw manual's figure shows x north). So
the frame is checked on the data: the file's ``q`` must turn the measured specific force onto
+z (ENU/NWU) or −z (NED) (if only its conjugate does, the data contradict the documented
direction: the conjugate is used and the note says so), and the magnetometer turned into G
gives the heading axes (north along +y: ENU; along +x: NWU or NED); without a magnetometer a
z-up frame is taken as the documented default ENU (the note says so); ``frame=`` states it
instead. (A public MTw export's ``Mat[r][c]`` turns its specific force onto +z read as row r,
column c of R_GS, as written here.)

Sources (``search`` tool): Xsens DOT user manual XD0502P rev. B/C (manualshive.com,
easymanua.ls: units table, a.u. ≈ 40 µT, SampleTimeFine µs wrapping at 2³², ENU with magnetic
north, heading reset), Movella DOT manual rev. A 2023 (manuals.online); MTw Awinda user manual
MW0502P (manualshelf.com: exported quantities and units, q_GS, orientation output modes);
MTi user manual MT0605P (manualshive.com: ENU default, NWU/NED via RotLocal); MTi/MTx manual
MT0100P (q_GS rotates S to G, q0 real part); docs.rs ``xsens-mti`` (SampleTimeFine 10 kHz
ticks and its wrap periods); MRPT's copy of the Xsens SDK ``xspressure.h`` (Pa); the DOT SDK
example logger ``XsensDotLogger.java`` (preamble and header strings, ``", "`` separator) and
public MT Manager / DOT files (OpenSim's example MTw export, DOT app exports) in the code
corpus. **Not confirmed**: how an MT Manager export states deg/s when configured so (a unit in
the column name or a comment is looked for; ``gyr_unit=`` otherwise); the MTw's
SampleTimeFine tick rate (taken as 10 kHz, checked against the update rate); whether the MTw's
reference frame is ENU or NWU (left to the data check); the PacketCounter width of every DOT
firmware (16- and 32-bit wraps are both recognised).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..recording import Recording, Truth
from ._clean import ends_line, shorten, split_fields
from ._common import G0, ReadError, check_plausible, clean, decode_text, read_bytes, repair

FORMAT = "xsens"
DESCRIPTION = ("Xsens MT Manager ASCII export / Movella DOT CSV (PacketCounter, SampleTimeFine, "
               "Acc_X … m/s², Gyr_X … rad/s or deg/s, Mag_X … a.u.)")

_HEADER_SEARCH_LINES = 60
#: documented tick rates of SampleTimeFine (Hz)
TICKS_HZ = {"mt-manager": 10_000.0, "dot": 1_000_000.0}
_STF_WRAPS = {"mt-manager": (2**32, 864_000_000), "dot": (2**32,)}
_PC_WRAPS = (2**16, 2**32)
_DEFAULT_GYR = {"mt-manager": "rad/s", "dot": "deg/s"}
_EXPORTS = ("mt-manager", "dot")
_FRAMES = ("ENU", "NWU", "NED")
_DOT_PREAMBLE = ("sep=", "devicetag:", "firmwareversion:", "appversion:", "syncstatus:",
                 "outputrate:", "filterprofile:", "measurement mode:", "starttime")

_UNITS: dict[str, dict[str, float]] = {
    "acc": {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "g": G0},
    "gyr": {"rad/s": 1.0, "deg/s": math.pi / 180, "°/s": math.pi / 180,
            "dps": math.pi / 180},
    "mag": {"a.u.": 1.0, "au": 1.0, "a.u": 1.0, "ut": 1.0, "µt": 1.0, "μt": 1.0,
            "gauss": 100.0, "mg": 0.1},
    "pressure": {"pa": 0.01, "hpa": 1.0, "mbar": 1.0, "kpa": 10.0},
}
_UNIT_IN_NAME = re.compile(r"^(?P<name>[^()\[\]]+?)\s*[(\[](?P<unit>[^()\[\]]*)[)\]]\s*$")
_MAT = re.compile(r"^mat\[(\d)\]\[(\d)\]$")
_GYR_UNIT_COMMENT = re.compile(r"(gyr|rate\s*of\s*turn|angular\s*velocity)\D{0,40}?"
                               r"(deg/s|°/s|dps|rad/s)", re.I)
_RATE = re.compile(r"(update\s*rate|output\s*rate)\s*:?[,;\t ]*([0-9.]+)\s*hz", re.I)
_MEAS = re.compile(r"^(acc|freeacc|gyr|mag|quat|euler|dq|dv|mat|oriinc|velinc)[_\[]", re.I)


# ------------------------------------------------------------------ header and sniffing


def _sep(line: str) -> str:
    counts = {s: line.count(s) for s in ("\t", ";", ",")}
    return max(counts, key=lambda s: counts[s])


def _unquote(field: str) -> str:
    """A field stripped of blanks and of one pair of enclosing double quotes (a lone quote is
    kept: it is damage, not quoting)."""
    # only blanks: str.strip() would also eat control characters (\x1c-\x1f) that float()
    # rejects, hiding a damaged byte
    f = field.strip(" \t")
    return f[1:-1].strip(" \t") if len(f) >= 2 and f[0] == f[-1] == '"' else f


def _names(line: str, sep: str) -> list[str]:
    return [_unquote(c) for c in line.split(sep)]


def _plain(name: str) -> tuple[str, str | None]:
    """``"Gyr_X (deg/s)"`` → ``("gyr_x", "deg/s")``; lower case, unit None when absent."""
    m = _UNIT_IN_NAME.match(name)
    if m and not m["unit"].strip().isdigit():  # dv[1], Mat[1][2]: indices, not units
        return m["name"].strip().lower(), m["unit"].strip()
    return name.strip().lower(), None


def _is_header(names: list[str], commented: bool) -> bool:
    plain = {_plain(n)[0] for n in names}
    meas = any(_MEAS.match(n) for n in plain) or bool({"roll", "pitch", "yaw"} & plain)
    if {"packetcounter", "sampletimefine"} & plain:
        return meas
    # an MT Manager export without counters: only after its comment block
    return commented and {"acc_x", "gyr_x"} <= plain


def _find_header(lines: list[str]) -> tuple[int, str, str] | None:
    """``(index, separator, export)`` of the header row, or None."""
    commented = False
    dot = False
    for i, ln in enumerate(lines[:_HEADER_SEARCH_LINES]):
        s = ln.strip()
        if not s:
            continue
        if s.startswith("//"):
            commented = True
            continue
        low = s.lower()
        if low.startswith(_DOT_PREAMBLE) or "technologies b. v." in low:
            dot = True
            continue
        sep = _sep(s)
        if _is_header(_names(s, sep), commented):
            return i, sep, ("mt-manager" if commented and not dot else "dot")
    return None


def sniff(path: Path, head: bytes) -> bool:
    """A header row naming ``PacketCounter`` or ``SampleTimeFine`` and an Xsens quantity
    (``Acc_X``, ``Gyr_X``, ``Quat_*``, ``Euler_X``, ``Roll``, …) within the first lines, or
    ``Acc_X`` and ``Gyr_X`` after MT Manager's ``//`` comment block."""
    if b"PacketCounter" not in head and b"SampleTimeFine" not in head and b"//" not in head:
        return False
    text = head.removeprefix(b"\xef\xbb\xbf").decode("latin-1")
    return _find_header(text.splitlines()) is not None


# ------------------------------------------------------------------ numbers


def _floats(col: list[str], name: str, src: str, lines: np.ndarray, comma: bool
            ) -> np.ndarray:
    """Stripped text fields → float64; empty → NaN; text raises ReadError (line, column)."""
    if comma:
        col = [c.replace(",", ".") for c in col]
    try:
        return np.array(col, dtype=np.float64)
    except ValueError:
        pass
    out = np.empty(len(col))
    for i, s in enumerate(col):
        if not s:
            out[i] = np.nan
            continue
        try:
            out[i] = float(s)
        except ValueError:
            raise ReadError(f"{shorten(s)} is not a number", path=src, line=int(lines[i]),
                            column=name) from None
    return out


def _ints(col: list[str], name: str, src: str, lines: np.ndarray) -> np.ndarray | None:
    """Whole-number fields → int64 (exactly); all empty → None; an empty or non-integer field
    among numbers raises ReadError naming the line."""
    if not any(col):
        return None
    try:
        return np.array(col, dtype=np.int64)
    except (ValueError, OverflowError):
        pass
    for i, s in enumerate(col):
        if s.isdigit() and len(s) < 19:
            continue
        why = ("is empty while other rows have values" if not s else
               "is not a whole number of clock ticks / packets")
        raise ReadError(f"{shorten(s)} {why}", path=src, line=int(lines[i]), column=name)
    raise ReadError("could not be read as whole numbers", path=src, column=name)


def _unwrap(v: np.ndarray, moduli: tuple[int, ...], limit: float) -> tuple[np.ndarray, int]:
    """Counter values with their wraps undone: a step back from ``p`` to ``c`` is a wrap of
    modulus ``M`` (tried in order, ``p < M``) when ``c + M − p`` is a forward step of at most
    ``limit``; other steps back are left (the time-base check reports them)."""
    add = np.zeros(len(v), dtype=np.int64)
    wraps = 0
    for j in np.flatnonzero(np.diff(v) < 0):
        p, c = int(v[j]), int(v[j + 1])
        for m in moduli:
            if p < m and 0 < c + m - p <= limit:
                add[j + 1] = m
                wraps += 1
                break
    return v + np.cumsum(add), wraps


# ------------------------------------------------------------------ reading


def read(path: Path, *, rate: float | None = None, gyr_unit: str | None = None,
         mag_field_ut: float | None = None, frame: str | None = None,
         export: str | None = None, units: Mapping[str, str] | None = None) -> Recording:
    """Read an MT Manager ASCII export or a Movella DOT CSV (see the module docstring).

    ``rate`` (Hz) the sample rate of files without SampleTimeFine values (default: the
    file's ``Update Rate`` / ``OutputRate``); ``gyr_unit`` ``"rad/s"`` or ``"deg/s"`` for a
    file that does not state its rate-of-turn unit (default: rad/s for MT Manager, deg/s for
    DOT); ``mag_field_ut`` µT per a.u. to convert the magnetometer to µT (default: kept in
    a.u.); ``frame`` the device orientation's reference frame ``"ENU"``, ``"NWU"`` or
    ``"NED"`` (default: checked on the data); ``export`` ``"mt-manager"`` or ``"dot"`` to
    override which exporter wrote the file (it sets the default tick rate and gyro unit);
    ``units`` ``{"gyr": "deg/s"}`` the same as ``gyr_unit`` (the command line's ``--units``).
    """
    path = Path(path)
    src = str(path)
    if units:
        extra_keys = [k for k in units if str(k).strip().lower() not in ("gyr", "gyro")]
        if extra_keys:
            raise ValueError(f"{src}: units: {extra_keys[0]!r} cannot be set for an Xsens "
                             f"export (its header fixes the other units); only gyr, e.g. "
                             f"gyr=deg/s")
        given = next(iter(units.values()))
        if gyr_unit is not None and str(given).strip().lower() != str(gyr_unit).strip().lower():
            raise ValueError(f"{src}: units gyr={given} and gyr_unit={gyr_unit} disagree")
        gyr_unit = given
    opts = _options(src, rate, gyr_unit, mag_field_ut, frame, export)
    text, encoding = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    found = _find_header(lines)
    if found is None:
        raise ReadError(f"no Xsens header row (PacketCounter / SampleTimeFine with Acc_X, "
                        f"Gyr_X, Quat_*, … columns) in the first {_HEADER_SEARCH_LINES} lines",
                        path=path)
    h, sep, kind = found
    kind = opts["export"] or kind
    names = _names(lines[h], sep)
    preamble = [ln for ln in lines[:h] if ln.strip()]
    trailing = len(names) > 1 and names[-1] == ""
    if trailing:
        names = names[:-1]
    nf = len(names)
    rows, numbers = [], []
    for k in range(h + 1, len(lines)):
        s = lines[k]
        if not s.strip() or s.lstrip().startswith("//"):
            continue
        if trailing and s.endswith(sep):
            s = s[:-1]
        rows.append(s)
        numbers.append(k + 1)
    if not rows:
        raise ReadError("no data rows after the header", path=path, line=h + 1)
    last = numbers[-1]
    tokens, line_no, notes = split_fields(rows, sep, nf, source=src,
                                          line_numbers=np.asarray(numbers), last_line=last,
                                          text_ends_line=ends_line(text))
    if not len(line_no):
        raise ReadError("no complete data rows after the header", path=path, line=h + 1)
    tokens = [_unquote(tok) for tok in tokens]
    comma = sep != "," and any("," in tok for tok in tokens[:200]) and not any(
        "." in tok for tok in tokens[:200])
    cols: dict[str, int] = {}
    col_units: dict[str, str] = {}
    for j, n in enumerate(names):
        p, u = _plain(n)
        if p and p not in cols:
            cols[p] = j
            if u:
                col_units[p] = u

    def col(key: str) -> list[str]:
        return tokens[cols[key]::nf]

    def floats(key: str) -> np.ndarray:
        return _floats(col(key), names[cols[key]], src, line_no, comma)

    comments = "\n".join(preamble)
    file_units: dict[str, str] = {}
    meta: dict[str, Any] = {"format": FORMAT, "export": kind, "file_units": file_units,
                            "encoding": encoding}
    stated_rate = _stated_rate(comments)
    t_raw, pc, time_meta = _time_base(cols, col, names, kind, stated_rate, opts["rate"], src,
                                      line_no, notes)
    acc = _triad("acc", cols, floats, col_units, file_units, None, src, h)
    gyr_u = _gyr_unit(comments, opts, kind, src, h, col_units, notes)
    gyr = _triad("gyr", cols, floats, col_units, file_units, gyr_u, src, h)
    if acc is None or gyr is None:
        acc, gyr = _from_increments(cols, floats, acc, gyr, stated_rate, t_raw, file_units,
                                    meta)
    if acc is None or gyr is None:
        have = ", ".join(n for n in names if n) or "none"
        raise ReadError(f"no {'Acc_X/Y/Z' if acc is None else 'Gyr_X/Y/Z'} columns (the "
                        f"export holds: {have}); strapdown needs the calibrated accelerometer "
                        f"and gyroscope (or their increments dv, dq): tick Acceleration and "
                        f"Rate of Turn in MT Manager's export settings, or record the Movella "
                        f"DOT in a measurement mode with Acc and Gyr", path=path, line=h + 1)
    mag, mag_ut = _magnetometer(cols, floats, col_units, file_units, opts["mag_field_ut"], src,
                                notes, meta)
    pressure = None
    if "pressure" in cols:
        pressure = _pressure(floats("pressure"), col_units.get("pressure"), file_units, src,
                             notes)

    t, ch, valid, more, kept = clean(t_raw, {"gyr": gyr, "acc": acc, "mag": mag,
                                             "pressure": pressure},
                                     source=src, line_numbers=line_no)
    notes += more
    if pc is not None:
        _packet_gaps(pc[:, kept], line_no[kept], src, notes)
    zero = np.all(ch["acc"] == 0.0, axis=1)
    if zero.any():
        repair(notes, f"{src}: {int(zero.sum())} samples whose accelerometer reads exactly 0, "
                      f"0, 0 (first at line {int(line_no[kept][np.argmax(zero)])}; an empty "
                      f"row the exporter filled with zeros) kept and marked valid=False")
        valid &= ~zero
    notes += check_plausible(ch["acc"], ch["gyr"],
                             ch["mag"] if mag_ut else None, src)

    used = {j for k, j in cols.items() if _used(k, "from_increments" in meta)}
    extras = {}
    for j, n in enumerate(names):
        if j in used or not n:
            continue
        if _plain(n)[0] == "label":
            labels = tokens[j::nf]
            extras[n] = [labels[i] for i in kept]
        else:
            extras[n] = _floats(tokens[j::nf], n, src, line_no, comma)[kept]
    meta.update(time_meta)
    meta["axes"] = ("as in the file (Xsens sensor frame: z out of the top of the case, +g on z "
                    "lying flat)")
    if preamble:
        meta["preamble"] = preamble
    if stated_rate is not None:
        meta["sampling_rate_hz"] = stated_rate
    if comma:
        meta["decimal_comma"] = True
    if pc is not None:
        meta["packet_counter"] = pc[0, kept]
    if extras:
        meta["extra_columns"] = extras
    extra = _device_orientation(cols, floats, kept, ch["acc"], ch["mag"], opts["frame"])
    meta["repairs"] = notes
    device = _device_name(comments, path, kind)
    return Recording(t=t, gyr=ch["gyr"], acc=ch["acc"], mag=ch["mag"], pressure=ch["pressure"],
                     sensor=device, source=src, valid=valid, meta=meta,
                     truth=Truth(extra=extra) if extra else None)


_USED_KEYS = {f"{k}_{a}" for k in ("acc", "gyr", "mag", "euler") for a in "xyz"} | {
    "pressure", "packetcounter", "sampletimefine", "roll", "pitch", "yaw"}


def _used(key: str, increments: bool) -> bool:
    """Columns read into the recording or truth.extra (the rest go to extra_columns);
    ``increments``: acc/gyr were made from the dq/dv columns."""
    return (key in _USED_KEYS or key.startswith("quat_") or bool(_MAT.match(key))
            or (increments and any(key in k for k in _DQ + _DV)))


def _options(src: str, rate, gyr_unit, mag_field_ut, frame, export) -> dict[str, Any]:
    out: dict[str, Any] = {"rate": None, "gyr_unit": None, "mag_field_ut": None,
                           "frame": None, "export": None}
    if rate is not None:
        r = float(rate)
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"{src}: rate must be a positive number of Hz, got {rate!r}")
        out["rate"] = r
    if gyr_unit is not None:
        if str(gyr_unit).strip().lower() not in _UNITS["gyr"]:
            raise ValueError(f"{src}: gyr_unit {gyr_unit!r} not understood; expected one of "
                             f"{', '.join(_UNITS['gyr'])}")
        out["gyr_unit"] = str(gyr_unit).strip().lower()
    if mag_field_ut is not None:
        b = float(mag_field_ut)
        if not (math.isfinite(b) and 1.0 <= b <= 1000.0):
            raise ValueError(f"{src}: mag_field_ut must be the field strength in µT that one "
                             f"a.u. stands for (about 40 for a DOT), got {mag_field_ut!r}")
        out["mag_field_ut"] = b
    if frame is not None:
        if str(frame).upper() not in _FRAMES:
            raise ValueError(f"{src}: frame {frame!r} not understood; expected one of "
                             f"{', '.join(_FRAMES)}")
        out["frame"] = str(frame).upper()
    if export is not None:
        e = str(export).strip().lower().replace("_", "-").replace(" ", "-")
        if e not in _EXPORTS:
            raise ValueError(f"{src}: export {export!r} not understood; expected one of "
                             f"{', '.join(_EXPORTS)}")
        out["export"] = e
    return out


def _unit_factor(kind: str, unit: str, src: str, h: int, column: str) -> float:
    key = unit.strip().replace(" ", "")
    key = key if kind == "acc" else key.lower()
    table = _UNITS[kind]
    if key not in table:
        raise ReadError(f"unit {unit!r} not understood for {kind}; understood: "
                        f"{', '.join(table)}", path=src, line=h + 1, column=column)
    return table[key]


def _gyr_unit(comments: str, opts: dict, kind: str, src: str, h: int, units: dict,
              notes: list[str]) -> str:
    """The rate-of-turn unit: a unit in the column name, else one named in the comments, else
    ``gyr_unit=``, else the exporter's documented default."""
    stated = units.get("gyr_x")
    m = _GYR_UNIT_COMMENT.search(comments)
    if stated is None and m:
        stated = m[2]
    if stated is not None:
        given = opts["gyr_unit"]
        if given is not None and _UNITS["gyr"][given] != _unit_factor(
                "gyr", stated, src, h, "Gyr_X"):
            repair(notes, f"{src}: the file gives the rate of turn in {stated}; used that, not "
                          f"the {given} of gyr_unit= (gyr_unit= is for files that do not say)")
        return stated
    return opts["gyr_unit"] or _DEFAULT_GYR[kind]


def _triad(kind: str, cols: dict, floats, units: dict, file_units: dict, unit: str | None,
           src: str, h: int) -> np.ndarray | None:
    keys = [f"{kind}_{a}" for a in "xyz"]
    have = [k in cols for k in keys]
    if not any(have):
        return None
    if not all(have):
        miss = ", ".join(k.title() for k, ok in zip(keys, have, strict=True) if not ok)
        raise ReadError(f"missing column(s) {miss} (expected X, Y and Z)", path=src,
                        line=h + 1)
    unit = units.get(keys[0]) or unit or "m/s^2"
    f = _unit_factor(kind, unit, src, h, keys[0].title())
    file_units[kind] = unit
    with np.errstate(over="ignore", invalid="ignore"):
        return np.column_stack([floats(k) for k in keys]) * f


_DQ = (("dq_w", "dq_x", "dq_y", "dq_z"), ("oriinc_q0", "oriinc_q1", "oriinc_q2", "oriinc_q3"),
       ("oriinc_w", "oriinc_x", "oriinc_y", "oriinc_z"))
_DV = (("dv[1]", "dv[2]", "dv[3]"), ("velinc_x", "velinc_y", "velinc_z"))


def _from_increments(cols: dict, floats, acc, gyr, stated: float | None, t_raw: np.ndarray,
                     file_units: dict, meta: dict) -> tuple[np.ndarray | None, np.ndarray | None]:
    """acc = dv / dt and gyr = rotvec(dq) / dt from the strapdown-integrated increments of one
    output interval dt (the DOT manual's formula; dt = 1 / the stated output rate, else the
    median sample period): only for the channel the file lacks."""
    dq = next((k for k in _DQ if all(c in cols for c in k)), None)
    dv = next((k for k in _DV if all(c in cols for c in k)), None)
    if (acc is None and dv is None) or (gyr is None and dq is None):
        return acc, gyr
    if stated is not None:
        dt = 1.0 / stated
    else:
        steps = np.diff(t_raw)
        steps = steps[steps > 0]
        if not len(steps):
            return acc, gyr
        dt = float(np.median(steps))
    how = []
    with np.errstate(invalid="ignore", over="ignore"):
        if acc is None and dv is not None:
            acc = np.column_stack([floats(k) for k in dv]) / dt
            file_units["acc"] = "m/s per interval (dv)"
            how.append("acc = dv / dt")
        if gyr is None and dq is not None:
            q = np.column_stack([floats(k) for k in dq])
            vec = np.linalg.norm(q[:, 1:], axis=1)
            angle = 2.0 * np.arctan2(vec, np.abs(q[:, 0]))
            axis = np.sign(q[:, :1] + (q[:, :1] == 0)) * q[:, 1:] / np.where(vec > 0, vec, 1.0)[
                :, None]
            gyr = axis * (angle / dt)[:, None]
            file_units["gyr"] = "quaternion increment per interval (dq)"
            how.append("gyr = rotvec(dq) / dt")
    meta["from_increments"] = f"{', '.join(how)} with dt = {dt:.6g} s (one output interval)"
    return acc, gyr


def _magnetometer(cols: dict, floats, units: dict, file_units: dict, field_ut: float | None,
                  src: str, notes: list[str], meta: dict) -> tuple[np.ndarray | None, bool]:
    """The magnetometer and whether it is now in µT."""
    keys = [f"mag_{a}" for a in "xyz"]
    if not any(k in cols for k in keys):
        return None, False
    if not all(k in cols for k in keys):
        raise ReadError("missing Mag_X, Mag_Y or Mag_Z column (expected all three)", path=src)
    m = np.column_stack([floats(k) for k in keys])
    unit = units.get("mag_x")
    if unit is not None and unit.strip().lower() not in ("a.u.", "au", "a.u"):
        f = _unit_factor("mag", unit, src, 0, "Mag_X")
        file_units["mag"] = unit
        with np.errstate(over="ignore", invalid="ignore"):
            return m * f, True
    file_units["mag"] = "a.u."
    if field_ut is not None:
        meta["mag_field_ut"] = field_ut
        with np.errstate(over="ignore", invalid="ignore"):
            return m * field_ut, True
    repair(notes, f"{src}: the magnetometer is in Xsens' arbitrary units (≈ 1 = the field at "
                  f"Xsens' calibration), not µT: kept as is. The orientation filters use its "
                  f"direction and relative norm and are unaffected; µT-based checks do not "
                  f"apply (calibrate_magnetometer's field_range, plausibility, the hand-held "
                  f"tracker's strength gate). Pass mag_field_ut= (µT per a.u., about 40 for a "
                  f"DOT; command line: --read mag_field_ut=40) to convert")
    return m, False


def _pressure(p: np.ndarray, unit: str | None, file_units: dict, src: str,
              notes: list[str]) -> np.ndarray:
    if unit is not None:
        f = _unit_factor("pressure", unit, src, 0, "Pressure")
        file_units["pressure"] = unit
        return p * f
    fin = p[np.isfinite(p)]
    med = float(np.median(fin)) if len(fin) else float("nan")
    if 2e4 < med < 2e5:
        file_units["pressure"] = "Pa"
        return p * 0.01
    if 200.0 < med < 2000.0:
        file_units["pressure"] = "hPa"
        return p.copy()
    file_units["pressure"] = "Pa"
    repair(notes, f"{src}: median Pressure {med:.6g} is neither ≈ 1000 (hPa/mbar) nor ≈ 100000 "
                  f"(Pa); taken as Pa (the MT SDK's unit)")
    return p * 0.01


def _stated_rate(comments: str) -> float | None:
    m = _RATE.search(comments)
    if not m:
        return None
    try:
        r = float(m[2])
    except ValueError:
        return None
    return r if math.isfinite(r) and r > 0 else None


def _time_base(cols: dict, col, names: list[str], kind: str, stated: float | None,
               rate: float | None, src: str, line_no: np.ndarray, notes: list[str]
               ) -> tuple[np.ndarray, np.ndarray | None, dict]:
    """Raw times (s from the first row) and the packet counter (or None) as a (2, N) array:
    the file's values and the unwrapped ones."""
    pc = None
    if "packetcounter" in cols:
        raw = _ints(col("packetcounter"), names[cols["packetcounter"]], src, line_no)
        if raw is not None:
            pc = np.stack([raw, _unwrap(raw, _PC_WRAPS, 1000)[0]])
    stf = None
    if "sampletimefine" in cols:
        stf = _ints(col("sampletimefine"), names[cols["sampletimefine"]], src, line_no)
    if stf is not None:
        if rate is not None:
            raise ValueError(f"{src}: rate= given, but the file has SampleTimeFine times, "
                             f"which set the rate; leave it out")
        d = np.diff(stf)
        step = float(np.median(d[d > 0])) if (d > 0).any() else 1.0
        ticks = TICKS_HZ[kind]
        if stated is not None and abs(ticks / step / stated - 1.0) > 0.2:
            other = next(v for k, v in TICKS_HZ.items() if k != kind)
            if abs(other / step / stated - 1.0) <= 0.2:
                repair(notes, f"{src}: SampleTimeFine steps of {step:.0f} ticks match the "
                              f"stated {stated:g} Hz at {other:g} ticks/s, not the "
                              f"{ticks:g} of a {kind} export; used {other:g} ticks/s")
                ticks = other
            else:
                repair(notes, f"{src}: SampleTimeFine steps of {step:.0f} ticks at {ticks:g} "
                              f"ticks/s give {ticks / step:.4g} Hz, not the stated {stated:g} Hz")
        moduli = _STF_WRAPS["mt-manager"] if ticks == TICKS_HZ["mt-manager"] else \
            _STF_WRAPS["dot"]
        u, wraps = _unwrap(stf, moduli, 1000 * step)
        meta = {"time_source": f"SampleTimeFine at {ticks:g} ticks/s (t = 0 at the first row)",
                "sample_time_fine_hz": ticks, "t0_sample_time_fine": int(stf[0])}
        if wraps:
            meta["sample_time_fine_wraps"] = wraps
        return (u - u[0]).astype(np.float64) / ticks, pc, meta
    fs = rate if rate is not None else stated
    if rate is not None and stated is not None and abs(rate / stated - 1.0) > 0.01:
        repair(notes, f"{src}: rate= {rate:g} Hz used for the times; the file states "
                      f"{stated:g} Hz")
    if fs is None:
        raise ReadError("no SampleTimeFine values and no update rate stated (// Update Rate: "
                        "or OutputRate:): pass rate= (Hz; command line: --rate)", path=src)
    if pc is not None:
        return ((pc[1] - pc[1, 0]).astype(np.float64) / fs, pc,
                {"time_source": f"PacketCounter / {fs:g} Hz (no SampleTimeFine values)"})
    return (np.arange(len(line_no)) / fs, None,
            {"time_source": f"row / {fs:g} Hz (no SampleTimeFine or PacketCounter)"})


def _packet_gaps(pc: np.ndarray, lines: np.ndarray, src: str, notes: list[str]) -> None:
    """Report packets missing from the counter (``pc``: file values and unwrapped, in time
    order)."""
    raw, u = pc
    d = np.diff(u)
    gaps = np.flatnonzero(d > 1)
    if len(gaps):
        missing = int((d[gaps] - 1).sum())
        j = int(gaps[np.argmax(d[gaps])])
        repair(notes, f"{src}: PacketCounter skips {missing} packet(s) in {len(gaps)} gap(s) "
                      f"(largest {int(d[j]) - 1} after packet {int(raw[j])} at line "
                      f"{int(lines[j])}): those samples are missing, not filled")
    back = np.flatnonzero(d <= 0)
    if len(back):
        j = int(back[0])
        repair(notes, f"{src}: PacketCounter does not increase in time order at {len(back)} "
                      f"sample(s) (first from {int(raw[j])} to {int(raw[j + 1])} at line "
                      f"{int(lines[j + 1])}): damaged or re-sent packets? Times are from "
                      f"SampleTimeFine; the counter is kept as read")


def _device_name(comments: str, path: Path, kind: str) -> str:
    m = re.search(r"device\s*(id|tag)\s*:[,;\t ]*([^,;\t\n]+)", comments, re.I)
    ident = m[2].strip() if m else ""
    if not ident and kind == "mt-manager":
        fm = re.match(r"^MT_[0-9A-Fa-f]{8}_\d{3}(?:-\d{3})?_([0-9A-Fa-f]{8})", path.name)
        ident = fm[1] if fm else ""
    base = "Xsens (MT Manager export)" if kind == "mt-manager" else "Movella DOT"
    return f"{base} {ident}".strip()


# ------------------------------------------------------------------ device orientation


def _file_quat(cols: dict, floats) -> tuple[np.ndarray | None, str, np.ndarray | None]:
    """The file's orientation as stored (N, 4) wxyz, its source, and Euler degrees if any."""
    euler = None
    for keys in (("roll", "pitch", "yaw"), ("euler_x", "euler_y", "euler_z")):
        if all(k in cols for k in keys):
            euler = np.column_stack([floats(k) for k in keys])
            break
    for qkeys in (("quat_q0", "quat_q1", "quat_q2", "quat_q3"),
                  ("quat_w", "quat_x", "quat_y", "quat_z")):
        if all(k in cols for k in qkeys):
            return np.column_stack([floats(k) for k in qkeys]), "Quat columns", euler
    mat_keys = [f"mat[{r}][{c}]" for r in (1, 2, 3) for c in (1, 2, 3)]
    if all(k in cols for k in mat_keys):
        from ..rotations import matrix_to_quat

        m = np.column_stack([floats(k) for k in mat_keys]).reshape(-1, 3, 3)
        ok = np.isfinite(m).all(axis=(1, 2))
        q = np.full((len(m), 4), np.nan)
        if ok.any():
            q[ok] = matrix_to_quat(m[ok])
        return q, "Mat[r][c] columns", euler
    if euler is not None:
        from ..rotations import euler_to_quat

        ok = np.isfinite(euler).all(axis=1)
        q = np.full((len(euler), 4), np.nan)
        if ok.any():
            q[ok] = euler_to_quat(np.radians(euler[ok]))
        return q, "Euler angles (roll, pitch, yaw °, ZYX)", euler
    return None, "", euler


def _device_orientation(cols: dict, floats, kept: np.ndarray, acc: np.ndarray,
                        mag: np.ndarray | None, frame: str | None) -> dict:
    """truth.extra entries for the device's own orientation (module docstring)."""
    q_all, source, euler = _file_quat(cols, floats)
    if q_all is None:
        return {}
    q = q_all[kept]
    with np.errstate(invalid="ignore", over="ignore"):
        nq = np.linalg.norm(q, axis=1)
        ok = np.isfinite(q).all(axis=1) & (np.abs(nq - 1.0) < 0.01)
        q = np.where(ok[:, None], q / np.where(ok, nq, 1.0)[:, None], np.nan)
    extra: dict[str, Any] = {
        "device_quat_file_wxyz": q,
        "device_quat_note": f"the device's own orientation estimate ({source}, as stored), "
                            f"not ground truth",
    }
    if euler is not None:
        extra["device_roll_pitch_yaw_deg"] = euler[kept]
    check: dict[str, Any] = {"source": source, "rows_without_unit_quaternion": int((~ok).sum())}
    extra["device_orientation_check"] = check
    ref, flip = _reference_frame(q, ok, acc, mag, frame, check)
    if ref is None:
        return extra
    from ..rotations import convert_orientation, quat_conj

    c = np.where(ok[:, None], q, np.array([1.0, 0.0, 0.0, 0.0]))
    if flip:
        c = quat_conj(c)
    enu = c if ref == "ENU" else convert_orientation(c, ref, "ENU")
    extra["device_quat_wxyz"] = np.where(ok[:, None], enu, np.nan)
    extra["device_quat_valid"] = ok.copy()
    extra["device_quat_note"] += f"; device_quat_wxyz: {check['result']}"
    return extra


def _reference_frame(q: np.ndarray, ok: np.ndarray, acc: np.ndarray, mag: np.ndarray | None,
                     frame: str | None, check: dict) -> tuple[str | None, bool]:
    """The frame the file's ``q`` (sensor → G, as Xsens documents) maps into, from the data
    (or ``frame``), and whether ``q`` had to be conjugated for it (the data contradict the
    documented direction); None when the data do not settle it (``check`` says why)."""
    from ..rotations import quat_conj, quat_rotate

    if frame is not None:
        check["result"] = f"q is sensor → {frame} (frame= given); converted to sensor → ENU"
        return frame, False
    with np.errstate(invalid="ignore", over="ignore"):
        norm = np.linalg.norm(np.where(np.isfinite(acc), acc, 0.0), axis=1)
        sel = ok & np.isfinite(acc).all(axis=1) & (np.abs(norm - G0) < 1.5)
    if sel.sum() < 10:
        check["result"] = "too few samples near 1 g to check the reference frame; not converted"
        return None, False
    f = acc[sel] / norm[sel, None]

    def vertical_deg(qq: np.ndarray) -> float:
        z = quat_rotate(qq, f)[:, 2]
        return float(np.degrees(np.median(np.arccos(np.clip(z, -1.0, 1.0)))))

    def off(deg: float) -> float:  # from the nearer of up and down
        return min(deg, 180.0 - deg)

    stored = vertical_deg(q[sel])
    conj = vertical_deg(quat_conj(q[sel]))
    check["gravity_to_z_median_deg"] = {"as stored": stored, "conjugated": conj}
    flip = off(stored) >= 10.0 and off(conj) < 10.0
    to_up = conj if flip else stored
    if off(to_up) >= 10.0:
        check["result"] = ("neither the file's q nor its conjugate turns the specific force "
                           "onto the vertical (not sensor → ENU/NWU/NED); not converted")
        return None, False
    qq = quat_conj(q) if flip else q
    vertical = "up" if to_up < 90.0 else "down"
    how = "q conjugated (the data contradict the documented sensor → G)" if flip else "q"
    if mag is None or (selm := sel & np.isfinite(mag).all(axis=1)).sum() < 10:
        if vertical == "down":
            check["result"] = (f"{how} is sensor → NED (gravity down; no magnetometer to check "
                               f"north); converted to sensor → ENU")
            return "NED", flip
        check["result"] = (f"{how} is sensor → a z-up frame; no magnetometer to check its "
                           f"heading axes: assumed the documented default ENU")
        return "ENU", flip
    m = quat_rotate(qq[selm], mag[selm])
    with np.errstate(invalid="ignore", divide="ignore"):
        h = m[:, :2] / np.maximum(np.linalg.norm(m[:, :2], axis=1, keepdims=True), 1e-12)
    phi = math.degrees(math.atan2(float(h[:, 1].mean()), float(h[:, 0].mean())))
    check["magnetic_north_azimuth_from_x_deg"] = phi
    if vertical == "down":
        ref = "NED" if abs(phi) < 45.0 else None
    else:
        ref = "ENU" if abs(phi - 90.0) < 45.0 else "NWU" if abs(phi) < 45.0 else None
    if ref is None:
        check["result"] = (f"magnetic north at {phi:.0f}° from the frame's x axis: not ENU, NWU "
                           f"or NED (a heading reset?); not converted")
        return None, False
    check["result"] = (f"{how} is sensor → {ref} (gravity {vertical}, magnetic north "
                       f"{phi:.0f}° from x); converted to sensor → ENU")
    return ref, flip
