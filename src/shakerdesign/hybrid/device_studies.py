"""The thesis's device studies (§2.6.2–2.6.7, ch. 4) rehearsed as hybrid tests beside the
conventional test and the uncontrolled structure.

* :func:`frame_study`: a shear frame with a TLD or TLCD on its top floor under records at a
  stated peak acceleration (§2.6.2 single story with the TLD at 100 gal, §2.6.3 three-story
  with the TLD of :func:`tld_3story` at 40 gal beside Table 2.5, §2.6.4 single story with the
  TLCD at 100 gal);
* :func:`tlmd_study`: the TLMD on the 4,250 kg model under the stepped harmonic sweep of
  §2.6.6 (steady state by harmonic balance), J1–J4 (Eqs. 2.47–2.50) beside Tables 2.6–2.7;
* :func:`mr_study`: the MR damper under the five-story tower in the UTM (ch. 4): passive
  0–3 A, clipped optimal and MHF under the 0.52 Hz sine and the records × 0.05, each case's
  drift, drift rate and force checked against the UTM's rig (:func:`utm_rig`).

Every case reports the hybrid test's own error (hybrid against conventional, nRMS %).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.device.liquid import simulate_coupled
from shakerdesign.device.semiactive import parse_semiactive
from shakerdesign.device.tld import TLD, length_for
from shakerdesign.hybrid.device_tests import (
    LoopOptions,
    monolithic_drift_device,
    rehearse_drift_device,
    rehearse_floor_device,
)
from shakerdesign.hybrid.transfer import preset_transfer

GAL = 0.01
RECORD_FILES = {"El Centro": "elcentro_1940_ns.txt", "Hachinohe": "hachinohe_1968_ns.txt",
                "Mexico City": "mexico_1985.txt", "Northridge": "northridge_1994_ns.txt",
                "Kobe": "kobe_1995_ns.txt"}
#: Table 2.5 (top-story acceleration, the thesis's "g" column read as m/s²): RMS
TABLE_2_5_RMS = {"El Centro": (1.91, 0.74), "Hachinohe": (1.36, 0.66),
                 "Mexico City": (0.54, 0.45), "Northridge": (0.33, 0.27)}
TABLE_2_5_PEAK = {"El Centro": (3.85, 2.69), "Hachinohe": (2.71, 2.19),
                  "Mexico City": (2.63, 2.52), "Northridge": (1.34, 1.34)}
TABLE_2_6 = {"TMD": (0.18, 0.20, 0.17, 0.17), "TLCD": (0.29, 0.30, 0.28, 0.27)}
TABLE_2_7 = {"TMD": (0.22, 0.22, 0.23, 0.23), "TLCD": (0.30, 0.29, 0.31, 0.31)}
#: §4.3.2's sine ground motion: 0.52 Hz (the tower's first mode) at the printed "5 m/s²" read as
#: 5 cm/s² (5 gal). At 5 m/s² the tower's first storey drifts 1.9 m at 0 A (the ground alone
#: moves 5 / (2π 0.52)² = 0.47 m) and the damper pushes 0.5 MN, past the UTM's 200 kN; at 5 gal
#: it drifts 16 mm with 6 kN, inside the damper's printed 3-12 kN and the UTM's stroke
CH4_SINE_HZ = 0.52
CH4_SINE_M_S2 = 0.05


def utm_rig():
    """The UTM of ch. 4 with the MR damper in it, as a
    :class:`~shakerdesign.core.limits.RigProfile` read from the shipped ``utm-mr.toml``
    (cli/rig-utm-mr.toml): the thesis's 200 kN; the damper's ±25 mm stroke and 0.1 m/s are
    assumptions the file states.

    Examples
    --------
    >>> rig = utm_rig()
    >>> rig.name, [lim.name for lim in rig.exciter_limits()]
    ('utm-mr', ['force', 'stroke', 'velocity'])
    """
    import tomllib
    from importlib import resources

    from shakerdesign.core.limits import rig_from_dict

    text = resources.files("shakerdesign").joinpath("data", "rigs", "utm-mr.toml").read_text()
    return rig_from_dict(tomllib.loads(text), "utm-mr (shipped)")


def beyond_rig(checks) -> str | None:
    """The flag of a case whose UTM checks fail: ``beyond the UTM's stroke: ...`` with the
    numbers, or None.

    Examples
    --------
    >>> from shakerdesign.export.rig import LimitCheck
    >>> flag = beyond_rig([LimitCheck("stroke", 0.03, 0.025, 0.005, "the UTM's", "m", 4.5)])
    >>> flag.split(":")[0], "stroke 30 mm exceeds the rig's stroke limit 25 mm" in flag
    ("beyond the UTM's stroke", True)
    """
    from shakerdesign.core.limits import violations_line

    bad = [c for c in checks if not c.passed]
    if not bad:
        return None
    return f"beyond the UTM's {', '.join(c.limit for c in bad)}: {violations_line(bad)}"


def nrms_pct(a, b) -> float:
    b = np.asarray(b, float)
    return 100.0 * float(np.sqrt(np.mean((np.asarray(a) - b) ** 2)) /
                         max(np.sqrt(np.mean(b ** 2)), 1e-300))


def record(name: str, *, pga_m_s2: float | None = None, scale: float | None = None,
           max_s: float | None = None) -> np.ndarray:
    """A thesis record (m/s² at 100 Hz) scaled to ``pga_m_s2`` or by ``scale``."""
    from shakerdesign.core.data_path import data_file

    path = data_file("ground_motions", RECORD_FILES[name])
    if not path.exists():
        raise InputError(f"{path}: ground-motion record not found (set SHAKERDESIGN_DATA)")
    a = 0.01 * np.loadtxt(path)
    if max_s is not None:
        a = a[:int(max_s * 100)]
    if pga_m_s2 is not None:
        a = a * pga_m_s2 / np.max(np.abs(a))
    return a * (scale if scale is not None else 1.0)


def upsample(a: np.ndarray, fs_from: float, fs_to: float) -> np.ndarray:
    t = np.arange(a.size) / fs_from
    return np.interp(np.arange(int(t[-1] * fs_to) + 1) / fs_to, t, a)


def shear_frame(m: float, c: float, k: float, n: int):
    """M, C, K of n identical storeys (floor 1 first)."""
    M = m * np.eye(n)
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for i in range(n):
        for mat, v in ((K, k), (C, c)):
            mat[i, i] += v
            if i + 1 < n:
                mat[i, i] += v
                mat[i, i + 1] -= v
                mat[i + 1, i] -= v
    return M, C, K


def tld_for(freq_hz: float, depth_m: float, mass_kg: float) -> TLD:
    """A one-tank TLD whose still water of ``depth_m`` sloshes at ``freq_hz`` with ``mass_kg``
    of water (the width follows)."""
    L = length_for(freq_hz, depth_m)
    return TLD(L, mass_kg / (1000.0 * L * depth_m), depth_m)


#: §2.6.3's tank: the TLD of §2.6.2 (31 × 14 × 20 cm) with 4.6 cm of water "for the TLD to have
#: sloshing frequency of 1.15 Hz"; linear wave theory puts 1.15 Hz at a 0.280 m length (the
#: printed 0.31 m gives 1.05 Hz), so the length is tuned and the printed 0.14 m width kept
TLD_3STORY_WIDTH_M = 0.14
TLD_3STORY_DEPTH_M = 0.046
#: Table 2.5's RMS window: each record's first 60 s (El Centro's 54 s, Hachinohe's 36 s and
#: Northridge's 30 s whole; Mexico City's 180 s record to the end of its strong motion)
TABLE_2_5_WINDOW_S = 60.0


def tld_3story() -> TLD:
    """§2.6.3's TLD: the printed 14 cm wide tank, 4.6 cm of water, tuned to 1.15 Hz (1.80 kg of
    water, 0.47 % of the structure's 386.4 kg, 1.4 % of one storey's 128.8 kg: the thesis's
    "about 2 %" read against a storey). The NSD model's tuned mass is the whole water, as Yu et
    al. (1999) identified κ(Λ) and ζ(Λ) with it; linear wave theory's first sloshing mode
    carries 8 tanh(πh/L) / (π³ h/L) = 75 % of it.

    Examples
    --------
    >>> t = tld_3story()
    >>> round(t.freq_hz, 3), round(t.water_mass_kg, 2)
    (1.15, 1.8)
    """
    return TLD(length_for(1.15, TLD_3STORY_DEPTH_M), TLD_3STORY_WIDTH_M, TLD_3STORY_DEPTH_M)


@dataclass
class CaseRow:
    """One case: peak and RMS of the top floor's absolute acceleration (m/s²) uncontrolled,
    conventional and hybrid, the hybrid's own error and the device's validity."""

    study: str
    case: str
    values: dict = field(default_factory=dict)
    seconds: float = 0.0


def frame_study(name: str, structure, device, records: dict, *, fs: float = 200.0,
                compensation: str = "feedforward", extra_delay_samples: int = 0
                ) -> list[CaseRow]:
    """Uncontrolled, conventional and hybrid responses of the frame's top floor under each of
    ``records`` (name -> m/s² at 100 Hz); ``structure`` is (M, C, K).

    Parameters
    ----------
    name : str
        The study's label.
    structure : tuple of ndarray
        (M, C, K).
    device : TLD or TLCD
        On the top floor.
    records : dict
        Name -> m/s² at 100 Hz.
    fs : float
        Controller rate, Hz.
    compensation : str
        none, itrf or feedforward.
    extra_delay_samples : int
        Uncompensated delay.

    Returns
    -------
    list of CaseRow
        One row a record.
    """
    M, C, K = structure
    top = M.shape[0] - 1
    tr = preset_transfer("table-eq-2.35")
    rows = []
    for rec_name, a100 in records.items():
        t0 = time.perf_counter()
        g = upsample(a100, 100.0, fs)
        bare = simulate_coupled(M, C, K, g, fs)
        conv = simulate_coupled(M, C, K, g, fs, device=device, floor_index=top, substeps=2)
        hyb = rehearse_floor_device(M, C, K, top, device, g, tr,
                                    LoopOptions(fs, compensation, extra_delay_samples, 2))
        val: dict = conv.validity or {"within": True, "measure": ""}
        au, ac, ah = bare.acceleration[top], conv.acceleration[top], hyb.acceleration[top]
        rms = lambda x: float(np.sqrt(np.mean(x ** 2)))  # noqa: E731
        v = {"uncontrolled_peak": float(np.max(np.abs(au))), "uncontrolled_rms": rms(au),
             "conventional_peak": float(np.max(np.abs(ac))), "conventional_rms": rms(ac),
             "hybrid_peak": float(np.max(np.abs(ah))) if not hyb.diverged else math.nan,
             "hybrid_rms": rms(ah) if not hyb.diverged else math.nan,
             "rms_ratio_conventional": rms(ac) / rms(au),
             "rms_ratio_hybrid": rms(ah) / rms(au) if not hyb.diverged else math.nan,
             "hybrid_vs_conventional_nrms_pct": (nrms_pct(ah, ac) if not hyb.diverged
                                                 else math.inf),
             "diverged": hyb.diverged, "validity": val,
             "flag": None if val["within"] else
             f"beyond the model's validity ({val['measure']})"}
        rows.append(CaseRow(name, rec_name, v, time.perf_counter() - t0))
    return rows


def tlmd_sweep_freqs() -> np.ndarray:
    """§2.6.6: 0.1–3 Hz in 0.05 Hz steps, 0.01 Hz near the two resonances."""
    f = np.arange(0.1, 3.0 + 1e-9, 0.05)
    fine = np.concatenate([np.arange(0.63, 0.83, 0.01), np.arange(0.72, 0.93, 0.01)])
    return np.unique(np.round(np.concatenate([f, fine]), 4))


def _steady(freqs, ms, cs, ks, k2, amp, device, loop=None):
    """Steady-state |x| and |ẍ| of m ẍ + c ẋ + k x = k2 A sin ωt + F_device (harmonic balance:
    the TLCD's head loss linearised at the column amplitude, iterated); ``loop`` the compensated
    table response (reference -> imposed acceleration) of a hybrid test, 1 for the
    conventional test."""
    d: Any = device.masses if device is not None else None
    xs = np.zeros(len(freqs))
    for i, f in enumerate(freqs):
        w = 2 * math.pi * f
        gc = 1.0 if loop is None else loop(f)
        c_eq = d.c_lin if d is not None else 0.0
        for _ in range(30 if device is not None and hasattr(device, "head_loss") else 1):
            dyn = ks - ms * w * w + 1j * w * cs
            if d is not None:
                mapp = d.m_tot + d.m_c ** 2 * w * w / (d.k_lin - d.m_d * w * w + 1j * w * c_eq)
                dyn = dyn - w * w * gc * mapp
            X = k2 * amp / dyn
            if d is None or not hasattr(device, "head_loss"):
                break
            a_t = -w * w * gc * X
            U = abs(d.m_c * a_t / (d.k_lin - d.m_d * w * w + 1j * w * c_eq))
            new = (4 / (3 * math.pi)) * 1000.0 * device.area_m2 * device.head_loss * w * U
            if abs(new - c_eq) <= 1e-6 * max(new, 1e-9):
                break
            c_eq = 0.5 * (c_eq + new)
        xs[i] = abs(X)
    return xs, xs * (2 * math.pi * np.asarray(freqs)) ** 2


def j_indices(xc, ac, xu, au) -> tuple[float, float, float, float]:
    """J1–J4 (Eqs. 2.47–2.50) over the stepped sweep: J1, J2 the peaks; J3, J4 the RMS of the
    worst 200 s dwell (in steady state a dwell's RMS is its amplitude / sqrt 2, so J3 = J1 and
    J4 = J2 here; the thesis's 0.01 differences are its records' transients)."""
    rms = lambda v: float(np.max(v)) / math.sqrt(2.0)  # noqa: E731
    return (float(np.max(xc) / np.max(xu)), float(np.max(ac) / np.max(au)),
            rms(xc) / rms(xu), rms(ac) / rms(au))


def compensated_loop(compensation: str, fs: float, extra_delay_s: float = 0.0):
    """Reference -> imposed table acceleration at f (Hz) for the table of Eq. 2.35 under the
    loop of :func:`rehearse_floor_device` (one computation sample, the hold, ``extra``)."""
    from shakerdesign.hybrid.compensation import (
        _discrete_tf,
        hold_response,
        itrf_compensator,
    )

    tr = preset_transfer("table-eq-2.35")
    comp = itrf_compensator(tr, preset="eq-2.35")
    bd, ad = _discrete_tf(comp, fs)
    n_extra = round(extra_delay_s * fs)
    lead = (1.5 + n_extra) / fs

    def loop(f):
        p = tr.freqresp(np.array([f]))[0] * hold_response(np.array([f]), fs,
                                                          n_extra / fs)[0]
        if compensation == "none":
            return p
        z = np.exp(2j * np.pi * f / fs)
        c = np.polyval(bd, z) / np.polyval(ad, z)
        if compensation == "feedforward":
            c *= 1 + 2j * np.pi * f * lead
        return p * c

    return loop


def tlmd_study(device, *, zeta_x: float, zeta_y: float, amp_m: float = 0.004,
               k2_N_m: float = 11000.0, fs: float = 100.0, compensation: str = "feedforward",
               extra_delay_s: float = 0.0) -> dict:
    """J1–J4 of the TLMD's two directions: conventional, hybrid, and their difference.

    Parameters
    ----------
    device : TLMD
        The two directions.
    zeta_x, zeta_y : float
        The structure's damping ratios.
    amp_m : float
        Actuator amplitude, m (Eq. 2.45).
    k2_N_m : float
        The spring to the actuator (Eq. 2.46).
    fs : float
        Controller rate, Hz.
    compensation : str
        none, itrf or feedforward.
    extra_delay_s : float
        Uncompensated delay, s.

    Returns
    -------
    dict
        Per direction: J1-J4 conventional, hybrid, their difference, the tables, the curves.
    """
    f = tlmd_sweep_freqs()
    out = {}
    for label, dev, k, zeta in (("TMD", device.x, 110000.0, zeta_x),
                                ("TLCD", device.y, 88000.0, zeta_y)):
        ms = 4250.0
        cs = 2 * zeta * math.sqrt(k * ms)
        xu, au = _steady(f, ms, cs, k, k2_N_m, amp_m, None)
        xc, ac = _steady(f, ms, cs, k, k2_N_m, amp_m, dev)
        xh, ah = _steady(f, ms, cs, k, k2_N_m, amp_m, dev,
                         compensated_loop(compensation, fs, extra_delay_s))
        jc, jh = j_indices(xc, ac, xu, au), j_indices(xh, ah, xu, au)
        out[label] = {"conventional": jc, "hybrid": jh,
                      "difference": tuple(b - a for a, b in zip(jc, jh, strict=True)),
                      "table_2_6": TABLE_2_6[label], "table_2_7": TABLE_2_7[label],
                      "freqs": f, "uncontrolled": xu, "controlled": xc, "hybrid_x": xh}
    return out


def mr_study(model, excitations: dict, controllers=("passive:0", "passive:3", "co",
                                                    "mhf:150e3"), *, fs: float = 2000.0,
             compensation: str = "feedforward", extra_delay_samples: int = 0,
             substeps: int = 2, rig=None) -> list[CaseRow]:
    """Hybrid (UTM) against conventional for each controller and excitation (m/s² at 100 Hz).

    The controller runs at ``fs`` in both tests. A switching controller (clipped optimal, MHF)
    decides each sample between 0 and 3 A and the driver follows with its 10 ms lag
    (:data:`~shakerdesign.hybrid.device_tests.DRIVER_RATE_1_S`): at 200 Hz one sample's decision
    moves the current by 39 % of its range, at 1 kHz by 10 %, at 2 kHz by 5 %. The coarser the
    decisions, the more the loop amplifies any perturbation of the state it switches on (the
    transfer system's residual error, the force held over a sample, even the conventional test's
    own integration step), so the comparison runs at 2 kHz, the rate of the shipped ch. 4 study
    job (clipped optimal under Hachinohe, hybrid against conventional: 26.8 % nRMS at 200 Hz,
    4.5 % at 1 kHz, 1.5 % at 2 kHz). For a switching controller the row also gives
    ``conventional_step_nrms_pct``: the conventional test against itself with half the
    integration step, what two simulations of the same switching loop differ by (passive
    currents: about 0.03 %); a hybrid error of that order is the loop's sensitivity, not the
    hybrid test's.

    Parameters
    ----------
    model : object
        With M, C, K.
    excitations : dict
        Name -> m/s² at 100 Hz.
    controllers : tuple of str
        Controller specs.
    fs : float
        Controller rate, Hz.
    compensation : str
        none, itrf or feedforward.
    extra_delay_samples : int
        Uncompensated delay.
    substeps : int
        Sub-steps per sample.
    rig : RigProfile, optional
        The UTM (e.g. :func:`utm_rig`): the hybrid test's drift (stroke), its rate and the
        damper force are checked against its limits; a case beyond them carries
        ``flag = "beyond the UTM's stroke: ..."`` with the peak, the limit and the time, and
        ``utm`` the checks.

    Returns
    -------
    list of CaseRow
        One row per excitation and controller.
    """
    from shakerdesign.hybrid.device_tests import utm_checks

    tr = preset_transfer("utm-servo")
    structure = (model.M, model.C, model.K)
    rows = []
    for ex_name, a100 in excitations.items():
        g = upsample(a100, 100.0, fs)
        bare = simulate_coupled(model.M, model.C, model.K, g, fs)
        for c in controllers:
            t0 = time.perf_counter()
            ch = parse_semiactive(c)
            mono = monolithic_drift_device(structure, 0, ch, g, fs, substeps=substeps)
            hyb = rehearse_drift_device(structure, 0, ch, g, tr,
                                        LoopOptions(fs, compensation, extra_delay_samples,
                                                    substeps))
            peak = float(np.max(np.abs(mono.reference)))
            rms_c = float(np.sqrt(np.mean(mono.reference ** 2)))
            ok = not hyb.diverged
            v: dict[str, Any]
            v = {"peak_drift_mm": 1e3 * peak,
                 "uncontrolled_peak_drift_mm": 1e3 * float(np.max(np.abs(bare.displacement[0]))),
                 "hybrid_vs_conventional_nrms_pct": (
                     nrms_pct(hyb.reference, mono.reference) if ok else math.inf),
                 "hybrid_peak_drift_diff_pct": (
                     100.0 * (float(np.max(np.abs(hyb.reference))) / peak - 1.0) if ok
                     else math.inf),
                 "hybrid_rms_drift_diff_pct": (
                     100.0 * (float(np.sqrt(np.mean(hyb.reference ** 2))) / rms_c - 1.0)
                     if ok else math.inf),
                 "mean_current_A": float(np.mean(np.asarray(mono.current))),
                 "hybrid_mean_current_A": (float(np.mean(np.asarray(hyb.current))) if ok
                                           else math.nan),
                 "diverged": hyb.diverged}
            if ch.kind != "passive":
                fine = monolithic_drift_device(structure, 0, ch, g, fs, substeps=2 * substeps)
                v["conventional_step_nrms_pct"] = nrms_pct(fine.reference, mono.reference)
            v["flag"] = None
            if rig is not None:
                checks = utm_checks(rig, hyb.reference if ok else mono.reference,
                                    hyb.force if ok else mono.force, fs)
                v["utm"] = {c.limit: c.to_dict() for c in checks}
                v["flag"] = beyond_rig(checks)
            rows.append(CaseRow("ch4", f"{ex_name} / {c}", v, time.perf_counter() - t0))
    return rows


def peak_frequency(model, current_A: float, *, amp_m_s2: float = 0.01, fs: float = 100.0,
                   freqs=None, duration_s: float = 20.0) -> float:
    """The frequency of the first-story displacement's peak response to a sine sweep (stepped,
    steady amplitude over the last quarter) at a held current. The stiffening is the damper's
    pre-yield stiffness α A: it shows at small drifts (0.01 m/s² gives drifts of the records
    × 0.05's order); at 0.25 m/s² the damper yields and the peak stays near 0.53 Hz.

    Parameters
    ----------
    model : object
        With M, C, K.
    current_A : float
        The held current.
    amp_m_s2 : float
        Sine amplitude.
    fs : float
        Rate, Hz.
    freqs : array_like, optional
        The steps, Hz.
    duration_s : float
        Each step's length.

    Returns
    -------
    float
        The peak's frequency, Hz.
    """
    freqs = np.arange(0.46, 0.72, 0.03) if freqs is None else freqs
    ch = parse_semiactive(f"passive:{current_A:g}")
    peaks: list[float] = []
    for f in freqs:
        t = np.arange(int(duration_s * fs)) / fs
        g = amp_m_s2 * np.sin(2 * math.pi * f * t)
        r = monolithic_drift_device((model.M, model.C, model.K), 0, ch, g, fs, substeps=2)
        peaks.append(float(np.max(np.abs(r.reference[-len(t) // 4:]))))
    amps = np.array(peaks)
    i = int(np.argmax(amps))
    if 0 < i < len(freqs) - 1:  # parabolic refinement
        y0, y1, y2 = amps[i - 1:i + 2]
        den = y0 - 2 * y1 + y2
        if den != 0:
            return float(freqs[i] + 0.5 * (y0 - y2) / den * (freqs[1] - freqs[0]))
    return float(freqs[i])


def bouc_wen_refit(*, noise_pct: float = 1.0, seed: int = 0, duration_s: float = 12.0,
                   fs: float = 100.0):
    """§4.3.2 on a simulated record: Eq. 4.13's damper under a 0.52 Hz displacement sine of
    rising amplitude, force with seeded noise of
    ``noise_pct`` % of its RMS, refitted from a start 20 % off in every parameter."""
    from dataclasses import replace as _replace

    from shakerdesign.device.boucwen import FIT_KEYS, BoucWen, fit_bouc_wen, simulate_force

    true = BoucWen.eq_4_13()
    t = np.arange(int(duration_s * fs)) / fs
    # amplitudes from 0.05 mm (inside the yield displacement z_max / A = 0.18 mm, where n, β
    # and γ shape the loop) to 20 mm, as a sine test at rising amplitude would
    amp = 5e-5 * (0.02 / 5e-5) ** (t / t[-1])
    x = amp * np.sin(2 * math.pi * 0.52 * t)
    f = simulate_force(true, x, fs)
    rng = np.random.default_rng(seed)
    noisy = f + rng.standard_normal(f.size) * noise_pct / 100 * np.sqrt(np.mean(f ** 2))
    start = _replace(true, **{k: getattr(true, k) * (1.2 if i % 2 else 0.8)
                              for i, k in enumerate(FIT_KEYS) if k not in ("n", "A")},
                     n=0.9 * true.n)
    fit = fit_bouc_wen(x, noisy, fs, start, truth=true)
    clean_nrms = nrms_pct(simulate_force(fit.model, x, fs), f)
    return fit, clean_nrms, (x, noisy, f)


def full_study(*, quick: bool = False) -> dict:
    """Every case of the module doc, with the time each took (s)."""
    from shakerdesign.device.tlcd import TLCD
    from shakerdesign.device.tlmd import TLMD
    from shakerdesign.model.tower5 import tower5_model

    times: dict = {}
    out: dict = {"times_s": times}
    cut = 30.0 if quick else None

    def timed(label, fun):
        t0 = time.perf_counter()
        res = fun()
        times[label] = time.perf_counter() - t0
        return res

    four = ("El Centro", "Hachinohe", "Mexico City", "Northridge")
    M1, C1, K1 = shear_frame(169.7, 14.6, 9914.3, 1)
    tld1 = tld_for(1.23, 0.05, 0.02 * 169.7)
    out["tld_1story"] = timed("§2.6.2 TLD, 1 story", lambda: frame_study(
        "§2.6.2", (M1, C1, K1), tld1, {n: record(n, pga_m_s2=1.0, max_s=cut) for n in four},
        fs=100.0))
    L = 2 * 9.81 / (2 * math.pi * 1.23) ** 2
    tlcd = TLCD(L, 0.8 * L, 4.0 / (1000 * L), 5.0)
    out["tlcd_1story"] = timed("§2.6.4 TLCD, 1 story", lambda: frame_study(
        "§2.6.4", (M1, C1, K1), tlcd, {n: record(n, pga_m_s2=1.0, max_s=cut)
                                     for n in ("El Centro", "Kobe")}, fs=100.0))
    M3, C3, K3 = shear_frame(128.8, 13.52, 33908.0, 3)
    # Table 2.5's ratios depend on the window (the TLD acts on the resonant build-up): its
    # 60 s whatever ``quick``
    rec40 = {n: record(n, pga_m_s2=0.40, max_s=TABLE_2_5_WINDOW_S) for n in four}
    out["tld_3story"] = timed("§2.6.3 TLD, 3 story", lambda: frame_study(
        "§2.6.3", (M3, C3, K3), tld_3story(), rec40, fs=100.0))
    tlmd = TLMD.table_2_4(tmd_zeta=0.08, head_loss=8.0)
    out["tlmd"] = timed("§2.6.5-2.6.7 TLMD", lambda: tlmd_study(
        tlmd, zeta_x=TLMD_ZETA["x"], zeta_y=TLMD_ZETA["y"]))
    model = tower5_model()
    t = np.arange(2000) / 100.0
    ex = {f"sine {CH4_SINE_HZ:g} Hz": CH4_SINE_M_S2 * np.sin(2 * math.pi * CH4_SINE_HZ * t)}
    ex.update({n: record(n, scale=0.05, max_s=20.0) for n in
               ("El Centro", "Hachinohe", "Kobe", "Northridge")})
    out["mr"] = timed("ch. 4 MR damper", lambda: mr_study(model, ex, rig=utm_rig()))
    out["peak_shift"] = timed("ch. 4 peak vs current", lambda: {
        i: peak_frequency(model, i) for i in (0.0, 1.0, 3.0)})
    out["refit"] = timed("§4.3.2 Bouc-Wen refit", lambda: bouc_wen_refit(noise_pct=0.2))
    out["delay_table"] = timed("hybrid error vs delay", lambda: error_vs_delay(
        M3, C3, K3, tld_3story(), rec40["El Centro"][:2000],
        model, ex[f"sine {CH4_SINE_HZ:g} Hz"][:1000]))
    out["total_s"] = sum(times.values())
    return out


#: the structure's damping ratios of the TLMD model in x and y (not printed): identified with
#: the rubber's damping ratio (0.08) and the orifice's head loss (8) on a grid so that the
#: conventional J1-J4 come closest to Table 2.6
TLMD_ZETA = {"x": 0.008, "y": 0.008}


def error_vs_delay(M, C, K, device, ground100, model, sine100, delays=(0, 2, 5)) -> list:
    """The hybrid test's own error (nRMS % against the conventional test) against the extra
    uncompensated delay (samples) for each compensation: the TLD frame (100 Hz) and the MR
    damper at 0 A (200 Hz).

    Parameters
    ----------
    M, C, K : ndarray
        The frame.
    device : TLD
        On its top floor.
    ground100 : ndarray
        Record, m/s² at 100 Hz.
    model : object
        The tower (M, C, K).
    sine100 : ndarray
        The sine, m/s² at 100 Hz.
    delays : tuple of int
        Extra delays, samples.

    Returns
    -------
    list of dict
        One row per compensation and delay.
    """
    rows = []
    top = M.shape[0] - 1
    g = ground100
    conv = simulate_coupled(M, C, K, g, 100.0, device=device, floor_index=top, substeps=2)
    tr = preset_transfer("table-eq-2.35")
    gs = upsample(sine100, 100.0, 200.0)
    ch = parse_semiactive("passive:0")
    mono = monolithic_drift_device((model.M, model.C, model.K), 0, ch, gs, 200.0, substeps=2)
    utm = preset_transfer("utm-servo")
    for comp in ("none", "itrf", "feedforward"):
        for d in delays:
            hy = rehearse_floor_device(M, C, K, top, device, g, tr, LoopOptions(100.0, comp, d, 2))
            e1 = math.inf if hy.diverged else nrms_pct(hy.acceleration[top], conv.acceleration[top])
            hm = rehearse_drift_device((model.M, model.C, model.K), 0, ch, gs, utm,
                                       LoopOptions(200.0, comp, d, 2))
            e2 = math.inf if hm.diverged else nrms_pct(hm.reference, mono.reference)
            rows.append({"compensation": comp, "extra_delay_samples": d,
                         "tld_top_accel_nrms_pct": e1, "mr_drift_nrms_pct": e2})
    return rows
