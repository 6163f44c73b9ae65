"""Motion templates and intermediate blocks: the ramps each face block gives
its morphs, and the transitions that link one block to the next.

A template (templates/motion.toml) is data; its `kind` says how the block's
morphs move between the onset (neutral -> apex) and the offset (apex ->
neutral): they hold (`envelope`), peak once (`bell`), swing (`oscillate`) or
take turns (`alternate`). Linking follows the intermediate-block algorithm
(Sharma & Filhol, SCA '23): each block links to the earliest block starting
after it ends; when the gap is short the face moves from the first apex to the
second without passing through neutral.
"""
from __future__ import annotations

import bisect
import math
import struct
from dataclasses import field

import numpy as np

from azeec.base.records import record
from azeec.data.motions import MotionTemplate
from azeec.pipeline.ramps import Ramp
from azeec.pipeline.score import Block

# The shortest move azeec writes: a glTF key cannot hold a jump, and a face
# cannot change in less than about a frame at 60 fps.
MIN_PHASE = 1.0 / 60.0


_FLOAT32 = struct.Struct("<f")


def f32(t: float) -> float:
    """Times as the file stores them, so keys land exactly on ramp ends: a float32, rounded as
    numpy rounds (a C cast), by struct, which takes a quarter of numpy's time for one number."""
    try:
        return _FLOAT32.unpack(_FLOAT32.pack(t))[0]
    except OverflowError:     # beyond float32's range, where numpy gives inf
        return float(np.float32(t))


@record(eq=False, repr=False)
class BlockMotion:
    """A face block's ramps per morph, in time order, onset first."""
    block: Block
    ease: str
    apex_start: float
    apex_end: float
    ramps: dict[str, list[Ramp]] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=dict)
    linkable: bool = True     # `link = false` in its template: never joined to another block
    start: float = 0.0        # the block's start and end as the file stores them (f32)
    end: float = 0.0


def swings(block: Block, template: MotionTemplate) -> int:
    """How many cycles (oscillate) or turns (alternate) the block's morphs make, all
    together: what block_motion builds a ramp pair for, counted before it does."""
    if template.kind not in ("oscillate", "alternate"):
        return 0
    hold = max(0.0, float(block.end) - float(block.start))
    period = max(_option(block, template, "period"), MIN_PHASE)
    cycles = min(math.floor(hold / period + 0.5), math.floor(hold / (2 * MIN_PHASE)))
    return max(0, cycles) * max(1, len(_weights(block)))


def block_motion(block: Block, template: MotionTemplate) -> BlockMotion:
    """The ramps of one face block under its motion template; none for a block
    too short to show (under two frames), which schedule reports."""
    kind, ease = template.kind, template.ease
    start, end = f32(block.start), f32(block.end)
    duration = end - start
    if duration < 2 * MIN_PHASE:
        return BlockMotion(block, ease, start, end, weights=_weights(block), start=start, end=end)
    share = template.max_share * duration
    onset = min(template.onset, share)
    offset = min(template.offset, share)
    if block.motion.onset is not None or block.motion.offset is not None:
        # phases the rule asks for are kept, only scaled down if they overlap
        onset = block.motion.onset if block.motion.onset is not None else onset
        offset = block.motion.offset if block.motion.offset is not None else offset
        if onset + offset > duration:
            onset, offset = (duration * onset / (onset + offset), duration * offset / (onset + offset))
    onset, offset = max(onset, MIN_PHASE), max(offset, MIN_PHASE)
    if onset + offset > duration:
        onset = offset = 0.5 * duration
    if kind == "bell":
        onset = offset = 0.5 * duration
    apex_start, apex_end = f32(start + onset), f32(end - offset)
    motion = BlockMotion(block, ease, apex_start, apex_end, weights=_weights(block),
                         linkable=template.link, start=start, end=end)
    turns_fit = apex_end - apex_start >= 2 * MIN_PHASE * len(motion.weights)
    if kind == "alternate" and len(motion.weights) > 1 and turns_fit:
        _alternate(motion, template)
        return motion
    for morph, w in motion.weights.items():
        ramps = [Ramp(start, apex_start, 0.0, w, ease)]
        if kind == "oscillate":
            ramps += _swing(apex_start, apex_end, w, _option(block, template, "period"),
                            _option(block, template, "depth"), ease)
        ramps.append(Ramp(apex_end, end, w, 0.0, ease))
        motion.ramps[morph] = ramps
    return motion


