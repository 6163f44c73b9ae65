"""Schedule: give every morph a weight curve from the score's face blocks.

1. each face block's motion template gives its morphs eased ramps (motion.py);
2. intermediate blocks link a block to the next one after a short gap, so the
   face goes from one apex to the next without dropping to neutral;
3. concurrent contributions to a morph combine under the morph's policy
   (templates/combine.toml): the seed's weighted sum by default, max, or
   priority; a negative net weight goes to the morph's antagonist; the result
   is clamped to the morph's range. Every conflict resolved is reported;
4. each corrective (morphsets/correctives.toml) whose AUs move together gets
   the product of their final curves.
"""
from __future__ import annotations

from dataclasses import field

import numpy as np

from azeec.base.records import record
from azeec.pipeline.bends import grid
from azeec.pipeline.corrective import CorrectiveCurve
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.ramps import Contributions, ContributionsBuilder, sorted_unique
from azeec.base.diagnostics import CompileError, Diagnostic
from azeec.base.diagnostics import codes as diag
from azeec.data.library import Library
from azeec.base.limits import MAX_SWINGS
from azeec.data.morphset import MorphSet
from azeec.pipeline.joints import load_joints
from azeec.pipeline.motion import BlockMotion, block_motion, link, swings
from azeec.pipeline.score import Score

DEFAULT_LINK_GAP = 0.4
DEFAULT_COMBINE = "templates/combine.toml"
NONE = Contributions.of(())


@record(frozen=True, eq=False, repr=False)
class Timeline:
    """The scheduled animation: one curve per morph that moves."""
    duration: float
    curves: dict[str, MorphCurve]
    motions: tuple[BlockMotion, ...] = ()
    links: tuple[tuple[str, str], ...] = ()
    diagnostics: tuple[Diagnostic, ...] = ()
    joints: dict[str, MorphCurve] = field(default_factory=dict)   # head, neck and eye channels, degrees

    def weights(self, t: float) -> dict[str, float]:
        return {m: float(c.value(t)[0]) for m, c in self.curves.items()}


def schedule(score: Score, library: Library, morphset: MorphSet, link_gap: float = DEFAULT_LINK_GAP,
             combine_file: str = DEFAULT_COMBINE, correctives: bool = True, motions_kept: bool = True) -> Timeline:
    """`combine_file`: where the policies came from, for the hints (the user's --combine FILE).
    correctives=False leaves out the corrective curves, which report nothing (`azeec check`:
    they were half of scheduling 8,000 unknown signs). motions_kept=False (a lean compile)
    lets each block's motion go once its ramps are in the curves' arrays: the timeline's
    `motions` is empty, and the schedule's peak at 100,000 applications is not the motions
    and the arrays at once."""
    _within_budget(score, library)
    blocks = score.face_blocks()
    # (rule, origin, label, priority, span) of each face block, the origin str(span) when asked:
    # made before the motions, which are let go, so that these stay together in memory rather
    # than pin the motions' pages
    sources = [(b.rule, None, b.label, library.combine.priority_of(b.rule), b.origin) for b in blocks]
    motions = [block_motion(b, library.motions[b.motion.template]) for b in blocks]
    del blocks
    links = link(motions, link_gap) if link_gap >= 0 else []
    diagnostics = [diag.face_block_too_short(m.block.origin, label=m.block.label, rule=m.block.rule,
                                             ms=m.block.duration * 1000)
                   for m in motions if not m.ramps and m.weights]
    links = tuple((a.block.label, b.block.label) for a, b in links)
    gathered: dict[str, ContributionsBuilder] = {}
    for i, motion in enumerate(motions):
        if not motions_kept:
            motions[i] = None
        for morph, ramps in motion.ramps.items():
            if morph not in gathered:
                gathered[morph] = ContributionsBuilder()
            gathered[morph].add(ramps, motion.weights[morph], i)
    own = {morph: g.build(sources) for morph, g in gathered.items()}
    del gathered
    curves: dict[str, MorphCurve] = {}
    quiet: list[MorphCurve] = []
    for morph in morphset.morphs:
        mine = own.get(morph.id, NONE)
        antagonist = morph.antagonist
        borrowed = own.get(antagonist, NONE) if antagonist else NONE
        if not np.any(borrowed.weights < 0):
            borrowed = NONE
        if not len(mine) and not len(borrowed):
            continue
        curve = MorphCurve(morph.id, mine, antagonist, borrowed, morph.low, morph.high,
                           library.combine.policy(morph.id))
        if _moves(curve):
            curves[morph.id] = curve
        elif antagonist is None:
            quiet.append(curve)    # it never rises: say so if a negative weight was cut to 0
    diagnostics += [d for curve in quiet for d in clamp_warnings(curve, combine_file)]
    diagnostics += [d for curve in curves.values()
                    for d in clamp_warnings(curve, combine_file) + override_warnings(curve, combine_file)]
    joints = joint_curves(own, library)
    diagnostics += [d for curve in joints.values()
                    for d in clamp_warnings(curve, combine_file) + override_warnings(curve, combine_file)]
    if correctives:
        curves.update(corrective_curves(curves, morphset))
    return Timeline(score.duration, curves, tuple(motions) if motions_kept else (), links, tuple(diagnostics), joints)


