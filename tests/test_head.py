"""Head, neck and eyes (issue 15): FACS head and eye codes, `orient` and `look-at` become
rotation channels scheduled like morphs, keyed as LINEAR quaternions on the joints, and read
back from the file by three.js and by a plain numpy reading of the glTF."""
from __future__ import annotations

import json

import numpy as np
import pytest

import jsbridge
from azeec.compiler import compile_source
from azeec.pipeline.curves_reference import reference_quaternion
from azeec.base.diagnostics import CompileError
from azeec.dev.inspect import accessor_array, read_glb
from azeec.pipeline.joints import (aim, angle_between, load_joints, local_rotations, multiply, quaternion_parts,
                                   quaternions, rig, sin_cos)
from azeec.pipeline.keys import ROTATION_TOLERANCE

BUDGET_BYTES_PER_S = 4096
FORWARD = np.array([0.0, 0.0, 1.0])


def compiled(text: str, **kw):
    return compile_source(text, "u.azee", **kw)


def channels(text: str) -> dict[str, float]:
    """Each channel's apex value (the largest magnitude the curve reaches)."""
    result = compiled(text, export=False)
    t = np.linspace(0, result.score.duration, 2001)
    return {c: float(v[np.argmax(np.abs(v))]) for c, curve in result.timeline.joints.items()
            for v in [curve.value(t)]}


def codes(text: str) -> list[str]:
    return [d.code for d in compiled(text, export=False).diagnostics]


# -- the language ------------------------------------------------------------------------

def test_facs_head_and_eye_codes_give_degrees_from_the_table():
    table = load_joints()
    assert sorted(table.au) == [f"AU{n}" for n in (*range(51, 59), *range(61, 65))]
    for code, row in table.au.items():
        got = channels(f"key(2, cstr(morph('{code}, .5)))\n")
        assert got == pytest.approx({ch: 0.5 * deg for ch, deg in row.items()}), code
    assert channels("key(2, cstr(morph('AU51, 1)))\n") == {"head.yaw": 35.0}      # turn left: + yaw
    assert channels("key(2, cstr(morph('AU52, 1)))\n") == {"head.yaw": -35.0}
    assert codes("key(2, cstr(morph('AU51, .5), morph('AU61, .3)))\n") == []      # animated: no W103


def test_orient_and_look_at_aim_at_signing_space_points():
    table = load_joints()
    yaw, pitch = aim(table.points["Rssp"])
    assert yaw < -20 and pitch < -15                      # the right signing space: to the right and below
    assert channels("key(2, cstr(orient(!eye, ^Rssp)))\n") == pytest.approx({"eyes.yaw": yaw, "eyes.pitch": pitch})
    assert channels("key(2, cstr(orient(dir: !head, along: Lssp)))\n") == pytest.approx(
        {"head.yaw": -yaw, "head.pitch": pitch})
    assert channels("key(2, cstr(orient(!neck, L)))\n") == pytest.approx({"neck.yaw": 45.0})
    share = table.look_at_head
    assert channels("key(2, cstr(look-at(^Rssp)))\n") == pytest.approx(
        {"head.yaw": share * yaw, "head.pitch": share * pitch,
         "eyes.yaw": (1 - share) * yaw, "eyes.pitch": (1 - share) * pitch})
    assert codes("key(2, cstr(orient(!head, ^Rssp), look-at(^Cssp)))\n") == []


def test_other_manual_constraints_stay_carried():
    result = compiled("key(1, cstr(orient(!index(L, 2), ^Rssp), orient(!head, s), morph('AU12, .5)))\n",
                      export=False)
    (block,) = result.score.face_blocks()
    assert [c.operator for c in block.manual] == ["orient", "orient"]
    assert [d.code for d in result.diagnostics] == ["W102", "W102"]
    assert not result.timeline.joints


def test_head_code_weight_out_of_range_is_an_error():
    with pytest.raises(CompileError) as info:
        compiled("key(1, cstr(morph('AU51, 1.5)))\n")
    (diag,) = info.value.diagnostics
    assert diag.code == "E111" and "AU51" in diag.message and diag.span.column == 19


def test_channels_combine_and_clamp_like_morphs():
    text = "sync('A, key(2, cstr(morph('AU51, 1))), 'B, key(2, cstr(orient(!head, L))), 'start, 'A:start)\n"
    result = compiled(text, export=False)
    curve = result.timeline.joints["head.yaw"]
    assert curve.policy == "sum" and len(curve.own) == 2
    assert curve.value([1.5])[0] == pytest.approx(70.0)           # 35 + 45, clamped to the range
    (w201,) = [d for d in result.diagnostics if d.code == "W201"]
    assert "head.yaw" in w201.message and "80.00" in w201.message


