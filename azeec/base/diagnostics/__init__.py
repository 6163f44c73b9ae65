"""Diagnostics as data: every problem azeec reports is a Diagnostic, made by one of the
Messages of the table in codes.py (a code, its severity and title, a template of named
fields, a hint), and rendered in one place, render.py, as a compiler's text or as JSON.

docs/diagnostics.md documents every code of the table (tests/test_diagnostics.py holds the two together).
"""
from __future__ import annotations

import enum
from dataclasses import field
from functools import cached_property

from azeec.base.records import record


class Severity(enum.Enum):
    ERROR = "error"
    WARNING = "warning"
    NOTE = "note"
    INTERNAL = "internal error"   # a bug in azeec, not in the input


@record(frozen=True, order=True, slots=True)
class Span:
    """A region of a source file; lines and columns start at 1."""

    file: str
    line: int
    column: int
    end_line: int = 0
    end_column: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"

    def __reduce__(self):   # pickled as its fields: read back by the constructor, 2x sooner than slots' state
        return Span, (self.file, self.line, self.column, self.end_line, self.end_column)


@record(frozen=True)
class Label:
    """A secondary place of a diagnostic and what it is there: "first given here".
    Text shows it under the quoted line, as rustc does; JSON lists it with the primary span."""

    span: Span
    text: str
    in_text: bool = True   # False: listed in JSON only ("defined here"), so the text stays as 3e8f45a's


@record(frozen=True)
class Diagnostic:
    """One problem found, as data: render.py makes it text or JSON."""
    code: str | None               # None: a usage or internal error, which has no code
    severity: Severity
    message: str
    span: Span | None = None
    hint: str | None = None
    notes: tuple[str, ...] = ()
    related: tuple[tuple[str, Span], ...] = ()   # where a template error was used from: a note, quoted too
    labels: tuple[Label, ...] = ()               # secondary places, each under a caret line of its own
    fields: tuple[tuple[str, object], ...] = ()  # the named values the message was built from
    verbatim: bool = False                       # printed unescaped, as azeec always printed it

    @property
    def is_error(self) -> bool:
        return self.severity in (Severity.ERROR, Severity.INTERNAL)


@record(eq=False, repr=False)
class Code:
    """One diagnostic code: what docs/diagnostics.md lists under its heading."""

    code: str | None
    severity: Severity
    title: str


@record(eq=False, repr=False)
class Message:
    """One wording of a code, built from named fields: `unknown rule {name}`.
    Called with a span and the fields, it is the Diagnostic; a hint that depends on
    more than the fields (a "did you mean") is given at the call when the table has none."""

    code: Code
    text: str
    hint: str | None = None
    verbatim: bool = False

    @cached_property
    def field_names(self) -> frozenset[str]:
        import string   # lazy: only a diagnostic made needs it, and string was 0.4 ms of a clean compile's start
        parse = string.Formatter().parse
        return frozenset(name for template in (self.text, self.hint or "")
                         for _, name, _, _ in parse(template) if name)

    def __call__(self, at: Span | None = None, /, *, hint: str | None = None, notes: tuple[str, ...] = (),
                 labels: tuple[Label, ...] = (), **fields) -> Diagnostic:
        if set(fields) != self.field_names:
            raise TypeError(f"{self.code.code} {self.text!r} takes the fields {sorted(self.field_names)}, "
                            f"given {sorted(fields)}")
        if hint is not None and self.hint is not None:
            raise TypeError(f"{self.code.code} {self.text!r} has its hint in the table")
        return Diagnostic(self.code.code, self.code.severity, self.text.format(**fields), at,
                          self.hint.format(**fields) if self.hint is not None else hint, tuple(notes),
                          labels=tuple(labels), verbatim=self.verbatim,   # an exception as its text: no traceback kept
                          fields=tuple((k, str(v) if isinstance(v, BaseException) else v) for k, v in fields.items()))


class CompileError(Exception):
    """Raised by a stage that cannot go on; carries every error it found."""

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics = list(diagnostics)
        super().__init__("; ".join(d.message for d in self.diagnostics))


@record(eq=False, repr=False)
class Sources:
    """The text of every file read in a run, so diagnostics can quote it. Each text is
    split into lines once, on the first quote from it: a file with a warning on each of
    its n lines is quoted in O(n), not O(n^2)."""

    texts: dict[str, str] = field(default_factory=dict)
    _lines: dict[str, tuple[str, list[str]]] = field(default_factory=dict, init=False, repr=False, compare=False)

    def add(self, name: str, text: str) -> None:
        self.texts[name] = text

    def line(self, name: str, line: int) -> str | None:
        text = self.texts.get(name)
        if text is None:
            return None
        split = self._lines.get(name)
        if split is None or split[0] is not text:   # a text replaced since: split it again
            split = self._lines[name] = (text, text.splitlines())
        lines = split[1]
        if 1 <= line <= len(lines):
            return lines[line - 1]
        return None


def fold(name: str) -> str:
    """A name without case or accents: `Irak` = `irak`, `météo` = `meteo`, `âge` = `age`."""
    if name.isascii():     # what the rest comes to on ASCII, sooner
        return name.lower()
    import unicodedata   # lazy: only a name that is not ASCII needs it (0.5 ms of every start, -X importtime)
    decomposed = unicodedata.normalize("NFKD", name.casefold())
    return "".join(ch for ch in decomposed if not unicodedata.combining(ch))
