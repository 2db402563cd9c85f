"""What every perception backend provides, and what a camera backend may add."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..camera.frames import DepthFrame
from ..vision.cones import VisionCones
from ..vision.scan import ConeScan
from ..world.kinematics import VehicleState

__all__ = ["CameraPerception", "Perception"]


class Perception(Protocol):
    """Scans the vision cones of a vehicle among the obstacles at time ``t``.

    Attributes
    ----------
    name : str
        The backend's name (as in :data:`~vcnav_perception.registry.perceptions`), reported in
        ``summary.json``.
    cones : VisionCones
        The cones it scans.
    clearance : float
        Its perception clearance ``rho``, m.
    timings : dict
        Seconds spent by the last :meth:`scan`, split into named phases (``render``,
        ``scan``).
    frame : DepthFrame or None
        The sensor image the last scan was read from (``None`` for backends without one);
        recorders and videos take it from each step's
        :class:`~vcnav_perception.simulation.StepRecord`.

    Methods
    -------
    scan(state, t)
        The :class:`ConeScan` of ``state`` (a :class:`VehicleState`) at time ``t`` s, its
        frame expressed in the world.

    Notes
    -----
    A backend whose scans come with a :attr:`frame` (pose and timestamp set) can be tracked
    (``perception.prediction: tracked``, :mod:`~vcnav_perception.perception.predictive`)
    with no change; one that also splits its scan into :class:`CameraPerception`'s
    ``capture`` and ``scan_frame`` is tracked at the cost of one scan instead of two.
    """

    name: str
    cones: VisionCones
    clearance: float
    timings: dict[str, float]

    @property
    def frame(self) -> DepthFrame | None: ...

    def scan(self, state: VehicleState, t: float) -> ConeScan: ...


@runtime_checkable
class CameraPerception(Protocol):
    """A camera backend's scan in two parts: ``scan(state, t)`` is ``scan_frame(capture(state,
    t), state)``.

    Methods
    -------
    capture(state, t)
        The :class:`DepthFrame` the camera takes at ``state`` and time ``t`` (with
        ``T_world_cam`` and ``timestamp``), also kept as ``frame``; its seconds as
        ``timings['render']``.
    scan_frame(frame, state, *, ignore=None, clear_length=False)
        The world-frame :class:`ConeScan` of ``state`` read off a captured ``frame``;
        ``ignore`` (H, W) bool marks pixels whose points block nothing but still give
        ``range`` (:func:`~vcnav_perception.perception.depth.scan_depth`); with
        ``clear_length`` the scan carries its ``clear_length`` (the predictive fallback
        reads it); its seconds as ``timings['scan']``.
    """

    def capture(self, state: VehicleState, t: float) -> DepthFrame: ...

    def scan_frame(
        self,
        frame: DepthFrame,
        state: VehicleState,
        *,
        ignore: NDArray[np.bool_] | None = None,
        clear_length: bool = False,
    ) -> ConeScan: ...
