"""``[refine]`` of a multi-exciter job (pipeline.multi_refinement), through ``design``.

The small case is the tower with two HMDs under a short seeded quake, past their rigs; the
slow ones are the issue's: the shipped two-exciter jobs at the record's real scale, each
beside the one-exciter design refined within the same rig on the same record, per floor.
"""

import json

import pytest

from tests.conftest import shared, shipped_job

RIG = """name = "hmd"
fs_hz = 100.0
unit = "m/s^2"
max_stroke_m = 0.05
max_accel_m_s2 = 1.0
"""

JOB = """name = "two HMDs, refined"
[model]
builtin = "tower5"
[[exciter]]
type = "hmd"
floor = 3
mass_kg = 1500.0
rig = "rig.toml"
[[exciter]]
type = "hmd"
floor = 5
mass_kg = 1500.0
rig = "rig.toml"
[load]
type = "ground"
generator = "kanai-tajimi"
duration_s = 6.0
fs_hz = 100.0
seed = 3
pga_g = 0.05
[design]
targets = ["3:acceleration", "5:acceleration"]
band_limit_hz = [0.3, 8.0]
envelope_s = [1.0, 2.0]
"""


def _write(tmp_path, refine: bool):
    (tmp_path / "rig.toml").write_text(RIG)
    job = tmp_path / "job.toml"
    job.write_text(JOB + ('[refine]\nmethod = "qp"\n' if refine else ""))
    return job


