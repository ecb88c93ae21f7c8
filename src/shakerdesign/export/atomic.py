"""Atomic writes: a file appears complete or not at all, and no temporary file outlives its run.

A write goes to ``.NAME.PID-HEX.tmp`` in the target's folder and is then renamed onto ``NAME``.
The temporary file is removed when anything fails, including Ctrl-C (``KeyboardInterrupt``) and,
once :func:`install_sigterm_handler` has run, SIGTERM. A temporary file a killed run left behind
(SIGKILL, power loss) carries the id of a process that no longer exists: the next write into that
folder removes it (:func:`remove_stale_temporaries`), as it removes pid-less ``.NAME.HEX.tmp``
files once they are an hour old. Temporaries of a process still running are left
alone, so two runs writing into the same folder never delete each other's work.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from shakerdesign.core.errors import InputError

# .NAME.PID-HEX.tmp: the pid says whether the writer is still alive
_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-(?P<hex>[0-9a-f]{12})\.tmp$")
# .NAME.HEX.tmp, a temporary with no pid: stale once older than this, s; no write of a command
# file takes an hour
_LEGACY_RE = re.compile(r"^\.(?P<name>.+)\.(?P<hex>[0-9a-f]{12})\.tmp$")
LEGACY_STALE_S = 3600.0


def temp_name(path: Path) -> Path:
    """A fresh temporary name beside ``path`` carrying this process's id."""
    return path.parent / f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}.tmp"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    except OSError:
        return True
    return True


def _older_than(path: Path, now: float, seconds: float) -> bool:
    try:
        return now - path.stat().st_mtime > seconds
    except OSError:
        return False


def remove_stale_temporaries(folder) -> list[Path]:
    """Remove temporary files of this module's naming whose writing process has ended.

    Returns the files removed. Files of other naming, and temporaries of live processes (this
    one included), are never touched.
    """
    folder = Path(folder)
    removed: list[Path] = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        if m is not None:
            if _pid_alive(int(m.group("pid"))):
                continue
        elif _LEGACY_RE.match(entry.name) is None or not _older_than(entry, now, LEGACY_STALE_S):
            continue
        with contextlib.suppress(OSError):
            entry.unlink()
            removed.append(entry)
    return removed


@contextlib.contextmanager
def temp_beside(path) -> Iterator[Path]:
    """A new, empty temporary file in the folder of ``path``, removed if anything fails.

    Stale temporaries of dead runs in that folder are removed first. A folder that does not
    exist or cannot be written is an :class:`InputError` naming it.
    """
    path = Path(path)
    remove_stale_temporaries(path.parent)
    # open(.., "x") rather than mkstemp, so that the file gets the umask's permissions
    while True:
        tmp = temp_name(path)
        try:
            open(tmp, "xb").close()
            break
        except FileExistsError:
            continue
        except FileNotFoundError:
            raise InputError(f"{path}: folder {path.parent} does not exist") from None
        except OSError as exc:
            raise InputError(f"{path}: cannot write in {path.parent} "
                             f"({exc.strerror or exc})") from None
    try:
        yield tmp
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def publish(tmp: Path, path: Path, force: bool) -> None:
    """Move ``tmp`` onto ``path`` atomically; without ``force``, never over an existing file."""
    if path.is_dir():
        raise InputError(f"{path}: is a folder; expected a file name")
    try:
        if force:
            os.replace(tmp, path)
            return
        try:
            os.link(tmp, path)  # atomic and fails if path exists (no check-then-write race)
        except FileExistsError:
            raise InputError(f"{path}: already exists; pass `force` to "
                             "overwrite") from None
        except OSError:
            if path.exists():
                raise InputError(f"{path}: already exists; pass `force` to "
                                 "overwrite") from None
            os.replace(tmp, path)  # file systems without hard links
        tmp.unlink(missing_ok=True)
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder; expected a file name") from None
    except PermissionError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None


def write_text_atomic(path, text: str, *, force: bool = False) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file; InputError naming it."""
    path = Path(path)
    with temp_beside(path) as tmp:
        try:
            tmp.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        publish(tmp, path, force)
    return path


def write_atomic(path, write: Callable[[Path], object], *, force: bool = False) -> Path:
    """Write ``path`` through a temporary file that ``write(tmp)`` fills (a writer that takes a
    file name: ``numpy.savetxt``, ``Figure.savefig``, a UFF writer); InputError naming it.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from shakerdesign.export.atomic import write_atomic
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     out = write_atomic(Path(folder) / "a.txt", lambda tmp: tmp.write_text("42"))
    ...     out.read_text(), sorted(p.name for p in Path(folder).iterdir())
    ('42', ['a.txt'])
    """
    path = Path(path)
    with temp_beside(path) as tmp:
        try:
            write(tmp)
        except OSError as exc:
            raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
        publish(tmp, path, force)
    return path


def _raise_interrupt(signum, frame):  # noqa: ARG001 - the signal handler's signature
    raise KeyboardInterrupt(f"signal {signum}")


def install_sigterm_handler():
    """Make SIGTERM raise :class:`KeyboardInterrupt`, as Ctrl-C does, so cleanups run.

    Call it once from the CLI's ``main``; returns the previous handler (for tests to restore).
    Only the main thread may install signal handlers; elsewhere it does nothing and returns None.
    """
    try:
        return signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not the main thread
        return None
