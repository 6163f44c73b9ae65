"""Input limits, and a deep stack for the stages that recurse.

Every limit ends in a diagnostic, never a RecursionError or MemoryError
traceback; docs/diagnostics.md ("Limits") lists them with measured costs.
"""
from __future__ import annotations

import sys
import threading

MAX_FILE_BYTES = 10 * 1024 * 1024   # an .azee source, a lexicon or a template file (E008)
MAX_NESTING = 10_000                # levels of nesting in one expression (E007)
MAX_AVATAR_BYTES = 512 * 1024 * 1024  # an avatar .glb/.gltf and its buffers (E501)

# Resolve walks the syntax tree recursively, a handful of Python frames per
# level. The pipeline runs in a worker thread whose stack and recursion limit
# are sized for MAX_NESTING levels (plus the templates' own depth).
FRAMES_PER_LEVEL = 8
RECURSION_LIMIT = MAX_NESTING * FRAMES_PER_LEVEL + 10_000
STACK_BYTES = 512 * 1024 * 1024     # reserved address space; only touched pages cost memory


def run_deep(fn, *args, **kwargs):
    """fn(*args, **kwargs) in a thread with a stack deep enough for MAX_NESTING;
    its result is returned and its exception re-raised here."""
    outcome: dict[str, object] = {}

    def body():
        try:
            outcome["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # re-raised in the calling thread
            outcome["error"] = exc

    if sys.getrecursionlimit() < RECURSION_LIMIT:
        sys.setrecursionlimit(RECURSION_LIMIT)
    previous = threading.stack_size()
    try:
        threading.stack_size(STACK_BYTES)
    except (ValueError, RuntimeError):   # platform refuses: run here, the limits still hold
        return fn(*args, **kwargs)
    try:
        worker = threading.Thread(target=body, name="azeec-compile", daemon=True)
        worker.start()
    except RuntimeError:   # no address space for the stack (ulimit -v): run here
        return fn(*args, **kwargs)
    finally:
        threading.stack_size(previous)
    while worker.is_alive():
        worker.join(0.2)   # stays interruptible by Ctrl-C
    if "error" in outcome:
        raise outcome["error"]
    return outcome.get("value")


def read_text(path, what: str = "") -> str:
    """A user's text file (source, lexicon, rules), or a diagnostic:
    E301 unreadable, E302 not UTF-8 (at its line:col), E008 too large."""
    from pathlib import Path

    from .diagnostics import CompileError, Span, error

    label = f"{what} {path}" if what else str(path)
    try:
        with open(Path(path), "rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise CompileError(error("E301", f"cannot read {label}: {exc.strerror or exc}")) from None
    if len(raw) > MAX_FILE_BYTES:
        raise CompileError(error("E008", f"{label} is larger than {MAX_FILE_BYTES // (1024 * 1024)} MB",
                                 Span(str(path), 1, 1), hint="split it into several files"))
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = raw[:exc.start]
        line = before.count(b"\n") + 1
        column = len(before[before.rfind(b"\n") + 1:].decode("utf-8", "replace")) + 1
        raise CompileError(error("E302", f"{label} is not UTF-8 text (byte {exc.start})",
                                 Span(str(path), line, column), hint="save the file as UTF-8")) from None

# Each sync moves the blocks of the scores inside it, so rules that each add a
# block, nested n deep, cost n*n/2 moves (E116 beyond this budget, ~10 s).
MAX_PLACEMENTS = 1_000_000

# Times are float32 seconds in the file: up to 2**18 s (about 3 days) they keep
# a resolution finer than a 60 fps frame (1/64 s); 1e308 s would be infinite (E117).
MAX_DURATION = float(2 ** 18)
