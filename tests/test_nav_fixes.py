"""External position fixes fused into the foot INS (``FootSettings.fixes``): noisy fixes pull
a biased INS back to within their noise, a single update matches the closed form, a rotated
and shifted fix frame is recovered, no fixes change nothing, and bad fixes are refused or
skipped with a warning."""

import math
import warnings

import numpy as np
import pytest

import strapdown as sd
from _gait import square_walk
from strapdown.navigation import NavigationWarning, fix_frame_positions
from strapdown.simulate import SensorModel, imu_model

MODEL = imu_model("ideal", mag=None, gyr=SensorModel(noise_density=5e-4),
                  acc=SensorModel(noise_density=2e-3))
SIGMA = 0.05


@pytest.fixture(scope="module")
def walk():
    """A square walk whose gyro z and accelerometer x gain biases after the initial rest:
    unaided, the INS drifts by about a metre."""
    rec = sd.simulate(square_walk(side_strides=5), MODEL, 200.0, seed=1)
    rec.gyr = rec.gyr.copy()
    rec.acc = rec.acc.copy()
    rec.gyr[600:, 2] += math.radians(1.5)
    rec.acc[600:, 0] += 0.05
    return rec


def _fixes(rec, every=200, seed=0, yaw=0.0, shift=(0.0, 0.0, 0.0)):
    """Truth at every ``every``-th sample plus N(0, SIGMA²) noise, in a frame whose axes are
    turned by ``yaw`` rad from the navigation frame and whose origin is at ``shift``."""
    k = np.arange(0, len(rec), every)
    p = rec.truth.pos[k] + np.random.default_rng(seed).normal(0.0, SIGMA, (len(k), 3))
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # R(−yaw): nav → fix frame
    return rec.t[k], p @ rot.T + np.asarray(shift), k


def _track(rec, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NavigationWarning)
        return sd.track(rec, mode="foot", hde=False, smooth=False, **kw)


def test_fixes_pull_a_biased_ins_back_within_their_noise(walk):
    free = _track(walk)
    t, p, k = _fixes(walk)
    tr = _track(walk, fixes=(t, p), fix_sigma_m=SIGMA)
    truth = walk.truth.pos
    err_free = np.linalg.norm(free.pos[:, :2] - truth[:, :2], axis=1)
    err = np.linalg.norm(tr.pos[:, :2] - truth[:, :2], axis=1)
    assert err_free.max() > 0.6, "the biases must make the unaided INS drift"
    info = tr.meta["fixes"]
    assert info["used"] == len(k) - 1 and info["dims"] == 3
    at = info["index"]
    assert np.array_equal(at, k[1:])  # fixes at sample times land on those samples
    # At the fixes: the filter's own 1-σ is below the fixes' (P σ²/(P + σ²) < σ²), and the
    # error is consistent with it (per axis RMS within 2 of the filter's σ).
    std = tr.pos_std[at]
    assert np.all(std < SIGMA)
    rms = np.sqrt(np.mean((tr.pos[at] - truth[at]) ** 2, axis=0))
    assert np.all(rms < 2.0 * std.mean(axis=0)), (rms, std.mean(axis=0))
    assert np.all(rms > 0.2 * std.mean(axis=0))  # not suspiciously better than the fixes
    assert err.max() < 0.35 * err_free.max()
    # Innovations are consistent with their variance (normalised squares average ~ ≤ 1).
    nis = info["innovation"] ** 2 / info["innovation_var"]
    assert 0.05 < float(np.nanmean(nis)) < 2.0


def test_one_fix_gives_the_closed_form_posterior_variance(walk):
    free = _track(walk)
    k = 2500  # mid-swing
    prior = free.pos_std[k] ** 2
    # Origin at sample 0 (the INS starts at 0 there), one update at sample k.
    # No gate: the biases put the INS 0.9 m off at σ 0.2 m (NIS 18.6), and the gate would
    # reject this one fix (tests/test_nav_fix_gate.py); here the update itself is checked.
    tr = _track(walk, fixes=(walk.t[[0, k]], walk.truth.pos[[0, k]]), fix_sigma_m=SIGMA,
                fix_frame_yaw_rad=0.0, fix_gate_prob=None)
    want = prior * SIGMA**2 / (prior + SIGMA**2)
    # The posterior covariance is nearly diagonal in position, so per axis the scalar form
    # holds to a small fraction.
    np.testing.assert_allclose(tr.pos_std[k] ** 2, want, rtol=0.05)
    np.testing.assert_allclose(tr.meta["fixes"]["innovation_var"][0], prior + SIGMA**2,
                               rtol=1e-9)
    assert np.array_equal(tr.pos[:k], free.pos[:k])  # nothing changes before the fix


