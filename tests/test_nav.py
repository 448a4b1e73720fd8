"""Navigation: the foot INS on a simulated walk with exact truth, the zero-velocity detectors,
the report's strapdown integration, bad input, and real walks from the shared datasets."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from _gait import square_walk
from strapdown import navigation as nv
from strapdown.simulate import SensorModel, imu_model
from strapdown.trajectory import FLAG_GAP, FLAG_HELD, FLAG_NO_REST, FLAG_UNAIDED

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared datasets not found at {DATA}")


def _load_quiet(path: Path) -> sd.Recording:
    """A shared dataset file, its readers' repair warnings silenced (tested elsewhere)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sd.load(path)


WALK = square_walk()  # 32 strides of 1.2 m round a 9.6 m square, 35 s
DIST = 32 * 1.2
WALK_REC = sd.simulate(WALK, "ideal", 200.0, seed=1)


@pytest.fixture(scope="module")
def ideal():
    return WALK_REC


@pytest.fixture(scope="module")
def noisy():
    model = imu_model("ideal", mag=None,
                      gyr=SensorModel(noise_density=5e-4, bias=np.array([0.004, -0.003, 0.002])),
                      acc=SensorModel(noise_density=2e-3, bias=np.array([0.02, -0.01, 0.03])))
    return sd.simulate(WALK, model, 200.0, seed=1)


def test_foot_ins_recovers_an_ideal_walk_to_millimetres(ideal):
    tr = sd.track(ideal, mode="foot")
    assert isinstance(tr, sd.Trajectory) and tr.mode == "foot"
    ev = sd.evaluate(tr, ideal, align="none")
    # Error-free sensors: only the discretisation and ZUPT-timing errors remain.
    assert ev.ate["rmse"] < 0.02, ev.summary()
    assert ev.final_error < 0.01
    assert abs(tr.distance() - DIST) < 0.05
    assert tr.reliable.all()


def test_foot_ins_on_a_noisy_biased_imu_stays_within_one_percent(noisy):
    with warnings.catch_warnings():
        warnings.simplefilter("error", nv.NavigationWarning)  # clean input: no repair
        tr = sd.track(noisy, mode="foot")
    ev = sd.evaluate(tr, noisy, align="none")
    # Yaw is unobservable with ZUPTs; the gyro bias left after the 2 s rest turns the square
    # by a few tenths of a degree per second: a bound of 1 % of the distance walked.
    assert ev.final_error < 0.01 * DIST, ev.summary()
    assert ev.ate["rmse"] < 0.3
    # The rest at the start gave the gyro bias (seed eq 3.25); x and y stay observable through
    # the tilt, z (heading) is not and only the rest's value is checked.
    np.testing.assert_allclose(tr.meta["gyr_bias"][300], [0.004, -0.003, 0.002], atol=2e-3)
    np.testing.assert_allclose(tr.meta["gyr_bias"][-1][:2], [0.004, -0.003], atol=1e-3)


def test_detector_on_a_synthetic_gait_matches_the_true_stances(ideal, noisy):
    for rec in (ideal, noisy):
        st = rec.truth.extra["static"]
        for method in ("adaptive", "shoe"):
            zv, stat = nv.detect_zero_velocity(rec, nv.DetectorSettings(method=method))
            assert stat.shape == (len(rec),)
            # No swing sample is ever called still; nearly every stance sample is found
            # (the centred window blurs each stance edge by a sample or two).
            moving = ~st
            assert not (zv & moving & (np.linalg.norm(rec.truth.extra["gyr_true"], axis=1)
                                        > 0.05)).any(), method
            assert (zv[st]).mean() > 0.9, (method, zv[st].mean())


def test_adaptive_detector_follows_a_high_stance_floor():
    # A running-like signal: the stance statistic is 100× a walk's, so a walk-tuned SHOE
    # threshold misses every stance; the adaptive floor rule still finds them.
    rate, n = 200.0, 2000
    t = np.arange(n) / rate
    phase = (t % 0.7) / 0.7
    stance = phase < 0.25
    rng = np.random.default_rng(0)
    gyr = np.where(stance[:, None], 0.6, 6.0) * rng.standard_normal((n, 3)) * 0.3
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + np.where(stance[:, None], 0.3, 8.0) * \
        rng.standard_normal((n, 3)) * 0.3
    rec = sd.Recording(t=t, gyr=gyr, acc=acc)
    zs, _ = nv.detect_zero_velocity(rec, nv.DetectorSettings(method="shoe"), g=9.81)
    za, _ = nv.detect_zero_velocity(rec, nv.DetectorSettings(), g=9.81)
    assert zs[stance].mean() < 0.2
    assert za[stance].mean() > 0.7 and za[~stance].mean() < 0.05


