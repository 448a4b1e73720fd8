//! Unit tests of the foot-mounted ESKF against closed forms, the dense algebra and finite
//! differences.

use super::cov::{inv_small, skew};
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
        std::array::from_fn::<[f64; 3], 3, _>(|r| std::array::from_fn(|k| ins.cov[IT + r][IT + k]))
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
    let (_, open) = run_with_fixes(&mut mk(), &dt, &gyr, &acc, None, &zv, &fixes, &FixGate::OFF);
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
