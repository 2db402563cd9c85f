"""One depth frame: the image, the camera that took it, where it was, and when.

The same type comes out of a simulated camera (:class:`~vcnav_perception.perception.depth.
DepthPerception`, through :attr:`StepRecord.frame
<vcnav_perception.simulation.StepRecord>`) and out of a recorded sequence
(:func:`~vcnav_perception.sequences.iter_sequence`), so recorders, overlays and videos work
on either.

Conventions (DESIGN.md): ``depth`` is z-depth in metres, float32, ``+inf`` where nothing was
hit within range (no return), ``NaN`` where the pixel is invalid; ``T_world_cam`` maps camera
points into the world (``X_w = R X_c + t``), OpenCV camera axes.

A *scan-only* frame (``camera.render: scan``, :class:`ScanWindow`) holds only the pixels a
cone scan can read; its :attr:`DepthFrame.window` says which, and every other pixel is
``NaN``, so a reader that ignores the window takes them for invalid (unknown), never for
free space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .camera import PinholeCamera

__all__ = ["DepthFrame", "ScanWindow"]


@dataclass(frozen=True, eq=False)
class ScanWindow:
    """Which pixels of a scan-only frame were rendered, and how far (the derivation is in
    :mod:`vcnav_perception.rendering`, "Scan-only frames").

    A scan-only frame holds three kinds of pixels:

    * ``cone`` pixels (centre ray within ``half_angle`` of ``axis``): the first surface if
      its range (distance from the camera centre) is ``<= reach``, else ``+inf``: no
      surface that could block a boundary;
    * ``samples`` (each boundary's own pixels: the nearest and the 4 bilinear corners): as
      in the full frame, out to the sensor's ``max_range``;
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
        Flat pixel indices (``v * W + u``) of the boundaries' own pixels.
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


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """A depth image with its intrinsics, pose and time.

    Attributes
    ----------
    depth : (H, W) float32 or None
        Z-depth, m: ``+inf`` no return, ``NaN`` invalid. ``None`` when the frame could not be
        read (``error`` says why).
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
    window : ScanWindow or None
        ``None``: the whole image was rendered (or read). A :class:`ScanWindow`: a
        scan-only frame, ``NaN`` outside the window's pixels.
    """

    depth: NDArray[np.float32] | None
    camera: PinholeCamera
    T_world_cam: NDArray[np.float64] | None = None
    timestamp: float | None = None
    index: int = 0
    source: str | None = None
    error: str | None = None
    window: ScanWindow | None = None

    @property
    def full(self) -> bool:
        """True when every pixel holds what the sensor saw (not a scan-only frame)."""
        return self.window is None

    @property
    def valid(self) -> bool:
        """True when the frame holds an image (``error is None``)."""
        return self.error is None and self.depth is not None