def test_a_fix_frame_turned_30_degrees_and_shifted_is_recovered(walk):
    yaw = math.radians(30.0)
    t, p, _ = _fixes(walk, yaw=yaw, shift=(12.0, -4.0, 1.5))
    tr = _track(walk, fixes=(t, p), fix_sigma_m=SIGMA)
    info = tr.meta["fixes"]
    assert abs(info["yaw_rad"] - yaw) < math.radians(2.0), math.degrees(info["yaw_rad"])
    ref = _track(walk, fixes=_fixes(walk)[:2], fix_sigma_m=SIGMA)
    assert np.max(np.linalg.norm(tr.pos - ref.pos, axis=1)) < 0.15
    # Mapped back into the fixes' frame, the track runs through the fixes.
    in_fix = fix_frame_positions(tr)
    at = info["index"]
    assert np.sqrt(np.mean(np.sum((in_fix[at] - p[1:]) ** 2, axis=1))) < 2.5 * SIGMA
    # A given yaw is used as given.
    given = _track(walk, fixes=(t, p), fix_sigma_m=SIGMA, fix_frame_yaw_rad=yaw)
    assert given.meta["fixes"]["yaw_from"] == "given"
    assert np.max(np.linalg.norm(given.pos - tr.pos, axis=1)) < 0.15


def test_horizontal_fixes_leave_the_height_alone_and_a_time_offset_shifts_them(walk):
    t, p, k = _fixes(walk)
    free = _track(walk)
    tr = _track(walk, fixes=(t, p[:, :2]), fix_sigma_m=SIGMA)
    assert tr.meta["fixes"]["dims"] == 2
    at = tr.meta["fixes"]["index"]
    # Height is not observed: its uncertainty at the fixes stays the free INS's (3-D fixes
    # bring it below σ).
    np.testing.assert_allclose(tr.pos_std[at, 2], free.pos_std[at, 2], rtol=0.05)
    assert np.median(free.pos_std[at, 2]) > SIGMA
    err = np.linalg.norm(tr.pos[:, :2] - walk.truth.pos[:, :2], axis=1)
    assert err.max() < 0.35 * np.linalg.norm(free.pos[:, :2] - walk.truth.pos[:, :2],
                                             axis=1).max()
    # Fix times on a clock 3 s behind the recording's: the offset puts them back.
    shifted = _track(walk, fixes=(t - 3.0, p[:, :2]), fix_sigma_m=SIGMA, fix_time_offset_s=3.0)
    assert np.array_equal(shifted.meta["fixes"]["index"], tr.meta["fixes"]["index"])
    # Per-fix sigmas: a huge one is a fix that hardly pulls.
    sig = np.full(len(t), SIGMA)
    sig[1:] = 1e3
    loose = _track(walk, fixes=(t, p), fix_sigma_m=sig)
    assert np.max(np.abs(loose.pos - free.pos)) < 0.01


def test_no_fixes_and_unusable_fixes_leave_the_output_bit_identical(walk):
    free = _track(walk)
    t, p, _ = _fixes(walk)
    late = (t + 1e3, p)
    with pytest.warns(NavigationWarning, match="outside the recording's time range"):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", ".*0 usable fix", NavigationWarning)
            out = sd.track(walk, mode="foot", hde=False, smooth=False, fixes=late)
    for name in ("pos", "vel", "quat_wxyz", "pos_std"):
        assert np.array_equal(getattr(out, name), getattr(free, name)), name
    assert out.meta["fixes"]["used"] == 0 and out.meta["fixes"]["skipped_outside"] == len(t)
    assert free.meta["fixes"] is None
    # The default pipeline (HDE, smoothing) with fixes=None is today's pipeline: the kernel
    # is called without fix arguments and returns no fix entries.
    d = sd.track(walk)
    assert d.meta["fixes"] is None


