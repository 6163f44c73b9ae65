"""Motion curves: eased moves of a morph weight over time, and their sums.

A curve is built from `Ramp`s (one eased move from v0 to v1 over [t0, t1]);
an `Envelope` strings ramps together with holds in between; a `MorphCurve`
is the seed's weighted sum of every envelope that drives one morph, with the
negative part of its antagonist added and the result clamped to the morph's
range. Everything evaluates on numpy arrays, value and slope (per second).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from azeec.data import vocab

EPS = 1e-6   # one-sided probes: wider than float32 time rounding (~1e-7 s)


def _linear(s):
    return s, np.ones_like(s)


def _cubic(s):
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


def _sine(s):
    return 0.5 - 0.5 * np.cos(math.pi * s), 0.5 * math.pi * np.sin(math.pi * s)


def _quintic(s):
    return s ** 3 * (s * (6.0 * s - 15.0) + 10.0), 30.0 * s * s * (s - 1.0) ** 2


# Each ease maps s in [0, 1] to [0, 1] with f(0) = 0, f(1) = 1; (value, slope).
EASES = dict(zip(vocab.EASES, (_linear, _cubic, _sine, _quintic), strict=True))
EASE_CODES = {name: i for i, name in enumerate(EASES)}
POLYNOMIAL_EASES = ("linear", "cubic")   # a cubic Hermite segment reproduces these exactly


@dataclass(slots=True)
class Ramp:
    t0: float
    t1: float
    v0: float
    v1: float
    ease: str = "cubic"

    def eval(self, t: np.ndarray):
        span = self.t1 - self.t0
        s = np.clip((t - self.t0) / span, 0.0, 1.0) if span > 0 else np.ones_like(t)
        f, df = EASES[self.ease](s)
        value = self.v0 + (self.v1 - self.v0) * f
        slope = (self.v1 - self.v0) * df / span if span > 0 else np.zeros_like(t)
        return value, slope


@dataclass(slots=True)
class Envelope:
    """Ramps in time order; the value holds between them, and is neutral (0)
    before the first and after the last (every motion starts and ends there)."""
    ramps: tuple[Ramp, ...]
    start: float = field(init=False)     # kept, not derived on each use: long utterances ask often
    end: float = field(init=False)

    def __post_init__(self):
        self.start, self.end = self.ramps[0].t0, self.ramps[-1].t1

    def eval_slice(self, t: np.ndarray, side: float = 1.0):
        """(lo, hi, value, slope) over the sorted times t[lo:hi] the envelope
        can touch; outside that slice both are zero."""
        lo = int(np.searchsorted(t, self.start - 2 * EPS, "left"))
        hi = int(np.searchsorted(t, self.end + 2 * EPS, "right"))
        part = t[lo:hi]
        probe = part + side * EPS
        value = np.zeros_like(part)
        slope = np.zeros_like(part)
        for ramp in self.ramps:
            after = probe >= ramp.t0
            inside = after & (probe < ramp.t1)
            v, s = ramp.eval(part)
            value = np.where(after, v, value)
            slope = np.where(inside, s, np.where(after, 0.0, slope))
        return lo, hi, value, slope

    def eval(self, t: np.ndarray, side: float = 1.0):
        """Value and one-sided slope (side +1: right, -1: left) at sorted times t."""
        return _widen(t, self.eval_slice, side)


@dataclass(slots=True)
class Contribution:
    """One rule's say on one morph: its envelope and where it came from."""
    envelope: Envelope
    weight: float
    rule: str
    origin: str
    block: str
    priority: float = 0.0
    span: object = None        # the rule application's Span, where diagnostics point

    def presence_slice(self, t: np.ndarray, side: float = 1.0):
        """How far the envelope is in, 0..1 (its value over its apex weight)."""
        lo, hi, v, s = self.envelope.eval_slice(t, side)
        w = abs(self.weight) or 1.0
        return lo, hi, np.clip(np.abs(v) / w, 0.0, 1.0), np.sign(v) * s / w

    def presence(self, t: np.ndarray, side: float = 1.0):
        return _widen(t, self.presence_slice, side)


def _widen(t, sliced, side: float):
    """A sliced evaluation spread over all of t, zero outside the slice."""
    t = np.asarray(t, dtype=float)
    value, slope = np.zeros_like(t), np.zeros_like(t)
    lo, hi, v, s = sliced(t, side)
    value[lo:hi], slope[lo:hi] = v, s
    return value, slope


