//! Orientation estimators: the stepping class `OrientationFilter` and the batch functions.
//!
//! Parameters arrive as a dict of SI values (rad, rad/s, s) built by `strapdown.orientation` from
//! its settings dataclasses, read by `crate::params`.

use crate::arrays::{new_rows, opt_rows_view, rows_view, same_len};
use crate::imu::{batch_err, ImuArgs};
use crate::module::add_functions;
use crate::params::read;
use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strapdown_core::orientation::{
    Complementary, ComplementaryParams, Filter, Hybrid, HybridParams, Madgwick, MadgwickParams,
    Mahony, MahonyParams, Mekf, OrientationFilter, SeedKf, SeedKfParams, Tilt,
};
use strapdown_core::quat::{Quat, Vec3};
use strapdown_core::tilt;

fn build(method: &str, params: &Bound<'_, PyDict>) -> PyResult<Filter> {
    Ok(match method {
        "tilt" => {
            read(method, params, |_| ())?;
            Filter::Tilt(Tilt::default())
        }
        "seed-kf" => Filter::SeedKf(SeedKf::new(read(method, params, |p| SeedKfParams {
            gyro_noise_rad_s_rthz: p.num("gyro_noise_rad_s_rthz", false),
            acc_noise_rad: p.num("acc_noise_rad", true),
            mag_noise_rad: p.num("mag_noise_rad", true),
            init: p.init(),
        })?)),
        "complementary" => Filter::Complementary(Complementary::new(read(method, params, |p| {
            ComplementaryParams {
                tau_acc_s: p.num("tau_acc_s", true),
                tau_mag_s: p.num("tau_mag_s", true),
                init: p.init(),
            }
        })?)),
        "madgwick" => Filter::Madgwick(Madgwick::new(read(method, params, |p| MadgwickParams {
            beta: p.num("beta", false),
            init: p.init(),
        })?)),
        "mahony" => Filter::Mahony(Mahony::new(read(method, params, |p| MahonyParams {
            kp: p.num("kp", false),
            ki: p.num("ki", false),
            init: p.init(),
        })?)),
        "hybrid" => Filter::Hybrid(Hybrid::new(read(method, params, |p| HybridParams {
            tau_acc_s: p.num("tau_acc_s", true),
            tau_mag_s: p.num("tau_mag_s", true),
            acc_dev_low: p.num("acc_dev_low", false),
            acc_dev_high: p.num("acc_dev_high", true),
            gravity: p.num("gravity", true),
            acc_lp_tau_s: p.num("acc_lp_tau_s", false),
            residual_noise: p.num("residual_noise", true),
            mag_residual_noise: p.num("mag_residual_noise", true),
            bias_rw: p.num("bias_rw", false),
            bias_init: p.num("bias_init", false),
            bias_clip: p.num("bias_clip", true),
            bias_gate: p.num("bias_gate", false),
            rest_tau_s: p.num("rest_tau_s", true),
            rest_min_s: p.num("rest_min_s", false),
            rest_gyr: p.num("rest_gyr", true),
            rest_acc: p.num("rest_acc", true),
            rest_bias_noise: p.num("rest_bias_noise", false),
            mag_ref_tau_s: p.num("mag_ref_tau_s", true),
            mag_norm_rel: p.num("mag_norm_rel", false),
            mag_dip: p.num("mag_dip", true),
            mag_new_s: p.num("mag_new_s", true),
            mag_new_min_gyr: p.num("mag_new_min_gyr", false),
            mag_max_reject_s: p.num("mag_max_reject_s", true),
            mag_reject_factor: p.num("mag_reject_factor", true),
            init: p.init(),
        })?)),
        "mekf" => Filter::Mekf(Box::new(Mekf::new(crate::mekf::params(params)?))),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown orientation method {other:?}; expected 'tilt', 'seed-kf', \
                 'complementary', 'hybrid', 'madgwick', 'mahony' or 'mekf'"
            )))
        }
    })
}

/// A sensor → ENU orientation filter stepped one sample at a time (the same step the batch
/// uses). `update(gyr, acc, mag, dt)` takes rad/s, m/s², µT (or None for 6-D) and s, and returns
/// `[w, x, y, z]` or None while not yet initialised.
#[pyclass(name = "OrientationFilter", module = "strapdown._core")]
pub(crate) struct PyFilter {
    pub(crate) inner: Filter,
    method: String,
}

