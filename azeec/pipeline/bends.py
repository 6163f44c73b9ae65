"""Where a curve bends between its knots: the times keys must fall on.

A plain sum of one sign within range bends only at its ramps' knots. Otherwise a curve
also bends where its sum crosses zero (an antagonist takes over) or a bound (the clamp
starts or ends), and, under max and priority, where one contribution overtakes another.
`kinks` finds those times, `cubic_between` says where one Hermite segment is exact, and
`bending` bounds how fast curves bend between them, which LINEAR keys are spaced by.
"""
from __future__ import annotations


import numpy as np

from azeec.base.records import record
from azeec.pipeline.corrective import CorrectiveCurve
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.ramps import back_in_order, in_order
from azeec.pipeline.tolerances import BISECT, MARGIN, REACH, ROUNDING

CELLS = 16      # cells per knot interval in which a curve's bending (|f''|) is bounded
SPREAD = 1.5    # f'' strays from the grid's lines by at most this many of its second differences


def grid(knots: list[float], samples: int) -> np.ndarray:
    """`samples` + 1 times across each interval between knots, (intervals, samples + 1)."""
    return np.linspace(knots[:-1], knots[1:], samples + 1, axis=1)


def cubic_between(curve: MorphCurve | CorrectiveCurve, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where the curve is one cubic polynomial over [a, b] (a plain sum whose ramps
    under way there are all cubic or linear), so Hermite keys at a and b with the
    curve's slopes reproduce it exactly. A product of cubics never is."""
    if isinstance(curve, CorrectiveCurve) or not curve.plain:
        return np.zeros(len(a), dtype=bool)
    starts, ends = curve.curved_ramps
    under_way = np.searchsorted(starts, b, "left") - np.searchsorted(ends, a, "right")
    return under_way == 0


def kinks(curve: MorphCurve | CorrectiveCurve, knots: list[float], samples: int = 32) -> list[float]:
    """Times between knots where the curve bends: a sum crossing zero or a
    bound, or (max, priority) one contribution overtaking another. Each test
    runs only over the knot intervals where it can happen. A corrective bends
    where a factor does."""
    if isinstance(curve, CorrectiveCurve):
        return sorted({k for f in curve.factors for k in kinks(f, f.knots(), samples)})
    if len(knots) < 2 or curve.plain:
        return []       # a sum of one sign within range bends only at its knots
    times = grid(knots, samples)
    middle = 0.5 * (times[:, 0] + times[:, -1])      # what is under way is constant inside an interval
    tests = []          # (intervals where it can happen, the function whose sign changes)
    if curve.may_leave_range():
        above, below = curve.may_pass(middle)
        tests.append((above, lambda x: curve.raw_value(x) - curve.high))
        tests.append((below, lambda x: curve.raw_value(x) - curve.low))
    if curve.antagonist is not None:
        for pool in curve.pools:
            mixed = (pool.raising(middle) > 0) & (pool.lowering(middle) > 0)
            tests.append((mixed, lambda x, pool=pool: _net(pool, x)))
    found: list[float] = []
    if curve.policy in ("max", "priority"):
        for pool in curve.pools:     # the antagonist's pool combines the same way
            shared = pool.raising(middle) + pool.lowering(middle) > 1.5
            if np.any(shared):
                found += _overtakes(curve, times[np.flatnonzero(shared)], pool.items)
    for where, probe in tests:
        rows = np.flatnonzero(where)
        if not len(rows):
            continue
        part = times[rows]
        y = probe(part.reshape(-1)).reshape(part.shape)
        sign = np.sign(y)
        r, c = np.nonzero(sign[:, :-1] * sign[:, 1:] < 0)
        found += _bisect(probe, part[r, c], part[r, c + 1]).tolist()
        # a crossing exactly on a grid point (sums of round weights meet a bound there)
        r, c = np.nonzero((sign[:, 1:-1] == 0) & (sign[:, :-2] * sign[:, 2:] < 0))
        found += [float(part[i, j + 1]) for i, j in zip(r, c)]
    return sorted(found)


def _overtakes(curve: MorphCurve, part: np.ndarray, pool) -> list[float]:
    """(max, priority) Times where the leading contribution changes: the strongest of
    each sign (max), the most present of a priority level (priority). The leader is
    followed over the grid, one contribution at a time over its own span, so the
    cost is that of evaluating each once, not of every overlapping pair."""
    x = part.reshape(-1)            # sorted: the rows are increasing intervals
    if curve.policy == "max":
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
        best = np.zeros_like(x) if curve.policy == "max" else np.full_like(x, -1.0)
        lead = np.full(x.shape, -1)
        for k, c in enumerate(group):
            lo = int(np.searchsorted(x, c.envelope.start - REACH, "left"))
            hi = int(np.searchsorted(x, c.envelope.end + REACH, "right"))
            if hi <= lo:
                continue
            v = sign * value(c, x[lo:hi])
            better = v > best[lo:hi]
            best[lo:hi] = np.where(better, v, best[lo:hi])
            lead[lo:hi] = np.where(better, k, lead[lo:hi])
        lead = lead.reshape(part.shape)
        rows, cols = np.nonzero((lead[:, :-1] != lead[:, 1:]) & (lead[:, :-1] >= 0) & (lead[:, 1:] >= 0))
        spans = (np.array([c.envelope.start for c in group]), np.array([c.envelope.end for c in group]))
        for i, j in zip(rows, cols):
            found += _handover(group, spans, value, sign, part[i, j], part[i, j + 1], lead[i, j], lead[i, j + 1])
    return found


def _handover(group, spans, value, sign: float, a: float, b: float, c: int, d: int, depth: int = 8) -> list[float]:
    """Where the lead passes from group[c] (leading at a) to group[d] (leading at b): where
    the two cross, unless a third contribution leads there (three nearly level at once, the
    grid seeing only the first and the last); then where c hands over to that one, and
    where it hands over to d."""
    def probe(t):
        return value(group[c], t) - value(group[d], t)
    if not probe(np.array([a]))[0] * probe(np.array([b]))[0] < 0:
        return []
    k = float(_bisect(probe, np.array([a]), np.array([b]))[0])
    at = np.array([k])
    level = max(sign * value(group[c], at)[0], sign * value(group[d], at)[0])
    starts, ends = spans
    leader, most = None, level + ROUNDING
    for e in np.flatnonzero((starts - REACH <= k) & (k <= ends + REACH)):
        v = sign * value(group[e], at)[0]
        if e != c and e != d and v > most:
            leader, most = int(e), v
    if leader is None or depth == 0:
        return [k]
    return (_handover(group, spans, value, sign, a, k, c, leader, depth - 1)
            + _handover(group, spans, value, sign, k, b, leader, d, depth - 1))


def _net(pool, x: np.ndarray) -> np.ndarray:
    """A pool's net value at times x in any order."""
    t, order = in_order(x)
    return back_in_order(order, pool.net(t, 1.0, False)[0])[0]


def _bisect(f, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Where f changes sign in each [lo, hi], all bisected together: one evaluation of f per
    step for every interval (f at one time does not depend on the other times asked), each
    interval halved until it is narrower than BISECT."""
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    flo = f(lo) if len(lo) else lo
    todo = np.arange(len(lo))
    for _ in range(60):
        if not len(todo):
            break
        mid = 0.5 * (lo[todo] + hi[todo])
        fm = f(mid)
        same = (fm < 0) == (flo[todo] < 0)
        lo[todo[same]], flo[todo[same]] = mid[same], fm[same]
        hi[todo[~same]] = mid[~same]
        todo = todo[hi[todo] - lo[todo] >= BISECT]
    return 0.5 * (lo + hi)


@record(eq=False, repr=False)
class Bend:
    """Where one curve bends: the intervals (rows), its f'' at each grid point there
    (signed, per second squared), and how far f'' may stray from the lines between grid
    points (and their extrapolation to the interval's ends), per row."""
    rows: np.ndarray
    f2: np.ndarray        # (rows, grid points)
    spread: np.ndarray    # (rows,)
    peak: np.ndarray      # (rows,) the largest |f''| at its grid points


def bending(curves, a: np.ndarray, b: np.ndarray):
    """Each curve's f'' on a grid of every interval where it bends, from central second
    differences (the interval's ends extrapolated), and their envelope: per interval and
    grid point, the largest |f''|. Inside an interval f'' is smooth on the interval's scale,
    as every ramp under way spans it whole: the lines between grid points, the second
    differences and the extrapolation miss it by about its own second differences on the
    grid, which `SPREAD` times the largest bounds. Where the curve is a cubic polynomial
    (a plain sum of cubic and linear eases) f'' is linear and that is 0. A curve moves on
    part of the timeline only, and is straight on much of that (holds, linear eases), where
    it needs no keys."""
    envelope = np.zeros((len(a), CELLS + 1))
    bends = []
    u = np.linspace(0.0, 1.0, CELLS + 1)
    for curve in curves:
        rows = curve.support_at(0.5 * (a + b))
        rows = rows[_moves_near(curve, a[rows], b[rows])]
        grid = a[rows, None] + (b - a)[rows, None] * u
        v = curve.value(grid.reshape(-1)).reshape(grid.shape)
        d2 = v[:, :-2] - 2.0 * v[:, 1:-1] + v[:, 2:]
        curved = np.abs(d2).max(axis=1, initial=0.0) > 1e-12
        rows, d2 = rows[curved], d2[curved]
        f2 = d2 * (((b - a)[rows] / CELLS) ** -2)[:, None]                 # at the inner grid points
        spread = SPREAD * np.abs(f2[:, :-2] - 2.0 * f2[:, 1:-1] + f2[:, 2:]).max(axis=1, initial=0.0)
        f2 = np.concatenate([2 * f2[:, :1] - f2[:, 1:2], f2, 2 * f2[:, -1:] - f2[:, -2:-1]], axis=1)
        envelope[rows] = np.maximum(envelope[rows], np.abs(f2) + spread[:, None])
        bends.append(Bend(rows, f2, spread, np.abs(f2).max(axis=1, initial=0.0)))
    return envelope, bends


def _moves_near(curve, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The intervals [a, b] that a ramp of the curve (of a factor, for a corrective) moving
    its weight comes within MARGIN of. Elsewhere every time a probe of the interval sees has
    the same ramps finished and none under way: the curve is the same number all through,
    its second differences exactly 0."""
    starts, reach = curve.moving_ramps
    if not len(starts):
        return np.zeros(len(a), dtype=bool)
    begun = np.searchsorted(starts, b + MARGIN, "right")
    return (begun > 0) & (reach[np.maximum(begun - 1, 0)] >= a - MARGIN)


def cubic_peak(f0: np.ndarray, f1: np.ndarray) -> np.ndarray:
    """max |e(s)| / h^2 over s in [0, 1] for e'' = h^2 (f0 + (f1 - f0) s), e(0) = e(1) = 0:
    e / h^2 = f0 (s^2 - s) / 2 + d (s^3 - s) / 6 with d = f1 - f0, largest where
    d s^2 + 2 f0 s - (f0 + d / 3) = 0 (both roots real), found in a form that stays exact
    as d goes to 0."""
    d = f1 - f0
    c = f0 + d / 3
    q = -(f0 + np.where(f0 < 0, -1.0, 1.0) * np.sqrt(f0 * f0 + d * c))
    safe_q = np.where(q != 0, q, 1.0)
    roots = (np.where(d != 0, q / np.where(d != 0, d, 1.0), 0.5), np.where(q != 0, -c / safe_q, 0.5))
    peak = np.zeros_like(f0)
    for s in roots:
        s = np.clip(s, 0.0, 1.0)
        peak = np.maximum(peak, np.abs(f0 * (s * s - s) / 2 + d * (s ** 3 - s) / 6))
    return peak
