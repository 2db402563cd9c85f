"""Every file the package writes goes through here.

* Atomic: a file is written to a unique temporary name in its destination folder
  (:func:`tempfile.mkstemp`, so concurrent runs never share one), flushed, given the usual
  permissions (``0666 & ~umask``), then renamed over the destination with :func:`os.replace`.
  A reader, an interrupted job or a second run writing the same folder never sees half a
  file, and nothing is ever opened *through* a symbolic link: the rename replaces a link
  planted at the destination instead of writing to its target.
* Streams (:func:`open_stream`, for files that grow while a run goes on) are made the same
  way and renamed into place when opened, so they are visible from the first line.
  A :class:`PendingOutput` is a temporary file kept open across many calls (a video being
  encoded) and published (renamed into place) or discarded at the end.
* Errors: an :class:`OSError` while writing (a full disk, a read-only folder, a name too
  long) becomes :class:`~vcnav_perception.errors.InputError` naming the path, which the CLI
  reports in one line with exit code 2. :func:`check_output_dir` finds most of them before a
  long run starts.
* Names: :func:`check_name` keeps names that become file or folder names (a scenario's
  ``name``) to safe characters, so no name can point outside the output folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from .errors import InputError, shown

__all__ = [
    "NAME_PATTERN",
    "PendingOutput",
    "TextStream",
    "atomic_output",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_name",
    "check_output_dir",
    "check_relative_dir",
    "open_stream",
]

#: A name used as a file or folder name: 1-64 letters, digits, ``-``, ``_``, ``.`` or
#: ``+``, starting with a letter or digit (so never ``..``, never a path, never hidden).
NAME_PATTERN = re.compile(r"[^\W_][\w.+-]{0,63}")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_error(path: Path, exc: OSError, doing: str = "cannot write") -> InputError:
    return InputError(f"{doing} ({exc.strerror or exc})", file=path)


def _make_dir(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:
        raise InputError("is not a folder", file=folder) from exc
    except OSError as exc:
        raise _write_error(folder, exc, "cannot create folder") from exc


def _temporary(path: Path, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new, unique file beside ``path`` (its folder created if needed): (fd, name)."""
    _make_dir(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:80]}.", suffix=suffix, dir=path.parent)
    except OSError as exc:
        raise _write_error(path, exc) from exc
    return fd, Path(tmp)


def _publish(tmp: Path, path: Path) -> None:
    """Normal permissions, then rename ``tmp`` over ``path`` (never through a link)."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


@contextlib.contextmanager
def _removed_on_error(tmp: Path, path: Path) -> Iterator[None]:
    """Remove ``tmp`` if the block fails; an :class:`OSError` becomes an :class:`InputError`
    naming ``path``."""
    try:
        yield
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise _write_error(path, exc) from exc
        raise


class PendingOutput:
    """A file being written under a temporary name beside ``path`` (see the module
    docstring), for writers that keep a file open across many calls (a video):
    :meth:`publish` renames it over ``path``, :meth:`discard` removes it. The temporary
    name ends in ``path``'s suffix, so writers that pick a format by suffix still do.

    Attributes
    ----------
    path : Path
        The destination.
    tmp : Path
        Where to write until :meth:`publish`.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        fd, self.tmp = _temporary(self.path, suffix=f".tmp{self.path.suffix}")
        os.close(fd)
        self._open = True

    def publish(self) -> Path:
        """Rename the temporary file over :attr:`path` (an :class:`OSError` becomes an
        :class:`~vcnav_perception.errors.InputError` naming it, and the file is removed)."""
        if not self._open:
            raise RuntimeError(f"{self.path} is already published or discarded")
        self._open = False
        with _removed_on_error(self.tmp, self.path):
            _publish(self.tmp, self.path)
        return self.path

    def discard(self) -> None:
        """Remove the temporary file (nothing is written to :attr:`path`)."""
        self._open = False
        self.tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """A temporary path to write ``path`` through, for writers that want a file name
    (matplotlib, OpenCV, Pillow); renamed over ``path`` when the block ends without error,
    removed otherwise. The temporary name ends in ``path``'s suffix, so writers that pick
    a format by suffix still do.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "note.txt"
    >>> with atomic_output(target) as tmp:
    ...     _ = tmp.write_text("hello")
    >>> target.read_text()
    'hello'
    """
    pending = PendingOutput(path)
    with _removed_on_error(pending.tmp, pending.path):
        yield pending.tmp
    pending.publish()


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring)."""
    path = Path(path)
    fd, tmp = _temporary(path)
    with _removed_on_error(tmp, path):
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        _publish(tmp, path)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


class TextStream:
    """A text file being appended to (see :func:`open_stream`): every :meth:`write` is
    flushed, and write errors name the path."""

    def __init__(self, fh: IO[str], path: Path):
        self._fh = fh
        self.path = path

    def write(self, text: str) -> None:
        try:
            self._fh.write(text)
            self._fh.flush()
        except OSError as exc:
            raise _write_error(self.path, exc) from exc

    def close(self) -> None:
        try:
            self._fh.close()
        except OSError as exc:
            raise _write_error(self.path, exc) from exc

    def __enter__(self) -> TextStream:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def open_stream(path: str | Path) -> TextStream:
    """A new, empty text file at ``path`` for appending lines as a run goes. Made under a
    unique name and renamed over ``path`` at once: an existing file or link there is
    replaced, never written through."""
    path = Path(path)
    fd, tmp = _temporary(path)
    fh = os.fdopen(fd, "w", encoding="utf-8")
    try:
        with _removed_on_error(tmp, path):
            _publish(tmp, path)
    except BaseException:
        fh.close()
        raise
    return TextStream(fh, path)


def check_output_dir(path: str | Path, *, field: str | None = None) -> Path:
    """Create the output folder ``path`` (and its parents) and check that a file can be
    written in it, before any long work starts.

    Raises
    ------
    InputError
        ``path`` is a file, cannot be created (read-only, name too long, ...) or is not
        writable, naming ``path`` (and ``field``, e.g. ``--out``).
    """
    folder = Path(path)
    try:
        _make_dir(folder)
        fd, tmp = tempfile.mkstemp(prefix=".vcnav-write-test.", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except InputError as exc:
        raise InputError(exc.reason, file=folder, field=field) from exc
    except OSError as exc:
        raise InputError(
            f"cannot write in this folder ({exc.strerror or exc})", file=folder, field=field
        ) from exc
    return folder


def check_name(name: str, *, field: str = "name", file: str | Path | None = None) -> str:
    """``name`` if it matches :data:`NAME_PATTERN` (it is used as a file or folder name),
    else :class:`InputError` on ``field``."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise InputError(
            "must be 1-64 letters, digits, '-', '_', '.' or '+', starting with a letter or "
            f"digit (it names output folders), got {shown(name)}",
            file=file,
            field=field,
        )
    return name


def check_relative_dir(text: str, *, field: str, file: str | Path | None = None) -> Path:
    """A relative folder path that stays inside the folder it is relative to (no ``..``,
    not absolute), else :class:`InputError` on ``field``."""
    path = Path(text)
    if not text or path.is_absolute() or ".." in path.parts or text.startswith("~"):
        raise InputError(
            f"must be a relative folder inside the output folder, got {shown(text)}",
            file=file,
            field=field,
        )
    return path
