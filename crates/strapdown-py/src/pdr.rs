//! Pedestrian dead reckoning loops: low-pass, steps, Weinberg length, HDE, floors.

use crate::arrays::{positive, slice1, slices_same_len, to_py1};
use crate::module::add_functions;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use strapdown_core::pdr::{filter, floors, heading, steps};

#[pyfunction]
fn pdr_lowpass<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    fs: f64,
    fc: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    positive("fs (Hz)", fs)?;
    positive("fc (Hz)", fc)?;
    Ok(to_py1(py, filter::lowpass_zero_phase(&slice1(&x), fs, fc)))
}

#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (t, vert_acc, rot_rate, threshold, valley_frac, min_interval, max_interval, max_rotation_rate, min_run))]
fn pdr_detect_steps<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    vert_acc: PyReadonlyArray1<'py, f64>,
    rot_rate: PyReadonlyArray1<'py, f64>,
    threshold: f64,
    valley_frac: f64,
    min_interval: f64,
    max_interval: f64,
    max_rotation_rate: f64,
    min_run: usize,
) -> PyResult<Bound<'py, PyArray1<u64>>> {
    let [t, a, r] = slices_same_len([("t", &t), ("vert_acc", &vert_acc), ("rot_rate", &rot_rate)])?;
    let s = steps::StepSettings {
        threshold,
        valley_frac,
        min_interval,
        max_interval,
        max_rotation_rate,
        min_run,
    };
    let p = steps::detect_steps(&t, &a, &r, &s);
    Ok(to_py1(py, p.into_iter().map(|i| i as u64).collect()))
}

#[pyfunction]
fn pdr_weinberg<'py>(
    py: Python<'py>,
    vert_acc: PyReadonlyArray1<'py, f64>,
    peaks: PyReadonlyArray1<'py, u64>,
    k: f64,
    max_window: usize,
    after: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let a = slice1(&vert_acc);
    let p: Vec<usize> = peaks.as_array().iter().map(|&i| i as usize).collect();
    if let Some(&bad) = p.iter().find(|&&i| i >= a.len()) {
        return Err(PyValueError::new_err(format!(
            "peak index {bad} out of range for {} samples",
            a.len()
        )));
    }
    if p.windows(2).any(|w| w[1] <= w[0]) {
        return Err(PyValueError::new_err("peaks must be strictly increasing"));
    }
    Ok(to_py1(
        py,
        steps::weinberg_lengths(&a, &p, k, max_window, after),
    ))
}

#[pyfunction]
fn pdr_dominant_direction(
    psi: PyReadonlyArray1<'_, f64>,
    w: PyReadonlyArray1<'_, f64>,
    n: u32,
) -> PyResult<f64> {
    let [psi, w] = slices_same_len([("psi", &psi), ("w", &w)])?;
    Ok(heading::dominant_direction(&psi, &w, n.max(1)))
}

type Hde<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>);

#[pyfunction]
fn pdr_eliminate_drift<'py>(
    py: Python<'py>,
    psi: PyReadonlyArray1<'py, f64>,
    theta: f64,
    n_dirs: u32,
    snap_tol: f64,
    half_window: usize,
    straight_tol: f64,
) -> PyResult<Hde<'py>> {
    let s = heading::HdeSettings {
        n_dirs: n_dirs.max(1),
        snap_tol,
        half_window,
        straight_tol,
    };
    let (out, snapped) = heading::eliminate_drift(&slice1(&psi), theta, &s);
    Ok((to_py1(py, out), to_py1(py, snapped)))
}

#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn pdr_floors<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    h: PyReadonlyArray1<'py, f64>,
    dhdt: PyReadonlyArray1<'py, f64>,
    floor_height: f64,
    switch_frac: f64,
    drift_tau: f64,
    still_rate: f64,
) -> PyResult<Bound<'py, PyArray1<i32>>> {
    positive("floor_height (m)", floor_height)?;
    positive("drift_tau (s)", drift_tau)?;
    let [t, h, d] = slices_same_len([("t", &t), ("h", &h), ("dhdt", &dhdt)])?;
    let s = floors::FloorSettings {
        floor_height,
        switch_frac,
        drift_tau,
        still_rate,
    };
    Ok(to_py1(py, floors::detect_floors(&t, &h, &d, &s)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(
        m,
        pdr_lowpass,
        pdr_detect_steps,
        pdr_weinberg,
        pdr_dominant_direction,
        pdr_eliminate_drift,
        pdr_floors
    );
    Ok(())
}
