"""Settings of the Kalman + complementary hybrid (``method="hybrid"``): its gains, rest detector,
magnetic-disturbance gate and gyroscope-bias Kalman filter, with their documented defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from .settings import Init, _Settings


@dataclass(frozen=True)
class HybridSettings(_Settings):
    """Kalman + complementary hybrid (``method="hybrid"``, docs/orientation_filter.md).

    A quaternion complementary filter that aims its inclination correction at the accelerometer
    low-passed in the navigation frame (a translation's acceleration averages out there, gravity
    stays), with Valenti, Dryanovski & Xiao's (2015) adaptive gain on that low-pass, a magnetic
    disturbance gate (field norm and dip against a slowly tracked reference), and a gyroscope
    bias estimated by a 3-state Kalman filter on the filter's own corrections (each correction,
    divided by ``dt``, observes the residual bias along the navigation axes it acts on:
    east/north from the accelerometer, up from an accepted magnetometer sample) and, at rest,
    on the low-passed gyroscope itself. The rest detector and the gate are VQF's (Laidig & Seel
    2023), with its thresholds.

    Attributes:
        tau_acc_s: inclination time constant, s: each sample rotates the fraction
            ``f·dt / (tau_acc_s + dt)`` towards the low-passed accelerometer's inclination. 5.0.
        tau_mag_s: heading time constant of the magnetometer correction, s. 10.0.
        acc_dev_low_ms2: deviation ``|‖a_lp‖ − g|`` of the low-passed accelerometer, m/s², up to
            which the full gain is used (``f = 1``); Valenti's 0.1 g. 0.981.
        acc_dev_high_ms2: deviation, m/s², at which ``f`` has fallen linearly to 0 (no
            inclination correction, no bias update from it); Valenti's 0.2 g. 1.962.
        gravity_ms2: the ``g`` of the deviation, m/s². 9.81.
        acc_lp_tau_s: time constant of the first-order low-pass of the accelerometer in the
            estimate's navigation frame, s; 0 uses each sample as it is. 3.0 (VQF's).
        residual_noise_dps_rthz: density of the correction-rate residual, °/s/√Hz, the Kalman
            filter's measurement noise (variance ``σ²/(f² dt)``). With ``bias_rw_dps_rts`` it sets
            the bias time constant ``σ / σ_rw`` (30 s by default). 0.15.
        mag_residual_noise_dps_rthz: the same for the heading correction (up axis), °/s/√Hz:
            an indoor field's heading error of ~6° correlated over ~9 s (mekf's figures) seen
            through ``tau_mag_s`` = 10 s is 6·√9/10 ≈ 1.8, twelve times the inclination's. 1.8.
        bias_rw_dps_rts: gyroscope-bias random walk, °/s/√s (process noise). 0.005.
        bias_init_dps: initial bias 1σ, °/s; 0 disables bias estimation (corrections and rest
            alike). 0.5.
        bias_clip_dps: largest believed bias per axis, °/s. 2.0.
        bias_gate_sigma: innovation gate of the correction-rate bias updates in standard
            deviations of the predicted residual: a larger correction (a wrong start, an
            acceleration the gain let through) is treated as attitude error, not bias; 0
            disables the gate. 3.0.
        rest_tau_s: time constant of the rest detector's gyroscope and accelerometer
            low-passes, s. 0.5.
        rest_min_s: rest is declared once both have stayed within their thresholds this long,
            s. 1.5.
        rest_gyr_dps: rest threshold on the gyroscope's deviation from its low-pass, °/s (the
            low-passed rate must also be within ``bias_clip_dps``). 2.0.
        rest_acc_ms2: rest threshold on the accelerometer's deviation from its low-pass,
            m/s². 0.5.
        rest_bias_noise_dps: 1σ of the low-passed gyroscope as a bias observation over
            ``rest_tau_s``, °/s; 0 disables the rest updates. 0.03.
        mag_ref_tau_s: time constant with which the reference field (norm, dip) follows
            accepted samples, s. 20.0.
        mag_norm_rel: disturbance threshold on the field norm, relative to the reference; 0
            disables the gate (every sample is used). 0.1.
        mag_dip_deg: disturbance threshold on the dip angle, °. 10.0.
        mag_new_s: a rejected field that stays steady (within the thresholds of itself) for this
            long of turning faster than ``mag_new_min_gyr_dps`` becomes the reference (a field
            constant under rotation is homogeneous), s. 20.0.
        mag_new_min_gyr_dps: see ``mag_new_s``, °/s. 20.0.
        mag_max_reject_s: after this long of continuous rejection, s, the magnetometer is used
            again with the heading time constant ``tau_mag_s · mag_reject_factor``. 60.0.
        mag_reject_factor: see ``mag_max_reject_s`` (≥ 1). 2.0.
        init: ``"acc_mag"`` (default), ``"identity"`` or a quaternion ``(w, x, y, z)``.
    """

    tau_acc_s: float = 5.0
    tau_mag_s: float = 10.0
    acc_dev_low_ms2: float = 0.981
    acc_dev_high_ms2: float = 1.962
    gravity_ms2: float = 9.81
    acc_lp_tau_s: float = 3.0
    residual_noise_dps_rthz: float = 0.15
    mag_residual_noise_dps_rthz: float = 1.8
    bias_rw_dps_rts: float = 0.005
    bias_init_dps: float = 0.5
    bias_clip_dps: float = 2.0
    bias_gate_sigma: float = 3.0
    rest_tau_s: float = 0.5
    rest_min_s: float = 1.5
    rest_gyr_dps: float = 2.0
    rest_acc_ms2: float = 0.5
    rest_bias_noise_dps: float = 0.03
    mag_ref_tau_s: float = 20.0
    mag_norm_rel: float = 0.1
    mag_dip_deg: float = 10.0
    mag_new_s: float = 20.0
    mag_new_min_gyr_dps: float = 20.0
    mag_max_reject_s: float = 60.0
    mag_reject_factor: float = 2.0
    init: Init = "acc_mag"

    _positive: ClassVar = ("tau_acc_s", "tau_mag_s", "acc_dev_high_ms2", "gravity_ms2",
                           "residual_noise_dps_rthz", "mag_residual_noise_dps_rthz",
                           "bias_clip_dps", "rest_tau_s",
                           "rest_gyr_dps", "rest_acc_ms2", "mag_ref_tau_s", "mag_dip_deg",
                           "mag_new_s", "mag_max_reject_s", "mag_reject_factor")
    _non_negative: ClassVar = ("acc_dev_low_ms2", "acc_lp_tau_s", "bias_rw_dps_rts",
                               "bias_init_dps", "bias_gate_sigma", "rest_min_s",
                               "rest_bias_noise_dps", "mag_norm_rel", "mag_new_min_gyr_dps")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.acc_dev_high_ms2 > self.acc_dev_low_ms2:
            raise ValueError(f"HybridSettings: acc_dev_high_ms2 ({self.acc_dev_high_ms2!r}) must "
                             f"exceed acc_dev_low_ms2 ({self.acc_dev_low_ms2!r})")
        if not self.mag_reject_factor >= 1.0:
            raise ValueError(f"HybridSettings.mag_reject_factor must be >= 1 (a disturbed field "
                             f"is not trusted more than a clean one), got "
                             f"{self.mag_reject_factor!r}")

    def to_core(self) -> dict[str, Any]:
        r = math.radians
        return {"tau_acc_s": float(self.tau_acc_s), "tau_mag_s": float(self.tau_mag_s),
                "acc_dev_low": float(self.acc_dev_low_ms2),
                "acc_dev_high": float(self.acc_dev_high_ms2),
                "gravity": float(self.gravity_ms2), "acc_lp_tau_s": float(self.acc_lp_tau_s),
                "residual_noise": r(self.residual_noise_dps_rthz),
                "mag_residual_noise": r(self.mag_residual_noise_dps_rthz),
                "bias_rw": r(self.bias_rw_dps_rts), "bias_init": r(self.bias_init_dps),
                "bias_clip": r(self.bias_clip_dps), "bias_gate": float(self.bias_gate_sigma),
                "rest_tau_s": float(self.rest_tau_s), "rest_min_s": float(self.rest_min_s),
                "rest_gyr": r(self.rest_gyr_dps), "rest_acc": float(self.rest_acc_ms2),
                "rest_bias_noise": r(self.rest_bias_noise_dps),
                "mag_ref_tau_s": float(self.mag_ref_tau_s),
                "mag_norm_rel": float(self.mag_norm_rel), "mag_dip": r(self.mag_dip_deg),
                "mag_new_s": float(self.mag_new_s),
                "mag_new_min_gyr": r(self.mag_new_min_gyr_dps),
                "mag_max_reject_s": float(self.mag_max_reject_s),
                "mag_reject_factor": float(self.mag_reject_factor), "init": self.init}
