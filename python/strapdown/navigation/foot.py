"""Navigation: ``track(rec, mode=...)`` turns a :class:`~strapdown.Recording` into a
:class:`~strapdown.trajectory.Trajectory` (positions m ENU from the start, velocity m/s,
orientation sensor → ENU).

Modes:

- ``"strapdown"`` — the report's method (seed eq 3.1–3.5, fig 3.5–3.6): orientation from a
  fusion filter (:func:`~strapdown.estimate_orientation`), gravity removed in the sensor frame
  (eq 3.1/3.23), the centripetal term ``ω × v`` removed with the fed-back velocity (eq 3.2/3.3),
  velocity and position by eq 3.4/3.5. Nothing bounds its error: with a foot's 0.1 m/s² of
  tilt-induced error, position is off by metres within seconds. Kept as the reference it is;
  every sample carries ``FLAG_UNAIDED``.
- ``"foot"`` — the zero-velocity-aided 15-state error-state Kalman filter for a
  foot-mounted IMU (``strapdown_core::nav::eskf``): ZUPT and ZARU at every sample the
  detector calls still, accelerometer and gyroscope biases estimated, optional magnetometer
  heading aid with disturbance rejection (``use_mag=True``, 9-DoF only) and heuristic drift
  elimination (HDE, on by default: on a walk whose straight strides run along four directions
  90° apart, each straight stride's heading near a building axis is a soft heading
  measurement; see :func:`rectilinear_strides`).
  Where the gyroscope sits at its measuring range (:func:`gyro_ranges`), the attitude is
  widened by ``gyr_clip_sigma`` per clipped sample, so the next stance levels it.
  Offline by default (``smooth=True``): each stance's position corrections are spread back
  over the swing before it (:func:`smooth_swings`); ``smooth=False`` returns the causal
  filter's path (also kept in ``meta["pos_causal"]``).

Initialisation (foot): the first zero-velocity run (up to ``init_rest_s``) gives the tilt (yaw
0, or magnetic heading with ``use_mag``), gravity's magnitude and, with ``gyr_bias="rest"``,
the gyroscope bias (seed eq 3.25; by default the bias starts at 0 and ZARU estimates it: a
foot's "rest" at the start is often not still enough to beat a factory calibration, e.g. on
PyShoe's trials the rest median costs 0.01 m of ARMSE). A recording that does not start at
rest is still tracked from its first samples, with a warning and ``FLAG_NO_REST`` on the
samples before the first zero-velocity update.

Bad input: samples with NaN/Inf or ``valid == False`` are held (last good sample) and flagged;
a time gap longer than ``max_gap_s`` is not integrated across (``FLAG_GAP`` until the next
zero-velocity update); both with a warning saying how many samples.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any

import numpy as np

from .. import _core
from ..recording import Recording
from ..rotations import euler_to_quat, quat_rotate
from ..trajectory import FLAG_NO_REST, FLAG_UNAIDED, Trajectory
from .detector import _drop_extra_stances, _zv_flags
from .inputs import _CLIP_FRACTION, _clean_inputs, _hold, _median_dt, gyro_ranges
from .settings import (
    G0,
    MODES,
    DetectorSettings,
    FootSettings,
    NavigationWarning,
    StrapdownSettings,
)


def _samples_within(t: np.ndarray, start: int, seconds: float, stop: int | None = None) -> int:
    """How many samples from ``start`` (up to ``stop``) lie in the first ``seconds`` s, each
    judged at the middle of its interval to the next sample: ``round(seconds / dt)`` on a
    uniform clock, and the right count where the rate changes."""
    stop = len(t) if stop is None else stop
    if stop <= start:
        return 0
    ends = np.r_[t[start + 1:stop + 1], 2 * t[-1] - t[-2]][: stop - start]
    step = ends - t[start:stop]
    # A hundredth of a step keeps exact multiples of the step off the boundary, so rounding
    # in the time stamps cannot flip a sample in or out.
    inside = 0.5 * (t[start:stop] + ends) - t[start] < seconds - 0.01 * step
    out = np.flatnonzero(~inside)
    return int(out[0]) if len(out) else stop - start


def _initial_rest(t, acc, gyr, zv, max_s) -> slice | None:
    """The leading samples of the first zero-velocity run, capped at ``max_s`` seconds, if it
    starts within the first 0.1 s (else the recording does not start at rest). Durations are
    measured on ``t`` (s), so they hold on any clock."""
    idx = np.flatnonzero(zv)
    if len(idx) == 0 or t[idx[0]] - t[0] > 0.1:
        return None
    start = idx[0]
    stop = start
    while stop < len(zv) and zv[stop]:
        stop += 1
    run_s = (t[stop] if stop < len(t) else 2 * t[-1] - t[-2]) - t[start]
    # The end of a rest blends into the first step; the first half of it is still.
    n = min(_samples_within(t, start, 0.5 * run_s, stop), _samples_within(t, start, max_s))
    stop = start + max(1, n)
    ok = np.isfinite(acc[start:stop]).all(1) & np.isfinite(gyr[start:stop]).all(1)
    if stop - start < max(3, _samples_within(t, start, 0.05)) or not ok.any():
        return None
    return slice(start, stop)


def _tilt_quat(acc_mean: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    ax, ay, az = acc_mean
    roll = math.atan2(ay, az)
    pitch = math.atan2(-ax, math.hypot(ay, az))
    return euler_to_quat(np.array([roll, pitch, yaw]))


def _zupt_sigma(stat: np.ndarray, zv: np.ndarray, s: FootSettings,
                det: DetectorSettings) -> np.ndarray:
    """Per-sample ZUPT noise, m/s (NaN where no update). With ``zupt_soft`` > 0 a sample whose
    statistic exceeds ``gamma_lo`` (a less certain stance: running, a rolling foot) gets its
    variance scaled by ``(T / gamma_lo) ** zupt_soft``, so doubtful stances pull less."""
    sigma = np.full(len(zv), np.nan)
    base = np.full(len(zv), s.zupt_sigma)
    if s.zupt_soft > 0:
        ratio = np.maximum(stat / det.gamma_lo, 1.0)
        base = s.zupt_sigma * ratio ** (0.5 * s.zupt_soft)
    sigma[zv] = base[zv]
    return sigma


def _track_foot(rec: Recording, s: FootSettings) -> Trajectory:
    src = rec.source or "recording"
    t, dt, gyr, acc, mag, held = _clean_inputs(rec)
    dt_med = _median_dt(dt)
    det = s.detector
    lever = _lever(s.lever_arm_m)
    if s.fixes is not None:
        _fix_lever(s)  # a bad lever (or gate) is refused before the runs, not after
        _fix_gate(s, 2)
    if det.method not in ("adaptive", "shoe"):
        raise ValueError(f"detector method {det.method!r}: expected 'adaptive' or 'shoe'")
    if s.gyr_bias not in ("rest", "zero"):
        raise ValueError(f"gyr_bias {s.gyr_bias!r}: expected 'rest' or 'zero'")
    # Gravity for the detector from the quietest 10 % of samples (the rests), refined below.
    acc_norm = np.linalg.norm(acc, axis=1)
    gyr_norm = np.linalg.norm(gyr, axis=1)
    fin = np.isfinite(acc_norm) & np.isfinite(gyr_norm)
    if not fin.any():
        raise ValueError(f"{src}: no finite inertial sample")
    quiet = fin & (gyr_norm <= np.quantile(gyr_norm[fin], 0.1))
    g_det = float(np.median(acc_norm[quiet])) if s.g is None else s.g
    zv_det, stat = _zv_flags(t, acc, gyr, dt_med, det, g_det)
    if s.zero_velocity is None:
        zv = _drop_extra_stances(zv_det, stat, t, det)
    else:
        zv = np.asarray(s.zero_velocity)
        if zv.shape != (len(t),) or zv.dtype.kind not in "bui":
            raise ValueError(f"{src}: zero_velocity has shape {zv.shape} and dtype {zv.dtype}, "
                             f"expected ({len(t)},) bool")
        zv = zv.astype(bool) & ~held
    flags_extra = np.zeros(len(t), np.uint8)
    rest = _initial_rest(t, acc, gyr, zv, s.init_rest_s)
    if rest is None:
        finite = fin.nonzero()[0]
        first = finite[finite < finite[0] + max(1, _samples_within(t, finite[0], 0.1))]
        acc0 = np.mean(acc[first], axis=0)
        bg0 = np.zeros(3)
        g = G0 if s.g is None else s.g
        first_zv = int(np.flatnonzero(zv)[0]) if zv.any() else len(t)
        flags_extra[:first_zv] |= FLAG_NO_REST
        warnings.warn(f"{src}: no rest at the start (first zero-velocity sample "
                      f"{'none' if not zv.any() else first_zv}); tilt is taken from the first "
                      f"{len(first)} samples, gyro bias 0, g = {g:.4f} m/s²: the start is "
                      "flagged unreliable", NavigationWarning, stacklevel=3)
    else:
        acc0 = np.nanmean(acc[rest], axis=0)
        bg0 = np.nanmedian(gyr[rest], axis=0) if s.gyr_bias == "rest" else np.zeros(3)
        g = float(np.nanmean(np.linalg.norm(acc[rest], axis=1))) if s.g is None else s.g
    if not zv.any():
        warnings.warn(f"{src}: the detector found no zero-velocity sample: the trajectory is "
                      "unaided inertial integration and unreliable throughout",
                      NavigationWarning, stacklevel=3)
    use_mag = s.use_mag and mag is not None
    if s.use_mag and mag is None:
        warnings.warn(f"{src}: use_mag=True but the recording has no magnetometer; heading "
                      "is not aided", NavigationWarning, stacklevel=3)
    q0 = _tilt_quat(acc0)
    mag_ref = None
    if use_mag:
        m_rest = mag[rest] if rest is not None else mag[: max(1, _samples_within(t, 0, 0.1))]
        m0 = np.nanmean(m_rest, axis=0)
        if np.all(np.isfinite(m0)):
            mag_ref = tuple(float(x) for x in m0)
            # Start in true ENU: yaw from the tilt-compensated field (seed eq 3.33).
            from ..orientation import tilt_angles

            yaw = float(tilt_angles(acc0, m0)[2])
            q0 = _tilt_quat(acc0, yaw)
    gaps = np.flatnonzero(dt > s.max_gap_s)
    if len(gaps):
        warnings.warn(f"{src}: {len(gaps)} time gap(s) longer than {s.max_gap_s} s (largest "
                      f"{dt[gaps].max():.3f} s before sample {int(gaps[np.argmax(dt[gaps])])}); "
                      "motion across them is not integrated and the samples until the next "
                      "zero-velocity update are flagged", NavigationWarning, stacklevel=3)
    sigma = _zupt_sigma(stat, zv, s, det)
    params = s.core_params(g, use_mag)
    ranges = gyro_ranges(gyr, t) if s.gyr_clip_sigma else np.zeros(3)
    for ax, rng in zip("xyz", ranges, strict=True):
        params[f"gyr_range_{ax}"] = float(rng)
    if ranges.any():
        clipped = np.abs(gyr) >= _CLIP_FRACTION * np.where(ranges > 0, ranges, np.inf)
        k = np.flatnonzero(clipped.any(axis=1))
        axes = ", ".join(f"{ax} at {math.degrees(r):.0f} °/s ({int(clipped[:, i].sum())} "
                         "samples)" for i, (ax, r) in enumerate(zip("xyz", ranges,
                                                                    strict=True)) if r > 0)
        warnings.warn(f"{src}: the gyroscope reaches its range on axis {axes}, first at "
                      f"sample {int(k[0])}; the attitude there is taken as uncertain by the "
                      "range (the rate it misses is unknown)", NavigationWarning, stacklevel=3)
    args = (dt, np.ascontiguousarray(gyr), np.ascontiguousarray(acc),
            None if not use_mag else np.ascontiguousarray(mag), sigma,
            tuple(float(x) for x in q0), tuple(float(x) for x in bg0), mag_ref)
    hde_info: dict[str, Any] = dict(used=False)
    if s.hde:
        # First pass without HDE: is this walk rectilinear at all?
        no_hde = {**params, "hde_sigma": 0.0}
        out = _core.foot_ins(*args, no_hde)
        cl, axis, n_straight = rectilinear_strides(out["pos"], zv & ~held, s.hde_min_stride)
        hde_info = dict(used=bool(n_straight >= s.hde_min_strides
                                  and cl >= s.hde_min_cluster),
                        cluster=cl, straight_strides=n_straight, axis=axis)
        if hde_info["used"]:
            out = _core.foot_ins(*args, params)
        else:
            params = no_hde
    else:
        out = _core.foot_ins(*args, params)
    fix_info: dict[str, Any] | None = None
    if s.fixes is not None:
        out, fix_info = _fuse_fixes(out, args, params, t, zv & ~held, s, src)
    flags = np.asarray(out["flags"], np.uint8) | flags_extra
    pos = out["pos"]
    if s.smooth:
        step = ramp = 0.0
        if fix_info and fix_info.get("used"):
            step, ramp = _fix_correction_paths(len(t), fix_info)
        # The fixes' steps are left out of the stance smoothing and spread back over the
        # interval since the previous fix instead: a fix undoes drift built up over it.
        pos = smooth_swings(t, pos - step, out["vel"], zv & ~held, s.max_gap_s) + ramp
    vel, pos_imu = out["vel"], pos
    if lever is not None:
        pos, vel = point_on_body(pos, vel, out["quat"], _hold(gyr) - out["gyr_bias"], lever)
    return Trajectory(t=t, pos=pos, vel=vel, quat_wxyz=out["quat"], zupt=zv,
                      flags=flags, pos_std=out["pos_std"], mode="foot", source=rec.source,
                      meta=dict(settings=s, g=g, gyr_bias=out["gyr_bias"],
                                acc_bias=out["acc_bias"], yaw_std=out["yaw_std"],
                                shoe_statistic=stat, initial_rest=rest, gyr_range=ranges,
                                pos_causal=out["pos"], pos_imu=pos_imu, hde=hde_info,
                                fixes=fix_info))


def _fix_correction_paths(n: int, info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The position corrections (N, 3) m the fixes made, as the filter applied them (a step
    at each fix's sample) and spread linearly back to the previous fix's sample (the first
    ramp starts at the origin fix). Rejected fixes are no knots: the next applied fix undoes
    the drift since the last applied one."""
    applied = ~np.asarray(info["rejected"], bool)
    k = np.r_[info["origin_index"], info["index"][applied]]
    c = np.vstack([np.zeros(3), np.cumsum(info["correction"][applied], axis=0)])
    # Several fixes on one sample act as one: keep the last cumulative value.
    last = np.r_[k[1:] != k[:-1], True]
    k, c = k[last], c[last]
    i = np.arange(n)
    at = np.searchsorted(k, i, side="right") - 1
    step = np.where((at >= 0)[:, None], c[np.maximum(at, 0)], 0.0)
    ramp = np.column_stack([np.interp(i, k, c[:, a], left=0.0, right=c[-1, a])
                            for a in range(3)])
    return step, ramp


