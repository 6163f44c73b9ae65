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

import functools
import json

import numpy as np

from azeec import __version__
from azeec.base.diagnostics import CompileError, Diagnostic
from azeec.base.diagnostics import codes as diag
from azeec.base.records import record
from azeec.data.plan import plan as make_plan
from azeec.data.profiles import MISSING
from azeec.gltf.avatar import Avatar, MorphTarget
from azeec.gltf.container import Deferred, GlbFile, split
from azeec.pipeline.keys import Keyframes
from azeec.pipeline.tracks import at_rest

GENERATOR = f"azeec {__version__}"


@record(eq=False, repr=False)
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


def driven(binding: Binding, keyframes: Keyframes, parts: tuple[str, ...] = ("values",), keys: range | None = None,
           ) -> list[tuple[int, np.ndarray, tuple[np.ndarray, ...]]]:
    """(target index, key indices, float64 sums of each part) per driven target of the node,
    in target order: each target's columns added up, in the binding's order, over the keys
    where one of its morphs' tracks is (every other key sums to 0); only those in `keys`, if
    given. The parts share the tracks' key indices: found once for them all."""
    by_target: dict[int, list[tuple[int, float]]] = {}
    for row, index, gain in binding.columns:
        by_target.setdefault(int(index), []).append((row, gain))
    found = []
    for index in sorted(by_target):
        columns = by_target[index]
        tracks = []
        for row, gain in columns:
            track = keyframes.tracks[row]
            lo, hi = (0, len(track)) if keys is None else track.entries(keys.start, keys.stop)
            tracks.append((track, slice(lo, hi), gain))
        ats = [track.keys(mine.start, mine.stop) for track, mine, _ in tracks]
        if len(tracks) == 1:
            at, where = ats[0], [slice(None)]
        else:
            at = np.unique(np.concatenate(ats))
            where = [np.searchsorted(at, mine) for mine in ats]
        sums = []
        for part in parts:
            total = np.zeros(len(at), dtype=np.float64)
            for (track, mine, gain), into in zip(tracks, where):
                which = track.part(part)[mine]
                total[into] += which if gain == 1.0 else gain * which
            sums.append(total)
        found.append((index, at, tuple(sums)))
    return found


def overflow_warnings(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding]) -> list[Diagnostic]:
    """W302: a target driven by several morphs whose summed weight passes 1 at a key."""
    found = []
    peaks = [float(np.abs(keys.values).max()) if len(keys) else 0.0 for keys in keyframes.tracks]
    for b in bindings:
        bound: dict[int, float] = {}
        for row, index, gain in b.columns:
            bound[index] = bound.get(index, 0.0) + abs(gain) * peaks[row]
        if all(total <= 1.0 + 1e-6 for total in bound.values()):
            continue        # no target can pass 1: the sum of its drivers' peaks does not
        for index, at, (sums,) in driven(b, keyframes):
            peak = int(np.argmax(sums)) if len(sums) else 0
            if len(sums) and sums[peak] > 1.0 + 1e-6:
                morphs = sorted({keyframes.morphs[j] for j, i, _ in b.columns if i == index})
                found.append(diag.target_weight_passes_one(target=b.target.names[index], node=b.target.node,
                                                           weight=sums[peak],
                                                           at=float(keyframes.times[at[peak]]),
                                                           rules=' + '.join(morphs)))
    return found


def export_glb(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding], name: str = "utterance",
               joint_rotations=()) -> bytes:
    """The avatar's document, untouched, plus one animation: one weights channel per bound node,
    and a rotation channel per (node, key times, local quaternions) of `joint_rotations`."""
    return bytes(export_file(avatar, keyframes, bindings, name, joint_rotations))


DEFER_ENTRIES = 1 << 23     # keys' entries past which the weights are made as the file is written


