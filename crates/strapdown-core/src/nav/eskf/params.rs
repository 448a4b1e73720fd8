//! The filter's settings ([`FootInsParams`]) and their defaults.

/// Filter settings (SI: m/s², rad/s, m/s, rad, s; noise densities per √s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootInsParams {
    pub g: f64,
    pub acc_noise: f64,
    pub gyr_noise: f64,
    pub acc_bias_walk: f64,
    pub gyr_bias_walk: f64,
    /// Extra velocity noise density per m/s² of specific force beyond `g` (1/√s): at heel
    /// strike a strapped IMU sees 10 g shocks whose errors (mount vibration, bandwidth,
    /// nonlinearity) scale with the shock, not the attitude; 0 = off.
    pub acc_impact_noise: f64,
    pub zaru_sigma: f64,
    pub use_zaru: bool,
    /// ZARU only while `|ω − b_g|` is below this, rad/s: a rolling stance foot turns.
    pub zaru_gate: f64,
    pub init_pos_sigma: f64,
    pub init_vel_sigma: f64,
    pub init_tilt_sigma: f64,
    pub init_yaw_sigma: f64,
    pub init_acc_bias_sigma: f64,
    pub init_gyr_bias_sigma: f64,
    /// Magnetometer heading: off when `mag_sigma` is not positive.
    pub mag_sigma: f64,
    /// Reject the magnetometer when its norm differs from the reference by more than this
    /// fraction, or its dip angle by more than `mag_dip_tol` rad.
    pub mag_norm_tol: f64,
    pub mag_dip_tol: f64,
    /// HDE: off when `hde_sigma` is not positive.
    pub hde_sigma: f64,
    /// HDE: strides whose heading is within this of a building axis are snapped, rad.
    pub hde_window: f64,
    /// HDE: the building's axes, rad (east = 0); NaN takes the first long stride's heading.
    pub hde_axis: f64,
    /// HDE: shortest stride used, m.
    pub hde_min_stride: f64,
    /// HDE: snap only strides that continue the previous stride's direction (within twice
    /// `hde_window`): a straight stretch, not a turn passing an axis.
    pub hde_straight: bool,
    /// HDE: the measurement's variance grows by `(hde_turn_gain · Δψ)²`, Δψ the turn from the
    /// previous stride: a stride that bends is weaker evidence of the corridor's direction.
    pub hde_turn_gain: f64,
    /// Level-floor aid: a stance whose height differs from the previous stance's by less than
    /// `level_window` m is pulled to it with `level_sigma` m (off when not positive). Stairs
    /// (0.15–0.2 m per stride) pass untouched.
    pub level_sigma: f64,
    pub level_window: f64,
    /// ... or by less than `level_slope` times the horizontal distance from it (a floor or a
    /// ramp; a stair's rise is about half or more of its run).
    pub level_slope: f64,
    pub heading_settle_s: f64,
    /// Where in the sample interval the specific force is rotated into the navigation frame:
    /// 0 = attitude at its start, 0.5 = midpoint, 1 = at its end (the attitude after this
    /// sample's rate). Which one fits depends on how the sensor times its accelerometer
    /// against its integrated rate (1 fits PyShoe's MicroStrain best, 0.5 x-io's NGIMU).
    pub acc_attitude: f64,
    pub max_gap_s: f64,
    pub max_unaided_s: f64,
    /// Measuring range of each gyroscope axis, rad/s (0 or NaN: not known / never reached).
    /// A sample at the rail only bounds the rate from below: each such sample adds
    /// `(gyr_clip_sigma·dt)²` of attitude variance about that sensor axis. Without it a foot
    /// swing that over-ranges the gyro leaves a tilt error of 10–40° that the filter, sure of
    /// its attitude, corrects only over seconds of stances.
    pub gyr_range: [f64; 3],
    /// 1-σ of the rate a clipped gyroscope sample misses, rad/s.
    pub gyr_clip_sigma: f64,
    /// Height of the IMU above the point on the ground the stance foot rolls about, m: the
    /// ZUPT expects the IMU to move at `ω × (0, 0, h)` (ENU), not to be still.
    pub zupt_pivot_height: f64,
}

impl Default for FootInsParams {
    fn default() -> Self {
        FootInsParams {
            g: 9.8,
            acc_noise: 0.5,
            gyr_noise: 0.5_f64.to_radians(),
            acc_bias_walk: 1e-3,
            gyr_bias_walk: 1e-5,
            acc_impact_noise: 0.0,
            zaru_sigma: 0.005,
            use_zaru: true,
            zaru_gate: 0.02,
            init_pos_sigma: 1e-3,
            init_vel_sigma: 1e-2,
            init_tilt_sigma: 1.0_f64.to_radians(),
            init_yaw_sigma: 0.1_f64.to_radians(),
            init_acc_bias_sigma: 0.05,
            init_gyr_bias_sigma: 0.2_f64.to_radians(),
            mag_sigma: 0.0,
            mag_norm_tol: 0.05,
            mag_dip_tol: 3.0_f64.to_radians(),
            hde_sigma: 0.0,
            hde_window: 10.0_f64.to_radians(),
            hde_axis: f64::NAN,
            hde_min_stride: 0.4,
            hde_straight: true,
            hde_turn_gain: 0.0,
            level_sigma: 0.0,
            level_window: 0.05,
            level_slope: 0.1,
            heading_settle_s: 0.05,
            acc_attitude: 0.5,
            max_gap_s: 0.1,
            max_unaided_s: 5.0,
            gyr_range: [0.0; 3],
            gyr_clip_sigma: 0.0,
            zupt_pivot_height: 0.0,
        }
    }
}
