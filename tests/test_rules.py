"""The 23 facial rules of the 40 brèves corpus and the structural rules (issue 4).

Every expectation about weights is read from the resolved score (the morph
constraints of its face blocks) and compared with what the .glb file plays,
so the tests follow the templates when a linguist edits them. The only
hand-written expectations are the action units each rule is about (KEY_AUS,
from docs/rules.md) and the dynamics the issue asks for.
"""
from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

import numpy as np
import pytest

import jsbridge
from azeec.cli.app import main
from azeec.compiler import Options, compile_source
from azeec.dev.inspect import read_glb, weight_tracks
from azeec.pipeline.joints import load_joints
from azeec.data.library import load_library
from azeec.data.morphset import load_morphset
from conftest import ROOT

@functools.cache
def library():
    return load_library()


CHANNELS = set(load_joints().channels)   # head, neck and eye turns, not morphs


def _group(name: str) -> tuple[str, ...]:
    """The library's rules of one template file, aliases left out (they apply another rule)."""
    return tuple(sorted(r.name for r in library().rules.values() if r.group == name and r.alias_of is None))


FACIAL = _group("facial")
STRUCTURAL = _group("structural")
ALIASES = tuple(sorted(r.name for r in library().rules.values() if r.alias_of is not None))

# What each rule is about: morphs that must be active at its apex (docs/rules.md, azee.md §3).
KEY_AUS = {
    "decidedly": {"AU4", "AU24", "AU17"}, "trouble-disturbance": {"AU4", "AU9", "AU17"},
    "closer-look": {"AU4", "AU7"}, "much-almost-too-much": {"AU4", "AU9", "AU20"},
    "uneasy-awkward": {"AU19", "AU25"}, "do-you-realise": {"AU7", "AU24"}, "peacefully": {"AU12"},
    "with-surprise": {"AU1", "AU2", "AU5"}, "big-threatening": {"AU10", "AU25", "AU12"},
    "continuously": {"AU34"}, "takes-a-while": {"AU20", "AU24", "AU15"}, "with-worry": {"AU1", "AU4"},
    "it-is-a-shame": {"AU15", "AU17"}, "with-chaos": {"AU34"}, "almost-reaching": {"AU25", "AU12"},
    "nothing-sticks-out": {"AU28"}, "with-uncertainty": {"AU1", "AU15", "AU17"},
    "most-probably": {"AU15", "AU17"}, "with-no-precision": {"AU17", "AU18"},
    "something-sticks-out": {"AU7", "AU24"}, "inter-subjectivity": {"AU24", "AU17"},
    "too-scared-to-look": {"AU43"}, "impressive-grandiose": {"AU5", "AU22_25_up_down"},
}
ACTIVE = 0.02   # a morph is active above this weight
CORRECTIVES = {c.name: c.aus for c in load_morphset().correctives}
SAMPLES = 801


@functools.cache
def compiled(source: str, export: bool = True):
    return compile_source(source, "u.azee", Options(), export=export)


@functools.cache
def played(source: str):
    """(times, {morph: weights}) as the .glb file plays them."""
    result = compiled(source)
    doc, blob = read_glb(result.glb)
    (track,) = weight_tracks(doc, blob)
    times = np.linspace(0.0, result.score.duration, SAMPLES)
    values = np.array([track.at(t) for t in times])
    return times, {name: values[:, i] for i, name in enumerate(track.names)}


def face_blocks(score):
    return [b for b in score.face_blocks() if b.morphs]


def envelope_kind(block) -> bool:
    return library().motions[block.motion.template].kind == "envelope"


def apex(source: str):
    """The rule's apex: the largest total weight where the face holds still (the
    middle of that plateau); its sample index, time and the weights there."""
    times, w = played(source)
    total = sum(w.values())
    still = np.zeros(len(total), bool)
    still[4:-4] = np.abs(total[8:] - total[:-8]) < 1e-4
    candidates = np.flatnonzero(still & (total > ACTIVE))
    first = last = int(candidates[np.argmax(total[candidates])])
    while last + 1 < len(total) and still[last + 1] and abs(total[last + 1] - total[first]) < 1e-4:
        last += 1
    i = (first + last) // 2
    return i, times[i], {m: float(v[i]) for m, v in w.items()}


