"""Navigation settings: the modes, the zero-velocity detector's, the foot INS's and the
strapdown pipeline's settings dataclasses, and the warning the navigation raises.

Separate from the code that uses them so that the command line, the docs' tables and other
modules can read the fields and defaults without the implementation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MODES = ("foot", "strapdown", "handheld")


G0 = 9.80665


def _check_ranges(obj: Any, positive: tuple[str, ...], non_negative: tuple[str, ...],
                  optional_positive: tuple[str, ...] = ()) -> None:
    """ValueError naming the settings class and field for a number out of its range (a
    negative noise or a zero ratio ran silently, or failed deep inside with a bare
    ZeroDivisionError)."""
    from ..orientation.settings import _check_num

    owner = type(obj).__name__
    for name in positive:
        _check_num(owner, name, getattr(obj, name), positive=True)
    for name in non_negative:
        _check_num(owner, name, getattr(obj, name), positive=False)
    for name in optional_positive:
        if getattr(obj, name) is not None:
            _check_num(owner, name, getattr(obj, name), positive=True)


class NavigationWarning(UserWarning):
    """The input forced a repair or a guess; the trajectory's flags say where."""


@dataclass
class DetectorSettings:
    """Zero-velocity detector. ``method``: ``"adaptive"`` (default) or ``"shoe"``.

    SHOE statistic over ``window_s`` s with noise scales ``sigma_a`` m/s² and ``sigma_w`` rad/s
    (Skog et al. 2010; PyShoe's values); SHOE declares zero velocity below ``gamma_lo``. The
    adaptive detector also accepts samples within ``ratio`` of the statistic's lowest value in
    ±``floor_window_s`` s (the stance floor of this gait cycle; steadied by a running median
    over ±``floor_median_s`` s) and below ``gamma_hi``, where that window holds a gait cycle
    (peak ≥ ``ratio``² × floor). Runs shorter than ``min_run_s`` s are dropped, then every run
    loses ``trim_s`` s at each end (heel strike and heel-off still move the foot: a ZUPT there
    pulls the stride short; 10 ms lowers PyShoe's ARMSE by 0.003 m). Missed-stance recovery
    (adaptive; ``recover_gap`` 0 = off): runs closer than ``min_swing_s`` s are one foot-down
    event; an interval between events longer than ``recover_gap`` × the local stride period
    (median of the neighbouring intervals) is searched, near each expected stance time, for a
    dip of the statistic that reaches this gait's stance level and rises to a swing on both
    sides (``strapdown_core::nav::detector``). Extra-stance removal (adaptive; ``extra_gap``
    0 = off): an event that is less still than both neighbours, has a swing on both sides and
    splits what is, end of the previous event to start of the next, less than ``extra_gap``
    local swings is a mid-swing dip and is dropped (:func:`_drop_extra_stances`). ``rest_s``
    (adaptive; 0 = off, the default): foot-down events longer than this, s, are rests and a
    second pass leaves each out of the floor of the gait arriving at it (keeps the last
    stance before a rest whole; measured in docs/navigation.md, not adopted). ``g`` m/s²:
    None uses the recording's rest.
    """

    method: str = "adaptive"
    window_s: float = 0.025
    sigma_a: float = 0.01
    sigma_w: float = math.radians(0.1)
    g: float | None = None
    gamma_lo: float = 3.0e3
    gamma_hi: float = 1.0e7
    ratio: float = 10.0
    floor_window_s: float = 0.75
    floor_median_s: float = 3.0
    min_run_s: float = 0.03
    trim_s: float = 0.01
    recover_gap: float = 1.6
    min_swing_s: float = 0.2
    rest_s: float = 0.0
    extra_gap: float = 1.25

    def __post_init__(self) -> None:
        _check_ranges(self, ("window_s", "sigma_a", "sigma_w", "gamma_lo", "gamma_hi", "ratio",
                             "floor_window_s", "floor_median_s"),
                      ("min_run_s", "trim_s", "recover_gap", "min_swing_s", "rest_s",
                       "extra_gap"), ("g",))

    def core_params(self, g: float) -> dict[str, float]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name not in ("method", "trim_s", "extra_gap")}
        d["g"] = g if self.g is None else self.g
        return d


