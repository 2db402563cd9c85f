"""Running planners side by side on scenarios and writing the comparison report.

For every scenario and planner: ``OUT/<scenario>/<planner>/`` gets ``summary.json`` and
``trajectory.csv`` (and the per-run plots unless disabled); for every scenario the overlay
figures ``OUT/<scenario>_top_view.png`` and ``OUT/<scenario>_clearance.png``; over all runs
``OUT/comparison.md`` and ``OUT/comparison.csv``. Tables are rewritten after every run, so an
interrupted comparison keeps what it finished; ``OUT/runs.jsonl`` records every finished run
by the key of its inputs, so ``resume`` flies only the rest
(:class:`~vcnav_perception.batch.resume.Ledger`). A scenario's overlay figures are a task of
their own, sent as soon as that scenario's last flight is in: on several workers to the
executor (:data:`~vcnav_perception._shared.executor.NOT_YET` holds them back until then); in a
serial run to a process of their own beside the flights
(:class:`~vcnav_perception._shared.executor.SideProcess`, when the machine has a second core),
so the next scenario flies while they are drawn.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._shared.errors import InputError
from .._shared.files import OutputFolder, atomic_write_text, check_name
from .._shared.progress import ProgressMode
from ..output.outputs import read_trajectory, write_csv, write_run
from ..output.report import TABLE_COLUMNS, format_table, table_rows
from ..planners.base import Planner
from ..scenario import Scenario
from ..simulation import SimulationResult, simulate
from .executor import NOT_YET, SideProcess, Threads, run_tasks, spare_core
from .resume import Ledger, folder_lock, run_key, scenario_fingerprint

__all__ = ["check_unique_names", "comparison_key", "run_comparison", "run_one", "write_tables"]


def check_unique_names(scenarios: Sequence[Scenario], *, field: str = "scenarios") -> None:
    """Refuse two scenarios of one name (their outputs ``OUT/<name>/...`` would overwrite
    each other, and the table could not tell them apart) and names that are not safe folder
    names (:func:`~vcnav_perception._shared.files.check_name`; scenarios built in Python skip the
    check a file gets)."""
    first: dict[str, Scenario] = {}
    for scenario in scenarios:
        check_name(scenario.name, field=field, file=scenario.source)
        other = first.setdefault(scenario.name, scenario)
        if other is not scenario:
            raise InputError(
                f"two scenarios are named {scenario.name!r} ({other.source or 'in memory'} and "
                f"{scenario.source or 'in memory'}); give them different names",
                field=field,
            )


def write_tables(
    summaries: Sequence[dict[str, Any]], out_dir: Path, title: str = "Comparison"
) -> None:
    """``comparison.md`` and ``comparison.csv`` of the summaries so far."""
    atomic_write_text(
        out_dir / "comparison.md", f"# {title}\n\n" + format_table(summaries, "markdown")
    )
    write_csv(out_dir / "comparison.csv", [k for _, k, _ in TABLE_COLUMNS], table_rows(summaries))


@dataclass(frozen=True)
class _Run:
    """One flight of a comparison, as a worker gets it."""

    scenario: Scenario
    planner: str | Planner
    perception: str | None
    out: Path
    plots: bool
    progress: ProgressMode = False  # a step bar or lines (one process only)


def _fly(run: _Run) -> tuple[dict[str, Any], dict[str, Any], list[dict[str, Any]], list[Path]]:
    """Fly one run and write its files (in a worker): summary, trajectory, events, files."""
    result = simulate(run.scenario, run.planner, run.perception, progress=run.progress)
    files = write_run(result, run.out, plots=run.plots)
    return result.summary, result.trajectory, result.events, list(files.values())


def _plot(job: tuple[list[SimulationResult], Path, str]) -> list[Path]:
    """One scenario's comparison figures (in a worker, beside the flights)."""
    # deferred: matplotlib: loaded only when a figure is drawn
    from ..output.plots import plot_comparison  # here: a run without figures imports no matplotlib

    results, out, name = job
    return list(plot_comparison(results, out, name).values())


def comparison_key(
    scenario: Scenario, planner: str | Planner, perception: str | None, plots: bool
) -> str:
    """The :func:`~vcnav_perception.batch.resume.run_key` of one run of a comparison."""
    name = planner if isinstance(planner, str) else planner.name
    return run_key(
        {"scenario": scenario_fingerprint(scenario), "planner": name, "perception": perception,
         "plots": plots}
    )  # fmt: skip


