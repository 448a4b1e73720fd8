"""The public batch entry points: :func:`estimate_orientation` (one recording or array set),
:func:`estimate_orientation_many` (many, on several cores) and :func:`tilt_angles` (eq 3.33).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import _core
from ..recording import Recording
from .inputs import OrientationWarning, _prepare, _run, _vectors
from .mekf_settings import MekfSettings
from .methods import _method, _settings
from .result import OrientationResult, _mekf_result


def estimate_orientation(gyr_or_rec: Recording | Any, acc: Any = None, mag: Any = None, *,
                         rate: float | None = None, t: Any = None, method: str = "mekf",
                         offline: bool = False, settings: Any = None,
                         **settings_kw: Any) -> OrientationResult:
    """Sensor → ENU orientation for every sample.

    Args:
        gyr_or_rec: a :class:`~strapdown.Recording` (its ``t``, ``gyr``, ``acc``, ``mag`` and
            ``valid`` are used, and for ``"mekf"`` its ``meta["gyr_calibrated"]`` unless
            ``gyro_calibrated`` is given; give no ``acc``/``mag``/``rate``/``t`` then), or
            gyroscope samples (N, 3) rad/s.
        acc: (N, 3) specific force, m/s².
        mag: (N, 3) magnetic field, µT, or None for a 6-D estimate (yaw then starts at 0 and
            follows the gyroscope).
        rate: sample rate in Hz, or
        t: (N,) time stamps in s, strictly increasing (variable intervals are fine). Exactly one
            of ``rate`` and ``t`` is required with arrays.
        method: a name in :data:`METHODS` (default ``"mekf"``).
        offline: ``"mekf"`` only: the forward–backward smoother over the whole recording
            (non-causal) instead of the causal filter.
        settings: that method's settings dataclass (e.g. :class:`MekfSettings`).
        **settings_kw: individual settings overriding ``settings`` (e.g. ``tau_acc_s=2.0``);
            an unknown name raises TypeError listing the valid ones.

    Returns:
        :class:`OrientationResult` (with bias, flags and uncertainty for ``"mekf"``).

    Raises:
        ValueError: wrong shapes, mismatched sample counts, bad rate or time stamps,
            ``offline`` with a method other than ``"mekf"``.
        TypeError: unknown settings.
    """
    m = _method(method)
    s = _settings(m, settings, settings_kw)
    if offline and method != "mekf":
        raise ValueError(f"estimate_orientation: offline=True is only available for "
                         f"method='mekf', not {method!r}")
    gyr, acc, mag, timing, tt = _prepare(gyr_or_rec, acc, mag, rate, t, method,
                                         warn=method != "mekf")
    if method == "mekf":
        if isinstance(gyr_or_rec, Recording):
            s = s.for_recording(gyr_or_rec)
        try:
            out = _core.mekf_batch(s.to_core(), gyr, acc, mag, offline=bool(offline), **timing)
        except ValueError as e:
            raise ValueError(f"estimate_orientation('mekf'): {e}") from None
        return _mekf_result(out, tt, s, bool(offline), (gyr, acc, mag))
    quat = _run(m.build(s), gyr, acc, mag, timing, method)
    return OrientationResult(quat_wxyz=quat, t=tt, method=method, settings=s,
                             valid=np.isfinite(quat).all(axis=1))


def estimate_orientation_many(recordings: Sequence[Recording] | Any, acc: Any = None,
                              mag: Any = None, *, rate: float | None = None, t: Any = None,
                              method: str = "mekf", offline: bool = False, threads: int = 0,
                              settings: Any = None,
                              **settings_kw: Any) -> list[OrientationResult]:
    """:func:`estimate_orientation` over many recordings at once, on several cores.

    Args:
        recordings: a sequence of :class:`~strapdown.Recording`, or gyroscope arrays of shape
            (K, N, 3) rad/s (then ``acc`` (K, N, 3) m/s², ``mag`` (K, N, 3) µT or None, and
            ``rate`` Hz or ``t`` of shape (N,) or (K, N) s).
        method, offline, settings, settings_kw: as for :func:`estimate_orientation`.
        threads: worker threads for ``"mekf"`` (0, the default: every core); other methods run
            one after another.

    Returns:
        One :class:`OrientationResult` per recording, in order; identical to calling
        :func:`estimate_orientation` on each.
    """
    m = _method(method)
    s = _settings(m, settings, settings_kw)
    if not (isinstance(threads, (int, np.integer)) and threads >= 0):
        raise ValueError(f"threads must be an integer >= 0, got {threads!r}")
    if isinstance(recordings, np.ndarray) or (acc is not None):
        g = np.asarray(recordings, dtype=np.float64)
        a = np.asarray(acc, dtype=np.float64)
        if g.ndim != 3 or g.shape[2] != 3 or a.shape != g.shape:
            raise ValueError(f"estimate_orientation_many: gyr and acc must both have shape "
                             f"(K, N, 3), got {g.shape} and {a.shape}")
        mm = None if mag is None else np.asarray(mag, dtype=np.float64)
        if mm is not None and mm.shape != g.shape:
            raise ValueError(f"estimate_orientation_many: mag must have shape {g.shape}, "
                             f"got {mm.shape}")
        tk = None if t is None else np.broadcast_to(np.asarray(t, dtype=np.float64),
                                                    g.shape[:2])
        items = [(g[k], a[k], None if mm is None else mm[k], None, None if tk is None else tk[k])
                 for k in range(len(g))]
    else:
        if rate is not None or t is not None or mag is not None:
            raise ValueError("estimate_orientation_many: mag, rate and t come from the "
                             "Recordings themselves")
        items = [(r, None, None, None, None) for r in recordings]
    if method != "mekf":
        return [estimate_orientation(g_, a_, m_, rate=None if a_ is None else rate, t=t_,
                                     method=method, offline=offline, settings=s)
                for g_, a_, m_, _, t_ in items]
    prepared = []
    per_rec: list[MekfSettings] = []
    for k, (g_, a_, m_, _, t_) in enumerate(items):
        try:
            gyr, acc_, mag_, timing, tt = _prepare(g_, a_, m_, None if a_ is None else rate,
                                                   t_, method, warn=False)
        except ValueError as e:
            raise ValueError(f"recording {k}: {e}") from None
        prepared.append((gyr, acc_, mag_, timing.get("rate"), timing.get("t"), tt))
        per_rec.append(s.for_recording(g_) if isinstance(g_, Recording) else s)
    # One core call per distinct setting (recordings may differ in their gyro's calibration
    # state); each call spreads its recordings over the cores.
    outs: list[Any] = [None] * len(prepared)
    for sk in dict.fromkeys(per_rec):
        idx = [k for k, x in enumerate(per_rec) if x == sk]
        try:
            got = _core.mekf_many(sk.to_core(), [prepared[k][:5] for k in idx],
                                  offline=bool(offline), threads=int(threads))
        except ValueError as e:
            raise ValueError(f"estimate_orientation_many('mekf'): {e}") from None
        for k, o in zip(idx, got, strict=True):
            outs[k] = o
    return [_mekf_result(o, p[5], sk, bool(offline), p[:3])
            for o, p, sk in zip(outs, prepared, per_rec, strict=True)]


def tilt_angles(acc: Any, mag: Any = None) -> np.ndarray:
    """Eq 3.33 ``(roll, pitch, yaw)`` in rad per sample, (N, 3) (or (3,) for one sample).

    ``roll = atan2(a_y, a_z)``, ``pitch = atan2(−a_x, √(a_y² + a_z²))``, yaw from the
    tilt-compensated field, counter-clockwise from east (x axis to magnetic north → +π/2);
    yaw 0 without ``mag``. Rows with an unusable sample are NaN (with an OrientationWarning).
    """
    single = np.ndim(acc) == 1
    a = _vectors(np.atleast_2d(acc), "acc", None)
    mm = None if mag is None else _vectors(np.atleast_2d(mag), "mag", len(a))
    out, n_nan = _core.tilt_angles(a, mm)
    if n_nan:
        warnings.warn(f"tilt_angles: {n_nan} of {len(a)} samples are unusable (non-finite or "
                      "zero, or no horizontal field): NaN rows", OrientationWarning, stacklevel=2)
    return out[0] if single else out
