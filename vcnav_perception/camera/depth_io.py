"""Depth images on disk (OpenCV): read any single-channel depth image, write 16-bit PNG.

In memory a depth image is z-depth in metres, float32, ``+inf`` where nothing was hit and
``NaN`` where the pixel is invalid (DESIGN: REP 118 for the float image; NaN chosen for
"invalid" so that both states survive in one float array).

On disk
    Integer images (16-bit PNG or PGM, 8-bit) store ``raw = round(z * scale)`` with a scale
    in raw units per metre (TUM RGB-D and ICL-NUIM 5000, millimetre sensors 1000). A raw
    ``0`` is "no measurement", and a 16-bit file cannot say whether that is "nothing within
    range" or "the sensor could not tell": the reader's ``zero`` policy decides
    (:data:`ZERO_POLICIES`): ``unknown`` (the default, right for real sensors) reads it as
    ``NaN``, ``far`` as ``+inf`` (no return). :func:`write_depth_png` writes both ``NaN``
    and ``+inf`` as ``0``. Float images (32-bit TIFF, ...) are metres unless a scale is
    given; a ``0`` in them follows the same policy.

In memory, undecoded
    A 16-bit image can also stay integers: :class:`RawDepth` holds the raw values with the
    :class:`DepthTable` that gives the metres of every one of the 65536 (the scale, the
    zero policy and a reader's other rules, tabulated once per sequence). Converting the
    whole image (:meth:`RawDepth.metres`) or a few pixels (:meth:`RawDepth.at`) reads the
    same table, so both give the same numbers; what is unknown is counted on the integers
    (:meth:`RawDepth.known_count`). A frame's scan reads only the boundaries' pixels (and,
    at ``rho > 0``, the pixels in reach), so most of a frame never needs converting.

Errors are :class:`~vcnav_perception._shared.errors.InputError` naming the file.
"""

from __future__ import annotations

import contextlib
import os
import re
import struct
import threading
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.errors import InputError, one_of, shown
from .._shared.files import atomic_write_bytes
from .._shared.limits import LIMITS, check_at_most

__all__ = [
    "SCALE_RANGE",
    "UINT16_MAX",
    "ZERO_POLICIES",
    "DepthTable",
    "RawDepth",
    "check_zero_policy",
    "decode_image",
    "depth_from_raw",
    "read_depth",
    "write_depth_png",
]

#: Largest raw value of a 16-bit depth image.
UINT16_MAX = 65535
DepthImage = NDArray[np.float32]
#: What a raw ``0`` means: ``unknown`` (``NaN``, the sensor could not tell) or ``far``
#: (``+inf``, nothing within range).
ZERO_POLICIES: tuple[str, ...] = ("unknown", "far")


#: Raw units per metre a depth image may be read or written with (µm to km).
SCALE_RANGE = (1e-6, 1e9)
_PNG = b"\x89PNG\r\n\x1a\n"
_PNG_COLOR_TYPES = {0: "grey", 2: "colour (RGB)", 3: "palette", 4: "grey+alpha", 6: "RGBA"}


def _check_scale(scale: Any, path: Any) -> float:
    lo, hi = SCALE_RANGE
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.integer, np.floating)):
        raise InputError(f"depth scale must be a number, got {shown(scale)}", file=path)
    value = float(scale)
    if not lo <= value <= hi:
        raise InputError(
            f"depth scale must be a number in [{lo:g}, {hi:g}] raw units per metre, got {value:g}",
            file=path,
        )
    return value


