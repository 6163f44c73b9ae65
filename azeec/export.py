"""Export: add the keyframes to the avatar as a glTF animation, as .glb bytes.

glTF animates all morph targets of a mesh through one `weights` channel, so
each driven node gets a channel with full weight vectors; morphs the
utterance does not use stay at zero. Mostly-zero outputs are stored as sparse
accessors, which keeps the animation small.

Which targets a morph drives comes from a profile (azeec/profiles.py): every mesh
node carrying a mapped target gets its own channel, so separate face, brow, teeth
and tongue meshes move together. The avatar's JSON is copied as it is; only
`asset.generator`, the buffer and the appended views, accessors and animation change.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from . import __version__
from .avatar import Avatar, MorphTarget
from .diagnostics import Diagnostic, warning
from .keys import Keyframes

GENERATOR = f"azeec {__version__}"


@dataclass(frozen=True)
class Binding:
    """Which output column drives which morph target of a node (with a gain)."""
    target: MorphTarget
    columns: tuple[tuple[int, int, float], ...]   # (keyframe column, target index, gain)


def bind(avatar: Avatar, keyframes: Keyframes, profile: str | None = None, profile_file=None,
         uses: dict[str, list[str]] | None = None, plan=None) -> tuple[list[Binding], list[Diagnostic]]:
    """Map the keyframes' morph columns onto every mesh node that shows them, through a profile.

    `uses` names, per morph, the rule applications that drive it (for W301).
    """
    from .profiles import MISSING, plan as make_plan

    plan = plan or make_plan(avatar, profile, profile_file)
    bindings = []
    by_node = {n.node: n for n in plan.nodes}
    for target in avatar.targets:
        node = by_node[target.node]
        columns = tuple((j, index, gain) for j, m in enumerate(keyframes.morphs)
                        for index, gain in plan.columns(node, m))
        if columns:
            bindings.append(Binding(target, columns))
    used = ", ".join(plan.profile_names()) or "none"
    diagnostics: list[Diagnostic] = []
    if not any(n.profile is not None and n.score for n in plan.nodes) and keyframes.morphs:
        diagnostics.append(warning(
            "W303", f"no morph target of {avatar.source} matches a profile; nothing will move",
            hint="run `azeec avatar-check` on the avatar; name your targets in a --profile-file"))
        return bindings, diagnostics
    for m in keyframes.morphs:
        if plan.coverage[m].quality != MISSING:
            continue
        rules = (uses or {}).get(m) or []
        by = f"; used by {', '.join(rules)}" if rules else ""
        diagnostics.append(warning("W301", f"the avatar has no morph target for {m} (profile {used}){by}; "
                                   "it will not move",
                                   hint="map it in a --profile-file (see docs/avatars.md)"))
    return bindings, diagnostics


def weight_matrix(binding: Binding, keyframes: Keyframes, which: np.ndarray) -> np.ndarray:
    out = np.zeros((keyframes.count, len(binding.target.names)), dtype=np.float64)
    for column, index, gain in binding.columns:
        out[:, index] += gain * which[:, column]
    return out


def overflow_warnings(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding]) -> list[Diagnostic]:
    """W302: a target driven by several morphs whose summed weight passes 1 at a key."""
    found = []
    for b in bindings:
        values = weight_matrix(b, keyframes, keyframes.values)
        for index in sorted({i for _, i, _ in b.columns}):
            peak = int(np.argmax(values[:, index]))
            if values[peak, index] > 1.0 + 1e-6:
                morphs = sorted({keyframes.morphs[j] for j, i, _ in b.columns if i == index})
                found.append(warning(
                    "W302", f"target {b.target.names[index]} of node {b.target.node} reaches "
                    f"{values[peak, index]:.2f} at {float(keyframes.times[peak]):.2f} s ({' + '.join(morphs)}); "
                    "viewers do not clamp morph weights", hint="lower a weight or a gain in the profile"))
    return found


def export_glb(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding], name: str = "utterance") -> bytes:
    """The avatar's document, untouched, plus one animation: one weights channel per bound node."""
    from .avatar import glb_bytes

    doc = copy.deepcopy(avatar.gltf)
    blob = bytearray(avatar.blob)
    asset = doc.setdefault("asset", {"version": "2.0"})
    asset["generator"] = GENERATOR
    views = doc.setdefault("bufferViews", [])
    accessors = doc.setdefault("accessors", [])

    def add_view(data: bytes) -> int:
        _align(blob)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        blob.extend(data)
        return len(views) - 1

    def add_accessor(**fields) -> int:
        accessors.append({k: v for k, v in fields.items() if v is not None})
        return len(accessors) - 1

    times = keyframes.times.astype(np.float32)
    time_accessor = add_accessor(bufferView=add_view(times.tobytes()), componentType=FLOAT, count=len(times),
                                 type="SCALAR", min=[float(times.min())], max=[float(times.max())])
    animation = {"name": name, "samplers": [], "channels": []}
    for binding in bindings:
        if keyframes.interpolation == "CUBICSPLINE":
            stacked = np.stack([weight_matrix(binding, keyframes, keyframes.in_tangents),
                                weight_matrix(binding, keyframes, keyframes.values),
                                weight_matrix(binding, keyframes, keyframes.out_tangents)], axis=1)
        else:
            stacked = weight_matrix(binding, keyframes, keyframes.values)
        flat = stacked.astype(np.float32).reshape(-1)
        output = add_accessor(**_output_fields(flat, add_view))
        animation["samplers"].append({"input": time_accessor, "output": output,
                                      "interpolation": keyframes.interpolation})
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1,
                                      "target": {"node": binding.target.node, "path": "weights"}})
    if animation["channels"]:
        doc["animations"] = list(doc.get("animations") or []) + [animation]
    else:   # nothing to animate: leave the document as it was
        del views[len(avatar.gltf.get("bufferViews") or []):]
        del accessors[len(avatar.gltf.get("accessors") or []):]
        blob = bytearray(avatar.blob)
    for key in ("bufferViews", "accessors"):
        if not doc[key]:
            del doc[key]
    _align(blob)
    if blob:
        first = dict((doc.get("buffers") or [{}])[0])
        first.pop("uri", None)
        first["byteLength"] = len(blob)
        doc["buffers"] = [first]
    return glb_bytes(doc, bytes(blob))


FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125


def _output_fields(flat: np.ndarray, add_view) -> dict:
    """Dense floats, or sparse over zeros when that is smaller."""
    nonzero = np.flatnonzero(flat)
    dense_size = flat.nbytes
    index_type, index_dtype = (UNSIGNED_SHORT, np.uint16) if flat.size <= 0xFFFF else (UNSIGNED_INT, np.uint32)
    sparse_size = len(nonzero) * (4 + np.dtype(index_dtype).itemsize)
    base = dict(componentType=FLOAT, count=int(flat.size), type="SCALAR")
    if len(nonzero) and sparse_size < dense_size:
        indices = add_view(nonzero.astype(index_dtype).tobytes())
        values = add_view(flat[nonzero].tobytes())
        return dict(base, sparse={"count": int(len(nonzero)),
                                  "indices": {"bufferView": indices, "componentType": index_type},
                                  "values": {"bufferView": values}})
    return dict(base, bufferView=add_view(flat.tobytes()))


def _align(blob: bytearray) -> None:
    blob.extend(b"\x00" * (-len(blob) % 4))
