"""Export: add the keyframes to the avatar as a glTF animation, as .glb bytes.

glTF animates all morph targets of a mesh through one `weights` channel, so
each driven node gets a channel with full weight vectors; morphs the
utterance does not use stay at zero. Mostly-zero outputs are stored as sparse
accessors, which keeps the animation small.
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


def bind(avatar: Avatar, keyframes: Keyframes) -> tuple[list[Binding], list[Diagnostic]]:
    """Match morph ids to the avatar's target names (exact names)."""
    bindings = []
    for target in avatar.targets:
        index = {name: i for i, name in enumerate(target.names)}
        columns = tuple((j, index[m], 1.0) for j, m in enumerate(keyframes.morphs) if m in index)
        if columns:
            bindings.append(Binding(target, columns))
    shown = avatar.target_names()
    missing = [m for m in keyframes.morphs if m not in shown]
    diagnostics = [warning("W301", f"the avatar has no morph target for {m}; it will not move", None)
                   for m in missing]
    return bindings, diagnostics


def weight_matrix(binding: Binding, keyframes: Keyframes, which: np.ndarray) -> np.ndarray:
    out = np.zeros((keyframes.count, len(binding.target.names)), dtype=np.float64)
    for column, index, gain in binding.columns:
        out[:, index] += gain * which[:, column]
    return out


def export_glb(avatar: Avatar, keyframes: Keyframes, bindings: list[Binding], name: str = "utterance") -> bytes:
    import pygltflib as g

    doc = copy.deepcopy(avatar.document)
    for accessor in doc.accessors:
        if accessor.bufferView is None:   # pygltflib reads a missing byteOffset back as 0
            accessor.byteOffset = None
    blob = bytearray(avatar.blob)
    doc.asset = g.Asset(version="2.0", generator=GENERATOR, copyright=getattr(doc.asset, "copyright", None))

    def add_view(data: bytes) -> int:
        _align(blob)
        doc.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data)))
        blob.extend(data)
        return len(doc.bufferViews) - 1

    def add_accessor(**fields) -> int:
        doc.accessors.append(g.Accessor(**fields))
        return len(doc.accessors) - 1

    times = keyframes.times.astype(np.float32)
    time_accessor = add_accessor(bufferView=add_view(times.tobytes()), componentType=g.FLOAT, count=len(times),
                                 type=g.SCALAR, min=[float(times.min())], max=[float(times.max())])
    animation = g.Animation(name=name, samplers=[], channels=[])
    for binding in bindings:
        if keyframes.interpolation == "CUBICSPLINE":
            stacked = np.stack([weight_matrix(binding, keyframes, keyframes.in_tangents),
                                weight_matrix(binding, keyframes, keyframes.values),
                                weight_matrix(binding, keyframes, keyframes.out_tangents)], axis=1)
        else:
            stacked = weight_matrix(binding, keyframes, keyframes.values)
        flat = stacked.astype(np.float32).reshape(-1)
        output = add_accessor(**_output_fields(flat, add_view, g))
        animation.samplers.append(g.AnimationSampler(input=time_accessor, output=output,
                                                     interpolation=keyframes.interpolation))
        animation.channels.append(g.AnimationChannel(
            sampler=len(animation.samplers) - 1, target=g.AnimationChannelTarget(node=binding.target.node,
                                                                               path="weights")))
    if animation.channels:
        doc.animations = list(doc.animations or []) + [animation]
    _align(blob)
    if doc.buffers:
        doc.buffers[0].byteLength = len(blob)
        doc.buffers[0].uri = None
    else:
        doc.buffers = [g.Buffer(byteLength=len(blob))]
    doc.set_binary_blob(bytes(blob))
    return b"".join(doc.save_to_bytes())


def _output_fields(flat: np.ndarray, add_view, g) -> dict:
    """Dense floats, or sparse over zeros when that is smaller."""
    nonzero = np.flatnonzero(flat)
    dense_size = flat.nbytes
    index_type, index_dtype = (g.UNSIGNED_SHORT, np.uint16) if flat.size <= 0xFFFF else (g.UNSIGNED_INT, np.uint32)
    sparse_size = len(nonzero) * (4 + np.dtype(index_dtype).itemsize)
    base = dict(componentType=g.FLOAT, count=int(flat.size), type=g.SCALAR)
    if len(nonzero) and sparse_size < dense_size:
        indices = add_view(nonzero.astype(index_dtype).tobytes())
        values = add_view(flat[nonzero].tobytes())
        return dict(base, byteOffset=None, sparse=g.Sparse(
            count=int(len(nonzero)),
            indices=g.AccessorSparseIndices(bufferView=indices, componentType=index_type),
            values=g.AccessorSparseValues(bufferView=values)))
    return dict(base, bufferView=add_view(flat.tobytes()))


def _align(blob: bytearray) -> None:
    blob.extend(b"\x00" * (-len(blob) % 4))
