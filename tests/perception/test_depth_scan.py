"""Cone scans from depth images (vcnav_perception/perception/depth.py) and depth files
(vcnav_perception/camera/depth_io.py): analytic cases, the exact arc test against brute force,
agreement with the ``rays`` and ``spheres`` backends, bad input, and real recorded frames."""

from __future__ import annotations

import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh
from helpers import ray_sphere_depth, shared_depth
from hostile import png
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

import vcnav_perception.perception.depth as depth_module
from vcnav_perception._shared._open3d import open3d
from vcnav_perception._shared.errors import InputError
from vcnav_perception.camera.depth_io import read_depth, write_depth_png
from vcnav_perception.camera.pinhole import PinholeCamera, camera_pose
from vcnav_perception.camera.rendering import render_depth
from vcnav_perception.perception.arcs import blocked_by_points
from vcnav_perception.perception.depth import DepthPerception, scan_depth
from vcnav_perception.perception.rays import RayPerception
from vcnav_perception.perception.spheres import SpherePerception
from vcnav_perception.vision.cones import VisionCones, cone_frame
from vcnav_perception.vision.scan import ConeScan
from vcnav_perception.world.geometry import segment_point_distance, swept_sphere_contact
from vcnav_perception.world.kinematics import VehicleState
from vcnav_perception.world.obstacles import (
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Static,
    body_mesh,
    make_primitive,
)

VGA = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
SMALL = PinholeCamera(80, 60, 50.0, 50.0, 39.5, 29.5)
CONES = VisionCones()  # 5, 10, 15, 20 deg, h = 3.5 m, M = 100
RHO = 0.25
#: Depth pixels sample a surface every r / f (1.2 cm at 4 m for f = 337): a scan may
#: disagree with an exact test only for boundaries whose exact clearance is within this.
GRAZING_BAND = 0.03  # m


def _sphere(name: str, center: ArrayLike, radius: float) -> Obstacle:
    mesh = body_mesh(make_primitive("sphere"), radius)
    return Obstacle(name, mesh, Static(np.asarray(center, dtype=np.float64)), np.eye(3))


def _plane_depth(camera: PinholeCamera, normal: ArrayLike, offset: float):
    """Analytic z-depth image of the plane n . X = e (float64), inf where it is behind."""
    denom = camera.pixel_rays @ np.asarray(normal, dtype=np.float64)
    with np.errstate(divide="ignore"):
        z = offset / denom
    return np.where(z > 0, z, np.inf)


def _blocked(scan: ConeScan) -> NDArray[np.bool_]:
    """Measured blocked boundaries (unknown ones are not blocked unless measured)."""
    return scan.known & ~scan.free


# --------------------------------------------------------------------------- analytic
def test_wall_rho_zero_is_the_paper_test() -> None:
    """A wall at z = D: every boundary reads D / cos(theta_c); blocked iff D <= h."""
    h = CONES.height
    for d, expect_blocked in [(h - 1e-4, True), (h + 1e-4, False)]:
        scan = scan_depth(np.full(VGA.shape, d, np.float32), VGA, CONES, clearance=0.0)
        assert scan.known.all()
        np.testing.assert_allclose(
            scan.range,
            np.broadcast_to(d / np.cos(CONES.half_angles)[:, None], CONES.shape),
            rtol=1e-6,
        )
        assert np.all(scan.blocked == expect_blocked)


def test_wall_rho_positive_blocks_through_the_end_cap() -> None:
    """With rho the wall blocks iff D <= h + rho: exactly at the end caps, where the outer
    cone's own sample (D / cos 20 > l + rho) does not block but a neighbouring pixel does."""
    h = CONES.height
    free = scan_depth(np.full(VGA.shape, h + RHO + 1e-4, np.float32), VGA, CONES, clearance=RHO)
    assert free.free.all()
    blocked = scan_depth(np.full(VGA.shape, h + RHO - 0.005, np.float32), VGA, CONES, clearance=RHO)
    assert blocked.blocked.all()
    assert np.all((h + RHO - 0.005) / np.cos(CONES.half_angles[-1]) > CONES.lengths[-1] + RHO)


def test_bilinear_inverse_depth_is_exact_on_a_plane() -> None:
    normal = np.array([0.4, -0.3, 1.0]) / np.linalg.norm([0.4, -0.3, 1.0])
    e = 2.0
    depth = _plane_depth(VGA, normal, e)
    d = CONES.directions(cone_frame([0.0, 0.0, 1.0], [0.0, -1.0, 0.0]))
    exact = e / (d @ normal)
    bilinear = scan_depth(depth, VGA, CONES, clearance=0.0, sampling="bilinear")
    nearest = scan_depth(depth, VGA, CONES, clearance=0.0, sampling="nearest")
    np.testing.assert_allclose(bilinear.range, exact, rtol=1e-10)
    error = np.abs(nearest.range - exact)
    assert 1e-5 < error.max() < 0.02  # within a pixel, but not exact


def test_sphere_ranges_match_ray_sphere_intersections() -> None:
    center, radius = np.array([0.3, -0.2, 2.5]), 1.0
    scan = scan_depth(ray_sphere_depth(VGA, center, radius), VGA, CONES, clearance=0.0)
    d = CONES.directions(scan.frame)
    b = d @ center
    disc = b * b - (center @ center - radius * radius)
    exact = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
    inside = disc > 0.05  # away from the silhouette
    assert inside.sum() > 200
    error = np.abs(scan.range[inside] - exact[inside])
    assert np.median(error) < 1e-5 and error.max() < 1e-3  # interpolation on a curved surface
    assert np.all(np.isinf(scan.range[disc < -0.05]))


def test_scan_frame_is_the_camera_frame() -> None:
    scan = scan_depth(np.full(SMALL.shape, np.inf), SMALL, CONES)
    np.testing.assert_allclose(scan.frame.axis, [0, 0, 1])
    np.testing.assert_allclose(scan.frame.right, [1, 0, 0])  # e1 = image right
    np.testing.assert_allclose(scan.frame.up, [0, -1, 0])  # e2 = image up
    assert scan.free.all() and scan.known.all() and np.all(np.isposinf(scan.range))


def test_off_axis_heading_matches_geometry() -> None:
    """An off-centre heading (the level mount's view of a climbing UAV) reads the boundary
    pixels where they project."""
    heading = np.array([0.1, -0.25, 1.0])
    normal, e = np.array([0.0, 0.0, 1.0]), 3.0
    scan = scan_depth(_plane_depth(VGA, normal, e), VGA, CONES, heading, clearance=0.0)
    d = CONES.directions(scan.frame)
    np.testing.assert_allclose(scan.frame.axis, heading / np.linalg.norm(heading))
    np.testing.assert_allclose(scan.range, e / d[..., 2], rtol=1e-9)


def test_out_of_view_boundaries_are_unknown() -> None:
    narrow = PinholeCamera(64, 48, 150.0, 150.0, 31.5, 23.5)  # ~12 x 9 degrees
    depth = np.full(narrow.shape, 10.0, np.float32)
    blocked_policy = scan_depth(depth, narrow, CONES, clearance=0.0)
    free_policy = scan_depth(depth, narrow, CONES, clearance=0.0, unknown="free")
    assert blocked_policy.known[0].all()  # 5 deg: inside
    assert not blocked_policy.known[-1].any()  # 20 deg: outside
    assert np.all(np.isnan(blocked_policy.range[~blocked_policy.known]))
    np.testing.assert_array_equal(blocked_policy.free, blocked_policy.known)
    assert free_policy.free.all()


def _sample_pixel(cone: int = 0, boundary: int = 0) -> tuple[tuple[int, int], float]:
    """The nearest pixel (v, u) of boundary ``(cone, boundary)`` of CONES looking along the
    optical axis in VGA, and the boundary's ``d_z``."""
    frame = cone_frame([0.0, 0.0, 1.0], [0.0, -1.0, 0.0])
    direction = CONES.directions(frame)[cone, boundary]
    uv, _ = VGA.project(direction)
    return (int(np.floor(uv[1] + 0.5)), int(np.floor(uv[0] + 0.5))), float(direction[2])


