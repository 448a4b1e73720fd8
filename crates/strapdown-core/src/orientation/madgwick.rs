//! Madgwick's gradient-descent orientation filter (Madgwick 2010 report, Madgwick et al. 2011),
//! IMU (6-D) and MARG (9-D) versions, in ENU.
//!
//! The published filter works in an earth frame with x towards north and z up (NWU: the
//! accelerometer objective compares against `[0, 0, 1]`, the field reference is `[b_x, 0, b_z]`).
//! Here the earth frame is ENU and the reference is `b = [0, b_h, b_z]` (north in y), built from
//! `h = q ⊗ m ⊗ q*` as `b_h = √(h_x² + h_y²)`, `b_z = h_z` (paper eq 45–46).
//!
//! The objective's polynomials are the exact image of the published ones under the NWU → ENU
//! frame change (a fixed 90° rotation about up), not merely their values on the unit sphere. The
//! published forms use `0.5 − q_y² − q_z²` for `½(q_w² + q_x² − q_y² − q_z²)`, which differ off
//! the sphere, and so does their gradient by a radial part — after the gradient is normalised that
//! would change each step slightly. With the exact image every step equals the published step
//! conjugated by the frame change, so the filter agrees with reference implementations to
//! rounding (tested against the `ahrs` package). The gravity rows are unchanged by a rotation
//! about up; the field rows for `b_h` become
//! `[1 − |q|² + 2(q_x q_y + q_w q_z), q_w² − q_x² + q_y² − q_z², 2(q_y q_z − q_w q_x)]`, which on the
//! unit sphere is the second row of `R(q)` (north seen in the sensor frame), as it must be.
//!
//! Each step: `q̇ = ½ q ⊗ ω − β ∇f/|∇f|`, `q ← normalise(q + q̇ dt)` (forward Euler, as published).
//! As published, `∇f` is evaluated at the previous estimate against the new sample, so with
//! perfect data the estimate chatters up to about `(|ω| + 2β) dt` rad around the truth (one
//! sample of rotation plus one normalised gradient step); this is kept to stay the reference
//! algorithm.

