//! The magnetometer's reference field and disturbance gate (norm and dip against the tracked
//! reference, the new-field acceptance logic, the noise scaling of slightly distorted fields).

use super::Mekf;
use crate::quat::Vec3;

/// Tracked magnetic reference and the disturbance logic's state.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct MagState {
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

impl Mekf {
    pub(super) fn mag_start(&mut self, mn: &Vec3) {
        let n = crate::quat::norm3(mn);
        if n > 0.0 {
            self.mag.ref_norm = n;
            self.mag.ref_dip = (-mn[2] / n).clamp(-1.0, 1.0);
            self.mag.have_ref = true;
        }
    }

    /// Magnetic disturbance logic; returns the heading-noise variance multiplier to use, or `None`
    /// when the sample is rejected.
    #[inline]
    pub(super) fn mag_gate(&mut self, mn: &Vec3, rate2: f64, dt: f64) -> Option<f64> {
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
}
