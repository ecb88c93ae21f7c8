"""Large models: sparse readers, modal reduction with static correction, the full-model check,
and a ten-storey 3-D OpenSees frame designed on its reduction and verified on the full model."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.io as sio
import scipy.sparse as sp

import shakerdesign as sd
from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.core.readers import read_sparse
from shakerdesign.model.reduction import (
    FullCheck,
    ReductionOptions,
    frf_pair,
    reduce_model,
    verify_full,
)
from shakerdesign.model.sparse import count_below, read_sparse_model, synthetic_frame
from tests.conftest import shared

HERE = Path(__file__).parent
HAS_OPENSEES = importlib.util.find_spec("openseespy") is not None


def test_read_sparse_every_form(tmp_path):
    import h5py

    a = sp.csr_matrix(np.array([[2.0, -1.0], [-1.0, 3.0]]))
    sio.mmwrite(str(tmp_path / "a.mtx"), a, symmetry="symmetric")
    sp.save_npz(tmp_path / "a.npz", a)
    sio.savemat(str(tmp_path / "a.mat"), {"K": a})
    with h5py.File(tmp_path / "a.h5", "w") as f:
        g = f.create_group("K")
        for k in ("data", "indices", "indptr"):
            g[k] = getattr(a, k)
        g.attrs["shape"] = a.shape
    for spec in ("a.mtx", "a.npz", "a.mat:K", "a.h5:/K"):
        assert np.array_equal(read_sparse(str(tmp_path / spec)).toarray(), a.toarray()), spec
    with pytest.raises(InputError, match="no variable"):
        read_sparse(str(tmp_path / "a.mat:X"))


def test_dof_map_out_of_range(tmp_path):
    sio.mmwrite(str(tmp_path / "M.mtx"), sp.eye(2).tocsr())
    sio.mmwrite(str(tmp_path / "K.mtx"), sp.csr_matrix([[2.0, -1.0], [-1.0, 1.0]]))
    (tmp_path / "map.txt").write_text("1 1\n2 5\n")
    with pytest.raises(InputError, match="floor 2 -> DOF 5"):
        read_sparse_model(str(tmp_path / "M.mtx"), str(tmp_path / "K.mtx"),
                          str(tmp_path / "map.txt"))


def test_modes_below_a_frequency_are_counted_by_inertia():
    """The count that sizes the Lanczos run: the negative pivots of K - w^2 M are the
    eigenvalues below w^2 (Sylvester), a singular mass matrix's infinite ones not among them."""
    import scipy.linalg as sla

    model = synthetic_frame(5, 2)
    massless = sp.block_diag([model.M, sp.csr_matrix((1, 1))]).tocsr()
    stiff = sp.block_diag([model.K, sp.csr_matrix([[1e9]])]).tocsr()
    lam = sla.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True)
    for w2 in (lam[3] * 1.01, lam[10] * 0.99, lam[-1] * 2):
        assert count_below(massless, stiff, w2) == int(np.sum(lam < w2))


def _full_accelerance(model, exciter_floor, target, freqs_hz):
    """The full model's accelerance by dense solves (numpy), nothing of the library in it."""
    M, K, C = (a.toarray() for a in (model.M, model.K, model.C))
    f = np.zeros(model.n_dofs)
    f[model.dof(exciter_floor)] = 1.0
    out = []
    for fr in freqs_hz:
        w = 2 * np.pi * fr
        out.append(-(w**2) * np.linalg.solve(K - w**2 * M + 1j * w * C, f)[model.dof(target)])
    return np.array(out)


def test_reduction_matches_the_full_model_and_refuses_a_poor_one():
    model = synthetic_frame(8, 3)
    red = reduce_model(model, ReductionOptions((0.1, 5.0), (8,), 8, rayleigh_zeta=(0.02, 0.02)))
    assert red.model.dofs[:8] == list(range(1, 9))
    assert red.errors["accelerance"] < 1e-3
    with pytest.raises(SolverError, match="error_bound"):
        reduce_model(model, ReductionOptions((0.1, 5.0), (8,), 8, cutoff_factor=1.2,
                                             rayleigh_zeta=(0.02, 0.02), error_bound=1e-9))