def _fix_arrays(fixes: Any) -> tuple[np.ndarray, np.ndarray, str]:
    """``(t (M,) s, pos (M, 2|3) m, name)`` of the fixes in any form ``FootSettings.fixes``
    takes."""
    import os

    if isinstance(fixes, (str, os.PathLike)):
        from ..io import read_tum

        t, pos, _ = read_tum(fixes)
        what = f"fixes {os.fspath(fixes)}"
    elif isinstance(fixes, Trajectory):
        t, pos, what = fixes.t, fixes.pos, f"fixes (Trajectory {fixes.source or ''})".strip()
    elif hasattr(fixes, "t") and hasattr(fixes, "pos"):
        t, pos, what = fixes.t, fixes.pos, f"fixes ({type(fixes).__name__})"
    elif isinstance(fixes, (tuple, list)) and len(fixes) == 2:
        t, pos, what = fixes[0], fixes[1], "fixes (t, pos)"
    else:
        raise TypeError(f"fixes: got {type(fixes).__name__}; expected a TUM file path, a "
                        "Trajectory, a Checkpoints-like object (.t, .pos) or (t (M,) s, pos "
                        "(M, 3) or (M, 2) m)")
    t = np.asarray(t, np.float64)
    pos = np.asarray(pos, np.float64)
    if t.ndim != 1 or pos.ndim != 2 or len(pos) != len(t) or pos.shape[1] not in (2, 3):
        raise ValueError(f"{what}: times have shape {t.shape} and positions {pos.shape}; "
                         "expected t (M,) s and pos (M, 3) m, or (M, 2) m for horizontal-only "
                         "fixes")
    if len(t) == 0:
        raise ValueError(f"{what}: no fixes (M = 0)")
    return t, pos, what


