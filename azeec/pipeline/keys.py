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

from dataclasses import dataclass

import numpy as np

from azeec.pipeline.bends import CELLS, bending, cubic_between, cubic_peak, kinks
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.ramps import hermite, sorted_unique
from azeec.pipeline.schedule import Timeline
from azeec.pipeline.tracks import Keyframes, changing_keys, kept, track

TOLERANCE = 1e-4            # CUBICSPLINE: how far a Hermite segment may stray from its curve
LINEAR_TOLERANCE = 5e-4     # LINEAR: how far a segment may stray; viewers are checked at 1e-3
ROTATION_TOLERANCE = 0.2    # degrees: a joint's LINEAR keys follow its channels this closely
MAX_DEPTH = 12
PROBES = np.linspace(0.0, 1.0, 9)[1:-1]
_ROUNDING = 2.0 ** -24      # float32 rounding of a stored weight (at most 1)
_ROUNDS = 24                # at most this many rounds of adding keys where a segment is off


@dataclass(frozen=True)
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


@dataclass(frozen=True)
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
        value = self.values[i].copy()
        slope = np.where(T[i] == t, self.out_tangents[i], 0.0)
        inside = (t > T[i]) & (i < len(T) - 1)
        j = i[inside]
        t0, t1 = T[j], T[j + 1]
        v0, v1, m0, m1 = self.values[j], self.values[j + 1], self.out_tangents[j], self.in_tangents[j + 1]
        flat = (v0 == v1) & (m0 == 0) & (m1 == 0)
        h = t1 - t0
        u = (t[inside] - t0) / h
        v = hermite(t[inside], t0, t1, v0, v1, m0, m1)
        dv = ((6 * u * u - 6 * u) * (v0 - v1) / h + (3 * u * u - 4 * u + 1) * m0 + (3 * u * u - 2 * u) * m1)
        value[inside] = np.where(flat, v0, v)
        slope[inside] = np.where(flat, 0.0, dv)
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
    starts, ends = [], []          # (times, values, slopes) seen from the right and from the left
    for depth in range(MAX_DEPTH + 1):
        if not len(a):
            break
        va, sa = curve.eval(a, 1.0)
        vb, sb = curve.eval(b, -1.0)
        starts.append((a, va, sa))
        ends.append((b, vb, sb))
        bad = np.zeros(len(a), dtype=bool)
        check = np.flatnonzero(~cubic_between(curve, a, b) & (b - a >= 1e-4))
        if len(check):
            ca, cb = a[check, None], b[check, None]
            probe = ca + (cb - ca) * PROBES[None, :]
            exact = curve.value(probe.reshape(-1)).reshape(probe.shape)
            fitted = hermite(probe, ca, cb, va[check, None], vb[check, None], sa[check, None], sb[check, None])
            bad[check] = np.max(np.abs(fitted - exact), axis=1) > tolerance
        if depth == MAX_DEPTH or not bad.any():
            break
        mid = (0.5 * (a[bad] + b[bad])).astype(np.float32).astype(np.float64)
        keys.append(mid)
        a, b = np.concatenate([a[bad], mid]), np.concatenate([mid, b[bad]])
        order = np.argsort(a, kind="stable")
        a, b = a[order], b[order]
    times = sorted_unique(np.concatenate(keys))
    right = _on_times(times, starts, curve, 1.0)
    left = _on_times(times, ends, curve, -1.0)
    ins, outs = (np.where(np.abs(m) < 1e-12, 0.0, m) for m in (left[1], right[1]))   # rounding, not motion
    return CurveKeys(times, right[0], ins, outs, float(left[0][0]) if len(times) else 0.0)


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


def place_keys(timeline: Timeline, options: KeyOptions = KeyOptions()) -> Keyframes:
    """The morph keys of a timeline, placed as the options say."""
    if options.sample_fps:
        return sampled_keys(timeline, options.sample_fps)
    if options.interpolation == "cubic":
        return cubic_keys(timeline, options.tolerance)
    return linear_keys(timeline, options.linear_tolerance)


def cubic_keys(timeline: Timeline, tolerance: float = TOLERANCE) -> Keyframes:
    morphs = tuple(timeline.curves)
    own = [curve_keys(curve, tolerance) for curve in timeline.curves.values()]
    t = sorted_unique(np.concatenate([np.array([0.0, _f32(timeline.duration)]), *(k.times for k in own)]))
    tracks = []
    for keys in own:
        if not len(keys.times):
            tracks.append(track(np.zeros(0, dtype=np.int64), np.zeros(0)))
            continue
        # from its first key to its last; before and after, the curve rests (tangents 0)
        lo = 0 if _off_rest(keys.before) else int(np.searchsorted(t, keys.times[0]))
        hi = len(t) if _off_rest(keys.values[-1]) else int(np.searchsorted(t, keys.times[-1], "right"))
        part = t[lo:hi]
        mine = np.searchsorted(part, keys.times)
        values, outs = keys.at(part, mine)
        ins = outs.copy()
        ins[mine] = keys.in_tangents          # slopes break only at a curve's own keys
        tracks.append(track(np.arange(lo, hi), values, ins, outs))
    keep = changing_keys(tracks, len(t), tangents=True)
    return Keyframes("CUBICSPLINE", morphs, t[keep].astype(np.float32), kept(tracks, keep))


