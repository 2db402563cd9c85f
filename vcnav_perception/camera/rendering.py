"""Simulated depth camera: z-depth images of triangle meshes by ray casting (Open3D).

Pixel rays
    One ray per pixel centre, built from the camera's own intrinsics and pose. In the camera
    frame the ray through pixel ``(u, v)`` is (:attr:`PinholeCamera.pixel_rays`)

        r_c(u, v) = ((u - cx) / fx, (v - cy) / fy, 1)

    and in the world it starts at ``t_wc`` with direction ``d = R_wc r_c`` (``T_world_cam =
    [R_wc | t_wc]``). Open3D's ``t_hit`` is measured in units of ``|d|``, so the hit point is
    ``t_wc + t_hit R_wc r_c``, whose camera-frame coordinates are ``t_hit r_c``: **t_hit is the
    z-depth**, at every pixel, corners included. (Open3D's ``create_rays_pinhole`` is not used:
    it shoots through ``u + 0.5``; nor its fov/eye/up variant, which gives NaN rays when
    looking along ``up``.) A negative ``fy`` (ICL-NUIM) just flips the rows of ``r_c``.

Sensor limits
    ``min_range`` and ``max_range`` bound the z-depth, the value the image stores:

    * ``z > max_range``  ->  ``+inf``: no return within range, the same as a miss;
    * ``z < min_range``  ->  ``NaN``: invalid. A surface nearer than the sensor's minimum
      range gives no valid return *and hides what is behind it*, so reporting ``+inf``
      ("nothing there") would be false and unsafe; ``NaN`` is the float image's "invalid"
      (a real sensor's ``0``, which is also what
      :func:`~vcnav_perception.camera.depth_io.write_depth_png`
      writes for it).

Moving obstacles without rebuilding a BVH (:class:`DepthRenderer`)
    Every obstacle keeps one Open3D scene of its body-frame mesh. Per frame each obstacle is
    culled by its covering sphere (centre ``p`` in the camera frame, radius ``R``): skipped
    when ``p_z + R < 0`` (behind the camera) or ``p_z - R > max_range``; otherwise only the
    pixels of the sphere's screen-space bounding rectangle are cast, moved into the body frame
    with one 3x3 and one origin (``d_b = R_b^T R_wc r_c``, ``o_b = R_b^T (t_wc - t_b)``; a rigid
    motion leaves ``t_hit`` unchanged), and the image keeps the per-pixel minimum, which is
    the first hit of the union of the meshes.

    The bounding rectangle (:func:`sphere_pixel_bounds`) is exact for the sphere's outline.
    Image column ``u`` back-projects to the plane ``x = s z``, ``s = (u - cx) / fx``, which
    contains the camera's ``y`` axis. The sphere's extreme columns are the two such planes
    tangent to it, ``|p_x - s p_z| = R sqrt(1 + s^2)``, i.e. the roots of
    ``(p_z^2 - R^2) s^2 - 2 p_x p_z s + p_x^2 - R^2 = 0``:

        s_pm = (p_x p_z +- R sqrt(p_x^2 + p_z^2 - R^2)) / (p_z^2 - R^2)

    and the same with ``(p_y, fy, cy)`` for the rows. This needs ``p_z > R``: a sphere that
    reaches the plane ``z = 0`` (it straddles it, or contains or nearly contains the camera
    centre; common for an obstacle passing beside the UAV) has an unbounded outline; then
    every pixel ray is moved into the body frame and only those that meet the mesh's
    body-frame bounding box (slab test) are cast. The rectangle is widened by one pixel on
    each side and the box by ``1e-5`` of its size, which absorbs rounding (and Open3D's
    float32 vertices). Before any per-pixel work, an obstacle whose body box lies wholly
    outside one plane of the view frustum (:func:`frustum_planes`) is skipped.

Scan-only frames (:meth:`DepthRenderer.render_window`)
    A cone scan at clearance ``rho > 0`` reads a pixel only through its surface point ``p``
    (range ``r = |p|``, angle ``gamma`` from the cone axis ``a``): is ``p`` within ``rho`` of
    a boundary segment ``0 .. l d`` (``|d| = 1``, ``angle(d, a) <= theta_max``, ``l <=
    l_max``)? For ``r > rho``, with ``delta = angle(p, d)``, the distance to the segment is
    at least ``r sin(delta)`` when ``delta <= 90 deg`` and at least ``r`` otherwise, so
    blocking needs ``delta <= asin(rho / r)``, hence (triangle inequality between directions)

        gamma <= theta_max + asin(rho / r),     and     r <= l_max + rho = reach.

    ``r`` is not known before the pixel is rendered, but every surface point of obstacle
    ``j`` has ``r >= g_j``, the larger of its covering-sphere gap ``|c_j| - R_j`` and the
    distance from the camera centre to its body box (both less a float32 pad). With ``g``
    the least ``g_j`` over the obstacles that can show within reach (in the frustum,
    ``g_j <= reach``), ``asin`` decreasing in ``r`` gives: every pixel that can block lies
    within

        W = theta_max + asin(min(1, rho / g))

    of ``a``, the whole image when ``g <= rho`` (a point within ``rho`` of the apex blocks
    every boundary wherever it is seen). The window is per frame because it must be: a
    fixed ``W`` misses surfaces close beside the cone. Only the pixels within ``W`` are
    cast, only against the obstacles with ``g_j <= reach``, and a hit farther than
    ``reach`` reads ``+inf`` (the cut is monotone, so it commutes with the per-pixel
    minimum: what a pixel reads is its first hit if that is within reach, else ``+inf``).
    The boundaries' own pixels (their nearest pixel and bilinear corners: a scan reads
    their depth, hence their ``range``, at any distance) are rendered as in the full frame,
    against every obstacle out to the sensor's ``max_range``. At ``rho = 0`` they are all a
    scan reads. Every other pixel is ``NaN`` (not rendered, :class:`~.frames.ScanWindow`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from .._shared._open3d import open3d, raycasting_scene
from .._shared.errors import InputError
from ..world.obstacles import Obstacle, ObstacleSet, load_mesh
from .frames import ScanWindow
from .pinhole import PinholeCamera
from .poses import rigid_pose

__all__ = [
    "DepthRenderer",
    "MeshLike",
    "apply_depth_limits",
    "as_trimesh",
    "render_depth",
    "sphere_pixel_bounds",
    "window_angle",
]

FloatArray = NDArray[np.float64]
DepthImage = NDArray[np.float32]

#: A sphere with ``p_z <= R (1 + _STRADDLE)`` is treated as reaching the plane z = 0.
_STRADDLE = 1e-9
#: A scan-only window covering at least this share of an obstacle's pixel rectangle: all of
#: the rectangle is cast (an extra ray costs less than gathering and scattering the rest).
_CAST_ALL = 0.75


# --------------------------------------------------------------------------- checks
def check_pose(pose: ArrayLike, name: str = "T_world_cam") -> FloatArray:
    """A rigid 4x4 pose as float64 (a near-rigid one re-orthonormalised), or
    :class:`InputError` naming ``name``: the package's one pose check,
    :func:`vcnav_perception.camera.poses.rigid_pose`.

    The last few poses checked are remembered by their bytes (a step checks its camera's
    pose in the renderer, the tracker and the predictive scan): the same pose again gives
    a copy of the same result without the check's determinants."""
    t = np.asarray(pose, dtype=np.float64)
    key = t.tobytes() if t.shape == (4, 4) else None
    done = _CHECKED_POSES.get(key) if key is not None else None
    if done is not None:
        return done.copy()
    out = rigid_pose(t, field=name)[0]
    if key is not None:
        if len(_CHECKED_POSES) >= 8:  # a new camera pose every step: only the last few
            _CHECKED_POSES.clear()
        _CHECKED_POSES[key] = out.copy()
    return out


