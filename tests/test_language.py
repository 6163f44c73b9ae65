"""The language of issue 12: named arguments in both notations, atoms, bones and sides,
signs with a placement, point parameters, published morph ids, the folded lexicon and
the diagnostics around them. Everything is read from what azeec compiles."""
from __future__ import annotations

import json

import pytest

from azeec.compiler import Options, compile_source
from azeec.base.diagnostics import CompileError
from azeec.data.suggestions import nearest
from azeec.data.library import load_library
from azeec.language.parse import detect_notation, parse
from azeec.language.syntax import shape
from conftest import cli


def score(source: str, **options):
    return compile_source(source, "u.azee", Options(**options), export=False)


def glb(source: str) -> bytes:
    return compile_source(source, "u.azee").glb


def codes(source: str) -> list[str]:
    try:
        return [d.code for d in score(source).diagnostics]
    except CompileError as exc:
        return [d.code for d in exc.diagnostics]


# -- named arguments: one tree for every layout ---------------------------------------

RULES = """soft
azop
 'sig
 'nodefault
 'lead
 -.25
 sync
  'SIG
  ^sig
  'FACE
  key
   1
   'motion
   'sine
   cstr
    morph
     'AU12
     .4
  'start/end
  'SIG:start:-.25
  'SIG:end:0
"""


@pytest.mark.parametrize("vertical", [
    ":info-about\n 'topic\n :cat\n 'info\n :with-surprise\n  'sig\n  :cute\n",           # published layout
    ":info-about\n 'topic\n  :cat\n 'info\n  :with-surprise\n   'sig\n    :cute\n",      # value under 'name
    ":info-about\n 'topic\n :cat\n 'info\n  :with-surprise\n   :cute\n",                 # mixed, positional inside
    ":info-about\n :cat\n 'info\n :with-surprise\n  :cute\n",                            # positional then named
])
def test_every_vertical_layout_compiles_like_the_functional_form(vertical):
    functional = "info-about(topic: cat(), info: with-surprise(sig: cute()))\n"
    assert detect_notation(vertical) == "vertical"
    assert glb(vertical) == glb(functional)


def test_named_arguments_in_the_published_layout_inside_azop_sync_and_key(tmp_path):
    """A --rules file in the published layout at every depth: its parameters (one with a
    default), its sync blocks and key options; applied with named arguments."""
    rules = tmp_path / "soft.azee"
    rules.write_text(RULES)
    under = tmp_path / "under.azee"
    under.write_text(RULES.replace(" 'lead\n -.25\n", " 'lead\n  -.25\n").replace(
        "   'motion\n   'sine\n", "   'motion\n    'sine\n"))
    results = [compile_source(source, "u.azee", Options(rules=(path,)))
               for path in (rules, under) for source in (":soft\n 'sig\n :hot\n", "soft(sig: hot())\n", "soft(hot())\n")]
    assert len({r.glb for r in results}) == 1
    (face,) = results[0].score.face_blocks()
    assert face.motion.template == "sine" and [m.morph for m in face.morphs] == ["AU12"]
    assert load_library((), (rules,)).rules["soft"].signature() == "soft(sig, lead?)"


def test_a_rule_redefined_by_rules_changes_the_built_in_rules_that_apply_it(tmp_path):
    """sth-sticks-out applies something-sticks-out: redefined, it is checked again, from its
    template's syntax tree (which the cached library leaves out), and applies the new one."""
    rules = tmp_path / "smile.azee"
    rules.write_text("something-sticks-out\nazop\n 'sig\n 'nodefault\n sync\n  'SIG\n  ^sig\n  'FACE\n"
                     "  key\n   1\n   cstr\n    morph\n     'AU12\n     .6\n")
    assert load_library().rules["sth-sticks-out"].definition is None
    for source in ("sth-sticks-out(hot())\n", "something-sticks-out(hot())\n"):
        (face,) = compile_source(source, "u.azee", Options(rules=(rules,))).score.face_blocks()
        assert [m.morph for m in face.morphs] == ["AU12"], source
    (face,) = compile_source("sth-sticks-out(hot())\n", "u.azee").score.face_blocks()
    assert "AU12" not in [m.morph for m in face.morphs]


