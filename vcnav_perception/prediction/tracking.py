"""Obstacle tracking from a depth stream: clusters, association, constant-velocity Kalman
filters, memory out of view (issue 9). Uses the depth frames and the camera pose only,
never the simulator's truth (:class:`TrackEvaluator` compares against it afterwards).

Per frame (:meth:`Tracker.update`):

1. **Points** (:func:`decimate_depth`, the tracker's own preprocessing of what a real
   sensor gives it). One depth per ``stride x stride`` block, from four samples (rows and
   columns at offsets ``0`` and ``stride // 2``; the block's ray passes through their
   middle). A sample is *near* when its z-depth is in ``[min_range, max_range]``, *far*
   when beyond (``+inf``, no return, included) and *unknown* otherwise (``NaN``, below
   ``min_range``). A block is *valid* when it has near samples at least as many as far
   ones, and takes their median (two near samples more than a depth step apart straddle an
   edge: the nearer one, so no depth between two surfaces is made up); else it is
   background when far samples outnumber unknown ones, else *unknown*. So a lone dropout
   or shadow pixel leaves no hole (issue 20: with every 4th pixel of every 4th row, 2 %
   dropout put a hole beside nearly every obstacle, cutting it, and no track started), and
   the median of four halves the axial noise that breaks the joins of step 2 on far
   surfaces (the d435 model's 0.24 m at 8 m against a 0.5 m step there).
2. **Segmentation** (:func:`detect_obstacles`), ``segmentation='image'`` (the default):
   connected components of the decimated image, 4-neighbours joined when both are valid and
   their depths differ by at most ``depth_jump + depth_jump_ratio * min(z1, z2)`` (a surface
   inclined at ``phi`` to the view ray steps by ``z (stride / f) tan(phi)`` between
   neighbours, so the ratio admits ``tan(phi) <= depth_jump_ratio f / stride``: 76 degrees
   by default). The graph is labelled as an image of twice the size (pixels at even, joins
   at odd positions) by ``scipy.ndimage.label``, on the valid pixels' bounding box only.
   ``segmentation='dbscan'`` runs Open3D's ``cluster_dbscan`` on the camera-frame points
   instead (``dbscan_eps``). The default was chosen by measurement
   (:mod:`vcnav_perception.bench.tracking`, which has the numbers): on 1894 obstacle views
   of the crossing family and the built-in scenarios both find 98.5-99.6 % of the obstacles
   whole, and ``image`` is about 4x faster.
3. **One sphere per cluster**, from the camera centre and the cluster's points. The axis
   ``m`` is the unit mean of the points' view directions, moved to the middle of their
   extent in the tangent plane at ``m``; ``alpha`` is the *narrower* of the two angular
   half-extents there (plus half a decimated pixel: the outline lies between the last pixel
   on the object and the first off it). The sphere of angular radius ``alpha`` about ``m``
   has its centre at ``d m`` and radius ``d sin alpha``; a point seen at angle ``beta``
   from ``m`` lies on it at range ``d (cos beta - sqrt(sin^2 alpha - sin^2 beta))``, so
   every point gives a ``d``, and the cluster's ``d`` is the median of those of its inner
   points (``sin beta <= 0.7 sin alpha``, where an error in ``alpha`` moves them least).
   Exact for a sphere seen whole (within a decimated pixel's footprint,
   ``tests/prediction/test_tracking.py``), and for an elongated object (a pillar) the narrower
   extent gives its depth better than the wider one. The mean of the points instead lies ``~R/2``
   toward the camera and turns with the viewpoint, which a moving UAV would read as
   velocity; the nearest point alone (the estimate before issue 20) takes the lowest of
   the points' noise: through the d435 model the centre error in clutter was 0.18-0.32 m.
   The extent is that radius or the farthest point from the centre, whichever is larger.
4. **Static surfaces and partial views.** A cluster whose extent exceeds
   ``max_object_radius`` is a *surface* (ground, wall, a near obstacle filling the view): it
   is never tracked, and stays for the instantaneous scan of the measured points (what moves
   with the UAV's view of a wall is the window, not the wall). A cluster is *truncated* when
   one of its pixels is on the image border or next to a nearer surface of another
   cluster, or when more than ``unknown_outline_share`` of its outline pixels lie next to
   unknown ones (a blank band across it; not a shadow's sliver beside it): its centre is
   biased toward its visible part. So is a cluster cut by the range limit when
   ``range_limit`` is given (``min(max_range, range_limit)``): one of its pixels within a
   depth step (``depth_jump + depth_jump_ratio`` times the limit) of it beside a pixel with
   nothing in range; the part of the object beyond the limit is not seen. Measured (issue
   20, ``d435+dropout:0.02``, ``range_limit`` 10): in ``pillars_head_on_v050`` a pillar
   4 m tall seen from a UAV pitched down came into the 10 m range top first, its centre
   estimate moved down at 0.5 m/s as more of it came into range, and it was a moving track
   for 96 frames; with the range cut it is none, and the velocity error p95 of the mover
   fell from 0.43 to 0.02 m/s (0.45 to 0.02 in ``furnished_front_left_v050``), but a mover
   coming into range is then tracked only once whole, and the share of its frames in view
   with a moving track fell from 0.93 to 0.72 (0.90 to 0.57): not the default. Cut by the
   image border or the range limit (an obstacle entering or leaving the view) it only keeps
   its track alive;
   cut otherwise (an occluder) it corrects the track's position, with a standard deviation
   of ``truncated_std`` times its extent, but not its velocity. Only whole views start
   tracks. The nearer surface must be a cluster (``min_cluster_points`` or more): the
   few blocks that noise splits off a far object's own limb are not an occluder (issue
   20: through ``d435``, 0.3-0.4 m axial noise per pixel at 9-10 m, they cut a mover's
   view on about half of the frames after it came into range, and its velocity became
   known 2-4 frames later; 28 of 61 missed frames on ten clutter flights, dropout 2 %).
   Measured (``bench_tracking run``): letting partial views correct the velocity as
   whole ones do raised the 95th-percentile velocity error on five single-obstacle crossing
   cases from 0.06-0.10 to 0.14-0.24 m/s, and in ``fig10_crowd_a`` tracks that left the
   view with such velocities drifted 1.4-2.3 m from their obstacles while out of view.
5. **Association**: Hungarian assignment (``scipy.optimize.linear_sum_assignment``) of the
   non-surface clusters to the tracks predicted to the frame time, cost the squared
   Mahalanobis distance ``|z - x|^2 / S`` of the centres (``S = P_pp + sigma^2``, per axis),
   gated at ``gate`` (chi-square, 3 degrees of freedom: 16.27 is 99.9 %). A cluster whose
   sphere holds the centres of two confirmed tracks is several obstacles seen as one
   (touching in the image at similar depths): it updates nothing. An unassigned cluster
   whose centre lies inside a track's extent is a fragment of it (split by an occluder) and
   starts nothing.
6. **Filter**: per track a constant-velocity Kalman filter on the centre (the continuous
   white-noise acceleration model; Bar-Shalom, Li & Kirubarajan, *Estimation with
   Applications to Tracking and Navigation*, Wiley 2001, Sec. 6.2.2):

       x = (p, v),  F = [[1, dt], [0, 1]],  Q = q [[dt^3 / 3, dt^2 / 2], [dt^2 / 2, dt]]

   per axis, with ``q = accel_psd`` (m^2/s^3) and a whole view's centre measured at range
   ``d`` with standard deviation
   ``sqrt(measurement_std^2 + (measurement_std_per_m2 d^2)^2 + (elongation_std e)^2)``
   (a cut view: at least ``truncated_std`` times its extent). ``e``
   (:attr:`Detections.elongation`) is the radius of the sphere of the view's wider angular
   half-extent minus that of its narrower one (step 3 fits the narrower): 0 for a sphere,
   within a decimated pixel; for an elongated or holed outline (a ring edge-on, a pillar, a
   rock) it is of the order of how far the true centre may lie behind the fitted sphere's,
   the error that does not shrink with the depth noise and turns with the view. Taken from
   the outline's angles, not the depths, it does not grow with a sensor's noise (the median
   absolute deviation of the points' centre ranges was measured as a second shape term and
   not kept: through ``d435`` it is the points' depth noise, which the median already
   reduces, and it put every position error of a sphere within 1 sigma). The noise is
   isotropic, so the three axes share one 2x2 covariance: tracks are filtered as
   ``(T, 2, 2)`` arrays. The noise model is chosen so that the filter's sigmas are
   *consistent* with its errors, as
   ``python -m vcnav_perception.bench.tracking consistency`` measures them (the frames of a
   flight replayed through the old and the current settings; per-axis error over sigma of
   the moving tracks matched to moving obstacles): the settings before issue 20's item 6
   (``measurement_std`` 0.1 m, ``accel_psd`` 0.01, no range term; steady-state sigmas 0.047
   m and 0.086 m/s per axis) put 94-98 % of the velocity errors within 1 sigma (68 % when
   consistent) and gave a mean normalised error squared of 0.22-0.25 per axis on crossing,
   clutter (``d435``) and built-in flights: the sigmas were about twice the errors, and the
   predicted extents (grown by ``n_sigma`` of them) fat. The measured whole-view centre error
   per axis (68th percentile) grows with range: 0.017, 0.019 and 0.029 m at 3-5, 5-7 and
   7-12 m on two clutter flights through ``d435``; with the crossing family's rock and ring
   and the built-in boxes 0.04-0.13 m (their sphere centres' offset from the covering
   sphere's included).
   The defaults (0.05 m, 5e-4 1/m, ``q`` 1e-3: steady-state sigmas 0.021-0.028 m and
   0.031-0.034 m/s per axis at 3-10 m) were chosen on ten crossing flights, four clutter
   flights (``d435``, ``d435+dropout:0.02``, ``kinect_v1``) and four built-in scenarios
   (oscillating and back-and-forth obstacles among them). Replayed on ``left_v035``,
   ``rock_left_v050``, ``ring_front_left_v035`` and ``fig12_crowd_c``, the velocity errors
   within 1 / 2 sigma went from 97 / 99 % to 79 / 94 % (``none``) and from 96 / 98 % to
   81 / 93 % (``d435``), the mean square over sigma squared from 0.22-0.27 to 0.99-1.13 per
   axis; on two clutter flights (``corridor_left_v035``, ``pillars_rear_right_v035``,
   ``d435``; constant-velocity movers) from 98 / 99 % to 96 / 97 %, 0.11 to 0.37: wider
   than their errors still. The error distribution is heavy-tailed (most errors far
   inside 1 sigma, a few far outside), so no Gaussian model matches both shares; ``q`` is
   the one that keeps the 2-sigma share near its 95 % on the manoeuvring obstacles (``q``
   3e-4 brings it to 85 % there; constant-velocity crossers alone would take less). Not
   consistent: ``kinect_v1`` (velocity 62 / 72 % within 1 / 2 sigma on the same flights,
   82 / 93 % before): its whole views' centre errors are 0.11 m at 3-5 m and 0.26 m at
   5-7 m (near and beyond its 4 m range limit, where obstacles are seen in part), more than
   the range term fits; and the centres of elongated or holed shapes (rock,
   ring), whose sphere centre stands off the covering sphere's by more than the sigmas
   (their extents cover the offset).
   The shape term (``elongation_std`` 1: the offset is of the order of ``e``, not fitted)
   came after two held-out collisions with a ring crosser whose position errors were 5-11
   sigmas. On the crossings of ``tests/prediction/test_tracking.py`` (``_shape_errors``:
   each of the generator's shapes, three orientations and sizes, no sensor noise) the
   position NEES per axis went from 31 to 1.8 (ring), 34 to 2.0 (pillar), 13 to 3.5 (rock),
   7.9 to 1.6 (cylinder), 3.0 to 0.7 (capsule), sphere unchanged (0.27); not fixed: the box
   (66 to 54) and the L-block (33 to 12), whose outlines are about as wide as high while
   their centres are off by a tenth of their size (through ``d435`` alike). Replayed
   (``bench_tracking consistency`` on ``ring_front_left_v035``, ``l_block_right_v035``,
   ``left_v035``), position within 1 / 2 sigma and NEES per axis: ``d435`` 0.64 / 0.73 /
   12.0 without the term, 0.77 / 0.88 / 1.26 with it (velocity NEES 2.18 to 0.42);
   ``kinect_v1`` 0.50 / 0.58 / 9.6 to 0.65 / 0.83 / 2.7 (velocity 11.5 to 3.0; the old
   settings 2.0 and 2.1): ``kinect_v1`` stays overconfident, its whole views' centre error
   (0.12 m at 3-5 m, near its 4 m range limit) above what the range term fits. Its
   cost in closed loop (``vcnav compare``, ``prediction: tracked``): the ring, rock,
   L-block and pillar crossers of the crossing family reach without collision with and
   without it (24 of 24 flights), 0-6 % slower, passing 0.03-1.4 m farther; but in
   ``fig13_multi_crowd`` the wider predicted spheres of the third row (oscillating
   L-block and rock beside a sphere) closed its gaps and both planners were trapped
   (without the term they reached the goal in 67 s), until the memory of a remembered
   track was bounded to the cones' look-ahead (``perception/predictive.py``): with both,
   both reach (74.8 s and 70.1 s, 1.0 m from the nearest obstacle). With
   ``max_speed`` (the paper's ``v_obs``, a design bound the planner knows, not a
   measurement) velocity estimates are clipped to it.
   A track's extent is the largest extent of its whole views plus ``extent_margin``.
7. **Lifecycle**: a whole, unassigned cluster starts a tentative track (velocity 0,
   standard deviation ``initial_velocity_std``); it is confirmed after ``confirm_hits``
   consecutive updates and dropped at its first miss before that. A confirmed track that is
   not updated is *missed* when its predicted centre is in view and the depth measured there
   lies beyond its extent, the camera seeing through where it should be (then it is dropped
   after ``miss_time`` seconds); otherwise (out of view, hidden behind a nearer surface, or
   something within its extent that is too near or too cut to be clustered) it persists for
   ``persist_time`` seconds after it was last seen, predicted forward: the memory of an
   obstacle that is now abeam of the UAV. Given the vehicle's way to its goal
   (:meth:`Tracker.update`'s ``reaches_path``; the tracked prediction passes
   :func:`~vcnav_perception.perception.predictive.reaching_path`) it is kept beyond that
   while its predicted extent can still reach the vehicle on that way, and dropped once it
   can no longer (it has passed, or gone away); ``max_coast_std`` bounds both. A fixed
   memory alone was fragile (issue 20, the rear crossers at ``v_obs``: a crosser lost
   from the forward view for 5 s was dropped while it was still closing on the way back
   to the goal, and the UAV turned into it; 6-8 s avoided it, 10 s collided again).
8. **Static structure is background.** The centres are in the world frame (the UAV's own
   motion is taken out by the pose), so what stands still stays where it was first seen.
   A track is *moving* (:attr:`Tracks.moving`) once it is confirmed, its velocity known,
   and its centre estimate farther than ``static_displacement`` from its first whole view
   (the track's birth); it stays moving. A displacement, not a speed test: the filter's
   velocity standard deviation is 0.5 m/s per axis at birth and 0.03 m/s in steady state at
   the default settings, so a speed test at two sigmas would report a 0.2 m/s mover only
   once converged, and a static track's speed noise would cross it, while 0.3 m is
   covered by it in 1.5 s, and is well beyond the centre errors measured through the d435
   model (medians 0.03-0.08 m, ``bench_tracking clutter``). Only moving tracks are predicted
   (:func:`~vcnav_perception.prediction.moving_spheres.spheres_from_tracks`) and taken out of the
   instantaneous test; static tracks (a box, a pillar seen apart from the floor) are kept,
   so their views start nothing new, and stay in the instantaneous test. Floors, walls and
   whatever touches them are one connected surface (step 4). A per-voxel static map was
   not chosen: the front of a sphere of radius ``R`` moving sideways at ``v`` stays within
   a voxel of size ``c`` for about ``2 sqrt(2 R c) / v`` (7 s for 0.9 m, 0.3 m, 0.2 m/s),
   so a map of points seen in place for seconds would take slow movers for structure,
   while the track's velocity integrates the whole view over time.
9. **Health** (:class:`TrackerHealth`, ``summary.json`` ``tracker_health``): the share of
   frames with a moving track, *blind* frames (near object clusters, nothing confirmed),
   tracks lost in view, and when that makes the run degraded, the reason and the setting.

Cost: a few dozen vectorised passes over the decimated image's valid bounding box and the
clustered pixels (sorted by cluster once, so that every per-cluster reduction runs over
contiguous runs), and arrays of a few tracks; no loop over pixels or tracks (one partial
sort per cluster for the median of step 3).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.optimize import linear_sum_assignment

from .._shared.errors import InputError, one_of
from ..camera.frames import DepthFrame
from ..camera.pinhole import PinholeCamera
from ..camera.rendering import check_pose, sphere_pixel_bounds

__all__ = [
    "SEGMENTATIONS",
    "Detections",
    "TrackEvaluator",
    "Tracker",
    "TrackerConfig",
    "TrackerHealth",
    "TrackingMetrics",
    "Tracks",
    "decimate_depth",
    "detect_obstacles",
    "spheres_in_view",
    "spheres_measured",
    "tracked_pixels",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

SEGMENTATIONS: tuple[str, ...] = ("image", "dbscan")


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker settings (module docstring), SI units.

    Attributes
    ----------
    stride : int
        Decimation, pixels: every ``stride``-th pixel of every ``stride``-th row.
    min_range, max_range : float
        Z-depths used, m; nearer is unknown, farther is background.
    segmentation : {'image', 'dbscan'}
    depth_jump : float
        Absolute part of the depth-discontinuity threshold between neighbours, m.
    depth_jump_ratio : float
        Relative part, per metre of depth.
    dbscan_eps : float
        Neighbourhood radius of ``segmentation='dbscan'``, m.
    min_cluster_points : int
        Smaller clusters are dropped (decimated pixels).
    max_object_radius : float
        Clusters with a larger extent are surfaces, never tracked, m.
    measurement_std : float
        Range-independent part of the 1-sigma error of a whole view's centre, per axis, m
        (module docstring, step 6, has the measurements; ``tests/prediction/test_tracking.py``
        checks the filter's consistency through the ``d435`` model).
    measurement_std_per_m2 : float
        Range-dependent part of a whole view's centre error, per axis, m per m^2 of range:
        the centre's standard deviation at range ``d`` is
        ``sqrt(measurement_std^2 + (measurement_std_per_m2 d^2)^2)`` (a stereo or
        structured-light camera's depth noise grows with range squared).
    accel_psd : float
        White-noise acceleration spectral density ``q``, m^2/s^3.
    elongation_std : float
        Shape part of a whole view's centre error: its standard deviation per metre of the
        view's :attr:`Detections.elongation` (per axis, added in quadrature; module
        docstring, step 6).
    initial_velocity_std : float
        1-sigma velocity of a new track, per axis, m/s.
    max_speed : float or None
        Velocity estimates are clipped to this speed, m/s (``None``: no bound).
    gate : float
        Largest squared Mahalanobis distance of an association (3 degrees of freedom).
    confirm_hits : int
        Consecutive updates that confirm a track.
    miss_time : float
        A confirmed track the camera sees through (module docstring) for this long after it
        was last seen is dropped, s.
    persist_time : float
        Any other confirmed track (out of view, hidden) is kept at least this long after it
        was last seen, s; longer while it can still reach the vehicle's way to its goal,
        when :meth:`Tracker.update` is told that (``reaches_path``; the tracked prediction
        does: module docstring, step 7).
    max_coast_std : float
        A track out of view or hidden is dropped once its per-axis position 1-sigma grows
        past this, m, whatever the two rules above say (``inf``: never on that account).
    extent_margin : float
        Added to every track's extent radius, m.
    truncated_std : float
        Centre standard deviation of a view cut by an occluder, per metre of its extent.
    known_velocity_std : float
        A track's velocity is *known* once a whole view has brought its per-axis 1-sigma
        to this or below, m/s (:attr:`Tracks.velocity_known`).
    static_displacement : float
        A track is *moving* once its centre estimate is farther than this from where the
        track was born (:attr:`Tracks.moving`, module docstring, step 8), m.
    unknown_outline_share : float
        A cluster is cut by unknown pixels when more than this share of its outline pixels
        lie next to one (module docstring, step 4).
    near_range : float
        Object clusters nearer than this are *near* for the tracker's health report
        (:class:`TrackerHealth`), m.
    range_limit : float
        The farthest z-depth the depth images hold (the sensor's range, e.g. 10 for the
        ``d435`` model), m; ``inf`` (the default): no range cut is looked for. A cluster
        that reaches to within a depth step of ``min(max_range, range_limit)`` beside
        pixels with nothing in range is cut there (module docstring, step 4).
    """

    stride: int = 4
    min_range: float = 0.05
    max_range: float = 12.0
    segmentation: str = "image"
    depth_jump: float = 0.1
    depth_jump_ratio: float = 0.05
    dbscan_eps: float = 0.3
    min_cluster_points: int = 8
    max_object_radius: float = 2.0
    measurement_std: float = 0.05
    measurement_std_per_m2: float = 5e-4
    accel_psd: float = 1e-3
    elongation_std: float = 1.0
    initial_velocity_std: float = 0.5
    max_speed: float | None = None
    gate: float = 16.27
    confirm_hits: int = 3
    miss_time: float = 0.5
    persist_time: float = 5.0
    max_coast_std: float = np.inf
    extent_margin: float = 0.05
    truncated_std: float = 1.0
    known_velocity_std: float = 0.25
    static_displacement: float = 0.3
    unknown_outline_share: float = 0.25
    near_range: float = 6.0
    range_limit: float = np.inf

    def __post_init__(self) -> None:
        if int(self.stride) != self.stride or self.stride < 1:
            raise InputError(f"must be an integer >= 1, got {self.stride}", field="stride")
        if self.segmentation not in SEGMENTATIONS:
            raise InputError(one_of(SEGMENTATIONS, self.segmentation), field="segmentation")
        for name in ("min_cluster_points", "confirm_hits"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise InputError(f"must be an integer >= 1, got {value}", field=name)
        positive = ("max_range", "dbscan_eps", "max_object_radius", "measurement_std",
                    "initial_velocity_std", "gate", "persist_time", "miss_time",
                    "truncated_std", "known_velocity_std", "near_range")  # fmt: skip
        for name in positive:
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0.0):
                raise InputError(f"must be a finite number > 0, got {value}", field=name)
        nonnegative = ("min_range", "depth_jump", "depth_jump_ratio", "accel_psd",
                       "measurement_std_per_m2", "elongation_std",
                       "extent_margin", "static_displacement",
                       "unknown_outline_share")  # fmt: skip
        for name in nonnegative:
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value >= 0.0):
                raise InputError(f"must be a finite number >= 0, got {value}", field=name)
        if self.min_range >= self.max_range:
            raise InputError(f"must be < max_range ({self.max_range} m)", field="min_range")
        if not float(self.range_limit) > 0.0:  # inf allowed, NaN not
            raise InputError(f"must be > 0 m, got {self.range_limit}", field="range_limit")
        if self.max_speed is not None and not (np.isfinite(self.max_speed) and self.max_speed > 0):
            raise InputError(f"must be > 0 m/s or None, got {self.max_speed}", field="max_speed")


