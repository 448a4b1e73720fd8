//! Multiplicative (error-state) extended Kalman filter on the unit quaternion with gyroscope-bias
//! and gyroscope scale-factor states: strapdown's main orientation estimator, 6-D and 9-D
//! (`docs/orientation_filter.md`).
//!
//! Nominal state: `q` (sensor → ENU), the gyro bias `b` (rad/s, sensor frame) and the per-axis
//! scale-factor error `s`; the rate is `ω = (1 + s) ⊙ (g − b)`. Error state `x = [δθ, δs, δb]`
//! with `q_true = exp(δθ) ⊗ q` (δθ in the navigation frame), `s_true = s + δs`,
//! `b_true = b + δb`; covariance `P` (9×9). Prediction integrates `ω`; the error dynamics are
//! `δθ̇ = R(q) diag(g − b) δs − R(q) δb + w_θ`, `δṡ = w_s`, `δḃ = w_b`.
//!
//! Measurements, each applied as a linear update of `x` and then folded into `q`, `s`, `b`:
//! - inclination from the accelerometer after a first-order low-pass *in the navigation frame*
//!   (so linear accelerations, which integrate to a bounded velocity, average out), with a
//!   measurement noise that grows with the recent acceleration level;
//! - heading only (1-D) from the magnetometer, gated by its norm and dip against a tracked
//!   reference field, with a new-field acceptance logic for disturbances that last, and a
//!   noise that grows with the field's deviation from the reference and with the inclination
//!   uncertainty (which moves the levelled field's heading by about tan(dip) times as much);
//! - the gyroscope bias directly, during detected rest.
//!
//! The scale factor is a consider state for the inclination updates unless the sensor's own
//! tilting rotation over the last window could make its prior error visible (observability
//! gate): turns about the vertical show only scale differences, which centripetal accelerations
//! imitate.

// Index loops over the fixed 3×3 / 6×6 blocks read like the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use super::common::{sane_dt, GyroHold, Init, OrientationFilter};
use crate::quat::{cross, from_rotvec, mul, normalize, to_matrix, Mat3, Quat, Vec3};

/// Standard gravity, m/s², for the acceleration-level measure only (directions are what count).
const G: f64 = 9.81;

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

/// Per-sample flags (bits of [`MekfOutput::flags`]).
pub mod flags {
    /// Rest detected; the bias was observed directly.
    pub const REST: u8 = 1;
    /// Magnetometer rejected as disturbed (or unusable in a 9-D run).
    pub const MAG_DISTURBED: u8 = 2;
    /// A non-finite input was skipped or held at this sample.
    pub const SKIPPED: u8 = 4;
}

/// Tracked magnetic reference and the disturbance logic's state.
#[derive(Clone, Copy, Debug, Default)]
struct MagState {
    ref_norm: f64,
    /// Sine of the dip (the comparison is done on sines, scaled by the cosine, to avoid asin).
    ref_dip: f64,
    have_ref: bool,
    confirmed: bool,
    undisturbed_time: f64,
    cand_norm: f64,
    cand_dip: f64,
    cand_time: f64,
    have_cand: bool,
    reject_time: f64,
}

/// The error-state filter. `update` is one sample; batches go through
/// [`super::common::run_batch`] (or [`Mekf::run_full`] for the extra outputs).
#[derive(Clone, Debug)]
pub struct Mekf {
    pub params: MekfParams,
    q: Option<Quat>,
    bias: Vec3,
    /// Gyro scale-factor error per axis: the rate is `(1 + scale) ⊙ (gyr − bias)`.
    scale: Vec3,
    /// Error-state covariance over `[δθ, δs, δb]` (indices [`TH`], [`SC`], [`BI`]).
    p: [[f64; N]; N],
    /// `Σ (gyr − bias) dt` over the samples since the last covariance update, rad.
    pending_udt: Vec3,
    /// Rate of change of `acc_lp` (the Butterworth filter's second state), m/s³.
    acc_lp1: Vec3,
    acc_lp: Vec3,
    /// Squared acceleration level |a_nav − g·up|², (m/s²)², weighted over time by the square
    /// of `acc_lp`'s impulse response ([`LevelLp`], stepped with the measurement updates), that
    /// filter's state, and `Σ |a_nav − g·up|² dt`, `Σ dt` over the accelerometer samples since
    /// the last update.
    acc_level2: f64,
    acc_level_lp: LevelLp,
    pending_dyn2dt: f64,
    pending_acc_dt: f64,
    /// Squared rotation rate low-passed over `tau_acc`, (rad/s)².
    rate2_lp: f64,
    /// The sensor's tilting rotation over the last `tau_acc`: the horizontal (east, north) part
    /// of its navigation-frame rotation vector, leaky-integrated with time constant `tau_acc`,
    /// rad (the scale-factor observability gate).
    tilt_rot: [f64; 2],
    /// Time since an inclination innovation was inconsistent with the covariance, s.
    since_inconsistent: f64,
    n_acc: f64,
    acc_time: f64,
    gyr_rest_lp: Vec3,
    acc_rest_lp: Vec3,
    /// Samples the rest low-passes have seen (they start as running means).
    rest_n: f64,
    rest_time: f64,
    /// The current quiet stretch (gyro and accelerometer near their low-passed values): its
    /// duration, s, and the low-passed specific force at its start (sensor frame; its
    /// direction is the gravity direction then).
    quiet_time: f64,
    quiet_up0: Vec3,
    /// The bias estimate when the quiet stretch began (rad/s).
    quiet_b0: Vec3,
    /// The low-passed rate when the accelerometer proved the stretch still (rad/s), while that
    /// proof holds.
    still_gl: Option<Vec3>,
    /// The magnetometer low-passed like `acc_rest_lp` (sensor frame, µT; `None` before the
    /// first finite field), its value at the quiet stretch's start, whether the field was
    /// present and not rejected throughout the stretch, and whether the held proof came from
    /// it (the heading part of the stillness proof, 9-D only).
    mag_rest_lp: Option<Vec3>,
    quiet_m0: Vec3,
    quiet_mag_ok: bool,
    still_by_mag: bool,
    mag: MagState,
    gyro: GyroHold,
    flags: u8,
    pending_dt: f64,
    pending_w2dt: f64,
    coef_dt: f64,
    coef: [f64; 4],
    /// [`LevelLp`] coefficients and the update interval they were made for, s.
    level_coef: LevelCoef,
    level_coef_t: f64,
    inv_acc_motion: f64,
    sigma: Vec3,
    mag_rejected: bool,
}

/// The angle (rad) between the parts of `m0` and `m1` perpendicular to `u0` and `u1` (unit up
/// directions, sensor frame): the field's heading change about gravity. `None` when either
/// field is (nearly) vertical or not finite.
fn horizontal_angle(m0: &Vec3, u0: &Vec3, m1: &Vec3, u1: &Vec3) -> Option<f64> {
    let h = |m: &Vec3, u: &Vec3| {
        let d = m[0] * u[0] + m[1] * u[1] + m[2] * u[2];
        [m[0] - d * u[0], m[1] - d * u[1], m[2] - d * u[2]]
    };
    let (h0, h1) = (h(m0, u0), h(m1, u1));
    let (n0, n1) = (crate::quat::norm3(&h0), crate::quat::norm3(&h1));
    let scale = crate::quat::norm3(m0).max(crate::quat::norm3(m1));
    if !(n0 > 1e-3 * scale && n1 > 1e-3 * scale) {
        return None;
    }
    let c = crate::quat::norm3(&crate::quat::cross(&h0, &h1));
    let d = h0[0] * h1[0] + h0[1] * h1[1] + h0[2] * h1[2];
    Some(c.atan2(d))
}

