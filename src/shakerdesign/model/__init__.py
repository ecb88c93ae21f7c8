"""Kernel: the building and what is coupled to it.

:mod:`.building` (M, C, K with floor labels, validated; modes), :mod:`.modal` (the exact modal
form of a state space: frequency responses, first-order-hold simulation), :mod:`.plant` (state
spaces with named inputs and outputs), :mod:`.exciters` (LMS, ATMD Eq. 3.11, HMD Eq. 3.19),
:mod:`.actuator` (the HMD actuator's fitted dynamics and their compensation, §3.2.5),
:mod:`.tower5` (the thesis's five-story tower, the embedded default).
"""
