"""``depth`` perception: the vision cones read off a z-depth image (Ming & Huang 2021, Sec. 3).

The scan is done in the camera frame (OpenCV: ``x`` right, ``y`` down, ``z`` forward) with
the apex at the camera centre. Boundary ``k`` of cone ``c`` has unit direction ``d_ck``
(:meth:`VisionCones.directions`) and length ``l_c``; its pixel is the projection
``u = fx d_x / d_z + cx``, ``v = fy d_y / d_z + cy``.

Depth samples
    A pixel is *valid* when its z-depth is positive, not NaN and ``>= min_range``; ``+inf``
    (or ``z > max_range``) is a valid *no hit*. ``NaN`` and ``0`` (an integer image's
    "invalid", kept as 0 by a careless conversion) are invalid. A boundary's sample is read
    at its sub-pixel position by ``sampling``:

    ``nearest``
        the pixel that contains it;
    ``bilinear`` (default)
        bilinear interpolation of the *inverse* depth ``1/z`` of the 4 surrounding pixels,
        when all 4 are valid and finite; otherwise (an edge, a hole, a silhouette) the
        nearest pixel (an invalid one is read as below, "Isolated dropouts at a sample").
        On a plane ``1/z`` is affine in ``(u, v)`` (``n . X = e`` with
        ``X = z r_c`` gives ``1/z = n . r_c / e``), so this is exact on planar surfaces,
        where interpolating ``z`` is not.

    The sample's range along the boundary is ``range = z / d_z`` (the back-projected point
    ``z d / d_z``): ``inf`` for no hit, ``nan`` for unknown.

Isolated dropouts at a sample
    Real depth cameras lose scattered single pixels (speckle, weak returns: the sensor
    models' ``dropout``). When the pixel a boundary is read at (the nearest; ``bilinear``
    falls back to it whenever one of the 4 is invalid) is invalid, the scan tells an
    *isolated dropout* from a *hole* with the notion ``unknown='near'`` uses: a hole's
    invalid pixels survive a :data:`NEAR_HOLE_PX` x :data:`NEAR_HOLE_PX` morphological
    opening of the invalid mask (:func:`_hole_mask`), a dropout's do not. A hole stays
    unknown. A dropout is read from its valid 3 x 3 neighbours (``+inf`` no hit counts as
    valid): the *smallest* z-depth among them, the nearest surface next to the lost pixel.
    That is the conservative reading: a boundary is blocked when its sample's range is
    ``<= l_c (+ rho)``, so a nearer reading blocks every boundary a farther one blocks; the
    pixel's surface, lying between measured neighbours a pixel (``r / |f|`` at range ``r``)
    apart, is read as the nearest of them, as a 3 x 3 minimum filter of the valid pixels
    would read it (an interpolation, or the farthest neighbour, could read a silhouette's
    background through an obstacle's edge). A dropout with no valid neighbour stays
    unknown. The decision looks at the (2 :data:`NEAR_HOLE_PX` - 1)-square around the
    sample only (a pixel survives the opening iff some all-invalid
    :data:`NEAR_HOLE_PX`-square holds it) and is the same as the opening of the whole
    image (the tests compare them); only the sample's reading changes, not the measured
    points of the neighbourhood test. On images without invalid sample pixels (a clean
    render) nothing changes.

``clearance = 0``: the paper's literal test
    free iff ``range > l_c``.

``clearance = rho > 0`` (default ``0.25`` m, the UAV radius): configuration space
    A boundary is blocked when any measured surface point ``p`` (every valid finite pixel
    back-projected, ``z <= max_range``) lies within ``rho`` of its segment ``0 .. l_c d``,
    or when its own sample has ``range <= l_c + rho``. Because the capsule around a segment
    that starts at the apex is star-shaped about the apex, the first surface along a pixel
    ray is all that matters: if a hidden point ``q`` is within ``rho`` of segment point
    ``s``, the visible point ``lambda q`` (``lambda < 1``) is within ``lambda rho`` of
    ``lambda s``. The test is exact for the measured points (what falls between pixels is
    not seen: at range ``r`` neighbouring pixels are ``r / |f|`` apart).

    Each point blocks, on each cone, a circular arc of boundaries, computed exactly over
    (points x cones) by :mod:`vcnav_perception.perception.arcs` (the derivation is there):
    ``O(P N)`` work, not ``O(P N M)``. Pixels are first culled exactly (a blocking point has
    ``r <= l_max + rho`` and ``gamma <= theta_max + asin(min(1, rho / r))``).

Clear length (``clear_length=True``)
    The predictive all-blocked fallback (:mod:`~vcnav_perception.vision.selection`) asks how
    far along a direction ``d`` (a boundary, or the heading) the test above stays free: the
    first arc length ``s`` at which a measured point comes within ``rho`` of the segment
    ``0 .. s d``. A point first touches the growing segment at its end, so this is where a
    sphere of radius ``rho`` swept along the ray first touches a point
    (:func:`~vcnav_perception.world.geometry.swept_sphere_contact`), over the points the
    neighbourhood test reads (ignored pixels left out, with ``unknown='near'`` the holes at
    ``rho``), found only when asked. The bare ray range ``r`` misses a surface beside the
    ray, within ``rho``, that blocks the boundary.

Unknown boundaries
    A boundary whose direction has ``d_z <= 0``, whose pixel is off the image or whose own
    sample is invalid (a hole, or a dropout without a valid neighbour: "Isolated dropouts at
    a sample") is unknown, and the ``unknown`` policy folds it in (blocked by
    default). With ``rho > 0`` the neighbourhood test uses what was measured: a boundary
    that a measured point blocks is *known* blocked even when its own pixel is unknown;
    otherwise its verdict is its own pixel's. Obstacles outside the field of view, and
    (but with ``unknown='near'``) surfaces hidden by invalid pixels, are not seen.

Invalid pixels (``unknown='near'``)
    A depth camera returns nothing for surfaces nearer than its minimum range
    (``near_range``: the sensor model's, or ``min_range``): such a surface lies on its
    pixels' rays, at a z-depth below ``near_range``, and nothing tells how near. Along a
    ray the capsule around a segment from the apex is an interval ``[0, r_exit]`` of
    ranges (it holds the apex and is star-shaped about it), so a nearer surface blocks
    every boundary a farther one blocks, and more: the reading that is safe for every
    depth it may have is the nearest, the clearance ``rho`` (nearer, the UAV's clearance
    sphere already touches it). ``unknown='near'`` reads every *hole* (invalid pixels that
    survive a :data:`NEAR_HOLE_PX` x :data:`NEAR_HOLE_PX` morphological opening: a region
    an obstacle could fill, not an isolated dropout or a thin projector shadow) as a
    surface at z-depth ``rho`` in the neighbourhood test, and folds unknown boundaries as
    blocked. Its cost is precision: a hole left by a black or specular surface blocks the
    same. It acts only when the minimum range (``max(near_range, min_range)``) exceeds
    ``rho``: a surface nearer than a smaller one is inside the clearance already (a
    collision), and without a minimum range a hole says nothing about nearness; otherwise
    ``near`` is ``blocked``. The accuracy guide (docs/guides/accuracy.md) has both
    policies' false-free rate and precision.

Cost
    Per frame, a few vectorised passes over the image (range ``z |r_c|`` from the camera's
    cached ray norms, the reach mask) and the arcs of the pixels in reach. Cones whose every
    boundary is already blocked by its own sample are skipped. With many pixels in reach (a
    near surface) the answer is found in stages that do not change it: the exact test on
    every 4th row and column first, then only on the 8 x 8 pixel tiles whose bounding cone
    of directions, widened by the largest blocking angle ``acos(kappa)`` of the tile's
    nearest pixel, still reaches a boundary left open. A :class:`DepthScanner` given 16-bit
    frames (a recording) bounds each tile's ranges from its smallest raw value instead
    and reads only the pixels of the tiles that may block (:func:`_raw_tiles_blocked`):
    one pass over the integers per frame, the same scan. Each exact test computes an arc
    only for the (pixel, cone) pairs that block part of a cone
    (:func:`~vcnav_perception.perception.arcs.arc_cover`); the 16-bit path tests and culls
    only on the cones that still have an open boundary.

Scan-only rendering (``render='scan'``, scenario key ``camera.render``)
    The scan reads two things off an image: each boundary's own sample (its nearest pixel,
    or the 4 bilinear corners) and the surface points that can come within ``rho`` of a
    segment. With ``render='scan'``, :meth:`DepthPerception.capture` renders just those
    (:meth:`~vcnav_perception.camera.rendering.DepthRenderer.render_window`; the window's
    derivation is in :mod:`vcnav_perception.camera.rendering`, "Scan-only frames"): the samples
    in full (and, around a sample pixel that renders invalid, the square the dropout reading
    looks at: "Isolated dropouts at a sample"), the pixels within the per-frame window
    ``W = theta_max + asin(min(1, rho / g))`` (``g``: a lower bound on the range of the
    nearest obstacle in view) out to
    ``reach = l_max + rho`` (farther: ``+inf``), every other pixel ``NaN``. The scan is the
    same as on the full frame, ranges included (the tests compare them bit for bit): a
    pixel outside the window, or farther than ``reach``, blocks nothing, and ``NaN`` and
    ``+inf`` block nothing either; the scan looks only inside the window's rectangle. The
    frame says what it holds (:attr:`DepthFrame.window
    <vcnav_perception.camera.frames.DepthFrame>`); :meth:`DepthPerception.scan_frame` scans a
    scan-only frame only at the state it was captured at. Not with a sensor model, noise
    or preprocessing (they read the whole clean image).

Frames
    :func:`scan_depth` returns a scan in the camera frame, ``cone_frame(heading_cam,
    up_cam)``. :class:`DepthPerception` uses the *world* cone frame ``cone_frame(a, z_up)``
    seen from the camera (the same frame as ``cone_frame(R^T a, R^T z_up)``, and also under
    the vertical-heading fallback), so boundary ``k`` is the same direction as for the
    ``spheres`` and ``rays`` backends, and returns it expressed in the world.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.constants import UAV_RADIUS, tol
from .._shared.errors import InputError, one_of
from ..camera.depth_camera import CameraConfig, check_scan_only
from ..camera.depth_io import UINT16_MAX, DepthTable, RawDepth, depth_from_raw
from ..camera.filters import DepthFilter
from ..camera.frames import DepthFrame
from ..camera.pinhole import (
    CAMERA_MOUNTS,
    DEPTH_SAMPLING,
    RENDER_MODES,
    PinholeCamera,
    camera_pose,
)
from ..camera.rendering import DepthRenderer, apply_depth_limits, check_limits
from ..camera.sensors import AxialNoise, SensorChain, SensorModel
from ..vision.cones import ConeFrame, VisionCones, cone_frame
from ..vision.scan import ClearLength, ConeScan, check_scan_options
from ..world.geometry import unit_vector
from ..world.kinematics import VehicleState
from ..world.obstacles import ObstacleSet
from .arcs import points_blocked
from .tiles import PixelTiles, TileLevels, open_tiles, pixel_tiles, tile_levels

__all__ = ["DepthPerception", "DepthScanner", "scan_depth"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: With at most this many pixels in reach every one is tested directly; with more, a
#: coarse pass (every ``_STRIDE``-th row and column) and a tile cull come first.
_DIRECT_PIXELS = 16384
_STRIDE = 4
#: ``unknown='near'``: invalid regions at least this many pixels wide are holes an
#: obstacle nearer than the minimum range may fill (module docstring, "Invalid pixels").
NEAR_HOLE_PX = 5


# --------------------------------------------------------------------------- input checks
def _check_depth(
    depth: ArrayLike, camera: PinholeCamera, depth_scale: float | None
) -> NDArray[Any]:
    """The depth image as float z-depth in metres (NaN/0 kept: they mean invalid)."""
    z = np.asarray(depth)
    if z.ndim != 2 or z.shape != camera.shape:
        raise InputError(
            f"must be an (H, W) = {camera.shape} image matching the camera intrinsics, "
            f"got shape {z.shape}",
            field="depth",
        )
    if depth_scale is not None:
        scale = float(depth_scale)
        if not (np.isfinite(scale) and scale > 0):
            raise InputError(f"must be a finite number > 0, got {depth_scale}", field="depth_scale")
    if z.dtype.kind in "ui":
        if depth_scale is None:
            raise InputError(
                f"is an integer ({z.dtype}) image; pass depth_scale= (raw units per metre, "
                "TUM 5000, millimetres 1000) or convert it with read_depth/`raw / scale`",
                field="depth",
            )
        out = depth_from_raw(z, scale)
    elif z.dtype.kind == "f":
        out = z.astype(np.float32) if z.dtype == np.float16 else z
        if depth_scale is not None:
            out = out / depth_scale
    else:
        raise InputError(
            f"must be a float z-depth image in metres, got dtype {z.dtype}", field="depth"
        )
    negative = out < 0
    if np.any(negative):
        raise InputError(
            f"has {int(np.count_nonzero(negative))} negative values "
            f"(min {float(np.nanmin(out))}); z-depth must be >= 0 (NaN or 0 = invalid, "
            "+inf = no hit)",
            field="depth",
        )
    return out


def _check_near_range(near_range: float) -> float:
    value = float(near_range)
    if not (np.isfinite(value) and value >= 0.0):
        raise InputError(f"must be a finite number >= 0 m, got {near_range}", field="near_range")
    return value


def _check_options(clearance: float, unknown: str, sampling: str) -> float:
    rho = check_scan_options(clearance, unknown)
    if sampling not in DEPTH_SAMPLING:
        raise InputError(one_of(DEPTH_SAMPLING, sampling), field="sampling")
    return rho


# --------------------------------------------------------------------------- samples
def _clean(z: NDArray[Any], min_range: float, max_range: float) -> FloatArray:
    """Samples as float64: NaN where invalid, ``+inf`` where no hit within range."""
    z = z.astype(np.float64)
    z[~(z > 0.0) | (z < min_range)] = np.nan
    z[z > max_range] = np.inf
    return z


def _dropout_square(centres: NDArray[np.intp], shape: tuple[int, int]) -> NDArray[np.intp]:
    """The flat pixel indices of the square the dropout reading of each of ``centres``
    looks at (module docstring, "Isolated dropouts at a sample"): (K, S, S) int, ``S = 2
    NEAR_HOLE_PX - 1``, ``-1`` off the image; ``centres`` (K,) flat indices ``v W + u`` of
    an (H, W) = ``shape`` image."""
    h, w = shape
    half = NEAR_HOLE_PX - 1
    offsets = np.arange(-half, half + 1)
    v, u = np.divmod(np.asarray(centres, dtype=np.intp), w)
    rows = v[:, None, None] + offsets[None, :, None]
    cols = u[:, None, None] + offsets[None, None, :]
    on = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    return np.where(on, rows * w + cols, -1)


def _hole_mask(invalid: BoolArray) -> BoolArray:
    """(H, W) bool: the invalid pixels of ``invalid`` (H, W) bool that are a *hole*, those
    that survive a :data:`NEAR_HOLE_PX` x :data:`NEAR_HOLE_PX` morphological opening
    (OpenCV's default border: off the image erodes nothing, dilates nothing)."""
    import cv2

    kernel = np.ones((NEAR_HOLE_PX, NEAR_HOLE_PX), dtype=np.uint8)
    return cv2.morphologyEx(invalid.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)


def _all_of_runs(a: BoolArray, k: int, axis: int) -> BoolArray:
    """Whether all ``k`` consecutive entries along ``axis`` of ``a`` are true: ``a``'s
    shape with ``a.shape[axis] - k + 1`` along ``axis`` (entry ``i``: ``a[i : i + k]``)."""
    n = a.shape[axis] - k + 1
    index: list[slice] = [slice(None)] * a.ndim
    index[axis] = slice(0, n)
    out = a[tuple(index)].copy()
    for shift in range(1, k):
        index[axis] = slice(shift, shift + n)
        out &= a[tuple(index)]
    return out


def _dropout_reading(
    z: NDArray[Any] | RawDepth,
    centres: NDArray[np.intp],
    min_range: float,
    max_range: float,
    square: NDArray[np.intp] | None = None,
) -> FloatArray:
    """The sample read at each invalid pixel of ``centres`` (K,) (flat indices of ``z``)
    from its neighbours : (K,) float64 z-depth, m: the smallest valid z-depth of the 3 x 3
    neighbourhood (``+inf``: all of them no hit) when the pixel is an isolated dropout,
    ``NaN`` when it lies in a hole (it survives the :data:`NEAR_HOLE_PX` opening,
    :func:`_hole_mask`) or has no valid neighbour (module docstring, "Isolated dropouts
    at a sample"); ``square``: their :func:`_dropout_square`, when the caller has it)."""
    if square is None:
        square = _dropout_square(centres, z.shape)
    on = square >= 0
    at = np.where(on, square, 0)
    read = z.at(at) if isinstance(z, RawDepth) else np.take(z, at)
    values = np.where(on, _clean(read, min_range, max_range), np.nan)
    # off the image counts as invalid for the erosion (OpenCV's border), as in _hole_mask
    invalid = np.isnan(values)
    k = NEAR_HOLE_PX
    # (K, k, k): the all-invalid k-squares around each pixel (the erosion is separable: all
    # of k consecutive columns, then of k consecutive rows of that)
    eroded = _all_of_runs(_all_of_runs(invalid, k, axis=2), k, axis=1)
    half = k // 2
    centred_on = on[:, half : half + k, half : half + k]  # ... whose centre is on the image
    hole = np.any(eroded & centred_on, axis=(1, 2))
    c = k - 1  # the pixel itself in its square
    ring = values[:, c - 1 : c + 2, c - 1 : c + 2].reshape(len(square), 9)
    valid = ~np.isnan(ring)
    nearest = np.where(valid, ring, np.inf).min(axis=1)
    return np.where(hole | ~valid.any(axis=1), np.nan, nearest)


@dataclass(frozen=True, eq=False)
class _BoundaryPixels:
    """Where every cone boundary's own sample is read in the images of one camera (the
    projection and the ``sampling`` of the module docstring), for one cone frame: found
    once, it reads any number of frames.

    Attributes
    ----------
    dz : (N * M,) float
        ``d_z`` of each boundary direction.
    in_view : (N * M,) bool
        Boundaries in front of the camera whose pixel is on the image.
    rows, cols : (P, K) int
        The pixels read for the ``K`` boundaries in view: the nearest (``P = 1``), then
        (``bilinear``, ``P = 5``) the 4 around the sample (clipped into the image).
    index : (P, K) int
        The same as flat indices ``rows W + cols``.
    fu, fv : (K,) float
        Bilinear weights, the sample's offset from the top-left of the 4.
    inside : (K,) bool
        All 4 lie on the image (bilinear is possible).
    """

    dz: FloatArray
    in_view: BoolArray
    rows: NDArray[np.intp]
    cols: NDArray[np.intp]
    index: NDArray[np.intp]
    fu: FloatArray
    fv: FloatArray
    inside: BoolArray
    _squares: dict[tuple[int, int], NDArray[np.intp]] = field(
        default_factory=dict, init=False, repr=False
    )

    @classmethod
    def of(
        cls, camera: PinholeCamera, cones: VisionCones, frame: ConeFrame, sampling: str
    ) -> _BoundaryPixels:
        """The boundaries' pixels of ``cones`` in the camera-frame cone ``frame``."""
        uv, dz = camera.project(cones.directions(frame).reshape(-1, 3))
        in_view = (dz > tol.zero) & camera.contains(uv)
        h, w = camera.shape
        u, v = uv[in_view, 0], uv[in_view, 1]
        rows = np.clip(np.floor(v + 0.5).astype(np.intp), 0, h - 1)[None]
        cols = np.clip(np.floor(u + 0.5).astype(np.intp), 0, w - 1)[None]
        u0, v0 = np.floor(u), np.floor(v)
        fu, fv = u - u0, v - v0
        inside = (u0 >= 0) & (u0 + 1 <= w - 1) & (v0 >= 0) & (v0 + 1 <= h - 1)
        if sampling == "bilinear" and np.any(inside):
            # indices clipped into the image; only the ``inside`` ones are used
            iu0 = np.clip(u0, 0, max(w - 2, 0)).astype(np.intp)
            iv0 = np.clip(v0, 0, max(h - 2, 0)).astype(np.intp)
            iu1, iv1 = np.minimum(iu0 + 1, w - 1), np.minimum(iv0 + 1, h - 1)
            rows = np.concatenate([rows, np.stack([iv0, iv0, iv1, iv1])])
            cols = np.concatenate([cols, np.stack([iu0, iu1, iu0, iu1])])
        return cls(dz, in_view, rows, cols, rows * w + cols, fu, fv, inside)

    def squares(self, shape: tuple[int, int]) -> NDArray[np.intp]:
        """(K, S, S) int: the :func:`_dropout_square` of every nearest pixel, in an
        (H, W) = ``shape`` image (found once: a sequence reads many frames at one
        heading)."""
        kept = self._squares.get(shape)
        if kept is None:
            kept = self._squares[shape] = _dropout_square(self.index[0], shape)
        return kept

    def sample(self, z: NDArray[Any] | RawDepth, min_range: float, max_range: float) -> FloatArray:
        """Each boundary's own sample of the image ``z`` (see the module docstring) : (N *
        M,) float64 z-depth, m; ``NaN`` unknown (and off the view), ``+inf`` no hit."""
        # 16-bit integers are converted at these pixels only (RawDepth.at: the same numbers)
        read = z.at(self.index) if isinstance(z, RawDepth) else z[self.rows, self.cols]
        values = _clean(read, min_range, max_range)
        lost = np.isnan(values[0])
        if lost.any():  # isolated dropouts are read from their neighbours, holes stay NaN
            square = self.squares(z.shape)[lost]
            values[0, lost] = _dropout_reading(z, self.index[0, lost], min_range, max_range, square)
        out = values[0]
        if len(values) == 5:
            inv = 1.0 / values[1:]  # nan stays nan, inf -> 0
            ok = self.inside & (np.isfinite(inv) & (inv > 0.0)).all(axis=0)
            fu, fv = self.fu, self.fv
            top = inv[0] * (1.0 - fu) + inv[1] * fu
            bottom = inv[2] * (1.0 - fu) + inv[3] * fu
            with np.errstate(divide="ignore", invalid="ignore"):
                interp = 1.0 / (top * (1.0 - fv) + bottom * fv)
            out = np.where(ok, interp, out)
        z_b = np.full(self.dz.shape, np.nan)
        z_b[self.in_view] = out
        return z_b


class _RawReach:
    """Which 16-bit values put a pixel's measured point in reach (range ``<= reach`` m,
    z-depth within the limits), for one camera, depth table, reach and limits: the same
    pixels as the test in metres, found on the integers.

    The measured depths (finite, positive, within the limits) of a reader's table grow
    with ``raw`` (``raw / scale``), and a pixel's range ``z |r_c|`` with its depth, so the
    values in reach of a pixel are the measured ones in ``first .. last`` (the caller drops
    the others, :attr:`measured`). A pixel's ``last`` is found the first time it is asked
    for (:meth:`last_at`) and kept: a scan reads the pixels of the tiles near the open
    boundaries only, so a run finds the thresholds of the pixels it reads, not of every
    pixel of the camera.

    Attributes
    ----------
    first : int
        The smallest raw value whose depth is measured.
    measured : (65536,) bool
        Raw values whose depth is measured.
    lower : (65536,) float
        A lower bound on the depth (m) of the measured values ``>= raw``, indexed by the
        key ``(raw - first) mod 65536`` (:func:`_tile_keys`): the depth of the smallest
        measured value ``>= raw``; ``inf`` for the values below ``first`` (the keys that
        wrapped) and above every measured one. The smallest key of a group of pixels
        bounds the depth of its measured ones from below.
    """

    def __init__(
        self,
        first: int,
        measured: BoolArray,
        lower: FloatArray,
        raws: NDArray[np.intp],
        values: FloatArray,
        norms: FloatArray,
        reach: float,
    ):
        self.first, self.measured, self.lower = first, measured, lower
        self._raws, self._values, self._reach = raws, values, reach
        self._shape = norms.shape
        self._norms = norms.ravel()
        self._last = np.full(self._norms.size, -1, dtype=np.int32)  # -1: not found yet
        self._whole: NDArray[np.uint16] | None = None

    @classmethod
    def of(
        cls,
        table: DepthTable,
        norms: FloatArray,
        reach: float,
        min_range: float,
        max_range: float,
    ) -> _RawReach | None:
        """``None`` when the table's measured depths do not grow with the raw value, or
        raw 0 is one of them (then the test is done in metres)."""
        z = table.metres  # float32, compared as the test in metres compares the image
        measured = ((z >= min_range) if min_range > 0.0 else (z > 0.0)) & np.isfinite(z)
        if np.isfinite(max_range):
            measured &= z <= max_range
        raws = np.flatnonzero(measured)
        values = z[raws].astype(np.float64)
        if raws.size == 0 or raws[0] == 0 or np.any(np.diff(values) < 0.0):
            return None
        first = int(raws[0])
        keyed = np.arange(UINT16_MAX + 1 - first) + first  # the raw values >= first
        at = np.searchsorted(raws, keyed, side="left")
        lower = np.full(UINT16_MAX + 1, np.inf)
        lower[: keyed.size] = np.where(
            at < raws.size, values[np.minimum(at, raws.size - 1)], np.inf
        )
        lower.setflags(write=False)
        return cls(first, measured, lower, raws, values, np.asarray(norms, np.float64), reach)

    def _find(self, pixels: NDArray[np.intp]) -> NDArray[np.intp]:
        """The largest raw value in reach (0: none) of flat ``pixels`` (K,): the count of
        values with ``value * norm <= reach``, found by bisection on ``reach / norm``, then
        moved (monotone) until the product itself agrees."""
        raws, values, reach = self._raws, self._values, self._reach
        flat = self._norms[pixels]
        count = np.searchsorted(values, reach / flat, side="right")
        while True:
            more = (count < raws.size) & (values[np.minimum(count, raws.size - 1)] * flat <= reach)
            count += more
            fewer = (count > 0) & ~(values[np.maximum(count - 1, 0)] * flat <= reach)
            count -= fewer
            if not (more.any() or fewer.any()):
                break
        return np.where(count > 0, raws[np.maximum(count - 1, 0)], 0)

    def last_at(self, pixels: NDArray[np.intp]) -> NDArray[np.int32]:
        """Per flat pixel of ``pixels`` (any shape), the largest raw value in reach (0:
        none), found for the pixels not asked for before."""
        got = self._last.take(pixels)
        missing = got < 0
        if missing.any():
            new = np.unique(pixels[missing])
            self._last[new] = self._find(new)
            got = self._last.take(pixels)
        return got

    @property
    def last(self) -> NDArray[np.uint16]:
        """(H, W) uint16: per pixel, the largest raw value in reach (0: none)."""
        if self._whole is None:
            self.last_at(np.arange(self._norms.size))
            self._whole = self._last.astype(np.uint16).reshape(self._shape)
            self._whole.setflags(write=False)
        return self._whole


def _raw_thresholds(
    z: RawDepth,
    norms: FloatArray,
    reach: float,
    min_range: float,
    max_range: float,
    cache: dict[Any, _RawReach | None] | None,
) -> _RawReach | None:
    """The :class:`_RawReach` of ``z``'s table for pixels of ray norms ``norms`` (H, W)
    (kept in ``cache``), ``None`` when the test must be done in metres."""
    if cache is None:
        return None
    key = (z.table, reach, min_range, max_range)
    if key not in cache:
        if len(cache) >= 8:  # a scanner moved on to other tables or reaches
            cache.clear()
        cache[key] = _RawReach.of(z.table, norms, reach, min_range, max_range)
    return cache[key]


def _in_reach(
    z: NDArray[Any] | RawDepth,
    camera: PinholeCamera,
    reach: float,
    min_range: float,
    max_range: float,
    cache: dict[Any, _RawReach | None] | None,
    region: tuple[int, int, int, int] | None = None,
) -> tuple[BoolArray, NDArray[np.intp], FloatArray]:
    """The pixels whose measured point lies within ``reach`` m of the apex (z-depth within
    the limits): (H, W) bool, their flat indices and their ranges (m). 16-bit integers are
    compared with per-pixel raw thresholds (:class:`_RawReach`, kept in ``cache``) and
    converted at those pixels only; the result is the same as in metres. ``region`` (v0,
    v1, u0, u1): only pixels inside are looked at (a scan-only frame's window; the image
    holds ``NaN``, which is never in reach, outside it)."""
    norms = camera.pixel_ray_norms
    if isinstance(z, RawDepth):
        thresholds = _raw_thresholds(z, norms, reach, min_range, max_range, cache)
        if thresholds is None:
            z = z.metres()
        else:
            raw = z.values
            near = (raw >= thresholds.first) & (raw <= thresholds.last)
            idx = np.flatnonzero(near)
            values = raw.take(idx)
            other = ~thresholds.measured[values]  # unknown values between first and last
            if np.any(other):
                near.flat[idx[other]] = False
                idx, values = idx[~other], values[~other]
            return near, idx, z.table.metres.take(values) * norms.take(idx)
    h, w = z.shape
    v0, v1, u0, u1 = (0, h, 0, w) if region is None else region
    z_in = z[v0:v1, u0:u1]
    r_in = z_in * norms[v0:v1, u0:u1]  # range of each pixel (inf, nan propagate)
    near_in = r_in <= reach
    near_in &= (z_in >= min_range) if min_range > 0.0 else (z_in > 0.0)
    if np.isfinite(max_range):
        near_in &= z_in <= max_range
    local = np.flatnonzero(near_in)
    if region is None:
        return near_in, local, r_in.ravel()[local]
    near = np.zeros((h, w), dtype=bool)
    near[v0:v1, u0:u1] = near_in
    rows, cols = np.divmod(local, max(u1 - u0, 1))
    return near, (rows + v0) * w + (cols + u0), r_in.ravel()[local]


def _pixels_blocked(
    z: NDArray[Any] | RawDepth,
    camera: PinholeCamera,
    cones: VisionCones,
    which: BoolArray,
    already: BoolArray,
    frame: ConeFrame,
    rho: float,
    min_range: float,
    max_range: float,
    cache: dict[Any, _RawReach | None] | None = None,
    region: tuple[int, int, int, int] | None = None,
    levels: TileLevels | None = None,
) -> BoolArray:
    """The rho-neighbourhood test of cones ``which`` (N,) bool over every valid pixel of a
    z-depth image : (which.sum(), M) bool; ``already`` (which.sum(), M) are the boundaries
    known to be blocked (their pixels need not be looked at); ``region`` (v0, v1, u0, u1):
    only pixels there can block (a scan-only frame's window).

    Exact for every pixel. When many pixels are in reach, the work is cut without changing
    the answer: first the exact test on every 4th row and column (most blocking is found
    there), then only the pixels of the tiles (:func:`.tiles.pixel_tiles`) that may still
    block a boundary left open (:func:`.tiles.open_tiles`). The pixels in reach of 16-bit
    integers are found on the integers (:func:`_in_reach`).
    """
    half_angles, lengths = cones.half_angles[which], cones.lengths[which]
    m = cones.boundaries
    reach = lengths.max() + rho
    if levels is not None and region is None and isinstance(z, RawDepth):
        thresholds = _raw_thresholds(z, levels.norms, reach, min_range, max_range, cache)
        if thresholds is not None:
            return _raw_tiles_blocked(
                z, camera, cones, which, already, frame, rho, thresholds, levels
            )
    near, idx, r_idx = _in_reach(z, camera, reach, min_range, max_range, cache, region)
    if idx.size == 0:
        return np.zeros((len(lengths), m), dtype=bool)
    if r_idx.min() <= rho:
        return np.ones((len(lengths), m), dtype=bool)
    units = camera.pixel_directions.reshape(-1, 3)

    def exact(pixels: NDArray[np.intp], ranges: FloatArray) -> BoolArray:
        return points_blocked(ranges, units[pixels] @ frame.matrix, half_angles, lengths, m, rho)

    if idx.size <= _DIRECT_PIXELS:
        return exact(idx, r_idx)
    r_flat = np.full(near.size, np.inf)  # the ranges in reach, inf elsewhere
    r_flat[idx] = r_idx
    w = near.shape[1]
    coarse = np.flatnonzero(near[::_STRIDE, ::_STRIDE])
    width = len(range(0, w, _STRIDE))
    grid = (coarse // width) * (_STRIDE * w) + (coarse % width) * _STRIDE
    blocked = already | exact(grid, r_flat[grid])
    if np.all(blocked):
        return blocked
    tiles = pixel_tiles(camera)
    r_min = _tile_minima(r_flat.reshape(near.shape), tiles, region)
    chosen = open_tiles(r_min, tiles, frame, half_angles, lengths, ~blocked, rho)
    pixels = tiles.pixels[chosen].ravel()
    pixels = pixels[pixels >= 0]
    pixels = pixels[near.ravel()[pixels]]
    if pixels.size:
        blocked |= exact(pixels, r_flat[pixels])
    return blocked


def _tile_minima(
    ranges: FloatArray, tiles: PixelTiles, region: tuple[int, int, int, int] | None
) -> FloatArray:
    """The smallest of ``ranges`` (H, W) in each tile of ``tiles`` : (tiles,) float, row-major;
    with ``region`` (v0, v1, u0, u1), outside which every range is ``inf``, only the tiles
    that meet it are reduced (the others' minimum is ``inf``)."""
    rows, cols = tiles.row_starts, tiles.col_starts
    if region is None:
        return np.minimum.reduceat(np.minimum.reduceat(ranges, rows, axis=0), cols, axis=1).ravel()
    v0, v1, u0, u1 = region
    size = tiles.size
    a, b, c, d = v0 // size, -(-v1 // size), u0 // size, -(-u1 // size)
    out = np.full((len(rows), len(cols)), np.inf)
    if a < b and c < d:
        inside = ranges[rows[a] : rows[b - 1] + size, cols[c] : cols[d - 1] + size]
        out[a:b, c:d] = np.minimum.reduceat(
            np.minimum.reduceat(inside, rows[a:b] - rows[a], axis=0), cols[c:d] - cols[c], axis=1
        )
    return out.ravel()


#: Sparse passes over the fine tiles left to visit, each followed by a second cull: the
#: middle pixel of each tile when more than 32 are left, then 3 more on a stride of 4 rows
#: and columns when more than 128 are (positions in a tile's row-major pixels,
#: ``TILE_SIZE`` 8). A pass costs about a cull (a fixed NumPy overhead of a fraction of a
#: millisecond) and pays when the cull after it drops more tiles than that buys: the
#: second, 3 pixels a tile, dropped a few of some 50 tiles on room-like frames.
_SPARSE_TILES = 32
_SPARSE_PASSES = ((32, np.array([4 * 8 + 4])), (128, np.array([0, 4, 4 * 8])))
#: With more fine tiles in reach than this, the coarse tiles are culled first (one cull
#: of the coarse tiles and one of the fine tiles of those left, rather than one cull of
#: every fine tile in reach: the fixed cost of a cull against its cost per tile).
_COARSE_FIRST = 1024


def _tile_keys(raw: NDArray[np.uint16], first: int, size: int) -> NDArray[np.uint16]:
    """(TH * TW,) uint16: the smallest key ``(raw - first) mod 65536`` of each ``size x
    size`` tile of ``raw`` (row-major tiles; edge tiles padded with 65535)."""
    h, w = raw.shape
    key = raw - np.uint16(first)  # values below first wrap above every other key
    th, tw = -(-h // size), -(-w // size)
    if h % size or w % size:
        padded = np.full((th * size, tw * size), UINT16_MAX, dtype=np.uint16)
        padded[:h, :w] = key
        key = padded
    # elementwise minima of whole rows, then of columns (faster than min(axis=...) here)
    rows = key.reshape(th, size, tw * size)
    low = np.minimum(rows[:, 0], rows[:, 1]) if size > 1 else rows[:, 0].copy()
    for i in range(2, size):
        np.minimum(low, rows[:, i], out=low)
    cols = low.reshape(th, tw, size)
    out = np.minimum(cols[:, :, 0], cols[:, :, 1]) if size > 1 else cols[:, :, 0].copy()
    for i in range(2, size):
        np.minimum(out, cols[:, :, i], out=out)
    return np.asarray(out.ravel())


def _raw_tiles_blocked(
    z: RawDepth,
    camera: PinholeCamera,
    cones: VisionCones,
    which: BoolArray,
    already: BoolArray,
    frame: ConeFrame,
    rho: float,
    thresholds: _RawReach,
    levels: TileLevels,
) -> BoolArray:
    """:func:`_pixels_blocked` of a 16-bit frame from its tiles: (which.sum(), M) bool,
    the same answer (``already`` or'ed in).

    Only one pass reads the whole image: the smallest raw key of each fine tile
    (:func:`_tile_keys`), which with :attr:`_RawReach.lower` and the tile's smallest ray
    norm bounds the range of the tile's pixels in reach from below. Then, without
    looking at pixels, the tiles that may block a boundary left open are found
    (:func:`.tiles.open_tiles`; with many, the coarse tiles first, then their fine
    tiles); the pixels of those are read (in reach as :func:`_in_reach` finds them, the
    same ranges) and tested exactly (with many tiles, sparse passes first, each followed
    by another cull), on the cones that still have an open boundary. A tile whose bound
    is ``<= rho`` is read first: a pixel in reach that near blocks every boundary, as in
    :func:`_pixels_blocked`; else its bound becomes its pixels' true smallest range.
    """
    half_angles, lengths = cones.half_angles[which], cones.lengths[which]
    m = cones.boundaries
    fine = levels.fine
    raw, metres, norms = z.values, z.table.metres, levels.norms
    first, measured = thresholds.first, thresholds.measured
    matrix = frame.matrix

    def ranges(pixels: NDArray[np.intp]) -> FloatArray:
        """The ranges (m) of flat ``pixels`` (any shape, -1 padding), ``inf`` where not
        in reach."""
        inside = pixels >= 0
        at = np.where(inside, pixels, 0)
        values = raw.take(at)
        ok = inside & (values >= first) & (values <= thresholds.last_at(at)) & measured[values]
        return np.where(ok, metres.take(values) * norms.take(at), np.inf)

    def test(pixels: NDArray[np.intp]) -> None:
        """Or the exact test of ``pixels`` (flat, -1 padding) into ``blocked``, on the
        cones with an open boundary (the others' rows are all true already)."""
        r = ranges(pixels)
        keep = np.isfinite(r)
        if not keep.any():
            return
        live = ~blocked.all(axis=1)
        units = levels.directions[pixels[keep]] @ matrix
        if live.all():
            blocked[...] |= points_blocked(r[keep], units, half_angles, lengths, m, rho)
        else:
            blocked[live] |= points_blocked(
                r[keep], units, half_angles[live], lengths[live], m, rho
            )

    r_lo = thresholds.lower[_tile_keys(raw, first, fine.size)] * levels.norm_min
    near = np.flatnonzero(r_lo <= rho)
    if near.size:
        r_near = ranges(fine.pixels[near])
        if r_near.size and r_near.min() <= rho:
            return np.ones((len(lengths), m), dtype=bool)
        r_lo[near] = r_near.min(axis=1)
    blocked = already.copy()
    tiles = np.flatnonzero(r_lo <= lengths.max() + rho)  # the tiles with pixels in reach
    if tiles.size <= _SPARSE_TILES:  # few: their pixels are read without culling
        if tiles.size:
            test(fine.pixels[tiles].ravel())
        return blocked

    def cull(tiles: NDArray[np.intp]) -> NDArray[np.intp]:
        return open_tiles(r_lo, fine, frame, half_angles, lengths, ~blocked, rho, among=tiles)

    if tiles.size > _COARSE_FIRST:
        children = levels.children
        r_coarse = np.where(children >= 0, r_lo[np.maximum(children, 0)], np.inf).min(axis=1)
        picked = open_tiles(r_coarse, levels.coarse, frame, half_angles, lengths, ~blocked, rho)
        tiles = children[picked].ravel()
        tiles = np.sort(tiles[tiles >= 0])
        tiles = tiles[r_lo[tiles] <= lengths.max() + rho]
    tiles = cull(tiles)
    for above, offsets in _SPARSE_PASSES:
        if tiles.size <= above:
            break
        test(fine.pixels[tiles][:, offsets].ravel())
        if blocked.all():
            return blocked
        tiles = cull(tiles)
    if tiles.size:
        test(fine.pixels[tiles].ravel())
    return blocked


# --------------------------------------------------------------------------- the scan
def _holes_as_near(
    z: NDArray[Any], hide: float, min_range: float, region: tuple[int, int, int, int] | None
) -> NDArray[Any]:
    """``z`` with every hole (invalid pixels, ``NaN``, ``<= 0`` or below ``min_range``,
    that survive a :data:`NEAR_HOLE_PX`-wide opening) at z-depth ``hide`` m
    (``unknown='near'``); refused on a scan-only frame (``region``), whose unrendered
    pixels are ``NaN`` too."""
    if region is not None:
        raise InputError(
            "unknown='near' reads holes as near surfaces: it needs whole frames, not "
            "scan-only ones (render: full)",
            field="unknown",
        )
    invalid = ~(z > 0.0) | (z < min_range)  # NaN compares False: invalid
    if not np.any(invalid):
        return z
    holes = _hole_mask(invalid)
    if not np.any(holes):
        return z
    return np.where(holes, np.asarray(hide, dtype=z.dtype), z)


def _scan(
    z: NDArray[Any] | RawDepth,
    camera: PinholeCamera,
    cones: VisionCones,
    frame: ConeFrame,
    rho: float,
    unknown: str,
    sampling: str,
    min_range: float,
    max_range: float,
    ignore: BoolArray | None = None,
    pixels: _BoundaryPixels | None = None,
    reach: dict[Any, _RawReach | None] | None = None,
    region: tuple[int, int, int, int] | None = None,
    near_range: float = 0.0,
    levels: TileLevels | None = None,
    with_clear_length: bool = False,
) -> ConeScan:
    """:func:`scan_depth` on checked inputs, in a given camera-frame cone frame (``pixels``,
    when given, are this frame's). 16-bit integers are converted where they are read: the
    boundaries' pixels, and at ``rho > 0`` the pixels in reach, found on the integers with
    the thresholds kept in ``reach`` (without it, with ``ignore`` or with ``unknown='near'``,
    the whole image). ``region``: only pixels there can block (a scan-only frame's window,
    see :func:`_pixels_blocked`). ``with_clear_length``: the scan carries its
    :data:`~vcnav_perception.vision.scan.ClearLength` (at ``rho > 0``; it keeps the image)."""
    near = unknown == "near" and 0.0 < rho < max(near_range, min_range)
    if isinstance(z, RawDepth) and (ignore is not None or near or (rho > 0.0 and reach is None)):
        z = z.metres()
    if pixels is None:
        pixels = _BoundaryPixels.of(camera, cones, frame, sampling)
    n, m = cones.shape
    dz = pixels.dz
    with np.errstate(invalid="ignore", divide="ignore"):
        range_m = (pixels.sample(z, min_range, max_range) / dz).reshape(n, m)
    known = ~np.isnan(range_m)
    test_range = range_m
    if ignore is not None and np.any(ignore) and not isinstance(z, RawDepth):
        # ignored pixels block nothing (a prediction accounts for them) but stay measured
        z = np.where(ignore, np.float32(np.inf), z)
        with np.errstate(invalid="ignore", divide="ignore"):
            test_range = (pixels.sample(z, min_range, max_range) / dz).reshape(n, m)
    lengths = cones.lengths[:, None]
    if rho == 0.0:
        blocked = known & (test_range <= lengths)
    else:
        blocked = known & (test_range <= lengths + rho)
        open_cones = ~np.all(blocked, axis=1)  # only these can still change
        reach_min = min_range
        if near and open_cones.any() and not isinstance(z, RawDepth):
            z = _holes_as_near(z, rho, min_range, region)
            reach_min = min(min_range, rho)  # the holes, at rho, are measured points now
        if open_cones.any():
            blocked[open_cones] |= _pixels_blocked(
                z, camera, cones, open_cones, blocked[open_cones], frame, rho, reach_min,
                max_range, reach, region, levels,
            )  # fmt: skip
        known |= blocked
    clear_length = None
    if with_clear_length and rho > 0.0:
        clear_length = _clear_length_of(z, camera, rho, near, min_range, max_range, region)
    return ConeScan.from_measurements(blocked, range_m, known, frame, unknown, clear_length)


def _points_clear_length(
    ranges: FloatArray,
    camera: PinholeCamera,
    directions: FloatArray,
    lengths: FloatArray,
    rho: float,
) -> FloatArray:
    """The first arc length ``s`` in ``[0, lengths]`` at which a measured point (pixel ``i``'s
    unit ray times ``ranges[i]``, m; ``ranges`` (H * W,) with ``inf`` where no point is)
    comes within ``rho`` of the segment ``0 .. s d`` of each unit ``directions`` (K, 3) :
    (K,) m, ``inf`` when none does up to ``lengths`` (K,).

    A point first touches the growing segment at its end: at ``s = t - sqrt(rho^2 - h^2)``
    (``t = r cos gamma`` along ``d``, ``h = r sin gamma`` beside it; never when
    ``h > rho``), the swept sphere of radius ``rho`` along the ray
    (:func:`~vcnav_perception.world.geometry.swept_sphere_contact`). ``h <= rho`` needs
    ``gamma <= asin(rho / r)`` (and ``gamma < 90`` degrees: behind the apex a point is ``r >
    rho`` from the segment), so only the pixel tiles (:func:`.tiles.pixel_tiles`) whose
    bounding cone comes within ``asin(rho / r_tile)`` of ``d`` (``r_tile`` their nearest
    point) are read: an exact cull. A point within ``rho`` of the apex gives 0 everywhere."""
    k = len(directions)
    out = np.full(k, np.inf)
    finite = np.isfinite(ranges)
    if k == 0 or not np.any(finite):
        return out
    if float(ranges[finite].min()) <= rho:
        return np.zeros(k)
    tiles = pixel_tiles(camera)
    n = ranges.size
    pixels = np.where(tiles.pixels < 0, n, tiles.pixels)  # padding reads the inf appended
    r_pad = np.append(ranges, np.inf)
    units = np.vstack([camera.pixel_directions.reshape(-1, 3), np.zeros((1, 3))])
    tile_r = r_pad[pixels].min(axis=1)
    occupied = np.flatnonzero(np.isfinite(tile_r))
    pixels = pixels[occupied]
    alpha = np.arcsin(np.minimum(1.0, rho / tile_r[occupied]))
    reach = np.cos(np.minimum(tiles.radii[occupied] + alpha, np.pi))
    near = tiles.centers[occupied] @ directions.T >= reach[:, None]  # (tiles, K)
    for j in range(k):
        p = pixels[near[:, j]].ravel()
        p = p[np.isfinite(r_pad[p])]
        if p.size == 0:
            continue
        r = r_pad[p]
        cos = units[p] @ directions[j]
        t = r * cos
        beside2 = np.maximum(r * r - t * t, 0.0)
        touching = (beside2 <= rho * rho) & (cos > 0.0)
        if np.any(touching):
            s_j = t[touching] - np.sqrt(rho * rho - beside2[touching])
            out[j] = max(float(s_j.min()), 0.0)
    return np.where(out <= lengths, out, np.inf)


def _clear_length_of(
    z: NDArray[Any] | RawDepth,
    camera: PinholeCamera,
    rho: float,
    near: bool,
    min_range: float,
    max_range: float,
    region: tuple[int, int, int, int] | None,
) -> ClearLength:
    """The scan's :data:`~vcnav_perception.vision.scan.ClearLength` (directions in the camera
    frame): the neighbourhood test's measured points (``z`` as the test reads it: ignored
    pixels at ``+inf``; with ``near`` the holes at z-depth ``rho``), found when asked, for
    the reach ``max(lengths) + rho``."""

    def clear_length(directions: FloatArray, lengths: FloatArray) -> FloatArray:
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        span = np.broadcast_to(np.asarray(lengths, dtype=np.float64), (len(d),))
        if len(d) == 0:
            return np.empty(0)
        image = z.metres() if isinstance(z, RawDepth) else z
        lo = min_range
        if near:
            image = _holes_as_near(np.asarray(image), rho, min_range, region)
            lo = min(min_range, rho)
        reach = float(span.max()) + rho
        _, idx, r_idx = _in_reach(image, camera, reach, lo, max_range, None, region)
        ranges = np.full(camera.shape[0] * camera.shape[1], np.inf)
        ranges[idx] = r_idx
        return _points_clear_length(ranges, camera, d, span, rho)

    return clear_length


class DepthScanner:
    """:func:`scan_depth` for the frames of one camera (a recorded sequence): what only
    the camera, the cones and the heading decide is kept: the cone frame and the pixels
    each boundary is read at (found again when the heading changes) and, for 16-bit frames
    at ``clearance > 0``, the raw values that put each pixel in reach (per depth table).

    Parameters
    ----------
    camera : PinholeCamera
        The intrinsics the images are taken with.
    cones : VisionCones
    up_cam : (3,) float
        "Up" in the camera frame for the cone frame (``e1 = a x up``); default image up.
    sampling : {'bilinear', 'nearest'}
        How a boundary's own sample is read.

    Raises
    ------
    InputError
        Naming the argument: not a camera, a zero ``up_cam``, a bad ``sampling``.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        cones: VisionCones,
        *,
        up_cam: ArrayLike = (0.0, -1.0, 0.0),
        sampling: str = "bilinear",
    ):
        if not isinstance(camera, PinholeCamera):
            raise InputError(
                f"must be a PinholeCamera, got {type(camera).__name__}", field="camera"
            )
        if sampling not in DEPTH_SAMPLING:
            raise InputError(one_of(DEPTH_SAMPLING, sampling), field="sampling")
        self.camera, self.cones, self.sampling = camera, cones, sampling
        self.up_cam = unit_vector(up_cam, "up_cam")
        self._heading: tuple[bytes, ConeFrame, _BoundaryPixels] | None = None
        self._reach: dict[Any, _RawReach | None] = {}

    def _boundaries(self, heading_cam: ArrayLike) -> tuple[ConeFrame, _BoundaryPixels]:
        """The cone frame ``cone_frame(heading_cam, up_cam)`` and its boundaries' pixels."""
        heading = unit_vector(heading_cam, "heading_cam")
        if heading[2] <= tol.zero:
            raise InputError(
                f"must point in front of the camera (z > 0), got "
                f"{np.asarray(heading_cam).tolist()}",
                field="heading_cam",
            )
        key = heading.tobytes()
        if self._heading is None or self._heading[0] != key:
            frame = cone_frame(heading, self.up_cam)
            pixels = _BoundaryPixels.of(self.camera, self.cones, frame, self.sampling)
            self._heading = (key, frame, pixels)
        return self._heading[1], self._heading[2]

    def scan(
        self,
        depth: ArrayLike | RawDepth,
        heading_cam: ArrayLike = (0.0, 0.0, 1.0),
        clearance: float = UAV_RADIUS,
        *,
        unknown: str = "blocked",
        min_range: float = 0.0,
        max_range: float = np.inf,
        depth_scale: float | None = None,
        ignore: ArrayLike | None = None,
        near_range: float = 0.0,
        clear_length: bool = False,
    ) -> ConeScan:
        """The scan of one image (the parameters are :func:`scan_depth`'s)."""
        camera = self.camera
        z: NDArray[Any] | RawDepth
        if isinstance(depth, RawDepth):
            if depth.shape != camera.shape or depth_scale is not None:
                raise InputError(
                    f"a RawDepth must match the camera's (H, W) = {camera.shape} (got "
                    f"{depth.shape}) and carries its own scale (depth_scale must be None)",
                    field="depth",
                )
            z = depth
        else:
            z = _check_depth(depth, camera, depth_scale)
        frame, pixels = self._boundaries(heading_cam)
        rho = check_scan_options(clearance, unknown)
        lo, hi = check_limits(min_range, max_range)
        mask = None
        if ignore is not None:
            mask = np.asarray(ignore)
            if mask.shape != camera.shape or mask.dtype != np.bool_:
                raise InputError(
                    f"must be a bool (H, W) = {camera.shape} mask, got {mask.dtype} {mask.shape}",
                    field="ignore",
                )
        near = _check_near_range(near_range)
        # the tiles (built once per camera) serve the rho-neighbourhood of 16-bit frames only
        tiled = rho > 0.0 and isinstance(z, RawDepth)
        return _scan(
            z, camera, self.cones, frame, rho, unknown, self.sampling, lo, hi, mask, pixels,
            self._reach, near_range=near, levels=tile_levels(camera) if tiled else None,
            with_clear_length=clear_length,
        )  # fmt: skip


def scan_depth(
    depth: ArrayLike | RawDepth,
    camera: PinholeCamera,
    cones: VisionCones,
    heading_cam: ArrayLike = (0.0, 0.0, 1.0),
    clearance: float = UAV_RADIUS,
    *,
    up_cam: ArrayLike = (0.0, -1.0, 0.0),
    unknown: str = "blocked",
    sampling: str = "bilinear",
    min_range: float = 0.0,
    max_range: float = np.inf,
    depth_scale: float | None = None,
    ignore: ArrayLike | None = None,
    near_range: float = 0.0,
    clear_length: bool = False,
) -> ConeScan:
    """Scan the vision cones in a z-depth image (the module docstring has the method).

    Parameters
    ----------
    depth : (H, W) float32 or float64, or RawDepth
        Z-depth in metres, ``H, W = camera.shape``: ``+inf`` no hit, ``NaN`` or ``0``
        invalid; negative values are an error. An integer image (``uint16``) needs
        ``depth_scale``. A :class:`~vcnav_perception.camera.depth_io.RawDepth` (16-bit integers
        with their table of metres, as a sequence reader keeps them) gives the scan of its
        metres; at ``clearance = 0`` only the boundaries' pixels are converted.
    camera : PinholeCamera
        The intrinsics the image was taken with.
    cones : VisionCones
    heading_cam : (3,) float
        Cone axis ``a`` in the camera frame (must point in front: ``z > 0``).
    clearance : float
        ``rho`` >= 0, m: ``0`` is the paper's one-pixel-per-boundary test.
    up_cam : (3,) float
        "Up" in the camera frame for the cone frame (``e1 = a x up``); default image up.
    unknown : {'blocked', 'free', 'near'}
        How unknown boundaries are folded into ``free``; ``near``: as blocked, and, when
        the sensor's minimum range exceeds ``clearance``, holes are read as surfaces at
        ``clearance`` (module docstring, "Invalid pixels").
    sampling : {'bilinear', 'nearest'}
        How a boundary's own sample is read.
    min_range, max_range : float
        Z-depth limits, m: nearer samples are invalid, farther ones no hit.
    near_range : float
        The sensor's minimum range, m (``unknown='near'`` reads holes as near surfaces
        when it, or ``min_range``, exceeds ``clearance``).
    depth_scale : float, optional
        Raw units per metre, ``z = raw / depth_scale``; for an integer image ``0`` is invalid.
    ignore : (H, W) bool, optional
        Pixels whose surface points block no boundary (``prediction: tracked | oracle``
        leaves out the points a predicted obstacle extent covers; the prediction tests
        them instead). They are still measured: ``range`` reads them.
    clear_length : bool
        At ``clearance > 0``: the scan carries :attr:`ConeScan.clear_length
        <vcnav_perception.vision.scan.ConeScan>`, the free length the same test gives
        along any direction from the apex (module docstring, "Clear length"); it keeps a
        reference to the image.

    Returns
    -------
    ConeScan
        ``free``, ``known`` (N, M) bool, ``range`` (N, M) float (m along each boundary:
        ``inf`` no hit, ``nan`` where the boundary's own pixel is unknown), in the frame
        ``cone_frame(heading_cam, up_cam)`` (camera coordinates).

    Raises
    ------
    InputError
        A ``ValueError`` naming the argument: wrong image shape or dtype, negative depth,
        a zero or backward ``heading_cam``, a bad option.

    See Also
    --------
    DepthScanner : the same for many frames of one camera and heading.

    Examples
    --------
    >>> cam = PinholeCamera(64, 48, 40.0, 40.0, 31.5, 23.5)
    >>> cones = VisionCones(half_angles_deg=(10, 20), height=3.0, boundaries=12)
    >>> wall = np.full(cam.shape, 2.0, dtype=np.float32)  # a wall 2 m ahead
    >>> scan_depth(wall, cam, cones, clearance=0.0).free.any()
    np.False_
    >>> scan_depth(np.full(cam.shape, np.inf), cam, cones).free.all()
    np.True_
    """
    if isinstance(depth, RawDepth) and depth_scale is None and clearance != 0.0:
        depth = depth.metres()  # one frame: cheaper than finding the integers in reach
    scanner = DepthScanner(camera, cones, up_cam=up_cam, sampling=sampling)
    return scanner.scan(
        depth, heading_cam, clearance, unknown=unknown, min_range=min_range, max_range=max_range,
        depth_scale=depth_scale, ignore=ignore, near_range=near_range,
        clear_length=clear_length,
    )  # fmt: skip


# --------------------------------------------------------------------------- the backend
class DepthPerception:
    """Cone scan from a simulated depth camera on the UAV (:class:`DepthRenderer` +
    :func:`scan_depth`).

    Parameters
    ----------
    obstacles : ObstacleSet
    cones : VisionCones
    clearance : float
        ``rho`` >= 0, m.
    camera : PinholeCamera
    unknown : {'blocked', 'free', 'near'}
        ``near``: holes (large invalid regions) are surfaces at ``rho`` when the sensor's
        minimum range exceeds ``rho`` (module docstring, "Invalid pixels"); frames are
        then rendered whole.
    mount : {'forward', 'level'}
        How the camera follows the motion direction (:func:`camera_pose`).
    min_range, max_range : float
        Z-depth limits of the sensor, m.
    sampling : {'bilinear', 'nearest'}
    noise_std : float
        1-sigma Gaussian noise added to every finite z-depth, m (default none): the sensor
        model ``AxialNoise(a=noise_std, b=0)``, applied after ``sensor``; noisy depths
        below ``min_range`` (or <= 0) become invalid.
    sensor : SensorModel, optional
        What the real camera does to the clean image (:mod:`vcnav_perception.camera.sensors`:
        noise, quantisation, holes, resolution); the clean image is rendered without range
        limits, degraded, then limited to ``[min_range, max_range]``. A lower resolution
        scans the sensor's image with the sensor's camera.
    preprocess : DepthFilter, optional
        Applied to the degraded image before the scan (:mod:`vcnav_perception.camera.filters`).
    rng : numpy.random.Generator or int, optional
        Required when the sensor model draws random numbers (``noise_std > 0``, noise,
        dropout, flying pixels).
    render : {'full', 'scan'}
        ``full`` (default): every pixel. ``scan``: only the pixels the scan can read (the
        module docstring, "Scan-only rendering"; not with a sensor model, noise or
        preprocessing); the scan is the same. Settable (:attr:`render`).

    Attributes
    ----------
    timings : dict
        ``render`` and ``scan`` seconds of the last :meth:`scan`.
    frame : DepthFrame or None
        The last rendered (noisy) depth image, with the camera, ``T_world_cam`` and time; a
        scan-only one has a :attr:`~DepthFrame.window`.

    Notes
    -----
    A camera backend (:class:`~vcnav_perception.perception.base.CameraPerception`): a scan
    is :meth:`capture` then :meth:`scan_frame`, which a predictive perception
    (:mod:`~vcnav_perception.perception.predictive`) calls apart, to track the image before
    it is scanned.
    """

    name = "depth"

    def __init__(
        self,
        obstacles: ObstacleSet,
        cones: VisionCones,
        clearance: float,
        camera: PinholeCamera,
        unknown: str = "near",
        *,
        mount: str = CameraConfig.mount,
        min_range: float = CameraConfig.min_range,
        max_range: float = CameraConfig.max_range,
        sampling: str = CameraConfig.sampling,
        noise_std: float = CameraConfig.noise_std,
        sensor: SensorModel | None = None,
        preprocess: DepthFilter | None = None,
        rng: np.random.Generator | int | None = None,
        render: str = "full",
    ):
        self.clearance = _check_options(clearance, unknown, sampling)
        if mount not in CAMERA_MOUNTS:
            raise InputError(one_of(CAMERA_MOUNTS, mount), field="mount")
        self.min_range, self.max_range = check_limits(min_range, max_range)
        self.noise_std = float(noise_std)
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise InputError(f"must be a finite number >= 0 m, got {noise_std}", field="noise_std")
        self._sensor_model = sensor  # as given (self.sensor also holds the noise)
        models = [] if sensor is None else [sensor]
        if self.noise_std > 0.0:
            models.append(AxialNoise(self.noise_std, 0.0))
        self.sensor: SensorModel | None = None
        if models:
            self.sensor = models[0] if len(models) == 1 else SensorChain(tuple(models))
        self.preprocess = preprocess
        random = self.sensor is not None and self.sensor.is_random
        if random and rng is None:
            raise InputError("depth noise needs an explicit seed or Generator", field="rng")
        self._rng = np.random.default_rng(rng) if random else None
        #: The camera of the scanned image (the sensor's, when it changes the resolution).
        self.scan_camera = camera if self.sensor is None else self.sensor.camera_for(camera)
        self.obstacles = obstacles
        self.cones = cones
        self.camera = camera
        self.unknown = unknown
        self.mount = mount
        self.sampling = sampling
        self.renderer = DepthRenderer(obstacles, camera)
        self.timings: dict[str, float] = {}
        self.frame: DepthFrame | None = None
        self._render_mode = "full"
        #: The boundaries' pixels a scan-only :meth:`capture` rendered, for the scan of
        #: that frame at that heading (found once per step, not twice).
        self._captured: tuple[DepthFrame, tuple[float, ...], _BoundaryPixels] | None = None
        self.render = render

    @property
    def render(self) -> str:
        """What :meth:`capture` renders: ``full`` or ``scan`` (scan-only frames)."""
        return self._render_mode

    @render.setter
    def render(self, mode: str) -> None:
        if mode not in RENDER_MODES or mode == "auto":
            raise InputError(f"must be full or scan, got {mode!r}", field="render")
        if mode == "scan":
            check_scan_only(self._sensor_model, self.preprocess, self.noise_std)
            if self._reads_holes:
                raise InputError(
                    "scan-only frames leave pixels unrendered, which unknown: near would "
                    "read as near surfaces; use full or auto",
                    field="render",
                )
        self._render_mode = mode

    @property
    def scan_only_possible(self) -> bool:
        """True when :attr:`render` may be ``scan`` (no sensor model, noise or
        preprocessing, and no ``unknown='near'`` reading of holes)."""
        return self.sensor is None and self.preprocess is None and not self._reads_holes

    @property
    def _reads_holes(self) -> bool:
        """``unknown='near'`` reads holes as surfaces (a minimum range beyond ``rho``)."""
        near = 0.0 if self.sensor is None else self.sensor.min_range
        return self.unknown == "near" and 0.0 < self.clearance < max(near, self.min_range)

    @property
    def reach(self) -> float:
        """``l_max + rho``, m: no surface farther from the camera centre blocks a boundary."""
        return float(self.cones.lengths.max()) + self.clearance

    def _render(self, pose: FloatArray, t: float) -> NDArray[np.float32]:
        lo, hi = self.min_range, self.max_range
        if self.sensor is None and self.preprocess is None:
            return self.renderer.render(pose, t, min_range=lo, max_range=hi)
        # the clean image without limits: noise may bring far depths back into range
        depth = self.renderer.render(pose, t)
        if self.sensor is not None:
            depth, _ = self.sensor.apply(depth, self.camera, self._rng)
        if self.preprocess is not None:
            depth = self.preprocess.apply(depth)
        return apply_depth_limits(depth, lo, hi)

    def capture(self, state: VehicleState, t: float) -> DepthFrame:
        """The camera image at ``state`` and time ``t`` (also kept as :attr:`frame`): the
        whole image, or with :attr:`render` ``scan`` a scan-only one for ``state``'s cones."""
        t0 = time.perf_counter()
        pose = camera_pose(state.position, state.heading, self.mount)
        if self._render_mode == "full":
            self.frame = DepthFrame(self._render(pose, t), self.scan_camera, pose, t)
        else:
            frame_cam = cone_frame(state.heading).rotated(pose[:3, :3].T)
            pixels = _BoundaryPixels.of(self.camera, self.cones, frame_cam, self.sampling)
            samples = pixels.index.ravel()  # each boundary's own sample, rendered in full
            args = (pose, t, frame_cam.axis, float(self.cones.half_angles.max()))
            limits = {"min_range": self.min_range, "max_range": self.max_range}
            depth, window = self.renderer.render_window(
                *args, self.clearance, self.reach, samples, **limits
            )
            nearest = pixels.index[0]
            lost = np.isnan(_clean(depth.reshape(-1)[nearest], self.min_range, self.max_range))
            if np.any(lost):  # the squares the dropout reading looks at, also in full
                square = _dropout_square(nearest[lost], depth.shape).ravel()
                samples = np.concatenate([samples, square[square >= 0]])
                depth, window = self.renderer.render_window(
                    *args, self.clearance, self.reach, samples, **limits
                )
            self.frame = DepthFrame(depth, self.scan_camera, pose, t, window=window)
            self._captured = (self.frame, tuple(state.heading), pixels)
        self.timings = {"render": time.perf_counter() - t0}
        return self.frame

    def _pixels_of(self, frame: DepthFrame, state: VehicleState) -> _BoundaryPixels | None:
        """The boundaries' pixels :meth:`capture` found for ``frame`` at ``state``'s heading,
        else ``None`` (the scan finds them)."""
        if self._captured is None:
            return None
        captured, heading, pixels = self._captured
        same = captured is frame and heading == tuple(state.heading)
        return pixels if same and frame.camera is self.camera else None

    def scan_frame(
        self,
        frame: DepthFrame,
        state: VehicleState,
        *,
        ignore: BoolArray | None = None,
        clear_length: bool = False,
    ) -> ConeScan:
        """The world-frame cone scan of ``state`` read off ``frame`` (one :meth:`capture`d
        at ``state``); ``ignore`` (H, W) bool as in :func:`scan_depth`; ``clear_length``:
        the scan carries the clearance test's free length along any direction
        (:attr:`ConeScan.clear_length <vcnav_perception.vision.scan.ConeScan>`, for the
        predictive fallback; at ``clearance > 0``)."""
        t0 = time.perf_counter()
        if frame.depth is None or frame.T_world_cam is None:
            raise InputError("needs a depth image with a pose", field="frame")
        r_wc = frame.T_world_cam[:3, :3]
        frame_cam = cone_frame(state.heading).rotated(r_wc.T)
        window = frame.window
        if window is not None and not (
            np.allclose(window.axis, frame_cam.axis, rtol=0.0, atol=1e-12)
            and window.reach >= self.reach
        ):
            raise InputError(
                "is a scan-only frame rendered for other cones or another heading; scan it "
                "at the state it was captured at (or capture it with render='full')",
                field="frame",
            )
        scan = _scan(
            frame.depth,
            frame.camera,
            self.cones,
            frame_cam,
            self.clearance,
            self.unknown,
            self.sampling,
            self.min_range,
            self.max_range,
            ignore,
            pixels=self._pixels_of(frame, state),
            # a scan-only frame: no pixel outside the window's cone can block
            region=None if window is None else window.bounds or (0, 0, 0, 0),
            near_range=0.0 if self.sensor is None else self.sensor.min_range,
            with_clear_length=clear_length,
        )
        self.timings["scan"] = time.perf_counter() - t0
        return scan.in_parent(r_wc)

    def scan(self, state: VehicleState, t: float) -> ConeScan:
        """Render the camera image at ``state`` and time ``t`` and scan it; world-frame scan."""
        return self.scan_frame(self.capture(state, t), state)
