"""The test building's own target, and its identified model, from the measured FRFs.

With the drive and every instrumented floor's acceleration recorded, the FRFs from the exciter
to each floor (H1 of :func:`.iterate.estimate_h1`) are turned into the accelerance of a force on
the exciter's floor f (the HMD's reaction is −m a_h, an LMS's −u) and fitted, over the design's
band, by the modal model of a proportionally damped building

    A_jf(ω) = Σ_r a_jr (−ω²) / (ω_r² − ω² + 2i ζ_r ω_r ω) + c_j (−ω²) + d_j,   a_jr = φ_jr φ_fr

(poles by variable projection, least squares over log ω_r and ζ_r started from the peaks near
the design model's modes; residues a_jr, and the out-of-band terms c_j, d_j, linear). The
driving point normalises the modes to unit modal mass: φ_fr = √a_fr, φ_jr = a_jr / φ_fr.

The building's own earthquake response is then the modal superposition with the participation
factors of the model's mass matrix, Γ = −Φᵀ M 1 (q̈_r + 2ζ_r ω_r q̇_r + ω_r² q_r = Γ_r ü_b,
ẍ_abs = ü_b + Φ q̈); for a force load, Φᵀ L f. ``check_modal_mass`` = diag(Φᵀ M Φ), 1 when the
model's mass matrix is right.

:func:`identified_model` also gives a full building model for the iteration's projection: the
design model updated by Baruch's method (Eqs. 3.12–3.16) to the identified modes, with their
damping ratios.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from shakerdesign.core.errors import InputError
from shakerdesign.core.progress import Progress
from shakerdesign.loop.iterate import LoopContext, LoopTarget, estimate_h1, reference_on_drive_grid
from shakerdesign.model.building import BuildingModel, modal_analysis, modal_damping
from shakerdesign.model.plant import StateSpacePlant
from shakerdesign.verify.player import coupled_plant


@dataclass
class ModalFit:
    """Identified modes of the test building (mass-normalised by the driving point)."""

    natural_freq_hz: np.ndarray
    damping_ratio: np.ndarray
    mode_shapes: np.ndarray  # (n_floors, m), unit modal mass
    floors: list[int]
    residual: float  # coherence-weighted relative misfit of the fit
    check_modal_mass: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: read from an identification (:func:`fit_from_modes_file`): its file, each mode's place
    #: in it, COVs and MAC against the model; empty for a fit of the plays
    identified: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        out = {"natural_freq_hz": self.natural_freq_hz.tolist(),
               "damping_ratio": self.damping_ratio.tolist(),
               "mode_shapes": self.mode_shapes.T.tolist(), "floors": list(self.floors),
               "fit_residual": self.residual,
               "modal_mass_with_model_M": self.check_modal_mass.tolist()}
        return out | ({"identified": self.identified} if self.identified else {})


#: Coherence above which the measured FRFs are fitted (floor mean, over 0.1 Hz).
MIN_COHERENCE = 0.8


def _smooth_real(x, bins):
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(x, bins, mode="nearest") if bins > 1 else x


def _floor_force_factor(exciter) -> float:
    """Force on the exciter's floor per unit drive (the reaction)."""
    if exciter.type == "hmd":
        return -exciter.mass_kg
    if exciter.type == "lms":
        return -1.0
    raise InputError(f"target_from = 'measured': the {exciter.type} is not supported; the "
                     "driving-point normalisation needs an HMD or an LMS (a pure reaction force)")


def _basis(omega, wn, zeta):
    """(nf, m + 2) complex columns: the modal terms, −ω² (residual stiffness) and 1."""
    w = omega[:, None]
    modal = -(w**2) / (wn[None, :] ** 2 - w**2 + 2j * zeta[None, :] * wn[None, :] * w)
    return np.hstack([modal, -(omega**2)[:, None] / wn.max() ** 2,
                      np.ones((omega.size, 1))])


