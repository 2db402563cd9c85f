"""Simulated depth camera (vcnav_perception/camera/rendering.py): analytic cases first, then
cross-checks against an independent ray caster and between the two renderers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from helpers import ray_sphere_depth
from hypothesis import example, given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray
from trimesh.ray import ray_triangle

from vcnav_perception._shared._open3d import open3d
from vcnav_perception._shared.errors import InputError
from vcnav_perception.camera.pinhole import PinholeCamera, camera_pose
from vcnav_perception.camera.poses import rigid_pose
from vcnav_perception.camera.rendering import (
    DepthRenderer,
    check_pose,
    render_depth,
    sphere_pixel_bounds,
)
from vcnav_perception.world.geometry import rotation_from_euler_deg
from vcnav_perception.world.obstacles import (
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Static,
    body_mesh,
    make_primitive,
)

SMALL = PinholeCamera(80, 60, 50.0, 50.0, 39.5, 29.5)
SMALL_FLIPPED = PinholeCamera(80, 60, 50.0, -50.0, 39.5, 29.5)
VGA = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
# float32 ray casting: relative accuracy of a z-depth
RTOL = 2e-6


def _pose(rotation: ArrayLike, position: ArrayLike) -> NDArray[np.float64]:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = position
    return out


def _wall(distance: float, size: float = 40.0) -> trimesh.Trimesh:
    """A thin box whose face z = distance faces a camera at the origin looking along +z."""
    box = trimesh.creation.box(extents=(size, size, 0.1))
    box.apply_translation([0.0, 0.0, distance + 0.05])
    return box


# --------------------------------------------------------------------------- analytic
@pytest.mark.parametrize("camera", [SMALL, SMALL_FLIPPED, VGA], ids=["small", "flipped", "vga"])
def test_wall_facing_the_camera_has_constant_z_depth(camera: PinholeCamera) -> None:
    """z-depth, not range: the corners of a fronto-parallel wall read the same as the centre."""
    depth = render_depth([_wall(3.0)], camera, np.eye(4))
    assert depth.dtype == np.float32
    assert depth.shape == camera.shape
    np.testing.assert_allclose(depth, 3.0, rtol=RTOL)
    for v, u in [(0, 0), (0, -1), (-1, 0), (-1, -1)]:
        assert depth[v, u] == pytest.approx(3.0, rel=RTOL)


def test_wall_seen_from_a_rotated_pose() -> None:
    """A camera anywhere, looking straight at a wall, sees z = its distance everywhere."""
    rot = rotation_from_euler_deg([20.0, -35.0, 110.0])
    position = np.array([4.0, -2.0, 7.0])
    wall = _wall(2.5).apply_transform(_pose(rot, position))
    depth = render_depth([wall], VGA, _pose(rot, position))
    np.testing.assert_allclose(depth, 2.5, rtol=1e-5)


def test_tilted_plane_matches_the_plane_equation() -> None:
    """A plane n . X = e in the camera frame has z(u, v) = e / (n . r(u, v))."""
    normal = np.array([0.3, -0.2, 1.0])
    normal /= np.linalg.norm(normal)
    e = 4.0
    plane = trimesh.creation.box(extents=(40.0, 40.0, 0.01))
    to_normal = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], normal)
    plane.apply_translation([0.0, 0.0, 0.005]).apply_transform(to_normal)
    plane.apply_translation(e * normal)
    depth = render_depth([plane], SMALL, np.eye(4))
    expected = e / (SMALL.pixel_rays @ normal)
    np.testing.assert_allclose(depth, expected, rtol=1e-5)


def test_sphere_lies_between_its_inscribed_and_circumscribed_spheres() -> None:
    """A tessellated sphere's depth is bounded by the analytic depths of the spheres that
    touch its faces and its vertices; rays that miss the outer one miss the mesh and
    rays that hit the inner one hit it."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    center = np.array([0.4, -0.3, 4.0])
    mesh.apply_translation(center)
    tri = mesh.triangles - center
    face_normals = mesh.face_normals
    inner = float(np.min(np.einsum("fi,fi->f", tri[:, 0], face_normals)))
    depth = render_depth([mesh], SMALL, np.eye(4)).astype(np.float64)
    outer_depth = ray_sphere_depth(SMALL, center, 1.0 + 1e-6)
    inner_depth = ray_sphere_depth(SMALL, center, inner - 1e-6)
    assert np.all(np.isinf(depth[np.isinf(outer_depth)]))
    hit_inner = np.isfinite(inner_depth)
    assert hit_inner.sum() > 100
    assert np.all(np.isfinite(depth[hit_inner]))
    hit = np.isfinite(depth)
    assert np.all(depth[hit] >= outer_depth[hit] * (1 - RTOL))
    assert np.all(depth[hit_inner] <= inner_depth[hit_inner] * (1 + RTOL))
    # head-on, the mesh is at most the sagitta (1 - inner) behind the true sphere
    uv, _ = SMALL.project(center)
    u, v = np.rint(uv).astype(int)
    assert 0.0 <= depth[v, u] - outer_depth[v, u] <= (1.0 - inner) * 1.01


