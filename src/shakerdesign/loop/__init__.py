"""Closing the loop: the virtual test, iterative drive correction, the campaign and the
building's own target.

* :mod:`.building` — test buildings (model files, perturbations);
* :mod:`.play` — play a command on a test building, record it as a DAQ exports it;
* :mod:`.measured` — read a measured record, check it belongs to the drive, align it;
* :mod:`.iterate` — the drive correction u_{k+1} = u_k + α T̂⁻¹ (y_target − y_k);
* :mod:`.target` — the test building's own earthquake response from its measured FRFs;
* :mod:`.campaign` — design → play → iterate end to end;
* :mod:`.adapter` — the one doorway into the job reader, the design and the refinement.
"""

from shakerdesign.loop.building import TestBuilding, perturb_model, read_building
from shakerdesign.loop.measured import AlignedRecord, align_record, read_measured
from shakerdesign.loop.play import PlayResult, play, write_measured

__all__ = ["TestBuilding", "perturb_model", "read_building", "AlignedRecord", "align_record",
           "read_measured", "PlayResult", "play", "write_measured"]
