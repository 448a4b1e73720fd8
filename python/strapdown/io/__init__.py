"""Readers and writers. :func:`load` detects the format from the file's content.

Each reader module exposes ``sniff(path, head: bytes) -> bool`` (cheap: looks at the first
bytes / names only) and ``read(path, **options) -> Recording``, and may name itself with
``FORMAT`` (default: the module name) and ``DESCRIPTION``. :data:`READERS` lists them in the
order they are tried. gzip-compressed files are read transparently by the readers here.
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path
from types import ModuleType

from ..recording import Recording
from . import (
    broad,
    euroc,
    ipin,
    lord,
    msindoor,
    oxiod,
    phyphox,
    pyshoe,
    ronin,
    sensorlogger,
    strapdown_csv,
    tum,
    xio,
    xsens,
)
from ._clean import RepairWarning
from ._common import ReadError, is_hdf5, is_mat5, mat_variables, read_head
from .strapdown_csv import write_csv
from .tum import read_tum, write_tum

__all__ = ["READERS", "ReadError", "RepairWarning", "formats", "load", "read_tum",
           "reader_options", "write_csv", "write_tum"]

# Tried in this order by load(): the binary formats first, then the text formats whose
# headers are most specific (x-io's and Xsens' named columns would also pass the strapdown CSV
# sniffer).
READERS: tuple[ModuleType, ...] = (broad, pyshoe, lord, xio, ronin, ipin, msindoor, euroc,
                                    oxiod, tum, phyphox, sensorlogger, xsens, strapdown_csv)


def _name(mod: ModuleType) -> str:
    return getattr(mod, "FORMAT", mod.__name__.rsplit(".", 1)[-1])


def formats() -> dict[str, str]:
    """Format names accepted by ``load(format=...)``, with a one-line description each."""
    return {_name(m): getattr(m, "DESCRIPTION", "") for m in READERS}


def _canon(name: str) -> str:
    return "".join(c for c in name.lower() if c.isalnum())


def _describe_head(p: Path, head: bytes) -> str:
    if is_mat5(head) or is_hdf5(head):
        names = sorted(mat_variables(p))
        if not names:
            return "MATLAB/HDF5 content with no readable variables (truncated?)"
        shown = ", ".join(names[:10]) + (", …" if len(names) > 10 else "")
        return f"MATLAB/HDF5 variables: {shown}"
    first = head.split(b"\n", 1)[0][:80]
    if first and all(32 <= c < 127 or c in (9, 13) for c in first):
        return f"first line {first.decode('ascii').rstrip()!r}"
    return f"first bytes {head[:16]!r}"


def load(path: str | os.PathLike, *, format: str | None = None, **options) -> Recording:
    """Read one recording, detecting its format from the content (not the file name).

    ``path`` a file (gzip-compressed is fine); ``format`` forces a reader by name (see
    :func:`formats`); ``options`` are passed to that reader's ``read`` (e.g. ``rate=`` in Hz
    for formats without timestamps, ``units=`` for a CSV header without units;
    :func:`reader_options` lists each format's); ``calibration=`` a
    :class:`~strapdown.Calibration`, the path of its JSON file, or a list of them (one per
    sensor, as ``strapdown calibrate`` writes them), applied to the recording after reading.
    Returns a :class:`~strapdown.Recording` in SI units and strapdown's axis conventions, with
    ``meta["format"]`` set.

    Raises FileNotFoundError for a missing file, IsADirectoryError for a folder, ValueError
    for an unknown ``format`` name or an option the detected format does not take, and
    :class:`ReadError` for an empty file, content no reader recognises (the message lists the
    formats tried) or a damaged file.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise FileNotFoundError(2, f"strapdown.load: no such file: {p}", str(p))
    if p.is_dir():
        files = sorted(c.name for c in p.iterdir() if c.is_file())[:8]
        hint = f"; it holds e.g. {', '.join(files)}" if files else " (it holds no files)"
        raise IsADirectoryError(21, f"strapdown.load: {p} is a folder, expected one recording "
                                    f"file{hint}", str(p))
    head = read_head(p)
    if not head.strip():
        raise ReadError("the file is empty (expected a recording)", path=p)
    if head[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise ReadError("the file is UTF-16 text; save it as UTF-8 (or ASCII) text", path=p)

    if format is not None:
        by_name = {_canon(_name(m)): m for m in READERS}
        reader = by_name.get(_canon(format))
        if reader is None:
            raise ValueError(f"strapdown.load: unknown format {format!r}; known formats: "
                             f"{', '.join(_name(m) for m in READERS)}")
    else:
        reader = None
        problems = []
        for mod in READERS:
            try:
                if mod.sniff(p, head):
                    reader = mod
                    break
            except Exception as e:  # a sniffer choking on odd content is a "no", but say why
                problems.append(f"{_name(mod)}: {type(e).__name__}: {e}")
        if reader is None:
            tried = ", ".join(_name(m) for m in READERS)
            extra = f" ({'; '.join(problems)})" if problems else ""
            raise ReadError(f"content not recognised as any known format "
                            f"({_describe_head(p, head)}); tried {tried}{extra}. Pass format= "
                            f"(command line: --format) to force one.", path=p)
    calibration = options.pop("calibration", None)
    taken = reader_options(_name(reader))
    wrong = [k for k in options if k not in taken]
    if wrong:
        raise ValueError(f"strapdown.load: {p}: format {_name(reader)} does not take option "
                         f"{wrong[0]!r}; its options: {', '.join(taken) or 'none'} (and "
                         f"calibration, for every format)")
    units = options.get("units")
    if reader is strapdown_csv and units:
        options["units"] = _csv_units(units, p)
    rec = reader.read(p, **options)
    if reader is strapdown_csv and units:
        _warn_header_units(rec, options["units"], p)
    rec.meta.setdefault("format", _name(reader))
    if not rec.source:
        rec.source = str(p)
    if calibration is not None:
        from ..calibration import Calibration

        many = calibration if isinstance(calibration, (list, tuple)) else [calibration]
        cals = [c if isinstance(c, Calibration) else Calibration.load(c) for c in many]
        names = [(getattr(c, "sensor", "") or "a calibration") if isinstance(c, Calibration)
                 else str(c) for c in many]
        rec = Calibration.combine(cals, names).apply(rec)
        _warn_other_sensor(rec, cals, names)
    return rec


def _csv_units(units, p: Path) -> dict[str, str]:
    """``units=`` for a strapdown CSV with every key as the reader looks it up (a channel
    kind such as ``acc`` or a column such as ``acc_x``; ``accel``, ``gyro``, ``ax``, ``t`` are
    taken too). A key that names no channel, or a unit the channel does not have, raises
    ValueError now: a misspelt key would otherwise be ignored and the error would say the
    unit is missing."""
    from .strapdown_csv import CHANNELS, UNITS

    kinds = {k for k in UNITS if k != "valid"}
    out: dict[str, str] = {}
    for key, unit in dict(units).items():
        c = "".join(ch for ch in str(key).lower() if ch.isalnum())
        if c in kinds or c == "time":
            name, kind = c, c
        elif c in CHANNELS:
            name = CHANNELS[c]
            kind = "time" if name == "t" else name.split("_")[0]
        elif c + "x" in CHANNELS:
            name = kind = CHANNELS[c + "x"].split("_")[0]
        else:
            raise ValueError(f"strapdown.load: {p}: units: {key!r} is not a channel; expected "
                             f"one of {', '.join(sorted(kinds))} or a column such as acc_x")
        if str(unit).strip().lower() not in UNITS[kind]:
            accepted = ", ".join(sorted(u for u in UNITS[kind] if u))
            raise ValueError(f"strapdown.load: {p}: units: unknown unit {unit!r} for {key}; "
                             f"accepted units for {kind}: {accepted}")
        out[name] = str(unit)
    return out


def _warn_header_units(rec: Recording, units: dict[str, str], p: Path) -> None:
    """Warn where the header's own unit won over a different ``units=`` entry."""
    import warnings

    from .strapdown_csv import UNITS

    overruled: dict[tuple[str, str], list[str]] = {}
    for ch, have in rec.meta.get("file_units", {}).items():
        kind = "time" if ch == "t" else ch.split("_")[0]
        given = units.get(ch, units.get(kind))
        if given is None:
            continue
        table = UNITS[kind]
        if table.get(given.strip().lower()) != table.get(have.strip().lower()):
            overruled.setdefault((given, have), []).append(ch)
    for (given, have), chans in overruled.items():
        warnings.warn(f"{p}: the header gives {', '.join(chans)} in {have}; used that, not the "
                      f"{given} of units= (units= is for columns without a unit)",
                      RepairWarning, stacklevel=3)


def _warn_other_sensor(rec: Recording, cals: list, names: list[str]) -> None:
    """Warn when a calibration file names another device than the recording."""
    import warnings

    from ..calibration import CalibrationWarning

    own = (rec.sensor or "").strip()
    for c, name in zip(cals, names, strict=True):
        theirs = (c.sensor or "").strip()
        if own and theirs and own.lower() != theirs.lower():
            warnings.warn(f"{name}: a calibration of sensor {theirs!r}, applied to "
                          f"{rec.source or 'the recording'} of sensor {own!r}; check it is the "
                          f"same device", CalibrationWarning, stacklevel=3)


def reader_options(format: str) -> tuple[str, ...]:
    """The keyword options that format ``format``'s reader takes (see :func:`formats`)."""
    by_name = {_canon(_name(m)): m for m in READERS}
    mod = by_name.get(_canon(format))
    if mod is None:
        raise ValueError(f"unknown format {format!r}; known formats: "
                         f"{', '.join(_name(m) for m in READERS)}")
    params = inspect.signature(mod.read).parameters.values()
    return tuple(q.name for q in params if q.kind is inspect.Parameter.KEYWORD_ONLY)
