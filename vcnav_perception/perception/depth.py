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
        nearest pixel. On a plane ``1/z`` is affine in ``(u, v)`` (``n . X = e`` with
        ``X = z r_c`` gives ``1/z = n . r_c / e``), so this is exact on planar surfaces,
        where interpolating ``z`` is not.

    The sample's range along the boundary is ``range = z / d_z`` (the back-projected point
    ``z d / d_z``): ``inf`` for no hit, ``nan`` for unknown.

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

Unknown boundaries
    A boundary whose direction has ``d_z <= 0``, whose pixel is off the image or whose own
    sample is invalid is unknown, and the ``unknown`` policy folds it in (blocked by
    default). With ``rho > 0`` the neighbourhood test uses what was measured: a boundary
    that a measured point blocks is *known* blocked even when its own pixel is unknown;
    otherwise its verdict is its own pixel's. Obstacles outside the field of view, and
    surfaces hidden by invalid pixels, are not seen.

Cost
    Per frame, a few vectorised passes over the image (range ``z |r_c|`` from the camera's
    cached ray norms, the reach mask) and the arcs of the pixels in reach. Cones whose every
    boundary is already blocked by its own sample are skipped. With many pixels in reach (a
    near surface) the answer is found in stages that do not change it: the exact test on
    every 4th row and column first, then only on the 8 x 8 pixel tiles whose bounding cone
    of directions, widened by the largest blocking angle ``acos(kappa)`` of the tile's
    nearest pixel, still reaches a boundary left open.

Scan-only rendering (``render='scan'``, scenario key ``camera.render``)
    The scan reads two things off an image: each boundary's own sample (its nearest pixel,
    or the 4 bilinear corners) and the surface points that can come within ``rho`` of a
    segment. With ``render='scan'``, :meth:`DepthPerception.capture` renders just those
    (:meth:`~vcnav_perception.rendering.DepthRenderer.render_window`; the window's
    derivation is in :mod:`vcnav_perception.rendering`, "Scan-only frames"): the samples
    in full, the pixels within the per-frame window ``W = theta_max + asin(min(1, rho /
    g))`` (``g``: a lower bound on the range of the nearest obstacle in view) out to
    ``reach = l_max + rho`` (farther: ``+inf``), every other pixel ``NaN``. The scan is the
    same as on the full frame, ranges included (the tests compare them bit for bit): a
    pixel outside the window, or farther than ``reach``, blocks nothing, and ``NaN`` and
    ``+inf`` block nothing either; the scan looks only inside the window's rectangle. The
    frame says what it holds (:attr:`DepthFrame.window
    <vcnav_perception.frames.DepthFrame>`); :meth:`DepthPerception.scan_frame` scans a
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
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..camera import (
    CAMERA_MOUNTS,
    DEPTH_SAMPLING,
    RENDER_MODES,
    CameraConfig,
    PinholeCamera,
    camera_pose,
    check_scan_only,
)
from ..cones import ConeFrame, VisionCones, cone_frame
from ..constants import tol
from ..depth_io import depth_from_raw
from ..errors import InputError
from ..filters import DepthFilter
from ..frames import DepthFrame
from ..geometry import unit_vector
from ..kinematics import VehicleState
from ..obstacles import ObstacleSet
from ..rendering import DepthRenderer, apply_depth_limits, check_limits
from ..scan import ConeScan, check_scan_options
from ..sensors import AxialNoise, SensorChain, SensorModel
from .arcs import points_blocked
from .tiles import open_tiles, pixel_tiles

