"""The executor's task iterators: a task that waits for results in flight (``NOT_YET``) is
sent once they are in, on one process and on a pool, with indices over the real tasks."""

from __future__ import annotations

import operator

import pytest

from vcnav_perception._shared.executor import NOT_YET, run_tasks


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
