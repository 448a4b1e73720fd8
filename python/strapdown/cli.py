"""The ``strapdown`` command line: builds the parser from :mod:`strapdown.commands` and turns
errors into a message and a non-zero exit status."""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from .commands import (
    bench,
    calibrate,
    demo,
    fuse,
    info,
    orient,
    record,
    simulate,
    stream,
    track,
)
from .commands import eval as eval_cmd
from .commands._common import os_message

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS = (demo, info, calibrate, orient, track, eval_cmd, fuse, stream, record, simulate, bench)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="strapdown",
        description="Raw 9-DoF IMU readings to orientation and trajectories, with evaluation.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"strapdown {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for cmd in COMMANDS:
        cmd.register(sub)
    return p


def _format_warning(message, category, filename, lineno, line=None) -> str:
    # A user of the command line needs what was repaired, not our source line.
    return f"strapdown: {category.__name__}: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit status: 0 done, 1 refused (e.g. a calibration the
    data cannot support), 2 bad input or an unwritable output (one line on stderr), 3 an
    internal error (one line; set STRAPDOWN_DEBUG=1 for the traceback), 130 interrupted."""
    args = build_parser().parse_args(argv)
    saved, warnings.formatwarning = warnings.formatwarning, _format_warning
    where = f"strapdown {args.command}"
    try:
        return args.func(args)
    except OSError as exc:
        print(f"{where}: error: {os_message(exc)}", file=sys.stderr)
        return 2
    except ValueError as exc:
        # ReadError is a ValueError: the message already names the file and line.
        print(f"{where}: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError as exc:
        print(f"{where}: error: not enough memory ({exc or 'the input is too large'})",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if os.environ.get("STRAPDOWN_DEBUG"):
            raise
        print(f"{where}: internal error (a bug; please report it with the command line): "
              f"{type(exc).__name__}: {exc}. Set STRAPDOWN_DEBUG=1 for the traceback.",
              file=sys.stderr)
        return 3
    finally:
        warnings.formatwarning = saved


if __name__ == "__main__":
    sys.exit(main())