def run_comparison(
    scenarios: Sequence[Scenario],
    planners: Sequence[str | Planner],
    out_dir: str | Path | OutputFolder,
    *,
    perception: str | None = None,
    run_plots: bool = True,
    figures: bool = True,
    progress: ProgressMode = False,
    title: str = "Comparison",
    on_result: Callable[[SimulationResult], None] | None = None,
    workers: int = 1,
    backend: str = "pool",
    address: str | None = None,
    threads: Threads | None = None,
    resume: bool = False,
) -> list[dict[str, Any]]:
    """Fly every planner on every scenario; write the report; return the summaries.

    ``planners`` are registered names or planner objects (a planner object is reset before
    each run and reused); its ``name`` names its output folder. Runs go to
    :func:`~vcnav_perception.batch.executor.run_tasks` (``workers``, ``backend``, ``address``,
    ``threads``; planner objects must then be picklable). ``OUT/runs.jsonl`` records each
    finished run (:class:`~vcnav_perception.batch.resume.Ledger`): with ``resume`` a run whose
    inputs
    match a recorded one is not flown again; without, what an earlier run into ``OUT`` wrote
    is deleted first. ``run_plots``: each run's own figures; ``figures``: each scenario's
    comparison figures (with neither, matplotlib is never imported), drawn as soon as its
    flights are in: a task on the executor with several workers, else in a
    :class:`~vcnav_perception._shared.executor.SideProcess` while the next flights fly (on one
    core, in this process).
    """
    check_unique_names(scenarios)
    folder = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir, field="out")
    out = folder.root
    runs = [
        _Run(
            scenario,
            planner,
            perception,
            folder.path(f"{scenario.name}/{check_name(_name(planner), field='planners')}"),
            run_plots,
            progress=progress if workers == 1 and backend == "pool" else None,
        )
        for scenario in scenarios
        for planner in planners
    ]
    with folder_lock(out):
        ledger = Ledger(folder, resume=resume)  # a fresh run clears the old files first
        try:
            for run in runs:  # made and checked (real folders, no link on the way) before
                folder.folder(run.out.relative_to(out))  # any worker writes in them
            return _run_all(
                runs, ledger, out, title, progress, on_result, workers, backend, address, threads,
                figures,
            )  # fmt: skip
        finally:
            ledger.close()


def _name(planner: str | Planner) -> str:
    return planner if isinstance(planner, str) else planner.name


def _draw_beside(workers: int, backend: str) -> bool:
    """Whether a scenario's figures go to a :class:`SideProcess` (a serial run on a machine
    with a core to spare, from a program a worker may import again: :func:`_main_is_guarded`),
    else to the executor with the flights."""
    return workers == 1 and backend == "pool" and spare_core() and _main_is_guarded()


def _main_is_guarded() -> bool:
    """Whether a worker process may import this program's ``__main__`` again without running
    it (a new process imports it, as Python's multiprocessing does): no file (an interactive
    session, a notebook), a package's ``__main__`` (``python -m vcnav_perception.cli``,
    ``python -m pytest``: multiprocessing skips those) or an installed console script
    (``vcnav``: guarded by its generator). A script of one's own may lack the
    ``if __name__ == "__main__":`` guard, so its serial comparisons draw in its own process,
    as they did before the side process."""
    import sysconfig

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    name = getattr(getattr(main, "__spec__", None), "name", None) or ""
    if path is None or name == "__main__" or name.endswith(".__main__"):
        return True
    return not name and Path(path).resolve().parent == Path(sysconfig.get_path("scripts")).resolve()


def _task(task: tuple[str, Any]) -> Any:
    """A comparison's task in a worker: ``("fly", _Run)`` or ``("plot", job)``."""
    kind, what = task
    return _fly(what) if kind == "fly" else _plot(what)


