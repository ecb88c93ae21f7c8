"""Plain modal-form reference: one LMS design + verification written by hand (a script, not a test).

The whole job of ``shakerdesign.pipeline.run_design`` for a linear mass shaker on a building, as a
person would write it for this one case with numpy and scipy only: the yardstick the library's
modal kernels are timed against (``benchmarks/run.py`` runs both in the same process and compares
the commands). Steps:

1. modes: eigen-decomposition of the building block of the coupled state matrix (the LMS mass is a
   double integrator of its own, decoupled from the floors' states) and of the bare building;
2. exact FOH per mode: μ = e^{λh}, a = h(φ₁ − φ₂), g = h φ₂ with φ₁(x) = (eˣ − 1)/x and
   φ₂(x) = (eˣ − 1 − x)/x² (closed forms; checked: |λh| ≥ 0.05 for every mode here);
3. the target response of every floor to the load: modal forces, one ``lfilter`` per mode;
4. band proposal: the zeros of command → target from the Rosenbrock pencil, a notch over each
   lightly damped one where the gain dips, a high-pass edge for the zeros at the origin;
5. the command: the discrete modal FRF on the FFT grid, its inverse, the band-stop, the shortest
   non-causal part within 1e-5, the envelope (filter shapes: ``shakerdesign.drive.filters``);
6. verification: the coupled model under the command (modes, and the free mass by cumulative sums
   of the trapezoidal FOH steps), every floor's errors against the load response and against the
   band-limited target.

The state-space matrices come from shakerdesign (``LMS.couple``, ``building_plant``): building
them is not what is measured, and the same matrices make the two commands comparable.

Run alone: ``PYTHONPATH=src python benchmarks/modal_reference.py`` (needs the shared 76-story data).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import scipy.fft as sfft
import scipy.linalg as sla
import scipy.signal as sig

from shakerdesign.drive.filters import BandLimit, envelope, merge_bands
from shakerdesign.drive.inverse import design_gain
from shakerdesign.loads import as_load
from shakerdesign.model.plant import building_plant

QUANTITIES = ("acceleration", "displacement")


def modes(A):
    lam, V = np.linalg.eig(A)
    return lam, V, np.linalg.inv(V)


def foh(lam, h):
    x = lam * h
    mu = np.exp(x)
    phi1 = (mu - 1) / x
    phi2 = (mu - 1 - x) / x**2
    return mu, h * (phi1 - phi2), h * phi2


def modal_response(lam, V, W, B, C, D, u, h):
    """y = C x + D u from rest (FOH), one first-order recursion per mode, pairs once."""
    mu, a, g = foh(lam, h)
    WB, CV = W @ B, C @ V
    y = D @ u
    up = np.nonzero(lam.imag > 0)[0]
    p = np.ascontiguousarray(WB[up].real) @ u + 1j * (np.ascontiguousarray(WB[up].imag) @ u)
    q = np.empty_like(p)
    for k, i in enumerate(up):
        q[k] = sig.lfilter([g[i], a[i]], [1, -mu[i]], p[k], zi=[-g[i] * p[k, 0]])[0]
    cv = 2 * CV[:, up]
    y += np.ascontiguousarray(cv.real) @ np.ascontiguousarray(q.real)
    y -= np.ascontiguousarray(cv.imag) @ np.ascontiguousarray(q.imag)
    real = np.nonzero(lam.imag == 0)[0]
    for i in real:
        pr = (WB[i].real @ u)
        qr = sig.lfilter([g[i].real, a[i].real], [1, -mu[i].real], pr, zi=[-g[i].real * pr[0]])[0]
        y += np.outer(CV[:, i].real, qr)
    return y


def discrete_frf(lam, V, W, B, c, d, omega, h):
    """c (zI − Φ)⁻¹ (Γ₁ − Γ₂ + z Γ₂) + d on z = e^{jωh}, one output row, one input."""
    mu, a, g = foh(lam, h)
    r = (c @ V) * (W @ B)[:, 0]
    z = np.exp(1j * omega * h)
    return (r * (a + g * mu)) @ (1 / (z[None, :] - mu[:, None])) + np.sum(r * g) + d


def cumsum_exclusive(f):
    out = np.zeros_like(f)
    np.cumsum(f[:-1], out=out[1:])
    return out


def propose(A, B, c, d, lam, V, W, omega1, omega_max):
    """Notches over lightly damped zeros of c (sI − A)⁻¹ B + d where the gain dips; high-pass
    edge for zeros at the origin (the rules ``design.inverse.propose_bands`` states)."""
    n = A.shape[0]
    pa = np.block([[A, B], [c[None, :], np.array([[d]])]])
    pb = np.zeros_like(pa)
    pb[:n, :n] = np.eye(n)
    zeros = sla.eigvals(pa, pb)
    zeros = zeros[np.isfinite(zeros)]
    notches, origin = [], False
    for z in zeros:
        if np.min(np.abs(lam - z)) < 1e-6 * max(abs(z), omega1):
            continue
        if abs(z) < 1e-3 * omega1:
            origin = True
        elif z.imag > 0 and abs(z.real / abs(z)) < 0.2 and abs(z) < omega_max:
            h = max(2.0 * abs(z.real / abs(z)), 0.01)
            notches.append([abs(z) * (1 - h), min(abs(z) * (1 + h), omega_max)])
    kept = []
    if notches:
        centres = np.array([0.5 * (lo + hi) for lo, hi in notches])
        grid = np.geomspace(centres.min() / 2, centres.max() * 2, 2000)
        s = 1j * np.concatenate([centres, grid])
        gain = np.abs(((c @ V) * (W @ B)[:, 0]) @ (1 / (s[None, :] - lam[:, None])) + d)
        for k, band in enumerate(notches):
            near = gain[centres.size:][(grid >= centres[k] / 2) & (grid <= 2 * centres[k])]
            if near.size and gain[k] < 0.1 * near.max():
                kept.append(band)
    limit = BandLimit(lo_stop=0.15 * omega1, lo_pass=0.3 * omega1) if origin else None
    return merge_bands(kept), limit


def metrics(za, zf):
    diff = za - zf
    Zd, Zf = np.abs(sfft.rfft(diff)[:, 1:]), np.abs(sfft.rfft(zf)[:, 1:])
    af = np.abs(zf)
    return {"e_t": np.mean(np.abs(diff), 1) / af.max(1), "e_f": Zd.mean(1) / Zf.max(1),
            "nrms_eq323": (af.sum(1) - np.abs(za).sum(1)) / af.sum(1),
            "rel_rms": np.sqrt(np.sum(diff**2, 1) / np.sum(zf**2, 1))}


def reference_run(model, lms, load, target, envelope_s, noncausal_tol=1e-5):
    """Design + verification of ``lms`` reproducing ``target`` under ``load``, by hand.

    Parameters
    ----------
    model : BuildingModel
        M, C, K of the building.
    lms : LMS
        The linear mass shaker (a free mass pushed by the command force, N).
    load : Load
        Wind forces (or ground motion) over the record, at its sampling rate.
    target : str
        The target output, ``"acceleration:75"``.
    envelope_s : (t1, t2)
        Ramp-up and ramp-down of the command, s.
    noncausal_tol : float
        Relative RMS change of the target allowed by cutting the non-causal part.

    Returns
    -------
    dict
        ``command`` (N), ``errors`` and ``errors_band`` (metric → one value per floor output),
        ``outputs`` (their names), ``device`` (stroke, m; stroke velocity, m/s; device
        acceleration, m/s²; force, N), ``bands``, ``band_limit``, ``timings`` (s per step).
    """
    times = {}
    t0 = time.perf_counter()
    load = as_load(load)
    fs, h = load.fs, 1.0 / load.fs
    n, n_rec = model.n_dofs, load.n_samples
    t1, t2 = (float(v) for v in envelope_s)
    n1, n_post = int(round(t1 * fs)), int(round(t2 * fs))
    outputs = [f"{q}:{f}" for q in QUANTITIES for f in model.dofs]
    exc = lms.couple(model)
    tgt = building_plant(model, load.kind, load.floors).select(outputs)
    b = np.r_[0:n, n + 1 : 2 * n + 1]  # building states of the coupled model
    rigid = [n, 2 * n + 1]  # the LMS mass: x_d, v_d (a double integrator)
    assert not exc.A[np.ix_(b, rigid)].any() and not exc.A[np.ix_(rigid, b)].any()
    Ab, Bb = exc.A[np.ix_(b, b)], exc.B[b]
    lam_e, V_e, W_e = modes(Ab)
    lam_t, V_t, W_t = modes(tgt.A)
    omega1 = float(np.sqrt(max(sla.eigh(model.K, model.M)[0][0], 0.0)))
    times["modes"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    row = exc.outputs.index(target)
    c, d = exc.C[row, b], float(exc.D[row, 0])
    bands, limit = propose(Ab, Bb, c, d, lam_e, V_e, W_e, omega1, 0.8 * np.pi * fs)
    times["bands"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    padded = np.concatenate([load.data, np.zeros((load.data.shape[0], n_post))], axis=1)
    y_all = modal_response(lam_t, V_t, W_t, tgt.B, tgt.C, tgt.D, padded, h)
    times["target response"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    y = y_all[outputs.index(target)]
    n_trial = n_rec + n1
    nfft = sfft.next_fast_len(2 * n_trial + n_rec + 2 * n_post)
    omega = 2 * np.pi * sfft.rfftfreq(nfft, h)
    T = discrete_frf(lam_e, V_e, W_e, Bb, c, d, omega, h)
    G = design_gain(omega, bands, limit)
    taper = envelope(2 * n_post, fs, n_post / fs, n_post / fs)[n_post:]

    def pad(rows):
        out = np.zeros((rows.shape[0], nfft))
        out[:, n_trial : n_trial + n_rec] = rows[:, :n_rec]
        out[:, n_trial + n_rec : n_trial + n_rec + n_post] = rows[:, n_rec:] * taper
        return out

    Y = sfft.rfft(pad(y[None, :]))[0]
    den = np.abs(T) ** 2
    ok = den > 1e-24 * den.max()
    U = np.zeros_like(Y)
    U[ok] = (T.conj() * Y)[ok] / den[ok]
    u_full = sfft.irfft(G * U, n=nfft)
    y_rms = np.sqrt(np.mean(y[:n_rec] ** 2))

    def cut_error(m):
        dropped = u_full.copy()
        dropped[n_trial - m : n_trial + n_rec + n_post] = 0.0
        resp = sfft.irfft(T * sfft.rfft(dropped), n=nfft)[n_trial : n_trial + n_rec]
        return np.sqrt(np.mean(resp**2)) / y_rms

    lo, hi = 0, (0 if cut_error(0) <= noncausal_tol else n_trial)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if cut_error(mid) <= noncausal_tol else (mid, hi)
    n_pre = min(n_trial, hi + n1)
    n_cmd = n_pre + n_rec + n_post
    command = u_full[n_trial - n_pre : n_trial - n_pre + n_cmd] * envelope(n_cmd, fs, t1, t2)
    times["design"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    u = command[None, :]
    rows = [exc.outputs.index(o) for o in outputs + ["stroke", "stroke_velocity",
                                                       "device_acceleration", "force"]]
    C, D = exc.C[rows], exc.D[rows]
    y_cmd = modal_response(lam_e, V_e, W_e, Bb, C[:, b], D, u, h)
    beta = exc.B[rigid[1], 0]
    u_next = np.append(command[1:], 0.0)
    v_d = beta * h * cumsum_exclusive(0.5 * (command + u_next))
    x_d = cumsum_exclusive(h * v_d + beta * h**2 * (command / 3 + u_next / 6))
    y_cmd += np.outer(C[:, rigid[0]], x_d) + np.outer(C[:, rigid[1]], v_d)
    resp = y_cmd[: len(outputs), n_pre : n_pre + n_rec]
    errors = metrics(resp, y_all[:, :n_rec])
    y_band = sfft.irfft(G * sfft.rfft(pad(y_all), axis=-1), n=nfft, axis=-1)
    errors_band = metrics(resp, y_band[:, n_trial : n_trial + n_rec])
    device = dict(zip(["stroke", "stroke_velocity", "device_acceleration", "force"],
                      y_cmd[len(outputs):], strict=True))
    times["verification"] = time.perf_counter() - t0
    return {"command": command, "errors": errors, "errors_band": errors_band,
            "outputs": outputs, "device": device, "bands": bands, "band_limit": limit,
            "timings": times}


def main() -> int:
    from shakerdesign.benchmark76.case import benchmark76_case
    from shakerdesign.core.errors import InputError

    try:
        case = benchmark76_case()
    except InputError as exc:
        print(f"76-story benchmark skipped: {exc}")
        return 0
    out = reference_run(case.model, case.exciter, case.wind, "acceleration:75", (100.0, 100.0))
    i = out["outputs"].index("acceleration:75")
    print(f"total {sum(out['timings'].values()):.3f} s: "
          + ", ".join(f"{k} {v:.3f}" for k, v in out["timings"].items()))
    print("floor 75 acceleration: " + ", ".join(f"{k} {v[i]:.3e}"
                                                 for k, v in out["errors"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
