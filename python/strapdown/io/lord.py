"""LORD / MicroStrain SensorConnect CSV exports, with the foot_gx5 dataset's ground truth.

Header: ``Time`` then ``<node>:<channel>`` columns, e.g. ``inertial-6253.76535:scaledAccelX``.
Units fixed by SensorConnect: ``scaledAccel*`` g (× 9.80665 → m/s²), ``scaledGyro*`` rad/s,
``scaledMag*`` gauss (× 100 → µT); ``roll``/``pitch``/``yaw`` the device's own orientation
estimate in rad (kept as is in ``meta["device_rpy_rad"]``, NED convention). ``Time`` is in s
(relative) when its steps are below 1 — as in foot_gx5 —, ns when it holds epoch
nanoseconds; otherwise pass ``time_unit=``. Other columns are kept in ``meta["extra_columns"]``.

Axes: MicroStrain's sensor frame is z-down (at rest about −1 g on z); it is turned by 180°
about x (our x, y, z = file x, −y, −z), for acc, gyr and mag alike (``meta["axes_matrix"]``).

Ground truth (foot_gx5): for ``raw/<name>.csv`` the reader looks for
``gcp/<name>_strideIndex_timestamp_gcpX_gcpY.csv`` (in ``../gcp`` or beside the CSV) and
``raw/<name>.mat``. ``strideIndex`` is a 0-based row index into the CSV and ``timestamp``
equals ``Time`` at that row (checked: identical to 1e-14 s in all five walks), so the
checkpoints are on the recording's clock. Positions: ``GCP_meters`` from the ``.mat`` (the
footprints measured on the floor tiles). The CSV's ``gcpX, gcpY`` are the same points
mirrored (y negated) and rotated; the ``.mat`` frame is the right-handed one — its turns
match the gyro's heading changes in our z-up frame, the CSV's are reversed — so
``truth.checkpoints.pos`` uses the ``.mat`` (or, without it, the CSV mirrored back to
right-handed), ``frame = "gcp-floor"``; the CSV's own values are in
``truth.extra["gcp_csv_xy"]``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..recording import Checkpoints, Recording, Truth
from ._clean import ends_line
from ._common import (
    FLIP_YZ,
    G0,
    ReadError,
    apply_axes,
    axes_meta,
    check_plausible,
    clean,
    decode_text,
    is_hdf5,
    is_mat5,
    load_mat,
    matrix,
    parse_table,
    read_bytes,
    read_head,
    repair,
    scalar,
)

FORMAT = "lord"
DESCRIPTION = "LORD/MicroStrain SensorConnect CSV (node:scaledAccelX … in g, rad/s, gauss)"

_CHANNEL_RE = re.compile(r"^(?P<node>.+?):(?P<chan>[A-Za-z0-9_]+)$")
_SCALE = {"scaledAccel": G0, "scaledGyro": 1.0, "scaledMag": 100.0}
_FILE_UNITS = {"acc": "g", "gyr": "rad/s", "mag": "gauss"}
_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
_HEADER_SEARCH_LINES = 100


def sniff(path: Path, head: bytes) -> bool:
    """Text whose header (within the first lines) names ``…:scaledAccelX`` columns."""
    if b"scaledAccel" not in head:
        return False
    text = head.removeprefix(b"\xef\xbb\xbf").decode("latin-1")  # a UTF-8 BOM is allowed
    return any("scaledAccelX" in ln and ln.lstrip().lower().startswith("time")
               for ln in text.splitlines()[:_HEADER_SEARCH_LINES])


def _find_header(lines: list[str], path: Path) -> int:
    for i, ln in enumerate(lines[:_HEADER_SEARCH_LINES]):
        if "scaledAccelX" in ln:
            return i
    raise ReadError("no header line with a '…:scaledAccelX' column in the first "
                    f"{_HEADER_SEARCH_LINES} lines (expected a SensorConnect CSV export)",
                    path=path)


def _time_scale(col: np.ndarray, name: str, unit: str | None, path: Path) -> tuple[float, str]:
    if unit is not None:
        key = unit.strip().lower()
        if key not in _TIME_UNITS:
            raise ReadError(f"time unit {unit!r} not understood; understood: "
                            f"{', '.join(_TIME_UNITS)}", path=path, column=name)
        return _TIME_UNITS[key], key
    if len(col) < 2:
        return 1.0, "s"
    step = float(np.median(np.diff(col)))
    if 0 < step < 1.0:
        return 1.0, "s"
    if np.nanmax(np.abs(col)) > 1e15 and 1e4 < step < 1e10:
        return 1e-9, "ns"
    raise ReadError(f"cannot tell the unit of the time column (median step {step:g}, expected "
                    f"seconds with steps < 1, or epoch nanoseconds); pass time_unit= one of "
                    f"{', '.join(_TIME_UNITS)}", path=path, column=name)


def read(path: Path, *, node: str | None = None, time_unit: str | None = None,
         gcp: str | Path | bool | None = None) -> Recording:
    """Read a SensorConnect CSV.

    ``node`` picks one device when the file holds several (by the prefix before ``:``);
    ``time_unit`` (``"s"``, ``"ms"``, ``"us"``, ``"ns"``) overrides the time-unit inference;
    ``gcp`` the foot_gx5 stride/ground-control CSV (default: found beside the recording,
    ``False`` to skip ground truth).
    """
    path = Path(path)
    src = str(path)
    text, encoding = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    h = _find_header(lines, path)
    names = [c.strip() for c in lines[h].split(",")]
    data, notes, line_no = parse_table(lines[h + 1:], path=path, first_line=h + 2,
                                       names=names, allow_empty=True,
                                       text_ends_line=ends_line(text))
    if len(data) == 0:
        raise ReadError("no data rows after the header", path=path)

    tcols = [j for j, c in enumerate(names) if c.lower().split("(")[0].strip() == "time"]
    if not tcols:
        raise ReadError(f"no 'Time' column (columns: {', '.join(names)})", path=path)
    tj = tcols[0]
    tname = names[tj]
    unit = tname.split("(", 1)[1].rstrip(") ") if "(" in tname else None
    scale, tunit = _time_scale(data[:, tj], tname, time_unit or unit, path)
    t_raw = data[:, tj] * scale
    t0_epoch = None
    if tunit == "ns" and np.abs(data[:, tj]).max() > 1e15:
        # float64 holds epoch nanoseconds only to ~256 ns: re-read the column as integers.
        field = [lines[k - 1].split(",")[tj].strip() for k in line_no]
        try:
            ns = np.array(field, dtype=np.int64)
        except ValueError:
            ns = np.round(data[:, tj]).astype(np.int64)
        t0_epoch = float(ns[0]) * 1e-9
        t_raw = (ns - ns[0]).astype(np.float64) * 1e-9

    # node -> channel -> column
    nodes: dict[str, dict[str, int]] = {}
    for j, c in enumerate(names):
        m = _CHANNEL_RE.match(c)
        if m:
            nodes.setdefault(m["node"], {})[m["chan"]] = j
    imu_nodes = [k for k, v in nodes.items() if "scaledAccelX" in v]
    if node is None:
        if len(imu_nodes) != 1:
            raise ReadError(f"the file holds {len(imu_nodes)} devices with accelerometer "
                            f"channels ({', '.join(imu_nodes)}); pass node= to pick one",
                            path=path)
        node = imu_nodes[0]
    elif node not in imu_nodes:
        raise ReadError(f"node {node!r} not found; devices in the file: "
                        f"{', '.join(imu_nodes)}", path=path)
    chans = nodes[node]

    def vec(kind: str, required: bool) -> np.ndarray | None:
        cols = [f"{kind}{ax}" for ax in "XYZ"]
        have = [c in chans for c in cols]
        if not any(have) and not required:
            return None
        if not all(have):
            missing = [f"{node}:{c}" for c, ok in zip(cols, have, strict=True) if not ok]
            raise ReadError(f"missing column(s) {', '.join(missing)} (expected X, Y and Z)",
                            path=path)
        return data[:, [chans[c] for c in cols]] * _SCALE[kind]

    acc = vec("scaledAccel", True)
    gyr = vec("scaledGyro", True)
    mag = vec("scaledMag", False)
    acc, gyr, mag = apply_axes(FLIP_YZ, acc, gyr, mag)

    used = {tj} | {chans[f"{k}{ax}"] for k in _SCALE for ax in "XYZ" if f"{k}{ax}" in chans}
    rpy_cols = [chans.get(k) for k in ("roll", "pitch", "yaw")]
    extras = {names[j]: data[:, j] for j in range(len(names))
              if j not in used and j not in rpy_cols}

    t, ch, valid, more, kept = clean(t_raw, {"gyr": gyr, "acc": acc, "mag": mag}, source=src,
                                     line_numbers=line_no)
    notes += more
    notes += check_plausible(ch["acc"], ch["gyr"], ch["mag"], src)

    meta = {
        "format": FORMAT,
        "node": node,
        "file_units": {**_FILE_UNITS, "time": tunit},
        **axes_meta(FLIP_YZ, "MicroStrain's sensor frame is z-down; turned 180° about x so "
                             "that z is up; applied to acc, gyr and mag"),
        "time_source": f"column {tname!r} ({tunit})",
        "encoding": encoding,
        "repairs": notes,
    }
    if h:
        meta["preamble"] = lines[:h]
    if t0_epoch is not None:
        meta["t0_epoch_s"] = t0_epoch
    rpy = [c for c in rpy_cols if c is not None]
    if len(rpy) == len(rpy_cols):
        meta["device_rpy_rad"] = data[:, rpy][kept]
    if extras:
        meta["extra_columns"] = {k: v[kept] for k, v in extras.items()}

    truth = None
    if gcp is not False:
        truth = _ground_truth(path, None if gcp is None or isinstance(gcp, bool) else Path(gcp),
                              t, t_raw, kept, notes)
    return Recording(t=t, gyr=ch["gyr"], acc=ch["acc"], mag=ch["mag"],
                     sensor=f"MicroStrain {node}", source=src, truth=truth, valid=valid,
                     meta=meta)


def _find_gcp(path: Path) -> Path | None:
    pattern = f"{path.name.split('.')[0]}_strideIndex*.csv"
    for folder in (path.parent.parent / "gcp", path.parent, path.parent / "gcp"):
        if folder.is_dir():
            hits = sorted(folder.glob(pattern))
            if hits:
                return hits[0]
    return None


def _ground_truth(path: Path, gcp_path: Path | None, t: np.ndarray, t_raw: np.ndarray,
                  kept: np.ndarray, notes: list[str]) -> Truth | None:
    gcp_path = gcp_path or _find_gcp(path)
    mat_path = path.with_name(path.name.split(".")[0] + ".mat")
    mat = None
    if (mat_path.is_file() and mat_path.resolve() != path.resolve()
            and (is_mat5(head := read_head(mat_path, 1024)) or is_hdf5(head))):
        d = load_mat(mat_path)
        if "GCP_meters" in d:
            mat = d
    if gcp_path is None:
        if mat is not None:
            repair(notes, f"{path}: {mat_path.name} has GCP_meters but no stride timing file "
                          f"(…_strideIndex_timestamp_gcpX_gcpY.csv) was found; checkpoints "
                          f"cannot be placed in time and are left out")
        return None
    if not gcp_path.is_file():
        raise ReadError("ground-control file not found", path=gcp_path)

    glines = decode_text(read_bytes(gcp_path), gcp_path)[0].splitlines()
    if not glines:
        raise ReadError("empty ground-control file", path=gcp_path)
    gnames = [c.strip() for c in glines[0].split(",")]
    expected = ["strideIndex", "timestamp", "gcpX", "gcpY"]
    if gnames != expected:
        raise ReadError(f"header {gnames} not understood, expected {expected}", path=gcp_path,
                        line=1)
    g, _, glines_no = parse_table(glines[1:], path=gcp_path, first_line=2, names=gnames)
    if len(g) == 0:
        raise ReadError("no ground-control rows", path=gcp_path)
    bad = ~np.isfinite(g)
    if bad.any():  # a checkpoint has no validity flag: NaN would be silent
        i, j = (int(k) for k in np.argwhere(bad)[0])
        raise ReadError(f"{float(g[i, j])!r} is not a finite number", path=gcp_path,
                        line=int(glines_no[i]), column=gnames[j])
    idx = g[:, 0]
    if (idx != np.round(idx)).any() or idx.min() < 0 or idx.max() >= len(t_raw):
        raise ReadError(f"strideIndex must be whole row numbers within the recording's "
                        f"{len(t_raw)} samples (found {idx.min():g} … {idx.max():g})",
                        path=gcp_path)
    idx = idx.astype(np.int64)
    stamp = g[:, 1]
    use_stamps = False
    off0 = np.abs(t_raw[idx] - stamp).max()
    if off0 > 1e-6:
        off1 = np.abs(t_raw[np.clip(idx - 1, 0, None)] - stamp).max()
        if off1 <= 1e-6:
            repair(notes, f"{gcp_path}: strideIndex counts rows from 1; converted to 0-based")
            idx = idx - 1
        else:
            use_stamps = True
            repair(notes, f"{gcp_path}: timestamps differ from the recording's Time at "
                          f"strideIndex by up to {off0:.3g} s; used the timestamps")
    # Sample indices after cleaning (the file's rows may have been sorted or deduplicated;
    # a stride row on a dropped duplicate maps to its kept twin, which has the same time).
    new_index = np.full(len(t_raw), -1)
    new_index[kept] = np.arange(len(kept))
    cidx = new_index[idx]
    if (cidx < 0).any():
        cidx = np.searchsorted(t, t_raw[idx])
    ct = stamp.copy() if use_stamps else t[cidx]

    csv_xy = g[:, 2:4]
    extra: dict = {"gcp_csv_xy": csv_xy, "gcp_source": str(gcp_path)}
    if mat is not None:
        pos = matrix(mat, "GCP_meters", 2, mat_path)
        if len(pos) != len(g):
            raise ReadError(f"GCP_meters has {len(pos)} points but {gcp_path.name} has "
                            f"{len(g)} strides", path=mat_path)
        extra["gcp_mat"] = str(mat_path)
        for k in ("tile_edge_length", "numberOfStrides", "expID", "GCP_exist_and_correct"):
            if k in mat:
                extra[k] = scalar(mat, k, mat_path)
        if "GCP_stride_numbers" in mat:
            extra["GCP_stride_numbers"] = np.asarray(mat["GCP_stride_numbers"]).ravel()
        if extra.get("GCP_exist_and_correct", 1.0) != 1.0:
            repair(notes, f"{mat_path}: GCP_exist_and_correct is "
                          f"{extra['GCP_exist_and_correct']:g}: the dataset marks these "
                          f"ground-control points as unreliable")
        pos_note = "GCP_meters from the .mat"
    else:
        pos = csv_xy * [1.0, -1.0]
        pos_note = "gcpX, -gcpY from the stride CSV (mirrored to a right-handed frame)"
    extra["gcp_pos_source"] = pos_note
    cp = Checkpoints(t=ct, pos=np.ascontiguousarray(pos, dtype=np.float64), frame="gcp-floor",
                     index=cidx)
    return Truth(checkpoints=cp, extra=extra)
