"""Square pixel tiles of a camera and the cone of directions bounding each, for culling.

A depth scan at ``rho > 0`` (:mod:`vcnav_perception.perception.depth`) must consider every
pixel that might block a boundary; with many pixels in reach it first finds most blocking on
a coarse grid, then visits only the tiles that :func:`open_tiles` cannot rule out, which
leaves the answer unchanged.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..camera.pinhole import PinholeCamera
from ..vision.cones import ConeFrame
from .arcs import arc_cover, cap_cos, polar

__all__ = [
    "COARSE_TILES",
    "TILE_SIZE",
    "PixelTiles",
    "TileLevels",
    "open_tiles",
    "pixel_tiles",
    "tile_levels",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Edge of the square pixel tiles of :func:`pixel_tiles`, pixels.
TILE_SIZE = 8
#: Tiles of :data:`TILE_SIZE` along each edge of a coarse tile of :func:`tile_levels`.
COARSE_TILES = 4


@dataclass(frozen=True, eq=False)
class PixelTiles:
    """Square tiles of ``size`` x ``size`` pixels covering an image (edge tiles may be
    smaller) and the cone of directions that bounds each tile's pixel rays, for culling.

    Attributes
    ----------
    size : int
        Tile edge, pixels.
    row_starts, col_starts : (TH,), (TW,) int
        First row / column of each tile row / column.
    centers : (TH * TW, 3) float
        Unit direction at the middle of each tile (camera frame), row-major tile order.
    radii : (TH * TW,) float
        Largest angle between a pixel ray of the tile and its centre, rad.
    pixels : (TH * TW, size * size) int
        Flat pixel indices (``v * W + u``) of each tile, ``-1`` padding in edge tiles.
    """

    size: int
    row_starts: NDArray[np.intp]
    col_starts: NDArray[np.intp]
    centers: FloatArray
    radii: FloatArray
    pixels: NDArray[np.intp]


_CACHE: weakref.WeakKeyDictionary[PinholeCamera, PixelTiles] = weakref.WeakKeyDictionary()


def pixel_tiles(camera: PinholeCamera) -> PixelTiles:
    """:class:`PixelTiles` of :data:`TILE_SIZE` pixels for ``camera`` (built once per camera)."""
    tiles = _CACHE.get(camera)
    if tiles is None:
        tiles = _CACHE[camera] = _build(camera, TILE_SIZE)
    return tiles


@dataclass(frozen=True, eq=False)
class TileLevels:
    """Two levels of tiles of one camera, for culling a whole image without looking at
    most of its pixels: the :func:`pixel_tiles` (``fine``) and coarse tiles of
    ``COARSE_TILES x COARSE_TILES`` fine ones (``coarse``, aligned with them; built when
    first asked for: a scan needs them only with many tiles in reach), with what a lower
    bound on a tile's ranges needs.

    Attributes
    ----------
    fine, coarse : PixelTiles
        The tiles of :data:`TILE_SIZE` and of ``COARSE_TILES * TILE_SIZE`` pixels.
    children : (coarse tiles, COARSE_TILES ** 2) int
        The fine tiles (row-major indices) of each coarse tile, ``-1`` padding at the edges.
    norm_min : (fine tiles,) float
        The smallest pixel ray norm ``|r_c|`` (>= 1) of each fine tile: a pixel of the tile
        with z-depth ``>= z`` has a range ``>= z * norm_min``.
    norms : (H, W) float
        The camera's :attr:`~vcnav_perception.camera.pinhole.PinholeCamera.pixel_ray_norms`.
    directions : (H * W, 3) float
        The camera's :attr:`~vcnav_perception.camera.pinhole.PinholeCamera.pixel_directions`, one
        row per flat pixel index.
    camera : PinholeCamera
        The camera they are of.
    """

    fine: PixelTiles
    norm_min: FloatArray
    norms: FloatArray
    directions: FloatArray
    camera: PinholeCamera

    @cached_property
    def coarse(self) -> PixelTiles:
        """The tiles of ``COARSE_TILES * TILE_SIZE`` pixels."""
        return _build(self.camera, TILE_SIZE * COARSE_TILES)

    @cached_property
    def children(self) -> NDArray[np.intp]:
        """(coarse tiles, COARSE_TILES ** 2) int: the fine tiles of each coarse tile."""
        fine, coarse = self.fine, self.coarse
        th, tw = len(fine.row_starts), len(fine.col_starts)
        ch, cw = len(coarse.row_starts), len(coarse.col_starts)
        k = COARSE_TILES
        dv, du = np.divmod(np.arange(k * k), k)
        rows = np.arange(ch)[:, None, None] * k + dv[None, None, :]
        cols = np.arange(cw)[None, :, None] * k + du[None, None, :]
        children = np.where((rows < th) & (cols < tw), rows * tw + cols, -1).reshape(ch * cw, -1)
        children.setflags(write=False)
        return children


#: Levels by the camera's size and intrinsics (a sequence run makes its camera objects
#: anew: equal cameras give equal arrays, so the levels serve every run in a process).
_LEVELS: dict[tuple[float, ...], TileLevels] = {}
_LEVELS_KEPT = 4


def tile_levels(camera: PinholeCamera) -> TileLevels:
    """:class:`TileLevels` of ``camera`` (built once per size and intrinsics)."""
    key = (camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy)
    levels = _LEVELS.get(key)
    if levels is None:
        fine = pixel_tiles(camera)
        norms = camera.pixel_ray_norms
        norm_min = np.minimum.reduceat(
            np.minimum.reduceat(norms, fine.row_starts, axis=0), fine.col_starts, axis=1
        ).ravel()
        norm_min.setflags(write=False)
        if len(_LEVELS) >= _LEVELS_KEPT:
            _LEVELS.clear()
        levels = _LEVELS[key] = TileLevels(
            fine, norm_min, norms, camera.pixel_directions.reshape(-1, 3), camera
        )
    return levels


def _build(camera: PinholeCamera, size: int) -> PixelTiles:
    h, w = camera.shape
    rows, cols = np.arange(0, h, size), np.arange(0, w, size)
    unit = camera.pixel_directions
    sums = np.add.reduceat(np.add.reduceat(unit, rows, axis=0), cols, axis=1)
    centers = sums / np.linalg.norm(sums, axis=-1, keepdims=True)  # (TH, TW, 3)
    tile_v, tile_u = np.arange(h) // size, np.arange(w) // size
    cos_each = np.einsum("hwi,hwi->hw", unit, centers[tile_v][:, tile_u])
    cos_min = np.minimum.reduceat(np.minimum.reduceat(cos_each, rows, axis=0), cols, axis=1)
    # +1e-9 rad: the radius must hold the extreme pixel despite rounding
    radii = np.arccos(np.clip(cos_min, -1.0, 1.0)) + 1e-9
    dv, du = np.divmod(np.arange(size * size), size)
    v = rows[:, None, None] + dv[None, None, :]  # (TH, 1, S*S)
    u = cols[None, :, None] + du[None, None, :]  # (1, TW, S*S)
    pixels = np.where((v < h) & (u < w), v * w + u, -1).reshape(len(rows) * len(cols), -1)
    for array in (centers, radii, pixels):
        array.setflags(write=False)
    return PixelTiles(
        size=size,
        row_starts=rows,
        col_starts=cols,
        centers=centers.reshape(-1, 3),
        radii=radii.ravel(),
        pixels=pixels,
    )


def open_tiles(
    r_min: FloatArray,
    tiles: PixelTiles,
    frame: ConeFrame,
    half_angles: FloatArray,
    lengths: FloatArray,
    still_open: BoolArray,
    rho: float,
    *,
    among: NDArray[np.intp] | None = None,
) -> NDArray[np.intp]:
    """Tiles that may hold a point blocking a still-open boundary (conservative).

    A point of tile ``j`` has range ``r >= r_min_j`` and lies within ``beta_j`` of the tile
    centre; it blocks at most the boundaries within ``delta*(r) <= delta*(r_min_j)`` of its
    direction (``kappa`` grows with ``r``), hence within ``delta*(r_min_j) + beta_j`` of the
    centre: the tile's arc, by the same span computation with ``kappa = cos(that angle)``.

    ``r_min`` (tiles,) float, ``inf`` for a tile without points; ``among`` (K,) int,
    ascending: only these tiles are looked at (the others as if their ``r_min`` were
    ``inf``). Returns the chosen tiles' indices, ascending.
    """
    m = still_open.shape[1]
    finite = np.isfinite(r_min) if among is None else np.isfinite(r_min[among])
    cand = np.flatnonzero(finite) if among is None else among[finite]
    live = still_open.any(axis=1)  # a cone without an open boundary chooses no tile
    if not live.all():
        half_angles, lengths, still_open = half_angles[live], lengths[live], still_open[live]
    kappa = cap_cos(r_min[cand][None, :], lengths[:, None], rho)  # (N, tiles)
    with np.errstate(invalid="ignore"):
        angle = np.arccos(np.clip(kappa, -1.0, 1.0)) + tiles.radii[cand][None, :]
    widened = np.where(kappa > 1.0, np.inf, np.cos(np.minimum(angle, np.pi)))
    cos_g, sin_g, psi = (a.ravel() for a in polar(tiles.centers[cand] @ frame.matrix))
    cover = arc_cover(widened, cos_g, sin_g, psi, half_angles, m)
    # open boundaries in [start, start + count): prefix sums over the doubled circle
    prefix = np.zeros((len(lengths), 2 * m + 1), dtype=np.intp)
    prefix[:, 1:] = np.cumsum(np.tile(still_open, 2), axis=1)
    opened = prefix[cover.cone, cover.start + cover.length] - prefix[cover.cone, cover.start]
    chosen = np.any(cover.whole & (prefix[:, m] > 0)[:, None], axis=0)
    chosen[cover.point[opened > 0]] = True
    return cand[chosen]
