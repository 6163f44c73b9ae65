"""Eases and ramps: one eased move of a morph weight, and the envelopes built of them.

A `Ramp` moves from v0 to v1 over [t0, t1] along an ease; an `Envelope` strings ramps
together with holds in between, neutral (0) before the first and after the last; a
`Contribution` is one rule's envelope on one morph. Everything evaluates on numpy
arrays, value and one-sided slope (per second); times are sorted unless said otherwise.
"""
from __future__ import annotations

import math
from array import array
from dataclasses import field

import numpy as np

from azeec.base.records import record
from azeec.data import motions
from azeec.pipeline.tolerances import EPS, REACH


def _linear(s):
    return s, np.ones_like(s)


def _cubic_value(s):
    return s * s * (3.0 - 2.0 * s)


def _cubic(s):
    return _cubic_value(s), 6.0 * s * (1.0 - s)


def _sine_value(s):
    return 0.5 - 0.5 * np.cos(math.pi * s)


def _sine(s):
    return _sine_value(s), 0.5 * math.pi * np.sin(math.pi * s)


def _quintic_value(s):
    return s ** 3 * (s * (6.0 * s - 15.0) + 10.0)


def _quintic(s):
    return _quintic_value(s), 30.0 * s * s * (s - 1.0) ** 2


# Each ease maps s in [0, 1] to [0, 1] with f(0) = 0, f(1) = 1; (value, slope), and the value alone.
EASES = dict(zip(motions.EASES, (_linear, _cubic, _sine, _quintic), strict=True))
EASE_VALUES = dict(zip(motions.EASES, (lambda s: s, _cubic_value, _sine_value, _quintic_value), strict=True))
EASE_CODES = {name: i for i, name in enumerate(EASES)}
EASE_NAME = tuple(EASES)
POLYNOMIAL_EASES = ("linear", "cubic")   # a cubic Hermite segment reproduces these exactly


@record(slots=True, repr=False)
class Ramp:
    """One eased move of a morph's weight, from v0 at t0 to v1 at t1."""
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


@record(slots=True, repr=False)
class Envelope:
    """Ramps in time order; the value holds between them, and is neutral (0)
    before the first and after the last (every motion starts and ends there)."""
    ramps: tuple[Ramp, ...]
    start: float = field(init=False)     # kept, not derived on each use: long utterances ask often
    end: float = field(init=False)
    in_order: bool = field(init=False)   # the ramps start in time order (motion.py's always do)

    def __post_init__(self):
        ramps = self.ramps
        self.start, self.end = ramps[0].t0, ramps[-1].t1
        if len(ramps) == 2:         # most envelopes: an onset and an offset
            self.in_order = ramps[0].t0 <= ramps[1].t0
        else:
            starts = [r.t0 for r in ramps]
            self.in_order = all(a <= b for a, b in zip(starts, starts[1:]))

    def eval_slice(self, t: np.ndarray, side: float = 1.0):
        """(lo, hi, value, slope) over the sorted times t[lo:hi] the envelope
        can touch; outside that slice both are zero. At each time the last ramp begun
        just beside it holds: with the ramps in time order, each ramp is evaluated only
        on the times up to the next one's start."""
        lo = int(np.searchsorted(t, self.start - REACH, "left"))
        hi = int(np.searchsorted(t, self.end + REACH, "right"))
        part = t[lo:hi]
        probe = part + side * EPS
        value = np.zeros_like(part)
        slope = np.zeros_like(part)
        if not self.in_order:
            for ramp in self.ramps:
                after = probe >= ramp.t0
                inside = after & (probe < ramp.t1)
                v, s = ramp.eval(part)
                value = np.where(after, v, value)
                slope = np.where(inside, s, np.where(after, 0.0, slope))
            return lo, hi, value, slope
        cuts = np.searchsorted(probe, [r.t0 for r in self.ramps], "left").tolist() + [len(part)]
        for ramp, a, b in zip(self.ramps, cuts, cuts[1:]):
            if a < b:
                value[a:b], s = ramp.eval(part[a:b])
                slope[a:b] = np.where(probe[a:b] < ramp.t1, s, 0.0)
        return lo, hi, value, slope

    def eval(self, t: np.ndarray, side: float = 1.0):
        """Value and one-sided slope (side +1: right, -1: left) at sorted times t."""
        return widen(t, self.eval_slice, side)


@record(slots=True, repr=False)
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
        return widen(t, self.presence_slice, side)


