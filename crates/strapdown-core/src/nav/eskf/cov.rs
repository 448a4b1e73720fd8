//! Covariance propagation over one sample (the sparse `F P Fᵀ`, the widening for clipped gyro
//! samples) and the Kalman measurement updates (direct-index and general-row in Joseph form),
//! with the injection of their correction into the nominal state.

use super::{Cov, FootIns, CLIP_FRACTION, IBA, IBG, IP, IT, IV, N};
use crate::quat::{self, Mat3, Vec3};

#[inline]
pub(super) fn skew(a: &Vec3) -> Mat3 {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}

/// `out[r][c] += Σ_k m[r][k] · cov[i0+k][c]` for the 3 rows of block row `o0` and all columns.
#[inline]
fn add_block_rows(out: &mut Cov, o0: usize, m: &Mat3, src: &Cov, i0: usize) {
    for r in 0..3 {
        for c in 0..N {
            out[o0 + r][c] +=
                m[r][0] * src[i0][c] + m[r][1] * src[i0 + 1][c] + m[r][2] * src[i0 + 2][c];
        }
    }
}

/// `out[r][o0+c] += Σ_k src[r][i0+k] · m[c][k]` (right-multiplication by `mᵀ`).
#[inline]
fn add_block_cols(out: &mut Cov, o0: usize, m: &Mat3, src: &Cov, i0: usize) {
    for row in 0..N {
        for c in 0..3 {
            out[row][o0 + c] +=
                src[row][i0] * m[c][0] + src[row][i0 + 1] * m[c][1] + src[row][i0 + 2] * m[c][2];
        }
    }
}

impl FootIns {
    pub(super) fn propagate(&mut self, gyr: &Vec3, acc: &Vec3, dt: f64) {
        let w: Vec3 = std::array::from_fn(|i| gyr[i] - self.bg[i]);
        let f: Vec3 = std::array::from_fn(|i| acc[i] - self.ba[i]);
        let q_mid = quat::integrate(&self.q, &w, 0.5 * dt);
        let q_f = quat::integrate(&self.q, &w, self.params.acc_attitude * dt);
        self.q = quat::integrate(&self.q, &w, dt);
        let f_n = quat::rotate(&q_f, &f);
        let a = [f_n[0], f_n[1], f_n[2] - self.params.g];
        for i in 0..3 {
            self.p[i] += self.v[i] * dt + 0.5 * a[i] * dt * dt;
            self.v[i] += a[i] * dt;
        }
        let c = quat::to_matrix(&q_mid);
        let c_f = quat::to_matrix(&q_f);
        let sf = skew(&f_n);
        let m_vt: Mat3 = std::array::from_fn(|r| std::array::from_fn(|k| -dt * sf[r][k]));
        let m_c: Mat3 = std::array::from_fn(|r| std::array::from_fn(|k| -dt * c[r][k]));
        let m_cf: Mat3 = std::array::from_fn(|r| std::array::from_fn(|k| -dt * c_f[r][k]));
        let id_dt: Mat3 = [[dt, 0.0, 0.0], [0.0, dt, 0.0], [0.0, 0.0, dt]];
        // A = F P
        let p0 = self.cov;
        let mut a_ = p0;
        add_block_rows(&mut a_, IP, &id_dt, &p0, IV);
        add_block_rows(&mut a_, IV, &m_vt, &p0, IT);
        add_block_rows(&mut a_, IV, &m_cf, &p0, IBA);
        add_block_rows(&mut a_, IT, &m_c, &p0, IBG);
        // P' = A Fᵀ
        let mut pn = a_;
        add_block_cols(&mut pn, IP, &id_dt, &a_, IV);
        add_block_cols(&mut pn, IV, &m_vt, &a_, IT);
        add_block_cols(&mut pn, IV, &m_cf, &a_, IBA);
        add_block_cols(&mut pn, IT, &m_c, &a_, IBG);
        let s = &self.params;
        let f_excess = (quat::norm3(&f) - s.g).max(0.0);
        let sa = s.acc_noise + s.acc_impact_noise * f_excess;
        let qd = [
            (IV, sa * sa * dt),
            (IT, s.gyr_noise * s.gyr_noise * dt),
            (IBA, s.acc_bias_walk * s.acc_bias_walk * dt),
            (IBG, s.gyr_bias_walk * s.gyr_bias_walk * dt),
        ];
        for (i0, var) in qd {
            for i in 0..3 {
                pn[i0 + i][i0 + i] += var;
            }
        }
        for (ax, &range) in s.gyr_range.iter().enumerate() {
            if range > 0.0 && gyr[ax].abs() >= CLIP_FRACTION * range {
                // Unknown excess rate about sensor axis `ax`, i.e. about C e_ax in ENU.
                let var = (s.gyr_clip_sigma * dt).powi(2);
                for r in 0..3 {
                    for k in 0..3 {
                        pn[IT + r][IT + k] += var * c[r][ax] * c[k][ax];
                    }
                }
            }
        }
        self.cov = pn;
    }