@functools.cache
def resolved(source: str):
    """The score only (parse and resolve), for the timing checks of many utterances."""
    from azeec.data.morphset import load_morphset
    from azeec.language.parse import parse
    from azeec.pipeline.resolve import resolve

    return resolve(parse(source, "u.azee"), library(), load_morphset(), {"u.azee"})


def utterance_blocks(score):
    """The blocks of each utterance, in order."""
    return [[b for b in score.blocks if start - 1e-9 <= b.start and b.end <= end + 1e-9]
            for start, end in score.utterances]


# -- the rules exist and say what they do --------------------------------------

def test_all_23_facial_rules_and_the_structural_ones_are_defined_with_descriptions():
    lib = library()
    assert len(FACIAL) == 23 and set(KEY_AUS) == set(FACIAL)
    assert {"info-about", "each-of", "nicht-sondern", "about-point", "category", "tens-units"} <= set(STRUCTURAL)
    assert ALIASES == ("sth-sticks-out",) and lib.rules["sth-sticks-out"].alias_of == "something-sticks-out"
    for name in FACIAL + STRUCTURAL:
        rule = lib.rules[name]
        assert len(rule.doc) > 40, name
        assert rule.doc[0].isupper(), f"{name}: the description should open with a sentence"
        if name in FACIAL:
            assert [p.name for p in rule.params] == ["sig"], name
    assert "proposal" in lib.rules["decidedly"].doc and "not from the corpus" in lib.rules["decidedly"].doc
    assert lib.rules["info-about"].signature() == "info-about(topic, info)"
    assert lib.rules["each-of"].signature() == "each-of(item...)"
    assert lib.rules["about-point"].signature() == "about-point(pt, locsig)"


def test_azeec_rules_agrees_with_docs_rules_md(capsys):
    """Every structural rule's parameters, as `azeec rules` prints them, are the ones
    docs/rules.md's table gives; every facial rule has its row there."""
    assert main(["rules"]) == 0
    out = capsys.readouterr().out
    doc = (ROOT / "docs" / "rules.md").read_text("utf-8")
    table = doc[doc.index("| rule | parameters | blocks |"):]
    table = table[:table.index("\n\n")]
    rows = dict(re.findall(r"^\| `([\w-]+)` \| ([^|]+) \|", table, re.M))
    facial = doc[doc.index("## Facial rules"):doc.index("## Structural rules")]
    for name in STRUCTURAL:
        signature = library().rules[name].signature()
        assert any(line.startswith(signature + " ") for line in out.splitlines()), name
        params = signature[len(name) + 1:-1]
        assert rows.get(name, "").strip() == (params or "—"), (name, rows.get(name), params)
    for name in FACIAL:
        assert f"| `{name}` |" in facial, name


def test_azeec_rules_lists_every_rule_with_its_one_liner(capsys):
    assert main(["rules"]) == 0
    out = capsys.readouterr().out
    for name in FACIAL:
        line = next(l for l in out.splitlines() if l.startswith(f"{name}(sig)"))
        assert len(line.split(None, 1)[1]) > 40


# -- each facial rule alone: apex morphs and weights, timing -------------------

