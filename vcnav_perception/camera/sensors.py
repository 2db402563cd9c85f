"""Depth-sensor models: what a real camera does to a clean rendered z-depth image.

A :class:`SensorModel` maps a clean z-depth image (float32 metres, ``+inf`` no return, ``NaN``
invalid) and the :class:`~vcnav_perception.camera.pinhole.PinholeCamera` it was rendered with to a
degraded image and the camera of that image (only :class:`Resolution` changes the camera).
Models are frozen dataclasses; a :class:`SensorChain` of models is itself a model and applies
them left to right. Random models draw from the ``numpy.random.Generator`` passed to
:meth:`SensorModel.apply` (a chain passes one generator through its members in order, so a
seed fixes the whole chain's output). Every model keeps ``NaN`` pixels ``NaN``: no model
makes a measurement out of nothing.

Models (``type`` in a config list; units beside each parameter)
----------------------------------------------------------------
``axial_noise`` (:class:`AxialNoise`: ``a`` m, ``b`` 1/m, ``scale``; or ``preset``)
    Gaussian noise along the optical axis on every finite depth, standard deviation
    ``sigma(z) = scale (a + b z^2)`` (the form of structured-light and stereo cameras, whose
    depth comes from a disparity ``d = f B / z`` measured with a roughly constant error
    ``sigma_d``: ``sigma_z = z^2 sigma_d / (f B)``). Depths pushed to ``<= 0`` become
    invalid. Presets (:data:`AXIAL_NOISE_PRESETS`):

    ``kinect_v1``: ``a = 3.3e-4 m``, ``b = 1.50e-3 1/m``. From Nguyen, Izadi & Lovell,
    "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and Tracking", 3DIMPVT 2012,
    pp. 524-530 (doi:10.1109/3DIMPVT.2012.84), whose empirical axial model for surfaces at
    10-60 degrees to the sensor is ``sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2`` m (z in m).
    That curve has a linear term; ``a`` and ``b`` are its least-squares fit in *relative*
    error over the Kinect v1's default operating range 0.8-4.0 m (321 evenly spaced depths;
    :func:`fit_axial_noise` recomputes it and a test checks the preset against it). The fit is
    within 14 % of the curve over that range. Cross-check: Khoshelham & Oude Elberink,
    "Accuracy and Resolution of Kinect Depth Data for Indoor Mapping Applications", Sensors
    12(2):1437-1454, 2012 (doi:10.3390/s120201437) derive ``sigma_z = (m / f b) z^2
    sigma_d`` with their calibrated ``m / f b = 2.85e-5 1/cm`` and ``sigma_d = 1/2`` disparity
    unit, i.e. ``a = 0``, ``b = 1.43e-3 1/m`` (3.6 cm at 5 m, their reported "about 4 cm at
    the maximum range"), 5 % below the preset's ``b``.

    ``d435``: ``a = 0``, ``b = 3.77e-3 1/m``. From Intel's white paper by Grunnet-Jepsen,
    Sweetser and Woodfill, "Best-Known-Methods for Tuning Intel RealSense D400 Depth Cameras
    for Best Performance" (Intel, 2018), whose depth RMS error is ``z^2 s / (f B)`` with the
    subpixel RMS ``s = 0.08`` px they give for a well-textured target, the D435's baseline
    ``B = 50 mm`` and its focal length in pixels ``f = (X_res / 2) / tan(HFOV / 2) = 424 px``
    at ``X_res = 848`` and the HFOV of 90 degrees that Intel's papers use for the D435:
    ``b = 0.08 / (424 x 0.050) = 3.77e-3 1/m`` (3.8 mm at 1 m, 34 mm at 3 m).
    (The default scenario camera, fx = 337 px at 640 px, has an 87 degree HFOV, the D435's.)

``quantise`` (:class:`Quantisation`: ``step`` m, default 0.001)
    ``z' = step round(z / step)``: integer millimetres by default, the depth unit of a 16-bit
    millimetre image (the D435's default depth unit). ``z'`` = 0 is invalid.
``disparity_step`` (:class:`DisparityQuantisation`: ``focal`` px, ``baseline`` m, ``step`` px)
    The disparity ``d = focal baseline / z`` is measured in steps of ``step`` px, so the
    inverse depth takes values ``k q``, ``q = step / (focal baseline)``:
    ``1 / z' = q round(1 / (q z))``; disparity 0 is no return. The depth step grows as
    ``q z^2``. Kinect v1 preset: ``focal = 580`` px, ``baseline = 0.075`` m, ``step = 1/8``
    px (the Kinect's 1/8-pixel disparity), ``q = 2.87e-3 1/m``: 7.2 cm steps at 5 m, as
    Khoshelham & Oude Elberink measured (``m / f b = 2.85e-5 1/cm`` per disparity unit,
    "about 7 cm at 5 m").
``dropout`` (:class:`Dropout`: ``rate``)
    Each pixel with a finite depth becomes invalid with probability ``rate`` (independent
    per pixel: matching failures, speckle).
``range`` (:class:`RangeLimits`: ``min`` m, ``max`` m, ``beyond`` {no_return, invalid})
    Depths below ``min`` are invalid; depths beyond ``max`` are no return (``+inf``,
    REP 117's "no return within range") or, with ``beyond: invalid``, invalid like a raw
    16-bit sensor image, which writes 0 for both (then no-return pixels become invalid too).
``grazing`` (:class:`GrazingIncidence`: ``max_angle_deg``)
    Pixels whose surface is seen at an incidence angle (between the pixel ray and the
    surface normal) above ``max_angle_deg`` are invalid. Normals are estimated from the
    depth image itself: the back-projected points' differences to the left/right and
    up/down neighbours, each axis taking the one-sided difference with the smaller depth
    change (so a pixel on a depth edge is judged by its own surface); pixels without a
    usable neighbour on an axis keep their depth.
``shadow`` (:class:`Shadow`: ``baseline`` m)
    Occlusion shadows of a second viewpoint (a structured-light projector or the second
    stereo camera) at ``baseline`` along the camera's ``+x`` axis (negative: ``-x``): a
    pixel at column ``u`` with disparity ``d = fx baseline / z`` is seen at ``u - d`` from
    there, and is hidden (invalid) when a pixel to its right lands to its left there,
    ``min_{u' > u} (u' - d(u')) < u - d(u)`` (for ``baseline > 0``; mirrored for < 0): a
    nearer surface stands between it and the second viewpoint.
    The shadow beside a foreground edge is ``fx baseline (1/z_near - 1/z_far)`` pixels wide.
``flying_pixels`` (:class:`FlyingPixels`: ``min_jump`` m, ``rate``)
    Pixels on a depth discontinuity (the finite depths of their 3x3 neighbourhood span more
    than ``min_jump``) are, with probability ``rate``, replaced by a mix of the two sides,
    ``z' = z_min + w (z_max - z_min)``, ``w ~ U(0, 1)``: the mixed returns of pixels whose
    footprint straddles an edge. Edges against no return (``+inf``) are left alone.
``resolution`` (:class:`Resolution`: ``width``, ``height`` px)
    A lower-resolution sensor with the same field of view: the image is subsampled by an
    integer factor ``k`` (``W / width = H / height``) and the camera becomes
    ``fx / k, fy / k, (cx - k // 2) / k, (cy - k // 2) / k``, whose pixel ``u'`` looks
    exactly through the source pixel ``k u' + k // 2``: the result is exactly what that
    camera renders (a test checks this), with the field of view of the source to within
    half a source pixel.

Sensor presets (:data:`SENSOR_PRESETS`, the command line's names)
    ``kinect_v1``: range 0.8-4.0 m (the Kinect for Windows default range; beyond: no
    return), shadow of the projector 0.075 m along ``+x`` (the side only mirrors the
    shadows), ``axial_noise: kinect_v1``, disparity steps of 1/8 px (580 px, 0.075 m).
    ``d435``: range 0.2-10 m (round figures of Intel's stated operating range, not a
    measurement), shadow of the second imager at 0.050 m, ``axial_noise: d435``, integer
    millimetres.
    Dropout, grazing incidence, flying pixels and resolution are left out of the presets
    (no published rate fits every scene); add them: ``kinect_v1+dropout:0.02``.

Short form (the command line): terms joined by ``+``, each a preset (``kinect_v1``,
``d435``, ``none``) with an optional noise scale (``kinect_v1:2`` doubles its axial noise),
or ``TYPE:VALUE`` with a model's main parameter: ``dropout:0.05``, ``resolution:320x240``,
``min_range:0.3``, ``max_range:5``, ``quantise:0.001``, ``grazing:75``, ``shadow:0.075``,
``flying_pixels:0.1`` (min jump), ``gaussian:0.01`` (constant sigma, m).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.config import Fields, config_items
from .._shared.errors import InputError, one_of
from .filters import check_depth_image
from .pinhole import PinholeCamera, check_image_size

__all__ = [
    "AXIAL_NOISE_PRESETS",
    "SENSOR_PRESETS",
    "SENSOR_TYPES",
    "AxialNoise",
    "DisparityQuantisation",
    "Dropout",
    "FlyingPixels",
    "GrazingIncidence",
    "Ideal",
    "Quantisation",
    "RangeLimits",
    "Resolution",
    "SensorChain",
    "SensorModel",
    "Shadow",
    "fit_axial_noise",
    "parse_sensor",
    "sensor_from_config",
]

DepthImage = NDArray[np.float32]
FloatArray = NDArray[np.float64]


def _check_positive(value: float, name: str, *, allow_zero: bool = False) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">=" if allow_zero else ">"
        raise InputError(f"must be a finite number {bound} 0, got {value}", field=name)
    return v


def _rng(rng: np.random.Generator | int | None, needed: bool) -> np.random.Generator:
    if rng is None:
        if needed:
            raise InputError(
                "a random sensor model needs an explicit seed or Generator", field="rng"
            )
        return np.random.default_rng(0)  # never drawn from
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


# --------------------------------------------------------------------------- base classes
class SensorModel(ABC):
    """A degradation of a clean z-depth image (see the module docstring).

    :meth:`apply` checks its input once; subclasses implement :meth:`_apply` on a checked
    float32 copy (which they may modify in place).
    """

    type: ClassVar[str]
    #: Whether :meth:`_apply` draws random numbers (then :meth:`apply` needs ``rng``).
    random: ClassVar[bool] = False

    def apply(
        self,
        depth: ArrayLike,
        camera: PinholeCamera,
        rng: np.random.Generator | int | None = None,
    ) -> tuple[DepthImage, PinholeCamera]:
        """Degrade a clean z-depth image.

        Parameters
        ----------
        depth : (H, W) float
            Clean z-depth, m: ``+inf`` no return, ``NaN`` invalid (``0`` is read as invalid).
        camera : PinholeCamera
            The camera the image was taken with (``camera.shape == depth.shape``).
        rng : numpy.random.Generator or int
            Required when the model is random (:attr:`is_random`).

        Returns
        -------
        depth : (H', W') float32
            The sensor's image, m.
        camera : PinholeCamera
            Its camera (a new one only when the resolution changes).

        Raises
        ------
        InputError
            A bad image (shape, dtype, negative depths) or a missing ``rng``.
        """
        if not isinstance(camera, PinholeCamera):
            raise InputError(
                f"must be a PinholeCamera, got {type(camera).__name__}", field="camera"
            )
        z = check_depth_image(depth, camera.shape)
        return self._apply(z, camera, _rng(rng, self.is_random))

    @abstractmethod
    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]: ...

    @property
    def is_random(self) -> bool:
        """True when the output depends on the random generator."""
        return any(type(m).random for m in self.models)

    @property
    def models(self) -> tuple[SensorModel, ...]:
        """The single models, in order (a model is its own one-model chain)."""
        return (self,)

    @property
    def min_range(self) -> float:
        """The nearest z-depth the sensor measures, m: the largest ``min`` of its
        :class:`RangeLimits` (0 without one). Surfaces nearer are invalid pixels; the scan
        reads them as surfaces at this depth under ``unknown='near'``."""
        return max((m.min for m in self.models if isinstance(m, RangeLimits)), default=0.0)

    def camera_for(self, camera: PinholeCamera) -> PinholeCamera:
        """The camera of the output image for an input from ``camera``."""
        for model in self.models:
            camera = model._camera_for(camera)
        return camera

    def _camera_for(self, camera: PinholeCamera) -> PinholeCamera:
        return camera

    def with_noise_scale(self, scale: float) -> SensorModel:
        """A copy with every :class:`AxialNoise` standard deviation multiplied by ``scale``."""
        scaled = tuple(
            replace(m, scale=m.scale * scale) if isinstance(m, AxialNoise) else m
            for m in self.models
        )
        if not scaled:
            return Ideal()
        return scaled[0] if len(scaled) == 1 else SensorChain(scaled)

    @property
    def config(self) -> list[dict[str, Any]]:
        """The model as a config list (``[{type: ..., ...}, ...]``), for reports."""
        return [m._config() for m in self.models]

    def _config(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": self.type}
        for item in fields(self):  # type: ignore[arg-type]
            value = getattr(self, item.name)
            out[item.name] = value.item() if isinstance(value, np.generic) else value
        return out


@dataclass(frozen=True)
class Ideal(SensorModel):
    """No degradation (the identity; the preset ``none``)."""

    type: ClassVar[str] = "none"

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        return depth, camera

    @property
    def models(self) -> tuple[SensorModel, ...]:
        return ()


@dataclass(frozen=True)
class SensorChain(SensorModel):
    """Models applied left to right; itself a :class:`SensorModel`."""

    members: tuple[SensorModel, ...] = field(default_factory=tuple)
    type: ClassVar[str] = "chain"

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        for model in self.members:
            depth, camera = model._apply(depth, camera, rng)
        return depth, camera

    @property
    def models(self) -> tuple[SensorModel, ...]:
        return tuple(m for member in self.members for m in member.models)


# --------------------------------------------------------------------------- noise
#: Published axial-noise models as ``(a [m], b [1/m])`` of ``sigma(z) = a + b z^2`` (see the
#: module docstring for the sources and the derivation).
AXIAL_NOISE_PRESETS: dict[str, tuple[float, float]] = {
    "kinect_v1": (3.3e-4, 1.50e-3),
    "d435": (0.0, 3.77e-3),
}


def fit_axial_noise(
    sigma: Callable[[FloatArray], FloatArray], z_min: float, z_max: float, count: int = 321
) -> tuple[float, float]:
    """Least-squares ``(a, b)`` of ``a + b z^2`` to a curve ``sigma(z)``, in relative error,
    over ``count`` evenly spaced depths in ``[z_min, z_max]`` m (how the ``kinect_v1``
    preset was derived from Nguyen et al.'s curve)."""
    z = np.linspace(z_min, z_max, count)
    target = np.asarray(sigma(z), dtype=np.float64)
    design = np.column_stack([np.ones_like(z), z * z]) / target[:, None]
    (a, b), *_ = np.linalg.lstsq(design, np.ones_like(z), rcond=None)
    return float(a), float(b)


@dataclass(frozen=True)
class AxialNoise(SensorModel):
    """Gaussian axial noise ``sigma(z) = scale (a + b z^2)`` on finite depths.

    Parameters
    ----------
    a : float
        Constant term, m (>= 0).
    b : float
        Quadratic term, 1/m (>= 0).
    scale : float
        Multiplier of ``sigma`` (>= 0; the sweeps' noise level).
    """

    a: float
    b: float
    scale: float = 1.0
    type: ClassVar[str] = "axial_noise"
    random: ClassVar[bool] = True

    def __post_init__(self) -> None:
        for name in ("a", "b", "scale"):
            value = _check_positive(getattr(self, name), name, allow_zero=True)
            object.__setattr__(self, name, value)

    @classmethod
    def preset(cls, name: str, scale: float = 1.0) -> AxialNoise:
        """The published model ``name`` (:data:`AXIAL_NOISE_PRESETS`)."""
        if name not in AXIAL_NOISE_PRESETS:
            raise InputError(
                f"unknown noise preset {name!r}; use one of {', '.join(AXIAL_NOISE_PRESETS)}",
                field="preset",
            )
        a, b = AXIAL_NOISE_PRESETS[name]
        return cls(a, b, scale)

    def sigma(self, z: ArrayLike) -> FloatArray:
        """Standard deviation at z-depths ``z`` (m) : same shape, m."""
        z = np.asarray(z, dtype=np.float64)
        return self.scale * (self.a + self.b * z * z)

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        hit = np.isfinite(depth)
        if self.scale > 0 and hit.any():
            z = depth[hit].astype(np.float64)
            # z + N(0, 1) sigma(z), sigma = scale (a + b z z), in place (the same roundings:
            # each product and sum is commutative)
            sigma = self.b * z
            sigma *= z
            sigma += self.a
            sigma *= self.scale
            noisy = rng.standard_normal(z.size)
            noisy *= sigma
            noisy += z
            noisy[noisy <= 0] = np.nan  # never NaN before: z and sigma are finite
            depth[hit] = noisy
        return depth, camera


# --------------------------------------------------------------------------- quantisation
@dataclass(frozen=True)
class Quantisation(SensorModel):
    """Depth rounded to multiples of ``step`` m (default integer millimetres)."""

    step: float = 0.001
    type: ClassVar[str] = "quantise"

    def __post_init__(self) -> None:
        object.__setattr__(self, "step", _check_positive(self.step, "step"))

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        hit = np.isfinite(depth)
        q = depth[hit].astype(np.float64)
        q /= self.step  # step round(z / step), in place
        np.round(q, out=q)
        q *= self.step
        q[q <= 0] = np.nan  # z finite: q is never NaN before
        depth[hit] = q
        return depth, camera


@dataclass(frozen=True)
class DisparityQuantisation(SensorModel):
    """Disparity ``focal baseline / z`` measured in steps of ``step`` px.

    Parameters
    ----------
    focal : float
        The sensor's own focal length, px.
    baseline : float
        Stereo or projector baseline, m.
    step : float
        Disparity step, px.
    """

    focal: float
    baseline: float
    step: float
    type: ClassVar[str] = "disparity_step"

    def __post_init__(self) -> None:
        for name in ("focal", "baseline", "step"):
            object.__setattr__(self, name, _check_positive(getattr(self, name), name))

    @property
    def inverse_depth_step(self) -> float:
        """``q = step / (focal baseline)``, 1/m: the spacing of the representable ``1 / z``."""
        return self.step / (self.focal * self.baseline)

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        hit = np.isfinite(depth)
        q = self.inverse_depth_step
        levels = depth[hit].astype(np.float64)
        levels *= q  # round(1 / (q z)), in place
        np.divide(1.0, levels, out=levels)
        np.round(levels, out=levels)
        levels *= q  # 1 / (q level); level 0 (never negative): 1 / 0 = inf, no return
        with np.errstate(divide="ignore"):
            np.divide(1.0, levels, out=levels)
        depth[hit] = levels
        return depth, camera


# --------------------------------------------------------------------------- invalid pixels
@dataclass(frozen=True)
class Dropout(SensorModel):
    """Each finite pixel becomes invalid with probability ``rate``."""

    rate: float
    type: ClassVar[str] = "dropout"
    random: ClassVar[bool] = True

    def __post_init__(self) -> None:
        rate = float(self.rate)
        if not 0.0 <= rate <= 1.0:
            raise InputError(f"must be in [0, 1], got {self.rate}", field="rate")
        object.__setattr__(self, "rate", rate)

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        depth[np.isfinite(depth) & (rng.random(depth.shape) < self.rate)] = np.nan
        return depth, camera


RANGE_BEYOND: tuple[str, ...] = ("no_return", "invalid")


@dataclass(frozen=True)
class RangeLimits(SensorModel):
    """Nearer than ``min`` m: invalid; beyond ``max`` m: no return or invalid (``beyond``)."""

    min: float = 0.0
    max: float = float("inf")
    beyond: str = "no_return"
    type: ClassVar[str] = "range"

    def __post_init__(self) -> None:
        lo = _check_positive(self.min, "min", allow_zero=True)
        hi = float(self.max)
        if np.isnan(hi) or hi <= lo:
            raise InputError(f"must be > min ({lo} m), got {self.max}", field="max")
        if self.beyond not in RANGE_BEYOND:
            raise InputError(one_of(RANGE_BEYOND, self.beyond), field="beyond")
        object.__setattr__(self, "min", lo)
        object.__setattr__(self, "max", hi)

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        depth[depth < self.min] = np.nan
        if self.beyond == "invalid":
            depth[depth > self.max] = np.nan  # +inf too: a raw sensor cannot tell
        else:
            depth[depth > self.max] = np.inf
        return depth, camera


def _one_sided(
    points: tuple[FloatArray, FloatArray, FloatArray], z: FloatArray, axis: int
) -> list[FloatArray]:
    """Tangent along one image axis (1: columns, 0: rows), one (H, W) array per coordinate of
    the back-projected ``points``: the difference to the next or the previous pixel,
    whichever changes the depth less; NaN where neither neighbour has a finite depth."""
    n = z.shape[axis]
    lo, hi = [slice(None)] * 2, [slice(None)] * 2
    lo[axis], hi[axis] = slice(None, n - 1), slice(1, None)
    first, second = tuple(lo), tuple(hi)
    with np.errstate(invalid="ignore"):  # inf - inf: no usable neighbour
        change = np.abs(z[second] - z[first])
    change[np.isnan(change)] = np.inf
    change_f = np.full(z.shape, np.inf)  # to the next pixel
    change_b = np.full(z.shape, np.inf)  # to the previous one
    change_f[first], change_b[second] = change, change
    forward = change_f <= change_b
    tangent = []
    for p in points:
        step = np.full(z.shape, np.nan)
        np.subtract(p[second], p[first], out=step[first])  # forward differences
        backward = np.full(z.shape, np.nan)
        backward[second] = step[first]
        np.copyto(step, backward, where=~forward)
        tangent.append(step)
    return tangent


def incidence_cosine(depth: ArrayLike, camera: PinholeCamera) -> FloatArray:
    """``|cos|`` of the angle between each pixel ray and the surface normal estimated from
    the depth image (see :class:`GrazingIncidence`) : (H, W) float, NaN where unknown.

    Per coordinate on (H, W) images (the same elementwise operations, in the same order, as
    on the (H, W, 3) points and ``np.cross``)."""
    z = np.asarray(depth, dtype=np.float64)
    finite = np.isfinite(z)
    z_known = np.where(finite, z, np.nan)
    rays = camera.pixel_rays
    points = (z_known * rays[..., 0], z_known * rays[..., 1], z_known * rays[..., 2])
    a, b = _one_sided(points, z, 1), _one_sided(points, z, 0)
    normal = np.empty((*z.shape, 3))
    for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1))):  # a x b, as np.cross computes it
        np.multiply(a[j], b[k], out=normal[..., i])
        normal[..., i] -= a[k] * b[j]
    norm = np.linalg.norm(normal, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.abs(np.einsum("hwi,hwi->hw", normal, camera.pixel_directions)) / norm
    return np.where(finite & (norm > 0), cos, np.nan)


@dataclass(frozen=True)
class GrazingIncidence(SensorModel):
    """Invalid where the incidence angle exceeds ``max_angle_deg`` (0 < angle < 90)."""

    max_angle_deg: float = 75.0
    type: ClassVar[str] = "grazing"

    def __post_init__(self) -> None:
        angle = float(self.max_angle_deg)
        if not 0.0 < angle < 90.0:
            raise InputError(f"must be in (0, 90) degrees, got {angle}", field="max_angle_deg")
        object.__setattr__(self, "max_angle_deg", angle)

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        cos = incidence_cosine(depth, camera)
        with np.errstate(invalid="ignore"):
            depth[cos < np.cos(np.radians(self.max_angle_deg))] = np.nan
        return depth, camera


@dataclass(frozen=True)
class Shadow(SensorModel):
    """Occlusion shadow of a second viewpoint at ``baseline`` m along ``+x`` (``-x`` if < 0)."""

    baseline: float
    type: ClassVar[str] = "shadow"

    def __post_init__(self) -> None:
        b = float(self.baseline)
        if not np.isfinite(b) or b == 0.0:
            raise InputError(
                f"must be a finite non-zero number of metres, got {b}", field="baseline"
            )
        object.__setattr__(self, "baseline", b)

    def shadowed(self, depth: ArrayLike, camera: PinholeCamera) -> NDArray[np.bool_]:
        """Pixels hidden from the second viewpoint : (H, W) bool (finite pixels only).

        Only the pixels within ``K = ceil(max disparity)`` columns to the right can hide a
        pixel (one farther right lands at least one column right of it), so the smallest
        landing column to the right is taken over that window, by doubling (``log2 K``
        elementwise minima of whole images), not over the rest of the row: the same
        comparisons, hence the same pixels, at a fraction of a running minimum's cost."""
        z = np.asarray(depth)
        flip = self.baseline * camera.fx < 0  # mirror the rows: the viewpoint is then at +x
        if flip:
            z = z[:, ::-1]
        finite = np.isfinite(z)
        width = z.shape[1]
        scale = np.abs(camera.fx * self.baseline)
        # landing column u - d, d = |fx b| / z (float64): no return lands at u (d = 0);
        # invalid lands nowhere (NaN, then inf: it cannot hide anything)
        landing = np.divide(scale, z, dtype=np.float64)
        nearest = float(np.min(z, where=finite, initial=np.inf))
        reach = float(np.divide(scale, nearest, dtype=np.float64))  # the largest disparity
        np.subtract(np.arange(width, dtype=np.float64)[None, :], landing, out=landing)
        np.copyto(landing, np.inf, where=np.isnan(landing))
        # smallest landing column among the next `span` pixels to the right (inf past the
        # row's end), the span doubling until it holds every pixel that can hide one
        right = np.empty_like(landing)
        right[:, :-1] = landing[:, 1:]
        right[:, -1] = np.inf
        spare = np.empty_like(landing)
        span, need = 1, math.ceil(reach) if reach < width else width
        while span < need:
            np.minimum(right[:, :-span], right[:, span:], out=spare[:, :-span])
            spare[:, -span:] = right[:, -span:]
            right, spare = spare, right
            span *= 2
        landing -= 1e-9
        hidden = np.less(right, landing, out=np.empty(z.shape, dtype=bool))
        hidden &= finite
        return hidden[:, ::-1] if flip else hidden

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        depth[self.shadowed(depth, camera)] = np.nan
        return depth, camera


@dataclass(frozen=True)
class FlyingPixels(SensorModel):
    """Edge pixels mixed between the two sides of a depth jump (see the module docstring).

    Parameters
    ----------
    min_jump : float
        Smallest depth span of a 3x3 neighbourhood that counts as an edge, m.
    rate : float
        Probability that an edge pixel is mixed, in [0, 1].
    """

    min_jump: float = 0.1
    rate: float = 1.0
    type: ClassVar[str] = "flying_pixels"
    random: ClassVar[bool] = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "min_jump", _check_positive(self.min_jump, "min_jump"))
        if not 0.0 <= float(self.rate) <= 1.0:
            raise InputError(f"must be in [0, 1], got {self.rate}", field="rate")
        object.__setattr__(self, "rate", float(self.rate))

    def edges(self, depth: ArrayLike) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
        """Edge pixels (H, W) bool and the smallest / largest finite depth of each 3x3
        neighbourhood (H, W) float, m."""
        z = np.asarray(depth, dtype=np.float64)
        finite = np.isfinite(z)
        square = np.ones((3, 3), np.uint8)
        # grey-scale erosion / dilation: the 3x3 min / max (the border replicates)
        near = np.asarray(
            cv2.erode(np.where(finite, z, np.inf), square, borderType=cv2.BORDER_REPLICATE),
            dtype=np.float64,
        )
        far = np.asarray(
            cv2.dilate(np.where(finite, z, -np.inf), square, borderType=cv2.BORDER_REPLICATE),
            dtype=np.float64,
        )
        return finite & (far - near > self.min_jump), near, far

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        edge, near, far = self.edges(depth)
        draw = rng.random(depth.shape)
        weight = rng.random(depth.shape)
        mixed = edge & (draw < self.rate)
        lo, hi = near[mixed], far[mixed]
        depth[mixed] = lo + weight[mixed] * (hi - lo)
        return depth, camera