/// Error-state layout: attitude, gyro scale factor, gyro bias (the parameters last, the bias
/// after the scale so that "hold the bias" and "hold both" are prefixes `0..BI`, `0..SC`).
const TH: usize = 0;
const SC: usize = 3;
const BI: usize = 6;
const N: usize = 9;
/// Bits of the `hold` argument of [`Mekf::scalar_update`].
const HOLD_SCALE: u8 = 1;
const HOLD_BIAS: u8 = 2;

fn diag(v: [f64; N]) -> [[f64; N]; N] {
    let mut p = [[0.0; N]; N];
    for i in 0..N {
        p[i][i] = v[i];
    }
    p
}

#[inline]
fn finite3(v: &Vec3) -> bool {
    v[0].is_finite() && v[1].is_finite() && v[2].is_finite()
}

#[inline]
fn rot(r: &Mat3, v: &Vec3) -> Vec3 {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// `exp(r/2)` as a quaternion: a short series for the small rotations of one sample (no
/// trigonometry; error below 1e-12 for |r| < 0.05 rad), exact otherwise.
#[inline]
fn small_rotvec(r: &Vec3) -> Quat {
    let th2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    if th2 < 0.0025 {
        let c = 1.0 - th2 / 8.0 + th2 * th2 / 384.0;
        let k = 0.5 - th2 / 48.0 + th2 * th2 / 3840.0;
        [c, k * r[0], k * r[1], k * r[2]]
    } else {
        from_rotvec(r)
    }
}

/// `q ⊗ exp(ω dt / 2)`, renormalised by one Newton step (`q·(3 − |q|²)/2`): the product of
/// two unit quaternions is off unit length only by rounding, which the step removes without a
/// square root.
#[inline]
fn integrate_fast(q: &Quat, w: &Vec3, dt: f64) -> Quat {
    let dq = small_rotvec(&[w[0] * dt, w[1] * dt, w[2] * dt]);
    renormalize(&mul(q, &dq))
}

/// Unit length by one Newton step (`p·(3 − |p|²)/2`) when `p` is off only by rounding (the
/// product of unit quaternions): no square root or division on the per-sample path.
#[inline]
fn renormalize(p: &Quat) -> Quat {
    let n2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3];
    if (n2 - 1.0).abs() < 1e-6 {
        let k = 0.5 * (3.0 - n2);
        [p[0] * k, p[1] * k, p[2] * k, p[3] * k]
    } else {
        normalize(p)
    }
}

/// `atan2(y, x)`, with a series for the usual small angle (|y| < 0.1 x).
#[inline]
fn atan2_small(y: f64, x: f64) -> f64 {
    if x > 0.0 && y.abs() < 0.1 * x {
        let u = y / x;
        let u2 = u * u;
        u * (1.0 - u2 * (1.0 / 3.0 - u2 * (1.0 / 5.0 - u2 * (1.0 / 7.0 - u2 / 9.0))))
    } else {
        y.atan2(x)
    }
}

/// Signed angle difference wrapped to (−π, π].
#[inline]
fn wrap(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    if a > pi {
        a - 2.0 * pi
    } else if a <= -pi {
        a + 2.0 * pi
    } else {
        a
    }
}

/// Discretised coefficients of [`LevelLp`] for one sample interval (exact for an input held
/// over the interval).
#[derive(Clone, Copy, Debug, Default)]
struct LevelCoef {
    /// Real pole: decay and input gain.
    a: f64,
    ga: f64,
    /// Complex pole: decay·(cos, sin) and input gain (real, imaginary).
    c: f64,
    s: f64,
    gr: f64,
    gi: f64,
    /// Output scale 2/τ_l.
    out: f64,
}

impl LevelCoef {
    fn new(tau_acc: f64, dt: f64) -> Self {
        let tl = 0.5 * tau_acc;
        let a = (-dt / tl).exp();
        // Pole p = (−1 + i)/τ_l; gain of a held input over dt is (e^{p dt} − 1)/p.
        let (c, s) = ((dt / tl).cos() * a, (dt / tl).sin() * a);
        let (ur, ui) = (c - 1.0, s);
        // 1/p = τ_l (−1 − i)/2.
        let (pr, pi) = (-0.5 * tl, -0.5 * tl);
        LevelCoef {
            a,
            ga: (1.0 - a) * tl,
            c,
            s,
            gr: ur * pr - ui * pi,
            gi: ur * pi + ui * pr,
            out: 2.0 / tl,
        }
    }
}

/// Low-pass whose impulse response is the *square* of the Butterworth's (`acc_lp`,
/// `h(s) = (2/τ) e^{−s/τ} sin(s/τ)`), normalised to unit gain:
/// `k(s) = (8/τ) e^{−2s/τ} sin²(s/τ) = (2/τ_l) e^{−s/τ_l} (1 − cos(s/τ_l))`, `τ_l = τ/2`.
/// The low-passed accelerometer is `Σ w_k a_k` with `w_k = h(t − t_k) dt`, so uncorrelated
/// accelerations enter its variance as `Σ w_k² |a_k|²`: weights `h²`, not `h`. As the sum of
/// a real and a complex first-order stage (three states) it costs a few products per sample.
#[derive(Clone, Copy, Debug, Default)]
struct LevelLp {
    /// `∫ e^{−s/τ_l} x ds` and `∫ e^{(−1+i) s/τ_l} x ds` (real, imaginary).
    st: [f64; 3],
}

impl LevelLp {
    /// The state of an input held at `x` forever (output `x`); `tl` = τ_l, s.
    #[inline]
    fn hold(&mut self, x: f64, tl: f64) {
        let h = 0.5 * x * tl;
        self.st = [x * tl, h, h];
    }

    #[inline]
    fn step(&mut self, x: f64, k: &LevelCoef) -> f64 {
        let [a, br, bi] = self.st;
        self.st = [
            a * k.a + x * k.ga,
            br * k.c - bi * k.s + x * k.gr,
            br * k.s + bi * k.c + x * k.gi,
        ];
        (k.out * (self.st[0] - self.st[1])).max(0.0)
    }
}

