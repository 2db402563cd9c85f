"""Predictive perception (issue 9, beyond the paper): a boundary is blocked when an obstacle
comes within ``rho`` of it *at the time the vehicle would be there*.

The paper's test (Ming & Huang 2021, Sec. 3) is instantaneous. Among obstacles that cross the
vehicle's path, the smallest free deviation then points where the obstacle is going, the
vehicle races it sideways, loses it abeam of the forward cones and turns back into it.
:class:`PredictivePerception` wraps any registered perception backend (the *base*) and, per
scan at time ``t``:

1. **senses**: the base takes its image (:class:`~.base.CameraPerception`: ``capture``), or
   scans as it always does (any other backend);
2. **predicts** the obstacles' extents as
:class:`~vcnav_perception.prediction.moving_spheres.MovingSpheres`
   (centres moving, radii growing with the look-ahead ``tau``), from one of two sources:

   ``tracked`` (:class:`TrackedSource`)
       a :class:`~vcnav_perception.prediction.tracking.Tracker` fed the base's depth frames and
       nothing
       else (it holds no reference to the scenario's obstacles); its confirmed tracks whose
       velocity is known, *in view or not* (a track persists ``persist_time`` after it was
       last seen, and beyond while it can still reach the vehicle's way to its goal as far
       as the cones look, :func:`reaching_path`: the memory of an obstacle now abeam), by
       :func:`~vcnav_perception.prediction.moving_spheres.spheres_from_tracks`, a
       remembered one held to where an obstacle no faster than ``v_obs`` can be since its
       last view (:func:`bounded_by_speed`). Needs a backend whose scans come with depth
       frames (``depth``, or a plug-in camera).
   ``oracle`` (:class:`OracleSource`)
       the simulator's true motion of every moving obstacle
       (:func:`~vcnav_perception.prediction.moving_spheres.oracle_spheres`), to study the method
       apart
       from tracking errors;

3. **leaves out of the instantaneous test what the prediction covers now**: on a camera
   backend, the pixels whose surface point lies inside a predicted sphere at ``tau = 0``
   (:func:`~vcnav_perception.prediction.tracking.tracked_pixels`) block nothing (they still give
   each
   boundary's ``range``); a base without a ``scan_frame`` is scanned again by
   :func:`~vcnav_perception.perception.depth.scan_depth` on its frame when any pixel is
   left out (the cost of a second scan). A backend without images (``spheres``, ``rays``)
   under the oracle is built on the static obstacles only, and the range to the moving
   ones' current spheres is merged into ``range``. Static surfaces, and obstacles not (yet)
   predicted, stay in the instantaneous test;
4. **blocks**, in addition, every boundary some predicted sphere comes within ``rho`` of at
   ``tau = s / V`` (arc length ``s``, ``V = v_avoid``, the speed the vehicle avoids at),
   exactly (:func:`~vcnav_perception.prediction.moving_spheres.blocked_boundaries`).

The scan's :attr:`PredictivePerception.prediction` (a
:class:`~vcnav_perception.prediction.moving_spheres.Prediction`) reaches the planner as
:attr:`Observation.prediction <vcnav_perception.planners.base.Observation>`: the
vision-cone planner reaches for the goal only when no predicted extent blocks the segment
toward it (:mod:`~vcnav_perception.planners.vcone`), so it does not turn into an obstacle it
remembers but no longer sees.

Selected by ``perception.prediction`` in scenario files (``perception.tracking`` holds the
tracker's settings, :class:`TrackingConfig`) and ``--prediction`` on the command line;
:func:`~vcnav_perception.registry.predictive_perception` builds the wrapper around a
registry entry.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._shared.constants import WORLD_UP
from .._shared.errors import InputError
from ..camera.frames import DepthFrame
from ..prediction.moving_spheres import (
    MovingSpheres,
    Prediction,
    blocked_boundaries,
    merge_blocked,
    oracle_spheres,
    pieces_blocked,
    spheres_from_tracks,
)
from ..prediction.tracking import Tracker, TrackerConfig, Tracks, tracked_pixels
from ..vision.cones import VisionCones, cone_frame
from ..vision.scan import ConeScan
from ..world.geometry import swept_sphere_contact
from ..world.kinematics import VehicleState
from ..world.obstacles import ObstacleSet, Static
from .base import CameraPerception, Perception
from .depth import scan_depth

__all__ = [
    "GoalPath",
    "OracleSource",
    "PredictivePerception",
    "TrackedSource",
    "TrackingConfig",
    "bounded_by_speed",
    "clear_of_vehicle",
    "reaching_path",
]

#: How far inside the clearance sphere of the vehicle a clipped extent stops, m
#: (:func:`clear_of_vehicle`): the boundaries' common start is then outside every piece.
VEHICLE_GAP = 0.01

BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrackingConfig:
    """``perception.tracking``: how ``prediction: tracked`` predicts from its tracks.

    Attributes
    ----------
    n_sigma : float
        Standard deviations of each track's position and velocity uncertainty added to its
        predicted radius and to the radius's growth per second of look-ahead
        (:func:`~vcnav_perception.prediction.moving_spheres.spheres_from_tracks`).
    every : int
        The tracker takes every ``every``-th frame; between, its tracks are predicted
        forward (the constant-velocity model) to each scan's time.
    tracker : TrackerConfig
        The tracker's own settings (file keys: its field names, beside ``n_sigma`` and
        ``every``). ``max_speed`` unset: the scenario's ``v_obs``.
    """

    n_sigma: float = 2.0
    every: int = 1
    tracker: TrackerConfig = field(default_factory=TrackerConfig)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.n_sigma) and self.n_sigma >= 0.0):
            raise InputError(f"must be a finite number >= 0, got {self.n_sigma}", field="n_sigma")
        if int(self.every) != self.every or self.every < 1:
            raise InputError(f"must be an integer >= 1, got {self.every}", field="every")

    #: The file keys: ``n_sigma``, ``every`` and every :class:`TrackerConfig` field.
    @staticmethod
    def keys() -> tuple[str, ...]:
        return ("n_sigma", "every", *(f.name for f in fields(TrackerConfig)))


def clear_of_vehicle(spheres: MovingSpheres, position: Any, clearance: float) -> MovingSpheres:
    """Tracked extents clipped so that none holds the vehicle at the scan time.

    A track's predicted radius is its extent plus ``n_sigma`` standard deviations of its
    position, which are large while it is seen only in part, or was when last seen (a
    remembered obstacle abeam). Once ``|P - c_j| <= r_j + rho`` the piece blocks every
    boundary at its common start ``P`` (``s = 0``): every cone is blocked whatever the
    direction, the planner falls back to the farthest measured range, and the fallback
    ignores *every* prediction, the well-tracked ones included (issue 20: held-out episode
    ``gen-s1-e00010``, a static L-block and a slow pillar remembered beside the UAV at
    2.9-3.3 m radius kept every cone blocked for 15 s, and the fallback flew into a
    crosser tracked to 0.05 m). The vehicle
    is where it is, and not inside an obstacle (else it has collided, whatever it does
    next), so a piece whose radius at ``tau = 0`` reaches it is cut to stop ``VEHICLE_GAP``
    short of the clearance sphere ``|P - c_j| - rho``; its growth is kept, so boundaries
    toward it stay blocked and those leading away faster than it grows are free.

    Parameters
    ----------
    spheres : MovingSpheres
        Predicted extents (pieces holding from ``tau = 0``; later pieces are left as they
        are).
    position : (3,) float
        ``P``, the vehicle's position at the scan time, m.
    clearance : float
        ``rho``, m.

    Returns
    -------
    MovingSpheres
        ``spheres`` itself when no piece reaches the vehicle.
    """
    if not len(spheres.radii):
        return spheres
    p = np.asarray(position, dtype=np.float64)
    room = np.linalg.norm(spheres.centers - p, axis=1) - clearance - VEHICLE_GAP
    clip = (spheres.tau_start <= 0.0) & (spheres.radii > room)
    if not clip.any():
        return spheres
    return replace(spheres, radii=np.where(clip, np.maximum(room, 0.0), spheres.radii))


def _enclosing_intersection(
    c1: FloatArray, r1: FloatArray, c2: FloatArray, r2: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The smallest sphere holding the intersection of balls ``(c1, r1)`` and ``(c2, r2)``,
    row by row ((K, 3) centres, (K,) radii, m), for intersecting balls.

    One ball inside the other: the inner one. Otherwise the intersection is a lens cut by
    the plane at ``x = (d^2 + r1^2 - r2^2) / (2 d)`` from ``c1`` toward ``c2`` (``d =
    |c2 - c1|``), whose rim has radius ``a = sqrt(r1^2 - x^2)``: the sphere on that rim holds
    both caps when ``0 <= x <= d`` (a cap of ball 1 beyond the plane is ``r1 - x <= a``
    high exactly when ``x >= 0``); with ``x < 0`` the lens holds a great circle of ball 1,
    which is then the smallest (``x > d``: of ball 2).
    """
    gap = c2 - c1
    d = np.linalg.norm(gap, axis=1)
    safe = np.where(d > 0.0, d, 1.0)
    x = (d * d + r1 * r1 - r2 * r2) / (2.0 * safe)
    rim = np.sqrt(np.maximum(r1 * r1 - x * x, 0.0))
    lens_c = c1 + (x / safe)[:, None] * gap
    first = (d + r1 <= r2) | (x < 0.0)
    second = ~first & ((d + r2 <= r1) | (x > d))
    centers = np.where(first[:, None], c1, np.where(second[:, None], c2, lens_c))
    radii = np.where(first, r1, np.where(second, r2, rim))
    return centers, radii


