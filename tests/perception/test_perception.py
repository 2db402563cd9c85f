"""Cone-scan perception backends: ``spheres`` (vcnav_perception/perception/spheres.py) and
``rays`` with its ``bundle`` and ``fcl`` methods (vcnav_perception/perception/rays.py), plus
the segment/sphere helpers of vcnav_perception/world/geometry.py they use.

Analytic cases first, then cross-checks between independent computations of the same
boundary test (rays vs spheres on sphere meshes, bundle vs exact FCL capsules on other
meshes), then the cost contracts (far obstacles are never cast against, moving obstacles
never rebuild a BVH).
"""

from __future__ import annotations

import functools

import fcl
import numpy as np
import pytest
from helpers import inner_radius
from numpy.testing import assert_allclose, assert_array_equal
from paths import REPO_ROOT

from vcnav_perception._shared._open3d import open3d
from vcnav_perception.evaluation.agreement import (
    FCL_TOL,
    bundle_agreement,
    bundle_test_meshes,
    random_states_near,
)
from vcnav_perception.perception import rays as rays_module
from vcnav_perception.perception.rays import RayPerception
from vcnav_perception.perception.spheres import SpherePerception
from vcnav_perception.vision.cones import VisionCones, cone_frame
from vcnav_perception.world.geometry import (
    segment_point_distance,
    swept_sphere_contact,
)
from vcnav_perception.world.kinematics import VehicleState
from vcnav_perception.world.obstacles import (
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Oscillation,
    Static,
    body_mesh,
    load_mesh,
    make_primitive,
)

MESHES = REPO_ROOT / "meshes"
CONES = VisionCones()  # DESIGN defaults: h = 3.5 m, 5/10/15/20 deg, M = 100
RHO = 0.25  # m, the default clearance (the UAV radius)
RING_RAYS = 8  # the bundle's default K
RHO_RING = RHO / np.cos(np.pi / RING_RAYS)  # rho' = rho / cos(pi / K)
# Open3D casts in float32: a hit distance is good to a few ulp of the body-frame coordinates,
# which stay below 10 m here; 8 ulp at 10 m bounds it.
F32 = 8 * float(np.finfo(np.float32).eps) * 10.0


def _state(position, heading):
    return VehicleState.create(position, heading, 1.0)


def _obstacle(mesh, position, rotation=None, scale=1.0, name="o", motion=None):
    position = np.asarray(position, dtype=float)
    rotation = np.eye(3) if rotation is None else rotation
    return Obstacle(name, body_mesh(mesh, scale), motion or Static(position), rotation)


class _Untouchable(Obstacle):
    """An obstacle whose BVHs must never be used (a far obstacle costs no query)."""

    @property
    def raycasting_scene(self):
        raise AssertionError(f"{self.name}: ray-casting BVH used")

    @property
    def fcl_geometry(self):
        raise AssertionError(f"{self.name}: FCL BVH used")


# --------------------------------------------------------------------------- geometry helpers
def test_segment_point_distance_analytic():
    origin = np.array([1.0, 1.0, 1.0])
    directions = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    points = np.array([[3.0, 3.0, 1.0], [-2.0, 1.0, 1.0], [10.0, 1.0, 5.0]])
    got = segment_point_distance(origin, directions, np.array([4.0, 4.0]), points)
    assert got.shape == (2, 3)
    # beside the middle, behind the origin, beyond the end
    assert_allclose(got[0], [2.0, 3.0, np.hypot(5.0, 4.0)])
    assert_allclose(got[1], [2.0, 3.0, np.sqrt(81 + 16)])
    # (N, M, 3) directions with (N, 1) lengths broadcast, as the scans use them
    d = CONES.directions(cone_frame([1.0, 0.0, 0.0]))
    out = segment_point_distance(np.zeros(3), d, CONES.lengths[:, None], points)
    assert out.shape == (4, 100, 3)


