"""Write an output file whole or not at all.

A regular output (or a new one) is written to a short-named temporary file
beside it, synced, then renamed over it: it keeps an existing file's mode, and
a new one follows the umask. What is not a regular file (a device such as
/dev/null, a FIFO, a terminal) is never renamed over: it is written in place,
or refused (a FIFO nobody reads, a socket, a folder). A signal that ends the
process removes every temporary file first (`cleanup`, called by the CLI's
signal handlers).
"""
from __future__ import annotations

import errno
import os
import signal
import stat
import threading
from collections.abc import Iterable
from contextlib import contextmanager
from pathlib import Path

from azeec.base.resources import installed_roots

_LOCK = threading.RLock()
_LIVE: set[str] = set()       # temporary files not yet renamed or removed
_ABORTED = False
_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


def names_folder(given: str) -> bool:
    """Whether an output option names a folder: one that exists, or any path ending in /."""
    return given.endswith(("/", os.sep)) or Path(given).is_dir()


def output_path(given: str | None, source: Path, suffix: str) -> Path:
    """`-o FILE`: FILE. `-o DIR` (an existing folder, or ending in /): DIR/<source stem><suffix>.
    No -o: the source's name with the suffix."""
    stem = source.stem or "out"          # `azeec compile /` fails later, on reading
    if given is None:
        return source.parent / (stem + suffix) if source.name else Path(stem + suffix)
    if names_folder(given):
        return Path(given) / (stem + suffix)
    return Path(given)


def folder_problem(target: Path) -> str | None:
    """Why the folder an output goes in cannot take it, if it cannot. azeec creates no
    folder: a mistyped one is an error rather than a new tree."""
    folder = target.parent
    if folder.is_dir():
        return None
    if folder.exists():
        return f"{folder} is not a folder"
    return f"the folder {folder}{os.sep} does not exist"


def same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (b.exists() and os.path.samefile(a, b))
    except (OSError, RuntimeError, ValueError):
        return False


def refusal(outputs: list[Path], inputs: list[Path], read: dict[tuple[int, int], str] | None = None) -> str | None:
    """Why these outputs must not be written (E303), or None: an output that is an
    input (named, or any file the compile read: `read` holds their device and
    inode), two outputs that are one file, or an output inside azeec's own data."""
    for i, target in enumerate(outputs):
        for other in outputs[:i]:
            if same_file(other, target) or os.path.abspath(other) == os.path.abspath(target):
                return f"refusing to write two outputs to one file: {target}"
        for p in inputs:
            if same_file(p, target):
                return f"refusing to write over an input file: {target}"
        try:
            info = os.stat(target)
            if read and (info.st_dev, info.st_ino) in read:
                return f"refusing to write over an input file: {target} (read as {read[info.st_dev, info.st_ino]})"
        except (OSError, ValueError):
            pass
        try:
            where = Path(target).resolve()
            if any(where.is_relative_to(root) for root in installed_roots()):
                return f"refusing to write into azeec's own installed files: {target}"
        except (OSError, RuntimeError, ValueError):
            pass
    return None


Data = bytes | Iterable[bytes]
"""An output's bytes: one bytes-like object, or the pieces of one written in order (a .glb
written piece by piece, gltf.container.GlbFile)."""


def new_temporary(folder: str | Path, prefix: str = ".azeec-", suffix: str = ".tmp") -> tuple[int, str]:
    """A new file of this user's (0600) in folder, opened for writing, and its absolute path, as
    tempfile.mkstemp makes one; without tempfile and random, 0.8 ms of a one-sign compile."""
    folder = os.path.abspath(folder)
    for _ in range(100):
        path = os.path.join(folder, f"{prefix}{os.urandom(6).hex()}{suffix}")
        try:
            return os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600), path
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary file name", folder)


def _pieces(data: Data):
    return (data,) if isinstance(data, (bytes, bytearray, memoryview)) else data


def write_atomic(path: Path, data: Data) -> None:
    write_all_atomic([(path, data)])


