"""Helpers shared by the readers: the error type, raw bytes (gzip-transparent), MATLAB/HDF5
variables, fast numeric CSV parsing, sensor-axis changes and unit plausibility checks."""

from __future__ import annotations

import gzip
import io
import os
import re
import warnings
import zlib
from functools import lru_cache
from pathlib import Path

import numpy as np

from ._clean import RepairWarning, clean_time_series, cut_last_value, shorten
from ._mat5 import mat5_problem

__all__ = [
    "FLIP_YZ",
    "G0",
    "GZIP_MAGIC",
    "HDF5_MAGIC",
    "MAT5_MAGIC",
    "ReadError",
    "apply_axes",
    "axes_meta",
    "check_plausible",
    "clean",
    "decode_text",
    "is_hdf5",
    "is_mat5",
    "kept_indices",
    "load_mat",
    "mat_variables",
    "matrix",
    "parse_table",
    "read_bytes",
    "read_head",
    "repair",
    "scalar",
    "split_unit",
]

#: Standard gravity, m/s² per g (ISO 80000-3), used for every g → m/s² conversion.
G0 = 9.80665
GZIP_MAGIC = b"\x1f\x8b"
HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
MAT5_MAGIC = b"MATLAB 5.0 MAT-file"
#: Rotation by 180° about x: turns a z-down (NED-like, e.g. MicroStrain) sensor frame into a
#: z-up one; ``ours = FLIP_YZ @ file``.
FLIP_YZ = np.diag([1.0, -1.0, -1.0])


class ReadError(ValueError):
    """A file could not be read as the format it claims (or any known format).

    The message names the file and, where known, the line / sample / column and what was
    expected; the same facts are kept as attributes ``path``, ``line``, ``sample``,
    ``column`` (None when unknown).
    """

    def __init__(self, message: str, *, path: str | os.PathLike | None = None,
                 line: int | None = None, sample: int | None = None,
                 column: str | None = None) -> None:
        self.path = None if path is None else str(path)
        self.line, self.sample, self.column = line, sample, column
        where = [self.path] if self.path else []
        if line is not None:
            where.append(f"line {line}")
        if sample is not None:
            where.append(f"sample {sample}")
        if column is not None:
            where.append(f"column {column!r}")
        super().__init__(": ".join([*where, message]) if where else message)


ReadError.__module__ = "strapdown.io"


# ---------------------------------------------------------------- raw bytes and text

def read_bytes(path: Path) -> bytes:
    """The whole file, decompressed when it is gzip."""
    data = Path(path).read_bytes()
    if data[:2] == GZIP_MAGIC:
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as e:
            raise ReadError(f"gzip data is corrupt ({e})", path=path) from e
    return data


def read_head(path: Path, n: int = 65536) -> bytes:
    """The first ``n`` bytes of the (decompressed, if gzip) content."""
    with open(path, "rb") as f:
        head = f.read(n)
    if head[:2] == GZIP_MAGIC:
        try:
            with gzip.open(path, "rb") as g:
                head = g.read(n)
        except (OSError, EOFError, zlib.error) as e:
            raise ReadError(f"gzip data is corrupt ({e})", path=path) from e
    return head


def decode_text(data: bytes, path: Path) -> tuple[str, str]:
    """Text and the encoding used: UTF-8 (BOM allowed), else Latin-1 (only the header can
    hold non-ASCII characters in the formats read here). NUL bytes raise ReadError naming
    the line: no text format holds them, they are a damaged write (or UTF-16 text)."""
    nul = data.find(b"\x00")
    if nul >= 0:
        if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
            raise ReadError("the file is UTF-16 text; save it as UTF-8 (or ASCII) text",
                            path=path)
        kind = ("a MATLAB v5 .mat file" if is_mat5(data) else "an HDF5 / MATLAB v7.3 file"
                if is_hdf5(data) else "a zip archive" if data[:4] == b"PK\x03\x04" else None)
        if kind:
            raise ReadError(f"{kind}, not text: this format is read from text files (leave "
                            f"out format= / --format to detect the file's format)", path=path)
        raise ReadError("NUL bytes in a text file (a damaged write, e.g. a logger that lost "
                        "power); remove them or cut the file before this line",
                        path=path, line=data.count(b"\n", 0, nul) + 1)
    try:
        return data.decode("utf-8-sig"), "utf-8"
    except UnicodeDecodeError:
        return data.decode("latin-1"), "latin-1"


