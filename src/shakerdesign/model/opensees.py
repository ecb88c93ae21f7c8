"""A building model from an OpenSeesPy script: M and K by OpenSees's own assembly.

The user's script (a Python file that builds the model with ``openseespy.opensees``: nodes,
elements, masses, constraints such as ``rigidDiaphragm``) is run as it is; then the system is
assembled with the ``GimmeMCK`` integrator (mass, then stiffness, then damping when asked) into
a ``FullGeneral`` system and read back with ``printA``. Constraints are applied by the
``Transformation`` handler, so a rigid diaphragm's slaved DOFs are eliminated and its master
node carries the floor. The floors' DOFs are the named nodes' equation numbers in the given
direction; the ground's influence vector is 1 on every remaining DOF in that direction.

OpenSeesPy is an optional extra (``pip install shakerdesign[opensees]``).
"""

from __future__ import annotations

import ctypes
import importlib.util
import json
import os
import runpy
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.model.sparse import SparseModel, _available_memory


def opensees():
    """The ``openseespy.opensees`` module; InputError when the extra is not installed.

    The Linux wheel links a ``libblas.so.3`` it ships without a search path to it: the
    system's (OpenBLAS where installed, several times faster in the dense assembly) is used
    when there is one, the wheel's own otherwise.
    """
    try:
        import openseespy.opensees as ops

        return ops
    except (ImportError, RuntimeError):
        pass
    spec = importlib.util.find_spec("openseespylinux")
    if spec is not None and spec.origin:
        blas = Path(spec.origin).parent / "lib" / "libblas.so.3"
        if blas.is_file():
            ctypes.CDLL(str(blas), mode=ctypes.RTLD_GLOBAL)
    try:
        import openseespy.opensees as ops
    except (ImportError, RuntimeError) as exc:
        raise InputError(f"OpenSeesPy is not available ({exc}): install the `opensees` extra "
                         "(pip install 'shakerdesign[opensees]')") from None
    return ops


def _assemble(ops, m: float, c: float, k: float, n: int) -> sp.csr_matrix:
    # printA forms the tangent itself (m M + c C + k K under GimmeMCK): no analysis step, whose
    # dense solve would cost O(n^3) a matrix
    ops.integrator("GimmeMCK", m, c, k)
    values = ops.printA("-ret")
    if len(values) != n * n:
        raise SolverError(f"OpenSees: printA returned {len(values)} values for {n} DOFs")
    return sp.csr_matrix(np.fromiter(values, dtype=float, count=n * n).reshape(n, n))


def _constrained(ops) -> dict[int, set[int]]:
    """Node -> its DOFs (0-based) slaved by a multi-point constraint (a rigid diaphragm)."""
    out: dict[int, set[int]] = {}
    for node in ops.getConstrainedNodes():
        out.setdefault(int(node), set()).update(int(k) - 1 for k in ops.getConstrainedDOFs(node))
    return out


def _influence(ops, d: int, n: int) -> np.ndarray:
    """1 on every equation that is a node's translation in direction ``d`` (0-based).

    Under the Transformation handler a slaved node lists its own free DOFs first and then its
    master's equations; its slaved translation moves with the master (whose own equation is
    counted), so only its free DOFs are read, in their order.
    """
    slaved = _constrained(ops)
    r = np.zeros(n)
    for tag in ops.getNodeTags():
        eqs = ops.nodeDOFs(tag)
        gone = slaved.get(int(tag), set())
        if d in gone:
            continue
        free = [k for k in range(len(eqs)) if k not in gone]
        pos = free.index(d) if d in free else -1
        if 0 <= pos < len(eqs) and 0 <= eqs[pos] < n:
            r[eqs[pos]] = 1.0
    return r