def _solve_linear(B, A, w):
    """Real coefficients (m + 2, p) of A ≈ B·X in weighted least squares (weights w (p, nf)),
    and the weighted residuals: the normal equations of the m + 2 real unknowns per output,
    all outputs at once (their columns are O(1) near their modes, so squaring the condition
    number costs nothing here)."""
    G = np.einsum("pf,fa,fb->pab", w, B.conj(), B).real  # (p, k, k)
    r = np.einsum("pf,fa,pf->pa", w, B.conj(), A).real  # (p, k)
    X = np.linalg.solve(G, r[:, :, None])[:, :, 0].T  # (k, p)
    res = np.sqrt(w) * (A - (B @ X).T)
    return X, np.concatenate([res.real.ravel(), res.imag.ravel()])


def fit_modes(ctx: LoopContext, plays, exciter, *, band_hz=None) -> ModalFit:
    """Modal fit of the drive → floor FRFs of every play so far (module doc)."""
    run = ctx.run
    floors = [int(f.split(":")[1]) for f in ctx.target.floors]
    names = [f"acceleration:{f}" for f in floors]
    model = run.model
    if sorted(floors) != sorted(model.dofs):
        raise InputError("target_from = 'measured' needs every floor's acceleration measured "
                         f"(floors {model.dofs}); the records have {floors}")
    drives, resp = [p.drive for p in plays], [p.stack(names) for p in plays]
    est = estimate_h1(drives, resp, ctx.nfft)
    # the fit takes H1 bin by bin: smoothing over neighbouring bins would widen the first
    # mode's 0.02 Hz half-power band (its damping read 0.029 instead of 0.021 on tower5)
    h1 = estimate_h1(drives, resp, ctx.nfft, smooth_bins=1).h1
    freq = ctx.omega / (2 * np.pi)
    d = run.design
    lo, hi = band_hz or (
        (d.band_limit.lo_pass / (2 * np.pi) if d.band_limit and d.band_limit.lo_pass else 0.1),
        (d.band_limit.hi_pass / (2 * np.pi) if d.band_limit and d.band_limit.hi_pass
         else 0.4 * ctx.fs))
    sel = (freq >= lo) & (freq <= hi)
    # Fit only up to where the measurement is coherent (the drive has little energy above the
    # load's band): the highest frequency whose floor-mean coherence, averaged over 0.1 Hz, is
    # at least MIN_COHERENCE.
    df = freq[1] - freq[0]
    coh_mean = _smooth_real(est.coherence.mean(axis=0), max(1, int(round(0.1 / df))))
    good = np.nonzero(sel & (coh_mean >= MIN_COHERENCE))[0]
    if good.size == 0:
        raise InputError(f"target_from = 'measured': no frequency in {lo:g}-{hi:g} Hz with "
                         f"coherence >= {MIN_COHERENCE}; the plays do not measure the FRFs")
    hi = min(hi, float(freq[good[-1]]))
    sel &= freq <= hi
    omega = ctx.omega[sel]
    A = h1[:, sel] / _floor_force_factor(exciter)
    coh = est.coherence[:, sel]
    w = coh / np.maximum(np.sum(np.abs(A) ** 2 * coh, axis=1, keepdims=True), 1e-300)
    wn0 = modal_analysis(model).omega
    wn0 = wn0[(wn0 / (2 * np.pi) >= lo) & (wn0 / (2 * np.pi) <= 1.15 * hi)]
    if wn0.size == 0:
        raise InputError(f"target_from = 'measured': the model has no mode in {lo:g}-{hi:g} Hz")
    # composite FRF weighted by coherence, so that noise where the drive is weak is no peak
    comp = np.sum(coh**2 * np.abs(A) ** 2, axis=0)
    start = []
    for wr in wn0:  # the strongest peak within ±15 % of each model mode
        near = (omega > 0.85 * wr) & (omega < 1.15 * wr)
        start.append(omega[near][np.argmax(comp[near])] if near.any() else wr)
    x0 = np.concatenate([np.log(start), np.log(np.full(len(start), 0.02))])
    m = len(start)

    def resid(x):
        return _solve_linear(_basis(omega, np.exp(x[:m]), np.exp(x[m:])), A, w)[1]

    sol = least_squares(resid, x0, method="lm", max_nfev=200 * (2 * m + 1))
    wn, zeta = np.exp(sol.x[:m]), np.exp(sol.x[m:])
    X, r = _solve_linear(_basis(omega, wn, zeta), A, w)
    f = floors.index(exciter.floor)
    a = X[:m].T  # (n_floors, m)
    if np.any(a[f] <= 0):
        bad = [f"{wn[i] / (2 * np.pi):.3f} Hz" for i in np.nonzero(a[f] <= 0)[0]]
        raise InputError(f"target_from = 'measured': the driving-point residue of mode(s) "
                         f"{', '.join(bad)} is not positive; the FRFs do not identify them "
                         "(more plays, less noise, or a wider band)")
    phi = a / np.sqrt(a[f])[None, :]
    order = np.argsort(wn)
    phi, wn, zeta = phi[:, order], wn[order], zeta[order]
    rows = [floors.index(fl) for fl in model.dofs]
    phi = phi[rows]
    fit_res = float(np.sqrt(np.sum(r**2) / max(np.sum(w * np.abs(A) ** 2), 1e-300)))
    mm = np.einsum("ir,ij,jr->r", phi, model.M, phi)
    return ModalFit(wn / (2 * np.pi), zeta, phi, list(model.dofs), fit_res, mm)


