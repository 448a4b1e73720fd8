"""Time offset between an estimate and a reference on its own clock: a given offset, one
estimated from the speed or rotation-rate profiles, the errors when none can be found."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from strapdown import evaluation as E
from strapdown import timesync as T
from strapdown.simulate import Motion, simulate_rig

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
PYSHOE = sorted((DATA / "pyshoe_vicon").glob("*.mat"))
SHIFT = 0.37  # s: the reference's clock reads this much behind the estimate's


@pytest.fixture(scope="module")
def rig():
    """The report's walk: one 100 Hz IMU and a 60 Hz camera (3 mm, 0.2° noise) on one clock."""
    return simulate_rig(Motion.report_walk(), models=("LSM9DS1",), clock_offset_s=[0.0])


def _inner(rig):
    """Camera samples 1 s inside the IMU's range: shifted by ±0.37 s they all still overlap,
    so the shifted and the unshifted pair score the same reference samples."""
    t = rig.camera_t
    return (t > t[0] + 1) & (t < t[-1] - 1)


def _drifting_estimate(rec):
    """The IMU's true path drifting 2.2 cm/s, in a frame turned 29° and moved: a position-only
    estimate whose speed profile is the truth's up to the drift."""
    t = rec.t
    p = rec.truth.pos + np.column_stack([0.02 * t, -0.01 * t, 0.002 * t])
    return t, p @ E._rz(0.5).T + [2.0, -1.0, 0.3]


def test_masked_correlation_is_pearson_at_each_lag():
    rng = np.random.default_rng(3)
    x, y = rng.standard_normal(300), rng.standard_normal(200)
    mx, my = rng.random(300) > 0.2, rng.random(200) > 0.2
    r = T._masked_ncc(x, mx, y, my, -20, 40, 10)
    for k in (-20, -3, 0, 17, 40):
        j = np.arange(200)
        ok = (j + k >= 0) & (j + k < 300)
        j = j[ok]
        both = mx[j + k] & my[j]
        want = np.corrcoef(x[j + k][both], y[j][both])[0, 1]
        assert r[k + 20] == pytest.approx(want, abs=1e-9)


def test_speed_profile_recovers_the_offset_and_the_unshifted_ate(rig):
    rec = rig.imus[0]
    est = _drifting_estimate(rec)
    keep = _inner(rig)
    t_ref, p_ref = rig.camera_t[keep], rig.camera.pos[keep]
    # the camera loses the board for 2 s: no speed is made up across the gap
    gap = (t_ref > 12.0) & (t_ref < 14.0)
    shifted = (t_ref[~gap] - SHIFT, p_ref[~gap])
    same = sd.evaluate(est, (t_ref[~gap], p_ref[~gap]))
    ev = sd.evaluate(est, shifted, time_offset_s="estimate")
    off = ev.time_offset
    assert off.method == "speed" and off.offset_s == pytest.approx(SHIFT, abs=0.005)
    assert off.peak_correlation > 0.95
    assert len(ev.t) == len(same.t)
    np.testing.assert_allclose(ev.t, same.t, atol=0.005)
    # an offset wrong by δ moves each scored point by at most (top speed) · δ
    top = np.max(np.linalg.norm(np.diff(est[1], axis=0), axis=1) / np.diff(est[0]))
    bound = top * abs(off.offset_s - SHIFT) + 1e-6
    assert abs(ev.ate["rmse"] - same.ate["rmse"]) <= min(bound, 0.001)
    # the test can fail: ignoring the offset costs far more than the tolerance
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", E.EvaluationWarning)
        wrong = sd.evaluate(est, shifted)
    assert abs(wrong.ate["rmse"] / same.ate["rmse"] - 1) > 0.05
    line = ev.summary().splitlines()[0]
    assert line.startswith(f"time offset {off.offset_s:+.4f} s added to the reference's times "
                           f"(estimated from the speed profiles: peak correlation")


