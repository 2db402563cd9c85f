"""Obstacles (vcnav_perception/world/obstacles.py): geometry, mesh files, motion models, the
obstacle and the obstacle set, checked against DESIGN.md ("Obstacle geometry").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from numpy.testing import assert_allclose, assert_array_equal
from paths import REPO_ROOT, shared_data

from vcnav_perception._shared.errors import InputError
from vcnav_perception.bench.meshes import (
    compare_covering_spheres,
    covering_sphere_cases,
    ellipsoid_mesh,
)
from vcnav_perception.world.geometry import rotation_from_euler_deg
from vcnav_perception.world.obstacles import (
    MESH_SUFFIXES,
    PRIMITIVES,
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Oscillation,
    Static,
    Waypoints,
    body_mesh,
    load_mesh,
    make_primitive,
)

PROJECT_MESHES = REPO_ROOT / "meshes"
SHARED_MESHES = shared_data("meshes")  # None without ../shared/data/meshes
EPS = np.finfo(np.float64).eps


def _obstacle(mesh, position=(0.0, 0.0, 0.0), rotation_deg=(0.0, 0.0, 0.0), scale=1.0, **kw):
    """An obstacle built the way a scenario builds one."""
    return Obstacle(
        kw.pop("name", "o"),
        body_mesh(mesh, scale),
        kw.pop("motion", None) or Static(np.asarray(position, dtype=float)),
        rotation_from_euler_deg(rotation_deg),
        **kw,
    )


# --------------------------------------------------------------------------- primitives
def test_primitives_are_unit_size():
    sphere = make_primitive("sphere")
    assert_allclose(np.linalg.norm(sphere.vertices, axis=1), 1.0, atol=1e-12)  # radius 1
    assert_allclose(make_primitive("box").extents, [1.0, 1.0, 1.0])  # edge 1
    cylinder = make_primitive("cylinder")
    assert_allclose(cylinder.extents, [2.0, 2.0, 1.0])  # radius 1, height 1
    assert_allclose(np.linalg.norm(cylinder.vertices[:, :2], axis=1).max(), 1.0)
    capsule = make_primitive("capsule")
    # radius 1, straight part 1 m along z (docstring): 2 x 2 x 3
    assert_allclose(capsule.extents, [2.0, 2.0, 3.0])
    radial = np.linalg.norm(capsule.vertices[:, :2], axis=1)
    assert radial.max() == pytest.approx(1.0)


@pytest.mark.parametrize("name", PRIMITIVES)
def test_primitives_are_closed_and_centred(name):
    mesh = make_primitive(name)
    assert mesh.is_watertight
    assert mesh.volume > 0  # outward oriented
    assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-12)


def test_unknown_primitive_is_rejected():
    with pytest.raises(ValueError, match="cone"):
        make_primitive("cone")


# --------------------------------------------------------------------------- scaling and body frame
def test_scale_by_a_number():
    out = body_mesh(make_primitive("sphere"), 2.5)
    assert_allclose(np.linalg.norm(out.vertices, axis=1), 2.5, atol=1e-12)


def test_scale_per_axis():
    out = body_mesh(make_primitive("box"), (0.5, 2.0, 3.0))
    assert_allclose(out.extents, [0.5, 2.0, 3.0])
    out = body_mesh(make_primitive("cylinder"), [1.0, 1.0, 4.0])
    assert_allclose(out.extents, [2.0, 2.0, 4.0])


def test_body_frame_is_centred_at_the_scaled_aabb_and_input_is_untouched():
    mesh = make_primitive("box")
    mesh.apply_translation([5.0, -2.0, 1.0])
    before = mesh.vertices.copy()
    out = body_mesh(mesh, (2.0, 1.0, 3.0))
    assert_allclose(out.bounds, [[-1.0, -0.5, -1.5], [1.0, 0.5, 1.5]], atol=1e-12)
    assert_array_equal(mesh.vertices, before)
    rock = load_mesh(PROJECT_MESHES / "rock.obj")  # its AABB is not centred in the file
    assert np.linalg.norm(rock.bounds.mean(axis=0)) > 1e-2
    assert_allclose(body_mesh(rock, 1.5).bounds.mean(axis=0), 0.0, atol=1e-12)


def test_position_is_where_the_aabb_centre_goes():
    obstacle = _obstacle(make_primitive("capsule"), position=(4.0, 5.0, 6.0), scale=(1, 2, 0.5))
    world = obstacle.world_mesh(0.0)
    assert_allclose(world.bounds.mean(axis=0), [4.0, 5.0, 6.0], atol=1e-12)
    assert_allclose(world.extents, [2.0, 4.0, 1.5], atol=1e-12)


def test_rotation_deg_turns_the_body_about_its_origin():
    # a 2 x 1 x 0.5 box turned 90 deg in yaw: its long side goes from x to y, centre stays
    obstacle = _obstacle(
        make_primitive("box"), position=(10.0, 0.0, 5.0), rotation_deg=(0, 0, 90), scale=(2, 1, 0.5)
    )
    world = obstacle.world_mesh(0.0)
    assert_allclose(world.extents, [1.0, 2.0, 0.5], atol=1e-12)
    assert_allclose(world.bounds.mean(axis=0), [10.0, 0.0, 5.0], atol=1e-12)


def test_rotation_of_an_asymmetric_mesh_is_about_the_body_origin():
    mesh = load_mesh(PROJECT_MESHES / "l_block.glb")
    rotation_deg, position = (30.0, -45.0, 120.0), np.array([1.0, 2.0, 3.0])
    obstacle = _obstacle(mesh, position=position, rotation_deg=rotation_deg)
    r = rotation_from_euler_deg(rotation_deg)
    assert_allclose(obstacle.world_mesh(0.0).vertices, obstacle.mesh.vertices @ r.T + position)
    assert_allclose(obstacle.pose(0.0)[:3, :3], r)
    assert_allclose(obstacle.pose(0.0)[:3, 3], position)
    # to_body inverts the pose
    pts = np.random.default_rng(0).normal(size=(20, 3))
    assert_allclose(obstacle.to_body(pts @ r.T + position, 0.0), pts, atol=1e-12)


# --------------------------------------------------------------------------- mesh files
@pytest.mark.parametrize(
    ("name", "faces", "extents"),
    [
        ("rock.obj", 1280, (1.7, 2.0, 1.3)),
        ("l_block.glb", 20, (1.6, 1.6, 1.0)),
        ("ring.ply", 1536, (2.3, 2.3, 0.5)),
        ("pillar.stl", 24, (0.8, 0.69, 3.0)),
    ],
)
def test_project_meshes_load(name, faces, extents):
    mesh = load_mesh(PROJECT_MESHES / name)
    assert isinstance(mesh, trimesh.Trimesh)
    assert len(mesh.faces) == faces  # meshes/README.md
    assert mesh.is_watertight
    # README quotes metres to two significant figures: within half a unit of the first decimal
    assert_allclose(mesh.extents, extents, atol=0.05)
    assert Path(name).suffix in MESH_SUFFIXES


@pytest.mark.skipif(SHARED_MESHES is None, reason="no ../shared reference data here")
@pytest.mark.parametrize(
    ("name", "watertight"),
    [("bunny.ply", False), ("fandisk.obj", True), ("teapot.stl", False), ("torus.STL", True)],
)
def test_third_party_meshes_load(name, watertight):
    path = SHARED_MESHES / name
    mesh = load_mesh(path)
    assert len(mesh.faces) > 0
    assert mesh.is_watertight == watertight  # as /work/shared/data/README.md says
    obstacle = _obstacle(mesh, scale=1.0 / max(mesh.extents))  # STL/PLY carry no units
    assert obstacle.watertight == watertight
    assert obstacle.radius == pytest.approx(
        np.linalg.norm(obstacle.mesh.vertices - obstacle.sphere_center_body, axis=1).max(),
        rel=1e-6,
    )


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".glb"])
def test_a_truncated_mesh_file_is_refused_saying_so(tmp_path, suffix):
    """A mesh file cut short is an error naming the file and what is likely wrong with it,
    with trimesh's own reason after it (on its own, "PLY is unexpected length!" or "could
    not be read to its end" names no file and no cause)."""
    whole, cut = tmp_path / f"whole{suffix}", tmp_path / f"cut{suffix}"
    trimesh.creation.icosphere(subdivisions=3).export(whole)
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError) as refused:
        load_mesh(cut)
    message = str(refused.value)
    assert message.startswith(f"{cut}: cannot read mesh: truncated, corrupt or not a {suffix}")
    assert "(trimesh: ValueError: " in message


