"""The foot INS for live use: :class:`FootTracker` takes one sample at a time and returns the
position at once, from a causal start-up, a causal zero-velocity detector and the Rust INS
stepped per sample (``strapdown._core.FootIns``, the same ``FootIns::step`` the batch runs).

What differs from ``track(rec, mode="foot")`` (see docs/navigation.md, "Live (per-sample)
foot INS"): the detector is the plain SHOE threshold over a trailing window (the batch
centres its window and adds the adaptive, non-causal floor, missed-stance recovery and
extra-stance removal); zero-velocity runs are trimmed at their start only; the gyroscope's
range is not searched for (pass ``gyr_range_rad_s``); HDE is off unless asked for (the batch
decides from the whole walk whether it is rectilinear); no smoothing, fixes, magnetometer or
lever arm.
"""

from __future__ import annotations

import math
import warnings
from collections import deque

import numpy as np

from .. import _core
from ..trajectory import FLAG_NO_REST, Trajectory
from .foot import _from_rest, _samples_within, _tilt_quat, _without_rest
from .settings import G0, FootSettings, NavigationWarning

# A rest must start this soon after the first sample to initialise from it (as the batch).
_REST_START_S = 0.1


def _round_half_up(x: float) -> int:
    return int(math.floor(x + 0.5))  # Rust's f64::round for x ≥ 0: the detector's window


