//! Rest detection and the stillness proofs (accelerometer direction, 9-D field heading) that
//! let a quiet stretch's low-passed rate be taken as the gyro bias.

use super::{Mekf, BI};
use crate::quat::Vec3;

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

impl Mekf {
    /// Rest detection on the deviation of gyro and accelerometer from their low-passed values.
    #[inline]
    pub(super) fn rest_step(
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
}