def test_multi_part_scene_is_merged_into_one_mesh(tmp_path):
    left = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    right = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    right.apply_translation([3.0, 0.0, 0.0])
    path = tmp_path / "two_boxes.glb"
    trimesh.Scene([left, right]).export(path)
    mesh = load_mesh(path)
    assert isinstance(mesh, trimesh.Trimesh)
    assert len(mesh.faces) == 24
    assert_allclose(mesh.extents, [4.0, 1.0, 1.0])


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("empty.obj", b""),
        ("empty.stl", b""),
        ("empty.ply", b""),
        ("empty.glb", b""),
        ("garbage.obj", None),
        ("garbage.stl", None),
        ("garbage.ply", None),
        ("garbage.glb", None),
        ("points_only.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
    ],
)
def test_bad_mesh_files_raise_input_error_naming_the_file(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(np.random.default_rng(1).bytes(400) if content is None else content)
    with pytest.raises(InputError) as info:
        load_mesh(path)
    assert info.value.file == str(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)  # one line for the CLI


def test_missing_mesh_file_raises_input_error_naming_the_file(tmp_path):
    path = tmp_path / "nowhere" / "rock.obj"
    with pytest.raises(InputError, match="not found") as info:
        load_mesh(path)
    assert info.value.file == str(path)
    with pytest.raises(InputError):
        load_mesh(tmp_path)  # a directory is not a mesh file


# --------------------------------------------------------------------------- motion models
def _central_difference(motion, t, h):
    return (motion.position(t + h) - motion.position(t - h)) / (2.0 * h)


def test_static():
    motion = Static(np.array([1.0, 2.0, 3.0]))
    assert_array_equal(motion.position(7.5), [1.0, 2.0, 3.0])
    assert_array_equal(motion.velocity(7.5), np.zeros(3))
    assert motion.max_speed == 0.0


def test_constant_velocity():
    motion = ConstantVelocity(np.array([1.0, 0.0, 5.0]), np.array([0.0, 0.3, -0.4]))
    assert_allclose(motion.position(10.0), [1.0, 3.0, 1.0])
    assert_array_equal(motion.velocity(3.0), [0.0, 0.3, -0.4])
    assert motion.max_speed == pytest.approx(0.5)
    assert_allclose(_central_difference(motion, 2.0, 1e-3), motion.velocity(2.0), atol=1e-12)


def test_oscillation_positions_velocities_and_top_speed():
    amplitude, period, phase = np.array([1.0, -2.0, 0.5]), 8.0, 0.3
    motion = Oscillation(np.array([0.0, 0.0, 5.0]), amplitude, period, phase)
    w = 2.0 * np.pi / period
    assert_allclose(motion.position(0.0), [0.0, 0.0, 5.0] + amplitude * np.sin(phase))
    assert_allclose(motion.position(period), motion.position(0.0), atol=1e-12)
    # central difference error <= h^2 |p'''| / 6 plus round-off eps |p| / h
    h = 1e-4
    atol = h**2 * np.linalg.norm(amplitude) * w**3 / 6 + 8 * EPS * 10.0 / h
    ts = np.linspace(0.0, 2 * period, 97)
    speeds = []
    for t in ts:
        assert_allclose(_central_difference(motion, t, h), motion.velocity(t), atol=atol)
        speeds.append(np.linalg.norm(motion.velocity(t)))
    assert max(speeds) <= motion.max_speed * (1 + 1e-12)
    assert motion.max_speed == pytest.approx(np.linalg.norm(amplitude) * w)
    # attained where the sine crosses zero
    assert np.linalg.norm(motion.velocity(-phase / w)) == pytest.approx(motion.max_speed)


def test_waypoints_without_loop_stop_at_the_last_point():
    start = np.array([0.0, 0.0, 0.0])
    points = np.array([[3.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    motion = Waypoints(start, points, speed=0.5)
    assert motion.max_speed == 0.5
    assert_allclose(motion.position(0.0), start)
    assert_allclose(motion.position(2.0), [1.0, 0.0, 0.0])
    assert_allclose(motion.position(6.0), [3.0, 0.0, 0.0])  # first corner at 3 m / 0.5 m/s
    assert_allclose(motion.position(10.0), [3.0, 2.0, 0.0])
    assert_allclose(motion.position(14.0), [3.0, 4.0, 0.0])  # arrives after 7 m
    assert_allclose(motion.position(100.0), [3.0, 4.0, 0.0])  # and stays
    assert_allclose(motion.velocity(2.0), [0.5, 0.0, 0.0])
    assert_allclose(motion.velocity(10.0), [0.0, 0.5, 0.0])
    assert_array_equal(motion.velocity(100.0), np.zeros(3))


def test_waypoints_with_loop_return_to_the_start_and_repeat():
    start = np.array([0.0, 0.0, 1.0])
    points = np.array([[3.0, 0.0, 1.0], [3.0, 4.0, 1.0]])
    motion = Waypoints(start, points, speed=1.0, loop=True)
    lap = 3.0 + 4.0 + 5.0  # back along the hypotenuse
    assert_allclose(motion.position(lap - 2.5), [1.5, 2.0, 1.0])  # halfway home
    assert_allclose(motion.velocity(lap - 2.5), [-0.6, -0.8, 0.0])
    for t in (0.7, 4.2, 9.9):
        assert_allclose(motion.position(t + 3 * lap), motion.position(t), atol=1e-12)


@pytest.mark.parametrize("loop", [False, True])
def test_waypoints_velocity_is_the_derivative_at_constant_speed(loop):
    rng = np.random.default_rng(4)
    start, points = rng.normal(size=3), rng.normal(size=(4, 3)) * 3
    motion = Waypoints(start, points, speed=0.4, loop=loop)
    path = np.vstack([start, points, start] if loop else [start, points])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    h = 1e-4
    ts = rng.uniform(0.0, 1.5 * arc[-1] / 0.4, size=200)
    corners = arc / 0.4
    if loop:
        corners = np.concatenate([corners + k * arc[-1] / 0.4 for k in range(3)])
    for t in ts[np.min(np.abs(ts[:, None] - corners[None]), axis=1) > 2 * h]:
        v = motion.velocity(t)
        # piecewise linear: the central difference is exact up to round-off eps |p| / h
        assert_allclose(_central_difference(motion, t, h), v, atol=64 * EPS * 10.0 / h)
        moving = loop or t < corners[-1]
        assert np.linalg.norm(v) == pytest.approx(0.4 if moving else 0.0)


def test_waypoints_skip_repeated_points():
    start = np.zeros(3)
    motion = Waypoints(start, np.array([[2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0]]), 1.0)
    assert_allclose(motion.position(3.0), [2.0, 1.0, 0.0])
    assert_allclose(motion.velocity(3.0), [0.0, 1.0, 0.0])


# --------------------------------------------------------------------------- the obstacle
def test_covering_sphere_is_the_minimum_bounding_sphere_and_moves_with_the_body():
    motion = ConstantVelocity(np.array([2.0, 0.0, 1.0]), np.array([0.1, -0.2, 0.3]))
    obstacle = _obstacle(
        load_mesh(PROJECT_MESHES / "l_block.glb"), rotation_deg=(10, 20, 30), motion=motion
    )
    assert obstacle.radius == obstacle.min_sphere_radius
    for t in (0.0, 3.0, 12.5):
        world = obstacle.world_mesh(t).vertices
        gaps = np.linalg.norm(world - obstacle.sphere_center(t), axis=1)
        assert gaps.max() <= obstacle.radius
        assert gaps.max() == pytest.approx(obstacle.radius, rel=1e-6)  # touched: minimal
        assert_allclose(obstacle.translation(t), motion.position(t))


def test_sphere_radius_can_grow_but_not_shrink():
    mesh = make_primitive("box")
    assert _obstacle(mesh, sphere_radius=2.0).radius == 2.0
    with pytest.raises(InputError) as info:
        _obstacle(mesh, name="crate", sphere_radius=0.5)  # the box needs sqrt(3)/2
    assert info.value.field == "crate.sphere_radius"


def test_contains_inside_a_closed_mesh_only():
    closed = _obstacle(make_primitive("sphere"), position=(0.0, 0.0, 5.0))
    assert_array_equal(closed.contains([[0, 0, 5], [0, 0, 5.9], [0, 0, 6.1]], 0.0), [1, 1, 0])
    box = make_primitive("box")
    open_box = trimesh.Trimesh(box.vertices, box.faces[2:])  # two triangles removed
    obstacle = _obstacle(open_box)
    assert not obstacle.watertight
    assert_array_equal(obstacle.contains([[0.0, 0.0, 0.0]], 0.0), [False])


def test_bvhs_are_built_once():
    obstacle = _obstacle(make_primitive("sphere"))
    assert obstacle.raycasting_scene is obstacle.raycasting_scene
    assert obstacle.fcl_geometry is obstacle.fcl_geometry


# --------------------------------------------------------------------------- the set
def test_obstacle_set_batches():
    a = _obstacle(make_primitive("sphere"), scale=2.0, name="a")
    b = _obstacle(
        make_primitive("box"),
        name="b",
        motion=ConstantVelocity(np.array([5.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])),
    )
    obstacles = ObstacleSet([a, b])
    assert len(obstacles) == 2
    assert obstacles[1] is b
    assert [o.name for o in obstacles] == ["a", "b"]
    assert_allclose(obstacles.radii, [2.0, np.sqrt(3.0) / 2], rtol=1e-8)
    assert_allclose(obstacles.sphere_centers(2.0), [[0, 0, 0], [5, 2, 0]], atol=1e-9)
    assert_allclose(obstacles.velocities(2.0), [[0, 0, 0], [0, 1, 0]])
    assert len(obstacles.world_meshes(0.0)) == 2


def test_empty_obstacle_set_has_empty_arrays():
    empty = ObstacleSet([])
    assert len(empty) == 0
    assert empty.sphere_centers(0.0).shape == (0, 3)
    assert empty.velocities(0.0).shape == (0, 3)
    assert empty.radii.shape == (0,)


# --------------------------------------------------------------------------- hostile meshes
def _obj(path: Path, vertices, faces) -> Path:
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_vertices_are_refused_before_trimesh_drops_their_faces(tmp_path, bad):
    """trimesh's processing dropped the faces on NaN vertices, so a closed box silently
    lost its inside and the non-finite check never fired (issue 11)."""
    box = trimesh.creation.box()
    vertices = box.vertices.copy()
    vertices[3, 1] = bad
    path = _obj(tmp_path / "box.obj", vertices, box.faces)
    with pytest.raises(InputError, match=r"box\.obj: 1 of 8 vertices are not finite"):
        load_mesh(path)
    assert len(trimesh.load(path, force="mesh", process=True).faces) < 12  # what it hid


def test_faces_on_missing_vertices_are_refused(tmp_path):
    path = tmp_path / "broken.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n")
    with pytest.raises(InputError):
        load_mesh(path)


@pytest.mark.parametrize(
    ("vertices", "faces", "scale", "field", "words"),
    [([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], 1.0, "mesh", "all 1 triangles are"),
     ([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 1e-14, 0]], [[0, 1, 2], [1, 2, 3]], 1.0, "mesh",
      "needle-thin"),
     ([[0, 0, 0], [0, 0, 0], [0, 0, 0]], [[0, 1, 2]], 1.0, "scale", "0 m across"),
     (None, None, 1e-300, "scale", "m across; it must be 1e-06 to 1e+06 m"),
     (None, None, 1e300, "scale", "reaches 1e+300 m"),
     (None, None, [1.0, 1e-300, 1e-300], "scale", "squashes the mesh by more than 1e+09"),
     (None, None, [5e-324, 0.4, 0.5], "scale", "squashes the mesh"),
     ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2], [1, 2, 3]], [1, 1e-12, 1e-12],
      "scale", "squashes"),
     ([[0, 0, 0], [1, 0, 0], [0, 1e-6, 0]], [[0, 1, 2]], [1, 1e-5, 1], "scale",
      "needle-thin after scaling"),
     ([[1e300, 0, 0], [1e300, 1, 0], [1e300, 0, 1]], [[0, 1, 2]], 1.0, "scale",
      "from its file's origin")],
)  # fmt: skip
def test_degenerate_meshes_say_what_is_wrong(vertices, faces, scale, field, words):
    """Zero-area faces only, needles, ``scale: 1e-300`` and far-away meshes were reported
    as "uav.start: inside or touching obstacle" (issue 11)."""
    mesh = (
        make_primitive("sphere")
        if vertices is None
        else trimesh.Trimesh(vertices, faces, process=False)
    )
    with pytest.raises(InputError) as info:
        body_mesh(mesh, scale)
    assert info.value.field == field
    assert words in info.value.reason


