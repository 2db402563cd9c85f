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
  long) becomes :class:`~vcnav_perception._shared.errors.InputError` naming the path, which the CLI
  reports in one line with exit code 2. :func:`check_output_dir` finds most of them before a
  long run starts.
* Names: :func:`check_name` keeps names that become file or folder names (a scenario's
  ``name``) to safe characters, so no name can point outside the output folder.
* Folders (:class:`OutputFolder`): every command's output folder. It is checked once
  (:func:`check_output_dir`), and every path a command writes, appends to or deletes in it
  goes through :meth:`OutputFolder.path`: relative, without ``..``, and with no symbolic
  link at any depth below the folder (a planted ``out/overlays -> ../victim`` is refused,
  never followed). Appends open with ``O_NOFOLLOW``; a cleanup deletes only names the run
  recorded, each checked the same way. The folder itself may be a link the user chose.
  A concurrent process that swaps a checked folder for a link between the check and the
  write is not defended against (the check runs once per path, not per system call).
* Owners (:meth:`OutputFolder.claim`): every command that writes into ``--out`` records
  which command made the folder (:data:`MADE_BY`, ``{"command": "accuracy"}``) and refuses
  a folder another command made, before any work; re-running the same command into its own
  folder behaves as it always did (its own resume and overwrite rules), and ``--overwrite``,
  where a command has it, takes the folder over. A folder written before these markers
  existed is recognised by its files (:data:`OUTPUT_SIGNATURES`).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, TypeVar

from .errors import InputError, shown

