"""Closing the loop: the virtual test, iterative drive correction, the campaign and the
building's own target.

* :mod:`.building` — test buildings (model files, perturbations);
* :mod:`.play` — play a command on a test building, record it as a DAQ exports it;
* :mod:`.measured` — read a measured record, check it belongs to the drive, align it;
* :mod:`.iterate` — the drive correction u_{k+1} = u_k + α T̂⁻¹ (y_target − y_k);
* :mod:`.target` — the test building's own earthquake response from its measured FRFs;
* :mod:`.projection` — a drive brought within the rig's limits by the refinement QP;
* :mod:`.campaign` — design → play → iterate end to end;
* :mod:`.iterate_run` — one iteration from files (``shakerdesign iterate``);
* :mod:`.multi_play`, :mod:`.multi_iterate`, :mod:`.multi_campaign`, :mod:`.multi_iterate_run`
  — the same for several exciters in one drive (multi-channel commands, a multi-input H1).
"""

from shakerdesign.loop.building import TestBuilding, load_building, perturb_model
from shakerdesign.loop.measured import AlignedRecord, align_record, read_measured
from shakerdesign.loop.play import PlayResult, play, write_measured

__all__ = ["TestBuilding", "perturb_model", "load_building", "AlignedRecord", "align_record",
           "read_measured", "PlayResult", "play", "write_measured"]
