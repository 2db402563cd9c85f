"""The tracked prediction's memory rule (``perception/predictive.py``: :func:`reaching_path`,
issue 20, item 6): a track out of view is remembered while it can still reach the vehicle's
way to its goal, and dropped once it has passed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import tracks_snapshot
from paths import REPO_ROOT

from vcnav_perception._shared.errors import InputError
from vcnav_perception._shared.resources import builtin_scenario
from vcnav_perception.perception.predictive import (
    GoalPath,
    TrackedSource,
    bounded_by_speed,
    reaching_path,
)
from vcnav_perception.prediction.moving_spheres import spheres_from_tracks
from vcnav_perception.prediction.tracking import Tracks
from vcnav_perception.registry import build_perception
from vcnav_perception.scenario import load_scenario
from vcnav_perception.simulation import simulate

PATH = GoalPath(np.array([30.0, 0.0, 5.0]), (1.0, 0.8), np.inf, 0.25)
UAV = np.array([0.0, 0.0, 5.0])


def _coasting(position, velocity, *, last_seen=0.0, t=4.0, std=0.05, velocity_std=0.09):
    """One confirmed moving track seen last at ``last_seen`` with the given 1-sigmas, its
    covariance grown since as a coasting filter's would be (``covariance`` 10x)."""
    seen = np.array([[[std**2, 0.0], [0.0, velocity_std**2]]])
    snap = tracks_snapshot(t, [position], moving=[True])
    return dataclasses.replace(
        snap,
        velocities=np.asarray(velocity, dtype=float).reshape(1, 3),
        covariance=100.0 * seen,
        radii=np.array([0.95]),
        last_seen=np.array([last_seen]),
        seen=np.array([False]),
        seen_covariance=seen,
    )


def test_a_crosser_headed_for_the_way_is_kept():
    """Abeam on the left, 3 m from the way and closing on it at 0.35 m/s while the UAV
    flies along it: the two meet ahead, so the track still reaches the way."""
    tracks = _coasting([4.0, 3.5, 5.0], [0.35, -0.35, 0.0])
    assert reaching_path(tracks, UAV, PATH).tolist() == [True]


def test_a_crosser_that_has_passed_is_dropped():
    """The same crosser once it is across the way and moving off it, and one left behind
    the UAV (it cannot catch a vehicle flying away at 0.8-1 m/s): neither reaches."""
    across = _coasting([4.0, -3.5, 5.0], [0.35, -0.35, 0.0])
    behind = _coasting([-4.0, 0.5, 5.0], [0.35, 0.0, 0.0])
    assert reaching_path(across, UAV, PATH).tolist() == [False]
    assert reaching_path(behind, UAV, PATH).tolist() == [False]


def test_the_test_is_made_with_the_uncertainty_as_last_seen():
    """What the track was known to at its last view decides (its grown covariance would
    cover the way for ever); without a recorded one the snapshot's covariance is used."""
    across = _coasting([4.0, -3.5, 5.0], [0.35, -0.35, 0.0])
    assert reaching_path(dataclasses.replace(across, seen_covariance=None), UAV, PATH)[0]


def test_static_and_unknown_velocity_tracks_reach_nothing():
    tracks = _coasting([4.0, 0.0, 5.0], [0.0, 0.0, 0.0])
    assert reaching_path(tracks, UAV, PATH)[0]  # in the way, moving flag set
    static = dataclasses.replace(tracks, moving=np.array([False]))
    guess = dataclasses.replace(tracks, velocity_known=np.array([False]))
    assert not reaching_path(static, UAV, PATH)[0]
    assert not reaching_path(guess, UAV, PATH)[0]


def test_at_the_goal_nothing_reaches():
    tracks = _coasting([30.0, 0.5, 5.0], [0.0, 0.0, 0.0])
    assert reaching_path(tracks, PATH.goal, PATH).tolist() == [False]


def test_an_empty_snapshot_gives_an_empty_mask():
    empty = tracks_snapshot(0.0, np.zeros((0, 3)))
    assert isinstance(empty, Tracks)
    assert reaching_path(empty, UAV, PATH).shape == (0,)


