"""The ``shakerdesign`` command line: a thin shell over the library (parse, call, print, exit).

Every subcommand lives in a module exposing ``register(subparsers)``, which adds its parser and
sets ``func`` to a handler ``handler(args) -> int``. Handlers raise :class:`InputError` for bad
input; :func:`main` prints its one-line message and exits 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .errors import InputError, SolverError

# Modules that add subcommands, in the order of ``shakerdesign --help``.
SUBCOMMAND_MODULES = [
    "shakerdesign._cli_core",
    "shakerdesign.benchmark76.cli",
    "shakerdesign.fe_update.cli",
    "shakerdesign._cli_actuator",
    "shakerdesign.export.cli",
    "shakerdesign.loop.cli",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shakerdesign",
        description="Design the command one exciter (LMS, ATMD, HMD) plays so that a building "
        "responds as if wind or an earthquake acted on it.",
    )
    parser.add_argument("--version", action="version", version=f"shakerdesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser




def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its usage line; bad usage is bad input
        return 0 if exc.code in (0, None) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"shakerdesign {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"shakerdesign {args.command}: solver error: {exc}", file=sys.stderr)
        return 3
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"shakerdesign {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
