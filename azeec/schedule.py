"""Schedule: give every morph a weight curve from the score's face blocks.

Each face block rises from neutral to its apex over its onset, holds, and
returns over its offset, ending with the block (the motion template says how
long and with which ease). Concurrent contributions to a morph add up, as in
the seed's v' = v + sum(a_j dv_j); a negative net weight goes to the morph's
antagonist; the sum is clamped to the morph's range, and each clamp is
reported with the rules that caused it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .curves import Contribution, Envelope, MorphCurve, Ramp
from .diagnostics import Diagnostic, warning
from .library import Library
from .morphset import MorphSet
from .score import Block, Score


@dataclass(frozen=True)
class Timeline:
    """The scheduled animation: one curve per morph that moves."""
    duration: float
    curves: dict[str, MorphCurve]
    diagnostics: tuple[Diagnostic, ...] = ()

    def weights(self, t: float) -> dict[str, float]:
        return {m: float(c.value(t)[0]) for m, c in self.curves.items()}


def block_envelope(block: Block, weight: float, library: Library) -> Envelope:
    """Neutral -> apex -> neutral within the block, per its motion template."""
    template = library.motions[block.motion.template]
    share = float(template.get("max_share", 0.5)) * block.duration
    onset = min(block.motion.onset if block.motion.onset is not None else float(template["onset"]), share)
    offset = min(block.motion.offset if block.motion.offset is not None else float(template["offset"]), share)
    ease = template.get("ease", "cubic")
    start, end = _f32(block.start), _f32(block.end)
    return Envelope((Ramp(start, _f32(block.start + onset), 0.0, weight, ease),
                     Ramp(_f32(block.end - offset), end, weight, 0.0, ease)))


def _f32(t: float) -> float:
    """Times as the file stores them, so keys land exactly on ramp ends."""
    return float(np.float32(t))


def schedule(score: Score, library: Library, morphset: MorphSet) -> Timeline:
    own: dict[str, list[Contribution]] = {}
    for block in score.face_blocks():
        for constraint in block.morphs:
            if constraint.weight == 0:
                continue
            envelope = block_envelope(block, constraint.weight, library)
            own.setdefault(constraint.morph, []).append(
                Contribution(envelope, constraint.weight, block.rule, str(block.origin), block.label))
    curves: dict[str, MorphCurve] = {}
    for morph in morphset.morphs:
        antagonist = morph.antagonist
        mine = tuple(own.get(morph.id, ()))
        borrowed = tuple(own.get(antagonist, ())) if antagonist else ()
        if antagonist:
            borrowed = borrowed if any(c.weight < 0 for c in borrowed) else ()
        if not mine and not borrowed:
            continue
        curve = MorphCurve(morph.id, mine, antagonist, borrowed, morph.low, morph.high)
        if not _moves(curve):
            continue
        curves[morph.id] = curve
    diagnostics = [d for curve in curves.values() for d in clamp_warnings(curve)]
    return Timeline(score.duration, curves, tuple(diagnostics))


def _moves(curve: MorphCurve) -> bool:
    knots = curve.knots()
    t = np.linspace(knots[0], knots[-1], 257)
    return bool(np.any(np.abs(curve.value(t)) > 1e-9))


def clamp_warnings(curve: MorphCurve) -> list[Diagnostic]:
    """One warning per stretch of time where the sum leaves the morph's range."""
    knots = curve.knots()
    t = np.linspace(knots[0], knots[-1], 2049)
    raw, _ = curve.raw(t)
    out = (raw > curve.high + 1e-9) | (raw < curve.low - 1e-9)
    found: list[Diagnostic] = []
    i = 0
    while i < len(t):
        if not out[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(t) and out[j + 1]:
            j += 1
        stretch = slice(i, j + 1)
        excess = np.where(raw[stretch] > curve.high, raw[stretch] - curve.high, curve.low - raw[stretch])
        worst = i + int(np.argmax(excess))
        at = float(t[worst])
        bound = curve.high if raw[worst] > curve.high else curve.low
        active = [c for c in curve.sources() if c.envelope.start <= at <= c.envelope.end]
        names = ", ".join(f"{c.rule} ({c.origin})" for c in active) or "?"
        found.append(warning(
            "W201", f"morph {curve.morph} sums to {raw[worst]:.2f} at {at:.2f} s and is clamped to {bound:g} "
            f"from {t[i]:.2f} s to {t[j]:.2f} s; rules: {names}",
            hint="lower a weight, or give the morph another combination policy"))
        i = j + 1
    return found
