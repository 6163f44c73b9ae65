"""Rotation keys: a bone's yaw, pitch and roll curves (degrees) as the LINEAR rotation keys
a glTF joint plays, placed until the rotation a viewer interpolates between two keys
(spherical or normalised linear: importers differ) stays close to the curves."""
from __future__ import annotations

import numpy as np

from azeec.base.records import record
from azeec.pipeline.curves import MorphCurve
from azeec.pipeline.joints import AXES, angle_between, load_joints, quaternion_parts, quaternions, sin_cos
from azeec.pipeline.keys import MAX_DEPTH, MIDDLE, PROBES, ROTATION_TOLERANCE, KeyOptions, changing
from azeec.pipeline.ramps import sorted_unique
from azeec.pipeline.schedule import Timeline

CHUNK = 1 << 12     # intervals checked at once: the work arrays stay in cache
DOT_MARGIN = 1e-9   # a cosine this far from the threshold decides without strays
FEW = 256           # intervals below which a look at the middle first saves less than it costs


@record(eq=False, repr=False)
class RotationKeys:
    """One bone's LINEAR keys: times and its rotation (x, y, z, w) in the avatar's axes."""
    bone: str
    times: np.ndarray          # (K,) float32-exact seconds
    rotations: np.ndarray      # (K, 4)
    angles: dict[str, np.ndarray]   # axis -> degrees at the keys, for the trace


def rotation_keys(bone: str, channels: dict[str, MorphCurve], duration: float,
                  tolerance: float = ROTATION_TOLERANCE) -> RotationKeys:
    """LINEAR keys of a bone's yaw/pitch/roll curves: the curves' knots, then midpoints
    wherever the rotation a viewer interpolates between two keys (spherical or normalised
    linear: importers differ) strays more than `tolerance` degrees from the curves."""
    def rotation(t):
        v = {a: channels[a].value(t) if a in channels else np.zeros_like(t) for a in AXES}
        return quaternions(v["yaw"], v["pitch"], v["roll"]), v

    def parts(t):                   # the curves' rotation at sorted t as (x, y, z, w) arrays
        v = {a: np.zeros_like(t) for a in AXES}
        for axis, curve in channels.items():
            at = curve.support_at(t)            # elsewhere it is 0
            v[axis][at] = curve.value(t[at])
        return quaternion_parts(v["yaw"], v["pitch"], v["roll"])

    knots = [0.0, duration] + [k for c in channels.values() for k in c.knots()]
    times = sorted_unique(np.clip(np.array(knots), 0.0, duration).astype(np.float32).astype(np.float64))
    a, b = times[:-1], times[1:]
    # where no channel is under way, at either end nor at a probe, the bone rests; where every
    # channel holds, its keys at a and b are the rotation all through: nothing to check
    check = _moving(channels.values(), a, b) & _changing(channels.values(), a, b)
    a, b = a[check], b[check]

    def strays(a, b, qa, qb):       # the most a viewer's rotation strays from the curves' in each [a, b]
        u = PROBES[None, :]
        probe = a[:, None] + (b - a)[:, None] * u
        exact = rotation(probe.reshape(-1))[0].reshape(*probe.shape, 4)
        worst = np.zeros(len(a))
        for between in (_slerp(qa, qb, u), _nlerp(qa, qb, u)):
            worst = np.maximum(worst, angle_between(between, exact).max(axis=1))
        return worst

    def off(a, b, qa, qb):          # strays(a, b, qa, qb) > tolerance: the clear cases by cosines, the rest by strays
        over = np.zeros(len(a), dtype=bool)
        if len(a) > FEW:                # most often plain at the middle, one of the probes: those need no more
            over = _strays_past(parts, a, b, qa, qb, tolerance, MIDDLE)[0]
        rest = np.flatnonzero(~over)
        over[rest], unsure = _strays_past(parts, a[rest], b[rest], qa[rest], qb[rest], tolerance)
        close = rest[unsure]
        over[close] = strays(a[close], b[close], qa[close], qb[close]) > tolerance
        return over

    # every key's rotation and angles, made once: the knots' now, each midpoint's as it is added
    q, v = rotation(times)
    found = [(times, q, v)]
    qa, qb = q[:-1][check], q[1:][check]        # the ends' rotations, carried to the halves
    for _ in range(MAX_DEPTH):
        if not len(a):
            break
        # a chunk of intervals at a time: the probes' quaternions are ~30 floats an interval
        bad = np.zeros(len(a), dtype=bool)
        long = np.flatnonzero(b - a > 2e-4)
        for k in range(0, len(long), CHUNK):
            i = long[k:k + CHUNK]
            bad[i] = off(a[i], b[i], qa[i], qb[i])
        if not bad.any():
            break
        mid = (0.5 * (a[bad] + b[bad])).astype(np.float32).astype(np.float64)
        qm, vm = rotation(mid)
        found.append((mid, qm, vm))
        a, b = np.concatenate([a[bad], mid]), np.concatenate([mid, b[bad]])
        qa, qb = np.concatenate([qa[bad], qm]), np.concatenate([qm, qb[bad]])
        order = np.argsort(a, kind="stable")        # in time order, so are the probes
        a, b, qa, qb = a[order], b[order], qa[order], qb[order]
    times = np.concatenate([t for t, _, _ in found])
    order = np.argsort(times, kind="stable")
    distinct = np.concatenate(([True], times[order][1:] != times[order][:-1]))    # a midpoint on a key: once
    order = order[distinct]
    times = times[order]
    q = np.concatenate([q for _, q, _ in found])[order]
    v = {axis: np.concatenate([v[axis] for _, _, v in found])[order] for axis in AXES}
    keep = changing(q.T)
    return RotationKeys(bone, times[keep], q[keep], {k: x[keep] for k, x in v.items()})