def extract_opensees(script, floor_nodes: dict[int, int], *, direction: int = 1,
                     damping: bool = False, name: str = "") -> SparseModel:
    """Run an OpenSeesPy model script and extract M, K (and C) and the floors' DOFs.

    The script runs in a child process: OpenSees keeps one global model, the user's script may
    print or exit, and its BLAS threads must not meet this process's.

    Parameters
    ----------
    script : str or Path
        A Python file that builds the model (``ops.wipe()`` first, as a script does).
    floor_nodes : dict of int -> int
        Floor label -> node tag: one node per floor, or each rigid diaphragm's master node.
    direction : int
        The node DOF (1 = x, 2 = y) of the floors' lateral motion and of the ground motion.
    damping : bool
        Also assemble C (the script's ``rayleigh`` or element damping); otherwise damping is
        given to the reduction (Rayleigh or modal ratios).

    Returns
    -------
    SparseModel
    """
    path = Path(script)
    if not path.is_file():
        raise InputError(f"{path}: OpenSees model script: no such file")
    if importlib.util.find_spec("openseespy") is None:
        raise InputError("OpenSeesPy is not installed: install the `opensees` extra "
                         "(pip install 'shakerdesign[opensees]')")
    with tempfile.TemporaryDirectory() as tmp:
        spec = {"script": str(path.resolve()), "floor_nodes": {str(k): int(v) for k, v in
                                                               floor_nodes.items()},
                "direction": int(direction), "damping": bool(damping), "out": tmp}
        # one BLAS thread unless the caller chose: the dense assembly's solve spins on a
        # loaded machine with more
        env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", **os.environ}
        proc = subprocess.run([sys.executable, "-c", "from shakerdesign.model.opensees import "
                               "_worker; _worker()", json.dumps(spec)],
                              capture_output=True, text=True, check=False, env=env)
        err = Path(tmp) / "error.txt"
        if err.is_file():
            raise InputError(err.read_text())
        out = Path(tmp) / "model.npz"
        if proc.returncode != 0 or not out.is_file():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise SolverError(f"{path}: OpenSees stopped (exit {proc.returncode}): {tail[0]}")
        data = np.load(out)
        shape = tuple(data["shape"])
        mats = {k: sp.csr_matrix((data[k + "_data"], data[k + "_indices"], data[k + "_indptr"]),
                                 shape=shape) for k in ("M", "K", "C") if k + "_data" in data}
        floors = {int(f): int(d) for f, d in data["floors"]}
        r = data["influence"]
    return SparseModel(mats["M"], mats["K"], floors, mats.get("C"), r, name or path.stem,
                       source={"opensees": str(path), "floor_nodes": dict(floor_nodes),
                               "direction": int(direction)})


def _worker() -> None:
    """The child process of :func:`extract_opensees`: extract and save, or write the error."""
    spec = json.loads(sys.argv[1])
    out = Path(spec["out"])
    try:
        model = _extract(spec["script"], {int(k): v for k, v in spec["floor_nodes"].items()},
                         spec["direction"], spec["damping"])
    except InputError as exc:
        (out / "error.txt").write_text(str(exc))
        return
    arrays: dict[str, np.ndarray] = {
              "shape": np.array(model.M.shape), "influence": np.asarray(model.influence),
              "floors": np.array(sorted(model.floor_dofs.items()))}
    for key in ("M", "K", "C"):
        a = getattr(model, key)
        if a is not None:
            arrays.update({key + "_data": a.data, key + "_indices": a.indices,
                           key + "_indptr": a.indptr})
    np.savez(str(out / "model.npz"), **arrays)  # type: ignore[arg-type]


def _extract(script, floor_nodes: dict[int, int], direction: int, damping: bool
             ) -> SparseModel:
    """In this process: run the script, assemble, read the floors and the influence."""
    path = Path(script)
    if not path.is_file():
        raise InputError(f"{path}: OpenSees model script: no such file")
    ops = opensees()
    try:
        runpy.run_path(str(path), run_name="__opensees_model__")
    except Exception as exc:  # the user's script: every failure is theirs to see
        raise InputError(f"{path}: the model script failed: {type(exc).__name__}: {exc}") from None
    ops.constraints("Transformation")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.algorithm("Linear")
    ops.integrator("GimmeMCK", 1.0, 0.0, 0.0)
    ops.analysis("Transient")
    n_est = 6 * len(ops.getNodeTags())  # at most six DOFs a node
    avail = _available_memory()
    if avail and 8 * 4 * n_est**2 > avail:
        raise InputError(f"{path}: {n_est} DOFs: OpenSees's dense assembly (FullGeneral) needs "
                         f"{8 * 4 * n_est**2 / 2**30:.2f} GiB, {avail / 2**30:.2f} GiB available: "
                         "export sparse M and K from the model instead")
    # numbers the equations (the solve after it fails on a mass matrix singular on massless
    # rotations; the numbering is what is kept)
    ops.analyze(1, 0.0)
    n = int(ops.systemSize())
    M = _assemble(ops, 1.0, 0.0, 0.0, n)
    K = _assemble(ops, 0.0, 0.0, 1.0, n)
    C = _assemble(ops, 0.0, 1.0, 0.0, n) if damping else None
    d = int(direction) - 1
    floors = {}
    for floor, node in floor_nodes.items():
        try:
            eqs = ops.nodeDOFs(int(node))
        except Exception:  # OpenSees raises its own error type for an unknown node
            raise InputError(f"{path}: floor {floor}: node {node} is not in the model") from None
        if d >= len(eqs) or eqs[d] < 0:
            raise InputError(f"{path}: floor {floor}: node {node} has no free DOF {direction}")
        floors[int(floor)] = int(eqs[d])
    r = _influence(ops, d, n)
    ops.wipe()
    return SparseModel(M, K, floors, C, r, path.stem)
