"""Pinhole depth camera and how it is mounted on the UAV.

Conventions (OpenCV/TUM): camera frame ``x`` right, ``y`` down, ``z`` forward; pixel
``(u, v)`` = (column, row) with integer values at pixel centres; a camera point ``(x, y, z)``
projects to ``u = fx x / z + cx``, ``v = fy y / z + cy``. A negative ``fy`` (ICL-NUIM's
flipped rows) is allowed. Depth is ``z``-depth in metres. Poses are ``T_world_cam``
(``X_w = R X_c + t``).

Mounts
    ``forward`` (default): the optical axis follows the motion direction ``a``; image right
    is the cone frame's ``e1`` and image up its ``e2``, so every cone is centred in the image.
    ``level``: a gimballed camera that keeps the horizon level — yaw follows the heading,
    pitch and roll stay zero — so a climbing or descending UAV sees its cones off-centre.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.config import Fields, read_yaml
from .._shared.constants import WORLD_UP, tol
from .._shared.errors import InputError, one_of
from .._shared.textfiles import read_json
from ..vision.cones import cone_frame

__all__ = [
    "CAMERA_MOUNTS",
    "DEPTH_SAMPLING",
    "RENDER_MODES",
    "PinholeCamera",
    "camera_pose",
    "check_image_size",
    "principal_point_note",
]

FloatArray = NDArray[np.float64]
CAMERA_MOUNTS: tuple[str, ...] = ("forward", "level")
#: How a scan reads a boundary's depth sample (see :mod:`vcnav_perception.perception.depth`).
DEPTH_SAMPLING: tuple[str, ...] = ("bilinear", "nearest")
#: What a simulated depth camera renders (``camera.render``): ``full`` every pixel, ``scan``
#: only what the cone scan reads (:mod:`vcnav_perception.camera.rendering`, "Scan-only frames"),
#: ``auto`` scan-only when nothing else reads the images
#: (:class:`~vcnav_perception.simulation.Simulation` decides).
RENDER_MODES: tuple[str, ...] = ("auto", "full", "scan")


def check_image_size(image: Any) -> None:
    """Check that the frozen dataclass ``image`` has a positive integer ``width`` and
    ``height`` (a camera, a sensor's resolution), and store them as ``int``.

    Raises
    ------
    InputError
        Naming ``width`` or ``height``.
    """
    for name in ("width", "height"):
        value = getattr(image, name)
        if int(value) != value or value < 1:
            raise InputError(f"must be a positive integer, got {value}", field=name)
        object.__setattr__(image, name, int(value))


def principal_point_note(camera: PinholeCamera) -> str | None:
    """A warning when the principal point ``(cx, cy)`` lies outside the image (``0 <= cx
    <= W``, ``0 <= cy <= H``), which a real depth camera's never does: the intrinsics are
    likely in the wrong order or for another image size; else ``None``."""
    inside_x = 0.0 <= camera.cx <= camera.width
    inside_y = 0.0 <= camera.cy <= camera.height
    if inside_x and inside_y:
        return None
    return (
        f"the principal point (cx, cy) = ({camera.cx:g}, {camera.cy:g}) lies outside the "
        f"{camera.width}x{camera.height} image: the intrinsics are likely in the wrong order "
        "or for another image size (--intrinsics fx,fy,cx,cy)"
    )


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """A pinhole camera: image size in pixels and intrinsics ``fx, fy, cx, cy`` in pixels.

    Examples
    --------
    >>> cam = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
    >>> cam.project([[0.0, 0.0, 2.0]])[0]
    array([[319.5, 239.5]])
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        check_image_size(self)
        for name in ("fx", "fy", "cx", "cy"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise InputError(f"must be finite, got {value}", field=name)
            object.__setattr__(self, name, value)
        for name in ("fx", "fy"):
            if abs(getattr(self, name)) < tol.zero:
                raise InputError("must be non-zero", field=name)

    def __reduce__(self) -> tuple[Any, tuple[int, int, float, float, float, float]]:
        """Pickled as its six numbers, without the cached rays (MB at 640x480); unpickled
        as the one camera of these numbers in this process (:func:`_shared_camera`), so
        a worker process that receives frame after frame keeps one camera and its caches."""
        return _shared_camera, (self.width, self.height, self.fx, self.fy, self.cx, self.cy)

    # -- other ways to say the same intrinsics ----------------------------------------------
    @classmethod
    def from_K(
        cls, K: ArrayLike, width: int, height: int, *, file: str | Path | None = None
    ) -> PinholeCamera:
        """A camera from its 3x3 intrinsic matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``
        (pixels) and image size.

        Raises
        ------
        InputError
            ``K`` is not 3x3 and finite, has skew (``K[0, 1] != 0``) or a last row other than
            ``[0, 0, 1]``; ``file`` (where ``K`` came from) is named in the message.
        """
        k = np.asarray(K, dtype=np.float64)
        if k.shape != (3, 3) or not np.all(np.isfinite(k)):
            raise InputError(
                f"must be a finite 3x3 matrix, got shape {k.shape}", file=file, field="K"
            )
        scale = max(abs(k[0, 0]), abs(k[1, 1]), 1.0)
        if abs(k[0, 1]) > 1e-9 * scale or abs(k[1, 0]) > 1e-9 * scale:
            raise InputError(f"skew is not supported (K[0, 1] = {k[0, 1]:g})", file=file, field="K")
        if not np.allclose(k[2], [0.0, 0.0, 1.0], atol=1e-9):
            raise InputError(
                f"last row must be [0, 0, 1], got {k[2].tolist()}", file=file, field="K"
            )
        try:
            return cls(width, height, k[0, 0], k[1, 1], k[0, 2], k[1, 2])
        except (InputError, TypeError, ValueError) as exc:
            field = exc.field if isinstance(exc, InputError) else None
            raise InputError(getattr(exc, "reason", str(exc)), file=file, field=field) from exc

    @classmethod
    def from_open3d(cls, intrinsic: Any) -> PinholeCamera:
        """A camera from Open3D's ``PinholeCameraIntrinsic``: the object itself, the path of
        the JSON file Open3D writes for it (``o3d.io.write_pinhole_camera_intrinsic``), or
        that JSON already parsed (``width``, ``height``, ``intrinsic_matrix``: 9 numbers in
        column-major order, as Open3D stores them).
        """
        file: str | Path | None = None
        data = intrinsic
        if isinstance(intrinsic, (str, Path)):
            file = Path(intrinsic)
            data = read_json(file, what="intrinsics file")
        if hasattr(data, "intrinsic_matrix") and hasattr(data, "width"):
            return cls.from_K(np.asarray(data.intrinsic_matrix), data.width, data.height)
        if not isinstance(data, dict) or not {"width", "height", "intrinsic_matrix"} <= set(data):
            raise InputError(
                "an Open3D camera intrinsic needs width, height and intrinsic_matrix", file=file
            )
        try:
            values = np.asarray(data["intrinsic_matrix"], dtype=np.float64)
        except (TypeError, ValueError, OverflowError):  # OverflowError: a 400-digit integer
            values = np.zeros(0)
        if values.size != 9:
            raise InputError("must hold 9 numbers", file=file, field="intrinsic_matrix")
        # Open3D writes the matrix column by column
        k = values.reshape(3, 3).T if values.ndim == 1 else values
        return cls.from_K(k, data["width"], data["height"], file=file)

    def as_dict(self) -> dict[str, Any]:
        """``width, height, fx, fy, cx, cy`` (what :meth:`from_yaml` reads back)."""
        return {k: getattr(self, k) for k in ("width", "height", "fx", "fy", "cx", "cy")}

    @classmethod
    def from_yaml(cls, path: str | Path) -> PinholeCamera:
        """A camera from a YAML file with ``width, height, fx, fy, cx, cy`` (pixels), such as
        the ``camera.yaml`` that :class:`~vcnav_perception.sequences.recording.TumRecorder` writes;
        other keys are ignored."""
        f = Fields(read_yaml(path), path)
        return f.convert(
            "camera",
            lambda: cls(
                f.number("width", integer=True, minimum=1),
                f.number("height", integer=True, minimum=1),
                f.number("fx"),
                f.number("fy"),
                f.number("cx"),
                f.number("cy"),
            ),
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``, the shape of a depth image."""
        return (self.height, self.width)

    @property
    def matrix(self) -> FloatArray:
        """Intrinsic matrix ``K`` : (3, 3) float."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Camera-frame points (..., 3) to pixels ``uv`` (..., 2) and depths ``z`` (...)."""
        p = np.asarray(points, dtype=np.float64)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * p[..., 0] / z + self.cx
            v = self.fy * p[..., 1] / z + self.cy
        return np.stack([u, v], axis=-1), z

    def back_project(self, uv: ArrayLike, z: ArrayLike) -> FloatArray:
        """Pixels ``uv`` (..., 2) with z-depths ``z`` (...) to camera-frame points (..., 3)."""
        uv = np.asarray(uv, dtype=np.float64)
        z = np.asarray(z, dtype=np.float64)
        x = (uv[..., 0] - self.cx) / self.fx * z
        y = (uv[..., 1] - self.cy) / self.fy * z
        return np.stack(np.broadcast_arrays(x, y, z), axis=-1)

    @cached_property
    def pixel_rays(self) -> FloatArray:
        """Ray through every pixel centre with ``z = 1`` : (H, W, 3) float (read-only).

        ``depth[..., None] * pixel_rays`` back-projects a whole z-depth image.
        """
        x = (np.arange(self.width, dtype=np.float64) - self.cx) / self.fx
        y = (np.arange(self.height, dtype=np.float64) - self.cy) / self.fy
        rays = np.empty((self.height, self.width, 3))
        rays[..., 0] = x[None, :]
        rays[..., 1] = y[:, None]
        rays[..., 2] = 1.0
        rays.setflags(write=False)
        return rays

    @cached_property
    def pixel_ray_norms(self) -> FloatArray:
        """``|pixel_rays|`` : (H, W) float (read-only), >= 1.

        The range (apex-to-point distance) of a pixel with z-depth ``z`` is ``z * norm``.
        """
        norms = np.linalg.norm(self.pixel_rays, axis=-1)
        norms.setflags(write=False)
        return norms

    @cached_property
    def pixel_directions(self) -> FloatArray:
        """Unit direction of every pixel ray, ``pixel_rays / pixel_ray_norms`` : (H, W, 3)
        float (read-only)."""
        unit = self.pixel_rays / self.pixel_ray_norms[..., None]
        unit.setflags(write=False)
        return unit

    def contains(self, uv: ArrayLike) -> NDArray[np.bool_]:
        """Which pixel coordinates fall on the image (pixel ``i`` spans ``[i - 0.5, i + 0.5)``)."""
        uv = np.asarray(uv, dtype=np.float64)
        u, v = uv[..., 0], uv[..., 1]
        return (u >= -0.5) & (u < self.width - 0.5) & (v >= -0.5) & (v < self.height - 0.5)


#: Cameras unpickled in this process, by their numbers (:meth:`PinholeCamera.__reduce__`).
_UNPICKLED: dict[tuple[int, int, float, float, float, float], PinholeCamera] = {}
_UNPICKLED_MAX = 16


def _shared_camera(
    width: int, height: int, fx: float, fy: float, cx: float, cy: float
) -> PinholeCamera:
    """The camera of these numbers unpickled before in this process, else a new one (at
    most :data:`_UNPICKLED_MAX` are kept; immutable, so sharing one is safe)."""
    key = (width, height, fx, fy, cx, cy)
    camera = _UNPICKLED.get(key)
    if camera is None:
        if len(_UNPICKLED) >= _UNPICKLED_MAX:
            _UNPICKLED.pop(next(iter(_UNPICKLED)))
        camera = _UNPICKLED[key] = PinholeCamera(width, height, fx, fy, cx, cy)
    return camera


def camera_pose(
    position: ArrayLike, heading: ArrayLike, mount: str = "forward", *, up: ArrayLike = WORLD_UP
) -> FloatArray:
    """``T_world_cam`` (4, 4) of a camera at ``position`` mounted on a UAV moving along ``heading``.

    ``forward``: ``z_cam = a``, ``x_cam = e1``, ``y_cam = -e2`` (the cone frame).
    ``level``: ``z_cam`` is ``a`` projected on the horizontal plane, ``y_cam = -up``; for a
    vertical ``a`` it falls back to the forward mount.
    """
    if mount not in CAMERA_MOUNTS:
        raise InputError(one_of(CAMERA_MOUNTS, mount), field="mount")
    a = np.asarray(heading, dtype=np.float64)
    up_v = np.asarray(up, dtype=np.float64)
    if mount == "level":
        flat = a - np.dot(a, up_v) * up_v
        if np.linalg.norm(flat) > tol.parallel:
            a = flat
    frame = cone_frame(a, up_v)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([frame.right, -frame.up, frame.axis])
    pose[:3, 3] = np.asarray(position, dtype=np.float64)
    return pose
