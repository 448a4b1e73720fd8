//! Kalman + complementary hybrid: a quaternion complementary filter on a low-passed
//! accelerometer, with an adaptive accelerometer gain, a magnetic disturbance gate, and a gyro
//! bias estimated by a small Kalman filter on the filter's own corrections and at rest.
//!
//! Design (published pieces, combined as the "indirect" / complementary Kalman filter):
//! - attitude: the complementary step of [`super::complementary`] (gyro integration, then the
//!   fraction `k_a = f·dt/(τ_a + dt)` of the inclination correction and `k_m = dt/(τ_m + dt)` of
//!   the heading-only magnetometer correction);
//! - accelerometer low-pass: the inclination correction aims at the accelerometer low-passed
//!   (first order, `τ_lp`) in the navigation frame of the estimate, not at the last sample. Over
//!   `τ_lp` a translation's acceleration averages to its velocity change divided by `τ_lp`, so a
//!   back-and-forth motion cancels while gravity, constant in that frame, stays (VQF's
//!   accelerometer filter, Laidig & Seel, "VQF: Highly accurate IMU orientation estimation with
//!   bias estimation and magnetic disturbance rejection", Information Fusion 91, 2023, §3.2).
//!   Each correction also rotates the stored low-pass, so it stays in the estimate's frame
//!   (there a still sensor's low-pass is constant and the correction's closed form holds);
//! - adaptive gain: Valenti, Dryanovski & Xiao's ("Keeping a good attitude: a quaternion-based
//!   orientation filter for IMUs and MARGs", Sensors 15(8), 2015, §5.1, fig. 5) on the low-passed
//!   vector: `f = 1` while `|‖a_lp‖ − g| ≤ e_low`, falling linearly to `0` at `e_high`, so that a
//!   sustained acceleration the low-pass cannot average out does not tilt the estimate;
//! - magnetometer: gated on the field's norm and dip (the private `mag_gate` submodule);
//! - bias: the complementary filter is the steady-state form of a Kalman filter on the attitude
//!   error (Higgins, "A comparison of complementary and Kalman filtering", IEEE TAES 11(3),
//!   1975); the state it leaves out, a constant gyro bias `b`, shows as a persistent correction.
//!   A residual bias `b − b̂` drifts the prediction by `R (b − b̂) dt` (navigation frame), which
//!   the correction `δ` (rotation vector, navigation frame) takes back, so `−δ/dt` observes
//!   `R (b − b̂)`. A 3-state Kalman filter (random-walk bias, covariance `P`) takes one scalar
//!   update per observed navigation axis — east and north from the accelerometer, up from an
//!   accepted magnetometer sample (never in 6-D, where heading bias is unobservable) — with
//!   measurement variance `σ_r²/(f² dt)` (a white residual rate of density `σ_r`) and feeds
//!   `b̂` back into the next prediction: a proportional–integral loop whose integral gain is the
//!   Kalman gain. At rest (the private `rest` submodule) the low-passed gyro observes `b`
//!   itself on all three sensor axes (1σ `σ_rest` per `rest_tau_s`), which also fixes the
//!   vertical axis in 6-D.
//!
//! Time constants: along an axis observed all the time, the steady-state Kalman gain makes the
//! bias loop `ḃ = c / T_b` with `T_b = σ_r/σ_rw` (`σ_rw` the bias random walk) and damping
//! `ζ = ½ √(T_b/τ_a)`; the defaults give `T_b` = 30 s against `τ_a` = 5 s (ζ ≈ 1.2, no
//! overshoot). A rotating sensor shows each of its axes to the observed directions only part of
//! the time, so there the bias settles more slowly (1/e in about 110 s in the tests). All
//! settings are rate-independent.

mod bias_model;
mod mag_gate;
mod rest;

use super::baseline::{Baseline, Started};
use super::common::{unit, unit_mag, Init};
use super::complementary::{correct_heading, correct_inclination};
use crate::quat::{
    conj, integrate, mul, norm3, rotate, rotate_inv, to_matrix, to_rotvec, Quat, Vec3,
};
use bias_model::BiasModel;
use mag_gate::{MagGate, MagUse};
use rest::Rest;

