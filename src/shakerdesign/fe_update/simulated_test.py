"""White-noise tests with known answers: a model and its exciter simulated like the real test.

The HMD's absolute acceleration (the command of the coupled plant, Eq. 3.19) is band-limited
white noise; the floors' absolute accelerations are simulated by the plant's exact FOH
discretisation; every recorded channel gets independent Gaussian sensor noise of a given share
of its own RMS. A channel can be made dead (a constant near zero, as a broken cable reads) or
noisy (extra noise). The answer the identification must find is the model's own poles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.fe_update.frf import FRFEstimate
from shakerdesign.fe_update.testdata import TestRecord, floor_channel
from shakerdesign.model.building import BuildingModel, modal_analysis

__all__ = ["KnownModes", "known_modes", "modal_frf", "WhiteNoiseTest", "simulate_whitenoise_test",
           "identify_simulated_test"]


@dataclass
class KnownModes:
    """The model's damped modes: frequencies |lambda| / 2 pi (Hz) and ratios -Re/|lambda|."""

    natural_freq_hz: np.ndarray
    damping_ratio: np.ndarray

    def to_dict(self) -> dict:
        return {"natural_freq_hz": self.natural_freq_hz.tolist(),
                "damping_ratio": self.damping_ratio.tolist()}


def known_modes(model: BuildingModel) -> KnownModes:
    """Poles of the damped model (first-order form), upper half-plane, increasing frequency.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.simulated_test import known_modes
    >>> from shakerdesign.model.building import BuildingModel
    >>> M, K = np.diag([1000.0]), np.diag([4e3 * np.pi**2])  # 1 Hz
    >>> C = np.diag([0.02 * 2 * np.sqrt(4e3 * np.pi**2 * 1000.0)])  # 2 % damping
    >>> modes = known_modes(BuildingModel(M, K, C, [1]))
    >>> modes.natural_freq_hz.round(6), modes.damping_ratio.round(6)
    (array([1.]), array([0.02]))
    """
    if model.C is None:
        raise InputError("known modes: the model has no damping matrix C")
    n = model.n_dofs
    m_inv = np.linalg.inv(model.M)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-m_inv @ model.K, -m_inv @ model.C]])
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    return KnownModes(np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam))


def modal_frf(natural_freq_hz: Sequence[float], damping_ratio: Sequence[float],
              shapes: Sequence[Sequence[float]], *, f_max_hz: float = 5.0,
              n_freq: int = 501) -> FRFEstimate:
    """Noise-free FRFs with known modes: the sum of the modes' accelerance terms.

    H_o(s) = sum_r phi_r[o] s^2 / (s^2 + 2 zeta_r w_r s + w_r^2) at s = j 2 pi f, f from 0 to
    ``f_max_hz`` in ``n_freq`` bins; coherence 1 over 10 averages, outputs ``1:acceleration`` ...

    Parameters
    ----------
    natural_freq_hz, damping_ratio : sequence of float
        The modes' frequencies (Hz) and damping ratios.
    shapes : sequence of sequences of float
        Each mode's shape, one value per output.
    f_max_hz : float
        The highest frequency of the grid, Hz.
    n_freq : int
        Bins from 0 to ``f_max_hz``.

    Returns
    -------
    FRFEstimate
        Accelerances (H1 = H2) with coherence 1.

    Examples
    --------
    >>> from shakerdesign.fe_update.simulated_test import modal_frf
    >>> frf = modal_frf([1.0], [0.02], [[1.0, 0.5]])
    >>> frf.h1.shape, abs(frf.h1[:, 100]).round(6)  # at resonance: 1 / (2 zeta) per shape
    ((2, 501), array([25. , 12.5]))
    """
    f = np.linspace(0.0, f_max_hz, n_freq)
    s = 2j * np.pi * f
    h = np.zeros((len(shapes[0]), f.size), dtype=complex)
    for fn, zeta, phi in zip(natural_freq_hz, damping_ratio, shapes, strict=True):
        w = 2 * np.pi * fn
        h = h + np.outer(phi, s**2 / (s**2 + 2 * zeta * w * s + w**2))
    names = [f"{i + 1}:acceleration" for i in range(h.shape[0])]
    return FRFEstimate(freq=f, h1=h, h2=h, coherence=np.ones(h.shape), nperseg=2 * (n_freq - 1),
                       n_averages=10, output_names=names)


@dataclass(frozen=True)
class WhiteNoiseTest:
    """The exciter and the recording of a simulated white-noise test (defaults: the tower's).

    Attributes
    ----------
    hmd_mass_kg, hmd_floor : float, int
        The HMD's moving mass (kg) and its floor.
    duration_s, fs : float
        Record length (s) and sampling rate (Hz); defaults those of ``whitenoise_01``.
    band_hz : (f_lo, f_hi)
        Band of the white-noise HMD acceleration (4th-order Butterworth band-pass), Hz.
    accel_rms : float
        RMS of the HMD acceleration, m/s^2.
    noise : float
        Sensor noise of every channel as a share of its RMS (0.05 = 5 %).
    stiffness_drift : float
        Relative change of the stiffness at mid-record (0.02: K x 1.02 for the second half,
        frequencies 1 % up): a slightly time-varying building whose resonances split.
    """

    hmd_mass_kg: float = 1500.0
    hmd_floor: int = 5
    duration_s: float = 409.6
    fs: float = 100.0
    band_hz: tuple[float, float] = (0.1, 10.0)
    accel_rms: float = 0.5
    noise: float = 0.05
    stiffness_drift: float = 0.0


