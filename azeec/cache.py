"""A small on-disk cache for work that depends only on shipped data (the
parsed templates). Keys hash the exact inputs and azeec's version, so a stale
entry is never used; any failure to read or write just means no cache.
Set AZEEC_NO_CACHE=1 to turn it off, AZEEC_CACHE_DIR to move it."""
from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
import tempfile
from pathlib import Path

from . import __version__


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
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.digest()


def key(kind: str, *parts: str) -> str:
    digest = hashlib.sha256(f"{__version__}\0{sys.version_info[:2]}\0{kind}".encode())
    digest.update(_code_stamp())
    for part in parts:
        digest.update(part.encode("utf-8"))
        digest.update(b"\0")
    return f"{kind}-{digest.hexdigest()[:32]}"


def load(name: str):
    where = folder()
    if where is None:
        return None
    try:
        with open(where / f"{name}.pickle", "rb") as handle:
            return pickle.load(handle)
    except Exception:
        return None


def store(name: str, value) -> None:
    where = folder()
    if where is None:
        return
    try:
        where.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=where, suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            pickle.dump(value, handle, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, where / f"{name}.pickle")
        prune(name, ".pickle")
    except Exception:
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
