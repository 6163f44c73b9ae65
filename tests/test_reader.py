"""The quick reader of the functional notation (azeec/language/reader.py) against lark's
parser and the functional builder, its reference: the same tree, span for span and with
every field (closes_at too), for every file lark accepts, and no tree (None, so lark
reports the error) for every file it rejects: the shipped examples, snippets of each
shape, and random text made of the notation's pieces."""
from __future__ import annotations

import dataclasses
import random
import re

import pytest
from lark import Lark
from lark.exceptions import UnexpectedInput

from azeec.base.diagnostics import CompileError, Span
from azeec.base.resources import data
from azeec.language.syntax import top_level
from azeec.language.lalr import parser
from azeec.language.parse import parse
from azeec.language.reader import TERMINALS, read
from conftest import ROOT


def whole(node) -> object:
    """A node with every field, those equality leaves out included, as nested tuples."""
    if isinstance(node, (list, tuple)):
        return tuple(whole(x) for x in node)
    if isinstance(node, Span):
        return ("Span", node.file, node.line, node.column, node.end_line, node.end_column)
    if dataclasses.is_dataclass(node):
        return (type(node).__name__,) + tuple(whole(getattr(node, f.name)) for f in dataclasses.fields(node))
    return node


def by_lark(source: str, file: str):
    """What parse.py's lark path makes of `source`: the tree, a CompileError's codes, or None."""
    lark, builder = parser("functional")
    builder.file = file
    try:
        return whole(lark.parse(source))
    except UnexpectedInput:
        return None
    except CompileError as exc:
        return [d.code for d in exc.diagnostics]


def by_reader(source: str, file: str):
    found = read(source, file)
    if found is None:
        return None
    try:
        return whole(top_level(found, file))
    except CompileError as exc:
        return [d.code for d in exc.diagnostics]


def same(source: str, file: str = "t.azee") -> object:
    source = source if source.endswith("\n") else source + "\n"
    expected = by_lark(source, file)
    assert by_reader(source, file) == expected, source
    return expected


def functional_files():
    files = sorted(ROOT.glob("examples/*.azee")) + sorted(ROOT.glob("templates/*.azee")) \
        + sorted(ROOT.glob("docs/**/*.azee"))
    return [f for f in files if parse(f.read_text("utf-8"), str(f)).notation == "functional"]


def test_every_functional_example_is_read_as_lark_reads_it():
    files = functional_files()
    assert len(files) >= 20
    for path in files:
        tree = same(path.read_text("utf-8"), str(path))
        assert isinstance(tree, tuple) and tree, path      # read, not handed back to lark


SHAPES = [
    "hot()", "hot", ":hot()", "big-threatening(hot())", "big-threatening( hot ( ) )", "a(b(c(d())))",
    "info-about(topic: cat(), info: hot())", "info-about(topic:cat(),info:hot(),)", "f(:topic: x)",
    "f(a :b)", "a :b", "a:b", "f(a::b)", "f(a: :b)", "f('topic, cat())", "f('a 'b)", "morph('AU12, .5)",
    "key(1.5, cstr(morph('AU12, -.4), morph('AU1, +1e-1)))", 'f("a \\"quoted\\" \\n string")', "f(^x, .nb-5)",
    "!index(L, 2)", "@I_TIP(s)", "!index", "@FH", "f(!palm(L), @FH)", "sync('start/end, 'A:start:0.5, 'A:end, x)",
    "a() b() c()", "a()\n\n  b()   # a comment (with parentheses)\n", "# only a comment", "", "f(\n  a,\n  b\n)",
    "'topic x()", "1 2 3", "f(a)(b)", "f(a b)", "f(,)", "f(a,,b)", "f(a:)", "f(a: b: c)", "f(1: x)", "(a)",
    "f(", "f)", ")", ",", ":", ": a", "f(: a)", "!b: x", "f(!b: x)", "a.b", "1.5.3", ".x.y", "é-ça(ü())",
    "f(x$y, a-b_c)", ":info-about(topic: :cat(), info: x)", "f (x)", "f\n(x)", "a b(c)", "f(a b(c))", "f(: b(c))", "+", "f(a)\r\ng()\r\n", "f(\ta\x0b,\x0cb)", "a\u2028b()", "f(2x)", "x'y", "f(\"a\nb\")",
]


@pytest.mark.parametrize("source", SHAPES)
def test_each_shape_is_read_as_lark_reads_it(source):
    same(source)


def test_the_reader_reads_every_file_lark_reads():
    """Not a None for a good file: a None would silently send it to the slow path."""
    accepted = [s for s in SHAPES if by_lark(s + "\n", "t.azee") is not None]
    assert len(accepted) >= 35
    assert all(read(s + "\n", "t.azee") is not None for s in accepted)


PIECES = ["a", "hot", ":b", "f(", "g (", ")", ",", ":", " ", "\n", "\t", "'x", "'A:start:1", "1", "-.5", "2e3",
          ".x", "!bone", "@SITE", "^ref", '"s"', '"#"', "# c\n", "(", "é", "?", "x-y", ""]


def test_random_text_is_read_as_lark_reads_it():
    rng = random.Random(17)
    accepted = rejected = 0
    for _ in range(4000):
        source = "".join(rng.choice(PIECES) for _ in range(rng.randint(1, 14)))
        if same(source) is None:
            rejected += 1
        else:
            accepted += 1
    assert accepted > 500 and rejected > 500      # both sides of the grammar were tried


def test_the_tokens_are_the_grammars_terminals():
    """The reader's token patterns match what grammar/functional.lark's terminals match
    (NAME without its `:`, which the reader joins to the name where the grammar's lexer
    would), probed on random strings of the characters that matter."""
    grammar = Lark(data("grammar").joinpath("functional.lark").read_text("utf-8"), parser="lalr")
    theirs = {t.name: re.compile(t.pattern.to_regexp()) for t in grammar.terminals}
    ours = {name: re.compile(pattern) for name, pattern in TERMINALS if name not in ("IGNORED", "CALL")}
    assert dict(TERMINALS)["CALL"] == f"({dict(TERMINALS)['NAME']})\\("      # a NAME and a "("
    assert set(ours) == set(theirs) - {"COMMENT", "__IGNORE_0", "__IGNORE_1"}
    rng = random.Random(7)
    alphabet = "aZé_9-$.+eE'\"^!@#:,() \n\\x"
    probes = ["".join(rng.choice(alphabet) for _ in range(rng.randint(1, 6))) for _ in range(20000)]
    matched = 0
    for probe in probes:
        for name, pattern in ours.items():
            mine = pattern.fullmatch(probe) is not None
            if name != "NAME" or not probe.startswith(":"):
                assert mine == (theirs[name].fullmatch(probe) is not None), (name, probe)
            matched += mine
        assert (ours["NAME"].fullmatch(probe) is not None) == (theirs["NAME"].fullmatch(":" + probe) is not None)
    assert matched > 1000


def test_a_deep_file_is_read_without_recursion():
    depth = 20000
    source = "f(" * depth + ")" * depth + "\n"
    tree = read(source, "deep.azee")
    assert tree is not None and len(tree) == 1
    node, levels = tree[0], 1
    while node.args:
        node, levels = node.args[0].value, levels + 1
    assert levels == depth
