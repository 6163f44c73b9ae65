"""Timing: scores under construction (fragments) and how syncs and series move them.

A `Fragment` is a score in local time; a sync places each labelled part where its
boundaries say (`place`: shifted, or stretched between a start and an end), a series
one after another; each block is made once, when its utterance is laid out (`laid_out`).
"""
from __future__ import annotations

import math
from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_DURATION
from azeec.data import nodes as n
from azeec.pipeline.score import STILL, Block


class Part:
    """A block as a rule made it, in local time: what the score's `Block` will hold, once
    its sync and series parts are laid out (its times, its label, its utterance)."""

    __slots__ = ("kind", "label", "start", "end", "rule", "origin", "defined_at", "morphs", "motion", "manual",
                 "path", "placement")

    def __init__(self, kind: str, duration: float, rule: str, origin: Span, defined_at: Span, morphs=(),
                 motion=STILL, manual=(), path=(), placement=None):
        self.kind, self.label, self.start, self.end = kind, "", 0.0, duration
        self.rule, self.origin, self.defined_at = rule, origin, defined_at
        self.morphs, self.motion, self.manual, self.path, self.placement = morphs, motion, manual, path, placement

    def block(self, start: float, end: float, label: str, utterance: int) -> Block:
        return Block(self.kind, label, start, end, self.rule, self.origin, self.defined_at, self.morphs,
                     self.motion, self.manual, self.path, utterance, self.placement)


class Fragment:
    """A score under construction: parts in local time and their extent. Its pieces are
    parts and parts placed by a sync or a series (`Placed`): moving a part wraps it, and
    each block is made once, at its final times (`laid_out`), however deep syncs nest.
    Not changed once made (plain slots, not a frozen dataclass: resolve makes one per
    rule application and sync)."""

    __slots__ = ("blocks", "start", "end", "count")

    def __init__(self, blocks: tuple, start: float, end: float, count: int = 0):
        self.blocks: tuple[Part | Placed, ...] = blocks
        self.start, self.end = start, end
        self.count = count      # parts in it, placed parts' included


class Placed:
    """A part of a sync or series: its fragment, the move that places it, its label."""

    __slots__ = ("fragment", "at", "label")

    def __init__(self, fragment: Fragment, at, label: str):
        self.fragment, self.at, self.label = fragment, at, label


def laid_out(fragment: Fragment) -> list[tuple[Part, float, float, str]]:
    """(part, start, end, label) of every part, in order: each placed part's move
    applied to its parts' times, innermost first, and its label appended to theirs, as
    moving a copy of them at each level would. Labels alike are one string."""
    found: list[tuple[Part, float, float, str]] = []
    _walk(fragment.blocks, (), found, {})
    return found


def _walk(pieces, moves: tuple, found: list, labels: dict) -> None:
    """laid_out over pieces under `moves` ((move, label), innermost first); a module
    function, not a closure: a compile leaves no cycles for the paused collector."""
    for piece in pieces:
        if type(piece) is Placed:
            _walk(piece.fragment.blocks, ((piece.at, piece.label),) + moves, found, labels)
            continue
        start, end, label = piece.start, piece.end, piece.label
        for at, outer in moves:
            start, end = at(start), at(end)
            if label:
                joined = labels.get((label, outer))
                if joined is None:
                    joined = labels[label, outer] = f"{label}.{outer}"
                label = joined
            else:
                label = outer
        found.append((piece, start, end, label))


def move(dt: float, scale: float = 1.0, pivot: float = 0.0):
    """A move in time: stretched by `scale` about `pivot`, then shifted by `dt`."""
    if dt == 0.0 and scale == 1.0:
        return stay

    def at(t: float) -> float:
        return pivot + (t - pivot) * scale + dt
    return at


def stay(t: float) -> float:
    return t


EMPTY = Fragment((), 0.0, 0.0)


def place(fragment: Fragment, part: n.SyncBlock, placed: dict[str, Fragment]):
    """The move that puts a sync's block where its boundaries say."""
    start = boundary(part.start, placed) if part.start is not None else None
    end = boundary(part.end, placed) if part.end is not None else None
    length = fragment.end - fragment.start
    if start is not None and end is not None:
        if end < start:
            raise CompileError(diag.block_ends_before_start(part.end.span, label=part.label, seconds=start - end))
        scale = (end - start) / length if length > 0 else 1.0
        return move(start - fragment.start, scale, pivot=fragment.start)
    if start is not None:
        return move(start - fragment.start)
    if end is not None:
        return move(end - fragment.end)
    return move(-fragment.start)


def boundary(bound: n.Boundary, placed: dict[str, Fragment]) -> float:
    anchor = placed[bound.label].start if bound.edge == "start" else placed[bound.label].end
    return anchor + bound.offset


def letters(index: int) -> str:
    """0 -> A, 25 -> Z, 26 -> AA: the labels of a series' items."""
    label = ""
    index += 1
    while index:
        index, rest = divmod(index - 1, 26)
        label = chr(ord("A") + rest) + label
    return label


def check_times(fragment: Fragment, blocks: list[tuple[Block, float, float, str]], span: Span) -> None:
    """E117: times must stay finite and within MAX_DURATION (float32 in the file); `blocks`:
    the fragment laid out."""
    times = [fragment.start, fragment.end] + [t for _, start, end, _ in blocks for t in (start, end)]
    bad = None
    if not (all(map(math.isfinite, times)) and max(map(abs, times)) <= MAX_DURATION):   # then find the first
        bad = next((t for t in times if not (math.isfinite(t) and abs(t) <= MAX_DURATION)), None)
    if bad is not None or not fragment.end - fragment.start <= MAX_DURATION:
        shown = bad if bad is not None else fragment.end - fragment.start
        raise CompileError(diag.time_out_of_range(span, time=shown, limit=MAX_DURATION))