def joint_curves(own: dict[str, Contributions], library: Library) -> dict[str, MorphCurve]:
    """The head, neck and eye channels (morphsets/joints.toml): signed angles in degrees,
    combined under the same policies as morphs and clamped to the channel's range."""
    curves = {}
    for channel in load_joints().channels.values():
        mine = own.get(channel.id, NONE)
        mine = mine.select(mine.weights != 0)
        if len(mine):
            curves[channel.id] = MorphCurve(channel.id, mine, None, (), -channel.range, channel.range,
                                            library.combine.policy(channel.id))
    return curves


def _within_budget(score: Score, library: Library) -> None:
    """E116 before the work: oscillate and alternate keys make a ramp pair per cycle."""
    total = 0
    for block in score.face_blocks():
        total += swings(block, library.motions[block.motion.template])
        if total > MAX_SWINGS:
            raise CompileError(diag.too_many_swings(block.origin, limit=MAX_SWINGS, template=block.motion.template,
                                                    duration=block.duration))


def corrective_curves(curves: dict[str, MorphCurve], morphset: MorphSet) -> dict[str, CorrectiveCurve]:
    """A curve per corrective whose AUs all move, and somewhere at once: the product of
    their final curves (a departure from the seed's plain sum, docs/avatar.md)."""
    out = {}
    for corrective in morphset.correctives:
        if all(au in curves for au in corrective.aus):
            curve = CorrectiveCurve(corrective.name, tuple(curves[au] for au in corrective.aus))
            if _ever_above(curve, 1e-9):
                out[corrective.name] = curve
    return out


def _ever_above(curve: CorrectiveCurve, level: float, chunk: int = 256, most: int = 1 << 14) -> bool:
    """Whether the product passes `level` on the samples across its knot intervals: looked
    for only where every factor is under way (elsewhere it is 0), `chunk` intervals at a
    time, up to the first sample above (usually in the first few intervals); the chunks
    double up to `most` intervals, so that a product never above (two antagonists') costs
    a few evaluations of its factors, not one per 256 intervals."""
    knots = curve.knots()
    if len(knots) < 2:
        t = np.array(knots, dtype=float)
        inside = t[curve.support(t)]
        return bool(len(inside)) and bool(np.max(curve.value(inside)) > level)
    k = 0
    while k < len(knots) - 1:
        t = sorted_unique(grid(knots[k:k + chunk + 1], 16).reshape(-1))
        inside = t[curve.support(t)]
        if len(inside) and np.max(curve.value(inside)) > level:
            return True
        k, chunk = k + chunk, min(2 * chunk, most)
    return False


def _moves(curve: MorphCurve) -> bool:
    """Something can lift the morph above neutral: a positive contribution of
    its own, or a negative one to its antagonist."""
    return bool(np.any(curve.own.weights > 0) or np.any(curve.borrowed.weights < 0))


