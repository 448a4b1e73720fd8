"""`strapdown stream SRC --foot`: a simulated foot walk (tests/_gait.py ``square_walk``, as
tests/test_foot_live.py) sent as stream frames; the printed final position and distance are
:meth:`strapdown.FootTracker.run` on the decoded (float32) samples, and near the truth."""

from __future__ import annotations

import re

import numpy as np
import pytest

import strapdown as sd
from _gait import square_walk
from strapdown.cli import main
from strapdown.devices import encode_info, encode_samples
from strapdown.navigation import FootTracker
from strapdown.simulate import SensorModel, imu_model

RATE = 200.0
MODEL = imu_model("ideal", mag=None,
                  gyr=SensorModel(noise_density=5e-4, bias=np.array([0.004, -0.003, 0.002])),
                  acc=SensorModel(noise_density=2e-3, bias=np.array([0.02, -0.01, 0.03])))
# 16 strides of 1.2 m round a 4.8 m square (19.2 m walked), 2 s rest first, 19 s at 200 Hz.
WALK = sd.simulate(square_walk(side_strides=4), MODEL, RATE, seed=1)
T_US = np.round(WALK.t * 1e6).astype(np.int64) + 1_000_000
FINAL = re.compile(r"foot: walked ([-\d.]+) m, final position E ([-\d.]+) N ([-\d.]+) "
                   r"U ([-\d.]+) m \(rate ([\d.]+) Hz from (.*)\)")


def _stream(info: bool) -> bytes:
    n = len(WALK.t)
    out = bytearray(encode_info(0, "ICM-20948", RATE, has_mag=False) if info else b"")
    for a in range(0, n, 10):  # frames of 10 samples, as a board sends a few at a time
        b = min(n, a + 10)
        out += encode_samples(0, np.arange(a, b), T_US[a:b], WALK.gyr[a:b], WALK.acc[a:b])
    return bytes(out)


def _decoded():
    """The samples as the stream carries them: float32 values, µs time stamps."""
    f32 = np.float32
    return (WALK.gyr.astype(f32).astype(float), WALK.acc.astype(f32).astype(float),
            T_US * 1e-6)


def _lines(out: str) -> list[str]:
    return [ln for ln in out.splitlines() if ln.startswith("t ")]


@pytest.mark.parametrize("info", [True, False], ids=["info-frame-rate", "median-interval"])
def test_stream_foot_final_position_is_the_tracker_on_the_decoded_samples(tmp_path, capsys,
                                                                          info):
    raw = tmp_path / "walk.bin"
    raw.write_bytes(_stream(info))
    assert main(["stream", str(raw), "--every", "1", "--foot"]) == 0
    out = capsys.readouterr().out
    m = FINAL.search(out)
    assert m, out[-500:]
    dist, e, n, u, rate = (float(x) for x in m.groups()[:5])
    gyr, acc, t = _decoded()
    ref_rate = RATE if info else 1.0 / np.median(np.diff(t[:FootView_RATE_SAMPLES()]))
    assert rate == pytest.approx(ref_rate, abs=1e-3)
    assert m.group(6) == ("the info frame" if info else
                          f"the median interval of the first {FootView_RATE_SAMPLES()} samples")
    tr = FootTracker(ref_rate).run(gyr, acc, t)
    # Printed with 3 decimals: equal to the rounding (the test of the exact state is below).
    np.testing.assert_allclose([e, n, u], tr.pos[-1], atol=5e-4 + 1e-9)
    ref_dist = float(np.linalg.norm(np.diff(tr.pos, axis=0), axis=1).sum())
    assert dist == pytest.approx(ref_dist, abs=5e-4 + 1e-9)
    # The walk's stated bound (tests/test_foot_live.py): final position within 0.02 m.
    assert np.linalg.norm(tr.pos[-1] - WALK.truth.pos[-1]) < 0.02
    assert np.linalg.norm(np.array([e, n, u]) - WALK.truth.pos[-1]) < 0.02
    truth_dist = float(np.linalg.norm(np.diff(WALK.truth.pos, axis=0), axis=1).sum())
    assert dist == pytest.approx(truth_dist, rel=0.05)
    lines = _lines(out)
    assert len(lines) == 20  # device t = 1 .. 20 s: the walk's 19 s from its first sample at 1 s
    assert "foot initialising" in lines[0]  # during the 2 s initial rest
    assert all(" pos " in ln for ln in lines[3:])
    assert any("stance yes" in ln for ln in lines) and any("stance no " in ln for ln in lines)