def test_segment_point_distance_is_accurate_on_the_segment():
    # computed as sqrt(|p - o|^2 - 2 t <d, p - o> + t^2): the square carries about 8 eps
    # |p - o|^2 of round-off, so a point on the segment reads at most sqrt(8 eps) |p - o|
    rng = np.random.default_rng(12)
    for _ in range(500):
        origin = rng.uniform(-100.0, 100.0, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        s = rng.uniform(0.0, 5.0)
        got = segment_point_distance(origin, d[None], np.array([5.0]), (origin + s * d)[None])
        assert got[0, 0] <= np.sqrt(8 * np.finfo(np.float64).eps) * s + 1e-15


def test_swept_sphere_contact_analytic():
    origin = np.zeros(3)
    centers = np.array([[5.0, 0.0, 0.0], [-5.0, 0.0, 0.0], [5.0, 3.0, 0.0], [0.5, 0, 0]])
    radii = np.array([1.0, 1.0, 1.0, 1.0])
    got = swept_sphere_contact(origin, np.array([[1.0, 0.0, 0.0]]), centers, radii)
    # ahead: enters at 4; behind: never; off to the side: misses; around the origin: 0
    assert_allclose(got, [[4.0, np.inf, np.inf, 0.0]])
    tangent = swept_sphere_contact(origin, np.array([1.0, 0.0, 0.0]), [[5.0, 1.0, 0.0]], [1.0])
    assert_allclose(tangent, [5.0])
    assert swept_sphere_contact(origin, np.ones((2, 7, 3)) / np.sqrt(3), centers, radii).shape == (
        2,
        7,
        4,
    )


# --------------------------------------------------------------------------- analytic: spheres
def _on_axis_expectation(distance, radius, rho):
    """Blocked and range of every boundary for a sphere centred on the cone axis."""
    theta = CONES.half_angles[:, None] * np.ones((1, CONES.boundaries))
    along, perp = distance * np.cos(theta), distance * np.sin(theta)
    beyond = along > CONES.lengths[:, None]
    end_gap = np.hypot(perp, along - CONES.lengths[:, None])
    gap = np.where(beyond, end_gap, perp)
    with np.errstate(invalid="ignore"):
        entry = np.where(perp <= radius, along - np.sqrt(radius**2 - perp**2), np.inf)
    return gap <= radius + rho, entry


@pytest.mark.parametrize("rho", [0.0, RHO])
def test_spheres_on_axis_obstacle(rho):
    obstacle = _obstacle(make_primitive("sphere"), [3.0, 0.0, 0.0], scale=0.5)
    scan = SpherePerception(ObstacleSet([obstacle]), CONES, rho).scan(
        _state([0, 0, 0], [1, 0, 0]), 0.0
    )
    blocked, entry = _on_axis_expectation(3.0, obstacle.radius, rho)
    assert_array_equal(scan.blocked, blocked)
    # 3 sin(theta) = 0.26, 0.52, 0.78, 1.03 against R + rho = 0.5 or 0.75
    assert_array_equal(
        scan.blocked.all(axis=1),
        [True, False, False, False] if rho == 0 else [True, True, False, False],
    )
    assert_allclose(scan.range, entry)
    assert scan.known.all()
    assert_allclose(scan.frame.axis, [1.0, 0.0, 0.0])


def test_spheres_far_obstacle_leaves_everything_free():
    obstacle = _obstacle(make_primitive("sphere"), [30.0, 0.0, 0.0])
    perception = SpherePerception(ObstacleSet([obstacle]), CONES, RHO)
    scan = perception.scan(_state([0, 0, 0], [1, 0, 0]), 0.0)
    assert scan.free.all()
    assert np.isposinf(scan.range).all()
    assert set(perception.timings) == {"scan"}
    empty = SpherePerception(ObstacleSet([]), CONES, RHO).scan(_state([0, 0, 0], [1, 0, 0]), 0.0)
    assert empty.free.all() and empty.shape == CONES.shape


def test_spheres_clear_length_ends_where_the_swept_clearance_meets_a_sphere_beside_the_ray():
    """The spheres scan's clear length along a direction: where the segment from the apex
    first comes within ``rho`` of a covering sphere. A sphere of radius 0.5 m whose centre
    is 0.6 m beside the axis, 3 m out: the axis ray misses it (``range`` sees nothing
    there), the clearance test does not: ``s = 3 - sqrt((R + rho)^2 - 0.6^2)``."""
    obstacle = _obstacle(make_primitive("sphere"), [3.0, 0.6, 0.0], scale=0.5)
    scan = SpherePerception(ObstacleSet([obstacle]), CONES, RHO).scan(
        _state([0, 0, 0], [1, 0, 0]), 0.0
    )
    reach = obstacle.radius + RHO
    axis, away = np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, -1.0, 0.0]])
    assert_allclose(scan.clear_length(axis, np.array([5.0])), [3.0 - np.sqrt(reach**2 - 0.36)])
    assert np.isposinf(scan.clear_length(axis, np.array([2.0]))).all()  # beyond the length
    assert np.isposinf(scan.clear_length(away, np.array([5.0]))).all()


