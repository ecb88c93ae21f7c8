"""Figures: every axis names quantity and unit, every floor target vs achieved with the
difference, one time axis, integer floor ticks, plain log labels, zeros and bands drawn."""

import re

import numpy as np
import pytest

from shakerdesign.present import figures

UNIT = re.compile(r"\[[^\]]+\]")  # "[m/s^2]", "[Hz]", "[-]"


@pytest.fixture(scope="module")
def run(small_lms_run):
    return small_lms_run


def _labelled_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible() and ax.lines]


def _close(fig):
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.mark.parametrize("build", ["build_transfer_function_figure", "build_command_figure",
                                   "build_floors_figure", "build_errors_figure"])
def test_every_axis_with_data_names_its_quantity_and_unit(run, build):
    fig = getattr(figures, build)(run)
    try:
        for ax in _labelled_axes(fig):
            if not ax.get_ylabel():  # a y axis shared with a labelled panel
                assert len(ax.get_shared_y_axes().get_siblings(ax)) > 1
                continue
            # the floor axis is a count, the only label without a unit
            assert ax.get_ylabel() == "floor" or UNIT.search(ax.get_ylabel()), \
                (build, ax.get_ylabel())
            if ax.get_xlabel():  # shared x axes label only the bottom panel
                assert UNIT.search(ax.get_xlabel()), (build, ax.get_xlabel())
        # the bottom row of every column carries the x label
        assert any(UNIT.search(ax.get_xlabel() or "") for ax in fig.axes)
        # legends are figure legends above the panels, never inside an axes
        assert all(ax.get_legend() is None for ax in fig.axes)
    finally:
        _close(fig)


def test_command_figure_puts_every_time_panel_on_the_command_time_axis(run):
    fig = figures.build_command_figure(run)
    try:
        time_axes = [ax for ax in fig.axes if "frequency" not in ax.get_xlabel()][:4]
        limits = {ax.get_xlim() for ax in time_axes}
        assert limits == {(run.design.time[0], run.design.time[-1])}
        labels = [line.get_label() for ax in fig.axes for line in ax.lines]
        assert "difference (achieved - target)" in labels
    finally:
        _close(fig)


def test_floors_figure_draws_target_achieved_and_difference_for_every_floor(run):
    fig = figures.build_floors_figure(run)
    try:
        rows = [ax for ax in fig.axes if ax.get_ylabel().startswith("floor")]
        assert sorted(int(ax.get_ylabel().split()[1]) for ax in rows) == [1, 2, 3, 4]
        for ax in rows:
            assert len(ax.lines) == 3  # target, achieved, difference
            # the time axis starts at the pre-roll's start, not at the record's
            assert ax.get_xlim() == (run.design.time[0], run.design.time[-1])
        i = run.floor_outputs.index("acceleration:2")
        diff = rows[[int(a.get_ylabel().split()[1]) for a in rows].index(2)].lines[2]
        n_pre, n_rec = run.design.n_preroll, run.design.n_record
        np.testing.assert_allclose(diff.get_ydata()[n_pre:n_pre + n_rec],
                                   run.response_command[i] - run.response_load[i],
                                   rtol=0, atol=1e-12)
    finally:
        _close(fig)


def test_many_floors_are_a_spread_that_keeps_the_targets(run, monkeypatch):
    monkeypatch.setattr(figures, "MAX_FLOOR_ROWS", 2)
    rows = figures._floor_rows(run, "acceleration")
    assert rows[0] == "acceleration:4" and "acceleration:1" in rows and len(rows) == 2


def test_errors_figure_has_integer_floor_ticks_and_plain_log_labels(run):
    fig = figures.build_errors_figure(run)
    try:
        fig.canvas.draw()
        ticks = fig.axes[0].get_yticks()
        np.testing.assert_array_equal(ticks, np.round(ticks))
        for ax in fig.axes:
            texts = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
            assert texts and not any("$" in t or "10^" in t for t in texts), texts
    finally:
        _close(fig)


def test_transfer_function_draws_the_zeros_and_bands_its_title_names(run):
    fig = figures.build_transfer_function_figure(run)
    try:
        ax = fig.axes[0]
        title = ax.get_title()
        zeros = [line for line in ax.lines if line.get_linestyle() == ":"]
        plant = run.exciter.couple(run.model)
        f_lo, f_hi = ax.get_xlim()  # the LMS's double zero at 0 Hz is off the log axis
        expected = [abs(z) / (2 * np.pi) for z in plant.zeros("acceleration:4", "command")
                    if z.imag >= 0 and f_lo <= abs(z) / (2 * np.pi) < f_hi]
        assert expected  # the chain has zeros between its modes
        assert len(zeros) == len(expected) and "zeros" in title
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        if run.design.bands_rad_s:
            assert "band-stop bands" in title and "band-stop" in legend
        assert "band limit" in title and "outside the band limit" in legend
    finally:
        _close(fig)


@pytest.mark.slow
def test_design_figures_writes_every_png_atomically(run, tmp_path):
    paths = figures.render_design_figures(run, tmp_path)
    assert [p.name for p in paths] == ["transfer_function.png", "command.png", "floors.png",
                                       "floors_displacement.png", "errors.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)
    assert all(p.read_bytes().startswith(b"\x89PNG") for p in paths)


def test_importing_figures_does_not_import_matplotlib():
    import subprocess
    import sys

    code = "import sys, shakerdesign.present.figures; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
