"""The 3D vision-cone method (Ming & Huang, "A 3D Vision Cone Based Method for Collision Free
Navigation of a Quadcopter UAV among Moving Obstacles", Drones 5(4), 134, 2021).

Each step the vehicle scans its cones (:mod:`vcnav_perception.vision.scan`) and either

* **avoids**: steers toward ``a_opt`` from
:func:`~vcnav_perception.vision.selection.select_direction`
  with ``w = W_max H(a, a_opt)`` (eq. 9-11) at ``V = v_avoid in (v_obs, v_max]``; when every
  boundary is blocked it takes the selection's fallback direction, also at ``v_avoid``
  (the paper gives no answer there; its avoidance speed range is ``(V_obs, V_max]``, and at
  ``V_min < v_obs`` any obstacle could catch the vehicle; with a prediction the fallback is
  the candidate the vehicle gets farthest along, at ``v_avoid``, before a predicted extent
  or a measured surface comes within ``rho``: :mod:`~vcnav_perception.vision.selection`); or
* **reaches for the goal**: ``w = W_max H(a, b)``, ``b = (G - P)/|G - P|``, ``V = v_max``
  (eq. 12-13).

Switching between the two:

``vcone`` (the paper's original rule)
    reach for the goal only when **no** cone sees an obstacle;
``vcone-modified`` (the paper's modification)
    reach for the goal as soon as the **innermost** cone is clear.

With a predictive perception (``perception.prediction: oracle | tracked``, beyond the paper)
the observation carries the predicted obstacle extents, those out of the field of view
included (:attr:`Observation.prediction <vcnav_perception.planners.base.Observation>`). Both
rules then also require that none of them blocks the way to the goal: the segment from ``P``
toward ``b`` of length ``min(l_max, |G - P|)``, flown at ``v_max``, tested at the time the
vehicle would be at each of its points (:meth:`Prediction.blocks
<vcnav_perception.prediction.moving_spheres.Prediction.blocks>`). Otherwise an obstacle that has
left the
forward cones (abeam, behind) is invisible to the switching rule, and the destination law
turns the vehicle into it. For the original rule this is its "no cone sees an obstacle"
extended to the obstacles the perception remembers but no longer sees.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._shared.errors import InputError, one_of
from ..vision.cones import VisionCones
from ..vision.selection import ALL_FREE_POLICIES, select_direction
from ..vision.steering import destination_direction, smc_turn_rate
from ..world.kinematics import Command, VehicleLimits
from .base import Observation

__all__ = ["SWITCHING_RULES", "VConePlanner"]

SWITCHING_RULES = {"vcone": "original", "vcone-modified": "modified"}


@dataclass(eq=False)
class VConePlanner:
    """Vision-cone planner with the original or the modified switching rule.

    Parameters
    ----------
    cones : VisionCones
    limits : VehicleLimits
    v_avoid : float
        Avoidance speed, m/s, in ``(v_obs, v_max]`` (checked by the scenario).
    switching : {'original', 'modified'}
    all_free : {'keep-heading', 'run-middle'}
        What a fully free cone gives while avoiding (see :mod:`~vcnav_perception.vision.selection`).
    """

    cones: VisionCones
    limits: VehicleLimits
    v_avoid: float
    switching: str = "modified"
    all_free: str = "keep-heading"
    uses_scan: bool = True
    uses_spheres: bool = False

    @property
    def name(self) -> str:
        return "vcone" if self.switching == "original" else "vcone-modified"

    def goal_is_clear(self, observation: Observation) -> bool:
        """The switching rule: may the vehicle reach for the goal now? (With a prediction:
        and no predicted extent blocks the way to the goal; module docstring.)"""
        scan = observation.scan
        if scan is None:
            raise ValueError(f"{self.name} needs observation.scan (uses_scan is True)")
        clear = not scan.any_blocked if self.switching == "original" else scan.cone_clear(0)
        prediction = observation.prediction
        if not clear or prediction is None:
            return clear
        position = observation.state.position
        length = min(self.cones.max_length, float(np.linalg.norm(observation.goal - position)))
        if not length > 0.0:
            return True
        b = destination_direction(position, observation.goal)
        blocked = prediction.blocks(position, b, length, self.limits.v_max)
        return not bool(blocked)

    def __post_init__(self) -> None:
        if self.switching not in ("original", "modified"):
            raise InputError(
                f"must be 'original' or 'modified', got {self.switching!r}", field="switching"
            )
        if self.all_free not in ALL_FREE_POLICIES:
            raise InputError(one_of(ALL_FREE_POLICIES, self.all_free), field="all_free")
        self.timings: dict[str, float] = {}

    def reset(self) -> None:
        """The planner keeps no state between steps; nothing to clear."""

    def command(self, observation: Observation) -> Command:
        t0 = time.perf_counter()
        state = observation.state
        a = state.heading
        b = destination_direction(state.position, observation.goal)
        clear = self.goal_is_clear(observation)  # raises without a scan
        scan = observation.scan
        choice = None
        if not clear and scan is not None:
            prediction = observation.prediction
            first_contact = None
            if prediction is not None:
                position, v_avoid = state.position, self.v_avoid

                def first_contact(
                    directions: NDArray[np.float64], lengths: NDArray[np.float64]
                ) -> NDArray[np.float64]:
                    return prediction.first_contact(position, directions, lengths, v_avoid)

            choice = select_direction(
                scan,
                self.cones,
                goal_direction=b,
                all_free=self.all_free,
                first_contact=first_contact,
                clearance=0.0 if prediction is None else prediction.clearance,
            )
        t1 = time.perf_counter()
        if choice is None:
            out = Command(
                self.limits.v_max, smc_turn_rate(a, b, self.limits.w_max), b, "destination", -1
            )
        else:
            w = smc_turn_rate(a, choice.direction, self.limits.w_max)
            mode = "fallback" if choice.fallback else "avoidance"
            out = Command(self.v_avoid, w, choice.direction, mode, choice.cone)
        self.timings = {"select": t1 - t0, "control": time.perf_counter() - t1}
        return out
