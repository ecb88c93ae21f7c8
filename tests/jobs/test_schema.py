"""The job schema: every table refuses an unknown key, every key a wrong type (the style of
python-control's kwargs test), limits must be positive, and job.toml round-trips exactly."""

import copy
import random
import string
import tomllib
from dataclasses import fields

import pytest
import tomli_w

from shakerdesign.cli import main
from shakerdesign.core.errors import InputError
from shakerdesign.jobs.schema import TABLES, parse_job, schema_reference

BASE = {
    "name": "schema test",
    "model": {"builtin": "tower5"},
    "exciter": {"type": "hmd", "floor": 5, "mass_kg": 1500.0},
    "load": {"type": "ground", "generator": "kanai-tajimi", "duration_s": 10.0, "seed": 1,
             "pga_g": 0.05},
    "design": {"targets": ["5:acceleration"], "bandstop_hz": "none"},
}

# A value of the wrong type for each kind of key.
WRONG = {"float": "heavy", "int": 4.7, "str": 5, "bool": "yes", "pair": [1.0],
         "floats": "x", "strs": 3, "bands": 3, "table": 3, "weights": "x",
         "int_or_auto": 0.5}


def _job_with(table: str, key: str, value) -> dict:
    raw = copy.deepcopy(BASE)
    raw.setdefault(table, {})[key] = value
    return raw


ALL_KEYS = [(t, f.name, f.metadata["kind"]) for t, cls in TABLES.items() for f in fields(cls)]


@pytest.mark.parametrize("table", list(TABLES))
def test_every_table_refuses_an_unknown_key_naming_table_key_and_the_closest(table):
    first = fields(TABLES[table])[0].name
    typo = first[:-1] + ("x" if first[-1] != "x" else "y")
    with pytest.raises(InputError) as err:
        parse_job(_job_with(table, typo, 1.0))
    msg = str(err.value)
    assert f"[{table}].{typo}: unknown key" in msg and f"did you mean `{first}`?" in msg


@pytest.mark.parametrize("table, key, kind", ALL_KEYS)
def test_every_key_refuses_a_wrong_type_naming_the_key(table, key, kind):
    with pytest.raises(InputError) as err:
        parse_job(_job_with(table, key, WRONG[kind]))
    assert f"[{table}].{key}" in str(err.value) and "expected" in str(err.value)


def test_the_named_cases_of_the_issue():
    with pytest.raises(InputError, match=r"\[load\]\.pga_gg: unknown key; did you mean "
                                         r"`pga_g`\?"):
        parse_job(_job_with("load", "pga_gg", 0.05))
    with pytest.raises(InputError, match=r"\[exciter\]\.mass_kg = 'heavy': expected a number"):
        parse_job(_job_with("exciter", "mass_kg", "heavy"))
    with pytest.raises(InputError, match=r"\[exciter\]\.floor = 4.7: expected a whole number"):
        parse_job(_job_with("exciter", "floor", 4.7))


@pytest.mark.parametrize("table, key", [
    ("rig", "max_stroke_m"), ("rig", "max_force_N"), ("rig", "max_accel_m_s2"),
    ("rig", "max_velocity_m_s"), ("rig", "max_rate"), ("rig", "fs_hz"), ("load", "fs_hz"),
    ("load", "dt_s"), ("load", "pga_g"), ("exciter", "mass_kg"), ("limits", "max_stroke_m")])
@pytest.mark.parametrize("value", [-1.0, 0.0, float("inf"), float("nan")])
def test_limits_rates_and_frequencies_must_be_finite_and_positive(table, key, value):
    with pytest.raises(InputError, match=rf"\[{table}\]\.{key}"):
        parse_job(_job_with(table, key, value))


def test_deprecated_limits_fold_into_the_rig_with_a_note():
    raw = _job_with("limits", "max_stroke_m", 0.4)
    raw["refine"] = {"max_force_N": 4500.0}
    spec = parse_job(raw)
    assert spec.rig.max_stroke_m == 0.4 and spec.rig.max_force_N == 4500.0
    assert spec.refine.max_force_N is None
    assert any("[limits] is deprecated" in n for n in spec.notes)
    raw["rig"] = {"max_stroke_m": 0.3}
    with pytest.raises(InputError, match="disagree"):
        parse_job(raw)


def test_the_schema_reference_lists_every_table_and_key():
    text = schema_reference()
    for table, cls in TABLES.items():
        assert f"[{table}]" in text
        for f in fields(cls):
            if not f.metadata["deprecated"]:
                assert f"  {f.name}" in text


def _odd_text(rng: random.Random) -> str:
    alphabet = string.printable + "äöü°±µ—\u2028"
    return "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 30)))