class FootTracker:
    """A foot-mounted IMU tracked sample by sample (causal; positions m ENU from the start).

    Args:
        rate_hz: nominal sample rate, Hz: sizes the detector's window and durations, and is
            the interval ``update`` assumes when ``dt`` is not given.
        settings: :class:`FootSettings` (defaults if None). Used: the INS's noises and aids,
            ``zupt_sigma``/``zupt_soft``, ``init_rest_s``, ``gyr_bias``, ``g``, ``max_gap_s``,
            and the detector's ``window_s``, ``sigma_a``, ``sigma_w``, ``gamma_lo`` (the SHOE
            threshold), ``min_run_s``, ``trim_s`` and ``g``; the detector's ``method`` is not
            (live is always SHOE). ``use_mag``, ``fixes``, ``zero_velocity`` and
            ``lever_arm_m`` are refused; ``smooth`` and ``gyr_clip_sigma``'s range search
            do not apply.
        hde: heuristic drift elimination (``settings.hde_*``) on — only for a walk known to
            follow a building's axes; the batch tests that on the whole walk first.
        gyr_range_rad_s: the gyroscope's measuring range per axis, rad/s (None: not known),
            so that clipped samples widen the attitude by ``settings.gyr_clip_sigma``.

    Start-up: the first zero-velocity run (starting within 0.1 s) initialises tilt, ``g`` and,
    with ``gyr_bias="rest"``, the gyroscope bias from its first half (at most
    ``init_rest_s``), as the batch; the tracker waits until that rest ends or has lasted
    ``2 · init_rest_s``, then runs the INS over the samples it held, so nothing is lost. Until
    then ``update`` returns the start (0, 0, 0) (the foot is at rest; ``FLAG_NO_REST`` while
    no rest has been seen yet, the first ``latency_s``). Without such a rest the
    tilt comes from the first 0.1 s, bias 0, with a :class:`NavigationWarning` and
    ``FLAG_NO_REST`` until the first zero-velocity update.

    Latency of the detector: with ``w = round(window_s · rate_hz)`` samples and ``m =
    max(round(trim_s · rate_hz), round(min_run_s · rate_hz) − 1)``, an update begins ``w − 1 +
    m`` samples after the foot stops and ends with the first moving sample (:attr:`latency_s`
    gives the start's delay).
    """

    def __init__(self, rate_hz: float, settings: FootSettings | None = None, *,
                 hde: bool = False, gyr_range_rad_s: tuple[float, float, float] | None = None
                 ) -> None:
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"FootTracker: rate_hz {rate_hz!r}: expected a finite rate > 0 Hz")
        s = FootSettings() if settings is None else settings
        if not isinstance(s, FootSettings):
            raise TypeError(f"FootTracker: settings must be FootSettings, got "
                            f"{type(s).__name__}")
        refused = [name for name, v in (("use_mag", s.use_mag), ("fixes", s.fixes),
                                        ("zero_velocity", s.zero_velocity),
                                        ("lever_arm_m", s.lever_arm_m))
                   if v is not None and v is not False]
        if refused:
            raise ValueError(f"FootTracker: {', '.join(refused)} not supported live (use "
                             "sd.track on the recording)")
        if s.gyr_bias not in ("rest", "zero"):
            raise ValueError(f"gyr_bias {s.gyr_bias!r}: expected 'rest' or 'zero'")
        ranges = np.zeros(3) if gyr_range_rad_s is None else np.asarray(gyr_range_rad_s, float)
        if ranges.shape != (3,) or not np.all(np.isfinite(ranges) & (ranges >= 0)):
            raise ValueError(f"gyr_range_rad_s {gyr_range_rad_s!r}: expected 3 ranges ≥ 0 rad/s")
        self.rate_hz = float(rate_hz)
        self.settings = s
        self._hde = bool(hde)
        self._ranges = ranges
        det = s.detector
        self._dt_det = 1.0 / self.rate_hz
        self._w = max(1, _round_half_up(det.window_s * self.rate_hz))
        n_trim = int(round(det.trim_s * self.rate_hz)) if det.trim_s > 0 else 0
        self._n_start = max(n_trim, _round_half_up(det.min_run_s * self.rate_hz) - 1, 0)
        g_fixed = det.g if det.g is not None else s.g
        self._det_params = det.core_params(G0 if g_fixed is None else g_fixed)
        self._det_g_fixed = g_fixed is not None
        self._win_acc: deque[np.ndarray] = deque(maxlen=self._w)
        self._win_gyr: deque[np.ndarray] = deque(maxlen=self._w)
        self._run_len = 0
        self._k = 0
        self._t = 0.0
        self._t_last: float | None = None
        self._ins: _core.FootIns | None = None
        self._held: list[tuple[np.ndarray, np.ndarray, float, float, bool, float]] = []
        self._no_rest = False
        self._rest_t: float | None = None
        self._acc_sum = np.zeros(3)
        self._pos = np.zeros(3)
        self._vel = np.zeros(3)
        self._quat = np.array([1.0, 0.0, 0.0, 0.0])
        self._flags = 0
        self._stance = False
        self._stat = math.inf
        #: Gravity, m/s², the INS uses (measured at the initial rest unless ``settings.g``).
        self.g: float | None = None
        #: The held samples that gave tilt, g and the gyroscope bias (None: no rest found).
        self.initial_rest: slice | None = None
        #: The gyroscope bias the INS started with, rad/s (sensor frame).
        self.gyr_bias0: np.ndarray | None = None
        #: How many samples the start-up held (returned as the start) before the INS ran.
        self.start_up_samples = 0

    # -- state -------------------------------------------------------------------------
    @property
    def pos(self) -> np.ndarray:
        """Position after the last sample, m ENU from the start (3,)."""
        return self._pos.copy()

    @property
    def vel(self) -> np.ndarray:
        """Velocity after the last sample, m/s ENU (3,)."""
        return self._vel.copy()

    @property
    def quat_wxyz(self) -> np.ndarray:
        """Orientation after the last sample, [w, x, y, z] sensor → ENU (the tilt of the
        samples so far, yaw 0, during start-up)."""
        return self._quat.copy()

    @property
    def stance(self) -> bool:
        """Whether the last sample got a zero-velocity update."""
        return self._stance

    @property
    def flags(self) -> int:
        """``strapdown.trajectory.FLAG_*`` bits of the last sample."""
        return self._flags

    @property
    def shoe_statistic(self) -> float:
        """The SHOE statistic over the trailing window at the last sample (inf: a sample in
        it was not finite)."""
        return self._stat

    @property
    def initialised(self) -> bool:
        """Whether the start-up is over and the INS runs."""
        return self._ins is not None

    @property
    def latency_s(self) -> float:
        """How long after the foot stops its zero-velocity updates begin, s (at ``rate_hz``)."""
        return (self._w - 1 + self._n_start) / self.rate_hz

    @property
    def gyr_bias(self) -> np.ndarray:
        """Gyroscope bias estimate, rad/s, sensor frame (zeros during start-up)."""
        return np.array(self._ins.gyr_bias) if self._ins is not None else np.zeros(3)

    @property
    def acc_bias(self) -> np.ndarray:
        """Accelerometer bias estimate, m/s², sensor frame (zeros during start-up)."""
        return np.array(self._ins.acc_bias) if self._ins is not None else np.zeros(3)

    @property
    def pos_std(self) -> np.ndarray:
        """1-σ of position, m (east, north, up); zeros during start-up."""
        return np.array(self._ins.pos_std) if self._ins is not None else np.zeros(3)

    # -- stepping ------------------------------------------------------------------------
    def _detect(self, gyr: np.ndarray, acc: np.ndarray) -> tuple[bool, float]:
        """Zero velocity at this sample from the trailing window, and the ZUPT noise m/s."""
        self._win_acc.append(acc)
        self._win_gyr.append(gyr)
        # The kernel's statistic at the last of exactly w samples is the trailing window's.
        stat = float(_core.shoe_statistic(np.array(self._win_acc), np.array(self._win_gyr),
                                          self._dt_det, self._det_params)[-1])
        self._stat = stat
        det = self.settings.detector
        self._run_len = self._run_len + 1 if stat < det.gamma_lo else 0
        zv = self._run_len > self._n_start
        sigma = self.settings.zupt_sigma
        if self.settings.zupt_soft > 0:
            sigma *= max(stat / det.gamma_lo, 1.0) ** (0.5 * self.settings.zupt_soft)
        return zv, sigma

    def update(self, gyr, acc, dt: float | None = None) -> np.ndarray:
        """One sample: ``gyr`` (3,) rad/s and ``acc`` (3,) m/s² in the sensor frame, ``dt`` s
        since the previous sample (None: ``1 / rate_hz``; ignored for the first sample).
        Returns the position (3,) m ENU after it. Non-finite samples are held (the last
        finite one is used, ``FLAG_HELD``) and are never still.

        Raises:
            ValueError: a sample that is not 3 numbers, or ``dt`` not finite and > 0.
        """
        k = self._k
        g = np.asarray(gyr, dtype=np.float64)
        a = np.asarray(acc, dtype=np.float64)
        if g.shape != (3,) or a.shape != (3,):
            raise ValueError(f"FootTracker sample {k}: gyr {g.shape} and acc {a.shape}: "
                             "expected 3 numbers each (rad/s, m/s²)")
        d = self._dt_det if dt is None else float(dt)
        if k == 0:
            d = 0.0  # as the batch: the first sample's interval is unused
        elif not (math.isfinite(d) and d > 0):
            raise ValueError(f"FootTracker sample {k}: dt {dt!r}: expected a finite interval "
                             "> 0 s (time stamps must increase)")
        if d > self.settings.max_gap_s:
            warnings.warn(f"FootTracker sample {k}: a {d:.3f} s gap (> max_gap_s "
                          f"{self.settings.max_gap_s} s): motion across it is not integrated "
                          "and samples are flagged until the next zero-velocity update",
                          NavigationWarning, stacklevel=2)
        self._k += 1
        self._t += d
        zv, sigma = self._detect(g, a)
        if self._ins is None:
            self._held.append((g, a, d, self._t, zv, sigma))
            if np.isfinite(a).all():
                self._acc_sum += a
                self._quat = _tilt_quat(self._acc_sum)
            if zv and self._rest_t is None and self._t <= _REST_START_S:
                self._rest_t = self._t
            # Only a change can end the start-up: the rest ending, its cap, or no rest.
            if (self._rest_t is None and self._t > _REST_START_S) or (
                    self._rest_t is not None
                    and (not zv or self._t - self._rest_t >= 2 * self.settings.init_rest_s)):
                self._start_up(done=False)
            if self._ins is None:
                self._stance = zv
                # Not yet known to be at rest: the start reported may be wrong by the motion.
                self._flags = FLAG_NO_REST if self._rest_t is None else 0
                return self._pos.copy()
        else:
            self._step(g, a, d, zv, sigma)
        return self._pos.copy()

    def _step(self, g, a, d, zv, sigma) -> None:
        assert self._ins is not None
        pos, vel, quat, flags = self._ins.step(g, a, d, sigma if zv else None)
        if self._no_rest and zv:
            self._no_rest = False
        self._pos, self._vel, self._quat = np.array(pos), np.array(vel), np.array(quat)
        self._flags = int(flags) | (FLAG_NO_REST if self._no_rest else 0)
        self._stance = zv

    def _start_up(self, done: bool) -> None:
        """Starts the INS once the initial rest is known (or known to be missing) and runs it
        over the held samples. ``done``: no more samples will come."""
        held = self._held
        t = np.array([h[3] for h in held])
        zv = np.array([h[4] for h in held])
        acc = np.array([h[1] for h in held])
        gyr = np.array([h[0] for h in held])
        s = self.settings
        first = np.flatnonzero(zv)
        rest: slice | None = None
        if len(first) and t[first[0]] - t[0] <= _REST_START_S:
            start = int(first[0])
            after = np.flatnonzero(~zv[start:])
            ended = len(after) > 0
            if not ended and t[-1] - t[start] < 2 * s.init_rest_s and not done:
                return  # still resting, and the batch's cap is not reached yet: wait
            stop = start + int(after[0]) if ended else len(zv)
            ends = t[stop] if stop < len(t) else 2 * t[-1] - t[-2] if len(t) > 1 else t[-1]
            run_s = ends - t[start]
            n = min(_samples_within(t, start, 0.5 * run_s, stop),
                    _samples_within(t, start, s.init_rest_s))
            stop = start + max(1, n)
            ok = np.isfinite(acc[start:stop]).all(1) & np.isfinite(gyr[start:stop]).all(1)
            if stop - start >= max(3, _samples_within(t, start, 0.05)) and ok.any():
                rest = slice(start, stop)
        elif not done and t[-1] - t[0] <= _REST_START_S:
            return  # a rest may still begin within the first 0.1 s
        fin = np.isfinite(acc).all(1) & np.isfinite(gyr).all(1)
        if rest is None:
            early = fin & (t - t[0] < _REST_START_S)
            if not fin.any():
                return  # nothing finite yet to take the tilt from: keep waiting
            acc0, bg0, g = _without_rest(acc[early if early.any() else fin], s)
            self._no_rest = True
            warnings.warn(f"FootTracker: no rest at the start (none within "
                          f"{_REST_START_S} s); tilt from the first samples, gyro bias 0, "
                          f"g = {g:.4f} m/s²: flagged FLAG_NO_REST until the first "
                          "zero-velocity update", NavigationWarning, stacklevel=3)
        else:
            acc0, bg0, g = _from_rest(acc, gyr, rest, s)
        self.g = float(g)
        self.initial_rest = rest
        self.gyr_bias0 = np.asarray(bg0, float)
        self.start_up_samples = len(held)
        if not self._det_g_fixed:
            self._det_params = s.detector.core_params(self.g)
        params = s.core_params(self.g, False)
        if not self._hde:
            params["hde_sigma"] = 0.0
        for ax, r in zip("xyz", self._ranges, strict=True):
            params[f"gyr_range_{ax}"] = float(r)
        q0 = _tilt_quat(acc0)
        self._ins = _core.FootIns(params, (0.0, 0.0, 0.0), tuple(float(x) for x in q0),
                                  tuple(float(x) for x in bg0))
        self._held = []
        for g_, a_, d_, _, zv_, sig_ in held:
            self._step(g_, a_, d_, zv_, sig_)

    def flush(self) -> None:
        """Ends the start-up with the samples held so far (e.g. a recording that ends during
        its first rest); a no-op once the INS runs."""
        if self._ins is None and self._held:
            self._start_up(done=True)

    def run(self, gyr, acc, t) -> Trajectory:
        """Feeds ``gyr`` (N, 3) rad/s, ``acc`` (N, 3) m/s² at times ``t`` (N,) s through
        :meth:`update` one sample at a time (the first sample's interval is taken from the
        previous ``run``'s last time, else ``1 / rate_hz``) and returns what each returned:
        a :class:`Trajectory` (``mode="foot"``, ``zupt`` the stance flags,
        ``meta["shoe_statistic"]``)."""
        gyr = np.asarray(gyr, np.float64)
        acc = np.asarray(acc, np.float64)
        t = np.asarray(t, np.float64)
        if gyr.ndim != 2 or gyr.shape[1:] != (3,) or acc.shape != gyr.shape \
                or t.shape != (len(gyr),):
            raise ValueError(f"FootTracker.run: gyr {gyr.shape}, acc {acc.shape}, t {t.shape}: "
                             "expected (N, 3), (N, 3), (N,)")
        n = len(t)
        pos, vel = np.zeros((n, 3)), np.zeros((n, 3))
        quat = np.zeros((n, 4))
        zupt = np.zeros(n, bool)
        flags = np.zeros(n, np.uint8)
        stat = np.zeros(n)
        for k in range(n):
            prev = t[k - 1] if k else self._t_last
            pos[k] = self.update(gyr[k], acc[k], None if prev is None else t[k] - prev)
            vel[k], quat[k], zupt[k], flags[k] = self._vel, self._quat, self._stance, self._flags
            stat[k] = self._stat
        if n:
            self._t_last = float(t[-1])
        return Trajectory(t=t, pos=pos, vel=vel, quat_wxyz=quat, zupt=zupt, flags=flags,
                          mode="foot", source="FootTracker",
                          meta=dict(shoe_statistic=stat, latency_s=self.latency_s, g=self.g,
                                    initial_rest=self.initial_rest))