def _fix_sigmas(value: Any, m: int) -> np.ndarray:
    sig = np.asarray(value, np.float64)
    if sig.ndim == 0:
        sig = np.full(m, float(sig))
    elif sig.shape != (m,):
        raise ValueError(f"fix_sigma_m has shape {sig.shape}; expected a number or ({m},), "
                         "one 1-σ in m per fix")
    ok = np.isfinite(sig) & (sig > 0)
    if not ok.all():
        j = int(np.flatnonzero(~ok)[0])
        raise ValueError(f"fix_sigma_m[{j}] = {sig[j]!r}: a 1-σ must be finite and > 0 m")
    return sig


def _fix_gate(s: FootSettings, dims: int) -> float | None:
    """The NIS threshold for fixes of ``dims`` axes: the chi-square quantile of
    ``s.fix_gate_prob`` (None: no gate)."""
    prob, n = s.fix_gate_prob, s.fix_gate_max_rejects
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"fix_gate_max_rejects {n!r}: expected an integer ≥ 1 (rejections in "
                         "a row after which the next fix is applied regardless)")
    if prob is None:
        return None
    p = float(prob)
    if not 0.0 < p <= 1.0:
        raise ValueError(f"fix_gate_prob {prob!r}: expected a probability in (0, 1] (the "
                         "chi-square quantile a fix's NIS may reach; 1.0 or None: no gate)")
    if p == 1.0:
        return None
    from scipy.stats import chi2

    return float(chi2.ppf(p, dims))


