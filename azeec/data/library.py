"""The rule library: AZee definitions (templates/*.azee), the lexicon of
lexical signs (templates/lexicon.toml), motion templates (templates/motion.toml, read
by motions.py) and combination policies (templates/combine.toml, read by combine.py).

All of it is data a linguist edits; this module reads it and checks every rule
once, when it loads (checker.py), used or not.
"""
from __future__ import annotations

import copy
import pickle
from collections.abc import Iterator, Mapping
from dataclasses import field, replace
from pathlib import Path

from azeec.base import cache
from azeec.base.limits import read_text
from azeec.base.records import stored
from azeec.data import nodes as n
from azeec.language import syntax as ast
from azeec.data.checker import DEFAULT_SIGN_DURATION, POINT_PARAMETERS, Checker
from azeec.base.diagnostics import CompileError, Diagnostic, Span, fold
from azeec.base.diagnostics import codes as diag
from azeec.data.combine import Combine, read_combine
from azeec.data.morphset import load_morphset
from azeec.data.motions import MotionTemplate, read_motions
from azeec.data.nodes import Call, Param, Rule, RuleParam, SPACE_POINTS
from azeec.data.tomlfile import key_span, line_of, parse_toml, unknown_keys
from azeec.language.parse import parse_definitions
from azeec.language.syntax import NATIVE_OPERATORS
from azeec.base.resources import data, data_files

__all__ = ["DEFAULT_SIGN_DURATION", "Library", "Rule", "Sign", "load_library"]


@stored(eq=False, repr=False)
class Sign:
    """A lexical sign of the lexicon: its gloss and how long it lasts."""
    gloss: str
    duration: float
    source: str
    meaning: str = ""


@stored(eq=False, repr=False)
class Library:
    """Everything a compile is given to expand: rules, signs, motions, policies."""
    rules: Mapping[str, Rule] = field(default_factory=dict)   # the cached built-in ones: Rules
    signs: dict[str, Sign] = field(default_factory=dict)
    folded: dict[str, str] = field(default_factory=dict)    # fold(gloss) -> gloss
    atoms: dict[str, str] = field(default_factory=dict)     # atom (nb-5) -> gloss (five)
    motions: dict[str, MotionTemplate] = field(default_factory=dict)
    combine: Combine = field(default_factory=Combine)
    sources: dict[str, str] = field(default_factory=dict)
    builtin_files: frozenset[str] = frozenset()
    diagnostics: list[Diagnostic] = field(default_factory=list)   # warnings found while loading

    def sign(self, name: str) -> Sign | None:
        """A lexical sign by its gloss, folding case and accents (`Irak` = `irak`)."""
        found = self.signs.get(name)
        if found is None:
            gloss = self.folded.get(fold(name))
            found = self.signs.get(gloss) if gloss is not None else None
        return found


class Rules(Mapping[str, Rule]):
    """The built-in rules as the cache holds them: each its own pickle, read back when first
    asked for. A compile asks for a few of the 43; reading them all was 1.9 ms of every start
    (of the library's 2.3 ms). Their pickles are inside the library's entry, tagged with it."""

    def __init__(self, rules: dict[str, Rule]):
        self._names = tuple(rules)
        self._read = dict(rules)
        self._pickled: dict[str, bytes] = {}

    def __getitem__(self, name: str) -> Rule:
        rule = self._read.get(name)
        if rule is None:        # two threads reading one rule at once keep the first one read
            rule = self._read.setdefault(name, pickle.loads(self._pickled[name]))
        return rule

    def __contains__(self, name) -> bool:
        return name in self._read or name in self._pickled

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __getstate__(self):
        return self._names, {name: self._pickled.get(name) or pickle.dumps(self._read[name], pickle.HIGHEST_PROTOCOL)
                             for name in self._names}

    def __setstate__(self, state):
        self._names, self._pickled = state
        self._read = {}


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
        affected = _affected(lib, set(added))
        _read_trees(lib, affected)
        check_rules(lib, affected)
        check_cycles(lib)
    return lib


def _affected(lib: Library, added: set[str]) -> list[str]:
    """The rules to check: those just added, and any rule that applies one of them."""
    names = set(added)
    for name, rule in lib.rules.items():
        if name not in names and references(rule.body) & added:
            names.add(name)
    return sorted(names)


