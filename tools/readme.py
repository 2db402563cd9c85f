"""The results shown in README.md and the docs pages, generated: every table comes from a command.

A generated block looks like::

    <!-- generated: demo (python tools/readme.py --update demo) -->
    ...the block's text...
    <!-- end: demo -->

and lives in one file, its *home* (``Block.home`` in :data:`BLOCKS`: ``README.md`` or a page
under ``docs/``), where it is shown; a docs page may show a block of another home with
``<!-- block: NAME -->`` (``tools/docs_hooks.py`` expands it at build time).

Each block has a maker that runs the command behind it (``vcnav demo``, ``vcnav run
paper_figures``, ``vcnav bench step``, ``vcnav bench sequence``, ``vcnav run
perception_benchmark``, ``vcnav sequence``, ``vcnav accuracy``, or the measurements of
:mod:`~vcnav_perception.evaluation.agreement` and :mod:`~vcnav_perception.bench.meshes`) and formats
its results; blocks made from the
third-party frames in ``../shared/data`` need that folder. ``--update`` rewrites blocks in
place, in their home files; ``--check`` regenerates them and reports drift: every cell that
is not a timing must match, text and counts exactly, decimals to within one unit of their
last printed digit (what rounding moves when another CPU or BLAS changes a last bit).
Timings (columns or lines that say ``ms`` or ``measured``) are not compared: they depend on
the machine, which each timing block names with the date. ``tests/project/test_readme.py`` checks
the cheap blocks.

    python tools/readme.py --check demo
    python tools/readme.py --update demo paper
    python tools/readme.py --where          # every block, its home, the files it is in

Moving a block to another file: cut it, markers included, from where it is, paste it where it
is to be shown, and set ``home=`` in its ``Block(...)`` entry below (a block without one is
at home in README.md); ``--where`` and ``tests/project/test_readme.py`` then say whether every block
is in its home and nowhere else. ``python tools/readme.py --move NAME FILE`` does the cut and
the paste: it puts the block in place of a ``<!-- block: NAME -->`` line of ``FILE`` (else at
the end of ``FILE``) and prints the ``home=`` to set.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vcnav_perception.bench.sequence import SequenceBenchRow

__all__ = [
    "ACCURACY_ROWS",
    "BLOCKS",
    "ROOT",
    "Block",
    "accuracy_tables",
    "check",
    "locate",
    "machine_line",
    "move",
    "read_blocks",
    "sequence_speed_text",
    "shown",
    "update",
]

#: The repository's root: homes are relative to it.
ROOT = Path(__file__).resolve().parent.parent
#: The files that may hold generated blocks (relative to :data:`ROOT`).
BLOCK_FILES = ("README.md", "docs/**/*.md")

_BLOCK = re.compile(
    r"(?P<head><!-- generated: (?P<name>[a-z0-9-]+)[^\n]*-->\n)(?P<body>.*?)"
    r"(?P<tail><!-- end: (?P=name) -->)",
    re.S,
)
#: Table columns and text lines that hold timings, which are not compared for drift.
_TIMING = re.compile(r"\bms\b|\[ms\]|\bmeasured\b|\bwall\b|\bruns in\b", re.I)


@dataclass(frozen=True)
class Block:
    """One generated block: its name, the command it shows the results of, and its maker
    (a function of a scratch folder returning the block's Markdown)."""

    name: str
    command: str
    #: ``make(work, workers)``: ``workers`` processes may fly a pipeline's runs in parallel
    #: (the runs and so the block are the same whatever the count).
    make: Callable[[Path, int], str]
    #: False for blocks of timings only, which ``--check`` cannot compare.
    compared: bool = True
    #: The file the block is shown in, relative to the repository's root.
    home: str = "README.md"


def machine_line() -> str:
    """``Measured on <OS> <arch>, <N> cores, Python <x.y>, <date>.`` for timing blocks."""
    return (
        f"Measured on {platform.system()} {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, {datetime.date.today().isoformat()}."
    )


def _quiet_vcnav(argv: Sequence[str]) -> None:
    """``vcnav ARGV`` in this process, its stdout swallowed; a failure stops the block
    (``SystemExit`` naming the command and its exit code)."""
    import contextlib
    import io

    from vcnav_perception.cli.commands import main

    with contextlib.redirect_stdout(io.StringIO()):
        code = main(list(argv))
    if code != 0:
        raise SystemExit(f"vcnav {' '.join(argv)} failed (exit {code})")


# ----------------------------------------------------------------------------- makers
def _demo(work: Path, workers: int = 1) -> str:
    import contextlib
    import io
    import time

    from vcnav_perception.batch.demo import run_demo
    from vcnav_perception.output.report import format_table

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        summaries = run_demo(work / "demo", progress=False)
    seconds = time.perf_counter() - t0
    return (
        format_table(summaries, "markdown")
        + f"\n`vcnav demo` runs in {seconds:.0f} s here. {machine_line()}\n"
    )


def _paper(work: Path, workers: int = 1) -> str:
    import contextlib
    import io

    from vcnav_perception._shared.resources import resolve
    from vcnav_perception.batch.pipelines import run_pipeline

    with contextlib.redirect_stdout(io.StringIO()):
        jobs = run_pipeline(
            resolve("pipeline", "paper_figures"), out=work / "paper", workers=workers
        )
    return paper_table(jobs)


_LETTERS = {"reached": "R", "collided": "C", "trapped": "T", "timeout": "X"}


def _outcome_cell(run: dict[str, Any] | None) -> str:
    """A run's outcome letter and minimum clearance (``R 0.119``, ``C −0.058``), ``-`` for
    no run."""
    if run is None:
        return "-"
    c = run["min_clearance_m"]
    value = "-" if c is None else f"{c:.3f}".replace("-", "−")
    return f"{_LETTERS[run['outcome']]} {value}"


def paper_table(jobs: Sequence[tuple[str, list[dict[str, Any]]]]) -> str:
    """The outcome grid of the paper-figures pipeline (``R``/``C``/``T``/``X`` and minimum
    clearance per scenario and planner, one column group per job), then the times to goal
    where both vision-cone planners reached it."""
    planners: list[str] = []
    scenarios: list[str] = []
    cells: dict[tuple[str, str, str], dict[str, Any]] = {}
    for job, summaries in jobs:
        for s in summaries:
            planners += [] if s["planner"] in planners else [s["planner"]]
            scenarios += [] if s["scenario"] in scenarios else [s["scenario"]]
            cells[(job, s["scenario"], s["planner"])] = s
    head = [f"{p}, {job}" for job, _ in jobs for p in planners]
    lines = [
        "| scenario | " + " | ".join(head) + " |",
        "|---|" + "---|" * len(head),
    ]
    for sc in scenarios:
        row = [_outcome_cell(cells.get((job, sc, p))) for job, _ in jobs for p in planners]
        lines.append(f"| {sc} | " + " | ".join(row) + " |")
    lines += [
        "",
        "Time to goal where both vision-cone planners reached it (s, original / modified):",
        "",
    ]
    for job, _ in jobs:
        pairs = []
        for sc in scenarios:
            a, b = cells.get((job, sc, "vcone")), cells.get((job, sc, "vcone-modified"))
            if a and b and a["time_to_goal_s"] is not None and b["time_to_goal_s"] is not None:
                pairs.append(f"{sc} {a['time_to_goal_s']:.1f} / {b['time_to_goal_s']:.1f}")
        lines.append(f"- {job}: " + (", ".join(pairs) if pairs else "none") + ".")
    lines += ["", "Counted from the runs above (for the claims below):", ""]
    for job, _ in jobs:
        lines.append(f"- {job}: " + _paper_facts(job, cells, scenarios, planners))
    return "\n".join(lines) + "\n"


def _paper_facts(
    job: str,
    cells: dict[tuple[str, str, str], dict[str, Any]],
    scenarios: Sequence[str],
    planners: Sequence[str],
) -> str:
    """One job's outcomes by planner (the scenarios each collided or was trapped in) and the
    modified switching rule against the original where both reached the goal."""
    parts = []
    for p in planners:
        runs = [cells[(job, sc, p)] for sc in scenarios if (job, sc, p) in cells]
        bad = {
            o: [r["scenario"] for r in runs if r["outcome"] == o]
            for o in ("collided", "trapped", "timeout")
        }
        text = "; ".join(f"{o} in {', '.join(names)}" for o, names in bad.items() if names)
        parts.append(f"`{p}` {text or 'reached every goal without collision'}")
    both = [
        (cells[(job, sc, "vcone")], cells[(job, sc, "vcone-modified")])
        for sc in scenarios
        if (job, sc, "vcone") in cells and (job, sc, "vcone-modified") in cells
    ]
    both = [(a, b) for a, b in both if a["outcome"] == "reached" and b["outcome"] == "reached"]
    if both:
        gain = [a["time_to_goal_s"] - b["time_to_goal_s"] for a, b in both]
        sooner = sum(g > 0 for g in gain)
        ratio = [b["mode_switches"] / a["mode_switches"] for a, b in both if a["mode_switches"] > 0]
        switches = f", with {min(ratio):.1f}–{max(ratio):.1f}× the mode switches" if ratio else ""
        parts.append(
            f"where both vision-cone planners reached the goal without collision "
            f"({len(both)} scenario{'s' * (len(both) != 1)}) the modified rule was sooner "
            f"in {sooner}, by "
            f"{min(gain):.1f} to {max(gain):.1f} s{switches}"
        )
    return "; ".join(parts) + "."


def _crossing(work: Path, workers: int = 1) -> str:
    import contextlib
    import io

    from vcnav_perception._shared.resources import resolve
    from vcnav_perception.batch.pipelines import run_pipeline

    with contextlib.redirect_stdout(io.StringIO()):
        jobs = run_pipeline(resolve("pipeline", "crossing"), out=work / "crossing", workers=workers)
    return crossing_table(jobs)


#: Name prefix of the generated crossing family (``data/scenarios/crossing/make_crossing.py``).
CROSSING_PREFIX = "crossing-"


def _share(runs: Sequence[dict[str, Any]]) -> str:
    ok = sum(bool(r["reached"] and not r["collided"]) for r in runs)
    return f"{ok}/{len(runs)}"


def _clearances(runs: Sequence[dict[str, Any]]) -> str:
    values = [r["min_clearance_m"] for r in runs if r["min_clearance_m"] is not None]
    if not values:
        return "-"
    import statistics

    worst, middle = min(values), statistics.median(values)
    return f"{worst:.3f} / {middle:.3f}".replace("-", "−")


def _times(runs: Sequence[dict[str, Any]]) -> str:
    import statistics

    values = [r["time_to_goal_s"] for r in runs if r["time_to_goal_s"] is not None]
    return f"{statistics.median(values):.1f}" if values else "-"


def _versus(runs: Sequence[dict[str, Any]], base: dict[str, dict[str, Any]]) -> str:
    """Median and largest relative time to goal against ``base`` (by scenario), where both
    reached the goal."""
    import statistics

    ratios = [
        r["time_to_goal_s"] / base[r["scenario"]]["time_to_goal_s"] - 1.0
        for r in runs
        if r["time_to_goal_s"] is not None
        and r["scenario"] in base
        and base[r["scenario"]]["time_to_goal_s"] is not None
    ]
    if not ratios:
        return "-"
    return f"{100 * statistics.median(ratios):+.1f} % / {100 * max(ratios):+.1f} % ({len(ratios)})"


def crossing_table(jobs: Sequence[tuple[str, list[dict[str, Any]]]]) -> str:
    """The crossing pipeline's two tables. First, per planner, perception and prediction, on
    the crossing family and on the built-in scenarios: reached without collision out of N,
    the minimum clearance (worst and median over the runs), the median time to goal, and the
    time to goal against ``prediction: none`` of the same planner (median and largest
    change over the scenarios where both reached the goal, their count in brackets) and, for
    a prediction other than ``oracle``, against ``prediction: oracle`` likewise. Then
    each built-in scenario's outcome and minimum clearance per planner and prediction;
    built-in scenarios that break an assumption of the paper
    (:meth:`Scenario.assumption_violations`) are marked."""
    from vcnav_perception._shared.resources import builtin_names, resolve
    from vcnav_perception.scenario import load_scenario

    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    builtins: list[str] = []
    for _, summaries in jobs:
        for s in summaries:
            key = (s["planner"], s["perception"], s.get("prediction", "none"))
            groups.setdefault(key, []).append(s)
            if not s["scenario"].startswith(CROSSING_PREFIX) and s["scenario"] not in builtins:
                builtins.append(s["scenario"])
    shipped = (load_scenario(resolve("scenario", n)) for n in builtin_names("scenario"))
    violations = {sc.name: sc.assumption_violations() for sc in shipped}
    broken = {name: violations.get(name, []) for name in builtins}
    head = [
        "planner", "perception", "prediction",
        "crossing: reached w/o collision", "crossing: min clearance worst / median [m]",
        "crossing: time to goal median [s]", "crossing: time vs none median / max (n)",
        "crossing: time vs oracle median / max (n)",
        "built-in: reached w/o collision", "built-in: min clearance worst / median [m]",
        "built-in: time vs none median / max (n)",
    ]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (planner, perception, prediction), runs in groups.items():
        family = [r for r in runs if r["scenario"].startswith(CROSSING_PREFIX)]
        others = [r for r in runs if not r["scenario"].startswith(CROSSING_PREFIX)]
        base, oracle = {}, {}
        if prediction != "none":
            base = {r["scenario"]: r for r in groups.get((planner, perception, "none"), [])}
        if prediction not in ("none", "oracle"):
            oracle = {r["scenario"]: r for r in groups.get((planner, perception, "oracle"), [])}
        row = [
            planner, perception, prediction,
            _share(family), _clearances(family), _times(family), _versus(family, base),
            _versus(family, oracle),
            _share(others), _clearances(others), _versus(others, base),
        ]  # fmt: skip
        lines.append("| " + " | ".join(row) + " |")
    lines += [
        "",
        "Built-in scenarios (outcome and minimum clearance in metres; "
        "columns: planner, prediction):",
        "",
    ]
    keys = list(groups)
    lines += [
        "| scenario | " + " | ".join(f"{p}, {pr}" for p, _, pr in keys) + " |",
        "|---|" + "---|" * len(keys),
    ]
    for name in builtins:
        row = [
            _outcome_cell(next((r for r in groups[key] if r["scenario"] == name), None))
            for key in keys
        ]
        lines.append(f"| {name}{' †' if broken[name] else ''} | " + " | ".join(row) + " |")
    notes = [f"{n}: {'; '.join(v)}" for n, v in broken.items() if v]
    if notes:
        lines += ["", "† breaks an assumption of the paper: " + " — ".join(notes) + "."]
    never = sorted(
        {r["scenario"] for runs in groups.values() for r in runs}
        - {
            r["scenario"]
            for runs in groups.values()
            for r in runs
            if r["reached"] and not r["collided"]
        }
    )
    lines += ["", "Reached without collision by no planner: " + (", ".join(never) or "none") + "."]
    return "\n".join(lines) + "\n"


def _bench(work: Path, workers: int = 1) -> str:
    from vcnav_perception.bench.step import format_bench, run_step_bench

    rows = run_step_bench(20, 0)
    return format_bench(rows) + f"\n{machine_line()}\n"


#: The README's Monte Carlo run: ``vcnav montecarlo`` with these arguments.
MONTECARLO_ARGS = (
    "--episodes 200 --planners vcone,vcone-modified,wsg,yab --perception rays --workers 2 --seed 0"
)


def _montecarlo(work: Path, workers: int = 1) -> str:
    import time

    from vcnav_perception.batch.montecarlo import run_montecarlo
    from vcnav_perception.batch.montecarlo_report import (
        format_paired,
        format_results,
        group_stats,
        paired_best,
    )
    from vcnav_perception.registry import PAPER_PLANNERS

    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    lines = run_montecarlo(
        work / "montecarlo", episodes=200, planners=PAPER_PLANNERS, perceptions=("rays",),
        seed=0, workers=2,
    )  # fmt: skip
    seconds = time.perf_counter() - t0
    load1 = os.getloadavg()[0]
    stats = group_stats(lines)
    return (
        format_results(stats)
        + "\nPaired comparison on the same episodes (exact McNemar test):\n\n"
        + format_paired(paired_best(lines, stats))
        + f"\n`vcnav montecarlo {MONTECARLO_ARGS}` took {seconds / 60:.1f} min wall time "
        f"here (load average {load0:.1f} at the start, {load1:.1f} at the end, on 2 cores "
        f"shared with other jobs). {machine_line()}\n"
    )


#: The README's held-out check of the predictive cones: random crossers (and small crowds)
#: from a seed no setting was chosen on, each episode flown with and without prediction.
PREDICTION_MONTECARLO_ARGS = (
    "--episodes 100 --planners vcone,vcone-modified --perception depth "
    "--sweep prediction=none,tracked --crowd 0,3 --crossers 1,2 --speed 0.5,1 --seed 1 "
    "--workers 2"
)


def _montecarlo_prediction(work: Path, workers: int = 1) -> str:
    import shlex
    import time

    from vcnav_perception.batch.montecarlo import EPISODES
    from vcnav_perception.batch.montecarlo_report import format_results, group_stats
    from vcnav_perception.batch.resume import JsonLines
    from vcnav_perception.evaluation.stats import paired

    out = work / "montecarlo-prediction"
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    _quiet_vcnav(["montecarlo", *shlex.split(PREDICTION_MONTECARLO_ARGS), "--out", str(out), "-q"])
    seconds = time.perf_counter() - t0
    lines = list(JsonLines(out / EPISODES).read())
    reached: dict[tuple[str, str], dict[int, bool]] = {}
    for line in lines:
        if line.get("error") is None:
            key = (line["planner"], line["prediction"])
            reached.setdefault(key, {})[line["episode"]] = line["outcome"] == "reached"
    rows = [
        "| planner | A | B | episodes | both reach | only A | only B | neither | McNemar exact p |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for planner, prediction in reached:
        if prediction == "none" or (planner, "none") not in reached:
            continue
        a, b = reached[(planner, "none")], reached[(planner, prediction)]
        common = sorted(set(a) & set(b))
        pair = paired([a[e] for e in common], [b[e] for e in common])
        rows.append(
            f"| {planner} | none | {prediction} | {pair.n} | {pair.both} | {pair.only_a} | "
            f"{pair.only_b} | {pair.neither} | {pair.p_value:.3g} |"
        )
    return (
        format_results(group_stats(lines))
        + "\nPaired on the same episodes, `prediction: none` (A) against each prediction (B), "
        "success = reached the goal without collision:\n\n"
        + "\n".join(rows)
        + f"\n\n`vcnav montecarlo {PREDICTION_MONTECARLO_ARGS}` took {seconds / 60:.1f} min "
        f"wall time here (load average {load0:.1f} at the start). {machine_line()}\n"
    )


#: The README's held-out check in clutter (issue 20): random episodes as above, each over a
#: floor with one of the cluttered layouts (walls, pillars, furniture) drawn per episode,
#: seen through the d435 model, flown with tracked prediction; a seed no setting was
#: chosen on. The episode count is what the time here allowed: 20 was set before the run,
#: and cut to 12 while it ran, when 3 episodes had taken 11 min at load 9, before any
#: outcome was read. A run left in ``--work`` is continued (``--resume``: only
#: ``--episodes`` may differ), so more episodes can be added to it.
CLUTTER_MONTECARLO_ARGS = (
    "--episodes 40 --planners vcone,vcone-modified --perception depth "
    "--sweep prediction=tracked --crowd 0,3 --crossers 1,2 --speed 0.5,1 "
    "--clutter corridor,pillars,furnished --sensor d435 --seed 3 --workers 2"
)


def _montecarlo_clutter(work: Path, workers: int = 1) -> str:
    import shlex
    import time

    from vcnav_perception.batch.montecarlo import EPISODES
    from vcnav_perception.batch.montecarlo_report import format_results, group_stats
    from vcnav_perception.batch.resume import JsonLines

    out = work / "montecarlo-clutter"
    before = sum(1 for _ in JsonLines(out / EPISODES).read()) if (out / EPISODES).exists() else 0
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    _quiet_vcnav(["montecarlo", *shlex.split(CLUTTER_MONTECARLO_ARGS), "--out", str(out), "-q",
                  "--resume"])  # fmt: skip
    seconds = time.perf_counter() - t0
    lines = list(JsonLines(out / EPISODES).read())
    episodes = int(shlex.split(CLUTTER_MONTECARLO_ARGS)[1])
    lines = [x for x in lines if x["episode"] < episodes]
    earlier = (
        f" ({before} runs were already in the work folder from an earlier, interrupted "
        "invocation of the same command and were not flown again)"
        if before
        else ""
    )
    return (
        format_results(group_stats(lines))
        + f"\n`vcnav montecarlo {CLUTTER_MONTECARLO_ARGS}` took {seconds / 60:.1f} min wall "
        f"time here{earlier} (load average {load0:.1f} at the start, on 2 cores shared with "
        f"other jobs). {machine_line()}\n"
    )


#: The tracking scores in clutter (issue 20, item 4): the cluttered family through these
#: sensors, both vision-cone planners, ``prediction: tracked``.
TRACKING_CLUTTER_SENSORS = ("d435", "d435+dropout:0.02")


def _tracking_clutter(work: Path, workers: int = 1) -> str:
    import time

    from vcnav_perception._shared.resources import resolve_all
    from vcnav_perception.bench.tracking import CLUTTER_PLANNERS, clutter_rows, markdown_table

    paths = resolve_all("scenario", "clutter/*")
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    _, summary = clutter_rows(
        paths, CLUTTER_PLANNERS, TRACKING_CLUTTER_SENSORS, workers=workers,
        log_path=work / "tracking-clutter.jsonl", resume=True,
    )  # fmt: skip
    seconds = time.perf_counter() - t0
    flights = len(paths) * len(CLUTTER_PLANNERS) * len(TRACKING_CLUTTER_SENSORS)
    return (
        markdown_table(summary)
        + f"\nOne row per planner and sensor over the {len(paths)} scenarios of "
        "`data/scenarios/clutter/` (`prediction: tracked` on `depth`, each flight until its "
        "first collision). Errors are over the frames a *moving* obstacle was matched, in "
        "metres and m/s; `tracked in view` is the share of the frames with a mover in view "
        "(the frame measures part of it: hidden behind furniture is not in view) that had a "
        "confirmed moving track on it; `missed on entry` are the misses on the first two "
        "frames of each spell a mover is in view, on which no track can be confirmed yet "
        "(it needs three views), and `tracked after entry` the share without those frames; "
        "`false ids` counts tracks reported moving on no "
        "mover (static structure included). `python -m vcnav_perception.bench.tracking "
        f"clutter` prints the same with one row per flight. {flights} flights took "
        f"{seconds / 60:.1f} min wall time here (load average {load0:.1f} at the start; "
        f"flights found in the work folder are not flown again). {machine_line()}\n"
    )


#: The track memory swept over (``perception.tracking.persist_time``, s; 5 the default),
#: on the crossing family's rear crossers at ``v_obs`` (issue 20, item 6).
PERSIST_TIMES = (3.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0)
PERSIST_SCENARIOS = ("rear_left_v050", "rear_right_v050")


def _persist_flight(job: tuple[str, str, str, float | None]) -> dict[str, Any]:
    """One flight of the persist_time sweep: (scenario stem, planner, prediction, memory)."""
    from dataclasses import replace

    from vcnav_perception._shared.resources import builtin_dir
    from vcnav_perception.scenario import load_scenario
    from vcnav_perception.simulation import simulate

    stem, planner, prediction, persist = job
    sc = load_scenario(builtin_dir("data") / "scenarios" / "crossing" / f"{stem}.yaml")
    sc = sc.with_overrides(perception="depth", prediction=prediction)
    if persist is not None:
        tracking = sc.perception.tracking
        tracker = replace(tracking.tracker, persist_time=persist)
        perception = replace(sc.perception, tracking=replace(tracking, tracker=tracker))
        sc = replace(sc, perception=perception)
    summary = simulate(sc, planner).summary
    return {"job": job, "outcome": summary["outcome"], "time": summary["time_to_goal_s"],
            "clearance": summary["min_clearance_m"]}  # fmt: skip


def _persist_sweep(work: Path, workers: int = 1) -> str:
    import time
    from concurrent.futures import ProcessPoolExecutor

    planners = ("vcone", "vcone-modified")
    jobs: list[tuple[str, str, str, float | None]] = [
        (stem, planner, "oracle", None) for stem in PERSIST_SCENARIOS for planner in planners
    ]
    jobs += [(stem, planner, "tracked", p) for stem in PERSIST_SCENARIOS for planner in planners
             for p in PERSIST_TIMES]  # fmt: skip
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max(1, workers)) as pool:
        results = {r["job"]: r for r in pool.map(_persist_flight, jobs)}
    seconds = time.perf_counter() - t0
    head = "| scenario | planner | oracle | " + " | ".join(f"{p:g} s" for p in PERSIST_TIMES)
    rows = [head + " |", "|---|---|---|" + "---|" * len(PERSIST_TIMES)]

    def cell(r: dict[str, Any], oracle: float | None) -> str:
        if r["outcome"] != "reached":
            return r["outcome"]
        if oracle is None or r["job"][2] == "oracle":
            return f"{r['time']:.1f} s"
        return f"{r['time']:.1f} s ({100 * (r['time'] / oracle - 1):+.0f} %)"

    for stem in PERSIST_SCENARIOS:
        for planner in planners:
            o = results[(stem, planner, "oracle", None)]
            ref = o["time"] if o["outcome"] == "reached" else None
            cells = [cell(results[(stem, planner, "tracked", p)], ref) for p in PERSIST_TIMES]
            rows.append(f"| {stem} | {planner} | {cell(o, None)} | " + " | ".join(cells) + " |")
    return (
        "\n".join(rows)
        + "\n\nEach cell: the outcome, and for a reached goal the time to it (and against "
        "`oracle`). `prediction: tracked` on `depth`, `perception.tracking.persist_time` set "
        f"per column; {len(jobs)} flights took {seconds / 60:.1f} min wall time here (load "
        f"average {load0:.1f} at the start). {machine_line()}\n"
    )


def _scaling(work: Path, workers: int = 1) -> str:
    from vcnav_perception.bench.scaling import format_scaling, run_scaling_bench

    return format_scaling(run_scaling_bench()) + f"\n{machine_line()}\n"


#: The README's sequence speed: the built-in flight recorded at every step, then
#: ``vcnav bench sequence`` of it with the scenario's settings over these rounds.
SEQUENCE_SPEED_SCENARIO = "fig08_single"
SEQUENCE_SPEED_ROUNDS = 5
#: Issue 23's targets: the whole ``vcnav sequence`` run within this many times the reading
#: of the same frames, per clearance ``rho`` (m).
SEQUENCE_SPEED_TARGETS: dict[float, float] = {0.0: 1.25, 0.25: 1.5}
#: Real 640x480 frames for the same bench: slambook2's five Kinect keyframes
#: (``../shared/data/depth``, MIT) written as a 7-Scenes folder of 16-bit PNGs (lossless), in
#: turn until there are this many, read with these settings (cones scaled to the room, as in
#: the accuracy guide).
SEQUENCE_SPEED_REAL_FRAMES = 60
SEQUENCE_SPEED_REAL: dict[str, Any] = {"format": "7scenes", "intrinsics": "518.0,519.0,325.5,253.5",
                       "cone_height": 1.5}  # fmt: skip


def _real_7scenes(folder: Path, count: int) -> Path:
    """A 7-Scenes folder (``seq-01/frame-NNNNNN.depth.png`` and identity poses) of the
    slambook2 keyframes, in turn, ``count`` frames."""
    import cv2
    import numpy as np

    source = sorted((_shared_depth() / "slambook2_ch5_rgbd" / "depth").glob("*.pgm"))
    frames = []
    for path in source:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise SystemExit(f"{path}: cannot read this shared frame")
        frames.append(image)
    seq = folder / "seq-01"
    seq.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        cv2.imwrite(str(seq / f"frame-{i:06d}.depth.png"), frames[i % len(frames)])
        np.savetxt(seq / f"frame-{i:06d}.pose.txt", np.eye(4))
    return folder


def _sequence_speed(work: Path, workers: int = 1) -> str:
    from vcnav_perception.bench.sequence import run_sequence_bench
    from vcnav_perception.sequences.job import sequence_job

    flight = work / "sequence-speed"
    _quiet_vcnav(["simulate", SEQUENCE_SPEED_SCENARIO, "--record", str(flight), "--no-plots",
                  "--out", str(work / "sequence-speed-flight"), "-q"])  # fmt: skip
    real = _real_7scenes(work / "sequence-speed-real", SEQUENCE_SPEED_REAL_FRAMES)
    flags = " ".join(f"--{k.replace('_', '-')} {v}" for k, v in SEQUENCE_SPEED_REAL.items())
    sources: list[tuple[str, dict[str, Any]]] = [
        (f"The team's recording: `vcnav simulate {SEQUENCE_SPEED_SCENARIO} --record DIR` "
         f"(every step), then `vcnav bench sequence DIR --scenario {SEQUENCE_SPEED_SCENARIO} "
         f"--rounds {SEQUENCE_SPEED_ROUNDS}`",
         {"path": str(flight), "scenario": SEQUENCE_SPEED_SCENARIO}),
        (f"Real 640x480 frames: slambook2's five Kinect keyframes (`../shared/data/depth`) "
         f"written as a 7-Scenes folder of 16-bit PNGs, in turn to "
         f"{SEQUENCE_SPEED_REAL_FRAMES} frames, then `vcnav bench sequence DIR {flags} "
         f"--rounds {SEQUENCE_SPEED_ROUNDS}`",
         {"path": str(real), **SEQUENCE_SPEED_REAL}),
    ]  # fmt: skip
    load0 = os.getloadavg()[0]
    parts = [
        (how, run_sequence_bench(sequence_job(values), rounds=SEQUENCE_SPEED_ROUNDS))
        for how, values in sources
    ]
    return sequence_speed_text(parts, SEQUENCE_SPEED_ROUNDS, (load0, os.getloadavg()[0]))


def sequence_speed_text(
    parts: Sequence[tuple[str, Sequence[SequenceBenchRow]]],
    rounds: int,
    load: tuple[float, float],
) -> str:
    """The README's sequence-speed block: per source (how it was made, and the rows of
    :func:`~vcnav_perception.bench.sequence.run_sequence_bench`, reading first), the bench
    table and whether each clearance of :data:`SEQUENCE_SPEED_TARGETS` is met; then the load
    average at the start and the end of the whole block's run."""
    from vcnav_perception.bench.sequence import format_sequence_bench

    out = []
    for how, rows in parts:
        verdicts = []
        for rho, target in SEQUENCE_SPEED_TARGETS.items():
            row = next((r for r in rows if r.clearance == rho and r.ratio is not None), None)
            if row is None:
                continue
            ratio = float(row.ratio or 0.0)
            verdict = "met" if ratio <= target else "not met"
            verdicts.append(
                f"rho = {rho:g} m within {target:g} x the reading: {verdict} ({ratio:.2f})"
            )
        out.append(
            f"{how}:\n\n" + format_sequence_bench(list(rows), rounds)
            + "\nTargets: " + "; ".join(verdicts) + ".\n"
        )  # fmt: skip
    return (
        "\n".join(out)
        + f"\nLoad average {load[0]:.1f} at the start, {load[1]:.1f} at the end (the machine "
        f"is shared with other jobs). {machine_line()}\n"
    )


def _agreement(work: Path, workers: int = 1) -> str:
    from vcnav_perception._shared.resources import builtin_scenario
    from vcnav_perception.evaluation.agreement import (
        AGREEMENT_SCENARIOS,
        agreement_tables,
        bundle_agreement,
        bundle_test_meshes,
        flight_agreement,
    )
    from vcnav_perception.scenario import load_scenario

    flights = []
    for name in AGREEMENT_SCENARIOS:
        scenario = load_scenario(builtin_scenario(name))
        for clearance in (0.0, scenario.clearance):
            flights.append(flight_agreement(scenario.with_overrides(clearance=clearance)))
    meshes = [bundle_agreement(mesh, name=name) for name, mesh in bundle_test_meshes().items()]
    return agreement_tables(flights, meshes)


#: README's first example: a crossing from both sides, flown through the depth camera.
CROSSING_EXAMPLE = "crossing/both_sides_v035.yaml"


def _crossing_example(work: Path, workers: int = 1) -> str:
    from vcnav_perception._shared.resources import builtin_dir
    from vcnav_perception.scenario import load_scenario
    from vcnav_perception.simulation import simulate
    from vcnav_perception.world.collision import closest_approaches

    scenario = load_scenario(builtin_dir("data") / "scenarios" / CROSSING_EXAMPLE)
    result = simulate(scenario, perception="depth")
    tr = result.trajectory
    approaches = closest_approaches(
        scenario.obstacles, scenario.uav.radius, tr["position"], tr["t"]
    )
    lines = ["| obstacle | closest approach at [s] | clearance there [m] |", "|---|---|---|"]
    for obstacle, a in zip(scenario.obstacles, approaches, strict=True):
        clearance = f"{a.surface:.2f}".replace("-", "−")
        lines.append(f"| {obstacle.name} | {a.t:.1f} | {clearance} |")
    summary = result.summary
    lines += ["", f"Outcome: {summary['outcome']} (`{summary['planner']}` on `depth`)."]
    return "\n".join(lines) + "\n"


#: The README's replay: the shipped recorded flight and the scenario it was flown in.
REPLAY_SEQUENCE, REPLAY_SCENARIO = "fig08_single_depth", "fig08_single"


def _sequence_replay(work: Path, workers: int = 1) -> str:
    from vcnav_perception._shared.resources import builtin_dir
    from vcnav_perception.output.outputs import read_csv_rows
    from vcnav_perception.sequences.job import sequence_job

    seq = builtin_dir("data") / "sequences" / REPLAY_SEQUENCE
    runs = []
    for label, zero in (
        ("as recorded (`zero: far`, `camera.yaml`)", None),
        ("`--zero unknown`", "unknown"),
    ):
        out = work / "replay" / (zero or "recorded")
        values = {"path": str(seq), "scenario": REPLAY_SCENARIO, "zero": zero, "out": str(out)}
        sequence_job({**values, "plots": False}).run()
        runs.append((label, read_csv_rows(out / "frames.csv")))
    return replay_table(runs, read_csv_rows(seq / "flight" / "trajectory.csv"))


def replay_table(
    runs: Sequence[tuple[str, Sequence[dict[str, str]]]], flight: Sequence[dict[str, str]]
) -> str:
    """Per replay (a label and its ``frames.csv`` rows): frames per mode, and how many have
    the mode, and the mode and cone, of the flight's ``trajectory.csv`` row at the same time;
    then the times of the first replay's avoidance frames."""
    at = {round(float(r["t"]), 6): r for r in flight}
    modes = ("destination", "avoidance", "fallback", "invalid")
    lines = [
        "| reading | frames | " + " | ".join(modes) + " | mode as flown | mode and cone as flown |",
        "|---|---|" + "---|" * len(modes) + "---|---|",
    ]
    for label, rows in runs:
        flown = [at.get(round(float(r["timestamp"]), 6)) for r in rows]
        same = [f is not None and f["mode"] == r["mode"] for r, f in zip(rows, flown, strict=True)]
        cone = [
            s and f is not None and f["cone"] == r["cone"]
            for s, r, f in zip(same, rows, flown, strict=True)
        ]
        counts = [sum(r["mode"] == m for r in rows) for m in modes]
        lines.append(
            f"| {label} | {len(rows)} | "
            + " | ".join(map(str, counts))
            + f" | {sum(same)} | {sum(cone)} |"
        )
    avoiding = [f"{float(r['timestamp']):.1f}" for r in runs[0][1] if r["mode"] == "avoidance"]
    lines += ["", f"Avoidance frames of the first row at t = {', '.join(avoiding) or 'none'} s."]
    return "\n".join(lines) + "\n"


def shared_data() -> Path | None:
    """The third-party reference data (``shared/data`` beside the repository or one of its
    parent folders), or ``None``; blocks made from it cannot be made without it."""
    for folder in Path(__file__).resolve().parents[1:]:
        if (folder / "shared" / "data" / "depth").is_dir():
            return folder / "shared" / "data"
    return None


def _shared_depth() -> Path:
    data = shared_data()
    if data is None:
        raise SystemExit("this block reads the third-party frames in ../shared/data/depth")
    return data / "depth"


#: Real frames of ``../shared/data/depth`` run through ``vcnav sequence`` (default settings):
#: label, folder or glob, reading flags.
REAL_SEQUENCES: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("slambook2 ch5: Kinect, 5 keyframes, `pose.txt`", "slambook2_ch5_rgbd",
     {"format": "dir", "intrinsics": "518.0,519.0,325.5,253.5", "depth_scale": 1000}),
    ("ICL-NUIM living room: synthetic, negative `fy`", "synthetic_iclnuim_livingroom_slambook2",
     {"intrinsics": "481.2,-480.0,319.5,239.5", "depth_scale": 5000}),
    ("TUM freiburg2 single frames (desk)", "tum_single_frames/slambook2_ch7_*_depth.png",
     {"intrinsics": "520.9,521.0,325.1,249.7", "depth_scale": 5000}),
    ("TUM freiburg3 single frame", "tum_single_frames/open3d_TUM_depth.png",
     {"intrinsics": "535.4,539.2,320.1,247.6", "depth_scale": 5000}),
)  # fmt: skip