# --------------------------------------------------------------------------- detections
@dataclass(frozen=True, eq=False)
class Detections:
    """The obstacle clusters of one frame (world frame).

    Attributes
    ----------
    time : float
        Frame time, s.
    centers : (D, 3) float
        Sphere centre of each cluster, m.
    radii : (D,) float
        Extent radius of each cluster, m.
    points : (D,) int
        Decimated pixels in each cluster.
    truncated : (D,) bool
        Cut by the image border, a nearer surface or unknown pixels.
    at_border : (D,) bool
        Cut by the limits of the view: the image border or the range limit
        (``truncated`` too).
    surface : (D,) bool
        Larger than ``max_object_radius``: a static surface, not tracked.
    elongation : (D,) float
        Radius of the sphere of the cluster's *wider* angular half-extent minus that of its
        narrower one (both at the centre's range), m: 0 for a sphere seen whole; of the
        order of how far the centre of an object that is no sphere may lie from the fitted
        sphere's (module docstring, step 6).
    labels : (h, w) int
        Cluster index of every decimated pixel (``-1``: none), ``h, w = ceil(H / stride),
        ceil(W / stride)``.
    stride : int
    unknown_share : float
        Share of the decimated pixels that are unknown (the sensor could not tell).
    """

    time: float
    centers: FloatArray
    radii: FloatArray
    points: IntArray
    truncated: BoolArray
    at_border: BoolArray
    surface: BoolArray
    elongation: FloatArray
    labels: IntArray
    stride: int
    unknown_share: float = 0.0

    def __len__(self) -> int:
        return len(self.radii)


