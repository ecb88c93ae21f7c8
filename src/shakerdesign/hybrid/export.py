"""The integrated controller for the real-time computer: discrete state space x_{k+1} = A x_k
+ B u_k, y_k = C x_k + D u_k with its sample time Ts, input and output names and units.

* MATLAB ``.mat`` (:func:`write_controller_mat`: ``A, B, C, D, Ts`` and the names as cell
  arrays, ready for a Discrete State-Space block), HDF5 (:func:`write_controller_h5`) and JSON
  (:func:`controller_to_dict`);
* a self-contained C header and source (:func:`controller_c_code`) with ``NAME_step()``: the
  matrices as ``static const double`` arrays, the state in a caller-owned struct, no dynamic
  allocation, no library beyond ``<string.h>``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.export.atomic import publish, temp_beside
from shakerdesign.hybrid.controller import IntegratedController


def _atomic(path, write: Callable[[Path], object]) -> Path:
    """``write`` into a temporary file beside ``path``, then rename it onto ``path``."""
    path = Path(path)
    with temp_beside(path) as tmp:
        write(tmp)
        publish(tmp, path, force=True)
    return path


def controller_to_dict(ctrl: IntegratedController) -> dict:
    """The controller as JSON-ready lists (SI; names and units beside the matrices)."""
    return {"form": "x[k+1] = A x[k] + B u[k]; y[k] = C x[k] + D u[k]",
            "Ts": ctrl.Ts, "fs_hz": ctrl.fs,
            "A": ctrl.A.tolist(), "B": ctrl.B.tolist(), "C": ctrl.C.tolist(),
            "D": ctrl.D.tolist(),
            "input_names": list(ctrl.input_names), "input_units": list(ctrl.input_units),
            "output_names": list(ctrl.output_names), "output_units": list(ctrl.output_units)}


def controller_from_dict(d: dict) -> IntegratedController:
    """The inverse of :func:`controller_to_dict`."""
    return IntegratedController(np.array(d["A"], float).reshape(len(d["A"]), -1),
                                np.array(d["B"], float).reshape(len(d["A"]), -1),
                                np.array(d["C"], float).reshape(len(d["C"]), -1),
                                np.array(d["D"], float).reshape(len(d["C"]), -1),
                                1.0 / float(d["Ts"]), tuple(d["input_names"]),
                                tuple(d["input_units"]), tuple(d["output_names"]),
                                tuple(d["output_units"]))


def write_controller_json(ctrl: IntegratedController, path) -> Path:
    text = json.dumps(controller_to_dict(ctrl), indent=1)
    return _atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_controller_mat(ctrl: IntegratedController, path) -> Path:
    """``A, B, C, D, Ts, input_names, input_units, output_names, output_units`` in a .mat.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, scipy.io
    >>> c = IntegratedController(np.eye(1) * 0.5, np.ones((1, 1)), np.ones((1, 1)),
    ...                          np.zeros((1, 1)), 100.0, ("u",), ("m",), ("y",), ("m",))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     m = scipy.io.loadmat(write_controller_mat(c, pathlib.Path(d) / "c.mat"))
    >>> float(m["Ts"][0, 0]), str(m["output_names"][0, 0][0])
    (0.01, 'y')
    """
    import scipy.io

    def cells(names):
        arr = np.empty((1, len(names)), dtype=object)
        for i, n in enumerate(names):
            arr[0, i] = n
        return arr

    data = {"A": ctrl.A, "B": ctrl.B, "C": ctrl.C, "D": ctrl.D,
                            "Ts": np.array([[ctrl.Ts]]),
                            "input_names": cells(ctrl.input_names),
                            "input_units": cells(ctrl.input_units),
                            "output_names": cells(ctrl.output_names),
                            "output_units": cells(ctrl.output_units)}
    return _atomic(path, lambda tmp: scipy.io.savemat(tmp, data, appendmat=False))


def write_controller_h5(ctrl: IntegratedController, path) -> Path:
    """The matrices as datasets, Ts and the names as attributes."""
    import h5py

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            for k in ("A", "B", "C", "D"):
                f.create_dataset(k, data=getattr(ctrl, k))
            f.attrs["Ts"] = ctrl.Ts
            for k in ("input_names", "input_units", "output_names", "output_units"):
                f.attrs[k] = np.array(getattr(ctrl, k), dtype=h5py.string_dtype())

    return _atomic(path, write)


def _c_array(name: str, a: np.ndarray) -> str:
    vals = ", ".join(f"{v:.17g}" for v in np.asarray(a, float).ravel()) or "0.0"
    n = max(a.size, 1)
    return f"static const double {name}[{n}] = {{{vals}}};\n"


def controller_c_code(ctrl: IntegratedController, name: str = "hybrid_controller"
                      ) -> tuple[str, str]:
    """(header, source) of a C controller with ``NAME_reset(state)`` and
    ``NAME_step(state, u, y)``: u the inputs, y the outputs, in the orders and units listed
    in the header; the state is a struct the caller owns (no allocation)."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise InputError(f"`name` {name!r}: expected a C identifier")
    nx, nu, ny = ctrl.n_states, ctrl.B.shape[1], ctrl.C.shape[0]
    up = name.upper()
    lines_in = "\n".join(f" *   u[{i}] {n} [{u}]" for i, (n, u) in
                         enumerate(zip(ctrl.input_names, ctrl.input_units, strict=True)))
    lines_out = "\n".join(f" *   y[{i}] {n} [{u}]" for i, (n, u) in
                          enumerate(zip(ctrl.output_names, ctrl.output_units, strict=True)))
    header = f"""/* {name}: the hybrid test's integrated controller (numerical substructure,
 * interface force, compensation) as discrete state space, generated by shakerdesign.
 *   x[k+1] = A x[k] + B u[k];  y[k] = C x[k] + D u[k];  Ts = {ctrl.Ts:.17g} s
 * Call {name}_step once a sample, with the inputs of that sample:
{lines_in}
 * Outputs (y[0] is the command to the transfer system):
{lines_out}
 */
#ifndef {up}_H
#define {up}_H

#define {up}_NX {nx}
#define {up}_NU {nu}
#define {up}_NY {ny}
#define {up}_TS {ctrl.Ts:.17g}

typedef struct {{ double x[{max(nx, 1)}]; }} {name}_state;

void {name}_reset({name}_state *s);
void {name}_step({name}_state *s, const double u[{up}_NU], double y[{up}_NY]);

#endif
"""
    source = (f'#include <string.h>\n#include "{name}.h"\n\n'
              + _c_array("A_", ctrl.A) + _c_array("B_", ctrl.B) + _c_array("C_", ctrl.C)
              + _c_array("D_", ctrl.D)
              + f"""
void {name}_reset({name}_state *s) {{ memset(s, 0, sizeof(*s)); }}

void {name}_step({name}_state *s, const double u[{up}_NU], double y[{up}_NY])
{{
    double xn[{max(nx, 1)}];
    int i, j;
    for (i = 0; i < {up}_NY; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {up}_NX; ++j) acc += C_[i * {up}_NX + j] * s->x[j];
        for (j = 0; j < {up}_NU; ++j) acc += D_[i * {up}_NU + j] * u[j];
        y[i] = acc;
    }}
    for (i = 0; i < {up}_NX; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {up}_NX; ++j) acc += A_[i * {up}_NX + j] * s->x[j];
        for (j = 0; j < {up}_NU; ++j) acc += B_[i * {up}_NU + j] * u[j];
        xn[i] = acc;
    }}
    for (i = 0; i < {up}_NX; ++i) s->x[i] = xn[i];
}}
""")
    return header, source


def write_controller_c(ctrl: IntegratedController, folder, name: str = "hybrid_controller"
                       ) -> list[Path]:
    """``NAME.h`` and ``NAME.c`` in ``folder``."""
    header, source = controller_c_code(ctrl, name)
    folder = Path(folder)
    return [_atomic(folder / f"{name}.h", lambda t: t.write_text(header, encoding="utf-8")),
            _atomic(folder / f"{name}.c", lambda t: t.write_text(source, encoding="utf-8"))]


def write_controller(ctrl: IntegratedController, folder, name: str = "hybrid_controller"
                     ) -> list[Path]:
    """Every export format into ``folder``: controller.mat, .h5, .json, NAME.h, NAME.c."""
    folder = Path(folder)
    return [write_controller_mat(ctrl, folder / "controller.mat"),
            write_controller_h5(ctrl, folder / "controller.h5"),
            write_controller_json(ctrl, folder / "controller.json"),
            *write_controller_c(ctrl, folder, name)]
