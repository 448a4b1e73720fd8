"""Magnetometer calibration: min/max centring (seed eq 3.26), the report's 2-D rotate–scale–
rotate soft iron (eq 3.27–3.32), and a checked 3-D ellipsoid fit (Li & Griffiths 2004, refined
by least squares, jointly with the accelerometer when given).

Every result maps ``corrected = soft_iron @ (raw − hard_iron)`` (µT).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from ._common import CalibrationError, CalibrationWarning, clean_triad, companion_triad

#: Equal-area cells of the coverage map: bands equal in z × sectors in longitude.
BANDS, SECTORS = 5, 10
#: The samples' smallest/largest spread ratio below which they are taken as planar.
THIN = 0.02
#: Coverage below which the 3-D fit is not trusted.
MIN_COVERAGE = 0.3
#: Largest 1σ of the fit (hard iron as a share of the field, soft-iron elements) still trusted.
MAX_HARD_SD = 0.02
MAX_SOFT_SD = 0.02
#: Largest spread of the samples (1σ along their main axis) as a share of their median norm
#: below which the sensor was hardly turned: ±1° of wobble, not a calibration motion.
MIN_TURN = 0.02
#: Share of the 10 in-plane sectors (36° each) that planar samples must reach; min/max and
#: the 2-D fits centre a partial arc off its true centre.
MIN_ARC = 0.9


@dataclass
class MagCalibration:
    """``corrected = soft_iron @ (raw − hard_iron)``; ``hard_iron`` (3,) µT, ``soft_iron``
    (3,3), ``field_strength`` µT (the corrected norm), ``valid_3d`` whether the result holds
    in every attitude (False: ``level_only`` results for level motion, or a 3-D fit the
    checks do not trust), ``coverage`` 0–1 the share of equal-area sphere cells holding
    corrected samples, ``residual_rms`` µT RMS of ``|corrected| − field_strength``,
    ``dip_deg`` the field's dip from the joint fit with the accelerometer (else None),
    ``hard_iron_std`` µT the largest 1σ of the hard iron from the fit's covariance."""

    hard_iron: np.ndarray
    soft_iron: np.ndarray
    field_strength: float
    valid_3d: bool
    coverage: float
    method: str
    residual_rms: float
    n_samples: int
    level_only: bool = False
    dip_deg: float | None = None
    coverage_counts: np.ndarray | None = None
    hard_iron_std: float | None = None
    notes: list[str] = field(default_factory=list)

    def apply(self, mag) -> np.ndarray:
        """Corrected field (N,3) µT from raw readings (N,3) µT."""
        m = np.asarray(mag, dtype=np.float64)
        return (m - self.hard_iron) @ self.soft_iron.T

    @property
    def quality(self) -> dict:
        return {"valid_3d": self.valid_3d, "level_only": self.level_only,
                "coverage": self.coverage, "residual_rms_uT": self.residual_rms,
                "field_strength_uT": self.field_strength, "samples": self.n_samples,
                "dip_deg": self.dip_deg, "hard_iron_std_uT": self.hard_iron_std,
                "notes": list(self.notes)}

    def parameters(self) -> dict:
        p = {"hard_iron": (self.hard_iron, "uT"), "soft_iron": (self.soft_iron, "1"),
             "field_strength": (self.field_strength, "uT")}
        if self.dip_deg is not None:
            p["dip"] = (self.dip_deg, "deg")
        return p


def coverage_of(directions) -> tuple[float, np.ndarray]:
    """Share of the 50 equal-area sphere cells (5 z-bands × 10 sectors) holding at least one
    of ``directions`` (N,3), and the (5,10) counts. Non-finite rows raise
    :class:`CalibrationError` (they would count as no cell, silently)."""
    d = np.ascontiguousarray(directions, dtype=np.float64)
    if d.ndim == 2 and not np.isfinite(d).all():
        bad = int(np.flatnonzero(~np.isfinite(d).all(axis=1))[0])
        raise CalibrationError(f"coverage_of: direction {bad} is not finite")
    frac, counts = _core.sphere_coverage(d, BANDS, SECTORS)
    return float(frac), np.array(counts).reshape(BANDS, SECTORS)


