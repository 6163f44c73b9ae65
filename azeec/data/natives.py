"""The native operators, checked: morph, cstr, key (its options and motion templates),
sync (labels and boundaries), nothing, hold, series and azop. Checker (checker.py) reads
everything else and hands these to NATIVES; the methods here use its `node`, `_error`,
`lib` and `morphset`. The helpers below are resolve's too: what a `^reference` holds is
only known when a rule is applied, and resolve checks it the same way."""
from __future__ import annotations

from dataclasses import replace

from azeec.base.diagnostics import Diagnostic, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_DURATION
from azeec.data import nodes as n
from azeec.data.constraints import ManualConstraint, MorphConstraint, Motion
from azeec.data.suggestions import did_you_mean
from azeec.language import syntax as ast

KEY_OPTIONS = ("motion", "onset", "offset", "period", "depth")
MIN_PERIOD = 0.05   # an oscillation or alternation faster than 20 Hz is no facial movement


class NativeChecks:
    """The Checker's methods for the native operators (one per operator, by NATIVES)."""

    def _morph(self, expr: ast.Apply, scope):
        """`morph 'ID WEIGHT`."""
        args = expr.args
        if not args or len(args) > 2 or any(a.name is not None for a in args):
            self._error(diag.morph_arguments(expr.span))
            return n.Const(None, expr.span, "morph")
        id_expr = args[0].value
        weight_expr = args[1].value if len(args) == 2 else None
        weight = n.Const(1.0, expr.span, "1") if weight_expr is None else self.node(weight_expr, scope)
        if weight_expr is not None and not isinstance(weight, n.Param) and not (
                isinstance(weight, n.Const) and isinstance(weight.value, float)):
            self._error(diag.weight_not_number(args[1].span, found=ast.describe(weight_expr)))
            weight = n.Const(1.0, args[1].span, "1")
        if isinstance(id_expr, ast.Ref):
            return n.MorphNode(None, self.node(id_expr, scope), weight, expr.span)
        if not isinstance(id_expr, ast.Symbol):
            self._error(diag.morph_id_expected(args[0].span, found=ast.describe(id_expr)))
            return n.Const(None, expr.span, "morph")
        written = id_expr.name
        id_node = n.Const(n.Quoted(written, id_expr.span), id_expr.span, "'" + written)
        canonical = self.morphset.canonical(written)
        if canonical is None:
            region = self.morphset.carried_region(written)
            if region is not None:
                return n.MorphNode(None, id_node, weight, expr.span, carried=region)
            close = self.morphset.suggestions(written)
            self._error(diag.unknown_morph(
                id_expr.span, morph=written, hint=("did you mean " + " or ".join("'" + c for c in close) + "?")
                if close else "`azeec morphs` lists the morph set"))
            return n.Const(None, expr.span, "morph")
        if isinstance(weight, n.Const):
            high = self.morphset.get(canonical).high
            if not -high <= weight.value <= high:
                self._error(diag.weight_out_of_range(args[1].span, weight=weight.value, canonical=canonical, high=high))
        return n.MorphNode(canonical, id_node, weight, expr.span)

    def _cstr(self, expr: ast.Apply, scope):
        items = []
        for arg in expr.args:
            item = self.node(arg.value, scope)
            if isinstance(item, (n.MorphNode, n.CstrNode, n.ManualNode, n.Param)):
                items.append(item)
            elif not (isinstance(item, n.Const) and item.value is None):   # None: already reported
                self._error(diag.cstr_item_not_constraint(arg.span, found=ast.describe(arg.value)))
        node = n.CstrNode(tuple(items), expr.span)
        fixed = fixed_constraints(node.items)
        return replace(node, fixed=fixed) if fixed is not None else node

    def _key(self, expr: ast.Apply, scope):
        """`key D ['motion 'NAME] ['onset S] ['offset S] ['period S] ['depth F] cstr ...`."""
        args = list(expr.args)
        duration = n.Const(1.0, expr.span, "1")
        if args and args[0].name is None and isinstance(args[0].value, (ast.Number, ast.Ref)):
            first = args.pop(0)
            duration = self.node(first.value, scope)
            if isinstance(duration, n.Const) and not (isinstance(duration.value, float) and duration.value > 0):
                self._error(diag.key_duration(first.span))
                duration = n.Const(1.0, first.span, "1")
        options: dict[str, tuple] = {}
        constraints = []
        for arg in args:
            if arg.name is not None:
                if arg.name not in KEY_OPTIONS:
                    self._error(diag.unknown_key_option(
                        arg.span, option=arg.name, hint=did_you_mean(arg.name, KEY_OPTIONS, quote="'")
                        or "its options are " + ", ".join("'" + o for o in KEY_OPTIONS)))
                    continue
                if arg.name in options:
                    self._error(diag.key_option_twice(arg.span, option=arg.name))
                    continue
                options[arg.name] = (arg.name, self._key_option(arg, scope), arg.span)
                continue
            if isinstance(arg.value, ast.Symbol) and arg.value.name in KEY_OPTIONS:
                self._error(diag.key_option_without_value(arg.span, option=arg.value.name))
                continue
            item = self.node(arg.value, scope)
            if isinstance(item, (n.MorphNode, n.CstrNode, n.ManualNode, n.Param)):
                constraints.append(item)
            elif not (isinstance(item, n.Const) and item.value is None):
                self._error(diag.key_item_not_constraint(arg.span, found=ast.describe(arg.value)))
        node = n.KeyNode(duration, tuple(options.values()), tuple(constraints), expr.span)
        fixed = fixed_constraints(node.constraints)
        if fixed is not None and isinstance(duration, n.Const) and all(
                isinstance(v, n.Const) for _, v, _ in node.options):
            motion = key_motion({k: v.value for k, v, _ in node.options}, expr.span)
            if motion is not None:
                node = replace(node, fixed=(duration.value, motion, fixed))
        return node

    def _key_option(self, arg: ast.Arg, scope):
        value = self.node(arg.value, scope)
        if not isinstance(value, n.Const):
            return value
        problem = option_problem(arg.name, value.value, self.lib.motions,
                                 value.value.span if isinstance(value.value, n.Quoted) else arg.span)
        if problem is not None:
            self._error(problem)
            return n.Const("default" if arg.name == "motion" else None, arg.span)
        return value

    def _sync(self, expr: ast.Apply, scope):
        """`sync 'A a 'B b ['start/end 'A:start:-.25 'A:end:0] ...` on one timeline."""
        blocks: list[n.SyncBlock] = []
        args = expr.args
        i = 0
        while i < len(args):
            arg = args[i]
            if arg.name is not None:
                if any(b.label == arg.name for b in blocks):
                    self._error(diag.block_named_twice(arg.span, label=arg.name))
                blocks.append(n.SyncBlock(arg.name, self.node(arg.value, scope), arg.span))
                i += 1
                continue
            value = arg.value
            if isinstance(value, ast.Symbol) and value.name in ast.TIMING_KEYWORDS:
                count = ast.TIMING_KEYWORDS[value.name]
                specs = [a.value for a in args[i + 1:i + 1 + count] if a.name is None]
                i += 1 + len(specs)
                if not blocks:
                    self._error(diag.timing_without_block(arg.span, keyword=value.name))
                    continue
                if len(specs) < count or not all(isinstance(s, ast.Symbol) for s in specs):
                    self._error(diag.timing_without_specs(arg.span, keyword=value.name, count=count,
                                                          plural="s" * (count > 1)))
                    continue
                edges = ("start", "end") if count == 2 else (value.name,)
                last = blocks[-1]
                if any(getattr(last, e) is not None for e in edges):
                    self._error(diag.block_timed_twice(arg.span, label=last.label))
                    continue
                earlier = [b.label for b in blocks[:-1]]
                bounds = {e: self._boundary(s, earlier) for e, s in zip(edges, specs)}
                if all(b is not None for b in bounds.values()):
                    blocks[-1] = replace(last, **bounds)
                continue
            if isinstance(value, ast.Symbol):
                self._error(diag.block_without_score(arg.span, label=value.name))
            else:
                self._error(diag.block_name_expected(arg.span, found=ast.describe(value)))
                self.node(value, scope)
            i += 1
        if not blocks and not args:
            self._error(diag.empty_sync(expr.span))
        return n.SyncNode(tuple(blocks), expr.span)

    def _boundary(self, spec: ast.Symbol, earlier: list[str]) -> n.Boundary | None:
        """'LABEL:start:offset or 'LABEL:end:offset, offset in seconds."""
        pieces = spec.name.split(":")
        if len(pieces) not in (2, 3) or pieces[1] not in ("start", "end"):
            self._error(diag.malformed_boundary_spec(spec.span, spec=spec.name))
            return None
        label, edge = pieces[0], pieces[1]
        try:
            offset = float(pieces[2]) if len(pieces) == 3 and pieces[2] else 0.0
        except ValueError:
            self._error(diag.boundary_offset_not_number(spec.span, spec=spec.name))
            return None
        if label not in earlier:
            self._error(diag.boundary_not_earlier(spec.span, spec=spec.name, label=label,
                                                  hint=did_you_mean(label, earlier)))
            return None
        return n.Boundary(label, edge, offset, spec.span)

    def _nothing(self, expr: ast.Apply, scope):
        if expr.args:
            self._error(diag.nothing_with_arguments(expr.args[0].span))
        return n.Nothing(expr.span)

    def _hold(self, expr: ast.Apply, scope):
        """`hold D`: D seconds in which nothing moves."""
        if len(expr.args) != 1 or expr.args[0].name is not None:
            self._error(diag.hold_arguments(expr.span))
            return n.HoldNode(n.Const(0.0, expr.span), expr.span)
        duration = self.node(expr.args[0].value, scope)
        if isinstance(duration, n.Const) and not (isinstance(duration.value, float) and duration.value > 0):
            self._error(diag.hold_duration(expr.args[0].span))
        return n.HoldNode(duration, expr.span)

    def _series(self, expr: ast.Apply, scope):
        """`series ITEMS 'gap S`: ITEMS (a variadic parameter) one after another."""
        positional = [a for a in expr.args if a.name is None]
        named = {a.name: a for a in expr.args if a.name is not None}
        if len(positional) != 1 or set(named) - {"gap"}:
            self._error(diag.series_arguments(expr.span))
            return n.Nothing(expr.span)
        gap = self.node(named["gap"].value, scope) if "gap" in named else n.Const(0.0, expr.span, "0")
        if isinstance(gap, n.Const) and not (isinstance(gap.value, float) and gap.value >= 0):
            self._error(diag.series_gap(named["gap"].span))
        return n.SeriesNode(self.node(positional[0].value, scope), gap, expr.span)

    def _azop(self, expr: ast.Apply, scope):
        self._error(diag.azop_in_utterance(expr.span))
        return n.Const(None, expr.span, "azop")


