"""Scheduling: motion templates, intermediate blocks, combination policies,
and the agreement between the scheduler's curves and what a viewer plays."""
from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jsbridge
from conftest import run_cli
from azeec.base.diagnostics import CompileError
from azeec.cli.app import main
from azeec.data.combine import Combine, read_combine
from azeec.data.library import builtin_library
from azeec.data.morphset import load_morphset
from azeec.data.motions import MotionTemplate, read_motions
from azeec.pipeline.bends import kinks
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.keys import TOLERANCE, cubic_keys, curve_keys
from azeec.pipeline.ramps import Contribution, Envelope, Ramp
from azeec.pipeline.schedule import Timeline
from azeec.compiler import Options, compile_source

# Two face blocks on AU12: B starts GAP seconds after A ends.
TWO_BLOCKS = "sync('A, key(1, cstr(morph('AU12, .6))), 'B, key(1, cstr(morph('AU12, .6))), 'start, 'A:end:{gap})"

def brow_rule(name: str, doc: str, weight: float, lead: float, lag: float) -> str:
    """A facial rule raising AU2 by `weight`, from `lead` s before its argument to `lag` s after."""
    return f"""
# {doc}
{name}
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
     'AU2
     {weight}
  'start/end
  'SIG:start:{-lead}
  'SIG:end:{lag}
"""


RULES = (brow_rule("brows-up", "lifts the brows, with priority in the tests", .7, .25, 0)
         + brow_rule("brows-little", "also lifts the brows, a little", .3, .5, .5))


def compiled(source: str, **options):
    return compile_source(source, "u.azee", Options(**options), export=False)


def weights_at(result, morph: str, times) -> np.ndarray:
    return result.timeline.curves[morph].value(np.asarray(times, dtype=float))


@pytest.fixture
def user_rules(tmp_path):
    path = tmp_path / "mine.azee"
    path.write_text(RULES)
    return path


def combine_file(tmp_path, text: str):
    path = tmp_path / "combine.toml"
    path.write_text(text)
    return path


# -- timing arithmetic -------------------------------------------------------

def test_default_envelope_onset_hold_offset():
    result = compiled(TWO_BLOCKS.format(gap=2.0), rest=0.5)
    a, b = result.score.face_blocks()
    assert (a.start, a.end) == (0.5, 1.5) and (b.start, b.end) == (3.5, 4.5)
    w = weights_at(result, "AU12", [a.start, a.start + 0.125, a.start + 0.25, 1.0, a.end - 0.25, a.end])
    assert w == pytest.approx([0.0, 0.3, 0.6, 0.6, 0.6, 0.0], abs=1e-9)


def test_onset_takes_at_most_its_share_of_a_short_block():
    result = compiled("sync('A, key(.5, cstr(morph('AU12, .6))))", rest=0.5)
    (a,) = result.score.face_blocks()
    # 40 % of 0.5 s = 0.2 s < the template's 0.25 s
    assert weights_at(result, "AU12", [a.start + 0.2])[0] == pytest.approx(0.6)
    assert weights_at(result, "AU12", [a.start + 0.1])[0] == pytest.approx(0.3)


def test_key_options_override_the_template():
    result = compiled("sync('A, key(2, 'onset, .5, 'offset, 1, cstr(morph('AU12, .6))))", rest=0.5)
    t0 = 0.5
    w = weights_at(result, "AU12", [t0 + 0.25, t0 + 0.5, t0 + 1.0, t0 + 1.5, t0 + 2.0])
    assert w == pytest.approx([0.3, 0.6, 0.6, 0.3, 0.0], abs=1e-9)


def test_short_gap_is_bridged_apex_to_apex():
    result = compiled(TWO_BLOCKS.format(gap=0.3), rest=0.5)
    a, b = result.score.face_blocks()
    assert result.timeline.links == (("A", "B"),)
    t = np.linspace(a.start + 0.25, b.end - 0.25, 200)
    assert weights_at(result, "AU12", t) == pytest.approx(0.6, abs=1e-9)   # same apex: it just holds


