"""Which cone boundaries a point cloud blocks: the exact ``rho``-arc test.

A boundary ``k`` of cone ``c`` (unit direction ``d_ck``, length ``l_c``, from the apex) is
blocked by a point ``p`` (relative to the apex) when ``dist(p, segment 0 .. l_c d_ck) <=
rho``. The test works for any point cloud: the back-projected pixels of a depth image
(:mod:`vcnav_perception.perception.depth`), a LiDAR scan, points sampled on meshes.

The exact test, for a point at range ``r = |p|`` at angle ``delta`` from a unit boundary
direction ``d``: on the sphere of radius ``r > rho`` the distance to the segment grows
with ``delta`` (end cap ``sqrt(r^2 + l^2 - 2 r l cos delta)`` while ``r cos delta >= l``,
then ``r sin delta``, then ``r`` behind the apex), so it is ``<= rho`` on a cap
``cos delta >= kappa``:

    dist(p, segment) <= rho  <=>  r <= rho                          (blocks every boundary)
                              or  r <= l + rho  and  cos delta >= kappa(r, l)
    kappa(r, l) = sqrt(1 - rho^2 / r^2)             if r^2 <= l^2 + rho^2  (side)
                = (r^2 + l^2 - rho^2) / (2 l r)     otherwise              (end cap)

(the two agree, ``= l / r``, at ``r^2 = l^2 + rho^2``; ``r > l + rho`` gives
``kappa > 1``, never). With the point's polar angles in the cone frame, ``gamma`` from the
axis ``a`` and azimuth ``psi`` from ``e1`` toward ``e2``,

    cos delta = cos(gamma) cos(theta_c) + sin(gamma) sin(theta_c) cos(psi - phi_k),

so point ``p`` blocks, on cone ``c``, the circular arc of boundaries

    |wrap(psi - phi_k)| <= acos(C),
    C = (kappa - cos(gamma) cos(theta_c)) / (sin(gamma) sin(theta_c))

(``C <= -1``: the whole cone; ``C > 1``: none; ``sin gamma sin theta_c ~ 0``: all or
none by the sign of the numerator). Pixels are first culled exactly (a blocking point has
``r <= l_max + rho`` and, since ``sin delta <= rho / r``, ``gamma <= theta_max +
asin(min(1, rho / r))``); then the arcs are computed over (points x cones) and marked with
a circular difference array (``np.bincount`` of the arcs' start and end indices over
``2M`` slots, cumulative sum, fold the second half onto the first): ``O(P N)`` work, not
``O(P N M)``. Only the (point, cone) pairs with ``-1 < C <= 1`` have an arc to compute
(:func:`arc_cover`): the others block the whole cone or none of it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.errors import InputError
from ..vision.cones import ConeFrame, VisionCones

__all__ = [
    "ArcCover",
    "arc_cover",
    "blocked_by_points",
    "cap_cos",
    "points_blocked",
    "polar",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Below this ``sin(gamma) sin(theta_c)`` a point is on the cone axis (its arc is all or none).
_ON_AXIS = 1e-12


def cap_cos(r: FloatArray, lengths: FloatArray, rho: float) -> FloatArray:
    """``kappa(r, l_c)`` of points at ranges ``r`` (P, 1) for cones of lengths ``l_c`` (N,)
    : (P, N) (elementwise: ``r`` (1, P) and ``lengths`` (N, 1) give it as (N, P)); ``inf``
    where the point is out of the cone's reach (``r > l_c + rho``)."""
    r2, l2, rho2 = r * r, lengths * lengths, rho * rho
    with np.errstate(invalid="ignore"):
        side = np.sqrt(1.0 - rho2 / r2)
        cap = (r2 + l2 - rho2) / (2.0 * lengths * r)
    kappa = np.where(r2 <= l2 + rho2, side, cap)
    return np.where(r > lengths + rho, np.inf, kappa)


