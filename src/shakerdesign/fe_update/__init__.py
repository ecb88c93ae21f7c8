"""FE model updating from a forced-vibration (white-noise) test (thesis §3.2.4).

The pipeline: :mod:`.testdata` / :mod:`.uff` (read and scale the record or FRFs) ->
:mod:`.frf` (H1/H2/coherence, the Welch segments, the channel check) -> :mod:`.identify` (the
method dispatcher and a test file end to end): either the LSCF estimator of :mod:`.lscf` with
the stabilisation diagram and pole selection of :mod:`.stabilisation`, or peak picking with
band fits (:mod:`.peaks`); the bootstrap COV (:mod:`.bootstrap`); shapes from residues,
Eqs. 3.17-3.18, and MAC (:mod:`.shapes`); the results (:mod:`.estimates`) -> :mod:`.update`
(checked Baruch & Bar-Itzhack stiffness update, Eqs. 3.12-3.16, in :mod:`.baruch`).
:mod:`.simulated_test` makes tests with known answers; :mod:`.rational` is the one
rational-fraction fit (Levy / Sanathanan-Koerner), shared with
:mod:`shakerdesign.model.transfer_function`.
"""

import importlib
from typing import Any

# name -> submodule; imported on first use, so the CLI can read PRESETS without scipy.signal
_NAMES = {
    "FRFEstimate": "frf", "estimate_frf": "frf", "segment_spectra": "frf",
    "identify_modes": "identify", "ModalIdentification": "estimates",
    "ModeEstimate": "estimates", "mac": "shapes", "IdentifyRun": "identify",
    "IdentifyOptions": "identify", "identify_test": "identify", "WelchWindow": "frf",
    "LSCFSettings": "stabilisation", "PeakPicking": "peaks", "WhiteNoiseTest": "simulated_test",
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