def _off_rest(value: float) -> bool:
    """Not +0.0, the value every key off a track stands for: such keys are written."""
    return not (value == 0 and not np.signbit(value))


def sampled_keys(timeline: Timeline, fps: float) -> Keyframes:
    count = int(np.floor(timeline.duration * fps + 1e-9)) + 1
    t = np.arange(count, dtype=np.float64) / fps
    if t[-1] < timeline.duration - 1e-9:
        t = np.append(t, timeline.duration)
    t = t.astype(np.float32).astype(np.float64)
    return _linear_on(timeline, t)


def _linear_on(timeline: Timeline, t: np.ndarray) -> Keyframes:
    """LINEAR keys at the times t, each curve evaluated only where it is under way (neutral,
    0, everywhere else), as float32, as the file stores them."""
    tracks = []
    for curve in timeline.curves.values():
        at = np.flatnonzero(curve.support(t))
        tracks.append(track(at, curve.value(t[at]).astype(np.float32)))
    keep = changing_keys(tracks, len(t))
    return Keyframes("LINEAR", tuple(timeline.curves), t[keep].astype(np.float32), kept(tracks, keep))


def linear_keys(timeline: Timeline, tolerance: float = LINEAR_TOLERANCE) -> Keyframes:
    """The fewest LINEAR keys (as far as the bound goes) whose straight segments stay
    within `tolerance` of every curve.

    Keys at every knot and kink of every curve cut time into intervals where every curve
    is smooth; a bound on |f''| over each of their cells comes from second differences
    (_bending). A chord of length h strays from its curve by at most h^2 max |f''| / 8, so
    inside an interval the keys are spread evenly in sqrt(|f''| / (8 tolerance)) of the
    curve that bends most (the best spacing for a piecewise-linear fit), as many as its
    integral says; an interval where a segment's bound is still over gets as many more
    keys as the excess says, until none is."""
    curves = list(timeline.curves.values())
    parts = [np.array([0.0, timeline.duration])]
    for curve in curves:
        knots = curve.knots()
        parts += [np.asarray(knots, dtype=float), np.asarray(kinks(curve, knots), dtype=float)]
    edges = _f32_times(np.concatenate(parts))
    a, b = edges[:-1], edges[1:]
    envelope, bends = bending(curves, a, b)           # |f''| at most, per interval and grid point
    root = np.sqrt(envelope / (8.0 * tolerance))
    # segments each cell needs: the integral of sqrt(|f''| / (8 tolerance)), |f''| linear across the cell
    r0, r1 = root[:, :-1], root[:, 1:]
    mass = (2.0 / 3.0) * (r0 * r0 + r0 * r1 + r1 * r1) / np.where(r0 + r1 > 0, r0 + r1, 1.0)
    mass *= ((b - a) / CELLS)[:, None]
    total = mass.sum(axis=1)
    count = np.maximum(1, np.ceil(total - 1e-9)).astype(np.int64)   # segments per interval
    # no more segments than float32 has times in the interval (about 1 ms apart after 2.3 hours)
    most = np.maximum(1, np.floor((b - a) / np.spacing(b.astype(np.float32)))).astype(np.int64)
    todo = np.flatnonzero(total > 0)                   # where some curve bends
    inner: dict[int, np.ndarray] = {}
    for _ in range(_ROUNDS):
        if not len(todo):
            break
        inner.update(_spread(mass, total, count, a, b, todo))
        worst = _worst_segments(bends, a, b, inner, todo)
        todo, worst = todo[worst > tolerance], worst[worst > tolerance]
        # a chord's error goes as the square of its length: as many more keys as that says
        more = np.minimum(most[todo], np.maximum(count[todo] + 1, np.ceil(count[todo] * np.sqrt(worst / tolerance))))
        todo, more = todo[more > count[todo]], more[more > count[todo]]
        count[todo] = more
    return _linear_on(timeline, _f32_times(np.concatenate([edges, *inner.values()])))


def _f32_times(t: np.ndarray) -> np.ndarray:
    """Sorted distinct times as the file stores them (float32), held in float64."""
    return sorted_unique(np.asarray(t, dtype=float).astype(np.float32).astype(np.float64))


