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
from vcnav_perception.perception.predictive import GoalPath, reaching_path
from vcnav_perception.prediction.tracking import Tracks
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
