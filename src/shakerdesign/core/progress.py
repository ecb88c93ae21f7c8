"""The one progress mechanism: a line per step on stderr with its wall time, or nothing.

Every long-running function of the library takes ``progress: Progress | None = None`` (None:
silent) and reports through it: :meth:`Progress.step` times a step and prints its line,
:meth:`Progress.note` prints an indented line, :meth:`Progress.say` a line as it is. The CLI
passes ``Progress()`` (``Progress(quiet=True)`` when asked to be quiet); a notebook passes
one to see the steps, or nothing.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """One line per step on stderr, with its wall time (``quiet=True`` for none).

    Examples
    --------
    >>> import io
    >>> import shakerdesign as sd
    >>> stream = io.StringIO()
    >>> progress = sd.Progress(stream=stream)
    >>> with progress.step("a step"):
    ...     pass
    >>> stream.getvalue().startswith("  a step: ")
    True
    """

    def __init__(self, quiet: bool = False, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.timings: dict[str, float] = {}
        self.notes: list[str] = []  # every note, printed or not: a result may keep its log

    def note(self, text: str) -> None:
        """An indented line (a detail of the current step)."""
        self.notes.append(text)
        if not self.quiet:
            print(f"  {text}", file=self.stream, flush=True)

    def say(self, text: str) -> None:
        """A line as it is (a headline, or a row of a table being filled)."""
        if not self.quiet:
            print(text, file=self.stream, flush=True)

    def step(self, name: str):
        progress = self

        class _Step:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                dt = time.perf_counter() - self.t0
                progress.timings[name] = progress.timings.get(name, 0.0) + dt
                if not progress.quiet and exc[0] is None:
                    # one whole line per step, so lines of parallel work never interleave
                    print(f"  {name}: {dt:.2f} s", file=progress.stream, flush=True)

        return _Step()


def as_progress(progress: Progress | None) -> Progress:
    """``progress``, or a silent :class:`Progress` for None (the library's default).

    Examples
    --------
    >>> from shakerdesign.core.progress import as_progress
    >>> as_progress(None).quiet
    True
    """
    return Progress(quiet=True) if progress is None else progress