POLICIES = vocab.POLICIES


def combine(contributions, t: np.ndarray, side: float, policy: str = "sum"):
    """Value and slope of several contributions to one morph under a policy,
    at sorted times t.

    sum: the seed's weighted sum. max: the strongest positive contribution.
    priority: each priority level masks the levels below it by one minus its
    presence, so a higher rule takes the morph over as it rises and hands it
    back as it falls.
    """
    value = np.zeros_like(t)
    slope = np.zeros_like(t)
    if not contributions:
        return value, slope
    if policy == "sum":
        for c in contributions:
            lo, hi, v, s = c.envelope.eval_slice(t, side)
            value[lo:hi] += v
            slope[lo:hi] += s
        return value, slope
    if policy == "max":
        # the strongest raise plus the strongest pull below neutral (which an
        # antagonist may take), so max never turns a negative weight into nothing
        for sign in (1.0, -1.0):
            v_best, s_best = np.zeros_like(t), np.zeros_like(t)
            best = np.zeros_like(t)   # the winners' magnitudes just beside t, on the chosen side
            for c in contributions:
                if (c.weight > 0) != (sign > 0):
                    continue
                lo, hi, v, s = c.envelope.eval_slice(t, side)
                pv = sign * c.envelope.eval(t[lo:hi] + side * EPS, side)[0]
                better = pv > best[lo:hi]
                v_best[lo:hi] = np.where(better, v, v_best[lo:hi])
                s_best[lo:hi] = np.where(better, s, s_best[lo:hi])
                best[lo:hi] = np.where(better, pv, best[lo:hi])
            value += v_best
            slope += s_best
        return value, slope
    if policy == "priority":
        mask = np.ones_like(t)
        mask_slope = np.zeros_like(t)
        for level in sorted({c.priority for c in contributions}, reverse=True):
            members = [c for c in contributions if c.priority == level]
            lv, ls = combine(members, t, side, "sum")
            value += mask * lv
            slope += mask * ls + mask_slope * lv
            presence = np.zeros_like(t)
            presence_slope = np.zeros_like(t)
            best = np.full_like(t, -1.0)
            for c in members:
                lo, hi, p, ps = c.presence_slice(t, side)
                pp = c.presence(t[lo:hi] + side * EPS, side)[0]
                better = pp > best[lo:hi]
                presence[lo:hi] = np.where(better, p, presence[lo:hi])
                presence_slope[lo:hi] = np.where(better, ps, presence_slope[lo:hi])
                best[lo:hi] = np.where(better, pp, best[lo:hi])
            mask, mask_slope = mask * (1.0 - presence), mask_slope * (1.0 - presence) - mask * presence_slope
        return value, slope
    raise ValueError(f"unknown combination policy {policy!r}")


class RampTable:
    """Every ramp of a set of contributions in arrays, for the sum policy.

    An envelope starts and ends at neutral and its ramps join end to start,
    so it equals the sum of its ramps' rises, each (v1 - v0) * ease(s) with s
    clamped to [0, 1]. The sum over many contributions is then one cumulative
    sum for the finished ramps plus the few ramps under way at each time.
    """

    def __init__(self, contributions):
        rows = np.array([(r.t0, r.t1, r.v1 - r.v0, EASE_CODES[r.ease])
                         for c in contributions for r in c.envelope.ramps if r.v1 != r.v0], dtype=float).reshape(-1, 4)
        self.t0, self.t1, self.rise = (np.ascontiguousarray(rows[:, k]) for k in range(3))
        self.ease = rows[:, 3].astype(np.int8)
        by_end = np.argsort(self.t1, kind="stable")
        self.ends_sorted = self.t1[by_end]
        self.done = np.concatenate(([0.0], np.cumsum(self.rise[by_end])))

    def eval(self, t: np.ndarray, side: float):
        """Value and one-sided slope at sorted times t."""
        probe = t + side * EPS
        value = self.done[np.searchsorted(self.ends_sorted, probe, "right")]
        slope = np.zeros_like(t)
        if not len(self.t0):
            return _snap(value), slope
        lo = np.searchsorted(probe, self.t0, "left")     # first time with probe >= t0
        hi = np.searchsorted(probe, self.t1, "left")     # first time with probe >= t1
        counts = np.maximum(hi - lo, 0)
        total = int(counts.sum())
        if total == 0:
            return _snap(value), slope
        which = np.repeat(np.arange(len(counts)), counts)
        offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        at = lo[which] + offsets
        span = self.t1[which] - self.t0[which]
        safe = np.where(span > 0, span, 1.0)
        u = np.clip((t[at] - self.t0[which]) / safe, 0.0, 1.0)
        f, df = np.zeros_like(u), np.zeros_like(u)
        codes = self.ease[which]
        for name, code in EASE_CODES.items():
            sel = codes == code
            if sel.any():
                f[sel], df[sel] = EASES[name](u[sel])
        rise = self.rise[which]
        n = len(t)
        value = value + np.bincount(at, weights=rise * f, minlength=n)
        slope = slope + np.bincount(at, weights=np.where(span > 0, rise * df / safe, 0.0), minlength=n)
        return _snap(value), slope


