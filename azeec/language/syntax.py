"""The AZee syntax tree shared by both notations.

A node is what the source says, not what it means: `Apply` is any named
operator or rule applied to arguments, whether written `:info-about` with
indented lines or `info-about(topic: x, info: y)`. Every node keeps its span.

Both notations read a quoted name followed by a value as a named argument
(`'topic :cat` in the vertical notation, `'topic, cat()` in the functional
one, the same as `topic: cat()`): `pair_arguments` is that one reading, so the
notations cannot drift apart.
"""
from __future__ import annotations

import re
from dataclasses import field, fields

from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.records import record


def _by_fields(node):
    """How a node pickles (the cached library holds rules' trees): its class and its fields,
    read back by the constructor, 2x sooner than the state slots dataclasses pickle."""
    return type(node), tuple(getattr(node, f.name) for f in fields(node))


@record(slots=True, eq=False, repr=False)
class Node:
    """Every syntax node knows where it was written, for diagnostics. Nodes have slots: a
    file of 100,000 rule applications makes half a million of them."""
    span: Span

    __reduce__ = _by_fields


@record(slots=True, eq=False, repr=False)
class Number(Node):
    """A number, with its text as written (fmt prints it back unchanged)."""
    value: float
    text: str


@record(slots=True, eq=False, repr=False)
class String(Node):
    """A string literal, `"..."`."""
    value: str


@record(slots=True, eq=False, repr=False)
class Symbol(Node):
    """A quoted name, `'smile`: a morph id, a block label, a parameter, a spec."""
    name: str


@record(slots=True, eq=False, repr=False)
class Ref(Node):
    """`^name`: a parameter of the enclosing rule or a named signing-space point."""
    name: str


@record(slots=True, eq=False, repr=False)
class Bone(Node):
    """`!index L 2`, `!index(L, 2)`: a skeleton bone with its side and phalanx
    (manual articulation; carried, not animated)."""
    name: str
    args: tuple["Arg", ...] = ()


@record(slots=True, eq=False, repr=False)
class Site(Node):
    """`@FH`, `@I_TIP(s)`: a body site, with its side (carried, not animated)."""
    name: str
    args: tuple["Arg", ...] = ()


@record(slots=True, eq=False, repr=False)
class Atom(Node):
    """`.nb-5`: a dotted atom."""
    name: str


@record(slots=True, eq=False, repr=False)
class Arg:
    """One argument: positional when `name` is None."""
    name: str | None
    value: "Expr"
    span: Span

    __reduce__ = _by_fields


@record(slots=True, eq=False, repr=False)
class Apply(Node):
    """A rule, sign or native operator applied to its arguments. `span` is the name;
    `closes_at` (line, column) is just past the closing parenthesis, when written."""
    name: str
    args: tuple[Arg, ...] = ()
    closes_at: tuple[int, int] | None = field(default=None, compare=False, repr=False)


Expr = Number | String | Symbol | Ref | Bone | Site | Atom | Apply


@record(slots=True, eq=False, repr=False)
class Definition:
    """`name` followed by `azop ...` in a template file."""
    name: str
    body: Apply
    span: Span
    doc: str

    __reduce__ = _by_fields


@record(slots=True, eq=False, repr=False)
class Module:
    """A parsed file: its top-level utterances (or definitions, for templates)."""
    file: str
    notation: str
    utterances: tuple[Expr, ...]

    __reduce__ = _by_fields


# The operators AZee provides (native), and its constraints for the hands and body,
# which azeec carries without animating them (manual).
NATIVE_OPERATORS = ("azop", "sync", "key", "cstr", "morph", "nothing", "hold", "series")
MANUAL_OPERATORS = frozenset({"place", "orient", "transpath", "look-at", "lookat", "trill", "dir", "oppvect",
                              "vtranslate", "along", "keep"})


# -- one reading of 'name + value for both notations --------------------------------