def test_rests_left_out_of_the_floor_keep_the_last_stance_before_a_long_rest():
    # Strides of 0.7 s, then a last stance a little less still than the others (a foot coming
    # to a stop) that runs into a 4 s rest at sensor-noise level. The per-sample floor median
    # is filled by the rest and loses that stance; with rests left out (rest_s) it is whole.
    rate = 200.0
    n_gait, n_rest = 1295, 800
    t = np.arange(n_gait + n_rest) / rate
    phase = (t % 0.7) / 0.7
    stance = phase < 0.25
    last = (t >= 6.3) & (t < 6.3 + 0.25 * 0.7)
    rest = t >= 6.3 + 0.25 * 0.7
    stance[rest] = True
    rng = np.random.default_rng(1)
    scale = np.where(stance, np.where(last, 0.45, 0.3), 2.4)
    scale[rest] = 0.002
    gyr = scale[:, None] * rng.standard_normal((len(t), 3)) * 0.6
    acc = np.tile([0.0, 0.0, 9.81], (len(t), 1)) + scale[:, None] * \
        rng.standard_normal((len(t), 3)) * 0.3
    rec = sd.Recording(t=t, gyr=gyr, acc=acc)
    core = last & (t > 6.3 + 0.02) & (t < 6.3 + 0.25 * 0.7 - 0.02)
    off, stat = nv.detect_zero_velocity(rec, nv.DetectorSettings(), g=9.81)
    on, _ = nv.detect_zero_velocity(rec, nv.DetectorSettings(rest_s=0.5), g=9.81)
    # The fixture: the last stance sits above the rest-lowered threshold and within ratio of
    # the gait's stances.
    assert np.median(stat[core]) > 10 * 10 * np.median(stat[rest])
    assert off[core].mean() < 0.5
    assert on[core].all(), on[core].mean()
    assert on[rest & (t < t[-1] - 0.05)].all()
    swing = ~stance & (t < 6.3)
    assert not (on & swing & (phase > 0.35) & (phase < 0.9)).any()


def test_strapdown_mode_is_exact_without_the_centripetal_term_and_drifts_with_a_filter(ideal):
    g = ideal.truth.extra["g"]
    q = ideal.truth.quat_wxyz
    exact = sd.track(ideal, mode="strapdown", quat_wxyz=q, remove_centripetal=False, g=g)
    ev = sd.evaluate(exact, ideal, align="none")
    # Perfect orientation: eq 3.4/3.5's rectangle rule alone, decimetres over 35 s.
    assert ev.ate["rmse"] < 0.5
    report = sd.track(ideal, mode="strapdown", quat_wxyz=q, g=g)
    assert sd.evaluate(report, ideal, align="none").ate["rmse"] > 5 * ev.ate["rmse"]
    fused = sd.track(ideal, mode="strapdown")
    assert (fused.flags & FLAG_UNAIDED).all()
    assert not fused.reliable.any()
    # The same walk aided by ZUPTs: better by orders of magnitude.
    foot = sd.evaluate(sd.track(ideal), ideal, align="none")
    assert sd.evaluate(fused, ideal, align="none").ate["rmse"] > 100 * foot.ate["rmse"]


def test_strapdown_matches_a_hand_integration():
    # Constant specific force on a tilted, still-rotating-free sensor: eq 3.1-3.5 by hand.
    n, dt = 50, 0.01
    q = sd.rotations.euler_to_quat(np.array([0.1, -0.2, 0.3]))
    a_nav = np.array([0.3, -0.2, 0.1])
    f = sd.rotations.quat_rotate(q, a_nav + [0, 0, 9.8], inverse=True)
    rec = sd.Recording(t=np.arange(n) * dt, gyr=np.zeros((n, 3)), acc=np.tile(f, (n, 1)))
    tr = sd.track(rec, mode="strapdown", quat_wxyz=np.tile(q, (n, 1)), g=9.8)
    T = (n - 1) * dt
    np.testing.assert_allclose(tr.vel[-1], a_nav * T, atol=1e-12)
    np.testing.assert_allclose(tr.pos[-1], 0.5 * a_nav * T**2, atol=1e-12)


