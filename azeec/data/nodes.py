"""The checked tree: what the checker (checker.py) makes of the syntax tree, and what
resolve evaluates.

Every native operator is read once, into a node that holds its parts already
checked: a `sync`'s labelled blocks and boundaries, a `key`'s duration, options and
constraints, a `morph`'s id and weight. A rule application holds its arguments
already bound to the rule's parameters. Only `^references` are left to evaluation,
which is all an application changes.
"""
from __future__ import annotations

from dataclasses import field

from azeec.base.diagnostics import Span
from azeec.base.records import stored
from azeec.data.constraints import ManualConstraint, MorphConstraint, Motion

# -- values a node may stand for, besides numbers, strings and scores ------------------


@stored(eq=False, repr=False)
class Quoted:
    """A quoted name, `'smile`: a morph id, a motion template, a key option value."""
    name: str
    span: Span


@stored(eq=False, repr=False)
class Point:
    """A point of the signing space: `^Rssp`, `Lssp`, or a named placement (`loc`)."""
    name: str


@stored(eq=False, repr=False)
class Side:
    """`L`, `R` (left, right) or `s`, `w` (strong, weak hand): not signs."""
    name: str


@stored(eq=False, repr=False)
class AtomValue:
    """`.nb-5`: where a score is expected, the lexical sign the lexicon's [atoms] names."""
    name: str
    span: Span


@stored(eq=False, repr=False)
class Carried:
    """A manual value (a bone, a site, `dir !palm L`), kept as plain data."""
    data: object


@stored(eq=False, repr=False)
class Constraints:
    """The morph and manual constraints a `cstr` fixes, worked out once."""
    morphs: tuple[MorphConstraint, ...] = ()
    manual: tuple[ManualConstraint, ...] = ()


SIDES = frozenset({"L", "R", "s", "w"})
# Signing-space points known to AZee (^Rssp is the right signing space).
SPACE_POINTS = frozenset({"Rssp", "Lssp", "Cssp", "Sssp"})


# -- nodes -----------------------------------------------------------------------------

@stored(eq=False, repr=False)
class Const:
    """A literal, already read (a number, string, quoted name, point, side, atom)."""
    value: object
    span: Span
    written: str = ""   # how a message names it


@stored(eq=False, repr=False)
class Param:
    """`^name`: a parameter of the enclosing rule."""
    name: str
    span: Span


@stored(eq=False, repr=False)
class Call:
    """A rule application. `args` follows the rule's parameters: (name, node) for each
    parameter given, a tuple of nodes for a variadic one; defaults are the rule's."""
    rule: str
    args: tuple[tuple[str, object], ...]
    span: Span


@stored(eq=False, repr=False)
class SignNode:
    """A lexical sign (known or not: `known` says), with its placement if given."""
    gloss: str
    known: bool
    placement: object | None
    span: Span


@stored(eq=False, repr=False)
class MorphNode:
    """`morph 'ID W`: `morph` is the checked id, or None when the id is a ^reference;
    `carried` names the region of a hand, body, head or eye morph (not animated)."""
    morph: str | None
    id_node: object
    weight: object
    span: Span
    carried: str | None = None


@stored(eq=False, repr=False)
class CstrNode:
    """`cstr ...`: the constraints of one key, morphs and manual ones."""
    items: tuple[object, ...]
    span: Span
    fixed: Constraints | None = None   # worked out once when nothing in it is a ^reference


@stored(eq=False, repr=False)
class ManualNode:
    """A manual operator (`orient`, `place`, `dir`, ...) with its checked arguments."""
    operator: str
    args: tuple[tuple[str | None, object], ...]
    span: Span


@stored(eq=False, repr=False)
class BoneNode:
    """`!index L 2` (kind bone) or `@I_TIP(s)` (kind site) with its arguments."""
    kind: str
    name: str
    args: tuple[tuple[str | None, object], ...]
    span: Span


@stored(eq=False, repr=False)
class KeyNode:
    """`key D 'motion 'NAME ... cstr ...`: a face block."""
    duration: object
    options: tuple[tuple[str, object, Span], ...]
    constraints: tuple[object, ...]
    span: Span
    fixed: tuple[float, Motion, Constraints] | None = None


@stored(eq=False, repr=False)
class Boundary:
    """'LABEL:start:OFFSET or 'LABEL:end:OFFSET."""
    label: str
    edge: str
    offset: float
    span: Span


@stored(eq=False, repr=False)
class SyncBlock:
    """One labelled block of a `sync`, with its boundaries if given."""
    label: str
    value: object
    span: Span
    start: Boundary | None = None
    end: Boundary | None = None


@stored(eq=False, repr=False)
class SyncNode:
    """`sync 'A x 'B y ...`: blocks placed against each other in time."""
    blocks: tuple[SyncBlock, ...]
    span: Span


@stored(eq=False, repr=False)
class HoldNode:
    """`hold D`: a hold block of D seconds; nothing moves."""
    duration: object
    span: Span


@stored(eq=False, repr=False)
class SeriesNode:
    """`series ^items 'gap S`: the items one after another, S seconds apart."""
    items: object
    gap: object
    span: Span


@stored(eq=False, repr=False)
class Nothing:
    """The empty score."""
    span: Span


@stored(eq=False, repr=False)
class RuleParam:
    """A parameter of a rule, read once when the library loads."""
    name: str
    default: object | None       # a checked node; None: 'nodefault (or 'variadic)
    variadic: bool = False       # takes every remaining item: each-of(a(), b(), c(), ...)
    point: bool = False          # a signing-space point: a bare Rssp (or any name) is the point

    def shown(self) -> str:
        return f"{self.name}..." if self.variadic else self.name if self.default is None else f"{self.name}?"


@stored(eq=False, repr=False)
class Rule:
    """A rule of the library: its parameters and its checked body."""
    name: str
    params: tuple[RuleParam, ...]
    body: object                   # checked node (None until the library is checked)
    doc: str
    span: Span
    group: str = ""                # the file it comes from: facial, structural, ...
    alias_of: str | None = None    # a rule that only applies another one, unchanged
    definition: object = field(default=None, compare=False, repr=False)   # the syntax tree

    def signature(self) -> str:
        return f"{self.name}({', '.join(p.shown() for p in self.params)})"


def data_of(value) -> object:
    """A value as plain data, for a carried constraint's arguments in the score JSON."""
    match value:
        case bool():
            return value
        case int() | float() | str():
            return value
        case Quoted():
            return "'" + value.name
        case Point():
            return {"point": value.name}
        case Side():
            return {"side": value.name}
        case AtomValue():
            return "." + value.name
        case Carried():
            return value.data
        case tuple():
            return [data_of(v) for v in value]
    return {"value": type(value).__name__.lower()}


def bone_dict(kind: str, name: str, args) -> dict:
    """`!index L 2` as {"bone": "index", "side": "L", "args": [2]}; `args` are (name, data)."""
    data: dict = {kind: name}
    rest = []
    for arg_name, value in args:
        if isinstance(value, dict) and set(value) == {"side"} and "side" not in data and arg_name is None:
            data["side"] = value["side"]
        else:
            rest.append({"name": arg_name, "value": value} if arg_name else value)
    if rest:
        data["args"] = rest
    return data


def op_dict(operator: str, args) -> dict:
    """A manual operator used as a value (`dir !palm L`); `args` are (name, data)."""
    return {"op": operator, "args": [{"name": k, "value": v} if k else v for k, v in args]}
