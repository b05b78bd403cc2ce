"""Atomic output writing (``rwsteer._io``): complete files or none, usual modes, folders.

Every writer goes through a hidden ``.<name>.*.partial`` file beside the destination and
``os.replace``; the tests check the destination after success and after an exception
raised mid-write (including ``KeyboardInterrupt``), and that no temporary file remains.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
import tracemalloc
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from rwsteer._io import (
    PARTIAL_SUFFIX,
    STAGING_PREFIX,
    OutputExistsError,
    atomic_open,
    render_figure,
    save_figure,
    staged_output_dir,
    write_bytes,
    write_csv,
    write_json,
    write_text,
)


def temp_files(folder: Path) -> list[str]:
    return sorted(
        p.name
        for p in folder.rglob("*")
        if p.name.endswith(PARTIAL_SUFFIX) or p.name.startswith(STAGING_PREFIX)
    )


@pytest.fixture
def umask_022() -> Iterator[None]:
    old = os.umask(0o022)
    yield
    os.umask(old)


class BoomError(Exception):
    pass


# ---------------------------------------------------------------------- atomic files
@pytest.mark.usefixtures("umask_022")
def test_atomic_open_text_and_binary(tmp_path: Path) -> None:
    dest = tmp_path / "sub" / "a.txt"  # missing parent folders are created
    with atomic_open(dest) as fh:
        fh.write("héllo\nworld\n")
        # nothing visible under the final name until the block ends
        assert not dest.exists()
        assert len(temp_files(tmp_path)) == 1
    assert dest.read_bytes() == "héllo\nworld\n".encode()
    with atomic_open(tmp_path / "b.bin", "wb") as fh:
        fh.write(b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert temp_files(tmp_path) == []
    with pytest.raises(ValueError, match="mode 'a'"), atomic_open(tmp_path / "c.txt", "a"):
        pass


@pytest.mark.parametrize("exc", [BoomError, KeyboardInterrupt])
def test_atomic_open_failure_keeps_the_old_file_and_no_temp(
    tmp_path: Path, exc: type[BaseException]
) -> None:
    dest = tmp_path / "a.txt"
    dest.write_text("old complete content", encoding="utf-8")
    with pytest.raises(exc), atomic_open(dest) as fh:
        fh.write("new half")
        raise exc()
    assert dest.read_text(encoding="utf-8") == "old complete content"
    assert temp_files(tmp_path) == []
    fresh = tmp_path / "fresh.txt"
    with pytest.raises(exc), atomic_open(fresh, "wb") as fh:
        fh.write(b"half")
        raise exc()
    assert not fresh.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664)])
def test_file_modes_follow_the_umask(tmp_path: Path, mask: int, mode: int) -> None:
    """``mkstemp`` creates 0600; the writers give the usual ``0666 & ~umask``."""
    old = os.umask(mask)
    try:
        paths = [
            write_text(tmp_path / "a.txt", "x"),
            write_bytes(tmp_path / "b.bin", b"x"),
            write_json(tmp_path / "c.json", {"a": 1}),
            write_csv(tmp_path / "d.csv", ["a"], [[1]]),
        ]
    finally:
        os.umask(old)
    for p in paths:
        assert p.stat().st_mode & 0o777 == mode, p.name


def test_write_text_and_bytes_return_the_path(tmp_path: Path) -> None:
    assert write_text(tmp_path / "a.txt", "x\r\ny") == tmp_path / "a.txt"
    assert (tmp_path / "a.txt").read_bytes() == b"x\r\ny"  # no newline translation
    assert write_bytes(str(tmp_path / "b"), b"z") == tmp_path / "b"
    write_text(tmp_path / "a.txt", "replaced")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "replaced"


def test_write_json_round_trips_and_rejects_nan(tmp_path: Path) -> None:
    doc = {"b": [1, 2.5, None, True], "a": {"nested": "ü"}}
    write_json(tmp_path / "d.json", doc)
    text = (tmp_path / "d.json").read_text(encoding="utf-8")
    assert json.loads(text) == doc and text.endswith("\n")
    assert list(json.loads(text)) == ["b", "a"]  # insertion order kept
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="JSON"):
            write_json(tmp_path / "bad.json", {"x": [1.0, bad]})
    write_json(tmp_path / "d.json", {"x": 1})
    with pytest.raises(ValueError, match="JSON"):
        write_json(tmp_path / "d.json", {"x": math.nan})
    assert json.loads((tmp_path / "d.json").read_text(encoding="utf-8")) == {"x": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json"]


def _table(n: int) -> list[dict[str, Any]]:
    return [
        {"design": "lqr", "speed": 1.0 + 0.001 * k, "ok": k % 3 == 0, "x": None, "y": k / 7}
        for k in range(n)
    ]


def test_write_json_writes_exactly_the_indented_dump(tmp_path: Path) -> None:
    doc = {"rows": _table(50), "nested": {"ü": [[], {}, [1, [2.5e-300]]]}, "empty": []}
    write_json(tmp_path / "d.json", doc)
    expected = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    assert (tmp_path / "d.json").read_bytes() == expected.encode("utf-8")


@pytest.mark.parametrize("writer", ["json", "csv"])
def test_writers_stream_instead_of_building_the_text(tmp_path: Path, writer: str) -> None:
    """The study's tables (one row per design and speed) reach hundreds of MB: building
    the text first cost several times its size (``rwsteer study`` on 39 001 speeds
    peaked at 1.5 GB). Streamed, the writer's own allocations stay a small fraction of
    the file."""
    rows = _table(15_000 if writer == "json" else 40_000)  # files of 1.9 and 1.4 MB
    path = tmp_path / f"t.{writer}"
    tracemalloc.start()
    try:
        if writer == "json":
            write_json(path, {"rows": rows})
        else:
            write_csv(path, list(rows[0]), ([r[h] for h in r] for r in rows))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    size = path.stat().st_size
    assert size > 1_000_000
    # holding the text alone would be `size` bytes; a stream needs the file's buffers
    # (of a fixed size, up to a few hundred kB) and a row
    assert peak < 0.1 * size + 500_000, (peak, size)


def test_write_csv_round_trips(tmp_path: Path) -> None:
    rows = [["fws-column", 1.5, ""], ['a "quoted", comma', 0.1 + 0.2, "x\ny"]]
    write_csv(tmp_path / "t.csv", ["design", "speed", "note"], iter(rows))
    with (tmp_path / "t.csv").open(newline="", encoding="utf-8") as fh:
        back = list(csv.reader(fh))
    assert back[0] == ["design", "speed", "note"]
    assert back[1:] == [[str(c) for c in r] for r in rows]
    assert float(back[2][1]) == 0.1 + 0.2  # repr-exact floats


def test_write_csv_failing_row_source_leaves_nothing(tmp_path: Path) -> None:
    def rows() -> Iterator[list[int]]:
        yield [1]
        raise BoomError

    with pytest.raises(BoomError):
        write_csv(tmp_path / "t.csv", ["a"], rows())
    assert list(tmp_path.iterdir()) == []


def small_figure() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1.5))
    fig.add_subplot().plot([0, 1], [1, 0])
    return fig


def test_save_figure_png_and_svg(tmp_path: Path) -> None:
    fig = small_figure()
    paths = save_figure(fig, tmp_path / "fig")
    assert paths == [tmp_path / "fig.png", tmp_path / "fig.svg"]
    assert paths[0].read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    svg = paths[1].read_bytes()
    assert ET.fromstring(svg).tag.endswith("svg")
    assert b"<dc:date>" not in svg  # no creation date
    assert temp_files(tmp_path) == []
    with pytest.raises(ValueError):
        save_figure(fig, tmp_path / "bad", formats=("nosuchformat",))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "fig.svg"]


def test_save_figure_svg_is_reproducible(tmp_path: Path) -> None:
    fig = small_figure()
    first = save_figure(fig, tmp_path / "a", formats=("svg",))[0].read_bytes()
    second = save_figure(fig, tmp_path / "b", formats=("svg",))[0].read_bytes()
    assert first == second


def test_render_figure_builds_once_and_renders_each_format_once() -> None:
    built: list[Any] = []
    saved: list[tuple[str, int]] = []

    def build() -> Any:
        fig = small_figure()
        real = fig.savefig

        def savefig(fh: Any, format: str, dpi: int, **kwargs: Any) -> None:
            saved.append((format, dpi))
            real(fh, format=format, dpi=dpi, **kwargs)

        fig.savefig = savefig
        built.append(fig)
        return fig

    done: list[str] = []
    out = render_figure(build, ("png", "svg", "pdf"), dpi=120, png_dpi=60, done=done.append)
    assert len(built) == 1
    assert saved == [("png", 60), ("svg", 120), ("pdf", 120)]
    assert done == ["png", "svg", "pdf"]
    assert list(out) == ["png", "svg", "pdf"]
    assert out["png"].startswith(b"\x89PNG\r\n\x1a\n") and out["pdf"].startswith(b"%PDF-")
    assert b"/CreationDate" not in out["pdf"]  # reproducible, like the SVG
    assert (
        render_figure(small_figure, ("pdf",))["pdf"] == render_figure(small_figure, ("pdf",))["pdf"]
    )


# ---------------------------------------------------------------------- folders
def test_check_output_dir(tmp_path: Path) -> None:
    from rwsteer._io import check_output_dir

    out = tmp_path / "a" / "b"
    assert check_output_dir(out) == out and not out.exists()  # nothing is created
    out.mkdir(parents=True)
    assert check_output_dir(out) == out  # existing empty folder: fine
    (out / "r.csv").write_text("x", encoding="utf-8")
    with pytest.raises(OutputExistsError, match="not empty"):
        check_output_dir(out)
    assert isinstance(OutputExistsError("x"), FileExistsError)
    assert check_output_dir(out, force=True) == out
    (tmp_path / "file").write_text("x", encoding="utf-8")
    with pytest.raises(NotADirectoryError):
        check_output_dir(tmp_path / "file", force=True)


def test_a_folder_of_leftover_temporaries_counts_as_empty(tmp_path: Path) -> None:
    """Only temporary files of an interrupted write (or a killed run's staging folder):
    the folder counts as empty."""
    from rwsteer._io import check_output_dir

    out = tmp_path / "o"
    out.mkdir()
    (out / f".table.csv.x1{PARTIAL_SUFFIX}").write_text("half", encoding="utf-8")
    (out / f"{STAGING_PREFIX}999999-x").mkdir()
    assert check_output_dir(out) == out
    (out / "keep.txt").write_text("x", encoding="utf-8")
    with pytest.raises(OutputExistsError):
        check_output_dir(out)


@pytest.mark.usefixtures("umask_022")
def test_staged_output_dir_success(tmp_path: Path) -> None:
    out = tmp_path / "study"
    with staged_output_dir(out) as stage:
        assert stage.parent == tmp_path and stage.name.startswith(STAGING_PREFIX)
        write_text(stage / "a.txt", "a")
        assert not out.exists()  # invisible until complete
    assert [p.name for p in out.iterdir()] == ["a.txt"]
    assert out.stat().st_mode & 0o777 == 0o755  # mkdtemp's 0700 widened per umask
    assert [p.name for p in tmp_path.iterdir()] == ["study"]


@pytest.mark.parametrize("exc", [BoomError, KeyboardInterrupt])
def test_staged_output_dir_exception_removes_everything(
    tmp_path: Path, exc: type[BaseException]
) -> None:
    out = tmp_path / "study"
    with pytest.raises(exc), staged_output_dir(out) as stage:
        write_text(stage / "a.txt", "a")
        raise exc()
    assert list(tmp_path.iterdir()) == []


def test_staged_output_dir_refuses_non_empty_without_force(tmp_path: Path) -> None:
    out = tmp_path / "study"
    out.mkdir()
    (out / "old.txt").write_text("old", encoding="utf-8")
    entered = False
    with pytest.raises(OutputExistsError), staged_output_dir(out):
        entered = True
    assert not entered  # refused before any work
    assert [p.name for p in out.iterdir()] == ["old.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["study"]


def test_staged_output_dir_force_replaces_only_what_it_writes(tmp_path: Path) -> None:
    """--force replaces the files of this run and never deletes anything else (a notes
    file beside an old run survives, issue 10 item 1)."""
    out = tmp_path / "study"
    out.mkdir()
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    (out / "report.html").write_text("old", encoding="utf-8")
    with staged_output_dir(out, force=True) as stage:
        write_text(stage / "report.html", "new")
        write_text(stage / "table.csv", "new")
        assert (out / "report.html").read_text() == "old"  # old results until the new are ready
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "report.html", "table.csv"]
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "report.html").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["study"]  # no staging folder left
    # a forced run that fails keeps the old files
    with pytest.raises(BoomError), staged_output_dir(out, force=True) as stage:
        write_text(stage / "report.html", "newer")
        raise BoomError
    assert (out / "report.html").read_text() == "new"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "report.html", "table.csv"]


def test_staged_output_dir_into_the_current_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--out .`` works (the staging folder is then inside it) and leaves nothing else."""
    monkeypatch.chdir(tmp_path)
    with staged_output_dir(".") as stage:
        write_text(stage / "a.txt", "a")
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    with staged_output_dir(".", force=True) as stage:
        write_text(stage / "a.txt", "b")
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    assert (tmp_path / "a.txt").read_text() == "b"


def test_check_output_dir_refuses_before_any_work(tmp_path: Path) -> None:
    from rwsteer._io import check_output_dir

    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError, match="is not a folder"):
        check_output_dir(tmp_path / "file" / "out")
    # /sys refuses new entries even to root (mode bits alone would not say so for root)
    with pytest.raises(PermissionError, match="cannot be written: the folder to create it in"):
        check_output_dir("/sys/rwsteer-out")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if not os.access(locked, os.W_OK):  # not root: the mode bits count too
            with pytest.raises(PermissionError, match="is not writable"):
                check_output_dir(locked / "new")
    finally:
        locked.chmod(0o700)
    assert not (locked / "new").exists()
    assert list(locked.iterdir()) == []  # the probe leaves nothing