def test_nan_burst_is_held_flagged_and_warned(noisy):
    rec = noisy.slice(0, len(noisy))
    rec.gyr = rec.gyr.copy()
    rec.acc = rec.acc.copy()
    rec.gyr[3000:3020] = np.nan
    rec.acc[3005:3010] = np.inf
    with pytest.warns(nv.NavigationWarning, match="20 samples have non-finite"):
        tr = sd.track(rec)
    assert np.isfinite(tr.pos).all() and np.isfinite(tr.quat_wxyz).all()
    assert (tr.flags[3000:3020] & FLAG_HELD).all()
    assert not (tr.flags[:3000] & FLAG_HELD).any()
    assert sd.evaluate(tr, rec, align="none").final_error < 0.01 * DIST


def test_dropped_half_second_is_flagged_until_the_next_stance(noisy):
    # Drop 0.5 s in the middle of a swing.
    t = noisy.t
    k0 = int(np.searchsorted(t, 2.0 + 10 * 1.0 + 0.45))
    keep = np.r_[0:k0, k0 + 100:len(t)]
    rec = sd.Recording(t=t[keep], gyr=noisy.gyr[keep], acc=noisy.acc[keep],
                       truth=sd.Truth(pos=noisy.truth.pos[keep]))
    with pytest.warns(nv.NavigationWarning, match="time gap"):
        tr = sd.track(rec)
    gap = tr.flags & FLAG_GAP != 0
    assert gap[k0] and not gap[: k0].any()
    # Flagged only until the next zero-velocity update, then reliable again.
    assert gap.sum() < 0.6 * 200
    assert np.isfinite(tr.pos).all()


