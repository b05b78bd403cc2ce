"""``rwsteer study``: the command, its output folder, bad input and interrupted runs.

Most runs replace the figure rendering (matplotlib, several seconds per report) by
stand-in images; one run renders the real figures end to end. Interrupted runs are real
subprocesses killed by a signal, once while computing and once while the report folder
is being written (that run's writer pauses after its first file, so the signal lands
inside the staging phase deterministically).
"""

from __future__ import annotations

import csv
import io
import json
import os
import pty
import re
import select
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType

import pytest

import rwsteer.models
from rwsteer._io import STAGING_PREFIX
from rwsteer.cli import main
from rwsteer.cli.study import ProgressBar
from rwsteer.models import DEFAULT_VEHICLE
from rwsteer.studies import DESIGNS
from rwsteer.studies import report as report_mod
from rwsteer.studies.report import DEFAULT_FORMATS, FIGURES

PNG = b"\x89PNG\r\n\x1a\n stand-in"
SVG = b"<svg xmlns='http://www.w3.org/2000/svg'/>"
SHORT = ["--speeds", "5:25:5"]
STUDY_FILES = {"report.html", "table.csv", "table.json", "summary.csv", "metadata.json"} | {
    f"{stem}.{ext}" for stem, _, _ in FIGURES for ext in DEFAULT_FORMATS
}
VEHICLE_FILE = Path(rwsteer.models.__file__).parent / "vehicles" / f"{DEFAULT_VEHICLE}.toml"
RUN_CLI = "import sys; from rwsteer.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.fixture
def stand_in_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        report_mod,
        "render_figures",
        lambda result, formats, **kw: {s: {"png": PNG, "svg": SVG} for s, _, _ in FIGURES},
    )


def written(out: str) -> tuple[str, list[str]]:
    """Parse the first line ``wrote N files to OUT: a, b, ...``."""
    m = re.fullmatch(r"wrote (\d+) files to (.+): (.+)", out.splitlines()[0])
    assert m, out
    names = m.group(3).split(", ")
    assert int(m.group(1)) == len(names)
    return m.group(2), names


def table_designs(folder: Path) -> list[str]:
    with (folder / "table.csv").open(newline="", encoding="utf-8") as fh:
        return list(dict.fromkeys(r["design"] for r in csv.DictReader(fh)))