def FootView_RATE_SAMPLES() -> int:  # noqa: N802 - the class attribute's name
    from strapdown.commands.stream import FootView

    return FootView.RATE_SAMPLES


def test_stream_foot_state_equals_run_exactly_and_lines_keep_the_plain_view(tmp_path, capsys):
    """The view's tracker (not the 3-decimal print) against ``run`` to 1e-6 m; without
    ``--foot`` the lines are the same lines minus the foot part."""
    from strapdown.commands.stream import FootView, LiveView
    from strapdown.devices import Decoder, Recorder
    from strapdown.devices.recorder import run_session
    from strapdown.devices.sources import open_source

    raw = tmp_path / "walk.bin"
    raw.write_bytes(_stream(True))
    rec = Recorder()
    foot = FootView(rec.infos)
    view = LiveView(1.0, foot=foot)
    with open_source(str(raw)) as src:
        run_session(src, recorder=rec, decoder=Decoder(), on_samples=view)
    capsys.readouterr()
    gyr, acc, t = _decoded()
    tr = FootTracker(RATE).run(gyr, acc, t)
    np.testing.assert_allclose(foot.tracker.pos, tr.pos[-1], rtol=0, atol=1e-6)
    np.testing.assert_allclose(foot.distance_m,
                               np.linalg.norm(np.diff(tr.pos, axis=0), axis=1).sum(),
                               rtol=0, atol=1e-6)

    assert main(["stream", str(raw), "--every", "1", "--foot"]) == 0
    with_foot = _lines(capsys.readouterr().out)
    assert main(["stream", str(raw), "--every", "1"]) == 0
    out = capsys.readouterr().out
    assert "foot:" not in out and " pos " not in out
    strip = re.compile(r"  (foot initialising|pos +[-\d.]+ +[-\d.]+ +[-\d.]+ m  stance (yes|no ))")
    assert [strip.sub("", ln) for ln in with_foot] == _lines(out)


def test_foot_view_short_stream_and_time_going_back_are_reported_not_raised():
    """Fewer samples than the rate needs (no info frame) are tracked at the end; a sample
    whose time does not increase gets the nominal interval, with a warning."""
    from strapdown.commands.stream import FootView

    assert FootView().finish() == ["foot: no sample: not tracked"]
    one = FootView()
    one.add(0, 0.0, np.zeros(3), np.array([0.0, 0.0, 9.81]))
    assert "cannot tell the rate" in one.finish()[0]

    # 8 samples (< RATE_SAMPLES): the rate is measured at the end, from 7 intervals.
    short = FootView()
    t = 0.01 * np.arange(8)
    t[5] = t[4]  # device time stands still
    for k in range(8):
        short.add(0, float(t[k]), np.zeros(3), np.array([0.0, 0.0, 9.81]))
    assert short.tracker is None  # still measuring the rate
    with pytest.warns(UserWarning) as got:  # too short a rest (< the detector's run): warned
        lines = short.finish()
    msgs = [str(w.message) for w in got]
    assert any("device time went from 0.040000 s to 0.040000 s" in m for m in msgs)
    assert any("no rest at the start" in m for m in msgs)
    assert short.rate_hz == pytest.approx(100.0)
    assert "1 sample(s) with device time going back" in lines[0]
    assert "from the median interval of the first 8 samples" in lines[0]
    assert short.tracker.initialised and np.isfinite(short.tracker.pos).all()

    # 1 s at rest with the info frame's rate: starts from the rest and stays at the start.
    long = FootView({0: {"rate_hz": 100.0}})
    for k in range(100):
        long.add(0, 0.01 * k, np.zeros(3), np.array([0.0, 0.0, 9.81]))
    lines = long.finish()
    assert long.tracker.initial_rest is not None and long.tracker.g == pytest.approx(9.81)
    assert np.allclose(long.tracker.pos, 0, atol=1e-9) and long.distance_m < 1e-9
    assert lines == ["foot: walked 0.000 m, final position E 0.000 N 0.000 U 0.000 m "
                     "(rate 100.000 Hz from the info frame)"]
