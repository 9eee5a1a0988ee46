"""Writing files safely: atomic replacement, new outputs, UTF-8 text, JSON-safe values, a lock.

Imports nothing of ours, so every part may use it. An atomic write goes to a temporary file with a
unique name in the target's own folder (so two processes writing into one folder never share
one, and ``os.replace`` stays on one file system), then replaces the target in one step. When
anything fails — a full disk, no permission, an interrupt — the temporary file is removed and
the target keeps its old content (or stays absent): no ``.tmp`` leftovers, no zero-byte outputs.
Text is always UTF-8, whatever the locale. Replacing a path that is a symbolic link replaces
the link, never what it points to; nothing here writes through a link it did not make.

:func:`new_output` builds a new file or folder (a bag) under a temporary sibling name and moves
it into place when it is complete, never over something that exists; a run killed meanwhile
leaves only its temporary sibling, which the next run on that path takes over; a second run
while the first still writes fails at once, naming the first.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import re
import shutil
import uuid
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

__all__ = [
    "FolderInUseError",
    "atomic_path",
    "json_safe",
    "lock_folder",
    "new_output",
    "open_atomic",
    "partial_path",
    "remove_stale_partials",
    "write_atomic",
]

ENCODING = "utf-8"
LOCK_NAME = ".sevnav.lock"


def json_safe(value: Any) -> Any:
    """``value`` with non-finite floats as None (JSON has no NaN or infinity), tuples as lists.

    Mappings and sequences are converted recursively; everything else is returned as is.

    Example:
        >>> json_safe({"a": float("nan"), "b": (1.0, float("inf"))})
        {'a': None, 'b': [1.0, None]}
    """
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def _parent_folder(path: Path) -> Path:
    """Create the target's folder; a file in the way is a ``NotADirectoryError`` naming it."""
    parent = path.parent
    for folder in (parent, *parent.parents):
        if folder.exists():
            if not folder.is_dir():
                raise NotADirectoryError(
                    errno.ENOTDIR, f"not a folder (cannot write {path} below it)", str(folder)
                )
            break
    parent.mkdir(parents=True, exist_ok=True)
    return parent


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A unique temporary path beside ``path``; on a clean exit it replaces ``path``.

    For writers that want a file name (``np.savez``, ``PIL.Image.save``, ``cv2.imwrite``). The
    temporary name keeps the target's suffix, so writers that pick the format from it still do.

    Example:
        >>> import tempfile, pathlib
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
        >>> with atomic_path(out) as tmp:
        ...     _ = tmp.write_text("done", encoding="utf-8")
        >>> out.read_text(encoding="utf-8"), sorted(p.name for p in out.parent.iterdir())
        ('done', ['a.txt'])
    """
    target = Path(path)
    parent = _parent_folder(target)
    try:
        tmp = _create_unique(parent, target)
    except OSError as exc:
        raise _naming(exc, target) from None
    try:
        yield tmp
        os.replace(tmp, target)
    except OSError as exc:
        raise _naming(exc, target) from None
    finally:
        tmp.unlink(missing_ok=True)


def _naming(exc: OSError, target: Path) -> OSError:
    """The error with the target as its file (a write error names none, or the temporary)."""
    if exc.errno is None or exc.filename == str(target):
        return exc
    return type(exc)(exc.errno, exc.strerror or str(exc), str(target))


def _create_unique(parent: Path, target: Path) -> Path:
    """Create an empty file with a unique name beside ``target`` (mode 0666 less the umask)."""
    for _ in range(100):
        tmp = parent / f".{target.name}.{uuid.uuid4().hex[:12]}.tmp{target.suffix}"
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(errno.EEXIST, "no unique temporary name is free", str(target))


@contextlib.contextmanager
def open_atomic(
    path: str | os.PathLike[str], mode: str = "w", *, newline: str | None = None
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` (text in UTF-8); on a clean exit it replaces ``path``.

    Args:
        path: The target file; missing folders are created.
        mode: ``"w"`` (text, UTF-8) or ``"wb"``.
        newline: As for :func:`open` (text mode only; ``""`` for the csv module).

    Raises:
        ValueError: A mode other than ``"w"`` or ``"wb"``.
        OSError: The write failed (the target is untouched, the temporary file removed).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        f: IO[Any]
        if mode == "w":
            f = open(tmp, "w", encoding=ENCODING, newline=newline)
        else:
            f = open(tmp, "wb")
        with f:
            yield f


def write_atomic(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Write ``data`` (``str`` as UTF-8) to ``path`` atomically and return the path.

    Raises:
        OSError: The write failed (full disk, permission, a file where a folder should be);
            the target keeps its old content and no temporary file is left.
    """
    with open_atomic(path, "wb") as f:
        f.write(data.encode(ENCODING) if isinstance(data, str) else data)
    return Path(path)


