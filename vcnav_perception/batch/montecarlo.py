"""``vcnav montecarlo``: planners flown on many random scenarios, in parallel, resumable.

Episode ``i`` of a run seeded ``S`` is the scenario
:func:`~vcnav_perception.batch.generate.generate_scenario` makes from
:func:`~vcnav_perception.batch.generate.episode_seed` ``(S, i)`` (``vcnav generate --seed S --first
i``
writes the same file). Every episode is flown by every requested *run*: a planner,
a perception backend (for planners that scan; baselines see covering spheres) and a
*variant* — a set of scenario overrides from ``--sweep`` (:data:`OVERRIDES`; a future
``prediction`` mode is one more entry there). A run is identified by :func:`run_key` of its
inputs: the generator's configuration and version, the episode's seed and index, the
planner, the perception, the variant and the package version.

One task per episode (all its runs), on :func:`~vcnav_perception.batch.executor.run_tasks`: the same
lines whichever backend and however many workers. ``DIR/episodes.jsonl`` gets one line per
finished run as soon as its episode finishes (flushed and synced): the run's key, ``episode``,
``seed``, ``knobs`` (the generator's parameters of this episode), ``planner``, ``perception``,
``variant``, the ``summary.json`` keys, ``error`` (``null``, or what the run raised: the run
goes on) and ``timing`` (wall time and step timings: the only fields that differ between
two runs of the same inputs). ``DIR/run.json`` holds the run's parameters.

``resume``: runs whose key has a line are not flown again; lines of runs that raised, and a
torn last line, are dropped first (the file is rewritten atomically) so that no key ever has
two lines; the parameters must match the folder's ``run.json`` (``--episodes`` may grow).
A fresh run into a folder that holds a run is refused unless ``overwrite``, which deletes
the files the run wrote (listed in ``run.json``), since a run's results are costly.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import logging
import math
import re
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .._shared.errors import InputError, one_of, shown
from .._shared.files import MADE_BY, OutputFolder, atomic_write_text
from .._shared.limits import LIMITS, check_at_most, check_seed
from .._shared.progress import Progress, ProgressMode
from .._shared.resumed import check_resumed
from .._shared.version import __version__
from ..prediction.moving_spheres import PREDICTIONS
from ..registry import (
    COVERING_SPHERES,
    build_perception,
    build_planner,
    perceptions,
    planner_uses_scan,
    planners,
)
from ..scenario import Scenario
from ..simulation import simulate
from .executor import Threads, run_tasks
from .generate import GeneratorConfig, episode_name, episode_seed, generate_scenario
from .resume import JsonLines, canonical_json, folder_lock

__all__ = [
    "EPISODES",
    "OVERRIDES",
    "EpisodeTask",
    "Override",
    "RunSpec",
    "Variant",
    "parse_sweep",
    "run_episode",
    "run_montecarlo",
]

log = logging.getLogger("vcnav")

EPISODES = "episodes.jsonl"
RUN_FILE = "run.json"
#: The files a run writes beside ``episodes.jsonl`` and ``run.json``
#: (:func:`~vcnav_perception.batch.montecarlo_report.write_report`'s): in a folder without a
#: ``run.json`` they are another command's, and a run there is refused rather than write over
#: them.
REPORT_FILES = ("report.md", "stats.json", "success_by_knob.png", "min_clearance.png")


# ----------------------------------------------------------------------------- overrides
@dataclass(frozen=True)
class Override:
    """A scenario parameter a run can vary (``--sweep NAME=v1,v2``).

    ``parse`` turns one value's text into its value (:class:`InputError` naming the field),
    ``apply`` makes the scenario with it, ``scan_only``: it matters only to planners that scan
    the cones; ``plugin``: only to that planner (or to runs on that perception backend).
    """

    name: str
    parse: Callable[[str], Any]
    apply: Callable[[Scenario, Any], Scenario]
    scan_only: bool = True
    plugin: str | None = None
    help: str = ""

    def relevant(self, planner: str, uses_scan: bool, perception: str | None) -> bool:
        if self.plugin is not None:
            return self.plugin in (planner, perception)
        return uses_scan or not self.scan_only


def _number(name: str, *, minimum: float = 0.0, integer: bool = False) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise InputError(f"{name} must be a number, got {text!r}", field="--sweep") from None
        if not value >= minimum:
            raise InputError(f"{name} must be >= {minimum}, got {text}", field="--sweep")
        return value

    return parse


def _angles(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(":"))
    except ValueError:
        raise InputError(
            f"half_angles values are degrees joined by ':' (5:10:15:20), got {text!r}",
            field="--sweep",
        ) from None


def _overriding(key: str) -> Callable[[Scenario, Any], Scenario]:
    def apply(scenario: Scenario, value: Any) -> Scenario:
        return scenario.with_overrides(**{key: value})

    return apply


def _prediction(text: str) -> str:
    if text not in PREDICTIONS:
        raise InputError(f"prediction {one_of(PREDICTIONS, text)}", field="--sweep")
    return text


def _predicting(scenario: Scenario, value: Any) -> Scenario:
    # checked against the backend each run flies on (build_perception), not the file's mode
    return replace(scenario, perception=replace(scenario.perception, prediction=value))


#: Built-in sweepable parameters; ``<plugin>.<param>`` (``wsg.margin``, ``yab.bearing_deg``)
#: names any registered planner's or perception backend's parameter.
OVERRIDES: dict[str, Override] = {
    o.name: o
    for o in (
        Override("clearance", _number("clearance"), _overriding("clearance"), help="rho [m]"),
        Override("cone_height", _number("cone_height"), _overriding("cone_height"), help="h [m]"),
        Override("half_angles", _angles, _overriding("half_angles_deg"), help="deg, 5:10:15:20"),
        Override(
            "boundaries", _number("boundaries", minimum=3, integer=True), _overriding("boundaries")
        ),
        Override("prediction", _prediction, _predicting, help="none | oracle | tracked"),
    )
}


def _plugin_override(name: str) -> Override:
    plugin_name, _, param_name = name.partition(".")
    for registry, section in ((planners, "planner"), (perceptions, "perception")):
        if plugin_name in registry:
            plugin = registry[plugin_name]
            param = next((p for p in plugin.params if p.name == param_name), None)
            if param is None:
                known = ", ".join(f"{plugin_name}.{p.name}" for p in plugin.params) or "none"
                raise InputError(
                    f"{plugin_name} has no parameter {param_name!r} (known: {known})",
                    field="--sweep",
                )

            def parse(text: str, param: Any = param) -> Any:
                value: Any = text
                if param.kind in ("number", "integer"):
                    value = _number(name, minimum=-float("inf"), integer=param.kind == "integer")(
                        text
                    )
                elif param.kind == "boolean":
                    value = {"true": True, "false": False}.get(text.lower(), text)
                try:
                    return param.check(value)
                except InputError as exc:
                    raise InputError(f"{name}: {exc.reason}", field="--sweep") from None

            def apply(scenario: Scenario, value: Any, section: str = section) -> Scenario:
                config = getattr(scenario, section)
                params = {k: dict(v) for k, v in config.params.items()}
                params.setdefault(plugin_name, {})[param_name] = value
                return replace(scenario, **{section: replace(config, params=params)})

            return Override(name, parse, apply, scan_only=False, plugin=plugin_name)
    raise InputError(
        f"unknown parameter {name!r}; use one of {', '.join(OVERRIDES)} or <planner>.<param> "
        "(e.g. wsg.margin)",
        field="--sweep",
    )


def override(name: str) -> Override:
    """The sweepable parameter ``name`` (:data:`OVERRIDES`, or ``plugin.param``)."""
    return OVERRIDES[name] if name in OVERRIDES else _plugin_override(name)


def parse_sweep(text: str) -> tuple[str, tuple[Any, ...]]:
    """``PARAM=v1,v2,...`` as ``(PARAM, values)``, each value checked."""
    name, sep, values = text.partition("=")
    parts = [v.strip() for v in values.split(",") if v.strip()]
    if not sep or not name.strip() or not parts:
        raise InputError(f"must be PARAM=v1,v2,..., got {text!r}", field="--sweep")
    o = override(name.strip())
    parsed = tuple(o.parse(v) for v in parts)
    if len(set(parsed)) != len(parsed):
        raise InputError(f"{o.name} has repeated values", field="--sweep")
    return o.name, parsed


@dataclass(frozen=True)
class Variant:
    """A set of overrides applied to an episode's scenario (empty: the ``default``)."""

    values: tuple[tuple[str, Any], ...] = ()

    @property
    def name(self) -> str:
        if not self.values:
            return "default"
        return ",".join(
            f"{k}={':'.join(map(str, v)) if isinstance(v, tuple) else v}" for k, v in self.values
        )

    def apply(self, scenario: Scenario) -> Scenario:
        for key, value in self.values:
            scenario = override(key).apply(scenario, value)
        return scenario


