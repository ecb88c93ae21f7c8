"""The device test's only contact with the design pipeline (jobs and ``run_design``), in one
place so that it can be rewired to the library front door in one edit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shakerdesign.loads.groundmotion import GroundMotion
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.exciters import HMD

# The pseudo-test design of the shipped job cli/tower5-elcentro-hmd.toml.
DESIGN = {"band_limit_hz": (0.15, 8.0), "bands": "none", "envelope_s": (2.0, 5.0)}


@dataclass
class PseudoCommand:
    """An HMD acceleration command (m/s²) designed on the bare building for one record."""

    target: str
    command: np.ndarray
    fs: float
    preroll_s: float
    stroke_peak_m: float
    accel_peak_m_s2: float

    def scaled(self, factor: float) -> PseudoCommand:
        return PseudoCommand(self.target, self.command * factor, self.fs, self.preroll_s,
                             self.stroke_peak_m * factor, self.accel_peak_m_s2 * factor)


def design_pseudo_command(model: BuildingModel, exciter: HMD, record: GroundMotion,
                          targets, weights=None) -> PseudoCommand:
    """The command for ``exciter`` that reproduces ``targets`` (one output, or several in the
    weighted least-squares sense with ``weights``) of the bare ``model`` under ``record``
    (inverse transfer function, Eqs. 3.21–3.22, band-limited, enveloped)."""
    from shakerdesign.pipeline.run import run_design

    targets = [targets] if isinstance(targets, str) else list(targets)
    run = run_design(model, exciter, record, targets, weights=weights, bands=DESIGN["bands"],
                     band_limit_hz=DESIGN["band_limit_hz"], envelope_s=DESIGN["envelope_s"])
    act = run.actuator_summary()
    return PseudoCommand("+".join(targets), run.design.command.copy(), run.design.fs,
                         run.design.preroll_s, act["stroke_peak_m"],
                         act["device_acceleration_peak_m_s2"])


def read_job(path):
    """(model, exciter, load) of a design job file (TOML)."""
    from shakerdesign.jobs.job import load_job

    job = load_job(path)
    return job.model, job.exciter, job.load
