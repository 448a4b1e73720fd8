//! What every orientation filter shares: the stepping trait, initialisation, the handling of
//! unusable samples, and the batch loop that calls the same step.

use crate::quat::{normalize, Quat, Vec3};
use crate::tilt::{tilt_quat, usable};
use std::fmt;

/// A causal orientation estimator stepped one sample at a time.
///
/// `update` takes the gyroscope (rad/s), accelerometer (specific force, m/s²) and optionally
/// magnetometer (µT; `None` for a 6-D run) sample and the time `dt` (s) since the previous
/// sample, and returns the sensor → ENU orientation after that sample, or `None` while the
/// filter has not been initialised yet.
///
/// Unusable input never poisons the state:
/// - a non-finite gyroscope sample is replaced by the last finite one (zero before any);
/// - a non-finite or zero accelerometer sample skips the correction (gyro prediction only);
/// - a non-finite or zero magnetometer sample makes that step a 6-D one;
/// - `dt` that is not finite and positive skips the prediction (the batch rejects it instead).
///
/// The first call initialises the state and does not integrate (there is no interval before it),
/// as the reference implementations do. With [`Init::AccMag`] initialisation waits for a sample
/// whose accelerometer (and, if a magnetometer stream is given, magnetometer) is usable.
pub trait OrientationFilter {
    fn update(&mut self, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Option<Quat>;
    /// Current orientation, `None` before initialisation.
    fn quat(&self) -> Option<Quat>;
}

/// How a filter obtains its first orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// Eq 3.33 (tilt and magnetic yaw; yaw 0 without magnetometer) of the first usable sample.
    AccMag,
    /// The identity (sensor axes aligned with east, north, up).
    Identity,
    /// A given sensor → ENU quaternion (normalised; either sign).
    Given(Quat),
}

impl Init {
    /// The initial orientation for this sample, or `None` if it cannot be formed from it.
    pub fn initial(&self, acc: &Vec3, mag: Option<&Vec3>) -> Option<Quat> {
        match self {
            Init::AccMag => tilt_quat(acc, mag),
            Init::Identity => Some(crate::quat::IDENTITY),
            Init::Given(q) => Some(normalize(q)),
        }
    }
}

/// Remembers the last finite gyroscope sample so that a bad one is replaced, not integrated.
#[derive(Clone, Copy, Debug, Default)]
pub struct GyroHold {
    last: Vec3,
}

impl GyroHold {
    #[inline]
    pub fn filter(&mut self, gyr: &Vec3) -> Vec3 {
        if gyr.iter().all(|v| v.is_finite()) {
            self.last = *gyr;
        }
        self.last
    }
}

/// `dt` if finite and positive, else 0 (no prediction).
#[inline]
pub fn sane_dt(dt: f64) -> f64 {
    if dt.is_finite() && dt > 0.0 {
        dt
    } else {
        0.0
    }
}

/// Unit vector of a usable sample.
#[inline]
pub fn unit(v: &Vec3) -> Option<Vec3> {
    let v = usable(v)?;
    let n = crate::quat::norm3(&v);
    Some([v[0] / n, v[1] / n, v[2] / n])
}

/// The unit magnetometer sample when the stream has one and it is usable.
#[inline]
pub fn unit_mag(mag: Option<&Vec3>) -> Option<Vec3> {
    mag.and_then(unit)
}

/// The sample timing of a batch.
#[derive(Clone, Copy, Debug)]
pub enum Timing<'a> {
    /// Constant rate in Hz.
    Rate(f64),
    /// Per-sample interval in s, `dt[k]` ending at sample `k`. `dt[0]` matters only when the
    /// filter is already running (a continued batch); it is not validated, and one that is not
    /// finite and positive means no prediction for that sample.
    Dt(&'a [f64]),
    /// Per-sample time stamps in s, strictly increasing.
    Times(&'a [f64]),
}

/// Why a batch was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum BatchError {
    /// An input has the wrong number of rows.
    Length {
        name: &'static str,
        len: usize,
        expected: usize,
    },
    /// A rate, interval or time stamp that cannot be used, at sample `index`.
    Timing {
        index: usize,
        value: f64,
        what: &'static str,
    },
}

