"""The AZee syntax tree shared by both notations.

A node is what the source says, not what it means: `Apply` is any named
operator or rule applied to arguments, whether written `:info-about` with
indented lines or `info-about(topic: x, info: y)`. Every node keeps its span.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .diagnostics import Span


@dataclass(frozen=True)
class Node:
    span: Span


@dataclass(frozen=True)
class Number(Node):
    value: float
    text: str


@dataclass(frozen=True)
class String(Node):
    value: str


@dataclass(frozen=True)
class Symbol(Node):
    """A quoted name, `'smile`: a morph id, a block label, a parameter, a spec."""
    name: str


@dataclass(frozen=True)
class Ref(Node):
    """`^name`: a parameter of the enclosing rule or a named signing-space point."""
    name: str


@dataclass(frozen=True)
class Bone(Node):
    """`!index`: a skeleton bone (manual articulation; carried, not animated)."""
    name: str


@dataclass(frozen=True)
class Site(Node):
    """`@FH`: a body site (manual articulation; carried, not animated)."""
    name: str


@dataclass(frozen=True)
class Atom(Node):
    """`.nb-5`: a dotted atom."""
    name: str


@dataclass(frozen=True)
class Arg:
    """One argument: positional when `name` is None."""
    name: str | None
    value: "Expr"
    span: Span


@dataclass(frozen=True)
class Apply(Node):
    """A rule, sign or native operator applied to its arguments. `span` is the name;
    `closes_at` (line, column) is just past the closing parenthesis, when written."""
    name: str
    args: tuple[Arg, ...] = ()
    closes_at: tuple[int, int] | None = field(default=None, compare=False, repr=False)


Expr = Number | String | Symbol | Ref | Bone | Site | Atom | Apply


@dataclass(frozen=True)
class Definition:
    """`name` followed by `azop ...` in a template file."""
    name: str
    body: Apply
    span: Span
    doc: str


@dataclass(frozen=True)
class Module:
    """A parsed file: its top-level utterances (or definitions, for templates)."""
    file: str
    notation: str
    utterances: tuple[Expr, ...]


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
