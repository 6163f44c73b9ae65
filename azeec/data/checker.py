"""Check: the syntax tree, read once into checked nodes (nodes.py).

Rule definitions are checked when the library loads, every one of them, used or
not; utterances before they are resolved. Everything the source fixes is checked
here: rule applications and their arguments, signs and their placements, references
to parameters; the native operators (morph ids and weights, key options and motion
templates, sync labels and boundaries) in natives.py. What a `^reference` will hold
is only known when a rule is applied, so resolve checks that.
"""
from __future__ import annotations

import functools
from dataclasses import replace

from azeec.base.diagnostics import Diagnostic, Label
from azeec.base.diagnostics import codes as diag
from azeec.data import nodes as n
from azeec.data.natives import NATIVES, NativeChecks
from azeec.data.suggestions import did_you_mean
from azeec.language import syntax as ast
from azeec.language.syntax import MANUAL_OPERATORS

# Parameters that hold a point of the signing space, by name (or by a ^Rssp-style default).
POINT_PARAMETERS = frozenset({"loc", "pt", "point", "place", "locus"})
DEFAULT_SIGN_DURATION = 1.0


class Checker(NativeChecks):
    """Reads syntax into checked nodes against a library (its rules, signs and motion
    templates) and a morph set; what it finds goes to `diagnostics`."""

    def __init__(self, library, morphset, default_sign_duration: float = DEFAULT_SIGN_DURATION):
        self.lib = library
        self.morphset = morphset
        self.default_sign_duration = default_sign_duration
        self.diagnostics: list[Diagnostic] = []

    @functools.cached_property
    def _names(self) -> frozenset[str]:
        """The rules and signs a misspelt name is matched against: read once per checker (a
        check adds no rule or sign), so a file of unknown names is not O(n x library)."""
        return frozenset(self.lib.rules) | frozenset(self.lib.signs)

    def _error(self, diagnostic: Diagnostic) -> None:
        self.diagnostics.append(diagnostic)

    # -- entry points ----------------------------------------------------------------
    def rule(self, rule: n.Rule) -> n.Rule:
        """A rule with its defaults and body checked (parameters were read at load)."""
        params = tuple(replace(p, default=self.node(p.default, frozenset())) if p.default is not None else p
                       for p in rule.params)
        body = self.node(rule.definition.body.args[-1].value, frozenset(p.name for p in params))
        return replace(rule, params=params, body=body)

    def utterance(self, expr: ast.Expr):
        return self.node(expr, None)

    # -- nodes -----------------------------------------------------------------------
    def node(self, expr: ast.Expr, scope: frozenset | None, manual: bool = False):
        """`scope`: the parameters of the rule being checked (None in an utterance);
        `manual`: inside a manual constraint, where bare names are carried as written."""
        match expr:
            case ast.Number():
                return n.Const(expr.value, expr.span, expr.text)
            case ast.String():
                return n.Const(expr.value, expr.span, repr(expr.value))
            case ast.Symbol():
                return n.Const(n.Quoted(expr.name, expr.span), expr.span, "'" + expr.name)
            case ast.Ref():
                return self._reference(expr, scope)
            case ast.Atom():
                return n.Const(n.AtomValue(expr.name, expr.span), expr.span, "." + expr.name)
            case ast.Bone() | ast.Site():
                kind = "bone" if isinstance(expr, ast.Bone) else "site"
                return n.BoneNode(kind, expr.name, self._carried_args(expr.args, scope), expr.span)
            case ast.Apply():
                return self._apply(expr, scope, manual)
        raise AssertionError(expr)

    def _reference(self, ref: ast.Ref, scope):
        if scope is not None and ref.name in scope:
            return n.Param(ref.name, ref.span)
        if ref.name in n.SPACE_POINTS:
            return n.Const(n.Point(ref.name), ref.span, "^" + ref.name)
        known = sorted(scope or ())
        self._error(diag.unknown_reference(
            ref.span, ref=ref.name, hint=did_you_mean(ref.name, known, quote="^")
            or (f"this rule's parameters are: {', '.join('^' + k for k in known)}" if known else None)))
        return n.Const(None, ref.span, "^" + ref.name)

    def _carried_args(self, args, scope) -> tuple:
        return tuple((a.name, self.node(a.value, scope, manual=True)) for a in args)

    def _apply(self, expr: ast.Apply, scope, manual: bool):
        name = expr.name
        native = NATIVES.get(name)
        if native is not None:
            return native(self, expr, scope)
        if name in MANUAL_OPERATORS:
            return n.ManualNode(name, self._carried_args(expr.args, scope), expr.span)
        if name in self.lib.rules:
            return self._call(self.lib.rules[name], expr, scope)
        sign = self.lib.sign(name)
        if sign is not None:
            return self._sign(expr, scope, True)
        if not expr.args:
            if name in n.SIDES:
                return n.Const(n.Side(name), expr.span, name)
            if name in n.SPACE_POINTS:
                return n.Const(n.Point(name), expr.span, name)
            if manual:
                return n.Const(n.Carried({"name": name}), expr.span, name)
        hint = did_you_mean(name, self._names)
        if expr.args:
            self._error(diag.unknown_rule(expr.span, name=name, hint=hint or "`azeec rules` lists the rules"))
            for arg in expr.args:
                self.node(arg.value, scope)
            return n.Const(None, expr.span, name)
        self.diagnostics.append(diag.unknown_sign(
            expr.span, name=name, seconds=self.default_sign_duration,
            hint=hint or "add it to a lexicon (--lexicon FILE) to give it a duration"))
        return n.SignNode(name, False, None, expr.span)

    def _sign(self, expr: ast.Apply, scope, known: bool):
        """A lexical sign, with at most a placement: `:personne(loc)`, `personne(^Rssp)`."""
        placement = None
        for i, arg in enumerate(expr.args):
            if i > 0 or (arg.name is not None and arg.name not in POINT_PARAMETERS):
                self._error(diag.sign_with_arguments(arg.span, sign=expr.name))
                continue
            placement = self._point(arg.value, scope)
            if not isinstance(placement, (n.Const, n.Param)) or (
                    isinstance(placement, n.Const) and not isinstance(placement.value, n.Point)):
                self._error(diag.placement_not_point_found(arg.span, sign=expr.name, found=ast.describe(arg.value)))
                placement = None
        return n.SignNode(expr.name, known, placement, expr.span)

    def _point(self, expr: ast.Expr, scope):
        """Where a point is expected, a bare name that is no rule or sign (Rssp, loc) is
        the point."""
        if isinstance(expr, ast.Apply) and not expr.args and expr.name not in self.lib.rules and (
                expr.name in n.SPACE_POINTS or self.lib.sign(expr.name) is None):
            return n.Const(n.Point(expr.name), expr.span, expr.name)
        return self.node(expr, scope)

    # -- rule applications -------------------------------------------------------------
    def _call(self, rule: n.Rule, expr: ast.Apply, scope):
        """Bind the arguments: named ones by name, then positional ones to the parameters
        left, in order (as AZee's vertical layout mixes them); a variadic parameter takes
        every item that is left."""
        args, params = expr.args, rule.params
        if len(args) <= len(params) and all(a.name is None for a in args) and not any(p.variadic for p in params):
            return self._call_positional(rule, expr, scope)
        return self._call_general(rule, expr, scope)

    def _call_general(self, rule: n.Rule, expr: ast.Apply, scope):
        params = rule.params
        names = [p.name for p in params]
        by_name = {p.name: p for p in params}
        variadic = next((p for p in params if p.variadic), None)
        given: dict[str, object] = {}
        items: list = []
        problems: list[Diagnostic] = []
        unknown = [a for a in expr.args if a.name is not None and a.name not in by_name]
        named = {a.name for a in expr.args if a.name is not None}
        defined = (Label(rule.span, "defined here", in_text=False),)   # for an editor; the text stays as it was
        for arg in expr.args:
            if arg.name is None:
                continue
            param = by_name.get(arg.name)
            if param is None:
                missing = [p for p in names if p not in named and by_name[p].default is None]
                problems.append(diag.unknown_parameter(
                    arg.span, rule=rule.name, arg=arg.name, labels=defined,
                    hint=did_you_mean(arg.name, missing) or did_you_mean(arg.name, names)
                    or f"expected {rule.signature()}"))
                self.node(arg.value, scope)
            elif param.variadic:
                items.append(self._argument(param, arg.value, scope))
            elif param.name in given:
                first = next(a for a in expr.args if a.name == arg.name)
                problems.append(diag.duplicate_argument(arg.span, arg=arg.name, rule=rule.name,
                                                        labels=(Label(first.span, "first given here"),)))
            else:
                given[param.name] = self._argument(param, arg.value, scope)
        free = [p for p in params if not p.variadic and p.name not in named]
        positional = [a for a in expr.args if a.name is None]
        for param, arg in zip(free, positional):
            given[param.name] = self._argument(param, arg.value, scope)
        rest = positional[len(free):]
        if variadic is not None:
            items += [self._argument(variadic, a.value, scope) for a in rest]
        elif rest:
            written = ", ".join(_written(a.value) if a.name is None else f"{a.name}: {_written(a.value)}"
                                for a in expr.args)
            problems.append(diag.too_many_arguments(rest[0].span, rule=rule.name, expected=len(names),
                                                    plural="s" * (len(names) != 1), given=len(expr.args),
                                                    arguments=written, signature=rule.signature(), labels=defined))
            for arg in rest:
                self.node(arg.value, scope)
        if not unknown:   # a misspelt name is one error, not also a missing argument
            for param in params:
                if param.default is None and not param.variadic and param.name not in given:
                    problems.append(diag.missing_argument(expr.span, rule=rule.name, param=param.name,
                                                          signature=rule.signature(), labels=defined))
            if variadic is not None and not items:
                problems.append(diag.missing_variadic(expr.span, rule=rule.name, param=variadic.name,
                                                      signature=rule.signature(), labels=defined))
        self.diagnostics += problems
        bound = tuple((p.name, tuple(items) if p.variadic else given[p.name]) for p in params
                      if p.variadic or p.name in given)
        return n.Call(rule.name, bound, expr.span)

    def _call_positional(self, rule: n.Rule, expr: ast.Apply, scope):
        """_call_general where every argument is positional, as many as the parameters or
        fewer, and none is variadic (most applications): the parameters in order, then those
        missing (tests/test_rules.py holds the two to the same nodes and diagnostics)."""
        params = rule.params
        bound = tuple((p.name, self._argument(p, a.value, scope)) for p, a in zip(params, expr.args))
        missing = [p for p in params[len(bound):] if p.default is None]
        if missing:
            defined = (Label(rule.span, "defined here", in_text=False),)
            self.diagnostics += [diag.missing_argument(expr.span, rule=rule.name, param=p.name,
                                                       signature=rule.signature(), labels=defined) for p in missing]
        return n.Call(rule.name, bound, expr.span)

    def _argument(self, param: n.RuleParam, expr: ast.Expr, scope):
        if not param.point:
            return self.node(expr, scope)
        value = self._point(expr, scope)
        if not isinstance(value, n.Param) and not (isinstance(value, n.Const) and isinstance(value.value, n.Point)):
            if not (isinstance(value, n.Const) and value.value is None):
                self._error(diag.point_expected(expr.span, param=param.name, found=ast.describe(expr)))
            return n.Const(n.Point("Cssp"), expr.span, "Cssp")
        return value


def _written(expr: ast.Expr) -> str:
    """An argument as the user wrote it, briefly."""
    match expr:
        case ast.Apply():
            return f"{expr.name}(...)" if expr.args else f"{expr.name}()"
        case ast.Number():
            return expr.text
        case ast.Symbol():
            return "'" + expr.name
        case ast.Ref():
            return "^" + expr.name
    return ast.describe(expr)