def _finish(m: np.ndarray, hard, soft, method: str, *, valid: bool, level_only=False,
            notes=(), dip=None, field_strength=None) -> MagCalibration:
    hard = np.asarray(hard, float)
    soft = np.asarray(soft, float)
    for what, v in (("hard iron", hard), ("soft iron", soft)):
        if not np.isfinite(v).all():
            raise CalibrationError(f"magnetometer: the {method.split(' (')[0]} result has a "
                                   f"non-finite {what} ({v.tolist()}): the samples do not "
                                   "support a fit")
    c = (m - hard) @ soft.T
    nrm = np.linalg.norm(c, axis=1)
    fs = float(np.mean(nrm)) if field_strength is None else float(field_strength)
    cov, counts = coverage_of(c)
    return MagCalibration(hard, soft, fs, valid, cov, method,
                          float(np.sqrt(np.mean((nrm - fs) ** 2))), len(m), level_only, dip,
                          counts, notes=list(notes))


def _min_max(m: np.ndarray) -> MagCalibration:
    hard = np.array(_core.mag_min_max(np.ascontiguousarray(m)))
    return _finish(m, hard, np.eye(3), "min-max (eq 3.26)", valid=False,
                   notes=["hard iron only: no soft-iron correction"])


_PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}


def _report_2d(m: np.ndarray, plane: str) -> MagCalibration:
    ax = _PLANES[plane]
    other = ({0, 1, 2} - set(ax)).pop()
    r = _core.mag_report_2d(np.ascontiguousarray(m[:, ax]))
    hard = np.zeros(3)
    hard[list(ax)] = r["offset"]
    # the axis normal to the plane is centred by min/max too (eq 3.26 on its own)
    hard[other] = 0.5 * (m[:, other].min() + m[:, other].max())
    soft = np.eye(3)
    soft[np.ix_(ax, ax)] = r["matrix"]
    return _finish(m, hard, soft, f"report 2-D {plane} (eq 3.26–3.32)", valid=False,
                   notes=[f"θ = {np.degrees(r['theta']):.2f}°, e = {r['e']:.4f}"])


