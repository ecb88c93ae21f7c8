"""The one rational-fraction fit: Levy's linearisation refined by Sanathanan-Koerner.

Fits H_o(s) = B_o(s) / A(s) for one or more outputs o with one common, monic denominator A of
degree ``na`` and numerators of degree ``nb``, in a normalised variable s = j w / w_ref. Levy
(1959) minimises sum_o sum_k |r_ok (B_o(s_k) - H_ok A(s_k))|^2, which is linear in the
coefficients; Sanathanan & Koerner (1963) repeat it with the row weights divided by the previous
|A(s_k)|, so that the minimised misfit tends to the output error |B/A - H|. For one output the
fit can then be refined by damped Gauss-Newton on that output error itself (as MATLAB's
``invfreqs``), with a stability guard.

:func:`levy_sk` is the engine; :func:`fit_rational_fraction` the one wrapper, used by the modal
identification's band fits (:mod:`.peaks`) and by the HMD actuator's transfer-function fit
(:func:`shakerdesign.model.actuator.fit_rational`, which turns the result into a
:class:`~shakerdesign.model.actuator.TransferFunctionFit`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError

__all__ = ["levy_sk", "CommonDenominatorFit", "OutputErrorRefinement", "fit_rational_fraction"]


def levy_sk(
    s: np.ndarray,
    h: np.ndarray,
    row_weight: np.ndarray,
    nb: int,
    na: int,
    *,
    sk_iterations: int = 5,
    solver: str = "normal",
) -> tuple[np.ndarray, np.ndarray]:
    """Common-denominator Levy fit with ``sk_iterations`` Sanathanan-Koerner re-weightings.

    Parameters
    ----------
    s : ndarray, complex (n_f,)
        Normalised Laplace variable at the data points (j w / w_ref).
    h : ndarray, complex (n_out, n_f)
        Frequency responses.
    row_weight : ndarray (n_out, n_f)
        Non-negative weight of each equation (the square root of a least-squares weight).
    nb, na : int
        Numerator and denominator degrees.
    sk_iterations : int
        Re-weightings after the first (Levy) solve; 0 gives plain Levy.
    solver : {"normal", "svd"}
        ``"normal"``: the normal equations built block by block (SVD of the stacked matrix
        only when they are ill-conditioned); ``"svd"``: always the SVD of the dense stacked
        matrix (slower; kept as the reference the benchmark compares with).

    Returns
    -------
    b : ndarray (n_out, nb + 1)
        Numerator coefficients, highest power first.
    a : ndarray (na + 1,)
        Monic denominator coefficients, highest power first.
    """
    s = np.asarray(s, dtype=complex)
    h = np.atleast_2d(np.asarray(h, dtype=complex))
    rw = np.atleast_2d(np.asarray(row_weight, dtype=float))
    n_out, n_f = h.shape
    vb = s[:, None] ** np.arange(nb, -1, -1)  # s^nb ... s^0
    va = s[:, None] ** np.arange(na - 1, -1, -1)  # s^(na-1) ... s^0 (A is monic)
    n_par = n_out * (nb + 1) + na
    nbb = nb + 1
    sk = np.ones(n_f)
    a = np.concatenate([[1.0], np.zeros(na)])
    b = np.zeros((n_out, nbb))
    if solver not in ("normal", "svd"):
        raise InputError(f"`solver` {solver!r}; expected 'normal' or 'svd'")
    for _ in range(max(int(sk_iterations), 0) + 1):
        if solver == "svd":
            theta = _dense_solve(s, h, rw / sk[None, :], vb, va, na)
            b = theta[: n_out * nbb].reshape(n_out, nbb)
            a = np.concatenate([[1.0], theta[n_out * nbb:]])
            sk = np.maximum(np.abs(np.polyval(a, s)), 1e-12)
            continue
        # The equations of output o: [W vb, -W H_o va] theta_o = W H_o s^na. The least-squares
        # normal matrix Re(A^H A) is built block by block (each output's rows touch only its
        # own numerator and the shared denominator), which is much cheaper than the dense
        # product of the mostly-zero stacked matrix.
        w2 = (rw / sk[None, :]) ** 2  # (n_out, n_f)
        hva = h[:, :, None] * va[None, :, :]  # (n_out, n_f, na)
        rhs_c = h * s[None, :] ** na  # (n_out, n_f)
        gram = np.zeros((n_par, n_par))
        vec = np.zeros(n_par)
        g_bb = np.einsum("of,fi,fj->oij", w2, vb.conj(), vb).real
        g_ba = -np.einsum("of,fi,ofj->oij", w2, vb.conj(), hva).real
        g_aa = np.einsum("of,ofi,ofj->ij", w2, hva.conj(), hva).real
        v_b = np.einsum("of,fi,of->oi", w2, vb.conj(), rhs_c).real
        v_a = -np.einsum("of,ofi,of->i", w2, hva.conj(), rhs_c).real
        for o in range(n_out):
            sl = slice(o * nbb, (o + 1) * nbb)
            gram[sl, sl] = g_bb[o]
            gram[sl, n_out * nbb:] = g_ba[o]
            gram[n_out * nbb:, sl] = g_ba[o].T
            vec[sl] = v_b[o]
        gram[n_out * nbb:, n_out * nbb:] = g_aa
        vec[n_out * nbb:] = v_a
        # Column scaling keeps the problem well conditioned whatever the FRF's magnitude; the
        # normal equations square the condition number, so beyond cond^2 = 1e10 the dense
        # problem is solved by SVD instead.
        col = np.sqrt(np.maximum(np.diag(gram), 0.0))
        col[col == 0] = 1.0
        scaled = gram / np.outer(col, col)
        eig = np.linalg.eigvalsh(scaled)
        if eig[0] > 1e-10 * eig[-1]:
            theta = np.linalg.solve(scaled, vec / col) / col
        else:
            theta = _dense_solve(s, h, rw / sk[None, :], vb, va, na)
        b = theta[: n_out * nbb].reshape(n_out, nbb)
        a = np.concatenate([[1.0], theta[n_out * nbb:]])
        sk = np.maximum(np.abs(np.polyval(a, s)), 1e-12)
    return b, a


def _dense_solve(s, h, rw, vb, va, na) -> np.ndarray:
    """The same least-squares problem by SVD of the stacked real matrix (ill-conditioned case)."""
    n_out, n_f = h.shape
    nbb = vb.shape[1]
    n_par = n_out * nbb + va.shape[1]
    mat = np.zeros((n_out * n_f, n_par), dtype=complex)
    rhs = np.zeros(n_out * n_f, dtype=complex)
    for o in range(n_out):
        wo = rw[o][:, None]
        rows = slice(o * n_f, (o + 1) * n_f)
        mat[rows, o * nbb:(o + 1) * nbb] = wo * vb
        mat[rows, n_out * nbb:] = -wo * h[o][:, None] * va
        rhs[rows] = wo[:, 0] * h[o] * s**na
    mat_r = np.vstack([mat.real, mat.imag])
    rhs_r = np.concatenate([rhs.real, rhs.imag])
    col = np.linalg.norm(mat_r, axis=0)
    col[col == 0] = 1.0
    return np.linalg.lstsq(mat_r / col, rhs_r, rcond=None)[0] / col


@dataclass
class CommonDenominatorFit:
    """A common-denominator rational fit H_i(s) = B_i(s) / A(s) over one band.

    Polynomials are in the scaled variable s / omega_c (highest power first); poles in rad/s.
    ``residual`` is the weighted relative RMS misfit; ``cost``, ``iterations`` and
    ``n_reflected`` are those of the output-error refinement (one output only).
    """

    omega_c: float
    a: np.ndarray  # denominator, monic, highest power first
    b: np.ndarray  # numerators, shape (n_out, n_b)
    poles: np.ndarray
    freq: np.ndarray
    residual: float
    cost: float = float("nan")
    iterations: int = 0
    n_reflected: int = 0
    notes: list[str] = field(default_factory=list)

    def evaluate(self, freq_hz) -> np.ndarray:
        """The fitted FRFs (n_out, n_f) at ``freq_hz`` (Hz)."""
        s = 2j * np.pi * np.asarray(freq_hz) / self.omega_c
        den = np.polyval(self.a, s)
        return np.array([np.polyval(bi, s) for bi in self.b]) / den[None, :]

    def residues(self, pole: complex) -> np.ndarray:
        """Residue of every output at ``pole`` (rad/s), in the scaled variable."""
        p = pole / self.omega_c
        da = np.polyval(np.polyder(self.a), p)
        return np.array([np.polyval(bi, p) for bi in self.b]) / da


@dataclass(frozen=True)
class OutputErrorRefinement:
    """Damped Gauss-Newton on the output error after the linear fit (one output).

    ``iterations``: most Gauss-Newton iterations (0: the linearised solution only);
    ``stable``: reflect right-half-plane poles of the linear fit into the left half-plane and
    reject steps that would make the denominator unstable.
    """

    iterations: int = 30
    stable: bool = True


def fit_rational_fraction(
    freq_hz,
    h,
    row_weight=None,
    *,
    orders: tuple[int, int] = (2, 2),
    omega_ref: float | None = None,
    sk_iterations: int = 7,
    solver: str = "normal",
    refine: OutputErrorRefinement | None = None,
) -> CommonDenominatorFit:
    """Fit H_i(s) = B_i(s) / A(s) with one monic denominator for all outputs.

    Levy's linearisation B_i(s_k) - H_ik A(s_k) = 0 is solved in weighted least squares;
    Sanathanan-Koerner iterations divide by the previous |A(s_k)| so that the misfit
    minimised tends to the true output error |H - B/A| (:func:`levy_sk`). Numerators of the
    denominator's order let a constant and slowly varying background from out-of-band modes
    be absorbed. With ``refine``, Levenberg-Marquardt damped Gauss-Newton (Dennis & Schnabel
    1983, as in ``invfreqs``) then minimises sum |r (B/A - H)|^2 itself: a step is accepted
    only when it lowers the cost (and, with ``refine.stable``, keeps A stable).

    Parameters
    ----------
    freq_hz : ndarray (n_f,)
        Frequencies of the band, Hz.
    h : ndarray, complex (n_f,) or (n_out, n_f)
        Measured FRFs; non-finite values get weight 0.
    row_weight : ndarray (n_out, n_f), optional
        Non-negative weight r of each equation (e.g. the coherence; the square root of a
        least-squares weight). Default 1.
    orders : (nb, na)
        Numerator and denominator degrees (default one mode: (2, 2)).
    omega_ref : float, optional
        Normalisation of s = j w / omega_ref, rad/s (default 2 pi times the mean frequency).
    sk_iterations : int
        Sanathanan-Koerner re-weightings after the first Levy solve.
    solver : {"normal", "svd"}
        Least-squares solver of :func:`levy_sk`.
    refine : OutputErrorRefinement, optional
        Output-error refinement and stability guard (one output only).

    Returns
    -------
    CommonDenominatorFit

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.rational import fit_rational_fraction
    >>> f = np.linspace(0.8, 1.2, 50)
    >>> s = 2j * np.pi * f
    >>> h = 1 / (s**2 + 2 * 0.02 * 2 * np.pi * s + (2 * np.pi) ** 2)
    >>> fit = fit_rational_fraction(f, h)
    >>> pole = fit.poles[np.argmax(fit.poles.imag)]
    >>> round(float(abs(pole)) / (2 * np.pi), 6), round(float(-pole.real / abs(pole)), 6)
    (1.0, 0.02)
    """
    freq = np.asarray(freq_hz, dtype=float)
    h = np.atleast_2d(np.asarray(h, dtype=complex))
    n_out, n_f = h.shape
    w = np.ones_like(h, dtype=float) if row_weight is None else np.atleast_2d(
        row_weight).astype(float)
    w = np.where(np.isfinite(h), w, 0.0)
    h = np.nan_to_num(h)
    nb, na = (int(n) for n in orders)
    if nb < 0 or na < 0:
        raise InputError(f"`orders` {nb}/{na}: expected degrees >= 0")
    if 2 * n_f * n_out < n_out * (nb + 1) + na:
        raise InputError(f"rational fit: {n_f} frequency bins are too few for orders {nb}/{na}")
    if refine is not None and n_out != 1:
        raise InputError(f"`refine`: the output-error refinement fits one output, not {n_out}")
    omega_c = 2 * np.pi * float(np.mean(freq)) if omega_ref is None else float(omega_ref)
    s = 2j * np.pi * freq / omega_c
    b, a = levy_sk(s, h, w, nb, na, sk_iterations=max(sk_iterations, 0), solver=solver)
    cost, iterations, n_reflected = float("nan"), 0, 0
    if refine is not None:
        b1, a, cost, iterations, n_reflected = _refine_output_error(s, h[0], w[0], b[0], a, nb,
                                                                    na, refine)
        b = b1[None, :]
    fit = CommonDenominatorFit(omega_c=omega_c, a=a, b=b, poles=np.roots(a) * omega_c,
                               freq=freq, residual=np.nan, cost=cost, iterations=iterations,
                               n_reflected=n_reflected)
    model = fit.evaluate(freq)
    fit.residual = float(
        np.sqrt(np.sum(w * np.abs(h - model) ** 2) / max(np.sum(w * np.abs(h) ** 2), 1e-300))
    )
    return fit


def _reflect_unstable(den: np.ndarray) -> tuple[np.ndarray, int]:
    """Mirror right-half-plane roots of a monic polynomial to the left half-plane."""
    roots = np.roots(den)
    bad = roots.real >= 0
    if not np.any(bad):
        return den, 0
    # Roots on the imaginary axis are pushed slightly left too, so the result is strictly stable.
    fixed = np.where(bad, -np.abs(roots.real) - 1e-6 * np.maximum(np.abs(roots), 1e-6)
                     + 1j * roots.imag, roots)
    return np.real(np.poly(fixed)) * den[0], int(np.sum(bad))


def _refine_output_error(s, h_b, sqw, b_lin, a, nb: int, na: int,
                         refine: OutputErrorRefinement):
    """Stability guard and Levenberg-Marquardt on r = sqw (B/A - H), one output.

    Returns the numerator, the denominator, the final cost, the iterations taken and the
    number of poles the guard reflected.
    """
    vb = s[:, None] ** np.arange(nb, -1, -1)
    va = s[:, None] ** np.arange(na - 1, -1, -1)
    stable = refine.stable

    def unpack(theta):
        b = theta[: nb + 1]
        a = np.concatenate(([1.0], theta[nb + 1:]))
        return b, a

    def cost_of(theta):
        b, a = unpack(theta)
        r = sqw * (np.polyval(b, s) / np.polyval(a, s) - h_b)
        return float(np.sum(np.abs(r) ** 2)), r

    theta = np.concatenate([b_lin, a[1:]])
    b, a = unpack(theta)
    n_reflected = 0
    if stable and na > 0:
        a, n_reflected = _reflect_unstable(a)
        # Re-solve B for the reflected A (linear in B): the best numerator for these poles.
        if n_reflected:
            ab = np.polyval(a, s)
            m = vb / ab[:, None] * sqw[:, None]
            rhs = h_b * sqw
            bsol, *_ = np.linalg.lstsq(np.vstack([m.real, m.imag]),
                                       np.concatenate([rhs.real, rhs.imag]), rcond=None)
            b = bsol
        theta = np.concatenate([b, a[1:]])

    cost, r = cost_of(theta)
    lam = 1e-3
    it_done = 0
    for it in range(refine.iterations):
        b, a = unpack(theta)
        bs, as_ = np.polyval(b, s), np.polyval(a, s)
        jac = np.hstack([vb / as_[:, None], -(bs / as_**2)[:, None] * va]) * sqw[:, None]
        j_ri = np.vstack([jac.real, jac.imag])
        r_ri = np.concatenate([r.real, r.imag])
        jtj = j_ri.T @ j_ri
        g = j_ri.T @ r_ri
        diag = np.maximum(np.diag(jtj), 1e-30)
        improved = False
        for _ in range(30):
            try:
                step = np.linalg.solve(jtj + lam * np.diag(diag), -g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            trial = theta + step
            new_cost, new_r = cost_of(trial)
            ok = np.isfinite(new_cost) and new_cost < cost
            if ok and stable and na > 0:
                ok = bool(np.all(np.roots(unpack(trial)[1]).real < 0))
            if ok:
                improved = True
                rel = (cost - new_cost) / max(cost, 1e-300)
                theta, cost, r = trial, new_cost, new_r
                lam = max(lam / 3, 1e-12)
                break
            lam *= 4
        it_done = it + 1
        if not improved or rel < 1e-12:
            break
    b, a = unpack(theta)
    return b, a, cost, it_done, n_reflected
