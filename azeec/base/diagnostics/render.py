"""The one place a Diagnostic becomes what a person or a program reads: a compiler's text
(`file:line:col: error[CODE]: message`, the line quoted with a caret, a hint, notes,
secondary labels under carets of their own) or one JSON object per line."""
from __future__ import annotations

import json
import math

from azeec.base.diagnostics import Diagnostic, Sources, Span

FORMATS = ("text", "json")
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
    if not text.isascii() and any("\udc80" <= ch <= "\udcff" for ch in text):
        text = "".join(f"\\x{ord(ch) - 0xDC00:02x}" if "\udc80" <= ch <= "\udcff" else ch for ch in text)
    return text


def _shown_source(text: str) -> str:
    return shown(text.translate(_UNSAFE_IN_SOURCE)) if not text.isprintable() else text


def render(diag: Diagnostic, sources: Sources | None = None) -> str:
    """`file:line:col: error[CODE]: message`, then the line with a caret."""
    where = f"{shown(str(diag.span))}: " if diag.span else "azeec: "
    code = f"[{diag.code}]" if diag.code else ""
    message = diag.message if diag.verbatim else shown(diag.message)
    out = [f"{where}{diag.severity.value}{code}: {message}"]
    out += _with_labels(diag, _quote(diag.span, sources)[1:] if diag.span and sources is not None else [], sources)
    if diag.hint:
        out.append(f"  = hint: {diag.hint if diag.verbatim else shown(diag.hint)}")
    for note in diag.notes:
        out.append(f"  = note: {shown(note)}")
    for what, span in diag.related:
        out.append(f"  = note: {shown(what)} at {shown(str(span))}")
        out += _quote(span, sources)[1:] if sources is not None else []
    return "\n".join(out)


def _with_labels(diag: Diagnostic, quoted: list[str], sources: Sources | None) -> list[str]:
    """The primary quote, and each label's place under dashes with its text, as rustc
    shows a secondary span: on a line of its own under the same source line, or its line
    quoted too (before the primary's when it comes first). A place not at hand is a note."""
    before: list[str] = []
    after: list[str] = []
    for label in (label for label in diag.labels if label.in_text):
        lines = _quote(label.span, sources, "-") if sources is not None else []
        if not lines or not quoted:
            after.append(f"  = note: {shown(label.text)} at {shown(str(label.span))}")
        elif label.span.file == diag.span.file and label.span.line == diag.span.line:
            quoted.append(f"{lines[2]} {shown(label.text)}")
        else:
            (before if (label.span.file, label.span.line) < (diag.span.file, diag.span.line) else after).extend(
                [lines[1], f"{lines[2]} {shown(label.text)}"])
    return before + quoted + after


def _quote(span: Span, sources: Sources, mark: str = "^") -> list[str]:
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
    before = text[:col - 1]
    pad = " " * len(before) if before.isprintable() else \
        "".join("\t" if ch == "\t" else " " * len(_shown_source(ch)) for ch in before)
    width = len(_shown_source(text[col - 1:col - 1 + width])) or 1
    return ["", gutter + _shown_source(text), " " * (len(gutter) - 2) + "| " + pad + mark * width]


def as_json(diag: Diagnostic) -> str:
    """One line of JSON for Make, editors and the preview page (docs/diagnostics.md, "As JSON")."""
    secondary = [{"label": label.text, "span": _span(label.span)} for label in diag.labels]
    secondary += [{"label": what, "span": _span(span), "note": True} for what, span in diag.related]
    return json.dumps({"code": diag.code, "severity": diag.severity.value, "message": diag.message,
                       "hint": diag.hint, "span": _span(diag.span) if diag.span else None,
                       "secondary": secondary, "notes": list(diag.notes),
                       "fields": {name: _value(value) for name, value in diag.fields}},
                      ensure_ascii=True, allow_nan=False)


def _span(span: Span) -> dict:
    return {"file": span.file, "line": span.line, "col": span.column,
            "end_line": span.end_line or None, "end_col": span.end_column or None}


def _value(value):
    """A field as JSON has it: numbers and text as they are, a sequence as a list, else its text."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_value(v) for v in (sorted(value, key=str) if isinstance(value, (set, frozenset)) else value)]
    if isinstance(value, Span):
        return _span(value)
    return str(value)
