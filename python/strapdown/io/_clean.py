"""Shared time-series cleaning for every reader: order, duplicates, NaN/Inf, gaps.

:func:`clean_time_series` repairs what can be repaired honestly and says so (a
:class:`RepairWarning` per repair, the same text returned as ``notes`` for
``rec.meta["repairs"]``); what cannot be repaired (a clock reset, a non-finite timestamp)
raises :class:`strapdown.io.ReadError`. Nothing is dropped or altered silently.

Sample indices in messages count samples in the order they were read from the file (0-based);
when the caller passes ``line_numbers`` the file line is named too.
"""

from __future__ import annotations

import warnings

import numpy as np

__all__ = ["GAP_FACTOR", "RESET_PERIODS", "RepairWarning", "clean_time_series", "shorten"]

#: A step longer than this many nominal sample periods is reported as a gap.
GAP_FACTOR = 5.0
#: A backwards step longer than this many nominal periods is a clock reset / wrap, not jitter:
#: sorting would splice two unrelated stretches of time together, so it is an error.
RESET_PERIODS = 50.0


class RepairWarning(UserWarning):
    """A reader changed the data it read (sorted, dropped duplicates, flagged samples) or
    found something suspicious (gaps); the message says what and where."""


def shorten(text: str, limit: int = 60) -> str:
    """``repr`` of a field or line for an error message, cut to about ``limit`` characters
    (a damaged line can be kilobytes of garbage)."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + "…"


def _read_error(message: str, **where) -> ValueError:
    # Lazy: strapdown.io (via _common) imports this module, and ReadError lives there.
    from . import ReadError

    return ReadError(message, **where)


def _where(i: int, lines: np.ndarray | None) -> str:
    return f"sample {i}" if lines is None else f"sample {i} (line {int(lines[i])})"


def _loc(source: str, i: int, lines: np.ndarray | None) -> dict:
    return {"path": source, "sample": i, "line": None if lines is None else int(lines[i])}


def _as_rows(a: np.ndarray) -> np.ndarray:
    return a.reshape(len(a), -1)


def _repeats_earlier_rows(t: np.ndarray, chans: dict, i: int) -> bool:
    """True if the samples from ``i`` up to where time passes its earlier maximum are all
    exact copies of earlier samples: a block written twice, not a clock reset (sorting and
    duplicate removal then repair it, with warnings)."""
    if not (t[:i] == t[i]).any():  # cheap rejection of a real reset
        return False
    top = float(np.max(t[:i]))
    stop = i + int(np.argmax(t[i:] > top)) if (t[i:] > top).any() else len(t)
    earlier = np.flatnonzero(t[:i] >= t[i:stop].min())
    cols = [np.asarray(v).reshape(len(t), -1) for v in chans.values() if v is not None]

    def key(j: int) -> bytes:
        return t[j].tobytes() + b"".join(c[j].tobytes() for c in cols)

    seen = {key(int(j)) for j in earlier}
    return all(key(j) in seen for j in range(i, stop))


def _nominal_period(t: np.ndarray, expect_rate: float | None) -> float:
    if expect_rate is not None and expect_rate > 0:
        return 1.0 / float(expect_rate)
    dt = np.diff(t)
    dt = dt[dt > 0]
    return float(np.median(dt)) if len(dt) else float("nan")


def clean_time_series(
    t,
    channels: dict[str, np.ndarray | None],
    *,
    source: str,
    expect_rate: float | None = None,
    max_gap_s: float | None = None,
    line_numbers: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray | None], np.ndarray, list[str]]:
    """Check and repair one sensor stream sampled at times ``t``.

    ``t`` (N,) s; ``channels`` maps names to (N,) or (N, k) arrays on the same samples (None
    entries pass through); ``source`` names the file in messages; ``expect_rate`` (Hz), if
    given, is the nominal rate used for the gap and reset thresholds (else the median sample
    period); ``max_gap_s`` (s), if given, replaces ``GAP_FACTOR`` × period as the gap threshold;
    ``line_numbers`` (N,) optional file line of each sample, named in messages.

    Rules, applied in this order:

    * a non-finite timestamp, or a backwards step longer than ``RESET_PERIODS`` nominal periods
      (a clock reset or counter wrap), raises ReadError naming the sample — unless the samples
      after the step exactly repeat earlier ones (a block written twice: repaired below);
    * other out-of-order samples are stable-sorted by time (warning with the count of samples
      that came after a later timestamp);
    * exact duplicate rows (same time, same values; NaN equals NaN) are dropped (warning with
      the count); rows repeating a timestamp with different values are dropped, keeping the
      first in file order (warning with the count and the first such sample);
    * NaN/Inf values keep their sample, with ``valid`` False there (one warning per channel with
      the count and first sample);
    * steps longer than the gap threshold are reported (count, largest, where), not filled.

    Returns ``(t, channels, valid, notes)``: the repaired float64 times, the channels reordered
    and filtered alike, ``valid`` (M,) bool, and the warning messages in order.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"{source}: timestamps must be 1-D, got shape {t.shape}")
    n = len(t)
    chans = {k: (None if v is None else np.asarray(v)) for k, v in channels.items()}
    for k, v in chans.items():
        if v is not None and len(v) != n:
            raise ValueError(f"{source}: channel {k} has {len(v)} samples, timestamps {n}")
    lines = None if line_numbers is None else np.asarray(line_numbers)
    notes: list[str] = []

    def note(msg: str) -> None:
        notes.append(msg)
        warnings.warn(msg, RepairWarning, stacklevel=3)

    bad_t = ~np.isfinite(t)
    if bad_t.any():
        i = int(np.argmax(bad_t))
        raise _read_error(f"timestamp {float(t[i])!r} is not a finite number; a sample without a "
                          f"time cannot be placed", **_loc(source, i, lines))
    if n == 0:
        return t, chans, np.zeros(0, dtype=bool), notes

    period = _nominal_period(t, expect_rate)
    dt = np.diff(t)
    if np.isfinite(period):
        reset = [int(j) + 1 for j in np.flatnonzero(dt < -RESET_PERIODS * period)]
        reset = [i for i in reset if not _repeats_earlier_rows(t, chans, i)]
        if reset:
            i = reset[0]
            raise _read_error(
                f"time jumps backwards by {-dt[i - 1]:.6g} s (from {t[i - 1]:.6g} s to "
                f"{t[i]:.6g} s, {-dt[i - 1] / period:.0f} sample periods): looks like a clock "
                f"reset or wrap, which sorting cannot repair; split the file there or fix its "
                f"timestamps", **_loc(source, i, lines))

    order = np.arange(n)  # input index of every kept sample
    if (dt < 0).any():
        late = t < np.maximum.accumulate(t)
        first = int(np.argmax(late))
        order = np.argsort(t, kind="stable")
        note(f"{source}: {int(late.sum())} samples were out of time order (first at "
             f"{_where(first, lines)}); sorted by time (stable)")
    ts = t[order]

    repeat = np.flatnonzero(np.diff(ts) == 0) + 1  # positions repeating the previous time
    if len(repeat):
        is_head = np.ones(len(ts), dtype=bool)
        is_head[repeat] = False
        head = np.maximum.accumulate(np.where(is_head, np.arange(len(ts)), 0))[repeat]
        same = np.ones(len(repeat), dtype=bool)
        for v in chans.values():
            if v is None:
                continue
            rows = _as_rows(v[order])
            a, b = rows[repeat], rows[head]
            eq = (a == b)
            if np.issubdtype(rows.dtype, np.floating):
                eq |= np.isnan(a) & np.isnan(b)
            same &= eq.all(axis=1)
        n_exact = int(same.sum())
        if n_exact:
            first = int(order[repeat[same][0]])
            note(f"{source}: {n_exact} exact duplicate samples (same time and values, first at "
                 f"{_where(first, lines)}) dropped")
        if (~same).any():
            conflict = repeat[~same]
            first = int(order[conflict[0]])
            note(f"{source}: {len(conflict)} samples repeat an earlier timestamp with different "
                 f"values (first at {_where(first, lines)}, t = {ts[conflict[0]]:.6g} s); kept "
                 f"the first sample of each timestamp, dropped these")
        keep = np.ones(len(ts), dtype=bool)
        keep[repeat] = False
        order = order[keep]
        ts = t[order]

    out = {k: (None if v is None else v[order]) for k, v in chans.items()}
    valid = np.ones(len(ts), dtype=bool)
    for k, v in out.items():
        if v is None or not np.issubdtype(v.dtype, np.number):
            continue
        bad = ~np.isfinite(_as_rows(v)).all(axis=1)
        if bad.any():
            first = int(order[np.argmax(bad)])
            note(f"{source}: {k} has {int(bad.sum())} samples with NaN/Inf (first at "
                 f"{_where(first, lines)}); samples kept and marked valid=False")
            valid &= ~bad

    if len(ts) >= 2:
        period = _nominal_period(ts, expect_rate)
        dts = np.diff(ts)
        limit = max_gap_s if max_gap_s is not None else GAP_FACTOR * period
        if expect_rate is not None and expect_rate > 0:
            med = float(np.median(dts))
            if abs(med * expect_rate - 1.0) > 0.2:
                note(f"{source}: median sample rate {1.0 / med:.4g} Hz differs from the "
                     f"expected {expect_rate:.4g} Hz by more than 20 %")
        gaps = np.flatnonzero(dts > limit)
        if len(gaps):
            j = int(gaps[np.argmax(dts[gaps])])
            note(f"{source}: {len(gaps)} gaps longer than {limit:.4g} s; largest "
                 f"{dts[j]:.4g} s from t = {ts[j]:.6g} s to {ts[j + 1]:.6g} s (after "
                 f"{_where(int(order[j]), lines)}); not filled")
    return ts, out, valid, notes


