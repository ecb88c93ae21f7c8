"""Modal form: the same numbers as the state-space path, classical and non-classical damping, the
free exciter mass (a double integrator) handled exactly, and a fallback where it is not exact."""

import numpy as np
import pytest

from shakerdesign.drive.filters import BandLimit
from shakerdesign.drive.inverse import DesignOptions, design_command
from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciters import ATMD, HMD, LMS
from shakerdesign.model.modal import foh_integrals, foh_matrices, modal_form
from shakerdesign.model.plant import StateSpacePlant, building_plant
from tests.conftest import shared

OMEGA = np.geomspace(0.01, 200.0, 400)  # rad/s: below, across and above the chain's modes
DT = 0.01


def damped_chain(n=4, classical=True):
    model = shear_building(np.full(n, 1.0e4) * (1 + 0.1 * np.arange(n)), np.full(n, 2.0e7))
    C = rayleigh_damping(model, 0.02)
    if not classical:
        # A viscous damper across the first storey only: C is no longer a combination of M and
        # K, the modes are complex and the undamped mode shapes do not decouple C.
        C = C.copy()
        C[0, 0] += 4.0e4
    return model.with_damping(C)


def stiff_chain():
    """Two very stiff, heavily damped storeys: real modes at −5.2e3 and −790 rad/s."""
    model = shear_building([1.0e4] * 4, [2.0e7, 2.0e7, 2.0e9, 2.0e10])
    return model.with_damping(rayleigh_damping(model, (0.02, 0.05)))


PLANTS = {
    "building under floor forces": lambda: building_plant(damped_chain()),
    "building under ground motion": lambda: building_plant(damped_chain(), load="ground"),
    "non-classical building": lambda: building_plant(damped_chain(classical=False)),
    "LMS": lambda: LMS(500.0, 4).couple(damped_chain()),
    "ATMD (non-classical)": lambda: ATMD(500.0, 4, freq_hz=1.4, damping_ratio=0.2).couple(
        damped_chain()),
    "HMD": lambda: HMD(500.0, 4).couple(damped_chain(classical=False)),
}


def assert_normwise(got, ref, tol, what):
    """Each output row within ``tol`` of its own largest value (a channel rolling off by 1e8
    above a resonance carries the rounding of its peak in its smallest values)."""
    for i in range(ref.shape[0]):
        scale = np.max(np.abs(ref[i][np.isfinite(ref[i])]))
        np.testing.assert_allclose(got[i], ref[i], rtol=tol, atol=tol * scale,
                                   err_msg=f"{what}, row {i}")


@pytest.mark.parametrize("name", list(PLANTS))
def test_modal_and_state_space_frequency_responses_agree_to_1e10(name):
    plant = PLANTS[name]()
    assert plant.modal() is not None, "these models all have an exact modal form"
    ref = plant.with_kernel("state_space")
    assert_normwise(plant.frequency_response(OMEGA), ref.frequency_response(OMEGA), 1e-10,
                    f"{name}, continuous")
    d, d_ref = plant.discretize(DT), ref.discretize(DT)
    assert_normwise(d.frequency_response(OMEGA), d_ref.frequency_response(OMEGA), 1e-10,
                    f"{name}, discrete")


# dt = 0.1 s puts the chain's top modes (to 56 rad/s) above Nyquist: e^{λh} wraps past π and a
# pair's upper member no longer has Im μ > 0.
@pytest.mark.parametrize("dt", [DT, 0.1])
@pytest.mark.parametrize("name", list(PLANTS))
def test_modal_and_state_space_simulations_agree_to_1e10(name, dt):
    plant = PLANTS[name]()
    u = np.random.default_rng(7).standard_normal((len(plant.inputs), 1500))  # u[0] != 0
    y = plant.discretize(dt).simulate(u)
    y_ref = plant.with_kernel("state_space").discretize(dt).simulate(u)
    # Both are the exact FOH response from rest; they differ by rounding only (measured 3e-13 of
    # each output's peak at most, the ATMD's).
    for i, out in enumerate(plant.outputs):
        np.testing.assert_allclose(y[i], y_ref[i], rtol=0,
                                   atol=1e-10 * np.max(np.abs(y_ref[i])), err_msg=out)


def test_modes_that_forget_their_past_within_a_step_agree_as_feedthrough():
    # At h = 0.1 s, e^{λh} = e^{-520} and e^{-79} for the two stiff real modes: below 1e-18,
    # memoryless (two feedthrough matrices, no recursion). The discrete model must not notice.
    plant = LMS(500.0, 4).couple(stiff_chain())
    d, d_ref = plant.discretize(0.1), plant.with_kernel("state_space").discretize(0.1)
    assert d.modal.memoryless.sum() == 2
    omega = np.linspace(0.01, np.pi / 0.1, 300)
    assert_normwise(d.frequency_response(omega), d_ref.frequency_response(omega), 1e-10,
                    "stiff chain, discrete")
    u = np.random.default_rng(0).standard_normal((1, 800))  # u[0] != 0: q_0 = 0 matters
    y, y_ref = d.simulate(u), d_ref.simulate(u)
    for i, out in enumerate(plant.outputs):
        # measured 1.4e-11 of the peak (the stiff storeys' rounding)
        np.testing.assert_allclose(y[i], y_ref[i], rtol=0,
                                   atol=1e-10 * np.max(np.abs(y_ref[i])), err_msg=out)


