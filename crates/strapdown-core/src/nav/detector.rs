//! Zero-velocity detectors for a foot-mounted IMU.
//!
//! SHOE (Skog, Händel, Nilsson, Rantakokko 2010): the generalised likelihood ratio statistic
//! `T_k = 1/W Σ_j ( |a_j − g ā/|ā||² / σ_a² + |ω_j|² / σ_ω² )` over a centred window of `W`
//! samples; zero velocity where `T_k < γ`.
//!
//! Adaptive (ours): the same statistic, but the threshold follows the gait. During each stance
//! the statistic falls to a floor whose height grows by orders of magnitude from slow walking to
//! running (PyShoe's per-trial optimal SHOE thresholds span 5·10⁵ … 10⁹ in their scaling, about
//! 1.3·10³ … 2.6·10⁶ in this one — their statistic is ≈ 370× ours on their files). The adaptive
//! detector declares zero velocity where `T_k < γ_lo` (a clearly still foot), or where `T_k`
//! lies within a factor `ratio` of the lowest value of the statistic within ±`floor_window_s`
//! (one gait cycle) and below the ceiling `γ_hi` (so a swing is never taken for a stance), in
//! a window that holds a gait cycle at all (its peak at least `ratio²` above its floor: a
//! steady rotation is not a stance) or whose statistic stays within `ratio` of `γ_lo` (a long
//! rest of a noisy sensor). The floor is steadied by a running median over
//! ±`floor_median_s` (a few strides).
//! Runs shorter than `min_run_s` are dropped: a stance lasts at least a few tens of ms.
//!
//! Missed-stance recovery (adaptive, `recover_gap > 0`): a walking or running foot is on the
//! ground once per stride, and one missed stance of a running stride (a 35 ms stance whose
//! statistic sits 6× above its neighbours') leaves two strides unaided and cost a PyShoe trial
//! 0.06 → 0.29 m. Stance runs closer than `min_swing_s` (no foot swings that fast) are one
//! foot-down event; where the interval between two events exceeds `recover_gap` times the
//! median of the neighbouring intervals (the local stride period, accepted between 0.5 and
//! 2 s), the `k = round(interval/period) − 1` missing events are looked for within a quarter
//! period of their expected times. The lowest statistic there is taken as a stance if it is
//! below `gamma_hi`, within `ratio` of the neighbouring events' lowest values (a stance of this
//! gait), and the swing on both sides rises `ratio^1.5` above it (a dip between swings, not a
//! slow swing); its core, the samples within `√ratio` of that minimum, becomes zero velocity.
//!
//! Rests left out of the floor (adaptive, `rest_s > 0`; off by default): foot-down events
//! longer than `rest_s` are rests, and a second pass takes the floor of the samples before
//! each rest without it (the gait arriving at a rest, not the gait leaving it). It keeps the
//! last stance before a rest whole; on the bench it helped x-io, left foot_gx5 alone and
//! cost PyShoe (docs/navigation.md), so it stays off.

// Index loops mirror the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use crate::quat::Vec3;

/// Parameters of the detectors. `sigma_a` m/s², `sigma_w` rad/s, windows in s; thresholds are
/// on the dimensionless statistic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectorParams {
    pub window_s: f64,
    pub sigma_a: f64,
    pub sigma_w: f64,
    pub g: f64,
    /// SHOE threshold and the adaptive detector's "clearly still" threshold.
    pub gamma_lo: f64,
    /// Adaptive ceiling.
    pub gamma_hi: f64,
    /// Adaptive: factor above the local floor of the statistic.
    pub ratio: f64,
    /// Adaptive: half-width of the window for the local floor, s.
    pub floor_window_s: f64,
    /// Adaptive: half-width of the running median that steadies the floor across strides, s
    /// (0 = off).
    pub floor_median_s: f64,
    /// Both: shortest zero-velocity run kept, s (0 keeps all).
    pub min_run_s: f64,
    /// Adaptive: an interval between foot-down events longer than this many local stride
    /// periods is searched for a missed stance (0 = off).
    pub recover_gap: f64,
    /// Adaptive: stance runs closer than this, s, are one foot-down event.
    pub min_swing_s: f64,
    /// Adaptive: foot-down events longer than this, s, are rests and do not set the floor of
    /// the gait that runs into them (0 = off).
    pub rest_s: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            window_s: 0.025,
            sigma_a: 0.01,
            sigma_w: 0.1_f64.to_radians(),
            g: 9.8,
            gamma_lo: 3.0e3,
            gamma_hi: 1.0e7,
            ratio: 10.0,
            floor_window_s: 0.75,
            floor_median_s: 3.0,
            min_run_s: 0.0,
            recover_gap: 1.6,
            min_swing_s: 0.2,
            rest_s: 0.0,
        }
    }
}

