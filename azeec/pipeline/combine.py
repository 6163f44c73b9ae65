"""Combining contributions: how several rules' envelopes on one morph make one weight.

Under `sum` (the seed's weighted sum) the envelopes add up; under `max` the strongest
raise and the strongest pull below neutral apply; under `priority` each level masks the
levels below it by one minus its presence. `combine` says this directly; `RampTable`
computes a sum fast over thousands of contributions, and `Pool` is one side of a
morph's contributions (its own, or its antagonist's) indexed once for both.
"""
from __future__ import annotations

import functools

import numpy as np

from azeec.pipeline.ramps import EASE_CODES, EASE_NAME, EASE_VALUES, EASES, Contribution, Contributions, Envelope
from azeec.pipeline.tolerances import EPS, MARGIN, REACH, ROUNDING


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


def table_problems(envelope: Envelope) -> list[str]:
    """What RampTable assumes of every envelope it holds, as the problems found (none:
    it holds). The scheduler's envelopes are built to hold it; the property test
    (tests/test_curves_reference.py) checks it on every envelope of every case it draws.

    1. it starts and ends at neutral: the first ramp's v0 and the last ramp's v1 are 0;
    2. its ramps join: each ramp's v0 is the previous ramp's v1;
    3. its ramps follow each other: t0 <= t1 <= the next ramp's t0, up to one float32 step
       (times are stored as float32, and an oscillation's turns are rounded one by one).
    Then the envelope at t is the sum of its ramps' rises, each (v1 - v0) * ease(s) with
    s clamped to [0, 1]: the finished ones whole, the one under way in part."""
    ramps = envelope.ramps
    problems = []
    if ramps[0].v0 != 0.0 or ramps[-1].v1 != 0.0:
        problems.append("does not start and end at neutral")
    for i, (r, after) in enumerate(zip(ramps, ramps[1:] + (None,))):
        if r.t1 < r.t0:
            problems.append(f"ramp {i} ends before it starts")
        if after is not None and after.v0 != r.v1:
            problems.append(f"ramps {i} and {i + 1} do not join ({r.v1} then {after.v0})")
        if after is not None and after.t0 < r.t1 - float(np.spacing(np.float32(r.t1))):
            problems.append(f"ramps {i} and {i + 1} overlap in time")
    return problems