def test_bad_fixes_are_skipped_with_a_warning_or_refused(walk, tmp_path):
    t, p, _ = _fixes(walk)
    p = p.copy()
    p[3] = np.nan
    t2 = t.copy()
    t2[-1] = walk.t[-1] + 5.0
    with pytest.warns(NavigationWarning) as rec:
        tr = sd.track(walk, hde=False, fixes=(t2, p))
    msgs = " | ".join(str(w.message) for w in rec)
    assert "NaN/Inf" in msgs and "fix 3" in msgs and "outside" in msgs
    assert tr.meta["fixes"]["used"] == len(t) - 3  # origin, NaN and late one not updates
    with pytest.raises(ValueError, match=r"expected t \(M,\) s and pos \(M, 3\)"):
        sd.track(walk, fixes=(t, p[:, :1]))
    with pytest.raises(ValueError, match="fix_sigma_m has shape"):
        sd.track(walk, fixes=(t, p), fix_sigma_m=np.ones(3))
    with pytest.raises(ValueError, match=r"fix_sigma_m\[0\]"):
        sd.track(walk, fixes=(t, p), fix_sigma_m=-1.0)
    with pytest.raises(TypeError, match="fixes: got int"):
        sd.track(walk, fixes=3)
    with pytest.warns(NavigationWarning, match="not in time order"):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", ".*NaN/Inf", NavigationWarning)
            sd.track(walk, hde=False, fixes=(t[::-1], p[::-1]))
    with pytest.warns(NavigationWarning, match="reach only"):
        sd.track(walk, hde=False, fixes=(t[:2], walk.truth.pos[:2]))
    # A TUM file of fixes with a bad line names the file and the line.
    f = tmp_path / "fixes.tum"
    f.write_text("0.0 0 0 0 0 0 0 1\n1.0 abc 0 0 0 0 0 1\n")
    with pytest.raises(ValueError, match="line 2"):
        sd.track(walk, fixes=f)


def test_fixes_from_a_tum_file_a_trajectory_and_checkpoints_agree(walk, tmp_path):
    from strapdown.io import write_tum
    from strapdown.recording import Checkpoints

    t, p, _ = _fixes(walk)
    a = _track(walk, fixes=(t, p))
    f = tmp_path / "fixes.tum"
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    write_tum(f, t, p, q)
    b = _track(walk, fixes=f)
    np.testing.assert_allclose(b.pos, a.pos, atol=1e-6)  # the file keeps ~9 digits
    c = _track(walk, fixes=Checkpoints(t=t, pos=p[:, :2], frame="map"))
    assert c.meta["fixes"]["dims"] == 2


def test_offline_smoothing_spreads_each_fix_back_over_the_interval_before_it(walk):
    t, p, _ = _fixes(walk, every=400)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NavigationWarning)
        tr = sd.track(walk, mode="foot", hde=False, fixes=(t, p), fix_sigma_m=SIGMA)
    truth = walk.truth.pos[:, :2]
    causal = np.linalg.norm(tr.meta["pos_causal"][:, :2] - truth, axis=1)
    smooth = np.linalg.norm(tr.pos[:, :2] - truth, axis=1)
    assert np.sqrt(np.mean(smooth**2)) < 0.7 * np.sqrt(np.mean(causal**2))
    info = tr.meta["fixes"]
    # The corrections the filter reports are the position steps it made at the fixes.
    jump = tr.meta["pos_causal"][info["index"]] - tr.meta["pos_causal"][info["index"] - 1]
    vel = tr.vel
    pred = 0.5 * (vel[info["index"]] + vel[info["index"] - 1]) * np.diff(walk.t)[0]
    np.testing.assert_allclose(jump - pred, info["correction"], atol=5e-3)
    assert np.abs(info["correction"]).max() > 0.1


def test_a_footprint_fix_is_moved_to_the_nearest_stance(walk):
    free = _track(walk)
    zv = free.zupt
    ends = np.flatnonzero(np.diff(zv.astype(int)) == -1)  # last stance sample of each stance
    k = ends[2:8]
    t = np.r_[walk.t[0], walk.t[k] + 0.1]  # stamped 0.1 s into the swing
    p = walk.truth.pos[np.r_[0, k]]
    tr = _track(walk, fixes=(t, p), fix_stance_window_s=0.3)
    assert np.array_equal(tr.meta["fixes"]["index"], k)
    assert tr.zupt[tr.meta["fixes"]["index"]].all()
    plain = _track(walk, fixes=(t, p))
    assert not plain.zupt[plain.meta["fixes"]["index"]].any()


