"""``shakerdesign device-test``: a control device under the earthquake or a pseudo-test command
(a thin shell over :func:`shakerdesign.device.testrun.run_device_test` for the MR dampers and
:func:`shakerdesign.device.testrun_devices.run_file_device_test` for the TLD, TLCD, TLMD and
the simple Bouc-Wen damper)."""

from __future__ import annotations

import math
from pathlib import Path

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


def _file_device_test(args, device_file) -> int:
    """A TLD, TLCD, TLMD or simple Bouc-Wen damper file (device/files.py's kinds)."""
    from shakerdesign.core.progress import Progress
    from shakerdesign.device.testrun import DeviceExcitation
    from shakerdesign.device.testrun_devices import (
        DEVICE_NAMES,
        check_controller,
        choose_device_controller,
        run_file_device_test,
    )
    from shakerdesign.export.folders import check_out_dir
    from shakerdesign.jobs.job import load_job

    kind = device_file.kind
    for flag in ("accel_noise", "disp_noise", "force_noise", "driver_lag"):
        if getattr(args, flag) is not None:
            raise InputError(f"--{flag.replace('_', '-')}: the {DEVICE_NAMES[kind]}'s test "
                             "has no sensor model (the modified Bouc-Wen damper's has)")
    choice = choose_device_controller(kind, args.controller, device_file.table)
    check_out_dir(Path(args.out), args.force)  # refused before the work, not after
    job = load_job(args.job)
    model, exciter, load = job.model, job.exciter, job.load
    floor = None
    if args.floor is not None:
        floor = model.dofs[model.index(args.floor)]
    data, t0, played_by, info = _excitation(args, exciter, load)
    check_controller(choice, model, played_by, floor)
    label = choice.label if choice is not None else "passive"
    progress = Progress()
    progress.say(f"shakerdesign device-test: {DEVICE_NAMES[kind]}, {label}, under "
                 f"{info['excitation']}")
    result = run_file_device_test(device_file, model, args.controller,
                                  DeviceExcitation(data, load.fs, exciter=played_by, t0=t0),
                                  floor=floor, progress=progress)
    result.info.update({**info, "job": args.job})
    written = result.save(args.out, force=args.force)
    row = result.floors.index(result.floor)
    for r in result.runs:
        j = r.indices(row)
        pre = f"{r.label}: " if r.label else ""
        state = ", ".join(f"peak {name.replace('_', ' ')} {np.max(np.abs(v)) * 1e3:.4g} mm"
                          for name, (_, v) in r.state.items())
        print(f"  {pre}J_disp {j['J_disp']:.4f} (peak {result.floor}:displacement "
              f"{np.max(np.abs(r.displacement[row])) * 1e3:.4g} mm), J_acc {j['J_acc']:.4f} "
              f"(peak acceleration {np.max(np.abs(r.acceleration)):.4g} m/s^2), peak device "
              f"force {np.max(np.abs(r.force_N)):.4g} N, {state}")
    for flag_line in result.flags:
        print(f"  beyond validity: {flag_line}")
    print(f"  wrote {', '.join(p.name for p in written)} in {args.out}")
    return 0


def _device_test(args) -> int:
    from shakerdesign.core.data_path import expand
    from shakerdesign.core.progress import Progress
    from shakerdesign.device.files import load_any_device
    from shakerdesign.device.nonlinear import Sensors
    from shakerdesign.device.testrun import DeviceExcitation, choose_controller, run_device_test
    from shakerdesign.jobs.job import load_job

    device_file = load_any_device(expand(args.device))
    if device_file.kind != "mr-damper":
        return _file_device_test(args, device_file)
    device = device_file.device
    if args.controller is None:
        raise InputError("--controller: the modified Bouc-Wen MR damper needs one: "
                         "passive:CURRENT, co, lyap, meda, snc or a controller file")
    choice = choose_controller(args.controller, device)
    job = load_job(args.job)
    model, exciter, load = job.model, job.exciter, job.load
    if args.floor is not None:
        device.installation.floor = args.floor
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
        "device-test", help="a control device (MR dampers, TLD, TLCD, TLMD) under the "
        "earthquake or a pseudo-test command",
        description="Simulate the job's building with the device file's device (the MR "
        "dampers of a [damper] file with one controller; a [tld], [tlcd] or [tlmd] liquid "
        "damper, passive; or the [bouc-wen] damper with a ch. 4 controller), under the job's "
        "ground motion (--excitation ground) or a command file played through the job's "
        "exciter (the pseudo-test), and the same building without the device under the same "
        "excitation. Writes summary.json (the indices J_disp, J_acc, the peaks, the device's "
        "state and any response beyond the device model's validity), response.csv and "
        "device_test.png into --out.")
    p.add_argument("job", metavar="JOB", help="design job (TOML): the building, the exciter "
                   "and the ground motion, e.g. cli/tower5-elcentro-hmd.toml")
    p.add_argument("--device", required=True, metavar="DEVICE.toml",
                   help="device file, e.g. cli/mr-damper-1t.toml (MR dampers and their "
                   "installation), cli/tld-3story.toml, cli/tlcd-1story.toml, cli/tlmd.toml, "
                   "cli/mr-bouc-wen.toml")
    p.add_argument("--controller", metavar="SPEC",
                   help="MR dampers: passive:CURRENT (current in A, e.g. passive:1.0), co, "
                   "lyap, meda, snc, or a controller TOML file (type = \"co\" ... and "
                   "settings tables); Bouc-Wen damper: passive:CURRENT, co, co:thesis, "
                   "mhf:GAIN (default: the file's current_A); liquid dampers: none (the "
                   "default)")
    p.add_argument("--floor", type=int, metavar="N",
                   help="the device's floor (default: the top floor for a liquid damper, 1 "
                   "for the Bouc-Wen damper, [installation].floor of an MR damper file)")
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