def polar(unit: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``cos gamma, sin gamma, psi`` (P, 1) of unit vectors (P, 3) in cone coordinates."""
    cos_g = unit[:, 2:3]
    sin_g = np.hypot(unit[:, 0], unit[:, 1])[:, None]
    psi = np.arctan2(unit[:, 1], unit[:, 0])[:, None]
    return cos_g, sin_g, psi


class ArcCover(NamedTuple):
    """The boundaries that points block on each cone, as :func:`arc_cover` gives them.

    Attributes
    ----------
    whole : (N, P) bool
        Point ``p`` blocks every boundary of cone ``c`` (``C <= -1``).
    cone, point : (K,) int
        The pairs with a partial arc (``-1 < C <= 1``), in row-major (cone, point) order.
    start, length : (K,) int
        Their circular spans of boundaries ``k`` with ``cos delta(k) >= kappa``: ``start,
        start + 1, ... (mod M)``, ``start`` in ``[0, M)``, ``length`` in ``[0, M]``.
    """

    whole: BoolArray
    cone: NDArray[np.intp]
    point: NDArray[np.intp]
    start: NDArray[np.intp]
    length: NDArray[np.intp]


def arc_cover(
    kappa: FloatArray,
    cos_g: FloatArray,
    sin_g: FloatArray,
    psi: FloatArray,
    half_angles: FloatArray,
    m: int,
) -> ArcCover:
    """Boundaries ``k`` of each cone with ``cos delta(k) >= kappa`` as circular spans, in
    compressed form, cones first: ``kappa`` (N, P), the polar angles (P,), ``half_angles``
    (N,).

    The arc ``acos(C)`` and its span are computed only for the pairs with ``-1 < C <= 1``;
    the others are the whole cone (``C <= -1``) or nothing (``C > 1``). Most pairs are one
    or the other (a point out of a cone's reach has ``kappa = inf``), and the layout puts
    the many points, not the few cones, along the inner axis of every operation.
    """
    num = kappa - cos_g[None, :] * np.cos(half_angles)[:, None]
    den = sin_g[None, :] * np.sin(half_angles)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        c = num / den
    on_axis = den < _ON_AXIS
    if on_axis.any():
        c[on_axis] = np.where(num[on_axis] <= 0.0, -np.inf, np.inf)
    cone, point = np.nonzero((c > -1.0) & (c <= 1.0))
    half = np.arccos(c[cone, point])
    at = psi[point]
    step = 2.0 * np.pi / m
    first = np.ceil((at - half) / step)
    count = np.clip(np.floor((at + half) / step) - first + 1.0, 0.0, m).astype(np.intp)
    return ArcCover(c <= -1.0, cone, point, np.mod(first.astype(np.intp), m), count)


def _cover_marks(cover: ArcCover, n: int, m: int) -> BoolArray:
    """Union of the spans of ``cover`` per cone : (N, M) bool, by a circular difference
    array: +1 at ``start``, -1 at ``start + length`` in ``2M`` slots, cumulative sum, fold."""
    size = 2 * m * n
    row = (2 * m) * cover.cone
    diff = np.bincount(row + cover.start, minlength=size) - np.bincount(
        row + cover.start + cover.length, minlength=size
    )
    spans = np.cumsum(diff.reshape(n, 2 * m), axis=1)
    marked = (spans[:, :m] + spans[:, m:]) > 0
    marked[cover.whole.any(axis=1)] = True
    return marked


def points_blocked(
    r: FloatArray,
    unit: FloatArray,
    half_angles: FloatArray,
    lengths: FloatArray,
    m: int,
    rho: float,
) -> BoolArray:
    """Boundaries within ``rho`` of any point : (N, M) bool, the exact arc test.

    Points are given by their range ``r`` (P,) and unit direction in cone coordinates
    ``(e1, e2, a)`` ``unit`` (P, 3); cones by ``half_angles`` and ``lengths`` (N,) with
    ``M`` boundaries each. Trusts its caller: ``r > rho`` for every point (a nearer point
    blocks everything).
    """
    # exact cull: a blocking point has gamma <= theta_max + asin(rho / r)
    reach = np.minimum(np.pi, half_angles.max() + np.arcsin(np.minimum(1.0, rho / r)))
    keep = unit[:, 2] >= np.cos(reach)
    if not keep.any():
        return np.zeros((len(lengths), m), dtype=bool)
    kappa = cap_cos(r[keep][None, :], lengths[:, None], rho)  # (N, P)
    cos_g, sin_g, psi = (a.ravel() for a in polar(unit[keep]))
    return _cover_marks(arc_cover(kappa, cos_g, sin_g, psi, half_angles, m), len(lengths), m)


def blocked_by_points(
    points: ArrayLike, cones: VisionCones, frame: ConeFrame, clearance: float
) -> BoolArray:
    """Boundaries whose segment comes within ``clearance`` of any point (the exact arc test).

    Parameters
    ----------
    points : (P, 3) float
        Points relative to the apex, in the frame's parent coordinates, m (any point cloud:
        a back-projected depth image, a LiDAR scan).
    cones : VisionCones
    frame : ConeFrame
    clearance : float
        ``rho`` > 0, m.

    Returns
    -------
    blocked : (N, M) bool
        ``True`` where ``min_p dist(p, segment 0 .. l_c d_ck) <= rho``.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"must be (P, 3), got shape {p.shape}", field="points")
    if not np.all(np.isfinite(p)):
        raise InputError("must be finite", field="points")
    rho = float(clearance)
    if not (np.isfinite(rho) and rho > 0.0):
        raise InputError(f"must be a finite number > 0 m, got {clearance}", field="clearance")
    r = np.linalg.norm(p, axis=1)
    if len(r) and r.min() <= rho:
        return np.ones(cones.shape, dtype=bool)
    r_keep = r <= cones.max_length + rho
    r = r[r_keep]
    unit = (p[r_keep] / r[:, None]) @ frame.matrix
    return points_blocked(r, unit, cones.half_angles, cones.lengths, cones.boundaries, rho)
