"""Diagnostics: every problem azeec reports has a stable code, a severity, a
location and a plain-language message, rendered like a compiler's.

The codes are listed, with examples, in docs/diagnostics.md.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field


class Severity(enum.Enum):
    ERROR = "error"
    WARNING = "warning"
    NOTE = "note"


@dataclass(frozen=True, order=True)
class Span:
    """A region of a source file; lines and columns start at 1."""

    file: str
    line: int
    column: int
    end_line: int = 0
    end_column: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass(frozen=True)
class Diagnostic:
    code: str
    severity: Severity
    message: str
    span: Span | None = None
    hint: str | None = None
    notes: tuple[str, ...] = ()
    related: tuple[tuple[str, Span], ...] = ()   # secondary places: (what, where), quoted too

    @property
    def is_error(self) -> bool:
        return self.severity is Severity.ERROR


def error(code: str, message: str, span: Span | None = None, hint: str | None = None,
          notes: tuple[str, ...] = (), related: tuple[tuple[str, Span], ...] = ()) -> Diagnostic:
    return Diagnostic(code, Severity.ERROR, message, span, hint, notes, related)


def warning(code: str, message: str, span: Span | None = None, hint: str | None = None,
            notes: tuple[str, ...] = (), related: tuple[tuple[str, Span], ...] = ()) -> Diagnostic:
    return Diagnostic(code, Severity.WARNING, message, span, hint, notes, related)


class CompileError(Exception):
    """Raised by a stage that cannot go on; carries every error it found."""

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics = list(diagnostics)
        super().__init__("; ".join(d.message for d in self.diagnostics))


@dataclass
class Sources:
    """The text of every file read in a run, so diagnostics can quote it."""

    texts: dict[str, str] = field(default_factory=dict)

    def add(self, name: str, text: str) -> None:
        self.texts[name] = text

    def line(self, name: str, line: int) -> str | None:
        text = self.texts.get(name)
        if text is None:
            return None
        lines = text.splitlines()
        if 1 <= line <= len(lines):
            return lines[line - 1]
        return None


def fold(name: str) -> str:
    """A name without case or accents: `Irak` = `irak`, `météo` = `meteo`, `âge` = `age`."""
    import unicodedata

    decomposed = unicodedata.normalize("NFKD", name.casefold())
    return "".join(ch for ch in decomposed if not unicodedata.combining(ch))


def nearest(name: str, candidates, n: int = 3) -> list[str]:
    """The closest known names, for 'did you mean' hints: spellings that differ only
    in case or accents first (`âge` -> `age`, not `neige`), then the nearest by letters."""
    import difflib

    pool = sorted(set(candidates))
    key = fold(name)
    by_fold: dict[str, list[str]] = {}
    for c in pool:
        by_fold.setdefault(fold(c), []).append(c)
    same = [c for c in by_fold.get(key, []) if c != name]
    folded = [c for k in difflib.get_close_matches(key, list(by_fold), n=n, cutoff=0.75) for c in by_fold[k]]
    close = difflib.get_close_matches(name, pool, n=n, cutoff=0.6)
    if not same + folded + close:
        lowered = {c.lower(): c for c in pool}
        close = [lowered[c] for c in difflib.get_close_matches(name.lower(), list(lowered), n=n, cutoff=0.5)]
    return list(dict.fromkeys(same + folded + close))[:n]


def did_you_mean(name: str, candidates, quote: str = "") -> str | None:
    close = nearest(name, candidates)
    if not close:
        return None
    return "did you mean " + " or ".join(f"{quote}{c}" for c in close) + "?"


MAX_QUOTED_LINE = 200

# What a terminal would act on rather than show: C0 and C1 controls (ESC starts a
# colour, a cursor move, a title), DEL, and the bidirectional overrides that reorder
# what is read. A line break inside a message or a file name would forge a line.
_UNSAFE = {c: f"\\x{c:02x}" for c in (*range(0x20), 0x7F)} | {c: f"\\x{c:02x}" for c in range(0x80, 0xA0)} \
    | {c: f"\\u{c:04x}" for c in (0x061C, 0x200E, 0x200F, *range(0x202A, 0x202F), *range(0x2066, 0x206A))}
_UNSAFE_IN_SOURCE = {c: e for c, e in _UNSAFE.items() if c != 0x09}   # a quoted line keeps its tabs


def shown(text: str) -> str:
    """Text from a file or a file name, safe to print on a terminal: controls escaped
    (\\x1b, \\n), and bytes that are not UTF-8 (surrogates) shown as \\xNN."""
    text = text.translate(_UNSAFE)
    if any("\udc80" <= ch <= "\udcff" for ch in text):
        text = "".join(f"\\x{ord(ch) - 0xDC00:02x}" if "\udc80" <= ch <= "\udcff" else ch for ch in text)
    return text


def _shown_source(text: str) -> str:
    return shown(text.translate(_UNSAFE_IN_SOURCE)) if not text.isprintable() else text




def render(diag: Diagnostic, sources: Sources | None = None) -> str:
    """`file:line:col: error[CODE]: message`, then the line with a caret."""
    where = f"{shown(str(diag.span))}: " if diag.span else "azeec: "
    out = [f"{where}{diag.severity.value}[{diag.code}]: {shown(diag.message)}"]
    if diag.span and sources is not None:
        out += _quote(diag.span, sources)[1:]
    if diag.hint:
        out.append(f"  = hint: {shown(diag.hint)}")
    for note in diag.notes:
        out.append(f"  = note: {shown(note)}")
    for what, span in diag.related:
        out.append(f"  = note: {shown(what)} at {shown(str(span))}")
        out += _quote(span, sources)[1:] if sources is not None else []
    return "\n".join(out)


def _quote(span: Span, sources: Sources) -> list[str]:
    """A span's line with a caret under it ([] when the file's text is not at hand)."""
    text = sources.line(span.file, span.line)
    if text is None:
        return []
    col = max(span.column, 1)
    if len(text) > MAX_QUOTED_LINE:
        lo = max(0, col - 1 - MAX_QUOTED_LINE // 2)
        text = text[lo:lo + MAX_QUOTED_LINE]
        col -= lo
    width = 1
    if span.end_line == span.line and span.end_column > span.column:
        width = span.end_column - span.column
    width = max(1, min(width, len(text) - col + 1 if len(text) >= col else 1))
    gutter = f"{span.line:>4} | "
    pad = "".join("\t" if ch == "\t" else " " * len(_shown_source(ch)) for ch in text[:col - 1])
    width = len(_shown_source(text[col - 1:col - 1 + width])) or 1
    return ["", gutter + _shown_source(text), " " * (len(gutter) - 2) + "| " + pad + "^" * width]
