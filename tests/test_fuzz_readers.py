"""Every reader of ``strapdown.load`` against damaged files (deterministic fuzzing).

For each format of ``strapdown.io.READERS`` named in ``FUZZED`` (the nine readers of the first
releases, the phone apps', Xsens', OxIOD's and RoNIN's; gzip, MATLAB v5 compressed, v7.3 too) a
small valid file is written from synthetic data, then ~40 seeded mutations of it (truncation
mid-line / mid-number, a byte flipped, deleted or inserted, a line duplicated or deleted, a
number replaced by text / empty / ``nan`` / ``1e999``, a field removed from one row, the
header removed or repeated, CRLF, a UTF-8 BOM, trailing garbage, all zeros; for the
MATLAB/HDF5 formats also NaN/Inf readings, missing and misshapen variables; for the phone
apps' zip exports, phyphox and Sensor Logger, most of the text mutations inside the base
sensor's member and some in a second member, plus a member's compressed data cut short or
with bytes flipped, stored and deflated, the central directory damaged, a member empty or
missing, the archive truncated). Each is loaded with format detection and with the format
forced. The project's standard, checked mechanically:

* a :class:`~strapdown.Recording` with the documented shapes, every non-finite inertial
  sample marked ``valid == False`` (truth rows likewise in ``quat_valid``/``pos_valid``, valid
  truth quaternions of unit norm, finite checkpoints), finite increasing times, and (unless a
  RepairWarning said what was changed) as many samples as the file has structurally intact
  data rows — counted here by an independent reading of the format — and a line cut off
  inside by truncation either read or reported; or
* a ``ValueError`` (``ReadError``) whose message names the file;

never another exception type, and no numpy RuntimeWarning. A harmless change (CRLF, BOM)
must still load, with every row. Failures are collected per format and printed one a line.
"""

from __future__ import annotations

import gzip
import io
import json
import re
import struct
import warnings
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io

import strapdown as sd
from strapdown.io import READERS, RepairWarning, write_csv, write_tum
from test_reader_oxiod_ronin import (
    RONIN_INFO,
    motion,
    oxiod_rows,
    oxiod_text,
    ronin_arrays,
    ronin_bytes,
    vi_text,
)
from test_reader_phone_apps import phyphox_table, readings, sensorlogger_zip, simple_experiment

G = 9.80665


