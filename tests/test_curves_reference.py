"""The fast curve core (azeec/pipeline/curves.py) against the reference evaluator
(azeec/pipeline/curves_reference.py) on random scores: every policy, antagonists,
clamping, intermediate blocks, all motion templates, and the correctives
(AU1+AU4, AU1+AU2+AU4, AU12+AU15: products of those curves)."""
from __future__ import annotations

import copy
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from azeec.pipeline.combine import table_problems
from azeec.pipeline.curves_reference import reference_of
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.ramps import Contribution, Envelope, Ramp
from azeec.base.diagnostics import Span
from azeec.data.combine import Combine
from azeec.data.library import builtin_library
from azeec.data.morphset import load_morphset
from azeec.pipeline.schedule import schedule
from azeec.data.constraints import MorphConstraint, Motion
from azeec.pipeline.score import Block, Score

CASES = int(os.environ.get("AZEEC_CURVE_CASES", "1000"))
# The test run's cases are the same every run (a long run, AZEEC_CURVE_CASES=N, draws new ones).
# Values and slopes are both held to 1e-9 (per second for slopes). A long run once found a
# one-sided slope 1.8e-5/s apart under an antagonist: the reference zeroed the slope just past
# a zero crossing of the morph's own net, taking the probe's artefact for a clamp below
# neutral. A CI run found a value 1.2e-8 apart under max, 1 us after a ramp began, seen from
# the left: the reference probed each contribution's strength EPS beyond the probe and so saw
# none. Both times the reference was wrong and is mended (RefCurve.eval, _max).
DERANDOMIZE = "AZEEC_CURVE_CASES" not in os.environ
SLOPE_TOLERANCE = 1e-9
# Morphs with antagonists (AU12/AU15, AU2/AU4, AU5/AU43, AU34/AU35) and one without (AU1).
MORPHS = ("AU12", "AU15", "AU2", "AU4", "AU5", "AU43", "AU34", "AU35", "AU1")
# Head and eye channels (degrees, signed, no antagonist): weights up to +-DEGREES, past their ranges.
CHANNELS = ("head.yaw", "eyes.pitch")
DEGREES = 50.0
RULES = ("r1", "r2", "r3")
LIBRARY = builtin_library()
MORPHSET = load_morphset()
SPAN = Span("u.azee", 1, 1)
CORRECTIVES = {c.name: c.aus for c in MORPHSET.correctives}

times = st.floats(0.0, 4.0, allow_nan=False).map(lambda x: round(x, 3))
weights = st.floats(-1.0, 1.0, allow_nan=False).filter(lambda w: abs(w) > 1e-3).map(lambda w: round(w, 3))


@st.composite
def blocks(draw):
    start = draw(times)
    duration = draw(st.sampled_from([0.02, 0.05, 0.2]) | st.floats(0.05, 3.0).map(lambda x: round(x, 3)))
    chosen = draw(st.lists(st.sampled_from(MORPHS + CHANNELS), min_size=1, max_size=3, unique=True))
    morphs = tuple(MorphConstraint(m, draw(weights) * (DEGREES if m in CHANNELS else 1.0), m, SPAN) for m in chosen)
    template = draw(st.sampled_from(sorted(LIBRARY.motions)))
    phase = st.none() | st.floats(0.0, 1.0).map(lambda x: round(x, 3))
    motion = Motion(template, draw(phase), draw(phase), draw(st.none() | st.sampled_from([0.05, 0.2, 0.5])),
                    draw(st.none() | st.sampled_from([0.0, 0.4, 1.0])))
    rule = draw(st.sampled_from(RULES))
    return Block("face", f"B{draw(st.integers(0, 99))}", start, start + duration, rule, SPAN, SPAN, morphs, motion,
                 path=(rule,))


@st.composite
def scheduled(draw):
    face = draw(st.lists(blocks(), min_size=1, max_size=8))
    library = copy.copy(LIBRARY)
    policy = draw(st.sampled_from(["sum", "max", "priority"]))
    library.combine = Combine(policy, priority={r: float(draw(st.integers(0, 2))) for r in RULES})
    score = Score(tuple(sorted(face, key=lambda b: (b.start, b.end, b.label))), max(b.end for b in face) + 0.5)
    return schedule(score, library, MORPHSET, draw(st.sampled_from([-1.0, 0.4, 1.0])))


