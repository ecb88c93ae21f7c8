"""[[exciter]] job files (jobs.multi): parsed per entry, errors naming the entry."""

import pytest

from shakerdesign.core.errors import InputError
from shakerdesign.jobs.job import job_from_dict
from shakerdesign.jobs.multi import is_multi_exciter, multi_job_from_dict, parse_multi_job

RIG = """name = "hmd"
fs_hz = 100.0
unit = "m/s^2"
max_stroke_m = 0.4
max_accel_m_s2 = 3.0
"""


def _raw(**changes):
    raw = {"model": {"builtin": "tower5"},
           "exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0},
                       {"type": "hmd", "floor": 5, "mass_kg": 1500.0}],
           "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 5.0,
                    "pga_g": 0.01},
           "design": {"targets": ["3:acceleration", "5:acceleration"],
                      "band_limit_hz": [0.3, 8.0], "envelope_s": [1.0, 2.0]}}
    raw.update(changes)
    return raw


def test_each_entry_becomes_an_exciter_with_its_label_rig_and_band(tmp_path):
    (tmp_path / "rig.toml").write_text(RIG)
    raw = _raw(exciter=[{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "label": "mid",
                         "rig": "rig.toml", "band_limit_hz": [0.3, 5.0]},
                        {"type": "atmd", "floor": 5, "mass_kg": 1000.0, "freq_hz": 0.5,
                         "bandstop": [[10.0, 12.0]]}])
    job = multi_job_from_dict(raw, base=tmp_path)
    assert job.labels == ("mid", "atmd5")
    assert [e.type for e in job.exciters] == ["hmd", "atmd"]
    assert job.exciters[1].freq_hz == 0.5
    assert job.rigs[0].max_stroke_m == 0.4 and job.rigs[0].margin == 0.05
    assert job.rigs[1] is None
    assert job.options.exciter_bands[0].band_limit is not None
    assert job.options.exciter_bands[1].notches == ((10.0, 12.0),)
    assert job.targets == ("acceleration:3", "acceleration:5")
    assert job.options.labels == ("mid", "atmd5")


@pytest.mark.parametrize("change, match", [
    ({"exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0},
                  {"type": "hmd", "floor": 9, "mass_kg": 1500.0}]},
     r"^job \[\[exciter\]\] #2: floor 9 is not a floor of the 5-storey model"),
    ({"exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0},
                  {"type": "hmd", "floor": 5, "mas_kg": 1500.0}]},
     r"\[\[exciter\]\] #2: unknown key `mas_kg`; did you mean `mass_kg`"),
    ({"exciter": [{"type": "hmd", "floor": 3}, {"type": "hmd", "floor": 5, "mass_kg": 1.0}]},
     r"\[\[exciter\]\] #1: missing `mass_kg`"),
    ({"exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "label": "a"},
                  {"type": "hmd", "floor": 5, "mass_kg": 1500.0, "label": "a"}]},
     r"#2: label 'a' is also entry #1's"),
    ({"exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "label": "a b"}]},
     r"#1.label = 'a b': expected"),
    ({"exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "rig": "nowhere.toml"}]},
     r"nowhere.toml"),
    ({"exciter": [{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "freq_hz": 1.0}]},
     r"#1: freq_hz and damping_ratio are ATMD keys"),
    ({"design": {"targets": ["5:acceleration"]}},
     r"\[design\].targets: 1 target\(s\) for 2 \[\[exciter\]\] entries; expected at least as "
     "many targets as exciters"),
    ({"design": {"targets": ["3:acceleration", "7:acceleration"]}}, r"'7:acceleration'"),
    ({"design": {"targets": ["3:acceleration", "5:acceleration"], "bandstop": "auto"}},
     r"bandstop = \"auto\""),
    ({"rig": {"max_stroke_m": 0.4}}, r"\[rig\]: not in a multi-exciter job: give each "
     r"\[\[exciter\]\] its own `rig`"),
    ({"refine": {"method": "qp", "max_stroke_m": 0.3}}, r"\[refine\].max_stroke_m: a limit; "
     r"in a multi-exciter job each \[\[exciter\]\]'s own `rig`"),
    ({"refine": {"method": "qp", "scenarios": -1}}, r"\[refine\].scenarios = -1: expected a "
     "number >= 0"),
    ({"refine": {"method": "qp", "scenarios": 4, "freq_cov": 1.5}},
     r"\[refine\].freq_cov = 1.5: expected 0 <= ratio < 1"),
    ({"refine": {"method": "qp", "scenarios": 4, "modes_file": "nowhere.json"}},
     r"\[refine\].modes_file = 'nowhere.json': no such file"),
    ({"refine": {"method": "qp", "scenarios": 4, "samples": 4}},
     r"\[refine\].samples: unknown key"),
    ({"refine": {"method": "clip"}}, r"\[refine\].method = 'clip': only 'qp'"),
    ({"refine": {"decimate": 0}}, r"\[refine\]: refine decimate = 0"),
    ({"refine": {"method": "qp"}}, r"\[refine\]: no \[\[exciter\]\] has a `rig`"),
    ({"exciter": []}, r"no entries"),
])
def test_bad_entries_are_one_line_naming_the_entry(change, match, tmp_path):
    with pytest.raises(InputError, match=match) as err:
        multi_job_from_dict(_raw(**change), base=tmp_path)
    assert "\n" not in str(err.value)