def fit_from_modes_file(path, model: BuildingModel) -> ModalFit:
    """The test building of an identification (a ``modes.json`` of ``identify``).

    Its counted modes only (a candidate is no mode), with their frequencies and damping;
    each shape scaled to unit modal mass with the model's M (φᵀ M φ = 1). A shape the
    identification marked doubtful (complex, or the copy of another mode's) is not used: the
    model's shape of the mode it matched (identified against a model; else the model mode nearest in
    frequency) stands in, with the identified frequency and damping. The COVs and MACs come
    along in ``identified``.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> import shakerdesign as sd
    >>> from shakerdesign.loop.target import fit_from_modes_file
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> path = Path(tempfile.mkdtemp()) / "modes.json"
    >>> _ = path.write_text(json.dumps({"natural_freq_hz": [3.9, 6.0, 9.4], "dofs": [1, 2],
    ...     "damping_ratio": [0.02, 0.01, 0.03], "mode_status": ["mode", "candidate", "mode"],
    ...     "mode_shapes": [[0.5, 1.0], [1.0, 0.1], [1.0, -0.5]]}))
    >>> fit = fit_from_modes_file(path, model)
    >>> fit.natural_freq_hz.tolist(), fit.identified["mode_index"]
    ([3.9, 9.4], [1, 3])
    """
    from shakerdesign.fe_update.modes_file import read_identified_modes

    where = f"[design].target_modes {path}"
    ident = read_identified_modes(path)
    dofs = [int(d) for d in ident.dofs]
    if sorted(dofs) != sorted(int(d) for d in model.dofs):
        raise InputError(f"{where}: the identified floors {dofs} are not the model's "
                         f"{list(model.dofs)}")
    if ident.natural_freq_hz.size == 0:
        raise InputError(f"{where}: no counted mode (only candidates)")
    zeta = ident.damping_ratio
    if not np.all(np.isfinite(zeta) & (zeta > 0)):
        raise InputError(f"{where}: every counted mode needs a damping ratio > 0")
    rows = [dofs.index(int(d)) for d in model.dofs]
    modal = modal_analysis(model)
    f_model = modal.natural_freq_hz
    phi = ident.shapes[rows].astype(float)
    from_model = []
    for k in np.nonzero(ident.shape_doubtful)[0]:
        j = (ident.model_mode[k] - 1 if ident.model_mode and ident.model_mode[k] > 0 else
             int(np.argmin(np.abs(f_model - ident.natural_freq_hz[k]))))
        phi[:, k] = modal.mode_shapes[:, j]
        from_model.append({"mode": int(ident.mode_index[k]), "model_mode": j + 1})
    phi = phi / np.sqrt(np.einsum("ir,ij,jr->r", phi, model.M, phi))[None, :]

    def listed(a):
        return [float(v) if np.isfinite(v) else None for v in a]

    info = {"modes_file": str(path), "mode_index": list(ident.mode_index),
            "freq_cov": listed(ident.freq_cov), "damping_cov": listed(ident.damping_cov),
            "shape_cov": listed(ident.shape_cov), "model_mac": listed(ident.model_mac),
            "shape_from_model": from_model}
    return ModalFit(ident.natural_freq_hz.astype(float), zeta.astype(float), phi,
                    list(model.dofs), 0.0, np.ones(phi.shape[1]), info)


