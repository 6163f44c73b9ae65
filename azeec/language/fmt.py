"""`azeec fmt`: print a file's syntax tree in the vertical or functional notation.

The text printed reads back into the same tree (checked: it is parsed again and
compared, E012 otherwise), and the comments stay with the line they were
written on or above (comments.py). printers.py holds the two notations' printers.
"""
from __future__ import annotations

import re
from dataclasses import fields

from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.language import syntax as ast
from azeec.language.comments import Attached, comments
from azeec.language.parse import detect_notation, parse
from azeec.language.printers import PRINTERS, SIGILS, sigil


def format_text(text: str, file: str, to: str, notation: str = "auto") -> str:
    """The file in notation `to`, comments kept; raises CompileError (E012) when it
    would not read back into the same tree."""
    source = notation if notation != "auto" else detect_notation(text)
    module = parse(text, file, source)
    bad = _unspellable(module.utterances, to)
    if bad is not None:
        written = _token(bad.value if isinstance(bad, ast.Arg) else bad)
        if isinstance(bad, ast.Arg):
            written = f"the argument name '{bad.name}"
        raise CompileError(diag.fmt_name_not_spelt(bad.span, to=to, written=written))
    notes = comments(text)
    attached = Attached(module.utterances, notes, text)
    heads = _definition_heads(module.utterances)
    printer = PRINTERS[to](attached, heads)
    out: list[str] = []
    for index, utterance in enumerate(module.utterances):
        if index and (id(utterance) in attached.blank_before or id(utterance) in heads):
            out.append("")
        out += printer.top(utterance)
    if attached.end:
        if out:
            out.append("")
        out += [c.text for c in attached.end]
    printed = "\n".join(out) + "\n" if out else ""
    _check_same(module, printed, file, to)
    return printed


# How each kind of name must be spelt in each notation (grammar/*.lark).
SPELLING = {
    "functional": {ast.Symbol: r"[^\s,()'\"#]+", ast.Ref: r"[^\W\d][\w\-$]*", ast.Bone: r"[^\W\d][\w\-]*",
                   ast.Site: r"[^\W\d][\w\-]*", ast.Atom: r"[^\W\d][\w\-]*", ast.Apply: r"[^\W\d][\w\-$]*"},
    "vertical": {ast.Symbol: r"[^\s'\"#]+", ast.Ref: r"[^\s#]+", ast.Bone: r"[^\s#()]+", ast.Site: r"[^\s#()]+",
                 ast.Atom: r"[^\W\d][^\s#]*", ast.Apply: r"[^\W\d][\w\-/$]*"},
}


def _unspellable(utterances, to: str):
    """The first name the notation `to` cannot spell, or None."""
    rules = {kind: re.compile(pattern) for kind, pattern in SPELLING[to].items()}
    stack = list(reversed(utterances))
    while stack:
        node = stack.pop()
        pattern = rules.get(type(node))
        name = getattr(node, "name", None)
        if pattern is not None and name is not None and not pattern.fullmatch(name):
            return node
        for arg in reversed(getattr(node, "args", ())):
            if arg.name is not None and not rules[ast.Apply].fullmatch(arg.name) and not (
                    to == "vertical" and rules[ast.Symbol].fullmatch(arg.name)):
                return arg
            stack.append(arg.value)
    return None


def _definition_heads(utterances) -> set[int]:
    """A template file's definition names (`no-worries` above `azop`): printed bare."""
    heads = set()
    for head, body in zip(utterances, utterances[1:]):
        if isinstance(head, ast.Apply) and not head.args and isinstance(body, ast.Apply) and body.name == "azop":
            heads.add(id(head))
    return heads


def _check_same(module: ast.Module, printed: str, file: str, to: str) -> None:
    try:
        again = parse(printed, file, to)
    except CompileError as exc:
        where = exc.diagnostics[0].span
        raise CompileError(diag.fmt_reparse_fails(where, to=to, message=exc.diagnostics[0].message)) from None
    for old, new in zip(module.utterances, again.utterances):
        differs = _first_difference(old, new)
        if differs is not None:
            raise CompileError(diag.fmt_token_reads_differently(differs.span, to=to, token=_token(differs)))
    if len(module.utterances) != len(again.utterances):
        raise CompileError(diag.fmt_changes_tree(Span(file, 1, 1), to=to))


def _first_difference(old, new):
    """The first node of `old` whose counterpart in `new` differs (None: the same tree)."""
    stack = [(old, new)]
    while stack:
        a, b = stack.pop()
        a_args, b_args = getattr(a, "args", ()), getattr(b, "args", ())
        if type(a) is not type(b) or _own(a) != _own(b) or len(a_args) != len(b_args):
            return a
        for x, y in reversed(list(zip(a_args, b_args))):
            if x.name != y.name:
                return x.value
            stack.append((x.value, y.value))
    return None


def _own(node) -> tuple:
    """A node's own fields, without its position or arguments."""
    return tuple(getattr(node, f.name) for f in fields(node) if f.name not in ("span", "closes_at", "text", "args"))


def _token(node) -> str:
    """A name as written ('x, ^x, !x, a rule's name), or what kind of node it is."""
    if isinstance(node, (ast.Apply, *SIGILS)):
        return sigil(node) + node.name
    return ast.describe(node)