# --------------------------------------------------------------------------- resolution
@dataclass(frozen=True)
class Resolution(SensorModel):
    """A ``width`` x ``height`` sensor with the source's field of view (integer factor)."""

    width: int
    height: int
    type: ClassVar[str] = "resolution"

    def __post_init__(self) -> None:
        check_image_size(self)

    def factor(self, camera: PinholeCamera) -> int:
        """The subsampling factor ``k`` for a source ``camera``, or :class:`InputError`."""
        k, rest = divmod(camera.width, self.width)
        if k < 1 or rest or camera.height != k * self.height:
            raise InputError(
                f"{self.width}x{self.height} is not the {camera.width}x{camera.height} image "
                "divided by an integer factor",
                field="resolution",
            )
        return k

    def _camera_for(self, camera: PinholeCamera) -> PinholeCamera:
        k = self.factor(camera)
        off = k // 2
        cx, cy = (camera.cx - off) / k, (camera.cy - off) / k
        return PinholeCamera(self.width, self.height, camera.fx / k, camera.fy / k, cx, cy)

    def _apply(
        self, depth: DepthImage, camera: PinholeCamera, rng: np.random.Generator
    ) -> tuple[DepthImage, PinholeCamera]:
        k = self.factor(camera)
        off = k // 2
        return np.ascontiguousarray(depth[off::k, off::k]), self._camera_for(camera)


