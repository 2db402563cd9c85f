"""``vcnav sequence``: a recorded depth sequence through the cones (and the reading
options ``vcnav bench sequence`` shares)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._shared.errors import InputError
from .._shared.files import OutputFolder
from ..sequences.base import ReadOptions
from ..sequences.job import JOB_KEYS, sequence_job
from ..sequences.readers import SEQUENCE_FORMATS
from ..vision.scan import UNKNOWN_POLICIES
from .options import _add, _add_cone_options, _progress, _quiet

__all__: list[str] = []

#: What ``--help`` ends with.
EXAMPLE = "vcnav sequence data/sequences/fig08_single_depth --video seq.mp4 --out vcnav-out/seq"


_SEQUENCE_FLAGS = {"half_angles_deg": "--half-angles", "height": "--cone-height", "path": "PATH"}


def _add_reading_options(p: argparse.ArgumentParser) -> None:
    """How to read a recorded sequence: ``--format`` and the reading group (``vcnav
    sequence``, ``vcnav accuracy``)."""
    p.add_argument(
        "--format",
        choices=("auto", *SEQUENCE_FORMATS),
        default="auto",
        help="the layout (default: detected, and printed)",
    )
    g = p.add_argument_group("reading")
    g.add_argument(
        "--intrinsics",
        metavar="SPEC",
        help="fx,fy,cx,cy, a 3x3 K text file, an "
        "Open3D intrinsic JSON or a camera.yaml (overrides the sequence's)",
    )
    g.add_argument(
        "--depth-scale",
        type=float,
        metavar="S",
        help="raw units per metre of 16-bit images (TUM 5000, millimetres 1000)",
    )
    g.add_argument(
        "--zero",
        choices=("unknown", "far"),
        help="what a raw 0 is: unknown (default for real sensors; counts as blocked) "
        "or far (no return); default: the sequence's camera.yaml, else unknown",
    )
    g.add_argument(
        "--poses",
        metavar="FILE",
        help="pose file: 't tx ty tz qx qy qz qw' (TUM, by "
        "time) or 'tx ty tz qx qy qz qw' (one line per frame); camera-to-world",
    )
    g.add_argument(
        "--pose-tolerance",
        type=float,
        metavar="S",
        help="a timestamped pose is interpolated between the two bracketing poses "
        "when both are within S seconds of the frame, else the nearest within S "
        f"(default {ReadOptions.pose_tolerance:g})",
    )
    g.add_argument("--topic", help="the depth topic of a bag (default: the only one)")


def _read_options(args: argparse.Namespace) -> Any:
    """The :class:`~vcnav_perception.sequences.ReadOptions` of the reading flags."""
    pose_tolerance = args.pose_tolerance
    if pose_tolerance is None:
        pose_tolerance = ReadOptions.pose_tolerance
    return ReadOptions(
        intrinsics=args.intrinsics,
        depth_scale=args.depth_scale,
        zero=args.zero,
        poses=args.poses,
        pose_tolerance=pose_tolerance,
        topic=args.topic,
    )


def _add_sequence_options(p: argparse.ArgumentParser, *, outputs: bool = True) -> None:
    """The flags of ``vcnav sequence`` (and of ``vcnav bench sequence``, without outputs)."""
    p.add_argument(
        "path",
        metavar="PATH",
        help="the sequence: a folder, a bag, a depth image or a quoted glob ('frames/*.png')",
    )
    _add_reading_options(p)
    g = p.add_argument_group("processing (defaults: the simulation's)")
    g.add_argument(
        "--scenario",
        metavar="SCENARIO",
        help="take cones, clearance, planner, "
        "unknown policy, camera limits and goal from a scenario file or name",
    )
    g.add_argument(
        "--planner",
        metavar="NAME",
        help="a planner that decides from the cone scan: vcone (original switching), "
        "vcone-modified or a plug-in (default vcone, or the scenario's)",
    )
    g.add_argument(
        "--heading",
        metavar="axis|motion|X,Y,Z",
        help="cone axis: the optical axis "
        "(default), the direction of motion from the poses, or a camera-frame vector",
    )
    g.add_argument(
        "--goal",
        metavar="X,Y,Z",
        help="world-frame goal (needs poses; default: "
        "straight ahead); breaks ties and is the destination direction",
    )
    g.add_argument(
        "--unknown",
        choices=UNKNOWN_POLICIES,
        help="unknown boundaries: blocked, free, or near (default: blocked, and holes of "
        "invalid pixels read as surfaces at the clearance when --min-range exceeds it)",
    )
    g.add_argument(
        "--all-free",
        choices=("keep-heading", "run-middle"),
        help="a fully free innermost cone while avoiding (default keep-heading)",
    )
    g.add_argument(
        "--sampling", choices=("bilinear", "nearest"),
        help="how a boundary reads its depth sample (default bilinear)",
    )  # fmt: skip
    g.add_argument("--min-range", type=float, metavar="M", help="nearer depths are unknown")
    g.add_argument("--max-range", type=float, metavar="M", help="farther depths are no return")
    _add_cone_options(p)
    g = p.add_argument_group("outputs")
    g.add_argument("--limit", type=int, metavar="N", help="only the first N frames")
    if outputs:
        g.add_argument(
            "--out", metavar="DIR", help="output folder (default vcnav-out/sequence-<name>)"
        )
        g.add_argument("--overlays", action="store_true", help="DIR/overlays/<index>.png per frame")
        g.add_argument(
            "--video", metavar="FILE",
            help="overlay video, streamed frame by frame: .mp4 (H.264, needs the video "
            "extra) or .gif; a file inside --out (a relative path is relative to it)",
        )  # fmt: skip
        g.add_argument(
            "--rerun", metavar="FILE.rrd",
            help="3D recording for the Rerun viewer: camera poses, depth, points and cone "
            "scans per frame (needs the rerun extra); inside --out, as --video",
        )  # fmt: skip
        g.add_argument("--fps", type=float, help="video frame rate (default: real time, else 10)")
        g.add_argument("--no-plots", action="store_true", help="skip free_fraction.png")
        g.add_argument("--resume", action="store_true", help="continue an interrupted run in DIR")
        g.add_argument("--overwrite", action="store_true", help="start again over a run in DIR")
        g.add_argument(
            "--workers", type=int, metavar="N",
            help="processes that read and scan frames (default 1; the files are the same)",
        )  # fmt: skip
    _quiet(p)


def _flag_error(exc: InputError) -> InputError:
    """A sequence job's error with its key turned into the flag (``depth_scale`` ->
    ``--depth-scale``), also where it names a file (``DIR: out: cannot create folder`` ->
    ``DIR: --out: ...``); a file's own fields (``line 3``) are left as they are."""
    if exc.field is None or (exc.file is not None and exc.field not in JOB_KEYS):
        return exc
    flag = _SEQUENCE_FLAGS.get(exc.field, "--" + exc.field.replace("_", "-"))
    return InputError(exc.reason, file=exc.file, field=flag)


