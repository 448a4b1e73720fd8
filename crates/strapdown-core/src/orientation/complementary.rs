//! Quaternion complementary filter: gyroscope integration, then a partial rotation towards what
//! the accelerometer says about inclination and what the magnetometer says about heading.
//!
//! The two corrections are kept apart so that the magnetometer can only change heading and a 6-D
//! run keeps the gyroscope heading:
//! - inclination: the smallest rotation taking the measured up direction (accelerometer seen in
//!   ENU through the prediction) onto `[0, 0, 1]` — its axis is horizontal — scaled by `k_a`;
//! - heading: the rotation about up that turns the horizontal field onto north, scaled by `k_m`.
//!
//! Each fraction is `k = dt / (τ + dt)`: a first-order low-pass on the accelerometer/magnetometer
//! orientation with time constant τ, the same in seconds whatever the sample rate. Applying the
//! fraction `k` of a rotation is the slerp of the prediction towards the corrected orientation.

use super::baseline::{Baseline, Started};
use super::common::{unit, unit_mag, Init};
use crate::quat::{cross, dot, from_rotvec, integrate, mul, norm3, normalize, rotate, Quat, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComplementaryParams {
    /// Inclination time constant τ (s), > 0.
    pub tau_acc_s: f64,
    /// Heading time constant (s), > 0.
    pub tau_mag_s: f64,
    pub init: Init,
}

impl Default for ComplementaryParams {
    fn default() -> Self {
        ComplementaryParams {
            tau_acc_s: 5.0,
            tau_mag_s: 5.0,
            init: Init::AccMag,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Complementary {
    pub params: ComplementaryParams,
    started: Started,
}

impl Complementary {
    pub fn new(params: ComplementaryParams) -> Self {
        Complementary {
            params,
            started: Started::default(),
        }
    }
}

/// Rotates `q` (sensor → ENU) by the fraction `k` of the smallest rotation taking the measured
/// unit up direction `a` (sensor frame) onto ENU up.
#[inline]
pub fn correct_inclination(q: &Quat, a: &Vec3, k: f64) -> Quat {
    let up = rotate(q, a);
    // axis × angle of the rotation taking `up` onto e_z: axis ∝ up × e_z = [up_y, −up_x, 0].
    let axis = cross(&up, &[0.0, 0.0, 1.0]);
    let s = norm3(&axis);
    if s == 0.0 {
        // Already aligned (nothing to do) or exactly upside down (no preferred axis; wait for
        // the gyroscope to move it off the singular point).
        return *q;
    }
    let angle = s.atan2(dot(&up, &[0.0, 0.0, 1.0]));
    let f = k * angle / s;
    normalize(&mul(&from_rotvec(&[f * axis[0], f * axis[1], 0.0]), q))
}

/// Rotates `q` about ENU up by the fraction `k` of the angle that turns the horizontal part of
/// the unit field `m` (sensor frame) onto north.
#[inline]
pub fn correct_heading(q: &Quat, m: &Vec3, k: f64) -> Quat {
    let h = rotate(q, m);
    if h[0] == 0.0 && h[1] == 0.0 {
        return *q;
    }
    // Counter-clockwise angle from the field's horizontal direction to north (+y).
    let err = h[0].atan2(h[1]);
    normalize(&mul(&from_rotvec(&[0.0, 0.0, k * err]), q))
}

impl Baseline for Complementary {
    fn started(&self) -> &Started {
        &self.started
    }

    fn started_mut(&mut self) -> (&mut Started, Init) {
        (&mut self.started, self.params.init)
    }

    fn step(&mut self, q: &Quat, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Quat {
        let mut q = integrate(q, gyr, dt);
        if let Some(a) = unit(acc) {
            q = correct_inclination(&q, &a, dt / (self.params.tau_acc_s + dt));
            if let Some(m) = unit_mag(mag) {
                q = correct_heading(&q, &m, dt / (self.params.tau_mag_s + dt));
            }
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::super::common::testutil::{angle, worst_on_constant_rate};
    use super::super::common::{run_batch, Timing};
    use super::*;
    use crate::euler::quat_to_euler;
    use crate::quat::gravity_up_in_sensor;

    #[test]
    fn perfect_data_tracks_truth() {
        let worst = worst_on_constant_rate(&mut Complementary::new(ComplementaryParams::default()));
        assert!(worst < 1e-9, "worst {worst}");
    }

    #[test]
    fn corrections_decay_with_time_constant_and_keep_heading_in_6d() {
        // At rest, start 0.2 rad off in roll: after τ the error is ≈ e^{-1} of the start,
        // at any sample rate, and the yaw never moves.
        let truth = crate::euler::euler_to_quat(&[0.0, 0.0, 0.7]);
        let wrong = crate::euler::euler_to_quat(&[0.2, 0.0, 0.7]);
        let acc = crate::quat::rotate_inv(&truth, &[0.0, 0.0, 9.81]);
        for rate in [50.0, 400.0] {
            let n = (2.0 * rate) as usize + 1;
            let mut f = Complementary::new(ComplementaryParams {
                tau_acc_s: 2.0,
                tau_mag_s: 2.0,
                init: Init::Given(wrong),
            });
            let mut out = vec![[0.0; 4]; n];
            let g = vec![[0.0; 3]; n];
            let a = vec![acc; n];
            run_batch(&mut f, &g, &a, None, Timing::Rate(rate), &mut out).unwrap();
            let up = gravity_up_in_sensor;
            let err = crate::quat::dot(&up(&out[n - 1]), &up(&truth))
                .min(1.0)
                .acos();
            let expect = 0.2 * (-1.0f64).exp();
            assert!(
                (err - expect).abs() < 0.003,
                "rate {rate}: {err} vs {expect}"
            );
            let yaw = quat_to_euler(&out[n - 1], 1e-3).0[2];
            assert!((yaw - 0.7).abs() < 1e-12);
        }
    }

    #[test]
    fn heading_correction_rotates_only_about_up() {
        let q = crate::euler::euler_to_quat(&[0.3, -0.2, 0.1]);
        let truth = crate::euler::euler_to_quat(&[0.3, -0.2, 0.9]);
        let m = crate::quat::rotate_inv(&truth, &super::super::common::testutil::field());
        let m = unit(&m).unwrap();
        let c = correct_heading(&q, &m, 1.0);
        assert!(angle(&c, &truth) < 1e-12);
        let half = correct_heading(&q, &m, 0.5);
        let e = quat_to_euler(&half, 1e-3).0;
        assert!((e[0] - 0.3).abs() < 1e-12 && (e[1] + 0.2).abs() < 1e-12);
        assert!((e[2] - 0.5).abs() < 1e-12);
    }
}