def target_modes_file(job) -> Path | None:
    """``[design] target_modes`` of a job, relative to the job's folder (None if not set)."""
    spec = getattr(job, "spec", None)
    if spec is None or spec.design.target_modes is None:
        return None
    value = spec.design.target_modes
    if str(spec.design.target_from) != "measured":
        raise InputError("[design].target_modes is the measured target's: it needs "
                         "[design].target_from = \"measured\"")
    path = Path(value).expanduser()
    path = path if path.is_absolute() else Path(getattr(job, "base", ".")) / path
    if not path.is_file():
        raise InputError(f"[design].target_modes = {value!r}: no such file {path}")
    return path


def modal_plant(fit: ModalFit, M: np.ndarray, load_kind: str, load_floors=None) -> \
        StateSpacePlant:
    """Floor absolute accelerations of the identified modes under a load (module doc)."""
    phi = fit.mode_shapes
    n, m = phi.shape
    wn = 2 * np.pi * fit.natural_freq_hz
    z = fit.damping_ratio
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-np.diag(wn**2), -np.diag(2 * z * wn)]])
    if load_kind == "ground":
        gamma = -phi.T @ M @ np.ones(n)
        L = gamma[:, None]
        feed = np.ones((n, 1))
        inputs = ["ground"]
    else:
        idx = [fit.floors.index(int(f)) for f in (load_floors or fit.floors)]
        L = phi[idx].T
        feed = np.zeros((n, len(idx)))
        inputs = [f"force:{fit.floors[i]}" for i in idx]
    B = np.vstack([np.zeros((m, L.shape[1])), L])
    # ẍ = Φ q̈ = Φ (L u − 2ζω q̇ − ω² q); absolute: + ü_b for a ground load
    C = phi @ np.hstack([-np.diag(wn**2), -np.diag(2 * z * wn)])
    D = phi @ L + feed
    names = [f"acceleration:{f}" for f in fit.floors]
    return StateSpacePlant(A, B, C, D, inputs, names)


def measured_target(ctx: LoopContext, plays, load, exciter=None, fit=None) -> LoopTarget:
    """The test building's own response to ``load`` from the plays so far (module doc).

    Parameters
    ----------
    ctx : LoopContext
        The loop's design run, grid and targets.
    plays : list
        The drive/response pairs measured so far.
    load : Load
        The earthquake (or wind) whose response this building would have.
    exciter : Exciter, optional
        The exciter played (default: the design's).
    fit : ModalFit, optional
        The plays' :func:`fit_modes`, when already computed.

    Returns
    -------
    LoopTarget
        The reference on the drive's grid and the full response of the target floors.
    """
    run = ctx.run
    exciter = exciter or run.exciter
    fit = fit or fit_modes(ctx, plays, exciter)
    plant = modal_plant(fit, run.model.M, load.kind, load.floors).discretize(1.0 / ctx.fs)
    d = run.design
    n_post = int(round(d.postroll_s * d.fs))
    padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
    y = plant.simulate(padded)
    n_rec = load.n_samples
    rows = [plant.outputs.index(t) for t in ctx.targets]
    reference = reference_on_drive_grid(run, y[rows, :n_rec], y[rows, n_rec:])
    full = y[[plant.outputs.index(f) for f in ctx.target.floors], :n_rec]
    return LoopTarget(list(ctx.targets), reference, list(ctx.target.floors), full, "measured",
                      {"modal_fit": fit.to_dict(), "plays_used": len(plays)})


