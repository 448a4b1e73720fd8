"""The innovation gate on external position fixes (``FootSettings.fix_gate_prob``,
``fix_gate_max_rejects``): displaced fixes are rejected and change nothing, consistent fixes
pass untouched, a drifted INS still takes fixes after a long gap (the reset rule), and the NIS
of a hand-computed 2-D case is the closed form."""

import math
import warnings

import numpy as np
import pytest
from scipy.stats import chi2

import strapdown as sd
from _gait import square_walk
from strapdown.navigation import NavigationWarning
from strapdown.simulate import SensorModel, imu_model

MODEL = imu_model("ideal", mag=None, gyr=SensorModel(noise_density=5e-4),
                  acc=SensorModel(noise_density=2e-3))
SIGMA = 0.05


def _biased(rec, k0):
    """``rec`` with a gyro z and an accelerometer x bias from sample ``k0`` (after the rest):
    the INS drifts by metres and, not knowing the biases, beyond its own covariance."""
    rec.gyr = rec.gyr.copy()
    rec.acc = rec.acc.copy()
    rec.gyr[k0:, 2] += math.radians(1.5)
    rec.acc[k0:, 0] += 0.05
    return rec


@pytest.fixture(scope="module")
def walk():
    return _biased(sd.simulate(square_walk(side_strides=5), MODEL, 200.0, seed=1), 600)


def _fixes(rec, k, seed=0):
    p = rec.truth.pos[k] + np.random.default_rng(seed).normal(0.0, SIGMA, (len(k), 3))
    return rec.t[k], p


def _track(rec, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NavigationWarning)
        return sd.track(rec, mode="foot", **{"fix_sigma_m": SIGMA, **kw})


def test_two_fixes_displaced_by_5_m_are_rejected_and_change_nothing(walk):
    k = np.arange(0, len(walk), 200)  # 1 Hz
    t, p = _fixes(walk, k)
    bad = [8, 15]  # after the fixes that fit the frame's yaw (the first 2 m)
    p_out = p.copy()
    p_out[bad, 0] += 5.0 * math.cos(0.6)
    p_out[bad, 1] += 5.0 * math.sin(0.6)
    with pytest.warns(NavigationWarning, match=r"2 of \d+ fixes rejected by the innovation "
                      r"gate \(NIS above 16\.3") as w:
        gated = sd.track(walk, mode="foot", fixes=(t, p_out), fix_sigma_m=SIGMA)
    msg = next(str(x.message) for x in w if "innovation gate" in str(x.message))
    assert f"{t[bad[0]]:.2f}, {t[bad[1]]:.2f} s" in msg
    info = gated.meta["fixes"]
    assert np.array_equal(np.flatnonzero(info["rejected"]), np.array(bad) - 1)  # 0 = origin
    assert not info["forced"].any()
    assert np.all(info["nis"][np.array(bad) - 1] > 100.0)
    np.testing.assert_array_equal(info["correction"][np.array(bad) - 1], 0.0)
    # The same as a run that never had those two fixes (smoothing included).
    keep = np.setdiff1d(np.arange(len(k)), bad)
    without = _track(walk, fixes=(t[keep], p[keep]))
    assert np.max(np.linalg.norm(gated.pos - without.pos, axis=1)) < 1e-9
    np.testing.assert_allclose(info["nis"][info["rejected"] == 0],
                               without.meta["fixes"]["nis"], rtol=1e-12)
    # Without the gate they pull the track by metres.
    open_ = _track(walk, fixes=(t, p_out), fix_gate_prob=None)
    assert not open_.meta["fixes"]["rejected"].any()
    assert np.max(np.linalg.norm(open_.pos - without.pos, axis=1)) > 1.0


def test_consistent_fixes_every_second_pass_the_gate_bit_identically(walk):
    t, p = _fixes(walk, np.arange(0, len(walk), 200))
    on = _track(walk, fixes=(t, p))
    off = _track(walk, fixes=(t, p), fix_gate_prob=None)
    one = _track(walk, fixes=(t, p), fix_gate_prob=1.0)
    assert not on.meta["fixes"]["rejected"].any()
    for name in ("pos", "vel", "quat_wxyz", "pos_std"):
        assert np.array_equal(getattr(on, name), getattr(off, name)), name
        assert np.array_equal(getattr(one, name), getattr(off, name)), name
    info = on.meta["fixes"]
    assert info["gate_threshold"] == pytest.approx(16.266, abs=1e-3)
    assert off.meta["fixes"]["gate_threshold"] == math.inf
    # The NIS is at least the per-axis sum's share and averages near the dimension (3).
    diag = np.sum(info["innovation"] ** 2 / info["innovation_var"], axis=1)
    assert np.all(np.isfinite(info["nis"])) and 0.5 < float(np.mean(info["nis"])) < 6.0
    np.testing.assert_allclose(info["nis"], diag, rtol=0.5)