class RampTable:
    """Every ramp of a set of contributions in arrays, for the sum policy.

    An envelope that holds `table_problems`' invariants equals the sum of its ramps'
    rises, so the sum over many contributions is one cumulative sum for the finished
    ramps plus the few ramps under way at each time. `eval` asks sorted times.
    """

    def __init__(self, rows: np.ndarray):
        """From ramp rows (t0, t1, v0, v1, ease code): Contributions.rows, or some of them."""
        rows = rows[rows[:, 3] != rows[:, 2]]         # a ramp that does not move adds nothing
        self.t0, self.t1 = np.ascontiguousarray(rows[:, 0]), np.ascontiguousarray(rows[:, 1])
        self.rise = rows[:, 3] - rows[:, 2]
        self.ease = rows[:, 4].astype(np.int8)
        by_end = np.argsort(self.t1, kind="stable")
        self.ends_sorted = self.t1[by_end]
        self.done = np.concatenate(([0.0], np.cumsum(self.rise[by_end])))
        # the ramps by start, with the latest end among them so far: the ramps a stretch of
        # time can see are a range of these, found without a pass over every ramp
        self.by_start = np.argsort(self.t0, kind="stable")
        self.starts_sorted = self.t0[self.by_start]
        self.reach = np.maximum.accumulate(self.t1[self.by_start]) if len(self.t0) else self.t1

    def eval(self, t: np.ndarray, side: float, slopes: bool = True):
        """Value and one-sided slope at sorted times t (slope None with slopes=False). Each
        time gets the finished ramps' sum, then the rises of the ramps under way, in the
        ramps' own order (so a value does not depend on the other times asked)."""
        probe = t + side * EPS
        n = len(t)
        if not n:
            return probe, (np.zeros_like(t) if slopes else None)
        first, last = float(probe[0]), float(probe[-1])
        b0, b1 = np.searchsorted(self.ends_sorted, (first, last), "right")
        # the ramps finished at each probe (their ends at or before it): b0, plus those of the
        # ends between whose first probe at or after them is at or before it; the sum of the
        # finished steps only at those probes, so it is a run of each of done's sums
        passed = np.searchsorted(probe, self.ends_sorted[b0:b1], "left")
        value = np.repeat(self.done[b0:b1 + 1], np.diff(passed, prepend=0, append=n))
        slope = np.zeros_like(t) if slopes else None
        # a ramp under way at some probe starts at or before the last and ends after the first
        k0 = int(np.searchsorted(self.reach, first, "right"))
        k1 = int(np.searchsorted(self.starts_sorted, last, "right"))
        if k1 <= k0:
            return _snap(value), slope
        seen = np.sort(self.by_start[k0:k1])
        t0, t1 = self.t0[seen], self.t1[seen]
        lo = np.searchsorted(probe, t0, "left")     # first time with probe >= t0
        hi = np.searchsorted(probe, t1, "left")     # first time with probe >= t1
        counts = np.maximum(hi - lo, 0)
        total = int(counts.sum())
        if total == 0:
            return _snap(value), slope
        # the (ramp, time) pairs ramp by ramp: a ramp's columns repeated over its times, not
        # gathered pair by pair
        at = np.repeat(lo - (np.cumsum(counts) - counts), counts) + np.arange(total)
        span = t1 - t0
        safe = np.where(span > 0, span, 1.0)
        u = np.clip((t[at] - np.repeat(t0, counts)) / np.repeat(safe, counts), 0.0, 1.0)
        codes = self.ease[seen]
        if codes.min() == codes.max():          # one ease (most windows): no masks
            name = EASE_NAME[int(codes[0])]
            f, df = EASES[name](u) if slopes else (EASE_VALUES[name](u), None)
        else:
            f = np.zeros_like(u)
            df = np.zeros_like(u) if slopes else None
            codes = np.repeat(codes, counts)
            for name, code in EASE_CODES.items():
                sel = codes == code
                if sel.any():
                    if slopes:
                        f[sel], df[sel] = EASES[name](u[sel])
                    else:
                        f[sel] = EASE_VALUES[name](u[sel])
        rise = np.repeat(self.rise[seen], counts)
        value = value + np.bincount(at, weights=rise * f, minlength=n)
        if slopes:
            moving = np.repeat(span > 0, counts)
            slope = slope + np.bincount(at, weights=np.where(moving, rise * df / np.repeat(safe, counts), 0.0),
                                        minlength=n)
        return _snap(value), slope


def _snap(value: np.ndarray) -> np.ndarray:
    """A finished envelope's rises cancel to zero up to rounding; make it exact."""
    return np.where(np.abs(value) < ROUNDING, 0.0, value)


class ByTime:
    """Contributions indexed by time, so a search only visits the ones
    that overlap the times asked for (long utterances have thousands)."""

    def __init__(self, contributions):
        self.items = sorted(contributions, key=lambda c: (c.envelope.start, c.envelope.end))
        self.starts = np.array([c.envelope.start for c in self.items])
        self.ends = np.array([c.envelope.end for c in self.items])
        self.reach = np.maximum.accumulate(self.ends) if len(self.items) else self.ends

    def overlapping(self, a: float, b: float) -> list[Contribution]:
        if not self.items:
            return []
        hi = int(np.searchsorted(self.starts, b + MARGIN, "right"))
        lo = int(np.searchsorted(self.reach, a - MARGIN, "left"))
        if lo >= hi:
            return []
        return [self.items[i] for i in lo + np.flatnonzero(self.ends[lo:hi] >= a - MARGIN)]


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
        return (self.began[np.searchsorted(self.starts, t + MARGIN, "right")]
                - self.ended[np.searchsorted(self.ends, t - MARGIN, "left")])