def test_linked_transition_is_eased_between_different_apexes():
    source = ("sync('A, key(1, cstr(morph('AU12, .2))), "
              "'B, key(1, cstr(morph('AU12, .8))), 'start, 'A:end:.2)")
    result = compiled(source, rest=0.5)
    a, b = result.score.face_blocks()
    t0, t1 = a.end - 0.25, b.start + 0.25          # A's apex end -> B's apex start
    w = weights_at(result, "AU12", [t0, 0.5 * (t0 + t1), t1])
    assert w == pytest.approx([0.2, 0.5, 0.8], abs=1e-6)
    span = np.linspace(t0, t1, 101)
    assert np.all(np.diff(weights_at(result, "AU12", span)) >= -1e-12)   # no dip to neutral
    quarter = weights_at(result, "AU12", [t0 + 0.25 * (t1 - t0)])[0]
    assert quarter == pytest.approx(0.2 + 0.6 * 0.15625, abs=1e-6)       # smoothstep, not linear


def test_long_gap_relaxes_to_neutral():
    result = compiled(TWO_BLOCKS.format(gap=0.6), rest=0.5)
    a, b = result.score.face_blocks()
    assert result.timeline.links == ()
    assert weights_at(result, "AU12", [0.5 * (a.end + b.start)])[0] == 0.0


def test_gap_threshold_is_configurable():
    assert compiled(TWO_BLOCKS.format(gap=0.6), link_gap=0.7).timeline.links == (("A", "B"),)
    assert compiled(TWO_BLOCKS.format(gap=0.3), link_gap=0.2).timeline.links == ()


# -- motion templates --------------------------------------------------------

def test_sine_ease_follows_the_cosine():
    result = compiled("sync('A, key(2, 'motion, 'sine, cstr(morph('AU12, 1))))", rest=0.5)
    quarter = weights_at(result, "AU12", [0.5 + 0.25 / 4])[0]
    assert quarter == pytest.approx(0.5 - 0.5 * math.cos(math.pi / 4), abs=1e-9)


def test_bell_peaks_at_the_middle_without_hold():
    result = compiled("sync('A, key(2, 'motion, 'bell, cstr(morph('AU12, .8))))", rest=0.5)
    t = np.linspace(0.5, 2.5, 401)
    w = weights_at(result, "AU12", t)
    assert t[np.argmax(w)] == pytest.approx(1.5, abs=0.01)
    assert w.max() == pytest.approx(0.8)
    assert np.sum(w > 0.8 - 1e-6) <= 3


def test_oscillate_swings_during_the_hold():
    result = compiled("sync('A, key(3, 'motion, 'oscillate, cstr(morph('AU34, .8))))", rest=0.5)
    t = np.linspace(0.5 + 0.4, 3.5 - 0.4, 500)
    w = weights_at(result, "AU34", t)
    assert w.max() == pytest.approx(0.8, abs=1e-3) and w.min() == pytest.approx(0.8 * 0.6, abs=1e-3)
    turning = np.sum(np.diff(np.sign(np.diff(w))) != 0)
    assert turning >= 6


def test_alternate_takes_turns():
    result = compiled("sync('A, key(3, 'motion, 'alternate, cstr(morph('AU43_L, 1), morph('AU43_R, 1))))",
                      rest=0.5)
    t = np.linspace(0.5, 3.5, 600)
    left, right = weights_at(result, "AU43_L", t), weights_at(result, "AU43_R", t)
    assert np.all(left + right <= 1 + 1e-9)
    switches = np.sum(np.diff((left > right).astype(int)) != 0)
    assert switches >= 3
    assert left.max() == pytest.approx(1.0) and right.max() == pytest.approx(1.0)


# -- combination policies ----------------------------------------------------

def test_sum_and_clamp_is_the_default(user_rules):
    result = compiled("brows-up(brows-little(hot()))", rules=(user_rules,))
    (sign,) = result.score.sign_blocks()
    mid = 0.5 * (sign.start + sign.end)
    assert weights_at(result, "AU2", [mid])[0] == pytest.approx(1.0)      # .7 + .3, exactly full
    assert not [d for d in result.diagnostics if d.code == "W201"]


def test_sum_that_exceeds_one_is_clamped_with_a_warning(user_rules):
    result = compiled("brows-up(brows-up(hot()))", rules=(user_rules,))
    (sign,) = result.score.sign_blocks()
    assert weights_at(result, "AU2", [0.5 * (sign.start + sign.end)])[0] == 1.0
    (clamp,) = [d for d in result.diagnostics if d.code == "W201"]
    assert "AU2 sums to 1.40" in clamp.message and clamp.message.count("brows-up (u.azee:1:") == 2