def bounded_by_speed(
    spheres: MovingSpheres, tracks: Tracks, max_speed: float | None, *, n_sigma: float = 2.0
) -> MovingSpheres:
    """Remembered tracks' extents held to where a body as fast as ``max_speed`` can be.

    A track last seen ``dt = t - last_seen`` ago (``t``: the snapshot's time) was, by its
    last view, within ``R_s = r + n_sigma sigma_s`` of its centre estimate then ``c_s``
    (``r`` its extent radius, ``sigma_s`` the per-axis position 1-sigma of its last view,
    :attr:`~vcnav_perception.prediction.tracking.Tracks.seen_covariance`); an obstacle
    no faster than ``max_speed`` (the scenario's ``v_obs``, a design bound) is then within
    ``R_s + max_speed dt`` of ``c_s``. The filter's grown extent (centre ``c_s + v dt``,
    radius ``r + n_sigma sigma(dt)``, the covariance predicted with ``accel_psd`` and the
    velocity's uncertainty) spreads without that bound (issue 20: ``2 sigma`` grew by
    0.4-0.6 m per second unseen for tracks whose velocity was known to 0.2-0.3 m/s, and
    chased a fleeing vehicle). Each remembered piece becomes the smallest sphere holding the
    intersection of the two balls (:func:`_enclosing_intersection`), and its growth with
    the look-ahead is at most ``max_speed``: it never exceeds ``R_s + max_speed dt``.
    Tracks seen at the snapshot's time are left as they are.

    Parameters
    ----------
    spheres : MovingSpheres
        :func:`spheres_from_tracks` of ``tracks`` at their own time (``source``: track ids).
    tracks : Tracks
        The snapshot the pieces were made of.
    max_speed : float or None
        m/s; ``None``: no bound, ``spheres`` is returned.
    n_sigma : float
        As :attr:`TrackingConfig.n_sigma`.

    Returns
    -------
    MovingSpheres
    """
    if max_speed is None or not len(spheres.radii) or tracks.seen_covariance is None:
        return spheres
    row = {int(i): k for k, i in enumerate(tracks.ids)}
    rows = np.array([row[int(i)] for i in spheres.source], dtype=np.intp)
    unseen = np.maximum(tracks.time - tracks.last_seen[rows], 0.0)
    remembered = unseen > 0.0
    if not remembered.any():
        return spheres
    seen_at = tracks.positions[rows] - tracks.velocities[rows] * unseen[:, None]
    seen_radius = tracks.radii[rows] + n_sigma * np.sqrt(tracks.seen_covariance[rows, 0, 0])
    reach = seen_radius + max_speed * unseen
    centers, radii = _enclosing_intersection(spheres.centers, spheres.radii, seen_at, reach)
    return replace(
        spheres,
        centers=np.where(remembered[:, None], centers, spheres.centers),
        radii=np.where(remembered, radii, spheres.radii),
        growth=np.where(remembered, np.minimum(spheres.growth, max_speed), spheres.growth),
    )


