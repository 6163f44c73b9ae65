"""Keyframes: turn scheduled curves into the keys a glTF sampler stores.

LINEAR (default): adaptive keys, the fewest the estimate allows such that
straight segments stay within `LINEAR_TOLERANCE` of every curve. Every importer
plays LINEAR keys as written; Blender's, for one, drops CUBICSPLINE tangents.
CUBICSPLINE (`--interpolation cubic`): keys at every knot of every curve, tangents
from the curves' own slopes, so cubic eases are reproduced exactly and others are
subdivided until a Hermite segment is within `TOLERANCE`. Sampled LINEAR
(`--sample FPS`): uniform resampling at a frame rate. In all three, keys where
nothing changes are dropped.

All morphs of a node share one sampler input (export writes one time accessor for
the whole animation), so keys are placed for all curves at once: a key one curve
needs is a key of every curve, and the segments are checked against each of them.
Key times are float32, as the file stores them, and every value is the curve's at
the float32 time.
"""
from __future__ import annotations


import numpy as np

from azeec.base.records import record
from azeec.pipeline.adaptive import LINEAR_TOLERANCE, linear_keys, linear_on
from azeec.pipeline.bends import cubic_between, kinks
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.ramps import hermite, sorted_unique
from azeec.pipeline.schedule import Timeline
from azeec.pipeline.tracks import Keyframes, at_rest, changing_keys, kept, track, tracks_of

__all__ = ["LINEAR_TOLERANCE", "KeyOptions", "Keyframes", "place_keys", "linear_keys", "cubic_keys", "sampled_keys"]