@pytest.mark.parametrize("rule", FACIAL)
def test_apex_plays_the_rule_constraints(rule):
    source = f"{rule}({'hot()'})"
    result = compiled(source)
    assert not [d for d in result.diagnostics if d.code == "W201"], "apex sums must stay within [0, 1]"
    i, t, weights = apex(source)
    times, w = played(source)
    covering = [b for b in face_blocks(result.score) if b.start <= t <= b.end]
    assert covering
    expected: dict[str, float] = {}
    drivers: dict[str, list] = {}
    for b in covering:
        for c in b.morphs:
            if c.morph in CHANNELS:      # head and eye turns: tests/test_head.py reads them back
                continue
            expected[c.morph] = expected.get(c.morph, 0.0) + c.weight
            drivers.setdefault(c.morph, []).append(b)
    for name, aus in CORRECTIVES.items():     # a corrective plays the product of its AUs' weights
        value = weights.pop(name, 0.0)
        assert value == pytest.approx(float(np.prod([weights.get(a, 0.0) for a in aus])), abs=2e-3), name
    active = {m for m, v in weights.items() if v > ACTIVE}
    assert active <= set(expected), f"morphs active at the apex but not constrained: {active - set(expected)}"
    assert KEY_AUS[rule] <= active, f"{rule} at its apex lacks {KEY_AUS[rule] - active}"
    exact = 0
    for morph, target in expected.items():
        value = weights[morph]
        assert -1e-6 <= value <= min(1.0, target) + 1e-3, (morph, value, target)
        flat = abs(w[morph][min(i + 4, SAMPLES - 1)] - w[morph][max(i - 4, 0)]) < 1e-4
        if flat and len(drivers[morph]) == 1 and envelope_kind(drivers[morph][0]):
            assert value == pytest.approx(target, abs=2e-3), morph
            exact += 1
    assert exact >= len(expected) / 2, "the apex should hold most of the rule's morphs at their weights"


@pytest.mark.parametrize("rule", FACIAL)
def test_face_leads_the_sign_and_ends_at_or_after_it(rule):
    source = f"{rule}(hot())"
    score = compiled(source).score
    (sign,) = score.sign_blocks()
    faces = face_blocks(score)
    assert min(b.start for b in faces) < sign.start - 0.1
    assert max(b.end for b in faces) >= sign.end - 1e-9
    times, w = played(source)
    total = sum(w.values())
    assert total[np.searchsorted(times, sign.start)] > 0.05, "the face is already moving when the sign starts"
    assert total[0] == total[-1] == 0


@pytest.mark.parametrize("alias", ALIASES)
def test_an_alias_plays_the_rule_it_stands_for(alias):
    a = compiled(f"{alias}(hot())").glb
    b = compiled(f"{library().rules[alias].alias_of}(hot())").glb
    assert a == b


# -- dynamics ------------------------------------------------------------------

def test_with_chaos_closes_the_left_and_right_eyes_in_turn():
    times, w = played("with-chaos(hot())")
    left, right = w["AU43_L"], w["AU43_R"]
    state = np.where((left > 0.6) & (right < 0.2), "L", np.where((right > 0.6) & (left < 0.2), "R", ""))
    turns = [s for k, s in enumerate(state) if s and (k == 0 or s != state[k - 1])]
    collapsed = [s for k, s in enumerate(turns) if k == 0 or s != turns[k - 1]]
    assert collapsed.count("L") >= 2 and collapsed.count("R") >= 2, collapsed
    assert w["AU34"].max() > 0.3, "one cheek stays puffed"


def test_continuously_varies_over_its_hold():
    source = "continuously(hot())"
    times, w = played(source)
    (sign,) = compiled(source).score.sign_blocks()
    during = (times >= sign.start) & (times <= sign.end)
    total = sum(w.values())
    assert total[during].min() > 0.3, "the face holds through the sign"
    moving = [m for m, v in w.items() if np.ptp(v[during]) > 0.2]
    assert moving, "continuously must not be a constant face over its hold"
    puff, blow = w["AU34"], w["AU33"]
    assert times[np.argmax(puff)] < times[np.argmax(blow)], "the cheeks puff, then the air is let out"
    late = during & (times > times[np.argmax(blow)] - 0.05)
    assert puff[late].max() < puff.max() - 0.05, "the puff deflates while the air is blown"


def test_big_threatening_lowers_the_brows_first_then_grins():
    times, w = played("big-threatening(hot())")
    t4 = times[np.argmax(w["AU4"])]
    assert t4 < times[np.argmax(w["AU10"])] and t4 < times[np.argmax(w["AU25"])]
    d4, d10, d25 = (np.gradient(w[m], times) for m in ("AU4", "AU10", "AU25"))
    assert np.any((d4 < -0.1) & (d10 > 0.1) & (d25 > 0.1)), "AU10 and AU25 rise while AU4 eases off"
    assert w["AU4"][-1] == 0 and len(face_blocks(compiled("big-threatening(hot())").score)) >= 2


