"""Across-wind floor forces: a seeded synthetic generator, a calibration, and a record loader.

The 76-story benchmark (Yang, Agrawal, Samali & Wu 2004) drives its model with across-wind floor
forces measured in a wind tunnel. Those records are not available here, so this module makes a
statistically comparable substitute for a tall square-plan building (thesis §3.1.2, Fig. 3.3(d))
and reads a user's own record when there is one.

The synthetic model, every parameter of which is a field of :class:`AcrossWindParameters` and is
written into :attr:`WindLoad.metadata`:

* **Mean wind profile** (power law): ``U(z) = U_H (z / H)**alpha``. Defaults: roof speed
  ``U_H = 47.25 m/s`` and ``alpha = 0.365`` (city-centre terrain), the values the project brief
  quotes for the benchmark's design wind.
* **Sectional across-wind (lift) force spectrum**, Vickery & Clark (1972) / Vickery & Basu
  (1983) Gaussian vortex-shedding model, one-sided, in Hz::

      S_CL(f, z) = sigma_CL**2 / (sqrt(pi) * B * f_s(z)) * exp(-((1 - f / f_s(z)) / B)**2)
      f_s(z)     = St * U(z) / b
      S_F(f, z)  = (0.5 * rho * U(z)**2 * b * h_z)**2 * S_CL(f, z)      [N^2/Hz per floor]

  with building width ``b = 42 m``, tributary height ``h_z`` (storey height ``H / n = 306.1 / 76
  = 4.028 m``, half of it at the roof), Strouhal number ``St = 0.10`` (square sections,
  0.08–0.12 in turbulent boundary-layer flow), bandwidth ``B = 0.30`` (turbulent flow broadens
  the shedding peak; Vickery & Basu use 0.1–0.3, the upper end for square prisms in city
  terrain), RMS sectional lift coefficient ``sigma_CL = 0.10`` and air density ``rho = 1.22
  kg/m^3``. The Gaussian's integral over f > 0 is sigma_CL**2 up to exp(-1/B**2) ≈ 1.5e-5.
* **Vertical coherence**, Davenport type with the mean speed at the pair's mid-height::

      coh_ij(f) = exp(-c_z * f * |z_i - z_j| / U((z_i + z_j) / 2)),   c_z = 10

  (real, so the cross-spectra have no phase lag). Vortex-shedding forces are in fact better
  correlated near f_s than this; ``c_z`` is a parameter.
* **Synthesis**: spectral representation (Shinozuka & Deodatis 1991, 1996). At each frequency
  ``f_k = k * fs / N`` (k = 1 .. f_max / df) the cross-spectral matrix ``G(f_k) = D coh D`` with
  ``D = diag(sqrt(S_F))`` is factored as ``H H^T`` (Cholesky, stacked over frequencies); then
  ``F_j(t) = sum_m sum_k |H_jm(f_k)| sqrt(2 df) cos(2 pi f_k t + phi_mk)`` with independent
  uniform phases ``phi_mk`` from ``numpy.random.default_rng(seed)``, summed by one inverse real
  FFT. The record is periodic with period N/fs and has exactly zero mean (no f = 0 term; the
  mean across-wind force on a symmetric section is zero).

Calibration (:func:`calibrate_wind`) scales all forces by one factor so that the uncontrolled
building's RMS absolute acceleration at a chosen floor has a chosen value (default 0.10 m/s^2 at
floor 75, the benchmark's order). This is what makes the synthetic record a stand-in for the
wind-tunnel one: the shape of the spectrum and the coherence come from the model above, the level
from the calibration.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy import signal

from shakerdesign.core.errors import InputError
from shakerdesign.core.jsonio import jsonable as _jsonable
from shakerdesign.core.records import SampledRecord
from shakerdesign.loads import check_record_length

__all__ = [
    "AcrossWindParameters",
    "WindLoad",
    "mean_wind_speed",
    "floor_heights",
    "across_wind_psd",
    "vertical_coherence",
    "cross_spectral_matrix",
    "synthetic_across_wind",
    "acceleration_response",
    "calibrate_wind",
    "check_wind_fits",
]

SPECTRUM_NAME = "Vickery-Clark (1972) / Vickery-Basu (1983) Gaussian across-wind lift spectrum"
SPECTRUM_FORMULA = (
    "S_F(f,z) = (0.5 rho U(z)^2 b h_z)^2 sigma_CL^2 / (sqrt(pi) B f_s(z)) "
    "exp(-((1 - f/f_s(z))/B)^2), f_s(z) = St U(z)/b, U(z) = U_H (z/H)^alpha; "
    "coh_ij(f) = exp(-c_z f |z_i - z_j| / U((z_i + z_j)/2))"
)
SYNTHESIS = "spectral representation, Shinozuka & Deodatis (1991, 1996), Cholesky + inverse FFT"
# Frequencies per Cholesky batch: bounds the (batch, n, n) working arrays to a few tens of MB.
_BATCH = 256


@dataclass(frozen=True)
class AcrossWindParameters:
    """Parameters of the synthetic across-wind load (defaults: the 76-story benchmark tower).

    Attributes
    ----------
    height : float
        Building height H, m (306.1).
    width : float
        Across-wind breadth b of the square plan, m (42).
    n_floors : int
        Number of floors; floor i is at z_i = i * H / n_floors (floor 76 at the roof).
    roof_speed : float
        Mean wind speed at the roof U_H, m/s.
    alpha : float
        Power-law exponent of the mean wind profile.
    strouhal : float
        Strouhal number St of the section.
    bandwidth : float
        Bandwidth B of the Gaussian shedding peak (relative to f_s).
    rms_lift : float
        RMS sectional lift coefficient sigma_CL.
    air_density : float
        rho, kg/m^3.
    coherence_decay : float
        Davenport decay coefficient c_z of the vertical coherence.
    """

    height: float = 306.1
    width: float = 42.0
    n_floors: int = 76
    roof_speed: float = 47.25
    alpha: float = 0.365
    strouhal: float = 0.10
    bandwidth: float = 0.30
    rms_lift: float = 0.10
    air_density: float = 1.22
    coherence_decay: float = 10.0

    @property
    def storey_height(self) -> float:
        return self.height / self.n_floors

    def to_dict(self) -> dict:
        out = asdict(self)
        out["storey_height"] = self.storey_height
        return out


def floor_heights(params: AcrossWindParameters, floors=None) -> tuple[np.ndarray, np.ndarray]:
    """Heights z (m) and tributary heights h_z (m) of the given floors (default all, 1 = lowest).

    A floor carries the facade from half a storey below to half a storey above it; the roof only
    the half below.
    """
    floors = np.arange(1, params.n_floors + 1) if floors is None else np.asarray(floors, int)
    if floors.size == 0 or floors.min() < 1 or floors.max() > params.n_floors:
        raise InputError(f"wind generator: floors must lie in 1..{params.n_floors}")
    z = floors * params.storey_height
    trib = np.where(floors == params.n_floors, 0.5, 1.0) * params.storey_height
    return z, trib


def mean_wind_speed(z, params: AcrossWindParameters) -> np.ndarray:
    """Power-law mean wind speed U(z) = U_H (z/H)^alpha, m/s."""
    return params.roof_speed * (np.asarray(z, dtype=float) / params.height) ** params.alpha


def across_wind_psd(freq, floors, params: AcrossWindParameters | None = None) -> np.ndarray:
    """One-sided PSD of the across-wind force on each floor, N^2/Hz, shape (n_floors, n_freq).

    The Vickery–Clark Gaussian lift spectrum of the module docstring, scaled by the dynamic
    pressure and the facade area b * h_z of each floor.
    """
    params = params or AcrossWindParameters()
    f = np.atleast_1d(np.asarray(freq, dtype=float))
    z, trib = floor_heights(params, floors)
    u = mean_wind_speed(z, params)
    fs_shed = params.strouhal * u / params.width
    force_scale = 0.5 * params.air_density * u**2 * params.width * trib
    b = params.bandwidth
    shape = np.exp(-(((1.0 - f[None, :] / fs_shed[:, None]) / b) ** 2))
    s_cl = params.rms_lift**2 / (math.sqrt(math.pi) * b * fs_shed[:, None]) * shape
    return force_scale[:, None] ** 2 * s_cl


def vertical_coherence(freq, floors, params: AcrossWindParameters | None = None) -> np.ndarray:
    """Davenport coherence between floors, shape (n_freq, n_floors, n_floors)."""
    params = params or AcrossWindParameters()
    f = np.atleast_1d(np.asarray(freq, dtype=float))
    z, _ = floor_heights(params, floors)
    dz = np.abs(z[:, None] - z[None, :])
    u_mid = mean_wind_speed(0.5 * (z[:, None] + z[None, :]), params)
    return np.exp(-params.coherence_decay * f[:, None, None] * (dz / u_mid)[None, :, :])


def cross_spectral_matrix(freq, floors, params: AcrossWindParameters | None = None) -> np.ndarray:
    """Target cross-spectral density G_ij(f) = sqrt(S_i S_j) coh_ij, N^2/Hz, (n_freq, n, n)."""
    root = np.sqrt(across_wind_psd(freq, floors, params)).T
    return root[:, :, None] * vertical_coherence(freq, floors, params) * root[:, None, :]


def _factor(coh: np.ndarray) -> np.ndarray:
    """A lower factor L with L L^T = coh for each stacked matrix (Cholesky; eigen fallback).

    The mid-height Davenport matrix is not guaranteed positive definite; when Cholesky refuses, a
    symmetric square root with negative eigenvalues clipped to zero is used instead (its product
    still reproduces coh wherever coh is a valid spectral matrix).
    """
    try:
        return np.linalg.cholesky(coh)
    except np.linalg.LinAlgError:
        lam, vec = np.linalg.eigh(coh)
        return vec * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]


@dataclass
class WindLoad(SampledRecord):
    """Per-floor wind forces (a :class:`~shakerdesign.core.records.SampledRecord`: one channel
    ``"floor N"`` in N per floor, t0 = 0).

    Attributes
    ----------
    forces : ndarray, shape (n_floors, N)
        Force on each floor, N, time along the last axis, sample n at t = n / fs.
    fs : float
        Sampling rate, Hz.
    floors : list of int
        Floor label of each row (1 = lowest floor), matching the model's DOF labels.
    metadata : dict
        Provenance: for a synthetic load the spectrum name and formula, every parameter, the
        seed, duration, fs and cutoff; for a file its path and unit; ``calibration`` once
        :func:`calibrate_wind` has scaled it; ``lumping`` once lumped onto a reduced model.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> wind = sd.WindLoad(np.zeros((2, 50)), fs=10.0, floors=[3, 4])
    >>> wind.floors, wind.forces.shape
    ([3, 4], (2, 50))
    """

    forces: np.ndarray
    fs: float
    floors: list[int]
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        self.forces = np.atleast_2d(np.asarray(self.forces, dtype=float))
        self.floors = [int(f) for f in self.floors]
        self.fs = float(self.fs)

    @property
    def samples(self) -> np.ndarray:
        """The forces, floors x N, N."""
        return self.forces

    @property
    def channels(self) -> list[str]:  # type: ignore[override]
        return [f"floor {f}" for f in self.floors]

    @property
    def units(self) -> list[str]:  # type: ignore[override]
        return ["N"] * len(self.floors)

    @property
    def t0(self) -> float:  # type: ignore[override]
        return 0.0

    @property
    def provenance(self) -> dict:
        """Spectrum, parameters and seed, or the file (``metadata``)."""
        return self.metadata

    @property
    def duration(self) -> float:
        """Old name of :attr:`duration_s`, s."""
        return self.duration_s

    def row(self, floor: int) -> np.ndarray:
        """Force history of one floor label."""
        try:
            return self.forces[self.floors.index(int(floor))]
        except ValueError:
            raise InputError(f"wind load has no floor {floor} (floors {self.floors})") from None

    def scaled(self, factor: float, **extra) -> WindLoad:
        """A copy with every force multiplied by ``factor`` (metadata entries added from extra)."""
        return replace(self, forces=self.forces * factor,
                       metadata={**self.metadata, **extra})

    def transformed(self, L: np.ndarray, floors, **extra) -> WindLoad:
        """A copy with forces ``L @ forces`` on new floors (e.g. lumped onto a reduced model)."""
        L = np.asarray(L, dtype=float)
        if L.shape[1] != self.forces.shape[0] or L.shape[0] != len(floors):
            raise InputError(f"wind load: transformation of shape {L.shape} does not map "
                             f"{self.forces.shape[0]} floors onto {len(floors)}")
        return WindLoad(L @ self.forces, self.fs, list(floors), {**self.metadata, **extra})

    def to_dict(self, include_forces: bool = False) -> dict:
        """JSON-able description: sampling, floors, RMS/peak force per floor, metadata."""
        out = {
            "fs_hz": self.fs,
            "n_samples": self.n_samples,
            "duration_s": self.duration_s,
            "floors": self.floors,
            "unit": "N",
            "rms_force_N": np.sqrt(np.mean(self.forces**2, axis=-1)).tolist(),
            "peak_force_N": np.max(np.abs(self.forces), axis=-1).tolist(),
            "metadata": _jsonable(self.metadata),
        }
        if include_forces:
            out["forces"] = self.forces.tolist()
        return out

    def save(self, path) -> Path:
        """Write to ``.npz`` or ``.h5``/``.hdf5`` (forces in N, fs, floors, time, metadata JSON).

        :func:`read_wind` reads both back.
        """
        path = Path(path)
        meta = json.dumps(_jsonable(self.metadata))
        suffix = path.suffix.lower()
        if suffix == ".npz":
            np.savez(path, forces=self.forces, fs=self.fs, floors=np.asarray(self.floors),
                     metadata=np.asarray(meta), unit=np.asarray("N"))
        elif suffix in (".h5", ".hdf5"):
            import h5py

            with h5py.File(path, "w") as handle:
                dset = handle.create_dataset("forces", data=self.forces)
                dset.attrs["unit"] = "N"
                dset.attrs["layout"] = "floors x samples"
                handle.create_dataset("time", data=self.time)
                handle.create_dataset("floors", data=np.asarray(self.floors))
                handle.attrs["fs"] = self.fs
                handle.attrs["metadata"] = meta
        else:
            raise InputError(f"{path}: wind loads are saved as .npz or .h5; got {path.suffix!r}")
        return path


def synthetic_across_wind(duration: float = 900.0, fs: float = 10.0, seed: int = 0, *,
                          params: AcrossWindParameters | None = None, floors=None,
                          f_max: float = 2.0) -> WindLoad:
    """Generate seeded across-wind floor forces by spectral representation.

    Parameters
    ----------
    duration : float
        Record length, s; N = round(duration * fs) samples (the record's period).
    fs : float
        Sampling rate, Hz.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same record.
    params : AcrossWindParameters, optional
        Building, wind and spectrum parameters (default: the 76-story benchmark tower).
    floors : sequence of int, optional
        Floors to generate (default all ``params.n_floors``). A subset gives exactly the joint
        statistics of those floors, not the same numbers as the corresponding rows of a full run.
    f_max : float
        Cutoff, Hz: frequencies above it carry no energy (the spectrum is negligible beyond a few
        times f_s ≈ 0.11 Hz, and the modes that matter are below 2 Hz). Limited to below fs/2.

    Returns
    -------
    WindLoad
        Forces in N with the spectrum, all parameters, seed and sampling in ``metadata``.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> wind = sd.synthetic_across_wind(60.0, 10.0, seed=1, floors=[1, 2])
    >>> wind.forces.shape, wind.fs, wind.floors
    ((2, 600), 10.0, [1, 2])
    """
    params = params or AcrossWindParameters()
    if not (duration > 0 and fs > 0 and f_max > 0):
        raise InputError("wind generator: duration, fs and f_max must be positive")
    check_record_length(duration * fs, f"wind generator: {duration:g} s at {fs:g} Hz")
    n = int(round(duration * fs))
    if n < 4:
        raise InputError(f"wind generator: {duration} s at {fs} Hz gives fewer than 4 samples")
    floors = list(range(1, params.n_floors + 1)) if floors is None else [int(f) for f in floors]
    df = fs / n
    k_max = min(int(math.floor(f_max / df + 1e-9)), (n - 1) // 2)
    freq = np.arange(1, k_max + 1) * df
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(k_max, len(floors)))
    root_psd = np.sqrt(across_wind_psd(freq, floors, params)).T  # (K, n_floors)
    spectrum = np.zeros((len(floors), n // 2 + 1), dtype=complex)
    for start in range(0, k_max, _BATCH):
        sl = slice(start, min(start + _BATCH, k_max))
        # H = D L with L L^T = coh, so that H H^T = D coh D = G.
        lower = _factor(vertical_coherence(freq[sl], floors, params))
        amp = root_psd[sl, :, None] * lower
        spectrum[:, 1 + sl.start:1 + sl.stop] = np.einsum(
            "kjm,km->jk", amp, np.exp(1j * phases[sl]))
    spectrum *= math.sqrt(2.0 * df)
    # sum_k Re(c_k exp(i 2 pi k m / N)) = (N / 2) irfft(c) when c_0 = 0 and no Nyquist term.
    forces = np.fft.irfft(spectrum, n=n, axis=-1) * (n / 2.0)
    metadata = {
        "generator": "shakerdesign.loads.wind.synthetic_across_wind",
        "spectrum": SPECTRUM_NAME,
        "formula": SPECTRUM_FORMULA,
        "synthesis": SYNTHESIS,
        "parameters": params.to_dict(),
        "seed": seed,
        "duration_s": n / fs,
        "fs_hz": fs,
        "f_max_hz": float(freq[-1]) if k_max else 0.0,
        "n_frequencies": k_max,
        "shedding_frequency_roof_hz": params.strouhal * params.roof_speed / params.width,
        "calibration": None,
    }
    return WindLoad(forces, fs, floors, metadata)


def _state_space(model):
    """Continuous state space: x = [q; dq/dt], inputs floor forces, outputs floor accelerations."""
    n = model.n_dofs
    Minv = np.linalg.inv(model.M)
    C = model.C if model.C is not None else np.zeros((n, n))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ model.K, -Minv @ C]])
    B = np.vstack([np.zeros((n, n)), Minv])
    Cacc = np.hstack([-Minv @ model.K, -Minv @ C])
    return A, B, Cacc, Minv


def acceleration_response(load: WindLoad, model, floors) -> np.ndarray:
    """Absolute acceleration (m/s^2) of the given floors under the load, from rest.

    Exact for forces varying linearly between samples (scipy.signal.lsim, first-order hold),
    including the direct feedthrough M^-1 f. The building is fixed-base, so relative and
    absolute accelerations coincide.
    """
    check_wind_fits(load, model)
    A, B, Cacc, Minv = _state_space(model)
    rows = [model.index(f) for f in np.atleast_1d(floors)]
    order = [load.floors.index(d) for d in model.dofs]
    system = signal.StateSpace(A, B, Cacc[rows], Minv[rows])
    _, y, _ = signal.lsim(system, load.forces[order].T, load.time)
    return np.asarray(y).reshape(load.n_samples, len(rows)).T


def calibrate_wind(load: WindLoad, model, floor: int = 75,
                   target_rms_acc: float = 0.10) -> WindLoad:
    """Scale the forces so the uncontrolled RMS acceleration at ``floor`` is ``target_rms_acc``.

    Parameters
    ----------
    load : WindLoad
        Forces on the model's floors (lump them first for a reduced model).
    model : BuildingModel
        The uncontrolled building.
    floor : int
        Floor label whose RMS absolute acceleration is set (75 in the benchmark).
    target_rms_acc : float
        Target RMS acceleration, m/s^2 (0.10 m/s^2 = 10 cm/s^2, the benchmark's order).

    Returns
    -------
    WindLoad
        A scaled copy; ``metadata["calibration"]`` holds the floor, target, the RMS before, and
        the scale factor applied. The response is linear in the load, so one factor is exact.

    Examples
    --------
    >>> import dataclasses
    >>> import shakerdesign as sd
    >>> model = sd.shear_building([1e5, 1e5], [2e7, 1e7])
    >>> model = dataclasses.replace(model, C=sd.rayleigh_damping(model, 0.01))
    >>> wind = sd.synthetic_across_wind(120.0, 10.0, seed=1, floors=[1, 2])
    >>> calibrated = sd.calibrate_wind(wind, model, floor=2, target_rms_acc=0.05)
    >>> calibrated.forces.shape
    (2, 1200)
    """
    if not target_rms_acc > 0:
        raise InputError(f"calibrate_wind: target RMS acceleration {target_rms_acc} must be > 0")
    acc = acceleration_response(load, model, [floor])[0]
    rms = float(np.sqrt(np.mean(acc**2)))
    if rms == 0:
        raise InputError(f"calibrate_wind: the load causes no acceleration at floor {floor}")
    scale = target_rms_acc / rms
    previous = load.metadata.get("calibration") or {}
    total = scale * previous.get("scale", 1.0) if previous else scale
    calibration = {"floor": int(floor), "quantity": "rms absolute acceleration",
                   "target_m_s2": float(target_rms_acc), "rms_before_m_s2": rms,
                   "scale": float(total), "method": "scipy.signal.lsim (first-order hold)"}
    return load.scaled(scale, calibration=calibration)



























def check_wind_fits(load: WindLoad, model, *, where: str | None = None) -> None:
    """Check that a wind load can drive a model: same floors, finite forces, valid sampling.

    Raises InputError naming the file (``load.metadata["file"]`` or ``where``) and what does not
    fit: number of channels vs DOFs, floor labels, NaN/inf samples, sampling rate.
    """
    src = where or load.metadata.get("file") or "wind load"
    if load.forces.shape[0] != model.n_dofs:
        raise InputError(f"{src}: {load.forces.shape[0]} force channels but the model has "
                         f"{model.n_dofs} DOFs (floors {model.dofs[0]}..{model.dofs[-1]}); "
                         "lump the forces onto the model's floors")
    if sorted(load.floors) != sorted(model.dofs):
        missing = sorted(set(model.dofs) - set(load.floors))
        extra = sorted(set(load.floors) - set(model.dofs))
        raise InputError(f"{src}: floors do not match the model's DOFs (missing {missing}, "
                         f"not in the model {extra})")
    bad = np.argwhere(~np.isfinite(load.forces))
    if bad.size:
        ch, k = bad[0]
        raise InputError(f"{src}: floor {load.floors[ch]} sample {k} is {load.forces[ch, k]}; "
                         "expected a finite force")
    if not (np.isfinite(load.fs) and load.fs > 0):
        raise InputError(f"{src}: sampling rate {load.fs} Hz; expected a positive number")
    if load.n_samples < 2:
        raise InputError(f"{src}: {load.n_samples} samples; expected at least 2")
