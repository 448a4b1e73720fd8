//! The foot INS stepped one sample at a time from Python (live use): the same
//! `FootIns::step` the batch kernel `foot_ins` runs, with the same per-sample inputs.

use crate::nav::ins_params;
use crate::orientation::vec3;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strapdown_core::nav::{FootIns, InsSample};
use strapdown_core::quat::{Quat, Vec3};

/// The zero-velocity-aided foot INS, stepped per sample. Built from the `foot_ins` kernel's
/// params dict, the start position `pos0` (m, ENU), orientation `q0` `[w, x, y, z]` (sensor →
/// ENU), the gyroscope bias `gyr_bias0` (rad/s, sensor frame) and the magnetometer reference
/// `mag_ref` (µT, sensor frame, seen at `q0`; None: no heading reference).
#[pyclass(name = "FootIns", module = "strapdown._core")]
pub(crate) struct PyFootIns {
    inner: FootIns,
    last: InsSample,
}

fn finite<const K: usize>(name: &str, v: [f64; K]) -> PyResult<[f64; K]> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} {v:?}: expected {K} finite numbers"
        )))
    }
}

#[pymethods]
impl PyFootIns {
    #[new]
    #[pyo3(signature = (params, pos0=[0.0; 3], q0=[1.0, 0.0, 0.0, 0.0], gyr_bias0=None,
                        mag_ref=None))]
    fn new(
        params: &Bound<'_, PyDict>,
        pos0: Vec3,
        q0: Quat,
        gyr_bias0: Option<Vec3>,
        mag_ref: Option<Vec3>,
    ) -> PyResult<Self> {
        let p = ins_params(params)?;
        let pos0 = finite("pos0", pos0)?;
        let q0 = finite("q0", q0)?;
        if q0.iter().map(|x| x * x).sum::<f64>() == 0.0 {
            return Err(PyValueError::new_err("q0 is the zero quaternion"));
        }
        let mut inner = FootIns::new(p, pos0, q0);
        if let Some(bg) = gyr_bias0 {
            inner.set_gyr_bias(finite("gyr_bias0", bg)?);
        }
        if let Some(m) = mag_ref {
            inner.set_mag_reference(&m);
        }
        let last = inner.sample(0);
        Ok(PyFootIns { inner, last })
    }

    /// One sample: `gyr` rad/s, `acc` m/s² (sensor frame), `dt` s since the previous sample
    /// (0 for the first, as the batch does), `zupt_sigma` m/s for a zero-velocity update (and
    /// ZARU, when the params enable it; None or NaN: none), `mag` µT for the heading aid. The
    /// heading and level aids fire inside the step once a stance has lasted
    /// `heading_settle_s`, as in the batch. Returns `(pos, vel, quat_wxyz, flags)` after the
    /// step (m ENU, m/s, sensor → ENU, `INS_FLAG_*` bits). Non-finite `gyr`/`acc` are held
    /// (`INS_FLAG_HELD`), not refused, like the batch.
    #[pyo3(signature = (gyr, acc, dt, zupt_sigma=None, mag=None))]
    fn step(
        &mut self,
        gyr: &Bound<'_, PyAny>,
        acc: &Bound<'_, PyAny>,
        dt: f64,
        zupt_sigma: Option<f64>,
        mag: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Vec3, Vec3, Quat, u8)> {
        let (g, a) = (vec3("gyr", gyr)?, vec3("acc", acc)?);
        let m = mag.map(|m| vec3("mag", m)).transpose()?;
        let flags = self
            .inner
            .step(&g, &a, m.as_ref(), dt, zupt_sigma.unwrap_or(f64::NAN));
        self.last = self.inner.sample(flags);
        let s = &self.last;
        Ok((s.pos, s.vel, s.quat, s.flags))
    }

    /// Position, m ENU.
    #[getter]
    fn pos(&self) -> Vec3 {
        self.last.pos
    }

    /// Velocity, m/s ENU.
    #[getter]
    fn vel(&self) -> Vec3 {
        self.last.vel
    }

    /// Orientation `[w, x, y, z]`, sensor → ENU.
    #[getter]
    fn quat_wxyz(&self) -> Quat {
        self.last.quat
    }

    /// Accelerometer bias estimate, m/s², sensor frame.
    #[getter]
    fn acc_bias(&self) -> Vec3 {
        self.last.acc_bias
    }

    /// Gyroscope bias estimate, rad/s, sensor frame.
    #[getter]
    fn gyr_bias(&self) -> Vec3 {
        self.last.gyr_bias
    }

    /// 1-σ of position, m (east, north, up), from the covariance.
    #[getter]
    fn pos_std(&self) -> Vec3 {
        self.last.pos_std
    }

    /// 1-σ of yaw, rad.
    #[getter]
    fn yaw_std(&self) -> f64 {
        self.last.yaw_std
    }

    /// `INS_FLAG_*` bits of the last step (0 before the first).
    #[getter]
    fn flags(&self) -> u8 {
        self.last.flags
    }

    /// Yaw of the orientation, rad (ZYX, from east towards north).
    #[getter]
    fn yaw(&self) -> f64 {
        self.inner.yaw()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFootIns>()
}
