"""Inputs with a diagnostic on every line, for `azeec check` at scale (issue 17): each
generator gives n utterances, each with its own misspelt name (so no answer can be reused
from one line to the next) near a real one (so each diagnostic carries a suggestion).
Diagnostics should cost time linear in their number. Not a test module."""
from __future__ import annotations

from _pipeline import unknown_signs   # W101 on each line: bench/check.py's input

RULES = ("big-threatening", "no-worries")


def unknown_rules(n: int) -> str:
    """E101 on each line: an application of a rule that does not exist."""
    return "".join(f"{RULES[i % 2]}x{i}(hot())\n" for i in range(n))


def unknown_morphs(n: int) -> str:
    """E106 on each line: a key on a morph id the morph set does not have."""
    return "".join(f"key(1, cstr(morph('AU12x{i}, .5)))\n" for i in range(n))


def manual_constraints(n: int) -> str:
    """W102 on each line: a manual constraint, kept in the score but not animated."""
    return "".join(f"key(1, cstr(place(), morph('AU12, .{i % 9 + 1})))\n" for i in range(n))


def clamped_morphs(n: int) -> str:
    """W201 on each line: two contributions whose sum passes the morph's range."""
    return "".join(f"key(1, cstr(morph('AU12, 1), morph('AU12, .{i % 9 + 1})))\n" for i in range(n))


FAMILIES = {"unknown-signs": unknown_signs, "unknown-rules": unknown_rules, "unknown-morphs": unknown_morphs,
            "manual-constraints": manual_constraints, "clamped-morphs": clamped_morphs}