def _stretches(mask: np.ndarray):
    """(first, last) index pairs of the runs where mask is true."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return list(zip(edges[::2], edges[1::2] - 1))


def _samples(curve: MorphCurve, per_interval: int = 16) -> np.ndarray:
    """Times across every interval between the curve's knots, sorted."""
    knots = curve.knots()
    if len(knots) < 2:
        return np.array(knots, dtype=float)
    return sorted_unique(grid(knots, per_interval).reshape(-1))


def _names(contributions, most: int = 5) -> str:
    """The rules involved, the first few by name (deep nesting can involve thousands)."""
    distinct = list(dict.fromkeys(f"{c.rule} ({c.origin})" for c in contributions))
    named = distinct[:most]
    if len(distinct) > most:
        named.append(f"and {len(distinct) - most} more")
    return ", ".join(named) or "?"


def clamp_warnings(curve: MorphCurve, combine_file: str = DEFAULT_COMBINE) -> list[Diagnostic]:
    """One warning per stretch of time where the combination leaves the morph's range."""
    if not curve.may_leave_range():
        return []
    t = _samples(curve)
    near = np.flatnonzero(curve.may_leave_at(t))    # elsewhere the weights under way cannot pass a bound
    raw = np.zeros_like(t)
    raw[near] = curve.raw_value(t[near])
    out = np.zeros(len(t), dtype=bool)
    out[near] = (raw[near] > curve.high + 1e-9) | (raw[near] < curve.low - 1e-9)
    found: list[Diagnostic] = []
    sources = curve.sources()
    starts, ends = (np.concatenate([pool.spans[k] for pool in curve.pools]) for k in (0, 1))   # in sources' order
    for i, j in _stretches(out):
        excess = np.where(raw[i:j + 1] > curve.high, raw[i:j + 1] - curve.high, curve.low - raw[i:j + 1])
        worst = i + int(np.argmax(excess))
        at = float(t[worst])
        bound = curve.high if raw[worst] > curve.high else curve.low
        active = [sources[k] for k in np.flatnonzero((starts <= at) & (at <= ends))]
        found.append(diag.clamped(active[0].span if active else None, morph=curve.morph, raw=raw[worst], at=at,
                                  bound=bound, start=t[i], end=t[j], rules=_names(active),
                                  combine_file=combine_file))
    return found


MAX_OVERRIDES_REPORTED = 20


def override_warnings(curve: MorphCurve, combine_file: str = DEFAULT_COMBINE) -> list[Diagnostic]:
    """Under max and priority, report where one rule's contribution set another's aside:
    under priority wherever both are present, the higher level winning; under max wherever
    one is the stronger while the other is present (either may win, and in turn). Under max
    a raise and a pull below neutral both apply, so only contributions of one sign compete."""
    found: list[Diagnostic] = []
    for c, d in curve.overlapping_pairs():
        if curve.policy == "priority" and c.priority == d.priority:
            continue
        if curve.policy == "max" and (c.weight > 0) != (d.weight > 0):
            continue
        if len(found) >= MAX_OVERRIDES_REPORTED:    # hundreds of overlapping blocks: say so once
            found.append(diag.more_overrides_not_shown(c.span, morph=curve.morph, combine_file=combine_file))
            break
        t = np.linspace(max(c.envelope.start, d.envelope.start), min(c.envelope.end, d.envelope.end), 257)
        present = {id(x): x.presence(t)[0] > 1e-6 for x in (c, d)}
        if curve.policy == "priority":
            winner, loser = (c, d) if c.priority > d.priority else (d, c)
            stretches = [(winner, loser, present[id(c)] & present[id(d)],
                          f"priority {winner.priority:g} over {loser.priority:g}")]
        else:
            strength = {id(x): np.abs(x.envelope.eval(t)[0]) for x in (c, d)}
            how = "the stronger contribution wins (max)"
            stretches = [(w, lo, (strength[id(w)] > strength[id(lo)] + 1e-9) & present[id(lo)], how)
                         for w, lo in ((c, d), (d, c))]
        for winner, loser, where, how in stretches:
            for a, b in _stretches(where):
                found.append(diag.overridden(winner.span, morph=curve.morph, rule=winner.rule,
                                             origin=winner.origin, rule2=loser.rule, origin2=loser.origin,
                                             start=t[a], end=t[b], how=how, combine_file=combine_file))
    return found