def test_a_single_exciter_table_is_not_a_multi_exciter_job():
    assert not is_multi_exciter({"exciter": {"type": "hmd"}})
    with pytest.raises(InputError, match="expected \\[\\[exciter\\]\\]"):
        parse_multi_job({"exciter": {"type": "hmd"}})


def test_the_single_exciter_reader_points_an_exciter_array_to_design():
    with pytest.raises(InputError, match=r"\[\[exciter\]\] \(several exciters\) is a "
                       "multi-exciter job: `shakerdesign design` runs it"):
        job_from_dict(_raw())


def test_the_resolved_job_records_absolute_paths(tmp_path):
    (tmp_path / "rig.toml").write_text(RIG)
    raw = _raw(exciter=[{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "rig": "rig.toml"},
                        {"type": "hmd", "floor": 5, "mass_kg": 1500.0}])
    d = multi_job_from_dict(raw, base=tmp_path).resolved_toml()
    assert d["exciter"][0]["rig"] == str((tmp_path / "rig.toml").resolve())
    assert "rig" not in d["exciter"][1]
    assert d["design"]["targets"] == ["3:acceleration", "5:acceleration"]


def test_the_scenario_keys_are_the_single_exciter_jobs(tmp_path):
    """``[refine]`` takes the single-exciter job's scenario keys; ``modes_file`` is read
    relative to the job and recorded absolute; without ``scenarios`` the model alone."""
    (tmp_path / "rig.toml").write_text(RIG)
    (tmp_path / "modes.json").write_text('{"natural_freq_cov": [0.02]}')
    exciters = [{"type": "hmd", "floor": f, "mass_kg": 1500.0, "rig": "rig.toml"}
                for f in (3, 5)]
    refine = {"method": "qp", "scenarios": 12, "damping_cov": 0.3, "seed": 4,
              "check_scenarios": 50, "modes_file": "modes.json"}
    job = multi_job_from_dict(_raw(exciter=exciters, refine=refine), base=tmp_path)
    given = {k: v for k, v in refine.items() if k != "method"}
    assert job.scenarios == {**given, "modes_file": str((tmp_path / "modes.json").resolve())}
    assert job.resolved_toml()["refine"]["modes_file"] == str((tmp_path / "modes.json").resolve())
    plain = multi_job_from_dict(_raw(exciter=exciters, refine={"method": "qp"}), base=tmp_path)
    assert plain.scenarios is None