class Pool:
    """One side of a morph's contributions, its own or its antagonist's (borrowed),
    with every index over them built once, when first asked for."""

    def __init__(self, contributions, policy: str):
        self.contributions = Contributions.of(contributions)
        self.policy = policy

    @functools.cached_property
    def items(self) -> tuple[Contribution, ...]:
        """The contributions as objects, made once: what max and priority compare one by one."""
        return tuple(self.contributions)

    @functools.cached_property
    def raises(self) -> bool:
        """Some contribution has a positive weight."""
        return bool(np.any(self.contributions.weights > 0))

    @functools.cached_property
    def lowers(self) -> bool:
        """Some contribution has no positive weight (a pull below neutral)."""
        return bool(np.any(~(self.contributions.weights > 0)))

    @functools.cached_property
    def spans(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(starts, ends, weights) of the contributions, as arrays."""
        c = self.contributions
        return c.starts, c.ends, c.weights

    @functools.cached_property
    def raising(self) -> InForce:
        """How many contributions with a positive weight are under way."""
        a, b, w = self.spans
        return InForce(a[w > 0], b[w > 0], np.ones(int(np.sum(w > 0))))

    @functools.cached_property
    def lowering(self) -> InForce:
        """How many contributions with a negative weight are under way."""
        a, b, w = self.spans
        return InForce(a[w < 0], b[w < 0], np.ones(int(np.sum(w < 0))))

    @property
    def ramps(self) -> np.ndarray:
        """Every ramp of the contributions as a row (t0, t1, v0, v1, ease code)."""
        return self.contributions.rows

    @functools.cached_property
    def table(self) -> RampTable:
        return RampTable(self.ramps)

    @functools.cached_property
    def clusters(self) -> tuple[RampTable, list]:
        """For max and priority: contributions alone in time combine as a plain
        sum (a ramp table); only groups that overlap need the policy."""
        c = self.contributions
        if not len(c):
            return RampTable(c.rows), []
        starts, ends = c.starts, c.ends
        order = np.lexsort((ends, starts))
        reach = np.maximum.accumulate(ends[order])
        joins = np.concatenate(([False], starts[order][1:] < reach[:-1]))   # overlaps one before it
        group = np.cumsum(~joins) - 1
        sizes = np.bincount(group)
        alone = order[sizes[group] == 1]
        shared = []
        for g in np.flatnonzero(sizes > 1).tolist():
            members = order[group == g]
            shared.append((float(starts[members].min()), float(ends[members].max()),
                           [self.items[k] for k in members.tolist()]))
        return RampTable(c.rows_of(alone)), shared

    @functools.cached_property
    def by_time(self) -> ByTime:
        return ByTime(self.items)

    def net(self, t: np.ndarray, side: float = 1.0, slopes: bool = True):
        """The contributions combined under the policy, at sorted times t (with slopes=False,
        the slope is not computed, under sum: None)."""
        if self.policy == "sum":
            return self.table.eval(t, side, slopes)
        alone, shared = self.clusters
        value, slope = alone.eval(t, side)
        for a, b, group in shared:
            lo = int(np.searchsorted(t, a - REACH, "left"))
            hi = int(np.searchsorted(t, b + REACH, "right"))
            if lo < hi:
                v, s = combine(group, t[lo:hi], side, self.policy)
                value[lo:hi] += v
                slope[lo:hi] += s
        return value, slope

    def overlapping_pairs(self):
        """Pairs of contributions that overlap in time (where max or priority has
        something to decide), found lazily: the caller may stop early."""
        if self.policy == "sum":
            return
        index = self.by_time
        position = {id(c): i for i, c in enumerate(index.items)}
        for i, c in enumerate(index.items):
            for d in index.overlapping(c.envelope.start, c.envelope.end):
                if position[id(d)] > i:
                    yield c, d
