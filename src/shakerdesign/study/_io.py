"""Small file helpers of the study package: atomic text writes, CSV text, TOML reads."""

from __future__ import annotations

import csv
import io
import tomllib
from pathlib import Path

from ..errors import InputError


def write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to a temporary name beside ``path``, then rename it: never half-written."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


def csv_text(rows: list[dict]) -> str:
    """Rows (same keys) as CSV text; None becomes an empty cell, floats keep every digit."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return buf.getvalue()


def read_toml(path: Path, what: str) -> dict:
    """A TOML file as a dict; InputError naming the file when it is missing or invalid."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