# --- shared helpers for text readers ---------------------------------------------------------


def ends_line(text: str) -> bool:
    """Whether ``text`` ends with a line break (trailing blanks aside). Every logger and
    writer read here ends its lines with one, so a file that stops without one was cut off
    while a line was being written: possibly inside its last number."""
    tail = text[len(text.rstrip()):]
    return "\n" in tail or "\r" in tail


def _decimals(token: str) -> int | None:
    """Digits after the decimal point of a plain number token; None when that says nothing
    about its length (exponent notation, nan/inf, text)."""
    tok = token.strip().lstrip("+-")
    head, _, frac = tok.partition(".")
    if not (head + frac).isdigit():
        return None
    return len(frac)


#: Earlier rows compared with the last one to tell a cut number from a complete one.
_CUT_CONTEXT_ROWS = 50


def cut_last_value(rows: list[str], sep: str) -> str | None:
    """Why the last row of a file that ends without a line break was cut inside its last
    field, or None when it looks complete. A writer with a fixed number of decimals gives
    every earlier row's last field the same count; fewer in the last row is a cut number
    (``9.80`` of ``9.8066``). With varying counts (shortest-repr writers) nothing can be told
    and the row is kept."""
    last = _decimals(rows[-1].rsplit(sep, 1)[-1])
    earlier = {_decimals(r.rsplit(sep, 1)[-1]) for r in rows[-1 - _CUT_CONTEXT_ROWS:-1] if r}
    if last is None or len(earlier) != 1:
        return None
    (d0,) = earlier
    if d0 is None or last >= d0:
        return None
    return (f"the file ends inside this line without a line break, and its last value "
            f"{rows[-1].rsplit(sep, 1)[-1].strip()!r} has {last} decimals where the earlier rows "
            f"have {d0}: cut off inside the number")