@pytest.mark.parametrize("shift", [SHIFT, -1.3])
def test_rotation_rate_profile_of_a_tracked_walk(rig, shift):
    # a hand-held PDR track: its positions move in steps (speed r < 0.5) but its orientation
    # follows the gyroscope, so "auto" takes the rotation-rate profile
    rec = rig.imus[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = sd.track(rec, mode="handheld")
    keep = _inner(rig) & (rig.camera_t > rig.camera_t[0] + 1.5)
    ref = (rig.camera_t[keep] - shift, rig.camera.pos[keep], rig.camera.quat_wxyz[keep])
    off = E.estimate_time_offset(traj, ref)
    assert off.method == "rotation_rate"
    assert off.offset_s == pytest.approx(shift, abs=0.005)
    assert off.peak_correlation > 0.9 and off.next_peak_correlation < 0.5
    assert off.candidates["speed"][1] < T.MIN_PEAK_CORRELATION
    with pytest.raises(ValueError, match="speed: best correlation .* below 0.5"):
        E.estimate_time_offset(traj, ref, method="speed")


def test_a_given_offset_equals_the_estimated_ones_result(rig):
    est = _drifting_estimate(rig.imus[0])
    keep = _inner(rig)
    ref = (rig.camera_t[keep] - SHIFT, rig.camera.pos[keep])
    found = sd.evaluate(est, ref, time_offset_s="estimate", align="4dof")
    given = sd.evaluate(est, ref, time_offset_s=found.time_offset.offset_s, align="4dof")
    assert given.time_offset.method == "given"
    assert given.time_offset.offset_s == found.time_offset.offset_s
    assert given.ate == found.ate and given.rpe_m == found.rpe_m
    assert np.array_equal(given.t, found.t) and np.array_equal(given.est, found.est)
    assert given.summary().splitlines()[1:] == found.summary().splitlines()[1:]
    assert given.summary().splitlines()[0].endswith("(given)")


def test_no_offset_leaves_the_result_as_it_was():
    t = np.arange(0, 20, 0.01)
    pos = np.column_stack([np.sin(t), np.cos(0.7 * t), 0.1 * t])
    est = (t, pos + [0.1, 0.0, 0.0])
    plain = sd.evaluate(est, (t, pos))
    assert plain.time_offset is None and "time offset" not in plain.summary()
    zero = sd.evaluate(est, (t, pos), time_offset_s=0.0)
    assert zero.ate == plain.ate and np.array_equal(zero.t, plain.t)
    assert zero.summary().splitlines()[1:] == plain.summary().splitlines()


def test_no_overlap_after_the_offset_is_the_clear_error():
    t = np.arange(0, 20, 0.01)
    pos = np.column_stack([np.sin(t), np.cos(0.7 * t), 0 * t])
    with pytest.raises(ValueError, match=r"do not overlap.*time offset \+100\.0000 s"):
        sd.evaluate((t, pos), (t, pos), time_offset_s=100.0)
    with pytest.raises(ValueError, match="do not overlap at any offset within ±5 s"):
        sd.evaluate((t, pos), (t + 60, pos), time_offset_s="estimate")
    for bad in ("soon", math.nan, True):
        with pytest.raises(ValueError, match="time_offset_s must be"):
            sd.evaluate((t, pos), (t, pos), time_offset_s=bad)


def test_an_offset_outside_the_window_or_no_match_is_refused(rig):
    est = _drifting_estimate(rig.imus[0])
    keep = _inner(rig)
    ref = (rig.camera_t[keep] - 3.0, rig.camera.pos[keep])
    with pytest.raises(ValueError, match="edge of the search"):
        sd.evaluate(est, ref, time_offset_s="estimate", max_offset_s=1.0)
    assert sd.evaluate(est, ref, time_offset_s="estimate").time_offset.offset_s == \
        pytest.approx(3.0, abs=0.005)
    # another walk altogether: nothing matches
    other = Motion.report_stairs()
    t2 = rig.camera_t[keep]
    _, _, p2, _ = other.evaluate(np.clip(t2, 0, other.duration))
    with pytest.raises(ValueError, match="no distinct match"):
        sd.evaluate(est, (t2, p2), time_offset_s="estimate")
    with pytest.raises(ValueError, match="needs orientations in both"):
        sd.evaluate(est, ref, time_offset_s="estimate", time_offset_method="rotation_rate")


def test_a_periodic_motion_warns_that_the_peak_is_not_distinct():
    # a circle at a speed that swings with a 1.5 s period: every period matches as well
    t = np.arange(0, 40, 0.01)
    phase = t + 0.3 * np.sin(2 * np.pi * t / 1.5)
    pos = np.column_stack([np.cos(phase), np.sin(phase), 0 * t])
    with pytest.warns(E.EvaluationWarning, match="not distinct"):
        off = E.estimate_time_offset((t, pos), (t[500:3000] - 0.2, pos[500:3000]))
    assert off.peak_correlation - off.next_peak_correlation < T.MIN_PEAK_MARGIN


def test_checkpoints_move_with_the_offset(rig):
    rec = rig.imus[0]
    est = _drifting_estimate(rec)
    cp = rec.truth.checkpoints
    shifted = sd.Recording(t=rec.t, gyr=rec.gyr, acc=rec.acc, truth=sd.Truth(
        checkpoints=E.replace(cp, t=np.asarray(cp.t) - SHIFT)))
    plain = sd.Recording(t=rec.t, gyr=rec.gyr, acc=rec.acc, truth=sd.Truth(checkpoints=cp))
    same = sd.evaluate(est, plain)
    ev = sd.evaluate(est, shifted, time_offset_s=SHIFT)
    np.testing.assert_allclose(ev.checkpoint_errors, same.checkpoint_errors, atol=1e-9)
    wrong = sd.evaluate(est, shifted)
    assert np.max(np.abs(wrong.checkpoint_errors - same.checkpoint_errors)) > 0.05
    with pytest.raises(ValueError, match="needs dense reference positions"):
        sd.evaluate(est, shifted, time_offset_s="estimate")


def test_cli_time_offset_and_format(tmp_path, rig, capsys):
    from strapdown.cli import main
    from strapdown.io import write_tum

    rec = rig.imus[0]
    t, p = _drifting_estimate(rec)
    e = write_tum(tmp_path / "est.tum", t, p, rec.truth.quat_wxyz)
    keep = _inner(rig)
    r = write_tum(tmp_path / "ref.tum", rig.camera_t[keep] - SHIFT, rig.camera.pos[keep],
                  rig.camera.quat_wxyz[keep])
    assert main(["eval", str(e), str(r), "--format", "tum", "--time-offset", "estimate"]) == 0
    out = capsys.readouterr().out
    got = float(out.split("time offset ")[1].split()[0])
    assert got == pytest.approx(SHIFT, abs=0.005)
    assert main(["eval", str(e), str(r), "--time-offset", "0.37"]) == 0
    assert "time offset +0.3700 s added to the reference's times (given)" in \
        capsys.readouterr().out
    with pytest.raises(SystemExit) as ex:
        main(["eval", str(e), str(r), "--time-offset", "later"])
    assert ex.value.code != 0
    assert "expected a number of seconds or 'estimate'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["eval", str(e), str(r), "--format", "no-such-format"])


@pytest.mark.skipif(not PYSHOE, reason=f"PyShoe VICON data not found under {DATA}")
def test_pyshoe_vicon_shifted_by_a_known_offset():
    # a real foot INS against VICON (one clock in the file): shifting VICON by 0.37 s moves the
    # estimate by 0.37 s, and the file's own sync shows as a small residual lag
    rec = sd.load(PYSHOE[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # this trial saturates the gyroscope: said, not tested
        traj = sd.track(rec, mode="foot")
    ok = rec.truth.pos_valid
    t, p = rec.t[ok], rec.truth.pos[ok]
    base = E.estimate_time_offset(traj, (t, p))
    off = E.estimate_time_offset(traj, (t - SHIFT, p))
    assert off.method == "speed" and off.peak_correlation > 0.85
    assert off.offset_s - base.offset_s == pytest.approx(SHIFT, abs=0.001)
    assert abs(base.offset_s) < 0.02
