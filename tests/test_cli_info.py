"""``strapdown info``: what a file holds, checked against values computed here from the
numbers written into the file (or counted in the real file's text)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from strapdown.cli import main
from strapdown.io import write_tum

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
MS = DATA / "ms_indoor" / "F1" / "5dd9e7aac5b77e0006b1732b.txt"

HEADER = ("t (s),gyr_x (deg/s),gyr_y (deg/s),gyr_z (deg/s),acc_x (g),acc_y (g),acc_z (g),"
          "mag_x (gauss),mag_y (gauss),mag_z (gauss),pressure (hPa)")


def _walk_csv(path: Path, *, acc_unit: str = "g") -> dict[str, np.ndarray]:
    """6 s at 100 Hz with a 0.5 s gap after 3 s and one NaN gyro sample."""
    rng = np.random.default_rng(3)
    t = np.r_[np.arange(300) / 100.0, 3.5 + np.arange(250) / 100.0]
    gyr = rng.normal(0.0, 20.0, (len(t), 3))  # deg/s
    gyr[100, 1] = np.nan
    acc = np.c_[rng.normal(0, 0.05, (len(t), 2)), 1.0 + rng.normal(0, 0.05, len(t))]  # g
    mag = np.tile([0.2, 0.1, -0.4], (len(t), 1)) + rng.normal(0, 0.01, (len(t), 3))  # gauss
    pres = 1000.0 + 0.01 * np.arange(len(t))
    rows = [",".join(repr(float(v)) for v in r) for r in np.c_[t, gyr, acc, mag, pres]]
    path.write_text("\n".join([HEADER.replace("(g)", f"({acc_unit})"), *rows]) + "\n")
    return {"t": t, "gyr": gyr, "acc": acc, "mag": mag, "pres": pres}


def _info_json(capsys, *args: str) -> list[dict]:
    assert main(["info", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_info_reports_the_time_base_levels_and_repairs(tmp_path, capsys):
    p = tmp_path / "walk.csv"
    w = _walk_csv(p)
    (s,) = _info_json(capsys, str(p))
    tb = s["time"]
    assert tb["samples"] == len(w["t"]) and tb["duration_s"] == pytest.approx(w["t"][-1])
    assert tb["rate_hz"] == pytest.approx(100.0)
    assert tb["gaps"] == 1 and tb["largest_gap_s"] == pytest.approx(0.51)
    assert tb["largest_gap_at_s"] == pytest.approx(2.99)
    assert s["invalid_samples"] == 1
    ok = np.isfinite(w["gyr"]).all(axis=1)
    acc_norm = np.linalg.norm(w["acc"][ok], axis=1) * 9.80665
    assert s["acc"]["norm_median_m_s2"] == pytest.approx(np.median(acc_norm))
    assert s["acc"]["median_over_g"] == pytest.approx(np.median(acc_norm) / 9.80665)
    gyr_norm = np.linalg.norm(w["gyr"][ok], axis=1)
    assert s["gyr"]["norm_max_deg_s"] == pytest.approx(gyr_norm.max())
    mag_ut = np.linalg.norm(w["mag"][ok], axis=1) * 100.0  # 1 gauss = 100 µT
    assert s["mag"]["norm_median_ut"] == pytest.approx(np.median(mag_ut))
    assert s["pressure"]["max_hpa"] == pytest.approx(w["pres"].max())
    assert (s["acc"]["file_unit"], s["gyr"]["file_unit"], s["mag"]["file_unit"]) == (
        "g", "deg/s", "gauss")
    assert s["checks"] == []
    assert any("NaN" in r or "non-finite" in r for r in s["repairs"])
    assert any("gap" in r for r in s["repairs"])
    assert s["truth"] is None


def test_info_text_names_the_file_and_doubts_wrong_units(tmp_path, capsys):
    p = tmp_path / "mislabelled.csv"
    _walk_csv(p, acc_unit="m/s^2")  # the numbers are in g: the header says m/s²
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{p}  (strapdown-csv)")
    assert "1 gap, largest 0.51 s at 2.99 s" in out
    assert re.search(r"check: the accelerometer's median norm is 1\.0\d* m/s² \(0\.10\d g\)", out)
    assert "repairs    3" in out  # NaN, gap, and the reader's own doubt about the unit
    assert "median accelerometer magnitude 1.0" in out and "--units" in out


def test_info_of_a_trajectory(tmp_path, capsys):
    t = np.arange(6) * 0.2
    pos = np.c_[np.arange(6) * 3.0, np.arange(6) * 4.0, np.zeros(6)]  # 5 m per step
    p = write_tum(tmp_path / "traj.tum", t, pos, np.tile([1.0, 0, 0, 0], (6, 1)))
    (s,) = _info_json(capsys, str(p))
    assert s["kind"] == "trajectory" and s["channels"] == []
    assert s["truth"]["positions"]["path_length_m"] == pytest.approx(25.0)
    assert "acc" not in s and "invalid_samples" not in s


def test_info_goes_on_after_a_bad_file_and_exits_2(tmp_path, capsys):
    good = tmp_path / "walk.csv"
    _walk_csv(good)
    bad = tmp_path / "notes.txt"
    bad.write_text("shopping list\n")
    assert main(["info", str(bad), str(good)]) == 2
    cap = capsys.readouterr()
    assert f"{bad}: content not recognised" in cap.err
    assert str(good) in cap.out


@pytest.mark.skipif(not MS.exists(), reason=f"Microsoft indoor trace not found at {MS}")
def test_info_of_a_microsoft_trace_counts_its_waypoints(capsys):
    lines = MS.read_text().splitlines()
    n_wp = sum("\tTYPE_WAYPOINT\t" in ln for ln in lines)
    first_ms = min(int(ln.split("\t")[0]) for ln in lines
                   if "\tTYPE_ACCELEROMETER\t" in ln)
    (s,) = _info_json(capsys, str(MS))
    assert s["format"] == "msindoor" and s["truth"]["checkpoints"]["count"] == n_wp
    assert s["start_utc"].startswith("2019-11-24T01:38:15")  # startTime 1574559495 s
    assert abs(first_ms / 1e3 - 1574559495.4) < 1.0
    assert s["gyr_calibrated"] is True


def test_read_passes_a_reader_option_and_refuses_what_the_reader_does_not_take(tmp_path,
                                                                               capsys):
    from test_reader_xsens import dot_csv

    p = tmp_path / "dot.csv"
    m = dot_csv(p)  # the magnetometer in Xsens' a.u. (norm 1)
    au = float(np.median(np.linalg.norm(m["mag"], axis=1)))
    (plain,) = _info_json(capsys, str(p))
    assert plain["mag"]["norm_median_au"] == pytest.approx(au)
    (conv,) = _info_json(capsys, str(p), "--read", "mag_field_ut=40")
    assert conv["mag"]["norm_median_ut"] == pytest.approx(40.0 * au)
    assert main(["info", str(p), "--read", "clock=sensor"]) == 2
    err = capsys.readouterr().err
    assert "format xsens does not take option 'clock'; its options: rate, gyr_unit" in err
    for bad, why in (("mag_field_ut", "is not OPTION=VALUE"), ("rate=100", "give it as --rate")):
        assert main(["info", str(p), "--read", bad]) == 2
        assert why in capsys.readouterr().err


@pytest.mark.parametrize("text, value", [("true", True), ("False", False), ("none", None),
                                         ("3", 3), ("-0.25", -0.25), ("auto", "auto"),
                                         ("1e-3", 1e-3)])
def test_read_values_are_typed(text, value):
    from strapdown.commands._common import reader_value

    out = reader_value(text)
    assert out == value and type(out) is type(value)


def test_info_finds_the_rests(tmp_path, capsys):
    # still for 2 s, turning irregularly for 4 s, still for 1.5 s (100 Hz, small sensor noise)
    rng = np.random.default_rng(5)
    t = np.arange(750) / 100.0
    moving = (t >= 2.0) & (t < 6.0)
    gyr = rng.normal(0.0, 0.1, (len(t), 3))  # deg/s
    gyr[moving] += rng.normal(0.0, 60.0, (int(moving.sum()), 3))
    acc = np.c_[rng.normal(0, 0.002, (len(t), 2)), 1.0 + rng.normal(0, 0.002, len(t))]  # g
    acc[moving] += rng.normal(0.0, 0.2, (int(moving.sum()), 3))
    rows = [",".join(repr(float(v)) for v in r) for r in np.c_[t, gyr, acc]]
    p = tmp_path / "rests.csv"
    p.write_text("\n".join([HEADER.split(",mag_x")[0], *rows]) + "\n")
    (s,) = _info_json(capsys, str(p))
    r = s["rests"]
    assert r["count"] == 2
    # the detector's 0.5 s centred window loses up to a quarter second at each inner edge
    assert r["first_s"][0] == pytest.approx(0.0, abs=0.05)
    assert r["first_s"][1] == pytest.approx(2.0, abs=0.3)
    assert r["total_s"] == pytest.approx(3.5, abs=0.6)
    assert main(["info", str(p)]) == 0
    assert "rests      2 still stretches of ≥ 1 s" in capsys.readouterr().out
