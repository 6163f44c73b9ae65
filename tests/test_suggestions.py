"""Diagnostics at scale (issue 17): 'did you mean' hints come from an index of the known
names (azeec/data/suggestions.py) and quoted lines from a line index (Sources), so a file
with a warning on every line costs time linear in its lines. Both must say exactly what
the direct computation says: difflib's get_close_matches over the candidates, and the
file's text.splitlines()."""
from __future__ import annotations

import difflib
import random
import sys

import pytest

from conftest import ROOT, cli
from azeec.base.diagnostics import Sources, Span, fold
from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.render import render
from azeec.data.suggestions import did_you_mean, nearest

sys.path.insert(0, str(ROOT / "bench"))
from _inputs import FAMILIES, unknown_signs  # noqa: E402


def reference(name: str, candidates, n: int = 3) -> list[str]:
    """The hints as difflib gives them, candidate by candidate: what the index must match."""
    pool = sorted(set(candidates))
    key = fold(name)
    by_fold: dict[str, list[str]] = {}
    for c in pool:
        by_fold.setdefault(fold(c), []).append(c)
    same = [c for c in by_fold.get(key, []) if c != name]
    folded = [c for k in difflib.get_close_matches(key, list(by_fold), n=n, cutoff=0.75) for c in by_fold[k]]
    close = difflib.get_close_matches(name, pool, n=n, cutoff=0.6)
    if not same + folded + close:
        lowered = {c.lower(): c for c in pool}
        close = [lowered[c] for c in difflib.get_close_matches(name.lower(), list(lowered), n=n, cutoff=0.5)]
    return list(dict.fromkeys(same + folded + close))[:n]


def _misspelt(rng: random.Random, word: str, letters: str) -> str:
    chars = list(word)
    for _ in range(rng.randint(0, 3)):
        at = rng.randrange(len(chars) + 1)
        roll = rng.random()
        if roll < 0.4 or not chars:
            chars.insert(at, rng.choice(letters))
        elif roll < 0.7:
            del chars[min(at, len(chars) - 1)]
        else:
            chars[min(at, len(chars) - 1)] = rng.choice(letters)
    return "".join(chars)


def test_the_index_gives_difflibs_hints_for_random_names_and_candidates():
    """A small alphabet makes many ties (ranked by name, as difflib ranks them), case and
    accents make the folded and lowered lists differ from the names."""
    rng = random.Random(17)
    letters = "abcdeéAÉU12-_ "
    compared = 0
    for _ in range(150):
        candidates = {"".join(rng.choice(letters) for _ in range(rng.randint(1, 9))) for _ in range(rng.randint(0, 50))}
        names = sorted(candidates)
        for _ in range(20):
            word = (_misspelt(rng, rng.choice(names), letters) if names and rng.random() < 0.6
                    else "".join(rng.choice(letters) for _ in range(rng.randint(0, 10))))
            for n in (1, 3):
                assert nearest(word, candidates, n) == reference(word, candidates, n), (word, names, n)
                compared += 1
    assert compared == 6000


def test_long_names_are_matched_as_difflib_matches_them():
    """200 letters and more: difflib then treats a word's most frequent letters as junk."""
    rng = random.Random(3)
    for _ in range(15):
        candidates = {"".join(rng.choice("abcab ") for _ in range(rng.randint(150, 260))) for _ in range(6)}
        word = "".join(rng.choice("abcab ") for _ in range(rng.randint(190, 260)))
        assert nearest(word, candidates) == reference(word, candidates)


