"""What every sequence reader shares: options, intrinsics, depth decoding, poses, detection.

Decoding and the zero-depth policy
    Integer images are ``z = raw / scale``. A raw ``0`` is "no measurement"; ``zero``
    decides what that means (:data:`~vcnav_perception.camera.depth_io.ZERO_POLICIES`):
    ``unknown`` (``NaN``, the default for real sensors: the sensor could not tell, and an
    unknown boundary counts as blocked) or ``far`` (``+inf``, nothing within range). A
    sequence recorded by this package says ``zero: far`` in its ``camera.yaml`` and the
    readers honour it; ``--zero`` overrides. Depths below the ``camera.yaml``'s
    ``min_depth_m`` are unknown (how the recorder writes invalid pixels). A 16-bit image
    stays integers with the table of their metres under these rules
    (:meth:`Decoding.decode`, :class:`~vcnav_perception.camera.depth_io.RawDepth`), and its frame
    converts it on first access to ``depth``.

Frames that cannot be used
    A frame whose image is missing, empty, truncated, of the wrong size, dtype or channel
    count, an 8-bit image where 16-bit depth is expected, or all zeros under ``zero:
    unknown`` becomes a :class:`~vcnav_perception.camera.frames.DepthFrame` with ``depth=None``
    and ``error`` set (a :class:`FrameError` inside the readers); processing goes on. What
    makes the whole sequence unreadable (no intrinsics, an unreadable pose line, an unknown
    layout) is an :class:`~vcnav_perception._shared.errors.InputError` naming the file and line.

Pose association (:class:`PoseTrack`)
    A depth frame at time ``t`` gets the ground-truth pose *interpolated* between the two
    poses that bracket ``t`` (position linearly, rotation by slerp) when both are within
    ``pose_tolerance`` seconds of ``t`` (default 0.02 s); otherwise the nearest pose when it
    is within the tolerance; otherwise no pose (``T_world_cam = None``).
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .._shared.config import Fields, read_yaml
from .._shared.errors import InputError
from .._shared.textfiles import read_text
from ..camera.depth_io import (
    SCALE_RANGE,
    ZERO_POLICIES,
    DepthTable,
    RawDepth,
    check_zero_policy,
    decode_image,
    depth_from_raw,
)
from ..camera.frames import DepthFrame
from ..camera.pinhole import PinholeCamera
from ..camera.poses import EXACT_TOLERANCE, QUATERNION_TOLERANCE, PoseRepairs
from ..world.geometry import quaternion_slerp, quaternion_to_rotation

__all__ = [
    "DEPTH_SUFFIXES",
    "Decoding",
    "FrameEntry",
    "FrameError",
    "Intrinsics",
    "PoseTrack",
    "ReadOptions",
    "SequenceSource",
    "load_intrinsics",
    "natural_key",
    "read_pose_file",
    "read_untimed_pose_file",
]

FloatArray = NDArray[np.float64]

#: Image files the folder readers take as depth (``.npy``/``.npz``: float metres).
DEPTH_SUFFIXES: tuple[str, ...] = (".png", ".pgm", ".tif", ".tiff", ".npy", ".npz")
#: How many frames a reader may try at open time to learn the image size.
PEEK_FRAMES = 10


class FrameError(Exception):
    """One frame cannot be used (the reason is the message); the sequence goes on."""


def frame_reason(exc: BaseException) -> str:
    """Why a frame could not be read, as one line for ``frames.csv``: the message of a
    :class:`FrameError` or :class:`~vcnav_perception._shared.errors.InputError` (without the file,
    which the row names), else the exception's type and message (a failure no check
    foresaw still costs one frame, never the run)."""
    if isinstance(exc, InputError):
        text = exc.reason
    elif isinstance(exc, FrameError):
        text = str(exc)
    else:
        text = f"cannot be read ({type(exc).__name__}: {exc})"
    text = " ".join(text.split())
    return text if len(text) <= 300 else text[:297] + "..."


# --------------------------------------------------------------------------- options
@dataclass(frozen=True)
class ReadOptions:
    """How to read a sequence; ``None`` fields take the format's (or the sequence's) own.

    Attributes
    ----------
    intrinsics : str or Path, optional
        ``fx,fy,cx,cy``, a 3x3 K text file, an Open3D intrinsic JSON or a ``camera.yaml``;
        overrides the format's own.
    depth_scale : float, optional
        Raw units per metre of integer images (TUM 5000, millimetres 1000).
    zero : {'unknown', 'far'}, optional
        What a raw 0 means (default: the sequence's ``camera.yaml``, else ``unknown``).
    poses : str or Path, optional
        A pose file (TUM ``t tx ty tz qx qy qz qw``, or ``tx ty tz qx qy qz qw`` one line
        per frame), overriding the format's own.
    pose_tolerance : float
        Seconds, for associating timestamped poses with depth frames.
    topic : str, optional
        The depth topic of a bag (default: the only one).
    """

    intrinsics: str | Path | None = None
    depth_scale: float | None = None
    zero: str | None = None
    poses: str | Path | None = None
    pose_tolerance: float = 0.02
    topic: str | None = None

    def __post_init__(self) -> None:
        lo, hi = SCALE_RANGE
        if self.depth_scale is not None and not lo <= self.depth_scale <= hi:
            raise InputError(
                f"must be in [{lo:g}, {hi:g}] raw units per metre, got {self.depth_scale:g}",
                field="depth_scale",
            )
        if self.zero is not None:
            check_zero_policy(self.zero)
        if not (math.isfinite(self.pose_tolerance) and self.pose_tolerance >= 0):
            raise InputError(
                f"must be a number >= 0 s, got {self.pose_tolerance}", field="pose_tolerance"
            )


# --------------------------------------------------------------------------- intrinsics
@dataclass(frozen=True)
class Intrinsics:
    """``fx, fy, cx, cy`` in pixels, with the image size when the source gives it, and
    where they came from (for messages and ``summary.json``)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int | None = None
    height: int | None = None
    source: str = ""

    @classmethod
    def of(cls, camera: PinholeCamera, source: str) -> Intrinsics:
        return cls(camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height, source)

    def camera(self, shape: tuple[int, int]) -> PinholeCamera:
        """The camera for an image of ``shape = (H, W)``; :class:`FrameError` when the
        intrinsics are for another size."""
        h, w = shape
        if self.width is not None and (w, h) != (self.width, self.height):
            raise FrameError(
                f"image is {w}x{h}, the intrinsics ({self.source}) are for "
                f"{self.width}x{self.height}"
            )
        return PinholeCamera(w, h, self.fx, self.fy, self.cx, self.cy)

    def describe(self) -> str:
        size = "" if self.width is None else f"{self.width}x{self.height} "
        return f"{size}fx {self.fx:g} fy {self.fy:g} cx {self.cx:g} cy {self.cy:g} ({self.source})"


_INTRINSIC_NAMES = ("fx", "fy", "cx", "cy")


def _numbers_intrinsics(text: str, field: str) -> Intrinsics:
    """``fx,fy,cx,cy`` given as text; an error names ``field`` and which of the four
    numbers is wrong (``fx, the 1st of fx,fy,cx,cy: must be non-zero``)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 4:
        raise InputError(
            f"must be 4 numbers fx,fy,cx,cy in pixels (or a file), got {len(parts)} "
            f"comma-separated values in {text!r}",
            field=field,
        )

    def which(name: str) -> str:
        i = _INTRINSIC_NAMES.index(name)
        return f"{name}, the {('1st', '2nd', '3rd', '4th')[i]} of fx,fy,cx,cy"

    values = []
    for name, part in zip(_INTRINSIC_NAMES, parts, strict=True):
        try:
            value = float(part)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise InputError(f"{which(name)}: must be a finite number of pixels, got {part!r}",
                             field=field)  # fmt: skip
        values.append(value)
    try:
        cam = PinholeCamera(1, 1, *values)  # checks the numbers (fx, fy non-zero)
    except InputError as exc:
        bad = exc.field if exc.field in _INTRINSIC_NAMES else None
        raise InputError(f"{which(bad) if bad else exc.field}: {exc.reason}",
                         field=field) from None  # fmt: skip
    return Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, source=f"--{field} {text}")


def load_intrinsics(spec: str | Path, *, field: str = "intrinsics") -> Intrinsics:
    """Intrinsics from ``fx,fy,cx,cy``, a 3x3 K text file (9 numbers; 4 numbers
    ``fx fy cx cy`` also work), an Open3D ``PinholeCameraIntrinsic`` JSON (``.json``) or a
    ``camera.yaml`` (``.yaml``/``.yml``: ``width, height, fx, fy, cx, cy``)."""
    text = str(spec)
    if "," in text and not Path(text).exists():
        return _numbers_intrinsics(text, field)
    path = Path(text)
    if not path.is_file():
        raise InputError(
            f"must be fx,fy,cx,cy or a file (3x3 K text, Open3D JSON, camera.yaml); "
            f"{text!r} is neither",
            field=field,
        )
    suffix = path.suffix.lower()
    if suffix == ".json":
        return Intrinsics.of(PinholeCamera.from_open3d(path), path.name)
    if suffix in (".yaml", ".yml"):
        return Intrinsics.of(PinholeCamera.from_yaml(path), path.name)
    text = read_text(path, what="intrinsics file")
    try:
        values = np.array(text.split(), dtype=np.float64)
    except ValueError:
        raise InputError("must hold the 9 numbers of a 3x3 K matrix", file=path) from None
    if values.size == 4:
        fx, fy, cx, cy = values
        return Intrinsics(float(fx), float(fy), float(cx), float(cy), source=path.name)
    if values.size != 9:
        raise InputError(f"must hold the 9 numbers of a 3x3 K matrix, got {values.size}", file=path)
    cam = PinholeCamera.from_K(values.reshape(3, 3), 1, 1, file=path)
    return Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, source=path.name)


class Cameras:
    """The :class:`PinholeCamera` of a sequence's image size, built once and reused (its
    cached rays and tiles are what make scanning a frame cheap).

    The image size is checked against the camera whatever the intrinsics carry: intrinsics
    with a size (an Open3D JSON, a ``camera.yaml``, a bag's ``CameraInfo``) accept only
    images of that size; intrinsics without one (``fx,fy,cx,cy``, a 3x3 K file) take the
    size of the first image asked for (the sequence's first readable frame, which a
    reader reads when it is opened) and accept only that size from then on. A frame of
    another size is a :class:`FrameError` (an ``invalid`` frame with its reason): its
    principal point is not the intrinsics' ``cx, cy``, and nothing in the sequence says
    how it was scaled or cropped.
    """

    def __init__(self, intrinsics: Intrinsics):
        self.intrinsics = intrinsics
        self._cache: dict[tuple[int, int], PinholeCamera] = {}
        #: ``(H, W)`` fixed by the first image when the intrinsics carry no size, and where
        #: that image came from (for messages).
        self.fixed_shape: tuple[int, int] | None = None
        self.fixed_by = "the first readable frame"

    def for_shape(self, shape: tuple[int, int]) -> PinholeCamera:
        key = (int(shape[0]), int(shape[1]))
        cam = self._cache.get(key)
        if cam is not None:
            return cam
        if self.intrinsics.width is None:
            if self.fixed_shape is None:
                self.fixed_shape = key
            else:
                h, w = self.fixed_shape
                raise FrameError(
                    f"image is {key[1]}x{key[0]}, the sequence's images are {w}x{h} (the "
                    f"intrinsics ({self.intrinsics.source}) give no image size; "
                    f"{self.fixed_by} fixed it)"
                )
        cam = self._cache[key] = self.intrinsics.camera(key)
        return cam


# --------------------------------------------------------------------------- decoding
@dataclass(frozen=True)
class Decoding:
    """How raw depth becomes metres for one sequence.

    Attributes
    ----------
    scale : float or None
        Raw units per metre of integer images (``None``: only float images are accepted).
    zero : {'unknown', 'far'}
    min_depth : float
        Depths below this (m) are unknown (0: none).
    integer_only : bool
        The format stores 16-bit images; anything else is a frame error.
    invalid_raw : int, optional
        Another raw value meaning "no measurement" (7-Scenes: 65535).
    zero_source, scale_source : str
        Where ``zero`` and ``scale`` came from, for messages.
    peeked : dict
        What :meth:`peek` decoded before the frames are read (the sequence's size), by path:
        the image or the error, handed to the first :meth:`read_file` of that path so that
        no file is decoded (and no broken one reported) twice.
    """

    scale: float | None
    zero: str = "unknown"
    min_depth: float = 0.0
    integer_only: bool = False
    invalid_raw: int | None = None
    zero_source: str = "default"
    scale_source: str = "default"
    peeked: dict[Path, RawDepth | NDArray[np.float32] | Exception] = field(
        default_factory=dict, compare=False, repr=False
    )

    def depth(self, raw: NDArray[Any], source: str) -> NDArray[np.float32]:
        """Metres from a decoded raw image; :class:`FrameError` when it cannot be depth."""
        image = self.decode(raw, source)
        return image.metres() if isinstance(image, RawDepth) else image

    def decode(self, raw: NDArray[Any], source: str) -> RawDepth | NDArray[np.float32]:
        """A decoded raw image as depth: a 16-bit image stays integers (a
        :class:`~vcnav_perception.camera.depth_io.RawDepth` reading :attr:`table`), any other
        becomes metres; :class:`FrameError` when it cannot be depth."""
        self._check(raw)
        if raw.dtype == np.uint16 and self.scale is not None:
            return RawDepth(raw, self.table)
        return self._metres(raw)

    @functools.cached_property
    def table(self) -> DepthTable:
        """The metres of every 16-bit value (the whole-image conversion, tabulated once)."""
        return DepthTable.of(self._metres)

    def _check(self, raw: NDArray[Any]) -> None:
        if raw.ndim != 2:
            channels = raw.shape[2] if raw.ndim == 3 else raw.ndim
            raise FrameError(f"has {channels} channels; a depth image has one")
        if raw.dtype == np.uint8:
            raise FrameError("is an 8-bit image where 16-bit depth is expected")
        if self.integer_only and raw.dtype != np.uint16:
            raise FrameError(f"is {raw.dtype}, where 16-bit depth is expected")
        if raw.dtype.kind == "u" and self.scale is None:
            raise FrameError(
                f"is an integer ({raw.dtype}) image and no depth scale is known "
                "(--depth-scale: 1000 for millimetres, 5000 for TUM/ICL-NUIM)"
            )
        if raw.dtype.kind not in "uf":
            raise FrameError(f"has dtype {raw.dtype}; depth must be unsigned integer or float")
        if self.zero == "unknown" and not np.any(raw):
            raise FrameError("every pixel is 0 (no depth at all)")

    def _metres(self, raw: NDArray[Any]) -> NDArray[np.float32]:
        """The whole-image conversion of a checked raw image (the definition of
        :attr:`table`)."""
        try:
            z = depth_from_raw(raw, self.scale, zero=self.zero, invalid=self.invalid_raw)
        except InputError as exc:
            raise FrameError(exc.reason) from None
        if self.min_depth > 0:
            if raw.dtype == np.uint16 and self.scale is not None:
                # the same cut on the integers, in one pass: 0 < raw < ceil(min_depth * s),
                # as raw - 1 < ceil(min_depth * s) - 1 in wrapping uint16 arithmetic (0 -> 65535)
                first = np.uint16(min(math.ceil(self.min_depth * self.scale), 65535))
                low = (raw - np.uint16(1)) < (first - np.uint16(1))
            else:
                low = z < self.min_depth
            np.copyto(z, np.float32(np.nan), where=low)
        return z

    def peek(self, path: Path) -> RawDepth | NDArray[np.float32]:
        """:meth:`read_file` ahead of the frames (for the sequence's size), kept (the image
        or the error) for the frame's own :meth:`read_file`."""
        try:
            image = self._read_file(path)
        except Exception as exc:
            self.peeked[path] = exc
            raise
        self.peeked[path] = image
        return image

    def read_file(self, path: Path) -> RawDepth | NDArray[np.float32]:
        """Decode one depth file (an image, or ``.npy``/``.npz`` float metres), as
        :meth:`decode`; a file :meth:`peek` decoded is not decoded again."""
        kept = self.peeked.pop(path, None)
        if isinstance(kept, Exception):
            raise kept
        if kept is not None:
            return kept
        return self._read_file(path)

    def _read_file(self, path: Path) -> RawDepth | NDArray[np.float32]:
        suffix = path.suffix.lower()
        if suffix in (".npy", ".npz"):
            return self.decode(_load_array(path), str(path))
        try:
            raw = decode_image(path)
        except InputError as exc:
            raise FrameError(exc.reason) from None
        return self.decode(raw, str(path))

    def describe(self) -> str:
        scale = "float metres" if self.scale is None else f"depth scale {self.scale:g}"
        text = f"{scale} ({self.scale_source}), zero = {self.zero} ({self.zero_source})"
        if self.min_depth > 0:
            text += f", unknown below {self.min_depth:g} m"
        return text


def _load_array(path: Path) -> NDArray[Any]:
    if not path.is_file():
        raise FrameError("not a regular file" if path.exists() else "file not found")
    try:
        data = np.load(path, allow_pickle=False)
        if isinstance(data, np.ndarray):
            return data
        with data:
            if not data.files:
                raise FrameError("holds no array")
            return np.asarray(data["depth" if "depth" in data.files else data.files[0]])
    except FrameError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise FrameError(f"not a readable .npy/.npz array ({exc})") from None


def decoding_for(
    options: ReadOptions,
    meta: dict[str, Any],
    *,
    default_scale: float | None,
    integer_only: bool,
    invalid_raw: int | None = None,
    meta_source: str = "camera.yaml",
) -> Decoding:
    """The :class:`Decoding` of a sequence: flags first, then its ``camera.yaml`` (``meta``),
    then the format's defaults."""
    scale: float | None
    if options.depth_scale is not None:
        scale, scale_source = options.depth_scale, "--depth-scale"
    elif "depth_scale" in meta:
        scale, scale_source = float(meta["depth_scale"]), meta_source
    else:
        scale = default_scale
        scale_source = "format default" if default_scale is not None else "none given"
    if options.zero is not None:
        zero, zero_source = options.zero, "--zero"
    elif "zero" in meta:
        zero, zero_source = str(meta["zero"]), meta_source
    else:
        zero, zero_source = "unknown", "default for real sensors"
    return Decoding(
        scale=scale,
        zero=zero,
        min_depth=float(meta.get("min_depth_m", 0.0)),
        integer_only=integer_only,
        invalid_raw=invalid_raw,
        zero_source=zero_source,
        scale_source=scale_source,
    )


def read_camera_yaml(path: Path) -> dict[str, Any]:
    """The depth conventions of a ``camera.yaml`` (``depth_scale``, ``zero``,
    ``min_depth_m``), checked; an empty dict when there is no such file."""
    if not path.is_file():
        return {}

    f = Fields(read_yaml(path), path)
    meta: dict[str, Any] = {}
    if f.has("depth_scale"):
        lo, hi = SCALE_RANGE
        meta["depth_scale"] = f.number("depth_scale", minimum=lo, maximum=hi)
    if f.has("zero"):
        meta["zero"] = f.string("zero", choices=ZERO_POLICIES)
    if f.has("min_depth_m"):
        meta["min_depth_m"] = f.number("min_depth_m", minimum=0.0)
    return meta


# --------------------------------------------------------------------------- poses
@dataclass(frozen=True, eq=False)
class PoseTrack:
    """Timestamped camera poses ``T_world_cam`` (see the module docstring for association).

    Attributes
    ----------
    times : (T,) float
        Seconds, ascending.
    positions : (T, 3) float
        m.
    quaternions : (T, 4) float
        Unit ``(qx, qy, qz, qw)``.
    source : str
    repairs : PoseRepairs
        How many quaternions were checked and normalised (:mod:`vcnav_perception.camera.poses`).
    rotations : (T, 3, 3) float
        The quaternions' rotation matrices (derived, once for the whole track).
    """

    times: FloatArray
    positions: FloatArray
    quaternions: FloatArray
    source: str
    repairs: PoseRepairs = field(default_factory=PoseRepairs)
    rotations: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        rotations = (
            quaternion_to_rotation(self.quaternions) if self.times.size else np.zeros((0, 3, 3))
        )
        object.__setattr__(self, "rotations", rotations)

    def at(self, t: float, tolerance: float) -> FloatArray | None:
        """``T_world_cam`` (4, 4) at time ``t``, or ``None`` (see the module docstring)."""
        times = self.times
        if times.size == 0:
            return None
        j = int(np.searchsorted(times, t))
        before = j - 1 if j > 0 else None
        after = j if j < times.size else None
        if after is not None and times[after] == t:
            return _pose(self.positions[after], self.rotations[after])
        near = [i for i in (before, after) if i is not None and abs(times[i] - t) <= tolerance]
        if len(near) == 2 and before is not None and after is not None:
            s = (t - times[before]) / (times[after] - times[before])
            p = (1.0 - s) * self.positions[before] + s * self.positions[after]
            q = quaternion_slerp(self.quaternions[before], self.quaternions[after], s)
            return _pose(p, quaternion_to_rotation(q))
        if near:
            i = min(near, key=lambda k: abs(times[k] - t))
            return _pose(self.positions[i], self.rotations[i])
        return None


def _pose(position: FloatArray, rotation: FloatArray) -> FloatArray:
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = position
    return pose


@dataclass(frozen=True, eq=False)
class PoseList:
    """Untimed camera poses, one per frame in order (``tx ty tz qx qy qz qw`` lines), and
    how many of their quaternions were normalised (``repairs``)."""

    poses: list[FloatArray] = field(default_factory=list)
    source: str = ""
    repairs: PoseRepairs = field(default_factory=PoseRepairs)

    def at_index(self, index: int) -> FloatArray | None:
        return self.poses[index] if 0 <= index < len(self.poses) else None


def pose_at(
    poses: PoseTrack | PoseList | None, index: int, t: float | None, tolerance: float
) -> FloatArray | None:
    """Frame ``index`` (time ``t``)'s pose: from a timed track (associated within
    ``tolerance`` s), by position in a list, or ``None``."""
    if isinstance(poses, PoseTrack):
        return None if t is None else poses.at(t, tolerance)
    if isinstance(poses, PoseList):
        return poses.at_index(index)
    return None


def read_pose_file(path: str | Path) -> PoseTrack | PoseList:
    """Read a pose file: ``t tx ty tz qx qy qz qw`` lines (TUM ``groundtruth.txt``) give a
    :class:`PoseTrack`; ``tx ty tz qx qy qz qw`` lines (one per frame, as slambook's
    ``pose.txt``) a :class:`PoseList`. ``#`` comments and blank lines are skipped; every
    pose maps camera points into the world.

    Raises
    ------
    InputError
        Missing file, or a line that is not 8 (or 7) numbers, or whose quaternion's norm
        is not 1 within :data:`~vcnav_perception.camera.poses.QUATERNION_TOLERANCE` (one nearer 1
        is normalised and counted in ``repairs``), naming the file and line; timestamps
        that go backwards.
    """
    p = Path(path)
    rows: list[tuple[int, FloatArray]] = []
    lines = read_text(p, what="pose file").splitlines()
    for number, line in enumerate(lines, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        try:
            values = np.array(text.replace(",", " ").split(), dtype=np.float64)
        except ValueError:
            values = np.zeros(0)
        width = rows[0][1].size if rows else values.size
        if values.size in (7, 8) and values.size == width and not np.all(np.isfinite(values)):
            column = int(np.flatnonzero(~np.isfinite(values))[0])
            raise InputError(
                f"value {column + 1} is {text.replace(',', ' ').split()[column][:20]!r}, not a "
                f"finite number, in {text[:60]!r}",
                file=p,
                field=f"line {number}",
            )
        if values.size not in (7, 8) or values.size != width:
            expected = "8 numbers (t tx ty tz qx qy qz qw) or 7 (tx ty tz qx qy qz qw)"
            if rows:
                expected = f"{width} numbers like the lines before"
            raise InputError(
                f"must be {expected}, got {text[:60]!r}", file=p, field=f"line {number}"
            )
        rows.append((number, values))
    if not rows:
        raise InputError("holds no poses", file=p)
    data = np.array([v for _, v in rows])
    repairs = PoseRepairs()
    norms = np.linalg.norm(data[:, -4:], axis=1)
    off = np.abs(norms - 1.0)
    for i in np.flatnonzero(off > QUATERNION_TOLERANCE)[:1]:  # the first refused line
        where = f"line {rows[i][0]}" + (f" (frame {i})" if data.shape[1] == 7 else "")
        repairs.quaternion(data[i, -4:], file=p, field=where)
    data[:, -4:] /= norms[:, None]
    repairs.checked, repairs.repaired = len(rows), int(np.count_nonzero(off > EXACT_TOLERANCE))
    if data.shape[1] == 7:
        rotations = quaternion_to_rotation(data[:, 3:])
        poses = [_pose(v[:3], r) for v, r in zip(data, rotations, strict=True)]
        return PoseList(poses, p.name, repairs)
    back = np.flatnonzero(np.diff(data[:, 0]) < 0)
    if back.size:
        raise InputError("timestamp goes backwards", file=p, field=f"line {rows[back[0] + 1][0]}")
    return PoseTrack(data[:, 0], data[:, 1:4], data[:, 4:8], p.name, repairs)


def read_untimed_pose_file(path: str | Path, dataset: str, *, also: str = "") -> PoseList:
    """Read a ``--poses`` file for frames without timestamps (``dataset`` names them in the
    error): one ``tx ty tz qx qy qz qw`` line per frame, as :func:`read_pose_file` reads.
    ``also``: the other pose formats the dataset takes, named in the error (``"a .log"``).

    Raises
    ------
    InputError
        What :func:`read_pose_file` raises, and a timed file (``t tx ...`` lines), naming
        the file.
    """
    listed = read_pose_file(path)
    if isinstance(listed, PoseTrack):
        raise InputError(
            f"{dataset} frames have no timestamps: the pose file must be "
            f"{also + ' or ' if also else ''}one 'tx ty tz qx qy qz qw' line per frame",
            file=path,
        )
    return listed


def read_matrix_file(
    path: Path, repairs: PoseRepairs | None = None, frame: int | None = None
) -> FloatArray | None:
    """A 4x4 pose written as 4 rows of 4 numbers (7-Scenes ``frame-*.pose.txt``),
    checked by :func:`vcnav_perception.camera.poses.rigid_pose` (counted in ``repairs``); ``None``
    when it holds non-finite numbers (a frame the dataset marks as lost).

    Raises
    ------
    InputError
        Not 16 numbers, naming the file and line; not rigid, naming the file and ``frame``.
    """
    rows: list[list[float]] = []
    for number, line in enumerate(read_text(path, what="pose file").splitlines(), 1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            values = []
        if len(values) != 4 or len(rows) == 4:
            raise InputError(
                "a pose file must be 4 lines of 4 numbers (camera-to-world)",
                file=path,
                field=f"line {number}",
            )
        rows.append(values)
    if len(rows) != 4:
        raise InputError("a pose file must be 4 lines of 4 numbers", file=path)
    matrix = np.array(rows)
    if not np.all(np.isfinite(matrix)):
        return None
    return (repairs or PoseRepairs()).pose(matrix, file=path, frame=frame)


# --------------------------------------------------------------------------- frames
@dataclass(frozen=True, eq=False)
class FrameEntry:
    """A frame before its image is decoded: what a reader knows cheaply (index, time,
    source, pose) and how to load the image (``load`` returns the depth, in metres or as
    16-bit integers (:meth:`Decoding.decode`), and the camera, or raises
    :class:`FrameError`)."""

    index: int
    timestamp: float | None
    source: str
    T_world_cam: FloatArray | None
    load: Callable[[], tuple[RawDepth | NDArray[np.float32], PinholeCamera]]
    camera: PinholeCamera

    def read(self) -> DepthFrame:
        """The decoded :class:`DepthFrame` (``depth=None`` and ``error`` set when it fails;
        a 16-bit image is converted to metres on first access to ``depth``)."""
        try:
            depth, camera = self.load()
        except Exception as exc:  # one bad file is one invalid frame; the run goes on
            return DepthFrame(
                None, self.camera, self.T_world_cam, self.timestamp, self.index, self.source,
                frame_reason(exc),
            )  # fmt: skip
        if isinstance(depth, RawDepth):
            return DepthFrame.from_raw(
                depth, camera, self.T_world_cam, self.timestamp, self.index, self.source
            )
        return DepthFrame(depth, camera, self.T_world_cam, self.timestamp, self.index, self.source)


def file_entry(
    source: Any, index: int, timestamp: float | None, file: Path, pose: FloatArray | None
) -> FrameEntry:
    """The :class:`FrameEntry` of one image file of a file-based ``source`` (which has
    ``decoding``, ``cameras`` and ``camera``)."""

    def load() -> tuple[RawDepth | NDArray[np.float32], PinholeCamera]:
        depth = source.decoding.read_file(file)
        return depth, source.cameras.for_shape(depth.shape)

    return FrameEntry(index, timestamp, str(file), pose, load, source.camera)


def file_details(source: Any, **extra: Any) -> dict[str, Any]:
    """``details()`` of a file-based ``source``: format, path, frames, intrinsics and depth
    decoding, then the format's own ``extra`` keys."""
    return {
        "format": source.format,
        "path": str(source.path),
        "frames": source.count,
        "intrinsics": source.cameras.intrinsics.source,
        "depth": source.decoding.describe(),
        **source.repairs.details(),
        **extra,
    }


class SequenceSource(Protocol):
    """An opened sequence: what was detected, and its frames in order."""

    format: str
    path: Path
    camera: PinholeCamera  #: the nominal camera (unreadable frames carry it)

    @property
    def count(self) -> int | None:
        """Number of frames, when known in advance."""
        ...

    def details(self) -> dict[str, Any]:
        """What was read and from where (for ``summary.json``)."""
        ...

    def describe(self) -> str:
        """One line: the format, frame count, intrinsics, scale, zero policy, poses."""
        ...

    def entries(self) -> Iterator[FrameEntry]:
        """The frames in order, without decoding their images."""
        ...


def nominal_camera(
    cameras: Cameras, first_files: list[Path], decoding: Decoding, *, what: str
) -> PinholeCamera:
    """The camera of a sequence of image files: the intrinsics' size, or the size of the
    first of its first :data:`PEEK_FRAMES` files that decodes."""
    intrinsics = cameras.intrinsics
    if intrinsics.width is not None and intrinsics.height is not None:
        return cameras.for_shape((intrinsics.height, intrinsics.width))
    reasons = []
    for path in first_files[:PEEK_FRAMES]:
        try:
            shape = decoding.peek(path).shape  # kept: each file is decoded once
            if cameras.fixed_shape is None:
                cameras.fixed_by = path.name
            return cameras.for_shape(shape)
        except Exception as exc:  # as FrameEntry.read: a bad file is a reason, not a crash
            reasons.append(frame_reason(exc))
    if len(first_files) == 1:  # one file given: its own error
        raise InputError(f"cannot be read: {reasons[0]}", file=first_files[0])
    raise InputError(
        f"none of the first {len(reasons)} {what} could be read"
        + (f" ({first_files[0].name}: {reasons[0]})" if reasons else ""),
        file=first_files[0].parent if first_files else None,
    )


def natural_key(path: Path | str) -> list[Any]:
    """Sort key that orders numbers in names by value (``2.png`` before ``10.png``)."""
    parts = re.split(r"(\d+(?:\.\d+)?)", str(path))
    return [float(p) if i % 2 else p for i, p in enumerate(parts)]


def depth_folder_files(folder: Path) -> list[Path]:
    """The depth images (:data:`DEPTH_SUFFIXES`) of a folder, in natural name order; none
    when it is not a folder."""
    if not folder.is_dir():
        return []
    return sorted(
        (p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in DEPTH_SUFFIXES),
        key=natural_key,
    )


def stem_time(path: Path) -> float | None:
    """A file's name as a timestamp in seconds when it is a decimal number
    (``1305031102.160407.png``); an integer name (``000123.png``) is a frame number: ``None``."""
    stem = path.name[: -len(path.suffix)] if path.suffix else path.name
    if "." not in stem:
        return None
    try:
        value = float(stem)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def find_intrinsics(folder: Path, options: ReadOptions, *names: str) -> Intrinsics | None:
    """``--intrinsics`` when given, else the first of ``names`` present in ``folder``
    (``*.json`` matches any Open3D intrinsic JSON there)."""
    if options.intrinsics is not None:
        return load_intrinsics(options.intrinsics)
    for name in names:
        if "*" in name:
            for candidate in sorted(folder.glob(name)):
                try:
                    return load_intrinsics(candidate)
                except InputError:
                    continue
        elif (folder / name).is_file():
            return load_intrinsics(folder / name)
    return None


def missing_intrinsics(folder: Path, looked_for: str) -> InputError:
    """The error for a sequence without intrinsics."""
    return InputError(
        f"no intrinsics: found no {looked_for}; give --intrinsics fx,fy,cx,cy "
        "(or a 3x3 K file, an Open3D intrinsic JSON, a camera.yaml)",
        file=folder,
    )