def _snap(value: np.ndarray) -> np.ndarray:
    """A finished envelope's rises cancel to zero up to rounding; make it exact."""
    return np.where(np.abs(value) < 1e-12, 0.0, value)


class Pool:
    """Contributions indexed by time, so an evaluation only visits the ones
    that overlap the times asked for (long utterances have thousands)."""

    def __init__(self, contributions):
        self.items = sorted(contributions, key=lambda c: (c.envelope.start, c.envelope.end))
        self.starts = np.array([c.envelope.start for c in self.items])
        self.ends = np.array([c.envelope.end for c in self.items])
        self.reach = np.maximum.accumulate(self.ends) if len(self.items) else self.ends

    def overlapping(self, a: float, b: float) -> list[Contribution]:
        if not self.items:
            return []
        hi = int(np.searchsorted(self.starts, b + 4 * EPS, "right"))
        lo = int(np.searchsorted(self.reach, a - 4 * EPS, "left"))
        if lo >= hi:
            return []
        return [self.items[i] for i in lo + np.flatnonzero(self.ends[lo:hi] >= a - 4 * EPS)]


class InForce:
    """A sum over the contributions under way at sorted times (their ends included,
    with a margin): lets a test that only matters where contributions overlap, or
    where their weights could pass a bound, run only there."""

    def __init__(self, starts: np.ndarray, ends: np.ndarray, amounts: np.ndarray):
        by_start, by_end = np.argsort(starts, kind="stable"), np.argsort(ends, kind="stable")
        self.starts, self.ends = starts[by_start], ends[by_end]
        self.began = np.concatenate(([0.0], np.cumsum(amounts[by_start])))
        self.ended = np.concatenate(([0.0], np.cumsum(amounts[by_end])))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return (self.began[np.searchsorted(self.starts, t + 4 * EPS, "right")]
                - self.ended[np.searchsorted(self.ends, t - 4 * EPS, "left")])


def sorted_unique(a) -> np.ndarray:
    """np.unique for float times; numpy's own imports numpy.ma on first use, a
    few per cent of a one-sign compile."""
    a = np.sort(np.asarray(a, dtype=float).reshape(-1))
    if len(a) < 2:
        return a
    return a[np.concatenate(([True], a[1:] != a[:-1]))]


