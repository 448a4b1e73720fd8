"""strapdown's own CSV format (documented in docs/formats.md): one header row with units,
optional ``#`` comment lines before it, one sample per row::

    # strapdown-csv 1
    # sensor: LSM9DS1
    t (s),gyr_x (rad/s),gyr_y (rad/s),gyr_z (rad/s),acc_x (m/s^2),acc_y (m/s^2),acc_z (m/s^2),...
    0.0,0.001,-0.002,0.0005,0.12,-0.03,9.81,...

(``...`` continues with ``mag_x (uT),mag_y (uT),mag_z (uT)`` and ``pressure (hPa)`` when present.)

The reader also accepts other units (converted to SI at once), other channel spellings
(``gyro_x``, ``gx``, ``accel_x``, ``ax``, ``time``...), ``;`` or tab as separator, and an optional
``valid`` column (0/1). :func:`write_csv` writes the canonical form with shortest round-trip
float precision, so write → read is exact.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..recording import Recording
from ._clean import (
    RepairWarning,
    clean_time_series,
    column_floats,
    ends_line,
    split_fields,
)
from ._common import ReadError, check_plausible, decode_text, read_bytes

__all__ = ["CHANNELS", "UNITS", "FORMAT_TAG", "read", "sniff", "write_csv"]

FORMAT_TAG = "strapdown-csv 1"
FORMAT = "strapdown_csv"
DESCRIPTION = "strapdown CSV: header row with units (t (s), gyr_x (rad/s), …, acc_x (m/s^2), …)"

_G0 = 9.80665  # standard gravity, m/s² per g
_DEG = math.pi / 180.0

#: Accepted units per channel kind (lower case) and the factor to the SI unit of the kind.
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6,
             "ns": 1e-9},
    "gyr": {"rad/s": 1.0, "rad/sec": 1.0, "deg/s": _DEG, "deg/sec": _DEG, "dps": _DEG,
            "°/s": _DEG},
    "acc": {"m/s^2": 1.0, "m/s²": 1.0, "m/s2": 1.0, "m/s/s": 1.0, "g": _G0, "mg": 1e-3 * _G0},
    "mag": {"ut": 1.0, "µt": 1.0, "μt": 1.0, "nt": 1e-3, "gauss": 100.0, "g": 100.0,
            "gs": 100.0, "mg": 0.1, "mgauss": 0.1},
    "pressure": {"hpa": 1.0, "mbar": 1.0, "pa": 0.01, "kpa": 10.0},
    "valid": {"": 1.0, "bool": 1.0, "1": 1.0},
}
_SI = {"time": "s", "gyr": "rad/s", "acc": "m/s^2", "mag": "uT", "pressure": "hPa",
       "valid": ""}

_AXES = ("x", "y", "z")
_ALIASES: dict[str, tuple[str, ...]] = {
    "t": ("t", "time", "timestamp", "ts", "times"),
    "gyr": ("gyr", "gyro", "gyroscope", "g", "w", "omega", "angvel", "rate"),
    "acc": ("acc", "accel", "accelerometer", "a"),
    "mag": ("mag", "magn", "magnetometer", "m"),
    "pressure": ("pressure", "pres", "press", "baro", "barometer", "p"),
    "valid": ("valid",),
}


def _canon(name: str) -> str:
    return re.sub(r"[\s_\-.]", "", name.lower())


#: Canonical channel name for every accepted spelling (after lower-casing and removing
#: spaces, ``_``, ``-`` and ``.``).
CHANNELS: dict[str, str] = {}
for _group, _names in _ALIASES.items():
    for _n in _names:
        if _group in ("gyr", "acc", "mag"):
            for _a in _AXES:
                CHANNELS[_n + _a] = f"{_group}_{_a}"
        else:
            CHANNELS[_n] = _group

_HEADER_RE = re.compile(r"^\s*(.*?)\s*(?:[(\[]\s*([^)\]]*?)\s*[)\]])?\s*$")
_REQUIRED = ["t", "gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"]
_MAG = ["mag_x", "mag_y", "mag_z"]


def _kind(channel: str) -> str:
    return "time" if channel == "t" else channel.split("_")[0]


def _separator(header: str) -> str:
    for sep in (",", ";", "\t"):
        if sep in header:
            return sep
    return ","


def _parse_header(header: str, sep: str) -> list[tuple[str, str | None, str]]:
    """``(raw column text, unit or None, canonical channel or '')`` per column."""
    cols = []
    for raw in header.split(sep):
        text = raw.strip().strip('"').strip("'")
        m = _HEADER_RE.match(text)
        assert m is not None  # every part of the pattern is optional: it matches any line
        name, unit = m.group(1), m.group(2)
        cols.append((text, unit, CHANNELS.get(_canon(name), "")))
    return cols


def _split_head(lines: list[str]) -> tuple[int, dict[str, str]]:
    """Index of the header row and the ``# key: value`` comments before it."""
    info: dict[str, str] = {}
    for i, line in enumerate(lines):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            body = s.lstrip("#").strip()
            if body.lower().startswith("strapdown-csv"):
                info["format"] = body
            elif ":" in body:
                k, v = body.split(":", 1)
                info[k.strip().lower()] = v.strip()
            continue
        return i, info
    return -1, info


