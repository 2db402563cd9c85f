"""Perception accuracy sweeps: sensor model x preprocessing over the frames of a source.

A source gives :class:`~vcnav_perception.evaluation.reference.Reference` frames: a scenario (the
states of one flight, exact references from the true meshes) or a recorded sequence (a
TSDF reference fused from its own frames). Only the source differs; every frame is then
scored the same way. For every frame, every sensor configuration (a sensor model in its
short form, :func:`~vcnav_perception.camera.sensors.parse_sensor`, times a noise scale) and every
preprocessing (:func:`~vcnav_perception.camera.filters.parse_filter`)::

    depth, camera = sensor(frame.depth, frame.camera, rng)   # one draw per frame and sensor
    depth = preprocessing(depth)
    scan = scan_depth(depth, camera, cones, heading_cam, rho, up_cam=..., unknown=...)
    row = metrics(reference.scan, scan, where=reference.covered)

The random generator of a (frame, sensor, noise scale) is seeded from the run's seed, the
frame index, the sensor's short form and the noise scale: every preprocessing sees the same
noisy image (a paired comparison), and a resumed run draws the same noise as the first.

Files in ``DIR``:

``accuracy.csv``
    One row per frame and configuration (:data:`ACCURACY_COLUMNS`), appended and flushed
    as each is computed (:class:`~vcnav_perception.output.outputs.CsvLog`); ``--resume`` keeps the
    rows there and computes only the missing ones.
``accuracy.json``
    The run's settings (source, reference, seed, cones, clearance, scan options); a resumed
    run must have the same ones.
``report.md``, ``accuracy_vs_noise.png``, ``accuracy_per_frame.png``
    Pooled metrics per configuration, the preprocessing with the lowest false-free rate for
    each sensor model, false-free rate and direction error against the noise scale (one
    line per preprocessing), the per-frame strip (sequences). :func:`write_report` rebuilds
    them from the CSV files.
``closed_loop.csv``
    Flights of the vision-cone planners on the degraded camera (:func:`run_closed_loop`):
    one row per scenario, planner, sensor, preprocessing and seed; the report gives
    success / collision / trapped rates.

Metrics are those of :mod:`vcnav_perception.evaluation.metrics`; pooled over frames, the confusion
counts are summed before the ratios are taken. The direction error in the report is the
mean over the frames where the reference makes the planner avoid (elsewhere the planner
flies to the goal and the chosen direction is not used).
"""

from __future__ import annotations

import json
import logging
import math
import time
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.config import Fields
from .._shared.constants import UAV_RADIUS
from .._shared.errors import InputError, one_of
from .._shared.files import OutputFolder, atomic_write_text
from .._shared.limits import check_seed
from .._shared.progress import Progress, ProgressMode
from .._shared.resumed import check_resumed
from .._shared.textfiles import read_json
from ..camera.filters import DepthFilter, parse_filter
from ..camera.frames import DepthFrame
from ..camera.sensors import AxialNoise, SensorModel, parse_sensor
from ..output.outputs import CsvLog, read_csv_rows, write_json
from ..perception.depth import scan_depth
from ..registry import check_vision_cone_planner, planners
from ..scenario import Scenario
from ..sequences import iter_sequence, open_sequence
from ..sequences.readers import GLOB_CHARACTERS
from ..sequences.scene_depth import DepthSample
from ..simulation import simulate
from ..vision.cones import VisionCones
from ..vision.scan import ConeScan
from .metrics import (
    SWITCHING,
    Confusion,
    boundary_confusion,
    frame_agreement,
    range_error,
    ratio,
)
from .reference import Reference, TSDFConfig, exact_references, flight_states, tsdf_references

__all__ = [
    "ACCURACY_COLUMNS",
    "CLOSED_LOOP_COLUMNS",
    "CLOSED_LOOP_PLANNERS",
    "CLOSED_LOOP_SEEDS",
    "EVERY",
    "REFERENCES",
    "AccuracyJob",
    "ClosedLoop",
    "Configuration",
    "FrameSource",
    "ScanSettings",
    "Sweep",
    "best_preprocessing",
    "closed_loop_from_fields",
    "closed_loop_rates",
    "degraded_scenario",
    "empty_rate_note",
    "make_source",
    "markdown_table",
    "measure",
    "recorded_sequence",
    "recording_source",
    "run_closed_loop",
    "run_sweep",
    "scan_measured",
    "scenario_source",
    "score",
    "sequence_source",
    "summarise",
    "sweep_from_fields",
    "write_report",
]

log = logging.getLogger("vcnav")

#: Columns of ``accuracy.csv``.
ACCURACY_COLUMNS: tuple[str, ...] = (
    "source", "reference", "frame", "t", "sensor", "noise_scale", "filter", "clearance_m",
    "coverage", "pixel_coverage", "valid_pixels", "boundaries", "tp", "fp", "fn", "tn",
    "precision", "recall", "false_free_rate", "agreement", "range_count", "range_bias_m",
    "range_mae_m", "reference_avoids", "measured_avoids", "decision_agrees", "cone_agrees",
    "direction_error_deg", "seconds",
)  # fmt: skip
#: Columns of ``closed_loop.csv``.
CLOSED_LOOP_COLUMNS: tuple[str, ...] = (
    "scenario", "planner", "sensor", "filter", "seed", "outcome", "reached", "collided",
    "trapped", "collisions", "min_clearance_m", "time_to_goal_s", "fallback_steps", "steps",
    "seconds",
)  # fmt: skip
_KEY = ("frame", "sensor", "noise_scale", "filter")
_CLOSED_KEY = ("scenario", "planner", "sensor", "filter", "seed")


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class ScanSettings:
    """How every frame is scanned and judged.

    Attributes
    ----------
    cones : VisionCones
    clearance : float
        ``rho``, m.
    unknown : {'near', 'blocked', 'free'}
        The measured scans' unknown policy (``near``, the default: holes of invalid pixels
        are surfaces at the clearance when the sensor model's minimum range exceeds it).
    sampling : {'bilinear', 'nearest'}
    min_range, max_range : float
        The scan's z-depth limits, m (the camera's, after the sensor model's own).
    switching : {'original', 'modified'}
        The avoid/reach rule the decision agreement is judged by.
    all_free : {'keep-heading', 'run-middle'}
    """

    cones: VisionCones
    clearance: float
    unknown: str = "near"
    sampling: str = "bilinear"
    min_range: float = 0.0
    max_range: float = math.inf
    switching: str = "modified"
    all_free: str = "keep-heading"

    def __post_init__(self) -> None:
        if self.switching not in SWITCHING:
            raise InputError(one_of(SWITCHING, self.switching), field="switching")

    def describe(self) -> dict[str, Any]:
        """The settings as plain values (``accuracy.json``)."""
        return {
            "cones": {
                "height_m": self.cones.height,
                "half_angles_deg": list(self.cones.half_angles_deg),
                "boundaries": self.cones.boundaries,
            },
            "clearance_m": self.clearance,
            "unknown": self.unknown,
            "sampling": self.sampling,
            "min_range_m": self.min_range,
            "max_range_m": self.max_range if math.isfinite(self.max_range) else None,
            "switching": self.switching,
            "all_free": self.all_free,
        }


