//! Magnetic disturbance gate of the hybrid (the logic of Laidig & Seel's VQF, 2023, §3.4, with
//! its thresholds): a homogeneous field keeps its norm and its dip (the angle below the horizon
//! in the navigation frame) whatever the sensor does; a magnet or iron nearby changes them.
//!
//! - A sample whose norm is within `mag_norm_rel` (relative) and whose dip is within
//!   `mag_dip` of the reference is accepted, and the reference follows it with time constant
//!   `mag_ref_tau_s` (a slowly changing indoor field).
//! - Any other sample is rejected. It starts (or continues) a candidate reference; one that
//!   stays steady for `mag_new_s` of turning faster than `mag_new_min_gyr` becomes the
//!   reference (a field constant under rotation is homogeneous — a magnet carried with the
//!   sensor is not; this recovers from a reference taken in a disturbed spot).
//! - After `mag_max_reject_s` of continuous rejection the field is used again, at a lower gain
//!   (`tau_mag_s · mag_reject_factor`): gyro heading drift unbounded in time is worse than a
//!   disturbed field at half weight.
//!
//! The first sample is the first reference. `mag_norm_rel = 0` turns the gate off.

use super::HybridParams;
use crate::quat::{norm3, Vec3};

/// What the gate allows for one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum MagUse {
    /// Heading correction at `tau_mag_s`; the bias filter may use it.
    Accept,
    /// Heading correction at `tau_mag_s · mag_reject_factor`; not used for the bias.
    Fallback,
    Reject,
}

#[derive(Clone, Copy, Debug, Default)]
pub(super) struct MagGate {
    norm: f64,
    dip: f64,
    have_ref: bool,
    cand_norm: f64,
    cand_dip: f64,
    cand_time: f64,
    have_cand: bool,
    reject_time: f64,
}

/// Norm (µT) and dip (rad, positive below the horizon) of a navigation-frame field.
fn norm_dip(mn: &Vec3) -> (f64, f64) {
    (norm3(mn), (-mn[2]).atan2(mn[0].hypot(mn[1])))
}