def _report_gate(info: dict[str, Any], src: str, what: str) -> None:
    """A warning naming the fixes the gate rejected and those applied by the reset rule."""
    rej, forced = np.flatnonzero(info["rejected"]), np.flatnonzero(info["forced"])
    if not (len(rej) or len(forced)):
        return
    t = info["t"]

    def times(j: np.ndarray) -> str:
        shown = ", ".join(f"{t[i]:.2f}" for i in j[:5])
        return shown + (", ..." if len(j) > 5 else "") + " s"

    msg = (f"{src}: {what}: {len(rej)} of {len(t)} fixes rejected by the innovation gate "
           f"(NIS above {info['gate_threshold']:.1f}, the χ² {info['gate_prob']} quantile "
           f"for {info['dims']}-D)")
    if len(rej):
        msg += f", at {times(rej)}"
    if len(forced):
        msg += (f"; {len(forced)} applied regardless after {info['gate_max_rejects']} "
                f"rejections in a row (the INS had drifted beyond its covariance), at "
                f"{times(forced)}")
    warnings.warn(msg, NavigationWarning, stacklevel=5)


def _fit_yaw(d_fix: np.ndarray, d_nav: np.ndarray) -> float:
    """Rotation (rad) about the vertical that best maps the (K, 2) displacements ``d_fix``
    onto ``d_nav`` in least squares."""
    cross = np.sum(d_fix[:, 0] * d_nav[:, 1] - d_fix[:, 1] * d_nav[:, 0])
    dot = np.sum(d_fix[:, 0] * d_nav[:, 0] + d_fix[:, 1] * d_nav[:, 1])
    return float(math.atan2(cross, dot))


