"""``shakerdesign benchmark76``: the 76-story wind benchmark (thesis §3.1) in one command."""

from __future__ import annotations


def register(sub) -> None:
    from .case import register_benchmark76

    register_benchmark76(sub)
