"""FE model updating from a forced-vibration (white-noise) test (thesis §3.2.4).

The pipeline: :mod:`.testdata` / :mod:`.uff` (read and scale the record or FRFs) ->
:mod:`.frf` (H1/H2/coherence) -> :mod:`.modal_id` (identification: the LSCF stabilisation
diagram of :mod:`.lscf` and :mod:`.polymax`, or peak picking with band fits; shapes from
residues, Eqs. 3.17-3.18; MAC) -> :mod:`.update` (checked Baruch & Bar-Itzhack stiffness update,
Eqs. 3.12-3.16, in :mod:`.baruch`). :mod:`.identify` runs a test file end to end;
:mod:`.simulate` makes tests with known answers; :mod:`.rational` is the Levy /
Sanathanan-Koerner engine shared with :mod:`shakerdesign.actuator`.
"""

from .frf import FRFEstimate, estimate_frf
from .identify import IdentifyRun, identify_test, load_test, save_identification
from .modal_id import ModalIdentification, ModeEstimate, identify_modes, mac, segment_spectra
from .modes_file import read_modes_file
from .testdata import PRESETS, TestRecord, read_test_data, read_tower5_whitenoise
from .update import CheckedUpdate, checked_update, default_modes

__all__ = [
    "FRFEstimate",
    "estimate_frf",
    "segment_spectra",
    "identify_modes",
    "ModalIdentification",
    "ModeEstimate",
    "mac",
    "IdentifyRun",
    "identify_test",
    "load_test",
    "save_identification",
    "read_modes_file",
    "CheckedUpdate",
    "checked_update",
    "default_modes",
    "PRESETS",
    "TestRecord",
    "read_test_data",
    "read_tower5_whitenoise",
]