def _check_frame(
    frame: DepthFrame,
) -> tuple[NDArray[Any] | None, PinholeCamera, FloatArray, float]:
    if not isinstance(frame, DepthFrame):
        raise InputError(f"must be a DepthFrame, got {type(frame).__name__}", field="frame")
    where = frame.source or f"frame {frame.index}"
    if frame.T_world_cam is None:
        raise InputError("needs a camera pose (T_world_cam) to track in the world", field=where)
    if frame.timestamp is None or not np.isfinite(frame.timestamp):
        raise InputError("needs a finite timestamp to track", field=where)
    if frame.window is not None:
        raise InputError(
            "is a scan-only frame (camera.render: scan); tracking needs the whole image",
            field=where,
        )
    pose = check_pose(frame.T_world_cam)
    depth = None
    if frame.valid:
        depth = np.asarray(frame.depth)
        if depth.shape != frame.camera.shape or depth.dtype.kind != "f":
            raise InputError(
                f"depth must be a float (H, W) = {frame.camera.shape} image, got "
                f"{depth.dtype} {depth.shape}",
                field=where,
            )
    return depth, frame.camera, pose, float(frame.timestamp)


def _joined(z: FloatArray, valid: BoolArray, cfg: TrackerConfig) -> tuple[BoolArray, BoolArray]:
    """Which horizontal (h, w-1) and vertical (h-1, w) neighbour pairs are one surface."""
    out = []
    for a, b in ((np.s_[:, :-1], np.s_[:, 1:]), (np.s_[:-1, :], np.s_[1:, :])):
        za, zb = z[a], z[b]
        with np.errstate(invalid="ignore"):
            step = np.abs(za - zb) <= cfg.depth_jump + cfg.depth_jump_ratio * np.minimum(za, zb)
        out.append(valid[a] & valid[b] & step)
    return out[0], out[1]


#: The inner part of a cluster's disc that measures its distance (module docstring, step 3).
_INNER = 0.7

#: 4-connectivity for ``scipy.ndimage.label``.
_FOUR_NEIGHBOURS = ndimage.generate_binary_structure(2, 1)


def _image_components(z: FloatArray, valid: BoolArray, cfg: TrackerConfig) -> IntArray:
    """Connected components of the valid pixels, joined across small depth steps : (h, w)
    int, ``-1`` where invalid.

    The graph (pixels, joined neighbour pairs) is labelled as an image of twice the size,
    pixels at even and joins at odd positions, by ``scipy.ndimage.label`` with
    4-connectivity: two pixels are connected there exactly when a chain of joins links them.
    """
    h, w = z.shape
    right, down = _joined(z, valid, cfg)
    grid = np.zeros((2 * h - 1, 2 * w - 1), dtype=bool)
    grid[::2, ::2] = valid
    grid[::2, 1::2] = right
    grid[1::2, ::2] = down
    labels, _ = ndimage.label(grid, structure=_FOUR_NEIGHBOURS)
    return labels[::2, ::2].astype(np.intp) - 1  # background 0 -> -1


def _dbscan_components(points: FloatArray, valid: BoolArray, cfg: TrackerConfig) -> IntArray:
    """Open3D ``cluster_dbscan`` of the valid points : (h, w) int, ``-1`` where invalid/noise."""
    # deferred: Open3D (heavy, and missing on some platforms): loaded only when used
    from .._shared._open3d import open3d

    o3d = open3d()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[valid]))
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        found = np.asarray(cloud.cluster_dbscan(eps=cfg.dbscan_eps, min_points=4))
    labels = np.full(valid.shape, -1, dtype=np.intp)
    labels[valid] = found
    return labels


def _truncation(
    z: FloatArray,
    labels: IntArray,
    unknown: BoolArray,
    border: BoolArray,
    cfg: TrackerConfig,
) -> tuple[BoolArray, BoolArray, BoolArray]:
    """Clustered pixels (h, w) bool: on the image border (``border``) or next to a nearer
    surface of another cluster (a steep part of the same object is not an occluder); next
    to an unknown pixel; on the cluster's outline (next to any pixel not its own)."""
    flag = border.copy()
    beside_unknown = np.zeros_like(border)
    outline = border.copy()
    valid = labels >= 0
    for a, b in ((np.s_[:, :-1], np.s_[:, 1:]), (np.s_[:-1, :], np.s_[1:, :])):
        other = labels[a] != labels[b]  # symmetric: one test for both directions
        for here, there in ((a, b), (b, a)):
            zh, zt = z[here], z[there]
            with np.errstate(invalid="ignore"):  # NaN on either side: not nearer
                nearer = zt < zh - cfg.depth_jump - cfg.depth_jump_ratio * zt
            nearer &= other & (labels[there] >= 0)
            flag[here] |= nearer
            beside_unknown[here] |= unknown[there]
            outline[here] |= other
    return flag & valid, beside_unknown & valid, outline & valid


def detect_obstacles(
    depth: ArrayLike,
    camera: PinholeCamera,
    T_world_cam: ArrayLike,
    time: float = 0.0,
    config: TrackerConfig | None = None,
) -> Detections:
    """Obstacle clusters of one z-depth image, as spheres in the world (module docstring,
    steps 1-4).

    Parameters
    ----------
    depth : (H, W) float
        Z-depth, m: ``+inf`` no return, ``NaN`` invalid.
    camera : PinholeCamera
    T_world_cam : (4, 4) float
    time : float
        Frame time, s (stored in the result).
    config : TrackerConfig, optional

    Returns
    -------
    Detections
    """
    cfg = config or TrackerConfig()
    z_full = np.asarray(depth)
    if z_full.shape != camera.shape or z_full.dtype.kind != "f":
        raise InputError(
            f"must be a float (H, W) = {camera.shape} image, got {z_full.dtype} {z_full.shape}",
            field="depth",
        )
    pose = check_pose(T_world_cam)
    return _detect(z_full, camera, pose, float(time), cfg)


