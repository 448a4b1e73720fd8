"""Why mekf (6-D) loses to Madgwick as the hand-held PDR's attitude filter on the IPIN phone walks:
the round-17 diagnosis table.

For each IPIN 2023 track-3 walk in ../shared/data/ipin2023_t3, with the PDR's own inputs (the
gyroscope minus the PDR's still-stretch bias, no magnetometer):

1. PDR 75th-percentile checkpoint error (m) with Madgwick, mekf, mekf with its bias frozen at
   zero (``bias_init_dps=1e-6, bias_rw_dps_rts=0``), mekf without scale states
   (``gyro_scale_init=0``), and two hybrids that split mekf's loss into heading and tilt: mekf's
   attitude turned about the vertical onto Madgwick's y-axis azimuth ("mekf tilt + M heading")
   and the reverse ("M tilt + mekf heading").
2. Where mekf's heading goes (per-sample stepping of ``strapdown.orientation.Mekf``): the
   still-stretch bias the PDR removes (°/s), the fraction of samples mekf calls rest, mekf's final
   bias component about the vertical (°/s) and the heading it integrates to (°), the sum of the
   heading corrections its accelerometer updates make (the vertical component of the nav-frame
   correction between the filter's own gyro prediction and its output, °), and mekf's y-axis
   azimuth minus Madgwick's at the end (°).
3. Against the phone's own magnetometer-aided orientation (Android rotation vector, an
   independent heading reference that does not drift): the slope (°/s) of each filter's y-axis
   azimuth minus the phone's after the first 40 s (the waving start), and the RMS (°) left after
   removing that line (what the PDR's linear magnetometer drift fit cannot remove).

Run: ``python bench/mekf_phone.py`` (~10 s). Uses private PDR helpers (``_rest_bias``,
``_pointing``) so that the filters see exactly what ``track_handheld`` gives them.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.orientation import Mekf
from strapdown.pdr import checkpoint_errors, track_handheld
from strapdown.pdr.heading import _pointing
from strapdown.pdr.inputs import _rest_bias
from strapdown.rotations import quat_multiply

IPIN = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ipin2023_t3"
FROZEN = {"bias_init_dps": 1e-6, "bias_rw_dps_rts": 0.0}
SKIP_S = 40.0  # the logs start with ~30 s of waving


def _about_up(angle: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) of rotations by ``angle`` (N,) rad about the navigation vertical."""
    z = np.zeros_like(angle)
    return np.column_stack([np.cos(angle / 2), z, z, np.sin(angle / 2)])


def _p75(rec, **kw) -> float:
    r = track_handheld(rec, **kw)
    return float(np.percentile(checkpoint_errors(rec, r.pos, r.floor, rotate=False), 75))


def _mekf_heading_budget(t: np.ndarray, gyr: np.ndarray, acc: np.ndarray):
    """Step mekf (6-D) and return (quaternions, bias, rest flags, Σ heading corrections rad,
    ∫ vertical bias rad)."""
    m = Mekf()
    n = len(t)
    q = np.zeros((n, 4))
    b = np.zeros((n, 3))
    s = np.zeros((n, 3))
    dts = np.diff(t, prepend=t[0] - np.median(np.diff(t)))
    for k in range(n):
        q[k] = m.update(gyr[k], acc[k], None, float(dts[k]))
        b[k], s[k] = m.gyro_bias, m.gyro_scale
    dt = dts[1:]
    w = (gyr[1:] - b[:-1]) * (1.0 + s[:-1])
    rq = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    pred = rq[:-1] * Rotation.from_rotvec(w * dt[:, None])
    corr = (rq[1:] * pred.inv()).as_rotvec()
    b_up = rq.apply(b)[:, 2]
    return q, b, b_up, float(corr[:, 2].sum()), float(np.sum(b_up[:-1] * dt))


