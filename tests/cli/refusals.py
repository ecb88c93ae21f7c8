"""What the refusal tests of every command share: bad input is one line on stderr, exit 2, no
traceback, and nothing written, run through the real command line on a small tower job."""

from pathlib import Path

from shakerdesign.cli import main

ROOT = Path(__file__).resolve().parents[2]
TOWER_DATA = ROOT / "data" / "tower5"

JOB = ('[model]\nbuiltin = "tower5"\n[exciter]\ntype = "hmd"\nfloor = 5\nmass_kg = 1500.0\n'
       '[load]\ntype = "ground"\ngenerator = "kanai-tajimi"\nduration_s = 20.0\nseed = 1\n'
       'pga_g = 0.05\n[design]\ntargets = ["5:acceleration"]\nbandstop = "none"\n'
       'band_limit_hz = [0.15, 8.0]\nenvelope_s = [2.0, 5.0]\n')
# JOB within a rig that holds its unrefined command: the drive the file commands are made of
JOB_WITHIN_RIG = JOB + "[rig]\nmax_stroke_m = 50.0\nmax_accel_m_s2 = 100.0\n"


def run_cli(capsys, argv) -> tuple[int, str]:
    """``shakerdesign ARGV``: its exit code and its stderr."""
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr().err


def one_line_exit_2(rc: int, err: str) -> None:
    assert rc == 2, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def building(tmp_path) -> Path:
    """A test building of the built-in tower (no shared data needed)."""
    path = tmp_path / "building.toml"
    path.write_text('[model]\nbuiltin = "tower5"\n')
    return path


def refused_with_progress_on(tmp_path, capsys, argv, expect) -> None:
    """``argv`` (with ``{job}``, ``{bad}`` (a target on no floor), ``{out}``, ``{building}``
    and ``{root}`` filled in) is refused in one line although progress lines are on."""
    # no --quiet: nothing is printed before a bad input is found
    job = tmp_path / "job.toml"
    job.write_text(JOB)
    bad = tmp_path / "bad.toml"
    bad.write_text(JOB.replace('targets = ["5:acceleration"]', 'targets = ["7:acceleration"]'))
    out = tmp_path / "out"
    filled = [a.format(job=job, bad=bad, out=out, building=building(tmp_path), root=ROOT)
              for a in argv]
    rc, err = run_cli(capsys, filled)
    one_line_exit_2(rc, err)
    assert expect in err and not out.exists()


def refused_before_any_work(tmp_path, capsys, demo_h5, argv, expect) -> None:
    """``argv`` (with ``{job}``, ``{grid}`` (a sweep over JOB_WITHIN_RIG), ``{h5}`` (its
    command), ``{out}`` and ``{building}`` filled in) is refused in one line, nothing written."""
    job = tmp_path / "job.toml"
    job.write_text(JOB_WITHIN_RIG)
    grid = tmp_path / "grid.toml"
    grid.write_text(f'base = "{job}"\n[grid]\n"load.pga_g" = [0.01]\n')
    out = tmp_path / "out"
    filled = [a.format(job=job, grid=grid, h5=demo_h5, out=out, building=building(tmp_path))
              for a in argv]
    rc, err = run_cli(capsys, filled)
    one_line_exit_2(rc, err)
    assert expect in err and not out.exists() and not out.with_suffix(".csv").exists()
