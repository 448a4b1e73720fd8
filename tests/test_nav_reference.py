"""The foot INS and the PyShoe scoring against the dataset authors' published pipeline.

Wagstaff, Peretroukhin, Kelly (IEEE Sensors J. 2020) publish their 9-state ZUPT EKF (open-source
``pyshoe``, ``ins_tools``) and store, per trial, the 2-D ARMSE it reaches with their per-trial
optimal SHOE labels (``trial_error[0]``). ``_reference_ins`` below is an independent
re-statement of that filter from its description (process noise 0.5 m/s² and 0.5 °/s entering
as ``(σ·dt)²`` per step, ZUPT noise 0.01 m/s, tilt from the mean of the first 20 samples, yaw
0, g = 9.8029 m/s², no bias states, no ZARU), run on the raw file so that nothing of ours is in
it but the scoring.
"""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.evaluation import pyshoe_armse

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
VICON = DATA / "pyshoe_vicon"
needs_vicon = pytest.mark.skipif(not VICON.is_dir(), reason=f"PyShoe VICON data not at {VICON}")
TRIALS = ("2017-11-22-11-22-03.mat", "2017-11-22-11-49-03.mat")


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _reference_ins(imu: np.ndarray, zv: np.ndarray, dt: float = 1 / 200) -> np.ndarray:
    """Positions (N, 3) in the file's frame (x, y, up as the authors output them)."""
    g, sa, sg, sv = 9.8029, 0.5, math.radians(0.5), 0.01
    ax, ay, az = imu[:20, :3].mean(0)
    R = Rotation.from_euler("xyz", [math.atan2(-ay, -az), math.atan2(ax, math.hypot(ay, az)),
                                    0.0]).as_matrix()
    P = np.zeros((9, 9))
    P[6:, 6:] = np.eye(3) * math.radians(0.1) ** 2
    Q = np.diag([sa**2] * 3 + [sg**2] * 3)
    H = np.hstack([np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))])
    x = np.zeros((len(imu), 6))
    for k in range(1, len(imu)):
        R_prev = R
        R = R @ Rotation.from_rotvec(imu[k, 3:] * dt).as_matrix()
        a = R @ imu[k, :3] + [0.0, 0.0, g]
        x[k] = x[k - 1]
        x[k, 3:] += dt * a
        x[k, :3] += dt * x[k, 3:] + 0.5 * dt * dt * a
        F = np.eye(9)
        F[:3, 3:6] = dt * np.eye(3)
        F[3:6, 6:] = -dt * _skew(R_prev @ imu[k, :3])
        G = np.zeros((9, 6))
        G[3:6, :3] = dt * R_prev
        G[6:, 3:] = -dt * R_prev
        P = F @ P @ F.T + G @ Q @ G.T
        if zv[k]:
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + sv**2 * np.eye(3))
            dx = K @ -x[k, 3:]
            x[k] += dx[:6]
            u, _, vt = np.linalg.svd((np.eye(3) + _skew(dx[6:])) @ R)
            R = u @ vt
            P = (np.eye(9) - K @ H) @ P
            P = 0.5 * (P + P.T)
    pos = x[:, :3].copy()
    pos[:, 2] *= -1
    return pos


@needs_vicon
@pytest.mark.parametrize("name", TRIALS)
def test_pyshoe_armse_reproduces_the_authors_stored_error_with_their_filter(name):
    d = loadmat(VICON / name)
    labels = d["zv_shoe_opt"][0].astype(bool)
    est = _reference_ins(d["imu"], labels)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = sd.load(VICON / name)
    est[:, 1] *= -1  # the reader mirrors the left-handed VICON y; mirror their output alike
    stored = float(d["trial_error"].ravel()[0])
    assert pyshoe_armse(est, rec.truth.pos) == pytest.approx(stored, abs=0.004)


@needs_vicon
def test_our_eskf_in_pyshoe_settings_follows_their_filter_on_their_stances():
    name = TRIALS[0]
    d = loadmat(VICON / name)
    labels = d["zv_shoe_opt"][0].astype(bool)
    ref = _reference_ins(d["imu"], labels)
    ref[:, 1] *= -1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = sd.load(VICON / name)
    dt = 1 / 200
    tr = sd.track(rec, mode="foot", zero_velocity=labels, acc_attitude=1.0, g=9.8029,
                  acc_noise=0.5 * math.sqrt(dt), gyr_noise=math.radians(0.5) * math.sqrt(dt),
                  acc_impact_noise=0.0,
                  use_zaru=False, level_sigma=0.0, acc_bias_walk=0.0, gyr_bias_walk=0.0,
                  init_acc_bias_sigma=1e-9, init_gyr_bias_sigma=1e-9, smooth=False)
    ours = pyshoe_armse(tr.pos, rec.truth.pos)
    theirs = pyshoe_armse(ref, rec.truth.pos)
    assert ours == pytest.approx(theirs, abs=0.002)
    # Same stances, same model: the two trajectories stay within centimetres of each other.
    gap = np.linalg.norm((tr.pos - tr.pos[0])[:, :2] - (ref - ref[0])[:, :2], axis=1)
    assert np.sqrt(np.mean(gap**2)) < 0.05
    # With the defaults' wider noise and its bias states it is still no worse on these labels.
    dflt = pyshoe_armse(sd.track(rec, mode="foot", zero_velocity=labels).pos, rec.truth.pos)
    assert dflt < theirs + 0.01


