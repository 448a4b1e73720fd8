"""Several IMUs on one board: the report's scenarios in the simulator, and their fusion.

Checked against independent values: scipy Rotation for the mounting, the simulated clock
offsets, the closed form 1/√(Σ 1/σᵢ²) of a 1/σ²-weighted mean, gyro integration for the
scenarios' truth, the report's dimensions (5.5 m × 2.4 m loop, 0.17 m / 0.28 m stairs).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.simulate import ImuModel, MagModel, Motion, SensorModel

NAMES = ("LSM9DS1", "ICM-20948", "BNO055")


def _rot(q):
    return Rotation.from_quat(np.roll(np.asarray(q, float), -1, axis=-1))


@pytest.fixture(scope="module")
def walk():
    return Motion.report_walk()


@pytest.fixture(scope="module")
def walk_rig(walk):
    return sd.simulate_rig(walk, NAMES, seed=4)


# --- the scenarios ---------------------------------------------------------------------------

def test_walk_is_the_reports_loop(walk):
    t = np.arange(0, walk.duration, 0.01)
    _, w, p, _ = walk.evaluate(t)
    ext = p.max(axis=0) - p.min(axis=0)
    assert abs(ext[0] - 2.4) < 0.06 and abs(ext[1] - 5.5) < 0.06  # ± sway of 2 cm
    assert np.abs(p[:, 2]).max() <= 0.021  # gait bounce only
    speed = np.linalg.norm(np.gradient(p[:, :2], t, axis=0), axis=1)
    assert 0.9 < speed.max() < 1.15
    cp = walk.checkpoints
    assert len(cp) == 3
    at = np.array([np.interp(cp.t, t, p[:, j]) for j in range(3)]).T
    assert np.abs(at[:, :2] - cp.pos[:, :2]).max() < 0.03
    # Slower at each checkpoint than on the straight legs; the turn there is ~90° left.
    v_cp = np.interp(cp.t, t, speed)
    assert np.all(v_cp < 0.6)
    i_cp = np.searchsorted(t, cp.t)
    assert np.all(w[i_cp, 2] < -0.3)  # clockwise seen from above: N → E → S → W
    assert np.linalg.norm(p[-1] - p[0]) < 0.03  # a loop


def test_stairs_drop_and_run():
    m = Motion.report_stairs(steps=10)
    t = np.arange(0, m.duration, 0.01)
    _, _, p, _ = m.evaluate(t)
    assert p[0, 2] - p[-1, 2] == pytest.approx(10 * 0.17, abs=0.005)
    assert p[-1, 1] - p[0, 1] == pytest.approx(10 * 0.28 + 2.0, abs=0.005)
    mid = (p[:, 1] > 1.5) & (p[:, 1] < 3.3)  # on the flight: the slope is rise/run
    slope = np.polyfit(p[mid, 1], p[mid, 2], 1)[0]
    assert slope == pytest.approx(-0.17 / 0.28, rel=0.05)
    assert np.abs(p[:, 0]).max() < 0.02


def test_rig_gyro_integrates_to_the_truth(walk_rig):
    for rec in walk_rig:
        ex = rec.truth.extra
        t, w = ex["t_true"], ex["gyr_true"]
        # Midpoint body-frame increments, composed in order: exact to O(dt²).
        steps = Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) * np.diff(t)[:, None])
        q = _rot(rec.truth.quat_wxyz[0])
        ang = []
        for k in range(0, len(steps), 1):
            q = q * steps[k]
            if k % 50 == 49:
                ang.append((q.inv() * _rot(rec.truth.quat_wxyz[k + 1])).magnitude())
        assert np.degrees(max(ang)) < 0.2, rec.sensor


def test_camera_matches_imu_truth_at_shared_times(walk_rig):
    cam, tc = walk_rig.camera, walk_rig.camera_t
    assert tc[1] - tc[0] == pytest.approx(1 / 60)
    for i, rec in enumerate(walk_rig):
        t_true = rec.truth.extra["t_true"]
        # Shared instants: camera samples within 0.2 ms of an IMU sample instant (jittered).
        j = np.clip(np.searchsorted(t_true, tc), 0, len(t_true) - 1)
        near = np.abs(t_true[j] - tc) < 2e-4
        assert near.sum() > 20
        qc, pc = _rot(cam.extra["quat_true"][near]), cam.extra["pos_true"][near]
        mount = _rot(walk_rig.mounting_wxyz[i])
        q_imu = _rot(rec.truth.quat_wxyz[j[near]])
        dt = t_true[j[near]] - tc[near]
        assert np.degrees((q_imu.inv() * qc * mount).magnitude()).max() < 0.05 + 100 * dt.max()
        p_imu = pc + qc.apply(walk_rig.lever_arm_m[i])
        assert np.abs(rec.truth.pos[j[near]] - p_imu).max() < 1e-3
        # Stamps are the true instants plus the stated clock offset.
        np.testing.assert_allclose(rec.t - t_true, walk_rig.clock_offset_s[i], atol=1e-12)
    noise = cam.pos - cam.extra["pos_true"]
    assert np.std(noise) == pytest.approx(cam.extra["pos_noise_m"], rel=0.1)


# --- fusion ----------------------------------------------------------------------------------

def test_mounting_and_clock_offsets_recovered(walk_rig):
    fused = sd.fuse_imus(walk_rig.imus)
    imus = fused.meta["fusion"]["imus"]
    true = _rot(walk_rig.mounting_wxyz)
    for i, d in enumerate(imus):
        want = true[0].inv() * true[i]  # IMU i → reference IMU
        err = np.degrees((_rot(d["mounting_wxyz"]).inv() * want).magnitude())
        assert err < 0.15, (d["name"], err)
        want_off = walk_rig.clock_offset_s[i] - walk_rig.clock_offset_s[0]
        assert abs(d["time_offset_s"] - want_off) < 3e-4, d["name"]
        if i:
            # The stated 1σ is honest: the error is within a few of it.
            assert err < 5 * np.max(d["mounting_std_deg"]) + 0.02
            assert d["mounting_residual_rad_s"] < 0.02
    assert fused.sensor == "fused(LSM9DS1+ICM-20948+BNO055)"
    assert fused.truth is not None and len(fused.truth.quat_wxyz) == len(fused)


def _noise_only(d_gyr: float, d_acc: float) -> ImuModel:
    return ImuModel(gyr=SensorModel(noise_density=d_gyr), acc=SensorModel(noise_density=d_acc),
                    mag=None)


def test_fused_noise_density_is_the_weighted_mean_closed_form():
    d_g = np.radians([0.03, 0.015, 0.01])  # rad/s/√Hz
    d_a = np.array([400e-6, 200e-6, 100e-6]) * 9.80665
    models = [_noise_only(g, a) for g, a in zip(d_g, d_a, strict=True)]
    rig = sd.simulate_rig(Motion.report_stairs(steps=6), models, rate=100.0,
                          clock_offset_s=np.zeros(3), jitter_s=0.0,
                          lever_arm_m=np.zeros((3, 3)), seed=2)
    fused = sd.fuse_imus(rig.imus, time_offsets=[0.0, 0.0, 0.0])
    ref = rig.imus[0].truth.extra
    closed_g = 1 / np.sqrt(np.sum(1 / d_g ** 2))
    closed_a = 1 / np.sqrt(np.sum(1 / d_a ** 2))
    meas_g = np.std(fused.gyr - ref["gyr_true"], axis=0).mean() / np.sqrt(100.0)
    meas_a = np.std(fused.acc - ref["acc_true"], axis=0).mean() / np.sqrt(100.0)
    assert meas_g == pytest.approx(closed_g, rel=0.06)
    assert meas_a == pytest.approx(closed_a, rel=0.06)
    meta = fused.meta["fusion"]
    assert meta["gyr_density_fused"] == pytest.approx(closed_g, rel=0.1)
    est = np.array([d["gyr_density"] for d in meta["imus"]])
    np.testing.assert_allclose(est, d_g, rtol=0.1)  # measured in the rest phases
    # Equal weights would be worse than the optimum: the weighting matters.
    equal = np.sqrt(np.sum(d_g ** 2)) / 3
    assert meas_g < 0.8 * equal


def _total_rmse_deg(rec) -> float:
    """Total orientation RMSE of a 6-D mekf estimate, its heading aligned at the start rest."""
    o = sd.estimate_orientation(rec, method="mekf")
    qe, qt = _rot(o.quat_wxyz), _rot(rec.truth.quat_wxyz)
    d = (qt[:100] * qe[:100].inv()).as_euler("ZYX")[:, 0]
    qa = Rotation.from_euler("z", np.arctan2(np.sin(d).mean(), np.cos(d).mean())) * qe
    return float(np.degrees(np.sqrt(np.mean((qt.inv() * qa).magnitude() ** 2))))


def test_fused_orientation_beats_each_imu_on_the_report_walk(walk_rig):
    fused = _total_rmse_deg(sd.fuse_imus(walk_rig.imus))
    alone = [_total_rmse_deg(r) for r in walk_rig]
    # Alone, the filter learns the ready models' raw gyro offsets (up to 10 °/s on the
    # LSM9DS1) itself at the 2.7 s initial rest (their meta says uncalibrated); fused, they are
    # removed before and the three sensors' noise averages.
    assert fused < min(alone), (fused, alone)
    assert fused < 2.0


def _integrated_rmse_deg(rec) -> float:
    """RMS attitude error of the gyro alone integrated from the true start (dead reckoning)."""
    steps = Rotation.from_rotvec(0.5 * (rec.gyr[1:] + rec.gyr[:-1]) * np.diff(rec.t)[:, None])
    q = [_rot(rec.truth.quat_wxyz[0])]
    for s in steps:
        q.append(q[-1] * s)
    e = (_rot(rec.truth.quat_wxyz).inv() * Rotation.concatenate(q)).magnitude()
    return float(np.degrees(np.sqrt(np.mean(e ** 2))))


def test_fused_gyro_drifts_less_than_each_imu_through_the_same_pipeline(walk):
    # One IMU through fuse_imus gets the same rest-phase bias removal: what three add is the
    # noise (and the rest-bias estimate's error) averaged out. Mean over seeds: one walk
    # is a single draw of a random walk.
    res = []
    for seed in range(4):
        rig = sd.simulate_rig(walk, NAMES, seed=seed)
        res.append([_integrated_rmse_deg(sd.fuse_imus(rig.imus))]
                   + [_integrated_rmse_deg(sd.fuse_imus([r])) for r in rig])
    fused, *alone = np.mean(res, axis=0)
    assert fused < 0.8 * min(alone), (fused, alone)


def test_lever_arm_correction_reduces_the_accelerometer_error():
    models = [_noise_only(1e-4, 1e-5) for _ in range(3)]
    arms = np.array([[0, 0, 0], [0.3, 0, 0], [0, -0.3, 0.1]])  # a large board, m
    rig = sd.simulate_rig(Motion.report_walk(), models, lever_arm_m=arms,
                          mounting=np.tile([1.0, 0, 0, 0], (3, 1)), seed=3)
    plain = sd.fuse_imus(rig.imus)
    fixed = sd.fuse_imus(rig.imus, lever_arm_m=arms)
    i0 = int(np.searchsorted(rig.imus[0].t, plain.t[0]))
    ref = rig.imus[0].truth.extra["acc_true"][i0:i0 + len(plain)]
    e_plain = np.sqrt(np.mean((plain.acc - ref) ** 2))
    e_fixed = np.sqrt(np.mean((fixed.acc - ref) ** 2))
    assert e_fixed < 0.5 * e_plain, (e_fixed, e_plain)
    assert fixed.meta["fusion"]["lever_arm_corrected"]
    assert plain.meta["fusion"]["lever_term_per_m"] > 0


# --- bad input -------------------------------------------------------------------------------

def _shifted(rec, dt):
    r = rec.slice(0, len(rec))
    r.t = rec.t + dt
    return r


def test_no_overlap_in_time_is_refused(walk_rig):
    recs = [walk_rig.imus[0], _shifted(walk_rig.imus[1], 1000.0)]
    with pytest.raises(sd.FusionError, match=r"recording 1 \(ICM-20948.*no overlap in time"):
        sd.fuse_imus(recs)


def test_recording_without_gyro_is_refused(walk_rig):
    r = walk_rig.imus[2].slice(0, len(walk_rig.imus[2]))
    r.gyr = np.full_like(r.gyr, np.nan)
    with pytest.raises(sd.FusionError, match=r"recording 1 \(BNO055.*no gyroscope"):
        sd.fuse_imus([walk_rig.imus[0], r])


def _decimated(rec, k):
    r = rec.slice(0, len(rec))
    idx = np.arange(0, len(rec), k)
    return sd.Recording(t=r.t[idx], gyr=r.gyr[idx], acc=r.acc[idx], sensor=r.sensor,
                        source=r.source)


def test_sample_rates_far_apart(walk_rig):
    a, b = walk_rig.imus[0], walk_rig.imus[1]
    with pytest.raises(sd.FusionError, match=r"20 Hz.*upsampled more than 4×"):
        sd.fuse_imus([a, _decimated(b, 5)])
    with pytest.warns(sd.FusionWarning, match=r"33.3\d* Hz.*upsampled"):
        sd.fuse_imus([a, _decimated(b, 3)])
    # A faster IMU is averaged down (no aliasing) and still fits.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f = sd.fuse_imus([_decimated(a, 2), b])
    assert f.meta["fusion"]["imus"][1]["resampling"] == "box mean"
    assert f.rate == pytest.approx(50.0, rel=0.01)


def test_motion_about_one_axis_is_refused():
    yaw_only = Motion.rotation_sequence("planar", 6, hold=2.5, move=1.0)
    rig = sd.simulate_rig(yaw_only, ["ICM-20948", "BNO055"], seed=0)
    with pytest.raises(sd.FusionError, match="does not excite enough axes"):
        sd.fuse_imus(rig.imus)
    # Given the mounting, the same recordings fuse.
    f = sd.fuse_imus(rig.imus, mounting=rig.mounting_wxyz[:2])
    assert np.isfinite(f.gyr).all()


def test_bad_arguments_are_named(walk_rig):
    with pytest.raises(sd.FusionError, match="reference=5"):
        sd.fuse_imus(walk_rig.imus, reference=5)
    with pytest.raises(sd.FusionError, match="list of Recordings"):
        sd.fuse_imus(walk_rig.imus[0])
    with pytest.raises(sd.FusionError, match=r"noise\['gyr'\] must be 3"):
        sd.fuse_imus(walk_rig.imus, noise={"gyr": [1e-3]})
    with pytest.raises(sd.FusionError, match="mag=True but no recording"):
        sd.fuse_imus([_decimated(r, 1) for r in walk_rig.imus], mag=True)


# --- command line ----------------------------------------------------------------------------

def test_simulate_rig_command_writes_files_that_fuse(tmp_path, capsys):
    from strapdown.cli import main

    out = tmp_path / "stairs.csv"
    assert main(["simulate", "--rig", "--motion", "report_stairs", "--seed", "3", "-o",
                 str(out)]) == 0
    recs = [sd.load(tmp_path / f"stairs_{n}.csv") for n in NAMES]
    t, pos, q = sd.read_tum(tmp_path / "stairs_camera.tum")
    assert np.median(np.diff(t)) == pytest.approx(1 / 60)
    assert pos[0, 2] - pos[-1, 2] == pytest.approx(12 * 0.17, abs=0.02)  # camera noise 3 mm
    fused = sd.fuse_imus(recs)
    offs = [d["time_offset_s"] for d in fused.meta["fusion"]["imus"]]
    np.testing.assert_allclose(offs, [0.0, 0.012, -0.007], atol=3e-4)
    assert main(["simulate", "--rig", "--truth", str(tmp_path / "t.csv"), "-o", str(out)]) == 2
    assert "--truth with --rig" in capsys.readouterr().err


def test_invalid_samples_are_filled_by_the_other_imus(walk_rig):
    recs = [r.slice(0, len(r)) for r in walk_rig.imus]
    recs[1].gyr = recs[1].gyr.copy()
    recs[1].gyr[1000:1020] = np.nan
    recs[1].valid = np.isfinite(recs[1].gyr).all(axis=1)
    fused = sd.fuse_imus(recs)
    assert fused.valid.all() and np.isfinite(fused.gyr).all()
    clean = sd.fuse_imus(walk_rig.imus)
    # Where one IMU is missing the other two carry the estimate: same signal, more noise.
    gap = (fused.t > recs[1].t[1000] - 0.05) & (fused.t < recs[1].t[1020] + 0.05)
    assert np.abs(fused.gyr[gap] - clean.gyr[gap]).max() < 0.05


def test_calibrated_magnetometers_are_fused_on_request():
    models = [ImuModel(gyr=SensorModel(noise_density=2e-4), acc=SensorModel(noise_density=2e-3),
                       mag=MagModel(noise_rms=s)) for s in (0.3, 0.6, 0.9)]
    rig = sd.simulate_rig(Motion.report_walk(), models, seed=5)
    plain = sd.fuse_imus(rig.imus)
    assert plain.mag is None  # not asked: calibration unknown
    fused = sd.fuse_imus(rig.imus, mag=True)
    i0 = int(np.searchsorted(rig.imus[0].t, fused.t[0]))
    ref = rig.imus[0].truth.extra["mag_true"][i0:i0 + len(fused)]
    err = np.std(fused.mag - ref, axis=0).mean()
    assert err == pytest.approx(1 / np.sqrt(1 / 0.3 ** 2 + 1 / 0.6 ** 2 + 1 / 0.9 ** 2), rel=0.1)
    w = [d["weight_mag"] for d in fused.meta["fusion"]["imus"]]
    assert w[0] > w[1] > w[2]
