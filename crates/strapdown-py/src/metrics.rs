//! Trajectory metrics kernels: (N, 3) position arrays in, plain numbers out. The Python layer
//! (`strapdown.evaluation`) associates times, checks values and raises the errors.

use crate::arrays::{rows_view, same_len, slice1, to_py1};
use crate::module::add_functions;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use strapdown_core::metrics::{align, error};
use strapdown_core::quat::{Mat3, Vec3};

type Fit = (Mat3, Vec3, f64);
type Stats4 = (f64, f64, f64, f64);
type Rows<'a, const K: usize> = std::borrow::Cow<'a, [[f64; K]]>;
type Arr1<'py> = Bound<'py, PyArray1<f64>>;

fn fit(s: align::Similarity) -> Fit {
    (s.r, s.t, s.scale)
}

fn stats4(s: error::Stats) -> Stats4 {
    (s.rmse, s.mean, s.median, s.max)
}

fn non_empty(n: usize) -> PyResult<()> {
    if n == 0 {
        return Err(PyValueError::new_err("est and ref have no rows"));
    }
    Ok(())
}

/// Rows of `est` and `ref` (both (N, K)), of equal and non-zero length.
fn pair<'a, const K: usize>(
    est: &'a PyReadonlyArray2<'_, f64>,
    refp: &'a PyReadonlyArray2<'_, f64>,
) -> PyResult<(Rows<'a, K>, Rows<'a, K>)> {
    let (e, r) = (rows_view::<K>("est", est)?, rows_view::<K>("ref", refp)?);
    same_len(("est", e.len()), ("ref", r.len()))?;
    non_empty(e.len())?;
    Ok((e, r))
}

/// Umeyama's least-squares `ref ≈ s R est + t`: `(R, t, s)`.
#[pyfunction]
fn metrics_umeyama(
    est: PyReadonlyArray2<'_, f64>,
    r#ref: PyReadonlyArray2<'_, f64>,
    with_scale: bool,
) -> PyResult<Fit> {
    let (e, r) = pair::<3>(&est, &r#ref)?;
    align::umeyama(&e, &r, with_scale)
        .map(fit)
        .ok_or_else(|| PyValueError::new_err("umeyama: no points"))
}

/// The alignment `kind` ("se3", "sim3", "start_yaw", "4dof", "pyshoe") of `est` onto `ref`:
/// `(R, t, s)`.
#[pyfunction]
fn metrics_align(
    est: PyReadonlyArray2<'_, f64>,
    r#ref: PyReadonlyArray2<'_, f64>,
    kind: &str,
    pyshoe_dist_m: f64,
) -> PyResult<Fit> {
    let (e, r) = pair::<3>(&est, &r#ref)?;
    let s = match kind {
        "se3" => align::umeyama(&e, &r, false),
        "sim3" => align::umeyama(&e, &r, true),
        "start_yaw" => align::start_yaw(&e, &r),
        "4dof" => align::four_dof(&e, &r),
        "pyshoe" => align::pyshoe(&e, &r, pyshoe_dist_m),
        _ => {
            return Err(PyValueError::new_err(format!(
                "align: no kernel for {kind:?}"
            )))
        }
    };
    s.map(fit)
        .ok_or_else(|| PyValueError::new_err("align: no points"))
}

/// The angle (rad) turning the (N, 2) points `est` best onto `ref`, both as given (centred
/// by the caller).
#[pyfunction]
fn metrics_yaw_fit(
    est: PyReadonlyArray2<'_, f64>,
    r#ref: PyReadonlyArray2<'_, f64>,
) -> PyResult<f64> {
    let (e, r) = (rows_view::<2>("est", &est)?, rows_view::<2>("ref", &r#ref)?);
    same_len(("est", e.len()), ("ref", r.len()))?;
    Ok(align::yaw_fit(&e, &r, [0.0; 2], [0.0; 2]))
}

/// ATE statistics `((rmse, mean, median, max) 3-D, (…) horizontal)`, m.
#[pyfunction]
fn metrics_ate(
    est: PyReadonlyArray2<'_, f64>,
    r#ref: PyReadonlyArray2<'_, f64>,
) -> PyResult<(Stats4, Stats4)> {
    let (e, r) = pair::<3>(&est, &r#ref)?;
    let (a, h) = error::ate(&e, &r).ok_or_else(|| PyValueError::new_err("ate: no points"))?;
    Ok((stats4(a), stats4(h)))
}

/// RPE statistics and the number of pairs, or None when no pair is `delta` apart; `unit`
/// "s" (pairs by `t`) or "m" (by the reference's path length).
#[pyfunction]
fn metrics_rpe(
    t: PyReadonlyArray1<'_, f64>,
    est: PyReadonlyArray2<'_, f64>,
    r#ref: PyReadonlyArray2<'_, f64>,
    delta: f64,
    unit: &str,
) -> PyResult<Option<(Stats4, usize)>> {
    let (e, r) = pair::<3>(&est, &r#ref)?;
    let axis = match unit {
        "s" => {
            let t = slice1(&t);
            same_len(("t", t.len()), ("est", e.len()))?;
            t.into_owned()
        }
        "m" => error::path_distance(&r),
        _ => {
            return Err(PyValueError::new_err(format!(
                "rpe: unit {unit:?} is not 'm' or 's'"
            )))
        }
    };
    Ok(error::rpe(&axis, &e, &r, delta).map(|(s, n)| (stats4(s), n)))
}

/// PyShoe's 2-D ARMSE (m) with the heading taken at `dist_m` m.
#[pyfunction]
fn metrics_pyshoe_armse(
    est: PyReadonlyArray2<'_, f64>,
    r#ref: PyReadonlyArray2<'_, f64>,
    dist_m: f64,
) -> PyResult<f64> {
    let (e, r) = pair::<3>(&est, &r#ref)?;
    error::pyshoe_armse(&e, &r, dist_m).ok_or_else(|| PyValueError::new_err("armse: no points"))
}

/// Horizontal stride lengths `(est, ref)` m between stance midpoints of `zupt`.
#[pyfunction]
fn metrics_stride_lengths<'py>(
    py: Python<'py>,
    pos: PyReadonlyArray2<'py, f64>,
    zupt: PyReadonlyArray1<'py, bool>,
    r#ref: PyReadonlyArray2<'py, f64>,
    min_stride: f64,
) -> PyResult<(Arr1<'py>, Arr1<'py>)> {
    let (p, r) = (
        rows_view::<2>("pos", &pos)?,
        rows_view::<2>("ref_pos", &r#ref)?,
    );
    let z = zupt.as_array().to_vec();
    same_len(("pos", p.len()), ("zupt", z.len()))?;
    same_len(("ref_pos", r.len()), ("zupt", z.len()))?;
    let (e, rf) = error::stride_lengths(&p, &z, &r, min_stride)
        .ok_or_else(|| PyValueError::new_err("stride_lengths: lengths differ"))?;
    Ok((to_py1(py, e), to_py1(py, rf)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(
        m,
        metrics_umeyama,
        metrics_align,
        metrics_yaw_fit,
        metrics_ate,
        metrics_rpe,
        metrics_pyshoe_armse,
        metrics_stride_lengths,
    );
    Ok(())
}
