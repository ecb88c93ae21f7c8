"""FE model updating from a forced-vibration (white-noise) test (thesis §3.2.4).

The pipeline: :mod:`.testdata` / :mod:`.uff` (read and scale the record or FRFs) ->
:mod:`.frf` (H1/H2/coherence) -> :mod:`.modal_id` (identification: the LSCF stabilisation
diagram of :mod:`.lscf` and :mod:`.polymax`, or peak picking with band fits; shapes from
residues, Eqs. 3.17-3.18; MAC) -> :mod:`.update` (checked Baruch & Bar-Itzhack stiffness update,
Eqs. 3.12-3.16, in :mod:`.baruch`). :mod:`.identify` runs a test file end to end;
:mod:`.simulate` makes tests with known answers; :mod:`.rational` is the Levy /
Sanathanan-Koerner engine shared with :mod:`shakerdesign.model.actuator`.
"""

import importlib
from typing import Any

# name -> submodule; imported on first use, so the CLI can read PRESETS without scipy.signal
_NAMES = {
    "FRFEstimate": "frf", "estimate_frf": "frf", "segment_spectra": "modal_id",
    "identify_modes": "modal_id", "ModalIdentification": "modal_id", "ModeEstimate": "modal_id",
    "mac": "modal_id", "IdentifyRun": "identify", "identify_test": "identify",
    "load_test": "identify", "save_identification": "identify",
    "read_modes_file": "modes_file", "CheckedUpdate": "update", "checked_update": "update",
    "default_modes": "update", "PRESETS": "testdata", "TestRecord": "testdata",
    "read_test_data": "testdata", "read_tower5_whitenoise": "testdata",
}
__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