@dataclass(frozen=True)
class GoalPath:
    """The vehicle's way to its goal, as the tracked prediction's memory tests it
    (:func:`reaching_path`).

    Attributes
    ----------
    goal : (3,) float
        ``G``, m (world frame).
    speeds : tuple of float
        The speeds the vehicle may fly toward it, m/s (``v_max`` for the destination law,
        ``v_avoid`` while it avoids): each is tested.
    horizon : float
        Look-ahead, s: the way is the segment from the vehicle toward ``G`` of length
        ``min(|G - P|, V horizon)`` at each speed ``V``. The tracked prediction passes the
        cones' look-ahead, ``l_max / min(v_avoid, v_max)`` (:func:`reaching_path` says
        why); ``inf`` tests the whole way.
    clearance : float
        ``rho``, m.
    """

    goal: NDArray[np.float64]
    speeds: tuple[float, ...]
    horizon: float
    clearance: float

    def __post_init__(self) -> None:
        goal = np.asarray(self.goal, dtype=np.float64).reshape(3)
        object.__setattr__(self, "goal", goal)
        if not self.speeds or not all(np.isfinite(v) and v > 0.0 for v in self.speeds):
            raise InputError(f"must be speeds > 0 m/s, got {self.speeds}", field="speeds")
        if not self.horizon > 0.0:
            raise InputError(f"must be > 0 s, got {self.horizon}", field="horizon")
        if not (np.isfinite(self.clearance) and self.clearance >= 0.0):
            raise InputError(f"must be >= 0 m, got {self.clearance}", field="clearance")


