"""Fetch the two source wheels at pinned versions, checked by sha256.

The wheels are only read as zip archives (never installed: `anny` would
pull torch).  Downloads are cached in ``~/.cache/azeec-avatar/`` (override
with ``AZEEC_AVATAR_CACHE``) so that rebuilding needs no network.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

# name -> (version, wheel file name, sha256 of the wheel)
WHEELS: dict[str, tuple[str, str, str]] = {
    "anny": (
        "0.6.2",
        "anny-0.6.2-py3-none-any.whl",
        "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2",
    ),
    "makehuman": (
        "1.3.2",
        "makehuman-1.3.2-py3-none-any.whl",
        "384f0553a66659be95ff05b7c2d2d837376062f1d525dbd8920b029c4c6fa85e",
    ),
}


def cache_dir() -> Path:
    return Path(os.environ.get("AZEEC_AVATAR_CACHE", "~/.cache/azeec-avatar")).expanduser()


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def wheel(name: str) -> Path:
    """Path of the verified wheel `name`, downloading it with pip if needed."""
    version, filename, digest = WHEELS[name]
    path = cache_dir() / filename
    if path.exists() and sha256(path) == digest:
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:",
             "--disable-pip-version-check", "-q", "-d", tmp, f"{name}=={version}"],
            check=True,
        )
        got = Path(tmp) / filename
        if not got.exists():
            raise RuntimeError(f"pip did not produce {filename}")
        if sha256(got) != digest:
            raise RuntimeError(f"sha256 mismatch for {filename}: {sha256(got)} != {digest}")
        shutil.move(str(got), path)
    return path


def main() -> None:
    for name in WHEELS:
        print(wheel(name))


if __name__ == "__main__":
    main()