impl Mekf {
    pub fn new(params: MekfParams) -> Self {
        Mekf {
            params,
            q: None,
            bias: [0.0; 3],
            scale: [0.0; 3],
            p: [[0.0; N]; N],
            pending_udt: [0.0; 3],
            acc_lp1: [0.0; 3],
            acc_lp: [0.0; 3],
            acc_level2: 0.0,
            acc_level_lp: LevelLp::default(),
            pending_dyn2dt: 0.0,
            pending_acc_dt: 0.0,
            rate2_lp: 0.0,
            tilt_rot: [0.0; 2],
            since_inconsistent: f64::INFINITY,
            n_acc: 0.0,
            acc_time: 0.0,
            gyr_rest_lp: [0.0; 3],
            acc_rest_lp: [0.0; 3],
            rest_n: 0.0,
            rest_time: 0.0,
            quiet_time: 0.0,
            quiet_up0: [0.0; 3],
            quiet_b0: [0.0; 3],
            still_gl: None,
            mag_rest_lp: None,
            quiet_m0: [0.0; 3],
            quiet_mag_ok: false,
            still_by_mag: false,
            mag: MagState::default(),
            gyro: GyroHold::default(),
            flags: 0,
            pending_dt: 0.0,
            pending_w2dt: 0.0,
            coef_dt: f64::NAN,
            coef: [0.0; 4],
            level_coef: LevelCoef::default(),
            level_coef_t: f64::NAN,
            inv_acc_motion: 1.0 / params.acc_motion,
            sigma: [f64::NAN; 3],
            mag_rejected: false,
        }
    }

    /// Gyroscope-bias estimate, rad/s (sensor frame).
    pub fn gyro_bias(&self) -> Vec3 {
        self.bias
    }

    /// 1σ attitude uncertainty about the navigation axes (east, north, up), rad: the first two
    /// are the inclination uncertainty, the third the heading uncertainty.
    pub fn sigma(&self) -> Vec3 {
        self.sigma
    }

    fn refresh_sigma(&mut self) {
        self.sigma = [
            self.p[0][0].sqrt(),
            self.p[1][1].sqrt(),
            self.p[2][2].sqrt(),
        ];
    }

    /// The attitude block of the covariance (rad², navigation frame).
    pub fn attitude_cov(&self) -> Mat3 {
        let p = &self.p;
        [
            [p[0][0], p[0][1], p[0][2]],
            [p[1][0], p[1][1], p[1][2]],
            [p[2][0], p[2][1], p[2][2]],
        ]
    }

    /// The bias block of the covariance, (rad/s)².
    pub fn bias_cov(&self) -> Mat3 {
        let p = &self.p;
        [
            [p[BI][BI], p[BI][BI + 1], p[BI][BI + 2]],
            [p[BI + 1][BI], p[BI + 1][BI + 1], p[BI + 1][BI + 2]],
            [p[BI + 2][BI], p[BI + 2][BI + 1], p[BI + 2][BI + 2]],
        ]
    }

    /// Gyro scale-factor error estimate per sensor axis, relative.
    pub fn gyro_scale(&self) -> Vec3 {
        self.scale
    }

    /// Flags of the last sample (see [`flags`]).
    pub fn flags(&self) -> u8 {
        self.flags
    }

    /// The state for running the same recording backwards in time (negated gyro): same
    /// orientation and field knowledge, negated bias (and its cross-covariance); the scale
    /// factor multiplies the negated rate alike and is kept.
    pub fn reversed(&self) -> Mekf {
        let mut r = self.clone();
        r.bias = [-self.bias[0], -self.bias[1], -self.bias[2]];
        for i in 0..BI {
            for j in BI..N {
                r.p[i][j] = -self.p[i][j];
                r.p[j][i] = -self.p[j][i];
            }
        }
        // The window's rotation traversed backwards is the negated one.
        r.tilt_rot = [-self.tilt_rot[0], -self.tilt_rot[1]];
        r.gyr_rest_lp = [
            -self.gyr_rest_lp[0],
            -self.gyr_rest_lp[1],
            -self.gyr_rest_lp[2],
        ];
        // A quiet stretch's start lies in the other direction of time: begin a new one.
        r.quiet_time = 0.0;
        r.still_gl = None;
        r.still_by_mag = false;
        r.gyro = GyroHold::default();
        r.flags = 0;
        r
    }

    /// Drops all attitude knowledge (σ 90° about each axis, no correlation with the bias) while
    /// keeping the orientation, the bias with its covariance and the field reference. The
    /// smoother starts each pass like this so that the two passes' attitude estimates come
    /// from disjoint measurements, as the two-filter fusion assumes; only the slowly varying
    /// parameters (bias, reference field) carry over from the other end of the recording.
    pub fn forget_attitude(&mut self) {
        let v = std::f64::consts::FRAC_PI_2 * std::f64::consts::FRAC_PI_2;
        for i in 0..3 {
            for j in 0..N {
                self.p[i][j] = 0.0;
                self.p[j][i] = 0.0;
            }
            self.p[i][i] = v;
        }
        self.refresh_sigma();
    }

    fn start(&mut self, acc: &Vec3, mag: Option<&Vec3>) -> Option<Quat> {
        let use_mag = mag.filter(|m| finite3(m));
        let q = self.params.init.initial(acc, use_mag)?;
        let a = acc;
        let r = to_matrix(&q);
        let an = rot(&r, a);
        let s_tilt = if finite3(a) {
            5f64.to_radians()
        } else {
            30f64.to_radians()
        };
        let s_head = if use_mag.is_some() || matches!(self.params.init, Init::Given(_)) {
            10f64.to_radians()
        } else {
            std::f64::consts::PI
        };
        let b0 = self.params.bias_init * self.params.bias_init;
        let s0 = self.params.scale_init * self.params.scale_init;
        self.p = diag([
            s_tilt * s_tilt,
            s_tilt * s_tilt,
            s_head * s_head,
            s0,
            s0,
            s0,
            b0,
            b0,
            b0,
        ]);
        if finite3(&an) {
            self.acc_lp1 = [0.0; 3];
            self.acc_lp = an;
            self.n_acc = 1.0;
        }
        if let Some(m) = use_mag {
            self.mag_start(&rot(&r, m));
        }
        self.q = Some(q);
        self.refresh_sigma();
        Some(q)
    }

    fn mag_start(&mut self, mn: &Vec3) {
        let n = crate::quat::norm3(mn);
        if n > 0.0 {
            self.mag.ref_norm = n;
            self.mag.ref_dip = (-mn[2] / n).clamp(-1.0, 1.0);
            self.mag.have_ref = true;
        }
    }

