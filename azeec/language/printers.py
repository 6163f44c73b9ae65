"""Printers: a syntax tree as text in the vertical or the functional notation, with the
comments where they were (comments.Attached). Named arguments are printed as published:
`'name`, then its value on the next line at the same indentation; the value goes under
the `'name` line only where a quoted name before it would otherwise take it."""
from __future__ import annotations

import re

from azeec.language import syntax as ast
from azeec.language.comments import Attached

WIDTH = 100   # a functional call longer than this is written one argument per line
BARE = frozenset(ast.NATIVE_OPERATORS) | ast.MANUAL_OPERATORS
# Names written without a colon (vertical) or parentheses (functional): sides and points.
PLAIN = frozenset({"L", "R", "s", "w", "Rssp", "Lssp", "Cssp", "Sssp"})
RULE = re.compile(r"[^\W\d][\w\-]*")
SIMPLE_WORD = re.compile(r"[^\W\d][\w\-$]*")


SIGILS = {ast.Symbol: "'", ast.Ref: "^", ast.Atom: ".", ast.Bone: "!", ast.Site: "@"}


def sigil(node) -> str:
    """How both notations mark a name of this kind ('x, ^x, .x, !x, @x; a rule's: not at all)."""
    return SIGILS.get(type(node), "")


def _string(value: str) -> str:
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'


def _leaf(node) -> str | None:
    match node:
        case ast.Number():
            return node.text
        case ast.String():
            return _string(node.value)
        case ast.Symbol() | ast.Ref() | ast.Atom():
            return sigil(node) + node.name
    return None


class Printer:
    """What both notations' printers share: the comments by node, the definition heads
    of a template file (printed bare), and the indentation of a depth."""
    indent = ""

    def __init__(self, attached: Attached, heads: set[int]):
        self.attached = attached
        self.heads = heads

    def pad(self, depth: int) -> str:
        return self.indent * depth

    def top(self, node) -> list[str]:
        """The lines of one utterance (or definition), its comments with it."""
        raise NotImplementedError


class Vertical(Printer):
    indent = " "

    def top(self, node) -> list[str]:
        return self.lines(node, 0)

    def lines(self, node, depth: int) -> list[str]:
        pad = self.pad(depth)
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
            inline = self._inline(node)
            return sigil(node) + node.name + ("" if inline is None else "".join(" " + part for part in inline))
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
        pad = self.pad(depth)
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


class Functional(Printer):
    indent = "  "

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
            if not node.args:
                return sigil(node) + node.name
            return f"{sigil(node)}{node.name}({', '.join(self.arg(a, True) for a in node.args)})"
        if not node.args:
            return node.name if bare_names or node.name in PLAIN else node.name + "()"
        return f"{node.name}({', '.join(self.arg(a, False) for a in node.args)})"

    def arg(self, arg: ast.Arg, bare_names: bool) -> str:
        value = self.inline(arg.value, bare_names)
        return f"{arg.name}: {value}" if arg.name is not None else value

    def block(self, node, depth: int) -> list[str]:
        """The node on one line if it fits and holds no comment, else one argument per
        line; the node's own comment is the caller's to place, unless it opens a block."""
        pad = self.pad(depth)
        one = self.inline(node)
        args = getattr(node, "args", ())
        if not args or (len(pad) + len(one) <= WIDTH and not self.attached.any_inside(node)):
            return [one]
        out = [f"{sigil(node)}{node.name}(" + self.attached.after(node)]
        inner = self.pad(depth + 1)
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


PRINTERS: dict[str, type[Printer]] = {"vertical": Vertical, "functional": Functional}
