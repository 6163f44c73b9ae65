"""AZee as published (issue 12): every utterance and definition of tests/published/ compiles
in its published notation and, through `azeec fmt`, in the other one, to the same file
and the same score; info-about's blocks and blink; rules checked when they load."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from azeec.cli.app import main
from azeec.language.fmt import format_text
from azeec.dev.inspect import read_glb, weight_tracks
from azeec.language.parse import detect_notation, parse
from azeec.language.syntax import shape
from conftest import ROOT, cli

PUBLISHED = ROOT / "tests" / "published"
CASES = sorted(p for p in PUBLISHED.glob("*.azee") if not p.name.endswith(".rules.azee"))
OTHER = {"vertical": "functional", "functional": "vertical"}
POSITION = re.compile(r"[^\s\"'(]+\.azee:\d+:\d+")


def rules_of(path: Path) -> Path | None:
    rules = path.with_name(path.stem + ".rules.azee")
    return rules if rules.exists() else None


def compile_case(source: Path, rules: Path | None, out: Path) -> tuple[bytes, dict, str]:
    """(the .glb, the score JSON, stderr) of `azeec compile` on one case."""
    extra = ["--rules", str(rules)] if rules else []
    code, stderr = cli("compile", source, "-o", out, "--emit-score", out.with_suffix(".json"), *extra)
    assert code == 0, stderr
    return out.read_bytes(), json.loads(out.with_suffix(".json").read_text("utf-8")), stderr


def without_positions(doc: dict) -> str:
    """The score JSON with every file:line:col replaced: two notations differ in lines only."""
    doc = dict(doc, source=None)
    return POSITION.sub("<at>", json.dumps(doc, sort_keys=True))


def test_the_corpus_has_every_kind_of_published_case():
    notations = {detect_notation(p.read_text("utf-8")) for p in CASES}
    assert notations == {"vertical", "functional"}
    assert len(CASES) >= 18 and len(list(PUBLISHED.glob("*.rules.azee"))) >= 2
    for path in PUBLISHED.glob("*.azee"):
        first = path.read_text("utf-8").splitlines()[0]
        assert first.startswith("# ") and len(first) > 30, f"{path.name} must say where it comes from"


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_a_published_case_compiles_in_both_notations_to_the_same_output(path, tmp_path):
    text = path.read_text("utf-8")
    published = detect_notation(text)
    rules = rules_of(path)
    glb, score, stderr = compile_case(path, rules, tmp_path / "published.glb")
    assert "error" not in stderr
    assert score["blocks"], "the case plays something"

    other = OTHER[published]
    (tmp_path / "other").mkdir()
    moved = tmp_path / "other" / path.name
    moved.write_text(format_text(text, str(path), other), "utf-8")
    assert detect_notation(moved.read_text("utf-8")) == other
    assert shape(parse(moved.read_text("utf-8"), "x").utterances) == shape(parse(text, "x").utterances)
    moved_rules = None
    if rules is not None:
        moved_rules = tmp_path / "other" / rules.name
        moved_rules.write_text(format_text(rules.read_text("utf-8"), str(rules), other), "utf-8")
    glb2, score2, stderr2 = compile_case(moved, moved_rules, tmp_path / "other.glb")
    assert glb2 == glb, "both notations must give a byte-identical file"
    assert without_positions(score2) == without_positions(score)
    assert [line.split(": ", 1)[1] for line in stderr2.splitlines() if "warning[" in line] == \
        [line.split(": ", 1)[1] for line in stderr.splitlines() if "warning[" in line]


def test_the_person_aged_52_reads_as_the_thesis_draws_it(tmp_path):
    _, score, stderr = compile_case(PUBLISHED / "person-aged-52.azee", None, tmp_path / "p.glb")
    signs = [(b["label"], b["rule"]) for b in score["blocks"] if b["kind"] == "sign"]
    assert signs == [("personne.TOPIC", "personne"), ("âge.TOPIC.INFO", "âge"),
                     ("nb-5.TENS.INFO.INFO", "five"), ("nb-2.UNITS.INFO.INFO", "two")]
    assert "W101" not in stderr, "âge is the lexicon's age, .nb-5 its five"


# -- info-about: TOPIC, HOLD1, INFO, HOLD2 and a blink ---------------------------------

def test_info_about_has_its_published_blocks_and_the_eyes_blink_in_the_file(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("info-about(cat(), cute())\n")
    out = tmp_path / "u.glb"
    assert main(["compile", str(src), "-o", str(out), "--emit-score", str(tmp_path / "s.json")]) == 0
    blocks = json.loads((tmp_path / "s.json").read_text())["blocks"]
    assert [(b["label"], b["kind"]) for b in blocks] == [
        ("cat.TOPIC", "sign"), ("HOLD1", "hold"), ("cute.INFO", "sign"), ("HOLD2", "hold"), ("BLINK", "face")]
    by = {b["label"]: b for b in blocks}
    assert by["HOLD1"]["start"] == pytest.approx(by["cat.TOPIC"]["end"])
    assert by["cute.INFO"]["start"] == pytest.approx(by["HOLD1"]["end"] + 0.15)
    blink, hold2 = by["BLINK"], by["HOLD2"]
    assert hold2["start"] <= blink["start"] < blink["end"] <= hold2["end"], "the blink is inside HOLD2"
    assert blink["motion"] == "blink" and [m["morph"] for m in blink["morphs"]] == ["AU43"]

    doc, data = read_glb(out.read_bytes())
    (track,) = weight_tracks(doc, data)
    au43 = track.names.index("AU43")
    times = np.linspace(0, blink["end"] + 0.3, 2000)
    lids = np.array([track.at(t)[au43] for t in times])
    assert lids[times < blink["start"]].max() == 0 and lids[times > blink["end"]].max() == 0
    assert lids.max() == pytest.approx(1.0, abs=1e-4), "the lids close"
    closed = np.flatnonzero(lids > 0.999)
    assert np.all(np.diff(lids[:closed[0] + 1]) >= -1e-6), "they close without a bounce"
    assert np.all(np.diff(lids[closed[-1]:]) <= 1e-6), "then reopen"
    onset = 0.1   # templates/motion.toml [motion.blink]
    quarter = track.at(blink["start"] + onset / 4)[au43]
    assert quarter == pytest.approx(0.15625, abs=2e-3), "eased (smoothstep), not linear (0.25)"
    others = [i for i, name in enumerate(track.names) if name != "AU43"]
    assert max(abs(track.at(t)[i]) for t in times[::50] for i in others) == 0, "the blink moves the lids only"


# -- rules are checked when the library loads -----------------------------------------

UNUSED = """used
azop
 'sig
 'nodefault
 sync
  'SIG
  ^sig