def test_negative_fy_renders_the_rows_flipped() -> None:
    mesh = trimesh.creation.torus(1.0, 0.35)
    mesh.apply_transform(_pose(rotation_from_euler_deg([60.0, 10.0, 0.0]), [0.3, 0.5, 4.0]))
    up = render_depth([mesh], SMALL, np.eye(4))
    flipped = render_depth([mesh], SMALL_FLIPPED, np.eye(4))
    assert np.isfinite(up).sum() > 200
    np.testing.assert_array_equal(flipped, up[::-1])


def test_sensor_limits() -> None:
    """z > max_range -> +inf (no return), z < min_range -> NaN (invalid)."""
    normal = np.array([0.6, 0.0, 0.8])  # z runs from ~2.1 m (right) to ~6.5 m (left)
    plane = trimesh.creation.box(extents=(40.0, 40.0, 0.01))
    plane.apply_transform(trimesh.geometry.align_vectors([0.0, 0.0, 1.0], normal))
    plane.apply_translation(3.0 * normal - 0.005 * normal)
    raw = render_depth([plane], SMALL, np.eye(4))
    assert np.all(np.isfinite(raw))
    clipped = render_depth([plane], SMALL, np.eye(4), min_range=2.5, max_range=5.0)
    np.testing.assert_array_equal(np.isnan(clipped), raw < 2.5)
    np.testing.assert_array_equal(np.isposinf(clipped), raw > 5.0)
    middle = (raw >= 2.5) & (raw <= 5.0)
    assert middle.any()
    np.testing.assert_array_equal(clipped[middle], raw[middle])


def test_nothing_to_see() -> None:
    assert np.all(np.isposinf(render_depth([], SMALL, np.eye(4))))
    behind = _wall(-3.0)  # a wall behind the camera
    assert np.all(np.isposinf(render_depth(behind, SMALL, np.eye(4))))


# --------------------------------------------------------------------------- cross-checks
class _BruteForceIndex:
    """Stand-in for an ``rtree`` index of triangle boxes (rtree is not a dependency): what
    trimesh's pure-numpy ``ray_triangle`` needs, ``.bounds`` and ``.intersection(box)``."""

    def __init__(self, triangles: NDArray[np.float64]):
        self._lo, self._hi = triangles.min(axis=1), triangles.max(axis=1)
        self.bounds = np.concatenate([self._lo.min(axis=0), self._hi.max(axis=0)])

    def intersection(self, box: NDArray[np.float64]) -> NDArray[np.intp]:
        overlap = np.all((self._lo <= box[3:]) & (self._hi >= box[:3]), axis=1)
        return np.flatnonzero(overlap)


def _trimesh_depth(mesh: trimesh.Trimesh, camera: PinholeCamera, pose: NDArray[np.float64]):
    """z-depth by trimesh's independent ray/triangle code (plane + barycentric test)."""
    r = pose[:3, :3]
    directions = camera.pixel_rays.reshape(-1, 3) @ r.T
    origins = np.broadcast_to(pose[:3, 3], directions.shape)
    tri = np.asarray(mesh.triangles)
    _, ray_id, location = ray_triangle.ray_triangle_id(
        tri, origins, directions, tree=_BruteForceIndex(tri), multiple_hits=True
    )
    z = (location - pose[:3, 3]) @ r[:, 2]  # camera-frame z of every hit
    depth = np.full(len(directions), np.inf)
    np.minimum.at(depth, ray_id, z)
    return depth.reshape(camera.shape)