def _fuse_fixes(out: dict, args: tuple, params: dict, t: np.ndarray, zv: np.ndarray,
                s: FootSettings, src: str) -> tuple[dict, dict[str, Any]]:
    """The INS run again with ``s.fixes`` as position updates; ``out`` is the run without them
    (it anchors the fixes' frame). Returns the new run and ``meta["fixes"]``."""
    tf, pf, what = _fix_arrays(s.fixes)
    m, dims = len(tf), pf.shape[1]
    lever = _fix_lever(s)
    sig = _fix_sigmas(s.fix_sigma_m, m)
    off = float(s.fix_time_offset_s)
    if not math.isfinite(off):
        raise ValueError(f"fix_time_offset_s {off!r}: expected a finite number of seconds")
    tf = tf + off
    bad = ~np.isfinite(tf) | ~np.isfinite(pf).all(axis=1)
    if bad.any():
        warnings.warn(f"{src}: {what}: {int(bad.sum())} of {m} fixes have a NaN/Inf time or "
                      f"position (first: fix {int(np.flatnonzero(bad)[0])}); skipped",
                      NavigationWarning, stacklevel=4)
    # Half a sample's step beyond either end still belongs to the end sample (the local
    # step there, whatever the clock does elsewhere).
    outside = ~bad & ((tf < t[0] - 0.5 * (t[1] - t[0])) | (tf > t[-1] + 0.5 * (t[-1] - t[-2])))
    if outside.any():
        j = int(np.flatnonzero(outside)[0])
        warnings.warn(f"{src}: {what}: {int(outside.sum())} of {m} fixes lie outside the "
                      f"recording's time range {t[0]:.3f}–{t[-1]:.3f} s (fix times + "
                      f"fix_time_offset_s {off} s; first: fix {j} at {tf[j]:.3f} s); skipped",
                      NavigationWarning, stacklevel=4)
    idx = np.flatnonzero(~bad & ~outside)
    order = np.argsort(tf[idx], kind="stable")
    if np.any(order != np.arange(len(idx))):
        warnings.warn(f"{src}: {what}: the fixes are not in time order; they are used sorted "
                      "by time", NavigationWarning, stacklevel=4)
        idx = idx[order]
    info: dict[str, Any] = dict(used=0, skipped_invalid=int(bad.sum()),
                                skipped_outside=int(outside.sum()), dims=dims,
                                nis=np.empty(0), rejected=np.zeros(0, bool),
                                forced=np.zeros(0, bool))
    if len(idx) < 2:
        warnings.warn(f"{src}: {what}: {len(idx)} usable fix(es); the first only defines the "
                      "origin of the fixes' frame, so the trajectory is not aided by them",
                      NavigationWarning, stacklevel=4)
        return out, info
    j1 = np.clip(np.searchsorted(t, tf[idx]), 1, len(t) - 1)
    k = np.where(tf[idx] - t[j1 - 1] <= t[j1] - tf[idx], j1 - 1, j1)
    if s.fix_stance_window_s > 0 and zv.any():
        still = np.flatnonzero(zv)
        j2 = np.clip(np.searchsorted(t[still], tf[idx]), 1, len(still) - 1)
        near = np.where(np.abs(t[still[j2 - 1]] - tf[idx]) <= np.abs(t[still[j2]] - tf[idx]),
                        still[j2 - 1], still[j2])
        snap = np.abs(t[near] - tf[idx]) <= s.fix_stance_window_s
        k = np.where(snap, near, k)
        # Snapping can reorder two fixes a stance apart; the kernel needs them in order.
        order = np.argsort(k, kind="stable")
        idx, k = idx[order], k[order]
    # The frame is anchored at the point the fixes measure, as the unaided INS places it.
    anchor = np.asarray(out["pos"], float)
    if lever is not None:
        anchor = anchor + quat_rotate(np.asarray(out["quat"], float),
                                      np.broadcast_to(lever, anchor.shape))
    f0, p0 = pf[idx[0]], anchor[k[0]]
    d_fix = pf[idx, :2] - f0[:2]
    if s.fix_frame_yaw_rad is not None:
        yaw, how = float(s.fix_frame_yaw_rad), "given"
        if not math.isfinite(yaw):
            raise ValueError(f"fix_frame_yaw_rad {yaw!r}: expected a finite angle in rad or None")
    else:
        far = np.flatnonzero(np.hypot(d_fix[:, 0], d_fix[:, 1]) >= s.fix_yaw_baseline_m)
        last = int(far[0]) if len(far) else len(idx) - 1
        if not len(far):
            span = float(np.hypot(d_fix[:, 0], d_fix[:, 1]).max())
            warnings.warn(f"{src}: {what}: the fixes reach only {span:.2f} m from the first, "
                          f"less than fix_yaw_baseline_m {s.fix_yaw_baseline_m} m: the yaw "
                          "between their frame and the INS's is fitted on all of them and "
                          "poorly determined", NavigationWarning, stacklevel=4)
        d_nav = anchor[k[: last + 1], :2] - p0[:2]
        yaw, how = _fit_yaw(d_fix[: last + 1], d_nav), f"fitted on fixes 0–{last}"
    c, sn = math.cos(yaw), math.sin(yaw)
    nav = np.empty((len(idx), 3))
    nav[:, 0] = p0[0] + c * d_fix[:, 0] - sn * d_fix[:, 1]
    nav[:, 1] = p0[1] + sn * d_fix[:, 0] + c * d_fix[:, 1]
    nav[:, 2] = p0[2] + (pf[idx, 2] - f0[2]) if dims == 3 else 0.0
    gate = _fix_gate(s, dims)
    # The first fix is the origin, not a measurement: it carries no information here.
    res = _core.foot_ins(*args, params, fix_index=k[1:].astype(np.int64),
                         fix_pos=np.ascontiguousarray(nav[1:]),
                         fix_sigma=np.ascontiguousarray(sig[idx[1:]]), fix_dims=dims,
                         fix_lever=None if lever is None else tuple(float(x) for x in lever),
                         fix_gate=gate, fix_gate_max_rejects=int(s.fix_gate_max_rejects))
    innov, var = res.pop("fix_innovation"), res.pop("fix_innovation_var")
    info.update(used=len(idx) - 1, yaw_rad=yaw, yaw_from=how, origin_fix=f0.copy(),
                origin_nav=p0, origin_t=float(tf[idx[0]]), origin_index=int(k[0]),
                correction=res.pop("fix_correction"), fix=idx[1:], index=k[1:],
                t=tf[idx[1:]], pos_nav=nav[1:], sigma=sig[idx[1:]], innovation=innov,
                innovation_var=var, lever_arm_m=lever, nis=res.pop("fix_nis"),
                rejected=res.pop("fix_rejected"), forced=res.pop("fix_forced"),
                gate_prob=None if gate is None else float(s.fix_gate_prob),
                gate_threshold=math.inf if gate is None else gate,
                gate_max_rejects=int(s.fix_gate_max_rejects))
    _report_gate(info, src, what)
    return res, info