NATIVES = {"morph": NativeChecks._morph, "cstr": NativeChecks._cstr, "key": NativeChecks._key,
           "sync": NativeChecks._sync, "nothing": NativeChecks._nothing, "hold": NativeChecks._hold,
           "series": NativeChecks._series, "azop": NativeChecks._azop}


def option_problem(name: str, value, motions, at: Span) -> Diagnostic | None:
    """What is wrong with a key option's value, or None."""
    if name == "motion":
        if not isinstance(value, n.Quoted):
            return diag.motion_not_name(at)
        if value.name not in motions:
            return diag.unknown_motion(at, name=value.name, hint=did_you_mean(value.name, motions, quote="'"))
        return None
    if not isinstance(value, float) or not 0 <= value <= MAX_DURATION or (name == "depth" and value > 1) \
            or (name == "period" and value < MIN_PERIOD):
        what = {"depth": "a fraction in [0, 1]", "period": f"a number of seconds, at least {MIN_PERIOD:g}"
                }.get(name, "a number of seconds") + ("" if name == "depth" else f", at most {MAX_DURATION:g}")
        return diag.bad_key_option(at, name=name, what=what)
    return None


def key_motion(options: dict, span: Span) -> Motion | None:
    """The Motion of checked key options (None: one of them was already reported)."""
    template = options.get("motion", n.Quoted("default", span))
    if template is None or any(options.get(k, 0.0) is None for k in ("onset", "offset", "period", "depth")):
        return None
    name = template.name if isinstance(template, n.Quoted) else template
    return Motion(name, **{k: options[k] for k in ("onset", "offset", "period", "depth") if k in options})


