"""``vcnav accuracy``: perception accuracy against ground truth."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .._shared.errors import InputError
from .._shared.files import OutputFolder
from ..evaluation.accuracy import (
    CLOSED_LOOP_PLANNERS,
    CLOSED_LOOP_SEEDS,
    EVERY,
    REFERENCES,
    AccuracyJob,
    ClosedLoop,
    Sweep,
    best_preprocessing,
    empty_rate_note,
    make_source,
    recorded_sequence,
    recording_source,
    summarise,
)
from ..evaluation.reference import TSDFConfig
from ..output.outputs import read_csv_rows
from ..registry import vision_cone_planners
from ..scenario import load_scenario
from ..vision.cones import VisionCones
from ..vision.scan import UNKNOWN_POLICIES
from .options import (
    _add,
    _add_cone_options,
    _apply_overrides,
    _half_angles,
    _list_arg,
    _progress,
    _quiet,
)
from .sequence import _add_reading_options, _read_options

__all__: list[str] = []

#: What ``--help`` ends with.
EXAMPLE = (
    "vcnav accuracy fig08_single --sensor none,kinect_v1 --filter none,median --out vcnav-accuracy"
)


def _cmd_accuracy(args: argparse.Namespace) -> int:
    flags = {
        "sensors": "--sensor",
        "filters": "--filter",
        "noise_scales": "--noise-scales",
        "planners": "--planners",
        "voxel_size": "--voxel",
        "max_depth": "--max-depth",
        "depth_scale": "--depth-scale",
        "pose_tolerance": "--pose-tolerance",
        "seed": "--seed",
        "seeds": "--seeds",
    }

    def numbers(text: str, flag: str, kind: type) -> tuple[Any, ...]:
        try:
            return tuple(kind(v) for v in _list_arg(text, flag))
        except ValueError:
            raise InputError(f"must be comma-separated numbers, got {text!r}", field=flag) from None

    def checked(make: Any) -> Any:
        """``make()``, its errors naming the command-line flag instead of the field (an
        error about a file is left as it is)."""
        try:
            return make()
        except InputError as exc:
            if exc.file is not None:
                raise
            flag = flags.get((exc.field or "").split("[")[0], exc.field)
            raise InputError(exc.reason, field=flag) from exc

    from dataclasses import replace

    folder = OutputFolder(args.out, field="--out")  # before any work
    folder.claim("accuracy")  # never into another command's folder
    out = folder.root
    if args.workers < 1:
        raise InputError(f"must be an integer >= 1, got {args.workers}", field="--workers")
    scales = numbers(args.noise_scales, "--noise-scales", float)
    sweep = Sweep(
        sensors=_list_arg(args.sensor, "--sensor"),
        noise_scales=scales,
        filters=_list_arg(args.filter, "--filter"),
        seed=args.seed,
    )
    checked(sweep.configurations)  # every name checked before any work
    if args.every < 1:
        raise InputError(f"must be >= 1, got {args.every}", field="--every")
    tsdf = checked(lambda: TSDFConfig(voxel_size=args.voxel, max_depth=args.max_depth))
    scenario = None
    recording = recorded_sequence(args.source)
    if recording is not None:
        half = None if args.half_angles is None else _half_angles(args.half_angles)
        cones = VisionCones().with_overrides(
            height=args.cone_height, half_angles_deg=half, boundaries=args.boundaries
        )
        read = checked(lambda: _read_options(args))
        source, sweep = checked(
            lambda: recording_source(
                recording, sweep, args.reference, cones=cones, clearance=args.clearance,
                tsdf=tsdf, format=args.format, read=read, unknown=args.unknown,
            )
        )  # fmt: skip
        print(f"vcnav: reading {source.description}", file=sys.stderr)
    else:
        scenario = _apply_overrides(load_scenario(args.source), args)
        if args.unknown is not None:
            perception = replace(scenario.perception, unknown=args.unknown)
            scenario = replace(scenario, perception=perception)
        source = make_source(
            scenario, args.reference, every=args.every, planner=args.planner, tsdf=tsdf
        )
    closed = None
    if args.closed_loop:
        if scenario is None:
            raise InputError(
                "flies a scenario; SOURCE is a recorded sequence", field="--closed-loop"
            )
        closed = ClosedLoop(
            (scenario,),
            planners=_list_arg(args.planners, "--planners"),
            sensors=sweep.sensors,
            filters=sweep.filters,
            seeds=numbers(args.seeds, "--seeds", int),
        )
        checked(closed.flights)
    report = AccuracyJob(source, sweep, out, closed).run(
        resume=args.resume, progress=_progress(args), workers=args.workers
    )
    pooled = summarise(read_csv_rows(out / "accuracy.csv"))
    note = empty_rate_note(pooled, json.loads((out / "accuracy.json").read_text("utf-8")))
    if note:
        print(f"vcnav: {note.replace('**', '').replace('`', '')}", file=sys.stderr)
    for best in best_preprocessing(pooled):
        b, raw = best["best"], best["raw"]
        line = (
            f"{best['sensor']}: best preprocessing {b['filter']} (false-free rate "
            f"{b['false_free_rate']:.4f}, precision {b['precision']:.4f})"
        )
        if raw is not None and raw is not b:
            line += f"; raw {raw['false_free_rate']:.4f}, {raw['precision']:.4f}"
        print(line)
    print(f"wrote accuracy.csv, {report.name} and figures to {out}/")
    return 0


def _add_accuracy_parser(sub: Any) -> None:
    p = _add(
        sub,
        "accuracy",
        "perception accuracy: sensor models x preprocessing against ground truth",
        example=EXAMPLE,
    )
    p.add_argument(
        "source",
        help="a scenario (file or built-in name: exact reference) or a recorded sequence "
        "(directory or bag: TSDF reference)",
    )
    sweep = Sweep()  # the defaults a pipeline's accuracy job has too
    p.add_argument(
        "--sensor",
        default=",".join(sweep.sensors),
        help="comma-separated sensor models: none, kinect_v1, d435, with +TYPE:VALUE terms "
        "(d435+dropout:0.05, kinect_v1+resolution:320x240) (default %(default)s)",
    )
    p.add_argument(
        "--noise-scales",
        default=",".join(f"{k:g}" for k in sweep.noise_scales),
        metavar="K,...",
        help="multipliers of each sensor's axial noise (default %(default)s)",
    )
    p.add_argument(
        "--filter",
        default=",".join(sweep.filters),
        help="comma-separated preprocessing: none, median, bilateral, close, inpaint, and "
        "chains like inpaint+median (default %(default)s)",
    )
    p.add_argument(
        "--reference",
        choices=REFERENCES,
        help="default: exact for a scenario, tsdf for a sequence",
    )
    p.add_argument(
        "--every",
        type=int,
        default=EVERY,
        metavar="N",
        help="score every N-th state of the scenario's flight (default %(default)s)",
    )
    p.add_argument(
        "--planner",
        choices=vision_cone_planners(),
        help="the planner flown (default: the scenario's)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=sweep.seed,
        help="seed of the sensor noise (default %(default)s)",
    )
    p.add_argument(
        "--unknown",
        choices=UNKNOWN_POLICIES,
        help="the measured scans' unknown boundaries: blocked, free, or near (default: the "
        "scenario's, near: blocked, and holes of invalid pixels read as surfaces at the "
        "clearance when the sensor model's minimum range exceeds it)",
    )
    tsdf = TSDFConfig()
    p.add_argument(
        "--voxel",
        type=float,
        default=tsdf.voxel_size,
        metavar="M",
        help=f"TSDF voxel size [m] (default {tsdf.voxel_size:g})",
    )
    p.add_argument(
        "--max-depth",
        type=float,
        default=tsdf.max_depth,
        metavar="M",
        help=f"TSDF: depths beyond are not fused [m] (default {tsdf.max_depth:g})",
    )
    p.add_argument(
        "--closed-loop",
        action="store_true",
        help="also fly the scenario on every sensor and preprocessing",
    )
    planners = ",".join(CLOSED_LOOP_PLANNERS)
    seeds = ",".join(map(str, CLOSED_LOOP_SEEDS))
    p.add_argument(
        "--planners", default=planners, help=f"closed loop: planners (default {planners})"
    )
    p.add_argument("--seeds", default=seeds, help=f"closed loop: noise seeds (default {seeds})")
    p.add_argument(
        "--out",
        default="vcnav-accuracy",
        metavar="DIR",
        help="output directory (default %(default)s)",
    )
    p.add_argument(
        "--resume", action="store_true", help="keep the rows already in DIR and compute the rest"
    )
    p.add_argument(
        "--workers", type=int, default=1, metavar="N",
        help="processes that score the frames (default %(default)s; accuracy.csv is the same)",
    )  # fmt: skip
    _quiet(p)
    _add_reading_options(p)
    _add_cone_options(p)
    p.set_defaults(func=_cmd_accuracy)
