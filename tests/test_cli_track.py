"""``strapdown track``: several files and folders in one run (progress, summary table, failures
reported and the run continued), external fixes, mode-specific flags passed through or refused,
and CSV output (``Trajectory.write_csv``)."""

import io
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from _gait import square_walk
from strapdown.cli import main
from strapdown.commands._common import progress
from strapdown.io import read_tum, write_csv, write_tum
from strapdown.simulate import SensorModel, imu_model
from strapdown.trajectory import Trajectory

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared datasets not found at {DATA}")


def _walk(tmp_path: Path, name: str = "walk.csv", seed: int = 1, strides: int = 3) -> Path:
    """A short simulated 9-D foot walk (100 Hz) written as strapdown CSV."""
    rec = sd.simulate(square_walk(side_strides=strides), imu_model("ideal"), 100.0, seed=seed)
    return write_csv(rec, tmp_path / name)


def _quiet_track(rec, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sd.track(rec, **kw)


# --- Trajectory.write_csv / -o x.csv ---------------------------------------------------------

def test_write_csv_round_trips_every_number(tmp_path):
    rng = np.random.default_rng(3)
    n = 50
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    flags = rng.integers(0, 32, n).astype(np.uint8)
    floor = rng.integers(-2, 3, n)
    tr = Trajectory(t=np.cumsum(rng.uniform(0.001, 0.02, n)), pos=rng.normal(size=(n, 3)) * 50,
                    vel=rng.normal(size=(n, 3)), quat_wxyz=q, flags=flags, floor=floor,
                    mode="handheld")
    path = tr.write_csv(tmp_path / "t.csv")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#") and "ENU" in lines[0]
    assert lines[1].split(",") == ["t (s)", "east (m)", "north (m)", "up (m)", "v_east (m/s)",
                                   "v_north (m/s)", "v_up (m/s)", "qw", "qx", "qy", "qz",
                                   "flags", "floor"]
    a = np.loadtxt(path, delimiter=",", skiprows=2)
    np.testing.assert_array_equal(a[:, 0], tr.t)  # exact: repr is the shortest round trip
    np.testing.assert_array_equal(a[:, 1:4], tr.pos)
    np.testing.assert_array_equal(a[:, 4:7], tr.vel)
    np.testing.assert_array_equal(a[:, 7:11], q)
    np.testing.assert_array_equal(a[:, 11], flags)
    np.testing.assert_array_equal(a[:, 12], floor)
    # No floor, a NaN kept as NaN (not a made-up number).
    pos = tr.pos.copy()
    pos[7, 1] = np.nan
    plain = Trajectory(t=tr.t, pos=pos, vel=tr.vel, quat_wxyz=q)
    b = np.loadtxt(plain.write_csv(tmp_path / "p.csv"), delimiter=",", skiprows=2)
    assert b.shape == (n, 12) and np.isnan(b[7, 2]) and np.isfinite(np.delete(b, 7, 0)).all()


def test_output_named_csv_writes_the_api_trajectory(tmp_path, capsys):
    src = _walk(tmp_path)
    out = tmp_path / "foot.csv"
    assert main(["track", str(src), "-o", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    tr = _quiet_track(sd.load(src), mode="foot")
    a = np.loadtxt(out, delimiter=",", skiprows=2)
    np.testing.assert_array_equal(a[:, 0], tr.t)
    np.testing.assert_array_equal(a[:, 1:4], tr.pos)
    np.testing.assert_array_equal(a[:, 7:11], tr.quat_wxyz)
    np.testing.assert_array_equal(a[:, 11], tr.flags)


# --- flags: passed through where the mode has the setting, refused where it does not --------

@pytest.mark.parametrize("argv, needle", [
    (["--mode", "strapdown", "--detector", "shoe"], "--detector is for --mode foot"),
    (["--mode", "handheld", "--lever-arm", "0", "0", "0.1"], "--lever-arm is for --mode foot"),
    (["--mode", "handheld", "--fixes", "f.tum"], "--fixes is for --mode foot"),
    (["--mode", "strapdown", "--fix-sigma", "0.1"], "--fix-sigma is for --mode foot"),
    (["--mode", "strapdown", "--no-hde"], "--no-hde is for --mode foot and --mode handheld"),
    (["--mode", "handheld", "--mag"], "--mag is for --mode foot and --mode strapdown"),
    (["--mode", "handheld", "--no-mag"], "--no-mag is for --mode foot and --mode strapdown"),
    (["--fix-sigma", "0.1"], "give --fixes FILE too"),
    (["--fixes", "nowhere.tum"], "--fixes nowhere.tum: no such file"),
])
def test_a_flag_the_mode_does_not_use_is_refused_before_reading(argv, needle, capsys):
    # The recording does not exist: the flag is refused before any file is read.
    assert main(["track", "missing.csv", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "missing.csv" not in err and len(err.splitlines()) == 1


def test_mode_flags_reach_the_mode(tmp_path, monkeypatch, capsys):
    src = _walk(tmp_path)
    rec = sd.load(src)
    real = sd.track
    seen = []

    def spy(r, mode="foot", **kw):
        seen.append((mode, kw))
        return real(r, mode=mode, **kw)

    monkeypatch.setattr(sd, "track", spy)
    cases = [(["--mode", "strapdown", "--no-mag"], "strapdown", dict(use_mag=False)),
             (["--mode", "strapdown"], "strapdown", {}),
             (["--mode", "handheld", "--no-hde"], "handheld", dict(hde=False)),
             (["--mode", "foot", "--mag", "--no-hde", "--detector", "shoe"], "foot",
              dict(use_mag=True, hde=False))]
    for argv, mode, kw in cases:
        out = tmp_path / "o.tum"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert main(["track", str(src), *argv, "-o", str(out)]) == 0
        got_mode, got = seen.pop()
        assert got_mode == mode and {k: got[k] for k in kw} == kw
        if mode == "foot":
            assert got["detector"].method == "shoe"
        elif not kw:
            assert got == {}  # the mode's own default (9-D where there is a magnetometer)
        t, pos, q = read_tum(out)
        ref = _quiet_track(rec, mode=mode, **{k: v for k, v in got.items()})
        np.testing.assert_array_equal(pos, ref.pos)
    capsys.readouterr()
    # The flags change the result: they are not ignored on the way.
    six = _quiet_track(rec, mode="strapdown", use_mag=False)
    nine = _quiet_track(rec, mode="strapdown")
    assert np.abs(six.pos - nine.pos).max() > 0.01
    hh = _quiet_track(rec, mode="handheld")
    hh_off = _quiet_track(rec, mode="handheld", hde=False)
    assert np.abs(hh.pos - hh_off.pos).max() > 0.01


# --- external fixes --------------------------------------------------------------------------

def test_fixes_file_is_fused_as_the_api_does(tmp_path, capsys):
    model = imu_model("ideal", mag=None, gyr=SensorModel(noise_density=5e-4),
                      acc=SensorModel(noise_density=2e-3))
    sim = sd.simulate(square_walk(side_strides=5), model, 200.0, seed=1)
    sim.gyr = sim.gyr.copy()
    sim.acc = sim.acc.copy()
    sim.gyr[600:, 2] += math.radians(1.5)  # biases after the rest: unaided, ~1 m of drift
    sim.acc[600:, 0] += 0.05
    src = write_csv(sim, tmp_path / "biased.csv")
    k = np.arange(0, len(sim), 200)
    noisy = sim.truth.pos[k] + np.random.default_rng(0).normal(0.0, 0.05, (len(k), 3))
    fixes = write_tum(tmp_path / "fixes.tum", sim.t[k], noisy,
                      np.tile([1.0, 0.0, 0.0, 0.0], (len(k), 1)))
    free, aided, default = tmp_path / "free.tum", tmp_path / "aided.tum", tmp_path / "d.tum"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["track", str(src), "--no-hde", "-o", str(free)]) == 0
        assert main(["track", str(src), "--no-hde", "--fixes", str(fixes), "--fix-sigma",
                     "0.05", "-o", str(aided)]) == 0
        out = capsys.readouterr().out
        assert main(["track", str(src), "--no-hde", "--fixes", str(fixes), "--fix-sigma",
                     "0.5", "-o", str(default)]) == 0
    assert f"position fixes: {len(k) - 1} applied" in out
    rec = sd.load(src)
    api = _quiet_track(rec, mode="foot", hde=False, fixes=str(fixes), fix_sigma_m=0.05)
    np.testing.assert_array_equal(read_tum(aided)[1], api.pos)
    e_free = np.linalg.norm(read_tum(free)[1][:, :2] - sim.truth.pos[:, :2], axis=1)
    e_aided = np.linalg.norm(api.pos[:, :2] - sim.truth.pos[:, :2], axis=1)
    assert e_free.max() > 0.6 and e_aided.max() < 0.5 * e_free.max()
    # --fix-sigma is the fixes' 1-σ: a looser one moves the result.
    assert np.abs(read_tum(default)[1] - api.pos).max() > 1e-3


# --- several files and folders ---------------------------------------------------------------

def test_progress_redraws_on_a_terminal_and_logs_every_tenth_item():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    log = io.StringIO()
    for i in range(101):
        progress(i, 100, f"item {i}", log)
    lines = log.getvalue().splitlines()
    assert lines == [f"{i}/100 item {i}" for i in range(0, 101, 10)]
    tty = Tty()
    progress(5, 10, "walk.csv", tty)
    progress(10, 10, "done", tty)
    text = tty.getvalue()
    assert text.startswith("\r[###############" + " " * 15 + "] 5/10 walk.csv")
    assert text.count("\r") == 2 and text.endswith("\n") and "[" + "#" * 30 + "] 10/10" in text


def test_a_folder_and_files_make_one_table_and_a_failure_does_not_stop_the_run(tmp_path,
                                                                                capsys):
    folder = tmp_path / "walks"
    folder.mkdir()
    a = _walk(folder, "a.csv", seed=1, strides=3)
    b = _walk(folder, "b.csv", seed=2, strides=2)
    (folder / "README.md").write_text("walks of the lab\n")
    (folder / "sub").mkdir()
    (folder / "sub" / "c.csv").write_text("ignored\n")
    junk = tmp_path / "junk.csv"
    junk.write_text("hello,world\n1,2\n")
    out = tmp_path / "out"
    assert main(["track", str(folder), str(junk), "-o", str(out)]) == 1
    cap = capsys.readouterr()
    skipped = [ln for ln in cap.err.splitlines() if ln.startswith("skipped")]
    assert len(skipped) == 2 and "README.md" in skipped[0] + skipped[1]
    assert any("sub" in s and "folder" in s for s in skipped)
    assert [ln for ln in cap.err.splitlines() if "/3 " in ln][-1] == "3/3 done"
    rows = {ln.split()[0]: ln for ln in cap.out.splitlines() if ln.split()}
    assert "3 recordings, --mode foot: 2 tracked, 1 failed" in cap.out
    assert "failed:" in rows[str(junk)] and "content not recognised" in rows[str(junk)]
    stats = {}
    for p in (a, b):
        tr = _quiet_track(sd.load(p), mode="foot")
        d = float(np.linalg.norm(tr.pos[-1] - tr.pos[0]))
        words = rows[str(p)].split()
        assert int(words[1]) == len(tr)
        assert words[3] == f"{tr.distance():.2f}" and words[4] == f"{d:.3f}"
        stats[p] = (tr.distance(), d)
        np.testing.assert_array_equal(read_tum(out / f"{p.stem}.tum")[1], tr.pos)
    dist = [s[0] for s in stats.values()]
    assert rows["mean"].split()[2] == f"{np.mean(dist):.2f}"
    assert rows["median"].split()[2] == f"{np.median(dist):.2f}"
    assert sorted(f.name for f in out.iterdir()) == ["a.tum", "b.tum"]
    # Every recording readable: exit status 0.
    assert main(["track", str(a), str(b)]) == 0
    assert "2 recordings, --mode foot: 2 tracked" in capsys.readouterr().out


def test_one_file_keeps_the_single_recording_output(tmp_path, capsys):
    src = _walk(tmp_path)
    assert main(["track", str(src)]) == 0
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    assert lines[0].startswith("Recording(") and lines[1].startswith("Trajectory('foot'")
    assert lines[2].startswith("final position relative to the start: east")
    assert "recordings" not in cap.out and "/1" not in cap.err


@pytest.mark.parametrize("extra, needle", [
    (["--report", "r.html"], "--report writes one recording's report"),
    (["--plot", "x.png"], "give --plot without a name"),
    (["--fixes", "FIX"], "--fixes holds one recording's position fixes"),
    (["-o", "FILE"], "is a file"),
    (["-o", "new.tum"], "give a folder name, not a file name"),
])
def test_several_inputs_refuse_one_file_outputs(tmp_path, capsys, extra, needle):
    a, b = _walk(tmp_path, "a.csv"), _walk(tmp_path, "b.csv", seed=2)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    extra = [str(blocker) if w in ("FILE", "FIX") else str(tmp_path / w) if "." in w else w
             for w in extra]
    assert main(["track", str(a), str(b), *extra]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "new.tum").exists()


def test_several_inputs_with_one_stem_are_refused(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    a, b = _walk(tmp_path, "w.csv"), _walk(tmp_path / "x", "w.csv")
    assert main(["track", str(a), str(b), "-o", str(tmp_path / "out")]) == 2
    assert "would both write w.*" in capsys.readouterr().err


@needs_data
def test_dataset_folder_table_has_the_evaluations_headline_metrics(tmp_path, capsys):
    folder = tmp_path / "trials"
    folder.mkdir()
    names = ["2017-11-22-11-22-03.mat", "2017-11-22-11-23-25.mat"]
    for n in names:  # a link, not a copy of the dataset
        (folder / n).symlink_to(DATA / "pyshoe_vicon" / n)
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["track", str(folder), "-o", str(out), "--plot"]) == 0
    cap = capsys.readouterr().out.splitlines()
    head = next(ln for ln in cap if ln.startswith("file"))
    assert "ATE RMSE m" in head and "PyShoe ARMSE m" in head and "final err %" in head
    rows = {ln.split()[0]: ln.split() for ln in cap if ln.split()}
    armse, ate, drift = [], [], []
    for n in names:
        rec = sd.load(DATA / "pyshoe_vicon" / n)
        ev = sd.evaluate(_quiet_track(rec, mode="foot"), rec, align="pyshoe")
        words = rows[str(folder / n)]
        assert words[5:8] == [f"{ev.ate['rmse']:.3f}", f"{ev.drift_pct:.2f}",
                              f"{ev.armse_2d:.4f}"]
        armse.append(ev.armse_2d)
        ate.append(ev.ate["rmse"])
        drift.append(ev.drift_pct)
        assert ev.armse_2d < 0.05  # the foot INS on PyShoe: a few cm
        png = out / f"{Path(n).stem}.track.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert rows["mean"][4:] == [f"{np.mean(ate):.3f}", f"{np.mean(drift):.2f}",
                                f"{np.mean(armse):.4f}"]
