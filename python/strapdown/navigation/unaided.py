"""The ``"strapdown"`` mode: the report's unaided pipeline (seed eq 3.1–3.5), orientation
from a fusion filter and double integration in the Rust core.

A mode of its own, sharing only the input checks with the foot INS.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from .. import _core
from ..recording import Recording
from ..trajectory import FLAG_UNAIDED, Trajectory
from .inputs import _clean_inputs, _median_dt
from .settings import G0, StrapdownSettings


def _track_strapdown(rec: Recording, s: StrapdownSettings) -> Trajectory:
    from ..orientation import METHODS, estimate_orientation

    t, dt, gyr, acc, mag, held = _clean_inputs(rec)
    if s.quat_wxyz is not None:
        q = np.ascontiguousarray(s.quat_wxyz, np.float64)
        if q.shape != (len(t), 4):
            raise ValueError(f"StrapdownSettings.quat_wxyz has shape {q.shape}, expected "
                             f"({len(t)}, 4)")
        method = "given"
    else:
        method = s.method or ("mekf" if "mekf" in METHODS else "madgwick")
        r = rec if (s.use_mag or rec.mag is None) else dataclasses.replace(rec, mag=None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ori = estimate_orientation(r, method=method, **s.orientation_settings)
        q = np.asarray(ori.quat_wxyz, np.float64)
    if s.g is None:
        n0 = max(1, int(round(0.5 / _median_dt(dt))))
        g = float(np.nanmean(np.linalg.norm(acc[:n0], axis=1)))
        if not np.isfinite(g):
            g = G0
    else:
        g = s.g
    pos, vel, acc_lin = _core.strapdown_integrate(dt, np.ascontiguousarray(gyr),
                                                  np.ascontiguousarray(acc),
                                                  np.ascontiguousarray(q), g,
                                                  s.remove_centripetal)
    flags = np.full(len(t), FLAG_UNAIDED, np.uint8)
    flags[held] |= 1
    q_out = np.where(np.isfinite(q), q, np.nan)
    return Trajectory(t=t, pos=pos, vel=vel, quat_wxyz=q_out, zupt=None, flags=flags,
                      mode="strapdown", source=rec.source,
                      meta=dict(settings=s, g=g, orientation_method=method, acc_lin=acc_lin))
