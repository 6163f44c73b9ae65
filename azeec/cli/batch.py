"""Several inputs in one run (`azeec compile A B ... -d OUT -j N`, `azeec check A B ...`):
each file is one job, compiled on its own; one file's errors do not stop the others.

With -j 1 the jobs run one after the other in this process; with -j N in N worker processes,
forked from this one once its modules are imported (a worker starts in milliseconds, where a
new interpreter would import numpy and lark again), each keeping the library and avatar it
loads for the files that follow (compiler.Shared). Every job's diagnostics are held and
printed together, in the order the inputs were given, whatever order the workers finish in:
a log is the same with -j 1 and -j 8. A worker writes its own outputs, whole or not at all
(base.output); a signal that ends azeec ends the workers first, each removing what it staged.

On a terminal the standard error shows a progress bar, cleared before each file's
diagnostics; the standard output ends with a summary line (unless -q).
"""
from __future__ import annotations

import os
import signal
import sys
import time
import warnings
from pathlib import Path

from azeec.base.diagnostics import codes as diag
from azeec.base.limits import forget_reads, run_deep
from azeec.base.output import cleanup
from azeec.base.records import keep_compiled, record
from azeec.cli import report
from azeec.cli.report import EXIT_INTERNAL

_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
_STOP_WAIT_S = 5.0   # how long a worker may take to remove what it staged, once told to stop
_GRACE_S = 0.5       # a worker gone: how long azeec's own signal handler may take to run first


@record(eq=False, repr=False)
class Done:
    """One job's outcome, as a worker hands it back."""
    index: int
    status: int
    err: tuple[str, ...]
    out: tuple[str, ...]
    errors: int
    warnings: int
    read: tuple[str, ...] = ()      # the files the compile read, when it succeeded (depfiles)


def workers_for(jobs: int, files: int) -> int:
    """-j N as processes: 0 is one per core this process may run on; never more than files."""
    if jobs == 0:
        jobs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, min(jobs, files))


def one(work, index: int, path: Path) -> Done:
    """Run work(index, path) -> (status, files read) with its report held; whatever it raises
    becomes that file's diagnostic, never the end of the batch."""
    with report.held(str(path)) as box:
        forget_reads()
        read: tuple[str, ...] = ()
        try:
            status, read = work(index, path)
        except KeyboardInterrupt:
            raise
        except Exception as exc:   # RecursionError, MemoryError and a bug, as app.main maps them
            status = report.unexpected(exc)
    return Done(index, status, tuple(box.err), tuple(box.out), box.errors, box.warnings, tuple(read))


_work = None   # in a worker: the function each job runs


def _start_worker(work, diagnostics: str, parent: int) -> None:
    """A worker: the job function, the diagnostics format, the collector off (as azeec.cli.run
    has it; the BLAS settings came with the environment), and signals that end it quietly,
    after removing what it staged. On Linux it is also told when azeec is killed outright
    (SIGKILL, which no handler sees): it must not write on alone."""
    global _work
    _work = work
    report.use(diagnostics)
    import gc
    gc.disable()

    def end(signum, frame):
        cleanup()
        os._exit(128 + signum)
    for sig in _SIGNALS:
        signal.signal(sig, end)
    if sys.platform.startswith("linux"):
        import ctypes
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:   # azeec ended before the line above
        end(signal.SIGTERM, None)


def _in_worker(index: int, path: Path) -> Done:
    done = run_deep(one, _work, index, path)   # a deep stack, as the command line's own compile has
    keep_compiled()   # the records' methods made in this worker, which the parent never makes
    return done


class Bar:
    """`[#####.....] 37/100 files, 1 failed` on one line of the standard error, redrawn in place."""

    def __init__(self, total: int):
        self.total, self.done, self.failed, self.shown = total, 0, 0, False

    def draw(self) -> None:
        width = 30
        full = width * self.done // self.total
        failed = f", {self.failed} failed" if self.failed else ""
        self._write(f"\r[{'#' * full}{'.' * (width - full)}] {self.done}/{self.total} files{failed}\x1b[K")
        self.shown = True

    def clear(self) -> None:
        if self.shown:
            self._write("\r\x1b[K")
            self.shown = False

    @staticmethod
    def _write(text: str) -> None:
        try:
            sys.stderr.write(text)
            sys.stderr.flush()
        except (OSError, ValueError):
            pass


_bar: list[Bar] = []