# --------------------------------------------------------------------------- presets
def _kinect_v1(scale: float) -> SensorModel:
    return SensorChain((
        RangeLimits(0.8, 4.0),
        Shadow(0.075),
        AxialNoise.preset("kinect_v1", scale),
        DisparityQuantisation(580.0, 0.075, 1.0 / 8.0),
    ))  # fmt: skip


def _d435(scale: float) -> SensorModel:
    return SensorChain((
        RangeLimits(0.2, 10.0),
        Shadow(0.050),
        AxialNoise.preset("d435", scale),
        Quantisation(0.001),
    ))  # fmt: skip


#: Whole-sensor presets by name: ``name -> make(noise_scale)`` (module docstring).
SENSOR_PRESETS: dict[str, Callable[[float], SensorModel]] = {
    "none": lambda scale: Ideal(),
    "kinect_v1": _kinect_v1,
    "d435": _d435,
}


# --------------------------------------------------------------------------- configuration
def _preset_item(f: Fields) -> SensorModel:
    name = f.string("name", choices=tuple(SENSOR_PRESETS))
    return SENSOR_PRESETS[name](f.number("noise_scale", 1.0, minimum=0.0))


def _noise_item(f: Fields) -> SensorModel:
    scale = f.number("scale", 1.0, minimum=0.0)
    if f.has("preset"):
        name = f.string("preset", choices=tuple(AXIAL_NOISE_PRESETS))
        return AxialNoise.preset(name, scale)
    return AxialNoise(f.number("a", minimum=0.0), f.number("b", 0.0, minimum=0.0), scale)


