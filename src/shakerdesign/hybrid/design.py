"""The hybrid test designed and rehearsed: partition + specimen + transfer system +
compensation -> integrated controller, stability, rehearsal beside the monolithic reference.

:func:`design_hybrid` builds the controller and analyses the linearised loop, refusing an
unstable design with its numbers and the way forward; :func:`rehearse_design` runs the virtual
test and the reference and computes the criteria (:mod:`shakerdesign.hybrid.criteria`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from shakerdesign.core.errors import InputError
from shakerdesign.hybrid.compensation import (
    Compensator,
    compensated_response,
    feedforward_compensator,
    itrf_compensator,
)
from shakerdesign.hybrid.controller import IntegratedController, build_controller
from shakerdesign.hybrid.criteria import (
    floor_errors,
    growth_rate_per_s,
    npeak_pct,
    nrms_pct,
    tracking_delay_s,
)
from shakerdesign.hybrid.rehearsal import (
    DIVERGENCE_FACTOR,
    DeviceCoupling,
    ReferenceResponse,
    RehearsalRecord,
    Sensors,
    monolithic_reference,
    rehearse,
    resample_ground,
)
from shakerdesign.hybrid.specimen import LinearRig, TableSpecimen
from shakerdesign.hybrid.stability import StabilityReport, analyse_loop
from shakerdesign.hybrid.substructure import Partition
from shakerdesign.hybrid.transfer import TransferSystem


@dataclass(frozen=True)
class HybridOptions:
    """How the controller runs and is designed.

    ``fs`` controller rate (Hz); ``controller`` ``"itrf"`` or ``"feedforward"``; ``itrf`` a
    preset name (``"eq-2.35"``, ``"eq-4.8"``) or None to fit 1/G of order ``itrf_order``
    over ``band_hz``; ``extra_delay_s`` a delay beyond the computation sample and the
    transfer system's own; ``substeps`` per sample for a nonlinear device (None: sub-steps
    of at most 1 ms).
    """

    fs: float
    controller: str = "itrf"
    itrf: str | None = None
    itrf_order: tuple[int, int] = (2, 2)
    band_hz: tuple[float, float] = (0.1, 10.0)
    extra_delay_s: float = 0.0
    substeps: int | None = None

    def __post_init__(self):
        if not (math.isfinite(self.fs) and self.fs > 0):
            raise InputError(f"`fs_hz` {self.fs}: expected a rate > 0 Hz")
        if self.controller not in ("itrf", "feedforward"):
            raise InputError(f"`controller` {self.controller!r}: expected itrf or feedforward")
        lo, hi = self.band_hz
        if not 0 <= lo < hi:
            raise InputError(f"`band_hz` {list(self.band_hz)}: expected 0 <= lo < hi")
        if self.substeps is None:
            object.__setattr__(self, "substeps", max(1, math.ceil(1000.0 / self.fs - 1e-9)))
        if self.fs < 2 * hi:
            raise InputError(f"`fs_hz` {self.fs:g}: below twice the band's upper edge "
                             f"{hi:g} Hz; the controller cannot represent the band")
        if not (math.isfinite(self.extra_delay_s) and self.extra_delay_s >= 0):
            raise InputError(f"`delay_s` {self.extra_delay_s}: expected a delay >= 0 s")


@dataclass
class HybridDesign:
    """The designed test: what the real-time computer runs and what the loop will do."""

    partition: Partition
    specimen: Any
    transfer: TransferSystem
    compensator: Compensator
    options: HybridOptions
    controller: IntegratedController
    rig: LinearRig
    rig_linearised: LinearRig
    force_weights: np.ndarray
    motion_channel: int
    stability: StabilityReport
    freq_hz: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    compensated: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def loop_delay_s(self) -> float:
        """Command delay: one computation sample, the transfer system's, the extra one."""
        return 1.0 / self.options.fs + self.transfer.delay_s + self.options.extra_delay_s

    def phase_error_deg(self, band_hz=None) -> dict:
        """The compensated transfer system's phase and magnitude error over ``band_hz``."""
        lo, hi = band_hz or (0.0, self.options.band_hz[1])
        sel = (self.freq_hz >= lo) & (self.freq_hz <= hi)
        ph = np.degrees(np.angle(self.compensated[sel]))
        i5 = int(np.argmin(np.abs(self.freq_hz - 5.0)))
        return {"max_abs_phase_error_deg": float(np.max(np.abs(ph))),
                "phase_error_at_5hz_deg": float(np.degrees(np.angle(self.compensated[i5]))),
                "max_magnitude_error_pct": float(100 * np.max(np.abs(
                    np.abs(self.compensated[sel]) - 1))),
                "band_hz": [lo, hi]}

    def with_delay(self, extra_delay_s: float) -> HybridDesign:
        """The same controller with another extra delay (analysed anew)."""
        opts = replace(self.options, extra_delay_s=extra_delay_s)
        stab = analyse_loop(self.controller, self.rig_linearised,
                            1.0 / opts.fs + self.transfer.delay_s + extra_delay_s,
                            margins=False)
        return replace(self, options=opts, stability=stab)