# --------------------------------------------------------------------------- analytic: rays
@pytest.mark.parametrize("rho", [0.0, RHO])
def test_rays_on_axis_icosphere_matches_the_true_sphere_within_mesh_deviation(rho):
    obstacle = _obstacle(make_primitive("sphere"), [3.0, 0.0, 0.0], scale=0.5)
    scan = RayPerception(ObstacleSet([obstacle]), CONES, rho).scan(
        _state([0, 0, 0], [1, 0, 0]), 0.0
    )
    blocked, outer = _on_axis_expectation(3.0, obstacle.radius, rho)
    assert_array_equal(scan.blocked, blocked)  # the nearest case is 5 mm from the edge
    # the mesh lies between the inner ball and the covering sphere: so does each hit
    _, inner = _on_axis_expectation(3.0, inner_radius(obstacle), rho)
    hit = np.isfinite(inner)
    assert_array_equal(np.isfinite(scan.range), np.isfinite(outer))
    assert np.all(scan.range[hit] >= outer[hit] - F32)
    assert np.all(scan.range[hit] <= inner[hit] + F32)


def _wall(distance: float) -> Obstacle:
    """A 20 x 20 m slab whose near face is the plane x = distance."""
    return _obstacle(make_primitive("box"), [distance + 0.25, 0.0, 0.0], scale=(0.5, 20.0, 20.0))


def test_rays_wall_ahead_is_hit_at_d_over_cos_theta():
    # every boundary ends on the base plane x = h: a wall at x < h blocks all, beyond h none
    state = _state([0, 0, 0], [1, 0, 0])
    near = RayPerception(ObstacleSet([_wall(3.0)]), CONES, 0.0).scan(state, 0.0)
    assert near.blocked.all()
    expected = 3.0 / np.cos(CONES.half_angles)[:, None] * np.ones((1, 100))
    assert_allclose(near.range, expected, rtol=0, atol=F32)
    far = RayPerception(ObstacleSet([_wall(3.6)]), CONES, 0.0).scan(state, 0.0)
    assert far.free.all()
    # a hit beyond the boundary's reach (l_c + rho) is not measured by this backend
    assert np.all(np.isinf(far.range))


@pytest.mark.parametrize("method", ["bundle", "fcl"])
def test_rays_clearance_reaches_rho_beyond_the_base_and_no_further(method):
    state = _state([0, 0, 0], [1, 0, 0])
    inside = RayPerception(ObstacleSet([_wall(3.5 + 0.5 * RHO)]), CONES, RHO, method=method)
    assert inside.scan(state, 0.0).blocked.all()
    outside = RayPerception(ObstacleSet([_wall(3.5 + 1.05 * RHO)]), CONES, RHO, method=method)
    assert outside.scan(state, 0.0).free.all()


