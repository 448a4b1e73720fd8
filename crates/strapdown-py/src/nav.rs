//! Navigation kernels: the report's strapdown integration, zero-velocity detectors and the
//! foot-mounted error-state INS. Settings arrive as a dict built by `strapdown.navigation`
//! from its dataclasses; every key is required and unknown keys are refused.

use crate::arrays::{opt_rows_view, positive, rows_view, slice1, to_py1, to_py1_by, to_py2_by};
use crate::module::add_functions;
use crate::params::read;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strapdown_core::nav::{self, eskf, DetectorParams, FootIns, FootInsParams};

fn det_params(d: &Bound<'_, PyDict>) -> PyResult<DetectorParams> {
    read("detector", d, |p| DetectorParams {
        window_s: p.number("window_s"),
        sigma_a: p.number("sigma_a"),
        sigma_w: p.number("sigma_w"),
        g: p.number("g"),
        gamma_lo: p.number("gamma_lo"),
        gamma_hi: p.number("gamma_hi"),
        ratio: p.number("ratio"),
        floor_window_s: p.number("floor_window_s"),
        floor_median_s: p.number("floor_median_s"),
        min_run_s: p.number("min_run_s"),
        recover_gap: p.number("recover_gap"),
        min_swing_s: p.number("min_swing_s"),
        rest_s: p.number("rest_s"),
    })
}

pub(crate) fn ins_params(d: &Bound<'_, PyDict>) -> PyResult<FootInsParams> {
    read("foot INS", d, |p| FootInsParams {
        g: p.number("g"),
        acc_noise: p.number("acc_noise"),
        gyr_noise: p.number("gyr_noise"),
        acc_bias_walk: p.number("acc_bias_walk"),
        gyr_bias_walk: p.number("gyr_bias_walk"),
        zaru_sigma: p.number("zaru_sigma"),
        use_zaru: p.flag("use_zaru"),
        zaru_gate: p.number("zaru_gate"),
        init_pos_sigma: p.number("init_pos_sigma"),
        init_vel_sigma: p.number("init_vel_sigma"),
        init_tilt_sigma: p.number("init_tilt_sigma"),
        init_yaw_sigma: p.number("init_yaw_sigma"),
        init_acc_bias_sigma: p.number("init_acc_bias_sigma"),
        init_gyr_bias_sigma: p.number("init_gyr_bias_sigma"),
        mag_sigma: p.number("mag_sigma"),
        mag_norm_tol: p.number("mag_norm_tol"),
        mag_dip_tol: p.number("mag_dip_tol"),
        hde_sigma: p.number("hde_sigma"),
        hde_window: p.number("hde_window"),
        hde_axis: p.number_or_nan("hde_axis"),
        hde_min_stride: p.number("hde_min_stride"),
        level_sigma: p.number("level_sigma"),
        level_window: p.number("level_window"),
        level_slope: p.number("level_slope"),
        heading_settle_s: p.number("heading_settle_s"),
        acc_attitude: p.number("acc_attitude"),
        max_gap_s: p.number("max_gap_s"),
        max_unaided_s: p.number("max_unaided_s"),
        acc_impact_noise: p.number("acc_impact_noise"),
        hde_straight: p.flag("hde_straight"),
        gyr_range: [
            p.number("gyr_range_x"),
            p.number("gyr_range_y"),
            p.number("gyr_range_z"),
        ],
        gyr_clip_sigma: p.number("gyr_clip_sigma"),
        zupt_pivot_height: p.number("zupt_pivot_height"),
        hde_turn_gain: p.number("hde_turn_gain"),
    })
}

fn check_len(name: &str, n: usize, want: usize) -> PyResult<()> {
    if n != want {
        return Err(PyValueError::new_err(format!(
            "{name} has {n} rows, expected {want}"
        )));
    }
    Ok(())
}

type Arr2<'py> = Bound<'py, PyArray2<f64>>;

/// Seed eq 3.1–3.5: returns (pos, vel, acc_lin), each (N, 3).
#[pyfunction]
#[pyo3(signature = (dt, gyr, acc, quat, g, remove_centripetal=true))]
fn strapdown_integrate<'py>(
    py: Python<'py>,
    dt: PyReadonlyArray1<'_, f64>,
    gyr: PyReadonlyArray2<'_, f64>,
    acc: PyReadonlyArray2<'_, f64>,
    quat: PyReadonlyArray2<'_, f64>,
    g: f64,
    remove_centripetal: bool,
) -> PyResult<(Arr2<'py>, Arr2<'py>, Arr2<'py>)> {
    let dt = slice1(&dt);
    let gyr = rows_view::<3>("gyr", &gyr)?;
    let acc = rows_view::<3>("acc", &acc)?;
    let quat = rows_view::<4>("quat", &quat)?;
    let n = dt.len();
    check_len("gyr", gyr.len(), n)?;
    check_len("acc", acc.len(), n)?;
    check_len("quat", quat.len(), n)?;
    let out = py.detach(|| nav::strapdown_integrate(&dt, &gyr, &acc, &quat, g, remove_centripetal));
    Ok((
        to_py2_by(py, &out, |s| s.pos),
        to_py2_by(py, &out, |s| s.vel),
        to_py2_by(py, &out, |s| s.acc_lin),
    ))
}