def _way_forward(partition: Partition, stab: StabilityReport, delay_s: float,
                 options: HybridOptions) -> str:
    """The cause in numbers and what removes it."""
    hold = 0.5 / options.fs
    parts = [f"the loop's {1e3 * (delay_s + hold):.3g} ms of delay (computation, hold and "
             f"transfer system) acts as negative damping on the {stab.dominant_pole_hz:.3g} Hz "
             f"mode, left with a damping ratio of {stab.dominant_damping:.3g}"]
    if options.controller == "itrf":
        parts.append("compensate the delay too (`controller` feedforward)")
    parts.append("raise `fs_hz`, use another partition, or a heavier-damped experimental part "
                 "(§2.7 item 7)")
    return "; ".join(parts)


def design_hybrid(partition: Partition, specimen, transfer: TransferSystem,
                  options: HybridOptions, *, refuse_unstable: bool = True) -> HybridDesign:
    """Build the integrated controller and analyse the loop (see the module doc).

    Parameters
    ----------
    partition : Partition
        From :func:`~shakerdesign.hybrid.substructure.table_partition` or
        :func:`~shakerdesign.hybrid.substructure.drift_partition`.
    specimen : TableSpecimen, BoucWen or LinearDevice
        The experimental floors of a table partition, the device of a drift partition.
    transfer : TransferSystem
        The table or actuator; it must impose the partition's reference quantity.
    options : HybridOptions
        Rate, controller, ITRF, band, extra delay.
    refuse_unstable : bool
        Raise InputError with the numbers and the way forward when the loop is unstable.

    Returns
    -------
    HybridDesign
        The controller, the rig, the stability report and the compensated response.
    """
    if partition.reference != transfer.quantity:
        raise InputError(f"`transfer`: imposes {transfer.quantity}; the {partition.kind} "
                         f"partition's reference is an {partition.reference}")
    if partition.kind == "table":
        if not isinstance(specimen, TableSpecimen):
            raise InputError("`specimen`: a table partition carries its experimental floors")
        rig = specimen.rig(transfer)
        rig_lin = rig
        weights = specimen.force_weights(partition.inertia_compensation)
        motion = len(rig.channels) - 1
    else:
        rig = specimen.rig(transfer)
        rig_lin = specimen.rig(transfer, linearised=True)
        weights = np.array([1.0, 0.0])
        motion = 1
    fs = options.fs
    own_delay = transfer.delay_s + options.extra_delay_s
    if options.controller == "itrf":
        comp = itrf_compensator(transfer, preset=options.itrf, band_hz=options.band_hz,
                                order=options.itrf_order)
    elif partition.reference == "displacement":
        comp = feedforward_compensator(transfer, fs, n_derivatives=3,
                                       band_hz=(0.0, options.band_hz[1]),
                                       extra_delay_s=own_delay)
    else:
        # an acceleration has no derivative in the model: the ITRF on the reference
        # extrapolated over the loop's delay (the computation sample, half a sample of hold,
        # the transfer system's and the extra delay)
        comp = itrf_compensator(transfer, preset=options.itrf, band_hz=options.band_hz,
                                order=options.itrf_order)
        comp = replace(comp, lead_s=1.5 / fs + own_delay,
                       source=f"{comp.source}, reference extrapolated "
                       f"{1e3 * (1.5 / fs + own_delay):.4g} ms ahead")
    ctrl = build_controller(partition, weights, rig.channels, rig.units, motion, comp, fs)
    stab = analyse_loop(ctrl, rig_lin, 1.0 / fs + own_delay)
    if refuse_unstable and not stab.stable:
        raise InputError(f"the hybrid loop is {stab.describe()}; the cause: "
                         f"{_way_forward(partition, stab, 1.0 / fs + own_delay, options)}")
    f = np.linspace(0.0, min(options.band_hz[1] * 1.5, fs / 2), 301)
    f[0] = 1e-3
    comp_resp = compensated_response(comp, transfer, fs, f, own_delay)
    return HybridDesign(partition, specimen, transfer, comp, options, ctrl, rig, rig_lin,
                        weights, motion, stab, f, comp_resp)


@dataclass
class HybridResult:
    """A rehearsal beside its reference, with the criteria."""

    design: HybridDesign
    record: RehearsalRecord
    reference: ReferenceResponse
    floors: tuple[int, ...]
    hybrid_displacement: np.ndarray
    hybrid_acceleration: np.ndarray
    criteria: dict

    @property
    def time(self) -> np.ndarray:
        return self.record.time


