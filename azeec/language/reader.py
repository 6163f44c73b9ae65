"""A quick reader of the functional notation: the syntax tree lark's parser and the
functional builder make (build.py), for a file the grammar accepts, read ~4x sooner.

Lark's LALR loop costs a few microseconds a token in Python, most of parsing 10,000 rule
applications. Here one regex splits the file into the grammar's tokens and a small loop
does the grammar's few shapes (`name`, `name(arg, ...)`, `name: value`, `!bone(...)`,
leaves); anything else (a syntax error, or a shape this reader does not know) makes it
return None, and lark reads the file, reporting errors as it always has. The grammar
stays grammar/functional.lark: tests/test_language.py holds these tokens to its
terminals and this tree to lark's, span for span, on every example and on random text.
"""
from __future__ import annotations

import re

from azeec.base.diagnostics import Span
from azeec.language import syntax as ast

# grammar/functional.lark's terminals, in an order where no two can match at one place: a
# `:` is always COLON here, and a NAME written `:name` is put together below, where the
# grammar's contextual lexer would read it (wherever a value may start).
TERMINALS = (
    ("IGNORED", r"\s+|#[^\n]*"),
    ("COLON", ":"),
    ("LPAR", r"\("),
    ("RPAR", r"\)"),
    ("COMMA", ","),
    ("CALL", r"([^\W\d][\w\-$]*)\("),       # NAME "(", most often written together: read as one
    ("NAME", r"[^\W\d][\w\-$]*"),
    ("NUMBER", r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"),
    ("STRING", r'"(?:\\.|[^"\\\n])*"'),
    ("SYMBOL", r"'[^\s,()'\"#]+"),
    ("REF", r"\^[^\W\d][\w\-$]*"),
    ("BONE", r"![^\W\d][\w\-]*"),
    ("SITE", r"@[^\W\d][\w\-]*"),
    ("ATOM", r"\.[^\W\d][\w\-]*"),
)
TOKENS = re.compile("|".join(f"(?P<{name}>{pattern})" for name, pattern in TERMINALS))
NAME_OF_CALL = TOKENS.groupindex["CALL"] + 1     # the name in a CALL
LEAF = {"NUMBER", "STRING", "SYMBOL", "REF", "ATOM"}
HEADS = {"NAME", "BONE", "SITE"}      # a value that may open parentheses


class _Frame:
    """An application being read: its head token, its arguments so far, the name of
    the argument whose value comes next (`topic:`)."""

    __slots__ = ("head", "args", "named")

    def __init__(self, head):
        self.head, self.args, self.named = head, [], None


def read(source: str, file: str) -> list[ast.Expr] | None:
    """The top-level expressions of `source` (ending in a newline), as the functional
    builder gives them to `top_level`; None when lark must read it."""
    tokens = _tokens(source, file)
    top: list[ast.Expr] = []
    stack: list[_Frame] = []
    # where the reader is: "top" (a value or the end), "arg" (a value or `)`), "value"
    # (a value, after `name:`), "next" (`,` or `)`, after an argument)
    where = "top"
    pending = None     # a NAME, BONE or SITE token: an application if `(` follows
    token = next(tokens)
    while True:
        kind = token[0] if token is not None else None
        if pending is not None:
            if kind == "LPAR":
                stack.append(_Frame(pending))
                pending, where, token = None, "arg", next(tokens)
                continue
            if kind == "COLON" and where == "arg" and pending[0] == "NAME":
                stack[-1].named = pending
                pending, where, token = None, "value", next(tokens)
                continue
            value, pending = _bare(pending), None     # and the token is read again
        elif token is None:
            return top if where == "top" and not stack else None
        elif where == "next":
            if kind == "COMMA":
                where, token = "arg", next(tokens)
                continue
            if kind != "RPAR":
                return None
            value, token = _close(stack.pop(), token), next(tokens)
        elif kind == "CALL":
            stack.append(_Frame(token))
            where, token = "arg", next(tokens)
            continue
        elif kind in HEADS:
            pending, token = token, next(tokens)
            continue
        elif kind in LEAF:
            value, token = _leaf(token), next(tokens)
        elif kind == "COLON":    # `:name`, one token in the grammar
            after = next(tokens)
            if after is None or after[0] not in ("NAME", "CALL") or after[4] != token[4] + 1:
                return None
            if after[0] == "CALL":
                stack.append(_Frame(("CALL", ":" + after[1], *token[2:])))
                where, token = "arg", next(tokens)
                continue
            pending, token = ("NAME", ":" + after[1], *token[2:]), next(tokens)
            continue
        elif kind == "RPAR" and where == "arg":
            value, token = _close(stack.pop(), token), next(tokens)
        else:
            return None
        # a value is complete: an argument of the innermost application, or an utterance
        if stack:
            frame = stack[-1]
            if frame.named is not None:
                name, frame.named = frame.named, None
                end = getattr(value, "closes_at", None) or (value.span.end_line, value.span.end_column)
                frame.args.append(ast.Arg(name[1].lstrip(":"), value, Span(file, name[2], name[3], *end)))
            else:
                frame.args.append(ast.Arg(None, value, value.span))
            where = "next"
        else:
            top.append(value)
            where = "top"


def _tokens(source: str, file: str):
    """(kind, text, line, column, offset, file) of each token that is not blank or a
    comment, one at a time (a big file's tokens are never all held); ("?",) at a
    character no token starts with; then None."""
    line, line_start, pos = 1, 0, 0
    for found in iter(TOKENS.scanner(source).match, None):    # each match where the last one ended
        kind = found.lastgroup
        if kind == "IGNORED":
            start, pos = found.span()
            newlines = source.count("\n", start, pos)
            if newlines:
                line += newlines
                line_start = source.rindex("\n", start, pos) + 1
            continue
        start, pos = found.span()
        yield kind, found.group(NAME_OF_CALL) if kind == "CALL" else found.group(), line, start - line_start + 1, \
            start, file
    if pos != len(source):
        yield ("?",)
    while True:
        yield None


def _span(token) -> Span:
    return Span(token[5], token[2], token[3], token[2], token[3] + len(token[1]))


def _bare(token) -> ast.Expr:
    kind, text = token[0], token[1]
    if kind == "NAME":
        return ast.Apply(_span(token), text[1:] if text.startswith(":") else text, ())
    return (ast.Bone if kind == "BONE" else ast.Site)(_span(token), text[1:])


def _leaf(token) -> ast.Expr:
    kind, text, span = token[0], token[1], _span(token)
    if kind == "NUMBER":
        return ast.Number(span, float(text), text)
    if kind == "STRING":
        return ast.String(span, ast.unescape(text[1:-1]))
    return {"SYMBOL": ast.Symbol, "REF": ast.Ref, "ATOM": ast.Atom}[kind](span, text[1:])


def _close(frame: _Frame, rpar) -> ast.Expr:
    head = frame.head
    if head[0] == "NAME" or head[0] == "CALL":
        name = head[1][1:] if head[1].startswith(":") else head[1]
        return ast.Apply(_span(head), name, ast.pair_arguments(name, frame.args),
                         (rpar[2], rpar[3] + 1))
    return (ast.Bone if head[0] == "BONE" else ast.Site)(_span(head), head[1][1:], tuple(frame.args))