/// SHOE statistic (N,) for samples at median period `dt` s.
#[pyfunction]
fn shoe_statistic<'py>(
    py: Python<'py>,
    acc: PyReadonlyArray2<'_, f64>,
    gyr: PyReadonlyArray2<'_, f64>,
    dt: f64,
    params: &Bound<'_, PyDict>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = det_params(params)?;
    let acc = rows_view::<3>("acc", &acc)?;
    let gyr = rows_view::<3>("gyr", &gyr)?;
    check_len("gyr", gyr.len(), acc.len())?;
    positive("dt (s)", dt)?;
    Ok(to_py1(
        py,
        py.detach(|| nav::shoe_statistic(&acc, &gyr, dt, &p)),
    ))
}

/// Zero-velocity flags (N,) from the SHOE statistic: `adaptive` picks the adaptive detector.
#[pyfunction]
fn zv_detect<'py>(
    py: Python<'py>,
    stat: PyReadonlyArray1<'_, f64>,
    dt: f64,
    params: &Bound<'_, PyDict>,
    adaptive: bool,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let p = det_params(params)?;
    let stat = slice1(&stat);
    let zv = if adaptive {
        nav::adaptive_zv(&stat, dt, &p)
    } else {
        nav::detector::shoe_zv(&stat, dt, &p)
    };
    Ok(to_py1(py, zv))
}

/// Position fixes for the INS: `index` (M,) samples, non-decreasing, each within the
/// recording; `pos` (M, 3) m in the navigation frame; `sigma` (M,) 1-σ m, > 0.
fn position_fixes(
    n: usize,
    index: &PyReadonlyArray1<'_, i64>,
    pos: &PyReadonlyArray2<'_, f64>,
    sigma: &PyReadonlyArray1<'_, f64>,
    dims: usize,
    lever: [f64; 3],
) -> PyResult<Vec<eskf::PositionFix>> {
    let index = index.as_array();
    let pos = rows_view::<3>("fix_pos", pos)?;
    let sigma = slice1(sigma);
    check_len("fix_pos", pos.len(), index.len())?;
    check_len("fix_sigma", sigma.len(), index.len())?;
    let mut prev = 0usize;
    let mut out = Vec::with_capacity(index.len());
    for (j, (&k, (p, &s))) in index.iter().zip(pos.iter().zip(sigma.iter())).enumerate() {
        let k = usize::try_from(k).ok().filter(|&k| k < n).ok_or_else(|| {
            PyValueError::new_err(format!(
                "fix {j}: sample index {k} is outside the recording's 0..{n}"
            ))
        })?;
        if k < prev {
            return Err(PyValueError::new_err(format!(
                "fix {j}: sample index {k} is before the previous fix's {prev}: fixes must be \
                 in time order"
            )));
        }
        if !(s.is_finite() && s > 0.0) {
            return Err(PyValueError::new_err(format!(
                "fix {j}: sigma {s} m must be finite and > 0"
            )));
        }
        prev = k;
        out.push(eskf::PositionFix {
            index: k,
            pos: *p,
            sigma: s,
            dims,
            lever,
        });
    }
    Ok(out)
}

/// The foot INS over whole arrays; `zupt_sigma` (N,) m/s per sample, NaN where no
/// zero-velocity update. Returns a dict of arrays: pos, vel, quat, acc_bias, gyr_bias,
/// pos_std (N, 3/4), yaw_std (N,), flags (N,) uint8. With `fix_index` (M,) int, `fix_pos`
/// (M, 3) m and `fix_sigma` (M,) m, each fix is a position update (the first `fix_dims` axes:
/// 2 = horizontal, 3 = all) after the step of its sample, and the dict also holds
/// fix_innovation and fix_innovation_var (M, 3), NaN where not observed or not applied, and
/// fix_correction (M, 3), the position change each fix made, m. `fix_lever` (3,) m, sensor
/// frame: the fixes measure the point `p + R(q) fix_lever` (default: the IMU). `fix_gate`:
/// a fix whose normalised innovation squared exceeds it is not applied (None: no gate), unless
/// the `fix_gate_max_rejects` fixes before it were all rejected; the dict then also holds
/// fix_nis (M,), fix_rejected and fix_forced (M,) bool (forced: applied by that rule).
#[pyfunction]
#[pyo3(signature = (dt, gyr, acc, mag, zupt_sigma, q0, gyr_bias0, mag_ref, params,
                    fix_index=None, fix_pos=None, fix_sigma=None, fix_dims=3,
                    fix_lever=None, fix_gate=None, fix_gate_max_rejects=3))]