def _hybrid_floors(design: HybridDesign, rec: RehearsalRecord):
    p = design.partition
    nf = p.numerical.floors
    disp = [rec.output(f"numerical displacement:{f}") for f in nf]
    acc = [rec.output(f"numerical acceleration:{f}") for f in nf]
    floors = list(nf)
    if p.kind == "table":
        j = nf.index(p.interface_floor)
        for f in p.experimental_floors:
            q = rec.extra[rec.extra_names.index(f"relative displacement:{f}")]
            disp.append(disp[j] + q)
            acc.append(rec.extra[rec.extra_names.index(f"acceleration:{f}")])
            floors.append(f)
    return tuple(floors), np.array(disp), np.array(acc)


def rehearse_design(design: HybridDesign, ground, fs_record: float | None = None, *,
                    sensors: Sensors | None = None, tail_s: float = 0.0) -> HybridResult:
    """The rehearsal and the monolithic reference, and the criteria.

    Parameters
    ----------
    design : HybridDesign
        The designed test.
    ground : GroundMotion or array_like
        The ground motion (m/s² samples at ``fs_record``).
    fs_record : float, optional
        The samples' rate, Hz (a GroundMotion carries its own).
    sensors : Sensors, optional
        Noise, quantisation, saturation (none by default).
    tail_s : float
        Rest after the record, s.

    Returns
    -------
    HybridResult
        The record, the reference, every floor's motion and the criteria. The rehearsal's
        own verdict on stability (``criteria["rehearsal"]``): diverged (the reference beyond
        10³ times the monolithic peak), or the growth rate of the reference over the later
        half of the tail (positive: an unstable loop too slow to diverge within the record).
    """
    if hasattr(ground, "accel"):
        accel, fs_record = np.asarray(ground.accel, float), float(ground.fs)
    else:
        accel = np.asarray(ground, float)
        if fs_record is None:
            raise InputError("`fs_record`: give the ground motion's sample rate")
    sensors = sensors or Sensors()
    fs = design.options.fs
    g = resample_ground(accel, fs_record, fs)
    n_record = g.size
    if tail_s > 0:
        g = np.concatenate([g, np.zeros(int(round(tail_s * fs)))])
    p = design.partition
    device = None
    if p.kind == "drift":
        nl = design.specimen.nonlinear()
        if nl is not None:
            device = DeviceCoupling(nl, int(design.options.substeps or 1))
    m = p.model
    j = m.index(p.interface_floor)
    if p.kind == "drift":
        ref = monolithic_reference(m, g, fs, device=design.specimen,
                                   device_floor_index=j,
                                   substeps=max(int(design.options.substeps or 1), 2))
        ref_motion = ref.displacement[j] - (ref.displacement[j - 1] if j > 0 else 0.0)
    else:
        ref = monolithic_reference(m, g, fs)
        ref_motion = ref.acceleration[j]
    bound = DIVERGENCE_FACTOR * max(float(np.max(np.abs(ref_motion))), 1e-300)
    rec = rehearse(design.controller, design.rig, g, design.loop_delay_s, device=device,
                   sensors=sensors, motion_channel=design.motion_channel,
                   divergence_bound=bound)
    floors, hd, ha = _hybrid_floors(design, rec)
    idx = [m.index(f) for f in floors]
    rd, ra = ref.displacement[idx], ref.acceleration[idx]
    r = rec.output("reference")
    growth = (growth_rate_per_s(r, fs, n_record) if tail_s > 0 and rec.diverged_at_s is None
              else None)
    verdict = ("diverged" if rec.diverged_at_s is not None else
               "growing" if growth is not None and growth > 0 else
               "decaying" if growth is not None else "bounded over the record")
    crit: dict = {"stability": design.stability.to_dict(),
                  "rehearsal": {"verdict": verdict, "diverged_at_s": rec.diverged_at_s,
                                "tail_s": tail_s, "tail_growth_rate_1_s": growth,
                                "predicted_growth_rate_1_s": design.stability.growth_rate},
                  "saturated_samples": rec.saturated_samples}
    if rec.diverged_at_s is None:
        y = rec.true_motion
        crit["tracking"] = {"delay_ms": 1e3 * tracking_delay_s(y, r, fs),
                            "nrms_pct": nrms_pct(y, r), "peak_pct": npeak_pct(y, r)}
        crit["floors"] = floor_errors(hd, ha, rd, ra, floors)
        if p.kind == "drift":
            crit["drift"] = {"nrms_pct": nrms_pct(r, ref_motion),
                             "peak_pct": npeak_pct(r, ref_motion)}
    crit["compensation"] = design.phase_error_deg()
    return HybridResult(design, rec, ref, floors, hd, ha, crit)