@dataclass(frozen=True)
class RunSpec:
    """What flies an episode: planner, perception (``None``: the planner scans nothing) and
    variant."""

    planner: str
    perception: str | None
    variant: Variant


@dataclass(frozen=True)
class EpisodeTask:
    """One episode with the runs of it still to do (``(key, spec)`` pairs)."""

    index: int
    seed: int
    name: str
    config: GeneratorConfig
    runs: tuple[tuple[str, RunSpec], ...]


def _line(task: EpisodeTask, key: str, spec: RunSpec, **fields: Any) -> dict[str, Any]:
    return {
        "key": key,
        "episode": task.index,
        "seed": task.seed,
        "planner": spec.planner,
        "perception": spec.perception or COVERING_SPHERES,
        "variant": dict(spec.variant.values),
        "variant_name": spec.variant.name,
        **fields,
    }


def _error(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" ({Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}{where}"


def run_episode(task: EpisodeTask) -> list[dict[str, Any]]:
    """Fly every run of an episode (a worker's task): one line per run, an error recorded
    in its line instead of raised."""
    logger = logging.getLogger("vcnav")
    level = logger.level
    logger.setLevel(logging.ERROR)  # collisions and fallbacks are counted, not logged
    lines: list[dict[str, Any]] = []
    try:
        t0 = time.perf_counter()
        try:
            generated = generate_scenario(task.seed, task.config, name=task.name)
            scenario = generated.scenario()
            digest = generated.digest
            knobs = {
                k: getattr(generated.knobs, k) for k in type(generated.knobs).__dataclass_fields__
            }
        except Exception as exc:  # every run of the episode fails the same way
            error = _error(exc)
            build = time.perf_counter() - t0
            return [
                _line(task, k, s, error=error, timing={"wall_s": round(build, 4)})
                for k, s in task.runs
            ]
        build = time.perf_counter() - t0
        for key, spec in task.runs:
            t1, c1 = time.perf_counter(), time.process_time()
            try:
                result = simulate(spec.variant.apply(scenario), spec.planner, spec.perception)
                summary = dict(result.summary)
                timing_ms = summary.pop("timing_ms")
                line = _line(
                    task, key, spec, **summary, knobs=knobs, scenario_sha256=digest, error=None
                )
                line["timing"] = {
                    "wall_s": round(time.perf_counter() - t1, 4),
                    "cpu_s": round(time.process_time() - c1, 4),  # all of this process's threads
                    "build_s": round(build, 4),
                    "timing_ms": timing_ms,
                }
            except Exception as exc:
                line = _line(
                    task, key, spec, knobs=knobs, scenario_sha256=digest, error=_error(exc)
                )
                line["timing"] = {"wall_s": round(time.perf_counter() - t1, 4)}
            lines.append(line)
    finally:
        logger.setLevel(level)
    return lines


# ----------------------------------------------------------------------------- the run
@dataclass(frozen=True)
class MonteCarloRun:
    """A run's parameters (``run.json``) and the runs each episode gets."""

    seed: int
    planners: tuple[str, ...]
    perceptions: tuple[str, ...]
    sweeps: tuple[tuple[str, tuple[Any, ...]], ...]
    config: GeneratorConfig
    specs: tuple[RunSpec, ...]

    def describe(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "planners": list(self.planners),
            "perceptions": list(self.perceptions),
            "sweeps": {k: list(v) for k, v in self.sweeps},
            "generator": self.config.describe(),
        }

    def inputs(
        self, index: int, spec: RunSpec, generator: Any = None, seed: int | None = None
    ) -> dict[str, Any]:
        """What one run's key is made of (:func:`~vcnav_perception.batch.resume.run_key`);
        ``generator`` stands for ``config.describe()`` and ``seed`` for the episode's seed
        when given."""
        return {
            "generator": self.config.describe() if generator is None else generator,
            "episode": index,
            "episode_seed": episode_seed(self.seed, index) if seed is None else seed,
            "planner": spec.planner,
            "perception": spec.perception,
            "variant": [[k, v] for k, v in spec.variant.values],
        }

    @functools.cached_property
    def _generator_json(self) -> str:
        return canonical_json(self.config.describe())

    def key(self, index: int, spec: RunSpec, seed: int | None = None) -> str:
        """``run_key(self.inputs(index, spec))``, with the generator's canonical JSON (the
        same in every key, and most of its text) made once per run; ``seed``: the episode's
        seed, when the caller has it."""
        inputs = self.inputs(index, spec, _GENERATOR_MARK, seed)
        text = canonical_json({"inputs": inputs, "package": __version__})
        text = text.replace(json.dumps(_GENERATOR_MARK), self._generator_json, 1)
        return hashlib.sha256(text.encode()).hexdigest()[:24]


#: Stands for the generator in a key's text until its JSON is put in (no name holds NUL).
_GENERATOR_MARK = "\x00generator\x00"


def plan_runs(
    planner_names: Sequence[str],
    perception_names: Sequence[str],
    sweeps: Sequence[tuple[str, Sequence[Any]]],
    seed: int,
    config: GeneratorConfig,
) -> MonteCarloRun:
    """Check the names and sweeps on episode 0 (every variant built with every planner) and
    list the runs: each planner with each perception it can use and each combination of the
    sweeps that matter to it."""
    if not planner_names:
        raise InputError("needs at least one planner", field="--planners")
    if not perception_names:
        raise InputError("needs at least one perception backend", field="--perception")
    for name in planner_names:
        planners.lookup(name, field="--planners")
    for name in perception_names:
        perceptions.lookup(name, field="--perception")
    names = [name for name, _ in sweeps]
    if len(set(names)) != len(names):
        raise InputError("the same parameter is swept twice", field="--sweep")
    sample = generate_scenario(episode_seed(seed, 0), config, name=episode_name(seed, 0)).scenario()
    specs: list[RunSpec] = []
    for planner in planner_names:
        uses_scan = planner_uses_scan(sample, planner)
        for perception in perception_names if uses_scan else (None,):
            mine = [
                (n, v) for n, v in sweeps if override(n).relevant(planner, uses_scan, perception)
            ]
            for combo in itertools.product(*(v for _, v in mine)):
                variant = Variant(tuple(sorted(zip((n for n, _ in mine), combo, strict=True))))
                scenario = variant.apply(sample)  # checks the values against the scenario
                if uses_scan:
                    build_perception(scenario, perception)
                build_planner(scenario, planner)
                spec = RunSpec(planner, perception, variant)
                if spec not in specs:
                    specs.append(spec)
    return MonteCarloRun(
        seed,
        tuple(planner_names),
        tuple(perception_names),
        tuple((n, tuple(v)) for n, v in sweeps),
        config,
        tuple(specs),
    )


def _read_run_file(path: Path) -> dict[str, Any]:
    """A folder's ``run.json``: a JSON object whose ``files`` (if any) is a list of names of
    files directly in the folder (what :func:`write_run_file` writes); anything else is
    refused naming the entry, so an overwrite never deletes a path it was handed."""
    import json
    import stat

    try:
        is_link = stat.S_ISLNK(path.lstat().st_mode)
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", file=path) from None
    if is_link:  # said before reading: InputError is a ValueError, the reader's catch below
        raise InputError("is a symbolic link; a run's own run.json never is", file=path)
    try:
        previous = json.loads(path.read_bytes().decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise InputError("is not JSON (UTF-8)", file=path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", file=path) from None
    if not isinstance(previous, dict):
        raise InputError(f"must be a JSON object, got {shown(previous)}", file=path)
    files = previous.get("files", [])
    if not isinstance(files, list):
        raise InputError(f"must be a list of file names, got {shown(files)}", file=path,
                         field="files")  # fmt: skip
    for i, name in enumerate(files):
        if not isinstance(name, str) or not _OWN_NAME.fullmatch(name):
            raise InputError(
                f"must name a file directly in this folder, got {shown(name)}; this run.json "
                "was not written by vcnav montecarlo: remove it or choose another --out",
                file=path,
                field=f"files[{i}]",
            )
    return previous


#: What a run's ``run.json`` may list in ``files``: a plain name in the folder.
_OWN_NAME = re.compile(r"[^\W_][\w.+-]{0,127}")


def _prepare_folder(
    folder: OutputFolder, plan: MonteCarloRun, *, resume: bool, overwrite: bool
) -> None:
    run_file = folder.path(RUN_FILE)
    if not (run_file.exists() or run_file.is_symlink()):
        if folder.path(EPISODES).exists():
            raise InputError(
                f"holds {EPISODES} without {RUN_FILE}; choose another --out", file=folder.root
            )
        # what is there is another command's output (accuracy, sequence, demo, ...)
        entries = sorted(p.name for p in folder.root.iterdir() if p.name != MADE_BY)
        if resume and entries:
            shown_ = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
            raise InputError(
                f"holds no Monte Carlo run to resume (no {RUN_FILE}) but another command's "
                f"files ({shown_}); choose another --out",
                file=folder.root,
            )
        theirs = [n for n in REPORT_FILES if n in entries]
        if theirs and not overwrite:  # never written over unless told
            raise InputError(
                f"holds no Monte Carlo run (no {RUN_FILE}) but {', '.join(theirs)}, which a "
                "run would write over: another command's output; choose another --out",
                file=folder.root,
            )
        return
    previous = _read_run_file(run_file)
    if overwrite:
        # only what the run recorded, each a plain name checked inside the folder
        for name in [*previous.get("files", []), EPISODES, RUN_FILE]:
            folder.unlink(name)
        return
    if not resume:
        raise InputError(
            "holds a Monte Carlo run; pass --resume to continue it or --overwrite to start over",
            file=folder.root,
        )
    check_resumed(
        previous, plan.describe(), file=run_file,
        hint="use the same parameters (only --episodes may change) or another --out",
    )  # fmt: skip


def _resumable_lines(
    episodes: JsonLines, keys: dict[str, tuple[int, Any]]
) -> dict[str, dict[str, Any]]:
    """The finished lines by key (``keys``: this run's keys and their episode index);
    rewrites the file when it holds lines to drop (errors, a torn tail, a second line of a
    key, a line that is not what this run writes)."""
    lines = episodes.read()  # first: it refuses what is not a regular file
    raw = episodes.path.read_bytes() if episodes.path.exists() else b""
    good: dict[str, dict[str, Any]] = {}
    dropped = 0
    for line in lines:
        key = line.get("key")
        if isinstance(key, str) and line.get("error") is None and key not in good:
            if key in keys and not _complete_line(line, keys[key][0]):
                dropped += 1
                continue
            good[key] = line
    if dropped:
        log.warning(
            "%s: %d line(s) lack this run's fields (episode, planner, outcome, knobs); they are "
            "dropped and flown again",
            episodes.path,
            dropped,
        )
    if len(good) != len(lines) or (raw and not raw.endswith(b"\n")):
        episodes.rewrite(good.values())
    return good


#: The outcomes a finished line may carry.
_OUTCOMES = frozenset({"reached", "collided", "trapped", "timeout"})


def _complete_line(line: dict[str, Any], episode: int) -> bool:
    """Whether a finished line is one this run could have written for ``episode``: what the
    report reads, of the types it has (an edited line may not: ``collided: "yes"``, a NaN
    clearance, an episode index the key does not belong to)."""
    numbers_finite = all(math.isfinite(v) for v in line.values() if isinstance(v, float))
    return (
        type(line.get("episode")) is int
        and line["episode"] == episode
        and all(isinstance(line.get(k), str) for k in ("planner", "perception", "variant_name"))
        and line.get("outcome") in _OUTCOMES
        and isinstance(line.get("knobs"), dict)
        and all(isinstance(line.get(k), bool) for k in ("reached", "collided"))
        and numbers_finite
    )


def run_montecarlo(
    out_dir: str | Path | OutputFolder,
    *,
    episodes: int,
    planners: Sequence[str],
    perceptions: Sequence[str] = ("rays",),
    seed: int = 0,
    sweeps: Sequence[tuple[str, Sequence[Any]]] = (),
    config: GeneratorConfig | None = None,
    workers: int = 1,
    backend: str = "pool",
    address: str | None = None,
    threads: Threads | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: ProgressMode = None,
    report: bool = True,
) -> list[dict[str, Any]]:
    """Fly ``episodes`` random episodes with every run (module docstring); write
    ``DIR/episodes.jsonl``, ``DIR/run.json`` and (``report``) the report.

    Parameters
    ----------
    progress : bool or {'bar', 'lines'} or None
        Progress over the episodes (:class:`~vcnav_perception._shared.progress.Progress`):
        ``True``/``'bar'`` a tqdm bar, ``'lines'`` a line every few seconds, ``None`` or
        ``False`` silent.

    Returns
    -------
    list of dict
        The lines of this run's episodes (``0 .. episodes - 1``), in episode, then run order.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise InputError(f"must be an integer >= 1, got {episodes!r}", field="--episodes")
    check_at_most(episodes, LIMITS.episodes, what="episodes", field="--episodes")
    check_seed(seed, field="--seed")
    config = config or GeneratorConfig()
    folder = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir, field="--out")
    out = folder.root
    plan = plan_runs(planners, perceptions, sweeps, seed, config)
    with folder_lock(out, wait=False):  # a run is long: refuse, do not wait
        _prepare_folder(folder, plan, resume=resume, overwrite=overwrite)
        episodes_file = JsonLines(folder.path(EPISODES))
        runs = []
        for i in range(episodes):
            seed_i = episode_seed(seed, i)
            runs.append([(plan.key(i, s, seed_i), s) for s in plan.specs])
        keys = {k: (i, s) for i, episode in enumerate(runs) for k, s in episode}
        done = _resumable_lines(episodes_file, keys) if resume else {}
        tasks = []
        for i in range(episodes):
            todo = tuple((k, s) for k, s in runs[i] if k not in done)
            if todo:
                tasks.append(
                    EpisodeTask(i, episode_seed(seed, i), episode_name(seed, i), config, todo)
                )
        files = list(REPORT_FILES[:2])  # report.md, stats.json; the figures once drawn
        write_run_file(out, plan, episodes, files)
        bar = Progress(len(tasks), "montecarlo", mode=progress, unit="episode")
        try:
            for index, lines, error in run_tasks(
                run_episode,
                tasks,
                workers=workers,
                backend=backend,
                address=address,
                threads=threads,
            ):
                if error is not None:  # the worker died: the episode's runs get the error
                    task = tasks[index]
                    lines = [_line(task, k, s, error=error, timing={}) for k, s in task.runs]
                episodes_file.append(*lines)  # the episode's lines in one write
                done.update((line["key"], line) for line in lines)
                bar.update()
        finally:
            episodes_file.close()
            bar.close()
        ordered = [done[k] for k in keys if k in done]
        if report:
            # deferred: matplotlib: loaded only when the report is drawn
            from .montecarlo_report import write_report

            written = write_report(out, ordered, plan.describe())
            write_run_file(out, plan, episodes, sorted({*files, *(p.name for p in written)}))
        return ordered


def write_run_file(out: Path, plan: MonteCarloRun, episodes: int, files: Sequence[str]) -> None:
    """``run.json``: the parameters, the episode count and the files the run owns."""
    data = {**plan.describe(), "episodes": episodes, "files": list(files)}
    atomic_write_text(out / RUN_FILE, canonical_json(data) + "\n")
