"""Head, neck and eyes: the manual constraints azeec animates, as rotation channels.

A FACS head or eye code (`morph 'AU51 .5`), an `orient` of `!head`, `!neck` or `!eye`
towards a point or a side, and `look-at` a point become channel constraints: scalar
rotation curves in degrees (`head.yaw`, `eyes.pitch`, ...) that the scheduler treats
like morph weights. morphsets/joints.toml holds every number: channels, degrees per AU,
the signing-space points, look-at's head share and the built-in bust's joints.
"""
from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import numpy as np

from azeec.base import cache
from azeec.base.diagnostics import CompileError, Diagnostic
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_PROFILE_BYTES, read_text
from azeec.base.records import record, stored
from azeec.base.resources import data
from azeec.data.constraints import ManualConstraint, MorphConstraint
from azeec.data.tomlfile import loads
from azeec.pipeline.curves import MorphCurve

AXES = ("yaw", "pitch", "roll")
BONES = ("head", "neck", "eye")


@record(eq=False, repr=False)
class Channel:
    """A head, neck or eye rotation azeec animates: one axis of one bone."""
    id: str          # "head.yaw"
    bone: str        # head | neck | eye
    axis: str        # yaw | pitch | roll
    range: float     # degrees either way


@stored(eq=False, repr=False)
class JointTable:
    """morphsets/joints.toml as read: the channels, the AUs that turn them, the rigs."""
    channels: dict[str, Channel]
    au: dict[str, dict[str, float]]                 # AU51 -> {channel: degrees per unit weight}
    points: dict[str, tuple[float, float, float]]
    directions: dict[str, tuple[float, float, float]]
    look_at_head: float
    rigs: dict[str, dict]                           # name -> {title, bone: {node name: share}, pattern?, humanoid?}
    eye_morphs: dict                                # ARKit eyeLook* targets for avatars without eye joints

    def channel(self, bone: str, axis: str) -> str | None:
        return next((c.id for c in self.channels.values() if c.bone == bone and c.axis == axis), None)


@functools.cache
def load_joints() -> JointTable:
    """morphsets/joints.toml, checked once and then read from the cache."""
    text = data("morphsets").joinpath("joints.toml").read_text("utf-8")
    return cache.cached("joints", [("morphsets/joints.toml", text)], lambda: _read_joints(text), JointTable)


def _read_joints(text: str) -> JointTable:
    doc = loads(text)
    channels = {name: Channel(name, c["bone"], c["axis"], float(c["range"])) for name, c in doc["channels"].items()}
    for c in channels.values():
        if c.bone not in BONES or c.axis not in AXES or c.range <= 0:
            raise ValueError(f"morphsets/joints.toml: channel {c.id}: bad bone, axis or range")
    au = {code: {ch: float(v) for ch, v in row.items()} for code, row in doc["au"].items()}
    for code, row in au.items():
        unknown = set(row) - set(channels)
        if unknown:
            raise ValueError(f"morphsets/joints.toml: {code} drives unknown channels {sorted(unknown)}")
    vec = {k: tuple(float(x) for x in v) for k, v in doc["points"].items()}
    dirs = {k: tuple(float(x) for x in v) for k, v in doc["directions"].items()}
    return JointTable(channels, au, vec, dirs, float(doc["look-at"]["head"]), doc["rigs"], doc["eye-morphs"])


def aim(vector) -> tuple[float, float]:
    """(yaw, pitch) in degrees that turn the forward axis (+z) towards a vector."""
    x, y, z = vector
    return math.degrees(math.atan2(x, z)), math.degrees(math.atan2(y, math.hypot(x, z)))


def animated(manual: tuple[ManualConstraint, ...]) -> tuple[tuple[MorphConstraint, ...], tuple[ManualConstraint, ...]]:
    """Split a block's manual constraints into channel constraints (what azeec animates)
    and the rest (still carried)."""
    table = load_joints()
    channels: list[MorphConstraint] = []
    carried: list[ManualConstraint] = []
    for c in manual:
        made = _channels_of(c, table)
        if made is None:
            carried.append(c)
        else:
            channels += made
    return tuple(channels), tuple(carried)