def test_emit_score_traces_every_channel_key(tmp_path):
    from conftest import cli
    src = tmp_path / "u.azee"
    src.write_text("closer-look(hot())\n")
    code, _ = cli("compile", src, "-o", tmp_path / "u.glb", "--emit-score", tmp_path / "s.json")
    assert code == 0
    doc = json.loads((tmp_path / "s.json").read_text())
    joints = doc["joints"]
    assert set(joints) == {"neck.pitch", "head.pitch"}
    (source,) = joints["head.pitch"]["sources"]
    assert source["rule"] == "closer-look" and source["weight"] == pytest.approx(0.6 * 12.0)
    keys = joints["head.pitch"]["keys"]
    assert len(keys) > 4 and max(k["value"] for k in keys) == pytest.approx(7.2, abs=1e-6)
    (face,) = [b for b in doc["blocks"] if b["label"] == "FACE.closer-look" or b["label"].startswith("FACE")]
    assert {m["written"] for m in face["morphs"]} >= {"AU57", "AU4"}


# -- the curves and the keys -------------------------------------------------------------

def test_quaternions_match_the_reference_composition():
    rng = np.random.default_rng(7)
    angles = rng.uniform(-60, 60, (200, 3))
    fast = quaternions(angles[:, 0], angles[:, 1], angles[:, 2])
    ref = np.array([reference_quaternion(*a) for a in angles])
    assert angle_between(fast, ref).max() < 1e-5        # degrees (arccos near 1)
    up = quaternions([0.0], [30.0], [0.0])[0]
    assert _rotate(up, FORWARD)[1] == pytest.approx(np.sin(np.radians(30)))        # pitch > 0 looks up
    left = quaternions([30.0], [0.0], [0.0])[0]
    assert _rotate(left, FORWARD)[0] == pytest.approx(np.sin(np.radians(30)))      # yaw > 0: the signer's left (+x)


@pytest.mark.parametrize("text", ["too-scared-to-look(hot())", "about-ref(irak(), loc: ^Rssp)",
                                  "key(1.2, 'motion, 'oscillate, cstr(morph('AU51, .8), morph('AU55, .6), "
                                  "morph('AU53, .5)))"])
def test_rotation_keys_follow_the_channels_within_tolerance(text):
    result = compiled(text + "\n", export=False)
    t = np.linspace(0, result.score.duration, 4001)
    checked = 0
    for bone, keys in result.rotations.items():
        curves = {load_joints().channels[c].axis: cv for c, cv in result.timeline.joints.items()
                  if load_joints().channels[c].bone == bone}
        exact = quaternions(*(curves[a].value(t) if a in curves else np.zeros_like(t) for a in ("yaw", "pitch", "roll")))
        played = _slerp_track(keys.times.astype(np.float32), keys.rotations.astype(np.float32), t)
        assert angle_between(played, exact).max() < ROTATION_TOLERANCE + 0.01, bone
        checked += len(t)
    assert checked



def test_quaternion_parts_and_sin_cos_follow_numpy():
    """The quick look's quaternions and sines (joint_keys' probes) are within a few units in
    the last place of quaternions' and numpy's, the same numbers but for the sign of a zero
    where the angles are whole degrees."""
    rng = np.random.default_rng(3)
    angles = rng.uniform(-70, 70, (3, 5000))
    angles[:, :100] = rng.integers(-3, 4, (3, 100)).astype(float)        # zeros, whole degrees
    parts = np.stack(quaternion_parts(*angles), -1)
    assert np.max(np.abs(parts - quaternions(*angles))) < 1e-15
    x = np.concatenate([rng.uniform(-3, 3, 5000), [0.0, -0.0, 3.0, -3.0]])
    for wide in (x, x * 4):         # past |x| = 3, numpy's own
        sine, cosine = sin_cos(wide)
        assert np.max(np.abs(sine - np.sin(wide))) < 1e-15 and np.max(np.abs(cosine - np.cos(wide))) < 1e-15


def test_the_middle_probe_looked_at_first_is_one_of_strays():
    """An interval over the tolerance at the middle probe (rotation keys, cubic keys) is over
    for all the probes only if that probe is one of them, at the very same time."""
    from azeec.pipeline.keys import MIDDLE, PROBES
    assert len(MIDDLE) == 1 and MIDDLE[0] in PROBES