def _l_shape() -> trimesh.Trimesh:
    a = trimesh.creation.box(extents=(2.0, 0.6, 0.6))
    b = trimesh.creation.box(extents=(0.6, 2.0, 0.6))
    b.apply_translation([-0.7, 0.7, 0.0])
    merged = trimesh.util.concatenate([a, b])
    assert isinstance(merged, trimesh.Trimesh)
    return merged


@pytest.mark.parametrize("shape", ["torus", "l-shape"])
def test_render_depth_agrees_with_trimesh_ray_triangle(shape: str) -> None:
    mesh = trimesh.creation.torus(1.0, 0.3, 24, 12) if shape == "torus" else _l_shape()
    mesh.apply_transform(_pose(rotation_from_euler_deg([50.0, 20.0, 10.0]), [0.2, -0.1, 0.0]))
    pose = camera_pose([0.3, -3.5, 0.8], [-0.05, 1.0, -0.2], "forward")
    ours = render_depth([mesh], SMALL, pose).astype(np.float64)
    theirs = _trimesh_depth(mesh, SMALL, pose)
    hit, their_hit = np.isfinite(ours), np.isfinite(theirs)
    assert 300 < hit.sum() < hit.size - 300  # the mesh and its see-through parts are in view
    # the two may only disagree on a ray grazing an edge
    assert np.count_nonzero(hit != their_hit) <= 2
    both = hit & their_hit
    np.testing.assert_allclose(ours[both], theirs[both], rtol=1e-5)


def test_back_projected_depth_lies_on_the_surface() -> None:
    mesh = trimesh.creation.torus(1.0, 0.3, 48, 24)
    mesh.apply_transform(_pose(rotation_from_euler_deg([70.0, 0.0, 30.0]), [1.0, 2.0, 1.5]))
    pose = camera_pose([1.2, -1.0, 2.0], [0.0, 1.0, -0.15], "forward")
    depth = render_depth([mesh], VGA, pose)
    hit = np.isfinite(depth)
    assert hit.sum() > 5000
    points_cam = depth[hit, None] * VGA.pixel_rays[hit]
    points = points_cam @ pose[:3, :3].T + pose[:3, 3]
    o3d = open3d()
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)),
        o3d.core.Tensor(mesh.faces.astype(np.uint32)),
    )
    dist = scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()
    assert float(dist.max()) < 1e-4


# --------------------------------------------------------------------------- footprints
@settings(deadline=None, max_examples=80)
@example(center=(0.0, 0.0, -1.1), radius=1.1, flip=False)  # the camera on the surface
@given(
    center=st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(-3, 12)),
    radius=st.floats(0.05, 3.0),
    flip=st.booleans(),
)
def test_sphere_pixel_bounds_hold_every_hit_pixel(
    center: tuple[float, float, float], radius: float, flip: bool
) -> None:
    camera = SMALL_FLIPPED if flip else SMALL
    c = np.asarray(center)
    hits = np.isfinite(ray_sphere_depth(camera, c, radius)) & (
        # the hit must be in front of the camera (t >= 0) or the camera inside the sphere
        (camera.pixel_rays @ c > 0) | (c @ c <= radius * radius)
    )
    bounds = sphere_pixel_bounds(c, radius, camera)
    if bounds is None:
        assert not hits.any()
        return
    v0, v1, u0, u1 = bounds
    assert 0 <= v0 < v1 <= camera.height and 0 <= u0 < u1 <= camera.width
    inside = np.zeros(camera.shape, dtype=bool)
    inside[v0:v1, u0:u1] = True
    assert not np.any(hits & ~inside)
    unclipped = v0 > 0 and u0 > 0 and v1 < camera.height and u1 < camera.width
    if hits.any() and unclipped:
        # tight: within one pixel of the hit pixels' box (plus the one-pixel margin)
        rows, cols = np.flatnonzero(hits.any(axis=1)), np.flatnonzero(hits.any(axis=0))
        assert rows[0] - v0 <= 2 and v1 - 1 - rows[-1] <= 2
        assert cols[0] - u0 <= 2 and u1 - 1 - cols[-1] <= 2