@dataclass(frozen=True)
class Configuration:
    """One sensor configuration and preprocessing of a sweep."""

    sensor: str
    noise_scale: float | None
    model: SensorModel
    filter: str
    preprocessing: DepthFilter

    def key(self, frame: int) -> tuple[str, str, str, str]:
        return (str(frame), self.sensor, _scale_text(self.noise_scale), self.filter)


def _scale_text(scale: float | None) -> str:
    return "" if scale is None else f"{scale:g}"


@dataclass(frozen=True)
class Sweep:
    """What a sweep varies.

    Attributes
    ----------
    sensors : tuple of str
        Sensor models in their short form (``none``, ``kinect_v1``, ``d435+dropout:0.05``).
    noise_scales : tuple of float
        Multipliers of every sensor's axial noise (sensors without axial noise run once).
    filters : tuple of str
        Preprocessing in its short form (``none``, ``median``, ``inpaint+median``).
    seed : int
        Seed of the sensor models' noise.
    """

    sensors: tuple[str, ...] = ("none",)
    noise_scales: tuple[float, ...] = (1.0,)
    filters: tuple[str, ...] = ("none",)
    seed: int = 0

    def configurations(self) -> list[Configuration]:
        """Every (sensor, noise scale, preprocessing), each parsed once.

        Raises
        ------
        InputError
            A bad sensor or filter (field ``sensors[i]`` / ``filters[i]``), a negative noise
            scale, or an empty list.
        """
        for name in ("sensors", "noise_scales", "filters"):
            if not getattr(self, name):
                raise InputError("needs at least one entry", field=name)
        check_seed(self.seed)
        for i, scale in enumerate(self.noise_scales):
            if not (math.isfinite(scale) and scale >= 0):
                raise InputError(f"must be a number >= 0, got {scale}", field=f"noise_scales[{i}]")
        filters = [
            (text, parse_filter(text, field=f"filters[{i}]")) for i, text in enumerate(self.filters)
        ]
        out: list[Configuration] = []
        for i, text in enumerate(self.sensors):
            base = parse_sensor(text, field=f"sensors[{i}]")
            noisy = any(isinstance(m, AxialNoise) for m in base.models)
            scales: list[float | None] = list(self.noise_scales) if noisy else [None]
            for level in dict.fromkeys(scales):
                model = base if level is None else base.with_noise_scale(level)
                out.extend(Configuration(text, level, model, label, f) for label, f in filters)
        return out


# --------------------------------------------------------------------------- sources
@dataclass(frozen=True)
class FrameSource:
    """Where a sweep's frames and references come from.

    Attributes
    ----------
    name : str
        The scenario's name or the sequence's path (the ``source`` column).
    kind : {'exact', 'tsdf'}
    settings : ScanSettings
    open : callable
        Does the work of getting the frames (a flight, reading, fusing) and returns their
        number and the :class:`Reference` frames (each reference scan computed on first
        use: resumed frames cost little). Sources are cheap to make, so a pipeline can
        check every job before running any.
    details : dict
        What a recorded sequence's reader found (format, intrinsics, depth decoding, pose
        file, ``poses_reorthonormalised``; ``SequenceSource.details()``), written to
        ``accuracy.json`` as ``sequence``; empty for a scenario.
    description : str
        The reader's one line (``SequenceSource.describe()``), for stderr.
    warnings : list of str
        What ``open`` found and left out (a recording's unreadable frames, its frames
        without a pose), said on stderr when found and written to ``accuracy.json`` as
        ``warnings``; filled anew by each call of ``open``.
    """

    name: str
    kind: str
    settings: ScanSettings
    open: Callable[[], tuple[int, Iterator[Reference]]]
    details: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    warnings: list[str] = field(default_factory=list)


def _check_every(every: int) -> int:
    if int(every) != every or every < 1:
        raise InputError(f"must be an integer >= 1, got {every}", field="every")
    return int(every)


def scenario_source(
    scenario: Scenario,
    *,
    every: int = 1,
    planner: str | None = None,
    perception: str | None = None,
    switching: str | None = None,
) -> FrameSource:
    """Exact references at every ``every``-th state of one flight of ``scenario`` (its
    planner and perception unless given; flown when the source is opened).

    ``switching`` (default: the rule the planner flown declares, ``original`` for ``vcone``;
    ``modified`` for a planner that declares none) is the rule the decision agreement is
    judged by.
    """
    stride = _check_every(every)
    name = planner or scenario.planner.name
    cam = scenario.camera
    settings = ScanSettings(
        cones=scenario.cones,
        clearance=scenario.clearance,
        unknown=scenario.perception.unknown,
        sampling=cam.sampling,
        min_range=cam.min_range,
        max_range=cam.max_range,
        switching=switching or planners.lookup(name, field="planner").switching or "modified",
        all_free=scenario.planner.all_free,
    )

    def open_() -> tuple[int, Iterator[Reference]]:
        states = flight_states(scenario, planner=planner, perception=perception)
        count = len(range(0, len(states), stride))
        return count, exact_references(scenario, states, every=stride)

    return FrameSource(scenario.name, "exact", settings, open_)