def _binary(path: Path):
    """``path`` itself, or an in-memory copy of its decompressed bytes if it is gzip."""
    with open(path, "rb") as f:
        gz = f.read(2) == GZIP_MAGIC
    return io.BytesIO(read_bytes(path)) if gz else path


# ---------------------------------------------------------------- MATLAB / HDF5

def is_mat5(head: bytes) -> bool:
    return head.startswith(MAT5_MAGIC)


def is_hdf5(head: bytes) -> bool:
    """HDF5 superblock at offset 0 (plain HDF5) or 512 (MATLAB v7.3 with its text header)."""
    return head[:8] == HDF5_MAGIC or head[512:520] == HDF5_MAGIC


def _is_mat73(head: bytes) -> bool:
    return head.startswith(b"MATLAB 7.3 MAT-file")


@lru_cache(maxsize=64)
def _mat_variables_cached(path: str, mtime_ns: int, size: int) -> frozenset[str]:
    p = Path(path)
    head = read_head(p, 1024)
    if is_mat5(head):
        import scipy.io

        return frozenset(name for name, _, _ in scipy.io.whosmat(_binary(p)))
    if is_hdf5(head):
        import h5py

        with h5py.File(_binary(p), "r") as f:
            names = [*f.keys(), *f.attrs.keys()]
        # h5py gives a name that is not valid UTF-8 (a damaged file) as bytes
        return frozenset(k.decode("utf-8", "replace") if isinstance(k, bytes) else str(k)
                         for k in names)
    return frozenset()


@lru_cache(maxsize=64)
def _mat5_problem_cached(path: str, mtime_ns: int, size: int) -> str | None:
    return mat5_problem(read_bytes(Path(path)))


def check_mat5(path: Path) -> None:
    """Raise :class:`ReadError` naming ``path`` when its MATLAB v5 element structure is
    damaged (:func:`strapdown.io._mat5.mat5_problem`): scipy's parser can crash the process
    on such a file instead of raising."""
    st = os.stat(path)
    problem = _mat5_problem_cached(str(Path(path).resolve()), st.st_mtime_ns, st.st_size)
    if problem:
        raise ReadError(f"damaged MATLAB v5 file: {problem}", path=path)


def mat_variables(path: Path) -> frozenset[str]:
    """Names of the variables in a MATLAB v5 / v7.3 file or of the top-level datasets and
    attributes of an HDF5 file (empty for anything else). Cheap: reads headers only.
    Damaged MATLAB/HDF5 content raises :class:`ReadError` naming the file."""
    st = os.stat(path)
    if is_mat5(read_head(path, 128)):
        check_mat5(path)
    try:
        return _mat_variables_cached(str(Path(path).resolve()), st.st_mtime_ns, st.st_size)
    except ReadError:
        raise
    except Exception as e:  # scipy/h5py raise TypeError, OSError, ValueError… on damage
        raise ReadError(f"damaged MATLAB/HDF5 content: its variables cannot be listed "
                        f"({type(e).__name__}: {e}); truncated or corrupted?", path=path) from e


def mat_holds(path: Path, head: bytes, names: set[str]) -> bool:
    """True for MATLAB v5/v7.3 or HDF5 content (``head``: the file's first bytes) holding
    every variable in ``names``."""
    return (is_mat5(head) or is_hdf5(head)) and names <= mat_variables(path)


def _h5_value(obj, transpose: bool):
    import h5py

    if isinstance(obj, h5py.Dataset):
        value = obj[()]
        cls = obj.attrs.get("MATLAB_class", b"")
        cls = cls.decode() if isinstance(cls, bytes) else str(cls)
        if cls == "char":
            return "".join(map(chr, np.asarray(value).T.ravel()))
        if isinstance(value, bytes):
            return value.decode("utf-8", "replace")
        if isinstance(value, np.ndarray) and transpose:
            value = value.T
        return value
    return None  # groups (structs, cell arrays) are not used by the formats read here


