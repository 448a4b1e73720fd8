"""The Rust metrics kernels (strapdown._core.metrics_*) behind strapdown.evaluation against the
numpy formulas evaluation.py used before them (kept here, verbatim in substance), on random,
degenerate and real inputs: the same figures to 1e-12 relative / 1e-9 m, the same pair
counts, and the same refusals (plus refusals where numpy gave a silent NaN)."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown import evaluation as E

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
PYSHOE = DATA / "pyshoe_vicon" / "2017-11-22-11-22-03.mat"


# --- the numpy formulas of evaluation.py before the Rust kernels -------------------------

def old_umeyama(est, ref, with_scale=False):
    mu_e, mu_r = est.mean(0), ref.mean(0)
    e, r = est - mu_e, ref - mu_r
    cov = r.T @ e / len(est)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[-1, -1] = -1
    R = U @ S @ Vt
    var_e = np.mean(np.sum(e**2, axis=1))
    s = float(np.trace(np.diag(D) @ S) / var_e) if with_scale else 1.0
    return R, mu_r - s * R @ mu_e, s


def old_yaw_fit(e_xy, r_xy):
    num = np.sum(e_xy[:, 0] * r_xy[:, 1] - e_xy[:, 1] * r_xy[:, 0])
    den = np.sum(e_xy[:, 0] * r_xy[:, 0] + e_xy[:, 1] * r_xy[:, 1])
    return math.atan2(num, den)


def old_align(est, ref, kind, dist=0.8):
    if kind in ("se3", "sim3"):
        return old_umeyama(est, ref, kind == "sim3")
    if kind == "start_yaw":
        R = E._rz(old_yaw_fit(est[:, :2] - est[0, :2], ref[:, :2] - ref[0, :2]))
        return R, ref[0] - R @ est[0], 1.0
    if kind == "4dof":
        mu_e, mu_r = est.mean(0), ref.mean(0)
        R = E._rz(old_yaw_fit(est[:, :2] - mu_e[:2], ref[:, :2] - mu_r[:2]))
        return R, mu_r - R @ mu_e, 1.0
    e, r = est - est[0], ref - ref[0]
    d = np.linalg.norm(e[1:, :2], axis=1)
    hit = np.flatnonzero(d >= dist)
    k = int(hit[0]) if len(hit) else min(300, len(e) - 1)
    v1, v2 = np.array([e[k, 0], e[k, 1], 0.0]), np.array([r[k, 0], r[k, 1], 0.0])
    n1, n2 = np.linalg.norm(v1), np.linalg.norm(v2)
    th = 0.0 if n1 == 0 or n2 == 0 else math.atan2(np.cross(v1, v2)[2], v1 @ v2)
    R = E._rz(th)
    return R, ref[0] - R @ est[0], 1.0


def old_apply(fit, p):
    R, t, s = fit
    return s * p @ R.T + t


def old_stats(err):
    return dict(rmse=float(np.sqrt(np.mean(err**2))), mean=float(np.mean(err)),
                median=float(np.median(err)), max=float(np.max(err)))


def old_ate(est, ref):
    d = est - ref
    out = old_stats(np.linalg.norm(d, axis=1))
    out.update({f"h_{k}": v for k, v in old_stats(np.linalg.norm(d[:, :2], axis=1)).items()})
    return out


def old_rpe(t, est, ref, delta, unit):
    axis = (np.asarray(t, float) if unit == "s"
            else np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))])
    j = np.searchsorted(axis, axis + delta)
    ok = j < len(axis)
    if not ok.any():
        return dict(rmse=math.nan, mean=math.nan, median=math.nan, max=math.nan, n=0)
    i, j = np.flatnonzero(ok), j[ok]
    err = np.linalg.norm((est[j] - est[i]) - (ref[j] - ref[i]), axis=1)
    return {**old_stats(err), "n": int(len(i))}


def old_armse(est, ref):
    d = old_apply(old_align(est, ref, "pyshoe"), est)[:, :2] - ref[:, :2]
    return float(np.mean(np.sqrt(np.mean(d**2, axis=1))))


def old_strides(pos, zv, ref_pos, min_stride=0.5):
    edges = np.diff(np.r_[0, zv.astype(np.int8), 0])
    mid = (np.flatnonzero(edges == 1) + np.flatnonzero(edges == -1) - 1) // 2
    est = np.linalg.norm(np.diff(pos[mid, :2], axis=0), axis=1)
    ref = np.linalg.norm(np.diff(ref_pos[mid, :2], axis=0), axis=1)
    ok = np.isfinite(ref) & np.isfinite(est) & (ref >= min_stride)
    return est[ok], ref[ok]


# --- comparisons ---------------------------------------------------------------------------

def same_dict(new, old, rel=1e-12):
    assert new.keys() == old.keys()
    for k, v in old.items():
        if isinstance(v, float) and math.isnan(v):
            assert math.isnan(new[k]), k
        else:
            assert new[k] == pytest.approx(v, rel=rel, abs=1e-15), k


def same_alignment(est, ref, kind, *, unique_rotation=True):
    """The new alignment against the old one: aligned positions to 1e-9 m always; R, t and s
    to 1e-12 relative where the least-squares rotation is unique."""
    new, old = E.align(est, ref, kind), old_align(est, ref, kind)
    np.testing.assert_allclose(new.apply(est), old_apply(old, est), rtol=0, atol=1e-9)
    assert new.scale == pytest.approx(old[2], rel=1e-12)
    if unique_rotation:
        np.testing.assert_allclose(new.R, old[0], rtol=0, atol=1e-12)
        size = max(1.0, float(np.abs(ref).max()), float(np.abs(est).max()))
        np.testing.assert_allclose(new.t, old[1], rtol=0, atol=1e-12 * size)
    assert np.linalg.det(new.R) == pytest.approx(1.0, abs=1e-12)
    return new


def _walk(n, seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.005, 0.02, n))
    ref = np.cumsum(rng.standard_normal((n, 3)) * [0.05, 0.05, 0.01], axis=0)
    R = Rotation.random(random_state=seed).as_matrix()
    est = rng.uniform(0.7, 1.3) * (ref + np.cumsum(0.003 * rng.standard_normal((n, 3)), 0))
    return t, est @ R.T + rng.uniform(-5, 5, 3), ref


@pytest.mark.parametrize("seed", range(12))
def test_random_walks_score_as_the_numpy_formulas(seed):
    n = [3, 4, 7, 50, 333, 2000][seed % 6]
    t, est, ref = _walk(n, seed)
    for kind in ("se3", "sim3", "start_yaw", "4dof", "pyshoe"):
        al = same_alignment(est, ref, kind)
        a = al.apply(est)
        same_dict(E.ate(a, ref), old_ate(a, ref))
        for unit, delta in (("s", 0.1), ("s", 0.0), ("m", 0.2), ("m", 1e9)):
            got, want = E.rpe(t, a, ref, delta=delta, unit=unit), old_rpe(t, a, ref, delta, unit)
            assert got["n"] == want["n"]
            same_dict(got, want)
    assert E.pyshoe_armse(est, ref) == pytest.approx(old_armse(est, ref), rel=1e-12)
    ev = sd.evaluate((t, est), (t, ref), align="sim3")
    assert ev.ate["rmse"] == pytest.approx(
        old_ate(old_apply(old_umeyama(est, ref, True), est), ref)["rmse"], rel=1e-12)


def test_degenerate_point_sets():
    rng = np.random.default_rng(7)
    # Planar on both sides (a floor walk): rank-2 covariance, the rotation is still unique.
    ref = np.column_stack([rng.standard_normal((60, 2)), np.zeros(60)])
    R = Rotation.from_euler("zyx", [70, 20, -10], degrees=True).as_matrix()
    est = ref @ R.T + [1.0, 2.0, 3.0]
    for kind in ("se3", "sim3"):
        assert np.allclose(same_alignment(est, ref, kind).R, R.T, atol=1e-12)
    # A mirrored set: the best proper rotation, as numpy's sign rule picks it.
    same_alignment(ref @ np.diag([-1.0, 1.0, 1.0]) + 0.01 * rng.standard_normal((60, 3)),
                   ref + 0.0, "se3")
    # Collinear (rank 1): the rotation about the line is arbitrary, the aligned points not.
    s = np.linspace(0, 5, 40)
    line_e = np.column_stack([s, 0 * s, 0 * s])           # exactly on an axis: zero columns
    line_r = np.column_stack([1 + 0.3 * s, 2 - 0.8 * s, 0.5 * s])
    tilted = np.column_stack([s, 2 * s, -s]) + [3.0, 0, 1]
    for e, r in ((line_e, line_r), (tilted, line_r), (line_r, tilted)):
        for kind in ("se3", "sim3"):
            same_alignment(e, r, kind, unique_rotation=False)
        for kind in ("start_yaw", "4dof", "pyshoe"):
            same_alignment(e, r, kind)
    # Every estimate point the same: R = I as LAPACK; no scale (numpy: NaN and a warning).
    same_alignment(np.ones((5, 3)), line_r[:5], "se3")
    with pytest.raises(ValueError, match="all coincide"):
        E.align(np.ones((5, 3)), line_r[:5], "sim3")
    # Two points: Umeyama refused as before; the yaw fits and PyShoe's rule work as before.
    two_e, two_r = line_e[[0, 9]], tilted[[0, 9]]
    for kind in ("se3", "sim3"):
        with pytest.raises(ValueError, match="N >= 3"):
            E.align(two_e, two_r, kind)
    for kind in ("start_yaw", "4dof", "pyshoe"):
        same_alignment(two_e, two_r, kind)
        same_alignment(two_e[:1], two_r[:1], kind)
    same_dict(E.rpe([0.0, 1.0], two_e, two_r, delta=0.5, unit="s"),
              old_rpe([0.0, 1.0], two_e, two_r, 0.5, "s"))
    # Ties in time (a duplicated stamp) pair as numpy's searchsorted(side="left") does.
    t = np.array([0.0, 0.1, 0.1, 0.2, 0.3, 0.3, 0.4])
    e, r = tilted[:7], line_r[:7]
    for d in (0.0, 0.1, 0.2, 0.4, 0.5):
        got, want = E.rpe(t, e, r, delta=d, unit="s"), old_rpe(t, e, r, d, "s")
        assert got["n"] == want["n"]
        same_dict(got, want)


def test_strides_skip_non_finite_ones_as_before():
    rng = np.random.default_rng(3)
    zv = rng.random(3000) < 0.4
    zv[:5] = True
    ref = np.cumsum(rng.uniform(0, 0.05, (3000, 3)), axis=0)
    pos = ref @ E._rz(0.4).T * 1.03
    ref[1200:1300] = np.nan  # the marker lost for a while: those strides are skipped
    pos[2500, 1] = np.inf
    for ms in (0.0, 0.05, 0.5):
        for a, b in zip(E.stride_lengths(pos, zv, ref, min_stride=ms),
                        old_strides(pos, zv, ref, ms), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)
            assert len(a) > 0 or ms == 0.5
    empty = E.stride_lengths(pos, np.zeros(3000, bool), ref)
    assert [len(x) for x in empty] == [0, 0]


def test_non_finite_rows_are_refused_or_skipped():
    t, est, ref = _walk(80, 1)
    bad = est.copy()
    bad[17, 1] = np.nan
    # Before: LinAlgError (a ValueError) from the SVD, or a NaN figure with no word; now a
    # ValueError naming the row, for every metric.
    for call in (lambda: E.align(bad, ref, "se3"), lambda: E.align(bad, ref, "4dof"),
                 lambda: E.align(ref, bad, "start_yaw"), lambda: E.ate(bad, ref),
                 lambda: E.rpe(t, bad, ref, delta=0.1, unit="s"),
                 lambda: E.pyshoe_armse(bad, ref)):
        with pytest.raises(ValueError, match="first row 17"):
            call()
    with pytest.raises(ValueError, match="sample 5"):
        E.rpe(np.r_[t[:5], t[3], t[6:]], est, ref, delta=0.1, unit="s")
    with pytest.raises(ValueError, match="finite"):
        E.rpe(t, est, ref, delta=math.nan, unit="s")
    # A recording's reference rows that are NaN or marked invalid are skipped, as before.
    ref_rec = ref.copy()
    ref_rec[30:35] = np.nan
    valid = np.ones(80, bool)
    valid[50] = False
    rec = sd.Recording(t=t, gyr=np.zeros((80, 3)), acc=np.zeros((80, 3)),
                       truth=sd.Truth(pos=ref_rec, pos_valid=valid))
    ev = sd.evaluate((t, est), rec, align="se3")
    keep = np.isfinite(ref_rec).all(1) & valid
    assert len(ev.ref) == keep.sum() == 74
    old = old_ate(old_apply(old_umeyama(est[keep], ref[keep]), est[keep]), ref[keep])
    same_dict(ev.ate, old)


@pytest.mark.skipif(not PYSHOE.exists(), reason=f"needs the PyShoe VICON data in {PYSHOE.parent}")
def test_a_pyshoe_trial_scores_as_before():
    # The VICON track against itself turned, scaled and drifting (no filter run: the kernels
    # are what is compared), over the trial's 6490 samples.
    rec = sd.load(PYSHOE)
    ref = np.asarray(rec.truth.pos, float)
    rng = np.random.default_rng(0)
    est = 1.02 * (ref + np.cumsum(2e-4 * rng.standard_normal(ref.shape), 0)) @ E._rz(0.7).T
    for kind in ("pyshoe", "se3", "sim3", "4dof", "start_yaw"):
        ev = sd.evaluate((rec.t, est), rec, align=kind)
        fit = old_align(est, ref, kind)
        a = old_apply(fit, est)
        np.testing.assert_allclose(ev.est, a, rtol=0, atol=1e-9)
        same_dict(ev.ate, old_ate(a, ref))
        same_dict({k: v for k, v in ev.rpe_m.items() if k != "delta"},
                  old_rpe(rec.t, a, ref, 1.0, "m"))
        same_dict({k: v for k, v in ev.rpe_s.items() if k != "delta"},
                  old_rpe(rec.t, a, ref, 1.0, "s"))
    assert ev.armse_2d is None
    assert E.pyshoe_armse(est, ref) == pytest.approx(old_armse(est, ref), rel=1e-12)


def test_evaluate_names_the_time_of_a_non_finite_estimate():
    t, est, ref = _walk(80, 2)
    est[40:] = np.nan
    with pytest.raises(ValueError, match=f"not finite at 40 of 80 reference times, first at "
                                         f"t = {t[40]:.3f} s"):
        sd.evaluate((t, est), (t, ref))