def _read_trees(lib: Library, names: list[str]) -> None:
    """The syntax trees of the named built-in rules, to check them again: the cached library
    leaves them out (reading them back was 1.5 ms of every start), so their files are parsed again."""
    wanted = {lib.rules[name].span: name for name in names if lib.rules[name].definition is None}
    for file in sorted({span.file for span in wanted}):
        for definition in parse_definitions(lib.sources[file], file):
            if definition.span in wanted:
                name = wanted[definition.span]
                lib.rules[name] = replace(lib.rules[name], definition=definition)


def _builtin_texts() -> dict[str, str]:
    texts = {f"templates/{r.name}": r.read_text("utf-8") for r in data_files("templates", ".azee")}
    for name in ("lexicon.toml", "motion.toml", "combine.toml"):
        texts[f"templates/{name}"] = data("templates").joinpath(name).read_text("utf-8")
    return texts


def builtin_library() -> Library:
    """The templates shipped with azeec, parsed once and then read from a cache
    keyed by their exact text, so a compile does not re-parse them every run. Its rules keep
    their checked bodies, not their syntax trees, which only a check needs (_read_trees)."""
    texts = _builtin_texts()
    return cache.cached("library", sorted(texts.items()), lambda: _without_trees(_parse_builtin(texts)), Library)


def _without_trees(lib: Library) -> Library:
    lib.rules = Rules({name: replace(rule, definition=None) for name, rule in lib.rules.items()})
    return lib


def _parse_builtin(texts: dict[str, str]) -> Library:
    lib = Library(builtin_files=frozenset(texts))
    for name, text in texts.items():
        if name.endswith(".azee"):
            _add_rules(lib, text, name)
    _add_signs(lib, texts["templates/lexicon.toml"], "templates/lexicon.toml")
    lib.sources["templates/motion.toml"] = texts["templates/motion.toml"]
    lib.motions = read_motions(texts["templates/motion.toml"], "templates/motion.toml")
    check_rules(lib, sorted(lib.rules))
    set_combine(lib, texts["templates/combine.toml"], "templates/combine.toml")
    check_cycles(lib)
    return lib


def read_user_file(path: Path) -> str:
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


def _add_signs(lib: Library, text: str, file: str) -> None:
    """`[signs]` with `gloss = seconds` or `gloss = {duration = s, meaning = "..."}`, and
    `[atoms]` with `"nb-5" = "five"` (the sign a dotted atom stands for). A gloss
    replaces an earlier file's gloss with the same folded spelling; two in one file
    that fold together are reported (W104)."""
    lib.sources[file] = text
    doc = parse_toml(text, file)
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
            line = line_of(lines, gloss)
            column = len(lines[line - 1]) - len(lines[line - 1].lstrip()) + 1 if lines else 1
            problems.append(diag.bad_sign_duration(Span(file, line, column), gloss=gloss))
            continue
        key = fold(gloss)
        if key in mine:
            lib.diagnostics.append(diag.glosses_fold_together(Span(file, line_of(lines, gloss), 1), mine=mine[key],
                                                              gloss=gloss, key=key))
        mine[key] = gloss
        earlier = lib.folded.get(key)
        if earlier is not None and earlier != gloss:
            del lib.signs[earlier]
        lib.signs[gloss] = Sign(gloss, float(entry), file, meaning)
        lib.folded[key] = gloss
    atoms = doc.get("atoms", {})
    if not isinstance(atoms, dict) or not all(isinstance(v, str) for v in atoms.values()):
        problems.append(diag.atoms_not_a_table(Span(file, line_of(lines, "[atoms]"), 1)))
    else:
        for atom, gloss in atoms.items():
            if lib.sign(gloss) is None:
                problems.append(diag.atom_of_unknown_sign(Span(file, line_of(lines, f'"{atom}"'), 1), atom=atom,
                                                          gloss=gloss))
            lib.atoms[atom] = gloss
    if problems:
        raise CompileError(problems)


def set_combine(lib: Library, text: str, file: str) -> None:
    """The combination policies (templates/combine.toml, or --combine FILE)."""
    lib.sources[file] = text
    lib.combine = read_combine(text, file, lib.rules)


def references(node) -> set[str]:
    """Rules applied anywhere inside a checked node (iteratively: bodies may be deep)."""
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
