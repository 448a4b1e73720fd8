//! The filter's settings ([`MekfParams`], SI units) and their defaults.

use crate::orientation::common::Init;

/// Settings in SI units (rad, rad/s, s, m/s², relative). See the Python `MekfSettings` for the
/// documented defaults in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MekfParams {
    /// Gyro white-noise density (angle random walk), rad/s/√Hz.
    pub gyro_noise: f64,
    /// Gyro scale/misalignment uncertainty as a noise density on `|ω|`, 1/√Hz: the attitude
    /// process noise is `(gyro_noise² + (gyro_scale_noise·|ω|)²)·dt`.
    pub gyro_scale_noise: f64,
    /// Gyro-bias random walk, rad/s/√s.
    pub bias_rw: f64,
    /// Initial gyro-bias 1σ, rad/s.
    pub bias_init: f64,
    /// Largest bias magnitude believed, rad/s (the estimate is clipped per axis).
    pub bias_clip: f64,
    /// Initial 1σ of the per-axis gyro scale-factor error, relative (the sensitivity
    /// tolerance left by the sensor's calibration).
    pub scale_init: f64,
    /// Random walk of the scale-factor error (temperature drift), 1/√s.
    pub scale_rw: f64,
    /// Largest scale-factor error believed per axis, relative (the estimate is clipped).
    pub scale_clip: f64,
    /// Acceleration level (as for `acc_motion`), m/s², above which the scale factor is a
    /// consider state: the inclination error left by sustained accelerations (centripetal,
    /// growing with the rotation rate) would otherwise be read as a scale error.
    pub scale_acc_max: f64,
    /// Rotation rate (RMS over `tau_acc`), rad/s, above which the bias is a consider state
    /// (Schmidt update: kept with its covariance, not corrected): at such rates a gyro
    /// scale-factor error of about 1 % alone (0.5 °/s at 50 °/s) exceeds the bias prior, and
    /// inclination errors would be absorbed into the bias.
    pub bias_freeze_gyr: f64,
    /// Low-pass time constant of the navigation-frame accelerometer, s.
    pub tau_acc: f64,
    /// 1σ inclination error of one low-passed accelerometer window of `tau_acc` at rest, rad.
    pub acc_noise: f64,
    /// Acceleration level (m/s², RMS of `|a_nav − g·up|` weighted by the squared low-pass
    /// kernel) at which the inclination noise has doubled in σ; it grows linearly beyond.
    pub acc_motion: f64,
    /// Correlation time of the magnetometer heading error, s (one independent heading
    /// observation per `tau_mag`).
    pub tau_mag: f64,
    /// 1σ heading error of one magnetometer observation, rad.
    pub mag_noise: f64,
    /// Rest detector: low-pass time constant (s), minimum duration (s), gyro threshold (rad/s),
    /// accelerometer threshold (m/s²) on the deviation from the low-passed signals.
    pub rest_tau: f64,
    pub rest_min: f64,
    pub rest_gyr: f64,
    pub rest_acc: f64,
    /// 1σ of one rest bias observation of length `rest_tau`, rad/s.
    pub rest_bias_noise: f64,
    /// Reference-field low-pass time constant, s.
    pub mag_ref_tau: f64,
    /// Disturbance thresholds: relative norm deviation and dip deviation (rad).
    pub mag_norm_th: f64,
    pub mag_dip_th: f64,
    /// A new field is accepted after it was steady this long (s) while rotating faster than
    /// `mag_new_min_gyr` (rad/s); `mag_new_first` (s) before the first reference is confirmed.
    pub mag_new_time: f64,
    pub mag_new_first: f64,
    pub mag_new_min_gyr: f64,
    /// After this long (s) of continuous rejection the magnetometer is used again with its
    /// noise σ multiplied by `mag_reject_factor`.
    pub mag_max_reject: f64,
    pub mag_reject_factor: f64,
    /// Covariance and measurement updates run once per this much accumulated time, s (0: every
    /// sample); the orientation itself follows every sample.
    pub update_interval: f64,
    pub init: Init,
}

impl Default for MekfParams {
    fn default() -> Self {
        let d = std::f64::consts::PI / 180.0;
        MekfParams {
            gyro_noise: 0.05 * d,
            gyro_scale_noise: 0.01,
            bias_rw: 0.005 * d,
            bias_init: 0.2 * d,
            bias_clip: 2.0 * d,
            scale_init: 0.005,
            scale_rw: 1e-5,
            scale_clip: 0.05,
            scale_acc_max: 2.0,
            bias_freeze_gyr: 50.0 * d,
            tau_acc: 3.0,
            acc_noise: 0.15 * d,
            acc_motion: 10.0,
            tau_mag: 9.0,
            mag_noise: 6.0 * d,
            rest_tau: 0.5,
            rest_min: 1.5,
            rest_gyr: 2.0 * d,
            rest_acc: 0.5,
            rest_bias_noise: 0.03 * d,
            mag_ref_tau: 20.0,
            mag_norm_th: 0.1,
            mag_dip_th: 10.0 * d,
            mag_new_time: 20.0,
            mag_new_first: 5.0,
            mag_new_min_gyr: 20.0 * d,
            mag_max_reject: 60.0,
            mag_reject_factor: 2.0,
            update_interval: 0.015,
            init: Init::AccMag,
        }
    }
}