class _Groups:
    """Per-cluster reductions of per-point values, the points sorted by cluster (``labels``
    non-decreasing, every cluster ``0 .. count-1`` holding a point): each reduction is one
    ``reduceat`` over contiguous runs, no gather."""

    def __init__(self, labels: IntArray, count: int):
        self.labels = labels
        self.starts = np.searchsorted(labels, np.arange(count))
        self.counts = np.diff(np.append(self.starts, len(labels)))

    def spread(self, values: NDArray[Any]) -> NDArray[Any]:
        """Per-cluster ``values`` (n, ...) given to each point (P, ...): ``values[labels]``
        as one contiguous repeat."""
        return np.repeat(values, self.counts, axis=0)

    def min(self, values: FloatArray) -> FloatArray:
        return np.minimum.reduceat(values, self.starts)

    def max(self, values: FloatArray) -> FloatArray:
        return np.maximum.reduceat(values, self.starts)

    def sum(self, values: FloatArray) -> FloatArray:
        return np.add.reduceat(values, self.starts, axis=0)

    def median(self, values: FloatArray, where: BoolArray | None = None) -> FloatArray:
        """Lower median of each cluster's values (of those ``where`` is true, in clusters
        where it is true for any): one partial sort (``np.partition``) per cluster's run."""
        n = len(self.starts)
        labels = self.labels
        if where is not None:
            use = _where_or_all(labels, where, n)
            values, labels = values[use], labels[use]
        bounds = np.append(np.searchsorted(labels, np.arange(n)), len(labels))
        out = np.empty(n, dtype=values.dtype)
        for k in range(n):  # a few dozen clusters at most
            run = values[bounds[k] : bounds[k + 1]]
            out[k] = np.partition(run, (len(run) - 1) // 2)[(len(run) - 1) // 2]
        return out


def _where_or_all(labels: IntArray, where: BoolArray, n: int) -> BoolArray:
    """(P,) bool: the points ``where`` is true for, and every point of the clusters
    (labels ``0 .. n-1``) where it is true for none (one ``bincount``, no sorting)."""
    has = np.bincount(labels[where], minlength=n) > 0
    return where | ~has[labels]


def _no_detections(time: float, labels: IntArray, stride: int, unknown: float) -> Detections:
    none = np.zeros(0, dtype=bool)
    empty = np.zeros(0)
    return Detections(
        time, np.zeros((0, 3)), empty, np.zeros(0, np.intp), none, none, none, empty, labels,
        stride, unknown,
    )  # fmt: skip


def _sample_offsets(stride: int) -> tuple[int, ...]:
    """Row (and column) offsets of the samples in each ``stride x stride`` block."""
    return (0,) if stride == 1 else (0, stride // 2)


@lru_cache(maxsize=16)
def _block_rays(camera: PinholeCamera, stride: int) -> tuple[FloatArray, FloatArray]:
    """Rays (``z = 1``) and unit directions through the centre of each block's samples :
    two (h, w, 3) float arrays, ``h, w = ceil(H / stride), ceil(W / stride)``."""
    c = float(np.mean(_sample_offsets(stride)))
    h, w = -(-camera.height // stride), -(-camera.width // stride)
    x = (np.arange(w) * stride + c - camera.cx) / camera.fx
    y = (np.arange(h) * stride + c - camera.cy) / camera.fy
    rays = np.empty((h, w, 3))
    rays[..., 0] = x[None, :]
    rays[..., 1] = y[:, None]
    rays[..., 2] = 1.0
    unit = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
    rays.setflags(write=False)
    unit.setflags(write=False)
    return rays, unit


def _classify_samples(
    z_full: NDArray[Any], s: int, offsets: tuple[int, ...], cfg: TrackerConfig
) -> tuple[NDArray[np.int8], NDArray[np.int8], NDArray[np.int8], NDArray[Any], BoolArray]:
    """The samples of every ``s x s`` block of ``z_full`` (H, W), classified in one pass
    over all of them (a speed-up of the per-sample loop; the same values): the counts of
    near (in range), far (beyond ``max_range``, ``+inf`` included) and unknown samples per
    block, (h, w) int8 each, the samples, (S, h, w) in ``z_full``'s dtype (``S =
    len(offsets) ** 2``, in the order (row offset, column offset)), and which are near,
    (S, h, w) bool."""
    samples = np.stack([z_full[a::s, b::s] for a in offsets for b in offsets])
    with np.errstate(invalid="ignore"):
        far = samples > cfg.max_range  # +inf included
        near = (samples >= cfg.min_range) & ~far  # NaN: neither
    # summed as int8 views of the masks (the same counts; a bool sum cast to int8 costs 3x)
    n_near = near.view(np.int8).sum(axis=0, dtype=np.int8)
    n_far = far.view(np.int8).sum(axis=0, dtype=np.int8)
    n_unknown = (len(samples) - n_near - n_far).astype(np.int8)
    return n_near, n_far, n_unknown, samples, near


def decimate_depth(
    depth: NDArray[Any], stride: int, config: TrackerConfig | None = None
) -> tuple[FloatArray, BoolArray, BoolArray]:
    """The tracker's preprocessing (module docstring, step 1): one robust depth per
    ``stride x stride`` block.

    Parameters
    ----------
    depth : (H, W) float
        Z-depth, m: ``+inf`` no return, ``NaN`` invalid.
    stride : int
    config : TrackerConfig, optional
        Its ``min_range``, ``max_range``, ``depth_jump`` and ``depth_jump_ratio``.

    Returns
    -------
    z : (h, w) float
        Depth of each block, m (``NaN`` where not valid), ``h, w = ceil(H / stride),
        ceil(W / stride)``.
    valid : (h, w) bool
        A measured surface within range.
    unknown : (h, w) bool
        The sensor could not tell (invalid samples outnumber the others).
    """
    cfg = config or TrackerConfig()
    s = int(stride)
    offsets = _sample_offsets(s)
    h, w = -(-depth.shape[0] // s), -(-depth.shape[1] // s)
    z_full = depth
    if depth.shape != (h * s, w * s):  # a partial last block: its missing samples invalid
        z_full = np.full((h * s, w * s), np.nan, dtype=depth.dtype)
        z_full[: depth.shape[0], : depth.shape[1]] = depth
    n_near, n_far, n_unknown, samples, near = _classify_samples(z_full, s, offsets, cfg)
    valid = (n_near >= 1) & (n_near >= n_far)
    unknown = ~valid & (n_unknown > n_far)
    z = np.where(unknown, np.nan, np.inf)
    # the median only where a block can be valid: the near blocks' bounding box (an
    # obstacle against the sky is a few hundred of the image's blocks)
    rows, cols = np.flatnonzero(valid.any(axis=1)), np.flatnonzero(valid.any(axis=0))
    if rows.size == 0:
        return z, valid, unknown
    box = np.s_[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    n_near = n_near[box]
    # every sample that is not near set to +inf
    in_box = (slice(None), *box)  # every sample of the box
    near_values = np.where(near[in_box], samples[in_box], np.inf)
    if len(near_values) == 1:
        z_box = near_values[0].astype(np.float64)
    else:  # sort the four samples (a sorting network), take the median of the near ones
        # in the image's own dtype (min and max are exact), the three lowest in float64 after
        a, b, c, d = near_values
        a, b = np.minimum(a, b), np.maximum(a, b)
        c, d = np.minimum(c, d), np.maximum(c, d)
        a, c = np.minimum(a, c), np.maximum(a, c)
        b = np.minimum(b, d)  # the largest (max(b, d)) is never used
        b, c = np.minimum(b, c), np.maximum(b, c)
        a, b, c = (v.astype(np.float64) for v in (a, b, c))
        with np.errstate(invalid="ignore"):
            # two samples farther apart than a depth step straddle an edge: the nearer one
            two = np.where(b - a <= cfg.depth_jump + cfg.depth_jump_ratio * a, 0.5 * (a + b), a)
            four = np.where(c - b <= cfg.depth_jump + cfg.depth_jump_ratio * b, 0.5 * (b + c), b)
        # by the count of near samples (nested np.where: np.select's values, in less time)
        z_box = np.where(n_near == 1, a, np.where(n_near == 2, two, np.where(n_near == 3, b, four)))
    z[box] = np.where(valid[box], z_box, z[box])
    return z, valid, unknown


def _detect(
    z_full: NDArray[Any], camera: PinholeCamera, pose: FloatArray, time: float, cfg: TrackerConfig
) -> Detections:
    s = cfg.stride
    zd, valid_d, unknown_d = decimate_depth(z_full, s, cfg)
    labels = np.full(zd.shape, -1, dtype=np.intp)
    unknown_share = float(np.count_nonzero(unknown_d)) / max(unknown_d.size, 1)
    rows, cols = np.flatnonzero(valid_d.any(axis=1)), np.flatnonzero(valid_d.any(axis=0))
    if rows.size == 0:
        return _no_detections(time, labels, s, unknown_share)
    # work on the valid pixels' bounding box, one pixel wider for the neighbour tests
    h, w = zd.shape
    r0, r1 = max(rows[0] - 1, 0), min(rows[-1] + 2, h)
    c0, c1 = max(cols[0] - 1, 0), min(cols[-1] + 2, w)
    box = np.s_[r0:r1, c0:c1]
    z = zd[box]
    valid, unknown = valid_d[box], unknown_d[box]
    block_rays, block_units = _block_rays(camera, s)
    rays = block_rays[box]
    if cfg.segmentation == "image":
        raw = _image_components(z, valid, cfg)
    else:
        raw = _dbscan_components(rays * np.where(valid, z, 0.0)[..., None], valid, cfg)
    counts = np.bincount(raw[raw >= 0]) if np.any(raw >= 0) else np.zeros(0, np.intp)
    ids = np.flatnonzero(counts >= cfg.min_cluster_points)
    remap = np.full(len(counts) + 1, -1, dtype=np.intp)
    remap[ids] = np.arange(len(ids))
    crop_labels = remap[raw]  # -1 maps to the last entry, -1
    labels[box] = crop_labels
    if len(ids) == 0:
        return _no_detections(time, labels, s, unknown_share)

    # the clustered pixels sorted by cluster once (stable: row-major within a cluster), as
    # flat indices into the box (``at``) and the whole decimated image (``whole``): 1-D
    # gathers (np.take) cost less than 2-D fancy indexing
    flat_labels = crop_labels.reshape(-1)
    at = np.flatnonzero(flat_labels >= 0)
    at = at[np.argsort(flat_labels[at], kind="stable")]
    kr, kc = np.divmod(at, c1 - c0)
    whole = (kr + r0) * w + (kc + c0)
    lab = flat_labels[at]
    n = len(ids)
    groups = _Groups(lab, n)
    # camera-frame points (P, 3)
    p = np.take(block_rays.reshape(-1, 3), whole, axis=0) * zd.reshape(-1)[whole][:, None]
    unit = np.take(block_units.reshape(-1, 3), whole, axis=0)
    m = groups.sum(unit)
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    # re-centre the axis on the middle of the cluster's extent in the tangent plane at m
    # e1 = m x up, e2 = m x e1 with up = -y_cam, written out (np.cross costs more here)
    e1 = np.stack([m[:, 2], np.zeros(len(m)), -m[:, 0]], axis=1)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.stack(
        [
            m[:, 1] * e1[:, 2] - m[:, 2] * e1[:, 1],
            m[:, 2] * e1[:, 0] - m[:, 0] * e1[:, 2],
            m[:, 0] * e1[:, 1] - m[:, 1] * e1[:, 0],
        ],
        axis=1,
    )
    along = np.einsum("pi,pi->p", unit, groups.spread(m))
    middle, half_width = [], []
    for e in (e1, e2):
        x = np.einsum("pi,pi->p", unit, groups.spread(e)) / along  # tangent-plane coordinate
        lo, hi = groups.min(x), groups.max(x)
        middle.append(0.5 * (lo + hi))
        half_width.append(0.5 * (hi - lo))
    m = m + middle[0][:, None] * e1 + middle[1][:, None] * e2
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    # the sphere of the narrower angular half-extent, touching the nearest point
    half_pixel = 0.5 * s / max(abs(camera.fx), abs(camera.fy))
    alpha = np.arctan(np.minimum(half_width[0], half_width[1])) + half_pixel
    sin_a = np.minimum(np.sin(alpha), 0.999)
    # every point's distance to the centre of that sphere: a point at angle beta from the
    # axis lies at range d (cos beta - sqrt(sin^2 alpha - sin^2 beta)); the median of the
    # points' d, not the nearest point (whose noise is all on one side), over the inner
    # points (sin beta <= INNER sin alpha), where an error in alpha matters least
    cos_b = np.clip(np.einsum("pi,pi->p", unit, groups.spread(m)), -1.0, 1.0)
    sin_a_p = groups.spread(sin_a)
    sin2_b = np.minimum(1.0 - cos_b**2, sin_a_p**2)
    shape = cos_b - np.sqrt(sin_a_p**2 - sin2_b)
    inner = sin2_b <= (_INNER * sin_a_p) ** 2
    dist = groups.median(np.linalg.norm(p, axis=1) / np.maximum(shape, 1e-3), inner)
    alpha_wide = np.arctan(np.maximum(half_width[0], half_width[1])) + half_pixel
    elongation = dist * (np.minimum(np.sin(alpha_wide), 0.999) - sin_a)
    centers_cam = m * dist[:, None]
    farthest = np.sqrt(groups.max(np.sum((p - groups.spread(centers_cam)) ** 2, axis=1)))
    radii = np.maximum(dist * sin_a, farthest)
    border = np.zeros(z.shape, dtype=bool)
    border[0, :] |= r0 == 0
    border[-1, :] |= r1 == h
    border[:, 0] |= c0 == 0
    border[:, -1] |= c1 == w
    flags = _truncation(z, crop_labels, unknown, border, cfg)
    cut, beside_unknown, outline = (x.reshape(-1)[at] for x in flags)
    # unknown pixels cut a cluster when they line a large part of its outline (a view
    # into a hole, a blank band); the odd dropout pixel or a shadow's sliver does not
    holes = groups.sum(beside_unknown.astype(np.float64))
    truncated = (groups.max(cut.astype(np.int8)) > 0) | (
        holes > cfg.unknown_outline_share * groups.sum(outline.astype(np.float64))
    )
    at_border = groups.max(border.reshape(-1)[at].astype(np.int8)) > 0
    if np.isfinite(cfg.range_limit):
        # cut by the range limit, when it is known: a pixel within a depth step of it beside
        # one with nothing in range (the rest of the object lies beyond; module docstring, 4)
        limit = min(cfg.max_range, cfg.range_limit)
        far = ~valid & ~unknown
        beside_far = np.zeros_like(valid)
        for a, b in ((np.s_[:, :-1], np.s_[:, 1:]), (np.s_[:-1, :], np.s_[1:, :])):
            beside_far[a] |= far[b]
            beside_far[b] |= far[a]
        with np.errstate(invalid="ignore"):
            at_limit = z >= limit - cfg.depth_jump - cfg.depth_jump_ratio * limit
        range_cut = groups.max((beside_far & at_limit).reshape(-1)[at].astype(np.int8)) > 0
        truncated |= range_cut
        at_border |= range_cut
    return Detections(
        time=time,
        centers=centers_cam @ pose[:3, :3].T + pose[:3, 3],
        radii=radii,
        points=counts[ids],
        truncated=truncated,
        at_border=at_border,
        surface=radii > cfg.max_object_radius,
        elongation=elongation,
        labels=labels,
        stride=s,
        unknown_share=unknown_share,
    )


# --------------------------------------------------------------------------- tracks
@dataclass(frozen=True, eq=False)
class Tracks:
    """A snapshot of the tracks at one time (world frame).

    Attributes
    ----------
    time : float
        s.
    ids : (T,) int
        Track identities (never reused within a tracker).
    positions, velocities : (T, 3) float
        Centre (m) and velocity (m/s) estimates.
    covariance : (T, 2, 2) float
        Per-axis covariance of (position, velocity): m^2, m^2/s, m^2/s^2.
    radii : (T,) float
        Extent radius (with ``extent_margin``), m.
    confirmed : (T,) bool
    velocity_known : (T,) bool
        A whole view once brought the velocity's 1-sigma to ``known_velocity_std`` or
        below; it may grow again while the track coasts (out of view, partial views), and
        the prediction's growth then says so. Until then the velocity is a guess.
    last_seen : (T,) float
        Time of the last update, s.
    seen : (T,) bool
        Updated by this frame's clusters.
    accel_psd : float
        The filter's ``q`` (m^2/s^3), for :meth:`predicted`.
    moving : (T,) bool
        Confirmed, velocity known, and once moved ``static_displacement`` from where the
        track was born (module docstring, step 8): the tracks the prediction uses; the
        others stand for static structure and stay in the instantaneous test. ``None``
        (a snapshot made without it): every confirmed track.
    seen_covariance : (T, 2, 2) float or None
        :attr:`covariance` as the track's last update left it (what it was known to when
        last seen; it does not grow while the track coasts). ``None``: not recorded.
    """

    time: float
    ids: IntArray
    positions: FloatArray
    velocities: FloatArray
    covariance: FloatArray
    radii: FloatArray
    confirmed: BoolArray
    velocity_known: BoolArray
    last_seen: FloatArray
    seen: BoolArray
    accel_psd: float = 0.0
    moving: BoolArray | None = None
    seen_covariance: FloatArray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def reported(self) -> BoolArray:
        """(T,) bool: the tracks reported as moving obstacles (:attr:`moving`, or every
        confirmed one when the snapshot has no such flag)."""
        return self.confirmed if self.moving is None else self.moving

    @property
    def position_std(self) -> FloatArray:
        """(T,) float, m: per-axis 1-sigma of the centre."""
        return np.sqrt(self.covariance[:, 0, 0])

    @property
    def velocity_std(self) -> FloatArray:
        """(T,) float, m/s: per-axis 1-sigma of the velocity."""
        return np.sqrt(self.covariance[:, 1, 1])

    def predicted(self, t: float) -> Tracks:
        """The snapshot extrapolated to time ``t >=`` :attr:`time` (s) by the
        constant-velocity model."""
        dt = float(t) - self.time
        if not dt >= 0.0:
            raise InputError(f"must be >= the snapshot's time {self.time} s, got {t}", field="t")
        if dt == 0.0:
            return self
        cov = _predict_covariance(self.covariance, dt, self.accel_psd)
        return Tracks(
            time=float(t),
            ids=self.ids,
            positions=self.positions + self.velocities * dt,
            velocities=self.velocities,
            covariance=cov,
            radii=self.radii,
            confirmed=self.confirmed,
            velocity_known=self.velocity_known,
            last_seen=self.last_seen,
            seen=np.zeros_like(self.seen),
            accel_psd=self.accel_psd,
            moving=self.moving,
            seen_covariance=self.seen_covariance,
        )


def _predict_covariance(cov: FloatArray, dt: float, q: float) -> FloatArray:
    """``F P F^T + Q`` of the per-axis constant-velocity model (module docstring, step 6)."""
    p00, p01, p11 = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    out = np.empty_like(cov)
    out[:, 0, 0] = p00 + 2.0 * dt * p01 + dt * dt * p11 + q * dt**3 / 3.0
    out[:, 0, 1] = out[:, 1, 0] = p01 + dt * p11 + q * dt * dt / 2.0
    out[:, 1, 1] = p11 + q * dt
    return out


@dataclass
class _State:
    """The tracker's arrays, one row per track."""

    ids: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    pos: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    vel: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    cov: FloatArray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    extent: FloatArray = field(default_factory=lambda: np.zeros(0))
    hits: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    confirmed: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    velocity_known: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    last_seen: FloatArray = field(default_factory=lambda: np.zeros(0))
    moving: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    birth: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    seen_cov: FloatArray = field(default_factory=lambda: np.zeros((0, 2, 2)))

    def select(self, keep: BoolArray) -> None:
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name)[keep])

    def append(self, other: _State) -> None:
        for f in fields(self):
            setattr(self, f.name, np.concatenate([getattr(self, f.name), getattr(other, f.name)]))


#: A blind spell this long (s), or blind on this share of the frames, makes a run degraded.
BLIND_SPELL = 1.0
BLIND_SHARE = 0.1


class TrackerHealth:
    """What the tracker can say about itself, without truth (issue 20's degraded mode).

    Per frame: whether a moving track is reported (:attr:`Tracks.moving`); whether the
    frame is *blind*: object clusters (not surfaces, not cut by the image border: an
    object entering, leaving or abeam is cut there by design) nearer than ``near_range``
    in view, and not one confirmed track (moving or static) updated by the frame, for more than
    ``confirm_hits`` frames on end (a new object's confirmation is not blindness); tracks *lost*:
    moving tracks dropped because the camera saw through where they should be.
    :meth:`as_dict` gives the counts, and when the run is degraded (blind for
    ``BLIND_SPELL`` s on end or on ``BLIND_SHARE`` of the frames, or a track lost) the
    reason measured and the setting that helps.
    """

    def __init__(self, confirm_hits: int = 3) -> None:
        self.confirm_hits = int(confirm_hits)
        self._spell = 0
        self.frames = 0
        self.moving_frames = 0
        self.blind_frames = 0
        self.lost = 0
        self.longest_blind = 0.0
        self._blind_since: float | None = None
        self._unknown: list[float] = []
        self._cut = 0
        self._near = 0

    def update(
        self, t: float, det: Detections | None, seen: BoolArray, tracks: Tracks, lost: int,
        near_range: float, pose: FloatArray,
    ) -> None:  # fmt: skip
        """One frame: its detections, which tracks it updated, the snapshot, tracks lost."""
        self.frames += 1
        self.lost += lost
        self.moving_frames += bool(np.any(tracks.reported))
        blind = False
        if det is not None and len(det):
            gap = np.linalg.norm(det.centers - pose[:3, 3], axis=1)
            # cut by the image border (entering, leaving, abeam) is expected, not blindness
            near = ~det.surface & ~det.at_border & (gap < near_range)
            if np.any(near) and not np.any(seen & tracks.confirmed):
                blind = True
                self._unknown.append(det.unknown_share)
                self._near += int(np.count_nonzero(near))
                self._cut += int(np.count_nonzero(near & det.truncated))
        # the first confirm_hits frames of a spell are the confirmation itself
        self._spell = self._spell + 1 if blind else 0
        if self._spell > self.confirm_hits:
            self.blind_frames += 1
            if self._blind_since is None:
                self._blind_since = t
            self.longest_blind = max(self.longest_blind, t - self._blind_since)
        else:
            self._blind_since = None

    def as_dict(self) -> dict[str, Any]:
        """``frames``, ``moving_track_share`` (frames with a moving track reported),
        ``blind_frames``, ``blind_share``, ``longest_blind_s``, ``tracks_lost``,
        ``degraded``, ``reason`` and ``hint`` (``None`` when not degraded)."""
        n = max(self.frames, 1)
        blind_share = self.blind_frames / n
        reasons, hints = [], []
        if self.longest_blind >= BLIND_SPELL or blind_share >= BLIND_SHARE:
            unknown = float(np.median(self._unknown)) if self._unknown else 0.0
            cut = self._cut / max(self._near, 1)
            what = (
                f"near object clusters but no confirmed track on {100 * blind_share:.0f} % "
                f"of the frames (longest {self.longest_blind:.1f} s)"
            )
            if unknown >= 0.05:
                reasons.append(f"{what}: {100 * unknown:.0f} % of the image unknown")
                hints.append("camera.preprocess (--preprocess), a sensor with fewer holes")
            elif cut >= 0.5:
                reasons.append(f"{what}: {100 * cut:.0f} % of them cut (occluders, holes)")
                hints.append("perception.tracking.unknown_outline_share, persist_time")
            else:
                reasons.append(f"{what}: they do not hold together for confirm_hits frames")
                hints.append("perception.tracking.confirm_hits, depth_jump_ratio")
        if self.lost:
            reasons.append(f"{self.lost} moving track(s) lost in view (seen through)")
            hints.append("perception.tracking.miss_time")
        return {
            "frames": self.frames,
            "moving_track_share": round(self.moving_frames / n, 4),
            "blind_frames": self.blind_frames,
            "blind_share": round(blind_share, 4),
            "longest_blind_s": round(self.longest_blind, 2),
            "tracks_lost": self.lost,
            "degraded": bool(reasons),
            "reason": "; ".join(reasons) or None,
            "hint": "; ".join(hints) or None,
        }


class Tracker:
    """Multi-obstacle tracker over a depth stream (module docstring).

    Parameters
    ----------
    config : TrackerConfig, optional

    Attributes
    ----------
    detections : Detections or None
        The clusters of the last frame.
    timings : dict
        Seconds spent by the last :meth:`update`: ``detect``, ``track``.

    Examples
    --------
    >>> import trimesh
    >>> from vcnav_perception import PinholeCamera, render_depth
    >>> from vcnav_perception.camera.frames import DepthFrame
    >>> cam = PinholeCamera(160, 120, 84.0, 84.0, 79.5, 59.5)
    >>> tracker = Tracker(TrackerConfig(stride=2))
    >>> for k in range(10):  # a ball 5 m ahead, moving right at 0.3 m/s
    ...     ball = trimesh.creation.icosphere(radius=0.5).apply_translation([0.03 * k, 0, 5])
    ...     frame = DepthFrame(render_depth([ball], cam, np.eye(4)), cam, np.eye(4), 0.1 * k)
    ...     tracks = tracker.update(frame)
    >>> len(tracks), bool(tracks.confirmed[0]), bool(abs(tracks.velocities[0, 0] - 0.3) < 0.1)
    (1, True, True)
    """

    def __init__(self, config: TrackerConfig | None = None):
        self.config = config or TrackerConfig()
        self.reset()

    def reset(self) -> None:
        """Forget every track."""
        self._state = _State()
        self._next_id = 0
        self._time: float | None = None
        self.detections: Detections | None = None
        self.timings: dict[str, float] = {}
        self.health = TrackerHealth(self.config.confirm_hits)

    # -- the filter --------------------------------------------------------------------
    def _predict(self, t: float) -> None:
        if self._time is None:
            self._time = t
            return
        dt = t - self._time
        if dt < 0.0:
            raise InputError(
                f"frames must come in time order ({t} s after {self._time} s)", field="timestamp"
            )
        st = self._state
        st.pos = st.pos + st.vel * dt
        st.cov = _predict_covariance(st.cov, dt, self.config.accel_psd)
        self._time = t

    def _correct(self, rows: IntArray, z: FloatArray, var: FloatArray, velocity: BoolArray) -> None:
        """Kalman update of tracks ``rows`` with centres ``z`` (K, 3) of variance ``var`` (K,).

        Where ``velocity`` (K,) is false only the position is corrected (velocity gain 0,
        Joseph-form covariance ``(I - K H) P (I - K H)^T + K R K^T``): a partial view's
        centre is biased toward its visible part, which must not become velocity.
        """
        st = self._state
        cov = st.cov[rows]
        innovation_var = cov[:, 0, 0] + var
        gain = cov[:, :, 0] / innovation_var[:, None]  # (K, 2): (K_p, K_v)
        gain[:, 1] *= velocity
        residual = z - st.pos[rows]
        st.pos[rows] += gain[:, 0:1] * residual
        st.vel[rows] += gain[:, 1:2] * residual
        optimal = cov - gain[:, :, None] * cov[:, 0, None, :]
        k = gain[:, 0]
        joseph = cov.copy()
        joseph[:, 0, 0] = (1.0 - k) ** 2 * cov[:, 0, 0] + k * k * var
        joseph[:, 0, 1] = joseph[:, 1, 0] = (1.0 - k) * cov[:, 0, 1]
        st.cov[rows] = np.where(velocity[:, None, None], optimal, joseph)
        if self.config.max_speed is not None:
            speed = np.linalg.norm(st.vel[rows], axis=1)
            over = speed > self.config.max_speed
            if np.any(over):
                st.vel[rows[over]] *= (self.config.max_speed / speed[over])[:, None]

    # -- one frame ---------------------------------------------------------------------
    def update(
        self, frame: DepthFrame, *, reaches_path: Callable[[Tracks], BoolArray] | None = None
    ) -> Tracks:
        """Take one depth frame (with pose and timestamp) and return the tracks at its time.

        An unusable frame (``frame.valid`` false) only predicts the tracks forward.

        Parameters
        ----------
        frame : DepthFrame
        reaches_path : callable, optional
            ``reaches_path(tracks) -> (T,) bool``: which tracks of a snapshot (at the
            frame's time, before any is dropped) can still reach the vehicle's way to its
            goal (module docstring, step 7). A confirmed track out of view or hidden is
            kept while this says so, beyond ``persist_time`` (up to ``max_coast_std``).
            ``None``: only ``persist_time`` holds the memory.

        Raises
        ------
        InputError
            No pose or timestamp, a malformed image, a scan-only frame, or a frame older
            than the last one.
        """
        import time as _time

        depth, camera, pose, t = _check_frame(frame)
        t0 = _time.perf_counter()
        cfg = self.config
        self._predict(t)
        det = None if depth is None else _detect(depth, camera, pose, t, cfg)
        t1 = _time.perf_counter()
        st = self._state
        seen = np.zeros(len(st.ids), dtype=bool)
        if det is not None:
            seen = self._take(det, t, pose[:3, 3])
        st.confirmed |= st.hits >= cfg.confirm_hits
        moved = np.linalg.norm(st.pos - st.birth, axis=1) > cfg.static_displacement
        st.moving |= st.confirmed & st.velocity_known & moved
        reach = None
        if reaches_path is not None and len(st.ids):
            reach = np.asarray(reaches_path(self._snapshot(t, seen)), dtype=bool)
            if reach.shape != st.ids.shape:
                raise ValueError(f"reaches_path gave shape {reach.shape}, not {st.ids.shape}")
        keep, missed = self._alive(seen, camera, pose, depth, t, reach)
        lost = int(np.count_nonzero(st.moving & missed & ~keep))
        st.select(keep)
        seen = seen[keep]
        self.detections = det
        snapshot = self._snapshot(t, seen)
        self.health.update(t, det, seen, snapshot, lost, cfg.near_range, pose)
        self.timings = {"detect": t1 - t0, "track": _time.perf_counter() - t1}
        return snapshot

    def measurement_variance(self, ranges: ArrayLike, elongation: ArrayLike = 0.0) -> FloatArray:
        """Per-axis variance of a whole view's centre, m^2 (module docstring, step 6).

        Parameters
        ----------
        ranges : array_like
            Ranges of the centres, m (any shape).
        elongation : array_like, optional
            The views' :attr:`Detections.elongation`, m (broadcast against ``ranges``;
            0: a sphere).

        Returns
        -------
        ndarray
            ``measurement_std^2 + (measurement_std_per_m2 d^2)^2
            + (elongation_std elongation)^2``.
        """
        cfg = self.config
        d = np.asarray(ranges, dtype=np.float64)
        shape = (cfg.elongation_std * np.asarray(elongation, dtype=np.float64)) ** 2
        return cfg.measurement_std**2 + (cfg.measurement_std_per_m2 * d * d) ** 2 + shape

    def _take(self, det: Detections, t: float, camera_at: FloatArray) -> BoolArray:
        """Associate, update and start tracks from one frame's clusters (module docstring,
        steps 5-7; ``camera_at`` (3,): the camera centre, m); returns which tracks (after
        births) were seen."""
        cfg = self.config
        st = self._state
        objects = np.flatnonzero(~det.surface)
        centers, radii = det.centers[objects], det.radii[objects]
        truncated = det.truncated[objects]
        gap = np.linalg.norm(st.pos[:, None, :] - centers[None, :, :], axis=2)  # (T, D)
        # a cluster whose sphere holds two confirmed tracks is several obstacles in one view
        merged = np.count_nonzero((gap <= radii[None, :]) & st.confirmed[:, None], axis=0) >= 2
        whole_var = self.measurement_variance(
            np.linalg.norm(centers - camera_at, axis=1),
            det.elongation[objects],
        )
        var = np.where(
            truncated, np.maximum(whole_var, (cfg.truncated_std * radii) ** 2), whole_var
        )
        rows, cols = self._associate(centers, var)
        # partial views: cut by the border (entering, leaving the view) they only keep the
        # track alive; cut by an occluder they correct its position, not its velocity
        use = ~merged[cols] & ~det.at_border[objects[cols]]
        self._correct(rows[use], centers[cols[use]], var[cols[use]], ~truncated[cols[use]])
        whole = use & ~truncated[cols]
        sharp = np.sqrt(st.cov[rows[whole], 1, 1]) <= cfg.known_velocity_std
        st.velocity_known[rows[whole]] |= sharp
        grown = np.minimum(radii[cols[whole]], cfg.max_object_radius)
        st.extent[rows[whole]] = np.maximum(st.extent[rows[whole]], grown)
        st.hits[rows] += 1
        st.last_seen[rows] = t
        st.seen_cov[rows] = st.cov[rows]
        seen = np.zeros(len(st.ids), dtype=bool)
        seen[rows] = True
        taken = np.zeros(len(objects), dtype=bool)
        taken[cols] = True
        # a fragment of a tracked obstacle (split by an occluder) starts no track
        inside_track = np.any(gap <= (st.extent + cfg.extent_margin)[:, None], axis=0)
        born = ~taken & ~truncated & ~merged & ~inside_track
        self._start(centers[born], radii[born], whole_var[born], t)
        return np.concatenate([seen, np.ones(int(np.count_nonzero(born)), dtype=bool)])

    def _associate(self, centers: FloatArray, var: FloatArray) -> tuple[IntArray, IntArray]:
        st = self._state
        if len(st.ids) == 0 or len(centers) == 0:
            return np.zeros(0, np.intp), np.zeros(0, np.intp)
        d2 = np.sum((st.pos[:, None, :] - centers[None, :, :]) ** 2, axis=2)
        cost = d2 / (st.cov[:, 0, 0][:, None] + var[None, :])
        gate = self.config.gate
        rows, cols = linear_sum_assignment(np.where(cost <= gate, cost, gate * 1e3))
        ok = cost[rows, cols] <= gate
        return rows[ok].astype(np.intp), cols[ok].astype(np.intp)

    def _start(self, centers: FloatArray, radii: FloatArray, var: FloatArray, t: float) -> None:
        n = len(centers)
        if n == 0:
            return
        cfg = self.config
        cov = np.zeros((n, 2, 2))
        cov[:, 0, 0] = var
        cov[:, 1, 1] = cfg.initial_velocity_std**2
        self._state.append(
            _State(
                ids=np.arange(self._next_id, self._next_id + n, dtype=np.intp),
                pos=np.array(centers, dtype=np.float64).reshape(n, 3),
                vel=np.zeros((n, 3)),
                cov=cov,
                extent=np.minimum(radii, cfg.max_object_radius),
                hits=np.ones(n, dtype=np.intp),
                confirmed=np.zeros(n, dtype=bool),
                velocity_known=np.zeros(n, dtype=bool),
                last_seen=np.full(n, t),
                moving=np.zeros(n, dtype=bool),
                birth=np.array(centers, dtype=np.float64).reshape(n, 3),
                seen_cov=cov.copy(),
            )
        )
        self._next_id += n

    def _alive(
        self,
        seen: BoolArray,
        camera: PinholeCamera,
        pose: FloatArray,
        depth: NDArray[Any] | None,
        t: float,
        reach: BoolArray | None = None,
    ) -> tuple[BoolArray, BoolArray]:
        """Which tracks survive this frame (module docstring, step 7), and which the camera
        saw through. ``reach`` (T,): which can still reach the vehicle's way to its goal
        (``None``: not known)."""
        st = self._state
        cfg = self.config
        unseen = t - st.last_seen
        remembered = unseen <= cfg.persist_time
        if reach is not None:
            remembered |= reach
        coasting = remembered & (np.sqrt(st.cov[:, 0, 0]) <= cfg.max_coast_std)
        if depth is None:  # no image: nothing was missed, only time passed
            return seen | (st.confirmed & coasting), np.zeros(len(seen), dtype=bool)
        missed = _seen_through(st.pos, st.extent, camera, pose, depth, cfg)
        alive = seen | (st.confirmed & np.where(missed, unseen <= cfg.miss_time, coasting))
        return alive, missed & ~seen

    def _snapshot(self, t: float, seen: BoolArray) -> Tracks:
        st = self._state
        return Tracks(
            time=t,
            ids=st.ids.copy(),
            positions=st.pos.copy(),
            velocities=st.vel.copy(),
            covariance=st.cov.copy(),
            radii=st.extent + self.config.extent_margin,
            confirmed=st.confirmed.copy(),
            velocity_known=st.velocity_known.copy(),
            last_seen=st.last_seen.copy(),
            seen=seen,
            accel_psd=self.config.accel_psd,
            moving=st.moving.copy(),
            seen_covariance=st.seen_cov.copy(),
        )


#: Where :func:`_seen_through` reads the depth, as offsets in units of a track's projected
#: radius: its centre and eight directions on each of three rings (25 pixels per track).
_SEE_THROUGH_PATTERN = np.concatenate(
    [
        np.zeros((1, 2)),
        *(
            ring * np.stack([np.cos(a), np.sin(a)], axis=1)
            for ring, a in (
                (0.25, np.arange(8) * np.pi / 4),
                (0.5, np.arange(8) * np.pi / 4 + np.pi / 8),
                (0.75, np.arange(8) * np.pi / 4),
            )
        ),
    ]
)


def _seen_through(
    centers: FloatArray,
    radii: FloatArray,
    camera: PinholeCamera,
    pose: FloatArray,
    depth: NDArray[Any],
    cfg: TrackerConfig,
) -> BoolArray:
    """Tracks the camera sees through: the centre is in view and in range, and across the
    track's projected disc every pixel read (:data:`_SEE_THROUGH_PATTERN`, those inside the
    image) whose depth is known lies beyond the track's extent (or is a no-return), at least
    one being known : (T,) bool.

    Something nearer (an occluder) or something within the extent (the obstacle itself,
    seen too near or too cut to be clustered) on any of them is not a miss; unknown pixels
    say nothing. One pixel at the centre is not enough: the centre of a ring, of an L or of
    a hollow shape's covering sphere is empty space the camera sees through while it sees
    the obstacle around it (issue 20: held-out episode ``gen-s1-e00070``, a ring tracked to
    0.35 m was dropped as seen through 0.5 s after its views broke up near the UAV, and the
    UAV flew into it)."""
    if len(centers) == 0:
        return np.zeros(0, dtype=bool)
    cam = (centers - pose[:3, 3]) @ pose[:3, :3]
    uv, z = camera.project(cam)
    inside = (z > cfg.min_range) & camera.contains(uv) & (z - radii <= cfg.max_range)
    out = np.zeros(len(centers), dtype=bool)
    idx = np.flatnonzero(inside)
    if idx.size:
        zi, ri = z[idx], radii[idx]
        # projected radius, pixels (the sphere's angular radius, capped at 60 degrees)
        angle = np.arcsin(np.clip(ri / np.linalg.norm(cam[idx], axis=1), 0.0, np.sin(np.pi / 3)))
        reach = np.tan(angle)[:, None, None] * np.array([camera.fx, camera.fy])
        at = uv[idx][:, None, :] + _SEE_THROUGH_PATTERN[None] * reach  # (I, S, 2)
        u = np.floor(at[..., 0] + 0.5).astype(np.intp)
        v = np.floor(at[..., 1] + 0.5).astype(np.intp)
        in_image = (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
        measured = np.full(u.shape, np.nan)
        measured[in_image] = depth[v[in_image], u[in_image]]
        known = ~np.isnan(measured)
        with np.errstate(invalid="ignore"):
            near = measured <= (zi + ri)[:, None]  # NaN: False
        out[idx] = known.any(axis=1) & ~near.any(axis=1)
    return out


def spheres_in_view(
    centers: ArrayLike,
    radii: ArrayLike,
    camera: PinholeCamera,
    T_world_cam: ArrayLike,
    max_range: float = np.inf,
) -> BoolArray:
    """Which spheres (world centres (K, 3), radii (K,), m) have some part inside the camera's
    view frustum within ``max_range`` z-depth : (K,) bool (occlusion is not considered)."""
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(c),))
    pose = check_pose(T_world_cam)
    cam = (c - pose[:3, 3]) @ pose[:3, :3]
    out = np.zeros(len(c), dtype=bool)
    for i in range(len(c)):  # a handful of obstacles
        out[i] = (
            cam[i, 2] - r[i] <= max_range and sphere_pixel_bounds(cam[i], r[i], camera) is not None
        )
    return out


def spheres_measured(
    depth: ArrayLike,
    camera: PinholeCamera,
    T_world_cam: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    max_range: float = np.inf,
) -> BoolArray:
    """Which spheres the depth image measures : (K,) bool: in the view frustum within
    ``max_range`` z-depth (:func:`spheres_in_view`) *and* holding the measured surface point
    of at least one pixel within ``max_range`` (:func:`tracked_pixels` of that sphere alone).

    The scorer's *in view* (:class:`TrackEvaluator`): a mover hidden behind furniture, a
    pillar or a wall is inside the frustum but not seen, and no tracker can be asked to
    confirm it then (issue 20: in ``furnished_front_left_v050`` through ``d435``, 45 of the
    79 frames the frustum test counted had not one pixel on the mover). For the true
    covering spheres of the simulator, a measured point inside one lies on that obstacle
    (nothing else can be inside a solid obstacle's covering sphere, up to the empty space
    of a non-spherical shape and the sensor's noise at the sphere's rim).

    Parameters
    ----------
    depth : (H, W) float
        Z-depth, m (``NaN``, ``+inf``: nothing measured).
    camera : PinholeCamera
    T_world_cam : (4, 4) float
    centers : (K, 3) float
        World sphere centres, m.
    radii : (K,) float
        m.
    max_range : float
        m.
    """
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(c),))
    out = spheres_in_view(c, r, camera, T_world_cam, max_range)
    for i in np.flatnonzero(out):  # a handful of obstacles
        pixels = tracked_pixels(
            depth, camera, T_world_cam, c[i : i + 1], r[i : i + 1], max_depth=max_range
        )
        out[i] = bool(pixels.any())
    return out