# -- nested and co-occurring ---------------------------------------------------

def test_every_rule_compiles_as_the_info_of_info_about():
    source = "\n".join(f"info-about(topic: pays(), info: {r}(hot()))" for r in FACIAL)
    score = resolved(source)
    assert len(score.utterances) == len(FACIAL)
    for rule, inside in zip(FACIAL, utterance_blocks(score)):
        topic, info = sorted((b for b in inside if b.kind == "sign"), key=lambda b: b.start)
        assert (topic.rule, info.rule) == ("pays", "hot")
        (blink,) = [b for b in inside if b.label == "BLINK"]
        assert blink.rule == "info-about" and blink.start > info.end
        faces = [b for b in inside if b.kind == "face" and b.morphs and b is not blink]
        assert faces and {b.rule for b in faces} == {rule}
        # the info (the rule's whole score, face lead included) starts after the topic's hold
        assert min(b.start for b in faces) == pytest.approx(topic.end + 0.25)
        assert min(b.start for b in faces) < info.start and max(b.end for b in faces) >= info.end - 1e-9


@pytest.mark.parametrize("form", ["with-worry({}(hot()))", "{}(takes-a-while(hot()))"])
def test_two_facial_rules_nest_for_every_rule(form):
    score = resolved("\n".join(form.format(r) for r in FACIAL))
    outer_rule, inner_rule = ("with-worry", None) if form.startswith("with-worry") else (None, "takes-a-while")
    for rule, inside in zip(FACIAL, utterance_blocks(score)):
        outer, inner = outer_rule or rule, inner_rule or rule
        (sign,) = [b for b in inside if b.kind == "sign"]
        faces = sorted((b for b in inside if b.kind == "face" and b.morphs), key=lambda b: b.start)
        assert {b.rule for b in faces} == {outer, inner}
        assert faces[0].rule == outer, "the outer rule's face leads the inner rule's"
        inner_start = min(b.start for b in faces if b.rule == inner and b is not faces[0])
        assert faces[0].start < inner_start < sign.start
        assert max(b.end for b in faces) >= sign.end


def test_co_occurring_rules_on_the_items_of_each_of():
    source = "each-of(" + ", ".join(f"{r}(hot())" for r in FACIAL[:4]) + ")"
    score = resolved(source)
    signs = sorted(score.sign_blocks(), key=lambda b: b.start)
    assert len(signs) == 4
    for rule, sign in zip(FACIAL[:4], signs):
        faces = [b for b in face_blocks(score) if b.rule == rule]
        assert min(b.start for b in faces) < sign.start and max(b.end for b in faces) >= sign.end


def test_with_worry_over_takes_a_while_plays_both_faces():
    source = "with-worry(takes-a-while(hot()))"
    result = compiled(source)
    score = result.score
    _, t, weights = apex(source)
    for rule in ("with-worry", "takes-a-while"):
        (block,) = [b for b in face_blocks(score) if b.rule == rule]
        assert block.start <= t <= block.end
        assert KEY_AUS[rule] <= {m for m, v in weights.items() if v > ACTIVE}, rule
    assert not [d for d in result.diagnostics if d.code == "W201"]


def test_info_about_with_a_facial_info_keeps_the_face_on_the_info():
    source = "info-about(topic: hier(), info: with-surprise(neige()))"
    score = compiled(source).score
    topic, info = sorted(score.sign_blocks(), key=lambda b: b.start)
    (face,) = [b for b in face_blocks(score) if b.rule == "with-surprise"]
    assert face.start == pytest.approx(topic.end + 0.25) and face.start < info.start
    times, w = played(source)
    assert w["AU5"][times < topic.end].max() == 0
    assert w["AU5"][(times > info.start) & (times < info.end)].max() > 0.5