def test_an_argument_error_names_what_the_user_wrote(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(":info-about\n 'topic\n :cat\n 'info\n :cute\n :hot\n")
    code, stderr = cli("check", src)
    assert code == 1 and stderr.count("error[") == 1
    assert f"{src}:6:2: error[E104]: info-about takes 2 arguments, given 3: topic: cat(), info: cute(), hot()" \
        in stderr
    src.write_text("big-threatening(sug: hot())\n")
    code, stderr = cli("check", src)
    assert code == 1 and stderr.count("error[") == 1 and "error[E103]" in stderr and "did you mean sig?" in stderr


# -- atoms, bones and sides, signs with a placement, point parameters --------------------

def test_a_numeral_atom_is_the_sign_of_its_number_where_a_score_is_expected():
    lexicon = load_library().signs
    result = score(":tens-units\n 'tens\n .nb-5\n 'units\n .nb-2\n")
    tens, units = sorted(result.score.sign_blocks(), key=lambda b: b.start)
    assert (tens.label, tens.rule, units.rule) == ("nb-5.TENS", "five", "two")
    assert tens.duration == pytest.approx(lexicon["five"].duration)
    assert not result.diagnostics
    with pytest.raises(CompileError) as info:
        score("tens-units(.nb-5, .nb-99)\n")
    (diag,) = info.value.diagnostics
    assert diag.code == "E105" and ".nb-99" in diag.message and ".nb-5" in diag.hint


def test_bones_take_sides_and_phalanges_in_every_form():
    forms = ["x(!index(L, 2))", ":x\n !index L 2\n", ":x\n !index\n  L\n  2\n", ":x\n !index(L,2)\n"]
    assert len({shape(parse(f, "u.azee").utterances) for f in forms}) == 1
    assert detect_notation("sync\n 'A\n key\n  1\n  cstr\n   place\n    @I_TIP(s)\n") == "vertical"
    result = score(":key\n 1\n cstr\n  orient\n   'dir\n   !palm\n   'along\n   ^Rssp\n  morph\n   'AU12\n   .5\n")
    (block,) = result.score.face_blocks()
    (orient,) = block.manual
    assert orient.operator == "orient" and orient.args == (("dir", {"bone": "palm"}), ("along", {"point": "Rssp"}))
    assert [d.code for d in result.diagnostics] == ["W102"]
    assert (result.diagnostics[0].span.line, result.diagnostics[0].span.column) == (4, 3), "W102 is at the constraint"


def test_sides_are_not_signs_and_carried_arguments_reach_the_score_json(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("key(1, cstr(orient(dir: !index(L, 2), along: oppvect(dir(!palm(w)))), morph('AU12, .5)))\n")
    code, stderr = cli("compile", src, "-o", tmp_path / "u.glb", "--emit-score", tmp_path / "s.json")
    assert code == 0 and "W101" not in stderr
    (block,) = json.loads((tmp_path / "s.json").read_text())["blocks"]
    (manual,) = block["manual"]
    assert manual["op"] == "orient" and manual["at"].endswith("u.azee:1:13")
    assert manual["args"] == [
        {"name": "dir", "value": {"bone": "index", "side": "L", "args": [2.0]}},
        {"name": "along", "value": {"op": "oppvect", "args": [{"op": "dir", "args": [{"bone": "palm", "side": "w"}]}]}}]


@pytest.mark.parametrize("source, placement", [
    (":personne(loc)", "loc"), ("personne(^Rssp)", "Rssp"), (":personne\n Lssp\n", "Lssp"), ("personne()", None)])
def test_a_sign_takes_a_placement_kept_in_the_score(source, placement, tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(source + "\n")
    code, stderr = cli("compile", src, "-o", tmp_path / "u.glb", "--emit-score", tmp_path / "s.json")
    assert code == 0 and "W101" not in stderr, stderr
    (block,) = json.loads((tmp_path / "s.json").read_text())["blocks"]
    assert block["rule"] == "personne" and block.get("placement") == placement


def test_a_point_parameter_takes_a_bare_point_and_carries_it():
    result = score("about-ref(irak(), Lssp)\nabout-point(pt: loc, locsig: pays())\n")
    assert not result.diagnostics
    looks = [b for b in result.score.blocks if b.label == "LOOK"]
    assert [b.kind for b in looks] == ["face", "manual"]       # Lssp is a point of joints.toml: animated
    assert {m.morph for m in looks[0].morphs} == {"head.yaw", "head.pitch", "eyes.yaw", "eyes.pitch"}
    assert looks[1].manual[0].args == ((None, {"point": "loc"}),)   # a named placement: carried
    assert codes("personne(hot())\n") == ["E112"] and codes("about-ref(irak(), hot())\n") == ["E105"]


# -- morph ids --------------------------------------------------------------------------

def test_published_morph_ids_resolve_and_hand_and_head_morphs_are_carried():
    result = score("key(1, cstr(morph('lip_puck, .8), morph('lip_funnel, .6), morph('morph-AU4_a, .2), "
                   "morph('fist_close, 1), morph('AU53, .5)))\n")
    (block,) = result.score.face_blocks()
    assert [(m.morph, m.written, m.weight) for m in block.morphs] == [
        ("AU18", "lip_puck", 0.8), ("AU22_25_up_down", "lip_funnel", 0.6), ("AU4_a", "morph-AU4_a", 0.2),
        ("head.pitch", "AU53", 12.5)]    # the head codes are animated: a channel in degrees
    assert [(c.args[0][1], c.args[2][1]) for c in block.manual] == [("fist_close", "hand")]
    assert [d.code for d in result.diagnostics] == ["W103"]
    assert codes("key(1, cstr(morph('palm_l_closed, .5)))\n") == ["W103"]
    (only,) = score("key(1, cstr(morph('palm_l_closed, .5)))\n").score.blocks
    assert only.kind == "manual" and not only.morphs


# -- the lexicon ------------------------------------------------------------------------

PUBLISHED_GLOSSES = ("âge", "Irak", "décembre", "dog", "person", "age", "car", "red", "furry", "cat", "cute",
                     "personne", "armoire", "bien", "arbre", "hier", "mercredi", "bonjour", "pays", "bag", "small",
                     "hot", "five", "two", "météo")


def test_every_published_gloss_is_known_with_a_duration_and_lookups_fold():
    lib = load_library()
    for gloss in PUBLISHED_GLOSSES:
        assert lib.sign(gloss) is not None, gloss
        assert 0.4 <= lib.sign(gloss).duration <= 1.2
    assert lib.sign("Irak") is lib.sign("irak") and lib.sign("MÉTÉO") is lib.sign("meteo")
    assert not lib.diagnostics, "the built-in lexicon has no two glosses that fold together"
    assert glb("Irak()\n") == glb("irak()\n")
    assert not score(":âge\n:Décembre\n").diagnostics


def test_suggestions_rank_folded_spellings_first():
    assert nearest("âge", ["neige", "age", "page"])[0] == "age"
    assert nearest("Meteo", ["meteo", "metro", "matin"])[0] == "meteo"
    result = score("decembr()\n")
    (diag,) = result.diagnostics
    assert diag.code == "W101" and diag.hint.startswith("did you mean decembre")


def test_a_user_lexicon_gloss_replaces_the_built_in_one_it_folds_to(tmp_path):
    lexicon = tmp_path / "l.toml"
    lexicon.write_text('[signs]\n"Hot" = 1.1\n', "utf-8")
    result = score("hot()\n", lexicons=(lexicon,))
    (sign,) = result.score.sign_blocks()
    assert sign.duration == pytest.approx(1.1) and not result.diagnostics


# -- diagnostics --------------------------------------------------------------------------

def test_template_variables_are_not_utterances(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(":?info-about\n 'topic\n :bag\n 'info\n ?info\n")
    code, stderr = cli("check", src)
    assert code == 1 and stderr.count("error[E011]") == 2
    assert f"{src}:1:1: error[E011]: :?info-about is a template variable" in stderr
    assert f"{src}:5:2: error[E011]: ?info is a template variable" in stderr


def test_typographic_quotes_get_a_hint(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("key(1, cstr(morph(\u2019AU12, .5)))\n")
    code, stderr = cli("check", src)
    assert code == 1 and f"{src}:1:19: error[E001]" in stderr and "typographic quote" in stderr


def test_an_error_inside_a_template_also_names_the_users_call(tmp_path):
    rules = tmp_path / "r.azee"
    rules.write_text("wobble\nazop\n 'w\n 'nodefault\n key\n  1\n  cstr\n   morph\n    'AU12\n    ^w\n")
    src = tmp_path / "u.azee"
    src.write_text("hot()\nwobble(w: 5)\n")
    code, stderr = cli("check", src, "--rules", rules)
    assert code == 1
    assert f"{rules}:10:5: error[E111]" in stderr
    assert f"= note: in wobble, applied at {src}:2:1" in stderr and "   2 | wobble(w: 5)" in stderr


def test_dollar_names_in_functional_named_arguments(tmp_path):
    rules = tmp_path / "r.azee"
    rules.write_text("p\nazop\n 'param$0\n 'nodefault\n sync\n  'A\n  ^param$0\n")
    result = compile_source("p(param$0: hot())\n", "u.azee", Options(rules=(rules,)), export=False)
    assert [b.label for b in result.score.blocks] == ["hot.A"]