def write_all_atomic(outputs: list[tuple[Path, Data]]) -> None:
    """Several outputs (a .glb and its score) whole or not at all: every regular
    one is staged in a temporary file first, then the in-place ones are written,
    then the staged ones renamed over their targets."""
    plans = [(Path(path), data, _target(Path(path))) for path, data in outputs]
    staged: list[tuple[str, Path, Path]] = []
    try:
        for path, data, (target, existing) in plans:
            if existing is None or stat.S_ISREG(existing.st_mode):
                staged.append((_stage(path, target, data, existing), target, path))
        for path, data, (target, existing) in plans:
            if existing is not None and not stat.S_ISREG(existing.st_mode):
                _write_in_place(path, data)
        with _guard():
            for tmp, target, path in staged:
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise OSError(exc.errno, exc.strerror, str(path)) from None
                _LIVE.discard(tmp)
    finally:
        with _guard():
            for tmp, _, _ in staged:
                if tmp in _LIVE:
                    _remove(tmp)


def cleanup() -> None:
    """Remove every temporary file still staged (a signal is ending the process);
    no file is staged after this."""
    global _ABORTED
    with _LOCK:
        _ABORTED = True
        for tmp in list(_LIVE):
            _remove(tmp)


def _target(path: Path) -> tuple[Path, os.stat_result | None]:
    """Where the bytes go, and what is there now. A symbolic link is followed:
    the file it names is replaced, not the link (/dev/stdout stays a link)."""
    if str(path).endswith(("/", os.sep)):
        raise OSError(errno.EISDIR, "it names a folder", str(path))
    try:
        existing = os.stat(path)
    except FileNotFoundError:
        existing = None
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    if existing is not None and stat.S_ISDIR(existing.st_mode):
        raise OSError(errno.EISDIR, "it is a folder", str(path))
    target = path
    if os.path.islink(path):
        target = Path(os.path.realpath(path))
    return target, existing


def _stage(path: Path, target: Path, data: Data, existing: os.stat_result | None) -> str:
    folder = target.parent if str(target.parent) else Path(".")
    with _guard():
        if _ABORTED:
            raise OSError(errno.EINTR, "interrupted", str(path))
        try:   # a short name: the target's own name may be 255 bytes already
            fd, tmp = new_temporary(folder)
        except OSError as exc:   # name the output, not the temporary file
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        _LIVE.add(tmp)
    try:
        with os.fdopen(fd, "wb") as handle:
            if existing is not None:
                os.fchmod(handle.fileno(), stat.S_IMODE(existing.st_mode))
                if os.geteuid() == 0:
                    try:
                        os.fchown(handle.fileno(), existing.st_uid, existing.st_gid)
                    except OSError:
                        pass
            else:
                os.fchmod(handle.fileno(), 0o666 & ~_umask())
            for piece in _pieces(data):
                handle.write(piece)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as exc:
        with _guard():
            _remove(tmp)
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    except BaseException:
        with _guard():
            _remove(tmp)
        raise
    return tmp


def _write_in_place(path: Path, data: Data) -> None:
    """A device or FIFO: written as it is, never replaced. Opened without blocking
    (a FIFO nobody reads is refused, not waited for)."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        why = "nobody reads it" if exc.errno == errno.ENXIO else exc.strerror
        raise OSError(exc.errno, why, str(path)) from None
    try:
        if stat.S_ISSOCK(os.fstat(fd).st_mode):
            raise OSError(errno.EINVAL, "it is a socket", str(path))
        os.set_blocking(fd, True)
        for piece in _pieces(data):
            view = memoryview(piece).cast("B")
            while view:
                view = view[os.write(fd, view):]
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    finally:
        os.close(fd)


def _umask() -> int:
    try:   # Linux states it without changing it
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    with _LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def _remove(tmp: str) -> None:
    _LIVE.discard(tmp)
    try:
        os.unlink(tmp)
    except OSError:
        pass


@contextmanager
def _guard():
    """The staged set changes under the lock, with the ending signals held off in
    the main thread (where Python runs their handlers)."""
    main = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS) if main else None
    try:
        with _LOCK:
            yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
