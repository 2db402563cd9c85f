"""``vcnav sequence``: every frame of a recorded sequence through the cones, written as it goes.

Outputs in ``DIR``
    ``frames.csv``
        One row per frame (:func:`frame_columns`): ``index`` (position in the sequence),
        ``timestamp`` (s, 6 decimals; empty when the format has none), ``file`` (relative to
        the sequence, or ``topic@stamp`` for bags), ``valid_fraction`` (pixels not unknown),
        ``mode`` (``avoidance | destination | fallback | invalid``, as in
        ``trajectory.csv``), ``reason`` (why ``invalid``), ``cone`` (chosen, -1 for none),
        the chosen direction in the camera (``dir_cam_*``) and, with a pose, the world
        (``dir_world_*``), the cone axis in the camera (``heading_cam_*``), the camera
        position (``cam_*``, with a pose) and the share of free boundaries per cone
        (``free_fraction_<c>``).
    ``scans.npz``
        ``free`` bool (F, N, M) and ``range`` float32 (F, N, M) as ``scan_depth`` gives
        them (m along each boundary; ``inf`` no hit, ``nan`` unknown), ``known`` bool
        (F, N, M), ``frame_index`` int (F,); an ``invalid`` frame has ``free = known =
        False`` and ``range = nan``.
    ``summary.json``
        Counts per mode and of each invalid reason, valid fractions, timing (median and p95
        per frame of reading, scanning and choosing; ``frame`` is reading plus the rest of
        the frame's work), the detected format, its details (with
        ``poses_reorthonormalised``) and the camera, the configuration; ``scene_depth``
        (median and 10/90 % of the measured depths, m, of a subsample of every frame's
        pixels: :mod:`~vcnav_perception.sequences.scene_depth`) and ``warnings`` (also on stderr:
        most frames ``fallback`` names ``--cone-height`` and that depth range).
    Reading ahead
        Frames are read and decoded in a background thread, up to :data:`READ_AHEAD` ahead
        of the one being scanned (PNG decoding releases the GIL, so the two overlap on two
        cores); rows and records are still written in frame order, one frame at a time.
    Workers (``workers > 1``)
        Frames are independent once their poses are read: the poses are read here, in
        order, for the heading (``motion`` follows them); chunks of frames are read,
        scanned and chosen on the executor's process pool (each worker opens the sequence
        itself and writes its frames' overlays); rows and records are written here in frame
        order as the chunks come back, so the files, ``--resume`` and the progress are
        those of one worker (the timing in ``summary.json`` aside, and its ``workers``).
    Optional: ``overlays/<index>.png`` per frame (``overlays=True``), a video (``.mp4`` or
    ``.gif``, written frame by frame), an ``.rrd`` 3D recording (``rerun``),
    ``free_fraction.png`` (free share per cone over the
    sequence, with the modes).

Interruption and ``resume``
    Each frame is appended as soon as it is done: its scan to ``.scans.records`` (fixed-size
    binary records: index, free, known, range), flushed, then its row to ``frames.csv``,
    flushed. ``scans.npz`` cannot be appended to, so it is assembled from the records at the
    end, and also when the run is interrupted (Ctrl-C). ``resume=True`` keeps the complete
    rows that have a record (dropping a half-written last line or record), checks that the
    sequence and every option match the interrupted run (``.run.json``), and continues with
    the next frame: no row is ever written twice, and the files come out the same as those
    of an uninterrupted run (the timing in ``summary.json`` aside): finished frames are read
    again for ``scene_depth``, and a video is rebuilt from the first frame on resume
    (finished frames are processed again for it, not rewritten).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from .._shared.errors import InputError
from .._shared.files import OutputFolder, atomic_write_bytes
from .._shared.progress import Progress, ProgressMode
from .._shared.resumed import check_resumed
from .._shared.textfiles import decode_text, read_json
from .._shared.timing import timing_ms
from ..camera.frames import DepthFrame
from ..camera.pinhole import principal_point_note
from ..output.outputs import csv_cells, write_json
from ..output.overlay import VideoWriter, frame_overlay
from ..output.rerun_log import RerunRecorder
from ..vision.scan import ConeScan
from . import open_sequence
from .base import FrameEntry, ReadOptions, SequenceSource
from .process import FrameProcessor, FrameResult, SequenceConfig
from .scene_depth import DepthSample, cone_height_note

__all__ = ["FIXED_COLUMNS", "SequenceRun", "frame_columns", "run_sequence"]

#: The columns of ``frames.csv`` before the per-cone free fractions.
FIXED_COLUMNS: tuple[str, ...] = (
    "index", "timestamp", "file", "valid_fraction", "mode", "reason", "cone",
    "dir_cam_x", "dir_cam_y", "dir_cam_z", "dir_world_x", "dir_world_y", "dir_world_z",
    "heading_cam_x", "heading_cam_y", "heading_cam_z", "cam_x", "cam_y", "cam_z",
)  # fmt: skip
RECORDS = ".scans.records"
STATE = ".run.json"
log = logging.getLogger("vcnav")


def frame_columns(n_cones: int) -> tuple[str, ...]:
    """The header of ``frames.csv`` for ``n_cones`` cones."""
    return FIXED_COLUMNS + tuple(f"free_fraction_{c}" for c in range(n_cones))


class SequenceRun:
    """A finished (or interrupted) run: ``summary`` (the ``summary.json`` dict) and the
    files written (``files``: name -> path)."""

    def __init__(self, summary: dict[str, Any], files: dict[str, Path]):
        self.summary = summary
        self.files = files


# --------------------------------------------------------------------------- the records
class _Records:
    """Fixed-size binary records of the scans, one per finished frame (see module doc)."""

    def __init__(self, folder: OutputFolder, shape: tuple[int, int]):
        self.folder = folder
        self.path = folder.path(RECORDS)
        self.dtype = np.dtype(
            [
                ("index", "<i8"),
                ("free", "u1", shape),
                ("known", "u1", shape),
                ("range", "<f4", shape),
            ]
        )
        self._fh: Any = None

    def count(self) -> int:
        return self.path.stat().st_size // self.dtype.itemsize if self.path.is_file() else 0

    def open(self, keep: int) -> None:
        """Open for appending after the first ``keep`` records (the rest is cut off), never
        through a link (:meth:`~vcnav_perception._shared.files.OutputFolder.open_update`)."""
        self._fh = self.folder.open_update(RECORDS)
        self._fh.truncate(keep * self.dtype.itemsize)
        self._fh.seek(0, os.SEEK_END)

    def append(self, index: int, scan: ConeScan | None) -> None:
        record = np.zeros(1, dtype=self.dtype)
        record["index"] = index
        if scan is None:
            record["range"] = np.nan
        else:
            record["free"] = scan.free
            record["known"] = scan.known
            record["range"] = scan.range
        self._fh.write(record.tobytes())
        self._fh.flush()

    def read(self) -> NDArray[Any]:
        if not self.path.is_file():
            return np.zeros(0, dtype=self.dtype)
        return np.fromfile(self.path, dtype=self.dtype, count=self.count())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _resume_point(folder: OutputFolder, header: str, records: _Records) -> int:
    """Frames finished by an earlier run: complete CSV rows that have a scan record. Cuts a
    half-written last line; the caller cuts the records."""
    csv_path = folder.path("frames.csv")
    with folder.open_update("frames.csv") as fh:  # never through a planted link
        data = fh.read()
    end = data.rfind(b"\n") + 1  # bytes after the last newline are half a row
    lines = decode_text(data[:end], csv_path).splitlines()
    if not lines or lines[0] != header:
        raise InputError(
            "does not start with this run's header (another run's file?); use --overwrite",
            file=csv_path,
        )
    rows = len(lines) - 1
    done = min(rows, records.count())
    for i, line in enumerate(lines[1 : done + 1]):
        if line.split(",", 1)[0] != str(i):
            raise InputError(f"row {i + 1} is not frame {i}; use --overwrite", file=csv_path)
    keep = sum(len(line.encode("utf-8")) + 1 for line in lines[: done + 1])
    with folder.open_update("frames.csv") as fh:
        fh.truncate(keep)
    return done


# --------------------------------------------------------------------------- reading ahead
#: Frames the reader thread decodes ahead of the one being processed.
READ_AHEAD = 4


class _ReadAhead:
    """The frames of ``entries`` decoded in a background thread, in order, at most
    :data:`READ_AHEAD` ahead: reading (file I/O, PNG decoding, which release the GIL)
    overlaps the scan of the frames before. Iterating yields ``(entry, frame, seconds)``:
    the frame decoded (``None`` where ``wanted(index)`` is false) and the seconds its
    reading took. Whatever the reader raises is raised where that frame would have come;
    :meth:`close` stops the thread (also when the consumer stops early)."""

    _END = object()

    def __init__(
        self, entries: Iterator[FrameEntry], limit: int | None, wanted: Callable[[int], bool]
    ):
        self._entries, self._limit, self._wanted = entries, limit, wanted
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=READ_AHEAD)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="vcnav-read-ahead", daemon=True)
        self._thread.start()

    def _put(self, item: Any) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _read(self) -> None:
        try:
            for entry in self._entries:
                if self._limit is not None and entry.index >= self._limit:
                    break
                frame: DepthFrame | None = None
                t0 = time.perf_counter()
                if self._wanted(entry.index):
                    frame = entry.read()
                if not self._put((entry, frame, time.perf_counter() - t0)):
                    return
        except BaseException as exc:  # raised again in the consumer, at this frame
            self._put(exc)
            return
        self._put(self._END)

    def __iter__(self) -> Iterator[tuple[FrameEntry, DepthFrame | None, float]]:
        while True:
            item = self._queue.get()
            if item is self._END:
                return
            if isinstance(item, BaseException):
                raise item
            yield item

    def close(self) -> None:
        self._stop.set()
        self._thread.join()


# --------------------------------------------------------------------------- one frame's work
@dataclass(frozen=True)
class _FrameWork:
    """What is done with every frame besides its scan, wherever the frame is processed
    (this process, or a worker of ``workers > 1``)."""

    config: SequenceConfig
    base: str  # the sequence's folder, with a separator: rows name files relative to it
    overlay_dir: str | None  # write overlays/<index>.png there
    video: bool  # return the overlay image (for the video, written here in frame order)
    rerun: bool  # return the FrameResult itself (for the Rerun recording)
    colour_range: float


@dataclass(frozen=True, eq=False)
class _FrameOutput:
    """One frame done: what the run writes for it, in frame order. A frame finished before
    a resume (``index`` below the resume point) gives only its depth sample and, for the
    video and Rerun, its image and result."""

    index: int
    timestamp: float | None
    sample: NDArray[np.float32] | None  # DepthSample.take
    row: list[Any] | None = None
    scan: ConeScan | None = None
    timings: dict[str, float] = field(default_factory=dict)  # read, scan, select, frame
    image: NDArray[np.uint8] | None = None
    result: FrameResult | None = None


def _do_frame(
    processor: FrameProcessor,
    work: _FrameWork,
    entry: FrameEntry,
    frame: DepthFrame,
    heading: NDArray[np.float64],
    read_seconds: float,
    finished: bool,
) -> _FrameOutput:
    """Scan and choose on one decoded frame (with the heading its pose gave, in order), and
    what the run needs of it (:class:`_FrameOutput`)."""
    sample = DepthSample.take(frame)
    if finished and not (work.video or work.rerun):
        return _FrameOutput(entry.index, entry.timestamp, sample)
    t0 = time.perf_counter()
    result = processor.process(frame, heading)
    image = None
    if (work.overlay_dir is not None and not finished) or work.video:
        image = _overlay(result, work.config, work.colour_range)
        if work.overlay_dir is not None and not finished:
            atomic_write_bytes(Path(work.overlay_dir) / f"{entry.index:06d}.png", _png(image))
    rerun = result if work.rerun else None
    if finished:
        return _FrameOutput(entry.index, entry.timestamp, sample, image=image if work.video
                            else None, result=rerun)  # fmt: skip
    row = _row(result, _relative(entry.source, work.base), work.config.cones.count)
    timings = {"read": read_seconds, **result.timings}
    timings["frame"] = read_seconds + time.perf_counter() - t0
    return _FrameOutput(entry.index, entry.timestamp, sample, row, result.scan, timings,
                        image if work.video else None, rerun)  # fmt: skip


def _serial_frames(
    reader: _ReadAhead, processor: FrameProcessor, work: _FrameWork, done: int
) -> Iterator[_FrameOutput]:
    """Every frame in this process, in order (the frames decoded ahead by ``reader``)."""
    for entry, frame, read_seconds in reader:
        processor.advance(entry.T_world_cam)
        assert frame is not None  # every frame is wanted
        heading = processor.heading_for(entry.T_world_cam)
        yield _do_frame(processor, work, entry, frame, heading, read_seconds, entry.index < done)


#: Frames per task of a ``workers > 1`` run (a worker reads and scans them in order).
CHUNK_FRAMES = 8


@dataclass(frozen=True, eq=False)
class _Chunk:
    """Consecutive frames for one worker: the sequence to open there, the frames' indices,
    their headings (taken here, in order, from the poses) and whether each was finished
    before a resume."""

    path: Path
    format: str
    read: ReadOptions
    work: _FrameWork
    indices: tuple[int, ...]
    headings: tuple[tuple[float, float, float], ...]
    finished: tuple[bool, ...]


#: A worker process's opened sequence: (key, source, its entries, the last entry, processor).
_OPENED: dict[str, Any] = {}


def _entries_at(chunk: _Chunk) -> tuple[FrameProcessor, Iterator[FrameEntry], FrameEntry | None]:
    """This worker's opened sequence and frame processor, positioned before ``chunk``'s
    first frame (opened again when the chunk is another run's, or lies behind)."""
    key = repr((str(chunk.path), chunk.format, chunk.read, chunk.work.config.as_dict()))
    state = _OPENED.get("state")
    first = chunk.indices[0]
    if state is None or state[0] != key or (state[2] is not None and state[2].index >= first):
        quiet = logging.getLogger("vcnav")
        level = quiet.level
        quiet.setLevel(logging.ERROR)  # the run has said what opening the sequence says
        try:
            source = open_sequence(chunk.path, chunk.format, chunk.read)
        finally:
            quiet.setLevel(level)
        state = (key, source.entries(), None, FrameProcessor(chunk.work.config))
        _OPENED["state"] = state
    return state[3], state[1], state[2]


def _run_chunk(chunk: _Chunk) -> list[_FrameOutput]:
    """A worker's task: read, scan and choose ``chunk``'s frames in order."""
    processor, entries, _last = _entries_at(chunk)
    out: list[_FrameOutput] = []
    for index, heading, finished in zip(chunk.indices, chunk.headings, chunk.finished,
                                        strict=True):  # fmt: skip
        entry = next(entries, None)
        while entry is not None and entry.index < index:
            entry = next(entries, None)
        if entry is None or entry.index != index:
            raise RuntimeError(f"frame {index} is not in the sequence as this worker read it")
        _OPENED["state"] = (*_OPENED["state"][:2], entry, processor)
        t0 = time.perf_counter()
        frame = entry.read()
        read_seconds = time.perf_counter() - t0
        a = np.asarray(heading, dtype=np.float64)
        out.append(_do_frame(processor, chunk.work, entry, frame, a, read_seconds, finished))
    return out


class _ChunkRunner:
    """The frames of a ``workers > 1`` run: the headings are taken here, in frame order,
    from the poses (the one state frames share); the frames are read, scanned and chosen
    on the executor's process pool (:func:`~vcnav_perception._shared.executor.run_tasks`)
    in chunks of :data:`CHUNK_FRAMES`, each worker opening the sequence itself; iterating
    yields every frame's :class:`_FrameOutput` in frame order (chunks that finish early
    wait, at most ``2 * workers`` of them)."""

    def __init__(self, path: Path, format: str, read: ReadOptions, config: SequenceConfig,
                 source: SequenceSource, limit: int | None, done: int, work: _FrameWork,
                 workers: int):  # fmt: skip
        self._open = (path, format, read, config, source, limit, done, work)
        self.workers = workers
        self._tasks: Iterator[tuple[int, Any, str | None]] | None = None

    def _chunks(self) -> Iterator[_Chunk]:
        """The chunks in frame order, made as the pool asks for them (the poses of a long
        recording are read while its first frames are scanned)."""
        path, format, read, config, source, limit, done, work = self._open
        processor = FrameProcessor(config)
        batch: list[tuple[int, tuple[float, float, float], bool]] = []

        def chunk() -> _Chunk:
            indices, headings, finished = zip(*batch, strict=True)
            batch.clear()
            return _Chunk(path, format, read, work, indices, headings, finished)

        for entry in source.entries():  # poses only: nothing is decoded here
            if limit is not None and entry.index >= limit:
                break
            processor.advance(entry.T_world_cam)
            a = processor.heading_for(entry.T_world_cam)
            batch.append((entry.index, (float(a[0]), float(a[1]), float(a[2])), entry.index < done))
            if len(batch) == CHUNK_FRAMES:
                yield chunk()
        if batch:
            yield chunk()

    def __iter__(self) -> Iterator[_FrameOutput]:
        from .._shared.executor import run_tasks

        sent: list[_Chunk] = []

        def chunks() -> Iterator[_Chunk]:
            for each in self._chunks():
                sent.append(each)  # the error message names a chunk's frames
                yield each

        self._tasks = run_tasks(_run_chunk, chunks(), workers=self.workers)
        waiting: dict[int, list[_FrameOutput]] = {}
        following = 0
        for index, outputs, error in self._tasks:
            if error is not None:
                first = sent[index].indices[0]
                raise RuntimeError(
                    f"frames {first}..{sent[index].indices[-1]}: {error}; the frames "
                    f"before {first} are kept: run again with --resume"
                )
            waiting[index] = outputs
            while following in waiting:
                yield from waiting.pop(following)
                following += 1

    def close(self) -> None:
        if self._tasks is not None:
            self._tasks.close()  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- rows
def _vector(v: NDArray[np.float64] | None) -> list[float]:
    return [math.nan] * 3 if v is None else np.asarray(v, dtype=np.float64).tolist()


def _row(result: FrameResult, file: str, n_cones: int) -> list[Any]:
    frame = result.frame
    pose = frame.T_world_cam
    free = result.free_fraction if result.scan is not None else np.full(n_cones, np.nan)
    stamp = "" if frame.timestamp is None else f"{frame.timestamp:.6f}"
    return csv_cells(
        [
            frame.index, stamp, file, result.valid_fraction, result.mode, result.reason,
            result.cone, *_vector(result.direction_cam), *_vector(result.direction_world),
            *_vector(result.heading_cam), *_vector(None if pose is None else pose[:3, 3]),
            *np.asarray(free, dtype=np.float64).tolist(),
        ]
    )  # fmt: skip


def _relative(source: str, base: str) -> str:
    """``source`` relative to the folder ``base`` (``base`` ends with a separator) when it
    lies in it (by name, no file-system calls: once per frame)."""
    return source[len(base) :].replace(os.sep, "/") if source.startswith(base) else source


def _base_dir(path: Path) -> Path:
    while any(c in str(path) for c in "*?["):
        path = path.parent
    return path if path.is_dir() else path.parent


# --------------------------------------------------------------------------- the run
def _fingerprint(path: Path, source: SequenceSource, read: ReadOptions, config: SequenceConfig,
                 columns: tuple[str, ...]) -> dict[str, Any]:  # fmt: skip
    read_values = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(read).items()}
    return {
        "sequence": str(path.resolve()) if "*" not in str(path) else str(path),
        "format": source.format,
        "read": read_values,
        "config": config.as_dict(),
        "columns": list(columns),
    }


