"""The ``shakerdesign`` command line: a thin shell over the library (parse, call, print, exit).

Every command group lives in a module exposing ``register(subparsers)``, which adds its parsers
and sets ``func`` to a handler ``handler(args) -> int``. Handlers raise :class:`InputError` for
bad input; :func:`main` prints its one-line message and exits 2, never a traceback. Modules are
imported only to build the parser; heavy libraries (cvxpy, matplotlib, h5py) only inside the
handlers that use them, so ``shakerdesign --version`` starts at once.
"""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys

from shakerdesign import __version__
from shakerdesign.core.errors import InputError, SolverError

# Modules that add subcommands, in the order of ``shakerdesign --help``.
SUBCOMMAND_MODULES = [
    "shakerdesign.cli.core",
    "shakerdesign.cli.benchmark76",
    "shakerdesign.cli.frontier",
    "shakerdesign.cli.identify",
    "shakerdesign.cli.actuator",
    "shakerdesign.cli.files",
    "shakerdesign.cli.study",
    "shakerdesign.cli.device",
    "shakerdesign.cli.loop",
    "shakerdesign.cli.hybrid",
]


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (exit 2), like every other bad input."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="shakerdesign",
        description="Design the command one exciter (LMS, ATMD, HMD) plays so that a building "
        "responds as if wind or an earthquake acted on it.",
    )
    parser.add_argument("--version", action="version", version=f"shakerdesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


#: library parameters whose flag is not the parameter's name with dashes
PARAM_FLAGS = {"max_force_N": "--max-force", "max_stroke_m": "--max-stroke",
               "max_accel_m_s2": "--max-accel", "max_velocity_m_s": "--max-velocity",
               "out_dir": "--out"}


def flag_message(parser: argparse.ArgumentParser, command: str, message: str) -> str:
    """``message`` with every library parameter it names in backticks (`` `iterations` ``)
    spelled as the command's flag (``--iterations``) where the command has one (a backticked
    name the command has no flag for, such as a job key, stays as it is): the library names its
    parameters, the command line its flags."""
    sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    command_parser = sub.choices.get(command) if sub is not None else None
    flags = {a.dest: max(a.option_strings, key=len)
             for a in getattr(command_parser, "_actions", []) if a.option_strings}

    def flag(m: re.Match) -> str:
        name = m.group(1)
        if name in flags:
            return flags[name]
        wanted = PARAM_FLAGS.get(name)
        return wanted if wanted is not None and wanted in flags.values() else m.group(0)

    return re.sub(r"`(\w+)`", flag, message)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv in (["--version"], ["-V"]):  # answer before importing any command module
        print(f"shakerdesign {__version__}")
        return 0
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its usage line; bad usage is bad input
        return 0 if exc.code in (0, None) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from shakerdesign.export.atomic import install_sigterm_handler

    previous = install_sigterm_handler()  # a killed run cleans up like an interrupted one
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"shakerdesign {args.command}: error: {flag_message(parser, args.command, str(exc))}",
              file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"shakerdesign {args.command}: solver error: {exc}", file=sys.stderr)
        return 3
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"shakerdesign {args.command}: interrupted; nothing written", file=sys.stderr)
        return 130
    except MemoryError:
        print(f"shakerdesign {args.command}: error: out of memory; reduce the model or the "
              "record length", file=sys.stderr)
        return 2
    except OSError as exc:  # a read-only folder, a full disk: the file and the reason
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"shakerdesign {args.command}: error: {where}{exc.strerror or exc}",
              file=sys.stderr)
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