def _sorted(t):
    """Sorted float times, and how to put results back in the caller's order."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.size < 2 or np.all(t[1:] >= t[:-1]):
        return t, None
    order = np.argsort(t, kind="stable")
    return t[order], order


def _unsort(order, *arrays):
    if order is None:
        return arrays
    out = []
    for a in arrays:
        back = np.empty_like(a)
        back[order] = a
        out.append(back)
    return tuple(out)


@dataclass(frozen=True)
class MorphCurve:
    morph: str
    own: tuple[Contribution, ...]
    antagonist: str | None = None
    borrowed: tuple[Contribution, ...] = ()   # the antagonist's contributions
    low: float = 0.0
    high: float = 1.0
    policy: str = "sum"

    @functools.cached_property
    def _pools(self) -> tuple[Pool, Pool]:
        return Pool(self.own), Pool(self.borrowed)

    @functools.cached_property
    def _tables(self) -> tuple[RampTable, RampTable]:
        return RampTable(self.own), RampTable(self.borrowed)

    @functools.cached_property
    def _clusters(self):
        """For max and priority: contributions alone in time combine as a plain
        sum (a ramp table); only groups that overlap need the policy."""
        out = []
        for pool in (self.own, self.borrowed):
            groups: list[list[Contribution]] = []
            reach = -np.inf
            for c in sorted(pool, key=lambda c: (c.envelope.start, c.envelope.end)):
                if groups and c.envelope.start < reach:
                    groups[-1].append(c)
                else:
                    groups.append([c])
                reach = max(reach, c.envelope.end)
            alone = RampTable([g[0] for g in groups if len(g) == 1])
            shared = [(min(c.envelope.start for c in g), max(c.envelope.end for c in g), g)
                      for g in groups if len(g) > 1]
            out.append((alone, shared))
        return out

    def net(self, which: int, t: np.ndarray, side: float = 1.0):
        """The combined contributions of the morph (0) or of its antagonist (1)."""
        if self.policy == "sum":
            return self._tables[which].eval(t, side)
        alone, shared = self._clusters[which]
        value, slope = alone.eval(t, side)
        for a, b, group in shared:
            lo = int(np.searchsorted(t, a - 2 * EPS, "left"))
            hi = int(np.searchsorted(t, b + 2 * EPS, "right"))
            if lo < hi:
                v, s = combine(group, t[lo:hi], side, self.policy)
                value[lo:hi] += v
                slope[lo:hi] += s
        return value, slope

    @functools.cached_property
    def _signs(self) -> tuple[set, set]:
        return ({c.weight > 0 for c in self.own}, {c.weight > 0 for c in self.borrowed})

    def _raw_sorted(self, t: np.ndarray, side: float):
        value, slope = self.net(0, t, side)
        if self.antagonist is None:
            return value, slope
        own_signs, borrowed_signs = self._signs
        if False in own_signs:   # a negative net of its own goes to the antagonist instead
            probe_v = value if True not in own_signs else self.net(0, t + side * EPS, side)[0]
            keep = probe_v > 0
            value, slope = np.where(keep, value, 0.0), np.where(keep, slope, 0.0)
        if False in borrowed_signs:  # the antagonist's deficit comes here
            bv, bs = self.net(1, t, side)
            if True in borrowed_signs:
                deficit = self.net(1, t + side * EPS, side)[0] < 0
                bv, bs = np.where(deficit, bv, 0.0), np.where(deficit, bs, 0.0)
            value, slope = value - bv, slope - bs
        return value, slope

    def raw(self, t, side: float = 1.0):
        """The combined weight before clamping: own net plus the antagonist's deficit."""
        t, order = _sorted(t)
        return _unsort(order, *self._raw_sorted(t, side))

    def eval(self, t, side: float = 1.0):
        """Value and one-sided slope of the morph weight as a viewer should show it."""
        t, order = _sorted(t)
        value, slope = self._raw_sorted(t, side)
        if self.may_leave_range():
            near = np.flatnonzero(self._may_leave_at(t))
            if len(near):
                probe, _ = self._raw_sorted(t[near] + side * EPS, side)
                slope[near] = np.where((probe > self.high) | (probe < self.low), 0.0, slope[near])
        return _unsort(order, np.clip(value, self.low, self.high), slope)

    def value(self, t) -> np.ndarray:
        return self.eval(t)[0]

    def knots(self) -> list[float]:
        return list(self._knots)

    def support(self, t: np.ndarray) -> np.ndarray:
        """Which of the sorted times t fall where some contribution is under way
        (outside, every envelope is neutral)."""
        starts, ends = self._stretches
        lo = np.searchsorted(t, starts - 4 * EPS, "left")
        hi = np.searchsorted(t, ends + 4 * EPS, "right")
        marks = np.zeros(len(t) + 1, dtype=np.int64)
        np.add.at(marks, lo, 1)
        np.add.at(marks, hi, -1)
        return np.cumsum(marks[:-1]) > 0

    @functools.cached_property
    def _stretches(self) -> tuple[np.ndarray, np.ndarray]:
        """Starts and ends of the stretches of time some contribution covers (touching
        contributions make one stretch)."""
        (a, b, _), (ba, bb, _) = self._spans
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
    def _knots(self) -> tuple[float, ...]:
        times = [t for c in self.own + self.borrowed for r in c.envelope.ramps for t in (r.t0, r.t1)]
        return tuple(sorted_unique(times).tolist())

    @functools.cached_property
    def _extremes(self) -> tuple[float, float]:
        """Bounds on the combined weight: the largest sums of positive and of
        negative weights in force at once (a sweep over start and end events)."""
        def peak(weights_and_spans):
            """The highest level of a running sum over start (+w) and end (-w) events,
            in time order, ends before starts at the same time."""
            if not weights_and_spans:
                return 0.0
            w, a, b = (np.array(x, dtype=float) for x in zip(*weights_and_spans))
            times, deltas = np.stack([a, b], axis=1).reshape(-1), np.stack([w, -w], axis=1).reshape(-1)
            order = np.lexsort((deltas, times))
            return max(0.0, float(np.max(np.cumsum(deltas[order]))))
        pool = [(c.weight, c.envelope.start, c.envelope.end) for c in self.own]
        pool += [(-c.weight, c.envelope.start, c.envelope.end) for c in self.borrowed]
        high = peak([(w, a, b) for w, a, b in pool if w > 0])
        low = -peak([(-w, a, b) for w, a, b in pool if w < 0])
        return low, high

    @functools.cached_property
    def _in_force(self) -> dict[str, InForce]:
        """Raising and lowering weights under way (the antagonist's counted against the
        morph, as in the sum), and, per pool, contributions of each sign and their number."""
        (a, b, w), (ba, bb, bw) = self._spans
        starts, ends, pull = np.concatenate([a, ba]), np.concatenate([b, bb]), np.concatenate([w, -bw])
        out = {"up": InForce(starts, ends, np.maximum(pull, 0.0)),
               "down": InForce(starts, ends, np.minimum(pull, 0.0)),
               "own": InForce(a, b, np.ones_like(w))}
        for name, (a, b, w) in (("own", self._spans[0]), ("borrowed", self._spans[1])):
            out[name + "+"] = InForce(a[w > 0], b[w > 0], np.ones(int(np.sum(w > 0))))
            out[name + "-"] = InForce(a[w < 0], b[w < 0], np.ones(int(np.sum(w < 0))))
        return out

    @functools.cached_property
    def _spans(self):
        """(starts, ends, weights) arrays of the own and of the borrowed contributions."""
        def arrays(pool):
            return (np.array([c.envelope.start for c in pool], dtype=float),
                    np.array([c.envelope.end for c in pool], dtype=float),
                    np.array([c.weight for c in pool], dtype=float))
        return arrays(self.own), arrays(self.borrowed)

    def _may_pass(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the weights under way could take the sum above the morph's range, and below."""
        above = self._in_force["up"](t) > self.high + 1e-12
        if self.antagonist is None:
            return above, self._in_force["down"](t) < self.low - 1e-12
        return above, np.zeros_like(above)

    def _may_leave_at(self, t: np.ndarray) -> np.ndarray:
        above, below = self._may_pass(t)
        return above | below

    def may_leave_range(self) -> bool:
        low, high = self._extremes
        return high > self.high + 1e-12 or (low < self.low - 1e-12 and self.antagonist is None)

    def grid(self, knots: list[float], samples: int) -> np.ndarray:
        """`samples` + 1 times across each interval between knots, (intervals, samples + 1)."""
        return np.linspace(knots[:-1], knots[1:], samples + 1, axis=1)

    @functools.cached_property
    def _plain(self) -> bool:
        """The curve is the plain sum of its ramps: a sum of one sign within range,
        which bends only at its knots."""
        mixed = [any(c.weight > 0 for c in pool) and any(c.weight < 0 for c in pool)
                 for pool in (self.own, self.borrowed)]
        return not (self.may_leave_range() or (self.antagonist and any(mixed)) or self.policy != "sum")

    @functools.cached_property
    def _curved_ramps(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted starts and sorted ends of the ramps no cubic segment reproduces."""
        spans = [(r.t0, r.t1) for c in self.sources() for r in c.envelope.ramps
                 if r.ease not in POLYNOMIAL_EASES and r.t1 > r.t0 and r.v1 != r.v0]
        return np.sort([a for a, _ in spans]), np.sort([b for _, b in spans])

    def cubic_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Where the curve is one cubic polynomial over [a, b] (a plain sum whose ramps
        under way there are all cubic or linear), so Hermite keys at a and b with the
        curve's slopes reproduce it exactly."""
        if not self._plain:
            return np.zeros(len(a), dtype=bool)
        starts, ends = self._curved_ramps
        under_way = np.searchsorted(starts, b, "left") - np.searchsorted(ends, a, "right")
        return under_way == 0

    def kinks(self, knots: list[float], samples: int = 32) -> list[float]:
        """Times between knots where the curve bends: a sum crossing zero or a
        bound, or (max, priority) one contribution overtaking another. Each test
        runs only over the knot intervals where it can happen."""
        if len(knots) < 2 or self._plain:
            return []       # a sum of one sign within range bends only at its knots
        grid = self.grid(knots, samples)
        middle = 0.5 * (grid[:, 0] + grid[:, -1])      # what is under way is constant inside an interval
        force = self._in_force
        tests = []          # (intervals where it can happen, the function whose sign changes)
        if self.may_leave_range():
            above, below = self._may_pass(middle)
            tests.append((above, lambda x: self.raw(x)[0] - self.high))
            tests.append((below, lambda x: self.raw(x)[0] - self.low))
        if self.antagonist is not None:
            for which, name in enumerate(("own", "borrowed")):
                mixed = (force[name + "+"](middle) > 0) & (force[name + "-"](middle) > 0)
                tests.append((mixed, lambda x, which=which: self.net(which, _sorted(x)[0])[0]))
        found: list[float] = []
        if self.policy in ("max", "priority"):
            for which, name in enumerate(("own", "borrowed")):     # the antagonist's pool combines the same way
                shared = force[name + "+"](middle) + force[name + "-"](middle) > 1.5
                if np.any(shared):
                    found += self._overtakes(grid[np.flatnonzero(shared)], which)
        for where, probe in tests:
            rows = np.flatnonzero(where)
            if not len(rows):
                continue
            part = grid[rows]
            y = probe(part.reshape(-1)).reshape(part.shape)
            sign = np.sign(y)
            r, c = np.nonzero(sign[:, :-1] * sign[:, 1:] < 0)
            found += [_bisect(probe, part[i, j], part[i, j + 1]) for i, j in zip(r, c)]
            # a crossing exactly on a grid point (sums of round weights meet a bound there)
            r, c = np.nonzero((sign[:, 1:-1] == 0) & (sign[:, :-2] * sign[:, 2:] < 0))
            found += [float(part[i, j + 1]) for i, j in zip(r, c)]
        return sorted(found)

    def _overtakes(self, part: np.ndarray, which: int = 0) -> list[float]:
        """(max, priority) Times where the leading contribution changes: the strongest of
        each sign (max), the most present of a priority level (priority). The leader is
        followed over the grid, one contribution at a time over its own span, so the
        cost is that of evaluating each once, not of every overlapping pair."""
        x = part.reshape(-1)            # sorted: the rows are increasing intervals
        pool = (self.own, self.borrowed)[which]
        if self.policy == "max":
            groups = [[c for c in pool if c.weight > 0], [c for c in pool if c.weight < 0]]
            signs = [1.0, -1.0]

            def value(c, t):
                return c.envelope.eval(t)[0]
        else:
            levels = sorted({c.priority for c in pool})
            groups = [[c for c in pool if c.priority == level] for level in levels]
            signs = [1.0] * len(groups)

            def value(c, t):
                return c.presence(t)[0]
        found = []
        for group, sign in zip(groups, signs):
            if len(group) < 2:
                continue
            best = np.zeros_like(x) if self.policy == "max" else np.full_like(x, -1.0)
            lead = np.full(x.shape, -1)
            for k, c in enumerate(group):
                lo = int(np.searchsorted(x, c.envelope.start - 2 * EPS, "left"))
                hi = int(np.searchsorted(x, c.envelope.end + 2 * EPS, "right"))
                if hi <= lo:
                    continue
                v = sign * value(c, x[lo:hi])
                better = v > best[lo:hi]
                best[lo:hi] = np.where(better, v, best[lo:hi])
                lead[lo:hi] = np.where(better, k, lead[lo:hi])
            lead = lead.reshape(part.shape)
            rows, cols = np.nonzero((lead[:, :-1] != lead[:, 1:]) & (lead[:, :-1] >= 0) & (lead[:, 1:] >= 0))
            for i, j in zip(rows, cols):
                c, d = group[lead[i, j]], group[lead[i, j + 1]]

                def probe(t, c=c, d=d):
                    return value(c, t) - value(d, t)
                a, b = part[i, j], part[i, j + 1]
                if probe(np.array([a]))[0] * probe(np.array([b]))[0] < 0:
                    found.append(_bisect(probe, a, b))
        return found

    def overlapping_pairs(self, which: int = 0) -> list[tuple[Contribution, Contribution]]:
        """Pairs of own (0) or borrowed (1) contributions that overlap in time (where max
        or priority has something to decide)."""
        if self.policy == "sum":
            return []
        return list(self.overlapping_pairs_lazily(which))

    def overlapping_pairs_lazily(self, which: int = 0):
        if self.policy == "sum":
            return
        pool = self._pools[which]
        position = {id(c): i for i, c in enumerate(pool.items)}
        for i, c in enumerate(pool.items):
            for d in pool.overlapping(c.envelope.start, c.envelope.end):
                if position[id(d)] > i:
                    yield c, d

    def sources(self) -> tuple[Contribution, ...]:
        return self.own + self.borrowed


@dataclass(frozen=True)
class CorrectiveCurve:
    """A combination shape's weight: the product of its AUs' final (combined, clamped)
    curves, as FACS-based rigs drive correctives (docs/avatar.md). It offers a
    MorphCurve's interface, so keys and export treat it as one more morph."""
    morph: str                           # the corrective's name, e.g. "AU1+AU4"
    factors: tuple[MorphCurve, ...]      # one per AU, in the corrective's order
    policy: str = "product"
    low: float = 0.0
    high: float = 1.0
    own: tuple[Contribution, ...] = ()
    borrowed: tuple[Contribution, ...] = ()

    @property
    def aus(self) -> tuple[str, ...]:
        return tuple(f.morph for f in self.factors)

    def eval(self, t, side: float = 1.0):
        """Value and one-sided slope: the product rule over the factors' own one-sided slopes."""
        t, order = _sorted(t)
        parts = [f.eval(t, side) for f in self.factors]
        value = np.ones_like(t)
        for v, _ in parts:
            value = value * v
        slope = np.zeros_like(t)
        for i, (_, s) in enumerate(parts):
            rest = np.ones_like(t)
            for j, (v, _) in enumerate(parts):
                if j != i:
                    rest = rest * v
            slope = slope + s * rest
        return _unsort(order, value, slope)

    def raw(self, t, side: float = 1.0):
        return self.eval(t, side)

    def value(self, t) -> np.ndarray:
        return self.eval(t)[0]

    @functools.cached_property
    def _knots(self) -> tuple[float, ...]:
        return tuple(sorted_unique([k for f in self.factors for k in f.knots()]).tolist())

    def knots(self) -> list[float]:
        return list(self._knots)

    def kinks(self, knots: list[float], samples: int = 32) -> list[float]:
        """It bends where a factor does."""
        return sorted({k for f in self.factors for k in f.kinks(f.knots(), samples)})

    def support(self, t: np.ndarray) -> np.ndarray:
        """Where every factor is under way (elsewhere one of them, and so the product, is 0)."""
        inside = np.ones(len(t), dtype=bool)
        for f in self.factors:
            inside &= f.support(t)
        return inside

    def cubic_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.zeros(len(a), dtype=bool)      # a product of cubics is of higher degree

    def may_leave_range(self) -> bool:
        return False

    def grid(self, knots: list[float], samples: int) -> np.ndarray:
        return np.linspace(knots[:-1], knots[1:], samples + 1, axis=1)

    def overlapping_pairs(self) -> list:
        return []

    def sources(self) -> tuple[Contribution, ...]:
        return tuple(c for f in self.factors for c in f.sources())


def _bisect(f, lo: float, hi: float) -> float:
    flo = f(np.array([lo]))[0]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fm = f(np.array([mid]))[0]
        if (fm < 0) == (flo < 0):
            lo, flo = mid, fm
        else:
            hi = mid
        if hi - lo < 1e-10:
            break
    return 0.5 * (lo + hi)


def hermite(t: np.ndarray, t0: float, t1: float, v0: float, v1: float, m0: float, m1: float) -> np.ndarray:
    """The glTF CUBICSPLINE segment between two keys (slopes per second)."""
    h = t1 - t0
    s = (t - t0) / h
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * v0 + h * (s3 - 2 * s2 + s) * m0
            + (-2 * s3 + 3 * s2) * v1 + h * (s3 - s2) * m1)
