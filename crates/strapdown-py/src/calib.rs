//! Calibration fits and the Allan deviation: arrays in, plain numbers/lists out (the Python
//! layer `strapdown.calibration` builds its objects and checks from them).

use crate::arrays::{positive, rows, to_py1, vec1};
use crate::module::add_functions;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strapdown_core::calib::{accel, mag, statics};

/// A matrix as a list of row lists.
fn mat<const K: usize>(m: &[[f64; K]]) -> Vec<Vec<f64>> {
    m.iter().map(|r| r.to_vec()).collect()
}

fn finite<const K: usize>(name: &str, v: &[[f64; K]]) -> PyResult<()> {
    if let Some(i) = v.iter().position(|r| r.iter().any(|x| !x.is_finite())) {
        return Err(PyValueError::new_err(format!(
            "{name}: row {i} is not finite"
        )));
    }
    Ok(())
}

/// [`rows`] that are all finite, or a ValueError naming the argument and the first bad row.
fn finite_rows<const K: usize>(
    name: &str,
    a: &PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<[f64; K]>> {
    let v = rows::<K>(name, a)?;
    finite(name, &v)?;
    Ok(v)
}

#[pyfunction]
fn allan_deviation<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    rate: f64,
    m: Vec<usize>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = vec1(&x);
    positive("rate (Hz)", rate)?;
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("sample {i} is not finite")));
    }
    Ok(to_py1(
        py,
        strapdown_core::allan::overlapping_adev(&x, rate, &m),
    ))
}

#[pyfunction]
fn moving_std<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    half: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = rows::<3>("samples", &x)?;
    Ok(to_py1(py, statics::moving_std(&x, half)))
}

#[pyfunction]
fn accel_six_side(plus: [f64; 3], minus: [f64; 3], g: f64) -> ([f64; 3], [f64; 3]) {
    accel::six_side(&plus, &minus, g)
}

#[pyfunction]
fn accel_multi_position<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    g: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let poses = finite_rows::<3>("poses", &poses)?;
    let fit = accel::multi_position(&poses, g).ok_or_else(|| {
        PyValueError::new_err(format!(
            "multi-position fit needs at least 9 poses and g > 0, got {} poses, g = {g}",
            poses.len()
        ))
    })?;
    let d = PyDict::new(py);
    d.set_item("matrix", mat(&fit.matrix))?;
    d.set_item("bias", fit.bias.to_vec())?;
    d.set_item("rms", fit.rms)?;
    d.set_item("std", fit.std.map(|s| s.to_vec()))?;
    d.set_item("iterations", fit.iterations)?;
    Ok(d)
}

#[pyfunction]
fn mag_min_max(m: PyReadonlyArray2<'_, f64>) -> PyResult<Vec<f64>> {
    let m = finite_rows::<3>("mag", &m)?;
    Ok(mag::min_max(&m).to_vec())
}

#[pyfunction]
fn mag_report_2d<'py>(
    py: Python<'py>,
    xy: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let xy = finite_rows::<2>("xy", &xy)?;
    let r = mag::report_2d(&xy).ok_or_else(|| {
        PyValueError::new_err("report 2-D fit: needs ≥ 3 samples around the centre")
    })?;
    let d = PyDict::new(py);
    d.set_item("offset", r.offset.to_vec())?;
    d.set_item("theta", r.theta)?;
    d.set_item("e", r.e)?;
    d.set_item("matrix", mat(&r.matrix))?;
    Ok(d)
}

fn fit_dict<'py>(py: Python<'py>, f: &mag::Fit3d) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("hard_iron", f.hard.to_vec())?;
    d.set_item("soft_iron", mat(&f.soft))?;
    d.set_item("field", f.field)?;
    d.set_item("rms", f.rms)?;
    d.set_item("dot", f.dot)?;
    d.set_item("dot_rms", f.dot_rms)?;
    d.set_item("std", f.std.clone())?;
    Ok(d)
}

#[pyfunction]
fn mag_ellipsoid<'py>(
    py: Python<'py>,
    m: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = finite_rows::<3>("mag", &m)?;
    let e = mag::ellipsoid_li_griffiths(&m).map_err(|e| {
        PyValueError::new_err(match e {
            mag::FitError::TooFew => format!("ellipsoid fit needs ≥ 10 samples, got {}", m.len()),
            mag::FitError::Degenerate => "ellipsoid fit: the samples are degenerate (too few \
                                          distinct directions)"
                .to_string(),
            mag::FitError::NotEllipsoid => "ellipsoid fit: the best quadric is not an \
                                            ellipsoid (the samples do not span the sphere)"
                .to_string(),
        })
    })?;
    fit_dict(py, &mag::ellipsoid_refine(&m, &e))
}

#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn mag_joint<'py>(
    py: Python<'py>,
    m: PyReadonlyArray2<'py, f64>,
    up: PyReadonlyArray2<'py, f64>,
    hard_iron: [f64; 3],
    soft_iron: [[f64; 3]; 3],
    field: f64,
    dot_weight: f64,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let m = rows::<3>("mag", &m)?;
    let up = rows::<3>("up", &up)?;
    finite("mag", &m)?;
    finite("up", &up)?;
    let init = mag::Fit3d {
        hard: hard_iron,
        soft: soft_iron,
        field,
        rms: 0.0,
        dot: None,
        dot_rms: None,
        std: None,
    };
    positive("dot_weight", dot_weight)?;
    mag::ellipsoid_joint(&m, &up, &init, dot_weight)
        .map(|f| fit_dict(py, &f))
        .transpose()
}

#[pyfunction]
fn mag_ellipse_2d<'py>(
    py: Python<'py>,
    xy: PyReadonlyArray2<'py, f64>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let xy = finite_rows::<2>("xy", &xy)?;
    let Some(e) = mag::ellipse_2d(&xy) else {
        return Ok(None);
    };
    let d = PyDict::new(py);
    d.set_item("center", e.center.to_vec())?;
    d.set_item("matrix", mat(&e.matrix))?;
    d.set_item("radius", e.radius)?;
    d.set_item("rms", e.rms)?;
    Ok(Some(d))
}

#[pyfunction]
fn sphere_coverage(
    dirs: PyReadonlyArray2<'_, f64>,
    bands: usize,
    sectors: usize,
) -> PyResult<(f64, Vec<usize>)> {
    if bands == 0 || sectors == 0 {
        return Err(PyValueError::new_err("bands and sectors must be ≥ 1"));
    }
    let d = rows::<3>("directions", &dirs)?;
    Ok(mag::coverage(&d, bands, sectors))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(
        m,
        allan_deviation,
        moving_std,
        accel_six_side,
        accel_multi_position,
        mag_min_max,
        mag_report_2d,
        mag_ellipsoid,
        mag_joint,
        mag_ellipse_2d,
        sphere_coverage
    );
    Ok(())
}