def simulate_whitenoise_test(
    model: BuildingModel,
    test: WhiteNoiseTest | None = None,
    *,
    seed: int = 0,
    dead: Sequence[str] = (),
    noisy: Mapping[str, float] | None = None,
) -> TestRecord:
    """A white-noise test through the HMD on ``model``, recorded like ``whitenoise_01``.

    Parameters
    ----------
    model : BuildingModel
        The test building (with damping).
    test : WhiteNoiseTest, optional
        The HMD, the excitation, the record length and rate, the sensor noise (default the
        tower's test, :class:`WhiteNoiseTest`).
    seed : int
        Seed of the excitation and the noise.
    dead : sequence of str
        Channels recorded dead: a constant offset with 1e-6 m/s^2 of noise.
    noisy : mapping str -> float
        Channels with a larger noise share (e.g. ``{"2:acceleration": 0.5}``).

    Returns
    -------
    TestRecord
        Channels ``hmd`` and ``1:acceleration`` .. ``N:acceleration`` (m/s^2),
        ``source["known_modes"]`` the answer.
    """
    from shakerdesign.model.exciters import HMD

    t = test or WhiteNoiseTest()
    hmd_mass_kg, hmd_floor, duration_s, fs = t.hmd_mass_kg, t.hmd_floor, t.duration_s, t.fs
    band_hz, accel_rms, noise = t.band_hz, t.accel_rms, t.noise
    n = int(round(duration_s * fs))
    if n < 16:
        raise InputError(f"simulated test: {duration_s} s at {fs} Hz is too short")
    rng = np.random.default_rng(seed)
    sos = signal.butter(4, band_hz, btype="bandpass", fs=fs, output="sos")
    u = signal.sosfilt(sos, rng.standard_normal(n))
    u *= accel_rms / np.std(u)
    floors = [f"acceleration:{d}" for d in model.dofs]

    def record(m: BuildingModel, part: np.ndarray) -> np.ndarray:
        plant = HMD(hmd_mass_kg, hmd_floor).couple(m)
        return plant.select(outputs=floors).discretize(1.0 / fs).simulate(part[None, :])

    if t.stiffness_drift:
        half = n // 2
        later = BuildingModel(model.M, model.K * (1 + t.stiffness_drift), model.C,
                              list(model.dofs), name=f"{model.name} drifted")
        y = np.hstack([record(model, u[:half]), record(later, u[half:])])
    else:
        y = record(model, u)
    names = ["hmd"] + [f"{d}:acceleration" for d in model.dofs]
    data = np.vstack([u, y])
    # a floor's channel named in any spelling the readers take (``floor2``, ``2:acceleration``)
    dead = [floor_channel(c) for c in dead]
    noisy = {floor_channel(c): v for c, v in (noisy or {}).items()}
    for name in list(dead) + list(noisy):
        if name not in names:
            raise InputError(f"simulated test: no channel {name!r}; channels {names}")
    for i, name in enumerate(names):
        share = noisy.get(name, noise)
        data[i] = data[i] + share * np.std(data[i]) * rng.standard_normal(n)
        if name in dead:
            data[i] = 1e-3 + 1e-6 * rng.standard_normal(n)
    answer = known_modes(model)
    return TestRecord(data=data, fs=fs, channels=names, units=["m/s^2"] * len(names),
                      source={"simulated": True, "seed": int(seed), "noise": float(noise),
                              "dead": list(dead), "noisy": noisy,
                              "known_modes": answer.to_dict()})


@dataclass
class SimulatedTestResult:
    """One simulated test identified: errors against the known modes, spurious and missing."""

    seed: int
    dead: list[str]
    noisy: dict
    freq_rel_error: np.ndarray  # per known mode, NaN where not found
    damping_rel_error: np.ndarray
    n_spurious: int
    reported_dead: list[str]
    reported_noisy: list[str]
    participation: np.ndarray | None = None  # per known mode, see identify_simulated_test
    n_candidates: int = 0
    #: the frequencies the identification reports as its modes' (the counted ones), and its
    #: candidates' apart, Hz
    natural_freq_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    candidate_freq_hz: list[float] = field(default_factory=list)

    @property
    def found_all(self) -> bool:
        return bool(np.all(np.isfinite(self.freq_rel_error)))

    def to_dict(self) -> dict:
        return {"seed": self.seed, "dead": list(self.dead), "noisy": dict(self.noisy),
                "freq_rel_error": [None if not np.isfinite(v) else float(v)
                                   for v in self.freq_rel_error],
                "damping_rel_error": [None if not np.isfinite(v) else float(v)
                                      for v in self.damping_rel_error],
                "n_spurious": self.n_spurious, "reported_dead": list(self.reported_dead),
                "reported_noisy": list(self.reported_noisy), "n_candidates": self.n_candidates,
                "participation": None if self.participation is None
                else self.participation.tolist()}