def _header_size(head: bytes, path: Path) -> tuple[int, int] | None:
    """``(width, height)`` from the header of a PNG, PNM or TIFF file, refusing what cannot
    be a depth image (8-bit or colour PNG/PNM, JPEG) before anything is decoded. ``None``
    for a TIFF whose size is not in its first directory (OpenCV checks it then)."""
    if head.startswith(_PNG):
        if len(head) < 33 or head[12:16] != b"IHDR":
            raise InputError(
                f"cannot decode: a PNG of {len(head)} bytes whose header (IHDR) is "
                f"{'cut short' if len(head) < 33 else 'missing'}",
                file=path,
            )
        width, height, bits, colour = struct.unpack(">IIBB", head[16:26])
        if width == 0 or height == 0:
            raise InputError(f"the PNG header says {width}x{height} pixels", file=path)
        if colour != 0:
            raise InputError(
                "depth image must have one channel, got a "
                f"{_PNG_COLOR_TYPES.get(colour, 'colour')} PNG",
                file=path,
            )
        if bits != 16:
            raise InputError(
                f"{bits}-bit PNG: not a depth image (depth PNGs are 16-bit)", file=path
            )
        return width, height
    if head[:1] == b"P" and head[1:2] in b"123456":
        kind = head[1:2].decode()
        if kind in "1346":
            what = "1-bit" if kind in "14" else "colour"
            raise InputError(f"a {what} PNM is not a depth image (one channel expected)", file=path)
        tokens = re.sub(rb"#[^\n]*", b" ", head[2:]).split()[:3]
        if len(tokens) < 3 or not all(t.isdigit() for t in tokens):
            raise InputError("cannot decode: broken PNM header", file=path)
        width, height, maxval = (int(t) for t in tokens)
        if maxval < 256:
            raise InputError("an 8-bit PGM is not a depth image (16-bit expected)", file=path)
        return width, height
    if head[:4] in (b"II*\0", b"MM\0*"):
        return _tiff_size(head, path)
    if head[:3] == b"\xff\xd8\xff":
        raise InputError("JPEG is lossy (8-bit, approximate values): not a depth image", file=path)
    raise InputError("cannot decode: not a PNG, PGM/PNM or TIFF file", file=path)


def _check_png_chunks(data: bytes, path: Path) -> None:
    """Refuse a PNG whose chunks do not add up before libpng sees it: cut off (a chunk that
    runs past the end, no ``IEND``) or damaged (a critical chunk, ``IHDR``/``PLTE``/``IDAT``/
    ``IEND``, whose CRC does not match). libpng reports these on stderr itself, beside
    the frame's own message; checked here they get one message, naming the chunk (not its
    byte: a sequence counts its invalid frames by reason).
    The check is zlib's ``crc32`` over the file once: 0.1-0.3 ms on a 640x480 frame here,
    against 9-17 ms for its decode."""
    view = memoryview(data)
    size = len(data)
    pos = len(_PNG)
    while pos + 12 <= size:
        length, kind = struct.unpack_from(">I4s", data, pos)
        name = kind.decode("latin-1")
        end = pos + 12 + length
        if end > size:
            raise InputError(
                f"cannot decode: truncated PNG (its {name} chunk runs past the end of the file)",
                file=path,
            )
        if kind[0] < 0x61:  # upper case: a critical chunk, which libpng checks and refuses
            (crc,) = struct.unpack_from(">I", data, pos + 8 + length)
            if zlib.crc32(view[pos + 4 : pos + 8 + length]) != crc:
                raise InputError(
                    f"cannot decode: damaged PNG (its {name} chunk fails its CRC)", file=path
                )
        if kind == b"IEND":
            return
        pos = end
    raise InputError("cannot decode: truncated PNG (the file ends before its IEND chunk)",
                     file=path)  # fmt: skip


_opencv_log = threading.Lock()
_opencv_quiet = [0, 0]  # decodes under way, the log level they found


@contextlib.contextmanager
def _quiet_opencv() -> Iterator[None]:
    """OpenCV's own log silenced while depth images decode (in any thread), then put back:
    a file it cannot decode is reported once, by the package, naming the file (OpenCV
    would print its own ``[ WARN:0@...] ... imdecode_`` / ``TIFF_Error`` lines beside)."""
    logging = cv2.utils.logging
    with _opencv_log:
        if _opencv_quiet[0] == 0:
            _opencv_quiet[1] = logging.getLogLevel()
            logging.setLogLevel(logging.LOG_LEVEL_SILENT)
        _opencv_quiet[0] += 1
    try:
        yield
    finally:
        with _opencv_log:
            _opencv_quiet[0] -= 1
            if _opencv_quiet[0] == 0:
                logging.setLogLevel(_opencv_quiet[1])


