"""The per-morph curve: every contribution to one morph, combined, with its antagonist's
deficit added and the result clamped to the morph's range.

A `MorphCurve` holds two `Pool`s of contributions, its own and those of its antagonist
(borrowed: only their pulls below neutral come here). Its value is the seed's weighted
sum (or max, or priority) of its own, kept where positive, plus the antagonist's
negative net, clamped to [low, high]; the slope is 0 where the clamp holds. The bounds
it keeps (what is under way, the largest sums possible) let evaluation and keying skip
the work that cannot matter.
"""
from __future__ import annotations

import functools

import numpy as np

from azeec.base.records import record
from azeec.pipeline.combine import InForce, Pool
from azeec.pipeline.ramps import EASE_CODES, POLYNOMIAL_EASES, Contributions, back_in_order, in_order, sorted_unique
from azeec.pipeline.tolerances import EPS, MARGIN, ROUNDING


@record(eq=False, repr=False)
class MorphCurve:
    """A morph's weight over time: its contributions, net of its antagonist's, clamped to its range."""
    morph: str
    own: Contributions          # (Contribution objects are taken too, and stored as columns)
    antagonist: str | None = None
    borrowed: Contributions = ()   # the antagonist's contributions
    low: float = 0.0
    high: float = 1.0
    policy: str = "sum"

    def __post_init__(self):
        self.own, self.borrowed = Contributions.of(self.own), Contributions.of(self.borrowed)

    @functools.cached_property
    def pools(self) -> tuple[Pool, Pool]:
        """Its own contributions and its antagonist's, each indexed once."""
        return Pool(self.own, self.policy), Pool(self.borrowed, self.policy)

    def _raw_sorted(self, t: np.ndarray, side: float, slopes: bool = True):
        """Value and slope on sorted times; with slopes=False the slope is not computed (None)."""
        mine, theirs = self.pools
        value, slope = mine.net(t, side, slopes)
        if self.antagonist is None:
            return value, slope
        if mine.lowers:   # a negative net of its own goes to the antagonist instead
            probe_v = value if not mine.raises else mine.net(t + side * EPS, side, False)[0]
            keep = probe_v > 0
            value = np.where(keep, value, 0.0)
            slope = np.where(keep, slope, 0.0) if slopes else None
        if theirs.lowers:  # the antagonist's deficit comes here
            bv, bs = theirs.net(t, side, slopes)
            if theirs.raises:
                deficit = theirs.net(t + side * EPS, side, False)[0] < 0
                bv = np.where(deficit, bv, 0.0)
                bs = np.where(deficit, bs, 0.0) if slopes else None
            value = value - bv
            slope = slope - bs if slopes else None
        return value, slope

    def raw(self, t, side: float = 1.0):
        """The combined weight before clamping: own net plus the antagonist's deficit."""
        t, order = in_order(t)
        return back_in_order(order, *self._raw_sorted(t, side))

    def raw_value(self, t) -> np.ndarray:
        """raw(t)'s value alone."""
        t, order = in_order(t)
        return back_in_order(order, self._raw_sorted(t, 1.0, False)[0])[0]

    def eval(self, t, side: float = 1.0):
        """Value and one-sided slope of the morph weight as a viewer should show it."""
        t, order = in_order(t)
        value, slope = self._raw_sorted(t, side)
        if self.may_leave_range():
            near = np.flatnonzero(self.may_leave_at(t))
            if len(near):
                probe, _ = self._raw_sorted(t[near] + side * EPS, side)
                slope[near] = np.where((probe > self.high) | (probe < self.low), 0.0, slope[near])
        return back_in_order(order, np.clip(value, self.low, self.high), slope)

    def value(self, t) -> np.ndarray:
        """eval(t)'s value alone: no slope, and no probe for where the clamp holds."""
        t, order = in_order(t)
        return back_in_order(order, np.clip(self._raw_sorted(t, 1.0, False)[0], self.low, self.high))[0]

    def knots(self) -> list[float]:
        return self._knots.tolist()

    @functools.cached_property
    def _knots(self) -> np.ndarray:
        """Kept as an array: as a tuple of floats, 60 MB at 100,000 applications."""
        return sorted_unique(np.concatenate([pool.ramps[:, :2] for pool in self.pools]))

    def support(self, t: np.ndarray) -> np.ndarray:
        """Which of the sorted times t fall where some contribution is under way
        (outside, every envelope is neutral)."""
        inside = np.zeros(len(t), dtype=bool)
        inside[self.support_at(t)] = True
        return inside

    def support_at(self, t: np.ndarray) -> np.ndarray:
        """The indices of the sorted times t that `support` holds, increasing: made from the
        stretches' index ranges, so a curve under way on a small part of a long animation
        costs that part."""
        return run_members(*self.support_runs(t))

    def support_runs(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """support_at's indices as runs of consecutive ones (curves.runs), not made one by one."""
        starts, ends = self._stretches
        lo = np.searchsorted(t, starts - MARGIN, "left")
        hi = np.searchsorted(t, ends + MARGIN, "right")
        return runs(lo, hi)

    def frames_under_way(self, fps: float) -> int:
        """How many frames at `fps` support_at would hold (to within one a stretch: the
        frames' float32 rounding), counted from the stretches alone: --sample's budget
        (E116) is checked before any frame is made."""
        starts, ends = self._stretches
        first = np.ceil((starts - MARGIN) * fps - 1e-9)
        last = np.floor((ends + MARGIN) * fps + 1e-9)
        return int(np.maximum(0, last - np.maximum(first, 0) + 1).sum())

    @functools.cached_property
    def _stretches(self) -> tuple[np.ndarray, np.ndarray]:
        """Starts and ends of the stretches of time some contribution covers (touching
        contributions make one stretch)."""
        (a, b, _), (ba, bb, _) = (pool.spans for pool in self.pools)
        a, b = np.concatenate([a, ba]), np.concatenate([b, bb])
        if not len(a):
            return a, b
        order = np.lexsort((b, a))
        a, b = a[order], b[order]
        reach = np.maximum.accumulate(b)
        new = np.concatenate(([True], a[1:] > reach[:-1]))     # a stretch starts after all before it end
        last = np.concatenate((new[1:], [True]))
        return a[new], reach[last]

    @functools.cached_property
    def _extremes(self) -> tuple[float, float]:
        """Bounds on the combined weight: the largest sums of positive and of
        negative weights in force at once (a sweep over start and end events)."""
        def peak(w, a, b):
            """The highest level of a running sum over start (+w) and end (-w) events,
            in time order, ends before starts at the same time."""
            if not len(w):
                return 0.0
            times, deltas = np.stack([a, b], axis=1).reshape(-1), np.stack([w, -w], axis=1).reshape(-1)
            order = np.lexsort((deltas, times))
            return max(0.0, float(np.max(np.cumsum(deltas[order]))))
        (a, b, w), (ba, bb, bw) = (pool.spans for pool in self.pools)
        a, b, w = np.concatenate([a, ba]), np.concatenate([b, bb]), np.concatenate([w, -bw])   # the antagonist's against it
        up, down = w > 0, w < 0
        return -peak(-w[down], a[down], b[down]), peak(w[up], a[up], b[up])

    @functools.cached_property
    def _pulls(self) -> tuple[InForce, InForce]:
        """The raising and the lowering weights under way (the antagonist's counted
        against the morph, as in the sum)."""
        (a, b, w), (ba, bb, bw) = (pool.spans for pool in self.pools)
        starts, ends, pull = np.concatenate([a, ba]), np.concatenate([b, bb]), np.concatenate([w, -bw])
        return InForce(starts, ends, np.maximum(pull, 0.0)), InForce(starts, ends, np.minimum(pull, 0.0))

    def may_pass(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the weights under way could take the sum above the morph's range, and below."""
        up, down = self._pulls
        above = up(t) > self.high + ROUNDING
        if self.antagonist is None:
            return above, down(t) < self.low - ROUNDING
        return above, np.zeros_like(above)

    def may_leave_at(self, t: np.ndarray) -> np.ndarray:
        """Where the weights under way could take the sum out of the morph's range (elsewhere
        the clamp cannot hold, and neither slopes nor warnings need it)."""
        above, below = self.may_pass(t)
        return above | below

    def may_leave_range(self) -> bool:
        low, high = self._extremes
        return high > self.high + ROUNDING or (low < self.low - ROUNDING and self.antagonist is None)

    @functools.cached_property
    def plain(self) -> bool:
        """The curve is the plain sum of its ramps: a sum of one sign within range,
        which bends only at its knots."""
        mixed = [bool(np.any(pool.weights > 0) and np.any(pool.weights < 0)) for pool in (self.own, self.borrowed)]
        return not (self.may_leave_range() or (self.antagonist and any(mixed)) or self.policy != "sum")

    @functools.cached_property
    def curved_ramps(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted starts and sorted ends of the ramps no cubic segment reproduces."""
        rows = np.concatenate([pool.ramps for pool in self.pools])
        polynomial = np.isin(rows[:, 4], [EASE_CODES[e] for e in POLYNOMIAL_EASES])
        spans = rows[~polynomial & (rows[:, 1] > rows[:, 0]) & (rows[:, 3] != rows[:, 2])]
        return np.sort(spans[:, 0]), np.sort(spans[:, 1])

    @functools.cached_property
    def moving_ramps(self) -> tuple[np.ndarray, np.ndarray]:
        """The starts of the ramps that move its weight, sorted, and the latest end of those
        begun so far (what a stretch of time can see of them is two searches away)."""
        return moving_ramps(np.concatenate([pool.ramps for pool in self.pools]))

    def overlapping_pairs(self):
        """Pairs of its own contributions that overlap in time (where max or priority
        has something to decide), found lazily."""
        return self.pools[0].overlapping_pairs()

    def release(self) -> None:
        """Let go of every index built over its contributions (a lean compile, once its keys
        are placed): asked again, each is rebuilt."""
        release(self)

    def sources(self) -> Contributions:
        """Its own contributions, then its antagonist's."""
        return Contributions.concat((self.own, self.borrowed))


def release(curve) -> None:
    """Drop a curve's cached properties (functools.cached_property keeps them in its __dict__)."""
    for name, member in vars(type(curve)).items():
        if isinstance(member, functools.cached_property):
            curve.__dict__.pop(name, None)


def moving_ramps(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of ramp rows (t0, t1, v0, v1, ease), the sorted starts of those that move, and the
    running maximum of their ends in that order."""
    spans = rows[rows[:, 3] != rows[:, 2], :2]
    spans = spans[np.argsort(spans[:, 0], kind="stable")]
    return spans[:, 0].copy(), np.maximum.accumulate(spans[:, 1]) if len(spans) else spans[:, 1].copy()


def runs(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The union of the integer ranges [lo, hi) (lo increasing), as runs of consecutive
    integers: each run's first (int32: key indices, far below 2^31) and where each run's
    integers start in the union, then how many there are (int64)."""
    keep = hi > lo
    lo, hi = lo[keep], np.maximum.accumulate(hi[keep]) if keep.any() else hi[keep]
    if not len(lo):
        return np.zeros(0, dtype=np.int32), np.zeros(1, dtype=np.int64)
    new = np.concatenate(([True], lo[1:] > hi[:-1]))            # a range not joined to those before
    last = np.concatenate((new[1:], [True]))
    lo, hi = lo[new].astype(np.int32), hi[last].astype(np.int32)
    return lo, np.concatenate(([0], np.cumsum(hi - lo, dtype=np.int64)))


def runs_of(at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The increasing (distinct) integers `at` as runs (those of `runs`)."""
    at = np.asarray(at)
    n = len(at)
    if not n:
        return np.zeros(0, dtype=np.int32), np.zeros(1, dtype=np.int64)
    first = int(at[0])
    if int(at[-1]) - first == n - 1:            # one run (they increase)
        return np.array([first], dtype=np.int32), np.array([0, n], dtype=np.int64)
    starts = ((at[1:] - at[:-1]) != 1).nonzero()[0] + 1                   # where a run starts, after the first
    firsts = np.empty(len(starts) + 1, dtype=np.int32)
    firsts[0], firsts[1:] = first, at[starts]
    offsets = np.empty(len(starts) + 2, dtype=np.int64)
    offsets[0], offsets[1:-1], offsets[-1] = 0, starts, n
    return firsts, offsets


def run_members(firsts: np.ndarray, offsets: np.ndarray, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """The integers of runs (those of `runs`) from the lo-th to the hi-th, increasing (int32)."""
    hi = int(offsets[-1]) if hi is None else hi
    if hi <= lo:
        return np.zeros(0, dtype=np.int32)
    if len(firsts) == 1:
        return np.arange(int(firsts[0]) + lo, int(firsts[0]) + hi, dtype=np.int32)
    if lo == 0 and hi == offsets[-1]:           # all of them
        r0, r1, counts = 0, len(firsts), offsets[1:] - offsets[:-1]
    else:
        r0 = int(offsets.searchsorted(lo, "right")) - 1
        r1 = int(offsets.searchsorted(hi, "left"))       # runs r0 .. r1 - 1 hold them
        counts = np.minimum(offsets[r0 + 1:r1 + 1], hi) - np.maximum(offsets[r0:r1], lo)
    base = (firsts[r0:r1] - offsets[r0:r1] + lo).astype(np.int32)     # each integer less its place from lo
    return base.repeat(counts) + np.arange(hi - lo, dtype=np.int32)


def ranges(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The integers in the union of [lo, hi) (lo increasing), increasing, as int32 (key
    indices, far below 2^31: half the memory of a long curve's)."""
    return run_members(*runs(lo, hi))
