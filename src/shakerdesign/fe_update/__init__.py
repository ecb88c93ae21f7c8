"""FE model updating from a forced-vibration (white-noise) test (thesis §3.2.4).

The pipeline: :mod:`.testdata` (read and scale the record) -> :mod:`.frf` (H1/H2/coherence)
-> :mod:`.modal_id` (frequencies, damping, mode shapes from FRF ratios, Eqs. 3.17-3.18; MAC)
-> :mod:`.baruch` (Baruch & Bar-Itzhack's optimal stiffness update, Eqs. 3.12-3.16).
"""

from .frf import FRFEstimate, estimate_frf
from .testdata import PRESETS, TestRecord, read_test_data, read_tower5_whitenoise

__all__ = [
    "FRFEstimate",
    "estimate_frf",
    "PRESETS",
    "TestRecord",
    "read_test_data",
    "read_tower5_whitenoise",
]