# ---------------------------------------------------------------------- good runs
def test_study_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The real thing, figures included: exit 0, files listed, silent stderr off a TTY."""
    out = tmp_path / "study"
    assert main(["study", *SHORT, "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""  # no progress bar: stderr is not a terminal
    where, names = written(cap.out)
    assert where == str(out)
    assert set(names) == STUDY_FILES == {p.name for p in out.iterdir()}
    for name in DESIGNS:  # one summary line per design
        assert re.search(rf"^\s+{re.escape(name)}\s+in region at", cap.out, re.M), name
    page = (out / "report.html").read_text(encoding="utf-8")
    assert page.count("data:image/png;base64,") == len(FIGURES)
    md = json.loads((out / "metadata.json").read_text(encoding="utf-8"))
    assert md["command_line"][0] == "rwsteer"
    assert md["vehicle"] == DEFAULT_VEHICLE
    assert md["speeds"] == {"start": 5.0, "stop": 25.0, "count": 5}
    assert [p.name for p in tmp_path.iterdir()] == ["study"]


def _timestamp(name: str, prefix: str) -> datetime:
    m = re.fullmatch(rf"{re.escape(prefix)}-(\d{{8}}-\d{{6}})", name)
    assert m, name
    return datetime.strptime(m.group(1), "%Y%m%d-%H%M%S").replace(tzinfo=UTC)


@pytest.mark.usefixtures("stand_in_figures")
def test_default_output_folder_is_vehicle_and_timestamp(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    before = datetime.now(UTC).replace(microsecond=0)
    assert main(["study", *SHORT, "--designs", "fws-column"]) == 0
    after = datetime.now(UTC)
    (folder,) = (tmp_path / "results").iterdir()
    assert before <= _timestamp(folder.name, DEFAULT_VEHICLE) <= after
    assert written(capsys.readouterr().out)[0] == f"results/{folder.name}"
    assert {p.name for p in folder.iterdir()} >= {"report.html", "table.csv", "metadata.json"}
    # a vehicle file names the folder after its stem
    shutil.copy(VEHICLE_FILE, tmp_path / "my-machine.toml")
    assert main(["study", *SHORT, "--designs", "fws-column", "--vehicle", "my-machine.toml"]) == 0
    stems = sorted(p.name.rsplit("-", 2)[0] for p in (tmp_path / "results").iterdir())
    assert stems == sorted([DEFAULT_VEHICLE, "my-machine"])


@pytest.mark.usefixtures("stand_in_figures")
def test_designs_region_damping_and_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "study"
    args = ["study", *SHORT, "--out", str(out), "--designs", "lqr,emulation"]
    args += ["--region", "decay=0.5,damping_ratio=0.3", "--damping", "3", "--step-torque", "2"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert table_designs(out) == ["emulation", "lqr"]
    assert "fws-column" not in printed and "lqr" in printed
    md = json.loads((out / "metadata.json").read_text(encoding="utf-8"))
    assert md["region"] == {"decay": 0.5, "damping_ratio": 0.3, "frequency": None}
    assert md["designs"] == ["emulation", "lqr"]
    assert (md["fixed_damping"], md["step_torque"]) == (3.0, 2.0)
    # the same folder again: refused, then replaced with --force
    assert main(args) == 2
    assert "--force" in capsys.readouterr().err
    assert table_designs(out) == ["emulation", "lqr"]
    again = ["study", *SHORT, "--out", str(out), "--designs", "rws-column", "--force"]
    assert main(again) == 0
    assert table_designs(out) == ["rws-column"]
    assert json.loads((out / "metadata.json").read_text(encoding="utf-8"))["designs"] == [
        "rws-column"
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]  # nothing else left


# ---------------------------------------------------------------------- bad input
BAD_INPUT = [
    (["--designs", "magic"], "design 'magic' is unknown"),
    (["--designs", "lqr,lqr"], "given twice"),
    (["--region", "decay=-1"], "decay"),
    (["--region", "speed=3"], "region key 'speed' is unknown"),
    (["--region", "damping_ratio=1.5"], "damping_ratio"),
    (["--region", "damping=0.2"], "region key 'damping' is ambiguous"),
    (["--speeds", "0:1:1"], "START"),
    (["--speeds", "5:1:1"], "STOP"),
    (["--speeds", "1:5"], "START:STOP:STEP"),
    (["--set", "m=-1"], "m"),
    (["--set", "warp=1"], "unknown parameter 'warp'"),
    (["--set", "m"], "SYMBOL=VALUE"),
    (["--vehicle", "no-such-machine"], "no-such-machine"),
    (["--damping", "abc"], "--damping"),
    (["--damping", "-1"], "damping"),
    (["--step-torque", "0"], "step_torque"),
    (["--bogus"], "unrecognized arguments"),
]


@pytest.mark.parametrize(("extra", "needle"), BAD_INPUT)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], needle: str
) -> None:
    out = tmp_path / "study"
    assert main(["study", "--out", str(out), *SHORT, *extra]) == 2
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("rwsteer: error: ")
    assert needle in lines[0]
    assert "Traceback" not in cap.err and cap.out == ""
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_missing_vehicle_file_and_busy_folder_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "missing.toml"
    assert main(["study", *SHORT, "--vehicle", str(missing), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "missing.toml" in err and "Traceback" not in err
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine", encoding="utf-8")
    assert main(["study", *SHORT, "--out", str(busy)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "--force" in err
    assert [p.name for p in busy.iterdir()] == ["notes.txt"]
    a_file = tmp_path / "file"
    a_file.write_text("x", encoding="utf-8")
    assert main(["study", *SHORT, "--out", str(a_file)]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy", "file"]


def test_module_entry_point_reports_bad_input_in_one_line(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "rwsteer.cli", "study", "--speeds", "0:1:1"],
        check=False,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr


# ---------------------------------------------------------------------- progress bar
class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_draws_on_a_terminal() -> None:
    stream = FakeTTY()
    bar = ProgressBar(stream, width=20)
    assert bar.enabled
    bar("design lqr", 0.5)
    text = stream.getvalue()
    assert text.startswith("\r[" + "#" * 10 + "-" * 10 + "]")
    assert " 50%" in text and "design lqr" in text and "\n" not in text
    bar("done", 1.0)
    assert stream.getvalue().endswith("\n")
    assert "\r[" + "#" * 20 + "]" in stream.getvalue()
    bar("beyond", 1.7)  # clamped to a full bar
    assert "\r[" + "#" * 20 + "]" in stream.getvalue().rsplit("\n", 2)[-2]


def test_progress_bar_is_silent_off_a_terminal(capsys: pytest.CaptureFixture[str]) -> None:
    bar = ProgressBar()  # sys.stderr, captured: not a TTY
    assert not bar.enabled
    bar("design lqr", 0.5)
    bar("done", 1.0)
    plain = io.StringIO()
    ProgressBar(plain)("x", 0.3)
    assert plain.getvalue() == ""
    assert capsys.readouterr() == ("", "")


# ---------------------------------------------------------------------- killed runs
class Run:
    """A ``rwsteer study`` subprocess whose stderr is a pseudo-terminal (progress shown)."""

    def __init__(self, args: list[str], cwd: Path, code: str = RUN_CLI) -> None:
        master, slave = pty.openpty()
        self.master = master
        self.buffer = ""
        self.proc = subprocess.Popen(
            [sys.executable, "-c", code, "study", *args],
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=slave,
        )
        os.close(slave)

    def _read(self, timeout: float) -> bool:
        ready, _, _ = select.select([self.master], [], [], timeout)
        if not ready:
            return True
        try:
            chunk = os.read(self.master, 4096)
        except OSError:  # EIO: the child closed the terminal
            return False
        if not chunk:
            return False
        self.buffer += chunk.decode(errors="replace")
        return True

    def wait_for(self, text: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.buffer:
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.proc.kill()
                raise AssertionError(f"{text!r} never appeared; stderr so far: {self.buffer!r}")
            self._read(0.1)

    def finish(self, timeout: float = 60.0) -> int:
        rc = self.proc.wait(timeout=timeout)
        while self._read(0.05):
            pass
        os.close(self.master)
        assert self.proc.stdout is not None
        self.proc.stdout.close()
        return rc


@pytest.fixture
def runs() -> Iterator[list[Run]]:
    started: list[Run] = []
    yield started
    for r in started:  # never leave a child behind, even when a test fails
        if r.proc.poll() is None:
            r.proc.kill()
            r.proc.wait()


def visible_or_partial(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if not p.name.startswith(".")] + [
        p.name for p in folder.rglob("*.partial")
    ]


SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGKILL]


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_run_killed_while_computing_leaves_nothing(
    tmp_path: Path, runs: list[Run], sig: int
) -> None:
    out = tmp_path / "study"
    run = Run(["--speeds", "1:40:0.05", "--out", str(out)], tmp_path)
    runs.append(run)
    run.wait_for("design rws-column")  # the sweep is under way (the bar is on the tty)
    assert "\r[" in run.buffer
    # Signal in the middle of the design's computation, not on the CasADi call that
    # follows the progress report at once (see the CasADi conversion test below).
    time.sleep(0.3)
    assert run.proc.poll() is None  # still computing (781 speeds take seconds)
    run.proc.send_signal(sig)
    rc = run.finish()
    if sig == signal.SIGKILL:
        assert rc == -signal.SIGKILL
    else:
        assert rc == 130, run.buffer
        assert "interrupted" in run.buffer and "Traceback" not in run.buffer
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # not even a staging folder: nothing was written


def test_numeric_casadi_path_has_no_signal_swallowing_conversion() -> None:
    """CasADi's numpy-to-DM conversion (DM_from_array) wraps its work in a bare
    ``except`` and swallows a KeyboardInterrupt raised inside it. The numeric path
    evaluates through ``Function.buffer`` instead, so that conversion never runs, and a
    SIGINT during the evaluation reaches the caller."""
    from rwsteer.design import emulation_gains
    from rwsteer.models import Parameters, linearize_sweep

    # build and cache the symbolic functions first: their one-time construction does
    # convert constants to DM, the repeated numeric evaluations must not
    linearize_sweep("sbw", [5.0, 10.0, 15.0])
    emulation_gains(Parameters.reference(), [5.0, 10.0], 1.0)
    conversions: list[str] = []

    def watch(frame: FrameType, event: str, arg: object) -> None:
        if event in ("call", "c_call") and frame.f_code.co_name == "DM_from_array":
            conversions.append(frame.f_code.co_name)

    sys.setprofile(watch)
    try:
        linearize_sweep("sbw", [5.0, 10.0, 15.0])
        emulation_gains(Parameters.reference(), [5.0, 10.0], 1.0)
    finally:
        sys.setprofile(None)
    assert conversions == []

    landed: list[bool] = []

    def interrupt(frame: FrameType, event: str, arg: object) -> None:
        if not landed and event == "c_call" and frame.f_code.co_name == "evaluate_dense":
            landed.append(True)
            signal.raise_signal(signal.SIGINT)  # arrives in the middle of the evaluation

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.setprofile(interrupt)
    try:
        with pytest.raises(KeyboardInterrupt):
            linearize_sweep("sbw", [5.0, 10.0, 15.0])
    finally:
        sys.setprofile(None)
        signal.signal(signal.SIGINT, previous)
    assert landed == [True]


SLOW_WRITER = f"""
import sys, time
import rwsteer.studies.report as rep
rep.render_figures = lambda result, formats, **kw: {{
    s: {{"png": {PNG!r}, "svg": {SVG!r}}} for s, _, _ in rep.FIGURES
}}
_write = rep.write_bytes
def slow(path, data):
    out = _write(path, data)
    sys.stderr.write("WROTE " + str(path) + "\\n")
    sys.stderr.flush()
    time.sleep(60)
    return out