__all__ = [
    "MADE_BY",
    "NAME_PATTERN",
    "OUTPUT_SIGNATURES",
    "OutputFolder",
    "PendingOutput",
    "PublishedOnExit",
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


#: The marker file of an output folder: ``{"command": NAME}``, the ``vcnav`` command that
#: made it (:meth:`OutputFolder.claim`).
MADE_BY = ".vcnav-made-by.json"

#: How a folder written without a :data:`MADE_BY` marker (by an older version, or a
#: pipeline's job folder) is recognised: the commands that write it and the files any one of
#: which marks it, first match first (a sequence run's folder also holds a ``summary.json``).
OUTPUT_SIGNATURES: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = (
    (("montecarlo",), ("run.json", "episodes.jsonl")),
    (("sequence",), ("frames.csv", ".run.json", "scans.npz")),
    (("accuracy",), ("accuracy.csv", "accuracy.json")),
    (("compare", "demo", "run"), ("runs.jsonl", "comparison.csv")),
    (("simulate --record",), ("depth.txt", "groundtruth.txt")),
    (("simulate",), ("trajectory.csv", "summary.json")),
)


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
        if folder.is_symlink() and not folder.exists():
            raise InputError("is a symbolic link to nothing (dangling), not a folder",
                             file=folder) from exc  # fmt: skip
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


_Writer = TypeVar("_Writer", bound="PublishedOnExit")


class PublishedOnExit:
    """A writer used as a context manager: :meth:`close` (publish what was written) when
    the block ends cleanly, :meth:`abort` (drop the unfinished file) when an exception
    leaves it. Subclasses define both."""

    def close(self) -> object:
        raise NotImplementedError

    def abort(self) -> None:
        raise NotImplementedError

    def __enter__(self: _Writer) -> _Writer:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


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
        :class:`~vcnav_perception._shared.errors.InputError` naming it, and the file is removed)."""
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


@contextlib.contextmanager
def _naming(field: str | None) -> Iterator[None]:
    """An :class:`InputError` about a path raised in the block also names ``field`` (the
    flag or key that gave the path)."""
    try:
        yield
    except InputError as exc:
        if field is None or exc.field is not None:
            raise
        raise InputError(exc.reason, file=exc.file, field=field) from exc


class OutputFolder:
    """A command's output folder: every path written, appended to or deleted in it is
    checked here first (see the module docstring).

    Parameters
    ----------
    root : str or Path
        The folder (created, and checked to be writable, by :func:`check_output_dir`). It may
        itself be a link the user named; nothing *below* it may be.
    field : str, optional
        The flag or key that named it (``--out``), for messages.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> top = pathlib.Path(tempfile.mkdtemp())
    >>> out = OutputFolder(top / "out")
    >>> out.path("overlays/000001.png", parents=True).relative_to(top).as_posix()
    'out/overlays/000001.png'
    >>> (top / "victim").mkdir()
    >>> (top / "out" / "other").symlink_to(top / "victim")
    >>> out.path("other/x.png")
    Traceback (most recent call last):
    ...
    vcnav_perception._shared.errors.InputError: ...other: is a symbolic link inside the output
    folder ...
    """

    def __init__(self, root: str | Path, *, field: str | None = None):
        self.field = field
        self.root = check_output_dir(root, field=field)

    def __repr__(self) -> str:
        return f"OutputFolder({str(self.root)!r})"

    def __truediv__(self, relative: str | Path) -> Path:
        return self.path(relative)

    def relative(self, name: str | Path, *, field: str | None = None) -> Path:
        """``name`` as a path relative to the folder: a relative path without ``..`` (or an
        absolute one that lies inside the folder), else :class:`InputError` on ``field``."""
        if isinstance(name, Path):
            text = str(name)
        elif isinstance(name, str):
            text = name
        else:
            raise InputError(
                f"must be a path inside the output folder, got {shown(name)}", field=field
            )
        path = Path(text)
        if path.is_absolute():
            top = Path(os.path.realpath(self.root))
            inside = Path(os.path.normpath(path))
            for base in (Path(os.path.normpath(os.path.abspath(self.root))), top):
                if inside.is_relative_to(base) and inside != base:
                    path = inside.relative_to(base)
                    break
            else:
                raise InputError(
                    f"must be inside the output folder {self.root}, got {shown(text)}",
                    field=field,
                )
        if not text or "\x00" in text or ".." in path.parts or text.startswith("~"):
            raise InputError(
                f"must be a path inside the output folder {self.root}, got {shown(text)}",
                field=field,
            )
        if path == Path("."):
            raise InputError(f"must name a file inside {self.root}, got {shown(text)}", field=field)
        return path

    def path(self, name: str | Path, *, parents: bool = False, field: str | None = None) -> Path:
        """``root / name`` after checking that every part of it below the folder that exists
        is a real folder (the last part: anything but a link to a folder); ``parents``
        creates the missing folders on the way (each checked again once made).

        Raises
        ------
        InputError
            ``name`` leaves the folder, or a part of it is a symbolic link, a file where a
            folder should be, or cannot be created; naming that part.
        """
        relative = self.relative(name, field=field)
        with _naming(field):
            current = self.root
            for part in relative.parts[:-1]:
                current = current / part
                self._check_folder(current, create=parents)
            target = current / relative.parts[-1]
            try:
                info = os.lstat(target)
            except FileNotFoundError:
                return target
            except OSError as exc:
                raise _write_error(target, exc, "cannot use this path") from exc
            if stat.S_ISLNK(info.st_mode) and os.path.isdir(target):
                raise InputError(self._link_reason(target), file=target)
            return target

    def claim(self, command: str, *, replace: bool = False, flag: str | None = None) -> None:
        """Take the folder for ``command`` (``"accuracy"``, ``"simulate --record"``): refuse
        it when another command made it, else record ``command`` in :data:`MADE_BY`.

        A folder with no marker is another command's when it holds one of the files of
        :data:`OUTPUT_SIGNATURES`; a new, empty or otherwise unknown folder is taken. Called
        before any work, so a refusal leaves the folder as it was.

        Parameters
        ----------
        command : str
            The command (without ``vcnav``) that is about to write here.
        replace : bool
            ``--overwrite`` was given: another command's folder is taken over (said on
            stderr: the files of the other command that this one does not write stay).
        flag : str, optional
            The command's flag that replaces (``"--overwrite"``), named in the refusal;
            ``None`` when the command has none.

        Raises
        ------
        InputError
            Another command made the folder (naming the folder and that command), or the
            marker is not one vcnav wrote (naming it).
        """
        made_by, evidence = self._made_by()
        if made_by is not None and command in made_by:
            if not evidence.endswith("says so"):  # recognised by its files: marked now
                self._mark(command)
            return
        if made_by is not None:
            other = " / ".join(f"vcnav {c}" for c in made_by)
            if not replace:
                instead = "choose another --out" + (f", or {flag} to replace it" if flag else "")
                raise InputError(
                    f"was made by {other} ({evidence}); vcnav {command} writes only into a new "
                    f"folder or one it made itself: {instead}",
                    file=self.root,
                )
            import logging

            logging.getLogger("vcnav").warning(
                "%s: was made by %s; %s takes it over (the files of %s that vcnav %s does not "
                "write are left in place)", self.root, other, flag, other, command,
            )  # fmt: skip
        self._mark(command)

    def _made_by(self) -> tuple[tuple[str, ...] | None, str]:
        """The commands that made the folder (``None``: none known) and what says so (the
        marker's name, or the file that gave it away)."""
        import json

        marker = self.root / MADE_BY
        try:
            info = os.lstat(marker)
        except FileNotFoundError:
            for commands, names in OUTPUT_SIGNATURES:
                for name in names:
                    if os.path.lexists(self.root / name):
                        return commands, f"it holds {name}"
            return None, ""
        except OSError as exc:
            raise _write_error(marker, exc, "cannot read") from exc
        if not stat.S_ISREG(info.st_mode):
            raise InputError("is not a regular file (a vcnav marker is): remove it or choose "
                             "another --out", file=marker)  # fmt: skip
        try:
            data = json.loads(marker.read_bytes().decode("utf-8"))
        except (ValueError, UnicodeDecodeError, RecursionError):
            data = None
        except OSError as exc:
            raise _write_error(marker, exc, "cannot read") from exc
        command = data.get("command") if isinstance(data, dict) else None
        if not isinstance(command, str) or not command:
            raise InputError(
                'is not the marker vcnav writes ({"command": NAME}): remove it or choose '
                "another --out",
                file=marker,
            )
        return (command,), f"its {MADE_BY} says so"

    def _mark(self, command: str) -> None:
        import json

        atomic_write_text(self.path(MADE_BY), json.dumps({"command": command}) + "\n")

    def folder(self, name: str | Path, *, field: str | None = None) -> Path:
        """The sub-folder ``root / name``, created (with its parents) and checked as in
        :meth:`path`: a real folder, never a link."""
        relative = self.relative(name, field=field)
        with _naming(field):
            current = self.root
            for part in relative.parts:
                current = current / part
                self._check_folder(current, create=True)
            return current

    def _link_reason(self, path: Path) -> str:
        try:
            target = os.readlink(path)
        except OSError:
            target = "?"
        return (
            f"is a symbolic link inside the output folder (to {shown(target)}); vcnav never "
            f"writes through links below {self.root}: remove it or choose another folder"
        )

    def _check_folder(self, path: Path, *, create: bool) -> None:
        for attempt in range(2):
            try:
                info = os.lstat(path)
            except FileNotFoundError:
                if not create or attempt:
                    return
                try:
                    os.mkdir(path)
                except FileExistsError:
                    pass
                except OSError as exc:
                    raise _write_error(path, exc, "cannot create folder") from exc
                continue  # check what is there now
            except OSError as exc:
                raise _write_error(path, exc, "cannot use this path") from exc
            if stat.S_ISLNK(info.st_mode):
                raise InputError(self._link_reason(path), file=path)
            if not stat.S_ISDIR(info.st_mode):
                raise InputError("is not a folder (a folder of the output goes here)", file=path)
            return

    def open_append(self, name: str | Path, *, binary: bool = False) -> IO[Any]:
        """``name`` opened for appending (created if missing), never through a link
        (``O_NOFOLLOW``): a planted link is refused naming it."""
        return self._open(name, os.O_WRONLY | os.O_APPEND | os.O_CREAT, "ab" if binary else "a")

    def open_update(self, name: str | Path) -> IO[bytes]:
        """``name`` opened for reading and writing in place (binary; created if missing:
        records that are truncated, then appended to), never through a link."""
        return self._open(name, os.O_RDWR | os.O_CREAT, "r+b")

    def _open(self, name: str | Path, flags: int, mode: str) -> IO[Any]:
        path = self.path(name, parents=True)
        try:
            fd = os.open(path, flags | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0),
                         0o666)  # fmt: skip
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise InputError(self._link_reason(path), file=path) from exc
            raise _write_error(path, exc, "cannot open for writing") from exc
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise InputError("is not a regular file", file=path)
        if "b" in mode:
            return os.fdopen(fd, mode)
        return os.fdopen(fd, mode, encoding="utf-8", newline="")

    def unlink(self, name: str | Path, *, field: str | None = None) -> bool:
        """Delete the file ``name`` (a link there is removed itself, never its target; a
        folder is left alone). Every part of the path is checked first (:meth:`path`).
        Returns whether something was deleted."""
        path = self.path(name, field=field)
        try:
            info = os.lstat(path)
        except FileNotFoundError:
            return False
        if stat.S_ISDIR(info.st_mode):
            return False
        try:
            os.unlink(path)
        except FileNotFoundError:
            return False
        except OSError as exc:
            raise _write_error(path, exc, "cannot delete") from exc
        return True

    def remove_empty_parents(self, name: str | Path) -> None:
        """Remove the folders of ``name`` below the root that are now empty (innermost
        first; never the root, never through a link)."""
        relative = self.relative(name)
        for depth in range(len(relative.parts) - 1, 0, -1):
            folder = self.root.joinpath(*relative.parts[:depth])
            try:
                if stat.S_ISLNK(os.lstat(folder).st_mode):
                    return
                os.rmdir(folder)
            except OSError:
                return

    def files(self, name: str | Path, pattern: str) -> list[Path]:
        """The regular files (not links) in the sub-folder ``name`` whose names match the
        regular expression ``pattern`` fully; none when it does not exist. A link there is
        refused (:meth:`path`)."""
        folder = self.path(name)
        try:
            entries = list(os.scandir(folder))
        except FileNotFoundError:
            return []
        except NotADirectoryError:
            raise InputError("is not a folder", file=folder) from None
        except OSError as exc:
            raise _write_error(folder, exc, "cannot list") from exc
        regex = re.compile(pattern)
        return sorted(
            folder / e.name
            for e in entries
            if regex.fullmatch(e.name) and e.is_file(follow_symlinks=False)
        )
