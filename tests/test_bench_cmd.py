"""``strapdown bench``: the built-in benchmark (short runs) and the repository-script path on a
fake bench folder (scripts that print, fail, and declare or lack --data/--quick)."""

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import strapdown as sd
from strapdown.benchmark import run_builtin, simulated_recording
from strapdown.cli import main
from strapdown.commands.bench import declared_options, find_bench_dir

WITH_ARGPARSE = """\
import argparse
ap = argparse.ArgumentParser()
ap.add_argument("--data")
ap.add_argument("--quick", action="store_true")
a = ap.parse_args()
print(f"{NAME} data={a.data} quick={a.quick}")
"""
NO_ARGPARSE = """\
import sys
print("{NAME} argv=" + repr(sys.argv[1:]))
"""
FAILS = """\
import sys
print("{NAME} started")
print("{NAME}: something broke", file=sys.stderr)
sys.exit(3)
"""
SEEDS = """\
import argparse
p = argparse.ArgumentParser()
p.add_argument("--seeds", type=int, default=10)
p.add_argument("--data")
a = p.parse_args()
print(f"{NAME} seeds={a.seeds} data={a.data}")
print()
print("method  error (°)")
print("fit     0.25")
"""
DATASETS = ("broad", "pyshoe_vicon", "xio_gait", "foot_gx5", "ipin2023_t3", "ms_indoor")


@pytest.fixture
def fake(tmp_path):
    """<tmp>/repo/bench with four scripts and <tmp>/shared/data with the datasets' folders
    (the scripts' default: ../shared/data beside the checkout)."""
    bench = tmp_path / "repo" / "bench"
    bench.mkdir(parents=True)
    (bench / "README.md").write_text("# fake\n")
    for name, body in (("orientation_broad.py", WITH_ARGPARSE), ("foot.py", NO_ARGPARSE),
                       ("handheld.py", FAILS), ("calibration.py", SEEDS)):
        (bench / name).write_text(body.replace("{NAME}", name.removesuffix(".py")))
    data = tmp_path / "shared" / "data"
    for d in DATASETS:
        (data / d).mkdir(parents=True)
    return bench, data


def test_all_suites_stream_output_and_fail_if_one_fails(fake, capsys):
    bench, _ = fake
    assert main(["bench", "all", "--bench-dir", str(bench), "--quick"]) == 1
    cap = capsys.readouterr()
    # Each script's own line, with the options it declares and nothing it does not.
    assert "orientation_broad data=None quick=True" in cap.out
    assert "foot argv=[]" in cap.out
    assert "calibration seeds=3 data=None" in cap.out  # --quick → its fewer-seeds option
    assert "handheld started" in cap.out
    assert "handheld: something broke" in cap.err
    assert "foot.py has no --quick" in cap.err
    assert "FAILED (exit status 3)" in cap.out
    assert "3/4 suites ok; failed: handheld" in cap.out
    # Run in order, the failure did not stop the ones after it.
    assert cap.out.index("orientation_broad data") < cap.out.index("calibration seeds")


def test_one_suite_gets_the_data_folder_it_expects(fake, capsys):
    bench, data = fake
    assert main(["bench", "orientation", "--bench-dir", str(bench), "--data", str(data)]) == 0
    out = capsys.readouterr().out
    # orientation_broad.py's --data is the BROAD folder itself, not the shared one.
    assert f"orientation_broad data={data / 'broad'} quick=False" in out
    assert "1/1 suites ok" in out
    assert main(["bench", "calibration", "--bench-dir", str(bench), "--data", str(data)]) == 0
    assert f"calibration seeds=10 data={data}" in capsys.readouterr().out


def test_script_report(fake, tmp_path, capsys):
    bench, _ = fake
    html = tmp_path / "bench.html"
    assert main(["bench", "calibration", "--bench-dir", str(bench), "--report",
                 str(html)]) == 0
    text = html.read_text(encoding="utf-8")
    assert "calibration (ok)" in text
    assert "<th>method</th><th>error (°)</th>" in text  # the script's aligned table as cells
    assert "<td>fit</td>" in text and ">0.25</td>" in text


