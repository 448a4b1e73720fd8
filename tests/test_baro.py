"""Barometer: height formula, floor height from data, floors under noise and weather drift."""

from __future__ import annotations

import numpy as np
import pytest

from _gait import walk_pressure
from strapdown import baro


def test_height_formula_against_the_hydrostatic_equation():
    # Near sea level dp/dh = -rho·g/100 hPa per m with ISA rho = 1.225 kg/m³: 1 hPa ≈ 8.32 m.
    h = baro.pressure_to_height(np.array([1013.25, 1012.25]))
    assert h[0] == 0.0
    assert h[1] == pytest.approx(100.0 * 1.0 / (1.225 * 9.80665), rel=0.01)
    # ISA: 500 m above sea level is 954.61 hPa.
    assert baro.pressure_to_height([954.61], p0_hpa=1013.25)[0] == pytest.approx(500.0, abs=1.0)


def test_height_rejects_non_hpa():
    with pytest.raises(ValueError, match="sample 1 .*Pa or kPa"):
        baro.pressure_to_height([1000.0, 101325.0])
    with pytest.raises(ValueError, match="no finite"):
        baro.pressure_to_height([np.nan, np.nan])


def test_floors_under_noise_and_weather_drift():
    t, p, truth = walk_pressure()
    r = baro.detect_floors(t, baro.pressure_to_height(p))
    assert r.floor_height_source == "data"
    assert r.floor_height == pytest.approx(2.9, abs=0.2)
    scored = [(f, x) for f, x in zip(r.floor, truth, strict=True) if x is not None]
    assert all(f == x for f, x in scored)


def test_weather_drift_alone_is_no_floor_change():
    # 30 minutes on one floor while the weather moves the pressure by 3 hPa (~25 m).
    t = np.arange(0, 1800, 0.1)
    p = 1000.0 + 3.0 * t / 1800 + np.random.default_rng(2).normal(0, 0.03, len(t))
    r = baro.detect_floors(t, baro.pressure_to_height(p), floor_height=3.0)
    assert np.all(r.floor == 0)


def test_floor_height_default_and_given():
    t = np.arange(0, 100, 0.1)
    p = np.full(len(t), 1000.0)
    r = baro.detect_floors(t, baro.pressure_to_height(p))
    assert (r.floor_height, r.floor_height_source) == (baro.DEFAULT_FLOOR_HEIGHT_M, "default")
    r = baro.detect_floors(t, baro.pressure_to_height(p), floor_height=3.5)
    assert (r.floor_height, r.floor_height_source) == (3.5, "given")
    with pytest.raises(ValueError, match="floor_height"):
        baro.detect_floors(t, baro.pressure_to_height(p), floor_height=-1.0)


def test_pressure_onto_interpolates_and_does_not_extrapolate():
    t = np.arange(0, 10, 0.01)
    tp = np.arange(1, 9, 1 / 6)
    out = baro.pressure_onto(t, tp, 1000.0 + tp)
    inside = (t >= tp[0]) & (t <= tp[-1])
    assert np.allclose(out[inside], 1000.0 + t[inside])
    assert np.isnan(out[~inside]).all()
    with pytest.raises(ValueError, match="does not increase"):
        baro.pressure_onto(t, np.array([1.0, 1.0, 2.0]), np.ones(3))
