"""A small on-disk cache for work that depends only on shipped data (the
parsed templates). Keys hash the exact inputs and azeec's version, so a stale
entry is never used; any failure to read or write just means no cache.
Set AZEEC_NO_CACHE=1 to turn it off, AZEEC_CACHE_DIR to move it.

Entries are pickles, and loading a pickle can run code: every entry carries an
HMAC-SHA256 under a per-user key (`key`, 0600, in the 0700 folder, made on first
use), and an entry whose tag does not verify is never unpickled. A folder or key
that others could write to, or that is not the user's own, turns the cache off."""
from __future__ import annotations

import functools
import hashlib
import hmac
import os
import pickle
import stat
import sys
import tempfile
from pathlib import Path

from azeec import __version__


def folder() -> Path | None:
    if os.environ.get("AZEEC_NO_CACHE"):
        return None
    if os.environ.get("AZEEC_CACHE_DIR"):
        return Path(os.environ["AZEEC_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "azeec"


@functools.cache
def _code_stamp() -> bytes:
    """azeec's own source: a changed class definition must not meet an old pickle."""
    digest = hashlib.sha256()
    package = Path(__file__).parent.parent
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.digest()


def key(kind: str, *parts: str) -> str:
    digest = hashlib.sha256(f"{__version__}\0{sys.version_info[:2]}\0{kind}".encode())
    digest.update(_code_stamp())
    for part in parts:
        digest.update(part.encode("utf-8"))
        digest.update(b"\0")
    return f"{kind}-{digest.hexdigest()[:32]}"


TAG = hashlib.sha256().digest_size
MAX_ENTRY_BYTES = 64 * 1024 * 1024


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


def private_folder() -> Path | None:
    """The cache folder, made 0700 if need be, if it is this user's alone; else None."""
    where = folder()
    return where if where is not None and _private(where, create=True) is not None else None


def _tag(secret: bytes, name: str, body: bytes) -> bytes:
    return hmac.new(secret, name.encode("utf-8") + b"\0" + body, hashlib.sha256).digest()


def load(name: str):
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
        if len(body) > MAX_ENTRY_BYTES or not hmac.compare_digest(tag, _tag(secret, name, body)):
            return None     # not written by this user's azeec: never unpickled
        return pickle.loads(body)
    except Exception:
        return None


def store(name: str, value) -> None:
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
        fd, tmp = tempfile.mkstemp(dir=where, suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            handle.write(_tag(secret, name, body))
            handle.write(body)
        os.replace(tmp, where / f"{name}.pickle")
        prune(name, ".pickle")
    except Exception:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except Exception:
                pass


def prune(name: str, suffix: str) -> None:
    """Remove older entries of the same kind: the cache keeps one of each."""
    where = folder()
    kind = name.rsplit("-", 1)[0]
    if where is None:
        return
    for old in where.glob(f"{kind}-*{suffix}"):
        if old.name != f"{name}{suffix}" and old.name[len(kind) + 1:-len(suffix)].isalnum():
            try:
                old.unlink()
            except OSError:
                pass
