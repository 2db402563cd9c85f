"""Generic folder of depth images (``--format dir``).

Frames
    ``PATH`` is a folder of depth images (or a folder whose ``depth/`` holds them), a glob
    pattern (``'frames/*_depth.png'``, quoted) or a single image. PNG, PGM (big-endian P5
    too), 16-bit TIFF, or ``.npy``/``.npz`` float metres (the array ``depth``, else the
    first); taken in name order, numbers by value (``2.png`` before ``10.png``). Integer
    images need ``--depth-scale`` (or a ``camera.yaml`` with ``depth_scale``).
Intrinsics
    ``--intrinsics``, else ``camera.yaml``, ``camera-intrinsics.txt`` (3x3 K) or an Open3D
    intrinsic ``*.json`` in the folder.
Poses (optional)
    ``--poses FILE``, else ``pose.txt``, ``poses.txt`` or ``groundtruth.txt`` in the
    folder: ``tx ty tz qx qy qz qw`` lines give frame ``i`` the ``i``-th pose (slambook's
    layout); ``t tx ty tz qx qy qz qw`` lines are associated by time, the frame's time
    being its file name when that is a decimal number (``1305031102.160407.png``; an
    integer name is a frame number, and the frame has no time).
"""

from __future__ import annotations

import glob as globbing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..camera import PinholeCamera
from ..errors import InputError
from .base import (
    DEPTH_SUFFIXES,
    Cameras,
    Decoding,
    FrameEntry,
    PoseList,
    PoseTrack,
    ReadOptions,
    decoding_for,
    depth_folder_files,
    file_details,
    file_entry,
    find_intrinsics,
    missing_intrinsics,
    natural_key,
    nominal_camera,
    read_camera_yaml,
    read_pose_file,
    stem_time,
)

__all__ = ["FolderSequence", "folder_files", "open_folder"]

POSE_FILES = ("pose.txt", "poses.txt", "groundtruth.txt")
_GLOB = set("*?[")


@dataclass(eq=False)
class FolderSequence:
    """An opened folder of depth images (see the module docstring)."""

    path: Path
    files: list[Path]
    decoding: Decoding
    cameras: Cameras
    camera: PinholeCamera
    poses: PoseTrack | PoseList | None
    pose_tolerance: float
    format: str = "dir"

    @property
    def count(self) -> int:
        return len(self.files)

    def entries(self) -> Iterator[FrameEntry]:
        for index, file in enumerate(self.files):
            t = stem_time(file)
            pose = None
            if isinstance(self.poses, PoseList):
                pose = self.poses.at_index(index)
            elif isinstance(self.poses, PoseTrack) and t is not None:
                pose = self.poses.at(t, self.pose_tolerance)

            yield file_entry(self, index, t, file, pose)

    def details(self) -> dict[str, Any]:
        return file_details(
            self,
            poses=None if self.poses is None else self.poses.source,
            pose_association=(
                "by line order"
                if isinstance(self.poses, PoseList)
                else f"by file-name time, interpolated within {self.pose_tolerance:g} s"
            ),
        )

    def describe(self) -> str:
        poses = "no poses" if self.poses is None else f"poses from {self.poses.source}"
        return (
            f"dir: {self.count} depth images, {poses}; camera "
            f"{self.cameras.intrinsics.describe()}; {self.decoding.describe()}"
        )


def folder_files(path: Path) -> tuple[Path, list[Path]]:
    """The folder the sequence lives in and its depth images (see the module docstring)."""
    text = str(path)
    if _GLOB & set(text):
        files = [Path(p) for p in globbing.glob(text) if Path(p).is_file()]
        root = Path(text)
        while _GLOB & set(str(root)):
            root = root.parent
        return root, sorted(files, key=natural_key)
    if path.is_file():
        return path.parent, [path]
    for folder in (path, path / "depth"):
        files = depth_folder_files(folder)
        if files:
            return path, files
    return path, []


def open_folder(path: Path, options: ReadOptions) -> FolderSequence:
    """Open a folder, glob or single file of depth images."""
    root, files = folder_files(path)
    if not files:
        raise InputError(
            f"holds no depth images ({', '.join(DEPTH_SUFFIXES)}), nor does its depth/",
            file=path,
        )
    intrinsics = find_intrinsics(root, options, "camera.yaml", "camera-intrinsics.txt", "*.json")
    if intrinsics is None:
        raise missing_intrinsics(root, "camera.yaml, camera-intrinsics.txt or intrinsic JSON")
    meta = read_camera_yaml(root / "camera.yaml")
    decoding = decoding_for(options, meta, default_scale=None, integer_only=False)
    poses: PoseTrack | PoseList | None = None
    if options.poses is not None:
        poses = read_pose_file(options.poses)
    else:
        found = [root / name for name in POSE_FILES if (root / name).is_file()]
        poses = read_pose_file(found[0]) if found else None
    if isinstance(poses, PoseTrack) and stem_time(files[0]) is None:
        raise InputError(
            f"has timestamps, but the image names ({files[0].name}) are not times; "
            "use one 'tx ty tz qx qy qz qw' line per frame instead",
            file=options.poses or poses.source,
        )
    cameras = Cameras(intrinsics)
    camera = nominal_camera(cameras, files, decoding, what="depth images")
    return FolderSequence(path, files, decoding, cameras, camera, poses, options.pose_tolerance)
