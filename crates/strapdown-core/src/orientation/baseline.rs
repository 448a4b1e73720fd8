//! The stepping scaffold the quaternion baselines (complementary, hybrid, Madgwick, Mahony)
//! share, so that the rules of [`OrientationFilter`] live in one place: start on the first sample
//! [`Init`] can use, replace a non-finite gyroscope sample by the last finite one, and predict
//! over `dt` only when it is finite and positive. Each filter supplies only its own step.

use super::common::{sane_dt, GyroHold, Init, OrientationFilter};
use crate::quat::{Quat, Vec3};

/// The orientation once started (sensor → ENU) and the gyroscope hold.
#[derive(Clone, Copy, Debug, Default)]
pub struct Started {
    q: Option<Quat>,
    gyro: GyroHold,
}

/// A quaternion filter stepped through the shared scaffold; every `Baseline` is an
/// [`OrientationFilter`].
pub trait Baseline {
    fn started(&self) -> &Started;
    /// The scaffold's state and the filter's [`Init`] (read at each start, not kept, so that
    /// changing the parameters before the first sample takes effect).
    fn started_mut(&mut self) -> (&mut Started, Init);
    /// Called once, on the sample that started the filter at `q0`.
    fn on_start(&mut self, _q0: &Quat, _acc: &Vec3) {}
    /// One step from the running orientation `q` with the held gyroscope sample `gyr` (rad/s)
    /// over `dt` (s; 0 means no prediction), the raw `acc` and `mag` of this sample.
    fn step(&mut self, q: &Quat, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Quat;
}

impl<F: Baseline> OrientationFilter for F {
    fn update(&mut self, gyr: &Vec3, acc: &Vec3, mag: Option<&Vec3>, dt: f64) -> Option<Quat> {
        let (s, init) = self.started_mut();
        let Some(q) = s.q else {
            s.q = init.initial(acc, mag);
            let q0 = s.q;
            if let Some(q0) = &q0 {
                self.on_start(q0, acc);
            }
            return q0;
        };
        let gyr = s.gyro.filter(gyr);
        let q = self.step(&q, &gyr, acc, mag, sane_dt(dt));
        self.started_mut().0.q = Some(q);
        Some(q)
    }

    fn quat(&self) -> Option<Quat> {
        self.started().q
    }
}
