//! A 15-state error-state Kalman filter for a foot-mounted IMU, aided by zero-velocity
//! (ZUPT) and zero-angular-rate (ZARU) updates, with optional magnetometer heading and
//! heuristic drift elimination (HDE, the report's reference [51]).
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

use crate::quat::{self, Mat3, Quat, Vec3};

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

/// Filter settings (SI: m/s², rad/s, m/s, rad, s; noise densities per √s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootInsParams {
    pub g: f64,
    pub acc_noise: f64,
    pub gyr_noise: f64,
    pub acc_bias_walk: f64,
    pub gyr_bias_walk: f64,
    /// Extra velocity noise density per m/s² of specific force beyond `g` (1/√s): at heel
    /// strike a strapped IMU sees 10 g shocks whose errors (mount vibration, bandwidth,
    /// nonlinearity) scale with the shock, not the attitude; 0 = off.
    pub acc_impact_noise: f64,
    pub zaru_sigma: f64,
    pub use_zaru: bool,
    /// ZARU only while `|ω − b_g|` is below this, rad/s: a rolling stance foot turns.
    pub zaru_gate: f64,
    pub init_pos_sigma: f64,
    pub init_vel_sigma: f64,
    pub init_tilt_sigma: f64,
    pub init_yaw_sigma: f64,
    pub init_acc_bias_sigma: f64,
    pub init_gyr_bias_sigma: f64,
    /// Magnetometer heading: off when `mag_sigma` is not positive.
    pub mag_sigma: f64,
    /// Reject the magnetometer when its norm differs from the reference by more than this
    /// fraction, or its dip angle by more than `mag_dip_tol` rad.
    pub mag_norm_tol: f64,
    pub mag_dip_tol: f64,
    /// HDE: off when `hde_sigma` is not positive.
    pub hde_sigma: f64,
    /// HDE: strides whose heading is within this of a building axis are snapped, rad.
    pub hde_window: f64,
    /// HDE: the building's axes, rad (east = 0); NaN takes the first long stride's heading.
    pub hde_axis: f64,
    /// HDE: shortest stride used, m.
    pub hde_min_stride: f64,
    /// HDE: snap only strides that continue the previous stride's direction (within twice
    /// `hde_window`): a straight stretch, not a turn passing an axis.
    pub hde_straight: bool,
    /// HDE: the measurement's variance grows by `(hde_turn_gain · Δψ)²`, Δψ the turn from the
    /// previous stride: a stride that bends is weaker evidence of the corridor's direction.
    pub hde_turn_gain: f64,
    /// Level-floor aid: a stance whose height differs from the previous stance's by less than
    /// `level_window` m is pulled to it with `level_sigma` m (off when not positive). Stairs
    /// (0.15–0.2 m per stride) pass untouched.
    pub level_sigma: f64,
    pub level_window: f64,
    /// ... or by less than `level_slope` times the horizontal distance from it (a floor or a
    /// ramp; a stair's rise is about half or more of its run).
    pub level_slope: f64,
    pub heading_settle_s: f64,
    /// Where in the sample interval the specific force is rotated into the navigation frame:
    /// 0 = attitude at its start, 0.5 = midpoint, 1 = at its end (the attitude after this
    /// sample's rate). Which one fits depends on how the sensor times its accelerometer
    /// against its integrated rate (1 fits PyShoe's MicroStrain best, 0.5 x-io's NGIMU).
    pub acc_attitude: f64,
    pub max_gap_s: f64,
    pub max_unaided_s: f64,
    /// Measuring range of each gyroscope axis, rad/s (0 or NaN: not known / never reached).
    /// A sample at the rail only bounds the rate from below: each such sample adds
    /// `(gyr_clip_sigma·dt)²` of attitude variance about that sensor axis. Without it a foot
    /// swing that over-ranges the gyro leaves a tilt error of 10–40° that the filter, sure of
    /// its attitude, corrects only over seconds of stances.
    pub gyr_range: [f64; 3],
    /// 1-σ of the rate a clipped gyroscope sample misses, rad/s.
    pub gyr_clip_sigma: f64,
    /// Height of the IMU above the point on the ground the stance foot rolls about, m: the
    /// ZUPT expects the IMU to move at `ω × (0, 0, h)` (ENU), not to be still.
    pub zupt_pivot_height: f64,
}

impl Default for FootInsParams {
    fn default() -> Self {
        FootInsParams {
            g: 9.8,
            acc_noise: 0.5,
            gyr_noise: 0.5_f64.to_radians(),
            acc_bias_walk: 1e-3,
            gyr_bias_walk: 1e-5,
            acc_impact_noise: 0.0,
            zaru_sigma: 0.005,
            use_zaru: true,
            zaru_gate: 0.02,
            init_pos_sigma: 1e-3,
            init_vel_sigma: 1e-2,
            init_tilt_sigma: 1.0_f64.to_radians(),
            init_yaw_sigma: 0.1_f64.to_radians(),
            init_acc_bias_sigma: 0.05,
            init_gyr_bias_sigma: 0.2_f64.to_radians(),
            mag_sigma: 0.0,
            mag_norm_tol: 0.05,
            mag_dip_tol: 3.0_f64.to_radians(),
            hde_sigma: 0.0,
            hde_window: 10.0_f64.to_radians(),
            hde_axis: f64::NAN,
            hde_min_stride: 0.4,
            hde_straight: true,
            hde_turn_gain: 0.0,
            level_sigma: 0.0,
            level_window: 0.05,
            level_slope: 0.1,
            heading_settle_s: 0.05,
            acc_attitude: 0.5,
            max_gap_s: 0.1,
            max_unaided_s: 5.0,
            gyr_range: [0.0; 3],
            gyr_clip_sigma: 0.0,
            zupt_pivot_height: 0.0,
        }
    }
}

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