@pytest.mark.parametrize(
    ("speeds", "horizon", "clearance", "field"),
    [((), 1.0, 0.2, "speeds"), ((0.0,), 1.0, 0.2, "speeds"), ((1.0,), 0.0, 0.2, "horizon"),
     ((1.0,), 1.0, -0.1, "clearance")],
)  # fmt: skip
def test_goal_path_refuses_bad_values(speeds, horizon, clearance, field):
    with pytest.raises(InputError) as err:
        GoalPath(np.zeros(3), speeds, horizon, clearance)
    assert err.value.field == field


def _remembered(unseen, *, position_std=0.1, velocity_std=0.3, accel_psd=1e-3, seed=None):
    """A confirmed moving track last seen ``unseen`` s ago at (5, 2, 5) m moving at 0.2-0.5
    m/s, its covariance grown since by the filter's own prediction (``accel_psd``); random
    direction and sigmas from ``seed``."""
    rng = np.random.default_rng(seed)
    if seed is not None:
        position_std, velocity_std = rng.uniform(0.02, 1.0), rng.uniform(0.02, 0.4)
    direction = rng.normal(size=3)
    velocity = rng.uniform(0.2, 0.5) * direction / np.linalg.norm(direction)
    seen_cov = np.array([[[position_std**2, 0.0], [0.0, velocity_std**2]]])
    at_last_view = dataclasses.replace(
        tracks_snapshot(0.0, [[5.0, 2.0, 5.0]], moving=[True]),
        velocities=velocity.reshape(1, 3),
        covariance=seen_cov,
        radii=np.array([0.6]),
        last_seen=np.array([0.0]),
        seen_covariance=seen_cov,
        accel_psd=accel_psd,
    )
    return at_last_view.predicted(unseen)


@pytest.mark.parametrize("unseen", [3.0, 10.0, 30.0])
def test_a_remembered_extent_never_exceeds_where_the_obstacle_can_be(unseen):
    """Issue 20: a remembered track is avoided with the filter's grown covariance, but no
    farther than an obstacle no faster than ``v_obs`` can have gone since its last view:
    radius at most last-seen extent + ``v_obs`` x time unseen, spreading with the
    look-ahead at most at ``v_obs``. The unbounded rule (the grown Gaussian alone) exceeds
    both for a velocity known to 0.3 m/s (the trapped held-out episodes' tracks had
    0.24-0.33 m/s)."""
    v_obs, n_sigma = 0.5, 2.0
    tracks = _remembered(unseen)
    spheres = spheres_from_tracks(tracks, tracks.time, n_sigma=n_sigma)
    bounded = bounded_by_speed(spheres, tracks, v_obs, n_sigma=n_sigma)
    seen_extent = 0.6 + n_sigma * 0.1
    assert spheres.radii[0] > seen_extent + v_obs * unseen  # the old rule: unbounded
    assert spheres.growth[0] > v_obs
    assert bounded.radii[0] <= seen_extent + v_obs * unseen + 1e-9
    assert bounded.growth[0] <= v_obs


@pytest.mark.parametrize("seed", range(40))
def test_the_bounded_extent_holds_every_place_both_bounds_allow(seed):
    """The bounded piece is the smallest sphere around the intersection of the filter's
    grown extent and the ball the obstacle can reach: it holds every point of both (sampled),
    and is no larger than either."""
    v_obs, n_sigma = 0.5, 2.0
    unseen = float(np.random.default_rng(seed + 100).uniform(0.5, 30.0))
    tracks = _remembered(unseen, seed=seed)
    spheres = spheres_from_tracks(tracks, tracks.time, n_sigma=n_sigma)
    bounded = bounded_by_speed(spheres, tracks, v_obs, n_sigma=n_sigma)
    seen_at = tracks.positions[0] - tracks.velocities[0] * unseen
    reach = tracks.radii[0] + n_sigma * np.sqrt(tracks.seen_covariance[0, 0, 0]) + v_obs * unseen
    gauss_c, gauss_r = spheres.centers[0], spheres.radii[0]
    assert bounded.radii[0] <= min(gauss_r, reach) + 1e-9
    rng = np.random.default_rng(seed)
    points = gauss_c + gauss_r * rng.uniform(-1.0, 1.0, size=(20000, 3))
    inside = (np.linalg.norm(points - gauss_c, axis=1) <= gauss_r) & (
        np.linalg.norm(points - seen_at, axis=1) <= reach
    )
    assert inside.any()
    assert np.linalg.norm(points[inside] - bounded.centers[0], axis=1).max() <= (
        bounded.radii[0] + 1e-9
    )