def split_fields(
    rows: list[str],
    sep: str,
    nfields: int,
    *,
    source: str,
    line_numbers: np.ndarray,
    last_line: int | None = None,
    allow_extra: bool = False,
    text_ends_line: bool = True,
) -> tuple[list[str], np.ndarray, list[str]]:
    """Split text rows into a flat token list of ``nfields`` per row.

    ``line_numbers`` (N,) gives each row's 1-based file line. A row with fewer fields (or an
    empty final field) that is the file's last line (``last_line``) is a logger cut off
    mid-line: it is dropped with a :class:`RepairWarning` naming the line; so is a complete
    looking last line cut inside its last number (:func:`cut_last_value`) when the file does
    not end with a line break (``text_ends_line`` False, see :func:`ends_line`). Any other
    row with the wrong number of fields raises ReadError naming the line; with
    ``allow_extra`` rows may carry more fields than needed (the extra ones are ignored).

    Returns ``(tokens, line_numbers, notes)`` for the kept rows.
    """
    lines = np.asarray(line_numbers)
    notes: list[str] = []
    counts = np.fromiter((r.count(sep) for r in rows), dtype=np.int64, count=len(rows)) + 1

    def check(n: int) -> None:
        # rows[:n] must have the right field count: the first that does not is the error
        bad = counts[:n] < nfields if allow_extra else counts[:n] != nfields
        if bad.any():
            i = int(np.argmax(bad))
            raise _read_error(f"{counts[i]} {sep!r}-separated fields, expected {nfields}"
                              f"{' or more' if allow_extra else ''}: {shorten(rows[i], 80)}",
                              path=source, line=int(lines[i]))

    if rows and last_line is not None and int(lines[-1]) == last_line:
        # a file of another layout fails on its first rows, before its last is "repaired"
        check(len(rows) - 1)
        parts = rows[-1].split(sep)
        why = None
        if len(parts) < nfields or (len(parts) == nfields and parts[-1].strip() == ""):
            why = f"last line is truncated ({len(parts)} of {nfields} fields"
        elif not text_ends_line and (cut := cut_last_value(rows, sep)):
            why = f"{cut} ({len(parts)} fields"
        if why:
            msg = (f"{source} line {last_line}: {why}: {rows[-1][:60]!r}); dropped, as from "
                   f"a logger cut off")
            notes.append(msg)
            warnings.warn(msg, RepairWarning, stacklevel=2)
            rows, lines, counts = rows[:-1], lines[:-1], counts[:-1]
    check(len(rows))
    if allow_extra and (counts > nfields).any():
        tokens = [f for r in rows for f in r.split(sep, nfields)[:nfields]]
    else:
        tokens = sep.join(rows).split(sep) if rows else []
    return tokens, lines, notes


