"""Motion templates (templates/motion.toml), read once into `MotionTemplate`s.

A template says how a face block's morphs move between the onset (neutral -> apex)
and the offset (apex -> neutral); the pipeline gives each kind and ease its meaning
(pipeline/motion.py, pipeline/ramps.py). A key never missing from a template is
its default here, in one place.
"""
from __future__ import annotations

from dataclasses import fields

from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.records import stored
from azeec.data.tomlfile import line_of, parse_toml, unknown_keys

KINDS = ("envelope", "bell", "oscillate", "alternate")
EASES = ("linear", "cubic", "sine", "quintic")


@stored(frozen=True, repr=False)
class MotionTemplate:
    """How a face block's morphs move; every field defaults as the file's comment says."""
    kind: str = "envelope"     # envelope | bell | oscillate | alternate
    ease: str = "cubic"        # the shape of every move: linear | cubic | sine | quintic
    onset: float = 0.25        # s, neutral -> apex (alternate: each change of turn's fade)
    offset: float = 0.25       # s, apex -> neutral
    max_share: float = 0.4     # on a short block, onset and offset each take at most this share of it
    period: float = 0.5        # s, one swing (oscillate) or one turn (alternate)
    depth: float = 0.4         # oscillate: the apex swings down to weight * (1 - depth)
    link: bool = True          # false: never joined to the blocks around it by an intermediate block


DEFAULTS = MotionTemplate()
KEYS = tuple(f.name for f in fields(MotionTemplate))
NUMBERS = ("onset", "offset", "max_share", "period", "depth")


def check_template(name: str, template: dict) -> str | None:
    """A problem with a motion template's table, in words, or None."""
    kind = template.get("kind", DEFAULTS.kind)
    if kind not in KINDS:
        return f"motion template {name}: unknown kind {kind!r} (expected one of {', '.join(KINDS)})"
    ease = template.get("ease", DEFAULTS.ease)
    if ease not in EASES:
        return f"motion template {name}: unknown ease {ease!r} (expected one of {', '.join(EASES)})"
    for key in NUMBERS:
        value = template.get(key, getattr(DEFAULTS, key))
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
            return f"motion template {name}: {key} must be a non-negative number"
    if not 0 < template.get("max_share", DEFAULTS.max_share) <= 0.5:
        return f"motion template {name}: max_share must be in (0, 0.5]"
    if template.get("period", DEFAULTS.period) < 0.05 or not 0 <= template.get("depth", DEFAULTS.depth) <= 1:
        return f"motion template {name}: period must be at least 0.05 s and depth in [0, 1]"
    if not isinstance(template.get("link", DEFAULTS.link), bool):
        return f"motion template {name}: link must be true or false"
    return None


def read_motions(text: str, file: str) -> dict[str, MotionTemplate]:
    """Every [motion.NAME] table as a template; any other table or key is an error (E405)."""
    doc = parse_toml(text, file)
    lines = text.splitlines()
    problems = unknown_keys(doc, ("motion",), text, file, diag.unknown_motion_key,
                            "the motion templates (their tables are [motion.NAME])")
    if problems:
        raise CompileError(problems)
    motions = {}
    for name, template in doc.get("motion", {}).items():
        problem = check_template(name, template) if isinstance(template, dict) else f"motion.{name} must be a table"
        if problem:
            raise CompileError(diag.bad_motion_template(Span(file, line_of(lines, f"[motion.{name}]"), 1), problem=problem))
        problems = unknown_keys(template, KEYS, text, file, diag.unknown_motion_key, f"motion template {name}",
                                f"motion.{name}")
        if problems:
            raise CompileError(problems)
        motions[name] = MotionTemplate(**{k: float(v) if k in NUMBERS else v for k, v in template.items()})
    return motions
