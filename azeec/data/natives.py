"""The native operators, checked: morph, cstr, key (its options and motion templates),
sync (labels and boundaries), nothing, hold, series and azop. Checker (checker.py) reads
everything else and hands these to NATIVES; the methods here use its `node`, `_error`,
`lib` and `morphset`. The helpers below are resolve's too: what a `^reference` holds is
only known when a rule is applied, and resolve checks it the same way."""
from __future__ import annotations

from dataclasses import replace

from azeec.base.diagnostics import Span, did_you_mean
from azeec.base.limits import MAX_DURATION
from azeec.data import nodes as n
from azeec.data.constraints import ManualConstraint, MorphConstraint, Motion
from azeec.language import syntax as ast

KEY_OPTIONS = ("motion", "onset", "offset", "period", "depth")
MIN_PERIOD = 0.05   # an oscillation or alternation faster than 20 Hz is no facial movement


class NativeChecks:
    """The Checker's methods for the native operators (one per operator, by NATIVES)."""

    def _morph(self, expr: ast.Apply, scope):
        """`morph 'ID WEIGHT`."""
        args = expr.args
        if not args or len(args) > 2 or any(a.name is not None for a in args):
            self._error("E113", "morph takes a morph id and a weight", expr.span, hint="write: morph 'AU12 .6")
            return n.Const(None, expr.span, "morph")
        id_expr = args[0].value
        weight_expr = args[1].value if len(args) == 2 else None
        weight = n.Const(1.0, expr.span, "1") if weight_expr is None else self.node(weight_expr, scope)
        if weight_expr is not None and not isinstance(weight, n.Param) and not (
                isinstance(weight, n.Const) and isinstance(weight.value, float)):
            self._error("E105", f"a morph weight must be a number, found {ast.describe(weight_expr)}", args[1].span)
            weight = n.Const(1.0, args[1].span, "1")
        if isinstance(id_expr, ast.Ref):
            return n.MorphNode(None, self.node(id_expr, scope), weight, expr.span)
        if not isinstance(id_expr, ast.Symbol):
            self._error("E113", f"morph expects a morph id ('AU12), found {ast.describe(id_expr)}", args[0].span)
            return n.Const(None, expr.span, "morph")
        written = id_expr.name
        id_node = n.Const(n.Quoted(written, id_expr.span), id_expr.span, "'" + written)
        canonical = self.morphset.canonical(written)
        if canonical is None:
            region = self.morphset.carried_region(written)
            if region is not None:
                return n.MorphNode(None, id_node, weight, expr.span, carried=region)
            close = self.morphset.suggestions(written)
            self._error("E106", f"unknown morph '{written}", id_expr.span,
                        hint=("did you mean " + " or ".join("'" + c for c in close) + "?") if close
                        else "`azeec morphs` lists the morph set")
            return n.Const(None, expr.span, "morph")
        if isinstance(weight, n.Const):
            high = self.morphset.get(canonical).high
            if not -high <= weight.value <= high:
                self._error("E111", f"weight {weight.value:g} is outside morph {canonical}'s range "
                            f"[-{high:g}, {high:g}]", args[1].span, hint="a weight is a fraction of the full action unit")
        return n.MorphNode(canonical, id_node, weight, expr.span)

    def _cstr(self, expr: ast.Apply, scope):
        items = []
        for arg in expr.args:
            item = self.node(arg.value, scope)
            if isinstance(item, (n.MorphNode, n.CstrNode, n.ManualNode, n.Param)):
                items.append(item)
            elif not (isinstance(item, n.Const) and item.value is None):   # None: already reported
                self._error("E105", f"cstr holds constraints (morph ...), found {ast.describe(arg.value)}",
                            arg.span)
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
                self._error("E109", "the duration after key must be a positive number of seconds", first.span)
                duration = n.Const(1.0, first.span, "1")
        options: dict[str, tuple] = {}
        constraints = []
        for arg in args:
            if arg.name is not None:
                if arg.name not in KEY_OPTIONS:
                    self._error("E109", f"key has no option '{arg.name}", arg.span,
                                hint=did_you_mean(arg.name, KEY_OPTIONS, quote="'")
                                or "its options are " + ", ".join("'" + o for o in KEY_OPTIONS))
                    continue
                if arg.name in options:
                    self._error("E109", f"key option '{arg.name} is given twice", arg.span)
                    continue
                options[arg.name] = (arg.name, self._key_option(arg, scope), arg.span)
                continue
            if isinstance(arg.value, ast.Symbol) and arg.value.name in KEY_OPTIONS:
                self._error("E109", f"key option '{arg.value.name} needs a value", arg.span)
                continue
            item = self.node(arg.value, scope)
            if isinstance(item, (n.MorphNode, n.CstrNode, n.ManualNode, n.Param)):
                constraints.append(item)
            elif not (isinstance(item, n.Const) and item.value is None):
                self._error("E105", f"key holds constraints (cstr ...), found {ast.describe(arg.value)}", arg.span)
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
        problem = option_problem(arg.name, value.value, self.lib.motions)
        if problem is not None:
            code, message, hint = problem
            self._error(code, message, value.value.span if isinstance(value.value, n.Quoted) else arg.span,
                        hint=hint)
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
                    self._error("E109", f"block {arg.name} is named twice in this sync", arg.span)
                blocks.append(n.SyncBlock(arg.name, self.node(arg.value, scope), arg.span))
                i += 1
                continue
            value = arg.value
            if isinstance(value, ast.Symbol) and value.name in ast.TIMING_KEYWORDS:
                count = ast.TIMING_KEYWORDS[value.name]
                specs = [a.value for a in args[i + 1:i + 1 + count] if a.name is None]
                i += 1 + len(specs)
                if not blocks:
                    self._error("E109", f"'{value.name} must follow a block", arg.span)
                    continue
                if len(specs) < count or not all(isinstance(s, ast.Symbol) for s in specs):
                    self._error("E109", f"'{value.name} needs {count} boundary spec{'s' * (count > 1)} like "
                                "'SIG:start:-.25", arg.span)
                    continue
                edges = ("start", "end") if count == 2 else (value.name,)
                last = blocks[-1]
                if any(getattr(last, e) is not None for e in edges):
                    self._error("E109", f"block {last.label} is timed twice", arg.span,
                                hint="give each block one 'start/end, 'start or 'end")
                    continue
                earlier = [b.label for b in blocks[:-1]]
                bounds = {e: self._boundary(s, earlier) for e, s in zip(edges, specs)}
                if all(b is not None for b in bounds.values()):
                    blocks[-1] = replace(last, **bounds)
                continue
            if isinstance(value, ast.Symbol):
                self._error("E109", f"block '{value.name} has no score after it", arg.span)
            else:
                self._error("E109", f"sync expects a block name ('NAME), found {ast.describe(value)}", arg.span,
                            hint="write 'LABEL, then the block's score")
                self.node(value, scope)
            i += 1
        if not blocks and not args:
            self._error("E109", "sync needs at least one named block", expr.span)
        return n.SyncNode(tuple(blocks), expr.span)

    def _boundary(self, spec: ast.Symbol, earlier: list[str]) -> n.Boundary | None:
        """'LABEL:start:offset or 'LABEL:end:offset, offset in seconds."""
        pieces = spec.name.split(":")
        if len(pieces) not in (2, 3) or pieces[1] not in ("start", "end"):
            self._error("E109", f"malformed boundary spec '{spec.name}", spec.span,
                        hint="write 'LABEL:start:OFFSET or 'LABEL:end:OFFSET, e.g. 'SIG:start:-.25")
            return None
        label, edge = pieces[0], pieces[1]
        try:
            offset = float(pieces[2]) if len(pieces) == 3 and pieces[2] else 0.0
        except ValueError:
            self._error("E109", f"the offset in '{spec.name} is not a number", spec.span)
            return None
        if label not in earlier:
            self._error("E109", f"boundary spec '{spec.name} refers to {label}, which is not an earlier "
                        "block of this sync", spec.span, hint=did_you_mean(label, earlier))
            return None
        return n.Boundary(label, edge, offset, spec.span)

    def _nothing(self, expr: ast.Apply, scope):
        if expr.args:
            self._error("E104", "nothing takes no arguments", expr.args[0].span)
        return n.Nothing(expr.span)

    def _hold(self, expr: ast.Apply, scope):
        """`hold D`: D seconds in which nothing moves."""
        if len(expr.args) != 1 or expr.args[0].name is not None:
            self._error("E109", "hold takes one duration in seconds", expr.span, hint="write: hold .1")
            return n.HoldNode(n.Const(0.0, expr.span), expr.span)
        duration = self.node(expr.args[0].value, scope)
        if isinstance(duration, n.Const) and not (isinstance(duration.value, float) and duration.value > 0):
            self._error("E109", "the duration after hold must be a positive number of seconds", expr.args[0].span)
        return n.HoldNode(duration, expr.span)

    def _series(self, expr: ast.Apply, scope):
        """`series ITEMS 'gap S`: ITEMS (a variadic parameter) one after another."""
        positional = [a for a in expr.args if a.name is None]
        named = {a.name: a for a in expr.args if a.name is not None}
        if len(positional) != 1 or set(named) - {"gap"}:
            self._error("E109", "series takes the items (a variadic parameter) and 'gap SECONDS", expr.span,
                        hint="write: series ^item 'gap .15")
            return n.Nothing(expr.span)
        gap = self.node(named["gap"].value, scope) if "gap" in named else n.Const(0.0, expr.span, "0")
        if isinstance(gap, n.Const) and not (isinstance(gap.value, float) and gap.value >= 0):
            self._error("E109", "'gap takes a number of seconds, 0 or more", named["gap"].span)
        return n.SeriesNode(self.node(positional[0].value, scope), gap, expr.span)

    def _azop(self, expr: ast.Apply, scope):
        self._error("E115", "azop defines a rule and may only open a definition in a template file", expr.span)
        return n.Const(None, expr.span, "azop")


NATIVES = {"morph": NativeChecks._morph, "cstr": NativeChecks._cstr, "key": NativeChecks._key,
           "sync": NativeChecks._sync, "nothing": NativeChecks._nothing, "hold": NativeChecks._hold,
           "series": NativeChecks._series, "azop": NativeChecks._azop}


def option_problem(name: str, value, motions) -> tuple[str, str, str | None] | None:
    """What is wrong with a key option's value: (code, message, hint), or None."""
    if name == "motion":
        if not isinstance(value, n.Quoted):
            return "E109", "'motion takes a motion template name ('bell)", None
        if value.name not in motions:
            return "E114", f"unknown motion template '{value.name}", did_you_mean(value.name, motions, quote="'")
        return None
    if not isinstance(value, float) or not 0 <= value <= MAX_DURATION or (name == "depth" and value > 1) \
            or (name == "period" and value < MIN_PERIOD):
        what = {"depth": "a fraction in [0, 1]", "period": f"a number of seconds, at least {MIN_PERIOD:g}"
                }.get(name, "a number of seconds") + ("" if name == "depth" else f", at most {MAX_DURATION:g}")
        return "E109", f"'{name} takes {what}", None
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
