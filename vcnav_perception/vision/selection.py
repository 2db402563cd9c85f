"""Choosing the avoidance direction from a scan (Ming & Huang 2021, Sec. 3.2).

1. Take the innermost cone that has a free boundary.
2. Find its circular runs of consecutive free boundaries (:func:`free_intervals`); a run may
   wrap from boundary ``M-1`` to ``0``.
3. Take the longest run; ties go to the run whose middle is closest to the goal direction,
   then to the lowest start index.
4. ``a_opt`` is the unit direction at the run's angular middle,
   ``phi = 2 pi (start + (length - 1) / 2) / M`` (a boundary for odd lengths, halfway between
   two for even ones).

A cone whose boundaries are all free is one run of length ``M`` starting at boundary 0; a
full circle has no ends, so its middle is placed opposite its start: boundary ``M/2``
(``phi = pi``, toward ``-e1``, a left turn). Two cases differ:

* the chosen cone is **not** the innermost: an inner cone is blocked, so the obstacle sits
  inside the free cone's ring, straight ahead. The vehicle must turn; it takes the full
  circle's middle.
* the chosen cone **is** the innermost (only the original switching gets here: an outer cone
  sees an obstacle, the heading itself is clear). ``all_free`` decides:

  ``keep-heading`` (the default)
      ``a_opt = a``: fly on until the outer cones clear.
  ``run-middle``
      the full circle's middle, as above: the reading under which the original method turns
      left while an outer cone still sees an obstacle (the paper's Fig. 12). Measured in this
      package it makes the original switching orbit a single static obstacle until the trap
      rule ends the run, because an obstacle hugged at clearance ``rho`` stays in the outer
      cones' reach.

When every boundary of every cone is blocked the paper's method has no answer (its Fig. 3).
The package then falls back: it turns toward the outermost cone's boundary with the
farthest measured surface (``range``; unknown counts as 0, ties as in step 3), or holds the
heading when every boundary measures the same (typically all ``inf``: the blocking obstacle
is beside the apex, where no boundary ray looks, so no side is known to be better); the
planner flies it at the avoidance speed ``v_avoid in (v_obs, v_max]`` (at ``V_min``, below
``v_obs``, any obstacle could catch the vehicle); the choice is marked ``fallback=True`` and
the simulation logs and counts it.

With a prediction (``perception.prediction: oracle | tracked``, beyond the paper) the
farthest measured surface can be the worst way out: a predicted extent may be on its way
into exactly that boundary, or a ring's hole may look far. The fallback then scores each
candidate ``d`` — the outermost cone's boundaries ``d_k`` and the held heading ``a`` — by
how far the vehicle gets along it, flown at ``v_avoid``, before anything known comes within
``rho``:

    free(d) = min( s_pred(d), m(d) )

``s_pred(d)`` the first arc length in ``[0, l_N]`` at which a predicted extent comes within
``rho`` of ``P + s d`` at ``tau = s / v_avoid`` (``inf`` if none does; the ``first_contact``
argument, :meth:`Prediction.first_contact
<vcnav_perception.prediction.moving_spheres.Prediction.first_contact>`). ``m(d)`` is the
measured free length, by the same clearance test that blocks a boundary: a boundary is
blocked when a measured surface comes within ``rho`` of its segment, not only on its ray,
so a surface beside the ray, within ``rho``, ends the free length where the growing
segment ``P .. P + s d`` first comes within ``rho`` of it. With the scan's
:attr:`~vcnav_perception.vision.scan.ConeScan.clear_length` (the ``depth`` backend's
measured points, the ``spheres`` backend's spheres) that is
``m(d) = min(clear(d), max(r(d) - rho, 0))`` for a boundary (``clear(d)`` the clear length
up to ``l_N``, ``r(d)`` its own sample's range, whose surface the scan also tests;
``nan`` counts as 0) and ``m(a) = clear(a)`` for the heading. A scan without it (the
``rays`` backend) has only the rays: ``m(d) = max(r(d) - rho, 0)``, and for ``a``, which no
boundary ray measures, the nearest surface the innermost cone measures around it, minus
``rho``. It holds the heading when ``free(a)`` is larger
than every boundary's, or when no boundary's differs from another's and ``free(a)`` is as
large (the paper's rule's "no side is better"); else it turns to a boundary with the
largest ``free`` to within ``rho`` (the clearance the whole test works at: free lengths
that close are equally good, and a millimetre more must not turn the vehicle from the
goal), the one closest to the goal direction, then the lowest index.
Without a prediction the rule above is unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.errors import InputError, one_of
from .cones import VisionCones
from .scan import ConeScan

__all__ = [
    "ALL_FREE_POLICIES",
    "DirectionChoice",
    "FirstContact",
    "free_intervals",
    "run_middle_azimuth",
    "select_direction",
]

AllFreePolicy = Literal["keep-heading", "run-middle"]
#: ``first_contact(directions (K, 3), lengths (K,)) -> (K,)`` arc lengths, m, from the apex:
#: where a predicted extent first comes within ``rho`` of each segment (``inf``: nowhere).
FirstContact = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
ALL_FREE_POLICIES: tuple[str, ...] = ("keep-heading", "run-middle")


@dataclass(frozen=True, eq=False)
class DirectionChoice:
    """The chosen avoidance direction.

    Attributes
    ----------
    direction : (3,) float
        Unit ``a_opt`` in the scan frame's parent.
    cone : int
        Cone index the direction comes from (the outermost cone for a fallback).
    azimuth : float
        ``phi`` of the direction on that cone, radians; ``nan`` when the direction is the
        axis ``a`` itself (a kept heading, or a held fallback).
    run_start, run_length : int
        The chosen run of free boundaries (``run_length = 0`` for a fallback).
    fallback : bool
        Every boundary of every cone was blocked.
    """

    direction: NDArray[np.float64]
    cone: int
    azimuth: float
    run_start: int
    run_length: int
    fallback: bool = False


def free_intervals(free: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Circular runs of ``True`` in one cone's boundaries.

    Parameters
    ----------
    free : (M,) bool

    Returns
    -------
    starts, lengths : (R,) int
        Run ``r`` covers boundaries ``starts[r], ..., starts[r] + lengths[r] - 1`` modulo ``M``.
        All free gives one run ``(0, M)``; none free gives empty arrays.

    Examples
    --------
    >>> free_intervals([True, False, False, True, True])
    (array([3]), array([3]))
    """
    f = np.asarray(free, dtype=bool)
    m = f.size
    if f.all():
        return np.array([0], dtype=np.intp), np.array([m], dtype=np.intp)
    if not f.any():
        return np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp)
    shift = int(np.argmin(f))  # a blocked boundary: no run crosses it
    rolled = np.roll(f, -shift).astype(np.int8)
    edges = np.diff(np.concatenate(([0], rolled, [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    return ((starts + shift) % m).astype(np.intp), (ends - starts).astype(np.intp)


def run_middle_azimuth(start: int, length: int, boundaries: int) -> float:
    """Angular middle ``phi`` (radians, in [0, 2 pi)) of a run of free boundaries.

    A full circle (``length == boundaries``) has its middle opposite its start.
    """
    middle = start + boundaries / 2.0 if length >= boundaries else start + (length - 1) / 2.0
    return float((2.0 * np.pi * middle / boundaries) % (2.0 * np.pi))


def select_direction(
    scan: ConeScan,
    cones: VisionCones,
    *,
    goal_direction: ArrayLike | None = None,
    all_free: AllFreePolicy | str = "keep-heading",
    first_contact: FirstContact | None = None,
    clearance: float = 0.0,
) -> DirectionChoice:
    """Pick ``a_opt`` from a scan: innermost cone with a free boundary, its longest free run,
    that run's middle (see the module docstring for ties and the all-blocked fallback).

    Parameters
    ----------
    scan : ConeScan
    cones : VisionCones
        The cones the scan was made with.
    goal_direction : (3,) float, optional
        Unit direction to the goal, in the same frame as the scan's parent; breaks ties.
    all_free : {'keep-heading', 'run-middle'}
        What a fully free *innermost* cone gives: ``a``, or its full-circle middle
        (``phi = pi``). A fully free outer cone always gives its full-circle middle.
    first_contact : callable, optional
        With a prediction: where its extents first come within ``rho`` of segments from the
        apex, flown at the fallback's speed (:data:`FirstContact`). Only the all-blocked
        fallback reads it (module docstring).
    clearance : float
        ``rho``, m, subtracted from measured ranges in the predictive fallback.
    """
    if scan.shape != cones.shape:
        raise InputError(f"has shape {scan.shape}, the cones {cones.shape}", field="scan")
    if all_free not in ALL_FREE_POLICIES:
        raise InputError(one_of(ALL_FREE_POLICIES, all_free), field="all_free")
    goal = None if goal_direction is None else np.asarray(goal_direction, dtype=np.float64)
    m = cones.boundaries
    frame = scan.frame

    def closeness(directions: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros(len(directions)) if goal is None else directions @ goal

    for c in range(cones.count):
        starts, lengths = free_intervals(scan.free[c])
        if starts.size == 0:
            continue
        if c == 0 and lengths[0] == m and all_free == "keep-heading":
            return DirectionChoice(frame.axis.copy(), c, float("nan"), 0, m)
        longest = np.flatnonzero(lengths == lengths.max())
        azimuths = np.array(
            [run_middle_azimuth(int(starts[i]), int(lengths[i]), m) for i in longest]
        )
        directions = np.array([cones.direction_at(frame, c, phi) for phi in azimuths])
        # lexsort: last key is primary -> most goal-ward first, then lowest start index
        order = np.lexsort((starts[longest], -closeness(directions)))
        best = int(order[0])
        i = int(longest[best])
        return DirectionChoice(
            directions[best], c, float(azimuths[best]), int(starts[i]), int(lengths[i])
        )

    # Fallback: every boundary of every cone is blocked.
    c = cones.count - 1
    if first_contact is not None:
        return _predictive_fallback(scan, cones, first_contact, clearance, closeness)
    ranges = np.nan_to_num(scan.range[c], nan=0.0, posinf=np.inf)
    if np.all(ranges == ranges[0]):
        # No boundary measures farther than another (e.g. an obstacle beside the apex blocks
        # every segment while every ray is clear): no side is known to be better, so hold.
        return DirectionChoice(frame.axis.copy(), c, float("nan"), 0, 0, fallback=True)
    best_k = np.flatnonzero(ranges == ranges.max())
    return _turn_to_boundary(cones.directions(frame)[c], best_k, c, cones, closeness)


def _predictive_fallback(
    scan: ConeScan,
    cones: VisionCones,
    first_contact: FirstContact,
    clearance: float,
    closeness: Callable[[NDArray[np.float64]], NDArray[np.float64]],
) -> DirectionChoice:
    """The all-blocked fallback with a prediction: the candidate (outermost boundaries, held
    heading) with the largest ``free(d) = min(s_pred(d), m(d))`` (module docstring)."""
    c = cones.count - 1
    frame = scan.frame
    boundaries = cones.directions(frame)[c]  # (M, 3)
    candidates = np.vstack([boundaries, frame.axis[None, :]])  # (M + 1, 3), heading last
    ranges = np.nan_to_num(scan.range[c], nan=0.0, posinf=np.inf)
    lengths = np.full(len(candidates), float(cones.lengths[c]))
    if scan.clear_length is None:  # the rays only
        around = np.nan_to_num(scan.range[0], nan=0.0, posinf=np.inf).min()
        measured = np.maximum(np.append(ranges, around) - clearance, 0.0)
    else:  # the clearance test along each candidate, and each boundary's own sample
        clear = np.asarray(scan.clear_length(candidates, lengths), dtype=np.float64)
        sample = np.append(np.maximum(ranges - clearance, 0.0), np.inf)
        measured = np.minimum(clear, sample)
    predicted = np.asarray(first_contact(candidates, lengths), dtype=np.float64)
    free = np.minimum(predicted, measured)
    ahead, sides = free[-1], free[:-1]
    if ahead > sides.max() or (np.all(sides == sides[0]) and ahead >= sides[0]):
        # the heading gets farthest, or no side is better and it is as good: hold
        return DirectionChoice(frame.axis.copy(), c, float("nan"), 0, 0, fallback=True)
    best_k = np.flatnonzero(sides >= sides.max() - clearance)  # within rho: equally good
    return _turn_to_boundary(boundaries, best_k, c, cones, closeness)


def _turn_to_boundary(
    boundaries: NDArray[np.float64],
    best_k: NDArray[np.intp],
    c: int,
    cones: VisionCones,
    closeness: Callable[[NDArray[np.float64]], NDArray[np.float64]],
) -> DirectionChoice:
    """The fallback's turn to one of the equally good boundaries ``best_k`` of cone ``c``
    (``boundaries``: its (M, 3) directions): the one closest to the goal direction, then the
    lowest index (as step 3's ties)."""
    order = np.lexsort((best_k, -closeness(boundaries[best_k])))
    k = int(best_k[order[0]])
    return DirectionChoice(boundaries[k].copy(), c, float(cones.azimuths[k]), k, 0, fallback=True)
