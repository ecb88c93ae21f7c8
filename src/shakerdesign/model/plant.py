"""State-space models with named inputs and outputs, their frequency responses and simulation.

The building's equation of motion M ẍ + C ẋ + K x = L f (or = −M 1 ü_b for base excitation)
in first-order form (Eq. 3.1 / 3.19), with states z = [x; ẋ] (relative to the ground for base
excitation) and outputs named ``"<quantity>:<floor>"`` — ``displacement``, ``velocity`` (relative
to the ground) and ``acceleration`` (absolute; ask for it as ``absolute_acceleration`` too) —
plus exciter outputs (``stroke``, ``force``...). Users name a channel ``FLOOR:QUANTITY``
(:func:`channel_name`); :data:`QUANTITY_REFERENCE` says which frame each quantity is in.

Simulation uses the exact first-order-hold discretisation of the continuous model
(``scipy.signal.cont2discrete(..., method="foh")``): exact for inputs that vary linearly between
samples, which is what ``scipy.signal.lsim`` assumes too.

Two kernels compute the same numbers. Where the model has an exact modal form
(:mod:`shakerdesign.model.modal`: a well-conditioned eigenvector basis, plus nilpotent rigid-body
blocks such as a free exciter mass) frequency responses are modal sums and simulation is one
first-order recursion per mode, the decomposition computed once per model and shared by every
selection of outputs and inputs; elsewhere, and with ``kernel="state_space"`` (the reference),
they are complex-Schur back-substitutions and the FOH state recursion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from shakerdesign.core.errors import InputError
from shakerdesign.core.shared_work import shared
from shakerdesign.model.building import BuildingModel
from shakerdesign.model.modal import DiscreteModalForm, ModalForm, foh_matrices, modal_form

KERNELS = ("auto", "state_space")

QUANTITIES = ("displacement", "velocity", "acceleration", "relative_acceleration")
QUANTITY_UNITS = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s^2",
                  "relative_acceleration": "m/s^2"}


#: Which frame each floor quantity is measured in. Under a base excitation the states are
#: relative to the ground, and the acceleration output is the absolute one (the restoring
#: forces over the masses, Eq. 3.1, what a floor accelerometer reads); under a force load, and on
#: the fixed-base test building, ground and inertial frame coincide. ``relative_acceleration``
#: is the floor's acceleration relative to the ground, the absolute one less the ground's.
QUANTITY_REFERENCE = {"displacement": "relative to the ground",
                      "velocity": "relative to the ground", "acceleration": "absolute",
                      "relative_acceleration": "relative to the ground"}

#: Spellings a user may give for a quantity, beside its canonical name.
QUANTITY_ALIASES = {"absolute_acceleration": "acceleration",
                    "relative_displacement": "displacement", "relative_velocity": "velocity"}


#: What an exciter's command is, by its unit: an HMD's is the moving mass's absolute
#: acceleration (Eq. 3.19), an LMS's or ATMD's the actuator force, a DAQ's the drive voltage.
COMMAND_QUANTITIES = {"m/s^2": "moving-mass absolute acceleration", "N": "actuator force",
                      "V": "actuator drive voltage"}


def frames(command_unit: str | None = None) -> dict[str, str]:
    """The frame of every floor quantity and, given its unit, what the command is: the table a
    summary carries so that no acceleration is read in the wrong frame.

    Examples
    --------
    >>> from shakerdesign.model.plant import frames
    >>> frames("m/s^2")["command"], frames()["acceleration"]
    ('moving-mass absolute acceleration', 'absolute')
    """
    out = dict(QUANTITY_REFERENCE)
    if command_unit is not None:
        out["command"] = COMMAND_QUANTITIES.get(command_unit, f"command [{command_unit}]")
    return out


def channel_name(floor: int, quantity: str) -> str:
    """The one user-facing channel name, ``FLOOR:QUANTITY``, of targets, weights, summaries
    and file columns.

    Examples
    --------
    >>> from shakerdesign.model.plant import channel_name
    >>> channel_name(5, "acceleration")
    '5:acceleration'
    """
    return f"{int(floor)}:{quantity}"


def describe_quantity(quantity: str) -> str:
    """The quantity with its frame, for a label: ``absolute acceleration``, ``displacement
    relative to the ground``.

    Examples
    --------
    >>> from shakerdesign.model.plant import describe_quantity
    >>> describe_quantity("acceleration"), describe_quantity("displacement")
    ('absolute acceleration', 'displacement relative to the ground')
    >>> describe_quantity("relative_acceleration")
    'acceleration relative to the ground'
    """
    ref = QUANTITY_REFERENCE.get(quantity)
    if ref is None:
        return quantity
    if ref == "absolute":
        return f"{ref} {quantity}"
    return f"{quantity.removeprefix('relative_')} {ref}"


def output_name(floor: int, quantity: str) -> str:
    """The plant's internal row name ``quantity:floor`` (user-facing: :func:`channel_name`)."""
    return f"{quantity}:{int(floor)}"


