//! Thin PyO3 binding of strapdown-core, built as `strapdown._core`.
//!
//! Every function takes C-contiguous float64 numpy arrays (the Python layer makes them so),
//! checks shapes, calls the core and hands back new arrays. No algorithm lives here.

use pyo3::prelude::*;

mod arrays;
mod calib;
mod foot_live;
mod imu;
mod mekf;
mod metrics;
mod module;
mod nav;
mod orientation;
mod params;
mod pdr;
mod rotations;
mod stream;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    rotations::register(m)?;
    calib::register(m)?;
    orientation::register(m)?;
    nav::register(m)?;
    foot_live::register(m)?;
    pdr::register(m)?;
    stream::register(m)?;
    metrics::register(m)?;
    Ok(())
}
