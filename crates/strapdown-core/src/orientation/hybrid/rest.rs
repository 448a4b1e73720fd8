//! Rest detector of the hybrid (the test of Laidig & Seel's VQF, 2023, §3.3): the sensor is at
//! rest once the gyroscope and the accelerometer have each stayed within a threshold of their
//! own low-passes (time constant `rest_tau_s`) for `rest_min_s`, and the low-passed rate is
//! within the bias clip on every axis. While at rest, the low-passed rate is the bias.

use super::HybridParams;
use crate::quat::Vec3;

#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Rest {
    gyr_lp: Vec3,
    acc_lp: Vec3,
    started: bool,
    time: f64,
}

impl Rest {
    /// Feeds one sample (rad/s; m/s² or `None` when unusable; s). Returns the low-passed rate
    /// (rad/s, sensor frame) while at rest.
    pub(super) fn step(
        &mut self,
        p: &HybridParams,
        gyr: &Vec3,
        acc: Option<&Vec3>,
        dt: f64,
    ) -> Option<Vec3> {
        let Some(acc) = acc else {
            // No accelerometer, no proof of stillness.
            self.time = 0.0;
            return None;
        };
        if !self.started {
            (self.gyr_lp, self.acc_lp, self.started) = (*gyr, *acc, true);
            return None;
        }
        let k = dt / (p.rest_tau_s + dt);
        let (mut dev_g, mut dev_a, mut beyond_clip) = (0.0, 0.0, false);
        for i in 0..3 {
            self.gyr_lp[i] += k * (gyr[i] - self.gyr_lp[i]);
            self.acc_lp[i] += k * (acc[i] - self.acc_lp[i]);
            dev_g += (gyr[i] - self.gyr_lp[i]).powi(2);
            dev_a += (acc[i] - self.acc_lp[i]).powi(2);
            // A steady rate beyond any believable bias is a slow turn, not rest.
            beyond_clip |= self.gyr_lp[i].abs() > p.bias_clip;
        }
        if beyond_clip || dev_g >= p.rest_gyr * p.rest_gyr || dev_a >= p.rest_acc * p.rest_acc {
            self.time = 0.0;
            return None;
        }
        self.time += dt;
        (self.time >= p.rest_min_s).then_some(self.gyr_lp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(r: &mut Rest, p: &HybridParams, g: Vec3, a: Vec3, secs: f64) -> Option<Vec3> {
        let dt = 0.01;
        let mut out = None;
        for _ in 0..(secs / dt).round() as usize {
            out = r.step(p, &g, Some(&a), dt);
        }
        out
    }

    #[test]
    fn still_sensor_is_at_rest_after_the_minimum_time_and_reads_its_bias() {
        let p = HybridParams::default();
        let mut r = Rest::default();
        let (bias, up) = ([0.01, -0.004, 0.002], [0.0, 0.0, 9.81]);
        // 1.5 s of samples after the first (which only starts the low-passes).
        assert_eq!(feed(&mut r, &p, bias, up, 1.0), None);
        let b = feed(&mut r, &p, bias, up, 0.6).expect("at rest after 1.6 s");
        assert!((0..3).all(|i| (b[i] - bias[i]).abs() < 1e-15), "{b:?}");
    }

    #[test]
    fn a_turn_a_shake_a_steady_fast_rate_or_no_accelerometer_is_not_rest() {
        let p = HybridParams::default();
        let up = [0.0, 0.0, 9.81];
        let mut r = Rest::default();
        feed(&mut r, &p, [0.0; 3], up, 3.0);
        // A 10 °/s step deviates from the low-pass by more than 2 °/s for a while.
        assert!(r
            .step(&p, &[0.0, 0.0, 10f64.to_radians()], Some(&up), 0.01)
            .is_none());
        assert_eq!(r.time, 0.0);
        let mut r = Rest::default();
        feed(&mut r, &p, [0.0; 3], up, 3.0);
        assert!(r
            .step(&p, &[0.0; 3], Some(&[0.6, 0.0, 9.81]), 0.01)
            .is_none());
        // 3 °/s held for 10 s: steady, but beyond the 2 °/s bias clip.
        let mut r = Rest::default();
        assert_eq!(
            feed(&mut r, &p, [0.0, 3f64.to_radians(), 0.0], up, 10.0),
            None
        );
        let mut r = Rest::default();
        feed(&mut r, &p, [0.0; 3], up, 3.0);
        assert!(r.step(&p, &[0.0; 3], None, 0.01).is_none());
        assert_eq!(r.time, 0.0);
    }
}
