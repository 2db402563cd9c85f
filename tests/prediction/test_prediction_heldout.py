"""Regressions of the held-out Monte Carlo with tracked prediction (README block
``montecarlo-prediction``, issue 20): the episodes that collided after the tracker's
redesign, flown as ``vcnav montecarlo --seed 1 --crowd 0,3 --crossers 1,2 --speed 0.5,1``
flies them (``vcnav generate --seed 1 --first I`` writes the same files)."""

from __future__ import annotations

import pytest

from vcnav_perception.batch.generate import (
    GeneratorConfig,
    episode_name,
    episode_seed,
    generate_scenario,
)
from vcnav_perception.simulation import simulate

CONFIG = GeneratorConfig(crowd=(0, 3), crossers=(1, 2), speed=(0.5, 1.0))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("index", "planner"),
    [
        (10, "vcone"),  # remembered extents held the UAV: every cone blocked, fallback
        (70, "vcone-modified"),  # a ring dropped as seen through its hole
        # two tracks on a ring crosser block every boundary: both planners flew the fallback
        # through the ring's hole (the farthest range) into it until the fallback read the
        # prediction (vision/selection.py)
        (67, "vcone"),
        (67, "vcone-modified"),
    ],
)
def test_held_out_episode_is_flown_without_collision(index, planner):
    generated = generate_scenario(episode_seed(1, index), CONFIG, name=episode_name(1, index))
    scenario = generated.scenario().with_overrides(perception="depth", prediction="tracked")
    summary = simulate(scenario, planner).summary
    assert summary["outcome"] == "reached", summary
    assert summary["min_clearance_m"] > 0.0


CLUTTERED = GeneratorConfig(
    crowd=(0, 3), crossers=(1, 2), speed=(0.5, 1.0),
    clutter=("corridor", "pillars", "furnished"), sensor="d435",
)  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["vcone", "vcone-modified"])
def test_held_out_clutter_episode_21_is_flown_without_collision(planner):
    """Held-out clutter episode 21 (``vcnav generate --seed 3 --first 21 --crowd 0,3
    --crossers 1,2 --speed 0.5,1 --clutter corridor,pillars,furnished --sensor d435``):
    every boundary blocked, both planners flew the predictive fallback onto a boundary
    whose ray passed beside pillar1, within ``rho``, and hit it (clearance -0.214 m),
    until the fallback measured each candidate by the clearance test along it, not by its
    ray (vision/selection.py)."""
    generated = generate_scenario(episode_seed(3, 21), CLUTTERED, name=episode_name(3, 21))
    scenario = generated.scenario().with_overrides(perception="depth", prediction="tracked")
    summary = simulate(scenario, planner).summary
    assert summary["outcome"] == "reached", summary
    assert summary["collisions"] == 0
    assert summary["min_clearance_m"] > 0.0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("seed", "index", "planner"),
    [(1, 21, "vcone"), (1, 51, "vcone-modified"),
     *((3, index, planner) for index in (0, 3) for planner in ("vcone", "vcone-modified")),
     (3, 30, "vcone"),
     # reached (0.034 m) with the bounded memory and the shape term; trapped again since a
     # view is cut only by a nearer cluster (prediction/tracking.py, _truncation)
     pytest.param(3, 30, "vcone-modified", marks=pytest.mark.xfail(
         strict=True, reason="trapped since the cut-by-cluster rule: known (issue 20)"))],
)  # fmt: skip
def test_held_out_episode_is_not_trapped_by_a_remembered_track(seed, index, planner):
    """Held-out episodes (seed 1: the family above; seed 3: the cluttered one) trapped
    with one remembered track whose velocity was known only to 0.2-0.3 m/s (or whose
    position to 2 m): its extent, growing with the look-ahead, reached the whole way to
    the goal wherever it was, so it was kept for the rest of the flight and its extent,
    growing at 0.4-0.6 m/s unseen, chased the UAV off its goal. The memory now tests the
    way as far as the cones look (``perception/predictive.py``, :func:`reaching_path`)."""
    config = CONFIG if seed == 1 else CLUTTERED
    generated = generate_scenario(episode_seed(seed, index), config, name=episode_name(seed, index))
    scenario = generated.scenario().with_overrides(perception="depth", prediction="tracked")
    summary = simulate(scenario, planner).summary
    assert summary["outcome"] == "reached", summary
    assert summary["collisions"] == 0