rep.write_bytes = slow
{RUN_CLI}
"""


@pytest.mark.usefixtures("stand_in_figures")
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_run_killed_while_writing_leaves_no_partial_output(
    tmp_path: Path, runs: list[Run], sig: int, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "study"
    args = ["--speeds", "5:15:5", "--designs", "fws-column,emulation", "--out", str(out)]
    run = Run(args, tmp_path, code=SLOW_WRITER)
    runs.append(run)
    run.wait_for("WROTE ")  # one complete file is in the staging folder, more to come
    staging = [p for p in tmp_path.iterdir() if p.name.startswith(STAGING_PREFIX)]
    assert len(staging) == 1 and any(staging[0].iterdir())
    run.proc.send_signal(sig)
    rc = run.finish()
    assert not out.exists()
    assert visible_or_partial(tmp_path) == []
    if sig != signal.SIGKILL:
        assert rc == 130, run.buffer
        assert list(tmp_path.iterdir()) == []  # the staging folder went with the signal
        return
    assert rc == -signal.SIGKILL
    # killed outright: only the hidden staging sibling stays, and the next run removes it
    assert [p.name for p in tmp_path.iterdir()] == [staging[0].name]
    other = tmp_path / "next"
    assert main(["study", *SHORT, "--designs", "fws-column", "--out", str(other)]) == 0
    capsys.readouterr()
    assert [p.name for p in tmp_path.iterdir()] == ["next"]


INTERRUPT_IN_FINALISER = f"""
import sys, time
import rwsteer.studies.report as rep