@dataclass
class FootSettings:
    """The foot INS (SI units; noise densities per √s, biases' random walks per √s).

    ``acc_noise`` m/s²/√s and ``gyr_noise`` rad/s/√s drive velocity and attitude;
    ``acc_impact_noise`` (1/√s) adds that much velocity noise density per m/s² of specific
    force beyond g (heel-strike shocks of 5–14 g: their errors scale with the shock, and
    without it the stance's ZUPT explains them as attitude error); bias walks
    ``acc_bias_walk``, ``gyr_bias_walk``; ``zupt_sigma`` m/s and ``zaru_sigma`` rad/s the
    update noises (``zupt_soft``: see :func:`_zupt_sigma`; ZARU only while the rate is below
    ``zaru_gate`` rad/s, because a stance foot rolls from heel to toe); ``zupt_pivot_height``
    m: the stance foot rolls about a point on the ground this far below the IMU, so the ZUPT
    expects the IMU to move at ``ω × (0, 0, h)`` (ENU) rather than be still (0 = a plain
    ZUPT); ``init_*_sigma`` the initial 1-σ (m, m/s, rad, m/s², rad/s).
    ``use_mag``: magnetometer heading once per stance with ``mag_sigma`` rad, rejected when
    the field's norm deviates by more than ``mag_norm_tol`` (fraction) or its dip by more than
    ``mag_dip_tol`` rad from the initial rest. ``hde``: heuristic drift elimination — a
    stride (≥ ``hde_min_stride`` m) within ``hde_window`` rad of a building axis
    (``hde_axis`` rad from east; None takes the first long stride) is a heading measurement
    with variance ``hde_sigma² + (hde_turn_gain · Δψ)²`` (Δψ rad: its turn from the previous
    stride) and, with ``hde_straight``, only when it continues the previous stride's direction
    (a straight stretch: a turn passing an axis is not used). A stride that bends says less
    about the corridor: with a fixed 2° every stride near the window's edge pulled the heading
    as hard as a straight one and the result swung with the window. HDE runs only on
    a rectilinear walk: a first pass without it finds the straight strides
    (:func:`rectilinear_strides`); with fewer than ``hde_min_strides`` of them, or their
    headings not clustered on four directions 90° apart (resultant length of 4ψ below
    ``hde_min_cluster``), the first pass is returned as it is. ``meta["hde"]`` says which.
    ``level_sigma`` m (0 = off), ``level_window`` m, ``level_slope``: the vertical channel's
    level-floor aid — a stance within ``level_window`` of the previous stance's height, or
    within ``level_slope`` × the horizontal distance from it (a floor or a ramp: fast strides
    drift by tenths of a metre in height), is pulled to it; larger changes (stairs rise about
    half their run or more) are kept as measured.
    ``acc_attitude``: where in each sample interval the specific force is rotated into ENU
    (0 start, 0.5 midpoint, 1 end); it depends on how the sensor times its accelerometer
    against its rate (1 fits PyShoe's MicroStrain best, 0.5 x-io's NGIMU: the default).
    ``zero_velocity``: (N,) bool flags to use instead of the detector's (e.g. a dataset's own
    labels, to compare filters on the same stances).
    ``smooth``: offline — the position corrections that a stance's updates make are spread
    back over the swing before it, growing linearly from its start (see
    :func:`smooth_swings`); ``pos`` is then the smoothed path and ``meta["pos_causal"]`` the
    filter's own; ``vel`` stays the filter's.
    ``init_rest_s``: longest initial rest used to initialise (its first half is used: its
    end blends into the first step). ``gyr_bias``: ``"rest"`` starts the gyroscope bias at the
    median rate over that rest (seed eq 3.25), ``"zero"`` at 0 (a factory-calibrated sensor).
    ``g``: None measures it at the initial rest (absorbs the accelerometer's scale error),
    else m/s².
    ``gyr_clip_sigma``: rad/s, or None (off): find where the gyroscope reaches its measuring
    range (:func:`gyro_ranges`) and widen the attitude there by ``gyr_clip_sigma · dt`` per
    clipped sample about that axis (a clipped rate only bounds the true one).
    ``lever_arm_m``: None (the IMU itself), or (3,) m in the sensor frame from the IMU to a
    point fixed on the foot (e.g. the footprint point a reference marks on the floor):
    ``pos`` and ``vel`` are then that point's, ``p + R(q) r`` and ``v + R(q) (ω × r)``
    (:func:`point_on_body`); ``meta["pos_imu"]`` keeps the IMU's. The filter itself always
    runs at the IMU. On a straight stride the foot's attitude is the same at both ends and
    the offset cancels; through a turn it does not (foot_gx5: docs/navigation.md).
    ``fixes``: external position fixes (T265, SLAM, surveyed waypoints) fused as position
    updates — a TUM file path, a :class:`~strapdown.trajectory.Trajectory`, a
    :class:`~strapdown.Checkpoints`-like object (``.t``, ``.pos``) or ``(t (M,) s, pos (M, 3)
    m)``; ``pos`` (M, 2) m updates the horizontal position only. ``fix_sigma_m``: their 1-σ,
    m (a number, or (M,) one per fix). ``fix_time_offset_s``: s added to the fixes' times to
    put them on the recording's clock. Each fix is applied at the IMU sample nearest its time,
    right after that sample's step (no interpolation: at 100–400 Hz the nearest sample is
    within 5 ms); fixes outside the recording's time range or with NaN are skipped with a
    warning. The fixes keep their own frame: the first usable fix defines the origin (it maps
    to the INS's own position at that time and is not an update), and the yaw between the
    frames is ``fix_frame_yaw_rad`` (rad, fix frame → navigation frame) or, when None, the
    least-squares 2-D rotation of the fixes' displacements from the first fix onto the
    unaided INS's, over the fixes up to the first one at least ``fix_yaw_baseline_m`` m from
    the first (early, before the INS heading drifts; with none that far, all fixes and a
    warning). ``fix_stance_window_s`` s (0 = off): a fix that marks where the foot stood (a
    footprint waypoint) is moved to the nearest zero-velocity sample within this many seconds
    of its time, if any (foot_gx5's footprints are stamped up to 0.25 s after the stance
    ends). ``fix_lever_arm_m``: the point the fixes measure, (3,) m in the sensor frame from
    the IMU — each fix is then ``p + R(q) l`` (its Jacobian has the attitude block
    ``−[R l]×``, so a fix also corrects the attitude); ``"lever_arm_m"`` (the default) the
    same point as ``lever_arm_m`` (the IMU when that is None); None the IMU. With ``smooth``,
    each fix's position correction is spread back linearly over the
    interval since the previous fix (offline; the filter's own path stays in
    ``meta["pos_causal"]``). ``fix_gate_prob``: the innovation gate — a fix whose normalised
    innovation squared ``νᵀ S⁻¹ ν`` (``S = H P Hᵀ + R`` over its 2 or 3 axes) exceeds the
    chi-square quantile of this probability for its dimension (0.999: 13.8 for 2-D, 16.3 for
    3-D) is rejected, not applied (a UWB multipath jump, a mislabelled waypoint); None or 1.0
    = no gate. ``fix_gate_max_rejects``: after that many rejections in a row the next fix is
    applied whatever its NIS — an INS that drifted beyond its own covariance (a long stretch
    without fixes) would otherwise refuse every later, correct fix forever. ``meta["fixes"]``
    holds the frame, the innovations, the corrections, per fix ``nis``, ``rejected`` and
    ``forced`` (applied by that rule), and what was skipped; a warning names the rejected and
    forced fixes' times; :func:`fix_frame_positions` maps a trajectory into the fixes' frame.
    """

    detector: DetectorSettings = field(default_factory=DetectorSettings)
    g: float | None = None
    acc_noise: float = 0.2
    gyr_noise: float = math.radians(0.5)
    acc_bias_walk: float = 1e-3
    gyr_bias_walk: float = 1e-5
    acc_impact_noise: float = 0.01
    zupt_sigma: float = 0.02
    zupt_pivot_height: float = 0.05
    zaru_sigma: float = 0.01
    use_zaru: bool = True
    zaru_gate: float = 0.02
    zupt_soft: float = 0.0
    init_pos_sigma: float = 1e-5
    init_vel_sigma: float = 1e-5
    init_tilt_sigma: float = math.radians(0.1)
    init_yaw_sigma: float = math.radians(0.1)
    init_acc_bias_sigma: float = 0.05
    init_gyr_bias_sigma: float = math.radians(0.05)
    use_mag: bool = False
    mag_sigma: float = math.radians(5.0)
    mag_norm_tol: float = 0.05
    mag_dip_tol: float = math.radians(3.0)
    hde: bool = True
    hde_sigma: float = math.radians(3.0)
    hde_window: float = math.radians(10.0)
    hde_axis: float | None = None
    hde_min_stride: float = 0.4
    hde_straight: bool = True
    hde_turn_gain: float = 2.0
    hde_min_strides: int = 10
    hde_min_cluster: float = 0.8
    level_sigma: float = 0.01
    level_window: float = 0.05
    level_slope: float = 0.1
    heading_settle_s: float = 0.05
    acc_attitude: float = 0.5
    max_gap_s: float = 0.1
    max_unaided_s: float = 5.0
    init_rest_s: float = 1.0
    gyr_bias: str = "zero"
    zero_velocity: np.ndarray | None = None
    smooth: bool = True
    gyr_clip_sigma: float | None = 3.0
    lever_arm_m: tuple[float, float, float] | None = None
    fixes: Any = None
    fix_sigma_m: Any = 0.05
    fix_time_offset_s: float = 0.0
    fix_frame_yaw_rad: float | None = None
    fix_yaw_baseline_m: float = 2.0
    fix_stance_window_s: float = 0.0
    fix_lever_arm_m: Any = "lever_arm_m"
    fix_gate_prob: float | None = 0.999
    fix_gate_max_rejects: int = 3

    def __post_init__(self) -> None:
        if not isinstance(self.detector, DetectorSettings):
            raise TypeError(f"FootSettings.detector must be a DetectorSettings, got "
                            f"{type(self.detector).__name__}")
        _check_ranges(self, ("acc_noise", "gyr_noise", "zupt_sigma", "zaru_sigma",
                             "init_pos_sigma", "init_vel_sigma", "init_tilt_sigma",
                             "init_yaw_sigma", "init_acc_bias_sigma", "init_gyr_bias_sigma",
                             "max_gap_s", "max_unaided_s", "init_rest_s"),
                      ("acc_bias_walk", "gyr_bias_walk", "acc_impact_noise", "zaru_gate",
                       "zupt_soft", "mag_sigma", "mag_norm_tol", "mag_dip_tol", "hde_sigma",
                       "hde_window", "hde_min_stride", "hde_turn_gain", "level_sigma",
                       "level_window", "level_slope", "heading_settle_s", "fix_yaw_baseline_m",
                       "fix_stance_window_s"), ("g",))
        if not 0.0 <= self.acc_attitude <= 1.0:
            raise ValueError(f"FootSettings.acc_attitude must be within 0..1 (where in the "
                             f"sample interval the specific force is rotated), got "
                             f"{self.acc_attitude!r}")

    def core_params(self, g: float, has_mag: bool) -> dict[str, float]:
        skip = {"detector", "g", "use_mag", "hde", "init_rest_s", "gyr_bias", "zupt_sigma",
                "zero_velocity", "smooth", "gyr_clip_sigma", "lever_arm_m",
                "zupt_soft", "hde_min_strides", "hde_min_cluster", "fixes", "fix_sigma_m",
                "fix_time_offset_s", "fix_frame_yaw_rad", "fix_yaw_baseline_m",
                "fix_stance_window_s", "fix_lever_arm_m", "fix_gate_prob",
                "fix_gate_max_rejects"}
        d: dict[str, float] = {f.name: float(getattr(self, f.name) if getattr(self, f.name)
                                             is not None else math.nan)
                               for f in dataclasses.fields(self) if f.name not in skip}
        d["g"] = g
        d["use_zaru"] = float(self.use_zaru)
        d["hde_straight"] = float(self.hde_straight)
        if not (self.use_mag and has_mag):
            d["mag_sigma"] = 0.0
        if not self.hde:
            d["hde_sigma"] = 0.0
        for ax in "xyz":
            d[f"gyr_range_{ax}"] = 0.0
        d["gyr_clip_sigma"] = float(self.gyr_clip_sigma or 0.0)
        return d


@dataclass
class StrapdownSettings:
    """The report's pipeline: orientation ``method`` (None: the best available, "mekf" if
    present, else "madgwick"), ``use_mag`` (9-D orientation when the recording has a
    magnetometer), ``remove_centripetal`` (eq 3.2), ``g`` m/s² (None: measured at the first
    0.5 s, assumed still), extra ``orientation_settings`` for the filter; ``quat_wxyz`` (N, 4)
    uses a given orientation instead (e.g. a reference, to see the integration's own error).

    The report subtracts ``ω × v`` (eq 3.2) from the specific force before integrating in the
    navigation frame. In that frame the term does not belong in the equations of motion (it
    arises only when velocity is integrated in the rotating sensor frame), so with a perfect
    orientation ``remove_centripetal=False`` is the exact integrator and ``True`` adds an
    error whenever the sensor turns while moving; the default keeps the report's method."""

    method: str | None = None
    quat_wxyz: np.ndarray | None = None
    use_mag: bool = True
    remove_centripetal: bool = True
    g: float | None = None
    orientation_settings: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        # g NaN made every position NaN without a word
        _check_ranges(self, (), (), ("g",))