def test_invalid_pixels() -> None:
    """NaN and 0 are invalid; bilinear falls back to the nearest pixel next to an invalid
    one; an invalid nearest pixel in a hole is unknown."""
    (v, u), dz = _sample_pixel()
    frame = cone_frame([0.0, 0.0, 1.0], [0.0, -1.0, 0.0])
    uv, _ = VGA.project(CONES.directions(frame)[0, 0])
    for bad in (np.nan, 0.0):
        depth = np.full(VGA.shape, 2.0, np.float32)
        depth[v - 3 : v + 3, u - 2 : u + 4] = bad  # a 6 x 6 hole under the sample
        uv_all, _ = VGA.project(CONES.directions(frame).reshape(-1, 3))
        in_hole = ~(depth[tuple(np.floor(uv_all[:, ::-1] + 0.5).astype(int).T)] > 0.0)
        assert in_hole[0] and 1 < in_hole.sum() < 10
        for sampling in ("bilinear", "nearest"):
            scan = scan_depth(depth, VGA, CONES, clearance=0.0, sampling=sampling)
            assert not scan.known[0, 0] and np.isnan(scan.range[0, 0])
            np.testing.assert_array_equal(~scan.known.ravel(), in_hole)
        # an invalid pixel among the 4 neighbours but not under the nearest pixel: known
        depth = np.full(VGA.shape, 2.0, np.float32)
        other = (
            int(np.floor(uv[1])) + (1 if v == int(np.floor(uv[1])) else 0),
            int(np.floor(uv[0])),
        )
        depth[other] = bad
        scan = scan_depth(depth, VGA, CONES, clearance=0.0)
        assert scan.known.all()
        assert scan.range[0, 0] == pytest.approx(2.0 / dz)


@pytest.mark.parametrize("sampling", ["bilinear", "nearest"])
@pytest.mark.parametrize("bad", [np.nan, 0.0])
def test_an_isolated_dropout_is_read_from_its_nearest_valid_neighbour(sampling, bad) -> None:
    """A lost sample pixel with measured neighbours (not a hole) is known: its range is
    the nearest (smallest z-depth) valid neighbour's over the boundary's ``d_z``; invalid
    neighbours and the farther ones are passed over, ``+inf`` ones are valid no hits."""
    (v, u), dz = _sample_pixel()
    depth = np.full(VGA.shape, 3.0, np.float32)
    depth[v, u] = bad
    depth[v - 1, u + 1] = 2.5
    depth[v + 1, u - 1] = 0.0  # invalid: not a reading
    depth[v, u - 1] = np.nan
    depth[v + 1, u] = np.inf
    depth[v - 2, u] = 0.5  # outside the 3 x 3 neighbourhood: not read
    for rho in (0.0, RHO):
        scan = scan_depth(depth, VGA, CONES, clearance=rho, sampling=sampling)
        assert scan.known.all()
        assert scan.range[0, 0] == pytest.approx(2.5 / dz, rel=1e-6)
    # the neighbours' nearest reading decides the paper's test: 2.5 m blocks a 3.5 m boundary
    scan = scan_depth(depth, VGA, CONES, clearance=0.0, sampling=sampling)
    assert not scan.free[0, 0]
    # all valid neighbours are no hits: a known no hit
    sky = np.full(VGA.shape, np.inf, np.float32)
    sky[v, u] = bad
    scan = scan_depth(sky, VGA, CONES, clearance=0.0, sampling=sampling)
    assert scan.known[0, 0] and scan.free[0, 0] and np.isposinf(scan.range[0, 0])
    # no valid neighbour (a 3 x 3 loss, too small to be a hole): unknown
    depth[v - 1 : v + 2, u - 1 : u + 2] = bad
    scan = scan_depth(depth, VGA, CONES, clearance=0.0, sampling=sampling)
    assert not scan.known[0, 0] and np.isnan(scan.range[0, 0])
    assert scan.known.sum() == scan.known.size - 1


@pytest.mark.parametrize("sampling", ["bilinear", "nearest"])
def test_a_sensors_dropout_leaves_no_boundary_of_a_wall_unknown(sampling: str) -> None:
    """Through ``d435+dropout:0.02`` a wall 5 m ahead (beyond every cone) loses some of the
    boundaries' own pixels; read from their neighbours, every boundary is known and free,
    with the wall's range (the readings of the sensor model's noisy faceted ball)."""
    from vcnav_perception.camera.sensors import parse_sensor

    wall = _sphere("wall", [25.0, 0.0, 0.0], 20.0)  # a near plane: 5 m ahead
    state = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)
    sensor = parse_sensor("d435+dropout:0.02", field="sensor")
    perception = DepthPerception(
        ObstacleSet([wall]), CONES, RHO, VGA, sensor=sensor, rng=3, sampling=sampling
    )
    scan = perception.scan(state, 0.0)
    assert perception.frame is not None and perception.frame.depth is not None
    frame = cone_frame([0.0, 0.0, 1.0], [0.0, -1.0, 0.0])
    uv, _ = VGA.project(CONES.directions(frame).reshape(-1, 3))
    nearest = np.floor(uv[:, ::-1] + 0.5).astype(int).T
    assert np.isnan(perception.frame.depth[tuple(nearest)]).sum() >= 2  # pixels were lost
    assert scan.known.all() and scan.free.all()
    assert np.all((scan.range > 4.5) & (scan.range < 6.0))  # the faceted ball's surface


@pytest.mark.parametrize("density", [0.05, 0.3, 0.6, 0.85])
def test_the_dropout_test_is_the_opening_of_the_whole_image(density: float) -> None:
    """The local hole test of a lost pixel (its 9 x 9 square) is the whole image's
    NEAR_HOLE_PX opening (the notion unknown='near' uses), at the borders too; a lost
    pixel that is no hole reads its nearest valid neighbour, if any."""
    rng = np.random.default_rng(int(density * 100))
    z = rng.uniform(1.0, 4.0, (31, 43)).astype(np.float32)
    lost = rng.random(z.shape) < density
    lost[5:12, 20:27] = True  # one block that surely survives the opening
    z[lost] = np.nan
    holes = depth_module._hole_mask(lost)
    centres = np.flatnonzero(lost)
    read = depth_module._dropout_reading(z, centres, 0.0, np.inf)
    padded = np.pad(z, 1, constant_values=np.nan).astype(np.float64)
    v, u = np.divmod(centres, z.shape[1])
    ring = np.stack([padded[v + dv, u + du] for dv in range(3) for du in range(3)], axis=1)
    valid = ~np.isnan(ring)
    nearest = np.where(valid, ring, np.inf).min(axis=1)
    expected = np.where(holes.ravel()[centres] | ~valid.any(axis=1), np.nan, nearest)
    np.testing.assert_array_equal(read, expected)
    assert holes.any() and (~holes & lost).any()


def test_clean_rendered_frames_scan_as_without_the_dropout_reading(monkeypatch) -> None:
    """On a clean render the dropout reading changes nothing: invalid samples there lie in
    holes (a ball nearer than the minimum range), read as before (unknown)."""
    ball = trimesh.creation.icosphere(3, 0.5).apply_translation([0.3, 0.0, 0.9])
    wall = trimesh.creation.box(extents=(30, 30, 0.1)).apply_translation([0, 0, 3.0])
    depth = render_depth([ball, wall], VGA, np.eye(4))
    calls: list[int] = []
    reading = depth_module._dropout_reading

    def counted(z, centres, lo, hi, *square):
        calls.append(len(centres))
        return reading(z, centres, lo, hi, *square)

    monkeypatch.setattr(depth_module, "_dropout_reading", counted)
    scans = [
        scan_depth(depth, VGA, CONES, clearance=rho, sampling=sampling, min_range=lo)
        for rho in (0.0, RHO)
        for sampling in ("bilinear", "nearest")
        for lo in (0.0, 0.6)
    ]
    assert sum(calls) > 0  # the near ball is lost under min_range 0.6
    monkeypatch.setattr(
        depth_module,
        "_dropout_reading",
        lambda z, centres, lo, hi, *square: np.full(len(centres), np.nan),
    )
    before = [
        scan_depth(depth, VGA, CONES, clearance=rho, sampling=sampling, min_range=lo)
        for rho in (0.0, RHO)
        for sampling in ("bilinear", "nearest")
        for lo in (0.0, 0.6)
    ]
    assert any(not b.known.all() for b in before)
    for a, b in zip(scans, before, strict=True):
        np.testing.assert_array_equal(a.free, b.free)
        np.testing.assert_array_equal(a.known, b.known)
        np.testing.assert_array_equal(a.range, b.range)