#[allow(clippy::too_many_arguments)]
fn foot_ins<'py>(
    py: Python<'py>,
    dt: PyReadonlyArray1<'_, f64>,
    gyr: PyReadonlyArray2<'_, f64>,
    acc: PyReadonlyArray2<'_, f64>,
    mag: Option<PyReadonlyArray2<'_, f64>>,
    zupt_sigma: PyReadonlyArray1<'_, f64>,
    q0: [f64; 4],
    gyr_bias0: [f64; 3],
    mag_ref: Option<[f64; 3]>,
    params: &Bound<'_, PyDict>,
    fix_index: Option<PyReadonlyArray1<'_, i64>>,
    fix_pos: Option<PyReadonlyArray2<'_, f64>>,
    fix_sigma: Option<PyReadonlyArray1<'_, f64>>,
    fix_dims: usize,
    fix_lever: Option<[f64; 3]>,
    fix_gate: Option<f64>,
    fix_gate_max_rejects: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p = ins_params(params)?;
    let dt = slice1(&dt);
    let gyr = rows_view::<3>("gyr", &gyr)?;
    let acc = rows_view::<3>("acc", &acc)?;
    let mag = opt_rows_view::<3>("mag", &mag)?;
    let zv = slice1(&zupt_sigma);
    let n = dt.len();
    check_len("gyr", gyr.len(), n)?;
    check_len("acc", acc.len(), n)?;
    check_len("zupt_sigma", zv.len(), n)?;
    if let Some(m) = &mag {
        check_len("mag", m.len(), n)?;
    }
    if !(2..=3).contains(&fix_dims) {
        return Err(PyValueError::new_err(format!(
            "fix_dims must be 2 (horizontal) or 3, got {fix_dims}"
        )));
    }
    let lever = fix_lever.unwrap_or([0.0; 3]);
    if !lever.iter().all(|x| x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "fix_lever {lever:?}: expected 3 finite numbers (m, sensor frame, from the IMU to \
             the point the fixes measure)"
        )));
    }
    let gate = match fix_gate {
        None => eskf::FixGate::OFF,
        Some(g) if g > 0.0 => eskf::FixGate {
            threshold: g,
            max_rejects: fix_gate_max_rejects,
        },
        Some(g) => {
            return Err(PyValueError::new_err(format!(
                "fix_gate {g}: expected a chi-square threshold > 0 (inf: no gate) or None"
            )))
        }
    };
    let fixes = match (&fix_index, &fix_pos, &fix_sigma) {
        (None, None, None) => None,
        (Some(i), Some(p), Some(s)) => Some(position_fixes(n, i, p, s, fix_dims, lever)?),
        _ => {
            return Err(PyValueError::new_err(
                "fix_index, fix_pos and fix_sigma go together: give all three or none",
            ))
        }
    };
    let (out, fix_out) = py.detach(|| {
        let mut ins = FootIns::new(p, [0.0; 3], q0);
        ins.set_gyr_bias(gyr_bias0);
        if let Some(m) = mag_ref {
            ins.set_mag_reference(&m);
        }
        let mag = mag.as_deref();
        match &fixes {
            // The plain loop when there are no fixes: the kernel's speed and output unchanged.
            None => (eskf::run(&mut ins, &dt, &gyr, &acc, mag, &zv), None),
            Some(f) => {
                let (o, r) = eskf::run_with_fixes(&mut ins, &dt, &gyr, &acc, mag, &zv, f, &gate);
                (o, Some(r))
            }
        }
    });
    let d = PyDict::new(py);
    if let Some(r) = &fix_out {
        d.set_item("fix_innovation", to_py2_by(py, r, |x| x.innovation))?;
        d.set_item("fix_innovation_var", to_py2_by(py, r, |x| x.innovation_var))?;
        d.set_item("fix_correction", to_py2_by(py, r, |x| x.correction))?;
        d.set_item("fix_nis", to_py1_by(py, r, |x| x.nis))?;
        d.set_item("fix_rejected", to_py1_by(py, r, |x| x.rejected))?;
        d.set_item("fix_forced", to_py1_by(py, r, |x| x.forced))?;
    }
    d.set_item("pos", to_py2_by(py, &out, |s| s.pos))?;
    d.set_item("vel", to_py2_by(py, &out, |s| s.vel))?;
    d.set_item("quat", to_py2_by(py, &out, |s| s.quat))?;
    d.set_item("acc_bias", to_py2_by(py, &out, |s| s.acc_bias))?;
    d.set_item("gyr_bias", to_py2_by(py, &out, |s| s.gyr_bias))?;
    d.set_item("pos_std", to_py2_by(py, &out, |s| s.pos_std))?;
    d.set_item("yaw_std", to_py1_by(py, &out, |s| s.yaw_std))?;
    d.set_item("flags", to_py1_by(py, &out, |s| s.flags))?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m, strapdown_integrate, shoe_statistic, zv_detect, foot_ins);
    m.add("INS_FLAG_HELD", nav::FLAG_HELD)?;
    m.add("INS_FLAG_GAP", nav::FLAG_GAP)?;
    m.add("INS_FLAG_NO_ZUPT", nav::FLAG_NO_ZUPT)?;
    Ok(())
}