def test_no_rest_at_all_warns_and_flags_the_start(noisy):
    start = int(np.searchsorted(noisy.t, 2.0 + 0.45))  # mid-swing of the first stride
    rec = noisy.slice(start, len(noisy))
    with pytest.warns(nv.NavigationWarning, match="no rest at the start"):
        tr = sd.track(rec)
    assert (tr.flags[0] & FLAG_NO_REST) and tr.reliable[-1]
    still = sd.Recording(t=np.arange(400) / 200.0,
                         gyr=np.full((400, 3), 3.0), acc=np.tile([0, 5.0, 9.0], (400, 1)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tr = sd.track(still)
    text = " ".join(str(w.message) for w in caught if w.category is nv.NavigationWarning)
    assert "no zero-velocity sample" in text and "no rest at the start" in text
    assert np.isfinite(tr.pos).all() and not tr.reliable[:10].any()


def test_bad_arguments_are_clear_errors(ideal):
    with pytest.raises(ValueError, match="mode 'hand' is not one of"):
        sd.track(ideal, mode="hand")
    with pytest.raises(TypeError, match="unknown settings"):
        sd.track(ideal, zupt_sgima=0.1)
    with pytest.raises(ValueError, match="strictly increasing; sample 5"):
        t = ideal.t[:10].copy()
        t[5] = t[4]
        sd.track(sd.Recording(t=t, gyr=ideal.gyr[:10], acc=ideal.acc[:10]))


def test_any_rate_gives_the_same_walk(ideal):
    fast = sd.simulate(WALK, "ideal", 400.0, seed=1)
    slow = sd.simulate(WALK, "ideal", 100.0, seed=1)
    for rec in (fast, slow):
        ev = sd.evaluate(sd.track(rec), rec, align="none")
        assert ev.ate["rmse"] < 0.03, rec.rate


@needs_data
def test_pyshoe_trial_beats_the_authors_tuned_shoe_on_a_walk():
    rec = sd.load(DATA / "pyshoe_vicon" / "2017-11-22-11-22-03.mat")
    ev = sd.evaluate(sd.track(rec), rec, align="pyshoe")
    # The authors' per-trial-tuned SHOE on this trial: 0.032 m (their trial_error[0]).
    assert ev.armse_2d < rec.truth.extra["trial_error"][0] + 0.01, ev.summary()


@needs_data
def test_xio_short_loop_closes_better_than_published():
    rec = _load_quiet(DATA / "xio_gait" / "ngimu" / "short_walk.csv")
    tr = sd.track(rec)
    assert np.linalg.norm(tr.pos[-1] - tr.pos[0]) < 0.082  # x-io's published figure
    assert 20 < tr.distance() < 30


def test_a_long_rest_of_a_noisy_sensor_is_still_and_a_steady_turn_is_not():
    rate, n = 256.0, 1024
    rng = np.random.default_rng(5)
    t = np.arange(n) / rate
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + 0.03 * rng.standard_normal((n, 3))
    rest = sd.Recording(t=t, gyr=np.radians(0.7) * rng.standard_normal((n, 3)), acc=acc)
    zv, _ = nv.detect_zero_velocity(rest, g=9.81)
    assert zv.mean() > 0.9
    turn = sd.Recording(t=t, gyr=np.tile([0.0, 0.0, 1.0], (n, 1)), acc=acc)
    zv, _ = nv.detect_zero_velocity(turn, g=9.81)
    assert not zv.any()


@pytest.fixture(scope="module")
def yaw_drift():
    # A yaw-rate bias that starts after the initial rest, so the rest cannot remove it:
    # 0.01 rad/s turns the square by 0.3 rad over the walk. The simulated 9-DoF IMU also
    # measures an undisturbed magnetic field.
    model = imu_model("ideal", gyr=SensorModel(noise_density=5e-4),
                      acc=SensorModel(noise_density=2e-3))
    rec = sd.simulate(WALK, model, 200.0, seed=2)
    rec.gyr = rec.gyr.copy()
    rec.gyr[600:, 2] += 0.01
    return rec


def test_magnetometer_heading_aid_and_its_disturbance_rejection(yaw_drift):
    # HDE off: the square walk is rectilinear, and HDE alone would remove the drift.
    rec = yaw_drift
    plain = sd.evaluate(sd.track(rec, hde=False), rec, align="none").final_error
    aided = sd.evaluate(sd.track(rec, use_mag=True, hde=False), rec, align="none").final_error
    assert aided < 0.6 * plain, (plain, aided)
    # A 25 µT disturbance (east, in ENU) over 15 s: norm +12 %, heading off by 45°.
    rec2 = rec.slice(0, len(rec))
    rec2.mag = rec.mag.copy()
    seg = slice(2000, 5000)
    rec2.mag[seg] += sd.rotations.quat_rotate(rec.truth.quat_wxyz[seg], np.array([25.0, 0, 0]),
                                              inverse=True)
    rejected = sd.evaluate(sd.track(rec2, use_mag=True, hde=False), rec2, align="none").final_error
    trusted = sd.evaluate(sd.track(rec2, use_mag=True, hde=False, mag_norm_tol=10.0,
                                   mag_dip_tol=3.0), rec2, align="none").final_error
    assert rejected < 1.2 * aided and trusted > 3 * rejected, (rejected, trusted)


def test_heuristic_drift_elimination_snaps_a_square_walk(yaw_drift):
    rec = yaw_drift
    plain = sd.evaluate(sd.track(rec, hde=False), rec, align="none")
    # A 0.57 °/s bias from 3 s on, 35 s: the default (3°, more on bending strides) leaves
    # 0.16 m of 0.59 m (test_nav_hde covers the default); a tight 2° snaps it away.
    hde = sd.evaluate(sd.track(rec, hde=True, hde_sigma=np.radians(2.0)), rec, align="none")
    assert hde.final_error < 0.3 * plain.final_error and hde.ate["rmse"] < 0.15


@needs_data
def test_stairs_keep_their_height_with_the_level_floor_aid():
    # x-io's stairs-and-corridor walk climbs one storey (about 3 m; the file has no truth):
    # the level-floor aid must leave stair strides alone.
    rec = _load_quiet(DATA / "xio_gait" / "x-imu" / "stairsAndCorridor_CalInertialAndMag.csv")
    tr = sd.track(rec)
    assert 2.4 < tr.pos[-1, 2] - tr.pos[0, 2] < 3.6


@needs_data
def test_a_missed_running_stance_is_recovered_from_the_stride_period():
    # PyShoe trial 2017-11-27-11-13-41 (fast walk, 80 ms stances): the adaptive rule misses
    # the stance at 2.26-2.30 s, leaving two strides unaided; the stride-period search finds
    # it where the authors' own per-trial-tuned labels have a stance too.
    rec = _load_quiet(DATA / "pyshoe_vicon" / "2017-11-27-11-13-41.mat")
    on, _ = nv.detect_zero_velocity(rec, nv.DetectorSettings())
    off, _ = nv.detect_zero_velocity(rec, nv.DetectorSettings(recover_gap=0.0))
    assert not (off & ~on).any()  # recovery only adds
    new = np.flatnonzero(on & ~off)
    assert 5 <= len(new) <= 20 and 2.2 < rec.t[new[0]] - rec.t[0] < rec.t[new[-1]] - rec.t[0] < 2.35
    assert rec.truth.extra["zv_shoe_opt"][new].all()
    scores = [sd.evaluate(sd.track(rec, detector=nv.DetectorSettings(recover_gap=g)), rec,
                          align="pyshoe").armse_2d for g in (0.0, 1.6)]
    # (with the pivot-height ZUPT the unaided strides cost less: 0.052 m instead of 0.29)
    assert scores[1] < 0.045 < 0.05 < scores[0], scores


def test_gyro_ranges_tell_a_rail_from_a_natural_peak():
    t = np.arange(0, 6, 0.005)
    # Pitch-rate pulses once a second (Gaussian, σ 40 ms, 12 rad/s peak), clipped at 9 rad/s
    # on the y axis; x keeps rounded 6 rad/s peaks; z stays below min_rate.
    pulse = sum(np.exp(-0.5 * ((t - c) / 0.04) ** 2) for c in np.arange(0.5, 6, 1.0))
    gyr = np.column_stack([6.0 * pulse, np.minimum(12.0 * pulse, 9.0), 2.0 * pulse])
    np.testing.assert_allclose(nv.gyro_ranges(gyr, t), [0.0, 9.0, 0.0])
    # A rail met only twice is not enough to call it one; the simulated walk has none.
    assert not nv.gyro_ranges(gyr[t < 2.0], t[t < 2.0]).any()
    assert not nv.gyro_ranges(WALK_REC.gyr, WALK_REC.t).any()
    # Rate at the rail: attitude widened about that axis (Rust test); here the track says so.
    rec = sd.Recording(t=t, gyr=gyr, acc=np.tile([0.0, 0.0, 9.81], (len(t), 1)))
    with pytest.warns(nv.NavigationWarning, match="reaches its range on axis y at 516"):
        tr = sd.track(rec)
    assert tr.meta["gyr_range"][1] == pytest.approx(9.0)
    assert not sd.track(rec, gyr_clip_sigma=None).meta["gyr_range"].any()


@needs_data
def test_a_clipped_gyro_no_longer_leaves_a_running_walk_tilted():
    # foot_gx5 walk 35 (running): the y gyro sits at its 507 °/s rail for up to 150 ms per
    # swing. Without the clip model the filter's tilt at the (walking) stances after the
    # running part disagrees with gravity by 10–40° for seconds, and the path spans 5.5 m of
    # height on a flat floor; with it, by 2–5°, and 2.4 m.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = sd.load(DATA / "foot_gx5" / "raw" / "SensorConnectData_35.csv")
        runs = {}
        for sigma in (None, 3.0):
            tr = sd.track(rec, gyr_clip_sigma=sigma)
            zv = tr.zupt
            edges = np.diff(np.r_[0, zv.astype(np.int8), 0])
            mism = []
            for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                            strict=True):
                if b - a < 30:  # a running stance's mean still holds the shock
                    continue
                m = (a + b - 1) // 2
                f = np.mean(rec.acc[a:b], axis=0)
                up = sd.rotations.quat_rotate(sd.rotations.quat_conj(tr.quat_wxyz[m]),
                                              np.array([0.0, 0.0, 1.0]))
                mism.append(np.degrees(np.arccos(np.clip(up @ f / np.linalg.norm(f), -1, 1))))
            runs[sigma] = (np.asarray(mism), np.ptp(tr.pos[:, 2]))
    assert np.percentile(runs[None][0], 90) > 15 and runs[None][1] > 4.5
    assert np.percentile(runs[3.0][0], 90) < 6 and runs[3.0][1] < 3.0


def _stance_stat(t, events, floor, swing=1e8):
    """A SHOE-like statistic: `swing` everywhere except (start, end) runs at their floor."""
    stat = np.full(len(t), swing)
    zv = np.zeros(len(t), bool)
    for (a, b), f in zip(events, floor, strict=True):
        k = (t >= a) & (t < b)
        stat[k], zv[k] = f, True
    return stat, zv


def test_a_mid_swing_dip_that_splits_a_swing_is_dropped():
    t = np.arange(0, 12, 0.005)
    det = nv.DetectorSettings()
    real = [(s, s + 0.3) for s in np.arange(0.5, 11.5, 1.0)]  # 0.7 s swings
    dip = (5.1, 5.13)  # in the swing after the stance at 4.5-4.8 s
    stat, zv = _stance_stat(t, [*real, dip], [1e3] * len(real) + [5e3])
    out = nv._drop_extra_stances(zv, stat, t, det)
    assert not out[(t >= dip[0]) & (t < dip[1])].any()
    assert (out == (zv & ~((t >= dip[0]) & (t < dip[1])))).all()  # nothing else changed
    # A dip stiller than its neighbours is kept (it may be the real stance), and a regular
    # gait, however short its stances, is left alone.
    stat2, zv2 = _stance_stat(t, [*real, dip], [1e3] * len(real) + [5e2])
    assert (nv._drop_extra_stances(zv2, stat2, t, det) == zv2).all()
    run = [(s, s + 0.05) for s in np.arange(0.5, 11.5, 0.75)]
    stat3, zv3 = _stance_stat(t, run, [1e4] * len(run))
    assert (nv._drop_extra_stances(zv3, stat3, t, det) == zv3).all()
    off = nv.DetectorSettings(extra_gap=0.0)
    assert (nv._drop_extra_stances(zv, stat, t, off) == zv).all()


def test_a_shuffle_within_a_stance_is_not_a_mid_swing_dip():
    # A foot that shifts a little between two still parts of one stance (PyShoe's walks have
    # them: the authors' labels and VICON say still) is kept; the same timing with a swing's
    # motion on both sides is a dip and goes.
    t = np.arange(0, 12, 0.005)
    det = nv.DetectorSettings()
    real = [(s, s + 0.25) for s in np.arange(0.5, 11.5, 1.0) if s != 4.5]
    parts = [(4.5, 4.6), (4.8, 4.85)]
    stat, zv = _stance_stat(t, [*real, *parts], [1e3] * len(real) + [1e3, 2e3])
    second = (t >= 4.8) & (t < 4.85)
    stat[(t >= 4.6) & (t < 4.8)] = 5e4  # a shuffle
    assert (nv._drop_extra_stances(zv, stat, t, det) == zv).all()
    stat[(t >= 4.6) & (t < 4.8)] = 1e8  # a swing
    out = nv._drop_extra_stances(zv, stat, t, det)
    assert not out[second].any() and (out == (zv & ~second)).all()


@needs_data
def test_mid_swing_stances_of_a_fast_walk_are_dropped():
    # foot_gx5 walk 34 (1.5 m/s): three 10-30 ms "stances" in mid-swing (at 2.26, 7.03 and
    # 18.61 s; the filter's speed there 1.3-3.1 m/s) stopped the foot and cut three strides
    # short; the path was up to 1.7 m off its checkpoints (2.2 m without the pivot-height ZUPT).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = sd.load(DATA / "foot_gx5" / "raw" / "SensorConnectData_34.csv")
        on, _ = nv.detect_zero_velocity(rec)
        off, _ = nv.detect_zero_velocity(rec, nv.DetectorSettings(extra_gap=0.0))
        assert not (on & ~off).any()
        gone = rec.t[off & ~on] - rec.t[0]
        assert len(gone) > 0
        for g in gone:
            assert min(abs(g - x) for x in (2.26, 7.03, 18.61)) < 0.05, g
        errs = [sd.evaluate(sd.track(rec, detector=nv.DetectorSettings(extra_gap=e)),
                            rec).checkpoint_errors for e in (0.0, 1.25)]
    assert np.max(errs[1]) < 0.8 < 1.5 < np.max(errs[0]), [np.max(e) for e in errs]


@needs_data
def test_the_pivot_height_zupt_lengthens_short_strides_towards_vicon():
    # A plain ZUPT holds still an IMU that rolls with the foot about a ground point; strides
    # (between stance midpoints, against VICON) come out short, more so on the fast session.
    from strapdown.evaluation import stride_lengths

    for name, lo in (("2017-11-27-11-18-11", 0.008), ("2017-11-22-11-22-03", 0.003)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = sd.load(DATA / "pyshoe_vicon" / f"{name}.mat")
            ratio = []
            for h in (0.0, 0.05):
                tr = sd.track(rec, zupt_pivot_height=h)
                e, r = stride_lengths(tr.pos, tr.zupt, rec.truth.pos)
                assert len(e) > 15
                ratio.append(e.sum() / r.sum())
        assert ratio[0] + lo < ratio[1] < 1.0, (name, ratio)


@needs_data
def test_walk31_u_turn_stride_is_short_in_the_imu_data_not_by_the_filter():
    # foot_gx5 walk 31 loses 0.9 m in its last U-turn. The GCPs make stride 30->31 1.31 m; the
    # raw IMU, integrated open-loop (no update, no detector or pivot model) from the filter's
    # attitude at the end of stance 30 to the middle of stance 31, makes it ~0.7 m and closes
    # at rest, as the filter does; a normal stride before the turn agrees with its GCP.
    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = sd.load(DATA / "foot_gx5" / "raw" / "SensorConnectData_31.csv")
        tr = sd.track(rec, mode="foot")
    t = np.asarray(rec.t)
    cp_t = np.asarray(rec.truth.checkpoints.t)
    cp = np.asarray(rec.truth.checkpoints.pos)[:, :2]
    e = np.diff(np.r_[0, tr.zupt.astype(np.int8), 0])
    a, b = np.flatnonzero(e == 1), np.flatnonzero(e == -1)

    def stance(i):  # ours ending nearest GCP i's time (GCP times are stride ends)
        j = int(np.argmin(np.abs(t[b - 1] - cp_t[i])))
        assert t[a[j]] - 0.05 <= cp_t[i] <= t[b[j] - 1] + 0.05, (i, cp_t[i])
        return a[j], b[j]

    def open_loop(i):
        (_, k0), (a1, b1) = stance(i), stance(i + 1)
        k0, k1 = k0 - 1, (a1 + b1) // 2
        ba = np.asarray(tr.meta["acc_bias"]).reshape(-1, 3)[k0 if np.ndim(tr.meta["acc_bias"])
                                                               == 2 else 0]
        bg = np.asarray(tr.meta["gyr_bias"]).reshape(-1, 3)[k0 if np.ndim(tr.meta["gyr_bias"])
                                                               == 2 else 0]
        r = Rotation.from_quat(np.asarray(tr.quat_wxyz)[k0, [1, 2, 3, 0]])
        v, p = np.zeros(3), np.zeros(3)
        for k in range(k0 + 1, k1 + 1):
            dt = t[k] - t[k - 1]
            f0 = r.apply(rec.acc[k] - ba)
            r = r * Rotation.from_rotvec((rec.gyr[k] - bg) * dt)
            an = 0.5 * (f0 + r.apply(rec.acc[k] - ba)) - [0.0, 0.0, tr.meta["g"]]
            p += v * dt + 0.5 * an * dt * dt
            v += an * dt
        filt = np.linalg.norm(tr.pos[k1, :2] - tr.pos[k0, :2])
        return np.linalg.norm(p[:2]), np.linalg.norm(v), filt, np.linalg.norm(cp[i + 1] - cp[i])

    imu, v_end, filt, gcp = open_loop(30)
    assert 0.6 < imu < 0.8 and v_end < 0.15 and abs(filt - imu) < 0.1, (imu, v_end, filt)
    assert gcp > 1.25 and gcp - imu > 0.5, gcp
    imu, v_end, filt, gcp = open_loop(28)
    assert abs(imu - gcp) < 0.1 and v_end < 0.15 and abs(filt - gcp) < 0.1, (imu, gcp, filt)
    # no pivot on the ground: stances 30 and 31 turn a few degrees about the vertical
    for i in (30, 31):
        s0, s1 = stance(i)
        w_up = Rotation.from_quat(np.asarray(tr.quat_wxyz)[s0:s1][:, [1, 2, 3, 0]]).apply(
            rec.gyr[s0:s1])[:, 2]
        assert abs(np.degrees(np.sum(w_up * np.diff(t[s0:s1 + 1])))) < 5.0
