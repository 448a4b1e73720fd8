"""``strapdown calibrate ... --report OUT.html``: the report holds the recording, the settings,
the fitted parameters with their uncertainties, the quality figures, the plot and the
warnings; its figures are checked against the simulated sensors' true errors and against
closed forms computed here."""

from __future__ import annotations

import base64
import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import strapdown as sd
from strapdown.cli import main
from strapdown.commands.simulate import six_sides
from strapdown.report import PNG_SIGNATURE
from strapdown.simulate import MagModel, Motion, SensorModel, imu_model


class Doc(HTMLParser):
    """Table rows (cell texts, by the ``<h2>`` section they are in), headings, warning and
    note paragraphs and images of a report; ``problems`` lists tags that close out of
    order."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.rows: list[list[str]] = []
        self.section_of: list[str] = []  # per row
        self.h2: list[str] = []
        self.paras: dict[str, list[str]] = {"warning": [], "note": []}
        self.imgs: list[str] = []
        self.problems: list[str] = []
        self._stack: list[str] = []
        self._buf: list[str] | None = None
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag in ("meta", "img", "br"):
            return
        self._stack.append(a.get("class") or tag)
        if tag == "tr":
            self.rows.append([])
            self.section_of.append(self.h2[-1] if self.h2 else "")
        if tag in ("td", "th", "h2") or (tag == "p" and a.get("class") in self.paras):
            self._buf = []

    def handle_endtag(self, tag):
        if tag in ("meta", "img", "br"):
            return
        if not self._stack:
            self.problems.append(f"</{tag}> closes nothing")
            return
        kind = self._stack.pop()
        text = "".join(self._buf) if self._buf is not None else ""
        if tag in ("td", "th"):
            self.rows[-1].append(text)
        elif tag == "h2":
            self.h2.append(text)
        elif kind in self.paras:
            self.paras[kind].append(text)
        if tag in ("td", "th", "h2", "p"):
            self._buf = None

    def handle_data(self, data):
        if self._buf is not None:
            self._buf.append(data)

    def _row(self, name: str, section: str) -> list[str]:
        hits = [r for r, s in zip(self.rows, self.section_of, strict=True)
                if len(r) == 3 and r[0] == name and s == section]
        assert len(hits) == 1, f"{len(hits)} rows named {name!r} in {section!r}"
        return hits[0]

    def value(self, name: str, section: str = "Fitted parameters") -> str:
        return self._row(name, section)[1]

    def number(self, name: str, section: str = "Fitted parameters") -> float:
        return float(self.value(name, section))

    def unit(self, name: str, section: str = "Fitted parameters") -> str:
        return self._row(name, section)[2]

    def pngs(self) -> list[bytes]:
        out = []
        for src in self.imgs:
            assert src.startswith("data:image/png;base64,")
            out.append(base64.b64decode(src.split(",", 1)[1], validate=True))
            assert out[-1][:8] == PNG_SIGNATURE
        return out


def read_doc(path: Path) -> Doc:
    text = path.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and "http" not in text.split("<body>")[1]
    doc = Doc(text)
    assert not doc.problems and not doc._stack, (doc.problems, doc._stack)
    return doc


def _write(tmp_path: Path, rec, name: str) -> Path:
    return sd.write_csv(rec, tmp_path / name)


def test_gyro_report_static_mean_standard_error_and_allan(tmp_path):
    noise = 1e-3  # rad/s/√Hz, white only
    bias = np.array([0.01, -0.02, 0.005])
    model = imu_model("ideal", mag=None, gyr=SensorModel(noise_density=noise, bias=bias),
                      acc=SensorModel(noise_density=1e-3))
    src = _write(tmp_path, sd.simulate(Motion.static_poses([[1.0, 0, 0, 0]], hold=30.0),
                                       model, 100.0, seed=3), "still.csv")
    out, js = tmp_path / "g.html", tmp_path / "g.json"
    assert main(["calibrate", "gyro", str(src), "-o", str(js), "--report", str(out)]) == 0
    doc = read_doc(out)
    gyr = sd.load(src).gyr  # as written to the CSV
    n = len(gyr)
    assert doc.value("method") == "static mean" and doc.number("samples", "Quality") == n
    assert doc.number("samples", "Recording") == n
    for k, ax in enumerate("xyz"):
        # seed eq 3.25: the mean of every sample; its standard error σ/√n
        assert doc.number(f"bias {ax}") == pytest.approx(gyr[:, k].mean(), rel=1e-5, abs=1e-9)
        assert doc.unit(f"bias {ax}") == "rad/s"
        assert doc.number(f"bias standard error {ax}") == pytest.approx(
            gyr[:, k].std() / np.sqrt(n), rel=1e-3)
        assert abs(doc.number(f"bias {ax}") - bias[k]) < 4 * noise * np.sqrt(100.0 / n)
        # white noise of density N rad/s/√Hz: ARW = N in °/√s = 60 N in °/√h
        assert doc.number(f"angle random walk {ax}", "Quality") == pytest.approx(
            60 * np.degrees(noise), rel=0.15)
    assert doc.number("min_rest_s", "Settings") == 1.0
    assert doc.unit("min_rest_s", "Settings") == "s"
    saved = json.loads(js.read_text())["sensors"]["gyr"]["parameters"]["bias"]["value"]
    assert doc.number("bias z") == pytest.approx(saved[2], rel=1e-5)
    assert doc.h2[:5] == ["Recording", "Settings", "Fitted parameters", "Quality", "Plot"]
    (png,) = doc.pngs()
    assert png == js.with_suffix(".png").read_bytes()  # the plot the command wrote


def test_mag_report_hard_iron_within_its_uncertainty_of_the_truth(tmp_path):
    hard = np.array([12.0, -30.0, 7.5])
    soft = np.array([[1.1, 0.05, 0.0], [0.05, 0.92, 0.02], [0.0, 0.02, 1.03]])
    model = imu_model("ideal", mag=MagModel(noise_rms=0.2, hard_iron=hard, soft_iron=soft))
    src = _write(tmp_path, sd.simulate(Motion.rotation_sequence("sphere", 30, hold=0.2),
                                       model, 50.0, seed=4), "turn.csv")
    out = tmp_path / "m.html"
    assert main(["calibrate", "mag", str(src), "-o", str(tmp_path / "m.json"),
                 "--report", str(out)]) == 0
    doc = read_doc(out)
    sd_hard = doc.number("hard_iron 1σ (largest axis)")
    assert 0 < sd_hard < 0.5 and doc.unit("hard_iron 1σ (largest axis)") == "µT"
    for k, ax in enumerate("xyz"):
        assert abs(doc.number(f"hard_iron {ax}") - hard[k]) < 5 * sd_hard + 0.05
    assert doc.value("valid_3d", "Quality") == "yes"
    assert doc.value("accelerometer", "Settings") == "used"
    rows = [r for r in doc.rows if len(r) == 4 and r[0] in ("x", "y", "z")]
    m = np.array([[float(c) for c in r[1:]] for r in rows])
    assert m.shape == (3, 3)
    f = doc.number("field_strength")
    # The fitted soft iron undoes the true one up to a rotation and the scale that maps the
    # true 50 µT onto the reported strength f: soft_fit @ soft_true = (f / 50) · rotation.
    np.testing.assert_allclose(np.linalg.svd(m @ soft, compute_uv=False), f / 50.0, rtol=0.01)
    assert doc.value("method") == "ellipsoid + joint accelerometer fit"
    assert doc.value("method", "Settings") == "ellipsoid"
    assert doc.value("field_range", "Settings") == "20, 70"
    assert len(doc.pngs()) == 1


def test_accel_six_side_report_recovers_bias_and_gain_and_embeds_png_for_svg(tmp_path):
    bias, scale = np.array([0.2, -0.15, 0.3]), np.array([0.01, -0.02, 0.015])
    model = imu_model("ideal", mag=None, acc=SensorModel(noise_density=1e-3, bias=bias,
                                                         scale=scale))
    src = _write(tmp_path, sd.simulate(Motion.static_poses(six_sides(), hold=3.0), model,
                                       100.0, seed=5), "six.csv")
    out, svg = tmp_path / "a.html", tmp_path / "a.svg"
    assert main(["calibrate", "accel", str(src), "--method", "six-side", "-o",
                 str(tmp_path / "a.json"), "--plot", str(svg), "--report", str(out)]) == 0
    doc = read_doc(out)
    for k, ax in enumerate("xyz"):
        # eq 3.24 on exact faces: bias = (up + down)/2, gain = (up − down)/(2g)
        assert doc.number(f"bias {ax}") == pytest.approx(bias[k], abs=2e-3)
        assert doc.number(f"gain {ax}") == pytest.approx(1 + scale[k], abs=2e-4)
    assert doc.unit("bias x") == "m/s²" and doc.number("poses", "Quality") == 6
    assert doc.number("g") == pytest.approx(9.80665)
    assert doc.value("g", "Settings").startswith("default")
    assert doc.value("method") == doc.value("method", "Settings") == "six-side"
    assert any("no parameter covariance" in n for n in doc.paras["note"])
    assert svg.read_text().lstrip().startswith("<?xml")
    (png,) = doc.pngs()
    assert len(png) > 5_000


def test_refused_calibration_is_in_the_report_and_bad_paths_stop_before_the_work(tmp_path,
                                                                                  capsys):
    src = _write(tmp_path, sd.simulate(Motion.static_poses(six_sides(), hold=2.0), "ideal",
                                       50.0, seed=6), "six.csv")
    out, js = tmp_path / "r.html", tmp_path / "r.json"
    assert main(["calibrate", "accel", str(src), "-o", str(js), "--report", str(out)]) == 1
    doc = read_doc(out)
    assert "Refused" in doc.h2 and "Fitted parameters" not in doc.h2
    (w,) = doc.paras["warning"]
    assert "need at least 9" in w and "6 static poses" in w
    assert doc.value("method", "Settings") == "multi-position"  # of the refused run
    assert not js.exists()
    capsys.readouterr()
    bad = tmp_path / "no_such_folder" / "r.html"
    assert main(["calibrate", "gyro", str(src), "-o", str(js), "--report", str(bad)]) == 2
    assert "does not exist" in capsys.readouterr().err and not js.exists()


def test_calibration_warnings_go_into_the_report(tmp_path):
    rec = sd.simulate(Motion.static_poses([[1.0, 0, 0, 0]], hold=12.0), "ideal", 100.0)
    rec.gyr[100:105] = np.nan
    src = sd.write_csv(rec, tmp_path / "gaps.csv")
    out = tmp_path / "w.html"
    with pytest.warns(UserWarning):
        assert main(["calibrate", "gyro", str(src), "-o", str(tmp_path / "w.json"),
                     "--report", str(out)]) == 0
    doc = read_doc(out)
    assert any(h.startswith("Warnings (") and h != "Warnings (0)" for h in doc.h2)
    assert any("CalibrationWarning" in w and "5" in w for w in doc.paras["warning"]), \
        doc.paras["warning"]
    # The bias stands (mean of the finite samples); the Allan analysis needs an unbroken
    # series, and the report says why it is missing instead of refusing the calibration.
    with pytest.warns(UserWarning, match="NaN"):
        gyr = sd.load(src).gyr
    assert doc.number("bias x") == pytest.approx(np.nanmean(gyr[:, 0]), rel=1e-5, abs=1e-12)
    assert any("no Allan deviation" in n for n in doc.paras["note"])
    assert "Plot" not in doc.h2