def test_obstacle_beside_the_apex_blocks_every_boundary():
    # a sphere 0.2 m behind the UAV: no boundary ray looks at it, but every segment starts
    # within rho of it (DESIGN: "no obstacle comes within rho of the segment")
    obstacle = _obstacle(make_primitive("sphere"), [-1.2, 0.0, 0.0])
    state = _state([0, 0, 0], [1, 0, 0])
    obstacles = ObstacleSet([obstacle])
    for perception in (
        SpherePerception(obstacles, CONES, RHO),
        RayPerception(obstacles, CONES, RHO),
        RayPerception(obstacles, CONES, RHO, method="fcl"),
    ):
        scan = perception.scan(state, 0.0)
        assert scan.blocked.all(), perception
        assert np.isposinf(scan.range).all()
    assert RayPerception(obstacles, CONES, 0.0).scan(state, 0.0).free.all()  # rho = 0: literal


def test_regression_rho0_apex_inside_a_closed_obstacle_blocks_everything():
    # DESIGN: blocked when an obstacle comes within rho of the segment. The literal one-ray
    # test (first hit within l_c) once left a UAV inside a closed obstacle larger than the
    # cones with every boundary free, because the apex test ran only for rho > 0; fixed in
    # 975d5f8 (the apex test now runs at rho = 0 too). spheres always blocked them.
    obstacle = _obstacle(make_primitive("sphere"), [0.0, 0.0, 0.0], scale=10.0)
    state = _state([0, 0, 0], [1, 0, 0])
    for perception in (
        RayPerception(ObstacleSet([obstacle]), CONES, 0.0),
        SpherePerception(ObstacleSet([obstacle]), CONES, 0.0),
    ):
        assert perception.scan(state, 0.0).blocked.all()


@pytest.mark.parametrize("cone", range(CONES.count))
def test_bundle_end_cap_finds_a_wall_ahead_within_rho_cos_theta(cone):
    # A wall x = h + f rho ahead enters the end cap of every boundary for f < 1 (FCL blocks
    # all). The bundle probes the cap with rays parallel to the boundary; the boundary ray
    # itself, tested to l_c + rho, reaches x = h + rho cos(theta_c): so f < cos(theta_c) must
    # block cone c whatever else the bundle does, and f > 1 must leave everything free.
    state = _state([0, 0, 0], [1, 0, 0])
    f = 0.999 * np.cos(CONES.half_angles[cone])
    wall = ObstacleSet([_wall(CONES.height + f * RHO)])
    assert RayPerception(wall, CONES, RHO, method="fcl").scan(state, 0.0).blocked.all()
    assert RayPerception(wall, CONES, RHO).scan(state, 0.0).blocked[cone].all()
    clear = ObstacleSet([_wall(CONES.height + 1.001 * RHO)])
    for method in ("bundle", "fcl"):
        assert RayPerception(clear, CONES, RHO, method=method).scan(state, 0.0).free.all()


def test_rays_options_are_validated_and_the_ring_is_inflated():
    obstacles = ObstacleSet([])
    with pytest.raises(ValueError, match="method"):
        RayPerception(obstacles, CONES, RHO, method="embree")
    with pytest.raises(ValueError, match="ring_rays"):
        RayPerception(obstacles, CONES, RHO, ring_rays=2)
    assert RayPerception(obstacles, CONES, RHO).ring_radius == pytest.approx(RHO_RING)
    assert RayPerception(obstacles, CONES, RHO, method="fcl").ring_radius == RHO
    scan = RayPerception(obstacles, CONES, RHO).scan(_state([0, 0, 0], [0, 1, 0]), 0.0)
    assert scan.free.all() and scan.known.all()
    assert_allclose(scan.frame.axis, [0.0, 1.0, 0.0])


# --------------------------------------------------------------------------- bundle miss bound
def _segment_distances(points, a, b):
    ab = b - a
    t = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[..., None] * ab), axis=-1)


