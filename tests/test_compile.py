"""End to end: an .azee file becomes a valid .glb whose animation plays the rule."""
from __future__ import annotations

import ast
import contextlib

import numpy as np
import pytest

import jsbridge
from azeec.compiler import Options, compile_source
from azeec.pipeline.corrective import CorrectiveCurve
from azeec.pipeline.keys import LINEAR_TOLERANCE
from azeec.data.morphset import load_morphset
from conftest import ROOT

AZEE94 = load_morphset().ids
VERTICAL = ":big-threatening\n :hot\n"
FUNCTIONAL = "big-threatening(hot())\n"


def face_and_sign(source: str):
    """The face's whole extent (all its blocks) and the sign block."""
    score = compile_source(source, "u.azee", export=False).score
    faces = score.face_blocks()
    (sign,) = score.sign_blocks()
    return Extent(min(b.start for b in faces), max(b.end for b in faces), faces), sign


class Extent:
    def __init__(self, start, end, blocks):
        self.start, self.end, self.blocks = start, end, blocks
        self.morphs = [m for b in blocks for m in b.morphs]
        self.label = blocks[0].label if len(blocks) == 1 else None
        self.rule = blocks[0].rule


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
        assert list(names[:94]) == list(AZEE94)       # then the avatar's correctives (AU1+AU4, ...)
        assert all("+" in n for n in names[94:])
        assert all(len(p.targets) == len(names) for p in mesh.primitives)


def test_weights_before_during_and_after_the_face_block(compile_azee):
    face, sign = face_and_sign(FUNCTIONAL)
    out = compile_azee(FUNCTIONAL)
    track = out.track()
    timeline = compile_source(FUNCTIONAL, "u.azee", export=False).timeline
    assert face.start < sign.start and face.end >= sign.end - 1e-9
    before = track.weights(face.start - 0.2)
    after = track.weights(face.end + 0.2)
    assert all(v == 0 for v in before.values())
    assert all(v == 0 for v in after.values())
    for t in np.linspace(sign.start, sign.end, 7)[1:-1]:
        seen = track.weights(t)
        expected = timeline.weights(t)
        for morph, value in seen.items():
            assert value == pytest.approx(expected.get(morph, 0.0), abs=LINEAR_TOLERANCE), (t, morph)
        active = {m.morph for b in face.blocks if b.start < t < b.end for m in b.morphs}
        active |= {c.name for c in load_morphset().correctives if set(c.aus) <= active | {"AU15"}}
        assert {m for m, v in seen.items() if v > 1e-4} <= active | {"AU15"}


def test_a_static_rule_holds_its_apex_weights_mid_sign(compile_azee):
    face, sign = face_and_sign("no-worries(hot())")
    track = compile_azee("no-worries(hot())").track()
    mid = track.weights(0.5 * (sign.start + sign.end))
    for m in face.morphs:
        if m.weight > 0:
            assert mid[m.morph] >= m.weight - 1e-6
    assert mid["AU16"] == pytest.approx(0.5, abs=1e-6)
    assert all(track.weights(face.start - 0.1)[m] == 0 for m in AZEE94)
    assert all(track.weights(face.end + 0.1)[m] == 0 for m in AZEE94)


def test_three_js_plays_the_same_weights(compile_azee):
    face, sign = face_and_sign(FUNCTIONAL)
    out = compile_azee(FUNCTIONAL)
    times = [face.start - 0.2, face.start + 0.1, 0.5 * (sign.start + sign.end), face.end - 0.1, face.end + 0.2]
    seen = jsbridge.viewer_samples(out.path, times)
    track = out.track()
    compared = 0
    assert [s["time"] for s in seen["samples"]] == pytest.approx(times)
    for sample in seen["samples"]:
        for mesh in sample["meshes"]:
            expected = track.weights(sample["time"])
            for name, value in mesh["influences"].items():
                assert value == pytest.approx(expected[name], abs=1e-5), (sample["time"], name)
                compared += 1
    assert compared >= len(times) * len(AZEE94)       # every morph at every time, on each mesh


def test_onset_is_eased_not_linear(compile_azee):
    face, _ = face_and_sign("no-worries(hot())")
    track = compile_azee("no-worries(hot())").track()
    weight = {m.morph: m.weight for m in face.morphs}["lipBrollout" and "AU16"]
    onset = 0.25
    quarter = track.weights(face.start + onset / 4)["AU16"] / weight
    half = track.weights(face.start + onset / 2)["AU16"] / weight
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


def test_adaptive_linear_by_default_cubic_and_sampled_on_request(compile_azee):
    default = compile_azee(FUNCTIONAL, name="default")
    cubic = compile_azee(FUNCTIONAL, "--interpolation", "cubic", name="cubic")
    sampled = compile_azee(FUNCTIONAL, "--sample", "30", name="sampled")
    assert default.track().interpolation == "LINEAR"
    assert cubic.track().interpolation == "CUBICSPLINE"
    track = sampled.track()
    assert track.interpolation == "LINEAR"
    steps = set(round(float(x), 4) for x in (track.times[1:-1] - track.times[:-2]))
    assert all(abs(s * 30 - round(s * 30)) < 1e-2 for s in steps)
    # adaptive: keys close together where the weights bend, none across the holds
    gaps = np.diff(default.track().times)
    assert gaps.min() < 0.5 / 30 and gaps.max() > 0.3
    for out in (default, cubic, sampled):
        jsbridge.assert_valid(out.path)