def sniff(path: Path, head: bytes) -> bool:
    """True if the file starts with the ``# strapdown-csv`` tag, or its header row names a
    time column and all six gyroscope/accelerometer columns (any accepted spelling)."""
    text = head.decode("utf-8", errors="replace").removeprefix("\ufeff")
    lines = text.splitlines()
    if any(ln.lstrip("# ").lower().startswith("strapdown-csv") for ln in lines[:20]
           if ln.startswith("#")):
        return True
    i, _ = _split_head(lines)
    if i < 0 or (i == len(lines) - 1 and not text.endswith("\n")):
        return False
    have = {c for _, _, c in _parse_header(lines[i], _separator(lines[i]))}
    return set(_REQUIRED) <= have


def read(path: Path, *, units: Mapping[str, str] | None = None) -> Recording:
    """Read a strapdown CSV file (or any CSV with a unit-labelled header of accepted channel
    names) into a :class:`Recording` in SI units.

    ``units`` gives units for columns whose header has none, by channel kind or column,
    e.g. ``{"acc": "g", "gyr": "deg/s"}``. Raises ReadError for a missing required column, an
    unknown or missing unit, an empty or header-only file, text in a number field (naming the
    line and column); a truncated last line is dropped with a warning; time-order problems,
    NaN/Inf and gaps are handled by :func:`clean_time_series` (notes in ``meta["repairs"]``).
    """
    path = Path(path)
    name = str(path)
    text, _ = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    if not any(ln.strip() for ln in lines):
        raise ReadError("file is empty; expected a header row like 't (s),gyr_x (rad/s),...' "
                        "followed by samples", path=name)
    h, info = _split_head(lines)
    if h < 0:
        raise ReadError("only comment lines, no header row and no samples", path=name)
    sep = _separator(lines[h])
    cols = _parse_header(lines[h], sep)

    index: dict[str, int] = {}
    for j, (text_j, _, ch) in enumerate(cols):
        if not ch:
            continue
        if ch in index:
            raise ReadError(f"columns {cols[index[ch]][0]!r} and {text_j!r} both give channel "
                            f"{ch}", path=name, line=h + 1)
        index[ch] = j
    missing = [c for c in _REQUIRED if c not in index]
    if missing:
        raise ReadError(f"missing required column(s) {', '.join(missing)} in the header "
                        f"{lines[h].strip()[:120]!r}; required: {', '.join(_REQUIRED)} "
                        f"(accepted spellings in docs/formats.md)", path=name, line=h + 1)
    mag_have = [c for c in _MAG if c in index]
    if 0 < len(mag_have) < 3:
        raise ReadError(f"magnetometer columns incomplete: have {', '.join(mag_have)}, missing "
                        f"{', '.join(c for c in _MAG if c not in index)}", path=name,
                        line=h + 1)
    ignored = [cols[j][0] for j in range(len(cols)) if not cols[j][2]]

    scale: dict[str, float] = {}
    file_units: dict[str, str] = {}
    user = {k.lower(): v for k, v in (units or {}).items()}
    for ch, j in index.items():
        kind = _kind(ch)
        unit = cols[j][1]
        if unit is None:
            unit = user.get(ch, user.get(kind))
        if unit is None and kind == "valid":
            unit = ""
        accepted = ", ".join(sorted({u for u in UNITS[kind] if u} | {_SI[kind]}))
        if unit is None:
            raise ReadError(f"no unit in the header; write it as '{ch} ({_SI[kind]})' or "
                            f"pass units={{'{kind}': ...}} (command line: --units "
                            f"{kind}=UNIT); accepted units for {kind}: {accepted}",
                            path=name, line=h + 1, column=cols[j][0])
        factor = UNITS[kind].get(unit.strip().lower())
        if factor is None:
            raise ReadError(f"unknown unit {unit!r}; accepted units for {kind}: {accepted}",
                            path=name, line=h + 1, column=cols[j][0])
        scale[ch] = factor
        file_units[ch] = unit

    rows = lines[h + 1:]
    line_no = np.arange(h + 2, len(lines) + 1)
    # Blank and comment lines are rare: find candidates cheaply, then look closer.
    odd = [i for i, r in enumerate(rows) if not r or r[0] in "# \t"]
    skip = [i for i in odd if not rows[i].strip() or rows[i].lstrip().startswith("#")]
    if skip:
        keep = np.ones(len(rows), dtype=bool)
        keep[skip] = False
        rows = [r for r, k in zip(rows, keep, strict=True) if k]
        line_no = line_no[keep]
    if not rows:
        raise ReadError("header only, no samples after it", path=name, line=h + 1)
    nf = len(cols)
    tokens, line_no, notes = split_fields(rows, sep, nf, source=name, line_numbers=line_no,
                                          last_line=int(line_no[-1]),
                                          text_ends_line=ends_line(text))
    if not tokens:
        raise ReadError("no complete samples after the header", path=name, line=h + 1)

    def col(ch: str) -> np.ndarray:
        v = column_floats(tokens, nf, index[ch], name=ch, source=name, line_numbers=line_no)
        return v * scale[ch] if scale[ch] != 1.0 else v

    t = col("t")
    chans: dict[str, np.ndarray | None] = {
        c: col(c) for c in _REQUIRED[1:] + (_MAG if mag_have else []) + ["pressure"]
        if c in index}
    flag = None
    if "valid" in index:
        flag = col("valid")
    if flag is not None:
        chans["__valid"] = flag
    t, chans, valid, clean_notes = clean_time_series(t, chans, source=name,
                                                     line_numbers=line_no)
    notes += clean_notes
    if flag is not None:
        valid &= chans.pop("__valid") != 0

    def stack(names: list[str]) -> np.ndarray:
        parts = []
        for c in names:
            v = chans[c]
            assert v is not None  # a channel read above: cleaning keeps it an array
            parts.append(v)
        return np.column_stack(parts)

    mag = stack(_MAG) if mag_have else None
    notes += check_plausible(
        stack(_REQUIRED[4:7])[valid], stack(_REQUIRED[1:4])[valid],
        None if mag is None else mag[valid], name,
        units_from="the header or units= (command line: --units) says")
    meta: dict[str, Any] = {"format": "strapdown-csv", "file_units": file_units,
                            "header": info, "repairs": notes}
    if ignored:
        meta["ignored_columns"] = ignored
    if "gyr_calibrated" in info:
        state = _BOOL.get(info["gyr_calibrated"].lower())
        if state is None:
            msg = (f"{name}: header '# gyr_calibrated: {info['gyr_calibrated']}' is not true "
                   "or false; ignored (the gyroscope counts as calibrated)")
            notes.append(msg)
            warnings.warn(msg, RepairWarning, stacklevel=2)
        else:
            meta["gyr_calibrated"] = state
    return Recording(
        t=t, gyr=stack(_REQUIRED[1:4]), acc=stack(_REQUIRED[4:7]),
        mag=stack(_MAG) if mag_have else None, pressure=chans.get("pressure"),
        sensor=info.get("sensor", ""), source=str(path), valid=valid, meta=meta)


