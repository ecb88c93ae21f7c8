"""The device under test: MR dampers with semi-active control in the building (thesis §3.3).

:mod:`.mrdamper` (the damper model, its calibration and loops), :mod:`.controllers` (passive,
CO, LYAP, MEDA, SNC), :mod:`.simulate` (the nonlinear building + dampers + controller), and
:mod:`.study` (the true earthquake against the pseudo-test, the fidelity of the verdict).
"""

from .mrdamper import MRDamper, MRDamperParams, calibrate, harmonic_loop, load_device
from .simulate import DeviceResponse, DeviceSimulator, Sensors, dampered_plant, indices

__all__ = ["MRDamper", "MRDamperParams", "calibrate", "harmonic_loop", "load_device",
           "DeviceResponse", "DeviceSimulator", "Sensors", "dampered_plant", "indices"]