/// Steepest field (tan of the dip) whose heading teaches the bias.
const MAX_TAN_DIP: f64 = 10.0;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridParams {
    /// Inclination time constant τ_a (s), > 0.
    pub tau_acc_s: f64,
    /// Heading time constant τ_m (s), > 0.
    pub tau_mag_s: f64,
    /// Deviation of the low-passed accelerometer's norm from `gravity` (m/s², ≥ 0) up to which
    /// the full gain is used.
    pub acc_dev_low: f64,
    /// Deviation (m/s², > `acc_dev_low`) at which the gain reaches zero.
    pub acc_dev_high: f64,
    /// Gravity magnitude the deviation is measured from (m/s², > 0).
    pub gravity: f64,
    /// Time constant τ_lp of the navigation-frame accelerometer low-pass (s, ≥ 0; 0: the last
    /// sample is used as it is).
    pub acc_lp_tau_s: f64,
    /// Density of the inclination correction-rate residual σ_r (rad/s/√Hz, > 0).
    pub residual_noise: f64,
    /// Density of the heading correction-rate residual σ_m (rad/s/√Hz, > 0).
    pub mag_residual_noise: f64,
    /// Bias random walk σ_rw (rad/s/√s, ≥ 0).
    pub bias_rw: f64,
    /// Initial bias 1σ (rad/s, ≥ 0; 0 disables bias estimation).
    pub bias_init: f64,
    /// Largest believed bias per axis (rad/s, > 0).
    pub bias_clip: f64,
    /// Innovation gate of the correction-rate updates in standard deviations (≥ 0; 0: none).
    pub bias_gate: f64,
    /// Rest: time constant of the gyroscope and accelerometer low-passes (s, > 0).
    pub rest_tau_s: f64,
    /// Rest: how long both must stay within their thresholds (s, ≥ 0).
    pub rest_min_s: f64,
    /// Rest: largest deviation of the gyroscope from its low-pass (rad/s, > 0).
    pub rest_gyr: f64,
    /// Rest: largest deviation of the accelerometer from its low-pass (m/s², > 0).
    pub rest_acc: f64,
    /// Rest: 1σ of the low-passed gyroscope as a bias observation over `rest_tau_s` (rad/s,
    /// ≥ 0; 0: no rest updates).
    pub rest_bias_noise: f64,
    /// Magnetic gate: time constant of the reference's tracking (s, > 0).
    pub mag_ref_tau_s: f64,
    /// Magnetic gate: largest deviation of the norm from the reference, relative (≥ 0; 0: no
    /// gate).
    pub mag_norm_rel: f64,
    /// Magnetic gate: largest deviation of the dip from the reference (rad, > 0).
    pub mag_dip: f64,
    /// A new field becomes the reference after staying steady for this long (s, > 0) ...
    pub mag_new_s: f64,
    /// ... of turning faster than this (rad/s, ≥ 0).
    pub mag_new_min_gyr: f64,
    /// After this long of continuous rejection (s, > 0) the field is used again ...
    pub mag_max_reject_s: f64,
    /// ... with the heading time constant `tau_mag_s` times this (≥ 1).
    pub mag_reject_factor: f64,
    pub init: Init,
}

impl Default for HybridParams {
    fn default() -> Self {
        let r = f64::to_radians;
        HybridParams {
            tau_acc_s: 5.0,
            tau_mag_s: 10.0,
            acc_dev_low: 0.1 * 9.81,
            acc_dev_high: 0.2 * 9.81,
            gravity: 9.81,
            acc_lp_tau_s: 3.0,
            residual_noise: r(0.15),
            mag_residual_noise: r(1.8),
            bias_rw: r(0.005),
            bias_init: r(0.5),
            bias_clip: r(2.0),
            bias_gate: 3.0,
            rest_tau_s: 0.5,
            rest_min_s: 1.5,
            rest_gyr: r(2.0),
            rest_acc: 0.5,
            rest_bias_noise: r(0.03),
            mag_ref_tau_s: 20.0,
            mag_norm_rel: 0.1,
            mag_dip: r(10.0),
            mag_new_s: 20.0,
            mag_new_min_gyr: r(20.0),
            mag_max_reject_s: 60.0,
            mag_reject_factor: 2.0,
            init: Init::AccMag,
        }
    }
}

