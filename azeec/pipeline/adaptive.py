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

from azeec.base.records import record
from azeec.pipeline.bends import CELLS, bending, cubic_peak, kinks
from azeec.pipeline.curves import ranges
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
    tracks = kept(tracks, keep)         # before the kept times: not both of their work arrays at once
    return Keyframes("LINEAR", tuple(timeline.curves), t.astype(np.float32)[keep], tracks)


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
    keys = [edges.astype(np.float32)]       # as the file stores them: half the memory until the tracks
    carry: list[float] = []        # per round: where _spread's running sum of mass got to
    a, b = edges[:-1], edges[1:]
    for w in range(0, len(a), WINDOW):
        keys += [k.astype(np.float32) for k in _window_keys(curves, a[w:w + WINDOW], b[w:w + WINDOW], tolerance, carry)]
    t = _f32_times(np.concatenate(keys))
    del keys, parts, edges, a, b        # not held while the tracks are made
    return linear_on(timeline, t, release)


def _window_keys(curves, a: np.ndarray, b: np.ndarray, tolerance: float, carry: list[float]) -> list[np.ndarray]:
    """The inner keys of the intervals [a, b) of one window."""
    envelope, bends = bending(curves, a, b)           # |f''| at most, per interval and grid point
    bent = _Bent(bends, len(a))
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
    spreads = []        # per round: the intervals spread, and their inner keys (an interval's last are its keys)
    for round_ in range(_ROUNDS):
        if not len(todo):
            break
        if len(carry) == round_:
            carry.append(0.0)
        rows, inner, which, carry[round_] = _spread(mass, total, count, a, b, todo, carry[round_])
        spreads.append((rows, inner, which))
        worst = _worst_segments(bent, a, b, todo, inner, np.searchsorted(todo, rows)[which], tolerance)
        todo, worst = todo[worst > tolerance], worst[worst > tolerance]
        # a chord's error goes as the square of its length: as many more keys as that says
        more = np.minimum(most[todo], np.maximum(count[todo] + 1, np.ceil(count[todo] * np.sqrt(worst / tolerance))))
        todo, more = todo[more > count[todo]], more[more > count[todo]]
        count[todo] = more
    last = np.full(len(a), -1)
    for round_, (rows, _, _) in enumerate(spreads):
        last[rows] = round_
    return [inner[last[rows[which]] == round_] for round_, (rows, inner, which) in enumerate(spreads)]


def _f32_times(t: np.ndarray) -> np.ndarray:
    """Sorted distinct times as the file stores them (float32), held in float64: sorted as
    float32 (the same order), a quarter of the work arrays at 100,000 applications. A float32
    t is sorted in place."""
    t = np.asarray(t)
    t = t if t.dtype == np.float32 else t.astype(np.float32)
    t.sort()
    if len(t) > 1:
        t = t[np.concatenate(([True], t[1:] != t[:-1]))]
    return t.astype(np.float64)