def participation(model: BuildingModel, floor: int) -> np.ndarray:
    """How strongly an exciter on ``floor`` drives each mode, as seen at the floors:
    |phi_k(floor)| * max|phi_k| / max_j(|phi_j(floor)| * max|phi_j|), mass-normalised shapes
    (1 for the best-driven mode).

    Examples
    --------
    >>> from shakerdesign.fe_update.simulated_test import participation
    >>> from shakerdesign.model.tower5 import tower5_model
    >>> participation(tower5_model(), 5).round(2).tolist()
    [1.0, 0.8, 0.81, 0.62, 0.33]
    """
    res = modal_analysis(model)
    phi = res.mode_shapes
    row = [str(d) for d in model.dofs].index(str(floor))
    p = np.abs(phi[row]) * np.max(np.abs(phi), axis=0)
    return p / p.max()


def identify_simulated_test(model: BuildingModel, seed: int, *, dead: Sequence[str] = (),
                            noisy: Mapping[str, float] | None = None, n_bootstrap: int = 0,
                            match_tol: float = 0.03, test: WhiteNoiseTest | None = None,
                            **identify_kw) -> SimulatedTestResult:
    """Simulate one white-noise test of ``model`` and identify it as the tower preset does.

    The floor channels in floor order are the outputs, the HMD acceleration the input, with the
    preset's 8 Hz low-pass and 0.15-8 Hz band. An identified mode within ``match_tol`` of a
    known one is that mode; any other is spurious.

    Parameters
    ----------
    model : BuildingModel
        The simulated building (with damping); its poles are the answer.
    seed : int
        Seed of the excitation and the sensor noise.
    dead, noisy : see :func:`simulate_whitenoise_test`
        Dead channels and channels with extra noise.
    n_bootstrap : int
        Bootstrap resamples of the identification (0: no COV, faster).
    match_tol : float
        Relative frequency distance within which an identified mode is a known one.
    test : WhiteNoiseTest, optional
        The simulated test (exciter floor, length, noise, stiffness drift).
    **identify_kw
        Fields of :class:`.identify.IdentifyOptions` (e.g. ``method="peaks"``).

    Returns
    -------
    SimulatedTestResult

    Examples
    --------
    >>> from shakerdesign.fe_update.simulated_test import identify_simulated_test
    >>> from shakerdesign.model.tower5 import tower5_model
    >>> res = identify_simulated_test(tower5_model(), seed=1, method="peaks")
    >>> res.found_all, res.n_spurious, bool(abs(res.freq_rel_error).max() < 0.01)
    (True, 0, True)
    """
    from shakerdesign.fe_update.identify import PRESET_SETTINGS, IdentifyOptions, identify_test

    rec = simulate_whitenoise_test(model, test, seed=seed, dead=dead, noisy=noisy)
    preset = PRESET_SETTINGS["tower5-whitenoise"]
    outputs = [f"{d}:acceleration" for d in model.dofs]
    progress = identify_kw.pop("progress", None)
    options = IdentifyOptions(input_name="hmd", outputs=outputs,
                              lowpass_hz=preset["lowpass_hz"], f_range=preset["f_range"],
                              n_bootstrap=n_bootstrap, seed=seed, **identify_kw)
    run = identify_test(rec, options, progress=progress)
    truth = known_modes(model)
    f_err = np.full(truth.natural_freq_hz.size, np.nan)
    z_err = np.full(truth.natural_freq_hz.size, np.nan)
    spurious = 0
    q = run.ident.quality
    status = q.status if q is not None else ["mode"] * len(run.ident.modes)
    for m, st in zip(run.ident.modes, status, strict=True):
        if st != "mode":
            continue  # a candidate is reported, not counted
        rel = np.abs(m.natural_freq_hz / truth.natural_freq_hz - 1)
        k = int(np.argmin(rel))
        if rel[k] <= match_tol and not np.isfinite(f_err[k]):
            f_err[k] = m.natural_freq_hz / truth.natural_freq_hz[k] - 1
            z_err[k] = m.damping_ratio / truth.damping_ratio[k] - 1
        else:
            spurious += 1
    channels = run.ident.channels
    return SimulatedTestResult(
        seed=int(seed), dead=[floor_channel(c) for c in dead],
        noisy={floor_channel(c): v for c, v in (noisy or {}).items()}, freq_rel_error=f_err,
        damping_rel_error=z_err, n_spurious=spurious,
        reported_dead=[c.name for c in channels if c.status == "dead"],
        reported_noisy=[c.name for c in channels if c.status == "noisy"],
        participation=participation(model, (test or WhiteNoiseTest()).hmd_floor),
        n_candidates=sum(st == "candidate" for st in status),
        natural_freq_hz=run.ident.natural_freq_hz,
        candidate_freq_hz=[m.natural_freq_hz for m in run.ident.candidate_modes])
