"""What the sub-commands share: reading a recording that must hold inertial readings,
checking output paths before the work (a typo in a folder should not cost a long run), and
one-line messages for errors."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..recording import Recording


def os_message(exc: OSError) -> str:
    """A one-line message for an OSError that names the file once: ``"[Errno 2] No such file
    or directory: 'x'"`` becomes ``"x: No such file or directory"``."""
    # Our own OSErrors already name the file in their text.
    msg = exc.strerror or str(exc)
    name = exc.filename
    return msg if name is None or str(name) in msg else f"{name}: {msg}"


def add_format(p: argparse.ArgumentParser) -> None:
    """``--format NAME``: force a reader instead of detecting the format from the content."""
    from ..io import formats

    p.add_argument("--format", choices=sorted(formats()), metavar="NAME",
                   help="read FILE as this format instead of detecting it from the content: "
                        + ", ".join(sorted(formats())))


def add_load_options(p: argparse.ArgumentParser) -> None:
    """``--format`` and the options of :func:`strapdown.load` a user needs for a file that
    does not say everything itself: ``--units``, ``--rate``, ``--calibration``."""
    add_format(p)
    p.add_argument("--units", action="append", metavar="KIND=UNIT[,...]",
                   help="units of CSV columns whose header has none, by channel kind or "
                        "column, e.g. 'time=ms,acc=g,gyr=deg/s,mag=uT' (repeatable)")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="sample rate of a file without time stamps (x-io x-IMU, BROAD)")
    p.add_argument("--calibration", action="append", metavar="JSON",
                   help="apply this calibration file (from 'strapdown calibrate') after "
                        "reading; repeat for one file per sensor")
    p.add_argument("--read", action="append", metavar="OPTION=VALUE",
                   help="an option of the file's reader (each format's are listed by "
                        "strapdown.io.reader_options, docs/formats.md), e.g. platform=ios "
                        "(Sensor Logger), clock=sensor (IPIN), mag_field_ut=40 (Xsens); "
                        "repeatable")


def load_options(args: argparse.Namespace) -> dict:
    """The :func:`strapdown.load` options of :func:`add_load_options` that were given.

    Raises ValueError for a ``--units`` item that is not ``KIND=UNIT`` or a rate that is not
    a positive number."""
    opts: dict = {}
    if getattr(args, "units", None):
        units: dict[str, str] = {}
        for item in ",".join(args.units).split(","):
            kind, eq, unit = item.partition("=")
            if not item.strip():
                continue
            if not eq or not kind.strip() or not unit.strip():
                # 'acc:g' is the likeliest slip; say the fix rather than only the rule
                k, colon, u = item.partition(":")
                hint = f"; write {k.strip()}={u.strip()}" if colon and k.strip() and u.strip() \
                    else ""
                raise ValueError(f"--units: {item!r} is not KIND=UNIT (e.g. acc=g, gyr=deg/s, "
                                 f"time=ms){hint}")
            key = kind.strip()
            if key in units and units[key] != unit.strip():
                raise ValueError(f"--units: {key} given twice ({units[key]} and "
                                 f"{unit.strip()}); give one unit per channel")
            units[key] = unit.strip()
        opts["units"] = units
    rate = getattr(args, "rate", None)
    if rate is not None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"--rate: {rate!r} Hz; expected a positive number")
        opts["rate"] = rate
    if getattr(args, "calibration", None):
        opts["calibration"] = list(args.calibration)
        _warn_recalibrating(getattr(args, "sensor", None), opts["calibration"])
    for item in getattr(args, "read", None) or []:
        key, eq, text = (x.strip() for x in item.partition("="))
        if not eq or not key.isidentifier():
            raise ValueError(f"--read: {item!r} is not OPTION=VALUE (e.g. platform=ios)")
        if key in ("units", "rate", "calibration"):
            raise ValueError(f"--read {key}=…: give it as --{key}")
        if key in opts:
            raise ValueError(f"--read: {key} given twice")
        opts[key] = reader_value(text)
    return opts