def _sequence_job(args: argparse.Namespace, **fixed: Any) -> Any:
    """The :class:`~vcnav_perception.sequences.job.SequenceJob` of the parsed flags."""
    values = {key: getattr(args, key, None) for key in JOB_KEYS}
    values["half_angles_deg"] = args.half_angles
    values["plots"] = not getattr(args, "no_plots", False)
    values.update(fixed)
    return sequence_job(values)


def _cmd_sequence(args: argparse.Namespace) -> int:
    try:
        job = _sequence_job(args)
        # before any frame is read: never into another command's folder
        OutputFolder(job.out, field="--out").claim(
            "sequence", replace=job.overwrite, flag="--overwrite"
        )
        run = job.run(
            progress=_progress(args),
            report=lambda line: print(line, flush=True),
        )
    except InputError as exc:
        raise _flag_error(exc) from exc
    s = run.summary
    modes = ", ".join(f"{n} {m}" for m, n in s["modes"].items() if n)
    rate = "" if s["frames_per_s"] is None else f" ({s['frames_per_s']:.1f} frames/s)"
    state = "" if s["complete"] else " (interrupted)"
    print(f"{s['frames']} frames{state}: {modes}{rate}")
    print(f"wrote {_names_in(run.files.values(), job.out)} to {job.out}")
    return 0


def _names_in(paths: Any, folder: Path) -> str:
    """The paths, relative to ``folder`` (where they all are), for the final line."""
    import os

    top = os.path.abspath(folder)
    return ", ".join(Path(os.path.relpath(os.path.abspath(p), top)).as_posix() for p in paths)


def _add_sequence_parser(sub: Any) -> None:
    """``vcnav sequence``."""
    p = _add(
        sub,
        "sequence",
        "process a recorded depth sequence: frames.csv, scans.npz, summary.json",
        example=EXAMPLE,
        description="Every frame of a recorded depth sequence (TUM RGB-D, 7-Scenes/3DMatch, "
        "Redwood/Open3D, a folder of depth images, a ROS 1/2 bag) through the vision cones: "
        "the scan, the switching rule and the direction, as in simulation. Timestamped poses "
        "are interpolated between the two bracketing ground-truth poses (see --pose-tolerance).",
    )
    _add_sequence_options(p)
    p.set_defaults(func=_cmd_sequence)
