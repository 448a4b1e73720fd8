//! strapdown-core: the pure-Rust part of strapdown.
//!
//! Conventions (shared by every module): SI units (s, rad/s, m/s², µT, m); Hamilton
//! quaternions, scalar first `[w, x, y, z]`, rotating sensor-frame vectors into the navigation
//! frame; navigation frame ENU; Euler angles ZYX `(roll, pitch, yaw)`; an accelerometer at rest
//! reads `+g` along the sensor's up axis.

pub mod allan;
pub mod calib;
pub mod euler;
pub mod frames;
pub mod metrics;
pub mod nav;
pub mod orientation;
pub mod pdr;
pub mod quat;
pub mod stream;
pub mod tilt;
