"""``strapdown simulate``: a simulated recording of one of the ready IMU models, as CSV."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ._common import check_output, non_negative, positive

#: Largest recording simulated (samples): ~1 GB of arrays, > 27 h at 100 Hz.
MAX_SAMPLES = 10_000_000
#: Building a rotation sequence grows faster than linearly in the attitudes (5000: 6 s).
MAX_POSES = 1000


def register(sub: argparse._SubParsersAction) -> None:
    from ..simulate import IMU_MODELS

    p = sub.add_parser("simulate", help="simulate an IMU recording with known truth (CSV)")
    p.add_argument("--model", default="ICM-20948", choices=sorted(IMU_MODELS),
                   help="error model (default: ICM-20948)")
    p.add_argument("--motion", default="sphere",
                   choices=["sphere", "tilt_band", "cap", "planar", "six_sides", "report_walk",
                            "report_stairs"],
                   help="motion: a rotation sequence, the six faces for accelerometer "
                        "calibration, or the report's hand-held walk loop / stairs "
                        "(default: sphere)")
    p.add_argument("--poses", type=int, default=20,
                   help=f"attitudes to turn through, 2..{MAX_POSES} (default 20)")
    p.add_argument("--hold", type=non_negative, default=2.0,
                   help="rest at each attitude, s (default 2)")
    p.add_argument("--rate", type=positive, default=100.0, help="sample rate, Hz (default 100)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("-o", "--output", default="simulated.csv",
                   help="CSV to write (default: simulated.csv here)")
    p.add_argument("--truth", metavar="CSV", help="also write the true orientation (quat_wxyz)")
    p.add_argument("--rig", action="store_true",
                   help="the report's board: LSM9DS1, ICM-20948 and BNO055 (own mounting, "
                        "clock offset) plus a 60 Hz camera; writes OUTPUT_<model>.csv per IMU "
                        "and OUTPUT_camera.tum")
    p.set_defaults(func=run)


def six_sides() -> np.ndarray:
    """The six faces up (+x, −x, +y, −y, +z, −z up), as sensor → ENU quaternions."""
    h = np.sqrt(0.5)
    return np.array([[h, 0, -h, 0], [h, 0, h, 0], [h, h, 0, 0], [h, -h, 0, 0],
                     [1, 0, 0, 0], [0, 1, 0, 0]], float)


def run(args: argparse.Namespace) -> int:
    import strapdown as sd
    from strapdown.simulate import Motion

    if not 2 <= args.poses <= MAX_POSES and args.motion != "six_sides":
        raise ValueError(f"--poses {args.poses}: expected 2 to {MAX_POSES} attitudes")
    if args.rig and args.truth:
        raise ValueError("--truth with --rig: each IMU's truth and the camera poses are "
                         "written already (OUTPUT_camera.tum)")
    outs = _rig_outputs(args.output) if args.rig else [Path(args.output)]
    for o in outs:
        check_output(o, "simulated TUM" if o.suffix == ".tum" else "simulated CSV")
    if args.truth:
        check_output(args.truth, "truth CSV")
    if args.motion == "six_sides":
        motion = Motion.static_poses(six_sides(), hold=args.hold)
    elif args.motion in ("report_walk", "report_stairs"):
        motion = getattr(Motion, args.motion)(rest_s=args.hold)
    else:
        motion = Motion.rotation_sequence(args.motion, args.poses, hold=args.hold,
                                          seed=args.seed)
    n = motion.duration * args.rate
    if not n <= MAX_SAMPLES:
        raise ValueError(f"--rate {args.rate:g} Hz over {motion.duration:.6g} s of motion is "
                         f"{n:.3g} samples; at most {MAX_SAMPLES:.0e} are simulated (lower "
                         f"--rate, --hold or --poses)")
    if args.rig:
        return _write_rig(motion, args.rate, args.seed, outs)
    rec = sd.simulate(motion, args.model, args.rate, seed=args.seed)
    out = sd.write_csv(rec, Path(args.output),
                       comments={"simulated": f"{args.model}, {motion.name}, seed {args.seed}"})
    print(f"wrote {out}: {rec}")
    if args.truth:
        assert rec.truth is not None and rec.truth.quat_wxyz is not None  # exact, simulated
        np.savetxt(args.truth, np.column_stack([rec.t, rec.truth.quat_wxyz]), delimiter=",",
                   header="t (s),quat_w,quat_x,quat_y,quat_z", comments="", fmt="%.12g")
        print(f"wrote {args.truth}: true orientation sensor→ENU")
    return 0


#: The report's three IMUs, as ``--rig`` simulates them.
RIG_MODELS = ("LSM9DS1", "ICM-20948", "BNO055")


def _rig_outputs(output: str) -> list[Path]:
    o = Path(output)
    stem = o.with_suffix("")
    return [stem.with_name(f"{stem.name}_{m}.csv") for m in RIG_MODELS] + [
        stem.with_name(f"{stem.name}_camera.tum")]


def _write_rig(motion, rate: float, seed: int, outs: list[Path]) -> int:
    import strapdown as sd

    rig = sd.simulate_rig(motion, RIG_MODELS, rate=rate, seed=seed)
    for rec, out in zip(rig.imus, outs, strict=False):
        i = rec.meta["rig_index"]
        sd.write_csv(rec, out, comments={
            "simulated": f"{rec.sensor} on the report's board, {motion.name}, seed {seed}",
            "mounting_wxyz (IMU -> board)": " ".join(f"{v:.9g}" for v in rig.mounting_wxyz[i]),
            "clock_offset_s": f"{rig.clock_offset_s[i]:.9g}"})
        print(f"wrote {out}: {rec}")
    sd.write_tum(outs[-1], rig.camera_t, rig.camera.pos, rig.camera.quat_wxyz)
    print(f"wrote {outs[-1]}: camera poses board -> ENU at {rig.camera.extra['rate_hz']:g} Hz "
          f"(noise {rig.camera.extra['pos_noise_m'] * 1e3:g} mm, "
          f"{rig.camera.extra['ang_noise_deg']:g}°)")
    return 0