def test_sphere_pixel_bounds_special_cases() -> None:
    full = (0, SMALL.height, 0, SMALL.width)
    assert sphere_pixel_bounds([0.0, 0.0, 0.5], 1.0, SMALL) == full  # contains the camera
    assert sphere_pixel_bounds([3.0, 0.0, 0.2], 1.0, SMALL) == full  # straddles z = 0
    assert sphere_pixel_bounds([0.0, 0.0, -1.5], 1.0, SMALL) is None  # behind
    assert sphere_pixel_bounds([50.0, 0.0, 5.0], 1.0, SMALL) is None  # off to the side


# --------------------------------------------------------------------------- moving obstacles
def _moving_obstacles() -> ObstacleSet:
    items = [
        Obstacle(
            "ball",
            body_mesh(make_primitive("sphere"), 1.0),
            Static(np.array([4.0, 0.3, 0.0])),
            np.eye(3),
        ),
        Obstacle(
            "crate",
            body_mesh(make_primitive("box"), [1.5, 0.8, 1.2]),
            ConstantVelocity(np.array([6.0, -2.0, 0.5]), np.array([0.0, 0.5, 0.0])),
            rotation_from_euler_deg([10.0, 20.0, 35.0]),
        ),
        Obstacle(
            "pillar",
            body_mesh(make_primitive("cylinder"), [0.5, 0.5, 4.0]),
            ConstantVelocity(np.array([3.0, 2.5, 0.0]), np.array([0.0, -0.4, 0.1])),
            rotation_from_euler_deg([0.0, 80.0, 0.0]),
        ),
        Obstacle(
            "pill",
            body_mesh(make_primitive("capsule"), 0.4),
            Static(np.array([9.0, 1.0, -1.0])),
            rotation_from_euler_deg([45.0, 0.0, 0.0]),
        ),
        Obstacle(
            "torus",
            body_mesh(trimesh.creation.torus(1.0, 0.25), 1.0),
            Static(np.array([12.0, -3.0, 1.0])),
            rotation_from_euler_deg([0.0, 90.0, 20.0]),
        ),
        Obstacle(
            "behind",
            body_mesh(make_primitive("sphere"), 1.0),
            Static(np.array([-5.0, 0.0, 0.0])),
            np.eye(3),
        ),
    ]
    return ObstacleSet(items)