@pytest.mark.slow
def test_refine_brings_both_exciters_within_their_rigs_where_the_design_is_refused(
        tmp_path, main, capsys):
    """Unrefined, the drive is past the rigs (exit 2, nothing written); with ``[refine]`` both
    HMDs play within their rig less its 5 % margin, the summary holds every exciter's share
    of each limit and every floor's error before and after, and the console says so."""
    job = _write(tmp_path, refine=False)
    assert main(["design", str(job), "--out", str(tmp_path / "a"), "--no-figures"]) == 2
    assert not (tmp_path / "a").exists()
    capsys.readouterr()
    job = _write(tmp_path, refine=True)
    assert main(["design", str(job), "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "refined by QP within every exciter's rig" in text
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    ref = summary["refinement"]
    assert ref["refined"] and set(ref["peak_over_bound"]) == {"hmd3", "hmd5"}
    for label in ("hmd3", "hmd5"):
        rows = summary["rig_margin"][label]["limits"]
        assert {"stroke", "acceleration"} <= set(rows)
        assert all(r["peak"] <= r["allowed"] * (1 + 1e-9) for r in rows.values())
        assert max(r["used_of_limit"] for r in rows.values()) > 0.9  # the rig is used
    assert all(c["passed"] for c in summary["limit_checks"])
    assert set(ref["floors_rel_rms_after"]) >= {f"acceleration:{f}" for f in range(1, 6)}
    assert max(ref["rel_rms_band_before"].values()) < 0.05  # 1 s ramps on a 6 s record
    assert all(0 < v < 1 for v in ref["rel_rms_after"].values())


@pytest.mark.slow
def test_scenario_limited_refinement_reports_each_exciters_limits_on_the_model_and_others(
        tmp_path, main, capsys):
    """``scenarios = 6``: both HMDs within their rig less its margin on the 6 buildings
    designed on; the summary reports, per exciter and limit, the share of the limit the model
    uses and the share of 40 other sampled buildings (seed + 1) within the limit and within it
    less the margin; the console names both."""
    (tmp_path / "rig.toml").write_text(RIG)
    job = tmp_path / "job.toml"
    job.write_text(JOB + '[refine]\nmethod = "qp"\nscenarios = 6\nseed = 2\n'
                   'check_scenarios = 40\n')
    assert main(["design", str(job), "--out", str(tmp_path / "s"), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "limits held on 6 sampled buildings (COV 1 % frequency, 20 % damping, seed 2)" in text
    assert "limits checked on 40 sampled buildings" in text
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    scen = summary["refinement"]["scenarios"]
    assert (scen["freq_cov"], scen["damping_cov"], scen["seed"], scen["checked_seed"]) \
        == (0.01, 0.2, 2, 3)
    assert scen["designed_on"]["buildings"] == 6 and scen["checked_on"]["buildings"] == 40
    for label in ("hmd3", "hmd5"):
        for name in ("stroke", "acceleration"):
            held = scen["designed_on"]["exciters"][label][name]
            assert held["share_within_allowed"] == 1.0
            assert held["worst_peak"] <= held["allowed"] * (1 + 1e-9)
            other = scen["checked_on"]["exciters"][label][name]
            assert 0.0 <= other["share_within_allowed"] <= other["share_within_limit"] <= 1.0
            model = summary["rig_margin"][label]["limits"][name]
            assert other["model_used_of_limit"] == pytest.approx(model["used_of_limit"])


@pytest.mark.slow
def test_design_refine_flag_refines_a_multi_exciter_job(tmp_path, main):
    job = _write(tmp_path, refine=False)
    assert main(["design", str(job), "--refine", "qp", "--out", str(tmp_path / "c"),
                 "--no-figures", "--quiet"]) == 0
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert summary["refinement"]["refined"]


def _floor_table(title, columns: dict, floors):
    print(f"\n{title}\n  floor  " + "".join(f"{c:>18}" for c in columns))
    for f in floors:
        print(f"  {f:>5}  " + "".join(f"{col[f]:18.4f}" for col in columns.values()))


def _multi(summary) -> dict:
    return {r["floor"]: r["rel_rms"] for r in summary["floors"]
            if r["quantity"] == "acceleration"}


def _single(summary) -> dict:
    return {e["floor"]: e["rel_rms"] for e in summary["errors"]
            if e["quantity"] == "acceleration"}


def _within_rigs(summary):
    for label, m in summary["rig_margin"].items():
        for name, r in m["limits"].items():
            assert r["peak"] <= r["allowed"] * (1 + 1e-9), (label, name)


def _run(main, args, out):
    assert main(["design", *args, "--out", str(out), "--no-figures", "--quiet"]) == 0
    return json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_tower5_two_hmds_within_their_rigs_beside_one(tmp_path, main):
    """El Centro at 0.05 g (the record's scale of the one-HMD job), each HMD within the tower's
    rig (stroke 0.4 m, acceleration 3 m/s^2, 5 % margin): refined together, the two HMDs take
    floor 3 to rel_rms 0.145 and floor 5 to 0.073, where one HMD on floor 5, refined within
    the same rig, leaves 0.52 and 0.17. The bounds asserted leave a margin of about 30 % on the
    measured values (solver tolerances move them by far less); unconstrained the two-HMD
    design reproduces both targets to <= 0.02."""
    two = _run(main, [str(shipped_job("tower5-elcentro-two-hmd.toml"))], tmp_path / "two")
    one = _run(main, [str(shipped_job("tower5-elcentro-hmd.toml"))], tmp_path / "one")
    e2, e1 = _multi(two), _single(one)
    _floor_table("tower5, El Centro 0.05 g, acceleration rel_rms, each HMD within its rig",
                 {"one HMD (5)": e1, "two HMDs (3, 5)": e2}, range(1, 6))
    _within_rigs(two)
    ref = two["refinement"]
    assert ref["refined"] and max(ref["rel_rms_before"].values()) <= 0.02
    assert e2[3] <= 0.2 and e2[5] <= 0.1
    assert e2[3] < 0.5 * e1[3] and e2[5] < e1[5]


@pytest.mark.slow
def test_benchmark76_two_lms_within_their_rigs_beside_one(tmp_path, main):
    """The across-wind record at the benchmark's own amplitude (75th floor 0.10 m/s^2 RMS
    uncontrolled), each 500 t LMS within cli/rig-benchmark76-lms.toml (450 kN, 0.55 m, 5 %
    margin). Refined together, the LMS on floors 50 and 76 take the 50th and 75th floors to
    rel_rms 0.28 and 0.27; one LMS on floor 76 refined within the same rig on the same record
    does worse on both. Unconstrained the two reproduce both targets to <= 0.02."""
    rig = shipped_job("rig-benchmark76-lms.toml")
    b76 = shared("benchmark76", "76dof_MKC_matrix.mat")
    two = _run(main, [str(shipped_job("benchmark76-wind-two-lms.toml"))], tmp_path / "two")
    single = tmp_path / "one.toml"
    single.write_text(f"""name = "benchmark76: one LMS on floor 76, the two-LMS job's record"
[model]
builtin = "benchmark76"
file = "{b76}"
[exciter]
type = "lms"
floor = 76
mass_kg = 500000.0
[load]
type = "wind"
generator = "across-wind"
duration_s = 600.0
fs_hz = 10.0
seed = 0
calibrate_rms_acc_m_s2 = 0.10
calibrate_floor = 75
[design]
targets = ["75:acceleration"]
bandstop_hz = "auto"
band_limit_hz = [0.05, 5.0]
envelope_s = [100.0, 100.0]
[rig]
file = "{rig}"
on_exceed = "refine"
""")
    one = _run(main, [str(single)], tmp_path / "one")
    e2, e1 = _multi(two), _single(one)
    _floor_table("benchmark76, across-wind, acceleration rel_rms, each LMS within its rig",
                 {"one LMS (76)": e1, "two LMS (50, 76)": e2},
                 (1, 10, 20, 30, 40, 50, 60, 70, 75, 76))
    _within_rigs(two)
    ref = two["refinement"]
    assert ref["refined"] and max(ref["rel_rms_before"].values()) <= 0.02
    assert e2[50] <= 0.35 and e2[75] <= 0.35
    assert e2[50] < e1[50] and e2[75] < e1[75]