def _tiff_size(head: bytes, path: Path) -> tuple[int, int] | None:
    """Width and height from the first image directory of a TIFF (tags 256 and 257)."""
    order = "<" if head[:2] == b"II" else ">"
    if len(head) < 8:
        raise InputError(
            f"cannot decode: a TIFF of {len(head)} bytes (header cut short)", file=path
        )
    (offset,) = struct.unpack(order + "I", head[4:8])
    if offset + 2 > len(head):
        return None
    (count,) = struct.unpack(order + "H", head[offset : offset + 2])
    size: dict[int, int] = {}
    for i in range(min(count, (len(head) - offset - 2) // 12)):
        entry = head[offset + 2 + 12 * i : offset + 14 + 12 * i]
        tag, kind = struct.unpack(order + "HH", entry[:4])
        if tag in (256, 257):
            short = kind == 3  # SHORT, else LONG
            (size[tag],) = struct.unpack(
                order + ("H" if short else "I"), entry[8 : 10 if short else 12]
            )
    if len(size) < 2:
        return None
    return size[256], size[257]


def check_zero_policy(zero: str, *, file: str | Path | None = None) -> str:
    """``zero`` if it is one of :data:`ZERO_POLICIES`, else an :class:`InputError`."""
    if zero not in ZERO_POLICIES:
        raise InputError(one_of(ZERO_POLICIES, zero), file=file, field="zero")
    return zero


def depth_from_raw(
    raw: NDArray[Any],
    scale: float | None = None,
    *,
    zero: str = "unknown",
    invalid: int | None = None,
    file: str | Path | None = None,
) -> DepthImage:
    """A raw single-channel depth array as z-depth in metres.

    Parameters
    ----------
    raw : (H, W) unsigned integer or float
        Integer: ``z = raw / scale``; float: metres, divided by ``scale`` when given.
    scale : float, optional
        Raw units per metre; required for integer arrays.
    zero : {'unknown', 'far'}
        What a ``0`` means: ``NaN`` (unknown) or ``+inf`` (no return).
    invalid : int, optional
        Another raw value that means "no measurement" and reads as ``NaN`` (7-Scenes marks
        holes with 65535).
    file : str or Path, optional
        Named in errors.

    Returns
    -------
    depth : (H, W) float32
        Metres: ``NaN`` unknown, ``+inf`` no return.

    Raises
    ------
    InputError
        Not 2-D, an unsupported dtype, an integer array without ``scale``, negative depths.
    """
    check_zero_policy(zero, file=file)
    factor = None if scale is None else _check_scale(scale, Path(file or "depth"))
    if raw.ndim != 2:
        raise InputError(f"depth image must have one channel, got shape {raw.shape}", file=file)
    fill = np.float32(np.nan if zero == "unknown" else np.inf)
    if raw.dtype.kind in "ui":
        if factor is None:
            raise InputError(
                f"integer ({raw.dtype}) depth image needs a scale (raw units per metre: "
                "TUM/ICL-NUIM 5000, millimetres 1000)",
                file=file,
            )
        if raw.dtype.kind == "i" and np.any(raw < 0):
            raise InputError(
                f"holds {int(np.count_nonzero(raw < 0))} negative values; z-depth must be >= 0",
                file=file,
            )
        depth: DepthImage
        if raw.dtype in (np.uint8, np.uint16, np.int16, np.int32) and raw.shape[1] > 1:
            # OpenCV converts and scales in one vectorised pass (the fastest here by ~2x);
            # not for one-column images, which OpenCV takes for a scalar (1x1 gave 4x1)
            depth = np.asarray(
                cv2.multiply(raw, 1.0, scale=1.0 / factor, dtype=cv2.CV_32F), dtype=np.float32
            )
        else:  # dtypes OpenCV does not take (uint32, 64-bit), one-column images
            depth = (raw / factor).astype(np.float32)
        np.copyto(depth, fill, where=raw == 0)  # copyto: fast for dense masks (no-return skies)
        if invalid is not None:
            np.copyto(depth, np.float32(np.nan), where=raw == invalid)
        return depth
    if raw.dtype.kind != "f":
        raise InputError(f"unsupported depth image dtype {raw.dtype}", file=file)
    metres: DepthImage = raw.astype(np.float32)
    if factor is not None:
        metres /= np.float32(factor)
    if np.any(metres < 0):
        raise InputError(f"holds negative depths (min {float(np.nanmin(metres))})", file=file)
    np.copyto(metres, fill, where=metres == 0)
    return metres


@dataclass(frozen=True, eq=False)
class DepthTable:
    """The metres of every 16-bit raw value under one decoding.

    Attributes
    ----------
    metres : (65536,) float32
        ``metres[raw]``: z-depth, m; ``NaN`` unknown, ``+inf`` no return.
    unknown_runs : (R, 2) int
        The raw values whose depth is unknown, as inclusive runs ``[first, last]``
        (derived; a handful: ``0``, the values below a minimum depth, a hole marker).
    """

    metres: NDArray[np.float32]
    unknown_runs: NDArray[np.intp] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.metres.shape != (UINT16_MAX + 1,) or self.metres.dtype != np.float32:
            raise InputError(
                f"a depth table is (65536,) float32, got {self.metres.dtype} {self.metres.shape}"
            )
        unknown = np.concatenate([[False], np.isnan(self.metres), [False]])
        edges = np.flatnonzero(np.diff(unknown.astype(np.int8)))
        object.__setattr__(self, "unknown_runs", edges.reshape(-1, 2) - [0, 1])

    @classmethod
    def of(cls, convert: Callable[[NDArray[np.uint16]], NDArray[np.float32]]) -> DepthTable:
        """The table of a whole-image conversion ``convert`` ((H, W) uint16 -> (H, W)
        float32 m), applied once to an image that holds every raw value."""
        every = np.arange(UINT16_MAX + 1, dtype=np.uint16).reshape(256, 256)
        return cls(np.ascontiguousarray(convert(every), dtype=np.float32).ravel())

    def unknown_count(self, values: NDArray[np.uint16]) -> int:
        """How many of ``values`` (any shape, uint16) have an unknown depth: counted on
        the integers, as ``#(v <= last) - #(v < first)`` per run of :attr:`unknown_runs`
        (one comparison each; ``#(v <= 0)`` from the non-zero count)."""

        def at_most(x: int) -> int:
            if x < 0:
                return 0
            if x == 0:
                return int(values.size - np.count_nonzero(values))
            if x >= UINT16_MAX:
                return int(values.size)
            return int(np.count_nonzero(values <= np.uint16(x)))

        return sum(
            at_most(int(last)) - at_most(int(first) - 1) for first, last in self.unknown_runs
        )


@dataclass(frozen=True, eq=False)
class RawDepth:
    """A 16-bit depth image kept as integers, with the table that turns them into metres
    (see the module docstring).

    Attributes
    ----------
    values : (H, W) uint16
        The raw image as decoded (C-contiguous: pixel ``(u, v)`` is ``values.flat[v W + u]``).
    table : DepthTable
    """

    values: NDArray[np.uint16]
    table: DepthTable

    def __post_init__(self) -> None:
        if self.values.ndim != 2 or self.values.dtype != np.uint16:
            raise InputError(
                f"raw depth is an (H, W) uint16 image, got {self.values.dtype} {self.values.shape}"
            )
        object.__setattr__(self, "values", np.ascontiguousarray(self.values))

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.values.shape[0]), int(self.values.shape[1]))

    def metres(self) -> NDArray[np.float32]:
        """(H, W) float32: the whole image in metres."""
        return np.take(self.table.metres, self.values)

    def at(self, index: NDArray[np.intp]) -> NDArray[np.float32]:
        """Metres at the pixels of flat ``index`` (any shape, ``v W + u``): exactly
        ``metres().flat[index]``, without converting the rest."""
        return self.table.metres.take(self.values.take(index))

    def known_count(self) -> int:
        """Pixels whose depth is not unknown (``NaN``), counted on the integers."""
        return int(self.values.size) - self.table.unknown_count(self.values)


