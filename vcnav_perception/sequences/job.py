"""One ``sequence`` job from plain values: what ``vcnav sequence`` flags and a pipeline's
``sequence:`` job share (one set of keys, one set of checks).

Keys (flags are the same with ``-`` for ``_``; ``half_angles_deg`` is ``--half-angles``):
``path`` (required), ``format``, ``out``; reading: ``intrinsics``, ``depth_scale``,
``zero``, ``poses``, ``pose_tolerance``, ``topic``; processing: ``scenario`` (take the
cones, clearance, unknown policy, planner, ``all_free``, camera range limits, sampling and
goal from a scenario file or built-in name), ``planner``, ``heading``, ``goal``,
``cone_height``, ``half_angles_deg``, ``boundaries``, ``clearance``, ``unknown``,
``all_free``, ``sampling``, ``min_range``, ``max_range``; outputs: ``overlays``, ``video``,
``fps``, ``rerun`` (an ``.rrd`` 3D recording), ``plots``, ``limit``, ``resume``,
``overwrite``; ``workers`` (processes, default 1: the files are the same for any number).
Vectors (``heading``, ``goal``, ``half_angles_deg``) are lists or ``"x,y,z"`` text.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._shared.errors import InputError, one_of
from .._shared.progress import ProgressMode
from ..scenario import load_scenario
from ..vision.cones import VisionCones
from .base import ReadOptions, load_intrinsics
from .process import HEADINGS, SequenceConfig
from .readers import SEQUENCE_FORMATS
from .run import SequenceRun, run_sequence

__all__ = ["JOB_KEYS", "SequenceJob", "sequence_job"]

JOB_KEYS: tuple[str, ...] = (
    "path", "format", "out", "intrinsics", "depth_scale", "zero", "poses", "pose_tolerance",
    "topic", "scenario", "planner", "heading", "goal", "cone_height", "half_angles_deg",
    "boundaries", "clearance", "unknown", "all_free", "sampling", "min_range", "max_range",
    "overlays", "video", "fps", "rerun", "plots", "limit", "resume", "overwrite", "workers",
)  # fmt: skip


@dataclass(frozen=True, eq=False)
class SequenceJob:
    """A validated ``sequence`` job: :meth:`run` runs it."""

    path: Path
    out: Path
    format: str
    read: ReadOptions
    config: SequenceConfig
    overlays: bool = False
    video: Path | None = None
    fps: float | None = None
    rerun: Path | None = None
    plots: bool = True
    limit: int | None = None
    resume: bool = False
    overwrite: bool = False
    workers: int = 1

    def run(
        self,
        *,
        progress: ProgressMode = False,
        log_every: float | None = None,
        report: Callable[[str], None] | None = None,
    ) -> SequenceRun:
        return run_sequence(
            self.path, self.out, format=self.format, read=self.read, config=self.config,
            overlays=self.overlays, video=self.video, fps=self.fps, rerun=self.rerun,
            plots=self.plots,
            resume=self.resume, overwrite=self.overwrite, limit=self.limit, progress=progress,
            log_every=log_every, report=report, workers=self.workers,
        )  # fmt: skip


def _text(values: Mapping[str, Any], key: str) -> str | None:
    value = values.get(key)
    if value is None:
        return None
    if not isinstance(value, (str, Path)):
        raise InputError(f"must be text, got {value!r}", field=key)
    return str(value)


def _number(
    values: Mapping[str, Any], key: str, *, integer: bool = False, minimum: float | None = None
) -> Any:
    value = values.get(key)
    if value is None:
        return None
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise InputError(f"must be a number, got {value!r}", field=key) from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"must be a number, got {value!r}", field=key)
    if math.isnan(value) or (integer and (not math.isfinite(value) or int(value) != value)):
        raise InputError(
            f"must be {'an integer' if integer else 'a number'}, got {value!r}", field=key
        )
    if minimum is not None and value < minimum:
        raise InputError(f"must be >= {minimum:g}, got {value:g}", field=key)
    return int(value) if integer else float(value)


def _flag(values: Mapping[str, Any], key: str, default: bool = False) -> bool:
    value = values.get(key)
    if value is None:
        return default
    if not isinstance(value, bool):
        raise InputError(f"must be true or false, got {value!r}", field=key)
    return value


def _numbers(
    values: Mapping[str, Any], key: str, size: int | None = None, *, words: Sequence[str] = ()
) -> tuple[float, ...] | None:
    value = values.get(key)
    if value is None:
        return None
    items = value.replace(" ", "").split(",") if isinstance(value, str) else value
    try:
        out = tuple(float(v) for v in items if v != "")
    except (TypeError, ValueError):
        out = ()
    if not out or (size is not None and len(out) != size) or not all(map(math.isfinite, out)):
        what = f"{size} comma-separated numbers" if size else "comma-separated numbers"
        if words:
            what = f"{' or '.join(map(repr, words))} or {what}"
        raise InputError(f"must be {what}, got {value!r}", field=key)
    return out


def _scenario_defaults(spec: str) -> dict[str, Any]:
    """The processing settings of a scenario (file or built-in name)."""
    try:
        scenario = load_scenario(spec)
    except InputError as exc:
        if exc.file is None or not Path(exc.file).exists():  # not a file: the key's value
            raise InputError(exc.reason, field="scenario") from exc
        raise
    name = scenario.planner.name
    return {
        "cones": scenario.cones,
        "clearance": scenario.clearance,
        "unknown": scenario.perception.unknown,
        "planner": name,
        "all_free": scenario.planner.all_free,
        "sampling": scenario.camera.sampling,
        "min_range": scenario.camera.min_range,
        "max_range": scenario.camera.max_range,
        "goal": tuple(float(v) for v in scenario.uav.goal),
    }


def sequence_job(values: Mapping[str, Any], *, base_dir: Path | None = None) -> SequenceJob:
    """Check the values of one ``sequence`` job (see the module docstring).

    Parameters
    ----------
    values : mapping
        Keys of :data:`JOB_KEYS`; ``None`` means "not given".
    base_dir : Path, optional
        Relative input paths (``path``, ``intrinsics``, ``poses``, ``scenario``) are taken
        relative to it when they exist there (a pipeline file's folder). Output files
        (``video``, ``rerun``) are always inside ``out``, relative to it.

    Raises
    ------
    InputError
        Naming the key (``field``) of the first bad value.
    """
    unknown = sorted(set(values) - set(JOB_KEYS))
    if unknown:
        raise InputError(f"unknown key (known: {', '.join(JOB_KEYS)})", field=unknown[0])

    def where(key: str) -> str | None:
        text = _text(values, key)
        if text is None or base_dir is None or Path(text).is_absolute():
            return text
        candidate = base_dir / text
        return str(candidate) if candidate.exists() or any(c in text for c in "*?[") else text

    path = where("path")
    if path is None:
        raise InputError("missing: the sequence to process", field="path")
    if base_dir is not None and not Path(path).exists() and not any(c in path for c in "*?["):
        # in a pipeline file the key is named (on the command line, the path itself)
        raise InputError(f"no such file or folder: {path!r}", field="path")
    fmt = _text(values, "format") or "auto"
    if fmt not in ("auto", *SEQUENCE_FORMATS):
        raise InputError(one_of(SEQUENCE_FORMATS, fmt, also="auto"), field="format")
    tolerance = _number(values, "pose_tolerance", minimum=0.0)
    read = ReadOptions(
        intrinsics=where("intrinsics"),
        depth_scale=_number(values, "depth_scale"),
        zero=_text(values, "zero"),
        poses=where("poses"),
        pose_tolerance=ReadOptions.pose_tolerance if tolerance is None else tolerance,
        topic=_text(values, "topic"),
    )
    if read.intrinsics is not None:  # checked now, so that the error names this key
        load_intrinsics(read.intrinsics)
    scenario = where("scenario")
    settings: dict[str, Any] = _scenario_defaults(scenario) if scenario else {}
    cones = settings.pop("cones", VisionCones())
    cones = cones.with_overrides(
        height=_number(values, "cone_height"),
        half_angles_deg=_numbers(values, "half_angles_deg"),
        boundaries=_number(values, "boundaries", integer=True),
    )
    for key in ("planner", "unknown", "all_free", "sampling"):
        if values.get(key) is not None:
            settings[key] = _text(values, key)
    for key in ("clearance", "min_range", "max_range"):
        if values.get(key) is not None:
            settings[key] = _number(values, key)
    heading = values.get("heading")
    if heading is not None:
        settings["heading"] = (
            heading if heading in HEADINGS else _numbers(values, "heading", 3, words=HEADINGS)
        )
    if values.get("goal") is not None:
        settings["goal"] = _numbers(values, "goal", 3)
    config = SequenceConfig(cones=cones, **settings)
    out = _text(values, "out") or f"vcnav-out/sequence-{_name(Path(path))}"
    video = _inside(values, "video", out)
    rerun = _inside(values, "rerun", out)
    job = SequenceJob(
        path=Path(path),
        out=Path(out),
        format=fmt,
        read=read,
        config=config,
        overlays=_flag(values, "overlays"),
        video=None if video is None else Path(video),
        fps=_number(values, "fps"),
        rerun=None if rerun is None else Path(rerun),
        plots=_flag(values, "plots", default=True),
        limit=_number(values, "limit", integer=True, minimum=1),
        resume=_flag(values, "resume"),
        overwrite=_flag(values, "overwrite"),
        workers=_workers(values),
    )
    if job.fps is not None and not job.fps > 0:
        raise InputError(f"must be > 0, got {job.fps:g}", field="fps")
    if job.resume and job.overwrite:
        raise InputError("excludes overwrite", field="resume")
    return job


def _workers(values: Mapping[str, Any]) -> int:
    """The ``workers`` key: an integer >= 1 (default 1)."""
    value = values.get("workers")
    if value is None:
        return 1
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"must be an integer >= 1, got {value!r}", field="workers")
    return value


def _inside(values: Mapping[str, Any], key: str, out: str) -> str | None:
    """An output file's path (``video``, ``rerun``): relative to the job's ``out`` folder,
    or absolute inside it (checked again for links when the run starts)."""
    text = _text(values, key)
    if text is None:
        return None
    path = Path(text)
    top = Path(os.path.abspath(out))
    if path.is_absolute():
        inside = Path(os.path.normpath(path))
        if inside.is_relative_to(top) and inside != top:
            return str(inside.relative_to(top))
    elif text and ".." not in path.parts and not text.startswith("~"):
        return text
    raise InputError(
        f"must be a file inside the output folder {out} (a relative path is taken relative "
        f"to it), got {text!r}",
        field=key,
    )


def _name(path: Path) -> str:
    """A folder name for a sequence path (its last part without glob characters)."""
    parts = [p for p in path.parts if not any(c in p for c in "*?[")]
    name = parts[-1] if parts else "sequence"
    return Path(name).stem if Path(name).suffix else name
