"""The result of scanning the vision cones: which boundaries are free.

A scan is three ``(N, M)`` arrays over cones ``c`` and boundaries ``k`` plus the frame the
boundaries were defined in:

``blocked_measured``
    an obstacle comes within the perception clearance ``rho`` of segment ``P .. P + l_c d_ck``
``known``
    the sensor could tell (inside the field of view, valid depth)
``range``
    distance from the apex to the measured surface along ``d_ck`` (m): ``inf`` where the ray
    hit nothing, ``nan`` where unknown

A :class:`ConeScan` stores ``free`` (the unknown boundaries folded in by the chosen policy:
``blocked``, the default and safe, or ``free``), ``known`` and ``range``;
``blocked_measured`` is derived (``known & ~free``).

A scan may also carry ``clear_length`` (:data:`ClearLength`): how far along any direction
from the apex the same clearance test stays free, on the surfaces the scan measured (a
depth scan's points in reach, a sphere scan's spheres). Computed only when asked (the
predictive all-blocked fallback asks, :mod:`~vcnav_perception.vision.selection`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .._shared.errors import InputError, one_of
from .cones import ConeFrame

__all__ = ["UNKNOWN_POLICIES", "ClearLength", "ConeScan", "check_scan_options"]

#: ``clear_length(directions (K, 3), lengths (K,)) -> (K,)`` m: the first arc length ``s``
#: in ``[0, lengths]`` at which a measured surface comes within the clearance ``rho`` of the
#: apex's segment ``0 .. s d`` (``inf`` when none does up to ``lengths``); directions are
#: unit vectors in the coordinates of the scan frame's parent.
ClearLength = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]

UnknownPolicy = Literal["blocked", "free", "near"]
#: How unknown boundaries count: ``blocked`` (default), ``free``, or ``near``: blocked,
#: and (depth scans of a sensor with a minimum range) every hole of invalid pixels is read
#: as a surface as near as the clearance, where a surface too near to measure may be
#: (:mod:`vcnav_perception.perception.depth`, "Invalid pixels").
UNKNOWN_POLICIES: tuple[str, ...] = ("blocked", "free", "near")


def check_scan_options(clearance: float, unknown: str) -> float:
    """Validate a perception's clearance (m, >= 0) and unknown policy; returns the clearance."""
    rho = float(clearance)
    if not (np.isfinite(rho) and rho >= 0.0):
        raise InputError(f"must be a finite number >= 0 m, got {clearance}", field="clearance")
    if unknown not in UNKNOWN_POLICIES:
        raise InputError(one_of(UNKNOWN_POLICIES, unknown), field="unknown")
    return rho


@dataclass(frozen=True, eq=False)
class ConeScan:
    """Free/blocked/unknown state of every cone boundary.

    Attributes
    ----------
    free : (N, M) bool
        Free boundaries, unknown ones already folded in by ``unknown``.
    range : (N, M) float
        Apex-to-surface distance along each boundary, m; ``inf`` no hit, ``nan`` unknown.
    known : (N, M) bool
        Boundaries the sensor could decide.
    frame : ConeFrame
        Frame of the boundaries (world for ``spheres``/``rays``, the camera for a depth scan).
    unknown : {'blocked', 'free', 'near'}
        How unknown boundaries were folded into ``free`` (``near`` folds them as blocked).
    clear_length : ClearLength, optional
        The clearance test's free length along any direction (module docstring); ``None``
        when the backend gives none.
    """

    free: NDArray[np.bool_]
    range: NDArray[np.float64]
    known: NDArray[np.bool_]
    frame: ConeFrame
    unknown: str = "blocked"
    clear_length: ClearLength | None = None

    @classmethod
    def from_measurements(
        cls,
        blocked: NDArray[np.bool_],
        range_m: NDArray[np.floating],
        known: NDArray[np.bool_],
        frame: ConeFrame,
        unknown: UnknownPolicy | str = "blocked",
        clear_length: ClearLength | None = None,
    ) -> ConeScan:
        """Build a scan from measured ``blocked`` and ``known`` masks (unknown folded in here)."""
        if unknown not in UNKNOWN_POLICIES:
            raise InputError(one_of(UNKNOWN_POLICIES, unknown), field="unknown")
        known = np.asarray(known, dtype=bool)
        blocked = np.asarray(blocked, dtype=bool)
        free = (known & ~blocked) | (~known & (unknown == "free"))
        rng = np.where(known, np.asarray(range_m, dtype=np.float64), np.nan)
        return cls(
            free=free,
            range=rng,
            known=known,
            frame=frame,
            unknown=str(unknown),
            clear_length=clear_length,
        )

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    @property
    def blocked_measured(self) -> NDArray[np.bool_]:
        """(N, M) bool: boundaries the sensor saw blocked (``known`` and not ``free``)."""
        return self.known & ~self.free

    @property
    def blocked(self) -> NDArray[np.bool_]:
        """(N, M) bool, the complement of :attr:`free`."""
        return ~self.free

    @property
    def any_blocked(self) -> bool:
        """True when any cone sees an obstacle (the original method's avoidance trigger)."""
        return bool(np.any(~self.free))

    def cone_clear(self, cone: int) -> bool:
        """True when every boundary of cone ``cone`` is free."""
        return bool(np.all(self.free[cone]))

    def in_parent(self, rotation: NDArray[np.float64]) -> ConeScan:
        """The same scan with its frame expressed in another frame (``v' = R v``)."""
        r = np.asarray(rotation, dtype=np.float64)
        clear_length = self.clear_length
        if clear_length is not None:
            inner = clear_length

            def clear_length(
                directions: NDArray[np.float64], lengths: NDArray[np.float64]
            ) -> NDArray[np.float64]:
                return inner(np.asarray(directions, dtype=np.float64) @ r, lengths)  # R^T d

        return ConeScan(
            free=self.free,
            range=self.range,
            known=self.known,
            frame=self.frame.rotated(r),
            unknown=self.unknown,
            clear_length=clear_length,
        )