def _channels_of(c: ManualConstraint, table: JointTable) -> list[MorphConstraint] | None:
    args = dict(c.args) if all(name for name, _ in c.args) else None
    values = [v for _, v in c.args]
    if c.operator == "morph":
        code, weight = values[0], values[1]
        row = table.au.get(code)
        if row is None:
            return None
        if not -1.0 <= weight <= 1.0:
            raise CompileError(diag.weight_out_of_unit_range(c.span, weight=weight, morph=code))
        return [MorphConstraint(ch, round(deg * weight, 6), code, c.span) for ch, deg in row.items() if deg * weight != 0]
    if c.operator == "orient":
        bone = (args or {}).get("dir", values[0] if values else None)
        target = (args or {}).get("along", values[1] if len(values) > 1 else None)
        if len(values) != 2 or not isinstance(bone, dict) or set(bone) != {"bone"} or bone["bone"] not in BONES:
            return None
        direction = _direction(target, table)
        if direction is None:
            return None
        return _aimed(bone["bone"], direction, 1.0, f"orient !{bone['bone']}", c, table)
    if c.operator in ("look-at", "lookat") and len(values) == 1:
        direction = _direction(values[0], table)
        if direction is None:
            return None
        share = table.look_at_head
        return (_aimed("head", direction, share, "look-at", c, table)
                + _aimed("eye", direction, 1.0 - share, "look-at", c, table))
    return None


def _direction(target, table: JointTable):
    if isinstance(target, dict) and set(target) == {"point"}:
        return table.points.get(target["point"])
    if isinstance(target, dict) and set(target) == {"side"}:
        return table.directions.get(target["side"])
    return None


def _aimed(bone: str, direction, share: float, written: str, c: ManualConstraint,
           table: JointTable) -> list[MorphConstraint]:
    yaw, pitch = aim(direction)
    out = []
    for axis, angle in (("yaw", yaw), ("pitch", pitch)):
        channel = table.channel(bone, axis)
        if channel is not None and angle * share != 0:
            out.append(MorphConstraint(channel, round(angle * share, 6), written, c.span))
    return out


def quaternions(yaw, pitch, roll) -> np.ndarray:
    """Rotations (x, y, z, w) in the avatar's axes from channel angles in degrees, arrays of
    one length: turn (about +y), then raise (about -x), then tilt (about -z), each in the
    frame the previous one left."""
    y, p, r = (np.radians(np.asarray(a, dtype=np.float64)) * 0.5 for a in (yaw, pitch, roll))
    zero = np.zeros_like(y)
    qy = (zero, np.sin(y), zero, np.cos(y))
    qp = (-np.sin(p), zero, zero, np.cos(p))
    qr = (zero, zero, -np.sin(r), np.cos(r))
    return np.stack(_product(_product(qy, qp), qr), -1)


def quaternion_parts(yaw, pitch, roll) -> tuple[np.ndarray, ...]:
    """quaternions' (x, y, z, w) as four arrays, within a few units in the last place of it:
    its products without the terms its zero components leave, on sin_cos (joint_keys' quick
    look at its probes, whose decisions allow for that; the keys come from quaternions)."""
    (sy, cy), (sp, cp), (sr, cr) = (sin_cos(np.radians(np.asarray(a, dtype=np.float64)) * 0.5)
                                    for a in (yaw, pitch, roll))
    x, y, z, w = cy * -sp, sy * cp, sy * sp, cy * cp            # turn, then raise
    return x * cr - y * sr, x * sr + y * cr, z * cr - w * sr, w * cr + z * sr     # then tilt


def sin_cos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sin x and cos x within a few units in the last place, from tan(x / 2) where every
    |x| <= 3 (numpy's tan runs vectorised, its float64 sin and cos do not: about a tenth of
    their time)."""
    if not np.all(np.abs(x) <= 3.0):
        return np.sin(x), np.cos(x)
    t = np.tan(0.5 * x)
    t2 = t * t
    inverse = 1.0 / (1.0 + t2)
    return 2.0 * t * inverse, (1.0 - t2) * inverse


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a * b of (..., 4) quaternions stored (x, y, z, w)."""
    return np.stack(_product(np.moveaxis(a, -1, 0), np.moveaxis(b, -1, 0)), -1)


def _product(a, b) -> tuple:
    """The Hamilton product on quaternions given as their four component arrays (each
    contiguous: the products of long rows of rotations run on them, not on strided views)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def conjugate(q: np.ndarray) -> np.ndarray:
    return np.concatenate([-q[..., :3], q[..., 3:]], -1)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angle in degrees of the rotation from a to b (unit quaternions, either sign)."""
    dot = np.clip(np.abs(np.sum(a * b, -1)), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(dot))