def _read_sequence(
    path: str | Path, format: str = "auto", read: Any = None
) -> tuple[Callable[[], Iterable[DepthFrame]], Any]:
    """A reader of a recorded sequence (:func:`vcnav_perception.sequences.iter_sequence`
    with its ``format`` and :class:`~vcnav_perception.sequences.ReadOptions` ``read``) and
    the opened :class:`~vcnav_perception.sequences.SequenceSource`; the sequence is opened
    here, so a bad path, layout or pose fails before any work."""
    opened = open_sequence(path, format, read)
    return (lambda: iter_sequence(path, format, options=read)), opened


def sequence_source(
    frames: str | Path | Iterable[DepthFrame] | Callable[[], Iterable[DepthFrame]],
    cones: VisionCones,
    clearance: float,
    *,
    tsdf: TSDFConfig | None = None,
    name: str | None = None,
    unknown: str = "near",
    sampling: str = "bilinear",
    format: str = "auto",
    read: Any = None,
) -> FrameSource:
    """TSDF references of a recorded sequence: a path (read with
    :func:`vcnav_perception.sequences.iter_sequence`, its ``format`` and ``ReadOptions``
    ``read``), the frames, or a function returning them.

    This is the entry point for real recordings: ``run_sweep(sequence_source(frames, cones,
    0.25), Sweep(sensors=("none",), filters=("none", "median")), out)`` scores each raw frame
    (and each preprocessing) against the sequence's TSDF reference where it covers them.
    """
    get: Callable[[], Iterable[DepthFrame]]
    details: dict[str, Any] = {}
    description = ""
    if isinstance(frames, (str, Path)):
        label = str(frames)
        get, opened = _read_sequence(frames, format, read)
        details, description = opened.details(), opened.describe()
    elif callable(frames):
        label, get = name or "frames", frames
    else:
        items = list(frames)
        label, get = name or "frames", lambda: items
    settings = ScanSettings(cones=cones, clearance=clearance, unknown=unknown, sampling=sampling)
    warnings: list[str] = []

    def open_() -> tuple[int, Iterator[Reference]]:
        frames = list(get())
        usable = [f for f in frames if f.valid and f.T_world_cam is not None]
        if not usable:
            raise InputError(
                "has no frame with both a depth image and a pose: the TSDF reference is fused "
                "from posed frames (--poses FILE, --pose-tolerance)",
                file=label,
            )
        warnings[:] = left_out_warnings(frames, label)
        for warning in warnings:
            log.warning("%s", warning)
        refs = tsdf_references(usable, cones, clearance, config=tsdf, sampling=sampling)
        return len(usable), refs

    return FrameSource(name or label, "tsdf", settings, open_, details, description, warnings)


#: How many left-out frames a warning names.
_NAMED = 5


def left_out_warnings(frames: Sequence[DepthFrame], label: str) -> list[str]:
    """What a TSDF sweep over ``frames`` (the sequence ``label``) leaves out, one sentence
    per kind: the frames that could not be read (each with its reason; at most
    :data:`_NAMED` named) and the valid frames without a pose (``--poses``,
    ``--pose-tolerance`` help); empty when every frame is scored."""
    total = len(frames)
    unread = [f for f in frames if not f.valid]
    unposed = [f for f in frames if f.valid and f.T_world_cam is None]
    out = []
    if unread:
        named = "; ".join(
            f"frame {f.index}" + (f" ({f.source})" if f.source else "") + f": {f.error}"
            for f in unread[:_NAMED]
        )
        more = f"; and {len(unread) - _NAMED} more" if len(unread) > _NAMED else ""
        out.append(
            f"{label}: {len(unread)} of {total} frames cannot be read and are left out of the "
            f"scores ({named}{more})"
        )
    if unposed:
        indices = ", ".join(str(f.index) for f in unposed[:_NAMED])
        more = ", ..." if len(unposed) > _NAMED else ""
        out.append(
            f"{label}: {len(unposed)} of {total} frames have no pose and are left out of the "
            f"reference and the scores (frames {indices}{more}): the pose source does not "
            "cover them (--poses, --pose-tolerance)"
        )
    return out


# --------------------------------------------------------------------------- one row
def scan_measured(
    depth: Any,
    camera: Any,
    reference: Reference,
    preprocessing: DepthFilter,
    settings: ScanSettings,
    near_range: float = 0.0,
) -> tuple[ConeScan, float]:
    """The cone scan of a (degraded) depth image of ``reference``'s frame after
    ``preprocessing``, in the reference's cone frame, and the share of its pixels that are
    not invalid (``NaN``) after preprocessing. ``near_range``: the sensor model's minimum
    range, m (read by ``unknown='near'``)."""
    depth = preprocessing.apply(depth)
    scan = scan_depth(
        depth,
        camera,
        settings.cones,
        reference.heading_cam,
        settings.clearance,
        up_cam=reference.up_cam,
        unknown=settings.unknown,
        sampling=settings.sampling,
        min_range=settings.min_range,
        max_range=settings.max_range,
        near_range=near_range,
    )
    return scan, float(np.mean(~np.isnan(depth)))


def measure(
    reference: Reference,
    model: SensorModel,
    preprocessing: DepthFilter,
    settings: ScanSettings,
    rng: np.random.Generator | int,
) -> tuple[ConeScan, float]:
    """:func:`scan_measured` of ``reference``'s frame through the sensor ``model``."""
    depth, camera = model.apply(reference.depth, reference.frame.camera, rng)
    return scan_measured(depth, camera, reference, preprocessing, settings, model.min_range)


def score(reference: Reference, measured: ConeScan, settings: ScanSettings) -> dict[str, Any]:
    """The metric cells of one row (see :mod:`vcnav_perception.evaluation.metrics`)."""
    where = reference.covered
    counts = boundary_confusion(reference.scan, measured, where)
    ranges = range_error(reference.scan, measured, settings.cones, settings.clearance, where)
    frame = frame_agreement(
        reference.scan,
        measured,
        settings.cones,
        where=where,
        goal_direction=reference.goal_cam,
        switching=settings.switching,
        all_free=settings.all_free,
    )
    return {
        "coverage": reference.coverage,
        "pixel_coverage": reference.pixel_coverage,
        "boundaries": counts.total,
        **counts.as_dict(),
        "range_count": ranges.count,
        "range_bias_m": ranges.bias_m,
        "range_mae_m": ranges.mae_m,
        "reference_avoids": int(frame.reference_avoids),
        "measured_avoids": int(frame.measured_avoids),
        "decision_agrees": int(frame.decision_agrees),
        "cone_agrees": int(frame.cone_agrees),
        "direction_error_deg": frame.direction_error_deg,
    }


