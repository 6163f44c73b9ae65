"""What a rule asks of the body, as the checker reads it from a rule and resolve hands it
on in the score's blocks: morph weights, carried manual constraints, motion settings."""
from __future__ import annotations

from azeec.base.diagnostics import Span
from azeec.base.records import record, stored


@stored(frozen=True, repr=False)
class MorphConstraint:
    """`morph 'ID weight`: drive a morph to `weight` at the block's apex."""
    morph: str
    weight: float
    written: str
    span: Span


@stored(frozen=True, repr=False)
class ManualConstraint:
    """A constraint azeec carries but does not animate (`orient`, `place`, a hand morph, a
    FACS head code...), with its arguments as plain data (bones, sides, points, numbers),
    for the steps that will animate the hands, head and eyes."""
    operator: str
    args: tuple[tuple[str | None, object], ...]
    span: Span

    def as_json(self) -> dict:
        return {"op": self.operator, "args": [{"name": n, "value": v} if n else v for n, v in self.args],
                "at": str(self.span)}


@record(frozen=True, repr=False)
class Motion:
    """How a face block moves: a motion template and its phase lengths."""
    template: str = "default"
    onset: float | None = None
    offset: float | None = None
    period: float | None = None
    depth: float | None = None
