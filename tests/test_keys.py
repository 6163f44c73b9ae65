"""The default keys: adaptive LINEAR keys stay within LINEAR_TOLERANCE of the scheduled
curves everywhere, with few keys, shared by all morphs.

The check is deliberately plain: the file's weights (np.interp over the float32 keys, or the
.glb read back) against curve.value on a dense grid that also holds many points inside every
segment. It knows nothing of how linear_keys bounds its segments.
"""
from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from azeec.dev.inspect import read_glb, weight_tracks
from azeec.compiler import Options, compile_source
from azeec.pipeline.bends import kinks
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.ramps import Contribution, Envelope, Ramp
from azeec.pipeline.keys import LINEAR_TOLERANCE, linear_keys
from azeec.pipeline.schedule import Timeline
from conftest import ROOT
from randomcurves import random_timeline

F32 = np.float32
# `make fuzz` sets AZEEC_FUZZ_EXAMPLES for a long, random run; the suite's own run is fixed
LONG = "AZEEC_FUZZ_EXAMPLES" in os.environ
EXAMPLES = int(os.environ.get("AZEEC_FUZZ_EXAMPLES", "150"))


def examples(n: int):
    return settings(max_examples=EXAMPLES if LONG else n, deadline=None, derandomize=not LONG, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def dense_times(times: np.ndarray, duration: float, per_segment: int = 24) -> np.ndarray:
    t = times.astype(float)
    inside = (t[:-1, None] + np.diff(t)[:, None] * np.linspace(0.0, 1.0, per_segment + 1)[None, 1:-1]).reshape(-1)
    return np.sort(np.concatenate([np.linspace(0.0, duration, 4001), inside, t]))


def worst_error(timeline: Timeline, keys) -> float:
    """The largest gap, over every morph, between the LINEAR keys as a player plays them and the curve."""
    t = dense_times(keys.times, timeline.duration)
    worst = 0.0
    for j, morph in enumerate(keys.morphs):
        played = np.interp(t, keys.times.astype(float), keys.values[j].astype(float))
        worst = max(worst, float(np.max(np.abs(played - timeline.curves[morph].value(t)))))
    return worst


# `make fuzz` (AZEEC_FUZZ_EXAMPLES) draws that many seeds at random; the suite's own run is fixed
SEEDS = (np.random.default_rng().integers(2**32, size=EXAMPLES).tolist() if LONG else range(150))


@pytest.mark.parametrize("seed", SEEDS)
def test_adaptive_keys_stay_within_tolerance_of_random_curves(seed):
    timeline = random_timeline(seed)
    keys = linear_keys(timeline)
    assert keys.interpolation == "LINEAR"
    assert np.all(np.diff(keys.times) > 0) and keys.times.dtype == F32
    assert worst_error(timeline, keys) <= LINEAR_TOLERANCE


def test_a_lead_passed_on_through_three_contributions_gets_both_kinks():
    """Under max, three contributions nearly level at once: the first leads, then the
    second for 0.3 ms, then the third. The grid sees only the first and the third; their
    crossing is no kink of the curve (the second leads there): the two handovers are."""
    def contribution(*ramps):
        envelope = Envelope(tuple(Ramp(*r) for r in ramps))
        return Contribution(envelope, max(abs(r[3]) for r in ramps), "r", "o", "b")
    own = (contribution((0.3215425641390057, 1.0715425641390057, 0.0, 1.0625, "linear"),
                        (1.0715425641390057, 2.5715425641390057, 1.0625, 0.0, "linear")),
           contribution((0.3255549287878565, 0.3450861787878565, 0.0, 1.0, "cubic"),
                        (0.3450861787878565, 0.8450861787878565, 1.0, 0.0, "cubic")),
           contribution((0.251953125, 0.814453125, 0.0, 0.15625, "sine"),
                        (0.814453125, 1.314453125, 0.15625, 0.0, "sine")))
    curve = MorphCurve("M", own, policy="max")
    near = [k for k in kinks(curve, curve.knots()) if 0.326 < k < 0.327]
    assert len(near) == 2
    for k in near:        # two contributions lead together there, above the third
        values = sorted(float(c.envelope.eval(np.array([k]))[0][0]) for c in own)
        assert values[2] - values[1] < 1e-8 < values[1] - values[0]
    timeline = Timeline(2.6, {"M": curve})
    assert worst_error(timeline, linear_keys(timeline)) <= LINEAR_TOLERANCE


FACIAL = ("big-threatening", "no-worries", "with-chaos", "with-worry", "takes-a-while", "continuously",
          "decidedly", "peacefully", "with-surprise", "too-scared-to-look", "uneasy-awkward")


@st.composite
def utterances(draw):
    """Random nestings of facial rules over a sign, one to three utterances."""
    lines = []
    for _ in range(draw(st.integers(1, 3))):
        text = "hot()"
        for rule in draw(st.lists(st.sampled_from(FACIAL), min_size=1, max_size=3)):
            text = f"{rule}({text})"
        lines.append(text)
    return "\n".join(lines) + "\n"


@examples(25)
@given(utterances(), st.sampled_from([0.0, 0.4]))
def test_the_written_file_stays_within_tolerance_on_random_scores(source, link_gap):
    """What a player reads from the .glb (every target of the avatar), against the scheduler."""
    result = compile_source(source, "u.azee", Options(link_gap=link_gap))
    doc, blob = read_glb(result.glb)
    (track,) = weight_tracks(doc, blob)
    assert track.interpolation == "LINEAR"
    timeline = result.timeline
    t = dense_times(track.times, timeline.duration, per_segment=8)
    compared = 0
    for j, name in enumerate(track.names):
        curve = timeline.curves.get(name)
        expected = curve.value(t) if curve is not None else np.zeros_like(t)
        played = np.interp(t, track.times, track.output[:, j])
        assert np.max(np.abs(played - expected)) <= LINEAR_TOLERANCE, name
        compared += curve is not None
    assert compared == len(timeline.curves) > 0


def greedy_count(timeline: Timeline, tolerance: float = LINEAR_TOLERANCE) -> int:
    """A plain reference: from each key, the farthest next key (to 1e-6 s) whose chords stay
    within tolerance of every curve on 400 points, keys on every knot and kink."""
    curves = list(timeline.curves.values())
    edges = sorted({0.0, timeline.duration, *(float(F32(k)) for c in curves for k in c.knots() + kinks(c, c.knots()))})

    def fits(a, b):
        t = np.linspace(a, b, 400)
        for c in curves:
            va, vb = c.value(np.array([a, b]))
            if np.max(np.abs(c.value(t) - (va + (vb - va) * (t - a) / (b - a)))) > tolerance:
                return False
        return True
    count = 1
    for a, b in zip(edges[:-1], edges[1:]):
        while a < b:
            if fits(a, b):
                a = b
            else:
                lo, hi = a, b
                while hi - lo > 1e-6:
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if fits(a, mid) else (lo, mid)
                a = lo
            count += 1
    return count


@pytest.mark.parametrize("example", ["decidedly", "big-threatening", "peacefully", "with-chaos"])
def test_adaptive_keys_are_few(example):
    """Within 15 % of a greedy farthest-reach search, and several times fewer than a frame
    rate that would keep the same tolerance on the fastest move."""
    path = ROOT / "examples" / f"{example}.azee"
    result = compile_source(path.read_text(), str(path), export=False)
    keys, timeline = result.keyframes, result.timeline
    assert keys.count <= 1.15 * greedy_count(timeline)
    assert worst_error(timeline, keys) <= LINEAR_TOLERANCE


def test_morphs_sharing_the_sampler_share_keys():
    """All morphs sit on one time axis: a weaker morph moving with a stronger one adds no
    keys of its own; morphs moving at different times add up."""
    def block(start, weight, ease="cubic"):
        ramps = (Ramp(start, start + 0.25, 0.0, weight, ease), Ramp(start + 1.0, start + 1.25, weight, 0.0, ease))
        return Contribution(Envelope(ramps), weight, "r", "o", "b")

    def count(*curves):
        return linear_keys(Timeline(6.0, {f"M{i}": MorphCurve(f"M{i}", (c,)) for i, c in enumerate(curves)})).count
    strong, weak, later = block(1.0, 0.9), block(1.0, 0.3), block(3.0, 0.9)
    assert count(strong, weak) == count(strong) > count(weak)
    assert count(strong, later) == 2 * count(strong) - 2       # the two ends of the animation are shared


def test_keys_sit_on_the_curve_at_float32_times():
    """Times as the file stores them; each value is the curve's at that very time."""
    path = ROOT / "examples" / "multi-each-of-weather.azee"
    result = compile_source(path.read_text(), str(path), export=False)
    keys = result.keyframes
    t = keys.times.astype(float)
    for j, morph in enumerate(keys.morphs):
        assert np.array_equal(keys.values[j], result.timeline.curves[morph].value(t).astype(F32))


def test_long_utterances_keep_the_tolerance_where_float32_time_allows():
    """After 2^11 s float32 times are 1/4096 s apart: a move of 1/60 s still gets its keys."""
    start = 3000.0
    ramps = (Ramp(start, start + 1 / 60, 0.0, 0.8), Ramp(start + 1.0, start + 1.0 + 1 / 60, 0.8, 0.0))
    curve = MorphCurve("M", (Contribution(Envelope(ramps), 0.8, "r", "o", "b"),))
    timeline = Timeline(start + 2.0, {"M": curve})
    keys = linear_keys(timeline)
    assert keys.count > 10
    t = dense_times(keys.times[1:], timeline.duration)
    t = t[t >= start - 1]
    played = np.interp(t, keys.times.astype(float), keys.values[0].astype(float))
    assert np.max(np.abs(played - curve.value(t))) <= LINEAR_TOLERANCE


@pytest.mark.parametrize("seed", range(40))
def test_keys_placed_window_by_window_are_those_of_one_window(seed, monkeypatch):
    """linear_keys keys the timeline a window of intervals at a time, carrying the running
    sum of mass from one to the next: any window size gives the very same keys."""
    from azeec.pipeline import adaptive
    timeline = random_timeline(seed)
    monkeypatch.setattr(adaptive, "WINDOW", 1 << 30)
    whole = linear_keys(timeline)
    monkeypatch.setattr(adaptive, "WINDOW", 1 + seed % 3)
    windowed = linear_keys(timeline)
    assert whole.times.tobytes() == windowed.times.tobytes()
    assert all(a.at.tobytes() == b.at.tobytes() and a.values.tobytes() == b.values.tobytes()
               for a, b in zip(whole.tracks, windowed.tracks))


def per_curve_worst(bent, a, b, rows, inner, owner, tolerance: float) -> np.ndarray:
    """The reference for adaptive._worst_segments: every segment of every interval against
    every curve bending there, one at a time, with nothing left out by a bound."""
    from azeec.pipeline.adaptive import _ROUNDING
    from azeec.pipeline.bends import CELLS, cubic_peak
    worst = np.zeros(len(rows))
    for p, i in enumerate(rows):
        t = np.unique(np.concatenate([[a[i]], inner[owner == p], [b[i]]]).astype(F32).astype(float))
        x = np.clip((t - a[i]) / ((b[i] - a[i]) / CELLS), 0.0, CELLS)
        for e in range(bent.first[i], bent.first[i + 1]):
            f2 = bent.f2[e]

            def at(x):          # f'' between grid points: the line between theirs
                cell = min(int(np.floor(x)), CELLS - 1)
                return f2[cell] + (x - cell) * (f2[cell + 1] - f2[cell])
            for s in range(len(t) - 1):
                x0, x1 = x[s], x[s + 1]
                low, high = at(x0), at(x1)
                off = max([abs(f2[j] - (low + (j - x0) / (x1 - x0) * (high - low)))
                           for j in range(int(np.floor(x0)) + 1, int(np.ceil(x1)))], default=0.0)
                error = cubic_peak(np.array([low]), np.array([high]))[0]
                error = (t[s + 1] - t[s]) ** 2 * (error + (off + bent.spread[e]) / 8) + 2 * _ROUNDING
                worst[p] = max(worst[p], error)
    return worst


@pytest.mark.parametrize("seed", range(60))
def test_worst_segments_in_one_pass_are_those_of_each_segment_and_curve(seed, monkeypatch):
    """adaptive._worst_segments checks every curve's segments at once, and closely only those
    a bound leaves near the tolerance: where a segment of some curve strays past it, the
    worst is exactly the per-segment, per-curve reference's; elsewhere both are within it."""
    from azeec.pipeline import adaptive
    rng = np.random.default_rng(seed)
    fast = adaptive._worst_segments

    def compared(bent, a, b, rows, inner, owner, tolerance):
        got = fast(bent, a, b, rows, inner, owner, tolerance)
        want = per_curve_worst(bent, a, b, rows, inner, owner, tolerance)
        over = want > tolerance
        assert np.array_equal(got[over], want[over]) and np.all(got[~over] <= tolerance)
        return got
    monkeypatch.setattr(adaptive, "_worst_segments", compared)
    monkeypatch.setattr(adaptive, "_PAIRS", int(rng.choice([1, 7, 1 << 15])))     # chunks of (bend, key) pairs
    linear_keys(random_timeline(seed), float(rng.choice([LINEAR_TOLERANCE, 1e-5, 3e-3])))


@pytest.mark.parametrize("example", ["multi-info-about-surprise", "with-chaos", "too-scared-to-look"])
def test_worst_segments_in_one_pass_on_corpus_examples(example, monkeypatch):
    """The same on real scores: correctives, clamps and the motion templates of examples."""
    from azeec.pipeline import adaptive
    fast = adaptive._worst_segments
    path = ROOT / "examples" / f"{example}.azee"
    timeline = compile_source(path.read_text(), str(path), export=False, keys=False).timeline
    passed = []

    def compared(bent, a, b, rows, inner, owner, tolerance):
        got = fast(bent, a, b, rows, inner, owner, tolerance)
        want = per_curve_worst(bent, a, b, rows, inner, owner, tolerance)
        over = want > tolerance
        assert np.array_equal(got[over], want[over]) and np.all(got[~over] <= tolerance)
        passed.append(int(over.sum()))
        return got
    monkeypatch.setattr(adaptive, "_worst_segments", compared)
    linear_keys(timeline)
    assert sum(passed)


@pytest.mark.parametrize("seed", range(20))
def test_most_at_is_ufunc_maximum_at(seed):
    """adaptive._most_at (a reduceat per run of equal, non-decreasing indices) leaves what
    np.maximum.at leaves, sorted indices or not, NaN and repeats included."""
    from azeec.pipeline.adaptive import _most_at
    rng = np.random.default_rng(seed)
    out = rng.random(12) * rng.choice([0.0, 1.0], 12)
    at = np.sort(rng.integers(0, 12, int(rng.integers(0, 40))))
    if seed % 3 == 0:
        rng.shuffle(at)
    values = rng.random(len(at))
    if seed % 4 == 1 and len(values):
        values[0] = np.nan
    want, got = out.copy(), out.copy()
    with np.errstate(invalid="ignore"):      # a NaN met in a maximum
        np.maximum.at(want, at, values)
        _most_at(got, at, values)
    assert want.tobytes() == got.tobytes()
