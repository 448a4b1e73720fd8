"""``strapdown stream SRC``: the live view — the error-state filter stepped per sample, with
roll/pitch/yaw, the rest and magnetic-disturbance flags and the loss counters a few times a
second; Ctrl-C ends with the summary. ``--foot`` also steps :class:`strapdown.FootTracker` (a
foot-mounted board) and adds its position and stance to each line and the distance walked to
the summary."""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from typing import TYPE_CHECKING, TextIO

import numpy as np

from ._common import positive
from .record import add_source_args, open_from_args

if TYPE_CHECKING:
    from ..devices import Decoder
    from ..navigation import FootTracker
    from ..orientation import Mekf


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stream", help="live orientation from a device stream (text view)")
    add_source_args(p)
    p.add_argument("--every", type=positive, default=0.25, metavar="S",
                   help="print a line every S s of device time (default 0.25)")
    p.add_argument("-o", "--output", help="also record the stream to this CSV")
    p.add_argument("--foot", action="store_true",
                   help="the board is on a foot: also track its position (zero-velocity INS)")
    p.set_defaults(func=run)


class FootView:
    """Steps :class:`strapdown.FootTracker` per sample of the live view's sensor.

    The tracker's rate is the info frame's nominal rate (``infos[sensor]["rate_hz"]``, the
    recorder's dict, read when the first sample arrives); without one, the first
    :attr:`RATE_SAMPLES` samples are held and the rate is 1 / their median interval.

    Args:
        infos: the info frames seen so far by sensor index (``Recorder.infos``; None: none).
    """

    #: Samples held to measure the rate when no info frame gave it.
    RATE_SAMPLES = 16

    def __init__(self, infos: dict[int, dict] | None = None) -> None:
        self.infos = {} if infos is None else infos
        self.tracker: FootTracker | None = None
        self.rate_hz: float | None = None
        self.rate_from = ""
        self.distance_m = 0.0
        self._held: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._t_prev: float | None = None
        self._pos_prev = np.zeros(3)
        self._time_back = 0

    def add(self, sensor: int, t: float, gyr: np.ndarray, acc: np.ndarray) -> None:
        """One sample: device time ``t`` s, ``gyr`` (3,) rad/s, ``acc`` (3,) m/s² (non-finite
        values are held by the tracker)."""
        if self.tracker is None:
            if self.rate_hz is None:
                rate = self.infos.get(sensor, {}).get("rate_hz")
                if isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0:
                    self._start(float(rate), "the info frame")
            self._held.append((t, np.array(gyr, float), np.array(acc, float)))
            if self.tracker is None and len(self._held) >= self.RATE_SAMPLES:
                self._start_from_intervals()
            if self.tracker is not None:
                held, self._held = self._held, []
                for sample in held:
                    self._step(*sample)
            return
        self._step(t, gyr, acc)

    def _start(self, rate: float, source: str) -> None:
        from ..navigation import FootTracker

        self.rate_hz, self.rate_from = rate, source
        self.tracker = FootTracker(rate)

    def _start_from_intervals(self) -> bool:
        dt = np.diff([h[0] for h in self._held])
        dt = dt[dt > 0]
        if not len(dt):
            return False
        self._start(1.0 / float(np.median(dt)),
                    f"the median interval of the first {len(self._held)} samples")
        return True

    def _step(self, t: float, gyr: np.ndarray, acc: np.ndarray) -> None:
        dt = None if self._t_prev is None else t - self._t_prev
        if dt is not None and not dt > 0:
            # A device restart or a clock fault: the tracker needs an increasing time.
            self._time_back += 1
            warnings.warn(f"stream --foot: device time went from {self._t_prev:.6f} s to "
                          f"{t:.6f} s: the tracker assumes the nominal 1/{self.rate_hz:g} Hz "
                          "interval for this sample", stacklevel=2)
            dt = None
        self._t_prev = t
        # Only called once _start made the tracker (add, finish).
        assert self.tracker is not None
        pos = self.tracker.update(gyr, acc, dt)
        self.distance_m += float(np.linalg.norm(pos - self._pos_prev))
        self._pos_prev = pos

    def label(self) -> str:
        """The part of a printed line: position E N U m and the stance, or initialising."""
        ft = self.tracker
        if ft is None or not ft.initialised:
            return "  foot initialising"
        e, n, u = ft.pos
        return f"  pos {e:8.3f} {n:8.3f} {u:8.3f} m  stance {'yes' if ft.stance else 'no '}"

    def finish(self) -> list[str]:
        """Ends the start-up with what came (a stream that ended early) and returns the
        summary lines: distance walked (path length of the positions, m) and final position."""
        if self.tracker is None and self._held:
            started = self._start_from_intervals()
            held, self._held = self._held, []
            if not started:
                return [f"foot: {len(held)} sample(s) cannot tell the rate (no info frame): "
                        "not tracked"]
            for sample in held:
                self._step(*sample)
        if self.tracker is None:
            return ["foot: no sample: not tracked"]
        self.tracker.flush()
        pos = self.tracker.pos
        self.distance_m += float(np.linalg.norm(pos - self._pos_prev))
        self._pos_prev = pos
        if not self.tracker.initialised:
            return ["foot: the tracker never started (no finite sample)"]
        e, n, u = pos
        back = (f", {self._time_back} sample(s) with device time going back"
                if self._time_back else "")
        return [f"foot: walked {self.distance_m:.3f} m, final position E {e:.3f} N {n:.3f} "
                f"U {u:.3f} m (rate {self.rate_hz:.3f} Hz from {self.rate_from}{back})"]