# `sync`'s timing keywords and how many boundary specs follow each: they are not named arguments.
TIMING_KEYWORDS = {"start/end": 2, "start": 1, "end": 1}
# Operators whose quoted names are values, never argument names: `morph 'smile -.4`.
UNPAIRED = frozenset({"morph"})


def pairs_here(head: str | None, args, i: int) -> bool:
    """Whether args[i], a positional quoted name, takes args[i + 1] as its value."""
    a = args[i]
    if head in UNPAIRED or a.name is not None or not isinstance(a.value, Symbol):
        return False
    return i + 1 < len(args) and args[i + 1].name is None


def pair_arguments(head: str | None, args) -> tuple[Arg, ...]:
    """Positional `'name, value` pairs become named arguments, except under `morph` and
    for `sync`'s timing keywords with their specs. Everything else is left as written."""
    for a in args:
        if a.name is None and isinstance(a.value, Symbol):
            break
    else:
        return tuple(args)
    out: list[Arg] = []
    i, n = 0, len(args)
    while i < n:
        a = args[i]
        if head == "sync" and a.name is None and isinstance(a.value, Symbol) and a.value.name in TIMING_KEYWORDS:
            count = TIMING_KEYWORDS[a.value.name]
            out.append(a)
            j = i + 1
            while j < n and j <= i + count and args[j].name is None:
                out.append(args[j])
                j += 1
            i = j
            continue
        if pairs_here(head, args, i):
            value = args[i + 1].value
            end = getattr(value, "closes_at", None) or _end(value)
            out.append(Arg(a.value.name, value, Span(a.span.file, a.span.line, a.span.column, *end)))
            i += 2
            continue
        out.append(a)
        i += 1
    return tuple(out)


def _end(node: Expr) -> tuple[int, int]:
    """Where a node's text ends (its last argument's end, for an application)."""
    while True:
        closes = getattr(node, "closes_at", None)
        if closes:
            return closes
        args = getattr(node, "args", ())
        if not args:
            return node.span.end_line or node.span.line, node.span.end_column or node.span.column + 1
        node = args[-1].value


def shape(node) -> object:
    """The tree without its file positions: what two notations must agree on."""
    if isinstance(node, Arg):
        return ("arg", node.name, shape(node.value))
    if isinstance(node, (list, tuple)):
        return tuple(shape(n) for n in node)
    if isinstance(node, Node):
        return (type(node).__name__,) + tuple(
            shape(getattr(node, f.name)) if f.name == "args" else getattr(node, f.name)
            for f in fields(node) if f.name not in ("span", "closes_at", "text"))
    return node


def describe(node: Expr) -> str:
    """How a node reads in a message: 'the number 2', 'the rule hot'."""
    match node:
        case Number():
            return f"the number {node.text}"
        case String():
            return f"the string {node.value!r}"
        case Symbol():
            return f"the name '{node.name}"
        case Ref():
            return f"the reference ^{node.name}"
        case Bone():
            return f"the bone !{node.name}"
        case Site():
            return f"the site @{node.name}"
        case Atom():
            return f"the atom .{node.name}"
        case Apply():
            return f"{node.name}(...)" if node.args else node.name
    return type(node).__name__


def as_args(nodes) -> list[Arg]:
    return [n if isinstance(n, Arg) else Arg(None, n, n.span) for n in nodes]


def top_level(items, file: str) -> list:
    """Top-level expressions, with `'name value` read as everywhere else: a named
    argument there has no rule to belong to (E010)."""
    args = pair_arguments(None, as_args(items))
    stray = [a for a in args if a.name is not None]
    if stray:
        raise CompileError([diag.named_argument_outside(a.span, name=a.name) for a in stray])
    return [a.value for a in args]


def unescape(body: str) -> str:
    """A string literal's text: `\\n` and `\\t` are a line break and a tab, `\\x` is x."""
    return re.sub(r"\\(.)", lambda m: {"n": "\n", "t": "\t"}.get(m.group(1), m.group(1)), body)
