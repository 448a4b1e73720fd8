//! Trajectory metrics kernels: alignments of an estimated path onto a reference (Umeyama
//! SE(3)/Sim(3), yaw-only, 4-DoF, the PyShoe rule) and error statistics (ATE, RPE per
//! distance and per time, PyShoe's 2-D ARMSE, stride lengths). Positions in m, times in s.
//!
//! The kernels take finite arrays of equal length (the Python layer `strapdown.evaluation`
//! checks them, associates times and raises the errors); they follow that module's numpy
//! formulas term by term so that results agree to rounding.

// Matrix code reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod align;
pub mod error;
pub mod svd;