def _range_item(f: Fields) -> SensorModel:
    hi = f.raw("max", float("inf"))  # may be YAML's .inf
    if isinstance(hi, bool) or not isinstance(hi, (int, float)):
        raise f.error("max", f"must be a number of metres (or .inf), got {hi!r}")
    lo = f.number("min", 0.0, minimum=0.0)
    return RangeLimits(lo, float(hi), f.string("beyond", "no_return", choices=RANGE_BEYOND))


#: type -> builder reading its keys from a :class:`Fields`
_BUILDERS: dict[str, Callable[[Fields], SensorModel]] = {
    "preset": _preset_item,
    "none": lambda f: Ideal(),
    "axial_noise": _noise_item,
    "quantise": lambda f: Quantisation(f.number("step", 0.001, exclusive_minimum=0.0)),
    "disparity_step": lambda f: DisparityQuantisation(
        f.number("focal", exclusive_minimum=0.0),
        f.number("baseline", exclusive_minimum=0.0),
        f.number("step", exclusive_minimum=0.0),
    ),
    "dropout": lambda f: Dropout(f.number("rate", minimum=0.0, maximum=1.0)),
    "range": lambda f: _range_item(f),
    "grazing": lambda f: GrazingIncidence(f.number("max_angle_deg", 75.0)),
    "shadow": lambda f: Shadow(f.number("baseline")),
    "flying_pixels": lambda f: FlyingPixels(
        f.number("min_jump", 0.1, exclusive_minimum=0.0),
        f.number("rate", 1.0, minimum=0.0, maximum=1.0),
    ),
    "resolution": lambda f: Resolution(
        f.number("width", integer=True, minimum=1), f.number("height", integer=True, minimum=1)
    ),
}
SENSOR_TYPES: tuple[str, ...] = tuple(_BUILDERS)


