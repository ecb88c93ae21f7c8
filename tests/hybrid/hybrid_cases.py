import numpy as np
import pytest

from shakerdesign.core.data_path import ENV_VAR, data_file
from shakerdesign.hybrid.design import HybridOptions, design_hybrid
from shakerdesign.hybrid.specimen import BoucWen, TableSpecimen
from shakerdesign.hybrid.substructure import drift_partition, table_partition
from shakerdesign.hybrid.thesis import five_story_model
from shakerdesign.hybrid.transfer import preset_transfer
from shakerdesign.loads.groundmotion import read_record
from shakerdesign.model.tower5 import tower5_model

RECORDS = ("elcentro_1940_ns", "hachinohe_1968_ns", "kobe_1995_ns", "northridge_1994_ns")


def record(name: str):
    """A shared ground-motion record (cm/s², dt 0.01 s), or skip with the reason."""
    path = data_file("ground_motions", f"{name}.txt")
    if not path.exists():
        pytest.skip(f"shared data {path} not found (set {ENV_VAR} to the data folder)")
    return read_record(path, dt=0.01, unit="cm/s^2")


def table_design(fs: float, controller: str = "itrf", **kw):
    """§2.1 as the thesis partitioned it: floors 4-5 on the Eq. 2.35 table, Eq. 2.10."""
    p = table_partition(five_story_model(), 3, **kw)
    spec = TableSpecimen(p.M_E, p.C_E, p.K_E, p.experimental_floors, p.force_from)
    return design_hybrid(p, spec, preset_transfer("table-eq-2.35"),
                         HybridOptions(fs=fs, controller=controller, itrf="eq-2.35",
                                       band_hz=(0.1, 12.0)), refuse_unstable=False)


def utm_design(fs: float, controller: str = "feedforward"):
    """Ch. 4: the Eq. 4.13 damper in the UTM under the tower's first storey."""
    return design_hybrid(drift_partition(tower5_model(), 1), BoucWen.eq_4_13(),
                         preset_transfer("utm-servo"),
                         HybridOptions(fs=fs, controller=controller, itrf="eq-4.8",
                                       band_hz=(0.1, 10.0)), refuse_unstable=False)


def sine(freq_hz=0.52, amplitude=0.05, duration_s=40.0, fs=100.0):
    """§4.3.2's sine ground motion (m/s²), by default at 5 gal (the printed "5 m/s²" read as
    cm/s²: at 5 m/s² the first storey would drift 1.9 m)."""
    t = np.arange(int(duration_s * fs)) / fs
    return amplitude * np.sin(2 * np.pi * freq_hz * t)