def read_depth(
    path: str | Path, scale: float | None = None, *, zero: str = "unknown"
) -> DepthImage:
    """Read a depth image as z-depth in metres.

    Parameters
    ----------
    path : str or Path
        A single-channel depth image: 16-bit PNG, 16-bit PGM (big-endian P5 too), or a
        float (or 16/32-bit integer) TIFF.
    scale : float, optional
        Raw units per metre, ``z = raw / scale``, in :data:`SCALE_RANGE`; required for
        integer images (TUM 5000, millimetres 1000), optional for float images (default:
        already metres).
    zero : {'unknown', 'far'}
        What a ``0`` means (see the module docstring): ``NaN`` or ``+inf``.

    Returns
    -------
    depth : (H, W) float32
        Metres; ``NaN`` where the file holds NaN or (``zero='unknown'``) ``0``, ``+inf`` where
        it holds ``+inf`` or (``zero='far'``) ``0``.

    Raises
    ------
    InputError
        Missing or unreadable file; what is not a depth image: 8-bit, 1-bit, colour or
        palette images, JPEG (lossy), formats other than PNG, PNM and TIFF; more than
        :attr:`~vcnav_perception._shared.limits.Limits.depth_pixels` pixels (checked from the
        header before decoding, so a "decompression bomb" is never expanded); an integer
        image without ``scale``; a scale that is not a number in :data:`SCALE_RANGE`;
        negative values.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "d.png"
    >>> write_depth_png(path, np.array([[1.0, np.inf]], dtype=np.float32), scale=1000)
    >>> read_depth(path, scale=1000)
    array([[ 1., nan]], dtype=float32)
    >>> read_depth(path, scale=1000, zero="far")
    array([[ 1., inf]], dtype=float32)
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"depth image path must be a str or Path, got {shown(path)}")
    p = Path(path)
    if scale is not None:
        _check_scale(scale, p)
    check_zero_policy(zero, file=p)
    return depth_from_raw(decode_image(p), scale, zero=zero, file=p)


def decode_image(path: str | Path, data: bytes | None = None) -> NDArray[Any]:
    """A depth image's raw pixels as OpenCV decodes them, from a file (or from ``data``, its
    bytes: a bag message's PNG), after checking from the header that it can be one: a
    one-channel 16-bit PNG or PGM, or a TIFF, of at most
    :attr:`~vcnav_perception._shared.limits.Limits.depth_pixels` pixels (so a "decompression bomb"
    is never expanded).

    Raises
    ------
    InputError
        Missing, unreadable, empty, undecodable (truncated, another format) or too large;
        what is not a depth image: 8-bit, 1-bit, colour or palette images, JPEG (lossy).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"depth image path must be a str or Path, got {shown(path)}")
    p = Path(path)
    limit = LIMITS.depth_pixels
    if data is None:
        if not p.is_file():  # a folder, FIFO or device is there but is not an image file
            raise InputError(
                "depth image is not a regular file" if p.exists() else "depth image not found",
                file=p,
            )
        try:
            check_at_most(
                p.stat().st_size, 8 * limit + 2**20, what="bytes", field="file size", file=p
            )
            data = p.read_bytes()
        except OSError as exc:
            raise InputError(f"cannot read ({exc.strerror})", file=p) from exc
    if not data:
        raise InputError("empty file", file=p)
    shape = _header_size(data[:4096], p)
    if shape is not None:
        check_at_most(shape[0] * shape[1], limit, what="pixels", field="image size", file=p)
    if data.startswith(_PNG):
        _check_png_chunks(data, p)
    try:
        with _quiet_opencv():
            raw = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise InputError(f"cannot decode ({str(exc).strip().splitlines()[-1]})", file=p) from exc
    if raw is None:
        raise InputError("not an image OpenCV can decode (truncated or another format)", file=p)
    if raw.ndim != 2:
        raise InputError(f"depth image must have one channel, got shape {raw.shape}", file=p)
    if shape is not None and (raw.shape[1], raw.shape[0]) != shape:
        raise InputError(
            f"the header says {shape[0]}x{shape[1]} pixels, the decoded image is "
            f"{raw.shape[1]}x{raw.shape[0]}",
            file=p,
        )
    if raw.dtype == np.uint8 or raw.dtype.kind not in "uif":
        raise InputError(
            f"a {raw.dtype} image is not a depth image (16-bit integers or floats)", file=p
        )
    return np.asarray(raw)