def shows_progress(forced: bool | None, files: int) -> bool:
    """--progress / --no-progress, else a bar when the standard error is a terminal (and not
    only JSON lines); never for one file."""
    if files < 2:
        return False
    if forced is not None:
        return forced
    try:
        return sys.stderr.isatty() and not report.as_json_lines()
    except (AttributeError, ValueError):
        return False


def run(work, paths: list[Path], jobs: int, progress: bool) -> list[Done]:
    """Every path through work, in `jobs` processes; each one's report printed in input order
    as soon as those before it are printed."""
    bar = Bar(len(paths)) if progress else None
    if bar is not None:
        _bar.append(bar)
        bar.draw()
    done: dict[int, Done] = {}
    printed = 0

    def finished(result: Done) -> None:
        nonlocal printed
        done[result.index] = result
        if bar is not None:
            bar.done += 1
            bar.failed += result.status != 0
        while printed in done:
            if bar is not None and (done[printed].err or done[printed].out):
                bar.clear()
            _print(done[printed])
            printed += 1
        if bar is not None:
            bar.draw()

    try:
        workers = workers_for(jobs, len(paths))
        if workers == 1:
            for index, path in enumerate(paths):
                finished(one(work, index, path))
        else:
            _in_pool(work, paths, workers, finished)
    finally:
        if bar is not None:
            bar.clear()
            _bar.remove(bar)
    return [done[i] for i in range(len(paths))]


def _in_pool(work, paths: list[Path], workers: int, finished) -> None:
    import concurrent.futures   # lazy, with multiprocessing: 10 ms of a one-file compile's start (-X importtime)
    import multiprocessing
    context = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context, initializer=_start_worker,
                                                initargs=(work, "json" if report.as_json_lines() else "text",
                                                          os.getpid())) as pool:
        with warnings.catch_warnings():   # Python 3.12+ warns of fork in a threaded process: the other
            warnings.simplefilter("ignore", DeprecationWarning)   # thread only waits (run_deep's join)
            futures = {pool.submit(_in_worker, index, path): index for index, path in enumerate(paths)}
        seen: set[int] = set()
        for future in concurrent.futures.as_completed(futures):
            try:
                result = future.result()
            except concurrent.futures.process.BrokenProcessPool:   # a worker was killed (OOM, a signal)
                time.sleep(_GRACE_S)   # Ctrl-C reached azeec too: its handler ends the run, nothing was lost
                break
            seen.add(result.index)
            finished(result)
        for future, index in futures.items():
            if index not in seen:
                ok = future.done() and not future.cancelled() and future.exception() is None
                finished(future.result() if ok else _lost(index, paths[index]))


def _lost(index: int, path: Path) -> Done:
    with report.held(str(path)) as box:
        report.fail(diag.internal(kind="worker lost", text=f"the process compiling {path} ended "
                                         "before it finished", notes=("it may have run out of memory",)),
                    EXIT_INTERNAL)
    return Done(index, EXIT_INTERNAL, tuple(box.err), (), box.errors, 0)


def _print(result: Done) -> None:
    try:
        for line in result.err:
            print(line, file=sys.stderr)
        for line in result.out:
            report.say(line)
    except (OSError, ValueError):   # nobody reads the diagnostics; the exit status still says
        pass


def summary(verb: str, results: list[Done], seconds: float) -> str:
    """`azeec: 100 files: 99 compiled, 1 failed, 3 warnings; 2.41 s, 41.5 files/s`."""
    failed = sum(1 for r in results if r.status != 0)
    warnings = sum(r.warnings for r in results)
    rate = len(results) / seconds if seconds > 0 else float("inf")
    return (f"azeec: {len(results)} files: {len(results) - failed} {verb}, {failed} failed, "
            f"{warnings} warning{'s' * (warnings != 1)}; {seconds:.2f} s, {rate:.1f} files/s")


def clock() -> float:
    return time.perf_counter()


def stop_workers() -> None:
    """A signal is ending azeec: each worker told to stop (it removes what it staged) and waited
    for, so no temporary file outlives this process; the bar cleared."""
    multiprocessing = sys.modules.get("multiprocessing")    # never loaded: no worker was started
    children = multiprocessing.active_children() if multiprocessing is not None else []
    for child in children:
        try:
            os.kill(child.pid, signal.SIGTERM)
        except OSError:
            pass
    deadline = time.monotonic() + _STOP_WAIT_S
    for child in children:
        child.join(max(0.0, deadline - time.monotonic()))
    for bar in _bar:
        bar.clear()
