"""The §2.1 five-story structure: Eq. 2.16 as printed, and the consistent set the tool uses.

Eq. 2.16 prints m4 = 2.04 kg, m5 = 5.10 kg, k4 = 45.3 N/m, k5 = 48.5 N/m, c4 = 0.023 N·s/m,
c5 = 0.015 N·s/m and says they "correspond to the first and second natural frequencies of 2.5
and 8.6 Hz" (Table 2.1); the numerical stories take the first experimental story's values.
As printed they give 0.32 and 1.14 Hz for the experimental part and 0.17–1.42 Hz for the whole
structure: the printed stiffnesses are not the identified ones. The masses were weighed
(§2.1.2), so they are kept; one factor on every stiffness, the same on every damping
coefficient (the identified c/k ratios kept), is fitted to the seven frequencies of Table 2.1
in least squares on log f: :data:`STIFFNESS_FACTOR` = 58 (57.94 before rounding). With it the
experimental part has 2.457 and 8.688 Hz and the whole structure 1.304, 4.191, 7.079, 9.421,
10.91 Hz, every one within 1.8 % of Table 2.1.
"""

from __future__ import annotations

import numpy as np

from shakerdesign.model.building import BuildingModel, shear_building

#: Eq. 2.16 as printed (kg, N/m, N*s/m), the experimental part's first and second stories
EQ_2_16 = {"m4_kg": 2.04, "m5_kg": 5.10, "k4_N_m": 45.3, "k5_N_m": 48.5, "c4_Ns_m": 0.023,
           "c5_Ns_m": 0.015}
#: Table 2.1: the experimental part's two frequencies and the whole structure's five, Hz
TABLE_2_1_EXPERIMENTAL_HZ = (2.5, 8.6)
TABLE_2_1_WHOLE_HZ = (1.3, 4.2, 7.1, 9.4, 10.8)
#: the factor on Eq. 2.16's stiffnesses and dampings that gives Table 2.1 (see the module doc)
STIFFNESS_FACTOR = 58.0


def five_story_model(factor: float = STIFFNESS_FACTOR) -> BuildingModel:
    """The whole structure of §2.1: floors 1–3 numerical with the first experimental story's
    properties (Eq. 2.17's statement), floors 4–5 the experimental frame; SI.

    Examples
    --------
    >>> from shakerdesign.model.building import modal_analysis
    >>> [round(float(f), 2) for f in modal_analysis(five_story_model()).natural_freq_hz]
    [1.3, 4.19, 7.08, 9.42, 10.91]
    """
    e = EQ_2_16
    m = [e["m4_kg"]] * 4 + [e["m5_kg"]]
    k = np.array([e["k4_N_m"]] * 4 + [e["k5_N_m"]]) * factor
    c = np.array([e["c4_Ns_m"]] * 4 + [e["c5_Ns_m"]]) * factor
    model = shear_building(m, k)
    model = model.with_damping(shear_building(m, c).K)
    model.name = f"§2.1 five-story structure (Eq. 2.16, k and c x {factor:g})"
    return model