def tracked_pixels(
    depth: ArrayLike,
    camera: PinholeCamera,
    T_world_cam: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    *,
    max_depth: float = np.inf,
) -> BoolArray:
    """Pixels whose measured surface point lies inside one of the spheres : (H, W) bool.

    For the predictive scan: these points are covered by a track's extent at ``tau = 0``, so
    they can be left out of the instantaneous scan of measured points (set to ``+inf``)
    without making it less conservative now; the prediction takes over for ``tau > 0``.
    Only each sphere's screen-space rectangle is looked at, and only pixels with z-depth
    ``<= max_depth`` (m; a scan ignores farther ones: pass its reach).

    Parameters
    ----------
    depth : (H, W) float
        Z-depth, m.
    camera : PinholeCamera
    T_world_cam : (4, 4) float
    centers : (K, 3) float
        World sphere centres, m.
    radii : (K,) float
        m.
    max_depth : float
        m.
    """
    z = np.asarray(depth)
    if z.shape != camera.shape:
        raise InputError(f"must be (H, W) = {camera.shape}, got {z.shape}", field="depth")
    pose = check_pose(T_world_cam)
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(c),))
    cam = (c - pose[:3, 3]) @ pose[:3, :3]
    mask = np.zeros(camera.shape, dtype=bool)
    # the rays are separable (x by column, y by row, z = 1): two 1-D lookups, no gather of
    # (P, 3) rays
    rays = camera.pixel_rays
    xs, ys = rays[0, :, 0], rays[:, 0, 1]
    windows = []  # each track's screen rectangle (v0, v1, u0, u1)
    for i in range(len(c)):
        if cam[i, 2] - r[i] > max_depth:
            continue
        bounds = sphere_pixel_bounds(cam[i], r[i], camera)
        if bounds is not None:
            windows.append((i, *bounds))
    # only the bounding box of the pixels within max_depth can hold any: one pass over the
    # image, worth it only when the windows add up to more than half of it
    box = (0, camera.height, 0, camera.width)
    area = sum((w[2] - w[1]) * (w[4] - w[3]) for w in windows)
    if windows and np.isfinite(max_depth) and 2 * area > z.size:
        with np.errstate(invalid="ignore"):
            reach = z <= max_depth
        rows = np.flatnonzero(reach.any(axis=1))
        if rows.size == 0:
            return mask
        cols = np.flatnonzero(reach.any(axis=0))
        box = (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)
    for i, b0, b1, b2, b3 in windows:  # one window per track
        v0, v1 = max(b0, box[0]), min(b1, box[1])
        u0, u1 = max(b2, box[2]), min(b3, box[3])
        if v0 >= v1 or u0 >= u1:
            continue
        zw = z[v0:v1, u0:u1]
        x, y, zc = cam[i]
        with np.errstate(invalid="ignore"):  # within the sphere's depth span: NaN, inf out
            near = (zw <= min(max_depth, zc + r[i])) & (zw >= zc - r[i])
        count = np.count_nonzero(near)
        if count == 0:
            continue
        if 4 * count < near.size:  # a few pixels of the window: gathered
            dv, du = np.nonzero(near)
            zz = zw[dv, du].astype(np.float64)
            dx = xs[du + u0] * zz - x
            dy = ys[dv + v0] * zz - y
            dz = zz - zc
            inside = dx * dx + dy * dy + dz * dz <= r[i] ** 2
            mask[dv[inside] + v0, du[inside] + u0] = True
            continue
        # most of it: the same arithmetic on the whole window (no gather and scatter)
        zz = zw.astype(np.float64)
        with np.errstate(invalid="ignore"):
            dx = xs[u0:u1][None, :] * zz - x
            dy = ys[v0:v1][:, None] * zz - y
            dz = zz - zc
            inside = dx * dx + dy * dy + dz * dz <= r[i] ** 2
        mask[v0:v1, u0:u1] |= near & inside
    return mask


