//! Error statistics of aligned trajectories (m): absolute (ATE), relative over a time or a
//! distance (RPE), PyShoe's 2-D ARMSE, and stride lengths between stance midpoints.

use super::align::pyshoe;
use crate::quat::Vec3;

/// RMSE, mean, median and maximum of a set of errors (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    pub max: f64,
}

/// [`Stats`] of `err` (reordered in place); None when empty.
pub fn stats(err: &mut [f64]) -> Option<Stats> {
    let n = err.len();
    if n == 0 {
        return None;
    }
    let nf = n as f64;
    let rmse = (err.iter().map(|e| e * e).sum::<f64>() / nf).sqrt();
    let mean = err.iter().sum::<f64>() / nf;
    let max = err.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, mid, _) = err.select_nth_unstable_by(n / 2, f64::total_cmp);
    let mid = *mid;
    let median = if n % 2 == 1 {
        mid
    } else {
        // The largest of the lower half is the other middle value.
        let below = lo.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (below + mid) / 2.0
    };
    Some(Stats {
        rmse,
        mean,
        median,
        max,
    })
}

fn norm(d: &Vec3) -> f64 {
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Absolute trajectory error of aligned positions: statistics of the 3-D and of the
/// horizontal error norms. None when empty or of unequal length.
pub fn ate(est: &[Vec3], refp: &[Vec3]) -> Option<(Stats, Stats)> {
    if est.len() != refp.len() {
        return None;
    }
    let (mut e3, mut eh): (Vec<f64>, Vec<f64>) = est
        .iter()
        .zip(refp)
        .map(|(e, r)| {
            let d = sub(e, r);
            (norm(&d), (d[0] * d[0] + d[1] * d[1]).sqrt())
        })
        .unzip();
    Some((stats(&mut e3)?, stats(&mut eh)?))
}

/// Distance travelled along `p` (m) up to each sample: 0 at the first.
pub fn path_distance(p: &[Vec3]) -> Vec<f64> {
    let mut out = Vec::with_capacity(p.len());
    let mut s = 0.0;
    out.extend(p.first().map(|_| 0.0));
    for w in p.windows(2) {
        s += norm(&sub(&w[1], &w[0]));
        out.push(s);
    }
    out
}

/// Relative position errors: for each sample `i` the first sample `j` with
/// `axis[j] ≥ axis[i] + delta` (`axis` non-decreasing: times in s, or [`path_distance`] of the
/// reference in m), error `|(est_j − est_i) − (ref_j − ref_i)|` m, for each `i` that has a `j`.
pub fn rpe_errors(axis: &[f64], est: &[Vec3], refp: &[Vec3], delta: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for (i, &a) in axis.iter().enumerate() {
        let target = a + delta;
        let j = axis.partition_point(|&x| x < target);
        if j >= axis.len() {
            continue;
        }
        let de = sub(&est[j], &est[i]);
        let dr = sub(&refp[j], &refp[i]);
        out.push(norm(&sub(&de, &dr)));
    }
    out
}

/// [`Stats`] of [`rpe_errors`] and their number; None when no pair exists or the lengths
/// differ.
pub fn rpe(axis: &[f64], est: &[Vec3], refp: &[Vec3], delta: f64) -> Option<(Stats, usize)> {
    if axis.len() != est.len() || est.len() != refp.len() {
        return None;
    }
    let mut err = rpe_errors(axis, est, refp, delta);
    let n = err.len();
    stats(&mut err).map(|s| (s, n))
}

/// PyShoe's 2-D ARMSE (m), `mean_k sqrt((dx² + dy²) / 2)` after the PyShoe alignment with
/// the heading taken at `dist_m` m (their `compute_error(..., '2d')`, without their rounding
/// to mm). None when empty or of unequal length.
pub fn pyshoe_armse(est: &[Vec3], refp: &[Vec3], dist_m: f64) -> Option<f64> {
    let al = pyshoe(est, refp, dist_m)?;
    let sum: f64 = est
        .iter()
        .zip(refp)
        .map(|(e, r)| {
            let a = al.apply(e);
            let (dx, dy) = (a[0] - r[0], a[1] - r[1]);
            ((dx * dx + dy * dy) / 2.0).sqrt()
        })
        .sum();
    Some(sum / est.len() as f64)
}

/// Midpoint sample of each run of `true` in `zupt` (a stance), `(first + last) / 2` rounded
/// down.
pub fn stance_midpoints(zupt: &[bool]) -> Vec<usize> {
    let mut mids = Vec::new();
    let mut start = None;
    for (i, &z) in zupt.iter().chain(std::iter::once(&false)).enumerate() {
        match (z, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                mids.push((s + i - 1) / 2);
                start = None;
            }
            _ => {}
        }
    }
    mids
}

