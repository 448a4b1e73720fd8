//! Orientation estimators: the report's eq 3.33 tilt/compass and eq 3.34 Kalman filter, and the
//! complementary, Kalman + complementary hybrid, Madgwick and Mahony baselines, and the
//! error-state Kalman filter (`mekf`)
//! with its offline smoother.
//!
//! Every estimator implements [`OrientationFilter`] (one `update` per sample, for live use) and
//! runs over whole arrays through [`run_batch`], which calls that same `update`, so a batch and a
//! hand-stepped run give identical numbers. Output is the sensor → ENU quaternion `[w, x, y, z]`.
//! [`Filter`] is the closed set of methods, for callers that choose one at run time.

mod baseline;
pub mod common;
pub mod complementary;
pub mod hybrid;
pub mod madgwick;
pub mod mahony;
pub mod mekf;
pub mod mekf_batch;
pub mod seed_kf;

pub use common::{run_batch, BatchError, Init, OrientationFilter, Timing};
pub use complementary::{Complementary, ComplementaryParams};
pub use hybrid::{Hybrid, HybridParams};
pub use madgwick::{Madgwick, MadgwickParams};
pub use mahony::{Mahony, MahonyParams};
pub use mekf::{Mekf, MekfParams};
pub use mekf_batch::{run_many, smooth, MekfOutput};
pub use seed_kf::{SeedKf, SeedKfParams};

use crate::quat::{Quat, Vec3};

/// Eq 3.33 applied to each sample on its own: no state, the gyroscope is ignored.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tilt {
    last: Option<Quat>,
}

impl OrientationFilter for Tilt {
    /// `None` for a sample whose accelerometer (or given magnetometer) is unusable: there is no
    /// state to fall back on.
    fn update(&mut self, _gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, _dt: f64) -> Option<Quat> {
        self.last = crate::tilt::tilt_quat(acc, mag);
        self.last
    }

    fn quat(&self) -> Option<Quat> {
        self.last
    }
}

/// One of the estimators, chosen at run time.
#[derive(Clone, Debug)]
pub enum Filter {
    Tilt(Tilt),
    SeedKf(SeedKf),
    Complementary(Complementary),
    Madgwick(Madgwick),
    Mahony(Mahony),
    Hybrid(Hybrid),
    /// Boxed: its covariance makes it several times larger than the other variants.
    Mekf(Box<Mekf>),
}

