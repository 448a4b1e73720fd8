"""IPIN competition logfiles (the 'GetSensorData' Android app; IPIN 2023 track 3).

One reading per line, ``;``-separated, tagged by sensor (header ``%`` lines describe them)::

    ACCE;AppTimestamp(s);SensorTimestamp(s);Acc_X(m/s^2);Acc_Y;Acc_Z;Accuracy
    GYRO;...;Gyr_X(rad/s);...      MAGN;...;Mag_X(uT);...      PRES;...;Pres(mbar);Accuracy
    AHRS;AppTimestamp;SensorTimestamp;PitchX(deg);RollY(deg);YawZ(deg);Quat(2);Quat(3);Quat(4);Accuracy
    POSI;Timestamp(s);Counter;Latitude(deg);Longitude(deg);floor ID;Building ID

Time base (measured on the four shared IPIN 2023 logfiles, see docs/formats.md): the
``AppTimestamp`` (when the app received a reading; the clock ``POSI`` uses) jitters by 4–7 ms
(std of its steps) and lags by up to 100 ms when Android delivers readings in batches, while
``SensorTimestamp`` steps are smooth (std ≤ 0.7 ms). The two clocks differ by an offset and a
rate error of a few ppm, so each sensor's stream is cleaned on its sensor clock and a robust
straight-line fit maps that onto the app clock (residual std 2–4 ms, the delivery jitter).
All sensors' fits agree within ~10 ms of delivery latency — they share one sensor clock — so
the base sensor's mapping is used for every sensor, which keeps their relative timing as the
sensors stamped it (a sensor whose fit disagrees by more than ``SHARED_CLOCK_TOL_S`` gets its
own mapping, noted in meta). When the sensor clock is unusable (steps not smoother, a reset, a
poor fit) the app clock is used and ``meta["notes"]`` says why.

The recording's samples are the accelerometer's (after cleaning), on the app clock; gyroscope,
magnetometer and pressure are linearly interpolated onto them, the phone's orientation
(``AHRS`` rotation vector) is slerped; nothing is extrapolated: the samples are trimmed to the
span all sensors cover (``meta["trim"]`` says how much and which sensor limited it).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..recording import Checkpoints, Recording, Truth
from ._android import last_line, rotation_vector_quat, split_group
from ._clean import (
    GAP_FACTOR,
    RepairWarning,
    clean_time_series,
    column_floats,
    common_span,
    ends_line,
    interpolate_onto,
    shorten,
    slerp_onto,
)
from ._common import ReadError, clean, decode_text, read_bytes

__all__ = ["DESCRIPTION", "FORMAT", "lat_lon_to_local_en", "read", "sniff"]

FORMAT = "ipin"
DESCRIPTION = "IPIN competition logfile (GetSensorData app: ACCE/GYRO/MAGN/PRES/AHRS/POSI)"

#: Fields per line (tag included) of the lines read; longer lines are accepted.
_FIELDS = {"ACCE": 7, "GYRO": 7, "MAGN": 7, "PRES": 5, "AHRS": 10, "POSI": 7}
_TAG_RE = re.compile(r"^[A-Z][A-Z0-9]{3};")
#: Sensors whose fitted clock mapping differs from the base sensor's by more than this are
#: not on the base sensor's clock and keep their own mapping.
SHARED_CLOCK_TOL_S = 0.05
#: An optional sensor (MAGN, PRES, AHRS) that starts later / ends earlier than the others by
#: more than this does not shorten the recording; its values there are missing instead.
OPTIONAL_TRIM_MAX_S = 1.0

_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3


def lat_lon_to_local_en(lat_deg, lon_deg, origin_lat_deg: float,
                        origin_lon_deg: float) -> np.ndarray:
    """East/north offsets (K, 2) in m of WGS84 points from an origin, on the local tangent
    plane: ``east = Δλ·N·cos φ0``, ``north = Δφ·M`` with the ellipsoid's prime-vertical and
    meridian radii of curvature at the origin. Error below 1 mm over a few hundred metres."""
    phi0 = math.radians(origin_lat_deg)
    s2 = math.sin(phi0) ** 2
    n_rad = _WGS84_A / math.sqrt(1.0 - _WGS84_E2 * s2)
    m_rad = _WGS84_A * (1.0 - _WGS84_E2) / (1.0 - _WGS84_E2 * s2) ** 1.5
    east = np.radians(np.asarray(lon_deg, dtype=np.float64) - origin_lon_deg) * n_rad * math.cos(
        phi0)
    north = np.radians(np.asarray(lat_deg, dtype=np.float64) - origin_lat_deg) * m_rad
    return np.column_stack([east, north])


def sniff(path: Path, head: bytes) -> bool:
    """True for the GetSensorData header, or when most of the first data lines start with a
    4-letter tag and ``;`` and some are ACCE/GYRO lines."""
    text = head.decode("latin-1")
    if "GetSensorData" in text[:2000] and text.lstrip().startswith("%"):
        return True
    rows = [ln for ln in text.splitlines()[:200] if ln.strip() and not ln.startswith("%")]
    rows = rows[:-1] if len(rows) > 1 else rows  # the head may cut the last line
    if len(rows) < 3:
        return False
    tagged = sum(bool(_TAG_RE.match(r)) for r in rows)
    return tagged >= 0.9 * len(rows) and any(r[:5] in ("ACCE;", "GYRO;") for r in rows)


def _header(lines: list[str]) -> dict[str, str]:
    info: dict[str, str] = {}
    for ln in lines:
        if not ln.startswith("%"):
            if ln.strip():
                break
            continue
        body = ln.lstrip("%").strip()
        if ":" in body and not body.startswith(("'", "-")):
            k, v = body.split(":", 1)
            if v.strip() and not v.strip().startswith("'"):
                info[k.strip()] = v.strip()
    return info


def _fit_clock(ts: np.ndarray, ta: np.ndarray) -> dict:
    """Robust straight line ``app ≈ offset + slope·(sensor − sensor0)``: least squares, then
    again without the points beyond 3 MAD-sigmas (batched deliveries lag by up to 0.1 s)."""
    ok = np.isfinite(ts) & np.isfinite(ta)
    if ok.sum() < 2 or np.ptp(ts[ok]) == 0:  # no usable sensor clock
        return {"sensor0": 0.0, "offset": 0.0, "slope": 1.0, "resid_std_s": float("nan"),
                "kept": 0.0}
    x0 = float(ts[ok][0])
    x, y = ts[ok] - x0, ta[ok]
    p = np.polyfit(x, y, 1)
    r = y - np.polyval(p, x)
    dev = np.abs(r - np.median(r))
    keep = dev <= max(3.0 * 1.4826 * float(np.median(dev)), 1e-6)
    if keep.sum() >= 2:
        p = np.polyfit(x[keep], y[keep], 1)
    r = y - np.polyval(p, x)
    return {"sensor0": x0, "offset": float(p[1]), "slope": float(p[0]),
            "resid_std_s": float(np.std(r[keep])), "kept": float(keep.mean())}


def _map(fit: dict, ts: np.ndarray) -> np.ndarray:
    return fit["offset"] + fit["slope"] * (ts - fit["sensor0"])


def _step_std(t: np.ndarray) -> float:
    """Standard deviation (s) of the finite sample steps (a NaN or ±Inf stamp, rejected or
    repaired later, leaves its two steps out)."""
    d = np.diff(t)
    d = d[np.isfinite(d)]
    return float(np.std(d)) if len(d) else float("nan")


def _step_jitter(t: np.ndarray) -> float:
    """Robust spread (1.4826 × MAD, s) of the sample steps: one clock reset does not count."""
    d = np.diff(t[np.isfinite(t)])
    return float(1.4826 * np.median(np.abs(d - np.median(d)))) if len(d) else float("nan")


def read(path: Path, *, clock: str = "auto", base: str = "ACCE",
         gyro_time_offset_s: float | str = 0.0) -> Recording:
    """Read an IPIN logfile into a :class:`Recording` on the app clock (s).

    ``clock``: ``"sensor"`` maps each sensor's SensorTimestamp onto the app clock by a robust
    linear fit (module docstring); ``"app"`` uses the AppTimestamps as they are; ``"auto"``
    (default) uses the sensor clock when its steps are smoother than the app clock's for the
    base sensor (true for the shared files). ``base``: the sensor whose samples become the
    recording's (``"ACCE"`` default, or ``"GYRO"`` to keep a faster gyroscope's rate).
    ``gyro_time_offset_s``: s by which the gyroscope's stamps are late against the
    accelerometer's; they are moved back by it before the interpolation (with ``base="GYRO"``
    the recording's samples are the moved stamps). ``"auto"`` measures it on the log's initial
    waving (:func:`strapdown.pdr.clock.phone_gyro_offset`; 0 when there is none or the
    estimate is not trusted); the shared logs measure −7…−8 ms (SM-A520F) and −34…−35 ms
    (SM-G930F, the accelerometer late), which did not improve the hand-held bench, hence
    0 (default). ``meta["gyr_time_offset_s"]`` is the shift applied,
    ``meta["gyr_time_offset"]`` how it was found.

    Units as in the file: acc m/s², gyr rad/s, mag µT, pressure mbar = hPa. Ground truth:
    ``truth.checkpoints`` from the POSI lines (on the app clock; ``pos`` east/north m of the
    first POSI point, :func:`lat_lon_to_local_en`; ``floor`` as in the file), and
    ``truth.extra["phone_quat_wxyz"]`` (N, 4) the phone's own orientation, device → ENU
    (Android's rotation vector, ``w = sqrt(1 − x² − y² − z²)``), with
    ``"phone_quat_valid"``. Repairs (RepairWarning) are listed in ``meta["repairs"]``.
    """
    if clock not in ("auto", "sensor", "app"):
        raise ValueError(f"ipin.read: clock must be 'auto', 'sensor' or 'app', not {clock!r}")
    base = base.upper()
    if base not in ("ACCE", "GYRO"):
        raise ValueError(f"ipin.read: base must be 'ACCE' or 'GYRO', not {base!r}")
    path = Path(path)
    name = str(path)
    text, _ = decode_text(read_bytes(path), path)
    lines = text.splitlines()
    info = _header(lines)
    groups: dict[str, list[int]] = {}
    odd: list[int] = []  # neither a reading, a '%' line nor blank: damage (or a cut-off end)
    for i, ln in enumerate(lines):
        if ln[4:5] == ";" and ln[:4].isalnum():
            groups.setdefault(ln[:4], []).append(i)
        elif ln[:1] != "%" and ln.strip():
            odd.append(i)
    last = last_line(lines)
    ends = ends_line(text)
    for tag in ("ACCE", "GYRO"):
        if len(groups.get(tag, ())) < 2:
            raise ReadError(f"no {tag} lines (found {len(groups.get(tag, ()))}); an IPIN logfile "
                            f"needs accelerometer and gyroscope readings ('{tag};AppTimestamp;"
                            f"SensorTimestamp;x;y;z;accuracy')", path=name)
    notes: list[str] = []  # repairs, each also a RepairWarning
    facts: list[str] = []  # observations that changed nothing
    if odd:
        _warn(notes, f"{name}: {len(odd)} lines are neither 'TAG;…' readings nor '%' header "
                     f"lines (first at line {odd[0] + 1}: {shorten(lines[odd[0]])}); ignored")

    def table(tag: str) -> tuple[list[str], np.ndarray, int]:
        nf = _FIELDS[tag]
        tokens, lno, n = split_group(lines, groups[tag], ";", nf, source=name, last=last,
                              text_ends_line=ends)
        notes.extend(n)
        return tokens, lno, nf

    raw: dict[str, dict] = {}
    value_cols = {"ACCE": (3, 4, 5), "GYRO": (3, 4, 5), "MAGN": (3, 4, 5), "PRES": (3,),
                  "AHRS": (6, 7, 8)}
    for tag, cols in value_cols.items():
        if tag not in groups:
            continue
        tokens, lno, nf = table(tag)
        if not tokens:
            continue

        def f(j: int, label: str, tokens=tokens, lno=lno, nf=nf, tag=tag) -> np.ndarray:
            return column_floats(tokens, nf, j, name=f"{tag} {label}", source=name,
                                 line_numbers=lno)

        labels = ("x", "y", "z") if len(cols) == 3 else ("value",)
        vals = np.column_stack([f(j, lab) for j, lab in zip(cols, labels, strict=True)])
        raw[tag] = {"app": f(1, "AppTimestamp"), "sensor": f(2, "SensorTimestamp"),
                    "values": vals, "lines": lno}

    # --- clocks: clean each stream on the clock it will use, then (sensor clock) map the
    # cleaned sensor stamps onto the app clock with the fitted line.
    smooth: dict[str, dict[str, Any]] = {tag: {"app_step_jitter_s": _step_jitter(r["app"]),
                    "sensor_step_jitter_s": _step_jitter(r["sensor"]),
                    "app_step_std_s": _step_std(r["app"]),
                    "sensor_step_std_s": _step_std(r["sensor"])}
              for tag, r in raw.items()}
    use_sensor = clock == "sensor" or (
        clock == "auto"
        and smooth[base]["sensor_step_jitter_s"] < smooth[base]["app_step_jitter_s"])
    streams: dict[str, dict] = {}
    if clock == "auto" and not use_sensor:
        facts.append(f"{name}: {base} SensorTimestamp steps (jitter "
                     f"{smooth[base]['sensor_step_jitter_s']:.3g} s) are not smoother than the "
                     f"app clock's ({smooth[base]['app_step_jitter_s']:.3g} s); app clock used")
    if use_sensor:
        try:
            streams, sensor_notes, fits = _sensor_clock_streams(raw, name, base)
            if clock == "auto" and not fits[base]["resid_std_s"] < SHARED_CLOCK_TOL_S:
                raise ReadError(f"{base} sensor clock does not follow the app clock (fit "
                                f"residual std {fits[base]['resid_std_s']:.3g} s)", path=name)
        except ReadError as e:
            if clock == "sensor":
                raise _with_hint(e, "or read with clock='app'") from e
            # The app clock jitters by several ms: a fallback forced by damage is news.
            _warn(notes, f"{name}: SensorTimestamps not used ({e}); app clock as recorded")
            use_sensor, streams = False, {}
    if use_sensor:
        for msg in sensor_notes:
            _warn(notes, msg)
        for tag, s in streams.items():
            lag = float(np.median(s["app"] - _map(fits[base], s["sensor"])))
            shared = abs(lag) < SHARED_CLOCK_TOL_S
            if not shared:
                facts.append(f"{name}: {tag} SensorTimestamps are {lag:.3g} s off the {base} "
                             f"clock mapping; mapped with their own fit")
            s["t"] = _map(fits[base] if shared else fits[tag], s["sensor"])
            smooth[tag].update({k: fits[tag][k] for k in ("slope", "resid_std_s", "kept")})
            smooth[tag]["median_app_lag_vs_base_fit_s"] = lag
            smooth[tag]["mapping"] = "base sensor's fit (shared clock)" if shared else "own fit"
    else:
        for tag, r in raw.items():
            try:
                t, ch, ok, n = clean_time_series(r["app"], {tag: r["values"]},
                                                 source=f"{name} ({tag})",
                                                 line_numbers=r["lines"])
            except ReadError as e:
                raise _with_hint(e, "or read with clock='sensor'") from e
            notes.extend(n)
            streams[tag] = {"t": t, "v": ch[tag], "ok": ok}
    gyr_shift, gyr_shift_info = _gyro_shift(streams, gyro_time_offset_s, name)
    streams["GYRO"]["t"] = streams["GYRO"]["t"] - gyr_shift
    for s in streams.values():
        s["period"] = float(np.median(np.diff(s["t"]))) if len(s["t"]) > 1 else float("nan")
    clock_meta: dict = {"used": "sensor clock mapped to app clock" if use_sensor else
                        "app clock as recorded", "per_sensor": smooth}

    tb = streams[base]["t"]
    required = [base, "GYRO" if base == "ACCE" else "ACCE"]
    start, stop, s_by, e_by = common_span({k: (streams[k]["t"][0], streams[k]["t"][-1])
                                           for k in required})
    for tag in ("MAGN", "PRES", "AHRS"):
        if tag in streams:
            first, last = streams[tag]["t"][0], streams[tag]["t"][-1]
            if start < first <= start + OPTIONAL_TRIM_MAX_S:
                start, s_by = first, tag
            if stop - OPTIONAL_TRIM_MAX_S <= last < stop:
                stop, e_by = last, tag
    keep = (tb >= start) & (tb <= stop)
    if keep.sum() < 2:
        how = "do not overlap" if start >= stop else "barely overlap"
        raise ReadError(f"the sensors' time spans {how} ({s_by} starts at {start:.6g} s, "
                        f"{e_by} ends at {stop:.6g} s on the app clock)", path=name)
    n_before = int(np.argmax(keep))
    n_after = int(len(keep) - 1 - np.flatnonzero(keep)[-1])
    t = tb[keep]
    valid = streams[base]["ok"][keep].copy()

    def onto(tag: str, quat: bool = False) -> tuple[np.ndarray, np.ndarray]:
        s = streams[tag]
        inside = (t >= s["t"][0]) & (t <= s["t"][-1])
        k = s["v"].shape[1]
        out = np.full((len(t), k), np.nan)
        ok = np.zeros(len(t), dtype=bool)
        if len(s["t"]) >= 2 and inside.any():
            fn = slerp_onto if quat else interpolate_onto
            out[inside], ok[inside] = fn(t[inside], s["t"], s["v"], s["ok"],
                                         GAP_FACTOR * s["period"])
        if not inside.all():
            msg = (f"{name}: {int((~inside).sum())} samples lie outside the {tag} readings "
                   f"({s['t'][0]:.6g}–{s['t'][-1]:.6g} s); {tag} is missing there (NaN)")
            _warn(notes, msg)
        return out, ok

    if base == "ACCE":
        acc = streams["ACCE"]["v"][keep]
        gyr, ok = onto("GYRO")
    else:
        gyr = streams["GYRO"]["v"][keep]
        acc, ok = onto("ACCE")
    valid &= ok
    mag = None
    if "MAGN" in streams:
        mag, ok = onto("MAGN")
        valid &= ok
    pressure = onto("PRES")[0][:, 0] if "PRES" in streams else None
    extra: dict = {}
    if "AHRS" in streams:
        s = streams["AHRS"]
        s["v"] = rotation_vector_quat(s["v"])
        extra["phone_quat_wxyz"], extra["phone_quat_valid"] = onto("AHRS", quat=True)
        extra["phone_quat_note"] = (
            "AHRS Quat(2..4) = Android rotation vector (x, y, z); w = sqrt(1 - x² - y² - z²); "
            "Hamilton, device → ENU (checked: rotates the accelerometer at rest to +z, the "
            "magnetic field to north/down)")
    if int((~valid).sum()):
        facts.append(f"{name}: {int((~valid).sum())} samples marked valid=False (NaN/Inf "
                     f"readings or a gap in a sensor interpolated onto the {base} samples)")

    checkpoints = None
    if "POSI" in groups:
        checkpoints, building = _checkpoints(lines, groups, name, last, notes, facts, t,
                                            ends=ends)
        if building is not None:
            extra["posi_building"] = building
    truth = Truth(checkpoints=checkpoints, extra=extra) if checkpoints or extra else None

    rates = {tag: (1.0 / s["period"] if s["period"] > 0 else float("nan"))
             for tag, s in streams.items()}
    other = {tag: len(ix) for tag, ix in groups.items() if tag not in _FIELDS}
    meta = {
        "format": FORMAT, "phone": info, "clock": clock_meta, "base": base,
        "rates_hz": rates, "repairs": notes, "notes": facts, "other_lines": other,
        "resampling": (f"samples = {base} readings; other sensors linearly interpolated onto "
                       f"them (AHRS quaternion: slerp); no extrapolation"),
        "trim": {"start_s": float(start), "stop_s": float(stop), "start_limited_by": s_by,
                 "stop_limited_by": e_by, "dropped_at_start": n_before,
                 "dropped_at_end": n_after},
        "file_units": {"acc": "m/s^2", "gyr": "rad/s", "mag": "uT", "pressure": "mbar"},
        # Android's calibrated gyroscope stream: the OS removes the offset.
        "gyr_calibrated": True,
        "gyr_time_offset_s": gyr_shift, "gyr_time_offset": gyr_shift_info,
    }
    sensor = " ".join(v for v in (info.get("Manufacturer", ""), info.get("Model", "")) if v)
    return Recording(t=t, gyr=np.ascontiguousarray(gyr), acc=np.ascontiguousarray(acc),
                     mag=mag, pressure=pressure, sensor=sensor, source=name, truth=truth,
                     valid=valid, meta=meta)


def _gyro_shift(streams: dict, option: float | str, name: str) -> tuple[float, dict]:
    """The gyroscope stamp shift (s) that ``read``'s ``gyro_time_offset_s`` asks for."""
    if isinstance(option, str):
        if option != "auto":
            raise ValueError(f"ipin.read: gyro_time_offset_s must be a number of seconds or "
                             f"'auto', not {option!r}")
        from ..pdr.clock import phone_gyro_offset  # only here: io need not load pdr

        a, g = streams["ACCE"], streams["GYRO"]
        ok_a, ok_g = a["ok"], g["ok"]
        shift, info = phone_gyro_offset(a["t"][ok_a], a["v"][ok_a], g["t"][ok_g],
                                        g["v"][ok_g])
        return float(shift), {"requested": "auto", **info}
    try:
        shift = float(option)
    except (TypeError, ValueError):
        shift = math.nan
    if not math.isfinite(shift) or abs(shift) > 1.0:
        raise ValueError(f"ipin.read: gyro_time_offset_s must be a finite number of seconds "
                         f"within ±1 s, got {option!r} ({name})")
    return shift, {"requested": shift, "used": shift != 0.0}


def _with_hint(e: ReadError, hint: str) -> ReadError:
    err = ReadError(f"{e} ({hint})")
    err.path, err.line, err.sample, err.column = e.path, e.line, e.sample, e.column
    return err


def _sensor_clock_streams(raw: dict, name: str, base: str) -> tuple[dict, list[str], dict]:
    """Each sensor cleaned on its SensorTimestamps (warnings held back: the caller may fall
    back to the app clock), with the app stamps of the kept samples and a clock fit each."""
    import warnings

    streams, msgs, fits = {}, [], {}
    for tag, r in raw.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RepairWarning)
            ts, ch, ok, n, kept = clean(r["sensor"], {tag: r["values"]},
                                        source=f"{name} ({tag} SensorTimestamp)",
                                        line_numbers=r["lines"])
        msgs.extend(n)
        app = r["app"][kept]
        fits[tag] = _fit_clock(ts, app)
        streams[tag] = {"sensor": ts, "app": app, "v": ch[tag], "ok": ok}
    for tag, fit in fits.items():
        if not fit["slope"] > 0:
            raise ReadError(f"{tag} SensorTimestamps do not increase with the app clock",
                            path=name)
    return streams, msgs, fits


