"""Pipeline files: several jobs in one YAML file, run by ``vcnav run``.

::

    name: paper-figures
    out: vcnav-out/paper          # default output directory (``--out`` overrides)
    jobs:
      - compare:                  # planners side by side (see vcnav_perception.batch.compare)
          scenarios: [fig08_single, fig09_moving, "crossing/*"]   # names, paths or globs
          planners: [vcone, vcone-modified]
          perception: rays        # optional; default each scenario's
          prediction: oracle      # optional: none | oracle | tracked (perception.prediction)
          clearance: 0.25         # optional cone/perception overrides
          wsg: {margin: 0.25}     # optional baseline parameters (also yab: {...})
          out: figs-8-9           # optional subdirectory
      - simulate: {scenario: fig08_single, planner: vcone, perception: spheres}
      - sequence:                 # a recorded depth sequence (vcnav_perception.sequences.job)
          path: ../data/sequences/fig08_single_depth
          scenario: fig08_single  # optional; any key of `vcnav sequence` (flags with _)
          out: replay
      - accuracy:                 # perception accuracy (see vcnav_perception.evaluation.accuracy)
          source: fig10_crowd_a   # a scenario (exact reference) or a recorded sequence (TSDF)
          every: 5                # score every 5th state of the flight
          sensors: [none, kinect_v1, d435+dropout:0.05]
          noise_scales: [0.5, 1, 2]
          filters: [none, median, inpaint+median]
          closed_loop: {scenarios: [fig08_single], planners: [vcone], seeds: [0, 1]}
          # optional: reference (exact|tsdf), planner (flown), seed, voxel_size and
          # max_depth (TSDF), cone/clearance overrides as for compare, out, workers
          # (processes); for a recording (a folder, bag, depth image or glob) the reading keys
          # of vcnav accuracy (format, intrinsics, depth_scale, zero, poses, pose_tolerance,
          # topic) and unknown

Scenario paths (and glob patterns) are relative to the pipeline file, then to the built-in
scenarios (``crossing/*`` is the crossing family); a sequence's input paths (``path``,
``intrinsics``, ``poses``) relative to the pipeline file when they exist there; its output
files (``video``, ``rerun``) inside the job's ``out`` folder. ``vcnav run --resume`` continues
every job where it stopped (a ``sequence`` job's own ``resume``/``overwrite`` keys win); a
plain ``vcnav run`` starts each job again. Two jobs may not share an
output folder (nor one lie inside another's): the pipeline is refused, naming both.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

from .._shared.config import Fields, read_yaml
from .._shared.errors import InputError
from .._shared.files import OutputFolder, check_relative_dir
from .._shared.progress import ProgressMode
from .._shared.resources import resolve, resolve_all
from ..evaluation.accuracy import (
    EVERY,
    REFERENCES,
    AccuracyJob,
    closed_loop_from_fields,
    make_source,
    recorded_sequence,
    recording_source,
    sweep_from_fields,
)
from ..evaluation.reference import TSDFConfig
from ..output.report import format_table
from ..prediction.moving_spheres import PREDICTIONS
from ..registry import (
    PAPER_PLANNERS,
    Registry,
    check_prediction,
    perceptions,
    planners,
    vision_cone_planners,
)
from ..scenario import Scenario, load_scenario
from ..sequences.base import ReadOptions
from ..sequences.job import sequence_job
from ..sequences.readers import SEQUENCE_FORMATS
from ..vision.cones import VisionCones
from ..vision.scan import UNKNOWN_POLICIES
from .compare import check_unique_names, run_comparison, run_one

__all__ = ["JOB_TYPES", "run_pipeline"]


def _scenario(f: Fields, key: str, spec: Any, base_dir: Path) -> Scenario:
    if not isinstance(spec, str):
        raise f.error(key, f"must be a scenario name or path, got {spec!r}")
    try:
        path = resolve("scenario", spec, base_dir=base_dir)
    except InputError as exc:
        raise f.error(key, exc.reason) from None
    return load_scenario(path)


def _scenarios(f: Fields, key: str, specs: list[Any], base_dir: Path) -> list[Scenario]:
    """Every scenario of a list of names, paths and glob patterns (in order)."""
    out = []
    for i, spec in enumerate(specs):
        if not isinstance(spec, str):
            raise f.error(f"{key}[{i}]", f"must be a scenario name, path or pattern, got {spec!r}")
        try:
            paths = resolve_all("scenario", spec, base_dir=base_dir)
        except InputError as exc:
            raise f.error(f"{key}[{i}]", exc.reason) from None
        out += [load_scenario(p) for p in paths]
    return out


def _cone_keys(
    f: Fields,
) -> tuple[float | None, tuple[float, ...] | None, int | None, float | None]:
    """A job's cone and clearance overrides (``cone_height``, ``half_angles_deg``,
    ``boundaries``, ``clearance``; ``None``: not given)."""
    half = f.numbers("half_angles_deg", None) if f.has("half_angles_deg") else None
    height = f.number("cone_height", None, exclusive_minimum=0.0)
    boundaries = f.number("boundaries", None, integer=True, minimum=3)
    return height, half, boundaries, f.number("clearance", None, minimum=0.0)


def _overrides(f: Fields, scenario: Scenario) -> Scenario:
    height, half, boundaries, clearance = _cone_keys(f)
    out = scenario.with_overrides(
        cone_height=height,
        half_angles_deg=half,
        boundaries=boundaries,
        clearance=clearance,
        prediction=f.string("prediction", None, choices=PREDICTIONS),
        duration=f.number("duration", None, exclusive_minimum=0.0),
    )
    return replace(
        out,
        planner=replace(out.planner, params=_params(f, planners, out.planner.params)),
        perception=replace(out.perception, params=_params(f, perceptions, out.perception.params)),
    )


def _params(
    f: Fields, registry: Registry, given: dict[str, dict[str, Any]]
) -> dict[str, dict[str, Any]]:
    """The scenario's plug-in parameters updated by the job's sections named after plug-ins
    (``wsg: {margin: 0.25}``), each validated by its plug-in."""
    out = {name: dict(values) for name, values in given.items()}
    for key in f.data:
        if isinstance(key, str) and key in registry:
            section = f.section(key)
            values = registry[key].validate(section.data, file=f.file, path=section.path)
            out[key] = {**out.get(key, {}), **values}
    return out


def _overridden(f: Fields, key: str, scenario: Scenario, perception: str | None) -> Scenario:
    """``scenario`` with the job's overrides, its prediction checked against the backend
    the job flies it on (``perception``, else the scenario's)."""
    out = f.convert(key, lambda: _overrides(f, scenario))
    mode = perception or out.perception.mode
    prediction = out.perception.prediction_for(mode)
    f.convert("prediction", lambda: check_prediction(prediction, mode, field="prediction"))
    return out


@dataclass(frozen=True)
class JobContext:
    """Where a job sits: the pipeline's name, its file's folder (relative paths), its output
    folder, and the job's number (1-based, for default output names)."""

    pipeline: str
    base_dir: Path
    out_dir: Path
    index: int
    #: Keep finished runs (``vcnav run --resume``), and how to run flights in parallel
    #: (:func:`~vcnav_perception.batch.executor.run_tasks` keywords).
    resume: bool = False
    executor: dict[str, Any] = field(default_factory=dict)
    #: Draw figures (``vcnav run --no-plots``: none, and no matplotlib imported).
    plots: bool = True

    def out(self, g: Fields, name: str) -> Path:
        """The job's output folder: its ``out``, a relative folder inside the pipeline's
        (default ``job<i>-<name>``)."""
        default = f"job{self.index}-{name}"
        return self.out_dir / check_relative_dir(
            g.string("out", default), field=g.key_path("out"), file=g.file
        )


@dataclass(frozen=True, eq=False)
class Job:
    """A validated job: its output folder and how to run it (``run(progress)`` returns the
    run summaries it made, for the pipeline's tables; none for jobs that fly nothing)."""

    kind: str
    out: Path
    run: Callable[[ProgressMode], list[dict[str, Any]]]


def _compare_job(g: Fields, ctx: JobContext) -> Job:
    specs = g.raw("scenarios")
    if not isinstance(specs, list) or not specs:
        raise g.error("scenarios", "must be a non-empty list")
    scenarios = _scenarios(g, "scenarios", specs, ctx.base_dir)
    names = g.raw("planners", list(PAPER_PLANNERS))
    if not isinstance(names, list) or not names or not all(p in planners for p in names):
        raise g.error("planners", f"must be a list of {', '.join(planners.names())}")
    g.convert("scenarios", lambda: check_unique_names(scenarios))
    perception = g.string("perception", None, choices=perceptions.names())
    overridden = [_overridden(g, "scenarios", s, perception) for s in scenarios]
    plots = g.boolean("run_plots", True) and ctx.plots
    out = ctx.out(g, "compare")

    def run(progress: ProgressMode) -> list[dict[str, Any]]:
        return run_comparison(
            overridden, names, out, perception=perception, run_plots=plots, progress=progress,
            title=f"{ctx.pipeline}: job {ctx.index}", resume=ctx.resume, figures=ctx.plots,
            **ctx.executor,
        )  # fmt: skip

    return Job("compare", out, run)


def _simulate_job(g: Fields, ctx: JobContext) -> Job:
    planner = g.string("planner", None, choices=planners.names())
    perception = g.string("perception", None, choices=perceptions.names())
    scenario = _scenario(g, "scenario", g.raw("scenario"), ctx.base_dir)
    scenario = _overridden(g, "scenario", scenario, perception)
    out = ctx.out(g, scenario.name)

    def run(progress: ProgressMode) -> list[dict[str, Any]]:
        return [
            run_one(scenario, planner, perception, out, plots=ctx.plots, progress=progress,
                    resume=ctx.resume)
        ]  # fmt: skip

    return Job("simulate", out, run)


def _sequence_job(g: Fields, ctx: JobContext) -> Job:
    values = {key: g.raw(key, None) for key in map(str, g.data)}
    values["out"] = str(ctx.out(g, "sequence"))
    if values.get("resume") is None and values.get("overwrite") is None:
        # as the other jobs: `vcnav run --resume` continues it, a plain run starts it again
        values["resume"], values["overwrite"] = ctx.resume, not ctx.resume
    if not ctx.plots:
        values["plots"] = False

    def in_job(make: Any) -> Any:
        """``make()``; an error naming a file that is not there (a mistyped ``poses``,
        ``rerun``) names this job's key instead, and one without a file the key too."""
        try:
            return g.convert("path", make)
        except InputError as exc:
            if exc.file is None or Path(exc.file).exists() or exc.file == g.file:
                raise
            keys = [k for k, v in values.items() if isinstance(v, str) and v and v in exc.file]
            raise g.error(keys[0] if keys else "path", f"{exc.file}: {exc.reason}") from exc

    job = in_job(partial(sequence_job, values, base_dir=ctx.base_dir))

    def run(progress: ProgressMode) -> list[dict[str, Any]]:
        # errors found while running (a frame list, a pose file) name the file and this job
        summary = in_job(lambda: job.run(progress=progress, report=print)).summary
        modes = ", ".join(f"{n} {m}" for m, n in summary["modes"].items() if n)
        print(f"{summary['frames']} frames: {modes}")
        return []

    return Job("sequence", job.out, run)


def _accuracy_job(g: Fields, ctx: JobContext) -> Job:
    spec = g.raw("source")
    recording = recorded_sequence(spec, ctx.base_dir)
    tsdf = g.convert(
        "voxel_size",
        lambda: TSDFConfig(
            voxel_size=g.number("voxel_size", TSDFConfig.voxel_size),
            max_depth=g.number("max_depth", TSDFConfig.max_depth),
        ),
    )
    reference = g.string("reference", None, choices=REFERENCES)
    every = g.number("every", EVERY, integer=True, minimum=1)
    planner = g.string("planner", None, choices=vision_cone_planners())
    scenario = None
    sweep = sweep_from_fields(g)
    if recording is not None:  # a recorded sequence: a folder, a bag, depth images, a glob
        cones, clearance = _recording_cones(g)
        read = _read_options(g, ctx.base_dir)
        fmt = g.string("format", "auto", choices=("auto", *SEQUENCE_FORMATS))
        unknown = g.string("unknown", None, choices=UNKNOWN_POLICIES)
        source, sweep = g.convert(
            "source",
            lambda: recording_source(
                recording, sweep, reference, cones=cones, clearance=clearance, tsdf=tsdf,
                format=fmt, read=read, unknown=unknown,
            ),
        )  # fmt: skip
    else:
        scenario = _overridden(g, "source", _scenario(g, "source", spec, ctx.base_dir), "depth")
        source = g.convert(
            "source",
            lambda: make_source(scenario, reference, every=every, planner=planner, tsdf=tsdf),
        )
    closed = None
    if g.has("closed_loop"):
        c = g.section("closed_loop")
        specs = c.raw("scenarios", [spec] if scenario is not None else None)
        if not isinstance(specs, list) or not specs:
            raise c.error("scenarios", "must be a non-empty list of scenarios")
        flown = [
            _overridden(g, "closed_loop", _scenario(c, f"scenarios[{i}]", s, ctx.base_dir), "depth")
            for i, s in enumerate(specs)
        ]
        closed = closed_loop_from_fields(c, flown, sweep)
        c.finish()
    job = AccuracyJob(source, sweep, ctx.out(g, "accuracy"), closed)
    workers = g.number("workers", 1, integer=True, minimum=1)

    def run(progress: ProgressMode) -> list[dict[str, Any]]:
        if not ctx.plots:
            print(f"note: job {ctx.index} (accuracy) draws its report's figures even with "
                  "--no-plots", file=sys.stderr)  # fmt: skip
        print(f"wrote {job.run(resume=ctx.resume, progress=progress, workers=workers)}")
        return []

    return Job("accuracy", job.out, run)


def _recording_cones(g: Fields) -> tuple[VisionCones, float | None]:
    """The cones and clearance a recorded sequence is scanned with (``cone_height``,
    ``half_angles_deg``, ``boundaries``, ``clearance``; default the simulation's)."""
    height, half, boundaries, clearance = _cone_keys(g)
    cones = g.convert(
        "half_angles_deg",
        lambda: VisionCones().with_overrides(
            height=height, half_angles_deg=half, boundaries=boundaries
        ),
    )
    return cones, clearance


def _read_options(g: Fields, base_dir: Path) -> ReadOptions:
    """How a recorded sequence is read (``intrinsics``, ``depth_scale``, ``zero``, ``poses``,
    ``pose_tolerance``, ``topic``: the reading flags of ``vcnav accuracy``); files relative
    to the pipeline's folder."""

    def where(key: str) -> str | None:
        text = g.string(key, None)
        if text is None or Path(text).is_absolute() or not (base_dir / text).exists():
            return text
        return str(base_dir / text)

    intrinsics, poses = where("intrinsics"), where("poses")
    depth_scale = g.number("depth_scale", None, exclusive_minimum=0.0)
    zero = g.string("zero", None)
    tolerance = g.number("pose_tolerance", ReadOptions.pose_tolerance, minimum=0.0)
    topic = g.string("topic", None)
    return g.convert(
        "depth_scale",
        lambda: ReadOptions(
            intrinsics=intrinsics, depth_scale=depth_scale, zero=zero, poses=poses,
            pose_tolerance=tolerance, topic=topic,
        ),
    )  # fmt: skip


#: Job types by name: each validates its section and returns a :class:`Job`.
JOB_TYPES: dict[str, Callable[[Fields, JobContext], Job]] = {
    "compare": _compare_job,
    "simulate": _simulate_job,
    "sequence": _sequence_job,
    "accuracy": _accuracy_job,
}


def _check_distinct_outs(jobs: list[Job], path: Path) -> None:
    """Refuse two jobs of one output folder, or one inside another's: a fresh job clears
    what its folder held, so they would silently clear (or mix with) each other."""
    import os

    seen: list[tuple[int, Job, Path]] = []
    for i, job in enumerate(jobs, 1):
        where = Path(os.path.normpath(os.path.abspath(job.out)))
        for j, other, there in seen:
            if where == there or where.is_relative_to(there) or there.is_relative_to(where):
                how = "the same output folder" if where == there else "nested output folders"
                raise InputError(
                    f"jobs {j} ({other.kind}) and {i} ({job.kind}) have {how} ({other.out} and "
                    f"{job.out}); give each job its own out",
                    file=path,
                    field=f"jobs[{i - 1}].{job.kind}.out",
                )
        seen.append((i, job, where))


def run_pipeline(
    path: Path,
    *,
    out: Path | None = None,
    progress: ProgressMode = False,
    resume: bool = False,
    plots: bool = True,
    **executor: Any,
) -> list[tuple[str, list[dict[str, Any]]]]:
    """Validate the whole pipeline file (every job), then run its jobs in order.

    ``resume`` keeps each job's finished runs (see
    :func:`~vcnav_perception.batch.compare.run_comparison`); ``executor`` (``workers``, ``backend``,
    ``address``, ``threads``) runs a ``compare`` job's flights in parallel. ``plots=False``
    draws no figures in ``compare``, ``simulate`` and ``sequence`` jobs (an ``accuracy``
    job's report keeps its figures, said on stderr).

    Returns
    -------
    list of (str, list of dict)
        Per job, its output folder's name and the summaries of the runs it flew.
    """
    f = Fields(read_yaml(path), path)
    name = f.string("name", path.stem)
    default_out = Path(f.string("out", f"vcnav-out/{name}"))
    out_dir = out or default_out
    base = path.resolve().parent
    jobs: list[Job] = []
    for jf in f.items("jobs"):
        if len(jf.data) != 1:
            raise InputError(f"each job is one of {', '.join(JOB_TYPES)}", file=path, field=jf.path)
        kind = next(iter(jf.data))
        if kind not in JOB_TYPES:
            raise jf.error(str(kind), f"unknown job type; use one of {', '.join(JOB_TYPES)}")
        g = jf.section(kind, required=True)
        ctx = JobContext(name, base, out_dir, len(jobs) + 1, resume, executor, plots)
        jobs.append(JOB_TYPES[kind](g, ctx))
        g.finish()
    f.finish()
    _check_distinct_outs(jobs, path)
    folder = OutputFolder(out_dir, field="--out" if out is not None else "out")
    folder.claim("run")  # before any job: never into another command's folder

    results: list[tuple[str, list[dict[str, Any]]]] = []
    for i, job in enumerate(jobs, 1):
        # the job's folder made inside the pipeline's, a real folder (no link on the way)
        folder.folder(job.out.relative_to(out_dir), field=f"jobs[{i - 1}].{job.kind}.out")
        print(f"[{i}/{len(jobs)}] {job.kind} -> {job.out}")
        summaries = job.run(progress)
        if summaries:
            print(format_table(summaries), end="")
        results.append((job.out.name, summaries))
    return results