def test_a_flat_plate_is_a_valid_obstacle():
    plate = body_mesh(make_primitive("box"), [4.0, 4.0, 1e-6])  # a wall of 1 µm
    assert_allclose(plate.extents, [4.0, 4.0, 1e-6])
    box = trimesh.creation.box()
    squashed = trimesh.Trimesh(box.vertices * [1.0, 1.0, 0.0], box.faces, process=False)
    assert squashed.is_watertight  # closed, of no volume: trimesh's normal fix divides by 0
    with np.errstate(all="raise"):
        assert_allclose(body_mesh(squashed, 1.0).extents, [1.0, 1.0, 0.0])


def test_a_mesh_with_some_degenerate_faces_is_kept():
    box = trimesh.creation.box()
    faces = np.vstack([box.faces, [[0, 0, 1]]])  # one collapsed triangle among good ones
    mesh = trimesh.Trimesh(box.vertices, faces, process=False)
    assert len(body_mesh(mesh, 1.0).faces) == 13


# --------------------------------------------------------------------------- covering sphere
def _shared_meshes() -> dict[str, trimesh.Trimesh]:
    if SHARED_MESHES is None:
        return {}
    return {
        path.name: load_mesh(path)
        for path in sorted(SHARED_MESHES.iterdir())
        if path.suffix.lower() in MESH_SUFFIXES
    }