@functools.cache
def _bundle_ball_miss_depth(r: float, rho: float, k: int) -> float:
    """Upper bound on how deep (into the capsule of radius rho about a boundary segment) a ball
    of radius r can reach while missing the bundle's basic probes: the boundary ray tested to
    l + rho, the outer ring of K parallel rays at rho' = rho / cos(pi / K) tested to l, and
    the apex ball rho. The bundle has more probes (inner rings reaching into the end cap);
    more probes can only find more, so the bound holds for it, if not tightly.

    * Beside the segment (cross-section analysis): the ball's centre at distance D from the
      axis is at most pi / K in azimuth from a ring ray, at distance^2
      D^2 + rho'^2 - 2 D rho' cos(pi/K) = D^2 - 2 D rho + rho'^2 from it, so it misses only if
      D > rho + sqrt(r^2 - rho^2 tan^2(pi/K)): depth r - sqrt(r^2 - rho^2 tan^2(pi/K)).
    * Beyond the end (the end cap, probed only by the boundary ray and the ring's ends): a
      grid over the ball centre's direction (beta from the axis, alpha from the nearest ring
      ray) and distance from the end. A configuration that misses every probe has a grid
      point within h_c (half the grid cell's diagonal) whose probe distances exceed r - h_c
      (distances are 1-Lipschitz), and whose depth is within h_c of it; so the largest depth
      over grid points passing the relaxed test, plus h_c, bounds the true one.

    The segment length is taken as the cone height h, the shortest boundary: longer segments
    only add probe length, which can only find more.
    """
    rho_ring = rho / np.cos(np.pi / k)
    side = r - np.sqrt(max(r**2 - (rho * np.tan(np.pi / k)) ** 2, 0.0))
    length = CONES.height
    axis = np.array([0.0, 0.0, 1.0])
    apex, end = -length * axis, np.zeros(3)
    beta = np.linspace(0.0, np.pi / 2, 181)
    alpha = np.linspace(0.0, np.pi / k, 24)
    gaps = np.linspace(r, r + rho, 81)  # centre distance from the end: depth rho .. 0
    step = np.sqrt(
        (gaps[1] - gaps[0]) ** 2
        + ((r + rho) * (beta[1] - beta[0])) ** 2
        + ((r + rho) * (alpha[1] - alpha[0])) ** 2
    )
    h_c = 0.5 * step
    b, a, g = np.meshgrid(beta, alpha, gaps, indexing="ij")
    centers = g[..., None] * np.stack(
        [np.sin(b) * np.cos(a), np.sin(b) * np.sin(a), np.cos(b)], axis=-1
    )
    nearest = _segment_distances(centers, apex, end + rho * axis)
    nearest = np.minimum(nearest, np.linalg.norm(centers - apex, axis=-1) - rho)
    for j in range(k):
        offset = rho_ring * np.array([np.cos(2 * np.pi * j / k), np.sin(2 * np.pi * j / k), 0.0])
        nearest = np.minimum(nearest, _segment_distances(centers, apex + offset, end + offset))
    missed = nearest > r - h_c
    cap = float(np.max(np.where(missed, r + rho - g, 0.0))) + h_c
    return max(side, cap)


def test_bundle_miss_bound_reduces_to_the_known_limits():
    # A ball inside a flat wall's half-space, touching the wall's plane where the wall is
    # deepest, is missed wherever the wall is; a wall entering the end cap at 45 deg to the
    # axis misses the basic probes by up to rho (1 - cos 45 deg). A bound below that is wrong.
    assert _bundle_ball_miss_depth(1.0, RHO, RING_RAYS) >= RHO * (1 - np.sqrt(0.5))
    assert _bundle_ball_miss_depth(1.0, RHO, RING_RAYS) < RHO


