"""Natural blinks (`--blinks`): signers blink at prosodic boundaries, so a blink goes
between each two top-level items of the file (its utterances), in the rest between
them, with the `blink` motion template that info-about's BLINK uses. None where an
eyes-closed rule (a face block closing the eyes, AU43) overlaps it."""
from __future__ import annotations

from azeec.base.diagnostics import Span
from azeec.data.constraints import MorphConstraint, Motion
from azeec.pipeline.score import Block, Score

BLINK_DURATION = 0.3          # as info-about's BLINK (templates/structural.azee)
EYE_CLOSURE = ("AU43", "AU43_L", "AU43_R")


def with_blinks(score: Score, spans: list[Span]) -> Score:
    """The score with a BLINK face block centred on each boundary between utterances;
    `spans` are the utterances' places in the source, where each blink is traced."""
    closed = [(b.start, b.end) for b in score.blocks
              if b.kind == "face" and any(m.morph in EYE_CLOSURE and m.weight > 0 for m in b.morphs)]
    blinks = []
    for index, ((_, end), (start, _)) in enumerate(zip(score.utterances, score.utterances[1:])):
        middle = 0.5 * (end + start)
        t0, t1 = middle - 0.5 * BLINK_DURATION, middle + 0.5 * BLINK_DURATION
        if any(a < t1 and t0 < b for a, b in closed):
            continue
        span = spans[index + 1]
        blinks.append(Block("face", "BLINK", t0, t1, "<blinks>", span, span,
                            (MorphConstraint("AU43", 1.0, "AU43", span),), Motion("blink"),
                            path=("<blinks>",), utterance=index + 1))
    if not blinks:
        return score
    blocks = sorted(score.blocks + tuple(blinks), key=lambda b: (b.start, b.end, b.kind, b.label, b.defined_at))
    return Score(tuple(blocks), score.duration, score.utterances, score.diagnostics)
