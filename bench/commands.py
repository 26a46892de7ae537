"""Sub-commands of ``bench`` beyond ``perf`` (each imports its module lazily)."""

from __future__ import annotations


def add_commands(sub) -> None:
    pass