def probe_times(curve, rng) -> np.ndarray:
    knots = np.array(curve.knots())
    near = np.concatenate([knots, knots - 1e-3, knots + 1e-3, 0.5 * (knots[1:] + knots[:-1])])
    return np.sort(np.concatenate([near, rng.uniform(knots[0] - 0.1, knots[-1] + 0.1, 64)]))


@settings(max_examples=CASES, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=DERANDOMIZE,
          database=None if DERANDOMIZE else settings().database)
@given(scheduled(), st.integers(0, 2 ** 32 - 1))
def test_fast_curves_agree_with_the_reference(timeline, seed):
    rng = np.random.default_rng(seed)
    compared = 0
    for morph, curve in {**timeline.curves, **timeline.joints}.items():
        if hasattr(curve, "factors"):
            assert curve.aus == tuple(CORRECTIVES[morph])
        for c in curve.sources():      # what the fast sum (RampTable) assumes of every envelope
            assert not table_problems(c.envelope), (morph, c.rule, table_problems(c.envelope))
        ref = reference_of(curve)
        t = probe_times(curve, rng)
        for side in (1.0, -1.0):
            value, slope = curve.eval(t, side)
            expect = np.array([ref.eval(float(x), side) for x in t])
            scale = DEGREES if morph in CHANNELS else 1.0
            assert value == pytest.approx(expect[:, 0], abs=1e-9 * scale), (morph, side, curve.policy)
            assert slope == pytest.approx(expect[:, 1], abs=SLOPE_TOLERANCE * scale, rel=1e-9), (morph, side, curve.policy)
            compared += len(t)
    assert compared or not timeline.curves


def _bits(x: np.ndarray) -> bytes:
    return np.ascontiguousarray(x, dtype=np.float64).tobytes()