impl fmt::Display for BatchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BatchError::Length {
                name,
                len,
                expected,
            } => write!(f, "{name} has {len} rows, expected {expected} (as gyr)"),
            BatchError::Timing { index, value, what } => {
                write!(f, "sample {index}: {what} (got {value})")
            }
        }
    }
}

impl std::error::Error for BatchError {}

impl Timing<'_> {
    fn check(&self, n: usize) -> Result<(), BatchError> {
        match *self {
            Timing::Rate(r) => {
                if !(r.is_finite() && r > 0.0) {
                    return Err(BatchError::Timing {
                        index: 0,
                        value: r,
                        what: "rate must be finite and positive (Hz)",
                    });
                }
            }
            Timing::Dt(d) => {
                if d.len() != n {
                    return Err(BatchError::Length {
                        name: "dt",
                        len: d.len(),
                        expected: n,
                    });
                }
                if let Some((i, &v)) = d
                    .iter()
                    .enumerate()
                    .skip(1)
                    .find(|(_, v)| !(v.is_finite() && **v > 0.0))
                {
                    return Err(BatchError::Timing {
                        index: i,
                        value: v,
                        what: "dt must be finite and positive (s)",
                    });
                }
            }
            Timing::Times(t) => {
                if t.len() != n {
                    return Err(BatchError::Length {
                        name: "t",
                        len: t.len(),
                        expected: n,
                    });
                }
                if let Some((i, &v)) = t.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(BatchError::Timing {
                        index: i,
                        value: v,
                        what: "time stamp must be finite (s)",
                    });
                }
                if let Some(i) = (1..n).find(|&i| t[i] <= t[i - 1]) {
                    return Err(BatchError::Timing {
                        index: i,
                        value: t[i] - t[i - 1],
                        what: "time stamps must be strictly increasing; step to this sample",
                    });
                }
            }
        }
        Ok(())
    }

    #[inline]
    fn dt(&self, k: usize) -> f64 {
        match *self {
            Timing::Rate(r) => 1.0 / r,
            Timing::Dt(d) => d[k],
            Timing::Times(t) => {
                if k == 0 {
                    0.0
                } else {
                    t[k] - t[k - 1]
                }
            }
        }
    }
}

/// Runs `filter` over whole arrays, writing one sensor → ENU quaternion per sample into `out`
/// (NaN rows before initialisation). Calls exactly [`OrientationFilter::update`], so stepping by
/// hand gives identical numbers. Nothing is allocated per sample. Returns the number of NaN rows
/// (samples before the filter could initialise; for the stateless tilt method, every unusable
/// sample).
pub fn run_batch<F: OrientationFilter + ?Sized>(
    filter: &mut F,
    gyr: &[Vec3],
    acc: &[Vec3],
    mag: Option<&[Vec3]>,
    timing: Timing<'_>,
    out: &mut [Quat],
) -> Result<usize, BatchError> {
    let n = gyr.len();
    let len = |name, len| {
        if len == n {
            Ok(())
        } else {
            Err(BatchError::Length {
                name,
                len,
                expected: n,
            })
        }
    };
    len("acc", acc.len())?;
    if let Some(m) = mag {
        len("mag", m.len())?;
    }
    len("out", out.len())?;
    timing.check(n)?;
    let mut uninit = 0;
    for k in 0..n {
        let q = filter.update(&gyr[k], &acc[k], mag.map(|m| &m[k]), timing.dt(k));
        out[k] = q.unwrap_or_else(|| {
            uninit += 1;
            [f64::NAN; 4]
        });
    }
    Ok(uninit)
}

#[cfg(test)]
pub(crate) mod testutil {
    //! Synthetic sensor data from a known orientation trajectory.
    use crate::quat::{integrate, rotate_inv, Quat, Vec3};

    pub(crate) const G: f64 = 9.81;

    /// Rotation angle between two orientations, accurate near zero (`acos` of the dot product
    /// loses half the digits there).
    pub(crate) fn angle(a: &Quat, b: &Quat) -> f64 {
        let e = crate::quat::mul(&crate::quat::conj(a), b);
        2.0 * crate::quat::norm3(&[e[1], e[2], e[3]]).atan2(e[0].abs())
    }