/// The filter's larger state, boxed so that [`super::Filter`] stays small.
#[derive(Clone, Debug)]
struct State {
    /// Bias covariance (rad²/s²).
    p: [[f64; 3]; 3],
    /// The low-passed accelerometer in the estimate's navigation frame (m/s²).
    acc_lp: Option<Vec3>,
    rest: Rest,
    mag: MagGate,
    model: BiasModel,
}

#[derive(Clone, Debug)]
pub struct Hybrid {
    pub params: HybridParams,
    started: Started,
    bias: Vec3,
    st: Box<State>,
    at_rest: bool,
    mag_rejected: bool,
}

impl Hybrid {
    pub fn new(params: HybridParams) -> Self {
        let v = params.bias_init * params.bias_init;
        Hybrid {
            params,
            started: Started::default(),
            bias: [0.0; 3],
            st: Box::new(State {
                p: [[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, v]],
                acc_lp: None,
                rest: Rest::default(),
                mag: MagGate::default(),
                model: BiasModel::default(),
            }),
            at_rest: false,
            mag_rejected: false,
        }
    }

    /// Current gyroscope-bias estimate, rad/s (sensor frame; the rate used is `gyr − bias`).
    pub fn gyro_bias(&self) -> Vec3 {
        self.bias
    }

    /// Whether the last sample was at rest (and its gyroscope used as a bias observation).
    pub fn at_rest(&self) -> bool {
        self.at_rest
    }

    /// Whether the last sample's magnetometer was rejected as disturbed (not used at all).
    pub fn mag_rejected(&self) -> bool {
        self.mag_rejected
    }

    /// Valenti's gain factor for an accelerometer of norm `n` (m/s²).
    pub fn gain_factor(&self, n: f64) -> f64 {
        let HybridParams {
            acc_dev_low: lo,
            acc_dev_high: hi,
            gravity,
            ..
        } = self.params;
        let e = (n - gravity).abs();
        if e <= lo {
            1.0
        } else if e >= hi {
            0.0
        } else {
            (hi - e) / (hi - lo)
        }
    }

    /// One scalar update: the component `h · b` is observed as `z` with variance `r`; `gated`
    /// applies the innovation gate.
    fn bias_update(&mut self, h: &Vec3, z: f64, r: f64, gated: bool) {
        let p = &self.st.p;
        let ph = [
            p[0][0] * h[0] + p[0][1] * h[1] + p[0][2] * h[2],
            p[1][0] * h[0] + p[1][1] * h[1] + p[1][2] * h[2],
            p[2][0] * h[0] + p[2][1] * h[1] + p[2][2] * h[2],
        ];
        let s = h[0] * ph[0] + h[1] * ph[1] + h[2] * ph[2] + r;
        if !(s.is_finite() && s > 0.0) {
            return;
        }
        let nu = z - (h[0] * self.bias[0] + h[1] * self.bias[1] + h[2] * self.bias[2]);
        let gate = self.params.bias_gate;
        if gated && gate > 0.0 && nu * nu > gate * gate * s {
            // A correction far beyond what bias and residual noise explain (a wrong start, an
            // acceleration the gain let through, the return after a long rejection) is attitude
            // error: learnt as bias it would slam the bias to its clip.
            return;
        }
        let clip = self.params.bias_clip;
        for i in 0..3 {
            let k = ph[i] / s;
            self.bias[i] = (self.bias[i] + k * nu).clamp(-clip, clip);
            for j in 0..3 {
                // P − K h P = P − (P h)(P h)ᵀ / s, symmetric by construction.
                self.st.p[i][j] -= ph[i] * ph[j] / s;
            }
        }
    }

