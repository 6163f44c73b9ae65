"""The plan for one avatar: which profile drives each mesh node, and how every AZee morph
is covered there (profiles.py reads the profiles).

Each mesh node picks the profile that matches most of its target names (or the
one forced with --profile / --profile-file), so a FACS-named face and an
ARKit-named tongue mesh are both driven.  Where a profile has no entry for a
morph, or the avatar lacks the entry's targets, the fallbacks of every profile
apply, in this order:

  1. a bilateral morph = its left + right morphs  (AU12 = AU12_L + AU12_R; exact
     when both are exact)
  2. a one-sided morph ~ its bilateral morph at half weight (approximate: both
     sides move)
  3. an alternative ~ its base morph (AU4_a ~ AU4; approximate)

export.bind and the avatar-check command read the plan.
"""
from __future__ import annotations

from dataclasses import field
from pathlib import Path

from azeec.base import cache
from azeec.base.diagnostics import CompileError
from azeec.base.diagnostics import codes as diag
from azeec.base.records import stored
from azeec.data.morphset import MorphSet, load_morphset
from azeec.data.profiles import (APPROX, EXACT, MISSING, RANK, Profile, Symbol, builtin_profiles, corrective_names,
                                 facs_other_symbols, load_profile_file, shipped_texts)


@stored(eq=False, repr=False)
class Resolved:
    """A profile's entry for a morph, as this avatar's targets can play it."""
    quality: str
    targets: tuple[tuple[Symbol, float], ...]   # (symbol, gain)
    note: str = ""


@stored(eq=False, repr=False)
class NodePlan:
    """The profile chosen for one mesh node, and the targets it binds there."""
    node: int
    mesh: int
    names: tuple[str, ...]
    label: str
    profile: Profile | None
    score: int
    symbols: dict[Symbol, list[tuple[int, float]]]   # the profile's symbols on this node: [(index, weight)]
    scores: dict[str, int] = field(default_factory=dict)


@stored(eq=False, repr=False)
class Cover:
    """How one AZee morph is played on this avatar, for `azeec avatar-check`."""
    morph: str
    quality: str
    profile: str | None
    targets: dict[str, float]     # avatar target name -> gain (summed over the bound meshes' names)
    note: str = ""


@stored(eq=False, repr=False)
class Plan:
    """The avatar's morph plan: what plays each morph, node by node."""
    nodes: list[NodePlan]
    resolved: dict[str, dict[str, Resolved]]   # profile name -> morph -> resolution
    coverage: dict[str, Cover]
    forced: bool

    def profile_names(self) -> list[str]:
        return sorted({n.profile.name for n in self.nodes if n.profile is not None})

    def counts(self) -> dict[str, int]:
        out = {EXACT: 0, APPROX: 0, MISSING: 0}
        for c in self.coverage.values():
            out[c.quality] += 1
        return out

    def columns(self, node: NodePlan, morph: str) -> list[tuple[int, float]]:
        """(target index, gain) pairs that one AZee morph drives on one node."""
        if node.profile is None:
            return []
        r = self.resolved[node.profile.name].get(morph)
        if r is None or r.quality == MISSING:
            return []
        out = []
        for symbol, gain in r.targets:
            for index, weight in node.symbols.get(symbol, ()):
                out.append((index, gain * weight))
        return out


def plan(avatar, profile: str | None = None, profile_file: Path | None = None,
         morphset: MorphSet | None = None) -> Plan:
    """Choose a profile for each mesh node of the avatar and resolve every AZee morph.

    With the shipped profiles, the last avatar's plan is kept in azeec's cache, keyed
    by its targets and the profiles' text: planning the built-in bust on every
    compile would cost a tenth of a one-sign run."""
    if profile_file is not None or morphset is not None:
        return _plan(avatar, profile, profile_file, morphset)
    targets = [(t.node, t.mesh, tuple(t.names), _node_label(avatar, t)) for t in avatar.targets]
    expressions = sorted((k, tuple(map(tuple, v))) for k, v in (getattr(avatar, "expressions", {}) or {}).items())
    inputs = [*shipped_texts(), ("--profile", repr(profile)), ("avatar targets", repr(targets)),
              ("avatar expressions", repr(expressions))]
    return cache.cached("plan", inputs, lambda: _plan(avatar, profile, None, None), Plan)