def test_max_policy(user_rules, tmp_path):
    policy = combine_file(tmp_path, 'default = "sum"\n[group.brows]\npolicy = "max"\nmorphs = ["AU2"]\n')
    result = compiled("brows-little(brows-up(hot()))", rules=(user_rules,), combine=policy)
    (sign,) = result.score.sign_blocks()
    mid = 0.5 * (sign.start + sign.end)
    assert weights_at(result, "AU2", [mid])[0] == pytest.approx(0.7)
    faces = {b.rule: b for b in result.score.face_blocks()}
    early = faces["brows-little"].start + 0.25      # only the little one has risen
    assert weights_at(result, "AU2", [early])[0] == pytest.approx(0.3)
    overrides = [d for d in result.diagnostics if d.code == "W202"]
    assert overrides and "brows-up" in overrides[0].message and "brows-little" in overrides[0].message
    assert not [d for d in result.diagnostics if d.code == "W201"]


def test_priority_policy_masks_the_lower_rule(user_rules, tmp_path):
    policy = combine_file(tmp_path, 'default = "priority"\n[priority]\nbrows-up = 2\n')
    result = compiled("brows-little(brows-up(hot()))", rules=(user_rules,), combine=policy)
    faces = {b.rule: b for b in result.score.face_blocks()}
    up = faces["brows-up"]
    mid = 0.5 * (up.start + up.end)
    assert weights_at(result, "AU2", [mid])[0] == pytest.approx(0.7)          # the higher rule alone
    assert weights_at(result, "AU2", [faces["brows-little"].start + 0.25])[0] == pytest.approx(0.3)
    halfway = up.start + 0.125                                                  # higher rule half in
    assert weights_at(result, "AU2", [halfway])[0] == pytest.approx(0.7 * 0.5 + 0.3 * 0.5, abs=1e-6)
    overrides = [d for d in result.diagnostics if d.code == "W202"]
    assert overrides and "priority 2 over 0" in overrides[0].message


def test_bad_combine_file_is_a_diagnostic(tmp_path):
    policy = combine_file(tmp_path, 'default = "average"\n')
    with pytest.raises(CompileError) as caught:
        compiled("no-worries(hot())", combine=policy)
    assert caught.value.diagnostics[0].code == "E404"


# -- the file matches the curves -------------------------------------------

SOURCE = "big-threatening(hot())\nwith-worry(takes-a-while(hot()))\n"


def worst_difference(seen: dict, timeline, times) -> float:
    """The largest gap between three.js's morph influences and the scheduled weights; every
    time asked for must come back with every morph of the set (a viewer returning nothing
    fails here, not silently)."""
    worst, compared = 0.0, 0
    assert [s["time"] for s in seen["samples"]] == pytest.approx(times)
    for sample in seen["samples"]:
        expected = timeline.weights(sample["time"])
        for mesh in sample["meshes"]:
            for name, value in mesh["influences"].items():
                worst = max(worst, abs(value - expected.get(name, 0.0)))
                compared += 1
    assert compared >= len(times) * len(load_morphset().ids) > 0
    return worst


@pytest.mark.parametrize("interpolation", ["linear", "cubic"])
def test_the_file_matches_the_curves_in_three_js(tmp_path, interpolation):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    out = tmp_path / "u.glb"
    assert main(["compile", str(src), "-o", str(out), "--interpolation", interpolation]) == 0
    jsbridge.assert_valid(out)
    result = compile_source(SOURCE, str(src), export=False)
    times = list(np.round(np.linspace(0.01, result.score.duration - 0.01, 60), 4))
    seen = jsbridge.viewer_samples(out, times)
    assert worst_difference(seen, result.timeline, times) < 1e-3


