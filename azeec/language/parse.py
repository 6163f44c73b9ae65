"""Parse: AZee source text, in either notation, into the syntax tree.

The grammars live in grammar/*.lark. Both notations give the same tree, so
`big-threatening(hot())` and its vertical form compile to the same file.
"""
from __future__ import annotations

import functools
import re
import threading
from pathlib import Path

from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken
from lark.indenter import DedentError, Indenter

from azeec.base import cache
from azeec.language import syntax as ast
from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_NESTING
from azeec.base.resources import data

from azeec.language.syntax import MANUAL_OPERATORS, NATIVE_OPERATORS

FRIENDLY_TERMINALS = {
    "LPAR": '"("', "RPAR": '")"', "COMMA": '","', "COLON": '":"',
    "NAME": "a rule or sign name", "NUMBER": "a number", "STRING": "a string",
    "SYMBOL": "a quoted name ('x)", "REF": "a reference (^x)", "BONE": "a bone (!x)",
    "SITE": "a site (@X)", "ATOM": "an atom (.x)", "RULE": "a rule (:x)",
    "WORD": "an operator", "_NL": "the end of the line", "_INDENT": "an indented line",
    "_DEDENT": "a less indented line", "$END": "the end of the file",
}


class _AzeeIndenter(Indenter):
    NL_type = "_NL"
    OPEN_PAREN_types: list[str] = []
    CLOSE_PAREN_types: list[str] = []
    INDENT_type = "_INDENT"
    DEDENT_type = "_DEDENT"
    tab_len = 8


LEAVES = ("number", "string", "symbol", "ref", "bone", "site", "atom")


@functools.cache
def parser(notation: str) -> tuple[Lark, "_Builder"]:
    """The LALR parser and the builder it calls on each reduction. Its tables are cached
    beside the templates' (azeec.base.cache), keyed by the grammar's text, since building
    them costs more than a parse."""
    text = data("grammar").joinpath(f"{notation}.lark").read_text("utf-8")
    builder = _Functional() if notation == "functional" else _Vertical()
    options = dict(parser="lalr", maybe_placeholders=False, transformer=builder)
    if notation == "vertical":
        options["postlex"] = _AzeeIndenter()
    where = cache.file_for(f"grammar-{notation}", [(f"grammar/{notation}.lark", text)], ".lark")
    if where is not None:   # lark's cache is a pickle: only from a folder no one else writes
        options["cache"] = str(where)
    try:
        parser = Lark(text, **options)
        if "cache" in options:
            cache.prune(Path(options["cache"]).stem, ".lark")
    except OSError:   # an unwritable cache is no reason to fail
        options.pop("cache", None)
        parser = Lark(text, **options)
    return parser, builder


def _span(file: str, item) -> Span:
    """Span of a token or of a tree's meta."""
    return Span(file, item.line, item.column, item.end_line or item.line, item.end_column or item.column + 1)


def _number(token: Token, file: str) -> ast.Number:
    return ast.Number(_span(file, token), float(token), str(token))


def _leaf(kind: str, token: Token, file: str) -> ast.Expr:
    span = _span(file, token)
    text = str(token)
    match kind:
        case "number":
            return _number(token, file)
        case "string":
            return ast.String(span, _unescape(text[1:-1]))
        case "symbol":
            return ast.Symbol(span, text[1:])
        case "ref":
            return ast.Ref(span, text[1:])
        case "bone":
            return ast.Bone(span, text[1:])
        case "site":
            return ast.Site(span, text[1:])
        case "atom":
            return ast.Atom(span, text[1:])
    raise AssertionError(kind)


def _unescape(body: str) -> str:
    return re.sub(r"\\(.)", lambda m: {"n": "\n", "t": "\t"}.get(m.group(1), m.group(1)), body)


def _rule_name(text: str) -> str:
    return text[1:] if text.startswith(":") else text


class _Builder(Transformer):
    """Builds syntax nodes while the LALR parser reduces (lark's embedded transformer):
    no parse tree is made and deep nesting costs no recursion. One builder serves its
    parser; `file` names the source being parsed (set under _PARSING)."""

    file = "<input>"

    def start(self, items):
        return items


def _leaf_method(kind: str):
    def method(self, items):
        return _leaf(kind, items[0], self.file)
    method.__name__ = kind
    return method


class _Functional(_Builder):
    def start(self, items):
        return _top_level(items, self.file)

    def call(self, items):
        name, *args, close = items
        head = _rule_name(str(name))
        return ast.Apply(_span(self.file, name), head, ast.pair_arguments(head, args),
                         (close.end_line, close.end_column))

    def bone_call(self, items):
        token, *args, _close = items
        return ast.Bone(_span(self.file, token), str(token)[1:], tuple(args))

    def site_call(self, items):
        token, *args, _close = items
        return ast.Site(_span(self.file, token), str(token)[1:], tuple(args))

    def bare_name(self, items):
        (name,) = items
        return ast.Apply(_span(self.file, name), _rule_name(str(name)), ())

    def named_arg(self, items):
        name, value = items
        end = getattr(value, "closes_at", None) or (value.span.end_line, value.span.end_column)
        return ast.Arg(str(name).lstrip(":"), value, Span(self.file, name.line, name.column, *end))

    def positional_arg(self, items):
        (value,) = items
        return ast.Arg(None, value, value.span)


