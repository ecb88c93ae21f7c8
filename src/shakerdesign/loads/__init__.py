"""Loads the target response is computed from: floor forces (wind) or a ground acceleration.

:class:`Load` is the one shape the design pipeline takes; the generators and readers in
:mod:`.wind` and :mod:`.groundmotion` produce their own records, converted by :func:`as_load`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.core.records import SampledRecord

#: The longest record (samples, with its pre- and post-roll) a design is attempted on: about
#: 1 kB of memory per sample (2.8 h at 100 Hz, 28 h at 10 Hz). Longer is refused, not tried.
MAX_SAMPLES = 1_000_000


def check_record_length(n: float, what: str) -> None:
    """InputError when ``n`` samples are more than a design can hold in memory."""
    if not n <= MAX_SAMPLES:
        raise InputError(f"{what}: {n:.4g} samples; at most {MAX_SAMPLES:,} are designed (about "
                         "1 kB of memory each): shorten the record or lower its sample rate")


@dataclass
class Load(SampledRecord):
    """A sampled load, SI: ``kind="force"`` rows in N on ``floors``; ``"ground"`` one row, m/s².

    A :class:`~shakerdesign.core.records.SampledRecord` (channels ``"floor N"`` or
    ``"ground acceleration"``, t0 = 0).

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> load = sd.Load("force", np.zeros((2, 100)), fs=10.0, floors=[1, 2], name="still air")
    >>> load.kind, load.n_samples
    ('force', 100)
    """

    kind: str
    data: np.ndarray
    fs: float
    floors: list[int] | None = None
    name: str = ""
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        self.data = np.atleast_2d(np.asarray(self.data, dtype=float))
        if self.kind not in ("force", "ground"):
            raise InputError(f"load kind {self.kind!r}: expected 'force' or 'ground'")
        if not np.all(np.isfinite(self.data)):
            i, k = np.argwhere(~np.isfinite(self.data))[0]
            raise InputError(f"load {self.name or ''}: sample {k} of row {i} is not finite")
        if not self.fs > 0:
            raise InputError(f"load {self.name}: fs = {self.fs}; expected > 0 Hz")
        if self.data.shape[1] < 2:
            raise InputError(f"load {self.name}: {self.data.shape[1]} sample(s); a load needs at "
                             "least 2 (in practice several periods of the first mode)")
        if self.kind == "force" and (self.floors is None or len(self.floors) != len(self.data)):
            raise InputError(f"load {self.name}: one floor label per force row expected")

    @property
    def samples(self) -> np.ndarray:
        return self.data

    @property
    def channels(self) -> list[str]:  # type: ignore[override]
        if self.kind == "ground":
            return ["ground acceleration"]
        return [f"floor {f}" for f in (self.floors or [])]

    @property
    def units(self) -> list[str]:  # type: ignore[override]
        return ["m/s^2" if self.kind == "ground" else "N"] * self.data.shape[0]

    @property
    def t0(self) -> float:  # type: ignore[override]
        return 0.0

    @property
    def provenance(self) -> dict:
        return self.metadata

    def to_dict(self) -> dict:
        peak = float(np.max(np.abs(self.data)))
        return {"kind": self.kind, "name": self.name, "fs_hz": self.fs,
                "duration_s": self.duration_s, "n_samples": self.n_samples,
                "floors": self.floors, "peak_SI": peak, **self.metadata}


def as_load(obj) -> Load:
    """A :class:`Load` from a Load, a ``GroundMotion`` or a ``WindLoad``.

    Examples
    --------
    >>> import shakerdesign as sd
    >>> load = sd.as_load(sd.kanai_tajimi(10.0, 100.0, seed=1))
    >>> load.kind, load.fs, load.data.shape
    ('ground', 100.0, (1, 1000))
    """
    if isinstance(obj, Load):
        return obj
    if hasattr(obj, "accel"):  # GroundMotion
        return Load("ground", obj.accel[None, :], obj.fs, None, obj.name, obj.to_dict())
    if hasattr(obj, "forces"):  # WindLoad
        meta = obj.to_dict() if hasattr(obj, "to_dict") else {}
        return Load("force", obj.forces, obj.fs, list(obj.floors), "wind", meta)
    raise InputError(f"cannot use {type(obj).__name__} as a load: expected a Load, "
                     "GroundMotion or WindLoad")


def scaled_load(load: Load, factor: float, why: str) -> Load:
    """``load`` times ``factor``, with the scale recorded in its metadata."""
    meta = dict(load.metadata)
    meta["scale_applied"] = float(factor) * float(meta.get("scale_applied", 1.0))
    meta["scale_reason"] = why
    if "pga_g" in meta:
        meta["pga_g"] = float(meta["pga_g"]) * factor
        meta["pga_m_s2"] = float(meta["pga_m_s2"]) * factor
    return Load(load.kind, load.data * factor, load.fs, load.floors, load.name, meta)


def resampled_load(load: Load, fs: float, max_denominator: int = 10000) -> Load:
    """``load`` at ``fs`` Hz through a polyphase anti-aliasing filter (the rate a rig plays).

    The same filter as the command resampler (scipy.signal.resample_poly, Kaiser beta 10):
    downsampling drops what the rig could not play anyway. InputError when ``fs / load.fs`` is
    no ratio of integers with a denominator up to ``max_denominator`` (1e-9 relative).
    ``metadata["resampled_from_fs_hz"]`` records the old rate.

    Examples
    --------
    >>> import numpy as np
    >>> import shakerdesign as sd
    >>> from shakerdesign.loads import resampled_load
    >>> quake = sd.Load("ground", np.sin(np.arange(500) * 0.1), fs=50.0)
    >>> fine = resampled_load(quake, 100.0)
    >>> fine.fs, fine.n_samples, fine.metadata["resampled_from_fs_hz"]
    (100.0, 1000, 50.0)
    """
    from fractions import Fraction

    from scipy.signal import resample_poly

    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise InputError(f"`fs` = {fs!r}: expected a positive sample rate in Hz")
    if fs == load.fs:
        return load
    check_record_length(load.n_samples * fs / load.fs, f"load {load.name} at {fs:g} Hz")
    ratio = Fraction(fs / load.fs).limit_denominator(max_denominator)
    if abs(float(ratio) * load.fs - fs) > 1e-9 * fs:
        raise InputError(f"load {load.name}: {load.fs:g} Hz -> {fs:g} Hz is not a ratio of "
                         f"integers with a denominator up to {max_denominator}")
    data = resample_poly(load.data, ratio.numerator, ratio.denominator, axis=-1,
                         window=("kaiser", 10.0))
    # the sampling the record's own description gave is the old one: Load.to_dict says the new
    meta = {k: v for k, v in load.metadata.items()
            if k not in ("fs_hz", "n_samples", "duration_s", "peak_SI")}
    meta["resampled_from_fs_hz"] = load.fs
    if "dt_s" in meta:
        meta["dt_s"] = 1.0 / fs
    return Load(load.kind, data, fs, load.floors, load.name, meta)
