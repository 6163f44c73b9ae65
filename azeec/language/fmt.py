"""`azeec fmt`: print a file's syntax tree in the vertical or functional notation.

The text printed reads back into the same tree (checked: it is parsed again and
compared, E012 otherwise), and the comments stay with the line they were
written on or above. Named arguments are printed as published: `'name`, then
its value on the next line at the same indentation; the value goes under the
`'name` line only where a quoted name before it would otherwise take it.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, fields

from azeec.language import syntax as ast
from azeec.base.diagnostics import CompileError, Span, error
from azeec.language.parse import detect_notation, parse

WIDTH = 100   # a functional call longer than this is written one argument per line
INDENT = {"vertical": " ", "functional": "  "}
BARE = frozenset(ast.NATIVE_OPERATORS) | ast.MANUAL_OPERATORS
# Names written without a colon (vertical) or parentheses (functional): sides and points.
PLAIN = frozenset({"L", "R", "s", "w", "Rssp", "Lssp", "Cssp", "Sssp"})
RULE = re.compile(r"[^\W\d][\w\-]*")
SIMPLE_WORD = re.compile(r"[^\W\d][\w\-$]*")


@dataclass
class Comment:
    line: int
    column: int
    text: str
    own_line: bool          # alone on its line (above what it describes), or after code
    blank_before: bool = False


def comments(text: str) -> list[Comment]:
    """Every `#` comment outside a string, with where it is."""
    found: list[Comment] = []
    lines = text.splitlines()
    for number, line in enumerate(lines, 1):
        quote = False
        for column, ch in enumerate(line, 1):
            if ch == '"' and (column == 1 or line[column - 2] != "\\"):
                quote = not quote
            elif ch == "#" and not quote:
                own = not line[:column - 1].strip()
                blank = own and number > 1 and not lines[number - 2].strip()
                found.append(Comment(number, column, line[column - 1:].rstrip(), own, blank))
                break
    return found


class _Attached:
    """Comments by the node they belong to: above it (leading) or after it on its line."""

    def __init__(self, utterances, notes: list[Comment], text: str):
        self.leading: dict[int, list[Comment]] = {}
        self.trailing: dict[int, list[Comment]] = {}
        self.end: list[Comment] = []
        self.blank_before: set[int] = set()
        starts = []   # (line, column, order, node): every node and named argument, in reading order
        stack = [(u, True) for u in reversed(utterances)]
        order = 0
        tops = {id(u) for u in utterances}
        while stack:
            node, _ = stack.pop()
            starts.append((node.span.line, node.span.column, order, node))
            order += 1
            for arg in reversed(getattr(node, "args", ())):
                if arg.name is not None:
                    stack.append((arg.value, False))
                    starts.append((arg.span.line, arg.span.column, -order, arg))
                else:
                    stack.append((arg.value, False))
        starts.sort(key=lambda s: (s[0], s[1], s[2]))
        lines = text.splitlines()
        for node in utterances:
            line = node.span.line
            if line > 1 and not lines[line - 2].strip():
                self.blank_before.add(id(node))
        for note in notes:
            if note.own_line:
                after = next((s[3] for s in starts if (s[0], s[1]) > (note.line, note.column)), None)
                if after is None:
                    self.end.append(note)
                else:
                    self.leading.setdefault(id(after), []).append(note)
            else:
                on_line = [s[3] for s in starts if s[0] == note.line]
                before = [s[3] for s in starts if s[0] <= note.line]
                target = on_line[0] if on_line else (before[-1] if before else None)
                if target is None:
                    self.end.append(note)
                else:
                    self.trailing.setdefault(id(target), []).append(note)
        for node in utterances:
            notes_above = self.leading.get(id(node), [])
            if notes_above and notes_above[0].blank_before:
                self.blank_before.add(id(node))
            elif notes_above:
                self.blank_before.discard(id(node))
        self.tops = tops

    def above(self, node) -> list[str]:
        return [c.text for c in self.leading.get(id(node), [])]

    def after(self, node) -> str:
        return "".join("  " + c.text for c in self.trailing.get(id(node), []))

    def any_inside(self, node) -> bool:
        """Whether a comment belongs to something inside the node."""
        stack = [a.value for a in getattr(node, "args", ())]
        if any(id(a) in self.leading or id(a) in self.trailing for a in getattr(node, "args", ())):
            return True
        while stack:
            item = stack.pop()
            if id(item) in self.leading or id(item) in self.trailing:
                return True
            for arg in getattr(item, "args", ()):
                stack.append(arg.value)
                if id(arg) in self.leading or id(arg) in self.trailing:
                    return True
        return False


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
        raise CompileError(error("E012", f"this file cannot be written in the {to} notation without changing it: "
                                 f"{written} cannot be spelt there", bad.span))
    notes = comments(text)
    attached = _Attached(module.utterances, notes, text)
    heads = _definition_heads(module.utterances)
    printer = _Vertical(attached, heads) if to == "vertical" else _Functional(attached, heads)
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
        raise CompileError(error("E012", f"this file cannot be written in the {to} notation without changing it: "
                                 f"{exc.diagnostics[0].message} in the text it would give", where)) from None
    for old, new in zip(module.utterances, again.utterances):
        differs = _first_difference(old, new)
        if differs is not None:
            raise CompileError(error("E012", f"this file cannot be written in the {to} notation without changing it: "
                                     f"{_token(differs)} reads differently there", differs.span))
    if len(module.utterances) != len(again.utterances):
        raise CompileError(error("E012", f"this file cannot be written in the {to} notation without changing it",
                                 Span(file, 1, 1)))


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
    match node:
        case ast.Symbol():
            return "'" + node.name
        case ast.Ref():
            return "^" + node.name
        case ast.Atom():
            return "." + node.name
        case ast.Bone():
            return "!" + node.name
        case ast.Site():
            return "@" + node.name
        case ast.Apply():
            return node.name
    return ast.describe(node)


def _string(value: str) -> str:
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'


def _leaf(node) -> str | None:
    match node:
        case ast.Number():
            return node.text
        case ast.String():
            return _string(node.value)
        case ast.Symbol():
            return "'" + node.name
        case ast.Ref():
            return "^" + node.name
        case ast.Atom():
            return "." + node.name
    return None


class _Vertical:
    def __init__(self, attached: _Attached, heads: set[int]):
        self.attached = attached
        self.heads = heads

    def top(self, node) -> list[str]:
        return self.lines(node, 0)

    def lines(self, node, depth: int) -> list[str]:
        pad = INDENT["vertical"] * depth
        out = [pad + c for c in self.attached.above(node)]
        head, children = self._head(node), self._children(node)
        out.append(pad + head + self.attached.after(node))
        for arg, layout in children:
            out += self.argument(arg, layout, node, depth + 1)
        return out

    def _head(self, node) -> str:
        leaf = _leaf(node)
        if leaf is not None:
            return leaf
        if isinstance(node, (ast.Bone, ast.Site)):
            sigil = "!" if isinstance(node, ast.Bone) else "@"
            inline = self._inline(node)
            return sigil + node.name + ("" if inline is None else "".join(" " + part for part in inline))
        if id(node) in self.heads or node.name in BARE or node.name in PLAIN or not RULE.fullmatch(node.name):
            return node.name
        return ":" + node.name

    def _inline(self, node) -> list[str] | None:
        """A bone's or site's arguments on its own line (`!index L 2`), when they are simple."""
        parts = []
        for arg in node.args:
            value = arg.value
            if arg.name is not None:
                return None
            if isinstance(value, ast.Apply) and not value.args and SIMPLE_WORD.fullmatch(value.name):
                parts.append(value.name)
            elif isinstance(value, (ast.Number, ast.Ref)):
                parts.append(_leaf(value))
            else:
                return None
        return parts

    def _children(self, node) -> list[tuple[ast.Arg, str]]:
        if isinstance(node, (ast.Bone, ast.Site)) and self._inline(node) is not None:
            return []
        args = getattr(node, "args", ())
        head = node.name if isinstance(node, ast.Apply) else None
        return list(zip(args, _layouts(head, args)))

    def argument(self, arg: ast.Arg, layout: str, parent, depth: int) -> list[str]:
        if arg.name is None:
            return self.lines(arg.value, depth)
        pad = INDENT["vertical"] * depth
        out = [pad + c for c in self.attached.above(arg)]
        out.append(pad + "'" + arg.name + self.attached.after(arg))
        out += self.lines(arg.value, depth + 1 if layout == "under" else depth)
        return out


def _layouts(head: str | None, args) -> list[str]:
    """How each argument is laid out in the vertical notation: `same` (the value on the
    next line at the same indentation, as published) or `under` (indented under its
    `'name` line), where a quoted name before it would take the `'name` line as its value."""
    layouts = []
    free = False    # the line before is a quoted name the reader would pair with the next line
    spec_left = 0
    for arg in args:
        if arg.name is not None:
            collides = head == "sync" and arg.name in ast.TIMING_KEYWORDS
            layouts.append("under" if free or head in ast.UNPAIRED or collides else "same")
            free = False
            continue
        layouts.append("positional")
        symbol = isinstance(arg.value, ast.Symbol)
        if spec_left:
            spec_left -= 1
            free = False
        elif head == "sync" and symbol and arg.value.name in ast.TIMING_KEYWORDS:
            spec_left = ast.TIMING_KEYWORDS[arg.value.name]
            free = False
        else:
            free = symbol and head not in ast.UNPAIRED
    return layouts


class _Functional:
    def __init__(self, attached: _Attached, heads: set[int]):
        self.attached = attached
        self.heads = heads

    def top(self, node) -> list[str]:
        out = list(self.attached.above(node))
        if id(node) in self.heads:
            return out + [node.name + self.attached.after(node)]
        body = self.block(node, 0)
        if len(body) == 1:
            body[0] += self.attached.after(node)
        return out + body

    def inline(self, node, bare_names: bool = False) -> str:
        leaf = _leaf(node)
        if leaf is not None:
            return leaf
        if isinstance(node, (ast.Bone, ast.Site)):
            sigil = "!" if isinstance(node, ast.Bone) else "@"
            if not node.args:
                return sigil + node.name
            return f"{sigil}{node.name}({', '.join(self.arg(a, True) for a in node.args)})"
        if not node.args:
            return node.name if bare_names or node.name in PLAIN else node.name + "()"
        return f"{node.name}({', '.join(self.arg(a, False) for a in node.args)})"

    def arg(self, arg: ast.Arg, bare_names: bool) -> str:
        value = self.inline(arg.value, bare_names)
        return f"{arg.name}: {value}" if arg.name is not None else value

    def block(self, node, depth: int) -> list[str]:
        """The node on one line if it fits and holds no comment, else one argument per
        line; the node's own comment is the caller's to place, unless it opens a block."""
        pad = INDENT["functional"] * depth
        one = self.inline(node)
        args = getattr(node, "args", ())
        if not args or (len(pad) + len(one) <= WIDTH and not self.attached.any_inside(node)):
            return [one]
        sigil = "!" if isinstance(node, ast.Bone) else "@" if isinstance(node, ast.Site) else ""
        out = [f"{sigil}{node.name}(" + self.attached.after(node)]
        inner = INDENT["functional"] * (depth + 1)
        bare = isinstance(node, (ast.Bone, ast.Site))
        for arg in args:
            out += [inner + c for c in self.attached.above(arg) + self.attached.above(arg.value)]
            lines = self.block(arg.value, depth + 1) if not bare else [self.inline(arg.value, True)]
            if arg.name is not None:
                lines[0] = f"{arg.name}: {lines[0]}"
            single = len(lines) == 1
            lines[-1] += "," + self.attached.after(arg) + (self.attached.after(arg.value) if single else "")
            out.append(inner + lines[0])
            out += lines[1:]
        out.append(pad + ")")
        return out