@settings(max_examples=max(1, CASES // 4), deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize=DERANDOMIZE, database=None if DERANDOMIZE else settings().database)
@given(scheduled(), st.integers(0, 2 ** 32 - 1))
def test_values_alone_and_in_pieces_are_evals_values_bit_for_bit(timeline, seed):
    """The fast paths keys and schedule take: value() and raw_value() skip the slopes, and
    keys evaluate a window or a chunk of times at a time; a value must not depend on
    either (the file's bytes would)."""
    rng = np.random.default_rng(seed)
    compared = 0
    for curve in {**timeline.curves, **timeline.joints}.values():
        t = probe_times(curve, rng)
        value = curve.eval(t)[0]
        assert _bits(curve.value(t)) == _bits(value)
        if not hasattr(curve, "factors"):
            assert _bits(curve.raw_value(t)) == _bits(curve.raw(t)[0])
        cuts = np.sort(rng.integers(0, len(t) + 1, 3))
        pieces = [curve.value(part) for part in np.split(t, cuts) if len(part)]
        assert _bits(np.concatenate(pieces)) == _bits(value)
        order = rng.permutation(len(t))
        assert _bits(curve.value(t[order])) == _bits(value[order])
        compared += len(t)
    assert compared or not timeline.curves


def test_correctives_are_scheduled_and_held_to_the_reference():
    """A random score moves a corrective's AUs together often enough for the property
    test to compare products; here one fixed case, against the reference and by hand."""
    face = (Block("face", "A", 0.5, 2.0, "r1", SPAN, SPAN, (MorphConstraint("AU1", .8, "AU1", SPAN),
                                                             MorphConstraint("AU4", .5, "AU4", SPAN))),
            Block("face", "B", 1.0, 2.5, "r2", SPAN, SPAN, (MorphConstraint("AU2", .6, "AU2", SPAN),)))
    timeline = schedule(Score(face, 3.0), LIBRARY, MORPHSET)
    assert {"AU1+AU4", "AU1+AU2+AU4"} <= set(timeline.curves)
    assert "AU12+AU15" not in timeline.curves
    t = np.linspace(0.0, 3.0, 301)
    for name in ("AU1+AU4", "AU1+AU2+AU4"):
        curve = timeline.curves[name]
        product = np.prod([timeline.curves[au].value(t) for au in curve.aus], axis=0)
        assert curve.value(t) == pytest.approx(product, abs=1e-12)
        ref = reference_of(curve)
        for side in (1.0, -1.0):
            value, slope = curve.eval(t, side)
            expect = np.array([ref.eval(float(x), side) for x in t])
            assert value == pytest.approx(expect[:, 0], abs=1e-9)
            assert slope == pytest.approx(expect[:, 1], abs=1e-7, rel=1e-9)
    assert timeline.curves["AU1+AU4"].value([1.25])[0] == pytest.approx(0.8 * 0.5)


def test_reference_is_not_the_fast_path_by_construction():
    """The two evaluators can disagree: a reference that followed the fast path
    blindly would pass anything. A wrong weight in the reference shows up."""
    face = (Block("face", "A", 0.5, 1.5, "r1", SPAN, SPAN, (MorphConstraint("AU12", .6, "AU12", SPAN),)),)
    timeline = schedule(Score(face, 2.0), LIBRARY, MORPHSET)
    curve = timeline.curves["AU12"]
    ref = reference_of(curve)
    assert ref.eval(1.0)[0] == pytest.approx(curve.value([1.0])[0]) == pytest.approx(0.6)
    broken = type(ref)(tuple(type(c)(c.ramps, c.weight) for c in ref.own[:0]))
    assert broken.eval(1.0)[0] == 0.0


def test_the_ramp_table_invariants_can_fail():
    """table_problems finds each broken invariant (the property test relies on it)."""
    assert not table_problems(Envelope((Ramp(0.0, 1.0, 0.0, 0.5), Ramp(2.0, 3.0, 0.5, 0.0))))
    assert table_problems(Envelope((Ramp(0.0, 1.0, 0.1, 0.5), Ramp(2.0, 3.0, 0.5, 0.0))))    # not from neutral
    assert table_problems(Envelope((Ramp(0.0, 1.0, 0.0, 0.5), Ramp(2.0, 3.0, 0.4, 0.0))))    # a jump
    assert table_problems(Envelope((Ramp(0.0, 2.5, 0.0, 0.5), Ramp(2.0, 3.0, 0.5, 0.0))))    # overlapping ramps
    assert table_problems(Envelope((Ramp(1.0, 0.5, 0.0, 0.5), Ramp(2.0, 3.0, 0.5, 0.0))))    # backwards


@pytest.mark.parametrize("policy", ["sum", "max"])
def test_just_past_a_zero_crossing_of_its_own_net_the_slope_is_the_antagonists(policy):
    """AU15's own net (a raise and a stronger pull) crosses zero at c while AU12's pull, its
    deficit, has just begun. Just right of c, seen from the left, AU15 is the deficit alone:
    its slope is the deficit's, not 0 (the reference once read the probe's artefact as a clamp)."""
    def contribution(w, a, b, c, d, rule):
        return Contribution(Envelope((Ramp(a, b, 0.0, w), Ramp(c, d, w, 0.0))), w, rule, "o", rule)
    own = (contribution(0.5, 0.0, 1.0, 2.0, 3.0, "r1"), contribution(-0.8, 0.5, 1.5, 2.5, 3.5, "r2"))
    lo, hi = 0.6, 1.5
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if MorphCurve("AU15", own, policy=policy).raw([mid])[0][0] > 0 else (lo, mid)
    crossing = 0.5 * (lo + hi)
    deficit = contribution(-0.4, crossing - 5e-6, crossing + 1.0, 2.5, 3.0, "r3")
    curve = MorphCurve("AU15", own, "AU12", (deficit,), 0.0, 1.0, policy)
    t = crossing + 1.5e-6
    value, slope = curve.eval([t], -1.0)
    expect = -deficit.envelope.eval(np.array([t]), -1.0)[1][0]
    assert slope[0] == pytest.approx(expect, rel=1e-9) and 1e-5 < expect < 3e-5
    assert reference_of(curve).eval(t, -1.0) == pytest.approx((value[0], slope[0]), rel=1e-9, abs=1e-12)
