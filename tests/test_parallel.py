"""The forked task runner behind the report's parallel drawing (rwsteer._parallel)."""

from __future__ import annotations

import os
import signal
import time
from typing import Any

import pytest

from rwsteer._parallel import _bins, check_jobs, run_tasks
from rwsteer.errors import ParameterError


def _no_children_left() -> bool:
    try:
        os.waitpid(-1, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def _where(i: int) -> tuple[int, int]:
    return i, os.getpid()


@pytest.mark.parametrize("jobs", [1, 2, 3, 8])
def test_results_come_back_in_order_from_several_processes(jobs: int) -> None:
    tasks = [lambda i=i: _where(i) for i in range(7)]
    seen: list[int] = []
    out = run_tasks(tasks, costs=[7, 1, 3, 3, 2, 5, 1], jobs=jobs, done=seen.append)
    assert [i for i, _ in out] == list(range(7))
    assert sorted(seen) == list(range(7))  # each reported once
    pids = {pid for _, pid in out}
    # as many processes as asked (at most one per task), this one among them
    assert len(pids) == min(jobs, 7) and os.getpid() in pids
    assert _no_children_left()


def test_bins_balance_the_costs_and_keep_every_task_once() -> None:
    groups = _bins([5.0, 1.0, 1.0, 1.0, 1.0, 1.0], 2)
    assert sorted(i for g in groups for i in g) == list(range(6))
    loads = sorted(sum([5.0, 1.0, 1.0, 1.0, 1.0, 1.0][i] for i in g) for g in groups)
    assert loads == [5.0, 5.0]
    assert _bins([1.0, 2.0], 5) == [[1], [0]]  # no empty group


def test_a_child_that_fails_is_replaced_by_the_parent() -> None:
    parent = os.getpid()

    def dies_in_child() -> str:
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return "drawn here"

    def raises_in_child() -> str:
        if os.getpid() != parent:
            raise RuntimeError("child only")
        return "also here"

    def fine() -> int:
        return os.getpid()

    out = run_tasks([fine, dies_in_child, raises_in_child], jobs=3)
    assert out[1:] == ["drawn here", "also here"]
    assert _no_children_left()


def test_an_error_everywhere_is_raised_in_the_parent_and_no_child_is_left() -> None:
    def broken() -> None:
        raise ValueError("bad figure")

    with pytest.raises(ValueError, match="bad figure"):
        run_tasks([broken, broken, broken], jobs=3)
    assert _no_children_left()


def test_an_interrupt_in_the_parent_stops_and_reaps_the_children() -> None:
    parent = os.getpid()

    def slow() -> None:
        time.sleep(30)  # only children sleep; they must be killed, not waited for

    def interrupted() -> None:
        if os.getpid() == parent:
            raise KeyboardInterrupt

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_tasks([interrupted, slow, slow], costs=[10.0, 1.0, 1.0], jobs=3)
    assert time.perf_counter() - t0 < 10.0
    assert _no_children_left()


def test_unpicklable_results_are_computed_here() -> None:
    out: list[Any] = run_tasks([lambda: 1, lambda: lambda: 2], jobs=2)
    assert out[0] == 1 and out[1]() == 2


@pytest.mark.parametrize("jobs", [0, -3, 65, 2.0, True, None.__class__])
def test_check_jobs_refuses_what_is_not_a_process_count(jobs: Any) -> None:
    with pytest.raises(ParameterError, match=r"^jobs = .* is not allowed; allowed: an integer"):
        check_jobs(jobs)


def test_check_jobs_defaults_to_the_available_cpus() -> None:
    assert check_jobs(None) == len(os.sched_getaffinity(0))
    assert check_jobs(5) == 5
