"""The task executor, kept at this name for the batch runs and their callers: it lives in
:mod:`vcnav_perception._shared.executor` so that the lower floors (``vcnav sequence``,
``vcnav accuracy``) run their frames on the same pool."""

from .._shared.executor import (
    BACKENDS,
    CLUSTER_TIMEOUT_S,
    NOT_YET,
    WATCH_INTERVAL_S,
    SideProcess,
    Threads,
    apply_threads,
    check_cluster_address,
    die_with_run,
    limited_threads,
    run_tasks,
    spare_core,
    thread_limits,
)

__all__ = [
    "BACKENDS",
    "CLUSTER_TIMEOUT_S",
    "NOT_YET",
    "WATCH_INTERVAL_S",
    "SideProcess",
    "Threads",
    "apply_threads",
    "check_cluster_address",
    "die_with_run",
    "limited_threads",
    "run_tasks",
    "spare_core",
    "thread_limits",
]