#: :func:`check_pose`'s memory: a pose's float64 bytes -> its checked pose.
_CHECKED_POSES: dict[bytes, FloatArray] = {}


def check_limits(min_range: float, max_range: float) -> tuple[float, float]:
    """``0 <= min_range < max_range`` (max may be ``inf``), or :class:`InputError`."""
    lo, hi = float(min_range), float(max_range)
    if not (np.isfinite(lo) and lo >= 0.0):
        raise InputError(f"must be a finite number >= 0 m, got {min_range}", field="min_range")
    if np.isnan(hi) or hi <= lo:
        raise InputError(f"must be > min_range ({lo} m), got {max_range}", field="max_range")
    return lo, hi


def apply_depth_limits(depth: DepthImage, min_range: float, max_range: float) -> DepthImage:
    """Apply the sensor limits to a z-depth image (or any array of z-depths) in place and
    return it.

    ``z > max_range`` becomes ``+inf`` (no return), ``z < min_range`` becomes ``NaN``
    (invalid; see the module docstring). Limits are trusted (see :func:`check_limits`).
    Per ray, before the minimum over obstacles, they give the same image as after it
    (``NaN`` propagates through ``np.minimum``: a nearer invalid surface hides the rest).
    """
    if np.isfinite(max_range):
        depth[depth > max_range] = np.inf
    if min_range > 0.0:
        depth[depth < min_range] = np.nan
    return depth


MeshLike = Any
"""What :func:`render_depth` accepts as one mesh: a ``trimesh.Trimesh``, a ``trimesh.Scene``
(a GLB/glTF: its geometry placed by its node transforms), an Open3D ``TriangleMesh`` (legacy
``open3d.geometry`` or tensor ``open3d.t.geometry``), or a path to a mesh file."""


def as_trimesh(mesh: MeshLike, field: str = "meshes") -> trimesh.Trimesh:
    """One :data:`MeshLike` as a ``trimesh.Trimesh`` (no processing), or :class:`InputError`."""
    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    if isinstance(mesh, trimesh.Scene):
        dumped = mesh.to_geometry() if hasattr(mesh, "to_geometry") else mesh.dump(concatenate=True)
        if not isinstance(dumped, trimesh.Trimesh):
            raise InputError("a trimesh.Scene without triangle geometry", field=field)
        return dumped
    if isinstance(mesh, (str, Path)):
        return load_mesh(mesh)
    kind = f"{type(mesh).__module__}.{type(mesh).__qualname__}"
    if kind.startswith("open3d.") and kind.endswith("TriangleMesh"):
        if hasattr(mesh, "vertex"):  # tensor API: open3d.t.geometry.TriangleMesh
            vertices = mesh.vertex.positions.numpy()
            faces = mesh.triangle.indices.numpy()
        else:  # legacy open3d.geometry.TriangleMesh
            vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
        return trimesh.Trimesh(vertices, faces, process=False)
    raise InputError(
        f"{type(mesh).__name__} is not a mesh (trimesh, Open3D TriangleMesh, or a file path)",
        field=field,
    )


