"""The one shape of a sampled record: samples, sample rate, named channels with units, t0 and
provenance.

Wind forces (:class:`~shakerdesign.loads.wind.WindLoad`), a ground acceleration
(:class:`~shakerdesign.loads.groundmotion.GroundMotion`), the pipeline's
:class:`~shakerdesign.loads.Load` and a command file's
:class:`~shakerdesign.export.signal.CommandSignal` are all uniformly sampled records. Each keeps
the field names its domain uses (``forces``, ``accel``, ``data``) and derives from
:class:`SampledRecord`, which gives every one of them the same vocabulary (sdypy's: ``fs`` in Hz,
time along the last axis, channels named, never identified by position alone):

``samples`` (channels x N, SI or the rig's unit), ``fs`` (Hz), ``channels``, ``units``, ``t0``
(s, time of the first sample), ``provenance`` (a dict), and derived ``n_samples``,
``n_channels``, ``dt``, ``time``, ``duration_s`` (= N / fs) and :meth:`record_dict`.
"""

from __future__ import annotations

import numpy as np

from shakerdesign.core.errors import InputError


class SampledRecord:
    """Common read-only view of a uniformly sampled multi-channel record.

    Subclasses provide ``samples`` (2-D, channels x samples), ``fs``, ``channels``, ``units``,
    ``t0`` and ``provenance``; this class derives the rest from them.
    """

    # Provided by every subclass, as dataclass fields or properties (names, not positions).
    fs: float
    channels: list[str]
    units: list[str]
    t0: float

    @property
    def samples(self) -> np.ndarray:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    @property
    def provenance(self) -> dict:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    @property
    def n_samples(self) -> int:
        """Samples per channel."""
        return int(self.samples.shape[-1])

    @property
    def n_channels(self) -> int:
        """Number of channels (rows of :attr:`samples`)."""
        return int(self.samples.shape[0])

    @property
    def dt(self) -> float:
        """Sample interval, s."""
        return 1.0 / self.fs

    @property
    def time(self) -> np.ndarray:
        """Time of each sample, s: ``t0 + k / fs``."""
        return self.t0 + np.arange(self.n_samples) / self.fs

    @property
    def duration_s(self) -> float:
        """Length ``n_samples / fs``, s (the last sample is at ``t0 + duration_s - dt``)."""
        return self.n_samples / self.fs

    def channel_index(self, name: str) -> int:
        """Row of the channel called ``name``; InputError listing the channels otherwise."""
        try:
            return list(self.channels).index(name)
        except ValueError:
            raise InputError(f"no channel {name!r}; channels are "
                             f"{', '.join(self.channels)}") from None

    def record_dict(self) -> dict:
        """The sampling and channels, JSON-able, in the same keys for every kind of record."""
        return {"fs_hz": float(self.fs), "t0_s": float(self.t0), "n_samples": self.n_samples,
                "n_channels": self.n_channels, "duration_s": self.duration_s,
                "channels": list(self.channels), "units": list(self.units)}
