"""Where the shared, external data sets live (never copied into the repository).

The path comes from the environment variable ``SHAKERDESIGN_DATA``; without it, from the
project's own location (``shared/data`` beside a source checkout), so commands and notebooks
find it from any folder.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "SHAKERDESIGN_DATA"
DEFAULT = "../shared/data"


def data_root() -> Path:
    """The root of the external data sets, absolute.

    ``$SHAKERDESIGN_DATA`` when set (a relative value is from the current folder); else, in a
    source checkout, ``shared/data`` beside the project (found from this file, not from the
    current folder); else ``../shared/data`` from the current folder.
    """
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).absolute()
    project = Path(__file__).resolve().parents[2]
    beside = project.parent / "shared" / "data"
    if (project / "pyproject.toml").is_file() and beside.is_dir():
        return beside
    return Path(DEFAULT).absolute()


def data_file(*parts: str) -> Path:
    """A file under the data root, e.g. ``data_file("tower5", "whitenoise_01.dat")``.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> sd.data_file("ground_motions", "elcentro_1940_ns.txt").name
    'elcentro_1940_ns.txt'
    """
    return data_root().joinpath(*parts)


def expand(path: str | os.PathLike) -> Path:
    """Expand ``$SHAKERDESIGN_DATA`` (or ``${SHAKERDESIGN_DATA}``) in a path from a job file."""
    text = str(path)
    root = str(data_root())
    for token in ("${" + ENV_VAR + "}", "$" + ENV_VAR):
        text = text.replace(token, root)
    return Path(text)