def test_tracks_in_view_and_an_unknown_speed_bound_are_left_as_they_are():
    tracks = _remembered(10.0)
    spheres = spheres_from_tracks(tracks, tracks.time)
    assert bounded_by_speed(spheres, tracks, None) is spheres
    in_view = dataclasses.replace(tracks, last_seen=np.array([tracks.time]))
    assert bounded_by_speed(spheres, in_view, 0.5) is spheres


def test_the_tracked_memory_looks_as_far_as_the_cones():
    """The way a remembered track is kept for is the cones' look-ahead (the longest
    boundary at the slowest speed tested), not the whole way to the goal: a track whose
    extent, growing with the look-ahead, reaches the way only tens of seconds ahead kept
    the held-out episodes' vehicles fleeing from it (issue 20); the scan and the goal test
    look no farther."""
    scenario = load_scenario(builtin_scenario("fig08_single")).with_overrides(
        perception="depth", prediction="tracked"
    )
    perception = build_perception(scenario)
    assert isinstance(perception.source, TrackedSource)
    path = perception.source.path
    uav = scenario.uav
    assert path.horizon == pytest.approx(scenario.cones.max_length / min(uav.v_avoid, uav.v_max))
    # a track 6 m abeam closing on the way at 0.2 m/s, velocity known to 0.2 m/s: its
    # extent reaches the whole way (tens of seconds ahead), not the part the cones look at
    far = _coasting([10.0, 6.0, 5.0], [0.0, -0.2, 0.0], velocity_std=0.2)
    near = dataclasses.replace(PATH, horizon=path.horizon)
    assert reaching_path(far, UAV, PATH).tolist() == [True]
    assert reaching_path(far, UAV, near).tolist() == [False]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rear_left_v050", "rear_right_v050"])
@pytest.mark.parametrize("planner", ["vcone", "vcone-modified"])
def test_rear_crosser_at_v_obs_is_avoided(name, planner):
    """Issue 20, item 6: a crosser from the rear at ``v_obs`` leaves the forward view for
    longer than ``persist_time``; with a fixed memory the track was dropped while the
    crosser could still reach the way to the goal and the UAV turned back into it. The
    memory now holds while it can (:func:`reaching_path`)."""
    path = REPO_ROOT / "data" / "scenarios" / "crossing" / f"{name}.yaml"
    scenario = load_scenario(path).with_overrides(perception="depth", prediction="tracked")
    summary = simulate(scenario, planner).summary
    assert summary["outcome"] == "reached", summary
    assert summary["min_clearance_m"] > 0.0


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["vcone", "vcone-modified"])
def test_a_remembered_track_is_avoided_with_its_grown_uncertainty(planner):
    """``fig13_multi_crowd``: avoiding a remembered track with the uncertainty of its last
    view only (an earlier rule) flew ``vcone-modified`` into the L-block ``c2`` (clearance
    -0.020 m; ``vcone`` passed 4 mm from it); avoided with the filter's grown uncertainty,
    both pass it (:class:`TrackedSource`)."""
    scenario = load_scenario(builtin_scenario("fig13_multi_crowd")).with_overrides(
        perception="depth", prediction="tracked"
    )
    summary = simulate(scenario, planner).summary
    assert summary["outcome"] == "reached", summary
    assert summary["min_clearance_m"] > 0.1