def test_measured_neighbours_make_an_unknown_boundary_known_blocked() -> None:
    frame = cone_frame([0.0, 0.0, 1.0], [0.0, -1.0, 0.0])
    uv, _ = VGA.project(CONES.directions(frame)[0, 0])
    u, v = np.floor(uv + 0.5).astype(int)
    depth = np.full(VGA.shape, np.inf, np.float32)
    depth[v - 6 : v + 7, u - 6 : u + 7] = 1.0  # a small object on boundary (0, 0) ...
    depth[v - 3 : v + 3, u - 3 : u + 3] = np.nan  # ... whose own pixel is in a hole
    scan = scan_depth(depth, VGA, CONES, clearance=RHO, unknown="free")
    assert scan.known[0, 0] and not scan.free[0, 0] and np.isnan(scan.range[0, 0])
    rho0 = scan_depth(depth, VGA, CONES, clearance=0.0, unknown="free")
    assert not rho0.known[0, 0] and rho0.free[0, 0]


def test_sensor_limits_in_the_scan() -> None:
    depth = np.full(SMALL.shape, 1.0, np.float32)
    near = scan_depth(depth, SMALL, CONES, clearance=0.0, min_range=1.5)
    assert not near.known.any()  # closer than the sensor sees: invalid
    far = scan_depth(depth, SMALL, CONES, clearance=RHO, max_range=0.9)
    assert far.free.all() and np.all(np.isposinf(far.range))  # beyond range: no hit


def test_rendered_limits_equal_scan_limits() -> None:
    """Clipping in the renderer or in the scan gives the same scan."""
    ball = trimesh.creation.icosphere(3, 0.8).apply_translation([0.4, 0.1, 2.2])
    wall = trimesh.creation.box(extents=(30, 30, 0.1)).apply_translation([0, 0, 3.6])
    raw = render_depth([ball, wall], VGA, np.eye(4))
    clipped = render_depth([ball, wall], VGA, np.eye(4), min_range=1.6, max_range=3.0)
    for rho in (0.0, RHO):
        a = scan_depth(clipped, VGA, CONES, clearance=rho)
        b = scan_depth(raw, VGA, CONES, clearance=rho, min_range=1.6, max_range=3.0)
        np.testing.assert_array_equal(a.free, b.free)
        np.testing.assert_array_equal(a.known, b.known)


def test_clearance_only_adds_blocked_boundaries() -> None:
    ball = trimesh.creation.icosphere(3, 0.5).apply_translation([0.5, 0.2, 2.5])
    depth = render_depth([ball], VGA, np.eye(4))
    previous = np.zeros(CONES.shape, dtype=bool)
    for rho in (0.0, 0.1, 0.25, 0.5):
        blocked = _blocked(scan_depth(depth, VGA, CONES, clearance=rho))
        assert np.all(blocked >= previous)
        previous = blocked
    assert previous.sum() > 50


def test_negative_fy_scans_the_flipped_image() -> None:
    """fy -> -fy with the rows flipped (cy = (H-1)/2) is the same camera."""
    flipped = PinholeCamera(640, 480, 337.0, -337.0, 319.5, 239.5)
    ball = trimesh.creation.icosphere(3, 0.6).apply_translation([0.3, -0.4, 2.4])
    depth = render_depth([ball], VGA, np.eye(4))
    for rho in (0.0, RHO):
        a = scan_depth(depth, VGA, CONES, clearance=rho)
        b = scan_depth(depth[::-1], flipped, CONES, clearance=rho)
        np.testing.assert_array_equal(a.free, b.free)
        np.testing.assert_allclose(a.range, b.range, rtol=1e-6)


# --------------------------------------------------------------------------- the arc test
def _brute_force(points: NDArray[np.float64], cones: VisionCones, frame, rho: float):
    """(N, M) blocked by the segment distance, and (N, M) 'too close to call' (1e-9 m)."""
    dist = segment_point_distance(
        np.zeros(3), cones.directions(frame), cones.lengths[:, None], points
    )
    return np.any(dist <= rho, axis=-1), np.any(np.abs(dist - rho) < 1e-9, axis=-1)


@settings(deadline=None, max_examples=150)
@given(
    seed=st.integers(0, 2**32 - 1),
    boundaries=st.integers(3, 41),
    count=st.integers(1, 4),
    rho=st.floats(0.01, 1.0),
    height=st.floats(0.3, 5.0),
    layout=st.sampled_from(["cloud", "axis", "apex", "end-cap"]),
)
def test_arc_test_matches_brute_force(
    seed: int, boundaries: int, count: int, rho: float, height: float, layout: str
) -> None:
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.choice(np.arange(1, 89), size=count, replace=False)).astype(float)
    cones = VisionCones(half_angles_deg=tuple(angles), height=height, boundaries=boundaries)
    frame = cone_frame(rng.normal(size=3))
    n_points = int(rng.integers(1, 40))
    if layout == "cloud":
        points = rng.normal(size=(n_points, 3)) * rng.uniform(0.2, 2.0 * height)
    elif layout == "axis":  # on and near the cone axis (sin gamma ~ 0)
        points = frame.axis * rng.uniform(0.0, 2.0 * height, (n_points, 1))
        points[::2] += rng.normal(size=points[::2].shape) * 1e-3
    elif layout == "apex":  # around rho from the apex
        points = rng.normal(size=(n_points, 3))
        points *= (
            rng.uniform(0.5 * rho, 3.0 * rho, (n_points, 1))
            / np.linalg.norm(points, axis=1)[:, None]
        )
    else:  # around the end caps of the boundaries
        d = cones.directions(frame).reshape(-1, 3)
        ends = d[rng.integers(0, len(d), n_points)] * np.repeat(cones.lengths, boundaries)[0]
        points = ends + rng.normal(size=(n_points, 3)) * rho
    expected, tie = _brute_force(points, cones, frame, rho)
    got = blocked_by_points(points, cones, frame, rho)
    np.testing.assert_array_equal(got[~tie], expected[~tie])


@pytest.mark.parametrize("boundaries", [7, 8, 99, 100])
def test_arc_test_matches_brute_force_dense(boundaries: int) -> None:
    rng = np.random.default_rng(boundaries)
    cones = VisionCones(boundaries=boundaries)
    frame = cone_frame([1.0, 0.2, -0.1])
    for _ in range(20):
        points = rng.uniform(-4.5, 4.5, size=(200, 3))
        points[:, :] += 2.5 * frame.axis
        expected, tie = _brute_force(points, cones, frame, RHO)
        got = blocked_by_points(points, cones, frame, RHO)
        np.testing.assert_array_equal(got[~tie], expected[~tie])


def _random_depth(camera: PinholeCamera, rng: np.random.Generator) -> NDArray[np.float64]:
    """An analytic depth image: a few spheres in front of a tilted plane, with holes."""
    depth = _plane_depth(
        camera, [rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5), 1.0], rng.uniform(2.0, 6.0)
    )
    for _ in range(int(rng.integers(1, 5))):
        center = [rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0), rng.uniform(0.5, 4.0)]
        depth = np.minimum(depth, ray_sphere_depth(camera, center, rng.uniform(0.05, 0.7)))
    depth[rng.random(camera.shape) < 0.02] = np.nan
    return depth


