"""The score: what resolve hands to schedule.

Timed blocks, in seconds, each carrying morph constraints (a face block), a
lexical sign (a sign block), a hold (a hold block: nothing moves) or only
manual constraints (a manual block), and remembering the source that produced it.
"""
from __future__ import annotations

from azeec.base.diagnostics import Diagnostic, Span
from azeec.base.records import record
from azeec.data.constraints import ManualConstraint, MorphConstraint, Motion


STILL = Motion()     # the motion of a block that has none of its own (a sign, a hold): one, shared


@record(frozen=True, slots=True, repr=False)
class Block:
    """A timed block: when it plays, what it moves, and the source that made it."""
    kind: str                 # "face" | "sign" | "hold" | "manual"
    label: str                # AZee block name, child.parent, e.g. "MOUTH" or "hot.SIG"
    start: float
    end: float
    rule: str                 # the rule whose definition made the block (or the sign's gloss)
    origin: Span              # the rule application in the user's source
    defined_at: Span          # where the block is written (template or source)
    morphs: tuple[MorphConstraint, ...] = ()
    motion: Motion = STILL
    manual: tuple[ManualConstraint, ...] = ()   # carried, not animated
    path: tuple[str, ...] = ()     # rules enclosing this block, outermost first
    utterance: int = 0             # which utterance of the file it belongs to
    placement: str | None = None   # a sign's point in the signing space (`:personne(loc)`)

    @property
    def duration(self) -> float:
        return self.end - self.start


@record(slots=True, eq=False, repr=False)
class Score:
    """What resolve hands schedule: every block, when each utterance plays, the warnings."""
    blocks: tuple[Block, ...]
    duration: float
    utterances: tuple[tuple[float, float], ...] = ()
    diagnostics: tuple[Diagnostic, ...] = ()

    def face_blocks(self) -> list[Block]:
        return [b for b in self.blocks if b.kind == "face"]

    def sign_blocks(self) -> list[Block]:
        return [b for b in self.blocks if b.kind == "sign"]
