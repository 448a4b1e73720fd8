"""How far off a trajectory is: time association, alignment, and metrics against a reference.

Alignments (``align=``), each a rigid (or similarity) map applied to the *estimate*:

- ``"none"``: as is.
- ``"start"``: both shifted to start at the origin; nothing rotated.
- ``"start_yaw"``: shifted to start at the origin, then the rotation about the vertical that
  best fits the horizontal positions (for checkpoints: the heading of a 6-D estimate is
  arbitrary).
- ``"pyshoe"``: the PyShoe authors' rule (``ins_tools/util.py: align_plots``): shift both to
  the origin; find the first sample whose horizontal distance of the *estimate* from the start
  reaches 0.8 m (sample 300 if it never does); rotate the estimate about the vertical so that
  its horizontal position there points the same way as the reference's. The index is the
  authors' to the sample: their distance comes from ``cumsum(diff(x))``, so the position they
  use is the one just *before* the crossing, and so is ours (their published errors depend on it).
- ``"se3"``, ``"sim3"``: Umeyama's least-squares rotation + translation (+ scale).
- ``"4dof"``: rotation about the vertical + 3-D translation (least squares), the natural
  alignment for an INS whose tilt is observable and heading is not.

Metrics: ATE (RMSE, mean, median, max; 3-D and horizontal), RPE over a distance and over a
time (translation error of relative motions), final error and drift as % of the distance
walked (reference distance), error at sparse checkpoints, PyShoe's 2-D ARMSE
(``mean_k sqrt((dx² + dy²)/2)``). The ARMSE is that dataset's metric, defined with its own
alignment (start-shifted, heading matched at 0.8 m): :func:`evaluate` fills
``Evaluation.armse_2d`` only when ``align="pyshoe"`` is asked, so that it is never printed
beside figures of another alignment; :func:`pyshoe_armse` computes it for any pair of tracks.

Time association: the estimate is linearly interpolated at the reference's times inside the
overlap of the two time ranges (a reference at 60 Hz and an IMU at 100 Hz both work);
reference samples outside the overlap are dropped with a warning; no overlap is a ValueError
naming both ranges.

Time offset (``evaluate(..., time_offset_s=)``): a reference on its own clock (a T265 or VICON
log) is moved onto the estimate's clock by adding ``time_offset_s`` to its times before the
association. ``"estimate"`` finds it from the data (:func:`estimate_time_offset`): the lag that
maximises the normalised correlation of two profiles that no spatial alignment changes — the
speed ``|d pos/dt|`` and, where both sides have orientations, the rotation-rate norm — resampled
onto one grid, refined to a fraction of a grid step by a parabola through the peak. It runs
before (and independently of) any spatial alignment.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .recording import Recording
from .timesync import OFFSET_METHODS, TimeOffset, estimate_offset
from .trajectory import Trajectory

__all__ = ["ALIGNMENTS", "OFFSET_METHODS", "Alignment", "Evaluation", "EvaluationWarning",
           "LeverArmFit", "TimeOffset", "align", "associate", "ate", "claimed_sigma",
           "estimate_time_offset", "evaluate", "lever_arm_from_checkpoints", "pyshoe_armse",
           "read_trajectory", "rpe", "stride_lengths", "umeyama"]

ALIGNMENTS = ("none", "start", "start_yaw", "pyshoe", "se3", "sim3", "4dof")


class EvaluationWarning(UserWarning):
    """Part of the reference could not be used (outside the estimate's time range, NaN)."""


@dataclass
class Alignment:
    """``aligned = scale · R @ p + t`` for estimate positions ``p`` (m)."""

    kind: str
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: float = 1.0

    def apply(self, pos: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(pos) @ self.R.T + self.t

    @property
    def yaw_deg(self) -> float:
        return math.degrees(math.atan2(self.R[1, 0], self.R[0, 0]))


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rows(fn: str, name: str, a: Any, width: int = 3) -> np.ndarray:
    """``a`` as a C-contiguous (N, width) float64 array with finite rows, or a ValueError
    naming ``fn``, the argument and the first bad row."""
    a = np.ascontiguousarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{fn}: {name} must be an (N, {width}) array of positions (m), got "
                         f"shape {a.shape}")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{fn}: {name} has {int(bad.sum())} non-finite rows, first row {i} "
                         f"{a[i].tolist()}; drop or repair them before scoring")
    return a