def _run_all(
    runs: list[_Run],
    ledger: Ledger,
    out: Path,
    title: str,
    progress: ProgressMode,
    on_result: Callable[[SimulationResult], None] | None,
    workers: int,
    backend: str,
    address: str | None,
    threads: Threads | None,
    figures: bool = True,
) -> list[dict[str, Any]]:
    keys = [comparison_key(r.scenario, r.planner, r.perception, r.plots) for r in runs]
    summaries: list[dict[str, Any] | None] = [None] * len(runs)
    results: list[SimulationResult | None] = [None] * len(runs)
    todo = []
    for i, key in enumerate(keys):
        line = ledger.finished(key)
        if line is None:
            todo.append(i)
        else:
            summaries[i] = line["summary"]
    # each scenario's figures are a task of their own, sent as soon as its last flight is in
    # (on several workers they are drawn while other scenarios fly)
    names = list(dict.fromkeys(r.scenario.name for r in runs)) if figures else []
    runs_of = {n: [i for i, r in enumerate(runs) if r.scenario.name == n] for n in names}
    fresh: set[str] = set()
    sent: list[tuple[str, Any]] = []  # the tasks in the order run_tasks indexes them
    plots_shown: dict[int, tuple[str, list[str]]] = {}  # task index: scenario, run keys
    flight_of: dict[int, int] = {}  # task index: index in runs
    beside = _draw_beside(workers, backend)
    drawer = SideProcess(_plot, threads)  # a process of its own once sent a task

    def figure_job(name: str) -> tuple[tuple[list[SimulationResult], Path, str], list[str]] | None:
        """The figure task of scenario ``name`` and the keys of the runs it shows (``None``:
        the figures there already show exactly these runs)."""
        mine = runs_of[name]
        pngs = [out / f"{name}_top_view.png", out / f"{name}_clearance.png"]
        drawn = sorted(keys[i] for i in mine)
        if (
            name not in fresh
            and all(f.is_file() for f in pngs)
            and ledger.figures.get(name) == drawn  # they show exactly these runs
        ):
            return None
        overlay = [results[i] or _read_back(runs[i], summaries[i]) for i in mine]
        return ([r for r in overlay if r is not None], out, name), drawn

    def figures_in(name: str, drawn: list[str], files: Any, error: str | None) -> None:
        if error is not None:
            raise RuntimeError(f"{name}: comparison figures: {error}")
        ledger.own(files)
        ledger.drew(name, drawn)

    def tasks() -> Iterator[Any]:
        waiting = list(names)
        queue = iter(todo)
        while True:
            ready = [n for n in waiting if all(summaries[i] is not None for i in runs_of[n])]
            for name in ready:
                waiting.remove(name)
                made = figure_job(name)
                if made is None:
                    continue
                job, drawn = made
                if beside:  # drawn while the next flights fly
                    drawer.send((name, drawn), job)
                    continue
                plots_shown[len(sent)] = (name, drawn)
                sent.append(("plot", job))
                yield sent[-1]
            i = next(queue, None)
            if i is not None:
                flight_of[len(sent)] = i
                sent.append(("fly", runs[i]))
                yield sent[-1]
            elif waiting:
                yield NOT_YET  # figures whose flights are still in the air
            else:
                return

    started = time.perf_counter()
    flown = 0
    execution = run_tasks(_task, tasks(), workers=workers, backend=backend, address=address,
                          threads=threads)  # fmt: skip
    with drawer:
        for j, value, error in execution:
            if sent[j][0] == "plot":
                figures_in(*plots_shown[j], value, error)
                continue
            i = flight_of[j]
            run = runs[i]
            if error is not None:
                raise RuntimeError(f"{run.scenario.name} [{_name(run.planner)}]: {error}")
            summary, trajectory, events, files = value
            result = SimulationResult(summary, trajectory, run.scenario, events)
            summaries[i], results[i] = summary, result
            ledger.record(keys[i], files, summary=summary)
            fresh.add(run.scenario.name)
            flown += 1
            if progress:
                print(
                    f"[{flown}/{len(todo)}] {summary['scenario']} {summary['planner']}: "
                    f"{summary['outcome']} ({time.perf_counter() - started:.1f} s)",
                    file=sys.stderr,
                    flush=True,
                )
            done = [s for s in summaries if s is not None]
            write_tables(done, out, title)
            ledger.own([out / "comparison.md", out / "comparison.csv"])
            if on_result is not None:
                on_result(result)
            for (name, drawn), pngs, failed in drawer.finished():  # drawn meanwhile
                figures_in(name, drawn, pngs, failed)
        for (name, drawn), pngs, failed in drawer.drain():  # the last scenario's
            figures_in(name, drawn, pngs, failed)
    done = [s for s in summaries if s is not None]
    write_tables(done, out, title)
    ledger.own([out / "comparison.md", out / "comparison.csv"])
    return done


def run_one(
    scenario: Scenario,
    planner: str | None,
    perception: str | None,
    out_dir: str | Path | OutputFolder,
    *,
    plots: bool = True,
    progress: ProgressMode = False,
    resume: bool = False,
) -> dict[str, Any]:
    """One flight into ``out_dir`` with the same ledger as :func:`run_comparison` (a pipeline's
    ``simulate`` job); returns its summary."""
    folder = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir, field="out")
    out = folder.root
    name = planner or scenario.planner.name
    key = comparison_key(scenario, name, perception, plots)
    with folder_lock(out):
        ledger = Ledger(folder, resume=resume)
        try:
            line = ledger.finished(key)
            if line is not None:
                return dict(line["summary"])
            result = simulate(scenario, name, perception, progress=progress)
            files = write_run(result, out, plots=plots)
            ledger.record(key, files.values(), summary=result.summary)
            return result.summary
        finally:
            ledger.close()


def _read_back(run: _Run, summary: dict[str, Any] | None) -> SimulationResult | None:
    """A resumed run's result from its files (for the overlay figures)."""
    path = run.out / "trajectory.csv"
    if summary is None or not path.is_file():
        return None
    trajectory = read_trajectory(path, obstacles=[o.name for o in run.scenario.obstacles])
    return SimulationResult(summary, trajectory, run.scenario, [])
