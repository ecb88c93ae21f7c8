"""Plants: Schur frequency response, FOH simulation, ground excitation, exciter coupling."""

import numpy as np
import pytest

from shakerdesign.model.building import rayleigh_damping, shear_building
from shakerdesign.model.exciters import ATMD, HMD, LMS
from shakerdesign.model.plant import building_plant, dense_freqresp, simulate_lsim


def damped_chain(n=4, m=1.0e4, k=2.0e7, zeta=0.02):
    model = shear_building(np.full(n, m) * (1 + 0.1 * np.arange(n)), np.full(n, k))
    return model.with_damping(rayleigh_damping(model, zeta))


# Frequencies from 0.01 to 200 rad/s: below, across and above the chain's modes (9–56 rad/s).
OMEGA = np.geomspace(0.01, 200.0, 400)


@pytest.mark.parametrize("kernel", ["state_space", "auto"])
def test_schur_and_modal_frequency_responses_equal_dense_solve_for_the_building(kernel):
    plant = building_plant(damped_chain()).with_kernel(kernel)
    got = plant.frequency_response(OMEGA)
    ref = dense_freqresp(plant.A, plant.B, plant.C, plant.D, 1j * OMEGA)
    # Both are backward-stable solves of a system with condition ≲ 1/(2ζ) at resonance.
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("kernel", ["state_space", "auto"])
@pytest.mark.parametrize("exciter", [LMS(500.0, 4), ATMD(500.0, 4, freq_hz=1.4), HMD(500.0, 4)])
def test_schur_and_modal_frequency_responses_equal_dense_solve_with_the_exciter(exciter, kernel):
    # The LMS and HMD masses are rigid bodies (double pole at s = 0, a Jordan block); the Schur
    # path drops the states no output sees, the modal one keeps them as a nilpotent block, the
    # dense one keeps all: the answers must agree.
    plant = exciter.couple(damped_chain()).with_kernel(kernel)
    got = plant.frequency_response(OMEGA)
    ref = dense_freqresp(plant.A, plant.B, plant.C, plant.D, 1j * OMEGA)
    for i, name in enumerate(plant.outputs):
        scale = np.abs(ref[i]).max()
        # Normwise 1e-10 per output: far above a resonance a channel rolls off by 1e8 and its
        # smallest values carry the rounding of its largest.
        np.testing.assert_allclose(got[i], ref[i], rtol=1e-10, atol=1e-10 * scale, err_msg=name)


def _compare_foh_with_lsim(u, kernel):
    plant = building_plant(damped_chain(), floors=[2, 4]).with_kernel(kernel)
    fs = 100.0
    y = plant.discretize(1 / fs).simulate(u)
    ref = simulate_lsim(plant, u, 1 / fs)
    # Both are the exact response to the piecewise-linear input from rest; they differ only by
    # the rounding of expm and of 1500 recursive steps (measured ~3e-14 of the peak).
    for i, name in enumerate(plant.outputs):
        np.testing.assert_allclose(y[i], ref[i], rtol=0, atol=1e-9 * np.abs(ref[i]).max(),
                                   err_msg=name)


@pytest.mark.parametrize("kernel", ["state_space", "auto"])
def test_foh_simulation_equals_lsim_for_an_input_starting_at_zero(kernel):
    u = np.random.default_rng(3).standard_normal((2, 1500)) * 1e4
    u[:, 0] = 0.0  # an enveloped command starts at exactly 0
    _compare_foh_with_lsim(u, kernel)


# A first sample u[0] != 0 (wind forces) is the case cont2discrete's shifted FOH state
# ξ = x − Γu gets wrong if simulated from ξ = 0 (8 % of the peak here before the fix).
@pytest.mark.parametrize("kernel", ["state_space", "auto"])
def test_foh_simulation_equals_lsim_on_a_random_input(kernel):
    _compare_foh_with_lsim(np.random.default_rng(3).standard_normal((2, 1500)) * 1e4, kernel)


def test_rigid_building_moves_with_the_ground():
    # Storey stiffness 1e13 N/m on 1e4 kg: ω₁ ≈ 1.9e4 rad/s. At ω ≤ 20 rad/s the absolute
    # acceleration differs from the ground's by O((ω/ω₁)²) = 1e-6 and the relative
    # displacement is O(1/ω₁²) per m/s².
    model = shear_building([1e4, 1e4], [1e13, 1e13])
    model = model.with_damping(rayleigh_damping(model, 0.02))
    plant = building_plant(model, load="ground")
    omega = np.linspace(0.1, 20.0, 50)
    T = plant.frequency_response(omega, outputs=["acceleration:1", "acceleration:2"])
    np.testing.assert_allclose(T[:, 0, :], 1.0, atol=1e-5)
    fs = 100.0
    t = np.arange(1000) / fs
    ag = np.sin(2 * np.pi * 1.0 * t) * np.minimum(t, 1.0)  # ramped 1 Hz, m/s²
    y = plant.discretize(1 / fs).simulate(ag[None, :])
    acc = y[[plant.outputs.index("acceleration:1"), plant.outputs.index("acceleration:2")]]
    np.testing.assert_allclose(acc, np.broadcast_to(ag, acc.shape), atol=1e-5)
    disp = y[plant.outputs.index("displacement:2")]
    assert np.max(np.abs(disp)) < 1e-7  # ~2 m/s² / ω₁²·(2 storeys) ≈ 1e-8 m


def test_lms_stroke_is_mass_displacement_minus_floor_displacement():
    m_lms, floor = 500.0, 3
    plant = LMS(m_lms, floor).couple(damped_chain())
    T = plant.frequency_response(OMEGA, outputs=["stroke", f"displacement:{floor}"])[:, 0, :]
    # The free mass obeys m ẍ_d = u: X_d/U = −1/(m ω²).
    mass_disp = -1.0 / (m_lms * OMEGA**2)
    np.testing.assert_allclose(T[0], mass_disp - T[1], rtol=1e-10)