_BOOL = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}


def _arrays(rec_or_arrays) -> dict[str, Any]:
    if isinstance(rec_or_arrays, Recording):
        r = rec_or_arrays
        return {"t": r.t, "gyr": r.gyr, "acc": r.acc, "mag": r.mag, "pressure": r.pressure,
                "valid": r.valid, "sensor": r.sensor,
                "gyr_calibrated": r.meta.get("gyr_calibrated")}
    if isinstance(rec_or_arrays, Mapping):
        return dict(rec_or_arrays)
    raise TypeError("write_csv: expected a Recording or a mapping with keys t, gyr, acc "
                    "[, mag, pressure, valid, sensor]")


def write_csv(rec_or_arrays, path, *, comments: Mapping[str, str] | None = None) -> Path:
    """Write a :class:`Recording` (or a mapping with ``t`` (N,) s, ``gyr`` (N, 3) rad/s,
    ``acc`` (N, 3) m/s² and optional ``mag`` (N, 3) µT, ``pressure`` (N,) hPa, ``valid`` (N,)
    bool, ``sensor`` str) as strapdown CSV. Floats are written with ``repr`` (shortest text
    that reads back to the same float64), so :func:`read` returns identical arrays. A
    ``valid`` column is written only if some sample is invalid. A Recording's
    ``meta["gyr_calibrated"]`` (or the mapping's ``gyr_calibrated``) is kept as a
    ``# gyr_calibrated: true|false`` line. ``comments`` adds ``# key: value`` lines. Returns the
    path."""
    a = _arrays(rec_or_arrays)
    t = np.asarray(a["t"], dtype=np.float64)
    n = len(t)
    cols: list[np.ndarray] = [t[:, None]]
    header = ["t (s)"]

    def add(key: str, names: list[str], unit: str, k: int) -> None:
        v = a.get(key)
        if v is None:
            return
        v = np.asarray(v, dtype=np.float64).reshape(n, -1)
        if v.shape[1] != k:
            want = f"({n}, {k})" if k > 1 else f"({n},)"
            raise ValueError(f"write_csv: {key} has shape {np.shape(a[key])}, expected {want}")
        cols.append(v)
        header.extend(f"{c} ({unit})" for c in names)

    if a.get("gyr") is None or a.get("acc") is None:
        raise ValueError("write_csv: gyr and acc are required")
    add("gyr", _REQUIRED[1:4], "rad/s", 3)
    add("acc", _REQUIRED[4:7], "m/s^2", 3)
    add("mag", _MAG, "uT", 3)
    add("pressure", ["pressure"], "hPa", 1)
    valid = a.get("valid")
    if valid is not None and not np.all(valid):
        cols.append(np.asarray(valid, dtype=np.float64).reshape(n, 1))
        header.append("valid")
    table = np.hstack(cols).tolist()
    head = [f"# {FORMAT_TAG}"]
    if a.get("sensor"):
        head.append(f"# sensor: {a['sensor']}")
    if a.get("gyr_calibrated") is not None:
        head.append(f"# gyr_calibrated: {str(bool(a['gyr_calibrated'])).lower()}")
    for k, v in (comments or {}).items():
        head.append(f"# {k}: {v}")
    head.append(",".join(header))
    body = "\n".join(",".join(map(repr, row)) for row in table)
    path = Path(path)
    path.write_text("\n".join(head) + "\n" + body + ("\n" if table else ""), encoding="utf-8")
    return path