def write_depth_png(
    path: str | Path,
    depth: ArrayLike,
    scale: float = 5000.0,
    *,
    out_of_range: str = "error",
) -> None:
    """Write z-depth in metres as a 16-bit PNG, ``raw = round(z * scale)``, atomically.

    Parameters
    ----------
    path : str or Path
        Destination ``.png``; written to a temporary file beside it, then renamed over it
        (``os.replace``), so a reader never sees half a file.
    depth : (H, W) float
        Metres; ``NaN`` and ``+inf`` are written as ``0`` (invalid), as are depths that round
        to ``0`` (below ``0.5 / scale``).
    scale : float
        Raw units per metre (TUM 5000 reaches 13.1 m, millimetres 1000 reach 65.5 m).
    out_of_range : {'error', 'invalid'}
        What to do with a finite depth above ``65535 / scale``: raise, or write ``0``.

    Raises
    ------
    InputError
        Not a 2-D float image, negative depths, a depth beyond ``65535 / scale`` (with
        ``out_of_range='error'``), a path that does not end in ``.png`` or whose folder is
        missing.
    """
    p = Path(path)
    factor = _check_scale(scale, p)
    if out_of_range not in ("error", "invalid"):
        raise InputError(f"out_of_range must be 'error' or 'invalid', got {out_of_range!r}", file=p)
    if p.suffix.lower() != ".png":
        raise InputError("a 16-bit depth image must be written as .png", file=p)
    if not p.parent.is_dir():
        raise InputError("folder does not exist", file=p)
    z = np.asarray(depth)
    if z.ndim != 2 or z.dtype.kind != "f":
        raise InputError(
            f"depth must be a 2-D float image in metres, got shape {z.shape} dtype {z.dtype}",
            file=p,
        )
    z = z.astype(np.float64)
    finite = np.isfinite(z)
    if np.any(z[finite] < 0):
        raise InputError(f"depth holds negative values (min {float(z[finite].min())})", file=p)
    raw = np.zeros(z.shape, dtype=np.float64)
    raw[finite] = np.rint(z[finite] * factor)
    too_far = raw > UINT16_MAX
    if np.any(too_far):
        if out_of_range == "error":
            raise InputError(
                f"{int(too_far.sum())} depths exceed {UINT16_MAX / factor:.4g} m, the most a "
                f"16-bit image holds at scale {factor:g} (max {float(z[finite].max()):.4g} m); "
                "use a smaller scale or out_of_range='invalid'",
                file=p,
            )
        raw[too_far] = 0.0
    ok, encoded = cv2.imencode(".png", raw.astype(np.uint16))
    if not ok:  # pragma: no cover - OpenCV always encodes uint16 PNG
        raise InputError("OpenCV could not encode the image", file=p)
    atomic_write_bytes(p, encoded.tobytes())
