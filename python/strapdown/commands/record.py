"""``strapdown record SRC -o out.csv``: a device stream to strapdown CSV, with a summary of
what was received and what was lost. Also the source arguments ``stream`` shares."""

from __future__ import annotations

import argparse
import sys

from ._common import check_output, positive

#: Seconds ``record --simulate`` records without --duration/--samples.
SIMULATE_DEFAULT_S = 60.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record a device stream (serial, file, TCP, stdin) as CSV")
    add_source_args(p)
    p.add_argument("-o", "--output", required=True,
                   help="CSV to write (one per sensor as NAME.K.csv when several), with the "
                        "host receive times beside it as NAME.host.csv")
    p.set_defaults(func=run)


def recorder(sensor: int | None):
    """A :class:`~strapdown.devices.Recorder` keeping ``sensor`` (None: all) that also notes
    every sensor index the stream carried, so that a --sensor the board does not have is told
    apart from a stream that decoded to nothing (see :func:`nothing_decoded`)."""
    import numpy as np

    from ..devices import Recorder

    class _Noting(Recorder):
        def __init__(self, sensors: set[int] | None) -> None:
            super().__init__(sensors)
            self.seen: set[int] = set()

        def add(self, chunk, host_time):
            if len(chunk):
                self.seen.update(np.unique(chunk.samples["sensor"]).tolist())
            return super().add(chunk, host_time)

    return _Noting(None if sensor is None else {sensor})


def nothing_decoded(src_name: str, rec, n_bytes: int, sensor: int | None) -> str:
    """Why no recording came out of a stream: the --sensor is not on the board, or nothing
    decoded at all."""
    seen = sorted(getattr(rec, "seen", set()))
    if sensor is not None and seen:
        return (f"{src_name}: no samples of sensor {sensor} (--sensor); the stream holds "
                f"sensor{'s' if len(seen) > 1 else ''} {', '.join(map(str, seen))}")
    return (f"{src_name}: no sample frame decoded ({n_bytes} bytes read); is it a strapdown "
            f"stream (docs/stream_protocol.md) at the right baud rate?")


def run(args: argparse.Namespace) -> int:
    from ..devices.recorder import StreamSummary, run_session, write_recordings

    check_output(args.output, "recording CSV")
    src = open_from_args(args, realtime=False)
    rec = recorder(args.sensor)
    print(f"recording {src.name} (Ctrl-C to stop)", file=sys.stderr)
    with src:
        stopped, dec = run_session(src, recorder=rec, duration=args.duration,
                                   samples=args.samples)
    summary = StreamSummary(stats=dec.stats, truncated_bytes=dec.pending, stopped=stopped,
                            live=src.live)
    recs = rec.recordings(duration=args.duration, samples=args.samples, summary=summary)
    for line in summary.lines():
        print(line)
    if not recs:
        raise ValueError(nothing_decoded(src.name, rec, dec.stats["bytes"], args.sensor)
                         + " (nothing written)")
    for p in write_recordings(recs, args.output, summary):
        print(f"wrote {p}")
    if summary.lost:
        print("warning: data was lost or damaged on the way (see above)", file=sys.stderr)
    return 0

def add_source_args(p: argparse.ArgumentParser) -> None:
    from ..simulate import IMU_MODELS

    p.add_argument("source", nargs="?", metavar="SRC",
                   help="serial port (/dev/ttyACM0, COM3, serial:PORT; needs pyserial), a file "
                        "of raw stream bytes, tcp://HOST:PORT, or - for stdin")
    p.add_argument("--simulate", metavar="MODEL", choices=sorted(IMU_MODELS),
                   help="no hardware: stream the simulator's MODEL instead of SRC ("
                        + ", ".join(sorted(IMU_MODELS)) + "); stream runs it in real time "
                        f"until Ctrl-C, record takes {SIMULATE_DEFAULT_S:g} s unless "
                        "--duration/--samples say otherwise")
    p.add_argument("--baud", type=int, default=460800,
                   help="serial baud rate (default 460800; USB CDC ignores it)")
    p.add_argument("--duration", type=positive, metavar="S",
                   help="stop after S s of device time")
    p.add_argument("--samples", type=_count, metavar="N",
                   help="stop after N samples of every sensor kept")
    p.add_argument("--sensor", type=_sensor, metavar="K",
                   help="keep only sensor index K of a board with several IMUs")
    p.add_argument("--seed", type=int, default=0, help="--simulate: random seed (default 0)")


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of samples, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1 sample, got {n}")
    return n


def _sensor(text: str) -> int:
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a sensor index 0..255, got {text!r}") from None
    if not 0 <= k <= 255:
        raise argparse.ArgumentTypeError(f"expected a sensor index 0..255, got {k}")
    return k


def open_from_args(args: argparse.Namespace, *, realtime: bool):
    """The source the arguments name (ValueError when none or both are given)."""
    from ..devices import SimulatedSource, open_source

    if args.simulate and args.source:
        raise ValueError(f"give SRC or --simulate, not both (SRC {args.source!r})")
    if args.simulate:
        # Live, the simulator runs until Ctrl-C; recorded as fast as it comes, it needs an end.
        unbounded = realtime or args.duration or args.samples
        return SimulatedSource(args.simulate, seed=args.seed,
                               duration=None if unbounded else SIMULATE_DEFAULT_S,
                               realtime=realtime, sensor=args.sensor or 0)
    if not args.source:
        raise ValueError("no source: give SRC (serial port, file, tcp://HOST:PORT or -) or "
                         "--simulate MODEL")
    return open_source(args.source, baud=args.baud)
