//! A 15-state error-state Kalman filter for a foot-mounted IMU, aided by zero-velocity
//! (ZUPT) and zero-angular-rate (ZARU) updates, with optional magnetometer heading and
//! heuristic drift elimination (HDE, the report's reference \[51\]: Ju, Lee, Park, Lee & Park,
//! "Advanced heuristic drift elimination for indoor pedestrian navigation", IPIN 2014).
//!
//! Nominal state: position `p` and velocity `v` (ENU, m, m/s), orientation `q` (sensor → ENU),
//! accelerometer bias `b_a` (m/s²) and gyroscope bias `b_g` (rad/s), both in the sensor frame.
//! Error state `δx = [δp, δv, δθ, δb_a, δb_g]` with the attitude error in the navigation frame
//! (`q_true = exp(δθ) ⊗ q`). Linearised dynamics:
//! `δṗ = δv`, `δv̇ = −[C f]× δθ − C δb_a`, `δθ̇ = −C δb_g`, biases random walks.
//! The transition matrix is `I + A dt`, nearly all zero: the covariance is propagated with the
//! 3×3 blocks that are not (a few hundred multiplications instead of 2·15³).
//!
//! Updates (each a few state indices observed directly, so `H` is never formed):
//! ZUPT `0 − v = δv`; ZARU `ω_meas − b_g = δb_g`; heading `ψ_ref − ψ_est = δθ_z` (from the
//! magnetometer, or from the stride direction snapped to the building's axes for HDE); level
//! floor `z_prev − z = δp_z` when a stance is within a few cm of the previous one's height. The
//! heading and level aids run once per stance, after it has lasted `heading_settle_s`, because the
//! samples of one stance are not independent measurements.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use crate::quat::{self, Quat, Vec3};

mod aids;
mod cov;
mod fixes;
mod params;
mod run;
#[cfg(test)]
mod tests;

pub use fixes::{FixGate, FixResult, PositionFix};
pub use params::FootInsParams;
pub use run::{run, run_with_fixes};

const N: usize = 15;
type Cov = [[f64; N]; N];
const IP: usize = 0;
const IV: usize = 3;
const IT: usize = 6;
const IBA: usize = 9;
const IBG: usize = 12;

/// The input sample was not finite: the last finite one was used instead.
pub const FLAG_HELD: u8 = 1;
/// The interval before this sample exceeded `max_gap_s`: motion over it is unknown.
pub const FLAG_GAP: u8 = 2;
/// No zero-velocity update for more than `max_unaided_s`: position drifts freely.
pub const FLAG_NO_ZUPT: u8 = 4;
/// A gyroscope reading within 1 % of its axis's range is taken as clipped.
pub const CLIP_FRACTION: f64 = 0.99;

/// The filter's output for one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InsSample {
    pub pos: Vec3,
    pub vel: Vec3,
    pub quat: Quat,
    pub acc_bias: Vec3,
    pub gyr_bias: Vec3,
    /// Standard deviations of position (m) and yaw (rad) from the covariance.
    pub pos_std: Vec3,
    pub yaw_std: f64,
    /// `FLAG_*` bits.
    pub flags: u8,
}