def fix_frame_positions(traj: Trajectory) -> np.ndarray:
    """Positions (N, 2|3) m of a trajectory tracked with ``fixes`` in the fixes' own frame:
    ``f0 + R(−ψ) (p − p0)`` (``f0`` the first fix, ``p0`` the INS's position at its time,
    ``ψ`` the frames' yaw; heights shifted likewise for 3-D fixes)."""
    info = (traj.meta or {}).get("fixes")
    if not info or "yaw_rad" not in info:
        raise ValueError("fix_frame_positions: the trajectory was not tracked with usable fixes "
                         "(meta['fixes'] has no frame)")
    f0, p0, yaw = info["origin_fix"], info["origin_nav"], info["yaw_rad"]
    d = np.asarray(traj.pos, float) - p0
    c, sn = math.cos(yaw), math.sin(yaw)
    out = np.empty((len(d), len(f0)))
    out[:, 0] = f0[0] + c * d[:, 0] + sn * d[:, 1]
    out[:, 1] = f0[1] - sn * d[:, 0] + c * d[:, 1]
    if len(f0) == 3:
        out[:, 2] = f0[2] + d[:, 2]
    return out


def _fix_lever(s: FootSettings) -> np.ndarray | None:
    """The point (3,) m, sensor frame, that ``s.fixes`` measure; None = the IMU."""
    v = s.fix_lever_arm_m
    if isinstance(v, str):
        if v != "lever_arm_m":
            raise ValueError(f"fix_lever_arm_m {v!r}: expected 3 finite numbers (m, sensor "
                             "frame, from the IMU to the point the fixes measure), None (the "
                             "IMU) or 'lever_arm_m' (the same point as lever_arm_m)")
        v = s.lever_arm_m
    try:
        return _lever(v)
    except ValueError:
        raise ValueError(f"fix_lever_arm_m {s.fix_lever_arm_m!r} (resolved to {v!r}): "
                         "expected 3 finite numbers (m, sensor frame, from the IMU to the "
                         "point the fixes measure) or None (the IMU)") from None