def column_floats(tokens: list[str], nfields: int, col: int, *, name: str, source: str,
                  line_numbers: np.ndarray) -> np.ndarray:
    """Column ``col`` of a flat token table as float64; text in a number field raises
    ReadError naming the file, line and column (``nan``/``inf`` are accepted and flagged later
    by :func:`clean_time_series`)."""
    col_tokens = tokens[col::nfields]
    try:
        return np.array(col_tokens, dtype=np.float64)
    except ValueError:
        pass
    for i, tok in enumerate(col_tokens):
        try:
            float(tok)
        except ValueError:
            hint = " (empty field; write nan for a missing value)" if not tok.strip() else ""
            raise _read_error(f"{shorten(tok.strip())} is not a number{hint}", path=source,
                              line=int(line_numbers[i]), column=name) from None
    raise _read_error("could not be converted to numbers", path=source, column=name)


def column_ns(tokens: list[str], nfields: int, col: int, *, name: str, source: str,
              line_numbers: np.ndarray, what: str = "integer nanoseconds") -> np.ndarray:
    """Column ``col`` of a flat token table as int64 ns, exactly (float64 would round
    1.4e18 ns to 256 ns); anything but an int64 integer raises ReadError naming the file, line
    and column, ``what`` saying what the times should be."""
    col_tokens = tokens[col::nfields]
    try:
        return np.array(col_tokens, dtype=np.int64)
    except (ValueError, OverflowError):
        pass
    for i, tok in enumerate(col_tokens):
        try:
            np.int64(int(tok))
            continue
        except OverflowError:
            why = "is out of the range of int64 nanoseconds"
        except ValueError:
            try:
                float(tok)
                why = f"is not an integer: the times are {what}"
            except ValueError:
                why = "is not a number" + (" (empty field)" if not tok.strip() else "")
        raise _read_error(f"{shorten(tok.strip())} {why}", path=source,
                          line=int(line_numbers[i]), column=name)
    raise _read_error(f"could not be read as {what}", path=source, column=name)


