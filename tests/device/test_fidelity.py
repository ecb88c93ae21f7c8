"""The device study: records scaled to the HMD profile, the same scale for the earthquake and
the pseudo-test, indices and the fidelity table."""

from pathlib import Path

import numpy as np
import pytest

from shakerdesign.device.fidelity import (
    TARGETS,
    FidelityOptions,
    StudyResult,
    controllers_figure,
    design_pseudo_command,
    fidelity_figure,
    passive_sweep_figure,
    run_study,
    scale_records,
)
from shakerdesign.device.mrdamper import load_device
from shakerdesign.loads.groundmotion import GroundMotion, kanai_tajimi, read_record
from shakerdesign.model.exciters import HMD
from shakerdesign.model.tower5 import hmd_rig, tower5_model
from tests.conftest import shared

DEVICE = Path(__file__).resolve().parents[2] / "cli" / "mr-damper-1t.toml"


@pytest.fixture(scope="module")
def short_study():
    # One 20 s Kanai-Tajimi record, three cases: quick, and the same code as the full study.
    records = {"KT": kanai_tajimi(20.0, 100.0, seed=9)}
    cases = (("none", "none", None), ("passive 0.0 A", "passive", 0.0),
             ("passive 3.0 A", "passive", 3.0), ("MEDA", "meda", None))
    return run_study(tower5_model(), load_device(DEVICE), FidelityOptions(cases=cases),
                     records=records)


@pytest.mark.slow
def test_el_centro_commands_fit_the_hmd_profile_at_the_stated_scale():
    gm = read_record(shared("ground_motions", "elcentro_1940_ns.txt"), dt=0.01, unit="cm/s^2")
    sc = scale_records(tower5_model(), HMD(1500.0, 5), {"El Centro": gm})[0]
    rig = hmd_rig()
    ratios = [max(c.stroke_peak_m / rig.max_stroke_m, c.accel_peak_m_s2 / rig.max_accel_m_s2)
              for c in sc.commands.values()]
    assert max(ratios) == pytest.approx(0.98, rel=1e-9)  # the binding limit at the margin
    assert np.allclose(sc.record.accel, gm.accel * sc.factor)
    # Linear design: the scaled command is the design of the scaled record.
    direct = design_pseudo_command(tower5_model(), HMD(1500.0, 5), sc.record,
                                   TARGETS["5th-floor acceleration"])
    cmd = sc.commands["5th-floor acceleration"].command
    assert np.max(np.abs(direct.command - cmd)) < 1e-9 * np.max(np.abs(cmd))


@pytest.mark.slow
def test_indices_are_one_for_the_uncontrolled_case_and_fall_with_current(short_study):
    for exc in ("ground", *TARGETS):
        none = short_study.get("KT", "none", exc)
        assert (none.J_disp, none.J_acc) == (1.0, 1.0)
        off = short_study.get("KT", "passive 0.0 A", exc)
        on = short_study.get("KT", "passive 3.0 A", exc)
        assert on.J_disp < off.J_disp < 1.0


@pytest.mark.slow
def test_fidelity_rows_hold_errors_and_kendall_tau(short_study):
    cases = ("passive 0.0 A", "passive 3.0 A", "MEDA")
    for target in TARGETS:
        (row,) = short_study.fidelity(target, cases)
        for key in ("J_disp", "J_acc"):
            errors = row[f"{key}_error"]
            for case in cases:
                a = getattr(short_study.get("KT", case, "ground"), key)
                b = getattr(short_study.get("KT", case, target), key)
                assert errors[case] == pytest.approx(b - a, abs=1e-15)
            assert -1.0 <= row[f"{key}_tau"] <= 1.0


def test_kendall_tau_is_one_for_the_same_ranking_and_minus_one_reversed():
    rows = []
    from shakerdesign.device.fidelity import CaseResult

    for i, case in enumerate("abc"):
        rows.append(CaseResult("r", case, "ground", i, i, 0, 0, 0, 0))
        rows.append(CaseResult("r", case, "same", 2 * i, 2 * i, 0, 0, 0, 0))
        rows.append(CaseResult("r", case, "reversed", -i, -i, 0, 0, 0, 0))
    res = StudyResult([type("S", (), {"name": "r"})()], rows)
    assert res.fidelity("same", "abc")[0]["J_disp_tau"] == pytest.approx(1.0)
    assert res.fidelity("reversed", "abc")[0]["J_acc_tau"] == pytest.approx(-1.0)


@pytest.mark.slow
def test_study_figures_are_written(short_study, tmp_path):
    for fig in (passive_sweep_figure, controllers_figure, fidelity_figure):
        kwargs = {} if fig is passive_sweep_figure else {
            "cases": ("passive 0.0 A", "passive 3.0 A", "MEDA")}
        path = fig(short_study, tmp_path / f"{fig.__name__}.png", **kwargs)
        assert path.stat().st_size > 10_000


def test_scaled_record_keeps_its_provenance():
    gm = GroundMotion(np.sin(np.arange(500) / 10.0), 100.0, "sine")
    sc = scale_records(tower5_model(), HMD(1500.0, 5), {"sine": gm})[0]
    assert sc.record.source["scale_to_hmd_profile"] == sc.factor
    assert sc.to_dict()["pga_m_s2"] == pytest.approx(sc.factor * gm.pga)
