"""Where a command's diagnostics go: the standard error, as a compiler's text or, with
`--diagnostics json`, one JSON object per line (for Make, editors and scripts)."""
from __future__ import annotations

import os
import sys

from azeec.base.diagnostics import Diagnostic, Sources
from azeec.base.diagnostics.render import as_json, render

_format = {"json": False}


def use(format: str) -> None:
    """The format of every diagnostic this run prints: "text" or "json"."""
    _format["json"] = format == "json"


def as_json_lines() -> bool:
    return _format["json"]


def shown_as(diagnostic: Diagnostic, sources: Sources | None = None) -> str:
    return as_json(diagnostic) if _format["json"] else render(diagnostic, sources)


def report(diagnostics: list[Diagnostic], sources: Sources | None = None, quiet: bool = False) -> None:
    """Print each diagnostic (warnings too, unless quiet) on the standard error."""
    try:
        for d in diagnostics:
            if quiet and not d.is_error:
                continue
            print(shown_as(d, sources), file=sys.stderr)
    except (OSError, ValueError):   # nobody can read the diagnostics; the exit status still says
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stderr.fileno())
        except (OSError, ValueError):
            pass


def fail(diagnostic: Diagnostic, status: int) -> int:
    """Print one diagnostic with no source to quote; the command's exit status."""
    print(shown_as(diagnostic), file=sys.stderr)
    return status


def say(line: str) -> None:
    try:
        print(line)
    except BrokenPipeError:     # nobody reads the summary; the file is written all the same
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
