"""End to end: an .azee file becomes a valid .glb whose animation plays the rule."""
from __future__ import annotations

import pytest

import jsbridge
from azeec.compiler import compile_source
from azeec.morphset import load_morphset
from conftest import ROOT

AZEE94 = load_morphset().ids
VERTICAL = ":big-threatening\n :hot\n"
FUNCTIONAL = "big-threatening(hot())\n"


def face_and_sign(source: str):
    score = compile_source(source, "u.azee", export=False).score
    (face,) = score.face_blocks()
    (sign,) = score.sign_blocks()
    return face, sign


def test_both_notations_give_identical_valid_files(compile_azee):
    a = compile_azee(FUNCTIONAL, name="functional")
    b = compile_azee(VERTICAL, name="vertical")
    assert a.code == b.code == 0
    assert a.data == b.data
    report = jsbridge.assert_valid(a.path)
    assert report["numErrors"] == report["numWarnings"] == 0


def test_every_driven_mesh_names_all_94_morphs(compile_azee):
    out = compile_azee(FUNCTIONAL)
    doc = out.document()
    driven = {c.target.node for a in doc.animations for c in a.channels}
    assert driven
    for node in driven:
        mesh = doc.meshes[doc.nodes[node].mesh]
        names = mesh.extras["targetNames"]
        assert list(names) == list(AZEE94)
        assert all(len(p.targets) == len(names) == 94 for p in mesh.primitives)


def test_weights_before_during_and_after_the_face_block(compile_azee):
    face, sign = face_and_sign(FUNCTIONAL)
    out = compile_azee(FUNCTIONAL)
    track = out.track()
    apex = {m.morph: m.weight for m in face.morphs}
    assert face.start < sign.start and face.end == pytest.approx(sign.end)
    before = track.weights(face.start - 0.2)
    mid = track.weights(0.5 * (sign.start + sign.end))
    after = track.weights(face.end + 0.2)
    assert all(v == 0 for v in before.values())
    assert all(v == 0 for v in after.values())
    for morph, weight in apex.items():
        assert mid[morph] == pytest.approx(weight, abs=1e-6)
    assert all(v == 0 for m, v in mid.items() if m not in apex)


def test_three_js_plays_the_same_weights(compile_azee):
    face, sign = face_and_sign(FUNCTIONAL)
    out = compile_azee(FUNCTIONAL)
    times = [face.start - 0.2, face.start + 0.1, 0.5 * (sign.start + sign.end), face.end - 0.1, face.end + 0.2]
    seen = jsbridge.viewer_samples(out.path, times)
    track = out.track()
    for sample in seen["samples"]:
        for mesh in sample["meshes"]:
            expected = track.weights(sample["time"])
            for name, value in mesh["influences"].items():
                assert value == pytest.approx(expected[name], abs=1e-5), (sample["time"], name)


def test_onset_is_eased_not_linear(compile_azee):
    face, _ = face_and_sign(FUNCTIONAL)
    track = compile_azee(FUNCTIONAL).track()
    weight = {m.morph: m.weight for m in face.morphs}["AU12"]
    onset = 0.25
    quarter = track.weights(face.start + onset / 4)["AU12"] / weight
    half = track.weights(face.start + onset / 2)["AU12"] / weight
    assert half == pytest.approx(0.5, abs=1e-3)
    assert quarter == pytest.approx(0.15625, abs=1e-3)   # smoothstep, where linear would give 0.25


def test_no_worries_loads_verbatim_and_leads_its_argument_by_a_quarter_second():
    published = [
        "no-worries", "azop", " 'sig", " 'nodefault", " sync", "  'SIG", "  ^sig", "  'MOUTH", "  key", "   1",
        "   cstr", "    morph", "     'smile", "     -.4", "    morph", "     'lipBrollout", "     .5", "    morph",
        "     'jawdrop", "     .1", "    morph", "     'mouthstretch", "     .2", "    morph", "     'mouthdown",
        "     .3", "  'start/end", "  'SIG:start:-.25", "  'SIG:end:0",
    ]
    text = (ROOT / "templates" / "no-worries.azee").read_text()
    lines = text.splitlines()
    start = lines.index("no-worries")
    assert lines[start:start + len(published)] == published
    face, sign = face_and_sign("no-worries(hot())")
    assert face.label == "MOUTH" and face.rule == "no-worries"
    assert face.start == pytest.approx(sign.start - 0.25)
    assert face.end == pytest.approx(sign.end)


def test_no_worries_negative_smile_turns_the_corners_down(compile_azee):
    _, sign = face_and_sign("no-worries(hot())")
    mid = compile_azee("no-worries(hot())").weights(0.5 * (sign.start + sign.end))
    # smile -.4 goes to its antagonist AU15, on top of mouthdown .3
    assert mid["AU15"] == pytest.approx(0.7, abs=1e-6)
    assert mid["AU12"] == 0
    assert mid["AU16"] == pytest.approx(0.5) and mid["AU26"] == pytest.approx(0.1)
    assert mid["AU27"] == pytest.approx(0.2)


def test_same_input_gives_the_same_bytes(compile_azee):
    first = compile_azee(FUNCTIONAL, name="one").data
    second = compile_azee(FUNCTIONAL, name="two").data
    assert first == second


def test_cubicspline_by_default_and_linear_on_request(compile_azee):
    cubic = compile_azee(FUNCTIONAL, name="cubic")
    linear = compile_azee(FUNCTIONAL, "--sample", "30", name="linear")
    assert cubic.track().interpolation == "CUBICSPLINE"
    track = linear.track()
    assert track.interpolation == "LINEAR"
    steps = set(round(float(x), 4) for x in (track.times[1:-1] - track.times[:-2]))
    assert all(abs(s * 30 - round(s * 30)) < 1e-2 for s in steps)
    jsbridge.assert_valid(linear.path)


def test_the_example_compiles_to_a_valid_file(tmp_path):
    from azeec.cli import main
    out = tmp_path / "bt.glb"
    assert main(["compile", str(ROOT / "examples" / "big-threatening.azee"), "-o", str(out)]) == 0
    vertical = tmp_path / "btv.glb"
    assert main(["compile", str(ROOT / "examples" / "big-threatening.vertical.azee"), "-o", str(vertical)]) == 0
    assert out.read_bytes() == vertical.read_bytes()
    jsbridge.assert_valid(out)


def test_clamping_warns_naming_the_rules(compile_azee, capsys):
    source = "big-threatening(big-threatening(hot()))"
    out = compile_azee(source)
    assert out.code == 0
    err = capsys.readouterr().err
    assert "warning[W201]" in err and "clamped to 1" in err
    assert err.count("big-threatening (") >= 2
    face_blocks = compile_source(source, "u.azee", export=False).score.face_blocks()
    inner = max(face_blocks, key=lambda b: b.start)
    weights = out.weights(0.5 * (inner.start + inner.end))
    assert all(v <= 1.0 for v in weights.values())
    doubled = [m.morph for m in inner.morphs if 2 * m.weight > 1]
    assert doubled and all(weights[m] == pytest.approx(1.0) for m in doubled)