__all__ = ["DepthPerception", "scan_depth"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: With at most this many pixels in reach every one is tested directly; with more, a
#: coarse pass (every ``_STRIDE``-th row and column) and a tile cull come first.
_DIRECT_PIXELS = 16384
_STRIDE = 4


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


def _check_options(clearance: float, unknown: str, sampling: str) -> float:
    rho = check_scan_options(clearance, unknown)
    if sampling not in DEPTH_SAMPLING:
        raise InputError(f"must be one of {DEPTH_SAMPLING}, got {sampling!r}", field="sampling")
    return rho


# --------------------------------------------------------------------------- samples
def _clean(z: NDArray[Any], min_range: float, max_range: float) -> FloatArray:
    """Samples as float64: NaN where invalid, ``+inf`` where no hit within range."""
    z = z.astype(np.float64)
    z[~(z > 0.0) | (z < min_range)] = np.nan
    z[z > max_range] = np.inf
    return z


def _sample_indices(
    uv: FloatArray, shape: tuple[int, int]
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
    """The pixels a sample at sub-pixel positions ``uv`` (K, 2) reads (see the module doc):
    the nearest one (K,) and the 4 bilinear corners (4, K), flat indices ``v * W + u``
    (clipped into the image), and which samples have all 4 corners on the image (K,)."""
    h, w = shape
    u, v = uv[:, 0], uv[:, 1]
    iu = np.clip(np.floor(u + 0.5).astype(np.intp), 0, w - 1)
    iv = np.clip(np.floor(v + 0.5).astype(np.intp), 0, h - 1)
    u0, v0 = np.floor(u), np.floor(v)
    inside = (u0 >= 0) & (u0 + 1 <= w - 1) & (v0 >= 0) & (v0 + 1 <= h - 1)
    # indices clipped into the image; only the ``inside`` ones are used
    iu0 = np.clip(u0, 0, max(w - 2, 0)).astype(np.intp)
    iv0 = np.clip(v0, 0, max(h - 2, 0)).astype(np.intp)
    iu1, iv1 = np.minimum(iu0 + 1, w - 1), np.minimum(iv0 + 1, h - 1)
    corners = np.stack([iv0 * w + iu0, iv0 * w + iu1, iv1 * w + iu0, iv1 * w + iu1])
    return iv * w + iu, corners, inside


def _sample(
    z: NDArray[Any],
    uv: FloatArray,
    sampling: str,
    min_range: float,
    max_range: float,
) -> FloatArray:
    """Depth at sub-pixel positions ``uv`` (K, 2) on the image : (K,) float64 (see module doc)."""
    nearest, corners, inside = _sample_indices(uv, z.shape)
    flat = z.reshape(-1)
    out = _clean(flat[nearest], min_range, max_range)
    if sampling == "bilinear" and np.any(inside):
        fu, fv = uv[:, 0] - np.floor(uv[:, 0]), uv[:, 1] - np.floor(uv[:, 1])
        inv = 1.0 / _clean(flat[corners], min_range, max_range)  # nan stays nan, inf -> 0
        ok = inside & np.all(np.isfinite(inv) & (inv > 0.0), axis=0)
        top = inv[0] * (1.0 - fu) + inv[1] * fu
        bottom = inv[2] * (1.0 - fu) + inv[3] * fu
        with np.errstate(divide="ignore", invalid="ignore"):
            interp = 1.0 / (top * (1.0 - fv) + bottom * fv)
        out = np.where(ok, interp, out)
    return out


def _boundary_pixels(
    camera: PinholeCamera, cones: VisionCones, frame: ConeFrame, sampling: str
) -> NDArray[np.intp]:
    """Flat indices of every pixel :func:`_scan` reads a boundary's own sample from (the
    in-view boundaries' nearest pixels, and their bilinear corners) : (K,) int, repeats
    possible."""
    uv, dz = camera.project(cones.directions(frame).reshape(-1, 3))
    in_view = (dz > tol.zero) & camera.contains(uv)
    nearest, corners, inside = _sample_indices(uv[in_view], camera.shape)
    parts = [nearest]
    if sampling == "bilinear":
        parts.append(corners[:, inside].ravel())
    return np.concatenate(parts)


def _pixels_blocked(
    z: NDArray[Any],
    camera: PinholeCamera,
    cones: VisionCones,
    which: BoolArray,
    already: BoolArray,
    frame: ConeFrame,
    rho: float,
    min_range: float,
    max_range: float,
    region: tuple[int, int, int, int] | None = None,
) -> BoolArray:
    """The rho-neighbourhood test of cones ``which`` (N,) bool over every valid pixel of a
    z-depth image : (which.sum(), M) bool; ``already`` (which.sum(), M) are the boundaries
    known to be blocked (their pixels need not be looked at); ``region`` (v0, v1, u0, u1):
    only pixels there can block (a scan-only frame's window).

    Exact for every pixel. When many pixels are in reach, the work is cut without changing
    the answer: first the exact test on every 4th row and column (most blocking is found
    there), then only the pixels of the tiles (:func:`.tiles.pixel_tiles`) that may still
    block a boundary left open (:func:`.tiles.open_tiles`).
    """
    half_angles, lengths = cones.half_angles[which], cones.lengths[which]
    m = cones.boundaries
    h, w = z.shape
    v0, v1, u0, u1 = (0, h, 0, w) if region is None else region
    z_in = z[v0:v1, u0:u1]
    r_in = z_in * camera.pixel_ray_norms[v0:v1, u0:u1]  # range of each pixel (inf, nan too)
    near_in = r_in <= lengths.max() + rho
    near_in &= (z_in >= min_range) if min_range > 0.0 else (z_in > 0.0)
    if np.isfinite(max_range):
        near_in &= z_in <= max_range
    local = np.flatnonzero(near_in)
    if local.size == 0:
        return np.zeros((len(lengths), m), dtype=bool)
    r_near = r_in.ravel()[local]
    if r_near.min() <= rho:
        return np.ones((len(lengths), m), dtype=bool)
    units = camera.pixel_directions.reshape(-1, 3)
    rows, cols = np.divmod(local, u1 - u0)
    idx = (rows + v0) * w + (cols + u0)

    if idx.size <= _DIRECT_PIXELS:
        return points_blocked(r_near, units[idx] @ frame.matrix, half_angles, lengths, m, rho)
    near = np.zeros((h, w), dtype=bool)
    near[v0:v1, u0:u1] = near_in
    r = np.full((h, w), np.inf)
    r[v0:v1, u0:u1] = r_in
    r_flat = r.ravel()

    def exact(pixels: NDArray[np.intp]) -> BoolArray:
        return points_blocked(
            r_flat[pixels], units[pixels] @ frame.matrix, half_angles, lengths, m, rho
        )

    coarse = np.flatnonzero(near[::_STRIDE, ::_STRIDE])
    width = len(range(0, w, _STRIDE))
    blocked = already | exact((coarse // width) * (_STRIDE * w) + (coarse % width) * _STRIDE)
    if np.all(blocked):
        return blocked
    tiles = pixel_tiles(camera)
    r_near = np.where(near, r, np.inf)
    r_min = np.minimum.reduceat(
        np.minimum.reduceat(r_near, tiles.row_starts, axis=0), tiles.col_starts, axis=1
    ).ravel()
    chosen = open_tiles(r_min, tiles, frame, half_angles, lengths, ~blocked, rho)
    pixels = tiles.pixels[chosen].ravel()
    pixels = pixels[pixels >= 0]
    pixels = pixels[near.ravel()[pixels]]
    if pixels.size:
        blocked |= exact(pixels)
    return blocked


# --------------------------------------------------------------------------- the scan
def _scan(
    z: NDArray[Any],
    camera: PinholeCamera,
    cones: VisionCones,
    frame: ConeFrame,
    rho: float,
    unknown: str,
    sampling: str,
    min_range: float,
    max_range: float,
    ignore: BoolArray | None = None,
    region: tuple[int, int, int, int] | None = None,
) -> ConeScan:
    """:func:`scan_depth` on checked inputs, in a given camera-frame cone frame; ``region``:
    only pixels there can block (see :func:`_pixels_blocked`)."""
    n, m = cones.shape
    directions = cones.directions(frame).reshape(-1, 3)
    uv, dz = camera.project(directions)
    in_view = (dz > tol.zero) & camera.contains(uv)
    z_b = np.full(n * m, np.nan)
    z_b[in_view] = _sample(z, uv[in_view], sampling, min_range, max_range)
    with np.errstate(invalid="ignore", divide="ignore"):
        range_m = (z_b / dz).reshape(n, m)
    known = ~np.isnan(range_m)
    test_range = range_m
    if ignore is not None and np.any(ignore):
        # ignored pixels block nothing (a prediction accounts for them) but stay measured
        z = np.where(ignore, np.float32(np.inf), z)
        z_i = np.full(n * m, np.nan)
        z_i[in_view] = _sample(z, uv[in_view], sampling, min_range, max_range)
        with np.errstate(invalid="ignore", divide="ignore"):
            test_range = (z_i / dz).reshape(n, m)
    lengths = cones.lengths[:, None]
    if rho == 0.0:
        blocked = known & (test_range <= lengths)
    else:
        blocked = known & (test_range <= lengths + rho)
        open_cones = ~np.all(blocked, axis=1)  # only these can still change
        if np.any(open_cones):
            blocked[open_cones] |= _pixels_blocked(
                z,
                camera,
                cones,
                open_cones,
                blocked[open_cones],
                frame,
                rho,
                min_range,
                max_range,
                region,
            )
        known |= blocked
    return ConeScan.from_measurements(blocked, range_m, known, frame, unknown)


def scan_depth(
    depth: ArrayLike,
    camera: PinholeCamera,
    cones: VisionCones,
    heading_cam: ArrayLike = (0.0, 0.0, 1.0),
    clearance: float = 0.25,
    *,
    up_cam: ArrayLike = (0.0, -1.0, 0.0),
    unknown: str = "blocked",
    sampling: str = "bilinear",
    min_range: float = 0.0,
    max_range: float = np.inf,
    depth_scale: float | None = None,
    ignore: ArrayLike | None = None,
) -> ConeScan:
    """Scan the vision cones in a z-depth image (the module docstring has the method).

    Parameters
    ----------
    depth : (H, W) float32 or float64
        Z-depth in metres, ``H, W = camera.shape``: ``+inf`` no hit, ``NaN`` or ``0``
        invalid; negative values are an error. An integer image (``uint16``) needs
        ``depth_scale``.
    camera : PinholeCamera
        The intrinsics the image was taken with.
    cones : VisionCones
    heading_cam : (3,) float
        Cone axis ``a`` in the camera frame (must point in front: ``z > 0``).
    clearance : float
        ``rho`` >= 0, m: ``0`` is the paper's one-pixel-per-boundary test.
    up_cam : (3,) float
        "Up" in the camera frame for the cone frame (``e1 = a x up``); default image up.
    unknown : {'blocked', 'free'}
        How unknown boundaries are folded into ``free``.
    sampling : {'bilinear', 'nearest'}
        How a boundary's own sample is read.
    min_range, max_range : float
        Z-depth limits, m: nearer samples are invalid, farther ones no hit.
    depth_scale : float, optional
        Raw units per metre, ``z = raw / depth_scale``; for an integer image ``0`` is invalid.
    ignore : (H, W) bool, optional
        Pixels whose surface points block no boundary (``prediction: tracked | oracle``
        leaves out the points a predicted obstacle extent covers; the prediction tests
        them instead). They are still measured: ``range`` reads them.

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
    if not isinstance(camera, PinholeCamera):
        raise InputError(f"must be a PinholeCamera, got {type(camera).__name__}", field="camera")
    z = _check_depth(depth, camera, depth_scale)
    heading = unit_vector(heading_cam, "heading_cam")
    if heading[2] <= tol.zero:
        raise InputError(
            f"must point in front of the camera (z > 0), got {np.asarray(heading_cam).tolist()}",
            field="heading_cam",
        )
    up = unit_vector(up_cam, "up_cam")
    rho = _check_options(clearance, unknown, sampling)
    lo, hi = check_limits(min_range, max_range)
    mask = None
    if ignore is not None:
        mask = np.asarray(ignore)
        if mask.shape != camera.shape or mask.dtype != np.bool_:
            raise InputError(
                f"must be a bool (H, W) = {camera.shape} mask, got {mask.dtype} {mask.shape}",
                field="ignore",
            )
    frame = cone_frame(heading, up)
    return _scan(z, camera, cones, frame, rho, unknown, sampling, lo, hi, mask)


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
    unknown : {'blocked', 'free'}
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
        What the real camera does to the clean image (:mod:`vcnav_perception.sensors`:
        noise, quantisation, holes, resolution); the clean image is rendered without range
        limits, degraded, then limited to ``[min_range, max_range]``. A lower resolution
        scans the sensor's image with the sensor's camera.
    preprocess : DepthFilter, optional
        Applied to the degraded image before the scan (:mod:`vcnav_perception.filters`).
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
        unknown: str = "blocked",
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
            raise InputError(f"must be one of {CAMERA_MOUNTS}, got {mount!r}", field="mount")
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
        self._render_mode = mode

    @property
    def scan_only_possible(self) -> bool:
        """True when :attr:`render` may be ``scan`` (no sensor model, noise or preprocessing)."""
        return self.sensor is None and self.preprocess is None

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
            samples = _boundary_pixels(self.camera, self.cones, frame_cam, self.sampling)
            depth, window = self.renderer.render_window(
                pose,
                t,
                frame_cam.axis,
                float(self.cones.half_angles.max()),
                self.clearance,
                self.reach,
                samples,
                min_range=self.min_range,
                max_range=self.max_range,
            )
            self.frame = DepthFrame(depth, self.scan_camera, pose, t, window=window)
        self.timings = {"render": time.perf_counter() - t0}
        return self.frame

    def scan_frame(
        self, frame: DepthFrame, state: VehicleState, *, ignore: BoolArray | None = None
    ) -> ConeScan:
        """The world-frame cone scan of ``state`` read off ``frame`` (one :meth:`capture`d
        at ``state``); ``ignore`` (H, W) bool as in :func:`scan_depth`."""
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
            # a scan-only frame: no pixel outside the window's cone can block
            None if window is None else window.bounds or (0, 0, 0, 0),
        )
        self.timings["scan"] = time.perf_counter() - t0
        return scan.in_parent(r_wc)

    def scan(self, state: VehicleState, t: float) -> ConeScan:
        """Render the camera image at ``state`` and time ``t`` and scan it; world-frame scan."""
        return self.scan_frame(self.capture(state, t), state)
