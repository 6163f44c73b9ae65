"""Input limits, and how a front end runs a compile (`run_deep`).

Every limit ends in a diagnostic, never a RecursionError or MemoryError
traceback; docs/diagnostics.md ("Limits") lists them with measured costs.
"""
from __future__ import annotations

import contextlib
import errno
import gc
import os
import stat
import sys
import threading

try:
    import resource
except ImportError:     # not on Windows: no ulimit -v to size the stack for
    resource = None

from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag

MAX_FILE_BYTES = 10 * 1024 * 1024   # an .azee source, a lexicon or a template file (E008)
MAX_NESTING = 10_000                # levels of nesting in one expression (E007)
MAX_AVATAR_BYTES = 512 * 1024 * 1024  # an avatar .glb/.gltf and its buffers and images, together (E008)
MAX_PROFILE_BYTES = 1024 * 1024     # a --profile-file or --combine TOML (E008)

# Resolve walks the syntax tree recursively, a handful of Python frames per
# level. The pipeline runs in a worker thread whose stack and recursion limit
# are sized for MAX_NESTING levels (plus the templates' own depth).
FRAMES_PER_LEVEL = 8
RECURSION_LIMIT = MAX_NESTING * FRAMES_PER_LEVEL + 10_000
STACK_BYTES = 512 * 1024 * 1024     # reserved address space; only touched pages cost memory
# What a compile maps besides that stack (numpy, lark, the avatar: 180 MB for one sign).
# Under a tight ulimit -v the stack shrinks (to a quarter, a sixteenth) to leave this free.
HEADROOM_BYTES = 320 * 1024 * 1024