def _generator(seed: int, frame: int, sensor: str, scale: float | None) -> np.random.Generator:
    """The noise generator of one (frame, sensor, noise scale), independent of run order."""
    words = [int(seed), int(frame), zlib.crc32(sensor.encode())]
    words.append(zlib.crc32(_scale_text(scale).encode()))
    return np.random.default_rng(np.random.SeedSequence(words))


# --------------------------------------------------------------------------- the sweep
def _check_settings(path: Path, settings: dict[str, Any], resume: bool) -> None:
    if resume and path.is_file():
        before = read_json(path, what="settings file")
        check_resumed(
            before, settings, file=path, sections=("cones",),  # name the cone entry that differs
            hint="resume with the same settings or use another output directory",
        )  # fmt: skip
    write_json(path, settings)


def run_sweep(
    source: FrameSource,
    sweep: Sweep,
    out_dir: str | Path,
    *,
    resume: bool = False,
    progress: ProgressMode = False,
    report: bool = True,
    workers: int = 1,
) -> list[dict[str, str]]:
    """Score every frame of ``source`` under every configuration of ``sweep``.

    Parameters
    ----------
    source : FrameSource
        :func:`scenario_source` or :func:`sequence_source`.
    sweep : Sweep
    out_dir : str or Path
        Gets ``accuracy.csv``, ``accuracy.json`` and (``report=True``) the report.
    resume : bool
        Keep the rows of an earlier run into ``out_dir`` and compute only the others.
    progress : bool or {'bar', 'lines'}
        Progress on stderr (:class:`~vcnav_perception._shared.progress.Progress`):
        ``True``/``'bar'``
        a bar, ``'lines'`` a line every few seconds.
    workers : int
        Processes that score the frames (1: this one). The references are made here, in
        frame order (a TSDF's raycasts, a flight's exact scans); each frame's sensor
        models, preprocessing, scans and metrics run on the executor's pool, and the rows
        are written in the order of one worker: ``accuracy.csv`` is the same for any
        number (its ``seconds`` column aside).

    Returns
    -------
    list of dict
        Every row of ``accuracy.csv`` (cells as written).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"must be an integer >= 1, got {workers!r}", field="workers")
    out = Path(out_dir)
    configs = sweep.configurations()
    settings = {
        "source": source.name,
        "reference": source.kind,
        "seed": int(sweep.seed),
        **source.settings.describe(),
        **({"sequence": dict(source.details)} if source.details else {}),
    }
    out = OutputFolder(out, field="out").root  # a folder we cannot write in fails first
    _check_settings(out / "accuracy.json", settings, resume)
    count, references = source.open()
    bar = Progress(count * len(configs), f"accuracy {source.name}", mode=progress, unit="row")
    depths = DepthSample()
    with CsvLog(out / "accuracy.csv", ACCURACY_COLUMNS, resume=resume, key=_KEY) as log:
        done = {tuple(row[k] for k in _KEY) for row in log.rows}

        def todo_of(reference: Reference) -> list[int]:
            depths.add(reference.frame)
            index = reference.frame.index
            todo = [i for i, c in enumerate(configs) if c.key(index) not in done]
            bar.update(len(configs) - len(todo))
            return todo

        if workers == 1:
            for reference in references:
                todo = todo_of(reference)
                for row in _frame_rows(reference, [configs[i] for i in todo], sweep.seed,
                                       source):  # fmt: skip
                    log.append(row)
                    bar.update(1)
        else:
            for frame_rows in _rows_on_workers(references, todo_of, sweep, source, workers):
                for row in frame_rows:
                    log.append(row)
                    bar.update(1)
        rows = list(log.rows)
    bar.close()
    write_json(
        out / "accuracy.json",
        {**settings, "scene_depth": depths.summary(), "warnings": list(source.warnings)},
    )
    if report:
        write_report(out)
    return rows


def _frame_rows(
    reference: Reference, todo: Sequence[Configuration], seed: int, source: FrameSource
) -> Iterator[dict[str, Any]]:
    """The rows of one frame under the configurations ``todo``, in their order (one noise
    draw per sensor and noise scale, shared by every preprocessing)."""
    index = reference.frame.index
    drawn: dict[tuple[str, str], tuple[Any, Any]] = {}
    for config in todo:
        sensor_key = (config.sensor, _scale_text(config.noise_scale))
        t0 = time.perf_counter()
        if sensor_key not in drawn:  # one noise draw per sensor, for every filter
            rng = _generator(seed, index, config.sensor, config.noise_scale)
            frame = reference.frame
            drawn[sensor_key] = config.model.apply(reference.depth, frame.camera, rng)
        depth, camera = drawn[sensor_key]
        scan, valid = scan_measured(
            depth, camera, reference, config.preprocessing, source.settings,
            config.model.min_range,
        )  # fmt: skip
        yield {
            "source": source.name,
            "reference": source.kind,
            "frame": str(index),
            "t": reference.frame.timestamp,
            "sensor": config.sensor,
            "noise_scale": _scale_text(config.noise_scale),
            "filter": config.filter,
            "clearance_m": source.settings.clearance,
            "valid_pixels": valid,
            **score(reference, scan, source.settings),
            "seconds": time.perf_counter() - t0,
        }


@dataclass(frozen=True, eq=False)
class _FrameTask:
    """One frame for a worker: the reference (pickled with its scan,
    :meth:`Reference.__getstate__`), the indices of the sweep's configurations still to
    score, the sweep and what the rows name (the source without its ``open``)."""

    reference: Reference
    todo: tuple[int, ...]
    sweep: Sweep
    source: FrameSource


#: A worker process's parsed sweep: (the sweep, its configurations).
_PARSED: dict[str, Any] = {}


def _score_on_worker(task: _FrameTask) -> list[dict[str, Any]]:
    """A worker's task: the rows of one frame (:func:`_frame_rows`)."""
    parsed = _PARSED.get("sweep")
    if parsed is None or parsed[0] != task.sweep:
        parsed = (task.sweep, task.sweep.configurations())
        _PARSED["sweep"] = parsed
    configs = parsed[1]
    return list(_frame_rows(task.reference, [configs[i] for i in task.todo], task.sweep.seed,
                            task.source))  # fmt: skip


