"""Modal form of a state-space model where it is exact: frequency responses and FOH simulation.

A state matrix with a complete, well-conditioned set of eigenvectors, A = V Λ V⁻¹, decouples into
first-order modes q̇_i = λ_i q_i + β_iᵀ u, complex for an underdamped pair, whatever the damping:
classical or not, the eigenvectors of the first-order form (Eq. 3.1 / 3.19) are those of the
quadratic eigenproblem of M, C, K. The frequency response (Eq. 3.2 / 3.20)

    T(s) = Σ_i c_i β_iᵀ / (s − λ_i) + D,        c_i = C v_i,  β_iᵀ = w_iᵀ B  (w_iᵀ rows of V⁻¹)

then costs O(n) per frequency and channel instead of an n×n solve, and the exact first-order-hold
(FOH) discretisation is scalar per mode: with h the step and x = λ h,

    q_{k+1} = μ q_k + h (φ₁(x) − φ₂(x)) p_k + h φ₂(x) p_{k+1},    μ = eˣ,  p = βᵀ u,
    φ₁(x) = (eˣ − 1)/x,   φ₂(x) = (eˣ − 1 − x)/x²,

the same numbers as the block exponential of ``scipy.signal.cont2discrete(..., method="foh")``,
started from rest (q_0 = 0); each mode is one first-order ``scipy.signal.lfilter`` pass and every
output comes from the same pass (y = Re Σ c_i q_i + D u).

A stiff, heavily damped mode (a real eigenvalue of −5e3 rad/s, say) has |μ| below
:data:`MEMORYLESS_MU` at the sampling step: it forgets its past within one step, q_k = a p_{k−1}
+ g p_k to rounding, and all such modes fold into two feedthrough matrices (of u_k and u_{k−1})
instead of recursions and frequency-response terms.

An exciter mass held only by its actuator (LMS, HMD) is a rigid body: a double integrator, a Jordan
block at 0 rad/s with no eigenvector basis. Its states form a component of A of their own (no floor
state depends on them, they depend on no floor state) and that component is nilpotent (A_b^r = 0).
It is kept in state-space form and handled exactly: with Φ = e^{A_b h} = I + N (N nilpotent too),
the recursion x_{k+1} = Φ x_k + f_k from x_0 = 0 is x = Σ_j N^j S^{j+1} f, S the exclusive
cumulative sum over time, and its frequency response is Σ_j C_b A_b^j B_b / s^{j+1}.

Where neither holds (a defective block that is not nilpotent, an eigenvector basis with a
condition number above :data:`BASIS_COND_MAX`), :func:`modal_form` returns None and the callers
keep the state-space path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

#: Largest condition number ‖V‖₁‖V⁻¹‖₁ accepted for an eigenvector basis: its rounding, about
#: 2e-16 times it, reaches every result. A Jordan block gives ~1e16; the 76-story benchmark 7e5.
BASIS_COND_MAX = 1e8
#: A discrete mode with |μ| below this forgets its past within one step: dropping μ q_{k−1} from
#: q_k changes it by less than 1e-18 of its peak, far under rounding, so it is memoryless,
#: q_k = a p_{k−1} + g p_k, and all such modes fold into two feedthrough matrices. (Stiff,
#: heavily damped modes: 94 of the 76-story model's 152 at 10 Hz.)
MEMORYLESS_MU = 1e-18
#: Largest component tried as a nilpotent (rigid-body) block.
MAX_NILPOTENT = 8


@dataclass
class NilpotentBlock:
    """States ``states`` of A forming a nilpotent component ``A_block`` (a rigid body)."""

    states: np.ndarray
    A_block: np.ndarray

    @property
    def powers(self) -> list[np.ndarray]:
        """A_b^0 … A_b^{r−1} (the higher powers vanish)."""
        out = [np.eye(self.states.size)]
        for _ in range(1, self.states.size):
            out.append(out[-1] @ self.A_block)
        return out


@dataclass
class ModalForm:
    """A = V Λ V⁻¹ on its diagonalisable components, plus nilpotent (rigid-body) blocks.

    ``right`` (n, r) holds the eigenvectors v_i in the full state (zero outside their component),
    ``left`` (r, n) the matching rows of V⁻¹, ``eigenvalues`` (r,) the λ_i, rad/s.
    """

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    nilpotent: list[NilpotentBlock]
    n_states: int
    components: list[np.ndarray]  # state indices of each diagonalisable component
    mode_component: np.ndarray  # (r,) the component of each mode

    def poles(self) -> np.ndarray:
        """All eigenvalues of A, rad/s (a rigid body's at exactly 0)."""
        zeros = np.zeros(sum(b.states.size for b in self.nilpotent), dtype=complex)
        return np.concatenate([self.eigenvalues, zeros])

    def frequency_response(self, B, C, D, s: np.ndarray) -> np.ndarray:
        """C (sI − A)⁻¹ B + D for every complex frequency ``s``, shape (p, m, len(s))."""
        s = np.asarray(s, dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            kernel = 1.0 / (s[None, :] - self.eigenvalues[:, None])
            out = _modal_sum(C @ self.right, self.left @ B, kernel)
            for block in self.nilpotent:
                Cb, Bb = C[:, block.states], B[block.states]
                for j, power in enumerate(block.powers):
                    gain = Cb @ power @ Bb
                    if np.any(gain != 0):
                        out = out + gain[:, :, None] * (s ** -(j + 1))[None, None, :]
        return out + D[:, :, None]

    def restrict(self, states) -> ModalForm | None:
        """The modal form of A[states, states], when ``states`` is a union of whole components
        (else None: the sub-block mixes modes and needs its own decomposition)."""
        states = np.asarray(states)
        keep = np.zeros(self.n_states, dtype=bool)
        keep[states] = True
        position = -np.ones(self.n_states, dtype=int)
        position[states] = np.arange(states.size)
        modes: list[np.ndarray] = []
        components: list[np.ndarray] = []
        mode_component: list[np.ndarray] = []
        for label, comp in enumerate(self.components):
            hits = keep[comp]
            if hits.any() and not hits.all():
                return None
            if hits.all():
                cols = np.nonzero(self.mode_component == label)[0]
                modes.append(cols)
                mode_component.append(np.full(cols.size, len(components)))
                components.append(position[comp])
        blocks = []
        for block in self.nilpotent:
            hits = keep[block.states]
            if hits.any() and not hits.all():
                return None
            if hits.all():
                blocks.append(NilpotentBlock(position[block.states], block.A_block))
        cols = np.concatenate(modes) if modes else np.zeros(0, dtype=int)
        labels = np.concatenate(mode_component) if modes else np.zeros(0, dtype=int)
        return ModalForm(self.eigenvalues[cols], self.right[np.ix_(states, cols)],
                         self.left[np.ix_(cols, states)], blocks, int(states.size), components,
                         labels)

    def discretize(self, B, C, D, dt: float) -> DiscreteModalForm:
        """The exact FOH discretisation at step ``dt`` (s) of (A, B, C, D) in modal form."""
        x = self.eigenvalues * dt
        phi1, phi2 = foh_integrals(x)
        blocks = []
        for block in self.nilpotent:
            Phi, gamma1, gamma2 = foh_matrices(block.A_block, B[block.states], dt)
            nil = Phi - np.eye(block.states.size)
            powers = [np.eye(block.states.size)]
            for _ in range(1, block.states.size):
                powers.append(powers[-1] @ nil)
            blocks.append(_DiscreteBlock(C[:, block.states], powers, gamma1 - gamma2, gamma2))
        return DiscreteModalForm(np.exp(x), dt * (phi1 - phi2), dt * phi2, C @ self.right,
                                 self.left @ B, np.asarray(D, dtype=float), blocks, float(dt),
                                 self.eigenvalues.imag > 0, self.eigenvalues.imag == 0,
                                 np.abs(np.exp(x)) < MEMORYLESS_MU)


def _modal_sum(c: np.ndarray, beta: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Σ_i c[p, i] β[i, m] kernel[i, f] → (p, m, f), one matrix product per input."""
    p, m = c.shape[0], beta.shape[1]
    out = np.empty((p, m, kernel.shape[1]), dtype=complex)
    for j in range(m):
        out[:, j, :] = (c * beta[:, j][None, :]) @ kernel
    return out


@dataclass
class _DiscreteBlock:
    """A nilpotent block discretised: x_{k+1} = (I + N) x_k + G₁ u_k + G₂ u_{k+1}."""

    C: np.ndarray  # (p, r) output rows on the block's states
    nil_powers: list[np.ndarray]  # N^0 … N^{r−1}
    g1: np.ndarray  # (r, m) Γ₁ − Γ₂
    g2: np.ndarray  # (r, m) Γ₂


@dataclass
class DiscreteModalForm:
    """The FOH-discretised modal form: per mode μ_i, a_i = h(φ₁ − φ₂), g_i = h φ₂ (see module)."""

    mu: np.ndarray
    a: np.ndarray
    g: np.ndarray
    c: np.ndarray  # (p, r) C v_i
    beta: np.ndarray  # (r, m) w_iᵀ B
    D: np.ndarray  # (p, m) continuous feedthrough (the x-form output y = C x + D u)
    blocks: list[_DiscreteBlock]
    dt: float
    upper: np.ndarray  # (r,) one mode of each conjugate pair (Im λ > 0; μ may wrap past π)
    real: np.ndarray  # (r,) real modes (Im λ = 0)
    memoryless: np.ndarray  # (r,) |μ| < MEMORYLESS_MU

    def _static(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S_g, S_a), (p, m): the memoryless modes' q_k = a p_{k−1} + g p_k summed into outputs,
        y_k += S_g u_k + S_a u_{k−1} (both members of each pair: the sums are real)."""
        s = self.memoryless
        cs, bs = c[:, s], self.beta[s]
        return ((cs * self.g[s]) @ bs).real, ((cs * self.a[s]) @ bs).real

    def frequency_response(self, omega, rows=None) -> np.ndarray:
        """T(e^{jωΔt}) for ω in rad/s, shape (p, m, nf): Σ c_i β_iᵀ (a_i + g_i z)/(z − μ_i) + D
        (the FOH recursion of each mode in the z-domain), plus the rigid-body blocks."""
        rows = slice(None) if rows is None else np.asarray(rows)
        z = np.exp(1j * np.asarray(omega, dtype=float) * self.dt)
        c = self.c[rows]
        dyn = ~self.memoryless
        mu, a, g, cd = self.mu[dyn], self.a[dyn], self.g[dyn], c[:, dyn]
        s_g, s_a = self._static(c)
        with np.errstate(divide="ignore", invalid="ignore"):
            # (a + g z)/(z − μ) = g + (a + g μ)/(z − μ): one reciprocal per mode and frequency;
            # a memoryless mode's is g + a/z
            kernel = 1.0 / (z[None, :] - mu[:, None])
            out = _modal_sum(cd * (a + g * mu)[None, :], self.beta[dyn], kernel)
            out += ((cd * g[None, :]) @ self.beta[dyn] + s_g)[:, :, None]
            out += s_a[:, :, None] / z
            for block in self.blocks:
                Cb = block.C[rows]
                for j, power in enumerate(block.nil_powers):
                    # (zI − Φ)⁻¹ = Σ_j N^j / (z − 1)^{j+1}
                    g1, g2 = Cb @ power @ block.g1, Cb @ power @ block.g2
                    if np.any(g1 != 0) or np.any(g2 != 0):
                        zk = (z - 1.0) ** -(j + 1)
                        out = out + (g1[:, :, None] + g2[:, :, None] * z) * zk
        return out + self.D[rows][:, :, None]

    def simulate(self, u: np.ndarray, rows=None) -> np.ndarray:
        """Outputs (p, N) from rest for inputs ``u`` (m, N): one first-order recursion per mode
        (a conjugate pair is one complex recursion, its partner the conjugate), all outputs from
        the same pass.

        The recursions write their real states (u_k and u_{k−1}, Re and Im of each pair, each
        real mode, the rigid-body states) into one array Z, and
        y = [D + S_g, S_a, 2 Re c, −2 Im c, c_real, C_b] Z is a single matrix product: one pass
        over the (p, N) result; the memoryless modes are the two feedthroughs S_g, S_a.
        """
        rows = slice(None) if rows is None else np.asarray(rows)
        u = np.ascontiguousarray(u, dtype=float)
        m, n_samples = u.shape
        c = self.c[rows]
        dyn = ~self.memoryless
        pairs = np.nonzero(self.upper & dyn)[0]  # one of each conjugate pair: twice its real part
        real = np.nonzero(self.real & dyn)[0]
        s_g, s_a = self._static(c)
        n_block = sum(b.g1.shape[0] for b in self.blocks)
        Z = np.empty((2 * m + 2 * pairs.size + real.size + n_block, n_samples))
        Z[:m] = u
        Z[m : 2 * m, 0] = 0.0  # u_{k−1}, from rest
        Z[m : 2 * m, 1:] = u[:, :-1]
        if m == 1:  # β folded into each filter's numerator: no modal-force array
            beta, p_pairs, p_real = self.beta[:, 0], None, None
        else:  # modal forces βᵀu of all modes in two matrix products
            bp, br = self.beta[pairs], self.beta[real]
            p_pairs = np.ascontiguousarray(bp.real) @ u + 1j * (np.ascontiguousarray(bp.imag) @ u)
            p_real = np.ascontiguousarray(br.real) @ u
        row = 2 * m
        for k, i in enumerate(pairs):
            if p_pairs is None:
                q = _foh_mode(self.g[i] * beta[i], self.a[i] * beta[i], self.mu[i], u[0])
            else:
                q = _foh_mode(self.g[i], self.a[i], self.mu[i], p_pairs[k])
            Z[row + k], Z[row + pairs.size + k] = q.real, q.imag
        row += 2 * pairs.size
        for k, i in enumerate(real):
            g, a, mu = self.g[i].real, self.a[i].real, self.mu[i].real
            if p_real is None:
                b = beta[i].real
                Z[row + k] = _foh_mode(g * b, a * b, mu, u[0])
            else:
                Z[row + k] = _foh_mode(g, a, mu, p_real[k])
        row += real.size
        out_cols = [self.D[rows] + s_g, s_a, 2.0 * c[:, pairs].real, -2.0 * c[:, pairs].imag,
                    c[:, real].real]
        for block in self.blocks:
            r = block.g1.shape[0]
            u_next = np.concatenate([u[:, 1:], np.zeros((m, 1))], axis=1)
            s = block.g1 @ u + block.g2 @ u_next
            x = np.zeros_like(s)
            for power in block.nil_powers:
                s = _exclusive_cumsum(s)
                x += power @ s
            Z[row : row + r] = x
            row += r
            out_cols.append(block.C[rows])
        y = np.ascontiguousarray(np.hstack(out_cols)) @ Z
        y[:, 0] -= s_g @ u[:, 0]  # the memoryless modes start from rest too: q_0 = 0
        return y


def _foh_mode(b0, b1, mu, p: np.ndarray) -> np.ndarray:
    """q_k = μ q_{k−1} + b₁ p_{k−1} + b₀ p_k from q_0 = 0 (b₀ = g, b₁ = a, scaled by β when p is
    the input itself): one ``lfilter`` pass, whose initial condition −b₀ p_0 cancels the first
    sample's feedthrough."""
    return sig.lfilter([b0, b1], [1.0, -mu], p, zi=[-b0 * p[0]])[0]


def _exclusive_cumsum(f: np.ndarray) -> np.ndarray:
    """S f: (S f)_k = Σ_{j<k} f_j along the last axis."""
    out = np.zeros_like(f)
    np.cumsum(f[..., :-1], axis=-1, out=out[..., 1:])
    return out


def foh_integrals(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """φ₁(x) = (eˣ − 1)/x and φ₂(x) = (eˣ − 1 − x)/x² (φ₁(0) = 1, φ₂(0) = ½), complex ``x``.

    Below |x| = ½ the closed forms cancel; there the Taylor series Σ x^k/(k+1)! and
    Σ x^k/(k+2)! are summed to 20 terms (the remainder is below 10⁻¹⁸ of the sum).
    """
    x = np.asarray(x, dtype=complex)
    small = np.abs(x) < 0.5
    with np.errstate(divide="ignore", invalid="ignore"):
        ex = np.exp(x)
        phi1 = (ex - 1.0) / x
        phi2 = (ex - 1.0 - x) / x**2
    xs = x[small]
    s1 = np.zeros_like(xs)
    s2 = np.zeros_like(xs)
    for k in range(20, -1, -1):  # Horner from the highest term
        s1 = s1 * xs + 1.0 / _factorial(k + 1)
        s2 = s2 * xs + 1.0 / _factorial(k + 2)
    phi1[small], phi2[small] = s1, s2
    return phi1, phi2


def _factorial(k: int) -> float:
    out = 1.0
    for i in range(2, k + 1):
        out *= i
    return out


def foh_matrices(A: np.ndarray, B: np.ndarray, dt: float):
    """(Φ, Γ₁, Γ₂) of the exact FOH discretisation: the blocks of one matrix exponential
    (the construction of ``scipy.signal.cont2discrete(..., method="foh")``)."""
    n, m = B.shape
    block = np.zeros((n + 2 * m, n + 2 * m))
    block[:n, :n] = A * dt
    block[:n, n : n + m] = B * dt
    block[n : n + m, n + m :] = np.eye(m)
    em = sla.expm(block)
    return em[:n, :n], em[:n, n : n + m], em[:n, n + m :]


def foh_step_matrices(A: np.ndarray, B: np.ndarray, dt: float):
    """(Φ, Γ₀, Γ₁) of one exact step with u linear over it: x(dt) = Φ x(0) + Γ₀ u(0) +
    Γ₁ u(dt) (:func:`foh_matrices` rearranged: Γ₀ = Γ₁' − Γ₂', Γ₁ = Γ₂')."""
    phi, gamma1, gamma2 = foh_matrices(A, B, dt)
    return phi, gamma1 - gamma2, gamma2


def _components(A: np.ndarray) -> list[np.ndarray]:
    """State indices of the connected components of A's structural (exact-zero) pattern."""
    from scipy.sparse.csgraph import connected_components

    pattern = (A != 0) | (A != 0).T
    count, labels = connected_components(pattern, directed=False)
    return [np.nonzero(labels == c)[0] for c in range(count)]


def _is_nilpotent(block: np.ndarray) -> bool:
    r = block.shape[0]
    if r > MAX_NILPOTENT:
        return False
    return not np.any(np.linalg.matrix_power(block, r))


def modal_form(A: np.ndarray) -> ModalForm | None:
    """The modal form of ``A`` (see the module doc), or None where it would not be exact."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    eigenvalues: list[np.ndarray] = []
    rights: list[tuple] = []
    lefts: list[np.ndarray] = []
    blocks: list[NilpotentBlock] = []
    components: list[np.ndarray] = []
    columns = 0
    for states in _components(A):
        sub = A[np.ix_(states, states)]
        if _is_nilpotent(sub):
            blocks.append(NilpotentBlock(states, sub))
            continue
        lam, V = np.linalg.eig(sub)
        try:
            W = np.linalg.inv(V)
        except np.linalg.LinAlgError:
            return None
        if np.linalg.norm(V, 1) * np.linalg.norm(W, 1) > BASIS_COND_MAX:
            return None  # defective or nearly so: the eigenvector basis is not exact enough
        eigenvalues.append(lam)
        components.append(states)
        rights.append((states, columns, V))
        lefts.append(W)
        columns += states.size
    right = np.zeros((n, columns), dtype=complex)
    left = np.zeros((columns, n), dtype=complex)
    for (states, start, V), W in zip(rights, lefts, strict=True):
        cols = np.arange(start, start + states.size)
        right[np.ix_(states, cols)] = V
        left[np.ix_(cols, states)] = W
    lam_all = np.concatenate(eigenvalues) if eigenvalues else np.zeros(0, dtype=complex)
    labels = np.concatenate([np.full(c.size, k) for k, c in enumerate(components)]) \
        if components else np.zeros(0, dtype=int)
    return ModalForm(lam_all, right, left, blocks, n, components, labels)
