"""Keyframes: turn scheduled curves into the keys a glTF sampler stores.

CUBICSPLINE (default): keys at every knot of every curve, tangents from the
curves' own slopes, so cubic eases are reproduced exactly and others are
subdivided until a Hermite segment is within `tolerance`. LINEAR: uniform
resampling at a frame rate. In both, keys where nothing changes are dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .curves import MorphCurve, hermite
from .schedule import Timeline

TOLERANCE = 1e-4
MAX_DEPTH = 12
_PROBES = np.linspace(0.0, 1.0, 9)[1:-1]


@dataclass(frozen=True)
class Keyframes:
    interpolation: str            # "CUBICSPLINE" | "LINEAR"
    morphs: tuple[str, ...]       # columns
    times: np.ndarray             # (K,) float32 seconds
    values: np.ndarray            # (K, M)
    in_tangents: np.ndarray       # (K, M) per second; zeros for LINEAR
    out_tangents: np.ndarray

    @property
    def count(self) -> int:
        return len(self.times)


def _f32(t: float) -> float:
    return float(np.float32(t))


def curve_key_times(curve: MorphCurve, tolerance: float = TOLERANCE) -> np.ndarray:
    """Key times so Hermite segments follow the curve within tolerance: its
    knots and kinks, then midpoints where a segment is off, level by level
    (all segments of a level in one vectorised evaluation)."""
    knots = curve.knots()
    edges = np.unique(np.concatenate([knots, curve.kinks(knots)]).astype(np.float32).astype(np.float64))
    keys = [edges]
    a, b = edges[:-1], edges[1:]
    for depth in range(MAX_DEPTH + 1):
        if not len(a):
            break
        va, sa = curve.eval(a, 1.0)
        vb, sb = curve.eval(b, -1.0)
        probe = a[:, None] + (b - a)[:, None] * _PROBES[None, :]
        exact = curve.value(probe.reshape(-1)).reshape(probe.shape)
        fitted = hermite(probe, a[:, None], b[:, None], va[:, None], vb[:, None], sa[:, None], sb[:, None])
        bad = (np.max(np.abs(fitted - exact), axis=1) > tolerance) & (b - a >= 1e-4)
        if depth == MAX_DEPTH or not bad.any():
            break
        mid = (0.5 * (a[bad] + b[bad])).astype(np.float32).astype(np.float64)
        keys.append(mid)
        a, b = np.concatenate([a[bad], mid]), np.concatenate([mid, b[bad]])
        order = np.argsort(a, kind="stable")
        a, b = a[order], b[order]
    return np.unique(np.concatenate(keys))


def cubic_keys(timeline: Timeline, tolerance: float = TOLERANCE) -> Keyframes:
    morphs = tuple(timeline.curves)
    own = [curve_key_times(curve, tolerance) for curve in timeline.curves.values()]
    t = np.unique(np.concatenate([np.array([0.0, _f32(timeline.duration)]), *own]))
    values, ins, outs = (np.zeros((len(t), len(morphs))) for _ in range(3))
    for j, morph in enumerate(morphs):
        curve = timeline.curves[morph]
        values[:, j], outs[:, j] = curve.eval(t, 1.0)
        ins[:, j] = outs[:, j]
        bends = np.isin(t, own[j])      # a curve's slope can only break at its own key times
        _, ins[bends, j] = curve.eval(t[bends], -1.0)
    keep = _changing(values, ins, outs)
    return Keyframes("CUBICSPLINE", morphs, t[keep].astype(np.float32), values[keep], ins[keep], outs[keep])


def sampled_keys(timeline: Timeline, fps: float) -> Keyframes:
    morphs = tuple(timeline.curves)
    count = int(np.floor(timeline.duration * fps + 1e-9)) + 1
    t = np.arange(count, dtype=np.float64) / fps
    if t[-1] < timeline.duration - 1e-9:
        t = np.append(t, timeline.duration)
    t = t.astype(np.float32).astype(np.float64)
    values = np.zeros((len(t), len(morphs)))
    for j, morph in enumerate(morphs):
        curve = timeline.curves[morph]
        inside = curve.support(t)          # neutral (0) everywhere else
        values[inside, j] = curve.value(t[inside])
    keep = _changing(values)
    values = values[keep]
    zeros = np.zeros_like(values)
    return Keyframes("LINEAR", morphs, t[keep].astype(np.float32), values, zeros, zeros)


def _changing(values: np.ndarray, ins: np.ndarray | None = None, outs: np.ndarray | None = None) -> np.ndarray:
    """Keep a key unless every morph is constant from the key before to the key
    after (flatness carries along a run, so neighbours decide). Without
    tangents (LINEAR) equal values suffice."""
    keep = np.ones(len(values), dtype=bool)
    if len(values) <= 2:
        return keep
    same = np.all(values[1:] == values[:-1], axis=1)          # key i+1 equals key i
    flat = same[:-1] & same[1:]
    if ins is not None:
        moving = np.any(ins, axis=1) | np.any(outs, axis=1)
        flat &= ~(moving[:-2] | moving[1:-1] | moving[2:])
    keep[1:-1] = ~flat
    return keep
