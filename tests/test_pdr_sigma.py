"""The hand-held PDR's claimed position uncertainty (``pos_std``, strapdown.pdr.uncertainty)
against closed forms, a Monte Carlo of the nonlinear walk, and synthetic walks."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import strapdown as sd
from _gait import synthetic_walk
from strapdown.pdr import Start, track_handheld
from strapdown.pdr.uncertainty import (
    OFFSET_SD_DEG,
    SCALE_SD,
    HeadingPrior,
    claim_parts,
    step_covariances,
)

CHI2_2_95 = -2.0 * math.log(0.05)


def quiet(f, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*a, **kw)


def _straight(k=200, L=0.7, dt=0.55):
    t = dt * np.arange(1, k + 1)
    return t, np.full(k, L), np.zeros(k), np.zeros(k, dtype=bool)


def test_straight_walk_closed_form():
    # East along a straight line: along-track σ² = (σ_s·D)² + Σ(cv·L)², cross-track σ = D·σ_c
    # for a constant heading error and no rate error.
    t, L, H, snap = _straight()
    sig_c = math.radians(3.0)
    cov = step_covariances(t, L, H, snap, 0.0, HeadingPrior(sig_c, 0.0, 0.0), step_cv=0.03,
                           offset_sd_deg=0.0, arw_deg_s_rthz=0.0)
    D = np.cumsum(L)
    np.testing.assert_allclose(np.sqrt(cov[:, 0, 0]),
                               np.sqrt((SCALE_SD * D) ** 2 + np.cumsum((0.03 * L) ** 2)),
                               rtol=1e-12)
    np.testing.assert_allclose(np.sqrt(cov[:, 1, 1]), D * sig_c, rtol=1e-12)
    # A rate error b gives a cross-track error Σ L·b·(t_k − t_ref): closed form too.
    sig_b = math.radians(0.1)
    cov = step_covariances(t, L, H, snap, 0.0, HeadingPrior(0.0, 0.0, sig_b), scale_sd=0.0,
                           step_cv=0.0, offset_sd_deg=0.0, arw_deg_s_rthz=0.0)
    np.testing.assert_allclose(np.sqrt(cov[:, 1, 1]), sig_b * np.cumsum(L * t), rtol=1e-12)


def test_claim_matches_monte_carlo_of_the_walk():
    # Independent check of the linearised propagation: draw the errors the model describes,
    # walk the exact (nonlinear) steps, and compare the spread of the end point.
    rng = np.random.default_rng(3)
    k, n = 120, 4000
    t = 0.55 * np.arange(1, k + 1)
    H = np.where(np.arange(k) < 60, 0.0, np.pi / 2)  # east, then north
    L = np.full(k, 0.65)
    snap = np.zeros(k, dtype=bool)
    prior = HeadingPrior(math.radians(4.0), 10.0, math.radians(0.05))
    cov = step_covariances(t, L, H, snap, 0.0, prior, step_cv=0.03, arw_deg_s_rthz=0.0)[-1]
    s = rng.normal(0, SCALE_SD, n)
    c = rng.normal(0, math.hypot(math.radians(4.0), math.radians(OFFSET_SD_DEG)), n)
    b = rng.normal(0, math.radians(0.05), n)
    ln = L[None, :] * (1 + s[:, None]) + rng.normal(0, 0.03, (n, k)) * L[None, :]
    h = H[None, :] + c[:, None] + b[:, None] * (t[None, :] - 10.0)
    end = np.stack([np.sum(ln * np.cos(h), 1), np.sum(ln * np.sin(h), 1)], axis=1)
    err = end - np.array([np.sum(L * np.cos(H)), np.sum(L * np.sin(H))])
    emp = np.cov(err.T)
    np.testing.assert_allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(cov)), rtol=0.03)


def test_sigma_grows_with_distance_not_sqrt_steps():
    t, L, H, snap = _straight(k=400)
    cov = step_covariances(t, L, H, snap, 0.0, HeadingPrior(0.0, 0.0, 0.0))
    along = np.sqrt(cov[:, 0, 0])
    assert np.all(np.diff(along) > 0)
    # The scale error is systematic: twice the distance, about twice the σ (√2 if random).
    assert along[399] / along[199] == pytest.approx(2.0, rel=0.01)


def test_snap_bounds_the_relative_heading():
    # A gyro rate error grows the cross-track error; snapped steps hold the relative heading
    # at the snap window's residual, so the cross-track σ grows only linearly after that.
    t, L, H, _ = _straight(k=300)
    prior = HeadingPrior(0.0, 0.0, math.radians(0.2))
    kw = {"scale_sd": 0.0, "step_cv": 0.0, "offset_sd_deg": 0.0, "arw_deg_s_rthz": 0.0}
    free = step_covariances(t, L, H, np.zeros(300, bool), 0.0, prior, **kw)
    snap = np.arange(300) >= 100
    axis = math.radians(15.0) / math.sqrt(3)
    held = step_covariances(t, L, H, snap, 0.0, prior, axis_sd=axis, **kw)
    assert np.sqrt(held[-1, 1, 1]) < 0.5 * np.sqrt(free[-1, 1, 1])
    # From the first snapped step on, each step adds L·δψ with the axis residual fully
    # correlated through the stretch.
    gain = np.sqrt(held[-1, 1, 1]) - np.sqrt(held[150, 1, 1])
    assert gain <= L[0] * 149 * axis + 1e-9


def test_track_covers_a_known_scale_and_heading_error():
    rec, _, _ = synthetic_walk(legs=((60.0, 0.0),))
    ref = quiet(track_handheld, rec, start=Start(heading_deg=0.0), hde=False)
    s, b_deg = 0.15, 5.0
    r = quiet(track_handheld, rec, start=Start(heading_deg=b_deg, heading_std_deg=b_deg),
              hde=False, step_scale=1.0 + s)
    D = ref.distance
    err = r.pos[-1, :2] - ref.pos[-1, :2]
    # The closed form of the two systematic errors: s·D along, ≈ D·b across.
    assert np.hypot(*err) == pytest.approx(D * math.hypot(s, math.radians(b_deg)), rel=0.05)
    sig = r.pos_std[-1]
    assert sig[0] >= s * D * (1 + s) * 0.98 - 1e-9  # the along-track claim covers s·D
    assert sig[1] >= D * (1 + s) * math.radians(b_deg)  # the cross-track claim covers D·b
    assert err @ err <= CHI2_2_95 * (sig[0] ** 2 + sig[1] ** 2) / 2


def test_pos_std_shape_finite_and_never_shrinking():
    rec, _, _ = synthetic_walk(legs=((15.0, 0.0), (15.0, 90.0), (15.0, 180.0), (15.0, 270.0)),
                               pressure_height=lambda t: 0.0 * t)
    traj = quiet(sd.track, rec, mode="handheld", start=Start())
    p = traj.pos_std
    assert p is not None and p.shape == (len(rec.t), 3)
    assert np.isfinite(p).all()
    assert np.all(np.diff(p, axis=0) >= 0)
    assert p[-1, 0] > 1.0 and p[-1, 1] > 1.0
    assert 0.1 <= p[-1, 2] < 0.5  # the barometer's noise and a minute of weather drift
    # Without a barometer the height is the start's by assumption: 0 claimed.
    rec2, _, _ = synthetic_walk(legs=((20.0, 0.0),))
    assert np.all(quiet(track_handheld, rec2, start=Start()).pos_std[:, 2] == 0.0)
    # The claim is judged by the evaluation (its ratio is defined, positive).
    r = traj.meta["handheld"]
    ev = sd.evaluate(traj, (r.t, r.pos + np.array([0.3, 0.0, 0.0])), align="none")
    assert ev.sigma is not None and ev.sigma["ratio"] > 0


def test_trusted_magnetometer_shrinks_the_heading_part():
    rec, _, _ = synthetic_walk(legs=((30.0, 0.0), (30.0, 90.0)))
    trusted = quiet(track_handheld, rec, start=Start())
    untrusted = quiet(track_handheld, rec, start=Start(), mag_trust=False)
    assert trusted.mag_trusted and not untrusted.mag_trusted
    a = claim_parts(trusted)["heading"][-1]
    b = claim_parts(untrusted)["heading"][-1]
    assert a < b
    # The length part is the same model on the same steps.
    assert claim_parts(trusted)["length"][-1] == pytest.approx(
        claim_parts(untrusted)["length"][-1], rel=0.05)


def test_start_heading_std_is_checked():
    with pytest.raises(ValueError, match="heading_std_deg"):
        Start(heading_std_deg=-1.0)
    with pytest.raises(ValueError, match="heading_std_deg"):
        Start(heading_std_deg=float("nan"))


def test_pos_std_on_an_irregular_clock():
    # Tracked on a uniform grid and read back: the claim comes back at the recording's samples
    # and agrees with the regular walk's.
    rec, _, _ = synthetic_walk(legs=((20.0, 0.0), (20.0, 90.0)))
    keep = np.sort(np.random.default_rng(0).choice(len(rec.t), len(rec.t) // 2, replace=False))
    sub = sd.Recording(t=rec.t[keep], gyr=rec.gyr[keep], acc=rec.acc[keep], mag=rec.mag[keep],
                       source="irregular")
    r = quiet(track_handheld, sub, start=Start())
    full = quiet(track_handheld, rec, start=Start())
    assert "uniform" in r.notes[0]
    assert r.pos_std.shape == (len(keep), 3) and np.isfinite(r.pos_std).all()
    assert np.all(np.diff(r.pos_std, axis=0) >= 0)
    np.testing.assert_allclose(r.pos_std[-1, :2], full.pos_std[-1, :2], rtol=0.1)
