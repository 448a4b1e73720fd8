"""A varying sample period: the fixed-rate filters (PDR low-pass and windows, barometer
smoothing, foot detector) run on a uniform grid when the local rate strays more than
strapdown._rate.RATE_TOL from the median rate, and give the uniform-rate result; the shared
recordings are within the tolerance (so they take the fixed-rate path, unchanged)."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from _gait import square_walk, synthetic_walk, walk_pressure
from strapdown import _core, _rate, baro
from strapdown import navigation as nv
from strapdown.pdr import Start, track_handheld
from strapdown.recording import Recording
from strapdown.simulate import SensorModel, imu_model

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _alternating(n: int, a: int, b: int) -> np.ndarray:
    """Indices into n fine samples stepping a, b, a, ..., a: one more a, so the median step
    is a while the mean is (a + b) / 2."""
    idx = np.r_[0, np.cumsum(np.tile([a, b], n // (a + b) + 1))]
    idx = idx[idx < n]
    return idx if (len(idx) - 1) % 2 else idx[:-1]


def _jitter(n: int, lo: int, hi: int, seed: int = 0) -> np.ndarray:
    idx = np.r_[0, np.cumsum(np.random.default_rng(seed).integers(lo, hi + 1, n // lo))]
    return idx[idx < n]


def _switch(n: int, a: int, b: int, at: int) -> np.ndarray:
    """Steps of a fine samples up to ``at``, then of b (a phone changing its rate)."""
    return np.r_[np.arange(0, at, a), np.arange(at, n, b)]


def _sub(rec: Recording, idx: np.ndarray) -> Recording:
    def pick(a):
        return None if a is None else a[idx]

    return Recording(t=rec.t[idx], gyr=rec.gyr[idx], acc=rec.acc[idx], mag=pick(rec.mag),
                     pressure=pick(rec.pressure), source="synthetic")


def _quiet(f, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*a, **kw)


@pytest.mark.skipif(not DATA.is_dir(), reason=f"shared datasets not found at {DATA}")
@pytest.mark.parametrize("path", ["ipin2023_t3/IPIN2023_T3_TrainingTrial05_repetition01.txt",
                                  "xio_gait/ngimu/short_walk.csv",
                                  "ms_indoor/F1/5dd9e7aac5b77e0006b1732b.txt"])
def test_the_shared_recordings_are_within_the_tolerance(path):
    # the most irregular of their kind (measured: 3.6 %, 1.8 %, 0.8 % at most over 1 s;
    # ngimu/long_walk 2.0 %)
    rec = _quiet(sd.load, DATA / path)
    sp = _rate.step_spread(rec.t)
    assert sp.regular and sp.rate_error < 0.5 * _rate.RATE_TOL, sp.describe()


def test_lowpass_on_alternating_steps_matches_the_uniform_rate_filter():
    # 1.2 Hz passed, 20 Hz removed; steps alternating 5/15 ms (median 5 ms, mean 10 ms)
    fine = np.arange(20000) / 1000.0
    x = np.sin(2 * np.pi * 1.2 * fine) + 0.5 * np.sin(2 * np.pi * 20.0 * fine)
    want = np.asarray(_core.pdr_lowpass(x, 1000.0, 2.0))
    idx = _alternating(len(fine), 5, 15)
    sp = _rate.step_spread(fine[idx])
    assert not sp.regular and sp.median_s == pytest.approx(0.005)
    got = _rate.lowpass(fine[idx], x[idx], 2.0)
    inner = slice(100, -100)  # the ends of a zero-phase filter depend on its padding
    assert np.max(np.abs(got - want[idx])[inner]) < 0.02
    # the fixed-rate filter at the median rate halves the cutoff in time: badly off
    fixed = np.asarray(_core.pdr_lowpass(np.ascontiguousarray(x[idx]), 200.0, 2.0))
    assert np.max(np.abs(fixed - want[idx])[inner]) > 0.1


def test_floors_from_a_barometer_whose_rate_changes(monkeypatch):
    t, p, truth = walk_pressure(fs=100.0)
    idx = _switch(len(t), 5, 20, len(t) // 2)  # 20 Hz, then 5 Hz
    r = baro.detect_floors(t[idx], baro.pressure_to_height(p[idx]))
    assert any("uniform grid" in n for n in r.notes)
    scored = [(f, truth[i]) for f, i in zip(r.floor, idx, strict=True) if truth[i] is not None]
    assert all(f == x for f, x in scored)
    # noise-free, the smoothed height is the uniform-rate one at the same times
    t, p, _ = walk_pressure(fs=100.0, noise_hpa=0.0)
    ref = baro.detect_floors(t, baro.pressure_to_height(p)).height[idx]
    inner = slice(20, -20)  # the ends of a zero-phase filter depend on its padding
    got = baro.detect_floors(t[idx], baro.pressure_to_height(p[idx])).height
    assert np.max(np.abs(got - ref)[inner]) < 0.01
    monkeypatch.setattr(_rate, "RATE_TOL", np.inf)  # the fixed-rate smoothing: 0.24 m off
    old = baro.detect_floors(t[idx], baro.pressure_to_height(p[idx])).height
    assert np.max(np.abs(old - ref)[inner]) > 0.1


@pytest.fixture(scope="module")
def phone_walk():
    rec, n_true, _ = synthetic_walk(fs=1000.0, legs=((20.0, 90.0),), seed=3)
    uniform = _quiet(track_handheld, _sub(rec, np.arange(0, len(rec.t), 10)), start=Start())
    return rec, uniform


@pytest.mark.parametrize("kind", ["alternating 5/15 ms", "100 Hz then 50 Hz",
                                  "alternating 2/18 ms", "100 Hz ± 30 % jitter"])
def test_pdr_on_an_irregular_clock_matches_the_uniform_rate_track(phone_walk, kind,
                                                                  monkeypatch):
    rec, uniform = phone_walk
    n = len(rec.t)
    idx = {"alternating 5/15 ms": _alternating(n, 5, 15),
           "100 Hz then 50 Hz": _switch(n, 10, 20, n // 2),
           "alternating 2/18 ms": _alternating(n, 2, 18),
           "100 Hz ± 30 % jitter": _jitter(n, 7, 13)}[kind]
    sub = _sub(rec, idx)
    r = _quiet(track_handheld, sub, start=Start())
    regridded = any("uniform" in n and "grid" in n for n in r.notes)
    # jitter about a steady rate is within the tolerance; the others are not
    assert regridded == (kind != "100 Hz ± 30 % jitter")
    assert abs(len(r.steps_t) - len(uniform.steps_t)) <= 1
    d, d0 = np.linalg.norm(r.pos[-1, :2]), np.linalg.norm(uniform.pos[-1, :2])
    assert d == pytest.approx(d0, rel=0.03)
    assert r.pos.shape == (len(idx), 3) and np.array_equal(r.t, sub.t)
    np.testing.assert_array_equal(r.steps_t, sub.t[r.steps_index])
    if kind == "alternating 2/18 ms":
        # the fixed-rate filters at the median rate (500 Hz for a 100 Hz mean) lose the gait
        monkeypatch.setattr(_rate, "RATE_TOL", np.inf)
        old = _quiet(track_handheld, sub, start=Start())
        assert len(old.steps_t) < 0.5 * len(uniform.steps_t)


@pytest.fixture(scope="module")
def foot_walk():
    model = imu_model("ideal", mag=None,
                      gyr=SensorModel(noise_density=5e-4, bias=np.array([0.004, -0.003, 0.002])),
                      acc=SensorModel(noise_density=2e-3, bias=np.array([0.02, -0.01, 0.03])))
    rec = sd.simulate(square_walk(), model, 1000.0, seed=1)
    uni = np.arange(0, len(rec.t), 5)
    zv, _ = nv.detect_zero_velocity(_sub(rec, uni))
    return rec, rec.t[uni], zv


@pytest.mark.parametrize("kind", ["alternating 2/8 ms", "500 Hz then 100 Hz",
                                  "200 Hz ± 20 % jitter"])
def test_foot_detector_on_an_irregular_clock_matches_the_uniform_rate_flags(foot_walk, kind,
                                                                            monkeypatch):
    rec, t_uni, zv_uni = foot_walk
    n = len(rec.t)
    idx = {"alternating 2/8 ms": _alternating(n, 2, 8),
           "500 Hz then 100 Hz": _switch(n, 2, 10, n // 2),
           "200 Hz ± 20 % jitter": _jitter(n, 4, 6)}[kind]
    sub = _sub(rec, idx)
    ref = zv_uni[np.clip(np.searchsorted(t_uni, sub.t), 0, len(t_uni) - 1)]
    zv, stat = nv.detect_zero_velocity(sub)
    assert zv.shape == stat.shape == (len(idx),)
    assert np.mean(zv == ref) > 0.99
    tr = _quiet(sd.track, sub, mode="foot")
    assert np.linalg.norm(tr.pos[-1] - rec.truth.pos[idx[-1]]) < 0.1  # of 38.4 m walked
    if kind != "200 Hz ± 20 % jitter":
        monkeypatch.setattr(_rate, "RATE_TOL", np.inf)
        old, _ = nv.detect_zero_velocity(sub)
        assert np.mean(old == ref) < 0.98  # the fixed-rate detector's windows are off


@pytest.fixture(scope="module")
def short_foot_walk():
    # Low gyroscope noise so that a 1-s rest's median rate pins the bias to ~1e-4 rad/s.
    model = imu_model("ideal", mag=None,
                      gyr=SensorModel(noise_density=1e-4, bias=np.array([0.004, -0.003, 0.002])),
                      acc=SensorModel(noise_density=2e-3, bias=np.array([0.02, -0.01, 0.03])))
    return sd.simulate(square_walk(side_strides=2, sides=2), model, 500.0, seed=2)


def _rest(rec: Recording) -> tuple[float, float, np.ndarray]:
    """Start s, duration s (to the first sample after it) and the gyroscope bias rad/s that
    sd.track(gyr_bias="rest") takes from the initial rest."""
    tr = _quiet(sd.track, rec, mode="foot", gyr_bias="rest")
    r = tr.meta["initial_rest"]
    assert r is not None
    return float(rec.t[r.start]), float(rec.t[r.stop] - rec.t[r.start]), tr.meta["gyr_bias"][0]


def test_foot_initial_rest_on_a_clock_switching_500_to_100_hz(short_foot_walk):
    rec = short_foot_walk
    n = len(rec.t)
    # 500 Hz for the first 0.6 s of the 2-s rest, then 100 Hz: the median step is 10 ms, so
    # init_rest_s = 1 s counted in median steps would be 100 samples, 0.2 s.
    sub = _sub(rec, _switch(n, 1, 5, 300))
    assert sub.rate == pytest.approx(100.0)
    t0_u, dur_u, bias_u = _rest(_sub(rec, np.arange(n)))
    t0_s, dur_s, bias_s = _rest(sub)
    assert dur_u == pytest.approx(1.0)  # init_rest_s: the 2.4-s first stance's half is longer
    assert abs(t0_s - t0_u) <= 0.01 and abs(dur_s - dur_u) <= 0.01  # one 100-Hz step
    # Median of ~340 against 500 samples of σ 2.2 mrad/s noise: ~2e-4 apart at most.
    np.testing.assert_allclose(bias_s, bias_u, atol=4e-4)
    np.testing.assert_allclose(bias_s, [0.004, -0.003, 0.002], atol=4e-4)


def test_foot_start_in_motion_takes_the_tilt_from_the_first_tenth_of_a_second(short_foot_walk):
    rec = short_foot_walk
    # From mid-swing of the first stride (rest 2 s, stance 0.4 s, swing 0.6 s): no rest.
    rec = _sub(rec, np.arange(int(2.6 * 500), len(rec.t)))
    n = len(rec.t)
    sub = _sub(rec, _switch(n, 1, 5, 150))  # 500 Hz for 0.3 s, then 100 Hz
    with pytest.warns(nv.NavigationWarning, match="no rest at the start") as w:
        sd.track(sub, mode="foot")
    # 0.1 s at 500 Hz is 50 samples (the median step, 10 ms, would make it 10).
    assert any("from the first 50 samples" in str(x.message) for x in w)


def test_foot_fix_within_half_the_first_step_before_the_start_is_used(short_foot_walk):
    rec = short_foot_walk
    n = len(rec.t)
    idx = _switch(n, 5, 1, 100)  # 100 Hz for 0.2 s, then 500 Hz: median step 2 ms
    sub = _sub(rec, idx)
    k = [0, len(idx) // 2, len(idx) - 1]
    tf = sub.t[k] - np.array([0.004, 0.0, 0.0])  # within half of the first step (5 ms)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        tr = sd.track(sub, mode="foot", fixes=(tf, rec.truth.pos[idx[k]]))
    assert not [x for x in w if "outside" in str(x.message)]
    assert tr.meta["fixes"]["used"] == 2 and tr.meta["fixes"]["skipped_outside"] == 0
