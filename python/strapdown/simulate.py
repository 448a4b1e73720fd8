"""IMU simulator with exact ground truth (issue 4): motions × error models → a Recording.

A :class:`Motion` is a continuous sensor pose: orientation ``q(t)`` (sensor → ENU), body-frame
angular rate, position and navigation-frame acceleration, all analytic (piecewise geodesic
rotations with a quintic smooth-step, or cubic splines), so the rate and acceleration are exact
derivatives of the pose. An :class:`ImuModel` holds the error model of the three sensors.
:func:`simulate` samples the motion at ``rate`` Hz and applies the errors with a seeded random
generator; the returned :class:`~strapdown.Recording` carries the truth (``truth.quat_wxyz``,
``truth.pos``) and the model's true parameters in ``truth.extra``.

Units: s, rad/s, m/s² (specific force, +g up at rest), µT, m. White-noise densities are given
per √Hz (gyro rad/s/√Hz is the angle random walk in rad/√s; use :func:`arw_from_deg_sqrt_h`
for the datasheet's °/√h and :func:`density_from_ug_sqrt_hz` for µg/√Hz).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation, RotationSpline

from .recording import Checkpoints, Recording, Truth

__all__ = ["IMU_MODELS", "ImuModel", "MagModel", "Motion", "RigRecording", "SensorModel",
           "arw_from_deg_sqrt_h", "density_from_dps_sqrt_hz", "density_from_ug_sqrt_hz",
           "imu_model", "simulate", "simulate_rig"]

G0 = 9.80665


def arw_from_deg_sqrt_h(arw: float) -> float:
    """Angle random walk °/√h → noise density rad/s/√Hz (= rad/√s)."""
    return float(np.radians(arw) / 60.0)


def density_from_dps_sqrt_hz(d: float) -> float:
    """Gyro noise density (°/s)/√Hz → rad/s/√Hz."""
    return float(np.radians(d))


def density_from_ug_sqrt_hz(d: float) -> float:
    """Accelerometer noise density µg/√Hz → (m/s²)/√Hz."""
    return float(d * 1e-6 * G0)


def _wxyz(r: Rotation) -> np.ndarray:
    return np.roll(r.as_quat(), 1, axis=-1)


def _rot(q_wxyz: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.roll(np.asarray(q_wxyz, float), -1, axis=-1))


# --------------------------------------------------------------------------------- motions

@dataclass
class Motion:
    """A continuous pose over ``[0, duration]`` s.

    ``evaluate(t)`` returns ``(quat_wxyz (N,4), gyr_true (N,3) rad/s body frame, pos (N,3) m ENU,
    acc_nav (N,3) m/s² ENU)``; ``static(t)`` marks samples at rest (N,) bool.
    """

    duration: float
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    static: Callable[[np.ndarray], np.ndarray]
    name: str = "motion"
    #: Sparse reference points of the scenario (times on the motion's clock, s), copied into
    #: the simulated recordings' ``truth.checkpoints``; None for none.
    checkpoints: Checkpoints | None = None

    @classmethod
    def static_poses(cls, quat_wxyz, *, hold: float = 3.0, move: float = 1.5,
                     name: str = "static poses") -> Motion:
        """Rest at each orientation ``quat_wxyz`` (K,4) for ``hold`` s, turning between them on
        the shortest arc in ``move`` s with zero rate and angular acceleration at both ends."""
        return _geodesic(np.atleast_2d(np.asarray(quat_wxyz, float)), hold, move, name)

    @classmethod
    def rotation_sequence(cls, kind: str = "sphere", n: int = 40, *, hold: float = 0.0,
                          move: float = 1.0, tilt_deg: float = 45.0, wobble_deg: float = 0.0,
                          field_dir=(0.0, 0.5, -0.8660254037844386), seed: int = 0) -> Motion:
        """Turn through ``n`` attitudes (ordered as a nearest-neighbour tour, as a hand would):

        - ``"sphere"``: uniformly random orientations (every direction in the sensor frame);
        - ``"tilt_band"``: roll and pitch uniform in ±``tilt_deg``, any yaw;
        - ``"cap"``: random orientations for which the unit field ``field_dir`` (ENU) stays in
          one hemisphere of the sensor frame (its sensor-z component ≤ 0);
        - ``"planar"``: yaw only, level (plus roll/pitch noise of ``wobble_deg``).
        """
        rng = np.random.default_rng(seed)
        if n < 2:
            raise ValueError(f"rotation_sequence: n must be ≥ 2, got {n}")
        if kind == "sphere":
            r = Rotation.random(n, random_state=rng)
        elif kind == "tilt_band":
            rp = rng.uniform(-1, 1, (n, 2)) * np.radians(tilt_deg)
            y = rng.uniform(-np.pi, np.pi, n)
            r = Rotation.from_euler("ZYX", np.column_stack([y, rp[:, 1], rp[:, 0]]))
        elif kind == "cap":
            b = np.asarray(field_dir, float) / np.linalg.norm(field_dir)
            keep: list[Rotation] = []
            while len(keep) < n:
                c = Rotation.random(4 * n, random_state=rng)
                ok = c.inv().apply(b)[:, 2] <= 0
                keep.extend(c[ok][: n - len(keep)])
            r = Rotation.concatenate(keep)
        elif kind == "planar":
            y = np.linspace(-np.pi, np.pi, n, endpoint=False) + rng.uniform(0, 0.1)
            w = rng.normal(0, np.radians(wobble_deg), (n, 2)) if wobble_deg else np.zeros((n, 2))
            r = Rotation.from_euler("ZYX", np.column_stack([y, w[:, 1], w[:, 0]]))
            return _geodesic(_wxyz(r), hold, move, f"rotation sequence ({kind})")
        else:
            raise ValueError(f"rotation_sequence: unknown kind {kind!r}; expected sphere, "
                             "tilt_band, cap or planar")
        order = _tour(r)
        return _geodesic(_wxyz(r[order]), hold, move, f"rotation sequence ({kind})")

    @classmethod
    def trajectory(cls, t, pos, quat_wxyz, *, name: str = "trajectory") -> Motion:
        """Positions (K,3) m ENU and orientations (K,4) at times ``t`` (K,) s, made smooth: a
        cubic spline through the positions (zero velocity at both ends) and scipy's
        ``RotationSpline`` through the orientations; rate and acceleration are their exact
        derivatives."""
        t = np.asarray(t, float)
        pos = np.asarray(pos, float)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("trajectory: t must be (K,) strictly increasing with K ≥ 2")
        if pos.shape != (len(t), 3) or np.shape(quat_wxyz) != (len(t), 4):
            raise ValueError(f"trajectory: pos must be ({len(t)}, 3) and quat_wxyz "
                             f"({len(t)}, 4), got {pos.shape} and {np.shape(quat_wxyz)}")
        ps = CubicSpline(t - t[0], pos, bc_type="clamped")
        rs = RotationSpline(t - t[0], _rot(quat_wxyz))
        dur = float(t[-1] - t[0])

        def evaluate(tt):
            tt = np.clip(tt, 0.0, dur)
            return _wxyz(rs(tt)), rs(tt, 1), ps(tt), ps(tt, 2)

        def static(tt):
            q, w, _, a = evaluate(tt)
            return (np.linalg.norm(w, axis=1) < 1e-9) & (np.linalg.norm(a, axis=1) < 1e-9)

        return cls(dur, evaluate, static, name)

    @classmethod
    def report_walk(cls, *, length_m: float = 5.5, width_m: float = 2.4,
                    speed_m_s: float = 1.0, turn_speed_m_s: float = 0.35,
                    corner_radius_m: float = 0.3, rest_s: float = 3.0,
                    step_length_m: float = 0.55, bounce_m: float = 0.02,
                    sway_deg: float = 3.0) -> Motion:
        """The report's 2-D walk (§4.3.1) with a hand-carried board, level, x forward.

        A loop around a ``length_m`` × ``width_m`` rectangle (north ``length_m``, east
        ``width_m``, south, west back to the start) at ``speed_m_s`` m/s, slowing to
        ``turn_speed_m_s`` m/s at the three checkpoints where the user turns (corners rounded
        with ``corner_radius_m`` m), with ``rest_s`` s standing still at both ends. Gait:
        steps of ``step_length_m`` m; vertical bounce ±``bounce_m`` m at the step frequency,
        lateral sway ±``bounce_m`` m and roll/yaw wobble ±``sway_deg``° at half of it, pitch
        wobble ±``sway_deg``·2/3 ° at the step frequency, all fading out with the speed.
        ``checkpoints`` holds where the three corners are passed (the middle of each rounded
        corner, m, ENU from the start) and when (s).
        """
        corners = np.array([[0.0, 0.0], [0.0, length_m], [width_m, length_m], [width_m, 0.0],
                            [0.0, 0.0]])
        return _walk_motion(corners, speed_m_s, turn_speed_m_s, corner_radius_m,
                            rest_s, step_length_m, bounce_m, sway_deg,
                            "report walk (2-D loop)")

    @classmethod
    def report_stairs(cls, *, steps: int = 12, rise_m: float = 0.17, run_m: float = 0.28,
                      flat_m: float = 1.0, speed_m_s: float = 1.0,
                      stair_speed_m_s: float = 0.5, rest_s: float = 3.0,
                      bounce_m: float = 0.015, sway_deg: float = 3.0) -> Motion:
        """The report's 3-D trajectory (§4.3.2): a straight walk north down a flight of
        ``steps`` stairs of ``rise_m`` m rise and ``run_m`` m run, with ``flat_m`` m of level
        floor before and after, carried by hand (board level, x forward).

        ``speed_m_s`` m/s on the flat, ``stair_speed_m_s`` m/s (horizontal) on the stairs;
        the height follows the stairs' slope with rounded ends (the body does not drop at
        the edges) plus a ±``bounce_m`` m bounce per step; ``rest_s`` s at rest at both ends.
        Wobble as :meth:`report_walk`.
        """
        if steps < 1 or rise_m < 0 or run_m <= 0 or flat_m < 0:
            raise ValueError(f"report_stairs: need steps ≥ 1, rise_m ≥ 0, run_m > 0, "
                             f"flat_m ≥ 0; got {steps}, {rise_m}, {run_m}, {flat_m}")
        y = np.array([0.0, flat_m, flat_m + steps * run_m, 2 * flat_m + steps * run_m])
        return _stairs_motion(y, rise_m / run_m, speed_m_s, stair_speed_m_s, rest_s, run_m,
                              bounce_m, sway_deg)


def _tour(r: Rotation) -> np.ndarray:
    """Greedy nearest-neighbour order of rotations (short turns between keys)."""
    n = len(r)
    left = list(range(1, n))
    order = [0]
    while left:
        d = (r[left].inv() * r[order[-1]]).magnitude()
        order.append(left.pop(int(np.argmin(d))))
    return np.array(order)


def _smooth(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quintic smooth step and its derivative: zero rate and acceleration at both ends."""
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    ds = 30 * tau ** 2 * (1 - tau) ** 2
    return s, ds


