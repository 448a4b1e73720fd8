"""Hand-held PDR: steps on synthetic gait and real data, heading offset on a simulated walk,
bad input, floors on the multi-floor IPIN walk."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch
from scipy.spatial.transform import Rotation

import strapdown as sd
from _gait import synthetic_walk
from strapdown import pdr
from strapdown.pdr import PdrWarning, Start, track_handheld
from strapdown.pdr.steps import _shaken, _tumbling

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def quiet(f, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*a, **k)


@pytest.mark.parametrize("f_step,amp", [(1.3, 1.0), (1.8, 2.0), (2.3, 4.0)])
def test_steps_counted_on_synthetic_gait_across_speeds(f_step, amp):
    rec, n_true, _ = synthetic_walk(f_step=f_step, amp=amp, legs=((20.0, 0.0),))
    r = quiet(track_handheld, rec, start=Start())
    assert abs(len(r.steps_t) - n_true) <= 1


def test_waving_and_standing_are_not_steps():
    rec, n_true, _ = synthetic_walk(wave_s=10.0, stand_s=10.0, legs=((15.0, 0.0),))
    r = quiet(track_handheld, rec, start=Start())
    assert np.all(r.steps_t >= 20.0 - 0.3)
    assert abs(len(r.steps_t) - n_true) <= 1


def test_swinging_phone_still_counts_steps():
    # The hand rolls the phone ±5 rad/s with the gait (as at the start of a Microsoft trace):
    # faster than max_rotation_rate, but about one axis, so not waving.
    rec, n_true, _ = synthetic_walk(swing_rad_s=5.0, legs=((15.0, 0.0),))
    r = quiet(track_handheld, rec, start=Start())
    assert abs(len(r.steps_t) - n_true) <= 1
    # The same rates spread over all axes are waving.
    tumbling = _tumbling(rec.gyr, 100.0, 0.75)
    assert not tumbling[200:-200].any()
    rec_w, _, _ = synthetic_walk(wave_s=10.0, legs=((5.0, 0.0),))
    assert _tumbling(rec_w.gyr, 100.0, 0.75)[100:900].mean() > 0.9
    # Walking bounces the phone mainly vertically (0.8 and 0.3 m/s² against 2 m/s² here);
    # waving shakes it in every direction (4 m/s² on each axis).
    lin = np.zeros((3000, 3))
    tt = np.arange(3000) / 100.0
    lin[:, 0], lin[:, 2] = 0.8 * np.sin(2 * np.pi * 1.8 * tt), 2.0 * np.cos(2 * np.pi * 1.8 * tt)
    assert not _shaken(lin, 100.0, 0.8).any()
    lin[:, 1] = 4.0 * np.cos(2 * np.pi * 1.7 * tt)
    assert _shaken(lin, 100.0, 0.8)[150:-150].all()


@pytest.mark.parametrize("model", ["preferred-speed", "walk-ratio"])
def test_walk_distance_and_direction(model):
    legs = ((10.0, 0.0), (10.0, 90.0), (10.0, 180.0))
    rec, n_true, _ = synthetic_walk(legs=legs)
    # heading_deg is where the phone points at the start: east (0°) here.
    r = quiet(track_handheld, rec, start=Start(heading_deg=0.0), step_model=model)
    # At a steady 1.8 Hz, preferred speed: 1.0 m/s / 1.8 Hz = 0.556 m; walk ratio: 0.0065 ·
    # 108 steps/min = 0.702 m.
    step = 1.0 / 1.8 if model == "preferred-speed" else 0.0065 * 60 * 1.8
    leg = 10.0 * 1.8 * step
    end = r.pos[-1, :2]
    assert np.allclose(end, [0.0, leg], atol=0.15 * leg), end


def test_step_length_grows_with_the_steps_frequency():
    # A walker at a preferred 1.6 Hz who speeds up to 2.0 Hz: within the walk the length is
    # proportional to frequency (constant walk ratio), anchored at v/f̄ for the median f̄.
    t = np.concatenate([np.arange(40) / 1.6, 40 / 1.6 + np.arange(1, 21) / 2.0])
    L = pdr.step_lengths(t, None, pdr.PdrSettings())
    assert np.median(L[5:35]) == pytest.approx(1.0 / 1.6, rel=1e-6)
    assert np.median(L[45:]) == pytest.approx(1.0 / 1.6**2 * 2.0, rel=1e-6)
    # A shorter walker's higher preferred cadence gives shorter steps at the same speed.
    L2 = pdr.step_lengths(np.arange(40) / 2.0, None, pdr.PdrSettings())
    assert np.median(L2) == pytest.approx(0.5, rel=1e-6)


def test_heading_offset_found_on_simulated_walk():
    rec, _, walk_dir = synthetic_walk(phone_offset_deg=-40.0, legs=((30.0, 30.0),), amp=2.0)
    # The phone points at 30° − 40° = −10°, given as the start heading.
    r = quiet(track_handheld, rec, start=Start(heading_deg=-10.0), hde=False)
    # Walking is 40° counter-clockwise of where the phone points.
    assert r.heading_offset_deg == pytest.approx(40.0, abs=8.0)
    d = r.pos[-1, :2] - r.pos[0, :2]
    assert math.degrees(math.atan2(d[1], d[0])) == pytest.approx(30.0, abs=8.0)


def test_calibration_from_a_walk_of_known_length():
    rec, _, _ = synthetic_walk(legs=((20.0, 0.0),))
    s = quiet(pdr.calibrate_step_length, rec, 30.0)
    r = quiet(track_handheld, rec, start=Start(), settings=s)
    assert r.distance == pytest.approx(30.0, rel=1e-6)


def test_no_barometer_warns_and_keeps_floor_zero():
    rec, _, _ = synthetic_walk(legs=((10.0, 0.0),))
    with pytest.warns(PdrWarning, match="no barometer"):
        r = track_handheld(rec, start=Start())
    assert np.all(r.floor == 0)


def stairs_height(t):
    # 20 s flat, 10 s down one floor of 2.9 m, 20 s flat.
    return np.interp(t, [0, 20, 30, 50], [0.0, 0.0, -2.9, -2.9])


def test_barometer_at_6_hz_against_imu_at_100_hz():
    rec, _, _ = synthetic_walk(legs=((50.0, 0.0),), pressure_height=stairs_height)
    p = np.full(len(rec), np.nan)
    every = int(100 / 6)
    p[::every] = rec.pressure[::every]
    rec.pressure = p
    r = quiet(track_handheld, rec, start=Start())
    assert r.floor[int(10 * 100)] == 0 and r.floor[-1] == -1
    assert any("interpolated" in n for n in r.notes)
    stairs_t = r.steps_t[r.steps_stairs]
    assert len(stairs_t) and stairs_t.min() > 19.0 and stairs_t.max() < 31.0
    assert r.floor_changes and r.floor_changes[0]["by"] == "stairs"


def test_lift_has_no_steps():
    # Stand still while the height changes by a floor: a lift.
    rec, _, _ = synthetic_walk(stand_s=40.0, legs=((10.0, 0.0),),
                               pressure_height=lambda t: np.interp(t, [0, 15, 25, 50],
                                                                   [0, 0, 3.0, 3.0]))
    r = quiet(track_handheld, rec, start=Start(), floor_height=3.0)
    assert r.floor[-1] == 1
    assert r.floor_changes[0]["by"] == "lift"


@pytest.mark.filterwarnings("ignore:.*no barometer")
def test_gap_in_one_sensor_only():
    rec, _, _ = synthetic_walk(legs=((20.0, 0.0),))
    gyr = rec.gyr.copy()
    gyr[500:700] = np.nan
    rec.gyr = gyr
    with pytest.warns(PdrWarning, match=r"gyr: 200 non-finite samples \(first at sample 500"):
        r = track_handheld(rec, start=Start())
    assert np.isfinite(r.pos).all()
    assert not np.any((r.steps_index >= 500) & (r.steps_index < 700))


def test_sensors_on_different_clocks():
    from strapdown import baro
    t = np.arange(0, 10, 0.01)
    with pytest.raises(ValueError, match="different clocks"):
        baro.pressure_onto(t, 1.7e9 + np.arange(0, 10, 1 / 6), np.full(60, 1000.0))
    rec, _, _ = synthetic_walk(legs=((10.0, 0.0),))
    with pytest.raises(ValueError, match="another clock"):
        quiet(track_handheld, rec, start=Start(t=1.7e9))


def test_given_orientation_is_used_and_checked():
    # A given orientation whose yaw turns at 3°/s (the phone really does not turn): the track
    # must follow it, ending ~30° left of the straight walk our own filter gives.
    rec, _, _ = synthetic_walk(legs=((10.0, 30.0),))
    rec.mag = None
    yaw = math.radians(-60.0) + np.radians(3.0) * rec.t
    q = Rotation.from_euler("z", yaw[:, None]).as_quat(scalar_first=True)
    own = quiet(track_handheld, rec, start=Start(heading_deg=30.0), hde=False)
    given = quiet(track_handheld, rec, start=Start(heading_deg=30.0), hde=False, orientation=q)
    assert math.degrees(own.steps_heading[-1]) == pytest.approx(30.0, abs=3.0)
    assert math.degrees(given.steps_heading[-1]) == pytest.approx(60.0, abs=4.0)
    with pytest.raises(ValueError, match=r"orientation has shape \(3, 4\)"):
        quiet(track_handheld, rec, start=Start(), orientation=q[:3])


def test_bad_settings_and_recordings():
    with pytest.raises(ValueError, match="step_model"):
        pdr.PdrSettings(step_model="magic")
    with pytest.raises(ValueError, match="weinberg_k"):
        pdr.PdrSettings(weinberg_k=-1)
    with pytest.raises(ValueError, match="mag_trust_deg"):
        pdr.PdrSettings(mag_trust_deg=0)
    with pytest.raises(ValueError, match="gait_cv"):
        pdr.PdrSettings(gait_cv=float("nan"))
    with pytest.raises(ValueError, match="hde_trust_sigmas"):
        pdr.PdrSettings(hde_trust_sigmas=-1)
    t = np.arange(5) * 0.01
    rec = sd.Recording(t=t, gyr=np.zeros((5, 3)), acc=np.zeros((5, 3)))
    with pytest.raises(ValueError, match="at least 10"):
        track_handheld(rec)
    t = np.arange(20) * 0.01
    t[7] = t[6]
    rec = sd.Recording(t=t, gyr=np.zeros((20, 3)), acc=np.zeros((20, 3)))
    with pytest.raises(ValueError, match="time stamp 7"):
        track_handheld(rec)


MS1 = DATA / "ms_indoor" / "F1" / "5dd9e7aac5b77e0006b1732b.txt"
IPIN01 = DATA / "ipin2023_t3" / "IPIN2023_T3_TrainingTrial01_repetition01.txt"
IPIN51 = DATA / "ipin2023_t3" / "IPIN2023_T3_TrainingTrial51_repetition02.txt"


@pytest.mark.skipif(not MS1.exists(), reason=f"shared data not found at {MS1}")
def test_steps_on_a_real_walking_stretch_match_the_gait_frequency():
    rec = quiet(sd.load, MS1)
    r = quiet(track_handheld, rec)
    a, b = rec.t[0] + 0.5, rec.t[0] + 7.5  # walking without a stop (first waypoint leg)
    m = (rec.t >= a) & (rec.t < b)
    f, p = welch(np.linalg.norm(rec.acc[m], axis=1), fs=rec.rate, nperseg=256)
    band = (f > 0.8) & (f < 3.0)
    f_gait = f[band][np.argmax(p[band])]
    n = int(np.sum((r.steps_t >= a) & (r.steps_t < b)))
    assert abs(n - f_gait * (b - a)) <= 2.0, (n, f_gait)


MS5 = DATA / "ms_indoor" / "F2" / "5dda0405c5b77e0006b17428.txt"


@pytest.mark.skipif(not MS5.exists(), reason=f"shared data not found at {MS5}")
def test_fast_one_axis_swing_while_walking_keeps_its_steps():
    # The trace's first leg (4 m to the second waypoint) is walked with the phone rolling at
    # up to 5 rad/s about one axis; the steps are the clear acceleration-norm peaks there.
    from scipy.signal import find_peaks

    rec = quiet(sd.load, MS5)
    r = quiet(track_handheld, rec)
    b = rec.truth.checkpoints.t[1]
    m = rec.t < b
    assert np.max(np.linalg.norm(rec.gyr[m], axis=1)) > 4.0
    peaks, _ = find_peaks(np.linalg.norm(rec.acc[m], axis=1), height=15.0,
                          distance=int(0.3 * rec.rate))
    assert abs(int(np.sum(r.steps_t < b)) - len(peaks)) <= 1, (r.steps_t[:10], len(peaks))


@pytest.mark.skipif(not IPIN01.exists(), reason=f"shared data not found at {IPIN01}")
def test_ipin_waving_at_the_start_gives_no_steps():
    rec = quiet(sd.load, IPIN01)
    r = quiet(track_handheld, rec, start=Start(t=float(rec.t[0])))
    # The logfile starts with ~30 s of waving the phone (ZZ_README / the issue).
    assert np.sum(r.steps_t < rec.t[0] + 30.0) == 0
    assert len(r.steps_t) > 150


@pytest.mark.skipif(not IPIN51.exists(), reason=f"shared data not found at {IPIN51}")
def test_ipin_multi_floor_walk_every_floor_right():
    rec = quiet(sd.load, IPIN51)
    r = quiet(track_handheld, rec)
    cp = rec.truth.checkpoints
    idx = np.searchsorted(rec.t, cp.t)
    assert np.array_equal(r.floor[idx] + cp.floor[0], cp.floor)
    assert 2.6 < r.floor_height < 3.3
    assert all(c["by"] == "stairs" for c in r.floor_changes)
    assert r.declination_deg == pytest.approx(4.0, abs=0.3)


def test_sd_track_handheld_returns_a_trajectory_with_floors():
    from strapdown.navigation import track

    rec, _, _ = synthetic_walk(legs=((50.0, 0.0),), pressure_height=stairs_height)
    traj = quiet(track, rec, mode="handheld", start=Start(pos=(2.0, 3.0)))
    assert traj.mode == "handheld"
    assert traj.floor.shape == (len(rec),) and traj.floor[-1] == -1
    assert np.allclose(traj.pos[0, :2], [2.0, 3.0])
    direct = quiet(track_handheld, rec, start=Start(pos=(2.0, 3.0)))
    assert np.allclose(traj.pos, direct.pos)
    with pytest.raises(TypeError, match="unknown settings"):
        quiet(track, rec, mode="handheld", no_such_setting=1)


@pytest.mark.skipif(not MS1.exists(), reason=f"shared data not found at {MS1}")
def test_cli_track_handheld_plot(tmp_path, capsys):
    from strapdown.cli import main

    png = tmp_path / "h.png"
    assert main(["track", str(MS1), "--mode", "handheld", "--plot", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "handheld" in capsys.readouterr().out


def rectangle_with_gyro_bias(bias_deg_s: float):
    legs = tuple((8.0, a) for a in (0.0, 90.0, 180.0, 270.0) * 3)
    rec, _, _ = synthetic_walk(legs=legs, seed=3)
    gyr = rec.gyr.copy()
    gyr[:, 2] += np.radians(bias_deg_s)
    rec.gyr = gyr
    rec.mag = None
    return rec


def test_drift_elimination_removes_gyro_drift_on_a_rectangular_walk():
    # Three laps of a square with a 0.5°/s gyro bias and no magnetometer: without HDE the
    # heading is off by 48° at the end. Straight steps (mid-leg) must come back to the axes.
    rec = rectangle_with_gyro_bias(0.5)
    on = quiet(track_handheld, rec, start=Start(heading_deg=0.0), hde=True)
    off = quiet(track_handheld, rec, start=Start(heading_deg=0.0), hde=False)
    auto = quiet(track_handheld, rec, start=Start(heading_deg=0.0), hde="auto")
    leg = np.floor(on.steps_t / 8.0).astype(int)
    mid = np.abs(on.steps_t - (leg + 0.5) * 8.0) < 2.0
    truth = np.radians(90.0 * (leg % 4))

    def err(r):
        return np.degrees(np.abs(np.angle(np.exp(1j * (r.steps_heading - truth)))))[mid]

    assert err(on).max() < 4.0
    assert err(off)[-5:].min() > 30.0
    assert np.allclose(auto.pos, on.pos)
    assert abs(((on.dominant_deg + 45) % 90) - 45) < 3.0


def test_hde_auto_stays_off_when_the_magnetometer_fit_removed_the_drift():
    rec, _, _ = synthetic_walk(legs=((40.0, 0.0), (40.0, 90.0)))
    r = quiet(track_handheld, rec, start=Start(), hde="auto")
    assert any("already removed" in n for n in r.notes)
    with pytest.raises(ValueError, match="hde"):
        pdr.PdrSettings(hde="sometimes")


def test_rolling_the_phone_in_the_hand_is_not_a_turn():
    # Walking east with the phone pitched up 40° (read while walking); halfway the hand rolls
    # it 25° about its y axis. The y axis's azimuth is unchanged by the roll, the horizontal
    # part of y − z swings by atan(sin 25° / (cos 40° + cos 25° · sin 40°)) ≈ 17°.
    rec0, _, walk_dir = synthetic_walk(legs=((30.0, 0.0),))
    t = rec0.t
    yaw = Rotation.from_euler("z", (walk_dir - math.pi / 2)[:, None])
    acc_nav = yaw.apply(rec0.acc)
    roll = np.radians(25.0) * np.clip((t - 15.0) / 1.0, 0.0, 1.0)
    rot = yaw * Rotation.from_euler("x", math.radians(40.0)) * Rotation.from_rotvec(
        np.column_stack([np.zeros_like(t), roll, np.zeros_like(t)]))
    rec = sd.Recording(t=t, gyr=rec0.gyr, acc=rot.inv().apply(acc_nav), source="rolled")
    q = rot.as_quat(scalar_first=True)
    expect = math.degrees(math.atan2(math.sin(math.radians(25)), math.cos(math.radians(40))
                                     + math.cos(math.radians(25)) * math.sin(math.radians(40))))
    for pointing, bend in (("y", 0.0), ("y-z", expect)):
        r = quiet(track_handheld, rec, start=Start(heading_deg=0.0), orientation=q,
                  pointing=pointing, hde=False, use_heading_offset=False)
        late = r.steps_t > 17.0
        turn = math.degrees(np.median(r.steps_heading[late]) - np.median(
            r.steps_heading[r.steps_t < 14.0]))
        assert abs(abs(turn) - bend) < 1.5, (pointing, turn, bend)


def test_step_frequency_jitter_is_not_taken_for_speed_changes():
    # A steady walker at 1.8 Hz whose detected peaks jitter by 40 ms (a hand-held phone): the
    # intervals' spread is timing noise, not a speed change, so the lengths stay close to
    # v/f̄ = 1.0/1.8 m; taken at face value (gait_cv=None) they scatter.
    rng = np.random.default_rng(5)
    t = np.arange(80) / 1.8 + rng.normal(0, 0.04, 80)
    raw = pdr.step_lengths(t, None, pdr.PdrSettings(gait_cv=None))
    L = pdr.step_lengths(t, None, pdr.PdrSettings())
    assert np.std(raw) / np.mean(raw) > 0.04
    # weight (0.025 / 0.05)² ≈ 0.25 on the 3-step medians' ~5 % spread
    assert np.std(L) / np.mean(L) < 0.4 * np.std(raw) / np.mean(raw)
    assert np.median(L) == pytest.approx(1.0 / 1.8, rel=0.02)
    # The weight is var_gait / var_measured: (0.025 / robust CV of the frequencies)².
    f = 1.8 * (1 + rng.normal(0, 0.10, 2000))
    assert pdr.frequency_weight(f) == pytest.approx(0.0625, rel=0.15)
    assert pdr.frequency_weight(f, pdr.PdrSettings(gait_cv=None)) == 1.0
    assert pdr.frequency_weight(np.full(10, 1.8)) == 1.0


def _straight_walk_with_bias(bias_deg_s: float, disturbed: bool = False, seconds=30.0):
    rec, _, _ = synthetic_walk(legs=((seconds, 0.0),), seed=4)
    gyr = rec.gyr.copy()
    gyr[:, 2] += math.radians(bias_deg_s)
    rec.gyr = gyr
    if disturbed:
        # A building's field: a ±8 µT disturbance (against 20 µT horizontal) that changes
        # every few metres.
        t = rec.t
        d = np.column_stack([8 * np.sin(2 * math.pi * t / 3.1),
                             8 * np.cos(2 * math.pi * t / 4.3), 0 * t])
        rec.mag = rec.mag + d
    return rec


def test_clean_magnetometer_removes_gyro_drift_on_a_short_walk():
    # 30 s east with a 0.5°/s gyro bias (no rest to measure it): a steady field says the
    # gyro frame turns against north, so its drift is removed although the walk is shorter
    # than min_drift_fit_s; not trusting the magnetometer leaves ±7.5° at the ends.
    rec = _straight_walk_with_bias(0.5)
    on = quiet(track_handheld, rec, start=Start(), hde=False)
    off = quiet(track_handheld, rec, start=Start(), hde=False, mag_trust=False)
    assert on.mag_trusted and not off.mag_trusted
    # (a little less: combined with the 0.2°/s prior on a calibrated gyro's bias)
    assert on.mag_drift_deg_s == pytest.approx(0.5, abs=0.1)
    err_on = np.degrees(np.abs(_wrap(on.steps_heading)))
    err_off = np.degrees(np.abs(_wrap(off.steps_heading)))
    assert err_on.max() < 2.0
    assert err_off.max() > 5.0


def test_disturbed_or_implausible_field_is_not_trusted():
    rec = _straight_walk_with_bias(0.0, disturbed=True, seconds=40.0)
    r = quiet(track_handheld, rec, start=Start(), hde=False)
    assert not r.mag_trusted
    assert any("not trusted" in n for n in r.notes)
    # A steady field, but 30 % weaker than the World Magnetic Model's at the start (48.3 µT
    # synthetic against ~49 µT in Nuremberg, scaled down): not the Earth's field alone.
    rec = _straight_walk_with_bias(0.0)
    rec.mag = rec.mag * 0.7
    r = quiet(track_handheld, rec, start=Start(lat_lon_deg=(49.46, 11.11)), date=2023.7,
              hde=False)
    assert not r.mag_trusted


def test_trusted_magnetometer_keeps_hde_from_inventing_a_drift():
    # Legs turning by 95° each (not a rectilinear building) and no gyro bias: a free HDE
    # finds the drift of 5° per 8-s leg that makes them perpendicular (what it did on the
    # Microsoft trace 5dd9e7aa); with a clean magnetometer that says there is no drift it may
    # only move within the magnetometer's uncertainty.
    legs = tuple((8.0, 95.0 * k) for k in range(8))
    rec, _, _ = synthetic_walk(legs=legs, seed=6)
    free = quiet(track_handheld, rec, start=Start(), mag_trust=False, min_on_grid=0.0)
    held = quiet(track_handheld, rec, start=Start(), min_on_grid=0.0)
    assert held.mag_trusted
    assert abs(free.hde_drift_deg_s) > 0.3
    assert abs(held.hde_drift_deg_s) < 0.1


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
