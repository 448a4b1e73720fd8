"""The foot INS stepped per sample: ``_core.FootIns`` against the batch kernel, and the causal
:class:`strapdown.navigation.FootTracker` against the truth and ``sd.track`` on a simulated
foot walk (tests/_gait.py ``square_walk``)."""

import warnings

import numpy as np
import pytest

import strapdown as sd
from _gait import square_walk
from strapdown import _core
from strapdown.benchmark import _capture_foot_kernel
from strapdown.navigation import DetectorSettings, FootSettings, FootTracker, NavigationWarning
from strapdown.simulate import SensorModel, imu_model
from strapdown.trajectory import FLAG_GAP, FLAG_HELD, FLAG_NO_REST

RATE = 200.0
MODEL = imu_model("ideal", mag=None,
                  gyr=SensorModel(noise_density=5e-4, bias=np.array([0.004, -0.003, 0.002])),
                  acc=SensorModel(noise_density=2e-3, bias=np.array([0.02, -0.01, 0.03])))
# 16 strides of 1.2 m round a 4.8 m square (19.2 m walked), 2 s rest first, 19 s at 200 Hz.
WALK = sd.simulate(square_walk(side_strides=4), MODEL, RATE, seed=1)


def _quiet(f, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*a, **k)


@pytest.fixture(scope="module")
def live():
    ft = FootTracker(RATE)
    return ft, ft.run(WALK.gyr, WALK.acc, WALK.t)


def test_stepping_reproduces_the_batch_kernel_bit_for_bit():
    args, kw = _capture_foot_kernel(WALK)
    dt, gyr, acc, mag, sigma, q0, bg0, mag_ref, params = args
    assert not kw and mag is None
    gyr, dt = gyr.copy(), dt.copy()
    gyr[700] = np.nan  # held sample
    dt[1500] = 0.3  # a gap
    bg0 = (1e-3, -2e-3, 5e-4)
    ref = _core.foot_ins(dt, gyr, acc, None, sigma, q0, bg0, mag_ref, params)
    ins = _core.FootIns(params, (0.0, 0.0, 0.0), q0, bg0, mag_ref)
    n = len(dt)
    got = {k: [] for k in ("pos", "vel", "quat", "acc_bias", "gyr_bias", "pos_std", "yaw_std",
                           "flags")}
    for k in range(n):
        s = None if np.isnan(sigma[k]) else float(sigma[k])
        pos, vel, quat, flags = ins.step(gyr[k], acc[k], 0.0 if k == 0 else dt[k], s)
        assert (pos, vel, quat, flags) == (ins.pos, ins.vel, ins.quat_wxyz, ins.flags)
        for name, v in (("pos", pos), ("vel", vel), ("quat", quat), ("acc_bias", ins.acc_bias),
                        ("gyr_bias", ins.gyr_bias), ("pos_std", ins.pos_std),
                        ("yaw_std", ins.yaw_std), ("flags", flags)):
            got[name].append(v)
    for name, v in got.items():
        assert np.array_equal(np.asarray(v), ref[name]), name
    assert ref["flags"][700] & FLAG_HELD and ref["flags"][1500] & FLAG_GAP
    assert np.isfinite(ref["pos"]).all() and np.count_nonzero(~np.isnan(sigma)) > n // 3


def test_foot_ins_refuses_bad_construction_and_samples():
    params = FootSettings().core_params(9.81, False)
    with pytest.raises(ValueError, match="q0"):
        _core.FootIns(params, (0, 0, 0), (np.nan, 0, 0, 0))
    with pytest.raises(TypeError, match='missing parameter "acc_noise"'):
        _core.FootIns({k: v for k, v in params.items() if k != "acc_noise"})
    ins = _core.FootIns(params)
    with pytest.raises(ValueError, match="gyr: expected 3 numbers"):
        ins.step([0.0, 0.0], [0.0, 0.0, 9.81], 0.01)


def test_live_tracker_ends_near_the_truth_and_the_batch_shoe_path(live):
    ft, tr = live
    truth = WALK.truth.pos
    batch = _quiet(sd.track, WALK, mode="foot", smooth=False,
                   detector=DetectorSettings(method="shoe"))
    assert ft.initialised and ft.initial_rest is not None
    # Measured 0.003 m from the truth and 0.004 m from the batch after 19.2 m (the batch
    # itself 0.006 m from the truth); the whole path within 0.018 m of the truth.
    assert np.linalg.norm(tr.pos[-1] - truth[-1]) < 0.02
    assert np.linalg.norm(tr.pos[-1] - batch.pos[-1]) < 0.02
    assert np.max(np.linalg.norm(tr.pos - truth, axis=1)) < 0.05
    # The causal detector's stances are the batch's, a few samples later at their start.
    assert np.mean(tr.zupt == batch.zupt) > 0.93
    assert abs(tr.zupt.sum() - batch.zupt.sum()) < 0.05 * batch.zupt.sum()
    np.testing.assert_allclose(ft.gyr_bias, MODEL.gyr.bias, atol=1e-3)
    np.testing.assert_allclose(ft.g, np.linalg.norm(WALK.acc[:200], axis=1).mean(), rtol=1e-3)


