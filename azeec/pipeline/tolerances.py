"""The small numbers the curve core compares times and weights with, in one place, each
with the reason for its size. Keys have their own (keys.py): how far a key may stray."""
from __future__ import annotations

# One-sided probes look this far beside a time (t + side * EPS): wider than float32's
# rounding of a stored time (~1e-7 s), far narrower than the shortest move (1/60 s).
EPS = 1e-6
# An envelope is evaluated this far past its ends, so a probe EPS beside an end, itself
# probed EPS further (max and priority compare strengths just beside), still sees it.
REACH = 2 * EPS
# Indexes by time (pools, sums of what is under way, a curve's support) keep this margin
# around every span: wider than REACH, so no time a probe can reach is skipped.
MARGIN = 4 * EPS
# Rises that cancel to within this are exactly zero, and weights within it of a bound
# are in range: float64 rounding of sums of weights at most 1, not motion.
ROUNDING = 1e-12
# A kink (a bound or zero crossed, a leader overtaken) is located to this many seconds:
# below float32's spacing of stored times (>= 6e-8 s), so the key lands on it.
BISECT = 1e-10