def test_a_job_written_as_toml_and_read_back_is_the_same_job():
    # property test over odd strings (newlines, quotes, backslashes, unicode) and odd keys
    # (spaces, dots, nested tables) in the free-form solver settings
    rng = random.Random(20261212)
    for _ in range(200):
        raw = copy.deepcopy(BASE)
        raw["name"] = _odd_text(rng)
        raw["model"]["name"] = _odd_text(rng)
        raw["refine"] = {"solver_settings": {
            _odd_text(rng) or "k": rng.random(), "a.b c": {"nested key": [1, 2.5, "x\ny"]},
            "eps abs": 1e-6}}
        raw["rig"] = {"name": _odd_text(rng), "max_stroke_m": rng.uniform(0.1, 1.0),
                      "range": [-rng.uniform(1, 10), rng.uniform(1, 10)]}
        spec = parse_job(raw)
        again = parse_job(tomllib.loads(tomli_w.dumps(spec.to_dict())))
        assert again == spec


def _write(tmp_path, raw, name="job.toml"):
    path = tmp_path / name
    path.write_text(tomli_w.dumps(raw))
    return path


@pytest.mark.parametrize("table, key, value, expect", [
    ("load", "pga_gg", 0.05, "[load].pga_gg: unknown key; did you mean `pga_g`?"),
    ("exciter", "mass_kg", "heavy", "[exciter].mass_kg = 'heavy': expected a number in kg"),
    ("exciter", "floor", 4.7, "[exciter].floor = 4.7: expected a whole number"),
    ("rig", "max_stroke_m", -0.4, "[rig].max_stroke_m = -0.4: expected a number > 0 m"),
    ("design", "preroll_s", -5.0, "[design].preroll_s = -5: expected a number >= 0 s"),
    ("load", "fs_hz", 0.0, "[load].fs_hz = 0: expected a number > 0 Hz"),
])
def test_bad_job_entries_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, table, key,
                                                                value, expect):
    path = _write(tmp_path, _job_with(table, key, value))
    out = tmp_path / "out"
    rc = main(["design", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and expect in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("content, expect", [
    (None, "is a folder"), (b"\x00\xff\xfe binary", "not a text file"),
    (b"[model\n", "not valid TOML")])
def test_a_job_path_that_is_a_folder_or_not_toml_exits_2(tmp_path, capsys, content, expect):
    path = tmp_path / "job.toml"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    rc = main(["design", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and expect in err and len(err.strip().splitlines()) == 1


def test_job_help_prints_the_schema(capsys):
    assert main(["job", "--help"]) == 0
    out = capsys.readouterr().out
    assert "[rig]" in out and "max_stroke_m [m]" in out and "on_exceed" in out


def test_bandstop_in_hz_is_the_same_notch_as_in_rad_s():
    import math

    hz = parse_job({**BASE, "design": {"targets": ["5:acceleration"],
                                       "bandstop_hz": [[1.5, 2.0]]}})
    rad = parse_job({**BASE, "design": {"targets": ["5:acceleration"],
                                        "bandstop_rad_s": [[3 * math.pi, 4 * math.pi]]}})
    old = parse_job({**BASE, "design": {"targets": ["5:acceleration"],
                                        "bandstop": [[3 * math.pi, 4 * math.pi]]}})
    import numpy as np

    np.testing.assert_allclose(hz.design.bands_rad_s(), rad.design.bands_rad_s(), rtol=1e-15)
    assert old.design.bands_rad_s() == rad.design.bands_rad_s()
    assert parse_job({**BASE, "design": {"targets": ["5:acceleration"]}}).design \
        .bands_rad_s() == "auto"


@pytest.mark.parametrize("keys", [("bandstop_hz", "bandstop"), ("bandstop_hz", "bandstop_rad_s"),
                                  ("bandstop_rad_s", "bandstop")])
def test_two_bandstop_keys_are_refused_in_one_line(tmp_path, capsys, keys):
    raw = copy.deepcopy(BASE)
    raw["design"] = {"targets": ["5:acceleration"], **{k: [[1.0, 2.0]] for k in keys}}
    job = tmp_path / "job.toml"
    job.write_text(tomli_w.dumps(raw))
    rc = main(["design", str(job), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert f"{keys[0]} and {keys[1]} both give the band-stop notches" in err
    assert not (tmp_path / "out").exists()


def test_a_band_in_hz_is_checked_in_hz():
    raw = _job_with("design", "bandstop_hz", [[2.0, 1.0]])
    with pytest.raises(InputError, match=r"bandstop_hz: band \[2, 1\] Hz: expected 0 <= f1 < f2"):
        parse_job(raw)


@pytest.mark.slow
def test_the_summary_and_console_report_the_band_stop_in_hz(tmp_path, capsys):
    import json
    import math

    raw = copy.deepcopy(BASE)
    raw["design"] = {"targets": ["5:acceleration"], "bandstop_hz": "auto",
                     "band_limit_hz": [0.15, 8.0], "envelope_s": [2.0, 5.0],
                     "postroll_s": 20.0}
    job = tmp_path / "job.toml"
    job.write_text(tomli_w.dumps(raw))
    assert main(["design", str(job), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["bandstop_hz"]
    for hz, rad in zip(summary["bandstop_hz"], summary["bandstop_rad_s"], strict=True):
        assert hz == pytest.approx([w / (2 * math.pi) for w in rad], rel=1e-15)
    line = next(x for x in capsys.readouterr().out.splitlines() if "band-stop" in x)
    lo, hi = summary["bandstop_hz"][0]
    assert f"band-stop {lo:.4g}-{hi:.4g} Hz (" in line