def test_one_sample_at_a_time_equals_run_exactly(live):
    _, tr = live
    ft = FootTracker(RATE)
    n = 900
    pos = np.array([ft.update(WALK.gyr[k], WALK.acc[k], None if k == 0
                              else WALK.t[k] - WALK.t[k - 1]) for k in range(n)])
    assert np.array_equal(pos, tr.pos[:n])
    assert np.array_equal(ft.vel, tr.vel[n - 1]) and np.array_equal(ft.quat_wxyz,
                                                                    tr.quat_wxyz[n - 1])
    assert ft.stance == tr.zupt[n - 1]
    # Two runs back to back are one run: the second's first interval comes from the first.
    ft2 = FootTracker(RATE)
    a = ft2.run(WALK.gyr[:n], WALK.acc[:n], WALK.t[:n])
    b = ft2.run(WALK.gyr[n:2 * n], WALK.acc[n:2 * n], WALK.t[n:2 * n])
    assert np.array_equal(np.vstack([a.pos, b.pos]), tr.pos[:2 * n])


def test_it_is_causal_and_the_statistic_is_the_trailing_window(live):
    ft, tr = live
    # During the start-up the tracker holds samples and reports the start.
    assert np.all(tr.pos[:200] == 0) and not np.all(tr.pos[400:] == 0)
    batch_stat = _core.shoe_statistic(WALK.acc, WALK.gyr, 1 / RATE,
                                      DetectorSettings().core_params(G := 9.80665))
    w = int(np.floor(0.025 * RATE + 0.5))
    lag = w - 1 - w // 2  # the batch centres its window
    live_stat = tr.meta["shoe_statistic"]
    k = np.arange(w, len(WALK.t))
    # The live statistic uses the rest's g after start-up; compare where both use G.
    ft_g = FootTracker(RATE, FootSettings(g=G))
    s_g = ft_g.run(WALK.gyr, WALK.acc, WALK.t).meta["shoe_statistic"]
    np.testing.assert_allclose(s_g[k], batch_stat[k - lag], rtol=1e-9, atol=1e-6)
    assert np.all(np.isfinite(live_stat))
    # Stances begin latency_s after the batch's trimmed ones would (at the latest) ...
    starts_live = np.flatnonzero(np.diff(tr.zupt.astype(int)) == 1) + 1
    batch = _quiet(sd.track, WALK, mode="foot", smooth=False,
                   detector=DetectorSettings(method="shoe"))
    starts_b = np.flatnonzero(np.diff(batch.zupt.astype(int)) == 1) + 1
    d = np.array([s - starts_b[np.argmin(np.abs(starts_b - s))] for s in starts_live])
    assert np.all(d >= 0) and np.all(d <= round(ft.latency_s * RATE))
    # ... and no output depends on a later sample.
    half = FootTracker(RATE).run(WALK.gyr[:1700], WALK.acc[:1700], WALK.t[:1700])
    assert np.array_equal(half.pos, tr.pos[:1700])


def test_start_up_without_a_rest_warns_and_flags():
    k0 = 700  # mid-walk: no rest at the start
    ft = FootTracker(RATE)
    with pytest.warns(NavigationWarning, match="no rest at the start"):
        tr = ft.run(WALK.gyr[k0:], WALK.acc[k0:], WALK.t[k0:])
    first_zv = int(np.flatnonzero(tr.zupt)[0])
    # Held for 0.1 s (a rest could still begin), then tracked from the first samples' tilt.
    assert ft.start_up_samples == round(0.1 * RATE) + 1
    assert np.all(tr.flags[:first_zv] & FLAG_NO_REST) and not tr.flags[first_zv] & FLAG_NO_REST
    assert ft.initial_rest is None and np.isfinite(tr.pos).all()


def test_gyro_bias_from_the_rest_and_a_short_recording_flushes():
    ft = FootTracker(RATE, FootSettings(gyr_bias="rest"))
    for k in range(150):  # ends inside the first rest: still starting up
        ft.update(WALK.gyr[k], WALK.acc[k])
    assert not ft.initialised and np.array_equal(ft.pos, np.zeros(3))
    ft.flush()
    assert ft.initialised
    rest = ft.initial_rest
    assert rest.start < 0.1 * RATE and rest.stop - rest.start > 0.3 * RATE
    assert np.array_equal(ft.gyr_bias0, np.median(WALK.gyr[rest], axis=0))
    # The median of ~70 samples of 7e-3 rad/s noise against the mean over the whole rest.
    np.testing.assert_allclose(ft.gyr_bias0, WALK.gyr[:400].mean(axis=0), atol=1.5e-3)
    assert np.linalg.norm(ft.pos) < 1e-3


def test_bad_samples_are_held_refused_or_warned():
    ft = FootTracker(RATE)
    ft.run(WALK.gyr[:500], WALK.acc[:500], WALK.t[:500])
    with pytest.raises(ValueError, match="sample 500: gyr"):
        ft.update([0.0, 0.0], WALK.acc[500])
    with pytest.raises(ValueError, match="sample 500: dt -0.01"):
        ft.update(WALK.gyr[500], WALK.acc[500], -0.01)
    pos = ft.update([np.nan, 0.0, 0.0], WALK.acc[500])
    assert ft.flags & FLAG_HELD and np.isfinite(pos).all() and not ft.stance
    with pytest.warns(NavigationWarning, match="gap"):
        ft.update(WALK.gyr[501], WALK.acc[501], 0.5)
    assert ft.flags & FLAG_GAP
    with pytest.raises(ValueError, match="use_mag"):
        FootTracker(RATE, FootSettings(use_mag=True))
    with pytest.raises(ValueError, match="rate_hz"):
        FootTracker(0.0)
