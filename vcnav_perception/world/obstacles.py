"""Obstacles: rigid triangle meshes that move.

Geometry
    A primitive made at unit size by trimesh (``sphere`` and ``capsule`` of radius 1 (the
    capsule's straight part 1 m long, along z), ``box`` of edge 1, ``cylinder`` of radius 1
    and height 1) or a mesh file (OBJ, PLY, STL, GLB, ... anything trimesh loads), scaled by
    ``scale`` (a number or per axis) from its file units. The *body frame* has its origin at
    the centre of the scaled mesh's axis-aligned bounding box; a fixed orientation
    ``rotation_deg`` (roll, pitch, yaw about world x, y, z) turns the body about that origin.

Motion
    The body origin follows a motion model from ``position`` at ``t = 0``; the orientation
    stays fixed. Models: :class:`Static`, :class:`ConstantVelocity`, :class:`Waypoints`
    (piecewise linear at constant speed, optionally looping back to the start) and
    :class:`Oscillation` (smooth, periodic: ``p0 + A sin(2 pi t / T + phase)``). Each knows
    its top speed, which a scenario checks against ``v_obs``.

Because obstacles are rigid, each keeps one Open3D ray-casting BVH and one FCL BVH of its
body-frame mesh, built once; queries are moved into the body frame instead of moving the
mesh (no per-step rebuild).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from .._shared._open3d import open3d, raycasting_scene
from .._shared.errors import InputError
from .._shared.limits import LIMITS, check_at_most
from .geometry import sphere_gaps

__all__ = [
    "MESH_SUFFIXES",
    "PRIMITIVES",
    "ConstantVelocity",
    "MotionModel",
    "Obstacle",
    "ObstacleSet",
    "Oscillation",
    "Static",
    "Waypoints",
    "body_mesh",
    "bounding_sphere",
    "load_mesh",
    "make_primitive",
]

FloatArray = NDArray[np.float64]

#: A triangle is degenerate when twice its area is at most this times its longest edge squared.
_DEGENERATE = 1e-10
#: Smallest ratio of two components of ``scale``.
_FLATTEST = 1e-9
#: Fixed directions whose extreme points seed :func:`bounding_sphere`'s core set: the
#: 3 axes, 6 face diagonals and 4 body diagonals of a cube.
_SEED_DIRECTIONS = np.array(
    [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 0], [1, 0, 1], [1, 0, -1],
     [0, 1, 1], [0, 1, -1], [1, 1, 1], [1, 1, -1], [1, -1, 1], [-1, 1, 1]], dtype=np.float64,
)  # fmt: skip

PRIMITIVES: tuple[str, ...] = ("sphere", "box", "cylinder", "capsule")
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")
#: Cached native objects of an :class:`Obstacle` that are not pickled.
_BUILT_ONCE = frozenset({"raycasting_scene", "fcl_geometry"})


# --------------------------------------------------------------------------- geometry
def make_primitive(name: str) -> trimesh.Trimesh:
    """A unit-size primitive mesh centred at the origin (see the module docstring)."""
    if name == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    if name == "box":
        return trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    if name == "cylinder":
        return trimesh.creation.cylinder(radius=1.0, height=1.0, sections=48)
    if name == "capsule":
        return trimesh.creation.capsule(height=1.0, radius=1.0, count=(24, 24))
    raise InputError(f"unknown primitive {name!r}; known: {', '.join(PRIMITIVES)}", field="mesh")


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """Load a triangle mesh file with trimesh; a multi-part scene is merged into one mesh.

    Raises
    ------
    InputError
        The file is missing, unreadable or holds no triangles.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", file=path)
    try:
        # unprocessed first: trimesh's processing silently drops faces on NaN/inf vertices
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        kind = path.suffix or "mesh"
        raise InputError(
            f"cannot read mesh: truncated, corrupt or not a {kind} file "
            f"(trimesh: {type(exc).__name__}: {exc})",
            file=path,
        ) from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(
            f"no triangles read: empty, or not a {path.suffix or 'mesh'} file", file=path
        )
    vertices, faces = np.asarray(loaded.vertices), np.asarray(loaded.faces)
    bad = ~np.all(np.isfinite(vertices), axis=1)
    if bad.any():
        raise InputError(
            f"{int(bad.sum())} of {len(vertices)} vertices are not finite (NaN or inf)", file=path
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError("faces refer to vertices that do not exist", file=path)
    check_at_most(len(faces), LIMITS.mesh_faces, what="triangles", field="faces", file=path)
    loaded.process()
    return loaded


def _has_surface(vertices: FloatArray, faces: NDArray[np.integer]) -> bool:
    """Whether any triangle has area for its size, ``|e1 x e2| > 1e-10 l^2`` with ``l`` its
    longest edge (not a zero-area triangle, a needle or a collapsed point). The first
    1024 triangles are tried first, so a usual mesh costs one small batch."""
    for batch in (faces[:1024], faces[1024:]):
        tri = vertices[batch]
        e1, e2, e3 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], tri[:, 2] - tri[:, 1]
        doubled_area = np.linalg.norm(np.cross(e1, e2), axis=1)
        longest = np.max([np.sum(e * e, axis=1) for e in (e1, e2, e3)], axis=0)
        if np.any(doubled_area > _DEGENERATE * longest):
            return True
    return False


