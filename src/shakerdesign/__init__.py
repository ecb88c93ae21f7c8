"""shakerdesign: design the command one exciter (or several) plays so a building responds as if
wind or an earthquake acted on it (Park, thesis ch. 3).

The public names, by step of the pipeline (``import shakerdesign as sd``)::

    model        sd.BuildingModel, sd.read_model, sd.shear_building, sd.modal_analysis,
                 sd.rayleigh_damping, sd.modal_damping, sd.tower5_model, sd.load_benchmark76,
                 sd.benchmark76_case, sd.benchmark76_job (the 76-story benchmark as a job)
    exciters     sd.Exciter, sd.LMS, sd.ATMD, sd.HMD, sd.building_plant
    loads        sd.Load, sd.GroundMotion, sd.WindLoad, sd.read_record, sd.read_at2,
                 sd.kanai_tajimi, sd.scale_to_pga, sd.synthetic_across_wind, sd.read_wind,
                 sd.calibrate_wind
    design       sd.design, sd.DesignResult, sd.run_design, sd.within_rig, sd.frontier,
                 sd.BandLimit, sd.propose_bands, sd.Progress,
                 sd.design_mimo (several exciters, one drive),
                 sd.refine_exciters_to_limits, sd.ExciterLimitProblem (within every rig)
    verify       sd.verify_file, sd.FloorErrors, sd.error_metrics
    jobs & rigs  sd.load_job, sd.job_from_dict, sd.Job, sd.demo_job, sd.RigProfile,
                 sd.load_rig, sd.hmd_rig (the tower HMD's)
    files        sd.CommandSignal, sd.read_command, sd.write_command, sd.check_command,
                 sd.evaluate_limits
    identify     sd.read_test_data, sd.read_tower5_whitenoise, sd.estimate_frf,
                 sd.identify_modes, sd.identify_test, sd.IdentifyOptions,
                 sd.save_identification, sd.mac,
                 sd.read_modes_file, sd.checked_update, sd.default_modes,
                 sd.select_modes_subset, sd.baruch_update, sd.update_model,
                 sd.identify_simulated_test, sd.known_modes, sd.plot_identification,
                 sd.plot_fit, sd.plot_mode_shapes, sd.plot_stabilisation, sd.plot_update,
                 sd.load_actuator, sd.fit_actuator, sd.ActuatorFitOptions
    closed loop  sd.load_building, sd.play, sd.iterate_files, sd.IterateOptions,
                 sd.run_campaign; several exciters: sd.play_multi, sd.MultiPlayOptions,
                 sd.estimate_h1_mimo, sd.run_multi_campaign, sd.MultiCampaignOptions
    devices      sd.load_device, sd.check_calibration, sd.DeviceSimulator, sd.make_controller
    hybrid tests sd.load_hybrid_job, sd.run_hybrid (the rest: shakerdesign.hybrid)
    studies      sd.run_robustness (a job), sd.robustness_study (a designed command),
                 sd.RobustnessOptions, sd.modal_uncertainty, sd.run_sweep, sd.SweepOptions,
                 sd.grid_from_dict, sd.load_grid, sd.read_sweep_table
    errors       sd.InputError, sd.SolverError, sd.RigLimitError
    data         sd.data_file (the shared data path), sd.G0 (standard gravity, m/s^2)

Where they live: the folders are the layers, each importing only the ones above it in this
list (ARCHITECTURE.md)::

    core/        infrastructure: errors, units, Progress, RigProfile (the rig's limits), readers
    model/ loads/ drive/ verify/
                 kernels: the building, exciters and plants; wind and ground motion; the
                 inverse-TF command, band-stop, envelope and QP refinement; the error metrics
                 and the frequency-domain player
    fe_update/   measurement: FRFs, modal identification, updating
    export/ jobs/
                 files: command files and their rig checks, run folders; the job schema
    pipeline/ loop/ study/ device/ hybrid/ benchmark76/
                 orchestration: sd.design and its result, the closed loop, studies, dampers,
                 hybrid tests, the 76-story case
    present/     presentation: figures, the figure pool, the report
    cli/         the command line, thin over all of the above

Names are imported on first use (PEP 562), so ``import shakerdesign`` and the CLI start at once.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.3.0"

# public name -> module that defines it (the one catalogue; everything else is private)
_CATALOGUE = {
    # model
    "BuildingModel": "model.building", "read_model": "model.building",
    "shear_building": "model.building",
    "modal_analysis": "model.building", "rayleigh_damping": "model.building",
    "modal_damping": "model.building",
    "tower5_model": "model.tower5", "hmd_rig": "model.tower5",
    "load_benchmark76": "benchmark76.model", "benchmark76_case": "benchmark76.case",
    "benchmark76_job": "benchmark76.case", "data_file": "core.data_path", "G0": "core.units",
    # exciters
    "Exciter": "model.exciters", "LMS": "model.exciters", "ATMD": "model.exciters",
    "HMD": "model.exciters",
    "building_plant": "model.plant",
    # loads
    "Load": "loads", "as_load": "loads", "GroundMotion": "loads.groundmotion",
    "read_record": "loads.groundmotion",
    "read_at2": "loads.groundmotion", "kanai_tajimi": "loads.groundmotion",
    "scale_to_pga": "loads.groundmotion", "WindLoad": "loads.wind",
    "synthetic_across_wind": "loads.wind", "read_wind": "loads.wind_record",
    "calibrate_wind": "loads.wind",
    # design
    "design": "pipeline.run", "DesignResult": "pipeline.result", "run_design": "pipeline.run",
    "within_rig": "pipeline.policy", "frontier": "pipeline.frontier",
    "FrontierResult": "pipeline.frontier",
    "Progress": "core.progress", "BandLimit": "drive.filters", "propose_bands": "drive.inverse",
    "design_mimo": "drive.mimo", "refine_exciters_to_limits": "drive.refine.multi",
    "ExciterLimitProblem": "drive.refine.multi",
    # verify
    "verify_file": "pipeline.verification", "FloorErrors": "verify.metrics",
    "error_metrics": "verify.metrics",
    # jobs and rigs
    "load_job": "jobs.job", "job_from_dict": "jobs.job", "Job": "jobs.job", "demo_job": "jobs.job",
    "RigProfile": "core.limits", "load_rig": "export.rig",
    # command files
    "CommandSignal": "export.signal", "read_command": "export.formats",
    "write_command": "export.formats", "check_command": "export.rig",
    "evaluate_limits": "export.rig",
    # identification and updating
    "read_test_data": "fe_update.testdata",
    "read_tower5_whitenoise": "fe_update.testdata", "update_model": "fe_update.baruch",
    "estimate_frf": "fe_update.frf",
    "identify_modes": "fe_update.identify", "baruch_update": "fe_update.baruch",
    "load_actuator": "model.actuator", "fit_actuator": "model.actuator",
    "identify_test": "fe_update.identify", "save_identification": "fe_update.identify",
    "IdentifyOptions": "fe_update.identify", "ActuatorFitOptions": "model.actuator",
    "read_modes_file": "fe_update.modes_file", "mac": "fe_update.shapes",
    "checked_update": "fe_update.update", "default_modes": "fe_update.update",
    "select_modes_subset": "fe_update.update",
    "identify_simulated_test": "fe_update.simulated_test",
    "known_modes": "fe_update.simulated_test", "plot_identification": "fe_update.figures",
    "plot_fit": "fe_update.figures", "plot_mode_shapes": "fe_update.figures",
    "plot_stabilisation": "fe_update.figures", "plot_update": "fe_update.figures",
    # the closed loop: virtual test, iteration, campaign
    "load_building": "loop.building", "play": "loop.play", "run_campaign": "loop.campaign",
    "iterate_files": "loop.iterate_run", "IterateOptions": "loop.iterate_run",
    "play_multi": "loop.multi_play", "MultiPlayOptions": "loop.multi_play",
    "estimate_h1_mimo": "loop.multi_iterate", "run_multi_campaign": "loop.multi_campaign",
    "MultiCampaignOptions": "loop.multi_campaign",
    # the device under test: MR dampers
    "load_device": "device.mrdamper", "check_calibration": "device.mrdamper",
    "DeviceSimulator": "device.nonlinear", "make_controller": "device.controllers",
    "load_hybrid_job": "hybrid.spec", "run_hybrid": "hybrid.run",
    # studies: uncertainty and sweeps
    "run_robustness": "study.robustness", "robustness_study": "study.robustness",
    "RobustnessOptions": "study.robustness",
    "modal_uncertainty": "model.uncertainty", "run_sweep": "study.sweep",
    "SweepOptions": "study.sweep",
    "grid_from_dict": "study.sweep", "load_grid": "study.sweep",
    "read_sweep_table": "study.sweep",
    # errors
    "InputError": "core.errors", "SolverError": "core.errors", "RigLimitError": "core.limits",
}

__all__ = sorted(_CATALOGUE)


def __getattr__(name: str) -> Any:
    module = _CATALOGUE.get(name)
    if module is None:
        raise AttributeError(f"module 'shakerdesign' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