    /// The navigation-frame low-pass after `an` (m/s²), the new sample in that frame, and the
    /// fraction of `an` it took.
    fn low_pass(&mut self, an: Vec3, dt: f64) -> (Vec3, f64) {
        let (lp, k) = match self.st.acc_lp {
            Some(mut lp) if self.params.acc_lp_tau_s > 0.0 => {
                let k = dt / (self.params.acc_lp_tau_s + dt);
                for i in 0..3 {
                    lp[i] += k * (an[i] - lp[i]);
                }
                (lp, k)
            }
            _ => (an, 1.0),
        };
        self.st.acc_lp = Some(lp);
        (lp, k)
    }
}

impl Baseline for Hybrid {
    fn started(&self) -> &Started {
        &self.started
    }

    fn started_mut(&mut self) -> (&mut Started, Init) {
        (&mut self.started, self.params.init)
    }

    fn on_start(&mut self, q0: &Quat, acc: &Vec3) {
        if unit(acc).is_some() {
            self.st.acc_lp = Some(rotate(q0, acc));
        }
    }

    fn step(&mut self, q: &Quat, g: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Quat {
        let pr = self.params;
        let b = self.bias;
        let w = [g[0] - b[0], g[1] - b[1], g[2] - b[2]];
        let pred = integrate(q, &w, dt);
        self.at_rest = false;
        self.mag_rejected = false;
        if dt == 0.0 {
            return pred;
        }
        let estimate_bias = pr.bias_init > 0.0;
        if estimate_bias {
            let v = pr.bias_rw * pr.bias_rw * dt;
            for i in 0..3 {
                self.st.p[i][i] += v;
            }
            self.st
                .model
                .predict(&to_matrix(&pred), &b, dt, mag.is_some());
        }
        let acc_ok = unit(acc).is_some();
        if estimate_bias && pr.rest_bias_noise > 0.0 {
            if let Some(rate) = self.st.rest.step(&pr, g, acc_ok.then_some(acc), dt) {
                self.at_rest = true;
                // 1σ per `rest_tau_s` of low-passed samples, as white noise per sample.
                let r = pr.rest_bias_noise * pr.rest_bias_noise * pr.rest_tau_s / dt;
                for (i, z) in rate.iter().enumerate() {
                    let mut h = [0.0; 3];
                    h[i] = 1.0;
                    self.bias_update(&h, *z, r, false);
                }
            }
        }
        let mut q = pred;
        // (fraction applied, the tilt it was applied to, Valenti's factor)
        let mut tilt = None;
        if acc_ok {
            let (lp, k_lp) = self.low_pass(rotate(&pred, acc), dt);
            if estimate_bias {
                self.st.model.low_pass(k_lp);
            }
            let f = self.gain_factor(norm3(&lp));
            // The sensor-frame direction that reads `lp` through the prediction.
            if let (true, Some(up)) = (f > 0.0, unit(&rotate_inv(&pred, &lp))) {
                let k = f * dt / (pr.tau_acc_s + dt);
                let qi = correct_inclination(&q, &up, k);
                // The rotation is exactly k times the full tilt (horizontal).
                let d = to_rotvec(&mul(&qi, &conj(&q)));
                tilt = Some((k, [-d[0] / k, -d[1] / k], f));
                q = qi;
            }
        }
        let mut heading = None;
        if let (Some(m), Some(mu)) = (mag, unit_mag(mag)) {
            let mn = rotate(&q, m);
            let (k, accepted) = match self.st.mag.step(&pr, &mn, norm3(&w), dt) {
                MagUse::Accept => (dt / (pr.tau_mag_s + dt), true),
                MagUse::Fallback => (dt / (pr.tau_mag_s * pr.mag_reject_factor + dt), false),
                MagUse::Reject => {
                    self.mag_rejected = true;
                    (0.0, false)
                }
            };
            if k > 0.0 {
                let qh = correct_heading(&q, &mu, k);
                let d = to_rotvec(&mul(&qh, &conj(&q)));
                // How a tilt error turns the levelled field (`bias_model`): tan(dip) times as
                // much. Near a vertical field (dip beyond atan(10) = 84°) the heading says
                // little and the coupling would dwarf the model, so it is capped there and the
                // bias learns nothing from the heading.
                let h2 = mn[0] * mn[0] + mn[1] * mn[1];
                let steep = mn[2] * mn[2] > MAX_TAN_DIP * MAX_TAN_DIP * h2;
                let t = -mn[2].clamp(-MAX_TAN_DIP * h2.sqrt(), MAX_TAN_DIP * h2.sqrt());
                let c = if h2 > 0.0 {
                    [t * mn[0] / h2, t * mn[1] / h2]
                } else {
                    [0.0; 2]
                };
                heading = Some((k, -d[2] / k, accepted && !steep, c));
                q = qh;
            }
        }
        if let Some(lp) = self.st.acc_lp {
            // The low-pass lives in the estimate's navigation frame: the correction moves it.
            self.st.acc_lp = Some(rotate(&mul(&q, &conj(&pred)), &lp));
        }
        if estimate_bias {
            // Measurements in rad/s (the tilt over τ_a, the heading error over τ_m), so that
            // the residual noises are densities of a correction rate whatever the gain.
            let base = pr.residual_noise * pr.residual_noise / dt;
            if let Some((k, l, f)) = tilt {
                let s = 1.0 / (pr.tau_acc_s + dt);
                for (i, li) in l.iter().enumerate() {
                    let (h, bl) = self.st.model.tilt_row(i);
                    let h = [h[0] * s, h[1] * s, h[2] * s];
                    self.bias_update(&h, (li + bl) * s, base / (f * f), true);
                }
                self.st.model.correct_tilt(k);
            }
            if let Some((k, e, accepted, c)) = heading {
                if accepted {
                    let s = 1.0 / (pr.tau_mag_s + dt);
                    let (h, bu) = self.st.model.up_row(&c);
                    let h = [h[0] * s, h[1] * s, h[2] * s];
                    let rm = pr.mag_residual_noise;
                    self.bias_update(&h, (e + bu) * s, rm * rm / dt, true);
                }
                self.st.model.correct_up(k, &c);
            }
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::super::common::testutil::{
        angle, biased_turn, constant_rate, tilt_angle, worst_on_constant_rate, GYRO_BIAS,
    };
    use super::super::common::{run_batch, OrientationFilter, Timing};
    use super::*;
    use crate::quat::{from_rotvec, normalize, rotate_inv};

    #[test]
    fn perfect_data_tracks_truth() {
        let worst = worst_on_constant_rate(&mut Hybrid::new(HybridParams::default()));
        assert!(worst < 1e-9, "worst {worst}");
    }

    #[test]
    fn learns_a_gyro_bias_9d_and_tilt_axes_6d() {
        let (q0, truth, g, a, m) = biased_turn();
        let bias = GYRO_BIAS;
        let wrong = mul(&from_rotvec(&[0.3, -0.2, 0.1]), &q0);
        // The bias settles more slowly the longer τ_a: 2 s keeps the test to 300 s (measured
        // at the end: 1.2e-4 rad, bias within 2.3e-5 rad/s in 9-D; 9e-5 rad tilt, 2.3e-5 rad/s
        // in 6-D).
        let params = HybridParams {
            tau_acc_s: 2.0,
            init: Init::Given(wrong),
            ..HybridParams::default()
        };
        let mut f = Hybrid::new(params);
        let mut out = vec![[0.0; 4]; truth.len()];
        run_batch(&mut f, &g, &a, Some(&m), Timing::Rate(100.0), &mut out).unwrap();
        let n = truth.len() - 1;
        let b = f.gyro_bias();
        // What is left of the bias shows as an attitude offset of about τ · its size.
        assert!(angle(&out[n], &truth[n]) < 3e-4);
        assert!((0..3).all(|i| (b[i] - bias[i]).abs() < 1e-4), "{b:?}");
        // 6-D while rotating: every sensor axis passes through the horizontal, so the whole
        // bias is still seen, and the inclination converges.
        let mut f = Hybrid::new(params);
        run_batch(&mut f, &g, &a, None, Timing::Rate(100.0), &mut out).unwrap();
        let b = f.gyro_bias();
        assert!(tilt_angle(&out[n], &truth[n]) < 2e-4);
        assert!((0..3).all(|i| (b[i] - bias[i]).abs() < 1e-4), "{b:?}");
    }

    #[test]
    fn bias_model_predicts_the_error_a_bias_leaves() {
        // A noise-free turn from the true start with a bias the filter does not learn (prior
        // 1e-12 rad/s, no random walk): the error it leaves through the low-pass, the two correction loops and
        // the turning is what the linear sensitivities say, to second order in the error.
        let q0 = normalize(&[0.9, 0.1, 0.3, -0.2]);
        let (truth, g, a, m) = constant_rate(q0, [0.3, -0.5, 0.4], 0.01, 6000);
        let bias = [1e-3, -2e-3, 1.5e-3];
        let mut f = Hybrid::new(HybridParams {
            bias_init: 1e-12,
            bias_rw: 0.0,
            init: Init::Given(q0),
            ..HybridParams::default()
        });
        let (mut worst, mut biggest) = (0.0f64, 0.0f64);
        for k in 0..truth.len() {
            let gk = [g[k][0] + bias[0], g[k][1] + bias[1], g[k][2] + bias[2]];
            let q = f.update(&gk, &a[k], Some(&m[k]), 0.01).unwrap();
            let e = to_rotvec(&mul(&q, &conj(&truth[k])));
            let model = f.st.model.error(&bias);
            for i in 0..3 {
                worst = worst.max((e[i] - model[i]).abs());
                biggest = biggest.max(e[i].abs());
            }
        }
        assert!(f.gyro_bias().iter().all(|b| b.abs() < 1e-9));
        // Measured: the error reaches 0.045 rad (most of it heading: the tilt error turns the
        // levelled field by tan(64°) times as much), the model is within 6e-4 rad of it.
        assert!(
            biggest > 5e-3 && worst < 0.02 * biggest,
            "{worst} of {biggest}"
        );
    }

    #[test]
    fn flags_say_rest_and_rejected_field() {
        // Still and level: rest once 1.5 s of samples have followed the first; a field 30 %
        // stronger is rejected.
        let mut f = Hybrid::new(HybridParams::default());
        let (g, a) = ([0.0; 3], [0.0, 0.0, 9.81]);
        let (m, strong) = ([0.0, 20.0, -40.0], [0.0, 26.0, -52.0]);
        let mut rest_from = None;
        for k in 0..400 {
            f.update(&g, &a, Some(&m), 0.01);
            assert!(!f.mag_rejected());
            if f.at_rest() && rest_from.is_none() {
                rest_from = Some(k);
            }
        }
        assert_eq!(rest_from, Some(151));
        f.update(&g, &a, Some(&strong), 0.01);
        assert!(f.mag_rejected() && f.at_rest());
    }

    #[test]
    fn gain_backs_off_under_acceleration() {
        let f = Hybrid::new(HybridParams::default());
        assert_eq!(f.gain_factor(9.81), 1.0);
        assert_eq!(f.gain_factor(9.81 + 0.5), 1.0);
        assert!((f.gain_factor(9.81 - 1.5 * 0.981) - 0.5).abs() < 1e-12);
        assert_eq!(f.gain_factor(9.81 + 2.5), 0.0);
        // A sustained sideways acceleration of 1 g leaves a still sensor's attitude alone.
        let truth = crate::euler::euler_to_quat(&[0.1, 0.2, 0.3]);
        let acc = rotate_inv(&truth, &[9.81, 0.0, 9.81]);
        let mut f = Hybrid::new(HybridParams {
            init: Init::Given(truth),
            ..HybridParams::default()
        });
        let n = 500;
        let mut out = vec![[0.0; 4]; n];
        run_batch(
            &mut f,
            &vec![[0.0; 3]; n],
            &vec![acc; n],
            None,
            Timing::Rate(100.0),
            &mut out,
        )
        .unwrap();
        assert!(angle(&out[n - 1], &truth) < 1e-12);
        assert_eq!(f.gyro_bias(), [0.0; 3]);
    }
}