def body_mesh(mesh: trimesh.Trimesh, scale: float | ArrayLike) -> trimesh.Trimesh:
    """``mesh`` scaled and moved so its axis-aligned bounding box is centred at the origin.

    Raises
    ------
    InputError
        On ``scale``: one component below 1e-9 of another, the scaled mesh is not
        finite, reaches beyond
        :attr:`~Limits.coordinate` from its origin, or its size (largest side of its box)
        is outside [:attr:`~Limits.mesh_extent_min`, :attr:`~Limits.mesh_extent_max`];
        on ``mesh``: every triangle is degenerate (no area: the mesh has no surface to see
        or collide with).
    """
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
    if not np.min(s) >= _FLATTEST * np.max(s):
        raise InputError(
            f"{s.tolist()} squashes the mesh by more than {1 / _FLATTEST:g} along one axis "
            "(its coordinates there would be lost to rounding)",
            field="scale",
        )
    with np.errstate(over="ignore", invalid="ignore"):
        scaled = np.asarray(mesh.vertices, dtype=np.float64) * s
        size = float(np.max(np.ptp(scaled, axis=0))) if len(scaled) else 0.0
    if not (np.all(np.isfinite(scaled)) and np.isfinite(size)):
        raise InputError("the scaled mesh has coordinates beyond floating point", field="scale")
    far = float(np.max(np.abs(scaled)))
    if far > LIMITS.coordinate:  # far from its own origin: centring it would lose precision
        raise InputError(
            f"the scaled mesh reaches {far:.3g} m from its file's origin; at most "
            f"{LIMITS.coordinate:g} m",
            field="scale",
        )
    lo, hi = LIMITS.mesh_extent_min, LIMITS.mesh_extent_max
    if not lo <= size <= hi:
        raise InputError(
            f"the scaled mesh is {size:.3g} m across; it must be {lo:g} to {hi:g} m",
            field="scale",
        )
    faces = np.asarray(mesh.faces)
    if not _has_surface(scaled - scaled.mean(axis=0), faces):
        cause = "scale" if _has_surface(np.asarray(mesh.vertices), faces) else "mesh"
        raise InputError(
            f"all {len(faces)} triangles are degenerate (zero area or needle-thin"
            + (" after scaling" if cause == "scale" else "")
            + "): the mesh has no surface to see or collide with",
            field=cause,
        )
    out = mesh.copy()
    if not np.allclose(s, 1.0):
        out.apply_transform(np.diag([*s, 1.0]))
    out.apply_translation(-out.bounds.mean(axis=0))
    if out.is_watertight:
        with np.errstate(divide="ignore", invalid="ignore"):  # a flat closed mesh: volume 0
            out.fix_normals()  # consistent, outward winding: ray casts tell inside from outside
    return out


def bounding_sphere(points: ArrayLike) -> tuple[FloatArray, float]:
    """The smallest sphere holding ``points`` : ((3,) centre, radius), in their units.

    Up to :attr:`~vcnav_perception._shared.limits.Limits.exact_sphere_vertices` points this is
    trimesh's exact ``minimum_nsphere`` (a furthest-site Delaunay triangulation of the
    convex hull, whose cost grows quickly with the hull's size: README, "Limits", gives
    measured times). Above, a core-set iteration (Badoiu & Clarkson, "Smaller core-sets
    for balls", SODA 2003, in its exact "add the farthest points" form): the exact sphere
    of a small subset (seeded with the extreme points along 13 fixed directions), then the
    32 farthest points outside it are added, until none is outside or after 16 rounds.
    The radius is always the largest distance from the centre to any point, so the sphere
    holds every point; it is the minimum sphere whenever the iteration converges (README,
    "Limits", compares the two).
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) <= LIMITS.exact_sphere_vertices:
        center, radius = trimesh.nsphere.minimum_nsphere(pts)
        return np.asarray(center, dtype=np.float64), float(radius)
    return _core_set_sphere(pts)


def _core_set_sphere(pts: FloatArray) -> tuple[FloatArray, float]:
    """:func:`bounding_sphere` above the exact size: the core-set iteration."""
    projections = pts @ _SEED_DIRECTIONS.T
    subset = np.unique(np.concatenate([projections.argmin(axis=0), projections.argmax(axis=0)]))
    for _ in range(16):
        center, radius = trimesh.nsphere.minimum_nsphere(pts[subset])
        d2 = np.sum((pts - center) ** 2, axis=1)
        outside = np.flatnonzero(d2 > (radius * (1.0 + 1e-12)) ** 2)
        if not len(outside):
            break
        farthest = outside[np.argsort(d2[outside])[-32:]]
        subset = np.union1d(subset, farthest)
    return np.asarray(center, dtype=np.float64), float(np.sqrt(d2.max()))


# --------------------------------------------------------------------------- motion
class MotionModel(Protocol):
    """Where an obstacle's body origin is at time ``t``."""

    @property
    def max_speed(self) -> float: ...

    def position(self, t: float) -> FloatArray: ...

    def velocity(self, t: float) -> FloatArray: ...