def _geodesic(keys: np.ndarray, hold: float, move: float, name: str) -> Motion:
    if keys.ndim != 2 or keys.shape[1] != 4 or len(keys) < 1:
        raise ValueError(f"static_poses: quat_wxyz must be (K, 4), got {keys.shape}")
    if hold < 0 or move <= 0 or (hold == 0 and len(keys) == 1):
        raise ValueError(f"static_poses: need hold ≥ 0 and move > 0, got hold={hold}, "
                         f"move={move}")
    rk = _rot(keys)
    rel = (rk[:-1].inv() * rk[1:]).as_rotvec()  # body-frame turn from key i to key i+1
    k = len(keys)
    seg = hold + move
    dur = k * hold + (k - 1) * move

    def split(tt):
        tt = np.clip(np.asarray(tt, float), 0.0, dur)
        i = np.minimum((tt // seg).astype(int), k - 1)
        u = tt - i * seg - hold  # time into the move after hold i (negative: holding)
        moving = (u > 0) & (i < k - 1)
        tau = np.where(moving, np.clip(u / move, 0, 1), 0.0)
        return i, moving, tau

    def evaluate(tt):
        i, moving, tau = split(tt)
        s, ds = _smooth(tau)
        j = np.minimum(i, k - 2) if k > 1 else i
        rv = rel[j] if k > 1 else np.zeros((len(i), 3))
        rv = np.where(moving[:, None], rv, 0.0)
        q = rk[i] * Rotation.from_rotvec(rv * s[:, None])
        w = rv * (ds / move)[:, None]
        z = np.zeros((len(i), 3))
        return _wxyz(q), w, z, z.copy()

    def static(tt):
        return ~split(tt)[1]

    return Motion(dur, evaluate, static, name)


# ---------------------------------------------------------------------- the report's scenarios

#: Knot rate of the scenario splines, Hz: far above the gait's few Hz, well below the IMUs'.
_KNOT_HZ = 50.0


def _rounded_path(corners: np.ndarray, radius: float, ds: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (M,2) every ``ds`` m along a polyline with circular-arc corners of ``radius`` m,
    their arc length (M,) m and the arc length at the middle of each inner corner."""
    pts, marks = [corners[0]], []
    for k in range(1, len(corners) - 1):
        a, b, c = corners[k - 1], corners[k], corners[k + 1]
        u, v = (b - a) / np.linalg.norm(b - a), (c - b) / np.linalg.norm(c - b)
        turn = np.arctan2(u[0] * v[1] - u[1] * v[0], u @ v)
        cut = min(radius * np.tan(abs(turn) / 2), 0.45 * np.linalg.norm(b - a),
                  0.45 * np.linalg.norm(c - b))
        r = cut / np.tan(abs(turn) / 2) if turn else 0.0
        p0 = b - u * cut
        normal = np.sign(turn) * np.array([-u[1], u[0]])
        centre = p0 + normal * r
        ang = np.linspace(0, turn, max(16, int(abs(turn) * r / 0.002)) | 1)
        start = p0 - centre
        arc = centre + np.column_stack([np.cos(ang) * start[0] - np.sin(ang) * start[1],
                                        np.sin(ang) * start[0] + np.cos(ang) * start[1]])
        pts.extend(arc)
        marks.append(len(pts) - (len(ang) + 1) // 2)
    pts.append(corners[-1])
    xy = np.array(pts)
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    xy = xy[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    mark_s = s[np.cumsum(keep)[np.array(marks, int)] - 1] if marks else np.zeros(0)
    fine = _arc_grid(s[-1], ds)
    return np.column_stack([np.interp(fine, s, xy[:, 0]), np.interp(fine, s, xy[:, 1])]), \
        fine, mark_s


def _arc_grid(total: float, ds: float, accel: float = 0.8) -> np.ndarray:
    """Arc lengths every ``ds`` m, denser near both ends where the walk starts and stops with
    ``accel`` m/s² (5 ms apart there, so that s(t) interpolates smoothly from rest)."""
    tau = np.arange(0.0, np.sqrt(2 * ds / accel) * 4, 0.005)
    ends = 0.5 * accel * tau ** 2
    grid = np.concatenate([np.arange(0.0, total, ds), ends, total - ends, [total]])
    return np.unique(np.clip(grid, 0.0, total))


def _time_of_arc(s: np.ndarray, v: np.ndarray, accel: float) -> np.ndarray:
    """Time (s) at arc lengths ``s`` for the speed profile ``v(s)`` (m/s), limited by starting
    and stopping with ``accel`` m/s² (v = √(2·a·s) near the ends, so the time stays finite).
    Intervals where that limit holds are integrated exactly (1/v is singular there)."""
    total, c = s[-1], 1e-6
    up, down = np.sqrt(2 * accel * s + c), np.sqrt(2 * accel * (total - s) + c)
    vv = np.minimum(v, np.minimum(up, down))
    dt = 0.5 * (1 / vv[1:] + 1 / vv[:-1]) * np.diff(s)
    lim_up = (up <= v) & (up <= down)
    lim_down = (down <= v) & (down < up)
    dt = np.where(lim_up[1:] & lim_up[:-1], np.diff(up) / accel, dt)
    dt = np.where(lim_down[1:] & lim_down[:-1], -np.diff(down) / accel, dt)
    return np.concatenate([[0.0], np.cumsum(dt)])


def _gait_motion(t_walk: np.ndarray, xy: np.ndarray, z: np.ndarray, s: np.ndarray,
                 speed: np.ndarray, cruise: float, step_length: np.ndarray, bounce: float,
                 sway_deg: float, rest: float, name: str,
                 checkpoints: Checkpoints | None) -> Motion:
    """Knots at ``_KNOT_HZ`` of a walk (arc-length samples ``s`` at times ``t_walk``) with gait
    bounce/sway/wobble, resting ``rest`` s before and after, as a smooth Motion."""
    tk = np.arange(0.0, t_walk[-1], 1.0 / _KNOT_HZ)
    tk = np.append(tk, t_walk[-1])
    sk = np.interp(tk, t_walk, s)
    px, py = np.interp(sk, s, xy[:, 0]), np.interp(sk, s, xy[:, 1])
    pz = np.interp(sk, s, z)
    # Heading of the path (yaw from east, counter-clockwise) from the unsmoothed tangent.
    dx, dy = np.gradient(xy[:, 0], s), np.gradient(xy[:, 1], s)
    # Smoothed over a few cm: a walker does not turn in steps, and a heading with kinks
    # would give the angular acceleration spikes.
    yaw_path = gaussian_filter1d(np.unwrap(np.arctan2(dy, dx)), 6.0, mode="nearest")
    yaw = np.interp(sk, s, yaw_path)
    # The wobble fades with the speed actually walked (the profile limited by starting and
    # stopping), so the board is still at both ends.
    walked = np.gradient(s, t_walk)
    fade = np.clip(np.interp(sk, s, np.minimum(speed, walked)) / cruise, 0.0, 1.0)
    # Steps counted along the path: the gait's phase follows the distance walked.
    step_no = np.cumsum(np.concatenate([[0.0], np.diff(sk) / np.interp(sk, s, step_length)[1:]]))
    ph = 2 * np.pi * step_no
    sway = np.radians(sway_deg)
    lat = bounce * fade * np.sin(ph / 2)
    pos = np.column_stack([px - np.sin(yaw) * lat, py + np.cos(yaw) * lat,
                           pz + bounce * fade * np.cos(ph)])
    roll = sway * fade * np.sin(ph / 2 + 0.5)
    pitch = (2 / 3) * sway * fade * np.sin(ph + 1.0)
    yaw = yaw + sway * fade * np.sin(ph / 2 + 2.0)
    r = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]))
    n_rest = int(round(rest * _KNOT_HZ))
    if n_rest:
        tr = np.arange(1, n_rest + 1) / _KNOT_HZ
        tk = np.concatenate([tk[0] - tr[::-1], tk, tk[-1] + tr]) + rest
        pos = np.concatenate([np.repeat(pos[:1], n_rest, 0), pos, np.repeat(pos[-1:], n_rest, 0)])
        r = Rotation.concatenate([r[[0] * n_rest], r, r[[-1] * n_rest]])
        if checkpoints is not None:
            checkpoints.t = checkpoints.t + rest
    tk -= tk[0]
    m = Motion.trajectory(tk, pos, _wxyz(r), name=name)
    m.checkpoints = checkpoints
    return m


def _walk_motion(corners: np.ndarray, speed: float, turn_speed: float,
                 radius: float, rest: float, step_length: float, bounce: float,
                 sway_deg: float, name: str) -> Motion:
    if not (0 < turn_speed <= speed) or radius <= 0 or rest < 0 or step_length <= 0:
        raise ValueError(f"report_walk: need 0 < turn_speed_m_s ≤ speed_m_s, "
                         f"corner_radius_m > 0, rest_s ≥ 0, step_length_m > 0; got "
                         f"{turn_speed}, {speed}, {radius}, {rest}, {step_length}")
    xy, s, marks = _rounded_path(corners, radius, 0.005)
    # Slow down around each checkpoint (a Gaussian dip of 0.8 m 1σ along the path).
    dip = np.zeros_like(s)
    for m in marks:
        dip = np.maximum(dip, np.exp(-0.5 * ((s - m) / 0.8) ** 2))
    v = speed - (speed - turn_speed) * dip
    t = _time_of_arc(s, v, 0.8)
    cp_t = np.interp(marks, s, t)
    # A checkpoint is where the walker passes the corner: the middle of its rounded arc.
    cp_xy = np.column_stack([np.interp(marks, s, xy[:, 0]), np.interp(marks, s, xy[:, 1])])
    cps = Checkpoints(t=cp_t, pos=np.column_stack([cp_xy, np.zeros(len(marks))]),
                      frame="enu-local")
    return _gait_motion(t, xy, np.zeros_like(s), s, v, speed,
                        np.full_like(s, step_length), bounce, sway_deg, rest, name, cps)


def _stairs_motion(y_marks: np.ndarray, slope: float, speed: float, stair_speed: float,
                   rest: float, run: float, bounce: float, sway_deg: float) -> Motion:
    if not (0 < stair_speed <= speed) or rest < 0:
        raise ValueError(f"report_stairs: need 0 < stair_speed_m_s ≤ speed_m_s and rest_s ≥ 0, "
                         f"got {stair_speed}, {speed}, {rest}")
    s = _arc_grid(y_marks[-1], 0.005)
    xy = np.column_stack([np.zeros_like(s), s])

    def ramp(u: np.ndarray, w: float) -> np.ndarray:  # a smooth 0 → L ramp, corners ≈ w m
        length = y_marks[2] - y_marks[1]
        return w * (np.logaddexp(0, (u - y_marks[1]) / w)
                    - np.logaddexp(0, (u - y_marks[1] - length) / w))

    z = -slope * ramp(s, 0.15)
    on_stairs = np.clip(np.gradient(ramp(s, 0.15), s), 0.0, 1.0)
    v = speed - (speed - stair_speed) * on_stairs
    step_length = 0.55 - (0.55 - run) * on_stairs
    t = _time_of_arc(s, v, 0.8)
    return _gait_motion(t, xy, z, s, v, speed, step_length, bounce, sway_deg, rest,
                        "report stairs (straight, downstairs)", None)


# ------------------------------------------------------------------------------ error models

@dataclass
class SensorModel:
    """Error model of one triad, in its unit (rad/s or m/s² or µT).

    reading = quantise(saturate((I + misalignment) · diag(1 + scale) · x + bias(t) + noise)),
    with bias(t) = ``bias`` + a random walk of ``bias_random_walk`` unit/√s + a first-order
    Gauss–Markov process of 1σ ``bias_instability`` and correlation time ``bias_tau`` s.
    ``noise_density`` is white noise in unit/√Hz (per-sample σ = density·√rate), ``noise_rms``
    a per-sample σ independent of the rate (what magnetometer datasheets give). ``range`` is
    the full scale (±, unit), ``resolution`` the LSB (unit), 0 for none.
    """

    noise_density: float = 0.0
    noise_rms: float = 0.0
    bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    bias_random_walk: float = 0.0
    bias_instability: float = 0.0
    bias_tau: float = 100.0
    scale: np.ndarray = field(default_factory=lambda: np.zeros(3))
    misalignment: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    range: float = np.inf
    resolution: float = 0.0

    def matrix(self) -> np.ndarray:
        """The sensing matrix (I + misalignment) · diag(1 + scale)."""
        return (np.eye(3) + np.asarray(self.misalignment, float)) @ np.diag(
            1.0 + np.asarray(self.scale, float))

    def params(self) -> dict:
        return {"bias": np.asarray(self.bias, float).copy(),
                "scale": np.asarray(self.scale, float).copy(),
                "misalignment": np.asarray(self.misalignment, float).copy(),
                "matrix": self.matrix(), "noise_density": self.noise_density,
                "noise_rms": self.noise_rms, "bias_random_walk": self.bias_random_walk,
                "bias_instability": self.bias_instability, "bias_tau": self.bias_tau,
                "range": self.range, "resolution": self.resolution}


@dataclass
class MagModel(SensorModel):
    """Magnetometer: reading = soft_iron · B_sensor + hard_iron (+ the SensorModel errors,
    usually only noise and quantisation). ``soft_iron`` (3,3) may be any matrix (not only
    symmetric); ``hard_iron`` (3,) µT."""

    hard_iron: np.ndarray = field(default_factory=lambda: np.zeros(3))
    soft_iron: np.ndarray = field(default_factory=lambda: np.eye(3))

    def params(self) -> dict:
        p = super().params()
        p.update(hard_iron=np.asarray(self.hard_iron, float).copy(),
                 soft_iron=np.asarray(self.soft_iron, float).copy())
        return p


@dataclass
class ImuModel:
    """A whole IMU: ``acc``, ``gyr`` and optional ``mag`` models and the site: gravity ``g``
    m/s², field strength ``field_uT`` µT, dip (inclination, positive down) ``dip_deg`` and
    declination ``declination_deg`` (east of north)."""

    name: str = "ideal"
    acc: SensorModel = field(default_factory=SensorModel)
    gyr: SensorModel = field(default_factory=SensorModel)
    mag: MagModel | None = field(default_factory=MagModel)
    g: float = G0
    field_uT: float = 50.0
    dip_deg: float = 60.0
    declination_deg: float = 0.0

    def field_enu(self) -> np.ndarray:
        """The local field in ENU, µT."""
        d, i = np.radians(self.declination_deg), np.radians(self.dip_deg)
        return self.field_uT * np.array([np.cos(i) * np.sin(d), np.cos(i) * np.cos(d),
                                         -np.sin(i)])


def _lsm9ds1() -> ImuModel:
    # ST LSM9DS1 datasheet (DocID025715): acc ±2 g at 0.061 mg/LSB, zero-g ±90 mg; gyro ±245 dps
    # at 8.75 mdps/LSB; mag ±4 gauss at 0.14 mgauss/LSB. Noise densities are not in the
    # datasheet: typical figures of this part class are assumed. Gyro offsets: report §4.2.2
    # (read as rad/s, the CircuitPython driver's unit).
    return ImuModel(
        "LSM9DS1",
        acc=SensorModel(noise_density=density_from_ug_sqrt_hz(200.0),
                        bias=np.array([0.04, -0.06, 0.08]) * G0,
                        scale=np.array([0.02, -0.015, 0.01]),
                        range=2 * G0, resolution=0.061e-3 * G0),
        gyr=SensorModel(noise_density=density_from_dps_sqrt_hz(0.02),
                        bias=np.array([0.0771, 0.0842, 0.1717]),
                        bias_instability=np.radians(10.0 / 3600),
                        range=np.radians(245.0), resolution=np.radians(8.75e-3)),
        mag=MagModel(noise_rms=0.3, resolution=0.014, range=400.0,
                     hard_iron=np.array([12.0, -20.0, 35.0]),
                     soft_iron=np.array([[1.02, 0.03, -0.01], [0.01, 0.97, 0.02],
                                         [-0.02, 0.01, 1.01]])))


def _icm20948() -> ImuModel:
    # TDK ICM-20948 datasheet (DS-000189): gyro noise 0.015 dps/√Hz, ±250 dps at 131 LSB/dps;
    # acc noise 230 µg/√Hz, ±2 g at 16384 LSB/g; AK09916 mag 0.15 µT/LSB, ±4900 µT.
    # Gyro offsets: report §4.2.2.
    return ImuModel(
        "ICM-20948",
        acc=SensorModel(noise_density=density_from_ug_sqrt_hz(230.0),
                        bias=np.array([0.025, -0.02, 0.03]) * G0,
                        scale=np.array([0.01, 0.005, -0.01]),
                        range=2 * G0, resolution=G0 / 16384),
        gyr=SensorModel(noise_density=density_from_dps_sqrt_hz(0.015),
                        bias=np.array([0.0032, -0.0185, -0.0122]),
                        bias_instability=np.radians(5.0 / 3600),
                        range=np.radians(250.0), resolution=np.radians(1 / 131.0)),
        mag=MagModel(noise_rms=0.3, resolution=0.15, range=4900.0,
                     hard_iron=np.array([-25.0, 8.0, -14.0]),
                     soft_iron=np.array([[0.98, -0.02, 0.01], [0.02, 1.03, 0.0],
                                         [0.01, 0.02, 0.99]])))


def _bno055() -> ImuModel:
    # Bosch BNO055 datasheet (BST-BNO055-DS000): acc noise 150 µg/√Hz, ±4 g, output 0.01 m/s²;
    # gyro noise 0.014 dps/√Hz, ±2000 dps, output 1/16 dps; mag output 1/16 µT (≈0.6 µT rms
    # noise assumed). Gyro offsets: report §4.2.2.
    return ImuModel(
        "BNO055",
        acc=SensorModel(noise_density=density_from_ug_sqrt_hz(150.0),
                        bias=np.array([0.02, 0.03, -0.04]) * G0,
                        scale=np.array([0.005, -0.01, 0.01]),
                        range=4 * G0, resolution=0.01),
        gyr=SensorModel(noise_density=density_from_dps_sqrt_hz(0.014),
                        bias=np.array([0.0037, -0.0154, -0.01225]),
                        bias_instability=np.radians(5.0 / 3600),
                        range=np.radians(2000.0), resolution=np.radians(1 / 16.0)),
        mag=MagModel(noise_rms=0.6, resolution=1 / 16.0, range=1300.0,
                     hard_iron=np.array([5.0, 30.0, -10.0]),
                     soft_iron=np.array([[1.01, 0.0, 0.02], [0.0, 0.99, -0.01],
                                         [0.02, -0.01, 1.0]])))


#: Ready models of the report's three IMUs (datasheet noise/range/LSB, report §4.2.2 gyro offsets).
IMU_MODELS: dict[str, Callable[[], ImuModel]] = {
    "LSM9DS1": _lsm9ds1, "ICM-20948": _icm20948, "BNO055": _bno055, "ideal": ImuModel}


def imu_model(name: str, **changes) -> ImuModel:
    """A fresh ready model by name (``LSM9DS1``, ``ICM-20948``, ``BNO055``, ``ideal``), with
    fields replaced by ``changes`` (e.g. ``g=9.75``)."""
    key = {k.lower().replace("-", ""): k for k in IMU_MODELS}.get(name.lower().replace("-", ""))
    if key is None:
        raise ValueError(f"imu_model: unknown model {name!r}; known: {', '.join(IMU_MODELS)}")
    return replace(IMU_MODELS[key](), **changes)


_by_name = imu_model  # simulate()'s parameter of the same name shadows the function


# -------------------------------------------------------------------------------- simulator

def _bias_series(m: SensorModel, n: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    b = np.broadcast_to(np.asarray(m.bias, float), (n, 3)).copy()
    if m.bias_random_walk > 0:
        b += np.cumsum(rng.normal(0, m.bias_random_walk * np.sqrt(dt), (n, 3)), axis=0)
    if m.bias_instability > 0:
        a = np.exp(-dt / m.bias_tau)
        w = rng.normal(0, m.bias_instability * np.sqrt(1 - a * a), (n, 3))
        w[0] = rng.normal(0, m.bias_instability, 3)  # start in the stationary distribution
        b += lfilter([1.0], [1.0, -a], w, axis=0)  # gm[k] = a·gm[k-1] + w[k]
    return b


def _sense(x: np.ndarray, m: SensorModel, rate: float, rng: np.random.Generator
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = len(x)
    bias = _bias_series(m, n, 1.0 / rate, rng)
    sigma = np.hypot(m.noise_density * np.sqrt(rate), m.noise_rms)
    y = x @ m.matrix().T + bias + (rng.normal(0, sigma, (n, 3)) if sigma > 0 else 0.0)
    sat = np.abs(y) > m.range
    y = np.clip(y, -m.range, m.range)
    if m.resolution > 0:
        y = np.round(y / m.resolution) * m.resolution
    return y, bias, sat


def simulate(motion: Motion, imu_model: ImuModel | str, rate: float, *, seed: int = 0,
             duration: float | None = None) -> Recording:
    """Sample ``motion`` at ``rate`` Hz through ``imu_model`` (an :class:`ImuModel` or a ready
    model's name) and return a :class:`~strapdown.Recording` with exact truth.

    ``truth.quat_wxyz`` (N,4) sensor → ENU, ``truth.pos`` (N,3) m ENU, ``truth.movement`` the
    moving samples; ``truth.extra`` holds the error-free signals (``gyr_true``, ``acc_true``,
    ``mag_true``), the bias series (``gyr_bias``, ``acc_bias``), the per-sensor true
    parameters (``"acc"``, ``"gyr"``, ``"mag"`` dicts: bias, scale, misalignment, matrix,
    hard_iron, soft_iron, noise...), ``g``, ``field_enu_uT``, ``dip_deg``, ``static`` and
    ``saturated`` masks. The same ``seed`` gives the same recording.
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"simulate: motion must be a Motion (e.g. Motion.rotation_sequence("
                        f"'sphere'), Motion.report_walk()), got {type(motion).__name__} "
                        f"{motion!r:.40}")
    m = _by_name(imu_model) if isinstance(imu_model, str) else imu_model
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"simulate: rate must be a positive number of Hz, got {rate}")
    dur = motion.duration if duration is None else float(duration)
    if not (np.isfinite(dur) and dur >= 0):
        # a negative span would return an empty recording without a word
        raise ValueError(f"simulate: duration must be a finite number of s >= 0, got {duration}")
    n = int(np.floor(dur * rate + 1e-9)) + 1
    return _simulate_at(motion, m, np.arange(n) / rate, rate, seed)


def _simulate_at(motion: Motion, m: ImuModel, t: np.ndarray, rate: float, seed: int
                 ) -> Recording:
    """:func:`simulate` at the sample instants ``t`` (s, on the motion's clock); ``rate`` Hz
    sets the per-sample noise σ (density·√rate)."""
    n = len(t)
    rng = np.random.default_rng(seed)
    q, w, pos, acc_nav = motion.evaluate(t)
    rot = _rot(q)
    f_true = rot.inv().apply(acc_nav + np.array([0.0, 0.0, m.g]))
    gyr, gyr_bias, gyr_sat = _sense(w, m.gyr, rate, rng)
    acc, acc_bias, acc_sat = _sense(f_true, m.acc, rate, rng)
    extra = {"gyr_true": w, "acc_true": f_true, "gyr_bias": gyr_bias, "acc_bias": acc_bias,
             "acc": m.acc.params(), "gyr": m.gyr.params(), "g": m.g, "dip_deg": m.dip_deg,
             "field_uT": m.field_uT, "field_enu_uT": m.field_enu(),
             "static": motion.static(t), "seed": seed}
    mag = None
    sat = gyr_sat | acc_sat
    if m.mag is not None:
        b_true = rot.inv().apply(m.field_enu())
        x = b_true @ np.asarray(m.mag.soft_iron, float).T + np.asarray(m.mag.hard_iron, float)
        mag, _, mag_sat = _sense(x, m.mag, rate, rng)
        sat = sat | mag_sat
        extra.update(mag_true=b_true, mag=m.mag.params())
    extra["saturated"] = sat.any(axis=1)
    truth = Truth(quat_wxyz=q, quat_valid=np.ones(n, bool), pos=pos, pos_valid=np.ones(n, bool),
                  pos_frame="enu-local", movement=~extra["static"], extra=extra,
                  checkpoints=motion.checkpoints)
    return Recording(t=t, gyr=gyr, acc=acc, mag=mag, sensor=m.name,
                     source=f"simulate:{motion.name}", truth=truth,
                     meta={"simulated": True, "seed": seed, "rate_hz": rate,
                           "motion": motion.name,
                           # A model with a gyro offset is an uncalibrated sensor.
                           "gyr_calibrated": not np.any(np.asarray(m.gyr.bias, float))})


# ------------------------------------------------------------------------------- several IMUs

#: The default board of :func:`simulate_rig`: how each of the report's IMUs sits on it.
#: Mounting IMU → board as quaternions (breakouts soldered at different angles: the second
#: turned 90° about z, the third upside down and turned), lever arms in m (board frame).
RIG_MOUNTING_WXYZ = np.array([[1.0, 0.0, 0.0, 0.0],
                              [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)],
                              [0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0]])
RIG_LEVER_ARM_M = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.025, 0.004]])
RIG_CLOCK_OFFSET_S = np.array([0.0, 0.012, -0.007])


