"""Where a command's diagnostics go: the standard error, as a compiler's text or, with
`--diagnostics json`, one JSON object per line (for Make, editors and scripts). In a batch
each file's lines are held (`held`) and printed together, so files never interleave."""
from __future__ import annotations

import contextlib
import json
import os
import sys
from dataclasses import field

from azeec.base.diagnostics import Diagnostic, Severity, Sources
from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.render import as_json, render, shown
from azeec.base.records import record

EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_OUTPUT, EXIT_INTERNAL = 0, 1, 2, 3, 70
WORST_FIRST = (EXIT_INTERNAL, EXIT_OUTPUT, EXIT_USAGE, EXIT_INPUT, EXIT_OK)   # a batch exits with the worst

_format = {"json": False}


@record(eq=False, repr=False)
class Held:
    """One file's output in a batch: its standard error and output lines, and its counts."""
    input: str
    err: list[str] = field(default_factory=list)
    out: list[str] = field(default_factory=list)
    errors: int = 0
    warnings: int = 0


_held: list[Held] = []


@contextlib.contextmanager
def held(input: str):
    """Hold what is reported while compiling `input`; under `--diagnostics json` each line
    names that input (`"input"`), as a line of a batch's standard error must."""
    _held.append(Held(input))
    try:
        yield _held[-1]
    finally:
        _held.pop()


def _err(text: str, diagnostic: Diagnostic | None = None) -> None:
    if not _held:
        print(text, file=sys.stderr)
        return
    box = _held[-1]
    if diagnostic is not None:
        box.errors += diagnostic.is_error
        box.warnings += diagnostic.severity is Severity.WARNING
        if _format["json"]:   # the same object, the input it belongs to first
            text = '{"input": ' + json.dumps(box.input, ensure_ascii=True) + ", " + text[1:]
    box.err.append(text)


def use(format: str) -> None:
    """The format of every diagnostic this run prints: "text" or "json"."""
    _format["json"] = format == "json"


def as_json_lines() -> bool:
    return _format["json"]


def shown_as(diagnostic: Diagnostic, sources: Sources | None = None) -> str:
    return as_json(diagnostic) if _format["json"] else render(diagnostic, sources)


WRITE_CHARS = 1 << 16    # what report() gathers before a write


def report(diagnostics: list[Diagnostic], sources: Sources | None = None, quiet: bool = False) -> None:
    """Print each diagnostic (warnings too, unless quiet) on the standard error, a few
    thousand lines to a write: stderr is line-buffered, and a write a line was a tenth of
    `azeec check` of 8,000 warnings."""
    try:
        pending: list[str] = []
        size = 0
        for d in diagnostics:
            if quiet and not d.is_error:
                if _held:
                    _held[-1].warnings += d.severity is Severity.WARNING
                continue
            if _held:
                _err(shown_as(d, sources), d)
                continue
            pending.append(text := shown_as(d, sources) + "\n")
            size += len(text)
            if size >= WRITE_CHARS:
                sys.stderr.write("".join(pending))
                pending, size = [], 0
        if pending:
            sys.stderr.write("".join(pending))
    except (OSError, ValueError):   # nobody can read the diagnostics; the exit status still says
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stderr.fileno())
        except (OSError, ValueError):
            pass


def fail(diagnostic: Diagnostic, status: int) -> int:
    """Print one diagnostic with no source to quote; the command's exit status."""
    _err(shown_as(diagnostic), diagnostic)
    return status


def say(line: str) -> None:
    if _held:
        _held[-1].out.append(line)
        return
    try:
        print(line)
    except BrokenPipeError:     # nobody reads the summary; the file is written all the same
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def worst(statuses) -> int:
    """The exit status of several files: the first of WORST_FIRST among theirs."""
    statuses = set(statuses)
    return next((s for s in WORST_FIRST if s in statuses), EXIT_OK)


def unexpected(exc: BaseException) -> int:
    """What no command catches, as a diagnostic and a status: a stack or memory exhausted, a bug."""
    if isinstance(exc, RecursionError):   # a safety net: parse's nesting limit (E007) should come first
        return fail(diag.nests_too_deeply(), EXIT_INPUT)
    if isinstance(exc, MemoryError) or (isinstance(exc, ImportError) and _out_of_memory(exc)):
        return fail(diag.out_of_memory(), EXIT_INPUT)
    if os.environ.get("AZEEC_DEBUG"):
        raise exc
    return fail(diag.internal(kind=type(exc).__name__, text=shown(str(exc)),
                              notes=("this is a bug in azeec; set AZEEC_DEBUG=1 for details",)), EXIT_INTERNAL)


def _out_of_memory(exc: ImportError) -> bool:
    """numpy's libraries could not be mapped: the address space ran out (ulimit -v)."""
    text = f"{exc} {exc.__cause__ or ''} {exc.__context__ or ''}".lower()
    return "map" in text or "memory" in text