def test_truncation_error_is_the_reduced_frf_against_the_full_one():
    """The reported error is the reduced FRF's against the full model's, solved independently:
    far above round-off, growing as the cut-off drops towards the band; a cut-off that leaves
    too large an error is refused, and one below the band's top is not taken at all."""
    model = synthetic_frame(10, 3)
    errors = {}
    for factor in (2.0, 1.2):
        red = reduce_model(model, ReductionOptions((0.1, 5.0), (10,), 10, cutoff_factor=factor,
                                                   rayleigh_zeta=(0.02, 0.02), error_bound=1.0))
        errors[factor] = red.errors["accelerance"]
        freqs = np.linspace(0.1, 5.0, 50)
        h = frf_pair(red, 10, 10, freqs)
        h_full = _full_accelerance(red.full, 10, 10, freqs)
        np.testing.assert_allclose(h["accelerance_full"], h_full, rtol=1e-9)
        ours = np.abs(h["accelerance_reduced"] - h_full).max() / np.abs(h_full).max()
        # the reported error is the same quantity on fewer frequencies (grid and peaks)
        assert 0.5 * ours <= errors[factor] <= 2 * ours
    assert 1e-9 < errors[2.0] < 1e-6  # non-trivial: a real truncation, not round-off
    assert errors[1.2] > 1e3 * errors[2.0]
    with pytest.raises(SolverError, match=r"truncation error .* exceeds `error_bound` = 0.0001"):
        reduce_model(model, ReductionOptions((0.1, 5.0), (10,), 10, cutoff_factor=1.2,
                                             rayleigh_zeta=(0.02, 0.02), error_bound=1e-4))
    with pytest.raises(InputError, match=r"`cutoff_factor` 0.5: expected above 1"):
        reduce_model(model, ReductionOptions((0.1, 5.0), (10,), 10, cutoff_factor=0.5,
                                             rayleigh_zeta=(0.02, 0.02)))


@pytest.mark.slow
def test_a_large_building_model_is_routed_through_the_reduction():
    """A BuildingModel over the engine's size goes through the reduction, not a refusal."""
    frame = synthetic_frame(4, 7)  # 588 DOFs
    dense = sd.BuildingModel(frame.M.toarray(), frame.K.toarray(), None,
                             list(range(1, frame.n_dofs + 1)))
    assert dense.n_dofs > 400
    gm = sd.read_record(shared("ground_motions", "elcentro_1940_ns.txt"), dt=0.01,
                        unit="cm/s^2")
    with pytest.raises(InputError, match="damping"):
        sd.design(dense, sd.HMD(2e4, 4), gm, ["4:acceleration"])


@pytest.mark.slow
@pytest.mark.skipif(not HAS_OPENSEES, reason="OpenSeesPy (the `opensees` extra) not installed")
def test_ten_storey_opensees_frame_reduced_design_agrees_with_the_full_model():
    from shakerdesign.model.opensees import extract_opensees

    full = extract_opensees(HERE / "frame10.py", {f: 10000 + f for f in range(1, 11)})
    assert full.n_dofs >= 2000
    full.damping = {"rayleigh_zeta": (0.02, 0.02)}
    gm = sd.scale_to_pga(sd.read_record(shared("ground_motions", "elcentro_1940_ns.txt"),
                                        dt=0.01, unit="cm/s^2"), 0.05 * 9.80665)
    result = sd.design(full, sd.HMD(2e4, 10), gm, ["10:acceleration"],
                       band_limit_hz=(0.1, 15.0), preroll_s=5.0, postroll_s=5.0,
                       envelope_s=(1.0, 1.0))
    assert result.context["reduction"]["n_full"] == full.n_dofs
    assert result.context["reduction"]["errors"]["accelerance"] < 1e-3
    reduced_rel = result.errors.get(10, "acceleration")["rel_rms"]
    a0, a1 = result.context["reduction"]["rayleigh"]
    check = verify_full(full.with_rayleigh(a0, a1), sd.HMD(2e4, 10), gm,
                        FullCheck(result.design.command, result.design.n_preroll,
                                  ("10:acceleration",)))
    assert abs(check["10:acceleration"]["rel_rms"] - reduced_rel) <= 1e-3