def reaching_path(
    tracks: Tracks, position: Any, path: GoalPath, *, n_sigma: float = 2.0
) -> BoolArray:
    """Which tracks can still reach the vehicle on its way to the goal: (T,) bool.

    A track's predicted extent (:func:`spheres_from_tracks` at the snapshot's time, with
    the uncertainty the track had when it was last seen,
    :attr:`~vcnav_perception.prediction.tracking.Tracks.seen_covariance`, growing with the
    look-ahead by ``n_sigma`` of that velocity 1-sigma; clipped clear of the vehicle as the
    scan clips it, :func:`clear_of_vehicle`) reaches the way when it comes within ``rho``
    of the segment from ``P`` toward ``G`` at the time the vehicle, flying it at one of
    ``path.speeds``, would be there
    (:func:`~vcnav_perception.prediction.moving_spheres.segments_blocked`). One that has
    passed (the vehicle is ahead of it, or it is moving off the way) or has gone away no
    longer does. Tracks the prediction does not use (not moving, velocity unknown) reach
    nothing.

    Why the uncertainty as last seen, not as grown since: the question is whether the
    obstacle *as the tracker last saw it* has passed. The coasting filter's position
    1-sigma grows with the acceleration noise as ``t^1.5`` (0.05 m at the last view of
    ``rear_left_v050``, 0.95 m 5 s later, 8 m after 26 s, while the estimate stayed within
    0.2 m of the crosser), so with it every track out of view reaches the way for ever
    and only ``max_coast_std`` ends the memory, as fragile as ``persist_time`` (measured:
    collided at 1.0 and 2.0 m, avoided at 1.5 and 3.0 m). The uncertainty carried from
    the last view without acceleration noise (``q = 0``) kept the crosser beside a
    fleeing UAV until the run was trapped. (Those figures are of the noise model before
    ``accel_psd`` 1e-3.) The planner avoids a kept track with the filter's grown
    uncertainty, held to where the obstacle can physically be (:class:`TrackedSource`).

    Why the way as far as the cones look (``path.horizon``), not the whole way: the scan
    and the planner's goal test look no farther (boundaries of at most ``l_max`` at
    ``v_avoid``, the goal segment of at most ``l_max`` at ``v_max``), so a track reaching
    the way only beyond them changes nothing the vehicle does now, while it is kept; and
    a track whose velocity is known to 0.2-0.3 m/s grows by ``n_sigma`` times that per
    second of look-ahead, so on a way of 20-30 s it reaches the way wherever it is. Tested
    on the whole way, such tracks were kept for the rest of the flight, avoided with
    extents growing at 0.4-0.6 m/s, and chased the vehicle off its goal until the run was
    trapped (issue 20: held-out episodes ``gen-s1-e00021``, ``gen-s1-e00051``,
    ``gen-s3-e00000``, ``-e00003``, ``-e00030``; each reaches with the cones' look-ahead).
    The cost: an obstacle that reaches the way only beyond the cones' look-ahead is
    remembered for ``persist_time`` after its last view and no longer (on the crossing
    family no flight changed outcome; the rear crossers are kept while they close on the
    near way).

    Parameters
    ----------
    tracks : Tracks
        A snapshot, at its own time.
    position : (3,) float
        ``P``, the vehicle's position at the snapshot's time, m.
    path : GoalPath
    n_sigma : float
        As :attr:`TrackingConfig.n_sigma`.
    """
    out = np.zeros(len(tracks), dtype=bool)
    p = np.asarray(position, dtype=np.float64).reshape(3)
    to_goal = path.goal - p
    distance = float(np.linalg.norm(to_goal))
    if not len(tracks) or not distance > 0.0:
        return out
    direction = to_goal / distance
    if tracks.seen_covariance is not None:
        tracks = replace(tracks, covariance=tracks.seen_covariance)
    spheres = clear_of_vehicle(
        spheres_from_tracks(tracks, tracks.time, n_sigma=n_sigma), p, path.clearance
    )
    row = {int(i): k for k, i in enumerate(tracks.ids)}
    blocking = np.zeros(len(spheres), dtype=bool)
    for v in path.speeds:  # one exact test per piece and speed, every piece at once
        length = min(distance, v * path.horizon)
        blocking |= pieces_blocked(p, direction, length, v, spheres, path.clearance)
    for j in np.flatnonzero(blocking):
        out[row[int(spheres.source[j])]] = True
    return out


