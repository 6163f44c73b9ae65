"""Combination policies (templates/combine.toml, or the user's --combine FILE), read once
into a `Combine`: how concurrent contributions to one morph combine, per morph, and each
rule's priority. The pipeline gives each policy its meaning (pipeline/combine.py)."""
from __future__ import annotations

import math
from dataclasses import field

from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.records import stored
from azeec.data.morphset import load_morphset
from azeec.data.suggestions import did_you_mean
from azeec.data.tomlfile import line_of, parse_toml, unknown_keys

POLICIES = ("sum", "max", "priority")
DEFAULT_POLICY = "sum"      # the seed's weighted sum, for a morph in no group and a group with no policy
DEFAULT_PRIORITY = 0.0      # a rule [priority] does not name


@stored(frozen=True, repr=False)
class Combine:
    """The policies of one combination file."""
    default: str = DEFAULT_POLICY
    morphs: dict[str, str] = field(default_factory=dict)       # morph -> its group's policy
    groups: dict[str, str] = field(default_factory=dict)       # morph -> its group's name
    priority: dict[str, float] = field(default_factory=dict)   # rule -> priority

    def policy(self, morph: str) -> str:
        return self.morphs.get(morph, self.default)

    def priority_of(self, rule: str) -> float:
        return self.priority.get(rule, DEFAULT_PRIORITY)


def read_combine(text: str, file: str, rules) -> Combine:
    """The policies of a combination file; `rules`: the rule names [priority] may use."""
    doc = parse_toml(text, file, diag.malformed_combine_toml)
    lines = text.splitlines()
    problems = unknown_keys(doc, ("default", "group", "priority"), text, file, diag.unknown_combine_key, "a combination file")
    policies = {"default": doc.get("default", DEFAULT_POLICY)}
    groups = doc.get("group", {})
    if not isinstance(groups, dict):
        raise CompileError(diag.groups_not_tables(Span(file, 1, 1)))
    for name, group in groups.items():
        if isinstance(group, dict):
            problems += unknown_keys(group, ("policy", "morphs"), text, file, diag.unknown_combine_key, f"[group.{name}]",
                                     f"group.{name}")
    if problems:
        raise CompileError(problems)
    for name, group in groups.items():
        where = Span(file, line_of(lines, f"[group.{name}]"), 1)
        if not isinstance(group, dict) or not isinstance(group.get("morphs"), list):
            raise CompileError(diag.group_without_morphs(where, name=name))
        policies[f"group:{name}"] = group.get("policy", DEFAULT_POLICY)
    for key, policy in policies.items():
        if policy not in POLICIES:
            raise CompileError(diag.unknown_combination_policy(Span(file, line_of(lines, "default") if key == "default" else 1, 1),
                                                               policy=policy, group=key.replace('group:', ''),
                                                               policies=', '.join(POLICIES)))
    morphset = load_morphset()
    by_morph: dict[str, str] = {}
    for name, group in groups.items():
        where = Span(file, line_of(lines, f"[group.{name}]"), 1)
        for written in group["morphs"]:
            morph = morphset.canonical(written) if isinstance(written, str) else None
            if morph is None:
                close = morphset.suggestions(written) if isinstance(written, str) else []
                raise CompileError(diag.group_unknown_morph(where, name=name, written=written,
                                                            hint=("did you mean " + " or ".join(close) + "?") if close
                                         else "`azeec morphs` lists the morph ids"))
            if morph in by_morph:
                raise CompileError(diag.morph_two_groups(where, morph=morph, group=by_morph[morph], group2=name))
            by_morph[morph] = name
    priority = doc.get("priority", {})
    if not isinstance(priority, dict) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in priority.values()):
        raise CompileError(diag.bad_priority_table(Span(file, line_of(lines, "[priority]"), 1)))
    for rule in priority:
        if rule not in rules:
            raise CompileError(diag.priority_unknown_rule(Span(file, line_of(lines, rule), 1), rule=rule,
                                                          hint=did_you_mean(rule, rules) or "`azeec rules` lists the rules"))
    return Combine(policies["default"], {m: policies[f"group:{g}"] for m, g in by_morph.items()}, by_morph,
                   {k: float(v) for k, v in priority.items()})