def _as_meshes(meshes: MeshLike | Iterable[MeshLike]) -> list[trimesh.Trimesh]:
    single = isinstance(meshes, (trimesh.Trimesh, trimesh.Scene, str, Path))
    single |= type(meshes).__module__.startswith("open3d.")
    items = [meshes] if single else list(meshes)
    return [as_trimesh(m, f"meshes[{i}]") for i, m in enumerate(items)]


# --------------------------------------------------------------------------- rays
def _tensor(array: NDArray[Any]) -> Any:
    """A zero-copy Open3D tensor of a C-contiguous numpy array."""
    return open3d().core.Tensor.from_numpy(np.ascontiguousarray(array))


def _cast(scene: Any, origin: ArrayLike, directions: NDArray[np.float32]) -> DepthImage:
    """``t_hit`` of rays from one ``origin`` (3,) along ``directions`` (K, 3) : (K,) float32."""
    rays = np.empty((len(directions), 6), dtype=np.float32)
    rays[:, :3] = origin
    rays[:, 3:] = directions
    return _cast_rays(scene, rays)


def _cast_rays(scene: Any, rays: NDArray[np.float32]) -> DepthImage:
    """``t_hit`` of rays (K, 6) float32 (origins, directions) : (K,) float32."""
    hits: DepthImage = scene.cast_rays(_tensor(rays))["t_hit"].numpy()
    return hits


def render_depth(
    meshes: MeshLike | Iterable[MeshLike],
    camera: PinholeCamera,
    T_world_cam: ArrayLike,
    *,
    min_range: float = 0.0,
    max_range: float = np.inf,
) -> DepthImage:
    """Z-depth image of meshes placed in the world, seen by ``camera`` at ``T_world_cam``.

    One Open3D ``RaycastingScene`` is built from all meshes (use :class:`DepthRenderer` to
    render moving obstacles frame after frame without rebuilding it).

    Parameters
    ----------
    meshes : mesh or iterable of meshes
        World-frame meshes: ``trimesh.Trimesh``, ``trimesh.Scene`` (a GLB), Open3D
        ``TriangleMesh`` (legacy or tensor), or mesh file paths (an empty list renders an
        all-``inf`` image).
    camera : PinholeCamera
    T_world_cam : (4, 4) float
        Camera pose, ``X_w = R X_c + t``.
    min_range, max_range : float
        Z-depth limits of the sensor, m: nearer is ``NaN`` (invalid), farther ``+inf``.

    Returns
    -------
    depth : (H, W) float32
        Z-depth in metres along the optical axis, ``+inf`` where nothing was hit.

    Examples
    --------
    >>> import trimesh
    >>> cam = PinholeCamera(64, 48, 40.0, 40.0, 31.5, 23.5)
    >>> wall = trimesh.creation.box(extents=(100.0, 100.0, 1.0))
    >>> wall.apply_translation([0.0, 0.0, 3.5])  # front face at z = 3
    <trimesh.Trimesh(vertices.shape=(8, 3), faces.shape=(12, 3))>
    >>> depth = render_depth([wall], cam, np.eye(4))
    >>> bool(np.allclose(depth, 3.0))
    True
    """
    items = _as_meshes(meshes)
    pose = check_pose(T_world_cam)
    lo, hi = check_limits(min_range, max_range)
    if not isinstance(camera, PinholeCamera):
        raise InputError(f"must be a PinholeCamera, got {type(camera).__name__}", field="camera")
    scene = raycasting_scene(items)
    directions = (camera.pixel_rays.reshape(-1, 3) @ pose[:3, :3].T).astype(np.float32)
    depth = _cast(scene, pose[:3, 3], directions).reshape(camera.shape)
    return apply_depth_limits(depth, lo, hi)


# --------------------------------------------------------------------------- moving obstacles
def _axis_bounds(
    p_axis: float, p_z: float, radius: float, focal: float, centre: float
) -> tuple[float, float]:
    """Extreme image coordinates of a sphere along one image axis (see the module docstring)."""
    den = p_z * p_z - radius * radius
    root = radius * np.sqrt(max(p_axis * p_axis + den, 0.0))
    s_lo, s_hi = (p_axis * p_z - root) / den, (p_axis * p_z + root) / den
    a, b = focal * s_lo + centre, focal * s_hi + centre
    return (a, b) if a <= b else (b, a)