    /// Angle between the up directions seen by two orientations (heading-free error), rad.
    pub(crate) fn tilt_angle(a: &Quat, b: &Quat) -> f64 {
        let (u, v) = (
            crate::quat::gravity_up_in_sensor(a),
            crate::quat::gravity_up_in_sensor(b),
        );
        crate::quat::norm3(&crate::quat::cross(&u, &v)).atan2(crate::quat::dot(&u, &v))
    }

    /// Worst rotation angle (rad) of `f` against the truth over a batch of perfect data at a
    /// constant rate of 100 Hz: a constant body rate from a tilted, turned start.
    pub(crate) fn worst_on_constant_rate<F: super::OrientationFilter>(f: &mut F) -> f64 {
        let q0 = crate::quat::normalize(&[0.3, -0.2, 0.8, 0.4]);
        let (truth, g, a, m) = constant_rate(q0, [0.4, -0.3, 0.7], 0.01, 3000);
        let mut out = vec![[0.0; 4]; truth.len()];
        super::run_batch(f, &g, &a, Some(&m), super::Timing::Rate(100.0), &mut out).unwrap();
        out.iter()
            .zip(&truth)
            .map(|(e, t)| angle(e, t))
            .fold(0.0, f64::max)
    }

    /// The bias-learning case of the filters that estimate a gyroscope offset: a 300 s
    /// constant turn at 100 Hz with the offset [`GYRO_BIAS`] added to every gyro sample.
    /// Returns `(q0, truth, gyr, acc, mag)`.
    pub(crate) fn biased_turn() -> (Quat, Vec<Quat>, Vec<Vec3>, Vec<Vec3>, Vec<Vec3>) {
        let q0 = crate::quat::normalize(&[0.9, 0.1, 0.3, -0.2]);
        let (truth, g, a, m) = constant_rate(q0, [0.1, 0.2, -0.3], 0.01, 30000);
        let b = GYRO_BIAS;
        let g = g.iter().map(|w| [w[0] + b[0], w[1] + b[1], w[2] + b[2]]);
        (q0, truth, g.collect(), a, m)
    }

    /// rad/s, see [`biased_turn`].
    pub(crate) const GYRO_BIAS: Vec3 = [0.02, -0.01, 0.015];

    pub(crate) fn field() -> Vec3 {
        crate::tilt::tests::earth_field(64.0, 49.0)
    }

    /// Truth and perfect gyr/acc/mag for a constant body rate `w` from `q0`, `n` samples at `dt`.
    /// The gyro sample `k` is the rate over the interval ending at `k`, as the filters assume.
    pub(crate) fn constant_rate(
        q0: Quat,
        w: Vec3,
        dt: f64,
        n: usize,
    ) -> (Vec<Quat>, Vec<Vec3>, Vec<Vec3>, Vec<Vec3>) {
        let m = field();
        let mut q = q0;
        let (mut tq, mut g, mut a, mut mm) = (vec![], vec![], vec![], vec![]);
        for k in 0..n {
            if k > 0 {
                q = integrate(&q, &w, dt);
            }
            tq.push(q);
            g.push(w);
            a.push(rotate_inv(&q, &[0.0, 0.0, G]));
            mm.push(rotate_inv(&q, &m));
        }
        (tq, g, a, mm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_errors_name_the_sample() {
        let t = [0.0, 0.1, 0.1, 0.3];
        let e = Timing::Times(&t).check(4).unwrap_err();
        assert!(matches!(e, BatchError::Timing { index: 2, .. }), "{e}");
        let d = [f64::NAN, 0.1, -0.1];
        let e = Timing::Dt(&d).check(3).unwrap_err();
        assert!(matches!(e, BatchError::Timing { index: 2, .. }), "{e}");
        assert!(Timing::Rate(0.0).check(3).is_err());
        assert!(Timing::Dt(&d[..2]).check(3).is_err());
    }

    #[test]
    fn gyro_hold_keeps_last_finite() {
        let mut h = GyroHold::default();
        assert_eq!(h.filter(&[f64::NAN, 0.0, 0.0]), [0.0; 3]);
        assert_eq!(h.filter(&[1.0, 2.0, 3.0]), [1.0, 2.0, 3.0]);
        assert_eq!(h.filter(&[f64::INFINITY, 0.0, 0.0]), [1.0, 2.0, 3.0]);
    }
}
