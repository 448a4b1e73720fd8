//! The stance aids: the zero-velocity update (about the rolling foot's pivot) and ZARU, and
//! the once-per-stance level-floor, magnetometer-heading and HDE updates.

use super::{wrap, FootIns, IBG, IP, IT, IV};
use crate::quat::{self, Vec3};

impl FootIns {
    pub(super) fn zupt(&mut self, gyr: &Vec3, sigma: f64) {
        let zs = sigma * sigma;
        let h = self.params.zupt_pivot_height;
        let w: Vec3 = std::array::from_fn(|i| gyr[i] - self.bg[i]);
        let w_n = quat::rotate(&self.q, &w);
        // ω × (0, 0, h): a foot rolling about a ground point h below the IMU.
        let z = [h * w_n[1] - self.v[0], -h * w_n[0] - self.v[1], -self.v[2]];
        self.update_direct(&[IV, IV + 1, IV + 2], &z, &[zs; 3]);
        if self.params.use_zaru {
            let z: Vec3 = std::array::from_fn(|i| gyr[i] - self.bg[i]);
            if quat::norm3(&z) < self.params.zaru_gate {
                let za = self.params.zaru_sigma.powi(2);
                self.update_direct(&[IBG, IBG + 1, IBG + 2], &z, &[za; 3]);
            }
        }
    }

    pub(super) fn heading_aids(&mut self, mag: Option<&Vec3>) {
        let s = self.params;
        if s.level_sigma > 0.0 {
            if let Some(p0) = self.last_stance_level {
                let dz = self.p[2] - p0[2];
                let run = (self.p[0] - p0[0]).hypot(self.p[1] - p0[1]);
                // A stair rises as much as it runs; a floor (or a ramp) much less: a
                // height change small against the stride is drift.
                if dz.abs() < s.level_window.max(s.level_slope * run) {
                    self.update_direct(&[IP + 2], &[-dz], &[s.level_sigma.powi(2)]);
                }
            }
            self.last_stance_level = Some(self.p);
        }
        if s.mag_sigma > 0.0 {
            if let (Some(m), Some((psi0, n0, dip0))) = (mag, self.mag_ref) {
                if m.iter().all(|x| x.is_finite()) {
                    let mn = quat::rotate(&self.q, m);
                    let nrm = quat::norm3(&mn);
                    let dip = if nrm > 0.0 {
                        (mn[2] / nrm).asin()
                    } else {
                        f64::NAN
                    };
                    if (nrm - n0).abs() <= s.mag_norm_tol * n0
                        && (dip - dip0).abs() <= s.mag_dip_tol
                    {
                        let z = wrap(psi0 - mn[1].atan2(mn[0]));
                        self.update_direct(&[IT + 2], &[z], &[s.mag_sigma.powi(2)]);
                    }
                }
            }
        }
        if s.hde_sigma > 0.0 {
            if let Some(prev) = self.last_stance_pos {
                let (dx, dy) = (self.p[0] - prev[0], self.p[1] - prev[1]);
                if dx.hypot(dy) >= s.hde_min_stride {
                    let psi = dy.atan2(dx);
                    if self.hde_axis.is_nan() {
                        self.hde_axis = psi;
                    }
                    let quarter = std::f64::consts::FRAC_PI_2;
                    let rel = psi - self.hde_axis;
                    let d = rel - quarter * (rel / quarter).round();
                    // A stride in a turn can pass within the window of an axis: snap only
                    // on a straight stretch, this stride and the one before it both near
                    // the same axis direction.
                    let turn = self.last_stride_heading.map(|h| wrap(psi - h).abs());
                    let straight = turn.is_some_and(|t| t <= 2.0 * s.hde_window);
                    if d.abs() <= s.hde_window && (straight || !s.hde_straight) {
                        let bend = s.hde_turn_gain * turn.unwrap_or(0.0);
                        let var = s.hde_sigma.powi(2) + bend * bend;
                        self.update_direct(&[IT + 2], &[-d], &[var]);
                    }
                    self.last_stride_heading = Some(psi);
                }
            }
            self.last_stance_pos = Some(self.p);
        }
    }
}
