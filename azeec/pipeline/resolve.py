"""Resolve: expand the checked rule applications into a score of timed blocks.

The checker (checker.py) has read every operator already; resolve only binds
arguments to parameters and places blocks in time: `sync` places named
sub-scores on one timeline, `key` makes a face block of its morph constraints,
`hold` a block in which nothing moves, and lexical signs come from the lexicon
with their duration. What each construct means in azeec is written down in
docs/language.md.
"""
from __future__ import annotations

from dataclasses import replace

from azeec.data import nodes as n
from azeec.language import syntax as ast
from azeec.data.checker import Checker
from azeec.data.natives import carried_morph, key_motion, option_problem
from azeec.base.diagnostics import CompileError, Diagnostic, Span
from azeec.base.diagnostics import codes as diag
from azeec.pipeline.joints import animated
from azeec.data.library import DEFAULT_SIGN_DURATION, Library
from azeec.base.limits import MAX_CONSTRAINTS, MAX_DURATION, MAX_PLACEMENTS
from azeec.data.morphset import MorphSet
from azeec.data.constraints import ManualConstraint, MorphConstraint
from azeec.pipeline.score import Block, Score
from azeec.pipeline.timing import EMPTY, Fragment, Part, Placed, check_times, laid_out, letters, move, place
from azeec.pipeline.wording import atom_hint, described, written


class Bound:
    """A value bound to a parameter, with the node it came from."""

    __slots__ = ("value", "node")

    def __init__(self, value, node):
        self.value, self.node = value, node


class _Context:
    """The rule being evaluated, the application in the user's source, the rules around it."""

    __slots__ = ("rule", "origin", "path")

    def __init__(self, rule: str, origin: Span, path: tuple[str, ...]):
        self.rule, self.origin, self.path = rule, origin, path


