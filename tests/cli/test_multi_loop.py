"""`shakerdesign play / iterate / campaign` with several exciters, through the real main()."""

import json
import re

import numpy as np
import pytest

from shakerdesign import cli
from shakerdesign.export import read_command, write_command
from shakerdesign.export.signal import CommandSignal
from tests.conftest import shipped_job

TWO_HMD = [{"type": "hmd", "floor": 3, "mass_kg": 1500.0, "label": "hmd3"},
           {"type": "hmd", "floor": 5, "mass_kg": 1500.0, "label": "hmd5"}]


def test_play_refuses_channels_the_building_has_no_exciter_for(tmp_path, capsys):
    cmd = CommandSignal(np.zeros((2, 200)), 100.0, ["hmd3", "hmd5"], ["m/s^2"] * 2,
                        metadata={"exciters": TWO_HMD})
    path = write_command(cmd, tmp_path / "drive.csv")
    building = tmp_path / "b.toml"
    building.write_text('[model]\nbuiltin = "tower5"\n[[exciter]]\ntype = "hmd"\nfloor = 4\n'
                        'mass_kg = 1500.0\n')
    rc = cli.main(["play", str(path), "--building", str(building), "--out",
                   str(tmp_path / "m"), "--no-rig-check"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "channels hmd3, hmd5" in err and "exciters hmd4" in err
    assert not list(tmp_path.glob("m*"))


def _two_hmd_job(tmp_path):
    """The shipped two-HMD job at El Centro 0.0035 g without its refinement: there the
    unrefined drive is within both HMDs' rigs on the design model (both fit up to 0.0039 g), so
    the loop's corrections are what the campaign measures, not the rig's limits."""
    shipped = shipped_job("tower5-elcentro-two-hmd.toml")
    text = shipped.read_text().replace("pga_g = 0.05", "pga_g = 0.0035")
    text = re.sub(r"(?ms)^\[refine\]$.*?(?=^\[export\]$)", "", text)
    rig = (shipped.parent / "rig-tower5-hmd.toml").resolve()
    text = text.replace('rig = "rig-tower5-hmd.toml"', f'rig = "{rig.as_posix()}"')
    assert "pga_g = 0.0035" in text and not re.search(r"(?m)^\[refine\]", text)
    job = tmp_path / "two-hmd-0.0035g.toml"
    job.write_text(text)
    return job


@pytest.mark.slow
def test_two_exciter_campaign_converges_on_the_initial_tower_in_at_most_8_plays(tmp_path,
                                                                                capsys):
    building = shipped_job("building-tower5-initial-two-hmd.toml")
    out = tmp_path / "campaign"
    rc = cli.main(["campaign", str(_two_hmd_job(tmp_path)), "--building", str(building),
                   "--out", str(out), "--iterations", "8"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "converged"
    plays = summary["plays"]
    assert len(plays) <= 8
    assert [p["kind"] for p in plays[:2]] == ["identification"] * 2
    last = plays[-1]["targets"]
    assert set(last) == {"3:acceleration", "5:acceleration"}
    assert max(last.values()) <= 0.03
    # every play was checked against both HMDs' rigs, and stayed within them
    assert all(m["share"] <= 1 for p in plays for m in p["rig_margins"])
    assert {m["channel"] for m in plays[-1]["rig_margins"]} == {"hmd3", "hmd5"}
    # the drives kept: a first-class multi-channel command, a channel per exciter
    kept = read_command(out / "command.h5")
    assert kept.channels == ["hmd3", "hmd5"] and kept.metadata["rigs"]["hmd3"]
    assert "converged" in capsys.readouterr().out


@pytest.mark.slow
def test_iterate_from_the_identification_plays_writes_the_next_drives(tmp_path, capsys):
    building = shipped_job("building-tower5-initial-two-hmd.toml")
    job = _two_hmd_job(tmp_path)
    camp = tmp_path / "campaign"
    assert cli.main(["campaign", str(job), "--building", str(building), "--out", str(camp),
                     "--iterations", "3"]) == 0
    records = []
    for k in (0, 1):  # replay the campaign's identification drives with the play command
        assert cli.main(["play", str(camp / f"drive_{k}.h5"), "--building", str(building),
                         "--out", str(tmp_path / f"m{k}"), "--seed", str(k + 1)]) == 0
        records += ["--measured", str(tmp_path / f"m{k}.h5")]
    rc = cli.main(["iterate", "--job", str(job), "--drive", str(camp / "drive_1.h5"),
                   *records, "--out", str(tmp_path / "it")])
    assert rc == 0
    nxt = read_command(tmp_path / "it" / "command.csv")
    assert nxt.channels == ["hmd3", "hmd5"]
    np.testing.assert_allclose(nxt.data, read_command(camp / "drive_2.h5").data, rtol=0,
                               atol=1e-9 * np.abs(nxt.data).max())


@pytest.mark.slow
def test_play_takes_a_multi_exciter_design_folder_and_checks_both_rigs(tmp_path, capsys):
    # the shipped job's refined drive (95 % of both rigs on the model) reaches 0.4014 m of
    # hmd3 stroke on the test building, which play refuses; the copy at 0.0035 g plays
    job = _two_hmd_job(tmp_path)
    design = tmp_path / "design"
    assert cli.main(["design", str(job), "--out", str(design), "--quiet", "--no-figures"]) == 0
    building = shipped_job("building-tower5-initial-two-hmd.toml")
    rc = cli.main(["play", str(design), "--building", str(building), "--out",
                   str(tmp_path / "m0")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "hmd3 stroke limit 0.4 m" in out and "hmd5 acceleration limit 3 m/s^2" in out
    rec = read_command(tmp_path / "m0.h5")
    assert rec.channels[:3] == ["hmd3", "hmd5", "1:acceleration"]
    assert "hmd5:stroke" in rec.channels


def _peaks_of_play(csv_path) -> dict[str, float]:
    """Column -> |peak| of a played record's CSV."""
    header = csv_path.read_text().splitlines()[0].split(",")
    data = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    return {name: float(np.max(np.abs(data[:, i]))) for i, name in enumerate(header)}


@pytest.mark.slow
def test_the_shipped_two_hmd_drive_plays_on_the_test_building_within_both_rigs(
        tmp_path, main, capsys):
    """The shipped job holds both rigs' limits on 30 sampled buildings as well as the model:
    its drive plays on cli/building-tower5-initial-two-hmd.toml (exit 0) with every exciter
    within its rig (stroke 0.4 m, acceleration 3 m/s^2); refined on the model alone (the same
    job without the scenario keys) the 3rd-floor HMD's stroke there passes 0.4 m and play
    refuses it (exit 2, nothing written). The summary reports, per exciter and limit, the share
    of the model's limit used and the share of 300 other sampled buildings within it."""
    job = shipped_job("tower5-elcentro-two-hmd.toml")
    building = job.parent / "building-tower5-initial-two-hmd.toml"
    out = tmp_path / "design"
    assert main(["design", str(job), "--out", str(out), "--quiet", "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["play", str(out), "--building", str(building), "--out",
                 str(tmp_path / "played")]) == 0
    peaks = _peaks_of_play(tmp_path / "played.csv")
    for label in ("hmd3", "hmd5"):
        assert peaks[f"{label}:stroke [m]"] <= 0.4
        assert peaks[f"{label} [m/s^2]"] <= 3.0
    checked = json.loads((out / "summary.json").read_text())["refinement"]["scenarios"]
    assert checked["checked_on"]["buildings"] == 300 and checked["checked_seed"] == 12
    for label in ("hmd3", "hmd5"):
        for name in ("stroke", "acceleration"):
            row = checked["checked_on"]["exciters"][label][name]
            assert row["share_within_limit"] >= 0.95
            assert row["model_used_of_limit"] <= 0.95 * (1 + 1e-9)
    capsys.readouterr()
    alone = tmp_path / "model-only.toml"
    text = re.sub(r"(?m)^(scenarios|freq_cov|damping_cov|seed|check_scenarios) = .*$", "",
                  job.read_text())
    alone.write_text(text.replace('rig = "rig-tower5-hmd.toml"',
                                  f'rig = "{job.parent / "rig-tower5-hmd.toml"}"'))
    assert main(["design", str(alone), "--out", str(tmp_path / "alone"), "--quiet",
                 "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["play", str(tmp_path / "alone"), "--building", str(building), "--out",
                 str(tmp_path / "alone-played")]) == 2
    assert "hmd3" in capsys.readouterr().err
    assert not list(tmp_path.glob("alone-played*"))
    held, plain = ({t["channel"]: t["rel_rms"] for t in json.loads(
        (folder / "summary.json").read_text())["targets"]} for folder in (out, tmp_path / "alone"))
    print("target rel_rms, held on the samples vs the model alone: " + ", ".join(
        f"{k} {held[k]:.5f} vs {plain[k]:.5f} ({held[k] - plain[k]:+.5f})" for k in held))
    assert all(held[k] - plain[k] < 0.05 * plain[k] for k in held)  # a modest cost
