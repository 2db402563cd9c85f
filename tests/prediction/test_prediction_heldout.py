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