def _pair(fn: str, est: Any, ref: Any, min_rows: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``est`` and ``ref`` through :func:`_rows`, of one length of at least ``min_rows``."""
    est, ref = _rows(fn, "est", est), _rows(fn, "ref", ref)
    if len(est) != len(ref) or len(est) < min_rows:
        raise ValueError(f"{fn}: need two (N, 3) arrays of the same N >= {min_rows}, got "
                         f"{est.shape} and {ref.shape}")
    return est, ref


def _alignment(kind: str, fit: tuple) -> Alignment:
    R, t, s = fit
    return Alignment(kind, np.array(R), np.array(t), float(s))


def umeyama(est: np.ndarray, ref: np.ndarray, with_scale: bool = False) -> Alignment:
    """Umeyama (1991) least-squares ``ref ≈ s R est + t`` for (N, 3) point sets (m), N >= 3,
    finite. Raises ValueError for other shapes, non-finite rows, or (``with_scale``) an
    estimate whose points all coincide (no scale fits)."""
    est, ref = _pair("umeyama", est, ref, min_rows=3)
    al = _alignment("sim3" if with_scale else "se3",
                    _core.metrics_umeyama(est, ref, bool(with_scale)))
    if not math.isfinite(al.scale):
        raise ValueError("umeyama: the estimate's points all coincide: no scale fits them")
    return al


def _yaw_fit(e_xy: np.ndarray, r_xy: np.ndarray) -> float:
    """The angle θ (rad) minimising Σ |R(θ) e − r|² for 2-D point sets (already centred as
    wanted)."""
    e = np.ascontiguousarray(np.asarray(e_xy, float)[:, :2])
    r = np.ascontiguousarray(np.asarray(r_xy, float)[:, :2])
    return float(_core.metrics_yaw_fit(e, r))


def align(est: np.ndarray, ref: np.ndarray, kind: str = "se3", *,
          pyshoe_dist_m: float = 0.8) -> Alignment:
    """The alignment ``kind`` (one of :data:`ALIGNMENTS`) mapping ``est`` onto ``ref``, both
    (N, 3) m at the same times, finite (see the module docstring). ``pyshoe_dist_m``: m, the
    estimate's horizontal distance from its start where ``"pyshoe"`` matches the heading.
    Raises ValueError for an unknown kind, other shapes or non-finite rows."""
    if kind not in ALIGNMENTS:
        raise ValueError(f"align: {kind!r} is not one of {ALIGNMENTS}")
    if kind in ("se3", "sim3"):
        return umeyama(est, ref, with_scale=kind == "sim3")
    est, ref = _pair("align", est, ref)
    if kind == "none":
        return Alignment("none")
    if kind == "start":
        return Alignment("start", t=ref[0] - est[0])
    return _alignment(kind, _core.metrics_align(est, ref, kind, float(pyshoe_dist_m)))


#: The first line of the CSV that :meth:`Trajectory.write_csv` (``strapdown track -o X.csv``)
#: writes, and the columns a trajectory needs from it.
_CSV_MARK = b"# strapdown trajectory"
_CSV_COLS = ("t (s)", "east (m)", "north (m)", "up (m)", "qw", "qx", "qy", "qz")


def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t (N,) s, pos (N, 3) m, quat_wxyz (N, 4))`` of a trajectory file: a TUM file, or
    the CSV ``strapdown track -o NAME.csv`` writes (:meth:`Trajectory.write_csv`, recognised
    by its first line); gzip-compressed is fine.

    Raises :class:`~strapdown.io.ReadError` (a ValueError) naming the file and line for a
    damaged file, and OSError for a missing one."""
    from .io import ReadError, read_tum
    from .io._common import read_bytes, read_head

    p = Path(path)
    if not (p.is_file() and read_head(p, len(_CSV_MARK)) == _CSV_MARK):
        return read_tum(p)
    lines = read_bytes(p).decode("utf-8", "replace").splitlines()
    header = [c.strip() for c in lines[1].split(",")] if len(lines) > 1 else []
    missing = [c for c in _CSV_COLS if c not in header]
    if missing:
        raise ReadError(f"a strapdown trajectory CSV needs the columns {', '.join(_CSV_COLS)}; "
                        f"missing {', '.join(missing)}", path=p, line=2)
    idx = [header.index(c) for c in _CSV_COLS]
    rows = []
    for i, text in enumerate(lines[2:], start=3):
        if not text.strip():
            continue
        fields = text.split(",")
        try:
            if len(fields) != len(header):
                raise ValueError(f"{len(fields)} fields, expected {len(header)}")
            rows.append([float(fields[j]) for j in idx])
        except ValueError as e:
            raise ReadError(f"not a trajectory row ({e}): {text[:80]!r}", path=p,
                            line=i) from None
    if not rows:
        raise ReadError("a strapdown trajectory CSV without rows", path=p)
    a = np.asarray(rows, float)
    return a[:, 0], a[:, 1:4], a[:, 4:8]


def _est_arrays(traj: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(t, pos, quat_wxyz or None) of an estimate: a Trajectory, a TUM path, ``(t, pos)`` or
    ``(t, pos, quat_wxyz)``."""
    if isinstance(traj, Trajectory):
        return traj.t, traj.pos, traj.quat_wxyz
    if isinstance(traj, (str, Path)):
        return read_trajectory(traj)
    if len(traj) == 3:
        t, pos, q = traj
        return np.asarray(t, float), np.asarray(pos, float), np.asarray(q, float)
    t_est, p_est = (np.asarray(a, float) for a in traj)
    return t_est, p_est, None


def _ref_arrays(ref: Any, notes: list | None = None
                ) -> tuple[np.ndarray, np.ndarray, Any, tuple | None]:
    """(t, pos, checkpoints, (t_q, quat_wxyz) or None) of a reference: a Recording with truth,
    a Trajectory, a TUM path, ``(t, pos)`` or ``(t, pos, quat_wxyz)``. The orientations have
    their own times (a Recording marks them valid apart from the positions). Notes about
    repairs are appended to ``notes``."""
    if isinstance(ref, (str, Path)):
        t, pos, q = read_trajectory(ref)
        t = np.asarray(t, float)
        return t, np.asarray(pos, float), None, (t, q)
    if isinstance(ref, Trajectory):
        return ref.t, ref.pos, None, (ref.t, ref.quat_wxyz)
    if isinstance(ref, Recording):
        tr = ref.truth
        if tr is None or (tr.pos is None and tr.checkpoints is None):
            raise ValueError(f"{ref.source or 'reference'}: the recording has no reference "
                             "positions or checkpoints")
        quats = None
        if tr.quat_wxyz is not None:
            q = np.asarray(tr.quat_wxyz, float)
            okq = np.isfinite(q).all(1)
            if tr.quat_valid is not None:
                okq &= np.asarray(tr.quat_valid, bool)
            quats = (np.asarray(ref.t, float)[okq], q[okq])
        if tr.pos is None:
            return np.empty(0), np.empty((0, 3)), tr.checkpoints, quats
        pos = np.asarray(tr.pos, float)
        t = np.asarray(ref.t, float)
        ok = np.isfinite(pos).all(1)
        if tr.pos_valid is not None:
            ok &= np.asarray(tr.pos_valid, bool)
        return t[ok], pos[ok], tr.checkpoints, quats
    if len(ref) == 3:
        t, pos, q = (np.asarray(a, float) for a in ref)
        return t, pos, None, (t, q)
    t, pos = ref
    return np.asarray(t, float), np.asarray(pos, float), None, None


def associate(t_est: np.ndarray, pos_est: np.ndarray, t_ref: np.ndarray,
              pos_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Estimate positions interpolated at the reference times inside the overlap.

    Returns ``(t, est_at_t, ref_at_t)``. Raises ValueError when the time ranges do not
    overlap; warns (EvaluationWarning) when reference samples fall outside the estimate.
    """
    t_est = np.asarray(t_est, float)
    t_ref = np.asarray(t_ref, float)
    pos_est = np.asarray(pos_est, float)
    pos_ref = np.asarray(pos_ref, float)
    if len(t_est) < 2 or len(t_ref) < 1:
        raise ValueError(f"associate: need at least 2 estimate and 1 reference samples, got "
                         f"{len(t_est)} and {len(t_ref)}")
    inside = (t_ref >= t_est[0]) & (t_ref <= t_est[-1])
    if not inside.any():
        raise ValueError(f"associate: the time ranges do not overlap: estimate "
                         f"{t_est[0]:.3f}…{t_est[-1]:.3f} s, reference {t_ref[0]:.3f}…"
                         f"{t_ref[-1]:.3f} s (a different clock? shift one of them)")
    if not inside.all():
        warnings.warn(f"associate: {int((~inside).sum())} of {len(t_ref)} reference samples lie "
                      "outside the estimate's time range and are not scored",
                      EvaluationWarning, stacklevel=2)
    tr = t_ref[inside]
    est = np.column_stack([np.interp(tr, t_est, pos_est[:, i]) for i in range(pos_est.shape[1])])
    return tr, est, pos_ref[inside]


def _warn_if_ambiguous(to: TimeOffset) -> None:
    if to.ambiguous():
        warnings.warn(f"time offset: the correlation peak is not distinct ({to.method}: r "
                      f"{to.peak_correlation:.3f} at {to.offset_s:+.3f} s, "
                      f"{to.next_peak_correlation:.3f} at {to.next_peak_offset_s:+.3f} s); the "
                      f"offset may be off by a step of a periodic motion: check it, or give it "
                      f"as a number", EvaluationWarning, stacklevel=4)


def estimate_time_offset(traj: Any, ref: Any, *, max_offset_s: float = 5.0,
                         method: str = "auto", span_s: float = 0.1,
                         grid_s: float | None = None) -> TimeOffset:
    """The offset (s) to add to the reference's times to put them on the estimate's clock,
    found from the data, before and independently of any spatial alignment.

    Both sides become frame-free profiles — the speed ``|d pos/dt|`` (m/s) and, when both
    carry orientations, the rotation-rate norm (rad/s) — resampled onto grids of one step
    (the finer median sample period, clipped to 1…10 ms), each the motion over ``span_s`` s
    about the grid time divided by ``span_s``, none made up across gaps. The lag maximising
    their normalised (Pearson) correlation over the samples valid in both, within
    ±``max_offset_s``, is refined by a parabola through the peak and its neighbours.
    ``method="auto"`` tries every profile available and keeps the one with the highest peak
    correlation.

    Args:
        traj: the estimate, as :func:`evaluate` takes it (``(t, pos)`` or
            ``(t, pos, quat_wxyz)`` too).
        ref: the reference, as :func:`evaluate` takes it (``(t, pos, quat_wxyz)`` too); a
            :class:`~strapdown.Recording` contributes ``truth.pos`` and ``truth.quat_wxyz``.
        max_offset_s: the search window, ±s.
        method: one of :data:`OFFSET_METHODS`.
        span_s: the time (s) over which both profiles difference position / orientation.
        grid_s: grid step (s); None picks it as above.

    Returns:
        :class:`TimeOffset` with the figures of the match.

    Raises:
        ValueError: no profile can be made, the ranges do not overlap at any offset in the
            window, the best correlation is below
            :data:`strapdown.timesync.MIN_PEAK_CORRELATION` or lies at the window's edge. A
            peak less than :data:`strapdown.timesync.MIN_PEAK_MARGIN` above the best at
            another lag warns (EvaluationWarning).
    """
    te, pe, qe = _est_arrays(traj)
    tr, pr, _, qr = _ref_arrays(ref)
    to = estimate_offset((te, pe, qe), (tr, pr, qr), max_offset_s=max_offset_s,
                         method=method, span_s=span_s, grid_s=grid_s)
    _warn_if_ambiguous(to)
    return to


_STATS = ("rmse", "mean", "median", "max")


def _named(stats: tuple, prefix: str = "") -> dict[str, float]:
    return {prefix + k: float(v) for k, v in zip(_STATS, stats, strict=True)}


def ate(est: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """Absolute trajectory error statistics (m) of aligned (N, 3) positions (N >= 1, finite):
    3-D norms, plus ``h_*`` for the horizontal part."""
    est, ref = _pair("ate", est, ref)
    full, hor = _core.metrics_ate(est, ref)
    return {**_named(full), **_named(hor, "h_")}


def rpe(t: np.ndarray, est: np.ndarray, ref: np.ndarray, *, delta: float,
        unit: str = "m") -> dict[str, float]:
    """Relative position error: for each sample ``i`` the pair ``(i, j)`` with ``j`` the first
    sample at least ``delta`` later (in s for ``unit="s"``, in m of reference path for
    ``unit="m"``); error ``|(est_j − est_i) − (ref_j − ref_i)|``, m. Frame-independent for a
    translation and nearly so for a small rotation; computed on aligned positions.

    ``t``: (N,) s, non-decreasing (used for ``unit="s"``); ``est``, ``ref``: (N, 3) m, finite.
    With no pair ``delta`` apart every statistic is NaN and ``n`` is 0 (nothing to score, not
    a failure). Raises ValueError for another unit, a non-finite ``delta``, times that go
    back, other shapes or non-finite rows."""
    if unit not in ("m", "s"):
        raise ValueError(f"rpe: unit {unit!r} is not 'm' or 's'")
    if not math.isfinite(delta):
        raise ValueError(f"rpe: delta must be a finite number, got {delta!r}")
    est, ref = _pair("rpe", est, ref)
    t = np.ascontiguousarray(t, dtype=float)
    if unit == "s":
        if t.shape != (len(est),):
            raise ValueError(f"rpe: t has shape {t.shape}, expected ({len(est)},)")
        back = np.flatnonzero(~(np.diff(t) >= 0))
        if len(back):
            i = int(back[0]) + 1
            raise ValueError(f"rpe: t must be finite and non-decreasing; sample {i} is at "
                             f"{float(t[i])!r} s after {float(t[i - 1])!r} s")
    out = _core.metrics_rpe(t, est, ref, float(delta), unit)
    if out is None:
        return dict(rmse=math.nan, mean=math.nan, median=math.nan, max=math.nan, n=0)
    stats, n = out
    return {**_named(stats), "n": int(n)}


def pyshoe_armse(est: np.ndarray, ref: np.ndarray) -> float:
    """PyShoe's 2-D ARMSE (m): ``mean_k sqrt(((dx)² + (dy)²) / 2)`` after ``align="pyshoe"``
    (the authors' ``compute_error(..., '2d')``, without their rounding to mm). ``est``,
    ``ref``: (N, 3) m at the same samples, finite."""
    est, ref = _pair("pyshoe_armse", est, ref)
    return float(_core.metrics_pyshoe_armse(est, ref, 0.8))


def stride_lengths(pos: np.ndarray, zupt: np.ndarray, ref_pos: np.ndarray, *,
                   min_stride: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal stride lengths (m) of an estimate and of a dense reference, between the
    midpoints of consecutive stances (``zupt`` runs), where the reference stride is at least
    ``min_stride`` m. Both are frame-free (no alignment needed) and, at mid-stance, free of
    the lever arm between the IMU and a reference marker on the same foot. ``pos`` and
    ``ref_pos``: (N, ≥2) m at the same samples; ``zupt``: (N,) bool. Returns ``(est, ref)``,
    each (K,); ``est.sum() / ref.sum()`` is the stride-length ratio."""
    pos = np.asarray(pos, float)
    ref_pos = np.asarray(ref_pos, float)
    zv = np.asarray(zupt, bool)
    if pos.shape[0] != len(zv) or ref_pos.shape[0] != len(zv):
        raise ValueError(f"stride_lengths: pos has {pos.shape[0]} rows, ref_pos "
                         f"{ref_pos.shape[0]}, zupt {len(zv)}; expected the same samples")
    if pos.ndim != 2 or pos.shape[1] < 2 or ref_pos.ndim != 2 or ref_pos.shape[1] < 2:
        raise ValueError(f"stride_lengths: pos and ref_pos must be (N, >=2) arrays, got "
                         f"{pos.shape} and {ref_pos.shape}")
    # Non-finite strides are skipped (a reference marker lost mid-stride), not refused.
    return _core.metrics_stride_lengths(np.ascontiguousarray(pos[:, :2]),
                                        np.ascontiguousarray(zv),
                                        np.ascontiguousarray(ref_pos[:, :2]), float(min_stride))


@dataclass
class Evaluation:
    """Figures of one estimate against one reference (all m unless named ``_pct``/``_deg``).

    ``armse_2d``: PyShoe's 2-D ARMSE m (:func:`pyshoe_armse`) when the dense reference was
    scored with ``align="pyshoe"``, else None (the metric belongs to that protocol).
    ``time_offset``: the :class:`TimeOffset` added to the reference's times, None when the
    two were taken to share a clock. ``sigma``: how the estimate's own claimed horizontal
    uncertainty (``Trajectory.pos_std``) compares with its error (:func:`claimed_sigma`), None
    when the estimate claims none."""

    alignment: Alignment
    t: np.ndarray
    est: np.ndarray
    ref: np.ndarray
    ate: dict
    rpe_m: dict
    rpe_s: dict
    final_error: float
    distance: float
    drift_pct: float
    armse_2d: float | None = None
    checkpoint_errors: np.ndarray | None = None
    checkpoint_t: np.ndarray | None = None
    notes: list = field(default_factory=list)
    time_offset: TimeOffset | None = None
    sigma: dict | None = None

    @property
    def error(self) -> np.ndarray:
        """(N,) 3-D position error over time after alignment, m."""
        return np.linalg.norm(self.est - self.ref, axis=1)

    def summary(self) -> str:
        lines = [] if self.time_offset is None else [self.time_offset.describe()]
        lines += [f"alignment {self.alignment.kind} (yaw {self.alignment.yaw_deg:+.1f}°"
                 + (f", scale {self.alignment.scale:.4f}" if self.alignment.kind == "sim3"
                    else "") + ")"]
        a = self.ate
        if len(self.ref) > 1:
            lines.append(f"ATE 3-D RMSE {a['rmse']:.3f} m, mean {a['mean']:.3f}, median "
                         f"{a['median']:.3f}, max {a['max']:.3f}; horizontal RMSE "
                         f"{a['h_rmse']:.3f} m")
            if self.rpe_m.get("n"):
                lines.append(f"RPE per {self.rpe_m['delta']:g} m: RMSE {self.rpe_m['rmse']:.3f} m;"
                             f" per {self.rpe_s['delta']:g} s: RMSE {self.rpe_s['rmse']:.3f} m")
        lines.append(f"final error {self.final_error:.3f} m over {self.distance:.2f} m walked "
                     f"= {self.drift_pct:.2f} %")
        if self.armse_2d is not None:
            lines.append(f"PyShoe 2-D ARMSE {self.armse_2d:.4f} m (PyShoe protocol: "
                         "start-shifted, heading at 0.8 m; mean of sqrt((dx²+dy²)/2))")
        if self.checkpoint_errors is not None:
            c = self.checkpoint_errors
            lines.append(f"checkpoints: {len(c)}, error mean {np.mean(c):.3f} m, median "
                         f"{np.median(c):.3f}, max {np.max(c):.3f}")
        if self.sigma is not None:
            sg = self.sigma
            verdict = ("conservative" if sg["ratio"] < 0.7 else "overconfident"
                       if sg["ratio"] > 1.4 else "consistent")
            lines.append(f"claimed horizontal 1σ at the {sg['where']}: RMS {sg['rms_sigma_m']:.3f} "
                         f"m against RMS error {sg['rms_error_m']:.3f} m (error/σ "
                         f"{sg['ratio']:.2f}: {verdict}); {100 * sg['within_95']:.0f} % within "
                         f"the 95 % circle")
        lines += self.notes
        return "\n".join(lines)


def _check_series(what: str, t: np.ndarray, pos: np.ndarray) -> None:
    """ValueError unless ``t`` (N,) s does not decrease and ``pos`` is (N, 3) m: interpolating
    along times that go back gives numbers, not an error (and the mismatch of N was numpy's
    "fp and xp are not of the same length")."""
    t = np.asarray(t)
    pos = np.asarray(pos)
    if t.ndim != 1 or pos.ndim != 2 or pos.shape != (len(t), 3):
        raise ValueError(f"evaluate: {what} has times of shape {t.shape} and positions of "
                         f"shape {pos.shape}; expected (N,) s and (N, 3) m")
    back = np.flatnonzero(np.diff(t) < 0)
    if len(back):
        k = int(back[0]) + 1
        raise ValueError(f"evaluate: {what}'s times go back at sample {k} ("
                         f"{float(t[k])!r} s after {float(t[k - 1])!r} s); expected them "
                         f"in increasing order")


def _finite_estimate(t: np.ndarray, est: np.ndarray) -> None:
    """A ValueError naming the first reference time where the associated estimate is not
    finite (the metrics would be NaN)."""
    bad = ~np.isfinite(est).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"evaluate: the estimate's position is not finite at {int(bad.sum())} "
                         f"of {len(t)} reference times, first at t = {t[i]:.3f} s")


def _checkpoints(traj_t, traj_pos, cp, align_kind: str):
    """Horizontal errors at the checkpoints (K,) m after ``align_kind`` fitted on them."""
    k = np.asarray(cp.pos, float)
    ref = np.column_stack([k[:, :2], k[:, 2] if k.shape[1] > 2 else np.zeros(len(k))])
    t, est, ref = associate(traj_t, traj_pos, np.asarray(cp.t, float), ref)
    _finite_estimate(t, est)
    if k.shape[1] == 2:
        est[:, 2] = 0.0  # a 2-D reference: height is not scored
    al = align(est, ref, align_kind)
    e = al.apply(est)
    return t, np.linalg.norm(e[:, :2] - ref[:, :2], axis=1), al


align_fn = align


def evaluate(traj: Trajectory | str | Path | tuple, ref: Any, *, align: str | None = None,
             rpe_delta_m: float = 1.0, rpe_delta_s: float = 1.0,
             checkpoint_align: str = "start_yaw", time_offset_s: float | str | None = None,
             max_offset_s: float = 5.0, time_offset_method: str = "auto") -> Evaluation:
    """Score ``traj`` against ``ref``.

    Args:
        traj: a :class:`Trajectory`, a trajectory file's path (TUM, or the CSV of
            ``strapdown track -o NAME.csv``: :func:`read_trajectory`), ``(t, pos)`` or
            ``(t, pos, quat_wxyz)`` (s, m; orientations only serve
            ``time_offset_s="estimate"``).
        ref: a :class:`~strapdown.Recording` with ``truth.pos`` (dense) and/or
            ``truth.checkpoints``, a :class:`Trajectory`, a trajectory file's path (as
            ``traj``), ``(t, pos)`` or ``(t, pos, quat_wxyz)``.
        align: one of :data:`ALIGNMENTS` for the dense reference; None picks ``"se3"``.
        rpe_delta_m, rpe_delta_s: RPE intervals in m of reference path and in s.
        checkpoint_align: alignment fitted on the checkpoints (default ``"start_yaw"``).
        time_offset_s: None (default): both share one clock. A number (s) is added to the
            reference's times (dense and checkpoints) before the association: a VICON log
            whose clock reads 9.63 s when the estimate's reads 10.00 s takes ``0.37``.
            ``"estimate"``: found from the data by :func:`estimate_time_offset` (before
            any spatial alignment), searched within ±``max_offset_s`` s with
            ``time_offset_method`` (one of :data:`OFFSET_METHODS`).
        max_offset_s, time_offset_method: see ``time_offset_s``.

    Returns:
        :class:`Evaluation`; with checkpoints only, ``ate`` is empty and the final error is
        the error at the last checkpoint. ``armse_2d`` (PyShoe's metric) only with
        ``align="pyshoe"`` and a dense reference. ``time_offset`` the offset used (None when
        none was asked); ``t`` is then on the estimate's clock.

    Raises:
        ValueError: no overlap of the time ranges (after the offset), an offset that is
            neither a finite number nor ``"estimate"``, or one that cannot be estimated.
    """
    t_est, p_est, q_est = _est_arrays(traj)
    kind = align or "se3"
    for name, v in (("align", kind), ("checkpoint_align", checkpoint_align)):
        if v not in ALIGNMENTS:
            raise ValueError(f"evaluate: {name}={v!r} is not one of {ALIGNMENTS}")
    for name, d in (("rpe_delta_m", rpe_delta_m), ("rpe_delta_s", rpe_delta_s)):
        if not (isinstance(d, (int, float, np.number)) and math.isfinite(d) and d > 0):
            # 0 or less paired every sample with itself: an RPE of exactly 0
            raise ValueError(f"evaluate: {name} must be a finite number > 0, got {d!r}")
    notes: list[str] = []
    t_ref, p_ref, cp, q_ref = _ref_arrays(ref, notes)
    _check_series("the estimate", t_est, p_est)
    if len(t_ref):
        _check_series("the reference", t_ref, p_ref)
    offset = None
    if time_offset_s is not None:
        offset = _resolve_offset(time_offset_s, (t_est, p_est, q_est), (t_ref, p_ref, q_ref),
                                 max_offset_s, time_offset_method)
        t_ref = t_ref + offset.offset_s
        if cp is not None:
            cp = replace(cp, t=np.asarray(cp.t, float) + offset.offset_s)
    try:
        ev = _score(t_est, p_est, t_ref, p_ref, cp, kind, rpe_delta_m, rpe_delta_s,
                    checkpoint_align, notes)
    except ValueError as e:
        if offset is None or "do not overlap" not in str(e):
            raise
        raise ValueError(f"{e}; the reference's times include the time offset "
                         f"{offset.offset_s:+.4f} s") from None
    ev.time_offset = offset
    if isinstance(traj, Trajectory) and traj.pos_std is not None:
        ev.sigma = claimed_sigma(traj, ev)
    return ev


def claimed_sigma(traj: Trajectory, ev: Evaluation) -> dict | None:
    """The estimate's claimed horizontal uncertainty against its error in ``ev``.

    ``traj.pos_std`` (N, 3) m is interpolated to the scored times (the dense reference's, else
    the checkpoints'); ``σ_h² = σ_x² + σ_y²`` (scaled by a ``sim3`` alignment's scale). Taken
    as a circular Gaussian, ``|e_h|² / (σ_h²/2)`` is χ² with 2 degrees of freedom, so 95 % of
    an honest filter's errors fall within ``1.73 σ_h``. Returns ``where`` ("reference
    samples" or "checkpoints"), ``n``, ``rms_error_m``, ``rms_sigma_m``, ``ratio`` (RMS error
    / RMS σ: 1 honest, below 1 conservative, above overconfident) and ``within_95`` (the
    fraction inside that circle), or None when no scored time has a positive σ. Samples where
    the claim is 0 (the very start) are left out. The filter's σ is relative to its start, so
    alignments anchored there (``pyshoe``, ``start_yaw`` for checkpoints) judge it fairly;
    a best fit over the whole path (``se3``) moves the start off by some cm where σ ≈ 0.
    """
    s = np.asarray(traj.pos_std, float)
    if s.ndim != 2 or s.shape[1] < 2 or len(s) != len(traj.t):
        return None
    if len(ev.ref) > 1:
        t, e = ev.t, np.linalg.norm(ev.est[:, :2] - ev.ref[:, :2], axis=1)
        where = "reference samples"
    elif ev.checkpoint_errors is not None and ev.checkpoint_t is not None:  # set together
        t, e = ev.checkpoint_t, ev.checkpoint_errors
        where = "checkpoints"
    else:
        return None
    sx, sy = (np.interp(t, traj.t, s[:, k]) for k in range(2))
    sh = np.hypot(sx, sy) * (ev.alignment.scale if ev.alignment.kind == "sim3" else 1.0)
    ok = np.isfinite(sh) & (sh > 1e-9) & np.isfinite(e)
    if not ok.any():
        return None
    e, sh = e[ok], sh[ok]
    rms_e, rms_s = float(np.sqrt(np.mean(e ** 2))), float(np.sqrt(np.mean(sh ** 2)))
    return {"where": where, "n": int(ok.sum()), "rms_error_m": rms_e, "rms_sigma_m": rms_s,
            "ratio": rms_e / rms_s, "within_95": float(np.mean(e ** 2 <= _CHI2_2_95 * sh ** 2 / 2))}


#: 95 % quantile of χ² with 2 degrees of freedom, −2 ln 0.05.
_CHI2_2_95 = -2.0 * math.log(0.05)


def _resolve_offset(value: float | str, est: tuple, ref: tuple, max_offset_s: float,
                    method: str) -> TimeOffset:
    if isinstance(value, str):
        if value != "estimate":
            raise ValueError(f"evaluate: time_offset_s must be a number of seconds or "
                             f"'estimate', got {value!r}")
        to = estimate_offset(est, ref, max_offset_s=max_offset_s, method=method,
                             span_s=0.1, grid_s=None)
        _warn_if_ambiguous(to)
        return to
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"evaluate: time_offset_s must be a number of seconds or "
                         f"'estimate', got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"evaluate: time_offset_s must be finite, got {value!r}")
    return TimeOffset(offset_s=float(value))


def _score(t_est: np.ndarray, p_est: np.ndarray, t_ref: np.ndarray, p_ref: np.ndarray, cp: Any,
           kind: str, rpe_delta_m: float, rpe_delta_s: float, checkpoint_align: str,
           notes: list) -> Evaluation:
    """:func:`evaluate` once both sides are on one clock."""
    if len(t_ref) == 0:
        if cp is None or len(cp) == 0:
            raise ValueError("evaluate: the reference has no positions")
        tc, errs, al = _checkpoints(t_est, p_est, cp, checkpoint_align)
        k = np.asarray(cp.pos, float)
        dist = float(np.sum(np.linalg.norm(np.diff(k[:, :2], axis=0), axis=1)))
        fin = float(errs[-1])
        return Evaluation(alignment=al, t=tc, est=np.empty((0, 3)), ref=np.empty((0, 3)),
                          ate={}, rpe_m={}, rpe_s={},
                          final_error=fin, distance=dist,
                          drift_pct=100.0 * fin / dist if dist > 0 else math.nan,
                          checkpoint_errors=errs, checkpoint_t=tc, notes=notes)
    t, est, refp = associate(t_est, p_est, t_ref, p_ref)
    _finite_estimate(t, est)
    al = align_fn(est, refp, kind)
    est_a = al.apply(est)
    dist = float(np.sum(np.linalg.norm(np.diff(refp[:, :2], axis=0), axis=1)))
    fin = float(np.linalg.norm(est_a[-1] - refp[-1]))
    rm = {**rpe(t, est_a, refp, delta=rpe_delta_m, unit="m"), "delta": rpe_delta_m}
    rs = {**rpe(t, est_a, refp, delta=rpe_delta_s, unit="s"), "delta": rpe_delta_s}
    # PyShoe's metric only under PyShoe's protocol: next to another alignment's ATE (a camera
    # reference of a hand-held walk, a TUM file) it would read as a second opinion it is not.
    armse = pyshoe_armse(est, refp) if kind == "pyshoe" and len(refp) > 1 else None
    ev = Evaluation(alignment=al, t=t, est=est_a, ref=refp, ate=ate(est_a, refp), rpe_m=rm,
                    rpe_s=rs, final_error=fin, distance=dist,
                    drift_pct=100.0 * fin / dist if dist > 0 else math.nan, armse_2d=armse,
                    notes=notes)
    if cp is not None and len(cp):
        tc, errs, _ = _checkpoints(t_est, p_est, cp, checkpoint_align)
        ev.checkpoint_errors, ev.checkpoint_t = errs, tc
    return ev


@dataclass
class LeverArmFit:
    """:func:`lever_arm_from_checkpoints`' result. ``lever_arm_m`` (3,) m, sensor frame, from
    the IMU to the point the checkpoints mark; per checkpoint-to-checkpoint stride of all walks
    (K,): ``residual_before`` / ``residual_after`` m, the horizontal difference between the
    estimate's stride and the reference's with the IMU's and with the point's positions;
    ``turn_rad`` the foot's heading change over the stride; ``walk`` which input it is from."""

    lever_arm_m: np.ndarray
    residual_before: np.ndarray
    residual_after: np.ndarray
    turn_rad: np.ndarray
    walk: np.ndarray


def _stride_design(traj: Trajectory, ref: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                        np.ndarray, np.ndarray]:
    """IMU positions (K, 2), reference positions (K, 2), attitudes (K, 3, 3) and yaw (K,) rad
    at the checkpoints of ``ref`` inside the estimate's time range."""
    from .rotations import quat_to_matrix

    if isinstance(ref, Recording):
        cp = ref.truth.checkpoints if ref.truth is not None else None
    else:
        cp = ref
    if cp is None or len(cp) < 3:
        raise ValueError("lever_arm_from_checkpoints: each reference needs at least 3 "
                         "checkpoints")
    t = np.asarray(traj.t, float)
    pos = np.asarray(traj.meta.get("pos_imu", traj.pos), float)
    tc = np.asarray(cp.t, float)
    inside = (tc >= t[0]) & (tc <= t[-1])
    tc = tc[inside]
    k = np.clip(np.searchsorted(t, tc), 1, len(t) - 1)
    k -= (tc - t[k - 1]) < (t[k] - tc)
    p = np.column_stack([np.interp(tc, t, pos[:, i]) for i in range(2)])
    R = quat_to_matrix(np.asarray(traj.quat_wxyz, float)[k])
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return p, np.asarray(cp.pos, float)[inside, :2], R, yaw, k


def lever_arm_from_checkpoints(walks: Any, *, f_scale: float = 0.05, prior_m: float = 0.3,
                               iterations: int = 5,
                               lever_arm_m: Any = None) -> LeverArmFit:
    """One lever arm (sensor frame) between an IMU and the point its checkpoints mark, fitted
    to the strides between consecutive checkpoints of one or more walks of one mounting.

    A point fixed on the foot at ``r`` from the IMU moves by ``Δp + (R₂ − R₁) r`` over a
    stride in which the IMU moves ``Δp`` and the foot's attitude goes from ``R₁`` to ``R₂``: on a
    straight stride the two agree, through a turn they differ by up to ``2 |r_h|``. Each walk
    is rotated about its start onto its checkpoints (``start_yaw``, refitted with the point
    after each of ``iterations`` passes); ``r`` minimises a robust (soft-L1, scale ``f_scale``
    m) sum over all strides of ``|Δp + (R₂ − R₁) r − Δg|`` (horizontal), so a few strides the
    two measurements disagree on by far more than any lever (a bad checkpoint) do not set it.
    A component the strides do not observe (along the vertical when every stance is level)
    is held near 0 by a prior of ``prior_m`` m (a point on a foot), weighed as one stride
    measured to 5 cm.

    Args:
        walks: sequence of ``(trajectory, reference)``: a foot :class:`Trajectory` (its
            ``meta["pos_imu"]`` is used when it was tracked with a lever arm) and a
            :class:`~strapdown.Recording` with ``truth.checkpoints`` or a ``Checkpoints``.
        f_scale: m, where the loss turns from quadratic to linear.
        prior_m: m, 1-σ of the zero-mean prior on each component.
        iterations: alignment / fit passes.
        lever_arm_m: (3,) m: no fit, the residuals of this lever (e.g. one fitted on other
            walks, to score it on a held-out one).

    Returns:
        :class:`LeverArmFit`. To score a walk honestly, fit on the *other* walks.
    """
    from scipy.optimize import least_squares

    parts = [_stride_design(tr, ref) for tr, ref in walks]
    if not parts:
        raise ValueError("lever_arm_from_checkpoints: no walks given")
    r = np.zeros(3)

    def strides(r_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        res, mats = [], []
        for p, g, R, _, _ in parts:
            pt = p + (R @ r_)[:, :2]
            th = _yaw_fit(pt - pt[0], g - g[0])
            rz = _rz(th)[:2, :2]
            dp = np.diff(p, axis=0) @ rz.T
            A = np.einsum("ij,kjl->kil", rz, (R[1:] - R[:-1])[:, :2, :])
            res.append(dp - np.diff(g, axis=0))
            mats.append(A)
        return np.concatenate(res), np.concatenate(mats)

    if lever_arm_m is not None:
        r = np.asarray(lever_arm_m, float).reshape(3)
    else:
        w = 0.05 / prior_m  # the prior weighs as one stride measured to 5 cm
        for _ in range(max(1, iterations)):
            res, A = strides(r)
            r = least_squares(lambda x, res=res, A=A: np.r_[(res + A @ x).ravel(), w * x], r,
                              loss="soft_l1", f_scale=f_scale).x
    res, A = strides(r)
    turn = np.concatenate([np.angle(np.exp(1j * np.diff(y))) for *_, y, _ in parts])
    walk = np.concatenate([np.full(len(q[0]) - 1, i) for i, q in enumerate(parts)])
    return LeverArmFit(lever_arm_m=r, residual_before=np.linalg.norm(res, axis=1),
                       residual_after=np.linalg.norm(res + A @ r, axis=1), turn_rad=turn,
                       walk=walk)