impl MagGate {
    /// `mn`: the field in the navigation frame of the current estimate (µT); `rate`: the
    /// bias-corrected angular rate (rad/s); `dt` (s).
    pub(super) fn step(&mut self, p: &HybridParams, mn: &Vec3, rate: f64, dt: f64) -> MagUse {
        if p.mag_norm_rel <= 0.0 {
            return MagUse::Accept;
        }
        let (n, dip) = norm_dip(mn);
        if !self.have_ref {
            (self.norm, self.dip, self.have_ref) = (n, dip, true);
        }
        let close = |rn: f64, rd: f64| {
            (n - rn).abs() <= p.mag_norm_rel * rn && (dip - rd).abs() <= p.mag_dip
        };
        let k = dt / (p.mag_ref_tau_s + dt);
        if close(self.norm, self.dip) {
            self.norm += k * (n - self.norm);
            self.dip += k * (dip - self.dip);
            self.reject_time = 0.0;
            self.have_cand = false;
            return MagUse::Accept;
        }
        if self.have_cand && close(self.cand_norm, self.cand_dip) {
            self.cand_norm += k * (n - self.cand_norm);
            self.cand_dip += k * (dip - self.cand_dip);
            if rate > p.mag_new_min_gyr {
                self.cand_time += dt;
            }
        } else {
            (self.cand_norm, self.cand_dip) = (n, dip);
            (self.cand_time, self.have_cand) = (0.0, true);
        }
        if self.cand_time >= p.mag_new_s {
            (self.norm, self.dip) = (self.cand_norm, self.cand_dip);
            self.have_cand = false;
            self.reject_time = 0.0;
            return MagUse::Accept;
        }
        self.reject_time += dt;
        if self.reject_time > p.mag_max_reject_s {
            MagUse::Fallback
        } else {
            MagUse::Reject
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A field of norm `n` µT and dip `dip_deg`, pointing north.
    fn field(n: f64, dip_deg: f64) -> Vec3 {
        let d = dip_deg.to_radians();
        [0.0, n * d.cos(), -n * d.sin()]
    }

    fn run(g: &mut MagGate, p: &HybridParams, m: Vec3, rate: f64, secs: f64) -> Vec<MagUse> {
        let dt = 0.01;
        (0..(secs / dt).round() as usize)
            .map(|_| g.step(p, &m, rate, dt))
            .collect()
    }

    #[test]
    fn norm_and_dip_thresholds() {
        let p = HybridParams::default();
        let (n, dip) = norm_dip(&field(49.0, 64.0));
        assert!((n - 49.0).abs() < 1e-12 && (dip - 64f64.to_radians()).abs() < 1e-12);
        for (m, want) in [
            (field(49.0 * 1.09, 64.0), MagUse::Accept),
            (field(49.0 * 1.11, 64.0), MagUse::Reject),
            (field(49.0 * 0.89, 64.0), MagUse::Reject),
            (field(49.0, 73.0), MagUse::Accept),
            (field(49.0, 53.0), MagUse::Reject),
        ] {
            let mut g = MagGate::default();
            g.step(&p, &field(49.0, 64.0), 0.0, 0.01);
            assert_eq!(g.step(&p, &m, 0.0, 0.01), want, "{m:?}");
        }
        let off = HybridParams {
            mag_norm_rel: 0.0,
            ..p
        };
        let mut g = MagGate::default();
        g.step(&off, &field(49.0, 64.0), 0.0, 0.01);
        assert_eq!(
            g.step(&off, &field(200.0, -10.0), 0.0, 0.01),
            MagUse::Accept
        );
    }

    #[test]
    fn long_rejection_falls_back_and_a_new_field_is_taken_only_while_turning() {
        let p = HybridParams::default();
        let mut g = MagGate::default();
        run(&mut g, &p, field(49.0, 64.0), 0.0, 1.0);
        // A disturbed field at rest: rejected for 60 s, then used at the lower gain, and never
        // taken as the new reference (no turning proves it homogeneous).
        let u = run(&mut g, &p, field(70.0, 40.0), 0.0, 100.0);
        let first_fallback = u.iter().position(|&x| x == MagUse::Fallback).unwrap();
        assert_eq!(first_fallback, 6000, "rejected for exactly 60 s");
        assert!(u[6000..].iter().all(|&x| x == MagUse::Fallback));
        // The same field while turning at 30 °/s: taken after 20 s of turning.
        let mut g = MagGate::default();
        run(&mut g, &p, field(49.0, 64.0), 0.0, 1.0);
        let u = run(&mut g, &p, field(70.0, 40.0), 30f64.to_radians(), 30.0);
        let taken = u.iter().position(|&x| x == MagUse::Accept).unwrap();
        assert!((1999..=2001).contains(&taken), "{taken}");
        assert!(u[taken..].iter().all(|&x| x == MagUse::Accept));
        assert_eq!(g.step(&p, &field(49.0, 64.0), 0.0, 0.01), MagUse::Reject);
    }

    #[test]
    fn reference_follows_a_slow_drift_within_the_gate() {
        // The norm grows steadily by a fraction ρ per second; a first-order tracker lags it by
        // ρ·τ (first order), 4 % at 0.2 %/s (every sample accepted) but 20 % at 1 %/s, beyond
        // the 10 % gate.
        let p = HybridParams::default();
        for (rate, all_accepted) in [(0.002, true), (0.01, false)] {
            let mut g = MagGate::default();
            let dt = 0.01;
            let ok = (0..10000).all(|i| {
                let m = field(49.0 * (1.0 + rate * i as f64 * dt), 64.0);
                g.step(&p, &m, 0.0, dt) == MagUse::Accept
            });
            assert_eq!(ok, all_accepted, "{rate}");
        }
    }
}
