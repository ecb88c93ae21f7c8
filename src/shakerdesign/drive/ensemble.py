"""The ensemble (robust) command: one command for a set of buildings, not for one model.

The weighted least squares of Eq. 3.4 taken over sampled buildings as well as over the targets:
per frequency, U = G · Σᵢ Σₚ wᵢₚ T̄ᵢₚ Yᵢₚ / Σᵢ Σₚ wᵢₚ |Tᵢₚ|² with wᵢₚ = wₚ / ms(yᵢₚ), so that
the sum minimised is the mean over the buildings of their relative mean-square target error;
G is the nominal design's band gain (Eqs. 3.5–3.7), and the command is cut to the nominal
command's pre-roll and length and shaped by its envelope (Fig. 3.2b).
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft

from shakerdesign.drive.filters import envelope
from shakerdesign.drive.inverse import CommandDesign, design_gain, inverse_spectrum, pad_target
from shakerdesign.model.plant import DiscretePlant


def ensemble_command(design: CommandDesign, plants: list[DiscretePlant],
                     responses: list[np.ndarray], rest_plant: DiscretePlant | None = None
                     ) -> tuple[np.ndarray, dict]:
    """The command minimising the expected squared target error over a set of buildings.

    Parameters
    ----------
    design : CommandDesign
        The nominal design: its FFT grid (``info["nfft"]``, ``info["n_grid_preroll"]``), its
        targets and weights, band gain, pre-roll, length and envelope are kept.
    plants : list of DiscretePlant
        The exciter coupled to each building, sampled at ``design.fs``.
    responses : list of (p, M) ndarray
        Each building's own response to the load at ``design.targets`` from rest: the record
        (``design.n_record`` samples), then its free decay (at least the post-roll).
    rest_plant : DiscretePlant, optional
        The plant the command is brought back to rest on (the exciter's stroke and stroke
        velocity zero at the end, as every designed command); None: no correction.

    Returns
    -------
    (ndarray, dict)
        The command (N_cmd,) and ``{"truncated_energy_fraction", "singular_bins",
        "n_samples"}``.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.drive.inverse import CommandDesign
    >>> from shakerdesign.model.exciters import HMD
    >>> from shakerdesign.model.tower5 import tower5_model
    >>> plant = HMD(1500.0, 5).couple(tower5_model()).discretize(0.01)
    >>> d = CommandDesign(np.zeros(64), 100.0, 0.0, 0.0, ["acceleration:5"], [1.0], [], None,
    ...                   (0.0, 0.0), np.zeros((1, 64)), np.zeros((1, 64)), 64, 0.0, 0.0, 0,
    ...                   info={"nfft": 128, "n_grid_preroll": 0})
    >>> u, info = ensemble_command(d, [plant], [np.ones((1, 64))])
    >>> u.shape, info["n_samples"]
    ((64,), 1)
    """
    nfft, n_trial = design.info["nfft"], design.info["n_grid_preroll"]
    fs, n_rec = design.fs, design.n_record
    n_pre, n_cmd = design.n_preroll, design.command.size
    n_post = n_cmd - n_pre - n_rec
    omega = 2 * np.pi * sfft.rfftfreq(nfft, 1.0 / fs)
    T_all, Y_all, inv_ms = [], [], []
    for plant, y in zip(plants, responses, strict=True):
        T_all.append(plant.frequency_response(omega, outputs=design.targets)[:, 0, :])
        pad = pad_target(y[:, :n_rec], y[:, n_rec:], n_trial, n_post, nfft, fs,
                         design.envelope_shape)
        Y_all.append(sfft.rfft(pad, axis=-1))
        inv_ms.append(1.0 / np.mean(y[:, :n_rec] ** 2, axis=-1))
    # each (building, target) pair weighted by 1 / its own mean square: the sum is the mean of
    # the buildings' rel_rms² (per target weight)
    weights = (np.asarray(design.weights, dtype=float)[None, :] * np.array(inv_ms)).ravel()
    U, singular = inverse_spectrum(np.concatenate(T_all), np.concatenate(Y_all), weights)
    u_full = sfft.irfft(design_gain(omega, design.bands_rad_s, design.band_limit) * U, n=nfft)
    start = n_trial - n_pre
    kept = u_full[start : start + n_cmd]
    total = float(np.sum(u_full**2))
    info = {"truncated_energy_fraction": 0.0 if total == 0 else
            float(1 - np.sum(kept**2) / total), "singular_bins": singular,
            "n_samples": len(plants)}
    t1, t2 = design.envelope_s
    command = kept * envelope(n_cmd, fs, t1, t2, design.envelope_shape)
    if rest_plant is not None:
        from shakerdesign.drive.refine.rest import rest_correction

        command = rest_correction(rest_plant, command, n_post).command
    return command, info
