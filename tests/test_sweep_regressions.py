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


def _walk(n: int = 500) -> sd.Trajectory:
    """A 10 m circle walked in 5 s at 100 Hz, level, with a heading that follows it."""
    t = np.arange(n) / 100.0
    a = 2 * np.pi * t / t[-1]
    pos = np.column_stack([1.6 * np.sin(a), 1.6 * (1 - np.cos(a)), 0.02 * np.sin(3 * a)])
    q = np.column_stack([np.cos(a / 2), np.zeros(n), np.zeros(n), np.sin(a / 2)])
    return sd.Trajectory(t=t, pos=pos, vel=np.gradient(pos, t, axis=0), quat_wxyz=q,
                         flags=np.zeros(n, np.uint8), mode="foot")


def test_eval_reads_the_csv_that_track_writes(tmp_path, capsys):
    # Was: 'strapdown eval EST.csv REF' on track's own CSV failed with a TUM parse error
    # ("line 2: 19 ' '-separated fields, expected 8").
    traj = _walk()
    csv, tum = traj.write_csv(tmp_path / "est.csv"), traj.write_tum(tmp_path / "est.tum")
    rng = np.random.default_rng(0)
    ref_pos = traj.pos + rng.normal(0, 0.05, traj.pos.shape)
    ref = sd.write_tum(tmp_path / "ref.tum", traj.t, ref_pos, traj.quat_wxyz)
    t, pos, q = sd.evaluation.read_trajectory(csv)
    np.testing.assert_array_equal(pos, traj.pos)
    np.testing.assert_array_equal(q, traj.quat_wxyz)
    assert main(["eval", str(csv), str(ref), "--align", "none"]) == 0
    out_csv = capsys.readouterr().out
    assert main(["eval", str(tum), str(ref), "--align", "none"]) == 0
    out_tum = capsys.readouterr().out
    # the same numbers as from the TUM file; ATE with no alignment is the noise's RMS
    assert out_csv.split("\n", 1)[1] == out_tum.split("\n", 1)[1]
    rms = np.sqrt(np.mean(np.sum((ref_pos - traj.pos) ** 2, axis=1)))
    assert f"ATE 3-D RMSE {rms:.3f} m" in out_csv
    ev = sd.evaluate(str(csv), str(ref), align="none")
    assert ev.ate["rmse"] == pytest.approx(rms, rel=1e-9)
    # a damaged row is named by its line
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(csv.read_text().splitlines()[:4]) + "\n1,2,3\n")
    assert main(["eval", str(bad), str(ref)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: line 5:" in err and "expected 12" in err


def _sim_csv(tmp_path: Path, motion: str = "sphere", **kw) -> Path:
    """A short simulated recording written as strapdown's CSV (no dataset needed)."""
    out = tmp_path / f"{motion}.csv"
    args = ["simulate", "--motion", motion, "-o", str(out), "--poses", "3", "--hold", "1"]
    for k, v in kw.items():
        args += [f"--{k}", str(v)]
    assert main(args) == 0
    return out


@pytest.mark.parametrize("method", ["madgwick", "tilt"])
def test_orient_refuses_gyro_option_for_methods_without_a_bias_prior(tmp_path, capsys, method):
    # Was: '--gyro raw' was silently ignored by every method but mekf.
    src = _sim_csv(tmp_path)
    capsys.readouterr()
    out = tmp_path / "o.csv"
    assert main(["orient", str(src), "--method", method, "--gyro", "raw", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--gyro" in err and "mekf" in err and method in err
    assert not out.exists()
    assert main(["orient", str(src), "--gyro", "raw", "-o", str(out)]) == 0  # mekf takes it
    assert out.exists()


def _cut_broad(dst: Path, n: int) -> Path:
    """The first ``n`` samples of a BROAD trial, saved in BROAD's own layout."""
    import scipy.io

    m = scipy.io.loadmat(DATA / "broad" / "01_undisturbed_slow_rotation_A.mat")
    total = len(m["imu_gyr"])
    cut = {k: (v[:n] if np.ndim(v) >= 1 and len(v) == total else v) for k, v in m.items()
           if not k.startswith("__")}
    scipy.io.savemat(dst, cut)
    return dst


@needs_data
def test_orient_report_says_no_sample_scored_instead_of_nan_rmse(tmp_path, capsys):
    # Was: the first 2 s of a BROAD trial (no 'movement' sample) gave a report whose RMSE rows
    # read "nan °" (the terminal already said "no sample to score").
    src = _cut_broad(tmp_path / "short.mat", 571)
    assert not sd.load(src).truth.movement.any()  # the premise
    html = tmp_path / "r.html"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["orient", str(src), "-o", str(tmp_path / "o.csv"),
                     "--report", str(html)]) == 0
    assert "no sample to score" in capsys.readouterr().out
    text = html.read_text(encoding="utf-8")
    assert "No sample to score" in text
    assert ">nan<" not in text.lower()


@pytest.mark.parametrize("argv, flag", [
    (["gyro", "--method", "min-max"], "--method"), (["gyro", "--g", "9.8"], "--g"),
    (["mag", "--latitude", "45"], "--latitude"), (["accel", "--no-acc"], "--no-acc"),
    (["gyro", "--height", "30"], "--height"), (["accel", "--height", "30"], "--height")])
def test_calibrate_refuses_options_that_its_fit_would_ignore(tmp_path, capsys, argv, flag):
    # Was: another fit's option (gyro --method, mag --latitude, accel --no-acc, --height
    # without --latitude) was ignored without a word.
    src = _sim_csv(tmp_path, "six_sides")
    capsys.readouterr()
    out = tmp_path / "c.json"
    assert main(["calibrate", argv[0], str(src), *argv[1:], "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert flag in err and not out.exists()


def test_calibrate_accel_refuses_a_latitude_outside_90_degrees(tmp_path, capsys):
    # Was: --latitude 120 gave normal gravity at 60° (the sine folds it) and a "good" fit.
    from strapdown.calibration import gravity_at

    src = _sim_csv(tmp_path, "six_sides")
    capsys.readouterr()
    for lat in ("120", "-90.5", "nan"):
        assert main(["calibrate", "accel", str(src), "--method", "six-side", "--latitude", lat,
                     "-o", str(tmp_path / "c.json")]) == 2
        assert f"--latitude {float(lat):g}" in capsys.readouterr().err
    with pytest.raises(ValueError, match="latitude"):
        gravity_at(120.0)
    # in range: WGS-84 normal gravity, 9.7803 m/s² at the equator and 9.8322 at a pole
    assert gravity_at(0.0) == pytest.approx(9.7803253359)
    assert gravity_at(-90.0) == pytest.approx(9.8321849378, abs=1e-7)


def test_calibrate_gyro_says_why_a_plot_asked_for_is_not_written(tmp_path, capsys):
    # Was: 'calibrate gyro FILE --plot P.png' on a recording with rest phases (not wholly at
    # rest) wrote no plot and said nothing.
    src = _sim_csv(tmp_path, "six_sides", hold=2)
    capsys.readouterr()
    png = tmp_path / "g.png"
    assert main(["calibrate", "gyro", str(src), "--plot", str(png), "-o",
                 str(tmp_path / "g.json")]) == 0
    out = capsys.readouterr().out
    assert "rest phases" in out and not png.exists()
    assert f"no plot written to {png}" in out and "static mean" in out


def test_foot_no_rest_warning_reads_as_a_sentence_when_nothing_is_at_rest():
    # Was: "no rest at the start (first zero-velocity sample none)".
    n = 300
    t = np.arange(n) / 100.0
    w = 2.0 + np.sin(7 * t)  # always turning: never a zero-velocity sample
    gyr = np.column_stack([w, 0.5 * w, np.zeros(n)])
    acc = np.column_stack([3 * np.sin(5 * t), np.zeros(n), np.full(n, 9.81)])
    rec = sd.Recording(t=t, gyr=gyr, acc=acc, source="spin.csv")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = sd.track(rec, mode="foot")
    text = [str(c.message) for c in caught]
    assert any("no rest at the start (no zero-velocity sample at all)" in m for m in text), text
    assert not any("sample none" in m for m in text)
    assert not traj.zupt.any()


def test_track_strapdown_mag_on_a_6dof_recording_warns(tmp_path):
    # Was: '--mode strapdown --mag' on a recording without magnetometer ran 6-D silently
    # ('--mode foot --mag' warned).
    n = 200
    t = np.arange(n) / 100.0
    rec = sd.Recording(t=t, gyr=np.zeros((n, 3)), acc=np.tile([0.0, 0.0, 9.81], (n, 1)))
    src = sd.write_csv(rec, tmp_path / "six.csv")
    assert sd.load(src).mag is None
    for mode in ("strapdown", "foot"):  # both say so now
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert main(["track", str(src), "--mode", mode, "--mag"]) == 0
        hits = [str(c.message) for c in caught if "no magnetometer" in str(c.message)]
        assert len(hits) == 1 and str(src) in hits[0], (mode, hits)
    with warnings.catch_warnings(record=True) as caught:  # not asked for: no warning
        warnings.simplefilter("always")
        assert main(["track", str(src), "--mode", "strapdown"]) == 0
    assert not [c for c in caught if "no magnetometer" in str(c.message)]


def test_outputs_into_a_missing_folder_name_the_folder(tmp_path, capsys):
    # Was: "cannot write the orientation CSV: No such file or directory" (the HTML report
    # already said "the folder ... does not exist").
    src = _sim_csv(tmp_path)
    capsys.readouterr()
    gone = tmp_path / "no" / "such"
    for argv, what in ((["orient", str(src), "-o", str(gone / "o.csv")], "orientation CSV"),
                       (["track", str(src), "-o", str(gone / "t.tum")], "TUM trajectory"),
                       (["orient", str(src), "--plot", str(gone / "p.png")], "plot")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"cannot write the {what}: the folder {gone} does not exist" in err, err
    assert not (tmp_path / "no").exists()


def test_eval_takes_track_csv_as_reference_and_as_orientation_estimate(tmp_path, capsys):
    # Was: as REFERENCE "content not recognised as any known format"; with --orientation
    # "not an orientation estimate".
    traj = _walk()
    csv, tum = traj.write_csv(tmp_path / "ref.csv"), traj.write_tum(tmp_path / "ref.tum")
    est = sd.write_tum(tmp_path / "est.tum", traj.t, traj.pos + [0.3, -0.2, 0.0],
                       traj.quat_wxyz)
    results = []
    for ref in (csv, tum):
        assert main(["eval", str(est), str(ref), "--align", "none"]) == 0
        results.append(capsys.readouterr().out.split("\n", 1)[1])
    assert results[0] == results[1]
    assert "ATE 3-D RMSE 0.361 m" in results[0]  # |(0.3, -0.2, 0)| = 0.3606 m everywhere
    # its orientations scored against themselves (TUM copy): zero error
    assert main(["eval", str(csv), str(tum), "--orientation"]) == 0
    assert "RMSE total 0.000°" in capsys.readouterr().out


def test_eval_explains_an_orientation_csv_or_a_single_pose_given_as_the_estimate(
        tmp_path, capsys):
    # Was: "line 1: 27 ' '-separated fields, expected 8" for an orient CSV, and "associate:
    # need at least 2 estimate ..." (no file named) for a single pose.
    traj = _walk()
    ref = traj.write_tum(tmp_path / "ref.tum")
    ori = tmp_path / "o.orient.csv"
    ori.write_text("t (s),quat_w,quat_x,quat_y,quat_z,roll (deg),pitch (deg),yaw (deg)\n"
                   "0,1,0,0,0,0,0,0\n0.01,1,0,0,0,0,0,0\n")
    assert main(["eval", str(ori), str(ref)]) == 2
    err = capsys.readouterr().err
    assert str(ori) in err and "--orientation" in err and "fields" not in err
    one = tmp_path / "one.tum"
    one.write_text("0.1 0 0 0 0 0 0 1\n")
    assert main(["eval", str(one), str(ref)]) == 2
    err = capsys.readouterr().err
    assert f"{one}: 1 pose(s)" in err and "at least 2" in err


def test_magnetometer_plot_as_svg_stays_small(tmp_path):
    # Was: every sample a vector marker: 'calibrate mag' of a 200 s BROAD trial with
    # '--plot p.svg' wrote a 23 MB SVG in 8 s (the PNG is unchanged by the fix).
    from strapdown.calibration.plot import plot_magnetometer

    rng = np.random.default_rng(1)
    d = rng.normal(size=(10_000, 3))
    field = 48.0 * d / np.linalg.norm(d, axis=1, keepdims=True)
    raw = field * [1.1, 0.95, 1.0] + [12.0, -7.0, 3.0]
    cal = sd.calibrate_magnetometer(raw)
    assert cal.hard_iron == pytest.approx([12.0, -7.0, 3.0], abs=0.5)
    svg = plot_magnetometer(raw, cal, tmp_path / "m.svg")
    text = svg.read_text(encoding="utf-8")
    assert "<image" in text  # the markers as one embedded raster per panel
    assert svg.stat().st_size < 1_500_000


@pytest.mark.parametrize("command", ["record", "stream"])
def test_record_and_stream_say_the_sensor_asked_for_is_not_on_the_board(tmp_path, capsys,
                                                                        command):
    # Was: "no sample frame decoded (16287 bytes read); is it a strapdown stream ... at the
    # right baud rate?" for a good capture of sensor 0 read with --sensor 4.
    from strapdown.devices.simulated import simulated_stream

    cap = tmp_path / "cap.bin"
    cap.write_bytes(simulated_stream("ICM-20948", duration=1.0, sensor=2))
    out = tmp_path / "r.csv"
    extra = ["-o", str(out)] if command == "record" else []
    assert main([command, str(cap), "--sensor", "4", *extra]) == 2
    err = capsys.readouterr().err
    assert "no samples of sensor 4 (--sensor); the stream holds sensor 2" in err
    assert "baud" not in err and not out.exists()
    assert main([command, str(cap), "--sensor", "2", *extra]) == 0
    if command == "record":
        assert len(sd.load(out)) == 100


def _handheld_walk(tmp_path: Path) -> Path:
    """The simulator's hand-held walk (no barometer, no date) as strapdown CSV."""
    out = tmp_path / "walk.csv"
    assert main(["simulate", "--motion", "report_walk", "-o", str(out)]) == 0
    return out


def test_track_handheld_prints_a_warning_once_not_again_as_a_note(tmp_path, capsys):
    # Was: "no barometer; ..." on stderr as a PdrWarning and again on stdout as "note: ...";
    # a folder run printed it as "FILE: note: FILE: no barometer" beside the warning.
    walk = _handheld_walk(tmp_path)
    capsys.readouterr()
    for argv in (["track", str(walk), "--mode", "handheld"],
                 ["track", str(walk), str(walk.with_name("walk2.csv")), "--mode", "handheld"]):
        if len(argv) > 4:
            walk.with_name("walk2.csv").write_bytes(walk.read_bytes())
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            main(argv)
        cap = capsys.readouterr()
        said = [str(c.message) for c in caught] + cap.out.splitlines() + cap.err.splitlines()
        baro = [s for s in said if "no barometer" in s]
        assert len(baro) == len(argv) - 3, baro  # once per recording
        assert not any(s.count(str(walk)) > 1 for s in said)


def test_track_handheld_declination_note_names_the_command_line_options(tmp_path, capsys):
    # Was: "(give declination_deg= for true north)", the Python keyword only.
    walk = _handheld_walk(tmp_path)
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["track", str(walk), "--mode", "handheld"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "declination 0°" in ln)
    assert "--declination DEG" in line and "--start-latlon" in line


def _unwritable_for_root() -> Path | None:
    """A path that os.access says root may write but a write fails (sysfs), or None."""
    import os

    p = Path("/sys/strapdown_probe.html")
    if os.name != "posix" or os.geteuid() != 0 or not os.access("/sys", os.W_OK):
        return None
    try:
        with open(p, "ab"):
            return None
    except OSError:
        return p


@pytest.mark.skipif(_unwritable_for_root() is None,
                    reason="needs root and a folder whose writes fail despite os.access (sysfs)")
def test_report_path_that_cannot_be_written_is_refused_before_the_work(capsys):
    # Was: as root, os.access passed /sys/b.html, so 'bench --report' ran the whole benchmark
    # and only then failed to write it.
    from strapdown.report import ReportError, check_writable

    p = _unwritable_for_root()
    with pytest.raises(ReportError, match="cannot write the HTML report"):
        check_writable(p)
    assert main(["bench", "--builtin", "--quick", "--report", str(p)]) == 2
    cap = capsys.readouterr()
    assert "cannot write the HTML report" in cap.err
    assert "repetition" not in cap.out + cap.err  # refused before any benchmark ran


@pytest.mark.parametrize("mode", ["foot", "strapdown", "handheld"])
def test_time_stamp_errors_print_plain_numbers_not_numpy_reprs(mode):
    # Was: "sample 1 (t=np.float64(0.0)) is not" (numpy 2's repr of a scalar).
    n = 100
    t = np.arange(n) / 100.0
    t[40] = t[39]
    rec = sd.Recording(t=t, gyr=np.zeros((n, 3)), acc=np.tile([0.0, 0.0, 9.81], (n, 1)),
                       source="dup.csv")
    with pytest.raises(ValueError) as e:
        sd.track(rec, mode=mode)
    msg = str(e.value)
    assert "np.float64" not in msg and "dup.csv" in msg
    assert "40" in msg and "0.39" in msg  # the sample and its time


def test_simulate_refuses_a_motion_name_a_negative_duration_and_a_rate_list_of_wrong_length():
    # Was: AttributeError "'str' object has no attribute 'duration'"; duration=-1 an empty
    # recording without a word; rate=[100, 200] for three IMUs a numpy broadcast error.
    m = sd.Motion.rotation_sequence("sphere", 4, hold=0.5)
    with pytest.raises(TypeError, match="motion must be a Motion"):
        sd.simulate("sphere", "ideal", 100.0)
    with pytest.raises(TypeError, match="motion must be a Motion"):
        sd.simulate_rig("sphere")
    with pytest.raises(ValueError, match="duration must be"):
        sd.simulate(m, "ideal", 100.0, duration=-1.0)
    with pytest.raises(ValueError, match="rate has 2 values for 3 IMUs"):
        sd.simulate_rig(m, rate=[100.0, 200.0])
    # what still works: 0 s is one sample; one rate per IMU
    assert len(sd.simulate(m, "ideal", 100.0, duration=0.0)) == 1
    rig = sd.simulate_rig(m, rate=[100.0, 200.0, 50.0])
    # (the stamps carry 0.5 ms jitter, so the median rate is near, not at, the nominal)
    assert [r.rate for r in rig.imus] == pytest.approx([100.0, 200.0, 50.0], rel=0.02)


def test_fuse_mag_warns_when_the_magnetometers_disagree_uncalibrated():
    # Was: fuse_imus(mag=True) (strapdown fuse --mag, "only if each is calibrated") averaged
    # magnetometers with different hard iron without a word.
    m = sd.Motion.rotation_sequence("sphere", 8, hold=0.5)
    for models, expect in ((("ideal", "ideal", "ideal"), 0),
                           (("LSM9DS1", "ICM-20948", "BNO055"), 2)):
        rig = sd.simulate_rig(m, models, seed=3)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            fused = sd.fuse_imus(list(rig.imus), mag=True)
        said = [str(c.message) for c in caught if "differs from the first one's" in
                str(c.message)]
        assert len(said) == expect, said
        assert fused.mag is not None and np.isfinite(fused.mag).all()
    assert all("calibrate" in s for s in said)


def test_track_fixes_that_are_not_tum_say_what_the_file_was_for(tmp_path, capsys):
    # Was: only the TUM reader's "line 1: 9 ' '-separated fields, expected 8" for --fixes.
    src = _sim_csv(tmp_path)
    capsys.readouterr()
    bad = tmp_path / "fixes.txt"
    bad.write_text("% a phone log, not poses\n1;2;3\n")
    assert main(["track", str(src), "--fixes", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"fixes: {bad}: line 1" in err and "expected a TUM file of position fixes" in err


def test_navigation_settings_out_of_range_are_refused_by_name():
    # Was: StrapdownSettings(g=nan) gave all-NaN positions silently, DetectorSettings(ratio=0)
    # a bare ZeroDivisionError, FootSettings(gyr_noise=-1) or (g=0) ran on.
    n = 200
    t = np.arange(n) / 100.0
    rec = sd.Recording(t=t, gyr=np.zeros((n, 3)), acc=np.tile([0.0, 0.0, 9.81], (n, 1)))
    for mode, kw, name in (("strapdown", dict(g=float("nan")), "StrapdownSettings.g"),
                           ("foot", dict(gyr_noise=-1.0), "FootSettings.gyr_noise"),
                           ("foot", dict(g=0.0), "FootSettings.g"),
                           ("foot", dict(acc_attitude=2.0), "FootSettings.acc_attitude")):
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            sd.track(rec, mode=mode, **kw)
    with pytest.raises(ValueError, match=r"DetectorSettings\.ratio"):
        sd.DetectorSettings(ratio=0.0)
    with pytest.raises(TypeError, match="DetectorSettings"):
        sd.FootSettings(detector=None)
    # the defaults and zeros that mean "off" still run
    sd.DetectorSettings(recover_gap=0.0, extra_gap=0.0, rest_s=0.0)
    traj = sd.track(rec, mode="foot", level_sigma=0.0, zupt_pivot_height=0.0)
    assert np.isfinite(traj.pos).all()
    assert np.isfinite(sd.track(rec, mode="strapdown", g=9.81).pos).all()


def test_pdr_count_settings_given_as_floats_are_refused_by_name():
    # Was: PdrSettings(hde_half_window=3.0) failed inside the drift elimination with
    # "TypeError: slice indices must be integers or None".
    for name in ("hde_half_window", "min_run", "hde_directions"):
        with pytest.raises(ValueError, match=rf"PdrSettings\.{name} must be a whole number"):
            sd.pdr.PdrSettings(**{name: 3.0})
    s = sd.pdr.PdrSettings(hde_half_window=np.int64(2), min_run=4, hde_directions=4)
    assert s.hde_half_window == 2


def test_evaluate_refuses_mismatched_or_backward_series_and_a_zero_rpe_interval():
    # Was: times of another length than the positions gave numpy's "fp and xp are not of the
    # same length"; times in decreasing order "the time ranges do not overlap: estimate
    # 9.900…0.000 s"; rpe_delta_m=0 an RPE of exactly 0; checkpoint_align='xyz' was accepted.
    t = np.arange(100) / 10.0
    p = np.column_stack([t, np.sin(t), 0 * t])
    with pytest.raises(ValueError, match=r"shape \(50,\).*\(100, 3\)"):
        sd.evaluate((t[:50], p), (t, p))
    with pytest.raises(ValueError, match="the estimate's times go back at sample 1"):
        sd.evaluate((t[::-1], p), (t, p))
    with pytest.raises(ValueError, match="the reference's times go back"):
        sd.evaluate((t, p), (t[::-1], p))
    with pytest.raises(ValueError, match="rpe_delta_m must be a finite number > 0"):
        sd.evaluate((t, p), (t, p), rpe_delta_m=0)
    with pytest.raises(ValueError, match="checkpoint_align='xyz'"):
        sd.evaluate((t, p), (t, p), checkpoint_align="xyz")
    ev = sd.evaluate((t, p + [0.0, 0.0, 0.5]), (t, p), align="none")
    assert ev.ate["rmse"] == pytest.approx(0.5)