def load_mat(path: Path, names: list[str] | None = None) -> dict[str, object]:
    """Variables of a MATLAB v5 or v7.3 file, or datasets/attributes of a plain HDF5 file.

    Arrays keep MATLAB's orientation (v7.3 data, stored transposed in HDF5, is transposed
    back); strings come back as ``str``. Missing names are simply absent from the result.
    """
    head = read_head(path, 1024)
    try:
        if is_mat5(head):
            import scipy.io

            check_mat5(path)
            data = scipy.io.loadmat(_binary(path), variable_names=names)
            out: dict[str, object] = {}
            for k, v in data.items():
                if k.startswith("__"):
                    continue
                if isinstance(v, np.ndarray) and v.dtype.kind == "U":
                    v = "".join(v.ravel().tolist())
                out[k] = v
            return out
        if is_hdf5(head):
            import h5py

            transpose = _is_mat73(head)
            out = {}
            with h5py.File(_binary(path), "r") as f:
                for k in f.keys():
                    if names is None or k in names:
                        v = _h5_value(f[k], transpose)
                        if v is not None:
                            out[k] = v
                for k, v in f.attrs.items():
                    if (names is None or k in names) and k not in out:
                        out[k] = v.decode("utf-8", "replace") if isinstance(v, bytes) else v
            return out
    except ReadError:
        raise
    except Exception as e:  # scipy/h5py raise many types for a damaged file
        raise ReadError(f"could not read the MATLAB/HDF5 content ({type(e).__name__}: {e})",
                        path=path) from e
    raise ReadError("not a MATLAB v5/v7.3 or HDF5 file (no MAT-file header or HDF5 "
                    "signature)", path=path)


def matrix(data: dict, name: str, cols: int, path: Path, n: int | None = None) -> np.ndarray:
    """``data[name]`` as an (N, cols) float64 array (a (cols, N) array is transposed)."""
    if name not in data:
        raise ReadError(f"variable {name!r} is missing (expected an N×{cols} array)", path=path)
    a = np.asarray(data[name])
    if a.dtype.kind not in "fiub":
        raise ReadError(f"variable {name!r} has type {a.dtype}, expected numbers", path=path)
    a = a.astype(np.float64)
    if cols == 1:
        if a.ndim == 2 and 1 in a.shape:
            a = a.reshape(-1)
        if a.ndim != 1:
            raise ReadError(f"variable {name!r} has shape {a.shape}, expected a vector",
                            path=path)
    else:
        if a.ndim == 2 and a.shape[1] != cols and a.shape[0] == cols:
            a = a.T
        if a.ndim != 2 or a.shape[1] != cols:
            raise ReadError(f"variable {name!r} has shape {np.shape(data[name])}, expected "
                            f"N×{cols}", path=path)
    if n is not None and len(a) != n:
        raise ReadError(f"variable {name!r} has {len(a)} samples, expected {n} like the "
                        f"other channels", path=path)
    return np.ascontiguousarray(a)


def flags(data: dict, name: str, path: Path, n: int, *, what: str = "flags") -> np.ndarray:
    """``data[name]`` as an (N,) bool array; anything but 0 and 1 (named ``what`` in the
    message) raises :class:`ReadError`."""
    v = matrix(data, name, 1, path, n)
    if not np.isin(v, (0.0, 1.0)).all():
        raise ReadError(f"variable {name!r} must hold 0/1 {what}", path=path)
    return v.astype(bool)


def scalar(data: dict, name: str, path: Path) -> float:
    """``data[name]`` as one float (a 1×1 MATLAB array or an HDF5 attribute)."""
    a = np.asarray(data[name], dtype=np.float64).ravel()
    if a.size != 1:
        raise ReadError(f"variable {name!r} has {a.size} values, expected one", path=path)
    return float(a[0])


# ---------------------------------------------------------------- CSV