TOLERANCE = 1e-4            # CUBICSPLINE: how far a Hermite segment may stray from its curve
ROTATION_TOLERANCE = 0.2    # degrees: a joint's LINEAR keys follow its channels this closely
MAX_DEPTH = 12
PROBES = np.linspace(0.0, 1.0, 9)[1:-1]
MIDDLE = PROBES[len(PROBES) // 2:len(PROBES) // 2 + 1]      # looked at first: a segment off there is off


@record(eq=False, repr=False)
class KeyOptions:
    """How keys are placed: the one value the compiler hands to keys (--interpolation,
    --sample) and the tolerances, with their defaults."""
    interpolation: str = "linear"        # "linear": adaptive LINEAR keys; "cubic": CUBICSPLINE
    sample_fps: float | None = None      # LINEAR keys resampled at a frame rate instead
    tolerance: float = TOLERANCE
    linear_tolerance: float = LINEAR_TOLERANCE
    rotation_tolerance: float = ROTATION_TOLERANCE


def _f32(t: float) -> float:
    return float(np.float32(t))


@record(eq=False, repr=False)
class CurveKeys:
    """One curve's own keys: where its Hermite segments follow it within tolerance."""
    times: np.ndarray        # (k,) sorted, float32-exact seconds
    values: np.ndarray
    in_tangents: np.ndarray
    out_tangents: np.ndarray
    before: float = 0.0      # the value before the first key, seen from its left: the curve at rest

    def at(self, t: np.ndarray, where: np.ndarray | None = None):
        """Value and slope at sorted times t on the curve's own spline, so a key another
        curve needs at t splits a segment without changing it. Before the first key (at
        `before`) and after the last the curve rests, as every envelope does. `where`: the positions
        of the curve's own keys in t, when t holds them all (a shared time axis)."""
        T = self.times
        if where is None:
            i = np.clip(np.searchsorted(T, t, "right") - 1, 0, len(T) - 1)
        else:
            own = np.zeros(len(t), dtype=np.int64)
            own[where] = 1
            i = np.maximum(np.cumsum(own) - 1, 0)
        value = self.values[i]
        slope = np.where(T[i] == t, self.out_tangents[i], 0.0)
        # inside a segment that moves (elsewhere the key's value holds, its slope 0)
        moves = np.zeros(len(T), dtype=bool)
        moves[:-1] = ~((self.values[:-1] == self.values[1:]) & (self.out_tangents[:-1] == 0)
                       & (self.in_tangents[1:] == 0))
        inside = np.flatnonzero((t > T[i]) & moves[i])
        j = i[inside]
        t0, t1 = T[j], T[j + 1]
        v0, v1, m0, m1 = self.values[j], self.values[j + 1], self.out_tangents[j], self.in_tangents[j + 1]
        h = t1 - t0
        u = (t[inside] - t0) / h
        value[inside] = hermite(t[inside], t0, t1, v0, v1, m0, m1)
        slope[inside] = ((6 * u * u - 6 * u) * (v0 - v1) / h + (3 * u * u - 4 * u + 1) * m0 + (3 * u * u - 2 * u) * m1)
        value[t < T[0]] = self.before
        return value, slope


def curve_keys(curve: MorphCurve, tolerance: float = TOLERANCE) -> CurveKeys:
    """Keys so Hermite segments follow the curve within tolerance: its knots and
    kinks, then midpoints where a segment is off, level by level (all segments of
    a level in one vectorised evaluation). Every key's value and one-sided slopes
    come from the evaluations the fitting made."""
    knots = curve.knots()
    edges = sorted_unique(np.concatenate([knots, kinks(curve, knots)]).astype(np.float32).astype(np.float64))
    keys = [edges]
    a, b = edges[:-1], edges[1:]
    (va, sa), (vb, sb) = curve.eval(a, 1.0), curve.eval(b, -1.0)
    starts, ends = [], []          # (times, values, slopes) seen from the right and from the left
    for depth in range(MAX_DEPTH + 1):
        if not len(a):
            break
        starts.append((a, va, sa))
        ends.append((b, vb, sb))
        bad = np.zeros(len(a), dtype=bool)
        check = np.flatnonzero(~cubic_between(curve, a, b) & (b - a >= 1e-4))
        # the middle probe first: a segment off there is off, whatever the others say
        bad[check] = _misses(curve, check, a, b, va, vb, sa, sb, MIDDLE) > tolerance
        rest = check[~bad[check]]
        bad[rest] = _misses(curve, rest, a, b, va, vb, sa, sb, PROBES) > tolerance
        if depth == MAX_DEPTH or not bad.any():
            break
        mid = (0.5 * (a[bad] + b[bad])).astype(np.float32).astype(np.float64)
        keys.append(mid)
        # the halves' ends: those of the segments halved, and the midpoints, seen from both sides
        (vm, sm), (wm, tm) = curve.eval(mid, 1.0), curve.eval(mid, -1.0)
        order = np.argsort(np.concatenate([a[bad], mid]), kind="stable")
        a, va, sa = (np.concatenate([x[bad], y])[order] for x, y in ((a, mid), (va, vm), (sa, sm)))
        b, vb, sb = (np.concatenate([y, x[bad]])[order] for x, y in ((b, mid), (vb, wm), (sb, tm)))
    times = sorted_unique(np.concatenate(keys))
    right = _on_times(times, starts, curve, 1.0)
    left = _on_times(times, ends, curve, -1.0)
    ins, outs = (np.where(np.abs(m) < 1e-12, 0.0, m) for m in (left[1], right[1]))   # rounding, not motion
    return CurveKeys(times, right[0], ins, outs, float(left[0][0]) if len(times) else 0.0)


def _misses(curve, rows, a, b, va, vb, sa, sb, probes: np.ndarray) -> np.ndarray:
    """How far the Hermite segments `rows` (from a to b, values va and vb, slopes sa and sb)
    miss the curve at most, at the probes (fractions of each segment)."""
    ca, cb = a[rows, None], b[rows, None]
    probe = ca + (cb - ca) * probes[None, :]
    exact = curve.value(probe.reshape(-1)).reshape(probe.shape)
    fitted = hermite(probe, ca, cb, va[rows, None], vb[rows, None], sa[rows, None], sb[rows, None])
    return np.max(np.abs(fitted - exact), axis=1, initial=0.0)


def _on_times(times: np.ndarray, seen, curve: MorphCurve, side: float):
    """Value and slope at every key time from one side: from the fitting's evaluations,
    and a fresh evaluation where it made none (the first key from the left, the last
    from the right)."""
    value, slope = np.zeros_like(times), np.zeros_like(times)
    found = np.zeros(len(times), dtype=bool)
    for t, v, s in seen:
        at = np.searchsorted(times, t)
        value[at], slope[at], found[at] = v, s, True
    missing = np.flatnonzero(~found)
    if len(missing):
        value[missing], slope[missing] = curve.eval(times[missing], side)
    return value, slope


def place_keys(timeline: Timeline, options: KeyOptions = KeyOptions(), release: bool = False) -> Keyframes:
    """The morph keys of a timeline, placed as the options say. release=True (a lean compile):
    each curve's indexes are let go once its keys are made (tracks.tracks_of)."""
    if options.sample_fps:
        return sampled_keys(timeline, options.sample_fps, release)
    if options.interpolation == "cubic":
        return cubic_keys(timeline, options.tolerance, release)
    return linear_keys(timeline, options.linear_tolerance, release)


def cubic_keys(timeline: Timeline, tolerance: float = TOLERANCE, release: bool = False) -> Keyframes:
    morphs = tuple(timeline.curves)
    own = tracks_of(timeline.curves.values(), lambda curve: curve_keys(curve, tolerance), release)
    t = sorted_unique(np.concatenate([np.array([0.0, _f32(timeline.duration)]), *(k.times for k in own)]))
    tracks = []
    own.reverse()
    while own:          # each curve's own keys let go once its track is made
        keys = own.pop()
        if not len(keys.times):
            tracks.append(track(np.zeros(0, dtype=np.int64), np.zeros(0)))
            continue
        # from its first key to its last; before and after, the curve rests (tangents 0)
        lo = 0 if not at_rest(keys.before) else int(np.searchsorted(t, keys.times[0]))
        hi = len(t) if not at_rest(keys.values[-1]) else int(np.searchsorted(t, keys.times[-1], "right"))
        part = t[lo:hi]
        mine = np.searchsorted(part, keys.times)
        values, outs = keys.at(part, mine)
        ins = outs.copy()
        ins[mine] = keys.in_tangents          # slopes break only at a curve's own keys
        tracks.append(track(np.arange(lo, hi), values, ins, outs))
    keep = changing_keys(tracks, len(t), tangents=True)
    tracks = kept(tracks, keep)
    return Keyframes("CUBICSPLINE", morphs, t.astype(np.float32)[keep], tracks)


def sampled_keys(timeline: Timeline, fps: float, release: bool = False) -> Keyframes:
    count = int(np.floor(timeline.duration * fps + 1e-9)) + 1
    t = np.arange(count, dtype=np.float64) / fps
    if t[-1] < timeline.duration - 1e-9:
        t = np.append(t, timeline.duration)
    t = t.astype(np.float32).astype(np.float64)
    return linear_on(timeline, t, release)


def changing(values: np.ndarray, ins: np.ndarray | None = None, outs: np.ndarray | None = None) -> np.ndarray:
    """Keep a key unless every morph is constant from the key before to the key
    after (flatness carries along a run, so neighbours decide). Without
    tangents (LINEAR) equal values suffice. Arrays hold a row per morph."""
    keep = np.ones(values.shape[1], dtype=bool)
    if len(keep) <= 2:
        return keep
    same = np.all(values[:, 1:] == values[:, :-1], axis=0)          # key i+1 equals key i
    flat = same[:-1] & same[1:]
    if ins is not None:
        moving = np.any(ins, axis=0) | np.any(outs, axis=0)
        flat &= ~(moving[:-2] | moving[1:-1] | moving[2:])
    keep[1:-1] = ~flat
    return keep
