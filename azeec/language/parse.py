"""Parse: AZee source text, in either notation, into the syntax tree.

The grammars live in grammar/*.lark. Both notations give the same tree, so
`big-threatening(hot())` and its vertical form compile to the same file. What the quick
reader (reader.py) does not take, lark reads (lalr.py), and says what is wrong.
"""
from __future__ import annotations

import re

from azeec.language import syntax as ast
from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_NESTING
from azeec.language.comments import code_of
from azeec.language.reader import read
from azeec.language.syntax import MANUAL_OPERATORS, NATIVE_OPERATORS


# A site or bone with a side in parentheses (`@I_TIP(s)`) is vertical notation too.
SIDE_SUFFIX = re.compile(r"[!@][^\W\d][\w\-]*\([^()\s]*\)")
FUNCTIONAL_HINT = re.compile(r"[(),]")


def detect_notation(text: str) -> str:
    """Functional if a code line has parentheses or commas; vertical if lines
    are indented or start with a sigil; functional (bare sign names) otherwise."""
    vertical = False
    for line in text.splitlines():
        code = code_of(line)
        if FUNCTIONAL_HINT.search(SIDE_SUFFIX.sub("", code)):
            return "functional"
        stripped = code.strip()
        if stripped and (code[0] in " \t" or stripped[0] in ":'"):
            vertical = True
    return "vertical" if vertical else "functional"


def parse(text: str, file: str, notation: str = "auto") -> ast.Module:
    """Parse one source file into its utterances."""
    if notation == "auto":
        notation = detect_notation(text)
    if notation == "functional":
        utterances = _run(text, file, notation)
    elif notation == "vertical":
        utterances = _run(text, file, notation)
    else:
        raise ValueError(notation)
    for utterance in utterances:
        _check_depth(utterance)
    return ast.Module(file, notation, tuple(utterances))


def _check_depth(expr: ast.Expr) -> None:
    """E007 beyond MAX_NESTING levels (iteratively: the point is deep trees)."""
    stack = [(expr, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING:
            raise CompileError(diag.nesting_too_deep(node.span, limit=MAX_NESTING))
        if isinstance(node, (ast.Apply, ast.Bone, ast.Site)):
            stack.extend((a.value, depth + 1) for a in node.args)


def parse_definitions(text: str, file: str, notation: str = "auto") -> list[ast.Definition]:
    """A template file: `name` lines, each followed by its `azop` definition
    (`name` then `azop(...)` in the functional notation)."""
    module = parse(text, file, notation)
    lines = text.splitlines()
    defs: list[ast.Definition] = []
    items = list(module.utterances)
    i = 0
    while i < len(items):
        head = items[i]
        if isinstance(head, ast.Apply) and not head.args and head.name in (*NATIVE_OPERATORS, *MANUAL_OPERATORS) \
                and i + 1 < len(items) and isinstance(items[i + 1], ast.Apply) and items[i + 1].name == "azop":
            raise CompileError(diag.native_redefined(head.span, rule=head.name))
        if not (isinstance(head, ast.Apply) and not head.args and head.name not in NATIVE_OPERATORS):
            raise CompileError(diag.definition_name_expected(head.span, found=ast.describe(head)))
        body = items[i + 1] if i + 1 < len(items) else None
        if not (isinstance(body, ast.Apply) and body.name == "azop"):
            where = body.span if body is not None else head.span
            raise CompileError(diag.definition_without_azop(where, head=head.name))
        defs.append(ast.Definition(head.name, body, head.span, _doc_comment(lines, head.span.line)))
        i += 2
    return defs


def _doc_comment(lines: list[str], line: int) -> str:
    """The `#` comment lines right above a definition are its description."""
    doc: list[str] = []
    j = line - 2
    while j >= 0 and lines[j].lstrip().startswith("#"):
        doc.append(lines[j].lstrip()[1:].strip())
        j -= 1
    return " ".join(reversed(doc)).strip()


def _run(text: str, file: str, notation: str):
    source = text if text.endswith("\n") else text + "\n"
    _prescan(source, file)
    if notation == "vertical":
        _check_first_line(source, file)
    if notation == "functional":
        found = read(source, file)     # lark's tree, sooner; None: lark reads it (and says what is wrong)
        if found is not None:
            return ast.top_level(found, file)
    from azeec.language import lalr   # lazy: importing lark is ~12 ms of a one-sign start
    return lalr.run(source, file, notation)


TEMPLATE_VARIABLE = re.compile(r"(?:(?<=^)|(?<=[\s(,]))(:?\?[^\W\d][\w\-$]*|:?\?)", re.M)
CURLY_QUOTES = "\u2018\u2019\u201a\u201b\u201c\u201d\u201e\u2032"


def _prescan(source: str, file: str) -> None:
    """Template variables (`?info`, `:?info-about`) and typographic quotes, where a
    parser would only see an unexpected character: every one, with what to write."""
    if "?" not in source and not any(q in source for q in CURLY_QUOTES):
        return     # neither can be there: no need to read each line
    problems = []
    for number, line in enumerate(source.splitlines(), 1):
        code = _blank_strings(code_of(line))
        for found in TEMPLATE_VARIABLE.finditer(code):
            written = found[1]
            problems.append(diag.template_variable(Span(file, number, found.start(1) + 1, number, found.end(1) + 1),
                                                   written=written))
        for column, char in enumerate(code, 1):
            if char in CURLY_QUOTES:
                problems.append(diag.typographic_quote(Span(file, number, column, number, column + 1), char=char))
    if problems:
        raise CompileError(problems)


def _blank_strings(code: str) -> str:
    """The line with the inside of its "strings" blanked, columns kept."""
    return re.sub(r'"(\\.|[^"\\])*"?', lambda m: " " * len(m[0]), code)


def _check_first_line(source: str, file: str) -> None:
    for number, line in enumerate(source.splitlines(), 1):
        code = code_of(line)
        if code.strip():
            if code[0] in " \t":
                raise CompileError(diag.indented_first_line(Span(file, number, 1, number, 2)))
            return


