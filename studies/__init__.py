"""Studies: reproductions of the paper's figures and design comparisons.

Each study is a documented function returning a result object, and a CLI
subcommand registered through :func:`cli_commands`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["cli_commands"]


def cli_commands() -> list[Callable[[Any], None]]:
    """Functions that add this package's subcommands to the ``rwsteer`` parser."""
    from .reproduce import register

    return [register]
