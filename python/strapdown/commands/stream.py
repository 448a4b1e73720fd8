"""``strapdown stream SRC``: the live view — the error-state filter stepped per sample, with
roll/pitch/yaw, the rest and magnetic-disturbance flags and the loss counters a few times a
second; Ctrl-C ends with the summary."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ._common import positive
from .record import add_source_args, open_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stream", help="live orientation from a device stream (text view)")
    add_source_args(p)
    p.add_argument("--every", type=positive, default=0.25, metavar="S",
                   help="print a line every S s of device time (default 0.25)")
    p.add_argument("-o", "--output", help="also record the stream to this CSV")
    p.set_defaults(func=run)


class LiveView:
    """Steps :class:`strapdown.orientation.Mekf` per sample of one sensor and prints a line
    every ``every`` s of device time to ``out`` (default: sys.stdout at the time)."""

    def __init__(self, every: float, out=None, sensor: int | None = None):
        self.every, self.out, self.sensor = every, out, sensor
        self.filter = None
        self.t_prev: float | None = None
        self.next_print: float | None = None
        self.lines = 0
        self.decoder = None

    def __call__(self, got: dict[int, dict[str, np.ndarray]]) -> None:
        from ..orientation import Mekf

        if self.sensor is None:
            self.sensor = min(got)
        part = got.get(self.sensor)
        if part is None:
            return
        if self.filter is None:
            # The firmware streams raw sensor output, as the recorded file says
            # (meta["gyr_calibrated"] False): the same bias prior live.
            self.filter = Mekf(rate=100.0, gyro_calibrated=False)
        for i in range(len(part["t"])):
            t = float(part["t"][i])
            dt = None if self.t_prev is None else t - self.t_prev
            self.t_prev = t
            mag = part["mag"][i] if part["has_mag"][i] else None
            vals = [part["gyr"][i], part["acc"][i]] + ([mag] if mag is not None else [])
            if not all(np.isfinite(v).all() for v in vals):
                continue  # counted in the summary; the filter skips it
            q = self.filter.update(part["gyr"][i], part["acc"][i], mag,
                                   dt if dt and dt > 0 else None)
            if self.next_print is None:
                self.next_print = t
            if t >= self.next_print - 1e-9:
                self.next_print += self.every * max(1, np.floor((t - self.next_print)
                                                                / self.every) + 1)
                self._print(t, q)

    def _print(self, t: float, q) -> None:
        from ..rotations import quat_to_euler

        f = self.filter
        loss = ""
        if self.decoder is not None:
            s = self.decoder.stats
            loss = f"  dropped {s['dropped']}  crc {s['crc_errors']}"
        if q is None:
            print(f"t {t:10.3f} s  initialising{loss}", file=self.out or sys.stdout,
                  flush=True)
        else:
            r, p, y = np.degrees(quat_to_euler(q, warn=False))
            mag = "disturbed" if f.mag_disturbed else "ok"
            print(f"t {t:10.3f} s  roll {r:7.2f}°  pitch {p:7.2f}°  yaw {y:7.2f}°  "
                  f"rest {'yes' if f.rest else 'no '}  mag {mag}{loss}",
                  file=self.out or sys.stdout, flush=True)
        self.lines += 1


def run(args: argparse.Namespace) -> int:
    from ..devices import Decoder, Recorder
    from ..devices.recorder import StreamSummary, run_session, write_recordings
    from ._common import check_output

    if args.output:
        check_output(args.output, "recording CSV")
    src = open_from_args(args, realtime=True)
    rec = Recorder(None if args.sensor is None else {args.sensor})
    view = LiveView(args.every, sensor=args.sensor)
    view.decoder = Decoder()
    print(f"streaming {src.name} (Ctrl-C to stop)", file=sys.stderr)
    with src:
        stopped, dec = run_session(src, recorder=rec, decoder=view.decoder,
                                   duration=args.duration, samples=args.samples,
                                   on_samples=view)
    summary = StreamSummary(stats=dec.stats, truncated_bytes=dec.pending, stopped=stopped,
                            live=src.live)
    recs = rec.recordings(duration=args.duration, samples=args.samples, summary=summary)
    for line in summary.lines():
        print(line)
    if args.output and recs:
        for p in write_recordings(recs, args.output, summary):
            print(f"wrote {p}")
    if not recs:
        print(f"strapdown stream: no sample frame decoded from {src.name}", file=sys.stderr)
        return 2
    return 0
