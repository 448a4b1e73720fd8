"""The hand-held pipeline (package docstring, steps 1–7) and its per-user step-length
calibration."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import warnings
from typing import Any

import numpy as np

from .. import _core, geomag
from .._rate import StepSpread, in_gap, nearest_index, on_grid, step_spread, uniform_grid
from ..orientation import estimate_orientation
from ..recording import Recording
from ..rotations import quat_rotate
from .floors import _floors, _no_floors
from .hde import _eliminate_drift
from .heading import _heading_offset, _mag_reference, _pointing, _step_headings, _wrap
from .inputs import _check, _fill_rows, _record_date, _rest_bias, _start_from
from .length import _lengths
from .model import G, HandheldResult, PdrSettings, PdrWarning, Start, _warn
from .steps import _shaken, _tumbling, _walking, detect_steps
from .uncertainty import STEP_CV_DEFAULT, heading_prior, position_std


def track_handheld(rec: Recording, start: Start | dict | None = None, *,
                   settings: PdrSettings | None = None, declination_deg: float | None = None,
                   date: _dt.date | float | None = None, orientation: Any = None,
                   **settings_kw: Any) -> HandheldResult:
    """Hand-held pedestrian dead reckoning (:mod:`strapdown.pdr`), from ``start`` on.

    Args:
        rec: the recording (``acc``, ``gyr``; ``mag`` for an absolute heading; ``pressure``
            hPa for floors).
        start: a :class:`Start` (or dict of its fields); None takes the first of
            ``rec.truth.checkpoints`` (position, floor, time, lat/lon) if any, else the
            origin at the first sample.
        settings, settings_kw: :class:`PdrSettings` and individual overrides.
        declination_deg: magnetic declination (east positive); default from the World
            Magnetic Model at the start's lat/lon on ``date`` (default: the file's date).
        date: the walk's date for the declination.
        orientation: (N, 4) sensor → ENU quaternions to use instead of our filter (e.g. the
            phone's own, ``rec.truth.extra["phone_quat_wxyz"]``, for comparison).

    Returns:
        :class:`HandheldResult` on the recording's samples (positions before the start time
        are the start).

    The filters and windows count samples at the median rate; where the local rate strays
    more than :data:`strapdown._rate.RATE_TOL` from it (a phone changing rate, uneven
    steps), the walk is tracked on a uniform grid and read back at the samples (a note says
    so).

    A step calibration the recording carries (``rec.meta["step_calibration"]``, put there by
    ``sd.load(..., calibration=...)`` with a file from ``strapdown calibrate step``) sets
    ``step_scale``, unless ``step_scale=`` is given or ``settings`` has a ``step_scale``
    other than 1 (a note says which was used).
    """
    _check(rec)
    if settings is not None and not isinstance(settings, PdrSettings):
        raise TypeError(f"track_handheld: settings must be PdrSettings, got "
                        f"{type(settings).__name__}")
    names = {f.name for f in dataclasses.fields(PdrSettings)}
    unknown = sorted(set(settings_kw) - names)
    if unknown:
        raise TypeError(f"track_handheld: unknown settings {unknown}; valid: {sorted(names)}")
    s = dataclasses.replace(settings or PdrSettings(), **settings_kw)
    notes: list[str] = []
    s = _calibrated_scale(rec, s, "step_scale" in settings_kw or (
        settings is not None and settings.step_scale != 1.0), notes)
    st = _start_from(rec, start)
    src = rec.source or "recording"
    t = np.ascontiguousarray(rec.t, dtype=np.float64)
    spread = step_spread(t)
    if not spread.regular:
        r = _regridded(rec, spread, st, s, declination_deg, date, orientation)
        return dataclasses.replace(r, notes=[*notes, *r.notes])
    fs = 1.0 / spread.median_s
    gyr = np.asarray(rec.gyr, dtype=np.float64)
    acc = np.asarray(rec.acc, dtype=np.float64)
    if rec.valid is not None and not np.all(rec.valid):
        gyr, acc = gyr.copy(), acc.copy()
        gyr[~rec.valid] = np.nan
        acc[~rec.valid] = np.nan
    gap = ~(np.isfinite(gyr).all(axis=1) & np.isfinite(acc).all(axis=1))
    gyr = _fill_rows(t, gyr, f"{src}: gyr", notes)
    acc = _fill_rows(t, acc, f"{src}: acc", notes)
    t0 = t[0] if st.t is None else float(st.t)
    if t[0] - 1.0 <= t0 < t[0]:
        notes.append(f"start time {t0:.3f} s is {t[0] - t0:.3f} s before the first sample; "
                     "starting at the first sample")
        t0 = t[0]
    if not (t[0] <= t0 <= t[-1]):
        raise ValueError(f"{src}: start time {t0!r} s is outside the recording "
                         f"({t[0]:.3f}–{t[-1]:.3f} s): is it on another clock?")
    i0 = int(np.searchsorted(t, t0))

    n = len(t)
    if orientation is None:
        bias = _rest_bias(t, gyr, acc, fs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            q = estimate_orientation(gyr - bias, acc, None, t=t, method=s.orientation_method,
                                     **s.orientation_settings).quat_wxyz
    else:
        q = np.asarray(orientation, dtype=np.float64)
        if q.shape != (n, 4):
            raise ValueError(f"{src}: orientation has shape {q.shape}, expected ({n}, 4)")
        bad = ~np.isfinite(q).all(axis=1)
        if bad.all():
            raise ValueError(f"{src}: orientation has no finite sample")
        if bad.any():
            _warn(notes, f"{src}: orientation: {int(bad.sum())} non-finite samples (first at "
                         f"sample {int(np.argmax(bad))}) interpolated over")
            q = _fill_rows(t, q, "orientation", [])
            q = q / np.linalg.norm(q, axis=1, keepdims=True)
    acc_n = quat_rotate(q, acc)
    vert = np.asarray(_core.pdr_lowpass(np.ascontiguousarray(acc_n[:, 2] - G), fs,
                                        s.lowpass_hz))
    rot = np.asarray(_core.pdr_lowpass(np.ascontiguousarray(np.linalg.norm(gyr, axis=1)), fs,
                                       2.0))
    # Only a tumbling or shaken phone is waved: a fast rotation about one axis while the phone
    # mostly bounces up and down is the hand swinging with the gait (or a turn), and its
    # steps count.
    lin = acc_n - np.array([0.0, 0.0, G])
    waved = _tumbling(gyr, fs, s.swing_axis_frac) | _shaken(lin, fs, s.swing_max_hv)
    rot = np.where(waved, rot, 0.0)
    vert_masked = vert.copy()
    vert_masked[gap] = np.nan
    steps = detect_steps(t, vert_masked, rot, s)
    steps = steps[steps > i0]

    fwd = _pointing(q, s.pointing)

    # Absolute reference: declination + magnetometer over the walk (or a given heading).
    lat_lon = st.lat_lon_deg
    expect = None
    when = date if date is not None else _record_date(rec)
    decl_known = declination_deg is not None  # else the heading's north is magnetic
    if declination_deg is None:
        if lat_lon is not None and when is not None:
            try:
                expect = geomag.magnetic_field(lat_lon[0], lat_lon[1], when)
                declination_deg = expect.declination_deg
                decl_known = True
            except ValueError as e:
                _warn(notes, f"{src}: declination unknown ({e}); using 0°")
                declination_deg = 0.0
        else:
            declination_deg = 0.0
            notes.append("declination 0°: no start latitude/longitude or date (for true "
                         "north give declination_deg=, on the command line --declination DEG "
                         "or --start-latlon LAT LON)")
    decl = math.radians(declination_deg)
    walking = _walking(t, steps, s.max_interval)
    drift_fitted = mag_trusted = False
    mag_drift = 0.0
    mf = None  # the magnetometer's fit, when its reference is used (for pos_std)
    # HDE's own drift search: free over ±max_hde_drift_deg_s unless a trusted magnetometer
    # has measured the drift (then only within its uncertainty).
    hde_drift_lim = math.radians(s.max_hde_drift_deg_s)
    if st.heading_deg is not None:
        ref = np.full(n, math.radians(st.heading_deg) - fwd[i0])
    elif rec.mag is not None:
        mag = np.asarray(rec.mag, dtype=np.float64)
        use = np.all(np.isfinite(mag), axis=1) & ~gap
        use[:i0] = False
        if s.mag_while_walking and walking[use].sum() > 5 * fs:
            # A spatial average: standing still at one disturbed spot must not outweigh the
            # rest of the building.
            use &= walking
        span = float(np.ptp(t[use])) if use.any() else 0.0
        drift_fitted = s.mag_drift_fit and span >= s.min_drift_fit_s
        mf = _mag_reference(t, q, np.nan_to_num(mag), use, expect, drift_fitted, s,
                            fit_if_trusted=s.mag_trust and s.mag_drift_fit)
        ref = mf.ref
        mag_trusted = bool(s.mag_trust and mf.trusted)
        if s.mag_trust:
            notes.append(f"magnetometer {'trusted' if mf.trusted else 'not trusted'} for "
                         f"heading: {mf.scatter_deg:.1f}° robust SD about the gyro's heading "
                         f"(limit {s.mag_trust_deg:g}°), strength "
                         + (f"{mf.norm_ratio:.0%} of the model's" if math.isfinite(
                             mf.norm_ratio) else "without a model"))
        drift_fitted = drift_fitted or (mag_trusted and s.mag_drift_fit)
        if drift_fitted:
            mag_drift = mf.drift
        if mf.drift and drift_fitted:
            notes.append(f"gyro yaw drift {-math.degrees(mf.drift):+.3f}°/s "
                         f"(±{math.degrees(mf.drift_sigma):.3f}) removed (magnetometer over "
                         "the walk)")
        if not np.isfinite(ref).all():
            _warn(notes, f"{src}: {mf.why}; heading is relative to the start (0 = east)")
            ref = np.full(n, -fwd[i0])
            drift_fitted = mag_trusted = False
            mag_drift = 0.0
            mf = None
        else:
            if mag_trusted:
                hde_drift_lim = s.hde_trust_sigmas * mf.drift_sigma
            # Magnetic north lies at 90° − D counter-clockwise from east, whether or not the
            # magnetometer is trusted (it was applied only to an untrusted one before).
            ref -= decl
    else:
        _warn(notes, f"{src}: no magnetometer; heading is relative to the start (0 = east)")
        ref = np.full(n, -fwd[i0])
    psi = fwd + ref

    lin_h = acc_n[:, :2].copy()
    offset = 0.0
    if s.use_heading_offset:
        lin_h_lp = np.column_stack([np.asarray(_core.pdr_lowpass(
            np.ascontiguousarray(lin_h[:, k]), fs, s.lowpass_hz)) for k in range(2)])
        offset = _heading_offset(lin_h_lp, fwd, walking)
        # Gait sway biases the principal axis by up to ~15° (measured on the shared phone
        # walks); an offset that small is taken as the phone pointing where the person walks.
        if abs(offset) < math.radians(s.min_offset_deg):
            offset = 0.0
    psi = psi + offset

    # Floors and stairs.
    if rec.pressure is None or not np.isfinite(rec.pressure).any():
        _warn(notes, f"{src}: no barometer; floor stays 0 and no step is taken for stairs")
        fl = _no_floors(n)
    else:
        fl = _floors(t, rec.pressure, steps, i0, s, src, notes)
    height, floor, rate, fh, changes = fl.height, fl.floor, fl.rate, fl.floor_height, fl.changes

    # Step lengths and headings.
    ns = len(steps)
    stairs = np.abs(rate[steps]) > s.stairs_rate if ns else np.zeros(0, dtype=bool)
    L = _lengths(t, steps, stairs, vert, fs, s)
    H = _step_headings(psi, steps, i0, int(s.max_interval * fs))
    H, dom, hde_drift, snapped = _eliminate_drift(H, t[steps], drift_fitted, hde_drift_lim, s,
                                                  notes)
    prior = heading_prior(
        start_heading_std_deg=st.heading_std_deg if st.heading_deg is not None else None,
        mag_fit=mf, mag_used=mf is not None, mag_trusted=mag_trusted, t0=float(t[i0]),
        drift_prior_deg_s=s.drift_prior_deg_s, declination_used=decl_known)
    pos_std = position_std(t, i0, steps, L, H, snapped, prior,
                           has_height=rec.pressure is not None and fh is not None,
                           step_cv=s.gait_cv if s.gait_cv is not None else STEP_CV_DEFAULT,
                           axis_sd=math.radians(s.snap_tol_deg) / math.sqrt(3.0))

    # Positions at the samples: linear between step times, the start before the first step.
    p0 = np.zeros(2)
    p0[:] = np.asarray(st.pos, dtype=np.float64)[:2]
    xy = np.vstack([p0, p0 + np.cumsum(np.column_stack([L * np.cos(H), L * np.sin(H)]),
                                       axis=0)])
    ts = np.concatenate([[t[i0]], t[steps]])
    pos = np.column_stack([np.interp(t, ts, xy[:, 0]), np.interp(t, ts, xy[:, 1]), height])
    heading = np.interp(t, ts[1:], np.unwrap(H)) if ns else np.full(n, psi[i0])
    return HandheldResult(
        t=t, pos=pos, floor=floor, heading=_wrap(heading), height=height, steps_index=steps,
        steps_t=t[steps], steps_length=L, steps_heading=H, steps_stairs=stairs, start=st,
        declination_deg=float(declination_deg), heading_offset_deg=math.degrees(offset),
        dominant_deg=math.degrees(dom) if math.isfinite(dom) else float("nan"),
        floor_height=fh, floor_changes=changes, notes=notes, quat_wxyz=q,
        mag_trusted=mag_trusted, mag_drift_deg_s=-math.degrees(mag_drift),
        hde_drift_deg_s=math.degrees(hde_drift), pos_std=pos_std, steps_snapped=snapped,
        heading_prior=prior)


def _regridded(rec: Recording, spread: StepSpread, st: Start, s: PdrSettings,
               declination_deg: float | None, date, orientation) -> HandheldResult:
    """:func:`track_handheld` of a recording whose sample period varies more than its
    fixed-rate filters and windows tolerate: run on a uniform grid, read back at ``rec.t``."""
    t = np.asarray(rec.t, dtype=np.float64)
    tg = uniform_grid(t, spread)
    valid = ~in_gap(t, tg, spread)  # grid points in a gap are not data: flagged, as NaN is
    if rec.valid is not None:
        valid &= np.asarray(rec.valid, bool)[nearest_index(t, tg)]
    q = on_grid(t, tg, orientation)
    if q is not None:
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
    # ``s`` already holds the recording's step calibration, if it was to be used.
    meta = {k: v for k, v in rec.meta.items() if k != "step_calibration"}
    grid = Recording(t=tg, gyr=on_grid(t, tg, rec.gyr), acc=on_grid(t, tg, rec.acc),
                     mag=on_grid(t, tg, rec.mag), pressure=on_grid(t, tg, rec.pressure),
                     sensor=rec.sensor, source=rec.source, valid=valid, meta=meta)
    when = date if date is not None else _record_date(rec)
    r = track_handheld(grid, st, settings=s, declination_deg=declination_deg, date=when,
                       orientation=q)
    assert r.quat_wxyz is not None and r.pos_std is not None  # track_handheld fills both
    idx = nearest_index(t, r.steps_t)  # each step at the recording's sample nearest to it
    back = nearest_index(tg, t)
    quat = on_grid(tg, t, r.quat_wxyz)
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    note = (f"{rec.source or 'recording'}: {spread.describe()}: tracked on a uniform "
            f"{1 / (tg[1] - tg[0]):.4g} Hz grid and read back at the recording's samples")
    return dataclasses.replace(
        r, t=t, pos=on_grid(tg, t, r.pos), floor=r.floor[back],
        heading=_wrap(np.interp(t, tg, np.unwrap(r.heading))),
        height=np.interp(t, tg, r.height), steps_index=idx, steps_t=t[idx], quat_wxyz=quat,
        pos_std=r.pos_std[np.clip(np.searchsorted(tg, t, side="right") - 1, 0, len(tg) - 1)],
        notes=[note, *r.notes])


def _calibrated_scale(rec: Recording, s: PdrSettings, given: bool,
                      notes: list[str]) -> PdrSettings:
    """``s`` with the step calibration ``rec`` carries (``rec.meta["step_calibration"]``)
    unless the caller ``given`` its own ``step_scale``; a note says what was used."""
    cal = rec.meta.get("step_calibration") if isinstance(rec.meta, dict) else None
    if cal is None:
        return s
    src = rec.source or "recording"
    scale = cal.get("step_scale") if isinstance(cal, dict) else None
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ValueError(f"{src}: meta['step_calibration'] must be a dict with a positive "
                         f"'step_scale', got {cal!r}")
    walk = f" from {cal['walk']}" if cal.get("walk") else ""
    if given:
        if s.step_scale != scale:
            notes.append(f"step_scale {s.step_scale:.4g} as given; the recording's step "
                         f"calibration ({scale:.4g}{walk}) not used")
        return s
    model = cal.get("step_model")
    if model is not None and model != s.step_model:
        _warn(notes, f"{src}: the step calibration{walk} is for step_model {model!r}, this "
                     f"run uses {s.step_model!r}: its scale {scale:.4g} corrects the other "
                     "model's lengths; calibrate again with this model")
    notes.append(f"step length scaled by {scale:.4g} (step calibration{walk})")
    return dataclasses.replace(s, step_scale=float(scale))


def handheld_trajectory(rec: Recording, start: Start | dict | None = None, *,
                        settings: PdrSettings | None = None, **kw: Any):
    """:func:`track_handheld` as a :class:`~strapdown.trajectory.Trajectory` (``mode=
    "handheld"``, with ``floor``; velocity from the positions; ``meta["handheld"]`` the full
    :class:`HandheldResult`). This is what ``sd.track(rec, mode="handheld")`` returns."""
    from ..trajectory import Trajectory

    r = track_handheld(rec, start, settings=settings, **kw)
    assert r.quat_wxyz is not None  # track_handheld always fills it
    vel = np.gradient(r.pos, r.t, axis=0)
    return Trajectory(t=r.t, pos=r.pos, vel=vel, quat_wxyz=r.quat_wxyz, mode="handheld",
                      source=rec.source, meta={"handheld": r, "notes": r.notes},
                      floor=r.floor, pos_std=r.pos_std)


def calibrate_step_length(rec: Recording, distance_m: float,
                          settings: PdrSettings | None = None) -> PdrSettings:
    """Settings whose ``step_scale`` makes the walk ``rec`` come out ``distance_m`` m long
    (a per-user calibration from a walk of known length; every stair step counts as
    ``stairs_step_m``)."""
    s = settings or PdrSettings()
    scale, _ = _calibration_walk(rec, distance_m, s)
    return dataclasses.replace(s, step_scale=scale)


def _calibration_walk(rec: Recording, distance_m: float, s: PdrSettings
                      ) -> tuple[float, HandheldResult]:
    """:func:`calibrate_step_length`'s scale and the walk tracked with scale 1 (its steps
    and the model's lengths, for ``strapdown calibrate step`` to report)."""
    if not (math.isfinite(distance_m) and distance_m > 0):
        raise ValueError(f"distance_m must be positive m, got {distance_m!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdrWarning)
        # step_scale as a keyword: a step calibration the recording carries must not apply
        r = track_handheld(rec, start=Start(), settings=s, step_scale=1.0)
    flat = float(r.steps_length[~r.steps_stairs].sum())
    stairs = float(r.steps_length[r.steps_stairs].sum())
    if flat <= 0:
        raise ValueError(f"{rec.source or 'recording'}: no walking steps found to calibrate on")
    return max(distance_m - stairs, 0.1) / flat, r
