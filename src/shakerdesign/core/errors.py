"""The one exception a user can act on.

Everything that is wrong with a user's input (a file, a job entry, a flag) raises
:class:`InputError` with a one-line message saying what, where and what was expected. The CLI
turns it into that line on stderr and exit code 2, with no traceback.
"""


class InputError(ValueError):
    """Bad user input: a file, an entry or an option that does not meet what is expected.

    The message is one line: what was wrong, where, and what is expected. An argument of a
    library function is named as the function names it, in backticks (`` `iterations` 0:
    expected at least 1 ``); the command line prints its own flag for that argument in its
    place (:func:`shakerdesign.cli.flag_message`), so that the library never spells a flag.

    Examples
    --------
    >>> from shakerdesign.core.errors import InputError
    >>> str(InputError("`iterations` 0: expected at least 1"))
    '`iterations` 0: expected at least 1'
    """


class SolverError(RuntimeError):
    """A numerical solve that did not reach an accurate solution (infeasible, inaccurate...).

    Examples
    --------
    >>> import shakerdesign as sd
    >>> issubclass(sd.SolverError, RuntimeError)
    True
    """
