"""Orientation from gyroscope, accelerometer and (optionally) magnetometer: the report's methods
and the classic baselines.

Methods (``METHODS``; output is always the sensor → ENU quaternion ``[w, x, y, z]``):

- ``"tilt"``: seed eq 3.33 on each sample alone — roll and pitch from the accelerometer, yaw
  from the tilt-compensated magnetometer (counter-clockwise from east, so a sensor whose x axis
  points to magnetic north has yaw +90°; without magnetometer yaw is 0). The gyroscope is unused.
  The report's printed ``M_x, M_y`` belong to another rotation order; the ZYX-consistent form is
  used (see ``strapdown_core::tilt``).
- ``"seed-kf"``: the report's linear Kalman filter on (roll, pitch, yaw), eq 3.34, with the gyro
  integrated through the correct ZYX kinematics and ±180° wrapping of the innovations.
- ``"complementary"``: gyro integration, then a partial rotation towards the accelerometer's
  inclination and the magnetometer's heading with time constants in seconds.
- ``"hybrid"``: Kalman + complementary hybrid — a complementary filter on the accelerometer
  low-passed in the navigation frame, with Valenti et al.'s (2015) gain on that low-pass, a
  magnetic-disturbance gate and rest detection, and a 3-state Kalman filter estimating the
  gyroscope bias from the complementary corrections (Higgins 1975) through their exact
  small-angle sensitivity.
- ``"madgwick"``: Madgwick's gradient-descent filter (IMU and MARG), in ENU, step for step the
  published algorithm.
- ``"mahony"``: Mahony's explicit complementary filter with gyroscope-bias integral.
- ``"mekf"`` (the default): the multiplicative / error-state Kalman filter on the quaternion with
  gyroscope-bias states, low-passed navigation-frame accelerometer inclination with noise that
  grows under acceleration, heading-only magnetometer correction gated against a tracked field
  reference, rest detection; ``offline=True`` runs its forward–backward smoother. Results carry
  the bias, rest and magnetic-disturbance flags and the attitude uncertainty
  (``docs/orientation_filter.md``).

Bad samples never poison the state: a non-finite gyroscope sample is replaced by the last finite
one; a non-finite or zero accelerometer sample skips that sample's correction (prediction only);
a non-finite magnetometer sample makes that sample a 6-D correction. Samples where a
``Recording``'s ``valid`` is False are treated as non-finite. Filters start at the first sample
they can use (``init="acc_mag"`` needs a usable accelerometer, and magnetometer in a 9-D run);
rows before that are NaN, and ``"tilt"`` gives NaN for every unusable sample — both with an
:class:`OrientationWarning` saying how many.

Sample timing: the first sample initialises, each later sample ``k`` is predicted over
``t[k] − t[k−1]`` (or ``1/rate``) with its own gyroscope reading, then corrected.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .. import _core
from ..recording import Recording
from ..rotations import quat_to_euler
from .hybrid_settings import HybridSettings
from .mekf_settings import MekfSettings
from .settings import (
    ComplementarySettings,
    MadgwickSettings,
    MahonySettings,
    SeedKFSettings,
    TiltSettings,
)
from .settings import Init as Init  # the type of every settings' init, kept importable here

__all__ = [
    "METHODS",
    "Complementary",
    "Mekf",
    "MekfSettings",
    "ComplementarySettings",
    "Hybrid",
    "HybridSettings",
    "Madgwick",
    "MadgwickSettings",
    "Mahony",
    "MahonySettings",
    "Method",
    "OrientationResult",
    "OrientationWarning",
    "SeedKF",
    "SeedKFSettings",
    "Tilt",
    "TiltSettings",
    "estimate_orientation",
    "estimate_orientation_many",
    "tilt_angles",
]


class OrientationWarning(UserWarning):
    """Input samples were skipped or held, or some output rows are undefined (NaN)."""


def _core_filter(name: str) -> Callable[[Any], Any]:
    return lambda settings: _core.OrientationFilter(name, settings.to_core())


@dataclass(frozen=True)
class Method:
    """A registered orientation method: its settings class and how to build its stepping
    filter (an object with ``update(gyr, acc, mag, dt)`` and ``run(gyr, acc, mag, rate=, t=)``
    as ``strapdown._core.OrientationFilter``)."""

    name: str
    settings: type
    build: Callable[[Any], Any]
    summary: str = ""


METHODS: dict[str, Method] = {
    m.name: m for m in [
        Method("tilt", TiltSettings, _core_filter("tilt"),
               "eq 3.33 tilt-compensated compass, each sample alone"),
        Method("seed-kf", SeedKFSettings, _core_filter("seed-kf"),
               "the report's Euler-angle Kalman filter, eq 3.34"),
        Method("complementary", ComplementarySettings, _core_filter("complementary"),
               "quaternion complementary filter"),
        Method("hybrid", HybridSettings, _core_filter("hybrid"),
               "complementary filter, adaptive gain, Kalman-filtered gyro bias"),
        Method("madgwick", MadgwickSettings, _core_filter("madgwick"),
               "Madgwick gradient descent (IMU/MARG)"),
        Method("mahony", MahonySettings, _core_filter("mahony"),
               "Mahony explicit complementary filter with bias integral"),
        Method("mekf", MekfSettings, _core_filter("mekf"),
               "error-state Kalman filter with bias, rest and magnetic-disturbance handling "
               "(default; offline=True smooths)"),
    ]
}


def _method(name: str) -> Method:
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"unknown orientation method {name!r}; expected one of "
                         f"{sorted(METHODS)}") from None


def _settings(method: Method, settings: Any, kw: dict[str, Any]) -> Any:
    cls = method.settings
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(kw) - set(valid))
    if unknown:
        raise TypeError(f"method {method.name!r}: unknown setting(s) {unknown}; valid settings "
                        f"of {cls.__name__} are {valid}")
    if settings is None:
        return cls(**kw)
    if not isinstance(settings, cls):
        raise TypeError(f"method {method.name!r} takes settings={cls.__name__}(...), got "
                        f"{type(settings).__name__}")
    return dataclasses.replace(settings, **kw) if kw else settings


def _vectors(a: Any, name: str, n: int | None) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected an array of shape (N, 3), got {np.shape(a)}")
    if n is not None and len(arr) != n:
        raise ValueError(f"{name} has {len(arr)} samples but gyr has {n}")
    return arr


def _all_finite(a: np.ndarray) -> bool:
    """Fast check: a sum of finite values is finite unless it overflows, and then the exact
    per-element test decides (the sum is far cheaper than ``isfinite`` on large arrays)."""
    with np.errstate(over="ignore", invalid="ignore"):
        if math.isfinite(float(np.add.reduce(a, axis=None))):
            return True
    return bool(np.isfinite(a).all())


def _nonfinite(a: np.ndarray | None) -> np.ndarray:
    if a is None:
        return np.zeros(0, dtype=bool)
    if _all_finite(a):
        return np.zeros(len(a), dtype=bool)
    return ~np.isfinite(a).all(axis=1)


def _warn_inputs(gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None, method: str) -> None:
    notes = []
    for name, a, what in (("gyr", gyr, "the last finite rate was held"),
                          ("acc", acc, "the correction was skipped (gyro only)"),
                          ("mag", mag, "a 6-D correction was used")):
        if a is None or _all_finite(a):
            continue
        bad = _nonfinite(a)
        if bad.any():
            i = np.flatnonzero(bad)
            notes.append(f"{name}: {len(i)} non-finite sample(s) (first at {i[0]}): {what}")
    if notes and method != "tilt":
        warnings.warn(f"estimate_orientation({method!r}): " + "; ".join(notes),
                      OrientationWarning, stacklevel=3)


@dataclass
class OrientationResult:
    """Estimated orientation.

    ``quat_wxyz`` (N, 4) sensor → ENU, Hamilton, scalar first (NaN rows where undefined, see
    ``valid``); ``t`` (N,) s; ``method`` the method name; ``settings`` the settings used.
    ``"mekf"`` also fills, per sample: ``gyro_bias`` (N, 3) rad/s (sensor frame), ``sigma``
    (N, 3) rad, the filter's 1σ attitude uncertainty about east, north and up (the first two
    the inclination, the third the heading uncertainty), ``rest`` (N,) bool, ``mag_disturbed``
    (N,) bool (magnetometer rejected or unusable in a 9-D run), ``skipped`` (N,) bool
    (a non-finite input was skipped or held); ``offline`` says whether the smoother made it.
    """

    quat_wxyz: np.ndarray
    t: np.ndarray
    method: str
    settings: Any
    valid: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    gyro_bias: np.ndarray | None = None
    sigma: np.ndarray | None = None
    rest: np.ndarray | None = None
    mag_disturbed: np.ndarray | None = None
    skipped: np.ndarray | None = None
    offline: bool = False

    def __len__(self) -> int:
        return len(self.quat_wxyz)

    def euler_rpy(self, *, degrees: bool = False) -> np.ndarray:
        """ZYX ``(roll, pitch, yaw)`` (N, 3), rad (or degrees); NaN rows stay NaN. Warns (see
        :func:`strapdown.rotations.quat_to_euler`) where the pitch is near ±90°."""
        out = np.full((len(self.quat_wxyz), 3), np.nan)
        ok = np.isfinite(self.quat_wxyz).all(axis=1)
        if ok.any():
            out[ok] = quat_to_euler(self.quat_wxyz[ok]).reshape(-1, 3)
        return np.degrees(out) if degrees else out


def _timing(n: int, rate: float | None, t: Any) -> tuple[dict[str, Any], np.ndarray]:
    if (rate is None) == (t is None):
        raise ValueError("give exactly one of rate (Hz) or t (s, one time stamp per sample)")
    if rate is not None:
        if not (isinstance(rate, (int, float, np.floating, np.integer)) and math.isfinite(rate)
                and rate > 0):
            raise ValueError(f"rate must be a finite number of Hz > 0, got {rate!r}")
        return {"rate": float(rate)}, np.arange(n) / float(rate)
    tt = np.ascontiguousarray(t, dtype=np.float64)
    if tt.shape != (n,):
        raise ValueError(f"t: expected shape ({n},) to match gyr, got {np.shape(t)}")
    return {"t": tt}, tt


def _run(f: Any, gyr, acc, mag, timing: dict[str, Any], method: str) -> np.ndarray:
    try:
        quat, n_nan = f.run(gyr, acc, mag, **timing)
    except ValueError as e:
        raise ValueError(f"estimate_orientation({method!r}): {e}") from None
    if n_nan:
        bad = np.flatnonzero(~np.isfinite(quat).all(axis=1))
        why = ("unusable accelerometer/magnetometer samples" if method == "tilt" else
               "samples before the first usable accelerometer/magnetometer sample")
        warnings.warn(f"estimate_orientation({method!r}): {n_nan} of {len(quat)} orientations "
                      f"are undefined (NaN rows, first at {bad[0]}): {why}",
                      OrientationWarning, stacklevel=3)
    return quat


def _prepare(gyr_or_rec: Recording | Any, acc: Any, mag: Any, rate: float | None, t: Any,
             method: str, warn: bool = True):
    """Checked C-contiguous float64 arrays, the timing and the time stamps of one input.
    ``warn=False`` leaves the non-finite-input warning to the caller (mekf reports it from the
    core's per-sample ``skipped`` flags, which saves a pass over the inputs)."""
    if isinstance(gyr_or_rec, Recording):
        rec = gyr_or_rec
        given = [k for k, v in (("acc", acc), ("mag", mag), ("rate", rate), ("t", t))
                 if v is not None]
        if given:
            raise ValueError(f"estimate_orientation: {given} must not be given with a Recording "
                             "(its own samples and time stamps are used)")
        gyr = _vectors(rec.gyr, "gyr", None)
        acc = _vectors(rec.acc, "acc", len(gyr))
        mag = None if rec.mag is None else _vectors(rec.mag, "mag", len(gyr))
        timing, tt = _timing(len(gyr), None, rec.t)
        if rec.valid is not None:
            invalid = ~np.asarray(rec.valid, dtype=bool)
            if invalid.shape != (len(gyr),):
                raise ValueError(f"{rec.source or 'Recording'}: valid has shape "
                                 f"{invalid.shape}, expected ({len(gyr)},)")
            if invalid.any():
                gyr, acc = gyr.copy(), acc.copy()
                gyr[invalid] = np.nan
                acc[invalid] = np.nan
                if mag is not None:
                    mag = mag.copy()
                    mag[invalid] = np.nan
    else:
        if acc is None:
            raise ValueError("estimate_orientation: acc (N, 3) is required with gyroscope arrays")
        gyr = _vectors(gyr_or_rec, "gyr", None)
        acc = _vectors(acc, "acc", len(gyr))
        mag = None if mag is None else _vectors(mag, "mag", len(gyr))
        timing, tt = _timing(len(gyr), rate, t)
    # A finite first sample already rules out "no finite sample" without a pass over the array.
    if (mag is not None and len(mag) and not math.isfinite(mag[0, 0] + mag[0, 1] + mag[0, 2])
            and not _all_finite(mag) and _nonfinite(mag).all()):
        warnings.warn(f"estimate_orientation({method!r}): no magnetometer sample is finite; "
                      "estimating 6-D (yaw starts at 0 and follows the gyroscope)",
                      OrientationWarning, stacklevel=3)
        mag = None
    if warn:
        _warn_inputs(gyr, acc, mag, method)
    return gyr, acc, mag, timing, tt


def _mekf_result(out: tuple, tt: np.ndarray, s: Any, offline: bool,
                 inputs: tuple) -> OrientationResult:
    quat, bias, sigma, fl, n_nan = out
    # Flags use bits 0–2 only, so some sample has the `skipped` bit (4) iff the maximum is ≥ 4
    # (one reduction, no temporary array).
    if len(fl) and fl.max() >= 4:
        _warn_inputs(*inputs, "mekf")
    if n_nan:
        bad = np.flatnonzero(~np.isfinite(quat).all(axis=1))
        warnings.warn(f"estimate_orientation('mekf'): {n_nan} of {len(quat)} orientations are "
                      f"undefined (NaN rows, first at {bad[0]}): samples before the first usable "
                      "accelerometer/magnetometer sample", OrientationWarning, stacklevel=3)
    # NaN rows are exactly the uninitialised ones, counted by the core.
    valid = np.isfinite(quat[:, 0]) if n_nan else np.ones(len(quat), dtype=bool)

    def flag(bit: int) -> np.ndarray:
        return ((fl >> bit) & 1).view(bool)  # 0/1 bytes viewed as bool, no copy

    return OrientationResult(quat_wxyz=quat, t=tt, method="mekf", settings=s, valid=valid,
                             gyro_bias=bias, sigma=sigma, rest=flag(0), mag_disturbed=flag(1),
                             skipped=flag(2), offline=offline)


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


class _Stepper:
    """A filter stepped one sample at a time; the batch :func:`estimate_orientation` runs the
    same step. ``rate`` (Hz) sets the default ``dt`` of :meth:`update`."""

    method: ClassVar[str]

    def __init__(self, settings: Any = None, rate: float | None = None, **settings_kw: Any):
        m = _method(self.method)
        self.settings = _settings(m, settings, settings_kw)
        if rate is not None:
            _timing(0, rate, None)
        self.rate = rate
        self._f = m.build(self.settings)
        # Time stamp of the last sample seen, so that a later run(t=...) predicts across the
        # gap to its first sample instead of starting that chunk without a prediction.
        self._t_last: float | None = None

    def update(self, gyr: Sequence[float], acc: Sequence[float],
               mag: Sequence[float] | None = None, dt: float | None = None) -> np.ndarray | None:
        """Process one sample — gyr rad/s, acc m/s², mag µT (None for 6-D), ``dt`` s since the
        previous sample (default ``1/rate``; unused on the first call) — and return the
        orientation ``[w, x, y, z]`` after it, or None while not yet initialised."""
        if dt is None:
            if self.rate is None:
                raise ValueError(f"{type(self).__name__}.update: give dt (s) or construct with "
                                 "rate (Hz)")
            dt = 1.0 / self.rate
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"{type(self).__name__}.update: dt must be finite and > 0 s, "
                             f"got {dt!r}")
        q = self._f.update(gyr, acc, mag, float(dt))
        if self._t_last is not None:
            self._t_last += float(dt)
        return None if q is None else np.array(q)

    def run(self, gyr: Any, acc: Any, mag: Any = None, *, rate: float | None = None,
            t: Any = None) -> np.ndarray:
        """Continue over whole arrays (see :func:`estimate_orientation`); returns (N, 4).

        With ``t``, a run that follows an earlier one predicts from the earlier run's last
        time stamp to ``t[0]``, so consecutive chunks give the same numbers as one batch.
        """
        g = _vectors(gyr, "gyr", None)
        a = _vectors(acc, "acc", len(g))
        m = None if mag is None else _vectors(mag, "mag", len(g))
        timing, tt = _timing(len(g), rate if rate is not None or t is not None else self.rate, t)
        if "t" in timing and self._t_last is not None and len(tt):
            if not tt[0] > self._t_last:
                raise ValueError(f"{type(self).__name__}.run: t[0] = {tt[0]} s does not follow "
                                 f"the previous sample at {self._t_last} s")
            timing = {"dt": np.diff(tt, prepend=self._t_last)}
        out = _run(self._f, g, a, m, timing, self.method)
        if len(tt):
            self._t_last = float(tt[-1]) if "rate" not in timing else None
        return out

    @property
    def quat_wxyz(self) -> np.ndarray | None:
        """Current orientation, or None before initialisation."""
        q = self._f.quat
        return None if q is None else np.array(q)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.settings!r}, rate={self.rate!r})"