def test_linear_file_matches_the_curves_at_its_samples_in_three_js(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    out = tmp_path / "u.glb"
    assert main(["compile", str(src), "-o", str(out), "--sample", "30"]) == 0
    jsbridge.assert_valid(out)
    result = compile_source(SOURCE, str(src), Options(sample_fps=30), export=False)
    frames = [k / 30 for k in range(int(result.score.duration * 30))]
    seen = jsbridge.viewer_samples(out, frames[1:-1:3])
    assert worst_difference(seen, result.timeline, frames[1:-1:3]) < 1e-3


def test_flat_stretches_carry_no_keys():
    cubic = compiled(TWO_BLOCKS.format(gap=2.0), rest=3.0, interpolation="cubic").keyframes
    # two blocks of 4 knots each, plus the two ends of the animation
    assert cubic.count == 10
    adaptive = compiled(TWO_BLOCKS.format(gap=2.0), rest=3.0).keyframes
    times = adaptive.times.astype(float)
    knots = compiled(TWO_BLOCKS.format(gap=2.0), rest=3.0).timeline.curves["AU12"].knots()
    # every key but the two ends lies on a ramp: none on the rests, the holds or the gap
    ramps = list(zip(knots[0::2], knots[1::2]))
    assert len(ramps) == 4
    inner = times[1:-1]
    assert all(any(a - 1e-6 <= t <= b + 1e-6 for a, b in ramps) for t in inner)
    assert np.diff(times).max() > 2.0
    linear = compiled(TWO_BLOCKS.format(gap=2.0), rest=3.0, sample_fps=30).keyframes
    steps = np.diff(linear.times)
    assert linear.count < 0.5 * (linear.times[-1] * 30)
    assert steps.max() > 1.5      # the long rests and holds are single segments


# -- traceability and plot ---------------------------------------------------

def test_emit_score_traces_every_key_to_its_rule(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("no-worries(hot())\n")
    score = tmp_path / "score.json"
    assert main(["compile", str(src), "-o", str(tmp_path / "u.glb"), "--emit-score", str(score)]) == 0
    doc = json.loads(score.read_text())
    (mouth,) = [b for b in doc["blocks"] if b["kind"] == "face"]
    assert mouth["rule"] == "no-worries" and mouth["origin"] == f"{src}:1:1"
    assert mouth["defined_at"].startswith("templates/no-worries.azee:")
    assert {m["written"] for m in mouth["morphs"]} >= {"smile", "jawdrop"}
    au15 = doc["morphs"]["AU15"]
    rules = {s["rule"] for s in au15["sources"]}
    assert rules == {"no-worries"} and any(s.get("via_antagonist") for s in au15["sources"])
    apex = [k for k in au15["keys"] if k["value"] == pytest.approx(0.7)]
    assert apex and all(k["from"] for k in apex)
    assert json.loads(score.read_text()) == doc


def test_plot_draws_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(hot())\n")
    out = tmp_path / "curves.png"
    done = run_cli("plot", str(src), "-o", str(out))
    assert done.returncode == 0, done.stderr
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


# -- edge cases found in review ----------------------------------------------

def test_max_policy_keeps_overlapping_negative_weights():
    # AU43 (eye closure) is under max; AU5 -.5 goes to it as the antagonist
    one = compiled("sync('A, key(2, cstr(morph('AU5, -.5))))")
    two = compiled("sync('A, key(2, cstr(morph('AU5, -.5))), 'B, key(2, cstr(morph('AU5, -.5))), 'start, 'A:start:1)")
    assert weights_at(one, "AU43", [1.5])[0] == pytest.approx(0.5)
    assert weights_at(two, "AU43", [1.5, 2.0, 3.0]) == pytest.approx([0.5, 0.5, 0.5])


def test_phases_never_jump():
    result = compiled("sync('A, key(1, 'onset, 0, 'offset, 0, cstr(morph('AU12, .6))))", rest=0.5)
    w = weights_at(result, "AU12", [0.5, 0.5 + 1 / 120, 0.5 + 1 / 60, 1.0])
    assert w[0] == 0 and 0 < w[1] < 0.6 and w[2] == pytest.approx(0.6) and w[3] == pytest.approx(0.6)


def test_a_block_too_short_to_show_is_reported():
    result = compiled("sync('A, key(.001, cstr(morph('AU12, .5))))")
    assert "AU12" not in result.timeline.curves
    assert [d.code for d in result.diagnostics] == ["W203"]


def test_utterances_are_never_linked_across_the_rest():
    result = compiled("no-worries(hot())\nno-worries(hot())\n", rest=0.3)
    assert result.timeline.links == ()
    a, b = sorted(result.score.face_blocks(), key=lambda blk: blk.start)
    assert weights_at(result, "AU15", [0.5 * (a.end + b.start)])[0] == 0.0


def test_negative_weight_without_antagonist_warns():
    result = compiled("sync('A, key(1, cstr(morph('AU9, -.4))))")
    assert "AU9" not in result.timeline.curves
    (warning,) = result.diagnostics
    assert warning.code == "W201" and "AU9 sums to -0.40" in warning.message


def test_tiny_period_is_refused():
    with pytest.raises(CompileError) as caught:
        compiled("sync('A, key(1, 'motion, 'oscillate, 'period, 1e-9, cstr(morph('AU34, .5))))")
    assert caught.value.diagnostics[0].code == "E109"


@pytest.mark.parametrize("text, needle", [
    ('[group.g]\npolicy = "max"\nmorphs = [["AU43"]]\n', "is not a morph"),
    ('[group.g]\npolicy = "max"\nmorphs = ["AU99"]\n', "AU99"),
    ('[priority]\nno-worrie = 1\n', "did you mean no-worries"),
    ('[priority]\nno-worries = nan\n', "finite"),
])
def test_combine_file_mistakes_are_diagnosed(tmp_path, text, needle):
    with pytest.raises(CompileError) as caught:
        compiled("no-worries(hot())", combine=combine_file(tmp_path, text))
    (d,) = caught.value.diagnostics
    assert d.code == "E404" and needle in (d.message + " " + (d.hint or ""))


def test_combine_file_accepts_aliases():
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "c.toml"
        path.write_text('[group.g]\npolicy = "max"\nmorphs = ["smile"]\n')
        result = compiled("no-worries(hot())", combine=path)
    assert result.timeline.curves["AU15"].policy == "sum"


@pytest.mark.parametrize("source, needle", [
    ("sync('A, key(1, 'onset, .1, 'onset, .2, cstr(morph('AU12, .5))))", "'onset is given twice"),
    ("sync('S, hot(), 'A, key(1, cstr(morph('AU12, .5))), 'start, 'S:start, 'start, 'S:end)", "timed twice"),
])
def test_a_timing_given_twice_is_an_error(source, needle):
    with pytest.raises(CompileError) as caught:
        compiled(source)
    assert caught.value.diagnostics[0].code == "E109" and needle in caught.value.diagnostics[0].message


# -- key fitting ---------------------------------------------------------------

def test_cubic_eases_are_keyed_at_their_knots_only():
    curve = compiled(TWO_BLOCKS.format(gap=2.0), rest=1.0).timeline.curves["AU12"]
    keys = curve_keys(curve)
    knots = np.unique(np.asarray(curve.knots(), dtype=np.float32).astype(float))
    assert np.array_equal(keys.times, knots)
    t = np.linspace(knots[0], knots[-1], 2001)
    value, slope = keys.at(t)
    assert np.max(np.abs(value - curve.value(t))) < 1e-9      # a smoothstep is a cubic: stored exactly
    assert np.max(np.abs(slope - curve.eval(t)[1])) < 1e-6


def test_sine_eases_are_subdivided_to_the_tolerance():
    source = "sync('A, key(2, 'motion, 'sine, cstr(morph('AU12, .8))))"
    curve = compiled(source).timeline.curves["AU12"]
    keys = curve_keys(curve)
    assert len(keys.times) > len(set(curve.knots())) + 4
    t = np.linspace(keys.times[0], keys.times[-1], 4001)
    error = np.max(np.abs(keys.at(t)[0] - curve.value(t)))
    assert 1e-6 < error <= TOLERANCE


def test_keys_shared_with_other_morphs_leave_each_curve_unchanged(compile_azee):
    """All morphs of a node share one sampler, so every curve gets keys at the others'
    times; those keys split its own segments without changing them."""
    out = compile_azee(SOURCE, "--interpolation", "cubic")
    track = out.track()
    timeline = compile_source(SOURCE, "u.azee", export=False).timeline
    own = {m: curve_keys(c) for m, c in timeline.curves.items()}
    shared = np.unique(np.concatenate([k.times for k in own.values()]))
    assert len(shared) > max(len(k.times) for k in own.values())
    for keys in own.values():       # the shared-axis shortcut finds the same segments
        fast = keys.at(shared, np.searchsorted(shared, keys.times))
        assert all(np.array_equal(a, b) for a, b in zip(fast, keys.at(shared)))
    t = np.linspace(0.0, timeline.duration, 1500)
    seen = [track.weights(x) for x in t]
    for morph, keys in own.items():
        file = np.array([w.get(morph, 0.0) for w in seen])
        assert np.max(np.abs(file - keys.at(t)[0])) < 1e-6, morph       # float32 storage only
        assert np.max(np.abs(file - timeline.curves[morph].value(t))) < 2e-4, morph


@pytest.mark.parametrize("case", ["clamp", "max", "antagonist"])
def test_keys_follow_bends_between_knots(case, user_rules, tmp_path):
    """Where a sum reaches the clamp, a net weight crosses zero, or (max) one rule
    overtakes another, the curve bends between knots: that bend is found and keyed."""
    if case == "clamp":
        result, morph = compiled("brows-up(brows-up(hot()))", rules=(user_rules,)), "AU2"
    elif case == "max":
        policy = combine_file(tmp_path, '[group.brows]\npolicy = "max"\nmorphs = ["AU2"]\n')
        result, morph = compiled("brows-little(brows-up(hot()))", rules=(user_rules,), combine=policy), "AU2"
    else:
        source = "sync('A, key(2, cstr(morph('AU12, .6))), 'B, key(2, cstr(morph('AU12, -.9))), 'start, 'A:end:-1)"
        result, morph = compiled(source), "AU12"
    curve = result.timeline.curves[morph]
    knots = curve.knots()
    bends = kinks(curve, knots)
    assert bends and all(knots[0] < b < knots[-1] for b in bends)
    keys = curve_keys(curve)
    assert all(np.min(np.abs(keys.times - b)) < 1e-6 for b in bends)
    t = np.linspace(knots[0], knots[-1], 6001)
    assert np.max(np.abs(keys.at(t)[0] - curve.value(t))) <= 1.5 * TOLERANCE


def test_a_curve_rests_before_its_first_key_even_after_a_step():
    """A curve that starts with a step holds its resting value, not the step's, at the
    keys other curves put before it."""

    def contribution(ramps, weight):
        return Contribution(Envelope(tuple(Ramp(*r) for r in ramps)), weight, "r", "o", "b")
    early = MorphCurve("AU1", (contribution([(1.0, 1.5, 0, 1), (1.5, 2.0, 1, 0)], 1.0),))
    step = MorphCurve("AU2", (contribution([(3.0, 3.0, 0, 0.8), (3.0, 3.5, 0.8, 0)], 0.8),))
    keys = cubic_keys(Timeline(5.0, {"AU1": early, "AU2": step}))
    row = keys.values[keys.morphs.index("AU2")]
    assert keys.times[np.argmax(row)] == 3.0 and row.max() == pytest.approx(0.8)
    assert np.all(row[keys.times < 3.0] == 0.0)


def test_tangents_carry_no_rounding_noise():
    """Slopes of a few 1e-16 are rounding, not motion: stored as 0 so flat stretches stay flat."""
    ramps = (Ramp(0.2, 1.06, 0, -0.97, "quintic"), Ramp(1.12, 2.01, -0.97, 0, "quintic"))
    curve = MorphCurve("AU43", (Contribution(Envelope(ramps), -0.97, "r", "o", "b"),), policy="max")
    keys = curve_keys(curve)
    for m in (keys.in_tangents, keys.out_tangents):
        assert np.all((m == 0) | (np.abs(m) >= 1e-12))


def test_motion_templates_are_read_once_into_types_with_one_set_of_defaults():
    """A template's missing keys take MotionTemplate's defaults (the onset is 0.25 s for every
    kind); a table or key the reader does not know is an error, not passed over."""
    motions = read_motions("[motion.x]\nkind = 'alternate'\nperiod = 1\n", "templates/motion.toml")
    assert motions["x"] == MotionTemplate(kind="alternate", period=1.0)
    assert (motions["x"].onset, motions["x"].offset, motions["x"].max_share, motions["x"].link) == (0.25, 0.25, 0.4, True)
    assert builtin_library().motions["alternate"].onset == 0.15        # the shipped file gives its own
    for text, key, line in (("[settings]\nlink_gap = 0.4\n", "settings", 1), ("[motion.x]\nonsett = 0.2\n", "onsett", 2)):
        with pytest.raises(CompileError) as info:
            read_motions(text, "templates/motion.toml")
        (problem,) = info.value.diagnostics
        assert problem.code == "E405" and f"unknown key '{key}'" in problem.message, problem.message
        assert problem.span.line == line


def test_combination_policies_are_read_into_a_type():
    combine = read_combine('default = "max"\n[group.g]\npolicy = "priority"\nmorphs = ["AU12"]\n'
                           '[priority]\nr1 = 2\n', "c.toml", {"r1": None})
    assert combine == Combine("max", {"AU12": "priority"}, {"AU12": "g"}, {"r1": 2.0})
    assert (combine.policy("AU12"), combine.policy("AU4")) == ("priority", "max")
    assert (combine.priority_of("r1"), combine.priority_of("r2")) == (2.0, 0.0)
    assert Combine().policy("AU12") == "sum"


def reference_clamp_warnings(curve):
    """clamp_warnings as first written: the raw sum on every sample, every source's span
    checked one by one (the fast one evaluates only where the weights under way can pass
    a bound)."""
    from azeec.base.diagnostics import codes as diag
    from azeec.pipeline.schedule import DEFAULT_COMBINE, _names, _samples, _stretches
    if not curve.may_leave_range():
        return []
    t = _samples(curve)
    raw, _ = curve.raw(t)
    out = (raw > curve.high + 1e-9) | (raw < curve.low - 1e-9)
    found = []
    for i, j in _stretches(out):
        excess = np.where(raw[i:j + 1] > curve.high, raw[i:j + 1] - curve.high, curve.low - raw[i:j + 1])
        worst = i + int(np.argmax(excess))
        at = float(t[worst])
        bound = curve.high if raw[worst] > curve.high else curve.low
        active = [c for c in curve.sources() if c.envelope.start <= at <= c.envelope.end]
        found.append(diag.clamped(active[0].span if active else None, morph=curve.morph, raw=raw[worst], at=at,
                                  bound=bound, start=t[i], end=t[j], rules=_names(active),
                                  combine_file=DEFAULT_COMBINE))
    return found


@pytest.mark.parametrize("seed", range(150))
def test_clamp_warnings_are_those_of_every_sample(seed):
    from randomcurves import random_timeline
    from azeec.pipeline.schedule import clamp_warnings
    for curve in random_timeline(seed).curves.values():
        assert clamp_warnings(curve) == reference_clamp_warnings(curve)


def test_random_curves_do_clamp():
    """The property test above compares warnings, not only their absence."""
    from randomcurves import random_timeline
    warned = sum(len(reference_clamp_warnings(c)) for seed in range(150) for c in random_timeline(seed).curves.values())
    assert warned >= 100


@settings(max_examples=2000, deadline=None, derandomize=True, database=None)
@given(st.floats(allow_nan=False) | st.integers(-2 ** 30, 2 ** 30).map(lambda n: n / 2 ** 25 + 2 ** -50))
def test_f32_rounds_times_as_numpy_does(t):
    """motion.f32 packs with struct for speed; the file's times are numpy's float32."""
    from azeec.pipeline.motion import f32
    with np.errstate(over="ignore"):
        assert f32(t) == float(np.float32(t))


@pytest.mark.parametrize("example", ["multi-info-about-surprise", "with-chaos", "too-scared-to-look"])
def test_ever_above_is_the_same_whatever_the_chunks(example):
    """schedule._ever_above's chunks (doubling from `chunk` up to `most` intervals) change
    only how much it looks at once, not its answer: the samples looked at are the same."""
    from azeec.compiler import compile_source
    from azeec.pipeline.corrective import CorrectiveCurve
    from azeec.pipeline.schedule import _ever_above
    root = Path(__file__).resolve().parent.parent
    path = root / "examples" / f"{example}.azee"
    curves = compile_source(path.read_text(), str(path), export=False, keys=False).timeline.curves
    pairs = [(a, b) for a in curves.values() for b in curves.values()
             if isinstance(a, MorphCurve) and isinstance(b, MorphCurve) and a.morph < b.morph]
    answers = set()
    for a, b in pairs[:40]:
        curve = CorrectiveCurve(f"{a.morph}+{b.morph}", (a, b))
        for level in (1e-9, 0.05, 0.5):
            want = _ever_above(curve, level, chunk=1 << 30)
            answers.add(want)
            for chunk, most in ((1, 1), (1, 4), (3, 1 << 14), (256, 1 << 14)):
                assert _ever_above(curve, level, chunk, most) == want
    assert answers == {True, False}
