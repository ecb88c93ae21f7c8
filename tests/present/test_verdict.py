"""The verdict: the console and report.html open with it, and every acceleration says its frame
(a floor's is absolute, an HMD command the moving mass's absolute acceleration), the pre-roll's
motion in the summary, the console and the figures."""

import json
import re

import numpy as np
import pytest

from shakerdesign.cli import main
from shakerdesign.present import figures

FRAME = re.compile(r"absolute|relative to the ground", re.IGNORECASE)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    import contextlib
    import io

    out = tmp_path_factory.mktemp("demo") / "run"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        # no figures: they cost most of the run and these tests read the console and files
        assert main(["demo", "--out", str(out), "--quiet", "--no-figures"]) == 0
    return out, buf.getvalue().splitlines()


def test_the_console_opens_with_the_verdict(demo):
    _, lines = demo
    assert lines[0] == "verdict:"
    head = lines[1:lines.index("details:")]
    assert head[0].startswith("  within the rig tower5-hmd: largest use ")
    assert head[1].startswith("  target 5:acceleration (absolute): rel_rms ")
    assert "floors 1, 2, 3, 4 not reproduced" in head[2]
    assert "one exciter reproduces one floor" in head[2]
    assert head[3].startswith("  pre-roll ") and "building peak" in head[3]


def test_every_acceleration_on_the_console_says_its_frame(demo):
    _, lines = demo
    for line in lines:
        for m in re.finditer(r"acceleration", line):
            window = line[max(0, m.start() - 40): m.end() + 20]
            assert FRAME.search(window) or ":acceleration" in window, line


def test_summary_says_the_frames_and_the_preroll_motion(demo):
    out, _ = demo
    s = json.loads((out / "summary.json").read_text())
    assert s["frames"]["acceleration"] == "absolute"
    assert s["frames"]["displacement"] == "relative to the ground"
    assert s["frames"]["command"] == "moving-mass absolute acceleration"
    assert s["target"][0]["frame"] == "absolute"
    assert s["target"][0]["channel"] == "5:acceleration"
    pre = s["preroll_motion"]
    assert pre["frame"] == "absolute" and pre["unit"] == "m/s^2"
    assert 0 < pre["floor_peak"] and 0 < pre["share"] < 1
    assert pre["floor"] in (1, 2, 3, 4, 5)
    assert 0 < pre["stroke_peak_m"] <= 0.4


def test_the_command_csv_header_says_the_command_is_an_absolute_acceleration(demo):
    out, _ = demo
    header = [line for line in (out / "command.csv").read_text().splitlines()
              if not line[:1].isdigit() and not line.startswith("-")]
    assert any("moving-mass absolute acceleration" in line for line in header)


@pytest.mark.slow
def test_the_report_opens_with_the_verdict_and_keeps_solver_internals_for_the_appendix(
        tmp_path):
    out = tmp_path / "run"  # the demo with its figures: the report places them before the appendix
    assert main(["demo", "--out", str(out), "--quiet"]) == 0
    text = (out / "report.html").read_text()
    verdict, model = text.index("<h2>Verdict</h2>"), text.index("<h2>Model</h2>")
    assert verdict < model
    head = text[verdict:model]
    for words in ("within the rig", "target 5:acceleration (absolute)", "not reproduced",
                  "pre-roll motion", "building peak", "command.csv", "SHA-256", "UTC"):
        assert words in head, words
    appendix = text.index("Appendix: the solver")
    assert appendix > text.index("<h2>Figures</h2>")
    for internal in ("end_u_first", "band_above_knots", "reused_factorisation"):
        assert text.index(internal) > appendix, internal


@pytest.mark.slow
def test_figures_start_at_the_preroll_and_name_the_frame_of_every_acceleration(small_lms_run):
    run = small_lms_run
    for build in (figures.build_command_figure, figures.build_floors_figure):
        fig = build(run)
        try:
            time_axes = [ax for ax in fig.axes if ax.get_xlim()[0] < 0]
            assert time_axes
            for ax in time_axes:
                assert ax.get_xlim()[0] == pytest.approx(run.design.time[0])
                # the pre-roll is shaded: a span ending at t = 0
                ends = [p.get_x() + p.get_width() for p in ax.patches if hasattr(p, "get_x")]
                assert any(np.isclose(end, 0.0) for end in ends)
            labels = [ax.get_ylabel() for ax in fig.axes] + [fig.get_suptitle()]
            for label in labels:
                if "acceleration" in label:
                    assert FRAME.search(label), label
        finally:
            import matplotlib.pyplot as plt

            plt.close(fig)


def test_an_absolute_acceleration_is_a_target_a_user_can_name():
    from shakerdesign.model.plant import parse_output

    assert parse_output("5:absolute_acceleration") == (5, "acceleration")
    assert parse_output("acceleration:5") == parse_output("5:acceleration") == (5, "acceleration")


def test_floors_figure_draws_the_acceleration_in_the_frame_the_target_names(monkeypatch):
    from types import SimpleNamespace

    from shakerdesign.present import figures

    drawn = []
    monkeypatch.setattr(figures, "build_floors_figure", lambda r, q: drawn.append(q))
    monkeypatch.setattr(figures, "_finish", lambda fig, path: path)
    figures.floors_figure(SimpleNamespace(floor_outputs=["acceleration:5",
                                                         "relative_acceleration:5"]), "x.png")
    figures.floors_figure(SimpleNamespace(floor_outputs=["acceleration:5"]), "y.png")
    assert drawn == ["relative_acceleration", "acceleration"]
    assert figures._label("relative_acceleration:5") == \
        "floor 5 acceleration relative to the ground [m/s^2]"