def sphere_pixel_bounds(
    center_cam: ArrayLike, radius: float, camera: PinholeCamera
) -> tuple[int, int, int, int] | None:
    """Pixel rectangle holding every pixel whose centre ray can hit a sphere.

    Parameters
    ----------
    center_cam : (3,) float
        Sphere centre in the camera frame, m.
    radius : float
        Sphere radius, m.
    camera : PinholeCamera

    Returns
    -------
    (v0, v1, u0, u1) or None
        Rows ``v0 <= v < v1`` and columns ``u0 <= u < u1`` (clipped to the image), the exact
        outline widened by one pixel; the whole image when the sphere reaches the plane
        ``z = 0``; ``None`` when no pixel ray can hit it (behind the camera, or off-image).
    """
    p = np.asarray(center_cam, dtype=np.float64)
    h, w = camera.shape
    if p[2] + radius < 0.0:  # touching z = 0 (the camera centre on its surface) counts
        return None
    if p[2] <= radius * (1.0 + _STRADDLE):
        return (0, h, 0, w)
    u_lo, u_hi = _axis_bounds(p[0], p[2], radius, camera.fx, camera.cx)
    v_lo, v_hi = _axis_bounds(p[1], p[2], radius, camera.fy, camera.cy)
    u0, u1 = max(int(np.ceil(u_lo)) - 1, 0), min(int(np.floor(u_hi)) + 2, w)
    v0, v1 = max(int(np.ceil(v_lo)) - 1, 0), min(int(np.floor(v_hi)) + 2, h)
    if u0 >= u1 or v0 >= v1:
        return None
    return (v0, v1, u0, u1)