@record(eq=False, repr=False)
class Joint:
    """A node a bone turns: its index, its share of the bone's rotation, and its rest frame."""
    node: int
    name: str
    share: float
    rest: np.ndarray          # (4,) its own rotation at rest, (x, y, z, w)
    parent_rest: np.ndarray   # (4,) its parent's rotation in the avatar's axes at rest


@record(eq=False, repr=False)
class Rig:
    """The joints an avatar's head, neck and eyes turn, and how they were found."""
    name: str | None                 # builtin | vrm | mixamo | rpm | the profile file's name | None
    bones: dict[str, list[Joint]]
    facing: float = 1.0              # +1: the avatar looks along +z (glTF); -1: along -z (VRM 0.x)


def find_rig(gltf: dict, profile_file=None) -> Rig:
    """The head, neck and eye joints, from a --profile-file's [joints] table or the first rig of
    morphsets/joints.toml that finds a head or an eye."""
    nodes = gltf.get("nodes") or []
    if profile_file is not None:
        try:    # read as every input is (regular, size-limited, never waiting on a FIFO)
            doc = loads(read_text(profile_file, "profile file", MAX_PROFILE_BYTES)).get("joints")
        except (CompileError, ValueError):
            doc = None          # the profile's own reading reports it (E311, E312)
        if isinstance(doc, dict) and doc:
            named = {}
            for bone, v in doc.items():
                names = [v] if isinstance(v, str) else v
                if bone not in BONES or not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                    raise CompileError(diag.bad_joint(profile_file=profile_file, bone=bone, value=v))
                named[bone] = {n: 1.0 for n in names}
            by_name = _names(nodes)
            bones = _joints(gltf, {b: [(by_name[n], n, s) for n, s in m.items() if n in by_name] for b, m in named.items()})
            return Rig(str(doc.get("name", Path(profile_file).stem)), bones)
    for name, spec in load_joints().rigs.items():
        found = _find(gltf, spec)
        if "head" in found or "eye" in found:
            vrm0 = spec.get("humanoid") and "VRM" in (gltf.get("extensions") or {}) \
                and "VRMC_vrm" not in (gltf.get("extensions") or {})
            return Rig(name, _joints(gltf, found), -1.0 if vrm0 else 1.0)
    return Rig(None, {})


def rig(gltf: dict) -> dict[str, list[Joint]]:
    """The joints of an avatar's head, neck and eyes, by bone (see find_rig)."""
    return find_rig(gltf).bones


def _names(nodes) -> dict[str, int]:
    index: dict[str, int] = {}
    for i, node in enumerate(nodes):
        index.setdefault(node.get("name"), i)
    return index


def _find(gltf: dict, spec: dict) -> dict[str, list[tuple[int, str, float]]]:
    nodes = gltf.get("nodes") or []
    found: dict[str, list[tuple[int, str, float]]] = {}
    if spec.get("humanoid"):
        ext = gltf.get("extensions") or {}
        human = (ext.get("VRMC_vrm") or {}).get("humanoid", {}).get("humanBones")
        if human is None and "VRM" in ext:      # VRM 0.x: a list of {bone, node}
            human = {b.get("bone"): b for b in ext["VRM"].get("humanoid", {}).get("humanBones", [])}
        if not isinstance(human, dict):
            return {}
        for bone in BONES:
            for key, share in spec.get(bone, {}).items():
                node = (human.get(key) or {}).get("node")
                if isinstance(node, int) and 0 <= node < len(nodes):
                    found.setdefault(bone, []).append((node, nodes[node].get("name", key), float(share)))
        return found
    pattern = spec.get("pattern")
    names = _names(nodes)
    for bone in BONES:
        for key, share in spec.get(bone, {}).items():
            if pattern:
                rx = re.compile(pattern.replace("{bone}", re.escape(key)))
                hit = next((i for name, i in names.items() if isinstance(name, str) and rx.fullmatch(name)), None)
            else:
                hit = names.get(key)
            if hit is not None:
                found.setdefault(bone, []).append((hit, nodes[hit].get("name", key), float(share)))
    return found


def _joints(gltf: dict, found) -> dict[str, list[Joint]]:
    nodes = gltf.get("nodes") or []
    return {bone: [Joint(i, name, share, _rotation(nodes[i]), world_rotation(gltf, _parent(gltf, i)))
                   for i, name, share in hits] for bone, hits in found.items() if hits}