/// The filter state, stepped one sample at a time.
#[derive(Clone, Debug)]
pub struct FootIns {
    pub params: FootInsParams,
    p: Vec3,
    v: Vec3,
    q: Quat,
    ba: Vec3,
    bg: Vec3,
    cov: Cov,
    last_gyr: Vec3,
    last_acc: Vec3,
    unaided_s: f64,
    stance_s: f64,
    heading_done: bool,
    mag_ref: Option<(f64, f64, f64)>,
    last_stance_pos: Option<Vec3>,
    last_stride_heading: Option<f64>,
    last_stance_level: Option<Vec3>,
    hde_axis: f64,
    gap_pending: bool,
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

fn yaw_of(q: &Quat) -> f64 {
    let [w, x, y, z] = *q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

impl FootIns {
    /// A filter at `pos0` with orientation `q0` (sensor → ENU), at rest.
    pub fn new(params: FootInsParams, pos0: Vec3, q0: Quat) -> Self {
        let mut cov = [[0.0; N]; N];
        let s = &params;
        let diag = [
            (IP, s.init_pos_sigma),
            (IV, s.init_vel_sigma),
            (IBA, s.init_acc_bias_sigma),
            (IBG, s.init_gyr_bias_sigma),
        ];
        for (i0, sd) in diag {
            for i in 0..3 {
                cov[i0 + i][i0 + i] = sd * sd;
            }
        }
        cov[IT][IT] = s.init_tilt_sigma.powi(2);
        cov[IT + 1][IT + 1] = s.init_tilt_sigma.powi(2);
        cov[IT + 2][IT + 2] = s.init_yaw_sigma.powi(2);
        FootIns {
            params,
            p: pos0,
            v: [0.0; 3],
            q: quat::normalize(&q0),
            ba: [0.0; 3],
            bg: [0.0; 3],
            cov,
            last_gyr: [0.0; 3],
            last_acc: [0.0, 0.0, params.g],
            unaided_s: 0.0,
            stance_s: 0.0,
            heading_done: false,
            mag_ref: None,
            last_stance_pos: None,
            last_stride_heading: None,
            last_stance_level: None,
            hde_axis: params.hde_axis,
            gap_pending: false,
        }
    }

    /// Sets the gyroscope bias estimate (rad/s, sensor frame), e.g. from a rest before the walk.
    pub fn set_gyr_bias(&mut self, bg: Vec3) {
        self.bg = bg;
    }

    /// Sets the reference magnetic field (µT, sensor frame) seen at orientation `self.q`: its
    /// horizontal heading in ENU, norm and dip become the references of the heading aid.
    pub fn set_mag_reference(&mut self, mag: &Vec3) {
        if mag.iter().all(|x| x.is_finite()) && quat::norm3(mag) > 0.0 {
            let m = quat::rotate(&self.q, mag);
            let nrm = quat::norm3(&m);
            let dip = (m[2] / nrm).asin();
            self.mag_ref = Some((m[1].atan2(m[0]), nrm, dip));
        }
    }

    /// Propagates over `dt` s with one sample; a finite positive `zupt_sigma` (m/s) asks for a
    /// zero-velocity update with that noise (and ZARU), NaN for none; `mag` (µT) feeds the
    /// heading aid when enabled.
    pub fn step(
        &mut self,
        gyr: &Vec3,
        acc: &Vec3,
        mag: Option<&Vec3>,
        dt: f64,
        zupt_sigma: f64,
    ) -> u8 {
        let zv = zupt_sigma.is_finite() && zupt_sigma > 0.0;
        let mut flags = 0u8;
        let ok = gyr.iter().chain(acc.iter()).all(|x| x.is_finite());
        let (gyr, acc) = if ok {
            self.last_gyr = *gyr;
            self.last_acc = *acc;
            (*gyr, *acc)
        } else {
            flags |= FLAG_HELD;
            (self.last_gyr, self.last_acc)
        };
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        if dt > self.params.max_gap_s {
            // Motion over a gap is unknown: keep the state, widen position and velocity.
            flags |= FLAG_GAP;
            self.gap_pending = true;
            let s2 = (self.params.acc_noise * 10.0).powi(2) * dt;
            for i in 0..3 {
                self.cov[IV + i][IV + i] += s2;
                self.cov[IP + i][IP + i] += s2 * dt * dt;
            }
        } else if dt > 0.0 {
            self.propagate(&gyr, &acc, dt);
        }
        self.unaided_s += dt;
        if zv && ok {
            self.zupt(&gyr, zupt_sigma);
            self.unaided_s = 0.0;
            self.gap_pending = false;
            self.stance_s += dt;
            if !self.heading_done && self.stance_s >= self.params.heading_settle_s {
                self.heading_done = true;
                self.heading_aids(mag);
            }
        } else {
            self.stance_s = 0.0;
            self.heading_done = false;
        }
        if self.gap_pending {
            flags |= FLAG_GAP;
        }
        if self.unaided_s > self.params.max_unaided_s {
            flags |= FLAG_NO_ZUPT;
        }
        flags
    }

    /// The current state as an output sample with `flags`.
    pub fn sample(&self, flags: u8) -> InsSample {
        InsSample {
            pos: self.p,
            vel: self.v,
            quat: self.q,
            acc_bias: self.ba,
            gyr_bias: self.bg,
            pos_std: std::array::from_fn(|i| self.cov[IP + i][IP + i].max(0.0).sqrt()),
            yaw_std: self.cov[IT + 2][IT + 2].max(0.0).sqrt(),
            flags,
        }
    }

    pub fn yaw(&self) -> f64 {
        yaw_of(&self.q)
    }
}