def _check_motion(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Refuse samples of a sensor that was hardly turned, whatever the method; return the
    centred samples and the eigenvalues (ascending, µT²) and eigenvectors of their spread."""
    spread = m - m.mean(axis=0)
    evals, evecs = np.linalg.eigh(spread.T @ spread / len(m))
    if evals[2] <= 0 or evals[1] / evals[2] < THIN:
        raise CalibrationError(f"magnetometer: the {len(m)} samples barely move (spread "
                               f"{np.sqrt(max(evals[2], 0)):.3g} µT along one line at most): "
                               "turn the sensor through all orientations")
    raw = float(np.median(np.linalg.norm(m, axis=1)))
    # relative to the readings, not absolute: gauss or mG data must reach the units check
    if np.sqrt(evals[2]) < MIN_TURN * raw:
        raise CalibrationError(f"magnetometer: the {len(m)} samples barely move (spread "
                               f"{np.sqrt(evals[2]):.3g} µT, {100 * np.sqrt(evals[2]) / raw:.2g}"
                               f" % of the {raw:.3g} µT readings): the sensor was hardly "
                               "turned; turn it through all orientations")
    return spread, evals, evecs


def _field_error(fs: float, m: np.ndarray, spread: np.ndarray, field_range, what: str,
                 bound: str = "") -> CalibrationError:
    raw = float(np.median(np.linalg.norm(m, axis=1)))
    if field_range[0] <= raw <= field_range[1]:
        why = (f"the raw readings are {raw:.3g} µT, so the samples do not pin the {what} "
               f"down (raw-direction coverage {coverage_of(spread)[0]:.2f}) or the field "
               "changed while recording: turn the sensor through more orientations, in "
               "one place")
    else:
        why = "wrong units (gauss? mG?) or a strong local disturbance"
    return CalibrationError(f"magnetometer: fitted field strength {fs:.3g} µT is outside "
                            f"the plausible {bound}{field_range[0]:g}–{field_range[1]:g} µT: "
                            f"{why}")


def _check_result(res: MagCalibration, m: np.ndarray, spread: np.ndarray, field_range, *,
                  planar: bool, basis: np.ndarray) -> None:
    """The ellipsoid's checks for the min/max and 2-D results: finite parameters, a field
    strength within ``field_range``, and the coverage (a warning, as for the ellipsoid)."""
    name = res.method.split(" (")[0]
    fs = res.field_strength  # finite: _finish refuses non-finite parameters
    if field_range is not None:
        lo, hi = field_range
        if not planar and not (lo <= fs <= hi):
            raise _field_error(fs, m, spread, field_range, f"{name} fit")
        # planar samples show the in-plane part of the field only (any dip is possible):
        # just the upper bound holds, and a tenth of the lower one catches wrong units
        if planar and not (0.1 * lo <= fs <= hi):
            raise _field_error(fs, m, spread, (0.1 * lo, hi), f"{name} fit",
                               "in-plane ")
    if planar:
        # the arc is seen from a least-squares circle centre (Kåsa) of the raw in-plane
        # samples: from the method's own centre a half turn looks like most of a full one
        p = spread @ basis[:, 1:]  # the plane's two axes
        a = np.c_[2 * p, np.ones(len(p))]
        cx, cy, _ = np.linalg.lstsq(a, (p**2).sum(axis=1), rcond=None)[0]
        ang = np.arctan2(p[:, 1] - cy, p[:, 0] - cx)
        arc = len(np.unique(np.floor((ang + np.pi) / (2 * np.pi) * 10).clip(0, 9))) / 10
        if arc < MIN_ARC:
            warnings.warn(f"magnetometer: the planar samples cover {arc:.1f} of a full turn "
                          f"(< {MIN_ARC}): the {name} centre is biased towards the arc; "
                          "turn the sensor through full circles", CalibrationWarning,
                          stacklevel=3)
    elif res.coverage < MIN_COVERAGE:
        warnings.warn(f"magnetometer: coverage {res.coverage:.2f} is low; the {name} result "
                      "holds only near the attitudes recorded", CalibrationWarning,
                      stacklevel=3)


def _level_only(m: np.ndarray, normal: np.ndarray, why: str) -> MagCalibration:
    """2-D ellipse in the plane normal to ``normal``; the normal component is centred only."""
    normal = normal / np.linalg.norm(normal)
    e1 = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    basis = np.vstack([e1, e2, normal])  # rows: plane axes, then the normal
    p = m @ basis.T
    ell = _core.mag_ellipse_2d(np.ascontiguousarray(p[:, :2]))
    if ell is None:
        raise CalibrationError(f"magnetometer: {why}, and the samples do not trace an ellipse "
                               "in that plane either (turn the sensor through full circles)")
    s2 = np.eye(3)
    s2[:2, :2] = np.array(ell["matrix"])
    # the normal component is left as measured minus its mean: its offset is unobservable
    hard_b = np.array([*ell["center"], float(np.mean(p[:, 2]))])
    hard = basis.T @ hard_b
    soft = basis.T @ s2 @ basis
    res = _finish(m, hard, soft, "2-D ellipse (level only)", valid=False, level_only=True,
                  notes=[f"{why}: calibrated in that plane only; valid for level motion, "
                         "not when tilted"], field_strength=ell["radius"])
    res.residual_rms = float(ell["rms"])
    return res


def _turn_deg(soft: np.ndarray) -> float:
    """Angle ° of the rotation in the polar decomposition soft = R · P (P symmetric ≥ 0)."""
    u, _, vt = np.linalg.svd(soft)
    r = u @ vt
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))


def calibrate_magnetometer(mag, acc=None, *, method: str = "ellipsoid",
                           field_range: tuple[float, float] | None = (20.0, 70.0),
                           plane: str = "xy", require_3d: bool = False) -> MagCalibration:
    """Calibrate a magnetometer from samples taken while turning it.

    ``mag`` (N,3) µT; ``acc`` (N,3) m/s² at the same samples (optional): its quasi-static
    samples refine the fit jointly (the angle between gravity and the field is constant),
    which also finds the soft iron's rotation. ``method``: ``"ellipsoid"`` (checked 3-D fit),
    ``"min-max"`` (eq 3.26, hard iron only), ``"report-2d"`` (eq 3.26–3.32 on ``plane``).

    Checks of every method: a sensor hardly turned (spread below ``MIN_TURN`` of the
    readings) or a non-finite result raises :class:`CalibrationError`; a field strength
    outside ``field_range`` µT too (planar samples: the in-plane part, so only the upper bound
    and a tenth of the lower); low coverage (planar: an arc short of a full turn) warns.
    Checks of the ellipsoid: a positive-definite shape, the field's sign kept (det
    soft_iron > 0), and the fit's uncertainty. Planar or
    thin-band data gives a 2-D calibration labelled ``level_only`` (``valid_3d=False``) with
    a :class:`CalibrationWarning`, or :class:`CalibrationError` if ``require_3d``; data that
    supports no fit raises :class:`CalibrationError` with the reason. Samples whose ``mag`` or
    ``acc`` is not finite are dropped with a :class:`CalibrationWarning`.
    """
    if field_range is not None:
        try:
            lo, hi = (float(v) for v in field_range)
        except (TypeError, ValueError):
            lo = hi = float("nan")
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
            raise ValueError(f"calibrate_magnetometer: field_range must be (low, high) µT "
                             f"with 0 ≤ low < high, or None; got {field_range!r}")
    m, keep = clean_triad(mag, "mag", min_samples=10, unit="uT")
    a = None
    if acc is not None:
        a, fin = companion_triad(acc, m, "acc", "mag")
        if not fin[keep].all():
            warnings.warn(f"acc: dropped {int((~fin & keep).sum())} samples that are not "
                          "finite", CalibrationWarning, stacklevel=2)
        keep &= fin
        if keep.sum() < 10:
            raise CalibrationError(f"mag: {keep.sum()} samples of {len(m)} have finite mag "
                                   "and acc, need at least 10")
        a = a[keep]
    m = m[keep]
    if method not in ("ellipsoid", "min-max", "report-2d"):
        raise ValueError(f"calibrate_magnetometer: unknown method {method!r}; expected "
                         "'ellipsoid', 'min-max' or 'report-2d'")
    if method == "report-2d" and plane not in _PLANES:
        raise ValueError(f"plane must be 'xy', 'yz' or 'xz', got {plane!r}")
    spread, evals, evecs = _check_motion(m)
    thin = evals[0] / evals[2]
    if method != "ellipsoid":
        res = _min_max(m) if method == "min-max" else _report_2d(m, plane)
        _check_result(res, m, spread, field_range, planar=thin < THIN, basis=evecs)
        return res
    if thin < THIN:
        why = (f"the samples lie in a plane (spread ratio {thin:.4f} < {THIN}: planar or "
               "thin-band motion)")
        if require_3d:
            raise CalibrationError(f"magnetometer: {why}; a 3-D calibration needs tilted "
                                   "attitudes too")
        normal = evecs[:, 0]
        if a is not None:
            up = np.mean(a / np.linalg.norm(a, axis=1, keepdims=True), axis=0)
            if np.linalg.norm(up) > 0.9:
                normal = up  # level motion: the plane of the heading is the horizontal
        res = _level_only(m, normal, why)
        if field_range is not None and not (0.1 * lo <= res.field_strength <= hi):
            raise _field_error(res.field_strength, m, spread, (0.1 * lo, hi),
                               "level-only ellipse", "in-plane ")
        warnings.warn(f"magnetometer: {why}: returning a 2-D calibration valid only for "
                      "level motion", CalibrationWarning, stacklevel=2)
        return res
    try:
        fit = _core.mag_ellipsoid(np.ascontiguousarray(m))
    except ValueError as e:
        raise CalibrationError(f"magnetometer: {e}") from None
    notes = []
    hard, soft, fs = np.array(fit["hard_iron"]), np.array(fit["soft_iron"]), fit["field"]
    std = fit["std"]
    method_name = "ellipsoid (Li-Griffiths + least squares)"
    dip = None
    if a is not None:
        nrm = np.linalg.norm(a, axis=1)
        g = np.median(nrm)
        calm = np.abs(nrm - g) < 0.05 * g
        if calm.sum() >= 13:
            up = a[calm] / nrm[calm, None]
            mc, upc = np.ascontiguousarray(m[calm]), np.ascontiguousarray(up)
            j = _core.mag_joint(mc, upc, hard.tolist(), soft.tolist(), float(fs), 1.0)
            if j is not None and j["dot_rms"] > 0:
                # second pass weighted by the inverse noise of each residual kind
                w = (j["rms"] / j["field"]) / j["dot_rms"]
                j2 = _core.mag_joint(mc, upc, j["hard_iron"], j["soft_iron"], j["field"],
                                     float(np.clip(w, 0.1, 10.0)))
                j = j2 if j2 is not None else j
            if j is None:
                notes.append("joint fit with the accelerometer failed; symmetric fit kept")
            else:
                jsoft = np.array(j["soft_iron"])
                turn = _turn_deg(jsoft)
                if turn > 30:
                    notes.append(f"joint fit turned the field by {turn:.0f}°: rejected")
                else:
                    hard, soft, fs = np.array(j["hard_iron"]), jsoft, j["field"]
                    std = j["std"]
                    dip = float(np.degrees(np.arcsin(np.clip(-j["dot"], -1, 1))))
                    method_name = "ellipsoid + joint accelerometer fit"
                    notes.append(f"joint fit: field–gravity angle residual "
                                 f"{np.degrees(j['dot_rms']):.2f}° RMS")
        else:
            notes.append("too few quasi-static accelerometer samples for the joint fit")
    if np.linalg.det(soft) <= 0 or _turn_deg(soft) > 30:
        raise CalibrationError("magnetometer: the fit would reverse or turn the field (det "
                               f"soft_iron {np.linalg.det(soft):.3g}, rotation "
                               f"{_turn_deg(soft):.0f}°): the samples do not support a fit")
    if field_range is not None and not (field_range[0] <= fs <= field_range[1]):
        raise _field_error(fs, m, spread, field_range, "ellipsoid")
    res = _finish(m, hard, soft, method_name, valid=True, notes=notes, dip=dip,
                  field_strength=fs)
    if std is None:
        res.valid_3d = False
        res.notes.append("the fit's uncertainty could not be computed: not trusted")
    else:
        hard_sd = float(np.max(std[:3]))
        soft_sd = float(np.max(std[3:-1] if len(std) == 13 else std[3:])) * fs
        res.hard_iron_std = hard_sd
        if hard_sd > MAX_HARD_SD * fs or soft_sd > MAX_SOFT_SD:
            res.valid_3d = False
            res.notes.append(f"the samples leave the fit uncertain (hard iron ±{hard_sd:.2g} "
                             f"µT, soft iron ±{soft_sd:.2g} 1σ): not trusted in 3-D")
            warnings.warn(f"magnetometer: {res.notes[-1]}", CalibrationWarning, stacklevel=2)
    if res.coverage < MIN_COVERAGE:
        res.valid_3d = False
        res.notes.append(f"coverage {res.coverage:.2f} < {MIN_COVERAGE}: the 3-D fit is not "
                         "trusted away from the attitudes recorded")
        warnings.warn(f"magnetometer: coverage {res.coverage:.2f} is low; the 3-D fit is "
                      "marked not valid", CalibrationWarning, stacklevel=2)
    return res