def parse_table(lines: list[str], *, path: Path, first_line: int, names: list[str],
                sep: str = ",", allow_empty: bool = False, text_ends_line: bool = True
                ) -> tuple[np.ndarray, list[str], np.ndarray]:
    """Parse numeric CSV rows into an (N, len(names)) float64 array.

    ``lines`` are the data lines (header removed, running to the file's end),
    ``first_line`` the 1-based file line of ``lines[0]`` (for messages), ``names`` the column
    names. Blank lines are skipped. A last line with fewer fields (a recording cut off
    mid-write), or cut inside its last number when the file does not end with a line break
    (``text_ends_line`` False; :func:`strapdown.io._clean.cut_last_value`), is dropped with a
    warning; any other
    row with the wrong field count, or a field that is not a number, raises ReadError naming
    the line and column. Empty fields are NaN when ``allow_empty`` (counted in the notes),
    else an error. Returns the array and the repair notes.
    """
    ncol = len(names)
    notes: list[str] = []
    rows = [ln for ln in lines if ln.strip()]
    if len(rows) != len(lines):  # blank lines: keep the line numbering for messages
        numbers = [first_line + i for i, ln in enumerate(lines) if ln.strip()]
    else:
        numbers = None

    def lineno(i: int) -> int:
        return numbers[i] if numbers is not None else first_line + i

    if rows and rows[-1].count(sep) < ncol - 1:
        msg = (f"{path}: last line {lineno(len(rows) - 1)} has {rows[-1].count(sep) + 1} of "
               f"{ncol} fields (recording cut off?); dropped")
        notes.append(msg)
        warnings.warn(msg, RepairWarning, stacklevel=3)
        rows = rows[:-1]
    elif rows and not text_ends_line and (cut := cut_last_value(rows, sep)):
        msg = f"{path}: last line {lineno(len(rows) - 1)}: {cut}; dropped"
        notes.append(msg)
        warnings.warn(msg, RepairWarning, stacklevel=3)
        rows = rows[:-1]
    line_numbers = (np.asarray(numbers[:len(rows)]) if numbers is not None
                    else np.arange(len(rows)) + first_line)
    if not rows:
        return np.zeros((0, ncol)), notes, line_numbers
    flat = sep.join(rows).split(sep)
    if len(flat) == len(rows) * ncol:
        try:
            arr = np.array(flat, dtype=np.float64).reshape(len(rows), ncol)
            return arr, notes, line_numbers
        except ValueError:
            pass  # find and name the bad field below
    # Slow path, only for files with a problem: say exactly where.
    out = np.empty((len(rows), ncol))
    n_empty = 0
    for i, row in enumerate(rows):
        fields = row.split(sep)
        if len(fields) != ncol:
            cols = ", ".join(names[:3]) + (", …" if ncol > 3 else "")
            raise ReadError(f"expected {ncol} {sep!r}-separated fields ({cols}), found "
                            f"{len(fields)}: {shorten(row)}", path=path, line=lineno(i))
        for j, s in enumerate(fields):
            try:
                out[i, j] = float(s)
            except ValueError:
                if allow_empty and not s.strip():
                    out[i, j] = np.nan
                    n_empty += 1
                    continue
                hint = " (empty field; write nan for a missing value)" if not s.strip() else ""
                raise ReadError(f"{shorten(s.strip())} is not a number{hint}", path=path,
                                line=lineno(i), column=names[j]) from None
    if n_empty:
        msg = f"{path}: {n_empty} empty fields read as NaN (missing values)"
        notes.append(msg)
        warnings.warn(msg, RepairWarning, stacklevel=3)
    return out, notes, line_numbers


def repair(notes: list[str], msg: str) -> None:
    """Record a repair in ``notes`` and warn with the same text."""
    notes.append(msg)
    warnings.warn(msg, RepairWarning, stacklevel=3)


_UNIT_RE = re.compile(r"^\s*(?P<name>.*?)\s*\((?P<unit>[^()]*)\)\s*$")


def split_unit(header: str) -> tuple[str, str | None]:
    """``"Gyroscope X (deg/s)"`` → ``("Gyroscope X", "deg/s")``; no parentheses → unit None."""
    m = _UNIT_RE.match(header)
    return (m["name"], m["unit"].strip()) if m else (header.strip(), None)


# ---------------------------------------------------------------- time base, axes, sanity

