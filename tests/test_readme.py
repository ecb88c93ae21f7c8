"""The README as a newcomer uses it: every command it shows runs as written, in order.

The commands are the README's indented code lines that call ``.venv/bin/shakerdesign`` (and its
``export``); they run one after the other in a copy of the project (``git ls-files``), so that
later commands read what earlier ones wrote, exactly as a person pasting them would. ``make
demo`` and ``make test`` are the two fresh-machine commands; the demo's run is made by the
command ``make demo`` runs, the venv being this interpreter's.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from shakerdesign.core.data_path import ENV_VAR, data_root

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
_COMMAND = re.compile(r"^    (?P<cmd>(\.venv/bin/shakerdesign|export |make ).*)$")


def readme_commands(text: str) -> list[str]:
    """The README's indented command lines, in order (comments after ``#`` dropped)."""
    out = []
    for line in text.splitlines():
        m = _COMMAND.match(line)
        if m:
            out.append(m.group("cmd").split("  #")[0].strip())
    return out


def test_readme_commands_are_found_and_pasteable():
    commands = readme_commands(README.read_text(encoding="utf-8"))
    assert [c for c in commands if c.startswith("make ")] == ["make demo", "make test"]
    assert len(commands) > 15
    for c in commands:
        assert "[" not in c and "]" not in c, f"optional brackets do not paste: {c}"
        shlex.split(c)  # quoted as a shell reads it


def _copy_project(dest: Path) -> None:
    """The tracked files as a clone has them (a tracked symlink stays a symlink)."""
    index = subprocess.run(["git", "ls-files", "-s"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.splitlines()
    for entry in index:
        meta, name = entry.split("\t", 1)
        mode, blob = meta.split()[:2]
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if mode == "120000":
            link = subprocess.run(["git", "cat-file", "-p", blob], cwd=ROOT, capture_output=True,
                                  text=True, check=True).stdout
            target.symlink_to(link)
        elif (ROOT / name).is_file():
            shutil.copy2(ROOT / name, target)
    bin_dir = dest / ".venv" / "bin"
    bin_dir.mkdir(parents=True)
    # the venv `make demo` builds: this interpreter's command line
    script = Path(sys.executable).with_name("shakerdesign")
    (bin_dir / "shakerdesign").write_text(f'#!/bin/sh\nexec "{script}" "$@"\n',
                                          encoding="utf-8")
    (bin_dir / "shakerdesign").chmod(0o755)


@pytest.mark.slow
def test_every_readme_command_runs_in_order_from_a_fresh_copy(tmp_path):
    data = data_root()
    if not (data / "tower5").is_dir() or not (data / "benchmark76").is_dir():
        pytest.skip(f"shared data {data} not found (set {ENV_VAR} to the data folder)")
    project = tmp_path / "shakerdesign"
    _copy_project(project)
    # the README's `export SHAKERDESIGN_DATA=../shared/data`, relative to the project
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "data").symlink_to(data)
    env = dict(os.environ, PYTHONPATH=str(project / "src"), SHAKERDESIGN_FIGURE_WORKERS="1")
    env.pop(ENV_VAR, None)
    script = ["set -e"]
    for command in readme_commands(README.read_text(encoding="utf-8")):
        if command == "make test":
            continue  # the suite running this very test
        if command == "make demo":
            command = ".venv/bin/shakerdesign demo --out out/demo --force"  # what it runs
        script.append(f"echo '$ {command}' >&2; {command} >/dev/null")
    proc = subprocess.run(["bash", "-c", "\n".join(script)], cwd=project, env=env,
                          capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stderr[-4000:]
