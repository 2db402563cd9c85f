"""Redwood / Open3D layout.

``depth/*.png``
    16-bit depth in millimetres (scale 1000), in name order (numbers by value).
``*.log`` (optional)
    Open3D's trajectory log: per pose a metadata line ``i i i+1`` and 4 lines of the 4x4
    ``T_world_cam``; the first number is the index of the depth image it belongs to.
    Which log (:func:`choose_log`): ``trajectory.log`` (the camera trajectory), else a log
    whose name holds ``traj``, else any other log but ``odometry.log``; ``odometry.log``
    (Open3D's frame-to-frame odometry, not camera poses) only when it is the only one, with
    a warning. The file used is said on stderr and in ``summary.json`` (``poses``,
    ``pose_choice``). Poses are checked by :mod:`vcnav_perception.camera.poses`.
Intrinsics
    ``--intrinsics``, else an Open3D ``PinholeCameraIntrinsic`` JSON in the folder
    (``camera_intrinsic.json`` or any ``*.json`` holding ``intrinsic_matrix``). Redwood's
    own scenes use the PrimeSense defaults: ``--intrinsics 525,525,319.5,239.5``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.errors import InputError
from .._shared.textfiles import read_text
from ..camera.pinhole import PinholeCamera
from ..camera.poses import PoseRepairs
from .base import (
    Cameras,
    Decoding,
    FrameEntry,
    ReadOptions,
    decoding_for,
    depth_folder_files,
    file_details,
    file_entry,
    find_intrinsics,
    missing_intrinsics,
    nominal_camera,
    read_camera_yaml,
    read_untimed_pose_file,
)

__all__ = ["RedwoodSequence", "choose_log", "open_redwood", "read_log"]

log = logging.getLogger("vcnav")

MILLIMETRES = 1000.0


@dataclass(eq=False)
class RedwoodSequence:
    """An opened Redwood / Open3D folder (see the module docstring)."""

    path: Path
    files: list[Path]
    poses: dict[int, np.ndarray]
    decoding: Decoding
    cameras: Cameras
    camera: PinholeCamera
    pose_source: str | None
    repairs: PoseRepairs
    pose_choice: str = ""
    format: str = "redwood"

    @property
    def count(self) -> int:
        return len(self.files)

    def entries(self) -> Iterator[FrameEntry]:
        for index, file in enumerate(self.files):
            yield file_entry(self, index, None, file, self.poses.get(index))

    def details(self) -> dict[str, Any]:
        return file_details(
            self,
            poses=self.pose_source,
            pose_choice=self.pose_choice,
            frames_with_pose=sum(i in self.poses for i in range(self.count)),
        )

    def describe(self) -> str:
        with_pose = sum(i in self.poses for i in range(self.count))
        return (
            f"redwood: {self.count} frames (depth/), {with_pose} with a pose "
            f"({self.pose_choice or self.pose_source}); camera "
            f"{self.cameras.intrinsics.describe()}; {self.decoding.describe()}"
        )


def choose_log(logs: list[Path]) -> tuple[Path | None, str]:
    """The trajectory among a folder's ``.log`` files (see the module docstring) and why
    it was chosen (one line; it says when ``odometry.log`` is the only one)."""
    if not logs:
        return None, "no .log in the folder"
    names = {p.name.lower(): p for p in logs}
    if "trajectory.log" in names:
        others = sorted(p.name for p in logs if p.name.lower() != "trajectory.log")
        skipped = f" (not {', '.join(others)})" if others else ""
        return names["trajectory.log"], f"trajectory.log, the camera trajectory{skipped}"
    traj = [p for p in logs if "traj" in p.name.lower()]
    if traj:
        return traj[0], f"{traj[0].name} (its name says trajectory)"
    other = [p for p in logs if p.name.lower() != "odometry.log"]
    if other:
        return other[0], f"{other[0].name} (the only log but odometry.log)"
    return logs[0], (
        f"{logs[0].name} is the only .log: Open3D's odometry.log holds frame-to-frame "
        "odometry, not necessarily camera poses; give --poses trajectory.log if you have one"
    )


def read_log(path: Path, repairs: PoseRepairs | None = None) -> dict[int, np.ndarray]:
    """Poses of an Open3D ``.log`` trajectory by frame index, each checked by
    :func:`vcnav_perception.camera.poses.rigid_pose` (counted in ``repairs``); errors name the
    file, line and frame."""
    repairs = repairs if repairs is not None else PoseRepairs()
    lines = [
        (n, line.split())
        for n, line in enumerate(read_text(path, what="trajectory log").splitlines(), 1)
        if line.strip()
    ]
    if len(lines) % 5:
        raise InputError(
            f"must be groups of 5 lines (metadata, 4 matrix rows), got {len(lines)} lines",
            file=path,
        )
    poses: dict[int, np.ndarray] = {}
    first_line: dict[int, int] = {}
    for g in range(0, len(lines), 5):
        number, head = lines[g]
        try:
            index = int(head[0])
        except (ValueError, IndexError):
            raise InputError(
                f"must be a metadata line 'i i i+1', got {' '.join(head)!r}",
                file=path,
                field=f"line {number}",
            ) from None
        if index in first_line:
            raise InputError(
                f"a second pose of frame {index} (the first is on line {first_line[index]})",
                file=path,
                field=f"line {number}",
            )
        if index < 0:
            raise InputError(
                f"frame index must be >= 0, got {index}", file=path, field=f"line {number}"
            )
        first_line[index] = number
        rows = []
        for number, row in lines[g + 1 : g + 5]:
            try:
                values = [float(v) for v in row]
            except ValueError:
                values = []
            if len(values) != 4:
                raise InputError(
                    f"must be 4 numbers of the pose matrix, got {' '.join(row)!r}",
                    file=path,
                    field=f"line {number}",
                )
            rows.append(values)
        matrix = np.array(rows)
        if np.all(np.isfinite(matrix)):
            poses[index] = repairs.pose(
                matrix, file=path, frame=index, field=f"lines {lines[g][0]}-{number}"
            )
    return poses


def open_redwood(path: Path, options: ReadOptions) -> RedwoodSequence:
    """Open a Redwood / Open3D folder (``depth/`` and a ``.log`` or an intrinsic JSON)."""
    folder = path / "depth"
    files = depth_folder_files(folder)
    if not files:
        raise InputError("holds no depth/ folder of images", file=path)
    intrinsics = find_intrinsics(path, options, "camera_intrinsic.json", "*.json")
    if intrinsics is None:
        raise missing_intrinsics(path, "Open3D intrinsic JSON (Redwood: 525,525,319.5,239.5)")
    meta = read_camera_yaml(path / "camera.yaml")
    decoding = decoding_for(options, meta, default_scale=MILLIMETRES, integer_only=True)
    poses: dict[int, np.ndarray] = {}
    source: str | None = None
    repairs = PoseRepairs()
    choice = "--poses"
    if options.poses is not None and Path(options.poses).suffix.lower() == ".log":
        poses, source = read_log(Path(options.poses), repairs), Path(options.poses).name
    elif options.poses is not None:
        listed = read_untimed_pose_file(options.poses, "Redwood", also="a .log")
        poses, source = dict(enumerate(listed.poses)), listed.source
        repairs = listed.repairs
    else:
        chosen, choice = choose_log(sorted(path.glob("*.log")))
        if chosen is not None:
            poses, source = read_log(chosen, repairs), chosen.name
            if chosen.name.lower() == "odometry.log":
                log.warning("%s: %s", path, choice)
    cameras = Cameras(intrinsics)
    camera = nominal_camera(cameras, files, decoding, what="depth images")
    return RedwoodSequence(path, files, poses, decoding, cameras, camera, source, repairs, choice)
