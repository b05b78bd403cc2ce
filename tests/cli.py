"""Helpers of the command-line tests: run ``rwsteer`` in this process, read one error."""

from __future__ import annotations

import pytest

from rwsteer.cli import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of ``rwsteer ARGV`` run through :func:`main`."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    """The single ``rwsteer: error: ...`` line of ``err`` (fails on anything else)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rwsteer: error: "), err
    return lines[0]