# the primitives, the project's meshes, an ellipsoid and a noisy sphere of 2,562 vertices
# and the meshes in ../shared/data (README "Limits" measures up to 41k vertices)
SPHERE_CASES = covering_sphere_cases(4, extra=_shared_meshes())


@pytest.mark.parametrize("name", list(SPHERE_CASES))
def test_core_set_sphere_is_the_minimum_sphere(name):
    """Cross-check: the core-set iteration used above the exact size against trimesh's
    exact minimum sphere."""
    points = np.asarray(SPHERE_CASES[name].vertices)
    found = compare_covering_spheres(points, name=name)
    assert found.exact_radius is not None and found.exact_center is not None
    covered = np.linalg.norm(points - found.core_center, axis=1).max()
    assert covered <= found.core_radius * (1 + 1e-12)  # covers
    assert found.core_radius <= found.exact_radius * (1 + 1e-9)  # and is no larger than the minimum
    assert_allclose(found.core_center, found.exact_center, atol=1e-6 * found.exact_radius)


@pytest.mark.slow
def test_bounding_sphere_of_a_million_triangles_is_fast():
    """``minimum_nsphere`` took 35 s on a 1.3 M-triangle mesh (issue 11)."""
    import time

    from vcnav_perception.world.obstacles import bounding_sphere

    big = ellipsoid_mesh(8)  # 1,310,720 triangles
    t0 = time.perf_counter()
    center, radius = bounding_sphere(big.vertices)
    assert time.perf_counter() - t0 < 10.0
    assert radius == pytest.approx(2.0, rel=1e-9)  # the ellipsoid's half major axis
    assert_allclose(center, 0.0, atol=1e-9)


def test_mesh_face_limit(tmp_path, monkeypatch):
    from vcnav_perception._shared.limits import Limits
    from vcnav_perception.world import obstacles

    monkeypatch.setattr(obstacles, "LIMITS", Limits(mesh_faces=10))
    with pytest.raises(InputError, match=r"rock\.obj: faces: \d+ triangles exceed the limit of 10"):
        load_mesh(PROJECT_MESHES / "rock.obj")