# --------------------------------------------------------------------------- rays vs spheres
def _random_sphere_crowd(rng, scales):
    """1-3 icospheres (random scales) near the cones of a UAV with a random heading, and four
    UAV states around it, each outside every covering sphere."""
    heading = rng.normal(size=3)
    heading /= np.linalg.norm(heading)
    anchor = rng.uniform(-2.0, 2.0, 3)
    obstacles, chosen = [], []
    for i in range(int(rng.integers(1, 4))):
        scale = float(rng.choice(scales))
        chosen.append(scale)
        lateral = rng.normal(size=3)
        lateral -= (lateral @ heading) * heading
        lateral /= np.linalg.norm(lateral)
        center = anchor + rng.uniform(0.5, 4.5) * heading + rng.uniform(0, scale + 1.5) * lateral
        obstacles.append(_obstacle(make_primitive("sphere"), center, scale=scale, name=f"s{i}"))
    obstacles = ObstacleSet(obstacles)
    return obstacles, chosen, random_states_near(obstacles, anchor, heading, rng, 4)


RAYS_VS_SPHERES_SCALES = (0.5, 1.0, 1.5)


def _rays_vs_spheres(rho: float, crowds: int = 100, seed: int = 2024) -> dict:
    """Scan random sphere crowds with both backends; return the agreement and, for every
    disagreeing boundary, its grazing margins (see the test below)."""
    lower = {}
    for scale in RAYS_VS_SPHERES_SCALES:
        probe = _obstacle(make_primitive("sphere"), [0.0, 0.0, 0.0], scale=scale)
        r_in = inner_radius(probe)
        miss = _bundle_ball_miss_depth(r_in, rho, RING_RAYS) if rho > 0 else 0.0
        lower[scale] = -(probe.radius - r_in) - miss - F32
    out = {"agree": 0, "total": 0, "lower": lower, "upper": (RHO_RING - rho) * (rho > 0) + F32}
    out["spheres_only"], out["rays_only"] = [], []  # (g, lower bound) and g per boundary
    rng = np.random.default_rng(seed)
    for _ in range(crowds):
        obstacles, scales, states = _random_sphere_crowd(rng, RAYS_VS_SPHERES_SCALES)
        low = np.array([lower[scale] for scale in scales])
        rays_perception = RayPerception(obstacles, CONES, rho)
        spheres_perception = SpherePerception(obstacles, CONES, rho)
        for state in states:
            rays = rays_perception.scan(state, 0.0)
            spheres = spheres_perception.scan(state, 0.0)
            same = rays.free == spheres.free
            out["agree"] += int(same.sum())
            out["total"] += same.size
            if same.all():
                continue
            d = segment_point_distance(
                state.position,
                CONES.directions(spheres.frame),
                CONES.lengths[:, None],
                obstacles.sphere_centers(0.0),
            )  # (N, M, K)
            g = d - obstacles.radii - rho
            for c, k in np.argwhere(spheres.blocked & rays.free):
                seen = g[c, k] <= 0.0
                out["spheres_only"].extend(zip(g[c, k][seen], low[seen], strict=True))
            for c, k in np.argwhere(rays.blocked & spheres.free):
                out["rays_only"].append(float(g[c, k].min()))
    return out


