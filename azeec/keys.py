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


def _fit(curve: MorphCurve, a: float, b: float, tolerance: float, depth: int = 0) -> list[float]:
    """Key times in [a, b] so Hermite segments follow the curve within tolerance."""
    (va, vb), _ = curve.eval(np.array([a, b]), 1.0)
    _, (sa,) = curve.eval(np.array([a]), 1.0)
    _, (sb,) = curve.eval(np.array([b]), -1.0)
    probe = a + (b - a) * _PROBES
    error = np.max(np.abs(hermite(probe, a, b, va, vb, sa, sb) - curve.value(probe)))
    if error <= tolerance or depth >= MAX_DEPTH or b - a < 1e-4:
        return [a, b]
    mid = _f32(0.5 * (a + b))
    return _fit(curve, a, mid, tolerance, depth + 1)[:-1] + _fit(curve, mid, b, tolerance, depth + 1)


def curve_key_times(curve: MorphCurve, tolerance: float = TOLERANCE) -> list[float]:
    knots = curve.knots()
    points = set(knots) | set(curve.kinks(knots))
    edges = sorted({_f32(t) for t in points})
    times = {edges[0]}
    for a, b in zip(edges, edges[1:]):
        times.update(_fit(curve, a, b, tolerance))
    return sorted(times)


def cubic_keys(timeline: Timeline, tolerance: float = TOLERANCE) -> Keyframes:
    morphs = tuple(timeline.curves)
    times = {_f32(0.0), _f32(timeline.duration)}
    for curve in timeline.curves.values():
        times.update(curve_key_times(curve, tolerance))
    t = np.array(sorted(times), dtype=np.float64)
    values, ins, outs = (np.zeros((len(t), len(morphs))) for _ in range(3))
    for j, morph in enumerate(morphs):
        curve = timeline.curves[morph]
        values[:, j], outs[:, j] = curve.eval(t, 1.0)
        _, ins[:, j] = curve.eval(t, -1.0)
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
        values[:, j] = timeline.curves[morph].value(t)
    zeros = np.zeros_like(values)
    keep = _changing(values, zeros, zeros)
    return Keyframes("LINEAR", morphs, t[keep].astype(np.float32), values[keep], zeros[keep], zeros[keep])


def _changing(values: np.ndarray, ins: np.ndarray, outs: np.ndarray) -> np.ndarray:
    """Keep a key unless every morph is constant from the key before to the key after."""
    k = len(values)
    keep = np.ones(k, dtype=bool)
    if k <= 2:
        return keep
    last = 0
    for i in range(1, k - 1):
        flat = (np.all(values[last] == values[i]) and np.all(values[i] == values[i + 1])
                and not np.any(outs[last]) and not np.any(ins[i]) and not np.any(outs[i])
                and not np.any(ins[i + 1]))
        if flat:
            keep[i] = False
        else:
            last = i
    return keep
