//! Mahony's explicit complementary filter (Mahony, Hamel, Pflimlin 2008, "passive"/explicit form
//! as in the widely used MahonyAHRS code), 6-D and 9-D, ENU.
//!
//! Error `e = â × v̂ (+ m̂ × ŵ)`: measured unit gravity (up) and field against their predictions
//! `v̂ = R(q)ᵀ [0,0,1]` and `ŵ = R(q)ᵀ [0, b_h, b_z]`, with the reference field taken from the
//! measurement itself, `h = q ⊗ m ⊗ q*`, `b_h = √(h_x² + h_y²)`, `b_z = h_z` (north in ENU y).
//! The filter is `q̇ = ½ q ⊗ (ω + b + k_p e)`, `ḃ = k_i e`; `b` is the negated gyroscope-bias
//! estimate. It is discretised by splitting: integrate `ω + b` exactly over the interval, evaluate
//! the error at that predicted orientation against the new sample, then integrate `k_p e`. (The
//! common explicit-Euler code evaluates the error at the previous orientation against the new
//! sample, which lags by one sample: with perfect data it sits about `|ω| dt` off the truth, and
//! the integral then mistakes that lag for a bias. Splitting removes both.)

use super::baseline::{Baseline, Started};
use super::common::{unit, unit_mag, Init};
use crate::quat::{cross, gravity_up_in_sensor, integrate, rotate, rotate_inv, Quat, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MahonyParams {
    /// Proportional gain, rad/s per unit error (the error is the sine of the misalignment).
    pub kp: f64,
    /// Integral gain, rad/s² per unit error; 0 disables bias estimation.
    pub ki: f64,
    pub init: Init,
}

impl Default for MahonyParams {
    fn default() -> Self {
        MahonyParams {
            kp: 0.5,
            ki: 0.0,
            init: Init::AccMag,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Mahony {
    pub params: MahonyParams,
    started: Started,
    integral: Vec3,
}

impl Mahony {
    pub fn new(params: MahonyParams) -> Self {
        Mahony {
            params,
            started: Started::default(),
            integral: [0.0; 3],
        }
    }

    /// Current gyroscope-bias estimate, rad/s (the negated integral term).
    pub fn gyro_bias(&self) -> Vec3 {
        [-self.integral[0], -self.integral[1], -self.integral[2]]
    }
}

impl Baseline for Mahony {
    fn started(&self) -> &Started {
        &self.started
    }

    fn started_mut(&mut self) -> (&mut Started, Init) {
        (&mut self.started, self.params.init)
    }

    fn step(&mut self, q: &Quat, g: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Quat {
        let b = self.integral;
        let mut q = integrate(q, &[g[0] + b[0], g[1] + b[1], g[2] + b[2]], dt);
        if let Some(a) = unit(acc) {
            let mut e = cross(&a, &gravity_up_in_sensor(&q));
            if let Some(m) = unit_mag(mag) {
                let h = rotate(&q, &m);
                let wv = rotate_inv(&q, &[0.0, h[0].hypot(h[1]), h[2]]);
                let em = cross(&m, &wv);
                for i in 0..3 {
                    e[i] += em[i];
                }
            }
            let MahonyParams { kp, ki, .. } = self.params;
            if ki > 0.0 {
                for (b, ei) in self.integral.iter_mut().zip(&e) {
                    *b += ki * ei * dt;
                }
            }
            q = integrate(&q, &[kp * e[0], kp * e[1], kp * e[2]], dt);
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::super::common::testutil::{angle, biased_turn, worst_on_constant_rate, GYRO_BIAS};
    use super::super::common::{run_batch, Timing};
    use super::*;
    use crate::quat::{dot, from_rotvec, mul};

    #[test]
    fn perfect_data_tracks_truth() {
        let worst = worst_on_constant_rate(&mut Mahony::new(MahonyParams::default()));
        assert!(worst < 1e-9, "worst {worst}");
    }

    #[test]
    fn estimates_gyro_bias_and_converges_from_wrong_start() {
        let (q0, truth, g, a, m) = biased_turn();
        let bias = GYRO_BIAS;
        let wrong = mul(&from_rotvec(&[0.8, -0.5, 0.3]), &q0);
        let mut f = Mahony::new(MahonyParams {
            kp: 1.0,
            ki: 0.3,
            init: Init::Given(wrong),
        });
        let mut out = vec![[0.0; 4]; truth.len()];
        run_batch(&mut f, &g, &a, Some(&m), Timing::Rate(100.0), &mut out).unwrap();
        let n = truth.len() - 1;
        assert!(angle(&out[n], &truth[n]) < 1e-4);
        let b = f.gyro_bias();
        assert!((0..3).all(|i| (b[i] - bias[i]).abs() < 1e-4), "{b:?}");
        // 6-D: inclination converges, heading is free.
        let mut f = Mahony::new(MahonyParams {
            kp: 1.0,
            ki: 0.3,
            init: Init::Given(wrong),
        });
        run_batch(&mut f, &g, &a, None, Timing::Rate(100.0), &mut out).unwrap();
        let up = gravity_up_in_sensor;
        assert!(dot(&up(&out[n]), &up(&truth[n])) > (1e-4f64).cos());
    }
}