pub(crate) fn vec3(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec3> {
    v.extract::<[f64; 3]>()
        .map_err(|_| PyValueError::new_err(format!("{name}: expected 3 numbers, got {v}")))
}

#[pymethods]
impl PyFilter {
    #[new]
    fn new(method: &str, params: &Bound<'_, PyDict>) -> PyResult<Self> {
        Ok(PyFilter {
            inner: build(method, params)?,
            method: method.to_owned(),
        })
    }

    #[pyo3(signature = (gyr, acc, mag, dt))]
    fn update(
        &mut self,
        gyr: &Bound<'_, PyAny>,
        acc: &Bound<'_, PyAny>,
        mag: Option<&Bound<'_, PyAny>>,
        dt: f64,
    ) -> PyResult<Option<Quat>> {
        let (g, a) = (vec3("gyr", gyr)?, vec3("acc", acc)?);
        let m = mag.map(|m| vec3("mag", m)).transpose()?;
        Ok(self.inner.update(&g, &a, m.as_ref(), dt))
    }

    /// Runs the filter on over whole arrays from its current state (see `orientation_batch`).
    #[pyo3(signature = (gyr, acc, mag=None, rate=None, t=None, dt=None))]
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        gyr: PyReadonlyArray2<'py, f64>,
        acc: PyReadonlyArray2<'py, f64>,
        mag: Option<PyReadonlyArray2<'py, f64>>,
        rate: Option<f64>,
        t: Option<PyReadonlyArray1<'py, f64>>,
        dt: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, usize)> {
        let args = ImuArgs {
            gyr,
            acc,
            mag,
            rate,
            t,
            dt,
        };
        let v = args.view()?;
        let (arr, out) = new_rows::<4>(py, v.gyr.len());
        let filter = &mut self.inner;
        let nan = py
            .detach(|| filter.run_batch(&v.gyr, &v.acc, v.mag(), v.timing(), out))
            .map_err(batch_err)?;
        Ok((arr, nan))
    }

    /// mekf only: like `run`, with every output `(quat, bias, sigma, flags, n_nan)` (see
    /// `mekf_batch`).
    #[pyo3(signature = (gyr, acc, mag=None, rate=None, t=None, dt=None))]
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn run_full<'py>(
        &mut self,
        py: Python<'py>,
        gyr: PyReadonlyArray2<'py, f64>,
        acc: PyReadonlyArray2<'py, f64>,
        mag: Option<PyReadonlyArray2<'py, f64>>,
        rate: Option<f64>,
        t: Option<PyReadonlyArray1<'py, f64>>,
        dt: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, numpy::PyArray1<u8>>,
        usize,
    )> {
        let args = ImuArgs {
            gyr,
            acc,
            mag,
            rate,
            t,
            dt,
        };
        match &mut self.inner {
            Filter::Mekf(f) => crate::mekf::run_filter(py, f, &args),
            _ => Err(PyTypeError::new_err(format!(
                "run_full is for method 'mekf', not {:?}",
                self.method
            ))),
        }
    }

    /// mekf only: 1σ attitude uncertainty about east, north, up (rad), None otherwise.
    #[getter]
    fn sigma(&self) -> Option<Vec3> {
        match &self.inner {
            Filter::Mekf(f) if f.quat().is_some() => Some(f.sigma()),
            _ => None,
        }
    }

    /// mekf only: gyro scale-factor error estimate per sensor axis (relative), None otherwise.
    #[getter]
    fn gyro_scale(&self) -> Option<Vec3> {
        match &self.inner {
            Filter::Mekf(f) => Some(f.gyro_scale()),
            _ => None,
        }
    }

    /// mekf only: flags of the last sample (1 rest, 2 magnetic disturbance, 4 skipped input).
    #[getter]
    fn flags(&self) -> Option<u8> {
        match &self.inner {
            Filter::Mekf(f) => Some(f.flags()),
            _ => None,
        }
    }

    /// Current `[w, x, y, z]`, or None before initialisation.
    #[getter]
    fn quat(&self) -> Option<Quat> {
        self.inner.quat()
    }

    #[getter]
    fn method(&self) -> &str {
        &self.method
    }

    /// The gyroscope-bias estimate in rad/s of Mahony, hybrid and mekf (None for other methods).
    #[getter]
    fn gyro_bias(&self) -> Option<Vec3> {
        match &self.inner {
            Filter::Mahony(f) => Some(f.gyro_bias()),
            Filter::Hybrid(f) => Some(f.gyro_bias()),
            Filter::Mekf(f) => Some(f.gyro_bias()),
            _ => None,
        }
    }

    /// The seed KF's `(roll, pitch, yaw)` state in rad (None for other methods or before init).
    #[getter]
    fn angles_rpy(&self) -> Option<[f64; 3]> {
        match &self.inner {
            Filter::SeedKf(f) => f.angles(),
            _ => None,
        }
    }

    fn __repr__(&self) -> String {
        format!("OrientationFilter({:?})", self.method)
    }
}

/// Eq 3.33 roll, pitch, yaw (rad) per sample; NaN rows where a sample is unusable. Returns
/// `(angles (N,3), number of NaN rows)`.
#[pyfunction]
#[pyo3(signature = (acc, mag=None))]
fn tilt_angles<'py>(
    py: Python<'py>,
    acc: PyReadonlyArray2<'py, f64>,
    mag: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, usize)> {
    let a = rows_view::<3>("acc", &acc)?;
    let m = opt_rows_view::<3>("mag", &mag)?;
    if let Some(m) = &m {
        same_len(("acc", a.len()), ("mag", m.len()))?;
    }
    let (arr, out) = new_rows::<3>(py, a.len());
    let nan = tilt::tilt_angles_batch(&a, m.as_deref(), out);
    Ok((arr, nan))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFilter>()?;
    crate::mekf::register(m)?;
    add_functions!(m, tilt_angles);
    Ok(())
}
