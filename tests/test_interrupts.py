"""Fault injection: interrupt every writing command at spread-out moments of its run.

Each command is run once to completion (its full file set and its duration), then again
and again with SIGINT (Ctrl-C) or SIGTERM sent at fractions of that duration. Every
interrupted run must exit with status 130 (or 0 when it finished first) without a
traceback, and leave the output folder either absent or complete — never a partial set
of files, never a hidden staging folder.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

COMMANDS = {
    "study": ["study", "--speeds", "5:25:5", "--designs", "fws-column,lqr"],
    "export-c": ["export-c", "--method", "optimal-damping", "--speeds", "1:30:0.5"],
    "reproduce-fig4": ["reproduce", "fig4", "--speed", "10"],
}
FRACTIONS = (0.15, 0.35, 0.55, 0.75, 0.95)
STARTUP = 0.15  # [s] before this the interpreter itself is still starting (see cli docs)


def _run(argv: list[str], out: Path, delay: float | None, sig: int) -> tuple[int, str, float]:
    cmd = [sys.executable, "-m", "rwsteer", *argv, "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if delay is not None:
        time.sleep(delay)
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err, time.perf_counter() - t0


@pytest.mark.parametrize("name", list(COMMANDS))
def test_interrupted_writing_command_leaves_nothing_partial(tmp_path: Path, name: str) -> None:
    argv = COMMANDS[name]
    code, err, duration = _run(argv, tmp_path / "full", None, signal.SIGINT)
    assert code == 0, err
    complete = sorted(p.name for p in (tmp_path / "full").iterdir())
    for k, frac in enumerate(FRACTIONS):
        sig = signal.SIGINT if k % 2 == 0 else signal.SIGTERM
        out = tmp_path / f"run{k}"
        delay = max(STARTUP, frac * duration)
        code, err, _ = _run(argv, out, delay, sig)
        assert "Traceback" not in err, f"{name} at {delay:.2f} s: {err}"
        assert code in (0, 130), f"{name} at {delay:.2f} s: exit {code}: {err}"
        if code == 130:
            assert "interrupted" in err
        if out.exists():
            assert sorted(p.name for p in out.iterdir()) == complete, f"{name} at {delay:.2f} s"
        leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
        assert leftovers == [], f"{name} at {delay:.2f} s left {leftovers}"