for _kind in LEAVES:
    setattr(_Functional, _kind, _leaf_method(_kind))


class _VerticalItem:
    """A line and its indented lines, before they become syntax nodes; `inline`
    holds the arguments a bone or site line carries on the line itself."""

    __slots__ = ("kind", "token", "children", "inline")

    def __init__(self, kind, token, children, inline=()):
        self.kind, self.token, self.children, self.inline = kind, token, children, inline


class _Vertical(_Builder):
    def item(self, items):
        head, *children = items
        if isinstance(head, _VerticalItem):   # a bone or site line with its arguments
            head.children = children
            return head
        kind, token = head
        return _VerticalItem(kind, token, children)

    def inline(self, items):
        token, *args = items
        kind = "bone" if str(token).startswith("!") else "site"
        return _VerticalItem(kind, token, [], tuple(args))


def _token_method(kind: str):
    def method(self, items):
        return (kind, items[0])
    method.__name__ = kind
    return method


for _kind in ("rule", "word") + LEAVES:
    setattr(_Vertical, _kind, _token_method(_kind))

_PARSING = threading.Lock()


def _vertical_to_ast(item: _VerticalItem, file: str) -> ast.Expr:
    """Turn the line tree into syntax nodes, without recursion (deep files)."""
    # Post-order walk: each entry is (item, converted-children-or-None).
    results: dict[int, ast.Expr | ast.Arg] = {}
    stack = [(item, False)]
    while stack:
        node, done = stack.pop()
        if not done:
            stack.append((node, True))
            stack.extend((c, False) for c in reversed(node.children))
            continue
        results[id(node)] = _vertical_node(node, [results.pop(id(c)) for c in node.children], file)
    return results[id(item)]


def _vertical_node(node: _VerticalItem, children: list, file: str):
    span = _span(file, node.token)
    text = str(node.token)
    if node.kind == "symbol" and children:
        if len(children) != 1 or isinstance(children[0], ast.Arg):
            raise CompileError(diag.named_argument_values(span, name=text[1:], found=len(children)))
        return ast.Arg(text[1:], children[0], span)
    if node.kind in ("rule", "word"):
        head = _rule_name(text)
        return ast.Apply(span, head, ast.pair_arguments(head, _as_args(children)))
    if node.kind in ("bone", "site"):
        name, suffix = _split_suffix(node.token, file)
        inline = [_leaf(kind, token, file) if kind != "word" else ast.Apply(_span(file, token), str(token))
                  for kind, token in node.inline]
        args = ast.pair_arguments(None, suffix + _as_args(inline) + _as_args(children))
        return (ast.Bone if node.kind == "bone" else ast.Site)(span, name, args)
    if children:
        raise CompileError(diag.lines_under_value(
            children[0].span if not isinstance(children[0], ast.Arg) else children[0].span,
            what=FRIENDLY_TERMINALS.get(node.token.type, node.token.type)))
    return _leaf(node.kind, node.token, file)


def _as_args(nodes) -> list[ast.Arg]:
    return [n if isinstance(n, ast.Arg) else ast.Arg(None, n, n.span) for n in nodes]


SUFFIX = re.compile(r"^([!@][^()]+)\(([^()]*)\)$")


def _split_suffix(token: Token, file: str) -> tuple[str, list[ast.Arg]]:
    """`!f_arm(s)`, `@I_TIP(s)`, `!index(L,2)` on a vertical line: the name and its arguments."""
    text = str(token)
    found = SUFFIX.match(text)
    if not found:
        return text[1:], []
    args: list[ast.Arg] = []
    column = token.column + len(found[1]) + 1
    for piece in found[2].split(","):
        word = piece.strip()
        at = column + len(piece) - len(piece.lstrip())
        column += len(piece) + 1
        if not word:
            continue
        span = Span(file, token.line, at, token.line, at + len(word))
        if NUMBER.fullmatch(word):
            value = ast.Number(span, float(word), word)
        elif word.startswith("^"):
            value = ast.Ref(span, word[1:])
        else:
            value = ast.Apply(span, word)
        args.append(ast.Arg(None, value, span))
    return found[1][1:], args


NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")


def _top_level(items, file: str) -> list:
    """Top-level expressions, with `'name value` read as everywhere else: a named
    argument there has no rule to belong to (E010)."""
    args = ast.pair_arguments(None, _as_args(items))
    stray = [a for a in args if a.name is not None]
    if stray:
        raise CompileError([diag.named_argument_outside(a.span, name=a.name) for a in stray])
    return [a.value for a in args]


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
        utterances = _top_level([_vertical_to_ast(i, file) for i in items], file)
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
