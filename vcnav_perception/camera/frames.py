"""One depth frame: the image, the camera that took it, where it was, and when.

The same type comes out of a simulated camera (:class:`~vcnav_perception.perception.depth.
DepthPerception`, through :attr:`StepRecord.frame
<vcnav_perception.simulation.StepRecord>`) and out of a recorded sequence
(:func:`~vcnav_perception.sequences.iter_sequence`), so recorders, overlays and videos work
on either.

Conventions (DESIGN.md): ``depth`` is z-depth in metres, float32, ``+inf`` where nothing was
hit within range (no return), ``NaN`` where the pixel is invalid; ``T_world_cam`` maps camera
points into the world (``X_w = R X_c + t``), OpenCV camera axes.

Frames of 16-bit recordings
    A sequence reader makes its 16-bit frames with :meth:`DepthFrame.from_raw`: the frame
    keeps the integers (:attr:`DepthFrame.raw`, a :class:`~vcnav_perception.camera.depth_io.
    RawDepth`) and converts them to metres on the first access to ``depth`` (then keeps
    them). Code that only needs a few pixels (the scan at ``rho = 0``, the count of valid
    pixels) reads ``raw`` and never converts the whole image; ``depth`` is the same either
    way. :func:`dataclasses.replace` of such a frame gives a frame holding ``depth`` only.
A *scan-only* frame (``camera.render: scan``, :class:`ScanWindow`) holds only the pixels a
cone scan can read; its :attr:`DepthFrame.window` says which, and every other pixel is
``NaN``, so a reader that ignores the window takes them for invalid (unknown), never for
free space.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

from .depth_io import RawDepth
from .pinhole import PinholeCamera

__all__ = ["DepthFrame", "ScanWindow"]


@dataclass(frozen=True, eq=False)
class ScanWindow:
    """Which pixels of a scan-only frame were rendered, and how far (the derivation is in
    :mod:`vcnav_perception.camera.rendering`, "Scan-only frames").

    A scan-only frame holds three kinds of pixels:

    * ``cone`` pixels (centre ray within ``half_angle`` of ``axis``): the first surface if
      its range (distance from the camera centre) is ``<= reach``, else ``+inf``: no
      surface that could block a boundary;
    * ``samples`` (each boundary's own pixels: the nearest and the 4 bilinear corners, and
      around a nearest one that renders invalid the square its dropout reading looks at,
      :mod:`vcnav_perception.perception.depth`): as in the full frame, out to the sensor's
      ``max_range``;
    * every other pixel: ``NaN``, not rendered.

    Attributes
    ----------
    axis : (3,) float
        Unit axis of the window in the camera frame (the cones' axis ``a``).
    half_angle : float
        Angular radius of the window, rad (``pi``: the whole image; ``nan``: no cone
        pixels, at clearance 0 the samples are all a scan reads).
    reach : float
        Range beyond which a cone pixel reads ``+inf``, m (``l_max + rho``).
    cone : (H, W) bool
        The cone pixels.
    samples : (K,) int
        Flat pixel indices (``v * W + u``) of the boundaries' own pixels (and the squares
        around the invalid ones).
    bounds : (v0, v1, u0, u1) or None
        Rows ``v0 <= v < v1`` and columns ``u0 <= u < u1`` holding every cone pixel
        (``None``: there are none).
    """

    axis: NDArray[np.float64]
    half_angle: float
    reach: float
    cone: NDArray[np.bool_]
    samples: NDArray[np.intp]
    bounds: tuple[int, int, int, int] | None = None

    @property
    def rendered(self) -> NDArray[np.bool_]:
        """(H, W) bool: every pixel that holds a rendered value (cone pixels and samples)."""
        out = self.cone.copy()
        out.reshape(-1)[self.samples] = True
        return out


DepthImage = NDArray[np.float32]


class _Depth:
    """:attr:`DepthFrame.depth`: the image the frame was made with, or the conversion of
    its :attr:`~DepthFrame.raw` integers, made on first access and kept. (A descriptor
    field of the dataclass: ``__init__`` stores through :meth:`__set__`; it has no
    default, as ``__get__`` on the class raises ``AttributeError``.)"""

    @overload
    def __get__(self, frame: None, owner: Any) -> _Depth: ...
    @overload
    def __get__(self, frame: DepthFrame, owner: Any) -> DepthImage | None: ...
    def __get__(self, frame: DepthFrame | None, owner: Any = None) -> Any:
        if frame is None:
            raise AttributeError("depth")
        stored = frame.__dict__
        if "_depth" not in stored:  # made from raw, not converted yet
            raw = stored.get("raw")
            stored["_depth"] = None if raw is None else raw.metres()
        return stored["_depth"]

    def __set__(self, frame: DepthFrame, value: DepthImage | None) -> None:
        frame.__dict__["_depth"] = value


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """A depth image with its intrinsics, pose and time.

    Attributes
    ----------
    depth : (H, W) float32 or None
        Z-depth, m: ``+inf`` no return, ``NaN`` invalid. ``None`` when the frame could not be
        read (``error`` says why). Of a frame made :meth:`from_raw`, converted on first
        access.
    camera : PinholeCamera
        The intrinsics the image was taken with (``camera.shape == depth.shape``).
    T_world_cam : (4, 4) float or None
        Camera pose, ``None`` when unknown.
    timestamp : float or None
        Seconds (simulated time, or the recording's clock).
    index : int
        Position in its sequence (0 for a lone frame).
    source : str or None
        Where it came from (a file path, a bag topic), for messages.
    error : str or None
        Why the frame is unusable (truncated file, wrong size, ...); ``None`` when it is fine.
    raw : RawDepth or None
        The 16-bit integers ``depth`` is converted from (:meth:`from_raw`); ``None`` for a
        frame made from metres.
    window : ScanWindow or None
        ``None``: the whole image was rendered (or read). A :class:`ScanWindow`: a
        scan-only frame, ``NaN`` outside the window's pixels.
    """

    depth: _Depth = _Depth()  # a descriptor field without a default (see _Depth) ...
    camera: PinholeCamera  # type: ignore[misc]  # ... which mypy takes for one
    T_world_cam: NDArray[np.float64] | None = None
    timestamp: float | None = None
    index: int = 0
    source: str | None = None
    error: str | None = None
    window: ScanWindow | None = None
    raw: RawDepth | None = field(default=None, init=False, repr=False)

    @property
    def full(self) -> bool:
        """True when every pixel holds what the sensor saw (not a scan-only frame)."""
        return self.window is None

    @classmethod
    def from_raw(
        cls,
        raw: RawDepth,
        camera: PinholeCamera,
        T_world_cam: NDArray[np.float64] | None = None,
        timestamp: float | None = None,
        index: int = 0,
        source: str | None = None,
    ) -> DepthFrame:
        """A frame that keeps 16-bit integers and converts them to ``depth`` on first
        access (see the module docstring)."""
        frame = cls(None, camera, T_world_cam, timestamp, index, source)
        del frame.__dict__["_depth"]
        object.__setattr__(frame, "raw", raw)
        return frame

    @property
    def valid(self) -> bool:
        """True when the frame holds an image (``error is None``); never converts ``raw``."""
        return self.error is None and (self.raw is not None or self.depth is not None)