def _check_same_run(state_path: Path, now: dict[str, Any]) -> None:
    before = read_json(state_path, what="run settings")
    check_resumed(
        before, now, file=state_path, hint="use the same options or --overwrite",
        sections=("read", "config"),
    )  # fmt: skip


def run_sequence(
    path: str | Path,
    out: str | Path | OutputFolder,
    *,
    format: str = "auto",
    read: ReadOptions | None = None,
    config: SequenceConfig | None = None,
    overlays: bool = False,
    video: str | Path | None = None,
    fps: float | None = None,
    rerun: str | Path | None = None,
    plots: bool = True,
    resume: bool = False,
    overwrite: bool = False,
    limit: int | None = None,
    progress: ProgressMode = False,
    log_every: float | None = None,
    report: Callable[[str], None] | None = None,
    workers: int = 1,
) -> SequenceRun:
    """Process a recorded depth sequence frame by frame (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The sequence (:func:`~vcnav_perception.sequences.detect_format`).
    out : str, Path or OutputFolder
        Output folder (checked as :class:`~vcnav_perception._shared.files.OutputFolder`: nothing is
        written, appended or deleted through a link below it).
    format : {'auto', 'tum', '7scenes', 'redwood', 'dir', 'rosbag'}
    read : ReadOptions, optional
        Intrinsics, depth scale, zero policy, poses, bag topic.
    config : SequenceConfig, optional
        Cones, clearance, switching rule, heading, goal, ...
    overlays : bool
        Write ``overlays/<index>.png`` per frame.
    video : str or Path, optional
        ``.mp4`` or ``.gif`` of the overlays, written frame by frame: a path inside ``out``
        (a relative one is taken relative to ``out``).
    fps : float, optional
        Video frame rate (default: real time from the timestamps, else 10).
    rerun : str or Path, optional
        An ``.rrd`` 3D recording for the Rerun viewer
        (:class:`~vcnav_perception.output.rerun_log.RerunRecorder`), written frame by frame; inside
        ``out`` as ``video`` is.
    plots : bool
        Write ``free_fraction.png``.
    resume, overwrite : bool
        Continue an interrupted run in ``out`` / start again over an earlier one (without
        either, an earlier run's ``frames.csv`` in ``out`` is an error).
    limit : int, optional
        Process only the first ``limit`` frames.
    progress : bool or {'bar', 'lines'}
        Progress on stderr (:class:`~vcnav_perception._shared.progress.Progress`):
        ``True``/``'bar'``
        a bar, ``'lines'`` a line every ``log_every`` seconds.
    log_every : float, optional
        Seconds between lines (default 5); given without ``progress``, it asks for lines.
    report : callable, optional
        Receives one-line messages: what was detected, where a resumed run continues.
    workers : int
        Processes that read, scan and choose (1: this process, with a reader thread; more:
        the executor's pool, :class:`_ChunkRunner`). The files are the same for any number
        (the timing in ``summary.json`` aside).

    Returns
    -------
    SequenceRun
    """
    read = read or ReadOptions()
    config = config or SequenceConfig()
    say = report or (lambda _line: None)
    if limit is not None and limit < 1:
        raise InputError(f"must be >= 1, got {limit}", field="limit")
    if resume and overwrite:
        raise InputError("resume and overwrite exclude each other", field="resume")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"must be an integer >= 1, got {workers!r}", field="workers")
    seq_path = Path(path)
    folder = out if isinstance(out, OutputFolder) else OutputFolder(out, field="out")
    out_dir = folder.root
    overlay_dir = folder.folder("overlays") if overlays else folder.path("overlays")
    video_path = None if video is None else folder.path(video, parents=True, field="video")
    rerun_file = None if rerun is None else folder.path(rerun, parents=True, field="rerun")
    source = open_sequence(seq_path, format, read)
    say(f"detected {source.describe()}" if format == "auto" else source.describe())
    columns = frame_columns(config.cones.count)
    header = ",".join(columns)
    csv_path, state_path = folder.path("frames.csv"), folder.path(STATE)
    records = _Records(folder, config.cones.shape)
    fingerprint = _fingerprint(seq_path, source, read, config, columns)
    done = 0
    if resume and csv_path.is_file():
        if state_path.is_file():
            _check_same_run(state_path, fingerprint)
        done = _resume_point(folder, header, records)
        say(f"resuming after {done} finished frames")
    elif csv_path.is_file() and not overwrite and not resume:
        raise InputError(
            "holds an earlier run: --resume continues it, --overwrite starts again",
            file=csv_path,
        )
    elif not overwrite and not csv_path.is_file() and os.path.lexists(folder.path("summary.json")):
        # no frames.csv: not a sequence run's (vcnav simulate's, say), so not ours to replace
        raise InputError(
            "holds another command's summary.json (no frames.csv of a sequence run), which this "
            "run would replace: choose another --out, or --overwrite to replace it",
            file=out_dir,
        )
    else:
        # an earlier run's files, each checked inside the folder (a link is removed, never
        # followed); overlays only by the names this command gives them
        for stale in ("frames.csv", RECORDS, "scans.npz", "summary.json", "free_fraction.png"):
            folder.unlink(stale)
        for png in folder.files("overlays", OVERLAY_NAME):
            folder.unlink(png.relative_to(out_dir))
        atomic_write_bytes(csv_path, (header + "\n").encode("utf-8"))
    atomic_write_bytes(state_path, (json.dumps(fingerprint, indent=2) + "\n").encode("utf-8"))
    records.open(done)

    processor = FrameProcessor(config)
    base = os.path.join(str(_base_dir(seq_path)), "")
    colour_range = config.max_range if math.isfinite(config.max_range) else 10.0
    timings: dict[str, list[float]] = {"read": [], "scan": [], "select": [], "frame": []}
    stream = None if video_path is None else _VideoStream(video_path, fps)
    recorder = None
    if rerun_file is not None:
        recorder = RerunRecorder(rerun_file, config.cones, goal=config.goal,
                                 name="vcnav sequence", field="rerun")  # fmt: skip
    total = source.count if limit is None or source.count is None else min(limit, source.count)
    mode = progress or ("lines" if log_every is not None else None)
    bar = Progress(total, "sequence", mode=mode, unit="frame", initial=done, every=log_every)
    complete = False
    depths = DepthSample()
    t_start = time.perf_counter()
    fh: TextIO = folder.open_append("frames.csv")  # type: ignore[assignment]
    work = _FrameWork(config, base, str(overlay_dir) if overlays else None,
                      stream is not None, recorder is not None, colour_range)  # fmt: skip
    # frames finished before a resume are read again too: the depth sample needs them
    if workers == 1:
        reader: Any = _ReadAhead(source.entries(), limit, lambda _: True)
        outputs = _serial_frames(reader, processor, work, done)
    else:
        reader = _ChunkRunner(seq_path, format, read, config, source, limit, done, work,
                              workers)  # fmt: skip
        outputs = iter(reader)
    try:
        rows = csv.writer(fh, lineterminator="\n")
        for output in outputs:
            depths.add_taken(output.sample)
            if stream is not None and output.image is not None:
                stream.append(output.image, output.timestamp)
            if recorder is not None and output.result is not None:
                recorder.log_sequence_frame(output.result)
            if output.index < done:  # finished earlier: read again for the depth sample,
                continue  # scanned again only for the video and Rerun
            assert output.row is not None  # a frame after the resume point has its row
            try:
                records.append(output.index, output.scan)
                rows.writerow(output.row)
                fh.flush()
            except OSError as exc:  # a full disk: what is finished stays, --resume goes on
                raise InputError(
                    f"cannot write ({exc.strerror or exc}); the {output.index} frames finished "
                    "before it are kept: free some space and run again with --resume",
                    file=csv_path,
                ) from exc
            for phase, seconds in output.timings.items():
                timings[phase].append(seconds)
            bar.update(1)
        complete = True
    finally:
        # by name, in this order (the video and the recording before the summary reads them)
        closing: dict[str, Callable[[], Any]] = {
            "reader": reader.close, "frames": fh.close, "records": records.close,
            "bar": bar.close,
        }  # fmt: skip
        if stream is not None:
            closing["video"] = stream.close
        if recorder is not None:
            closing["rerun"] = recorder.close
        elapsed = time.perf_counter() - t_start
        closing["files"] = lambda: _finish(
            folder,
            source,
            config,
            records,
            timings,
            elapsed,
            done,
            complete,
            plots,
            depths,
            workers,
        )
        # every step runs even when one fails (a full disk): the first error is raised
        values = _run_all(list(closing.values()), first_error=None if complete else "interrupted")
        finished = dict(zip(closing, values, strict=True))
    written_video, written_rerun = finished.get("video"), finished.get("rerun")
    files = finished["files"]
    if overlays:
        files["overlays"] = overlay_dir
    if written_video is not None:
        files["video"] = written_video
    if written_rerun is not None:
        files["rerun"] = written_rerun
    return SequenceRun(json.loads(folder.path("summary.json").read_text(encoding="utf-8")), files)