def reader_value(text: str) -> bool | int | float | str | None:
    """A ``--read`` value as the reader options take it: ``true``/``false``, ``none``, an
    integer, a float, else the text itself (``auto``, ``ios``, a path)."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "none":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _warn_recalibrating(sensor: str | None, files: list[str]) -> None:
    """``strapdown calibrate SENSOR --calibration F``: warn when F already corrects SENSOR,
    since the new fit then describes what F left over, not the raw sensor, and applying it to
    raw readings (instead of F) would be wrong."""
    import warnings

    from ..calibration import Calibration, CalibrationWarning

    key = {"accel": "acc", "gyro": "gyr", "mag": "mag"}.get(sensor or "")
    if key is None:
        return
    for f in files:
        try:
            cal = Calibration.load(f)
        except (OSError, ValueError):
            continue  # load() reports a missing or broken file with its reason
        if key in cal.sensors:
            warnings.warn(f"--calibration {f} already corrects {key}, the sensor being "
                          f"calibrated: this fit is of the corrected readings (a check of that "
                          f"file: offsets near zero), not of the raw sensor",
                          CalibrationWarning, stacklevel=2)


def load_inertial(path: str, format: str | None = None, **options) -> Recording:
    """:func:`strapdown.load` (with ``options``, see :func:`load_options`) for commands that
    need gyroscope and accelerometer samples.

    Raises ValueError naming the file for a trajectory (a TUM file holds poses, no readings)
    and for a recording whose gyroscope or accelerometer has no finite sample: estimating
    from nothing would only write NaN rows.
    """
    import strapdown as sd

    rec = sd.load(path, format=format, **options)
    if rec.meta.get("kind") == "trajectory":
        raise ValueError(f"{path}: a trajectory (format {rec.meta.get('format', '')}: poses, no "
                         f"inertial readings); this command needs gyroscope and accelerometer "
                         f"samples. A trajectory is the estimate or reference of "
                         f"'strapdown eval'")
    for name, what in (("gyr", "gyroscope"), ("acc", "accelerometer")):
        a = np.asarray(getattr(rec, name))
        if len(a) and not np.isfinite(a).all(axis=1).any():
            raise ValueError(f"{path}: the {what} has no finite sample (all {len(a)} are "
                             f"NaN/Inf); nothing to estimate from")
    if len(rec) < 2:
        raise ValueError(f"{path}: {len(rec)} sample(s); expected a recording of at least 2")
    return rec


def check_output(path: str | Path, what: str) -> Path:
    """Raise ValueError now if ``path`` cannot be written as the ``what`` (e.g. "CSV"): a
    folder, a missing folder, no permission. Probes by opening for append (an existing file
    is not changed; a probe file is removed again)."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{p}: is a folder; expected the name of the {what} to write")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        # the folder, not the file, is what is missing (the report says it the same way)
        raise ValueError(f"{p}: cannot write the {what}: the folder {parent} does not exist")
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as e:
        raise ValueError(f"{p}: cannot write the {what}: {e.strerror}") from None
    if not existed:
        p.unlink()
    return p


def check_plot(path: str | Path) -> Path:
    """:func:`check_output` for a figure, and an extension matplotlib can write (none means
    PNG)."""
    from matplotlib.backend_bases import FigureCanvasBase

    p = Path(path)
    ext = p.suffix.lower().lstrip(".")
    kinds = FigureCanvasBase.get_supported_filetypes()
    if ext and ext not in kinds:
        raise ValueError(f"{p}: cannot write a plot as .{ext}; use one of "
                         f"{', '.join('.' + k for k in sorted(kinds))}")
    return check_output(p, "plot")


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return v


def non_negative(text: str) -> float:
    """argparse type: a finite number >= 0."""
    v = float(text)
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return v


def progress(i: int, n: int, what: str, stream=None) -> None:
    """Progress of ``i`` of ``n`` items on stderr (``what``: the current one). On a terminal
    the bar is redrawn in place (a newline once ``i == n``); in a log (CI, a pipe) only about
    every tenth item gets a line, so a long run does not flood the log."""
    import sys

    out = stream if stream is not None else sys.stderr
    n = max(n, 1)
    if out.isatty():
        bar = "#" * int(30 * i / n)
        end = "\n" if i >= n else ""
        print(f"\r[{bar:<30}] {i}/{n} {what[:40]:<40}", end=end, file=out, flush=True)
    elif i >= n or i % max(1, n // 10) == 0:
        print(f"{i}/{n} {what}", file=out, flush=True)


def recording_files(paths: list[str], format: str | None = None
                    ) -> tuple[list[Path], list[str]]:
    """The recordings named by ``paths`` (files, and the files directly in each folder, sorted
    by name) and one line per entry of a folder that was left out, saying why.

    A file named directly is always kept (reading it reports what is wrong). In a folder a
    file is kept when a reader recognises its content (``format`` given: every file), except
    trajectories (TUM: poses, no readings); sub-folders and hidden files are not searched.
    """
    from ..io import READERS
    from ..io._common import read_head

    files: list[Path] = []
    skipped: list[str] = []
    for name in paths:
        p = Path(name)
        if not p.is_dir():
            files.append(p)
            continue
        for c in sorted(p.iterdir()):
            if c.name.startswith("."):
                continue
            if c.is_dir():
                skipped.append(f"{c}: a folder (folders inside a folder are not searched)")
                continue
            if format is not None:
                files.append(c)
                continue
            try:
                head = read_head(c)
            except OSError as e:
                skipped.append(f"{c}: cannot read it ({e.strerror})")
                continue
            kind = None
            for mod in READERS:
                try:
                    if mod.sniff(c, head):
                        kind = getattr(mod, "FORMAT", mod.__name__.rsplit(".", 1)[-1])
                        break
                except Exception:  # a sniffer choking on odd content is a "no"
                    continue
            if kind is None:
                skipped.append(f"{c}: not a recording format strapdown reads")
            elif kind == "tum":
                skipped.append(f"{c}: a TUM trajectory (poses, no inertial readings)")
            else:
                files.append(c)
    return files, skipped