@pytest.mark.parametrize("direct", [True, False], ids=["direct", "tiled"])
def test_scan_depth_matches_brute_force_on_its_pixels(
    direct: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Blocked = some back-projected valid pixel within rho of the segment, or the own
    sample within l + rho; with the tile cull forced on, the answer must not change."""
    monkeypatch.setattr(depth_module, "_DIRECT_PIXELS", 10**9 if direct else 0)
    rng = np.random.default_rng(5)
    cones = VisionCones(boundaries=37)
    for _ in range(12):
        depth = _random_depth(SMALL, rng)
        rho = float(rng.uniform(0.05, 0.6))
        heading = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 1.0])
        scan = scan_depth(depth, SMALL, cones, heading, clearance=rho, unknown="free")
        valid = np.isfinite(depth)
        points = depth[valid, None] * SMALL.pixel_rays[valid]
        expected, tie = _brute_force(points, cones, scan.frame, rho)
        expected |= scan.range <= cones.lengths[:, None] + rho
        np.testing.assert_array_equal(_blocked(scan)[~tie], expected[~tie])


def test_tiled_and_direct_paths_agree_on_vga(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(11)
    for _ in range(4):
        depth = _random_depth(VGA, rng)
        monkeypatch.setattr(depth_module, "_DIRECT_PIXELS", 10**9)
        direct = scan_depth(depth, VGA, CONES, clearance=RHO)
        monkeypatch.setattr(depth_module, "_DIRECT_PIXELS", 0)
        tiled = scan_depth(depth, VGA, CONES, clearance=RHO)
        np.testing.assert_array_equal(direct.free, tiled.free)


# --------------------------------------------------------------------------- 16-bit integers
def _millimetres(raw: NDArray[np.uint16]) -> NDArray[np.float32]:
    """A reader's conversion: mm, 0 = no return, 65535 a hole, below 0.1 m unknown."""
    from vcnav_perception.camera.depth_io import depth_from_raw

    z = depth_from_raw(raw, 1000.0, zero="far", invalid=65535)
    z[z < 0.1] = np.nan
    return z


@pytest.mark.parametrize("limits", [(0.0, np.inf), (0.3, 3.0)], ids=["open", "limited"])
def test_pixels_in_reach_found_on_integers_are_those_in_metres(limits) -> None:
    """The raw thresholds of reach select exactly the pixels (and ranges) the test in
    metres selects, on an image whose values sit on and around every pixel's threshold."""
    from vcnav_perception.camera.depth_io import DepthTable, RawDepth

    rng = np.random.default_rng(3)
    camera = PinholeCamera(96, 72, 60.0, 60.0, 47.5, 35.5)
    reach = float(CONES.lengths.max()) + RHO
    table = DepthTable.of(_millimetres)
    edge = np.floor(np.minimum(reach / camera.pixel_ray_norms, limits[1]) * 1000.0)
    raw = (edge + rng.integers(-2, 3, camera.shape)).astype(np.uint16)
    odd = rng.random(camera.shape)
    raw[odd < 0.05] = 0
    raw[(odd >= 0.05) & (odd < 0.1)] = 65535
    low = (odd >= 0.1) & (odd < 0.15)  # around the 0.1 m cut and min_range
    raw[low] = rng.integers(1, 400, int(low.sum()))
    image = RawDepth(raw, table)
    cache: dict = {}
    near, idx, ranges = depth_module._in_reach(image, camera, reach, *limits, cache)
    metres = depth_module._in_reach(image.metres(), camera, reach, *limits, None)
    np.testing.assert_array_equal(near, metres[0])
    np.testing.assert_array_equal(idx, metres[1])
    np.testing.assert_array_equal(ranges, metres[2])
    thresholds = next(iter(cache.values()))
    assert thresholds is not None  # the integers were used, not a conversion
    assert np.count_nonzero(raw == thresholds.last) > 100  # values on the thresholds
    assert 0 < idx.size < raw.size


def test_raw_thresholds_of_reach_follow_the_product_where_rounding_differs() -> None:
    """A pixel is in reach when ``z * norm <= reach``; for norms within a few ulp of
    ``reach / z`` that can differ from ``z <= reach / norm``: the thresholds follow the
    product (brute force over every measured value)."""
    from vcnav_perception.camera.depth_io import DepthTable

    rng = np.random.default_rng(4)
    table = DepthTable.of(_millimetres)
    reach, lo, hi = 4.0, 3.9, 4.3
    z = table.metres
    measured = np.flatnonzero((z >= lo) & (z <= hi))
    values = z[measured].astype(np.float64)
    norms = reach / rng.choice(values, 4000) * (1.0 + rng.integers(-3, 4, 4000) * 2.0**-52)
    thresholds = depth_module._RawReach.of(table, norms.reshape(40, 100), reach, lo, hi)
    count = np.count_nonzero(values[None, :] * norms[:, None] <= reach, axis=1)
    np.testing.assert_array_equal(
        thresholds.last.ravel(), np.where(count > 0, measured[count - 1], 0)
    )
    assert thresholds.first == measured[0]
    # found pixel by pixel as a scan asks for them (repeats, in any order): the same
    again = depth_module._RawReach.of(table, norms.reshape(40, 100), reach, lo, hi)
    assert again is not None
    for part in np.array_split(rng.permutation(np.repeat(np.arange(4000), 2)), 7):
        np.testing.assert_array_equal(again.last_at(part), thresholds.last.ravel()[part])
    np.testing.assert_array_equal(again.last, thresholds.last)
    by_quotient = np.searchsorted(values, reach / norms, side="right")
    assert np.count_nonzero(by_quotient != count) > 10  # the cases the product decides


def test_raw_samples_and_counts_are_those_of_the_whole_conversion() -> None:
    from vcnav_perception.camera.depth_io import DepthTable, RawDepth

    rng = np.random.default_rng(8)
    table = DepthTable.of(_millimetres)
    np.testing.assert_array_equal(table.unknown_runs, [[1, 99], [65535, 65535]])
    every = rng.permutation(np.arange(65536, dtype=np.uint16)).reshape(128, 512)
    for raw in (every, rng.choice([0, 1, 99, 100, 101, 65534, 65535], (37, 53)).astype(np.uint16)):
        image = RawDepth(raw, table)
        whole = _millimetres(raw)
        np.testing.assert_array_equal(image.metres(), whole)
        assert image.known_count() == np.count_nonzero(~np.isnan(whole))
        index = rng.integers(0, raw.size, (5, 40))
        np.testing.assert_array_equal(image.at(index), whole.ravel()[index])
    camera = PinholeCamera(53, 37, 40.0, 40.0, 26.0, 18.0)
    for rho in (0.0, RHO):  # scan_depth of the integers is the scan of their metres
        a = scan_depth(image, camera, CONES, clearance=rho)
        b = scan_depth(image.metres(), camera, CONES, clearance=rho)
        np.testing.assert_array_equal(a.free, b.free)
        np.testing.assert_array_equal(a.range, b.range)


def _assert_same_scan(a, b, cones, rho, seen):
    """Scans ``a`` and ``b`` equal bit for bit; counts in ``seen`` the free boundaries and
    those whose own sample is clear but the neighbourhood test blocks (what the comparison
    exercised)."""
    np.testing.assert_array_equal(a.free, b.free)
    np.testing.assert_array_equal(a.known, b.known)
    np.testing.assert_array_equal(a.range, b.range)
    own = b.known & (b.range > cones.lengths[:, None] + rho)
    seen["free"] += int(np.count_nonzero(b.free & b.known))
    seen["by_neighbours"] += int(np.count_nonzero(own & ~b.free))


def _room_millimetres(
    camera: PinholeCamera, rng: np.random.Generator, wall: float = 1.5, boxes: int = 5
) -> NDArray[np.uint16]:
    """A room-like 16-bit image (mm): a slanted wall ``wall`` to ``wall + 4.5`` m away,
    fewer than ``boxes`` boxes 0.4-2.5 m away, holes (0 and 65535) and speckle below
    0.1 m."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    z = wall + 4.5 * u / camera.width + rng.normal(0.0, 0.01, camera.shape)
    for _ in range(int(rng.integers(1, boxes))):
        cu, cv = rng.integers(0, camera.width), rng.integers(0, camera.height)
        half = rng.integers(3, max(4, camera.width // (5 * (6 - boxes))))
        box = (abs(u - cu) < half) & (abs(v - cv) < half)
        z[box] = rng.uniform(0.4, 2.5)
    raw = np.round(z * 1000.0).astype(np.uint16)
    odd = rng.random(camera.shape)
    raw[odd < 0.03] = 0
    raw[(odd >= 0.03) & (odd < 0.08)] = 65535
    raw[(odd >= 0.08) & (odd < 0.09)] = 50
    return raw


def test_scanner_tiles_of_integers_give_the_scan_of_their_metres(monkeypatch) -> None:
    """A DepthScanner reads the rho-neighbourhood of a 16-bit frame tile by tile
    (bounds on the integers, only the tiles that may block read); the scans are those of
    the frame's metres bit for bit, on room-like images of sizes that are and are not
    multiples of the tiles, at several clearances, headings and limits."""
    from vcnav_perception.camera.depth_io import DepthTable, RawDepth
    from vcnav_perception.perception.depth import DepthScanner

    calls: list[int] = []
    tiled = depth_module._raw_tiles_blocked
    monkeypatch.setattr(depth_module, "_raw_tiles_blocked", lambda *a: calls.append(1) or tiled(*a))
    rng = np.random.default_rng(11)
    table = DepthTable.of(_millimetres)
    cameras = (PinholeCamera(160, 120, 110.0, 110.0, 79.5, 59.5), SMALL,
               PinholeCamera(101, 67, 70.0, 72.0, 50.0, 33.0))  # fmt: skip
    seen = {"free": 0, "by_neighbours": 0, "all_blocked": 0}
    for camera in cameras:
        scanner = DepthScanner(camera, CONES)
        for rho, limits, heading in [
            (RHO, (0.0, np.inf), (0.0, 0.0, 1.0)),
            (0.1, (0.3, 4.0), (0.2, -0.1, 1.0)),
            (0.6, (0.0, np.inf), (-0.3, 0.2, 1.0)),
        ]:
            for n in range(4):  # the last: a far wall, one small box (few tiles in reach)
                raw = _room_millimetres(camera, rng, *((9.0, 2) if n == 3 else ()))
                image = RawDepth(raw, table)
                a = scanner.scan(image, heading, rho, min_range=limits[0], max_range=limits[1])
                b = scan_depth(image.metres(), camera, CONES, heading, rho,
                               min_range=limits[0], max_range=limits[1])  # fmt: skip
                _assert_same_scan(a, b, CONES, rho, seen)
                seen["all_blocked"] += int(not b.free.any())
    assert calls  # the tile path was taken
    assert all(n > 0 for n in seen.values()), seen


# --------------------------------------------------------------------------- vs rays, spheres
def _segment_clearance(meshes: list[trimesh.Trimesh], start, directions, lengths, rho: float):
    """Exact clearance ``min_x sd(x) - rho`` of segments (B) to the mesh surfaces, by Open3D's
    signed distance (negative inside) on 1 mm samples along each segment."""
    o3d = open3d()
    scenes = []
    for m in meshes:
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(
            o3d.core.Tensor(m.vertices.astype(np.float32)),
            o3d.core.Tensor(m.faces.astype(np.uint32)),
        )
        scenes.append(scene)
    out = []
    for d, length in zip(directions, lengths, strict=True):
        s = np.linspace(0.0, length, int(length / 1e-3) + 1)
        pts = (np.asarray(start) + s[:, None] * d).astype(np.float32)
        sd = min(
            float(sc.compute_signed_distance(o3d.core.Tensor(pts)).numpy().min()) for sc in scenes
        )
        out.append(sd - rho)
    return np.array(out)


def _sphere_clearance(obstacles: ObstacleSet, start, directions, lengths, rho: float):
    """Exact clearance of segments (B) to the covering spheres, m."""
    gaps = segment_point_distance(start, directions, lengths, obstacles.sphere_centers(0.0))
    return np.min(gaps - obstacles.radii, axis=-1) - rho


def _scenes(count: int, seed: int) -> list[ObstacleSet]:
    rng = np.random.default_rng(seed)
    scenes = []
    for _ in range(count):
        balls = [
            _sphere(
                f"b{j}",
                [rng.uniform(1.5, 4.5), rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2)],
                rng.uniform(0.2, 0.6),
            )
            for j in range(4)
        ]
        scenes.append(ObstacleSet(balls))
    return scenes


@pytest.mark.parametrize("rho", [0.0, RHO], ids=["rho0", "rho0.25"])
def test_depth_agrees_with_rays_and_spheres(rho: float) -> None:
    """Static sphere meshes ahead of the UAV: ``depth`` against the exact ``rays`` (FCL
    capsules) and the analytic ``spheres``: disagreements must be grazing, the boundary's
    exact clearance within the band of the threshold. Against the fast ``rays`` bundle
    every disagreement is grazing or one where the bundle itself differs from FCL (it
    misses spheres of radius ~ rho between its ring rays)."""
    state = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)
    total, disagree = 0, {"fcl": 0, "bundle": 0, "spheres": 0}
    worst = {"fcl": 0.0, "bundle": 0.0, "spheres": 0.0}
    for obstacles in _scenes(4, seed=2):
        depth = DepthPerception(obstacles, CONES, rho, VGA).scan(state, 0.0)
        others = {
            "fcl": RayPerception(obstacles, CONES, rho, method="fcl").scan(state, 0.0),
            "bundle": RayPerception(obstacles, CONES, rho).scan(state, 0.0),
            "spheres": SpherePerception(obstacles, CONES, rho).scan(state, 0.0),
        }
        d = CONES.directions(depth.frame)
        np.testing.assert_allclose(d, CONES.directions(others["fcl"].frame), atol=1e-12)
        assert depth.known.all()  # the scenes are in view
        total += depth.free.size
        meshes = obstacles.world_meshes(0.0)
        for name, other in others.items():
            differ = depth.free != other.free
            disagree[name] += int(differ.sum())
            if name == "bundle":
                differ &= other.free == others["fcl"].free  # the bundle's own misses aside
            bad = np.argwhere(differ)
            if not len(bad):
                continue
            dirs, lengths = d[bad[:, 0], bad[:, 1]], CONES.lengths[bad[:, 0]]
            if name == "spheres":
                clearance = _sphere_clearance(obstacles, state.position, dirs, lengths, rho)
            else:
                clearance = _segment_clearance(meshes, state.position, dirs, lengths, rho)
            worst[name] = max(worst[name], float(np.abs(clearance).max()))
    rates = {k: 1.0 - v / total for k, v in disagree.items()}
    # measured: fcl 0.9988 / 1.0, spheres 0.9994 / 0.9981, bundle 0.9988 / 0.9806 (rho 0 / 0.25)
    assert rates["fcl"] >= 0.997 and rates["spheres"] >= 0.996 and rates["bundle"] >= 0.97, rates
    # the bundle over-blocks by up to rho (1 / cos(pi / 8) - 1), 8 % of rho
    band = {"fcl": GRAZING_BAND, "spheres": GRAZING_BAND, "bundle": GRAZING_BAND + 0.09 * rho}
    assert all(worst[k] <= band[k] for k in worst), worst


def test_level_mount_sees_off_centre_cones_and_agrees_with_rays() -> None:
    pitch = np.radians(12.0)
    heading = np.array([np.cos(pitch), 0.0, np.sin(pitch)])
    state = VehicleState.create([0.0, 0.0, 5.0], heading, 1.0)
    obstacles = ObstacleSet(
        [
            _sphere("a", state.position + 2.6 * heading + [0.0, 0.35, 0.1], 0.4),
            _sphere("b", state.position + 3.4 * heading + [0.0, -0.8, -0.2], 0.5),
        ]
    )
    perception = DepthPerception(obstacles, CONES, RHO, VGA, mount="level")
    scan = perception.scan(state, 0.0)
    assert perception.frame is not None
    pose = perception.frame.T_world_cam
    assert pose is not None
    np.testing.assert_allclose(pose[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # horizon level
    uv, _ = VGA.project(pose[:3, :3].T @ heading)
    assert VGA.cy - uv[1] == pytest.approx(VGA.fy * np.tan(pitch))  # cones off-centre
    exact = RayPerception(obstacles, CONES, RHO, method="fcl").scan(state, 0.0)
    np.testing.assert_allclose(scan.frame.axis, exact.frame.axis, atol=1e-12)
    assert scan.known.all()
    bad = np.argwhere(scan.free != exact.free)
    assert 0.1 < exact.blocked.mean() < 0.9
    assert len(bad) <= 0.01 * scan.free.size
    if len(bad):
        d = CONES.directions(scan.frame)[bad[:, 0], bad[:, 1]]
        clearance = _segment_clearance(
            obstacles.world_meshes(0.0), state.position, d, CONES.lengths[bad[:, 0]], RHO
        )
        assert np.abs(clearance).max() <= GRAZING_BAND


def test_depth_follows_moving_obstacles() -> None:
    crossing = Obstacle(
        "crossing",
        body_mesh(make_primitive("box"), [0.6, 0.6, 1.5]),
        ConstantVelocity(np.array([3.0, -2.0, 0.0]), np.array([0.0, 1.0, 0.0])),
        np.eye(3),
    )
    obstacles = ObstacleSet([crossing])
    state = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)
    perception = DepthPerception(obstacles, CONES, RHO, VGA)
    exact = RayPerception(obstacles, CONES, RHO, method="fcl")
    blocked = []
    for t in (0.0, 2.0, 4.0):
        scan = perception.scan(state, t)
        reference = exact.scan(state, t)
        assert np.mean(scan.free == reference.free) >= 0.999  # measured 1.0
        blocked.append(scan.blocked.mean())
    assert blocked[0] == 0.0 and blocked[1] > 0.3 and blocked[2] == 0.0  # it crossed


# --------------------------------------------------------------------------- the backend
def test_depth_perception_follows_the_protocol() -> None:
    obstacles = ObstacleSet([_sphere("a", [3.0, 0.3, 0.0], 1.0)])
    perception = DepthPerception(obstacles, CONES, RHO, VGA)
    assert perception.name == "depth" and perception.cones is CONES and perception.clearance == RHO
    state = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.2, 0.1], 1.0)
    scan = perception.scan(state, 0.0)
    assert set(perception.timings) == {"render", "scan"}
    assert all(v >= 0.0 for v in perception.timings.values())
    frame = perception.frame
    assert frame is not None and frame.depth is not None and frame.T_world_cam is not None
    assert frame.depth.dtype == np.float32 and frame.depth.shape == VGA.shape
    assert frame.camera is VGA and frame.timestamp == 0.0
    np.testing.assert_allclose(frame.T_world_cam, camera_pose(state.position, state.heading))
    world = cone_frame(state.heading)
    for got, want in [
        (scan.frame.axis, world.axis),
        (scan.frame.right, world.right),
        (scan.frame.up, world.up),
    ]:
        np.testing.assert_allclose(got, want, atol=1e-12)
    assert scan.shape == CONES.shape and scan.blocked.any()


def test_vertical_heading_uses_the_world_frame() -> None:
    """Under the vertical fallback the scan's frame is still the world cone frame, so
    boundary k means the same direction for every backend."""
    perception = DepthPerception(ObstacleSet([]), CONES, RHO, VGA)
    state = VehicleState.create([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0)
    scan = perception.scan(state, 0.0)
    world = cone_frame(state.heading)
    np.testing.assert_allclose(CONES.directions(scan.frame), CONES.directions(world), atol=1e-12)
    assert scan.free.all()


def test_depth_noise_is_seeded() -> None:
    obstacles = ObstacleSet([_sphere("a", [3.0, 0.0, 0.0], 1.0)])
    state = VehicleState.create([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)
    with pytest.raises(InputError, match="rng"):
        DepthPerception(obstacles, CONES, RHO, VGA, noise_std=0.01)
    images = []
    for seed in (3, 3, 4):
        p = DepthPerception(obstacles, CONES, RHO, VGA, noise_std=0.01, rng=seed)
        p.scan(state, 0.0)
        assert p.frame is not None and p.frame.depth is not None
        images.append(p.frame.depth)
    clean = DepthPerception(obstacles, CONES, RHO, VGA)
    clean.scan(state, 0.0)
    assert clean.frame is not None and clean.frame.depth is not None
    clean_depth = clean.frame.depth
    np.testing.assert_array_equal(images[0], images[1])
    assert not np.array_equal(images[0], images[2])
    hit = np.isfinite(clean_depth)
    np.testing.assert_array_equal(np.isfinite(images[0]), hit)
    assert np.std(images[0][hit] - clean_depth[hit]) == pytest.approx(0.01, rel=0.05)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("depth", "kwargs", "match"),
    [
        (np.ones((48, 64)), {}, r"depth.*\(60, 80\)"),
        (np.ones((60, 80, 1)), {}, "depth"),
        (np.ones((60, 80), np.uint16), {}, "depth_scale"),
        (np.ones((60, 80), bool), {}, "dtype"),
        (-np.ones((60, 80)), {}, "negative"),
        (np.full((60, 80), -np.inf), {}, "negative"),
        (np.ones((60, 80)), {"heading_cam": (0, 0, 0)}, "heading_cam"),
        (np.ones((60, 80)), {"heading_cam": (0, 0.3, -1)}, "heading_cam.*front"),
        (np.ones((60, 80)), {"heading_cam": (1, 0, 0)}, "heading_cam"),
        (np.ones((60, 80)), {"clearance": -0.1}, "clearance"),
        (np.ones((60, 80)), {"sampling": "cubic"}, "sampling"),
        (np.ones((60, 80)), {"unknown": "maybe"}, "unknown"),
        (np.ones((60, 80)), {"max_range": 0.0}, "max_range"),
        (np.ones((60, 80), np.uint16), {"depth_scale": 0}, "depth_scale"),
        (-np.ones((60, 80), np.int16), {"depth_scale": 1000}, "negative"),
    ],
)
def test_bad_input_is_rejected(
    depth: NDArray[np.generic], kwargs: dict[str, object], match: str
) -> None:
    with pytest.raises(InputError, match=match):
        scan_depth(depth, SMALL, CONES, **kwargs)  # type: ignore[arg-type]


def test_integer_images_need_an_explicit_scale() -> None:
    raw = np.full(SMALL.shape, 10000, np.uint16)
    raw[10, 10] = 0
    scan = scan_depth(raw, SMALL, CONES, clearance=0.0, depth_scale=5000)
    reference = scan_depth(np.where(raw == 0, np.nan, raw / 5000.0), SMALL, CONES, clearance=0.0)
    np.testing.assert_array_equal(scan.free, reference.free)
    np.testing.assert_allclose(scan.range, reference.range)


def test_blocked_by_points_rejects_bad_points() -> None:
    frame = cone_frame([1.0, 0.0, 0.0])
    with pytest.raises(InputError, match="points"):
        blocked_by_points(np.ones((3, 2)), CONES, frame, RHO)
    with pytest.raises(InputError, match="clearance"):
        blocked_by_points(np.ones((3, 3)), CONES, frame, 0.0)


# --------------------------------------------------------------------------- depth files
def test_png_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.2, 13.0, size=(48, 64)).astype(np.float32)
    depth[0, :5] = [np.inf, np.nan, 0.0, 1e-5, 65535 / 5000]
    path = tmp_path / "d.png"
    write_depth_png(path, depth, scale=5000)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert raw is not None and raw.dtype == np.uint16 and raw.shape == depth.shape
    assert raw[0, :5].tolist() == [0, 0, 0, 0, 65535]
    back = read_depth(path, scale=5000)
    assert back.dtype == np.float32
    assert np.all(np.isnan(back[0, :4]))
    ok = np.isfinite(depth) & (depth > 1e-4)
    np.testing.assert_allclose(back[ok], depth[ok], atol=0.5 / 5000 + 1e-6)
    # rewriting the read image is lossless
    write_depth_png(path, back, scale=5000)
    np.testing.assert_array_equal(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), raw)
    assert sorted(os.listdir(tmp_path)) == ["d.png"]  # no temporary file left behind


def test_rendered_frame_round_trip(tmp_path: Path) -> None:
    """A recorded frame scans like the frame itself (quantisation 0.2 mm at scale 5000)."""
    ball = trimesh.creation.icosphere(3, 0.6).apply_translation([0.4, 0.0, 2.5])
    depth = render_depth([ball], VGA, np.eye(4))
    write_depth_png(tmp_path / "f.png", depth, scale=5000)
    back = read_depth(tmp_path / "f.png", scale=5000)
    a = scan_depth(depth, VGA, CONES, clearance=RHO)
    b = scan_depth(back, VGA, CONES, clearance=RHO, unknown="free")  # no-hit came back as NaN
    assert np.mean(a.free == b.free) >= 0.999  # measured 1.0


def test_write_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "d.png"
    with pytest.raises(InputError, match=r"d\.png.*exceed 13\.11 m"):
        write_depth_png(path, np.full((4, 4), 14.0), scale=5000)
    write_depth_png(path, np.full((4, 4), 14.0), scale=5000, out_of_range="invalid")
    assert np.all(cv2.imread(str(path), cv2.IMREAD_UNCHANGED) == 0)
    with pytest.raises(InputError, match="negative"):
        write_depth_png(path, np.full((4, 4), -1.0))
    with pytest.raises(InputError, match="float"):
        write_depth_png(path, np.ones((4, 4), np.uint16))
    with pytest.raises(InputError, match=r"d\.jpg"):
        write_depth_png(tmp_path / "d.jpg", np.ones((4, 4)))
    with pytest.raises(InputError, match="folder"):
        write_depth_png(tmp_path / "missing" / "d.png", np.ones((4, 4)))


def test_read_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.png.*not found"):
        read_depth(tmp_path / "nope.png", scale=5000)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not a png")
    with pytest.raises(InputError, match=r"junk\.png.*decode"):
        read_depth(junk, scale=5000)
    color = tmp_path / "color.png"
    cv2.imwrite(str(color), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match=r"color\.png.*one channel"):
        read_depth(color, scale=1000)
    raw = tmp_path / "raw.png"
    cv2.imwrite(str(raw), np.ones((4, 4), np.uint16))
    with pytest.raises(InputError, match=r"raw\.png.*scale"):
        read_depth(raw)
    with pytest.raises(InputError, match="scale"):
        read_depth(raw, scale=-5)


def test_what_is_not_a_depth_image_is_refused(tmp_path: Path) -> None:
    """An 8-bit, 1-bit or JPEG image was read as millimetres at any scale (issue 11)."""
    from PIL import Image

    cases = {
        "grey8.png": "8-bit PNG: not a depth image",
        "bits1.png": "1-bit PNG: not a depth image",
        "photo.jpg": "JPEG is lossy",
        "grey8.pgm": "8-bit PGM is not a depth image",
        "palette.png": "one channel, got a palette PNG",
        "grey8.tiff": "uint8 image is not a depth image",
        "junk.bmp": "cannot decode: not a PNG, PGM/PNM or TIFF file",
    }
    cv2.imwrite(str(tmp_path / "grey8.png"), np.full((4, 4), 7, np.uint8))
    Image.new("1", (8, 8)).save(tmp_path / "bits1.png")
    cv2.imwrite(str(tmp_path / "photo.jpg"), np.full((4, 4), 7, np.uint8))
    cv2.imwrite(str(tmp_path / "grey8.pgm"), np.full((4, 4), 7, np.uint8))
    Image.new("P", (4, 4)).save(tmp_path / "palette.png")
    cv2.imwrite(str(tmp_path / "grey8.tiff"), np.full((4, 4), 7, np.uint8))
    cv2.imwrite(str(tmp_path / "junk.bmp"), np.full((4, 4), 7, np.uint8))
    for name, words in cases.items():
        with pytest.raises(InputError, match=re.escape(words)) as info:
            read_depth(tmp_path / name, scale=1000)
        assert info.value.file == str(tmp_path / name)


def test_16_bit_pgm_and_integer_tiff_are_depth(tmp_path: Path) -> None:
    raw = np.array([[0, 1000], [65535, 7]], np.uint16)
    for name in ("d.pgm", "d.tiff"):
        assert cv2.imwrite(str(tmp_path / name), raw)
        depth = read_depth(tmp_path / name, scale=1000)
        np.testing.assert_allclose(depth[0, 1], 1.0)
        assert np.isnan(depth[0, 0])


@pytest.mark.parametrize(
    ("scale", "words"),
    [(True, "must be a number, got True"), ("5000", "must be a number, got '5000'"),
     ([5000], "must be a number"), (1e-300, "in [1e-06, 1e+09]"), (float("nan"), "got nan"),
     (float("inf"), "got inf"), (0, "got 0"), (-5, "got -5")],
)  # fmt: skip
def test_odd_scales_are_refused(tmp_path: Path, scale: object, words: str) -> None:
    """``scale=True`` read as 1; odd scales let ValueError/TypeError escape (issue 11)."""
    path = tmp_path / "d.png"
    write_depth_png(path, np.ones((2, 2)), scale=1000)
    with pytest.raises(InputError, match=re.escape(words)):
        read_depth(path, scale=scale)  # type: ignore[arg-type]


@pytest.mark.parametrize("path", [None, 5, b"d.png", ["d.png"]])
def test_paths_that_are_not_paths_are_refused(path: object) -> None:
    with pytest.raises(InputError, match="path must be a str or Path"):
        read_depth(path, scale=1000)  # type: ignore[arg-type]


def test_png_decompression_bomb_is_refused_from_its_header(tmp_path: Path) -> None:
    """A PNG bomb let cv2.error escape (issue 11): 10^10 pixels declared, refused unread."""
    from vcnav_perception._shared.limits import LIMITS

    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(png(100_000, 100_000, 16, 0, b"\0" * 1_000_000))
    assert bomb.stat().st_size < 10_000
    words = f"image size: 10000000000 pixels exceed the limit of {LIMITS.depth_pixels}"
    with pytest.raises(InputError, match=words):
        read_depth(bomb, scale=5000)


def test_broken_images_never_leak_opencv_errors(tmp_path: Path) -> None:
    truncated = tmp_path / "cut.png"
    write_depth_png(truncated, np.ones((64, 64)), scale=1000)
    truncated.write_bytes(truncated.read_bytes()[:60])
    header_only = tmp_path / "header.png"
    header_only.write_bytes(png(64, 64, 16, 0, b"\1\2"))  # too little pixel data
    pgm = tmp_path / "broken.pgm"
    pgm.write_bytes(b"P5\n# nothing\nxx yy\n")
    for path in (truncated, header_only, pgm):
        with pytest.raises(InputError):
            read_depth(path, scale=1000)


def test_float_tiff_is_metres(tmp_path: Path) -> None:
    z = np.array([[1.5, np.inf], [np.nan, 0.0]], np.float32)
    path = tmp_path / "d.tiff"
    assert cv2.imwrite(str(path), z)
    back = read_depth(path)
    assert back[0, 0] == pytest.approx(1.5) and np.isposinf(back[0, 1])
    assert np.isnan(back[1, 0]) and np.isnan(back[1, 1])  # 0 is invalid too
    np.testing.assert_allclose(read_depth(path, scale=1000.0)[0, 0], 1.5e-3)


# --------------------------------------------------------------------------- real frames
SHARED = shared_depth()
needs_shared = pytest.mark.skipif(SHARED is None, reason="../shared/data/depth is not here")

#: (file, scale, intrinsics fx, fy, cx, cy), from shared/data/README.md
REAL_FRAMES = [
    ("tum_single_frames/open3d_TUM_depth.png", 5000, (535.4, 539.2, 320.1, 247.6)),
    ("tum_single_frames/slambook2_ch7_1_depth.png", 5000, (520.9, 521.0, 325.1, 249.7)),
    ("tum_single_frames/slambook2_ch7_2_depth.png", 5000, (520.9, 521.0, 325.1, 249.7)),
    *[
        (f"slambook2_ch5_rgbd/depth/{i}.pgm", 1000, (518.0, 519.0, 325.5, 253.5))
        for i in range(1, 6)
    ],
    *[
        (
            f"synthetic_iclnuim_livingroom_slambook2/depth/{i}.png",
            5000,
            (481.2, -480.0, 319.5, 239.5),
        )
        for i in range(1, 6)
    ],
]


def _read_pgm_big_endian(path: Path) -> NDArray[np.uint16]:
    """An independent reader of a 16-bit binary PGM (P5, big-endian)."""
    data = path.read_bytes()
    fields: list[bytes] = []
    pos = 0
    while len(fields) < 4:
        while data[pos : pos + 1].isspace():
            pos += 1
        end = pos
        while not data[end : end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    width, height, maxval = (int(f) for f in fields[1:])
    assert fields[0] == b"P5" and maxval > 255
    return np.frombuffer(data[pos + 1 : pos + 1 + 2 * width * height], ">u2").reshape(height, width)


@needs_shared
@pytest.mark.parametrize(
    ("name", "scale", "intrinsics"), REAL_FRAMES, ids=[f[0] for f in REAL_FRAMES]
)
def test_real_frames_load_and_scan(name: str, scale: int, intrinsics: tuple[float, ...]) -> None:
    assert SHARED is not None
    path = SHARED / name
    depth = read_depth(path, scale=scale)
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    valid = np.isfinite(depth)
    assert 0.5 < valid.mean() <= 1.0
    assert 0.2 < float(np.median(depth[valid])) < 10.0  # indoor scenes, metres
    if path.suffix == ".pgm":
        np.testing.assert_allclose(
            depth[valid], _read_pgm_big_endian(path)[valid] / scale, rtol=1e-6
        )
    camera = PinholeCamera(640, 480, *intrinsics)
    for rho in (0.0, RHO):
        scan = scan_depth(depth, camera, CONES, clearance=rho)
        own = ~np.isnan(scan.range)  # the boundary's own pixel is valid
        assert np.all(scan.range[own] > 0)
        assert own.mean() > 0.4  # holes make some boundaries unknown, not most
        if rho == 0.0:
            np.testing.assert_array_equal(scan.known, own)
        else:  # a hole on a boundary that measured neighbours block is known blocked
            assert np.all(scan.known >= own) and np.all(scan.blocked[scan.known & ~own])
        free_policy = scan_depth(depth, camera, CONES, clearance=rho, unknown="free")
        np.testing.assert_array_equal(scan.free != free_policy.free, ~scan.known)


@needs_shared
def test_icl_nuim_negative_fy_is_the_flipped_positive_camera() -> None:
    assert SHARED is not None
    depth = read_depth(SHARED / "synthetic_iclnuim_livingroom_slambook2/depth/1.png", scale=5000)
    icl = PinholeCamera(640, 480, 481.2, -480.0, 319.5, 239.5)
    upright = PinholeCamera(640, 480, 481.2, 480.0, 319.5, 239.5)
    a = scan_depth(depth, icl, CONES, clearance=RHO)
    b = scan_depth(depth[::-1], upright, CONES, clearance=RHO)
    np.testing.assert_array_equal(a.free, b.free)
    np.testing.assert_allclose(a.range, b.range, rtol=1e-6)
    assert a.known.all()  # a noise-free render has no holes


@pytest.mark.parametrize("shape", [(1, 1), (3, 1), (4, 1), (5, 1), (1, 4), (2, 3)])
def test_integer_depth_keeps_its_shape_and_values(shape) -> None:
    """Every shape converts alike (OpenCV would take a one-column image for a scalar)."""
    from vcnav_perception.camera.depth_io import depth_from_raw

    raw = np.arange(1, 1 + int(np.prod(shape)), dtype=np.uint16).reshape(shape) * 1000
    raw.flat[0] = 0
    z = depth_from_raw(raw, 1000.0, zero="far")
    assert z.shape == shape and z.dtype == np.float32
    expected = raw.astype(np.float64) / 1000.0
    expected.flat[0] = np.inf
    np.testing.assert_allclose(z, expected, rtol=1e-7)


@pytest.mark.parametrize(
    "region", [(0, 480, 0, 640), (37, 211, 5, 630), (200, 201, 319, 320), (472, 480, 0, 9)]
)
def test_tile_minima_of_a_region_are_those_of_the_whole_image(region):
    """A scan-only frame's ranges are inf outside its window: reducing only the tiles that
    meet the window gives every tile's minimum."""
    from vcnav_perception.perception.tiles import pixel_tiles

    camera = PinholeCamera(640, 480, 337.0, 337.0, 319.5, 239.5)
    tiles = pixel_tiles(camera)
    ranges = np.full(camera.shape, np.inf)
    v0, v1, u0, u1 = region
    rng = np.random.default_rng(v0 + u1)
    inside = rng.uniform(0.3, 9.0, (v1 - v0, u1 - u0))
    inside[rng.random(inside.shape) < 0.3] = np.inf
    ranges[v0:v1, u0:u1] = inside
    whole = np.minimum.reduceat(
        np.minimum.reduceat(ranges, tiles.row_starts, axis=0), tiles.col_starts, axis=1
    ).ravel()
    np.testing.assert_array_equal(depth_module._tile_minima(ranges, tiles, region), whole)
    np.testing.assert_array_equal(depth_module._tile_minima(ranges, tiles, None), whole)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_clear_length_is_the_swept_clearance_over_every_measured_point(seed):
    """The depth scan's clear length (``clear_length=True``) equals the brute-force first
    contact of a sphere of radius ``rho`` swept along each direction against every measured
    point of the image (no tile culled wrongly), ``inf`` past the asked length; and the
    scan blocks a boundary exactly when its clear length (or its own sample) is within it."""
    rng = np.random.default_rng(seed)
    cam = PinholeCamera(48, 36, 30.0, 30.0, 23.5, 17.5)
    cones = VisionCones(half_angles_deg=(5, 15, 25), height=2.5, boundaries=24)
    depth = rng.uniform(0.4, 4.0, cam.shape).astype(np.float32)
    depth[rng.random(cam.shape) < 0.7] = np.inf  # sparse points
    rho = float(rng.uniform(0.05, 0.3))
    scan = scan_depth(depth, cam, cones, clearance=rho, clear_length=True)
    directions = np.vstack([cones.directions(scan.frame).reshape(-1, 3), scan.frame.axis])
    lengths = np.append(np.repeat(cones.lengths, cones.boundaries), cones.lengths[-1])
    points = (depth[..., None] * cam.pixel_rays).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    points = points[np.linalg.norm(points, axis=1) <= cones.max_length + rho]
    brute = swept_sphere_contact(np.zeros(3), directions, points, np.full(len(points), rho))
    brute = brute.min(axis=-1) if len(points) else np.full(len(directions), np.inf)
    expected = np.where(brute <= lengths, brute, np.inf)
    got = scan.clear_length(directions, lengths)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    n, m = cones.shape
    own = np.nan_to_num(scan.range, nan=0.0) <= cones.lengths[:, None] + rho
    by_points = np.isfinite(got[:-1]).reshape(n, m)
    np.testing.assert_array_equal(scan.blocked, own | by_points)
    assert scan_depth(depth, cam, cones, clearance=rho).clear_length is None  # only if asked


@needs_shared
def test_tiled_scan_of_real_integer_frames_is_the_per_pixel_test(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Real 640x480 Kinect frames (slambook2's keyframes, 16-bit millimetres with holes) at
    random headings, clearances, limits and unknown policies: the DepthScanner's tiled
    reading of the integers (culls, sparse passes, arcs of partial pairs only) gives the
    scan of the plain per-pixel test (every pixel in reach of the frame's metres tested
    directly) bit for bit, also with every stage of the tiled reading forced on."""
    from vcnav_perception.camera.depth_io import DepthTable, RawDepth, depth_from_raw
    from vcnav_perception.perception.depth import DepthScanner

    assert SHARED is not None
    frames = sorted((SHARED / "slambook2_ch5_rgbd" / "depth").glob("*.pgm"))
    assert len(frames) == 5
    camera = PinholeCamera(640, 480, 518.0, 519.0, 325.5, 253.5)
    cones = VisionCones(height=1.5)  # scaled to the room, as in the sequence-speed block
    table = DepthTable.of(lambda raw: depth_from_raw(raw, 1000.0, invalid=65535))
    tiled = depth_module._raw_tiles_blocked
    calls: list[int] = []
    monkeypatch.setattr(depth_module, "_raw_tiles_blocked", lambda *a: calls.append(1) or tiled(*a))
    rng = np.random.default_rng(23)
    seen = {"free": 0, "by_neighbours": 0}
    for path in frames:
        image = RawDepth(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), table)
        scanner = DepthScanner(camera, cones)
        for k in range(3):
            heading = (0.0, 0.0, 1.0) if k == 0 else (*rng.uniform(-0.3, 0.3, 2), 1.0)
            rho = RHO if k == 0 else float(rng.uniform(0.05, 0.6))
            lo, hi = (0.0, np.inf) if k < 2 else (0.5, 3.0)
            unknown = ("near", "blocked", "free")[k]
            with monkeypatch.context() as stages:
                if k == 1:  # every stage: the coarse cull first, both sparse passes
                    stages.setattr(depth_module, "_COARSE_FIRST", 0)
                    passes = tuple((0, offsets) for _, offsets in depth_module._SPARSE_PASSES)
                    stages.setattr(depth_module, "_SPARSE_PASSES", passes)
                a = scanner.scan(image, heading, rho, unknown=unknown, min_range=lo, max_range=hi)
            with monkeypatch.context() as direct:  # every pixel in reach, in one exact test
                direct.setattr(depth_module, "_DIRECT_PIXELS", 10**9)
                b = scan_depth(image.metres(), camera, cones, heading, rho, unknown=unknown,
                               min_range=lo, max_range=hi)  # fmt: skip
            _assert_same_scan(a, b, cones, rho, seen)
    assert len(calls) == 3 * len(frames)  # every scan took the tiled path
    assert all(n > 0 for n in seen.values()), seen
