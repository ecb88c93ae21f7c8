"""The one exception a user can act on.

Everything that is wrong with a user's input (a file, a job entry, a flag) raises
:class:`InputError` with a one-line message saying what, where and what was expected. The CLI
turns it into that line on stderr and exit code 2, with no traceback.
"""


class InputError(ValueError):
    """Bad user input: a file, an entry or an option that does not meet what is expected."""


class SolverError(RuntimeError):
    """A numerical solve that did not reach an accurate solution (infeasible, inaccurate...)."""