def _real_frames(work: Path, workers: int = 1) -> str:
    import math

    from vcnav_perception.output.outputs import read_csv_rows
    from vcnav_perception.sequences.job import sequence_job

    root = _shared_depth()
    modes = ("destination", "avoidance", "fallback", "invalid")
    lines = [
        "| sequence | frames | valid pixels | " + " | ".join(modes) + " |",
        "|---|---|---|" + "---|" * len(modes),
    ]
    for i, (label, path, flags) in enumerate(REAL_SEQUENCES):
        out = work / "real" / str(i)
        sequence_job({"path": str(root / path), "out": str(out), "plots": False, **flags}).run()
        rows = read_csv_rows(out / "frames.csv")
        valid = [100.0 * float(r["valid_fraction"]) for r in rows]
        shown = (
            f"{min(valid):.0f} %"
            if round(min(valid)) == round(max(valid))
            else (f"{min(valid):.0f}–{max(valid):.0f} %")
        )
        counts = [str(sum(r["mode"] == m for r in rows)) for m in modes]
        lines.append(f"| {label} | {len(rows)} | {shown} | " + " | ".join(counts) + " |")
    label, path, flags = REAL_SEQUENCES[0]
    out = work / "real" / "motion"
    values = {"path": str(root / path), "out": str(out), "plots": False, "heading": "motion"}
    sequence_job({**values, **flags}).run()
    offsets = [
        math.degrees(math.acos(float(r["heading_cam_z"])))
        for r in read_csv_rows(out / "frames.csv")[1:]  # the first frame has no motion
    ]
    lines += [
        "",
        f"With `--heading motion`, the cone axis of slambook2's frames 2–"
        f"{len(offsets) + 1} is {min(offsets):.0f}–{max(offsets):.0f}° off the optical axis.",
    ]
    return "\n".join(lines) + "\n"


