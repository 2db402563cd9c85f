"""The executor's task iterators: a task that waits for results in flight (``NOT_YET``) is
sent once they are in, on one process and on a pool, with indices over the real tasks; the side
process beside a serial run."""

from __future__ import annotations

import operator

import pytest

from vcnav_perception._shared.executor import NOT_YET, SideProcess, run_tasks, spare_core


def _waiting_tasks(results: dict[int, int]):
    """Two tasks, then (waiting until both are in) one made from their results."""
    yield (2, 3)
    yield (4, 5)
    while len(results) < 2:
        yield NOT_YET
    yield (results[0], results[1])


@pytest.mark.parametrize("workers", [1, 2])
def test_a_task_that_waits_is_sent_once_the_results_it_needs_are_in(workers):
    results: dict[int, int] = {}
    order = []
    tasks = _waiting_tasks(results)
    for index, value, error in run_tasks(_product, tasks, workers=workers):
        assert error is None
        results[index] = value
        order.append(index)
    assert results == {0: 6, 1: 20, 2: 120}
    assert order[-1] == 2 and sorted(order) == [0, 1, 2]


def test_a_task_iterator_that_waits_on_nothing_is_an_error():
    def tasks():
        yield (1, 1)
        while True:
            yield NOT_YET

    with pytest.raises(RuntimeError, match="NOT_YET"):
        list(run_tasks(_product, tasks(), workers=1))


def _product(pair: tuple[int, int]) -> int:
    return operator.mul(*pair)


def _pid_after(pair: tuple[float, int]) -> tuple[int, int]:
    """Sleep ``pair[0]`` s; the task's number and the process that ran it."""
    import os
    import time

    time.sleep(pair[0])
    return pair[1], os.getpid()


def _fails(message: str) -> None:
    raise ValueError(message)


def test_a_side_process_runs_tasks_elsewhere_and_returns_them_in_the_order_sent():
    import os

    with SideProcess(_pid_after) as side:
        assert side.pending == 0 and list(side.finished()) == []  # nothing sent, no process
        side.send("slow", (0.3, 0))
        side.send("fast", (0.0, 1))
        assert list(side.finished()) == []  # the first is not done yet: nothing jumps it
        out = list(side.drain())
    assert [key for key, _, _ in out] == ["slow", "fast"]
    assert [value[0] for _, value, _ in out] == [0, 1]
    pids = {value[1] for _, value, _ in out}
    assert len(pids) == 1 and os.getpid() not in pids  # one process, not this one
    assert all(error is None for _, _, error in out) and side.pending == 0


def test_a_side_tasks_exception_is_raised_where_its_result_is_taken():
    with pytest.raises(ValueError, match="no figure"), SideProcess(_fails) as side:
        side.send("x", "no figure")
        list(side.drain())


def test_spare_core_follows_the_affinity(monkeypatch):
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda _: {0}, raising=False)
    assert spare_core() is False
    monkeypatch.setattr(os, "sched_getaffinity", lambda _: {0, 1}, raising=False)
    assert spare_core() is True


def test_a_side_task_that_cannot_be_pickled_runs_here():
    import os

    with SideProcess(_pid_after) as side:
        side.send("local", (0.0, lambda: None))  # a lambda: no pickle, so no other process
        (key, value, error), *rest = list(side.drain())
    assert (key, error, rest) == ("local", None, [])
    assert value[1] == os.getpid()
