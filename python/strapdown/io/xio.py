"""x-io Technologies CSV exports: NGIMU (``Time (s)`` column) and x-IMU
(``*_CalInertialAndMag.csv``, ``Packet number`` instead of times).

Columns are ``<Quantity> [X|Y|Z] (<unit>)``; the units come from the header and are converted:
gyroscope deg/s (or rad/s) → rad/s, accelerometer g (× 9.80665) or m/s² → m/s², magnetometer
G / gauss (× 100), mG (× 0.1) or µT → µT, barometer hPa / mbar (or Pa, kPa) → hPa, time s or
ms → s. An unknown unit raises ReadError naming the column and the units understood. Other
columns (e.g. an NGIMU's ``Barometer`` when absent from strapdown's model, quaternions) are kept
in ``meta["extra_columns"]``.

Time: NGIMU files carry ``Time (s)``; repeated rows in them (the published walks repeat a
few hundred) are dropped by the time-base check with a warning giving the count. x-IMU files
have no times: each row is one sample at 256 Hz (``rate=`` overrides), so
``t = row / rate``; their packet numbers also count packets of other kinds (steps of 1–3), so
they are not sample indices and are kept in ``meta["packet_number"]``. Rows repeated exactly
(packet number included) are dropped with a warning before the times are assigned, rows out of
packet order are sorted back (warning), a large step back in packet number raises ReadError.

Axes: x-io sensors are z-up already (about +1 g on z at rest), nothing is rotated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..recording import Recording
from ._clean import ends_line
from ._common import (
    G0,
    ReadError,
    check_plausible,
    clean,
    decode_text,
    parse_table,
    read_bytes,
    repair,
    split_unit,
)

FORMAT = "xio"
DESCRIPTION = ("x-io NGIMU / x-IMU CSV ('Time (s)' or 'Packet number', "
               "'Gyroscope X (deg/s)', 'Accelerometer X (g)', …)")

X_IMU_RATE_HZ = 256.0
#: x-IMU packet numbers count every packet kind, 1–3 per inertial row in the shared files.
_PACKET_WRAP = 65536
_PACKET_RESET = 150

# quantity -> (strapdown channel, {unit spelling: factor to strapdown's unit})
_QUANTITIES: dict[str, tuple[str, dict[str, float]]] = {
    "gyroscope": ("gyr", {"deg/s": np.pi / 180, "°/s": np.pi / 180, "dps": np.pi / 180,
                          "rad/s": 1.0}),
    "accelerometer": ("acc", {"g": G0, "m/s^2": 1.0, "m/s²": 1.0, "m/s2": 1.0}),
    "magnetometer": ("mag", {"g": 100.0, "gauss": 100.0, "mg": 0.1, "ut": 1.0, "µt": 1.0,
                             "μt": 1.0}),
    "barometer": ("pressure", {"hpa": 1.0, "mbar": 1.0, "pa": 0.01, "kpa": 10.0}),
}
_TIME_UNITS = {"s": 1.0, "ms": 1e-3}
_SENSOR = {"time": "x-io NGIMU", "packet number": "x-io x-IMU"}


def _packet_order(data: np.ndarray, line_no: np.ndarray, src: str,
                  notes: list[str]) -> np.ndarray:
    """Indices of the x-IMU rows to keep, in packet order.

    The rows carry no times (``t = row / rate``), so the packet numbers in column 0 are the
    only witness of order: rows that exactly repeat an earlier row (a block written twice) are
    dropped, rows slightly out of order are sorted back, a later row reusing a packet number
    with other values is dropped (each with a warning). A step back by more than half of the
    16-bit range is taken as the counter wrapping; any other step back of more than
    ``_PACKET_RESET`` packets raises ReadError: sorting would splice unrelated stretches."""
    pk = data[:, 0].astype(np.float64)
    n = len(pk)
    if n < 2 or (np.diff(pk) > 0).all():
        return np.arange(n)
    step = np.diff(pk)
    wraps = np.r_[0, np.cumsum((step < 0) & (pk[:-1] - pk[1:] > _PACKET_WRAP / 2))]
    pk = pk + wraps * _PACKET_WRAP
    seen: set[bytes] = set()
    repeat = np.zeros(n, dtype=bool)
    for i in range(n):
        key = data[i].tobytes()
        repeat[i] = key in seen
        seen.add(key)
    if repeat.any():
        repair(notes, f"{src}: {int(repeat.sum())} rows repeat an earlier row exactly (packet "
                      f"number included; first at line {int(line_no[np.argmax(repeat)])}); "
                      f"dropped")
    idx = np.flatnonzero(~repeat)
    back = np.flatnonzero(np.diff(pk[idx]) < -_PACKET_RESET) + 1
    if len(back):
        i, j = idx[back[0]], idx[back[0] - 1]
        raise ReadError(f"packet number steps back from {data[j, 0]:.0f} to {data[i, 0]:.0f}: "
                        f"the rows have no times, so their order cannot be repaired; split the "
                        f"file there", path=src, line=int(line_no[i]))
    order = idx[np.argsort(pk[idx], kind="stable")]
    if not np.array_equal(order, idx):
        late = pk[idx] < np.maximum.accumulate(pk[idx])
        repair(notes, f"{src}: {int(late.sum())} rows were out of packet order (first at line "
                      f"{int(line_no[idx[np.argmax(late)]])}); sorted by packet number")
    same = np.r_[False, np.diff(pk[order]) == 0]
    if same.any():
        repair(notes, f"{src}: {int(same.sum())} rows reuse the packet number of the row before "
                      f"with other values (first at line {int(line_no[order[np.argmax(same)]])}"
                      f"); kept the first, dropped these")
    return order[~same]


def _unit_key(unit: str, quantity: str) -> str:
    # 'G' (gauss) vs 'g' (gravity) differ only by case, but the quantity disambiguates.
    u = unit.strip().replace(" ", "")
    return u if quantity == "accelerometer" else u.lower()


def sniff(path: Path, head: bytes) -> bool:
    """A first line naming ``Gyroscope X (…)`` and ``Accelerometer X (…)`` columns and a time
    or packet-number column."""
    first = head.split(b"\n", 1)[0].decode("latin-1").lstrip("\ufeff\xef\xbb\xbf")
    cols = [split_unit(c)[0].lower() for c in first.split(",")]
    return ("gyroscope x" in cols and "accelerometer x" in cols
            and bool(cols) and cols[0] in ("time", "packet number"))


def read(path: Path, *, rate: float | None = None) -> Recording:
    """Read an x-io CSV. ``rate`` (Hz) sets the sample rate of files without a time column
    (x-IMU, default 256 Hz); it is not allowed for files that carry times."""
    path = Path(path)
    src = str(path)
    text, encoding = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise ReadError("empty file (expected a header line such as 'Time (s),Gyroscope X "
                        "(deg/s),…')", path=path, line=1)
    headers = [c.strip() for c in lines[0].split(",")]
    first, first_unit = split_unit(headers[0])
    first = first.lower()
    if first not in _SENSOR:
        raise ReadError(f"first column {headers[0]!r} is neither 'Time (s)' nor "
                        f"'Packet number'", path=path, line=1, column=headers[0])

    # column index -> (channel, axis 0..2 or None, factor)
    layout: dict[int, tuple[str, int | None, float]] = {}
    file_units: dict[str, str] = {}
    extras: list[int] = []
    for j, h in enumerate(headers[1:], start=1):
        name, unit = split_unit(h)
        words = name.lower().split()
        quantity = words[0] if words else ""
        axis = words[1] if len(words) > 1 else None
        if quantity not in _QUANTITIES:
            extras.append(j)
            continue
        chan, units = _QUANTITIES[quantity]
        if unit is None:
            raise ReadError(f"no unit in the header; expected '{name} (<unit>)' with one of: "
                            f"{', '.join(units)}", path=path, line=1, column=h)
        key = _unit_key(unit, quantity)
        if key not in units:
            raise ReadError(f"unit {unit!r} not understood for {quantity}; understood: "
                            f"{', '.join(units)}", path=path, line=1, column=h)
        if chan == "pressure":
            if axis is not None:
                raise ReadError("a barometer column has no axis", path=path, line=1, column=h)
            layout[j] = (chan, None, units[key])
        else:
            if axis not in ("x", "y", "z"):
                raise ReadError(f"expected '{quantity.title()} X/Y/Z (<unit>)'", path=path,
                                line=1, column=h)
            layout[j] = (chan, "xyz".index(axis), units[key])
        file_units[chan] = unit

    data, notes, line_no = parse_table(lines[1:], path=path, first_line=2, names=headers,
                                       text_ends_line=ends_line(text))
    if len(data) == 0:
        raise ReadError("no data rows after the header", path=path, line=2)

    arrays: dict[str, np.ndarray] = {}
    for chan in ("gyr", "acc", "mag"):
        # (axis None is the barometer's only)
        cols = {ax: j for j, (c, ax, _) in layout.items() if c == chan and ax is not None}
        if not cols:
            continue
        if sorted(cols) != [0, 1, 2]:
            raise ReadError(f"{chan}: expected X, Y and Z columns, found "
                            f"{', '.join('XYZ'[a] for a in sorted(cols))}", path=path, line=1)
        arrays[chan] = np.column_stack([data[:, cols[a]] * layout[cols[a]][2]
                                        for a in range(3)])
    for chan in ("gyr", "acc"):
        if chan not in arrays:
            what = "Gyroscope" if chan == "gyr" else "Accelerometer"
            raise ReadError(f"no {what} X/Y/Z columns", path=path, line=1)
    pcol = [j for j, (c, _, _) in layout.items() if c == "pressure"]
    pressure = data[:, pcol[0]] * layout[pcol[0]][2] if pcol else None

    meta: dict = {"format": FORMAT, "file_units": file_units, "encoding": encoding,
                  "axes": "as in the file (x-io sensors are z-up: +g on z at rest)"}
    if first == "time":
        if rate is not None:
            raise ValueError(f"{src}: rate= (command line: --rate) given, but the file has a "
                             f"time column, which sets the rate; leave it out")
        tkey = (first_unit or "s").strip().lower()
        if tkey not in _TIME_UNITS:
            raise ReadError(f"time unit {first_unit!r} not understood; understood: "
                            f"{', '.join(_TIME_UNITS)}", path=path, line=1, column=headers[0])
        t_raw = data[:, 0] * _TIME_UNITS[tkey]
        meta["time_source"] = f"column {headers[0]!r}"
        file_units["time"] = tkey
        packets = None
    else:
        fs = X_IMU_RATE_HZ if rate is None else float(rate)
        if not np.isfinite(fs) or fs <= 0:
            raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
        bad = ~np.isfinite(data[:, 0])
        if bad.any():  # the only witness of the rows' order: it cannot be repaired
            i = int(np.argmax(bad))
            raise ReadError(f"packet number {float(data[i, 0])!r} is not a finite number",
                            path=path, line=int(line_no[i]), column=headers[0])
        dup = np.r_[False, (data[1:] == data[:-1]).all(axis=1)]
        if dup.any():
            first_dup = int(line_no[np.argmax(dup)])
            repair(notes, f"{src}: {int(dup.sum())} rows repeat the previous row exactly "
                          f"(packet number included; first at line {first_dup}); dropped "
                          f"before assigning times")
            keep = ~dup
            data, line_no = data[keep], line_no[keep]
            arrays = {k: v[keep] for k, v in arrays.items()}
            pressure = None if pressure is None else pressure[keep]
        keep = _packet_order(data, line_no, src, notes)
        if len(keep) != len(data) or (np.diff(keep) < 0).any():
            data, line_no = data[keep], line_no[keep]
            arrays = {k: v[keep] for k, v in arrays.items()}
            pressure = None if pressure is None else pressure[keep]
        whole = np.all(data[:, 0] == np.round(data[:, 0]))
        packets = data[:, 0].astype(np.int64) if whole else data[:, 0].copy()
        t_raw = np.arange(len(data)) / fs
        meta["time_source"] = (f"generated: t = row / {fs:g} Hz (the file has packet numbers, "
                               f"not times)")
        meta["sampling_rate_hz"] = fs

    t, ch, valid, more, kept = clean(
        t_raw, {"gyr": arrays["gyr"], "acc": arrays["acc"], "mag": arrays.get("mag"),
                "pressure": pressure},
        source=src, line_numbers=line_no)
    notes += more
    notes += check_plausible(ch["acc"], ch["gyr"], ch["mag"], src)
    if packets is not None:
        meta["packet_number"] = packets[kept]
    if extras:
        meta["extra_columns"] = {headers[j]: data[kept, j] for j in extras}
    meta["repairs"] = notes
    return Recording(t=t, gyr=ch["gyr"], acc=ch["acc"], mag=ch["mag"],
                     pressure=ch["pressure"], sensor=_SENSOR[first], source=src, valid=valid,
                     meta=meta)
