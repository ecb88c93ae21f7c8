"""Infrastructure every layer may use: errors, units, progress, file readers, sampled records.

Nothing here knows the method (no model, exciter or design): :mod:`.errors` (the error types a
user can act on), :mod:`.units` (unit factors to SI, applied at the edges), :mod:`.progress`
(the one progress mechanism), :mod:`.readers` (numeric files), :mod:`.records` (the one shape of
a sampled record), :mod:`.jsonio` (plain JSON of numpy values), :mod:`.data_path` (where the
shared data sets live).
"""