def export_file(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding], name: str = "utterance",
                joint_rotations=(), defer_entries: int | None = None) -> GlbFile:
    """export_glb's file as its pieces (the arrays it is made of, not copied): what the command
    line writes, piece by piece. Past `defer_entries` entries in the tracks, the weights'
    arrays are counted now and made again as the file is written (Deferred): at 100,000
    applications they were 165 MB beside the keys, for three passes over them instead of one."""
    # The avatar's own objects are shared, never changed: only the lists that
    # grow are copied, and the objects that change (asset, buffer) are new.
    doc = dict(avatar.gltf)
    for key in ("bufferViews", "accessors", "animations"):
        if key in doc:
            doc[key] = list(doc[key])
    doc["asset"] = dict(doc.get("asset") or {"version": "2.0"})
    pieces = [avatar.blob]            # the buffer, piece by piece: never joined to write the file (GlbFile)
    size = len(avatar.blob)
    asset = doc["asset"]
    asset["generator"] = GENERATOR
    views = doc.setdefault("bufferViews", [])
    accessors = doc.setdefault("accessors", [])

    def add_view(data) -> int:
        """A view of `data` (bytes, an array, or a list of arrays one after the other), kept
        as it is rather than copied to bytes."""
        nonlocal size
        parts = [memoryview(np.ascontiguousarray(d)).cast("B") if isinstance(d, np.ndarray) else d
                 for d in (data if isinstance(data, list) else [data])]
        if size % 4:
            pieces.append(b"\x00" * (-size % 4))
            size += -size % 4
        length = sum(len(d) for d in parts)
        views.append({"buffer": 0, "byteOffset": size, "byteLength": length})
        pieces.extend(parts)
        size += length
        return len(views) - 1

    def add_accessor(**fields) -> int:
        accessors.append({k: v for k, v in fields.items() if v is not None})
        return len(accessors) - 1

    limit = DEFER_ENTRIES if defer_entries is None else defer_entries
    defer = sum(len(t) for t in keyframes.tracks) * len(keyframes.parts) > limit
    times = _finite(keyframes.times.astype(np.float32), "a key time")
    time_accessor = add_accessor(bufferView=add_view(times), componentType=FLOAT, count=len(times),
                                 type="SCALAR", min=[float(times.min())], max=[float(times.max())]) \
        if bindings else None
    animation = {"name": name, "samplers": [], "channels": []}
    for binding in bindings:
        count = keyframes.count * len(keyframes.parts) * len(binding.target.names)
        what = f"a weight of node {binding.target.node}"
        make = functools.partial(_weights, binding, keyframes)     # called again as the file is written
        output = add_accessor(**_output_fields(make, count, add_view, what, defer))
        animation["samplers"].append({"input": time_accessor, "output": output,
                                      "interpolation": keyframes.interpolation})
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1,
                                      "target": {"node": binding.target.node, "path": "weights"}})
    inputs: list[tuple[np.ndarray, int]] = []                  # joints of one bone share their key times
    for node, key_times, rotations in joint_rotations:          # head, neck and eyes: LINEAR quaternions
        key_times = np.asarray(key_times, dtype=np.float32)
        bits = key_times.view(np.uint32)                        # the same times, bit for bit
        sampler_input = next((i for seen, i in inputs if np.array_equal(seen, bits)), None)
        if sampler_input is None:
            sampler_input = add_accessor(bufferView=add_view(key_times), componentType=FLOAT, count=len(key_times),
                                         type="SCALAR", min=[float(key_times.min())], max=[float(key_times.max())])
            inputs.append((bits, sampler_input))
        output = add_accessor(bufferView=add_view(np.asarray(rotations, dtype=np.float32)),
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
    return GlbFile(doc, pieces)


FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125


def embedded_gltf(glb: bytes) -> bytes:
    """The same document as a .gltf: JSON, its one buffer embedded as a base64 data URI, so
    it stays one file that is written whole or not at all."""
    doc, chunk = split(glb, "the file")
    if doc.get("buffers"):
        blob = (chunk or b"")[:doc["buffers"][0]["byteLength"]]
        import base64   # lazy: only a .gltf needs it (with binascii, 0.75 ms of every start, -X importtime)
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
    return (json.dumps(doc, separators=(",", ":"), ensure_ascii=False) + "\n").encode("utf-8")


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    """The float32 numbers bound for the file, all finite: a NaN or an infinity would
    make an invalid glTF (E118; the inputs' own checks should always come first)."""
    if values.size and not np.isfinite(values).all():
        raise CompileError(diag.not_finite(what=what,
                                           notes=("this is a gap in azeec's input checks: please report the input",)))
    return values


KEY_CHUNK = 1 << 16      # keys whose weight vectors are put in order at once


def _weights(binding: Binding, keyframes: Keyframes, chunk: int = KEY_CHUNK):
    """The node's sampler output as (positions, float32 values) pairs, yielded in increasing position,
    in pieces of `chunk` keys: the output is a weight vector of all the node's targets per key
    and part (keys x parts x targets, C order); every position left out holds +0.0. A piece's
    pairs come part by part and target by target, each in key order, and are put in position
    order by counting the pairs of each key (a key's pairs are in part then target order
    already). Pieces of keys keep the work arrays a piece's, not a long animation's."""
    parts, width = len(keyframes.parts), len(binding.target.names)
    index_dtype = _index_type(keyframes.count * parts * width)[1]     # as the file stores them: no copy
    for first in range(0, keyframes.count, chunk):
        keys = range(first, min(first + chunk, keyframes.count))
        found = []
        targets = driven(binding, keyframes, keyframes.parts, keys)
        for p in range(parts):
            for index, at, sums in targets:
                stored = sums[p].astype(np.float32)
                mine = ~at_rest(stored)                          # a -0.0 (float32 underflow) is written as is
                found.append((p * width + index, at[mine], stored[mine]))
        total = sum(len(at) for _, at, _ in found)
        if not total:
            continue
        flat, values = np.empty(total, dtype=index_dtype), np.empty(total, dtype=np.float32)
        per_key = np.bincount(np.concatenate([at for _, at, _ in found]) - first, minlength=len(keys))
        filled = np.concatenate(([0], np.cumsum(per_key)[:-1]))       # the next free slot of each key
        for offset, at, stored in found:
            key = at - first
            slot = filled[key]
            flat[slot] = at.astype(np.int64) * (parts * width) + offset
            values[slot] = stored
            filled[key] = slot + 1              # a target's keys are distinct
        yield flat, values


def _output_fields(make, count: int, add_view, what: str, deferred: bool = False) -> dict:
    """The sampler output, `count` floats of which those at the positions of the pieces make()
    yields are their values (all finite, E118): sparse over zeros when that is smaller, dense
    floats otherwise. deferred: the pieces are counted now and made again as the file is
    written (container.Deferred), kept by none."""
    pieces = None if deferred else list(make())

    def again():
        return make() if pieces is None else pieces
    stored = total = 0
    for _, values in again():
        _finite(values, what)
        stored += int(np.count_nonzero(values))
        total += len(values)
    index_type, index_dtype = _index_type(count)
    base = dict(componentType=FLOAT, count=int(count), type="SCALAR")
    if not (stored and stored * (4 + np.dtype(index_dtype).itemsize) < count * 4):
        dense = np.zeros(count, dtype=np.float32)
        for flat, values in again():
            dense[flat] = values
        return dict(base, bufferView=add_view(dense))
    every = stored == total             # no -0.0 among them: no copy to leave it out

    def indices():
        for flat, values in again():
            yield (flat if every else flat[values != 0]).astype(index_dtype, copy=False)

    def data():
        for _, values in again():
            yield values if every else values[values != 0]
    if deferred:
        views = (add_view(Deferred(stored * np.dtype(index_dtype).itemsize, indices)),
                 add_view(Deferred(stored * 4, data)))
    else:
        views = (add_view(list(indices())), add_view(list(data())))
    return dict(base, sparse={"count": stored, "indices": {"bufferView": views[0], "componentType": index_type},
                              "values": {"bufferView": views[1]}})


def _index_type(count: int) -> tuple[int, type]:
    """A sparse accessor's index component type for an output of `count` floats."""
    return (UNSIGNED_SHORT, np.uint16) if count <= 0xFFFF else (UNSIGNED_INT, np.uint32)