def _drift_vs_phone(t, q, phone_q, ok) -> tuple[float, float]:
    d = _pointing(q, "y") - _pointing(phone_q, "y")
    sel = ok & (t > t[0] + SKIP_S)
    dd = np.unwrap(d[sel])
    c = np.polyfit(t[sel], dd, 1)
    res = dd - np.polyval(c, t[sel])
    return float(np.degrees(c[0])), float(np.degrees(np.sqrt(np.mean(res**2))))


def main() -> int:
    files = sorted(IPIN.glob("IPIN*.txt"))
    if not files:
        print(f"IPIN walks not found in {IPIN}", file=sys.stderr)
        return 2
    t1 = ["walk", "madgwick", "mekf", "mekf b=0", "mekf no sc", "mekf tilt+M head",
          "M tilt+mekf head"]
    t2 = ["walk", "still bias °/s (x,y,z)", "rest", "b_up end °/s", "∫b_up °",
          "acc→heading °", "mekf−M az end °"]
    t3 = ["walk", "M slope °/s", "mekf slope", "M resid °", "mekf resid"]
    rows1, rows2, rows3 = [], [], []
    for f in files:
        name = f.stem.replace("IPIN2023_T3_Training", "").replace("_repetition", "r")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = sd.load(f)
            t = np.asarray(rec.t, dtype=np.float64)
            fs = 1.0 / np.median(np.diff(t))
            bias0 = _rest_bias(t, rec.gyr, rec.acc, fs)
            g = rec.gyr - bias0
            qa = sd.estimate_orientation(g, rec.acc, None, t=t, method="madgwick").quat_wxyz
            qm, _, b_up, acc_head, bias_head = _mekf_heading_budget(t, g, rec.acc)
            pa, pm = _pointing(qa, "y"), _pointing(qm, "y")
            e = [_p75(rec, orientation_method="madgwick"), _p75(rec, orientation_method="mekf"),
                 _p75(rec, orientation_method="mekf", orientation_settings=FROZEN),
                 _p75(rec, orientation_method="mekf",
                      orientation_settings={"gyro_scale_init": 0.0}),
                 _p75(rec, orientation=quat_multiply(_about_up(pa - pm), qm)),
                 _p75(rec, orientation=quat_multiply(_about_up(pm - pa), qa))]
            rest = sd.estimate_orientation(g, rec.acc, None, t=t, method="mekf").rest
        rows1.append([name] + [f"{v:.2f}" for v in e])
        rows2.append([name, " ".join(f"{v:+.2f}" for v in np.degrees(bias0)),
                      f"{np.mean(rest):.3f}", f"{np.degrees(b_up[-1]):+.3f}",
                      f"{-np.degrees(bias_head):+.1f}", f"{np.degrees(acc_head):+.1f}",
                      f"{np.degrees(pm[-1] - pa[-1]):+.1f}"])
        phone = rec.truth.extra["phone_quat_wxyz"]
        ok = np.asarray(rec.truth.extra["phone_quat_valid"], bool)
        sa, ra = _drift_vs_phone(t, qa, phone, ok)
        sm, rm = _drift_vs_phone(t, qm, phone, ok)
        rows3.append([name, f"{sa:+.3f}", f"{sm:+.3f}", f"{ra:.1f}", f"{rm:.1f}"])

    def show(title, head, rows):
        w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
        print(title)
        print("  ".join(h.rjust(w[i]) if i else h.ljust(w[i]) for i, h in enumerate(head)))
        for r in rows:
            print("  ".join(v.rjust(w[i]) if i else v.ljust(w[i]) for i, v in enumerate(r)))
        print()

    show("1. PDR p75 checkpoint error, m (M = Madgwick; hybrids split the loss)", t1, rows1)
    show("2. mekf 6-D heading budget (PDR inputs; ∫b_up = heading the vertical bias turns, "
         "acc→heading = Σ heading corrections of the accelerometer updates)", t2, rows2)
    show(f"3. y-axis azimuth minus the phone's rotation vector after {SKIP_S:g} s: slope and "
         "detrended RMS", t3, rows3)
    print(f"strapdown {sd.__version__}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
