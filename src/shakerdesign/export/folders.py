"""Run folders: refuse one that holds something else, and swap a complete run in."""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import time
from pathlib import Path

from shakerdesign.core.errors import InputError
from shakerdesign.export.atomic import _pid_alive


def check_out_dir(out: Path, force: bool, marker: str = "summary.json") -> None:
    """Refuse an output folder that is a file, holds another run without ``force``, or holds
    files that are not a run's (they would be lost in the swap); ``marker`` names a run."""
    if out.exists() and not out.is_dir():
        raise InputError(f"`out` {out}: exists and is not a folder")
    if not out.is_dir():
        return
    entries = [p for p in out.iterdir() if not p.name.startswith(".")]
    if not entries:
        return
    if not (out / marker).exists():
        raise InputError(f"`out` {out}: holds other files ({entries[0].name}, ...); give a new "
                         "or empty folder")
    if not force:
        raise InputError(f"`out` {out}: already holds a run ({marker}); pass `force` to "
                         "replace it")


def check_new_run(out: Path, force: bool, marker: str = "summary.json") -> None:
    """:func:`check_out_dir`, and refuse an output folder whose parent does not exist: the
    checks a run makes before any work."""
    out = Path(out)
    if not out.parent.is_dir():
        raise InputError(f"`out` {out}: folder {out.parent} does not exist")
    check_out_dir(out, force, marker)


def staging_folder(out: Path, force: bool, marker: str = "summary.json") -> Path:
    """A fresh, empty folder beside ``out`` after :func:`check_new_run`, for a run to be
    written into and then published whole with :func:`swap_in` (a failure leaves ``out`` as
    it was); what a killed earlier run left beside ``out`` is removed first."""
    out = Path(out)
    check_new_run(out, force, marker)
    remove_stale(out)
    return Path(tempfile.mkdtemp(prefix=f".{out.name}.{os.getpid()}-", suffix=".partial",
                                 dir=out.parent))


def remove_stale(out: Path) -> None:
    """Remove what a killed earlier run into ``out`` left beside it (our own naming only); the
    staging folder of a run still going (its process id alive) is left to it."""
    for pattern in (f".{out.name}.*.partial", f".{out.name}.*.old"):
        for stale in out.parent.glob(pattern):
            pid = stale.name[len(out.name) + 2 :].split("-", 1)[0]
            if stale.suffix == ".partial" and pid.isdigit() and _pid_alive(int(pid)):
                continue
            shutil.rmtree(stale, ignore_errors=True)


def folder_mode() -> int:
    """The permissions ``mkdir`` gives a new folder under this process's umask (0o755 under
    the usual 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


def swap_in(tmp: Path, out: Path) -> None:
    """Replace ``out`` by the complete folder ``tmp`` (the previous run, if any, goes).

    ``tmp`` gets the mode of a folder made with ``mkdir`` first: a staging folder from
    ``tempfile.mkdtemp`` is 0o700, and a run folder is read by others (a rig's PC, a
    colleague) like any other folder the commands create.
    """
    tmp.chmod(folder_mode())
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.{time.time_ns()}.old")
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