def _rotation(node: dict) -> np.ndarray:
    if "matrix" in node:
        m = np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T[:3, :3]
        m = m / np.linalg.norm(m, axis=0, keepdims=True)
        return _from_matrix(m)
    return np.array(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), dtype=np.float64)


def _from_matrix(m: np.ndarray) -> np.ndarray:
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def _parent(gltf: dict, child: int) -> int | None:
    return next((i for i, node in enumerate(gltf.get("nodes") or []) if child in node.get("children", ())), None)


def world_rotation(gltf: dict, node: int | None) -> np.ndarray:
    """A node's rotation in the avatar's axes at rest (identity for none)."""
    q = np.array([0.0, 0.0, 0.0, 1.0])
    seen = set()
    while node is not None and node not in seen:
        seen.add(node)
        q = multiply(_rotation(gltf["nodes"][node]), q)
        node = _parent(gltf, node)
    return q


ROTATION_CHUNK = 1 << 16     # keys whose local rotations are made at once


def local_rotations(joint: Joint, angles: dict[str, np.ndarray], facing: float = 1.0) -> np.ndarray:
    """A joint's local rotation keys for its share of a bone's angles: the turn, taken in the
    avatar's axes at rest, moved into the joint's frame and applied after its rest rotation
    (parent^-1 * turn * parent * rest), continuous in sign from key to key."""
    count = len(angles[AXES[0]])
    out = np.empty((count, 4))
    before, sign = None, 1.0      # the last key's rotation before its flip, and the flips so far
    for k in range(0, count, ROTATION_CHUNK):   # a chunk at a time: each product is (keys, 4) floats
        turn = quaternions(*(joint.share * angles[a][k:k + ROTATION_CHUNK] for a in AXES))
        if facing < 0:        # an avatar looking along -z: its left is -x, its up-turn about +x
            turn = turn * np.array([-1.0, 1.0, -1.0, 1.0])
        parent = np.broadcast_to(joint.parent_rest, turn.shape)
        q = multiply(multiply(multiply(conjugate(parent), turn), parent), np.broadcast_to(joint.rest, turn.shape))
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        steps = np.where(np.sum(q[1:] * q[:-1], -1) < 0, -1.0, 1.0)     # a key opposite the one before
        first = -1.0 if before is not None and np.sum(q[0] * before) < 0 else 1.0
        flips = sign * np.cumprod(np.concatenate(([first], steps)))
        before, sign = q[-1].copy(), float(flips[-1])
        out[k:k + len(q)] = q * flips[:, None]
    return out


def missing_bone_warnings(source: str, found: Rig, timeline) -> list[Diagnostic]:
    """W304: the score turns a bone the avatar has no joint for."""
    table = load_joints()
    out = []
    for bone in BONES:
        curves = [c for ch, c in timeline.joints.items() if table.channels[ch].bone == bone]
        if not curves or bone in found.bones:     # found (an empty list: turned by morphs)
            continue
        rules = list(dict.fromkeys(f"{c.rule} ({c.origin})" for curve in curves for c in curve.own))
        by = ", ".join(rules[:5]) + (" and more" if len(rules) > 5 else "")
        out.append(diag.no_joint(curves[0].own[0].span, source=source, bone=bone, rig=found.name or 'none found',
                                 rules=by))
    return out


def eye_morph_curves(timeline, target_names) -> dict:
    """Where the avatar has no eye joints but ARKit eyeLook* targets: one weight curve per
    target, the eye channel's contributions scaled by 1/degrees (negated for the other
    direction) and clamped to [0, 1], so the curve is the turn's share in that direction."""
    spec = load_joints().eye_morphs
    names = set(target_names)
    out = {}
    for channel, axis, plus, minus in (("eyes.yaw", "yaw", "left", "right"), ("eyes.pitch", "pitch", "up", "down")):
        curve = timeline.joints.get(channel)
        if curve is None:
            continue
        for direction, sign in ((plus, 1.0), (minus, -1.0)):
            k = sign / float(spec[axis])
            own = curve.own.scaled(k)
            if not np.any(own.weights > 0):
                continue
            for target in spec[direction]:
                if target in names:
                    out[target] = MorphCurve(target, own, None, (), 0.0, 1.0, curve.policy)
    return out
