"""azeec's on-disk cache: work that depends only on its inputs' text (the parsed
templates, the morph set, the profiles, the built-in bust's plan, the grammars' LALR tables),
done once and read back on later runs. docs/cache.md says where it lives and how to clear it.

One key scheme (`entry`): a kind, then every input as a (label, text) pair, hashed with
azeec's version, the Python version and azeec's own source, so a stale entry is never used;
any failure to read or write just means no cache. Set AZEEC_NO_CACHE=1 to turn it off,
AZEEC_CACHE_DIR to move it.

Entries are pickles, and loading a pickle can run code: every entry carries a keyed
BLAKE2b tag (BLAKE2's own MAC) under a per-user key (`key`, 0600, in the 0700 folder, made on first
use), and an entry whose tag does not verify is never unpickled. A folder or key
that others could write to, or that is not the user's own, turns the cache off."""
from __future__ import annotations

import functools
import os
import pickle
import stat
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

try:   # hashlib's BLAKE2b and hmac's compare_digest, without hashlib (which hmac imports): it loads
    # OpenSSL's libcrypto, 2 ms of every start (-X importtime: hashlib 3.8 ms, its _hashlib 3.3 ms)
    from _blake2 import blake2b
    from _operator import _compare_digest as compare_digest
except ImportError:   # a Python that has them elsewhere
    from hashlib import blake2b
    from hmac import compare_digest

from azeec import __version__
from azeec.base.output import new_temporary

T = TypeVar("T")