@contextlib.contextmanager
def collector_paused():
    """Around a front end's compile (run_deep; bench/): a compile allocates hundreds of
    thousands of small objects that reference counting frees and that form no cycles; the
    cyclic collector would only rescan them, over and over (15 % of a 10,000-rule compile).
    It is paused for the compile and resumed after, as the caller had it."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        # What the compile keeps goes straight to the oldest generation (freeze, then
        # unfreeze), so resuming the collector does not start by rescanning all of it.
        gc.freeze()
        gc.unfreeze()
        if was_enabled:
            gc.enable()


def run_deep(fn, *args, **kwargs):
    """fn(*args, **kwargs) as a front end runs a compile (the command line, the view
    server; never the library API, which leaves the interpreter alone): in a thread with
    a stack deep enough for MAX_NESTING, the cyclic collector paused. Its result is
    returned and its exception re-raised here. Where the address space is tight
    (ulimit -v) the stack shrinks, and the recursion limit with it, down to the calling
    thread's own: deep inputs then end in E007, never a crash."""
    outcome: dict[str, object] = {}

    def body():
        try:
            with collector_paused():
                outcome["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # re-raised in the calling thread
            outcome["error"] = exc

    own_limit = sys.getrecursionlimit()
    previous = threading.stack_size()
    worker = None
    room = _address_space_left()
    for share in (1, 4, 16):
        if room is not None and STACK_BYTES // share > room - HEADROOM_BYTES:
            continue
        try:
            threading.stack_size(STACK_BYTES // share)
            sys.setrecursionlimit(max(own_limit, RECURSION_LIMIT // share))
            worker = threading.Thread(target=body, name="azeec-compile", daemon=True)
            worker.start()
            break
        except (ValueError, RuntimeError, MemoryError):   # refused, or no address space for it
            worker = None
        finally:
            threading.stack_size(previous)
    if worker is None:
        sys.setrecursionlimit(own_limit)
        with collector_paused():
            return fn(*args, **kwargs)
    while worker.is_alive():
        worker.join(0.2)   # stays interruptible by Ctrl-C
    if "error" in outcome:
        raise outcome["error"]
    return outcome.get("value")


def _address_space_left() -> int | None:
    """Bytes of address space this process may still map (ulimit -v), or None."""
    if resource is None:
        return None
    try:
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft == resource.RLIM_INFINITY:
            return None
        with open("/proc/self/statm", encoding="ascii") as statm:
            used = int(statm.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        return soft - used
    except (OSError, ValueError, IndexError):
        return None


_READ: dict[tuple[int, int], str] = {}   # every user file this run read: (device, inode) -> its name
_TEXTS: dict[str, str] = {}               # the text files among them, by the name they were given
_PATHS: dict[tuple[int, int], str] = {}   # the same files by their path from the working folder (depfiles)


def inputs_read() -> dict[tuple[int, int], str]:
    """The files read since the last `forget_reads`: no output may replace one."""
    return dict(_READ)


def files_read() -> list[str]:
    """The paths of the files read since the last `forget_reads`, in the order first read,
    each once: what a Make depfile lists."""
    return list(dict.fromkeys(_PATHS.values()))


def note_reads(paths: dict[tuple[int, int], tuple[str, str]]) -> None:
    """Files read once for several compiles (a shared library or avatar), recorded as read
    by this one too: (device, inode) -> (name, path)."""
    for key, (name, path) in paths.items():
        _READ[key] = name
        _PATHS[key] = path


def reads_since(before: dict[tuple[int, int], str]) -> dict[tuple[int, int], tuple[str, str]]:
    """What was read after `before` (an `inputs_read()`), for `note_reads`."""
    return {key: (name, _PATHS.get(key, name)) for key, name in _READ.items() if key not in before}


def forget_reads() -> None:
    _READ.clear()
    _TEXTS.clear()
    _PATHS.clear()


def text_read(path) -> str | None:
    """The text of a user's file as read_text read it: quoted under its errors, never read again."""
    return _TEXTS.get(str(path))


def read_input(path, limit: int, what: str = "", dir_fd: int | None = None, where: str | None = None) -> bytes:
    """A user's file, opened once: without blocking (a FIFO is refused, not waited
    for), checked as a regular file of at most `limit` bytes on the descriptor
    that is then read. E301 unreadable or not a file, E008 too large. `where`: its path
    from the working folder, when it is opened inside the folder `dir_fd`."""
    label = f"{what} {path}" if what else str(path)
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | (os.O_NOFOLLOW if dir_fd is not None else 0)
    try:
        fd = os.open(path, flags, dir_fd=dir_fd)
    except OSError as exc:
        why = "it is a symbolic link (not followed)" if exc.errno == errno.ELOOP and dir_fd is not None \
            else exc.strerror or str(exc)
        raise CompileError(diag.cannot_read(label=label, why=why)) from None
    except ValueError as exc:   # a NUL in the name
        raise CompileError(diag.cannot_read(label=label, why=exc)) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
            raise CompileError(diag.not_a_file(label=label, kind=kind))
        if info.st_size > limit:
            raise _too_large(label, path, limit)
        _READ[(info.st_dev, info.st_ino)] = str(path)
        _PATHS.setdefault((info.st_dev, info.st_ino), where or str(path))
        os.set_blocking(fd, True)
        chunks, size = [], 0
        while True:
            chunk = os.read(fd, min(limit + 1 - size, 1 << 24) or 1)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > limit:     # it grew while read
                raise _too_large(label, path, limit)
        return b"".join(chunks)
    except OSError as exc:
        raise CompileError(diag.cannot_read(label=label, why=exc.strerror or exc)) from None
    finally:
        os.close(fd)


def _too_large(label: str, path, limit: int):
    size = f"{limit // (1024 * 1024)} MB" if limit >= 1024 * 1024 else f"{limit // 1024} KB"
    return CompileError(diag.file_too_large(Span(str(path), 1, 1), label=label, size=size,
                                            hint="split it into several files" if limit == MAX_FILE_BYTES else None))


def read_text(path, what: str = "", limit: int = MAX_FILE_BYTES) -> str:
    """A user's text file (source, lexicon, rules, profile), or a diagnostic:
    E301 unreadable, E302 not UTF-8 (at its line:col), E008 too large."""
    label = f"{what} {path}" if what else str(path)
    raw = read_input(path, limit, what)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = raw[:exc.start]
        line = before.count(b"\n") + 1
        column = len(before[before.rfind(b"\n") + 1:].decode("utf-8", "replace")) + 1
        raise CompileError(diag.not_utf8(Span(str(path), line, column), label=label, start=exc.start)) from None
    # A byte-order mark (Windows editors) is no text; a lone CR (old Mac files) ends a line, as CRLF does
    text = text.removeprefix("\ufeff")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    _TEXTS[str(path)] = text
    return text

# Each sync moves the blocks of the scores inside it, so rules that each add a
# block, nested n deep, cost n*n/2 moves (E116 beyond this budget, ~10 s).
MAX_PLACEMENTS = 1_000_000

# Constraints gathered by cstr (and key) while expanding: a rule that repeats its
# argument, nested, multiplies them (E116 beyond this budget, ~5 s and 250 MB).
MAX_CONSTRAINTS = 10_000_000

# Oscillation cycles and alternation turns, all morphs of all keys together: each is a
# pair of ramps in every later stage (E116 beyond this budget, ~4 s and 200 MB).
MAX_SWINGS = 200_000

# Times are float32 seconds in the file: up to 2**18 s (about 3 days) they keep
# a resolution finer than a 60 fps frame (1/64 s); 1e308 s would be infinite (E117).
MAX_DURATION = float(2 ** 18)

# A profile's gain (or a VRM bind's weight) scales a morph weight of at most 1: beyond
# this, the weights in the file are no longer a face (E312, E501).
MAX_GAIN = 10.0

# --sample FPS: keys per second of LINEAR resampling (a 240 Hz capture is the fastest
# facial data in common use); every second of animation costs FPS keys per morph.
MAX_SAMPLE_FPS = 1000.0

# --sample: samples at FPS where a morph is under way (its track holds those; a sparse
# accessor writes them), E116 beyond this budget. 100,000 rule applications at 30 fps make
# about 17 million (bench/memory.py).
MAX_SAMPLES = 20_000_000
