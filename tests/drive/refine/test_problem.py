"""Specification of one constrained QP refinement (design/refine/, design/_modal.py).

The case throughout: a 3-DOF shear building (floor masses 1e4 kg, storey stiffness 1e7 N/m, 2 %
Rayleigh damping in modes 1 and 2) with a 500 kg linear mass shaker on the top floor, pushed by
the force u with the reaction -u on that floor; tracked: top-floor absolute acceleration;
bounded: stroke = mass displacement - top-floor displacement. FOH discretisation at 100 Hz.
"""

import numpy as np
import pytest
import scipy.signal as ss

from shakerdesign.core.errors import InputError, SolverError
from shakerdesign.core.limits import RigProfile
from shakerdesign.drive._truncation import block_diagonalize, simulate, truncate
from shakerdesign.drive.refine import (
    CommandBound,
    OutputBound,
    QPProblem,
    RefineOptions,
    SolverSettings,
    ZeroEnd,
    clip_command,
    refine_command,
    scale_command,
    scale_to_limits,
)
from shakerdesign.drive.refine.problem import ramp_profile

DT = 0.01
M_LMS = 500.0


def shear3_lms():
    """Discrete (FOH) plant; outputs [top acceleration, stroke, shaker-mass velocity]."""
    m, k = 1e4, 1e7
    M = np.eye(3) * m
    K = k * np.array([[2.0, -1, 0], [-1, 2, -1], [0, -1, 1]])
    w = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real))
    a0, a1 = np.linalg.solve([[1 / (2 * w[0]), w[0] / 2], [1 / (2 * w[1]), w[1] / 2]], [0.02, 0.02])
    C = a0 * M + a1 * K
    Minv = np.linalg.inv(M)
    A = np.zeros((8, 8))
    A[:3, 3:6] = np.eye(3)
    A[3:6, :3] = -Minv @ K
    A[3:6, 3:6] = -Minv @ C
    A[6, 7] = 1.0
    B = np.zeros((8, 1))
    B[3:6, 0] = -Minv[:, 2]
    B[7, 0] = 1.0 / M_LMS
    stroke = np.zeros(8)
    stroke[6], stroke[2] = 1.0, -1.0
    vel = np.zeros(8)
    vel[7] = 1.0
    Cout = np.vstack([A[5], stroke, vel])
    Dout = np.array([[B[5, 0]], [0.0], [0.0]])
    Ad, Bd, Cd, Dd, _ = ss.cont2discrete((A, B, Cout, Dout), DT, method="foh")
    return Ad, Bd, Cd, Dd.ravel()


@pytest.fixture(scope="module")
def case():
    Ad, Bd, Cd, Dd = shear3_lms()
    N = 300
    t = np.arange(N) * DT
    # a feasible command: zero at both ends, smooth; its response is a reachable target
    u_true = 2000.0 * np.sin(2 * np.pi * 3.0 * t) * np.sin(np.pi * t / t[-1]) ** 2
    Y, _, _ = simulate(Ad, Bd, Cd, Dd, u_true)
    return dict(Ad=Ad, Bd=Bd, Cd=Cd, Dd=Dd, N=N, u_true=u_true, Y=Y)


def limited_kwargs(c, **extra):
    s_max = 0.8 * np.max(np.abs(c["Y"][1]))
    kw = dict(
        dt=DT,
        command=CommandBound(max_abs=1500.0),
        bounded=[OutputBound("stroke", c["Cd"][1], c["Dd"][1], s_max)],
        zero_end=[ZeroEnd("stroke", c["Cd"][1], c["Dd"][1]),
                  ZeroEnd("vel", c["Cd"][2], c["Dd"][2])],
        u_init=c["u_true"],
        options=RefineOptions(band_hz=None, solver=SolverSettings(
            "OSQP", {"eps_abs": 1e-6, "eps_rel": 1e-6})),
    )
    kw.update(extra)
    return kw


def refine(c, *, options=None, prepared=None, warm=None, margins=None, **problem):
    qp = QPProblem(c["Ad"], c["Bd"], c["Cd"][:1], c["Dd"][:1], c["Y"][:1], **problem)
    return refine_command(qp, options=options, prepared=prepared, warm=warm, margins=margins)


def test_block_diagonal_form_reproduces_the_discrete_model_including_the_rigid_body(case):
    # the shaker mass is a Jordan block at 1: no eigenvector basis exists, the transform must
    # still reproduce the outputs to rounding (1e-9 relative to the peak, measured 6e-13)
    Ad, Bd, Cd, Dd = case["Ad"], case["Bd"], case["Cd"], case["Dd"]
    form = block_diagonalize(Ad)
    assert max(b.shape[0] for b in form.blocks) == 2
    assert any(np.allclose(e, 1.0, atol=1e-6) for e in form.eigenvalues)
    u = np.random.default_rng(0).standard_normal(2000)
    y, _, _ = simulate(Ad, Bd, Cd, Dd, u)
    y_m, _, _ = simulate(form.dense(), form.Tinv @ Bd, Cd @ form.T, Dd, u)
    rel = np.max(np.abs(y - y_m), axis=1) / np.max(np.abs(y), axis=1)
    assert np.all(rel < 1e-9)


