"""The 76-story wind benchmark (Yang et al. 2004; thesis §3.1): model, reduction, design case."""

from shakerdesign.benchmark76.model import (
    DEFAULT_KEPT_FLOORS,
    guyan_reduce,
    load_benchmark76,
    lump_wind,
    lumping_matrix,
)

__all__ = ["DEFAULT_KEPT_FLOORS", "guyan_reduce", "load_benchmark76", "lump_wind",
           "lumping_matrix"]