def _spread(mass, total, count, a, b, rows) -> dict[int, np.ndarray]:
    """The inner keys of the intervals `rows`: count - 1 of them, at equal steps of the
    interval's cumulative mass, which grows linearly across each cell."""
    rows = rows[count[rows] > 1]
    if not len(rows):
        return {}
    cells = mass[rows]
    cum = np.cumsum(cells, axis=1)
    n = count[rows]
    which = np.repeat(np.arange(len(rows)), n - 1)
    step = np.arange(int((n - 1).sum())) - np.repeat(np.cumsum(n - 1) - (n - 1), n - 1) + 1
    level = total[rows][which] * step / n[which]
    flat = np.cumsum(cells.reshape(-1))                  # one running sum over the rows, in order
    first = np.concatenate(([0.0], flat[CELLS - 1:-1:CELLS]))[which]
    cell = np.clip(np.searchsorted(flat, first + level, "left") - which * CELLS, 0, CELLS - 1)
    before = np.where(cell > 0, cum[which, np.maximum(cell - 1, 0)], 0.0)
    inside = cells[which, cell]
    frac = np.clip((level - before) / np.where(inside > 0, inside, 1.0), 0.0, 1.0)
    t = a[rows][which] + (cell + frac) * (b - a)[rows][which] / CELLS
    bounds = np.searchsorted(which, np.arange(len(rows) + 1))
    return {int(i): t[bounds[k]:bounds[k + 1]] for k, i in enumerate(rows)}


def _worst_segments(bends, a, b, inner, rows) -> np.ndarray:
    """The most any segment of each interval in `rows` can stray from a curve, as the file
    plays it (float32 times and values, straight lines between), plus the rounding of its
    two values.

    On a segment of length h, the chord's error is e(s) = -h^2 int g(s, x) f''(x) dx with
    g >= 0 the Green's function of e'' on [0, 1] (e = 0 at both ends, int g = (s - s^2) / 2).
    With f'' the line between its values at the segment's ends, e is a cubic whose largest
    value has a closed form; grid points inside the segment, off that line by up to D, add
    at most h^2 D / 8, and so does the spread of f'' around the grid's lines."""
    own = [inner.get(int(i), np.zeros(0)) for i in rows]
    which = np.concatenate([np.arange(len(rows)).repeat(2), np.repeat(np.arange(len(rows)), [len(k) for k in own])])
    t = np.concatenate([np.stack([a[rows], b[rows]], axis=1).reshape(-1), *own]).astype(np.float32).astype(np.float64)
    order = np.lexsort((t, which))
    which, t = which[order], t[order]
    distinct = np.concatenate(([True], (which[1:] != which[:-1]) | (t[1:] != t[:-1])))
    which, t = which[distinct], t[distinct]
    segment = which[1:] == which[:-1]                   # consecutive keys of one interval
    owner, left, right = which[1:][segment], t[:-1][segment], t[1:][segment]
    x0 = np.clip((left - a[rows][owner]) / ((b - a)[rows] / CELLS)[owner], 0.0, CELLS)
    x1 = np.clip((right - a[rows][owner]) / ((b - a)[rows] / CELLS)[owner], 0.0, CELLS)
    first = np.floor(x0).astype(np.int64) + 1          # grid points strictly inside: first, first + 1, ...
    inside = np.maximum(np.ceil(x1).astype(np.int64) - first, 0)
    worst = np.zeros(len(rows))
    position = np.full(len(a), -1)
    position[rows] = np.arange(len(rows))
    bounds = np.searchsorted(owner, np.arange(len(rows) + 1))   # each interval's segments: a range
    for bend in bends:
        mine = position[bend.rows]
        k = np.flatnonzero(mine >= 0)                   # the bend's rows among the intervals checked
        if not len(k):
            continue
        lo, n = bounds[mine[k]], np.diff(bounds)[mine[k]]
        k = np.repeat(k, n)
        seg = np.repeat(lo - (np.cumsum(n) - n), n) + np.arange(len(k))
        f2 = bend.f2.reshape(-1)

        def at(x):      # f'' between grid points: the line between theirs
            cell = np.minimum(np.floor(x).astype(np.int64), CELLS - 1)
            flat = k * (CELLS + 1) + cell
            return f2[flat] + (x - cell) * (f2[flat + 1] - f2[flat])
        low, high = at(x0[seg]), at(x1[seg])
        error = cubic_peak(low, high)
        off = np.zeros(len(seg))
        n = inside[seg]
        many = np.repeat(np.arange(len(seg)), n)
        if len(many):
            j = first[seg][many] + np.arange(len(many)) - np.repeat(np.cumsum(n) - n, n)
            x, y = x0[seg][many], x1[seg][many]
            line = low[many] + (j - x) / (y - x) * (high - low)[many]
            np.maximum.at(off, many, np.abs(f2[k[many] * (CELLS + 1) + j] - line))
        error = (right - left)[seg] ** 2 * (error + (off + bend.spread[k]) / 8) + 2 * _ROUNDING
        np.maximum.at(worst, owner[seg], error)
    return worst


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