@pytest.mark.parametrize("rho", [0.0, RHO])
def test_rays_and_spheres_agree_on_sphere_meshes_up_to_grazing_boundaries(rho):
    """Every disagreement must be a grazing boundary: with d the exact distance from the
    segment to the covering-sphere centre and R its radius, g = d - (R + rho) lies in

        [-(R - r_in) - m(r_in) - F32,  (rho' - rho) + F32]

    * R - r_in: the icosphere lies between its inner ball r_in and R, so the mesh can be
      missed where the sphere is touched;
    * m(r_in): how deep a ball can enter the capsule unseen by the bundle
      (:func:`_bundle_ball_miss_depth`; 0 for rho = 0, a single exact ray);
    * rho' - rho: every bundle probe lies within rho' = rho / cos(pi / K) of the segment
      (outer ring at rho', inner rings and the boundary ray hit within rho of it, the apex
      test within rho, ring rays starting inside an obstacle within rho'), so the bundle
      blocks only where the mesh (inside R) comes within rho';
    * F32: Open3D's float32 hits.

    Spheres blocked but rays free: every obstacle the spheres see, they must see grazingly
    (g above its lower bound). Rays blocked but spheres free: some obstacle must be within
    the upper bound.
    """
    stats = _rays_vs_spheres(rho)
    assert stats["total"] == 400 * CONES.boundaries * CONES.count
    assert stats["spheres_only"] or stats["rays_only"]  # the band was put to the test
    for g, low in stats["spheres_only"]:
        assert g >= low, (g, low)
    for g in stats["rays_only"]:
        assert g <= stats["upper"], g
    # measured: 0.99825 at rho = 0, 0.99410 at rho = 0.25 (1.6e5 boundaries)
    assert stats["agree"] / stats["total"] >= (0.995 if rho == 0 else 0.98)


# --------------------------------------------------------------------------- bundle vs fcl
NON_SPHERICAL = bundle_test_meshes()
# Beside the segment the K ring rays see every surface that is flat across the capsule's
# cross-section. A convex edge of dihedral angle psi, running along the segment between two
# neighbouring ring rays (pi / K either side of it), can poke in only while its faces pass
# outside both rays: to a depth rho tan(pi / K) / tan(psi / 2). Every convex edge of these
# meshes has psi >= 90 deg (box and L-block: 90; the tessellated capsule and ring: near 180).
SIDE_MISS_BOUND = RHO * np.tan(np.pi / RING_RAYS) / np.tan(np.radians(45.0))


@pytest.mark.parametrize("name", list(NON_SPHERICAL))
def test_bundle_against_exact_fcl_capsules_on_non_spherical_meshes(name):
    """The bundle's errors against the exact capsule test, measured with FCL distances d from
    each disagreeing boundary's segment to the mesh:

    * over-blocking (bundle blocked, FCL free) is bounded exactly: every probe of the bundle
      lies within rho' of the segment, so rho < d <= rho';
    * false-free (FCL blocked, bundle free): the obstacle enters the capsule unseen by
      rho - d. Beside the segment that depth is bounded by SIDE_MISS_BOUND; at the end cap,
      probed by a few rays only, nothing but rho bounds it (the docstring says so); such
      misses must stay rare.
    """
    stats = bundle_agreement(NON_SPHERICAL[name], name=name, cones=CONES, clearance=RHO)
    assert stats.total == 60 * CONES.boundaries * CONES.count
    assert np.all(stats.over > RHO - FCL_TOL)
    assert np.all(stats.over <= RHO_RING + FCL_TOL)
    # the boundary ray itself saw nothing: the segment does not touch the mesh
    assert np.all(stats.missed > 0.0)
    assert np.all(stats.missed <= RHO + FCL_TOL)
    side = stats.miss_depth[~stats.at_end_cap]
    assert np.all(side <= SIDE_MISS_BOUND + FCL_TOL)
    # measured figures: README "Performance" (python tools/readme.py --check
    # agreement); the thresholds leave room below the measured figures
    assert stats.agreement >= 0.985
    assert stats.false_free_share <= 0.005