class Tilt(_Stepper):
    """Eq 3.33 per sample (stateless; :meth:`update` ignores gyr and dt)."""

    method = "tilt"


class SeedKF(_Stepper):
    """The report's Euler-angle Kalman filter; see :class:`SeedKFSettings`."""

    method = "seed-kf"

    @property
    def angles_rpy(self) -> np.ndarray | None:
        """Current ``(roll, pitch, yaw)`` state in rad."""
        e = self._f.angles_rpy
        return None if e is None else np.array(e)


class Complementary(_Stepper):
    """Quaternion complementary filter; see :class:`ComplementarySettings`."""

    method = "complementary"


class Madgwick(_Stepper):
    """Madgwick's filter; see :class:`MadgwickSettings`."""

    method = "madgwick"


class Mekf(_Stepper):
    """The error-state Kalman filter stepped one sample at a time (identical to the batch);
    see :class:`MekfSettings`. ``update`` accepts a different ``dt`` on every call."""

    method = "mekf"

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current gyroscope-bias estimate, rad/s (sensor frame)."""
        return np.array(self._f.gyro_bias)

    @property
    def gyro_scale(self) -> np.ndarray:
        """Current gyroscope scale-factor error estimate per sensor axis, relative (the rate
        used is ``(1 + gyro_scale) · (gyr − gyro_bias)``)."""
        return np.array(self._f.gyro_scale)

    @property
    def sigma(self) -> np.ndarray | None:
        """Current 1σ attitude uncertainty about east, north, up, rad (None before start)."""
        v = self._f.sigma
        return None if v is None else np.array(v)

    @property
    def rest(self) -> bool:
        """Whether the last sample was detected as rest."""
        return bool(self._f.flags & 1)

    @property
    def mag_disturbed(self) -> bool:
        """Whether the last sample's magnetometer was rejected (or unusable)."""
        return bool(self._f.flags & 2)


class Mahony(_Stepper):
    """Mahony's filter; see :class:`MahonySettings`."""

    method = "mahony"

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current gyroscope-bias estimate, rad/s."""
        return np.array(self._f.gyro_bias)


class Hybrid(_Stepper):
    """The Kalman + complementary hybrid; see :class:`HybridSettings`."""

    method = "hybrid"

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current gyroscope-bias estimate, rad/s (sensor frame; the rate used is
        ``gyr − gyro_bias``)."""
        return np.array(self._f.gyro_bias)
