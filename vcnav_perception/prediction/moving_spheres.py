"""Predictive cone test: is a boundary blocked *when the UAV would be there*? (issue 9)

The paper's test (Ming & Huang 2021, Sec. 3) is instantaneous: boundary ``k`` of cone ``c``
is blocked when an obstacle comes within ``rho`` of the segment ``P .. P + l_c d_ck`` now.
Among moving obstacles the vehicle reaches arc length ``s`` of the boundary only at
``tau = s / V`` (``V`` the speed it flies at); the predictive test asks whether the
obstacle's predicted extent at ``tau`` comes within ``rho`` of that point:

    blocked(c, k)  <=>  exists s in [0, l_c]:  |P + s d_ck - x(s / V)| <= R(s / V) + rho

Predicted extents
    :class:`MovingSpheres`, a set of *pieces*; piece ``j`` is a sphere whose centre moves
    linearly and whose radius grows linearly with the look-ahead time ``tau`` (s, from the
    scan time), over a window ``tau in [tau0_j, tau1_j]``:

        x_j(tau) = c_j + u_j tau,     R_j(tau) = r_j + g_j tau

    Two sources build them:

    * :func:`spheres_from_tracks` (``prediction: tracked``): one piece per track, valid for
      every ``tau >= 0``, ``c, u`` the track's state predicted to the scan time, ``r`` its
      extent plus ``n_sigma`` position standard deviations and ``g = n_sigma`` velocity
      standard deviations. Since ``|P_pv| <= sqrt(P_pp P_vv)`` (a covariance is positive
      semi-definite), ``sqrt(P_pp + 2 tau P_pv + tau^2 P_vv) <= sqrt(P_pp) + tau sqrt(P_vv)``:
      the linear radius covers the ``n_sigma`` ball of the extrapolated estimate (not
      unmodelled accelerations: the constant-velocity model assumes none).
    * :func:`oracle_spheres` (``prediction: oracle``): the simulator's true motion of each
      covering sphere. Static and constant-velocity motions are one exact piece. Any other
      motion (waypoints, oscillation) is cut into chords between samples ``tau_i = i dtau``;
      with top speed ``v``, the true centre is within ``v dtau / 2`` of the chord at the same
      time (``x(tau) - chord(tau) = (1 - l)(x(tau) - x_i) + l (x(tau) - x_i+1)``, ``l`` the
      fraction of the interval, norm ``<= 2 l (1 - l) v dtau <= v dtau / 2``), so each chord
      piece's radius is widened by that: conservative, never optimistic.

Exact test of one piece (no sampling)
    With ``a = P - c``, ``b = d - u / V``, ``alpha = r + rho``, ``beta = g / V`` (both
    ``>= 0``, so ``alpha + beta s >= 0`` and both sides may be squared), the condition at
    arc length ``s`` is ``|a + s b| <= alpha + beta s``, i.e. ``q(s) <= 0`` for the quadratic

        q(s) = A s^2 + 2 B s + C,   A = |b|^2 - beta^2,  B = a.b - alpha beta,  C = |a|^2 - alpha^2

    on the piece's arc window ``s in [V tau0, V tau1]`` intersected with ``[0, l_c]``. The
    minimum of a quadratic on an interval is at an end or, when ``A > 0``, at the clipped
    vertex ``-B / A``: three evaluations, vectorised over (boundaries, pieces).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.errors import InputError
from ..vision.cones import ConeFrame, VisionCones
from ..vision.scan import ConeScan
from ..world.obstacles import ConstantVelocity, ObstacleSet, Static
from .tracking import Tracks

__all__ = [
    "PREDICTIONS",
    "MovingSpheres",
    "Prediction",
    "blocked_boundaries",
    "first_contact",
    "merge_blocked",
    "oracle_spheres",
    "pieces_blocked",
    "segments_blocked",
    "spheres_from_tracks",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

#: Default chord length of the oracle's samples for non-linear motions, s.
ORACLE_STEP = 0.25

#: ``perception.prediction``: the paper's instantaneous test, the simulator's true motion,
#: tracks from the depth stream.
PREDICTIONS: tuple[str, ...] = ("none", "oracle", "tracked")


@dataclass(frozen=True, eq=False)
class MovingSpheres:
    """Predicted obstacle extents: linearly moving, linearly growing spheres (module doc).

    Attributes
    ----------
    centers : (K, 3) float
        ``c_j``, m: where the centre is extrapolated to at ``tau = 0`` (the scan time).
    velocities : (K, 3) float
        ``u_j``, m/s.
    radii : (K,) float
        ``r_j`` at ``tau = 0``, m (the obstacle's extent; ``rho`` is added by the test).
    growth : (K,) float
        ``g_j``, m/s, ``>= 0``: how fast the radius grows with look-ahead time.
    tau_start, tau_end : (K,) float
        The window of look-ahead times ``[tau0_j, tau1_j]`` (s) where piece ``j`` holds;
        ``tau_end`` may be ``inf``.
    source : (K,) int
        Which obstacle or track each piece stands for (a track id, an obstacle index).
    """

    centers: FloatArray
    velocities: FloatArray
    radii: FloatArray
    growth: FloatArray
    tau_start: FloatArray
    tau_end: FloatArray
    source: NDArray[np.intp]

    @classmethod
    def create(
        cls,
        centers: ArrayLike,
        velocities: ArrayLike,
        radii: ArrayLike,
        *,
        growth: ArrayLike = 0.0,
        tau_start: ArrayLike = 0.0,
        tau_end: ArrayLike = np.inf,
        source: ArrayLike | None = None,
    ) -> MovingSpheres:
        """Checked constructor: shapes broadcast to ``K`` pieces, radii and growth ``>= 0``.

        Raises
        ------
        InputError
            Naming the argument that is malformed.
        """
        c, u = (np.asarray(a, dtype=np.float64) for a in (centers, velocities))
        for name, a in (("centers", c), ("velocities", u)):
            if a.ndim not in (1, 2) or a.shape[-1:] != (3,):
                raise InputError(f"must be (K, 3), got shape {a.shape}", field=name)
        c, u = c.reshape(-1, 3), u.reshape(-1, 3)
        k = len(c)
        if u.shape != c.shape:
            raise InputError(f"must be {c.shape} like centers, got {u.shape}", field="velocities")
        out = {}
        for name, value in (("radii", radii), ("growth", growth), ("tau_start", tau_start),
                            ("tau_end", tau_end)):  # fmt: skip
            a = np.asarray(value, dtype=np.float64)
            if a.ndim > 1 or (a.ndim == 1 and len(a) not in (1, k)):
                raise InputError(f"must be a number or (K,) = ({k},), got {a.shape}", field=name)
            out[name] = np.broadcast_to(a, (k,)).copy()
        for name in ("radii", "growth"):
            if not np.all(np.isfinite(out[name]) & (out[name] >= 0.0)):
                raise InputError("must be finite and >= 0", field=name)
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(u))):
            raise InputError("centers and velocities must be finite", field="centers")
        if np.any(np.isnan(out["tau_start"]) | np.isnan(out["tau_end"])):
            raise InputError("must not be NaN", field="tau_start")
        src = np.arange(k) if source is None else np.asarray(source, dtype=np.intp).reshape(k)
        return cls(c, u, out["radii"], out["growth"], out["tau_start"], out["tau_end"], src)

    @classmethod
    def empty(cls) -> MovingSpheres:
        return cls.create(np.empty((0, 3)), np.empty((0, 3)), np.empty(0))

    def __len__(self) -> int:
        return len(self.radii)

    def at(self, tau: float) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Centres (K, 3), radii (K,) and which pieces hold (K,) at look-ahead ``tau`` (s)."""
        holds = (self.tau_start <= tau) & (tau <= self.tau_end)
        return self.centers + self.velocities * tau, self.radii + self.growth * tau, holds

    def concatenate(self, other: MovingSpheres) -> MovingSpheres:
        """Both sets of pieces in one."""
        return MovingSpheres(
            *(np.concatenate([getattr(self, f), getattr(other, f)]) for f in _FIELDS)
        )


_FIELDS = ("centers", "velocities", "radii", "growth", "tau_start", "tau_end", "source")


@dataclass(frozen=True, eq=False)
class Prediction:
    """What a predictive perception expects of the obstacles, as a planner receives it
    (:attr:`Observation.prediction <vcnav_perception.planners.base.Observation>`).

    Attributes
    ----------
    source : {'oracle', 'tracked'}
        Where the prediction comes from (``perception.prediction``).
    time : float
        The scan time, s: look-ahead ``tau = 0``.
    spheres : MovingSpheres
        Predicted extents in the world, obstacles out of the field of view included (a
        tracked prediction remembers them; the oracle knows them).
    clearance : float
        ``rho``, m, the clearance the extents are tested with.
    """

    source: str
    time: float
    spheres: MovingSpheres
    clearance: float

    def blocks(
        self, origin: ArrayLike, directions: ArrayLike, lengths: ArrayLike, speed: float
    ) -> BoolArray:
        """Which segments ``origin + s d``, ``s in [0, l]``, flown at ``speed`` (m/s) from
        the scan time, a predicted extent comes within ``clearance`` of
        (:func:`segments_blocked`) : ``directions.shape[:-1]`` bool."""
        return segments_blocked(origin, directions, lengths, speed, self.spheres, self.clearance)

    def first_contact(
        self, origin: ArrayLike, directions: ArrayLike, lengths: ArrayLike, speed: float
    ) -> FloatArray:
        """How far along each segment (flown at ``speed`` from the scan time) the vehicle
        gets before a predicted extent comes within ``clearance`` of it
        (:func:`first_contact`): ``directions.shape[:-1]`` arc lengths, m, ``inf`` where
        none does."""
        return first_contact(origin, directions, lengths, speed, self.spheres, self.clearance)


# --------------------------------------------------------------------------- the test
def segments_blocked(
    origin: ArrayLike,
    directions: ArrayLike,
    lengths: ArrayLike,
    speed: float,
    spheres: MovingSpheres,
    clearance: float,
) -> BoolArray:
    """Which segments are blocked by the predicted spheres when flown at ``speed``.

    Segment ``i`` is ``origin + s d_i``, ``s in [0, l_i]``, its point at ``s`` reached at
    ``tau = s / speed``; it is blocked when some piece ``j`` holding at that ``tau`` comes
    within ``clearance`` of it: ``|origin + s d_i - x_j(tau)| <= R_j(tau) + clearance``.
    Exact (module docstring): no sampling along the segment.

    Parameters
    ----------
    origin : (3,) float
        Segment start (the UAV position), m.
    directions : (..., 3) float
        Unit directions.
    lengths : (...) float
        Segment lengths, m, broadcast against ``directions[..., 0]``.
    speed : float
        ``V > 0``, m/s: how fast the vehicle moves along each segment.
    spheres : MovingSpheres
    clearance : float
        ``rho >= 0``, m.

    Returns
    -------
    blocked : (...) bool
    """
    shape, pairs = _segment_quadratics(origin, directions, lengths, speed, spheres, clearance)
    if pairs is None:
        return np.zeros(shape, dtype=bool)
    return np.any(_pairs_blocked(pairs[1:]), axis=1).reshape(shape)


def pieces_blocked(
    origin: ArrayLike,
    direction: ArrayLike,
    length: float,
    speed: float,
    spheres: MovingSpheres,
    clearance: float,
) -> BoolArray:
    """Which pieces block one segment flown at ``speed`` : (K,) bool, one per piece of
    ``spheres`` (:func:`segments_blocked` of that segment and that piece alone, for every
    piece in one pass: the same quadratics, the same test).

    Parameters
    ----------
    origin : (3,) float
        Segment start, m.
    direction : (3,) float
        Unit direction.
    length : float
        Segment length, m.
    speed, spheres, clearance
        As :func:`segments_blocked`.
    """
    out = np.zeros(len(spheres), dtype=bool)
    d = np.asarray(direction, dtype=np.float64).reshape(1, 3)
    _, pairs = _segment_quadratics(origin, d, length, speed, spheres, clearance)
    if pairs is not None:
        out[pairs[0]] = _pairs_blocked(pairs[1:])[0]
    return out


def _pairs_blocked(pairs: _Pairs) -> BoolArray:
    """Which (segment, piece) pairs of :func:`_segment_quadratics` come within the
    clearance: (S, K) bool, ``q(s) <= 0`` at the lowest point of the arc window."""
    quad, half, const, lo, hi = pairs
    valid = lo <= hi

    def q(s: FloatArray) -> FloatArray:
        return (quad * s + 2.0 * half) * s + const

    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(quad > 0.0, -half / quad, lo)
    vertex = np.clip(vertex, lo, hi)
    lowest = np.minimum(np.minimum(q(np.broadcast_to(lo, hi.shape)), q(hi)), q(vertex))
    return valid & (lowest <= 0.0)


def first_contact(
    origin: ArrayLike,
    directions: ArrayLike,
    lengths: ArrayLike,
    speed: float,
    spheres: MovingSpheres,
    clearance: float,
) -> FloatArray:
    """The first arc length at which each segment, flown at ``speed``, is blocked.

    The smallest ``s in [0, l_i]`` with ``|origin + s d_i - x_j(s / V)| <= R_j(s / V) +
    clearance`` for some piece ``j`` holding at ``tau = s / V``, i.e. the first ``s`` of its
    arc window ``[lo, hi]`` where ``q(s) <= 0`` (module docstring): ``lo`` when
    ``q(lo) <= 0``, else the root ``s* = (-B - sqrt(B^2 - A C)) / A`` where ``q`` turns
    non-positive (the smaller root when ``A > 0``, the larger when ``A < 0``; written
    ``C / (-B + sqrt(B^2 - A C))`` where ``B < 0``, which also holds for ``A = 0``) when it
    lies in ``[lo, hi]``. Exact, as :func:`segments_blocked` (which is ``first_contact <= l``).

    Parameters
    ----------
    origin, directions, lengths, speed, spheres, clearance
        As :func:`segments_blocked`.

    Returns
    -------
    s : (...) float
        m, ``inf`` where no piece comes within ``clearance`` of the segment.
    """
    shape, pairs = _segment_quadratics(origin, directions, lengths, speed, spheres, clearance)
    if pairs is None:
        return np.full(shape, np.inf)
    quad, half, const, lo, hi = pairs[1:]
    lo = np.broadcast_to(lo, quad.shape)
    valid = lo <= hi
    q_lo = (quad * lo + 2.0 * half) * lo + const
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = half * half - quad * const
        sq = np.sqrt(np.maximum(disc, 0.0))
        # both forms of the same root, each where it has no cancellation
        root = np.where(half < 0.0, const / (-half + sq), (-half - sq) / quad)
        root = np.where((disc >= 0.0) & np.isfinite(root), root, np.inf)
    first = np.where(q_lo <= 0.0, lo, np.where((root >= lo) & (root <= hi), root, np.inf))
    first = np.where(valid, first, np.inf)
    return first.min(axis=1).reshape(shape)


#: ``(A, B, C, lo, hi)`` of :func:`_segment_quadratics`.
_Pairs = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
#: ``(kept, A, B, C, lo, hi)``: which pieces the pairs are of, (K,) int, and the pairs.
_KeptPairs = tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


def _segment_quadratics(
    origin: ArrayLike,
    directions: ArrayLike,
    lengths: ArrayLike,
    speed: float,
    spheres: MovingSpheres,
    clearance: float,
) -> tuple[tuple[int, ...], _KeptPairs | None]:
    """The checked inputs of :func:`segments_blocked` and :func:`first_contact` as the
    quadratic ``q(s) = A s^2 + 2 B s + C`` of every (segment, reachable piece) pair (module
    docstring): ``(shape, (kept, A, B, C, lo, hi))`` with ``shape`` the segments' shape,
    ``kept`` (K,) the indices of the reachable pieces, ``A, B, hi`` of shape (S, K), ``C``
    (K,), ``lo`` (1, K) (each piece's arc window ``[lo, hi]``); ``(shape, None)`` when no
    piece can reach any segment.

    Raises
    ------
    InputError
        Bad shapes, a speed that is not ``> 0`` or a clearance that is not ``>= 0``.
    """
    p = np.asarray(origin, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    if p.shape != (3,) or d.shape[-1:] != (3,):
        raise InputError(
            f"origin must be (3,) and directions (..., 3), got {p.shape} and {d.shape}",
            field="directions",
        )
    v = float(speed)
    if not (np.isfinite(v) and v > 0.0):
        raise InputError(f"must be a finite number > 0 m/s, got {speed}", field="speed")
    rho = float(clearance)
    if not (np.isfinite(rho) and rho >= 0.0):
        raise InputError(f"must be a finite number >= 0 m, got {clearance}", field="clearance")
    shape = d.shape[:-1]
    length = np.broadcast_to(np.asarray(lengths, dtype=np.float64), shape).reshape(-1)
    d = d.reshape(-1, 3)
    if len(spheres) == 0 or len(d) == 0:
        return shape, None
    keep = _reachable(p, spheres, v, float(length.max()), rho)
    if not np.any(keep):
        return shape, None
    c = spheres.centers[keep]
    u = spheres.velocities[keep]
    alpha = spheres.radii[keep] + rho  # (K,)
    beta = spheres.growth[keep] / v
    a = p - c  # (K, 3)
    b = d[:, None, :] - u[None, :, :] / v  # (S, K, 3)
    quad = np.einsum("skj,skj->sk", b, b) - beta * beta
    half = np.einsum("skj,kj->sk", b, a) - alpha * beta
    const = np.einsum("kj,kj->k", a, a) - alpha * alpha
    lo = np.maximum(v * spheres.tau_start[keep], 0.0)[None, :]  # (1, K)
    with np.errstate(invalid="ignore"):
        hi = np.minimum(v * spheres.tau_end[keep][None, :], length[:, None])  # (S, K)
    return shape, (np.flatnonzero(keep), quad, half, const, lo, hi)


def _reachable(
    origin: FloatArray, spheres: MovingSpheres, speed: float, s_max: float, rho: float
) -> BoolArray:
    """Pieces that can come within ``rho`` of some point reached within ``s_max`` (cull).

    Over ``tau in [t0, t1]`` (``t1 <= s_max / V``) a piece's centre stays within
    ``|u| (t1 - t0) / 2`` of its mid-window position and its radius below ``R(t1)``; a
    segment point is within ``s_max`` of the origin. So a piece whose mid-window centre is
    farther than ``s_max + |u| (t1 - t0) / 2 + R(t1) + rho`` from the origin cannot block.
    """
    t_reach = s_max / speed
    t0 = np.maximum(spheres.tau_start, 0.0)
    t1 = np.minimum(spheres.tau_end, t_reach)
    mid = 0.5 * (t0 + t1)
    centre = spheres.centers + spheres.velocities * mid[:, None]
    drift = np.linalg.norm(spheres.velocities, axis=1) * 0.5 * (t1 - t0)
    reach = s_max + drift + spheres.radii + spheres.growth * t1 + rho
    return (t0 <= t1) & (np.linalg.norm(centre - origin, axis=1) <= reach)


def blocked_boundaries(
    cones: VisionCones,
    frame: ConeFrame,
    apex: ArrayLike,
    speed: float,
    spheres: MovingSpheres,
    clearance: float,
) -> BoolArray:
    """The predictive test of every cone boundary : (N, M) bool (:func:`segments_blocked`
    of the segments ``apex .. apex + l_c d_ck``; ``frame`` in world coordinates)."""
    return segments_blocked(
        apex, cones.directions(frame), cones.lengths[:, None], speed, spheres, clearance
    )


def merge_blocked(scan: ConeScan, blocked: ArrayLike) -> ConeScan:
    """A scan with more boundaries blocked (e.g. by a prediction): ``blocked`` (N, M) bool
    boundaries become known and blocked; ``range`` is kept (it is a measurement)."""
    extra = np.asarray(blocked, dtype=bool)
    if extra.shape != scan.shape:
        raise InputError(f"must be {scan.shape}, got {extra.shape}", field="blocked")
    return ConeScan.from_measurements(
        scan.blocked_measured | extra,
        scan.range,
        scan.known | extra,
        scan.frame,
        scan.unknown,
        scan.clear_length,
    )


# --------------------------------------------------------------------------- sources
def oracle_spheres(
    obstacles: ObstacleSet, t: float, horizon: float, *, step: float = ORACLE_STEP
) -> MovingSpheres:
    """The obstacles' true covering spheres over look-ahead times ``[0, horizon]`` (s) from
    time ``t`` (s): ``prediction: oracle`` (simulator truth; see the module docstring).

    Static and constant-velocity obstacles are one exact piece each (valid for every
    ``tau >= 0``); others are chords of ``step`` seconds widened by ``max_speed * step / 2``.
    """
    horizon = float(horizon)
    if not (np.isfinite(horizon) and horizon >= 0.0):
        raise InputError(f"must be a finite number >= 0 s, got {horizon}", field="horizon")
    if not (np.isfinite(step) and step > 0.0):
        raise InputError(f"must be a finite number > 0 s, got {step}", field="step")
    linear = [isinstance(o.motion, (Static, ConstantVelocity)) for o in obstacles]
    parts: list[MovingSpheres] = []
    idx = np.flatnonzero(linear)
    if idx.size:
        centers = obstacles.sphere_centers(t)[idx]
        velocities = obstacles.velocities(t)[idx]
        parts.append(MovingSpheres.create(centers, velocities, obstacles.radii[idx], source=idx))
    others = np.flatnonzero(~np.asarray(linear, dtype=bool))
    if others.size:
        n = max(1, int(np.ceil(horizon / step - 1e-9)))
        taus = step * np.arange(n + 1)
        samples = np.array(
            [[obstacles[int(j)].sphere_center(t + tau) for tau in taus] for j in others]
        )  # (O, n + 1, 3)
        u = np.diff(samples, axis=1) / step  # (O, n, 3)
        c = samples[:, :-1] - u * taus[None, :-1, None]
        widen = np.array([obstacles[int(j)].motion.max_speed for j in others]) * step / 2.0
        parts.append(
            MovingSpheres.create(
                c.reshape(-1, 3),
                u.reshape(-1, 3),
                np.repeat(obstacles.radii[others] + widen, n),
                tau_start=np.tile(taus[:-1], len(others)),
                tau_end=np.tile(taus[1:], len(others)),
                source=np.repeat(others, n),
            )
        )
    out = MovingSpheres.empty()
    for part in parts:
        out = out.concatenate(part)
    return out


def spheres_from_tracks(tracks: Tracks, t: float, *, n_sigma: float = 2.0) -> MovingSpheres:
    """One piece per confirmed track whose velocity is known, predicted to time ``t``
    (``prediction: tracked``).

    Parameters
    ----------
    tracks : Tracks
        A snapshot from :meth:`Tracker.update
        <vcnav_perception.prediction.tracking.Tracker.update>`.
    t : float
        Scan time, s (``>=`` the snapshot's time; the state is extrapolated to it).
    n_sigma : float
        Standard deviations of position/velocity uncertainty added to radius and growth.

    Returns
    -------
    MovingSpheres
        ``source`` holds the track ids. Tracks whose velocity is still a guess
        (:attr:`Tracks.velocity_known` false: new, or only seen in part) are left out:
        their prediction would grow by ``n_sigma`` times an initial velocity uncertainty
        per second of look-ahead and block everything; what they stand for stays in the
        scan of the measured points. So are tracks not :attr:`Tracks.moving` (static
        structure: the scan of the measured points handles it).
    """
    if not isinstance(tracks, Tracks):
        raise InputError(f"must be a Tracks snapshot, got {type(tracks).__name__}", field="tracks")
    if not (np.isfinite(n_sigma) and n_sigma >= 0.0):
        raise InputError(f"must be a finite number >= 0, got {n_sigma}", field="n_sigma")
    now = tracks.predicted(t)
    keep = now.confirmed & now.velocity_known & now.reported
    return MovingSpheres.create(
        now.positions[keep],
        now.velocities[keep],
        now.radii[keep] + n_sigma * now.position_std[keep],
        growth=n_sigma * now.velocity_std[keep],
        source=now.ids[keep],
    )