use super::baseline::{Baseline, Started};
use super::common::{unit, unit_mag, Init};
use crate::quat::{mul, rotate, Quat, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MadgwickParams {
    /// Gradient step gain β in rad/s (the paper's "gyroscope measurement error").
    pub beta: f64,
    pub init: Init,
}

impl Default for MadgwickParams {
    fn default() -> Self {
        MadgwickParams {
            beta: 0.1,
            init: Init::AccMag,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Madgwick {
    pub params: MadgwickParams,
    started: Started,
}

impl Madgwick {
    pub fn new(params: MadgwickParams) -> Self {
        Madgwick {
            params,
            started: Started::default(),
        }
    }
}

/// Normalised objective gradient `∇f = Jᵀ f` at unit `q` for unit accelerometer `a` and,
/// optionally, unit magnetometer `m`; `None` when it vanishes (already at the optimum).
#[inline]
fn gradient(q: &Quat, a: &Vec3, m: Option<&Vec3>) -> Option<Quat> {
    let [w, x, y, z] = *q;
    let f1 = 2.0 * (x * z - w * y) - a[0];
    let f2 = 2.0 * (w * x + y * z) - a[1];
    let f3 = 1.0 - 2.0 * (x * x + y * y) - a[2];
    // Rows of the Jacobian of the gravity terms, reused by the b_z field terms.
    let j1 = [-2.0 * y, 2.0 * z, -2.0 * w, 2.0 * x];
    let j2 = [2.0 * x, 2.0 * w, 2.0 * z, 2.0 * y];
    let j3 = [0.0, -4.0 * x, -4.0 * y, 0.0];
    let mut g = [0.0; 4];
    for i in 0..4 {
        g[i] = j1[i] * f1 + j2[i] * f2 + j3[i] * f3;
    }
    if let Some(m) = m {
        let h = rotate(q, m);
        let (bh, bz) = (h[0].hypot(h[1]), h[2]);
        let g4 = 1.0 - (w * w + x * x + y * y + z * z) + 2.0 * (x * y + w * z);
        let g5 = w * w - x * x + y * y - z * z;
        let g6 = 2.0 * (y * z - w * x);
        let f4 = bh * g4 + bz * (f1 + a[0]) - m[0];
        let f5 = bh * g5 + bz * (f2 + a[1]) - m[1];
        let f6 = bh * g6 + bz * (f3 + a[2]) - m[2];
        let k4 = [2.0 * (z - w), 2.0 * (y - x), 2.0 * (x - y), 2.0 * (w - z)];
        let k5 = [2.0 * w, -2.0 * x, 2.0 * y, -2.0 * z];
        let k6 = [-2.0 * x, -2.0 * w, 2.0 * z, 2.0 * y];
        for i in 0..4 {
            g[i] += (bh * k4[i] + bz * j1[i]) * f4
                + (bh * k5[i] + bz * j2[i]) * f5
                + (bh * k6[i] + bz * j3[i]) * f6;
        }
    }
    let n = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3]).sqrt();
    (n > 0.0 && n.is_finite()).then(|| [g[0] / n, g[1] / n, g[2] / n, g[3] / n])
}

/// One Madgwick step from unit `q`; `acc`/`mag` are unit vectors or `None` (skipped).
#[inline]
pub fn madgwick_step(
    q: &Quat,
    gyr: &Vec3,
    acc: Option<&Vec3>,
    mag: Option<&Vec3>,
    beta: f64,
    dt: f64,
) -> Quat {
    let qw = mul(q, &[0.0, gyr[0], gyr[1], gyr[2]]);
    let mut qd = [0.5 * qw[0], 0.5 * qw[1], 0.5 * qw[2], 0.5 * qw[3]];
    if let Some(g) = acc.and_then(|a| gradient(q, a, mag)) {
        for i in 0..4 {
            qd[i] -= beta * g[i];
        }
    }
    crate::quat::normalize(&[
        q[0] + qd[0] * dt,
        q[1] + qd[1] * dt,
        q[2] + qd[2] * dt,
        q[3] + qd[3] * dt,
    ])
}

impl Baseline for Madgwick {
    fn started(&self) -> &Started {
        &self.started
    }

    fn started_mut(&mut self) -> (&mut Started, Init) {
        (&mut self.started, self.params.init)
    }

    fn step(&mut self, q: &Quat, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Quat {
        let (a, m) = (unit(acc), unit_mag(mag));
        madgwick_step(q, gyr, a.as_ref(), m.as_ref(), self.params.beta, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::super::common::testutil::{angle, constant_rate, tilt_angle};
    use super::super::common::{run_batch, Timing};
    use super::*;
    use crate::quat::{from_rotvec, normalize};

    #[test]
    fn perfect_data_stays_within_the_published_chatter_bound() {
        let q0 = normalize(&[0.3, -0.2, 0.8, 0.4]);
        let w = [0.4, -0.3, 0.7];
        let beta = 0.1;
        for rate in [100.0, 1000.0] {
            let dt = 1.0 / rate;
            let bound = (crate::quat::norm3(&w) + 2.0 * beta) * dt;
            let (truth, g, a, m) = constant_rate(q0, w, dt, 3000);
            for mag in [Some(&m[..]), None] {
                let mut f = Madgwick::new(MadgwickParams {
                    beta,
                    init: Init::AccMag,
                });
                let mut out = vec![[0.0; 4]; truth.len()];
                run_batch(&mut f, &g, &a, mag, Timing::Rate(rate), &mut out).unwrap();
                // 6-D starts at yaw 0 by convention: score the inclination only.
                let err = |e: &Quat, t: &Quat| {
                    if mag.is_some() {
                        angle(e, t)
                    } else {
                        tilt_angle(e, t)
                    }
                };
                let worst = out
                    .iter()
                    .zip(&truth)
                    .map(|(e, t)| err(e, t))
                    .fold(0.0, f64::max);
                assert!(worst < bound, "{rate} Hz: worst {worst} > {bound}");
                assert!(worst > 0.2 * bound, "suspiciously exact: {worst}");
            }
        }
    }

    #[test]
    fn imu_inclination_converges_from_wrong_start() {
        let q0 = normalize(&[0.9, 0.1, 0.3, -0.2]);
        let w = [0.0, 0.0, 0.3];
        let (truth, g, a, _) = constant_rate(q0, w, 0.01, 2000);
        let wrong = crate::quat::mul(&from_rotvec(&[1.2, -0.6, 0.0]), &q0);
        let beta = 0.3;
        let mut f = Madgwick::new(MadgwickParams {
            beta,
            init: Init::Given(wrong),
        });
        let mut out = vec![[0.0; 4]; truth.len()];
        run_batch(&mut f, &g, &a, None, Timing::Rate(100.0), &mut out).unwrap();
        assert!(tilt_angle(&out[0], &truth[0]) > 1.0);
        let e = tilt_angle(&out[1999], &truth[1999]);
        assert!(e < (0.3 + 2.0 * beta) * 0.01, "{e}");
    }

    #[test]
    fn negated_start_gives_negated_states() {
        let q0 = normalize(&[0.3, -0.2, 0.8, 0.4]);
        let (_, g, a, m) = constant_rate(q0, [0.4, -0.3, 0.7], 0.01, 200);
        let run = |q: Quat| {
            let mut f = Madgwick::new(MadgwickParams {
                beta: 0.2,
                init: Init::Given(q),
            });
            let mut out = vec![[0.0; 4]; g.len()];
            run_batch(&mut f, &g, &a, Some(&m), Timing::Rate(100.0), &mut out).unwrap();
            out
        };
        let neg = [-q0[0], -q0[1], -q0[2], -q0[3]];
        for (p, n) in run(q0).iter().zip(&run(neg)) {
            assert!(p.iter().zip(n).all(|(x, y)| (x + y).abs() < 1e-12));
        }
    }
}
