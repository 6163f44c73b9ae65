"""Bring-your-own avatars turn their heads and eyes (issue 15.5): joints found by rig (VRM
humanoid, Mixamo mixamorig:*, a --profile-file [joints] table), rotations applied after each
joint's rest rotation, in the avatar's axes at rest."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pygltflib as g
import pytest

import jsbridge
from azeec.gltf.avatar import load_avatar
from azeec.compiler import Options, compile_source
from azeec.pipeline.joints import find_rig, multiply
from conftest import ROOT, run_cli
from test_head import FORWARD, _file_rotations, _rotate, _world

sys.path.insert(0, str(ROOT / "tests" / "avatars"))
import builders  # noqa: E402

TURN = "too-scared-to-look(hot())\n"          # AU51 .7: 24.5 degrees to the signer's left, AU54 .3: 7.5 down


def _axis_angle(axis, degrees):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    h = math.radians(degrees) / 2
    return [*(axis * math.sin(h)), math.cos(h)]


def with_skeleton(avatar: Path, names: dict[str, str], vrm: bool = False, tilted: bool = True) -> Path:
    """The avatar with a neck, a head and two eyes added under an armature node. `tilted`: the
    armature and the bones carry rest rotations that cancel out in the avatar's axes (as
    exporters write them: Blender's Z-up armature, bones along their own axes)."""
    gl = g.GLTF2().load_binary(str(avatar))
    def node(name, translation, rotation, children=()):
        gl.nodes.append(g.Node(name=name, translation=translation, rotation=rotation, children=list(children)))
        return len(gl.nodes) - 1
    identity = [0.0, 0.0, 0.0, 1.0]
    eye_l = node(names["eye_l"], [0.03, 0.03, 0.1], _axis_angle([0, 0, 1], 15) if tilted else identity)
    eye_r = node(names["eye_r"], [-0.03, 0.03, 0.1], identity)
    head = node(names["head"], [0.0, 0.1, 0.0], _axis_angle([1, 1, 0], 40) if tilted else identity, [eye_l, eye_r])
    neck = node(names["neck"], [0.0, 0.1, 0.0], identity, [head])
    root = node("Armature", [0.0, -0.3, 0.0], _axis_angle([1, 0, 0], 90) if tilted else identity, [neck])
    gl.scenes[gl.scene or 0].nodes.append(root)
    if vrm:
        ext = gl.extensions["VRMC_vrm"]
        ext["humanoid"] = {"humanBones": {"neck": {"node": neck}, "head": {"node": head},
                                          "leftEye": {"node": eye_l}, "rightEye": {"node": eye_r}}}
    out = avatar.with_name(avatar.stem + "-rig.glb")
    gl.save_binary(str(out))
    return out


def _turn_of(gltf, local, node) -> np.ndarray:
    """Where the node's turn (its world rotation, animated, after the rest one's inverse) sends +z."""
    rest = _world(gltf, {}, node)
    moved = _world(gltf, local, node)
    turn = multiply(moved, rest * np.array([-1, -1, -1, 1.0]))
    return _rotate(turn, FORWARD)


def _heading(v) -> tuple[float, float]:
    return math.degrees(math.atan2(v[0], v[2])), math.degrees(math.asin(v[1]))


@pytest.fixture(scope="module")
def avatars(tmp_path_factory):
    folder = tmp_path_factory.mktemp("byo")
    vrm = with_skeleton(builders.vrm_avatar(folder / "v.vrm.glb"),
                        {"head": "J_Bip_C_Head", "neck": "J_Bip_C_Neck", "eye_l": "J_Adj_L_FaceEye",
                         "eye_r": "J_Adj_R_FaceEye"}, vrm=True)
    mixamo = with_skeleton(builders.arkit_multimesh(folder / "m.glb"),
                           {"head": "mixamorig:Head", "neck": "mixamorig:Neck", "eye_l": "mixamorig:LeftEye",
                            "eye_r": "mixamorig:RightEye"})
    custom = with_skeleton(builders.vrm_avatar(folder / "c.glb"),
                           {"head": "Bip01_Head", "neck": "Bip01_Neck", "eye_l": "EyeBall_L", "eye_r": "EyeBall_R"})
    return {"vrm": vrm, "mixamo": mixamo, "custom": custom}


def test_rigs_are_found_by_profile(avatars, tmp_path):
    vrm = find_rig(load_avatar(avatars["vrm"]).gltf)
    assert vrm.name == "vrm" and {b: [j.name for j in js] for b, js in vrm.bones.items()} == {
        "head": ["J_Bip_C_Head"], "neck": ["J_Bip_C_Neck"], "eye": ["J_Adj_L_FaceEye", "J_Adj_R_FaceEye"]}
    mixamo = find_rig(load_avatar(avatars["mixamo"]).gltf)
    assert mixamo.name == "mixamo" and [j.name for j in mixamo.bones["head"]] == ["mixamorig:Head"]
    assert find_rig(load_avatar(avatars["custom"]).gltf).name is None
    profile = tmp_path / "mine.toml"
    profile.write_text('name = "mine"\nextends = "vrm"\n[joints]\nhead = "Bip01_Head"\nneck = "Bip01_Neck"\n'
                       'eye = ["EyeBall_L", "EyeBall_R"]\n')
    custom = find_rig(load_avatar(avatars["custom"]).gltf, profile)
    assert custom.name == "mine" and [j.name for j in custom.bones["eye"]] == ["EyeBall_L", "EyeBall_R"]