def identified_model(ctx: LoopContext, fit: ModalFit) -> BuildingModel:
    """The design model updated by Baruch's method to the identified modes, their damping."""
    from shakerdesign.fe_update.baruch import update_model

    model = ctx.run.model
    up = update_model(model.K, model.M, fit.mode_shapes, fit.natural_freq_hz, dofs=model.dofs)
    updated = BuildingModel(up.M, up.K, None, list(model.dofs), "identified test building",
                            {"identified_from": "measured FRFs", **fit.to_dict()})
    n = model.n_dofs
    zeta = np.concatenate([fit.damping_ratio,
                           np.full(n - fit.damping_ratio.size, fit.damping_ratio[-1])])
    return updated.with_damping(modal_damping(updated, zeta))


def target_source(job) -> str:
    """Where a job's loop target comes from (``[design] target_from``): "model" (the default,
    and a job built in code) or "measured"."""
    spec = getattr(job, "spec", None)
    target_modes_file(job)  # a target_modes without the measured target: refused here
    return "model" if spec is None else str(spec.design.target_from)


def learn_from_plays(ctx: LoopContext, plays, job, *, source: str, frf: str,
                     identify: bool = True, progress: Progress | None = None) -> None:
    """After a play: the building's own target (``source == "measured"``) and, with limits and a
    measured FRF, the identified test building the projection uses, from one modal fit of
    every play so far (set on ``ctx``). A fit that fails falls back to the design model for
    the projection (said through ``progress``); for the own target it is an error.

    Parameters
    ----------
    ctx : LoopContext
        Updated in place (``target``, ``projection_run``).
    plays : list
        The drive/response pairs measured so far.
    job : Job
        The design job (its exciter and load).
    source : {"model", "measured"}
        Where the target comes from.
    frf : {"model", "measured", "blend"}
        The transfer-function estimate of the iteration.
    identify : bool
        Whether to identify the test building for the projection.
    progress : Progress, optional
        Where a progress line goes (:mod:`shakerdesign.core.progress`; None: silent).

    Returns
    -------
    None
    """
    project = bool(ctx.limits) and frf != "model" and identify
    if source != "measured" and not project:
        return
    modes_file = target_modes_file(job) if source == "measured" else None
    if modes_file is not None:  # the identification's building: the same every play
        if ctx.target.source != "measured":
            ctx.target = measured_target(ctx, plays, job.load, job.exciter,
                                         fit_from_modes_file(modes_file, ctx.run.model))
        if not project:
            return
    fit = None
    try:
        fit = fit_modes(ctx, plays, job.exciter)
    except InputError as exc:
        if source == "measured" and modes_file is None:
            raise
        if progress is not None:
            progress.note(f"play {len(plays) - 1}: projecting on the design model ({exc})")
    if source == "measured" and modes_file is None:
        ctx.target = measured_target(ctx, plays, job.load, job.exciter, fit)
    if fit is not None and project:
        ctx.projection_run = identified_run(ctx, plays, job.exciter, fit)


def identified_run(ctx: LoopContext, plays, exciter=None, fit=None):
    """A copy of the design run whose model and plant are the identified test building's
    (:func:`identified_model` of :func:`fit_modes` on the plays so far, or of ``fit``), for
    the projection."""
    run = ctx.run
    fit = fit or fit_modes(ctx, plays, exciter or run.exciter)
    model = identified_model(ctx, fit)
    return replace(run, model=model, exciter_plant=coupled_plant(run.exciter, model, ctx.fs),
                   context=dict(run.context, identified_modes=fit.to_dict()))