# --------------------------------------------------------------------------- sources
class TrackedSource:
    """Predicted extents from tracks of the depth stream (``prediction: tracked``).

    Holds a :class:`~vcnav_perception.prediction.tracking.Tracker` and nothing of the scene: what it
    knows comes from the frames :meth:`predict` is given.

    Each track is predicted with the filter's covariance at the time asked: a track in view
    with that of this frame, a remembered one (out of view, hidden) with the uncertainty of
    its last view grown by the acceleration noise since (an unseen obstacle may have
    turned), moved along its velocity estimate and growing with the look-ahead by
    ``n_sigma`` of that velocity 1-sigma. Whether a remembered track is kept is decided on
    the uncertainty of its last view instead (:func:`reaching_path`). Avoiding the extent
    of the last view only (an earlier rule of this package) let ``fig13_multi_crowd`` fly
    into its L-block with ``vcone-modified`` (clearance -0.020 m) once the noise model
    made the sigmas consistent; with the grown extent it passes 0.78 m away and the rear
    crossers at ``v_obs`` are still avoided (measured on this package's crossing family).
    The grown extent of a track out of view is held to where an obstacle no faster than
    the tracker's ``max_speed`` (the scenario's ``v_obs``) can be since its last view
    (:func:`bounded_by_speed`): the Gaussian growth alone has no such bound.

    Parameters
    ----------
    config : TrackingConfig
    path : GoalPath, optional
        The vehicle's way to its goal: a track out of view is remembered while it can still
        reach it (:func:`reaching_path`, the tracker's ``reaches_path``), beyond
        ``persist_time``. ``None``: ``persist_time`` alone.

    Attributes
    ----------
    tracks : Tracks or None
        The tracks at the last :meth:`predict`'s time (updated or predicted forward).
    """

    name = "tracked"

    def __init__(self, config: TrackingConfig, path: GoalPath | None = None):
        self.config = config
        self.path = path
        self.tracker = Tracker(config.tracker)
        self.tracks: Tracks | None = None
        self._updated: Tracks | None = None  # the last snapshot the tracker made
        self._frames = 0

    def predict(self, frame: DepthFrame | None, t: float) -> MovingSpheres:
        """Take ``frame`` (every ``every``-th call) and return the tracks' extents at ``t``."""
        if frame is None:
            raise InputError(
                "prediction: tracked needs depth frames; this backend's scans have none",
                field="perception.prediction",
            )
        if self._updated is None or self._frames % self.config.every == 0:
            reach = None
            path, pose = self.path, frame.T_world_cam
            if path is not None and pose is not None:
                position = np.asarray(pose, dtype=np.float64)[:3, 3]

                def reach(tracks: Tracks) -> BoolArray:
                    return reaching_path(tracks, position, path, n_sigma=self.config.n_sigma)

            self._updated = self.tracker.update(frame, reaches_path=reach)
        self._frames += 1
        self.tracks = self._updated.predicted(t)
        # avoided with the filter's covariance, grown while a track coasts (class docstring)
        # and held to where an obstacle no faster than max_speed can be (bounded_by_speed)
        spheres = spheres_from_tracks(self.tracks, t, n_sigma=self.config.n_sigma)
        return bounded_by_speed(
            spheres, self.tracks, self.config.tracker.max_speed, n_sigma=self.config.n_sigma
        )


