"""Export: add the keyframes to the avatar as a glTF animation, as .glb bytes.

glTF animates all morph targets of a mesh through one `weights` channel, so
each driven node gets a channel with full weight vectors; morphs the
utterance does not use stay at zero. Mostly-zero outputs are stored as sparse
accessors, which keeps the animation small.

Which targets a morph drives comes from a profile (azeec/data/profiles.py): every mesh
node carrying a mapped target gets its own channel, so separate face, brow, teeth
and tongue meshes move together. The avatar's JSON is copied as it is; only
`asset.generator`, the buffer and the appended views, accessors and animation change.
"""
from __future__ import annotations

import base64
import json
from dataclasses import dataclass

import numpy as np

from azeec import __version__
from azeec.base.diagnostics import CompileError, Diagnostic
from azeec.base.diagnostics import codes as diag
from azeec.data.plan import plan as make_plan
from azeec.data.profiles import MISSING
from azeec.gltf.avatar import Avatar, MorphTarget
from azeec.gltf.container import glb_bytes, split
from azeec.pipeline.keys import Keyframes

GENERATOR = f"azeec {__version__}"


@dataclass(frozen=True)
class Binding:
    """Which output column drives which morph target of a node (with a gain)."""
    target: MorphTarget
    columns: tuple[tuple[int, int, float], ...]   # (keyframe column, target index, gain)


def bind(avatar: Avatar, keyframes: Keyframes, profile: str | None = None, profile_file=None,
         uses=None, plan=None, known=None) -> tuple[list[Binding], list[Diagnostic]]:
    """Map the keyframes' morph rows onto every mesh node that shows them, through a profile.

    `uses(morph)` names the rule applications that drive a morph (for W301). `known`: the
    leading rows that are AZee morphs (the rows after them are bound by with_eye_looks).
    """
    plan = plan or make_plan(avatar, profile, profile_file)
    bindings = []
    by_node = {n.node: n for n in plan.nodes}
    morphs = keyframes.morphs if known is None else keyframes.morphs[:len(known)]
    for target in avatar.targets:
        node = by_node[target.node]
        columns = tuple((j, index, gain) for j, m in enumerate(morphs)
                        for index, gain in plan.columns(node, m))
        if columns:
            bindings.append(Binding(target, columns))
    used = ", ".join(plan.profile_names()) or "none"
    diagnostics: list[Diagnostic] = []
    if not any(n.profile is not None and n.score for n in plan.nodes) and morphs:
        diagnostics.append(diag.no_target_matches(source=avatar.source))
        return bindings, diagnostics
    for m in morphs:
        if m not in plan.coverage or plan.coverage[m].quality != MISSING:
            continue        # a corrective the avatar lacks leaves the plain sum, as on any face
        rules = uses(m) if uses is not None else []
        by = f"; used by {', '.join(rules[:5])}{' and more' if len(rules) > 5 else ''}" if rules else ""
        diagnostics.append(diag.no_target(source=avatar.source, morph=m, profile=used, rules=by))
    return bindings, diagnostics


def with_eye_looks(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding], first: int) -> list[Binding]:
    """Bind the keyframes' rows from `first` on (eyeLook* weight curves, named as the avatar's
    targets) to every node carrying such a target, merged into the node's binding."""
    extra = keyframes.morphs[first:]
    by_node = {b.target.node: b for b in bindings}
    out = list(bindings)
    for target in avatar.targets:
        columns = tuple((first + k, index, 1.0) for k, name in enumerate(extra)
                        for index, mine in enumerate(target.names) if mine == name)
        if not columns:
            continue
        if target.node in by_node:
            old = by_node[target.node]
            out[out.index(old)] = Binding(old.target, old.columns + columns)
        else:
            out.append(Binding(target, columns))
    return out


def weight_matrix(binding: Binding, keyframes: Keyframes, which: np.ndarray) -> np.ndarray:
    """Full weight vectors (keys x the node's targets) for one of the key arrays."""
    out = np.zeros((keyframes.count, len(binding.target.names)), dtype=np.float64)
    used, compact = driven_columns(binding, keyframes, which)
    out[:, used] = compact.T
    return out


