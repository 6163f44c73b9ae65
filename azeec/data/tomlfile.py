"""azeec's TOML data files read as every input is: a malformed file or an unknown key is
a diagnostic at its line, never a traceback or a key passed over in silence."""
from __future__ import annotations

import re

from azeec.base.diagnostics import CompileError, Diagnostic, Message, Span
from azeec.base.diagnostics import codes as diag
from azeec.data.suggestions import did_you_mean


def loads(text: str) -> dict:
    """tomllib.loads; a malformed document raises its TOMLDecodeError, a ValueError."""
    import tomllib   # lazy: a compile with a warm cache reads no TOML, and tomllib was 1.4 ms of its start
    return tomllib.loads(text)


def parse_toml(text: str, file: str, malformed: Message = diag.malformed_lexicon_toml) -> dict:
    try:
        return loads(text)
    except ValueError as exc:
        line = getattr(exc, "lineno", None)
        col = getattr(exc, "colno", None)
        if line is None:   # Python < 3.14: the position is only in the message
            found = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
            line, col = (int(found[1]), int(found[2])) if found else (1, 1)
        raise CompileError(malformed(Span(file, line, col), why=str(exc).split(' (at')[0])) from None


def key_span(text: str, file: str, key: str, table: str | None = None) -> Span:
    """Where a TOML key is written: `key = ...` under [table] (or before any table), or the
    header of table `key` itself ([key], [key.sub], [table.key])."""
    full = key if table is None else f"{table}.{key}"
    current = None
    for number, line in enumerate(text.splitlines(), 1):
        header = re.match(r"\s*\[\[?\s*([^\]]+?)\s*\]", line)
        if header:
            current = header[1].replace('"', "")
            if current == full or current.startswith(full + "."):
                return Span(file, number, line.index("[") + 1)
            continue
        written = re.match(r'\s*("?)([^"=\s]+)\1\s*=', line)
        if written and written[2] == key and current == table:
            return Span(file, number, written.start(1) + 1)
    return Span(file, 1, 1)


def unknown_keys(doc: dict, allowed, text: str, file: str, unknown: Message, what: str,
                 table: str | None = None) -> list[Diagnostic]:
    """An error for each key of `doc` (the top of a TOML file, or one of its tables) that
    azeec would otherwise ignore: a misspelt key must not pass in silence."""
    return [unknown(key_span(text, file, key, table), key=key, what=what,
                    suggestion=did_you_mean(key, allowed) or "expected " + ", ".join(sorted(allowed)))
            for key in doc if key not in allowed]


def line_of(lines: list[str], key: str) -> int:
    """The first line that starts with `key` (bare or quoted), or 1."""
    for number, line in enumerate(lines, 1):
        if line.strip().startswith((key, f'"{key}"')):
            return number
    return 1
