"""How resolve's messages name a value that is not where it belongs."""
from __future__ import annotations

from azeec.data import nodes as n
from azeec.data.library import Library


def described(value) -> str:
    """A value's kind, in words."""
    match value:
        case float():
            return f"the number {value:g}"
        case str():
            return f"the string {value!r}"
        case n.Quoted():
            return f"the name '{value.name}"
        case n.Point():
            return f"the point {value.name}"
        case n.Side():
            return f"the side {value.name}"
        case n.AtomValue():
            return f"the atom .{value.name}"
        case n.Carried():
            return "a manual constraint"
        case n.Constraints():
            return "constraints"
        case tuple():
            return f"a list of {len(value)} items"
    return type(value).__name__.lower()


def written(node, value) -> str:
    """How the user wrote a value that is not a score."""
    if isinstance(node, n.Const) and node.written:
        prefix = {float: "the number ", str: "the string "}.get(type(node.value), "")
        if isinstance(node.value, n.Quoted):
            prefix = "the name "
        elif isinstance(node.value, n.AtomValue):
            prefix = "the atom "
        return prefix + node.written
    return described(value)


def atom_hint(value, lib: Library) -> str | None:
    if isinstance(value, n.AtomValue):
        known = ", ".join("." + a for a in sorted(lib.atoms, key=lambda a: (len(a), a))[:6])
        return f"an atom stands for a sign where the lexicon's [atoms] lists it ({known}, ...)"
    return None
