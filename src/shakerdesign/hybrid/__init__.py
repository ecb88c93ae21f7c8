"""Real-time hybrid tests (thesis ch. 2 and 4) designed, checked and rehearsed offline.

The layers, in the order a test is prepared:

    substructure   table_partition (§2.1, Eqs. 2.3-2.15), drift_partition (ch. 4, Eqs. 4.1-4.7)
    specimen       TableSpecimen, BoucWen (Eqs. 4.10-4.13), LinearDevice, MRDamperDevice
    transfer       TransferSystem, preset_transfer, transfer_from_rational,
                   transfer_from_state_space, identify_transfer
    compensation   itrf_compensator (Eqs. 2.35, 4.8), feedforward_compensator
    design         HybridOptions, design_hybrid (controller + stability), rehearse_design
    stability      analyse_loop (poles, delay margin, gain margin)
    export         write_controller (.mat, HDF5, JSON, C step())
    jobs           load_hybrid_job, run_hybrid, delay_sweep
    thesis         five_story_model (§2.1 with the consistent Eq. 2.16 set)
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = {
    "table_partition": "substructure", "drift_partition": "substructure",
    "Partition": "substructure", "NumericalSubstructure": "substructure",
    "TableSpecimen": "specimen", "BoucWen": "specimen", "LinearDevice": "specimen",
    "MRDamperDevice": "specimen",
    "EQ_4_13": "specimen",
    "TransferSystem": "transfer", "preset_transfer": "transfer",
    "transfer_from_rational": "transfer", "transfer_from_state_space": "transfer",
    "identify_transfer": "transfer", "EQ_2_35": "transfer", "EQ_4_8": "transfer",
    "itrf_compensator": "compensation", "feedforward_compensator": "compensation",
    "compensated_response": "compensation", "Compensator": "compensation",
    "HybridOptions": "design", "HybridDesign": "design", "HybridResult": "design",
    "design_hybrid": "design", "rehearse_design": "design",
    "analyse_loop": "stability", "StabilityReport": "stability",
    "Sensors": "rehearsal",
    "write_controller": "export", "controller_c_code": "export",
    "controller_to_dict": "export",
    "load_hybrid_job": "spec", "hybrid_job_from_dict": "spec",
    "run_hybrid": "run", "delay_sweep": "run", "sweep_onset": "run", "design_job": "run",
    "HybridRun": "run",
    "five_story_model": "thesis", "TABLE_2_1_WHOLE_HZ": "thesis",
    "TABLE_2_1_EXPERIMENTAL_HZ": "thesis", "STIFFNESS_FACTOR": "thesis",
}
__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    if name in _NAMES:
        return getattr(importlib.import_module(f"shakerdesign.hybrid.{_NAMES[name]}"), name)
    raise AttributeError(f"module 'shakerdesign.hybrid' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
