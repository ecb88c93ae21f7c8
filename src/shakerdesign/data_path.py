"""Where the shared, external data sets live (never copied into the repository).

The path comes from the environment variable ``SHAKERDESIGN_DATA``, default ``../shared/data``
relative to the working directory.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "SHAKERDESIGN_DATA"
DEFAULT = "../shared/data"


def data_root() -> Path:
    """The root of the external data sets (absolute; a relative value is from the cwd)."""
    return Path(os.environ.get(ENV_VAR, DEFAULT)).absolute()


def data_file(*parts: str) -> Path:
    """A file under the data root, e.g. ``data_file("tower5", "whitenoise_01.dat")``."""
    return data_root().joinpath(*parts)


def expand(path: str | os.PathLike) -> Path:
    """Expand ``$SHAKERDESIGN_DATA`` (or ``${SHAKERDESIGN_DATA}``) in a path from a job file."""
    text = str(path)
    root = str(data_root())
    for token in ("${" + ENV_VAR + "}", "$" + ENV_VAR):
        text = text.replace(token, root)
    return Path(text)
