"""The evaluation's check of an estimate's own claimed uncertainty (``Evaluation.sigma``)."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from strapdown.trajectory import Trajectory

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
GX5 = DATA / "foot_gx5" / "raw" / "SensorConnectData_32.csv"


def _walk(sigma_claimed_factor: float, n: int = 40_000, seed: int = 0):
    """A reference path and an estimate off it by circular Gaussian errors whose per-axis
    σ grows along the walk; the estimate claims ``factor`` times the true σ_h."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    ref = np.column_stack([np.cos(t / 20) * 10, np.sin(t / 20) * 10, np.zeros(n)])
    s_axis = 0.01 + 0.002 * t  # m, per horizontal axis
    est = ref.copy()
    est[:, :2] += rng.standard_normal((n, 2)) * s_axis[:, None]
    claimed = np.column_stack([s_axis, s_axis, s_axis]) * sigma_claimed_factor
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    traj = Trajectory(t=t, pos=est, vel=np.zeros((n, 3)), quat_wxyz=q, pos_std=claimed)
    return traj, (t, ref)


def test_an_honest_claim_covers_95_percent():
    traj, ref = _walk(1.0)
    c = sd.evaluate(traj, ref, align="none").sigma
    assert c["where"] == "reference samples" and c["n"] == len(traj.t)
    # σ_h = √2 σ_axis; the RMS horizontal error is √2 σ_axis as well
    assert c["ratio"] == pytest.approx(1.0, abs=0.02)
    assert c["within_95"] == pytest.approx(0.95, abs=0.005)


@pytest.mark.parametrize("factor", [0.5, 3.0])
def test_a_wrong_claim_is_seen(factor):
    traj, ref = _walk(factor)
    ev = sd.evaluate(traj, ref, align="none")
    c = ev.sigma
    # error/σ scales as 1/factor; the 95 % circle of a claim k·σ holds 1 − 0.05^(k²)
    assert c["ratio"] == pytest.approx(1 / factor, rel=0.02)
    assert c["within_95"] == pytest.approx(1 - 0.05 ** (factor ** 2), abs=0.01)
    assert ("overconfident" if factor < 1 else "conservative") in ev.summary()


def test_no_claim_no_line():
    traj, ref = _walk(1.0, n=500)
    traj.pos_std = None
    ev = sd.evaluate(traj, ref, align="none")
    assert ev.sigma is None and "claimed" not in ev.summary()


@pytest.mark.skipif(not GX5.exists(), reason=f"foot_gx5 recording not found at {GX5}")
def test_the_foot_ins_claim_at_real_checkpoints():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = sd.load(GX5)
        traj = sd.track(rec, mode="foot")
    c = sd.evaluate(traj, rec).sigma
    assert c["where"] == "checkpoints" and c["n"] >= len(rec.truth.checkpoints) - 1
    assert 0.0 < c["rms_error_m"] < 0.5 and 0.0 < c["ratio"] < 2.0


@pytest.mark.skipif(not GX5.exists(), reason=f"foot_gx5 recording not found at {GX5}")
def test_track_prints_the_claim_per_file_and_in_the_table(capsys):
    from strapdown.cli import main

    assert main(["track", str(GX5)]) == 0
    assert "claimed horizontal 1σ at the checkpoints" in capsys.readouterr().out
    other = GX5.with_name("SensorConnectData_36.csv")
    assert main(["track", str(GX5), str(other)]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = next(ln for ln in lines if ln.startswith("file"))
    assert "error/claimed σ" in head
    row = next(ln for ln in lines if ln.startswith(str(GX5)))
    end = head.index("error/claimed σ") + len("error/claimed σ")  # right-aligned column
    value = float(row[:end].split()[-1])
    assert value == pytest.approx(sd.evaluate(sd.track(sd.load(GX5), mode="foot"),
                                              sd.load(GX5)).sigma["ratio"], abs=0.006)
