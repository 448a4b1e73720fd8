"""The ``"foot"`` mode: the zero-velocity-aided error-state INS for a foot-mounted IMU
(``strapdown_core::nav::eskf``) — initialisation from the first rest, per-sample ZUPT noise,
the gyroscope's clipping, the HDE gate's two passes, fixes, smoothing and the lever arm.

The orchestration of one mode; the detector, the fixes and the stride tools it calls live in
their own modules (see the package docstring for the method).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from .. import _core
from ..recording import Recording
from ..rotations import euler_to_quat
from ..trajectory import FLAG_NO_REST, Trajectory
from .detector import _drop_extra_stances, _zv_flags
from .fixes import _fix_correction_paths, _fix_gate, _fix_lever, _fuse_fixes
from .inputs import _CLIP_FRACTION, _clean_inputs, _hold, _median_dt, gyro_ranges
from .lever import _lever, point_on_body
from .settings import G0, DetectorSettings, FootSettings, NavigationWarning
from .strides import rectilinear_strides, smooth_swings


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


def _from_rest(acc: np.ndarray, gyr: np.ndarray, rest: slice, s: FootSettings
               ) -> tuple[np.ndarray, np.ndarray, float]:
    """The start from a rest: mean specific force (its tilt), gyro bias (the median rate, or 0
    unless ``s.gyr_bias == "rest"``) and g (the rest's mean norm unless ``s.g`` is given)."""
    acc0 = np.nanmean(acc[rest], axis=0)
    bg0 = np.nanmedian(gyr[rest], axis=0) if s.gyr_bias == "rest" else np.zeros(3)
    g = float(np.nanmean(np.linalg.norm(acc[rest], axis=1))) if s.g is None else s.g
    return acc0, bg0, g


def _without_rest(acc: np.ndarray, s: FootSettings) -> tuple[np.ndarray, np.ndarray, float]:
    """The start when there is no rest to measure: the tilt from the mean specific force of
    ``acc`` (the first samples; a moving foot makes it rough), gyro bias 0 and g nominal
    unless ``s.g`` is given. Batch and live tracker must assume the same."""
    return np.mean(acc, axis=0), np.zeros(3), G0 if s.g is None else s.g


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
        acc0, bg0, g = _without_rest(acc[first], s)
        first_zv = int(np.flatnonzero(zv)[0]) if zv.any() else len(t)
        flags_extra[:first_zv] |= FLAG_NO_REST
        where = (f"first zero-velocity sample {first_zv}" if zv.any() else
                 "no zero-velocity sample at all")
        warnings.warn(f"{src}: no rest at the start ({where}); tilt is taken from the first "
                      f"{len(first)} samples, gyro bias 0, g = {g:.4f} m/s²: the start is "
                      "flagged unreliable", NavigationWarning, stacklevel=3)
    else:
        acc0, bg0, g = _from_rest(acc, gyr, rest, s)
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
    if use_mag and mag is not None:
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
        step: float | np.ndarray = 0.0
        ramp: float | np.ndarray = 0.0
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
