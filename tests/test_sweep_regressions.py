"""Regressions from a user's sweep of the command line and the public API over the real
recordings and odd but legitimate inputs (short cuts, options that do not apply, ...). One
test per problem found, each named after what it checks."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from strapdown.cli import main

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared datasets not found at {DATA}")
MS_TRACE = DATA / "ms_indoor" / "F2" / "5dda04049191710006b5712e.txt"


def _cut_ms_trace(src: Path, dst: Path, seconds: float) -> Path:
    """The first ``seconds`` of a Microsoft indoor trace (its '#' header kept), as a user
    would cut a long walk; the start waypoint stays, the later ones fall away."""
    lines = src.read_text(encoding="utf-8").splitlines(keepends=True)
    head = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    t0 = int(body[0].split("\t", 1)[0])
    keep = [ln for ln in body if int(ln.split("\t", 1)[0]) - t0 <= 1000 * seconds]
    dst.write_text("".join(head + keep), encoding="utf-8")
    return dst


@needs_data
def test_track_of_a_cut_recording_whose_checkpoints_lie_outside_it_warns_and_succeeds(
        tmp_path, capsys):
    # Was: the trajectory was written, then scoring failed the command (exit 2) with
    # "associate: the time ranges do not overlap ... (a different clock?)".
    short = _cut_ms_trace(MS_TRACE, tmp_path / "short.txt", 2.0)
    rec = sd.load(short)
    cp_t = rec.truth.checkpoints.t
    assert not ((cp_t >= rec.t[0]) & (cp_t <= rec.t[-1])).any()  # the premise
    out = tmp_path / "t.tum"
    for mode in ("foot", "handheld"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert main(["track", str(short), "--mode", mode, "-o", str(out)]) == 0
        text = [str(w.message) for w in caught]
        assert any("not scored against the file's reference" in m and "checkpoint" in m
                   and str(short) in m for m in text), text
        t, pos, _ = sd.read_tum(out)
        assert len(t) == len(rec) and np.isfinite(pos).all()
    assert "against the file's reference" not in capsys.readouterr().out