def test_truncation_keeps_the_static_part_and_bounds_its_error(case):
    # at 100 Hz with a 2 Hz band, the 7 and 10 Hz modes are nearly static: dropping them with
    # their DC gain kept errs over the band by less than the bound, and the bound is < 5 %
    Ad, Bd, Cd, Dd = case["Ad"], case["Bd"], case["Cd"], case["Dd"]
    form = block_diagonalize(Ad)
    Bm = (form.Tinv @ Bd).ravel()
    tm = truncate(form, Bm, Cd @ form.T, Dd, dt=DT, band_hz=2.0, tol=0.05)
    assert 0 < len(tm.dropped) and tm.B.size < 8
    f = np.linspace(0.01, 2.0, 50)
    z = np.exp(1j * 2 * np.pi * f * DT)
    for i in range(2):  # acceleration and stroke
        H = [Cd[i] @ np.linalg.solve(zk * np.eye(8) - Ad, Bd[:, 0]) + Dd[i] for zk in z]
        Ht = [
            tm.C[i] @ np.linalg.solve(zk * np.eye(tm.B.size) - tm.A.toarray(), tm.B) + tm.D[i]
            for zk in z
        ]
        err = np.max(np.abs(np.array(H) - np.array(Ht))) / np.max(np.abs(H))
        # 1e-8: rounding of the full resolvent near the rigid-body double pole at z = 1
        assert err <= tm.error_bound[i] + 1e-8
    assert np.all(tm.error_bound <= 0.05)


@pytest.mark.slow
def test_sparse_osqp_solution_equals_the_dense_qp_and_the_interior_point_solve(case):
    # OSQP eps 1e-6 with polishing on the sparse modal QP vs CLARABEL (interior point, 1e-8)
    # on the same data and on the dense impulse-response formulation (cvxpy): u agrees to 1e-3
    # relative (the margin covers the flat directions the 1e-8 regularisation leaves)
    c = case
    kw = limited_kwargs(c)
    sp_ = refine(c, **kw)
    opts = kw.pop("options")
    ip = refine(c, options=RefineOptions(band_hz=None, solver=SolverSettings("CLARABEL")), **kw)
    dense = refine(c, options=RefineOptions(band_hz=None, method="dense"), **kw)
    assert sp_.method == "sparse" and sp_.status == "solved" and sp_.solver == "OSQP"
    assert opts.method == "sparse" and dense.method == "dense" and ip.solver == "CLARABEL"
    for ref in (ip, dense):
        assert np.linalg.norm(sp_.u - ref.u) / np.linalg.norm(ref.u) < 1e-3
        assert sp_.objective == pytest.approx(ref.objective, rel=1e-4)


def test_limits_and_end_conditions_hold_on_the_full_model(case):
    c = case
    kw = limited_kwargs(c)
    r = refine(c, **kw)
    s_max = kw["bounded"][0].limit
    # both limits are active (the target needs more) and respected to 0.1 %
    assert 1500.0 * 0.99 < r.peaks["u"] <= 1500.0 * 1.001
    assert 0.99 * s_max < r.peaks["stroke"] <= s_max * 1.001
    assert abs(r.u[0]) < 1e-6 * 1500 and abs(r.u[-1]) < 1e-6 * 1500
    assert abs(r.end_values["stroke"]) < 1e-5 * s_max
    assert abs(r.end_values["vel"]) < 1e-5
    d = r.to_dict()
    assert d["status"] == "solved" and d["limit_stroke"] == pytest.approx(s_max)
    assert all(not isinstance(v, np.ndarray) for v in d.values())


def test_reachable_target_is_reproduced_when_no_limit_is_active(case):
    # y_ref is the response to a feasible command; without limits and with reg 1e-12 the
    # refinement reproduces it to 1e-5 (relative RMS), from a zero warm start
    c = case
    r = refine(c, dt=DT, options=RefineOptions(band_hz=None, reg_u=1e-12, reg_rate=1e-12,
                                               solver=SolverSettings("CLARABEL")))
    assert r.tracking_error < 1e-5


def test_a_resolve_with_only_its_bounds_changed_reuses_the_factorisation(case):
    # the limit loop's re-solve: same model, tighter stroke bound at some samples; OSQP keeps
    # its KKT factorisation, starts from the previous solution and agrees with a cold solve
    c = case
    kw = limited_kwargs(c)
    first = refine(c, **kw)
    tight = np.zeros(c["N"])
    tight[100:200] = 0.05
    margins = {"stroke": (tight, tight)}
    again = refine(c, prepared=first.prepared, warm=first.warm, margins=margins, **kw)
    cold = refine(c, margins=margins, **kw)
    assert again.reused_factorisation and not cold.reused_factorisation
    assert again.iterations < cold.iterations
    assert np.max(np.abs(again.bounded["stroke"][100:200])) <= 0.95 * kw["bounded"][0].limit * (
        1 + 1e-3)
    assert np.linalg.norm(again.u - cold.u) / np.linalg.norm(cold.u) < 1e-3


