"""Modal truncation of a large sparse model onto a design model of a few dozen DOFs.

The basis (a Ritz basis, M-orthonormal) is the undamped modes up to a cut-off above the band
(Lanczos on K^-1 M, ``scipy.sparse.linalg.eigsh`` in K's inner product with one sparse LU
factor of K: shift-invert about 0),
the static (residual-flexibility) shapes K^-1 e_f of every mapped floor (the exciter's and the
targets' among them) and of the ground load K^-1 M r, and the rigid translation r itself. The
reduced coordinates are then changed so that the first ones are the floors' lateral motions
exactly and every coordinate has unit ground influence: the result is a
:class:`~shakerdesign.model.building.BuildingModel` the design engine takes as it is (ground
input -M 1 a_g, an exciter's force on its floor's row). Coordinates past the floors are
generalised (labelled from :data:`INTERNAL_BASE` up).

The modes are counted first (the inertia of K - w_cut^2 M, Sylvester) so that one Lanczos run
of the right size finds them.

The truncation error is measured on the targets' accelerance (from the exciter's floor) and
transmissibility (from the ground) over the band, against the full model's own FRF: one sparse
solve of (K - w^2 M + i w C) x = f a frequency, on a grid over the band and at the reduced
FRFs' highest peaks. A reduction whose error exceeds the bound is refused. Where every floor's
static shape is in the basis and the floors carry the mass (rigid diaphragms), the basis holds
the floors' Guyan reduction and the error left is that of the little mass off the floors' DOFs:
it can be small indeed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.sparse import SparseModel, check_memory, count_below, factor_symmetric

#: Labels of the generalised coordinates start here (above any floor number).
INTERNAL_BASE = 1001
#: Highest peaks of each reduced FRF at which the truncation is also checked.
PEAKS = 4


@dataclass(frozen=True)
class ReductionOptions:
    """How a sparse model is reduced.

    band_hz : (lo, hi) the design's band; cutoff_factor : modes kept up to factor * hi (above 1);
    targets, exciter_floor : the floors whose FRF the error is checked on;
    rayleigh_zeta : (zeta, zeta) at modes 1 and 2 when the model has no C;
    modal_zeta : a ratio for every reduced mode instead; error_bound : the largest truncation
    error accepted (of the FRF's peak over the band); max_modes : the largest basis taken;
    check_frequencies : the grid over the band the error is checked on (besides the peaks).
    """

    band_hz: tuple[float, float]
    targets: tuple[int, ...] = ()
    exciter_floor: int | None = None
    cutoff_factor: float = 2.0
    rayleigh_zeta: tuple[float, float] | None = None
    modal_zeta: float | None = None
    error_bound: float = 0.01
    max_modes: int = 300
    check_frequencies: int = 8


@dataclass
class Reduction:
    """A reduced model, the basis it came from and its truncation report."""

    model: BuildingModel
    basis: np.ndarray  # (n, r): full DOFs x reduced coordinates, x = basis @ z
    freq_hz: np.ndarray  # kept modes
    cutoff_hz: float
    errors: dict = field(default_factory=dict)
    full: SparseModel | None = None
    modes: np.ndarray | None = None  # (n, m) the kept modes, mass-normalised

    def to_dict(self) -> dict:
        return {"n_full": int(self.basis.shape[0]), "n_reduced": int(self.basis.shape[1]),
                "n_modes": int(self.freq_hz.size), "cutoff_hz": self.cutoff_hz,
                "errors": self.errors,
                "rayleigh": self.full.damping.get("rayleigh") if self.full else None}


def _modes(model: SparseModel, cutoff_hz: float, max_modes: int, lu):
    """The undamped modes up to ``cutoff_hz`` (mass-normalised), by one Lanczos run sized by
    the count of eigenvalues below the cut-off (Sylvester's inertia of K - w_cut^2 M)."""
    n = model.n_dofs
    op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    w_cut = (2 * np.pi * cutoff_hz) ** 2
    below = count_below(model.M, model.K, w_cut)
    if below > max_modes:
        raise InputError(f"model {model.name}: {below} modes lie below the cut-off "
                         f"{cutoff_hz:.4g} Hz (the largest basis taken is `max_modes` = "
                         f"{max_modes}): lower the band or raise `max_modes`")
    # a few past the cut-off: the last wanted mode then converges as fast as the others
    k = min(below + max(6, below // 10), n - 2)
    v0 = np.random.default_rng(0).standard_normal(n)  # the same basis every run
    while True:
        # M phi = mu K phi, mu = 1 / omega^2: K (positive definite) is the inner product, so a
        # mass matrix singular on massless rotations is fine; the largest mu are the lowest modes
        mu, phi = spla.eigsh(model.M, k=k, M=model.K, Minv=op, which="LA", tol=1e-9, v0=v0)
        with np.errstate(divide="ignore"):
            lam = np.where(mu > 0, 1.0 / np.where(mu > 0, mu, 1.0), np.inf)
        order = np.argsort(lam)
        lam, phi = lam[order], phi[:, order]
        if lam[-1] > w_cut or k >= n - 2:
            break
        k = min(k + max(8, k // 4), n - 2)  # the inertia was off (a near-zero pivot)
    keep = lam <= w_cut
    phi = phi[:, keep]
    phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, model.M @ phi))  # mass-normalised
    return np.sqrt(np.clip(lam[keep], 0, None)), phi


def _m_orthonormal(phi, extra, M):
    """Extra vectors M-orthogonalised against phi and among themselves (dependent ones
    dropped)."""
    V = extra - phi @ (phi.T @ (M @ extra))
    V = V - phi @ (phi.T @ (M @ V))  # twice is enough (Kahan)
    V = V / np.maximum(np.sqrt(np.einsum("ij,ij->j", V, M @ V)), 1e-300)
    G = V.T @ (M @ V)
    G = 0.5 * (G + G.T)
    w, U = sla.eigh(G)
    ok = w > 1e-12 * max(w[-1], 1e-300)
    return V @ (U[:, ok] / np.sqrt(w[ok]))


def _rigid_shape(model: SparseModel) -> np.ndarray:
    """The ground's rigid translation r on the DOFs with mass, its massless DOFs (rotations,
    mid-member nodes) statically condensed: the same load -M r a_g, without the near-infinite
    stiffness r itself has where it bends the members next to the fixed base."""
    r = np.array(model.influence, dtype=float)
    massless = np.asarray(abs(model.M).sum(axis=1)).ravel() == 0
    if massless.any():
        s_idx = np.flatnonzero(massless)
        m_idx = np.flatnonzero(~massless)
        K = model.K.tocsr()
        Kss = K[s_idx][:, s_idx]
        Ksm = K[s_idx][:, m_idx]
        r[s_idx] = -factor_symmetric(Kss).solve(Ksm @ r[m_idx])
    return r


def _coordinates(T_f: np.ndarray, q_r: np.ndarray) -> np.ndarray:
    """S with z = S^-1 q: T_f S = [I 0] (first coordinates are the floors) and S 1 = q_r
    (unit ground influence on every coordinate)."""
    p, r = T_f.shape
    pinv = np.linalg.pinv(T_f)
    N = sla.null_space(T_f)
    if N.shape[1] != r - p:
        raise SolverError("reduction: the floors' DOFs are not independent in the basis")
    if r == p:
        return pinv
    c0 = N.T @ q_r
    alpha = float(np.max(np.abs(c0)) + np.linalg.norm(q_r))
    S_f = pinv - np.outer(N @ np.full(r - p, alpha), np.ones(p)) / p
    c = c0 + alpha
    return np.hstack([S_f, N * c])


def _damping(model: SparseModel, opts: ReductionOptions, omega1: np.ndarray):
    if model.C is not None:
        return model, None
    if opts.rayleigh_zeta is not None:
        z1, z2 = opts.rayleigh_zeta
        w1, w2 = omega1[0], omega1[min(1, omega1.size - 1)]
        if np.isclose(w1, w2):
            a0, a1 = 0.0, 2 * z1 / w1
        else:
            a1 = 2 * (z2 * w2 - z1 * w1) / (w2**2 - w1**2)
            a0 = 2 * z1 * w1 - a1 * w1**2
        return model.with_rayleigh(a0, a1), None
    if opts.modal_zeta is not None:
        return model, float(opts.modal_zeta)
    raise InputError(f"model {model.name}: no damping: give a damping matrix, `rayleigh_zeta` "
                     "or `modal_zeta`")


def reduce_model(model: SparseModel, opts: ReductionOptions) -> Reduction:
    """The reduced design model of ``model`` over ``opts.band_hz``, its error checked.

    Examples
    --------
    >>> from shakerdesign.model.sparse import synthetic_frame
    >>> from shakerdesign.model.reduction import ReductionOptions, reduce_model
    >>> red = reduce_model(synthetic_frame(6, 3), ReductionOptions(
    ...     (0.1, 4.0), targets=(6,), exciter_floor=6, rayleigh_zeta=(0.02, 0.02)))
    >>> red.model.dofs[:6], red.errors["accelerance"] < 0.01
    ([1, 2, 3, 4, 5, 6], True)
    """
    # sparse factors and ARPACK are level-2 BLAS work on tall blocks: one thread, which a
    # second core would hardly speed and which, on a loaded machine, does not spin
    with threadpool_limits(limits=1, user_api="blas"):
        return _reduce(model, opts)


def _reduce(model: SparseModel, opts: ReductionOptions) -> Reduction:
    check_memory(model)
    lo, hi = (float(v) for v in opts.band_hz)
    if not 0 <= lo < hi:
        raise InputError(f"band_hz = [{lo:g}, {hi:g}]: expected 0 <= lo < hi")
    if not opts.cutoff_factor > 1:
        raise InputError(f"`cutoff_factor` {opts.cutoff_factor:g}: expected above 1 (the modes "
                         f"are kept up to a cut-off above the band's top, {hi:g} Hz)")
    if opts.check_frequencies < 2:
        raise InputError(f"`check_frequencies` {opts.check_frequencies}: expected at least 2")
    cutoff = opts.cutoff_factor * hi
    if model.C is None and opts.rayleigh_zeta is None and opts.modal_zeta is None:
        _damping(model, opts, np.zeros(1))  # says what to give, before any work
    lu = factor_symmetric(model.K)
    omega, phi = _modes(model, cutoff, opts.max_modes, lu)
    model, modal_zeta = _damping(model, opts, omega)
    floors = model.floors
    n = model.n_dofs
    E = np.zeros((n, len(floors)))
    for j, f in enumerate(floors):
        E[model.dof(f), j] = 1.0
    r = model.influence
    statics = lu.solve(np.column_stack([E, model.M @ r]))
    extra = _m_orthonormal(phi, np.column_stack([statics, _rigid_shape(model)]), model.M)
    T = np.hstack([phi, extra])
    rows = [model.dof(f) for f in floors]
    q_r = T.T @ (model.M @ r)  # M-orthonormal basis: coordinates of r's projection (exact)
    S = _coordinates(T[rows], q_r)
    B = T @ S
    Mz = B.T @ (model.M @ B)
    Kz = B.T @ (model.K @ B)
    if modal_zeta is None:
        Cz = B.T @ (model.C @ B)
    else:
        lam, v = sla.eigh(Kz, Mz)
        Mv = Mz @ v
        Cz = Mv @ np.diag(2 * modal_zeta * np.sqrt(np.clip(lam, 0, None))) @ Mv.T
    labels = list(floors) + [INTERNAL_BASE + k for k in range(B.shape[1] - len(floors))]
    reduced = BuildingModel(Mz, Kz, Cz, labels, name=f"{model.name} reduced",
                            source={"reduced_from": model.name, "n_full": n})
    red = Reduction(reduced, B, omega / (2 * np.pi), cutoff, {}, model, phi)
    if opts.targets and modal_zeta is None:
        red.errors = truncation_error(red, opts)
        worst = max(red.errors["accelerance"], red.errors["transmissibility"])
        if worst > opts.error_bound:
            raise SolverError(f"model {model.name}: truncation error {worst:.3g} of the target's "
                              f"FRF peak over {lo:g}-{hi:g} Hz exceeds `error_bound` = "
                              f"{opts.error_bound:g} ({omega.size} modes to {cutoff:.4g} Hz): "
                              "raise `cutoff_factor`")
    return red


def _check_frequencies(red: Reduction, opts: ReductionOptions, Fz: np.ndarray) -> np.ndarray:
    """A grid of ``opts.check_frequencies`` over the band and the frequencies of the reduced
    FRFs' highest peaks in it (up to ``PEAKS`` each; located on the reduced model's modes,
    their damping taken as the diagonal of the modal C), where the error is normalised.

    With the cut-off above the band every mode in it is kept: the truncation's difference
    grows smoothly towards the band's top (the truncated modes' dynamic part, ~ (f / f_mode)^2),
    where the grid ends, and the FRF's peak is among the peaks, so a short grid gives the error
    a fine one does (on lattices of 96 to 576 DOFs, 6 and 200 points agree to every printed
    digit)."""
    lo, hi = opts.band_hz
    grid = np.linspace(max(lo, 1e-3 * hi), hi, opts.check_frequencies)
    m = red.model
    lam, V = sla.eigh(m.K, m.M)
    w_n = np.sqrt(np.clip(lam, 0, None))
    c = np.einsum("ij,ij->j", V, m.C @ V)
    inside = (w_n >= 2 * np.pi * lo) & (w_n <= 2 * np.pi * hi)
    if not inside.any():
        return grid
    w_in, c_in = w_n[inside], np.maximum(c[inside], 1e-300)
    q = V[:, inside].T @ Fz  # modal loads of the exciter's unit force and of the ground
    peaks = []
    for t in opts.targets:
        for j in range(Fz.shape[1]):
            # a mode's acceleration peak: w_i^2 |v_t q_i| / (w_i c_i)
            gain = np.abs(V[m.index(t), inside] * q[:, j]) * w_in / c_in
            peaks.extend(w_in[np.argsort(gain)[::-1][:PEAKS]] / (2 * np.pi))
    return np.unique(np.concatenate([grid, peaks]))


def _full_solve(full: SparseModel, w: float, F: np.ndarray) -> np.ndarray:
    """x of (K - w^2 M + i w C) x = F on the full model: one sparse LU (SuperLU)."""
    assert full.C is not None
    lu = factor_symmetric(full.K - w**2 * full.M + 1j * w * full.C, pivot=0.1)
    return lu.solve(F.astype(complex))


def truncation_error(red: Reduction, opts: ReductionOptions) -> dict:
    """Largest |H_reduced - H_full| over the band, of max |H_full|, for the targets'
    accelerance from the exciter's floor and transmissibility from the ground.

    H_full is the full model's own: one sparse solve of (K - w^2 M + i w C) x = f at each
    checked frequency, nothing of the reduction in it.
    """
    full = red.full
    assert full is not None and full.C is not None
    exc = opts.exciter_floor if opts.exciter_floor is not None else opts.targets[0]
    n = full.n_dofs
    F = np.zeros((n, 2))
    F[full.dof(exc), 0] = 1.0
    F[:, 1] = -(full.M @ full.influence)
    m = red.model
    t_rows = [full.dof(t) for t in opts.targets]
    z_rows = [m.index(t) for t in opts.targets]
    Fz = red.basis.T @ F
    freqs = _check_frequencies(red, opts, Fz)
    H_red, H_full = [], []
    for f in freqs:
        w = 2 * np.pi * f
        zr = sla.solve(m.K - w**2 * m.M + 1j * w * m.C, Fz)
        x = _full_solve(full, w, F)
        H_red.append(-(w**2) * zr[z_rows])
        H_full.append(-(w**2) * x[t_rows])
    Hr, Hf = np.array(H_red), np.array(H_full)
    Hr[:, :, 1] += 1.0  # absolute acceleration from the ground: relative + a_g
    Hf[:, :, 1] += 1.0
    err = np.abs(Hr - Hf).max(axis=0) / np.abs(Hf).max(axis=0)
    return {"accelerance": float(err[:, 0].max()), "transmissibility": float(err[:, 1].max()),
            "n_frequencies": int(freqs.size)}


def frf_pair(red: Reduction, target: int, exciter_floor: int, freqs_hz) -> dict:
    """The target's accelerance from the exciter's floor and transmissibility from the ground
    (absolute acceleration / a_g), reduced and full (one sparse solve a frequency), for a
    figure of the truncation error.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.model.sparse import synthetic_frame
    >>> from shakerdesign.model.reduction import ReductionOptions, frf_pair, reduce_model
    >>> red = reduce_model(synthetic_frame(4, 2), ReductionOptions(
    ...     (0.1, 4.0), targets=(4,), exciter_floor=4, rayleigh_zeta=(0.02, 0.02)))
    >>> h = frf_pair(red, 4, 4, np.array([1.0, 2.0]))
    >>> sorted(h)[:2], bool(np.allclose(h["accelerance_reduced"], h["accelerance_full"],
    ...                                     rtol=1e-3))
    (['accelerance_full', 'accelerance_reduced'], True)
    """
    full = red.full
    if full is None or full.C is None:
        raise InputError("frf_pair: the reduction keeps no damped full model")
    F = np.zeros((full.n_dofs, 2))
    F[full.dof(exciter_floor), 0] = 1.0
    F[:, 1] = -(full.M @ full.influence)
    m = red.model
    Fz = red.basis.T @ F
    t, zt = full.dof(target), m.index(target)
    out: dict = {k: [] for k in ("accelerance_reduced", "accelerance_full",
                                 "transmissibility_reduced", "transmissibility_full")}
    for f in np.asarray(freqs_hz, float):
        w = 2 * np.pi * f
        zr = sla.solve(m.K - w**2 * m.M + 1j * w * m.C, Fz)[zt]
        x = _full_solve(full, w, F)[t]
        for key, h in (("reduced", zr), ("full", x)):
            out["accelerance_" + key].append(-(w**2) * h[0])
            out["transmissibility_" + key].append(1.0 - w**2 * h[1])
    return {k: np.array(v) for k, v in out.items()}


def design_model(model, exciter_floor: int, targets, fs: float, band_limit_hz=None,
                 max_dofs: int = 400) -> tuple[BuildingModel, Reduction | None]:
    """The model the design engine takes: ``model`` itself when it is a small
    :class:`BuildingModel`, else its reduction over the design's band (``band_limit_hz``, or up
    to 0.8 x Nyquist as the design's own band) with the damping in ``model.damping``
    (``rayleigh_zeta``, ``modal_zeta``) and its ``error_bound``, checked on the targets.

    Parameters
    ----------
    model : BuildingModel or SparseModel
        The building as given.
    exciter_floor : int
        The exciter's floor (kept exactly in the reduced model).
    targets : sequence of str
        The design's targets (``"5:acceleration"``): their floors are kept and checked.
    fs : float
        The design's sample rate, Hz (the band defaults to 0.8 x Nyquist).
    band_limit_hz : (lo, hi), optional
        The design's band, Hz.
    max_dofs : int
        The largest model the engine takes unreduced.

    Returns
    -------
    (BuildingModel, Reduction or None)
        The model to design on, and the reduction's record (None when unreduced).
    """
    if isinstance(model, BuildingModel):
        if model.n_dofs <= max_dofs:
            return model, None
        model = SparseModel(model.M, model.K, {f: i for i, f in enumerate(model.dofs)},
                            model.C, None, model.name)
    floors = []
    for t in targets:
        text = str(t).split(":")
        floor = text[0] if text[0].strip().lstrip("-").isdigit() else text[-1]
        floors.append(int(floor))
    hi = 0.8 * fs / 2
    lo = 0.0
    if band_limit_hz is not None:
        lo = float(band_limit_hz[0] or 0.0)
        hi = min(hi, float(band_limit_hz[1] or hi))
    d = model.damping
    opts = ReductionOptions((lo, hi), tuple(floors), int(exciter_floor),
                            rayleigh_zeta=d.get("rayleigh_zeta"), modal_zeta=d.get("modal_zeta"),
                            error_bound=float(d.get("error_bound", 0.01)),
                            cutoff_factor=float(d.get("cutoff_factor", 2.0)))
    red = reduce_model(model, opts)
    return red.model, red


@dataclass(frozen=True)
class FullCheck:
    """A command to re-simulate on the full model: ``command`` starts ``n_preroll`` samples
    before the record; ``targets`` are ``"FLOOR:QUANTITY"`` names."""

    command: np.ndarray
    n_preroll: int
    targets: tuple[str, ...]
    substeps: int = 2


def verify_full(model: SparseModel, exciter, load, check: FullCheck) -> dict:
    """The targets' errors (rel_rms, e_t, e_f) of ``check.command`` on the full sparse model
    under ``load`` (ground motion), both responses by :func:`~shakerdesign.model.sparse.newmark`.

    An LMS's or HMD's command is a force on its floor (-u, -m u); an ATMD's spring and damper
    would couple back into the floor and are not taken here.
    """
    from shakerdesign.loads import as_load
    from shakerdesign.model.sparse import Forcing, newmark
    from shakerdesign.verify.metrics import error_metrics

    load = as_load(load)

    if getattr(exciter, "type", "") not in ("lms", "hmd"):
        raise InputError(f"verify_full: exciter {getattr(exciter, 'type', exciter)!r}: the "
                         "full-model check takes an LMS or an HMD")
    if model.C is None:
        raise InputError("verify_full: the full model has no damping matrix C")
    fs = load.fs
    if load.kind != "ground":
        raise InputError("verify_full: the full-model check takes a ground motion")
    n_pre, n_rec = int(check.n_preroll), load.n_samples
    u = np.asarray(check.command, float)
    N = u.size
    ag = np.zeros(N)
    ag[n_pre : n_pre + n_rec] = load.data[0][: max(0, min(n_rec, N - n_pre))]
    b_floor = exciter._device_matrices()[2]
    floors = sorted({int(str(t).split(":")[0]) for t in check.targets})
    rows = [model.dof(f) for f in floors]
    p_cmd = np.zeros(model.n_dofs)
    p_cmd[model.dof(exciter.floor)] = b_floor
    p_gnd = -(model.M @ model.influence)
    out = {}
    with threadpool_limits(limits=1, user_api="blas"):  # as in the reduction
        d, a = newmark(model.M, model.C, model.K,
                       Forcing(np.column_stack([p_cmd, p_gnd]), np.vstack([u, ag]), 1.0 / fs),
                       rows, substeps=check.substeps, each=True)
    resp = {"command": (d[0], a[0]), "load": (d[1], a[1] + ag)}
    for t in check.targets:
        floor, quantity = str(t).split(":")
        i = floors.index(int(floor))
        k = 1 if quantity.startswith("acc") else 0
        za = resp["command"][k][i, n_pre : n_pre + n_rec]
        zf = resp["load"][k][i, n_pre : n_pre + n_rec]
        out[t] = error_metrics(za, zf)
    return out
