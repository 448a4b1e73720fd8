"""Preparing a recording for hand-held navigation: checks, gap filling, the gyroscope's rest
bias, the start and the walk's date."""

from __future__ import annotations

import datetime as _dt
import re

import numpy as np

from ..recording import Recording
from .model import Start, _warn


def _check(rec: Recording) -> None:
    if not isinstance(rec, Recording):
        raise TypeError(f"track_handheld needs a Recording, got {type(rec).__name__}")
    src = rec.source or "recording"
    t = np.asarray(rec.t, dtype=np.float64)
    if len(t) < 10:
        raise ValueError(f"{src}: {len(t)} samples, need at least 10 for step detection")
    if not np.isfinite(t).all():
        i = int(np.argmax(~np.isfinite(t)))
        raise ValueError(f"{src}: time stamp {i} is {float(t[i])!r}, expected finite seconds")
    d = np.diff(t)
    if (d <= 0).any():
        i = int(np.argmax(d <= 0)) + 1
        raise ValueError(f"{src}: time stamp {i} ({float(t[i])!r} s, after "
                         f"{float(t[i - 1])!r} s) does not increase")


def _fill_rows(t: np.ndarray, a: np.ndarray, name: str, notes: list[str]) -> np.ndarray:
    bad = ~np.isfinite(a).all(axis=1)
    if not bad.any():
        return a
    if bad.all():
        raise ValueError(f"{name} has no finite sample")
    _warn(notes, f"{name}: {int(bad.sum())} non-finite samples (first at sample "
                 f"{int(np.argmax(bad))}, t={t[int(np.argmax(bad))]:.3f} s) interpolated "
                 "over; no step is counted inside such a gap")
    out = a.copy()
    for k in range(a.shape[1]):
        out[bad, k] = np.interp(t[bad], t[~bad], a[~bad, k])
    return out


def _rest_bias(t: np.ndarray, gyr: np.ndarray, acc: np.ndarray, fs: float) -> np.ndarray:
    w = max(int(fs), 3)
    kern = np.ones(w) / w
    an = np.linalg.norm(acc, axis=1)
    m = np.convolve(an, kern, "same")
    var = np.convolve(an * an, kern, "same") - m * m
    gn = np.convolve(np.linalg.norm(gyr, axis=1), kern, "same")
    rest = (var < 0.1**2) & (gn < 0.1)
    if rest.sum() < 2 * fs:
        return np.zeros(3)
    return np.median(gyr[rest], axis=0)


def _record_date(rec: Recording) -> _dt.datetime | None:
    phone = rec.meta.get("phone", {}) if isinstance(rec.meta, dict) else {}
    text = phone.get("Date of creation") if isinstance(phone, dict) else None
    if text:
        m = re.search(r"(\w{3}) (\d{1,2}) [\d:]+ \S+ (\d{4})", text)
        if m:
            try:
                return _dt.datetime.strptime(f"{m[1]} {m[2]} {m[3]}", "%b %d %Y")
            except ValueError:
                pass
    if len(rec.t) and 1.0e9 < rec.t[0] < 4.0e9:  # Unix seconds (Microsoft traces)
        return _dt.datetime.fromtimestamp(float(rec.t[0]), _dt.UTC)
    # Phone apps: the clock starts at 0 but the reader keeps the Unix start (Sensor Logger's
    # t0_ns, phyphox's start_unix_s), which is all the declination needs.
    meta = rec.meta if isinstance(rec.meta, dict) else {}
    clock = meta.get("time")
    clock = clock if isinstance(clock, dict) else {}
    for unix_s in (clock.get("start_unix_s"),
                   meta["t0_ns"] / 1e9 if isinstance(meta.get("t0_ns"), int) else None):
        if isinstance(unix_s, (int, float)) and 1.0e9 < unix_s < 4.0e9:
            return _dt.datetime.fromtimestamp(float(unix_s), _dt.UTC)
    return None


def _start_from(rec: Recording, start: Start | dict | None) -> Start:
    if isinstance(start, Start):
        return start
    if isinstance(start, dict):
        return Start(**start)
    if start is not None:
        raise TypeError(f"start must be a Start, a dict or None, got {type(start).__name__}")
    cp = rec.truth.checkpoints if rec.truth is not None else None
    if cp is None or len(cp) == 0:
        return Start()
    ll = (None if cp.lat_lon_deg is None
          else (float(cp.lat_lon_deg[0][0]), float(cp.lat_lon_deg[0][1])))
    fl = 0 if cp.floor is None else int(cp.floor[0])
    return Start(pos=np.asarray(cp.pos[0], dtype=np.float64)[:2], floor=fl, t=float(cp.t[0]),
                 lat_lon_deg=ll)