@dataclass
class RigRecording:
    """What :func:`simulate_rig` returns.

    ``imus``: one :class:`~strapdown.Recording` per IMU, each in its own sensor frame with
    exact truth at its own sample instants (``truth.quat_wxyz`` IMU → ENU, ``truth.pos`` the
    IMU's position, m). ``camera_t`` (M,) s and ``camera`` (:class:`~strapdown.Truth`): the
    board pose from the tracking camera (``quat_wxyz`` board → ENU, ``pos`` m, with the
    stated noise; the noise-free pose in ``camera.extra["quat_true"]``/``["pos_true"]``).
    ``mounting_wxyz`` (K,4) IMU → board, ``lever_arm_m`` (K,3) m, ``clock_offset_s`` (K,) s
    as simulated.
    """

    imus: list[Recording]
    camera_t: np.ndarray
    camera: Truth
    mounting_wxyz: np.ndarray
    lever_arm_m: np.ndarray
    clock_offset_s: np.ndarray
    motion: str = ""

    def __iter__(self):
        return iter(self.imus)

    def __len__(self) -> int:
        return len(self.imus)


def _finite_diff_rate(motion: Motion, t: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """Body-frame angular acceleration (rad/s²) by a central difference of the exact rate."""
    lo = np.clip(t - h, 0.0, motion.duration)
    hi = np.clip(t + h, 0.0, motion.duration)
    w_lo, w_hi = motion.evaluate(lo)[1], motion.evaluate(hi)[1]
    span = np.where(hi > lo, hi - lo, 1.0)
    return (w_hi - w_lo) / span[:, None]


def _mounted(motion: Motion, mount_wxyz: np.ndarray, lever_m: np.ndarray) -> Motion:
    """The motion of a sensor fixed on the moving board: rotated by ``mount`` (sensor →
    board) at ``lever_m`` (board frame, m), with the lever arm's centripetal and tangential
    accelerations ω×(ω×r) + α×r."""
    mr = _rot(mount_wxyz)
    r = np.asarray(lever_m, float)

    def evaluate(tt):
        tt = np.asarray(tt, float)
        q, w, pos, acc = motion.evaluate(tt)
        rb = _rot(q)
        alpha = _finite_diff_rate(motion, tt)
        a_lever = np.cross(alpha, r) + np.cross(w, np.cross(w, r))
        return (_wxyz(rb * mr), mr.inv().apply(w), pos + rb.apply(r),
                acc + rb.apply(a_lever))

    return Motion(motion.duration, evaluate, motion.static, motion.name, motion.checkpoints)


def simulate_rig(motion: Motion, models=("LSM9DS1", "ICM-20948", "BNO055"), *,
                 rate: float | Sequence[float] = 100.0, camera_rate: float = 60.0,
                 mounting=None, lever_arm_m=None, clock_offset_s=None,
                 jitter_s: float = 0.0005, camera_pos_noise_m: float = 0.003,
                 camera_ang_noise_deg: float = 0.2, seed: int = 0) -> RigRecording:
    """Several IMUs on one board carried through ``motion`` (the board's pose), plus a
    tracking camera on the board as reference (the report's §4.3 set-up: three IMUs at
    100 Hz and a RealSense T265 at 60 Hz).

    Args:
        motion: the board's motion (e.g. :meth:`Motion.report_walk`).
        models: one :class:`ImuModel` or ready model name per IMU.
        rate: sample rate per IMU (one value for all, or one each), Hz.
        camera_rate: camera pose rate, Hz.
        mounting: (K,4) quat_wxyz IMU → board per IMU; None: :data:`RIG_MOUNTING_WXYZ`
            (identity, 90° about z, upside down) for up to three IMUs, identity beyond.
        lever_arm_m: (K,3) IMU positions on the board (board frame, m; the board origin is
            the camera's); None: :data:`RIG_LEVER_ARM_M` (a few cm apart), zero beyond.
        clock_offset_s: (K,) s added to each IMU's time stamps (its clock runs ahead by
            this much of the camera's, which is the motion's); None:
            :data:`RIG_CLOCK_OFFSET_S` (0, +12, −7 ms), zero beyond.
        jitter_s: 1σ of the random timing of each IMU sample instant, s (the stamps carry
            it: they are the true instant plus the offset). 0 for a perfect clock.
        camera_pos_noise_m: 1σ white noise per axis on the camera positions, m.
        camera_ang_noise_deg: 1σ white noise per axis on the camera orientation, °.
        seed: random seed; each IMU and the camera get their own stream.

    Returns:
        :class:`RigRecording` (iterating over it gives the IMU recordings). Each recording's
        ``truth.extra`` has what :func:`simulate` puts there plus ``mounting_wxyz``,
        ``lever_arm_m``, ``clock_offset_s`` and ``t_true`` (the true sample instants, s).
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"simulate_rig: motion must be a Motion (e.g. Motion.report_walk()), "
                        f"got {type(motion).__name__} {motion!r:.40}")
    models = [models] if isinstance(models, (str, ImuModel)) else list(models)
    k = len(models)
    if k < 1:
        raise ValueError("simulate_rig: give at least one IMU model")
    rates = np.atleast_1d(np.asarray(rate, float))
    if rates.shape not in ((1,), (k,)):
        names = ", ".join(getattr(m, "name", str(m)) for m in models)
        raise ValueError(f"simulate_rig: rate has {rates.size} values for {k} IMUs; give one "
                         f"for all or one per IMU ({names})")
    rates = np.broadcast_to(rates, (k,)).copy()
    if not np.all(np.isfinite(rates) & (rates > 0)) or not (np.isfinite(camera_rate)
                                                            and camera_rate > 0):
        raise ValueError(f"simulate_rig: rates must be positive numbers of Hz, got rate="
                         f"{rate}, camera_rate={camera_rate}")
    if not (np.isfinite(jitter_s) and jitter_s >= 0):
        raise ValueError(f"simulate_rig: jitter_s must be ≥ 0 s, got {jitter_s}")

    def per_imu(value, default: np.ndarray, width: int, name: str) -> np.ndarray:
        if value is None:
            out = np.zeros((k, width)) if width > 1 else np.zeros(k)
            if width == 4:
                out[:, 0] = 1.0
            m = min(k, len(default))
            out[:m] = default[:m]
            return out
        a = np.asarray(value, float)
        want = (k, width) if width > 1 else (k,)
        if a.shape != want or not np.all(np.isfinite(a)):
            raise ValueError(f"simulate_rig: {name} must be finite with shape {want} (one "
                             f"row per IMU), got {a.shape}")
        return a

    mount = per_imu(mounting, RIG_MOUNTING_WXYZ, 4, "mounting")
    norm = np.linalg.norm(mount, axis=1)
    if np.any(norm < 1e-9):
        raise ValueError("simulate_rig: a mounting quaternion is zero")
    mount = mount / norm[:, None]
    lever = per_imu(lever_arm_m, RIG_LEVER_ARM_M, 3, "lever_arm_m")
    offset = per_imu(clock_offset_s, RIG_CLOCK_OFFSET_S, 1, "clock_offset_s")
    seeds = np.random.SeedSequence(seed).spawn(k + 1)
    imus = []
    for i, name in enumerate(models):
        m = _by_name(name) if isinstance(name, str) else name
        rng = np.random.default_rng(seeds[i])
        n = int(np.floor(motion.duration * rates[i] + 1e-9)) + 1
        t_true = np.arange(n) / rates[i]
        if jitter_s > 0:
            # Bounded so the instants stay in order and inside the motion.
            jit = np.clip(rng.normal(0.0, jitter_s, n), -0.4 / rates[i], 0.4 / rates[i])
            t_true = np.clip(t_true + jit, 0.0, motion.duration)
        rec = _simulate_at(_mounted(motion, mount[i], lever[i]), m, t_true, float(rates[i]),
                           int(rng.integers(2 ** 63)))
        rec.t = t_true + offset[i]
        assert rec.truth is not None  # _simulate_at always gives the motion's truth
        rec.truth.extra.update(mounting_wxyz=mount[i].copy(), lever_arm_m=lever[i].copy(),
                               clock_offset_s=float(offset[i]), t_true=t_true)
        rec.source = f"simulate_rig:{motion.name}:{i}"
        rec.meta.update(rig_index=i, clock_offset_s=float(offset[i]), jitter_s=jitter_s)
        imus.append(rec)
    rng = np.random.default_rng(seeds[k])
    tc = np.arange(int(np.floor(motion.duration * camera_rate + 1e-9)) + 1) / camera_rate
    q, _, pos, _ = motion.evaluate(tc)
    noisy_q = _rot(q) * Rotation.from_rotvec(
        rng.normal(0.0, np.radians(camera_ang_noise_deg), (len(tc), 3)))
    noisy_p = pos + rng.normal(0.0, camera_pos_noise_m, pos.shape)
    ones = np.ones(len(tc), bool)
    camera = Truth(quat_wxyz=_wxyz(noisy_q), quat_valid=ones, pos=noisy_p, pos_valid=ones.copy(),
                   pos_frame="enu-local", checkpoints=motion.checkpoints,
                   movement=~motion.static(tc),
                   extra={"t": tc, "quat_true": q, "pos_true": pos, "rate_hz": camera_rate,
                          "pos_noise_m": camera_pos_noise_m,
                          "ang_noise_deg": camera_ang_noise_deg})
    return RigRecording(imus=imus, camera_t=tc, camera=camera, mounting_wxyz=mount,
                        lever_arm_m=lever, clock_offset_s=offset, motion=motion.name)