class LiveView:
    """Steps :class:`strapdown.orientation.Mekf` per sample of one sensor and prints a line
    every ``every`` s of device time to ``out`` (default: sys.stdout at the time); with
    ``foot`` (a :class:`FootView`) the same samples also step the foot tracker."""

    def __init__(self, every: float, out: TextIO | None = None, sensor: int | None = None,
                 foot: FootView | None = None):
        self.every, self.out, self.sensor, self.foot = every, out, sensor, foot
        self.filter: Mekf | None = None
        self.t_prev: float | None = None
        self.next_print: float | None = None
        self.lines = 0
        self.decoder: Decoder | None = None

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
            if self.foot is not None:
                self.foot.add(self.sensor, t, part["gyr"][i], part["acc"][i])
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

    def _print(self, t: float, q: np.ndarray | None) -> None:
        from ..rotations import quat_to_euler

        f = self.filter
        assert f is not None  # only __call__ prints, after making the filter
        loss = ""
        if self.decoder is not None:
            s = self.decoder.stats
            loss = f"  dropped {s['dropped']}  crc {s['crc_errors']}"
        foot = self.foot.label() if self.foot is not None else ""
        if q is None:
            print(f"t {t:10.3f} s  initialising{foot}{loss}", file=self.out or sys.stdout,
                  flush=True)
        else:
            r, p, y = np.degrees(quat_to_euler(q, warn=False))
            mag = "disturbed" if f.mag_disturbed else "ok"
            print(f"t {t:10.3f} s  roll {r:7.2f}°  pitch {p:7.2f}°  yaw {y:7.2f}°  "
                  f"rest {'yes' if f.rest else 'no '}  mag {mag}{foot}{loss}",
                  file=self.out or sys.stdout, flush=True)
        self.lines += 1


def run(args: argparse.Namespace) -> int:
    from ..devices import Decoder
    from ..devices.recorder import StreamSummary, run_session, write_recordings
    from ._common import check_output
    from .record import nothing_decoded, recorder

    if args.output:
        check_output(args.output, "recording CSV")
    src = open_from_args(args, realtime=True)
    rec = recorder(args.sensor)
    view = LiveView(args.every, sensor=args.sensor,
                    foot=FootView(rec.infos) if args.foot else None)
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
    if view.foot is not None:
        for line in view.foot.finish():
            print(line)
    if args.output and recs:
        for p in write_recordings(recs, args.output, summary):
            print(f"wrote {p}")
    if not recs:
        why = nothing_decoded(src.name, rec, dec.stats["bytes"], args.sensor)
        print(f"strapdown stream: {why}", file=sys.stderr)
        return 2
    return 0
