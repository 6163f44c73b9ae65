"""Motion curves: eased moves of a morph weight over time, and their sums.

A curve is built from `Ramp`s (one eased move from v0 to v1 over [t0, t1]);
an `Envelope` strings ramps together with holds in between; a `MorphCurve`
is the seed's weighted sum of every envelope that drives one morph, with the
negative part of its antagonist added and the result clamped to the morph's
range. Everything evaluates on numpy arrays, value and slope (per second).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
EASES = {"linear": _linear, "cubic": _cubic, "sine": _sine, "quintic": _quintic}
# Eases that a cubic Hermite segment reproduces exactly.
CUBIC_EXACT = frozenset({"linear", "cubic"})


@dataclass(frozen=True)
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


@dataclass(frozen=True)
class Envelope:
    """Ramps in time order; the value holds between and around them."""
    ramps: tuple[Ramp, ...]

    def eval(self, t: np.ndarray, side: float = 1.0):
        """Value and one-sided slope (side +1: right, -1: left) at times t."""
        t = np.asarray(t, dtype=float)
        probe = t + side * EPS
        value = np.full_like(t, self.ramps[0].v0)
        slope = np.zeros_like(t)
        for ramp in self.ramps:
            after = probe >= ramp.t0
            inside = after & (probe < ramp.t1)
            v, s = ramp.eval(t)
            value = np.where(after, v, value)
            slope = np.where(inside, s, np.where(after, 0.0, slope))
        return value, slope

    def knots(self) -> list[float]:
        return [t for r in self.ramps for t in (r.t0, r.t1)]

    @property
    def start(self) -> float:
        return self.ramps[0].t0

    @property
    def end(self) -> float:
        return self.ramps[-1].t1


@dataclass(frozen=True)
class Contribution:
    """One rule's say on one morph: its envelope and where it came from."""
    envelope: Envelope
    weight: float
    rule: str
    origin: str
    block: str
    priority: float = 0.0

    def presence(self, t: np.ndarray, side: float = 1.0):
        """How far the envelope is in, 0..1 (its value over its apex weight)."""
        v, s = self.envelope.eval(t, side)
        w = abs(self.weight) or 1.0
        return np.clip(np.abs(v) / w, 0.0, 1.0), np.sign(v) * s / w


POLICIES = ("sum", "max", "priority")


def combine(contributions, t: np.ndarray, side: float, policy: str = "sum"):
    """Value and slope of several contributions to one morph under a policy.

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
            v, s = c.envelope.eval(t, side)
            value += v
            slope += s
        return value, slope
    if policy == "max":
        probe = t + side * EPS
        best_probe = np.zeros_like(t)
        for c in contributions:
            v, s = c.envelope.eval(t, side)
            pv, _ = c.envelope.eval(probe, side)
            better = pv > best_probe
            value = np.where(better, v, value)
            slope = np.where(better, s, slope)
            best_probe = np.where(better, pv, best_probe)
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
            probe_best = np.full_like(t, -1.0)
            for c in members:
                p, ps = c.presence(t, side)
                pp, _ = c.presence(t + side * EPS, side)
                better = pp > probe_best
                presence = np.where(better, p, presence)
                presence_slope = np.where(better, ps, presence_slope)
                probe_best = np.where(better, pp, probe_best)
            mask, mask_slope = mask * (1.0 - presence), mask_slope * (1.0 - presence) - mask * presence_slope
        return value, slope
    raise ValueError(f"unknown combination policy {policy!r}")


@dataclass(frozen=True)
class MorphCurve:
    morph: str
    own: tuple[Contribution, ...]
    antagonist: str | None = None
    borrowed: tuple[Contribution, ...] = ()   # the antagonist's contributions
    low: float = 0.0
    high: float = 1.0
    policy: str = "sum"

    def net(self, contributions, t, side=1.0):
        return combine(contributions, np.asarray(t, dtype=float), side, self.policy)

    def raw(self, t: np.ndarray, side: float = 1.0):
        """The combined weight before clamping: own net plus the antagonist's deficit."""
        t = np.asarray(t, dtype=float)
        value, slope = self.net(self.own, t, side)
        if self.antagonist is None:
            return value, slope
        probe_v, _ = self.net(self.own, t + side * EPS, side)
        keep = probe_v > 0
        value, slope = np.where(keep, value, 0.0), np.where(keep, slope, 0.0)
        if self.borrowed:
            bv, bs = self.net(self.borrowed, t, side)
            probe_b, _ = self.net(self.borrowed, t + side * EPS, side)
            deficit = probe_b < 0
            value = value + np.where(deficit, -bv, 0.0)
            slope = slope + np.where(deficit, -bs, 0.0)
        return value, slope

    def eval(self, t: np.ndarray, side: float = 1.0):
        """Value and one-sided slope of the morph weight as a viewer should show it."""
        t = np.asarray(t, dtype=float)
        value, slope = self.raw(t, side)
        probe, _ = self.raw(t + side * EPS, side)
        clamped = (probe > self.high) | (probe < self.low)
        return np.clip(value, self.low, self.high), np.where(clamped, 0.0, slope)

    def value(self, t) -> np.ndarray:
        return self.eval(np.atleast_1d(np.asarray(t, dtype=float)))[0]

    def knots(self) -> list[float]:
        return sorted({k for c in self.own + self.borrowed for k in c.envelope.knots()})

    def kinks(self, knots: list[float], samples: int = 32) -> list[float]:
        """Times between knots where the curve bends: a sum crossing zero or a
        bound, or (max, priority) one contribution overtaking another."""
        if len(knots) < 2:
            return []
        grid = np.linspace(knots[:-1], knots[1:], samples + 1, axis=1)   # (intervals, samples + 1)
        t = grid.reshape(-1)
        probes = []
        raw = self.raw(t)[0]
        if raw.max() > self.high:
            probes.append((lambda x: self.raw(x)[0] - self.high, raw - self.high))
        if raw.min() < self.low:
            probes.append((lambda x: self.raw(x)[0] - self.low, raw - self.low))
        if self.antagonist is not None:
            for pool in (self.own, self.borrowed):
                if pool:
                    f = (lambda x, pool=pool: self.net(pool, x)[0])
                    probes.append((f, None))
        if self.policy != "sum":
            pool = self.own + self.borrowed
            for i, c in enumerate(pool):
                for d in pool[i + 1:]:
                    if self.policy == "max":
                        probes.append((lambda x, c=c, d=d: c.envelope.eval(x)[0] - d.envelope.eval(x)[0], None))
                    elif c.priority == d.priority:
                        probes.append((lambda x, c=c, d=d: c.presence(x)[0] - d.presence(x)[0], None))
        found: list[float] = []
        for probe, y in probes:
            y = (probe(t) if y is None else y).reshape(grid.shape)
            rows, cols = np.nonzero(np.sign(y[:, :-1]) * np.sign(y[:, 1:]) < 0)
            found += [_bisect(probe, grid[r, c], grid[r, c + 1]) for r, c in zip(rows, cols)]
        return sorted(found)

    def sources(self) -> tuple[Contribution, ...]:
        return self.own + self.borrowed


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