def clean(t: np.ndarray, channels: dict[str, np.ndarray | None], *, source: str,
          expect_rate: float | None = None, line_numbers: np.ndarray | None = None):
    """:func:`strapdown.io._clean.clean_time_series` plus the original index of every kept
    sample (so per-sample ground truth can follow), as ``(t, channels, valid, notes, kept)``."""
    t = np.asarray(t, dtype=np.float64)
    t2, ch, valid, notes = clean_time_series(t, channels, source=source,
                                             expect_rate=expect_rate,
                                             line_numbers=line_numbers)
    return t2, ch, valid, notes, kept_indices(t, t2)


def kept_indices(t_raw: np.ndarray, t_clean: np.ndarray) -> np.ndarray:
    """Indices into ``t_raw`` of the samples ``clean_time_series`` kept: it stable-sorts by
    time and keeps the first sample (in file order) of each timestamp."""
    if len(t_raw) == len(t_clean) and np.array_equal(t_raw, t_clean):
        return np.arange(len(t_raw))
    order = np.argsort(t_raw, kind="stable")
    ts = t_raw[order]
    first = np.r_[True, np.diff(ts) != 0] if len(ts) else np.zeros(0, bool)
    kept = order[first]
    if not np.array_equal(t_raw[kept], t_clean):
        raise RuntimeError("internal: cleaned timestamps do not map back to the file's samples")
    return kept


def apply_axes(m: np.ndarray, *arrays: np.ndarray | None) -> list[np.ndarray | None]:
    """Vectors (N, 3) re-expressed in the rotated sensor axes: ``ours = m @ file`` per row."""
    # An Inf reading times a zero matrix entry is NaN: the row is flagged invalid later, so
    # numpy's "invalid value" warning would only confuse.
    with np.errstate(invalid="ignore"):
        return [None if a is None else np.ascontiguousarray(a @ m.T) for a in arrays]


def axes_meta(m: np.ndarray, why: str) -> dict:
    """Meta entries describing a sensor-axis change ``ours = m @ file``."""
    from ..rotations import matrix_to_quat

    names = ("x", "y", "z")
    desc = []
    for row in m:
        j = int(np.argmax(np.abs(row)))
        desc.append(("-" if row[j] < 0 else "") + names[j])
    return {
        "axes": f"our (x, y, z) = file ({', '.join(desc)}): {why}",
        "axes_matrix": m.copy(),
        "axes_quat_wxyz": np.asarray(matrix_to_quat(m), dtype=np.float64),
    }


def check_plausible(acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray | None,
                    source: str, *, units_from: str = "the format specifies") -> list[str]:
    """Warn (without changing anything) when magnitudes do not look like m/s², rad/s, µT —
    the signature of a wrong unit, in a file whose units are fixed by its format or, with
    ``units_from``, stated by its header or the caller (the message says where to look)."""
    notes: list[str] = []

    def norms(a: np.ndarray) -> np.ndarray:
        # A damaged reading can be finite but huge (1e300): its norm overflows to inf and is
        # left out like NaN, without numpy's overflow warning.
        with np.errstate(over="ignore", invalid="ignore"):
            n = np.linalg.norm(a, axis=1)
        return n[np.isfinite(n)]

    def med_norm(a: np.ndarray) -> float:
        n = norms(a)
        return float(np.median(n)) if len(n) else float("nan")

    a = med_norm(acc)
    if np.isfinite(a) and not 4.0 < a < 25.0:
        repair(notes, f"{source}: median accelerometer magnitude {a:.3g} m/s² is far from "
                      f"g = 9.81 m/s²; the file's acceleration unit may not be what {units_from} "
                      f"(values were not changed)")
    w = norms(gyr)
    if len(w) and float(np.percentile(w, 99)) > 60.0:
        repair(notes, f"{source}: 99th percentile angular rate {np.percentile(w, 99):.3g} "
                      f"rad/s is implausibly high (deg/s read as rad/s? the unit is what "
                      f"{units_from}); values not changed")
    if mag is not None:
        b = med_norm(mag)
        if np.isfinite(b) and not 5.0 < b < 500.0:
            repair(notes, f"{source}: median magnetic field {b:.3g} µT is far from the Earth's "
                          f"25-65 µT; check the magnetometer unit (what {units_from}; values not "
                          f"changed)")
    return notes
