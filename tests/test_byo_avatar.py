"""Bring your own avatar (issue 8): profiles, multi-mesh binding, coverage, glTF input.

Fixture avatars are written by other tools than azeec: Blender's glTF exporter
(tests/avatars/blender-facs-arkit.glb, made by tests/avatars/make_blender_avatar.py) and
pygltflib (tests/avatars/builders.py).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import jsbridge
from azeec.gltf.avatar import load_avatar
from azeec.cli.app import main
from azeec.base.diagnostics import CompileError
from azeec.compiler import compile_source
from azeec.dev.inspect import read_glb, weight_tracks
from azeec.pipeline.keys import LINEAR_TOLERANCE
from azeec.data.plan import plan
from azeec.data.profiles import facs_key, load_profile
from conftest import ROOT, run_cli

sys.path.insert(0, str(ROOT / "tests" / "avatars"))
import builders  # noqa: E402

BLENDER = ROOT / "tests" / "avatars" / "blender-facs-arkit.glb"
# one face block from 0.5 s to 1.5 s; apex from 0.75 s to 1.25 s
SOURCE = ("key(1, cstr(morph('AU12, .6), morph('AU4, .5), morph('AU26, .5), morph('tongue_out, .4), "
          "morph('AU43_L, .8), morph('AU1_L, .4)))\n")
APEX, BEFORE, ONSET = 1.0, 0.3, 0.625


@pytest.fixture
def arkit(tmp_path):
    return builders.arkit_multimesh(tmp_path / "rpm-like.glb")


def compile_with(tmp_path, avatar, *options, source=SOURCE, name="out"):
    src = tmp_path / f"{name}.azee"
    src.write_text(source)
    out = tmp_path / f"{name}.glb"
    code = main(["compile", str(src), "--avatar", str(avatar), "-o", str(out), "-q", *options])
    assert code == 0
    return out


def gltf_json(path: Path) -> dict:
    return load_avatar(path).gltf


def tracks_by_name(path: Path) -> dict:
    doc, blob = read_glb(path.read_bytes())
    last = len(doc.animations) - 1
    return {doc.nodes[t.node].name: t for t in weight_tracks(doc, blob, last)}


def problems(report: dict) -> set:
    return {(m["code"], m["pointer"]) for m in report["messages"] if m["severity"] in ("error", "warning")}


def assert_valid_as_avatar(out: Path, avatar: Path):
    """No errors, and no warning the avatar did not already have."""
    before, after = jsbridge.validate([avatar, out])
    assert after["numErrors"] == 0, after["messages"]
    assert problems(after) <= problems(before), problems(after) - problems(before)


def assert_keeps(avatar: Path, out: Path):
    """Everything the avatar had is still there, unchanged (buffers aside)."""
    a, b = gltf_json(avatar), gltf_json(out)
    for key in ("nodes", "meshes", "materials", "skins", "textures", "images", "samplers", "scenes",
                "extensionsUsed", "extensions"):
        assert a.get(key) == b.get(key), key
    assert b["animations"][:len(a.get("animations", []))] == a.get("animations", [])
    assert len(b["animations"]) == len(a.get("animations", [])) + 1
    assert b["accessors"][:len(a["accessors"])] == a["accessors"]
    assert {k: v for k, v in a["asset"].items() if k != "generator"} == \
        {k: v for k, v in b["asset"].items() if k != "generator"}
    doc_a, blob_a = read_glb(avatar.read_bytes()) if avatar.suffix == ".glb" else (None, None)
    if doc_a is not None:   # images still decode to the same bytes
        doc_b, blob_b = read_glb(out.read_bytes())
        for ia, ib in zip(doc_a.images, doc_b.images):
            va, vb = doc_a.bufferViews[ia.bufferView], doc_b.bufferViews[ib.bufferView]
            assert blob_a[va.byteOffset:va.byteOffset + va.byteLength] == \
                blob_b[vb.byteOffset:vb.byteOffset + vb.byteLength]


# -- names and profiles ----------------------------------------------------------------------

@pytest.mark.parametrize("name, key", [
    ("AU4", (4, "both", "")), ("AU04", (4, "both", "")), ("morph-AU4", (4, "both", "")),
    ("AU4_BrowLowerer", (4, "both", "")), ("au04-brow-lowerer", (4, "both", "")),
    ("Head.AU12_L", (12, "L", "")), ("AU12.L", (12, "L", "")), ("AU12Left", (12, "L", "")),
    ("AU12_Right", (12, "R", "")), ("au12-r", (12, "R", "")), ("L_AU12", (12, "L", "")),
    ("AU12_LipCornerPuller_L", (12, "L", "")), ("AU1_InnerBrowRaiser", (1, "both", "")),
    ("AU4_a", (4, "both", "a")), ("AU26_tongue_out", (26, "both", "tongueout")),
    ("AU22_25_up_down", (22, "both", "25updown")), ("beau12", None), ("mouthSmileLeft", None),
])
def test_facs_spellings(name, key):
    assert facs_key(name, load_profile("facs").facs) == key


def test_builtin_bust_is_azee_profile_all_exact():
    p = plan(load_avatar())
    assert [n.profile.name for n in p.nodes] == ["azee"]
    assert p.counts() == {"exact": 94, "approx": 0, "missing": 0}


def test_arkit_profile_data_is_consistent():
    arkit = load_profile("arkit")
    assert len(arkit.vocabulary) == 52 == len(set(builders.ARKIT52) & set(arkit.vocabulary))
    assert arkit.entries["AU12"][0].targets == (("mouthSmileLeft", 1.0), ("mouthSmileRight", 1.0))
    assert arkit.entries["AU1_L"][0].quality == "approx"


# -- the three fixture avatars ---------------------------------------------------------------

def test_blender_avatar_detects_a_profile_per_mesh():
    p = plan(load_avatar(BLENDER))
    assert {n.label: n.profile.name for n in p.nodes} == {"Head": "facs", "Teeth": "arkit"}
    assert p.counts() == {"exact": 14, "approx": 17, "missing": 63}
    assert p.coverage["AU2"].targets == {"morph-AU2_L": 1.0, "morph-AU2_R": 1.0}


def test_blender_avatar_compiles_keeps_its_content_and_moves(tmp_path):
    out = compile_with(tmp_path, BLENDER)
    assert_valid_as_avatar(out, BLENDER)
    assert_keeps(BLENDER, out)
    tracks = tracks_by_name(out)
    assert set(tracks) == {"Head", "Teeth"}
    head = tracks["Head"].weights(APEX)
    assert head["morph-AU12_L"] == pytest.approx(0.6, abs=1e-6)
    assert head["morph-AU12_R"] == pytest.approx(0.6, abs=1e-6)
    assert head["morph-AU4"] == pytest.approx(0.5, abs=1e-6)
    assert head["morph-AU43"] == pytest.approx(0.4, abs=1e-6)     # AU43_L ~ half of AU43
    assert head["morph-AU1"] == pytest.approx(0.2, abs=1e-6)      # AU1_L ~ half of AU1
    teeth = tracks["Teeth"].weights(APEX)
    assert teeth == pytest.approx({"jawOpen": 0.3, "mouthSmileLeft": 0.6, "mouthSmileRight": 0.6,
                                   "tongueOut": 0.4}, abs=1e-6)
    assert all(v == 0 for v in tracks["Head"].weights(BEFORE).values())


def test_arkit_multimesh_drives_every_mesh(tmp_path, arkit):
    out = compile_with(tmp_path, arkit)
    assert_valid_as_avatar(out, arkit)
    assert_keeps(arkit, out)
    tracks = tracks_by_name(out)
    assert set(tracks) == {"Wolf3D_Head", "Wolf3D_Brows", "Wolf3D_Teeth", "Wolf3D_Tongue"}
    face = tracks["Wolf3D_Head"].weights(APEX)
    assert face["mouthSmileLeft"] == pytest.approx(0.6, abs=1e-6)
    assert face["mouthSmileRight"] == pytest.approx(0.6, abs=1e-6)
    assert face["eyeBlinkLeft"] == pytest.approx(0.8, abs=1e-6)
    assert face["eyeBlinkRight"] == 0
    assert face["jawOpen"] == pytest.approx(0.3, abs=1e-6)        # AU26 .5 x gain .6
    brows = tracks["Wolf3D_Brows"].weights(APEX)
    assert brows == pytest.approx({"browDownLeft": 0.5, "browDownRight": 0.5, "browInnerUp": 0.2,
                                   "browOuterUpLeft": 0, "browOuterUpRight": 0}, abs=1e-6)
    assert tracks["Wolf3D_Teeth"].weights(APEX)["jawOpen"] == pytest.approx(0.3, abs=1e-6)
    assert tracks["Wolf3D_Tongue"].weights(APEX) == pytest.approx({"tongueOut": 0.4, "jawOpen": 0.3}, abs=1e-6)
    # one channel per mesh node, full weight vectors
    doc, _ = read_glb(out.read_bytes())
    anim = doc.animations[-1]
    assert len({c.target.node for c in anim.channels}) == len(anim.channels) == 4


def test_arkit_multimesh_in_three_js(tmp_path, arkit):
    out = compile_with(tmp_path, arkit)
    doc, _ = read_glb(out.read_bytes())
    times = [BEFORE, ONSET, APEX]
    seen = jsbridge.viewer_samples(out, times, animation=len(doc.animations) - 1)
    tracks = tracks_by_name(out)
    checked = 0
    for sample in seen["samples"]:
        for mesh in sample["meshes"]:
            track = next((t for n, t in tracks.items() if mesh["name"].startswith(n)), None)
            if track is None:
                continue
            expected = track.weights(sample["time"])
            for name, value in mesh["influences"].items():
                assert value == pytest.approx(expected[name], abs=1e-5), (sample["time"], mesh["name"], name)
                checked += 1
    assert checked >= 3 * (46 + 5 + 5 + 2)
    at_apex = {m["name"]: m["influences"] for m in seen["samples"][2]["meshes"]}
    assert any(abs(i.get("mouthSmileLeft", 0) - 0.6) < 1e-5 for i in at_apex.values())


def test_gltf_with_external_bin_becomes_a_self_contained_glb(tmp_path):
    avatar = builders.gltf_with_bin(tmp_path / "avatar")
    out = compile_with(tmp_path, avatar)
    assert_valid_as_avatar(out, avatar)
    a, b = gltf_json(avatar), gltf_json(out)
    for key in ("nodes", "meshes", "materials", "skins", "textures", "scenes", "extensionsUsed"):
        assert a[key] == b[key], key
    assert b["nodes"][0]["extras"] == {"unknownToAzeec": [1, 2, 3]}
    assert b["asset"]["extras"] == {"author": "tests"}
    raw = json.loads(out.read_bytes()[20:20 + int.from_bytes(out.read_bytes()[12:16], "little")])
    assert all("uri" not in x for x in raw["buffers"] + raw["images"])
    doc, blob = read_glb(out.read_bytes())
    view = doc.bufferViews[doc.images[0].bufferView]
    png = (tmp_path / "avatar" / "textures" / "skin.png").read_bytes()
    assert blob[view.byteOffset:view.byteOffset + view.byteLength] == png
    assert tracks_by_name(out)["Wolf3D_Head"].weights(APEX)["mouthSmileRight"] == pytest.approx(0.6, abs=1e-6)


@pytest.mark.parametrize("uri", ["../outside.bin", "/etc/passwd", "file:///etc/passwd", "http://example.com/a.bin",
                                 "sub/../../outside.bin", "%2e%2e/outside.bin", "C:\\x.bin"])
def test_gltf_uris_outside_the_folder_are_refused(tmp_path, uri):
    (tmp_path / "outside.bin").write_bytes(b"\x00" * 64)
    avatar = builders.gltf_with_bin(tmp_path / "avatar", bin_uri=uri)
    with pytest.raises(CompileError) as info:
        load_avatar(avatar)
    assert info.value.diagnostics[0].code == "E502"


def test_escaping_image_uri_is_refused_by_the_cli(tmp_path):
    avatar = builders.gltf_with_bin(tmp_path / "avatar", image_uri="../../secret.png")
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    proc = run_cli("compile", str(src), "--avatar", str(avatar), "-o", str(tmp_path / "u.glb"))
    assert proc.returncode == 1
    assert "E502" in proc.stderr and "outside the avatar's folder" in proc.stderr
    assert not (tmp_path / "u.glb").exists()


def test_vrm_expressions_drive_their_binds(tmp_path):
    avatar = builders.vrm_avatar(tmp_path / "v.vrm.glb")
    p = plan(load_avatar(avatar))
    assert [n.profile.name for n in p.nodes] == ["vrm"]
    assert p.coverage["AU43_L"].quality == "exact"
    assert p.coverage["AU12"].quality == "approx"
    out = compile_with(tmp_path, avatar)
    report = jsbridge.assert_valid(out, allow_warnings=True)
    assert report["numErrors"] == 0
    face = tracks_by_name(out)["Face"].weights(APEX)
    assert face == pytest.approx({"Fcl_EYE_Close": 0, "Fcl_EYE_Close_L": 0.8, "Fcl_EYE_Close_R": 0,
                                  "Fcl_MTH_A": 0.4, "Fcl_ALL_Joy": 0.6}, abs=1e-6)
    assert gltf_json(out)["extensions"]["VRMC_vrm"] == gltf_json(avatar)["extensions"]["VRMC_vrm"]


# -- forcing, user profiles, warnings, avatar-check --------------------------------------------

def test_user_profile_file_maps_custom_names(tmp_path, arkit):
    prof = tmp_path / "mine.toml"
    prof.write_text('name = "mine"\nextends = "arkit"\n[morph]\n'
                    'AU12 = { approx = { mouthSmileLeft = 0.5, mouthSmileRight = 0.5 }, note = "softer" }\n'
                    'AU21 = { approx = { mouthStretchLeft = 0.2, mouthStretchRight = 0.2 } }\n')
    out = compile_with(tmp_path, arkit, "--profile-file", str(prof),
                       source="key(1, cstr(morph('AU12, .6), morph('AU21, .5)))\n")
    face = tracks_by_name(out)["Wolf3D_Head"].weights(APEX)
    assert face["mouthSmileLeft"] == pytest.approx(0.3, abs=1e-6)
    assert face["mouthStretchRight"] == pytest.approx(0.1, abs=1e-6)


def test_bad_profile_file_is_a_clear_error(tmp_path, arkit):
    prof = tmp_path / "bad.toml"
    prof.write_text('[morph]\nAU99 = { exact = { x = 1 } }\n')
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    proc = run_cli("compile", str(src), "--avatar", str(arkit), "--profile-file", str(prof))
    assert proc.returncode == 1 and "E312" in proc.stderr and "AU99" in proc.stderr


def test_missing_morph_warns_once_naming_rule_and_profile(tmp_path, arkit):
    src = tmp_path / "u.azee"
    src.write_text("key(1, cstr(morph('AU21, .5), morph('AU12, .5)))\nkey(1, cstr(morph('AU21, .3)))\n")
    proc = run_cli("compile", str(src), "--avatar", str(arkit), "-o", str(tmp_path / "u.glb"))
    assert proc.returncode == 0
    w301 = [line for line in proc.stderr.splitlines() if "W301" in line]
    assert len(w301) == 1
    assert "AU21" in w301[0] and "profile arkit" in w301[0] and "u.azee:" in w301[0]


def test_forced_profile_that_matches_nothing_warns(tmp_path, arkit):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    proc = run_cli("compile", str(src), "--avatar", str(arkit), "--profile", "vrm", "-o", str(tmp_path / "u.glb"))
    assert proc.returncode == 0 and "W303" in proc.stderr
    proc = run_cli("compile", str(src), "--avatar", str(arkit), "--profile", "nope")
    assert proc.returncode == 1 and "E310" in proc.stderr


def test_avatar_check_table_and_json(arkit):
    proc = run_cli("avatar-check", str(arkit))
    assert proc.returncode == 0, proc.stderr
    assert "node 2 'Wolf3D_Head': 46 targets, profile arkit" in proc.stdout
    lines = {line.split()[0]: line for line in proc.stdout.splitlines() if line[:2] in ("AU", "to")}
    assert lines["AU12"].split()[1:3] == ["exact", "arkit"]
    assert "ARKit has no one-sided inner brow raise" in lines["AU1_L"]
    assert lines["AU21"].split()[1] == "-"
    data = json.loads(run_cli("avatar-check", str(arkit), "--json").stdout)
    assert data["counts"] == {"exact": 53, "approximate": 32, "missing": 9, "total": 94}
    assert proc.stdout.rstrip().endswith("53 exact, 32 approximate, 9 missing (of 94 AZee morphs)")


def test_avatar_check_unreadable_avatar(tmp_path):
    bad = tmp_path / "x.glb"
    bad.write_bytes(b"not a gltf")
    proc = run_cli("avatar-check", str(bad))
    assert proc.returncode == 1 and "E501" in proc.stderr


def test_a_cached_plan_is_always_this_avatars(tmp_path, arkit, monkeypatch):
    """plan() keeps the last avatar's plan in azeec's cache; another avatar, or another
    forced profile, never gets it."""
    from azeec.data.plan import _plan
    monkeypatch.setenv("AZEEC_CACHE_DIR", str(tmp_path / "cache"))
    expected = {"builtin": {"exact": 94, "approx": 0, "missing": 0},
                "blender": {"exact": 14, "approx": 17, "missing": 63}}
    avatars = {"builtin": load_avatar(), "blender": load_avatar(BLENDER), "arkit": load_avatar(arkit)}
    for _ in range(2):
        for name, avatar in avatars.items():
            cached, fresh = plan(avatar), _plan(avatar, None, None, None)
            assert cached.counts() == fresh.counts()
            assert [(n.node, n.profile and n.profile.name) for n in cached.nodes] == \
                   [(n.node, n.profile and n.profile.name) for n in fresh.nodes]
            if name in expected:
                assert cached.counts() == expected[name]
    assert list((tmp_path / "cache").glob("plan-*.pickle"))
    forced = plan(avatars["builtin"], "facs")
    assert [n.profile.name for n in forced.nodes] == ["facs"]
    assert plan(avatars["builtin"]).counts() == expected["builtin"]


# -- correctives: only where the profile maps one --------------------------------------------

WORRY = "key(1, cstr(morph('AU1, .6), morph('AU4, .5)))\n"


def test_a_corrective_is_driven_only_where_the_profile_maps_it(tmp_path, arkit):
    """ARKit names no combination shape: AU1 and AU4 drive their targets as before and the
    scheduled AU1+AU4 curve drives nothing (no W301 for it either). A user profile that maps
    it gets the product of the two weights on its target."""
    src = tmp_path / "w.azee"
    src.write_text(WORRY)
    proc = run_cli("compile", str(src), "--avatar", str(arkit), "-o", str(tmp_path / "plain.glb"))
    assert proc.returncode == 0 and "AU1+AU4" not in proc.stderr, proc.stderr
    plain = tracks_by_name(tmp_path / "plain.glb")
    assert plain["Wolf3D_Brows"].weights(APEX)["browInnerUp"] == pytest.approx(0.6, abs=1e-6)
    assert "Wolf3D_Head" not in plain          # nothing of this face block maps onto the head mesh
    prof = tmp_path / "mine.toml"
    prof.write_text('name = "mine"\nextends = "arkit"\n[morph]\n"AU1+AU4" = { exact = { cheekSquintLeft = 1.0 } }\n')
    out = compile_with(tmp_path, arkit, "--profile-file", str(prof), source=WORRY, name="mapped")
    mapped = tracks_by_name(out)
    assert mapped["Wolf3D_Head"].weights(APEX)["cheekSquintLeft"] == pytest.approx(0.6 * 0.5, abs=1e-4)
    assert mapped["Wolf3D_Head"].weights(BEFORE)["cheekSquintLeft"] == 0.0
    assert mapped["Wolf3D_Brows"].weights(APEX)["browInnerUp"] == pytest.approx(0.6, abs=1e-6)
    assert_valid_as_avatar(out, arkit)


def test_builtin_bust_plays_each_corrective_at_the_product_of_its_aus(tmp_path):
    """On the built-in face the azee profile maps each corrective onto its target by name;
    the file plays the product of the AUs' played weights, through the onset too."""
    src = tmp_path / "w.azee"
    src.write_text(WORRY)
    out = tmp_path / "w.glb"
    assert main(["compile", str(src), "-o", str(out), "-q"]) == 0
    doc, blob = read_glb(out.read_bytes())
    (track,) = weight_tracks(doc, blob)
    timeline = compile_source(WORRY, "w.azee", export=False).timeline
    compared = 0
    for t in (BEFORE, ONSET, APEX):
        w = track.weights(t)
        exact = timeline.curves["AU1"].value([t])[0] * timeline.curves["AU4"].value([t])[0]
        # the file's keys follow the exact product within the keys' tolerance (adaptive LINEAR)
        assert w["AU1+AU4"] == pytest.approx(exact, abs=LINEAR_TOLERANCE + 1e-6), t
        assert w["AU1+AU4"] == pytest.approx(w["AU1"] * w["AU4"], abs=3 * LINEAR_TOLERANCE), t
        assert w["AU1+AU2+AU4"] == 0.0 and w["AU6+AU12"] == 0.0
        compared += 1
    assert track.weights(APEX)["AU1+AU4"] == pytest.approx(0.3, abs=1e-4) and compared == 3
    before, after = jsbridge.validate([out, out])
    assert after["numErrors"] == 0


def test_emit_score_traces_a_corrective_to_its_aus_and_rules(tmp_path):
    src = tmp_path / "w.azee"
    src.write_text("with-worry(hot())\n")
    score = tmp_path / "s.json"
    assert main(["compile", str(src), "-o", str(tmp_path / "w.glb"), "--emit-score", str(score), "-q"]) == 0
    morphs = json.loads(score.read_text())["morphs"]
    worry = morphs["AU1+AU4"]
    assert worry["policy"] == "product" and worry["product_of"] == ["AU1", "AU4"]
    assert {(s["morph"], s["rule"]) for s in worry["sources"]} == {("AU1", "with-worry"), ("AU4", "with-worry")}
    au1 = {k["t"]: k["value"] for k in morphs["AU1"]["keys"]}
    au4 = {k["t"]: k["value"] for k in morphs["AU4"]["keys"]}
    shared = [k for k in worry["keys"] if k["t"] in au1 and k["t"] in au4]
    assert shared and all(k["value"] == pytest.approx(au1[k["t"]] * au4[k["t"]], abs=2e-4) for k in shared)