@dataclass(frozen=True, eq=False)
class Static:
    start: FloatArray

    @property
    def max_speed(self) -> float:
        return 0.0

    def position(self, t: float) -> FloatArray:
        return self.start

    def velocity(self, t: float) -> FloatArray:
        return np.zeros(3)


@dataclass(frozen=True, eq=False)
class ConstantVelocity:
    start: FloatArray
    velocity_mps: FloatArray

    @property
    def max_speed(self) -> float:
        return float(np.linalg.norm(self.velocity_mps))

    def position(self, t: float) -> FloatArray:
        return self.start + self.velocity_mps * t

    def velocity(self, t: float) -> FloatArray:
        return self.velocity_mps


@dataclass(frozen=True, eq=False)
class Waypoints:
    """Piecewise-linear path ``start -> points[0] -> points[1] ...`` at constant ``speed``.

    Without ``loop`` the obstacle stops at the last point; with ``loop`` it returns to
    ``start`` and repeats.
    """

    start: FloatArray
    points: FloatArray
    speed: float
    loop: bool = False

    @cached_property
    def _path(self) -> tuple[FloatArray, FloatArray]:
        vertices = np.vstack([self.start, self.points] + ([self.start[None]] if self.loop else []))
        seg = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
        return vertices, np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def max_speed(self) -> float:
        return float(self.speed)

    def _locate(self, t: float) -> tuple[int, float]:
        arc = self._path[1]
        total = arc[-1]
        s = self.speed * max(t, 0.0)
        if total <= 0.0:
            return 0, 0.0
        s = s % total if self.loop else min(s, total)
        i = int(np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(arc) - 2))
        return i, s

    def position(self, t: float) -> FloatArray:
        vertices, arc = self._path
        i, s = self._locate(t)
        length = arc[i + 1] - arc[i]
        f = 0.0 if length <= 0 else (s - arc[i]) / length
        return vertices[i] + f * (vertices[i + 1] - vertices[i])

    def velocity(self, t: float) -> FloatArray:
        vertices, arc = self._path
        i, s = self._locate(t)
        if not self.loop and s >= arc[-1]:
            return np.zeros(3)
        seg = vertices[i + 1] - vertices[i]
        n = np.linalg.norm(seg)
        return np.zeros(3) if n == 0 else seg / n * self.speed


@dataclass(frozen=True, eq=False)
class Oscillation:
    """``start + amplitude * sin(2 pi t / period + phase)`` (per axis amplitude, m)."""

    start: FloatArray
    amplitude: FloatArray
    period: float
    phase: float = 0.0

    @property
    def max_speed(self) -> float:
        return float(np.linalg.norm(self.amplitude) * 2.0 * np.pi / self.period)

    def position(self, t: float) -> FloatArray:
        return self.start + self.amplitude * np.sin(2.0 * np.pi * t / self.period + self.phase)

    def velocity(self, t: float) -> FloatArray:
        w = 2.0 * np.pi / self.period
        return self.amplitude * w * np.cos(w * t + self.phase)


