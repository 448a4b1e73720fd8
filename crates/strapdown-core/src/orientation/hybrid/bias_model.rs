//! What the hybrid's corrections say about the gyro bias, without a steady-state assumption.
//!
//! Small-angle model, navigation frame, left error `ε` (estimate = exp(ε) ⊗ truth). Per sample:
//!
//! 1. prediction: `ε ← ε + R (b − b̂) dt` (`R` sensor → ENU, `b` the true bias);
//! 2. accelerometer low-pass: the stored vector says the estimate is tilted by `ℓ`; a new sample
//!    says `ε`, so `ℓ ← ℓ + k_lp (ε − ℓ)` (horizontal components);
//! 3. inclination correction of the fraction `k = f k_a` of `ℓ`: `ε ← ε − k ℓ`, and since the
//!    store is rotated with the estimate, `ℓ ← (1 − k) ℓ`;
//! 4. heading: the magnetometer says `ε_up + c · ε_h`, where `c = −m_up m_h / |m_h|²` (`m` the
//!    field seen through the estimate): a tilt error turns the levelled field by about
//!    `tan(dip)` times as much; the correction takes `k_m` of it.
//!
//! Everything is linear in `b`, so `ε = A_ε b − B_ε` and `ℓ = A_ℓ b − B_ℓ`, where the
//! sensitivities `A` (rows: navigation axes, columns: sensor axes; s) follow the steps above with
//! `R dt` as input, and `B` (rad) the same with the applied `R b̂ dt`. The measured tilt `ℓ`
//! (and heading error) then observes `A_ℓ b = ℓ + B_ℓ` exactly, whatever the rotation, the gain
//! history or the rejections; the steady-state reading `−δ/dt ≈ R (b − b̂)` (correction rate =
//! drift rate) lags a turning sensor by `τ_lp + τ_a` and, read as bias, settles on the wrong
//! value or slowly.

use crate::quat::{Mat3, Vec3};

#[derive(Clone, Copy, Debug, Default)]
pub(super) struct BiasModel {
    a_eps: [Vec3; 2],
    b_eps: [f64; 2],
    a_lp: [Vec3; 2],
    b_lp: [f64; 2],
    a_up: Vec3,
    b_up: f64,
}

#[inline]
fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl BiasModel {
    /// Step 1 with the prediction's rotation `r` and the bias `bias` it used; `up` also for the
    /// heading (a 9-D stream).
    pub(super) fn predict(&mut self, r: &Mat3, bias: &Vec3, dt: f64, up: bool) {
        for (i, row) in r.iter().take(2).enumerate() {
            for (a, rj) in self.a_eps[i].iter_mut().zip(row) {
                *a += rj * dt;
            }
            self.b_eps[i] += dot(row, bias) * dt;
        }
        if up {
            for (a, rj) in self.a_up.iter_mut().zip(&r[2]) {
                *a += rj * dt;
            }
            self.b_up += dot(&r[2], bias) * dt;
        }
    }

    /// Step 2 with the low-pass fraction `k` (1: no low-pass).
    pub(super) fn low_pass(&mut self, k: f64) {
        for i in 0..2 {
            for j in 0..3 {
                self.a_lp[i][j] += k * (self.a_eps[i][j] - self.a_lp[i][j]);
            }
            self.b_lp[i] += k * (self.b_eps[i] - self.b_lp[i]);
        }
    }

    /// Horizontal axis `i`: the row `h` with `h · b = ℓ_i + B_ℓ,i`, and `B_ℓ,i`.
    pub(super) fn tilt_row(&self, i: usize) -> (Vec3, f64) {
        (self.a_lp[i], self.b_lp[i])
    }

    /// The up row `h` with `h · b = (ε_up + c · ε_h) + B`, and that `B`, for the tilt coupling
    /// `c` of this sample's field.
    pub(super) fn up_row(&self, c: &[f64; 2]) -> (Vec3, f64) {
        let mut h = self.a_up;
        for (j, hj) in h.iter_mut().enumerate() {
            *hj += c[0] * self.a_eps[0][j] + c[1] * self.a_eps[1][j];
        }
        (h, self.b_up + c[0] * self.b_eps[0] + c[1] * self.b_eps[1])
    }

    /// Step 3 with the applied fraction `k`.
    pub(super) fn correct_tilt(&mut self, k: f64) {
        for i in 0..2 {
            for j in 0..3 {
                self.a_eps[i][j] -= k * self.a_lp[i][j];
                self.a_lp[i][j] *= 1.0 - k;
            }
            self.b_eps[i] -= k * self.b_lp[i];
            self.b_lp[i] *= 1.0 - k;
        }
    }

    /// The error `ε = A_ε b − B_ε` (east, north, up; rad) a bias `b` (rad/s) would leave.
    #[cfg(test)]
    pub(super) fn error(&self, b: &Vec3) -> Vec3 {
        [
            dot(&self.a_eps[0], b) - self.b_eps[0],
            dot(&self.a_eps[1], b) - self.b_eps[1],
            dot(&self.a_up, b) - self.b_up,
        ]
    }

    /// Step 4 with the applied fraction `k` and the tilt coupling `c`.
    pub(super) fn correct_up(&mut self, k: f64, c: &[f64; 2]) {
        let (h, bu) = self.up_row(c);
        for (a, hj) in self.a_up.iter_mut().zip(&h) {
            *a -= k * hj;
        }
        self.b_up -= k * bu;
    }
}
