"""Depth-image preprocessing before the cone scan: named, configurable steps and their chains.

Every step maps a z-depth image to a z-depth image of the same shape and keeps the image
conventions (DESIGN.md):

* ``NaN`` (invalid) pixels hold no measurement. They never contribute to a neighbour's
  value. ``median`` and ``bilateral`` leave them ``NaN``; only the hole-filling steps
  (``close``, ``inpaint``) may give them a depth, and nothing else changes a valid pixel
  into a ``NaN``.
* ``+inf`` (no return within range) is a measurement: "nothing there". ``median`` ranks it
  as the farthest value (a lone no-return pixel among surface pixels takes their median, a
  surface pixel among no-return pixels becomes ``+inf``); ``bilateral`` leaves it ``+inf``
  and does not average it into surface pixels; the hole fillers read it as inverse depth 0.
* Finite depths stay finite and positive.

Steps (``type`` in a config list, the name on the command line):

``none``
    The identity.
``median`` (``ksize`` 3, 5 or 7 px; default 5)
    Median of the window's non-``NaN`` values: ``cv2.medianBlur`` where the window lies on
    the image and holds no ``NaN``, the same median gathered in numpy elsewhere (OpenCV's
    float median cannot skip ``NaN``; a test checks that both agree). Removes isolated
    outliers, flying pixels and speckle; moves edges by at most ``ksize // 2`` pixels.
``bilateral`` (``radius`` px, default 2; ``sigma_space`` px, default 1.5; ``sigma_depth``
m, default 0.05)
    Edge-preserving smoothing (Tomasi & Manduchi, "Bilateral filtering for gray and color
    images", ICCV 1998): each finite pixel becomes the weighted mean of the finite pixels
    of its window, ``w = exp(-|du|^2 / 2 sigma_space^2 - (z' - z)^2 / 2 sigma_depth^2)``.
    Written in numpy because OpenCV's float ``bilateralFilter`` quantises the image's value
    range into a fixed number of bins and cannot skip ``NaN``.
``close`` (``ksize`` px, default 5)
    Fills small holes by a grey-scale morphological closing (``cv2.morphologyEx``,
    elliptic kernel) of the *inverse* depth, in which holes and no-return pixels are 0: the
    dilation carries the nearest surface around a hole into it, the erosion takes back what
    leaks past the hole's rim. Only ``NaN`` pixels are replaced, and only where the closing
    found a surface. A hole on an edge between a near and a far surface is split between
    them along the edge's line (the closing keeps straight edges where they were).
``inpaint`` (``radius`` px, default 3; ``max_hole`` px, default 400, 0 = any size)
    Fills holes of up to ``max_hole`` pixels (8-connected components of ``NaN``) with
    ``cv2.inpaint`` (Navier-Stokes, ``INPAINT_NS``) of the inverse depth (exact on planes,
    where the inverse depth is affine in the pixel coordinates); larger holes stay ``NaN``.
    (Telea's method is not offered: in the OpenCV this package was measured with, 5.1,
    ``INPAINT_TELEA`` on 32-bit float images returned values off by about 1 in the image's
    units, which is larger than any inverse depth beyond 1 m.)

A chain applies its steps left to right: ``inpaint+median`` fills holes, then smooths.

Configuration: a list of steps, each a mapping with ``type`` and its parameters, or the
short form of a step, ``NAME`` or ``NAME:VALUE`` with the step's main parameter
(``median:3``, ``close:7``, ``inpaint:5``, ``bilateral:0.1``, i.e. ``ksize``, ``ksize``,
``radius``, ``sigma_depth``), joined by ``+``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.config import Fields, config_items
from .._shared.errors import InputError

__all__ = [
    "FILTER_TYPES",
    "Bilateral",
    "CloseHoles",
    "DepthFilter",
    "FilterChain",
    "Inpaint",
    "Median",
    "NoFilter",
    "check_depth_image",
    "filter_from_config",
    "parse_filter",
]

DepthImage = NDArray[np.float32]


# --------------------------------------------------------------------------- shared helpers
def check_depth_image(depth: ArrayLike, shape: tuple[int, int] | None = None) -> DepthImage:
    """A float z-depth image as a new float32 array, or :class:`InputError` (field ``depth``).

    ``0`` (an integer image's "invalid" kept by a careless conversion) becomes ``NaN``;
    negative values are an error.
    """
    z = np.asarray(depth)
    if z.ndim != 2 or (shape is not None and z.shape != tuple(shape)):
        want = f"{tuple(shape)}" if shape is not None else "(H, W)"
        raise InputError(f"must be a {want} image, got shape {z.shape}", field="depth")
    if z.dtype.kind != "f":
        raise InputError(
            f"must be a float z-depth image in metres, got dtype {z.dtype} (convert integer "
            "images with read_depth or raw / scale)",
            field="depth",
        )
    out = z.astype(np.float32, copy=True)
    if np.any(out <= 0):  # one pass over the image in the common case (neither)
        if np.any(out < 0):
            raise InputError(
                f"has negative depths (min {float(np.nanmin(out))}); z-depth must be >= 0",
                field="depth",
            )
        out[out == 0] = np.nan
    return out


def _inverse(depth: DepthImage) -> DepthImage:
    """Inverse depth with holes and no-return pixels at 0 (float32)."""
    with np.errstate(divide="ignore"):
        inv = np.where(np.isfinite(depth), 1.0 / depth, 0.0)
    return inv.astype(np.float32)


# --------------------------------------------------------------------------- the steps
class DepthFilter(ABC):
    """One preprocessing step (or a chain of them) on a z-depth image.

    :meth:`apply` checks the image once and returns a new one; subclasses implement
    :meth:`_apply` on a checked float32 copy, which they may modify.
    """

    type: ClassVar[str]

    def apply(self, depth: ArrayLike) -> DepthImage:
        """The filtered image : (H, W) float32, m (see the module docstring for NaN/inf).

        Raises
        ------
        InputError
            Not a 2-D float image, or negative depths.
        """
        return self._apply(check_depth_image(depth))

    @abstractmethod
    def _apply(self, depth: DepthImage) -> DepthImage: ...

    @property
    def steps(self) -> tuple[DepthFilter, ...]:
        """The single steps, in order (a step is its own one-step chain)."""
        return (self,)

    @property
    def label(self) -> str:
        """The short form (``median:5+inpaint:3``), for tables and file names."""
        return "+".join(step._label() for step in self.steps) or "none"

    def _label(self) -> str:
        return self.type


@dataclass(frozen=True)
class NoFilter(DepthFilter):
    """The identity."""

    type: ClassVar[str] = "none"

    def _apply(self, depth: DepthImage) -> DepthImage:
        return depth

    @property
    def steps(self) -> tuple[DepthFilter, ...]:
        return ()


@dataclass(frozen=True)
class Median(DepthFilter):
    """Median of each window's non-NaN values; NaN pixels stay NaN.

    Parameters
    ----------
    ksize : {3, 5, 7}
        Window edge, pixels.
    """

    ksize: int = 5
    type: ClassVar[str] = "median"

    def __post_init__(self) -> None:
        if self.ksize not in (3, 5, 7):
            raise InputError(f"must be 3, 5 or 7 pixels, got {self.ksize}", field="ksize")

    def _apply(self, depth: DepthImage) -> DepthImage:
        k, r = self.ksize, self.ksize // 2
        h, w = depth.shape
        nan = np.isnan(depth)
        # pixels whose whole window lies on the image and holds no NaN: OpenCV's median
        # (float32 supports ksize 3 and 5; +inf ranks last there too) ...
        plain = np.zeros(depth.shape, dtype=bool)
        if k in (3, 5) and h > 2 * r and w > 2 * r:
            touched = cv2.dilate(nan.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
            plain[r : h - r, r : w - r] = ~touched[r : h - r, r : w - r]
        out: DepthImage = np.asarray(cv2.medianBlur(depth, k) if plain.any() else depth.copy())
        # ... and the others (image border, NaN nearby): the median of each window's
        # non-NaN values, gathered per pixel
        rest = np.flatnonzero(~plain & ~nan)
        if rest.size:
            padded = np.pad(depth, r, mode="constant", constant_values=np.nan)
            dv, du = np.divmod(np.arange(k * k), k)
            v, u = np.divmod(rest, w)
            ranked = np.sort(padded[v[:, None] + dv, u[:, None] + du], axis=1)  # NaN last
            count = np.count_nonzero(~np.isnan(ranked), axis=1)
            middle = (count - 1) // 2  # the lower middle for an even count; count >= 1
            out.reshape(-1)[rest] = ranked[np.arange(rest.size), middle]
        out[nan] = np.nan
        return out

    def _label(self) -> str:
        return f"median:{self.ksize}"


@dataclass(frozen=True)
class Bilateral(DepthFilter):
    """Bilateral smoothing of finite depths over finite neighbours.

    Parameters
    ----------
    radius : int
        Window half-size, pixels (1 .. 5).
    sigma_space : float
        Spatial standard deviation, pixels.
    sigma_depth : float
        Depth-difference standard deviation, m.
    """

    radius: int = 2
    sigma_space: float = 1.5
    sigma_depth: float = 0.05
    type: ClassVar[str] = "bilateral"

    def __post_init__(self) -> None:
        if int(self.radius) != self.radius or not 1 <= self.radius <= 5:
            raise InputError(
                f"must be an integer in 1 .. 5 pixels, got {self.radius}", field="radius"
            )
        for name in ("sigma_space", "sigma_depth"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"must be a finite number > 0, got {value}", field=name)

    def _apply(self, depth: DepthImage) -> DepthImage:
        r = int(self.radius)
        h, w = depth.shape
        finite = np.isfinite(depth)
        z = np.where(finite, depth, 0.0).astype(np.float32)
        padded, padded_ok = np.pad(z, r), np.pad(finite, r)
        depth_coef = np.float32(-0.5 / self.sigma_depth**2)
        num = np.zeros_like(z)
        den = np.zeros_like(z)
        # one pass per window offset, each over the whole image
        for dv in range(-r, r + 1):
            for du in range(-r, r + 1):
                spatial = np.float32(np.exp(-(dv * dv + du * du) / (2.0 * self.sigma_space**2)))
                near = padded[r + dv : r + dv + h, r + du : r + du + w]
                diff = near - z
                weight = np.exp(depth_coef * diff * diff) * spatial
                weight *= padded_ok[r + dv : r + dv + h, r + du : r + du + w]
                num += weight * near
                den += weight
        # a finite pixel is its own neighbour with weight 1, so den > 0 there
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(finite, num / den, depth).astype(np.float32)

    def _label(self) -> str:
        return f"bilateral:{self.sigma_depth:g}"


def _fill_holes(depth: DepthImage, inverse_filled: NDArray[Any], where: NDArray[np.bool_]) -> None:
    """Give the pixels ``where`` the depth ``1 / inverse_filled`` where that is a surface."""
    take = where & (inverse_filled > 0)
    depth[take] = 1.0 / inverse_filled[take]


@dataclass(frozen=True)
class CloseHoles(DepthFilter):
    """Fill NaN holes with a morphological closing of the inverse depth.

    Parameters
    ----------
    ksize : int
        Elliptic kernel size, pixels (odd, 3 .. 15).
    """

    ksize: int = 5
    type: ClassVar[str] = "close"

    def __post_init__(self) -> None:
        if int(self.ksize) != self.ksize or self.ksize % 2 == 0 or not 3 <= self.ksize <= 15:
            raise InputError(f"must be an odd integer in 3 .. 15, got {self.ksize}", field="ksize")

    def _apply(self, depth: DepthImage) -> DepthImage:
        holes = np.isnan(depth)
        if not holes.any():
            return depth
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (self.ksize, self.ksize))
        closed = cv2.morphologyEx(_inverse(depth), cv2.MORPH_CLOSE, kernel)
        _fill_holes(depth, closed, holes)
        return depth

    def _label(self) -> str:
        return f"close:{self.ksize}"


@dataclass(frozen=True)
class Inpaint(DepthFilter):
    """Fill NaN holes of up to ``max_hole`` pixels by inpainting the inverse depth.

    Parameters
    ----------
    radius : float
        ``cv2.inpaint``'s neighbourhood radius, pixels (> 0).
    max_hole : int
        Largest hole filled, pixels (8-connected); 0 fills holes of any size.
    """

    radius: float = 3.0
    max_hole: int = 400
    type: ClassVar[str] = "inpaint"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.radius) and 0 < self.radius <= 50):
            raise InputError(f"must be in (0, 50] pixels, got {self.radius}", field="radius")
        if int(self.max_hole) != self.max_hole or self.max_hole < 0:
            raise InputError(
                f"must be an integer >= 0 pixels, got {self.max_hole}", field="max_hole"
            )

    def _apply(self, depth: DepthImage) -> DepthImage:
        holes = np.isnan(depth)
        if not holes.any():
            return depth
        if self.max_hole > 0:
            _, labels, stats, _ = cv2.connectedComponentsWithStats(
                holes.astype(np.uint8), connectivity=8
            )
            small = stats[:, cv2.CC_STAT_AREA] <= self.max_hole
            small[0] = False  # label 0 is the valid background
            holes = small[np.asarray(labels, dtype=np.intp)]
            if not holes.any():
                return depth
        filled = cv2.inpaint(
            _inverse(depth), holes.astype(np.uint8), float(self.radius), cv2.INPAINT_NS
        )
        _fill_holes(depth, filled, holes)
        return depth

    def _label(self) -> str:
        return f"inpaint:{self.radius:g}"


@dataclass(frozen=True)
class FilterChain(DepthFilter):
    """Steps applied left to right (itself a :class:`DepthFilter`)."""

    members: tuple[DepthFilter, ...] = field(default_factory=tuple)
    type: ClassVar[str] = "chain"

    def _apply(self, depth: DepthImage) -> DepthImage:
        for step in self.members:
            depth = step._apply(depth)
        return depth

    @property
    def steps(self) -> tuple[DepthFilter, ...]:
        return tuple(s for member in self.members for s in member.steps)


# --------------------------------------------------------------------------- configuration
#: type -> (class, {config key: (field, convert)}, main parameter of the short form)
_FILTERS: dict[str, tuple[type[DepthFilter], dict[str, Callable[[Fields, str], Any]], str]] = {
    "none": (NoFilter, {}, ""),
    "median": (Median, {"ksize": lambda f, k: f.number(k, 5, integer=True)}, "ksize"),
    "bilateral": (
        Bilateral,
        {
            "radius": lambda f, k: f.number(k, 2, integer=True),
            "sigma_space": lambda f, k: f.number(k, 1.5),
            "sigma_depth": lambda f, k: f.number(k, 0.05),
        },
        "sigma_depth",
    ),
    "close": (CloseHoles, {"ksize": lambda f, k: f.number(k, 5, integer=True)}, "ksize"),
    "inpaint": (
        Inpaint,
        {
            "radius": lambda f, k: f.number(k, 3.0),
            "max_hole": lambda f, k: f.number(k, 400, integer=True),
        },
        "radius",
    ),
}
FILTER_TYPES: tuple[str, ...] = tuple(_FILTERS)


def _make(f: Fields, kind: str) -> DepthFilter:
    cls, params, _ = _FILTERS[kind]
    kwargs = {key: convert(f, key) for key, convert in params.items()}
    f.finish()
    return f.convert("type", lambda: cls(**kwargs))


def _step_from_text(term: str, file: Any, where: str) -> DepthFilter:
    name, _, value = term.partition(":")
    if name not in _FILTERS:
        raise InputError(
            f"unknown preprocessing step {name!r}; use one of {', '.join(FILTER_TYPES)}",
            file=file,
            field=where,
        )
    data: dict[str, Any] = {}
    if value:
        main = _FILTERS[name][2]
        if not main:
            raise InputError(f"{name!r} takes no value, got {term!r}", file=file, field=where)
        try:
            data[main] = float(value)
        except ValueError:
            raise InputError(
                f"{term!r}: {main} must be a number, got {value!r}", file=file, field=where
            ) from None
    try:
        return _make(Fields(data, file, where), name)
    except InputError as exc:  # name the term: the short form has no keys
        main = _FILTERS[name][2]
        raise InputError(f"{term!r}: {main} {exc.reason}", file=file, field=where) from exc


def parse_filter(text: str, *, file: Any = None, field: str = "--filter") -> DepthFilter:
    """A filter from its short form: ``none``, ``median``, ``median:3``, ``inpaint+median``.

    Raises
    ------
    InputError
        Naming ``field``: an unknown step or a bad value.
    """
    terms = [t.strip() for t in str(text).split("+") if t.strip()]
    if not terms:
        raise InputError("is empty; use none or a step name", file=file, field=field)
    steps = [_step_from_text(t, file, field) for t in terms]
    return steps[0] if len(steps) == 1 else FilterChain(tuple(steps))


def filter_from_config(value: Any, *, file: Any = None, field: str = "filter") -> DepthFilter:
    """A filter from a configuration value: ``None`` (none), a short-form string, or a list
    of steps (mappings with ``type`` and parameters, or short-form strings).

    Raises
    ------
    InputError
        Naming the file and the field (``filter[1].ksize``).
    """
    steps = config_items(
        value,
        file=file,
        field=field,
        text=lambda text, where: parse_filter(text, file=file, field=where),
        mapping=lambda f: _make(f, f.string("type", choices=FILTER_TYPES)),
        what="preprocessing steps",
    )
    if not steps:
        return NoFilter()
    return FilterChain(tuple(steps)) if len(steps) != 1 else steps[0]
