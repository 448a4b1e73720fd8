"""Heuristic drift elimination: on by itself on a corridor walk, where it removes a gyro-z bias
drift, and off on a walk whose straight stretches point anywhere (the path is unchanged)."""

import math
import warnings

import numpy as np

import strapdown as sd
from _gait import _s, square_walk
from strapdown.navigation import rectilinear_strides
from strapdown.simulate import Motion, SensorModel, imu_model

MODEL = imu_model("ideal", mag=None, gyr=SensorModel(noise_density=5e-4),
                  acc=SensorModel(noise_density=2e-3))


def polyline_walk(headings, stride=1.2, stance=0.4, swing=0.6, lift=0.12, pitch=0.6,
                  rest0=2.0, rest1=1.0) -> Motion:
    """One stride per heading (rad from east); the yaw turns to each stride's heading during
    its swing. Same foot motion as ``_gait.square_walk``."""
    h = np.asarray(headings, float)
    n, period = len(h), stance + swing
    prev = np.r_[h[0], h[:-1]]
    starts = np.vstack([np.zeros(2), np.cumsum(stride * np.c_[np.cos(h), np.sin(h)], axis=0)])

    def evaluate(tt):
        tt = np.atleast_1d(np.asarray(tt, float))
        pos, acc = np.zeros((len(tt), 3)), np.zeros((len(tt), 3))
        gyr, psi, th = np.zeros((len(tt), 3)), np.full(len(tt), h[0]), np.zeros(len(tt))
        for i, t in enumerate(tt):
            tau = t - rest0
            k = int(min(max(tau, 0.0) // period, n))
            if tau < 0 or k >= n:
                pos[i, :2] = starts[0 if tau < 0 else n]
                psi[i] = h[0] if tau < 0 else h[-1]
                continue
            ph = tau - k * period
            if ph < stance:
                pos[i, :2], psi[i] = starts[k], prev[k]
                continue
            u = (ph - stance) / swing
            s, s1, s2 = _s(u)
            d = np.array([math.cos(h[k]), math.sin(h[k])])
            pos[i, :2] = starts[k] + stride * s * d
            pos[i, 2] = 64 * lift * (u**3 - 3 * u**4 + 3 * u**5 - u**6)
            acc[i, :2] = stride * s2 / swing**2 * d
            acc[i, 2] = 64 * lift * (6 * u - 36 * u**2 + 60 * u**3 - 30 * u**4) / swing**2
            turn = math.remainder(h[k] - prev[k], math.tau)
            psi[i], dpsi = prev[k] + turn * s, turn * s1 / swing
            th[i] = pitch * (1 - math.cos(2 * math.pi * u)) / 2
            dth = pitch * math.pi * math.sin(2 * math.pi * u) / swing
            gyr[i] = (-math.sin(th[i]) * dpsi, dth, math.cos(th[i]) * dpsi)
        cy, sy, cp, sp = np.cos(psi / 2), np.sin(psi / 2), np.cos(th / 2), np.sin(th / 2)
        return np.column_stack([cy * cp, -sy * sp, cy * sp, sy * cp]), gyr, pos, acc

    def static(tt):
        _, w, _, a = evaluate(tt)
        return (np.linalg.norm(w, axis=1) < 1e-12) & (np.linalg.norm(a, axis=1) < 1e-12)

    return Motion(rest0 + n * period + rest1, evaluate, static, "polyline walk")


def _biased(motion, bias, seed=2):
    rec = sd.simulate(motion, MODEL, 200.0, seed=seed)
    rec.gyr = rec.gyr.copy()
    rec.gyr[600:, 2] += bias  # a z-gyro bias appearing after the initial rest
    return rec


def test_rectilinear_strides_scores_corridors_high_and_random_headings_low():
    rng = np.random.default_rng(0)

    def path(headings):
        steps = 1.2 * np.c_[np.cos(headings), np.sin(headings), np.zeros(len(headings))]
        p = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
        pos = np.repeat(p, 3, axis=0)  # three stance samples per footfall, one swing sample
        zv = np.tile([True, True, False], len(p))
        return pos, zv

    axis = math.radians(17.0)
    corridor = axis + np.repeat([0, 1, 2, 1, 0], 6) * math.pi / 2 + rng.normal(0, 0.03, 30)
    cl, ax, n = rectilinear_strides(*path(corridor))
    # 30 strides, 4 turns: 25 straight ones; 4ψ noise 0.12 rad → resultant ≈ exp(−0.12²/2).
    assert n == 25 and cl > 0.97 and abs(ax - axis) < math.radians(1.0), (cl, ax, n)
    wander = np.repeat(rng.uniform(-math.pi, math.pi, 8), 4)
    cl, _, n = rectilinear_strides(*path(wander))
    assert n == 24 and cl < 0.5, (cl, n)


def test_hde_removes_a_gyro_z_bias_drift_on_a_corridor_walk():
    rec = _biased(square_walk(sides=8), 0.003)  # two laps of a 9.6 m square, 0.17 °/s
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        off = sd.track(rec, hde=False)
        on = sd.track(rec)
    assert on.meta["hde"]["used"] and on.meta["hde"]["straight_strides"] >= 50
    e_off = sd.evaluate(off, rec, align="none")
    e_on = sd.evaluate(on, rec, align="none")
    # Measured: final 0.24 → 0.05 m, ATE 0.13 → 0.05 m.
    assert e_on.final_error < 0.3 * e_off.final_error, (e_off.final_error, e_on.final_error)
    assert e_on.ate["rmse"] < 0.5 * e_off.ate["rmse"], (e_off.ate, e_on.ate)


def test_hde_stays_off_on_a_walk_in_random_directions_and_changes_nothing():
    rng = np.random.default_rng(3)
    turns = np.r_[0.0, rng.uniform(0.3, 1.2, 7) * rng.choice([-1, 1], 7)]
    headings = np.repeat(np.cumsum(turns), 4)  # the filter starts at yaw 0, as the walk does
    rec = _biased(polyline_walk(headings), 0.003)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        off = sd.track(rec, hde=False)
        on = sd.track(rec)
    info = on.meta["hde"]
    assert info["straight_strides"] >= 16 and not info["used"], info
    np.testing.assert_array_equal(on.pos, off.pos)
    # The walk is tracked: the generator and the filter agree on where it went.
    e = sd.evaluate(on, rec, align="none")
    assert e.final_error < 0.3, e.final_error  # measured 0.20 m after 38 m with the bias
