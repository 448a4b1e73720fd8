//! External position fixes: [`PositionFix`], the update with or without a lever arm, its
//! innovation and NIS, and the NIS gate ([`FixGate`]) with its forced-acceptance rule.

use super::cov::inv_small;
use super::{FootIns, IP, IT, N};
use crate::quat::{self, Vec3};

impl FootIns {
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
    pub(super) fn fix_point(&self, lever: &Vec3) -> Vec3 {
        let rl = quat::rotate(&self.q, lever);
        std::array::from_fn(|i| self.p[i] + rl[i])
    }

    /// `∂(p + R l)/∂δx`: `[I, 0, −[R l]×, 0, 0]`. The attitude error is in the navigation
    /// frame (`R_true = (I + [δθ]×) R`), so `δ(R l) = δθ × (R l) = −[R l]× δθ`.
    pub(super) fn fix_jacobian(&self, lever: &Vec3) -> [[f64; N]; 3] {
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
    pub(super) const SKIPPED: FixResult = FixResult {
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

/// A fix can be used: finite position on its observed axes, positive σ, finite lever.
fn fix_usable(pos: &Vec3, sigma: f64, dims: usize, lever: &Vec3) -> bool {
    sigma.is_finite()
        && sigma > 0.0
        && pos[..dims].iter().all(|x| x.is_finite())
        && lever.iter().all(|x| x.is_finite())
}

/// One fix through the gate; `rejects` counts the consecutive rejections before it.
pub(super) fn gated_fix(
    ins: &mut FootIns,
    f: &PositionFix,
    gate: &FixGate,
    rejects: &mut usize,
) -> FixResult {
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