def _item_from_fields(f: Fields) -> SensorModel:
    kind = f.string("type", choices=SENSOR_TYPES)
    model = f.convert("type", lambda: _BUILDERS[kind](f))
    f.finish()
    return model


def _term(term: str, file: Any, where: str) -> SensorModel:
    """One short-form term (see the module docstring)."""
    name, sep, value = term.partition(":")

    def number() -> float:
        try:
            return float(value)
        except ValueError:
            raise InputError(
                f"{term!r}: {name} needs a number, got {value!r}", file=file, field=where
            ) from None

    if name in SENSOR_PRESETS:
        scale = number() if sep else 1.0
        if not (np.isfinite(scale) and scale >= 0):
            raise InputError(f"{term!r}: noise scale must be >= 0", file=file, field=where)
        return SENSOR_PRESETS[name](scale)
    if not sep:
        raise InputError(
            f"unknown sensor {term!r}; use a preset ({', '.join(SENSOR_PRESETS)}) or TYPE:VALUE",
            file=file,
            field=where,
        )
    makers: dict[str, Callable[[], SensorModel]] = {
        "dropout": lambda: Dropout(number()),
        "min_range": lambda: RangeLimits(min=number()),
        "max_range": lambda: RangeLimits(max=number()),
        "quantise": lambda: Quantisation(number()),
        "grazing": lambda: GrazingIncidence(number()),
        "shadow": lambda: Shadow(number()),
        "flying_pixels": lambda: FlyingPixels(number()),
        "gaussian": lambda: AxialNoise(number(), 0.0),
        "resolution": lambda: _resolution_term(value, term, file, where),
    }
    if name not in makers:
        raise InputError(
            f"unknown sensor term {name!r}; use a preset or one of {', '.join(makers)}",
            file=file,
            field=where,
        )
    try:
        return makers[name]()
    except InputError as exc:
        if exc.file is not None:
            raise
        raise InputError(f"{term!r}: {exc.reason}", file=file, field=where) from exc


