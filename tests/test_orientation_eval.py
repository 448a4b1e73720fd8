"""Orientation evaluation at any two rates (``strapdown.orientation_eval``,
``strapdown eval --orientation``)."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.cli import main
from strapdown.orientation_eval import evaluate_orientation

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
BROAD01 = DATA / "broad" / "01_undisturbed_slow_rotation_A.mat"


def _wxyz(r: Rotation) -> np.ndarray:
    return np.roll(r.as_quat(), 1, axis=1)


def _reference(n=3000, rate=100.0):
    """A smooth tumbling reference orientation (sensor → ENU) at ``rate`` Hz."""
    t = np.arange(n) / rate
    rv = np.column_stack([0.6 * np.sin(0.3 * t), 0.4 * np.cos(0.2 * t), 0.5 * t])
    return t, Rotation.from_rotvec(rv)


def test_a_known_heading_offset_at_half_the_rate():
    t, ref = _reference()
    # the estimate: the truth turned 10° about ENU up, sampled at 50 Hz
    est = Rotation.from_euler("z", 10.0, degrees=True) * ref
    te, qe = t[::2], _wxyz(est)[::2]
    ev = evaluate_orientation((te, qe), (t, _wxyz(ref)))
    r = ev.rmse()
    assert ev.n == len(t) - 1  # the last reference time lies past the last estimate sample
    assert r["heading"] == pytest.approx(10.0, abs=0.01)
    assert r["total"] == pytest.approx(10.0, abs=0.01) and r["inclination"] < 0.01
    ev = evaluate_orientation((te, qe), (t, _wxyz(ref)), align="yaw")
    assert ev.yaw_offset_deg == pytest.approx(10.0, abs=0.01)
    # what remains is the interpolation between 50 Hz samples of a 0.5 rad/s tumble
    assert ev.rmse()["total"] < 0.01
    # q and −q are one orientation
    ev2 = evaluate_orientation((te, -qe), (t, _wxyz(ref)), align="yaw")
    assert ev2.rmse()["total"] == pytest.approx(ev.rmse()["total"], abs=1e-9)


def test_a_gap_in_the_estimate_is_not_bridged():
    t, ref = _reference()
    k = np.arange(len(t))
    keep = (k < 1000) | (k > 1050)  # 0.52 s between the estimate's samples 999 and 1051
    ev = evaluate_orientation((t[keep], _wxyz(ref)[keep]), (t, _wxyz(ref)))
    assert ev.n == len(t) - 51  # the 51 reference times strictly inside the gap are left out
    assert ev.rmse()["total"] < 1e-6


def test_bad_inputs_are_named(tmp_path):
    t, ref = _reference(300)
    q = _wxyz(ref)
    with pytest.raises(ValueError, match="align 'se3'"):
        evaluate_orientation((t, q), (t, q), align="se3")
    with pytest.raises(ValueError, match="no time of .* to score"):
        evaluate_orientation((t + 100.0, q), (t, q))
    f = tmp_path / "x.csv"
    f.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="not an orientation estimate"):
        evaluate_orientation(f, (t, q))


@pytest.mark.skipif(not BROAD01.exists(), reason=f"BROAD trial not found at {BROAD01}")
def test_cli_on_broad_equals_the_broad_scores(tmp_path, capsys):
    out = tmp_path / "o.csv"
    assert main(["orient", str(BROAD01), "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["eval", str(out), str(BROAD01), "--orientation"]) == 0
    text = capsys.readouterr().out
    rec = sd.load(BROAD01)
    ori = sd.estimate_orientation(rec)
    s = sd.broad_scores(ori.quat_wxyz, rec.truth.quat_wxyz, rec.truth.movement,
                        valid=rec.truth.quat_valid)
    assert f"RMSE total {s['total_rmse']:.3f}°" in text
    assert f"{s['n_scored']} reference samples scored" in text
    assert main(["eval", str(out), str(BROAD01), "--orientation", "--plot", "x.png"]) == 2
    assert "--plot belongs to position scoring" in capsys.readouterr().err
