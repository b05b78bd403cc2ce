"""Every command the documentation shows runs as written and prints what the page says.

* ``console`` blocks (``$ rwsteer ...`` lines followed by their output) in any page of
  ``docs/``: each command is run through :func:`rwsteer.cli.main` in a fresh working
  folder shared by the commands of one page (later commands may use the files earlier
  ones wrote), and its standard output and error, interleaved as a terminal shows them,
  must equal the text that follows the command on the page, line by line, except for
  the parts :func:`_normalise` names (UTC timestamps in generated folder names). A
  page line ending in ``...`` stands for any line that starts with the text before the
  dots (long messages elided on the page), a line that is only ``...`` for any number
  of lines (long tables elided). The exit status must be 0, or 2 when the
  page shows an ``rwsteer: error:`` line, or what a last output line
  ``[exit status N]`` says.
* ``sh`` blocks of the how-to pages (``docs/howto-*.md``): each block runs with
  ``bash -euo pipefail`` in that page's folder and must exit with status 0.

The blocks of a page run in document order in one fresh folder where ``.venv`` points
at this checkout's virtual environment (the README's setup), so ``.venv/bin/rwsteer``
and ``.venv/bin/python`` work as written.

A command continues on the next line after a trailing backslash, as in a shell.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from rwsteer import cli

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
VENV = Path(sys.prefix)  # the virtual environment running the tests


@dataclass(frozen=True)
class Command:
    page: str
    line: int
    argv: tuple[str, ...]
    expected: str


def _blocks(text: str, lang: str) -> list[tuple[int, str]]:
    """``(first line number, body)`` of every fenced block of a language."""
    out = []
    for m in re.finditer(rf"^```{lang}\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL):
        out.append((text.count("\n", 0, m.start()) + 2, m.group(1)))
    return out


def _console_commands(page: Path) -> list[Command]:
    cmds: list[Command] = []
    for first, body in _blocks(page.read_text(encoding="utf-8"), "console"):
        lines = body.splitlines()
        k = 0
        while k < len(lines):
            line = lines[k]
            if not line.startswith("$ "):
                raise AssertionError(f"{page.name}:{first + k}: output before any command")
            start = k
            cmd = line[2:]
            while cmd.endswith("\\"):
                k += 1
                cmd = cmd[:-1] + " " + lines[k].strip()
            k += 1
            out = []
            while k < len(lines) and not lines[k].startswith("$ "):
                out.append(lines[k])
                k += 1
            words = shlex.split(cmd)
            assert words[0] in ("rwsteer", ".venv/bin/rwsteer"), f"{page.name}:{first + start}"
            cmds.append(Command(page.name, first + start, tuple(words[1:]), "\n".join(out)))
    return cmds


PAGES = sorted(DOCS.glob("*.md"))


def _steps(page: Path) -> list[tuple[int, str, list[Command] | str]]:
    """The page's runnable blocks in document order: ``(line, kind, body)`` with the
    commands of a ``console`` block, or the script of an ``sh`` block of a how-to."""
    text = page.read_text(encoding="utf-8")
    out: list[tuple[int, str, list[Command] | str]] = []
    cmds = _console_commands(page)
    by_block: dict[int, list[Command]] = {}
    for first, body in _blocks(text, "console"):
        n = len(body.splitlines())
        by_block[first] = [c for c in cmds if first <= c.line < first + n]
    for first, cs in by_block.items():
        out.append((first, "console", cs))
    if page.name.startswith("howto-"):
        for first, body in _blocks(text, "sh"):
            out.append((first, "sh", body))
    return sorted(out, key=lambda t: t[0])


STEPS = {p.name: _steps(p) for p in PAGES}
STEPS = {k: v for k, v in STEPS.items() if v}

# generated folder names carry a UTC timestamp
_STAMP = re.compile(r"\d{8}T\d{6}Z")


def _normalise(text: str) -> str:
    return _STAMP.sub("<UTC>", text).rstrip()


_EXIT = re.compile(r"^\[exit status (\d+)\]$")


def _expected_status(expected: str) -> tuple[int, str]:
    """The exit status the page states and the output without its status line."""
    lines = expected.splitlines()
    if lines and (m := _EXIT.match(lines[-1])):
        return int(m.group(1)), "\n".join(lines[:-1])
    return (2 if "rwsteer: error:" in expected else 0), expected


def _matches(actual: str, expected: str) -> bool:
    """Line-by-line equality; a page line ``X...`` matches a line starting with ``X``,
    a page line that is exactly ``...`` matches any number of lines (also none)."""
    got, want = actual.splitlines(), expected.splitlines()

    def match(i: int, j: int) -> bool:
        if j == len(want):
            return i == len(got)
        w = want[j]
        if w == "...":
            return any(match(k, j + 1) for k in range(i, len(got) + 1))
        if i == len(got):
            return False
        ok = got[i].startswith(w[:-3]) if w.endswith("...") else got[i] == w
        return ok and match(i + 1, j + 1)

    return match(0, 0)


def _run(argv: tuple[str, ...]) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        try:
            status = cli.main(list(argv))
        except SystemExit as exc:  # --help
            status = int(exc.code or 0)
    return status, buf.getvalue()


def test_the_matcher_is_strict() -> None:
    assert _matches("a\nb c", "a\nb c") and _matches("a\nb c d", "a\nb ...")
    assert not _matches("a\nb", "a") and not _matches("a\nc", "a\nb...")
    assert _matches("a\nx\ny\nb", "a\n...\nb") and _matches("a\nb", "a\n...\nb")
    assert not _matches("a\nx\nc", "a\n...\nb")
    assert _expected_status("x\n[exit status 1]") == (1, "x")
    assert _expected_status("rwsteer: error: y") == (2, "rwsteer: error: y")


def test_the_pages_show_commands() -> None:
    """The harness finds the examples (a parser that finds none would pass vacuously)."""
    n = sum(len(b) for steps in STEPS.values() for _, kind, b in steps if kind == "console")
    assert n >= 15
    assert any(kind == "sh" for _, kind, _ in STEPS["howto-own-machine.md"])


def _run_sh(page: str, first: int, body: str, cwd: Path) -> None:
    proc = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", body],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, (
        f"{page}:{first}: exit status {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    )


@pytest.mark.parametrize("page", sorted(STEPS))
def test_page_commands_run_as_written(
    page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COLUMNS", "88")  # the width of the help texts on the pages
    os.symlink(VENV, tmp_path / ".venv")  # the README's setup, for `.venv/bin/...`
    for first, _kind, body in STEPS[page]:
        if isinstance(body, str):
            _run_sh(page, first, body, tmp_path)
            continue
        for c in body:
            status, out = _run(c.argv)
            where = f"{c.page}:{c.line}: rwsteer {shlex.join(c.argv)}"
            want_status, want = _expected_status(c.expected)
            assert status == want_status, f"{where}: exit status {status}\n{out}"
            assert _matches(_normalise(out), _normalise(want)), (
                f"{where}: output differs\n--- page\n{want}\n--- actual\n{out}"
            )
