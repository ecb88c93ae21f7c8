"""The one progress mechanism: its line formats, and the long runs that report through it.

A ``Progress`` given to the campaign, the robustness study or the device test receives their
stages and steps (the plays, the sampled buildings, the simulation); without one they are
silent.
"""

import io
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import shakerdesign as sd
from shakerdesign.core.progress import Progress, as_progress

ROOT = Path(__file__).parents[2]

# 8 s of a seeded quake at 50 Hz on the built-in tower: a design of about 0.2 s
TOY_JOB = {"name": "toy quake", "model": {"builtin": "tower5"},
           "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
           "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 8.0,
                    "fs_hz": 50.0, "pga_g": 0.01, "seed": 1},
           "design": {"targets": ["5:acceleration"], "band_limit_hz": [0.15, 8.0],
                      "envelope_s": [2.0, 5.0]}}

TOY_TOML = """[model]
builtin = "tower5"
[exciter]
type = "hmd"
floor = 5
mass_kg = 1500.0
[load]
type = "ground"
generator = "kanai-tajimi"
duration_s = 8.0
fs_hz = 50.0
pga_g = 0.01
seed = 1
[design]
targets = ["5:acceleration"]
band_limit_hz = [0.15, 8.0]
envelope_s = [2.0, 5.0]
"""


def lines(stream: io.StringIO) -> list[str]:
    return stream.getvalue().splitlines()


def test_a_step_is_one_timed_line_a_note_is_indented_a_say_is_as_it_is():
    stream = io.StringIO()
    progress = Progress(stream=stream)
    with progress.step("solve"):
        pass
    progress.note("detail")
    progress.say("headline")
    step, note, say = lines(stream)
    assert step.startswith("  solve: ") and step.endswith(" s")
    assert (note, say) == ("  detail", "headline")
    assert set(progress.timings) == {"solve"}


def test_a_quiet_progress_prints_nothing_but_still_times_its_steps():
    stream = io.StringIO()
    progress = Progress(quiet=True, stream=stream)
    with progress.step("solve"):
        pass
    progress.note("detail")
    progress.say("headline")
    assert stream.getvalue() == "" and "solve" in progress.timings
    assert as_progress(None).quiet and as_progress(progress) is progress


def test_the_campaign_reports_its_design_and_every_play_through_its_progress(tmp_path, capsys):
    (tmp_path / "job.toml").write_text(TOY_TOML)
    (tmp_path / "b.toml").write_text('[model]\nbuiltin = "tower5"\n'
                                     '[perturb]\nfrequency_scale = 1.02\n')
    stream = io.StringIO()
    result = sd.run_campaign(tmp_path / "job.toml", sd.load_building(tmp_path / "b.toml"),
                             iterations=2, reference=False, progress=Progress(stream=stream))
    got = lines(stream)
    assert got[0] == "  design on the model (job.toml)"
    assert [line.split(":")[0] for line in got[1:3]] == ["  play 0", "  play 1"]
    assert got[-1] == f"  {result.message}" and len(got) == 4
    assert capsys.readouterr().err == ""  # the design and the projections inside are silent


def test_the_robustness_study_reports_its_sampled_buildings_and_is_silent_without(capsys):
    run = sd.design(**sd.job_from_dict(TOY_JOB))
    cov = sd.modal_uncertainty(5, freq_cov=0.01, damping_cov=0.2)
    options = sd.RobustnessOptions(n_samples=5, robust_samples=0, check_samples=1)
    stream = io.StringIO()
    sd.robustness_study(run, cov, options, progress=Progress(stream=stream))
    got = lines(stream)
    # a line every 50 sampled buildings and one at the last, then the virtual-test check
    assert got[0].startswith("  sample 5/5 (") and got[0].endswith(" s)")
    assert got[1].startswith("virtual test on 1 samples: largest difference ") and len(got) == 2
    sd.robustness_study(run, cov, replace(options, check_samples=0))
    assert capsys.readouterr().err == ""


def test_the_device_test_announces_its_simulation_through_its_progress(capsys):
    from shakerdesign.device.mrdamper import load_device
    from shakerdesign.device.testrun import DeviceExcitation, choose_controller, run_device_test
    from shakerdesign.model.tower5 import tower5_model

    model = tower5_model()
    device = load_device(ROOT / "cli" / "mr-damper-1t.toml")
    device.installation.floor = model.dofs[model.index(device.installation.floor)]
    fs = 100.0
    ground = 0.05 * np.sin(2 * np.pi * 1.0 * np.arange(200) / fs)
    stream = io.StringIO()
    result = run_device_test(model, device, choose_controller("passive:1.0", device),
                             DeviceExcitation(ground, fs), progress=Progress(stream=stream))
    assert lines(stream) == ["  simulating 200 samples ..."]
    assert 0 < result.indices["J_disp"] < 1
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("quiet", [False, True])
def test_the_robustness_command_prints_its_progress_unless_quiet(quiet, tmp_path, main, capsys):
    (tmp_path / "job.toml").write_text(TOY_TOML)
    rc = main(["robustness", str(tmp_path / "job.toml"), "--samples", "5", "--no-robust",
               "--check", "0", "--out", str(tmp_path / "out"), "--no-figures"]
              + (["--quiet"] if quiet else []))
    err = capsys.readouterr().err.splitlines()
    assert rc == 0
    if quiet:
        assert err == []
    else:
        assert err[0].startswith("shakerdesign robustness: ") and " designed in " in err[0]
        assert err[1].startswith("  sample 5/5 (") and len(err) == 2