def folder() -> Path | None:
    if os.environ.get("AZEEC_NO_CACHE"):
        return None
    if os.environ.get("AZEEC_CACHE_DIR"):
        return Path(os.environ["AZEEC_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "azeec"


@functools.cache
def _code_stamp() -> bytes:
    return code_stamp(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def code_stamp(package: str) -> bytes:
    """azeec's own source, so that a changed class definition never meets an old pickle:
    each .py file's path, size and modification time (ns), the test Python itself applies
    to decide that a module's bytecode is current; an edit in an editable install changes
    it. (Hashing every file's text instead cost each cached start 2.1 ms.)"""
    found = []
    folders = [package]
    while folders:
        with os.scandir(folders.pop()) as entries:
            for item in entries:
                if item.is_dir(follow_symlinks=False):
                    if item.name != "__pycache__":
                        folders.append(item.path)
                elif item.name.endswith(".py"):
                    info = item.stat()
                    found.append(f"{item.path[len(package):]}\0{info.st_size}\0{info.st_mtime_ns}")
    return blake2b("\n".join(sorted(found)).encode("utf-8", "surrogateescape"), digest_size=32).digest()


Inputs = Iterable[tuple[str, str]]     # (label, text): what an entry was made from


def entry(kind: str, inputs: Inputs) -> str:
    """An entry's name: its kind, and a hash of everything it was made from. Each label and
    text is length-prefixed, so no two different input lists hash alike."""
    digest = blake2b(f"{__version__}\0{sys.version_info[:2]}\0{kind}".encode(), digest_size=16)
    digest.update(_code_stamp())
    for label, text in inputs:
        for part in (label.encode("utf-8"), text.encode("utf-8")):
            digest.update(len(part).to_bytes(8, "little"))
            digest.update(part)
    return f"{kind}-{digest.hexdigest()}"


def cached(kind: str, inputs: Inputs, build: Callable[[], T], of_type: type) -> T:
    """`build()`, or what it returned on an earlier run from the same inputs."""
    name = entry(kind, inputs)
    found = load(name)
    if isinstance(found, of_type):
        return found
    value = build()
    store(name, value)
    return value


TAG = 32
MAX_ENTRY_BYTES = 64 * 1024 * 1024
KEPT_PER_KIND = 4          # entries of one kind kept, the last written


def _private(where: Path, create: bool) -> bytes | None:
    """The per-user key, if the folder and the key are this user's alone (made if asked)."""
    try:
        if create:
            where.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = os.lstat(where)
        if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.geteuid() or info.st_mode & 0o022:
            return None
        path = where / "key"
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
        except FileNotFoundError:
            if not create:
                return None
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
            with os.fdopen(fd, "wb") as handle:
                handle.write(os.urandom(32))
            fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
        with os.fdopen(fd, "rb") as handle:
            info = os.fstat(handle.fileno())
            if not stat.S_ISREG(info.st_mode) or info.st_uid != os.geteuid() or info.st_mode & 0o077:
                return None
            secret = handle.read(64)
        return secret if len(secret) == 32 else None
    except OSError:
        return None


def _tag(secret: bytes, name: str, body: bytes) -> bytes:
    return blake2b(name.encode("utf-8") + b"\0" + body, key=secret, digest_size=TAG).digest()


def load(name: str):
    """The entry's value, if this user's azeec wrote it (its tag verifies); else None."""
    where = folder()
    if where is None:
        return None
    secret = _private(where, create=False)
    if secret is None:
        return None
    try:
        fd = os.open(where / f"{name}.pickle", os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as handle:
            if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
                return None
            raw = handle.read(MAX_ENTRY_BYTES + TAG + 1)
        tag, body = raw[:TAG], raw[TAG:]
        if len(body) > MAX_ENTRY_BYTES or not compare_digest(tag, _tag(secret, name, body)):
            return None     # not written by this user's azeec: never unpickled
        return pickle.loads(body)
    except Exception:
        return None


def store(name: str, value) -> None:
    """Write the entry whole (a temporary file, then a rename), tagged; drop older ones of its kind."""
    where = folder()
    if where is None:
        return
    tmp = None
    try:
        secret = _private(where, create=True)
        if secret is None:
            return
        body = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        if len(body) > MAX_ENTRY_BYTES:
            return
        fd, tmp = new_temporary(where)
        with os.fdopen(fd, "wb") as handle:
            handle.write(_tag(secret, name, body))
            handle.write(body)
        os.replace(tmp, where / f"{name}.pickle")
        _prune(where, name)
    except Exception:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except Exception:
                pass


def update(name: str, merge: Callable[[object], object]) -> None:
    """store(name, merge(load(name))), one process at a time: under an advisory lock on the
    folder's `lock` file, so that the workers of a `-j` run, each adding to one entry, do not
    drop each other's additions."""
    where = folder()
    if where is None or _private(where, create=True) is None:
        return
    try:
        fd = os.open(where / "lock", os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
    except OSError:
        return
    try:
        import fcntl   # lazy: only a run that adds to an entry locks (-X importtime: 0.7 ms of every start)
        fcntl.flock(fd, fcntl.LOCK_EX)
        store(name, merge(load(name)))
    except (ImportError, OSError):   # no advisory locks here: as store, nothing is written
        pass
    finally:
        os.close(fd)


def _prune(where: Path, name: str) -> None:
    """Remove the entries of the same kind written before the KEPT_PER_KIND last (and every
    grammar table in lark's own files, as azeec 0.2.0 kept them). More than one: two
    avatars, two Pythons or two checkouts used in turn would otherwise each rebuild, on every
    run, the entry the other's run replaced."""
    kind = name.rsplit("-", 1)[0]

    def of_kind(suffix: str) -> list[Path]:
        return [old for old in where.glob(f"{kind}-*{suffix}")
                if old.name != f"{name}{suffix}" and old.name[len(kind) + 1:-len(suffix)].isalnum()]
    written = []
    for old in of_kind(".pickle"):
        try:
            written.append((old.stat().st_mtime_ns, old.name, old))
        except OSError:
            pass
    written.sort(reverse=True)
    for old in [old for _, _, old in written[KEPT_PER_KIND - 1:]] + of_kind(".lark"):
        try:
            old.unlink()
        except OSError:
            pass
