"""Buildings known only within their identification's uncertainty: the modal COVs and the
buildings sampled from them (the model is in :mod:`shakerdesign.study.robustness`'s docstring).

The sampled building keeps the design model's mass matrix; with Φ its mass-normalised mode
shapes, ω and ζ its modal frequencies and damping ratios,
K' = M Φ' diag(ω'²) Φ'ᵀ M and C' = C − M Φ diag(2ζω) Φᵀ M + M Φ' diag(2ζ'ω') Φ'ᵀ M, with ω', ζ'
lognormal around ω, ζ at the given COVs. The robustness study plays a command on them; the
scenario-limited refinement holds the rig's limits on them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.readers import read_json_object
from shakerdesign.model.building import BuildingModel, modal_analysis


@dataclass
class ModalUncertainty:
    """Coefficients of variation per mode (ratios, not %), mode 1 first."""

    freq_cov: np.ndarray
    damping_cov: np.ndarray
    shape_cov: np.ndarray
    source: str = "given"

    def to_dict(self) -> dict:
        return {"freq_cov": self.freq_cov.tolist(), "damping_cov": self.damping_cov.tolist(),
                "shape_cov": self.shape_cov.tolist(), "source": self.source}


def _check_cov(value: float, name: str) -> float:
    value = float(value)
    if not (np.isfinite(value) and 0 <= value < 1):
        raise InputError(f"{name} {value:g}: expected a coefficient of variation in [0, 1) "
                         "(0.01 = 1 %)")
    return value


def modal_uncertainty(n_modes: int, freq_cov: float = 0.01, damping_cov: float = 0.2,
                      shape_cov: float = 0.0, modes_file=None) -> ModalUncertainty:
    """The COVs to sample with: the given ones, or per mode from an identification.

    Parameters
    ----------
    n_modes : int
        Modes of the design model.
    freq_cov, damping_cov, shape_cov : float
        COV (a ratio) of every modal frequency, damping ratio, and mode-shape component (the
        last relative to the mode's largest component).
    modes_file : path, optional
        A ``modes.json`` (``shakerdesign identify``: bootstrap COV per mode, Table 3.4's
        counterpart) whose ``natural_freq_cov``, ``damping_ratio_cov`` (and ``mode_shape_cov``
        when present) replace the given values. Only its counted modes are read (a
        ``mode_status`` "candidate" is no mode); each stands for the model mode it matched
        (``model_mode_of_mode``, of an identification against a model) or else, in frequency
        order, for model mode 1, 2, ...; modes it lacks, or whose COV is missing (NaN, null),
        keep the given values.

    Returns
    -------
    ModalUncertainty

    Examples
    --------
    Three modes known to 1 % in frequency and 20 % in damping; the first two frequencies'
    COVs taken from an identification's ``modes.json`` (the third lacks one):

    >>> import json, pathlib, tempfile
    >>> given = modal_uncertainty(3)                       # sd.modal_uncertainty
    >>> given.freq_cov.tolist(), given.damping_cov.tolist()
    ([0.01, 0.01, 0.01], [0.2, 0.2, 0.2])
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = pathlib.Path(folder) / "modes.json"
    ...     _ = path.write_text(json.dumps({"natural_freq_cov": [0.004, 0.02, None]}))
    ...     identified = modal_uncertainty(3, modes_file=path)
    >>> identified.freq_cov.tolist(), identified.damping_cov.tolist()
    ([0.004, 0.02, 0.01], [0.2, 0.2, 0.2])
    """
    f = np.full(n_modes, _check_cov(freq_cov, "`freq_cov`"))
    z = np.full(n_modes, _check_cov(damping_cov, "`damping_cov`"))
    s = np.full(n_modes, _check_cov(shape_cov, "`shape_cov`"))
    if modes_file is None:
        return ModalUncertainty(f, z, s)
    path = Path(modes_file)
    no_cov = ("no 'natural_freq_cov' list (write it with shakerdesign identify, which "
              "bootstraps the COV)")
    doc = read_json_object(path, "modes file", no_cov)
    if "natural_freq_cov" not in doc:
        raise InputError(f"{path}: {no_cov}")
    where = _model_mode_of_counted(doc, len(doc["natural_freq_cov"] or []))
    for key, arr in (("natural_freq_cov", f), ("damping_ratio_cov", z), ("mode_shape_cov", s)):
        values = doc.get(key)
        if values is None:
            continue
        if not isinstance(values, list):
            raise InputError(f"{path}: {key!r} must be a list, one COV per mode")
        for k, j in where.items():
            v = values[k] if k < len(values) else None
            if j >= n_modes or v is None or (isinstance(v, float) and not np.isfinite(v)):
                continue
            arr[j] = _check_cov(v, f"{path}: {key}[{k}] =")
    return ModalUncertainty(f, z, s, source=str(path))


def _model_mode_of_counted(doc: dict, n: int) -> dict[int, int]:
    """{0-based place in the file: 0-based model mode} of a modes file's counted modes."""
    status = doc.get("mode_status")
    counted = ([k for k in range(n) if k < len(status) and status[k] == "mode"]
               if isinstance(status, list) else list(range(n)))
    matched = doc.get("model_mode_of_mode")
    if isinstance(matched, list) and len(matched) >= n:
        js = [int(matched[k]) - 1 for k in counted]
        if len(set(js)) == len(js) and min(js, default=0) >= 0:  # one model mode each
            return dict(zip(counted, js, strict=True))
    return {k: j for j, k in enumerate(counted)}


def _lognormal(rng: np.random.Generator, cov: np.ndarray, size: int) -> np.ndarray:
    """Factors with mean 1 and coefficient of variation ``cov`` (one column per entry)."""
    sigma = np.sqrt(np.log1p(cov**2))
    return np.exp(sigma * rng.standard_normal((size, cov.size)) - 0.5 * sigma**2)


@dataclass
class BuildingSamples:
    """Sampled test buildings: modal frequencies (Hz) and damping ratios, one row a sample."""

    models: list[BuildingModel]
    natural_freq_hz: np.ndarray
    damping_ratio: np.ndarray


def sample_buildings(model: BuildingModel, uncertainty: ModalUncertainty, n_samples: int,
                     rng: np.random.Generator) -> BuildingSamples:
    """``n_samples`` test buildings around ``model`` (see the module docstring for the model)."""
    modes = modal_analysis(model)
    phi, omega, zeta = modes.mode_shapes, modes.omega, modes.damping_ratio
    if model.C is None or zeta is None:
        raise InputError("sample_buildings: the design model has no damping matrix C")
    n = omega.size
    MPhi = model.M @ phi
    residual_C = model.C - MPhi @ np.diag(2 * zeta * omega) @ MPhi.T
    f_fac = _lognormal(rng, uncertainty.freq_cov[:n], n_samples)
    z_fac = _lognormal(rng, uncertainty.damping_cov[:n], n_samples)
    shape_noise = rng.standard_normal((n_samples, *phi.shape))
    models, freqs, zetas = [], np.empty((n_samples, n)), np.empty((n_samples, n))
    for i in range(n_samples):
        w, zt = omega * f_fac[i], zeta * z_fac[i]
        if np.any(uncertainty.shape_cov[:n] > 0):
            p = phi + uncertainty.shape_cov[:n] * np.max(np.abs(phi), axis=0) * shape_noise[i]
            lam, vec = np.linalg.eigh(p.T @ model.M @ p)
            p = p @ (vec / np.sqrt(lam)) @ vec.T  # Löwdin: P (PᵀMP)^(-1/2)
            MP = model.M @ p
        else:
            MP = MPhi
        K = MP @ np.diag(w**2) @ MP.T
        C = residual_C + MP @ np.diag(2 * zt * w) @ MP.T
        models.append(BuildingModel(model.M, K, C, list(model.dofs), f"{model.name} sample {i}"))
        freqs[i], zetas[i] = w / (2 * np.pi), zt
    return BuildingSamples(models, freqs, zetas)
