"""Perception backends: how the vision cones see the obstacles.

``spheres``  covering spheres, analytic (the paper's assumption);
``rays``     ray casting (and FCL capsules) against the obstacle meshes;
``depth``    a simulated depth camera, the cones read off the depth image.

:mod:`.arcs` holds the exact test of which boundaries a point cloud blocks (any sensor that
gives points can use it); :mod:`.tiles` the pixel tiles a depth scan culls with. Backends are
found by name through :data:`vcnav_perception.registry.perceptions`.
"""

from .arcs import blocked_by_points
from .base import Perception
from .depth import DepthPerception, DepthScanner, scan_depth
from .rays import RAY_METHODS, RayPerception
from .spheres import SpherePerception

__all__ = [
    "RAY_METHODS",
    "DepthPerception",
    "DepthScanner",
    "Perception",
    "RayPerception",
    "SpherePerception",
    "blocked_by_points",
    "scan_depth",
]
