"""TUM RGB-D trajectory files (documented in docs/formats.md): one pose per line,
``timestamp tx ty tz qx qy qz qw`` separated by spaces (seconds, metres, a unit quaternion
stored **x, y, z, w**), ``#`` comment lines. A TUM pose rotates body-frame vectors into the
file's world frame, so in our order it is ``quat_wxyz = [qw, qx, qy, qz]``, body → world.

:func:`read_tum` / :func:`write_tum` work on arrays; :func:`read` wraps a trajectory as a
:class:`Recording` (for :func:`strapdown.load`) whose ground truth is the trajectory.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..recording import Recording, Truth
from ._clean import RepairWarning, clean_time_series, column_floats, ends_line, split_fields
from ._common import ReadError, decode_text, read_bytes

__all__ = ["COLUMNS", "FORMAT", "DESCRIPTION", "read", "read_tum", "sniff", "write_tum"]

FORMAT = "tum"
DESCRIPTION = "TUM RGB-D trajectory: 'timestamp tx ty tz qx qy qz qw' per line"
COLUMNS = ("timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw")
#: Quaternions whose norm is off by more than this are normalised (with a warning); smaller
#: deviations are the file's rounding and are kept as written.
NORM_TOL = 1e-3


def _data_lines(text: str) -> tuple[list[str], np.ndarray]:
    lines = text.splitlines()
    keep = [i for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
    rows = [" ".join(lines[i].replace(",", " ").split()) for i in keep]
    return rows, np.asarray(keep, dtype=np.int64) + 1


def sniff(path: Path, head: bytes) -> bool:
    """True if the first non-comment lines each hold exactly 8 numbers separated by spaces
    (or commas) and the 4 last ones have unit norm."""
    try:
        text = head.removeprefix(b"\xef\xbb\xbf").decode("ascii")  # a UTF-8 BOM is allowed
    except UnicodeDecodeError:
        return False
    rows, _ = _data_lines(text)
    if len(head) >= 4096 and rows and not text.endswith("\n"):
        rows = rows[:-1]  # the head may cut the last line
    rows = rows[:5]
    if not rows:
        return False
    for r in rows:
        parts = r.split(" ")
        if len(parts) != 8:
            return False
        try:
            v = [float(p) for p in parts]
        except ValueError:
            return False
        if abs(float(np.linalg.norm(v[4:])) - 1.0) > 0.01:
            return False
    return True


def read_tum(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a TUM trajectory: ``(t (N,) s, pos (N, 3) m, quat_wxyz (N, 4))``, reordered from
    the file's ``qx qy qz qw``.

    Raises ReadError for an empty file, a line without 8 fields (a truncated last line is
    dropped with a warning) or a field that is not a number (naming line and column).
    Out-of-order and duplicated timestamps, NaN/Inf values and gaps are repaired / reported by
    :func:`~strapdown.io._clean.clean_time_series` (RepairWarning). Quaternions off unit norm
    by more than ``NORM_TOL`` are normalised with a warning; a zero quaternion raises.
    """
    t, pos, quat, _, _ = _read(Path(path))
    return t, pos, quat


def _read(path: Path):
    name = str(path)
    text, _ = decode_text(read_bytes(path), path)
    rows, line_no = _data_lines(text)
    if not rows:
        raise ReadError("no poses (empty or only comments); expected lines "
                        "'timestamp tx ty tz qx qy qz qw'", path=name)
    tokens, line_no, notes = split_fields(rows, " ", 8, source=name, line_numbers=line_no,
                                          last_line=int(line_no[-1]),
                                          text_ends_line=ends_line(text))
    if not tokens:
        raise ReadError("no complete poses", path=name)
    cols = [column_floats(tokens, 8, j, name=c, source=name, line_numbers=line_no)
            for j, c in enumerate(COLUMNS)]
    t = cols[0]
    pos = np.column_stack(cols[1:4])
    quat = np.column_stack([cols[7], cols[4], cols[5], cols[6]])
    norm = np.linalg.norm(quat, axis=1)
    zero = np.isfinite(norm) & (norm == 0)
    if zero.any():
        i = int(np.argmax(zero))
        raise ReadError("quaternion is zero: not an orientation", path=name,
                        line=int(line_no[i]), sample=i)
    off = np.isfinite(norm) & (np.abs(norm - 1.0) > NORM_TOL)
    if off.any():
        i = int(np.argmax(off))
        msg = (f"{name}: {int(off.sum())} quaternions are not unit (first at line "
               f"{int(line_no[i])}, norm {norm[i]:.6g}); normalised")
        notes.append(msg)
        warnings.warn(msg, RepairWarning, stacklevel=3)
        quat[off] /= norm[off, None]
    t, ch, valid, clean_notes = clean_time_series(t, {"pos": pos, "quat": quat}, source=name,
                                                  line_numbers=line_no)
    return t, ch["pos"], ch["quat"], valid, notes + clean_notes


def read(path: Path, **options) -> Recording:
    """A TUM trajectory as a :class:`Recording` for :func:`strapdown.load`.

    The file holds poses, not inertial readings: ``gyr`` and ``acc`` are NaN with ``valid``
    all False (say so loudly rather than invent readings), and the poses are the ground truth:
    ``truth.pos`` (N, 3) m and ``truth.quat_wxyz`` (N, 4) body → the file's world frame, with
    ``pos_frame="tum"``. ``meta["kind"] = "trajectory"``. Use :func:`read_tum` for plain
    arrays.
    """
    if options:
        raise TypeError(f"tum.read: unexpected options {', '.join(options)}")
    path = Path(path)
    t, pos, quat, ok, notes = _read(path)
    n = len(t)
    nan3 = np.full((n, 3), np.nan)
    pos_ok = ok & np.isfinite(pos).all(axis=1)
    quat_ok = ok & np.isfinite(quat).all(axis=1)
    truth = Truth(quat_wxyz=quat, quat_valid=quat_ok, pos=pos, pos_valid=pos_ok,
                  pos_frame="tum")
    meta = {"format": FORMAT, "kind": "trajectory", "repairs": notes,
            "file_units": {"t": "s", "pos": "m"},
            "notes": ["TUM trajectory: no inertial readings; gyr/acc are NaN and valid is "
                      "False everywhere; the poses are in truth"]}
    return Recording(t=t, gyr=nan3, acc=nan3.copy(), source=str(path), truth=truth,
                     valid=np.zeros(n, dtype=bool), meta=meta)


def write_tum(path, t, pos, quat_wxyz) -> Path:
    """Write poses as a TUM trajectory: ``t`` (N,) s, ``pos`` (N, 3) m, ``quat_wxyz`` (N, 4)
    body → world, stored in TUM's order ``qx qy qz qw``. Floats use ``repr`` (shortest
    round-trip text), so :func:`read_tum` returns identical arrays. Returns the path."""
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    n = len(t)
    pos = np.asarray(pos, dtype=np.float64)
    q = np.asarray(quat_wxyz, dtype=np.float64)
    if pos.shape != (n, 3):
        raise ValueError(f"write_tum: pos has shape {pos.shape}, expected ({n}, 3)")
    if q.shape != (n, 4):
        raise ValueError(f"write_tum: quat_wxyz has shape {q.shape}, expected ({n}, 4)")
    table = np.column_stack([t, pos, q[:, 1:4], q[:, 0]]).tolist()
    body = "".join(" ".join(map(repr, row)) + "\n" for row in table)
    path = Path(path)
    path.write_text("# " + " ".join(COLUMNS) + "\n" + body, encoding="ascii")
    return path
