"""Evaluation: alignments, metrics against hand-computed values and against evo, time
association, and the PyShoe protocol."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown import evaluation as E


def _path(n=400, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.05
    pos = np.column_stack([np.cos(t * 0.3) * 5, np.sin(t * 0.5) * 3, 0.2 * np.sin(t)])
    return t, pos + 0.01 * rng.standard_normal((n, 3))


def test_umeyama_recovers_a_known_similarity():
    _, ref = _path()
    R = Rotation.from_euler("zyx", [40, 5, -3], degrees=True).as_matrix()
    est = (ref - [1, 2, 3]) @ R.T * 0.8
    for kind, with_scale in (("se3", False), ("sim3", True)):
        al = E.align(est, ref, kind)
        if with_scale:
            np.testing.assert_allclose(al.apply(est), ref, atol=1e-9)
            assert al.scale == pytest.approx(1.25, rel=1e-9)
        np.testing.assert_allclose(al.R, R.T, atol=1e-9)


def test_yaw_alignments_fit_a_heading_only():
    t, ref = _path()
    est = ref @ E._rz(math.radians(30)).T + [0.5, -0.2, 0.0]
    start = E.align(est, ref, "start_yaw")
    np.testing.assert_allclose(start.apply(est), ref, atol=1e-9)
    assert start.yaw_deg == pytest.approx(-30.0)
    four = E.align(est, ref, "4dof")
    np.testing.assert_allclose(four.apply(est), ref, atol=1e-9)
    assert E.align(est, ref, "start").apply(est)[0] == pytest.approx(ref[0])


def test_metrics_by_hand():
    t = np.arange(5.0)
    ref = np.zeros((5, 3))
    ref[:, 0] = t  # 1 m per second along x
    est = ref.copy()
    est[:, 1] = [0, 0, 0, 0, 4.0]  # last sample 4 m off in y
    a = E.ate(est, ref)
    assert a["rmse"] == pytest.approx(math.sqrt(16 / 5))
    assert a["mean"] == pytest.approx(0.8)
    assert a["median"] == 0.0 and a["max"] == 4.0
    r = E.rpe(t, est, ref, delta=1.0, unit="s")
    assert r["n"] == 4 and r["max"] == pytest.approx(4.0) and r["mean"] == pytest.approx(1.0)
    rm = E.rpe(t, est, ref, delta=2.0, unit="m")
    assert rm["n"] == 3 and rm["mean"] == pytest.approx(4 / 3)
    ev = sd.evaluate((t, est), (t, ref), align="none")
    assert ev.final_error == pytest.approx(4.0)
    assert ev.distance == pytest.approx(4.0)
    assert ev.drift_pct == pytest.approx(100.0)


def test_pyshoe_armse_follows_the_authors_rule():
    # Reference walks 2 m east then 2 m north; the estimate is the same path turned by 90°
    # and 10 % too long. The authors' rule aligns at the first estimate sample 0.8 m out.
    s = np.linspace(0, 4, 401)
    ref = np.column_stack([np.minimum(s, 2), np.maximum(s - 2, 0), np.zeros_like(s)])
    est = (ref * 1.1) @ E._rz(math.pi / 2).T
    k = int(np.flatnonzero(np.linalg.norm(est[1:, :2], axis=1) >= 0.8)[0])
    a = est @ E._rz(-math.pi / 2).T  # the angle taking est[k] onto ref[k]: exactly −90°
    d = a[:, :2] - ref[:, :2]
    want = np.mean(np.sqrt((d**2).mean(axis=1)))
    assert k == 72
    assert E.pyshoe_armse(est, ref) == pytest.approx(want, abs=1e-12)


def test_association_interpolates_and_refuses_disjoint_ranges():
    t_est = np.arange(0, 10, 0.01)  # 100 Hz
    p_est = np.column_stack([t_est, 2 * t_est, np.zeros_like(t_est)])
    t_ref = np.arange(-1, 11, 1 / 60)  # 60 Hz camera, longer than the IMU
    p_ref = np.column_stack([t_ref, 2 * t_ref, np.zeros_like(t_ref)])
    with pytest.warns(E.EvaluationWarning, match="outside the estimate"):
        tt, e, r = E.associate(t_est, p_est, t_ref, p_ref)
    np.testing.assert_allclose(e, r, atol=1e-9)
    assert tt[0] >= 0 and tt[-1] <= t_est[-1]
    with pytest.raises(ValueError, match="do not overlap"):
        E.associate(t_est, p_est, t_ref + 100, p_ref)


def test_ape_agrees_with_evo_on_tum_files(tmp_path):
    evo_traj = pytest.importorskip("evo.core.trajectory")
    from evo.core import metrics
    from evo.tools import file_interface

    t, ref = _path(500, seed=3)
    rng = np.random.default_rng(4)
    R = Rotation.from_euler("zyx", [25, 2, -1], degrees=True)
    est = R.apply(ref + np.cumsum(0.003 * rng.standard_normal(ref.shape), axis=0)) + [3, -1, 0.5]
    q = np.tile([1.0, 0, 0, 0], (len(t), 1))
    f_ref = sd.write_tum(tmp_path / "ref.tum", t, ref, q)
    f_est = sd.write_tum(tmp_path / "est.tum", t, est, q)
    r_evo = file_interface.read_tum_trajectory_file(str(f_ref))
    e_evo = file_interface.read_tum_trajectory_file(str(f_est))
    assert isinstance(e_evo, evo_traj.PoseTrajectory3D)
    e_evo.align(r_evo, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((r_evo, e_evo))
    ours = sd.evaluate(str(f_est), sd.load(f_ref), align="se3")
    for ours_k, evo_k in (("rmse", "rmse"), ("mean", "mean"), ("median", "median"),
                          ("max", "max")):
        assert ours.ate[ours_k] == pytest.approx(
            ape.get_statistic(getattr(metrics.StatisticsType, evo_k)), abs=1e-6)


def test_checkpoints_are_scored_after_a_yaw_about_the_start():
    t = np.linspace(0, 10, 1001)
    pos = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    traj = sd.Trajectory(t=t, pos=pos @ E._rz(0.3).T, vel=np.zeros_like(pos),
                         quat_wxyz=np.tile([1.0, 0, 0, 0], (len(t), 1)))
    cp = sd.Checkpoints(t=np.array([0.0, 5.0, 10.0]),
                        pos=np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 1.0]]), frame="floor")
    rec = sd.Recording(t=t, gyr=np.zeros((len(t), 3)), acc=np.zeros((len(t), 3)),
                       truth=sd.Truth(checkpoints=cp))
    ev = sd.evaluate(traj, rec)
    assert len(ev.checkpoint_errors) == 3 and ev.checkpoint_errors[0] == pytest.approx(0.0)
    # The best yaw about the start puts the straight estimate between the reference points.
    assert ev.final_error < 1.0 and ev.distance == pytest.approx(5 + math.hypot(5, 1))


def test_stride_lengths_between_stance_midpoints():
    # Three stances (samples 0-3, 10-13, 20-25; midpoints 1, 11, 22) and a short shuffle.
    zv = np.zeros(40, bool)
    zv[0:4] = zv[10:14] = zv[20:26] = zv[30:34] = True
    ref = np.zeros((40, 3))
    ref[4:, 0] = 1.2          # first stride 1.2 m east
    ref[14:, 1] = 0.9         # second stride 0.9 m north: |(0, 0.9)|
    ref[26:, 0] += 0.3        # third stride 0.3 m: below min_stride
    ref[:, 2] = 5.0           # height is not part of a horizontal stride
    est = 0.95 * ref @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]).T  # rotated: frame-free
    est[5:9, 0] += 0.5        # a swing's path does not enter the stride
    e, r = E.stride_lengths(est, zv, ref)
    np.testing.assert_allclose(r, [1.2, 0.9])
    np.testing.assert_allclose(e, [0.95 * 1.2, 0.95 * 0.9])
    assert len(E.stride_lengths(est, zv, ref, min_stride=0.2)[0]) == 3
    with pytest.raises(ValueError, match="same samples"):
        E.stride_lengths(est[:-1], zv, ref)


def test_pyshoe_armse_only_under_the_pyshoe_protocol(tmp_path, capsys):
    # A dense camera-like reference (400 samples) and an estimate turned and shifted: the
    # ARMSE is PyShoe's metric with PyShoe's alignment, so only align="pyshoe" reports it.
    from strapdown.cli import main
    from strapdown.io import write_tum

    t, ref = _path()
    est = ref @ E._rz(math.radians(25)).T + [1.0, -2.0, 0.3]
    for kind in ("se3", "4dof", "start", None):
        ev = sd.evaluate((t, est), (t, ref), align=kind)
        assert ev.armse_2d is None and "ARMSE" not in ev.summary()
    ev = sd.evaluate((t, est), (t, ref), align="pyshoe")
    assert ev.armse_2d == E.pyshoe_armse(est, ref)
    line = next(x for x in ev.summary().splitlines() if "ARMSE" in x)
    assert line.startswith(f"PyShoe 2-D ARMSE {ev.armse_2d:.4f} m (PyShoe protocol:")
    q = np.tile([1.0, 0, 0, 0], (len(t), 1))
    e_tum, r_tum = write_tum(tmp_path / "e.tum", t, est, q), write_tum(tmp_path / "r.tum", t,
                                                                          ref, q)
    assert main(["eval", str(e_tum), str(r_tum)]) == 0
    assert "ARMSE" not in capsys.readouterr().out
    assert main(["eval", str(e_tum), str(r_tum), "--align", "pyshoe"]) == 0
    out = capsys.readouterr().out
    assert float(out.split("PyShoe 2-D ARMSE")[1].split()[0]) == pytest.approx(
        ev.armse_2d, abs=1e-4)