def _assert_same_image(a: NDArray[np.float32], b: NDArray[np.float32]) -> None:
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    hit_a, hit_b = np.isfinite(a), np.isfinite(b)
    # casting in the body frame and in the world round differently in float32: at most a
    # ray grazing an edge may flip
    assert np.count_nonzero(hit_a != hit_b) <= max(2, a.size // 20000)
    both = hit_a & hit_b
    np.testing.assert_allclose(a[both], b[both], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize(
    ("position", "heading", "t"),
    [
        ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0),
        ([0.0, 0.0, 0.0], [1.0, 0.1, 0.05], 2.5),
        ([3.2, 0.3, 1.1], [1.0, 0.0, 0.0], 1.0),  # inside the ball's covering sphere region
        ([4.0, 0.3, 1.3], [0.0, 1.0, 0.0], 0.0),  # the ball straddles the image plane
        ([2.0, 0.0, 0.0], [0.0, 0.0, 1.0], 4.0),  # looking straight up
        ([20.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 3.0),  # looking back at everything
    ],
)
def test_depth_renderer_matches_render_depth(
    position: list[float], heading: list[float], t: float
) -> None:
    obstacles = _moving_obstacles()
    renderer = DepthRenderer(obstacles, VGA)
    pose = camera_pose(position, heading, "forward")
    fast = renderer.render(pose, t, min_range=0.05, max_range=15.0)
    reference = render_depth(obstacles.world_meshes(t), VGA, pose, min_range=0.05, max_range=15.0)
    assert np.isfinite(reference).sum() > 1000
    _assert_same_image(fast, reference)
    assert renderer.last_rays_cast < len(obstacles) * VGA.width * VGA.height


def test_depth_renderer_culls_what_it_cannot_see() -> None:
    obstacles = _moving_obstacles()
    renderer = DepthRenderer(obstacles, VGA)
    looking_away = camera_pose([-20.0, 0.0, 0.0], [-1.0, 0.0, 0.0])
    assert np.all(np.isposinf(renderer.render(looking_away, 0.0)))
    assert renderer.last_rays_cast == 0
    # beyond max_range: nothing is cast either
    renderer.render(camera_pose([-40.0, 0.0, 0.0], [1.0, 0.0, 0.0]), 0.0, max_range=20.0)
    assert renderer.last_rays_cast == 0


def test_obstacle_beside_the_camera_casts_only_rays_toward_its_box() -> None:
    """A long pillar beside the UAV straddles the image plane: its covering sphere's outline
    is unbounded, so the renderer casts only the rays that meet the pillar's box."""
    pillar = Obstacle(
        "pillar",
        body_mesh(make_primitive("box"), [0.4, 0.4, 6.0]),
        Static(np.array([0.6, 0.9, 0.0])),  # standing left of the camera, a little ahead
        np.eye(3),
    )
    obstacles = ObstacleSet([pillar])
    renderer = DepthRenderer(obstacles, VGA)
    pose = camera_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    center = pose[:3, :3].T @ pillar.sphere_center(0.0)
    assert abs(center[2]) < pillar.radius  # straddles z = 0
    fast = renderer.render(pose, 0.0)
    assert 1000 < renderer.last_rays_cast < VGA.width * VGA.height // 2
    _assert_same_image(fast, render_depth(obstacles.world_meshes(0.0), VGA, pose))


@pytest.mark.parametrize("camera", [SMALL, SMALL_FLIPPED], ids=["fy>0", "fy<0"])
def test_depth_renderer_follows_moving_obstacles_without_rebuilding(camera: PinholeCamera) -> None:
    obstacles = _moving_obstacles()
    renderer = DepthRenderer(obstacles, camera)
    scenes = [id(o.raycasting_scene) for o in obstacles]
    pose = camera_pose([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])
    frames = [renderer.render(pose, t) for t in (0.0, 1.0, 2.0)]
    assert [id(o.raycasting_scene) for o in obstacles] == scenes
    assert not np.array_equal(frames[0], frames[2])  # the crate moved
    for t, frame in zip((0.0, 1.0, 2.0), frames, strict=True):
        _assert_same_image(frame, render_depth(obstacles.world_meshes(t), camera, pose))


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("pose", "match"),
    [
        (np.eye(3), "T_world_cam"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "rotation"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "rotation"),
        (np.full((4, 4), np.nan), "finite"),
    ],
)
def test_bad_pose_is_rejected(pose: NDArray[np.float64], match: str) -> None:
    with pytest.raises(InputError, match=match):
        render_depth([_wall(3.0)], SMALL, pose)
    with pytest.raises(InputError, match=match):
        DepthRenderer(ObstacleSet([]), SMALL).render(pose, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"min_range": -1.0}, "min_range"),
        ({"min_range": 2.0, "max_range": 1.0}, "max_range"),
        ({"max_range": float("nan")}, "max_range"),
    ],
)
def test_bad_limits_are_rejected(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(InputError, match=match):
        render_depth([_wall(3.0)], SMALL, np.eye(4), **kwargs)


def test_bad_meshes_are_rejected() -> None:
    with pytest.raises(InputError, match="meshes"):
        render_depth([np.zeros((3, 3))], SMALL, np.eye(4))  # type: ignore[list-item]


def test_render_depth_accepts_scenes_open3d_meshes_and_files(tmp_path: Path) -> None:
    """The same ball as a trimesh, a GLB-style trimesh.Scene (placed by its node transform),
    Open3D legacy and tensor meshes, and a file on disk renders the same image."""
    o3d = open3d()
    cam = PinholeCamera(64, 48, 40.0, 40.0, 31.5, 23.5)
    ball = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    placed = ball.copy().apply_translation([0.2, -0.1, 4.0])
    reference = render_depth([placed], cam, np.eye(4))
    assert np.isfinite(reference).sum() > 100
    scene = trimesh.Scene()
    scene.add_geometry(ball, transform=trimesh.transformations.translation_matrix([0.2, -0.1, 4.0]))
    legacy = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(placed.vertices), o3d.utility.Vector3iVector(placed.faces)
    )
    tensor = o3d.t.geometry.TriangleMesh.from_legacy(legacy)
    path = tmp_path / "ball.glb"
    trimesh.Scene(placed).export(path)
    for mesh in (scene, legacy, tensor, path, str(path)):
        np.testing.assert_allclose(render_depth(mesh, cam, np.eye(4)), reference, rtol=1e-6)
    with pytest.raises(InputError, match=r"meshes\[1\]: dict is not a mesh"):
        render_depth([placed, {"vertices": []}], cam, np.eye(4))