def test_selected_outputs_are_the_same_rows_of_the_full_simulation():
    plant = LMS(500.0, 4).couple(damped_chain()).discretize(DT)
    u = np.random.default_rng(1).standard_normal((1, 400))
    names = ["stroke", "acceleration:2", "displacement:4"]
    full = plant.simulate(u)
    np.testing.assert_array_equal(plant.simulate(u, outputs=names), full[plant.rows(names)])
    ref = plant.with_kernel("state_space")
    np.testing.assert_array_equal(ref.simulate(u, outputs=names), ref.simulate(u)[ref.rows(names)])


def test_lms_mass_is_a_nilpotent_block_moved_exactly_by_a_constant_force():
    # The free LMS mass is a double integrator (a Jordan block at 0 rad/s): no eigenvector
    # basis, so it is kept as its own nilpotent block. Under a constant force F from rest its
    # displacement is F t²/(2m) exactly (FOH is exact for a piecewise-linear input).
    model, m, force = damped_chain(), 500.0, 1.0e3
    plant = LMS(m, 4).couple(model)
    blocks = plant.modal().nilpotent
    assert len(blocks) == 1 and blocks[0].states.size == 2
    n = 2000
    y = plant.discretize(DT).simulate(np.full((1, n), force),
                                      outputs=["stroke", "displacement:4"])
    t = np.arange(n) * DT
    exact = force * t**2 / (2 * m)  # 4e4 m after 20 s: the drift of an unbounded mass
    np.testing.assert_allclose(y[0] + y[1], exact, rtol=1e-12, atol=1e-12 * exact.max())


def test_nilpotent_block_frequency_response_is_the_double_integrator():
    # Stroke of an LMS on a rigid-enough building: −1/(m ω²) from the mass plus the floor's part.
    plant = LMS(500.0, 3).couple(damped_chain())
    T = plant.frequency_response(OMEGA, outputs=["stroke", "displacement:3"])[:, 0, :]
    np.testing.assert_allclose(T[0] + T[1], -1.0 / (500.0 * OMEGA**2), rtol=1e-12)


def test_defective_block_that_is_not_a_rigid_body_falls_back_to_the_state_space_path():
    # A Jordan block at −1 rad/s: no eigenvector basis and not nilpotent, so no modal form.
    A = np.array([[-1.0, 1.0], [0.0, -1.0]])
    assert modal_form(A) is None
    plant = StateSpacePlant(A, np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1)),
                            ["u"], ["x1", "x2"])
    assert plant.modal() is None
    T = plant.frequency_response(OMEGA)[:, 0, :]
    s = 1j * OMEGA
    np.testing.assert_allclose(T[0], 1 / (s + 1) ** 2, rtol=1e-12)
    np.testing.assert_allclose(T[1], 1 / (s + 1), rtol=1e-12)
    u = np.ones((1, 300))
    y = plant.discretize(DT).simulate(u)
    t = np.arange(300) * DT
    np.testing.assert_allclose(y[1], 1 - np.exp(-t), rtol=0, atol=1e-12)  # step, from rest


@pytest.mark.parametrize("x", [0.0, 1e-6j, -1e-3 + 0.2j, 0.4999j, 0.5001j, -0.3 + 2.0j, -40.0])
def test_foh_integrals_are_the_blocks_of_the_matrix_exponential(x):
    # φ₁, φ₂ against the FOH block exponential of the scalar system ẋ = λx + u with λh = x.
    phi1, phi2 = foh_integrals(np.array([x]))
    lam = complex(x) / DT
    # expm of the real 2x2 form of λ gives the integrals of e^{λτ} as its first column.
    A = np.array([[lam.real, -lam.imag], [lam.imag, lam.real]])
    _, g1, g2 = foh_matrices(A, np.array([[1.0], [0.0]]), DT)
    np.testing.assert_allclose(DT * phi1[0], g1[0, 0] + 1j * g1[1, 0], rtol=1e-13)
    np.testing.assert_allclose(DT * phi2[0], g2[0, 0] + 1j * g2[1, 0], rtol=1e-13)