def _num(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _text_lines(data: bytes) -> list[str]:
    """The file's lines as the text readers split them (``str.splitlines``: CR, LF, CRLF and
    also the rarer breaks such as form feed or the record separator a damaged byte can be)."""
    return data.removeprefix(b"\xef\xbb\xbf").decode("latin-1").splitlines()


# ------------------------------------------------------------------ the valid files


@dataclass
class Spec:
    """A valid file of one format and how to count its intact data rows.

    ``rows(data)`` counts the samples a correct reader returns for content ``data`` when it
    makes no repair (None: cannot tell); ``data_line(line)`` says which lines hold readings
    (line mutations pick among them); ``header(lines)`` the indices of the header lines."""

    fmt: str
    name: str
    data: bytes
    rows: Callable[[bytes], int | None]
    binary: bool = False
    sep: str = ","
    data_line: Callable[[str], bool] = lambda ln: False
    header: Callable[[list[str]], list[int]] = lambda lines: [0]
    rebuild: dict[str, Callable[[], bytes]] = field(default_factory=dict)
    #: files written unchanged beside the mutated one, and the one to load (default: ``name``)
    beside: dict[str, bytes] = field(default_factory=dict)
    load: str | None = None
    #: a zip export: its members (``data`` is the archive), the member whose intact rows
    #: ``member_rows`` counts (the recording's base sensor) and a second one also damaged
    members: dict[str, bytes] = field(default_factory=dict)
    target: str = ""
    other: str = ""
    member_rows: Callable[[bytes], int | None] | None = None
    #: a RepairWarning (regex) the valid file itself always gives: not a repair of damage
    expected_warning: str = ""


def _csv_rows(lines: list[str], h: int, sep: str, *, skip_hash: bool, empty_ok: bool = False,
              int_first: bool = False) -> int:
    nf = lines[h].count(sep) + 1
    n = 0
    for ln in lines[h + 1:]:
        s = ln.strip()
        if not s or (skip_hash and s.startswith("#")):
            continue
        parts = s.split(sep)
        if len(parts) != nf:
            continue
        if int_first and not parts[0].strip().lstrip("-").isdigit():
            continue
        if all(_num(p) or (empty_ok and not p.strip()) for p in parts):
            n += 1
    return n


def _first_non_comment(lines: list[str]) -> int | None:
    return next((i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")),
                None)


def _motion(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"gyr": rng.normal(0, 0.3, (n, 3)),
            "acc": rng.normal(0, 0.2, (n, 3)) + [0.0, 0.0, 9.81],
            "mag": rng.normal(0, 1.0, (n, 3)) + [0.0, 20.0, -40.0]}


def spec_strapdown_csv(tmp: Path) -> Spec:
    n = 40
    m = _motion(n, 1)
    data = write_csv({"t": 100.0 + np.arange(n) * 0.01, **m,
                      "pressure": 1013.0 + np.arange(n) * 0.01, "sensor": "fuzz"},
                     tmp / "src_walk.csv").read_bytes()

    def rows(d: bytes) -> int | None:
        lines = _text_lines(d)
        h = _first_non_comment(lines)
        return None if h is None else _csv_rows(lines, h, ",", skip_hash=True)

    def header(lines: list[str]) -> list[int]:
        h = _first_non_comment(lines)
        return [] if h is None else [h]

    return Spec("strapdown_csv", "walk.csv", data, rows,
                data_line=lambda ln: ln[:1].isdigit(), header=header)


def spec_xio_ngimu() -> Spec:
    n = 40
    m = _motion(n, 3)
    head = ("Time (s),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),"
            "Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g),"
            "Magnetometer X (uT),Magnetometer Y (uT),Magnetometer Z (uT),Barometer (hPa)")
    rows_txt = [",".join([f"{0.5 + 0.0025 * i:.4f}",
                          *(f"{v:.4f}" for v in np.degrees(m["gyr"][i])),
                          *(f"{v:.5f}" for v in m["acc"][i] / G),
                          *(f"{v:.3f}" for v in m["mag"][i]), f"{1013.2 + 0.01 * i:.2f}"])
                for i in range(n)]
    data = (head + "\n" + "\n".join(rows_txt) + "\n").encode()

    def rows(d: bytes) -> int | None:
        return _csv_rows(_text_lines(d), 0, ",", skip_hash=False)

    return Spec("xio", "ngimu.csv", data, rows, data_line=lambda ln: ln[:1].isdigit())


def spec_xio_ximu() -> Spec:
    n = 40
    m = _motion(n, 4)
    head = ("Packet number,Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),"
            "Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g),"
            "Magnetometer X (G),Magnetometer Y (G),Magnetometer Z (G)")
    rows_txt = [",".join([str(100 + 2 * i), *(f"{v:.4f}" for v in np.degrees(m["gyr"][i])),
                          *(f"{v:.5f}" for v in m["acc"][i] / G),
                          *(f"{v:.4f}" for v in m["mag"][i] / 100)]) for i in range(n)]
    data = (head + "\n" + "\n".join(rows_txt) + "\n").encode()

    def rows(d: bytes) -> int | None:
        return _csv_rows(_text_lines(d), 0, ",", skip_hash=False)

    return Spec("xio", "x_CalInertialAndMag.csv", data, rows,
                data_line=lambda ln: ln[:1].isdigit())


def spec_lord() -> Spec:
    n = 40
    m = _motion(n, 5)
    node = "inertial-6253.76535"
    cols = ["Time"] + [f"{node}:scaled{k}{a}" for k in ("Accel", "Gyro", "Mag") for a in "XYZ"]
    cols += [f"{node}:{k}" for k in ("roll", "pitch", "yaw")]
    body = []
    for i in range(n):
        vals = [0.005 * i, *(-m["acc"][i] / G), *m["gyr"][i], *(m["mag"][i] / 100), 0.1, 0.2,
                0.3]
        body.append(",".join(repr(float(v)) for v in vals))
    data = (",".join(cols) + "\n" + "\n".join(body) + "\n").encode()

    def rows(d: bytes) -> int | None:
        lines = _text_lines(d)
        h = next((i for i, ln in enumerate(lines) if "scaledAccelX" in ln), None)
        return None if h is None else _csv_rows(lines, h, ",", skip_hash=False, empty_ok=True)

    def header(lines: list[str]) -> list[int]:
        return [i for i, ln in enumerate(lines) if "scaledAccelX" in ln][:1]

    return Spec("lord", "walk_01.csv", data, rows, data_line=lambda ln: ln[:1].isdigit(),
                header=header)


def spec_lord_gcp() -> Spec:
    """The foot_gx5 layout: ``raw/<walk>.csv`` and its stride / ground-control CSV in
    ``gcp/``, which is the file damaged here."""
    walk = spec_lord()
    rows = ["strideIndex,timestamp,gcpX,gcpY"] + [
        f"{i:.1f},{0.005 * i!r},{-0.7 * k:.3f},{0.1 * k:.3f}"
        for k, i in enumerate((0, 9, 18, 27, 36))]
    return Spec("lord", "gcp/walk_01_strideIndex_timestamp_gcpX_gcpY.csv",
                ("\n".join(rows) + "\n").encode(), lambda d: 40,
                data_line=lambda ln: ln[:1].isdigit(), beside={"raw/walk_01.csv": walk.data},
                load="raw/walk_01.csv")


def _ipin_rows(d: bytes) -> int:
    n = 0
    for ln in _text_lines(d):
        p = ln.split(";")
        if p[0] == "ACCE" and len(p) >= 7 and all(_num(x) for x in p[1:6]):
            n += 1
    return n


def spec_ipin() -> Spec:
    rng = np.random.default_rng(6)
    n = 40
    m = _motion(n + 4, 7)
    lines = ["% LogFile created by the 'GetSensorData' App for Android.",
             "% Phone used: Manufacturer: Fuzz  Model: F-1",
             "% ACCE;AppTimestamp(s);SensorTimestamp(s);Acc_X(m/s^2);Acc_Y;Acc_Z;Accuracy"]
    # the gyroscope starts two readings before the accelerometer and ends two after it, so
    # one damaged GYRO line at an end does not trim the recording
    for i in range(-2, n + 2):
        ts = 2000.0 + 0.02 * i
        ta = 0.5 + 0.02 * i + float(rng.uniform(0, 0.004))
        if 0 <= i < n:
            a = m["acc"][i]
            lines.append(f"ACCE;{ta:.4f};{ts:.4f};{a[0]:.4f};{a[1]:.4f};{a[2]:.4f};3")
        g, b = m["gyr"][i + 2], m["mag"][i + 2]
        lines.append(f"GYRO;{ta + 0.001:.4f};{ts + 0.001:.4f};{g[0]:.5f};{g[1]:.5f};"
                     f"{g[2]:.5f};3")
        lines.append(f"MAGN;{ta + 0.002:.4f};{ts + 0.002:.4f};{b[0]:.3f};{b[1]:.3f};"
                     f"{b[2]:.3f};3")
        if i in (0, 20, 39):
            lines.append(f"POSI;{ta:.4f};{i};40.3{i:02d};-3.7{i:02d};0;0")
    data = ("\n".join(lines) + "\n").encode()
    return Spec("ipin", "log.txt", data, _ipin_rows, sep=";",
                data_line=lambda ln: ln[4:5] == ";",
                header=lambda lines: [i for i, ln in enumerate(lines) if ln.startswith("%")])


def _ms_rows(d: bytes) -> int:
    n = 0
    for ln in _text_lines(d):
        p = ln.split("\t")
        if (len(p) >= 5 and p[1] == "TYPE_ACCELEROMETER" and p[0][:1] != "#"
                and all(_num(p[j]) for j in (0, 2, 3, 4))):
            n += 1
    return n


def spec_msindoor() -> Spec:
    n = 40
    m = _motion(n, 8)
    t0 = 1574559529296
    lines = [f"#\tstartTime:{t0}", "#\tSiteID:5a0546857ecc773753327266\tFloorName:F2",
             "#\tBrand:fuzz\tModel:F-1",
             "#\ttype:1\tname:Accelerometer\tvendor:Fuzz"]
    for i in range(n):
        ts = t0 + 20 * i
        if i in (1, 20, 38):
            lines.append(f"{ts}\tTYPE_WAYPOINT\t{75.1 + i:.4f}\t{91.2 - i:.4f}")
        a, g, b = m["acc"][i], m["gyr"][i], m["mag"][i]
        lines += [f"{ts}\tTYPE_ACCELEROMETER\t{a[0]:.5f}\t{a[1]:.5f}\t{a[2]:.5f}\t3",
                  f"{ts}\tTYPE_GYROSCOPE\t{g[0]:.5f}\t{g[1]:.5f}\t{g[2]:.5f}\t3",
                  f"{ts}\tTYPE_MAGNETIC_FIELD\t{b[0]:.4f}\t{b[1]:.4f}\t{b[2]:.4f}\t3",
                  f"{ts}\tTYPE_ROTATION_VECTOR\t0.03704\t0.03332\t-0.12686\t3"]
    lines.append(f"#\tendTime:{t0 + 20 * n}")
    data = ("\n".join(lines) + "\n").encode()
    return Spec("msindoor", "trace.txt", data, _ms_rows, sep="\t",
                data_line=lambda ln: ln[:1].isdigit(),
                header=lambda lines: [i for i, ln in enumerate(lines) if ln.startswith("#")])


EUROC_IMU_HEADER = ("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],"
                    "w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]")
EUROC_MOCAP_HEADER = ("#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], "
                      "q_RS_x [], q_RS_y [], q_RS_z []")
NS0 = 1_403_636_579_758_555_392


def _euroc_rows(d: bytes) -> int | None:
    lines = _text_lines(d)
    h = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if h is None:
        return None
    return _csv_rows(lines, h, ",", skip_hash=True, int_first=True)


def spec_euroc_imu() -> Spec:
    n = 40
    m = _motion(n, 9)
    rows_txt = [f"{NS0 + 5_000_000 * i + (i * 37) % 999},"
                + ",".join(repr(float(v)) for v in (*m["gyr"][i], *m["acc"][i]))
                for i in range(n)]
    data = (EUROC_IMU_HEADER + "\n" + "\n".join(rows_txt) + "\n").encode()
    return Spec("euroc", "mav0/imu0/data.csv", data, _euroc_rows,
                data_line=lambda ln: ln[:1].isdigit())


def spec_euroc_truth(level: bool = False) -> Spec:
    """A TUM-VI style mocap0/data.csv; ``level``: orientations near identity, as the truth of
    :func:`spec_euroc_imu`'s level IMU (its gravity check then passes)."""
    n = 40
    rng = np.random.default_rng(10)
    q = rng.normal(size=(n, 4)) * (0.01 if level else 1.0) + ([1.0, 0, 0, 0] if level else 0.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rows_txt = [f"{NS0 + 8_333_333 * i}, " + ", ".join(
        repr(float(v)) for v in (0.01 * i, -0.02 * i, 1.0, *q[i])) for i in range(n)]
    data = (EUROC_MOCAP_HEADER + "\n" + "\n".join(rows_txt) + "\n").encode()
    return Spec("euroc", "mav0/mocap0/data.csv", data, _euroc_rows,
                data_line=lambda ln: ln[:1].isdigit())


def spec_euroc_truth_beside() -> Spec:
    """An imu0/data.csv loaded with its damaged ground truth beside it (mocap0)."""
    truth = spec_euroc_truth(level=True)
    return Spec("euroc", truth.name, truth.data, lambda d: 40, data_line=truth.data_line,
                beside={"mav0/imu0/data.csv": spec_euroc_imu().data},
                load="mav0/imu0/data.csv")


def spec_tum(tmp: Path) -> Spec:
    n = 40
    rng = np.random.default_rng(11)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    data = write_tum(tmp / "src_traj.txt", 1.6e9 + np.arange(n) / 30.0,
                     rng.normal(0, 2, (n, 3)), q).read_bytes()

    def rows(d: bytes) -> int:
        k = 0
        for ln in _text_lines(d):
            s = ln.strip()
            if not s or s.startswith("#"):
                continue
            parts = s.replace(",", " ").split()
            k += len(parts) == 8 and all(_num(p) for p in parts)
        return k

    return Spec("tum", "traj.txt", data, rows, sep=" ",
                data_line=lambda ln: ln[:1].isdigit(),
                header=lambda lines: [i for i, ln in enumerate(lines) if ln.startswith("#")])


def spec_gzip(inner: Spec) -> Spec:
    """``inner`` gzip-compressed (read transparently by every reader): byte damage."""

    def rows(d: bytes) -> int | None:
        try:
            return inner.rows(gzip.decompress(d))
        except (OSError, EOFError, zlib.error):
            return None

    return Spec(inner.fmt, inner.name + ".gz", gzip.compress(inner.data, mtime=0), rows,
                binary=True)


def _savemat(d: dict) -> bytes:
    buf = io.BytesIO()
    scipy.io.savemat(buf, d)
    return buf.getvalue()


def _savemat_z(d: dict) -> bytes:
    """Compressed, as MATLAB writes v5 files (the published BROAD trials are)."""
    buf = io.BytesIO()
    scipy.io.savemat(buf, d, do_compression=True)
    return buf.getvalue()


def _broad_fields(n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(12)
    m = _motion(n, 13)
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    quat[5:8] = np.nan  # occluded markers, as in the real trials
    return {"imu_gyr": m["gyr"], "imu_acc": m["acc"], "imu_mag": m["mag"], "opt_quat": quat,
            "opt_pos": rng.normal(0, 1, (n, 3)),
            "movement": (np.arange(n) > 10).astype(np.float64)[:, None],
            "sampling_rate": np.array([[285.714]])}


N_MAT = 60


def _semantic(base: dict, builder: Callable[[dict], bytes], main: str, rate: str | None
              ) -> dict[str, Callable[[], bytes]]:
    """Damage to the variables rather than the bytes: NaN/Inf readings, a missing or
    misshapen variable, text instead of numbers, a bad rate / time vector."""

    def edit(fn: Callable[[dict], None]) -> Callable[[], bytes]:
        def make() -> bytes:
            d = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in base.items()}
            fn(d)
            return builder(d)
        return make

    def put(key: str, idx: tuple, value: float) -> Callable[[dict], None]:
        def f(d: dict) -> None:
            d[key] = d[key].astype(np.float64)
            d[key][idx] = value
        return f

    out = {
        f"{main} NaN reading": edit(put(main, (7, 1), np.nan)),
        f"{main} Inf reading": edit(put(main, (N_MAT - 1, 0), np.inf)),
        f"{main} removed": edit(lambda d: d.pop(main)),
        f"{main} one column short": edit(lambda d: d.__setitem__(main, d[main][:, :-1])),
        f"{main} one row short": edit(lambda d: d.__setitem__(main, d[main][:-1])),
        f"{main} text": edit(lambda d: d.__setitem__(main, "not numbers")),
        f"{main} empty": edit(lambda d: d.__setitem__(main, np.zeros((0, 0)))),
    }
    if rate is not None:
        out[f"{rate} NaN"] = edit(lambda d: d.__setitem__(rate, np.full_like(
            np.asarray(d[rate], dtype=np.float64), np.nan)))
        out[f"{rate} zero"] = edit(lambda d: d.__setitem__(rate, np.zeros_like(
            np.asarray(d[rate], dtype=np.float64))))
        out[f"{rate} two values"] = edit(lambda d: d.__setitem__(
            rate, np.asarray(d[rate], dtype=np.float64).ravel().repeat(2)[None, :]))
    return out


def spec_broad_mat(save: Callable[[dict], bytes] = _savemat) -> Spec:
    base = _broad_fields(N_MAT)
    return Spec("broad", "trial.mat", save(base), lambda d: N_MAT, binary=True,
                rebuild=_semantic(base, save, "imu_gyr", "sampling_rate"))


def _hdf5(d: dict) -> bytes:
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        for k, v in d.items():
            if k == "sampling_rate":
                f.attrs[k] = np.asarray(v, dtype=np.float64).ravel()[0] if np.size(v) == 1 \
                    else np.asarray(v, dtype=np.float64)
            elif isinstance(v, str):
                f[k] = v
            else:
                f[k] = v
    return buf.getvalue()


def spec_broad_hdf5() -> Spec:
    base = _broad_fields(N_MAT)
    return Spec("broad", "trial.hdf5", _hdf5(base), lambda d: N_MAT, binary=True,
                rebuild=_semantic(base, _hdf5, "imu_acc", "sampling_rate"))


def spec_broad_mat73(tmp: Path) -> Spec:
    """MATLAB v7.3: HDF5 behind a 512-byte text header, arrays transposed, as in
    test_readers_a's BROAD variants."""
    path = tmp / "src_v73.mat"
    with h5py.File(path, "w", userblock_size=512) as f:
        for k, v in _broad_fields(N_MAT).items():
            f[k] = np.asarray(v).T
            f[k].attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: fuzz HDF5 schema 1.00 ."
                 .ljust(116))
    return Spec("broad", "trial73.mat", path.read_bytes(), lambda d: N_MAT, binary=True)


def spec_pyshoe() -> Spec:
    n = N_MAT
    m = _motion(n, 14)
    base = {"imu": np.column_stack([-m["acc"], m["gyr"]]),
            "ts": (np.arange(n) / 200.0 + 3.0)[None, :],
            "gt": np.column_stack([np.arange(n) * 0.01, np.zeros(n), np.full(n, 0.1)]),
            "zv_shoe_opt": (np.arange(n) % 2)[None, :].astype(np.float64),
            "G_shoe_opt": np.array([[3e7]]),
            "trial_error": np.array([[0.1, 0.2, 0.2, 0.3, 0.05]]),
            "best_error": np.array([[0.05]]), "best_detector": "vicon"}
    rebuild = _semantic(base, _savemat, "imu", None)
    rebuild.update(_semantic(base, _savemat, "ts", None))
    for k in ("ts NaN reading", "ts Inf reading", "ts one column short", "imu one row short"):
        rebuild.pop(k, None)

    def ts_edit(fn: Callable[[np.ndarray], None]) -> Callable[[], bytes]:
        def make() -> bytes:
            d = dict(base)
            ts = base["ts"].copy()
            fn(ts)
            d["ts"] = ts
            return _savemat(d)
        return make

    rebuild["ts NaN"] = ts_edit(lambda ts: ts.__setitem__((0, 9), np.nan))
    rebuild["ts repeated"] = ts_edit(lambda ts: ts.__setitem__((0, 9), ts[0, 8]))
    rebuild["ts reset"] = ts_edit(lambda ts: ts.__setitem__((0, slice(30, None)), 0.0))
    rebuild["zv labels 2"] = lambda: _savemat({**base, "zv_shoe_opt": base["zv_shoe_opt"] * 2})
    rebuild["trial_error short"] = lambda: _savemat({**base, "trial_error": np.zeros((1, 3))})
    return Spec("pyshoe", "2018-02-22-10-08-52.mat", _savemat(base), lambda d: N_MAT,
                binary=True, rebuild=rebuild)


def _phone_line(ln: str) -> bool:
    return ln[:1].isdigit() or ln[:1] == "-"


def _zip_bytes(members: dict[str, bytes], compression: int = zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression) as z:
        for n, d in members.items():
            z.writestr(n, d)
    return buf.getvalue()


def _zip_spec(fmt: str, path: Path, target: str, other: str,
              member_rows: Callable[[bytes], int | None]) -> Spec:
    """A zip export written by the phone-app tests' writers, rewritten member by member (so
    that a mutated archive differs from it in one member only)."""
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    target = next(n for n in members if n.endswith(target))
    other = next(n for n in members if n.endswith(other))

    def rows(d: bytes) -> int | None:
        try:
            with zipfile.ZipFile(io.BytesIO(d)) as z:
                return member_rows(z.read(target))
        except (zipfile.BadZipFile, KeyError, OSError, EOFError, zlib.error):
            return None

    return Spec(fmt, "export.zip", _zip_bytes(members), rows, binary=True,
                data_line=_phone_line, members=members, target=target, other=other,
                member_rows=member_rows)


def _phyphox_rows(d: bytes) -> int | None:
    return _csv_rows(_text_lines(d), 0, ",", skip_hash=False)


def spec_phyphox_zip(tmp: Path) -> Spec:
    """A phyphox simple experiment (Accelerometer, Gyroscope, Magnetometer sets and meta/):
    the accelerometer's rows are the recording's samples."""
    path = simple_experiment(tmp, duration=0.5, name="src_phyphox.zip")
    return _zip_spec("phyphox", path, "Accelerometer.csv", "Gyroscope.csv", _phyphox_rows)


def spec_phyphox_csv() -> Spec:
    """One CSV of a custom experiment: one time column, accelerometer and gyroscope."""
    t = np.arange(40) / 100.0
    r = readings(t)
    cols = [("Time (s)", t)]
    cols += [(f"Acceleration {c} (m/s^2)", r["acc"][:, j]) for j, c in enumerate("xyz")]
    cols += [(f"Gyroscope {c} (rad/s)", r["gyr"][:, j]) for j, c in enumerate("xyz")]
    return Spec("phyphox", "Raw Data.csv", phyphox_table(cols).encode(), _phyphox_rows,
                data_line=_phone_line)


def _sl_rows(d: bytes) -> int | None:
    """Rows with an integer ns time and numeric readings; ``seconds_elapsed`` (column 2) is
    only read for the time origin's note, so damage there loses no reading."""
    lines = _text_lines(d)
    if not lines:
        return None
    return _csv_rows([ln.split(",", 2)[0] + "," + ln.split(",", 2)[2] if ln.count(",") >= 2
                      else ln for ln in lines], 0, ",", skip_hash=False, int_first=True)


def spec_sensorlogger_zip(tmp: Path) -> Spec:
    """An Android Sensor Logger export (TotalAcceleration, Gyroscope, Magnetometer,
    Barometer, Metadata): TotalAcceleration.csv's rows are the samples. (The iOS export's
    Accelerometer + Gravity sum always warns that gravity was added back, which would
    switch the row count off.)"""
    path, _ = sensorlogger_zip(tmp, "android", acc="total", duration=0.5, name="src_sl.zip")
    return _zip_spec("sensorlogger", path, "TotalAcceleration.csv", "Gyroscope.csv", _sl_rows)


def spec_sensorlogger_ios_sum_zip(tmp: Path) -> Spec:
    """An iOS export of the gravity-free Accelerometer.csv with Gravity.csv (CoreMotion's
    sign, g): the reader adds gravity back, which it always says; Accelerometer.csv's rows are
    the samples and Gravity.csv is damaged too."""
    path, _ = sensorlogger_zip(tmp, "ios", acc="sum", duration=0.5, name="src_sl_sum.zip")
    spec = _zip_spec("sensorlogger", path, "/Accelerometer.csv", "Gravity.csv", _sl_rows)
    spec.expected_warning = r"linear acceleration \(gravity removed\); added .* back"
    return spec


def spec_sensorlogger_ios_zip(tmp: Path) -> Spec:
    """An iOS export with the uncalibrated accelerometer (g, CoreMotion's sign) and the
    phone's Orientation.csv."""
    path, _ = sensorlogger_zip(tmp, "ios", acc="uncalibrated", duration=0.5,
                               orientation="nwu", name="src_sl_ios.zip")
    return _zip_spec("sensorlogger", path, "AccelerometerUncalibrated.csv", "Orientation.csv",
                     _sl_rows)


def _xsens_rows(sep: str) -> Callable[[bytes], int | None]:
    """Rows of numbers or empty fields (a missing value in Xsens exports, the last field's
    too, so the separators are not stripped) with an integer PacketCounter."""
    def rows(d: bytes) -> int | None:
        lines = _text_lines(d)
        h = next((i for i, ln in enumerate(lines) if ln.startswith("PacketCounter")), None)
        if h is None:
            return None
        nf = lines[h].count(sep) + 1
        return sum(1 for ln in lines[h + 1:] if ln.strip() and len(p := ln.split(sep)) == nf
                   and p[0].strip().isdigit() and all(_num(f) or not f.strip() for f in p))
    return rows


def spec_xsens_mt() -> Spec:
    """An MT Manager ASCII export: ``//`` comments, tab separated, SampleTimeFine 10 kHz ticks
    wrapping at 2³² inside the file, a 16-bit PacketCounter wrapping too, an empty UTC column.
    (No magnetometer: its a.u. always warn, which would switch the row count off.)"""
    n = 40
    m = _motion(n, 15)
    lines = ["// Start Time: Unknown", "// Update Rate: 100.0Hz", "// Filter Profile: General",
             "// Firmware Version: 1.8.2",
             "PacketCounter\tSampleTimeFine\tUTC_Nano\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\t"
             "Gyr_Z\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3\tPressure\tStatusWord"]
    for i in range(n):
        vals = [*m["acc"][i], *m["gyr"][i], 1.0, 0.0, 0.0, 0.0]
        lines.append("\t".join([f"{(65520 + i) % 65536:05d}", str((2**32 - 2000 + 100 * i)
                                                                  % 2**32), "",
                                 *(f"{v:.6f}" for v in vals), f"{101325.0 + i:.2f}", "3"]))
    return Spec("xsens", "MT_0370C3F8_000.txt", ("\n".join(lines) + "\n").encode(),
                _xsens_rows("\t"), sep="\t", data_line=lambda ln: ln[:1].isdigit(),
                header=lambda lines: [i for i, ln in enumerate(lines)
                                      if ln.startswith(("//", "PacketCounter"))])


def spec_xsens_dot() -> Spec:
    """A Movella DOT CSV: the app's preamble, ", " separated rows, µs ticks, gyro deg/s."""
    n = 40
    m = _motion(n, 16)
    lines = ["sep=,", "DeviceTag:,fuzz", "FirmwareVersion:,2.0.0", "OutputRate:,60Hz",
             "StartTime: ,2021-08-20_20:21:13_829 GMT+8", "\u00a9 Xsens Technologies B. V. 2021",
             "", "PacketCounter,SampleTimeFine,Quat_W,Quat_X,Quat_Y,Quat_Z,Acc_X,Acc_Y,Acc_Z,"
             "Gyr_X,Gyr_Y,Gyr_Z,Status"]
    for i in range(n):
        vals = [1.0, 0.0, 0.0, 0.0, *m["acc"][i], *np.degrees(m["gyr"][i])]
        lines.append(", ".join([str(i + 1), str(3343444552 + 16667 * i),
                                *(f"{v:.6f}" for v in vals), "0"]))
    return Spec("xsens", "fuzz_D4CA6EF17860_20210830.csv", ("\n".join(lines) + "\n").encode(),
                _xsens_rows(","), data_line=lambda ln: ln[:1].isdigit(),
                header=lambda lines: [i for i, ln in enumerate(lines)
                                      if ln.startswith("PacketCounter")])


def _oxiod_rows(d: bytes) -> int:
    """Rows of exactly 16 numbers (OxIOD's imuN.csv has no header)."""
    return sum(1 for ln in _text_lines(d) if len(p := ln.strip().split(",")) == 16
               and all(_num(x) for x in p))


def _oxiod_files() -> tuple[bytes, bytes]:
    _, rot, rates, pos, _ = motion(40, 100.0)
    return oxiod_text(oxiod_rows(rot, rates)).encode(), vi_text(rot, pos).encode()


def spec_oxiod() -> Spec:
    """syn/imu1.csv damaged, its Vicon file syn/vi1.csv intact beside it."""
    imu, vi = _oxiod_files()
    return Spec("oxiod", "syn/imu1.csv", imu, _oxiod_rows, data_line=lambda ln: ln[:1].isdigit(),
                header=lambda lines: [], beside={"syn/vi1.csv": vi})


def spec_oxiod_vicon() -> Spec:
    """syn/vi1.csv damaged, loaded through its syn/imu1.csv."""
    imu, vi = _oxiod_files()
    return Spec("oxiod", "syn/vi1.csv", vi, lambda d: 40, data_line=lambda ln: ln[:1].isdigit(),
                header=lambda lines: [], beside={"syn/imu1.csv": imu}, load="syn/imu1.csv")


def spec_ronin() -> Spec:
    """a000_1/data.hdf5 (info.json beside it): byte damage and damaged datasets."""
    base = {k: v for k, v in ronin_arrays(N_MAT).items() if not k.startswith("_")}

    def edit(fn: Callable[[dict], None]) -> Callable[[], bytes]:
        def make() -> bytes:
            d = {k: np.array(v, dtype=np.float64) for k, v in base.items()}
            fn(d)
            return ronin_bytes(d)
        return make

    def put(key: str, idx: tuple, value: float) -> Callable[[dict], None]:
        return lambda d: d[key].__setitem__(idx, value)

    rebuild = {
        "synced/gyro NaN reading": edit(put("synced/gyro", (7, 1), np.nan)),
        "synced/acce Inf reading": edit(put("synced/acce", (N_MAT - 1, 0), np.inf)),
        "synced/acce removed": edit(lambda d: d.pop("synced/acce")),
        "synced/acce one column short": edit(
            lambda d: d.__setitem__("synced/acce", d["synced/acce"][:, :2])),
        "synced/acce text": edit(lambda d: d.__setitem__("synced/acce", "not numbers")),
        "synced/time one row short": edit(
            lambda d: d.__setitem__("synced/time", d["synced/time"][:-1])),
        "synced/time NaN": edit(put("synced/time", (9,), np.nan)),
        "synced/time repeated": edit(lambda d: d["synced/time"].__setitem__(
            9, d["synced/time"][8])),
        "synced/time reset": edit(lambda d: d["synced/time"].__setitem__(
            slice(30, None), 0.0)),
        "synced/game_rv text": edit(lambda d: d.__setitem__("synced/game_rv", "no")),
        "synced/rv zero rows": edit(put("synced/rv", (slice(3, 6),), 0.0)),
        "pose/tango_pos removed": edit(lambda d: d.pop("pose/tango_pos")),
        "pose/tango_pos one row short": edit(
            lambda d: d.__setitem__("pose/tango_pos", d["pose/tango_pos"][:-1])),
        "pose/tango_pos NaN": edit(put("pose/tango_pos", (4, 2), np.nan)),
    }
    return Spec("ronin", "a000_1/data.hdf5", ronin_bytes(base), lambda d: N_MAT, binary=True,
                rebuild=rebuild, beside={"a000_1/info.json": json.dumps(RONIN_INFO).encode()})


# ------------------------------------------------------------------ the mutations


@dataclass
class Mutation:
    label: str
    data: bytes
    benign: bool = False  # the file is still valid: must load, with every row
    cut: bool = False  # text cut off inside a line: that line must be reported if not read
    text: bytes | None = None  # a zip's damaged base member (for the cut-off line check)


def _text_mutations(spec: Spec, rng: np.random.Generator) -> list[Mutation]:
    raw = spec.data
    lines = raw.decode().split("\n")
    end_nl = lines[-1] == ""
    body = lines[:-1] if end_nl else lines
    data_idx = [i for i, ln in enumerate(body) if spec.data_line(ln)]
    heads = spec.header(body)
    sep = spec.sep
    out: list[Mutation] = []

    def join(ls: list[str]) -> bytes:
        return ("\n".join(ls) + ("\n" if end_nl else "")).encode()

    def pick(k: int = 1, *, inner: bool = False) -> list[int]:
        pool = data_idx[2:-2] if inner and len(data_idx) > 6 else data_idx
        return [int(x) for x in rng.choice(pool, size=k, replace=False)]

    start = len(join(body[:max([h for h in heads if h < data_idx[0]], default=-1) + 1]))
    for off in sorted(int(x) for x in rng.integers(start, len(raw), 4)):
        out.append(Mutation(f"truncated at byte {off}", raw[:off], cut=True))
    for i in (pick(1, inner=True)[0], data_idx[-1]):  # mid-number: between two digits
        pos = len(join(body[:i]))
        ln = body[i]
        cuts = [j for j in range(1, len(ln)) if ln[j - 1].isdigit() and ln[j].isdigit()]
        cut = int(rng.choice(cuts))
        out.append(Mutation(f"truncated mid-number in line {i + 1} col {cut}",
                            raw[:pos + cut], cut=True))
    for _ in range(5):
        off = int(rng.integers(0, len(raw)))
        b = int(rng.integers(1, 256))
        out.append(Mutation(f"byte {off} xor {b:#04x}",
                            raw[:off] + bytes([raw[off] ^ b]) + raw[off + 1:]))
    for _ in range(4):
        off = int(rng.integers(0, len(raw)))
        out.append(Mutation(f"byte {off} deleted", raw[:off] + raw[off + 1:]))
    for b in (int(rng.integers(0, 256)), ord(sep), ord("."), ord("-")):
        off = int(rng.integers(start, len(raw)))
        out.append(Mutation(f"byte {b:#04x} inserted at {off}",
                            raw[:off] + bytes([b]) + raw[off:]))
    for i in (pick(1, inner=True)[0], data_idx[-1]):
        out.append(Mutation(f"line {i + 1} duplicated", join(body[:i + 1] + body[i:])))
    for i in (pick(1, inner=True)[0], data_idx[0]):
        out.append(Mutation(f"line {i + 1} deleted", join(body[:i] + body[i + 1:])))
    for value in ("abc", "", "nan", "1e999", "-inf"):
        for i in (pick(1, inner=True)[0], pick(1)[0]):
            fields = body[i].split(sep)
            nums = [j for j, f in enumerate(fields) if _num(f)]
            j = nums[0] if value in ("", "nan") and i % 2 else int(rng.choice(nums))
            fields[j] = value
            out.append(Mutation(f"line {i + 1} field {j + 1} = {value!r}",
                                join(body[:i] + [sep.join(fields)] + body[i + 1:])))
    for value in ("nan", "1e999", "-inf"):  # in the first number: the time, as a rule
        i = pick(1, inner=True)[0]
        fields = body[i].split(sep)
        j = next(j for j, f in enumerate(fields) if _num(f))
        fields[j] = value
        out.append(Mutation(f"line {i + 1} first number = {value!r}",
                            join(body[:i] + [sep.join(fields)] + body[i + 1:])))
    for i in (pick(1, inner=True)[0], data_idx[-1]):
        fields = body[i].split(sep)
        j = int(rng.integers(1, len(fields)))
        del fields[j]
        out.append(Mutation(f"line {i + 1} field {j + 1} removed",
                            join(body[:i] + [sep.join(fields)] + body[i + 1:])))
    if heads:
        out.append(Mutation("header removed",
                            join([ln for k, ln in enumerate(body) if k not in heads])))
        i = pick(1, inner=True)[0]
        out.append(Mutation(f"header repeated before line {i + 1}",
                            join(body[:i] + [body[heads[-1]]] + body[i:])))
    out.append(Mutation("CRLF line endings", raw.replace(b"\n", b"\r\n"), benign=True))
    out.append(Mutation("UTF-8 BOM", b"\xef\xbb\xbf" + raw, benign=True))
    out.append(Mutation("no final line end", raw.rstrip(b"\n"), benign=True))
    out.append(Mutation("blank line inserted", join(body[:data_idx[3]] + [""]
                                                     + body[data_idx[3]:]), benign=True))
    out.append(Mutation("trailing text garbage", raw + b"garbage after the end\x01\x02"))
    out.append(Mutation("trailing binary garbage",
                        raw + bytes(int(x) for x in rng.integers(0, 256, 40))))
    out.append(Mutation("all zeros", bytes(len(raw))))
    return out


def _binary_mutations(spec: Spec, rng: np.random.Generator) -> list[Mutation]:
    raw = spec.data
    out: list[Mutation] = []
    for off in sorted(int(x) for x in rng.integers(1, len(raw), 8)):
        out.append(Mutation(f"truncated at byte {off}", raw[:off]))
    for _ in range(14):
        off = int(rng.integers(0, len(raw)))
        b = int(rng.integers(1, 256))
        out.append(Mutation(f"byte {off} xor {b:#04x}",
                            raw[:off] + bytes([raw[off] ^ b]) + raw[off + 1:]))
    for _ in range(3):
        off = int(rng.integers(0, len(raw)))
        out.append(Mutation(f"byte {off} deleted", raw[:off] + raw[off + 1:]))
    for _ in range(3):
        off = int(rng.integers(0, len(raw)))
        b = int(rng.integers(0, 256))
        out.append(Mutation(f"byte {b:#04x} inserted at {off}",
                            raw[:off] + bytes([b]) + raw[off:]))
    out.append(Mutation("trailing garbage", raw + bytes(int(x) for x in
                                                        rng.integers(0, 256, 64))))
    out.append(Mutation("all zeros", bytes(len(raw))))
    out.append(Mutation("first half zeros", bytes(len(raw) // 2) + raw[len(raw) // 2:]))
    # The tag of an array's values (miDOUBLE, N×3 doubles) given an unknown data type, and
    # a byte count past the end: scipy's C parser crashed the process on the first.
    tag = struct.pack("<II", 9, N_MAT * 3 * 8)
    at = raw.find(tag)
    if at > 0:
        out.append(Mutation("unknown data type in a value tag",
                            raw[:at + 1] + bytes([raw[at + 1] ^ 0x5D]) + raw[at + 2:]))
        out.append(Mutation("value tag byte count past the end",
                            raw[:at + 4] + struct.pack("<I", 10**8) + raw[at + 8:]))
    for label, make in spec.rebuild.items():
        out.append(Mutation(label, make()))
    return out


def _entries(raw: bytes) -> dict[str, tuple[int, int]]:
    """Each member's compressed data as (offset, length) in the archive ``raw``."""
    out = {}
    with zipfile.ZipFile(io.BytesIO(raw)) as z:
        for info in z.infolist():
            h = info.header_offset
            nlen, xlen = struct.unpack("<HH", raw[h + 26:h + 30])
            out[info.filename] = (h + 30 + nlen + xlen, info.compress_size)
    return out


def _cut_member(raw: bytes, name: str, keep: int) -> bytes:
    """``raw`` with member ``name``'s compressed data cut to ``keep`` bytes while its headers
    still give the old sizes (the offsets after it are moved, so the archive opens)."""
    off, size = _entries(raw)[name]
    cut = size - keep
    out = bytearray(raw[:off + keep] + raw[off + size:])
    eocd = out.rfind(b"PK\x05\x06")
    cd = struct.unpack("<I", out[eocd + 16:eocd + 20])[0] - cut
    out[eocd + 16:eocd + 20] = struct.pack("<I", cd)
    p = cd
    while out[p:p + 4] == b"PK\x01\x02":
        rel = struct.unpack("<I", out[p + 42:p + 46])[0]
        if rel > off:
            out[p + 42:p + 46] = struct.pack("<I", rel - cut)
        nlen, xlen, clen = struct.unpack("<HHH", out[p + 28:p + 34])
        p += 46 + nlen + xlen + clen
    return bytes(out)


def _zip_mutations(spec: Spec, rng: np.random.Generator) -> list[Mutation]:
    """Damage inside members (the text mutations of a CSV, re-zipped: most of them on the
    base sensor's member, some on a second one) and to the archive: a member's compressed
    data cut short or with bytes flipped (stored and deflated), the central directory
    damaged, a member empty or missing, the archive truncated or with garbage after it."""
    members, raw = spec.members, spec.data
    out: list[Mutation] = []
    for member, k in ((spec.target, 18), (spec.other, 6)):
        sub = Spec(spec.fmt, member, members[member], spec.member_rows or (lambda d: None),
                   data_line=spec.data_line)
        muts = _text_mutations(sub, rng)
        keep = [i for i, m in enumerate(muts) if m.benign][:2] if member == spec.target else []
        rest = [i for i in range(len(muts)) if i not in keep]
        for i in keep + sorted(int(x) for x in rng.choice(rest, size=k, replace=False)):
            m = muts[i]
            mine = member == spec.target
            out.append(Mutation(f"{member}: {m.label}", _zip_bytes({**members, member: m.data}),
                                benign=m.benign, cut=m.cut and mine,
                                text=m.data if mine else None))
    stored = _zip_bytes(members, zipfile.ZIP_STORED)
    for how, z in (("deflated", raw), ("stored", stored)):
        ent = _entries(z)
        for member in (spec.target, spec.other):
            off, size = ent[member]
            out.append(Mutation(f"{how} {member} cut to {size // 2} of {size} bytes",
                                _cut_member(z, member, size // 2)))
            d = bytearray(z)
            for j in sorted(int(x) for x in rng.integers(off, off + size, 3)):
                d[j] ^= int(rng.integers(1, 256))
            out.append(Mutation(f"{how} {member}: 3 bytes flipped", bytes(d)))
    eocd = raw.rfind(b"PK\x05\x06")
    cd = struct.unpack("<I", raw[eocd + 16:eocd + 20])[0]
    for j in (cd, cd + 10, cd + 20, cd + 42, cd + 46, eocd + 10):
        out.append(Mutation(f"central directory byte {j} xor 0x5a",
                            raw[:j] + bytes([raw[j] ^ 0x5A]) + raw[j + 1:]))
    out.append(Mutation("central directory zeroed",
                        raw[:cd] + bytes(eocd - cd) + raw[eocd:]))
    out.append(Mutation("end of central directory removed", raw[:eocd]))
    for member in members:
        out.append(Mutation(f"{member} empty", _zip_bytes({**members, member: b""})))
        out.append(Mutation(f"{member} missing", _zip_bytes(
            {n: d for n, d in members.items() if n != member})))
    for off in sorted(int(x) for x in rng.integers(1, len(raw), 2)):
        out.append(Mutation(f"archive truncated at byte {off}", raw[:off]))
    out.append(Mutation("garbage after the archive", raw + b"garbage\x00\x01\x02"))
    return out


# ------------------------------------------------------------------ the oracle


def _canon(name: str) -> str:
    return "".join(c for c in name.lower() if c.isalnum())


def _check_recording(rec: sd.Recording) -> list[str]:
    bad: list[str] = []
    n = len(rec.t)
    t = np.asarray(rec.t)
    if t.shape != (n,) or t.dtype != np.float64:
        bad.append(f"t has shape {t.shape} dtype {t.dtype}")
    elif not np.isfinite(t).all():
        bad.append("non-finite time stamps returned")
    elif n > 1 and not (np.diff(t) > 0).all():
        bad.append("time stamps not increasing")
    for k in ("gyr", "acc", "mag"):
        a = getattr(rec, k)
        if a is None and k == "mag":
            continue
        if np.shape(a) != (n, 3):
            bad.append(f"{k} has shape {np.shape(a)}, expected ({n}, 3)")
    if rec.pressure is not None and np.shape(rec.pressure) != (n,):
        bad.append(f"pressure has shape {np.shape(rec.pressure)}")
    valid = rec.valid
    if valid is None or np.shape(valid) != (n,) or np.asarray(valid).dtype != bool:
        bad.append(f"valid is {None if valid is None else (np.shape(valid), valid.dtype)}")
        valid = np.ones(n, bool)
    if bad:
        return bad
    for k in ("gyr", "acc", "mag"):
        a = getattr(rec, k)
        if a is None:
            continue
        silent = ~np.isfinite(a).all(axis=1) & valid
        if silent.any():
            bad.append(f"silent NaN: {k} non-finite at valid samples "
                       f"{np.flatnonzero(silent)[:5].tolist()}")
    tr = rec.truth
    if tr is not None:
        for arr, ok, k, cols in ((tr.quat_wxyz, tr.quat_valid, "quat_wxyz", 4),
                                 (tr.pos, tr.pos_valid, "pos", 3)):
            if arr is None:
                continue
            if np.shape(arr) != (n, cols) or ok is None or np.shape(ok) != (n,):
                bad.append(f"truth.{k} shape {np.shape(arr)} / valid "
                           f"{None if ok is None else np.shape(ok)}, expected ({n}, {cols})")
            elif (~np.isfinite(arr).all(axis=1) & ok).any():
                bad.append(f"silent NaN in truth.{k}")
            elif k == "quat_wxyz" and ok.any() and np.abs(
                    np.linalg.norm(arr[ok], axis=1) - 1.0).max() > 1.01e-3:
                # (readers keep norms within 1e-3 of 1 as the file's rounding)
                bad.append("truth.quat_wxyz rows marked valid are not unit quaternions")
        cp = tr.checkpoints
        if cp is not None:
            if not (np.isfinite(cp.t).all() and np.isfinite(cp.pos).all()):
                bad.append("non-finite checkpoint time or position")
    return bad


def _trimmed(rec: sd.Recording) -> int:
    trim = rec.meta.get("trim") or {}
    return int(trim.get("dropped_at_start", 0)) + int(trim.get("dropped_at_end", 0))


def _attempt(spec: Spec, mut: Mutation, path: Path, forced: bool, baseline: int | None,
             damaged: Path | None = None) -> list[str]:
    """What is wrong with loading ``path`` (whose damaged file is ``damaged``, default the
    same); empty when the outcome meets the standard."""
    kw = {"format": spec.fmt} if forced else {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            rec = sd.load(path, **kw)
            err: BaseException | None = None
        except Exception as e:  # the oracle: any type is caught, then judged
            rec, err = None, e
    bad: list[str] = []
    for w in caught:
        if issubclass(w.category, RuntimeWarning):
            bad.append(f"numpy/runtime warning leaked: {w.message}")
    repaired = any(issubclass(w.category, RepairWarning)
                   and not (spec.expected_warning
                            and re.search(spec.expected_warning, str(w.message)))
                   for w in caught)
    if err is not None:
        msg = str(err).replace("\n", " ")
        if not isinstance(err, ValueError):
            bad.append(f"crash {type(err).__name__}: {msg[:160]}")
        elif str(path) not in msg and str(damaged or path) not in msg:
            bad.append(f"error does not name the file: {type(err).__name__}: {msg[:160]}")
        elif mut.benign:
            bad.append(f"valid variant rejected: {msg[:160]}")
        return bad
    assert rec is not None
    bad += _check_recording(rec)
    same_reader = _canon(rec.meta.get("format", "")) == _canon(spec.fmt)
    if same_reader and not repaired and not bad:
        want = spec.rows(mut.data)
        if want is not None:
            want -= _trimmed(rec)
            if len(rec.t) != want:
                bad.append(f"{len(rec.t)} samples without a RepairWarning, the file has "
                           f"{want} intact data rows")
    text = mut.data if mut.text is None else mut.text
    orig, count = ((spec.data, spec.rows) if mut.text is None or spec.member_rows is None
                   else (spec.members[spec.target], spec.member_rows))
    if (mut.cut and spec.load is None and same_reader and not repaired
            and not text.endswith(b"\n")):
        whole = text[:text.rfind(b"\n") + 1]
        partial = text[len(whole):]
        cut_inside = partial not in orig.split(b"\n")  # not just the line end lost
        # (a cut inside the last number of a row that still has all its fields is told only
        # when every earlier row has more decimals there, and then dropped with a warning;
        # with varying decimals it is counted as a row, not checked)
        if cut_inside and count(whole) == count(text):
            bad.append("the line cut off at the end was left out without a RepairWarning")
    if mut.benign and (not same_reader or (baseline is not None and len(rec.t) != baseline)):
        bad.append(f"valid variant read as {rec.meta.get('format')} with {len(rec.t)} samples "
                   f"(expected {baseline})")
    return bad


SPECS: dict[str, Callable[[Path], Spec]] = {
    "broad-mat": lambda tmp: spec_broad_mat(),
    "broad-mat-compressed": lambda tmp: spec_broad_mat(_savemat_z),
    "broad-hdf5": lambda tmp: spec_broad_hdf5(),
    "broad-mat73": spec_broad_mat73,
    "pyshoe": lambda tmp: spec_pyshoe(),
    "lord": lambda tmp: spec_lord(),
    "lord-gcp": lambda tmp: spec_lord_gcp(),
    "xio-ngimu": lambda tmp: spec_xio_ngimu(),
    "xio-ximu": lambda tmp: spec_xio_ximu(),
    "ipin": lambda tmp: spec_ipin(),
    "msindoor": lambda tmp: spec_msindoor(),
    "euroc-imu": lambda tmp: spec_euroc_imu(),
    "euroc-truth": lambda tmp: spec_euroc_truth(),
    "euroc-truth-beside": lambda tmp: spec_euroc_truth_beside(),
    "tum": spec_tum,
    "strapdown_csv": spec_strapdown_csv,
    "strapdown_csv-gzip": lambda tmp: spec_gzip(spec_strapdown_csv(tmp)),
    "phyphox-zip": spec_phyphox_zip,
    "phyphox-csv": lambda tmp: spec_phyphox_csv(),
    "sensorlogger-zip": spec_sensorlogger_zip,
    "sensorlogger-ios-zip": spec_sensorlogger_ios_zip,
    "sensorlogger-ios-sum-zip": spec_sensorlogger_ios_sum_zip,
    "xsens-mt-manager": lambda tmp: spec_xsens_mt(),
    "xsens-dot": lambda tmp: spec_xsens_dot(),
    "oxiod": lambda tmp: spec_oxiod(),
    "oxiod-vicon": lambda tmp: spec_oxiod_vicon(),
    "ronin": lambda tmp: spec_ronin(),
}
#: Fixed seeds (not hash(): that changes between runs).
SEEDS = {name: 1000 + k for k, name in enumerate(SPECS)}


def _write(tmp: Path, k: int, spec: Spec, data: bytes) -> Path:
    # a fresh path per mutation: the MATLAB variable cache keys on path, mtime and size
    folder = tmp / f"m{k:03d}"
    for name, content in [*spec.beside.items(), (spec.name, data)]:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(content)
    return folder / (spec.load or spec.name)


#: The formats this file fuzzes (readers added later need a valid file written above).
FUZZED = {"broad", "pyshoe", "lord", "xio", "ipin", "msindoor", "euroc", "tum", "strapdown_csv",
          "phyphox", "sensorlogger", "xsens", "oxiod", "ronin"}


def test_every_format_is_covered(tmp_path: Path):
    fmts = {spec_fn(tmp_path).fmt for spec_fn in SPECS.values()}
    assert fmts == FUZZED
    assert fmts <= {getattr(m, "FORMAT", m.__name__.rsplit(".", 1)[-1]) for m in READERS}


@pytest.mark.parametrize("name", list(SPECS))
def test_reader_survives_damaged_files(name: str, tmp_path: Path):
    spec = SPECS[name](tmp_path)
    # the valid file itself loads cleanly, as the format, with every row
    good = _write(tmp_path, 999, spec, spec.data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        if spec.expected_warning:
            # (a filter's message regex is matched at the start of the message)
            warnings.filterwarnings("ignore", ".*" + spec.expected_warning, RepairWarning)
        rec = sd.load(good)
    assert _canon(rec.meta["format"]) == _canon(spec.fmt)
    baseline = len(rec.t)
    assert baseline == (spec.rows(spec.data) or 0) - _trimmed(rec) > 20
    assert not _check_recording(rec)

    rng = np.random.default_rng(SEEDS[name])
    muts = (_zip_mutations(spec, rng) if spec.members else _binary_mutations(spec, rng)
            if spec.binary else _text_mutations(spec, rng))
    assert 25 <= len(muts) <= 60
    failures: list[str] = []
    for k, mut in enumerate(muts):
        path = _write(tmp_path, k, spec, mut.data)
        for forced in (False, True):
            for problem in _attempt(spec, mut, path, forced, baseline,
                                    tmp_path / f"m{k:03d}" / spec.name):
                failures.append(f"{name} [{mut.label}] {'forced' if forced else 'detected'}: "
                                f"{problem}")
    assert not failures, f"{len(failures)} failures of {len(muts)} mutations:\n" + "\n".join(
        failures)


@pytest.mark.parametrize("name", [n for n in SPECS if n.endswith("-zip")])
def test_a_damaged_member_reaches_the_apps_reader_when_detected(name: str, tmp_path: Path):
    """One empty or damaged member must not make format detection give up ("not recognised"):
    loading with detection fails exactly as with the format forced, naming what is wrong (or,
    for an optional sensor's empty file, which the reader leaves out with a warning, loads the
    same recording)."""
    spec = SPECS[name](tmp_path)
    cases = []
    for member in (spec.target, spec.other):
        off, size = _entries(spec.data)[member]
        flipped = bytearray(spec.data)
        flipped[off:off + 8] = bytes(b ^ 0xA5 for b in flipped[off:off + 8])
        cases += [(f"{member} empty", _zip_bytes({**spec.members, member: b""})),
                  (f"{member} cut", _cut_member(spec.data, member, size // 2)),
                  (f"{member} flipped", bytes(flipped))]
    for k, (label, data) in enumerate(cases):
        path = _write(tmp_path, k, spec, data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RepairWarning)
            try:
                rec = sd.load(path, format=spec.fmt)
            except ValueError as forced:
                with pytest.raises(ValueError) as detected:
                    sd.load(path)
                assert str(detected.value) == str(forced), label
                continue
            assert label.endswith("empty"), label  # only an empty optional file may load
            assert len(sd.load(path)) == len(rec), label