#: The names of overlay images (the only files a fresh run deletes in ``overlays/``).
OVERLAY_NAME = r"[0-9]{6,}\.png"


def _run_all(steps: list[Callable[[], Any]], *, first_error: str | None) -> list[Any]:
    """Call every step, even after one raised; returns their values, or raises the first
    error once all have run. ``first_error`` set: an error is already on its way out (the
    run was interrupted), and these steps' own errors are only logged."""
    import logging

    values: list[Any] = []
    error: BaseException | None = None
    for step in steps:
        try:
            values.append(step())
        except Exception as exc:  # re-raised below, once the other steps have run
            values.append(None)
            if error is None and first_error is None:
                error = exc
            else:  # the error on its way out says what is kept; --resume rebuilds the rest
                logging.getLogger("vcnav").debug("while closing the run: %s", exc)
    if error is not None:
        raise error
    return values


# --------------------------------------------------------------------------- overlays
def _overlay(result: FrameResult, config: SequenceConfig, colour_range: float) -> NDArray[np.uint8]:
    frame = result.frame
    stamp = "" if frame.timestamp is None else f"  t = {frame.timestamp:.3f} s"
    caption = f"#{frame.index}{stamp}  {result.mode}"
    if result.cone >= 0:
        caption += f"  cone {result.cone}"
    if result.mode == "invalid":
        caption += f": {result.reason}"
    elif math.isfinite(result.valid_fraction):
        caption += f"  valid {100 * result.valid_fraction:.0f} %"
    return frame_overlay(
        frame.depth,
        frame.camera,
        config.cones,
        result.scan,
        direction=result.direction_cam,
        caption=caption,
        max_range=colour_range,
    )