def test_sample_and_cubic_are_exclusive(tmp_path):
    from conftest import cli
    src = tmp_path / "u.azee"
    src.write_text(FUNCTIONAL)
    code, err = cli("compile", src, "--interpolation", "cubic", "--sample", "30")
    assert code == 2 and "--sample" in err and "cubic" in err
    assert not src.with_suffix(".glb").exists()


def test_the_example_compiles_to_a_valid_file(tmp_path):
    from azeec.cli.app import main
    out = tmp_path / "bt.glb"
    assert main(["compile", str(ROOT / "examples" / "big-threatening.azee"), "-o", str(out)]) == 0
    vertical = tmp_path / "btv.glb"
    assert main(["compile", str(ROOT / "examples" / "big-threatening.vertical.azee"), "-o", str(vertical)]) == 0
    assert out.read_bytes() == vertical.read_bytes()
    jsbridge.assert_valid(out)


def test_clamping_warns_naming_the_rules(compile_azee, capsys):
    source = "no-worries(no-worries(hot()))"
    out = compile_azee(source)
    assert out.code == 0
    err = capsys.readouterr().err
    assert "warning[W201]: morph AU15 sums to 1.40" in err and "clamped to 1" in err
    assert err.count("no-worries (") >= 2
    face_blocks = compile_source(source, "u.azee", export=False).score.face_blocks()
    inner = max(face_blocks, key=lambda b: b.start)
    weights = out.weights(0.5 * (inner.start + inner.end))
    assert all(v <= 1.0 for v in weights.values())
    assert weights["AU15"] == pytest.approx(1.0)
    assert weights["AU16"] == pytest.approx(1.0)


def test_the_library_api_leaves_the_interpreter_alone():
    """compile_source is a library call: the collector (on or off, its thresholds, nothing
    frozen), the recursion limit and the thread stack size are as the caller left them."""
    import gc
    import sys
    import threading
    from azeec.base.diagnostics import CompileError
    source = "big-threatening(no-worries(hot()))\nwith-chaos(continuously(hot()))\n"
    before = (gc.get_threshold(), sys.getrecursionlimit(), threading.stack_size())
    gc.set_threshold(1234, 11, 12)
    try:
        for enabled in (True, False):
            (gc.enable if enabled else gc.disable)()
            assert compile_source(source, "u.azee").glb
            with pytest.raises(CompileError):
                compile_source("no-such-rule(hot())\n", "bad.azee")
            assert gc.isenabled() is enabled
            assert gc.get_threshold() == (1234, 11, 12) and gc.get_freeze_count() == 0
            assert (sys.getrecursionlimit(), threading.stack_size()) == before[1:]
    finally:
        gc.enable()
        gc.set_threshold(*before[0])


def test_a_compile_leaves_no_cycles_for_the_paused_collector():
    """The front ends (run_deep) pause the cyclic collector for a compile; that is only
    safe while a compile frees everything by reference counting, and it is resumed after."""
    import gc
    from azeec.base.limits import run_deep
    source = "big-threatening(no-worries(hot()))\nwith-chaos(continuously(hot()))\nwith-worry(takes-a-while(hot()))\n"
    compile_source(source, "warm.azee")                 # library, grammar and avatar caches
    gc.collect()
    seen = []

    def compile_paused():
        seen.append(gc.isenabled())
        return compile_source(source, "u.azee")
    for _ in range(3):
        result = run_deep(compile_paused)
        assert result.glb and seen[-1] is False and gc.isenabled()
        assert gc.get_freeze_count() == 0            # nothing left outside the collector's reach
    del result
    assert gc.collect() == 0
    gc.disable()
    try:
        run_deep(compile_paused)
        assert not gc.isenabled()                       # a caller's choice is kept
    finally:
        gc.enable()