def _plan(avatar, profile: str | None, profile_file: Path | None, morphset: MorphSet | None) -> Plan:
    morphset = morphset or load_morphset()
    candidates = builtin_profiles(morphset)
    forced = None
    if profile_file is not None:
        user = load_profile_file(profile_file, morphset)
        candidates = [p for p in candidates if p.name != user.name] + [user]
        forced = user
    if profile is not None:
        chosen = [p for p in candidates if p.name == profile]
        if not chosen:
            names = sorted(p.name for p in candidates)
            raise CompileError(diag.unknown_profile(name=profile, hint="profiles: " + ", ".join(names)))
        forced = chosen[0]
    binds = getattr(avatar, "expressions", {}) or {}
    nodes = []
    for t in avatar.targets:
        node_binds = {}
        for expr, items in binds.items():
            mine = [(i, w) for n, i, w in items if n == t.node]
            if mine:
                node_binds[expr] = mine
        label = _node_label(avatar, t)
        options = [forced] if forced else candidates
        best = None
        scores = {}
        for p in options:
            symbols = _node_symbols(p, t.names, node_binds)
            used = _used_symbols(p)
            hits = {s: v for s, v in symbols.items() if s in used}
            score = len({i for v in hits.values() for i, _ in v})
            scores[p.name] = score
            if best is None or (score, p.priority) > (best[1], best[0].priority):
                best = (p, score, hits)
        p, score, hits = best
        if score == 0 and not forced:
            p = None
        nodes.append(NodePlan(t.node, t.mesh, t.names, label, p, score, hits, scores))
    resolved: dict[str, dict[str, Resolved]] = {}
    for p in {n.profile.name: n.profile for n in nodes if n.profile is not None}.values():
        available = set()
        for n in nodes:
            if n.profile is p:
                available.update(n.symbols)
        resolved[p.name] = _resolve(p, available, morphset)
    coverage = {}
    for m in morphset.ids:
        cover = None
        for n in nodes:
            if n.profile is None:
                continue
            r = resolved[n.profile.name][m]
            if cover is None or RANK[r.quality] > RANK[cover.quality]:
                cover = Cover(m, r.quality, n.profile.name, {}, r.note)
            elif RANK[r.quality] < RANK[cover.quality] or cover.profile != n.profile.name:
                continue
            for symbol, gain in r.targets:
                for index, weight in n.symbols.get(symbol, ()):
                    name = n.names[index]
                    cover.targets[name] = max(cover.targets.get(name, 0.0), gain * weight)
        coverage[m] = cover or Cover(m, MISSING, None, {}, "")
    return Plan(nodes, resolved, coverage, forced is not None)


def _node_label(avatar, t) -> str:
    gltf = getattr(avatar, "gltf", None)
    if isinstance(gltf, dict):
        node = gltf.get("nodes", [])[t.node]
        mesh = gltf.get("meshes", [])[t.mesh]
        return str(node.get("name") or mesh.get("name") or f"node {t.node}")
    return f"node {t.node}"


def _node_symbols(p: Profile, names, binds):
    symbols = p.symbols(names, binds)
    if p.kind == "facs":
        for k, v in facs_other_symbols(names, p.facs).items():
            symbols.setdefault(k, v)
    return symbols


def _used_symbols(p: Profile) -> set:
    return {s for alts in p.entries.values() for e in alts for s, _ in e.targets} | set(p.vocabulary)


def _resolve(p: Profile, available: set, morphset: MorphSet) -> dict[str, Resolved]:
    out: dict[str, Resolved] = {}
    for m in corrective_names(morphset):     # exactly as mapped, no fallbacks: else the plain sum
        for e in p.entries.get(m, ()):
            if all(s in available for s, _ in e.targets):
                out[m] = Resolved(e.quality, e.targets, e.note)
                break
    partial: dict[str, Resolved] = {}
    for m in morphset.ids:
        for e in p.entries.get(m, ()):
            have = tuple((s, g) for s, g in e.targets if s in available)
            if len(have) == len(e.targets):
                out[m] = Resolved(e.quality, e.targets, e.note)
                break
            if have and m not in partial:
                missing = ", ".join(str(s) for s, _ in e.targets if s not in available)
                partial[m] = Resolved(APPROX, have, f"partial: the avatar lacks {missing}")
    by_id = {x.id: x for x in morphset.morphs}
    # 1. bilateral = left + right
    for m in morphset.morphs:
        if m.id in out or m.side != "both":
            continue
        left, right = out.get(f"{m.id}_L"), out.get(f"{m.id}_R")
        if left and right:
            quality = EXACT if left.quality == right.quality == EXACT else APPROX
            out[m.id] = Resolved(quality, _merge(left.targets, right.targets), f"from {m.id}_L + {m.id}_R")
    for m, r in partial.items():
        out.setdefault(m, r)
    # 2. one side ~ half the bilateral morph
    for m in morphset.morphs:
        if m.id in out or m.side not in ("L", "R"):
            continue
        base = m.id.rsplit("_", 1)[0]
        if base in out and base in by_id:
            b = out[base]
            out[m.id] = Resolved(APPROX, tuple((s, 0.5 * g) for s, g in b.targets),
                                 f"{base} at half weight (both sides move)")
    # 3. an alternative ~ its base morph
    for m in morphset.morphs:
        if m.id in out or not m.alt_of:
            continue
        b = out.get(m.alt_of)
        if b is not None:
            out[m.id] = Resolved(APPROX, b.targets, f"{m.alt_of} stands in for it")
    for m in (*morphset.ids, *corrective_names(morphset)):
        out.setdefault(m, Resolved(MISSING, (), ""))
    return out


def _merge(a, b):
    total: dict = {}
    for s, g in tuple(a) + tuple(b):
        total[s] = total.get(s, 0.0) + g
    return tuple(total.items())


def describe(targets: dict[str, float]) -> str:
    return " + ".join(f"{name} {gain:g}" for name, gain in targets.items())