def _png(image: NDArray[np.uint8]) -> bytes:
    import cv2

    ok, data = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - OpenCV always encodes uint8 BGR
        raise RuntimeError("OpenCV could not encode an overlay")
    return bytes(data.tobytes())


class _VideoStream:
    """A :class:`~vcnav_perception.output.overlay.VideoWriter` whose frame rate, when not given, is
    taken from the first frames' times (at most :attr:`PROBE` frames wait for it)."""

    PROBE = 8

    def __init__(self, path: Path, fps: float | None):
        self.path, self.fps = path, fps
        self._writer: Any = None
        self._waiting: list[NDArray[np.uint8]] = []
        self._times: list[float] = []
        if fps is not None:
            self._open(fps)

    def _open(self, fps: float) -> None:
        self._writer = VideoWriter(self.path, fps)
        size = None
        for image in self._waiting:
            size = size or image.shape[:2]
            self._writer.append(_fit(image, size))
        self._waiting = []

    def append(self, image: NDArray[np.uint8], t: float | None) -> None:
        if self._writer is not None:
            size = self._writer.size
            self._writer.append(image if size is None else _fit(image, (size[1], size[0])))
            return
        self._waiting.append(image)
        self._times.append(math.nan if t is None else t)
        if len(self._waiting) >= self.PROBE:
            self._open(_real_time_fps(self._times))

    def close(self) -> Path | None:
        if self._writer is None:
            if not self._waiting:
                return None
            self._open(_real_time_fps(self._times))
        return self._writer.close()


