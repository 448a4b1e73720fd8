//! Covariance prediction over an update interval (block structure) and the scalar
//! measurement update with Schmidt consider states.

use super::{Mekf, BI, HOLD_BIAS, HOLD_BIAS_UP, HOLD_HEADING, HOLD_SCALE, N, SC, TH};
use crate::quat::{Mat3, Vec3};

impl Mekf {
    /// Covariance prediction `P ← Φ P Φᵀ + Q` over `t`, `Φ = [[I, G], [0, I]]` with the attitude
    /// row `G = [R diag(ū) t, −R t]` on the parameters (scale, bias), `ū` the mean bias-corrected
    /// rate: exploits the block structure (no 9×9 products).
    #[inline]
    pub(super) fn predict_cov(&mut self, r: &Mat3, t: f64, u_mean: &Vec3, w2: f64) {
        let p = &mut self.p;
        const M: usize = N - SC;
        let mut g = [[0.0; M]; 3];
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] = r[i][j] * u_mean[j] * t;
                g[i][3 + j] = -r[i][j] * t;
            }
        }
        // With A = P_θθ, B = P_θp, C = P_pp: B' = B + G C, A' = A + G Bᵀ + B' Gᵀ.
        let mut bn = [[0.0; M]; 3];
        let mut bo = [[0.0; M]; 3];
        for i in 0..3 {
            for j in 0..M {
                let mut v = 0.0;
                for k in 0..M {
                    v += g[i][k] * p[SC + k][SC + j];
                }
                bo[i][j] = p[TH + i][SC + j];
                bn[i][j] = bo[i][j] + v;
            }
        }
        let pr = &self.params;
        let qth =
            (pr.gyro_noise * pr.gyro_noise + pr.gyro_scale_noise * pr.gyro_scale_noise * w2) * t;
        let qs = pr.scale_rw * pr.scale_rw * t;
        let qb = pr.bias_rw * pr.bias_rw * t;
        for i in 0..3 {
            for j in i..3 {
                let mut v = p[i][j];
                for k in 0..M {
                    v += g[i][k] * bo[j][k] + bn[i][k] * g[j][k];
                }
                p[i][j] = v;
                p[j][i] = v;
            }
            p[i][i] += qth;
            p[SC + i][SC + i] += qs;
            p[BI + i][BI + i] += qb;
            for j in 0..M {
                p[i][SC + j] = bn[i][j];
                p[SC + j][i] = bn[i][j];
            }
        }
        // Heading is unobservable in 6-D: keep its variance finite and meaningful (≤ π²).
        let cap = std::f64::consts::PI * std::f64::consts::PI;
        if p[2][2] > cap {
            let s = (cap / p[2][2]).sqrt();
            for j in 0..N {
                if j != 2 {
                    p[2][j] *= s;
                    p[j][2] *= s;
                }
            }
            p[2][2] = cap;
        }
    }

    /// Scalar update of component `i` of the error state with residual `r` (already net of the
    /// accumulated correction `dx`) and variance `rv`.
    /// The parameter blocks named in `hold` ([`HOLD_SCALE`], [`HOLD_BIAS`]) are consider states
    /// (Schmidt-Kalman): not corrected, their block keeps its covariance, and the
    /// cross-covariance stays consistent with the suboptimal gain. [`HOLD_BIAS_UP`] holds only
    /// the bias component along the unit sensor-frame vector `bias_hold_dir`.
    #[inline(always)]
    pub(super) fn scalar_update(&mut self, dx: &mut [f64; N], i: usize, r: f64, rv: f64, hold: u8) {
        let p = &mut self.p;
        let inv_s = 1.0 / (p[i][i] + rv);
        let mut k = [0.0; N];
        let row = p[i];
        let innov = r - dx[i];
        if hold == 0 {
            for j in 0..N {
                k[j] = row[j] * inv_s;
                dx[j] += k[j] * innov;
            }
            // Full rows (contiguous, vectorisable) in a form that is bitwise symmetric:
            // (row_a·row_b)·inv_s is the same product for (a, b) and (b, a).
            for a in 0..N {
                for b in 0..N {
                    p[a][b] -= (row[a] * row[b]) * inv_s;
                }
            }
            return;
        }
        // Held blocks: gain 0, and P − K h P − P hᵀ Kᵀ + K S Kᵀ (h P = row) written as
        // P − k cᵀ − row kᵀ with c = row − k S (0 where corrected, row where held).
        let mut c = [0.0; N];
        for j in 0..N {
            let on = match j {
                SC..BI => hold & HOLD_SCALE == 0,
                BI.. => hold & HOLD_BIAS == 0,
                2 => hold & HOLD_HEADING == 0,
                _ => true,
            };
            if on {
                k[j] = row[j] * inv_s;
            } else {
                c[j] = row[j];
            }
        }
        if hold & (HOLD_BIAS | HOLD_BIAS_UP) == HOLD_BIAS_UP {
            // Only the bias component along `bias_hold_dir` is held: the gain loses its
            // projection on that direction, which moves to `c` (c = row − k S still holds).
            let v = &self.bias_hold_dir;
            let pv = (0..3).map(|a| v[a] * row[BI + a]).sum::<f64>();
            for a in 0..3 {
                k[BI + a] -= v[a] * pv * inv_s;
                c[BI + a] = v[a] * pv;
            }
        }
        for j in 0..N {
            dx[j] += k[j] * innov;
        }
        // As above, bitwise symmetric: k_a·c_b + k_b·c_a is one sum of the same two products
        // for (a, b) and (b, a), and row·k = k·c + k·k·S summed likewise.
        let s_inn = p[i][i] + rv;
        for a in 0..N {
            for b in 0..N {
                p[a][b] -= (k[a] * c[b] + k[b] * c[a]) + (k[a] * k[b]) * s_inn;
            }
        }
    }
}
