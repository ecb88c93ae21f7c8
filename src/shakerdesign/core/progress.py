"""The one progress mechanism: a line per step on stderr with its wall time, or nothing."""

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

    def note(self, text: str) -> None:
        if not self.quiet:
            print(f"  {text}", file=self.stream, flush=True)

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