def driven_columns(binding: Binding, keyframes: Keyframes, which: np.ndarray):
    """(the node's driven target indices, a row per driven target over the keys), from
    one of the keyframes' per-morph arrays: long utterances would not fit as full
    vectors of every target."""
    used = np.array(sorted({index for _, index, _ in binding.columns}), dtype=np.int64)
    place = {int(index): k for k, index in enumerate(used)}
    compact = np.zeros((len(used), keyframes.count), dtype=np.float64)
    for row, index, gain in binding.columns:
        target = compact[place[index]]
        np.add(target, which[row] if gain == 1.0 else gain * which[row], out=target)
    return used, compact


def overflow_warnings(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding]) -> list[Diagnostic]:
    """W302: a target driven by several morphs whose summed weight passes 1 at a key."""
    found = []
    peaks = np.abs(keyframes.values).max(axis=1) if keyframes.count else np.zeros(len(keyframes.morphs))
    for b in bindings:
        bound: dict[int, float] = {}
        for row, index, gain in b.columns:
            bound[index] = bound.get(index, 0.0) + abs(gain) * float(peaks[row])
        if all(total <= 1.0 + 1e-6 for total in bound.values()):
            continue        # no target can pass 1: the sum of its drivers' peaks does not
        used, values = driven_columns(b, keyframes, keyframes.values)
        for local, index in enumerate(used.tolist()):
            peak = int(np.argmax(values[local]))
            if values[local, peak] > 1.0 + 1e-6:
                morphs = sorted({keyframes.morphs[j] for j, i, _ in b.columns if i == index})
                found.append(diag.target_weight_passes_one(target=b.target.names[index], node=b.target.node,
                                                           weight=values[local, peak],
                                                           at=float(keyframes.times[peak]),
                                                           rules=' + '.join(morphs)))
    return found


def export_glb(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding], name: str = "utterance",
               joint_rotations=()) -> bytes:
    """The avatar's document, untouched, plus one animation: one weights channel per bound node,
    and a rotation channel per (node, key times, local quaternions) of `joint_rotations`."""
    # The avatar's own objects are shared, never changed: only the lists that
    # grow are copied, and the objects that change (asset, buffer) are new.
    doc = dict(avatar.gltf)
    for key in ("bufferViews", "accessors", "animations"):
        if key in doc:
            doc[key] = list(doc[key])
    doc["asset"] = dict(doc.get("asset") or {"version": "2.0"})
    pieces = [avatar.blob]            # the buffer, piece by piece: joined once, in glb_bytes
    size = len(avatar.blob)
    asset = doc["asset"]
    asset["generator"] = GENERATOR
    views = doc.setdefault("bufferViews", [])
    accessors = doc.setdefault("accessors", [])

    def add_view(data: bytes) -> int:
        nonlocal size
        if size % 4:
            pieces.append(b"\x00" * (-size % 4))
            size += -size % 4
        views.append({"buffer": 0, "byteOffset": size, "byteLength": len(data)})
        pieces.append(data)
        size += len(data)
        return len(views) - 1

    def add_accessor(**fields) -> int:
        accessors.append({k: v for k, v in fields.items() if v is not None})
        return len(accessors) - 1

    times = _finite(keyframes.times.astype(np.float32), "a key time")
    time_accessor = add_accessor(bufferView=add_view(times.tobytes()), componentType=FLOAT, count=len(times),
                                 type="SCALAR", min=[float(times.min())], max=[float(times.max())]) \
        if bindings else None
    animation = {"name": name, "samplers": [], "channels": []}
    cubic = keyframes.interpolation == "CUBICSPLINE"
    parts = (keyframes.in_tangents, keyframes.values, keyframes.out_tangents) if cubic else (keyframes.values,)
    for binding in bindings:
        rows = None
        for p, which in enumerate(parts):
            used, compact = driven_columns(binding, keyframes, which)
            if rows is None:
                rows = np.empty((len(parts), *compact.shape), dtype=np.float32)
            rows[p] = compact
        stacked = _finite(rows, f"a weight of node {binding.target.node}").transpose(2, 0, 1)   # keys x parts x targets
        output = add_accessor(**_output_fields(stacked, used, len(binding.target.names), add_view))
        animation["samplers"].append({"input": time_accessor, "output": output,
                                      "interpolation": keyframes.interpolation})
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1,
                                      "target": {"node": binding.target.node, "path": "weights"}})
    inputs: dict[bytes, int] = {}                              # joints of one bone share their key times
    for node, key_times, rotations in joint_rotations:          # head, neck and eyes: LINEAR quaternions
        key_times = np.asarray(key_times, dtype=np.float32)
        stored = key_times.tobytes()
        if stored not in inputs:
            inputs[stored] = add_accessor(bufferView=add_view(stored), componentType=FLOAT, count=len(key_times),
                                          type="SCALAR", min=[float(key_times.min())], max=[float(key_times.max())])
        sampler_input = inputs[stored]
        output = add_accessor(bufferView=add_view(np.asarray(rotations, dtype=np.float32).tobytes()),
                              componentType=FLOAT, count=len(key_times), type="VEC4")
        animation["samplers"].append({"input": sampler_input, "output": output, "interpolation": "LINEAR"})
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1,
                                      "target": {"node": node, "path": "rotation"}})
    if animation["channels"]:
        doc["animations"] = list(doc.get("animations") or []) + [animation]
    else:   # nothing to animate: leave the document as it was
        del views[len(avatar.gltf.get("bufferViews") or []):]
        del accessors[len(avatar.gltf.get("accessors") or []):]
        pieces, size = [avatar.blob], len(avatar.blob)
    for key in ("bufferViews", "accessors"):
        if not doc[key]:
            del doc[key]
    pieces.append(b"\x00" * (-size % 4))
    size += -size % 4
    if size:
        first = dict((doc.get("buffers") or [{}])[0])
        first.pop("uri", None)
        first["byteLength"] = size
        doc["buffers"] = [first]
    return glb_bytes(doc, pieces)


FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125


def embedded_gltf(glb: bytes) -> bytes:
    """The same document as a .gltf: JSON, its one buffer embedded as a base64 data URI, so
    it stays one file that is written whole or not at all."""
    doc, chunk = split(glb, "the file")
    if doc.get("buffers"):
        blob = (chunk or b"")[:doc["buffers"][0]["byteLength"]]
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
    return (json.dumps(doc, separators=(",", ":"), ensure_ascii=False) + "\n").encode("utf-8")


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    """The float32 numbers bound for the file, all finite: a NaN or an infinity would
    make an invalid glTF (E118; the inputs' own checks should always come first)."""
    if values.size and not np.isfinite(values).all():
        raise CompileError(diag.not_finite(what=what,
                                           notes=("this is a gap in azeec's input checks: please report the input",)))
    return values


def _output_fields(stacked: np.ndarray, used: np.ndarray, width: int, add_view) -> dict:
    """The sampler output, full weight vectors of `width` targets per key and
    part: sparse over zeros when that is smaller, dense floats otherwise."""
    keys, parts, _ = stacked.shape
    count = keys * parts * width
    row, part, local = np.nonzero(stacked)
    nonzero = (row * parts + part) * width + used[local]          # increasing: C order, sorted targets
    index_type, index_dtype = (UNSIGNED_SHORT, np.uint16) if count <= 0xFFFF else (UNSIGNED_INT, np.uint32)
    sparse_size = len(nonzero) * (4 + np.dtype(index_dtype).itemsize)
    base = dict(componentType=FLOAT, count=int(count), type="SCALAR")
    if len(nonzero) and sparse_size < count * 4:
        indices = add_view(nonzero.astype(index_dtype).tobytes())
        values = add_view(stacked[row, part, local].astype(np.float32).tobytes())
        return dict(base, sparse={"count": int(len(nonzero)),
                                  "indices": {"bufferView": indices, "componentType": index_type},
                                  "values": {"bufferView": values}})
    dense = np.zeros((keys, parts, width), dtype=np.float32)
    dense[:, :, used] = stacked
    return dict(base, bufferView=add_view(dense.reshape(-1).tobytes()))