def test_lms_force_output_is_the_command_and_its_reaction_acts_on_the_floor():
    model = damped_chain()
    plant = LMS(500.0, 2).couple(model)
    T = plant.frequency_response(OMEGA, outputs=["force", "displacement:1"])[:, 0, :]
    np.testing.assert_array_equal(T[0], 1.0)
    # Reaction −u on floor 2 of the bare building (the LMS mass is not added to the floor).
    bare = building_plant(model, floors=[2]).frequency_response(OMEGA,
                                                                  outputs=["displacement:1"])
    np.testing.assert_allclose(T[1], -bare[0, 0], rtol=1e-10)


def test_atmd_plant_has_the_matrices_of_eq_3_11():
    model = damped_chain(3)
    atmd = ATMD(800.0, 2, freq_hz=1.5, damping_ratio=0.1)
    plant = atmd.couple(model)
    m_t = atmd.mass_kg
    w_t = 2 * np.pi * atmd.freq_hz
    k_t, c_t = m_t * w_t**2, 2 * atmd.damping_ratio * m_t * w_t
    Bt = np.array([0.0, 1.0, 0.0])[:, None]
    M = np.block([[model.M, np.zeros((3, 1))], [np.zeros((1, 3)), np.array([[m_t]])]])
    C = np.block([[model.C + c_t * Bt @ Bt.T, -c_t * Bt], [-c_t * Bt.T, np.array([[c_t]])]])
    K = np.block([[model.K + k_t * Bt @ Bt.T, -k_t * Bt], [-k_t * Bt.T, np.array([[k_t]])]])
    b = np.vstack([-Bt, [[1.0]]])
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-Minv @ K, -Minv @ C]])
    B = np.vstack([np.zeros((4, 1)), Minv @ b])
    np.testing.assert_allclose(plant.A, A, rtol=1e-12, atol=1e-12 * np.abs(A).max())
    np.testing.assert_allclose(plant.B, B, rtol=1e-12, atol=0)
    # Effective force on the structure: spring + damper on the stroke minus the actuator force.
    T = plant.frequency_response(OMEGA, outputs=["effective_force", "stroke"])[:, 0, :]
    # At low frequency the two terms (each ~1) cancel to ~1e-6: compare against their size.
    np.testing.assert_allclose(T[0], (k_t + 1j * OMEGA * c_t) * T[1] - 1.0, rtol=0, atol=1e-12)


def test_hmd_device_acceleration_equals_the_command():
    plant = HMD(1500.0, 5).couple(damped_chain(5))
    row = plant.outputs.index("device_acceleration")
    assert np.all(plant.C[row] == 0) and plant.D[row, 0] == 1.0
    T = plant.frequency_response(OMEGA, outputs=["device_acceleration"])
    np.testing.assert_array_equal(T, 1.0)
    cmd = np.random.default_rng(5).standard_normal(500)
    y = plant.discretize(0.01).simulate(cmd[None, :])[row]
    np.testing.assert_allclose(y, cmd, rtol=0, atol=1e-12)
    # force output of an HMD is m · ü_h
    force = plant.frequency_response(OMEGA, outputs=["force"])
    np.testing.assert_array_equal(force, 1500.0)


@pytest.mark.parametrize("exciter", [LMS(500.0, 4), ATMD(500.0, 4, freq_hz=1.4)])
def test_discrete_matrices_are_those_of_cont2discrete_foh_whatever_the_kernel(exciter):
    # The modal kernel computes the FOH matrices only when asked (the QP refinement asks); they
    # must be the ones scipy's FOH gives, state ξ = x − Γu, on either kernel.
    import scipy.signal as sig

    plant = exciter.couple(damped_chain())
    Ad, Bd, Cd, Dd, _ = sig.cont2discrete((plant.A, plant.B, plant.C, plant.D), 0.01,
                                          method="foh")
    for kernel in ("auto", "state_space"):
        d = plant.with_kernel(kernel).discretize(0.01)
        assert d.n_states == plant.n_states
        for got, ref in ((d.Ad, Ad), (d.Bd, Bd), (d.Cd, Cd), (d.Dd, Dd)):
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_relative_acceleration_is_the_absolute_less_the_ground_under_a_base_excitation():
    import dataclasses

    import shakerdesign as sd
    from shakerdesign.model.plant import building_plant, describe_quantity, parse_output

    model = sd.shear_building([1000.0, 1000.0], [2e6, 1e6])
    model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.02))
    omega = np.linspace(0.5, 200.0, 50)
    ground = building_plant(model, "ground")
    absolute = ground.frequency_response(omega, ["acceleration:2"])[0, 0]
    relative = ground.frequency_response(omega, ["relative_acceleration:2"])[0, 0]
    np.testing.assert_allclose(relative, absolute - 1.0, rtol=0, atol=1e-12)
    force = building_plant(model, "force")  # no ground motion: the two frames coincide
    np.testing.assert_array_equal(
        force.frequency_response(omega, ["relative_acceleration:1"]),
        force.frequency_response(omega, ["acceleration:1"]))
    exciter = sd.HMD(50.0, 2).couple(model)
    np.testing.assert_array_equal(exciter.frequency_response(omega, ["relative_acceleration:2"]),
                                  exciter.frequency_response(omega, ["acceleration:2"]))
    assert parse_output("2:relative_acceleration") == (2, "relative_acceleration")
    assert describe_quantity("relative_acceleration") == "acceleration relative to the ground"
