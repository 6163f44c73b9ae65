"""The words the pipeline is parameterised by, as the data files spell them: motion kinds
and eases (templates/motion.toml) and combination policies (templates/combine.toml).
The data layer checks a file against these; the pipeline gives each its meaning."""
from __future__ import annotations

KINDS = ("envelope", "bell", "oscillate", "alternate")
EASES = ("linear", "cubic", "sine", "quintic")
POLICIES = ("sum", "max", "priority")


def check_template(name: str, template: dict) -> str | None:
    """A problem with a motion template, in words, or None."""
    kind = template.get("kind", "envelope")
    if kind not in KINDS:
        return f"motion template {name}: unknown kind {kind!r} (expected one of {', '.join(KINDS)})"
    ease = template.get("ease", "cubic")
    if ease not in EASES:
        return f"motion template {name}: unknown ease {ease!r} (expected one of {', '.join(EASES)})"
    numbers = {"onset": 0.25, "offset": 0.25, "max_share": 0.4, "period": 0.5, "depth": 0.4}
    for key in numbers:
        value = template.get(key, numbers[key])
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
            return f"motion template {name}: {key} must be a non-negative number"
    if not 0 < template.get("max_share", 0.4) <= 0.5:
        return f"motion template {name}: max_share must be in (0, 0.5]"
    if template.get("period", 0.5) < 0.05 or not 0 <= template.get("depth", 0.4) <= 1:
        return f"motion template {name}: period must be at least 0.05 s and depth in [0, 1]"
    if not isinstance(template.get("link", True), bool):
        return f"motion template {name}: link must be true or false"
    return None
