"""Files: every file the project writes goes through `atomic_open` (streamed) or `write_atomic` (bytes),
which write `NAME.partial` and rename it when complete; a failed or interrupted write removes the
partial file, so no command leaves one behind, and a reader never sees a truncated file under the final
name. Names that come from data (a run's name, a sweep path) become file names only through `slug`.

No link is followed: `atomic_open` refuses a `NAME` or `NAME.partial` that is anything but a regular file
(a symbolic link, a FIFO, a folder: UnsafePath, naming it), opening the partial file with O_NOFOLLOW and
O_NONBLOCK (a FIFO cannot hang it) and renaming over `NAME` (a rename replaces, never follows);
`read_regular` reads a file the same way; `check_real_dir` says a folder is one, not a link to one."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any


def _clean(obj: Any) -> Any:
    """JSON-safe values: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


class UnsafePath(OSError):
    """A path that is not what the program reads or writes there: a symbolic link, a FIFO, a folder
    where a file goes (or a file where a folder goes). Its message names the path; nothing was followed."""

    def __init__(self, path: str | os.PathLike, what: str, wanted: str = "a regular file"):
        super().__init__(
            errno.ELOOP, f"{path} is {what}, not {wanted}: refused (nothing is read or written through it)", str(path)
        )


def _kind(mode: int) -> str:
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file"


def check_regular(path: str | os.PathLike) -> bool:
    """True if `path` is a regular file, False if nothing is there; UnsafePath if anything else is
    (a link, even to a regular file)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(mode):
        raise UnsafePath(path, _kind(mode))
    return True


def check_real_dir(path: str | os.PathLike) -> bool:
    """True if `path` is a folder (not a link to one), False if nothing is there; UnsafePath otherwise."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return False
    if not stat.S_ISDIR(mode):
        raise UnsafePath(path, _kind(mode), "a directory")
    return True


def open_regular(path: str | os.PathLike, flags: int, mode: int = 0o644) -> int:
    """os.open without following a link or blocking on a FIFO; the descriptor of a regular file, or
    UnsafePath naming what is there."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0), mode)
    except OSError as exc:
        if exc.errno not in (errno.ELOOP, errno.EMLINK, errno.EISDIR, errno.ENXIO):
            raise
        try:
            what = _kind(os.lstat(path).st_mode)
        except OSError:
            raise exc from None
        raise UnsafePath(path, what) from None
    try:
        kind = os.fstat(fd).st_mode
        if not stat.S_ISREG(kind):
            raise UnsafePath(path, _kind(kind))
    except BaseException:  # a signal included: the descriptor is not handed out, so it is closed here
        os.close(fd)
        raise
    return fd


def read_regular(path: str | os.PathLike) -> bytes:
    """A regular file's bytes, read without following a link (FileNotFoundError if there is none)."""
    with os.fdopen(open_regular(path, os.O_RDONLY), "rb") as fh:
        return fh.read()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike):
    """A binary file handle that becomes `path` when the block ends without an exception (flushed and
    fsynced, then renamed over it); on any exception, a signal's included, the partial file is removed
    and the exception goes on. A `path` or `path.partial` that is there and not a regular file is
    refused (UnsafePath) before anything is written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    check_regular(path)
    try:
        fd = open_regular(partial, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    except OSError:
        raise  # nothing opened, or what is there refused and left as it is
    except BaseException:  # a signal as the partial file was made: it is there, empty, and ours
        with contextlib.suppress(OSError):
            if check_regular(partial):
                partial.unlink()
        raise
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(partial, path)
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink()
        raise


def write_atomic(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_open(path) as fh:
        fh.write(data)
    return Path(path)


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    return write_atomic(path, (json.dumps(_clean(obj), indent=2, sort_keys=False) + "\n").encode())


SLUG_SAFE = re.compile(r"[^A-Za-z0-9\-_.=@,]+")
SLUG_MAX = 120  # characters of a slug (a file system allows 255 bytes a name)


def slug(name: str, max_len: int = SLUG_MAX) -> str:
    """`name` as one safe file or folder name: letters, digits and `-_.=@,` only, at most `max_len`
    characters. A name that is already one is itself; otherwise each run of other characters becomes
    `_`, the result is cut to length, and `-` and the first 8 hex digits of the name's SHA-256 are
    appended, so that two names that differ only where characters were dropped stay apart. It never
    starts with '.' (no `..`, no hidden file) and is never empty."""
    if SLUG_SAFE.search(name) is None and 0 < len(name) <= max_len and not name.startswith("."):
        return name
    digest = hashlib.sha256(name.encode()).hexdigest()[:8]
    body = SLUG_SAFE.sub("_", name).lstrip(".")[: max_len - 9]
    return f"{body}-{digest}" if body else digest


class OutputError(ValueError):
    """An output path that cannot take the results: named, before any work is done."""


def check_output_dir(path: str | os.PathLike, needed_bytes: float = 0.0) -> Path:
    """Make sure `path` can hold the results before the first trial runs: it is not a file, it can be
    created and written (a probe file, since permission bits do not stop root), and its file system has
    `needed_bytes` free. Raises OutputError naming the problem."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"--out {path} is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as exc:
        raise OutputError(f"--out {path} cannot be written: {exc.strerror or exc}") from None
    free = shutil.disk_usage(path).free
    if free < needed_bytes:
        raise OutputError(
            f"--out {path}: {free / 1e6:.0f} MB free, the planned output needs about {needed_bytes / 1e6:.0f} MB "
            "(use --no-mcap, fewer trials, or another disk)"
        )
    return path
