"""Every magnetometer method runs the ellipsoid's validity checks (motion, field strength,
coverage, finite results); valid data gives the closed-form results unchanged."""

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.calibration import mag as magmod
from strapdown.calibration._common import CalibrationError, CalibrationWarning

METHODS = ("ellipsoid", "min-max", "report-2d")
FIELD = np.array([0.0, 20.0, -40.0])  # µT, ENU: |B| 44.7, horizontal 20
HARD = np.array([12.0, -7.0, 4.0])


def _never_turned(n=500, seed=0):
    rng = np.random.default_rng(seed)
    return FIELD + HARD + 0.1 * rng.standard_normal((n, 3))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("field_range", [(20.0, 70.0), None])
def test_a_sensor_never_turned_is_refused_by_every_method(method, field_range):
    # before: min-max returned the Earth field as hard iron and a 0.17 µT field, silently
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a refusal, not a warning and a result
        with pytest.raises(CalibrationError, match="barely move.*hardly turned"):
            sd.calibrate_magnetometer(_never_turned(), method=method,
                                      field_range=field_range)


def test_a_full_rotation_keeps_the_closed_forms_and_warns_nothing():
    r = Rotation.random(400, random_state=4)
    rng = np.random.default_rng(1)
    mag = r.inv().apply(FIELD) + HARD + 0.05 * rng.standard_normal((400, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mm = sd.calibrate_magnetometer(mag, method="min-max")
        r2 = sd.calibrate_magnetometer(mag, method="report-2d", plane="xy")
    np.testing.assert_array_equal(mm.hard_iron, (mag.max(0) + mag.min(0)) / 2)  # eq 3.26
    np.testing.assert_allclose(mm.hard_iron, HARD, atol=1.0)  # sample extremes
    assert mm.field_strength == pytest.approx(np.linalg.norm(FIELD), rel=0.02)
    # report-2d scales the xy ellipse to its minor axis: a field within range, no warning
    assert mm.coverage == 1.0 and 20 < r2.field_strength < 70
    # level turns about z: report-2d in its own plane, min-max too
    yaw = np.linspace(0, 4 * np.pi, 300, endpoint=False)
    lvl = Rotation.from_euler("z", yaw[:, None]).inv().apply(FIELD) + HARD
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for method in ("min-max", "report-2d"):
            cal = sd.calibrate_magnetometer(lvl, method=method)
            np.testing.assert_allclose(cal.hard_iron[:2], HARD[:2], atol=1e-6)
            # the in-plane part of the field only: the horizontal 20 µT
            assert cal.field_strength == pytest.approx(20.0, rel=1e-3)


@pytest.mark.parametrize("method", METHODS)
def test_wrong_units_are_refused_in_3d_and_in_plane(method):
    r = Rotation.random(400, random_state=5)
    gauss = (r.inv().apply(FIELD) + HARD) / 100  # µT passed as gauss
    with pytest.raises(CalibrationError, match=r"outside the plausible 20–70 µT: wrong units"):
        sd.calibrate_magnetometer(gauss, method=method)
    yaw = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    lvl = (Rotation.from_euler("z", yaw[:, None]).inv().apply(FIELD) + HARD) / 100
    lvl += 1e-4 * np.random.default_rng(2).standard_normal(lvl.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationWarning)  # the ellipsoid's level-only
        with pytest.raises(CalibrationError, match=r"in-plane 2–70 µT: wrong units"):
            sd.calibrate_magnetometer(lvl, method=method)


@pytest.mark.parametrize("method", ["min-max", "report-2d"])
def test_half_a_turn_warns_that_the_centre_is_biased(method):
    yaw = np.linspace(0, np.pi, 200)
    lvl = Rotation.from_euler("z", yaw[:, None]).inv().apply([0.0, 40.0, -30.0]) + HARD
    with pytest.warns(CalibrationWarning, match=r"cover 0\.[5-6] of a full turn"):
        cal = sd.calibrate_magnetometer(lvl, method=method)
    # the warning is earned: min/max of a half circle misses the centre by far
    assert np.linalg.norm(cal.hard_iron[:2] - HARD[:2]) > 5


def test_low_coverage_of_a_3d_min_max_warns_like_the_ellipsoid():
    # six held attitudes: 3-D, but the corrected samples point six ways only
    rng = np.random.default_rng(6)
    held = Rotation.random(6, random_state=8)
    mag = np.repeat(held.inv().apply(FIELD), 60, axis=0) + HARD
    mag += 0.1 * rng.standard_normal(mag.shape)
    with pytest.warns(CalibrationWarning, match="coverage 0.* is low"):
        cal = sd.calibrate_magnetometer(mag, method="min-max", field_range=None)
    assert cal.coverage < magmod.MIN_COVERAGE


def test_a_non_finite_result_is_an_error_not_a_nan_calibration(monkeypatch):
    real = magmod._core.mag_report_2d

    def nan_matrix(p):  # a degenerate 2-D fit, as the binding could return one
        r = dict(real(p))
        r["matrix"] = [[np.nan, 0.0], [0.0, 1.0]]
        return r

    monkeypatch.setattr(magmod._core, "mag_report_2d", nan_matrix)
    mag = Rotation.random(300, random_state=7).inv().apply(FIELD) + HARD
    with pytest.raises(CalibrationError, match="report 2-D xy result has a non-finite soft"):
        sd.calibrate_magnetometer(mag, method="report-2d")