def _lever(value: Any) -> np.ndarray | None:
    if value is None:
        return None
    r = np.asarray(value, float)
    if r.shape != (3,) or not np.isfinite(r).all():
        raise ValueError(f"lever_arm_m {value!r}: expected 3 finite numbers (m, sensor frame, "
                         "from the IMU to the tracked point) or None")
    return r


def point_on_body(pos: np.ndarray, vel: np.ndarray, quat_wxyz: np.ndarray,
                  gyr_rad_s: np.ndarray, lever_arm_m: Any) -> tuple[np.ndarray, np.ndarray]:
    """Position (N, 3) m and velocity (N, 3) m/s of a point fixed to the sensor's body.

    ``pos``, ``vel``: the IMU's (N, 3) m, m/s in the navigation frame; ``quat_wxyz`` (N, 4)
    sensor → navigation; ``gyr_rad_s`` (N, 3) the body rate (bias-corrected) in the sensor
    frame; ``lever_arm_m`` (3,) m in the sensor frame from the IMU to the point. Returns
    ``pos + R r`` and ``vel + R (ω × r)`` (rigid body).
    """
    from ..rotations import quat_rotate

    r = _lever(lever_arm_m)
    q = np.asarray(quat_wxyz, float)
    w = np.asarray(gyr_rad_s, float)
    n = len(q)
    if np.shape(pos) != (n, 3) or np.shape(vel) != (n, 3) or w.shape != (n, 3):
        raise ValueError(f"point_on_body: pos {np.shape(pos)}, vel {np.shape(vel)}, quat "
                         f"{q.shape}, gyr {w.shape}: expected (N, 3), (N, 3), (N, 4), (N, 3)")
    off = quat_rotate(q, np.broadcast_to(r, (n, 3)))
    return (np.asarray(pos, float) + off,
            np.asarray(vel, float) + quat_rotate(q, np.cross(w, r)))


def rectilinear_strides(pos: np.ndarray, zv: np.ndarray, min_stride: float = 0.4,
                        straight_tol: float = math.radians(20.0)) -> tuple[float, float, int]:
    """How well a walk's straight strides cluster on four directions 90° apart.

    ``pos`` (N, 3) m ENU, ``zv`` (N,) bool stances. A stride is the horizontal displacement
    between the ends of consecutive stances; it is straight when it and the stride before it
    are both at least ``min_stride`` m and differ in heading by at most ``straight_tol`` rad.
    Returns ``(cluster, axis, n)``: the length-weighted resultant length of ``4ψ`` over the
    straight strides (1 = all on one set of axes, about 0 = directions spread evenly), the
    axes' direction in rad from east in [−π/4, π/4) (NaN without straight strides) and the
    number of straight strides. Corridors give 0.85–0.99 on the datasets (foot_gx5, x-io's
    long loop); a walk that turns at arbitrary angles scores low.
    """
    zv = np.asarray(zv, bool)
    e = np.diff(np.r_[0, zv.astype(np.int8), 0])
    ends = np.flatnonzero(e == -1) - 1
    d = np.diff(np.asarray(pos, float)[ends, :2], axis=0)
    if len(d) < 2:
        return 0.0, math.nan, 0
    length = np.hypot(d[:, 0], d[:, 1])
    psi = np.arctan2(d[:, 1], d[:, 0])
    long = length >= min_stride
    turn = np.abs(np.angle(np.exp(1j * np.diff(psi))))
    straight = np.r_[False, (turn <= straight_tol) & long[1:] & long[:-1]]
    n = int(straight.sum())
    if n == 0:
        return 0.0, math.nan, 0
    w = length[straight]
    z = np.sum(w * np.exp(4j * psi[straight])) / w.sum()
    return float(abs(z)), float(np.angle(z) / 4), n