    /// Covariance prediction `P ← Φ P Φᵀ + Q` over `t`, `Φ = [[I, G], [0, I]]` with the attitude
    /// row `G = [R diag(ū) t, −R t]` on the parameters (scale, bias), `ū` the mean bias-corrected
    /// rate: exploits the block structure (no 9×9 products).
    #[inline]
    fn predict_cov(&mut self, r: &Mat3, t: f64, u_mean: &Vec3, w2: f64) {
        let p = &mut self.p;
        const M: usize = N - SC;
        let mut g = [[0.0; M]; 3];
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] = r[i][j] * u_mean[j] * t;
                g[i][3 + j] = -r[i][j] * t;
            }
        }
        // With A = P_θθ, B = P_θp, C = P_pp: B' = B + G C, A' = A + G Bᵀ + B' Gᵀ.
        let mut bn = [[0.0; M]; 3];
        let mut bo = [[0.0; M]; 3];
        for i in 0..3 {
            for j in 0..M {
                let mut v = 0.0;
                for k in 0..M {
                    v += g[i][k] * p[SC + k][SC + j];
                }
                bo[i][j] = p[TH + i][SC + j];
                bn[i][j] = bo[i][j] + v;
            }
        }
        let pr = &self.params;
        let qth =
            (pr.gyro_noise * pr.gyro_noise + pr.gyro_scale_noise * pr.gyro_scale_noise * w2) * t;
        let qs = pr.scale_rw * pr.scale_rw * t;
        let qb = pr.bias_rw * pr.bias_rw * t;
        for i in 0..3 {
            for j in i..3 {
                let mut v = p[i][j];
                for k in 0..M {
                    v += g[i][k] * bo[j][k] + bn[i][k] * g[j][k];
                }
                p[i][j] = v;
                p[j][i] = v;
            }
            p[i][i] += qth;
            p[SC + i][SC + i] += qs;
            p[BI + i][BI + i] += qb;
            for j in 0..M {
                p[i][SC + j] = bn[i][j];
                p[SC + j][i] = bn[i][j];
            }
        }
        // Heading is unobservable in 6-D: keep its variance finite and meaningful (≤ π²).
        let cap = std::f64::consts::PI * std::f64::consts::PI;
        if p[2][2] > cap {
            let s = (cap / p[2][2]).sqrt();
            for j in 0..N {
                if j != 2 {
                    p[2][j] *= s;
                    p[j][2] *= s;
                }
            }
            p[2][2] = cap;
        }
    }

    /// Scalar update of component `i` of the error state with residual `r` (already net of the
    /// accumulated correction `dx`) and variance `rv`.
    /// The parameter blocks named in `hold` ([`HOLD_SCALE`], [`HOLD_BIAS`]) are consider states
    /// (Schmidt-Kalman): not corrected, their block keeps its covariance, and the
    /// cross-covariance stays consistent with the suboptimal gain.
    #[inline(always)]
    fn scalar_update(&mut self, dx: &mut [f64; N], i: usize, r: f64, rv: f64, hold: u8) {
        let p = &mut self.p;
        let inv_s = 1.0 / (p[i][i] + rv);
        let mut k = [0.0; N];
        let row = p[i];
        let innov = r - dx[i];
        if hold == 0 {
            for j in 0..N {
                k[j] = row[j] * inv_s;
                dx[j] += k[j] * innov;
            }
            // Full rows (contiguous, vectorisable) in a form that is bitwise symmetric:
            // (row_a·row_b)·inv_s is the same product for (a, b) and (b, a).
            for a in 0..N {
                for b in 0..N {
                    p[a][b] -= (row[a] * row[b]) * inv_s;
                }
            }
            return;
        }
        // Held blocks: gain 0, and P − K h P − P hᵀ Kᵀ + K S Kᵀ (h P = row) written as
        // P − k cᵀ − row kᵀ with c = row − k S (0 where corrected, row where held).
        let mut c = [0.0; N];
        for j in 0..N {
            let on = match j {
                SC..BI => hold & HOLD_SCALE == 0,
                BI.. => hold & HOLD_BIAS == 0,
                _ => true,
            };
            if on {
                k[j] = row[j] * inv_s;
                dx[j] += k[j] * innov;
            } else {
                c[j] = row[j];
            }
        }
        // As above, bitwise symmetric: k_a·c_b + k_b·c_a is one sum of the same two products
        // for (a, b) and (b, a), and row·k = k·c + k·k·S summed likewise.
        let s_inn = p[i][i] + rv;
        for a in 0..N {
            for b in 0..N {
                p[a][b] -= (k[a] * c[b] + k[b] * c[a]) + (k[a] * k[b]) * s_inn;
            }
        }
    }

    /// The acceleration level over the update interval `t` (s) just ended. Only the updates read
    /// it, and its kernel is smooth over seconds, so it is stepped once per update with the
    /// interval's mean `|a_nav − g·up|²`: no per-sample work beyond a sum. The weighting: the
    /// inclination measurement averages `acc_lp = Σ w_k a_k`, so uncorrelated accelerations
    /// enter its variance as `Σ w_k² |a_k|²` (weights h², see [`LevelLp`]). During the first
    /// `tau_acc` the level is the running mean of the samples (a low-pass started at 0 would
    /// report a calm start while the sensor is already being shaken).
    #[inline]
    fn level_step(&mut self, t: f64) {
        let tau = self.params.tau_acc;
        if self.acc_time < tau {
            self.acc_level_lp.hold(self.acc_level2, 0.5 * tau);
        } else {
            let x = if self.pending_acc_dt > 0.0 {
                self.pending_dyn2dt / self.pending_acc_dt
            } else {
                self.acc_level2
            };
            // Coefficients once per distinct interval, as for the per-sample low-passes.
            if (t - self.level_coef_t).abs() > 1e-9 * t || self.level_coef_t.is_nan() {
                self.level_coef = LevelCoef::new(tau, t);
                self.level_coef_t = t;
            }
            self.acc_level2 = self.acc_level_lp.step(x, &self.level_coef);
        }
        self.pending_dyn2dt = 0.0;
        self.pending_acc_dt = 0.0;
    }

    /// Rest detection on the deviation of gyro and accelerometer from their low-passed values.
    #[inline]
    fn rest_step(
        &mut self,
        g: &Vec3,
        acc: Option<&Vec3>,
        mag: Option<&Vec3>,
        k: f64,
        dt: f64,
    ) -> bool {
        let (rest_gyr, rest_acc) = (self.params.rest_gyr, self.params.rest_acc);
        let rest_min = self.params.rest_min;
        // Running means first (as the accelerometer window starts): low-passes started at
        // zero would take ~3·rest_tau to forget 1 g (and a large gyro offset), delaying the
        // first rest — often the recording's initial one, where the bias is learnt — by 1.5 s.
        self.rest_n += 1.0;
        let k = k.max(1.0 / self.rest_n);
        let (gl, al) = (&mut self.gyr_rest_lp, &mut self.acc_rest_lp);
        let mut dg = 0.0;
        for i in 0..3 {
            gl[i] += k * (g[i] - gl[i]);
            dg += (g[i] - gl[i]) * (g[i] - gl[i]);
        }
        let da = if let Some(a) = acc {
            let mut s = 0.0;
            for i in 0..3 {
                al[i] += k * (a[i] - al[i]);
                s += (a[i] - al[i]) * (a[i] - al[i]);
            }
            s
        } else {
            f64::INFINITY
        };
        match (mag, &mut self.mag_rest_lp) {
            (Some(m), Some(ml)) => {
                for i in 0..3 {
                    ml[i] += k * (m[i] - ml[i]);
                }
            }
            (Some(m), None) => self.mag_rest_lp = Some(*m),
            (None, _) => self.quiet_mag_ok = false,
        }
        if self.mag_rejected {
            self.quiet_mag_ok = false;
        }
        let quiet = dg < rest_gyr * rest_gyr && da < rest_acc * rest_acc;
        let believable = quiet && self.believable_rest(dt);
        if believable {
            self.rest_time += dt;
        } else {
            self.rest_time = 0.0;
        }
        if !quiet {
            self.quiet_time = 0.0;
            self.still_gl = None;
        }
        believable && self.rest_time >= rest_min
    }

    /// Whether a quiet sample's low-passed rate `gyr_rest_lp` is a bias rather than a slow
    /// steady rotation (called on quiet samples only).
    ///
    /// A rate within 3σ of the bias estimate (plus the low-passed gyro noise floor) is one.
    /// A larger one is still a bias when the accelerometer shows the sensor did not tilt: since
    /// the stretch began (time `T`), a real rotation at `gl − b` would have turned the gravity
    /// direction `u` by `|u × (gl − b)|·T`; if that is well beyond the direction's noise while
    /// the measured direction stayed within it, the sensor is still and `gl` is the bias,
    /// whatever the prior says. The component about gravity is not seen by the accelerometer:
    /// in a proven stillness it is bounded only by `bias_clip` (a rotation exactly about the
    /// vertical at a constant rate while the sensor holds its tilt to the noise is no hand or
    /// vehicle motion). The proof holds for the rest of the stretch while the direction stays
    /// put and `gl` stays where it was proven (a turn starting later changes `gl`), so the
    /// bias updates it triggers do not end it.
    fn believable_rest(&mut self, dt: f64) -> bool {
        let pr = &self.params;
        let (gl, b, p) = (&self.gyr_rest_lp, &self.bias, &self.p);
        let floor = 0.1 * pr.rest_gyr;
        let al = &self.acc_rest_lp;
        let a2 = al[0] * al[0] + al[1] * al[1] + al[2] * al[2];
        if a2.is_nan() || a2 <= 0.0 {
            return false;
        }
        if self.quiet_time == 0.0 {
            self.quiet_up0 = *al; // normalised below, only when the direction is needed
            self.quiet_b0 = self.bias;
            self.quiet_mag_ok = !self.mag_rejected && self.mag_rest_lp.is_some();
            if let Some(ml) = self.mag_rest_lp {
                self.quiet_m0 = ml;
            }
        }
        self.quiet_time += dt;
        if (0..3).any(|i| gl[i].abs() >= pr.bias_clip) {
            return false;
        }
        let prior_ok =
            (0..3).all(|i| (gl[i] - b[i]).abs() < 3.0 * p[BI + i][BI + i].sqrt() + floor);
        // The common case (a bias the prior believes, no stillness proof held) needs no
        // direction: most quiet samples end here.
        if prior_ok && self.still_gl.is_none() {
            return true;
        }
        let an = a2.sqrt();
        let u = [al[0] / an, al[1] / an, al[2] / an];
        let a0 = &self.quiet_up0;
        let n0 = crate::quat::norm3(a0);
        let u0 = [a0[0] / n0, a0[1] / n0, a0[2] / n0];
        // Direction noise: 3σ of the difference of two independent `rest_tau` windows, each
        // `acc_noise·√(tau_acc/rest_tau)` (acc_noise is per `tau_acc` window).
        let tol = 3.0 * std::f64::consts::SQRT_2 * pr.acc_noise * (pr.tau_acc / pr.rest_tau).sqrt();
        let moved2 = (0..3).map(|i| (u[i] - u0[i]) * (u[i] - u0[i])).sum::<f64>();
        let fixed = moved2 < tol * tol;
        // The heading of the field about gravity (9-D, field not rejected during the stretch):
        // the angle between the start's and the current horizontal field directions.
        let heading_moved = match self.mag_rest_lp {
            Some(m) if self.quiet_mag_ok => horizontal_angle(&self.quiet_m0, &u0, &m, &u),
            _ => None,
        };
        // The heading noise of one field observation bounds how far a still sensor's
        // low-passed field wanders (distortions that make up most of it are fixed in the
        // sensor frame while it does not move).
        let tol_m = pr.mag_noise;
        let mag_fixed = heading_moved.is_some_and(|h| h < tol_m);
        if let Some(g0) = self.still_gl {
            if fixed
                && (!self.still_by_mag || mag_fixed)
                && (0..3).all(|i| (gl[i] - g0[i]).abs() < floor)
            {
                return true;
            }
            self.still_gl = None;
            self.still_by_mag = false;
        }
        if prior_ok {
            return true;
        }
        // Against the bias believed when the stretch began: the inclination updates during the
        // stretch already move `b` towards `gl` (they see no tilt either), which would
        // otherwise shrink the predicted turn as fast as the time grows.
        let b0 = &self.quiet_b0;
        let e = [gl[0] - b0[0], gl[1] - b0[1], gl[2] - b0[2]];
        let turn = crate::quat::norm3(&crate::quat::cross(&u, &e)) * self.quiet_time;
        // Twice the tolerance: a real rotation would have moved the direction past it.
        if fixed && self.quiet_time >= pr.rest_tau && turn > 2.0 * tol {
            self.still_gl = Some(*gl);
            return true;
        }
        // About gravity: a real rotation at `e` would have turned the field's heading by
        // `|u·e|·T`.
        let vturn = (u[0] * e[0] + u[1] * e[1] + u[2] * e[2]).abs() * self.quiet_time;
        if fixed && mag_fixed && self.quiet_time >= pr.rest_tau && vturn > 2.0 * tol_m {
            self.still_gl = Some(*gl);
            self.still_by_mag = true;
            return true;
        }
        false
    }

    /// Magnetic disturbance logic; returns the heading-noise variance multiplier to use, or `None`
    /// when the sample is rejected.
    #[inline]
    fn mag_gate(&mut self, mn: &Vec3, rate2: f64, dt: f64) -> Option<f64> {
        let pr = self.params;
        let n = crate::quat::norm3(mn);
        let dip = (-mn[2] / n).clamp(-1.0, 1.0);
        let st = &mut self.mag;
        if !st.have_ref {
            st.ref_norm = n;
            st.ref_dip = dip;
            st.have_ref = true;
        }
        // |Δdip| < th  ⇔  |Δ sin dip| < th·cos dip to first order; the cosine is floored so
        // that a near-vertical reference field still has a usable gate.
        let close = |rn: f64, rd: f64| {
            let c = (1.0 - rd * rd).max(0.0).sqrt().max(0.1);
            (n - rn).abs() < pr.mag_norm_th * rn && (dip - rd).abs() < pr.mag_dip_th * c
        };
        if close(st.ref_norm, st.ref_dip) {
            // A field within the gate may still be distorted: the visible part of the
            // distortion (norm and dip change, relative to |B|) implies a heading error of the
            // same size relative to the horizontal field, |δB|/B_h. Added in quadrature to
            // the heading noise, so slightly distorted fields weigh less (no new setting).
            let c = (1.0 - st.ref_dip * st.ref_dip).max(0.0).sqrt().max(0.1);
            let dev2 = ((n - st.ref_norm) / st.ref_norm).powi(2) + ((dip - st.ref_dip) / c).powi(2);
            let f2 = 1.0 + dev2 / (c * c * pr.mag_noise * pr.mag_noise);
            let k = dt / (pr.mag_ref_tau * f2 + dt);
            st.ref_norm += k * (n - st.ref_norm);
            st.ref_dip += k * (dip - st.ref_dip);
            st.undisturbed_time += dt;
            if st.undisturbed_time >= pr.mag_new_first {
                st.confirmed = true;
            }
            st.reject_time = 0.0;
            st.have_cand = false;
            st.cand_time = 0.0;
            return Some(f2);
        }
        st.undisturbed_time = 0.0;
        // A lasting new field: follow it as a candidate; accept it once it has stayed steady
        // while the sensor turned (a field that stays constant in norm and dip under rotation is
        // homogeneous, unlike one carried by the sensor).
        if st.have_cand && close(st.cand_norm, st.cand_dip) {
            let k = dt / (pr.mag_ref_tau + dt);
            st.cand_norm += k * (n - st.cand_norm);
            st.cand_dip += k * (dip - st.cand_dip);
            if rate2 > pr.mag_new_min_gyr * pr.mag_new_min_gyr {
                st.cand_time += dt;
            }
        } else {
            st.cand_norm = n;
            st.cand_dip = dip;
            st.cand_time = 0.0;
            st.have_cand = true;
        }
        let need = if st.confirmed {
            pr.mag_new_time
        } else {
            pr.mag_new_first
        };
        if st.cand_time >= need {
            st.ref_norm = st.cand_norm;
            st.ref_dip = st.cand_dip;
            st.have_cand = false;
            st.cand_time = 0.0;
            st.reject_time = 0.0;
            return Some(1.0);
        }
        st.reject_time += dt;
        if st.reject_time > pr.mag_max_reject {
            return Some(pr.mag_reject_factor * pr.mag_reject_factor);
        }
        None
    }

    /// One sample with all outputs (the orientation is also returned by
    /// [`OrientationFilter::update`]).
    #[inline]
    pub fn step(&mut self, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Option<Quat> {
        let mut fl = 0u8;
        if !finite3(gyr) || !finite3(acc) || mag.is_some_and(|m| !finite3(m)) {
            fl |= flags::SKIPPED;
        }
        let Some(q0) = self.q else {
            let q = self.start(acc, mag);
            self.flags = fl;
            if q.is_some() && mag.is_some_and(|m| !finite3(m)) {
                self.flags |= flags::MAG_DISTURBED;
            }
            return q;
        };
        let dt = sane_dt(dt);
        let g = self.gyro.filter(gyr);
        let u = [
            g[0] - self.bias[0],
            g[1] - self.bias[1],
            g[2] - self.bias[2],
        ];
        let sc = &self.scale;
        let w = [
            u[0] * (1.0 + sc[0]),
            u[1] * (1.0 + sc[1]),
            u[2] * (1.0 + sc[2]),
        ];
        let q = integrate_fast(&q0, &w, dt);
        let r = to_matrix(&q);
        let w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
        self.pending_dt += dt;
        self.pending_w2dt += w2 * dt;
        for i in 0..3 {
            self.pending_udt[i] += u[i] * dt;
        }
        // (NaN before the first interval: the comparison fails and the coefficients are made.)
        let same_dt = (dt - self.coef_dt).abs() <= 1e-9 * dt;
        if !same_dt {
            // Low-pass coefficients depend only on dt: computed once per distinct interval
            // (time stamps jitter in the last bits; a relative 1e-9 change of dt is ignored).
            self.coef_dt = dt;
            let pr = &self.params;
            // Butterworth ω_c = √2/τ: kw = ω_c² dt, kd = √2 ω_c dt.
            let wc = std::f64::consts::SQRT_2 / pr.tau_acc;
            self.coef = [
                dt / (pr.tau_acc + dt),
                dt / (pr.rest_tau + dt),
                wc * wc * dt,
                std::f64::consts::SQRT_2 * wc * dt,
            ];
        }
        let [k_acc, k_rest, kw, kd] = self.coef;

        let acc_ok = {
            let n2 = acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2];
            n2.is_finite() && n2 > 0.0
        };
        let mag_f = mag.filter(|m| finite3(m));
        let rest = dt > 0.0 && self.rest_step(&g, acc_ok.then_some(acc), mag_f, k_rest, dt);
        if rest {
            fl |= flags::REST;
        }
        if acc_ok {
            let an = rot(&r, acc);
            self.n_acc += 1.0;
            self.acc_time += dt;
            let tau = self.params.tau_acc;
            if self.acc_time < tau {
                // Start: the running mean of the first samples (a good start).
                let k = 1.0 / self.n_acc;
                for i in 0..3 {
                    self.acc_lp[i] += k * (an[i] - self.acc_lp[i]);
                }
            } else {
                // Second-order Butterworth (ω_c = √2/τ, DC group delay τ) in state-space form,
                // output `acc_lp`, its rate `acc_lp1`; semi-implicit Euler (dt ≪ τ).
                for i in 0..3 {
                    self.acc_lp1[i] += kw * (an[i] - self.acc_lp[i]) - kd * self.acc_lp1[i];
                    self.acc_lp[i] += dt * self.acc_lp1[i];
                }
            }
            // The levels over the window start as running means too: a low-pass started at 0
            // would report a calm start while the sensor is already being shaken, and the
            // first, short-window inclination measurements would then be trusted (and drive
            // the bias).
            let kl = if self.acc_time < tau {
                1.0 / self.n_acc
            } else {
                k_acc
            };
            self.rate2_lp += kl * (w2 - self.rate2_lp);
            let dyn2 = an[0] * an[0] + an[1] * an[1] + (an[2] - G) * (an[2] - G);
            if self.acc_time < tau {
                self.acc_level2 += kl * (dyn2 - self.acc_level2);
            }
            self.pending_dyn2dt += dyn2 * dt;
            self.pending_acc_dt += dt;
        }
        let t = self.pending_dt;
        let due = t > 0.0 && t >= self.params.update_interval;
        let mut mag_meas = None;
        if let Some(m) = mag {
            let usable = finite3(m);
            if usable && due {
                // The gate runs with the measurement updates; its decision holds in between.
                let mn = rot(&r, m);
                let h2 = mn[0] * mn[0] + mn[1] * mn[1];
                if h2 > 1e-18 * (1.0 + mn[2] * mn[2]) {
                    if let Some(f2) = self.mag_gate(&mn, w2, t) {
                        mag_meas = Some((f2, mn));
                    }
                }
                self.mag_rejected = mag_meas.is_none();
            }
            if !usable || self.mag_rejected {
                fl |= flags::MAG_DISTURBED;
            }
        }

        // Multi-rate: the nominal state follows every sample; the covariance and the
        // measurement updates run once per `update_interval` of accumulated time. The
        // measurements are low-passed or slowly varying (bandwidth well under 1/interval), so
        // this loses nothing measurable and keeps the cost per sample low at high rates.
        let mut dx = [0.0; N];
        if due {
            let pr = self.params;
            let inv_t = 1.0 / t;
            let ud = self.pending_udt;
            let u_mean = [ud[0] * inv_t, ud[1] * inv_t, ud[2] * inv_t];
            self.predict_cov(&r, t, &u_mean, self.pending_w2dt * inv_t);
            self.pending_dt = 0.0;
            self.pending_w2dt = 0.0;
            self.pending_udt = [0.0; 3];
            self.since_inconsistent += t;
            self.level_step(t);
            let kv = t / (pr.tau_acc + t);
            for c in 0..2 {
                let dv = r[c][0] * ud[0] + r[c][1] * ud[1] + r[c][2] * ud[2];
                self.tilt_rot[c] += dv - kv * self.tilt_rot[c];
            }
            // Parameters held as consider states by the attitude measurements: the bias
            // during fast rotation and for a window after an inconsistent innovation, the scale
            // factor under sustained acceleration.
            let mut hold = 0;
            if self.since_inconsistent < pr.tau_acc
                || self.rate2_lp > pr.bias_freeze_gyr * pr.bias_freeze_gyr
            {
                hold |= HOLD_BIAS;
            }
            if self.acc_level2 > pr.scale_acc_max * pr.scale_acc_max {
                hold |= HOLD_SCALE;
            }
            if rest {
                // One independent bias observation per rest_tau: the variance per update is
                // scaled by rest_tau/t so that the information per second is rate-independent.
                let rv = pr.rest_bias_noise * pr.rest_bias_noise * pr.rest_tau * inv_t;
                let gl = self.gyr_rest_lp;
                for i in 0..3 {
                    self.scalar_update(&mut dx, BI + i, gl[i] - self.bias[i], rv, 0);
                }
            }
            let l = self.acc_lp;
            let ln = crate::quat::norm3(&l);
            if self.n_acc > 0.0 && ln > 0.0 {
                // Measures δθ_x = u_y and δθ_y = −u_x (u = low-passed up direction).
                let il = 1.0 / ln;
                let (ux, uy) = (l[0] * il, l[1] * il);
                let m = 1.0 + self.acc_level2.sqrt() * self.inv_acc_motion;
                // A window W < tau_acc at the start has variance acc_noise²·tau/W and is one
                // observation per W: the information rate is that of the full window, so the
                // short start windows are not trusted more than the noise allows.
                let rv = pr.acc_noise * pr.acc_noise * m * m * pr.tau_acc * inv_t;
                // An innovation beyond 3σ shows an attitude error the model did not account
                // for (unmodelled accelerations, gyro scale error): the missing variance is
                // added to the attitude (adaptive process noise) so it is corrected there, and
                // the bias is held as a consider state for one window so it does not absorb it.
                // (The test uses one window's variance: the per-update `rv` spreads it out.)
                let rw = pr.acc_noise * pr.acc_noise * m * m;
                for (i, z) in [(0, uy), (1, -ux)] {
                    let e = z - dx[i];
                    let s2 = self.p[i][i] + rw;
                    if e * e > 9.0 * s2 {
                        self.p[i][i] += e * e - s2;
                        self.since_inconsistent = 0.0;
                        hold |= HOLD_BIAS;
                    }
                }
                // Observability gate. A scale error moves the inclination only through the
                // sensor's horizontal rotation: over one window by Σ_i δs_i·H_i, H_i the
                // horizontal part of axis i's rotation. While the sensor turns about the
                // vertical (walking with a phone: turns, hand sway that averages out) the H_i
                // cancel — the rotation has no horizontal part — and only the differences of
                // the scales along the sensor's tilt remain visible, which the centripetal
                // acceleration of the turn (v·ω across the path, uncompensated here)
                // imitates: on an IPIN phone walk the scales were fitted to it and drifted to
                // ±1.5 %. So the inclination updates the scale only while the window's own
                // tilting rotation |Σ_i H_i| is large enough that the prior scale error
                // (`scale_init`) would tilt the window by more than its noise. Heading updates
                // are not gated (in 9-D they observe the rotation about the vertical).
                let h2 = self.tilt_rot[0] * self.tilt_rot[0] + self.tilt_rot[1] * self.tilt_rot[1];
                let hold_incl = if h2 * pr.scale_init * pr.scale_init < rw {
                    hold | HOLD_SCALE
                } else {
                    hold
                };
                self.scalar_update(&mut dx, 0, uy, rv, hold_incl);
                self.scalar_update(&mut dx, 1, -ux, rv, hold_incl);
            }
            if let Some((f2, mn)) = mag_meas {
                // The heading of the levelled field also moves with an inclination error,
                // ∂z/∂δθ = (−m_z m_x, −m_z m_y)/|m_h|² (about tan(dip) ≈ 3 at mid latitudes):
                // the current inclination uncertainty is added to the heading noise so that
                // the field corrects heading only as far as the tilt is known (error
                // propagation; the gain stays heading-only).
                let h2 = mn[0] * mn[0] + mn[1] * mn[1];
                let (hx, hy) = (-mn[2] * mn[0] / h2, -mn[2] * mn[1] / h2);
                let p = &self.p;
                let var_tilt = hx * hx * p[0][0] + 2.0 * hx * hy * p[0][1] + hy * hy * p[1][1];
                let rv = (pr.mag_noise * pr.mag_noise * f2 + var_tilt) * pr.tau_mag * inv_t;
                let z = atan2_small(mn[0], mn[1]);
                let innov = wrap(z - dx[2]) + dx[2];
                self.scalar_update(&mut dx, 2, innov, rv, hold);
            }
            self.refresh_sigma();
        }
        let q = if dx.iter().any(|v| *v != 0.0) {
            let d = [dx[0], dx[1], dx[2]];
            let dq = small_rotvec(&d);
            // Keep the low-passed vectors in the corrected frame: they rotate with the state.
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1e-6 {
                // First order: the neglected term is below 5e-7 relative, far under the noise.
                for v in [&mut self.acc_lp, &mut self.acc_lp1] {
                    let c = cross(&d, v);
                    for i in 0..3 {
                        v[i] += c[i];
                    }
                }
            } else {
                let rc = to_matrix(&dq);
                self.acc_lp = rot(&rc, &self.acc_lp);
                self.acc_lp1 = rot(&rc, &self.acc_lp1);
            }
            let (bc, sc) = (self.params.bias_clip, self.params.scale_clip);
            for i in 0..3 {
                self.bias[i] = (self.bias[i] + dx[BI + i]).clamp(-bc, bc);
                self.scale[i] = (self.scale[i] + dx[SC + i]).clamp(-sc, sc);
            }
            renormalize(&mul(&dq, &q))
        } else {
            q
        };
        self.q = Some(q);
        self.flags = fl;
        // From the local, not `self.q`: reading the just-stored Option back stalls on store
        // forwarding (its halves straddle the two stores).
        Some(q)
    }
}