def test_clear_errors_exit_2(fake, tmp_path, capsys):
    bench, data = fake
    assert main(["bench", "walking", "--bench-dir", str(bench)]) == 2
    assert "unknown suite 'walking'" in capsys.readouterr().err
    assert main(["bench", "orientation", "--bench-dir", str(bench), "--data",
                 str(tmp_path / "nowhere")]) == 2
    assert "nowhere: no such folder" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["bench", "orientation", "--bench-dir", str(bench), "--data", str(empty)]) == 2
    err = capsys.readouterr().err
    assert f"{empty / 'broad'} not found" in err and "github.com/dlaidig/broad" in err
    assert "--builtin" in err
    # A suite whose script reads the default folder: that folder is checked.
    (data / "ipin2023_t3").rmdir()
    assert main(["bench", "handheld", "--bench-dir", str(bench)]) == 2
    assert f"{data / 'ipin2023_t3'} not found" in capsys.readouterr().err
    (bench / "foot.py").unlink()
    assert main(["bench", "foot", "--bench-dir", str(bench)]) == 2
    assert "foot.py: not found" in capsys.readouterr().err
    assert main(["bench", "--bench-dir", str(tmp_path / "nobench")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_declared_options_read_without_running(tmp_path):
    p = tmp_path / "s.py"
    p.write_text("raise SystemExit('must not run')\n")
    assert declared_options(p) == set()
    p.write_text(WITH_ARGPARSE)
    assert declared_options(p) == {"--data", "--quick"}
    p.write_text("def f(:\n")
    with pytest.raises(ValueError, match="line 1"):
        declared_options(p)


def test_bench_dir_found_in_a_checkout():
    root = Path(sd.__file__).resolve().parents[2]
    expected = root / "bench" if (root / "bench" / "orientation_broad.py").is_file() else None
    assert find_bench_dir() == expected


def test_simulated_recording_is_inside_the_sensor_ranges():
    rec = simulated_recording(poses=4)
    assert not rec.truth.extra["saturated"].any()
    assert len(rec) == int(round((4 * 1.0 + 3 * 2.0) * 100)) + 1


def test_builtin_cli_table_and_report(tmp_path, capsys):
    html = tmp_path / "b.html"
    assert main(["bench", "--builtin", "--repeat", "1", "--poses", "3", "--report",
                 str(html)]) == 0
    out = capsys.readouterr().out
    assert "best of 1" in out and "cores" in out and f"strapdown {sd.__version__}" in out
    for label in ("mekf", "madgwick", "foot INS kernel", "VQF", "x-io Fusion",
                  "ahrs Madgwick"):
        assert label in out
    text = html.read_text(encoding="utf-8")
    assert "<th>samples/s simulated</th>" in text and "foot INS kernel" in text


def test_builtin_figures_match_an_independent_computation(monkeypatch):
    # Peers hidden: their rows must say so (and the run is quicker).
    for name in ("vqf", "imufusion", "ahrs"):
        monkeypatch.setitem(sys.modules, name, None)
    res = run_builtin(repeats=2, poses=3)
    rows = {r.label: r for r in res.rows}
    for label in ("VQF", "offline VQF", "x-io Fusion", "ahrs Madgwick"):
        assert rows[label].note.endswith("not installed") and not rows[label].speed
    assert res.versions["vqf"] == "not installed"
    assert res.recordings["simulated"] == len(simulated_recording(poses=3))
    for r in res.rows:
        if r.who == "ours":
            assert set(r.speed) == {"bundled", "simulated"}, r.label
            assert all(np.isfinite(v) and v > 1e4 for v in r.speed.values()), r.label
    # mekf's RMSE recomputed with scipy: angle of q_est q_true⁻¹ after the initial rest.
    rec = simulated_recording(poses=3)
    q = sd.estimate_orientation(rec, method="mekf").quat_wxyz  # its gyro is uncalibrated
    first = np.flatnonzero(rec.truth.movement)[0]
    e = (Rotation.from_quat(q[first:, [1, 2, 3, 0]])
         * Rotation.from_quat(rec.truth.quat_wxyz[first:, [1, 2, 3, 0]]).inv())
    rmse = np.degrees(np.sqrt(np.mean(e.magnitude() ** 2)))
    assert rows["mekf"].total_rmse_deg == pytest.approx(rmse, rel=1e-6)
    assert rows["mekf"].inclination_rmse_deg <= rows["mekf"].total_rmse_deg
    # Calibrated accelerometer, no linear acceleration: every fused filter stays within a few
    # degrees of the truth (a frame or sign error would give tens of degrees).
    for label in ("mekf", "madgwick", "mahony", "tilt"):
        assert rows[label].total_rmse_deg < 6.0, label
    assert np.isnan(rows["foot INS kernel"].total_rmse_deg)


def test_without_a_checkout_the_builtin_runs(monkeypatch, tmp_path, capsys):
    # As after a plain `pip install .`: the package sits in site-packages, no bench/ beside it.
    fake_init = tmp_path / "lib" / "site-packages" / "strapdown" / "__init__.py"
    monkeypatch.setattr(sd, "__file__", str(fake_init))
    assert find_bench_dir() is None
    for name in ("vqf", "imufusion", "ahrs"):
        monkeypatch.setitem(sys.modules, name, None)
    assert main(["bench", "foot", "--quick", "--repeat", "1", "--poses", "3"]) == 0
    cap = capsys.readouterr()
    assert "built-in benchmark (no checkout's bench/ folder found)" in cap.out
    assert "foot INS kernel" in cap.out and "vqf not installed" in cap.out
    assert "suite 'foot' is not run separately" in cap.err
