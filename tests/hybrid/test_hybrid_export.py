"""The exported controller: .mat, HDF5 and JSON read back; the C step() reproduces the
Python rehearsal over a whole record."""

import json
import shutil
import subprocess

import numpy as np
import pytest
import scipy.io

from shakerdesign.hybrid.design import rehearse_design
from shakerdesign.hybrid.export import (
    controller_from_dict,
    write_controller,
    write_controller_c,
)
from tests.hybrid.hybrid_cases import sine, utm_design


@pytest.fixture(scope="module")
def run():
    d = utm_design(1000.0)
    return d, rehearse_design(d, sine(0.52, 1.0, 20.0), 100.0)


@pytest.mark.slow
def test_mat_h5_json_read_back_with_names(run, tmp_path):
    import h5py

    d, _ = run
    c = d.controller
    write_controller(c, tmp_path)
    m = scipy.io.loadmat(tmp_path / "controller.mat")
    for k in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(m[k], getattr(c, k))
    assert float(m["Ts"][0, 0]) == pytest.approx(1e-3)
    assert [str(x[0]) for x in m["input_names"][0]] == list(c.input_names)
    assert [str(x[0]) for x in m["output_units"][0]] == list(c.output_units)
    with h5py.File(tmp_path / "controller.h5") as f:
        np.testing.assert_array_equal(f["A"][()], c.A)
        assert [s.decode() if isinstance(s, bytes) else s for s in f.attrs["output_names"]] \
            == list(c.output_names)
    back = controller_from_dict(json.loads((tmp_path / "controller.json").read_text()))
    np.testing.assert_array_equal(back.D, c.D)
    assert back.output_names == c.output_names


C_MAIN = r"""
#include <stdio.h>
#include "hybrid_controller.h"
int main(void) {
    hybrid_controller_state s; double u[HYBRID_CONTROLLER_NU], y[HYBRID_CONTROLLER_NY];
    int i;
    hybrid_controller_reset(&s);
    while (1) {
        for (i = 0; i < HYBRID_CONTROLLER_NU; ++i) if (scanf("%lf", &u[i]) != 1) return 0;
        hybrid_controller_step(&s, u, y);
        for (i = 0; i < HYBRID_CONTROLLER_NY; ++i) printf("%.17g ", y[i]);
        printf("\n");
    }
}
"""


@pytest.mark.slow
def test_c_step_reproduces_the_python_rehearsal(run, tmp_path):
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    d, res = run
    write_controller_c(d.controller, tmp_path)
    (tmp_path / "main.c").write_text(C_MAIN)
    exe = tmp_path / "ctrl"
    subprocess.run([cc, "-std=c99", "-O0", "-Wall", "-Werror", "-o", str(exe),
                    str(tmp_path / "main.c"), str(tmp_path / "hybrid_controller.c")],
                   check=True)
    rec = res.record
    u = np.vstack([rec.measured, rec.ground[None, :]]).T  # the inputs the rehearsal gave
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in u)
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    y = np.array([[float(v) for v in line.split()] for line in out.stdout.splitlines()])
    ref = rec.controller_outputs.T
    assert y.shape == ref.shape
    scale = np.max(np.abs(ref), axis=0)
    # the same products in another order: rounding only, 1e-9 of each output's peak
    assert np.max(np.abs(y - ref) / scale) < 1e-9
