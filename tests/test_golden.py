"""The shipped jobs and both benchmark76 exciters give the recorded summaries and console lines.

The records (``tests/golden/*.json``) were made by ``python tests/golden/cases.py record``
before the package was restructured; a move of code must reproduce them to 1e-12 relative
(the same arithmetic in the same order: only round-off of reordered sums would differ).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("golden_cases",
                                               Path(__file__).parent / "golden" / "cases.py")
assert _spec is not None and _spec.loader is not None
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", sorted(cases.CASES))
def test_case_reproduces_its_golden_record(name, tmp_path):
    record = cases.HERE / f"{name}.json"
    if not record.exists():
        pytest.skip(f"no golden record {record.name}")
    if not all(p.exists() for p in cases.needs(name)):
        pytest.skip(f"{name}: shared data absent ({cases.DATA})")
    exe = str(Path(sys.executable).parent / "shakerdesign")
    got = cases.run_case(name, tmp_path, exe)
    want = json.loads(record.read_text())
    diffs = cases.compare(want["summary"], got["summary"], "summary")
    assert not diffs, "\n".join(diffs[:20])
    assert got["stdout"] == want["stdout"]