def _moving(channels, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The intervals [a, b] where some channel is under way at an end or at a probe."""
    probe = (a[:, None] + (b - a)[:, None] * PROBES[None, :]).reshape(-1)
    moving = np.zeros(len(a), dtype=bool)
    for curve in channels:
        moving |= curve.support(a) | curve.support(b) | curve.support(probe).reshape(len(a), -1).any(axis=1)
    return moving


def _changing(channels, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The intervals (a, b) inside which some channel's ramp changes its weight: elsewhere
    every envelope, and so every policy's combination of them and its clamp, holds."""
    changing = np.zeros(len(a), dtype=bool)
    for curve in channels:
        starts, reach = curve.moving_ramps                  # reach: the latest end of the ramps begun so far
        if not len(starts):
            continue
        begun = np.searchsorted(starts, b, "left")           # ramps that begin before b
        changing |= (begun > 0) & (reach[np.maximum(begun - 1, 0)] > a)
    return changing


def _strays_past(parts, a: np.ndarray, b: np.ndarray, qa: np.ndarray, qb: np.ndarray, tolerance: float,
                 probes: np.ndarray = PROBES):
    """Where strays(a, b, qa, qb) > tolerance is plain from the cosines of the angles at
    `probes` (some of strays' own) (no arccos, no (n, probes, 4) arrays): (over, unsure) per
    interval. A probe's angle passes `tolerance` where its cosine falls below cos(tolerance
    / 2); both ways of computing that cosine are within ~1e-15 of it, so one clear of the
    threshold by DOT_MARGIN decides as strays would. Unsure: some probe within the margin,
    or ends nearly half a turn apart (where the sign that picks the shorter arc is
    rounding's)."""
    u = probes[None, :]
    probe = a[:, None] + (b - a)[:, None] * u
    e = [x.reshape(probe.shape) for x in parts(probe.reshape(-1))]
    qa, qb = np.ascontiguousarray(qa.T), np.ascontiguousarray(qb.T)
    dot = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3]
    qb = qb * np.where(dot < 0, -1.0, 1.0)               # the shorter arc
    cos = np.minimum(np.abs(dot), 1.0)[:, None]
    theta = np.arccos(cos)
    s = sin_cos(theta)[0]
    small = s < 1e-9
    sine, cosine = sin_cos(u * theta)
    w1 = np.where(small, u, sine / np.where(small, 1.0, s))
    w0 = np.where(small, 1.0 - u, cosine - cos * w1)    # sin((1 - u) theta) / sin theta
    da = qa[0][:, None] * e[0] + qa[1][:, None] * e[1] + qa[2][:, None] * e[2] + qa[3][:, None] * e[3]
    db = qb[0][:, None] * e[0] + qb[1][:, None] * e[1] + qb[2][:, None] * e[2] + qb[3][:, None] * e[3]
    slerp = np.abs(w0 * da + w1 * db).min(axis=1)
    na, nb = (np.sum(q * q, axis=0)[:, None] for q in (qa, qb))
    norm = np.sqrt((1.0 - u) ** 2 * na + u * u * nb + 2.0 * u * (1.0 - u) * cos)
    nlerp = np.abs(((1.0 - u) * da + u * db) / norm).min(axis=1)
    closest = np.minimum(slerp, nlerp)                 # the smallest cosine: the largest angle
    limit = np.cos(np.radians(tolerance) / 2)
    unsure = ~((closest < limit - DOT_MARGIN) | (closest > limit + DOT_MARGIN)) | (np.abs(dot) < 1e-6)
    return (closest < limit) & ~unsure, unsure


def _slerp(qa: np.ndarray, qb: np.ndarray, u: np.ndarray) -> np.ndarray:
    dot = np.clip(np.sum(qa * qb, -1, keepdims=True), -1.0, 1.0)
    qb = np.where(dot < 0, -qb, qb)
    theta = np.arccos(np.abs(dot))   # (n, 1)
    s = np.sin(theta)
    small = s[:, 0] < 1e-9
    w0 = np.where(small[:, None], 1.0 - u, np.sin((1.0 - u) * theta) / np.where(small[:, None], 1.0, s))
    w1 = np.where(small[:, None], u, np.sin(u * theta) / np.where(small[:, None], 1.0, s))
    return w0[..., None] * qa[:, None, :] + w1[..., None] * qb[:, None, :]


def _nlerp(qa: np.ndarray, qb: np.ndarray, u: np.ndarray) -> np.ndarray:
    dot = np.sum(qa * qb, -1, keepdims=True)
    qb = np.where(dot < 0, -qb, qb)
    q = (1.0 - u)[..., None] * qa[:, None, :] + u[..., None] * qb[:, None, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def bone_keys(timeline: Timeline, options: KeyOptions = KeyOptions()) -> dict[str, RotationKeys]:
    """Rotation keys of every bone whose channels move (head, neck, eye)."""
    by_bone: dict[str, dict[str, MorphCurve]] = {}
    for channel, curve in timeline.joints.items():
        spec = load_joints().channels[channel]
        by_bone.setdefault(spec.bone, {})[spec.axis] = curve
    return {bone: rotation_keys(bone, curves, timeline.duration, options.rotation_tolerance) for bone, curves in by_bone.items()}
