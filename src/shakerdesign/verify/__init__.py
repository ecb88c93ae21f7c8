"""Kernel: how well a command reproduces the target (e_t Eq. 3.8, e_f Eq. 3.9, Eq. 3.23,
rel_rms)."""