# -- structural rules: timing --------------------------------------------------

@pytest.mark.parametrize("source, order, gaps", [
    ("info-about(topic: cat(), info: cute())", ["cat", "cute"], [0.25]),
    ("side-info(focus: ville(), info: grand())", ["ville", "grand"], [0.15]),
    ("instance-of(pays(), irak())", ["pays", "irak"], [0.15]),
    ("in-context(context: hier(), sig: pluie())", ["hier", "pluie"], [0.25]),
    ("sequence-result(seq: pluie(), result: accident())", ["pluie", "accident"], [0.3]),
    ("tens-units(five(), two())", ["five", "two"], [0.05]),
    ("element-count(pays(), trois())", ["pays", "trois"], [0.1]),
    ("each-of(pluie(), neige())", ["pluie", "neige"], [0.15]),
    ("each-of(pluie(), neige(), soleil())", ["pluie", "neige", "soleil"], [0.15, 0.15]),
    ("each-of(pluie(), neige(), soleil(), feu())", ["pluie", "neige", "soleil", "feu"], [0.15] * 3),
    ("each-of(pluie(), neige(), soleil(), feu(), arbre(), voiture())",
     ["pluie", "neige", "soleil", "feu", "arbre", "voiture"], [0.15] * 5),
    ("each-of(pluie(), nothing(), neige())", ["pluie", "neige"], [0.15]),
    ("each-of(item: pluie(), item: neige())", ["pluie", "neige"], [0.15]),
    ("nicht-sondern(arbre(), armoire())", ["arbre", "armoire"], [0.25]),
    ("about-point(pt: Rssp, locsig: irak())", ["irak"], []),
    ("category(pays(), irak(), france())", ["pays", "irak", "france"], [0.15, 0.15]),
    ("new-content(pluie())", ["pluie"], []),
    ("all-of(france(), europe(), monde())", ["france", "europe", "monde"], [0.08, 0.08]),
    ("mult-in-a-row(arbre())", ["arbre"] * 3, [0.05, 0.05]),
    ("mult-around(personne())", ["personne"] * 3, [0.1, 0.1]),
    ("about-ref(irak(), ^Rssp)", ["irak"], []),
    ("info-about(topic: about-ref(irak()), info: backward-reference(guerre()))", ["irak", "guerre"], [0.25]),
])
def test_structural_rules_order_their_items_with_holds_and_transitions(source, order, gaps):
    result = compiled(source, export=False)
    assert not [d for d in result.diagnostics if d.code == "W101"], "all signs are in the lexicon"
    signs = sorted(result.score.sign_blocks(), key=lambda b: b.start)
    assert [s.rule for s in signs] == order
    lexicon = library().signs
    for s in signs:
        assert s.duration == pytest.approx(lexicon[s.rule].duration)
    assert [round(b.start - a.end, 6) for a, b in zip(signs, signs[1:])] == pytest.approx(gaps)
    faces = face_blocks(result.score)
    blinks = [b for b in faces if b.label.split(".")[0] == "BLINK" and b.rule == "info-about"]
    assert all(b in blinks or all("." in m.morph for m in b.morphs) for b in faces), \
        "structural rules add no face morphs of their own, but for info-about's blink (head and eyes only)"
    assert len(blinks) == source.count("info-about")


# -- lexicon -------------------------------------------------------------------

def test_a_user_lexicon_adds_signs_and_overrides_built_in_ones(tmp_path, compile_azee):
    lexicon = tmp_path / "mine.toml"
    lexicon.write_text('[signs]\nmarseille = { duration = 0.73, meaning = "Marseille" }\nhot = 1.1\n', "utf-8")
    builtin = compiled("hot()", export=False).score.sign_blocks()[0]
    assert builtin.duration == pytest.approx(library().signs["hot"].duration)
    result = compile_source("with-surprise(marseille())\nhot()", "u.azee", Options(lexicons=(lexicon,)),
                            export=False)
    assert not [d for d in result.diagnostics if d.code == "W101"]
    first, second = sorted(result.score.sign_blocks(), key=lambda b: b.start)
    assert first.rule == "marseille" and first.duration == pytest.approx(0.73)
    assert second.rule == "hot" and second.duration == pytest.approx(1.1)
    (face,) = face_blocks(result.score)
    assert face.end == pytest.approx(first.end + 0.1)
    # and through the command line
    out = compile_azee("marseille()\n", "--lexicon", str(lexicon))
    assert out.code == 0
    assert main(["check", str(tmp_path / "utterance.azee"), "--lexicon", str(lexicon)]) == 0