class Resolver:
    def __init__(self, library: Library, morphset: MorphSet, user_files: set[str],
                 default_sign_duration: float = DEFAULT_SIGN_DURATION):
        self.lib = library
        self.morphset = morphset
        self.user_files = user_files
        self.default_sign_duration = default_sign_duration
        self.diagnostics: list[Diagnostic] = []
        self._warned: set[Span] = set()
        self._placements = 0   # blocks moved by syncs: bounded (E116), nested syncs move the same blocks again
        self._constraints_made = 0   # constraints copied by cstr: bounded too (E116)
        self._paths: dict[tuple[str, ...], tuple[str, ...]] = {}   # each rule path once, however many blocks
        self._animated: dict[int, tuple] = {}   # id(fixed key) -> (key, its morphs, carried, kind)

    # -- entry point -------------------------------------------------------
    def resolve(self, module: ast.Module, rest: float = 0.5) -> Score:
        """Utterances play one after another, with `rest` seconds of neutral
        face before, between and after them."""
        checker = Checker(self.lib, self.morphset, self.default_sign_duration)
        checked = [checker.utterance(u) for u in module.utterances]
        errors = [d for d in checker.diagnostics if d.is_error]
        self.diagnostics += [d for d in checker.diagnostics if not d.is_error]
        blocks: list[Block] = []
        extents: list[tuple[float, float]] = []
        cursor = rest
        if not errors:
            for utterance, node in zip(module.utterances, checked):
                ctx = _Context("<utterance>", utterance.span, ())
                try:
                    fragment = self._expect_score(self.evaluate(node, {}, ctx), node, "an utterance")
                    placed = laid_out(fragment)
                    check_times(fragment, placed, utterance.span)
                except CompileError as exc:
                    errors += exc.diagnostics
                    continue
                if errors:
                    continue
                at = move(cursor - fragment.start)     # each block made here, at its final times
                index = len(extents)
                blocks += [part.block(at(start), at(end), label, index) for part, start, end, label in placed]
                extents.append((at(fragment.start), at(fragment.end)))
                cursor = extents[-1][1] + rest
        if errors:
            raise CompileError(errors)
        duration = (extents[-1][1] + rest) if extents else 0.0
        if not duration <= MAX_DURATION:
            raise CompileError(diag.animation_too_long(Span(module.file, 1, 1), duration=duration,
                                                       limit=MAX_DURATION))
        blocks.sort(key=lambda b: (b.start, b.end, b.kind, b.label, b.defined_at))
        return Score(tuple(blocks), duration, tuple(extents), tuple(self.diagnostics))

    # -- evaluation --------------------------------------------------------
    def evaluate(self, node, env: dict[str, Bound], ctx: _Context):
        return EVALUATE[type(node)](self, node, env, ctx)

    def _const(self, node: n.Const, env, ctx):
        return node.value

    def _param(self, node: n.Param, env, ctx):
        return env[node.name].value

    def _call(self, node: n.Call, env: dict[str, Bound], ctx: _Context):
        rule = self.lib.rules[node.rule]
        given = dict(node.args)
        bound: dict[str, Bound] = {}
        for param in rule.params:
            if param.variadic:
                items: list = []
                for item in given.get(param.name, ()):
                    value = self.evaluate(item, env, ctx)
                    items += value if isinstance(value, tuple) else [value]
                bound[param.name] = Bound(tuple(items), node)
            elif param.name in given:
                value_node = given[param.name]
                bound[param.name] = Bound(self.evaluate(value_node, env, ctx), value_node)
            else:
                bound[param.name] = Bound(self.evaluate(param.default, {}, ctx), param.default)
        user = node.span.file in self.user_files
        path = ctx.path + (rule.name,)
        inner = _Context(rule.name, node.span if user else ctx.origin, self._paths.setdefault(path, path))
        if not user:
            return self.evaluate(rule.body, bound, inner)
        try:
            return self.evaluate(rule.body, bound, inner)
        except CompileError as exc:   # an error inside the template: say where the user applied it
            raise CompileError([self._called_here(d, rule.name, node.span) for d in exc.diagnostics]) from None

    def _called_here(self, diag: Diagnostic, rule: str, span: Span) -> Diagnostic:
        if diag.related or diag.span is None or diag.span.file in self.user_files:
            return diag
        return replace(diag, related=((f"in {rule}, applied", span),))

    def _sign(self, node: n.SignNode, env, ctx) -> Fragment:
        sign = self.lib.sign(node.gloss) if node.known else None
        duration = sign.duration if sign is not None else self.default_sign_duration
        placement = None
        if node.placement is not None:
            point = self.evaluate(node.placement, env, ctx)
            if not isinstance(point, n.Point):
                raise CompileError(diag.placement_not_point(node.placement.span, sign=node.gloss))
            placement = point.name
        return self._sign_block(node.gloss, node.gloss, duration, node.span, ctx, placement)

    def _sign_block(self, label: str, gloss: str, duration: float, span: Span, ctx: _Context,
                    placement=None) -> Fragment:
        origin = span if span.file in self.user_files else ctx.origin
        path = ctx.path + (gloss,)
        part = Part("sign", duration, gloss, origin, span, path=self._paths.setdefault(path, path), placement=placement)
        part.label = label
        return Fragment((part,), 0.0, duration, 1)

    # -- constraints -------------------------------------------------------
    def _morph(self, node: n.MorphNode, env, ctx) -> n.Constraints:
        """A morph whose id or weight is a ^reference (literal ones come worked out)."""
        ident = self.evaluate(node.id_node, env, ctx)
        weight = self.evaluate(node.weight, env, ctx)
        if not isinstance(weight, float):
            raise CompileError(diag.weight_not_number(node.weight.span, found=described(weight)))
        if not isinstance(ident, n.Quoted):
            raise CompileError(diag.morph_id_expected(node.id_node.span, found=described(ident)))
        canonical = self.morphset.canonical(ident.name)
        if canonical is None:
            region = self.morphset.carried_region(ident.name)
            if region is not None:
                return n.Constraints(manual=(carried_morph(ident.name, weight, region, ident.span),))
            raise CompileError(diag.unknown_morph_listed(ident.span, morph=ident.name))
        high = self.morphset.get(canonical).high
        if not -high <= weight <= high:
            raise CompileError(diag.weight_out_of_range(node.weight.span, weight=weight, canonical=canonical,
                                                        high=high))
        return n.Constraints((MorphConstraint(canonical, weight, ident.name, node.span),))

    def _cstr(self, node: n.CstrNode, env, ctx) -> n.Constraints:
        if node.fixed is not None:
            return node.fixed
        return self._gather(node.items, env, ctx, "cstr")

    def _gather(self, items, env, ctx, where: str) -> n.Constraints:
        morphs: list[MorphConstraint] = []
        manual: list[ManualConstraint] = []
        for item in items:
            if isinstance(item, n.ManualNode):
                manual.append(ManualConstraint(item.operator, self._carried_args(item.args, env, ctx), item.span))
                continue
            value = self.evaluate(item, env, ctx)
            if isinstance(value, n.Constraints):
                self._count_constraints(len(value.morphs) + len(value.manual), ctx)
                morphs += value.morphs
                manual += value.manual
            else:
                raise CompileError(diag.item_not_constraint(item.span, where=where, found=described(value)))
        return n.Constraints(tuple(morphs), tuple(manual))

    def _count_constraints(self, count: int, ctx) -> None:
        """E116 before a cstr copies `count` more constraints: nested rules that repeat their argument multiply them."""
        self._constraints_made += count
        if self._constraints_made > MAX_CONSTRAINTS:
            raise CompileError(diag.too_many_constraints(ctx.origin, limit=MAX_CONSTRAINTS))

    def _carried_args(self, args, env, ctx) -> tuple:
        return tuple((name, n.data_of(self.evaluate(value, env, ctx))) for name, value in args)

    def _manual_value(self, node: n.ManualNode, env, ctx):
        """A manual operator used as a value (`dir !palm L`): carried as data."""
        return n.Carried(n.op_dict(node.operator, self._carried_args(node.args, env, ctx)))

    def _bone(self, node: n.BoneNode, env, ctx):
        return n.Carried(n.bone_dict(node.kind, node.name, self._carried_args(node.args, env, ctx)))

    # -- scores ------------------------------------------------------------
    def _key(self, node: n.KeyNode, env, ctx) -> Fragment:
        """A face block; when nothing in the key is a ^reference its parts come worked out."""
        if node.fixed is not None:
            duration, motion, constraints = node.fixed
            known = self._animated.get(id(node))
            if known is None:       # worked out once: its blocks share their constraints
                known = self._animated[id(node)] = (node, *self._channels(constraints))
            _, morphs, carried, kind = known
        else:
            duration = self.evaluate(node.duration, env, ctx)
            if not isinstance(duration, float) or duration <= 0:
                raise CompileError(diag.key_duration(node.duration.span))
            options = {}
            for name, value_node, span in node.options:
                value = self.evaluate(value_node, env, ctx)
                problem = option_problem(name, value, self.lib.motions, span)
                if problem is not None:
                    raise CompileError(problem)
                options[name] = value
            motion = key_motion(options, node.span)
            morphs, carried, kind = self._channels(self._gather(node.constraints, env, ctx, "key"))
        part = Part(kind, duration, ctx.rule, ctx.origin, node.span, morphs, motion, carried, ctx.path)
        return Fragment((part,), 0.0, duration, 1)

    def _channels(self, constraints: n.Constraints) -> tuple[tuple, tuple, str]:
        """A key's morphs with its head, neck and eye channels (animated like morphs), what
        stays carried (W102/W103, once each), and the block's kind."""
        turns, carried = animated(constraints.manual)
        morphs = constraints.morphs + turns
        self._warn_carried(carried)
        return morphs, carried, "face" if morphs or not carried else "manual"

    def _warn_carried(self, manual: tuple[ManualConstraint, ...]) -> None:
        """W102 / W103 once per constraint written outside the built-in templates."""
        for constraint in manual:
            span = constraint.span
            if span in self._warned or span.file in self.lib.builtin_files:
                continue
            self._warned.add(span)
            if constraint.operator == "morph":
                written, region = constraint.args[0][1], constraint.args[2][1]
                self.diagnostics.append(diag.skeletal_morph_kept(span, written=written, region=region))
            else:
                self.diagnostics.append(diag.manual_constraint_kept(span, operator=constraint.operator))

    def _hold(self, node: n.HoldNode, env, ctx) -> Fragment:
        duration = self.evaluate(node.duration, env, ctx)
        if not isinstance(duration, float) or duration <= 0:
            raise CompileError(diag.hold_duration(node.duration.span))
        return Fragment((Part("hold", duration, ctx.rule, ctx.origin, node.span, path=ctx.path),), 0.0, duration, 1)

    def _nothing(self, node, env, ctx) -> Fragment:
        return EMPTY

    def _sync(self, node: n.SyncNode, env, ctx) -> Fragment:
        """Labelled blocks on one timeline, each where its boundaries say."""
        placed: dict[str, Fragment] = {}
        previous: Fragment | None = None
        blocks: list[Placed] = []
        start = end = 0.0
        count = 0
        for part in node.blocks:
            label = part.label
            fragment = self.evaluate(part.value, env, ctx)
            if type(fragment) is not Fragment:
                fragment = self._expect_score(fragment, part.value, f"block {label}", env, ctx)
            if not fragment.blocks:
                # an empty score (`nothing`) takes no time: boundaries that name it
                # mean the block before it
                placed[label] = previous if previous is not None else EMPTY
                continue
            at = place(fragment, part, placed)
            placed[label] = extent = Fragment((), at(fragment.start), at(fragment.end))
            if previous is None:
                start, end = extent.start, extent.end
            else:     # as min() and max() of the extents would
                start = extent.start if extent.start < start else start
                end = extent.end if extent.end > end else end
            previous = extent
            blocks.append(self._moved(fragment, at, label, ctx))
            count += fragment.count
        if previous is None:
            return EMPTY
        return Fragment(tuple(blocks), start, end, count)

    def _moved(self, fragment: Fragment, at, label: str, ctx: _Context) -> Placed:
        """The part placed, its blocks moved when laid out (nested syncs would copy them at every level)."""
        self._placements += fragment.count
        if self._placements > MAX_PLACEMENTS:
            raise CompileError(diag.too_many_placements(ctx.origin, limit=MAX_PLACEMENTS))
        return Placed(fragment, at, label)

    def _series(self, node: n.SeriesNode, env, ctx) -> Fragment:
        """The items one after another, `gap` seconds apart, labelled A, B, C, ...;
        an empty item takes no time and adds no gap."""
        items = self.evaluate(node.items, env, ctx)
        items = items if isinstance(items, tuple) else (items,)
        gap = self.evaluate(node.gap, env, ctx)
        if not isinstance(gap, float) or gap < 0:
            raise CompileError(diag.series_gap(node.gap.span))
        blocks: list[Placed] = []
        cursor: float | None = None
        first = 0.0
        for index, value in enumerate(items):
            label = letters(index)
            fragment = self._expect_score(value, node.items, f"item {label}", env, ctx)
            if not fragment.blocks:
                continue
            if cursor is None:
                at, first = move(-fragment.start), 0.0
            else:
                at = move(cursor + gap - fragment.start)
            blocks.append(self._moved(fragment, at, label, ctx))
            cursor = at(fragment.end)
        if cursor is None:
            return EMPTY
        return Fragment(tuple(blocks), first, cursor, sum(p.fragment.count for p in blocks))

    # -- helpers -----------------------------------------------------------
    def _expect_score(self, value, node, what: str, env: dict[str, Bound] | None = None,
                      ctx: _Context | None = None) -> Fragment:
        if isinstance(value, Fragment):
            return value
        if isinstance(value, n.AtomValue):
            fragment = self._atom(value, ctx)
            if fragment is not None:
                return fragment
        bound = (env or {}).get(node.name) if isinstance(node, n.Param) else None
        if bound is not None and getattr(bound.node, "span", None) is not None \
                and bound.node.span.file in self.user_files:
            # the value came from the user's argument: point there, not into the template
            raise CompileError(diag.score_expected(bound.node.span, written=written(bound.node, value),
                                                   hint=atom_hint(value, self.lib),
                                                   notes=(f"it is used as {what} at {node.span}",)))
        found = written(node, value)
        if isinstance(node, n.Param):
            found = f"^{node.name} ({described(value)})"
        raise CompileError(diag.score_expected_found(node.span, what=what, found=found,
                                                     hint=atom_hint(value, self.lib)))

    def _atom(self, atom: n.AtomValue, ctx: _Context | None) -> Fragment | None:
        """`.nb-5` where a score is expected: the sign the lexicon's [atoms] names."""
        gloss = self.lib.atoms.get(atom.name)
        sign = self.lib.sign(gloss) if gloss is not None else None
        if sign is None:
            return None
        ctx = ctx or _Context("<utterance>", atom.span, ())
        return self._sign_block(atom.name, gloss, sign.duration, atom.span, ctx)


# what evaluates each kind of node (functions, not bound methods: a compile makes no cycles)
EVALUATE = {
    n.Const: Resolver._const, n.Param: Resolver._param, n.Call: Resolver._call, n.SignNode: Resolver._sign,
    n.KeyNode: Resolver._key, n.SyncNode: Resolver._sync, n.HoldNode: Resolver._hold, n.SeriesNode: Resolver._series,
    n.Nothing: Resolver._nothing, n.CstrNode: Resolver._cstr, n.MorphNode: Resolver._morph,
    n.ManualNode: Resolver._manual_value, n.BoneNode: Resolver._bone,
}


def resolve(module: ast.Module, library: Library, morphset: MorphSet, user_files: set[str] | None = None,
            rest: float = 0.5) -> Score:
    files = user_files if user_files is not None else {module.file}
    return Resolver(library, morphset, files).resolve(module, rest=rest)