class Finalised:
    def __del__(self):
        raise KeyboardInterrupt  # what a Ctrl-C landing in a finaliser looks like

def render(result, formats, **kw):
    sys.stderr.write("FINALISING\\n")
    sys.stderr.flush()
    Finalised()  # freed at once: the interrupt goes to sys.unraisablehook
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:  # the interrupt must come back and end this
        sum(range(1000))
    sys.stderr.write("NEVER INTERRUPTED\\n")
    return {{s: {{"png": {PNG!r}}} for s, _, _ in rep.FIGURES}}

rep.render_figures = render
{RUN_CLI}
"""


def test_an_interrupt_swallowed_by_a_finaliser_still_ends_the_run(
    tmp_path: Path, runs: list[Run]
) -> None:
    """Python hands an exception raised in a finaliser to sys.unraisablehook instead of
    the running code; the CLI delivers such an interrupt again once the finaliser has
    returned, so the run ends as interrupted: exit 130, one line, no traceback, nothing
    written."""
    out = tmp_path / "study"
    args = ["--speeds", "5:15:5", "--designs", "fws-column,emulation", "--out", str(out)]
    run = Run(args, tmp_path, code=INTERRUPT_IN_FINALISER)
    runs.append(run)
    rc = run.finish(timeout=120.0)
    assert "FINALISING" in run.buffer
    assert "NEVER INTERRUPTED" not in run.buffer
    assert "Traceback" not in run.buffer and "Exception ignored" not in run.buffer, run.buffer
    assert rc == 130 and "interrupted" in run.buffer
    assert not out.exists() and visible_or_partial(tmp_path) == []
