"""The command line: demo on the bundled recording, orient on a real file, clear errors."""

from pathlib import Path

import numpy as np
import pytest

from strapdown.cli import main

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared datasets not found at {DATA}")


def test_demo_runs_on_bundled_recording(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    png = tmp_path / "demo_orientation.png"
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for method in ("madgwick", "mahony", "complementary", "seed-kf", "tilt"):
        assert method in out
    assert "9963 samples" in out


def test_demo_figures_are_physical(tmp_path):
    from strapdown.demo import run_demo

    res = run_demo(tmp_path)
    for method, r in res.items():
        assert all(np.isfinite(v) for v in r.values()), method
    # At rest a fused filter must agree with the accelerometer's gravity to a few degrees:
    # a sign or frame error would give tens of degrees. (9-D Madgwick is pulled off by this
    # recording's disturbed field, which is part of what the demo shows.)
    assert res["madgwick 6-D"]["rest_tilt_rms_deg"] < 2.0
    assert res["tilt"]["rest_tilt_rms_deg"] < 0.5  # eq 3.33 *is* the accelerometer's tilt
    # the foot INS's claimed 1σ at the end bounds how far its path strays from the straight line
    foot = res["foot INS"]
    assert foot["lateral_rms_m"] < foot["claimed_sigma_end_m"] < 2.0


@needs_data
def test_orient_writes_csv_and_scores_against_truth(tmp_path, capsys):
    src = DATA / "broad" / "01_undisturbed_slow_rotation_A.mat"
    out = tmp_path / "o.csv"
    png = tmp_path / "o.png"
    assert main(["orient", str(src), "--method", "madgwick", "-o", str(out),
                 "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "total" in text and "RMSE" in text
    arr = np.loadtxt(out, delimiter=",", skiprows=1)
    assert arr.shape[1] == 8
    np.testing.assert_allclose(np.linalg.norm(arr[:, 1:5], axis=1), 1.0, atol=1e-6)
    assert png.stat().st_size > 10_000
    assert "claimed" not in text  # Madgwick claims no uncertainty


@needs_data
def test_orient_mekf_compares_its_claimed_sigma_with_the_error(tmp_path, capsys):
    import re

    import strapdown as sd

    src = DATA / "broad" / "01_undisturbed_slow_rotation_A.mat"
    assert main(["orient", str(src), "-o", str(tmp_path / "o.csv")]) == 0
    text = capsys.readouterr().out
    m = re.search(r"inclination ([\d.]+)° \(error/σ ([\d.]+)\)", text)
    assert m and "heading" in text.split("claimed 1σ")[1]
    # the same figures from the API: RMS of √(σ_e² + σ_n²) and the inclination RMSE
    rec = sd.load(src)
    ori = sd.estimate_orientation(rec)
    sig = np.degrees(np.hypot(ori.sigma[:, 0], ori.sigma[:, 1]))
    err = sd.orientation_errors(ori.quat_wxyz, rec.truth.quat_wxyz)["inclination"]
    ok = rec.truth.movement & np.isfinite(err)
    assert float(m.group(1)) == pytest.approx(np.sqrt(np.mean(sig[ok] ** 2)), abs=0.006)
    ratio = np.sqrt(np.mean(err[ok] ** 2)) / np.sqrt(np.mean(sig[ok] ** 2))
    assert float(m.group(2)) == pytest.approx(ratio, abs=0.006)
    assert 0.3 < ratio < 1.5  # inclination: roughly honest on this trial (0.85)


def test_orient_bad_file_exits_nonzero_with_message(tmp_path, capsys):
    bad = tmp_path / "junk.csv"
    bad.write_text("hello,world\n1,2\n")
    assert main(["orient", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "junk.csv" in err
    assert main(["orient", str(tmp_path / "missing.csv")]) == 2
    assert "missing.csv" in capsys.readouterr().err


def test_demo_tracks_the_foot_along_the_straight_walk(tmp_path, capsys):
    from strapdown.demo import run_demo

    res = run_demo(tmp_path)
    out = capsys.readouterr().out
    assert "foot INS" in out and "strapdown eq 3.1-3.5" in out
    assert (tmp_path / "demo_track.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    foot, unaided = res["foot INS"], res["strapdown eq 3.1-3.5"]
    # x-io's straight-line walk: about 20 m on a level floor.
    assert 15 < foot["displacement_m"] < 25
    assert abs(foot["height_change_m"]) < 0.3 and foot["lateral_rms_m"] < 0.5
    assert unaided["lateral_rms_m"] > 10 * foot["lateral_rms_m"]


@needs_data
def test_track_then_eval_round_trip(tmp_path, capsys):
    src = DATA / "pyshoe_vicon" / "2017-11-22-11-22-03.mat"
    tum = tmp_path / "t.tum"
    png = tmp_path / "t.png"
    assert main(["track", str(src), "-o", str(tum), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "PyShoe 2-D ARMSE" in out and png.stat().st_size > 10_000
    assert main(["eval", str(tum), str(src), "--align", "pyshoe"]) == 0
    out = capsys.readouterr().out
    armse = float(out.split("PyShoe 2-D ARMSE")[1].split()[0])
    assert armse < 0.05
    assert main(["eval", str(tum), str(tmp_path / "missing.mat")]) == 2


@needs_data
def test_track_lever_arm_moves_the_tracked_point_rigidly(tmp_path, capsys):
    from scipy.spatial.transform import Rotation

    src = DATA / "pyshoe_vicon" / "2017-11-22-11-22-03.mat"
    imu, heel = tmp_path / "imu.tum", tmp_path / "heel.tum"
    lever = np.array([-0.08, 0.0, -0.09])
    assert main(["track", str(src), "-o", str(imu)]) == 0
    assert main(["track", str(src), "-o", str(heel), "--lever-arm", *map(str, lever)]) == 0
    a, b = np.loadtxt(imu), np.loadtxt(heel)
    np.testing.assert_allclose(a[:, 4:], b[:, 4:])  # same attitude (TUM: qx qy qz qw)
    arm = Rotation.from_quat(a[:, 4:]).apply(lever)  # the lever in ENU at every pose
    d = b[:, 1:4] - a[:, 1:4]
    np.testing.assert_allclose(d - d[0], arm - arm[0], atol=1e-9)
    assert np.ptp(np.linalg.norm(arm, axis=1)) < 1e-9 and np.ptp(arm[:, 0]) > 0.01


# ------------------------------------------------------------------ round 11 QA pass:
# every bad input ends in exit status 2 and one line on stderr naming the file, before the work


def _sim(tmp_path, name="sim.csv", **kw) -> Path:
    """A short simulated 9-D recording written by `strapdown simulate`."""
    out = tmp_path / name
    args = ["simulate", "--poses", str(kw.get("poses", 6)), "--hold", "0.5", "--rate", "50",
            "-o", str(out)]
    assert main(args) == 0
    return out


def _one_error_line(err: str, *needles: str) -> None:
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def test_calibrate_mag_methods_with_text_quality_print_and_write(tmp_path, capsys):
    src = _sim(tmp_path)
    for method in ("min-max", "report-2d"):
        out = tmp_path / f"{method}.json"
        assert main(["calibrate", "mag", str(src), "--method", method, "-o", str(out)]) == 0
        text = capsys.readouterr().out
        assert "verdict:" in text and out.stat().st_size > 100
    # min-max says that it corrects the hard iron only (the text value crashed the printer)
    assert main(["calibrate", "mag", str(src), "--method", "min-max", "-o",
                 str(tmp_path / "m.json")]) == 0
    assert "hard iron only" in capsys.readouterr().out


def test_trajectory_or_all_nan_input_is_refused_not_turned_into_nan_rows(tmp_path, capsys,
                                                                         monkeypatch):
    import strapdown as sd

    monkeypatch.chdir(tmp_path)
    n = 50
    tum = sd.io.write_tum(tmp_path / "est.tum", np.arange(n) * 0.1, np.zeros((n, 3)),
                          np.tile([1.0, 0, 0, 0], (n, 1)))
    for cmd in (["orient", str(tum)], ["track", str(tum), "--mode", "strapdown"],
                ["calibrate", "gyro", str(tum)]):
        assert main(cmd) == 2, cmd
        _one_error_line(capsys.readouterr().err, "est.tum", "trajectory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["est.tum"]  # nothing written
    rec = sd.load(_sim(tmp_path))
    rec.acc[:] = np.nan
    nan_csv = sd.write_csv(rec, tmp_path / "nan.csv")
    with pytest.warns(UserWarning):  # the reader flags the NaN samples
        assert main(["orient", str(nan_csv), "-o", str(tmp_path / "o.csv")]) == 2
    _one_error_line(capsys.readouterr().err, "nan.csv", "accelerometer has no finite sample")
    assert not (tmp_path / "o.csv").exists()


def test_unwritable_outputs_are_refused_before_the_work(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    src = _sim(tmp_path)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    cases = [
        (["orient", str(src), "-o", str(tmp_path / "nodir" / "o.csv")], "o.csv"),
        (["orient", str(src), "-o", str(tmp_path)], "is a folder"),
        (["orient", str(src), "--plot", str(tmp_path / "o.xyz")], "cannot write a plot as .xyz"),
        (["track", str(src), "-o", str(blocker / "t.tum")], "cannot write the TUM trajectory"),
        (["calibrate", "mag", str(src), "--plot", str(blocker / "p.png")], "p.png"),
        (["simulate", "-o", str(blocker / "s.csv")], "cannot write the simulated CSV"),
        (["simulate", "-o", str(tmp_path / "s.csv"), "--truth", str(tmp_path / "no" / "t.csv")],
         "t.csv"),
    ]
    for argv, needle in cases:
        assert main(argv) == 2, argv
        _one_error_line(capsys.readouterr().err, needle)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "sim.csv"]


def test_eval_names_a_recording_given_as_estimate_and_leaves_out_nan_poses(tmp_path, capsys):
    import strapdown as sd

    src = _sim(tmp_path)
    ref_tum = tmp_path / "ref.tum"
    n = 200
    t = np.arange(n) * 0.05
    ref = np.column_stack([np.cos(t), np.sin(t), 0.1 * t])
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    sd.io.write_tum(ref_tum, t, ref, q)
    assert main(["eval", str(src), str(ref_tum)]) == 2
    _one_error_line(capsys.readouterr().err, "sim.csv", "not a trajectory", "strapdown track")
    est = ref + [0.3, 0.4, 0.0]  # a known offset: ATE without alignment is 0.5 m
    est[50:60] = np.nan
    est_tum = sd.io.write_tum(tmp_path / "est.tum", t, est, q)
    with pytest.warns(UserWarning, match="10 poses with NaN/Inf positions"):
        assert main(["eval", str(est_tum), str(ref_tum), "--align", "none"]) == 0
    assert "ATE 3-D RMSE 0.500 m" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["eval", str(est_tum), str(ref_tum), "--rpe-m", "-1"])
    assert e.value.code == 2 and "expected a finite number > 0" in capsys.readouterr().err
    assert main(["eval", str(ref_tum), str(src)]) == 2  # the simulated CSV has no positions
    _one_error_line(capsys.readouterr().err, "sim.csv", "no reference positions")


def test_simulate_and_track_arguments_out_of_range(tmp_path, capsys):
    for argv, needle in [(["--rate", "1e9"], "at most 1e+07"), (["--hold", "1e9"], "samples"),
                         (["--poses", "1000000"], "expected 2 to 1000")]:
        assert main(["simulate", "-o", str(tmp_path / "x.csv"), *argv]) == 2
        _one_error_line(capsys.readouterr().err, needle)
    for bad in ("nan", "-1"):
        with pytest.raises(SystemExit) as e:
            main(["simulate", "--hold", bad])
        assert e.value.code == 2 and "argument --hold" in capsys.readouterr().err
    src = _sim(tmp_path)
    assert main(["track", str(src), "--lever-arm", "5", "0", "0"]) == 2
    _one_error_line(capsys.readouterr().err, "--lever-arm", "at most 2 m")


def test_format_option_forces_a_reader(tmp_path, capsys):
    src = _sim(tmp_path)
    assert main(["orient", str(src), "--format", "tum", "-o", str(tmp_path / "o.csv")]) == 2
    # The TUM reader fails on the first data-like line: the CSV header row, after the comments.
    lines = src.read_text().splitlines()
    header = next(i for i, ln in enumerate(lines) if not ln.startswith("#")) + 1
    _one_error_line(capsys.readouterr().err, f"sim.csv: line {header}")
    assert main(["orient", str(src), "--format", "strapdown_csv", "-o",
                 str(tmp_path / "o.csv")]) == 0


def test_unexpected_errors_are_one_line_unless_debugging(tmp_path, capsys, monkeypatch):
    import strapdown.demo

    def boom(out):
        raise RuntimeError("kaput")

    monkeypatch.setattr(strapdown.demo, "run_demo", boom)
    monkeypatch.delenv("STRAPDOWN_DEBUG", raising=False)
    assert main(["demo", "--out", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "internal error" in err and "RuntimeError: kaput" in err and "Traceback" not in err
    monkeypatch.setenv("STRAPDOWN_DEBUG", "1")
    with pytest.raises(RuntimeError, match="kaput"):
        main(["demo", "--out", str(tmp_path)])
    # an OSError names its file once: "<path>: <reason>"
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    monkeypatch.delenv("STRAPDOWN_DEBUG")
    monkeypatch.setattr(strapdown.demo, "run_demo", lambda out: open(blocker / "x", "w"))
    assert main(["demo"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"strapdown demo: error: {blocker / 'x'}: Not a directory"


def test_orient_plot_without_a_name_uses_the_recording_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    src = _sim(tmp_path, "walk.csv")
    assert main(["orient", str(src), "--method", "tilt", "--plot"]) == 0
    assert (tmp_path / "walk.orient.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@needs_data
def test_track_scores_a_non_pyshoe_reference_with_se3(capsys):
    src = DATA / "broad" / "01_undisturbed_slow_rotation_A.mat"
    assert main(["track", str(src), "--mode", "strapdown"]) == 0
    out = capsys.readouterr().out
    assert "alignment se3" in out and "alignment pyshoe" not in out


def test_version_and_python_m(capsys):
    import subprocess
    import sys

    import strapdown as sd

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"strapdown {sd.__version__}"
    r = subprocess.run([sys.executable, "-m", "strapdown", "orient", "/no/such/file.csv"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "no such file" in r.stderr
