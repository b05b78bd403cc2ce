"""Atomic output writing: nothing half-written is ever left in an output folder.

Every file goes to a temporary name beside its destination (hidden, suffix
``.partial``) and is moved into place with :func:`os.replace`, which is atomic on
POSIX file systems; the temporary file is removed on any exception raised while
writing. The commands write their whole output through :func:`staged_output_dir`: the
files are built in a hidden staging folder and moved into the output folder only when
all of them are complete (:func:`check_output_dir` refuses a bad folder before any
work).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .errors import OutputExistsError

__all__ = [
    "OutputExistsError",
    "atomic_open",
    "check_output_dir",
    "figure_bytes",
    "render_figure",
    "save_figure",
    "staged_output_dir",
    "write_bytes",
    "write_csv",
    "write_json",
    "write_text",
]

PARTIAL_SUFFIX = ".partial"


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success rename it onto ``path``.

    Parameters
    ----------
    path
        Final destination.
    mode
        ``"w"`` (text, UTF-8, ``\\n`` newlines) or ``"wb"``.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode {mode!r} is not allowed; allowed: 'w', 'wb'")
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=PARTIAL_SUFFIX, dir=dest.parent)
    try:
        if mode == "w":
            fh: IO[Any] = open(fd, "w", encoding="utf-8", newline="\n")  # noqa: SIM115
        else:
            fh = open(fd, "wb")  # noqa: SIM115
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual mode
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | Path, text: str) -> Path:
    """Write text atomically; returns the path."""
    with atomic_open(path, "w") as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write bytes atomically; returns the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_json(path: str | Path, obj: Any) -> Path:
    """Write JSON atomically (indented, keys in insertion order, finite numbers only).

    The text is streamed to the file piece by piece: the bytes are those of
    ``json.dumps(obj, indent=2, allow_nan=False) + "\\n"``, without holding the whole
    text (for an indented document, a list of millions of small strings) in memory.
    """
    encoder = json.JSONEncoder(indent=2, allow_nan=False)
    with atomic_open(path, "w") as fh:
        for chunk in encoder.iterencode(obj):
            fh.write(chunk)
        fh.write("\n")
    return Path(path)


def write_csv(path: str | Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Write a CSV table atomically with a header row, streamed row by row."""
    with atomic_open(path, "w") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for row in rows:
            w.writerow(row)
    return Path(path)


