//! Singular value decomposition of a 3×3 matrix by one-sided (Hestenes) Jacobi rotations:
//! accurate to working precision in every singular vector with a distinct singular value,
//! which the least-squares rotation of Umeyama's method needs.

use crate::quat::{cross, dot, norm3, Mat3, Vec3};

/// `A = U diag(σ) Vᵀ` with `σ₀ ≥ σ₁ ≥ σ₂ ≥ 0`; `U`, `V` orthogonal (det ±1).
#[derive(Clone, Copy, Debug)]
pub struct Svd3 {
    pub u: Mat3,
    pub sigma: Vec3,
    pub v: Mat3,
}

fn col(m: &Mat3, j: usize) -> Vec3 {
    [m[0][j], m[1][j], m[2][j]]
}

fn set_col(m: &mut Mat3, j: usize, c: &Vec3) {
    for i in 0..3 {
        m[i][j] = c[i];
    }
}

/// Left singular vectors of singular values that are zero to working precision are not
/// defined by `A`: any orthonormal completion is a valid SVD (`U = I` for `A = 0`, as LAPACK).
fn complete(u: &mut Mat3, rank: usize) {
    if rank == 0 {
        *u = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        return;
    }
    let u0 = col(u, 0);
    if rank == 1 {
        // The coordinate axis least aligned with u₀, made orthogonal to it.
        let j = (0..3)
            .min_by(|&a, &b| u0[a].abs().total_cmp(&u0[b].abs()))
            .unwrap_or(0);
        let mut e = [0.0; 3];
        e[j] = 1.0;
        let p = dot(&u0, &e);
        let w = [e[0] - p * u0[0], e[1] - p * u0[1], e[2] - p * u0[2]];
        let n = norm3(&w);
        set_col(u, 1, &[w[0] / n, w[1] / n, w[2] / n]);
    }
    let u2 = cross(&u0, &col(u, 1));
    set_col(u, 2, &u2);
}

/// SVD of `a` (see [`Svd3`]).
pub fn svd3(a: &Mat3) -> Svd3 {
    let mut w = *a;
    let mut v: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..64 {
        let mut rotated = false;
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let (wp, wq) = (col(&w, p), col(&w, q));
            let (alpha, beta, gamma) = (dot(&wp, &wp), dot(&wq, &wq), dot(&wp, &wq));
            if gamma == 0.0 || gamma.abs() <= 1e-16 * (alpha * beta).sqrt() {
                continue;
            }
            rotated = true;
            let zeta = (beta - alpha) / (2.0 * gamma);
            let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
            let c = 1.0 / (1.0 + t * t).sqrt();
            let s = c * t;
            for m in [&mut w, &mut v] {
                for row in m.iter_mut() {
                    let (xp, xq) = (row[p], row[q]);
                    row[p] = c * xp - s * xq;
                    row[q] = s * xp + c * xq;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let norms = [0, 1, 2].map(|j| norm3(&col(&w, j)));
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    let sigma = order.map(|j| norms[j]);
    let mut u = [[0.0; 3]; 3];
    let mut vs = [[0.0; 3]; 3];
    // Columns below this carry no direction of `a` above rounding.
    let tiny = sigma[0] * 8.0 * f64::EPSILON;
    let mut rank = 0;
    for (k, &j) in order.iter().enumerate() {
        set_col(&mut vs, k, &col(&v, j));
        if sigma[k] > tiny && sigma[k] > 0.0 {
            let c = col(&w, j);
            set_col(
                &mut u,
                k,
                &[c[0] / sigma[k], c[1] / sigma[k], c[2] / sigma[k]],
            );
            rank = k + 1;
        }
    }
    if rank < 3 {
        complete(&mut u, rank);
    }
    Svd3 { u, sigma, v: vs }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::linalg::det3;

    fn check(a: &Mat3) -> Svd3 {
        let d = svd3(a);
        let scale = d.sigma[0].max(1.0);
        for i in 0..3 {
            for j in 0..3 {
                let r: f64 = (0..3).map(|k| d.u[i][k] * d.sigma[k] * d.v[j][k]).sum();
                assert!(
                    (r - a[i][j]).abs() < 1e-14 * scale,
                    "{i},{j}: {r} vs {}",
                    a[i][j]
                );
                let uu: f64 = (0..3).map(|k| d.u[k][i] * d.u[k][j]).sum();
                let vv: f64 = (0..3).map(|k| d.v[k][i] * d.v[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((uu - want).abs() < 1e-14 && (vv - want).abs() < 1e-14);
            }
        }
        assert!(d.sigma[0] >= d.sigma[1] && d.sigma[1] >= d.sigma[2] && d.sigma[2] >= 0.0);
        assert!((det3(&d.u).abs() - 1.0).abs() < 1e-14);
        d
    }

    #[test]
    fn reconstructs_full_rank_and_rank_deficient_matrices() {
        // diag(3, 2, 1) between two known rotations: σ = (3, 2, 1) exactly.
        let q1 = crate::quat::from_rotvec(&[0.3, -0.7, 1.1]);
        let q2 = crate::quat::from_rotvec(&[-1.4, 0.2, 0.5]);
        let (r1, r2) = (crate::quat::to_matrix(&q1), crate::quat::to_matrix(&q2));
        let a: Mat3 = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                (0..3)
                    .map(|k| r1[i][k] * [3.0, 2.0, 1.0][k] * r2[j][k])
                    .sum()
            })
        });
        let d = check(&a);
        for (s, want) in d.sigma.iter().zip([3.0, 2.0, 1.0]) {
            assert!((s - want).abs() < 1e-14);
        }
        // Rank 2 and rank 1 (planar and collinear point sets), a zero matrix, a reflection.
        check(&[[1.0, 2.0, 0.0], [3.0, -1.0, 0.0], [0.5, 0.5, 0.0]]);
        check(&[[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]);
        check(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [-1.0, -2.0, -3.0]]);
        let z = check(&[[0.0; 3]; 3]);
        assert_eq!(z.sigma, [0.0; 3]);
        check(&[[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
    }
}