def test_no_process_trick_is_reachable_from_the_library_api():
    """A fresh interpreter that compiles through azeec.compiler loads no module that ends
    the process, turns the collector off or resizes the stack: those are the command
    line's (azeec.cli.app.run) and the front ends' runner's (azeec.base.limits.run_deep)."""
    import subprocess
    import sys
    probe = ("import sys; from azeec.compiler import compile_source; compile_source('hot()\\n', 'u.azee'); "
             "print('\\n'.join(m.__file__ for n, m in sys.modules.items() if n.startswith('azeec')))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    files = done.stdout.split()
    assert any(f.endswith("compiler.py") for f in files) and len(files) > 20
    assert not any("/cli/" in f or "/view/" in f for f in files)
    tricks = {"os._exit", "gc.disable", "gc.freeze", "sys.setrecursionlimit", "threading.stack_size", "run_deep"}
    for path in files:
        tree = ast.parse(open(path, encoding="utf-8").read())
        own = {"run_deep", "collector_paused"} if path.endswith("limits.py") else set()   # defined there
        called = {ast.unparse(node.func) for top in tree.body if getattr(top, "name", None) not in own
                  for node in ast.walk(top) if isinstance(node, ast.Call)}
        assert not called & tricks, path


@pytest.mark.parametrize("name", ["multi-info-about-surprise", "with-worry", "multi-iraq-war"])
def test_stopping_after_schedule_reports_what_a_whole_compile_reports(name):
    """check and plot stop after schedule (keys=False): the diagnostics must be the same
    as a compile that places keys, and the score and curves too."""
    text = (ROOT / "examples" / f"{name}.azee").read_text()
    text += "big-threatening(hotx())\n"          # and a warning, so there is one to compare
    whole = compile_source(text, f"{name}.azee", export=False)
    lean = compile_source(text, f"{name}.azee", export=False, keys=False)
    assert lean.keyframes is None and lean.glb is None and whole.keyframes.count > 0
    assert [d.code for d in whole.diagnostics] == [d.code for d in lean.diagnostics]
    assert len(lean.diagnostics) >= 1
    assert [str(d) for d in whole.diagnostics] == [str(d) for d in lean.diagnostics]
    assert sorted(whole.timeline.curves) == sorted(lean.timeline.curves)
    assert whole.score.duration == lean.score.duration
    bare = compile_source(text, f"{name}.azee", export=False, keys=False, correctives=False)   # check's
    assert [str(d) for d in whole.diagnostics] == [str(d) for d in bare.diagnostics]
    corrective = set(whole.timeline.curves) - set(bare.timeline.curves)
    assert corrective and all(isinstance(whole.timeline.curves[c], CorrectiveCurve) for c in corrective)


@pytest.mark.parametrize("avatar", ["built-in", "multimesh"])
@pytest.mark.parametrize("cubic", [False, True], ids=["linear", "cubic"])
def test_weights_made_as_the_file_is_written_are_the_same_bytes(cubic, avatar, monkeypatch, tmp_path):
    """Past DEFER_ENTRIES (a long animation) the weights' arrays are made as the file is
    written: the same file, whatever the threshold, and each node's own weights (an avatar
    of several meshes: each node's pieces are made after every node's are counted)."""
    import sys
    import azeec.gltf.export as export
    from azeec.gltf.container import Deferred
    from conftest import ROOT
    sys.path.insert(0, str(ROOT / "tests" / "avatars"))
    import builders
    path = builders.arkit_multimesh(tmp_path / "multi.glb") if avatar == "multimesh" else None
    options = Options(interpolation="cubic" if cubic else "linear", avatar=path)
    text = "big-threatening(no-worries(hot()))\nwith-worry(hot())\ntoo-scared-to-look(hot())\n"
    eager = compile_source(text, "u.azee", options)
    monkeypatch.setattr(export, "DEFER_ENTRIES", 0)
    lean = compile_source(text, "u.azee", options, lean=True)
    deferred = sum(isinstance(p, Deferred) for p in lean.glb.pieces)
    assert deferred >= (6 if avatar == "multimesh" else 2)     # indices and values of each node
    assert len(lean.glb) == len(eager.glb) and bytes(lean.glb) == eager.glb


def test_a_lean_compile_lets_each_stage_go_and_writes_the_same_file(tmp_path, monkeypatch):
    """The command line's compile (lean): the syntax tree, the score and the curves are let go
    before the file is built, and the file, written piece by piece, is the plain compile's."""
    import sys
    import weakref

    import azeec.compiler as compiler
    from azeec.base.output import write_atomic
    from azeec.gltf.container import GlbFile
    text = "big-threatening(no-worries(hot()))\nwith-worry(hot())\n"
    full = compile_source(text, "u.azee")
    held, scores = {}, []
    schedule = compiler.schedule

    def watched(score, *args, **kwargs):
        timeline = schedule(score, *args, **kwargs)
        assert kwargs.get("motions_kept", True) or timeline.motions == ()   # lean: each motion let go
        scores.append(score)        # a Score takes no weak reference: its count of references tells
        held.update(timeline=weakref.ref(timeline), curve=weakref.ref(next(iter(timeline.curves.values()))))
        return timeline
    monkeypatch.setattr(compiler, "schedule", watched)
    alive_at_export = []

    def clock(stage):
        if stage == "export":
            alive = [k for k, ref in held.items() if ref() is not None]
            alive_at_export.append(sorted(alive + ["score"] * (sys.getrefcount(scores[0]) > 2)))
        return contextlib.nullcontext()
    lean = compile_source(text, "u.azee", clock=clock, lean=True)
    assert alive_at_export[-1] == []          # the file is built with none of them held
    assert (lean.module, lean.score, lean.timeline) == (None, None, None)
    assert lean.duration == full.score.duration and lean.keyframes.count == full.keyframes.count
    assert isinstance(lean.glb, GlbFile) and len(lean.glb.pieces) > 3
    assert len(lean.glb) == len(full.glb) and bytes(lean.glb) == full.glb
    write_atomic(tmp_path / "u.glb", lean.glb)
    assert (tmp_path / "u.glb").read_bytes() == full.glb
