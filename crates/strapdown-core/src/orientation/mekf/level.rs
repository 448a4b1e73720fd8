//! The acceleration level that scales the inclination noise: [`LevelLp`] (the squared
//! Butterworth kernel), its coefficients, and its once-per-update step.

use super::Mekf;

/// Discretised coefficients of [`LevelLp`] for one sample interval (exact for an input held
/// over the interval).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct LevelCoef {
    /// Real pole: decay and input gain.
    a: f64,
    ga: f64,
    /// Complex pole: decay·(cos, sin) and input gain (real, imaginary).
    c: f64,
    s: f64,
    gr: f64,
    gi: f64,
    /// Output scale 2/τ_l.
    out: f64,
}

impl LevelCoef {
    pub(super) fn new(tau_acc: f64, dt: f64) -> Self {
        let tl = 0.5 * tau_acc;
        let a = (-dt / tl).exp();
        // Pole p = (−1 + i)/τ_l; gain of a held input over dt is (e^{p dt} − 1)/p.
        let (c, s) = ((dt / tl).cos() * a, (dt / tl).sin() * a);
        let (ur, ui) = (c - 1.0, s);
        // 1/p = τ_l (−1 − i)/2.
        let (pr, pi) = (-0.5 * tl, -0.5 * tl);
        LevelCoef {
            a,
            ga: (1.0 - a) * tl,
            c,
            s,
            gr: ur * pr - ui * pi,
            gi: ur * pi + ui * pr,
            out: 2.0 / tl,
        }
    }
}

/// Low-pass whose impulse response is the *square* of the Butterworth's (`acc_lp`,
/// `h(s) = (2/τ) e^{−s/τ} sin(s/τ)`), normalised to unit gain:
/// `k(s) = (8/τ) e^{−2s/τ} sin²(s/τ) = (2/τ_l) e^{−s/τ_l} (1 − cos(s/τ_l))`, `τ_l = τ/2`.
/// The low-passed accelerometer is `Σ w_k a_k` with `w_k = h(t − t_k) dt`, so uncorrelated
/// accelerations enter its variance as `Σ w_k² |a_k|²`: weights `h²`, not `h`. As the sum of
/// a real and a complex first-order stage (three states) it costs a few products per sample.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct LevelLp {
    /// `∫ e^{−s/τ_l} x ds` and `∫ e^{(−1+i) s/τ_l} x ds` (real, imaginary).
    st: [f64; 3],
}

impl LevelLp {
    /// The state of an input held at `x` forever (output `x`); `tl` = τ_l, s.
    #[inline]
    pub(super) fn hold(&mut self, x: f64, tl: f64) {
        let h = 0.5 * x * tl;
        self.st = [x * tl, h, h];
    }

    #[inline]
    pub(super) fn step(&mut self, x: f64, k: &LevelCoef) -> f64 {
        let [a, br, bi] = self.st;
        self.st = [
            a * k.a + x * k.ga,
            br * k.c - bi * k.s + x * k.gr,
            br * k.s + bi * k.c + x * k.gi,
        ];
        (k.out * (self.st[0] - self.st[1])).max(0.0)
    }
}

impl Mekf {
    /// The acceleration level over the update interval `t` (s) just ended. Only the updates read
    /// it, and its kernel is smooth over seconds, so it is stepped once per update with the
    /// interval's mean `|a_nav − g·up|²`: no per-sample work beyond a sum. The weighting: the
    /// inclination measurement averages `acc_lp = Σ w_k a_k`, so uncorrelated accelerations
    /// enter its variance as `Σ w_k² |a_k|²` (weights h², see [`LevelLp`]). During the first
    /// `tau_acc` the level is the running mean of the samples (a low-pass started at 0 would
    /// report a calm start while the sensor is already being shaken).
    #[inline]
    pub(super) fn level_step(&mut self, t: f64) {
        let tau = self.params.tau_acc;
        if self.acc_time < tau {
            self.acc_level_lp.hold(self.acc_level2, 0.5 * tau);
        } else {
            let x = if self.pending_acc_dt > 0.0 {
                self.pending_dyn2dt / self.pending_acc_dt
            } else {
                self.acc_level2
            };
            // Coefficients once per distinct interval, as for the per-sample low-passes.
            if (t - self.level_coef_t).abs() > 1e-9 * t || self.level_coef_t.is_nan() {
                self.level_coef = LevelCoef::new(tau, t);
                self.level_coef_t = t;
            }
            self.acc_level2 = self.acc_level_lp.step(x, &self.level_coef);
        }
        self.pending_dyn2dt = 0.0;
        self.pending_acc_dt = 0.0;
    }
}