class OracleSource:
    """Predicted extents from the simulator's true motion of the moving obstacles
    (``prediction: oracle``).

    Parameters
    ----------
    obstacles : ObstacleSet
        Every obstacle of the scenario; the static ones are left to the base backend.
    horizon : float
        Look-ahead the prediction must cover, s (the outer cone's length over the slowest
        speed it is tested at).
    """

    name = "oracle"

    def __init__(self, obstacles: ObstacleSet, horizon: float):
        self.moving = ObstacleSet([o for o in obstacles if not isinstance(o.motion, Static)])
        self.horizon = float(horizon)
        self.tracks: Tracks | None = None

    def predict(self, frame: DepthFrame | None, t: float) -> MovingSpheres:
        return oracle_spheres(self.moving, t, self.horizon)


# --------------------------------------------------------------------------- the wrapper
class PredictivePerception:
    """A perception backend with predictive cones (module docstring): any ``base`` backend
    plus a ``source`` of predicted extents.

    Parameters
    ----------
    base : Perception
        The backend that senses the scene (for the oracle without images: built on the
        static obstacles only).
    source : TrackedSource or OracleSource
    speed : float
        ``V``, m/s, the speed the cone boundaries are tested at (``v_avoid``).
    base_without_predicted : bool
        The base was built without the obstacles the source predicts (the oracle on a
        backend without images): nothing of theirs is left out of its scan, and the range
        to their current spheres is merged into ``range``.

    Attributes
    ----------
    name, cones, clearance
        The base's.
    prediction : Prediction or None
        What the last :meth:`scan` predicted (for the planner).
    timings : dict
        Seconds of the last scan: ``render`` and ``scan`` (the base's), ``track`` (the
        source, and the pixels it covers), ``predict`` (the predictive test).
    """

    def __init__(
        self,
        base: Perception,
        source: TrackedSource | OracleSource,
        speed: float,
        *,
        base_without_predicted: bool = False,
    ):
        self.base = base
        self.base_without_predicted = base_without_predicted
        self.source = source
        self.speed = float(speed)
        self.name = base.name
        self.cones: VisionCones = base.cones
        self.clearance = float(base.clearance)
        self.prediction: Prediction | None = None
        self.timings: dict[str, float] = {}
        self._camera = isinstance(base, CameraPerception)

    @property
    def frame(self) -> DepthFrame | None:
        """The base's frame behind the last scan (``None`` without images)."""
        return self.base.frame

    @property
    def render(self) -> str:
        """What the base renders (``full`` or ``scan``, :class:`~.depth.DepthPerception`);
        ``scan`` is refused under ``prediction: tracked`` (the tracker segments the whole
        image). Under the oracle a scan-only base gives the same scan: the pixels left out
        only unblock, and the window holds every pixel that can block."""
        return str(getattr(self.base, "render", "full"))

    @render.setter
    def render(self, mode: str) -> None:
        if mode == "scan" and isinstance(self.source, TrackedSource):
            raise InputError(
                "scan is not possible with prediction: tracked (the tracker segments the "
                "whole image); use full or auto",
                field="render",
            )
        if hasattr(self.base, "render"):
            base: Any = self.base
            base.render = mode
        elif mode == "scan":
            raise InputError(f"the {self.name} backend renders full frames only", field="render")

    @property
    def scan_only_possible(self) -> bool:
        """True when :attr:`render` may be ``scan`` (not tracked, a base that can)."""
        if isinstance(self.source, TrackedSource):
            return False
        return bool(getattr(self.base, "scan_only_possible", False))

    @property
    def tracks(self) -> Tracks | None:
        """The tracks behind the last scan (``prediction: tracked``), else ``None``."""
        return self.source.tracks

    def scan(self, state: VehicleState, t: float) -> ConeScan:
        """The predictive scan of ``state`` at time ``t`` (module docstring, steps 1-4)."""
        base: Any = self.base
        if self._camera:
            frame: DepthFrame | None = base.capture(state, t)
            measured = None
        else:
            measured = base.scan(state, t)
            frame = base.frame
        sensed = {k: v for k, v in base.timings.items() if k in ("render", "scan")}
        t1 = time.perf_counter()
        spheres = self.source.predict(frame, t)
        if isinstance(self.source, TrackedSource):
            spheres = clear_of_vehicle(spheres, state.position, self.clearance)
        ignore = None
        if frame is not None and not self.base_without_predicted:
            depth, pose = frame.depth, frame.T_world_cam
            if depth is not None and pose is not None:
                now, radii, holds = spheres.at(0.0)
                reach = self.cones.max_length + self.clearance
                ignore = tracked_pixels(
                    depth, frame.camera, pose, now[holds], radii[holds], max_depth=reach
                )
        t2 = time.perf_counter()
        if measured is None:  # a camera backend: one scan, of the image with ignore
            measured = base.scan_frame(frame, state, ignore=ignore, clear_length=True)
            sensed["scan"] = base.timings.get("scan", time.perf_counter() - t2)
        elif frame is not None and ignore is not None and np.any(ignore):
            measured = self._rescan(frame, state, measured, ignore)
            sensed["scan"] = sensed.get("scan", 0.0) + time.perf_counter() - t2
        t3 = time.perf_counter()
        if self.base_without_predicted and len(spheres):
            measured = self._with_contact_range(measured, state, spheres)
        world = cone_frame(state.heading)
        predicted = blocked_boundaries(
            self.cones, world, state.position, self.speed, spheres, self.clearance
        )
        out = merge_blocked(measured, predicted)
        self.prediction = Prediction(self.source.name, float(t), spheres, self.clearance)
        self.timings = {**sensed, "track": t2 - t1, "predict": time.perf_counter() - t3}
        return out

    def _rescan(
        self, frame: DepthFrame, state: VehicleState, measured: ConeScan, ignore: BoolArray
    ) -> ConeScan:
        """A base without ``scan_frame``: its frame scanned by :func:`scan_depth` with the
        ``ignore`` pixels left out, at the base's clearance, unknown policy and ranges."""
        pose = np.asarray(frame.T_world_cam)
        r_wc = pose[:3, :3]
        base: Any = self.base
        scan = scan_depth(
            np.asarray(frame.depth),
            frame.camera,
            self.cones,
            heading_cam=r_wc.T @ state.heading,
            up_cam=r_wc.T @ WORLD_UP,
            clearance=self.clearance,
            unknown=measured.unknown,
            sampling=getattr(base, "sampling", "bilinear"),
            min_range=getattr(base, "min_range", 0.0),
            max_range=getattr(base, "max_range", np.inf),
            ignore=ignore,
            clear_length=True,
        )
        return scan.in_parent(r_wc)

    def _with_contact_range(
        self, measured: ConeScan, state: VehicleState, spheres: MovingSpheres
    ) -> ConeScan:
        """``range`` of a base without images (built without the predicted obstacles) with
        the distance to the predicted spheres at ``tau = 0`` merged in, as the ``spheres``
        backend measures it (the fallback direction reads it)."""
        now, radii, holds = spheres.at(0.0)
        if not np.any(holds):
            return measured
        directions = self.cones.directions(measured.frame)
        contact = swept_sphere_contact(state.position, directions, now[holds], radii[holds])
        contact = contact.min(axis=-1)
        contact[contact > self.cones.lengths[:, None] + self.clearance] = np.inf
        range_m = np.where(measured.known, np.fmin(measured.range, contact), np.nan)
        return ConeScan.from_measurements(
            measured.blocked_measured,
            range_m,
            measured.known,
            measured.frame,
            measured.unknown,
            measured.clear_length,
        )
