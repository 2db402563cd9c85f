"""Microsoft 7-Scenes / 3DMatch layout.

``frame-XXXXXX.depth.png``
    16-bit depth in millimetres (scale 1000), in the folder itself or in ``seq-NN/``
    sub-folders (taken in folder order, then by frame number; numbers need not be
    contiguous). 7-Scenes marks holes with 65535, read as unknown like 0.
``frame-XXXXXX.pose.txt`` (optional, beside each image)
    4 lines of 4 numbers: ``T_world_cam`` (camera-to-world), row-major. A pose with
    non-finite numbers (frames the dataset lost track of) means no pose. The dataset's
    rotations are orthonormal to about 1e-4: they are re-orthonormalised and counted
    (:mod:`vcnav_perception.camera.poses`); a pose further from rigid stops the run.
``camera-intrinsics.txt``
    The 3x3 ``K`` (3DMatch ships it, in the folder or in each ``seq-NN/``); for 7-Scenes
    give ``--intrinsics 585,585,320,240`` (the dataset's published calibration).

All pose files are read when the sequence is opened, so a bad one stops the run before the
first frame (the error names the file and line).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.errors import InputError
from ..camera.pinhole import PinholeCamera
from ..camera.poses import PoseRepairs
from .base import (
    Cameras,
    Decoding,
    FrameEntry,
    ReadOptions,
    decoding_for,
    file_details,
    file_entry,
    find_intrinsics,
    missing_intrinsics,
    natural_key,
    nominal_camera,
    read_camera_yaml,
    read_matrix_file,
    read_untimed_pose_file,
)

__all__ = ["SevenScenesSequence", "depth_files", "open_sevenscenes"]

MILLIMETRES = 1000.0
#: 7-Scenes' raw value for "no depth".
HOLE_RAW = 65535
_NAME = re.compile(r"^frame-(\d+)\.depth\.png$")


@dataclass(eq=False)
class SevenScenesSequence:
    """An opened 7-Scenes / 3DMatch folder (see the module docstring)."""

    path: Path
    files: list[Path]
    poses: list[np.ndarray | None]
    decoding: Decoding
    cameras: Cameras
    camera: PinholeCamera
    pose_source: str | None
    repairs: PoseRepairs
    format: str = "7scenes"

    @property
    def count(self) -> int:
        return len(self.files)

    def entries(self) -> Iterator[FrameEntry]:
        for index, (file, pose) in enumerate(zip(self.files, self.poses, strict=True)):
            yield file_entry(self, index, None, file, pose)

    def details(self) -> dict[str, Any]:
        return file_details(
            self,
            poses=self.pose_source,
            frames_with_pose=sum(p is not None for p in self.poses),
        )

    def describe(self) -> str:
        with_pose = sum(p is not None for p in self.poses)
        return (
            f"7scenes: {self.count} frames, {with_pose} with a pose ({self.pose_source}); "
            f"camera {self.cameras.intrinsics.describe()}; {self.decoding.describe()}"
        )


def depth_files(path: Path) -> list[Path]:
    """``frame-*.depth.png`` in ``path`` and its ``seq-*/`` folders, in order.

    Raises
    ------
    InputError
        A ``seq-*`` folder that is the sequence folder or another ``seq-*`` folder under
        another name (a symbolic link such as ``seq-00 -> .``): its frames would be read
        twice.
    """
    folders = [path, *sorted((p for p in path.glob("seq-*") if p.is_dir()), key=natural_key)]
    real: dict[Path, Path] = {}
    for folder in folders:
        target = folder.resolve()
        if target in real:
            # name the link (of the two names, the one that is a symbolic link)
            link, other = (
                (real[target], folder) if real[target].is_symlink() else (folder, real[target])
            )
            raise InputError(
                f"is the folder {other.name or str(other)!r} again (a link to {target}): "
                "its frames would be read twice; remove the link",
                file=link,
            )
        real[target] = folder
    files: list[Path] = []
    for folder in folders:
        found = [p for p in folder.glob("frame-*.depth.png") if _NAME.match(p.name)]
        files += sorted(found, key=lambda p: int(_NAME.match(p.name).group(1)))  # type: ignore[union-attr]
    return files


def open_sevenscenes(path: Path, options: ReadOptions) -> SevenScenesSequence:
    """Open a 7-Scenes / 3DMatch folder."""
    files = depth_files(path)
    if not files:
        raise InputError("holds no frame-*.depth.png (in the folder or seq-*/)", file=path)
    intrinsics = find_intrinsics(path, options, "camera-intrinsics.txt")
    if intrinsics is None:
        intrinsics = find_intrinsics(files[0].parent, options, "camera-intrinsics.txt")
    if intrinsics is None:
        raise missing_intrinsics(
            path, "camera-intrinsics.txt (7-Scenes: --intrinsics 585,585,320,240)"
        )
    meta = read_camera_yaml(path / "camera.yaml")
    decoding = decoding_for(
        options, meta, default_scale=MILLIMETRES, integer_only=True, invalid_raw=HOLE_RAW
    )
    if options.poses is not None:
        listed = read_untimed_pose_file(options.poses, "7-Scenes")
        poses = [listed.at_index(i) for i in range(len(files))]
        source: str | None = listed.source
        repairs = listed.repairs
    else:
        repairs = PoseRepairs()
        pose_files = [f.with_name(f.name.replace(".depth.png", ".pose.txt")) for f in files]
        poses = [
            read_matrix_file(p, repairs, frame=i) if p.is_file() else None
            for i, p in enumerate(pose_files)
        ]
        source = "frame-*.pose.txt" if any(p.is_file() for p in pose_files) else None
    cameras = Cameras(intrinsics)
    camera = nominal_camera(cameras, files, decoding, what="depth images")
    return SevenScenesSequence(path, files, poses, decoding, cameras, camera, source, repairs)