def test_an_obstacle_beside_the_camera_outside_the_frustum_casts_nothing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A pillar abeam (its covering sphere reaches the image plane, its box is wholly left of
    the view frustum) used to cost a slab test over every pixel; now it is culled first."""
    import vcnav_perception.camera.rendering as rendering

    def no_slab_test(*args: object) -> None:
        raise AssertionError("the slab test ran for an obstacle outside the frustum")

    monkeypatch.setattr(rendering, "_rays_meet_box", no_slab_test)
    pillar = Obstacle(
        "pillar",
        body_mesh(make_primitive("box"), [0.4, 0.4, 6.0]),
        Static(np.array([0.0, 1.2, 0.0])),  # beside the camera, not ahead of it
        np.eye(3),
    )
    renderer = DepthRenderer(ObstacleSet([pillar]), VGA)
    pose = camera_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    center = pose[:3, :3].T @ pillar.sphere_center(0.0)
    assert abs(center[2]) < pillar.radius  # the sphere straddles z = 0
    image = renderer.render(pose, 0.0)
    assert renderer.last_rays_cast == 0 and not np.isfinite(image).any()


@settings(deadline=None, max_examples=40)
@given(
    offset=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-2, 6)),
    yaw=st.floats(-180, 180),
    size=st.tuples(st.floats(0.1, 3.0), st.floats(0.1, 3.0), st.floats(0.1, 6.0)),
    flip=st.booleans(),
)
def test_culling_never_changes_the_image(offset, yaw, size, flip) -> None:
    """Frustum culling and box bounds are conservative: the renderer's image equals one
    cast of every pixel against the world mesh, wherever the obstacle is (behind, beside,
    straddling the image plane, in front)."""
    camera = SMALL_FLIPPED if flip else SMALL
    box = Obstacle(
        "box",
        body_mesh(make_primitive("box"), list(size)),
        Static(np.asarray(offset, dtype=float)),
        rotation_from_euler_deg([0.0, 0.0, yaw]),
    )
    obstacles = ObstacleSet([box])
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # looking along world z
    _assert_same_image(
        DepthRenderer(obstacles, camera).render(pose, 0.0),
        render_depth(obstacles.world_meshes(0.0), camera, pose),
    )


@settings(deadline=None, max_examples=60)
@given(
    offset=st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2)),
    angles=st.tuples(st.floats(-180, 180), st.floats(-90, 90), st.floats(-180, 180)),
    size=st.tuples(st.floats(0.05, 4.0), st.floats(0.05, 4.0), st.floats(0.05, 4.0)),
)
@example(offset=(0.0, 0.0, 0.1), angles=(0.0, 0.0, 0.0), size=(1.0, 1.0, 1.0))  # holds the camera
@example(offset=(1.0, 0.0, 0.0), angles=(0.0, 0.0, 0.0), size=(0.4, 0.4, 6.0))  # abeam pillar
@example(offset=(2.0, 0.0, 0.0), angles=(0.0, 0.0, 0.0), size=(3.8, 3.0, 3.0))  # a wall beside
def test_a_box_reaching_behind_the_camera_is_bounded_by_its_clipped_outline(
    offset, angles, size
) -> None:
    """A body box that reaches behind the camera is clipped to the view frustum before its
    outline is taken: the rectangle must hold every pixel whose centre ray meets the box
    (brute force, float64 slab test over every pixel)."""
    box = Obstacle(
        "box",
        body_mesh(make_primitive("box"), list(size)),
        Static(np.asarray(offset, dtype=float)),
        rotation_from_euler_deg(list(angles)),
    )
    renderer = DepthRenderer(ObstacleSet([box]), SMALL)
    pose = camera_pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    lo, hi = box.mesh.bounds  # (inside the covering sphere, which bounds the pixels too)
    rays = SMALL.pixel_rays.reshape(-1, 3) @ (box.rotation.T @ pose[:3, :3]).T  # body frame
    origin = box.rotation.T @ (pose[:3, 3] - box.translation(0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / rays, (hi - origin) / rays
        near = np.nanmax(np.minimum(t1, t2), axis=1)
        far = np.nanmin(np.maximum(t1, t2), axis=1)
    meets = ((far >= near) & (far >= 0.0)).reshape(SMALL.shape)
    visits = list(renderer._visits(pose, 0.0, np.inf))
    if not visits:
        assert not meets.any()
        return
    v0, v1, u0, u1 = visits[0].bounds
    inside = np.zeros(SMALL.shape, dtype=bool)
    inside[v0:v1, u0:u1] = True
    assert not np.any(meets & ~inside)


def test_boxes_reaching_behind_the_camera_read_what_casting_every_ray_reads() -> None:
    """A floor under the UAV and a wall beside it reach behind the camera: only the rays
    that meet their boxes are made and cast, and the image is bit for bit the per-pixel
    minimum of casting every pixel ray of each obstacle's rectangle into it."""
    from vcnav_perception.camera import rendering

    floor = Obstacle(
        "floor",
        body_mesh(make_primitive("box"), [40.0, 20.0, 0.2]),
        Static(np.array([10.0, 0.0, -0.1])),
        np.eye(3),
    )
    wall = Obstacle(
        "wall",
        body_mesh(make_primitive("box"), [40.0, 0.2, 4.0]),
        Static(np.array([10.0, 3.0, 2.0])),
        np.eye(3),
    )
    renderer = DepthRenderer(ObstacleSet([floor, wall]), VGA)
    pose = camera_pose([0.0, 0.0, 2.0], [1.0, 0.2, -0.1])
    visits = list(renderer._visits(pose, 0.0, np.inf))
    assert len(visits) == 2 and all(v.slab for v in visits)
    expected = np.full(VGA.shape, np.inf, dtype=np.float32)
    for visit in visits:
        v0, v1, u0, u1 = visit.bounds
        rays = renderer._body_rays(visit, slice(v0, v1), slice(u0, u1)).reshape(-1, 6)
        hits = rendering._cast_rays(visit.obstacle.raycasting_scene, rays)
        window = expected[v0:v1, u0:u1]
        np.minimum(window, hits.reshape(window.shape), out=window)
    depth = renderer.render(pose, 0.0)
    assert renderer.last_rays_cast < sum(
        (v.bounds[1] - v.bounds[0]) * (v.bounds[3] - v.bounds[2]) for v in visits
    )
    assert np.isfinite(depth).mean() > 0.3
    assert depth.tobytes() == expected.tobytes()


def test_check_pose_remembers_poses_without_changing_what_it_gives():
    """A pose checked again (remembered) gives what ``rigid_pose`` gives, as a fresh copy
    (a caller changing it changes nothing later), for an exact and a near-rigid pose
    (repaired), and a bad pose is refused every time, never remembered."""
    exact = camera_pose([1.0, 2.0, 3.0], [0.3, 1.0, 0.1])
    near = exact.copy()
    near[:3, :3] *= 1.0 + 1e-7  # within tolerance: re-orthonormalised
    for pose in (exact, near, exact, near):
        first = check_pose(pose)
        first[:3, 3] = 99.0
        again = check_pose(pose)
        assert np.array_equal(again, rigid_pose(pose)[0])
        assert not np.array_equal(again, first)
    assert not np.array_equal(check_pose(near), near)  # repaired, not passed through
    bad = exact.copy()
    bad[0, 0] = 2.0
    for _ in range(2):
        with pytest.raises(InputError, match="not a rotation"):
            check_pose(bad)