impl OrientationFilter for Mekf {
    #[inline]
    fn update(&mut self, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Option<Quat> {
        self.step(gyr, acc, mag, dt)
    }

    fn quat(&self) -> Option<Quat> {
        self.q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Step response of the unit-gain kernel `(8/τ) e^{−2s/τ} sin²(s/τ)`, integrated in closed
    /// form: `1 − e^{−2X} (2 − cos 2X + sin 2X)`, `X = t/τ`.
    fn step_closed_form(t: f64, tau: f64) -> f64 {
        let x = t / tau;
        1.0 - (-2.0 * x).exp() * (2.0 - (2.0 * x).cos() + (2.0 * x).sin())
    }

    #[test]
    fn level_lowpass_is_the_squared_butterworth_kernel() {
        let (tau, dt) = (3.0, 0.0035);
        let k = LevelCoef::new(tau, dt);
        let mut lp = LevelLp::default();
        lp.hold(0.0, 0.5 * tau);
        let mut worst: f64 = 0.0;
        for i in 1..=8000 {
            let y = lp.step(1.0, &k);
            // The held-input discretisation samples the kernel's integral at the step ends.
            worst = worst.max((y - step_closed_form(i as f64 * dt, tau)).abs());
        }
        assert!(worst < 1e-9, "worst {worst}");
        // Unit gain: a held level stays put, and a step is followed fully.
        let mut held = LevelLp::default();
        held.hold(4.0, 0.5 * tau);
        assert!((held.step(4.0, &k) - 4.0).abs() < 1e-12);
        assert!((lp.step(1.0, &k) - 1.0).abs() < 1e-4);
    }

    #[test]
    fn level_forgets_as_the_squared_kernel_after_motion() {
        // After a long burst the level decays as the kernel's tail: at 2τ after the end it
        // keeps 1 − S(2τ) of the burst's squared level, far less than the Butterworth's own
        // h-weighted tail.
        let (tau, dt) = (3.0, 0.01);
        let k = LevelCoef::new(tau, dt);
        let mut lp = LevelLp::default();
        lp.hold(25.0, 0.5 * tau);
        let mut y = 25.0;
        for _ in 0..600 {
            y = lp.step(0.0, &k);
        }
        let expect = 25.0 * (1.0 - step_closed_form(6.0, tau));
        assert!((y - expect).abs() < 1e-6 * 25.0, "{y} vs {expect}");
        let x: f64 = 2.0;
        // The Butterworth's weight older than 2τ: ∫_x^∞ 2 e^{−y} sin y dy = e^{−x}(sin x + cos x).
        let butterworth_tail = (-x).exp() * (x.sin() + x.cos());
        assert!(
            y / 25.0 < butterworth_tail,
            "{} vs {}",
            y / 25.0,
            butterworth_tail
        );
    }

    /// Still or turning sensor (sensor→ENU `q0`, body rate `w` rad/s) with gyro offset `bias`,
    /// 100 Hz for `secs`; deterministic noise (0.1 °/s gyro, 0.05 m/s² acc, 0.5 µT mag).
    /// Returns the filter and the fraction of the last 2 s flagged rest.
    fn run(q0: &Quat, w: &Vec3, bias: &Vec3, with_mag: bool, secs: f64) -> (Mekf, f64) {
        let dt = 0.01;
        let d = std::f64::consts::PI / 180.0;
        let field = [0.0, 49.0 * (64.0 * d).cos(), -49.0 * (64.0 * d).sin()];
        let mut f = Mekf::new(MekfParams::default());
        let mut state: u64 = 12345;
        let mut noise = |s: f64| {
            // Sum of 4 uniforms (LCG), variance 4/12: scaled to σ = s.
            let mut x = 0.0;
            for _ in 0..4 {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                x += (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            }
            x * s * 3f64.sqrt()
        };
        let n = (secs / dt) as usize;
        let mut q = *q0;
        let mut rest = 0;
        for k in 0..n {
            q = crate::quat::integrate(&q, w, dt);
            let a = crate::quat::rotate_inv(&q, &[0.0, 0.0, 9.81]);
            let m = crate::quat::rotate_inv(&q, &field);
            let g: Vec3 = std::array::from_fn(|i| w[i] + bias[i] + noise(0.1 * d));
            let a: Vec3 = std::array::from_fn(|i| a[i] + noise(0.05));
            let m: Vec3 = std::array::from_fn(|i| m[i] + noise(0.5));
            f.step(&g, &a, with_mag.then_some(&m), dt);
            if k >= n - 200 && f.flags() & flags::REST != 0 {
                rest += 1;
            }
        }
        (f, rest as f64 / 200.0)
    }

    #[test]
    fn large_gyro_offset_at_rest_is_learnt_6d_and_9d() {
        // A hobby gyro's 1.2/−1.5/0.9 °/s offset: beyond the prior's 3σ, but the accelerometer
        // shows the sensor does not tilt, so the rest is found and the offset learnt.
        let d = std::f64::consts::PI / 180.0;
        let bias = [1.2 * d, -1.5 * d, 0.9 * d];
        for q0 in [
            [1.0, 0.0, 0.0, 0.0],
            crate::quat::from_rotvec(&[0.3, -0.2, 0.9]),
        ] {
            for with_mag in [false, true] {
                let (f, rest) = run(&q0, &[0.0; 3], &bias, with_mag, 10.0);
                let b = f.gyro_bias();
                for i in 0..3 {
                    assert!(
                        (b[i] - bias[i]).abs() < 0.05 * d,
                        "mag {with_mag} axis {i}: {} vs {} °/s",
                        b[i] / d,
                        bias[i] / d
                    );
                }
                assert!(rest > 0.99, "rest fraction {rest}");
            }
        }
    }

    #[test]
    fn slow_steady_tilting_turn_is_not_taken_for_a_bias() {
        // 1 °/s about a horizontal axis (no offset) for 10 s: the gravity direction turns by
        // 10°, so however quiet the gyro is, this is no rest and the bias stays near zero.
        let d = std::f64::consts::PI / 180.0;
        let q0 = crate::quat::from_rotvec(&[0.2, 0.1, 0.5]);
        for with_mag in [false, true] {
            let (f, rest) = run(&q0, &[1.0 * d, 0.0, 0.0], &[0.0; 3], with_mag, 10.0);
            assert!(rest == 0.0, "rest fraction {rest}");
            let b = f.gyro_bias();
            assert!(
                crate::quat::norm3(&b) < 0.3 * d,
                "bias {:?} °/s",
                b.map(|x| x / d)
            );
        }
    }

    #[test]
    fn offset_about_gravity_is_learnt_in_9d_from_the_still_field() {
        // 0.1/0.1/1.2 °/s with the sensor level: mostly about gravity, which the accelerometer
        // cannot see; the field's heading stays put while the mean rate claims a 1.2 °/s turn.
        let d = std::f64::consts::PI / 180.0;
        let bias = [0.1 * d, 0.1 * d, 1.2 * d];
        for q0 in [
            [1.0, 0.0, 0.0, 0.0],
            crate::quat::from_rotvec(&[0.0, 0.0, 2.0]),
        ] {
            let (f, rest) = run(&q0, &[0.0; 3], &bias, true, 15.0);
            let b = f.gyro_bias();
            for i in 0..3 {
                assert!(
                    (b[i] - bias[i]).abs() < 0.05 * d,
                    "axis {i}: {} vs {} °/s",
                    b[i] / d,
                    bias[i] / d
                );
            }
            // The proof needs the claimed turn past twice the heading tolerance (12° at the
            // default 6°): rest from about 13 s on.
            assert!(rest > 0.75, "rest fraction over the last 2 s {rest}");
        }
    }

    #[test]
    fn steady_turn_about_the_vertical_is_not_rest_in_9d() {
        // 1 °/s about the vertical, no offset: the field's heading turns by 1 °/s.
        let d = std::f64::consts::PI / 180.0;
        let q0 = crate::quat::from_rotvec(&[0.2, 0.1, 0.5]);
        let w = crate::quat::rotate_inv(&q0, &[0.0, 0.0, 1.0 * d]);
        let (f, rest) = run(&q0, &w, &[0.0; 3], true, 20.0);
        assert!(rest == 0.0, "rest fraction {rest}");
        let b = f.gyro_bias();
        assert!(
            crate::quat::norm3(&b) < 0.3 * d,
            "bias {:?} °/s",
            b.map(|x| x / d)
        );
    }
}
