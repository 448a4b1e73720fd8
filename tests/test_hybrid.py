"""The Kalman + complementary hybrid (``method="hybrid"``): exact stepping, signs, the
closed form of a constant rotation, bias recovery, the adaptive gain, settings and docs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from _orient import M_ENU, G, angle, constant_rate, rot, tilt_error, wxyz
from strapdown import orientation as so

DOC = Path(__file__).resolve().parents[1] / "docs" / "orientation_filter.md"


def noisy(n: int, seed: int):
    rng = np.random.default_rng(seed)
    truth = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0))
    acc = truth.inv().apply([0, 0, G]) + rng.normal(scale=0.1, size=(n, 3))
    mag = truth.inv().apply(M_ENU) + rng.normal(scale=0.5, size=(n, 3))
    return truth, rng.normal(scale=0.4, size=(n, 3)), acc, mag


@pytest.mark.parametrize("dof", [9, 6])
def test_batch_equals_stepping_exactly_with_variable_dt(dof):
    rng = np.random.default_rng(1)
    n = 600
    t = np.cumsum(rng.uniform(0.004, 0.03, n))
    _, gyr, acc, mag = noisy(n, 2)
    mag = mag if dof == 9 else None
    batch = sd.estimate_orientation(gyr, acc, mag, t=t, method="hybrid").quat_wxyz
    f = so.Hybrid()
    steps, biases = [], []
    for k in range(n):
        steps.append(f.update(gyr[k], acc[k], None if mag is None else mag[k],
                              dt=t[k] - t[k - 1] if k else 1.0))
        biases.append(f.gyro_bias)
    assert np.array_equal(batch, np.array(steps))
    g = so.Hybrid()
    half = [slice(0, 250), slice(250, n)]
    chunked = np.vstack([g.run(gyr[s], acc[s], None if mag is None else mag[s], t=t[s])
                         for s in half])
    assert np.array_equal(batch, chunked)
    assert np.array_equal(g.gyro_bias, biases[-1])
    # The bias filter really ran (noise alone moves it), so equality covers it too.
    assert np.abs(biases[-1]).max() > 0


def test_q_and_minus_q_start_give_the_same_rotations():
    truth, gyr, acc, mag = noisy(400, 3)
    q0 = wxyz(truth[0])
    for m in (mag, None):
        a = sd.estimate_orientation(gyr, acc, m, rate=100.0, method="hybrid", init=tuple(q0))
        b = sd.estimate_orientation(gyr, acc, m, rate=100.0, method="hybrid", init=tuple(-q0))
        assert np.max(angle(a.quat_wxyz, b.quat_wxyz)) < 1e-12


@pytest.mark.parametrize("dof", [9, 6])
def test_constant_rate_rotation_matches_the_closed_form(dof):
    dt, w = 0.01, [0.6, -0.4, 1.1]
    truth, gyr, acc, mag = constant_rate(Rotation.random(random_state=11), w, dt, 3000)
    # 6-D starts at yaw 0 (no magnetometer), so both start from the true orientation.
    f = so.Hybrid(rate=1 / dt, init=tuple(wxyz(truth[0])))
    q = f.run(gyr, acc, mag if dof == 9 else None)
    err = angle(q, wxyz(truth))
    assert err.max() < 1e-9, err.max()
    # Perfect data leave nothing to correct, so nothing is read as bias.
    assert np.abs(f.gyro_bias).max() < 1e-9


def test_known_bias_recovered_at_rest_6d_and_rotating_9d():
    # At rest, level, yaw 30°, 6-D: the rest detector reads the (noise-free) gyro as the bias on
    # all three axes, the vertical one included, which no correction can see in 6-D.
    bias = np.array([0.01, -0.02, 0.005])  # rad/s: 0.6, −1.1, 0.3 °/s
    q0 = Rotation.from_euler("z", 30, degrees=True)
    n, dt = 2000, 0.01
    acc = np.tile(q0.inv().apply([0, 0, G]), (n, 1))
    f = so.Hybrid(rate=1 / dt, init=tuple(wxyz(q0)))
    f.run(np.tile(bias, (n, 1)), acc)
    assert np.abs(f.gyro_bias - bias).max() < 1e-6, f.gyro_bias  # after 20 s
    # The tilt the bias caused before rest was declared (1.5 s) is corrected away.
    q = f.run(np.tile(bias, (4 * n, 1)), np.tile(acc[0], (4 * n, 1)))
    assert tilt_error(q[-1], wxyz(q0)) < 1e-4
    # Without the rest updates only the corrections remain: the two horizontal axes are
    # observable, the vertical one is not and stays near 0.
    f = so.Hybrid(rate=1 / dt, init=tuple(wxyz(q0)), rest_bias_noise_dps=0.0)
    f.run(np.tile(bias, (10 * n, 1)), np.tile(acc[0], (10 * n, 1)))
    b = f.gyro_bias
    assert np.abs(b[:2] - bias[:2]).max() < 1e-4, b  # 0.006 °/s after 200 s
    assert abs(b[2]) < 0.1 * bias[2], b
    # Rotating, 9-D, from a 20° wrong start: all three axes, and the orientation. Each axis is
    # observed only part of the time, so this takes longer (1/e in about 125 s; measured at
    # 800 s: 1.3e-5 rad/s, 2.5e-4 rad).
    truth, gyr, acc, mag = constant_rate(Rotation.random(random_state=4), [0.1, 0.2, -0.3],
                                         dt, 80000)
    wrong = Rotation.from_rotvec([0.3, -0.2, 0.1]) * truth[0]
    f = so.Hybrid(rate=1 / dt, init=tuple(wxyz(wrong)))
    q = f.run(gyr + bias, acc, mag)
    assert np.abs(f.gyro_bias - bias).max() < 3e-5, f.gyro_bias
    assert angle(q[-1], wxyz(truth[-1])) < 5e-4


def test_adaptive_gain_follows_valenti_closed_form():
    # A still sensor started 0.2 rad off in roll; the accelerometer points along the true up
    # but its norm deviates from g. With bias estimation off, the inclination error decays as
    # exp(−f t / τ): f = 1 below 0.1 g, 0.5 half-way to 0.2 g, 0 beyond. (The low-pass of a
    # still sensor's accelerometer, kept in the estimate's frame, is that sample itself.)
    truth = Rotation.from_euler("ZYX", [0.7, 0.0, 0.0])
    wrong = Rotation.from_euler("ZYX", [0.7, 0.0, 0.2])
    s = so.HybridSettings(tau_acc_s=1.0, bias_init_dps=0.0, init=tuple(wxyz(wrong)))
    rate, n = 200.0, 201
    for dev, f in [(0.5, 1.0), (1.5 * 0.981, 0.5), (-1.5 * 0.981, 0.5), (2.5, 0.0)]:
        acc = np.tile(truth.inv().apply([0, 0, G + dev]), (n, 1))
        q = sd.estimate_orientation(np.zeros((n, 3)), acc, rate=rate, method="hybrid",
                                    settings=s).quat_wxyz
        err = tilt_error(q[-1], wxyz(truth))
        # k = f dt / (τ + dt) per step: the discrete decay (1 − k)^(n − 1).
        k = f * (1 / rate) / (1.0 + 1 / rate)
        assert abs(err - 0.2 * (1 - k) ** (n - 1)) < 1e-9, (dev, err)


def test_sustained_acceleration_leaves_the_attitude_alone():
    # 1 g sideways for 10 s: the complementary filter tilts towards the false vertical, the
    # hybrid's gain is 0 (|a| − g = 4.1 m/s² > 0.2 g) and it keeps the gyro attitude.
    truth = Rotation.from_euler("ZYX", [0.3, 0.2, 0.1])
    n = 1000
    acc = np.tile(truth.inv().apply([G, 0, G]), (n, 1))
    gyr = np.zeros((n, 3))
    init = tuple(wxyz(truth))
    h = sd.estimate_orientation(gyr, acc, rate=100.0, method="hybrid", init=init).quat_wxyz
    c = sd.estimate_orientation(gyr, acc, rate=100.0, method="complementary",
                                init=init).quat_wxyz
    assert angle(h[-1], wxyz(truth)) < 1e-12
    assert np.degrees(angle(c[-1], wxyz(truth))) > 10


def test_settings_validation_and_core_units():
    with pytest.raises(ValueError, match="acc_dev_high_ms2"):
        so.HybridSettings(acc_dev_low_ms2=2.0, acc_dev_high_ms2=1.0)
    with pytest.raises(ValueError, match="HybridSettings.tau_acc_s"):
        so.HybridSettings(tau_acc_s=0.0)
    with pytest.raises(TypeError, match="bias_gate_sigma"):
        sd.estimate_orientation(np.zeros((3, 3)), np.tile([0, 0, G], (3, 1)), rate=10.0,
                                method="hybrid", tau_s=1.0)
    with pytest.raises(ValueError, match="mag_reject_factor"):
        so.HybridSettings(mag_reject_factor=0.5)
    core = so.HybridSettings(bias_init_dps=180 / np.pi, mag_dip_deg=90.0).to_core()
    assert core["bias_init"] == pytest.approx(1.0)
    assert core["mag_dip"] == pytest.approx(np.pi / 2)
    renamed = {"acc_dev_low_ms2": "acc_dev_low", "acc_dev_high_ms2": "acc_dev_high",
               "gravity_ms2": "gravity", "residual_noise_dps_rthz": "residual_noise",
               "mag_residual_noise_dps_rthz": "mag_residual_noise",
               "bias_rw_dps_rts": "bias_rw", "bias_init_dps": "bias_init",
               "bias_clip_dps": "bias_clip", "bias_gate_sigma": "bias_gate",
               "rest_gyr_dps": "rest_gyr", "rest_acc_ms2": "rest_acc",
               "rest_bias_noise_dps": "rest_bias_noise", "mag_dip_deg": "mag_dip",
               "mag_new_min_gyr_dps": "mag_new_min_gyr"}
    fields = {f.name for f in dataclasses.fields(so.HybridSettings)}
    assert set(core) == {renamed.get(k, k) for k in fields}
    # Every angle or rate setting reaches the core in rad or rad/s.
    s = so.HybridSettings()
    for k in ("residual_noise_dps_rthz", "mag_residual_noise_dps_rthz", "bias_rw_dps_rts",
              "bias_init_dps", "bias_clip_dps", "rest_gyr_dps", "rest_bias_noise_dps",
              "mag_dip_deg", "mag_new_min_gyr_dps"):
        assert s.to_core()[renamed[k]] == pytest.approx(np.radians(getattr(s, k))), k


def test_settings_table_in_docs_matches_the_dataclass():
    import test_docs

    found = test_docs.problems(so.HybridSettings, DOC.read_text(encoding="utf-8"),
                               "docs/orientation_filter.md")
    assert not found, "\n".join(found)


def test_setting_units_agree_with_the_docs_table():
    import test_report
    from strapdown.report import setting_units

    got = setting_units(so.HybridSettings)
    table = test_report._doc_units("orientation_filter.md", "HybridSettings")
    assert got
    wrong = {k: (u, table.get(k)) for k, u in got.items() if table.get(k) != u}
    assert not wrong, wrong


# --- magnetic disturbance, translation, the bias model ----------------------------------------

def heading_error(a, b) -> np.ndarray:
    """Heading part of the error ``a ⊗ b*`` (BROAD's definition), rad."""
    e = (rot(a) * rot(b).inv()).as_quat(scalar_first=True)
    e *= np.sign(e[:, :1])
    return 2 * np.arctan2(e[:, 3], e[:, 0])


def magnet_step(n: int, start: int, dt: float = 0.01):
    """A still sensor (roll 5°, pitch −10°, yaw 30°) whose field gains 40 µT east from sample
    ``start`` on: norm 63 µT against 49 (29 %), the horizontal field 61.8° east of north."""
    truth = Rotation.from_euler("ZYX", [30, -10, 5], degrees=True)
    field = np.tile(M_ENU, (n, 1))
    field[start:, 0] += 40.0
    return truth, np.zeros((n, 3)), np.tile(truth.inv().apply([0, 0, G]), (n, 1)), \
        truth.inv().apply(field)


def test_magnet_step_does_not_pull_the_heading():
    dt, n, start = 0.01, 5000, 2000  # 30 s of disturbance after 20 s of the clean field
    truth, gyr, acc, mag = magnet_step(n, start, dt)
    init = tuple(wxyz(truth))
    q = sd.estimate_orientation(gyr, acc, mag, rate=1 / dt, method="hybrid", init=init).quat_wxyz
    assert np.abs(heading_error(q, np.tile(wxyz(truth), (n, 1)))).max() < 1e-12
    # Without the gate (and without bias estimation, for the closed form) the heading turns
    # towards the disturbed field: the fraction k = dt / (tau_mag_s + dt) of the remaining
    # 61.8° each sample, so 61.8° · (1 − (1 − k)^m) after m disturbed samples.
    s = so.HybridSettings(mag_norm_rel=0.0, bias_init_dps=0.0, init=init)
    q = sd.estimate_orientation(gyr, acc, mag, rate=1 / dt, method="hybrid", settings=s)
    err = heading_error(q.quat_wxyz, np.tile(wxyz(truth), (n, 1)))
    theta = np.arctan2(40.0, M_ENU[1])
    k = dt / (s.tau_mag_s + dt)
    m = np.arange(n) - start + 1
    expect = np.where(m > 0, theta * (1 - (1 - k) ** np.maximum(m, 0)), 0.0)
    assert np.abs(err - expect).max() < 1e-9, np.abs(err - expect).max()
    assert np.degrees(err[-1]) > 50
    # The inclination is the accelerometer's business either way.
    assert tilt_error(q.quat_wxyz[-1], wxyz(truth)) < 1e-12


def test_a_disturbance_longer_than_mag_max_reject_s_is_used_at_the_lower_gain():
    # 100 s of the disturbed field: rejected for 60 s, then the heading follows it with the
    # time constant tau_mag_s · mag_reject_factor (bias estimation off: the closed form).
    dt, n, start = 0.01, 12000, 1000
    truth, gyr, acc, mag = magnet_step(n, start, dt)
    s = so.HybridSettings(bias_init_dps=0.0, init=tuple(wxyz(truth)))
    q = sd.estimate_orientation(gyr, acc, mag, rate=1 / dt, method="hybrid", settings=s)
    err = heading_error(q.quat_wxyz, np.tile(wxyz(truth), (n, 1)))
    # The sample whose accumulated rejection first exceeds 60 s (the sum of dt's).
    first = start + int(np.argmax(np.cumsum(np.full(n - start, dt)) > s.mag_max_reject_s))
    assert np.abs(err[:first]).max() < 1e-12
    k = dt / (s.tau_mag_s * s.mag_reject_factor + dt)
    m = np.arange(n) - first + 1
    expect = np.arctan2(40.0, M_ENU[1]) * (1 - (1 - k) ** m[first:])
    assert np.abs(err[first:] - expect).max() < 1e-9


def translation_burst(dt: float = 0.01):
    """A still, tilted sensor pushed back and forth east–west like a hand does it: the velocity
    swings between ±0.5 m/s, reversed sharply (25 m/s², 2.5 g, for 0.04 s) and run down slowly
    (−1.25 m/s² for 0.8 s), 24 cycles (20 s) from and back to rest, between 10 s of rest before
    and 20 s after. Gyro zero, so the truth is constant. Every cycle's acceleration sums to
    zero. Returns truth, gyr, acc and the east acceleration (m/s²)."""
    truth = Rotation.from_euler("ZYX", [-40, 8, -6], degrees=True)
    fast, slow = np.full(4, 25.0), np.full(80, -1.25)  # 4 · 0.01 · 25 = 80 · 0.01 · 1.25 = 1 m/s
    a_e = np.concatenate([np.zeros(int(10 / dt)), slow[:40], *([fast, slow] * 24), fast[:2],
                          np.zeros(int(20 / dt))])
    assert abs(a_e.sum() * dt) < 1e-12
    f_nav = np.column_stack([a_e, np.zeros_like(a_e), np.full_like(a_e, G)])
    return truth, np.zeros((len(a_e), 3)), truth.inv().apply(f_nav), a_e


def small_angle_tilt(a_e: np.ndarray, dt: float, s: so.HybridSettings) -> np.ndarray:
    """The hybrid's tilt error (rad, about north) from the small-angle model of its two
    first-order stages: the low-pass of the sample's apparent tilt ``a_e / g`` with
    ``acc_lp_tau_s``, then the correction of the fraction ``dt / (tau_acc_s + dt)`` of it, the
    stored low-pass moving with the estimate (``hybrid/bias_model.rs`` without the bias)."""
    k_lp = dt / (s.acc_lp_tau_s + dt)
    k_a = dt / (s.tau_acc_s + dt)
    e = lp = 0.0
    out = np.empty(len(a_e))
    for i, a in enumerate(a_e):
        lp += k_lp * (e + a / G - lp)
        e -= k_a * lp
        lp *= 1 - k_a
        out[i] = e
    return out


def test_translation_burst_leaves_the_inclination_bounded():
    dt = 0.01
    truth, gyr, acc, a_e = translation_burst(dt)
    n = len(a_e)
    init = tuple(wxyz(truth))
    ref = np.tile(wxyz(truth), (n, 1))
    # The model, checked against the filter with bias estimation off. The low-pass of the whole
    # specific force keeps the burst's zero mean (the velocity swings, it does not run away).
    s = so.HybridSettings(bias_init_dps=0.0, init=init)
    q = sd.estimate_orientation(gyr, acc, rate=1 / dt, method="hybrid", settings=s).quat_wxyz
    tilt = tilt_error(q, ref)
    model = np.abs(small_angle_tilt(a_e, dt, s))
    assert np.abs(tilt - model).max() < 0.01 * model.max(), (tilt.max(), model.max())
    assert np.degrees(model.max()) < 0.25
    # Defaults (bias estimation on): the bias filter reads little of the burst as bias.
    q = sd.estimate_orientation(gyr, acc, rate=1 / dt, method="hybrid", init=init).quat_wxyz
    assert tilt_error(q, ref).max() < 1.5 * model.max()
    # Valenti's gain on each sample instead (no low-pass) drops the sharp reversals
    # (|‖a‖ − g| > 0.2 g) and keeps the slow run-downs (0.08 m/s² from g, f = 1): a one-sided
    # 1.25 m/s², so the estimate leans towards atan(1.25 / g) = 7.3°.
    q0 = sd.estimate_orientation(gyr, acc, rate=1 / dt, method="hybrid", init=init,
                                 acc_lp_tau_s=0.0, bias_init_dps=0.0).quat_wxyz
    assert np.degrees(tilt_error(q0, ref).max()) > 5.0


def test_magnetometer_teaches_the_vertical_bias_of_a_sensor_turning_about_up():
    # Level, turning at 20 °/s about the vertical for 600 s (never at rest: the rate is beyond
    # the bias clip), 0.5 °/s bias about the vertical. 6-D cannot see it at all; in 9-D the
    # heading corrections observe it (σ_m / σ_rw = 360 s). Left unlearnt it would hold the
    # heading off by bias · tau_mag_s = 5°.
    dt, n = 0.01, 60000
    bias = np.array([0.002, -0.003, np.radians(0.5)])
    truth, gyr, acc, mag = constant_rate(Rotation.from_euler("z", 10, degrees=True),
                                         [0.0, 0.0, np.radians(20)], dt, n)
    init = tuple(wxyz(truth[0]))
    f = so.Hybrid(rate=1 / dt, init=init)
    q = f.run(gyr + bias, acc, mag)
    assert abs(f.gyro_bias[2] - bias[2]) < 0.03 * bias[2], f.gyro_bias  # measured 1.4 %
    assert np.degrees(angle(q[-1], wxyz(truth[-1]))) < 0.2  # measured 0.07°
    f = so.Hybrid(rate=1 / dt, init=init)
    f.run(gyr + bias, acc)
    assert abs(f.gyro_bias[2]) < 0.01 * bias[2], f.gyro_bias
    assert np.abs(f.gyro_bias[:2] - bias[:2]).max() < 1e-5


@pytest.mark.parametrize("north_ut", [0.0, 1e-3, 2.0])
def test_near_vertical_field_keeps_the_state_finite(north_ut):
    # At a magnetic pole the heading is undefined (0 µT horizontal) or noise (1 mT of dip:
    # 89.999°; 2 µT: 87.7°, beyond the 84° where the heading stops teaching the bias). The
    # tilt-to-heading coupling tan(dip) is capped, so nothing overflows and the inclination is
    # the accelerometer's as in 6-D.
    truth, gyr, acc, _ = constant_rate(Rotation.random(random_state=5), [0.3, -0.2, 0.5],
                                       0.01, 6000)
    rng = np.random.default_rng(8)
    gyr = gyr + [0.01, -0.005, 0.008] + rng.normal(scale=0.002, size=gyr.shape)
    acc = acc + rng.normal(scale=0.05, size=acc.shape)
    mag = truth.inv().apply([0.0, north_ut, -49.0]) + rng.normal(scale=0.3, size=acc.shape)
    init = tuple(wxyz(truth[0]))
    f9, f6 = so.Hybrid(rate=100.0, init=init), so.Hybrid(rate=100.0, init=init)
    q9, q6 = f9.run(gyr, acc, mag), f6.run(gyr, acc)
    assert np.isfinite(q9).all() and np.isfinite(f9.gyro_bias).all()
    assert np.abs(f9.gyro_bias).max() <= np.radians(2.0)
    ref = wxyz(truth)
    t9, t6 = tilt_error(q9, ref), tilt_error(q6, ref)
    assert t9.max() < 1.5 * t6.max(), (t9.max(), t6.max())
    assert np.degrees(t9[-1000:].max()) < 0.8  # measured 0.45° (0 µT), 0.10° (2 µT)
