"""Lark's side of parsing: the LALR parsers of grammar/*.lark, with the builders
(build.py) that make the syntax tree as they reduce, and the syntax errors lark finds, as
azeec's diagnostics. parse.py comes here only for what the quick reader leaves: the
vertical notation, and a file the reader does not take (an error, most often).
"""
from __future__ import annotations

import functools
import io
import threading

import lark
from lark import Lark
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken
from lark.indenter import DedentError, Indenter

from azeec.base import cache
from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.resources import data
from azeec.language import syntax as ast
from azeec.language.build import FRIENDLY_TERMINALS, Builder, Functional, Vertical, vertical_to_ast
from azeec.language.comments import code_of


class _AzeeIndenter(Indenter):
    NL_type = "_NL"
    OPEN_PAREN_types: list[str] = []
    CLOSE_PAREN_types: list[str] = []
    INDENT_type = "_INDENT"
    DEDENT_type = "_DEDENT"
    tab_len = 8


@functools.cache
def parser(notation: str) -> tuple[Lark, Builder]:
    """The LALR parser and the builder it calls on each reduction. Its tables are kept in
    azeec's cache (authenticated like every entry: lark's own cache file is a pickle it
    reads unchecked), keyed by the grammar's text and lark's version: building them costs
    ~25 ms a grammar, reading them back ~2 ms."""
    text = data("grammar").joinpath(f"{notation}.lark").read_text("utf-8")
    builder = Functional() if notation == "functional" else Vertical()
    options = dict(parser="lalr", maybe_placeholders=False, transformer=builder)
    if notation == "vertical":
        options["postlex"] = _AzeeIndenter()
    if cache.folder() is None:
        return Lark(text, **options), builder
    built: list[Lark] = []

    def tables() -> bytes:
        built.append(Lark(text, **options))
        out = io.BytesIO()
        built[0].save(out, exclude_options=GIVEN_AT_LOAD)
        return out.getvalue()
    saved = cache.cached(f"grammar-{notation}", [(f"grammar/{notation}.lark", text), ("lark", lark.__version__)],
                         tables, bytes)
    if built:
        return built[0], builder
    try:   # as lark reads its own cache: the tables, then what cannot be pickled
        return Lark.__new__(Lark)._load(io.BytesIO(saved), **{k: options[k] for k in GIVEN_AT_LOAD & options.keys()}), \
            builder
    except Exception:   # tables another lark cannot read: build them
        return Lark(text, **options), builder


GIVEN_AT_LOAD = frozenset({"transformer", "postlex"})   # the options a saved parser is not saved with


_PARSING = threading.Lock()   # one builder per parser: one parse at a time sets its `file`


def run(source: str, file: str, notation: str) -> list[ast.Expr]:
    """The top-level expressions of a source (ending in a line break) in one notation."""
    parsed, builder = parser(notation)
    try:
        with _PARSING:
            builder.file = file
            found = parsed.parse(source)
    except UnexpectedInput as exc:
        raise CompileError(_syntax_error(exc, source, file, notation)) from None
    except DedentError:
        line = _dedent_line(source)
        raise CompileError(diag.bad_indentation(Span(file, line, 1, line, 2) if line else None)) from None
    if notation == "vertical":
        return ast.top_level([vertical_to_ast(i, file) for i in found], file)
    return found


def _dedent_line(source: str) -> int | None:
    """Lark's DedentError gives no position; find the first inconsistent line."""
    stack = [0]
    for number, line in enumerate(source.splitlines(), 1):
        code = code_of(line)
        if not code.strip():
            continue
        width = len(code) - len(code.lstrip(" \t"))
        width = code[:width].count(" ") + 8 * code[:width].count("\t")
        if width > stack[-1]:
            stack.append(width)
        else:
            while width < stack[-1]:
                stack.pop()
            if width != stack[-1]:
                return number
    return None


def _syntax_error(exc: UnexpectedInput, source: str, file: str, notation: str):
    line, column = exc.line, exc.column
    if isinstance(exc, UnexpectedEOF) or (isinstance(exc, UnexpectedToken) and exc.token.type == "$END"):
        lines = source.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
        expected = _expected(exc)
        return diag.unexpected_end(Span(file, line, column, line, column + 1),
                                   hint=f"expected {expected}" if expected else None)
    if isinstance(exc, UnexpectedCharacters):
        char = source[exc.pos_in_stream] if exc.pos_in_stream < len(source) else ""
        hint = None
        if notation == "vertical" and char in "(),":
            hint = "this looks like functional notation; the vertical notation takes one token per line"
        return diag.unexpected_character(Span(file, line, column, line, column + 1), char=char, hint=hint)
    token = exc.token
    expected = _expected(exc)
    if token.type in ("_NL", "_INDENT", "_DEDENT"):
        found = FRIENDLY_TERMINALS[token.type]
    else:
        found = f"`{token}`"
    hint = f"expected {expected}" if expected else None
    if notation == "vertical" and token.type != "_NL" and "_NL" in (exc.expected or ()):
        hint = "the vertical notation takes one token per line"
    width = max(1, len(str(token)))
    return diag.unexpected_token(Span(file, line, column, line, column + width), found=found, hint=hint)


VALUE_TERMINALS = {"NAME", "NUMBER", "STRING", "SYMBOL", "REF", "BONE", "SITE", "ATOM", "RULE", "WORD"}


def _expected(exc) -> str:
    terminals = {t for t in (getattr(exc, "expected", None) or ()) if not t.startswith("__")}
    values = terminals & VALUE_TERMINALS
    names = sorted({FRIENDLY_TERMINALS.get(t, t) for t in terminals - VALUE_TERMINALS})
    if len(values) >= 4:
        names.append("an expression")
    else:
        names += sorted(FRIENDLY_TERMINALS.get(t, t) for t in values)
    if not names:
        return ""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
