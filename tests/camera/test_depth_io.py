"""Decoding depth images: a damaged file is one clear error of the package's, and nothing
of OpenCV's or libpng's own on stderr."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vcnav_perception._shared.errors import InputError
from vcnav_perception.camera.depth_io import read_depth, write_depth_png


def _image(path, ext: str) -> bytes:
    """A 640x480 depth image (metres 1-3, noisy) in ``ext``, its bytes."""
    depth = np.random.default_rng(0).uniform(1.0, 3.0, (480, 640)).astype(np.float32)
    if ext == ".png":
        write_depth_png(path, depth, scale=1000)
        return path.read_bytes()
    raw = depth if ext == ".tiff" else np.round(depth * 1000).astype(np.uint16)
    ok, encoded = cv2.imencode(ext, raw)
    assert ok
    return encoded.tobytes()


def _damaged(data: bytes, how: str) -> bytes:
    half = len(data) // 2
    if how == "cut in half":
        return data[:half]
    if how == "one byte flipped":
        return data[:half] + bytes([data[half] ^ 0xFF]) + data[half + 1 :]
    return data[:60]  # the header and the start of the first chunk


@pytest.mark.parametrize("ext", [".png", ".tiff", ".pgm"])
@pytest.mark.parametrize("how", ["cut in half", "one byte flipped", "cut after the header"])
def test_a_damaged_image_is_one_error_of_ours_and_nothing_else_on_stderr(tmp_path, capfd, ext,
                                                                         how):  # fmt: skip
    """libpng prints ``libpng error: ...`` and OpenCV ``[ WARN:0@...]`` / ``TIFF_Error``
    lines on the process's stderr (file descriptor 2) for such files: none of it gets out.
    A file OpenCV still decodes (a flipped byte inside TIFF or PGM pixel data is only a
    wrong pixel) is returned; OpenCV's log level is as it was."""
    path = tmp_path / f"d{ext}"
    data = _damaged(_image(path, ext), how)
    path.write_bytes(data)
    level = cv2.utils.logging.getLogLevel()
    capfd.readouterr()
    try:
        read_depth(path, scale=1000)
    except InputError as exc:
        assert str(exc).startswith(f"{path}: "), exc
        if ext == ".png":
            assert "PNG" in exc.reason, exc
    else:
        assert how == "one byte flipped" and ext != ".png"
    err = capfd.readouterr().err
    assert err == "", err
    assert cv2.utils.logging.getLogLevel() == level


def test_a_png_cut_or_damaged_is_named_for_what_it_is(tmp_path):
    path = tmp_path / "d.png"
    data = _image(path, ".png")
    path.write_bytes(_damaged(data, "cut in half"))
    with pytest.raises(InputError, match="truncated PNG"):
        read_depth(path, scale=1000)
    path.write_bytes(_damaged(data, "one byte flipped"))
    with pytest.raises(InputError, match=r"damaged PNG \(its IDAT chunk fails its CRC\)"):
        read_depth(path, scale=1000)
    path.write_bytes(data[: data.rindex(b"IEND") - 4])  # every chunk whole, but no IEND
    with pytest.raises(InputError, match="ends before its IEND chunk"):
        read_depth(path, scale=1000)
    path.write_bytes(data)
    assert read_depth(path, scale=1000).shape == (480, 640)