/// The SHOE statistic for every sample, over a centred window of `max(1, round(window_s/dt))`
/// samples (`dt` the median sample period). Non-finite samples give `+∞` in every window
/// holding them (never zero velocity on unknown data).
pub fn shoe_statistic(acc: &[Vec3], gyr: &[Vec3], dt: f64, p: &DetectorParams) -> Vec<f64> {
    let n = acc.len();
    let w = ((p.window_s / dt).round() as usize).max(1);
    let half = w / 2;
    let mut out = vec![f64::INFINITY; n];
    if n == 0 {
        return out;
    }
    let inv_a = 1.0 / (p.sigma_a * p.sigma_a);
    let inv_w = 1.0 / (p.sigma_w * p.sigma_w);
    // Prefix sums give the window means in O(1) per sample; the statistic expands as
    // Σ|a|² − 2 g ā·Σa/|ā| + W g², so only sums of a, |a|² and |ω|² are needed.
    let mut s_a = vec![[0.0; 3]; n + 1];
    let mut s_aa = vec![0.0; n + 1];
    let mut s_ww = vec![0.0; n + 1];
    let mut s_bad = vec![0usize; n + 1];
    for k in 0..n {
        let (a, g) = (acc[k], gyr[k]);
        let ok = a.iter().chain(g.iter()).all(|x| x.is_finite());
        let (a, g) = if ok { (a, g) } else { ([0.0; 3], [0.0; 3]) };
        for i in 0..3 {
            s_a[k + 1][i] = s_a[k][i] + a[i];
        }
        s_aa[k + 1] = s_aa[k] + a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
        s_ww[k + 1] = s_ww[k] + g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
        s_bad[k + 1] = s_bad[k] + usize::from(!ok);
    }
    for (k, o) in out.iter_mut().enumerate() {
        let lo = k.saturating_sub(half);
        let hi = (lo + w).min(n);
        let lo = hi.saturating_sub(w);
        if s_bad[hi] - s_bad[lo] > 0 {
            continue;
        }
        let m = (hi - lo) as f64;
        let sa: Vec3 = std::array::from_fn(|i| s_a[hi][i] - s_a[lo][i]);
        let norm_sa = (sa[0] * sa[0] + sa[1] * sa[1] + sa[2] * sa[2]).sqrt();
        let saa = s_aa[hi] - s_aa[lo];
        let acc_term = (saa - 2.0 * p.g * norm_sa + m * p.g * p.g).max(0.0);
        let gyr_term = s_ww[hi] - s_ww[lo];
        *o = (acc_term * inv_a + gyr_term * inv_w) / m;
    }
    out
}

/// Drops `true` runs shorter than `min_len` samples.
pub fn drop_short_runs(zv: &mut [bool], min_len: usize) {
    if min_len <= 1 {
        return;
    }
    let n = zv.len();
    let mut k = 0;
    while k < n {
        if zv[k] {
            let start = k;
            while k < n && zv[k] {
                k += 1;
            }
            if k - start < min_len {
                zv[start..k].iter_mut().for_each(|z| *z = false);
            }
        } else {
            k += 1;
        }
    }
}

/// SHOE: `T_k < gamma_lo`, then runs shorter than `min_run_s` dropped.
pub fn shoe_zv(stat: &[f64], dt: f64, p: &DetectorParams) -> Vec<bool> {
    let mut zv: Vec<bool> = stat.iter().map(|&s| s < p.gamma_lo).collect();
    drop_short_runs(&mut zv, (p.min_run_s / dt).round() as usize);
    zv
}

