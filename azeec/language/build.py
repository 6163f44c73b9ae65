"""Build: the syntax tree, made while lark's LALR parser reduces (parse.py runs it).

The functional builder makes syntax nodes directly; the vertical one makes a tree of
lines first (each line and the lines indented under it), which `vertical_to_ast` turns
into the same syntax nodes, so both notations give the same tree. Nothing here
recurses: deep nesting costs no Python stack.
"""
from __future__ import annotations

import re

from lark import Token, Transformer

from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.language import syntax as ast

FRIENDLY_TERMINALS = {
    "LPAR": '"("', "RPAR": '")"', "COMMA": '","', "COLON": '":"',
    "NAME": "a rule or sign name", "NUMBER": "a number", "STRING": "a string",
    "SYMBOL": "a quoted name ('x)", "REF": "a reference (^x)", "BONE": "a bone (!x)",
    "SITE": "a site (@X)", "ATOM": "an atom (.x)", "RULE": "a rule (:x)",
    "WORD": "an operator", "_NL": "the end of the line", "_INDENT": "an indented line",
    "_DEDENT": "a less indented line", "$END": "the end of the file",
}


LEAVES = ("number", "string", "symbol", "ref", "bone", "site", "atom")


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
            return ast.String(span, ast.unescape(text[1:-1]))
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


def _rule_name(text: str) -> str:
    return text[1:] if text.startswith(":") else text


class Builder(Transformer):
    """Builds syntax nodes while the LALR parser reduces (lark's embedded transformer):
    no parse tree is made and deep nesting costs no recursion. One builder serves its
    parser; `file` names the source being parsed (parse.py sets it, one parse at a time)."""

    file = "<input>"

    def start(self, items):
        return items


def _leaf_method(kind: str):
    def method(self, items):
        return _leaf(kind, items[0], self.file)
    method.__name__ = kind
    return method


class Functional(Builder):
    def start(self, items):
        return ast.top_level(items, self.file)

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
    setattr(Functional, _kind, _leaf_method(_kind))


class VerticalItem:
    """A line and its indented lines, before they become syntax nodes; `inline`
    holds the arguments a bone or site line carries on the line itself."""

    __slots__ = ("kind", "token", "children", "inline")

    def __init__(self, kind, token, children, inline=()):
        self.kind, self.token, self.children, self.inline = kind, token, children, inline


class Vertical(Builder):
    def item(self, items):
        head, *children = items
        if isinstance(head, VerticalItem):   # a bone or site line with its arguments
            head.children = children
            return head
        kind, token = head
        return VerticalItem(kind, token, children)

    def inline(self, items):
        token, *args = items
        kind = "bone" if str(token).startswith("!") else "site"
        return VerticalItem(kind, token, [], tuple(args))


def _token_method(kind: str):
    def method(self, items):
        return (kind, items[0])
    method.__name__ = kind
    return method


for _kind in ("rule", "word") + LEAVES:
    setattr(Vertical, _kind, _token_method(_kind))



def vertical_to_ast(item: VerticalItem, file: str) -> ast.Expr:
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


def _vertical_node(node: VerticalItem, children: list, file: str):
    span = _span(file, node.token)
    text = str(node.token)
    if node.kind == "symbol" and children:
        if len(children) != 1 or isinstance(children[0], ast.Arg):
            raise CompileError(diag.named_argument_values(span, name=text[1:], found=len(children)))
        return ast.Arg(text[1:], children[0], span)
    if node.kind in ("rule", "word"):
        head = _rule_name(text)
        return ast.Apply(span, head, ast.pair_arguments(head, ast.as_args(children)))
    if node.kind in ("bone", "site"):
        name, suffix = _split_suffix(node.token, file)
        inline = [_leaf(kind, token, file) if kind != "word" else ast.Apply(_span(file, token), str(token))
                  for kind, token in node.inline]
        args = ast.pair_arguments(None, suffix + ast.as_args(inline) + ast.as_args(children))
        return (ast.Bone if node.kind == "bone" else ast.Site)(span, name, args)
    if children:
        raise CompileError(diag.lines_under_value(
            children[0].span if not isinstance(children[0], ast.Arg) else children[0].span,
            what=FRIENDLY_TERMINALS.get(node.token.type, node.token.type)))
    return _leaf(node.kind, node.token, file)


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
