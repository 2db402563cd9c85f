"""Direction choice (vcnav_perception/vision/selection.py, paper Sec. 3.2) and the scan it reads
(vcnav_perception/vision/scan.py), checked against DESIGN.md.

Analytic cases first (runs, middles, policies, fallback, ties), then past bugs frozen as
named regression tests, then invariants over random free masks.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from numpy.testing import assert_allclose, assert_array_equal

from vcnav_perception.camera.pinhole import PinholeCamera
from vcnav_perception.perception.depth import scan_depth
from vcnav_perception.vision.cones import VisionCones, cone_frame
from vcnav_perception.vision.scan import UNKNOWN_POLICIES, ConeScan
from vcnav_perception.vision.selection import (
    ALL_FREE_POLICIES,
    free_intervals,
    run_middle_azimuth,
    select_direction,
)
from vcnav_perception.world.geometry import rotation_from_euler_deg

FRAME = cone_frame([1.0, 0.0, 0.0])  # e1 = -y (right), e2 = +z (up)
ATOL = 1e-12


def _scan(free, range_m=None, known=None, frame=FRAME, unknown="blocked"):
    free = np.asarray(free, dtype=bool)
    range_m = np.full(free.shape, np.inf) if range_m is None else np.asarray(range_m, float)
    known = np.ones(free.shape, dtype=bool) if known is None else np.asarray(known, dtype=bool)
    return ConeScan.from_measurements(~free, range_m, known, frame, unknown)


def _mask(m, free_indices):
    out = np.zeros(m, dtype=bool)
    out[list(free_indices)] = True
    return out


# --------------------------------------------------------------------------- free_intervals
def test_free_intervals_docstring_example():
    starts, lengths = free_intervals([True, False, False, True, True])
    assert_array_equal(starts, [3])
    assert_array_equal(lengths, [3])  # 3, 4, 0: wraps from k = M-1 to 0


def test_free_intervals_all_and_none():
    starts, lengths = free_intervals(np.ones(7, bool))
    assert_array_equal(starts, [0])
    assert_array_equal(lengths, [7])
    starts, lengths = free_intervals(np.zeros(7, bool))
    assert starts.shape == lengths.shape == (0,)
    assert starts.dtype == lengths.dtype == np.intp


@pytest.mark.parametrize(
    ("free", "runs"),
    [
        (_mask(10, [9]), {(9, 1)}),
        (_mask(10, [0]), {(0, 1)}),
        (_mask(10, [9, 0]), {(9, 2)}),  # k = M-1 -> 0 is one run
        (_mask(10, [8, 9, 0, 1, 2, 5]), {(8, 5), (5, 1)}),
        (_mask(10, [1, 2, 4, 5, 6, 9]), {(1, 2), (4, 3), (9, 1)}),
        (_mask(10, range(1, 10)), {(1, 9)}),
        (_mask(10, [0, 1, 2, 3, 4, 5, 6, 7, 8]), {(0, 9)}),
    ],
)
def test_free_intervals_circular_runs(free, runs):
    starts, lengths = free_intervals(free)
    assert set(zip(starts.tolist(), lengths.tolist(), strict=True)) == runs


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(bool, st.integers(3, 40)))
def test_free_intervals_cover_exactly_the_free_boundaries(free):
    m = free.size
    starts, lengths = free_intervals(free)
    covered = np.zeros(m, dtype=int)
    for s, n in zip(starts, lengths, strict=True):
        assert 1 <= n <= m
        covered[(s + np.arange(n)) % m] += 1
        if n < m:  # maximal: bounded by blocked boundaries on both sides
            assert not free[(s - 1) % m]
            assert not free[(s + n) % m]
    assert_array_equal(covered, free.astype(int))


# --------------------------------------------------------------------------- run middles
def test_run_middle_of_odd_and_even_runs():
    m = 100
    assert run_middle_azimuth(10, 5, m) == pytest.approx(2 * np.pi * 12 / m)  # boundary 12
    assert run_middle_azimuth(10, 4, m) == pytest.approx(2 * np.pi * 11.5 / m)  # 11 | 12
    assert run_middle_azimuth(7, 1, m) == pytest.approx(2 * np.pi * 7 / m)


def test_run_middle_across_the_wrap():
    m = 100
    # run 98, 99, 0, 1: its middle is halfway between 99 and 0
    assert run_middle_azimuth(98, 4, m) == pytest.approx(2 * np.pi * 99.5 / m)
    # run 97 .. 2 (6 long): middle halfway between 99 and 0, odd run 98 .. 2: boundary 0
    assert run_middle_azimuth(97, 6, m) == pytest.approx(2 * np.pi * 99.5 / m)
    assert run_middle_azimuth(98, 5, m) == pytest.approx(0.0, abs=ATOL)


def test_run_middle_of_the_full_circle_is_opposite_its_start():
    assert run_middle_azimuth(0, 100, 100) == pytest.approx(np.pi)
    assert run_middle_azimuth(0, 7, 7) == pytest.approx(np.pi)


def test_run_middle_is_in_zero_to_two_pi():
    m = 12
    for start in range(m):
        for length in range(1, m + 1):
            phi = run_middle_azimuth(start, length, m)
            assert 0.0 <= phi < 2 * np.pi


# --------------------------------------------------------------------------- select_direction
def test_innermost_cone_with_a_free_boundary_and_its_longest_run():
    cones = VisionCones(half_angles_deg=(5, 10, 15), boundaries=12)
    free = np.zeros((3, 12), bool)
    free[1] = _mask(12, [1, 2, 3, 6, 7])
    free[2] = True  # an outer cone that is wholly free does not matter: cone 1 comes first
    choice = select_direction(_scan(free), cones)
    assert (choice.cone, choice.run_start, choice.run_length) == (1, 1, 3)
    assert not choice.fallback
    assert choice.azimuth == pytest.approx(2 * np.pi * 2 / 12)
    assert_allclose(choice.direction, cones.directions(FRAME)[1, 2], atol=ATOL)


def test_even_run_gives_the_angular_middle_on_the_cone():
    cones = VisionCones(half_angles_deg=(10.0,), boundaries=12)
    free = _mask(12, [2, 3, 4, 5])[None]
    choice = select_direction(_scan(free), cones)
    assert choice.azimuth == pytest.approx(2 * np.pi * 3.5 / 12)
    assert_allclose(choice.direction, cones.direction_at(FRAME, 0, choice.azimuth), atol=ATOL)
    # on the cone surface, exactly theta from the axis, halfway between boundaries 3 and 4
    d = cones.directions(FRAME)[0]
    assert choice.direction @ FRAME.axis == pytest.approx(np.cos(np.radians(10.0)))
    assert choice.direction @ d[3] == pytest.approx(choice.direction @ d[4])


def test_run_across_the_wrap_is_chosen_whole():
    cones = VisionCones(half_angles_deg=(10.0,), boundaries=12)
    free = _mask(12, [10, 11, 0, 1, 2, 5, 6])[None]
    choice = select_direction(_scan(free), cones)
    assert (choice.run_start, choice.run_length) == (10, 5)
    assert choice.azimuth == pytest.approx(0.0, abs=ATOL)  # middle boundary is k = 0
    assert_allclose(choice.direction, cones.directions(FRAME)[0, 0], atol=ATOL)


def test_fully_free_innermost_cone_keeps_the_heading_by_default():
    cones = VisionCones()
    free = np.ones(cones.shape, bool)
    free[3, 40:45] = False  # an outer cone sees something
    choice = select_direction(_scan(free), cones)
    assert ALL_FREE_POLICIES[0] == "keep-heading"
    assert_allclose(choice.direction, FRAME.axis)
    assert (choice.cone, choice.run_start, choice.run_length) == (0, 0, cones.boundaries)
    assert np.isnan(choice.azimuth)
    assert not choice.fallback


def test_fully_free_innermost_cone_with_run_middle_turns_left():
    cones = VisionCones()
    free = np.ones(cones.shape, bool)
    free[3, 40:45] = False
    choice = select_direction(_scan(free), cones, all_free="run-middle")
    assert choice.cone == 0
    assert choice.azimuth == pytest.approx(np.pi)  # boundary M/2, toward -e1
    assert_allclose(choice.direction, cones.directions(FRAME)[0, 50], atol=ATOL)
    assert choice.direction @ FRAME.right < 0  # left of the motion (+y for a = +x)
    assert choice.direction[1] > 0


@pytest.mark.parametrize("policy", ALL_FREE_POLICIES)
def test_fully_free_outer_cone_gives_its_full_circle_middle(policy):
    cones = VisionCones()
    free = np.zeros(cones.shape, bool)
    free[2:] = True  # cones 0 and 1 blocked: the obstacle is straight ahead
    choice = select_direction(_scan(free), cones, all_free=policy)
    assert choice.cone == 2
    assert (choice.run_start, choice.run_length) == (0, cones.boundaries)
    assert choice.azimuth == pytest.approx(np.pi)
    assert_allclose(choice.direction, cones.directions(FRAME)[2, 50], atol=ATOL)


def test_fully_free_innermost_cone_keeps_the_heading_by_default_or_turns_with_run_middle():
    """The issue asks that a fully free cone keep the heading; DESIGN.md's reading (boundary
    M/2, phi = pi, a left turn) is the 'run-middle' option. The default departs from DESIGN.md
    on purpose: measured, run-middle makes the original switching orbit a static obstacle
    (tests/test_simulation.py::test_trapped_rule)."""
    cones = VisionCones()
    free = np.ones(cones.shape, bool)
    free[3, 40:45] = False  # an outer cone sees something: the original rule avoids
    kept = select_direction(_scan(free), cones)
    assert kept.cone == 0 and kept.run_length == cones.boundaries
    assert_allclose(kept.direction, FRAME.axis, atol=ATOL)
    turned = select_direction(_scan(free), cones, all_free="run-middle")
    assert turned.azimuth == pytest.approx(np.pi)


def test_bad_arguments_are_rejected():
    cones = VisionCones()
    with pytest.raises(ValueError, match="all_free"):
        select_direction(_scan(np.ones(cones.shape)), cones, all_free="spin")
    with pytest.raises(ValueError, match="shape"):
        select_direction(_scan(np.ones((4, 50))), cones)


# --------------------------------------------------------------------------- ties
def _two_equal_runs():
    cones = VisionCones(half_angles_deg=(10.0,), boundaries=12)
    # runs 1..3 (middle k = 2, phi = 60 deg, right-up) and 7..9 (k = 8, phi = 240, left-down)
    return cones, _mask(12, [1, 2, 3, 7, 8, 9])[None]


def test_equal_runs_without_a_goal_go_to_the_lowest_start():
    cones, free = _two_equal_runs()
    assert select_direction(_scan(free), cones).run_start == 1


def test_equal_runs_are_broken_by_the_goal_direction():
    cones, free = _two_equal_runs()
    d = cones.directions(FRAME)[0]
    toward_8 = select_direction(_scan(free), cones, goal_direction=d[8])
    assert toward_8.run_start == 7
    assert_allclose(toward_8.direction, d[8], atol=ATOL)
    toward_2 = select_direction(_scan(free), cones, goal_direction=d[2])
    assert toward_2.run_start == 1
    # the goal only breaks ties: a longer run wins even when it points away from the goal
    free[0, 4] = True  # run 1..4 is now the longest
    assert select_direction(_scan(free), cones, goal_direction=d[8]).run_start == 1


# --------------------------------------------------------------------------- fallback
def test_all_blocked_turns_toward_the_farthest_surface_of_the_outermost_cone():
    cones = VisionCones(half_angles_deg=(5, 10, 15), boundaries=12)
    ranges = np.full(cones.shape, 1.0)
    ranges[2, 7] = 3.0
    ranges[0, 2] = 9.0  # inner cones do not take part
    choice = select_direction(_scan(np.zeros(cones.shape), ranges), cones)
    assert choice.fallback
    assert choice.cone == 2
    assert (choice.run_start, choice.run_length) == (7, 0)
    assert choice.azimuth == pytest.approx(cones.azimuths[7])
    assert_allclose(choice.direction, cones.directions(FRAME)[2, 7], atol=ATOL)


def test_all_blocked_counts_unknown_as_zero_range():
    cones = VisionCones(half_angles_deg=(5, 10), boundaries=8)
    ranges = np.full(cones.shape, 5.0)
    known = np.zeros(cones.shape, bool)  # unknown: the scan stores nan, selection reads 0
    known[1, 3] = True
    ranges[1, 3] = 0.5
    scan = _scan(np.zeros(cones.shape), ranges, known)
    assert np.isnan(scan.range[1, 0])
    choice = select_direction(scan, cones)
    assert choice.fallback
    assert choice.run_start == 3


def test_all_blocked_infinite_ranges_tie_break_by_goal():
    cones = VisionCones(half_angles_deg=(5, 10), boundaries=8)
    ranges = np.full(cones.shape, 2.0)
    ranges[1, [1, 5]] = np.inf
    d = cones.directions(FRAME)[1]
    scan = _scan(np.zeros(cones.shape), ranges)
    assert select_direction(scan, cones).run_start == 1
    assert select_direction(scan, cones, goal_direction=d[5]).run_start == 5


def test_all_blocked_and_all_unknown_holds_the_heading():
    cones = VisionCones(half_angles_deg=(5, 10), boundaries=8)
    scan = _scan(np.zeros(cones.shape), known=np.zeros(cones.shape))
    choice = select_direction(scan, cones)
    assert choice.fallback
    assert_allclose(choice.direction, FRAME.axis)


# --------------------------------------------------------------------------- regressions
def test_regression_fallback_with_all_ranges_inf_holds_the_heading():
    # c0c5fe8: an obstacle beside the apex blocks every segment while no boundary ray hits it
    # (all range = inf). Before, the tie went to boundary 0 (or the goal side) and the vehicle
    # turned on no evidence; now it holds the heading, still flagged as a fallback.
    cones = VisionCones()
    b = cones.directions(FRAME)[3, 30]
    choice = select_direction(_scan(np.zeros(cones.shape)), cones, goal_direction=b)
    assert choice.fallback
    assert choice.cone == cones.count - 1
    assert_allclose(choice.direction, FRAME.axis)
    assert np.isnan(choice.azimuth)
    assert choice.run_length == 0


def test_regression_fully_free_outer_cone_does_not_keep_the_heading():
    # c0c5fe8: 'keep-heading' applied to any fully free cone flew the UAV into an obstacle
    # straight ahead that sat between the cone rings (inner cones blocked, outer clear).
    cones = VisionCones()
    free = np.ones(cones.shape, bool)
    free[0] = False
    choice = select_direction(_scan(free), cones, all_free="keep-heading")
    assert choice.cone == 1
    assert choice.direction @ FRAME.axis == pytest.approx(np.cos(np.radians(10.0)))


# --------------------------------------------------------------------------- frames
def test_choice_follows_the_scan_frame():
    # a scan made in the camera frame and re-expressed in the world gives the same choice,
    # rotated: selection works in whatever parent frame the scan carries
    cones = VisionCones(boundaries=36)
    rng = np.random.default_rng(2)
    free = rng.random(cones.shape) < 0.4
    cam = cone_frame([0.0, 0.0, 1.0], up=[0.0, -1.0, 0.0])
    r = rotation_from_euler_deg([-90.0, 0.0, -90.0]) @ rotation_from_euler_deg([0, 10, 30])
    in_cam = select_direction(_scan(free, frame=cam), cones)
    in_world = select_direction(_scan(free, frame=cam).in_parent(r), cones)
    assert (in_cam.cone, in_cam.run_start) == (in_world.cone, in_world.run_start)
    assert_allclose(in_world.direction, r @ in_cam.direction, atol=ATOL)


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(bool, (3, 16)), st.sampled_from(ALL_FREE_POLICIES))
def test_choice_invariants_for_random_masks(free, policy):
    cones = VisionCones(half_angles_deg=(5, 10, 15), boundaries=16)
    choice = select_direction(_scan(free), cones, all_free=policy)
    assert np.linalg.norm(choice.direction) == pytest.approx(1.0)
    if not free.any():
        assert choice.fallback and choice.cone == 2
        return
    assert not choice.fallback
    first = int(np.flatnonzero(free.any(axis=1))[0])
    assert choice.cone == first
    _, lengths = free_intervals(free[first])
    assert choice.run_length == lengths.max()
    covered = (choice.run_start + np.arange(choice.run_length)) % 16
    assert free[first, covered].all()
    if first == 0 and free[0].all() and policy == "keep-heading":
        assert_allclose(choice.direction, FRAME.axis)
    else:
        theta = cones.half_angles[first]
        assert choice.direction @ FRAME.axis == pytest.approx(np.cos(theta))
        assert_allclose(choice.direction, cones.direction_at(FRAME, first, choice.azimuth))


# --------------------------------------------------------------------------- ConeScan
def test_scan_folds_unknown_by_policy():
    blocked = np.array([[True, False, True, False]])
    known = np.array([[True, True, False, False]])
    ranges = np.array([[1.0, np.inf, 2.0, 3.0]])
    safe = ConeScan.from_measurements(blocked, ranges, known, FRAME)
    assert safe.unknown == UNKNOWN_POLICIES[0] == "blocked"
    assert_array_equal(safe.free, [[False, True, False, False]])
    bold = ConeScan.from_measurements(blocked, ranges, known, FRAME, unknown="free")
    assert_array_equal(bold.free, [[False, True, True, True]])
    # range is nan wherever the sensor could not tell, whatever the policy
    for scan in (safe, bold):
        assert_array_equal(scan.range[0, :2], [1.0, np.inf])
        assert np.isnan(scan.range[0, 2:]).all()
        assert_array_equal(scan.known, known)
    with pytest.raises(ValueError, match="unknown"):
        ConeScan.from_measurements(blocked, ranges, known, FRAME, unknown="maybe")


def test_scan_exposes_blocked_measured_as_documented():
    blocked = np.array([[True, False, True]])
    scan = ConeScan.from_measurements(blocked, np.ones((1, 3)), np.ones((1, 3), bool), FRAME)
    assert_array_equal(scan.blocked_measured, blocked)


def test_scan_summaries():
    free = np.ones((3, 5), bool)
    scan = _scan(free)
    assert scan.shape == (3, 5)
    assert not scan.any_blocked
    assert scan.cone_clear(2)
    free[2, 4] = False
    scan = _scan(free)
    assert scan.any_blocked
    assert scan.cone_clear(0) and not scan.cone_clear(2)
    assert_array_equal(scan.blocked, ~free)


def test_scan_in_parent_rotates_only_the_frame():
    scan = _scan(np.eye(3, 5, dtype=bool))
    r = rotation_from_euler_deg([0.0, 0.0, 90.0])
    moved = scan.in_parent(r)
    assert_allclose(moved.frame.axis, [0.0, 1.0, 0.0], atol=ATOL)
    assert_allclose(moved.frame.right, r @ FRAME.right, atol=ATOL)
    assert_array_equal(moved.free, scan.free)
    assert moved.unknown == scan.unknown


# --------------------------------------------------------------------------- predictive fallback
def _moving_into(cones, k, *, at=2.0, speed=0.8):
    """A ``first_contact`` of one extent that reaches boundary ``k`` of the outermost cone
    ``at`` m out, and nothing else (a stand-in for :meth:`Prediction.first_contact`)."""
    target = cones.directions(FRAME)[cones.count - 1, k]

    def contact(directions, lengths):
        hit = np.isclose(directions @ target, 1.0)
        return np.where(hit, at, np.inf)

    return contact


def test_predictive_fallback_avoids_the_farthest_surface_a_prediction_blocks():
    """Issue 20 (held-out episode 67): every boundary blocked, the farthest measured surface
    is where a predicted extent is going (a ring's hole looks far). The paper's fallback turns
    into it; with the prediction the fallback takes the farthest way out that stays clear."""
    cones = VisionCones(half_angles_deg=(5, 10, 15), boundaries=12)
    ranges = np.full(cones.shape, 3.0)
    ranges[2, 7] = np.inf  # the hole
    ranges[2, 4] = 5.0
    scan = _scan(np.zeros(cones.shape), ranges)
    assert select_direction(scan, cones).run_start == 7  # the paper's rule: into the hole
    choice = select_direction(scan, cones, first_contact=_moving_into(cones, 7), clearance=0.25)
    assert choice.fallback
    assert (choice.cone, choice.run_start, choice.run_length) == (2, 4, 0)
    assert_allclose(choice.direction, cones.directions(FRAME)[2, 4], atol=ATOL)


def test_predictive_fallback_holds_the_heading_when_it_gets_farthest():
    """Every boundary of the outer cone reached by predictions 1 m out, the heading not
    (its nearest measured surface, from the innermost cone, 5 m): hold it."""
    cones = VisionCones(half_angles_deg=(5, 10), boundaries=8)
    ranges = np.full(cones.shape, 5.0)
    ranges[1, 3] = np.inf
    scan = _scan(np.zeros(cones.shape), ranges)
    assert select_direction(scan, cones).run_start == 3  # the paper's rule turns
    axis = FRAME.axis

    def contact(directions, lengths):
        return np.where(np.isclose(directions @ axis, 1.0), np.inf, 1.0)

    choice = select_direction(scan, cones, first_contact=contact, clearance=0.25)
    assert choice.fallback and np.isnan(choice.azimuth)
    assert_allclose(choice.direction, axis, atol=ATOL)


def test_predictive_fallback_without_predicted_contact_reads_the_measured_ranges():
    """A prediction that reaches no candidate leaves the measured ranges to decide (less
    ``rho``, the same order as the paper's rule)."""
    cones = VisionCones(half_angles_deg=(5, 10, 15), boundaries=12)
    ranges = np.full(cones.shape, 1.0)
    ranges[2, 7] = 3.0
    scan = _scan(np.zeros(cones.shape), ranges)

    def nothing(directions, lengths):
        return np.full(len(directions), np.inf)

    choice = select_direction(scan, cones, first_contact=nothing, clearance=0.25)
    assert choice.run_start == select_direction(scan, cones).run_start == 7


def test_predictive_fallback_turns_where_the_paper_turns_when_the_heading_only_ties():
    """Nothing predicted, nothing measured around the heading, some outer boundaries see a
    surface and others nothing: the heading ties the clear boundaries but is not better, so
    the fallback turns to the clear boundary closest to the goal, as the paper's rule does."""
    cones = VisionCones(half_angles_deg=(5, 10), boundaries=8)
    ranges = np.full(cones.shape, np.inf)
    ranges[1, [0, 1, 2, 6, 7]] = 2.0
    scan = _scan(np.zeros(cones.shape), ranges)
    goal = cones.directions(FRAME)[1, 4]

    def nothing(directions, lengths):
        return np.full(len(directions), np.inf)

    paper = select_direction(scan, cones, goal_direction=goal)
    predictive = select_direction(
        scan, cones, goal_direction=goal, first_contact=nothing, clearance=0.25
    )
    assert paper.run_start == predictive.run_start == 4
    assert_allclose(predictive.direction, paper.direction, atol=ATOL)


def test_predictive_fallback_takes_the_goal_ward_boundary_among_those_within_rho():
    """Free lengths within ``rho`` of the longest are equally good (fig11-crowd-b: 3.7235 m
    against 3.7242 m turned the vehicle from the goal and cost it 4 s): the goal decides."""
    cones = VisionCones(half_angles_deg=(5, 10), boundaries=8)
    scan = _scan(np.zeros(cones.shape), np.full(cones.shape, np.inf))
    d = cones.directions(FRAME)[1]
    free = np.array([3.0, 3.0, 3.0, 3.5, 3.0, 3.3, 3.0, 3.0, 1.0])  # boundaries, heading

    def contact(directions, lengths):
        return free.copy()

    choice = select_direction(
        scan, cones, goal_direction=d[5], first_contact=contact, clearance=0.25
    )
    assert choice.run_start == 5
    choice = select_direction(
        scan, cones, goal_direction=d[2], first_contact=contact, clearance=0.25
    )
    assert choice.run_start == 3  # 3.0 is more than rho short of 3.5


def _window_wall_scan(cones, k, pillar_along, pillar_beside, rho):
    """A depth scan (camera frame, heading +z) of a wall 2 m ahead with a 6-degree window
    around the outermost cone's boundary ``k`` (its ray and its neighbours' rays do not
    meet) and, inside the window, one measured point ``pillar_along`` m along boundary
    ``k`` and ``pillar_beside`` m beside its ray, away from the axis (a pillar's edge).
    Every boundary is blocked: the others by the wall on their rays, ``k`` by the pillar
    within ``rho``.
    Returns the scan, the outermost boundaries (M, 3) and the pillar's measured point."""
    camera = PinholeCamera(160, 120, 100.0, 100.0, 79.5, 59.5)
    frame = cone_frame([0.0, 0.0, 1.0], [0.0, -1.0, 0.0])
    c = cones.count - 1
    boundaries = cones.directions(frame)[c]
    units = camera.pixel_directions
    depth = np.full(camera.shape, 2.0, dtype=np.float32)
    depth[units @ boundaries[k] >= np.cos(np.radians(6.0))] = np.inf  # the window
    side = frame.axis - (frame.axis @ boundaries[k]) * boundaries[k]
    side /= -np.linalg.norm(side)  # away from the axis, clear of the neighbours' segments
    (u, v), _ = camera.project(pillar_along * boundaries[k] + pillar_beside * side)
    row, col = round(float(v)), round(float(u))
    point_ray = camera.pixel_rays[row, col]
    depth[row, col] = pillar_along * boundaries[k][2]  # the pillar pixel: its point is near p
    z = float(depth[row, col])
    scan = scan_depth(depth, camera, cones, clearance=rho, clear_length=True)
    return scan, boundaries, z * point_ray


def test_predictive_fallback_measures_a_candidate_by_the_clearance_test_not_its_ray():
    """Issue 20 (held-out clutter episode 21, collided with a pillar for both planners): a
    boundary is blocked when a surface comes within ``rho`` of its segment, beside the ray
    included, so its free length ends where the growing segment first comes within ``rho``
    of that surface. Measured by its ray alone (``r = inf``: the ray passes the pillar's
    edge) the fallback took it as the farthest way out and grazed the pillar."""
    rho = 0.25
    cones = VisionCones(half_angles_deg=(5, 10), height=3.0, boundaries=8)
    k = 2
    scan, boundaries, pillar = _window_wall_scan(cones, k, 1.5, 0.15, rho)
    assert not scan.free.any()  # every boundary blocked: the fallback
    assert scan.range[1, k] == np.inf  # the ray itself meets nothing
    # the clear length along d_k: the segment's end first within rho of the pillar's point
    along = float(pillar @ boundaries[k])
    beside2 = float(pillar @ pillar - along**2)
    expected = along - np.sqrt(rho**2 - beside2)
    clear = scan.clear_length(boundaries, np.full(len(boundaries), cones.lengths[1]))
    assert clear[k] == pytest.approx(expected, abs=1e-9)
    assert 1.2 < clear[k] < 1.4
    # the other boundaries end at the wall, ~1.78 m: the segment's end within rho of z = 2
    others = np.delete(np.arange(8), k)
    assert np.all(clear[others] > expected + rho)

    def nothing_predicted(directions, lengths):
        return np.full(len(directions), np.inf)

    def predicted_on(j, at):
        def contact(directions, lengths):
            return np.where(np.isclose(directions @ boundaries[j], 1.0), at, np.inf)

        return contact

    goal = boundaries[k]  # the pillar-side boundary is also the goal-ward one
    # read by the rays alone (the paper's fallback), boundary k is the farthest way out
    assert select_direction(scan, cones, goal_direction=goal).run_start == k
    for first_contact, expected_k in (
        (nothing_predicted, {k - 1, k + 1}),
        (predicted_on(k + 1, 1.0), {k - 1}),
    ):
        choice = select_direction(
            scan, cones, goal_direction=goal, first_contact=first_contact, clearance=rho
        )
        assert choice.fallback
        assert choice.run_start in expected_k  # not k: its free length is the pillar's
        assert choice.run_start != k


def test_clear_length_follows_the_scan_into_its_parent_frame():
    """A depth scan expressed in the world (:meth:`ConeScan.in_parent`) answers the same
    clear lengths for the same directions given in the world."""
    rho = 0.25
    cones = VisionCones(half_angles_deg=(5, 10), height=3.0, boundaries=8)
    scan, boundaries, _ = _window_wall_scan(cones, 2, 1.5, 0.15, rho)
    r = rotation_from_euler_deg([10.0, -20.0, 75.0])
    moved = scan.in_parent(r)
    lengths = np.full(len(boundaries), cones.lengths[1])
    assert_allclose(
        moved.clear_length(boundaries @ r.T, lengths), scan.clear_length(boundaries, lengths)
    )
    assert_allclose(moved.frame.axis, r @ scan.frame.axis, atol=ATOL)