/// Horizontal stride lengths (m) of an estimate and of a reference between consecutive
/// [`stance_midpoints`], keeping strides where both are finite and the reference's is at
/// least `min_stride` m. None when the lengths differ.
pub fn stride_lengths(
    pos: &[[f64; 2]],
    zupt: &[bool],
    refp: &[[f64; 2]],
    min_stride: f64,
) -> Option<(Vec<f64>, Vec<f64>)> {
    if pos.len() != zupt.len() || refp.len() != zupt.len() {
        return None;
    }
    let len = |p: &[[f64; 2]], a: usize, b: usize| {
        let (dx, dy) = (p[b][0] - p[a][0], p[b][1] - p[a][1]);
        (dx * dx + dy * dy).sqrt()
    };
    let mids = stance_midpoints(zupt);
    let (mut est, mut rf) = (Vec::new(), Vec::new());
    for w in mids.windows(2) {
        let (e, r) = (len(pos, w[0], w[1]), len(refp, w[0], w[1]));
        // `>=` is false for NaN: a non-finite reference stride is dropped with it.
        if e.is_finite() && r.is_finite() && r >= min_stride {
            est.push(e);
            rf.push(r);
        }
    }
    Some((est, rf))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_by_hand() {
        let s = stats(&mut [3.0, 0.0, 4.0, 1.0]).unwrap();
        assert_eq!(s.median, 2.0);
        assert_eq!(s.max, 4.0);
        assert_eq!(s.mean, 2.0);
        assert!((s.rmse - (26.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(stats(&mut [5.0, 1.0, 2.0]).unwrap().median, 2.0);
        assert!(stats(&mut []).is_none());
    }

    #[test]
    fn rpe_of_a_constant_drift_path() {
        // The estimate drifts by 0.1 m/s in y over a reference moving 1 m/s in x: every pair
        // 2 s apart is 0.2 m off, every pair 3 m apart 0.3 m off.
        let t: Vec<f64> = (0..101).map(|i| i as f64 * 0.1).collect();
        let refp: Vec<Vec3> = t.iter().map(|&t| [t, 0.0, 0.0]).collect();
        let est: Vec<Vec3> = t.iter().map(|&t| [t, 0.1 * t, 0.0]).collect();
        let (s, n) = rpe(&t, &est, &refp, 2.0 - 1e-9).unwrap();
        assert_eq!(n, 81);
        for v in [s.rmse, s.mean, s.median, s.max] {
            assert!((v - 0.2).abs() < 1e-12);
        }
        let d = path_distance(&refp);
        assert!((d[100] - 10.0).abs() < 1e-12);
        let (s, n) = rpe(&d, &est, &refp, 3.0 - 1e-9).unwrap();
        assert_eq!(n, 71);
        assert!((s.max - 0.3).abs() < 1e-12 && (s.mean - 0.3).abs() < 1e-12);
        assert!(rpe(&t, &est, &refp, 20.0).is_none());
        let (a3, ah) = ate(&est, &refp).unwrap();
        assert!((a3.max - 1.0).abs() < 1e-12 && (ah.mean - 0.5).abs() < 1e-12);
    }

    #[test]
    fn armse_and_strides_by_hand() {
        // Estimate = reference + 0.3 m in x beyond the alignment sample: sqrt(0.09/2) each.
        let refp: Vec<Vec3> = (0..200).map(|i| [0.01 * i as f64, 0.0, 0.0]).collect();
        let est: Vec<Vec3> = refp
            .iter()
            .map(|p| [p[0] + if p[0] > 1.0 { 0.3 } else { 0.0 }, 0.0, 0.0])
            .collect();
        let want = 99.0 * (0.09f64 / 2.0).sqrt() / 200.0;
        assert!((pyshoe_armse(&est, &refp, 0.8).unwrap() - want).abs() < 1e-12);
        let z = [true, true, false, false, true, true, true, false, true];
        assert_eq!(stance_midpoints(&z), vec![0, 5, 8]);
        let p: Vec<[f64; 2]> = (0..9).map(|i| [i as f64, 0.0]).collect();
        let (e, r) = stride_lengths(&p, &z, &p, 4.0).unwrap();
        assert_eq!((e, r), (vec![5.0], vec![5.0]));
    }
}
