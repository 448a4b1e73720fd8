"""``strapdown info FILE...``: what a recording holds — format, time base, sensor levels,
invalid samples, the reader's repairs and its ground truth — before anything is computed."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from typing import Any

from ._common import add_load_options, load_options, recording_files


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="what a recording holds: format, rate, gaps, sensor "
                       "levels, repairs, ground truth")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="recordings or trajectories (any format strapdown.load reads), or "
                   "folders of them")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object per file (a list), SI units in the key names")
    add_load_options(p)
    p.set_defaults(func=run)


def _unit(item: dict) -> str:
    return f"   [file: {item['file_unit']}]" if item.get("file_unit") else ""


def _time_line(tb: dict[str, Any]) -> str:
    line = f"{tb['samples']} samples over {tb['duration_s'] or 0:.2f} s"
    if tb.get("rate_hz"):
        line += (f", {tb['rate_hz']:.4g} Hz (intervals {1e3 * tb['interval_min_s']:.3g}–"
                 f"{1e3 * tb['interval_max_s']:.3g} ms, jitter "
                 f"{round(1e3 * tb['interval_jitter_s'], 6):.2g} ms)")
    if tb.get("gaps"):
        line += (f"; {tb['gaps']} gap{'s' if tb['gaps'] > 1 else ''}, largest "
                 f"{tb['largest_gap_s']:.3g} s at {tb['largest_gap_at_s']:.2f} s")
    return line


def _truth_line(tr: dict[str, Any] | None) -> str:
    if not tr:
        return "none"
    parts = []
    if "orientation" in tr:
        o = tr["orientation"]
        parts.append(f"orientation ({o['samples_valid']} valid samples"
                     f"{'' if o['heading_known'] else ', heading arbitrary'})")
    if "positions" in tr:
        p = tr["positions"]
        parts.append(f"positions ({p['samples_valid']} valid, {p['path_length_m']:.1f} m path"
                     f"{', ' + p['frame'] if p.get('frame') else ''})")
    if "checkpoints" in tr:
        c = tr["checkpoints"]
        extra = f", {c['polyline_m']:.1f} m polyline" if "polyline_m" in c else ""
        if "floors" in c:
            extra += f", floors {', '.join(str(f) for f in c['floors'])}"
        parts.append(f"{c['count']} checkpoints ({c['frame']}{extra})")
    if "movement_samples" in tr:
        parts.append(f"movement mask ({tr['movement_samples']} samples)")
    if "extra" in tr:
        parts.append("extra: " + ", ".join(tr["extra"]))
    return "; ".join(parts) or "none"


def format_summary(s: dict[str, Any]) -> str:
    """The text ``strapdown info`` prints for one :func:`strapdown.summary.summarize`."""
    head = ", ".join(x for x in (s.get("format"), s.get("sensor")) if x)
    lines = [f"{s['file']}  ({head}{', poses only' if s['kind'] == 'trajectory' else ''})",
             f"  time       {_time_line(s['time'])}"]
    if "start_utc" in s:
        lines.append(f"  start      {s['start_utc']}")
    if s["channels"]:
        lines.append(f"  channels   {', '.join(s['channels'])}")
    if "acc" in s:
        a = s["acc"]
        lines.append(f"  acc        |a| median {a['norm_median_m_s2']:.4g} m/s² "
                     f"({a['median_over_g']:.3f} g), max {a['norm_max_m_s2']:.3g}{_unit(a)}")
    if "gyr" in s:
        g = s["gyr"]
        lines.append(f"  gyr        |ω| median {g['norm_median_deg_s']:.3g} °/s, max "
                     f"{g['norm_max_deg_s']:.3g} °/s{_unit(g)}")
    if "mag" in s:
        m = s["mag"]
        u = "a.u." if "norm_median_au" in m else "µT"
        med = m.get("norm_median_ut", m.get("norm_median_au"))
        lo, hi = m.get("norm_p5_p95_ut", m.get("norm_p5_p95_au"))
        lines.append(f"  mag        |m| median {med:.3g} {u} (5–95 %: {lo:.3g}–{hi:.3g})"
                     f"{_unit(m)}")
    if "pressure" in s:
        p = s["pressure"]
        lines.append(f"  pressure   median {p['median_hpa']:.2f} hPa ({p['min_hpa']:.2f}–"
                     f"{p['max_hpa']:.2f}){_unit(p)}")
    r = s.get("rests")
    if r is not None:
        if r["count"]:
            a, b = r["first_s"]
            many = "es" if r["count"] > 1 else ""
            lines.append(f"  rests      {r['count']} still stretch{many} of ≥ 1 s, "
                         f"{r['total_s']:.1f} s in all; the first {a:.1f}–{b:.1f} s")
        else:
            lines.append("  rests      none of ≥ 1 s (no gyro offset can be measured here)")
    if "gyr_calibrated" in s:
        lines.append(f"  gyro bias  {'removed by the device' if s['gyr_calibrated'] else 'raw'}")
    if "invalid_samples" in s:
        lines.append(f"  invalid    {s['invalid_samples']} samples")
    lines.append(f"  truth      {_truth_line(s['truth'])}")
    lines.append(f"  repairs    {len(s['repairs']) or 'none'}")
    lines += [f"    - {r}" for r in s["repairs"]]
    lines += [f"  check: {c}" for c in s.get("checks", [])]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import strapdown as sd

    from ..summary import summarize

    opts = load_options(args)
    files, skipped = recording_files(args.files, args.format)
    for why in skipped:
        print(f"strapdown info: skipped {why}", file=sys.stderr)
    if not files:
        raise ValueError(f"no recording found in {', '.join(args.files)}")
    out: list[dict[str, Any]] = []
    failed = 0
    for k, path in enumerate(files):
        try:
            with warnings.catch_warnings():
                # every repair is listed under "repairs": printing each warning too would
                # say it twice
                warnings.simplefilter("ignore", sd.RepairWarning)
                rec = sd.load(path, format=args.format, **opts)
        except ValueError as e:
            failed += 1
            print(f"strapdown info: error: {e}", file=sys.stderr)
            continue
        s = summarize(rec)
        s["file"] = str(path)
        out.append(s)
        if not args.json:
            print(("\n" if k else "") + format_summary(s))
    if args.json:
        print(json.dumps(out, indent=1, ensure_ascii=False))
    return 2 if failed else 0
