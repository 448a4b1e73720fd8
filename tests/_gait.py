"""Synthetic walks with exact truth, shared by the navigation, PDR, barometer and
irregular-clock tests.

``square_walk``: a foot-mounted walk. Each stride: a stance (foot still) then a swing in which
the foot moves ``stride`` m along the side's direction with a quintic smooth-step, rises
``lift`` m (64 u³(1 − u)³, so acceleration is continuous) and pitches up and back (``pitch``
rad, (1 − cos)/2); at the loop's corners the foot's yaw turns by 90° during the swing. Sensor
orientation ``Rz(ψ) Ry(θ)`` (sensor → ENU), body rate ``(−sin θ ψ̇, θ̇, cos θ ψ̇)``. Returned
as a :class:`strapdown.Motion` for ``sd.simulate``.

``synthetic_walk``: a hand-held phone's walk (a :class:`strapdown.Recording`).
``walk_pressure``: a barometer's pressure over a multi-floor walk.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.simulate import Motion

G = 9.80665


def _s(u):
    return 10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4, \
        60 * u - 180 * u**2 + 120 * u**3


def square_walk(*, side_strides: int = 8, sides: int = 4, stride: float = 1.2,
                stance: float = 0.4, swing: float = 0.6, lift: float = 0.12,
                pitch: float = 0.6, rest0: float = 2.0, rest1: float = 1.0) -> Motion:
    n = side_strides * sides
    period = stance + swing
    dur = rest0 + n * period + rest1
    dirs = np.array([(np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)) for k in range(sides)])
    starts = [np.zeros(2)]
    for k in range(n):
        starts.append(starts[-1] + stride * dirs[k // side_strides])
    starts = np.array(starts)

    def evaluate(tt):
        tt = np.atleast_1d(np.asarray(tt, float))
        m = len(tt)
        pos = np.zeros((m, 3))
        vel_acc = np.zeros((m, 3))
        gyr = np.zeros((m, 3))
        psi_all = np.zeros(m)
        th_all = np.zeros(m)
        for i, t in enumerate(tt):
            tau = t - rest0
            if tau < 0:
                pos[i, :2] = 0.0
                continue
            k = int(min(tau // period, n))
            if k >= n:
                pos[i, :2] = starts[n]
                psi_all[i] = (np.pi / 2) * ((n - 1) // side_strides)
                continue
            side = k // side_strides
            psi0 = (np.pi / 2) * side
            corner = (k + 1) % side_strides == 0 and k + 1 < n
            dpsi = np.pi / 2 if corner else 0.0
            ph = tau - k * period
            if ph < stance:
                pos[i, :2] = starts[k]
                psi_all[i] = psi0
                continue
            u = (ph - stance) / swing
            s, s1, s2 = _s(u)
            d = dirs[side]
            pos[i, :2] = starts[k] + stride * s * d
            pos[i, 2] = 64 * lift * (u**3 - 3 * u**4 + 3 * u**5 - u**6)
            vel_acc[i, :2] = stride * s2 / swing**2 * d
            vel_acc[i, 2] = 64 * lift * (6 * u - 36 * u**2 + 60 * u**3 - 30 * u**4) / swing**2
            psi = psi0 + dpsi * s
            dpsi_dt = dpsi * s1 / swing
            th = pitch * (1 - np.cos(2 * np.pi * u)) / 2
            dth = pitch * np.pi * np.sin(2 * np.pi * u) / swing
            psi_all[i], th_all[i] = psi, th
            gyr[i] = (-np.sin(th) * dpsi_dt, dth, np.cos(th) * dpsi_dt)
        cy, sy = np.cos(psi_all / 2), np.sin(psi_all / 2)
        cp, sp = np.cos(th_all / 2), np.sin(th_all / 2)
        # Rz(ψ) ⊗ Ry(θ)
        q = np.column_stack([cy * cp, -sy * sp, cy * sp, sy * cp])
        return q, gyr, pos, vel_acc

    def static(tt):
        _, w, _, a = evaluate(tt)
        return (np.linalg.norm(w, axis=1) < 1e-12) & (np.linalg.norm(a, axis=1) < 1e-12)

    return Motion(dur, evaluate, static, "square walk")


def synthetic_walk(*, fs=100.0, f_step=1.8, legs=((20.0, 90.0),), phone_offset_deg=0.0,
                   wave_s=0.0, stand_s=0.0, amp=2.0, pressure_height=None, seed=0,
                   swing_rad_s=0.0):
    """A phone held flat: ``wave_s`` s of waving, ``stand_s`` s still, then walking legs
    ``(duration s, walking direction ° ccw from east)`` at ``f_step`` Hz. The phone's y axis
    points at walking direction + ``phone_offset_deg`` (counter-clockwise positive);
    ``swing_rad_s`` (without waving) rolls it about y with the gait at that peak rate.
    Returns (Recording, number of true steps, walking direction per sample in rad)."""
    rng = np.random.default_rng(seed)
    walk_s = sum(d for d, _ in legs)
    n = int((wave_s + stand_s + walk_s) * fs)
    t = np.arange(n) / fs
    walk_dir = np.zeros(n)
    tw = t - wave_s - stand_s
    edges = np.cumsum([0.0] + [d for d, _ in legs])
    for (_d, ang), a in zip(legs, edges[:-1], strict=True):
        walk_dir[tw >= a] = math.radians(ang)
    walk_dir[tw < 0] = math.radians(legs[0][1])
    # Smooth turns over 1 s so the gyroscope sees a finite rate.
    k = int(fs)
    walk_dir = np.convolve(np.pad(walk_dir, (k // 2, k - k // 2 - 1), mode="edge"),
                           np.ones(k) / k, "valid")
    yaw = walk_dir + math.radians(phone_offset_deg) - math.pi / 2
    walking = tw >= 0
    ph = 2 * math.pi * f_step * tw
    a_up = np.where(walking, amp * np.cos(ph), 0.0)
    a_fwd = np.where(walking, 0.8 * np.sin(ph), 0.0)
    a_lat = np.where(walking, 0.3 * np.sin(ph / 2), 0.0)
    acc_nav = np.column_stack([a_fwd * np.cos(walk_dir) - a_lat * np.sin(walk_dir),
                               a_fwd * np.sin(walk_dir) + a_lat * np.cos(walk_dir),
                               G + a_up])
    rot = Rotation.from_euler("z", yaw[:, None])
    gyr = np.column_stack([np.zeros(n), np.zeros(n), np.gradient(np.unwrap(yaw), t)])
    wave = t < wave_s
    if wave.any() or swing_rad_s:
        # Waving tumbles the phone about all its axes; a swing (the hand rolling the phone with
        # the gait while walking) turns it back and forth about its y axis only.
        tt = t[wave] if wave.any() else t[walking]
        if wave.any():
            w_body = np.column_stack([5.0 * np.sin(2 * math.pi * 2.0 * tt),
                                      4.0 * np.sin(2 * math.pi * 1.3 * tt + 1.0),
                                      3.0 * np.sin(2 * math.pi * 0.7 * tt + 2.0)])
        else:
            w_body = np.column_stack([np.zeros(len(tt)),
                                      swing_rad_s * np.cos(math.pi * f_step * (tt - tt[0])),
                                      np.zeros(len(tt))])
        steps_ = Rotation.from_rotvec(w_body / fs)
        rw = [Rotation.identity()]
        for r_ in steps_[:-1]:
            rw.append(rw[-1] * r_)
        rw = Rotation.concatenate(rw)
        sel = wave if wave.any() else walking
        rot = Rotation.concatenate([rot[np.flatnonzero(~sel & (t < t[sel][0]))],
                                    rot[np.flatnonzero(sel)] * rw,
                                    rot[np.flatnonzero(~sel & (t > t[sel][-1]))]])
        if wave.any():
            acc_nav[wave] += 4.0 * np.column_stack([np.sin(2 * math.pi * 1.1 * tt),
                                                    np.cos(2 * math.pi * 1.7 * tt),
                                                    np.sin(2 * math.pi * 2.0 * tt)])
        gyr[sel] += w_body
    acc = rot.inv().apply(acc_nav) + rng.normal(0, 0.05, (n, 3))
    gyr = gyr + rng.normal(0, 0.005, (n, 3))
    # A horizontal field of 20 µT to the north, 44 µT down (Europe).
    mag = rot.inv().apply(np.tile([0.0, 20.0, -44.0], (n, 1)))
    pressure = None
    if pressure_height is not None:
        h = pressure_height(t)
        pressure = 1013.25 * (1 - h / 44330.8) ** (1 / 0.190263)
    rec = sd.Recording(t=t, gyr=gyr, acc=acc, mag=mag, pressure=pressure, source="synthetic")
    n_steps = int(walk_s * f_step)
    return rec, n_steps, walk_dir


def walk_pressure(fs=10.0, floor_h=2.9, noise_hpa=0.03, drift_hpa_per_h=2.0, seed=1):
    """Floors 0, -1, -2 (stairs of 12 s each), back to 0 by lift, with still stretches of
    60 s, white noise and a steady weather drift. Returns t, pressure, true floor (None while
    moving)."""
    rng = np.random.default_rng(seed)
    plan = [(60, 0, 0), (12, -1, None), (60, -1, -1), (12, -2, None), (60, -2, -2),
            (20, 0, None), (60, 0, 0)]
    t_list, h_list, fl = [], [], []
    t0, h0 = 0.0, 0.0
    for dur, target, label in plan:
        n = int(dur * fs)
        tt = t0 + np.arange(1, n + 1) / fs
        hh = np.linspace(h0, target * floor_h, n + 1)[1:]
        t_list.append(tt)
        h_list.append(hh)
        fl += [label] * n
        t0, h0 = tt[-1], hh[-1]
    t = np.concatenate(t_list)
    h = np.concatenate(h_list)
    p = 1000.0 * (1 - h / 44330.8) ** (1 / 0.190263)
    p += drift_hpa_per_h * t / 3600.0 + rng.normal(0, noise_hpa, len(t))
    return t, p, fl