def test_the_library_and_morph_set_hints_are_difflibs(tmp_path):
    """The hints a user sees, for the names the benchmarks misspell, against azeec's own
    lexicon, rules and morph set; a name asked twice gets the same answer."""
    from azeec.data.library import load_library
    from azeec.data.morphset import load_morphset
    lib, morphset = load_library(), load_morphset()
    known = sorted(set(lib.rules) | set(lib.signs))
    morphs = [*(m.id for m in morphset.morphs), *morphset.aliases, *morphset.carried]
    for word in ("hotx1", "hotx1234", "big-threateningx7", "Big-Threatening", "smiel", "nô-worries", "", "x" * 300):
        assert nearest(word, known) == reference(word, known) == nearest(word, known)
    for word in ("AU12x5", "au12", "AU121", "smiel", "fist_clos", "brow"):
        assert morphset.suggestions(word) == reference(word, morphs) == morphset.suggestions(word)
    assert did_you_mean("hotx1", known) == "did you mean hot?"
    assert morphset.suggestions("AU12x5") == ["AU25", "AU15", "AU12"]


def test_a_hint_handed_out_cannot_change_the_next_one():
    first = nearest("smiel", ["smile", "smiles", "simple"])
    first.append("tampered")
    assert nearest("smiel", ["smile", "smiles", "simple"]) == reference("smiel", ["smile", "smiles", "simple"])


@pytest.mark.parametrize("text", [
    "first\nsecond\nthird\n",             # a trailing newline
    "first\nsecond\nthird",               # none
    "first\r\nsecond\r\nthird\r\n",       # CRLF
    "first\rsecond\n\nfourth\x0bfifth",   # every separator splitlines knows, an empty line
    "météo(hot())\n  ünïcode, ✋ x\n",     # columns after letters of several bytes
    "",
])
def test_quoted_lines_are_the_files_lines(text):
    """Sources splits a text once; every line it quotes is the one text.splitlines() gives,
    from the first to the last, and none past it."""
    sources = Sources()
    sources.add("f.azee", text)
    lines = text.splitlines()
    assert [sources.line("f.azee", i) for i in range(0, len(lines) + 2)] == [None, *lines, None]
    for number, line in enumerate(lines, 1):
        column = max(1, len(line))
        rendered = render(diag.unknown_sign(Span("f.azee", number, column), name="x", seconds=1.0, hint=None), sources)
        assert rendered.splitlines()[1] == f"{number:>4} | {line}"
        assert rendered.splitlines()[2].endswith("^") and len(rendered.splitlines()[2]) == 7 + column


def test_a_text_added_again_is_quoted_as_it_is_now():
    sources = Sources()
    sources.add("f.azee", "old first\nold second\n")
    assert sources.line("f.azee", 2) == "old second"
    sources.add("f.azee", "new first\n")
    assert sources.line("f.azee", 1) == "new first" and sources.line("f.azee", 2) is None
    assert sources.line("other.azee", 1) is None


def test_a_file_of_unknown_signs_gets_one_warning_with_its_line_and_hint_each(tmp_path):
    """The benchmark's input (bench/_inputs.py), small: every line quoted under its own
    warning, each with the hint difflib gives."""
    from azeec.data.library import load_library
    lib = load_library()
    known = set(lib.rules) | set(lib.signs)
    src = tmp_path / "unknown.azee"
    src.write_text(unknown_signs(60))
    status, stderr = cli("check", src)
    blocks = stderr.split(f"{src}:")[1:]
    assert status == 0 and len(blocks) == 60
    lines = src.read_text().splitlines()
    for number, block in enumerate(blocks, 1):
        name = f"hotx{number - 1}"
        assert block.startswith(f"{number}:") and f"unknown sign {name}:" in block
        assert f"{number:>4} | {lines[number - 1]}\n" in block
        assert f"= hint: did you mean {' or '.join(reference(name, known))}?\n" in block


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_each_benchmark_family_gives_a_diagnostic_per_line(tmp_path, family):
    src = tmp_path / f"{family}.azee"
    src.write_text(FAMILIES[family](12))
    _, stderr = cli("check", src)
    assert [int(line.split(":")[1]) for line in stderr.splitlines() if line.startswith(str(src))] == list(range(1, 13))
