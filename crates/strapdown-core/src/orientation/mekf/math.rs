//! Small numerical helpers of the per-sample path: matrix-vector product, the short-series
//! rotation vector and quaternion step with Newton renormalisation, a small-angle `atan2`, the
//! angle wrap.

use super::N;
use crate::quat::{from_rotvec, mul, normalize, Mat3, Quat, Vec3};

pub(super) fn diag(v: [f64; N]) -> [[f64; N]; N] {
    let mut p = [[0.0; N]; N];
    for i in 0..N {
        p[i][i] = v[i];
    }
    p
}

#[inline]
pub(super) fn finite3(v: &Vec3) -> bool {
    v[0].is_finite() && v[1].is_finite() && v[2].is_finite()
}

#[inline]
pub(super) fn rot(r: &Mat3, v: &Vec3) -> Vec3 {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// `exp(r/2)` as a quaternion: a short series for the small rotations of one sample (no
/// trigonometry; error below 1e-12 for |r| < 0.05 rad), exact otherwise.
#[inline]
pub(super) fn small_rotvec(r: &Vec3) -> Quat {
    let th2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    if th2 < 0.0025 {
        let c = 1.0 - th2 / 8.0 + th2 * th2 / 384.0;
        let k = 0.5 - th2 / 48.0 + th2 * th2 / 3840.0;
        [c, k * r[0], k * r[1], k * r[2]]
    } else {
        from_rotvec(r)
    }
}

/// The rate whose single rotation over `dt` is the interval's, to second order, when the
/// rotation axis moves: `w + (dt/12)·(w_prev × w)`. A gyro sample is the rotation over its own
/// interval; two successive intervals that turn about different axes do not commute, and the
/// rotation vector of the later one gains the classical two-sample coning term
/// `(1/12)·Δθ_prev × Δθ` (Bortz's equation; Savage 1998, Ignagni 1990). It is zero for a fixed
/// axis, and needs no setting.
#[inline]
pub(super) fn coned(w_prev: &Vec3, w: &Vec3, dt: f64) -> Vec3 {
    let k = dt / 12.0;
    [
        w[0] + k * (w_prev[1] * w[2] - w_prev[2] * w[1]),
        w[1] + k * (w_prev[2] * w[0] - w_prev[0] * w[2]),
        w[2] + k * (w_prev[0] * w[1] - w_prev[1] * w[0]),
    ]
}

/// `q ⊗ exp(ω dt / 2)`, renormalised by one Newton step (`q·(3 − |q|²)/2`): the product of
/// two unit quaternions is off unit length only by rounding, which the step removes without a
/// square root.
#[inline]
pub(super) fn integrate_fast(q: &Quat, w: &Vec3, dt: f64) -> Quat {
    let dq = small_rotvec(&[w[0] * dt, w[1] * dt, w[2] * dt]);
    renormalize(&mul(q, &dq))
}

/// Unit length by one Newton step (`p·(3 − |p|²)/2`) when `p` is off only by rounding (the
/// product of unit quaternions): no square root or division on the per-sample path.
#[inline]
pub(super) fn renormalize(p: &Quat) -> Quat {
    let n2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3];
    if (n2 - 1.0).abs() < 1e-6 {
        let k = 0.5 * (3.0 - n2);
        [p[0] * k, p[1] * k, p[2] * k, p[3] * k]
    } else {
        normalize(p)
    }
}

/// `atan2(y, x)`, with a series for the usual small angle (|y| < 0.1 x).
#[inline]
pub(super) fn atan2_small(y: f64, x: f64) -> f64 {
    if x > 0.0 && y.abs() < 0.1 * x {
        let u = y / x;
        let u2 = u * u;
        u * (1.0 - u2 * (1.0 / 3.0 - u2 * (1.0 / 5.0 - u2 * (1.0 / 7.0 - u2 / 9.0))))
    } else {
        y.atan2(x)
    }
}

/// Signed angle difference wrapped to (−π, π].
#[inline]
pub(super) fn wrap(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    if a > pi {
        a - 2.0 * pi
    } else if a <= -pi {
        a + 2.0 * pi
    } else {
        a
    }
}