#[inline]
fn skew(a: &Vec3) -> Mat3 {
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

    fn propagate(&mut self, gyr: &Vec3, acc: &Vec3, dt: f64) {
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
    fn update_direct(&mut self, idx: &[usize], z: &[f64], var: &[f64]) -> bool {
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

    fn inject(&mut self, dx: &[f64; N]) {
        for i in 0..3 {
            self.p[i] += dx[IP + i];
            self.v[i] += dx[IV + i];
            self.ba[i] += dx[IBA + i];
            self.bg[i] += dx[IBG + i];
        }
        let dq = quat::from_rotvec(&[dx[IT], dx[IT + 1], dx[IT + 2]]);
        self.q = quat::normalize(&quat::mul(&dq, &self.q));
    }

    fn zupt(&mut self, gyr: &Vec3, sigma: f64) {
        let zs = sigma * sigma;
        let h = self.params.zupt_pivot_height;
        let w: Vec3 = std::array::from_fn(|i| gyr[i] - self.bg[i]);
        let w_n = quat::rotate(&self.q, &w);
        // ω × (0, 0, h): a foot rolling about a ground point h below the IMU.
        let z = [h * w_n[1] - self.v[0], -h * w_n[0] - self.v[1], -self.v[2]];
        self.update_direct(&[IV, IV + 1, IV + 2], &z, &[zs; 3]);
        if self.params.use_zaru {
            let z: Vec3 = std::array::from_fn(|i| gyr[i] - self.bg[i]);
            if quat::norm3(&z) < self.params.zaru_gate {
                let za = self.params.zaru_sigma.powi(2);
                self.update_direct(&[IBG, IBG + 1, IBG + 2], &z, &[za; 3]);
            }
        }
    }

    fn heading_aids(&mut self, mag: Option<&Vec3>) {
        let s = self.params;
        if s.level_sigma > 0.0 {
            if let Some(p0) = self.last_stance_level {
                let dz = self.p[2] - p0[2];
                let run = (self.p[0] - p0[0]).hypot(self.p[1] - p0[1]);
                // A stair rises as much as it runs; a floor (or a ramp) much less: a
                // height change small against the stride is drift.
                if dz.abs() < s.level_window.max(s.level_slope * run) {
                    self.update_direct(&[IP + 2], &[-dz], &[s.level_sigma.powi(2)]);
                }
            }
            self.last_stance_level = Some(self.p);
        }
        if s.mag_sigma > 0.0 {
            if let (Some(m), Some((psi0, n0, dip0))) = (mag, self.mag_ref) {
                if m.iter().all(|x| x.is_finite()) {
                    let mn = quat::rotate(&self.q, m);
                    let nrm = quat::norm3(&mn);
                    let dip = if nrm > 0.0 {
                        (mn[2] / nrm).asin()
                    } else {
                        f64::NAN
                    };
                    if (nrm - n0).abs() <= s.mag_norm_tol * n0
                        && (dip - dip0).abs() <= s.mag_dip_tol
                    {
                        let z = wrap(psi0 - mn[1].atan2(mn[0]));
                        self.update_direct(&[IT + 2], &[z], &[s.mag_sigma.powi(2)]);
                    }
                }
            }
        }
        if s.hde_sigma > 0.0 {
            if let Some(prev) = self.last_stance_pos {
                let (dx, dy) = (self.p[0] - prev[0], self.p[1] - prev[1]);
                if dx.hypot(dy) >= s.hde_min_stride {
                    let psi = dy.atan2(dx);
                    if self.hde_axis.is_nan() {
                        self.hde_axis = psi;
                    }
                    let quarter = std::f64::consts::FRAC_PI_2;
                    let rel = psi - self.hde_axis;
                    let d = rel - quarter * (rel / quarter).round();
                    // A stride in a turn can pass within the window of an axis: snap only
                    // on a straight stretch, this stride and the one before it both near
                    // the same axis direction.
                    let turn = self.last_stride_heading.map(|h| wrap(psi - h).abs());
                    let straight = turn.is_some_and(|t| t <= 2.0 * s.hde_window);
                    if d.abs() <= s.hde_window && (straight || !s.hde_straight) {
                        let bend = s.hde_turn_gain * turn.unwrap_or(0.0);
                        let var = s.hde_sigma.powi(2) + bend * bend;
                        self.update_direct(&[IT + 2], &[-d], &[var]);
                    }
                    self.last_stride_heading = Some(psi);
                }
            }
            self.last_stance_pos = Some(self.p);
        }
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

    /// Position measurement update: `pos` (m, navigation frame) of the point `lever` (m,
    /// sensor frame, from the IMU; zero = the IMU) observed with 1-σ `sigma` m on each of its
    /// first `dims` axes (2: horizontal only, 3: all). Returns the innovation `pos − (p + R l)`
    /// and its variance `H P Hᵀ + σ²` on each observed axis (NaN on the others), or `None`
    /// when the fix was not usable (not finite, `sigma` not positive, singular).
    pub fn position_fix(
        &mut self,
        pos: &Vec3,
        sigma: f64,
        dims: usize,
        lever: &Vec3,
    ) -> Option<FixResult> {
        let dims = dims.clamp(1, 3);
        if !fix_usable(pos, sigma, dims, lever) {
            return None;
        }
        let mut res = FixResult::SKIPPED;
        let var = sigma * sigma;
        let before = self.p;
        let ok = if lever.iter().all(|&x| x == 0.0) {
            // The IMU itself: H selects δp, the cheaper direct update (and the results of
            // fixes without a lever stay what they were).
            for i in 0..dims {
                res.innovation[i] = pos[i] - self.p[i];
                res.innovation_var[i] = self.cov[IP + i][IP + i] + var;
            }
            let idx = [IP, IP + 1, IP + 2];
            self.update_direct(&idx[..dims], &res.innovation[..dims], &[var; 3][..dims])
        } else {
            let pred = self.fix_point(lever);
            let h = self.fix_jacobian(lever);
            for i in 0..dims {
                res.innovation[i] = pos[i] - pred[i];
            }
            match self.update_rows(&h[..dims], &res.innovation[..dims], var) {
                Some(s) => {
                    for i in 0..dims {
                        res.innovation_var[i] = s[i][i];
                    }
                    true
                }
                None => false,
            }
        };
        res.correction = std::array::from_fn(|i| self.p[i] - before[i]);
        ok.then_some(res)
    }

    /// The innovation `ν = pos − (p + R l)` and its covariance `S = H P Hᵀ + σ² I` over the
    /// first `dims` axes, before any update (what [`Self::position_fix`] would use), or `None`
    /// when the fix is not usable.
    pub fn fix_innovation(
        &self,
        pos: &Vec3,
        sigma: f64,
        dims: usize,
        lever: &Vec3,
    ) -> Option<(Vec3, [[f64; 3]; 3])> {
        let dims = dims.clamp(1, 3);
        if !fix_usable(pos, sigma, dims, lever) {
            return None;
        }
        let pred = self.fix_point(lever);
        let h = self.fix_jacobian(lever);
        let mut nu = [f64::NAN; 3];
        let mut s = [[0.0; 3]; 3];
        for r in 0..dims {
            nu[r] = pos[r] - pred[r];
            for c in 0..dims {
                s[r][c] = (0..N)
                    .map(|i| h[r][i] * (0..N).map(|j| self.cov[i][j] * h[c][j]).sum::<f64>())
                    .sum();
            }
            s[r][r] += sigma * sigma;
        }
        Some((nu, s))
    }

    /// Normalised innovation squared `νᵀ S⁻¹ ν` of a fix (see [`Self::fix_innovation`]);
    /// `None` when the fix is not usable or `S` is singular.
    pub fn fix_nis(&self, pos: &Vec3, sigma: f64, dims: usize, lever: &Vec3) -> Option<f64> {
        let dims = dims.clamp(1, 3);
        let (nu, s) = self.fix_innovation(pos, sigma, dims, lever)?;
        let si = inv_small(&s, dims)?;
        let mut nis = 0.0;
        for r in 0..dims {
            for c in 0..dims {
                nis += nu[r] * si[r][c] * nu[c];
            }
        }
        Some(nis)
    }

    /// Navigation-frame position of the point `lever` (m, sensor frame) fixed to the IMU's
    /// body: `p + R(q) l`.
    fn fix_point(&self, lever: &Vec3) -> Vec3 {
        let rl = quat::rotate(&self.q, lever);
        std::array::from_fn(|i| self.p[i] + rl[i])
    }

    /// `∂(p + R l)/∂δx`: `[I, 0, −[R l]×, 0, 0]`. The attitude error is in the navigation
    /// frame (`R_true = (I + [δθ]×) R`), so `δ(R l) = δθ × (R l) = −[R l]× δθ`.
    fn fix_jacobian(&self, lever: &Vec3) -> [[f64; N]; 3] {
        let a = quat::rotate(&self.q, lever);
        let mut h = [[0.0; N]; 3];
        for i in 0..3 {
            h[i][IP + i] = 1.0;
        }
        // −[a]× = [[0, a_z, −a_y], [−a_z, 0, a_x], [a_y, −a_x, 0]]
        h[0][IT + 1] = a[2];
        h[0][IT + 2] = -a[1];
        h[1][IT] = -a[2];
        h[1][IT + 2] = a[0];
        h[2][IT] = a[1];
        h[2][IT + 1] = -a[0];
        h
    }

    /// Kalman update with a general measurement matrix of `m ≤ 3` rows `h`, each with noise
    /// `var`: `z = H δx + noise`. Returns the innovation covariance `H P Hᵀ + R`, or `None`
    /// (nothing changed) when it is singular. Joseph form: `H` has off-diagonal structure,
    /// and the simple `P − K H P` loses symmetry and definiteness faster with it.
    fn update_rows(&mut self, h: &[[f64; N]], z: &[f64], var: f64) -> Option<[[f64; 3]; 3]> {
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

/// An external position fix (T265, SLAM, a surveyed waypoint) in the navigation frame,
/// applied right after the step of sample `index`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionFix {
    pub index: usize,
    /// m, navigation frame; with `dims == 2` only x and y are used.
    pub pos: Vec3,
    /// 1-σ on each observed axis, m.
    pub sigma: f64,
    /// Axes observed: 2 (x, y: a horizontal fix) or 3.
    pub dims: usize,
    /// The point the fix measures, m in the sensor frame from the IMU (zero: the IMU).
    pub lever: Vec3,
}

/// What one position fix did: innovation `z − p` (m) and its variance `P + σ²` (m²) per
/// axis, NaN on axes not observed (all NaN when the fix was not usable), and the correction
/// it made to the position, m (also on unobserved axes, through their correlations; zero when
/// rejected). `nis` is the normalised innovation squared `νᵀ S⁻¹ ν` over the observed axes
/// (NaN when not usable); `rejected`: the gate refused it (no update); `forced`: it failed the
/// gate but was applied because the previous `max_rejects` fixes had all been rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixResult {
    pub innovation: Vec3,
    pub innovation_var: Vec3,
    pub correction: Vec3,
    pub nis: f64,
    pub rejected: bool,
    pub forced: bool,
}

impl FixResult {
    const SKIPPED: FixResult = FixResult {
        innovation: [f64::NAN; 3],
        innovation_var: [f64::NAN; 3],
        correction: [0.0; 3],
        nis: f64::NAN,
        rejected: false,
        forced: false,
    };
}

/// Innovation gate for position fixes: a fix whose NIS exceeds `threshold` (the chi-square
/// quantile for the fix's dimension; infinite or NaN = no gate) is not applied, unless the
/// previous `max_rejects` fixes were all rejected. Without that rule an INS that drifted beyond
/// its own covariance (a long stretch without fixes, an unmodelled bias) would find every later
/// fix, however right, "too far" and refuse them all forever: that many rejections in a row is
/// taken as evidence that the filter, not the fixes, is wrong.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixGate {
    pub threshold: f64,
    pub max_rejects: usize,
}

impl FixGate {
    /// Every usable fix applied.
    pub const OFF: FixGate = FixGate {
        threshold: f64::INFINITY,
        max_rejects: 0,
    };

    fn active(&self) -> bool {
        self.threshold.is_finite()
    }
}

fn inv_small(s: &[[f64; 3]; 3], m: usize) -> Option<[[f64; 3]; 3]> {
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

/// A fix can be used: finite position on its observed axes, positive σ, finite lever.
fn fix_usable(pos: &Vec3, sigma: f64, dims: usize, lever: &Vec3) -> bool {
    sigma.is_finite()
        && sigma > 0.0
        && pos[..dims].iter().all(|x| x.is_finite())
        && lever.iter().all(|x| x.is_finite())
}

/// Runs the filter over whole arrays: `dt[k]` the interval before sample `k` (`dt[0]` unused),
/// `zupt_sigma[k]` the zero-velocity update noise, m/s (NaN: no update).
pub fn run(
    ins: &mut FootIns,
    dt: &[f64],
    gyr: &[Vec3],
    acc: &[Vec3],
    mag: Option<&[Vec3]>,
    zupt_sigma: &[f64],
) -> Vec<InsSample> {
    let n = gyr.len();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let m = mag.map(|m| &m[k]);
        let d = if k == 0 { 0.0 } else { dt[k] };
        let flags = ins.step(&gyr[k], &acc[k], m, d, zupt_sigma[k]);
        out.push(ins.sample(flags));
    }
    out
}

/// [`run`] with position fixes: `fixes` sorted by `index` (several may share a sample; each is
/// applied after that sample's step, before its output), each first tested against `gate`.
/// Returns the samples and one [`FixResult`] per fix.
#[allow(clippy::too_many_arguments)]
pub fn run_with_fixes(
    ins: &mut FootIns,
    dt: &[f64],
    gyr: &[Vec3],
    acc: &[Vec3],
    mag: Option<&[Vec3]>,
    zupt_sigma: &[f64],
    fixes: &[PositionFix],
    gate: &FixGate,
) -> (Vec<InsSample>, Vec<FixResult>) {
    let n = gyr.len();
    let mut out = Vec::with_capacity(n);
    let mut results = vec![FixResult::SKIPPED; fixes.len()];
    let mut next = 0;
    let mut rejects = 0usize;
    for k in 0..n {
        let m = mag.map(|m| &m[k]);
        let d = if k == 0 { 0.0 } else { dt[k] };
        let flags = ins.step(&gyr[k], &acc[k], m, d, zupt_sigma[k]);
        while next < fixes.len() && fixes[next].index <= k {
            let f = &fixes[next];
            if f.index == k {
                results[next] = gated_fix(ins, f, gate, &mut rejects);
            }
            next += 1;
        }
        out.push(ins.sample(flags));
    }
    (out, results)
}

/// One fix through the gate; `rejects` counts the consecutive rejections before it.
fn gated_fix(ins: &mut FootIns, f: &PositionFix, gate: &FixGate, rejects: &mut usize) -> FixResult {
    let Some(nis) = ins.fix_nis(&f.pos, f.sigma, f.dims, &f.lever) else {
        return FixResult::SKIPPED;
    };
    // A NaN NIS (a covariance gone bad) fails the gate rather than pass it.
    let fails = gate.active() && (nis > gate.threshold || nis.is_nan());
    if fails && *rejects < gate.max_rejects {
        *rejects += 1;
        let mut r = FixResult::SKIPPED;
        if let Some((nu, s)) = ins.fix_innovation(&f.pos, f.sigma, f.dims, &f.lever) {
            for i in 0..f.dims.clamp(1, 3) {
                r.innovation[i] = nu[i];
                r.innovation_var[i] = s[i][i];
            }
        }
        r.nis = nis;
        r.rejected = true;
        return r;
    }
    match ins.position_fix(&f.pos, f.sigma, f.dims, &f.lever) {
        Some(mut r) => {
            *rejects = 0;
            r.nis = nis;
            r.forced = fails;
            r
        }
        None => FixResult::SKIPPED,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_3x3() {
        let s = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let o = inv_small(&s, 3).unwrap();
        for r in 0..3 {
            for c in 0..3 {
                let v: f64 = (0..3).map(|k| s[r][k] * o[k][c]).sum();
                assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn sparse_propagation_equals_dense() {
        let mut ins = FootIns::new(
            FootInsParams::default(),
            [0.0; 3],
            quat::from_rotvec(&[0.2, 0.1, 0.7]),
        );
        // Fill the covariance with a generic SPD matrix.
        for i in 0..N {
            for j in 0..N {
                ins.cov[i][j] = if i == j {
                    1.0 + i as f64
                } else {
                    0.1 / (1.0 + (i + j) as f64)
                };
            }
        }
        let p0 = ins.cov;
        let (gyr, acc, dt) = ([0.3, -0.2, 0.5], [1.0, 2.0, 9.0], 0.01);
        let q0 = ins.q;
        ins.propagate(&gyr, &acc, dt);
        let q_mid = quat::integrate(&q0, &gyr, 0.5 * dt);
        let c = quat::to_matrix(&q_mid);
        let q_f = quat::integrate(&q0, &gyr, ins.params.acc_attitude * dt);
        let c_f = quat::to_matrix(&q_f);
        let sf = skew(&quat::rotate(&q_f, &acc));
        let mut f = [[0.0; N]; N];
        for (i, row) in f.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        for r in 0..3 {
            f[IP + r][IV + r] = dt;
            for k in 0..3 {
                f[IV + r][IT + k] = -dt * sf[r][k];
                f[IV + r][IBA + k] = -dt * c_f[r][k];
                f[IT + r][IBG + k] = -dt * c[r][k];
            }
        }
        let s = ins.params;
        for i in 0..N {
            for j in 0..N {
                let mut v = 0.0;
                for a in 0..N {
                    for b in 0..N {
                        v += f[i][a] * p0[a][b] * f[j][b];
                    }
                }
                if i == j {
                    v += match i {
                        3..=5 => s.acc_noise.powi(2) * dt,
                        6..=8 => s.gyr_noise.powi(2) * dt,
                        9..=11 => s.acc_bias_walk.powi(2) * dt,
                        12..=14 => s.gyr_bias_walk.powi(2) * dt,
                        _ => 0.0,
                    };
                }
                assert!(
                    (v - ins.cov[i][j]).abs() < 1e-12,
                    "{i} {j} {v} {}",
                    ins.cov[i][j]
                );
            }
        }
    }

    #[test]
    fn impact_noise_grows_with_the_shock_only() {
        let p = FootInsParams {
            acc_impact_noise: 0.01,
            ..FootInsParams::default()
        };
        let var_after = |acc: Vec3, params: FootInsParams| {
            let mut ins = FootIns::new(params, [0.0; 3], quat::IDENTITY);
            let before = ins.cov[IV][IV];
            ins.propagate(&[0.0; 3], &acc, 0.005);
            ins.cov[IV][IV] - before
        };
        let base = FootInsParams::default();
        // Below g: no change; a 10 g shock: density acc_noise + 0.01 · (|f| − g).
        let quiet = [0.0, 0.0, 9.0];
        assert!((var_after(quiet, p) - var_after(quiet, base)).abs() < 1e-15);
        let shock = [0.0, 0.0, 98.0];
        let want = (p.acc_noise + 0.01 * (98.0 - p.g)).powi(2) * 0.005;
        let got = var_after(shock, p) - (var_after(shock, base) - p.acc_noise.powi(2) * 0.005);
        assert!((got - want).abs() < 1e-12 * want.max(1.0), "{got} {want}");
    }

    #[test]
    fn a_clipped_gyro_sample_widens_the_attitude_about_its_axis_only() {
        let range = 8.0;
        let p = FootInsParams {
            gyr_range: [0.0, range, 0.0],
            gyr_clip_sigma: 3.0,
            ..FootInsParams::default()
        };
        // Sensor turned 90° about z: sensor y points to ENU −x.
        let q = quat::from_rotvec(&[0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let tilt_cov = |gyr: Vec3, params: FootInsParams| {
            let mut ins = FootIns::new(params, [0.0; 3], q);
            ins.propagate(&gyr, &[0.0, 0.0, params.g], 0.005);
            std::array::from_fn::<[f64; 3], 3, _>(|r| {
                std::array::from_fn(|k| ins.cov[IT + r][IT + k])
            })
        };
        let base = FootInsParams::default();
        let below = [0.0, 0.98 * range, 0.0];
        let at = [0.0, 0.995 * range, 0.0];
        let d_below = tilt_cov(below, p);
        let b_below = tilt_cov(below, base);
        let d_at = tilt_cov(at, p);
        let b_at = tilt_cov(at, base);
        let want = (3.0 * 0.005_f64).powi(2);
        for r in 0..3 {
            for k in 0..3 {
                assert!((d_below[r][k] - b_below[r][k]).abs() < 1e-15);
                // The extra variance lies along C e_y = (−1, 0, 0) (up to the half-step turn).
                let extra = d_at[r][k] - b_at[r][k];
                let expect = if r == 0 && k == 0 { want } else { 0.0 };
                assert!(
                    (extra - expect).abs() < 0.05 * want,
                    "{r}{k}: {extra} vs {expect}"
                );
            }
        }
    }

    #[test]
    fn hde_snaps_a_straight_stretch_but_not_a_turn_passing_an_axis() {
        let p = FootInsParams {
            hde_sigma: 2.0_f64.to_radians(),
            hde_axis: 0.0,
            ..FootInsParams::default()
        };
        let stride = |ins: &mut FootIns, heading_deg: f64| {
            let (s, c) = heading_deg.to_radians().sin_cos();
            ins.p = [ins.p[0] + 1.2 * c, ins.p[1] + 1.2 * s, 0.0];
            let before = ins.yaw();
            ins.heading_aids(None);
            (ins.yaw() - before).to_degrees()
        };
        let mut ins = FootIns::new(p, [0.0; 3], quat::IDENTITY);
        ins.cov[IT + 2][IT + 2] = 0.1;
        ins.heading_aids(None); // the first stance: no stride yet
        stride(&mut ins, 3.0); // no previous stride: not known to be straight
        let d = stride(&mut ins, 4.0); // continues it, 4° off the axis: snapped back
        assert!(d < -1.0, "{d}");
        // A U-turn: 90° then a stride 5° off the opposite axis direction, 85° from the last.
        stride(&mut ins, 90.0);
        let d = stride(&mut ins, 175.0);
        assert!(d.abs() < 1e-9, "a turn stride was snapped by {d}°");
        let loose = FootInsParams {
            hde_straight: false,
            ..p
        };
        let mut ins = FootIns::new(loose, [0.0; 3], quat::IDENTITY);
        ins.cov[IT + 2][IT + 2] = 0.1;
        ins.heading_aids(None);
        stride(&mut ins, 90.0);
        assert!(
            stride(&mut ins, 175.0).abs() > 1.0,
            "without the rule it is snapped"
        );
    }

    #[test]
    fn hde_trusts_a_bending_stride_less_by_the_turn_gain() {
        let sigma = 3.0_f64.to_radians();
        let p = FootInsParams {
            hde_sigma: sigma,
            hde_axis: 0.0,
            hde_turn_gain: 2.0,
            ..FootInsParams::default()
        };
        // Two strides 5° off the axis: straight (both at 5°) or bending (0° then 5°).
        let correction = |first_deg: f64| {
            let mut ins = FootIns::new(p, [0.0; 3], quat::IDENTITY);
            let p_yaw = 0.01;
            ins.heading_aids(None);
            let mut dyaw = 0.0;
            for deg in [first_deg, 5.0] {
                let (s, c) = f64::to_radians(deg).sin_cos();
                ins.p = [ins.p[0] + 1.2 * c, ins.p[1] + 1.2 * s, 0.0];
                ins.cov[IT + 2][IT + 2] = p_yaw;
                let before = ins.yaw();
                ins.heading_aids(None);
                dyaw = ins.yaw() - before;
            }
            (dyaw, p_yaw)
        };
        // Scalar update: correction = −d · P / (P + R), R = σ² + (gain · turn)².
        let d = 5.0_f64.to_radians();
        let (straight, pv) = correction(5.0);
        let r = sigma * sigma;
        assert!((straight + d * pv / (pv + r)).abs() < 1e-9, "{straight}");
        let (bent, _) = correction(0.0);
        let r = sigma * sigma + (2.0 * d).powi(2);
        assert!((bent + d * pv / (pv + r)).abs() < 1e-9, "{bent}");
        assert!(bent.abs() < straight.abs());
    }

    #[test]
    fn zupt_expects_a_foot_rolling_about_a_ground_point() {
        // Pitched 30° nose-up, rolling at 2 rad/s about the sensor's y axis: the IMU, h above
        // the ground point, moves at ω_n × (0, 0, h).
        let h = 0.05;
        let p = FootInsParams {
            zupt_pivot_height: h,
            ..FootInsParams::default()
        };
        let q = quat::from_rotvec(&[0.0, -30f64.to_radians(), 0.0]);
        let mut ins = FootIns::new(p, [0.0; 3], q);
        for i in 0..3 {
            ins.cov[IV + i][IV + i] = 1.0;
        }
        let w = [0.0, 2.0, 0.0];
        ins.zupt(&w, 1e-3);
        let w_n = quat::rotate(&q, &w);
        let want = [h * w_n[1], -h * w_n[0], 0.0];
        for i in 0..3 {
            assert!(
                (ins.v[i] - want[i]).abs() < 1e-4,
                "{:?} vs {:?}",
                ins.v,
                want
            );
        }
        assert!(want[0] > 0.09, "{want:?}"); // forward: the test is not trivially zero
    }

    #[test]
    fn a_position_fix_gives_the_closed_form_posterior() {
        let mut ins = FootIns::new(FootInsParams::default(), [0.0; 3], quat::IDENTITY);
        let p_var = [0.04, 0.09, 0.01];
        for i in 0..3 {
            ins.cov[IP + i][IP + i] = p_var[i];
        }
        ins.p = [1.0, -2.0, 0.5];
        let (z, sigma) = ([1.3, -2.2, 0.4], 0.1);
        let r = ins.position_fix(&z, sigma, 2, &[0.0; 3]).unwrap();
        let s2 = sigma * sigma;
        for i in 0..2 {
            // Scalar per axis (P diagonal in position): P σ²/(P + σ²), gain P/(P + σ²).
            let want_var = p_var[i] * s2 / (p_var[i] + s2);
            assert!((ins.cov[IP + i][IP + i] - want_var).abs() < 1e-15);
            let want_p = [1.0, -2.0][i] + p_var[i] / (p_var[i] + s2) * r.innovation[i];
            assert!((ins.p[i] - want_p).abs() < 1e-12, "{i}: {:?}", ins.p);
            assert!((r.innovation_var[i] - (p_var[i] + s2)).abs() < 1e-15);
            assert!((r.correction[i] - (want_p - [1.0, -2.0][i])).abs() < 1e-12);
        }
        // Horizontal only: height and its variance untouched.
        assert_eq!((ins.p[2], ins.cov[IP + 2][IP + 2]), (0.5, 0.01));
        assert!(r.innovation[2].is_nan());
        assert!(ins
            .position_fix(&[f64::NAN; 3], sigma, 3, &[0.0; 3])
            .is_none());
        assert!(ins.position_fix(&z, 0.0, 3, &[0.0; 3]).is_none());
    }

    #[test]
    fn the_lever_fix_jacobian_matches_a_finite_difference() {
        let q = quat::from_rotvec(&[0.4, -0.7, 1.9]);
        let mut ins = FootIns::new(FootInsParams::default(), [1.0, 2.0, 0.3], q);
        ins.v = [0.2, -0.1, 0.05];
        let lever = [-0.09, 0.02, -0.08];
        let h = ins.fix_jacobian(&lever);
        let h0 = ins.fix_point(&lever);
        let eps = 1e-6;
        for j in 0..N {
            let mut dx = [0.0; N];
            dx[j] = eps;
            let mut b = ins.clone();
            b.inject(&dx);
            let h1 = b.fix_point(&lever);
            for i in 0..3 {
                let fd = (h1[i] - h0[i]) / eps;
                assert!(
                    (fd - h[i][j]).abs() < 1e-6,
                    "H[{i}][{j}] {} vs {fd}",
                    h[i][j]
                );
            }
        }
        // The attitude block is not trivially zero.
        assert!(
            h.iter()
                .map(|r| r[IT..IT + 3].iter().map(|x| x.abs()).sum::<f64>())
                .sum::<f64>()
                > 0.1
        );
    }

    #[test]
    fn a_lever_fix_corrects_attitude_and_reduces_to_the_imu_fix_without_lever() {
        // A small lever behaves like the direct update (continuity at l = 0).
        let mk = || {
            let mut ins = FootIns::new(FootInsParams::default(), [0.0; 3], quat::IDENTITY);
            for i in 0..3 {
                ins.cov[IP + i][IP + i] = 0.04;
                ins.cov[IT + i][IT + i] = 0.01;
            }
            ins
        };
        let z = [0.3, -0.2, 0.1];
        let (mut a, mut b) = (mk(), mk());
        let ra = a.position_fix(&z, 0.05, 3, &[0.0; 3]).unwrap();
        let rb = b.position_fix(&z, 0.05, 3, &[1e-9, 0.0, 0.0]).unwrap();
        for i in 0..3 {
            assert!((a.p[i] - b.p[i]).abs() < 1e-8);
            assert!((ra.innovation_var[i] - rb.innovation_var[i]).abs() < 1e-12);
            for j in 0..N {
                assert!((a.cov[i][j] - b.cov[i][j]).abs() < 1e-10);
            }
        }
        // A fix of a point 0.5 m along the sensor's x, taken 0.1 m north of where the
        // prediction puts it: with position certain, only a yaw turn explains it.
        let mut c = mk();
        for i in 0..3 {
            c.cov[IP + i][IP + i] = 1e-8;
        }
        let r = c
            .position_fix(&[0.5, 0.1, 0.0], 1e-3, 3, &[0.5, 0.0, 0.0])
            .unwrap();
        assert!((r.innovation[1] - 0.1).abs() < 1e-12);
        let yaw = c.yaw();
        assert!(yaw > 0.1 && yaw < 0.25, "yaw {yaw}");
        assert!(c.position_fix(&z, 0.05, 3, &[f64::NAN, 0.0, 0.0]).is_none());
    }

    #[test]
    fn no_fixes_is_bit_identical_to_run() {
        let n = 400;
        let dt = vec![0.005; n];
        let gyr: Vec<Vec3> = (0..n)
            .map(|k| [0.3 * (k as f64 * 0.05).sin(), 0.1, -0.2])
            .collect();
        let acc: Vec<Vec3> = (0..n)
            .map(|k| [0.5 * (k as f64 * 0.03).cos(), 0.2, 9.7])
            .collect();
        let zv: Vec<f64> = (0..n)
            .map(|k| if k % 100 < 40 { 0.02 } else { f64::NAN })
            .collect();
        let q0 = quat::from_rotvec(&[0.1, 0.0, 0.3]);
        let mut a = FootIns::new(FootInsParams::default(), [0.0; 3], q0);
        let mut b = a.clone();
        let plain = run(&mut a, &dt, &gyr, &acc, None, &zv);
        let (fixed, res) = run_with_fixes(&mut b, &dt, &gyr, &acc, None, &zv, &[], &FixGate::OFF);
        assert!(res.is_empty());
        assert_eq!(plain, fixed);
        // With one fix: samples before it unchanged, the fixed one pulled to the fix.
        let fix = PositionFix {
            index: 250,
            pos: [2.0, 1.0, 0.0],
            sigma: 1e-3,
            dims: 3,
            lever: [0.0; 3],
        };
        let mut c = FootIns::new(FootInsParams::default(), [0.0; 3], q0);
        let (out, res) = run_with_fixes(&mut c, &dt, &gyr, &acc, None, &zv, &[fix], &FixGate::OFF);
        assert_eq!(&out[..250], &plain[..250]);
        for i in 0..3 {
            assert!(
                (out[250].pos[i] - fix.pos[i]).abs() < 0.01,
                "{:?}",
                out[250].pos
            );
            let z = fix.pos[i] - plain[250].pos[i];
            assert!((res[0].innovation[i] - z).abs() < 1e-12);
        }
    }

    #[test]
    fn the_nis_of_a_2d_fix_is_the_closed_form_with_correlated_position() {
        let mut ins = FootIns::new(FootInsParams::default(), [0.0; 3], quat::IDENTITY);
        let (pxx, pyy, pxy) = (0.04, 0.09, 0.03);
        ins.cov[IP][IP] = pxx;
        ins.cov[IP + 1][IP + 1] = pyy;
        ins.cov[IP][IP + 1] = pxy;
        ins.cov[IP + 1][IP] = pxy;
        ins.p = [1.0, 2.0, 0.0];
        let sigma = 0.1_f64;
        let (a, b) = (0.3, -0.2);
        let nis = ins
            .fix_nis(&[1.0 + a, 2.0 + b, 99.0], sigma, 2, &[0.0; 3])
            .unwrap();
        // S = [[pxx + σ², pxy], [pxy, pyy + σ²]]; νᵀS⁻¹ν = (a² S₂₂ − 2ab S₁₂ + b² S₁₁)/det.
        let (s11, s22, s12) = (pxx + sigma * sigma, pyy + sigma * sigma, pxy);
        let want = (a * a * s22 - 2.0 * a * b * s12 + b * b * s11) / (s11 * s22 - s12 * s12);
        assert!((nis - want).abs() < 1e-12 * want, "{nis} vs {want}");
        // The correlation matters: the diagonal-only sum differs.
        assert!((nis - (a * a / s11 + b * b / s22)).abs() > 0.1);
        // The lever path gives the same at l → 0, and the nominal state is untouched.
        let tiny = ins
            .fix_nis(&[1.0 + a, 2.0 + b, 0.0], sigma, 2, &[1e-9, 0.0, 0.0])
            .unwrap();
        assert!((tiny - want).abs() < 1e-6 * want);
        assert_eq!(ins.p, [1.0, 2.0, 0.0]);
        assert!(ins.fix_nis(&[f64::NAN; 3], sigma, 2, &[0.0; 3]).is_none());
    }

    #[test]
    fn the_gate_rejects_outliers_and_accepts_after_max_rejects_in_a_row() {
        let n = 60;
        let dt = vec![0.01; n];
        let gyr = vec![[0.0; 3]; n];
        let acc = vec![[0.0, 0.0, 9.8]; n];
        let zv = vec![0.02; n];
        let fix = |index: usize, x: f64| PositionFix {
            index,
            pos: [x, 0.0, 0.0],
            sigma: 0.05,
            dims: 2,
            lever: [0.0; 3],
        };
        // At rest at the origin: fixes at 0 are consistent, those 5 m away are not.
        let fixes = [
            fix(5, 0.0),
            fix(10, 5.0),
            fix(15, 0.0),
            fix(20, 5.0),
            fix(25, 5.0),
            fix(30, 5.0),
            fix(35, 5.0),
            fix(40, 5.0),
        ];
        let gate = FixGate {
            threshold: 13.8,
            max_rejects: 3,
        };
        let mk = || FootIns::new(FootInsParams::default(), [0.0; 3], quat::IDENTITY);
        let (out, res) = run_with_fixes(&mut mk(), &dt, &gyr, &acc, None, &zv, &fixes, &gate);
        let rejected: Vec<bool> = res.iter().map(|r| r.rejected).collect();
        let forced: Vec<bool> = res.iter().map(|r| r.forced).collect();
        // 10 rejected (1 in a row), 15 accepted (resets), 20–30 rejected (3 in a row), 35
        // accepted regardless, then 40 rejected again only if 35 did not pull the state over.
        assert_eq!(&rejected[..6], &[false, true, false, true, true, true]);
        assert_eq!(
            &forced[..7],
            &[false, false, false, false, false, false, true]
        );
        assert!(res.iter().all(|r| r.nis.is_finite()));
        assert!(res[1].nis > 1e3 && res[0].nis < 13.8);
        for r in res.iter().filter(|r| r.rejected) {
            assert_eq!(r.correction, [0.0; 3]);
            assert!(r.innovation[0] > 4.9 && r.innovation[2].is_nan());
        }
        // Rejected fixes change nothing: the same as a run without them.
        let kept: Vec<PositionFix> = [0, 2, 6, 7]
            .iter()
            .filter(|&&i| !rejected[i])
            .map(|&i| fixes[i])
            .collect();
        let (out2, _) = run_with_fixes(&mut mk(), &dt, &gyr, &acc, None, &zv, &kept, &FixGate::OFF);
        assert_eq!(out, out2);
        // Without a gate every fix is applied.
        let (_, open) =
            run_with_fixes(&mut mk(), &dt, &gyr, &acc, None, &zv, &fixes, &FixGate::OFF);
        assert!(open
            .iter()
            .all(|r| !r.rejected && !r.forced && r.nis.is_finite()));
    }

    #[test]
    fn zupt_pulls_velocity_to_zero() {
        let mut ins = FootIns::new(FootInsParams::default(), [0.0; 3], quat::IDENTITY);
        ins.v = [0.5, -0.3, 0.1];
        for i in 0..3 {
            ins.cov[IV + i][IV + i] = 1.0;
        }
        ins.zupt(&[0.0; 3], 0.01);
        assert!(quat::norm3(&ins.v) < 1e-3, "{:?}", ins.v);
    }
}