@pytest.mark.parametrize("seed", range(40))
def test_rotation_keys_from_cosines_are_those_of_strays(seed, monkeypatch):
    """rotation_keys decides most intervals from the cosines of the probes' angles and leaves
    the near ones to strays: the very keys of asking strays about every interval."""
    from azeec.pipeline import joint_keys
    from randomcurves import random_timeline
    timeline = random_timeline(seed)
    channels = dict(zip(("yaw", "pitch", "roll"), timeline.curves.values()))
    rng = np.random.default_rng(seed)
    tolerance = float(rng.choice([ROTATION_TOLERANCE, 0.02, 0.003]))
    quick = joint_keys.rotation_keys("head", channels, timeline.duration, tolerance)
    monkeypatch.setattr(joint_keys, "_strays_past", lambda parts, a, *rest: (np.zeros(len(a), bool), np.ones(len(a), bool)))
    monkeypatch.setattr(joint_keys, "CHUNK", int(rng.choice([1, 5, 1 << 12])))
    every = joint_keys.rotation_keys("head", channels, timeline.duration, tolerance)
    assert quick.times.tobytes() == every.times.tobytes() and quick.rotations.tobytes() == every.rotations.tobytes()


@pytest.mark.parametrize("text", ["too-scared-to-look(hot())", "key(1.2, 'motion, 'oscillate, cstr(morph('AU51, .8), "
                                  "morph('AU55, .6), morph('AU53, .5)))"])
def test_rotation_keys_from_cosines_are_those_of_strays_on_head_moves(text, monkeypatch):
    from azeec.pipeline import joint_keys
    result = compiled(text + "\n", export=False)
    monkeypatch.setattr(joint_keys, "_strays_past", lambda parts, a, *rest: (np.zeros(len(a), bool), np.ones(len(a), bool)))
    every = joint_keys.bone_keys(result.timeline)
    assert every.keys() == result.rotations.keys()
    for bone, keys in result.rotations.items():
        assert keys.times.tobytes() == every[bone].times.tobytes()
        assert keys.rotations.tobytes() == every[bone].rotations.tobytes()


# -- the file, read back -----------------------------------------------------------------

