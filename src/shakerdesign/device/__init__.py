"""The device under test: MR dampers with semi-active control in the building (thesis §3.3).

:mod:`.mrdamper` (the damper model, its calibration and loops), :mod:`.controllers` (passive,
CO, LYAP, MEDA, SNC), :mod:`.nonlinear` (the nonlinear building + dampers + controller),
:mod:`.fidelity` (the true earthquake against the pseudo-test, the fidelity of the verdict) and
:mod:`.testrun` (one device test, what ``shakerdesign device-test`` runs).

The names below are imported on first use, so that the command line's start-up (which imports
:mod:`.cli`) does not pay for scipy and the models.
"""

from importlib import import_module

_EXPORTS = {
    "MRDamper": "mrdamper", "MRDamperParams": "mrdamper", "calibrate": "mrdamper",
    "harmonic_loop": "mrdamper", "load_device": "mrdamper", "loops_figure": "mrdamper",
    "DeviceResponse": "nonlinear", "DeviceSimulator": "nonlinear", "Sensors": "nonlinear",
    "dampered_plant": "nonlinear", "indices": "nonlinear",
    "make_controller": "controllers", "controller_settings": "controllers",
    "run_study": "fidelity", "thesis_records": "fidelity", "FidelityOptions": "fidelity",
    "PseudoTestDesign": "fidelity",
    "choose_controller": "testrun", "run_device_test": "testrun",
    "DeviceExcitation": "testrun",
}

__all__ = list(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
