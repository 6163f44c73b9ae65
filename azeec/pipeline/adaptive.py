"""Adaptive LINEAR keys (the default): the fewest keys the estimate allows such that the
straight segments between them stay within LINEAR_TOLERANCE of every curve.

Knots and kinks of every curve cut time into intervals where every curve is smooth; each
interval is keyed on its own (its bending, its keys spread and checked round by round), so
the timeline is keyed a window of intervals at a time and the work arrays are a window's,
not the whole animation's. The one quantity that runs across intervals, the running sum of
mass _spread searches, is carried from window to window, so the keys are those of keying
every interval at once.
"""
from __future__ import annotations

import numpy as np

from azeec.pipeline.bends import CELLS, bending, cubic_peak, kinks
from azeec.pipeline.ramps import sorted_unique
from azeec.pipeline.schedule import Timeline
from azeec.pipeline.tracks import Keyframes, changing_keys, kept, linear_track, tracks_of

LINEAR_TOLERANCE = 5e-4     # LINEAR: how far a segment may stray; viewers are checked at 1e-3
_ROUNDING = 2.0 ** -24      # float32 rounding of a stored weight (at most 1)
_ROUNDS = 24                # at most this many rounds of adding keys where a segment is off
WINDOW = 1 << 13            # intervals keyed at once


def linear_on(timeline: Timeline, t: np.ndarray, release: bool = False) -> Keyframes:
    """LINEAR keys at the times t: each curve's track where it is under way (neutral, 0,
    everywhere else), as float32, as the file stores them (release: tracks_of)."""
    tracks = tracks_of(timeline.curves.values(), lambda curve: linear_track(curve, t), release)
    keep = changing_keys(tracks, len(t))
    return Keyframes("LINEAR", tuple(timeline.curves), t[keep].astype(np.float32), kept(tracks, keep))


def linear_keys(timeline: Timeline, tolerance: float = LINEAR_TOLERANCE, release: bool = False) -> Keyframes:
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
    keys = [edges]
    carry: list[float] = []        # per round: where _spread's running sum of mass got to
    a, b = edges[:-1], edges[1:]
    for w in range(0, len(a), WINDOW):
        keys += _window_keys(curves, a[w:w + WINDOW], b[w:w + WINDOW], tolerance, carry)
    t = _f32_times(np.concatenate(keys))
    del keys, parts, edges, a, b        # not held while the tracks are made
    return linear_on(timeline, t, release)


def _window_keys(curves, a: np.ndarray, b: np.ndarray, tolerance: float, carry: list[float]) -> list[np.ndarray]:
    """The inner keys of the intervals [a, b) of one window."""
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
    for round_ in range(_ROUNDS):
        if not len(todo):
            break
        if len(carry) == round_:
            carry.append(0.0)
        spread, carry[round_] = _spread(mass, total, count, a, b, todo, carry[round_])
        inner.update(spread)
        worst = _worst_segments(bends, a, b, inner, todo, tolerance)
        todo, worst = todo[worst > tolerance], worst[worst > tolerance]
        # a chord's error goes as the square of its length: as many more keys as that says
        more = np.minimum(most[todo], np.maximum(count[todo] + 1, np.ceil(count[todo] * np.sqrt(worst / tolerance))))
        todo, more = todo[more > count[todo]], more[more > count[todo]]
        count[todo] = more
    return list(inner.values())


def _f32_times(t: np.ndarray) -> np.ndarray:
    """Sorted distinct times as the file stores them (float32), held in float64."""
    return sorted_unique(np.asarray(t, dtype=float).astype(np.float32).astype(np.float64))


def _spread(mass, total, count, a, b, rows, carry: float = 0.0) -> tuple[dict[int, np.ndarray], float]:
    """The inner keys of the intervals `rows`: count - 1 of them, at equal steps of the
    interval's cumulative mass, which grows linearly across each cell; and where the running
    sum of mass over the rows, which starts at `carry`, ends."""
    rows = rows[count[rows] > 1]
    if not len(rows):
        return {}, carry
    cells = mass[rows]
    cum = np.cumsum(cells, axis=1)
    n = count[rows]
    which = np.repeat(np.arange(len(rows)), n - 1)
    step = np.arange(int((n - 1).sum())) - np.repeat(np.cumsum(n - 1) - (n - 1), n - 1) + 1
    level = total[rows][which] * step / n[which]
    flat = np.cumsum(np.concatenate(([carry], cells.reshape(-1))))   # one running sum over the rows, in order
    first = flat[0:-1:CELLS][which]
    flat = flat[1:]
    cell = np.clip(np.searchsorted(flat, first + level, "left") - which * CELLS, 0, CELLS - 1)
    before = np.where(cell > 0, cum[which, np.maximum(cell - 1, 0)], 0.0)
    inside = cells[which, cell]
    frac = np.clip((level - before) / np.where(inside > 0, inside, 1.0), 0.0, 1.0)
    t = a[rows][which] + (cell + frac) * (b - a)[rows][which] / CELLS
    bounds = np.searchsorted(which, np.arange(len(rows) + 1))
    return {int(i): t[bounds[k]:bounds[k + 1]] for k, i in enumerate(rows)}, float(flat[-1])


def _worst_segments(bends, a, b, inner, rows, tolerance: float) -> np.ndarray:
    """The most any segment of each interval in `rows` can stray from a curve, as the file
    plays it (float32 times and values, straight lines between), plus the rounding of its
    two values; exact where it passes `tolerance`, and below it elsewhere: a curve whose
    |f''| keeps even the interval's longest segment well within it is not looked at segment
    by segment (the terms below are each at most h^2 |f''| / 8, twice that, and the spread).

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
    longest = np.zeros(len(rows))
    np.maximum.at(longest, owner, right - left)
    for bend in bends:
        mine = position[bend.rows]
        k = np.flatnonzero(mine >= 0)                   # the bend's rows among the intervals checked
        h = longest[mine[k]]
        k = k[h * h * (3 * bend.peak[k] + bend.spread[k]) / 8 + 2 * _ROUNDING > 0.99 * tolerance]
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