# --------------------------------------------------------------------------- cost contracts
@pytest.mark.parametrize(("rho", "method"), [(0.0, "bundle"), (RHO, "bundle"), (RHO, "fcl")])
def test_far_obstacles_are_never_cast_against(monkeypatch, rho, method):
    near = _obstacle(make_primitive("sphere"), [3.0, 0.3, 0.0], scale=0.8, name="near")
    # just out of reach: the covering sphere is 0.3 m beyond l_max + rho'
    reach = CONES.max_length + RHO_RING
    far = [
        _Untouchable(
            "far",
            body_mesh(make_primitive("box"), 2.0),
            Static(np.array([0.0, 0.0, reach + 0.3 + np.sqrt(3)])),
            np.eye(3),
        ),
        _Untouchable(
            "far2",
            body_mesh(make_primitive("sphere"), 1.0),
            Static(np.array([-60.0, 0.0, 0.0])),
            np.eye(3),
        ),
    ]
    cast = []
    real = rays_module.cast_body_rays

    def spy(obstacle, *args, **kwargs):
        cast.append(obstacle.name)
        return real(obstacle, *args, **kwargs)

    monkeypatch.setattr(rays_module, "cast_body_rays", spy)
    perception = RayPerception(ObstacleSet([near, *far]), CONES, rho, method=method)
    rng = np.random.default_rng(3)
    for t in range(5):
        heading = np.array([1.0, 0.0, 0.0]) + rng.normal(scale=0.1, size=3)
        scan = perception.scan(_state([0.0, 0.0, 0.0], heading), float(t))
        assert scan.blocked.any()
    assert set(cast) == {"near"}


def test_moving_obstacles_never_rebuild_a_bvh_and_scans_move_with_them(monkeypatch):
    motion = Oscillation(np.array([3.0, 0.0, 0.0]), np.array([0.0, 1.2, 0.4]), period=7.0)
    rock = load_mesh(MESHES / "rock.obj")
    mover = _obstacle(rock, motion.start, motion=motion, name="mover")
    settings = [(0.0, "bundle"), (RHO, "bundle"), (RHO, "fcl")]
    perceptions = [
        RayPerception(ObstacleSet([mover]), CONES, rho, method=method) for rho, method in settings
    ]
    state = _state([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    times = np.linspace(0.0, 7.0, 15)
    # references first: a static copy placed where the mover is at t, scanned at t = 0
    references = []
    for t in times:
        still = ObstacleSet([_obstacle(rock, motion.position(t), name="still")])
        references.append(
            [RayPerception(still, CONES, rho, method=m).scan(state, 0.0) for rho, m in settings]
        )
    scene, geometry = mover.raycasting_scene, mover.fcl_geometry
    built = []
    o3d = open3d()
    real_scene, real_bvh = o3d.t.geometry.RaycastingScene, fcl.BVHModel
    monkeypatch.setattr(
        o3d.t.geometry, "RaycastingScene", lambda *a: built.append("scene") or real_scene(*a)
    )
    monkeypatch.setattr(fcl, "BVHModel", lambda *a: built.append("bvh") or real_bvh(*a))
    blocked_counts = set()
    for t, expected in zip(times, references, strict=True):
        for perception, static in zip(perceptions, expected, strict=True):
            moving = perception.scan(state, float(t))
            assert_array_equal(moving.free, static.free)
            assert_array_equal(moving.range, static.range)
            blocked_counts.add(int(moving.blocked.sum()))
        assert mover.raycasting_scene is scene
        assert mover.fcl_geometry is geometry
    assert built == []
    assert len(blocked_counts) > 3  # the obstacle really moved through the cones


def test_spheres_scan_moves_with_the_obstacle():
    motion = ConstantVelocity(np.array([4.0, -2.0, 0.0]), np.array([0.0, 0.4, 0.0]))
    mover = _obstacle(make_primitive("capsule"), motion.start, motion=motion, scale=0.6)
    perception = SpherePerception(ObstacleSet([mover]), CONES, RHO)
    state = _state([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    blocked_counts = set()
    for t in np.linspace(0.0, 10.0, 11):
        still = _obstacle(make_primitive("capsule"), motion.position(t), scale=0.6)
        static = SpherePerception(ObstacleSet([still]), CONES, RHO).scan(state, 0.0)
        moving = perception.scan(state, float(t))
        assert_array_equal(moving.free, static.free)
        assert_allclose(moving.range, static.range, rtol=0, atol=1e-12)
        blocked_counts.add(int(moving.blocked.sum()))
    assert len(blocked_counts) > 3
