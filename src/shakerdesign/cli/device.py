"""``shakerdesign device-test``: the MR dampers with a controller under the earthquake or a
pseudo-test command (a thin shell over :func:`shakerdesign.device.testrun.run_device_test`)."""

from __future__ import annotations

import math

import numpy as np

from shakerdesign.core.errors import InputError


def _nonneg(flag: str, value):
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise InputError(f"{flag}: expected a number >= 0, got {value:g}")
    return value


def _excitation(args, exciter, load):
    """(samples m/s², t0 s, exciter or None, description) for --excitation."""
    if args.excitation == "ground":
        if load.kind != "ground":
            raise InputError(f"{args.job}: --excitation ground needs a job whose [load] is a "
                             f"ground motion (it is {load.kind!r})")
        tail = int(round(_nonneg("--tail", args.tail) * load.fs))
        data = np.concatenate([load.data[0], np.zeros(tail)])
        return data, 0.0, None, {"excitation": "ground", "record": load.to_dict()}
    from shakerdesign.export.formats import read_command

    signal = read_command(args.excitation)
    where = args.excitation
    if len(signal.channels) != 1:
        raise InputError(f"{where}: {len(signal.channels)} channels; expected one command")
    unit = signal.units[0]
    if unit != exciter.command_unit:
        raise InputError(f"{where}: command unit {unit!r}; the job's {exciter.type} plays "
                         f"{exciter.command_unit!r} (use the design's command file, not the "
                         "voltage one)")
    if abs(signal.fs - load.fs) > 1e-9 * load.fs:
        raise InputError(f"{where}: sampled at {signal.fs:g} Hz but the job's load at "
                         f"{load.fs:g} Hz")
    return (signal.data[0], float(signal.t0), exciter,
            {"excitation": "command", "command_file": str(where),
             "exciter": exciter.to_dict()})


def _device_test(args) -> int:
    from shakerdesign.core.data_path import expand
    from shakerdesign.core.progress import Progress
    from shakerdesign.device.mrdamper import load_device
    from shakerdesign.device.nonlinear import Sensors
    from shakerdesign.device.testrun import DeviceExcitation, choose_controller, run_device_test
    from shakerdesign.jobs.job import load_job

    device = load_device(expand(args.device))
    choice = choose_controller(args.controller, device)
    job = load_job(args.job)
    model, exciter, load = job.model, job.exciter, job.load
    device.installation.floor = model.dofs[model.index(device.installation.floor)]
    data, t0, played_by, info = _excitation(args, exciter, load)
    sensors = dict(choice.settings["sensors"])
    for key, flag in (("accel_noise_m_s2", "accel_noise"), ("disp_noise_m", "disp_noise"),
                      ("force_noise_N", "force_noise"), ("driver_lag_s", "driver_lag")):
        value = _nonneg(f"--{flag.replace('_', '-')}", getattr(args, flag))
        if value is not None:
            sensors[key] = value
    progress = Progress()
    progress.say(f"shakerdesign device-test: {choice.label} under {info['excitation']}")
    result = run_device_test(model, device, choice,
                             DeviceExcitation(data, load.fs, exciter=played_by, t0=t0),
                             sensors=Sensors(**sensors), info={**info, "job": args.job},
                             progress=progress)
    written = result.save(args.out, force=args.force)
    j = result.indices
    c = result.controlled
    fl = result.damper_floor
    print(f"  J_disp {j['J_disp']:.4f} (peak floor-{fl} displacement "
          f"{c.peak(f'displacement:{fl}') * 1e3:.4g} mm), J_acc {j['J_acc']:.4f} (peak "
          f"acceleration {c.peak_acceleration(result.floors):.4g} m/s^2), peak damper force "
          f"{np.max(np.abs(c.force_N)) / 1e3:.4g} kN, mean current {np.mean(c.current_A):.3g} A")
    print(f"  wrote {', '.join(p.name for p in written)} in {args.out}")
    return 0


def register(subparsers) -> None:
    """Add ``device-test`` to the ``shakerdesign`` command line."""
    p = subparsers.add_parser(
        "device-test", help="MR dampers + a semi-active controller under the earthquake or a "
        "pseudo-test command",
        description="Simulate the job's building with the device file's MR dampers and one "
        "controller, under the job's ground motion (--excitation ground) or a command file "
        "played through the job's exciter (the pseudo-test), and the same building without "
        "dampers under the same excitation. Writes summary.json (the indices J_disp, J_acc "
        "and the peaks), response.csv and device_test.png into --out.")
    p.add_argument("job", metavar="JOB", help="design job (TOML): the building, the exciter "
                   "and the ground motion, e.g. cli/tower5-elcentro-hmd.toml")
    p.add_argument("--device", required=True, metavar="DEVICE.toml",
                   help="device file: the damper parameters and installation, e.g. "
                   "cli/mr-damper-1t.toml")
    p.add_argument("--controller", required=True, metavar="SPEC",
                   help="passive:CURRENT (current in A, e.g. passive:1.0), co, lyap, meda, snc, "
                   "or a controller TOML file (type = \"co\" ... and settings tables)")
    p.add_argument("--excitation", required=True, metavar="ground|COMMAND",
                   help="'ground' for the job's ground motion, or a command file (csv, h5, "
                   "mat, txt, drv) in the exciter's unit (m/s^2 for an HMD)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--tail", type=float, default=5.0, metavar="S",
                   help="seconds of rest simulated after a ground record, s (default 5)")
    p.add_argument("--accel-noise", type=float, metavar="M_S2",
                   help="RMS noise on each measured floor acceleration, m/s^2 (default from "
                   "the controller settings, 0)")
    p.add_argument("--disp-noise", type=float, metavar="M",
                   help="RMS noise on the measured damper displacement, m (default 0)")
    p.add_argument("--force-noise", type=float, metavar="N",
                   help="RMS noise on the measured damper force, N (default 0)")
    p.add_argument("--driver-lag", type=float, metavar="S",
                   help="time constant of the current driver's first-order lag, s (default 0)")
    p.add_argument("--force", action="store_true", help="overwrite outputs in DIR")
    p.set_defaults(func=_device_test)
