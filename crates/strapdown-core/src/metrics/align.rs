//! Rigid and similarity maps `aligned = s R p + t` of estimate positions `p` (m) onto a
//! reference at the same times: Umeyama's least squares, fits about the vertical only, and
//! the PyShoe authors' heading rule.

use super::svd::svd3;
use crate::calib::linalg::det3;
use crate::quat::{Mat3, Vec3};

/// `aligned = scale · R p + t` (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    pub r: Mat3,
    pub t: Vec3,
    pub scale: f64,
}

impl Similarity {
    /// `scale · R p + t`.
    pub fn apply(&self, p: &Vec3) -> Vec3 {
        let sp = [self.scale * p[0], self.scale * p[1], self.scale * p[2]];
        std::array::from_fn(|i| {
            self.r[i][0] * sp[0] + self.r[i][1] * sp[1] + self.r[i][2] * sp[2] + self.t[i]
        })
    }
}

/// Rotation by `theta` rad about the vertical (z).
pub fn rz(theta: f64) -> Mat3 {
    let (s, c) = theta.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn mat_vec(r: &Mat3, v: &Vec3) -> Vec3 {
    std::array::from_fn(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

fn mean(p: &[Vec3]) -> Vec3 {
    let mut s = [0.0; 3];
    for x in p {
        for k in 0..3 {
            s[k] += x[k];
        }
    }
    let n = p.len() as f64;
    s.map(|v| v / n)
}

/// The translation taking `R · from` (unscaled) onto `to`.
fn rigid_through(r: Mat3, from: &Vec3, to: &Vec3) -> Similarity {
    let rf = mat_vec(&r, from);
    Similarity {
        r,
        t: [to[0] - rf[0], to[1] - rf[1], to[2] - rf[2]],
        scale: 1.0,
    }
}

/// Umeyama (1991): the rotation `R` (proper), translation `t` and, with `with_scale`, scale
/// `s` minimising `Σ |ref_i − (s R est_i + t)|²`. None when the sets are empty or of unequal
/// length. With every estimate point the same, `R = I` and the scale is NaN (0/0).
pub fn umeyama(est: &[Vec3], refp: &[Vec3], with_scale: bool) -> Option<Similarity> {
    if est.is_empty() || est.len() != refp.len() {
        return None;
    }
    let n = est.len() as f64;
    let (mu_e, mu_r) = (mean(est), mean(refp));
    let mut cov = [[0.0; 3]; 3];
    let mut var_e = 0.0;
    for (e, r) in est.iter().zip(refp) {
        let de = [e[0] - mu_e[0], e[1] - mu_e[1], e[2] - mu_e[2]];
        let dr = [r[0] - mu_r[0], r[1] - mu_r[1], r[2] - mu_r[2]];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += dr[i] * de[j];
            }
        }
        var_e += de[0] * de[0] + de[1] * de[1] + de[2] * de[2];
    }
    let cov = cov.map(|row| row.map(|v| v / n));
    let var_e = var_e / n;
    let d = svd3(&cov);
    // A reflection fits better than any rotation: flip the least significant axis.
    let flip = if det3(&d.u) * det3(&d.v) < 0.0 {
        -1.0
    } else {
        1.0
    };
    let sdiag = [1.0, 1.0, flip];
    let r: Mat3 = std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|k| d.u[i][k] * sdiag[k] * d.v[j][k]).sum())
    });
    let s = if with_scale {
        (d.sigma[0] + d.sigma[1] + flip * d.sigma[2]) / var_e
    } else {
        1.0
    };
    let rm = mat_vec(&r, &mu_e);
    Some(Similarity {
        r,
        t: std::array::from_fn(|i| mu_r[i] - s * rm[i]),
        scale: s,
    })
}

/// The angle θ (rad) minimising `Σ |R(θ)(e − ce) − (r − cr)|²` over the horizontal parts of
/// two point sets, centred on `ce` and `cr`.
pub fn yaw_fit(est: &[[f64; 2]], refp: &[[f64; 2]], ce: [f64; 2], cr: [f64; 2]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (e, r) in est.iter().zip(refp) {
        let (ex, ey) = (e[0] - ce[0], e[1] - ce[1]);
        let (rx, ry) = (r[0] - cr[0], r[1] - cr[1]);
        num += ex * ry - ey * rx;
        den += ex * rx + ey * ry;
    }
    num.atan2(den)
}

fn xy(p: &[Vec3]) -> Vec<[f64; 2]> {
    p.iter().map(|v| [v[0], v[1]]).collect()
}

/// Both shifted to start at the origin, then the yaw about the start that best fits the
/// horizontal positions. None when empty or of unequal length.
pub fn start_yaw(est: &[Vec3], refp: &[Vec3]) -> Option<Similarity> {
    if est.is_empty() || est.len() != refp.len() {
        return None;
    }
    let (e0, r0) = (est[0], refp[0]);
    let th = yaw_fit(&xy(est), &xy(refp), [e0[0], e0[1]], [r0[0], r0[1]]);
    Some(rigid_through(rz(th), &e0, &r0))
}

/// Rotation about the vertical + 3-D translation, least squares. None when empty or of
/// unequal length.
pub fn four_dof(est: &[Vec3], refp: &[Vec3]) -> Option<Similarity> {
    if est.is_empty() || est.len() != refp.len() {
        return None;
    }
    let (mu_e, mu_r) = (mean(est), mean(refp));
    let th = yaw_fit(&xy(est), &xy(refp), [mu_e[0], mu_e[1]], [mu_r[0], mu_r[1]]);
    Some(rigid_through(rz(th), &mu_e, &mu_r))
}