def parse_output(name: str) -> tuple[int, str]:
    """``"5:acceleration"``, ``"acceleration:5"`` or ``"5:absolute_acceleration"`` → (5,
    "acceleration").

    Examples
    --------
    >>> from shakerdesign.model.plant import parse_output
    >>> parse_output("5:absolute_acceleration"), parse_output("displacement:3")
    ((5, 'acceleration'), (3, 'displacement'))
    """
    parts = str(name).split(":")
    if len(parts) == 2:
        a, b = (QUANTITY_ALIASES.get(p.strip(), p.strip()) for p in parts)
        if a in QUANTITIES and b.lstrip("-").isdigit():
            return int(b), a
        if b in QUANTITIES and a.lstrip("-").isdigit():
            return int(a), b
    raise InputError(f"target {name!r}: expected FLOOR:QUANTITY with QUANTITY one of "
                     f"{', '.join(QUANTITIES)} or absolute_acceleration (e.g. 5:acceleration, "
                     "the floor's absolute acceleration)")


def observed_states(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Indices of the states the outputs C can see, structurally (exact zeros of A and C).

    A rigid-body exciter mass (LMS, HMD) has states that no floor output depends on; dropping
    them before a frequency response avoids dividing by the pole at s = 0 (z = 1) they carry.
    """
    needed = np.any(C != 0, axis=0)
    while True:
        grown = needed | np.any(A[needed] != 0, axis=0)
        if np.array_equal(grown, needed):
            return np.nonzero(needed)[0]
        needed = grown


def pencil_zeros(A, B, C, D) -> np.ndarray:
    """Transmission zeros of a square system (continuous s or discrete z, whichever A is):
    the finite generalised eigenvalues of [[A, B], [C, D]] − λ [[I, 0], [0, 0]]."""
    n = A.shape[0]
    pencil_a = np.block([[A, B], [C, D]])
    pencil_b = np.zeros_like(pencil_a)
    pencil_b[:n, :n] = np.eye(n)
    z = sla.eigvals(pencil_a, pencil_b)
    return z[np.isfinite(z)]


def schur_freqresp(A, B, C, D, s: np.ndarray) -> np.ndarray:
    """C (sI − A)⁻¹ B + D for every s, shape (p, m, len(s)).

    A complex Schur form A = Z T Zᴴ turns each solve into one back-substitution, vectorised over
    all s: O(n³) once plus O(n² m) per frequency, and exact also for defective A (a rigid-body
    exciter mass gives a Jordan block) where an eigenvector basis would fail.

    Parameters
    ----------
    A, B, C, D : arrays
        The state-space matrices (continuous or discrete).
    s : (K,) complex array
        The Laplace variable jω (continuous) or z = e^{jωΔt} (discrete) at each frequency.

    Returns
    -------
    (n_outputs, n_inputs, K) complex array
    """
    keep = observed_states(A, C)
    A, B, C = A[np.ix_(keep, keep)], B[keep], C[:, keep]
    T, Z = sla.schur(np.asarray(A, dtype=complex), output="complex")
    Bt = Z.conj().T @ B
    Ct = C @ Z
    n, m = Bt.shape
    X = np.empty((n, m, s.size), dtype=complex)
    for j in range(n - 1, -1, -1):
        rhs = np.broadcast_to(Bt[j][:, None], (m, s.size)).astype(complex)
        if j + 1 < n:
            rhs = rhs + np.tensordot(T[j, j + 1 :], X[j + 1 :], axes=(0, 0))
        X[j] = rhs / (s - T[j, j])
    return np.einsum("pn,nmf->pmf", Ct, X) + D[:, :, None]


def dense_freqresp(A, B, C, D, s: np.ndarray) -> np.ndarray:
    """The straightforward baseline: one dense solve of (sI − A) X = B per frequency.

    Parameters
    ----------
    A, B, C, D : arrays
        The state-space matrices.
    s : (K,) complex array
        The Laplace variable at each frequency (jω).

    Returns
    -------
    (n_outputs, n_inputs, K) complex array
    """
    n = A.shape[0]
    out = np.empty((C.shape[0], B.shape[1], s.size), dtype=complex)
    eye = np.eye(n)
    for k, sk in enumerate(s):
        out[:, :, k] = C @ np.linalg.solve(sk * eye - A, B) + D
    return out


class _ModalCache:
    """The modal form of one state matrix, computed on first use and shared by the plants that
    have that matrix (every :meth:`StateSpacePlant.select` of one model)."""

    def __init__(self, value: ModalForm | None = None, done: bool = False):
        self.value, self.done = value, done

    def get(self, A: np.ndarray) -> ModalForm | None:
        if not self.done:
            # every case of a sweep on one model shares this decomposition (core.shared_work)
            self.value = shared("modal_form", (A,), lambda: modal_form(A))
            self.done = True
        return self.value


@dataclass
class StateSpacePlant:
    """Continuous LTI model ẋ = A x + B u, y = C x + D u with named inputs and outputs.

    ``kernel``: ``"auto"`` uses the modal form where it is exact, ``"state_space"`` always the
    state-space reference (see the module doc); both give the same numbers to rounding.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: list[str]
    outputs: list[str]
    input_units: dict = field(default_factory=dict)
    output_units: dict = field(default_factory=dict)
    kernel: str = "auto"
    _modes: _ModalCache = field(default_factory=_ModalCache, repr=False, compare=False)

    def __post_init__(self):
        if self.kernel not in KERNELS:
            raise InputError(f"kernel {self.kernel!r}: expected one of {KERNELS}")

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def modal(self) -> ModalForm | None:
        """The model's modal form, or None where it is not exact or the kernel is the
        state-space one."""
        return None if self.kernel == "state_space" else self._modes.get(self.A)

    def with_kernel(self, kernel: str) -> StateSpacePlant:
        """The same model computed with another kernel (``"auto"`` or ``"state_space"``)."""
        return StateSpacePlant(self.A, self.B, self.C, self.D, self.inputs, self.outputs,
                               self.input_units, self.output_units, kernel, self._modes)

    def _rows(self, outputs) -> list[int]:
        if outputs is None:
            return list(range(len(self.outputs)))
        rows = []
        for name in outputs:
            if name not in self.outputs:
                raise InputError(f"output {name!r} is not one of the model's outputs "
                                 f"({self.outputs[0]} ... {self.outputs[-1]})")
            rows.append(self.outputs.index(name))
        return rows

    def _cols(self, inputs) -> list[int]:
        if inputs is None:
            return list(range(len(self.inputs)))
        return [self.inputs.index(name) for name in inputs]

    def select(self, outputs=None, inputs=None) -> StateSpacePlant:
        """The same states with a subset of outputs and inputs."""
        r, c = self._rows(outputs), self._cols(inputs)
        return StateSpacePlant(
            self.A, self.B[:, c], self.C[r], self.D[np.ix_(r, c)],
            [self.inputs[i] for i in c], [self.outputs[i] for i in r],
            self.input_units, self.output_units, self.kernel, self._modes,
        )

    def frequency_response(self, omega, outputs=None, inputs=None) -> np.ndarray:
        """T(jω), shape (n_outputs, n_inputs, len(omega)); ω in rad/s (Eq. 3.2 / 3.20)."""
        sub = self.select(outputs, inputs)
        s = 1j * np.asarray(omega, dtype=float)

        def compute():
            modes = sub.modal()
            if modes is not None:
                return modes.frequency_response(sub.B, sub.C, sub.D, s)
            return schur_freqresp(sub.A, sub.B, sub.C, sub.D, s)

        return shared("frf", (sub.A, sub.B, sub.C, sub.D, s), compute, (sub.kernel,))

    def observed(self) -> StateSpacePlant:
        """The same input-output behaviour without the states no output depends on."""
        keep = observed_states(self.A, self.C)
        parent = self.modal()
        cache = _ModalCache()
        if parent is not None:
            sub = parent.restrict(keep)
            if sub is not None:
                cache = _ModalCache(sub, True)
        return StateSpacePlant(self.A[np.ix_(keep, keep)], self.B[keep], self.C[:, keep], self.D,
                               self.inputs, self.outputs, self.input_units, self.output_units,
                               self.kernel, cache)

    def zeros(self, output: str, input: str) -> np.ndarray:
        """Transmission zeros (rad/s, complex) of one channel: the finite generalised eigenvalues
        of the Rosenbrock pencil [[A, B], [C, D]] − s [[I, 0], [0, 0]], on the observed states
        (so an unobserved exciter mass adds no spurious zeros at the origin)."""
        sub = self.select([output], [input]).observed()
        return pencil_zeros(sub.A, sub.B, sub.C, sub.D)

    def poles(self) -> np.ndarray:
        """Eigenvalues of A, rad/s (from the modal form when there is one)."""
        modes = self.modal()
        return np.linalg.eigvals(self.A) if modes is None else modes.poles()

    def discretize(self, dt: float) -> DiscretePlant:
        """Exact first-order-hold discretisation at step ``dt`` (s).

        The same matrices as ``scipy.signal.cont2discrete(..., method="foh")``, whose state is
        ξ_k = x_k − Γ u_k; Γ is kept so that :meth:`DiscretePlant.simulate` can start from rest
        (x_0 = 0) also when the first input sample is not zero.
        """
        modes = self.modal()
        if modes is not None:
            # The modal kernel needs no state matrices: they are computed on first use only.
            return _LazyDiscretePlant(self, float(dt),
                                      modes.discretize(self.B, self.C, self.D, dt))
        phi, Bd, Dd, gamma2 = _foh_state_space(self, dt)
        return DiscretePlant(phi, Bd, self.C.copy(), Dd, float(dt), list(self.inputs),
                             list(self.outputs), self.input_units, self.output_units, gamma2,
                             self.kernel)

    def to_control(self):
        """The same model as a python-control ``StateSpace`` with named signals."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, inputs=self.inputs,
                          outputs=self.outputs)


def _foh_state_space(plant: StateSpacePlant, dt: float):
    """(Ad, Bd, Dd, Γ) of the FOH model in the ξ = x − Γ u form of ``cont2discrete``."""
    phi, gamma1, gamma2 = foh_matrices(plant.A, plant.B, dt)
    return phi, gamma1 - gamma2 + phi @ gamma2, plant.D + plant.C @ gamma2, gamma2


@dataclass
class DiscretePlant:
    """x[k+1] = Ad x[k] + Bd u[k], y[k] = Cd x[k] + Dd u[k] (FOH, so Dd ≠ 0 in general)."""

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    dt: float
    inputs: list[str]
    outputs: list[str]
    input_units: dict = field(default_factory=dict)
    output_units: dict = field(default_factory=dict)
    gamma: np.ndarray | None = None  # FOH state offset: ξ = x − Γ u
    kernel: str = "auto"
    modal: DiscreteModalForm | None = field(default=None, repr=False, compare=False)

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]

    def _modal(self) -> DiscreteModalForm | None:
        return None if self.kernel == "state_space" else self.modal

    def with_kernel(self, kernel: str) -> DiscretePlant:
        """The same discrete model computed with another kernel (``"auto"``/``"state_space"``)."""
        if kernel not in KERNELS:
            raise InputError(f"kernel {kernel!r}: expected one of {KERNELS}")
        return DiscretePlant(self.Ad, self.Bd, self.Cd, self.Dd, self.dt, self.inputs,
                             self.outputs, self.input_units, self.output_units, self.gamma,
                             kernel, self.modal)

    def rows(self, outputs) -> list[int]:
        return [self.outputs.index(o) for o in outputs]

    def frequency_response(self, omega, outputs=None) -> np.ndarray:
        """T(e^{jωdt}) for every ω (rad/s): the discrete model's own response, shape (p, m, nf)."""
        r = list(range(len(self.outputs))) if outputs is None else self.rows(outputs)
        omega = np.asarray(omega, dtype=float)

        def compute():
            modes = self._modal()
            if modes is not None:
                return modes.frequency_response(omega, r)
            z = np.exp(1j * omega * self.dt)
            return schur_freqresp(self.Ad, self.Bd, self.Cd[r], self.Dd[r], z)

        # the design grid's FRF, once per model in a sweep (core.shared_work)
        return shared("discrete_frf", (*self._content(), omega), compute,
                      (self.dt, self.kernel, self._modal() is not None, tuple(r)))

    def _content(self) -> tuple:
        """The arrays this model's responses depend on (with ``dt`` and the kernel)."""
        return self.Ad, self.Bd, self.Cd, self.Dd

    def simulate(self, u: np.ndarray, *, x0=None, return_state: bool = False, outputs=None):
        """Outputs (p, N) for inputs ``u`` (m, N), from rest (x = 0) unless ``x0`` is given.

        ``x0`` is the FOH state ξ_0; by default ξ_0 = −Γ u_0, i.e. the physical state is zero.
        ``outputs``: names of the rows to return, in that order (all by default); with the modal
        kernel only those are computed. From rest and without ``return_state`` the modal kernel
        runs one first-order recursion per mode; otherwise the FOH state recursion.
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        if u.shape[0] != len(self.inputs):
            raise InputError(f"simulate: {u.shape[0]} input rows for {len(self.inputs)} inputs")
        r = list(range(len(self.outputs))) if outputs is None else self.rows(outputs)
        modes = self._modal()
        if modes is not None and x0 is None and not return_state:
            return modes.simulate(u, None if outputs is None else r)
        n_samples = u.shape[1]
        drive = self.Bd @ u
        X = np.empty((self.n_states, n_samples))
        if x0 is not None:
            x = np.asarray(x0, dtype=float).copy()
        elif self.gamma is not None:
            x = -self.gamma @ u[:, 0]
        else:
            x = np.zeros(self.n_states)
        Ad = self.Ad
        for k in range(n_samples):
            X[:, k] = x
            x = Ad @ x + drive[:, k]
        y = self.Cd[r] @ X + self.Dd[r] @ u
        if return_state:
            return y, X, x
        return y


class _LazyDiscretePlant(DiscretePlant):
    """A :class:`DiscretePlant` with a modal form, whose FOH state-space matrices (one matrix
    exponential of the n + 2m block) are computed only if something asks for them."""

    def __init__(self, continuous: StateSpacePlant, dt: float, modal: DiscreteModalForm):
        self._continuous = continuous
        self._matrices: tuple | None = None
        self.Cd = continuous.C.copy()
        self.dt = dt
        self.inputs, self.outputs = list(continuous.inputs), list(continuous.outputs)
        self.input_units, self.output_units = continuous.input_units, continuous.output_units
        self.kernel = continuous.kernel
        self.modal = modal

    def _content(self) -> tuple:
        c = self._continuous  # the continuous model and dt fix the discrete one
        return c.A, c.B, self.Cd, c.D

    def _foh(self) -> tuple:
        if self._matrices is None:
            self._matrices = _foh_state_space(self._continuous, self.dt)
        return self._matrices

    @property
    def n_states(self) -> int:
        return self._continuous.n_states

    Ad = property(lambda self: self._foh()[0])
    Bd = property(lambda self: self._foh()[1])
    Dd = property(lambda self: self._foh()[2])
    gamma = property(lambda self: self._foh()[3])


def _floor_outputs(model: BuildingModel, M_inv: np.ndarray):
    """C rows for every floor's displacement, velocity, absolute acceleration (Eq. 3.1) and
    relative acceleration (the same rows: the ground term is in D, :func:`building_plant`)."""
    n = model.n_dofs
    eye = np.eye(n)
    zero = np.zeros((n, n))
    C_disp = np.hstack([eye, zero])
    C_vel = np.hstack([zero, eye])
    C_acc = np.hstack([-M_inv @ model.K, -M_inv @ model.C])
    names, rows = [], []
    for q, block in (("displacement", C_disp), ("velocity", C_vel), ("acceleration", C_acc),
                     ("relative_acceleration", C_acc)):
        for i, floor in enumerate(model.dofs):
            names.append(output_name(floor, q))
            rows.append(block[i])
    return names, np.array(rows)


def _require_damping(model: BuildingModel) -> None:
    if model.C is None:
        raise InputError("the model has no damping matrix C: give one, or build it with "
                         "rayleigh_damping/modal_damping")


def building_plant(model: BuildingModel, load: str = "force", floors=None) -> StateSpacePlant:
    """The bare building under its load (the target model of Eqs. 3.2 and 3.20).

    ``load="force"``: inputs ``"force:<floor>"`` (N) at ``floors`` (all by default), e.g. wind.
    ``load="ground"``: one input ``"ground"``, the ground acceleration (m/s²); displacements and
    velocities are then relative to the ground, ``acceleration`` absolute and
    ``relative_acceleration`` relative to the ground (the absolute less the ground's).

    Examples
    --------
    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    >>> plant = sd.building_plant(model, "ground")
    >>> plant.inputs, plant.n_states
    (['ground'], 4)
    """
    _require_damping(model)
    n = model.n_dofs
    M_inv = np.linalg.inv(model.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-M_inv @ model.K, -M_inv @ model.C]])
    names, C = _floor_outputs(model, M_inv)
    n_out = len(names)
    if load == "force":
        floors = list(model.dofs) if floors is None else [int(f) for f in floors]
        L = np.zeros((n, len(floors)))
        for j, f in enumerate(floors):
            L[model.index(f), j] = 1.0
        B = np.vstack([np.zeros((n, len(floors))), M_inv @ L])
        D = np.zeros((n_out, len(floors)))
        D[2 * n :] = np.vstack([M_inv @ L] * 2)  # accelerations respond directly to force
        inputs = [f"force:{f}" for f in floors]
        units = {name: "N" for name in inputs}
    elif load == "ground":
        # M ẍ_rel + C ẋ_rel + K x_rel = −M 1 ü_b ; ẍ_abs = ẍ_rel + ü_b = −M⁻¹(K x + C ẋ)
        B = np.vstack([np.zeros((n, 1)), -np.ones((n, 1))])
        D = np.zeros((n_out, 1))
        D[3 * n :] = -1.0  # ẍ_rel = ẍ_abs − ü_b
        inputs = ["ground"]
        units = {"ground": "m/s^2"}
    else:
        raise InputError(f"load type {load!r}: expected 'force' or 'ground'")
    out_units = {nm: QUANTITY_UNITS[nm.split(":")[0]] for nm in names}
    return StateSpacePlant(A, B, C, D, inputs, names, units, out_units)


def simulate_lsim(plant: StateSpacePlant, u: np.ndarray, dt: float) -> np.ndarray:
    """Baseline simulation with ``scipy.signal.lsim`` (linear interpolation of the input)."""
    u = np.atleast_2d(u)
    t = np.arange(u.shape[1]) * dt
    _, y, _ = sig.lsim((plant.A, plant.B, plant.C, plant.D), u.T, t, interp=True)
    return np.atleast_2d(y.T) if y.ndim > 1 else y[None, :]
