"""Correctives: a combination shape's weight is the product of its AUs' final curves."""
from __future__ import annotations

import functools

import numpy as np

from azeec.base.records import record
from azeec.pipeline.curves import MorphCurve, moving_ramps, release, runs_of
from azeec.pipeline.ramps import Contribution, Contributions, back_in_order, in_order, sorted_unique


@record(eq=False, repr=False)
class CorrectiveCurve:
    """A combination shape's weight: the product of its AUs' final (combined, clamped)
    curves, as FACS-based rigs drive correctives (docs/avatar.md). It offers a
    MorphCurve's reading interface, so keys and export treat it as one more morph."""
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
        t, order = in_order(t)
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
        return back_in_order(order, value, slope)

    def raw(self, t, side: float = 1.0):
        return self.eval(t, side)

    def value(self, t) -> np.ndarray:
        """eval(t)'s value alone: the product of the factors' values, in the same order."""
        t, order = in_order(t)
        value = np.ones_like(t)
        for f in self.factors:
            value = value * f.value(t)
        return back_in_order(order, value)[0]

    @functools.cached_property
    def _knots(self) -> np.ndarray:
        return sorted_unique(np.concatenate([f.knots() for f in self.factors]))

    @functools.cached_property
    def moving_ramps(self) -> tuple[np.ndarray, np.ndarray]:
        """Its factors' ramps that move (MorphCurve.moving_ramps), together."""
        return moving_ramps(np.concatenate([pool.ramps for f in self.factors for pool in f.pools]))

    def knots(self) -> list[float]:
        return self._knots.tolist()

    def support(self, t: np.ndarray) -> np.ndarray:
        """Where every factor is under way (elsewhere one of them, and so the product, is 0)."""
        inside = np.zeros(len(t), dtype=bool)
        inside[self.support_at(t)] = True
        return inside

    def support_at(self, t: np.ndarray) -> np.ndarray:
        """The indices of the sorted times t that `support` holds, increasing."""
        at = self.factors[0].support_at(t)
        for f in self.factors[1:]:
            also = np.zeros(len(t), dtype=bool)
            also[f.support_at(t)] = True
            at = at[also[at]]
        return at

    def support_runs(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """support_at's indices as runs (curves.runs_of): the factors' supports meet anywhere."""
        return runs_of(self.support_at(t))

    def frames_under_way(self, fps: float) -> int:
        """At most its scarcest factor's frames: the product is under way only where all are."""
        return min(f.frames_under_way(fps) for f in self.factors)

    def may_leave_range(self) -> bool:
        return False

    def release(self) -> None:
        """Its own indexes (its factors are curves of their own, released as such)."""
        release(self)

    def sources(self) -> Contributions:
        """Every factor's sources, factor by factor."""
        return Contributions.concat([f.sources() for f in self.factors])