@pytest.mark.parametrize("exciter", [LMS(500.0, 4), ATMD(500.0, 4, freq_hz=1.4), HMD(500.0, 4)])
def test_design_command_is_the_same_with_either_kernel(exciter):
    model = damped_chain(classical=False)
    fs = 1 / DT
    rng = np.random.default_rng(3)
    load = rng.standard_normal((4, 1500)) * 1e3
    load[:, :200] *= np.linspace(0, 1, 200)
    target = building_plant(model).discretize(DT)
    padded = np.concatenate([load, np.zeros((4, 200))], axis=1)
    y = target.simulate(padded, outputs=["acceleration:4"])
    commands = []
    for kernel in ("auto", "state_space"):
        plant = exciter.couple(model).with_kernel(kernel).discretize(DT)
        d = design_command(plant, y[:, :1500], y[:, 1500:], DesignOptions(
            targets=["acceleration:4"], fs=fs, bands=[[60.0, 70.0]],
            band_limit=BandLimit.from_hz(1.0, None), envelope_s=(1.0, 2.0),
            command_unit=exciter.command_unit))
        commands.append(d.command)
    a, b = commands
    assert a.size == b.size
    # Command to floor acceleration vanishes at 0 rad/s (to fourth order for the ATMD, whose
    # spring cancels the actuator's reaction there): the inverse amplifies either path's rounding
    # where |T| is small, so the high-pass edge sits at 1 Hz (measured difference: 1e-12 of the
    # peak for the LMS and HMD, 1.2e-11 for the ATMD; with the edge at 0.3 Hz, 2.9e-10 for it).
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.max(np.abs(b)))


# The 76-story model's own data limit the agreement: |λ| spans 1 to 3.1e4 rad/s, so the stiffness
# terms of A (~1e9) carry rounding of ~2e-16 · (3.1e4)² relative to the first mode's: the Schur
# path and a plain dense solve of (sI − A) differ from each other by 1.6e-8 on the same grid.
# Modal and state-space paths agree to that level (measured 4e-8 normwise), not to 1e-10.
@pytest.mark.slow
def test_benchmark76_lms_modal_and_state_space_paths_agree_to_the_models_conditioning():
    from shakerdesign.benchmark76.model import load_benchmark76

    model = load_benchmark76(shared("benchmark76", "76dof_MKC_matrix.mat"))
    plant = LMS(500e3, 76).couple(model)
    modes = plant.modal()
    assert modes is not None and len(modes.nilpotent) == 1 and modes.eigenvalues.size == 152
    ref = plant.with_kernel("state_space")
    # The design grid's range at 10 Hz, without ω = 0, where the state-space path gives NaN for
    # every output once the stroke (which sees the free mass's pole at z = 1) is selected.
    omega = np.linspace(0.01, np.pi * 10, 301)
    names = ["acceleration:75", "displacement:1", "stroke", "acceleration:76"]
    d, d_ref = plant.discretize(0.1), ref.discretize(0.1)
    assert_normwise(d.frequency_response(omega, outputs=names),
                    d_ref.frequency_response(omega, outputs=names), 2e-7, "benchmark76")
    u = np.random.default_rng(0).standard_normal((1, 1200)) * 1e5
    u[:, 0] = 0.0
    y, y_ref = d.simulate(u, outputs=names), d_ref.simulate(u, outputs=names)
    for i, out in enumerate(names):
        np.testing.assert_allclose(y[i], y_ref[i], rtol=0, atol=2e-7 * np.abs(y_ref[i]).max(),
                                   err_msg=out)


@pytest.mark.parametrize("exciter", [LMS(500.0, 4), ATMD(500.0, 4, freq_hz=1.4), HMD(500.0, 4)])
def test_whole_design_and_verification_are_the_same_on_either_kernel(exciter, monkeypatch):
    # run_design end to end (target response, proposed bands, command, every floor's errors),
    # once as shipped and once with every plant forced onto the state-space path. Measured:
    # commands 4.5e-13 of the peak apart (LMS, HMD), 3.6e-11 (ATMD); errors 1e-13 .. 3e-11.
    from shakerdesign.loads.groundmotion import kanai_tajimi
    from shakerdesign.model.plant import DiscretePlant
    from shakerdesign.pipeline.run import run_design

    model = damped_chain(classical=False)
    load = kanai_tajimi(15.0, 100.0, pga=2.0, seed=5)
    kwargs = dict(bands="auto", band_limit_hz=(1.0, None), envelope_s=(1.0, 2.0))
    ours = run_design(model, exciter, load, ["4:acceleration"], **kwargs)
    monkeypatch.setattr(StateSpacePlant, "modal", lambda self: None)
    monkeypatch.setattr(DiscretePlant, "_modal", lambda self: None)
    ref = run_design(model, exciter, load, ["4:acceleration"], **kwargs)
    assert ref.exciter_plant._modal() is None
    # the same zeros (one pencil), the same poles to rounding: the same notches
    np.testing.assert_allclose(ours.design.bands_rad_s, ref.design.bands_rad_s, rtol=1e-12)
    a, b = ours.design.command, ref.design.command
    assert a.size == b.size
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())
    np.testing.assert_allclose(ours.response_command, ref.response_command, rtol=0,
                               atol=1e-10 * np.abs(ref.response_command).max())
    for mine, theirs in zip(ours.errors.rows, ref.errors.rows, strict=True):
        for key in ("e_t", "e_f", "rel_rms"):
            assert mine[key] == pytest.approx(theirs[key], rel=1e-9, abs=1e-15), (mine, key)