def save_figure(fig: Any, stem: str | Path, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Save a matplotlib figure atomically as ``stem.png``, ``stem.svg``, ...

    Returns the written paths. SVGs are written without a creation date so that
    repeated runs give identical files. The figure is rendered once per format (see
    :func:`render_figure`).
    """
    rendered = render_figure(lambda: fig, formats)
    return [write_bytes(Path(f"{stem}.{fmt}"), rendered[fmt]) for fmt in formats]


def render_figure(
    build: Callable[[], Any],
    formats: Sequence[str],
    *,
    dpi: int = 150,
    png_dpi: int | None = None,
    done: Callable[[str], None] | None = None,
) -> dict[str, bytes]:
    """Build a matplotlib figure, render it once to each format and let it go.

    The figure pipeline of every study figure: one figure is drawn once per format,
    never twice for one format, and is not kept. Figures on the Agg canvas (see
    :func:`rwsteer.studies.plotting.figure`) belong to no pyplot figure manager, so
    there is nothing to close: dropping the last reference frees the figure. (Clearing
    it explicitly would rebuild every axes, costing more than the drawing itself.)

    Parameters
    ----------
    build
        Makes the figure (called once).
    formats
        Output formats understood by :meth:`matplotlib.figure.Figure.savefig`, e.g.
        ``("png", "svg")``; each is rendered once, in this order.
    dpi
        Resolution of raster formats and of rasterised layers in vector formats [dots
        per inch].
    png_dpi
        Resolution of the PNG when it should differ from ``dpi``.
    done
        Called with each format right after it was rendered (progress reporting).

    Returns
    -------
    dict
        Format to the rendered bytes, in the order of ``formats``.
    """
    fig = build()
    out: dict[str, bytes] = {}
    for fmt in formats:
        if fmt not in out:
            out[fmt] = figure_bytes(fig, fmt, dpi=png_dpi if fmt == "png" and png_dpi else dpi)
        if done is not None:
            done(fmt)
    return out


def figure_bytes(fig: Any, fmt: str, *, dpi: int = 150) -> bytes:
    """A matplotlib figure rendered to bytes; SVGs and PDFs are reproducible (fixed id
    salt, no creation date)."""
    import matplotlib

    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "rwsteer"}):
        # no creation date in vector formats: identical reruns give identical files
        metadata: dict[str, None] = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}.get(
            fmt, {}
        )
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=metadata)
    return buf.getvalue()


STAGING_PREFIX = ".rwsteer-staging-"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_staging(parent: Path) -> None:
    """Remove staging folders left by runs that were killed (their process is gone)."""
    for d in parent.glob(f"{STAGING_PREFIX}*"):
        try:
            pid = int(d.name.rsplit("-", 2)[-2])
        except (ValueError, IndexError):
            continue
        if d.is_dir() and not _pid_alive(pid):
            shutil.rmtree(d, ignore_errors=True)


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    return p


def check_output_dir(path: str | Path, *, force: bool = False) -> Path:
    """Refuse an output folder before any work: the checks :func:`staged_output_dir`
    makes, without creating anything.

    Raises
    ------
    NotADirectoryError
        ``path`` (or a parent) exists and is not a folder.
    OutputExistsError
        ``path`` is a non-empty folder and ``force`` is false.
    PermissionError
        The folder, or the nearest existing parent it would be created in, is not
        writable.
    """
    out = Path(path)
    base = _existing_ancestor(out)
    if not base.is_dir():
        raise NotADirectoryError(f"output path {str(out)!r}: {str(base)!r} is not a folder")
    existing = base == out.absolute()
    if existing and not force and any(p for p in out.iterdir() if not _is_ours_temporary(p)):
        raise OutputExistsError(out)
    what = "output folder" if existing else "folder to create it in"
    try:  # a real probe: mode bits, read-only file systems, /sys and /proc alike
        os.rmdir(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}probe-", dir=base))
    except OSError as exc:
        raise PermissionError(
            f"output folder {str(out)!r} cannot be written: the {what} {str(base)!r} is not "
            f"writable ({exc.strerror or exc})"
        ) from None
    return out


def _is_ours_temporary(p: Path) -> bool:
    return p.name.startswith(STAGING_PREFIX) or (
        p.name.startswith(".") and p.name.endswith(PARTIAL_SUFFIX)
    )


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM for the few renames that move a finished run into place,
    and deliver them afterwards (only possible in the main thread; elsewhere a no-op)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if pending:
            if pending[0] == signal.SIGINT:
                raise KeyboardInterrupt
            raise KeyboardInterrupt(f"signal {pending[0]}")


@contextlib.contextmanager
def staged_output_dir(path: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Build the files of an output folder in a hidden staging folder, then move them
    into place at the end.

    The caller writes every file into the yielded staging folder (flat: no
    sub-folders). When the block finishes without an exception:

    * a new (or empty) ``path`` gets them at once: the staging folder, a sibling of
      ``path``, is renamed to ``path``;
    * an existing non-empty ``path`` (only with ``force``; the staging folder is then
      inside it) gets each file renamed over the file of the same name. Nothing else in
      the folder is touched: ``force`` replaces what this run writes and never deletes
      other files. The renames run with SIGINT/SIGTERM held, so an interrupt leaves the
      old set or the new one, not a mix.

    On any exception, including ``KeyboardInterrupt``, the staging folder is deleted, so
    an interrupted run leaves no partial output; a run killed outright leaves only a
    hidden staging folder, which the next run in the same place removes. ``path`` may be
    ``.``.

    Raises
    ------
    OutputExistsError
        ``path`` exists and is not empty while ``force`` is false (checked before and
        after the block).
    NotADirectoryError, PermissionError
        As :func:`check_output_dir`.
    """
    out = Path(path)
    check_output_dir(out, force=force)
    in_place = out.is_dir()
    home = out if in_place else (out.parent if str(out.parent) else Path("."))
    home.mkdir(parents=True, exist_ok=True)
    _remove_stale_staging(home)
    stage = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-", dir=home))
    try:
        yield stage
        for entry in stage.iterdir():
            if not entry.is_file():
                raise RuntimeError(f"staging folder holds {entry.name!r}, not a file")
        if in_place:
            check_output_dir(out, force=force)
            with _signals_deferred():
                for entry in sorted(stage.iterdir()):
                    os.replace(entry, out / entry.name)
            os.rmdir(stage)
        else:
            if out.exists() and not out.is_dir():
                raise NotADirectoryError(f"output path {str(out)!r} exists and is not a folder")
            if out.exists() and any(out.iterdir()):
                raise OutputExistsError(out)  # created and filled by someone else meanwhile
            os.chmod(stage, 0o777 & ~_umask())  # mkdtemp creates 0700
            with _signals_deferred():
                if out.exists():
                    os.rmdir(out)  # empty, created meanwhile
                os.replace(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