def _rows_on_workers(
    references: Iterator[Reference],
    todo_of: Callable[[Reference], list[int]],
    sweep: Sweep,
    source: FrameSource,
    workers: int,
) -> Iterator[list[dict[str, Any]]]:
    """Each frame's rows, in frame order, scored on the executor's pool: the references
    are made here as the pool asks for frames (at most ``2 * workers`` ahead), frames
    that finish early wait for the ones before."""
    from .._shared.executor import run_tasks

    plain = replace(source, open=_never_opened)  # what a row names, without the reading

    def tasks() -> Iterator[_FrameTask]:
        for reference in references:
            todo = todo_of(reference)
            if todo:
                yield _FrameTask(reference, tuple(todo), sweep, plain)

    waiting: dict[int, list[dict[str, Any]]] = {}
    following = 0
    for index, rows, error in run_tasks(_score_on_worker, tasks(), workers=workers):
        if error is not None:
            raise RuntimeError(
                f"a worker could not score a frame ({error}); the rows written are kept: "
                "run again with --resume"
            )
        waiting[index] = rows
        while following in waiting:
            yield waiting.pop(following)
            following += 1


def _never_opened() -> tuple[int, Iterator[Reference]]:
    """The ``open`` of a source sent to a worker, which only names its rows."""
    raise RuntimeError("a worker's copy of a frame source is not opened")


# --------------------------------------------------------------------------- closed loop
@dataclass(frozen=True)
class ClosedLoop:
    """Flights of the vision-cone planners on a degraded camera.

    Attributes
    ----------
    scenarios : tuple of Scenario
    planners : tuple of str
        ``vcone`` and/or ``vcone-modified``.
    sensors, filters : tuple of str
        Short forms, every combination flown.
    seeds : tuple of int
        Seeds of the sensor noise (the scenario's ``seed`` of each flight).
    """

    scenarios: tuple[Scenario, ...]
    planners: tuple[str, ...] = ("vcone-modified",)
    sensors: tuple[str, ...] = ("none",)
    filters: tuple[str, ...] = ("none",)
    seeds: tuple[int, ...] = (0,)

    def flights(self) -> list[tuple[Scenario, str, str, SensorModel, str, DepthFilter, int]]:
        """Every flight, its sensor and filter parsed once (errors name ``sensors[i]``...)."""
        for name in ("scenarios", "planners", "sensors", "filters", "seeds"):
            if not getattr(self, name):
                raise InputError("needs at least one entry", field=name)
        for i, seed in enumerate(self.seeds):
            check_seed(seed, field=f"seeds[{i}]")
        for i, planner in enumerate(self.planners):
            check_vision_cone_planner(planner, field=f"planners[{i}]")
        sensors = [(s, parse_sensor(s, field=f"sensors[{i}]")) for i, s in enumerate(self.sensors)]
        filters = [(f, parse_filter(f, field=f"filters[{i}]")) for i, f in enumerate(self.filters)]
        return [
            (scenario, planner, s, model, f, filt, int(seed))
            for scenario in self.scenarios
            for planner in self.planners
            for s, model in sensors
            for f, filt in filters
            for seed in self.seeds
        ]


def degraded_scenario(
    scenario: Scenario, sensor: SensorModel, preprocessing: DepthFilter, seed: int
) -> Scenario:
    """The scenario with its camera's sensor model and preprocessing set
    (``camera.sensor``, ``camera.preprocess``; a ``noise_std`` stays on top) and the seed of
    its depth noise."""
    camera = replace(
        scenario.camera,
        sensor=sensor if sensor.models else None,
        preprocess=preprocessing if preprocessing.steps else None,
    )
    return replace(scenario, camera=camera, seed=int(seed))


def run_closed_loop(
    plan: ClosedLoop,
    out_dir: str | Path,
    *,
    resume: bool = False,
    progress: ProgressMode = False,
    report: bool = True,
) -> list[dict[str, str]]:
    """Fly every (scenario, planner, sensor, preprocessing, seed) of ``plan``; one row of
    ``closed_loop.csv`` per flight, appended as it lands (``resume`` skips flights done)."""

    out = Path(out_dir)
    flights = plan.flights()
    out = OutputFolder(out, field="out").root  # a folder we cannot write in fails first
    bar = Progress(len(flights), "closed loop", mode=progress, unit="flight", every=0.0)
    with CsvLog(out / "closed_loop.csv", CLOSED_LOOP_COLUMNS, resume=resume,
                key=_CLOSED_KEY) as log:  # fmt: skip
        done = {tuple(row[k] for k in _CLOSED_KEY) for row in log.rows}
        for scenario, planner, sensor, model, filt, preprocessing, seed in flights:
            key = (scenario.name, planner, sensor, filt, str(seed))
            if key in done:
                bar.update(1)
                continue
            t0 = time.perf_counter()
            flown = degraded_scenario(scenario, model, preprocessing, seed)
            s = simulate(flown, planner, "depth").summary
            log.append(
                {
                    "scenario": scenario.name,
                    "planner": planner,
                    "sensor": sensor,
                    "filter": filt,
                    "seed": seed,
                    "outcome": s["outcome"],
                    "reached": int(s["reached"]),
                    "collided": int(s["collided"]),
                    "trapped": int(s["end_reason"] == "trapped"),
                    "collisions": s["collisions"],
                    "min_clearance_m": s["min_clearance_m"],
                    "time_to_goal_s": s["time_to_goal_s"],
                    "fallback_steps": s["fallback_steps"],
                    "steps": s["steps"],
                    "seconds": time.perf_counter() - t0,
                }
            )
            bar.update(1)
        rows = list(log.rows)
    bar.close()
    if report:
        write_report(out)
    return rows


# --------------------------------------------------------------------------- the report
def _float(cell: str) -> float:
    return float(cell) if cell not in ("", None) else math.nan


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return sum(finite) / len(finite) if finite else math.nan


