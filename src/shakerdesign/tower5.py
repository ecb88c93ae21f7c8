"""The five-story test tower of the thesis (§3.2), the embedded default of ``shakerdesign demo``.

M5, C5, K5 of Eqs. 3.26–3.28 live in the repository's ``data/tower5/`` (transcribed, with the
K[0,1] sign typo fixed: see its SOURCE.md). The HMD of 1.5 t sits on the 5th floor (§3.2.5).
"""

from __future__ import annotations

from pathlib import Path

from .model import BuildingModel, read_model

DATA_DIR = Path(__file__).resolve().parents[2] / "data" / "tower5"
HMD_MASS_KG = 1500.0
HMD_FLOOR = 5
FS_HZ = 100.0


def tower5_model() -> BuildingModel:
    """The updated tower model (kg, N/m, N*s/m inside) from Eqs. 3.26–3.28."""
    model = read_model(str(DATA_DIR / "M5.txt"), str(DATA_DIR / "K5.txt"),
                       str(DATA_DIR / "C5.txt"), mass_unit="kg", stiffness_unit="kN/m",
                       damping_unit="kN*s/m", name="tower5 (thesis Eqs. 3.26-3.28)")
    return model