def test_staged_output_dir_checks_again_at_the_end(tmp_path: Path) -> None:
    """A folder filled by someone else meanwhile is not replaced without force."""
    out = tmp_path / "study"
    with pytest.raises(OutputExistsError), staged_output_dir(out) as stage:
        write_text(stage / "mine.txt", "mine")
        out.mkdir()
        (out / "theirs.txt").write_text("theirs", encoding="utf-8")
    assert [p.name for p in out.iterdir()] == ["theirs.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["study"]


def test_staged_output_dir_path_is_a_file(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("x", encoding="utf-8")
    with pytest.raises(NotADirectoryError), staged_output_dir(tmp_path / "f", force=True):
        pass
    assert [p.name for p in tmp_path.iterdir()] == ["f"]


def test_staged_output_dir_relative_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with staged_output_dir("out") as stage:
        write_text(stage / "a.txt", "a")
    assert (tmp_path / "out" / "a.txt").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_stale_staging_removed_only_for_dead_processes(tmp_path: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()  # reaped: its pid is free
    dead = tmp_path / f"{STAGING_PREFIX}{proc.pid}-x1y2z3"
    dead.mkdir()
    write_text(dead / "half.png", "x")
    live = tmp_path / f"{STAGING_PREFIX}{os.getpid()}-a1b2c3"  # this very process
    live.mkdir()
    with staged_output_dir(tmp_path / "out") as stage:
        assert not dead.exists()
        assert live.exists()
        write_text(stage / "a.txt", "a")
    assert live.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out", live.name])