def _warn(notes: list[str], msg: str) -> None:
    import warnings

    notes.append(msg)
    warnings.warn(msg, RepairWarning, stacklevel=3)


def _checkpoints(lines, groups, name, last, notes, facts,
                 t, *, ends: bool) -> tuple[Checkpoints | None, np.ndarray | None]:
    tokens, lno, n = split_group(lines, groups["POSI"], ";", 7, source=name, last=last,
                              text_ends_line=ends)
    notes.extend(n)
    if not tokens:
        return None, None

    def f(j: int, label: str) -> np.ndarray:
        return column_floats(tokens, 7, j, name=f"POSI {label}", source=name, line_numbers=lno)

    tp, lat, lon, floor, building = (f(1, "Timestamp"), f(3, "Latitude"), f(4, "Longitude"),
                                     f(5, "floor"), f(6, "building"))
    for label, v in (("Timestamp", tp), ("Latitude", lat), ("Longitude", lon),
                     ("floor", floor)):
        bad = ~np.isfinite(v) | ((v != np.round(v)) if label == "floor" else False)
        if np.any(bad):
            i = int(np.argmax(bad))
            want = "an integer floor" if label == "floor" else "a finite number"
            raise ReadError(f"POSI {label} {v[i]!r} is not {want}", path=name,
                            line=int(lno[i]), column=f"POSI {label}")
    if np.any(np.diff(tp) < 0):
        i = int(np.argmax(np.diff(tp) < 0)) + 1
        facts.append(f"{name}: POSI times are not increasing (line {int(lno[i])}); kept in file "
                     f"order")
    outside = (tp < t[0]) | (tp > t[-1])
    if outside.any():
        facts.append(f"{name}: {int(outside.sum())} POSI points lie outside the recording's "
                     f"time span ({t[0]:.6g}–{t[-1]:.6g} s)")
    cp = Checkpoints(t=tp, pos=lat_lon_to_local_en(lat, lon, lat[0], lon[0]), frame="enu-local",
                     floor=floor.astype(np.int64), lat_lon_deg=np.column_stack([lat, lon]),
                     origin_lat_lon_deg=(float(lat[0]), float(lon[0])))
    return cp, building.astype(np.int64)