# --- shared helpers for putting several sensors onto one time base ---------------------------


def common_span(spans: dict[str, tuple[float, float]]) -> tuple[float, float, str, str]:
    """Intersection of ``name -> (first, last)`` time spans: ``(start, stop, who limits the
    start, who limits the stop)``."""
    start_by = max(spans, key=lambda k: spans[k][0])
    stop_by = min(spans, key=lambda k: spans[k][1])
    return spans[start_by][0], spans[stop_by][1], start_by, stop_by


def _brackets(t_src: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left neighbour index ``j`` (so ``t_src[j] <= t <= t_src[j+1]``) and fraction ``s``."""
    j = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, max(len(t_src) - 2, 0))
    if len(t_src) < 2:
        return j, np.zeros(len(t))
    span = t_src[j + 1] - t_src[j]
    s = np.clip((t - t_src[j]) / span, 0.0, 1.0)
    return j, s


def interpolate_onto(t: np.ndarray, t_src: np.ndarray, values: np.ndarray,
                     valid_src: np.ndarray | None = None,
                     max_gap_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of ``values`` (M,) or (M, k) sampled at increasing ``t_src`` onto
    ``t`` (N,), which must lie inside ``[t_src[0], t_src[-1]]`` (trim first; nothing is
    extrapolated). Returns ``(out, ok)``: ``ok`` is False where a neighbour sample is invalid
    or the neighbours are more than ``max_gap_s`` apart (interpolating across a gap would
    invent data)."""
    t = np.asarray(t, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    rows = vals.reshape(len(vals), -1)
    j, s = _brackets(t_src, t)
    k = np.minimum(j + 1, len(t_src) - 1)
    # An Inf neighbour times a zero weight is NaN: such rows are not ok (below), so numpy's
    # "invalid value" warning would only confuse.
    with np.errstate(invalid="ignore"):
        out = rows[j] * (1.0 - s)[:, None] + rows[k] * s[:, None]
    ok = np.ones(len(t), dtype=bool)
    if valid_src is not None:
        v = np.asarray(valid_src, dtype=bool)
        ok &= (v[j] | (s == 1.0)) & (v[k] | (s == 0.0))
    if max_gap_s is not None and len(t_src) >= 2:
        ok &= (t_src[k] - t_src[j]) <= max_gap_s
    ok &= np.isfinite(out).all(axis=1)
    return out.reshape((len(t),) + vals.shape[1:]), ok


def slerp_onto(t: np.ndarray, t_src: np.ndarray, quat_wxyz: np.ndarray,
               valid_src: np.ndarray | None = None,
               max_gap_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Like :func:`interpolate_onto` for unit quaternions ``[w, x, y, z]``: slerp on the
    shorter arc between neighbours. Rows that are not ok are NaN."""
    from ..rotations import slerp

    t = np.asarray(t, dtype=np.float64)
    q = np.asarray(quat_wxyz, dtype=np.float64)
    j, s = _brackets(t_src, t)
    k = np.minimum(j + 1, len(t_src) - 1)
    ok = np.isfinite(q[j]).all(axis=1) & np.isfinite(q[k]).all(axis=1)
    ok &= (np.linalg.norm(q[j], axis=1) > 0) & (np.linalg.norm(q[k], axis=1) > 0)
    if valid_src is not None:
        v = np.asarray(valid_src, dtype=bool)
        ok &= v[j] & v[k]
    if max_gap_s is not None and len(t_src) >= 2:
        ok &= (t_src[k] - t_src[j]) <= max_gap_s
    out = np.full((len(t), 4), np.nan)
    if ok.any():
        out[ok] = slerp(q[j[ok]], q[k[ok]], s[ok])
    return out, ok