@pytest.mark.parametrize("which", ["vrm", "mixamo", "custom"])
def test_byo_avatars_turn_their_heads(avatars, tmp_path, which):
    options = {}
    if which == "custom":
        profile = tmp_path / "mine.toml"
        profile.write_text('extends = "vrm"\n[joints]\nhead = "Bip01_Head"\nneck = "Bip01_Neck"\n'
                           'eye = ["EyeBall_L", "EyeBall_R"]\n')
        options["profile_file"] = profile
    result = compile_source(TURN, "u.azee", Options(avatar=avatars[which], **options))
    assert not [d for d in result.diagnostics if d.code == "W304"]
    out = tmp_path / f"{which}.glb"
    out.write_bytes(result.glb)
    assert jsbridge.assert_valid(out, allow_warnings=True)["numErrors"] == 0
    (sign,) = [b for b in result.score.blocks if b.kind == "sign"]
    apex = 0.5 * (sign.start + sign.end)
    gltf = load_avatar(out).gltf
    name = {"vrm": "J_Bip_C_Head", "mixamo": "mixamorig:Head", "custom": "Bip01_Head"}[which]
    head = next(i for i, n in enumerate(gltf["nodes"]) if n.get("name") == name)
    yaw, pitch = _heading(_turn_of(gltf, _file_rotations(result.glb, apex), head))
    assert yaw == pytest.approx(24.5, abs=0.5) and pitch == pytest.approx(-7.5, abs=0.5)
    if which == "vrm":          # and three.js agrees
        three = jsbridge.viewer_samples(out, [apex])["samples"][0]["rotations"]
        local = {int(k): np.array(v) for k, v in three.items()}
        yaw3, pitch3 = _heading(_turn_of(gltf, local, head))
        assert yaw3 == pytest.approx(yaw, abs=0.5) and pitch3 == pytest.approx(pitch, abs=0.5)


def test_avatar_without_joints_warns_and_avatar_check_reports_coverage(avatars, tmp_path):
    result = compile_source(TURN, "u.azee", Options(avatar=avatars["custom"]), export=True)
    (w304,) = [d for d in result.diagnostics if d.code == "W304"]
    assert "no head joint" in w304.message and "too-scared-to-look" in w304.message
    proc = run_cli("avatar-check", str(avatars["mixamo"]))
    assert proc.returncode == 0
    assert "head: mixamorig:Head (rig mixamo)" in proc.stdout and "eye: mixamorig:LeftEye, mixamorig:RightEye" \
        in proc.stdout
    proc = run_cli("avatar-check", str(avatars["custom"]))
    assert "head: - (no rig found)" in proc.stdout


def test_arkit_avatar_without_eye_joints_turns_its_eyes_by_morphs(tmp_path):
    from azeec.dev.inspect import read_glb, weight_tracks
    from azeec.pipeline.joints import load_joints
    avatar = builders.arkit_multimesh(tmp_path / "rpm.glb")
    assert "eye" not in find_rig(load_avatar(avatar).gltf).bones
    result = compile_source("about-ref(irak(), loc: ^Rssp)\n", "u.azee", Options(avatar=avatar))
    assert not [d for d in result.diagnostics if d.code == "W304"]
    (sign,) = [b for b in result.score.blocks if b.kind == "sign"]
    apex = 0.5 * (sign.start + sign.end)
    yaw = result.timeline.joints["eyes.yaw"].value([apex])[0]
    pitch = result.timeline.joints["eyes.pitch"].value([apex])[0]
    spec = load_joints().eye_morphs
    assert yaw < -15 and pitch < -10                             # to the right and down
    expected = {"eyeLookInLeft": -yaw / spec["yaw"], "eyeLookOutRight": -yaw / spec["yaw"],
                "eyeLookDownLeft": -pitch / spec["pitch"], "eyeLookDownRight": -pitch / spec["pitch"],
                "eyeLookOutLeft": 0.0, "eyeLookInRight": 0.0, "eyeLookUpLeft": 0.0, "eyeLookUpRight": 0.0}
    out = tmp_path / "out.glb"
    out.write_bytes(result.glb)
    assert jsbridge.assert_valid(out, allow_warnings=True)["numErrors"] == 0
    doc, blob = read_glb(result.glb)
    face = next(t for t in weight_tracks(doc, blob, len(doc.animations) - 1) if "eyeLookInLeft" in t.names)
    played = face.weights(apex)
    assert {k: played[k] for k in expected} == pytest.approx(expected, abs=1e-3)
    three = jsbridge.viewer_samples(out, [apex], animation=len(doc.animations) - 1)["samples"][0]["meshes"]
    seen = [m["influences"] for m in three if "eyeLookInLeft" in m["influences"]]
    assert seen and all({k: i[k] for k in expected} == pytest.approx(expected, abs=1e-3) for i in seen)


@pytest.mark.parametrize("joints", ['head = 5', 'hed = "Bip01_Head"', 'eye = ["a", 2]'])
def test_bad_joints_table_is_a_clear_error(avatars, tmp_path, joints):
    profile = tmp_path / "bad.toml"
    profile.write_text(f'extends = "vrm"\n[joints]\n{joints}\n')
    src = tmp_path / "u.azee"
    src.write_text(TURN)
    proc = run_cli("compile", str(src), "-o", str(tmp_path / "u.glb"), "--avatar", str(avatars["custom"]),
                   "--profile-file", str(profile))
    assert proc.returncode == 1 and "error[E312]" in proc.stderr and "[joints]" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "u.glb").exists()
