"""Bad input to the readers of part B: every case is either rejected with a ReadError naming
the file and the line / column / sample, or repaired with a RepairWarning saying what was
done — and nothing is lost silently."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from strapdown.io import ReadError, ipin, load, msindoor, tum
from strapdown.io import strapdown_csv as sdcsv
from strapdown.io._clean import RepairWarning, clean_time_series

HEADER = ("t (s),gyr_x (rad/s),gyr_y (rad/s),gyr_z (rad/s),"
          "acc_x (m/s^2),acc_y (m/s^2),acc_z (m/s^2)")


def _rows(n: int = 10, rate: float = 100.0) -> list[list[float]]:
    return [[i / rate, 0.01 * i, -0.02, 0.03, 0.1, 0.2 + 0.001 * i, 9.81] for i in range(n)]


def _write(path, rows, header=HEADER, comments=("# strapdown-csv 1",)) -> object:
    body = "\n".join(",".join(str(v) for v in r) if not isinstance(r, str) else r
                     for r in rows)
    path.write_text("\n".join([*comments, header, body]) + "\n")
    return path


def _read_warns(path, pattern: str):
    with pytest.warns(RepairWarning, match=pattern) as rec:
        out = sdcsv.read(path)
    return out, [str(w.message) for w in rec if issubclass(w.category, RepairWarning)]


def _read_error(path) -> ReadError:
    """The ReadError that reading ``path`` as strapdown CSV raises (the test fails if it reads)."""
    with pytest.raises(ReadError) as e:
        sdcsv.read(path)
    return e.value


# ------------------------------------------------------------------ rejected


def test_missing_column(tmp_path):
    p = _write(tmp_path / "walk.csv", _rows(), header=HEADER.rsplit(",", 1)[0])
    err = _read_error(p)
    msg = str(err)
    assert "walk.csv" in msg and "acc_z" in msg and "line 2" in msg  # header after 1 comment
    assert err.line == 2


def test_unknown_unit(tmp_path):
    p = _write(tmp_path / "walk.csv", _rows(), header=HEADER.replace("gyr_y (rad/s)",
                                                                     "gyr_y (furlong/s)"))
    err = _read_error(p)
    msg = str(err)
    assert "walk.csv" in msg and "gyr_y (furlong/s)" in msg and "'furlong/s'" in msg
    assert "deg/s" in msg and "rad/s" in msg  # the accepted units are listed
    assert err.column == "gyr_y (furlong/s)"


def test_missing_unit(tmp_path):
    p = _write(tmp_path / "walk.csv", _rows(), header=HEADER.replace("acc_x (m/s^2)", "acc_x"))
    with pytest.raises(ReadError, match=r"walk\.csv.*'acc_x'.*no unit.*m/s\^2"):
        sdcsv.read(p)


@pytest.mark.parametrize("content", ["", "\n\n  \n"])
def test_empty_file(tmp_path, content):
    p = tmp_path / "empty.csv"
    p.write_text(content)
    with pytest.raises(ReadError, match=r"empty\.csv.*empty"):
        sdcsv.read(p)
    with pytest.raises(ReadError, match=r"empty\.csv.*empty"):
        load(p)


def test_header_only(tmp_path):
    p = tmp_path / "head.csv"
    p.write_text("# strapdown-csv 1\n# sensor: BNO055\n" + HEADER + "\n")
    err = _read_error(p)
    assert "head.csv" in str(err) and "header only" in str(err) and err.line == 3


def test_text_in_number_field(tmp_path):
    rows = _rows(60)
    rows[54][5] = "abc"  # file line 57: 1 comment + header + 54 rows before it
    p = _write(tmp_path / "walk.csv", rows)
    err = _read_error(p)
    msg = str(err)
    assert "walk.csv" in msg and "line 57" in msg and "acc_y" in msg
    assert "'abc' is not a number" in msg
    assert (err.line, err.column) == (57, "acc_y")


def test_wrong_field_count_mid_file(tmp_path):
    rows = _rows(10)
    rows[3] = rows[3][:5]
    p = _write(tmp_path / "walk.csv", rows)
    with pytest.raises(ReadError, match=r"walk\.csv: line 6: 5 ','-separated fields, "
                                        r"expected 7"):
        sdcsv.read(p)


def test_clock_jump_backwards(tmp_path):
    rows = _rows(300)
    for i in range(200, 300):  # the logger's clock restarts at 0 after 2 s
        rows[i][0] = (i - 200) / 100.0
    p = _write(tmp_path / "walk.csv", rows)
    err = _read_error(p)
    msg = str(err)
    assert "walk.csv" in msg and "sample 200" in msg and "line 203" in msg
    assert "clock reset" in msg
    assert err.sample == 200


def test_non_finite_timestamp(tmp_path):
    rows = _rows(10)
    rows[4][0] = "nan"
    p = _write(tmp_path / "walk.csv", rows)
    with pytest.raises(ReadError, match=r"walk\.csv: line 7: sample 4: timestamp nan"):
        sdcsv.read(p)


# ------------------------------------------------------------------ repaired, with a warning


def test_truncated_last_line(tmp_path):
    rows = _rows(10)
    p = _write(tmp_path / "walk.csv", rows)
    p.write_text(p.read_text() + "0.1,0.1,-0.02,0.0")  # the logger stopped mid-line 13
    rec, msgs = _read_warns(p, r"walk\.csv line 13: last line is truncated")
    assert len(rec) == 10
    np.testing.assert_array_equal(rec.t, [r[0] for r in rows])
    assert msgs[0] in rec.meta["repairs"]


def test_truncated_last_line_ending_in_separator(tmp_path):
    p = _write(tmp_path / "walk.csv", [*_rows(5), "0.05,0.1,-0.02,0.03,0.1,0.2,"])
    rec, _ = _read_warns(p, r"line 8: last line is truncated")
    assert len(rec) == 5


def _fixed_decimals_csv(path, n: int, ending: str):
    """A logger writing 4 decimals everywhere, the last value of the last row ``9.80``."""
    rows = [f"{i / 100:.4f},0.0100,-0.0200,0.0300,0.1000,0.2000,9.8066" for i in range(n)]
    path.write_text("\n".join([HEADER, *rows, f"{n / 100:.4f},0.0100,-0.0200,0.0300,"
                                              f"0.1000,0.2000,9.80"]) + ending)
    return path


def test_last_line_cut_inside_its_last_number_is_dropped(tmp_path):
    # the file stops without a line break inside 9.8066: all 7 fields are there, the last one
    # with 2 of its 4 decimals; read as 9.80 it would be a 0.07 m/s² step in the last sample
    p = _fixed_decimals_csv(tmp_path / "walk.csv", 20, ending="")
    rec, msgs = _read_warns(p, r"walk\.csv line 22: the file ends inside this line without a "
                               r"line break, and its last value '9\.80' has 2 decimals where "
                               r"the earlier rows have 4: cut off inside the number")
    assert len(rec) == 20
    np.testing.assert_array_equal(rec.acc[:, 2], 9.8066)
    assert msgs[0] in rec.meta["repairs"]


def test_last_line_that_ends_with_a_line_break_is_kept_as_written(tmp_path):
    # the same values, but the writer ended the line: 9.80 is what it wrote
    p = _fixed_decimals_csv(tmp_path / "walk.csv", 20, ending="\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = sdcsv.read(p)
    assert len(rec) == 21 and rec.acc[-1, 2] == 9.80


@pytest.mark.parametrize("last", ["9.8066", "9.80661"])
def test_complete_last_line_without_a_line_break_is_kept(tmp_path, last):
    # as many decimals as the earlier rows (or more): nothing says it was cut
    p = _fixed_decimals_csv(tmp_path / "walk.csv", 20, ending="")
    p.write_text(p.read_text().removesuffix("9.80") + last)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = sdcsv.read(p)
    assert len(rec) == 21 and rec.acc[-1, 2] == float(last)


def test_shortest_repr_rows_without_a_final_line_break_are_kept(tmp_path):
    # write_csv's repr floats vary in length, so a short last value proves nothing
    rows = _rows(10)
    p = _write(tmp_path / "walk.csv", rows)
    p.write_text(p.read_text().rstrip("\n"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = sdcsv.read(p)
    np.testing.assert_array_equal(rec.t, [r[0] for r in rows])


def test_xio_last_line_cut_inside_its_last_number_is_dropped(tmp_path):
    from strapdown.io import xio

    p = _ximu(tmp_path / "x.csv", [3 + 2 * i for i in range(10)])
    text = p.read_text().replace(",0,0,0,1\n", ",0,0,0,1.000\n")
    p.write_text(text.removesuffix("1.000\n") + "1.0")
    with pytest.warns(RepairWarning, match=r"x\.csv: last line 11: the file ends inside this "
                                           r"line .* '1\.0' has 1 decimals where the earlier "
                                           r"rows have 3.*; dropped"):
        rec = xio.read(p)
    assert len(rec) == 9


def test_tum_last_pose_cut_inside_its_last_number_is_dropped(tmp_path):
    p = tmp_path / "traj.tum"
    poses = [f"{0.1 * i:.6f} {0.5 * i:.6f} 0.000000 0.000000 0.000000 0.000000 0.000000 "
             f"1.000000" for i in range(10)]
    p.write_text("\n".join(poses) + "\n" + poses[-1].replace("0.900000", "1.000000")[:-5])
    with pytest.warns(RepairWarning, match=r"traj\.tum line 11: the file ends inside this line"):
        traj = tum.read(p)
    assert len(traj.t) == 10


def test_units_given_for_a_csv_are_checked_against_physics(tmp_path):
    # readings in g and deg/s, declared m/s² and rad/s: kept as declared; the accelerometer's
    # 1 m/s² at rest cannot be gravity
    rows = [[i / 100, 30.0, -20.0, 10.0, 0.01, 0.02, 1.0] for i in range(200)]
    p = tmp_path / "log.csv"
    p.write_text("t,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n"
                 + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    with pytest.warns(RepairWarning) as caught:
        rec = sdcsv.read(p, units={"time": "s", "acc": "m/s^2", "gyr": "rad/s"})
    msgs = [str(w.message) for w in caught]
    assert any("median accelerometer magnitude 1 m/s² is far from g" in m and "--units" in m
               for m in msgs), msgs
    # 37 rad/s (deg/s read as rad/s) is a fast but possible rate: below the 60 rad/s alarm
    assert not any("angular rate" in m for m in msgs)
    np.testing.assert_array_equal(rec.acc[:, 2], 1.0)  # nothing changed


def test_a_header_without_units_names_the_command_line_option(tmp_path):
    p = _write(tmp_path / "walk.csv", _rows(), header=HEADER.replace(" (rad/s)", ""))
    with pytest.raises(ReadError, match=r"\(command line: --units gyr=UNIT\)"):
        sdcsv.read(p)


@pytest.mark.parametrize("magic, kind", [
    (b"MATLAB 5.0 MAT-file, Platform: GLNXA64" + b" " * 88 + b"\x00\x01IM", "MATLAB v5"),
    (b"\x89HDF\r\n\x1a\n" + b"\x00" * 64, "HDF5"),
    (b"PK\x03\x04\x14\x00\x00\x00", "zip archive")])
def test_a_binary_file_forced_as_text_says_what_it_is(tmp_path, magic, kind):
    p = tmp_path / "data.bin"
    p.write_bytes(magic + b"\x00" * 200)
    with pytest.raises(ReadError, match=rf"data\.bin: .*{kind}.*, not text: .*--format"):
        load(p, format="strapdown_csv")


def test_a_file_of_another_layout_is_refused_without_repairing_its_last_line(tmp_path):
    # e.g. an IPIN logfile given to read_tum: its first line is the error, and nothing of it
    # is "repaired" first
    p = tmp_path / "log.txt"
    p.write_text("% a header line with many words in it\nACCE;0.1;0.2;0.3\nGYRO;1\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ReadError, match=r"log\.txt: line 1: 9 ' '-separated fields, "
                                            r"expected 8"):
            tum.read_tum(p)


def test_non_monotonic_timestamps(tmp_path):
    rows = _rows(10)
    rows[4], rows[5] = rows[5], rows[4]
    p = _write(tmp_path / "walk.csv", rows)
    rec, msgs = _read_warns(p, r"1 samples were out of time order \(first at sample 5 \(line "
                               r"8\)\); sorted")
    assert len(rec) == 10 and np.all(np.diff(rec.t) > 0)
    sorted_rows = sorted(rows, key=lambda r: r[0])
    np.testing.assert_array_equal(rec.gyr[:, 0], [r[1] for r in sorted_rows])
    assert rec.meta["repairs"] == msgs


def test_duplicated_timestamps_different_values(tmp_path):
    rows = _rows(10)
    rows.insert(4, [rows[3][0], 5.0, 5.0, 5.0, 0.0, 0.0, 9.0])  # line 7 repeats t of line 6
    p = _write(tmp_path / "walk.csv", rows)
    rec, msgs = _read_warns(p, r"1 samples repeat an earlier timestamp with different values "
                               r"\(first at sample 4 \(line 7\), t = 0\.03 s\); kept the first")
    assert len(rec) == 10
    np.testing.assert_array_equal(rec.gyr[3], rows[3][1:4])  # the first one is kept


def test_exact_duplicate_rows(tmp_path):
    rows = _rows(10)
    rows.insert(6, list(rows[5]))
    rows.insert(7, list(rows[5]))
    p = _write(tmp_path / "walk.csv", rows)
    rec, _ = _read_warns(p, r"2 exact duplicate samples \(same time and values, first at "
                            r"sample 6 \(line 9\)\) dropped")
    assert len(rec) == 10
    np.testing.assert_array_equal(rec.t, [r[0] for r in _rows(10)])


@pytest.mark.parametrize("bad", ["nan", "inf", "-Inf", "NaN"])
def test_nan_inf_samples_kept_and_flagged(tmp_path, bad):
    rows = _rows(10)
    rows[3][3] = bad
    rows[7][3] = "nan"
    p = _write(tmp_path / "walk.csv", rows)
    rec, _ = _read_warns(p, r"gyr_z has 2 samples with NaN/Inf \(first at sample 3 \(line "
                            r"6\)\); samples kept and marked valid=False")
    assert len(rec) == 10  # nothing dropped
    np.testing.assert_array_equal(rec.valid, [i not in (3, 7) for i in range(10)])
    assert not np.isfinite(rec.gyr[3, 2]) and np.isnan(rec.gyr[7, 2])
    assert np.isfinite(rec.gyr[rec.valid]).all()


def test_gaps_reported_not_filled(tmp_path):
    rows = _rows(100)
    for r in rows[60:]:
        r[0] += 0.5  # half a second missing after sample 59
    p = _write(tmp_path / "walk.csv", rows)
    rec, msgs = _read_warns(p, r"1 gaps longer than 0\.05 s; largest 0\.51 s from t = 0\.59 s "
                               r"to 1\.1 s \(after sample 59 \(line 62\)\); not filled")
    assert len(rec) == 100 and rec.valid.all()


def test_notes_equal_warnings_and_nothing_lost():
    t = np.array([0.0, 0.01, 0.03, 0.02, 0.04, 0.04, 0.05, 0.05, 0.06, 0.5])
    a = np.arange(10.0)[:, None] * np.ones(3)
    a[6:8] = 7.0  # exact duplicate at 0.05
    a[5, 0] = -1.0  # conflicting duplicate at 0.04
    a[8, 1] = np.nan
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t2, ch, valid, notes = clean_time_series(t, {"acc": a, "mag": None}, source="x")
    assert [str(w.message) for w in caught] == notes and len(notes) == 5
    assert ch["mag"] is None
    # 10 samples in, 2 duplicates dropped (both reported), the NaN one kept and flagged
    assert len(t2) == 8 and valid.sum() == 7 and not valid[6]
    np.testing.assert_array_equal(t2, [0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.5])
    np.testing.assert_array_equal(ch["acc"][4], [4, 4, 4])


# ------------------------------------------------------------------ the other text readers


def _ipin_lines(n: int = 40) -> list[str]:
    out = ["% LogFile created by the 'GetSensorData' App for Android.", "% Model: test"]
    for i in range(n):
        ta, ts = 0.05 + 0.02 * i, 1000.0 + 0.02 * i
        out.append(f"ACCE;{ta:.4f};{ts:.4f};0.1;0.2;9.8;3")
        out.append(f"GYRO;{ta + 0.001:.4f};{ts + 0.001:.4f};0.01;0.02;0.03;3")
    return out


def test_ipin_truncated_last_line(tmp_path):
    p = tmp_path / "log.txt"
    lines = _ipin_lines()
    p.write_text("\n".join(lines) + "\nACCE;0.8700;1000.8200;0.1\n")
    with pytest.warns(RepairWarning, match=rf"log\.txt line {len(lines) + 1}: last line is "
                                           r"truncated"):
        rec = ipin.read(p)
    assert 35 <= len(rec) <= 40 and rec.truth is None


def test_ipin_text_in_number_field(tmp_path):
    lines = _ipin_lines()
    lines[9] = lines[9].replace("0.02;0.03", "0.02;x0.03")  # a GYRO line
    p = tmp_path / "log.txt"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReadError) as e:
        ipin.read(p)
    assert "log.txt" in str(e.value) and e.value.line == 10 and e.value.column == "GYRO z"
    assert "'x0.03' is not a number" in str(e.value)


def test_ipin_without_gyroscope(tmp_path):
    p = tmp_path / "log.txt"
    p.write_text("\n".join(ln for ln in _ipin_lines() if not ln.startswith("GYRO")) + "\n")
    with pytest.raises(ReadError, match=r"log\.txt: no GYRO lines"):
        ipin.read(p)


def test_ipin_nan_reading_flags_the_sample(tmp_path):
    lines = _ipin_lines()
    lines[2 + 2 * 10 + 1] = lines[2 + 2 * 10 + 1].replace("0.01;0.02", "NaN;0.02")  # GYRO 10
    p = tmp_path / "log.txt"
    p.write_text("\n".join(lines) + "\n")
    with pytest.warns(RepairWarning, match=r"\(GYRO\): GYRO has 1 samples with NaN/Inf"):
        rec = ipin.read(p)
    assert len(rec) >= 38 and 1 <= (~rec.valid).sum() <= 2  # the neighbouring ACCE samples
    assert np.isfinite(rec.gyr[rec.valid]).all()


def test_msindoor_text_in_number_field(tmp_path):
    rows = ["#\tstartTime:1000000000000"]
    for i in range(20):
        ts = 1000000000000 + 20 * i
        rows += [f"{ts}\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3",
                 f"{ts}\tTYPE_GYROSCOPE\t0.0\t0.0\t0.0\t3"]
    rows[11] = rows[11].replace("9.8", "9,8")
    p = tmp_path / "trace.txt"
    p.write_text("\n".join(rows) + "\n")
    with pytest.raises(ReadError, match=r"trace\.txt: line 12: column 'TYPE_ACCELEROMETER z': "
                                        r"'9,8' is not a number"):
        msindoor.read(p)


def test_tum_bad_lines(tmp_path):
    p = tmp_path / "traj.txt"
    p.write_text("# t x y z qx qy qz qw\n0 0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n")
    with pytest.raises(ReadError, match=r"traj\.txt: line 3: 7 ' '-separated fields"):
        tum.read_tum(p)
    p.write_text("0 0 0 0 0 0 0 1\n1 0 zero 0 0 0 0 1\n")
    with pytest.raises(ReadError, match=r"line 2: column 'ty': 'zero' is not a number"):
        tum.read_tum(p)
    p.write_text("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 0\n")
    with pytest.raises(ReadError, match=r"line 2: sample 1: quaternion is zero"):
        tum.read_tum(p)


def test_tum_non_unit_quaternion_normalised(tmp_path):
    p = tmp_path / "traj.txt"
    p.write_text("0 0 0 0 0 0 0 2\n1 0 0 0 0 0 0 1\n")
    with pytest.warns(RepairWarning, match=re.escape("1 quaternions are not unit (first at "
                                                     "line 1, norm 2); normalised")):
        _, _, q = tum.read_tum(p)
    np.testing.assert_array_equal(q, [[1, 0, 0, 0], [1, 0, 0, 0]])


def test_block_written_twice_is_not_a_clock_reset(tmp_path):
    rows = _rows(300)
    rows = rows[:200] + [list(r) for r in rows[100:150]] + rows[200:]  # 0.5 s logged again
    p = _write(tmp_path / "walk.csv", rows)
    with pytest.warns(RepairWarning) as caught:
        rec = sdcsv.read(p)
    msgs = [str(w.message) for w in caught]
    assert any("50 samples were out of time order (first at sample 200 (line 203))" in m
               for m in msgs)
    assert any("50 exact duplicate samples" in m for m in msgs)
    assert len(rec) == 300
    np.testing.assert_array_equal(rec.t, [r[0] for r in _rows(300)])


def test_ipin_sensor_clock_reset(tmp_path):
    lines = ["% LogFile created by the 'GetSensorData' App for Android."]
    delay = np.random.default_rng(0).uniform(0, 0.006, 100)
    for i in range(100):  # app clock jitters; the sensor clock restarts at sample 60
        ta = 0.05 + 0.02 * i + delay[i]
        ts = 1000.0 + 0.02 * i if i < 60 else 0.02 * (i - 60)
        lines += [f"ACCE;{ta:.4f};{ts:.4f};0.1;0.2;9.8;3",
                  f"GYRO;{ta + 0.001:.4f};{ts:.4f};0.01;0.02;0.03;3"]
    p = tmp_path / "log.txt"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReadError) as e:
        ipin.read(p, clock="sensor")
    assert "log.txt (ACCE SensorTimestamp)" in str(e.value) and "clock reset" in str(e.value)
    assert (e.value.line, e.value.sample) == (122, 60)
    assert "clock='app'" in str(e.value)
    # by default the reader falls back to the app clock and warns why (its timing jitters)
    with pytest.warns(RepairWarning, match="SensorTimestamps not used.*clock reset"):
        rec = ipin.read(p)
    assert rec.meta["clock"]["used"] == "app clock as recorded"
    # the first ACCE sample precedes the first GYRO one: trimmed, not extrapolated
    assert len(rec) == 99 and rec.meta["trim"]["dropped_at_start"] == 1
    assert any("SensorTimestamps not used" in n and "clock reset" in n
               for n in rec.meta["repairs"])


# ------------------------------------------------------------------ round 11 QA pass


XIMU_HEADER = ("Packet number,Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),"
               "Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)")


def _ximu(path, packets, n_extra_cols=0):
    rows = [f"{p},{0.1 * i:.3f},0,0,0,0,1" for i, p in enumerate(packets)]
    path.write_text(XIMU_HEADER + "\n" + "\n".join(rows) + "\n")
    return path


def test_ximu_packet_order_is_checked(tmp_path):
    from strapdown.io import xio

    good = [3 + 2 * i for i in range(40)]
    # a block written twice (rows 10..14 again after row 20): the copies are dropped
    p = tmp_path / "dup.csv"
    text = _ximu(p, good).read_text().splitlines()
    p.write_text("\n".join(text[:22] + text[11:16] + text[22:]) + "\n")
    with pytest.warns(RepairWarning, match=r"5 rows repeat an earlier row exactly.*line 23"):
        rec = xio.read(p)
    assert len(rec) == 40
    np.testing.assert_array_equal(rec.meta["packet_number"], good)
    np.testing.assert_allclose(rec.gyr[:, 0], np.radians(0.1 * np.arange(40)), atol=1e-12)
    # two rows swapped: sorted back by packet number, values follow their packets
    swapped = list(good)
    swapped[5], swapped[6] = swapped[6], swapped[5]
    with pytest.warns(RepairWarning, match=r"1 rows were out of packet order.*line 8"):
        rec = xio.read(_ximu(tmp_path / "swap.csv", swapped))
    np.testing.assert_array_equal(rec.meta["packet_number"], good)
    assert rec.gyr[5, 0] > rec.gyr[6, 0]  # row 6 of the file (0.6 °/s) now comes first
    # a 16-bit counter wrap is not an error
    wrapped = [(65500 + 2 * i) % 65536 for i in range(40)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(xio.read(_ximu(tmp_path / "wrap.csv", wrapped))) == 40
    # a big step back cannot be ordered without times
    back = good[:20] + [g - 1000 for g in good[20:]]
    with pytest.raises(ReadError, match="packet number steps back from 41 to -957") as e:
        xio.read(_ximu(tmp_path / "back.csv", back))
    assert e.value.line == 22


def test_nul_bytes_and_utf16_are_named(tmp_path):
    p = _write(tmp_path / "nul.csv", _rows(20))
    raw = p.read_bytes()
    cut = raw.index(b"\n0.1,") + 3
    p.write_bytes(raw[:cut] + b"\x00" * 500 + raw[cut:])
    with pytest.raises(ReadError, match="NUL bytes in a text file") as e:
        load(p)
    assert e.value.line == 13  # 2 comment/header lines + rows 0..9, the NULs are in row 10
    u = tmp_path / "u16.csv"
    u.write_bytes(_write(tmp_path / "plain.csv", _rows(5)).read_text().encode("utf-16"))
    with pytest.raises(ReadError, match="UTF-16 text; save it as UTF-8"):
        load(u)


def test_long_garbage_field_is_shortened_in_the_message(tmp_path):
    rows = _rows(10)
    rows[4] = f"0.04,{'x' * 5000},-0.02,0.03,0.1,0.2,9.81"
    with pytest.raises(ReadError, match="line 7: column 'gyr_x'") as e:
        sdcsv.read(_write(tmp_path / "g.csv", rows))
    assert len(str(e.value)) < 200


def test_unrecognised_matlab_file_lists_its_variables(tmp_path):
    import scipy.io

    p = tmp_path / "gt.mat"
    scipy.io.savemat(p, {"GCP_meters": np.zeros((3, 2)), "expID": 31.0})
    with pytest.raises(ReadError, match=r"MATLAB/HDF5 variables: GCP_meters, expID"):
        load(p)
    p.write_bytes(p.read_bytes()[:128])  # header only
    with pytest.raises(ReadError, match="no readable variables"):
        load(p)


def test_axis_flip_of_inf_reading_warns_only_once_as_a_repair():
    from strapdown.io._common import FLIP_YZ, apply_axes

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (out,) = apply_axes(FLIP_YZ, np.array([[np.inf, 1.0, 2.0], [1.0, 2.0, 3.0]]))
    np.testing.assert_array_equal(out[1], [1.0, -2.0, -3.0])
    assert not np.isfinite(out[0]).all()


def test_empty_field_in_an_xio_file_gets_the_hint(tmp_path):
    from strapdown.io import xio

    p = _ximu(tmp_path / "e.csv", [3 + 2 * i for i in range(10)])
    lines = p.read_text().splitlines()
    lines[4] = lines[4].replace(",0,0,0,", ",,0,0,", 1)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReadError, match=r"line 5: column 'Gyroscope Y \(deg/s\)': '' is not a "
                                        r"number \(empty field; write nan"):
        xio.read(p)
