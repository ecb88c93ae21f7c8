"""Presentation: the figures (:mod:`.figures`), the worker pool that
draws them beside the run (:mod:`.pool`), and the one-page report (:mod:`.report`).

Only orchestration and the CLI import these; kernels never do.
"""