def test_the_lexicon_holds_the_corpus_glosses_with_plausible_durations():
    signs = library().signs
    for gloss in ("bonjour", "arbre", "armoire", "hier", "mercredi", "pays", "irak", "personne", "hot"):
        assert gloss in signs
    assert len(signs) >= 40
    assert all(0.4 <= s.duration <= 1.2 for s in signs.values())


# -- examples ------------------------------------------------------------------

EXAMPLES = sorted((ROOT / "examples").glob("*.azee"))


def _rules_used(path: Path) -> set[str]:
    names = set(re.findall(r"[a-z][\w-]*", re.sub(r"#[^\n]*", "", path.read_text("utf-8"))))
    return names & set(FACIAL + STRUCTURAL + ALIASES)


def test_examples_cover_every_facial_rule_and_several_multi_rule_utterances():
    stems = {p.name.split(".")[0] for p in EXAMPLES}
    assert set(FACIAL) <= stems
    multi = [p for p in EXAMPLES if len(_rules_used(p)) >= 2]
    assert len(multi) >= 4


def test_every_example_compiles_and_validates(tmp_path):
    """All compile; the Khronos validator (about 0.4 s a file) checks the multi-rule
    utterances and the dynamic rules, which exercise every kind of curve."""
    outputs = []
    for path in EXAMPLES:
        out = tmp_path / (path.stem + ".glb")
        assert main(["compile", str(path), "-o", str(out), "-q"]) == 0, path.name
        outputs.append(out)
    dynamic = {"big-threatening", "continuously", "with-chaos"}
    checked = [o for o, p in zip(outputs, EXAMPLES) if len(_rules_used(p)) >= 2 or p.stem in dynamic]
    assert len(checked) >= 7
    reports = jsbridge.validate(checked)
    bad = {Path(r.get("file", "?")).name: (r["numErrors"], r["numWarnings"]) for r in reports
           if r["numErrors"] or r["numWarnings"]}
    assert not bad


def _fields(node) -> object:
    """A checked node as nested tuples of its class and fields: nodes compare by identity
    (tests/test_startup.py), and these are two checkers' nodes of the same application."""
    if isinstance(node, (list, tuple)):
        return tuple(_fields(x) for x in node)
    if isinstance(node, dict):
        return {k: _fields(v) for k, v in node.items()}
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return (type(node).__name__,) + tuple(_fields(getattr(node, f.name)) for f in dataclasses.fields(node))
    return node


def test_positional_applications_are_bound_as_the_general_path_binds_them():
    """The checker's quick path for applications with only positional arguments
    (checker._call_positional) gives the general path's node and diagnostics, for every
    rule of the library, with every count of arguments it takes and none."""
    from azeec.data.checker import Checker
    from azeec.language.parse import parse
    lib, morphset = library(), load_morphset()
    compared = missing = 0
    for name, rule in sorted(lib.rules.items()):
        if any(p.variadic for p in rule.params):
            continue
        for count in range(len(rule.params) + 1):
            expr = parse(f"{name}({', '.join(['hot()'] * count)})\n", "u.azee").utterances[0]
            quick, general = Checker(lib, morphset), Checker(lib, morphset)
            assert _fields(quick._call(rule, expr, None)) == _fields(general._call_general(rule, expr, None))
            assert [str(d) for d in quick.diagnostics] == [str(d) for d in general.diagnostics]
            compared += 1
            missing += bool(general.diagnostics)
    assert compared > 60 and missing > 20
