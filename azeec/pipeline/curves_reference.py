"""A small reference evaluator of the scheduled curves, one time at a time.

The curve core (ramps, combine, curves, corrective) is built for speed: ramp
tables, cumulative sums, clusters, bounds that skip work. This module says what
those curves *are*, in plain Python floats, straight from the definitions, so a
property test can hold the fast path to it (tests/test_curves_reference.py) and
the fast path can change without fear. Nothing here is used to compile.

Definitions, at a time t seen from one side (side +1: just after t, -1: just
before), every "just beside" being t + side * EPS:
- a ramp moves from v0 to v1 over [t0, t1] along its ease;
- an envelope is the last ramp that has begun just beside t (0 before the
  first); its slope is that ramp's while it is under way, else 0;
- sum: the envelopes add up;
- max: for raises and for pulls below neutral separately, the contribution
  strongest just beside t gives its value and slope;
- priority: levels from the highest down; each level's sum is scaled by what
  the levels above leave, one minus the presence of their strongest member;
- a morph with an antagonist keeps only a positive net of its own, and takes
  the antagonist's negative net (its deficit) as a raise;
- the result is clamped to the morph's range, its slope 0 where it is clamped
  (a morph with an antagonist only at the top: below neutral is the antagonist's);
- a corrective is the product of its AUs' (clamped) values, its slope by the
  product rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

EPS = 1e-6   # the fast core's probe (pipeline/tolerances.py), written out: this module stands alone


def _ease(name: str, s: float) -> tuple[float, float]:
    if name == "linear":
        return s, 1.0
    if name == "cubic":
        return s * s * (3 - 2 * s), 6 * s * (1 - s)
    if name == "sine":
        return 0.5 - 0.5 * math.cos(math.pi * s), 0.5 * math.pi * math.sin(math.pi * s)
    if name == "quintic":
        return s ** 3 * (6 * s * s - 15 * s + 10), 30 * s * s * (s - 1) ** 2
    raise ValueError(name)


@dataclass(frozen=True)
class RefRamp:
    t0: float
    t1: float
    v0: float
    v1: float
    ease: str

    def at(self, t: float) -> tuple[float, float]:
        span = self.t1 - self.t0
        if span <= 0:
            return self.v1, 0.0
        s = min(max((t - self.t0) / span, 0.0), 1.0)
        f, df = _ease(self.ease, s)
        return self.v0 + (self.v1 - self.v0) * f, (self.v1 - self.v0) * df / span


@dataclass(frozen=True)
class RefContribution:
    ramps: tuple[RefRamp, ...]
    weight: float
    priority: float = 0.0

    @property
    def start(self) -> float:
        return self.ramps[0].t0

    @property
    def end(self) -> float:
        return self.ramps[-1].t1

    def at(self, t: float, side: float) -> tuple[float, float]:
        if not self.start - 2 * EPS <= t <= self.end + 2 * EPS:
            return 0.0, 0.0
        beside = t + side * EPS
        value = slope = 0.0
        for ramp in self.ramps:
            if beside >= ramp.t0:
                value, slope = ramp.at(t)
                if beside >= ramp.t1:
                    slope = 0.0
        return value, slope

    def presence(self, t: float, side: float) -> tuple[float, float]:
        value, slope = self.at(t, side)
        w = abs(self.weight) or 1.0
        sign = (value > 0) - (value < 0)
        return min(max(abs(value) / w, 0.0), 1.0), sign * slope / w


def _sum(pool, t, side):
    value = slope = 0.0
    for c in pool:
        v, s = c.at(t, side)
        value, slope = value + v, slope + s
    return value, slope


def _max(pool, t, side):
    value = slope = 0.0
    for sign in (1.0, -1.0):
        best, pick = 0.0, (0.0, 0.0)
        for c in pool:
            if (c.weight > 0) != (sign > 0) or not c.start - 2 * EPS <= t <= c.end + 2 * EPS:
                continue
            strength = sign * c.at(t + side * EPS, 0.0)[0]     # the value at the probe itself: no second EPS
            if strength > best:
                best, pick = strength, c.at(t, side)
        value, slope = value + pick[0], slope + pick[1]
    return value, slope


def _priority(pool, t, side):
    value = slope = 0.0
    mask, mask_slope = 1.0, 0.0
    for level in sorted({c.priority for c in pool}, reverse=True):
        members = [c for c in pool if c.priority == level]
        lv, ls = _sum(members, t, side)
        value += mask * lv
        slope += mask * ls + mask_slope * lv
        best, (p, ps) = -1.0, (0.0, 0.0)
        for c in members:
            if not c.start - 2 * EPS <= t <= c.end + 2 * EPS:
                continue
            strength = c.presence(t + side * EPS, side)[0]
            if strength > best:
                best, (p, ps) = strength, c.presence(t, side)
        mask, mask_slope = mask * (1 - p), mask_slope * (1 - p) - mask * ps
    return value, slope


POLICIES = {"sum": _sum, "max": _max, "priority": _priority}


@dataclass(frozen=True)
class RefCurve:
    own: tuple[RefContribution, ...]
    borrowed: tuple[RefContribution, ...] = ()    # the antagonist's contributions
    has_antagonist: bool = False
    low: float = 0.0
    high: float = 1.0
    policy: str = "sum"

    def _net(self, pool, t, side):
        return POLICIES[self.policy](sorted(pool, key=lambda c: (c.start, c.end)), t, side)

    def raw(self, t: float, side: float = 1.0) -> tuple[float, float]:
        value, slope = self._net(self.own, t, side)
        if not self.has_antagonist:
            return value, slope
        if any(c.weight < 0 for c in self.own) and not self._net(self.own, t + side * EPS, side)[0] > 0:
            value = slope = 0.0
        if any(c.weight < 0 for c in self.borrowed):
            bv, bs = self._net(self.borrowed, t, side)
            if any(c.weight > 0 for c in self.borrowed) and not self._net(self.borrowed, t + side * EPS, side)[0] < 0:
                bv = bs = 0.0
            value, slope = value - bv, slope - bs
        return value, slope

    def eval(self, t: float, side: float = 1.0) -> tuple[float, float]:
        value, slope = self.raw(t, side)
        beside = self.raw(t + side * EPS, side)[0]
        # A morph with an antagonist never rests on its lower bound: its own net below
        # neutral goes to the antagonist. (Just beside a zero crossing of its own net,
        # raw(t + side * EPS) keeps a negative own value the probe EPS further still
        # sees as positive: that is no clamp, and the slope there is the deficit's.)
        if beside > self.high or (beside < self.low and not self.has_antagonist):
            slope = 0.0
        return min(max(value, self.low), self.high), slope


@dataclass(frozen=True)
class RefProduct:
    factors: tuple[RefCurve, ...]

    def eval(self, t: float, side: float = 1.0) -> tuple[float, float]:
        parts = [f.eval(t, side) for f in self.factors]
        value = math.prod(v for v, _ in parts)
        slope = sum(s * math.prod(v for j, (v, _) in enumerate(parts) if j != i) for i, (_, s) in enumerate(parts))
        return value, slope


def reference_of(curve) -> RefCurve | RefProduct:
    """The reference form of a scheduled MorphCurve (curves.MorphCurve), from its
    contributions' ramps alone; of a corrective, the product of its factors' forms."""
    if getattr(curve, "factors", None):
        return RefProduct(tuple(map(reference_of, curve.factors)))
    def contribution(c):
        return RefContribution(tuple(RefRamp(r.t0, r.t1, r.v0, r.v1, r.ease) for r in c.envelope.ramps),
                               c.weight, c.priority)
    return RefCurve(tuple(map(contribution, curve.own)), tuple(map(contribution, curve.borrowed)),
                    curve.antagonist is not None, curve.low, curve.high, curve.policy)


def reference_quaternion(yaw: float, pitch: float, roll: float) -> tuple[float, float, float, float]:
    """A head or eye channel triple (degrees) as a rotation (x, y, z, w), from rotation
    matrices: turn about +y, then raise about -x, then tilt about -z, each in the frame the
    previous one left (R = Ry(yaw) Rx(-pitch) Rz(-roll))."""
    def ry(a):
        c, s = math.cos(a), math.sin(a)
        return [[c, 0, s], [0, 1, 0], [-s, 0, c]]

    def rx(a):
        c, s = math.cos(a), math.sin(a)
        return [[1, 0, 0], [0, c, -s], [0, s, c]]

    def rz(a):
        c, s = math.cos(a), math.sin(a)
        return [[c, -s, 0], [s, c, 0], [0, 0, 1]]

    def mul(a, b):
        return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]

    m = mul(mul(ry(math.radians(yaw)), rx(-math.radians(pitch))), rz(-math.radians(roll)))
    w = math.sqrt(max(0.0, 1 + m[0][0] + m[1][1] + m[2][2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + m[0][0] - m[1][1] - m[2][2])) / 2, m[2][1] - m[1][2])
    y = math.copysign(math.sqrt(max(0.0, 1 - m[0][0] + m[1][1] - m[2][2])) / 2, m[0][2] - m[2][0])
    z = math.copysign(math.sqrt(max(0.0, 1 - m[0][0] - m[1][1] + m[2][2])) / 2, m[1][0] - m[0][1])
    return x, y, z, w