impl OrientationFilter for Filter {
    #[inline]
    fn update(&mut self, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Option<Quat> {
        match self {
            Filter::Tilt(f) => f.update(gyr, acc, mag, dt),
            Filter::SeedKf(f) => f.update(gyr, acc, mag, dt),
            Filter::Complementary(f) => f.update(gyr, acc, mag, dt),
            Filter::Madgwick(f) => f.update(gyr, acc, mag, dt),
            Filter::Mahony(f) => f.update(gyr, acc, mag, dt),
            Filter::Hybrid(f) => f.update(gyr, acc, mag, dt),
            Filter::Mekf(f) => f.update(gyr, acc, mag, dt),
        }
    }

    fn quat(&self) -> Option<Quat> {
        match self {
            Filter::Tilt(f) => f.quat(),
            Filter::SeedKf(f) => f.quat(),
            Filter::Complementary(f) => f.quat(),
            Filter::Madgwick(f) => f.quat(),
            Filter::Mahony(f) => f.quat(),
            Filter::Hybrid(f) => f.quat(),
            Filter::Mekf(f) => f.quat(),
        }
    }
}

impl Filter {
    /// [`run_batch`] with the method chosen once, outside the sample loop.
    pub fn run_batch(
        &mut self,
        gyr: &[Vec3],
        acc: &[Vec3],
        mag: Option<&[Vec3]>,
        timing: Timing<'_>,
        out: &mut [Quat],
    ) -> Result<usize, BatchError> {
        match self {
            Filter::Tilt(f) => run_batch(f, gyr, acc, mag, timing, out),
            Filter::SeedKf(f) => run_batch(f, gyr, acc, mag, timing, out),
            Filter::Complementary(f) => run_batch(f, gyr, acc, mag, timing, out),
            Filter::Madgwick(f) => run_batch(f, gyr, acc, mag, timing, out),
            Filter::Mahony(f) => run_batch(f, gyr, acc, mag, timing, out),
            Filter::Hybrid(f) => run_batch(f, gyr, acc, mag, timing, out),
            Filter::Mekf(f) => run_batch(&mut **f, gyr, acc, mag, timing, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::common::testutil::{angle, constant_rate};
    use super::*;
    use crate::quat::normalize;

    fn all() -> Vec<Filter> {
        vec![
            Filter::Tilt(Tilt::default()),
            Filter::SeedKf(SeedKf::new(SeedKfParams::default())),
            Filter::Complementary(Complementary::new(ComplementaryParams::default())),
            Filter::Madgwick(Madgwick::new(MadgwickParams::default())),
            Filter::Mahony(Mahony::new(MahonyParams::default())),
            Filter::Hybrid(Hybrid::new(HybridParams::default())),
            Filter::Mekf(Box::new(Mekf::new(MekfParams::default()))),
        ]
    }

    #[test]
    fn batch_equals_stepping_with_variable_dt() {
        let q0 = normalize(&[0.3, -0.2, 0.8, 0.4]);
        let (_, g, a, m) = constant_rate(q0, [0.4, -0.3, 0.7], 0.01, 400);
        let t: Vec<f64> = (0..g.len())
            .map(|k| 0.01 * k as f64 + 0.003 * ((k * 7 % 5) as f64))
            .collect();
        for (mut batch, mut step) in all().into_iter().zip(all()) {
            let mut out = vec![[0.0; 4]; g.len()];
            batch
                .run_batch(&g, &a, Some(&m), Timing::Times(&t), &mut out)
                .unwrap();
            for k in 0..g.len() {
                let dt = if k == 0 { 0.0 } else { t[k] - t[k - 1] };
                let q = step.update(&g[k], &a[k], Some(&m[k]), dt).unwrap();
                assert_eq!(q, out[k], "{batch:?} sample {k}");
            }
        }
    }

    #[test]
    fn bad_samples_do_not_poison_the_state() {
        let q0 = normalize(&[0.3, -0.2, 0.8, 0.4]);
        let (truth, mut g, mut a, mut m) = constant_rate(q0, [0.0, 0.0, 0.3], 0.01, 600);
        for k in [0, 1, 100, 101, 102, 300] {
            g[k] = [f64::NAN; 3];
            a[k] = [f64::INFINITY, 0.0, 0.0];
            m[k] = [f64::NAN; 3];
        }
        a[400] = [0.0; 3];
        for mut f in all() {
            let mut out = vec![[0.0; 4]; g.len()];
            let uninit = f
                .run_batch(&g, &a, Some(&m), Timing::Rate(100.0), &mut out)
                .unwrap();
            let is_tilt = matches!(f, Filter::Tilt(_));
            assert_eq!(uninit, if is_tilt { 7 } else { 2 }, "{f:?}");
            for k in 2..g.len() {
                let bad = out[k].iter().any(|v| !v.is_finite());
                let expect_bad = is_tilt && [100, 101, 102, 300, 400].contains(&k);
                assert_eq!(bad, expect_bad, "{f:?} sample {k}");
                if !bad {
                    // Madgwick's published step chatters by up to (|ω| + 2β) dt ≈ 0.3°.
                    let e = angle(&out[k], &truth[k]);
                    assert!(e.to_degrees() < 0.3, "{f:?} sample {k}: {}", e.to_degrees());
                }
            }
        }
    }

    #[test]
    fn length_mismatch_is_an_error() {
        let g = vec![[0.0; 3]; 3];
        let a = vec![[0.0, 0.0, 9.8]; 2];
        let mut out = vec![[0.0; 4]; 3];
        let mut f = Filter::Madgwick(Madgwick::new(MadgwickParams::default()));
        let e = f
            .run_batch(&g, &a, None, Timing::Rate(10.0), &mut out)
            .unwrap_err();
        assert_eq!(
            e,
            BatchError::Length {
                name: "acc",
                len: 2,
                expected: 3
            }
        );
    }
}
