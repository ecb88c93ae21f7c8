"""The one-page report: self-contained (no external links), valid HTML, the summary's numbers."""

import base64
import json
from html.parser import HTMLParser

import numpy as np
import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.core.units import format_number, format_quantity
from shakerdesign.present.report import report_html, unit_of_key, write_report

VOID = {"meta", "img", "br", "hr", "link", "input", "col", "area", "base", "source", "wbr"}

SUMMARY = {
    "name": "tower5 HMD El Centro",
    "software": {"name": "shakerdesign", "version": "0.1.0"},
    "model": {"name": "tower5", "n_dofs": 5, "dofs": [1, 2, 3, 4, 5],
              "natural_freq_hz": [0.524902, 1.757812, 2.95, 3.67, 5.38],
              "source": {"mass": "M5.txt", "stiffness": "K5.txt"}},
    "exciter": {"type": "hmd", "mass_kg": 1500.0, "floor": 5, "command_unit": "m/s^2"},
    "load": {"kind": "ground", "name": "elcentro", "fs_hz": 100.0, "duration_s": 40.0,
             "n_samples": 4000, "pga_m_s2": 0.1167, "pga_g": 0.0119, "scale_played": 0.238},
    "scale": 0.238,
    "rig_policy": "scaled",
    "target": [{"floor": 5, "quantity": "acceleration", "weight": 1.0}],
    "bandstop_rad_s": [[7.7, 8.8]],
    "errors": [{"floor": f, "quantity": "acceleration", "e_t": 0.1 * f, "e_f": 0.01 * f,
                "nrms_eq323": -0.3, "rel_rms": 0.9 / f} for f in range(1, 6)],
    "actuator": {"force_peak_N": 31698.6, "stroke_peak_m": 4.5858, "command_unit": "m/s^2"},
    # LimitCheck.to_dict() rows, as sd.design records them
    "limit_checks": [{"limit": "stroke", "value": 4.5858, "allowed": 5.0, "excess": -0.4142,
                      "channel": "predicted", "unit": "m", "time_s": 12.3, "passed": True},
                     {"limit": "acceleration", "value": 21.13, "allowed": 20.0, "excess": 1.13,
                      "channel": "predicted", "unit": "m/s^2", "time_s": 5.9,
                      "passed": False}],
}