def _fit(image: NDArray[np.uint8], shape: tuple[int, int]) -> NDArray[np.uint8]:
    """``image`` at ``shape = (H, W)`` (a frame of another size in a video)."""
    if image.shape[:2] == tuple(shape):
        return image
    import cv2

    return np.asarray(cv2.resize(image, (shape[1], shape[0])), dtype=np.uint8)


def _real_time_fps(times: list[float]) -> float:
    """Frames per second from frame times (10 when they do not say), within [1, 60]."""
    steps = np.diff(np.asarray(times, dtype=np.float64))
    steps = steps[np.isfinite(steps) & (steps > 0)]
    return float(np.clip(1.0 / np.median(steps), 1.0, 60.0)) if steps.size else 10.0


# --------------------------------------------------------------------------- the end
def _read_rows(csv_path: Path) -> list[dict[str, str]]:
    """The complete rows of ``frames.csv`` (a last line cut off by an interruption or a
    full disk is not a row: ``--resume`` cuts it too)."""
    data = csv_path.read_bytes()
    text = data[: data.rfind(b"\n") + 1].decode("utf-8", errors="replace")
    return list(csv.DictReader(io.StringIO(text, newline="")))


def _finish(
    folder: OutputFolder,
    source: SequenceSource,
    config: SequenceConfig,
    records: _Records,
    timings: dict[str, list[float]],
    elapsed: float,
    resumed_from: int,
    complete: bool,
    plots: bool,
    depths: DepthSample,
    workers: int = 1,
) -> dict[str, Path]:
    """``scans.npz``, ``summary.json`` and the plot, from what is on disk (and the depth
    sample of every frame read)."""
    out_dir = folder.root
    rows = _read_rows(folder.path("frames.csv"))
    data = records.read()[: len(rows)]
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        free=data["free"].astype(bool),
        known=data["known"].astype(bool),
        range=data["range"].astype(np.float32),
        frame_index=data["index"].astype(np.int64),
    )
    files = {
        "frames": out_dir / "frames.csv",
        "scans": atomic_write_bytes(out_dir / "scans.npz", buf.getvalue()),
    }
    modes = Counter(r["mode"] for r in rows)
    reasons = Counter(r["reason"] for r in rows if r["mode"] == "invalid")
    valid = np.array([float(r["valid_fraction"]) for r in rows if r["valid_fraction"]])
    camera = source.camera
    processed = len(timings["frame"])
    counts = {m: modes.get(m, 0) for m in ("avoidance", "destination", "fallback", "invalid")}
    scene_depth = depths.summary()
    note = cone_height_note(counts, config.cones.height, scene_depth)
    warnings = [w for w in (note, principal_point_note(camera)) if w is not None]
    posed = sum(1 for r in rows if r["cam_x"])
    if 0 < posed < len(rows):  # a pose source that covers only part of the sequence
        warnings.append(
            f"{len(rows) - posed} of {len(rows)} frames have no pose (their world columns are "
            "empty): the pose source does not cover their times (--poses, --pose-tolerance)"
        )
    for warning in warnings:
        log.warning("%s", warning)
    summary = {
        "sequence": str(source.path),
        "format": source.format,
        "source": source.details(),
        "camera": camera.as_dict(),
        "frames": len(rows),
        "complete": complete,
        "modes": counts,
        "scene_depth": scene_depth,
        "warnings": warnings,
        "invalid_reasons": dict(reasons.most_common()),
        "valid_fraction": {
            "mean": round(float(valid.mean()), 6) if valid.size else None,
            "min": round(float(valid.min()), 6) if valid.size else None,
            "max": round(float(valid.max()), 6) if valid.size else None,
        },
        "config": config.as_dict(),
        "resumed_from": resumed_from,
        "frames_processed": processed,
        "frames_per_s": round(processed / elapsed, 3) if processed and elapsed > 0 else None,
        "workers": workers,
        "timing_ms": {phase: timing_ms(v) for phase, v in timings.items()},
    }
    files["summary"] = write_json(out_dir / "summary.json", summary)
    if plots and len(rows):
        # deferred: matplotlib: loaded only when a figure is drawn
        from ..output.plots import plot_free_fraction

        x = np.array([float(r["timestamp"]) if r["timestamp"] else math.nan for r in rows])
        xlabel = "time [s]"
        if not np.all(np.isfinite(x)):
            x, xlabel = np.arange(len(rows), dtype=np.float64), "frame"
        fractions = data["free"].astype(np.float64).mean(axis=2)
        invalid = np.array([r["mode"] == "invalid" for r in rows])
        fractions[invalid] = np.nan
        files["plot"] = plot_free_fraction(
            x,
            fractions,
            [r["mode"] for r in rows],
            config.cones.half_angles_deg,
            out_dir / "free_fraction.png",
            xlabel=xlabel,
        )
    return files
