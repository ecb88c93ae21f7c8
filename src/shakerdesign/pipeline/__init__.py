"""Orchestration: the whole design as one call (``sd.design``), one file per responsibility.

:mod:`.run` (the inverse design and its verification: :func:`~.run.design`,
:func:`~.run.run_design`), :mod:`.result` (:class:`~.result.DesignResult`: summary, save, plot),
:mod:`.policy` (a command past its rig is refused, refined or scaled: :func:`~.policy.within_rig`),
:mod:`.refinement` (the QP refinement of a designed run), :mod:`.frontier` (the target error
within the rig over record scales), :mod:`.verification` (a command file re-simulated on its job).
"""
