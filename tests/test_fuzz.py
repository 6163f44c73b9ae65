"""Fuzzing: random and mutated sources, templates and lexicons never crash azeec.

Every case runs `azeec check` in-process and must exit 0, or 1 with at least
one diagnostic line; never 70 (internal error), never another code, never an
exception. The default profile is bounded for CI (well under a minute);
`make fuzz` sets AZEEC_FUZZ_EXAMPLES for a long run and prints how many cases
it tried.
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from azeec.cli import main
from azeec.limits import RECURSION_LIMIT

sys.setrecursionlimit(max(sys.getrecursionlimit(), RECURSION_LIMIT))   # as azeec.cli's worker sets it

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = int(os.environ.get("AZEEC_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize="AZEEC_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=list(HealthCheck), database=None)
DIAG = re.compile(r"^(\S.*:\d+:\d+|azeec): error\[E\d{3}\]: ", re.M)
TRIED: dict[str, int] = {}

VALID_FUNCTIONAL = [
    "big-threatening(hot())\n",
    "no-worries(sig: hot())\nbig-threatening(hot())\n",
    "sync('SIG, hot(), 'FACE, key(1, cstr(morph('AU12, .5), morph('AU6, .3))), 'start/end, 'SIG:start:-.25, 'SIG:end:0)\n",
    "key(.5, 'motion, 'bell, cstr(morph('AU1, 1)))\n",
]
VALID_VERTICAL = [
    ":big-threatening\n  :hot\n",
    "sync\n 'SIG\n :hot\n 'FACE\n key\n  1\n  cstr\n   morph\n    'AU12\n    .5\n",
]
TOKENS = ["(", ")", ",", ":", "'", "^", "!", "@", ".", '"', "#", "\n", " ", "\t", "sync", "key", "cstr", "morph",
          "azop", "'AU12", "'AU99", ".5", "-1", "1e308", "nan", "hot()", "big-threatening", ":hot", "^sig", "'SIG",
          "'start/end", "'SIG:start:-.25", "'nodefault", "sig:", "'motion", "'bell", "\\", "\x00", "é", "\u202e"]


def run(tmp_path: Path, source: str, *extra: str, name: str = "f.azee") -> tuple[int, str]:
    path = tmp_path / name
    path.write_bytes(source.encode("utf-8", "surrogatepass"))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(["check", str(path), *extra])
        except SystemExit as exc:  # argparse
            code = exc.code
    return code, err.getvalue()


def assert_clean(code: int, stderr: str, what: str) -> None:
    TRIED[what] = TRIED.get(what, 0) + 1
    assert code in (0, 1), f"exit {code} for {what}:\n{stderr}"
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    if code == 1:
        assert DIAG.search(stderr), f"exit 1 without a diagnostic:\n{stderr}"


@st.composite
def mutated(draw, seeds):
    text = draw(st.sampled_from(seeds))
    for _ in range(draw(st.integers(1, 6))):
        pos = draw(st.integers(0, len(text)))
        op = draw(st.sampled_from(["insert", "delete", "replace", "token", "dup"]))
        if op == "insert":
            text = text[:pos] + draw(st.characters(codec="utf-8")) + text[pos:]
        elif op == "delete":
            text = text[:pos] + text[pos + draw(st.integers(1, 5)):]
        elif op == "replace":
            text = text[:pos] + draw(st.sampled_from(TOKENS)) + text[pos + 1:]
        elif op == "token":
            text = text[:pos] + draw(st.sampled_from(TOKENS)) + text[pos:]
        else:
            end = draw(st.integers(pos, len(text)))
            text = text[:pos] + text[pos:end] * draw(st.integers(2, 4)) + text[end:]
    return text


@st.composite
def vertical(draw):
    lines = draw(st.lists(st.tuples(st.integers(0, 6), st.sampled_from(TOKENS[14:] + ["'A", "1", "x"])),
                          min_size=1, max_size=25))
    return "".join(draw(st.sampled_from([" ", "\t"])) * depth + tok.strip() + "\n" for depth, tok in lines)


@FUZZ
@given(st.text(max_size=200))
def test_random_text(tmp_path_factory, text):
    code, err = run(tmp_path_factory.mktemp("t"), text)
    assert_clean(code, err, "random text")


@FUZZ
@given(mutated(VALID_FUNCTIONAL))
def test_mutated_functional(tmp_path_factory, text):
    code, err = run(tmp_path_factory.mktemp("t"), text)
    assert_clean(code, err, "mutated functional")


@FUZZ
@given(mutated(VALID_VERTICAL), st.sampled_from(["auto", "vertical", "functional"]))
def test_mutated_vertical(tmp_path_factory, text, notation):
    code, err = run(tmp_path_factory.mktemp("t"), text, "--notation", notation)
    assert_clean(code, err, "mutated vertical")


@FUZZ
@given(vertical())
def test_random_indentation(tmp_path_factory, text):
    code, err = run(tmp_path_factory.mktemp("t"), text, "--notation", "vertical")
    assert_clean(code, err, "random indentation")


TEMPLATES = sorted((ROOT / "templates").glob("*.azee"))
LEXICON = (ROOT / "templates" / "lexicon.toml").read_text("utf-8")


@FUZZ
@given(st.data())
def test_mutated_templates(tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("t")
    seed = data.draw(st.sampled_from(TEMPLATES)).read_text("utf-8")
    # keep it small: the first definitions only
    seed = "\n".join(seed.splitlines()[:60]) + "\n"
    rules = tmp / "rules.azee"
    rules.write_bytes(data.draw(mutated([seed])).encode("utf-8", "surrogatepass"))
    code, err = run(tmp, "big-threatening(hot())\nno-worries(hot())\n", "--rules", str(rules))
    assert_clean(code, err, "mutated templates")


@FUZZ
@given(mutated([LEXICON, '[signs]\nhot = 0.8\nmaison = { duration = 1.2, meaning = "house" }\n']))
def test_mutated_lexicons(tmp_path_factory, text):
    tmp = tmp_path_factory.mktemp("t")
    lexicon = tmp / "lex.toml"
    lexicon.write_bytes(text.encode("utf-8", "surrogatepass"))
    code, err = run(tmp, "big-threatening(hot())\nmaison\n", "--lexicon", str(lexicon))
    assert_clean(code, err, "mutated lexicons")


@pytest.fixture(scope="module", autouse=True)
def report_count():
    yield
    total = sum(TRIED.values())
    line = f"fuzz: {total} cases (" + ", ".join(f"{k}: {v}" for k, v in sorted(TRIED.items())) + ")"
    print("\n" + line)
    out = os.environ.get("AZEEC_FUZZ_REPORT")
    if out:
        Path(out).write_text(line + "\n")
