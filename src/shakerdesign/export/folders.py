"""Run folders: refuse one that holds something else, and swap a complete run in."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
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


@contextmanager
def staged(out, force: bool, marker: str = "summary.json") -> Iterator[Path]:
    """A :func:`staging_folder` beside ``out`` for the block to write its run into: published
    whole with :func:`swap_in` when the block ends without an error, removed either way, so a
    failure leaves ``out`` as it was.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> out = Path(tempfile.mkdtemp()) / "run"
    >>> with staged(out, force=False) as stage:
    ...     _ = (stage / "summary.json").write_text("{}")
    >>> sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    ['summary.json']
    """
    out = Path(out)
    stage = staging_folder(out, force, marker)
    try:
        yield stage
        swap_in(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def in_staging_folder(path) -> bool:
    """Whether ``path`` lies in a run's staging folder (``.NAME.*.partial``): a run still
    being written, or killed before it was published; nothing in it is a result."""
    name = Path(path).resolve().parent.name
    return name.startswith(".") and name.endswith(".partial")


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


#: The run folder's list of what the tool wrote in it: ``force`` replaces those entries only.
MANIFEST = ".shakerdesign-written.json"


def written_entries(folder: Path) -> list[str] | None:
    """The entries :func:`swap_in` wrote in ``folder`` (its manifest), or None without one."""
    try:
        names = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return [n for n in names if isinstance(n, str)] if isinstance(names, list) else None


def foreign_entries(out: Path, new: Path | None = None) -> list[str]:
    """Entries of the run folder ``out`` the tool did not write there: not in its manifest
    (a folder without one: not among the entries of the new run ``new``)."""
    out = Path(out)
    if not out.is_dir():
        return []
    ours = written_entries(out)
    if ours is None:
        ours = [] if new is None else [p.name for p in Path(new).iterdir()]
    return sorted(p.name for p in out.iterdir() if p.name != MANIFEST and p.name not in ours)


def swap_in(tmp: Path, out: Path) -> None:
    """Replace the run in ``out`` by the complete folder ``tmp``; ``tmp`` gets the manifest
    of what it holds.

    Only what the tool wrote in ``out`` goes: a user's notes, an exported drive or measured
    records stay (InputError naming them when the new run writes the same names). Without
    such entries the folder is swapped whole, so a failure leaves ``out`` as it was.
    """
    # a staging folder from tempfile.mkdtemp is 0o700; a run folder is read by others (a rig's
    # PC, a colleague) like any folder the commands create
    tmp.chmod(folder_mode())
    names = sorted(p.name for p in tmp.iterdir() if p.name != MANIFEST)
    (tmp / MANIFEST).write_text(json.dumps(names, indent=1) + "\n", encoding="utf-8")
    keep = foreign_entries(out, tmp)
    clash = [n for n in keep if (tmp / n).exists()]
    if clash:
        raise InputError(f"`out` {out}: {', '.join(clash)} not written by this tool, and the run "
                         "writes the same names; move them away or give a new folder")
    old = out.with_name(f".{out.name}.{time.time_ns()}.old")
    if keep:  # the user's entries never move: the run's are exchanged one by one around them
        old.mkdir()
        for entry in out.iterdir():
            if entry.name not in keep:
                entry.rename(old / entry.name)
        for entry in tmp.iterdir():
            entry.rename(out / entry.name)
        tmp.rmdir()
    else:
        if out.exists():
            out.rename(old)
        tmp.rename(out)
    shutil.rmtree(old, ignore_errors=True)


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
