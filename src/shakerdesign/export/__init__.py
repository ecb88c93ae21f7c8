"""Command files the rig can trust: formats, rig limits and the checks before any write.

The last step of the pipeline (model -> exciter -> load -> design -> verify -> export): a
:class:`CommandSignal` (samples, fs, named channels with units, t0 and provenance) is checked
against a :class:`RigProfile` and written atomically as CSV, one-column TXT, HDF5, MATLAB .mat or
RPC-III; every format reads back to the same command within its precision.
"""

from shakerdesign.export.formats import (
    SUFFIXES,
    format_of,
    read_command,
    sidecar_path,
    write_command,
)
from shakerdesign.export.rig import (
    LimitCheck,
    RigLimitError,
    RigProfile,
    Violation,
    check_command,
    conform_command,
    evaluate_limits,
    load_rig,
    resample_command,
    rig_from_dict,
)
from shakerdesign.export.rpc3 import read_rpc3_header
from shakerdesign.export.signal import (
    PREDICTED_KEYS,
    ChannelSummary,
    CommandSignal,
    summarize_channels,
)

__all__ = [
    "PREDICTED_KEYS",
    "SUFFIXES",
    "ChannelSummary",
    "CommandSignal",
    "LimitCheck",
    "RigLimitError",
    "RigProfile",
    "Violation",
    "check_command",
    "conform_command",
    "evaluate_limits",
    "format_of",
    "load_rig",
    "read_command",
    "read_rpc3_header",
    "resample_command",
    "rig_from_dict",
    "sidecar_path",
    "summarize_channels",
    "write_command",
]
