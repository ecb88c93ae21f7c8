"""Studies over many designs: the error to expect on an uncertain building (robustness) and
grids of jobs run on a distributed engine (sweep)."""
