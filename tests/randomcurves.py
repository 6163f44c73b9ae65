"""Random scheduled curves for property tests (keys, clamp warnings): drawn from seeded
numpy generators, so a seed is the same case whatever ran before. (hypothesis biases its
draws with constants of the modules loaded so far: its cases change with the tests run
before and with any edit of the code.)"""
from __future__ import annotations

import numpy as np

from azeec.data.combine import POLICIES
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.ramps import EASES, Contribution, Envelope, Ramp
from azeec.pipeline.schedule import Timeline


def rounded(rng, low: float, high: float, *special: float) -> float:
    """A float in [low, high]; one time in five an end or a special value, where curves
    meet their bounds and moves start together."""
    if rng.random() < 0.2:
        return float(rng.choice([low, high, *special]))
    return float(rng.uniform(low, high))


def random_envelope(rng, start: float):
    """An envelope as motion.py builds them: neutral -> levels of one sign -> neutral, moves
    of at least 1/60 s, holds between."""
    sign = rng.choice([1.0, 1.0, -1.0])
    levels = [sign * rounded(rng, 0.02, 1.2, 0.5, 1.0) for _ in range(rng.integers(1, 4))]
    ease = rng.choice(sorted(EASES))
    t, value, ramps = start, 0.0, []
    for target in levels + [0.0]:
        t += rounded(rng, 0.0, 0.6)                      # hold
        move = rounded(rng, 1 / 60, 0.8, 0.25)
        ramps.append(Ramp(t, t + move, value, target, str(rng.choice([ease, ease, "linear"]))))
        t, value = t + move, target
    return Envelope(tuple(ramps)), max(levels, key=abs)


def random_timeline(seed: int) -> Timeline:
    """One to four morphs, each driven by one to four overlapping or separate contributions
    under a random policy, some with an antagonist and a range that clamps."""
    rng = np.random.default_rng(seed)
    names = [f"M{i}" for i in range(rng.integers(1, 5))]
    own = {}
    for name in names:
        items = []
        for k in range(rng.integers(1, 5)):
            envelope, weight = random_envelope(rng, rounded(rng, 0.0, 3.0, 1.0))
            items.append(Contribution(envelope, weight, f"rule{k}", f"u.azee:{k + 1}:1", f"B{k}",
                                      priority=float(rng.integers(0, 3))))
        own[name] = tuple(items)
    curves = {}
    for i, name in enumerate(names):
        antagonist = names[i + 1] if i + 1 < len(names) and rng.random() < 0.5 else None
        borrowed = tuple(c for c in own[antagonist] if c.weight < 0) if antagonist else ()
        high = float(rng.choice([1.0, 1.0, 0.7]))
        curves[name] = MorphCurve(name, own[name], antagonist if borrowed else None, borrowed, 0.0, high,
                                  str(rng.choice(POLICIES)))
    end = max(c.envelope.end for items in own.values() for c in items)
    return Timeline(end + rounded(rng, 0.0, 1.0), curves)
