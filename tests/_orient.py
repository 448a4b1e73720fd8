"""Orientation truth from scipy's Rotation (independent of the Rust core), shared by the
orientation, hybrid and MEKF tests: quaternion conversions, error angles, and the perfect
accelerometer and magnetometer readings a given orientation sees.

Quaternions are wxyz, sensor → ENU. ``M_ENU`` is a 49 µT field dipping 64° (north and down).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

G = 9.81
DIP = np.radians(64.0)
M_ENU = 49.0 * np.array([0.0, np.cos(DIP), -np.sin(DIP)])  # north and down, µT


def wxyz(r: Rotation) -> np.ndarray:
    return r.as_quat(scalar_first=True)


def rot(q_wxyz) -> Rotation:
    return Rotation.from_quat(np.asarray(q_wxyz), scalar_first=True)


def angle(a, b) -> np.ndarray:
    """Rotation angle between orientations (rad), via scipy (accurate near zero)."""
    return (rot(a).inv() * rot(b)).magnitude()


def tilt_error(a, b) -> np.ndarray:
    """Angle between the up directions the two orientations see (heading-free), rad."""
    ua, ub = rot(a).inv().apply([0, 0, 1]), rot(b).inv().apply([0, 0, 1])
    return np.arctan2(np.linalg.norm(np.cross(ua, ub), axis=-1), np.sum(ua * ub, axis=-1))


def sensors(truth: Rotation, noise: float = 0.0, seed: int = 0):
    """Accelerometer and magnetometer seen through ``truth`` (sensor → ENU)."""
    rng = np.random.default_rng(seed)
    acc = truth.inv().apply([0.0, 0.0, G])
    mag = truth.inv().apply(M_ENU)
    if noise:
        acc = acc + rng.normal(scale=noise * G, size=acc.shape)
        mag = mag + rng.normal(scale=noise * 49.0, size=mag.shape)
    return acc, mag


def constant_rate(q0: Rotation, w, dt: float, n: int):
    """Truth and perfect gyr, acc, mag for a constant body rate ``w`` (rad/s) from ``q0``:
    the closed form ``q(t) = q0 ⊗ exp(w t)``."""
    w = np.asarray(w, dtype=float)
    truth = q0 * Rotation.from_rotvec(np.arange(n)[:, None] * dt * w)
    acc, mag = sensors(truth)
    return truth, np.tile(w, (n, 1)), acc, mag
