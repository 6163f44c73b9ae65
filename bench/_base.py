"""The base checkout that bench/same_bytes.py and bench/paired.py hold the working tree to:
a given folder, or a temporary `git worktree` of the base commit, removed afterwards
(also when the run is stopped with SIGTERM). Standard library only: these scripts drive
azeec through its command line, so they work across any restructure of the package."""
from __future__ import annotations

import contextlib
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def base_checkout(root: Path, rev: str, base_dir: Path | None, prefix: str, keep: bool) -> Iterator[tuple[Path, Path]]:
    """(the base's folder, a work folder), both gone afterwards unless `keep`."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))     # killed: still remove the worktree
    work = Path(tempfile.mkdtemp(prefix=prefix))
    made = None
    try:
        if base_dir:
            base = base_dir.resolve()
        else:
            made = work / "base"
            subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", "-q", str(made), rev], check=True)
            base = made
        yield base, work
    finally:
        if made is not None and not keep:
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(made)], capture_output=True)
        if keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)