/// The sample the PyShoe rule takes the heading at: the authors' distance of sample `i + 1`
/// from the start is their entry `i`, and the first entry reaching `dist_m` (m, horizontal,
/// of the estimate) is the index they use; sample 300 (or the last) if none does.
pub fn pyshoe_index(est: &[Vec3], dist_m: f64) -> usize {
    let Some(e0) = est.first() else {
        return 0;
    };
    est[1..]
        .iter()
        .position(|p| {
            let (x, y) = (p[0] - e0[0], p[1] - e0[1]);
            (x * x + y * y).sqrt() >= dist_m
        })
        .unwrap_or_else(|| 300.min(est.len() - 1))
}

/// The PyShoe authors' alignment (`ins_tools/util.py: align_plots`): both shifted to the
/// origin, the estimate turned about the vertical so that its horizontal position at
/// [`pyshoe_index`] points the way the reference's does there. None when empty or of unequal
/// length.
pub fn pyshoe(est: &[Vec3], refp: &[Vec3], dist_m: f64) -> Option<Similarity> {
    if est.is_empty() || est.len() != refp.len() {
        return None;
    }
    let k = pyshoe_index(est, dist_m);
    let (e0, r0) = (est[0], refp[0]);
    let v1 = [est[k][0] - e0[0], est[k][1] - e0[1]];
    let v2 = [refp[k][0] - r0[0], refp[k][1] - r0[1]];
    let (n1, n2) = (
        (v1[0] * v1[0] + v1[1] * v1[1]).sqrt(),
        (v2[0] * v2[0] + v2[1] * v2[1]).sqrt(),
    );
    let th = if n1 == 0.0 || n2 == 0.0 {
        0.0
    } else {
        (v1[0] * v2[1] - v1[1] * v2[0]).atan2(v1[0] * v2[0] + v1[1] * v2[1])
    };
    Some(rigid_through(rz(th), &e0, &r0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat::{from_rotvec, to_matrix};

    fn path(n: usize) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.05;
                [
                    5.0 * (0.3 * t).cos(),
                    3.0 * (0.5 * t).sin(),
                    0.2 * t.sin() + 0.01 * t,
                ]
            })
            .collect()
    }

    fn close(a: &Vec3, b: &Vec3, tol: f64) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
    }

    #[test]
    fn umeyama_recovers_a_known_similarity_exactly() {
        let refp = path(300);
        let r = to_matrix(&from_rotvec(&[0.2, -0.1, 0.9]));
        let (s, t) = (1.25, [1.0, -2.0, 3.0]);
        // est = Rᵀ (ref − t) / s, so ref = s R est + t.
        let est: Vec<Vec3> = refp
            .iter()
            .map(|p| {
                let d = [p[0] - t[0], p[1] - t[1], p[2] - t[2]];
                std::array::from_fn(|i| (0..3).map(|k| r[k][i] * d[k]).sum::<f64>() / s)
            })
            .collect();
        let sim = umeyama(&est, &refp, true).unwrap();
        assert!((sim.scale - s).abs() < 1e-12);
        assert!(close(&sim.t, &t, 1e-11));
        for i in 0..3 {
            assert!(close(&sim.r[i], &r[i], 1e-12));
        }
        let rigid = umeyama(&est, &refp, false).unwrap();
        assert_eq!(rigid.scale, 1.0);
        for i in 0..3 {
            assert!(close(&rigid.r[i], &r[i], 1e-12));
        }
        assert!(umeyama(&est[..2], &refp, false).is_none());
    }

    #[test]
    fn a_reflected_set_gets_a_proper_rotation() {
        // ref is est mirrored in x: the best rotation is not the mirror (det +1).
        let est = path(100);
        let refp: Vec<Vec3> = est.iter().map(|p| [-p[0], p[1], p[2]]).collect();
        let sim = umeyama(&est, &refp, false).unwrap();
        assert!((det3(&sim.r) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn collinear_points_land_on_the_reference_line() {
        let est: Vec<Vec3> = (0..10).map(|i| [i as f64, 0.0, 0.0]).collect();
        let refp: Vec<Vec3> = (0..10)
            .map(|i| [1.0, 2.0 * i as f64, 3.0 + i as f64])
            .collect();
        let sim = umeyama(&est, &refp, true).unwrap();
        for (e, r) in est.iter().zip(&refp) {
            assert!(close(&sim.apply(e), r, 1e-12));
        }
        assert!((sim.scale - 5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn yaw_only_fits_recover_a_heading_and_the_pyshoe_index() {
        let refp = path(200);
        let rot = rz(0.5);
        let est: Vec<Vec3> = refp
            .iter()
            .map(|p| {
                let q = mat_vec(&rot, p);
                [q[0] + 0.5, q[1] - 0.2, q[2] + 0.1]
            })
            .collect();
        for sim in [
            start_yaw(&est, &refp).unwrap(),
            four_dof(&est, &refp).unwrap(),
            pyshoe(&est, &refp, 0.8).unwrap(),
        ] {
            assert!((sim.r[1][0].atan2(sim.r[0][0]) + 0.5).abs() < 1e-12);
            for (e, r) in est.iter().zip(&refp) {
                assert!(close(&sim.apply(e), r, 1e-12));
            }
        }
        // Straight line at 0.01 m per sample: sample 81 is the first 0.8 m out (their entry 80).
        let line: Vec<Vec3> = (0..400).map(|i| [0.01 * i as f64, 0.0, 0.0]).collect();
        assert_eq!(pyshoe_index(&line, 0.805), 80);
        assert_eq!(pyshoe_index(&line[..50], 0.8), 49);
        assert_eq!(pyshoe_index(&vec![[0.0; 3]; 500], 0.8), 300);
    }
}
