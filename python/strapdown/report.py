"""One self-contained HTML file per run: headings, tables of figures with units, notes,
warnings and matplotlib figures embedded as base64 PNG (no network, no external CSS/JS).

Build with :class:`Report` (``rep.section("Results").values([...])``) or in one call with
:func:`write_report`. Every piece of text is escaped, so file names and messages with ``<`` or
``&`` show as written. The ``--report OUT.html`` option of ``strapdown orient``, ``track``,
``eval`` and ``calibrate`` uses this module; :func:`recording_rows`, :func:`settings_rows` and
:func:`evaluation_rows` turn the package's objects into table rows (SI units, as everywhere).
"""

from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import html
import io
import math
import os
import re
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Report", "ReportError", "Section", "capture_warnings", "check_writable",
           "evaluation_rows", "evaluation_section", "figure_png", "format_value",
           "recording_rows", "setting_units", "settings_rows", "warnings_section",
           "write_report"]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif;
       max-width: 62em; margin: 1.5em auto; padding: 0 1em; color: #111; line-height: 1.4; }
h1 { font-size: 1.6em; border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #bbb; }
p.meta { color: #555; font-size: .9em; }
table { border-collapse: collapse; margin: .6em 0 1em; font-size: .92em; }
th, td { border: 1px solid #bbb; padding: .2em .6em; text-align: left; vertical-align: top; }
th { background: #eee; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
caption { caption-side: top; text-align: left; font-weight: 600; padding: .2em 0; }
.note { border-left: 4px solid #3a7bd5; background: #f2f6fc; padding: .3em .7em; margin: .5em 0; }
.warning { border-left: 4px solid #d58a00; background: #fdf6e8; padding: .3em .7em;
           margin: .5em 0; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #444; }
@media print {
  body { max-width: none; margin: 0; font-size: 10pt; }
  section, figure, table { break-inside: avoid; }
  h2 { break-after: avoid; }
}
"""


class ReportError(OSError):
    """The HTML report cannot be written (the message names the path and why)."""


# --- values -------------------------------------------------------------------------------

def format_value(v: Any) -> str:
    """Text for one table cell: floats to 6 significant digits, vectors comma-separated,
    arrays longer than 6 by their shape, None as an em dash, booleans as yes/no."""
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return "nan" if math.isnan(f) else f"{f:.6g}"
    if isinstance(v, (np.ndarray, list, tuple)):
        a = np.asarray(v, dtype=object) if not isinstance(v, np.ndarray) else v
        if a.ndim == 1 and a.size <= 6:
            return ", ".join(format_value(x) for x in a.tolist())
        return f"array of shape {tuple(a.shape)}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={format_value(x)}" for k, x in v.items()) or "{}"
    return str(v)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_))


# --- the document -------------------------------------------------------------------------

@dataclasses.dataclass
class Section:
    """One ``<h2>`` section: a heading and its blocks, in order (add with the methods)."""

    heading: str
    blocks: list[tuple[str, Any]] = dataclasses.field(default_factory=list)

    def values(self, rows: Sequence[tuple[str, Any, str]], caption: str = "") -> Section:
        """A key–value table: ``(name, value, unit)`` rows (unit ``""`` for none)."""
        self.blocks.append(("values", (caption, list(rows))))
        return self

    def table(self, header: Sequence[str], rows: Sequence[Sequence[Any]],
              caption: str = "") -> Section:
        """A table with a header row; numbers are right-aligned."""
        self.blocks.append(("table", (caption, list(header), [list(r) for r in rows])))
        return self

    def text(self, text: str) -> Section:
        self.blocks.append(("text", text))
        return self

    def note(self, text: str) -> Section:
        self.blocks.append(("note", text))
        return self

    def warning(self, text: str) -> Section:
        self.blocks.append(("warning", text))
        return self

    def figure(self, png: bytes, caption: str = "") -> Section:
        """A PNG (bytes, e.g. from :func:`figure_png`) embedded as base64."""
        if bytes(png[:8]) != PNG_SIGNATURE:
            raise ValueError(f"figure {caption!r}: not PNG data (expected the PNG signature)")
        self.blocks.append(("figure", (bytes(png), caption)))
        return self


def _cell(v: Any) -> str:
    cls = ' class="num"' if _is_number(v) else ""
    return f"<td{cls}>{html.escape(format_value(v))}</td>"


def _block_html(kind: str, data: Any) -> str:
    e = html.escape
    if kind == "values":
        caption, rows = data
        body = "".join(f"<tr><th scope=\"row\">{e(str(k))}</th>{_cell(v)}<td>{e(u)}</td></tr>"
                       for k, v, u in rows)
        cap = f"<caption>{e(caption)}</caption>" if caption else ""
        return f"<table class=\"values\">{cap}<tbody>{body}</tbody></table>"
    if kind == "table":
        caption, header, rows = data
        head = "".join(f"<th>{e(str(h))}</th>" for h in header)
        body = "".join("<tr>" + "".join(_cell(v) for v in r) + "</tr>" for r in rows)
        cap = f"<caption>{e(caption)}</caption>" if caption else ""
        return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    if kind == "figure":
        png, caption = data
        src = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
        cap = f"<figcaption>{e(caption)}</figcaption>" if caption else ""
        return f"<figure><img src=\"{src}\" alt=\"{e(caption or 'figure')}\">{cap}</figure>"
    if kind in ("note", "warning"):
        return f"<p class=\"{kind}\">{e(data)}</p>"
    return f"<p>{e(data)}</p>"


class Report:
    """An HTML report under construction: ``Report(title)``, then :meth:`section` for each
    part, then :meth:`write` (or :meth:`html` for the text)."""

    def __init__(self, title: str, sections: Sequence[Section] = ()) -> None:
        self.title = title
        self.sections: list[Section] = list(sections)

    def section(self, heading: str) -> Section:
        """A new section at the end of the report (returned, to add blocks to)."""
        s = Section(heading)
        self.sections.append(s)
        return s

    def html(self) -> str:
        from . import __version__

        e = html.escape
        when = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
        parts = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
                 f"<title>{e(self.title)}</title>", f"<style>{_CSS}</style>", "</head>",
                 "<body>", f"<h1>{e(self.title)}</h1>",
                 f'<p class="meta">strapdown {e(__version__)}, {e(when)}. Units SI; '
                 "quaternions [w, x, y, z] sensor → ENU; Euler angles ZYX.</p>"]
        for s in self.sections:
            parts.append(f"<section><h2>{e(s.heading)}</h2>")
            parts += [_block_html(k, d) for k, d in s.blocks]
            parts.append("</section>")
        parts += ["</body>", "</html>", ""]
        return "\n".join(parts)

    def write(self, path: str | Path) -> Path:
        """Write the report as UTF-8; :class:`ReportError` says why it could not be."""
        out = Path(path)
        check_writable(out)
        try:
            out.write_text(self.html(), encoding="utf-8")
        except OSError as exc:
            raise ReportError(f"{out}: cannot write the HTML report "
                              f"({exc.strerror or exc})") from exc
        return out


def write_report(path: str | Path, title: str, sections: Sequence[Section]) -> Path:
    """Write one self-contained HTML file at ``path`` with ``title`` and ``sections``."""
    return Report(title, sections).write(path)


def check_writable(path: str | Path) -> Path:
    """Raise :class:`ReportError` now if ``path`` cannot take the report (call before long
    work, so that a typo in the folder does not cost the run)."""
    p = Path(path)
    if p.is_dir():
        raise ReportError(f"{p}: is a folder; expected the name of the HTML report to write")
    parent = p.parent
    if not parent.is_dir():
        raise ReportError(f"{p}: cannot write the HTML report: the folder {parent} does not "
                          "exist")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ReportError(f"{p}: cannot write the HTML report: permission denied")
    # os.access grants root everything, also where the write then fails (sysfs, some network
    # mounts): probe it as the write will (an existing file is not changed).
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise ReportError(f"{p}: cannot write the HTML report: "
                          f"{(exc.strerror or str(exc)).lower()}") from None
    if not existed:
        p.unlink()
    return p


def figure_png(plot: Callable[..., Any], *args: Any, **kwargs: Any) -> bytes:
    """PNG bytes of one of the package's plot functions (``plot(*args, path, **kwargs)`` with
    ``path`` given as an in-memory file): e.g. ``figure_png(plot_orientation, t, series)``."""
    buf = io.BytesIO()
    plot(*args, buf, **kwargs)
    return buf.getvalue()


@contextmanager
def capture_warnings() -> Iterator[list[str]]:
    """Collect ``"Category: message"`` for every warning shown inside the block; each is
    still shown as before (on stderr, through the current ``warnings.showwarning``)."""
    seen: list[str] = []
    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            seen.append(f"{category.__name__}: {message}")
            shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield seen


# --- rows from the package's objects ------------------------------------------------------

def recording_rows(rec: Any, path: str | Path) -> list[tuple[str, Any, str]]:
    """Summary of a :class:`~strapdown.Recording`: file, format, samples, rate, sensors."""
    sensors = ["gyroscope", "accelerometer"]
    if rec.mag is not None:
        sensors.append("magnetometer")
    if rec.pressure is not None:
        sensors.append("barometer")
    rows: list[tuple[str, Any, str]] = [
        ("file", str(path), ""), ("format", rec.meta.get("format", "—"), ""),
        ("sensor", rec.sensor or "—", ""), ("samples", len(rec), ""),
        ("duration", rec.duration, "s"), ("sample rate (median)", rec.rate, "Hz"),
        ("sensors", ", ".join(sensors), "")]
    if rec.valid is not None:
        rows.append(("samples marked invalid", int(np.count_nonzero(~rec.valid)), ""))
    tr = rec.truth
    if tr is not None:
        have = [k for k in ("quat_wxyz", "pos", "checkpoints", "movement")
                if getattr(tr, k) is not None]
        rows.append(("ground truth", ", ".join(have) or "none", ""))
    return rows


_UNITS = ("m/s²/√s", "rad/s/√s", "°/s/√Hz", "°/s/√s", "1/√Hz", "1/√s", "m/s²", "m/s",
          "rad/s²", "rad/s", "°/s", "rad", "µT", "hPa", "Hz", "°", "m", "s", "deg")
_UNIT = "(" + "|".join(re.escape(u) for u in _UNITS) + r")(?=[\s.,;:)]|$)"
# Names say their unit (SPEC): the suffix is the fallback where the docstring gives none.
_SUFFIX = (("_dps_rthz", "°/s/√Hz"), ("_dps_rts", "°/s/√s"), ("_deg_s", "°/s"),
           ("_rthz", "1/√Hz"), ("_rts", "1/√s"), ("_dps", "°/s"), ("_ms2", "m/s²"),
           ("_deg", "°"), ("_hz", "Hz"), ("_ut", "µT"), ("_hpa", "hPa"), ("_m", "m"),
           ("_s", "s"))


def _unit_in_doc(doc: str, name: str) -> str | None:
    # "name: what it is, UNIT." (Attributes sections) or "what it is in UNIT".
    m = re.search(rf"^\s*{re.escape(name)}:\s*(.*?)(?=^\s*\w+:|\Z)", doc, re.M | re.S)
    if m:
        first = re.split(r"\.\s", " ".join(m.group(1).split()), maxsplit=1)[0]
        u = re.search(r"(?:,|\bin)\s+" + _UNIT, first)
        if u:
            return u.group(1)
    # "``name`` UNIT" in prose docstrings.
    u = re.search(rf"``{re.escape(name)}``\s+" + _UNIT, doc)
    return u.group(1) if u else None


def setting_units(cls: type) -> dict[str, str]:
    """Unit of each field of a settings dataclass, as its docstring states it (else as its
    name's suffix says, e.g. ``_s`` s, ``_deg`` °); fields with neither are left out."""
    doc = cls.__doc__ or ""
    out = {}
    for f in dataclasses.fields(cls):
        u = _unit_in_doc(doc, f.name)
        if u is None:
            u = next((unit for suf, unit in _SUFFIX if f.name.endswith(suf)), None)
        if u is not None:
            out[f.name] = "°" if u == "deg" else u
    return out


def settings_rows(settings: Any, prefix: str = "") -> list[tuple[str, Any, str]]:
    """``(name, value, unit)`` for every field of a settings dataclass; nested settings
    dataclasses (e.g. ``FootSettings.detector``) as ``detector.<field>`` rows."""
    if not dataclasses.is_dataclass(settings):
        return [(prefix.rstrip(".") or "settings", settings, "")]
    units = setting_units(type(settings))
    rows: list[tuple[str, Any, str]] = []
    for f in dataclasses.fields(settings):
        v = getattr(settings, f.name)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            rows += settings_rows(v, f"{prefix}{f.name}.")
        else:
            rows.append((prefix + f.name, v, units.get(f.name, "")))
    return rows


def evaluation_rows(ev: Any) -> list[tuple[str, Any, str]]:
    """The figures of an :class:`~strapdown.evaluation.Evaluation` (what its ``summary()``
    prints), one per row."""
    al = ev.alignment
    rows: list[tuple[str, Any, str]] = [("alignment", al.kind, ""),
                                        ("alignment yaw", al.yaw_deg, "°")]
    if al.kind == "sim3":
        rows.append(("alignment scale", al.scale, ""))
    if len(ev.ref) > 1:
        a = ev.ate
        rows += [("ATE 3-D RMSE", a["rmse"], "m"), ("ATE mean", a["mean"], "m"),
                 ("ATE median", a["median"], "m"), ("ATE max", a["max"], "m"),
                 ("ATE horizontal RMSE", a["h_rmse"], "m")]
        if ev.rpe_m.get("n"):
            rows += [(f"RPE RMSE per {ev.rpe_m['delta']:g} m", ev.rpe_m["rmse"], "m"),
                     (f"RPE RMSE per {ev.rpe_s['delta']:g} s", ev.rpe_s["rmse"], "m")]
    rows += [("final error", ev.final_error, "m"), ("distance walked (reference)",
                                                     ev.distance, "m"),
             ("final error / distance", ev.drift_pct, "%")]
    if ev.armse_2d is not None:
        rows.append(("PyShoe 2-D ARMSE", ev.armse_2d, "m"))
    if ev.checkpoint_errors is not None:
        c = ev.checkpoint_errors
        rows += [("checkpoints", len(c), ""), ("checkpoint error mean", float(np.mean(c)), "m"),
                 ("checkpoint error median", float(np.median(c)), "m"),
                 ("checkpoint error max", float(np.max(c)), "m")]
    sg = getattr(ev, "sigma", None)
    if sg is not None:
        rows += [(f"claimed horizontal 1σ, RMS at the {sg['where']}", sg["rms_sigma_m"], "m"),
                 ("RMS error / claimed σ (1 = honest, < 1 conservative)", sg["ratio"], ""),
                 ("errors within the claimed 95 % circle", 100 * sg["within_95"], "%")]
    return rows


def evaluation_section(rep: Report, ev: Any, heading: str) -> Section:
    """A section with :func:`evaluation_rows`, the checkpoint table and the notes of ``ev``."""
    s = rep.section(heading).values(evaluation_rows(ev))
    if ev.checkpoint_errors is not None and len(ev.checkpoint_errors):
        t0 = ev.checkpoint_t[0]
        s.table(["checkpoint", "t (s)", "t from the first (s)", "horizontal error (m)"],
                [(k + 1, float(t), float(t - t0), float(err)) for k, (t, err) in
                 enumerate(zip(ev.checkpoint_t, ev.checkpoint_errors, strict=True))],
                caption="error at each checkpoint")
    for n in ev.notes:
        s.note(n)
    return s


def warnings_section(rep: Report, caught: Sequence[str]) -> Section:
    """Every warning of the run, or a line saying there was none."""
    s = rep.section(f"Warnings ({len(caught)})")
    if not caught:
        s.text("No warnings were emitted during the run.")
    for w in caught:
        s.warning(w)
    return s


def run_with_report(report: str | None, title: str, body: Callable[[Report | None], int]) -> int:
    """Runs a command's ``body(rep)`` and, when ``report`` names a file, writes its HTML report
    with every warning of the run (still shown on stderr). The path is checked before the work,
    so a bad folder does not cost the whole run. Returns ``body``'s exit code."""
    rep = None
    if report:
        check_writable(report)
        rep = Report(title)
    with capture_warnings() as caught:
        code = body(rep)
    if rep is not None and report:  # rep exists only when report names a file
        warnings_section(rep, caught)
        print(f"wrote {rep.write(report)}")
    return code
