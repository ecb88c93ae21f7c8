"""The §2.1 five-story structure: Table 2.1 from the consistent Eq. 2.16 set."""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from shakerdesign.hybrid.thesis import (
    EQ_2_16,
    STIFFNESS_FACTOR,
    TABLE_2_1_EXPERIMENTAL_HZ,
    TABLE_2_1_WHOLE_HZ,
    five_story_model,
)
from shakerdesign.model.building import modal_analysis, read_model

CLI = Path(__file__).resolve().parents[2] / "cli"


def _experimental_hz(model):
    # floors 4-5 on a fixed base: the experimental substructure of Eq. 2.3
    lam = sla.eigh(model.K[3:, 3:], model.M[3:, 3:], eigvals_only=True)
    return np.sqrt(lam) / (2 * np.pi)


def test_consistent_set_meets_table_2_1_within_2_percent():
    m = five_story_model()
    whole = modal_analysis(m).natural_freq_hz
    exp = _experimental_hz(m)
    assert np.max(np.abs(whole / TABLE_2_1_WHOLE_HZ - 1)) < 0.02
    assert np.max(np.abs(exp / TABLE_2_1_EXPERIMENTAL_HZ - 1)) < 0.02


def test_printed_eq_2_16_does_not_give_table_2_1():
    printed = five_story_model(factor=1.0)
    exp = _experimental_hz(printed)
    # 0.32 and 1.14 Hz: off by a factor sqrt(58) from 2.5 and 8.6 Hz
    assert exp == pytest.approx([0.3227, 1.1408], rel=1e-3)
    assert STIFFNESS_FACTOR == 58.0
    assert printed.M[3, 3] == EQ_2_16["m4_kg"] and printed.M[4, 4] == EQ_2_16["m5_kg"]


def test_shipped_matrices_are_the_model():
    m = five_story_model()
    files = read_model(str(CLI / "hybrid-5story" / "M.txt"), str(CLI / "hybrid-5story" /
                       "K.txt"), str(CLI / "hybrid-5story" / "C.txt"), mass_unit="kg",
                       stiffness_unit="N/m", damping_unit="N*s/m")
    for a, b in ((files.M, m.M), (files.K, m.K), (files.C, m.C)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-12)