class DepthRenderer:
    """Depth images of moving rigid obstacles, casting into each one's cached body-frame BVH.

    Parameters
    ----------
    obstacles : ObstacleSet
    camera : PinholeCamera

    Attributes
    ----------
    last_rays_cast : int
        Rays cast by the last :meth:`render` (over all obstacles).

    Examples
    --------
    >>> from vcnav_perception.world.obstacles import Obstacle, Static, body_mesh, make_primitive
    >>> ball = Obstacle(
    ...     "o", body_mesh(make_primitive("sphere"), 1.0), Static(np.array([0, 0, 4.0])), np.eye(3)
    ... )
    >>> renderer = DepthRenderer(ObstacleSet([ball]), PinholeCamera(64, 48, 40, 40, 31.5, 23.5))
    >>> depth = renderer.render(np.eye(4), 0.0)
    >>> round(float(depth[23, 31]), 2)  # the ball's front, ~3 m ahead
    3.0
    """

    def __init__(self, obstacles: ObstacleSet, camera: PinholeCamera):
        if not isinstance(camera, PinholeCamera):
            raise InputError(
                f"must be a PinholeCamera, got {type(camera).__name__}", field="camera"
            )
        self.obstacles = obstacles
        self.camera = camera
        # pixel rays (x_u, y_v, 1), float32: moved into a body frame per pixel by the same
        # elementwise operations whichever pixels are asked for (:meth:`_body_rays`)
        self._ray_x = camera.pixel_rays[0, :, 0].astype(np.float32)[:, None]  # (W, 1)
        self._ray_y = camera.pixel_rays[:, 0, 1].astype(np.float32)[:, None]  # (H, 1)
        #: cos of each pixel ray's angle to the optical axis (scan-only windows about it)
        self._cos_optical = np.ascontiguousarray(camera.pixel_directions[..., 2])
        # body-frame bounding boxes, padded against float32 rounding, and their corners
        self._boxes = []
        pads = []
        for obstacle in obstacles:
            lo, hi = np.asarray(obstacle.mesh.bounds, dtype=np.float64)
            pad = 1e-5 * float(np.max(hi - lo)) + 1e-6
            self._boxes.append((lo - pad, hi + pad))
            pads.append(pad)
        self._pads = np.array(pads)
        self._corners = [
            np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
            for lo, hi in self._boxes
        ]
        self._frustum = frustum_planes(camera)
        # the frustum's 4 edges: rays through the image's outer corners (camera frame)
        su = ((-0.5 - camera.cx) / camera.fx, (camera.width - 0.5 - camera.cx) / camera.fx)
        sv = ((-0.5 - camera.cy) / camera.fy, (camera.height - 0.5 - camera.cy) / camera.fy)
        self._frustum_edges = np.array([[x, y, 1.0] for x in su for y in sv])
        self.last_rays_cast = 0

    def _visits(
        self,
        pose: FloatArray,
        t: float,
        max_depth: float,
        beyond: tuple[float, FloatArray, float] | None = None,
    ) -> Iterator[_Visit]:
        """The obstacles that can show in the image at ``t`` (z-depth <= ``max_depth``),
        after the cheap culls (module docstring), with what casting into them needs.

        ``beyond = (reach, axis, angle)``: an obstacle whose covering sphere is farther than
        ``reach`` from the camera centre and wholly more than ``angle`` from the unit
        ``axis`` is not needed either (a scan-only frame's samples)."""
        r_wc, origin = pose[:3, :3], pose[:3, 3]
        if not len(self.obstacles):
            return
        # covering spheres beyond max_depth or wholly outside a frustum plane: all at once
        centers = (self.obstacles.sphere_centers(t) - origin) @ r_wc  # camera frame
        radii = self.obstacles.radii
        side = (centers @ self._frustum.T) / np.linalg.norm(self._frustum, axis=1)
        keep = (centers[:, 2] - radii <= max_depth) & np.all(side >= -radii[:, None], axis=1)
        if beyond is not None:
            reach, axis, angle = beyond
            dist = np.linalg.norm(centers, axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                off = np.arccos(np.clip(centers @ axis / dist, -1.0, 1.0))
                half = np.arcsin(np.minimum(1.0, radii / dist))
            keep &= ~((dist - radii - self._pads > reach) & (off - half > angle))
        for j in np.flatnonzero(keep):
            obstacle, box, corners = self.obstacles[j], self._boxes[j], self._corners[j]
            pad = float(self._pads[j])
            center = centers[j]
            bounds = sphere_pixel_bounds(center, obstacle.radius, self.camera)
            if bounds is None:
                continue
            # the body box in the camera frame: outside the view frustum -> nothing to cast
            box_cam = (corners @ obstacle.rotation.T + (obstacle.translation(t) - origin)) @ r_wc
            if np.any(np.all(box_cam @ self._frustum.T < 0.0, axis=0)):
                continue
            cam_to_body = obstacle.rotation.T @ r_wc
            o_body = obstacle.rotation.T @ (origin - obstacle.translation(t))
            in_front = bool(np.all(box_cam[:, 2] > 0.0))
            # the box's outline bounds the mesh too; a box reaching behind the camera is
            # first clipped to the frustum (else its outline is unbounded)
            box_bounds = (
                _points_pixel_bounds(box_cam, self.camera)
                if in_front
                else self._clipped_box_bounds(box_cam, cam_to_body, o_body, box)
            )
            tight = None if box_bounds is None else _intersect(bounds, box_bounds)
            if tight is None:
                continue
            lo, hi = box
            outside = np.maximum(np.maximum(lo - o_body, o_body - hi), 0.0)
            box_gap = float(np.linalg.norm(outside))
            sphere_gap = float(np.linalg.norm(center)) - obstacle.radius - pad
            yield _Visit(
                obstacle=obstacle,
                bounds=tight,
                cam_to_body=cam_to_body.astype(np.float32),
                origin=o_body,
                box=box,
                # a box reaching behind the camera: rays may miss it (unless it holds the
                # camera centre: then every ray meets it)
                slab=not in_front and box_gap > 0.0,
                gap=max(sphere_gap, box_gap),
            )

    def _clipped_box_bounds(
        self,
        box_cam: FloatArray,
        cam_to_body: FloatArray,
        o_body: FloatArray,
        box: tuple[FloatArray, FloatArray],
    ) -> tuple[int, int, int, int] | None:
        """Pixel rectangle of a body box that reaches behind the camera, clipped to the view
        frustum (a convex polytope): the outline of the vertices of box and frustum, which
        are the box corners inside the frustum, the box edges' crossings of the frustum's
        planes and the frustum edges' entries into and exits from the box (a perspective
        projection maps a convex polytope onto the hull of its vertices' images). The whole
        image when the box holds the camera centre; ``None`` when it misses the frustum."""
        lo, hi = box
        if np.all(o_body >= lo) and np.all(o_body <= hi):
            return (0, self.camera.height, 0, self.camera.width)
        planes = self._frustum
        side = box_cam @ planes.T  # (8, 4) signed distances (times |n|)
        a, b = box_cam[_BOX_EDGES[:, 0]], box_cam[_BOX_EDGES[:, 1]]  # (12, 3)
        da, db = side[_BOX_EDGES[:, 0]], side[_BOX_EDGES[:, 1]]  # (12, 4)
        cross = da * db < 0.0  # the edge crosses the plane
        s = np.where(cross, da, 0.0) / np.where(cross, da - db, 1.0)
        crossings = (a[:, None] + s[..., None] * (b - a)[:, None])[cross]
        rays = self._frustum_edges  # (4, 3) camera frame
        with np.errstate(divide="ignore", invalid="ignore"):
            d_body = rays @ cam_to_body.T
            t1, t2 = (lo - o_body) / d_body, (hi - o_body) / d_body
            t_in = np.max(np.minimum(t1, t2), axis=1)
            t_out = np.min(np.maximum(t1, t2), axis=1)
        meets = (t_out >= t_in) & (t_out >= 0.0)
        entries = rays[meets] * np.maximum(t_in[meets], 0.0)[:, None]
        exits = rays[meets] * t_out[meets][:, None]
        points = np.vstack([box_cam, crossings, entries, exits])
        points = points[np.all(np.isfinite(points), axis=1)]
        # keep what is in the frustum, generously: dropping a vertex would cut the outline
        scale = 1e-9 * (np.linalg.norm(points, axis=1) + 1.0)
        points = points[np.all(points @ planes.T >= -scale[:, None], axis=1)]
        if len(points) == 0:
            return None
        if points[:, 2].min() <= 1e-9:  # at the camera centre: any direction
            return (0, self.camera.height, 0, self.camera.width)
        return _points_pixel_bounds(points, self.camera)

    def _body_rays(
        self, visit: _Visit, rows: NDArray[np.intp] | slice, cols: NDArray[np.intp] | slice
    ) -> NDArray[np.float32]:
        """Pixel rays in an obstacle's body frame, ready to cast: the camera centre, then
        the direction ``x_u m_0 + m_2 + y_v m_1`` (``m_i``: the columns of
        ``cam_to_body``); for slices, the rectangle ``rows x cols`` (h, w, 6); for index
        arrays, the pixels ``(rows[k], cols[k])`` (K, 6). Elementwise float32 operations in
        a fixed order, so a pixel's ray is the same bits whichever way it is asked for (a
        matrix product is not: BLAS rounds a lone row differently)."""
        yc, xc = self._direction_terms(visit, rows, cols)
        out = np.empty((*np.broadcast_shapes(yc.shape, xc.shape)[:-1], 6), dtype=np.float32)
        out[..., :3] = visit.origin
        np.add(yc, xc, out=out[..., 3:])
        return out

    def _body_directions(
        self, visit: _Visit, rows: NDArray[np.intp] | slice, cols: NDArray[np.intp] | slice
    ) -> NDArray[np.float32]:
        """The directions of :meth:`_body_rays` alone, (h, w, 3) or (K, 3), the same bits."""
        yc, xc = self._direction_terms(visit, rows, cols)
        return np.add(yc, xc)

    def _direction_terms(
        self, visit: _Visit, rows: NDArray[np.intp] | slice, cols: NDArray[np.intp] | slice
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        m = visit.cam_to_body
        xc = self._ray_x[cols] * m[:, 0] + m[:, 2]
        yc = self._ray_y[rows] * m[:, 1]
        if isinstance(rows, slice):
            yc, xc = yc[:, None, :], xc[None, :, :]
        return yc, xc

    def _hits(self, visit: _Visit, rays: NDArray[np.float32]) -> DepthImage:
        """First hits of body-frame rays (K, 6) (:meth:`_body_rays`) on one obstacle : (K,)
        float32 z-depth, ``inf`` for a miss; with ``visit.slab`` only the rays that meet
        its box are cast."""
        if not visit.slab:
            self.last_rays_cast += len(rays)
            return _cast_rays(visit.obstacle.raycasting_scene, rays)
        return self._slab_hits(visit, rays[:, 3:])

    def _slab_hits(self, visit: _Visit, directions: NDArray[np.float32]) -> DepthImage:
        """:meth:`_hits` of the rays from ``visit.origin`` along body-frame ``directions``
        (K, 3) when ``visit.slab``: only the rays that meet its box are made and cast."""
        hits = np.full(len(directions), np.inf, dtype=np.float32)
        sel = np.flatnonzero(_rays_meet_box(visit.origin, directions, *visit.box))
        if sel.size:
            rays = np.empty((sel.size, 6), dtype=np.float32)
            rays[:, :3] = visit.origin
            rays[:, 3:] = directions[sel]
            hits[sel] = _cast_rays(visit.obstacle.raycasting_scene, rays)
            self.last_rays_cast += sel.size
        return hits

    def render(
        self,
        T_world_cam: ArrayLike,
        t: float,
        *,
        min_range: float = 0.0,
        max_range: float = np.inf,
    ) -> DepthImage:
        """Z-depth image of the obstacles at time ``t`` : (H, W) float32, m.

        Parameters
        ----------
        T_world_cam : (4, 4) float
            Camera pose, ``X_w = R X_c + t``.
        t : float
            Time, s (where the obstacles are).
        min_range, max_range : float
            Z-depth limits, m, as in :func:`render_depth`.

        Returns
        -------
        depth : (H, W) float32
            Equal (to float32 rounding) to :func:`render_depth` of the world meshes.
        """
        pose = check_pose(T_world_cam)
        lo, hi = check_limits(min_range, max_range)
        depth = np.full(self.camera.shape, np.inf, dtype=np.float32)
        self.last_rays_cast = 0
        for visit in self._visits(pose, t, hi):
            v0, v1, u0, u1 = visit.bounds
            window = depth[v0:v1, u0:u1]
            if visit.slab:  # most rays may miss the box: only those that meet it are made
                dirs = self._body_directions(visit, slice(v0, v1), slice(u0, u1))
                hits = self._slab_hits(visit, dirs.reshape(-1, 3))
            else:
                rays = self._body_rays(visit, slice(v0, v1), slice(u0, u1))
                hits = self._hits(visit, rays.reshape(-1, 6))
            np.minimum(window, hits.reshape(window.shape), out=window)
        return apply_depth_limits(depth, lo, hi)

    def render_window(
        self,
        T_world_cam: ArrayLike,
        t: float,
        axis_cam: ArrayLike,
        half_angle: float,
        clearance: float,
        reach: float,
        samples: ArrayLike,
        *,
        min_range: float = 0.0,
        max_range: float = np.inf,
    ) -> tuple[DepthImage, ScanWindow]:
        """A scan-only image: the pixels whose surface can come within ``clearance`` of a
        segment from the camera centre, within ``half_angle`` of ``axis_cam`` and at most
        ``reach - clearance`` long (the vision cones' boundaries), plus ``samples`` in full
        (module docstring, "Scan-only frames").

        Parameters
        ----------
        T_world_cam : (4, 4) float
            Camera pose.
        t : float
            Time, s.
        axis_cam : (3,) float
            Unit cone axis ``a`` in the camera frame.
        half_angle : float
            ``theta_max``, rad: the widest boundary's angle from ``a``.
        clearance : float
            ``rho`` >= 0, m; ``0``: no cone pixels, only ``samples``.
        reach : float
            ``l_max + rho``, m: cone pixels read ``+inf`` beyond this range.
        samples : (K,) int
            Flat pixel indices rendered as by :meth:`render` (the boundaries' own pixels).
        min_range, max_range : float
            Z-depth limits, m, as in :meth:`render`.

        Returns
        -------
        depth : (H, W) float32
            Z-depth, m: as :meth:`render` at ``samples``; at the window's other pixels the
            same when the surface's range is ``<= reach``, else ``+inf``; ``NaN``
            elsewhere (not rendered).
        window : ScanWindow
            Which pixels were rendered (the frame's :attr:`~.frames.DepthFrame.window`).
        """
        pose = check_pose(T_world_cam)
        lo, hi = check_limits(min_range, max_range)
        axis = np.asarray(axis_cam, dtype=np.float64)
        cam = self.camera
        h, w = cam.shape
        idx = np.sort(np.asarray(samples, dtype=np.intp).ravel())
        idx = idx[np.concatenate(([True], idx[1:] != idx[:-1]))] if idx.size else idx  # unique
        if idx.size and (idx[0] < 0 or idx[-1] >= h * w):
            raise InputError(f"must be flat pixel indices in [0, {h * w})", field="samples")
        depth = np.full((h, w), np.nan, dtype=np.float32)
        flat = depth.reshape(-1)
        flat[idx] = np.inf
        # beyond reach only the samples need an obstacle: the widest of them, from the axis
        cos_samples = cam.pixel_directions.reshape(-1, 3)[idx] @ axis if idx.size else [1.0]
        widest = float(np.arccos(np.clip(np.min(cos_samples), -1.0, 1.0))) + 1e-9
        visits = list(self._visits(pose, t, hi, (reach, axis, widest)))
        near = [v for v in visits if v.gap <= reach]
        angle = float("nan")
        cone = np.zeros((h, w), dtype=bool)
        self.last_rays_cast = 0
        rect = None
        if clearance > 0.0:
            angle = window_angle(half_angle, clearance, min((v.gap for v in near), default=np.inf))
            rect = _cone_bounds(axis, angle, cam)
        if rect is not None:
            r0, r1, c0, c1 = rect
            if angle >= np.pi:
                cone[:] = True
            elif np.abs(axis - (0.0, 0.0, 1.0)).max() <= 1e-12:  # the optical axis (forward)
                cone[r0:r1, c0:c1] = self._cos_optical[r0:r1, c0:c1] >= np.cos(angle)
            else:
                cone[r0:r1, c0:c1] = cam.pixel_directions[r0:r1, c0:c1] @ axis >= np.cos(angle)
            np.copyto(depth[r0:r1, c0:c1], np.float32(np.inf), where=cone[r0:r1, c0:c1])
            for visit in near:
                sub = _intersect(visit.bounds, rect)
                if sub is None:
                    continue
                v0, v1, u0, u1 = sub
                mask = cone[v0:v1, u0:u1]
                window = depth[v0:v1, u0:u1]
                rays = self._body_rays(visit, slice(v0, v1), slice(u0, u1))
                norms = cam.pixel_ray_norms[v0:v1, u0:u1]
                # mostly cone pixels: cast them all (NaN, outside the cone, stays NaN under
                # np.minimum) rather than gather and scatter
                share = np.count_nonzero(mask) / mask.size
                every = share >= _CAST_ALL
                if not every:
                    if share == 0.0:
                        continue
                    rays, norms = rays[mask], norms[mask]
                # the sensor limits, then the reach (both commute with the minimum)
                hits = apply_depth_limits(self._hits(visit, rays.reshape(-1, 6)), lo, hi)
                hits[hits * norms.reshape(-1) > reach] = np.inf  # cannot block: not measured
                if every:
                    np.minimum(window, hits.reshape(window.shape), out=window)
                else:
                    window[mask] = np.minimum(window[mask], hits)
        if idx.size:
            # the boundaries' own pixels: every obstacle, the sensor's range (a pixel also in
            # the cone keeps its first hit: the cut hits above are never nearer)
            sv, su = np.divmod(idx, w)
            for visit in visits:
                v0, v1, u0, u1 = visit.bounds
                pixels = idx[(sv >= v0) & (sv < v1) & (su >= u0) & (su < u1)]
                if pixels.size:
                    hits = self._hits(visit, self._body_rays(visit, *np.divmod(pixels, w)))
                    flat[pixels] = np.minimum(flat[pixels], apply_depth_limits(hits, lo, hi))
        cone.setflags(write=False)
        idx.setflags(write=False)
        return depth, ScanWindow(axis.copy(), angle, float(reach), cone, idx, rect)


@dataclass(frozen=True, eq=False)
class _Visit:
    """One obstacle that survived :meth:`DepthRenderer._visits`' culls at one frame.

    ``bounds`` (v0, v1, u0, u1) holds every pixel that can see it; ``cam_to_body`` (3, 3)
    float32 turns camera rays into its body frame, where the camera centre is ``origin``;
    ``box`` is its padded body box; ``slab``: its box reaches behind the camera (without
    holding it), so rays are tested against the box before they are cast; ``gap``: a lower
    bound on the range of its surface from the camera centre, m (the larger of the
    covering-sphere gap, less the float32 pad, and the distance to the padded box).
    """

    obstacle: Obstacle
    bounds: tuple[int, int, int, int]
    cam_to_body: NDArray[np.float32]
    origin: FloatArray
    box: tuple[FloatArray, FloatArray]
    slab: bool
    gap: float


#: Corner pairs of the 12 edges of a box whose corners are indexed ``4 ix + 2 iy + iz``.
_BOX_EDGES = np.array([(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit])


def window_angle(half_angle: float, clearance: float, nearest: float) -> float:
    """The scan-only window's angular radius ``W = theta_max + asin(min(1, rho / g))``, rad
    (module docstring): ``pi`` (the whole image) when ``g <= rho``.

    Parameters
    ----------
    half_angle : float
        ``theta_max``, rad.
    clearance : float
        ``rho`` > 0, m.
    nearest : float
        ``g``, m: a lower bound on the range of every surface within reach (``inf``: none).
    """
    if nearest <= clearance:
        return float(np.pi)
    # + 1e-9 rad: a pixel exactly on the bound stays in despite rounding
    return float(min(np.pi, half_angle + np.arcsin(clearance / nearest) + 1e-9))


def _cone_bounds(
    axis: FloatArray, angle: float, camera: PinholeCamera
) -> tuple[int, int, int, int] | None:
    """Pixel rectangle holding every pixel whose centre ray is within ``angle`` of the unit
    ``axis``: the rays within ``angle < 90 deg`` of ``axis`` are those through the sphere of
    radius ``sin(angle)`` centred at ``axis`` (:func:`sphere_pixel_bounds`); wider, the
    whole image. ``None``: no pixel."""
    h, w = camera.shape
    if angle >= 0.5 * np.pi:
        return (0, h, 0, w)
    return sphere_pixel_bounds(axis, float(np.sin(angle)), camera)


def frustum_planes(camera: PinholeCamera) -> FloatArray:
    """Inward normals ``n`` (4, 3) of the planes through the camera centre that bound every
    pixel-centre ray (at the image's outer pixel edges, ``u = -0.5, W - 0.5`` and the same for
    ``v``): a camera-frame point ``p`` can be seen only if ``n . p >= 0`` for all four (which
    also implies ``z >= 0``). A convex body whose corners are all outside one plane is not
    in view."""
    su = sorted(((-0.5 - camera.cx) / camera.fx, (camera.width - 0.5 - camera.cx) / camera.fx))
    sv = sorted(((-0.5 - camera.cy) / camera.fy, (camera.height - 0.5 - camera.cy) / camera.fy))
    return np.array(
        [[1.0, 0.0, -su[0]], [-1.0, 0.0, su[1]], [0.0, 1.0, -sv[0]], [0.0, -1.0, sv[1]]]
    )


def _points_pixel_bounds(
    points: FloatArray, camera: PinholeCamera
) -> tuple[int, int, int, int] | None:
    """Pixel rectangle ``(v0, v1, u0, u1)`` holding the projection of the convex hull of
    camera-frame points that are all in front (``z > 0``), widened by one pixel and clipped
    to the image; ``None`` when it misses the image."""
    uv, _ = camera.project(points)
    h, w = camera.shape
    u0, u1 = max(int(np.ceil(uv[:, 0].min())) - 1, 0), min(int(np.floor(uv[:, 0].max())) + 2, w)
    v0, v1 = max(int(np.ceil(uv[:, 1].min())) - 1, 0), min(int(np.floor(uv[:, 1].max())) + 2, h)
    return None if u0 >= u1 or v0 >= v1 else (v0, v1, u0, u1)


def _intersect(
    a: tuple[int, int, int, int], b: tuple[int, int, int, int]
) -> tuple[int, int, int, int] | None:
    v0, v1, u0, u1 = max(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), min(a[3], b[3])
    return None if u0 >= u1 or v0 >= v1 else (v0, v1, u0, u1)


def _rays_meet_box(
    origin: FloatArray, directions: NDArray[np.float32], lo: FloatArray, hi: FloatArray
) -> NDArray[np.bool_]:
    """Which rays ``origin + s d`` (``s >= 0``) meet the box ``[lo, hi]`` : (K,) bool.

    The slab test, one axis at a time (reductions over a length-3 axis are slow in numpy);
    a degenerate ray (in a slab's plane and parallel to it) gives NaN and counts as meeting.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / directions
        near = np.full(len(directions), -np.inf, dtype=np.float32)
        far = np.full(len(directions), np.inf, dtype=np.float32)
        for i in range(3):
            t1 = np.float32(lo[i] - origin[i]) * inv[:, i]
            t2 = np.float32(hi[i] - origin[i]) * inv[:, i]
            near = np.maximum(near, np.minimum(t1, t2))
            far = np.minimum(far, np.maximum(t1, t2))
    return ~((far < near) | (far < 0.0))
