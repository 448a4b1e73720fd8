"""mekf with uncalibrated (raw) gyroscopes: the report's three IMUs, simulated with their
measured offsets (report §4.2.2), against VQF on the same samples.

Two scenarios, exact truth from :func:`strapdown.simulate`:

- ``rotations``: 20 random attitudes (2 s turns, 1 s or 3 s holds, seeds 0 and 1, mean of the
  two), accelerometer and magnetometer calibrated (as the built-in benchmark), BROAD-style total
  RMSE (9-D) and inclination RMSE (6-D) after the initial rest;
- ``walk``: the report's 30 s house walk on a three-IMU board (:func:`strapdown.simulate_rig`,
  every sensor uncalibrated, 2.7 s still at the start), total RMSE after aligning the heading
  over the first second (the test's protocol in tests/test_multi_imu.py).

Rows: mekf with the calibrated prior forced (``gyro_calibrated=True``), mekf as it runs on these
recordings (their ``meta["gyr_calibrated"]`` is False: ``raw_bias_init_dps``/``raw_bias_clip_dps``),
the raw prior's neighbours, VQF (``vqf.VQF.updateBatch``, defaults).

    python bench/raw_gyro.py          # ~20 s
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.simulate import Motion, imu_model

MODELS = ("ICM-20948", "BNO055", "LSM9DS1")
VARIANTS = {"mekf, calibrated prior": {"gyro_calibrated": True},
            "mekf (auto: raw)": {},
            "  raw_bias_init_dps 1": {"raw_bias_init_dps": 1.0},
            "  raw_bias_init_dps 2": {"raw_bias_init_dps": 2.0}}


def _rot(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.asarray(q)[:, [1, 2, 3, 0]])


def rotations(model: str, hold: float, seed: int) -> sd.Recording:
    m = imu_model(model)
    m = replace(m, acc=replace(m.acc, bias=np.zeros(3), scale=np.zeros(3)),
                mag=replace(m.mag, hard_iron=np.zeros(3), soft_iron=np.eye(3)))
    motion = Motion.rotation_sequence("sphere", 20, hold=hold, move=2.0, seed=seed)
    return sd.simulate(motion, m, 100.0, seed=seed)


def _broad(q: np.ndarray, rec: sd.Recording, six: bool) -> float:
    scored = np.zeros(len(rec), bool)
    scored[np.flatnonzero(rec.truth.movement)[0]:] = True
    s = sd.broad_scores(q, rec.truth.quat_wxyz, scored)
    return float(s["inclination_rmse" if six else "total_rmse"])


def _aligned(q: np.ndarray, rec: sd.Recording) -> float:
    qe, qt = _rot(q), _rot(rec.truth.quat_wxyz)
    d = (qt[:100] * qe[:100].inv()).as_euler("ZYX")[:, 0]
    qa = Rotation.from_euler("z", np.arctan2(np.sin(d).mean(), np.cos(d).mean())) * qe
    return float(np.degrees(np.sqrt(np.mean((qt.inv() * qa).magnitude() ** 2))))


def _vqf(rec: sd.Recording, six: bool) -> np.ndarray:
    import vqf

    v = vqf.VQF(float(np.median(np.diff(rec.t))))
    g, a = np.ascontiguousarray(rec.gyr), np.ascontiguousarray(rec.acc)
    out = v.updateBatch(g, a) if six else v.updateBatch(g, a, np.ascontiguousarray(rec.mag))
    return out["quat6D" if six else "quat9D"]


def main() -> None:
    warnings.simplefilter("ignore")
    cases: list[tuple[str, list[sd.Recording], object]] = []
    for hold in (1.0, 3.0):
        for model in MODELS:
            cases.append((f"rotations {hold:.0f} s holds, {model}",
                          [rotations(model, hold, s) for s in (0, 1)], _broad))
    rig = sd.simulate_rig(Motion.report_walk(), list(MODELS), seed=4)
    for rec in rig:
        cases.append((f"walk (all uncalibrated), {rec.sensor}", [rec],
                      lambda q, r, six: _aligned(q, r)))
    names = list(VARIANTS) + ["VQF"]
    print("mekf with raw gyroscopes (°; 9-D total | 6-D, rotations: inclination, walk: total "
          "after heading alignment)")
    print(f"{'case':40s}" + "".join(f"{n:>26s}" for n in names))
    for label, recs, score in cases:
        cells = []
        for n in names:
            v9, v6 = [], []
            for rec in recs:
                for six, acc in ((False, v9), (True, v6)):
                    r = replace(rec, mag=None) if six else rec
                    q = (_vqf(rec, six) if n == "VQF" else
                         sd.estimate_orientation(r, method="mekf", **VARIANTS[n]).quat_wxyz)
                    acc.append(score(q, rec, six))
            cells.append(f"{np.mean(v9):9.2f} | {np.mean(v6):6.2f}")
        print(f"{label:40s}" + "".join(f"{c:>26s}" for c in cells))


if __name__ == "__main__":
    main()