def test_a_long_gap_is_closed_by_the_reset_rule():
    rec = _biased(sd.simulate(square_walk(side_strides=18), MODEL, 100.0, seed=1), 300)
    # Fixes each second for the first 8 s, then none for 60 s of biased drift, then again.
    late0 = 6800
    k = np.r_[np.arange(0, 800, 100), np.arange(late0, len(rec), 100)]
    t, p = _fixes(rec, k)
    n_max = 3
    tr = _track(rec, hde=False, fixes=(t, p), fix_gate_max_rejects=n_max)
    info = tr.meta["fixes"]
    late = np.flatnonzero(info["index"] >= late0)
    thr = chi2.ppf(0.999, 3)
    assert info["nis"][late[0]] > thr, "the INS must have drifted beyond its covariance"
    assert info["rejected"][late[0]]
    applied = late[~info["rejected"][late]]
    assert applied[0] - late[0] <= n_max  # within max_rejects + 1 fixes
    assert info["forced"][applied[0]] and info["forced"].sum() == 1
    assert np.all(info["rejected"][late[: applied[0] - late[0]]])
    # After that the fixes are taken and the track ends where the ungated one does.
    assert not info["rejected"][applied[0]:].any()
    free = _track(rec, hde=False, fixes=(t, p), fix_gate_prob=None)
    truth = rec.truth.pos[-1, :2]
    assert np.linalg.norm(tr.pos[-1, :2] - truth) < 0.15
    assert np.linalg.norm(tr.pos[-1, :2] - free.pos[-1, :2]) < 0.1
    # A gate without the rule would never have closed the gap this quickly: with a longer
    # run of rejections allowed, the first late fix applied comes later.
    strict = _track(rec, hde=False, fixes=(t, p), fix_gate_max_rejects=1)
    s_info = strict.meta["fixes"]
    assert not s_info["rejected"][late[1]] and s_info["forced"][late[1]]
    with pytest.warns(NavigationWarning, match=r"applied regardless after 3 rejections"):
        sd.track(rec, hde=False, fixes=(t, p), fix_sigma_m=SIGMA)


def _still(n=200, rate=100.0):
    t = np.arange(n) / rate
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1))
    return sd.Recording(t=t, gyr=np.zeros((n, 3)), acc=acc, source="still")


@pytest.mark.parametrize("dims", [2, 3])
def test_the_nis_of_a_hand_computed_case_and_the_quantile_of_its_dimension(dims):
    # At rest, level, position 1-σ 0.5 m (x, y independent: P = 0.25 I), a fix 1 sample after
    # the origin, σ = 0.1 m: S = (0.25 + 0.01) I over the observed axes, νᵀS⁻¹ν = |ν|²/0.26.
    rec = _still()
    sp, sf = 0.5, 0.1
    s = sp**2 + sf**2
    nis_want = 15.0  # above χ²(0.999, 2) = 13.8, below χ²(0.999, 3) = 16.3
    a = math.sqrt(nis_want * s)
    nu = np.array([a * 0.6, -a * 0.8, 0.0])[:dims]
    fixes = (rec.t[[0, 1]], np.vstack([np.zeros(dims), nu]))
    tr = _track(rec, hde=False, smooth=False, init_pos_sigma=sp, fixes=fixes, fix_sigma_m=sf,
                fix_frame_yaw_rad=0.0)
    info = tr.meta["fixes"]
    # One step of propagation at rest adds ~1e-10 m² to P: the closed form to 1e-6.
    np.testing.assert_allclose(info["nis"][0], nis_want, rtol=1e-6)
    np.testing.assert_allclose(info["innovation"][0, :dims], nu, atol=1e-9)
    assert info["gate_threshold"] == pytest.approx(chi2.ppf(0.999, dims))
    assert bool(info["rejected"][0]) == (dims == 2)
    moved = np.linalg.norm(tr.pos[1, :2] - tr.pos[0, :2])
    if dims == 2:
        assert moved < 1e-6
    else:  # applied: the scalar gain P/S per axis
        np.testing.assert_allclose(tr.pos[1, :2] - tr.pos[0, :2], sp**2 / s * nu[:2],
                                   atol=1e-6)


def test_bad_gate_settings_are_refused(walk):
    t, p = _fixes(walk, np.arange(0, len(walk), 400))
    for prob in (0.0, 1.5, -0.1, math.nan):
        with pytest.raises(ValueError, match="fix_gate_prob"):
            sd.track(walk, fixes=(t, p), fix_gate_prob=prob)
    for n in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="fix_gate_max_rejects"):
            sd.track(walk, fixes=(t, p), fix_gate_max_rejects=n)
    with pytest.raises(ValueError, match="fix_gate"):
        sd._core.foot_ins(np.full(3, 0.01), np.zeros((3, 3)), np.tile([0, 0, 9.8], (3, 1)),
                          None, np.full(3, np.nan), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                          None, sd.FootSettings().core_params(9.8, False),
                          fix_index=np.array([1]), fix_pos=np.zeros((1, 3)),
                          fix_sigma=np.array([0.1]), fix_gate=-1.0)
