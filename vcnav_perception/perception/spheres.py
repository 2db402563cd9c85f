"""``spheres`` perception: the paper's own assumption, obstacles as covering spheres.

Boundary ``k`` of cone ``c`` is blocked when segment ``P .. P + l_c d_ck`` comes within
``R_j + rho`` of the centre of some obstacle's covering sphere ``(c_j, R_j)``: the exact
distance from a segment to a sphere, minus the clearance ``rho``. ``range`` is where the
boundary ray enters a covering sphere within the boundary's reach ``l_c + rho`` (``inf``
otherwise).
Everything is known (the spheres are given, not sensed).
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from ..vision.cones import VisionCones, cone_frame
from ..vision.scan import ClearLength, ConeScan, check_scan_options
from ..world.geometry import segment_point_distance, swept_sphere_contact
from ..world.kinematics import VehicleState
from ..world.obstacles import ObstacleSet

__all__ = ["SpherePerception"]


class SpherePerception:
    """Cone scan against covering spheres (analytic, vectorised over obstacles and boundaries)."""

    name = "spheres"

    def __init__(
        self, obstacles: ObstacleSet, cones: VisionCones, clearance: float, unknown: str = "blocked"
    ):
        self.obstacles = obstacles
        self.cones = cones
        self.clearance = check_scan_options(clearance, unknown)
        self.unknown = unknown
        self.timings: dict[str, float] = {}
        self.frame = None  # no sensor image

    def scan(self, state: VehicleState, t: float) -> ConeScan:
        t0 = time.perf_counter()
        frame = cone_frame(state.heading)
        directions = self.cones.directions(frame)
        shape = self.cones.shape
        blocked = np.zeros(shape, dtype=bool)
        range_m = np.full(shape, np.inf)
        if len(self.obstacles):
            centers = self.obstacles.sphere_centers(t)
            radii = self.obstacles.radii
            reach = (
                self.obstacles.sphere_gaps(state.position, t)
                <= self.cones.max_length + self.clearance
            )
            if reach.any():
                c, r = centers[reach], radii[reach]
                gaps = segment_point_distance(
                    state.position, directions, self.cones.lengths[:, None], c
                )
                blocked = np.any(gaps <= r + self.clearance, axis=-1)
                range_m = swept_sphere_contact(state.position, directions, c, r).min(axis=-1)
                range_m[range_m > self.cones.lengths[:, None] + self.clearance] = np.inf
        known = np.ones(shape, dtype=bool)
        clear_length = self._clear_length(state.position, t)
        out = ConeScan.from_measurements(blocked, range_m, known, frame, self.unknown, clear_length)
        self.timings = {"scan": time.perf_counter() - t0}
        return out

    def _clear_length(self, position: NDArray[np.float64], t: float) -> ClearLength:
        """The scan's clear length: where a segment from ``position`` along each direction
        first comes within ``rho`` of a covering sphere (the swept sphere of radius
        ``rho``, :func:`swept_sphere_contact` on radii ``R_j + rho``), ``inf`` past its
        length."""
        origin = np.array(position, dtype=np.float64)
        centers = self.obstacles.sphere_centers(t) if len(self.obstacles) else np.empty((0, 3))
        radii = self.obstacles.radii + self.clearance if len(self.obstacles) else np.empty(0)

        def clear_length(
            directions: NDArray[np.float64], lengths: NDArray[np.float64]
        ) -> NDArray[np.float64]:
            d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
            span = np.broadcast_to(np.asarray(lengths, dtype=np.float64), (len(d),))
            if len(centers) == 0:
                return np.full(len(d), np.inf)
            first = swept_sphere_contact(origin, d, centers, radii).min(axis=-1)
            return np.where(first <= span, first, np.inf)

        return clear_length
