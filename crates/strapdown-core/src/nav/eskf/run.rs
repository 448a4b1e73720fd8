//! Batch drivers: the filter over whole arrays, without and with position fixes.

use super::fixes::gated_fix;
use super::{FixGate, FixResult, FootIns, InsSample, PositionFix};
use crate::quat::Vec3;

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
    drive(ins, dt, gyr, acc, mag, zupt_sigma, |_, _| {})
}

/// The sample loop of [`run`] and [`run_with_fixes`]: `after_step(ins, k)` runs after sample
/// `k`'s step, before its output is taken.
fn drive(
    ins: &mut FootIns,
    dt: &[f64],
    gyr: &[Vec3],
    acc: &[Vec3],
    mag: Option<&[Vec3]>,
    zupt_sigma: &[f64],
    mut after_step: impl FnMut(&mut FootIns, usize),
) -> Vec<InsSample> {
    let n = gyr.len();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let m = mag.map(|m| &m[k]);
        let d = if k == 0 { 0.0 } else { dt[k] };
        let flags = ins.step(&gyr[k], &acc[k], m, d, zupt_sigma[k]);
        after_step(ins, k);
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
    let mut results = vec![FixResult::SKIPPED; fixes.len()];
    let mut next = 0;
    let mut rejects = 0usize;
    let out = drive(ins, dt, gyr, acc, mag, zupt_sigma, |ins, k| {
        while next < fixes.len() && fixes[next].index <= k {
            let f = &fixes[next];
            if f.index == k {
                results[next] = gated_fix(ins, f, gate, &mut rejects);
            }
            next += 1;
        }
    });
    (out, results)
}
