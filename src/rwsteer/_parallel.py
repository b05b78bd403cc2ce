"""Run independent, CPU-bound tasks of one process on several cores by forking.

The report's figures are drawn by matplotlib, which holds the GIL while it draws, so
threads do not help; a process pool that starts fresh interpreters would import
matplotlib again and pickle the study into each of them, costing more than a figure.
A forked child shares the parent's memory (copy on write): it draws its share of the
figures and sends back only the rendered bytes.

Failure handling is deliberately simple and never changes a result: a child that fails
in any way (an exception, a signal, a truncated answer) is discarded and its tasks are
run again in the parent, which then raises the real exception with its own traceback.
An interrupt (Ctrl-C) reaches the whole process group: the children die at once
(default SIGINT action, no traceback, nothing written) and the parent reaps them while
its ``KeyboardInterrupt`` unwinds. Children never write files, flush inherited buffers
or run exit handlers (they leave with :func:`os._exit`).
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

__all__ = ["available_cpus", "check_jobs", "run_tasks"]

T = TypeVar("T")

MAX_JOBS = 64
"""Largest number of processes a caller may ask for."""


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def check_jobs(jobs: int | None) -> int:
    """The number of processes to use: ``jobs`` checked, or the available CPUs for None.

    Raises
    ------
    rwsteer.errors.ParameterError
        ``jobs`` is not an integer in ``[1, 64]``.
    """
    from .errors import ParameterError

    if jobs is None:
        return available_cpus()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS:
        raise ParameterError(
            f"jobs = {jobs!r} is not allowed; allowed: an integer in [1, {MAX_JOBS}] "
            "(1 draws every figure in this process)"
        )
    return jobs


def _bins(costs: Sequence[float], n: int) -> list[list[int]]:
    """Task indices split into at most ``n`` non-empty groups of similar total cost
    (largest first onto the least loaded group); each group keeps the task order."""
    loads = [0.0] * n
    groups: list[list[int]] = [[] for _ in range(n)]
    for i in sorted(range(len(costs)), key=lambda i: -costs[i]):
        k = min(range(n), key=lambda k: loads[k])
        groups[k].append(i)
        loads[k] += costs[i]
    return [sorted(g) for g in groups if g]


def _child(tasks: Sequence[Callable[[], Any]], indices: Sequence[int], fd: int) -> None:
    """Body of a forked child: run its tasks, send the pickled results, leave."""
    status = 1
    try:
        # the parent's handlers would turn a signal into an exception here: die at once
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        sys.unraisablehook = sys.__unraisablehook__
        results = [tasks[i]() for i in indices]
        data = pickle.dumps(results, protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(fd, "wb") as pipe:
            pipe.write(data)
        status = 0
    except BaseException:  # any failure: the parent re-runs the tasks and raises
        status = 1
    finally:
        os._exit(status)


def _collect(pid: int, fd: int) -> list[Any] | None:
    """The results of one child, or None when it failed; the child is reaped either way
    (and killed first if this process is interrupted while waiting)."""
    try:
        with os.fdopen(fd, "rb") as pipe:
            data = pipe.read()
    except BaseException:
        _kill(pid)
        raise
    _, status = os.waitpid(pid, 0)
    if not (os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0):
        return None
    try:
        results = pickle.loads(data)
    except Exception:  # a truncated answer: re-run in the parent
        return None
    return results if isinstance(results, list) else None


def _kill(pid: int) -> None:
    """Stop and reap a child that is no longer wanted."""
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except (ProcessLookupError, ChildProcessError):
        pass


def run_tasks(
    tasks: Sequence[Callable[[], T]],
    *,
    costs: Sequence[float] | None = None,
    jobs: int = 1,
    done: Callable[[int], None] | None = None,
) -> list[T]:
    """Run ``tasks`` and return their results in order, on up to ``jobs`` processes.

    Parameters
    ----------
    tasks
        Callables without arguments whose results can be pickled.
    costs
        Relative cost of each task (for splitting the work evenly); equal when omitted.
    jobs
        Processes to use including this one (see :func:`check_jobs`); with 1, with a
        single task or where ``os.fork`` does not exist the tasks run here in order.
    done
        Called with a task's index when its result is in (in this process).

    Returns
    -------
    list
        ``[task() for task in tasks]``.
    """
    notify = done or (lambda i: None)
    weights = list(costs) if costs is not None else [1.0] * len(tasks)
    if len(weights) != len(tasks):
        raise ValueError(f"{len(weights)} costs for {len(tasks)} tasks")
    groups = _bins(weights, min(jobs, len(tasks))) if tasks else []
    results: list[Any] = [None] * len(tasks)
    if len(groups) <= 1 or not hasattr(os, "fork"):
        for i, task in enumerate(tasks):
            results[i] = task()
            notify(i)
        return results
    mine, others = groups[0], groups[1:]
    children: list[tuple[int, int, list[int]]] = []
    try:
        for indices in others:
            read_fd, write_fd = os.pipe()
            pid = os.fork()
            if pid == 0:  # pragma: no cover - runs in the child, which leaves via _exit
                os.close(read_fd)
                _child(tasks, indices, write_fd)
            os.close(write_fd)
            children.append((pid, read_fd, indices))
        for i in mine:
            results[i] = tasks[i]()
            notify(i)
        while children:
            pid, read_fd, indices = children.pop(0)
            got = _collect(pid, read_fd)
            for j, i in enumerate(indices):
                results[i] = got[j] if got is not None and j < len(got) else tasks[i]()
                notify(i)
    finally:
        for pid, read_fd, _ in children:  # interrupted or failed: stop the rest
            os.close(read_fd)
            _kill(pid)
    return results
