"""CSV text of a study's tables (written through :mod:`shakerdesign.export.atomic`)."""

from __future__ import annotations

import csv
import io


def csv_text(rows: list[dict]) -> str:
    """Rows (same keys) as CSV text; None becomes an empty cell, floats keep every digit."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return buf.getvalue()