def fixed_constraints(items) -> n.Constraints | None:
    """The constraints of a cstr or key when nothing in them is a ^reference, else None."""
    morphs: list[MorphConstraint] = []
    manual: list[ManualConstraint] = []
    for item in items:
        match item:
            case n.CstrNode():
                if item.fixed is None:
                    return None
                morphs += item.fixed.morphs
                manual += item.fixed.manual
            case n.MorphNode():
                if not isinstance(item.id_node, n.Const) or not isinstance(item.weight, n.Const):
                    return None
                if item.morph is not None:
                    morphs.append(MorphConstraint(item.morph, item.weight.value, item.id_node.value.name, item.span))
                else:
                    manual.append(carried_morph(item.id_node.value.name, item.weight.value, item.carried,
                                                item.id_node.span))
            case n.ManualNode():
                args = tuple((name, static_data(value)) for name, value in item.args)
                if any(v is NOT_STATIC for _, v in args):
                    return None
                manual.append(ManualConstraint(item.operator, args, item.span))
            case _:
                return None
    return n.Constraints(tuple(morphs), tuple(manual))


def carried_morph(written: str, weight: float, region: str | None, span: Span) -> ManualConstraint:
    """A hand, body, head or eye morph, kept as a manual constraint."""
    return ManualConstraint("morph", (("id", written), ("weight", weight), ("region", region)), span)


NOT_STATIC = object()


def static_data(node):
    """A carried argument as plain data, or NOT_STATIC when it holds a ^reference."""
    match node:
        case n.Const():
            return n.data_of(node.value)
        case n.BoneNode() | n.ManualNode():
            args = [(name, static_data(value)) for name, value in node.args]
            if any(v is NOT_STATIC for _, v in args):
                return NOT_STATIC
            if isinstance(node, n.ManualNode):
                return n.op_dict(node.operator, args)
            return n.bone_dict(node.kind, node.name, args)
    return NOT_STATIC
