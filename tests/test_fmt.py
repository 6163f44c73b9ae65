"""`azeec fmt --to vertical|functional`: the same tree in the other notation, comments kept."""
from __future__ import annotations

import re

import pytest

from azeec.base.diagnostics import CompileError
from azeec.language.comments import comments
from azeec.language.fmt import format_text
from azeec.language.parse import detect_notation, parse
from azeec.language.syntax import shape
from conftest import ROOT, cli, run_cli

FILES = sorted([*(ROOT / "examples").glob("*.azee"), *(ROOT / "templates").glob("*.azee"),
                *(ROOT / "tests" / "published").glob("*.azee")])


def tree(text: str):
    return shape(parse(text, "x.azee").utterances)


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_round_trip_through_the_other_notation_gives_the_same_tree_and_keeps_the_comments(path):
    text = path.read_text("utf-8")
    mine = detect_notation(text)
    other = "functional" if mine == "vertical" else "vertical"
    there = format_text(text, path.name, other)
    back = format_text(there, path.name, mine)
    assert detect_notation(there) == other
    assert tree(there) == tree(text) == tree(back)
    written = [c.text for c in comments(text)]
    assert written, f"{path.name} should open with a comment saying what it is"
    assert [c.text for c in comments(there)] == written
    assert [c.text for c in comments(back)] == written
    assert format_text(back, path.name, mine) == back, "fmt is stable"


def test_named_arguments_are_printed_as_published():
    assert format_text("info-about(topic: cat(), info: cute())\n", "u.azee", "vertical") == \
        ":info-about\n 'topic\n :cat\n 'info\n :cute\n"
    assert format_text(":info-about\n  'topic\n  :cat\n  'info\n  :cute\n", "u.azee", "functional") == \
        "info-about(topic: cat(), info: cute())\n"
    # after a quoted name the reader would pair with it, the value goes under its 'name line
    text = "sync(SIG: hot(), 'start, 'x, FACE: key(1, cstr(morph('AU12, .5))))\n"
    vertical = format_text(text, "u.azee", "vertical")
    assert "'FACE\n key\n" in vertical and tree(vertical) == tree(text)
    text = "p('x, a: b())\n"
    vertical = format_text(text, "u.azee", "vertical")
    assert vertical == ":p\n 'x\n 'a\n  :b\n" and tree(vertical) == tree(text)


def test_comments_stay_with_their_lines():
    text = ("# above\ninfo-about(  # opens\n  # the topic\n  topic: cat(),  # a cat\n"
            "  info: cute(),\n)\n# the end\n")
    vertical = format_text(text, "u.azee", "vertical")
    assert vertical == (
        "# above\n:info-about  # opens\n # the topic\n 'topic  # a cat\n :cat\n 'info\n :cute\n\n# the end\n")
    again = format_text(vertical, "u.azee", "functional")
    assert again.startswith("# above\ninfo-about(  # opens\n  # the topic\n  topic: cat(),  # a cat\n")


def test_bones_and_sides_keep_their_published_forms():
    text = "key(1, cstr(orient(dir: !index(L, 2), along: oppvect(dir(!palm(L)))), place(@I_TIP(s))))\n"
    vertical = format_text(text, "u.azee", "vertical")
    assert "!index L 2" in vertical and "!palm L" in vertical and "@I_TIP s" in vertical
    assert tree(vertical) == tree(text)
    assert tree(":x\n @I_TIP(s)\n") == tree(":x\n @I_TIP s\n") == tree("x(@I_TIP(s))")


def test_a_name_the_other_notation_cannot_spell_is_refused():
    with pytest.raises(CompileError) as info:
        format_text("sync\n 'A,B\n :hot\n", "u.azee", "functional", notation="vertical")
    (diag,) = info.value.diagnostics
    assert diag.code == "E012" and "'A,B" in diag.message and (diag.span.line, diag.span.column) == (2, 2)


def test_fmt_on_the_command_line(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(":big-threatening\n :hot\n")
    done = run_cli("fmt", "--to", "functional", str(src))
    assert done.returncode == 0 and done.stdout == "big-threatening(hot())\n"
    out = tmp_path / "f.azee"
    assert cli("fmt", "--to", "functional", src, "-o", out)[0] == 0
    assert out.read_text() == "big-threatening(hot())\n"
    code, stderr = cli("fmt", "--to", "vertical", src, "-o", src)
    assert code == 2 and "E303" in stderr
    src.write_text("sync\n 'A,B\n :hot\n")
    code, stderr = cli("fmt", "--to", "functional", "--notation", "vertical", src)
    assert code == 1 and re.search(r"u\.azee:2:2: error\[E012\]", stderr)
    src.write_text("big-threatening(hot()\n")
    assert cli("fmt", "--to", "vertical", src)[0] == 1
