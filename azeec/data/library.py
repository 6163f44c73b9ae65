"""The rule library: AZee definitions (templates/*.azee), the lexicon of
lexical signs (templates/lexicon.toml) and motion templates (templates/motion.toml).

All of it is data a linguist edits; this module reads it and checks every rule
once, when it loads (checker.py), used or not.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from azeec.base import cache
from azeec.data import vocab
from azeec.language import syntax as ast
from azeec.data.checker import DEFAULT_SIGN_DURATION, POINT_PARAMETERS, Checker
from azeec.base.diagnostics import CompileError, Diagnostic, Message, Span, did_you_mean, fold
from azeec.base.diagnostics import codes as diag
from azeec.data.nodes import Call, Param, Rule, RuleParam, SPACE_POINTS
from azeec.language.parse import parse_definitions
from azeec.language.syntax import NATIVE_OPERATORS
from azeec.base.resources import data, data_files

__all__ = ["DEFAULT_SIGN_DURATION", "Library", "Rule", "Sign", "load_library"]


@dataclass(frozen=True)
class Sign:
    gloss: str
    duration: float
    source: str
    meaning: str = ""


@dataclass
class Library:
    rules: dict[str, Rule] = field(default_factory=dict)
    signs: dict[str, Sign] = field(default_factory=dict)
    folded: dict[str, str] = field(default_factory=dict)    # fold(gloss) -> gloss
    atoms: dict[str, str] = field(default_factory=dict)     # atom (nb-5) -> gloss (five)
    motions: dict[str, dict] = field(default_factory=dict)
    combine: dict = field(default_factory=dict)
    settings: dict[str, float] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    builtin_files: frozenset[str] = frozenset()
    diagnostics: list[Diagnostic] = field(default_factory=list)   # warnings found while loading

    def names(self) -> list[str]:
        return sorted(set(self.rules) | set(self.signs))

    def sign(self, name: str) -> Sign | None:
        """A lexical sign by its gloss, folding case and accents (`Irak` = `irak`)."""
        found = self.signs.get(name)
        if found is None:
            gloss = self.folded.get(fold(name))
            found = self.signs.get(gloss) if gloss is not None else None
        return found


def load_library(extra_lexicons: list[Path] = (), extra_rules: list[Path] = ()) -> Library:
    """The built-in templates, then the user's files on top; the user's rules (and any
    built-in rule that applies a rule they redefine) are checked once loaded."""
    lib = builtin_library()
    if not extra_rules and not extra_lexicons:
        return lib
    lib = copy.copy(lib)
    lib.rules, lib.signs, lib.folded, lib.atoms = dict(lib.rules), dict(lib.signs), dict(lib.folded), dict(lib.atoms)
    lib.sources, lib.diagnostics = dict(lib.sources), []
    added: list[str] = []
    problems: list[Diagnostic] = []
    for path in extra_rules:
        try:
            added += _add_rules(lib, read_user_file(path), str(path))
        except CompileError as exc:
            problems += exc.diagnostics
    for path in extra_lexicons:
        try:
            _add_signs(lib, read_user_file(path), str(path))
        except CompileError as exc:
            problems += exc.diagnostics
    if problems:
        raise CompileError(problems)
    if extra_rules:
        check_rules(lib, _affected(lib, set(added)))
        check_cycles(lib)
    return lib


def _affected(lib: Library, added: set[str]) -> list[str]:
    """The rules to check: those just added, and any rule that applies one of them."""
    names = set(added)
    for name, rule in lib.rules.items():
        if name not in names and references(rule.body) & added:
            names.add(name)
    return sorted(names)


def _builtin_texts() -> dict[str, str]:
    texts = {f"templates/{r.name}": r.read_text("utf-8") for r in data_files("templates", ".azee")}
    for name in ("lexicon.toml", "motion.toml", "combine.toml"):
        texts[f"templates/{name}"] = data("templates").joinpath(name).read_text("utf-8")
    return texts


def builtin_library() -> Library:
    """The templates shipped with azeec, parsed once and then read from a cache
    keyed by their exact text, so a compile does not re-parse them every run."""
    texts = _builtin_texts()
    return cache.cached("library", sorted(texts.items()), lambda: _parse_builtin(texts), Library)


def _parse_builtin(texts: dict[str, str]) -> Library:
    lib = Library(builtin_files=frozenset(texts))
    for name, text in texts.items():
        if name.endswith(".azee"):
            _add_rules(lib, text, name)
    _add_signs(lib, texts["templates/lexicon.toml"], "templates/lexicon.toml")
    _add_motions(lib, texts["templates/motion.toml"], "templates/motion.toml")
    check_rules(lib, sorted(lib.rules))
    set_combine(lib, texts["templates/combine.toml"], "templates/combine.toml")
    check_cycles(lib)
    return lib


def read_user_file(path: Path) -> str:
    from azeec.base.limits import read_text
    return read_text(path)


def _add_rules(lib: Library, text: str, file: str) -> list[str]:
    """Read a file's definitions and their parameters; their bodies are checked
    once every file is read (check_rules), since a body may apply a later rule."""
    lib.sources[file] = text
    problems: list[Diagnostic] = []
    added: list[str] = []
    group = Path(file).stem.split(".")[0]
    for definition in parse_definitions(text, file):
        try:
            rule = _rule(definition, group)
        except CompileError as exc:
            problems += exc.diagnostics
            continue
        if rule.name in NATIVE_OPERATORS:
            problems.append(diag.native_redefined(rule.span, rule=rule.name))
            continue
        lib.rules[rule.name] = rule
        added.append(rule.name)
    if problems:
        raise CompileError(problems)
    return added


def _rule(definition: ast.Definition, group: str) -> Rule:
    """`azop 'p1 'nodefault 'p2 <default> 'p3 'variadic ... <body>`: named pairs, then the body."""
    items = list(definition.body.args)
    if not items:
        raise CompileError(diag.definition_without_body(definition.body.span, definition=definition.name))
    *head, body = items
    params: list[RuleParam] = []
    for arg in head:
        if arg.name is None:
            if isinstance(arg.value, ast.Symbol):
                raise CompileError(diag.parameter_without_default(arg.span, param=arg.value.name))
            raise CompileError(diag.parameter_name_expected(arg.span, found=ast.describe(arg.value)))
        marker = arg.value.name if isinstance(arg.value, ast.Symbol) else None
        if marker == "variadic" and any(p.variadic for p in params):
            raise CompileError(diag.two_variadic_parameters(arg.span, definition=definition.name))
        default = None if marker in ("nodefault", "variadic") else arg.value
        point = arg.name in POINT_PARAMETERS or (isinstance(default, ast.Ref) and default.name in SPACE_POINTS)
        params.append(RuleParam(arg.name, default, marker == "variadic", point))
    if body.name is not None:
        raise CompileError(diag.azop_body_not_last(body.span))
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise CompileError(diag.parameter_twice(definition.span, definition=definition.name))
    variadic = [i for i, p in enumerate(params) if p.variadic]
    if variadic and variadic[0] != len(params) - 1:
        raise CompileError(diag.variadic_not_last(definition.span, definition=definition.name))
    return Rule(definition.name, tuple(params), None, definition.doc, definition.span, group,
                definition=definition)


def check_rules(lib: Library, names: list[str]) -> None:
    """Check the named rules' bodies into nodes (checker.py); every error found is
    raised, the warnings are kept in lib.diagnostics. Aliases are marked."""
    from azeec.data.morphset import load_morphset

    checker = Checker(lib, load_morphset())
    for name in names:
        lib.rules[name] = checker.rule(lib.rules[name])
    problems = [d for d in checker.diagnostics if d.is_error]
    if problems:
        raise CompileError(problems)
    lib.diagnostics += [d for d in checker.diagnostics if not d.is_error]
    for name in names:
        rule = lib.rules[name]
        lib.rules[name] = replace(rule, alias_of=_alias_of(rule, lib))


def _alias_of(rule: Rule, lib: Library) -> str | None:
    """A rule whose body only applies another rule to its own parameters, in order."""
    body = rule.body
    if not isinstance(body, Call) or body.rule == rule.name or body.rule not in lib.rules:
        return None
    target = lib.rules[body.rule]
    if [p.name for p in target.params] != [name for name, _ in body.args] or len(rule.params) != len(target.params):
        return None
    if all(isinstance(v, Param) and v.name == p.name for p, (_, v) in zip(rule.params, body.args)):
        return body.rule
    return None


def _toml(text: str, file: str, malformed: Message = diag.malformed_lexicon_toml) -> dict:
    import tomllib   # the shipped templates come parsed, from the cache

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        line = getattr(exc, "lineno", None)
        col = getattr(exc, "colno", None)
        if line is None:   # Python < 3.14: the position is only in the message
            import re
            found = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
            line, col = (int(found[1]), int(found[2])) if found else (1, 1)
        raise CompileError(malformed(Span(file, line, col), why=str(exc).split(' (at')[0])) from None


def key_span(text: str, file: str, key: str, table: str | None = None) -> Span:
    """Where a TOML key is written: `key = ...` under [table] (or before any table), or the
    header of table `key` itself ([key], [key.sub], [table.key])."""
    import re
    full = key if table is None else f"{table}.{key}"
    current = None
    for number, line in enumerate(text.splitlines(), 1):
        header = re.match(r"\s*\[\[?\s*([^\]]+?)\s*\]", line)
        if header:
            current = header[1].replace('"', "")
            if current == full or current.startswith(full + "."):
                return Span(file, number, line.index("[") + 1)
            continue
        written = re.match(r'\s*("?)([^"=\s]+)\1\s*=', line)
        if written and written[2] == key and current == table:
            return Span(file, number, written.start(1) + 1)
    return Span(file, 1, 1)


def unknown_keys(doc: dict, allowed, text: str, file: str, unknown: Message, what: str,
                 table: str | None = None) -> list[Diagnostic]:
    """An error for each key of `doc` (the top of a TOML file, or one of its tables) that
    azeec would otherwise ignore: a misspelt key must not pass in silence."""
    return [unknown(key_span(text, file, key, table), key=key, what=what,
                    suggestion=did_you_mean(key, allowed) or "expected " + ", ".join(sorted(allowed)))
            for key in doc if key not in allowed]


def _add_signs(lib: Library, text: str, file: str) -> None:
    """`[signs]` with `gloss = seconds` or `gloss = {duration = s, meaning = "..."}`, and
    `[atoms]` with `"nb-5" = "five"` (the sign a dotted atom stands for). A gloss
    replaces an earlier file's gloss with the same folded spelling; two in one file
    that fold together are reported (W104)."""
    lib.sources[file] = text
    doc = _toml(text, file)
    problems = unknown_keys(doc, ("signs", "atoms"), text, file, diag.unknown_lexicon_key,
                            "a lexicon (its tables are [signs] and [atoms])")
    if "signs" not in doc and "atoms" not in doc:
        problems.append(diag.lexicon_without_signs(Span(file, 1, 1)))
    if problems:
        raise CompileError(problems)
    signs = doc.get("signs", {})
    if not isinstance(signs, dict):
        raise CompileError(diag.signs_not_a_table(key_span(text, file, "signs")))
    lines = text.splitlines()
    problems: list[Diagnostic] = []
    mine: dict[str, str] = {}
    for gloss, entry in signs.items():
        meaning = ""
        if isinstance(entry, dict):
            meaning = str(entry.get("meaning", ""))
            entry = entry.get("duration")
        if isinstance(entry, bool) or not isinstance(entry, (int, float)) or not 0 < entry <= 60:
            line = _line_of(lines, gloss)
            column = len(lines[line - 1]) - len(lines[line - 1].lstrip()) + 1 if lines else 1
            problems.append(diag.bad_sign_duration(Span(file, line, column), gloss=gloss))
            continue
        key = fold(gloss)
        if key in mine:
            lib.diagnostics.append(diag.glosses_fold_together(Span(file, _line_of(lines, gloss), 1),
                                                              mine=mine[key], gloss=gloss, key=key))
        mine[key] = gloss
        earlier = lib.folded.get(key)
        if earlier is not None and earlier != gloss:
            del lib.signs[earlier]
        lib.signs[gloss] = Sign(gloss, float(entry), file, meaning)
        lib.folded[key] = gloss
    atoms = doc.get("atoms", {})
    if not isinstance(atoms, dict) or not all(isinstance(v, str) for v in atoms.values()):
        problems.append(diag.atoms_not_a_table(Span(file, _line_of(lines, "[atoms]"), 1)))
    else:
        for atom, gloss in atoms.items():
            if lib.sign(gloss) is None:
                problems.append(diag.atom_of_unknown_sign(Span(file, _line_of(lines, f'"{atom}"'), 1), atom=atom,
                                                           gloss=gloss))
            lib.atoms[atom] = gloss
    if problems:
        raise CompileError(problems)


def _line_of(lines: list[str], key: str) -> int:
    for number, line in enumerate(lines, 1):
        if line.strip().startswith((key, f'"{key}"')):
            return number
    return 1


def _add_motions(lib: Library, text: str, file: str) -> None:
    lib.sources[file] = text
    doc = _toml(text, file)
    lib.settings.update({k: float(v) for k, v in doc.get("settings", {}).items()})

    lines = text.splitlines()
    for name, template in doc.get("motion", {}).items():
        problem = vocab.check_template(name, template) if isinstance(template, dict) else f"motion.{name} must be a table"
        if problem:
            raise CompileError(diag.bad_motion_template(Span(file, _line_of(lines, f"[motion.{name}]"), 1),
                                                        problem=problem))
        lib.motions[name] = dict(template)


def set_combine(lib: Library, text: str, file: str) -> None:
    """The combination policies (templates/combine.toml, or --combine FILE)."""

    lib.sources[file] = text
    doc = _toml(text, file, diag.malformed_combine_toml)
    lines = text.splitlines()
    problems = unknown_keys(doc, ("default", "group", "priority"), text, file, diag.unknown_combine_key,
                            "a combination file")
    policies = {"default": doc.get("default", "sum")}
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
        where = Span(file, _line_of(lines, f"[group.{name}]"), 1)
        if not isinstance(group, dict) or not isinstance(group.get("morphs"), list):
            raise CompileError(diag.group_without_morphs(where, name=name))
        policies[f"group:{name}"] = group.get("policy", "sum")
    for key, policy in policies.items():
        if policy not in vocab.POLICIES:
            raise CompileError(diag.unknown_combination_policy(
                Span(file, _line_of(lines, "default") if key == "default" else 1, 1),
                policy=policy, group=key.replace("group:", ""), policies=", ".join(vocab.POLICIES)))
    from azeec.data.morphset import load_morphset

    morphset = load_morphset()
    by_morph: dict[str, str] = {}
    for name, group in groups.items():
        where = Span(file, _line_of(lines, f"[group.{name}]"), 1)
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
        raise CompileError(diag.bad_priority_table(Span(file, _line_of(lines, "[priority]"), 1)))
    for rule in priority:
        if rule not in lib.rules:
            raise CompileError(diag.priority_unknown_rule(Span(file, _line_of(lines, rule), 1), rule=rule,
                                                             hint=did_you_mean(rule, lib.rules)
                                                             or "`azeec rules` lists the rules"))
    lib.combine = {"default": policies["default"],
                   "morphs": {m: policies[f"group:{g}"] for m, g in by_morph.items()},
                   "groups": by_morph, "priority": {k: float(v) for k, v in priority.items()}}


def references(node) -> set[str]:
    """Rules applied anywhere inside a checked node (iteratively: bodies may be deep)."""
    from azeec.data import nodes as n

    found: set[str] = set()
    stack = [node]
    while stack:
        item = stack.pop()
        if isinstance(item, Call):
            found.add(item.rule)
            for _, value in item.args:
                stack.extend(value if isinstance(value, tuple) else (value,))
        elif isinstance(item, n.SyncNode):
            stack.extend(b.value for b in item.blocks)
        elif isinstance(item, (n.KeyNode,)):
            stack.extend(item.constraints)
        elif isinstance(item, n.CstrNode):
            stack.extend(item.items)
        elif isinstance(item, n.SeriesNode):
            stack.append(item.items)
    return found


def check_cycles(lib: Library) -> None:
    """AZee has no conditionals, so a rule that reaches itself never ends."""
    known = lib.rules.keys()   # a rule's parameter defaults expand with it too
    graph = {name: sorted(references(rule.body).union(*(references(p.default) for p in rule.params
                                                       if p.default is not None)) & known)
             for name, rule in lib.rules.items()}
    state: dict[str, int] = {}
    problems: list[Diagnostic] = []
    for root in sorted(graph):
        if state.get(root):
            continue
        stack = [(root, iter(graph[root]))]
        path = [root]
        state[root] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                state[node] = 2
                stack.pop()
                path.pop()
                continue
            if state.get(child) == 1:
                cycle = path[path.index(child):] + [child]
                problems.append(diag.rule_cycle(lib.rules[child].span, cycle=" -> ".join(cycle)))
            elif not state.get(child):
                state[child] = 1
                stack.append((child, iter(graph[child])))
                path.append(child)
    if problems:
        raise CompileError(problems)