class _Checker(HTMLParser):
    """Collects tags and attributes and checks that every element is closed in order."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.attrs, self.text = [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.attrs += [(tag, k, v or "") for k, v in attrs]
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def _png(tmp_path, name="fig.png"):
    # the smallest valid PNG: 1x1 pixel
    data = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8Dw"
                            "HwAFBQIAX8jx0gAAAABJRU5ErkJggg==")
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _parse(text):
    checker = _Checker()
    checker.feed(text)
    checker.close()
    return checker


def test_report_is_valid_html_and_links_to_nothing_outside(tmp_path):
    out = write_report(SUMMARY, [_png(tmp_path)], tmp_path / "report.html")
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    checker = _parse(text)
    assert checker.errors == [] and checker.stack == []
    links = [(t, k, v) for t, k, v in checker.attrs if k in ("src", "href")]
    assert links and all(v.startswith("data:image/png;base64,") for _, _, v in links)
    assert "http://" not in text and "https://" not in text and "@import" not in text


def test_report_shows_the_numbers_of_the_summary(tmp_path):
    text = " ".join(_parse(report_html(SUMMARY, [])).text)
    for row in SUMMARY["errors"]:
        for key in ("e_t", "e_f", "rel_rms"):
            assert format_number(row[key]) in text
    for f in SUMMARY["model"]["natural_freq_hz"]:
        assert format_number(f, 4) in text
    assert "scaled by 0.238 to fit the rig" in text  # the load actually played
    assert format_quantity(5.0 - 4.5858, "m") in text  # margin to the stroke limit: 0.414 m
    assert "VIOLATED" in text and "105.7 %" in text  # the acceleration limit it breaks
    assert "1.225-1.401 Hz" in text  # the band-stop band, 4 significant digits


def test_figures_are_embedded_in_order(tmp_path):
    figs = [_png(tmp_path, "a.png"), _png(tmp_path, "b.png")]
    text = report_html(SUMMARY, figs)
    assert text.count("data:image/png;base64,") == 2
    assert text.index("a.png") < text.index("b.png")


def test_a_figure_that_is_not_a_png_is_refused_and_nothing_written(tmp_path):
    bad = tmp_path / "x.png"
    bad.write_text("not an image")
    with pytest.raises(InputError, match="x.png: not a PNG image"):
        write_report(SUMMARY, [bad], tmp_path / "report.html")
    assert not (tmp_path / "report.html").exists()


def test_a_summary_without_rig_limits_says_nothing_was_checked():
    lean = {k: v for k, v in SUMMARY.items() if k != "limit_checks"}
    assert "No rig limits were given" in report_html(lean)


def test_keys_name_their_units_by_suffix():
    assert [unit_of_key(k) for k in ("stroke_peak_m", "max_accel_m_s2", "force_rms_N",
                                     "max_rate_N_s", "fs_hz", "e_t")] == \
        ["m", "m/s^2", "N", "N/s", "Hz", ""]


def test_report_of_a_real_summary_round_trips_through_json(tmp_path):
    # a summary read back from summary.json (floats, lists) makes the same page
    back = json.loads(json.dumps(SUMMARY))
    assert report_html(back) == report_html(SUMMARY)
    assert np.isfinite(back["errors"][0]["e_t"])


def test_command_rate_is_in_the_command_unit_per_second():
    summary = dict(SUMMARY, actuator={"command_rate_peak_per_s": 183.0, "command_unit": "V"})
    text = " | ".join(_parse(report_html(summary)).text)
    assert "command_rate_peak_per_s | 183 V/s" in text


def test_report_command_writes_the_page_of_a_run_folder(tmp_path, capsys):
    from shakerdesign.cli import main

    (tmp_path / "summary.json").write_text(json.dumps(SUMMARY))
    _png(tmp_path, "errors.png")
    _png(tmp_path, "command.png")
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.html").read_text()
    assert text.index("command.png") < text.index("errors.png")  # the reading order
    assert "wrote" in capsys.readouterr().out


def test_report_command_on_a_folder_without_summary_is_one_line_exit_2(tmp_path, capsys):
    from shakerdesign.cli import main

    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "summary.json: not found" in err
    assert list(tmp_path.iterdir()) == []


def test_report_of_a_folder_takes_its_heading_from_the_job_name(tmp_path):
    from shakerdesign.present.report import report_for_folder

    lean = {k: v for k, v in SUMMARY.items() if k != "name"}
    (tmp_path / "summary.json").write_text(json.dumps(lean))
    (tmp_path / "job.toml").write_text('name = "tower5 El Centro at 0.05 g"\n')
    text = report_for_folder(tmp_path).read_text()
    assert "<h1>tower5 El Centro at 0.05 g</h1>" in text


def test_voltage_and_refinement_are_reported_when_the_run_has_them():
    summary = dict(SUMMARY, voltage={"peak_V": 7.25, "actuator_band_hz": [0.2, 12.0]},
                   refinement={"method": "qp", "iterations": 412, "attempts": [{"x": 1}]})
    text = " | ".join(_parse(report_html(summary)).text)
    assert "peak_V | 7.25 V" in text and "actuator_band_hz | 0.2, 12 Hz" in text
    assert "iterations | 412" in text and "attempts" not in text


def test_report_of_a_real_design_run_shows_its_errors_per_floor(tmp_path):
    from shakerdesign.loads.groundmotion import kanai_tajimi
    from shakerdesign.model.building import rayleigh_damping, shear_building
    from shakerdesign.model.exciters import LMS
    from shakerdesign.pipeline.run import run_design
    from shakerdesign.present import figures

    model = shear_building([1e4] * 3, [2e7] * 3)
    model = model.with_damping(rayleigh_damping(model, 0.02))
    run = run_design(model, LMS(300.0, 3), kanai_tajimi(8.0, 50.0, pga=1.0, seed=5),
                     ["3:acceleration"], bands="none", envelope_s=(1.0, 1.0))
    summary = json.loads(json.dumps(run.summary(), default=float))
    png = figures.errors_figure(run, tmp_path / "errors.png")
    out = write_report(summary, [png], tmp_path / "report.html")
    checker = _parse(out.read_text())
    assert checker.errors == [] and checker.stack == []
    text = " ".join(checker.text)
    for row in summary["errors"]:
        assert format_number(row["e_t"]) in text and format_number(row["rel_rms"]) in text
    assert format_quantity(summary["actuator"]["force_peak_N"], "N") in text
