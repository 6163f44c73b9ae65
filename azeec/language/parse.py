"""Parse: AZee source text, in either notation, into the syntax tree.

The grammars live in grammar/*.lark. Both notations give the same tree, so
`big-threatening(hot())` and its vertical form compile to the same file.
"""
from __future__ import annotations

import functools
import io
import re
import threading

import lark
from lark import Lark
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken
from lark.indenter import DedentError, Indenter

from azeec.base import cache
from azeec.language import syntax as ast
from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_NESTING
from azeec.base.resources import data
from azeec.language.build import FRIENDLY_TERMINALS, Builder, Functional, Vertical, top_level, vertical_to_ast
from azeec.language.reader import read
from azeec.language.syntax import MANUAL_OPERATORS, NATIVE_OPERATORS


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


# A site or bone with a side in parentheses (`@I_TIP(s)`) is vertical notation too.
SIDE_SUFFIX = re.compile(r"[!@][^\W\d][\w\-]*\([^()\s]*\)")
FUNCTIONAL_HINT = re.compile(r"[(),]")


def detect_notation(text: str) -> str:
    """Functional if a code line has parentheses or commas; vertical if lines
    are indented or start with a sigil; functional (bare sign names) otherwise."""
    vertical = False
    for line in text.splitlines():
        code = _strip_comment(line)
        if FUNCTIONAL_HINT.search(SIDE_SUFFIX.sub("", code)):
            return "functional"
        stripped = code.strip()
        if stripped and (code[0] in " \t" or stripped[0] in ":'"):
            vertical = True
    return "vertical" if vertical else "functional"


def _strip_comment(line: str) -> str:
    out, quote = [], False
    for ch in line:
        if ch == '"':
            quote = not quote
        if ch == "#" and not quote:
            break
        out.append(ch)
    return "".join(out)


def parse(text: str, file: str, notation: str = "auto") -> ast.Module:
    """Parse one source file into its utterances."""
    if notation == "auto":
        notation = detect_notation(text)
    if notation == "functional":
        utterances = _run(text, file, notation)
    elif notation == "vertical":
        items = _run(text, file, notation)
        utterances = top_level([vertical_to_ast(i, file) for i in items], file)
    else:
        raise ValueError(notation)
    for utterance in utterances:
        _check_depth(utterance)
    return ast.Module(file, notation, tuple(utterances))


def _check_depth(expr: ast.Expr) -> None:
    """E007 beyond MAX_NESTING levels (iteratively: the point is deep trees)."""
    stack = [(expr, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING:
            raise CompileError(diag.nesting_too_deep(node.span, limit=MAX_NESTING))
        if isinstance(node, (ast.Apply, ast.Bone, ast.Site)):
            stack.extend((a.value, depth + 1) for a in node.args)


def parse_definitions(text: str, file: str, notation: str = "auto") -> list[ast.Definition]:
    """A template file: `name` lines, each followed by its `azop` definition
    (`name` then `azop(...)` in the functional notation)."""
    module = parse(text, file, notation)
    lines = text.splitlines()
    defs: list[ast.Definition] = []
    items = list(module.utterances)
    i = 0
    while i < len(items):
        head = items[i]
        if isinstance(head, ast.Apply) and not head.args and head.name in (*NATIVE_OPERATORS, *MANUAL_OPERATORS) \
                and i + 1 < len(items) and isinstance(items[i + 1], ast.Apply) and items[i + 1].name == "azop":
            raise CompileError(diag.native_redefined(head.span, rule=head.name))
        if not (isinstance(head, ast.Apply) and not head.args and head.name not in NATIVE_OPERATORS):
            raise CompileError(diag.definition_name_expected(head.span, found=ast.describe(head)))
        body = items[i + 1] if i + 1 < len(items) else None
        if not (isinstance(body, ast.Apply) and body.name == "azop"):
            where = body.span if body is not None else head.span
            raise CompileError(diag.definition_without_azop(where, head=head.name))
        defs.append(ast.Definition(head.name, body, head.span, _doc_comment(lines, head.span.line)))
        i += 2
    return defs


def _doc_comment(lines: list[str], line: int) -> str:
    """The `#` comment lines right above a definition are its description."""
    doc: list[str] = []
    j = line - 2
    while j >= 0 and lines[j].lstrip().startswith("#"):
        doc.append(lines[j].lstrip()[1:].strip())
        j -= 1
    return " ".join(reversed(doc)).strip()


def _run(text: str, file: str, notation: str):
    source = text if text.endswith("\n") else text + "\n"
    _prescan(source, file)
    if notation == "vertical":
        _check_first_line(source, file)
    if notation == "functional":
        found = read(source, file)     # lark's tree, sooner; None: lark reads it (and says what is wrong)
        if found is not None:
            return top_level(found, file)
    lark, builder = parser(notation)
    try:
        with _PARSING:
            builder.file = file
            return lark.parse(source)
    except UnexpectedInput as exc:
        raise CompileError(_syntax_error(exc, source, file, notation)) from None
    except DedentError as exc:
        line = _dedent_line(source, str(exc))
        raise CompileError(diag.bad_indentation(Span(file, line, 1, line, 2) if line else None)) from None


TEMPLATE_VARIABLE = re.compile(r"(?:(?<=^)|(?<=[\s(,]))(:?\?[^\W\d][\w\-$]*|:?\?)", re.M)
CURLY_QUOTES = "\u2018\u2019\u201a\u201b\u201c\u201d\u201e\u2032"


def _prescan(source: str, file: str) -> None:
    """Template variables (`?info`, `:?info-about`) and typographic quotes, where a
    parser would only see an unexpected character: every one, with what to write."""
    if "?" not in source and not any(q in source for q in CURLY_QUOTES):
        return     # neither can be there: no need to read each line
    problems = []
    for number, line in enumerate(source.splitlines(), 1):
        code = _blank_strings(_strip_comment(line))
        for found in TEMPLATE_VARIABLE.finditer(code):
            written = found[1]
            problems.append(diag.template_variable(Span(file, number, found.start(1) + 1, number, found.end(1) + 1),
                                                   written=written))
        for column, char in enumerate(code, 1):
            if char in CURLY_QUOTES:
                problems.append(diag.typographic_quote(Span(file, number, column, number, column + 1), char=char))
    if problems:
        raise CompileError(problems)


def _blank_strings(code: str) -> str:
    """The line with the inside of its "strings" blanked, columns kept."""
    return re.sub(r'"(\\.|[^"\\])*"?', lambda m: " " * len(m[0]), code)


def _check_first_line(source: str, file: str) -> None:
    for number, line in enumerate(source.splitlines(), 1):
        code = _strip_comment(line)
        if code.strip():
            if code[0] in " \t":
                raise CompileError(diag.indented_first_line(Span(file, number, 1, number, 2)))
            return


def _dedent_line(source: str, message: str) -> int | None:
    """Lark's DedentError gives no position; find the first inconsistent line."""
    stack = [0]
    for number, line in enumerate(source.splitlines(), 1):
        code = _strip_comment(line)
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