class Contributions:
    """Contributions to one morph as columns: every ramp a row (t0, t1, v0, v1, ease code),
    each contribution's rows a range of them, its weight, and an index into `sources`
    (rule, origin, block label, priority, span: one tuple per face block, shared by its
    morphs; an origin None is str(span)). A `Contribution` object is made only when one is
    asked for (a diagnostic, the trace, max and priority): at 100,000 applications a million
    of them, with their envelopes and ramps, were most of the schedule's memory."""
    __slots__ = ("rows", "offsets", "weights", "which", "sources")

    def __init__(self, rows: np.ndarray, offsets: np.ndarray, weights: np.ndarray, which: np.ndarray,
                 sources):
        self.rows, self.offsets, self.weights, self.which, self.sources = rows, offsets, weights, which, sources

    @classmethod
    def of(cls, items) -> Contributions:
        """From Contribution objects (tests, and curves built from others)."""
        if isinstance(items, Contributions):
            return items
        items = tuple(items)
        rows = np.array([(r.t0, r.t1, r.v0, r.v1, EASE_CODES[r.ease]) for c in items for r in c.envelope.ramps],
                        dtype=float).reshape(-1, 5)
        counts = [len(c.envelope.ramps) for c in items]
        return cls(rows, np.concatenate(([0], np.cumsum(counts, dtype=np.int64))),
                   np.array([c.weight for c in items], dtype=float), np.arange(len(items), dtype=np.int64),
                   [(c.rule, c.origin, c.block, c.priority, c.span) for c in items])

    @classmethod
    def concat(cls, parts) -> Contributions:
        """Several sets one after another, in order (a curve's own, then its borrowed)."""
        parts = [cls.of(p) for p in parts]
        if len(parts) == 1:
            return parts[0]
        sources: list = []
        which = []
        for p in parts:
            which.append(p.which + len(sources))
            sources += p.sources
        offsets = [np.zeros(1, dtype=np.int64)]
        base = 0
        for p in parts:
            offsets.append(p.offsets[1:] + base)
            base += len(p.rows)
        return cls(np.concatenate([p.rows for p in parts]).reshape(-1, 5), np.concatenate(offsets),
                   np.concatenate([p.weights for p in parts]), np.concatenate(which).astype(np.int64), sources)

    def __len__(self) -> int:
        return len(self.weights)

    def __getitem__(self, i: int) -> Contribution:
        i = range(len(self))[i]
        a, b = int(self.offsets[i]), int(self.offsets[i + 1])
        ramps = tuple(Ramp(t0, t1, v0, v1, EASE_NAME[int(code)]) for t0, t1, v0, v1, code in self.rows[a:b].tolist())
        rule, origin, block, priority, span = self.sources[int(self.which[i])]
        origin = str(span) if origin is None else origin
        return Contribution(Envelope(ramps), float(self.weights[i]), rule, origin, block, priority, span)

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    @property
    def starts(self) -> np.ndarray:
        """Each contribution's start: its first ramp's t0."""
        return self.rows[self.offsets[:-1], 0]

    @property
    def ends(self) -> np.ndarray:
        """Each contribution's end: its last ramp's t1."""
        return self.rows[self.offsets[1:] - 1, 1]

    def rows_of(self, which: np.ndarray) -> np.ndarray:
        """The ramp rows of the contributions `which` (indices, in any order), theirs in turn."""
        lo = self.offsets[which]
        n = self.offsets[which + 1] - lo
        return self.rows[np.repeat(lo - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))].reshape(-1, 5)

    def select(self, keep: np.ndarray) -> Contributions:
        """The contributions where `keep` holds, in order."""
        keep = np.flatnonzero(keep)
        counts = (self.offsets[1:] - self.offsets[:-1])[keep]
        return Contributions(self.rows_of(keep), np.concatenate(([0], np.cumsum(counts, dtype=np.int64))),
                             self.weights[keep], self.which[keep], self.sources)

    def scaled(self, k: float) -> Contributions:
        """Every weight and ramp level times k."""
        rows = self.rows.copy()
        rows[:, 2:4] *= k
        return Contributions(rows, self.offsets, self.weights * k, self.which, self.sources)


class ContributionsBuilder:
    """Gathers one morph's contributions block by block, as schedule makes them, into flat
    arrays of machine numbers (a tuple a ramp would double the schedule's peak)."""
    __slots__ = ("rows", "counts", "weights", "which")

    def __init__(self):
        self.rows, self.counts, self.weights, self.which = array("d"), array("q"), array("d"), array("q")

    def add(self, ramps, weight: float, source: int) -> None:
        rows = self.rows
        for r in ramps:
            rows.extend((r.t0, r.t1, r.v0, r.v1, EASE_CODES[r.ease]))
        self.counts.append(len(ramps))
        self.weights.append(weight)
        self.which.append(source)

    def build(self, sources) -> Contributions:
        return Contributions(np.frombuffer(self.rows, dtype=float).reshape(-1, 5),
                             np.concatenate(([0], np.cumsum(np.frombuffer(self.counts, dtype=np.int64)))),
                             np.frombuffer(self.weights, dtype=float), np.frombuffer(self.which, dtype=np.int64),
                             sources)


def widen(t, sliced, side: float):
    """A sliced evaluation spread over all of t, zero outside the slice."""
    t = np.asarray(t, dtype=float)
    value, slope = np.zeros_like(t), np.zeros_like(t)
    lo, hi, v, s = sliced(t, side)
    value[lo:hi], slope[lo:hi] = v, s
    return value, slope


def sorted_unique(a) -> np.ndarray:
    """np.unique for float times; numpy's own imports numpy.ma on first use, a
    few per cent of a one-sign compile."""
    a = np.sort(np.asarray(a, dtype=float).reshape(-1))
    if len(a) < 2:
        return a
    return a[np.concatenate(([True], a[1:] != a[:-1]))]


def in_order(t):
    """Sorted float times, and how to put results back in the caller's order."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.size < 2 or np.all(t[1:] >= t[:-1]):
        return t, None
    order = np.argsort(t, kind="stable")
    return t[order], order


def back_in_order(order, *arrays):
    """Results at in_order's sorted times, in the caller's order."""
    if order is None:
        return arrays
    out = []
    for a in arrays:
        back = np.empty_like(a)
        back[order] = a
        out.append(back)
    return tuple(out)


def hermite(t: np.ndarray, t0: float, t1: float, v0: float, v1: float, m0: float, m1: float) -> np.ndarray:
    """The glTF CUBICSPLINE segment between two keys (slopes per second)."""
    h = t1 - t0
    s = (t - t0) / h
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * v0 + h * (s3 - 2 * s2 + s) * m0
            + (-2 * s3 + 3 * s2) * v1 + h * (s3 - s2) * m1)
