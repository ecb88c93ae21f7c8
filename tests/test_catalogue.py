"""The library front door: one catalogue of public names, ``sd.design(**job)`` returning a
``DesignResult`` that the CLI saves as it is, a job.toml that reads back as the same job, and
the package's own habits (lazy imports, docstrings, no pointers outside the repository)."""

import importlib
import inspect
import json
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import shakerdesign as sd
from shakerdesign.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("front") / "demo"
    assert main(["demo", "--out", str(out), "--quiet", "--no-figures"]) == 0
    return out


def test_every_catalogued_name_resolves_and_the_exciter_base_is_public():
    for name in sd.__all__:
        assert getattr(sd, name) is not None
    assert issubclass(sd.HMD, sd.Exciter) and issubclass(sd.LMS, sd.Exciter)
    assert not hasattr(importlib.import_module("shakerdesign.model.exciters"), "_Exciter")


def test_no_submodule_shadows_a_catalogued_name():
    # a subpackage named like a public function (design/, frontier.py) would replace it on
    # the package once imported
    for info in pkgutil.walk_packages(sd.__path__, "shakerdesign."):
        if info.name != "shakerdesign.__main__":
            importlib.import_module(info.name)
    for name, module in sd._CATALOGUE.items():
        assert getattr(sd, name) is getattr(importlib.import_module(f"shakerdesign.{module}"),
                                            name), name


@pytest.mark.slow
def test_sd_design_on_the_demo_job_equals_the_cli_summary_exactly(demo_run):
    result = sd.design(**sd.demo_job())
    assert isinstance(result, sd.DesignResult)
    summary = json.loads((demo_run / "summary.json").read_text())
    # the same job through the same code: equal to the last bit (JSON keeps float repr)
    assert json.loads(json.dumps(result.errors.to_list())) == summary["errors"]
    assert summary["actuator"]["stroke_peak_m"] == result.actuator_summary()["stroke_peak_m"]


@pytest.mark.slow
def test_the_job_toml_beside_the_results_reads_back_as_the_same_job(demo_run):
    job = sd.load_job(demo_run / "job.toml")
    demo = sd.demo_job()
    for key in ("targets", "bands", "band_limit_hz", "envelope_s", "on_exceed"):
        assert job[key] == demo[key]
    assert job.rig.to_dict() == demo.rig.to_dict()
    assert (job.load.data == demo.load.data).all()
    again = sd.load_job(demo_run / "job.toml")
    assert again.spec == job.spec


def test_import_and_version_load_no_heavy_library():
    code = ("import sys, shakerdesign, shakerdesign.cli; "
            "from shakerdesign.cli import build_parser; build_parser(); "
            "heavy = [m for m in ('cvxpy', 'osqp', 'matplotlib', 'h5py', 'dask', 'joblib') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def _public_functions():
    for info in pkgutil.walk_packages(sd.__path__, "shakerdesign."):
        if any(part.startswith("_") for part in info.name.split(".")[1:]):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj):
                yield f"{info.name}.{name}", obj
            elif inspect.isclass(obj):
                for mname, meth in vars(obj).items():
                    if inspect.isfunction(meth) and not mname.startswith("_"):
                        yield f"{info.name}.{name}.{mname}", meth


def test_public_functions_with_five_or_more_parameters_document_them():
    missing = []
    for name, fn in _public_functions():
        params = [p for p in inspect.signature(fn).parameters if p not in ("self", "cls")]
        if len(params) < 5:
            continue
        doc = inspect.getdoc(fn) or ""
        if not (re.search(r"^Parameters\n-+$", doc, re.M) and re.search(r"^Returns\n-+$", doc,
                                                                      re.M)):
            missing.append(name)
    assert missing == []




def _examples(doc: str | None) -> str:
    """The numpydoc ``Examples`` section of ``doc`` from its heading on ("" if it has none)."""
    match = re.search(r"^Examples\n-{8,}$", doc or "", re.M)
    return (doc or "")[match.start():] if match else ""


def test_every_catalogued_name_has_a_runnable_examples_section():
    # as scipy's: help(sd.NAME) shows a call to paste, and --doctest-modules runs it in make
    # test; a constant (sd.G0) is shown in its module's docstring
    missing = []
    for name in sorted(sd.__all__):
        obj = getattr(sd, name)
        if callable(obj):
            ok = ">>>" in _examples(inspect.getdoc(obj))
        else:
            module = importlib.import_module(f"shakerdesign.{sd._CATALOGUE[name]}")
            section = _examples(module.__doc__)
            ok = ">>>" in section and f"sd.{name}" in section
        if not ok:
            missing.append(name)
    assert missing == []


def test_no_comment_points_at_a_file_outside_the_repository():
    pattern = re.compile(r"SPEC(\.md)?\s*§|SPEC\.md|\.\./shared/|/work/|STYLE\.md")
    offenders = []
    for path in (ROOT / "src").rglob("*.py"):
        if path.name == "data_path.py":  # it defines where the shared data is
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line) and "DEFAULT = " not in line:
                offenders.append(f"{path.relative_to(ROOT)}:{i}")
    assert offenders == []


def test_plants_match_python_control_frequency_responses():
    # interop: a control.StateSpace built from our coupled plant has our frequency response
    control = pytest.importorskip("control")
    import numpy as np

    plant = sd.HMD(1500.0, 5).couple(sd.tower5_model()).select(["acceleration:5", "stroke"])
    sys_c = plant.to_control()
    assert isinstance(sys_c, control.StateSpace)
    omega = np.geomspace(0.5, 50.0, 40)
    ours = plant.frequency_response(omega)[:, 0, :]
    theirs = np.stack([control.evalfr(sys_c, 1j * w)[:, 0] for w in omega], axis=-1)
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12)