def _spread(mass, total, count, a, b, rows, carry: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The inner keys of the intervals `rows`: count - 1 of them, at equal steps of the
    interval's cumulative mass, which grows linearly across each cell; and where the running
    sum of mass over the rows, which starts at `carry`, ends. Returns the rows that have
    inner keys, the keys (in time order, row by row), the position in those rows of each
    key's, and the running sum's end."""
    rows = rows[count[rows] > 1]
    if not len(rows):
        return rows, np.zeros(0), np.zeros(0, dtype=np.int64), carry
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
    return rows, t, which, float(flat[-1])


class _Bent:
    """A window's bends in one set of arrays: every curve's (interval, f'') rows side by side,
    in interval order, the steps of f'' from each grid point to the next and the largest."""

    def __init__(self, bends, intervals: int):
        rows = np.concatenate([bend.rows for bend in bends]) if bends else np.zeros(0, dtype=np.int64)
        order = np.argsort(rows, kind="stable")
        self.rows = rows[order]
        self.f2 = (np.concatenate([bend.f2 for bend in bends]) if bends else np.zeros((0, CELLS + 1)))[order]
        self.step = np.zeros_like(self.f2)
        self.step[:, :-1] = self.f2[:, 1:] - self.f2[:, :-1]
        self.steepest = np.abs(self.step).max(axis=1, initial=0.0)
        self.spread = (np.concatenate([bend.spread for bend in bends]) if bends else np.zeros(0))[order]
        self.peak = (np.concatenate([bend.peak for bend in bends]) if bends else np.zeros(0))[order]
        self.first = np.searchsorted(self.rows, np.arange(intervals + 1))      # interval i's: first[i]:first[i + 1]


@record(eq=False, repr=False)
class _Segments:
    """The keys of the intervals _worst_segments checks, on their grid, and the segments between."""
    cell: np.ndarray        # per key: the grid cell it is in (the last cell for the interval's end)
    frac: np.ndarray        # per key: how far into the cell
    owner: np.ndarray       # per segment: its interval, in the rows checked
    x0: np.ndarray          # per segment: where it starts and ends on the grid
    x1: np.ndarray
    length: np.ndarray      # seconds
    first: np.ndarray       # the first grid point strictly inside, and how many are
    inside: np.ndarray
    limit: np.ndarray       # a segment whose |f''| + D + spread is at most this is within 0.99 tolerance


_PAIRS = 1 << 15        # (bend, key) pairs checked at once: the work arrays stay in cache


def _worst_segments(bent: _Bent, a, b, rows, inner, owner, tolerance: float) -> np.ndarray:
    """The most any segment of each interval in `rows` can stray from a curve, as the file
    plays it (float32 times and values, straight lines between), plus the rounding of its
    two values; exact where it passes `tolerance`, and below it elsewhere: a segment whose
    bound (below) keeps it within 0.99 of it is not looked at closer. `inner`: the
    intervals' inner keys, in time order, each of the interval at `owner` in rows.

    On a segment of length h, the chord's error is e(s) = -h^2 int g(s, x) f''(x) dx with
    g >= 0 the Green's function of e'' on [0, 1] (e = 0 at both ends, int g = (s - s^2) / 2).
    With f'' the line between its values at the segment's ends, e is a cubic whose largest
    value has a closed form; grid points inside the segment, off that line by up to D, add
    at most h^2 D / 8, and so does the spread of f'' around the grid's lines. The cubic is at
    most h^2 max |f''| / 8 at its ends, and D at most a step of f'' between grid points for
    each grid point inside (the line's ends are on the grid's lines): that bound, or the
    cruder one of the longest segment and the interval's largest |f''|, is all three in four
    segments of a curve need."""
    # each interval's keys in time order, as float32: its start, its inner keys, its end
    n = 2 + np.bincount(owner, minlength=len(rows))
    which = np.repeat(np.arange(len(rows)), n)
    t = np.empty(len(which))
    ends = np.concatenate([np.cumsum(n) - n, np.cumsum(n) - 1])
    t[ends] = np.concatenate([a[rows], b[rows]])
    between = np.ones(len(t), dtype=bool)
    between[ends] = False
    t[between] = inner
    t = t.astype(np.float32).astype(np.float64)
    distinct = np.concatenate(([True], (which[1:] != which[:-1]) | (t[1:] != t[:-1])))
    which, t = which[distinct], t[distinct]
    x = np.clip((t - a[rows][which]) / ((b - a)[rows] / CELLS)[which], 0.0, CELLS)    # on the grid
    starts = np.flatnonzero(which[1:] == which[:-1])   # the key each segment starts at
    x0, x1, length = x[starts], x[starts + 1], t[starts + 1] - t[starts]
    first = np.floor(x0).astype(np.int64) + 1          # grid points strictly inside: first, first + 1, ...
    cell = np.minimum(np.floor(x).astype(np.int64), CELLS - 1)
    room = 0.99 * tolerance - 2 * _ROUNDING           # what the bound leaves f'' (a hair less, for rounding)
    limit = room * 8 / (length * length * (1 + 1e-9)) if room > 0 else np.full(len(length), -np.inf)
    keys = _Segments(cell, x - cell, which[starts], x0, x1, length, first,
                     np.maximum(np.ceil(x1).astype(np.int64) - first, 0), limit)
    bounds = np.searchsorted(keys.owner, np.arange(len(rows) + 1))   # each interval's segments: a range
    worst = np.zeros(len(rows))
    # the bends of the intervals, but those whose f'' keeps even the longest segment within
    lo, hi = bent.first[rows], bent.first[rows + 1]
    entry, mine = ranges(lo, hi), np.repeat(np.arange(len(rows)), hi - lo)
    h = np.maximum.reduceat(length, bounds[:-1])[mine]
    keep = h * h * (3 * bent.peak[entry] + bent.spread[entry]) / 8 + 2 * _ROUNDING > 0.99 * tolerance
    entry, mine = entry[keep], mine[keep]
    span = bounds[mine + 1] - bounds[mine] + 1          # each bend's keys: its interval's
    cut = np.searchsorted(np.cumsum(span), np.arange(_PAIRS, int(span.sum()) + _PAIRS, _PAIRS), "left") + 1
    close, held = [], 0

    def closer():       # the pairs held, looked at closer a chunk at a time too
        low, high, k, seg = (np.concatenate(part) for part in zip(*close))
        _most_at(worst, keys.owner[seg], _errors(bent, keys, low, high, k, seg))
    for lo, hi in zip(np.concatenate(([0], cut[:-1])), cut):
        close.append(_close_pairs(bent, keys, entry[lo:hi], starts[bounds[mine[lo:hi]]], bounds[mine[lo:hi]], span[lo:hi]))
        held += len(close[-1][0])
        if held >= _PAIRS:
            closer()
            close, held = [], 0
    if held:
        closer()
    return worst


def _most_at(out: np.ndarray, at: np.ndarray, values: np.ndarray) -> None:
    """np.maximum.at(out, at, values) for `at` non-decreasing (the pairs come interval by
    interval): one reduceat over each run of equal indices, not ufunc.at's one by one."""
    if len(at) > 1 and not np.all(at[1:] >= at[:-1]):
        np.maximum.at(out, at, values)
        return
    if not len(at):
        return
    first = np.flatnonzero(np.concatenate(([True], at[1:] != at[:-1])))
    out[at[first]] = np.maximum(out[at[first]], np.maximum.reduceat(values, first))


def _close_pairs(bent: _Bent, keys: _Segments, entry, key0, seg0, span):
    """Of the segments of the bends `entry`, whose intervals' keys start at key0 and segments at
    seg0 (`span` keys each), those the bound leaves near the tolerance: f'' at their ends (low,
    high), the bend and the segment."""
    offset = np.cumsum(span) - span
    key = np.repeat(key0 - offset, span) + np.arange(int(span.sum()))
    flat = np.repeat(entry * (CELLS + 1), span) + keys.cell[key]
    at = bent.f2.reshape(-1)[flat] + keys.frac[key] * bent.step.reshape(-1)[flat]      # f'' at the keys: the grid's line
    pair = np.arange(len(key) - len(span)) + np.repeat(np.arange(len(span)), span - 1)   # (bend, segment) by its first key
    low, high = at[pair], at[pair + 1]
    seg = np.repeat(seg0 - offset, span - 1) + pair
    size = np.maximum(np.maximum(low, high), -np.minimum(low, high))
    # a bend's columns repeated over its segments, not gathered pair by pair
    close = np.flatnonzero(size + keys.inside[seg] * np.repeat(bent.steepest[entry], span - 1)
                           + np.repeat(bent.spread[entry], span - 1) > keys.limit[seg])
    return low[close], high[close], np.repeat(entry, span - 1)[close], seg[close]


def _errors(bent: _Bent, keys: _Segments, low, high, k, seg) -> np.ndarray:
    """The error of each (bend k, segment seg) pair, f'' at its ends low and high."""
    error = cubic_peak(low, high)
    off = np.zeros(len(seg))
    n = keys.inside[seg]
    total = int(n.sum())
    if total:           # each pair's grid points inside, pair by pair: its columns repeated over them
        begin = np.cumsum(n) - n
        j = np.repeat(keys.first[seg] - begin, n) + np.arange(total)
        x, y = np.repeat(keys.x0[seg], n), np.repeat(keys.x1[seg], n)
        line = np.repeat(low, n) + (j - x) / (y - x) * np.repeat(high - low, n)
        some = np.flatnonzero(n)
        off[some] = np.maximum.reduceat(np.abs(bent.f2.reshape(-1)[np.repeat(k * (CELLS + 1), n) + j] - line),
                                        begin[some])
    return keys.length[seg] ** 2 * (error + (off + bent.spread[k]) / 8) + 2 * _ROUNDING
