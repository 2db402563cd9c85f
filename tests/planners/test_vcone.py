"""The vision-cone planner (vcnav_perception/planners/vcone.py): the switching rules, the
speeds of each mode, and what a predictive perception adds to the destination law."""

from __future__ import annotations

import numpy as np
import pytest

from vcnav_perception.planners.base import Observation
from vcnav_perception.planners.vcone import VConePlanner
from vcnav_perception.prediction.moving_spheres import MovingSpheres, Prediction
from vcnav_perception.vision.cones import VisionCones, cone_frame
from vcnav_perception.vision.scan import ConeScan
from vcnav_perception.world.kinematics import VehicleLimits, VehicleState

CONES = VisionCones()
LIMITS = VehicleLimits(v_min=0.2, v_max=1.0, w_max=1.0)
V_AVOID = 0.8
STATE = VehicleState.create([0.0, 0.0, 5.0], [1.0, 0.0, 0.0], 1.0)
GOAL = np.array([30.0, 0.0, 5.0])


def _scan(free: np.ndarray, range_m: float = np.inf) -> ConeScan:
    known = np.ones(CONES.shape, dtype=bool)
    return ConeScan.from_measurements(
        ~free, np.full(CONES.shape, range_m), known, cone_frame(STATE.heading)
    )


def _command(planner: VConePlanner, scan: ConeScan):
    return planner.command(Observation(0.0, STATE, GOAL, scan))


@pytest.mark.parametrize("switching", ["original", "modified"])
def test_every_boundary_blocked_flies_the_fallback_at_the_avoidance_speed(switching):
    """Issue 9, part 1: the all-blocked fallback used to fly at V_min (0.2 m/s), below
    v_obs, where any obstacle can catch the vehicle; the paper's avoidance speed range is
    (v_obs, v_max], and the fallback now flies at v_avoid."""
    planner = VConePlanner(CONES, LIMITS, V_AVOID, switching=switching)
    command = _command(planner, _scan(np.zeros(CONES.shape, dtype=bool), range_m=1.0))
    assert command.mode == "fallback"
    assert command.speed == V_AVOID
    assert command.speed > LIMITS.v_min


@pytest.mark.parametrize("switching", ["original", "modified"])
def test_speeds_of_avoidance_and_destination(switching):
    planner = VConePlanner(CONES, LIMITS, V_AVOID, switching=switching)
    free = np.ones(CONES.shape, dtype=bool)
    assert _command(planner, _scan(free)).mode == "destination"
    assert _command(planner, _scan(free)).speed == LIMITS.v_max
    free[0, :40] = False  # the innermost cone sees an obstacle on one side
    command = _command(planner, _scan(free))
    assert (command.mode, command.speed, command.cone) == ("avoidance", V_AVOID, 0)


def test_switching_rules_differ_on_an_obstacle_only_the_outer_cones_see():
    free = np.ones(CONES.shape, dtype=bool)
    free[3, 10:20] = False
    original = VConePlanner(CONES, LIMITS, V_AVOID, switching="original")
    modified = VConePlanner(CONES, LIMITS, V_AVOID, switching="modified")
    assert _command(original, _scan(free)).mode == "avoidance"
    assert _command(modified, _scan(free)).mode == "destination"


@pytest.mark.parametrize("switching", ["original", "modified"])
def test_fallback_with_a_prediction_turns_away_from_a_predicted_extent(switching):
    """Issue 20: every boundary blocked and every measured range the same except one boundary
    that looks farthest, toward which a tracked obstacle is crossing. Without a prediction the
    fallback turns to that boundary; with it, to a boundary the extent does not reach first
    (its first contact along the flown segment is the latest of all candidates)."""
    planner = VConePlanner(CONES, LIMITS, V_AVOID, switching=switching)
    blocked = np.zeros(CONES.shape, dtype=bool)
    ranges = np.full(CONES.shape, 4.0)
    outer = CONES.count - 1
    frame = cone_frame(STATE.heading)
    k = 3
    ranges[outer, k] = np.inf
    scan = ConeScan.from_measurements(~blocked, ranges, np.ones(CONES.shape, bool), frame)
    toward = STATE.position + 3.0 * CONES.directions(frame)[outer, k]
    spheres = MovingSpheres.create(toward, [0.0, 0.0, 0.0], 0.5)
    prediction = Prediction("tracked", 0.0, spheres, 0.25)
    paper = planner.command(Observation(0.0, STATE, GOAL, scan))
    predictive = planner.command(Observation(0.0, STATE, GOAL, scan, prediction=prediction))
    assert paper.mode == predictive.mode == "fallback"
    np.testing.assert_allclose(paper.target, CONES.directions(frame)[outer, k])
    length = CONES.lengths[outer]
    into = prediction.first_contact(STATE.position, paper.target, length, V_AVOID)
    away = prediction.first_contact(STATE.position, predictive.target, length, V_AVOID)
    assert into < length and away > into