def test_zero_velocity_flags_of_the_wrong_shape_are_refused():
    t = np.arange(200) / 100.0
    rec = sd.Recording(t=t, gyr=np.zeros((200, 3)), acc=np.tile([0.0, 0.0, 9.81], (200, 1)))
    with pytest.raises(ValueError, match="zero_velocity has shape"):
        sd.track(rec, mode="foot", zero_velocity=np.ones(199, bool))


def _spin(rate: float, dt: float, seconds: float):
    """A sensor at a fixed place turning at ``rate`` rad/s about its x axis after 1 s of rest;
    the accelerometer samples gravity at the attitude reached at each sample time."""
    n_rest = int(round(1.0 / dt))
    n = n_rest + int(round(seconds / dt))
    t = np.arange(n) * dt
    angle = np.clip(t - t[n_rest - 1], 0.0, None) * rate
    gyr = np.zeros((n, 3))
    gyr[n_rest:, 0] = rate
    # Sample k's rate covers (t[k-1], t[k]]; its specific force is the one at t[k].
    acc = Rotation.from_rotvec(np.c_[angle, 0 * angle, 0 * angle]).inv().apply([0, 0, 9.81])
    return sd.Recording(t=t, gyr=gyr, acc=acc)


def test_acc_attitude_end_of_interval_is_exact_for_end_sampled_force():
    dt, rate = 0.01, 2.0
    rec = _spin(rate, dt, 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        end = sd.track(rec, mode="foot", acc_attitude=1.0, g=9.81)
        mid = sd.track(rec, mode="foot", acc_attitude=0.5, g=9.81)
    assert np.linalg.norm(end.pos[-1]) < 1e-3
    # Rotated half an interval early, gravity leaks by g·ω·dt/2 sideways: ½·a·t² over 2 s.
    leak = 0.5 * 9.81 * math.sin(rate * dt / 2) * 2.0**2
    assert np.linalg.norm(mid.pos[-1, 1:]) == pytest.approx(leak, rel=0.1)


def _runs(zv):
    e = np.diff(np.r_[0, zv.astype(int), 0])
    return list(zip(np.flatnonzero(e == 1), np.flatnonzero(e == -1), strict=True))


def test_stance_trim_shortens_every_run_at_both_ends():
    dt = 0.01
    t = np.arange(400) * dt
    moving = (t % 1.0) >= 0.5
    gyr = np.zeros((400, 3))
    gyr[moving, 1] = 3.0
    acc = np.tile([0.0, 0.0, 9.81], (400, 1))
    rec = sd.Recording(t=t, gyr=gyr, acc=acc)
    base, _ = sd.navigation.detect_zero_velocity(rec, sd.navigation.DetectorSettings(trim_s=0.0))
    trim, _ = sd.navigation.detect_zero_velocity(rec, sd.navigation.DetectorSettings(trim_s=0.02))
    assert len(_runs(base)) == 4
    assert _runs(trim) == [(a + 2, b - 2) for a, b in _runs(base)]


def test_swing_smoothing_spreads_each_stance_correction_back_over_its_swing():
    # One swing of 5 samples between two stances; the second stance's updates move the
    # position by (0.1, -0.05, 0.02) m over its first two samples.
    t = np.arange(14) * 0.01
    zv = np.array([1, 1, 1, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1], bool)
    vel = np.zeros((14, 3))
    vel[3:8, 0] = 1.0
    pos = np.zeros((14, 3))
    for k in range(1, 14):
        pos[k] = pos[k - 1] + 0.5 * (vel[k] + vel[k - 1]) * 0.01
    jump = np.array([0.1, -0.05, 0.02])
    pos[8] += 0.6 * jump
    pos[9:] += jump
    out = sd.navigation.smooth_swings(t, pos, vel, zv)
    np.testing.assert_allclose(out[:3], pos[:3])
    np.testing.assert_allclose(out[8:], np.tile(pos[9], (6, 1)))  # the stance holds still
    for j, k in enumerate(range(3, 8), start=1):
        np.testing.assert_allclose(out[k], pos[k] + j / 6 * jump)
