"""Result files and folders are whole or absent: every file the project
writes goes through here.

A file is written to a temporary name in its folder and renamed into place; a
run's folder is written as a hidden temporary folder and renamed into place,
so a full disk or a signal leaves the earlier result or nothing, never a mix.
Every command checks that it can create its outputs before it simulates, and
an output folder is locked against a second writer. Files and folders follow
the process's umask. JSON is strict (no NaN, no Infinity).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..errors import OutputError

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_json", "atomic_path",
           "atomic_folder", "strict_json", "json_ready", "check_output_dir", "check_output_file",
           "locked_folder", "locked_target", "remove_partials"]

PARTIAL_SUFFIX = ".partial"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class atomic_path:
    """Context manager giving a temporary path that becomes ``target`` on success."""

    def __init__(self, target, suffix: str | None = None):
        self.target = Path(target)
        self.suffix = self.target.suffix if suffix is None else suffix

    def __enter__(self) -> Path:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{self.target.name}.", suffix=f".tmp{self.suffix}",
                                    dir=self.target.parent)
        os.close(fd)
        self.tmp = Path(name)
        # mkstemp makes 0600; a result file is as readable as any other.
        os.chmod(self.tmp, 0o666 & ~_umask())
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            os.replace(self.tmp, self.target)
        else:
            self.tmp.unlink(missing_ok=True)
        return False


def atomic_write_bytes(path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def atomic_write_json(path, data, indent: int = 2) -> Path:
    """``data`` as strict JSON (:func:`strict_json`), whole or absent."""
    return atomic_write_text(path, strict_json(data, indent))


@contextlib.contextmanager
def atomic_folder(target):
    """A hidden temporary folder beside ``target`` that replaces it when the
    block ends without an exception, and is removed otherwise.

    Between the two renames that swap an earlier ``target`` out, ``target``
    is briefly absent: whole or absent, never mixed.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=PARTIAL_SUFFIX,
                                dir=target.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old",
                                        dir=target.parent))
            os.replace(target, old / target.name)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def remove_partials(folder) -> None:
    """Remove the temporary folders :func:`atomic_folder` left in ``folder``
    (a process killed while writing leaves one)."""
    folder = Path(folder)
    if folder.is_dir():
        for path in folder.glob(f".*{PARTIAL_SUFFIX}"):
            shutil.rmtree(path, ignore_errors=True)
        for path in folder.glob(".*.old"):
            shutil.rmtree(path, ignore_errors=True)


def json_ready(value):
    """``value`` as strict JSON holds it: every NaN or infinity ``None``,
    numpy values plain, tuples lists (what :func:`strict_json` writes)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def strict_json(data, indent: int = 2) -> str:
    """JSON text of ``data`` with every NaN or infinity written as ``null``
    (JSON has neither) and numpy values as plain ones: the one way the
    project writes JSON."""
    return json.dumps(json_ready(data), indent=indent, allow_nan=False)


def _writable_ancestor(path: Path, flag: str, wanted: str, shown: Path | None = None) -> None:
    """The nearest existing folder at or above ``path`` must take a new file
    (messages name ``shown``, default ``path``)."""
    ancestor = path
    path = path if shown is None else shown
    while not ancestor.exists() and ancestor != ancestor.parent:
        if ancestor.is_symlink():  # a dangling link
            raise OutputError(f"{flag} = {str(path)!r}: {ancestor} is a broken link")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{flag} = {str(path)!r}: {ancestor} exists and is not a folder; "
                          f"{wanted}")
    try:
        fd, probe = tempfile.mkstemp(prefix=".hpm-write-check.", dir=ancestor)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f"{flag} = {str(path)!r}: cannot create files in {ancestor} "
                          f"({err.strerror})") from None


def check_output_dir(path, flag: str = "--out", *, replaceable: tuple[str, ...] | None = None
                     ) -> Path:
    """Check, creating nothing, that folder ``path`` can be made or written.

    Parameters
    ----------
    path
        The output folder.
    flag
        The option that named it, for messages.
    replaceable
        When given, the folder will be replaced whole: an existing one may
        hold only these names (an earlier result), never other files.

    Raises
    ------
    OutputError
        Naming the path and the reason.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{flag} = {str(path)!r}: exists and is not a folder")
    if replaceable is not None and path.is_dir():
        if path.resolve() in (Path.cwd().resolve(), Path.home().resolve(), Path("/")):
            raise OutputError(f"{flag} = {str(path)!r}: would replace this folder; give a "
                              "folder of its own")
        foreign = sorted(p.name for p in path.iterdir() if p.name not in replaceable)
        if foreign:
            raise OutputError(f"{flag} = {str(path)!r}: holds files that are not a run's "
                              f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); "
                              "choose a new or empty folder")
    _writable_ancestor(path, flag, "give a folder")
    if path.is_dir() and replaceable is not None:
        _writable_ancestor(path.parent, flag, "give a folder", shown=path)
    return path


def check_output_file(path, flag: str = "--out") -> Path:
    """Check, creating nothing, that file ``path`` can be written."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{flag} = {str(path)!r}: is a folder; give a file name")
    _writable_ancestor(path.parent, flag, "give a file in a folder", shown=path)
    return path


def _busy(flag: str, path: Path) -> OutputError:
    return OutputError(f"{flag} = {str(path)!r}: another hpm command is writing to this "
                       "folder; wait for it to end or choose another")


def _flock(fd: int, flag: str, path: Path) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise _busy(flag, path) from None
        raise


@contextlib.contextmanager
def locked_target(target, flag: str = "--out"):
    """Hold an exclusive lock on ``target``, a folder that is written whole
    and renamed into place (:func:`atomic_folder`, so its own inode cannot
    hold the lock), while the block runs: ``flock`` on a hidden file beside
    it, removed at the end (one a killed process leaves is taken over). A
    second writer gets :class:`OutputError` at once."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    lock = target.parent / f".{target.name}.lock"
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        try:
            _flock(fd, flag, target)
            # Held, unless its holder removed the file between our open and flock.
            if os.path.exists(lock) and os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)
    try:
        yield target
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)


@contextlib.contextmanager
def locked_folder(folder, flag: str = "--out"):
    """Hold an exclusive lock on ``folder`` (made if absent) while the block
    runs; a second writer gets :class:`OutputError` at once. The lock is the
    folder's own (``flock`` on it): it leaves no file behind and ends with
    the process."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        _flock(fd, flag, folder)
        yield folder
    finally:
        os.close(fd)