# --------------------------------------------------------------------------- obstacle
@dataclass(eq=False)
class Obstacle:
    """A rigid mesh obstacle.

    Parameters
    ----------
    name : str
    mesh : trimesh.Trimesh
        Body-frame mesh (see :func:`body_mesh`).
    motion : MotionModel
        Trajectory of the body origin in the world.
    rotation : (3, 3) float
        Fixed orientation, body to world.
    sphere_radius : float, optional
        Covering-sphere radius; default (and minimum) the mesh's bounding sphere
        (:func:`bounding_sphere`: the minimum one).
    """

    name: str
    mesh: trimesh.Trimesh
    motion: MotionModel
    rotation: FloatArray
    sphere_radius: float | None = None

    def __post_init__(self) -> None:
        center, radius = bounding_sphere(self.mesh.vertices)
        self.sphere_center_body: FloatArray = np.asarray(center, dtype=np.float64)
        self.min_sphere_radius = float(radius) * (1.0 + 1e-9)
        if self.sphere_radius is not None and self.sphere_radius < self.min_sphere_radius:
            raise InputError(
                f"{self.sphere_radius} m is smaller than the mesh's bounding sphere "
                f"({self.min_sphere_radius:.3f} m)",
                field=f"{self.name}.sphere_radius",
            )
        #: Covering-sphere radius, m.
        self.radius = float(self.sphere_radius or self.min_sphere_radius)
        self.rotation = np.asarray(self.rotation, dtype=np.float64)
        self._center_offset = self.rotation @ self.sphere_center_body  # body origin -> centre
        self.watertight = bool(self.mesh.is_watertight)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the built BVHs (native objects; rebuilt on first use), so a
        scenario can be sent to worker processes."""
        return {k: v for k, v in self.__dict__.items() if k not in _BUILT_ONCE}

    def translation(self, t: float) -> FloatArray:
        """Body origin in the world at time ``t`` : (3,) float."""
        return self.motion.position(t)

    def sphere_center(self, t: float) -> FloatArray:
        """Covering-sphere centre in the world at time ``t`` : (3,) float."""
        return self._center_offset + self.motion.position(t)

    def pose(self, t: float) -> FloatArray:
        """``T_world_body`` at time ``t`` : (4, 4) float."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.motion.position(t)
        return out

    def world_mesh(self, t: float) -> trimesh.Trimesh:
        """A copy of the mesh placed in the world at time ``t`` (for rendering/plots)."""
        return self.mesh.copy().apply_transform(self.pose(t))

    @cached_property
    def raycasting_scene(self) -> Any:
        """Open3D ``RaycastingScene`` holding only the body-frame mesh (built once)."""
        return raycasting_scene([self.mesh])

    def prepare(self) -> None:
        """Build both BVHs now (FCL builds lazily, Open3D at the first cast), so that the
        first close approach of a run does not pay for them (seconds for a million
        triangles: README, "Limits")."""
        o3d = open3d()
        self.raycasting_scene.cast_rays(o3d.core.Tensor(np.zeros((1, 6), dtype=np.float32)))
        _ = self.fcl_geometry

    @cached_property
    def fcl_geometry(self) -> Any:
        """FCL ``BVHModel`` of the body-frame mesh (built once)."""
        import fcl

        model = fcl.BVHModel()
        model.beginModel(len(self.mesh.vertices), len(self.mesh.faces))
        model.addSubModel(
            np.asarray(self.mesh.vertices, dtype=np.float64),
            np.asarray(self.mesh.faces, dtype=np.int32),
        )
        model.endModel()
        return model

    def to_body(self, points: ArrayLike, t: float) -> FloatArray:
        """World points (..., 3) into the body frame at time ``t``."""
        return (np.asarray(points, dtype=np.float64) - self.motion.position(t)) @ self.rotation

    def contains(self, points: ArrayLike, t: float) -> NDArray[np.bool_]:
        """Which world points (K, 3) are inside the obstacle at ``t`` (always False for an
        open mesh, which has no inside)."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        if not self.watertight:
            return np.zeros(len(pts), dtype=bool)
        o3d = open3d()
        body = np.ascontiguousarray(self.to_body(pts, t), dtype=np.float32)
        occ = self.raycasting_scene.compute_occupancy(o3d.core.Tensor(body)).numpy()
        return occ.astype(bool)


class ObstacleSet(Sequence[Obstacle]):
    """The obstacles of a scenario with batch queries over all of them."""

    def __init__(self, obstacles: Sequence[Obstacle]):
        self._items = list(obstacles)
        self.radii: FloatArray = np.array([o.radius for o in self._items], dtype=np.float64)
        self._centers_at: tuple[float, FloatArray] | None = None  # last query, reused within a step

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, i):
        return self._items[i]

    def sphere_gaps(self, point: ArrayLike, t: float) -> FloatArray:
        """Distance from ``point`` to each covering sphere at ``t``, ``|c_j - P| - R_j`` :
        (K,) float, m (negative inside)."""
        return sphere_gaps(point, self.sphere_centers(t), self.radii)

    def sphere_centers(self, t: float) -> FloatArray:
        """Covering-sphere centres at ``t`` : (K, 3) float."""
        if not self._items:
            return np.empty((0, 3))
        if self._centers_at is None or self._centers_at[0] != t:
            centers = np.array([o.sphere_center(t) for o in self._items])
            centers.setflags(write=False)
            self._centers_at = (t, centers)
        return self._centers_at[1]

    def velocities(self, t: float) -> FloatArray:
        """Body-origin velocities at ``t`` : (K, 3) float, m/s."""
        if not self._items:
            return np.empty((0, 3))
        return np.array([o.motion.velocity(t) for o in self._items])

    def world_meshes(self, t: float) -> list[trimesh.Trimesh]:
        return [o.world_mesh(t) for o in self._items]