class FolderInUseError(OSError):
    """Another process holds the lock of an output folder (see :func:`lock_folder`)."""


@contextlib.contextmanager
def lock_folder(folder: str | os.PathLike[str], *, what: str = "sevnav run") -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` (created) while the block runs.

    The lock is ``fcntl.flock`` on ``folder/.sevnav.lock``, which holds the owner's process id
    and ``what`` (so a second run of another command names the first correctly). The owner
    removes the file when the block ends, so a finished run leaves nothing behind; a process
    that opened the file just before it went checks, once it holds the lock, that the file is
    still the one at the path, and otherwise takes the new one. The operating system releases
    the lock when the owner exits, even by ``kill -9``, so the file a killed run leaves never
    blocks a later run. Not available on Windows (the block runs unlocked there).

    Args:
        folder: The output folder.
        what: What holds the lock, for the message (``"sevnav benchmark run"``).

    Raises:
        FolderInUseError: Another process holds the lock; the message names the folder and
            the other process.
        OSError: The lock file cannot be opened (a symbolic link there is refused, never
            followed).
    """
    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    if os.name == "nt":  # pragma: no cover - Windows has no fcntl
        yield path
        return
    lock = path / LOCK_NAME
    fd = _locked_file(lock, what)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n{what}\n".encode(ENCODING), 0)
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)  # still holding the lock: no other process owns this file
        os.close(fd)  # releases the lock


def _locked_file(lock: Path, what: str, attempts: int = 20) -> int:
    """Open ``lock`` (created) and lock it; the descriptor of the file now at that path.

    Only where ``fcntl`` exists (not on Windows).

    Raises:
        FolderInUseError: Another process holds the lock.
        OSError: The file cannot be opened (a symbolic link is refused), or it kept being
            replaced under us ``attempts`` times.
    """
    import fcntl

    for _ in range(attempts):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            if lock.is_symlink():
                raise OSError(
                    exc.errno, "is a symbolic link; sevnav never writes through a link", str(lock)
                ) from None
            raise
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid, _, holder = os.pread(fd, 200, 0).decode(ENCODING, "replace").partition("\n")
            os.close(fd)
            raise FolderInUseError(
                errno.EBUSY,
                f"in use by another {holder.strip() or what} (process {pid.strip() or 'unknown'}); "
                "wait for it or use another folder",
                str(lock.parent),
            ) from None
        except BaseException:
            os.close(fd)
            raise
        try:
            current = os.stat(lock, follow_symlinks=False).st_ino
        except FileNotFoundError:
            current = None
        if current == os.fstat(fd).st_ino:
            return fd
        os.close(fd)  # its owner removed it after we opened it: take the new one
    raise OSError(errno.EAGAIN, "kept being replaced while sevnav tried to lock it", str(lock))


PARTIAL = ".partial"
"""Suffix of the temporary sibling of an output being written."""
OWNER_NAME = ".owner"
"""File in a :func:`new_output` temporary folder holding the writer's process id."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def partial_path(path: str | os.PathLike[str]) -> Path:
    """The temporary sibling this process writes ``path`` under: ``.<stem>.<pid>.partial<suffix>``.

    It keeps the suffix (writers pick the format from it); :func:`remove_stale_partials`
    recognises it.
    """
    target = Path(path)
    return target.with_name(f".{target.stem}.{os.getpid()}{PARTIAL}{target.suffix}")


def remove_stale_partials(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the :func:`partial_path` siblings of ``path`` whose process no longer runs.

    A run killed while it wrote (SIGKILL, power loss) leaves its temporary sibling; the next
    run on the same path calls this. Siblings of running processes are kept.

    Returns:
        The paths removed.
    """
    target = Path(path)
    pattern = re.compile(
        rf"\.{re.escape(target.stem)}\.(\d+){re.escape(PARTIAL)}{re.escape(target.suffix)}"
    )
    removed: list[Path] = []
    if not target.parent.is_dir():
        return removed
    for sibling in target.parent.iterdir():
        match = pattern.fullmatch(sibling.name)
        if match is None or int(match[1]) == os.getpid() or _alive(int(match[1])):
            continue
        if sibling.is_dir() and not sibling.is_symlink():
            shutil.rmtree(sibling, ignore_errors=True)
        else:
            sibling.unlink(missing_ok=True)
        removed.append(sibling)
    return removed


def _link_or_rename(src: Path, target: Path) -> None:
    """Move the file ``src`` to ``target`` unless ``target`` exists (a hard link is atomic)."""
    try:
        os.link(src, target)  # fails when the target exists: never replaced
    except FileExistsError:
        raise
    except OSError as exc:  # a file system without hard links
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EXDEV, errno.EMLINK):
            raise
        os.rename(src, target)


def _exists_error(target: Path, detail: str) -> FileExistsError:
    return FileExistsError(errno.EEXIST, detail, str(target))


def _clear(folder: Path) -> None:
    for child in folder.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()


def _claim(work: Path, target: Path) -> int | None:
    """Create (or take over from a killed run) and lock the folder ``work``.

    Returns:
        The descriptor that holds the lock (``flock`` on the folder itself, released by the
        operating system however the process ends); None where there is no ``flock``.

    Raises:
        FileExistsError: Another running process holds ``work``: it is writing ``target``.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: the folder itself is the claim
        work.mkdir()
        return None
    for _ in range(5):
        with contextlib.suppress(FileExistsError):
            work.mkdir()
        fd = os.open(work, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            try:
                owner = (work / OWNER_NAME).read_text(encoding=ENCODING).strip() or "unknown"
            except OSError:
                owner = "unknown"
            raise FileExistsError(
                errno.EEXIST,
                f"is being written by another run (process {owner}); wait for it or use "
                "another name",
                str(target),
            ) from None
        try:
            ours = os.path.samestat(os.fstat(fd), os.stat(work, follow_symlinks=False))
        except FileNotFoundError:
            ours = False
        if not ours:  # removed by a run that just finished: try again
            os.close(fd)
            continue
        _clear(work)  # what a killed run left
        (work / OWNER_NAME).write_text(f"{os.getpid()}\n", encoding=ENCODING)
        return fd
    raise FileExistsError(errno.EEXIST, "is being written by another run", str(target))


@contextlib.contextmanager
def new_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A path to build a new file or folder at; on a clean exit it becomes ``path``.

    The yielded path has ``path``'s own name, inside the temporary sibling folder
    ``.<name>.partial`` (so a writer that names inner files after it, as a rosbag2 folder
    does, names them right). That folder is locked while this process writes (``flock``), so
    a second run on the same path fails at once, naming the first; a run killed meanwhile
    leaves it unlocked, and the next run takes it over and empties it. On a clean exit the
    result is moved to ``path`` in one step; on an exception it is removed.

    Example:
        >>> import tempfile, pathlib
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "bag"
        >>> with new_output(out) as tmp:
        ...     tmp.mkdir()
        ...     _ = (tmp / "metadata.yaml").write_text("done", encoding="utf-8")
        >>> sorted(p.name for p in out.parent.iterdir()), (out / "metadata.yaml").read_text()
        (['bag'], 'done')

    Raises:
        FileExistsError: Something exists at ``path`` (checked first, and again at the end:
            an output that appeared meanwhile is kept, this one dropped), or another running
            process is writing it (the message names the process).
        OSError: The temporary folder cannot be made (permission, full disk).
    """
    target = Path(path)
    if target.exists() or target.is_symlink():
        raise _exists_error(target, "exists already; never overwritten")
    _parent_folder(target)
    work = target.with_name(f".{target.name}{PARTIAL}")
    try:
        fd = _claim(work, target)
    except FileExistsError:
        raise
    except OSError as exc:
        raise _naming(exc, target) from None
    inner = work / target.name
    try:
        yield inner
        if target.exists() or target.is_symlink():
            raise _exists_error(target, "was created by another run meanwhile; not replaced")
        if inner.is_dir():
            os.rename(inner, target)  # fails on a non-empty folder: never merged
        else:
            _link_or_rename(inner, target)
    except FileExistsError as exc:
        raise _exists_error(target, "was created by another run meanwhile; not replaced") from exc
    except OSError as exc:
        if exc.errno == errno.ENOTEMPTY:
            raise _exists_error(target, "was created by another run meanwhile") from exc
        raise _naming(exc, target) from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
        if fd is not None:
            os.close(fd)  # releases the lock