# --------------------------------------------------------------------------- metrics
@dataclass(frozen=True)
class TrackingMetrics:
    """Tracking quality over a run, against the simulator's truth.

    Only *moving* obstacles are objects; the tracks scored are the ones reported as moving
    (:attr:`Tracks.reported`), so a track on static structure is a false track.

    Attributes
    ----------
    frames : int
    tracks : int
        Distinct reported track ids.
    objects : int
        Distinct true moving obstacles matched at least once.
    matches : int
        (frame, obstacle) pairs with a matched confirmed track.
    id_switches : int
        Times an obstacle's matched track id changed (CLEAR MOT; Bernardin & Stiefelhagen,
        EURASIP J. Image Video Process. 2008).
    false_tracks : int
        (frame, reported track) pairs matched to no moving obstacle.
    false_track_ids : int
        Distinct reported track ids that were false at least once.
    missed : int
        (frame, moving obstacle in view) pairs without a matched track.
    in_view : int
        (frame, moving obstacle in view) pairs: in view is *measured in the frame*
        (:func:`spheres_measured`: inside the frustum and not hidden behind something
        nearer), as the callers pass ``visible``.
    tracked_in_view_share : float or None
        Share of ``in_view`` with a matched track (``None``: no mover was in view).
    in_view_on_entry, missed_on_entry : int
        The part of ``in_view`` and ``missed`` on the first ``entry_frames`` frames of each
        spell in view (:class:`TrackEvaluator`): frames on which no tracker that confirms
        after ``confirm_hits`` views can report the mover yet.
    tracked_after_entry_share : float or None
        ``tracked_in_view_share`` without those frames (``None``: none left).
    velocity_error_median, velocity_error_p95, velocity_error_max : float or None
        ``|v_track - v_true|`` over the matches, m/s.
    position_error_median, position_error_p95 : float or None
        ``|x_track - x_true|`` of the centres over the matches, m.
    """

    frames: int
    tracks: int
    objects: int
    matches: int
    id_switches: int
    false_tracks: int
    false_track_ids: int
    missed: int
    in_view: int
    tracked_in_view_share: float | None
    in_view_on_entry: int
    missed_on_entry: int
    tracked_after_entry_share: float | None
    velocity_error_median: float | None
    velocity_error_p95: float | None
    velocity_error_max: float | None
    position_error_median: float | None
    position_error_p95: float | None

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class TrackEvaluator:
    """Accumulates :class:`TrackingMetrics` frame by frame.

    Each frame the confirmed tracks are matched to the true covering spheres by Hungarian
    assignment on centre distance, a pair counting when closer than ``match_distance`` plus
    the true radius.

    A mover's *spell* in view is a run of consecutive frames on which it is visible; its
    first ``entry_frames`` frames are counted apart as well (:class:`TrackingMetrics`
    ``in_view_on_entry``, ``missed_on_entry``, ``tracked_after_entry_share``): a track is
    born on a mover's first view and confirmed on its ``confirm_hits``-th, so with the
    default ``entry_frames = confirm_hits - 1`` (2) those are the frames no tracker of this
    design can report it on. ``tracked_in_view_share`` counts every frame (issue 20's
    target is on it); the second share says how much of the rest is the tracker's.

    Parameters
    ----------
    match_distance : float
        m.
    entry_frames : int
        Frames at the start of each spell in view counted apart (>= 0).
    """

    def __init__(self, match_distance: float = 0.5, entry_frames: int = 2):
        if int(entry_frames) != entry_frames or entry_frames < 0:
            raise InputError(f"must be an integer >= 0, got {entry_frames}", field="entry_frames")
        self.match_distance = float(match_distance)
        self.entry_frames = int(entry_frames)
        self._frames = self._matches = self._switches = self._false = self._missed = 0
        self._in_view = self._tracked_in_view = 0
        self._entry_in_view = self._entry_missed = 0
        self._spell: dict[int, int] = {}  # obstacle index -> frames in view on end
        self._ids: set[int] = set()
        self._false_ids: set[int] = set()
        self._objects: set[int] = set()
        self._last: dict[int, int] = {}
        self._v_err: list[float] = []
        self._p_err: list[float] = []

    def update(
        self,
        tracks: Tracks,
        centers: ArrayLike,
        velocities: ArrayLike,
        radii: ArrayLike,
        visible: ArrayLike | None = None,
        moving: ArrayLike | None = None,
    ) -> None:
        """One frame: the tracks and the truth at the tracks' time.

        Parameters
        ----------
        tracks : Tracks
        centers, velocities : (K, 3) float
            True covering-sphere centres (m) and velocities (m/s).
        radii : (K,) float
            True covering radii, m.
        visible : (K,) bool, optional
            Which obstacles a tracker could see now: measured in the frame, not only inside
            its frustum (:func:`spheres_measured`); unmatched visible obstacles count as
            missed. Default: none counted.
        moving : (K,) bool, optional
            Which obstacles move (the others are static structure: not objects). Default:
            all.
        """
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        v = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(c),))
        seen = np.zeros(len(c), dtype=bool) if visible is None else np.asarray(visible, bool)
        if moving is not None:
            objects = np.flatnonzero(np.asarray(moving, dtype=bool))
            c, v, r, seen = c[objects], v[objects], r[objects], seen[objects]
        else:
            objects = np.arange(len(c))
        self._frames += 1
        conf = np.flatnonzero(tracks.reported)
        self._ids.update(int(i) for i in tracks.ids[conf])
        matched_truth = np.zeros(len(c), dtype=bool)
        if len(conf) and len(c):
            dist = np.linalg.norm(tracks.positions[conf, None, :] - c[None, :, :], axis=2)
            gate = self.match_distance + r[None, :]
            rows, cols = linear_sum_assignment(np.where(dist <= gate, dist, 1e6))
            ok = dist[rows, cols] <= gate[0, cols]
            rows, cols = rows[ok], cols[ok]
            for row, col in zip(rows, cols, strict=True):
                track_id = int(tracks.ids[conf[row]])
                obstacle = int(objects[col])
                previous = self._last.get(obstacle)
                if previous is not None and previous != track_id:
                    self._switches += 1
                self._last[obstacle] = track_id
                self._objects.add(obstacle)
            matched_truth[cols] = True
            self._matches += len(rows)
            self._v_err.extend(np.linalg.norm(tracks.velocities[conf[rows]] - v[cols], axis=1))
            self._p_err.extend(dist[rows, cols])
            false = np.setdiff1d(np.arange(len(conf)), rows)
        else:
            false = np.arange(len(conf))
        self._false += len(false)
        self._false_ids.update(int(i) for i in tracks.ids[conf[false]])
        self._missed += int(np.count_nonzero(seen & ~matched_truth))
        self._in_view += int(np.count_nonzero(seen))
        self._tracked_in_view += int(np.count_nonzero(seen & matched_truth))
        spell = np.array([self._spell.get(int(o), 0) for o in objects], dtype=np.intp)
        spell = np.where(seen, spell + 1, 0)
        self._spell = {int(o): int(n) for o, n in zip(objects, spell, strict=True)}
        entry = seen & (spell <= self.entry_frames)
        self._entry_in_view += int(np.count_nonzero(entry))
        self._entry_missed += int(np.count_nonzero(entry & ~matched_truth))

    @property
    def position_errors(self) -> FloatArray:
        """(matches,) float, m: every matched centre error so far."""
        return np.asarray(self._p_err, dtype=np.float64)

    @property
    def velocity_errors(self) -> FloatArray:
        """(matches,) float, m/s: every matched velocity error so far."""
        return np.asarray(self._v_err, dtype=np.float64)

    def metrics(self) -> TrackingMetrics:
        def stat(values: list[float], f: Any) -> float | None:
            return round(float(f(np.asarray(values))), 4) if values else None

        return TrackingMetrics(
            frames=self._frames,
            tracks=len(self._ids),
            objects=len(self._objects),
            matches=self._matches,
            id_switches=self._switches,
            false_tracks=self._false,
            false_track_ids=len(self._false_ids),
            missed=self._missed,
            in_view=self._in_view,
            tracked_in_view_share=(
                round(self._tracked_in_view / self._in_view, 4) if self._in_view else None
            ),
            in_view_on_entry=self._entry_in_view,
            missed_on_entry=self._entry_missed,
            tracked_after_entry_share=(
                round(1.0 - (self._missed - self._entry_missed) / after, 4)
                if (after := self._in_view - self._entry_in_view)
                else None
            ),
            velocity_error_median=stat(self._v_err, np.median),
            velocity_error_p95=stat(self._v_err, lambda a: np.percentile(a, 95)),
            velocity_error_max=stat(self._v_err, np.max),
            position_error_median=stat(self._p_err, np.median),
            position_error_p95=stat(self._p_err, lambda a: np.percentile(a, 95)),
        )
