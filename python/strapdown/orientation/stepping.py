"""Per-sample filters for live use (:class:`Mekf`, :class:`Hybrid`, :class:`Madgwick`, ...): each
steps the same core filter as the batch :func:`~strapdown.orientation.estimate_orientation`, and
a chunked ``run`` continues where the last one stopped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from .inputs import _run, _timing, _vectors
from .methods import _method, _settings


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