    /// Kalman update of `m ≤ 3` error-state components `idx` observed directly:
    /// `z = δx[idx] + noise(var)`. Injects the correction into the nominal state; false (and
    /// nothing changed) when the innovation covariance is singular.
    pub(super) fn update_direct(&mut self, idx: &[usize], z: &[f64], var: &[f64]) -> bool {
        let m = idx.len();
        let mut s = [[0.0; 3]; 3];
        for r in 0..m {
            for c in 0..m {
                s[r][c] = self.cov[idx[r]][idx[c]];
            }
            s[r][r] += var[r];
        }
        let Some(si) = inv_small(&s, m) else {
            return false;
        };
        // K = P[:, idx] S⁻¹ (15 × m)
        let mut k = [[0.0; 3]; N];
        for (i, krow) in k.iter_mut().enumerate() {
            for c in 0..m {
                krow[c] = (0..m).map(|r| self.cov[i][idx[r]] * si[r][c]).sum();
            }
        }
        let dx: [f64; N] = std::array::from_fn(|i| (0..m).map(|c| k[i][c] * z[c]).sum());
        // P -= K P[idx, :]
        let rows: Vec<[f64; N]> = idx.iter().map(|&j| self.cov[j]).collect();
        for i in 0..N {
            for j in 0..N {
                let mut acc = 0.0;
                for c in 0..m {
                    acc += k[i][c] * rows[c][j];
                }
                self.cov[i][j] -= acc;
            }
        }
        self.symmetrize();
        self.inject(&dx);
        true
    }

    /// Averages the covariance with its transpose (rounding in an update breaks the symmetry).
    fn symmetrize(&mut self) {
        for i in 0..N {
            for j in (i + 1)..N {
                let a = 0.5 * (self.cov[i][j] + self.cov[j][i]);
                self.cov[i][j] = a;
                self.cov[j][i] = a;
            }
        }
    }

    pub(super) fn inject(&mut self, dx: &[f64; N]) {
        for i in 0..3 {
            self.p[i] += dx[IP + i];
            self.v[i] += dx[IV + i];
            self.ba[i] += dx[IBA + i];
            self.bg[i] += dx[IBG + i];
        }
        let dq = quat::from_rotvec(&[dx[IT], dx[IT + 1], dx[IT + 2]]);
        self.q = quat::normalize(&quat::mul(&dq, &self.q));
    }

    /// Kalman update with a general measurement matrix of `m ≤ 3` rows `h`, each with noise
    /// `var`: `z = H δx + noise`. Returns the innovation covariance `H P Hᵀ + R`, or `None`
    /// (nothing changed) when it is singular. Joseph form: `H` has off-diagonal structure,
    /// and the simple `P − K H P` loses symmetry and definiteness faster with it.
    pub(super) fn update_rows(
        &mut self,
        h: &[[f64; N]],
        z: &[f64],
        var: f64,
    ) -> Option<[[f64; 3]; 3]> {
        let m = h.len();
        // PHᵀ (15 × m)
        let mut pht = [[0.0; 3]; N];
        for i in 0..N {
            for c in 0..m {
                pht[i][c] = (0..N).map(|j| self.cov[i][j] * h[c][j]).sum();
            }
        }
        let mut s = [[0.0; 3]; 3];
        for r in 0..m {
            for c in 0..m {
                s[r][c] = (0..N).map(|j| h[r][j] * pht[j][c]).sum();
            }
            s[r][r] += var;
        }
        let si = inv_small(&s, m)?;
        let mut k = [[0.0; 3]; N];
        for i in 0..N {
            for c in 0..m {
                k[i][c] = (0..m).map(|r| pht[i][r] * si[r][c]).sum();
            }
        }
        let dx: [f64; N] = std::array::from_fn(|i| (0..m).map(|c| k[i][c] * z[c]).sum());
        // (I − K H) P (I − K H)ᵀ + K R Kᵀ
        let mut ikh = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                let kh: f64 = (0..m).map(|c| k[i][c] * h[c][j]).sum();
                ikh[i][j] = if i == j { 1.0 } else { 0.0 } - kh;
            }
        }
        let mut a = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                a[i][j] = (0..N).map(|l| ikh[i][l] * self.cov[l][j]).sum();
            }
        }
        for i in 0..N {
            for j in 0..N {
                let mut acc: f64 = (0..N).map(|l| a[i][l] * ikh[j][l]).sum();
                acc += var * (0..m).map(|c| k[i][c] * k[j][c]).sum::<f64>();
                self.cov[i][j] = acc;
            }
        }
        self.symmetrize();
        self.inject(&dx);
        Some(s)
    }
}

pub(super) fn inv_small(s: &[[f64; 3]; 3], m: usize) -> Option<[[f64; 3]; 3]> {
    let mut o = [[0.0; 3]; 3];
    match m {
        1 => {
            if s[0][0] <= 0.0 {
                return None;
            }
            o[0][0] = 1.0 / s[0][0];
        }
        3 => {
            let det = s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1])
                - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
                + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
            if !(det.is_finite() && det.abs() > 1e-300) {
                return None;
            }
            for r in 0..3 {
                for c in 0..3 {
                    let (r1, r2) = ((c + 1) % 3, (c + 2) % 3);
                    let (c1, c2) = ((r + 1) % 3, (r + 2) % 3);
                    o[r][c] = (s[r1][c1] * s[r2][c2] - s[r1][c2] * s[r2][c1]) / det;
                }
            }
        }
        2 => {
            let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
            if !(det.is_finite() && det.abs() > 1e-300) {
                return None;
            }
            o[0][0] = s[1][1] / det;
            o[0][1] = -s[0][1] / det;
            o[1][0] = -s[1][0] / det;
            o[1][1] = s[0][0] / det;
        }
        _ => unreachable!("updates observe 1 to 3 components"),
    }
    Some(o)
}