def test_command_stays_under_the_rigs_ramp_envelope_at_both_ends(case):
    # 0.5 s ramps: |u| <= u_max * max(tau, (1 - cos(pi tau)) / 2) near the ends (rig criterion)
    c = case
    kw = limited_kwargs(c, command=CommandBound(max_abs=1500.0, ramp_in_s=0.5, ramp_out_s=0.5))
    r = refine(c, **kw)
    env = 1500.0 * ramp_profile(c["N"], DT, 0.5, 0.5)
    assert np.all(np.abs(r.u) <= env * (1 + 1e-4) + 1e-6 * 1500)
    assert np.max(np.abs(r.u[:50])) > 0.1 * 1500  # the ramp is used, not a silent zero


def test_refined_command_tracks_better_than_clipping_or_scaling(case):
    c = case
    kw = limited_kwargs(c)
    s_max = kw["bounded"][0].limit
    r = refine(c, **kw)
    y_ref = c["Y"][0]

    def err(u):
        y, _, _ = simulate(c["Ad"], c["Bd"], c["Cd"], c["Dd"], u)
        return np.linalg.norm(y[0] - y_ref) / np.linalg.norm(y_ref), np.max(np.abs(y[1]))

    peaks = {"u": np.max(np.abs(c["u_true"])), "stroke": np.max(np.abs(c["Y"][1]))}
    fac = scale_to_limits(c["u_true"], peaks, {"u": 1500.0, "stroke": s_max})
    assert fac == pytest.approx(1500.0 / peaks["u"])  # the force limit binds
    e_scaled, stroke_scaled = err(scale_command(c["u_true"], fac))
    e_clip, _ = err(clip_command(c["u_true"], 1500.0))
    assert stroke_scaled <= s_max * (1 + 1e-12)
    # measured: refined 0.100, clipped 0.190, scaled 0.244 (relative RMS error)
    assert r.tracking_error < 0.6 * min(e_scaled, e_clip)


def test_iteration_limit_raises_solver_error_saying_what_to_try(case):
    c = case
    opts = RefineOptions(band_hz=None, solver=SolverSettings("OSQP", {"max_iter": 1}))
    with pytest.raises(SolverError, match="maximum iterations.*max_iter"):
        refine(c, **limited_kwargs(c, options=opts))


def test_bad_input_names_the_entry():
    Ad, Bd, Cd, Dd = shear3_lms()
    y = np.zeros((1, 50))
    with pytest.raises(InputError, match=r"bounded\[0\] \(stroke\) limit"):
        refine_command(QPProblem(Ad, Bd, Cd[:1], Dd[:1], y, dt=DT,
                                 bounded=[OutputBound("stroke", Cd[1], 0.0, -1.0)]))
    with pytest.raises(InputError, match="y_ref has 2 rows"):
        refine_command(QPProblem(Ad, Bd, Cd[:1], Dd[:1], np.zeros((2, 50)), dt=DT))
    with pytest.raises(InputError, match="method"):
        RefineOptions(method="lp")
    with pytest.raises(InputError, match="max_stroke_m"):
        RigProfile(max_stroke_m=-0.5)
    with pytest.raises(InputError, match="decimate"):
        RefineOptions(decimate=0)


def test_command_limit_of_an_hmd_is_the_tighter_of_acceleration_and_force_over_mass():
    lim = RigProfile(max_force_N=3000.0, max_accel_m_s2=3.0)
    assert lim.command_limit("m/s^2", 1500.0) == 2.0
    assert lim.command_limit("N", 1500.0) == 3000.0
    assert RigProfile(max_stroke_m=0.4).command_limit("N", 1.0) is None


def test_clip_and_scale_helpers():
    u = np.array([-3.0, 1.0, 2.0])
    assert np.array_equal(clip_command(u, 2.0), [-2.0, 1.0, 2.0])
    assert np.array_equal(scale_command(u, 0.5), [-1.5, 0.5, 1.0])
    assert scale_to_limits(u, {"stroke": 2.0}, {"u": 6.0, "stroke": 0.5}) == 0.25
    assert scale_to_limits(u, {}, {"u": 10.0}) == 1.0


def test_auto_retries_clarabel_with_refined_kkt_solves_before_osqp(monkeypatch):
    from shakerdesign.core.errors import SolverError
    from shakerdesign.drive.refine import solver

    calls = []

    def clarabel_fails_unrefined(data, settings, extra=None):
        calls.append(extra)
        if not (extra or {}).get("iterative_refinement_enable"):
            raise SolverError("CLARABEL status 'InsufficientProgress'")
        return "clarabel refined"

    monkeypatch.setattr(solver, "_solve_clarabel", clarabel_fails_unrefined)
    monkeypatch.setattr(solver, "_solve_osqp", lambda *args: "osqp")
    assert solver.solve(None, SolverSettings("auto")) == "clarabel refined"
    assert calls == [None, {"iterative_refinement_enable": True}]

    def clarabel_fails(data, settings, extra=None):
        raise SolverError("CLARABEL status 'NumericalError'")

    monkeypatch.setattr(solver, "_solve_clarabel", clarabel_fails)
    assert solver.solve(None, SolverSettings("auto")) == "osqp"
