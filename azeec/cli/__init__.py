"""The command line: app parses arguments, runs a command (compile, check, plot, rules,
morphs, avatar-check, fmt, view) through azeec.compiler, renders diagnostics and maps
them to exit codes; plot draws a compile's curves with matplotlib.

`run` is the `azeec` command's entry point. Two settings must come before the pipeline
is imported, so app (which imports it to run a command) loads only after them.
"""
from __future__ import annotations

import gc
import os


def one_thread_per_library() -> None:
    """numpy's BLAS would start a thread per core at import, each reserving its own
    stack: under a tight `ulimit -v` that start-up alone fails. azeec's arrays are
    small; one thread is enough, unless the user chose otherwise."""
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")


def run() -> None:
    """The `azeec` command: one BLAS thread (before numpy loads), the cyclic collector off
    (before the pipeline's objects are made: importing with it on cost a one-sign compile
    +33 ms, 203 ms against 170 ms, bench/paired.py), then app's run."""
    one_thread_per_library()
    gc.disable()
    from azeec.cli.app import run as run_command   # lazy: only after the two settings above
    run_command()