# never applied
unused
azop
 'sig
 'nodefault
 sync
  'SIG
  ^sig
  'FACE
  key
   1
   cstr
    morph
     'AU121
     .5
"""


def test_check_reports_an_unknown_morph_in_an_unused_rule_of_a_rules_file(tmp_path):
    rules = tmp_path / "r.azee"
    rules.write_text(UNUSED)
    src = tmp_path / "u.azee"
    src.write_text("used(hot())\n")
    code, stderr = cli("check", src, "--rules", rules)
    assert code == 1 and f"{rules}:22:6: error[E106]: unknown morph 'AU121" in stderr, stderr
    assert "22 |      'AU121" in stderr, "the rules file's line is quoted"
    code, stderr = cli("rules", "--check", "--rules", rules)
    assert code == 1 and "error[E106]" in stderr
    rules.write_text(UNUSED.replace("'AU121", "'AU12"))
    assert cli("check", src, "--rules", rules)[0] == 0
    code, stderr = cli("rules", "--check", "--rules", rules)
    assert code == 0 and "rules checked" in stderr


def test_resolve_evaluates_checked_nodes_without_reading_operators_again(monkeypatch):
    """The library's operators are read once, when it loads: compiling an application
    checks the utterance only, not the rule bodies."""
    from azeec.data import natives
    from azeec.compiler import compile_source
    from azeec.data.library import load_library
    from azeec.data.nodes import KeyNode, SyncNode

    body = load_library().rules["no-worries"].body
    assert isinstance(body, SyncNode) and [b.label for b in body.blocks] == ["SIG", "MOUTH"]
    key = body.blocks[1].value
    assert isinstance(key, KeyNode) and key.fixed is not None
    assert [m.morph for m in key.fixed[2].morphs] == ["AU12", "AU16", "AU26", "AU27", "AU15"]
    read = []
    for name in ("_key", "_sync", "_morph", "_cstr"):
        original = getattr(natives.NativeChecks, name)
        monkeypatch.setattr(natives.NativeChecks, name,
                            lambda self, *a, _o=original, _n=name: read.append(_n) or _o(self, *a))
        monkeypatch.setitem(natives.NATIVES, name[1:], getattr(natives.NativeChecks, name))
    result = compile_source("no-worries(big-threatening(hot()))\n", "u.azee", export=False)
    assert len(result.score.face_blocks()) >= 3
    assert read == [], f"operators read again at compile time: {read}"
    compile_source("key(1, cstr(morph('AU12, .5)))\n", "u.azee", export=False)
    assert read == ["_key", "_cstr", "_morph"], "an utterance's own operators are read once"
