"""What a recording holds, in numbers a user checks before trusting it: the time base (rate,
jitter, gaps), each sensor's level against what physics expects at the Earth's surface, the
samples marked invalid, what the reader repaired, and the ground truth it carries.

:func:`summarize` returns plain JSON-ready values (SI units in the key names);
``strapdown info`` prints them.
"""

from __future__ import annotations

import datetime as _dt
import math
from typing import Any

import numpy as np

from .io._clean import GAP_FACTOR
from .recording import Recording

__all__ = ["summarize"]

#: Standard gravity, m/s²: the accelerometer norm a still sensor reads (±0.5 % with latitude).
G0 = 9.80665
#: The geomagnetic field's strength at the surface spans about 22–67 µT (World Magnetic Model).
EARTH_FIELD_UT = (22.0, 67.0)


def _num(x: float) -> float | None:
    """JSON has no NaN: a value that could not be computed is None."""
    return float(x) if math.isfinite(x) else None


def _time_base(t: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {"samples": int(len(t)),
                           "duration_s": _num(float(t[-1] - t[0])) if len(t) else 0.0}
    if len(t) < 2:
        return out
    dt = np.diff(t)
    med = float(np.median(dt))
    gap = dt > GAP_FACTOR * med
    out.update({
        "rate_hz": _num(1.0 / med) if med > 0 else None,
        "interval_median_s": med,
        "interval_min_s": float(dt.min()),
        "interval_max_s": float(dt.max()),
        # the spread of regular intervals, gaps aside: a logger's clock jitter
        "interval_jitter_s": float(np.std(dt[~gap])) if (~gap).any() else 0.0,
        "gaps": int(np.count_nonzero(gap)),
    })
    if gap.any():
        k = int(np.argmax(np.where(gap, dt, -np.inf)))
        out["largest_gap_s"] = float(dt[k])
        out["largest_gap_at_s"] = float(t[k] - t[0])
    return out


def _norms(a: np.ndarray, ok: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)[ok]
    n = np.linalg.norm(a, axis=1)
    return n[np.isfinite(n)]


def _file_units(meta: dict) -> dict[str, str]:
    """The file's unit per channel kind: readers key ``file_units`` by kind (``"acc"``) or,
    for CSV headers, by column (``"acc_x"``); columns of one kind in different units are
    listed together."""
    raw = meta.get("file_units")
    if not isinstance(raw, dict):
        return {}
    out: dict[str, str] = {}
    for kind in ("acc", "gyr", "mag", "pressure"):
        if kind in raw:
            out[kind] = str(raw[kind])
            continue
        found = sorted({str(u) for k, u in raw.items() if str(k).startswith(kind + "_")})
        if found:
            out[kind] = "/".join(found)
    return out


def _sensor(rec: Recording, ok: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {}
    units = _file_units(rec.meta)
    na = _norms(rec.acc, ok)
    if len(na):
        med = float(np.median(na))
        out["acc"] = {"norm_median_m_s2": med, "norm_max_m_s2": float(na.max()),
                      "median_over_g": med / G0, "file_unit": units.get("acc")}
    ng = _norms(rec.gyr, ok)
    if len(ng):
        out["gyr"] = {"norm_median_deg_s": math.degrees(float(np.median(ng))),
                      "norm_max_deg_s": math.degrees(float(ng.max())),
                      "file_unit": units.get("gyr")}
    if rec.mag is not None:
        nm = _norms(rec.mag, ok)
        if len(nm):
            lo, hi = np.percentile(nm, [5, 95])
            # Xsens' arbitrary units stay so unless the reader converted them (mag_field_ut)
            au = units.get("mag") == "a.u." and rec.meta.get("mag_field_ut") is None
            out["mag"] = {("norm_median_au" if au else "norm_median_ut"): float(np.median(nm)),
                          ("norm_p5_p95_au" if au else "norm_p5_p95_ut"): [float(lo), float(hi)],
                          "file_unit": units.get("mag")}
    if rec.pressure is not None:
        p = np.asarray(rec.pressure, dtype=float)
        p = p[np.isfinite(p)]
        if len(p):
            out["pressure"] = {"median_hpa": float(np.median(p)), "min_hpa": float(p.min()),
                               "max_hpa": float(p.max()), "file_unit": units.get("pressure")}
    return out


def _rests(rec: Recording, ok: np.ndarray, rate: float) -> dict[str, Any] | None:
    """Where the sensor lies still (≥ 1 s, the gyroscope calibration's detector and caps):
    an early rest is what the foot INS and the filters take the gyro offset from."""
    from .calibration._common import static_intervals
    from .calibration.gyro import ACC_REST_MAX, GYR_REST_MAX

    if not (math.isfinite(rate) and rate > 0) or len(rec) < 2:
        return None
    gyr = np.where(ok[:, None], np.asarray(rec.gyr, dtype=float), np.nan)
    acc = np.where(ok[:, None], np.asarray(rec.acc, dtype=float), np.nan)
    iv = static_intervals(gyr, rate, other=acc, x_max=GYR_REST_MAX, other_max=ACC_REST_MAX)
    t = np.asarray(rec.t, dtype=float)
    out: dict[str, Any] = {"count": len(iv),
                           "total_s": float(sum(t[b - 1] - t[a] for a, b in iv))}
    if iv:
        a, b = iv[0]
        # (the detector's centred window loses half a window, 0.25 s, at each end)
        out["first_s"] = [float(t[a] - t[0]), float(t[b - 1] - t[0])]
    return out


def _checks(s: dict[str, Any]) -> list[str]:
    """Plain-language doubts about the levels (nothing is changed)."""
    out = []
    acc = s.get("acc")
    if acc and not 0.8 < acc["median_over_g"] < 1.25:
        out.append(f"the accelerometer's median norm is {acc['norm_median_m_s2']:.3g} m/s² "
                   f"({acc['median_over_g']:.3g} g), far from 1 g for a hand-held or worn "
                   f"sensor: wrong units (g vs m/s²), gravity removed, or a vehicle")
    mag = s.get("mag")
    if mag and "norm_median_ut" in mag:
        lo, hi = EARTH_FIELD_UT
        m = mag["norm_median_ut"]
        if not lo / 2 < m < hi * 2:
            out.append(f"the magnetometer's median norm is {m:.3g} µT, outside "
                       f"{lo / 2:.0f}–{hi * 2:.0f} µT around the Earth's {lo:.0f}–{hi:.0f}: "
                       f"wrong units (gauss = 100 µT) or an uncalibrated hard iron")
    return out


def _truth(rec: Recording) -> dict[str, Any] | None:
    tr = rec.truth
    if tr is None:
        return None
    out: dict[str, Any] = {}
    if tr.quat_wxyz is not None:
        v = tr.quat_valid if tr.quat_valid is not None else np.ones(len(tr.quat_wxyz), bool)
        out["orientation"] = {"samples_valid": int(np.count_nonzero(v)),
                              "heading_known": bool(tr.heading_known)}
    if tr.pos is not None:
        v = tr.pos_valid if tr.pos_valid is not None else np.isfinite(tr.pos).all(axis=1)
        p = np.asarray(tr.pos, dtype=float)[v]
        step = np.linalg.norm(np.diff(p, axis=0), axis=1) if len(p) > 1 else np.zeros(0)
        out["positions"] = {"samples_valid": int(np.count_nonzero(v)), "frame": tr.pos_frame,
                            "path_length_m": float(step.sum())}
    if tr.checkpoints is not None:
        cp = tr.checkpoints
        item: dict[str, Any] = {"count": len(cp), "frame": cp.frame}
        if len(cp) > 1:
            xy = np.asarray(cp.pos, dtype=float)[:, :2]
            item["polyline_m"] = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())
        if cp.floor is not None and len(cp.floor):
            item["floors"] = sorted({int(f) for f in np.asarray(cp.floor)})
        out["checkpoints"] = item
    if tr.movement is not None:
        out["movement_samples"] = int(np.count_nonzero(tr.movement))
    if tr.extra:
        out["extra"] = sorted(tr.extra)
    return out


def summarize(rec: Recording) -> dict[str, Any]:
    """What ``rec`` holds, as JSON-ready values.

    Keys: ``format``, ``kind`` (``"trajectory"`` for pose files), ``sensor``, ``channels``,
    ``time`` (``samples``, ``duration_s``, ``rate_hz`` = 1/median interval, interval
    min/max/jitter s, ``gaps``: intervals over :data:`~strapdown.io._clean.GAP_FACTOR` × the
    median, the largest and where, s from the start), ``start_utc`` (ISO 8601, when the file
    dates itself), ``invalid_samples``, per sensor levels (``acc`` norm median/max m/s² and
    over g, ``gyr`` norm median/max °/s, ``mag`` norm median and 5–95 % µT — or a.u. for
    files in arbitrary units — ``pressure`` hPa; each with the file's own unit), ``checks``
    (doubts about those levels, in words), ``rests`` (still stretches of ≥ 1 s: count,
    total s, the first's start and end in s from the first sample), ``repairs`` (the
    reader's notes), ``truth`` (what reference it carries, or None), ``gyr_calibrated`` when
    the reader knows it.
    """
    from .pdr.inputs import _record_date

    meta = rec.meta if isinstance(rec.meta, dict) else {}
    trajectory = meta.get("kind") == "trajectory"
    n = len(rec)
    ok = (np.asarray(rec.valid, dtype=bool) if rec.valid is not None
          else np.ones(n, dtype=bool))
    channels = [] if trajectory else ["gyroscope", "accelerometer"]
    if rec.mag is not None:
        channels.append("magnetometer")
    if rec.pressure is not None:
        channels.append("barometer")
    out: dict[str, Any] = {
        "file": rec.source, "format": meta.get("format"), "sensor": rec.sensor or None,
        "kind": "trajectory" if trajectory else "recording", "channels": channels,
        "time": _time_base(np.asarray(rec.t, dtype=float)),
    }
    when = _record_date(rec)
    if when is not None:
        # a file dated by its day only (a phone's "Date of creation") gives no time of day
        day_only = when.tzinfo is None and when.time() == _dt.time()
        out["start_utc"] = when.date().isoformat() if day_only else when.isoformat()
    if not trajectory:
        out["invalid_samples"] = int(n - np.count_nonzero(ok))
        levels = _sensor(rec, ok)
        out.update(levels)
        rate = out["time"].get("rate_hz") or float("nan")
        out["rests"] = _rests(rec, ok, rate)
        out["checks"] = _checks(levels)
    if "gyr_calibrated" in meta:
        out["gyr_calibrated"] = bool(meta["gyr_calibrated"])
    out["repairs"] = [str(r) for r in meta.get("repairs", [])]
    out["truth"] = _truth(rec)
    return out