def _weights(block: Block) -> dict[str, float]:
    """Each morph's apex weight in the block (a morph named twice adds up)."""
    weights: dict[str, float] = {}
    for constraint in block.morphs:
        weights[constraint.morph] = weights.get(constraint.morph, 0.0) + constraint.weight
    return {m: w for m, w in weights.items() if w != 0}


def _option(block: Block, template: MotionTemplate, name: str) -> float:
    """A key option ('period, 'depth) where the rule gives one, else the template's."""
    value = getattr(block.motion, name)
    return float(value if value is not None else getattr(template, name))


def _swing(a: float, b: float, w: float, period: float, depth: float, ease: str) -> list[Ramp]:
    """Whole cycles apex -> apex*(1-depth) -> apex filling the hold."""
    cycles = min(int(math.floor((b - a) / period + 0.5)), int((b - a) / (2 * MIN_PHASE)))
    if cycles < 1 or depth == 0:
        return []
    cycle = (b - a) / cycles
    low = w * (1.0 - depth)
    ramps = []
    for i in range(cycles):
        t0 = a + i * cycle
        mid, t1 = f32(t0 + 0.5 * cycle), f32(t0 + cycle)
        ramps += [Ramp(f32(t0), mid, w, low, ease), Ramp(mid, t1, low, w, ease)]
    return ramps


def _alternate(motion: BlockMotion, template: MotionTemplate) -> None:
    """The morphs take turns through the hold; each change is an eased cross-fade."""
    morphs = list(motion.weights)
    a, b = motion.apex_start, motion.apex_end
    turns = max(len(morphs), int(math.floor((b - a) / _option(motion.block, template, "period") + 0.5)))
    turns = min(turns, max(len(morphs), int((b - a) / (2 * MIN_PHASE))))
    turn = (b - a) / turns
    fade = max(min(template.onset, 0.5 * turn), min(MIN_PHASE, 0.5 * turn))
    start, end, ease = motion.start, motion.end, motion.ease
    active = [morphs[i % len(morphs)] for i in range(turns)]
    for morph in morphs:
        w = motion.weights[morph]
        ramps: list[Ramp] = []
        on = False
        for i, who in enumerate(active):
            boundary = a + i * turn
            if who == morph and not on:
                ramps.append(Ramp(start, a, 0.0, w, ease) if i == 0 else
                             Ramp(f32(boundary - 0.5 * fade), f32(boundary + 0.5 * fade), 0.0, w, ease))
                on = True
            elif who != morph and on:
                ramps.append(Ramp(f32(boundary - 0.5 * fade), f32(boundary + 0.5 * fade), w, 0.0, ease))
                on = False
        if on:
            ramps.append(Ramp(b, end, w, 0.0, ease))
        if ramps:
            motion.ramps[morph] = ramps


def link(motions: list[BlockMotion], max_gap: float) -> list[tuple[BlockMotion, BlockMotion]]:
    """Intermediate blocks: join each block to the earliest one starting after it
    ends, when the gap is at most `max_gap` seconds; returns the links made.
    Several blocks ending together (the phases of one rule) may all lead into
    the same next block."""
    order = sorted((m for m in motions if m.ramps and m.linkable), key=lambda m: (m.start, m.end, m.block.label))
    starts = [m.start for m in order]
    links = []
    for first in order:
        j = bisect.bisect_left(starts, first.end - 1e-9)
        while j < len(order) and starts[j] - first.end <= max_gap + 1e-9:
            if order[j] is not first and order[j].block.utterance == first.block.utterance:
                links.append((first, order[j]))   # the earliest start (order breaks ties)
                break
            j += 1
    leading: dict[int, tuple[BlockMotion, list[BlockMotion]]] = {}
    for first, second in links:
        leading.setdefault(id(second), (second, []))[1].append(first)
    for second, firsts in leading.values():
        _join(firsts, second)
    return links


def _join(firsts: list[BlockMotion], second: BlockMotion) -> None:
    """Replace the firsts' offsets and second's onsets by eased transitions
    ending at second's apex: their sum moves from one apex to the next without
    dropping to neutral."""
    t1 = second.apex_start
    t0 = min(f.apex_end for f in firsts)
    ease = second.ease
    for first in firsts:
        for ramps in first.ramps.values():
            last = ramps[-1]
            if last.t1 == first.end and last.v1 == 0.0 and last.t0 >= first.apex_end - 1e-9:
                ramps[-1] = Ramp(first.apex_end, t1, last.v0, 0.0, ease)
    for ramps in second.ramps.values():
        head = ramps[0]
        if head.t0 == second.start and head.v0 == 0.0 and head.t1 <= t1 + 1e-9:
            ramps[0] = Ramp(t0, t1, 0.0, head.v1, ease)
