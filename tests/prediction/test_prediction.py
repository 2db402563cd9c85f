"""The predictive cone test (vcnav_perception/prediction/moving_spheres.py): analytic closest
approach,
the exact test against dense sampling in both directions (the sampling bound), the oracle's
chord bound, agreement with the instantaneous sphere test for static obstacles, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from vcnav_perception._shared.errors import InputError
from vcnav_perception.perception.spheres import SpherePerception
from vcnav_perception.prediction.moving_spheres import (
    MovingSpheres,
    blocked_boundaries,
    first_contact,
    merge_blocked,
    oracle_spheres,
    pieces_blocked,
    segments_blocked,
    spheres_from_tracks,
)
from vcnav_perception.vision.cones import VisionCones, cone_frame
from vcnav_perception.vision.scan import ConeScan
from vcnav_perception.world.kinematics import VehicleState
from vcnav_perception.world.obstacles import (
    ConstantVelocity,
    Obstacle,
    ObstacleSet,
    Oscillation,
    Static,
    Waypoints,
    body_mesh,
    make_primitive,
)

RHO = 0.25
CONES = VisionCones()


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _ball(name, motion, radius=1.0):
    return Obstacle(name, body_mesh(make_primitive("sphere"), radius), motion, np.eye(3))


def _closest_approach(origin, d, length, speed, c, u, r, rho):
    """Blocked by the textbook closest approach of the relative motion: the point and the
    centre move linearly in s, ``rel(s) = (P - c) + s (d - u / V)``; its smallest norm on
    ``[0, l]`` is at ``s* = clip(-rel0 . w / |w|^2, 0, l)``."""
    rel0 = origin - c
    w = d - u / speed
    s_star = np.clip(-(rel0 @ w) / max(w @ w, 1e-300), 0.0, length)
    return np.linalg.norm(rel0 + s_star * w) <= r + rho


def test_crossing_obstacle_blocks_where_it_goes_not_where_it_is():
    """A sphere 3 m ahead and 3 m to the left moving right at 1 m/s meets a UAV flying
    straight ahead at 1 m/s at (3, 0, 0) at t = 3 s: the straight segment of length 4 is
    blocked, the one of length 2 is not (at s = 2 the sphere is still 1.41 m away)."""
    spheres = MovingSpheres.create([[3.0, 3.0, 0.0]], [[0.0, -1.0, 0.0]], [0.5])
    ahead = np.array([[1.0, 0.0, 0.0]])
    assert segments_blocked(np.zeros(3), ahead, 4.0, 1.0, spheres, RHO).tolist() == [True]
    assert segments_blocked(np.zeros(3), ahead, 2.0, 1.0, spheres, RHO).tolist() == [False]
    # toward where the sphere is now: free by the time the UAV gets there
    now = _unit([[1.0, 1.0, 0.0]])
    assert segments_blocked(np.zeros(3), now, 4.0, 1.0, spheres, RHO).tolist() == [False]
    # the instantaneous test (the sphere standing still) blocks that one instead
    frozen = MovingSpheres.create([[3.0, 3.0, 0.0]], [[0.0, 0.0, 0.0]], [0.5])
    assert segments_blocked(np.zeros(3), now, 4.5, 1.0, frozen, RHO).tolist() == [True]


def test_exact_test_matches_analytic_closest_approach():
    rng = np.random.default_rng(3)
    for _ in range(200):
        c = rng.uniform(-5, 5, 3)
        u = rng.uniform(-0.5, 0.5, 3)
        r = rng.uniform(0.2, 1.5)
        d = _unit(rng.normal(size=(20, 3)))
        length = rng.uniform(0.5, 4.0, 20)
        speed = rng.uniform(0.3, 1.2)
        spheres = MovingSpheres.create(c, u, [r])
        got = segments_blocked(np.zeros(3), d, length, speed, spheres, RHO)
        want = [
            _closest_approach(np.zeros(3), d[i], length[i], speed, c, u, r, RHO) for i in range(20)
        ]
        assert got.tolist() == want


def _random_case(
    rng: np.random.Generator, windows: bool
) -> tuple[MovingSpheres, np.ndarray, np.ndarray, float]:
    """1-4 random moving spheres (with random time windows when ``windows``), 40 random
    segments from the origin and a speed: one case of the dense-sampling tests."""
    k = int(rng.integers(1, 5))
    tau0 = rng.choice([0.0, 0.5, 1.5], k) if windows else np.zeros(k)
    tau1 = tau0 + rng.choice([1.0, 2.0, np.inf], k) if windows else np.full(k, np.inf)
    spheres = MovingSpheres.create(
        rng.uniform(-4, 4, (k, 3)),
        rng.uniform(-0.6, 0.6, (k, 3)),
        rng.uniform(0.1, 1.2, k),
        growth=rng.uniform(0.0, 0.3, k),
        tau_start=tau0,
        tau_end=tau1,
    )
    d = _unit(rng.normal(size=(40, 3)))
    length = rng.uniform(1.0, 4.0, 40)
    return spheres, d, length, float(rng.uniform(0.4, 1.2))


@pytest.mark.parametrize("windows", [False, True])
def test_exact_test_against_dense_sampling_both_ways(windows):
    """Sampling can only miss: sampled-blocked implies exact-blocked; and with the radius
    widened by how far the relative point moves between samples (``|d - u/V| ds / 2``, plus
    the growth over half a step) sampling finds every exact block: the sampling bound."""
    rng = np.random.default_rng(11)
    n_samples = 2001
    for _ in range(60):
        spheres, d, length, speed = _random_case(rng, windows)
        exact = segments_blocked(np.zeros(3), d, length, speed, spheres, RHO)

        s = np.linspace(0.0, 1.0, n_samples)[None, :] * length[:, None]  # (B, S)
        tau = (s / speed)[..., None]  # (B, S, 1)
        points = d[:, None, :] * s[..., None]
        centres = spheres.centers + spheres.velocities * tau[..., None]  # (B, S, K, 3)
        reach = spheres.radii + spheres.growth * tau + RHO
        holds = (spheres.tau_start <= tau) & (tau <= spheres.tau_end)
        gap = np.linalg.norm(points[:, :, None, :] - centres, axis=-1)
        sampled = np.any(holds & (gap <= reach), axis=(1, 2))
        assert not np.any(sampled & ~exact)
        if windows:
            continue  # a window can open and close between two samples
        ds = (length / (n_samples - 1))[:, None, None]
        rel_speed = np.linalg.norm(d[:, None, None, :] - spheres.velocities / speed, axis=-1)
        widen = (rel_speed + spheres.growth / speed) * ds / 2
        covered = np.any(holds & (gap <= reach + widen), axis=(1, 2))
        assert not np.any(exact & ~covered)


@pytest.mark.parametrize("windows", [False, True])
def test_pieces_blocked_is_the_one_piece_test_of_every_piece(windows):
    """``pieces_blocked`` (every piece in one pass, the memory rule's test) gives for each
    piece exactly what ``segments_blocked`` gives for that piece alone; both outcomes occur."""
    rng = np.random.default_rng(23)
    fields = ("centers", "velocities", "radii", "growth", "tau_start", "tau_end", "source")
    outcomes = set()
    for _ in range(40):
        spheres, d, length, speed = _random_case(rng, windows)
        origin = rng.uniform(-1.0, 1.0, 3)
        for i in range(5):
            got = pieces_blocked(origin, d[i], float(length[i]), speed, spheres, RHO)
            alone = [
                bool(segments_blocked(
                    origin, d[i : i + 1], float(length[i]), speed,
                    MovingSpheres(*(getattr(spheres, f)[j : j + 1] for f in fields)), RHO,
                )[0])
                for j in range(len(spheres))
            ]  # fmt: skip
            assert got.tolist() == alone
            outcomes.update(alone)
    assert outcomes == {True, False}


def test_static_spheres_match_the_instantaneous_sphere_backend():
    """Zero velocity and growth: the predictive test is the paper's instantaneous test, as
    the ``spheres`` backend computes it (a cross-check of two implementations)."""
    obstacles = ObstacleSet(
        [
            _ball("a", Static(np.array([2.5, 0.6, 5.2])), 0.7),
            _ball("b", Static(np.array([3.0, -1.4, 4.5])), 0.5),
        ]
    )
    state = VehicleState.create([0.0, 0.0, 5.0], [1.0, 0.1, 0.0], 1.0)
    backend = SpherePerception(obstacles, CONES, RHO).scan(state, 0.0)
    spheres = MovingSpheres.create(obstacles.sphere_centers(0.0), np.zeros((2, 3)), obstacles.radii)
    blocked = blocked_boundaries(
        CONES, cone_frame(state.heading), state.position, 0.8, spheres, RHO
    )
    assert 0 < blocked.sum() < blocked.size
    np.testing.assert_array_equal(blocked, ~backend.free)


def test_oracle_linear_motion_is_one_exact_piece():
    motion = ConstantVelocity(np.array([6.0, 2.0, 5.0]), np.array([0.0, -0.4, 0.1]))
    obstacles = ObstacleSet([_ball("o", motion, 0.8), _ball("s", Static(np.array([9.0, 0, 5])))])
    spheres = oracle_spheres(obstacles, 2.0, horizon=5.0)
    assert len(spheres) == 2
    for tau in (0.0, 1.3, 4.0, 9.0):
        centres, radii, holds = spheres.at(tau)
        assert holds.all()
        np.testing.assert_allclose(centres, obstacles.sphere_centers(2.0 + tau), atol=1e-12)
        np.testing.assert_allclose(radii, obstacles.radii)


@pytest.mark.parametrize(
    "motion",
    [
        Oscillation(np.array([5.0, 0.0, 5.0]), np.array([0.0, 1.5, 0.3]), period=6.0),
        Waypoints(np.array([5.0, 0.0, 5.0]), np.array([[6.0, 1.0, 5.0], [4.0, 2.0, 5.5]]), 0.5),
    ],
)
def test_oracle_chords_cover_the_true_sphere(motion):
    """For non-linear motion, at every look-ahead time some piece's sphere holds the true
    covering sphere (the ``v dtau / 2`` chord bound of the module docstring)."""
    obstacles = ObstacleSet([_ball("o", motion, 0.6)])
    t0, horizon = 1.7, 5.0
    spheres = oracle_spheres(obstacles, t0, horizon=horizon, step=0.5)
    assert len(spheres) == 10
    for tau in np.linspace(0.0, horizon, 997):
        centres, radii, holds = spheres.at(tau)
        true = obstacles.sphere_centers(t0 + tau)[0]
        slack = radii - (np.linalg.norm(centres - true, axis=1) + obstacles.radii[0])
        assert np.any(holds & (slack >= -1e-12)), tau


def test_oracle_blocks_a_crossing_obstacle_the_instantaneous_test_misses():
    """The issue's case: an obstacle about to cross the path, outside the cones now."""
    motion = ConstantVelocity(np.array([3.5, 2.6, 5.0]), np.array([0.0, -0.5, 0.0]))
    obstacles = ObstacleSet([_ball("o", motion, 0.9)])
    state = VehicleState.create([0.0, 0.0, 5.0], [1.0, 0.0, 0.0], 0.8)
    now = SpherePerception(obstacles, CONES, RHO).scan(state, 0.0)
    assert now.free[0].all()  # the innermost cone is clear now
    future = blocked_boundaries(
        CONES,
        cone_frame(state.heading),
        state.position,
        0.8,
        oracle_spheres(obstacles, 0.0, 6.0),
        RHO,
    )
    assert future[0].any()  # ... but not when the UAV gets there


def test_shapes_and_empty_sets():
    spheres = MovingSpheres.create([[2.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [0.5])
    for shape in [(3,), (7, 3), (2, 5, 3)]:
        d = _unit(np.broadcast_to([1.0, 0.0, 0.0], shape))
        out = segments_blocked(np.zeros(3), d, 3.0, 1.0, spheres, RHO)
        assert out.shape == shape[:-1]
        assert out.all()
    empty = segments_blocked(np.zeros(3), np.eye(3), 3.0, 1.0, MovingSpheres.empty(), RHO)
    assert empty.tolist() == [False, False, False]


def test_merge_blocked_adds_known_blocked_boundaries():
    frame = cone_frame([1.0, 0.0, 0.0])
    free = np.ones(CONES.shape, dtype=bool)
    scan = ConeScan.from_measurements(~free, np.full(CONES.shape, np.inf), free, frame)
    extra = np.zeros(CONES.shape, dtype=bool)
    extra[1, 10:20] = True
    merged = merge_blocked(scan, extra)
    np.testing.assert_array_equal(merged.free, ~extra)
    assert merged.known.all()
    with pytest.raises(InputError, match="blocked"):
        merge_blocked(scan, extra[:2])


def test_bad_input_names_the_argument():
    spheres = MovingSpheres.create([[2.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [0.5])
    with pytest.raises(InputError, match="speed"):
        segments_blocked(np.zeros(3), np.eye(3), 3.0, 0.0, spheres, RHO)
    with pytest.raises(InputError, match="clearance"):
        segments_blocked(np.zeros(3), np.eye(3), 3.0, 1.0, spheres, -0.1)
    with pytest.raises(InputError, match="radii"):
        MovingSpheres.create([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [-1.0])
    with pytest.raises(InputError, match="velocities"):
        MovingSpheres.create([[0.0, 0.0, 0.0]], [[0.0, 0.0]], [1.0])
    with pytest.raises(InputError, match="horizon"):
        oracle_spheres(ObstacleSet([]), 0.0, horizon=-1.0)
    with pytest.raises(InputError, match="tracks"):
        spheres_from_tracks(spheres, 0.0)  # type: ignore[arg-type]


def test_a_tracked_extent_reaching_the_vehicle_is_cut_short_of_it():
    """Regression (held-out ``gen-s1-e00010``): a remembered track whose uncertain radius
    holds the vehicle blocked every boundary at its start, so the planner fell back and
    ignored every prediction. Cut to stop short of the vehicle's clearance sphere, it
    blocks the boundaries toward it and leaves those leading away free."""
    from vcnav_perception.perception.predictive import VEHICLE_GAP, clear_of_vehicle

    cones = VisionCones()
    frame = cone_frame(np.array([1.0, 0.0, 0.0]))
    p = np.zeros(3)
    wide = MovingSpheres.create([[-0.5, 1.5, 0.0]], [0.0, 0.0, 0.0], [2.5], growth=0.3)  # abeam
    assert blocked_boundaries(cones, frame, p, 0.8, wide, RHO).all()
    cut = clear_of_vehicle(wide, p, RHO)
    assert cut.radii[0] == pytest.approx(np.hypot(0.5, 1.5) - RHO - VEHICLE_GAP)
    assert cut.growth[0] == wide.growth[0]
    blocked = blocked_boundaries(cones, frame, p, 0.8, cut, RHO)
    side = cones.directions(frame) @ np.array([0.0, 1.0, 0.0])
    assert blocked[side > 0.2].all() and not blocked[side < -0.2].any()
    far = MovingSpheres.create([[6.0, 0.0, 0.0]], [0.0, 0.0, 0.0], [1.0])
    assert clear_of_vehicle(far, p, RHO) is far


def _gap(d, spheres, s, tau):
    """(B, S) distance of points ``s`` (B, S) along directions ``d`` (B, 3) at look-ahead
    ``tau`` to the nearest holding piece, less its reach (radius + ``RHO``)."""
    points = d[:, None, :] * s[..., None]
    centres = spheres.centers + spheres.velocities * tau[..., None, None]
    reach = spheres.radii + spheres.growth * tau[..., None] + RHO
    t = tau[..., None]  # a window's ends, to rounding (s = V tau0 read back as tau)
    holds = (spheres.tau_start - 1e-12 <= t) & (t <= spheres.tau_end + 1e-12)
    g = np.linalg.norm(points[:, :, None, :] - centres, axis=-1) - reach
    return np.where(holds, g, np.inf).min(axis=-1)


@pytest.mark.parametrize("windows", [False, True])
def test_first_contact_is_the_first_blocked_sample(windows):
    """``first_contact`` (the predictive fallback's score) is exact: it is ``<= l`` exactly
    where :func:`segments_blocked` blocks, the segment is within reach of a piece there, and
    no sample before it is (dense sampling, the same random sets as above)."""
    rng = np.random.default_rng(12)
    n_samples = 4001
    tested = 0
    for _ in range(60):
        spheres, d, length, speed = _random_case(rng, windows)
        first = first_contact(np.zeros(3), d, length, speed, spheres, RHO)
        blocked = segments_blocked(np.zeros(3), d, length, speed, spheres, RHO)
        assert np.array_equal(first <= length, blocked)
        assert np.all(np.isinf(first[~blocked]))

        at = np.where(blocked, first, 0.0)[:, None]
        assert np.all(_gap(d, spheres, at, at / speed)[blocked] <= 1e-9)
        s = np.linspace(0.0, 1.0, n_samples)[None, :] * np.where(blocked, first, length)[:, None]
        before = _gap(
            d, spheres, s[:, :-1], s[:, :-1] / speed
        )  # every sample short of the first contact
        later = blocked & (first > 0.0)  # first == 0: the segment starts inside a piece
        assert np.all(before[later] > -1e-9)
        assert np.all(before[~blocked] > 0.0)
        tested += int(np.count_nonzero(later))
    assert tested > 100  # segments that meet a piece after their start