HEEL = np.array([-0.09, 0.02, -0.09])  # m, sensor frame: foot_gx5's footprint point, about


def _heel_fixes(rec, lever, every=200, seed=0):
    """Fixes of the body point ``lever`` (truth ``p + R l``) at every ``every``-th sample,
    N(0, SIGMA²) noise."""
    from strapdown.rotations import quat_rotate

    k = np.arange(0, len(rec), every)
    pt = rec.truth.pos[k] + quat_rotate(rec.truth.quat_wxyz[k], np.broadcast_to(lever, (len(k), 3)))
    return rec.t[k], pt + np.random.default_rng(seed).normal(0.0, SIGMA, (len(k), 3))


def test_fixes_of_a_body_point_are_better_with_their_lever_than_as_the_imu(walk):
    lever = 2.5 * HEEL  # a T265 a hand-width away: large enough to see through the noise
    t, p = _heel_fixes(walk, lever)
    truth = walk.truth.pos
    # Output at the IMU in both, so the two are scored on the same point.
    with_lever = _track(walk, fixes=(t, p), fix_lever_arm_m=tuple(lever))
    as_imu = _track(walk, fixes=(t, p), fix_lever_arm_m=None)
    assert with_lever.meta["fixes"]["lever_arm_m"] is not None
    assert as_imu.meta["fixes"]["lever_arm_m"] is None

    def rms(tr):
        return float(np.sqrt(np.mean(np.sum((tr.pos[:, :2] - truth[:, :2]) ** 2, axis=1))))

    e_lever, e_imu = rms(with_lever), rms(as_imu)
    assert e_lever < 0.6 * e_imu, (e_lever, e_imu)  # measured 0.114 vs 0.274 m
    # With the lever the fixes' innovations are noise-sized (σ = 5 cm); as the IMU they carry
    # the rotated offset.
    nis = lambda tr: float(np.nanmean(tr.meta["fixes"]["innovation"] ** 2  # noqa: E731
                                      / tr.meta["fixes"]["innovation_var"]))
    assert nis(with_lever) < 1.3 and nis(as_imu) > 1.3 * nis(with_lever)


def test_the_fix_lever_defaults_to_lever_arm_m_and_the_output_point_is_the_fixes(walk):
    t, p = _heel_fixes(walk, HEEL)
    a = _track(walk, fixes=(t, p), lever_arm_m=tuple(HEEL))
    b = _track(walk, fixes=(t, p), lever_arm_m=tuple(HEEL), fix_lever_arm_m=tuple(HEEL))
    for name in ("pos", "vel", "quat_wxyz", "pos_std"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.allclose(a.meta["fixes"]["lever_arm_m"], HEEL)
    # The fixes' own frame: the output (the heel) mapped there lands on the fixes.
    at = a.meta["fixes"]["index"]
    d = fix_frame_positions(a)[at, :2] - p[1:, :2]
    assert float(np.sqrt(np.mean(np.sum(d**2, axis=1)))) < 2 * SIGMA
    # Without lever_arm_m the default is the IMU: the same as None.
    c = _track(walk, fixes=(t, p))
    e = _track(walk, fixes=(t, p), fix_lever_arm_m=None)
    assert np.array_equal(c.pos, e.pos) and c.meta["fixes"]["lever_arm_m"] is None


def test_a_bad_fix_lever_is_refused(walk):
    t, p = _heel_fixes(walk, HEEL)
    for bad in ((0.1, 0.0), (0.1, np.nan, 0.0), "heel", ((0.1, 0.0, 0.0),)):
        with pytest.raises(ValueError, match="fix_lever_arm_m"):
            _track(walk, fixes=(t, p), fix_lever_arm_m=bad)
    with pytest.raises(ValueError, match="fix_lever"):
        sd._core.foot_ins(np.full(3, 0.01), np.zeros((3, 3)), np.tile([0, 0, 9.8], (3, 1)),
                          None, np.full(3, np.nan), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                          None, sd.FootSettings().core_params(9.8, False),
                          fix_index=np.array([1]), fix_pos=np.zeros((1, 3)),
                          fix_sigma=np.array([0.1]), fix_lever=(np.inf, 0.0, 0.0))