def summarise(rows: Iterable[Mapping[str, str]]) -> list[dict[str, Any]]:
    """Pool ``accuracy.csv`` rows per (sensor, noise scale, filter): summed confusion counts
    and their ratios, means of the per-frame values; the direction error and the cone
    agreement over the frames where the reference avoids. Sensors and filters keep their
    order of first appearance, noise scales ascend."""
    groups: dict[tuple[str, str, str], list[Mapping[str, str]]] = {}
    for row in rows:
        groups.setdefault((row["sensor"], row["noise_scale"], row["filter"]), []).append(row)
    sensors = list(dict.fromkeys(k[0] for k in groups))
    filters = list(dict.fromkeys(k[2] for k in groups))
    order = sorted(
        groups,
        key=lambda k: (sensors.index(k[0]), _float(k[1]) if k[1] else -1.0, filters.index(k[2])),
    )
    out = []
    for key in order:
        group = groups[key]
        counts = Confusion(*(sum(int(r[c]) for r in group) for c in ("tp", "fp", "fn", "tn")))
        avoid = [r for r in group if r["reference_avoids"] == "1"]
        ranged = [(int(r["range_count"]), _float(r["range_mae_m"])) for r in group]
        out.append(
            {
                "sensor": key[0],
                "noise_scale": _float(key[1]) if key[1] else None,
                "filter": key[2],
                "frames": len(group),
                "coverage": _mean([_float(r["coverage"]) for r in group]),
                "valid_pixels": _mean([_float(r["valid_pixels"]) for r in group]),
                **counts.as_dict(),
                "reported_free": counts.fn + counts.tn,
                "direction_error_deg": _mean([_float(r["direction_error_deg"]) for r in avoid]),
                "cone_agreement": _mean([_float(r["cone_agrees"]) for r in avoid]),
                "decision_agreement": _mean([_float(r["decision_agrees"]) for r in group]),
                "range_mae_m": ratio(sum(c * e for c, e in ranged if c), sum(c for c, _ in ranged)),
            }
        )
    return out