#: README's ``vcnav accuracy`` runs on recorded sequences: label, cone height (None: the
#: default), source (a folder of ``../shared/data/depth`` or a built-in recording) and flags.
SEQUENCE_ACCURACY: tuple[tuple[str, str | None, str, str], ...] = (
    ("slambook2 ch5", "1.5", "slambook2_ch5_rgbd",
     "--format dir --intrinsics 518,519,325.5,253.5 --depth-scale 1000 "
     "--filter none,median,close,inpaint,inpaint+median"),
    ("slambook2 ch5", None, "slambook2_ch5_rgbd",
     "--format dir --intrinsics 518,519,325.5,253.5 --depth-scale 1000"),
    ("fig08_single_depth (moving ball)", None, "builtin:fig08_single_depth", ""),
)  # fmt: skip


def _accuracy_rows(argv: Sequence[str], out: Path) -> list[dict[str, str]]:
    """``vcnav accuracy ARGV --out OUT -q``; the rows of its ``accuracy.csv``."""
    from vcnav_perception.output.outputs import read_csv_rows

    _quiet_vcnav(["accuracy", *argv, "--out", str(out), "-q"])
    return read_csv_rows(out / "accuracy.csv")


def _sequence_accuracy(work: Path, workers: int = 1) -> str:
    import shlex
    import time

    from vcnav_perception._shared.resources import builtin_dir
    from vcnav_perception.evaluation.accuracy import summarise

    root = _shared_depth()
    lines = [
        "| sequence | cone height [m] | preprocessing | frames | covered boundaries "
        "(per frame) | valid pixels | reported free | false free | false-free rate "
        "| precision |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    t0 = time.perf_counter()
    for i, (label, height, source, flags) in enumerate(SEQUENCE_ACCURACY):
        if source.startswith("builtin:"):
            path = builtin_dir("data") / "sequences" / source.partition(":")[2]
        else:
            path = root / source
        argv = [str(path), *shlex.split(flags), *(["--cone-height", height] if height else [])]
        rows = _accuracy_rows(argv, work / "sequence-accuracy" / str(i))
        for s in summarise(rows):
            per_frame = [float(r["coverage"]) for r in rows if r["filter"] == s["filter"]]
            lines.append(
                f"| {label} | {height or '3.5'} | {s['filter']} | {s['frames']} "
                f"| {100 * s['coverage']:.0f} % ({100 * min(per_frame):.0f}–"
                f"{100 * max(per_frame):.0f} %) | {100 * s['valid_pixels']:.0f} % "
                f"| {s['reported_free']} | {s['fn']} | {100 * s['false_free_rate']:.2f} % "
                f"| {s['precision']:.2f} |"
            )
    seconds = time.perf_counter() - t0
    return "\n".join(lines) + f"\n\nThese runs take {seconds:.0f} s wall time here.\n"


#: The Kinect v1 model's parts one at a time, on the benchmark's frames (``vcnav accuracy``).
KINECT_PARTS_ARGS = (
    "fig10_crowd_a --every 10 --seed 0 "
    "--sensor none,kinect_v1,min_range:0.8,max_range:4,shadow:0.075 --filter none,inpaint"
)


def _kinect_parts(work: Path, workers: int = 1) -> str:
    import shlex

    from vcnav_perception.evaluation.accuracy import markdown_table, summarise

    rows = summarise(_accuracy_rows(shlex.split(KINECT_PARTS_ARGS), work / "kinect-parts"))
    columns = (
        ("sensor", "sensor", "s"), ("preprocessing", "filter", "s"),
        ("false-free rate", "false_free_rate", ".4f"), ("false free", "fn", "d"),
        ("reported free", "reported_free", "d"), ("free, reported blocked", "fp", "d"),
        ("precision", "precision", ".3f"),
    )  # fmt: skip
    return markdown_table(rows, columns)


#: Both readings of a hole (``--unknown``) on the benchmark's frames (``vcnav accuracy``).
UNKNOWN_POLICIES_ARGS = (
    "fig10_crowd_a --every 10 --seed 0 --sensor none,kinect_v1,d435,min_range:0.8 --filter none"
)


def _unknown_policies(work: Path, workers: int = 1) -> str:
    import shlex

    from vcnav_perception.evaluation.accuracy import summarise

    runs = {
        policy: {
            s["sensor"]: s
            for s in summarise(
                _accuracy_rows(
                    [*shlex.split(UNKNOWN_POLICIES_ARGS), "--unknown", policy],
                    work / "unknown-policies" / policy,
                )
            )
        }
        for policy in ("blocked", "near")
    }
    lines = [
        "| sensor | `blocked`: false-free rate | precision | `near`: false-free rate "
        "| precision | direction error [deg] |",
        "|---|---|---|---|---|---|",
    ]

    def rate(s: dict[str, Any]) -> str:
        return f"{s['false_free_rate']:.4f} ({s['fn']} of {s['reported_free']})"

    for sensor, b in runs["blocked"].items():
        n = runs["near"][sensor]
        lines.append(
            f"| {sensor} | {rate(b)} | {b['precision']:.3f} | {rate(n)} | {n['precision']:.3f} "
            f"| {b['direction_error_deg']:.2f}, {n['direction_error_deg']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def _mesh_sizes(work: Path, workers: int = 1) -> str:
    from vcnav_perception.bench.meshes import format_mesh_sizes, run_mesh_size_bench

    return format_mesh_sizes(run_mesh_size_bench()) + f"\n{machine_line()}\n"


def _covering_spheres(work: Path, workers: int = 1) -> str:
    from vcnav_perception.bench.meshes import (
        compare_covering_spheres,
        covering_sphere_cases,
        ellipsoid_mesh,
        format_covering_spheres,
    )

    rows = [
        compare_covering_spheres(m.vertices, name=n) for n, m in covering_sphere_cases().items()
    ]
    big = ellipsoid_mesh(8)  # the exact sphere would take minutes
    name = f"ellipsoid, {len(big.vertices):,} vertices ({len(big.faces):,} triangles)"
    rows.append(compare_covering_spheres(big.vertices, name=name, exact=False))
    return format_covering_spheres(rows) + f"\n{machine_line()}\n"


#: (sensor, noise scale, preprocessing) of the perception benchmark shown in README.
ACCURACY_ROWS: tuple[tuple[str, float | None, str], ...] = (
    ("none", None, "none"),
    ("kinect_v1", 1.0, "none"),
    ("kinect_v1", 1.0, "median"),
    ("d435", 1.0, "none"),
    ("d435", 1.0, "median"),
    ("d435", 4.0, "none"),
    ("d435", 4.0, "median"),
    ("kinect_v1+dropout:0.05", 1.0, "none"),
    ("kinect_v1+dropout:0.05", 1.0, "inpaint+median"),
    ("resolution:160x120", None, "none"),
)


def _accuracy(work: Path, workers: int = 1) -> str:
    import contextlib
    import io
    import time

    from vcnav_perception._shared.resources import resolve
    from vcnav_perception.batch.pipelines import run_pipeline

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        run_pipeline(resolve("pipeline", "perception_benchmark"), out=work / "benchmark")
    seconds = time.perf_counter() - t0
    return accuracy_tables(work / "benchmark" / "fig10") + (
        f"\n`vcnav run perception_benchmark` runs in {seconds:.0f} s here. {machine_line()}\n"
    )


def accuracy_tables(out_dir: Path) -> str:
    """The README excerpt of a perception benchmark's results in ``out_dir``: the pooled
    metrics of :data:`ACCURACY_ROWS`, then the closed-loop rates."""
    from vcnav_perception.evaluation.accuracy import (
        CLOSED_LOOP_RATE_COLUMNS,
        closed_loop_rates,
        markdown_table,
        summarise,
    )
    from vcnav_perception.output.outputs import read_csv_rows

    pooled = {
        (s["sensor"], s["noise_scale"], s["filter"]): s
        for s in summarise(read_csv_rows(out_dir / "accuracy.csv"))
    }
    rows = [pooled[key] for key in ACCURACY_ROWS if key in pooled]
    columns = (
        ("sensor", "sensor", "s"), ("noise ×", "noise_scale", "g"),
        ("preprocessing", "filter", "s"), ("false-free rate", "false_free_rate", ".4f"),
        ("false free", "fn", "d"),
        ("reported free", "reported_free", "d"), ("precision", "precision", ".3f"),
        ("direction error [deg]", "direction_error_deg", ".2f"),
    )  # fmt: skip
    flights = closed_loop_rates(read_csv_rows(out_dir / "closed_loop.csv"))
    return (
        markdown_table(rows, columns)
        + "\nClosed loop on the raw degraded cameras (fig08 and fig10, one noise seed):\n\n"
        + markdown_table(flights, CLOSED_LOOP_RATE_COLUMNS)
    )


#: Where the blocks are shown (a block without ``home`` is at home in README.md).
_GUIDES, _REFERENCE = "docs/guides", "docs/reference"

#: Every generated block, by name, with the file it is shown in.
BLOCKS: dict[str, Block] = {
    b.name: b
    for b in (
        Block("demo", "vcnav demo", _demo),
        Block(
            "paper", "vcnav run paper_figures", _paper,
            home=f"{_REFERENCE}/paper-comparison.md",
        ),
        Block("crossing", "vcnav run crossing", _crossing, home=f"{_GUIDES}/crossing.md"),
        Block(
            "bench-step", "vcnav bench step", _bench, compared=False,
            home=f"{_REFERENCE}/benchmarks.md",
        ),
        Block(
            "montecarlo", f"vcnav montecarlo {MONTECARLO_ARGS}", _montecarlo,
            home=f"{_GUIDES}/monte-carlo.md",
        ),
        Block(
            "montecarlo-prediction",
            f"vcnav montecarlo {PREDICTION_MONTECARLO_ARGS}",
            _montecarlo_prediction,
            home=f"{_GUIDES}/crossing.md",
        ),
        Block(
            "scaling", "vcnav bench scaling", _scaling, compared=False,
            home=f"{_GUIDES}/monte-carlo.md",
        ),
        Block(
            "sequence-speed", "vcnav bench sequence", _sequence_speed, compared=False,
            home=f"{_REFERENCE}/benchmarks.md",
        ),
        Block(
            "accuracy", "vcnav run perception_benchmark", _accuracy,
            home=f"{_GUIDES}/accuracy.md",
        ),
        Block(
            "montecarlo-clutter",
            f"vcnav montecarlo {CLUTTER_MONTECARLO_ARGS}",
            _montecarlo_clutter,
            home=f"{_GUIDES}/crossing.md",
        ),
        Block(
            "tracking-clutter",
            "python -m vcnav_perception.bench.tracking clutter",
            _tracking_clutter,
            home=f"{_GUIDES}/crossing.md",
        ),
        Block(
            "persist-sweep",
            "tools/readme.py: crossing rear crossers at v_obs, persist_time swept",
            _persist_sweep,
            home=f"{_GUIDES}/crossing.md",
        ),
        Block(
            "agreement",
            "vcnav_perception.evaluation.agreement on fig08, fig10, fig12-d",
            _agreement,
            home=f"{_REFERENCE}/benchmarks.md",
        ),
        Block(
            "sequence-replay",
            f"vcnav sequence data/sequences/{REPLAY_SEQUENCE} --scenario {REPLAY_SCENARIO}",
            _sequence_replay,
            home=f"{_GUIDES}/recorded-sequences.md",
        ),
        Block(
            "real-frames", "vcnav sequence on ../shared/data/depth", _real_frames,
            home=f"{_GUIDES}/recorded-sequences.md",
        ),
        Block(
            "sequence-accuracy", "vcnav accuracy on recorded sequences", _sequence_accuracy,
            home=f"{_GUIDES}/accuracy.md",
        ),
        Block(
            "kinect-parts", f"vcnav accuracy {KINECT_PARTS_ARGS}", _kinect_parts,
            home=f"{_GUIDES}/accuracy.md",
        ),
        Block(
            "crossing-example",
            f"vcnav simulate data/scenarios/{CROSSING_EXAMPLE} --perception depth",
            _crossing_example,
            home=f"{_GUIDES}/scenario-testing.md",
        ),
        Block(
            "unknown-policies",
            f"vcnav accuracy {UNKNOWN_POLICIES_ARGS} --unknown blocked|near",
            _unknown_policies,
            home=f"{_GUIDES}/accuracy.md",
        ),
        Block(
            "mesh-sizes", "vcnav_perception.bench.meshes", _mesh_sizes, compared=False,
            home=f"{_REFERENCE}/limits.md",
        ),
        Block(
            "covering-spheres", "vcnav_perception.bench.meshes", _covering_spheres,
            home=f"{_REFERENCE}/limits.md",
        ),
    )
}  # fmt: skip


# ----------------------------------------------------------------------------- block I/O
def read_blocks(text: str) -> dict[str, str]:
    """The generated blocks' bodies in a Markdown text, by name."""
    return {m["name"]: m["body"] for m in _BLOCK.finditer(text)}


def home(name: str, root: Path = ROOT) -> Path:
    """The file block ``name`` is shown in (:attr:`Block.home`; README.md for a name that
    :data:`BLOCKS` does not have)."""
    block = BLOCKS.get(name)
    return root / (block.home if block is not None else "README.md")


def _block_files(root: Path) -> list[Path]:
    return sorted({p for pattern in BLOCK_FILES for p in root.glob(pattern) if p.is_file()})


def locate(root: Path = ROOT) -> dict[str, list[Path]]:
    """Every generated block found in README.md and the docs pages: name -> the files that
    hold it (a block belongs in its home, once)."""
    found: dict[str, list[Path]] = {}
    for path in _block_files(root):
        for m in _BLOCK.finditer(path.read_text(encoding="utf-8")):
            found.setdefault(m["name"], []).append(path)
    return found


def shown(name: str, root: Path = ROOT) -> str:
    """The body of block ``name`` as its home file shows it."""
    path = home(name, root)
    blocks = read_blocks(path.read_text(encoding="utf-8"))
    if name not in blocks:
        raise SystemExit(
            f"{path}: no generated block {name!r} (its home; python tools/readme.py --where)"
        )
    return blocks[name]


def _comparable(text: str) -> list[list[str]]:
    """A block's text without its timings: table rows as cells minus the columns whose header
    names a timing, other lines minus timing lines; blank lines dropped."""
    out: list[list[str]] = []
    drop: set[int] = set()
    in_table = False
    for line in text.splitlines():
        if not line.strip():
            in_table = False
            continue
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not in_table:  # the header row
                drop = {i for i, c in enumerate(cells) if _TIMING.search(c)}
                in_table = True
            out.append([c for i, c in enumerate(cells) if i not in drop])
        else:
            in_table = False
            if not _TIMING.search(line):
                out.append([line.strip()])
    return out


#: A number as README prints it (``12``, ``-0.405``, ``−0.13`` with a Unicode minus, ``+7.5``).
_NUMBER = re.compile(r"[-−+]?\d+(?:\.\d+)?")


def _same_figure(shown: str, now: str) -> bool:
    """Whether two printed numbers are the same result: integers (counts, outcomes' tallies)
    exactly; decimals within one unit of the last printed digit, the most that rounding can
    move a value printed to that precision when its last bit differs (another CPU, BLAS)."""
    if "." not in shown and "." not in now:
        return shown == now
    decimals = max(len(x.partition(".")[2]) for x in (shown, now))
    a, b = (float(x.replace("−", "-")) for x in (shown, now))
    return abs(a - b) <= 10.0**-decimals * (1.0 + 1e-9)


def _same_line(shown: list[str], now: list[str]) -> bool:
    """Two comparable lines agree: the same text around their numbers, and each pair of
    numbers the same figure (:func:`_same_figure`)."""
    a, b = " | ".join(shown), " | ".join(now)
    if _NUMBER.sub("#", a) != _NUMBER.sub("#", b):
        return False
    return all(map(_same_figure, _NUMBER.findall(a), _NUMBER.findall(b)))


def drift(old: str, new: str) -> list[str]:
    """Differences between a README block and its regenerated text, timings aside: text
    exactly, numbers to their printed precision (:func:`_same_figure`)."""
    a, b = _comparable(old), _comparable(new)
    problems = [
        f"line {i + 1}: README {' | '.join(x)!r} != now {' | '.join(y)!r}"
        for i, (x, y) in enumerate(zip(a, b, strict=False))
        if not _same_line(x, y)
    ]
    if len(a) != len(b):
        problems.append(f"README has {len(a)} lines, regenerated {len(b)}")
    return problems


def code_stamp(root: Path = ROOT) -> str:
    """12 hex digits of a hash of what the blocks' runs depend on: the package's sources, its
    shipped data, meshes and pipelines, and this tool. A ``--work`` folder keeps its runs
    under it, so a block made again after a change of code resumes only runs of the same
    code, never stale ones."""
    import hashlib

    digest = hashlib.sha256()
    files = [
        *sorted((root / "vcnav_perception").rglob("*.py")),
        *sorted(
            p for d in ("data", "meshes", "pipelines") for p in (root / d).rglob("*") if p.is_file()
        ),
        Path(__file__).resolve(),
    ]
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def _run(names: Sequence[str], workers: int = 1, work: Path | None = None) -> dict[str, str]:
    unknown = [n for n in names if n not in BLOCKS]
    if unknown:
        raise SystemExit(f"unknown block(s) {unknown}; known: {', '.join(BLOCKS)}")
    if work is not None:  # kept: the runs behind the blocks, for a look, per code
        work = work / f"code-{code_stamp()}"
        work.mkdir(parents=True, exist_ok=True)
        print(f"runs behind the blocks in {work}", file=sys.stderr)
        return {name: BLOCKS[name].make(work, workers) for name in names}
    with tempfile.TemporaryDirectory(prefix="vcnav-readme-") as scratch:
        return {name: BLOCKS[name].make(Path(scratch), workers) for name in names}


def _files(names: Sequence[str], root: Path, file: Path | None) -> dict[Path, list[str]]:
    """The blocks ``names`` grouped by the file that holds them (``file``, else each one's
    home)."""
    groups: dict[Path, list[str]] = {}
    for name in names:
        groups.setdefault(file if file is not None else home(name, root), []).append(name)
    return groups


def update(
    names: Sequence[str],
    workers: int = 1,
    work: Path | None = None,
    root: Path = ROOT,
    file: Path | None = None,
) -> None:
    """Regenerate the blocks ``names`` and write each into its home file under ``root`` (or
    into ``file``), the runs behind them in ``work``, else in a temporary folder."""
    from vcnav_perception._shared.files import atomic_write_text

    groups = _files(names, root, file)
    for path, group in groups.items():  # before any run: a missing block fails at once
        missing = set(group) - set(read_blocks(path.read_text(encoding="utf-8")))
        if missing:
            raise SystemExit(f"{path} has no generated block named {', '.join(sorted(missing))}")
    made = _run(names, workers, work)
    for path, group in groups.items():

        def replace(m: re.Match[str], group: list[str] = group) -> str:
            name = m["name"]
            return m["head"] + made[name] + m["tail"] if name in group else m[0]

        atomic_write_text(path, _BLOCK.sub(replace, path.read_text(encoding="utf-8")))


def check(
    names: Sequence[str],
    workers: int = 1,
    work: Path | None = None,
    root: Path = ROOT,
    file: Path | None = None,
) -> dict[str, list[str]]:
    """Regenerate the blocks ``names`` and return their drift from what their home files
    (or ``file``) show (empty: none)."""
    uncompared = [n for n in names if n in BLOCKS and not BLOCKS[n].compared]
    if uncompared:
        raise SystemExit(f"block(s) {', '.join(uncompared)} hold timings only; nothing to check")
    blocks: dict[str, tuple[Path, str]] = {}
    for path, group in _files(names, root, file).items():
        held = read_blocks(path.read_text(encoding="utf-8"))
        blocks.update({n: (path, held[n]) for n in group if n in held})
    made = _run(names, workers, work)
    return {
        name: drift(blocks[name][1], text)
        if name in blocks
        else [f"not in {(file or home(name, root)).relative_to(root)}"]
        for name, text in made.items()
    }


def move(name: str, target: Path, root: Path = ROOT) -> Path:
    """Cut block ``name`` (markers included) out of the one file that holds it and put it in
    ``target``: in place of a ``<!-- block: NAME -->`` line, else at the end. Returns the
    file it came from; :data:`BLOCKS` still has to name ``target`` as its home."""
    from vcnav_perception._shared.files import atomic_write_text

    held = locate(root).get(name, [])
    if len(held) != 1:
        raise SystemExit(f"block {name!r} is in {len(held)} files ({held}); move needs one")
    source, target = held[0], target.resolve()
    if source.resolve() == target:
        raise SystemExit(f"block {name!r} is already in {target}")
    text = source.read_text(encoding="utf-8")
    match = next(m for m in _BLOCK.finditer(text) if m["name"] == name)
    atomic_write_text(source, text[: match.start()] + text[match.end() :].removeprefix("\n"))
    dest = target.read_text(encoding="utf-8")
    placeholder = re.compile(rf"^<!-- (?:readme-)?block: {re.escape(name)} -->$", re.M)
    if placeholder.search(dest):
        dest = placeholder.sub(lambda _: match[0], dest, count=1)
    else:
        dest = dest.rstrip("\n") + "\n\n" + match[0] + "\n"
    atomic_write_text(target, dest)
    return source


def where(root: Path = ROOT) -> list[str]:
    """One line per block: its name, its home, and the files that hold it when that is not
    exactly its home (a problem)."""
    found = locate(root)
    lines = []
    for name in sorted(set(BLOCKS) | set(found)):
        held = [p.relative_to(root).as_posix() for p in found.get(name, [])]
        want = home(name, root).relative_to(root).as_posix()
        if name not in BLOCKS:
            note = f"  <- not in BLOCKS (found in {', '.join(held)})"
        elif held != [want]:
            note = f"  <- found in {', '.join(held) or 'no file'}"
        else:
            note = ""
        lines.append(f"{name:24} {want}{note}")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python tools/readme.py", description=__doc__)
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--update", action="store_true", help="rewrite the blocks where they live")
    action.add_argument("--check", action="store_true", help="report drift (exit 1 if any)")
    action.add_argument(
        "--where", action="store_true",
        help="list every block with its home file (exit 1 if one is elsewhere)",
    )  # fmt: skip
    action.add_argument(
        "--move", nargs=2, metavar=("NAME", "FILE"),
        help="cut block NAME from its file and put it in FILE (then set home= in BLOCKS)",
    )  # fmt: skip
    parser.add_argument("blocks", nargs="*", help=f"blocks: {', '.join(BLOCKS)}")
    parser.add_argument(
        "--file", "--readme", dest="file", type=Path, default=None,
        help="the file holding the blocks (default: each block's home, Block.home)",
    )  # fmt: skip
    parser.add_argument(
        "--workers", type=int, default=1,
        help="processes flying a pipeline's runs (paper, crossing; the same results)",
    )  # fmt: skip
    parser.add_argument(
        "--work", type=Path, default=None,
        help="keep the runs behind the blocks in this folder, under a stamp of the code (a "
        "block made again with the same code resumes them; default: a temporary folder)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.where:
        lines = where()
        print("\n".join(lines))
        return 1 if any("<-" in line for line in lines) else 0
    if args.move:
        name, target = args.move
        source = move(name, Path(target))
        rel = Path(target).resolve().relative_to(ROOT).as_posix()
        print(f"moved {name} from {source.relative_to(ROOT)} to {rel}; "
              f'now set home="{rel}" in its Block(...) of tools/readme.py')  # fmt: skip
        return 0
    if not args.blocks:
        parser.error("name the blocks to update or check")
    if args.update:
        update(args.blocks, args.workers, args.work, file=args.file)
        return 0
    problems = check(args.blocks, args.workers, args.work, file=args.file)
    for name, lines in problems.items():
        for line in lines:
            print(f"{name}: {line}", file=sys.stderr)
    return 1 if any(problems.values()) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