def _resolution_term(value: str, term: str, file: Any, where: str) -> SensorModel:
    w, x, h = value.lower().partition("x")
    if not (x and w.isdigit() and h.isdigit()):
        message = f"{term!r}: resolution is WIDTHxHEIGHT, e.g. 320x240"
        raise InputError(message, file=file, field=where)
    return Resolution(int(w), int(h))


def parse_sensor(text: str, *, file: Any = None, field: str = "--sensor") -> SensorModel:
    """A sensor model from its short form (``kinect_v1``, ``d435:2+dropout:0.05``, ``none``).

    Raises
    ------
    InputError
        Naming ``field`` and the bad term.
    """
    terms = [t.strip() for t in str(text).split("+") if t.strip()]
    if not terms:
        raise InputError("is empty; use none or a preset name", file=file, field=field)
    models = [_term(t, file, field) for t in terms]
    return models[0] if len(models) == 1 else SensorChain(tuple(models))


def sensor_from_config(value: Any, *, file: Any = None, field: str = "sensor") -> SensorModel:
    """A sensor model from a configuration value: ``None`` (ideal), a short-form string, or a
    list whose items are mappings (``{type: dropout, rate: 0.02}``, ``{type: preset, name:
    kinect_v1, noise_scale: 2}``, ``{type: axial_noise, preset: d435}``) or short forms.

    Raises
    ------
    InputError
        Naming the file and field (``camera.sensor[2].rate: must be <= 1.0, got 2``).
    """
    models = config_items(
        value,
        file=file,
        field=field,
        text=lambda text, where: parse_sensor(text, file=file, field=where),
        mapping=_item_from_fields,
        what="sensor models",
    )
    if not models:
        return Ideal()
    return models[0] if len(models) == 1 else SensorChain(tuple(models))