/// Sliding-window minimum over `[k − half, k + half]` (monotone deque, O(n)).
fn sliding_min(x: &[f64], half: usize) -> Vec<f64> {
    let n = x.len();
    let mut out = vec![f64::INFINITY; n];
    let mut dq: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
    let mut next = 0;
    for (k, o) in out.iter_mut().enumerate() {
        let hi = (k + half).min(n.saturating_sub(1));
        while next <= hi {
            while dq.back().is_some_and(|&j| x[j] >= x[next]) {
                dq.pop_back();
            }
            dq.push_back(next);
            next += 1;
        }
        while dq.front().is_some_and(|&j| j + half < k) {
            dq.pop_front();
        }
        if let Some(&j) = dq.front() {
            *o = x[j];
        }
    }
    out
}

/// Running median of `x` over `[k − half, k + half]`, evaluated every `step` samples and held
/// in between (the floor it smooths is piecewise constant, so this loses nothing visible).
fn running_median(x: &[f64], half: usize, step: usize) -> Vec<f64> {
    let n = x.len();
    let step = step.max(1);
    let mut out = vec![f64::NAN; n];
    let mut buf: Vec<f64> = Vec::new();
    let mut k = 0;
    while k < n {
        let lo = k.saturating_sub(half);
        let hi = (k + half + 1).min(n);
        buf.clear();
        buf.extend(
            x[lo..hi]
                .iter()
                .step_by(step)
                .copied()
                .filter(|v| !v.is_nan()),
        );
        let m = if buf.is_empty() {
            x[k]
        } else {
            let mid = buf.len() / 2;
            *buf.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        let end = (k + step).min(n);
        out[k..end].iter_mut().for_each(|o| *o = m);
        k = end;
    }
    out
}

/// Zero velocity where the statistic is clearly still, or near this gait's `floor` and a
/// gait cycle (`peak` ≥ ratio² × floor) or a noisy rest is in the window.
fn classify(stat: &[f64], floor: &[f64], peak: &[f64], p: &DetectorParams) -> Vec<bool> {
    let contrast = p.ratio * p.ratio;
    stat.iter()
        .zip(floor.iter().zip(peak))
        .map(|(&s, (&f, &m))| {
            // Without a gait cycle in the window it is a rest or a steady turn: a rest of a
            // noisy sensor sits within `ratio` of `gamma_lo`, a turn far above it.
            let cycle_or_rest = m > contrast * f || s < p.ratio * p.gamma_lo;
            s < p.gamma_lo || (s < p.gamma_hi && s < p.ratio * f && cycle_or_rest)
        })
        .collect()
}

/// Stance runs closer than `min_swing` samples merged into foot-down events `(start, stop)`.
fn foot_down_events(zv: &[bool], min_swing: usize) -> Vec<(usize, usize)> {
    let mut ev: Vec<(usize, usize)> = Vec::new();
    for (a, b) in runs(zv) {
        match ev.last_mut() {
            Some(last) if a - last.1 < min_swing => last.1 = b,
            _ => ev.push((a, b)),
        }
    }
    ev
}

/// The adaptive detector (module docs).
pub fn adaptive_zv(stat: &[f64], dt: f64, p: &DetectorParams) -> Vec<bool> {
    let half = ((p.floor_window_s / dt).round() as usize).max(1);
    let floor_of = |x: &[f64]| {
        let f = sliding_min(x, half);
        if p.floor_median_s > 0.0 {
            // A single stance's floor can dip far below the gait's typical one (a pause, a
            // scuff); the median over a few strides is the level this gait really reaches.
            let mhalf = ((p.floor_median_s / dt).round() as usize).max(1);
            let step = ((0.02 / dt).round() as usize).max(1);
            running_median(&f, mhalf, step)
        } else {
            f
        }
    };
    let floor = floor_of(stat);
    let neg: Vec<f64> = stat.iter().map(|&s| -s).collect();
    let peak: Vec<f64> = sliding_min(&neg, half).iter().map(|&m| -m).collect();
    let min_len = (p.min_run_s / dt).round() as usize;
    let pass = |floor: &[f64]| {
        let mut zv = classify(stat, floor, &peak, p);
        drop_short_runs(&mut zv, min_len);
        if p.recover_gap > 0.0 {
            recover_missed(&mut zv, stat, dt, p, min_len.max(1));
        }
        zv
    };
    let zv = pass(&floor);
    if p.rest_s.is_nan() || p.rest_s <= 0.0 {
        return zv;
    }
    // A rest sits an order of magnitude or more below a walking stance (sensor noise only)
    // and, lasting long, fills the running median: the last strides before it got the rest's
    // floor and lost most of their stance. The rest is left out of the floor of the gait
    // that runs into it, not of the gait that leaves it: a foot's first motion after a rest
    // (heel-off) sits between the rest's level and the swing's and under the gait's
    // threshold would pass as stance (symmetric version: foot_gx5 walk 35 0.76 → 2.34 %).
    // Where nothing else is within reach, the floor is the one it had.
    let rest_len = (p.rest_s / dt).round() as usize;
    let mhalf = ((p.floor_median_s / dt).round() as usize).max(1);
    let step = ((0.02 / dt).round() as usize).max(1);
    let reach = mhalf + half;
    let n = stat.len();
    let mut floor2 = floor.clone();
    let mut prev_end = 0;
    for (a, b) in foot_down_events(&zv, (p.min_swing_s / dt).round() as usize) {
        if b - a <= rest_len {
            continue;
        }
        let lo = a.saturating_sub(reach).max(prev_end);
        prev_end = b;
        if lo >= a {
            continue;
        }
        let s0 = lo.saturating_sub(reach);
        let e0 = (a + reach).min(b).min(n);
        let mut x = stat[s0..e0].to_vec();
        x[a - s0..].iter_mut().for_each(|v| *v = f64::INFINITY);
        let f: Vec<f64> = sliding_min(&x, half)
            .into_iter()
            .map(|v| if v.is_finite() { v } else { f64::NAN })
            .collect();
        let f = if p.floor_median_s > 0.0 {
            running_median(&f, mhalf, step)
        } else {
            f
        };
        for k in lo..a {
            if !f[k - s0].is_nan() {
                floor2[k] = f[k - s0];
            }
        }
    }
    pass(&floor2)
}

/// `(start, stop)` of every `true` run.
fn runs(zv: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < zv.len() {
        if zv[k] {
            let a = k;
            while k < zv.len() && zv[k] {
                k += 1;
            }
            out.push((a, k));
        } else {
            k += 1;
        }
    }
    out
}

fn median(v: &mut [f64]) -> f64 {
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

fn finite_max(x: &[f64]) -> f64 {
    x.iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Missed-stance recovery (module docs): marks the core of each recovered stance in `zv`.
fn recover_missed(zv: &mut [bool], stat: &[f64], dt: f64, p: &DetectorParams, min_len: usize) {
    const NEIGHBOURS: usize = 4;
    let ev = foot_down_events(zv, (p.min_swing_s / dt).round() as usize);
    if ev.len() < 4 {
        return;
    }
    let ev_min: Vec<f64> = ev
        .iter()
        .map(|&(a, b)| stat[a..b].iter().copied().fold(f64::INFINITY, f64::min))
        .collect();
    let d: Vec<usize> = ev.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let (contrast, core) = (p.ratio.powf(1.5), p.ratio.sqrt());
    let mut add: Vec<(usize, usize)> = Vec::new();
    for i in 0..d.len() {
        let lo = i.saturating_sub(NEIGHBOURS);
        let hi = (i + NEIGHBOURS + 1).min(d.len());
        let mut neigh: Vec<f64> = d[lo..i]
            .iter()
            .chain(&d[i + 1..hi])
            .map(|&x| x as f64)
            .collect();
        if neigh.len() < 2 {
            continue;
        }
        let period = median(&mut neigh);
        let di = d[i] as f64;
        if !(0.5..=2.0).contains(&(period * dt)) || di < p.recover_gap * period {
            continue;
        }
        let k = (di / period).round() as usize;
        if !(2..=4).contains(&k) {
            continue;
        }
        let (prev_stop, next_start) = (ev[i].1, ev[i + 1].0);
        let mut mins: Vec<f64> = ev_min[lo..(i + NEIGHBOURS + 2).min(ev.len())].to_vec();
        let level = p.ratio * median(&mut mins);
        for j in 1..k {
            let c = ev[i].0 as f64 + j as f64 * di / k as f64;
            let h = 0.25 * period;
            let a0 = ((c - h).max(prev_stop as f64)) as usize;
            let b0 = ((c + h + 1.0) as usize).min(next_start);
            if b0 < a0 + 3 {
                continue;
            }
            let m = (a0..b0)
                .min_by(|&x, &y| stat[x].total_cmp(&stat[y]))
                .unwrap();
            let smin = stat[m];
            if !(smin < p.gamma_hi && smin <= level) {
                continue;
            }
            let swing_ok = finite_max(&stat[prev_stop..m]) >= contrast * smin
                && finite_max(&stat[m..next_start]) >= contrast * smin;
            if !swing_ok {
                continue;
            }
            let (mut a, mut b) = (m, m + 1);
            while a > prev_stop && stat[a - 1] < core * smin {
                a -= 1;
            }
            while b < next_start && stat[b] < core * smin {
                b += 1;
            }
            if b - a >= min_len {
                add.push((a, b));
            }
        }
    }
    for (a, b) in add {
        zv[a..b].iter_mut().for_each(|z| *z = true);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistic_matches_the_direct_sum() {
        let p = DetectorParams::default();
        let acc: Vec<Vec3> = (0..50)
            .map(|k| {
                let s = (k as f64 * 0.37).sin();
                [0.1 * s, -0.05 * s, 9.8 + 0.02 * s]
            })
            .collect();
        let gyr: Vec<Vec3> = (0..50)
            .map(|k| [0.01 * (k as f64).cos(), 0.0, 0.002])
            .collect();
        let dt = 0.005;
        let stat = shoe_statistic(&acc, &gyr, dt, &p);
        let w = 5;
        let k = 20;
        let (lo, hi) = (k - w / 2, k - w / 2 + w);
        let mut mean = [0.0; 3];
        for a in &acc[lo..hi] {
            for i in 0..3 {
                mean[i] += a[i] / w as f64;
            }
        }
        let nm = (mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]).sqrt();
        let mut direct = 0.0;
        for j in lo..hi {
            let mut ea = 0.0;
            for i in 0..3 {
                ea += (acc[j][i] - p.g * mean[i] / nm).powi(2);
            }
            let ew: f64 = gyr[j].iter().map(|x| x * x).sum();
            direct += ea / p.sigma_a.powi(2) + ew / p.sigma_w.powi(2);
        }
        direct /= w as f64;
        assert!(
            (stat[k] - direct).abs() < 1e-6 * direct,
            "{} {}",
            stat[k],
            direct
        );
    }

    /// Strides of 0.8 s at 200 Hz: swing at 1e7, 100 ms stances at 6e4 with every third one
    /// stiller (1e4, which sets the floor), one stance (stride 5) only reaching 2e5 (above
    /// `ratio` × floor), and a mid-swing dip of 2e5 in stride 8 between two detected stances.
    fn gait(dt: f64) -> (Vec<f64>, usize, usize) {
        let period = (0.8 / dt) as usize;
        let stance = (0.1 / dt) as usize;
        let mut stat = vec![1e7; 12 * period];
        for s in 0..12 {
            let lvl = if s == 5 {
                2e5
            } else if s % 3 == 0 {
                1e4
            } else {
                6e4
            };
            stat[s * period..s * period + stance].fill(lvl);
        }
        let mid = 8 * period + period / 2;
        stat[mid..mid + stance / 2].fill(2e5);
        (stat, 5 * period + stance / 2, mid + 2)
    }

    #[test]
    fn a_missed_stride_stance_is_recovered_a_mid_swing_dip_is_not() {
        let dt = 0.005;
        let (stat, missed, dip) = gait(dt);
        let p = DetectorParams {
            recover_gap: 0.0,
            min_run_s: 0.03,
            ..DetectorParams::default()
        };
        let zv = adaptive_zv(&stat, dt, &p);
        assert!(
            !zv[missed] && !zv[dip],
            "the fixture must be missed without recovery"
        );
        assert!(zv[(0.8 / dt) as usize * 4 + 5]);
        let zv = adaptive_zv(
            &stat,
            dt,
            &DetectorParams {
                recover_gap: 1.6,
                ..p
            },
        );
        assert!(zv[missed], "missed stance not recovered");
        assert!(
            !zv[dip],
            "a mid-swing dip of a regular stride was taken for a stance"
        );
        // Its whole 100 ms core, nothing of the swing around it.
        let n = zv[missed - 40..missed + 40].iter().filter(|&&z| z).count();
        assert_eq!(n, (0.1 / dt) as usize);
    }

    /// Ten strides of 1.1 s at 200 Hz (swing 1e7, 0.25 s stances at 1e4), then a last
    /// stance less still than the others (5e4: a foot slowing to a stop, within `ratio` of the
    /// gait's floor) that runs straight into a 5 s rest at sensor-noise level (3e2).
    fn gait_into_rest(dt: f64) -> (Vec<f64>, usize, usize) {
        let period = (1.1 / dt) as usize;
        let stance = (0.25 / dt) as usize;
        let mut stat = vec![1e7; 11 * period + (5.0 / dt) as usize];
        for s in 0..10 {
            stat[s * period..s * period + stance].fill(1e4);
        }
        let last = 10 * period;
        stat[last..last + stance].fill(5e4);
        stat[last + stance..].fill(3e2);
        (stat, last, last + stance)
    }

    #[test]
    fn the_last_stance_before_a_long_rest_is_detected_in_full_with_rests_left_out() {
        let dt = 0.005;
        let (stat, a, b) = gait_into_rest(dt);
        let off = DetectorParams {
            min_run_s: 0.03,
            ..DetectorParams::default()
        };
        // The per-sample median is filled by the rest: its floor, 3e2, sets a threshold of
        // 3e3 and the stance at 5e4 is lost.
        let zv = adaptive_zv(&stat, dt, &off);
        assert!(zv[a..b].iter().filter(|&&z| z).count() < (b - a) / 2);
        let on = DetectorParams { rest_s: 0.5, ..off };
        let zv = adaptive_zv(&stat, dt, &on);
        assert!(zv[a..b].iter().all(|&z| z), "last stance cut short");
        assert!(zv[b..].iter().all(|&z| z), "the rest itself is still");
        // The swing before it stays a swing; the ordinary stances are untouched.
        assert!(!zv[a - 10]);
        let period = (1.1 / dt) as usize;
        assert!(zv[5 * period..5 * period + (0.25 / dt) as usize]
            .iter()
            .all(|&z| z));
        assert!(!zv[5 * period + (0.5 / dt) as usize]);
    }

    #[test]
    fn running_median_of_a_step() {
        let x: Vec<f64> = (0..100).map(|k| if k < 50 { 1.0 } else { 5.0 }).collect();
        let m = running_median(&x, 10, 1);
        assert_eq!(m[30], 1.0);
        assert_eq!(m[70], 5.0);
        let m2 = running_median(&x, 10, 3);
        assert_eq!(m2[30], 1.0);
        assert_eq!(m2[70], 5.0);
    }

    #[test]
    fn sliding_min_and_short_runs() {
        let x = [5.0, 3.0, 4.0, 9.0, 1.0, 7.0, 8.0];
        assert_eq!(sliding_min(&x, 1), vec![3.0, 3.0, 3.0, 1.0, 1.0, 1.0, 7.0]);
        let mut zv = [true, false, true, true, true, false, true, true];
        drop_short_runs(&mut zv, 2);
        assert_eq!(zv, [false, false, true, true, true, false, true, true]);
    }
}