def _rotate(q, v):
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def _slerp_track(times, values, t):
    i = np.clip(np.searchsorted(times, t, "right") - 1, 0, len(times) - 2)
    t0, t1 = times[i], times[i + 1]
    u = np.clip((t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0, 1.0)
    a, b = values[i].astype(float), values[i + 1].astype(float)
    b = np.where(np.sum(a * b, -1, keepdims=True) < 0, -b, b)
    dot = np.clip(np.sum(a * b, -1, keepdims=True), -1, 1)
    theta = np.arccos(dot)
    s = np.sin(theta)
    small = s < 1e-9
    w0 = np.where(small, 1 - u[:, None], np.sin((1 - u[:, None]) * theta) / np.where(small, 1, s))
    w1 = np.where(small, u[:, None], np.sin(u[:, None] * theta) / np.where(small, 1, s))
    return w0 * a + w1 * b


def _file_rotations(glb: bytes, t: float) -> dict[int, np.ndarray]:
    """Each animated node's rotation at t, from the file's samplers (glTF LINEAR: slerp)."""
    doc, blob = read_glb(glb)
    anim = doc.animations[-1]                  # azeec's, after any the avatar had
    out = {}
    for channel in anim.channels:
        if channel.target.path != "rotation":
            continue
        sampler = anim.samplers[channel.sampler]
        assert sampler.interpolation == "LINEAR"
        times = accessor_array(doc, blob, sampler.input)[:, 0]
        values = accessor_array(doc, blob, sampler.output)
        out[channel.target.node] = _slerp_track(times, values, np.array([t]))[0]
    return out


def _expected(result, t: float) -> dict[int, np.ndarray]:
    """The scheduler's local rotation of every turned joint at t."""
    joints = rig(load_avatar_gltf())
    out = {}
    for bone, joint_list in joints.items():
        if bone not in result.rotations:
            continue
        angles = {a: np.zeros(1) for a in ("yaw", "pitch", "roll")}
        for c, curve in result.timeline.joints.items():
            spec = load_joints().channels[c]
            if spec.bone == bone:
                angles[spec.axis] = curve.value([t])
        for j in joint_list:
            out[j.node] = local_rotations(j, angles)[0]
    return out


def load_avatar_gltf():
    from azeec.gltf.avatar import load_avatar
    return load_avatar(None).gltf


def _world(gltf, local: dict[int, np.ndarray], node: int) -> np.ndarray:
    """A node's rotation in the avatar's axes with the given local rotations (rest elsewhere)."""
    parents = {c: i for i, n in enumerate(gltf["nodes"]) for c in n.get("children", ())}
    q = np.array([0.0, 0.0, 0.0, 1.0])
    while node is not None:
        own = local.get(node, np.array(gltf["nodes"][node].get("rotation", [0, 0, 0, 1]), dtype=float))
        q = multiply(np.asarray(own, dtype=float), q)
        node = parents.get(node)
    return q


def _head_position(gltf, local: dict[int, np.ndarray]) -> np.ndarray:
    """The head joint's position in the avatar's axes under the given local rotations."""
    nodes = gltf["nodes"]
    parents = {c: i for i, n in enumerate(nodes) for c in n.get("children", ())}
    head = next(i for i, n in enumerate(nodes) if n.get("name") == "head")
    chain = []
    node = head
    while node is not None:
        chain.append(node)
        node = parents.get(node)
    position, rotation = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
    for node in reversed(chain):
        position = position + _rotate(rotation, np.array(nodes[node].get("translation", [0, 0, 0]), dtype=float))
        own = local.get(node, np.array(nodes[node].get("rotation", [0, 0, 0, 1]), dtype=float))
        rotation = multiply(rotation, np.asarray(own, dtype=float))
    return position


CASES = {
    "closer-look": ("closer-look(hot())\n", "SIG"),
    "too-scared-to-look": ("too-scared-to-look(hot())\n", "SIG"),
    "about-ref": ("about-ref(irak(), loc: ^Rssp)\n", "REF"),
}


@pytest.fixture(scope="module")
def read_back(tmp_path_factory):
    """Each case compiled, validated, and sampled by three.js at its apex, in one browser launch."""
    folder = tmp_path_factory.mktemp("head")
    jobs, out = [], {}
    for name, (text, sign) in CASES.items():
        result = compiled(text)
        path = folder / f"{name}.glb"
        path.write_bytes(result.glb)
        (block,) = [b for b in result.score.blocks if b.kind == "sign"]
        apex = 0.5 * (block.start + block.end)
        out[name] = (result, path, apex)
        jobs.append({"file": str(path), "times": [apex, *GRID * result.score.duration], "render": False})
    three = jsbridge.viewer_batch(jobs, timeout=120)     # 120 samples: a loaded machine takes over 30 s
    babylon = jsbridge.viewer_batch(jobs, timeout=120, engine="babylon")
    for (name, (result, path, apex)), job, other in zip(out.items(), three["results"], babylon["results"]):
        out[name] = (result, path, apex, job["samples"][0], job["samples"][1:], other["samples"])
    return out


GRID = np.linspace(0.0, 1.0, 41)[1:-1]        # through the onsets and offsets too


@pytest.mark.parametrize("name", list(CASES))
def test_three_js_plays_the_scheduled_angles_all_along(read_back, name):
    result, _, _, _, along, _ = read_back[name]
    compared = 0
    for sample in along:
        expected = _expected(result, sample["time"])
        three = {int(k): np.array(v) for k, v in sample["rotations"].items()}
        from_file = _file_rotations(result.glb, sample["time"])
        for node, q in expected.items():
            assert angle_between(three[node], q) < 0.5, ("three.js", node, sample["time"])
            assert angle_between(from_file[node], q) < 0.5, ("numpy", node, sample["time"])
            compared += 1
    assert compared >= len(GRID)


@pytest.mark.parametrize("name", list(CASES))
def test_babylon_plays_the_scheduled_angles(read_back, name):
    """Babylon.js keeps the file's node rotations on its transform nodes, by name."""
    result, _, _, _, _, babylon = read_back[name]
    names = {i: n["name"] for i, n in enumerate(load_avatar_gltf()["nodes"])}
    compared, worst = 0, 0.0
    for sample in babylon:
        for node, q in _expected(result, sample["time"]).items():
            got = np.array(sample["rotationsByName"][names[node]])
            worst = max(worst, float(angle_between(got, q)))
            compared += 1
    assert compared >= len(GRID) and worst < 0.5, worst


@pytest.mark.parametrize("name", list(CASES))
def test_file_is_valid_and_every_reader_plays_the_scheduled_angles(read_back, name):
    result, path, apex, three, _, _ = read_back[name]
    report = jsbridge.assert_valid(path)
    assert report["numErrors"] == 0
    expected = _expected(result, apex)
    from_file = _file_rotations(result.glb, apex)
    from_three = {int(k): np.array(v) for k, v in three["rotations"].items() if int(k) in expected}
    assert set(from_file) == set(from_three) == set(expected) and expected
    for node, q in expected.items():
        assert angle_between(from_file[node], q) < 0.5, ("numpy", node)
        assert angle_between(from_three[node], q) < 0.5, ("three.js", node)
    # the face morphs still match the scheduler in three.js
    weights = result.timeline.weights(apex)
    compared = 0
    for mesh in three["meshes"]:
        for morph in (m for m in weights if m in mesh["influences"]):
            assert mesh["influences"][morph] == pytest.approx(weights[morph], abs=1e-4), (mesh["name"], morph)
            compared += 1
    assert compared >= len(weights) and (len(weights) >= 3 or name == "about-ref")   # about-ref: no face


def test_closer_look_moves_the_head_forward(read_back):
    result, _, apex, three, _, _ = read_back["closer-look"]
    gltf = load_avatar_gltf()
    local = {int(k): np.array(v) for k, v in three["rotations"].items()}
    moved = _head_position(gltf, local) - _head_position(gltf, {})
    assert moved[2] > 0.012 and abs(moved[0]) < 1e-6            # forward (+z) by more than a centimetre
    head = next(i for i, n in enumerate(gltf["nodes"]) if n["name"] == "head")
    face = _rotate(_world(gltf, local, head), FORWARD)
    assert abs(np.degrees(np.arcsin(face[1]))) < 3.0             # the face stays about level


def test_too_scared_to_look_turns_the_head_away(read_back):
    _, _, _, three, _, _ = read_back["too-scared-to-look"]
    gltf = load_avatar_gltf()
    local = {int(k): np.array(v) for k, v in three["rotations"].items()}
    head = next(i for i, n in enumerate(gltf["nodes"]) if n["name"] == "head")
    face = _rotate(_world(gltf, local, head), FORWARD)
    turned = np.degrees(np.arctan2(face[0], face[2]))
    assert turned == pytest.approx(0.7 * 35.0, abs=0.5)          # AU51 .7, to the signer's left


def test_about_ref_turns_the_eyes_to_the_right_signing_space(read_back):
    result, _, apex, three, _, _ = read_back["about-ref"]
    gltf = load_avatar_gltf()
    local = {int(k): np.array(v) for k, v in three["rotations"].items()}
    target = np.array(load_joints().points["Rssp"])
    target /= np.linalg.norm(target)
    for eye in ("eye.L", "eye.R"):
        node = next(i for i, n in enumerate(gltf["nodes"]) if n["name"] == eye)
        gaze = _rotate(_world(gltf, local, node), FORWARD)
        assert gaze[0] < -0.3                                     # towards the signer's right (-x)
        assert np.degrees(np.arccos(np.clip(gaze @ target, -1, 1))) < 2.0
    head = next(i for i, n in enumerate(gltf["nodes"]) if n["name"] == "head")
    face = _rotate(_world(gltf, local, head), FORWARD)
    assert -15 < np.degrees(np.arctan2(face[0], face[2])) < -5   # the head follows a little


def test_rotation_keys_fit_the_size_budget():
    rules = ["closer-look", "too-scared-to-look", "takes-a-while", "with-uncertainty", "something-sticks-out",
             "with-no-precision", "decidedly"]
    text = "".join(f"{r}(hot())\n" for r in rules) + "about-ref(irak(), loc: ^Rssp)\ninstance-of(pays(), irak())\n"
    from azeec.gltf.avatar import builtin_avatar_bytes
    result = compiled(text)
    per_second = (len(result.glb) - len(builtin_avatar_bytes())) / result.score.duration
    assert result.rotations and per_second <= BUDGET_BYTES_PER_S


# -- natural blinks ------------------------------------------------------------------------

def test_blinks_go_between_utterances_with_the_blink_template():
    from azeec.compiler import Options
    text = "hot()\nirak()\ncloser-look(pays())\n"
    plain = compile_source(text, "u.azee", Options(), export=False)
    assert not [b for b in plain.score.blocks if b.label == "BLINK"]
    result = compile_source(text, "u.azee", Options(blinks=True), export=False)
    blinks = [b for b in result.score.blocks if b.label == "BLINK"]
    extents = result.score.utterances
    assert len(blinks) == len(extents) - 1 == 2
    for blink, (_, end), (start, _) in zip(blinks, extents, extents[1:]):
        assert 0.5 * (blink.start + blink.end) == pytest.approx(0.5 * (end + start))
        assert blink.motion.template == "blink" and blink.rule == "<blinks>"
        assert result.timeline.curves["AU43"].value([0.5 * (end + start)])[0] > 0.9    # the lids close
    assert [b.origin.line for b in blinks] == [2, 3]          # traced to the utterance it leads into


def test_no_blink_during_an_eyes_closed_rule():
    from azeec.compiler import Options
    text = "hot()\ntoo-scared-to-look(irak())\npays()\n"
    result = compile_source(text, "u.azee", Options(blinks=True, rest=0.1), export=False)
    closed = [b for b in result.score.face_blocks() if b.rule == "too-scared-to-look"]
    blinks = [b for b in result.score.blocks if b.label == "BLINK"]
    assert closed and not blinks                               # both boundaries touch the closed eyes
    wide = compile_source(text, "u.azee", Options(blinks=True, rest=1.0), export=False)
    assert len([b for b in wide.score.blocks if b.label == "BLINK"]) == 2


def _to_blender(q: np.ndarray) -> np.ndarray:
    """A rotation in glTF's axes (+y up) as Blender's importer shows it (+z up: x, -z, y)."""
    x, y, z, w = q
    return np.array([x, -z, y, w])


def test_blender_plays_the_scheduled_turns(tmp_path):
    """Blender's importer rebuilds the joints as armature bones (its own bone axes): each bone's
    turn in world space (posed world rotation after the rest one's inverse) is the scheduler's."""
    import bpybridge
    gltf = load_avatar_gltf()
    jobs, cases = [], []
    for name, (text, _) in CASES.items():
        result = compiled(text)
        path = tmp_path / f"{name}.glb"
        path.write_bytes(result.glb)
        times = [float(x) for x in np.linspace(0.0, result.score.duration, 11)[1:-1]]
        jobs.append({"file": str(path), "times": times})
        cases.append((result, times))
    out = bpybridge.blender_batch(jobs)
    compared, worst = 0, 0.0
    for (result, times), got in zip(cases, out["results"]):
        for k, t in enumerate(times):
            local = _expected(result, t)
            for node in local:
                turn = multiply(_world(gltf, local, node), _world(gltf, {}, node) * np.array([-1, -1, -1, 1.0]))
                seen = np.array(got["turns"][gltf["nodes"][node]["name"]][k])
                worst = max(worst, float(angle_between(seen, _to_blender(turn))))
                compared += 1
    assert compared >= 3 * 9 and worst < 0.5, worst


@pytest.mark.parametrize("seed", range(12))
def test_local_rotations_a_chunk_at_a_time_are_the_whole_at_once(seed, monkeypatch):
    """local_rotations works a chunk of keys at a time (long utterances): the same quaternions,
    bit for bit, as the product taken over every key at once, sign flips carried across chunks."""
    import azeec.pipeline.joints as joints
    from types import SimpleNamespace
    from azeec.pipeline.joints import AXES, conjugate, quaternions
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    angles = {a: rng.normal(0.0, 120.0, n) for a in AXES}       # wide turns: many sign flips
    rest, parent = (q / np.linalg.norm(q) for q in rng.normal(size=(2, 4)))
    joint = SimpleNamespace(share=float(rng.uniform(0.2, 1.0)), rest=rest, parent_rest=parent)
    facing = -1.0 if seed % 2 else 1.0
    turn = quaternions(*(joint.share * angles[a] for a in AXES))
    if facing < 0:
        turn = turn * np.array([-1.0, 1.0, -1.0, 1.0])
    whole = multiply(multiply(multiply(conjugate(np.broadcast_to(parent, turn.shape)), turn),
                              np.broadcast_to(parent, turn.shape)), np.broadcast_to(rest, turn.shape))
    whole = whole / np.linalg.norm(whole, axis=-1, keepdims=True)
    whole[1:] *= np.cumprod(np.where(np.sum(whole[1:] * whole[:-1], -1) < 0, -1.0, 1.0))[:, None]
    monkeypatch.setattr(joints, "ROTATION_CHUNK", int(rng.integers(1, 60)))
    chunked = local_rotations(joint, angles, facing)
    assert chunked.tobytes() == whole.tobytes()