def smooth_swings(t: np.ndarray, pos: np.ndarray, vel: np.ndarray, zv: np.ndarray,
                  max_gap_s: float = 0.1) -> np.ndarray:
    """Positions (N, 3) m with each stance's update corrections spread back over its swing.

    Between updates the INS integrates ``p_k = p_{k-1} + (v_{k-1} + v_k)/2 · dt`` exactly, so
    ``pos`` minus that prediction is the correction the updates injected at each sample. The
    corrections made during a stance undo the error that built up over the swing before it;
    spreading their sum ``C`` back over that swing as ``C · (j / n)`` (sample ``j`` of ``n``: a
    velocity error growing from the swing's start integrates to a position error growing with
    it) and holding every stance sample at its final corrected position is a cheap fixed-
    interval smoother (PyShoe mean ARMSE 0.0603 → 0.0542 m; ``j²`` weights give the same).
    Samples after a gap longer than ``max_gap_s`` s carry no correction; a last swing without
    a stance after it is left as filtered. ``t`` (N,) s, ``vel`` (N, 3) m/s, ``zv`` (N,) bool.
    """
    pos = np.asarray(pos, float)
    vel = np.asarray(vel, float)
    dt = np.diff(np.asarray(t, float))
    jump = np.zeros_like(pos)
    jump[1:] = pos[1:] - pos[:-1] - 0.5 * (vel[1:] + vel[:-1]) * dt[:, None]
    jump[1:][dt > max_gap_s] = 0.0
    edges = np.diff(np.r_[0, np.asarray(zv, bool).astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out = pos.copy()
    for i in range(1, len(starts)):
        a, b, c = stops[i - 1], starts[i], stops[i]
        corr = np.cumsum(jump[b:c], axis=0)
        total = corr[-1]
        out[b:c] += total - corr
        n = b - a
        if n > 0:
            out[a:b] += (np.arange(1, n + 1) / (n + 1))[:, None] * total
    return out


def _track_strapdown(rec: Recording, s: StrapdownSettings) -> Trajectory:
    from ..orientation import METHODS, estimate_orientation

    t, dt, gyr, acc, mag, held = _clean_inputs(rec)
    if s.quat_wxyz is not None:
        q = np.ascontiguousarray(s.quat_wxyz, np.float64)
        if q.shape != (len(t), 4):
            raise ValueError(f"StrapdownSettings.quat_wxyz has shape {q.shape}, expected "
                             f"({len(t)}, 4)")
        method = "given"
    else:
        method = s.method or ("mekf" if "mekf" in METHODS else "madgwick")
        r = rec if (s.use_mag or rec.mag is None) else dataclasses.replace(rec, mag=None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ori = estimate_orientation(r, method=method, **s.orientation_settings)
        q = np.asarray(ori.quat_wxyz, np.float64)
    if s.g is None:
        n0 = max(1, int(round(0.5 / _median_dt(dt))))
        g = float(np.nanmean(np.linalg.norm(acc[:n0], axis=1)))
        if not np.isfinite(g):
            g = G0
    else:
        g = s.g
    pos, vel, acc_lin = _core.strapdown_integrate(dt, np.ascontiguousarray(gyr),
                                                  np.ascontiguousarray(acc),
                                                  np.ascontiguousarray(q), g,
                                                  s.remove_centripetal)
    flags = np.full(len(t), FLAG_UNAIDED, np.uint8)
    flags[held] |= 1
    q_out = np.where(np.isfinite(q), q, np.nan)
    return Trajectory(t=t, pos=pos, vel=vel, quat_wxyz=q_out, zupt=None, flags=flags,
                      mode="strapdown", source=rec.source,
                      meta=dict(settings=s, g=g, orientation_method=method, acc_lin=acc_lin))


def track(rec: Recording, mode: str = "foot", settings: Any = None,
          **settings_kw: Any) -> Trajectory:
    """Trajectory of a recording (positions m ENU from the start; see the module docstring).

    Args:
        rec: the recording (any sample rate; calibrated or not).
        mode: ``"foot"`` (zero-velocity-aided INS, default), ``"strapdown"`` (the report's
            unaided eq 3.1–3.5) or ``"handheld"`` (pedestrian dead reckoning with floors,
            :func:`strapdown.pdr.track_handheld`; takes ``start=`` and :class:`PdrSettings`).
        settings: :class:`FootSettings` or :class:`StrapdownSettings`.
        **settings_kw: fields overriding ``settings`` (e.g. ``use_mag=True``); for ``foot``,
            ``detector=`` takes a :class:`DetectorSettings` or a method name.

    Raises:
        ValueError: unknown mode, too few samples, non-monotonic time stamps.
        TypeError: unknown settings.
    """
    if not isinstance(rec, Recording):
        raise TypeError(f"track: expected a strapdown.Recording, got {type(rec).__name__}")
    if mode == "handheld":  # pedestrian dead reckoning: strapdown.pdr (start=, PdrSettings)
        from ..pdr import handheld_trajectory

        return handheld_trajectory(rec, settings=settings, **settings_kw)
    kinds = {"foot": FootSettings, "strapdown": StrapdownSettings}
    if mode not in kinds:
        raise ValueError(f"track: mode {mode!r} is not one of {MODES}")
    cls = kinds[mode]
    s = settings if settings is not None else cls()
    if not isinstance(s, cls):
        raise TypeError(f"track: mode {mode!r} takes {cls.__name__}, got {type(s).__name__}")
    if settings_kw:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(settings_kw) - names)
        if unknown:
            raise TypeError(f"track: unknown settings {unknown} for mode {mode!r}; valid: "
                            f"{sorted(names)}")
        if isinstance(settings_kw.get("detector"), str):
            settings_kw["detector"] = DetectorSettings(method=settings_kw["detector"])
        s = dataclasses.replace(s, **settings_kw)
    return _track_foot(rec, s) if mode == "foot" else _track_strapdown(rec, s)
