//! Rest detection for calibration: the moving standard deviation of a triad.

use crate::quat::Vec3;

/// Per sample, the root-sum-square over the three axes of the standard deviation in the
/// centred window of `2 half + 1` samples (shortened at the ends). Units of the input.
///
/// A window holding a non-finite sample (NaN or ±inf on any axis) gives `+inf`: its spread
/// is unknown, and rest detection must read it as motion under any comparison (a NaN would
/// pass `!(s > limit)`). Other windows are unaffected by it.
pub fn moving_std(x: &[Vec3], half: usize) -> Vec<f64> {
    let n = x.len();
    let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
    // Prefix sums of deviations from the first finite sample keep the variance well
    // conditioned; a non-finite sample adds nothing to them (it would poison every later
    // window) and is counted instead.
    let Some(x0) = x.iter().copied().find(finite) else {
        return vec![f64::INFINITY; n];
    };
    let mut s = vec![[0.0; 3]; n + 1];
    let mut s2 = vec![[0.0; 3]; n + 1];
    let mut bad = vec![0usize; n + 1];
    for (i, v) in x.iter().enumerate() {
        let ok = finite(v);
        bad[i + 1] = bad[i] + usize::from(!ok);
        for k in 0..3 {
            let d = if ok { v[k] - x0[k] } else { 0.0 };
            s[i + 1][k] = s[i][k] + d;
            s2[i + 1][k] = s2[i][k] + d * d;
        }
    }
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(n);
            if bad[b] > bad[a] {
                return f64::INFINITY;
            }
            let m = (b - a) as f64;
            (0..3)
                .map(|k| {
                    let mean = (s[b][k] - s[a][k]) / m;
                    let var = (s2[b][k] - s2[a][k]) / m - mean * mean;
                    // Finite samples so large that their squares overflow leave inf − inf.
                    if var.is_nan() {
                        f64::INFINITY
                    } else {
                        var.max(0.0)
                    }
                })
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::moving_std;

    /// Two-pass root-sum-square standard deviation of `x[a..b]`.
    fn direct(x: &[[f64; 3]], a: usize, b: usize) -> f64 {
        let w = &x[a..b];
        let m = w.len() as f64;
        (0..3)
            .map(|k| {
                let mean = w.iter().map(|v| v[k]).sum::<f64>() / m;
                w.iter().map(|v| (v[k] - mean).powi(2)).sum::<f64>() / m
            })
            .sum::<f64>()
            .sqrt()
    }

    fn signal(n: usize) -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| {
                let v = (i as f64 * 0.7).sin();
                [v, 2.0 * v, 1000.0 + v]
            })
            .collect()
    }

    #[test]
    fn moving_std_matches_direct() {
        let x = signal(50);
        let half = 3;
        let s = moving_std(&x, half);
        assert_eq!(s.len(), x.len());
        for (i, si) in s.iter().enumerate() {
            let d = direct(&x, i.saturating_sub(half), (i + half + 1).min(x.len()));
            assert!((si - d).abs() < 1e-9, "sample {i}: {si} vs {d}");
        }
        assert!(moving_std(&[], 3).is_empty());
        assert_eq!(moving_std(&[[1.0, 2.0, 3.0]; 4], 1), vec![0.0; 4]);
    }

    #[test]
    fn a_non_finite_burst_is_never_still_and_leaves_other_windows_alone() {
        let half = 3;
        let x = signal(60);
        let mut y = x.clone();
        y[20][1] = f64::NAN;
        y[21] = [f64::NAN; 3];
        y[22][2] = f64::INFINITY;
        y[0] = [f64::NAN, 0.0, 0.0]; // the reference sample too
        let s = moving_std(&y, half);
        for (i, si) in s.iter().enumerate() {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(y.len()));
            let covered = a == 0 || (a <= 22 && b > 20);
            if covered {
                assert_eq!(*si, f64::INFINITY, "sample {i}");
            } else {
                let d = direct(&x, a, b);
                assert!((si - d).abs() < 1e-9, "sample {i}: {si} vs {d}");
            }
        }
        // windows after the burst: not one of them reads as still (the old kernel gave 0)
        assert!(s[26..].iter().all(|&v| v > 0.1));
        assert!(moving_std(&[[f64::NAN; 3]; 5], 1)
            .iter()
            .all(|&v| v == f64::INFINITY));
    }
}