def _indistinguishable(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether two pooled false-free rates differ by less than twice the standard error of
    their difference (binomial, over the boundaries each reported free)."""
    n_a, n_b = a["fn"] + a["tn"], b["fn"] + b["tn"]
    p_a, p_b = a["false_free_rate"], b["false_free_rate"]
    se = math.sqrt(p_a * (1 - p_a) / n_a + p_b * (1 - p_b) / n_b)
    return abs(p_a - p_b) <= 2.0 * se


def best_preprocessing(summary: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per sensor, at noise scale 1 (or the sensor's only scale), the preprocessing with the
    lowest pooled false-free rate; rates within two standard errors of the lowest count as
    equal, and the highest precision among them wins. Beside it the raw image (``none``)
    when it was run."""
    out = []
    for sensor in dict.fromkeys(s["sensor"] for s in summary):
        rows = [s for s in summary if s["sensor"] == sensor]
        scales = {s["noise_scale"] for s in rows}
        nominal = 1.0 if 1.0 in scales else min(scales, key=lambda v: -1.0 if v is None else v)
        rows = [s for s in rows if s["noise_scale"] == nominal]
        rows = [s for s in rows if not math.isnan(s["false_free_rate"])]
        if not rows:
            continue
        lowest = min(rows, key=lambda s: s["false_free_rate"])
        tied = [s for s in rows if _indistinguishable(s, lowest)]
        best = max(tied, key=lambda s: (_nan_low(s["precision"]), -s["false_free_rate"]))
        raw = next((s for s in rows if s["filter"] == "none"), None)
        out.append({"sensor": sensor, "noise_scale": nominal, "best": best, "raw": raw})
    return out


def _nan_low(value: float) -> float:
    return -math.inf if math.isnan(value) else value


def _fmt(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return format(value, spec)


def markdown_table(
    rows: Sequence[Mapping[str, Any]], columns: Sequence[tuple[str, str, str]]
) -> str:
    """A GitHub Markdown table of ``rows`` with ``columns`` ``(header, key, format)``
    (``-`` for missing values)."""
    lines = [
        "| " + " | ".join(h for h, _, _ in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    lines += ["| " + " | ".join(_fmt(r.get(k), f) for _, k, f in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


#: (header, key, format) of the pooled table, the best-preprocessing table, the flights.
SUMMARY_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("sensor", "sensor", "s"), ("noise ×", "noise_scale", "g"), ("preprocessing", "filter", "s"),
    ("frames", "frames", "d"), ("coverage", "coverage", ".3f"),
    ("precision", "precision", ".4f"), ("recall", "recall", ".4f"),
    ("false-free rate", "false_free_rate", ".4f"), ("false free", "fn", "d"),
    ("reported free", "reported_free", "d"), ("agreement", "agreement", ".4f"),
    ("direction error [deg]", "direction_error_deg", ".2f"),
    ("cone agrees", "cone_agreement", ".3f"), ("decision agrees", "decision_agreement", ".3f"),
    ("range MAE [m]", "range_mae_m", ".4f"), ("valid pixels", "valid_pixels", ".3f"),
)  # fmt: skip
BEST_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("sensor", "sensor", "s"), ("noise ×", "noise_scale", "g"),
    ("best preprocessing", "filter", "s"), ("false-free rate", "false_free_rate", ".4f"),
    ("precision", "precision", ".4f"), ("recall", "recall", ".4f"),
    ("direction error [deg]", "direction_error_deg", ".2f"),
    ("raw: false-free rate", "raw_false_free_rate", ".4f"),
    ("raw: precision", "raw_precision", ".4f"),
)  # fmt: skip
CLOSED_LOOP_RATE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("planner", "planner", "s"), ("sensor", "sensor", "s"), ("preprocessing", "filter", "s"),
    ("flights", "flights", "d"), ("success", "success", ".2f"), ("collided", "collided", ".2f"),
    ("trapped", "trapped", ".2f"), ("timeout", "timeout", ".2f"),
    ("min clearance [m]", "min_clearance_m", ".3f"),
)  # fmt: skip


def best_rows(summary: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """:func:`best_preprocessing` flattened for :data:`BEST_COLUMNS`."""
    rows = []
    for b in best_preprocessing(summary):
        raw = b["raw"] or {}
        rows.append(
            {
                **b["best"],
                "raw_false_free_rate": raw.get("false_free_rate"),
                "raw_precision": raw.get("precision"),
            }
        )
    return rows


def closed_loop_rates(rows: Iterable[Mapping[str, str]]) -> list[dict[str, Any]]:
    """Per (planner, sensor, filter): the share of flights that reached the goal without a
    collision (``success``), collided, were trapped or timed out, and the lowest clearance.
    (A flight that collides flies on and may still reach the goal: it counts as collided.)"""
    groups: dict[tuple[str, str, str], list[Mapping[str, str]]] = {}
    for row in rows:
        groups.setdefault((row["planner"], row["sensor"], row["filter"]), []).append(row)
    out = []
    for (planner, sensor, filt), group in groups.items():
        n = len(group)
        outcomes = [r["outcome"] for r in group]
        out.append(
            {
                "planner": planner,
                "sensor": sensor,
                "filter": filt,
                "flights": n,
                "success": outcomes.count("reached") / n,
                "collided": outcomes.count("collided") / n,
                "trapped": outcomes.count("trapped") / n,
                "timeout": outcomes.count("timeout") / n,
                "min_clearance_m": min(_float(r["min_clearance_m"]) for r in group),
            }
        )
    return out


def _read_settings(out: Path) -> dict[str, Any]:
    try:
        settings = json.loads((out / "accuracy.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return settings if isinstance(settings, dict) else {}


def empty_rate_note(summary: Sequence[Mapping[str, Any]], settings: Mapping[str, Any]) -> str:
    """Why a false-free rate is ``-`` (no boundary reported free in any frame) and the
    best-preprocessing table lacks those sensors, with the cone height and the frames'
    measured depths from ``accuracy.json`` (``settings``); empty when every configuration
    reported something free."""
    empty = [s for s in summary if s["reported_free"] == 0]
    if not empty:
        return ""
    names = ", ".join(dict.fromkeys(f"{s['sensor']}/{s['filter']}" for s in empty))
    text = (
        f"**No false-free rate (`-`) for {names}**: the measured scans reported no boundary "
        "free in any frame (every boundary blocked, or unknown, which counts as blocked), so "
        "there is no free boundary to be wrong about, and a sensor whose every preprocessing "
        "is `-` has no best preprocessing."
    )
    height = (settings.get("cones") or {}).get("height_m")
    if height is not None:
        text += f" The cones are {height:g} m high (`--cone-height`)"
        depth = settings.get("scene_depth")
        if depth:
            text += (
                f"; the frames' measured depths are median {depth['median_m']:g} m "
                f"(10-90 %: {depth['p10_m']:g}-{depth['p90_m']:g} m): cones reaching past "
                "the near surfaces are blocked everywhere (indoors, shorter cones: the docs' "
                "Recorded sequences guide, Real frames)"
            )
        text += "."
    return text


def write_report(out_dir: str | Path, *, title: str | None = None) -> Path:
    """``report.md`` and the figures from ``accuracy.csv`` / ``closed_loop.csv`` in
    ``out_dir`` (either may be missing)."""
    # deferred: matplotlib: loaded only when a figure is drawn
    from ..output.plots import plot_accuracy_per_frame, plot_accuracy_vs_noise

    out = Path(out_dir)
    rows = read_csv_rows(out / "accuracy.csv")
    flights = read_csv_rows(out / "closed_loop.csv")
    sources = ", ".join(dict.fromkeys(r["source"] for r in rows)) or "closed loop"
    lines = [f"# {title or 'Perception accuracy: ' + sources}", ""]
    if rows:
        kinds = {r["reference"] for r in rows}
        frames = len({(r["source"], r["frame"]) for r in rows})
        reference = (
            "exact scans of the true meshes at the same pose and time (an FCL capsule per boundary)"
            if kinds == {"exact"}
            else "the TSDF surface fused from the sequence's own frames, scored where it "
            "covers each frame"
        )
        summary = summarise(rows)
        settings = _read_settings(out)
        left_out = settings.get("warnings")
        lines += [
            f"{frames} frames, {len(rows)} rows; reference: {reference}; clearance rho = "
            f"{rows[0]['clearance_m']} m.",
            "",
        ]
        if isinstance(left_out, list) and left_out:  # frames the sweep could not score
            lines += ["**Left out:** " + " ".join(f"{w}." for w in map(str, left_out)), ""]
        lines += [
            "Blocked is the positive class. False-free rate: of the boundaries the measured "
            "scan reports free, the share the reference finds blocked (counts summed over "
            "frames). Direction error and cone agreement: over the frames where the reference "
            "makes the planner avoid.",
            "",
            "## Pooled over frames",
            "",
            markdown_table(summary, SUMMARY_COLUMNS),
            "## Best preprocessing per sensor model",
            "",
            "The lowest pooled false-free rate at the nominal noise (x 1); rates within two "
            "standard errors of it count as equal, and the highest precision among them wins. "
            "Raw: without preprocessing.",
            "",
            markdown_table(best_rows(summary), BEST_COLUMNS),
        ]
        why = empty_rate_note(summary, settings)
        if why:
            lines += [why, ""]
        figure = plot_accuracy_vs_noise(summary, out / "accuracy_vs_noise.png")
        if figure is not None:
            lines += [f"![false-free rate, precision and direction error]({figure.name})", ""]
        if "tsdf" in kinds:
            strip = plot_accuracy_per_frame(rows, out / "accuracy_per_frame.png")
            if strip is not None:
                lines += [f"![per frame]({strip.name})", ""]
    if flights:
        lines += [
            "## Closed loop on the degraded camera",
            "",
            "Success: reached the goal without a collision.",
            "",
            markdown_table(closed_loop_rates(flights), CLOSED_LOOP_RATE_COLUMNS),
        ]
    return atomic_write_text(out / "report.md", "\n".join(lines).rstrip() + "\n")


# --------------------------------------------------------------------------- jobs
REFERENCES: tuple[str, ...] = ("exact", "tsdf")


@dataclass(frozen=True)
class AccuracyJob:
    """A whole accuracy run: a source, the sweep, an optional closed-loop part, where to
    write (what ``vcnav accuracy`` and a pipeline's ``accuracy`` job build)."""

    source: FrameSource
    sweep: Sweep
    out: Path
    closed_loop: ClosedLoop | None = None

    def run(
        self, *, resume: bool = False, progress: ProgressMode = False, workers: int = 1
    ) -> Path:
        """Run the sweep (its frames on ``workers`` processes, :func:`run_sweep`), then the
        flights; returns ``report.md``."""
        run_sweep(self.source, self.sweep, self.out, resume=resume, progress=progress,
                  report=False, workers=workers)  # fmt: skip
        if self.closed_loop is not None:
            run_closed_loop(
                self.closed_loop, self.out, resume=resume, progress=progress, report=False
            )
        return write_report(self.out)


def make_source(
    source: Scenario | str | Path,
    reference: str | None = None,
    *,
    every: int = 1,
    planner: str | None = None,
    cones: VisionCones | None = None,
    clearance: float | None = None,
    tsdf: TSDFConfig | None = None,
    format: str = "auto",
    read: Any = None,
    unknown: str | None = None,
) -> FrameSource:
    """A frame source from a scenario or a recorded sequence's path.

    ``reference`` defaults to ``exact`` for a scenario and ``tsdf`` for a sequence; a
    scenario with ``tsdf`` fuses the clean frames of its flight (a check of the TSDF
    reference against the exact one). ``cones``, ``clearance`` and ``unknown`` (default
    ``blocked``) apply to sequences (scenarios carry their own).
    """
    if reference is not None and reference not in REFERENCES:
        raise InputError(one_of(REFERENCES, reference), field="reference")
    if isinstance(source, Scenario):
        scenario = source
        if reference in (None, "exact"):
            return scenario_source(scenario, every=every, planner=planner)
        stride = _check_every(every)

        def frames() -> list[DepthFrame]:
            states = flight_states(scenario, planner=planner)
            return [r.frame for r in exact_references(scenario, states, every=stride)]

        return sequence_source(
            frames,
            scenario.cones,
            scenario.clearance,
            tsdf=tsdf,
            name=scenario.name,
            unknown=scenario.perception.unknown,
        )
    if reference == "exact":
        raise InputError(
            "an exact reference needs the true meshes: use a scenario, or --reference tsdf",
            field="reference",
        )
    rho = UAV_RADIUS if clearance is None else clearance
    return sequence_source(
        source, cones or VisionCones(), rho, tsdf=tsdf, format=format, read=read,
        unknown=unknown or "near",
    )  # fmt: skip


def _strings(f: Fields, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    value = f.raw(key, list(default))
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise f.error(key, f"must be a non-empty list of names, got {value!r}")
    return tuple(value)


#: Defaults of an accuracy job, written once for ``vcnav accuracy`` and a pipeline's
#: ``accuracy:`` job: every how many states of a scenario's flight are scored, and the closed
#: loop's planners and noise seeds.
EVERY = 5
CLOSED_LOOP_PLANNERS: tuple[str, ...] = ("vcone", "vcone-modified")
CLOSED_LOOP_SEEDS: tuple[int, ...] = (0, 1, 2)


def recorded_sequence(spec: Any, base_dir: Path | None = None) -> str | None:
    """The recorded sequence ``spec`` names (a folder, a bag, a depth image or a glob;
    relative to ``base_dir`` first when it exists there), or ``None`` when it names a
    scenario (a ``.yaml`` file or a built-in name)."""
    if not isinstance(spec, str):
        return None
    text = spec
    if base_dir is not None and not Path(spec).is_absolute():
        candidate = base_dir / spec
        if candidate.exists() or GLOB_CHARACTERS & set(spec):
            text = str(candidate)
    path = Path(text)
    if path.suffix in (".yaml", ".yml"):
        return None
    return text if path.exists() or GLOB_CHARACTERS & set(text) else None


def recording_source(
    path: str,
    sweep: Sweep,
    reference: str | None = None,
    *,
    cones: VisionCones | None = None,
    clearance: float | None = None,
    tsdf: TSDFConfig | None = None,
    format: str = "auto",
    read: Any = None,
    unknown: str | None = None,
) -> tuple[FrameSource, Sweep]:
    """The frame source of a recorded sequence and the sweep to run on it: a real
    recording already carries its camera's noise, so a sensor model counts it twice; that
    is said on stderr, and the raw frames (``none``) are scored beside it as the baseline."""
    modelled = [s for s in sweep.sensors if s != "none"]
    if modelled:
        log.warning(
            "%s is a real recording: the sensor model %s adds its noise, holes and range "
            "limits to the recording's own (they count twice); the raw frames (--sensor none) "
            "are scored beside it as the baseline",
            path,
            ", ".join(modelled),
        )
        if "none" not in sweep.sensors:
            sweep = replace(sweep, sensors=("none", *sweep.sensors))
    source = make_source(
        path, reference, cones=cones, clearance=clearance, tsdf=tsdf, format=format,
        read=read, unknown=unknown,
    )  # fmt: skip
    return source, sweep


def sweep_from_fields(f: Fields) -> Sweep:
    """A :class:`Sweep` from a pipeline job's keys ``sensors``, ``noise_scales``, ``filters``,
    ``seed`` (errors name the field, ``jobs[0].accuracy.sensors[1]``)."""
    d = Sweep()
    sweep = Sweep(
        sensors=_strings(f, "sensors", d.sensors),
        noise_scales=f.numbers("noise_scales", d.noise_scales),
        filters=_strings(f, "filters", d.filters),
        seed=f.number("seed", d.seed, integer=True, minimum=0),
    )
    f.convert("sensors", sweep.configurations)  # every name checked before any work
    return sweep


def closed_loop_from_fields(f: Fields, scenarios: Sequence[Scenario], sweep: Sweep) -> ClosedLoop:
    """A :class:`ClosedLoop` from a job's ``closed_loop`` section (``planners``, ``sensors``
    and ``filters``, default the sweep's, ``seeds``) over already resolved ``scenarios``."""
    plan = ClosedLoop(
        tuple(scenarios),
        planners=_strings(f, "planners", CLOSED_LOOP_PLANNERS),
        sensors=_strings(f, "sensors", sweep.sensors),
        filters=_strings(f, "filters", sweep.filters),
        seeds=tuple(int(s) for s in f.numbers("seeds", CLOSED_LOOP_SEEDS)),
    )
    f.convert("sensors", plan.flights)
    return plan
