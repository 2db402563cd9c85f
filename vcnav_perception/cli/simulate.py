"""``vcnav simulate``: fly one scenario."""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._shared.errors import InputError
from .._shared.files import OutputFolder
from ..output.outputs import write_run
from ..output.overlay import RunVideo
from ..output.rerun_log import RerunRecorder
from ..sequences.recording import TumRecorder
from ..simulation import Simulation
from .options import (
    _add,
    _add_camera_options,
    _add_cone_options,
    _add_prediction_option,
    _json_flag,
    _print_json,
    _progress,
    _quiet,
    _scenario,
)

__all__: list[str] = []

log = logging.getLogger("vcnav")

#: What ``--help`` ends with.
EXAMPLE = (
    "vcnav simulate fig09_moving --planner vcone --perception depth "
    "--video run.mp4 --out vcnav-out/fig09"
)


class _Observers:
    """The ``on_step`` observers of ``vcnav simulate`` (video, TUM recording, Rerun), closed
    together at the end (or dropped when the run fails)."""

    def __init__(self) -> None:
        self.items: list[Any] = []
        self.video: Any = None
        self.recorder: Any = None
        self.rerun: Any = None

    def add(self, observer: Any) -> Any:
        self.items.append(observer)
        return observer

    def __call__(self, record: Any) -> None:
        for observe in self.items:
            observe(record)

    def close(self) -> dict[str, Any]:
        """Finish every output; what each wrote."""
        done: dict[str, Any] = {}
        if self.recorder is not None:
            self.recorder.close()
            done["record"] = {"path": self.recorder.out, "frames": self.recorder.frames}
        for name in ("video", "rerun"):
            item = getattr(self, name)
            if item is not None:
                path = item.close()
                if path is not None:
                    done[name] = {"path": path, "frames": item.frames}
        return done

    def abort(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        for item in (self.video, self.rerun):
            if item is not None:
                item.abort()


def _simulate_observers(args: argparse.Namespace, sim: Any, scenario: Any, out: Any) -> _Observers:
    """What ``--video``, ``--record`` and ``--rerun`` ask for, checked before the run:
    the video and the recording are files inside the output folder ``out`` (an
    :class:`~vcnav_perception._shared.files.OutputFolder`; a relative path is relative to it),
    ``--record`` a folder of its own."""
    observers = _Observers()
    planner_name = sim.planner.name
    if args.rerun:
        rrd = out.path(args.rerun, parents=True, field="--rerun")
        observers.rerun = observers.add(
            RerunRecorder(
                rrd, scenario.cones, obstacles=scenario.obstacles, goal=scenario.uav.goal,
                uav_radius=scenario.uav.radius, every=args.record_every, name=scenario.name,
            )
        )  # fmt: skip
    if args.chase and not args.video:
        raise InputError("needs --video (the chase view goes beside the video's frames)",
                         field="--chase")  # fmt: skip
    if not (args.record or args.video):
        return observers
    flag = "--record" if args.record else "--video"
    if sim.perception is None:
        raise InputError(
            f"needs a planner that scans the cones ({planner_name} does not)", field=flag
        )
    sim.observe()  # the first scan (reused by the first step) tells whether it has images
    if sim.perception.frame is None:
        raise InputError(
            f"needs a camera perception such as depth ({sim.perception.name} has no images)",
            field=flag,
        )
    if args.video:
        video = out.path(args.video, parents=True, field="--video")
        observers.video = observers.add(
            RunVideo(
                video,
                scenario.cones,
                fps=1.0 / (scenario.dt * args.record_every),  # real time
                every=args.record_every,
                max_range=scenario.camera.max_range,
                chase=scenario.obstacles if args.chase else None,
                goal=scenario.uav.goal,
                uav_radius=scenario.uav.radius,
            )
        )
    if args.record:
        OutputFolder(args.record, field="--record").claim("simulate --record")
        cam = scenario.camera
        # the recorded images' camera: the sensor's, if it lowers the resolution
        shot = cam.camera if cam.sensor is None else cam.sensor.camera_for(cam.camera)
        observers.recorder = observers.add(
            TumRecorder(
                args.record,
                shot,
                mount=cam.mount,
                every=args.record_every,
                min_range=cam.min_range,
            )
        )
    return observers


def _cmd_simulate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    scenario = _scenario(args.scenario, args)
    if args.stop_on_collision:
        scenario = replace(
            scenario, termination=replace(scenario.termination, stop_on_collision=True)
        )
    if args.record_every < 1:
        raise InputError(f"must be >= 1, got {args.record_every}", field="--record-every")
    sim = Simulation(scenario, args.planner, args.perception, integrator=args.integrator)
    planner_name = sim.planner.name
    out = Path(args.out or f"vcnav-out/{scenario.name}-{planner_name}")
    folder = OutputFolder(out, field="--out")
    folder.claim("simulate")  # before any work: never into another command's folder
    if sim.perception is None and args.perception:
        log.warning(
            "%s does not use a cone scan; --perception %s is not used",
            planner_name,
            args.perception,
        )
    observers = _simulate_observers(args, sim, scenario, folder)
    t0 = time.perf_counter()
    try:
        result = sim.run(progress=_progress(args), on_step=observers if observers.items else None)
    except BaseException:
        observers.abort()
        raise
    extra = observers.close()
    files = write_run(result, out, plots=not args.no_plots)
    s = result.summary
    if args.json:
        _print_json({"summary": s, "out": out, "files": files, **extra})
        return 0
    to_goal = "-" if s["time_to_goal_s"] is None else f"{s['time_to_goal_s']} s"
    clearance = "-" if s["min_clearance_m"] is None else f"{s['min_clearance_m']:.3f} m"
    print(
        f"{s['scenario']} [{s['planner']} / {s['perception']}]: {s['outcome']}; "
        f"collisions {s['collisions']}, min clearance {clearance}, "
        f"time to goal {to_goal}, {s['steps']} steps "
        f"({s['timing_ms']['step']['median']:.2f} ms median) in {time.perf_counter() - t0:.1f} s"
    )
    print(f"wrote {', '.join(p.name for p in files.values())} to {out}")
    if "record" in extra:
        print(f"recorded {extra['record']['frames']} depth frames (TUM RGB-D layout) to "
              f"{args.record}")  # fmt: skip
    if "video" in extra:
        print(f"wrote {extra['video']['frames']} overlay frames to {extra['video']['path']}")
    if "rerun" in extra:
        rrd = extra["rerun"]["path"]
        print(f"wrote a 3D recording of {extra['rerun']['frames']} steps to {rrd} "
              f"(open it with: rerun {rrd})")  # fmt: skip
    return 0


def _add_simulate_parser(sub: Any, planner_names: Sequence[str], perception_names: Sequence[str]
                         ) -> None:  # fmt: skip
    p = _add(
        sub,
        "simulate",
        "fly one scenario and write summary.json, trajectory.csv and plots",
        example=EXAMPLE,
    )
    p.add_argument(
        "scenario", help="scenario YAML file, or the name of a built-in one (see vcnav list)"
    )
    p.add_argument(
        "--planner", choices=planner_names, help="default: the scenario's (vcone-modified)"
    )
    p.add_argument("--perception", choices=perception_names, help="default: the scenario's")
    _add_prediction_option(p)
    p.add_argument(
        "--integrator", choices=("geodesic", "euler"), help="default: the scenario's (geodesic)"
    )
    p.add_argument("--duration", type=float, metavar="S", help="simulated time limit [s]")
    p.add_argument(
        "--stop-on-collision", action="store_true", help="end the run at the first collision"
    )
    p.add_argument(
        "--out", metavar="DIR", help="output directory (default vcnav-out/<scenario>-<planner>)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--record", metavar="DIR", help="write the depth frames as a TUM RGB-D-style sequence"
    )
    p.add_argument(
        "--video", metavar="FILE",
        help="write cone overlays on the depth frames, streamed: .mp4 (H.264, needs the "
        "video extra) or .gif (small clips); a file inside --out (relative to it)",
    )  # fmt: skip
    p.add_argument(
        "--chase", action="store_true",
        help="with --video: a chase-camera view of the scene (meshes, UAV, path, chosen "
        "direction) beside every frame",
    )  # fmt: skip
    p.add_argument(
        "--rerun", metavar="FILE.rrd",
        help="write a 3D recording for the Rerun viewer: meshes, UAV, path, cones, depth "
        "and points per step (needs the rerun extra); inside --out, as --video",
    )  # fmt: skip
    p.add_argument(
        "--record-every", type=int, default=1, metavar="N",
        help="record, film and log to Rerun every N-th step (default %(default)s)",
    )  # fmt: skip
    _json_flag(p, "the summary and the files written")
    _quiet(p)
    _add_cone_options(p)
    _add_camera_options(p)
    p.set_defaults(func=_cmd_simulate)
