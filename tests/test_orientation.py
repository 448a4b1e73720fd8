"""Orientation methods: eq 3.33 tilt, the report's KF (eq 3.34), complementary, Madgwick, Mahony.

Truth comes from scipy's Rotation (independent of the Rust core), the peer library ``ahrs``, and
closed-form bounds.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from _orient import G, angle, constant_rate, rot, sensors, tilt_error, wxyz
from strapdown import orientation as so
from strapdown.rotations import convert_orientation

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
BROAD = DATA / "broad"

FILTERS = ["seed-kf", "complementary", "madgwick", "mahony", "hybrid"]


# --- eq 3.33 ------------------------------------------------------------------------------


def test_tilt_recovers_random_orientations_to_1e9():
    truth = Rotation.random(3000, random_state=1)
    ypr = truth.as_euler("ZYX")  # yaw, pitch, roll
    truth = truth[np.abs(ypr[:, 1]) < np.radians(88)]
    acc, mag = sensors(truth)
    res = sd.estimate_orientation(np.zeros_like(acc), acc, mag, rate=100.0, method="tilt")
    assert np.max(angle(res.quat_wxyz, wxyz(truth))) < 1e-9
    rpy = so.tilt_angles(acc, mag)
    ref = truth.as_euler("ZYX")[:, ::-1]
    d = rpy - ref
    d[:, [0, 2]] = (d[:, [0, 2]] + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(d)) < 1e-9
    # Without magnetometer: the same roll and pitch, yaw 0.
    rp = so.tilt_angles(acc)
    assert np.max(np.abs(rp[:, 1] - ref[:, 1])) < 1e-9 and np.all(rp[:, 2] == 0)


def test_tilt_yaw_is_enu_x_towards_north_is_plus_90():
    truth = Rotation.from_euler("z", 90, degrees=True)  # sensor x -> ENU y (north)
    acc, mag = sensors(truth)
    assert np.isclose(so.tilt_angles(acc, mag)[2], np.pi / 2, atol=1e-12)
    east = Rotation.identity()
    acc, mag = sensors(east)
    assert abs(so.tilt_angles(acc, mag)[2]) < 1e-12


def test_tilt_unusable_samples_are_nan_with_warning():
    acc = np.array([[0.0, 0.0, G], [np.nan, 0.0, G], [0.0, 0.0, 0.0]])
    with pytest.warns(so.OrientationWarning, match="2 of 3"):
        rpy = so.tilt_angles(acc)
    assert np.isfinite(rpy[0]).all() and np.isnan(rpy[1:]).all()
    with pytest.warns(so.OrientationWarning, match="undefined"):
        res = sd.estimate_orientation(np.zeros((3, 3)), acc, rate=10.0, method="tilt")
    assert res.valid.tolist() == [True, False, False]
    assert np.isnan(res.euler_rpy()[1:]).all()


# --- the filters on perfect data ----------------------------------------------------------


@pytest.mark.parametrize("method", FILTERS)
def test_filters_track_perfect_constant_rotation(method):
    dt, w = 0.01, np.array([0.4, -0.3, 0.7])
    truth, gyr, acc, mag = constant_rate(Rotation.random(random_state=5), w, dt, 3000)
    res = sd.estimate_orientation(gyr, acc, mag, rate=1 / dt, method=method)
    err = angle(res.quat_wxyz, wxyz(truth))
    if method == "madgwick":
        # The published step compares the previous estimate with the new sample and takes a
        # normalised step of β: it chatters within one sample of rotation plus 2β dt.
        bound = (np.linalg.norm(w) + 2 * res.settings.beta) * dt
        assert 0.2 * bound < err.max() < bound
    else:
        assert err.max() < 1e-6, err.max()


@pytest.mark.parametrize("method", FILTERS)
def test_imu_inclination_converges_from_wrong_start(method):
    dt, w = 0.02, np.array([0.05, -0.02, 0.3])
    q0 = Rotation.from_euler("ZYX", [40, 20, -30], degrees=True)
    truth, gyr, acc, _ = constant_rate(q0, w, dt, 6000)
    wrong = Rotation.from_rotvec([1.0, -0.6, 0.2]) * q0
    res = sd.estimate_orientation(gyr, acc, rate=1 / dt, method=method, init=tuple(wxyz(wrong)))
    err = tilt_error(res.quat_wxyz, wxyz(truth))
    assert err[0] > 0.9
    bound = (np.linalg.norm(w) + 2 * 0.1) * dt if method == "madgwick" else 1e-3
    if method == "hybrid":
        # Part of the 66° start is read as bias (the innovation gate passes corrections below
        # about 16° here) and the bias loop gives it back slowly (0.4° left after 120 s).
        bound = 0.05
    assert err[-1] < bound, err[-1]


def test_6d_complementary_keeps_gyro_heading():
    dt = 0.01
    truth, gyr, acc, _ = constant_rate(Rotation.from_euler("ZYX", [50, 10, 5], degrees=True),
                                       [0.0, 0.0, 0.2], dt, 1000)
    res = sd.estimate_orientation(gyr, acc, rate=1 / dt, method="complementary",
                                  init=tuple(wxyz(truth[0])))
    assert np.max(angle(res.quat_wxyz, wxyz(truth))) < 1e-9


# --- stepping, timing, signs --------------------------------------------------------------


@pytest.mark.parametrize("method", ["tilt", *FILTERS])
def test_batch_equals_stepping_with_variable_dt(method):
    rng = np.random.default_rng(3)
    n = 500
    t = np.cumsum(rng.uniform(0.005, 0.02, n))
    truth = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0))
    acc, mag = sensors(truth, noise=0.01, seed=4)
    gyr = rng.normal(scale=0.5, size=(n, 3))
    batch = sd.estimate_orientation(gyr, acc, mag, t=t, method=method).quat_wxyz
    cls = {"tilt": so.Tilt, "seed-kf": so.SeedKF, "complementary": so.Complementary,
           "madgwick": so.Madgwick, "mahony": so.Mahony, "hybrid": so.Hybrid}[method]
    f = cls()
    steps = np.array([f.update(gyr[k], acc[k], mag[k], dt=t[k] - t[k - 1] if k else 1.0)
                      for k in range(n)])
    assert np.array_equal(batch, steps)
    # Chunked runs continue the same state.
    g = cls()
    chunked = np.vstack([g.run(gyr[:200], acc[:200], mag[:200], t=t[:200]),
                         g.run(gyr[200:], acc[200:], mag[200:], t=t[200:])])
    assert np.array_equal(batch, chunked)


def test_rate_and_equivalent_time_stamps_agree():
    truth, gyr, acc, mag = constant_rate(Rotation.random(random_state=2), [0.1, 0.2, 0.3],
                                         0.01, 500)
    a = sd.estimate_orientation(gyr, acc, mag, rate=100.0)
    b = sd.estimate_orientation(gyr, acc, mag, t=np.arange(500) * 0.01)
    assert np.max(np.abs(a.quat_wxyz - b.quat_wxyz)) < 1e-12
    np.testing.assert_allclose(a.t, b.t, atol=1e-12)


@pytest.mark.parametrize("method", FILTERS)
def test_q_and_minus_q_start_give_the_same_rotations(method):
    rng = np.random.default_rng(8)
    n = 300
    truth = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0))
    acc, mag = sensors(truth, noise=0.02, seed=9)
    gyr = rng.normal(scale=0.3, size=(n, 3))
    q0 = wxyz(truth[0])
    a = sd.estimate_orientation(gyr, acc, mag, rate=100.0, method=method, init=tuple(q0))
    b = sd.estimate_orientation(gyr, acc, mag, rate=100.0, method=method, init=tuple(-q0))
    assert np.max(angle(a.quat_wxyz, b.quat_wxyz)) < 1e-12


def test_seed_kf_yaw_through_180_has_no_jump():
    rate, n = 100.0, 4001
    yaw = np.radians(160.0) + np.radians(40.0) * np.arange(n) / (n - 1)  # 160° → 200°
    truth = Rotation.from_euler("ZYX", np.c_[yaw, np.full(n, 0.1), np.full(n, -0.2)])
    wz = np.radians(40.0) / ((n - 1) / rate)
    # Body rate of a pure yaw rotation at fixed roll/pitch: R_{k+1} = Rz(dψ) R_k.
    gyr = truth.inv().apply([0.0, 0.0, wz])
    acc, mag = sensors(truth, noise=0.005, seed=1)
    f = so.SeedKF(rate=rate)
    q = np.array([f.update(gyr[k], acc[k], mag[k]) for k in range(n)])
    steps = angle(q[1:], q[:-1])
    assert steps.max() < np.radians(0.5)
    assert np.max(angle(q, wxyz(truth))) < np.radians(2.0)
    assert f.angles_rpy[2] < -np.radians(150)  # wrapped past +180° to about -160°


def test_euler_helper_matches_scipy():
    truth, gyr, acc, mag = constant_rate(Rotation.from_euler("ZYX", [100, 30, -20],
                                                             degrees=True),
                                         [0.0, 0.0, 0.1], 0.01, 100)
    res = sd.estimate_orientation(gyr, acc, mag, rate=100.0, method="complementary")
    ref = rot(res.quat_wxyz).as_euler("ZYX", degrees=True)[:, ::-1]
    np.testing.assert_allclose(res.euler_rpy(degrees=True), ref, atol=1e-9)


# --- cross-check against the ahrs package ---------------------------------------------------


def _ahrs_steps(gyr, acc, mag, dt, q0_enu, beta):
    """ahrs's Madgwick stepped from our start. Its filter uses an earth frame with x north and z
    up (its objective compares against [0, 0, 1] and [b_x, 0, b_z]), i.e. NWU, whatever its
    docstrings say; sensor data are frame-free, so only the orientation is converted. (Its batch
    mode is not used: it initialises MARG runs with an NED e-compass, mixing frames.)"""
    from ahrs.filters import Madgwick as AhrsMadgwick

    f = AhrsMadgwick(gain=beta, frequency=1.0 / np.median(dt[1:]))
    q = convert_orientation(q0_enu, "ENU", "NWU")
    out = [q]
    for k in range(1, len(gyr)):
        if mag is None:
            q = f.updateIMU(q, gyr[k], acc[k], dt=dt[k])
        else:
            q = f.updateMARG(q, gyr[k], acc[k], mag[k], dt=dt[k])
        q = np.asarray(q, dtype=float)
        out.append(q)
    return convert_orientation(np.array(out), "NWU", "ENU")


def _real_or_synthetic(n: int):
    files = sorted(BROAD.glob("*.mat")) if BROAD.is_dir() else []
    if files:
        rec = sd.load(files[0])
        s = slice(20000, 20000 + n)
        return rec.gyr[s], rec.acc[s], rec.mag[s], np.diff(rec.t[s], prepend=0.0)
    rng = np.random.default_rng(11)
    truth = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.03, size=(n, 3)), axis=0))
    acc, mag = sensors(truth, noise=0.03, seed=12)
    return rng.normal(scale=0.6, size=(n, 3)), acc, mag, rng.uniform(0.002, 0.006, n)


@pytest.mark.parametrize("marg", [True, False])
def test_madgwick_matches_ahrs_step_for_step(marg):
    gyr, acc, mag, dt = _real_or_synthetic(3000)
    mag = mag if marg else None
    q0 = wxyz(Rotation.from_euler("ZYX", [30, -10, 170], degrees=True))
    beta = 0.12
    t = np.cumsum(dt)
    ours = sd.estimate_orientation(gyr, acc, mag, t=t, method="madgwick", beta=beta,
                                   init=tuple(q0)).quat_wxyz
    theirs = _ahrs_steps(gyr, acc, mag, np.diff(t, prepend=t[0]), q0, beta)
    assert np.max(np.abs(ours - theirs)) < 1e-9
    # The frame conversion is what makes them agree: unconverted, ahrs drifts elsewhere.
    if marg:
        naive = _ahrs_steps(gyr, acc, mag, np.diff(t, prepend=t[0]),
                            convert_orientation(q0, "NWU", "ENU"), beta)
        assert np.max(angle(ours, naive)) > 0.1


# --- bad input ----------------------------------------------------------------------------


@pytest.mark.parametrize("method", FILTERS)
def test_nan_samples_do_not_poison_the_state(method):
    dt = 0.01
    truth, gyr, acc, mag = constant_rate(Rotation.random(random_state=4), [0.1, 0.0, 0.3],
                                         dt, 1000)
    clean = sd.estimate_orientation(gyr, acc, mag, rate=1 / dt, method=method).quat_wxyz
    gyr, acc, mag = gyr.copy(), acc.copy(), mag.copy()
    gyr[[100, 400]] = np.nan
    acc[[200, 201, 400]] = np.inf
    mag[[300, 400, 600]] = np.nan
    with pytest.warns(so.OrientationWarning) as rec:
        res = sd.estimate_orientation(gyr, acc, mag, rate=1 / dt, method=method)
    msg = str(rec[0].message)
    assert "gyr: 2" in msg and "acc: 3" in msg and "mag: 3" in msg
    q = res.quat_wxyz
    assert np.isfinite(q).all()
    tol = 0.02 if method == "madgwick" else 1e-6
    assert np.max(angle(q, wxyz(truth))) < tol
    assert np.max(angle(q, clean)) < tol


def test_recording_valid_mask_and_leading_bad_samples():
    dt = 0.01
    n = 400
    truth, gyr, acc, mag = constant_rate(Rotation.random(random_state=6), [0.2, 0.1, 0.0],
                                         dt, n)
    valid = np.ones(n, dtype=bool)
    valid[:3] = False
    valid[150:160] = False
    rec = sd.Recording(t=np.arange(n) * dt, gyr=gyr, acc=acc, mag=mag, valid=valid)
    with pytest.warns(so.OrientationWarning) as caught:
        res = sd.estimate_orientation(rec, method="complementary")
    messages = " | ".join(str(w.message) for w in caught)
    assert "gyr: 13 non-finite sample(s) (first at 0)" in messages
    assert "3 of 400 orientations are undefined (NaN rows, first at 0)" in messages
    assert res.valid.tolist() == [False] * 3 + [True] * (n - 3)
    assert np.max(angle(res.quat_wxyz[3:], wxyz(truth[3:]))) < 1e-9
    with pytest.raises(ValueError, match="must not be given with a Recording"):
        sd.estimate_orientation(rec, rate=100.0)


def test_all_nan_magnetometer_falls_back_to_6d():
    truth, gyr, acc, mag = constant_rate(Rotation.random(random_state=7), [0.0, 0.0, 0.2],
                                         0.01, 100)
    with pytest.warns(so.OrientationWarning, match="no magnetometer sample is finite"):
        res = sd.estimate_orientation(gyr, acc, np.full_like(mag, np.nan), rate=100.0)
    assert res.valid.all()


def test_argument_errors():
    gyr = np.zeros((10, 3))
    acc = np.tile([0.0, 0.0, G], (10, 1))
    with pytest.raises(TypeError, match=r"valid settings of MadgwickSettings are \['beta'"):
        sd.estimate_orientation(gyr, acc, rate=100.0, method="madgwick", bta=0.1)
    with pytest.raises(TypeError, match="settings=MahonySettings"):
        sd.estimate_orientation(gyr, acc, rate=100.0, method="mahony",
                                settings=so.MadgwickSettings())
    with pytest.raises(ValueError, match="exactly one of rate"):
        sd.estimate_orientation(gyr, acc)
    with pytest.raises(ValueError, match="exactly one of rate"):
        sd.estimate_orientation(gyr, acc, rate=100.0, t=np.arange(10.0))
    with pytest.raises(ValueError, match="acc has 9 samples but gyr has 10"):
        sd.estimate_orientation(gyr, acc[:9], rate=100.0)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        sd.estimate_orientation(gyr, acc, np.zeros((10, 2)), rate=100.0)
    t = np.arange(10.0)
    t[6] = t[5]
    with pytest.raises(ValueError, match="sample 6: time stamps must be strictly increasing"):
        sd.estimate_orientation(gyr, acc, t=t)
    with pytest.raises(ValueError, match="unknown orientation method 'ekf'"):
        sd.estimate_orientation(gyr, acc, rate=100.0, method="ekf")
    with pytest.raises(ValueError, match="beta must be a finite number >= 0"):
        so.MadgwickSettings(beta=-1.0)
    with pytest.raises(ValueError, match="init"):
        so.MahonySettings(init="ecompass")
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        so.Madgwick().update([0, 0, 0], [0, 0, G], None, dt=0.0)
    s = so.MadgwickSettings(beta=0.3)
    res = sd.estimate_orientation(gyr, acc, rate=100.0, method="madgwick", settings=s,
                                  init="identity")
    assert res.settings == so.MadgwickSettings(beta=0.3, init="identity")


def test_methods_registry_is_complete_and_documented():
    assert set(so.METHODS) == {"tilt", "seed-kf", "complementary", "madgwick", "mahony", "mekf",
                               "hybrid"}
    for m in so.METHODS.values():
        doc = m.settings.__doc__ or ""
        import dataclasses

        for f in dataclasses.fields(m.settings):
            assert f.name in doc, (m.name, f.name)


# --- real data ----------------------------------------------------------------------------


@pytest.mark.skipif(not BROAD.is_dir(), reason=f"BROAD data not found at {BROAD}")
def test_broad_madgwick_marg_published_level():
    """Madgwick MARG, β = 0.12, started from the first sample's eq 3.33 orientation, on the 14
    stored BROAD trials: mean total RMSE 4.20° ± 0.15° (BROAD protocol, metrics.broad_scores).
    The dataset README gives 4.89° over all 30 trials for the same filter; the stored subset
    has fewer magnet-disturbed trials."""
    from strapdown.metrics import broad_scores

    files = sorted(BROAD.glob("*.mat"))
    assert len(files) == 14
    totals = []
    for path in files:
        rec = sd.load(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", so.OrientationWarning)
            ori = sd.estimate_orientation(rec, method="madgwick", beta=0.12)
        tr = rec.truth
        totals.append(broad_scores(ori.quat_wxyz, tr.quat_wxyz, tr.movement)["total_rmse"])
    assert abs(np.mean(totals) - 4.20) < 0.15, totals


@pytest.mark.parametrize("method", ["mekf", "madgwick"])
def test_input_warnings_point_at_the_callers_line(method):
    gyr = np.zeros((200, 3))
    acc = np.tile([0.0, 0.0, 9.81], (200, 1))
    acc[50] = np.nan
    with pytest.warns(so.OrientationWarning, match="non-finite") as got:
        sd.estimate_orientation(gyr, acc, rate=100.0, method=method)
    assert {w.filename for w in got if "non-finite" in str(w.message)} == {__file__}
