"""External position fixes (T265, SLAM, surveyed waypoints) in the foot INS: reading and
checking them, their frame (origin and yaw), the innovation gate, the fused run, the
corrections' paths for smoothing, and positions mapped back into the fixes' frame.

Optional and self-contained (``FootSettings.fixes``), so kept out of the INS's main path.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from .. import _core
from ..rotations import quat_rotate
from ..trajectory import Trajectory
from .lever import _lever
from .settings import FootSettings, NavigationWarning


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

        try:
            t, pos, _ = read_tum(fixes)
        except ValueError as e:  # the reader's words, with what the file was for
            raise ValueError(f"fixes: {e} (expected a TUM file of position fixes, "
                             f"'timestamp tx ty tz qx qy qz qw' per line)") from None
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
        raise ValueError(f"fix_sigma_m[{j}] = {float(sig[j])!r}: a 1-σ must be finite and > 0 m")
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
                gate_prob=(None if gate is None or s.fix_gate_prob is None
                           else float(s.fix_gate_prob)),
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
